//! Source text → AST with spans, by the pest grammar in `grammar/arm.pest`
//! and operator-precedence climbing for expressions. Parse errors become [`Error`]s with
//! the position pest reports, worded for people.

pub mod ast;
mod recover;
mod reuse;
pub mod rhai_block;
mod search;
mod tree;

use crate::diag::{Code, Error};
use crate::source::Span;
use ast::*;
use pest::Parser;
use tree::{Pair, Pairs, Tree};

#[derive(pest_derive::Parser)]
#[grammar = "../grammar/arm.pest"]
struct ArmParser;

/// Limits that keep the parser's memory and recursion bounded.
pub const MAX_SOURCE_BYTES: usize = crate::source::MAX_SCRIPT_BYTES;
pub const MAX_NESTING: usize = 64;
/// Longest `else if` chain (counted along any path through nested chains):
/// each link nests one level in the parse, the AST, the compiler and the check.
pub const MAX_ELSE_IF: usize = 256;

/// Parse a whole script; the first error ends it.
pub fn parse(src: &str) -> Result<Vec<Stmt>, Error> {
    parse_once(src).map_err(|f| f.error)
}

pub use recover::{parse_all, read_all};
pub use reuse::{map_spans, reparse, reparse_in};

/// Why a parse stopped, for the recovery ([`recover`]).
pub(crate) enum Stop {
    /// A statement is wrong: go on after it.
    Statement,
    /// The block opened by the `{` at this offset is never closed.
    NeverClosed(usize),
    /// A block statement lacks its `{`: its line's code ends at this offset.
    MissingOpen(usize),
    /// Nothing after it can be read.
    Fatal,
}

/// A parse's first error, and what the recovery may do about it.
pub(crate) struct Failure {
    pub error: Error,
    pub stop: Stop,
}

impl Failure {
    fn statement(error: Error) -> Failure {
        Failure {
            error,
            stop: Stop::Statement,
        }
    }
    fn fatal(error: Error) -> Failure {
        Failure {
            error,
            stop: Stop::Fatal,
        }
    }
}

fn parse_once(src: &str) -> Result<Vec<Stmt>, Failure> {
    let tree = checked_tree(src)?;
    ast_of(&tree).map_err(Failure::statement)
}

/// The parse tree of a script within the limits (its size, its nesting):
/// the generated reader's ([`tree`]); where it refuses the text, pest's
/// error. The reader refuses what pest refuses (`tree`'s tests), so pest
/// reads only the scripts that are wrong; were they ever to disagree, pest's
/// tree is taken.
fn checked_tree(src: &str) -> Result<Tree<'_>, Failure> {
    within_limits(src)?;
    if let Some(tree) = Tree::read(src) {
        return Ok(tree);
    }
    match ArmParser::parse(Rule::program, src) {
        Ok(pairs) => Ok(Tree::from_pest(src, pairs)),
        Err(e) => Err(Failure::statement(parse_error(src, e))),
    }
}

/// The script's size and nesting within what the parser and the stages
/// after it are built for.
fn within_limits(src: &str) -> Result<(), Failure> {
    if src.len() > MAX_SOURCE_BYTES {
        return Err(Failure::fatal(
            Error::script(
                Code::Syntax,
                format!(
                    "the script is {} bytes; the limit is {MAX_SOURCE_BYTES}",
                    src.len()
                ),
                Span::new(0, 0),
            )
            .help("split it into smaller scripts; Rhai libraries (`use`) can hold shared code"),
        ));
    }
    check_nesting(src)
}

/// The AST of a parse tree.
fn ast_of(tree: &Tree<'_>) -> Result<Vec<Stmt>, Error> {
    let program = tree
        .pairs()
        .next()
        .map(|p| p.into_inner())
        .into_iter()
        .flatten();
    let mut out = Vec::new();
    for p in program {
        if p.as_rule() == Rule::EOI {
            break;
        }
        out.push(stmt(p)?);
    }
    Ok(out)
}

/// Whether the reader generated from the grammar and pest's parser agree
/// on a script within the parser's limits (`Ok(false)` outside them,
/// where neither reads it): `Ok(whether it parses)`, or what differs. For
/// the fuzz target `parse`; `tree`'s tests ask the same.
#[doc(hidden)]
pub fn readers_agree(src: &str) -> Result<bool, String> {
    if within_limits(src).is_err() {
        return Ok(false);
    }
    tree::agree(src)
}

/// As [`parse`], with pest's parse tree the AST was made from (every
/// token with its span): one parse for the formatter (`crate::fmt`), which
/// lays the tree out and compares the ASTs.
pub fn parse_with_tree(src: &str) -> Result<(pest::iterators::Pairs<'_, Rule>, Vec<Stmt>), Error> {
    within_limits(src).map_err(|f| f.error)?;
    let pairs = ArmParser::parse(Rule::program, src).map_err(|e| parse_error(src, e))?;
    let ast = ast_of(&Tree::from_pest(src, pairs.clone()))?;
    Ok((pairs, ast))
}

