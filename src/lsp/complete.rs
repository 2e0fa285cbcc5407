//! Completion, from where the cursor is in the statement being typed
//! ([`Typing`]): at a statement's start, the statements of the table and
//! the keywords; after a statement's name, the parameters it still lacks
//! (`dx=`), its words (`up`, `down`, `open`) and `until`; after `until`,
//! the sensors; in a value, the variables and `param`s declared before the
//! cursor, the built-in and Rhai functions, the sensors and `pose`; after
//! `pose.` or a result's name or a point's and `.`, its fields; after
//! `goto`, the points; after `use` and inside its string, the Rhai files
//! beside the script.

use super::context::Typing;
use super::document::{Analysis, folder};
use super::fields;
use super::symbols::{Decl, is_point_word};
use crate::kinematics::Arm;
use crate::lang::{self, KEYWORD_USAGE, Positional, STATEMENTS, StatementSpec};
use crate::machine::SENSORS;
use crate::source::Span;
use crate::value::Builtin;
use lsp_types::{
    CompletionItem, CompletionItemKind, CompletionTextEdit, Documentation, MarkupContent,
    MarkupKind, TextEdit,
};
use std::path::Path;

fn item(label: &str, kind: CompletionItemKind, detail: &str, doc: &str) -> CompletionItem {
    CompletionItem {
        label: label.to_string(),
        kind: Some(kind),
        detail: (!detail.is_empty()).then(|| detail.to_string()),
        documentation: (!doc.is_empty()).then(|| {
            Documentation::MarkupContent(MarkupContent {
                kind: MarkupKind::Markdown,
                value: doc.to_string(),
            })
        }),
        ..CompletionItem::default()
    }
}

/// The completions at a byte offset.
pub fn complete(a: &Analysis, offset: usize, arm: &Arm) -> Vec<CompletionItem> {
    let pos = a.text.position(offset);
    let (line_start, line_end) = a.text.line_range(pos.line as usize);
    let offset = offset.clamp(line_start, line_end);
    let before = &a.text.text[line_start..offset];
    if let Some(items) = in_use_string(a, before, offset, line_end) {
        return items;
    }
    let t = Typing::read_line(before, &a.text.text[offset..line_end]);
    if t.quiet {
        return vec![];
    }
    let Some(head) = t.head() else {
        return statement_start(a, offset);
    };
    // `goto NAME`: a point (whether or not the table has the statement).
    if is_point_word(head) && a.symbols().var(head).is_none() {
        return match head {
            "goto" if t.words.len() == 2 => points(a, offset),
            _ => vec![],
        };
    }
    if let Some(spec) = lang::find(head) {
        if t.previous() == Some("->") {
            return vec![];
        }
        if t.in_condition() {
            return condition(&t);
        }
        if let Some(value) = t.in_value() {
            return value_items(a, offset, value, arm);
        }
        // `fail <message>`, `speed <n>`: a value.
        if matches!(spec.positional, Positional::Message | Positional::Value(_)) {
            return value_items(a, offset, &t.partial, arm);
        }
        return statement_rest(spec, &t);
    }
    match head {
        "use" => rhai_files(a, &t),
        "let" | "param" if t.words.len() == 2 => vec![],
        "report" if t.value_of().is_none() => vec![],
        "report" => value_items(a, offset, t.value_of().map_or("", |(_, v)| v), arm),
        _ => value_items(a, offset, &t.partial, arm),
    }
}

/// The points taught before a byte offset.
fn points(a: &Analysis, offset: usize) -> Vec<CompletionItem> {
    a.symbols()
        .declared_before(offset)
        .filter(|v| matches!(v.decl, Some(Decl::Point { .. })))
        .map(|v| {
            let line = v
                .declaration()
                .map_or(0, |d| a.text.position(d.span.start).line + 1);
            item(
                &v.name,
                CompletionItemKind::CONSTANT,
                &format!("point, line {line}"),
                "",
            )
        })
        .collect()
}

