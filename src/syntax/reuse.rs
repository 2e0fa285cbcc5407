//! Reading a script again after an edit from the nearest unchanged point
//! (the language server, issue 26): the top-level statements before the
//! change and after it are kept (those after moved by the change's length),
//! and only the text between them is parsed. A statement's parse depends
//! only on the text from its first character on, so a kept statement reads
//! as it did — unless the text around the change joins two statements
//! (a line continuation, an `else` on the next line, a block opened or
//! closed), and then, or when the part parsed again has any error, the
//! caller parses the whole text instead. `tests/lsp.rs` checks the result
//! equals a whole parse on every one-line edit of the shipped scripts.

use super::ast::*;
use super::parse_once;
use crate::source::Span;

/// The AST of `new`, from the AST of `old` (a text that parsed without an
/// error); `None`: parse `new` whole.
pub fn reparse(old: &str, old_ast: &[Stmt], new: &str) -> Option<Vec<Stmt>> {
    let mut ast = old_ast.to_vec();
    reparse_in(old, &mut ast, new).then_some(ast)
}

/// As [`reparse`], in place: `ast`, the AST of `old`, becomes that of `new`
/// (the statements kept are neither copied nor, where the edit keeps the
/// text's length, visited); false, with `ast` unchanged: parse `new` whole.
pub fn reparse_in(old: &str, ast: &mut Vec<Stmt>, new: &str) -> bool {
    let Some((kept_before, first_after, middle)) = read_between(old, ast, new) else {
        return false;
    };
    let delta = new.len() as isize - old.len() as isize;
    let after = kept_before + middle.len();
    ast.splice(kept_before..first_after, middle);
    if delta != 0 {
        map_spans(&mut ast[after..], &shift(delta));
    }
    true
}

fn shift(by: isize) -> impl Fn(Span) -> Span {
    move |s: Span| Span::new(moved(s.start, by), moved(s.end, by))
}

/// How many statements of `old_ast` are kept before the change, the first
/// kept after it, and the part of `new` between them read.
fn read_between(old: &str, old_ast: &[Stmt], new: &str) -> Option<(usize, usize, Vec<Stmt>)> {
    if new.len() > super::MAX_SOURCE_BYTES {
        return None;
    }
    let (mut prefix, suffix) = crate::source::common_ends(old.as_bytes(), new.as_bytes());
    // On a character boundary (the common part may end inside one).
    while !new.is_char_boundary(prefix) || !old.is_char_boundary(prefix) {
        prefix -= 1;
    }
    let (old_end, new_end) = (old.len() - suffix, new.len() - suffix);
    // Kept before: statements that end before the change, with a line end
    // or `;` between them and it.
    let kept_before = old_ast
        .iter()
        .take_while(|s| s.span.end < prefix && old[s.span.end..prefix].contains(['\n', ';']))
        .count();
    // Kept after: statements that start after the change.
    let first_after = old_ast
        .iter()
        .position(|s| s.span.start >= old_end.max(prefix))
        .unwrap_or(old_ast.len());
    if first_after < kept_before {
        return None;
    }
    let from = old_ast[..kept_before].last().map_or(0, |s| s.span.end);
    let delta = new.len() as isize - old.len() as isize;
    let to = old_ast
        .get(first_after)
        .map_or(new.len(), |s| (s.span.start as isize + delta) as usize);
    if to < from.max(new_end) || !new.is_char_boundary(from) || !new.is_char_boundary(to) {
        return None;
    }
    let part = &new[from..to];
    // What would join the part to a kept statement: a line continuation
    // anywhere in it, an `else` at its start, or no line end or `;` at its
    // end before the statement kept after it.
    let ends_apart = to == new.len() || part.trim_end_matches([' ', '\t']).ends_with(['\n', ';']);
    if part.contains('\\') || starts_with_else(part) || !ends_apart {
        return None;
    }
    let mut middle = parse_once(part).ok()?;
    map_spans(&mut middle, &shift(from as isize));
    Some((kept_before, first_after, middle))
}

fn moved(at: usize, by: isize) -> usize {
    (at as isize + by).max(0) as usize
}

/// Whether a text's first word, past blanks and comments, is `else`.
fn starts_with_else(text: &str) -> bool {
    let mut rest = text;
    loop {
        rest = rest.trim_start_matches([' ', '\t', '\r', '\n', ';']);
        match rest.strip_prefix('#') {
            Some(r) => rest = r.find(['\n', '\r']).map_or("", |i| &r[i..]),
            None => break,
        }
    }
    rest.strip_prefix("else")
        .is_some_and(|r| !r.starts_with(|c: char| c.is_ascii_alphanumeric() || c == '_'))
}

