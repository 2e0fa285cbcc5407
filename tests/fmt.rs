//! `arm fmt` (docs/editors.md, "Formatting"): the layouts of messy scripts
//! (`tests/data/fmt/`, insta snapshots); every script and docs example of
//! the repository formatted, and staying so; idempotence; formatting never
//! changing what a script does (the same syntax tree, comments and
//! instruction stream, for the shipped scripts, the docs examples and
//! generated scripts in a property test), no panic on garbage; and the
//! command's rewriting, listing and exit codes.

use armscript::compile::{self, Context, Source};
use armscript::fmt::format_source;
use armscript::kinematics::Arm;
use armscript::profile::Profile;
use armscript::syntax;
use assert_cmd::Command;
use proptest::prelude::*;
use std::path::{Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// A script of the repository: its name, text and the folder `use` resolves in.
struct Script {
    name: String,
    text: String,
    dir: PathBuf,
}

/// The `.arm` files of a folder of the repository, sorted.
fn folder(dir: &str) -> Vec<Script> {
    let dir = Path::new(ROOT).join(dir);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .expect("the folder exists")
        .map(|e| e.expect("readable").path())
        .filter(|p| p.extension().is_some_and(|x| x == "arm"))
        .collect();
    files.sort();
    // `tests/data/errors/not_utf8.arm` is not text: no layout to check.
    files
        .into_iter()
        .filter_map(|p| {
            Some(Script {
                name: p.strip_prefix(ROOT).unwrap_or(&p).display().to_string(),
                text: std::fs::read_to_string(&p).ok()?,
                dir: dir.clone(),
            })
        })
        .collect()
}

/// Every script the repository ships or runs as a test that parses
/// (`tests/data/errors/` is malformed on purpose: not formatted).
fn shipped() -> Vec<Script> {
    ["scripts", "tests/data/ok", "tests/data/check"]
        .iter()
        .flat_map(|d| folder(d))
        .collect()
}

/// Every ```arm block of `docs/*.md` (`docs.rs` runs them): its place and code.
fn doc_blocks() -> Vec<Script> {
    let mut pages: Vec<PathBuf> = std::fs::read_dir(Path::new(ROOT).join("docs"))
        .expect("docs/")
        .map(|e| e.expect("readable").path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    pages.sort();
    let mut out = vec![];
    for page in pages {
        let text = std::fs::read_to_string(&page).expect("UTF-8");
        let mut block: Option<Script> = None;
        for (i, line) in text.lines().enumerate() {
            let fence = line.trim_start().starts_with("```");
            match &mut block {
                None if fence && line.trim_start()[3..].starts_with("arm") => {
                    let info = &line.trim_start()[3..];
                    if info.split(',').next().map(str::trim) == Some("arm") {
                        block = Some(Script {
                            name: format!("{}:{}", page.display(), i + 1),
                            text: String::new(),
                            dir: Path::new(ROOT).join("docs"),
                        });
                    }
                }
                Some(_) if fence => out.extend(block.take()),
                Some(b) => {
                    b.text.push_str(line);
                    b.text.push('\n');
                }
                None => {}
            }
        }
    }
    assert!(out.len() >= 20, "found only {} arm blocks", out.len());
    out
}

/// The syntax tree without its spans: what a script says, not where.
fn shape(text: &str) -> String {
    let tree = format!("{:?}", syntax::parse(text).expect("parses"));
    let mut out = String::new();
    let mut rest = tree.as_str();
    while let Some(i) = rest.find("Span {") {
        out.push_str(&rest[..i]);
        let end = rest[i..].find('}').expect("a span closes");
        rest = &rest[i + end + 1..];
    }
    out.push_str(rest);
    out
}

/// What a script compiles to: its instruction stream without the `line N`
/// column, or the code and message of the error that stops the compiler.
fn stream(name: &str, text: &str, dir: &Path) -> Result<Vec<String>, String> {
    let src = Source::new(name, text).with_dir(dir);
    let arm = Arm::new(Profile::rm101());
    match compile::lower(&src, &arm, &Context::default()) {
        Ok(p) => Ok(p
            .disassemble()
            .lines()
            .map(|l| match l.split_once("  line ") {
                Some((pc, rest)) => format!(
                    "{pc} {}",
                    rest.trim_start_matches(|c: char| c.is_ascii_digit())
                        .trim_start()
                ),
                None => l.to_string(),
            })
            .collect()),
        // Messages may name lines, which formatting moves.
        Err(e) => Err(format!(
            "{} {}",
            e.code.id(),
            without_line_numbers(&e.message)
        )),
    }
}

fn without_line_numbers(message: &str) -> String {
    let mut out = String::new();
    let mut rest = message;
    while let Some(i) = rest.find("line ") {
        out.push_str(&rest[..i + 5]);
        rest = rest[i + 5..].trim_start_matches(|c: char| c.is_ascii_digit());
    }
    out.push_str(rest);
    out
}

/// Formatting a script keeps its syntax tree and instruction stream, and a
/// second formatting changes nothing: the layout, or what went wrong.
fn check_same(name: &str, text: &str, dir: &Path) -> Result<String, String> {
    let out = format_source(text).map_err(|e| format!("{name}: {}", e.message))?;
    if shape(text) != shape(&out) {
        return Err(format!(
            "{name}: the syntax tree changed:\n{text}\n---\n{out}"
        ));
    }
    let (before, after) = (stream(name, text, dir), stream(name, &out, dir));
    if before != after {
        return Err(format!(
            "{name}: the instruction stream changed:\n{text}\n---\n{out}\n{before:?}\n{after:?}"
        ));
    }
    match format_source(&out) {
        Ok(again) if again == out => Ok(out),
        _ => Err(format!("{name}: a second formatting changed it:\n{out}")),
    }
}

fn same_script(name: &str, text: &str, dir: &Path) -> String {
    check_same(name, text, dir).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn golden() {
    insta::glob!("data/fmt/*.arm", |path| {
        let text = std::fs::read_to_string(path).expect("UTF-8");
        let out = same_script(&path.display().to_string(), &text, Path::new(ROOT));
        insta::assert_snapshot!(out);
    });
}

#[test]
fn the_repositorys_scripts_keep_their_meaning_and_format_once() {
    for s in shipped() {
        same_script(&s.name, &s.text, &s.dir);
    }
    for b in doc_blocks() {
        if syntax::parse(&b.text).is_ok() {
            same_script(&b.name, &b.text, &b.dir);
        }
    }
    // The malformed corpus too, where it parses: it is not formatted, but
    // formatting it must not change it either.
    for s in folder("tests/data/errors") {
        if syntax::parse(&s.text).is_ok() {
            same_script(&s.name, &s.text, &s.dir);
        }
    }
}

/// Every script and docs example stays formatted: `arm fmt` on
/// `scripts/`, `tests/data/ok/`, `tests/data/check/` changes nothing, nor
/// on any ```arm block of the docs that parses (those that do not show
/// errors on purpose).
#[test]
fn the_repository_stays_formatted() {
    let mut wrong = vec![];
    for s in shipped().into_iter().chain(doc_blocks()) {
        match format_source(&s.text) {
            Ok(out) if out != s.text => wrong.push(format!("{}:\n{out}", s.name)),
            Ok(_) => {}
            Err(e) if s.name.ends_with(".arm") => wrong.push(format!("{}: {}", s.name, e.message)),
            Err(_) => {}
        }
    }
    assert!(
        wrong.is_empty(),
        "not formatted (`arm fmt FILE` for a script; for a docs block, its layout below):\n{}",
        wrong.join("\n")
    );
}

#[test]
fn a_script_that_does_not_parse_is_a_located_error() {
    for s in folder("tests/data/errors") {
        let Err(parse) = syntax::parse(&s.text) else {
            continue;
        };
        let e = format_source(&s.text).expect_err("no layout for a broken script");
        assert_eq!(e, parse, "{}", s.name);
    }
}

// ---- generated scripts -----------------------------------------------------

/// Spacing choices, drawn in turn (and over again when they run out).
struct Noise<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Noise<'_> {
    fn next(&mut self) -> u8 {
        let b = self.bytes.get(self.at % self.bytes.len().max(1)).copied();
        self.at += 1;
        b.unwrap_or(0)
    }
    /// Where blanks may stand: none, some, a tab, or a line continuation.
    fn opt(&mut self) -> &'static str {
        ["", "", " ", "  ", "\t", " \\\n  "][self.next() as usize % 6]
    }
    /// Where a blank must stand.
    fn req(&mut self) -> &'static str {
        [" ", " ", "   ", "\t", " \\\n "][self.next() as usize % 5]
    }
    fn pick<'s>(&mut self, from: &[&'s str]) -> &'s str {
        from[self.next() as usize % from.len()]
    }
}