/// Inside the string of `use "…"`: the Rhai files, each replacing what is
/// typed of the path and the closing quote, if there is one.
fn in_use_string(
    a: &Analysis,
    before: &str,
    offset: usize,
    line_end: usize,
) -> Option<Vec<CompletionItem>> {
    let rest = before.trim_start().strip_prefix("use")?;
    let typed = rest.trim_start().strip_prefix('"')?;
    if !rest.starts_with([' ', '\t']) || typed.contains(['"', '#']) {
        return None;
    }
    let start = offset - typed.len();
    let after = &a.text.text[offset..line_end];
    let end = match after.find('"') {
        Some(i) if !after[..i].contains(char::is_whitespace) => offset + i + 1,
        _ => offset,
    };
    let range = a.text.range(Span::new(start, end));
    let mut files = vec![];
    collect_rhai(&folder(a.path.as_deref()), Path::new(""), 0, &mut files);
    files.sort();
    Some(
        files
            .iter()
            .map(|f| {
                let mut i = item(f, CompletionItemKind::FILE, "Rhai file", "");
                i.text_edit = Some(CompletionTextEdit::Edit(TextEdit::new(
                    range,
                    format!("{f}\""),
                )));
                i
            })
            .collect(),
    )
}

/// At the start of a statement.
fn statement_start(a: &Analysis, offset: usize) -> Vec<CompletionItem> {
    let mut out: Vec<CompletionItem> = STATEMENTS
        .iter()
        .map(|s| item(s.name, CompletionItemKind::FUNCTION, s.usage, s.summary))
        .collect();
    // The keyword statements, as the language lists them (the table's are above).
    for (k, usage) in KEYWORD_USAGE.iter().filter(|(k, _)| *k != "else") {
        if lang::find(k).is_none() {
            out.push(item(k, CompletionItemKind::KEYWORD, usage, ""));
        }
    }
    // `name = …` sets a variable declared before.
    for v in a.symbols().declared_before(offset) {
        let mut i = item(
            &v.name,
            CompletionItemKind::VARIABLE,
            "set it: name = …",
            "",
        );
        i.insert_text = Some(format!("{} = ", v.name));
        out.push(i);
    }
    out
}

/// After `until`: the sensors and the logical words.
fn condition(t: &Typing) -> Vec<CompletionItem> {
    let mut out: Vec<CompletionItem> = SENSORS
        .iter()
        .map(|s| item(s.name, CompletionItemKind::CONSTANT, "sensor", s.doc))
        .collect();
    let after_sensor = t
        .previous()
        .is_some_and(|w| SENSORS.iter().any(|s| s.name == w));
    let words: &[&str] = if after_sensor {
        &["and", "or", "->", "else"]
    } else {
        &["not"]
    };
    for w in words {
        out.push(item(w, CompletionItemKind::KEYWORD, "", ""));
    }
    out
}

/// After a statement's name: what it still lacks.
fn statement_rest(spec: &'static StatementSpec, t: &Typing) -> Vec<CompletionItem> {
    let given = t.given_keys();
    let words_given = t
        .before()
        .iter()
        .skip(1)
        .chain(&t.after)
        .any(|w| ws_contains(spec, w));
    let mut out = vec![];
    if let Positional::Word(ws) | Positional::OptWord(ws) = spec.positional
        && !words_given
    {
        for w in ws {
            let mut i = item(w, CompletionItemKind::ENUM_MEMBER, spec.usage, "");
            i.sort_text = Some(format!("0{w}"));
            out.push(i);
        }
    }
    let bound_given = spec.one_of.iter().any(|k| given.contains(k));
    for p in spec.params {
        if given.contains(&p.name) || (bound_given && spec.one_of.contains(&p.name)) {
            continue;
        }
        let key = format!("{}=", p.name);
        let unit = p.unit.suffix().trim();
        let detail = format!(
            "{}{}",
            if p.required { "required" } else { "optional" },
            if unit.is_empty() {
                String::new()
            } else {
                format!(", {unit}")
            }
        );
        let mut i = item(&key, CompletionItemKind::PROPERTY, &detail, p.doc);
        i.insert_text = Some(key.clone());
        i.filter_text = Some(p.name.to_string());
        // Required ones first, then the bounds, then the rest.
        let rank = if p.required {
            1
        } else if spec.one_of.contains(&p.name) {
            2
        } else {
            3
        };
        i.sort_text = Some(format!("{rank}{}", p.name));
        out.push(i);
    }
    if spec.until && !t.has_until() {
        let mut i = item(
            "until",
            CompletionItemKind::KEYWORD,
            "until <condition>",
            "stop at the first motor step the sensor condition holds",
        );
        i.sort_text = Some("4until".into());
        out.push(i);
    }
    out.sort_by(|a, b| a.sort_text.cmp(&b.sort_text));
    out
}

