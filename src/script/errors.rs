//! Rhai runtime errors as armscript errors: the innermost error of a call
//! chain, located in the chunk whose code raised it (the `.arm` file or the
//! `use`d file), worded like the language's own, with the `.arm` line that
//! entered Rhai (the VM adds where the arm stopped). Limit trips and
//! cancellation are named as such.

use crate::compile::instr::Program;
use crate::compile::rhai::locate;
use crate::compile::rhai::sandbox::*;
use crate::diag::{Code, Error, Phase};
use rhai::EvalAltResult as E;
use std::collections::HashMap;

/// How Rhai was entered.
#[derive(Debug, Clone, Copy)]
pub(super) enum Entry<'a> {
    Block(usize),
    Call(&'a str),
}

/// What happened, without a place: (code, message, help).
pub(super) fn describe(inner: &E) -> (Code, String, Option<String>) {
    match inner {
        E::ErrorTooManyOperations(_) => (
            Code::Budget,
            format!("the Rhai code ran {MAX_OPERATIONS} operations without finishing"),
            Some(format!(
                "an endless loop? one block run or call may take at most {MAX_OPERATIONS} operations"
            )),
        ),
        E::ErrorStackOverflow(_) => (
            Code::Budget,
            format!("Rhai calls nested deeper than {MAX_CALL_LEVELS} levels"),
            Some("runaway recursion? every recursive function needs a case that stops".into()),
        ),
        E::ErrorDataTooLarge(what, _) => {
            let limit = if what.contains("string") {
                format!("a string may hold {MAX_STRING_SIZE} bytes")
            } else if what.contains("array") {
                format!("arrays may hold {MAX_ARRAY_SIZE} elements in all, nested ones counted")
            } else {
                format!("maps may hold {MAX_MAP_SIZE} properties in all, nested ones counted")
            };
            (
                Code::Budget,
                format!("Rhai data too large: {}", what.to_lowercase()),
                Some(limit),
            )
        }
        E::ErrorTooManyVariables(_) => (
            Code::Budget,
            format!("more than {MAX_VARIABLES} Rhai variables at once"),
            None,
        ),
        E::ErrorTooManyModules(_) | E::ErrorModuleNotFound(..) => (
            Code::Rhai,
            "Rhai modules are not available".into(),
            Some("load Rhai files with `use \"file.rhai\"` in the .arm script".into()),
        ),
        E::ErrorTerminated(v, _) if v.to_string() == super::api::OUT_OF_TIME => (
            Code::Budget,
            format!("the Rhai code computed for {MAX_SECONDS} s without finishing"),
            Some(format!(
                "one block run or call may compute for at most {MAX_SECONDS} s (time spent moving the arm does not count)"
            )),
        ),
        E::ErrorTerminated(v, _) if v.to_string() == super::api::RUN_BUDGET => (
            Code::Budget,
            format!("the Rhai code of this run took {MAX_RUN_OPERATIONS} operations in all"),
            Some(format!(
                "every block run and call of one run shares {MAX_RUN_OPERATIONS} operations: a loop that calls Rhai without end?"
            )),
        ),
        E::ErrorTerminated(..) => (
            Code::Cancelled,
            "the run was cancelled while Rhai was running".into(),
            None,
        ),
        E::ErrorFunctionNotFound(sig, _) => (
            Code::Rhai,
            format!("Rhai: function not found: {sig}"),
            Some(
                "armscript's Rhai has no file, time or system functions; docs/rhai.md lists what it can call"
                    .into(),
            ),
        ),
        E::ErrorRuntime(v, _) => (Code::Rhai, format!("Rhai: {v}"), None),
        other => {
            // Rhai's wording, without its own position (the caret shows it).
            let text = other.to_string();
            let text = text.rfind(" (line ").map_or(text.as_str(), |i| &text[..i]);
            (Code::Rhai, format!("Rhai: {text}"), None)
        }
    }
}

