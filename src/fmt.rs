//! `arm fmt`: one canonical layout for `.arm` scripts (the rules are in
//! docs/editors.md, "Formatting"). The layout is printed from pest's parse
//! tree, which holds every token with its span, so literals keep their text
//! and parentheses stay where they were written. The grammar drops comments;
//! they are read back from the source between the tokens, where a `#` can
//! only start a comment (strings and Rhai blocks are tokens of their own).
//!
//! A layout is only returned if it means the same script: it must parse to
//! the same syntax tree (spans aside), hold the same comments in the same
//! order, and come out of a second formatting unchanged. Otherwise the
//! caller gets an error and nothing should be written.

use crate::diag::{Code, Error, Phase};
use crate::source::Span;
use crate::syntax::{self, Rule, ast};
use pest::iterators::{Pair, Pairs};

/// Spaces per block level, as the shipped scripts are written.
const INDENT: usize = 2;

/// A script in the canonical layout, or why it cannot be formatted: a parse
/// error (located, as `arm check` reports it), or an internal error when the
/// layout would not mean the same script.
pub fn format_source(text: &str) -> Result<String, Error> {
    // Each text is parsed once, for its AST and its layout both.
    let (tree, before) = syntax::parse_with_tree(text)?;
    let (out, comments) = layout(text, tree);
    // Laid out as it was: it is its own second formatting, tree and all.
    if out == text {
        return Ok(out);
    }
    let (tree, after) = syntax::parse_with_tree(&out)
        .map_err(|_| internal("produce a script that does not parse"))?;
    if erased(before) != erased(after) {
        return Err(internal("change what the script does"));
    }
    let (again, comments_again) = layout(&out, tree);
    if comments != comments_again {
        return Err(internal("move or lose a comment"));
    }
    if again != out {
        return Err(internal("lay the script out differently a second time"));
    }
    Ok(out)
}

/// A bug of the formatter's: exit 70, the exit code of an internal error.
fn internal(what: &str) -> Error {
    Error::new(
        Phase::Runtime,
        Code::Syntax,
        format!(
            "internal: formatting would {what}, so the file is left as it was \
             (a bug in `arm fmt`: please report it with the script)"
        ),
    )
}

/// The layout of a script from its parse tree, and its comments in order.
fn layout<'a>(src: &'a str, tree: Pairs<'a, Rule>) -> (String, Vec<String>) {
    let mut p = Printer::new(src);
    for program in tree {
        for s in program.into_inner() {
            if s.as_rule() != Rule::EOI {
                p.stmt(s);
            }
        }
    }
    p.between(src.len(), 0, true);
    p.pop_blanks();
    // Line ends as the file has them: the first one decides.
    let newline = match src.find('\n') {
        Some(i) if src[..i].ends_with('\r') => "\r\n",
        _ => "\n",
    };
    (p.render(newline), p.comments)
}

/// A line of the output.
enum Line {
    Blank,
    Comment {
        depth: usize,
        text: String,
    },
    Code {
        depth: usize,
        /// May hold line breaks: a Rhai block, as written.
        text: String,
        /// End-of-line comments: the first stays on the line.
        trailing: Vec<String>,
        /// Ends with the `{` of a block that has lines of its own.
        opens: bool,
    },
}

/// What lies between two tokens, as far as the layout cares.
enum Trivia<'a> {
    Newline,
    Comment(&'a str),
}

struct Printer<'a> {
    src: &'a str,
    /// The source is read up to here: what lies between this and the next
    /// token is blanks, separators, punctuation the printer writes itself,
    /// line continuations and comments.
    pos: usize,
    lines: Vec<Line>,
    /// The line being written.
    cur: Option<Line>,
    depth: usize,
    comments: Vec<String>,
}

