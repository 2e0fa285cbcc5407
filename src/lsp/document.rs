//! A document as the server knows it, in two parts made at different
//! costs:
//!
//! - its [`Analysis`], made for the current text whenever a request needs
//!   it (a parse and a walk, milliseconds): the text and its lines, the AST
//!   (the parse goes on after each error at the next statement, so a script
//!   being typed keeps its names, hover and completion), and the
//!   [`Symbols`];
//! - its [`Checked`], the compiler's and the whole-program check's verdict
//!   (`compile::analyse_within`, as `arm check`, on a budget of its own):
//!   the errors, and where the arm is at each motion. It is made on the
//!   server's worker thread and may be of an earlier version of the text:
//!   hover reads it where the line is still the same.

use super::convert::Text;
use super::symbols::Symbols;
use crate::compile::check::Limit;
use crate::compile::instr::{Instr, Passes, PoseSeen};
use crate::compile::{self, Context, Source};
use crate::diag::Error;
use crate::kinematics::Arm;
use crate::motion::Motors;
use crate::source::Span;
use crate::syntax::ast::Stmt;
use std::cell::OnceCell;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::Arc;

/// How much of a script the server's check follows before it stops and
/// says so (a hint at the line): a tenth of `arm check`'s, so diagnostics
/// come within a fraction of a second whatever the loops (docs/editors.md).
pub const LIMIT: Limit = Limit {
    planned: 100_000,
    steps: 200_000,
};

/// Most errors the parse reports: `arm check`'s.
const MAX_ERRORS: usize = compile::MAX_ERRORS;

/// A document's text and what its syntax says.
#[derive(Debug)]
pub struct Analysis {
    pub text: Text,
    /// The file, for a `file:` document (`use` resolves beside it).
    pub path: Option<PathBuf>,
    /// The AST, with a placeholder for each statement that did not parse
    /// (shared with the document's [`LastClean`], which the next edit's
    /// reparse changes in place once this analysis is dropped).
    pub ast: Rc<Vec<Stmt>>,
    /// The names, walked from the AST when a feature first asks
    /// ([`Analysis::symbols`]): publishing an edit's diagnostics needs
    /// them only for an error in a `use`d file, and on a long script the
    /// walk was a sixth of an edit's time.
    symbols: OnceCell<Symbols>,
    /// The last check (maybe of an earlier text).
    pub checked: Option<Arc<Checked>>,
}

/// What the compiler and the check said of one version of a document.
#[derive(Debug, Clone, Default)]
pub struct Checked {
    /// The document's version and the server's count of its changes.
    pub version: i32,
    pub generation: u64,
    /// The text checked.
    pub text: String,
    /// Every error, in order (empty: it checks).
    pub errors: Vec<Error>,
    /// The statements of the table the program has, in program order.
    pub motions: Vec<Motion>,
    /// Where the check stopped following, and why.
    pub stopped: Option<(usize, String)>,
}

/// A statement of the table in the checked program, and the pose there.
#[derive(Debug, Clone)]
pub struct Motion {
    pub span: Span,
    /// 0-based line of its span's start.
    pub line: usize,
    /// It may move the arm (`Action::may_move`).
    pub moves: bool,
    /// The pose before it, joined over every path.
    pub before: PoseSeen,
    /// Each pass's pose before and after (`None`: no path reached it).
    pub passes: Option<Passes>,
}

/// The context `arm check` checks in: from home, `param`s unknown.
pub fn check_context() -> Context {
    Context {
        start: Some(crate::kinematics::Steps::ZERO),
        ..Context::default()
    }
}

/// The folder a document's `use` resolves in.
pub fn folder(path: Option<&Path>) -> PathBuf {
    path.and_then(Path::parent)
        .filter(|d| !d.as_os_str().is_empty())
        .map_or_else(|| PathBuf::from("."), Path::to_path_buf)
}

/// The last text of a document that parsed without an error, and its AST:
/// where the next parse of it starts from (`syntax::reparse` reads only
/// the statements around the change again; issue 26).
#[derive(Debug, Default)]
pub struct LastClean(Option<(String, Rc<Vec<Stmt>>)>);

impl LastClean {
    /// A text's AST and parse errors, from the last clean text where it
    /// can; `editor`: a block never closed is closed at the end
    /// (`syntax::read_all`), as the features read it.
    pub fn parse(&mut self, text: &str, editor: bool) -> (Rc<Vec<Stmt>>, Vec<Error>) {
        match self.read(text, editor) {
            Read::Kept => (
                self.0.as_ref().map_or_else(Rc::default, |(_, a)| a.clone()),
                vec![],
            ),
            Read::Whole(ast, errors) => (Rc::new(ast), errors),
        }
    }