/// Find unbalanced braces and parentheses before pest does, so the message can
/// point at the opening brace, and refuse nesting deep enough to exhaust the
/// stack: blocks and brackets deeper than [`MAX_NESTING`], and `else if`
/// chains (each `else if` nests one level in the parse) longer than
/// [`MAX_ELSE_IF`] along any path. Inline Rhai is skipped where the
/// grammar ends it ([`rhai_block::block_end`]: Rhai's own strings,
/// characters and comments).
fn check_nesting(src: &str) -> Result<(), Failure> {
    let mut stack: Vec<(char, usize)> = Vec::new();
    // `else if`s of the chain going on at each open block (the script is the first).
    let mut chains: Vec<usize> = vec![0];
    let mut at_stmt_start = true;
    let bytes = src.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        match c {
            b'#' => {
                // To the line's end (a comment is most of a commented script).
                i = search::find1(b'\n', &bytes[i..]).map_or(bytes.len(), |n| i + n);
                continue;
            }
            b'"' => {
                at_stmt_start = false;
                let open = i;
                i += 1;
                while i < bytes.len() && bytes[i] != b'"' && bytes[i] != b'\n' {
                    if bytes[i] == b'\\' {
                        i += 1;
                    }
                    i += 1;
                }
                if bytes.get(i) != Some(&b'"') {
                    return Err(Failure::statement(
                        Error::script(
                            Code::Unterminated,
                            "this string is never closed",
                            Span::new(open, open + 1),
                        )
                        .help("close it with `\"` on the same line"),
                    ));
                }
            }
            b'\n' | b';' => at_stmt_start = true,
            b'a'..=b'z' | b'A'..=b'Z' | b'_' if i == 0 || !is_word_byte(bytes[i - 1]) => {
                let end = word_end(bytes, i);
                let word = &src[i..end];
                if at_stmt_start && word != "else" {
                    // A new statement ends the chain before it.
                    if let Some(n) = chains.last_mut() {
                        *n = 0;
                    }
                }
                at_stmt_start = false;
                if word == "else" {
                    let mut j = end;
                    loop {
                        match bytes.get(j) {
                            Some(b' ' | b'\t' | b'\r') => j += 1,
                            Some(b'\\') if bytes.get(j + 1) == Some(&b'\n') => j += 2,
                            _ => break,
                        }
                    }
                    if src[j..].starts_with("if")
                        && !bytes.get(j + 2).is_some_and(|b| is_word_byte(*b))
                    {
                        if let Some(n) = chains.last_mut() {
                            *n += 1;
                        }
                        if chains.iter().sum::<usize>() > MAX_ELSE_IF {
                            return Err(Failure::fatal(Error::script(
                                Code::Budget,
                                format!("this `else if` chain is longer than {MAX_ELSE_IF}"),
                                Span::new(i, j + 2),
                            )
                            .help("test the cases in a loop over a list, or split the chain into separate `if`s")));
                        }
                    }
                }
                i = end;
                continue;
            }
            b'{' if after_rhai_keyword(&src[..i]) => match rhai_block::block_end(&src[i + 1..]) {
                rhai_block::End::Closed(k) => {
                    i += k + 2;
                    at_stmt_start = true;
                    continue;
                }
                rhai_block::End::Open(_) => {
                    return Err(Failure::fatal(
                        Error::script(
                            Code::Unterminated,
                            "this Rhai block is never closed",
                            Span::new(i, i + 1),
                        )
                        .label("`{` opened here")
                        .help("add a matching `}` (outside Rhai's strings and comments)"),
                    ));
                }
            },
            b'{' | b'(' | b'[' => {
                at_stmt_start = c == b'{';
                if c == b'{' {
                    chains.push(0);
                }
                stack.push((c as char, i));
                if stack.len() > MAX_NESTING {
                    return Err(Failure::fatal(
                        Error::script(
                            Code::Syntax,
                            format!("blocks and brackets nest deeper than {MAX_NESTING} levels"),
                            Span::new(i, i + 1),
                        )
                        .help("split the script into shallower blocks"),
                    ));
                }
            }
            b'}' | b')' | b']' => {
                let want = match c {
                    b'}' => '{',
                    b')' => '(',
                    _ => '[',
                };
                match stack.pop() {
                    Some((open, _)) if open == want => {}
                    Some((open, at)) => {
                        let (l, col) = crate::source::line_col(src, at);
                        return Err(Failure::fatal(
                            Error::script(
                                Code::Unterminated,
                                format!("`{}` closes `{open}` opened earlier", c as char),
                                Span::new(i, i + 1),
                            )
                            .label(format!("expected `{}` first", closer(open)))
                            .help(format!(
                                "close the `{open}` of line {l}, column {col} with `{}` before this",
                                closer(open)
                            )),
                        ));
                    }
                    None if c == b'}'
                        && let Some(f) = missing_open(src, i) =>
                    {
                        return Err(f);
                    }
                    None => {
                        return Err(Failure::statement(
                            Error::script(
                                Code::Unterminated,
                                format!("`{}` has nothing to close", c as char),
                                Span::new(i, i + 1),
                            )
                            .help(format!(
                                "remove it, or open it earlier with `{}`",
                                opener(c as char)
                            )),
                        ));
                    }
                }
                if c == b'}' {
                    chains.pop();
                    at_stmt_start = true;
                }
            }
            b' ' | b'\t' | b'\r' => {}
            _ => at_stmt_start = false,
        }
        i += 1;
    }
    if let Some((open, at)) = stack.pop() {
        let what = if open == '{' { "block" } else { "bracket" };
        let error = Error::script(
            Code::Unterminated,
            format!("this {what} is never closed"),
            Span::new(at, at + 1),
        )
        .label(format!("`{open}` opened here"))
        .help(format!("add a matching `{}`", closer(open)));
        return Err(match open {
            '{' => Failure {
                error,
                stop: Stop::NeverClosed(at),
            },
            _ => Failure::statement(error),
        });
    }
    Ok(())
}