impl<'a> Printer<'a> {
    fn new(src: &'a str) -> Printer<'a> {
        Printer {
            src,
            pos: 0,
            lines: vec![],
            cur: None,
            depth: 0,
            comments: vec![],
        }
    }

    /// The newlines and comments from `pos` to `end`.
    fn trivia(&self, end: usize) -> Vec<Trivia<'a>> {
        let gap = &self.src[self.pos.min(end)..end];
        let b = gap.as_bytes();
        let mut out = vec![];
        let mut i = 0;
        while i < b.len() {
            match b[i] {
                b'#' => {
                    // As the grammar's comments: up to a `\n` or a `\r`.
                    let n = gap[i..].find(['\n', '\r']).map_or(gap.len(), |n| i + n);
                    out.push(Trivia::Comment(gap[i..n].trim_end()));
                    i = n;
                }
                b'\n' => {
                    out.push(Trivia::Newline);
                    i += 1;
                }
                // `\` and a line break continue the line: a blank.
                b'\\' => {
                    i += 1;
                    if b.get(i) == Some(&b'\r') {
                        i += 1;
                    }
                    if b.get(i) == Some(&b'\n') {
                        i += 1;
                    }
                }
                _ => i += 1,
            }
        }
        out
    }

    fn start_line(&mut self) {
        self.end_line();
        self.cur = Some(Line::Code {
            depth: self.depth,
            text: String::new(),
            trailing: vec![],
            opens: false,
        });
    }

    fn push(&mut self, s: &str) {
        if self.cur.is_none() {
            self.start_line();
        }
        if let Some(Line::Code { text, .. }) = &mut self.cur {
            text.push_str(s);
        }
    }

    /// Finish the current line. A second end-of-line comment (only a `\r`
    /// can end a comment without ending the line) goes on a line of its own.
    fn end_line(&mut self) {
        let Some(line) = self.cur.take() else { return };
        let extra = match line {
            Line::Code {
                depth,
                text,
                mut trailing,
                opens,
            } => {
                let rest = if trailing.len() > 1 {
                    trailing.split_off(1)
                } else {
                    vec![]
                };
                self.lines.push(Line::Code {
                    depth,
                    text,
                    trailing,
                    opens,
                });
                (depth + usize::from(opens), rest)
            }
            other => {
                self.lines.push(other);
                (0, vec![])
            }
        };
        for text in extra.1 {
            self.lines.push(Line::Comment {
                depth: extra.0,
                text,
            });
        }
    }

    fn trail(&mut self, c: &str) {
        self.comments.push(c.to_string());
        if let Some(Line::Code { trailing, .. }) = &mut self.cur {
            trailing.push(c.to_string());
        }
    }

    /// A blank line, unless it would open the file or a block or follow another.
    fn blank(&mut self) {
        match self.lines.last() {
            None | Some(Line::Blank) | Some(Line::Code { opens: true, .. }) => {}
            _ => self.lines.push(Line::Blank),
        }
    }

    fn pop_blanks(&mut self) {
        self.end_line();
        while matches!(self.lines.last(), Some(Line::Blank)) {
            self.lines.pop();
        }
    }

    /// The gap up to `at` at a line boundary: comments on the current line
    /// stay at its end, the others get lines of their own at `depth`, and a
    /// run of blank lines becomes one (if `blanks`).
    fn between(&mut self, at: usize, depth: usize, blanks: bool) {
        let mut newlines = 0;
        for t in self.trivia(at) {
            match t {
                Trivia::Newline => newlines += 1,
                Trivia::Comment(c) if newlines == 0 && self.cur.is_some() => self.trail(c),
                Trivia::Comment(c) => {
                    self.end_line();
                    if newlines >= 2 && blanks {
                        self.blank();
                    }
                    self.comments.push(c.to_string());
                    self.lines.push(Line::Comment {
                        depth,
                        text: c.to_string(),
                    });
                    newlines = 0;
                }
            }
        }
        self.pos = self.pos.max(at);
        self.end_line();
        if newlines >= 2 && blanks {
            self.blank();
        }
    }

    /// The gap up to `at` inside a line: any comment in it (after a `\r`)
    /// goes to the end of the line.
    fn inline(&mut self, at: usize) {
        for t in self.trivia(at) {
            if let Trivia::Comment(c) = t {
                self.trail(c);
            }
        }
        self.pos = self.pos.max(at);
    }

