//! Source text and positions: byte [`Span`]s, a [`LineIndex`] that turns an
//! offset into a line and column by binary search, the [`Source`] of a
//! script (its name, text and the folder `use` resolves in), and the quote
//! of a statement that messages show. Every layer above shares these.

use std::path::{Path, PathBuf};

/// A byte range in the source.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct Span {
    pub start: usize,
    pub end: usize,
}

impl Span {
    pub fn new(start: usize, end: usize) -> Span {
        Span { start, end }
    }
    pub fn to(self, other: Span) -> Span {
        Span::new(self.start.min(other.start), self.end.max(other.end))
    }
}

impl From<pest::Span<'_>> for Span {
    fn from(s: pest::Span<'_>) -> Span {
        Span::new(s.start(), s.end())
    }
}

/// Where each line of a text starts: line numbers by binary search instead
/// of a scan from the start for every lookup.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct LineIndex {
    /// Byte offset of the start of every line after the first.
    starts: Vec<usize>,
}

impl LineIndex {
    pub fn new(text: &str) -> LineIndex {
        LineIndex {
            starts: text
                .bytes()
                .enumerate()
                .filter(|(_, b)| *b == b'\n')
                .map(|(i, _)| i + 1)
                .collect(),
        }
    }

    /// 1-based line of a byte offset.
    pub fn line(&self, offset: usize) -> usize {
        self.starts.partition_point(|&s| s <= offset) + 1
    }

    /// Byte offset where a 1-based line starts.
    pub fn line_start(&self, line: usize) -> usize {
        match line {
            0 | 1 => 0,
            n => self.starts.get(n - 2).copied().unwrap_or(usize::MAX),
        }
    }

    /// Line (1-based) and column (1-based, in characters) of a byte offset.
    pub fn line_col(&self, text: &str, offset: usize) -> (usize, usize) {
        let offset = floor_char_boundary(text, offset.min(text.len()));
        let line = self.line(offset);
        let start = self.line_start(line).min(offset);
        (line, text[start..offset].chars().count() + 1)
    }
}

/// Line (1-based) and column (1-based, in characters) of a byte offset, for
/// a text looked up once (a [`LineIndex`] answers many lookups faster).
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = floor_char_boundary(text, offset.min(text.len()));
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// The largest char boundary at or before `i`.
pub fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    i = i.min(s.len());
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// What two texts share at their ends, in bytes: the common start and the
/// common end after it (the two never overlap), so the edit from `old` to
/// `new` is `old[prefix..old.len() - suffix]`. Either may end inside a
/// character.
pub fn common_ends(old: &[u8], new: &[u8]) -> (usize, usize) {
    let prefix = old.iter().zip(new).take_while(|(x, y)| x == y).count();
    let suffix = old
        .iter()
        .rev()
        .zip(new.iter().rev())
        .take(old.len().min(new.len()) - prefix)
        .take_while(|(x, y)| x == y)
        .count();
    (prefix, suffix)
}

/// A statement as messages quote it: the first line of its span, trimmed.
pub fn quote(text: &str, span: Span) -> &str {
    text.get(span.start..span.end)
        .unwrap_or("")
        .lines()
        .next()
        .unwrap_or("")
        .trim()
}

/// Where a script lives, for `use` and messages.
#[derive(Debug, Clone, Default)]
pub struct Source {
    pub name: String,
    pub text: String,
    /// Folder that `use` paths are resolved inside.
    pub dir: Option<PathBuf>,
}

impl Source {
    pub fn new(name: impl Into<String>, text: impl Into<String>) -> Source {
        Source {
            name: name.into(),
            text: text.into(),
            dir: None,
        }
    }

    pub fn with_dir(mut self, dir: impl AsRef<Path>) -> Source {
        self.dir = Some(dir.as_ref().to_path_buf());
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_index_agrees_with_a_scan() {
        let text = "home\nmöve x=1\n\n  turn 10\nlast";
        let idx = LineIndex::new(text);
        for off in 0..=text.len() + 3 {
            assert_eq!(idx.line_col(text, off), line_col(text, off), "offset {off}");
        }
        assert_eq!(line_col(text, 0), (1, 1));
        assert_eq!(line_col(text, 5), (2, 1));
        assert_eq!(line_col(text, 12), (2, 7));
        assert_eq!(idx.line_start(4), 16);
    }

    #[test]
    fn a_quote_is_the_first_line_trimmed() {
        let t = "  hmove dx=5 count=2 until light else {\n fail \"x\"\n}";
        assert_eq!(
            quote(t, Span::new(2, t.len())),
            "hmove dx=5 count=2 until light else {"
        );
        assert_eq!(quote(t, Span::new(500, 600)), "");
    }
}

/// The largest file armscript reads: a `use`d file, a world, a profile or
/// a REPL `:load` (each may be smaller; see its limit).
pub const MAX_FILE_BYTES: usize = 1 << 20;

/// The largest script: room for 100 000 lines of procedures and loops
/// (about 1.7 MB; issue 26).
pub const MAX_SCRIPT_BYTES: usize = 4 << 20;

/// Why [`read_bounded`] read nothing.
#[derive(Debug)]
pub enum ReadError {
    Io(std::io::Error),
    /// A directory, device, pipe or socket: reading one could wait for ever
    /// or never end.
    NotAFile,
    /// More than the limit (the bytes were not all read).
    TooLarge(usize),
}

impl std::fmt::Display for ReadError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReadError::Io(e) => write!(f, "{e}"),
            ReadError::NotAFile => f.write_str("not a regular file"),
            ReadError::TooLarge(n) => write!(f, "larger than the limit of {n} bytes"),
        }
    }
}

