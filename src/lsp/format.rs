//! `textDocument/formatting`, behind one function: the server formats with
//! [`FORMATTER`], `arm fmt`'s layout (`fmt::format_source`), and advertises
//! the capability because there is one (`None` would withdraw both the
//! capability and the answers).

use super::convert::Text;
use crate::diag::Error;
use lsp_types::TextEdit;

/// A formatter: the whole text in, the whole text formatted out, or the
/// error that stops it (a script that does not parse).
pub type Formatter = fn(&str) -> Result<String, Error>;

/// The formatter the server uses (`None`: it does not format).
pub const FORMATTER: Option<Formatter> = Some(crate::fmt::format_source);

/// The edits that format a document: none when it is formatted already,
/// else one edit replacing the whole text (editors keep the cursor and
/// folds by diffing it).
pub fn edits(text: &Text, format: Formatter) -> Result<Vec<TextEdit>, Error> {
    let formatted = format(&text.text)?;
    if formatted == text.text {
        return Ok(vec![]);
    }
    Ok(vec![TextEdit {
        range: text.whole(),
        new_text: formatted,
    }])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trim_lines(s: &str) -> Result<String, Error> {
        Ok(s.lines().map(|l| format!("{}\n", l.trim_end())).collect())
    }

    #[test]
    fn one_edit_for_the_whole_text_or_none() {
        let t = Text::new("home   \nturn 5\n");
        let e = edits(&t, trim_lines).unwrap();
        assert_eq!(e.len(), 1);
        assert_eq!(e[0].new_text, "home\nturn 5\n");
        assert_eq!(e[0].range, t.whole());
        assert!(edits(&Text::new("home\n"), trim_lines).unwrap().is_empty());
    }
}