/// The words that open a block on the line they start.
const BLOCK_WORDS: &[&str] = &["for", "repeat", "while", "if", "else", "def"];

/// A `}` with nothing to close, at `close`: the nearest line before it, at
/// its level, that starts a block statement but has no `{` (`for i = 1 to
/// 3` and a new line), as the error, at that line.
fn missing_open(src: &str, close: usize) -> Option<Failure> {
    let mut balance = 0i32;
    let mut end = src[..close].rfind('\n')?;
    loop {
        let start = src[..end].rfind('\n').map_or(0, |i| i + 1);
        let line = &src[start..end];
        let code = line.split('#').next().unwrap_or("");
        balance += code.matches('}').count() as i32 - code.matches('{').count() as i32;
        let head = code.trim_start().trim_start_matches('}').trim_start();
        let word: String = head
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
            .collect();
        if balance == 0 && !code.contains(['{', '}']) && BLOCK_WORDS.contains(&word.as_str()) {
            let at = start + (line.len() - line.trim_start().len());
            let code_end = start + code.trim_end().len();
            let (close_line, _) = crate::source::line_col(src, close);
            let error = Error::script(
                Code::Syntax,
                format!("`{word}` opens a block, but this line has no `{{`"),
                Span::new(at, code_end),
            )
            .label("`{` expected at the end of the line")
            .help(format!(
                "end the line with `{{`: `{} {{` (the `}}` of line {close_line} closes it)",
                code.trim()
            ));
            return Some(Failure {
                error,
                stop: Stop::MissingOpen(code_end),
            });
        }
        if start == 0 {
            return None;
        }
        end = start - 1;
    }
}

fn is_word_byte(b: u8) -> bool {
    b.is_ascii_alphanumeric() || b == b'_'
}

fn word_end(bytes: &[u8], mut i: usize) -> usize {
    while i < bytes.len() && is_word_byte(bytes[i]) {
        i += 1;
    }
    i
}

/// Whether text ends with the word `rhai`, before spaces and `\`-newlines.
fn after_rhai_keyword(before: &str) -> bool {
    let mut t = before.trim_end_matches([' ', '\t', '\r']);
    while let Some(r) = t
        .strip_suffix('\n')
        .and_then(|r| r.trim_end_matches('\r').strip_suffix('\\'))
    {
        t = r.trim_end_matches([' ', '\t', '\r']);
    }
    t.strip_suffix("rhai")
        .is_some_and(|r| !r.bytes().next_back().is_some_and(is_word_byte))
}

/// The index of the closing quote of a Rhai string opened at `open` (or the
/// end of the text), as the grammar's `rhai_string` reads it.
fn opener(close: char) -> char {
    match close {
        '}' => '{',
        ')' => '(',
        _ => '[',
    }
}

fn closer(open: char) -> char {
    match open {
        '{' => '}',
        '(' => ')',
        _ => ']',
    }
}

fn rule_name(r: &Rule) -> Option<&'static str> {
    Some(match r {
        Rule::expr | Rule::prefix | Rule::postfixed | Rule::primary => "an expression",
        Rule::number => "a number",
        Rule::string => "a string",
        Rule::ident | Rule::callee => "a name",
        Rule::named => "`key=value`",
        Rule::block => "`{`",
        Rule::stmt | Rule::command => "a statement",
        Rule::EOI => "the end of the script",
        Rule::kw_to => "`to`",
        Rule::kw_in => "`in`",
        Rule::for_range | Rule::for_in => "`= <from> to <to>` or `in <list>`",
        Rule::sep => "a new line",
        Rule::infix => "an operator",
        Rule::until_clause => "`until`",
        Rule::bind => "`->`",
        Rule::else_clause | Rule::kw_else => "`else`",
        Rule::rhai_block => "`{` and Rhai code",
        _ => return None,
    })
}