/// The thrown token of an error an API call raised.
fn token(inner: &E) -> Option<String> {
    match inner {
        E::ErrorRuntime(v, _) | E::ErrorTerminated(v, _) => Some(v.to_string()),
        _ => None,
    }
}

pub(super) struct Context<'a> {
    pub program: &'a Program,
    pub pc: usize,
    pub fn_chunk: &'a HashMap<String, usize>,
    /// The error behind a failed API call, if one failed.
    pub failed: Option<Error>,
}

/// The armscript error for a Rhai error.
pub(super) fn convert(e: &E, entry: Entry<'_>, cx: Context<'_>) -> Error {
    // The functions the error passed through, outermost first.
    let mut chain: Vec<&str> = match entry {
        Entry::Call(f) => vec![f],
        Entry::Block(_) => vec![],
    };
    let mut inner = e;
    while let E::ErrorInFunctionCall(name, _, err, _) = inner {
        if chain.last() != Some(&name.as_str()) {
            chain.push(name);
        }
        inner = err;
    }
    // The chunk whose code the innermost position is in.
    let chunk = chain
        .iter()
        .rev()
        .find_map(|f| cx.fn_chunk.get(*f).copied())
        .or(match entry {
            Entry::Block(i) => Some(i),
            Entry::Call(_) => None,
        });
    let failed = cx
        .failed
        .filter(|f| token(inner).as_deref() == Some(f.message.as_str()));
    let mut err = match failed {
        Some(mut f) => {
            // Its span points into the statement text, not into a file.
            f.span = None;
            f.file = None;
            f
        }
        None => {
            let (code, msg, help) = describe(inner);
            let mut err = Error::new(Phase::Runtime, code, msg);
            err.help = help;
            err
        }
    };
    let pos = inner.position();
    let p = cx.program;
    let mut notes: Vec<String> = err.help.take().into_iter().collect();
    let calls: Vec<String> = chain.iter().rev().map(|f| format!("`{f}`")).collect();
    match chunk.and_then(|i| p.rhai.get(i)) {
        Some(c) if !pos.is_none() => {
            err = locate::at(err, c, pos, &p.source);
            if !chain.is_empty() {
                notes.push(format!("in {}", calls.join(" ← ")));
            }
            if err.file.is_some() {
                let from = match entry {
                    Entry::Block(_) => "the `rhai` block".to_string(),
                    Entry::Call(_) => format!("`{}`", p.statement_text(cx.pc)),
                };
                notes.push(format!("called from line {}: {from}", p.line_of(cx.pc)));
            }
        }
        _ => {
            // No position inside Rhai (a limit tripped in a function called
            // from .arm): point at the call, and say where the function is.
            err = err.at(p.spans.get(cx.pc).copied().unwrap_or_default());
            if let Some(f) = chain.last() {
                notes.push(format!(
                    "in Rhai function {}{}",
                    calls.join(" ← "),
                    definition(p, cx.fn_chunk, f)
                ));
            }
        }
    }
    if notes.is_empty() {
        notes.push(
            "fix the Rhai code at the caret; `try { … } catch (e) { … }` handles an error you expect"
                .into(),
        );
    }
    err.help(notes.join("; "))
}

/// ", defined at FILE:LINE:COL" for a function, when it can be found.
fn definition(p: &Program, fn_chunk: &HashMap<String, usize>, f: &str) -> String {
    let Some(c) = fn_chunk.get(f).and_then(|i| p.rhai.get(*i)) else {
        return String::new();
    };
    let Some(at) = locate::fn_definition(&c.code, f) else {
        return String::new();
    };
    match &c.file {
        Some((n, t)) => {
            let (l, col) = crate::source::line_col(t, at);
            format!(", defined at {n}:{l}:{col}")
        }
        None => {
            let (l, col) = crate::source::line_col(&p.source, c.offset + at);
            format!(", defined on line {l}:{col}")
        }
    }
}