    /// A token as written.
    fn tok(&mut self, p: &Pair<'a, Rule>) {
        let s = p.as_span();
        self.inline(s.start());
        self.push(s.as_str());
        // Never back: a command's parameters may be printed before the
        // `until` written ahead of them.
        self.pos = self.pos.max(s.end());
    }

    /// A token, written as `text` (keywords and operators).
    fn word(&mut self, p: &Pair<'a, Rule>, text: &str) {
        let s = p.as_span();
        self.inline(s.start());
        self.push(text);
        self.pos = self.pos.max(s.end());
    }

    fn stmt(&mut self, p: Pair<'a, Rule>) {
        self.between(p.as_span().start(), self.depth, true);
        self.start_line();
        self.stmt_body(p);
    }

    fn stmt_body(&mut self, p: Pair<'a, Rule>) {
        let rule = p.as_rule();
        let mut parts = p.into_inner();
        match rule {
            Rule::let_stmt | Rule::param_stmt | Rule::assign_stmt => {
                for q in parts {
                    match q.as_rule() {
                        Rule::kw_let | Rule::kw_param => {
                            self.tok(&q);
                            self.push(" ");
                        }
                        Rule::ident => self.tok(&q),
                        _ => {
                            self.push(" = ");
                            self.expr(q);
                        }
                    }
                }
            }
            Rule::if_stmt | Rule::repeat_stmt | Rule::while_stmt => {
                for q in parts {
                    match q.as_rule() {
                        Rule::block => self.block(q),
                        Rule::kw_else => self.else_word(&q),
                        Rule::if_stmt => {
                            self.push(" ");
                            self.stmt_body(q);
                        }
                        Rule::expr => {
                            self.push(" ");
                            self.expr(q);
                        }
                        _ => self.tok(&q),
                    }
                }
            }
            Rule::for_stmt => {
                for q in parts {
                    match q.as_rule() {
                        Rule::kw_for => self.tok(&q),
                        Rule::ident => {
                            self.push(" ");
                            self.tok(&q);
                        }
                        Rule::block => self.block(q),
                        _ => {
                            if q.as_rule() == Rule::for_range {
                                self.push(" = ");
                            }
                            for r in q.into_inner() {
                                match r.as_rule() {
                                    Rule::expr => self.expr(r),
                                    // `to`, `step`, `in`
                                    _ => {
                                        self.push(" ");
                                        self.tok(&r);
                                        self.push(" ");
                                    }
                                }
                            }
                        }
                    }
                }
            }
            Rule::break_stmt | Rule::continue_stmt => {
                for q in parts {
                    self.tok(&q);
                }
            }
            Rule::def_stmt => {
                let mut params = 0;
                for q in parts {
                    match q.as_rule() {
                        Rule::kw_def => self.tok(&q),
                        Rule::ident if params == 0 => {
                            self.push(" ");
                            self.tok(&q);
                            self.push("(");
                            params = 1;
                        }
                        Rule::ident => {
                            if params > 1 {
                                self.push(", ");
                            }
                            params += 1;
                            self.tok(&q);
                        }
                        _ => {
                            self.push(")");
                            self.block(q);
                        }
                    }
                }
            }
            Rule::return_stmt => {
                for q in parts {
                    match q.as_rule() {
                        Rule::kw_return => self.tok(&q),
                        _ => {
                            self.push(" ");
                            self.expr(q);
                        }
                    }
                }
            }
            Rule::call_stmt => {
                for q in parts {
                    self.call(q);
                }
            }
            Rule::print_stmt => {
                let mut first = true;
                for q in parts {
                    if q.as_rule() == Rule::kw_print {
                        self.tok(&q);
                        continue;
                    }
                    self.push(if first { " " } else { ", " });
                    first = false;
                    self.expr(q);
                }
            }
            Rule::report_stmt | Rule::use_stmt | Rule::rhai_stmt | Rule::command => {
                if let Some(name) = parts.next() {
                    self.tok(&name);
                }
                // The canonical order: words and parameters, then `until`,
                // then `-> name` and `else` (docs/editors.md, "Formatting").
                let mut parts: Vec<_> = parts.collect();
                parts.sort_by_key(|q| match q.as_rule() {
                    Rule::until_clause => 1,
                    Rule::bind => 2,
                    Rule::else_clause => 3,
                    _ => 0,
                });
                for q in parts {
                    match q.as_rule() {
                        Rule::else_clause => {
                            for r in q.into_inner() {
                                match r.as_rule() {
                                    Rule::kw_else => self.else_word(&r),
                                    _ => self.block(r),
                                }
                            }
                        }
                        _ => {
                            self.push(" ");
                            self.part(q);
                        }
                    }
                }
            }
            // Every statement of the grammar is above; one added to it and
            // not here would be lost, which `format_source` refuses.
            _ => {}
        }
    }