fn parse_error(src: &str, e: pest::error::Error<Rule>) -> Error {
    use pest::error::{ErrorVariant, InputLocation};
    let (start, end) = match e.location {
        InputLocation::Pos(p) => (p, p),
        InputLocation::Span((a, b)) => (a, b),
    };
    // Point at the whole offending token when there is one.
    let tok_end = src[start.min(src.len())..]
        .find(|c: char| c.is_whitespace())
        .map_or(src.len(), |n| start + n)
        .max(end);
    let found = &src[start.min(src.len())..tok_end.min(src.len())];
    let mut expected: Vec<&str> = match &e.variant {
        ErrorVariant::ParsingError { positives, .. } => {
            positives.iter().filter_map(rule_name).collect()
        }
        ErrorVariant::CustomError { .. } => vec![],
    };
    expected.sort();
    expected.dedup();
    let found_text = if found.is_empty() {
        if start >= src.len() {
            "the end of the script".to_string()
        } else {
            "the end of the line".to_string()
        }
    } else {
        format!("`{}`", found.chars().take(40).collect::<String>())
    };
    let msg = if expected.is_empty() {
        format!("unexpected {found_text}")
    } else {
        format!("expected {}, found {found_text}", join_or(&expected))
    };
    let err = Error::script(Code::Syntax, msg, Span::new(start, tok_end.max(start)));
    // pest cannot name a literal it expected; a non-ASCII name is the usual cause.
    let line_end = src[start.min(src.len())..]
        .find(['\n', '#', '"'])
        .map_or(src.len(), |n| start + n);

    if let Some((i, c)) = src[start.min(src.len())..line_end]
        .char_indices()
        .find(|(_, c)| !c.is_ascii())
    {
        let at = start + i;
        return Error::script(
            Code::Syntax,
            format!("`{c}` cannot be part of a name"),
            Span::new(at, at + c.len_utf8()),
        )
        .help("names use ASCII letters, digits and `_` (strings and comments may hold any text)");
    }

    let stmt_start = recover::statement_start(src, start);
    let head = &src[stmt_start.min(start)..];
    let first_word: String = head
        .chars()
        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
        .collect();
    // What follows the first word: `=` or `(` make it a name, not a slip.
    let after_word = head[first_word.len()..].trim_start();
    let misspelt = (!first_word.is_empty()
        && crate::lang::usage_of(&first_word).is_none()
        && !crate::lang::KEYWORDS.contains(&first_word.as_str())
        && !after_word.starts_with(['=', '(']))
    .then(|| crate::diag::did_you_mean(&first_word, crate::lang::words()))
    .flatten();
    if let Some(w) = misspelt {
        // A slip of a word of the language: say so, at the word.
        let at = stmt_start.min(start);
        let help = match crate::lang::usage_of(w) {
            Some(u) => format!("did you mean `{w}`? usage: {u}"),
            None => format!("did you mean `{w}`?"),
        };
        return Error::script(
            Code::UnknownStatement,
            format!("unknown statement `{first_word}`"),
            Span::new(at, at + first_word.len()),
        )
        .help(help);
    }
    let keyword_statement = crate::lang::find(&first_word).is_none()
        && crate::lang::KEYWORD_USAGE
            .iter()
            .any(|(w, _)| *w == first_word);
    let help = if expected.contains(&"a name")
        && crate::lang::KEYWORDS.contains(&found.trim_matches('`'))
    {
        format!("`{found}` is a word of the language: choose another name")
    } else if keyword_statement && let Some(u) = crate::lang::usage_of(&first_word) {
        format!("usage: {u}")
    } else if found.starts_with('=') || found.starts_with(':') {
        "parameters are written `key=value`, with no spaces around `=`".to_string()
    } else if expected.contains(&"`{`") && found_text == "the end of the line" {
        let code = src[stmt_start.min(start)..start].trim_end();
        format!("a block opens with `{{` at the end of its first line: `{code} {{`")
    } else if let Some(u) = crate::lang::usage_of(&first_word) {
        format!("usage: {u}")
    } else if expected.contains(&"the end of the script") || expected.contains(&"a new line") {
        "one statement per line: start a new line (or write `;`) before it".to_string()
    } else {
        "docs/language.md shows the form of every statement".to_string()
    };
    err.help(help)
}

fn join_or(items: &[&str]) -> String {
    match items {
        [] => String::new(),
        [a] => a.to_string(),
        [rest @ .., last] => format!("{} or {last}", rest.join(", ")),
    }
}

fn ident(p: Pair) -> Ident {
    Ident {
        name: p.as_str().to_string(),
        span: p.as_span(),
    }
}

fn block(p: Pair) -> Result<Block, Error> {
    p.into_inner().map(stmt).collect()
}

