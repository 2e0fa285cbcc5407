//! Signature help for the statement being typed: its usage line from the
//! statement table, each parameter a part of that line, and the active one
//! the `key=` at the cursor (or `until` in a condition, or else the first
//! required parameter not given yet). A keyword statement (`let`, `if`, …)
//! shows its form.

use super::context::Typing;
use crate::lang::{self, KEYWORD_USAGE, Positional, StatementSpec};
use lsp_types::{
    Documentation, ParameterInformation, ParameterLabel, SignatureHelp, SignatureInformation,
};

/// UTF-16 offsets of a part of a label.
fn utf16(label: &str, start: usize, end: usize) -> [u32; 2] {
    let units = |s: &str| s.encode_utf16().count() as u32;
    [units(&label[..start]), units(&label[..end])]
}

/// Where each parameter stands in a statement's usage line, with its name
/// (`until` for the condition; the words joined by `|`).
pub fn parts(spec: &StatementSpec) -> Vec<(String, [u32; 2])> {
    let u = spec.usage;
    // A part ends at a space, a bracket or a bar.
    let end = |i: usize| u[i..].find([' ', ']', ')', '|']).map_or(u.len(), |n| i + n);
    let mut out = vec![];
    if let Positional::Word(ws) | Positional::OptWord(ws) = spec.positional {
        let joined = ws.join("|");
        if let Some(i) = u.find(&joined) {
            out.push((joined.clone(), utf16(u, i, i + joined.len())));
        }
    }
    for p in spec.params {
        // After a space, a bracket or a bar, so `to=` does not match in `x=`.
        let needle = format!("{}=", p.name);
        let at = [" ", "[", "(", "| "]
            .iter()
            .filter_map(|pre| u.find(&format!("{pre}{needle}")).map(|i| i + pre.len()))
            .min();
        if let Some(i) = at {
            out.push((p.name.to_string(), utf16(u, i, end(i))));
        }
    }
    let cond = "until <condition>";
    if spec.until
        && let Some(i) = u.find(cond)
    {
        out.push(("until".to_string(), utf16(u, i, i + cond.len())));
    }
    out
}

/// Signature help for the line before the cursor.
pub fn help(line_before: &str) -> Option<SignatureHelp> {
    let t = Typing::read(line_before);
    if t.quiet {
        return None;
    }
    let head = t.head()?;
    let Some(spec) = lang::find(head) else {
        let (_, usage) = KEYWORD_USAGE.iter().find(|(k, _)| *k == head)?;
        return Some(SignatureHelp {
            signatures: vec![SignatureInformation {
                label: usage.to_string(),
                documentation: None,
                parameters: None,
                active_parameter: None,
            }],
            active_signature: Some(0),
            active_parameter: None,
        });
    };
    let parts = parts(spec);
    let given = t.given_keys();
    let active_name: Option<String> = if t.in_condition() {
        Some("until".into())
    } else if let Some((k, _)) = t.value_of() {
        Some(k.to_string())
    } else {
        spec.params
            .iter()
            .find(|p| p.required && !given.contains(&p.name))
            .map(|p| p.name.to_string())
    };
    let active = active_name.and_then(|n| parts.iter().position(|(name, _)| *name == n));
    let parameters = parts
        .iter()
        .map(|(name, range)| ParameterInformation {
            label: ParameterLabel::LabelOffsets(*range),
            documentation: spec
                .param(name)
                .map(|p| Documentation::String(p.doc.to_string())),
        })
        .collect();
    Some(SignatureHelp {
        signatures: vec![SignatureInformation {
            label: spec.usage.to_string(),
            documentation: Some(Documentation::String(spec.summary.to_string())),
            parameters: Some(parameters),
            active_parameter: active.map(|i| i as u32),
        }],
        active_signature: Some(0),
        active_parameter: active.map(|i| i as u32),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn label_of(spec: &StatementSpec, r: [u32; 2]) -> String {
        // The usages are ASCII apart from `…`, which comes after the parts.
        let units: Vec<u16> = spec.usage.encode_utf16().collect();
        String::from_utf16(&units[r[0] as usize..r[1] as usize]).unwrap()
    }

    #[test]
    fn every_parameter_has_its_part_of_the_usage() {
        for spec in lang::STATEMENTS {
            let p = parts(spec);
            // `turn`'s usage shows `by=` only (`turn 10` is `to=`).
            for param in spec
                .params
                .iter()
                .filter(|x| spec.usage.contains(&format!("{}=", x.name)))
            {
                let (_, r) = p
                    .iter()
                    .find(|(n, _)| n == param.name)
                    .unwrap_or_else(|| panic!("{}: {}", spec.name, param.name));
                assert!(
                    label_of(spec, *r).starts_with(&format!("{}=", param.name)),
                    "{}: {}",
                    spec.name,
                    label_of(spec, *r)
                );
            }
        }
        let hmove = lang::find("hmove").unwrap();
        let p = parts(hmove);
        let to = p.iter().find(|(n, _)| n == "to").unwrap().1;
        assert_eq!(label_of(hmove, to), "to=<mm>");
    }

    #[test]
    fn the_active_parameter() {
        let h = help("hmove dx=").unwrap();
        let sig = &h.signatures[0];
        let active = sig.active_parameter.unwrap() as usize;
        let ParameterLabel::LabelOffsets(r) = sig.parameters.as_ref().unwrap()[active].label else {
            panic!()
        };
        assert_eq!(&sig.label[r[0] as usize..r[1] as usize], "dx=<mm>");
        let h = help("vmove up dz=2 max=3 until ").unwrap();
        let sig = &h.signatures[0];
        let ParameterLabel::LabelOffsets(r) =
            sig.parameters.as_ref().unwrap()[sig.active_parameter.unwrap() as usize].label
        else {
            panic!()
        };
        assert_eq!(
            &sig.label[r[0] as usize..r[1] as usize],
            "until <condition>"
        );
        assert!(help("let x = ").is_some());
        assert!(help("").is_none());
    }
}
