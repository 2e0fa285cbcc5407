//! Rhai positions (line, column in characters, relative to a chunk's code) as
//! byte spans in the file the chunk came from: the `.arm` script for an
//! inline block (its code starts at `RhaiChunk::offset`), or the `use`d file.

use crate::compile::instr::RhaiChunk;
use crate::diag::Error;
use crate::source::Span;
use rhai::Position;

/// Byte offset in `code` of a Rhai position (1-based line and column).
pub fn offset_in(code: &str, pos: Position) -> Option<usize> {
    let (line, col) = (pos.line()?, pos.position().unwrap_or(1));
    let mut start = 0;
    for _ in 1..line {
        start += code[start..].find('\n')? + 1;
    }
    let rest = &code[start..];
    let within = rest
        .char_indices()
        .nth(col.saturating_sub(1))
        .map_or(rest.len(), |(i, _)| i);
    Some(start + within)
}

/// The span of the token at a byte offset: a word, a number or one character.
pub fn token_span(text: &str, at: usize) -> Span {
    let at = at.min(text.len());
    let rest = &text[at..];
    let word = rest
        .char_indices()
        .find(|(_, c)| !(c.is_alphanumeric() || *c == '_' || *c == '.'))
        .map_or(rest.len(), |(i, _)| i);
    let len = if word > 0 {
        word
    } else {
        rest.chars().next().map_or(0, char::len_utf8)
    };
    Span::new(at, at + len)
}

/// The text of the file a chunk came from.
fn file_text<'a>(chunk: &'a RhaiChunk, script: &'a str) -> &'a str {
    chunk.file.as_ref().map_or(script, |f| f.1.as_str())
}

/// The span in the chunk's file of a byte offset within its code.
pub fn file_span(chunk: &RhaiChunk, within: usize, script: &str) -> Span {
    token_span(file_text(chunk, script), chunk.offset + within)
}

/// Point an error at a Rhai position in a chunk (its file, with a caret).
/// Without a position the error is left as it is.
pub fn at(err: Error, chunk: &RhaiChunk, pos: Position, script: &str) -> Error {
    let Some(within) = offset_in(&chunk.code, pos) else {
        return err;
    };
    in_chunk(err.at(file_span(chunk, within, script)), chunk)
}

/// Point an error into the chunk's file when that is not the script.
pub fn in_chunk(err: Error, chunk: &RhaiChunk) -> Error {
    match &chunk.file {
        Some((name, text)) => err.in_file(name.clone(), text.clone()),
        None => err,
    }
}

/// The 1-based line in the chunk's own file of a Rhai position.
pub fn file_line(chunk: &RhaiChunk, pos: Position, script: &str) -> Option<usize> {
    let within = offset_in(&chunk.code, pos)?;
    Some(crate::source::line_col(file_text(chunk, script), chunk.offset + within).0)
}

/// Where `fn name` is defined in a chunk's code (byte offset of `name`).
pub fn fn_definition(code: &str, name: &str) -> Option<usize> {
    let mut from = 0;
    while let Some(i) = code[from..].find("fn ") {
        let at = from + i;
        let after = code[at + 3..].trim_start();
        let name_at = code.len() - after.len();
        let boundary = at == 0 || !code[..at].ends_with(|c: char| c.is_alphanumeric() || c == '_');
        if boundary && after.starts_with(name) && after[name.len()..].trim_start().starts_with('(')
        {
            return Some(name_at);
        }
        from = at + 3;
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn positions_map_to_bytes() {
        let code = "let a = 1;\n  let é = x;\n";
        assert_eq!(offset_in(code, Position::new(1, 5)), Some(4));
        // Columns count characters: `é` is one column and two bytes.
        assert_eq!(offset_in(code, Position::new(2, 9)), Some(20));
        assert_eq!(&code[20..21], "=");
        assert_eq!(offset_in(code, Position::NONE), None);
    }

    #[test]
    fn tokens_and_definitions() {
        let t = "x = foo_bar(1)";
        assert_eq!(token_span(t, 4), Span::new(4, 11));
        assert_eq!(token_span(t, 11), Span::new(11, 12));
        let code = "fn fit(a) { 1 }\nfn  fit_line (a, b) { 2 }";
        assert_eq!(fn_definition(code, "fit_line"), Some(20));
        assert_eq!(fn_definition(code, "fit"), Some(3));
        assert_eq!(fn_definition(code, "nope"), None);
    }
}