/// Every span in a list of statements, mapped.
pub fn map_spans(stmts: &mut [Stmt], f: &dyn Fn(Span) -> Span) {
    for s in stmts {
        s.span = f(s.span);
        match &mut s.kind {
            StmtKind::Let(i, e) | StmtKind::Assign(i, e) => {
                i.span = f(i.span);
                map_expr(e, f);
            }
            StmtKind::Param(i, e) => {
                i.span = f(i.span);
                e.iter_mut().for_each(|e| map_expr(e, f));
            }
            StmtKind::If(c, then, els) => {
                map_expr(c, f);
                map_spans(then, f);
                if let Some(b) = els {
                    map_spans(b, f);
                }
            }
            StmtKind::Repeat(e, b) | StmtKind::While(e, b) => {
                map_expr(e, f);
                map_spans(b, f);
            }
            StmtKind::For(i, how, b) => {
                i.span = f(i.span);
                match how {
                    ForKind::Range { from, to, step } => {
                        map_expr(from, f);
                        map_expr(to, f);
                        step.iter_mut().for_each(|e| map_expr(e, f));
                    }
                    ForKind::In(e) => map_expr(e, f),
                }
                map_spans(b, f);
            }
            StmtKind::Break | StmtKind::Continue | StmtKind::Rhai(_) | StmtKind::Use(_) => {}
            StmtKind::Def(i, ps, b) => {
                i.span = f(i.span);
                ps.iter_mut().for_each(|p| p.span = f(p.span));
                map_spans(b, f);
            }
            StmtKind::Return(e) => e.iter_mut().for_each(|e| map_expr(e, f)),
            StmtKind::Call(i, es) => {
                i.span = f(i.span);
                es.iter_mut().for_each(|e| map_expr(e, f));
            }
            StmtKind::Print(es) => es.iter_mut().for_each(|e| map_expr(e, f)),
            StmtKind::Report(ns) => ns.iter_mut().for_each(|n| map_named(n, f)),
            StmtKind::Unparsed(b, names) => {
                if let Some(b) = b {
                    map_spans(b, f);
                }
                names.iter_mut().for_each(|n| n.span = f(n.span));
            }
            StmtKind::Command(c) => {
                c.name.span = f(c.name.span);
                c.positional.iter_mut().for_each(|e| map_expr(e, f));
                c.named.iter_mut().for_each(|n| map_named(n, f));
                if let Some(u) = &mut c.until {
                    map_expr(u, f);
                }
                if let Some(b) = &mut c.bind {
                    b.span = f(b.span);
                }
                if let Some(b) = &mut c.else_block {
                    map_spans(b, f);
                }
            }
        }
    }
}

fn map_named(n: &mut Named, f: &dyn Fn(Span) -> Span) {
    n.key.span = f(n.key.span);
    map_expr(&mut n.value, f);
}

fn map_expr(e: &mut Expr, f: &dyn Fn(Span) -> Span) {
    e.span = f(e.span);
    match &mut e.kind {
        ExprKind::Num(_) | ExprKind::Str(_) | ExprKind::Bool(_) | ExprKind::Var(_) => {}
        ExprKind::List(es) => es.iter_mut().for_each(|e| map_expr(e, f)),
        ExprKind::Unary(_, x) => map_expr(x, f),
        ExprKind::Binary(_, a, b) | ExprKind::Index(a, b) => {
            map_expr(a, f);
            map_expr(b, f);
        }
        ExprKind::Call(i, es) => {
            i.span = f(i.span);
            es.iter_mut().for_each(|e| map_expr(e, f));
        }
        ExprKind::Field(x, i) => {
            map_expr(x, f);
            i.span = f(i.span);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn whole(t: &str) -> Vec<Stmt> {
        super::super::parse(t).expect("it parses")
    }

    /// The reparse, where it answers, equals the whole parse.
    fn same(old: &str, new: &str) -> bool {
        let got = reparse(old, &whole(old), new);
        if let Some(g) = &got {
            assert_eq!(g, &whole(new), "{old:?} → {new:?}");
        }
        got.is_some()
    }

    #[test]
    fn an_edit_inside_a_statement_reads_only_it_again() {
        let old = "home\nturn 5\nif x > 1 {\n  print 1\n}\nhmove dx=5 count=2\n";
        assert!(same(old, &old.replace("turn 5", "turn 15")));
        assert!(same(old, &old.replace("print 1", "print 1, 2")));
        assert!(same(old, &old.replace("home\n", "home\n# new\n")));
        assert!(same(old, &format!("# top\n{old}")));
        assert!(same(old, &old.replace("count=2\n", "count=2\nturn 3\n")));
    }

    #[test]
    fn what_joins_statements_is_read_whole() {
        let old = "if x > 1 {\n  print 1\n}\n\nturn 5\n";
        // An `else` after the `if`, a line continuation, a block left open.
        assert!(!same(old, &old.replace("}\n\n", "}\nelse { print 2 }\n")));
        assert!(!same(old, &old.replace("}\n\n", "}\n\\\n")));
        assert_eq!(
            reparse(old, &whole(old), &old.replace("turn 5", "turn 5 {")),
            None
        );
        // Statements on one line, split by `;`, joined by the edit.
        let old = "turn 5; turn 6\n";
        assert!(same(old, &old.replace("; ", "; turn 7; ")));
        // A line end removed: two statements run together.
        let old = "turn 5\nturn 6\n";
        assert_eq!(reparse(old, &whole(old), "turn 5turn 6\n"), None);
    }
}
