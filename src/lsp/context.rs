//! Where the cursor is in the statement being typed, read from the text of
//! its line before the cursor (the script often does not parse while it is
//! typed, so completion and signature help do not wait for an AST): the
//! statement's first word, the `key=` parameters already given, whether
//! the cursor is after `until`, after `=`, after `->`, after `.`.

/// The statement before the cursor.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Typing {
    /// The statement's text up to the cursor (after the last `;`, `{`, `}`).
    pub fragment: String,
    /// Its whitespace-separated words, the one being typed last.
    pub words: Vec<String>,
    /// The word being typed ("" after a space).
    pub partial: String,
    /// Inside a comment or a string: nothing to offer.
    pub quiet: bool,
    /// The words of the statement after the cursor (the rest of its line).
    pub after: Vec<String>,
}

impl Typing {
    /// Read the line before the cursor.
    pub fn read(line_before: &str) -> Typing {
        let mut start = 0;
        let mut in_str = false;
        let mut quiet = false;
        let b = line_before.as_bytes();
        let mut i = 0;
        while i < b.len() {
            match b[i] {
                b'\\' if in_str => i += 1,
                b'"' => in_str = !in_str,
                b'#' if !in_str => {
                    quiet = true;
                    break;
                }
                b';' | b'{' | b'}' if !in_str => start = i + 1,
                _ => {}
            }
            i += 1;
        }
        let fragment = line_before[start.min(line_before.len())..]
            .trim_start()
            .to_string();
        let mut words: Vec<String> = fragment.split_whitespace().map(str::to_string).collect();
        let partial = if fragment.is_empty() || fragment.ends_with(char::is_whitespace) {
            words.push(String::new());
            String::new()
        } else {
            words.last().cloned().unwrap_or_default()
        };
        Typing {
            fragment,
            words,
            partial,
            quiet: quiet || in_str,
            after: vec![],
        }
    }

    /// Read the line around the cursor: before it, and the rest of the
    /// statement after it (up to `;`, `{`, `#`), whose parameters count as
    /// given too.
    pub fn read_line(before: &str, after: &str) -> Typing {
        let mut t = Typing::read(before);
        let rest = after.split([';', '{', '#', '"']).next().unwrap_or("");
        // The rest of the word being typed is not a word of its own.
        let rest = if t.partial.is_empty() {
            rest
        } else {
            rest.trim_start_matches(|c: char| !c.is_whitespace())
        };
        t.after = rest.split_whitespace().map(str::to_string).collect();
        t
    }

    /// The statement's first word, when the cursor is past it.
    pub fn head(&self) -> Option<&str> {
        (self.words.len() > 1).then(|| self.words[0].as_str())
    }

    /// The words before the one being typed.
    pub fn before(&self) -> &[String] {
        &self.words[..self.words.len().saturating_sub(1)]
    }

    /// The word before the one being typed.
    pub fn previous(&self) -> Option<&str> {
        self.before().last().map(String::as_str)
    }

    /// The `key=` parameters given, before the cursor and after it (not
    /// counting the one being typed).
    pub fn given_keys(&self) -> Vec<&str> {
        self.before()
            .iter()
            .skip(1)
            .chain(&self.after)
            .filter_map(|w| w.split_once('=').map(|(k, _)| k))
            .collect()
    }

    /// Whether the statement has `until` (before or after the cursor).
    pub fn has_until(&self) -> bool {
        self.before()
            .iter()
            .chain(&self.after)
            .any(|w| w == "until")
    }

    /// After `until`: the cursor is in the condition.
    pub fn in_condition(&self) -> bool {
        self.before().iter().any(|w| w == "until") && !self.before().iter().any(|w| w == "->")
    }

    /// The key of a `key=value` being typed, and what follows `=`.
    pub fn value_of(&self) -> Option<(&str, &str)> {
        self.partial.split_once('=')
    }

    /// The cursor is in an expression: after `key=`, or after an operator
    /// (`max=h + `, `(`, `,`). Returns what is typed of the operand.
    pub fn in_value(&self) -> Option<&str> {
        if let Some((_, v)) = self.value_of() {
            return Some(v);
        }
        let prev = self.previous()?;
        let operator = ["and", "or", "not"].contains(&prev)
            || prev.ends_with(['+', '-', '*', '/', '%', '(', ',', '=', '<', '>', '[']);
        operator.then_some(self.partial.as_str())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_statement_before_the_cursor() {
        let t = Typing::read("  hmove dx=5 ");
        assert_eq!(t.head(), Some("hmove"));
        assert_eq!(t.partial, "");
        assert_eq!(t.given_keys(), ["dx"]);
        let t = Typing::read("if a { vmove up dz=2 max=4 until li");
        assert_eq!(t.head(), Some("vmove"));
        assert_eq!(t.partial, "li");
        assert!(t.in_condition());
        let t = Typing::read("hmove z=");
        assert_eq!(t.value_of(), Some(("z", "")));
        assert_eq!(Typing::read("vmove up max=h + ").in_value(), Some(""));
        assert_eq!(Typing::read("hmove dx=(a + b").in_value(), Some("b"));
        assert_eq!(Typing::read("vmove up ").in_value(), None);
        assert!(Typing::read("print \"a b").quiet);
        assert!(Typing::read("home # tu").quiet);
        let t = Typing::read("");
        assert_eq!((t.head(), t.partial.as_str()), (None, ""));
        let t = Typing::read_line("hmove ", "dx=5 count=4 until light # c=1");
        assert_eq!(t.given_keys(), ["dx", "count"]);
        assert!(t.has_until() && !t.in_condition());
        let t = Typing::read_line("hmove co", "unt=4 z=1");
        assert_eq!(t.given_keys(), ["z"]);
    }
}