    /// As [`LastClean::parse`], the AST of a clean text left here (not
    /// copied: the worker's check only reads it, and the features share
    /// it; a copy of a 10k-line AST was a good part of an edit's cost).
    fn read(&mut self, text: &str, editor: bool) -> Read {
        if let Some((old, ast)) = &mut self.0 {
            // In place when nothing else holds it (the features' analysis
            // of the last text is dropped on a change).
            let read = match Rc::get_mut(ast) {
                Some(a) => crate::syntax::reparse_in(old, a, text),
                None => match crate::syntax::reparse(old, ast, text) {
                    Some(new) => {
                        *ast = Rc::new(new);
                        true
                    }
                    None => false,
                },
            };
            if read {
                old.clear();
                old.push_str(text);
                return Read::Kept;
            }
        }
        let (ast, errors) = match editor {
            true => crate::syntax::read_all(text, MAX_ERRORS),
            false => crate::syntax::parse_all(text, MAX_ERRORS),
        };
        if errors.is_empty() {
            self.0 = Some((text.to_string(), Rc::new(ast)));
            return Read::Kept;
        }
        self.0 = None;
        Read::Whole(ast, errors)
    }

    fn ast(&self) -> &[Stmt] {
        self.0.as_ref().map_or(&[], |(_, a)| a.as_slice())
    }
}

/// What [`LastClean::read`] read: a clean text, its AST kept there, or a
/// text with errors.
enum Read {
    Kept,
    Whole(Vec<Stmt>, Vec<Error>),
}

/// Read a text's syntax (the [`Analysis`] without a check).
pub fn read(text: &str, path: Option<&Path>) -> Analysis {
    read_from(text, path, &mut LastClean::default())
}

/// As [`read`], from the document's last clean text.
pub fn read_from(text: &str, path: Option<&Path>, last: &mut LastClean) -> Analysis {
    let (ast, _) = last.parse(text, true);
    Analysis {
        text: Text::new(text),
        path: path.map(Path::to_path_buf),
        ast,
        symbols: OnceCell::new(),
        checked: None,
    }
}

/// Compile and check a text on the server's budget. `name`: what messages
/// call it (the path, or the URI).
pub fn check(text: &str, name: &str, path: Option<&Path>, arm: &Arm, limit: Limit) -> Checked {
    check_from(text, name, path, arm, limit, &mut LastClean::default())
}

/// As [`check`], parsing from the document's last clean text.
pub fn check_from(
    text: &str,
    name: &str,
    path: Option<&Path>,
    arm: &Arm,
    limit: Limit,
    last: &mut LastClean,
) -> Checked {
    check_kept(
        text,
        name,
        path,
        arm,
        limit,
        last,
        &mut compile::Kept::default(),
    )
}

/// As [`check_from`], checking from the nearest unchanged point of the
/// document's last check (`kept`, which this one replaces): the result is
/// the whole check's.
pub fn check_kept(
    text: &str,
    name: &str,
    path: Option<&Path>,
    arm: &Arm,
    limit: Limit,
    last: &mut LastClean,
    kept: &mut compile::Kept,
) -> Checked {
    let dir = folder(path);
    let src = Source::new(name, text).with_dir(&dir);
    let whole;
    let (ast, parse_errors) = match last.read(text, false) {
        Read::Kept => (last.ast(), vec![]),
        Read::Whole(ast, errors) => {
            whole = ast;
            (whole.as_slice(), errors)
        }
    };
    let errors =
        compile::analyse_parsed_from(&src, arm, &check_context(), limit, ast, parse_errors, kept);
    let mut out = Checked {
        text: text.to_string(),
        errors,
        ..Checked::default()
    };
    let Some(p) = kept.program() else {
        return out;
    };
    out.stopped = p.coverage.stopped.clone();
    out.motions.reserve(p.coverage.passes.len() + 16);
    // The passes are in instruction order: read along, not looked up in
    // the tree for each motion.
    let mut passes = p.coverage.passes.iter().peekable();
    for (pc, i) in p.code.iter().enumerate() {
        let Instr::Act(act) = i else { continue };
        let span = p.span(pc);
        while passes.next_if(|&(&at, _)| at < pc).is_some() {}
        out.motions.push(Motion {
            span,
            line: p.line_of(pc).saturating_sub(1),
            moves: act.may_move(&crate::kinematics::MotorRoles::ANY) != Motors::NONE,
            before: p.coverage.poses.get(pc).copied().unwrap_or_default(),
            passes: passes.next_if(|&(&at, _)| at == pc).map(|(_, x)| x.clone()),
        });
    }
    out
}

/// Read and check a text at once (tests, and the first request on a
/// document).
pub fn analyse(text: &str, name: &str, path: Option<&Path>, arm: &Arm) -> Analysis {
    let mut a = read(text, path);
    a.checked = Some(Arc::new(check(text, name, path, arm, LIMIT)));
    a
}