/// A regular file's bytes, reading at most `limit + 1` of them: a device
/// (`/dev/zero`), a FIFO or a file larger than `limit` is refused without
/// reading it all (or, for a FIFO, without opening it: that would wait).
pub fn read_bounded(path: &Path, limit: usize) -> Result<Vec<u8>, ReadError> {
    use std::io::Read;
    if !std::fs::metadata(path).map_err(ReadError::Io)?.is_file() {
        return Err(ReadError::NotAFile);
    }
    let file = std::fs::File::open(path).map_err(ReadError::Io)?;
    // Checked again on the open file: the path may have changed in between.
    let meta = file.metadata().map_err(ReadError::Io)?;
    if !meta.is_file() {
        return Err(ReadError::NotAFile);
    }
    // `take` hides the size from `read_to_end`, which would then read in
    // doubling pieces from 32 bytes: room for the whole file (and the read
    // that finds its end) makes it two reads.
    let expected = usize::try_from(meta.len()).unwrap_or(usize::MAX);
    let mut bytes = Vec::with_capacity(expected.min(limit).saturating_add(1));
    file.take(limit as u64 + 1)
        .read_to_end(&mut bytes)
        .map_err(ReadError::Io)?;
    if bytes.len() > limit {
        return Err(ReadError::TooLarge(limit));
    }
    Ok(bytes)
}

/// A regular file opened to be read in pieces (a golden file, line by
/// line), refused as [`read_bounded`] refuses one: not a regular file, or
/// (found as it is read, [`LineReader::read_line`]) more than `limit` bytes.
pub fn open_bounded(path: &Path, limit: u64) -> Result<LineReader<std::fs::File>, ReadError> {
    if !std::fs::metadata(path).map_err(ReadError::Io)?.is_file() {
        return Err(ReadError::NotAFile);
    }
    let file = std::fs::File::open(path).map_err(ReadError::Io)?;
    if !file.metadata().map_err(ReadError::Io)?.is_file() {
        return Err(ReadError::NotAFile);
    }
    Ok(LineReader::new(file, limit))
}

/// A line as [`LineReader::read_line`] or [`read_line`] found it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Line {
    /// Its bytes, without the line end (`\n` or `\r\n`).
    Text(Vec<u8>),
    /// Longer than the limit: this many bytes, none of them kept.
    TooLong(u64),
    /// No line end within [`MAX_SKIPPED`] times the limit: the input is not
    /// lines of text (`/dev/zero`); the rest is left unread.
    Endless,
}

/// How far past its limit a long line is skipped to find its end, as a
/// multiple of the limit.
pub const MAX_SKIPPED: u64 = 64;

/// The longest line the REPL and the debugger take as input.
pub const MAX_INPUT_LINE: usize = 64 << 10;

impl Line {
    /// Why an input line (of the REPL, the debugger) is refused, if it is:
    /// too long, or no line at all.
    pub fn refusal(&self) -> Option<String> {
        match self {
            Line::Text(_) => None,
            Line::TooLong(n) => Some(format!(
                "an input line of {n} bytes, more than the {MAX_INPUT_LINE} a line may have: refused"
            )),
            Line::Endless => Some(format!(
                "the input has no line end in {} bytes: it is not lines of text",
                (MAX_INPUT_LINE as u64 + 2) * MAX_SKIPPED
            )),
        }
    }
}

/// Read one line of at most `max` bytes, in memory bounded by `max`
/// whatever its length: a longer line is read to its end and dropped
/// ([`Line::TooLong`]). `None` at the end of the input.
pub fn read_line(r: &mut impl std::io::BufRead, max: usize) -> std::io::Result<Option<Line>> {
    Ok(read_line_counted(r, max)?.map(|(l, _)| l))
}

