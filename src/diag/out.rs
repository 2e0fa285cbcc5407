//! Standard output, every write checked, and files written atomically
//! ([`AtomicFile`]). On standard output a closed pipe (the reader went
//! away, as with `arm run … | head -2`) ends the program quietly
//! ([`Phase::Closed`], as `cat` ends), any other failure (a full disk,
//! `/dev/full`) is A020, exit 74. Every command writes its standard output
//! through here, so no write failure is ignored or panics.

use super::{Code, Error, Phase};
use std::io::{self, Write};

/// The error for a failed write of `what` ("the trace", "the plot", …).
pub fn error(e: &io::Error, what: &str) -> Error {
    if e.kind() == io::ErrorKind::BrokenPipe {
        Error::new(
            Phase::Closed,
            Code::Io,
            format!("standard output closed while writing {what}"),
        )
    } else {
        Error::new(
            Phase::Io,
            Code::Io,
            format!("cannot write {what} to standard output: {e}"),
        )
        .help("standard output could not be written (a full disk or device?)")
    }
}

/// Write `text` (all of it) to standard output and flush it.
pub fn print(text: &str, what: &str) -> Result<(), Error> {
    let mut o = io::stdout().lock();
    o.write_all(text.as_bytes())
        .and_then(|()| o.flush())
        .map_err(|e| error(&e, what))
}

/// Whether an error is the quiet end of a closed standard output.
pub fn is_closed(e: &Error) -> bool {
    e.phase == Phase::Closed
}

/// A file written whole or not at all: the bytes go to a temporary file in
/// the same folder, which replaces `path` (a rename) only when complete, so
/// a reader, or a second run writing the same file, never sees a torn one.
pub struct AtomicFile {
    path: std::path::PathBuf,
    /// None: `path` is not a regular file (a device, a pipe), written as it is.
    tmp: Option<std::path::PathBuf>,
    file: Option<io::BufWriter<std::fs::File>>,
}

impl AtomicFile {
    pub fn create(path: &std::path::Path) -> io::Result<AtomicFile> {
        use std::sync::atomic::{AtomicU64, Ordering};
        static N: AtomicU64 = AtomicU64::new(0);
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => std::path::PathBuf::from("."),
        };
        let name = path
            .file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
        if std::fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir()) {
            let file = std::fs::OpenOptions::new().write(true).open(path)?;
            return Ok(AtomicFile {
                path: path.to_path_buf(),
                tmp: None,
                file: Some(io::BufWriter::new(file)),
            });
        }
        let n = N.fetch_add(1, Ordering::Relaxed);
        let tmp = dir.join(format!(".{name}.{}-{n}.tmp", std::process::id()));
        let file = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)?;
        Ok(AtomicFile {
            path: path.to_path_buf(),
            tmp: Some(tmp),
            file: Some(io::BufWriter::new(file)),
        })
    }

    /// Flush, sync and move it into place.
    pub fn commit(mut self) -> io::Result<()> {
        let Some(w) = self.file.take() else {
            return Ok(());
        };
        let f = w.into_inner().map_err(|e| e.into_error())?;
        match self.tmp.take() {
            Some(tmp) => {
                let done = f
                    .sync_all()
                    .and_then(|()| std::fs::rename(&tmp, &self.path));
                if done.is_err() {
                    let _ = std::fs::remove_file(&tmp);
                }
                done
            }
            None => Ok(()),
        }
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match &mut self.file {
            Some(f) => f.write(buf),
            None => Err(io::Error::other("the file was committed")),
        }
    }
    fn flush(&mut self) -> io::Result<()> {
        match &mut self.file {
            Some(f) => f.flush(),
            None => Ok(()),
        }
    }
}

impl Drop for AtomicFile {
    /// Not committed (an error on the way): the temporary file goes.
    fn drop(&mut self) {
        if self.file.take().is_some()
            && let Some(tmp) = &self.tmp
        {
            let _ = std::fs::remove_file(tmp);
        }
    }
}

/// Write `bytes` to `path` atomically ([`AtomicFile`]).
pub fn write_atomic(path: &std::path::Path, bytes: &[u8]) -> io::Result<()> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes)?;
    f.commit()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dir(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("armscript-out-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_file_is_replaced_whole_or_not_at_all() {
        let d = dir("atomic");
        let p = d.join("t.csv");
        std::fs::write(&p, "old\n").unwrap();
        // Half written, then abandoned (an error on the way): the old file stays.
        let mut f = AtomicFile::create(&p).unwrap();
        f.write_all(b"new, half").unwrap();
        f.flush().unwrap();
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            "old\n",
            "not yet in place"
        );
        drop(f);
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old\n");
        write_atomic(&p, b"new\n").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new\n");
        let left: Vec<_> = std::fs::read_dir(&d)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(
            left,
            [std::ffi::OsString::from("t.csv")],
            "no temporary file left"
        );
    }

    #[test]
    fn a_device_is_written_as_it_is() {
        write_atomic(std::path::Path::new("/dev/null"), b"x").unwrap();
        assert!(write_atomic(std::path::Path::new("/dev/full"), b"x").is_err());
    }
}