    /// A part of a command (or of `report`, `use`, `rhai`).
    fn part(&mut self, q: Pair<'a, Rule>) {
        match q.as_rule() {
            Rule::named => {
                for r in q.into_inner() {
                    match r.as_rule() {
                        Rule::named_key => self.tok(&r),
                        _ => self.expr(r),
                    }
                }
            }
            Rule::until_clause => {
                for r in q.into_inner() {
                    match r.as_rule() {
                        Rule::kw_until => {
                            self.tok(&r);
                            self.push(" ");
                        }
                        _ => self.expr(r),
                    }
                }
            }
            Rule::bind => {
                self.push("-> ");
                for r in q.into_inner() {
                    self.tok(&r);
                }
            }
            Rule::expr => self.expr(q),
            // A string, a Rhai block: as written.
            _ => self.tok(&q),
        }
    }

    /// `else`: after the `}` on its line, unless a comment stands between
    /// them; then the comments keep their lines and `else` starts its own.
    fn else_word(&mut self, kw: &Pair<'a, Rule>) {
        let at = kw.as_span().start();
        let commented = self
            .trivia(at)
            .iter()
            .any(|t| matches!(t, Trivia::Comment(_)));
        if commented {
            self.between(at, self.depth, false);
            self.start_line();
        } else {
            self.push(" ");
        }
        self.word(kw, "else");
    }

    /// ` {`, the statements a level deeper, `}` on its own line; `{}` when
    /// there is nothing inside.
    fn block(&mut self, b: Pair<'a, Rule>) {
        let span = b.as_span();
        let close = span.end() - 1;
        self.inline(span.start());
        self.push(" {");
        self.pos = span.start() + 1;
        let mut stmts = b.into_inner().peekable();
        let empty = stmts.peek().is_none()
            && !self
                .trivia(close)
                .iter()
                .any(|t| matches!(t, Trivia::Comment(_)));
        if empty {
            self.push("}");
            self.pos = span.end();
            return;
        }
        if let Some(Line::Code { opens, .. }) = &mut self.cur {
            *opens = true;
        }
        self.depth += 1;
        for s in stmts {
            self.stmt(s);
        }
        self.between(close, self.depth, true);
        self.depth -= 1;
        self.pop_blanks();
        self.start_line();
        self.push("}");
        self.pos = span.end();
    }

    /// An expression: one space around infix operators, none after a unary
    /// `-`, parentheses where they were written.
    fn expr(&mut self, e: Pair<'a, Rule>) {
        let mut after_number = false;
        for q in e.into_inner() {
            let rule = q.as_rule();
            match rule {
                Rule::neg => self.word(&q, "-"),
                Rule::not => self.word(&q, "not "),
                Rule::or
                | Rule::and
                | Rule::eq
                | Rule::ne
                | Rule::le
                | Rule::ge
                | Rule::lt
                | Rule::gt
                | Rule::add
                | Rule::sub
                | Rule::mul
                | Rule::div
                | Rule::rem => {
                    self.push(" ");
                    self.tok(&q);
                    self.push(" ");
                }
                Rule::field => {
                    // `3 .x`: written `3.x` it would be a malformed number.
                    self.push(if after_number { " ." } else { "." });
                    for r in q.into_inner() {
                        self.tok(&r);
                    }
                }
                Rule::index => {
                    self.push("[");
                    for r in q.into_inner() {
                        self.expr(r);
                    }
                    self.push("]");
                }
                Rule::expr => {
                    self.push("(");
                    self.expr(q);
                    self.push(")");
                }
                Rule::call => self.call(q),
                Rule::list => {
                    self.push("[");
                    self.list(q.into_inner());
                    self.push("]");
                }
                _ => self.tok(&q),
            }
            after_number = rule == Rule::number;
        }
    }