fn stmt(p: Pair) -> Result<Stmt, Error> {
    let span: Span = p.as_span();
    let rule = p.as_rule();
    let mut it = p.into_inner();
    let kind = match rule {
        Rule::let_stmt => {
            it.next(); // kw
            let name = ident(next(&mut it)?);
            StmtKind::Let(name, expr(next(&mut it)?)?)
        }
        Rule::param_stmt => {
            it.next();
            let name = ident(next(&mut it)?);
            let default = it.next().map(expr).transpose()?;
            StmtKind::Param(name, default)
        }
        Rule::assign_stmt => {
            let name = ident(next(&mut it)?);
            StmtKind::Assign(name, expr(next(&mut it)?)?)
        }
        Rule::if_stmt => {
            it.next();
            let cond = expr(next(&mut it)?)?;
            let then = block(next(&mut it)?)?;
            let mut els = None;
            for q in it {
                match q.as_rule() {
                    Rule::block => els = Some(block(q)?),
                    Rule::if_stmt => els = Some(vec![stmt(q)?]),
                    _ => {}
                }
            }
            StmtKind::If(cond, then, els)
        }
        Rule::repeat_stmt | Rule::while_stmt => {
            it.next();
            let e = expr(next(&mut it)?)?;
            let body = block(next(&mut it)?)?;
            if rule == Rule::repeat_stmt {
                StmtKind::Repeat(e, body)
            } else {
                StmtKind::While(e, body)
            }
        }
        Rule::for_stmt => {
            it.next();
            let var = ident(next(&mut it)?);
            let how = next(&mut it)?;
            let kind = match how.as_rule() {
                Rule::for_range => {
                    let mut h = how
                        .into_inner()
                        .filter(|q| q.as_rule() == Rule::expr)
                        .map(expr);
                    let missing = || {
                        Error::new(
                            crate::diag::Phase::Script,
                            Code::Syntax,
                            "internal: the parse tree is missing a part",
                        )
                    };
                    let from = h.next().ok_or_else(missing)??;
                    let to = h.next().ok_or_else(missing)??;
                    let step = h.next().transpose()?;
                    ForKind::Range { from, to, step }
                }
                _ => {
                    let mut h = how.into_inner();
                    h.next();
                    ForKind::In(expr(next(&mut h)?)?)
                }
            };
            StmtKind::For(var, kind, block(next(&mut it)?)?)
        }
        Rule::break_stmt => StmtKind::Break,
        Rule::continue_stmt => StmtKind::Continue,
        Rule::def_stmt => {
            it.next();
            let name = ident(next(&mut it)?);
            let mut params = vec![];
            let mut body = vec![];
            for q in it {
                match q.as_rule() {
                    Rule::ident => params.push(ident(q)),
                    Rule::block => body = block(q)?,
                    _ => {}
                }
            }
            StmtKind::Def(name, params, body)
        }
        Rule::return_stmt => {
            it.next();
            StmtKind::Return(it.next().map(expr).transpose()?)
        }
        Rule::call_stmt => {
            let call = primary(next(&mut it)?)?;
            match call.kind {
                ExprKind::Call(name, args) => StmtKind::Call(name, args),
                _ => {
                    return Err(Error::script(Code::Syntax, "unexpected input", span)
                        .help("a call is written `name(value, …)`"));
                }
            }
        }
        Rule::print_stmt => {
            it.next();
            StmtKind::Print(it.map(expr).collect::<Result<_, _>>()?)
        }
        Rule::report_stmt => {
            it.next();
            StmtKind::Report(it.map(named).collect::<Result<_, _>>()?)
        }
        Rule::use_stmt => {
            it.next();
            StmtKind::Use(unescape(next(&mut it)?))
        }
        Rule::rhai_stmt => {
            it.next();
            let code = next(&mut it)?.into_inner().next();
            let (text, cspan) = match code {
                Some(c) => (c.as_str().to_string(), c.as_span()),
                None => (String::new(), span),
            };
            return Ok(Stmt {
                kind: StmtKind::Rhai(text),
                span: cspan,
            });
        }
        Rule::command => {
            let name = ident(next(&mut it)?);
            let mut c = Command {
                name,
                positional: vec![],
                named: vec![],
                until: None,
                bind: None,
                else_block: None,
            };
            for q in it {
                match q.as_rule() {
                    Rule::named => c.named.push(named(q)?),
                    Rule::empty_named => {
                        let key = q.as_str().trim_end_matches('=');
                        return Err(Error::script(
                            Code::MissingParam,
                            format!("`{key}=` has no value"),
                            q.as_span(),
                        )
                        .help(format!("write a value right after `=`, e.g. `{key}=10`")));
                    }
                    Rule::expr => c.positional.push(expr(q)?),
                    Rule::until_clause => {
                        let mut inner = q.into_inner();
                        inner.next();
                        c.until = Some(expr(next(&mut inner)?)?);
                    }
                    Rule::bind => c.bind = Some(ident(next(&mut q.into_inner())?)),
                    Rule::else_clause => {
                        let b = q.into_inner().find(|x| x.as_rule() == Rule::block);
                        c.else_block = Some(match b {
                            Some(b) => block(b)?,
                            None => vec![],
                        });
                    }
                    _ => {}
                }
            }
            StmtKind::Command(c)
        }
        _ => {
            return Err(Error::script(Code::Syntax, "unexpected input", span)
                .help("docs/language.md shows the form of every statement"));
        }
    };
    Ok(Stmt { kind, span })
}

fn next<'t, 'i>(it: &mut Pairs<'t, 'i>) -> Result<Pair<'t, 'i>, Error> {
    it.next().ok_or_else(internal)
}

fn named(p: Pair) -> Result<Named, Error> {
    let mut it = p.into_inner();
    let key = ident(next(&mut next(&mut it)?.into_inner())?);
    let value = expr(next(&mut it)?)?;
    Ok(Named { key, value })
}

fn unescape(p: Pair) -> String {
    let raw = p.into_inner().next().map_or("", |x| x.as_str());
    let mut out = String::with_capacity(raw.len());
    let mut chars = raw.chars();
    while let Some(c) = chars.next() {
        if c == '\\' {
            match chars.next() {
                Some('n') => out.push('\n'),
                Some('t') => out.push('\t'),
                Some(o) => out.push(o),
                None => {}
            }
        } else {
            out.push(c);
        }
    }
    out
}