/// An expression as a shape; rendered with noise.
#[derive(Debug, Clone)]
enum Ex {
    Atom(&'static str),
    Neg(Box<Ex>),
    Not(Box<Ex>),
    Bin(&'static str, Box<Ex>, Box<Ex>),
    Paren(Box<Ex>),
    Call(&'static str, Vec<Ex>),
    List(Vec<Ex>),
    Index(Box<Ex>, Box<Ex>),
}

fn expr() -> impl Strategy<Value = Ex> {
    let atom = prop::sample::select(vec![
        "a", "b", "1", "2.5", ".5", "1e3", "10.", "0", "true", "false", "\"s\"", "\"# no\"",
        "pose.x", "pose.z", "c",
    ])
    .prop_map(Ex::Atom);
    atom.prop_recursive(4, 24, 3, |inner| {
        let op = prop::sample::select(vec![
            "+", "-", "*", "/", "%", "==", "!=", "<", "<=", ">", ">=", "and", "or",
        ]);
        prop_oneof![
            inner.clone().prop_map(|e| Ex::Neg(Box::new(e))),
            inner.clone().prop_map(|e| Ex::Not(Box::new(e))),
            (op, inner.clone(), inner.clone()).prop_map(|(o, a, b)| Ex::Bin(
                o,
                Box::new(a),
                Box::new(b)
            )),
            inner.clone().prop_map(|e| Ex::Paren(Box::new(e))),
            (
                prop::sample::select(vec!["min", "max", "round", "len"]),
                prop::collection::vec(inner.clone(), 0..3)
            )
                .prop_map(|(f, a)| Ex::Call(f, a)),
            prop::collection::vec(inner.clone(), 0..3).prop_map(Ex::List),
            inner
                .clone()
                .prop_map(|i| Ex::Index(Box::new(Ex::Atom("c")), Box::new(i))),
        ]
    })
}

fn render_expr(e: &Ex, n: &mut Noise, out: &mut String) {
    match e {
        Ex::Atom(a) => out.push_str(a),
        Ex::Neg(x) => {
            out.push('-');
            out.push_str(n.opt());
            render_expr(x, n, out);
        }
        Ex::Not(x) => {
            out.push_str("not");
            out.push_str(n.req());
            render_expr(x, n, out);
        }
        Ex::Bin(o, a, b) => {
            render_expr(a, n, out);
            let word = o.chars().all(|c| c.is_ascii_alphabetic());
            out.push_str(if word { n.req() } else { n.opt() });
            out.push_str(o);
            out.push_str(if word { n.req() } else { n.opt() });
            render_expr(b, n, out);
        }
        Ex::Paren(x) => {
            out.push('(');
            out.push_str(n.opt());
            render_expr(x, n, out);
            out.push_str(n.opt());
            out.push(')');
        }
        Ex::Call(f, args) => {
            out.push_str(f);
            render_seq(args, ('(', ')'), n, out);
        }
        Ex::List(items) => render_seq(items, ('[', ']'), n, out),
        Ex::Index(a, i) => {
            render_expr(a, n, out);
            out.push_str(n.opt());
            out.push('[');
            out.push_str(n.opt());
            render_expr(i, n, out);
            out.push_str(n.opt());
            out.push(']');
        }
    }
}

fn render_seq(items: &[Ex], (open, close): (char, char), n: &mut Noise, out: &mut String) {
    out.push(open);
    for (i, a) in items.iter().enumerate() {
        if i > 0 {
            out.push_str(n.opt());
            out.push(',');
        }
        out.push_str(n.opt());
        render_expr(a, n, out);
    }
    out.push_str(n.opt());
    out.push(close);
}

/// A statement as a shape.
#[derive(Debug, Clone)]
enum St {
    Let(&'static str, Ex),
    Assign(&'static str, Ex),
    Print(Vec<Ex>),
    Report(Vec<Ex>),
    /// A statement of the table, written as it is.
    Plain(&'static str),
    Turn(Ex),
    /// `hmove … until light [-> h] [else {…}]`.
    Guarded(bool, Option<Vec<St>>),
    If(Ex, Vec<St>, Option<Vec<St>>),
    Repeat(Ex, Vec<St>),
    While(Ex, Vec<St>),
    Rhai(&'static str),
    Comment,
    Blank,
}

fn stmts(depth: u32) -> BoxedStrategy<Vec<St>> {
    prop::collection::vec(stmt(depth), 0..5).boxed()
}

fn stmt(depth: u32) -> BoxedStrategy<St> {
    let name = || prop::sample::select(vec!["a", "b", "n"]);
    let leaf = prop_oneof![
        (name(), expr()).prop_map(|(v, e)| St::Let(v, e)),
        (name(), expr()).prop_map(|(v, e)| St::Assign(v, e)),
        prop::collection::vec(expr(), 0..3).prop_map(St::Print),
        prop::collection::vec(expr(), 1..3).prop_map(St::Report),
        prop::sample::select(vec![
            "home",
            "speed 5",
            "grip open",
            "grip width=40",
            "turn by=-2.5",
            "hmove dx=5 count=1",
            "vmove up dz=2 max=4 until clear",
            "vmove up dz=2 until clear max=4",
            "grip until touch max=100",
            "hmove z=-10 dx=5 until light",
            "move dx=10 dz=-5",
            "move x=250 z=-10 waist=0",
            "use \"lib/edges.rhai\"",
        ])
        .prop_map(St::Plain),
        expr().prop_map(St::Turn),
        prop::sample::select(vec![
            "{ let x = #{ a: 1 }; }",
            "{\n    // a } in a comment\n    let s = \"{\";\n}",
            "{}",
            "{\n  fn f(v) { v * 2 }\n      }",
        ])
        .prop_map(St::Rhai),
        Just(St::Comment),
        Just(St::Blank),
    ];
    if depth == 0 {
        return leaf.boxed();
    }
    prop_oneof![
        4 => leaf,
        1 => (any::<bool>(), prop::option::of(stmts(depth - 1))).prop_map(|(b, e)| St::Guarded(b, e)),
        1 => (expr(), stmts(depth - 1), prop::option::of(stmts(depth - 1)))
            .prop_map(|(c, t, e)| St::If(c, t, e)),
        1 => (expr(), stmts(depth - 1)).prop_map(|(c, b)| St::Repeat(c, b)),
        1 => (expr(), stmts(depth - 1)).prop_map(|(c, b)| St::While(c, b)),
    ]
    .boxed()
}

/// Renders statements with noisy spacing, indentation, separators and
/// comments; each comment carries a number, so the test can find them all.
struct Writer<'a> {
    n: Noise<'a>,
    out: String,
    comments: usize,
    newline: &'static str,
}

impl Writer<'_> {
    fn comment(&mut self) {
        self.comments += 1;
        let c = format!(
            "# c{}: {}",
            self.comments,
            self.n.pick(&["", "\"quoted\" { } #", "x=1"])
        );
        self.out.push_str(&c);
    }

    /// The end of a statement: a line end (maybe with a comment) or `;`.
    fn end(&mut self) {
        match self.n.next() % 6 {
            0 => self.out.push(';'),
            1 => {
                self.out.push_str(self.n.pick(&[" ", "   ", "\t"]));
                self.comment();
                self.out.push_str(self.newline);
            }
            _ => self.out.push_str(self.newline),
        }
    }

    fn indent(&mut self, depth: usize) {
        let unit = self.n.pick(&["", "  ", "    ", "\t"]);
        self.out.push_str(&unit.repeat(depth));
    }

    fn block(&mut self, body: &[St], depth: usize) {
        self.out.push_str(self.n.opt());
        self.out.push('{');
        if self.n.next().is_multiple_of(4) {
            self.out.push(' ');
            self.comment();
        }
        self.out.push_str(self.newline);
        for s in body {
            self.stmt(s, depth + 1);
        }
        self.indent(depth);
        self.out.push('}');
    }

    /// `else`, after a name (`-> h`) or a `}`.
    fn else_word(&mut self, depth: usize, after_name: bool) {
        match self.n.next() % 4 {
            0 => {
                self.out.push_str(self.newline);
                self.indent(depth);
            }
            1 => {
                self.out.push(' ');
                self.comment();
                self.out.push_str(self.newline);
                self.indent(depth);
            }
            _ if after_name => self.out.push_str(self.n.req()),
            _ => self.out.push_str(self.n.opt()),
        }
        self.out.push_str("else");
    }

    fn expr(&mut self, e: &Ex) {
        let mut s = String::new();
        render_expr(e, &mut self.n, &mut s);
        self.out.push_str(&s);
    }

    fn stmt(&mut self, s: &St, depth: usize) {
        self.indent(depth);
        match s {
            St::Blank => {
                self.out.push_str(self.newline);
                return;
            }
            St::Comment => {
                self.comment();
                self.out.push_str(self.newline);
                return;
            }
            St::Let(v, e) | St::Assign(v, e) => {
                if matches!(s, St::Let(..)) {
                    self.out.push_str("let");
                    self.out.push_str(self.n.req());
                }
                self.out.push_str(v);
                self.out.push_str(self.n.opt());
                self.out.push('=');
                self.out.push_str(self.n.opt());
                self.expr(e);
            }
            St::Print(es) => {
                self.out.push_str("print");
                for (i, e) in es.iter().enumerate() {
                    self.out.push_str(if i == 0 { self.n.req() } else { "," });
                    self.out.push_str(self.n.opt());
                    self.expr(e);
                }
            }
            St::Report(es) => {
                self.out.push_str("report");
                for (i, e) in es.iter().enumerate() {
                    self.out.push_str(self.n.req());
                    self.out.push_str(&format!("k{i}="));
                    self.expr(e);
                }
            }
            St::Plain(p) => {
                let words: Vec<&str> = p.split(' ').collect();
                for (i, w) in words.iter().enumerate() {
                    if i > 0 {
                        self.out.push_str(self.n.req());
                    }
                    self.out.push_str(w);
                }
            }
            St::Turn(e) => {
                self.out.push_str("turn");
                self.out.push_str(self.n.req());
                self.expr(e);
            }
            St::Guarded(bind, els) => {
                self.out.push_str("hmove dx=5 max=20");
                self.out.push_str(self.n.req());
                self.out.push_str("until light");
                if *bind {
                    self.out.push_str(self.n.opt());
                    self.out.push_str("->");
                    self.out.push_str(self.n.opt());
                    self.out.push('h');
                }
                if let Some(b) = els {
                    self.else_word(depth, true);
                    self.block(b, depth);
                }
            }
            St::If(c, t, e) => {
                self.out.push_str("if");
                self.out.push_str(self.n.req());
                self.expr(c);
                self.block(t, depth);
                if let Some(e) = e {
                    self.else_word(depth, false);
                    self.block(e, depth);
                }
            }
            St::Repeat(c, b) | St::While(c, b) => {
                self.out.push_str(if matches!(s, St::Repeat(..)) {
                    "repeat"
                } else {
                    "while"
                });
                self.out.push_str(self.n.req());
                self.expr(c);
                self.block(b, depth);
            }
            St::Rhai(code) => {
                // Not a line continuation: the parser's brace check looks
                // for `rhai` right before the `{`.
                self.out.push_str("rhai");
                self.out.push_str(self.n.pick(&[" ", "  ", "\t"]));
                self.out.push_str(code);
            }
        }
        self.end();
    }
}

/// A generated script and how many comments it holds.
fn script(body: &[St], noise: &[u8], crlf: bool) -> (String, usize) {
    let mut w = Writer {
        n: Noise {
            bytes: noise,
            at: 0,
        },
        out: String::new(),
        comments: 0,
        newline: if crlf { "\r\n" } else { "\n" },
    };
    // Names declared first, so that more of the scripts compile.
    w.out.push_str(&format!(
        "let a = 1{0}let b = 2{0}let n = 0{0}let c = [1, 2]{0}",
        w.newline
    ));
    for s in body {
        w.stmt(s, 0);
    }
    (w.out, w.comments)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    /// Generated scripts (statements, nesting, comments, blank lines,
    /// spacing, `;`, line continuations, CRLF): formatting keeps the syntax
    /// tree, the instruction stream and every comment in order, and a
    /// second formatting changes nothing.
    #[test]
    fn formatting_never_changes_what_a_script_does(
        body in stmts(3),
        noise in prop::collection::vec(any::<u8>(), 1..64),
        crlf in prop::bool::weighted(0.2),
    ) {
        let (text, comments) = script(&body, &noise, crlf);
        prop_assert!(syntax::parse(&text).is_ok(), "the generator wrote a broken script:\n{text}");
        let checked = check_same("generated.arm", &text, &Path::new(ROOT).join("scripts"));
        prop_assert!(checked.is_ok(), "{}", checked.unwrap_err());
        let out = checked.unwrap_or_default();
        let mut from = 0;
        for i in 1..=comments {
            let at = out[from..].find(&format!("# c{i}:")).map(|k| from + k);
            prop_assert!(at.is_some(), "comment {i} lost or moved out of order:\n{text}\n---\n{out}");
            from = at.unwrap_or(from);
        }
        prop_assert!(out.lines().all(|l| l == l.trim_end()), "trailing blanks:\n{out}");
        prop_assert!(!out.contains("\n\n\n") && !out.contains("\r\n\r\n\r\n"), "two blank lines:\n{out}");
    }

    /// Garbage, and real scripts with pieces cut or pasted in: never a
    /// panic; whatever formats keeps its meaning and formats once.
    #[test]
    fn garbage_never_panics(
        pieces in prop::collection::vec(prop::sample::select(vec![
            "home", "hmove", " ", "  ", "\n", "\r", "\r\n", "\t", "{", "}", "(", ")", "[", "]",
            "#", "# c", "\"", "\"s # t\"", "=", "==", "dx=", "-", "->", "x", "1", "2.5", ".",
            ",", ";", "\\", "\\\n", "rhai {", "rhai", "else", "if", "repeat", "until", "not",
            "let", "`", "//", "/*", "*/", "é", "\u{0}", "light", "+", "*",
        ]), 0..40),
        cut in any::<prop::sample::Index>(),
        len in 0usize..20,
        which in any::<prop::sample::Index>(),
    ) {
        let garbage: String = pieces.concat();
        let _ = format_source(&garbage);
        let scripts = shipped();
        let s = &scripts[which.index(scripts.len())].text;
        let mut at = cut.index(s.len() + 1);
        while !s.is_char_boundary(at) {
            at -= 1;
        }
        let mut end = (at + len).min(s.len());
        while !s.is_char_boundary(end) {
            end -= 1;
        }
        for text in [format!("{}{}", &s[..at], &s[end..]), format!("{}{garbage}{}", &s[..at], &s[at..]), garbage] {
            if let Ok(out) = format_source(&text) {
                prop_assert_eq!(shape(&text), shape(&out));
                prop_assert_eq!(format_source(&out).ok(), Some(out.clone()));
            }
        }
    }

    /// Re-indenting a shipped script, adding trailing blanks and more
    /// blank lines where there are some does not change its layout.
    #[test]
    fn the_layout_ignores_indentation_and_blanks(
        which in any::<prop::sample::Index>(),
        noise in prop::collection::vec(any::<u8>(), 1..64),
    ) {
        let scripts: Vec<Script> = shipped().into_iter().filter(|s| !s.text.contains("rhai")).collect();
        let s = &scripts[which.index(scripts.len())];
        let mut n = Noise { bytes: &noise, at: 0 };
        let nl = if s.text.contains('\r') { "\r\n" } else { "\n" };
        let mut messy = nl.repeat(n.next() as usize % 3);
        for line in s.text.lines() {
            if line.trim().is_empty() {
                messy.push_str(n.pick(&["", " ", "\t"]));
                messy.push_str(&nl.repeat(1 + n.next() as usize % 3));
                continue;
            }
            messy.push_str(n.pick(&["", " ", "    ", "\t", "\t  "]));
            messy.push_str(line.trim());
            messy.push_str(n.pick(&["", "", " ", "\t"]));
            messy.push_str(nl);
        }
        messy.push_str(&nl.repeat(n.next() as usize % 3));
        prop_assert_eq!(format_source(&messy).ok(), format_source(&s.text).ok(), "{}", messy);
    }
}

// ---- the command -------------------------------------------------------------

fn arm() -> Command {
    Command::new(env!("CARGO_BIN_EXE_arm"))
}

const MESSY: &str = "home\nrepeat 2 {\nhmove dx=5  count=1 # out\n}\n";
const TIDY: &str = "home\nrepeat 2 {\n  hmove dx=5 count=1  # out\n}\n";

#[test]
fn fmt_rewrites_in_place_and_prints_nothing() {
    let dir = crate::common::scratch("fmt", "rewrite");
    let f = dir.join("messy.arm");
    std::fs::write(&f, MESSY).expect("write");
    arm()
        .arg("fmt")
        .arg(&f)
        .assert()
        .code(0)
        .stdout("")
        .stderr("");
    assert_eq!(std::fs::read_to_string(&f).expect("read"), TIDY);
    // Nothing else left beside it (the temporary file was renamed).
    assert_eq!(std::fs::read_dir(&*dir).expect("dir").count(), 1);
    arm()
        .args(["fmt", "--check"])
        .arg(&f)
        .assert()
        .code(0)
        .stdout("");
}

#[test]
fn check_lists_what_it_would_change_exits_1_and_writes_nothing() {
    let dir = crate::common::scratch("fmt", "check");
    let (a, b, c) = (dir.join("a.arm"), dir.join("b.arm"), dir.join("sub/c.arm"));
    std::fs::create_dir_all(dir.join("sub")).expect("mkdir");
    std::fs::write(&a, MESSY).expect("write");
    std::fs::write(&b, TIDY).expect("write");
    std::fs::write(&c, MESSY).expect("write");
    let out = arm()
        .args(["fmt", "--check"])
        .arg(&a)
        .arg(&b)
        .arg(dir.join("sub"))
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(1));
    assert_eq!(
        String::from_utf8_lossy(&out.stdout),
        format!("{}\n{}\n", a.display(), c.display())
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("2 files are not formatted"));
    assert_eq!(std::fs::read_to_string(&a).expect("read"), MESSY);
    assert_eq!(std::fs::read_to_string(&c).expect("read"), MESSY);
    // A folder: its `.arm` files, all of them formatted.
    arm().arg("fmt").arg(&*dir).assert().code(0);
    arm()
        .args(["fmt", "--check"])
        .arg(&*dir)
        .assert()
        .code(0)
        .stdout("");
    assert_eq!(std::fs::read_to_string(&c).expect("read"), TIDY);
}

#[test]
fn a_file_that_does_not_parse_exits_65_and_is_left_alone() {
    let dir = crate::common::scratch("fmt", "broken");
    let bad = dir.join("bad.arm");
    let good = dir.join("good.arm");
    std::fs::write(&bad, "home\nmove x = 250 z=0\n").expect("write");
    std::fs::write(&good, MESSY).expect("write");
    for check in [true, false] {
        let mut cmd = arm();
        cmd.arg("fmt");
        if check {
            cmd.arg("--check");
        }
        let out = cmd.arg(&bad).arg(&good).output().expect("runs");
        assert_eq!(out.status.code(), Some(65));
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("bad.arm:2:8: error[A001]"), "{err}");
        assert!(err.contains("no spaces around `=`"), "{err}");
        assert_eq!(
            std::fs::read_to_string(&bad).expect("read"),
            "home\nmove x = 250 z=0\n"
        );
    }
    // The other file was formatted all the same.
    assert_eq!(std::fs::read_to_string(&good).expect("read"), TIDY);
}

#[test]
fn io_and_usage_errors() {
    let dir = crate::common::scratch("fmt", "io");
    arm()
        .arg("fmt")
        .arg(dir.join("missing.arm"))
        .assert()
        .code(74)
        .stderr(predicates::str::contains("cannot read script"));
    arm().arg("fmt").assert().code(64);
    arm()
        .args(["fmt", "--frobnicate", "x.arm"])
        .assert()
        .code(64);
    let latin1 = dir.join("latin1.arm");
    std::fs::write(&latin1, b"print \"caf\xe9\"\n").expect("write");
    arm().arg("fmt").arg(&latin1).assert().code(65);
}

#[test]
fn standard_input_to_standard_output() {
    arm()
        .args(["fmt", "-"])
        .write_stdin(MESSY)
        .assert()
        .code(0)
        .stdout(TIDY);
    arm()
        .args(["fmt", "--check", "-"])
        .write_stdin(MESSY)
        .assert()
        .code(1)
        .stdout("<stdin>\n");
    arm()
        .args(["fmt", "--check", "-"])
        .write_stdin(TIDY)
        .assert()
        .code(0)
        .stdout("");
}

#[cfg(unix)]
#[test]
fn a_link_stays_a_link_and_the_mode_stays() {
    use std::os::unix::fs::PermissionsExt;
    let dir = crate::common::scratch("fmt", "link");
    let real = dir.join("real.arm");
    let link = dir.join("link.arm");
    std::fs::write(&real, MESSY).expect("write");
    std::fs::set_permissions(&real, std::fs::Permissions::from_mode(0o640)).expect("chmod");
    std::os::unix::fs::symlink(&real, &link).expect("symlink");
    arm().arg("fmt").arg(&link).assert().code(0);
    assert!(
        std::fs::symlink_metadata(&link)
            .expect("stat")
            .file_type()
            .is_symlink()
    );
    assert_eq!(std::fs::read_to_string(&real).expect("read"), TIDY);
    let mode = std::fs::metadata(&real).expect("stat").permissions().mode();
    assert_eq!(mode & 0o777, 0o640);
}

/// docs/editors.md's example: its `text` block, formatted, is the `arm`
/// block after it.
#[test]
fn the_docs_example_is_what_fmt_makes() {
    let page = std::fs::read_to_string(Path::new(ROOT).join("docs/editors.md")).expect("the page");
    let section = page.split("### The layout").nth(1).expect("the section");
    let block = |lang: &str| -> String {
        let start = section.find(&format!("```{lang}\n")).expect("the block") + lang.len() + 4;
        let len = section[start..].find("```").expect("its end");
        section[start..start + len].to_string()
    };
    assert_eq!(
        format_source(&block("text")).expect("formats"),
        block("arm")
    );
}
