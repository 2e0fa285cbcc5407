//! What a golden file holds and how it is written: one section per part of
//! a run (status, instruction stream, step trace, report), plain text that
//! diffs well in git; and the directives a script's leading comments give
//! its test (`# world:`, `# set:`, `# profile:`, `# expect:`).

use crate::diag::Error;
use crate::runtime::{self, SetValue};
use std::path::{Path, PathBuf};

/// The four parts of a run a golden pins, as text.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Golden {
    /// `ok`, or `exit 70 A013 line 12` (the exit code, the error code, the
    /// script's line when the error points into it).
    pub status: String,
    /// As `arm compile` prints it (empty when the check refused the script).
    pub instructions: String,
    /// As `arm run --trace` writes it, header first.
    pub trace: String,
    /// As `arm run` prints it: `name = value` lines (none after an error).
    pub report: String,
}

/// The section headers, in their order in the file.
pub const SECTIONS: [&str; 3] = ["instructions", "trace", "report"];

const FIRST_LINE: &str = "# arm test golden (docs/testing.md): status, instructions, trace, report";

impl Golden {
    /// The file's text.
    pub fn text(&self) -> String {
        let mut out = format!("{FIRST_LINE}\nstatus: {}\n", self.status);
        for (name, body) in SECTIONS.iter().zip(self.parts()) {
            out.push_str(&format!("-- {name}\n"));
            out.push_str(body);
            if !body.is_empty() && !body.ends_with('\n') {
                out.push('\n');
            }
        }
        out
    }

    fn parts(&self) -> [&String; 3] {
        [&self.instructions, &self.trace, &self.report]
    }

    /// Read a golden file's text; `Err` says what is wrong with it.
    pub fn parse(text: &str) -> Result<Golden, String> {
        let text = text.replace("\r\n", "\n");
        let mut g = Golden::default();
        let mut section: Option<usize> = None;
        let mut seen_status = false;
        for (n, line) in text.lines().enumerate() {
            if let Some(name) = line.strip_prefix("-- ") {
                let i = SECTIONS
                    .iter()
                    .position(|s| *s == name.trim())
                    .ok_or_else(|| format!("line {}: unknown section `{name}`", n + 1))?;
                if section.is_some_and(|s| s >= i) {
                    return Err(format!("line {}: section `{name}` out of order", n + 1));
                }
                section = Some(i);
                continue;
            }
            match section {
                None if line.starts_with('#') || line.trim().is_empty() => {}
                None => match line.strip_prefix("status: ") {
                    Some(s) if !seen_status => {
                        g.status = s.trim().to_string();
                        seen_status = true;
                    }
                    _ => return Err(format!("line {}: expected `status: …`", n + 1)),
                },
                Some(i) => {
                    let body = match i {
                        0 => &mut g.instructions,
                        1 => &mut g.trace,
                        _ => &mut g.report,
                    };
                    body.push_str(line);
                    body.push('\n');
                }
            }
        }
        if !seen_status {
            return Err("no `status: …` line".into());
        }
        Ok(g)
    }
}

/// `NAME.golden` beside `NAME.arm`.
pub fn golden_path(script: &Path) -> PathBuf {
    script.with_extension("golden")
}

/// `NAME.golden.new`: recorded, waiting to be read and accepted.
pub fn new_path(script: &Path) -> PathBuf {
    script.with_extension("golden.new")
}

/// What a script's leading comments ask of its test.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Directives {
    /// `# world: PATH`, resolved in the script's folder.
    pub world: Option<PathBuf>,
    /// `# profile: PATH`, resolved in the script's folder.
    pub profile: Option<PathBuf>,
    /// `# set: NAME=VALUE`, one a line, in order.
    pub sets: Vec<(String, SetValue)>,
    /// `# expect: exit N [CODE]`: the run must end so.
    pub expect: Option<Expect>,
}

/// `# expect: exit 70` or `# expect: exit 70 A013`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Expect {
    pub exit: i32,
    pub code: Option<String>,
}

impl Expect {
    /// Whether a status line (`exit 70 A013 line 12`) is what was expected.
    pub fn met_by(&self, status: &str) -> bool {
        let mut words = status.split_whitespace();
        if words.next() != Some("exit") {
            return false;
        }
        let exit = words.next().and_then(|w| w.parse::<i32>().ok());
        let code = words.next();
        exit == Some(self.exit)
            && self
                .code
                .as_deref()
                .is_none_or(|c| code.is_some_and(|x| x.eq_ignore_ascii_case(c)))
    }
}

impl std::fmt::Display for Expect {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "exit {}", self.exit)?;
        if let Some(c) = &self.code {
            write!(f, " {c}")?;
        }
        Ok(())
    }
}

/// The directives of a script: the comment lines before its first
/// statement that start `# world:`, `# set:`, `# profile:` or `# expect:`
/// (other comments are only comments). Paths are resolved in `dir`.
/// The directives' names.
const DIRECTIVES: [&str; 4] = ["world", "set", "profile", "expect"];