/// Deepest expression tree accepted: compiling and dropping a tree recurse.
pub const MAX_EXPR_DEPTH: u32 = 200;

/// A node over children of the given depth, refused when the tree gets too deep.
fn node(kind: ExprKind, span: Span, below: u32) -> Result<Expr, Error> {
    let depth = below + 1;
    if depth > MAX_EXPR_DEPTH {
        return Err(Error::script(
            Code::Budget,
            format!("this expression nests deeper than {MAX_EXPR_DEPTH} levels"),
            span,
        )
        .help("split it with `let` into smaller parts"));
    }
    Ok(Expr { kind, span, depth })
}

/// Binding power of an operator, lowest first: as `or < and < not <
/// comparisons < + - < * / % < unary minus`; postfix `.f` and `[i]` bind
/// tighter than all and apply to their primary directly.
fn power(r: Rule) -> u8 {
    match r {
        Rule::or => 1,
        Rule::and => 2,
        Rule::not => 3,
        Rule::eq | Rule::ne | Rule::lt | Rule::le | Rule::gt | Rule::ge => 4,
        Rule::add | Rule::sub => 5,
        Rule::mul | Rule::div | Rule::rem => 6,
        _ => 7, // neg
    }
}

fn bin_op(r: Rule) -> BinOp {
    match r {
        Rule::or => BinOp::Or,
        Rule::and => BinOp::And,
        Rule::eq => BinOp::Eq,
        Rule::ne => BinOp::Ne,
        Rule::lt => BinOp::Lt,
        Rule::le => BinOp::Le,
        Rule::gt => BinOp::Gt,
        Rule::ge => BinOp::Ge,
        Rule::add => BinOp::Add,
        Rule::sub => BinOp::Sub,
        Rule::mul => BinOp::Mul,
        Rule::div => BinOp::Div,
        _ => BinOp::Rem,
    }
}

/// An operator waiting for its right operand.
enum Pending {
    Prefix(UnOp, Span),
    Infix(BinOp),
}

/// Apply the operator on top of `ops` to the operands on top of `vals`.
fn reduce(vals: &mut Vec<Expr>, ops: &mut Vec<(Pending, u8)>) -> Result<(), Error> {
    let (Some((op, _)), Some(rhs)) = (ops.pop(), vals.pop()) else {
        return Err(internal());
    };
    let e = match op {
        Pending::Prefix(o, at) => {
            let (span, d) = (at.to(rhs.span), rhs.depth);
            node(ExprKind::Unary(o, Box::new(rhs)), span, d)?
        }
        Pending::Infix(o) => {
            let lhs = vals.pop().ok_or_else(internal)?;
            let span = lhs.span.to(rhs.span);
            let d = lhs.depth.max(rhs.depth);
            node(ExprKind::Binary(o, Box::new(lhs), Box::new(rhs)), span, d)?
        }
    };
    vals.push(e);
    Ok(())
}

/// An expression from its `expr` pair. Operator precedence is climbed with
/// two explicit stacks (shunting-yard), not by recursion, so a long run of
/// prefix operators (`- - - … 1`) ends in the depth error of [`node`]
/// instead of overflowing the stack; only brackets recurse, and
/// `check_nesting` bounds those.
pub fn expr(p: Pair) -> Result<Expr, Error> {
    let mut inner = p.into_inner();
    // One part alone is a primary (`5`, `x`, `"a"`: most values): no stacks
    // to allocate (issue 26).
    if inner.len() == 1
        && let Some(q) = inner.next()
    {
        return primary(q);
    }
    let mut vals: Vec<Expr> = Vec::new();
    let mut ops: Vec<(Pending, u8)> = Vec::new();
    for q in inner {
        let rule = q.as_rule();
        match rule {
            Rule::neg | Rule::not => {
                let o = if rule == Rule::neg {
                    UnOp::Neg
                } else {
                    UnOp::Not
                };
                ops.push((Pending::Prefix(o, q.as_span()), power(rule)));
            }
            Rule::or
            | Rule::and
            | Rule::eq
            | Rule::ne
            | Rule::lt
            | Rule::le
            | Rule::gt
            | Rule::ge
            | Rule::add
            | Rule::sub
            | Rule::mul
            | Rule::div
            | Rule::rem => {
                // Every infix operator is left-associative.
                let pw = power(rule);
                while ops.last().is_some_and(|(_, top)| *top >= pw) {
                    reduce(&mut vals, &mut ops)?;
                }
                ops.push((Pending::Infix(bin_op(rule)), pw));
            }
            Rule::field | Rule::index => {
                let lhs = vals.pop().ok_or_else(internal)?;
                let span = lhs.span.to(q.as_span());
                let (kind, d) = if rule == Rule::field {
                    let d = lhs.depth;
                    let f = ident(next(&mut q.into_inner())?);
                    (ExprKind::Field(Box::new(lhs), f), d)
                } else {
                    let i = expr(next(&mut q.into_inner())?)?;
                    let d = lhs.depth.max(i.depth);
                    (ExprKind::Index(Box::new(lhs), Box::new(i)), d)
                };
                vals.push(node(kind, span, d)?);
            }
            _ => vals.push(primary(q)?),
        }
    }
    while !ops.is_empty() {
        reduce(&mut vals, &mut ops)?;
    }
    match (vals.pop(), vals.is_empty()) {
        (Some(e), true) => Ok(e),
        _ => Err(internal()),
    }
}