/// As [`read_line`], with the bytes it consumed (the line end's too).
fn read_line_counted(
    r: &mut impl std::io::BufRead,
    max: usize,
) -> std::io::Result<Option<(Line, u64)>> {
    let mut kept = Vec::new();
    let mut too_long = false;
    let mut total: u64 = 0;
    loop {
        let buf = match r.fill_buf() {
            Ok(b) => b,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(e),
        };
        if buf.is_empty() {
            if total == 0 {
                return Ok(None);
            }
            break;
        }
        let (part, end) = match buf.iter().position(|&b| b == b'\n') {
            Some(i) => (&buf[..i], Some(i + 1)),
            None => (buf, None),
        };
        if total > (max as u64 + 2).saturating_mul(MAX_SKIPPED) {
            return Ok(Some((Line::Endless, total)));
        }
        if !too_long {
            // Room for the line and a `\r` before its `\n` (more are dropped below).
            let room = (max + 2).saturating_sub(kept.len());
            kept.extend_from_slice(&part[..part.len().min(room)]);
            if kept.len() > max + 1 {
                too_long = true;
                kept = Vec::new();
            }
        }
        let used = end.unwrap_or(buf.len());
        total += used as u64;
        r.consume(used);
        if end.is_some() {
            break;
        }
    }
    // `\r\n` ends a line too (and a `\r` before it is no part of the line).
    while kept.last() == Some(&b'\r') {
        kept.pop();
    }
    if too_long || kept.len() > max {
        return Ok(Some((Line::TooLong(total), total)));
    }
    Ok(Some((Line::Text(kept), total)))
}

/// Lines of a reader, at most `limit` bytes of it in all.
pub struct LineReader<R> {
    inner: std::io::BufReader<std::io::Take<R>>,
    limit: u64,
    read: u64,
}

impl<R: std::io::Read> LineReader<R> {
    pub fn new(r: R, limit: u64) -> LineReader<R> {
        LineReader {
            inner: std::io::BufReader::new(r.take(limit.saturating_add(1))),
            limit,
            read: 0,
        }
    }

    /// Bytes consumed so far, line ends included.
    pub fn consumed(&self) -> u64 {
        self.read
    }

    /// The next line, as [`read_line`]; past `limit` bytes in all,
    /// [`ReadError::TooLarge`].
    pub fn read_line(&mut self, max: usize) -> Result<Option<Line>, ReadError> {
        let line = read_line_counted(&mut self.inner, max).map_err(ReadError::Io)?;
        self.read += line.as_ref().map_or(0, |(_, n)| *n);
        if self.read > self.limit {
            return Err(ReadError::TooLarge(self.limit as usize));
        }
        Ok(line.map(|(l, _)| l))
    }
}

#[cfg(test)]
mod line_tests {
    use super::*;

    #[test]
    fn a_long_line_is_dropped_and_the_next_read() {
        let text = format!("short\r\n{}\nlast", "x".repeat(100));
        let mut r = std::io::Cursor::new(text.into_bytes());
        assert_eq!(
            read_line(&mut r, 10).unwrap(),
            Some(Line::Text(b"short".to_vec()))
        );
        assert_eq!(read_line(&mut r, 10).unwrap(), Some(Line::TooLong(101)));
        let mut zero = std::io::Read::take(std::io::repeat(0), 1 << 30);
        let mut zero = std::io::BufReader::new(&mut zero);
        assert_eq!(read_line(&mut zero, 10).unwrap(), Some(Line::Endless));
        let mut r2 = std::io::Cursor::new(b"0123456789\r\n01234567890\n".to_vec());
        assert_eq!(
            read_line(&mut r2, 10).unwrap(),
            Some(Line::Text(b"0123456789".to_vec()))
        );
        assert_eq!(read_line(&mut r2, 10).unwrap(), Some(Line::TooLong(12)));
        assert_eq!(
            read_line(&mut r, 10).unwrap(),
            Some(Line::Text(b"last".to_vec()))
        );
        assert_eq!(read_line(&mut r, 10).unwrap(), None);
    }

    #[test]
    fn a_reader_stops_at_its_limit() {
        let mut r = LineReader::new(std::io::Cursor::new(b"ab\ncd\nef\n".to_vec()), 6);
        assert!(r.read_line(10).unwrap().is_some());
        assert!(r.read_line(10).unwrap().is_some());
        assert!(matches!(r.read_line(10), Err(ReadError::TooLarge(6))));
        let mut r = LineReader::new(std::io::Cursor::new(b"ab\ncd\n".to_vec()), 6);
        assert!(r.read_line(10).unwrap().is_some());
        assert!(r.read_line(10).unwrap().is_some());
        assert!(r.read_line(10).unwrap().is_none());
    }
}
