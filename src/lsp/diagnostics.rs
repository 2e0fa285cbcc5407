//! The errors of a script as LSP diagnostics: the code (`A005`), the
//! message, the range and the help of `arm check`, with the help and the
//! "more: `arm explain A005`" line in the message itself (every client shows
//! the message; few show related information).
//!
//! When the check stopped following the script (its budget, on a long
//! loop), a hint at the line says so: what follows is not checked there.
//!
//! An error inside a `use`d Rhai file (`Error::file`) is reported twice: on
//! that file's URI, at its place, so an editor that has the file open marks
//! the line; and on the script, at the `use` statement, saying where, with
//! the place in the file as related information, since the script is what
//! the user is checking.

use super::convert::Text;
use super::document::Analysis;
use super::uri;
use crate::diag::Error;
use crate::source::Span;
use lsp_types::{
    Diagnostic, DiagnosticRelatedInformation, DiagnosticSeverity, Location, NumberOrString, Range,
    Uri,
};
use std::path::Path;

/// What one analysis publishes: on the document, and on other files.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Published {
    pub local: Vec<Diagnostic>,
    pub foreign: Vec<(Uri, Diagnostic)>,
}

/// The message as `arm check` words it, then its help and the pointer to
/// the long explanation.
pub fn message(e: &Error) -> String {
    let mut m = e.message.clone();
    if let Some(h) = &e.help {
        m.push_str("\nhelp: ");
        m.push_str(h);
    }
    if let Some(n) = &e.note {
        m.push_str("\nnote: ");
        m.push_str(n);
    }
    m.push_str(&format!("\nmore: `arm explain {}`", e.code.id()));
    m
}

fn diagnostic(range: Range, e: &Error, message: String) -> Diagnostic {
    Diagnostic {
        range,
        severity: Some(DiagnosticSeverity::ERROR),
        code: Some(NumberOrString::String(e.code.id().to_string())),
        source: Some("arm".into()),
        message,
        ..Diagnostic::default()
    }
}

/// The hint at the line where the check stopped following the script.
fn stopped(a: &Analysis, line: usize, what: &str) -> Diagnostic {
    let l = line
        .saturating_sub(1)
        .min(a.text.line_count().saturating_sub(1));
    let (start, end) = a.text.line_range(l);
    let code = a.text.text[start..end].trim();
    let from = start + (a.text.text[start..end].len() - a.text.text[start..end].trim_start().len());
    let ratio = crate::compile::check::MAX_STEPS / super::document::LIMIT.steps;
    Diagnostic {
        range: a.text.range(Span::new(from, from + code.len())),
        severity: Some(DiagnosticSeverity::HINT),
        source: Some("arm".into()),
        message: format!(
            "the check followed {what} and stopped here: what follows is checked as it runs (the editor's budget; `arm check` follows {ratio} times as far)"
        ),
        ..Diagnostic::default()
    }
}

/// The diagnostics of an analysed document (of the text its last check
/// checked).
pub fn publish(a: &Analysis) -> Published {
    let mut out = Published::default();
    if let Some(c) = &a.checked
        && c.text == a.text.text
        && let Some((line, what)) = &c.stopped
    {
        out.local.push(stopped(a, *line, what));
    }
    for e in a.errors() {
        let span = e.span.unwrap_or_default();
        let Some((name, text)) = e.file.as_ref().filter(|(n, _)| !is_this(a, n)) else {
            out.local
                .push(diagnostic(a.text.range(span), e, message(e)));
            continue;
        };
        let file = Text::new(text.as_str());
        let place = file.position(span.start);
        let file_range = file.range(span);
        let file_uri = uri::from_path(Path::new(name));
        // On the script: at the `use` of that file.
        let at = a
            .symbols()
            .uses
            .iter()
            .find(|u| {
                u.file
                    .as_deref()
                    .is_some_and(|f| same_file(f, Path::new(name)))
            })
            .map_or(Span::default(), |u| u.stmt);
        // Named as the `use` names it: from the script's folder.
        let dir = super::document::folder(a.path.as_deref());
        let shown = Path::new(name)
            .strip_prefix(&dir)
            .unwrap_or(Path::new(name));
        let mut d = diagnostic(
            a.text.range(at),
            e,
            format!(
                "in {}:{}:{}: {}",
                shown.display(),
                place.line + 1,
                place.character + 1,
                message(e)
            ),
        );
        if let Some(u) = &file_uri {
            d.related_information = Some(vec![DiagnosticRelatedInformation {
                location: Location::new(u.clone(), file_range),
                message: e.message.clone(),
            }]);
            out.foreign
                .push((u.clone(), diagnostic(file_range, e, message(e))));
        }
        out.local.push(d);
    }
    out.local
        .sort_by_key(|d| (d.range.start.line, d.range.start.character));
    out
}

/// Whether an error's file is the document itself.
fn is_this(a: &Analysis, name: &str) -> bool {
    a.path
        .as_deref()
        .is_some_and(|p| same_file(p, Path::new(name)))
}

fn same_file(a: &Path, b: &Path) -> bool {
    a == b || matches!((a.canonicalize(), b.canonicalize()), (Ok(x), Ok(y)) if x == y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Arm;
    use crate::profile::Profile;

    #[test]
    fn code_range_and_help_as_arm_check_gives_them() {
        let arm = Arm::new(Profile::rm101());
        // Non-ASCII before the error: columns count UTF-16 units.
        let text = "print \"é𝑥\"; hmove dx=5\n";
        let a = super::super::document::analyse(text, "x.arm", None, &arm);
        let p = publish(&a);
        assert_eq!(p.local.len(), 1);
        let d = &p.local[0];
        assert_eq!(d.code, Some(NumberOrString::String("A005".into())));
        let e = &a.errors()[0];
        assert_eq!(d.range, a.text.range(e.span.unwrap()));
        let start = a.text.position(text.find("hmove").unwrap());
        assert_eq!(d.range.start, start);
        assert_eq!(start.character, 13);
        assert!(d.message.starts_with(&e.message));
        assert!(d.message.contains("\nhelp: "), "{}", d.message);
        assert!(d.message.ends_with("more: `arm explain A005`"));
    }
}
