//! A light reading of Rhai code for the editor: the names it uses (outside
//! strings and comments), its top-level `let`s, and the functions it
//! defines with their parameters and doc comments. The compiler parses Rhai
//! with Rhai itself (`compile::rhai::analyse`); this reading also works on
//! code that does not parse yet, while it is being typed, and the server
//! uses the compiler's own [`fn_definition`] to place a function.
//!
//! [`fn_definition`]: crate::compile::rhai::locate::fn_definition

use crate::compile::rhai::locate::fn_definition;

/// A word of the code: an identifier, its byte offset, and the brace depth
/// it stands at.
#[derive(Debug, Clone, PartialEq)]
pub struct Word<'a> {
    pub text: &'a str,
    pub at: usize,
    pub depth: usize,
}

/// A function the code defines.
#[derive(Debug, Clone, PartialEq)]
pub struct FnDef {
    pub name: String,
    pub params: Vec<String>,
    /// Byte offset of the name in the code.
    pub at: usize,
    /// Its `///` (or `//`) comment lines just above, without the slashes.
    pub doc: String,
}

/// The identifiers of some Rhai code, in order.
pub fn words(code: &str) -> Vec<Word<'_>> {
    let b = code.as_bytes();
    let mut out = vec![];
    let mut depth = 0usize;
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        match c {
            b'/' if b.get(i + 1) == Some(&b'/') => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
            }
            b'/' if b.get(i + 1) == Some(&b'*') => {
                i += 2;
                while i < b.len() && !(b[i] == b'*' && b.get(i + 1) == Some(&b'/')) {
                    i += 1;
                }
                i += 2;
            }
            b'"' | b'`' | b'\'' => {
                i += 1;
                while i < b.len() && b[i] != c {
                    if b[i] == b'\\' {
                        i += 1;
                    }
                    i += 1;
                }
                i += 1;
            }
            b'{' => {
                depth += 1;
                i += 1;
            }
            b'}' => {
                depth = depth.saturating_sub(1);
                i += 1;
            }
            _ if c.is_ascii_alphabetic() || c == b'_' => {
                let start = i;
                while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_') {
                    i += 1;
                }
                out.push(Word {
                    text: &code[start..i],
                    at: start,
                    depth,
                });
            }
            _ if c.is_ascii_digit() => {
                while i < b.len() && (b[i].is_ascii_alphanumeric() || b[i] == b'_' || b[i] == b'.')
                {
                    i += 1;
                }
            }
            _ => i += 1,
        }
    }
    out
}

/// The names of the top-level `let`s and `const`s, with their offsets.
pub fn top_lets(code: &str) -> Vec<(String, usize)> {
    let w = words(code);
    w.windows(2)
        .filter(|p| p[0].depth == 0 && (p[0].text == "let" || p[0].text == "const"))
        .map(|p| (p[1].text.to_string(), p[1].at))
        .collect()
}

/// The functions the code defines, in order.
pub fn functions(code: &str) -> Vec<FnDef> {
    let w = words(code);
    let mut out: Vec<FnDef> = vec![];
    for pair in w.windows(2) {
        if pair[0].text != "fn" || pair[0].depth != 0 {
            continue;
        }
        let name = pair[1].text;
        let after = code[pair[1].at + name.len()..].trim_start();
        if !after.starts_with('(') {
            continue;
        }
        // Where the compiler places it: the first definition of the name.
        let at = fn_definition(code, name)
            .filter(|a| !out.iter().any(|f| f.at == *a))
            .unwrap_or(pair[1].at);
        let close = after.find(')').unwrap_or(after.len());
        let params = after[1..close]
            .split(',')
            .map(|p| p.trim().to_string())
            .filter(|p| !p.is_empty())
            .collect();
        out.push(FnDef {
            name: name.to_string(),
            params,
            at,
            doc: doc_above(code, pair[0].at),
        });
    }
    out
}

/// The comment lines right above the line of `at`.
fn doc_above(code: &str, at: usize) -> String {
    let line_start = code[..at].rfind('\n').map_or(0, |i| i + 1);
    let mut lines: Vec<&str> = vec![];
    for l in code[..line_start].lines().rev() {
        let t = l.trim();
        let Some(rest) = t.strip_prefix("//") else {
            break;
        };
        lines.push(rest.strip_prefix('/').unwrap_or(rest).trim());
    }
    lines.reverse();
    lines.join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_skip_strings_and_comments() {
        let code = "let a = \"b c\"; // d\n/* e */ f(g) { h }";
        let w: Vec<(&str, usize)> = words(code).iter().map(|w| (w.text, w.depth)).collect();
        assert_eq!(w, [("let", 0), ("a", 0), ("f", 0), ("g", 0), ("h", 1)]);
        assert_eq!(
            top_lets("let x = 1; fn f() { let y = 2; }"),
            [("x".into(), 4)]
        );
    }

    #[test]
    fn functions_with_params_and_docs() {
        let code =
            "// not this\n\n/// Twice a.\n/// Really.\nfn twice(a) { a * 2 }\nfn pair( a , b ) { }";
        let f = functions(code);
        assert_eq!(f.len(), 2);
        assert_eq!(f[0].name, "twice");
        assert_eq!(f[0].params, ["a"]);
        assert_eq!(f[0].doc, "Twice a.\nReally.");
        assert_eq!(&code[f[0].at..f[0].at + 5], "twice");
        assert_eq!(f[1].params, ["a", "b"]);
        assert_eq!(f[1].doc, "");
    }
}
