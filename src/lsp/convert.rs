//! Byte offsets ↔ LSP positions. armscript's spans are byte ranges; the
//! protocol counts lines from 0 and columns in UTF-16 code units (the
//! default `positionEncoding`, and the only one every client speaks). A
//! [`Text`] holds a document with its [`LineIndex`], so each conversion is
//! a binary search for the line and a walk along that line only. Positions
//! past a line's end or past the last line are clamped, never refused: a
//! client may send anything.

use crate::source::{LineIndex, Span, floor_char_boundary};
use lsp_types::{Position, Range};

/// A document's text and where its lines start.
#[derive(Debug, Clone, Default)]
pub struct Text {
    pub text: String,
    pub lines: LineIndex,
}

impl Text {
    pub fn new(text: impl Into<String>) -> Text {
        let text = text.into();
        let lines = LineIndex::new(&text);
        Text { text, lines }
    }

    /// Number of lines (a text ending in a newline has an empty last line).
    pub fn line_count(&self) -> usize {
        self.lines.line(self.text.len())
    }

    /// Byte range of a 0-based line, without its line break.
    pub fn line_range(&self, line: usize) -> (usize, usize) {
        let len = self.text.len();
        let start = self.lines.line_start(line + 1).min(len);
        let next = self.lines.line_start(line + 2).min(len);
        let mut end = if next > start && self.text.as_bytes()[next - 1] == b'\n' {
            next - 1
        } else {
            next
        };
        if end > start && self.text.as_bytes()[end - 1] == b'\r' {
            end -= 1;
        }
        (start, end.max(start))
    }

    /// The text of a 0-based line.
    pub fn line_text(&self, line: usize) -> &str {
        let (s, e) = self.line_range(line);
        &self.text[s..e]
    }

    /// The LSP position of a byte offset (clamped to the text, and back to
    /// a character boundary).
    pub fn position(&self, offset: usize) -> Position {
        let offset = floor_char_boundary(&self.text, offset);
        let line = self.lines.line(offset) - 1;
        let start = self.lines.line_start(line + 1).min(offset);
        let col: usize = self.text[start..offset].chars().map(char::len_utf16).sum();
        Position::new(line as u32, col as u32)
    }

    /// The byte offset of an LSP position; a column past the line's end is
    /// the end, a line past the last is the end of the text, and a column in
    /// the middle of a surrogate pair is the start of its character.
    pub fn offset(&self, pos: Position) -> usize {
        let line = pos.line as usize;
        if line >= self.line_count() {
            return self.text.len();
        }
        let (start, end) = self.line_range(line);
        let mut units = 0usize;
        for (i, c) in self.text[start..end].char_indices() {
            let next = units + c.len_utf16();
            if next > pos.character as usize {
                return start + i;
            }
            units = next;
        }
        end
    }

    /// The LSP range of a byte span.
    pub fn range(&self, span: Span) -> Range {
        let start = self.position(span.start);
        let end = self.position(span.end.max(span.start));
        Range::new(start, end)
    }

    /// The byte span of an LSP range (ends before starts are swapped).
    pub fn span(&self, range: Range) -> Span {
        let a = self.offset(range.start);
        let b = self.offset(range.end);
        Span::new(a.min(b), a.max(b))
    }

    /// The range of the whole text.
    pub fn whole(&self) -> Range {
        Range::new(Position::new(0, 0), self.position(self.text.len()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_count_utf16_units() {
        // `é` is 2 bytes and 1 unit; `𝑥` is 4 bytes and 2 units.
        let t = Text::new("home\nlet é = 𝑥 + 1\nturn 5");
        let off = t.text.find('+').unwrap();
        assert_eq!(t.position(off), Position::new(1, 11));
        assert_eq!(t.offset(Position::new(1, 11)), off);
        assert_eq!(t.position(t.text.find('𝑥').unwrap()), Position::new(1, 8));
        // Inside the surrogate pair: the character's start.
        assert_eq!(t.offset(Position::new(1, 9)), t.text.find('𝑥').unwrap());
        for off in 0..=t.text.len() {
            if t.text.is_char_boundary(off) {
                assert_eq!(t.offset(t.position(off)), off, "offset {off}");
            }
        }
    }

    #[test]
    fn positions_past_the_end_are_clamped() {
        let t = Text::new("home\r\nturn 5\n");
        assert_eq!(t.offset(Position::new(0, 99)), 4);
        assert_eq!(t.offset(Position::new(1, 99)), 12);
        assert_eq!(t.offset(Position::new(2, 3)), 13);
        assert_eq!(t.offset(Position::new(99, 0)), 13);
        assert_eq!(t.position(999), Position::new(2, 0));
        assert_eq!(t.line_text(0), "home");
        assert_eq!(t.line_text(7), "");
        assert_eq!(Text::new("").offset(Position::new(3, 3)), 0);
        // Inside a two-byte character: back to its start.
        let u = Text::new("é");
        assert_eq!(u.position(1), Position::new(0, 0));
    }
}
