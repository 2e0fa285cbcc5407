//! What the cursor is on: a statement of the table, one of its parameters
//! or words, a sensor, `pose`, a variable, a function (built in, or Rhai),
//! a keyword or a `use`. Hover, definition and references start here.

use super::document::{Analysis, contains};
use super::symbols::{RhaiFn, Use, Var};
use crate::lang::{self, ParamSpec, Positional, StatementSpec};
use crate::machine::{SENSORS, Sensor};
use crate::source::Span;
use crate::syntax::ast::{ExprKind, StmtKind};
use crate::value::Builtin;

/// The thing at a place in a script.
#[derive(Debug, Clone, Copy)]
pub enum Target<'a> {
    /// A statement of the table: the cursor on its name or its line.
    Statement {
        spec: &'static StatementSpec,
        stmt: Span,
    },
    Param {
        spec: &'static StatementSpec,
        param: &'static ParamSpec,
        stmt: Span,
    },
    Word {
        spec: &'static StatementSpec,
        word: &'static str,
    },
    Sensor(&'static Sensor),
    Pose,
    Var(&'a Var),
    Builtin(&'static (Builtin, &'static str, Option<usize>, &'static str)),
    Function(&'a RhaiFn),
    Keyword(&'static str),
    /// A statement of the language outside the table (`point`, `here`,
    /// `goto`): its word, with the usage the language gives it.
    Words {
        word: &'static str,
        usage: &'static str,
        stmt: Span,
    },
    Use(&'a Use),
}

/// The identifier around a byte offset (the cursor may stand just after it).
pub fn word_at(text: &str, offset: usize) -> Option<(Span, &str)> {
    let offset = crate::source::floor_char_boundary(text, offset);
    let is_word = |c: char| c.is_ascii_alphanumeric() || c == '_';
    let start = text[..offset]
        .char_indices()
        .rev()
        .take_while(|(_, c)| is_word(*c))
        .last()
        .map_or(offset, |(i, _)| i);
    let end = text[offset..]
        .char_indices()
        .find(|(_, c)| !is_word(*c))
        .map_or(text.len(), |(i, _)| offset + i);
    (end > start).then(|| (Span::new(start, end), &text[start..end]))
}

/// What is at a byte offset of an analysed script.
pub fn at(a: &Analysis, offset: usize) -> Option<Target<'_>> {
    let word = word_at(&a.text.text, offset);
    if let Some(v) = a.symbols().var_at(offset) {
        return Some(Target::Var(v));
    }
    if let Some(c) = a.symbols().calls.iter().find(|c| contains(c.span, offset)) {
        return a.symbols().function(&c.name).map(Target::Function);
    }
    if let Some(f) = a
        .symbols()
        .functions
        .iter()
        .find(|f| f.file.is_none() && contains(f.span, offset))
    {
        return Some(Target::Function(f));
    }
    let stmts = a.statements_at(offset);
    let w = word.map(|(_, w)| w);
    if let Some(s) = stmts.last() {
        match &s.kind {
            StmtKind::Command(c)
                if lang::find(&c.name.name).is_none() && contains(c.name.span, offset) =>
            {
                // A keyword statement read as a command (`goto a`).
                if let Some((word, usage)) =
                    lang::KEYWORD_USAGE.iter().find(|(w, _)| *w == c.name.name)
                {
                    return Some(Target::Words {
                        word,
                        usage,
                        stmt: s.span,
                    });
                }
            }
            StmtKind::Command(c) => {
                if let Some(spec) = lang::find(&c.name.name) {
                    if contains(c.name.span, offset) {
                        return Some(Target::Statement { spec, stmt: s.span });
                    }
                    for n in &c.named {
                        let on_value = contains(n.value.span, offset);
                        if (contains(n.key.span, offset) || on_value)
                            && let Some(param) = spec.param(&n.key.name)
                        {
                            // A sensor or function in the value: that.
                            if on_value && let Some(t) = simple(a, w) {
                                return Some(t);
                            }
                            return Some(Target::Param {
                                spec,
                                param,
                                stmt: s.span,
                            });
                        }
                    }
                    if let (Positional::Word(ws) | Positional::OptWord(ws), Some(first)) =
                        (spec.positional, c.positional.first())
                        && let ExprKind::Var(v) = &first.kind
                        && contains(first.span, offset)
                        && let Some(word) = ws.iter().find(|x| **x == v.as_str())
                    {
                        return Some(Target::Word { spec, word });
                    }
                    if let Some(t) = simple(a, w) {
                        return Some(t);
                    }
                    // Elsewhere on the statement's first line: the statement.
                    let line_end = a.text.text[s.span.start..]
                        .find('\n')
                        .map_or(a.text.text.len(), |i| s.span.start + i);
                    if offset <= line_end {
                        return Some(Target::Statement { spec, stmt: s.span });
                    }
                    return None;
                }
            }
            StmtKind::Use(_) => {
                if let Some(u) = a.symbols().uses.iter().find(|u| u.stmt == s.span) {
                    return Some(Target::Use(u));
                }
            }
            StmtKind::Rhai(_) => {
                // A call of a script's function inside a block.
                return w
                    .and_then(|w| a.symbols().function(w))
                    .map(Target::Function);
            }
            _ => {}
        }
    }
    simple(a, w)
}

/// A word that means the same everywhere: a sensor, `pose`, a keyword, a
/// function.
fn simple<'a>(a: &'a Analysis, w: Option<&str>) -> Option<Target<'a>> {
    let w = w?;
    if let Some(s) = SENSORS.iter().find(|s| s.name == w) {
        return Some(Target::Sensor(s));
    }
    if w == "pose" {
        return Some(Target::Pose);
    }
    if let Some(k) = lang::KEYWORDS.iter().find(|k| **k == w) {
        return Some(Target::Keyword(k));
    }
    if let Some(b) = Builtin::ALL.iter().find(|b| b.1 == w) {
        return Some(Target::Builtin(b));
    }
    a.symbols().function(w).map(Target::Function)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_around_the_cursor() {
        let t = "hmove dx=5";
        assert_eq!(word_at(t, 0).unwrap().1, "hmove");
        assert_eq!(word_at(t, 5).unwrap().1, "hmove");
        assert_eq!(word_at(t, 7).unwrap().1, "dx");
        assert_eq!(word_at(t, 999).unwrap().1, "5");
        assert!(word_at("a = b", 2).is_none());
        assert_eq!(word_at("é_x", 2).unwrap().1, "_x");
    }
}