fn internal() -> Error {
    Error::new(
        crate::diag::Phase::Script,
        Code::Syntax,
        "internal: the parse tree is missing a part",
    )
    .help("the grammar and the parser disagree: please report this with the script")
}

fn primary(p: Pair) -> Result<Expr, Error> {
    let span: Span = p.as_span();
    let kind = match p.as_rule() {
        Rule::number => {
            let v: f64 = p.as_str().parse().map_err(|_| {
                Error::script(
                    Code::BadParam,
                    format!("`{}` is not a number", p.as_str()),
                    span,
                )
                .help("write digits with at most one `.` and an optional exponent: `2.5`, `1e3`")
            })?;
            if !v.is_finite() {
                return Err(Error::script(
                    Code::BadParam,
                    format!("the number `{}` is too large", p.as_str()),
                    span,
                )
                .help("numbers go up to about 1.8e308; lengths are mm, angles degrees"));
            }
            ExprKind::Num(v)
        }
        Rule::bad_number => {
            let t = p.as_str();
            let help = if t.chars().filter(|c| *c == '.').count() > 1 {
                "a number has at most one decimal point"
            } else {
                "numbers carry no units: lengths are mm and angles degrees"
            };
            return Err(
                Error::script(Code::BadParam, format!("`{t}` is not a number"), span).help(help),
            );
        }
        Rule::string => ExprKind::Str(unescape(p)),
        Rule::boolean => ExprKind::Bool(p.as_str().starts_with('t')),
        Rule::ident => ExprKind::Var(p.as_str().to_string()),
        Rule::list => {
            let items: Vec<Expr> = p.into_inner().map(expr).collect::<Result<_, _>>()?;
            let d = items.iter().map(|e| e.depth).max().unwrap_or(0);
            return node(ExprKind::List(items), span, d);
        }
        Rule::call => {
            let mut it = p.into_inner();
            let name = ident(next(&mut it)?);
            let args: Vec<Expr> = it.map(expr).collect::<Result<_, _>>()?;
            let d = args.iter().map(|e| e.depth).max().unwrap_or(0);
            return node(ExprKind::Call(name, args), span, d);
        }
        Rule::expr => return expr(p),
        _ => {
            return Err(Error::script(Code::Syntax, "unexpected input", span)
                .help("docs/language.md lists the values and operators"));
        }
    };
    node(kind, span, 0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cmd(src: &str) -> Command {
        match parse(src).unwrap().remove(0).kind {
            StmtKind::Command(c) => c,
            k => panic!("{k:?}"),
        }
    }

    #[test]
    fn command_shape() {
        let c = cmd("hmove z=-10 dx=5 count=10 until light else { home }");
        assert_eq!(c.name.name, "hmove");
        assert_eq!(c.named.len(), 3);
        assert!(c.until.is_some());
        assert_eq!(c.else_block.as_ref().map(|b| b.len()), Some(1));
        let c = cmd("vmove up dz=2 max=40 -> top");
        assert_eq!(c.positional.len(), 1);
        assert_eq!(c.bind.unwrap().name, "top");
    }

    #[test]
    fn parameters_before_or_after_until() {
        // The same command either way; spans aside, the same parts in the same order.
        let a = cmd("grip until touch max=100");
        let b = cmd("grip max=100 until touch");
        assert_eq!(a.named.len(), 1);
        assert_eq!(a.named[0].key.name, "max");
        assert!(a.until.is_some() && b.until.is_some());
        let c = cmd("hmove dx=5 until light max=40 count=2 -> h else { home }");
        let keys: Vec<_> = c.named.iter().map(|n| n.key.name.as_str()).collect();
        assert_eq!(keys, ["dx", "max", "count"]);
        assert_eq!(c.bind.unwrap().name, "h");
        assert!(c.else_block.is_some());
        // A value after the condition is not a parameter: still an error.
        assert!(parse("grip until touch 100").is_err());
    }

    #[test]
    fn comments_end_at_a_line_end() {
        // `#` to the next `\n` or `\r`, wherever whitespace may be.
        let s = parse("home # a\r\nturn 5 # b\n# c\n  vmove up # d").unwrap();
        let names: Vec<_> = s
            .iter()
            .map(|st| match &st.kind {
                StmtKind::Command(c) => c.name.name.as_str(),
                k => panic!("{k:?}"),
            })
            .collect();
        assert_eq!(names, ["home", "turn", "vmove"]);
        // A lone `\r` ends the comment but not the line (it is whitespace):
        // `up` is a word of `vmove`.
        assert_eq!(cmd("vmove # a\rup").positional.len(), 1);
        // A `#` in a string is the string's; a comment hides what follows it.
        let s = parse("print \"# no\" # print 2").unwrap();
        let StmtKind::Print(items) = &s[0].kind else {
            panic!()
        };
        assert_eq!(items.len(), 1);
        assert!(matches!(&items[0].kind, ExprKind::Str(t) if t == "# no"));
    }

    #[test]
    fn one_value_alone_and_operators_in_any_order() {
        // The one-part shortcut and the stacks give the same trees.
        let s = parse("let a = (7)\nlet b = 1 - 2 + 3 * 4 / 5 % 6 <= 7 or x >= 8 and y != 9 == z")
            .unwrap();
        let StmtKind::Let(_, a) = &s[0].kind else {
            panic!()
        };
        assert!(matches!(a.kind, ExprKind::Num(v) if v == 7.0));
        let StmtKind::Let(_, b) = &s[1].kind else {
            panic!()
        };
        let ExprKind::Binary(BinOp::Or, l, r) = &b.kind else {
            panic!("{b:?}")
        };
        assert!(matches!(l.kind, ExprKind::Binary(BinOp::Le, _, _)));
        assert!(matches!(r.kind, ExprKind::Binary(BinOp::And, _, _)));
    }

    #[test]
    fn precedence() {
        let s = parse("let a = 1 + 2 * 3 > 4 and not b").unwrap();
        let StmtKind::Let(_, e) = &s[0].kind else {
            panic!()
        };
        let ExprKind::Binary(BinOp::And, l, _) = &e.kind else {
            panic!("{e:?}")
        };
        assert!(matches!(l.kind, ExprKind::Binary(BinOp::Gt, _, _)));
    }

    #[test]
    fn comments_blocks_and_else_on_next_line() {
        let s = parse("# c\nif a > 1 {\n  home # here\n}\nelse {\n  print \"x\", 2\n}\n").unwrap();
        assert!(matches!(&s[0].kind, StmtKind::If(_, t, Some(e)) if t.len() == 1 && e.len() == 1));
    }

    #[test]
    fn rhai_block_keeps_its_text() {
        let s = parse("rhai {\n let m = #{a: 1}; if x { \"}\" }\n}\nhome").unwrap();
        assert!(matches!(&s[0].kind, StmtKind::Rhai(t) if t.contains("#{a: 1}")));
        assert_eq!(s.len(), 2);
    }

    #[test]
    fn long_prefix_chains_are_a_depth_error_not_a_stack_overflow() {
        for src in [
            format!("let a = {}1", "- ".repeat(50_000)),
            format!("let a = {}true", "not ".repeat(50_000)),
            format!("let a = true{}", " == not true".repeat(5_000)),
        ] {
            let e = parse(&src).unwrap_err();
            assert_eq!(e.code, Code::Budget, "{}", e.message);
        }
        // Within the bound, the tree is as the precedence table says.
        let s = parse("let a = - - 1 * 2 == not not b").unwrap();
        let StmtKind::Let(_, e) = &s[0].kind else {
            panic!()
        };
        let ExprKind::Binary(BinOp::Eq, l, r) = &e.kind else {
            panic!("{e:?}")
        };
        assert!(matches!(l.kind, ExprKind::Binary(BinOp::Mul, _, _)));
        assert!(matches!(r.kind, ExprKind::Unary(UnOp::Not, _)));
        let s = parse("let a = not a == b and c").unwrap();
        let StmtKind::Let(_, e) = &s[0].kind else {
            panic!()
        };
        let ExprKind::Binary(BinOp::And, l, _) = &e.kind else {
            panic!("{e:?}")
        };
        assert!(
            matches!(&l.kind, ExprKind::Unary(UnOp::Not, x) if matches!(x.kind, ExprKind::Binary(BinOp::Eq, _, _)))
        );
    }

    fn chain(n: usize) -> String {
        let mut s = "if x == 0 {\n}".to_string();
        for i in 1..=n {
            s.push_str(&format!(" else if x == {i} {{\n}}"));
        }
        s + "\n"
    }

    #[test]
    fn else_if_chains_are_bounded_along_a_path() {
        assert!(parse(&chain(MAX_ELSE_IF)).is_ok());
        let e = parse(&chain(MAX_ELSE_IF + 1)).unwrap_err();
        assert_eq!(e.code, Code::Budget);
        // Separate chains do not add up; a chain inside a chain's block does.
        let two = format!("{}{}", chain(200), chain(200));
        assert!(parse(&two).is_ok());
        let inner = chain(100);
        let nested = format!("{}else if x == -1 {{\n{inner}}}\n", chain(200).trim_end());
        assert_eq!(parse(&nested).unwrap_err().code, Code::Budget);
    }

    #[test]
    fn braces_inside_rhai_comments_and_backticks_do_not_count() {
        for src in [
            "rhai {\n /* { { { */ let a = 1;\n}\nhome",
            "rhai {\n let a = `}`;\n}\nhome",
            "rhai {\n let a = \"}\n\";\n}\nhome",
            "rhai \\\n{\n let a = \"}\";\n}\nhome",
        ] {
            let s = parse(src).unwrap_or_else(|e| panic!("{src:?}: {}", e.message));
            assert_eq!(s.len(), 2, "{src:?}");
        }
    }

    #[test]
    fn unterminated_block_points_at_its_brace() {
        let e = parse("repeat 3 {\n home\n").unwrap_err();
        assert_eq!(e.code, Code::Unterminated);
        assert_eq!(e.span, Some(Span::new(9, 10)));
    }
}