impl Analysis {
    /// The names of the text, walked once, when first asked for.
    pub fn symbols(&self) -> &Symbols {
        self.symbols
            .get_or_init(|| Symbols::of(&self.ast, Some(&folder(self.path.as_deref()))))
    }

    /// The check's errors, when the check is of this text.
    pub fn errors(&self) -> &[Error] {
        match &self.checked {
            Some(c) if c.text == self.text.text => &c.errors,
            _ => &[],
        }
    }

    /// The motions the check saw on a 0-based line of this text, the one
    /// that spans `offset` first; `Err` when the last check is of a text
    /// whose line differs (it has not caught up with an edit yet).
    pub fn motions_on_line(&self, line: usize, offset: usize) -> Result<Vec<&Motion>, Stale> {
        let Some(c) = &self.checked else {
            return Err(Stale);
        };
        let same = c.text == self.text.text || {
            let old = Text::new(c.text.as_str());
            line < old.line_count() && old.line_text(line) == self.text.line_text(line)
        };
        if !same {
            return Err(Stale);
        }
        // Offsets in the checked text: the line's start may have moved.
        let old = Text::new(c.text.as_str());
        let shift = old.line_range(line).0 as isize - self.text.line_range(line).0 as isize;
        let at = (offset as isize + shift).max(0) as usize;
        let mut m: Vec<&Motion> = c.motions.iter().filter(|m| m.line == line).collect();
        m.sort_by_key(|m| !(m.span.start <= at && at <= m.span.end));
        Ok(m)
    }

    /// The innermost statements around a byte offset, outermost first.
    pub fn statements_at(&self, offset: usize) -> Vec<&Stmt> {
        let mut out = vec![];
        let mut level: &[Stmt] = &self.ast;
        'down: loop {
            for s in level {
                if contains(s.span, offset) {
                    out.push(s);
                    if let Some(inner) = children(s)
                        .into_iter()
                        .find(|b| b.iter().any(|x| contains(x.span, offset)))
                    {
                        level = inner;
                        continue 'down;
                    }
                    break 'down;
                }
            }
            break;
        }
        out
    }
}

/// The last check is of a text whose line differs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stale;

/// Whether a span holds an offset (its end included: the cursor after a word).
pub fn contains(span: Span, offset: usize) -> bool {
    span.start <= offset && offset <= span.end
}

/// The blocks of a statement, of every kind.
pub fn children(s: &Stmt) -> Vec<&[Stmt]> {
    use crate::syntax::ast::StmtKind as K;
    match &s.kind {
        K::If(_, a, b) => {
            let mut v: Vec<&[Stmt]> = vec![a];
            if let Some(b) = b {
                v.push(b);
            }
            v
        }
        K::Repeat(_, b) | K::While(_, b) | K::For(_, _, b) | K::Def(_, _, b) => vec![b],
        K::Unparsed(b, _) => b.as_deref().into_iter().collect(),
        K::Command(c) => c.else_block.as_deref().into_iter().collect(),
        K::Let(..)
        | K::Param(..)
        | K::Assign(..)
        | K::Break
        | K::Continue
        | K::Return(_)
        | K::Call(..)
        | K::Print(_)
        | K::Report(_)
        | K::Rhai(_)
        | K::Use(_) => vec![],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::profile::Profile;

    #[test]
    fn a_line_that_does_not_parse_keeps_the_rest() {
        let t = "let a = 1\nhmove dx=5 until \nlet b = a\nif a > 0 {\n";
        let a = read(t, None);
        let names: Vec<&str> = a.symbols().vars.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(names, ["a", "b"]);
    }

    #[test]
    fn errors_and_poses() {
        let arm = Arm::new(Profile::rm101());
        let a = analyse("home\nhmove dx=5\n", "x.arm", None, &arm);
        assert_eq!(a.errors().len(), 1);
        let a = analyse("home\nhmove dx=5 count=2\nturn 5\n", "x.arm", None, &arm);
        assert!(a.errors().is_empty());
        let m = a.motions_on_line(1, 7).unwrap();
        assert_eq!(m.len(), 1);
        let p = m[0].passes.as_ref().unwrap();
        assert_eq!(p.seen.len(), 1);
        let (before, after) = p.seen[0];
        assert!(matches!(before, PoseSeen::At(_)));
        assert!(matches!(after, PoseSeen::At(_)));
        assert_ne!(before, after);
    }

    #[test]
    fn a_later_text_reads_the_check_where_its_line_is_the_same() {
        let arm = Arm::new(Profile::rm101());
        let old = analyse("home\nturn 5\n", "x.arm", None, &arm);
        let mut new = read("home\nturn 5\nturn 6\n", None);
        new.checked = old.checked.clone();
        assert_eq!(new.motions_on_line(1, 6).unwrap().len(), 1);
        assert_eq!(new.motions_on_line(2, 6).err(), Some(Stale));
        assert!(new.errors().is_empty());
    }
}