    /// `name(a, b)`.
    fn call(&mut self, q: Pair<'a, Rule>) {
        let mut parts = q.into_inner();
        if let Some(callee) = parts.next() {
            self.tok(&callee);
        }
        self.push("(");
        self.list(parts);
        self.push(")");
    }

    /// Expressions, `, ` between them.
    fn list(&mut self, items: impl Iterator<Item = Pair<'a, Rule>>) {
        for (i, q) in items.enumerate() {
            if i > 0 {
                self.push(", ");
            }
            self.expr(q);
        }
    }

    fn render(&self, newline: &str) -> String {
        let mut out = String::new();
        for l in &self.lines {
            match l {
                Line::Blank => {}
                Line::Comment { depth, text } => {
                    out.push_str(&" ".repeat(depth * INDENT));
                    out.push_str(text);
                }
                Line::Code {
                    depth,
                    text,
                    trailing,
                    ..
                } => {
                    out.push_str(&" ".repeat(depth * INDENT));
                    out.push_str(text);
                    if let Some(c) = trailing.first() {
                        out.push_str("  ");
                        out.push_str(c);
                    }
                }
            }
            out.push_str(newline);
        }
        out
    }
}

/// A syntax tree with every span zeroed, to compare two layouts of a script.
fn erased(mut stmts: Vec<ast::Stmt>) -> Vec<ast::Stmt> {
    syntax::map_spans(&mut stmts, &|_| Span { start: 0, end: 0 });
    stmts
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(s: &str) -> String {
        format_source(s).unwrap_or_else(|e| panic!("{s:?}: {}", e.message))
    }

    #[test]
    fn spacing_and_indentation() {
        assert_eq!(
            f("let  x=1+2*( 3-4 )\nif x>1{\nhmove dx=-5  count=2 until light->h\n}\n"),
            "let x = 1 + 2 * (3 - 4)\nif x > 1 {\n  hmove dx=-5 count=2 until light -> h\n}\n"
        );
        assert_eq!(
            f("print a,b ,f( 1,[2 ,3] )[0] . y,- z,not  q"),
            "print a, b, f(1, [2, 3])[0].y, -z, not q\n"
        );
    }

    #[test]
    fn separators_blank_lines_and_else() {
        assert_eq!(
            f("\n\nhome;home\n\n\n\nrepeat 2 {\n\n home }\nif a {\n}\nelse {\n b\n\n}\n\n"),
            "home\nhome\n\nrepeat 2 {\n  home\n}\nif a {} else {\n  b\n}\n"
        );
    }

    #[test]
    fn comments_stay_where_they_were() {
        assert_eq!(
            f(
                "# top\nhome   # here\nif a { # open\n    # inside\n b\n      # before the end\n} # end\nelse { }\n"
            ),
            "# top\nhome  # here\nif a {  # open\n  # inside\n  b\n  # before the end\n}  # end\nelse {}\n"
        );
        // `#` in strings and Rhai blocks is not a comment.
        let s = "print \"a # b\"\nrhai {\n  let m = #{ a: 1 }; # not ours\n}\n";
        assert_eq!(f(s), s);
    }

    #[test]
    fn line_ends_and_continuations() {
        assert_eq!(
            f("home\r\nmove  x=1 \\\r\n z=2\r\n"),
            "home\r\nmove x=1 z=2\r\n"
        );
        assert_eq!(f(""), "");
        assert_eq!(f("  \n\n"), "");
    }

    #[test]
    fn a_number_keeps_its_field_apart() {
        assert_eq!(f("print 3 .x"), "print 3 .x\n");
    }

    #[test]
    fn a_script_that_does_not_parse_is_an_error() {
        let e = format_source("move x = 250 z=0\n").unwrap_err();
        assert_eq!(e.phase, Phase::Script);
        assert!(e.span.is_some());
    }
}
