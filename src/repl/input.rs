//! Where a REPL input ends: a statement or block is complete when its braces
//! balance outside strings and comments, and its last line does not end in a
//! `\` continuation. Inside `rhai { … }` the Rhai lexicon applies (`//` and
//! `/* */` comments, `"…"` and `` `…` `` strings; `#` is not a comment there),
//! as in the grammar's `rhai_block`.

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Mode {
    Code,
    Str,
    Comment,
    Rhai,
    RhaiStr(char),
    RhaiLineComment,
    RhaiBlockComment,
}

/// What a scan of some text found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Scan {
    /// Braces opened and not closed (negative: more closed than opened).
    depth: i64,
    mode: Mode,
    /// Brace depth at which the open Rhai block started.
    rhai_base: Option<i64>,
}

fn scan(text: &str) -> Scan {
    let mut depth = 0i64;
    let mut mode = Mode::Code;
    let mut rhai_base: Option<i64> = None;
    // The last word in code, to recognise `rhai {`.
    let mut word = String::new();
    let mut last_word = String::new();
    let mut chars = text.chars().peekable();
    while let Some(c) = chars.next() {
        match mode {
            Mode::Code => {
                if c.is_ascii_alphanumeric() || c == '_' {
                    word.push(c);
                    continue;
                }
                if !word.is_empty() {
                    last_word = std::mem::take(&mut word);
                }
                match c {
                    '"' => mode = Mode::Str,
                    '#' => mode = Mode::Comment,
                    '{' => {
                        if last_word == "rhai" {
                            rhai_base = Some(depth);
                            mode = Mode::Rhai;
                        }
                        depth += 1;
                    }
                    '}' => depth -= 1,
                    _ => {}
                }
                if !c.is_whitespace() {
                    last_word.clear();
                }
            }
            Mode::Str => match c {
                '\\' => {
                    chars.next();
                }
                // A string cannot run over a line end: the parser reports it.
                '"' | '\n' => mode = Mode::Code,
                _ => {}
            },
            Mode::Comment => {
                if c == '\n' {
                    mode = Mode::Code;
                }
            }
            Mode::Rhai => match c {
                '"' | '`' => mode = Mode::RhaiStr(c),
                '/' if chars.peek() == Some(&'/') => mode = Mode::RhaiLineComment,
                '/' if chars.peek() == Some(&'*') => {
                    chars.next();
                    mode = Mode::RhaiBlockComment;
                }
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if Some(depth) == rhai_base {
                        rhai_base = None;
                        mode = Mode::Code;
                    }
                }
                _ => {}
            },
            Mode::RhaiStr(q) => match c {
                '\\' if q == '"' => {
                    chars.next();
                }
                _ if c == q => mode = Mode::Rhai,
                _ => {}
            },
            Mode::RhaiLineComment => {
                if c == '\n' {
                    mode = Mode::Rhai;
                }
            }
            Mode::RhaiBlockComment => {
                if c == '*' && chars.peek() == Some(&'/') {
                    chars.next();
                    mode = Mode::Rhai;
                }
            }
        }
    }
    Scan {
        depth,
        mode,
        rhai_base,
    }
}

/// True when the input can be compiled: braces balance (or close too many,
/// which the parser reports), and no Rhai block, Rhai string or `\` line
/// continuation is left open.
pub fn is_complete(text: &str) -> bool {
    let s = scan(text);
    if s.depth > 0 || s.rhai_base.is_some() {
        return false;
    }
    if matches!(s.mode, Mode::Code | Mode::Str) {
        let last = text.lines().last().unwrap_or("");
        let code = match comment_start(last) {
            Some(i) => &last[..i],
            None => last,
        };
        if code.trim_end().ends_with('\\') && s.mode == Mode::Code {
            return false;
        }
    }
    true
}

/// Where a `#` comment starts in one line of code, if it has one.
pub fn comment_start(line: &str) -> Option<usize> {
    let mut in_str = false;
    let mut escaped = false;
    for (i, c) in line.char_indices() {
        if in_str {
            match c {
                _ if escaped => escaped = false,
                '\\' => escaped = true,
                '"' => in_str = false,
                _ => {}
            }
        } else if c == '"' {
            in_str = true;
        } else if c == '#' {
            return Some(i);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn braces_outside_strings_and_comments() {
        assert!(is_complete("home"));
        assert!(is_complete(""));
        assert!(!is_complete("repeat 3 {"));
        assert!(!is_complete("repeat 3 {\n  hmove dx=5 count=1"));
        assert!(is_complete("repeat 3 {\n  hmove dx=5 count=1\n}"));
        assert!(is_complete("print \"{\""));
        assert!(is_complete("home # {"));
        assert!(!is_complete("if true { # }"));
        assert!(is_complete("if a { print 1 } else { print 2 }"));
        // Too many closing braces: complete, so the parser can say so.
        assert!(is_complete("}"));
    }

    #[test]
    fn rhai_blocks_use_rhai_comments_and_strings() {
        assert!(!is_complete("rhai {"));
        assert!(!is_complete("rhai { let m = #{ a: 1 };"));
        assert!(is_complete("rhai { let m = #{ a: 1 }; }"));
        assert!(!is_complete("rhai { let s = \"}\";"));
        assert!(is_complete("rhai { let s = \"}\"; }"));
        assert!(!is_complete("rhai { // }\n"));
        assert!(!is_complete("rhai { /* } */"));
        assert!(is_complete("rhai { /* } */ }"));
        assert!(!is_complete("rhai { let s = `a\n}"));
        assert!(is_complete("rhai { let s = `a\n}` }"));
        // `rhai` as part of a longer word is no Rhai block.
        assert!(is_complete("if myrhai { # }\n}"));
    }

    #[test]
    fn backslash_continues_a_line() {
        assert!(!is_complete("hmove z=-10 \\"));
        assert!(is_complete("hmove z=-10 \\\n dx=5 count=1"));
        assert!(is_complete("home # a comment \\"));
    }

    #[test]
    fn comments_are_found_outside_strings() {
        assert_eq!(comment_start("home # x"), Some(5));
        assert_eq!(comment_start("print \"#\" # x"), Some(10));
        assert_eq!(comment_start("print \"a\\\"#\""), None);
    }
}