/// Whether a word is one of a statement's positional words.
fn ws_contains(spec: &StatementSpec, w: &str) -> bool {
    match spec.positional {
        Positional::Word(ws) | Positional::OptWord(ws) => ws.contains(&w),
        _ => false,
    }
}

/// In a value: names, functions, sensors, `pose`; or fields after `.`.
fn value_items(a: &Analysis, offset: usize, partial: &str, arm: &Arm) -> Vec<CompletionItem> {
    // The expression's last operand, for `pose.` and `s.`.
    let operand = partial
        .rsplit(|c: char| !(c.is_ascii_alphanumeric() || c == '_' || c == '.'))
        .next()
        .unwrap_or("");
    if let Some((base, _)) = operand.rsplit_once('.') {
        let fields = if base == "pose" {
            fields::pose(arm)
        } else {
            match a
                .symbols()
                .var_in(base, offset)
                .and_then(|v| v.decl.as_ref())
            {
                Some(Decl::Bind(stmt)) => lang::find(stmt)
                    .map(|s| fields::result(s.kind, arm))
                    .unwrap_or_default(),
                Some(Decl::Point { .. }) => fields::point(arm),
                _ => vec![],
            }
        };
        return fields
            .iter()
            .map(|f| item(f, CompletionItemKind::FIELD, base, ""))
            .collect();
    }
    let mut out = vec![];
    for v in a.symbols().declared_before(offset) {
        let detail = match &v.decl {
            Some(Decl::Param { .. }) => "param".to_string(),
            Some(Decl::Bind(s)) => format!("the result of `{s}`"),
            Some(Decl::Rhai) => "set in a `rhai` block".to_string(),
            Some(Decl::Point { .. }) => "point".to_string(),
            Some(Decl::Loop) => "loop variable".to_string(),
            Some(Decl::ProcParam(p)) => format!("parameter of `{p}`"),
            Some(Decl::Let) | None => "variable".to_string(),
        };
        out.push(item(&v.name, CompletionItemKind::VARIABLE, &detail, ""));
    }
    out.push(item(
        "pose",
        CompletionItemKind::VARIABLE,
        "where the arm is now",
        "",
    ));
    for b in Builtin::ALL {
        out.push(item(b.1, CompletionItemKind::FUNCTION, "built-in", b.3));
    }
    out.push(item(
        "defined",
        CompletionItemKind::FUNCTION,
        "defined(name)",
        "whether a variable has a value (a `param` not given has none)",
    ));
    for f in &a.symbols().functions {
        let sig = format!("fn {}({})", f.name, f.params.join(", "));
        out.push(item(&f.name, CompletionItemKind::FUNCTION, &sig, &f.doc));
    }
    for s in SENSORS {
        out.push(item(s.name, CompletionItemKind::CONSTANT, "sensor", s.doc));
    }
    for w in ["and", "or", "not", "true", "false"] {
        out.push(item(w, CompletionItemKind::KEYWORD, "", ""));
    }
    out
}

/// After `use`: the `.rhai` files in the script's folder and below it.
fn rhai_files(a: &Analysis, t: &Typing) -> Vec<CompletionItem> {
    let dir = folder(a.path.as_deref());
    let mut files = vec![];
    collect_rhai(&dir, Path::new(""), 0, &mut files);
    files.sort();
    let quoted = t.partial.starts_with('"');
    files
        .iter()
        .map(|f| {
            let mut i = item(f, CompletionItemKind::FILE, "Rhai file", "");
            i.insert_text = Some(if quoted {
                format!("{f}\"")
            } else {
                format!("\"{f}\"")
            });
            i
        })
        .collect()
}

fn collect_rhai(dir: &Path, rel: &Path, depth: usize, out: &mut Vec<String>) {
    let Ok(entries) = std::fs::read_dir(dir.join(rel)) else {
        return;
    };
    for e in entries.flatten().take(500) {
        let name = rel.join(e.file_name());
        let Ok(kind) = e.file_type() else { continue };
        if kind.is_dir() && depth < 2 {
            collect_rhai(dir, &name, depth + 1, out);
        } else if name.extension().is_some_and(|x| x == "rhai") {
            out.push(name.to_string_lossy().replace('\\', "/"));
        }
    }
}