pub fn directives(text: &str, dir: &Path, name: &str) -> Result<Directives, Error> {
    let mut d = Directives::default();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() {
            continue;
        }
        let Some(comment) = line.strip_prefix('#') else {
            break;
        };
        let Some((key, value)) = comment.split_once(':') else {
            continue;
        };
        let (key, value) = (key.trim(), value.trim());
        let bad =
            |why: String| crate::cli::usage(format!("{name}:{}: `# {key}: {value}`: {why}", n + 1));
        match key {
            "world" | "profile" if value.is_empty() => return Err(bad("expected a file".into())),
            "world" if d.world.is_some() => return Err(bad("a second world".into())),
            "profile" if d.profile.is_some() => return Err(bad("a second profile".into())),
            "world" => d.world = Some(dir.join(value)),
            "profile" => d.profile = Some(dir.join(value)),
            "set" => d.sets.push(runtime::parse_set(value).map_err(bad)?),
            "expect" if d.expect.is_some() => return Err(bad("a second expectation".into())),
            "expect" => d.expect = Some(parse_expect(value).map_err(bad)?),
            // A slip of a directive's name would silently test something
            // else (no world, no expectation): name it. Short words are
            // only a case slip (`# Test:` is a comment, not `set`).
            other => {
                let lower = other.to_lowercase();
                let meant = if lower.len() < 5 {
                    DIRECTIVES.iter().copied().find(|d| *d == lower)
                } else {
                    crate::diag::did_you_mean(&lower, DIRECTIVES)
                };
                if let Some(meant) = meant {
                    return Err(bad(format!(
                        "`{other}` is not a directive: did you mean `# {meant}:`?"
                    )));
                }
            }
        }
    }
    Ok(d)
}

fn parse_expect(value: &str) -> Result<Expect, String> {
    let words: Vec<&str> = value.split_whitespace().collect();
    let usage = || "expected `exit N` (65, 70, 64 or 74), optionally with a code: `exit 70 A013`";
    match words.as_slice() {
        ["exit", n, rest @ ..] if rest.len() <= 1 => {
            let exit: i32 = n.parse().map_err(|_| usage().to_string())?;
            if ![64, 65, 70, 74].contains(&exit) {
                return Err(usage().into());
            }
            let code = match rest.first() {
                Some(c) => match crate::diag::Code::from_id(c) {
                    Some(code) => Some(code.id().to_string()),
                    None => return Err(format!("`{c}` is no error code (arm explain lists them)")),
                },
                None => None,
            };
            Ok(Expect { exit, code })
        }
        _ => Err(usage().into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_golden_reads_back_as_written() {
        let g = Golden {
            status: "exit 70 A013 line 4".into(),
            instructions: "0000  line 1    HOME\n".into(),
            trace: "line,speed\n1,10\n".into(),
            report: "x = 1\n".into(),
        };
        assert_eq!(Golden::parse(&g.text()), Ok(g.clone()));
        let empty = Golden {
            status: "ok".into(),
            ..Golden::default()
        };
        assert_eq!(Golden::parse(&empty.text()), Ok(empty));
        assert!(Golden::parse("-- trace\n").is_err());
        assert!(Golden::parse("status: ok\n-- report\n-- trace\n").is_err());
    }

    #[test]
    fn a_slip_of_a_directive_name_is_refused_other_comments_are_not() {
        for (text, meant) in [
            ("# wrold: w.toml\nhome\n", "world"),
            ("# Expcet: exit 70\nhome\n", "expect"),
            ("# proflie: p.toml\nhome\n", "profile"),
            ("# Set: step=5\nhome\n", "set"),
        ] {
            let e = directives(text, Path::new("d"), "t.arm").expect_err(text);
            assert!(
                e.message.contains(&format!("did you mean `# {meant}:`")),
                "{}",
                e.message
            );
        }
        for text in [
            "# Note: the box is at 10°\nhome\n",
            "# Exercise 3: grasp it\nhome\n",
            "# Test: grasp the box\nhome\n",
        ] {
            assert!(directives(text, Path::new("d"), "t.arm").is_ok(), "{text}");
        }
    }

    #[test]
    fn directives_come_from_the_leading_comments_only() {
        let text = "# A note: not a directive\n# world: w/a.toml\n# set: platform=29\n\
                    # set: air=20\n# expect: exit 70 a13\nhome\n# world: ignored.toml\n";
        let d = directives(text, Path::new("dir"), "t.arm").unwrap();
        assert_eq!(d.world, Some(PathBuf::from("dir/w/a.toml")));
        assert_eq!(d.sets.len(), 2);
        assert_eq!(d.sets[0].0, "platform");
        let e = d.expect.unwrap();
        assert_eq!(e.code.as_deref(), Some("A013"));
        assert!(e.met_by("exit 70 A013 line 3"));
        assert!(!e.met_by("exit 65 A013"));
        assert!(!e.met_by("ok"));
        for bad in [
            "# expect: exit 3\n",
            "# expect: fail\n",
            "# set: x\n",
            "# world:\n",
        ] {
            assert!(directives(bad, Path::new("."), "t.arm").is_err(), "{bad}");
        }
    }
}
