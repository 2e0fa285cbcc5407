//! AST → checked [`Program`]. Commands are validated against the statement
//! table (names, words, parameters, units, ranges), variables are resolved to
//! slots, control flow is lowered to jumps, and the static checker
//! ([`check`]) tries every motion whose targets are known before anything moves.

mod call;
pub mod check;
mod command;
pub mod estimate;
mod expr;
pub mod instr;
mod point;
mod resume;
pub mod rhai;
mod stmt;
mod validate;

pub use rhai::{RESULT, compile_snippet};

use crate::diag::did_you_mean;
use crate::diag::{Code, Error, Phase};
use crate::kinematics::line::Axis;
use crate::kinematics::{Arm, Steps};
use crate::lang::{Kind, Positional, STATEMENTS, StatementSpec};
use crate::machine::{Cond, Finger, is_sensor, sensor_cond};
pub use crate::source::Source;
use crate::source::Span;
use crate::syntax::ast::*;
use crate::value::Value;
use crate::value::{Builtin, fmt_num};
use instr::*;
use std::path::{Path, PathBuf};
use std::rc::Rc;

/// The compiler's and the check's hash maps, keyed by names, slots and
/// places: aHash, where std's SipHash was 3 % of a short run's instructions
/// (issue 26). Its keys are random per process, as SipHash's are.
pub(crate) type FastMap<K, V> = std::collections::HashMap<K, V, ahash::RandomState>;
/// A set hashed as [`FastMap`] is.
pub(crate) type FastSet<K> = std::collections::HashSet<K, ahash::RandomState>;

/// Most variables (including hidden temporaries) a script may have.
pub const MAX_SLOTS: usize = 1 << 20;
/// Most instructions a script may compile to.
pub const MAX_CODE: usize = 1 << 20;

/// A script from raw bytes: text must be UTF-8; the error points at the
/// first byte that is not.
pub fn source_from_bytes(name: impl Into<String>, bytes: Vec<u8>) -> Result<Source, Error> {
    let name = name.into();
    String::from_utf8(bytes)
        .map(|text| Source::new(name.clone(), plain_text(text)))
        .map_err(|e| {
            let at = e.utf8_error().valid_up_to();
            let lossy = String::from_utf8_lossy(e.as_bytes()).into_owned();
            Error::script(
                Code::Syntax,
                "the script is not valid UTF-8 text",
                Span::new(at, at + 1),
            )
            .help("save the file as UTF-8")
            .in_file(name, lossy)
        })
}

/// Text as the parser and every location read it: a UTF-8 byte-order mark
/// dropped, and a lone carriage return (old Mac line ends) made a new line
/// (the grammar already ends a line there; now the line numbers agree).
/// A lone `\r` becomes `\n` in place, so no offset moves.
fn plain_text(text: String) -> String {
    let text = match text.strip_prefix('\u{feff}') {
        Some(t) => t.to_string(),
        None => text,
    };
    if !text.contains('\r') {
        return text;
    }
    let mut bytes = text.into_bytes();
    for i in 0..bytes.len() {
        if bytes[i] == b'\r' && bytes.get(i + 1) != Some(&b'\n') {
            bytes[i] = b'\n';
        }
    }
    // Only ASCII bytes changed, so the text is still UTF-8.
    String::from_utf8(bytes).unwrap_or_default()
}

/// Parse, compile and statically check a script, from home; its `param`s
/// may be anything (`--set` is not known yet).
pub fn compile(src: &Source, arm: &Arm) -> Result<Program, Error> {
    compile_in(
        src,
        arm,
        &Context {
            start: Some(Steps::ZERO),
            ..Context::default()
        },
    )
}

/// A name that exists before the source (a REPL session's variable), with its
/// value when the check may know it.
#[derive(Debug, Clone, PartialEq)]
pub struct Predeclared {
    pub name: String,
    pub value: Option<Value>,
}

/// What a compilation starts from.
#[derive(Debug, Clone, Default)]
pub struct Context {
    /// Names declared before the source, in slot order (slots 0, 1, …).
    pub names: Vec<Predeclared>,
    /// The pose the check starts from (`None`: unknown).
    pub start: Option<Steps>,
    /// The `param` values given (`--set`); the others have none. `None`:
    /// not known yet, so the check takes every `param` as unknown.
    pub params: Option<Vec<(String, Value)>>,
    /// The world the check follows known motions in, refusing a known
    /// collision (`None`: free space, nothing to run into).
    pub world: Option<std::rc::Rc<crate::world::World>>,
}

/// As [`compile`], in a context: a REPL statement compiles with the session's
/// variables declared and is checked from the arm's current pose; `arm run`
/// checks with the `--set` values. The error of a script that compiles is
/// the first the check meets, as a run would; of one that does not, the
/// first of [`diagnostics`]'s list (a check error on an earlier line before
/// the compiler's).
pub fn compile_in(src: &Source, arm: &Arm, ctx: &Context) -> Result<Program, Error> {
    match lower(src, arm, ctx) {
        Ok(mut program) => {
            program.coverage = check_program(&program, arm, ctx)?;
            Ok(program)
        }
        Err(e) => Err(diagnostics(src, arm, ctx).into_iter().next().unwrap_or(e)),
    }
}

/// Every independent error of a script, in source order, up to
/// [`MAX_ERRORS`] (`arm check` and the language server show them all;
/// empty: it checks). The parse goes on at the next statement after an
/// error and the statements that parsed are compiled; the program is
/// checked as far as it compiled: a statement that did not parse or compile
/// ends the check's path there, so the check reports what a run would meet
/// before it, and nothing that follows from the error.
pub fn diagnostics(src: &Source, arm: &Arm, ctx: &Context) -> Vec<Error> {
    analyse(src, arm, ctx).1
}

/// Compile and check once for both: the checked program (with its
/// coverage) when there is no error, and every error, as [`diagnostics`].
pub fn analyse(src: &Source, arm: &Arm, ctx: &Context) -> (Option<Program>, Vec<Error>) {
    match analyse_within(src, arm, ctx, check::Limit::default()) {
        (p, errors) if errors.is_empty() => (p, errors),
        (_, errors) => (None, errors),
    }
}

/// As [`analyse`], with the check's work bounded by `limit` (the language
/// server's is smaller than `arm check`'s), and the program kept with its
/// errors: compiled as far as it compiles (what failed is a `Halt`) and
/// checked to there, so its coverage says where the arm is before the
/// first error. `None`: too many errors to compile it all. A program with
/// errors is for reading, never for running.
pub fn analyse_within(
    src: &Source,
    arm: &Arm,
    ctx: &Context,
    limit: check::Limit,
) -> (Option<Program>, Vec<Error>) {
    let (ast, errors) = crate::syntax::parse_all(&src.text, MAX_ERRORS);
    analyse_parsed(src, arm, ctx, limit, &ast, errors)
}

/// As [`analyse_within`], from the source's AST and its parse errors
/// (`syntax::parse_all`'s, or a text read again from the nearest unchanged
/// point: `syntax::reparse`).
pub fn analyse_parsed(
    src: &Source,
    arm: &Arm,
    ctx: &Context,
    limit: check::Limit,
    ast: &[crate::syntax::ast::Stmt],
    parse_errors: Vec<Error>,
) -> (Option<Program>, Vec<Error>) {
    let (program, mut errors) = lower_parsed(src, arm, ctx, MAX_ERRORS, ast, parse_errors);
    let Some(mut program) = program else {
        return (None, errors);
    };
    check_whole(&mut program, arm, ctx, limit, &mut errors);
    (Some(program), errors)
}

/// The whole check of a lowered program: its coverage set, its errors
/// added to the lowering's, in source order.
fn check_whole(
    program: &mut Program,
    arm: &Arm,
    ctx: &Context,
    limit: check::Limit,
    errors: &mut Vec<Error>,
) {
    let slots = known_slots(program, ctx);
    let (coverage, found) = check::check_all_within(
        program,
        arm,
        ctx.start,
        slots,
        MAX_ERRORS,
        limit,
        ctx.world.as_deref(),
    );
    program.coverage = coverage;
    errors.extend(found);
    in_source_order(errors);
}

/// What one check of a text keeps for the next check of it edited (the
/// language server's worker; issue 26): the program, its errors as found
/// and its snapshots (each with what the check that took it knew of the
/// slots at the start), and the compiler's state at its end.
#[derive(Debug, Clone, Default)]
pub struct Kept {
    program: Option<Program>,
    found: Vec<Error>,
    snaps: Vec<check::Snapshot>,
    /// Its work at its end.
    steps: u64,
    planned: usize,
    /// The instruction this check went on from (`None`: from the start).
    from: Option<usize>,
    /// The instruction from which it took the check before's results.
    met: Option<usize>,
    /// The compiler's state at its end, to compile an edit from.
    compiler: Option<resume::Resumable>,
    /// Where this compile went on from the last one's (`None`: whole).
    compiled: Option<resume::Resumed>,
}

impl Kept {
    /// The program of the last text checked, with its coverage (`None`:
    /// it did not compile whole).
    pub fn program(&self) -> Option<&Program> {
        self.program.as_ref()
    }

    /// The instruction the last check went on from, if not the start.
    pub fn resumed_at(&self) -> Option<usize> {
        self.from
    }

    /// The instruction from which the last check took the results of the
    /// one before (its state agreed there), if it did.
    pub fn met_at(&self) -> Option<usize> {
        self.met
    }

    /// The top-level statement the last compile went on from, and the one
    /// from which it took the code of the compile before (`None`: it
    /// compiled the whole text).
    pub fn compiled_from(&self) -> Option<(usize, Option<usize>)> {
        self.compiled.map(|r| (r.from, r.met))
    }
}

/// As [`analyse_parsed`], going on from the last check kept where the
/// code before a top-level statement is the same (only what follows is
/// checked again), and keeping this one: the result is the whole check's.
/// The program is left in `kept` ([`Kept::program`]).
pub fn analyse_parsed_from(
    src: &Source,
    arm: &Arm,
    ctx: &Context,
    limit: check::Limit,
    ast: &[crate::syntax::ast::Stmt],
    parse_errors: Vec<Error>,
    kept: &mut Kept,
) -> Vec<Error> {
    let mut old = std::mem::take(kept);
    // What the last text and this one share at their ends (read once).
    let ends = old.program.as_ref().map_or((0, 0), |p| {
        crate::source::common_ends(p.source.as_bytes(), src.text.as_bytes())
    });
    // The last program as it was (the resumed compile moves its end away),
    // for the tests' comparison of the shortcut below with the whole walk.
    #[cfg(debug_assertions)]
    let before = old.program.clone();
    // From the last compile's state where the text before is the same.
    let resumed = match (&mut old.program, old.compiler.take()) {
        (Some(p), Some(r)) if parse_errors.is_empty() => {
            resume::lower_resumed(src, arm, ctx, ast, p, r, ends)
        }
        _ => None,
    };
    let (program, mut errors, compiler, compiled) = match resumed {
        Some((p, r, at)) => (Some(p), vec![], Some(r), Some(at)),
        None => {
            let (p, e, r) = lower_parsed_kept(src, arm, ctx, MAX_ERRORS, ast, parse_errors, true);
            (p, e, r, None)
        }
    };
    let Some(mut program) = program else {
        return errors;
    };
    // Procedures are reached again from anywhere, and a world's or Rhai's
    // state is not kept: the whole check then.
    if ctx.world.is_some() || !program.procs.is_empty() || !program.rhai.is_empty() {
        check_whole(&mut program, arm, ctx, limit, &mut errors);
        kept.program = Some(program);
        kept.compiler = compiler;
        kept.compiled = compiled;
        return errors;
    }
    let initial = known_slots(&program, ctx);
    let resume = resume_point(&old, &program, &initial, ends, compiled);
    let at = resume.map(|i| old.snaps[i].pc);
    let from = match (resume, old.program) {
        (Some(i), Some(p)) => {
            // Slots declared after the snapshot's statement still hold
            // their first values there: the snapshot's own serve when
            // those are the same.
            let snap = &old.snaps[i];
            let slots = (snap.initial() != initial.as_slice()).then(|| {
                let k = top_at(&program.tops, snap.pc).map_or(0, |t| t.slots);
                (0..initial.len())
                    .map(|s| match s < k {
                        true => snap.slot(s),
                        false => initial[s].clone(),
                    })
                    .collect()
            });
            // Where the compile met the last one the code is the same to
            // the end: only what it compiled again is compared.
            let met = compiled.and_then(|r| r.met_pc);
            let base = compiled.filter(|_| met.is_some()).map_or(0, |r| r.pc);
            let tail = tail(&p, &program, ends, met, base);
            #[cfg(debug_assertions)]
            if met.is_some()
                && let Some(b) = &before
            {
                debug_assert_eq!(tail, self::tail(b, &program, ends, None, 0));
            }
            Some(check::Resume {
                old: check::Old {
                    snaps: old.snaps,
                    poses: p.coverage.poses,
                    passes: p.coverage.passes,
                    found: old.found,
                    stopped: p.coverage.stopped,
                    steps: old.steps,
                    planned: old.planned,
                    tail,
                },
                at: i,
                slots,
                mentioned: compiler.as_ref().map(|r| r.mentioned(&program)),
            })
        }
        _ => None,
    };
    let r = check::check_recorded(&program, arm, ctx.start, initial, MAX_ERRORS, limit, from);
    program.coverage = r.coverage;
    errors.extend(r.errors);
    in_source_order(&mut errors);
    *kept = Kept {
        program: Some(program),
        found: r.found,
        snaps: r.snaps,
        steps: r.steps,
        planned: r.planned,
        from: at,
        met: r.met,
        compiler,
        compiled,
    };
    errors
}

/// Where the code of `old` is that of `new` to the end, past an edit: the
/// same instructions at the same places, their spans in the text after the
/// edit (moved by its length), and the same slots. `None`: nowhere.
///
/// `ends`: the two texts' common ends; `met`: an instruction from which the
/// code is known to be the same to the end, and the slots the same (the
/// resumed compile took the last program's from there); then `old`'s code
/// and spans are only the part it compiled again, from `base` to `met`
/// (the rest is `new`'s: `resume`).
fn tail(
    old: &Program,
    new: &Program,
    ends: (usize, usize),
    met: Option<usize>,
    base: usize,
) -> Option<check::Tail> {
    if met.is_none() && (old.code.len() != new.code.len() || old.slots != new.slots) {
        return None;
    }
    let (a, b) = (old.source.as_bytes(), new.source.as_bytes());
    let (prefix, suffix) = ends;
    // The old text from `edge` on is the new text's end.
    let edge = a.len() - suffix;
    let bytes = b.len() as isize - a.len() as isize;
    let moved = |at: usize| (at as isize + bytes) as usize;
    let end = base + old.code.len();
    let mut from = met.unwrap_or(end).min(end);
    // Below `base` the code is before the edit (its spans before `edge`).
    while let Some(i) = from.checked_sub(1).filter(|&i| i >= base) {
        let (x, y) = (old.spans[i - base], new.spans[i]);
        if x.start < edge || moved(x.start) != y.start || moved(x.end) != y.end {
            break;
        }
        if old.code[i - base] != new.code[i] {
            break;
        }
        from = i;
    }
    let lines = |t: &[u8]| t.iter().filter(|&&c| c == b'\n').count() as isize;
    Some(check::Tail {
        from,
        bytes,
        lines: lines(&b[prefix..b.len() - suffix]) - lines(&a[prefix..edge]),
    })
}

/// The last of the kept snapshots the check of `new` can go on from: the
/// text before its statement, the code and spans before it, the slots'
/// names and what is known of them at the start are all the same.
/// `ends`: the texts' common ends; `compiled`: where the compile went on
/// from the last one's (the code and slots before that are its).
fn resume_point(
    old: &Kept,
    new: &Program,
    initial: &[check::Known],
    ends: (usize, usize),
    compiled: Option<resume::Resumed>,
) -> Option<usize> {
    let p = old.program.as_ref()?;
    let text = ends.0;
    let (pc0, slots0) = compiled.map_or((0, 0), |r| (r.pc, r.slots));
    // Where the compile met the last one, the last program's code and
    // spans are only what was compiled again (from `pc0`), the rest and
    // the slots are the new program's (`resume`).
    let met = compiled.and_then(|r| r.met_pc);
    let from = if met.is_some() { 0 } else { pc0 };
    // No statement that starts past the common text can be chosen, so the
    // code is compared up to the first one's (not to the end).
    let bound = new
        .tops
        .get(new.tops.partition_point(|t| t.start <= text))
        .map_or(new.code.len(), |t| t.pc);
    let mut code = pc0
        + p.code
            .get(from..)
            .unwrap_or(&[])
            .iter()
            .zip(new.code.get(pc0..).unwrap_or(&[]))
            .zip(
                p.spans
                    .get(from..)
                    .unwrap_or(&[])
                    .iter()
                    .zip(new.spans.get(pc0..).unwrap_or(&[])),
            )
            .take(bound.saturating_sub(pc0))
            .take_while(|((a, b), (x, y))| a == b && x == y)
            .count();
    // Past what was compiled again the code is the same, and so are the
    // spans if the text kept its length.
    if met == Some(code) && p.source.len() == new.source.len() {
        code = code.max(bound);
    }
    (0..old.snaps.len()).rev().find(|&i| {
        let pc = old.snaps[i].pc;
        let (Some(a), Some(b)) = (top_at(&p.tops, pc), top_at(&new.tops, pc)) else {
            return false;
        };
        a == b
            && a.start <= text
            && pc <= code
            && (a.slots <= slots0
                || met.is_some()
                || p.slots.get(..a.slots) == new.slots.get(..a.slots))
            && old.snaps[i].initial().get(..a.slots) == initial.get(..a.slots)
    })
}

/// The first top-level statement whose code starts at `pc`.
fn top_at(tops: &[Top], pc: usize) -> Option<&Top> {
    tops.get(tops.partition_point(|t| t.pc < pc))
        .filter(|t| t.pc == pc)
}

/// Errors of every phase, in the order of their place in the script
/// (errors in other files, a `use`d Rhai file's, after them), the same one
/// once, at most [`MAX_ERRORS`].
fn in_source_order(errors: &mut Vec<Error>) {
    errors.sort_by_key(|e| match (&e.file, e.span) {
        (None, Some(s)) => s.start,
        _ => usize::MAX,
    });
    errors.dedup();
    errors.truncate(MAX_ERRORS);
}

/// The whole-program check of a compiled program, in its context.
pub fn check_program(program: &Program, arm: &Arm, ctx: &Context) -> Result<Coverage, Error> {
    check::check(
        program,
        arm,
        ctx.start,
        known_slots(program, ctx),
        ctx.world.as_deref(),
    )
}

/// How long a checked program takes on the arm (`arm check --time`), in
/// its context: the check again, with the arm's clock along every path.
pub fn estimate(program: &Program, arm: &Arm, ctx: &Context) -> Result<estimate::Estimate, Error> {
    estimate::estimate(program, arm, ctx.start, known_slots(program, ctx))
}

/// Parse and compile without the whole-program check (tests compare the
/// check's verdict with a run's).
pub fn lower(src: &Source, arm: &Arm, ctx: &Context) -> Result<Program, Error> {
    lower_all(src, arm, ctx, 1).map_err(|mut errors| errors.remove(0))
}

/// Most errors one script reports at once.
pub const MAX_ERRORS: usize = 20;

/// As [`lower`], going on past a statement it could not use to find up to
/// `cap` errors, in order. A statement that fails still declares the names
/// it would have declared, so no error follows from it.
pub fn lower_all(
    src: &Source,
    arm: &Arm,
    ctx: &Context,
    cap: usize,
) -> Result<Program, Vec<Error>> {
    match lower_partial(src, arm, ctx, cap) {
        (Some(p), errors) if errors.is_empty() => Ok(p),
        (_, errors) => Err(errors),
    }
}

/// Parse (going on after each parse error) and compile what parsed: the
/// program, with a `Halt` for each statement that failed, unless the
/// errors reached `cap` before the end; and the errors, in source order.
fn lower_partial(
    src: &Source,
    arm: &Arm,
    ctx: &Context,
    cap: usize,
) -> (Option<Program>, Vec<Error>) {
    let cap = cap.max(1);
    let (ast, errors) = crate::syntax::parse_all(&src.text, cap);
    lower_parsed(src, arm, ctx, cap, &ast, errors)
}

/// As [`lower_partial`], from the source's AST and its parse errors.
fn lower_parsed(
    src: &Source,
    arm: &Arm,
    ctx: &Context,
    cap: usize,
    ast: &[crate::syntax::ast::Stmt],
    errors: Vec<Error>,
) -> (Option<Program>, Vec<Error>) {
    let (p, errors, _) = lower_parsed_kept(src, arm, ctx, cap, ast, errors, false);
    (p, errors)
}

/// As [`lower_parsed`], with the compiler's state for the next compile of
/// the text edited where `keep` and it can go on from it (`resume`).
fn lower_parsed_kept(
    src: &Source,
    arm: &Arm,
    ctx: &Context,
    cap: usize,
    ast: &[crate::syntax::ast::Stmt],
    mut errors: Vec<Error>,
    keep: bool,
) -> (Option<Program>, Vec<Error>, Option<resume::Resumable>) {
    let cap = cap.max(1);
    if errors.len() >= cap {
        return (None, errors, None);
    }
    // A session value is a constant of this source only if nothing in it can
    // change the variable (an assignment, a `-> name`, or any Rhai).
    let mut changed = std::collections::HashSet::new();
    let any_rhai = assigned_names(ast, &mut changed);
    let mut c = Compiler::new(src, arm);
    for n in &ctx.names {
        let slot = c.declare_raw(&n.name);
        if let Some(Value::Num(v)) = n.value
            && !any_rhai
            && !changed.contains(n.name.as_str())
        {
            c.consts.insert(slot, v);
        }
    }
    c.session = c.slots.len();
    // A statement that did not parse may have been a `use` or a `def`: a
    // call of a function no one defines is not reported then (see below).
    c.rhai_state.present = rhai::has_rhai(ast) || !errors.is_empty();
    c.cap = cap - errors.len();
    c.declare_procs(ast);
    // An error here is one of `c.errors`: block() stops when they are many enough.
    let whole = c.block(ast).is_ok();
    // The calls of functions are matched with their definitions once all
    // is read; a statement that did not parse may have been the `def` or
    // the `use`, so not then.
    if c.errors.is_empty()
        && errors.is_empty()
        && let Err(e) = c.finish_rhai()
    {
        c.errors.push(e);
    }
    let keep = keep && errors.is_empty() && c.resumable(ctx);
    errors.append(&mut c.errors);
    in_source_order(&mut errors);
    if !whole {
        return (None, errors, None);
    }
    let (p, kept) = c.finish_kept(keep);
    (Some(p), errors, kept)
}

/// What the check knows of each slot where the program starts: nothing of
/// `param`s not given yet, the session's values, and nil elsewhere (the VM
/// starts every variable as nil).
fn known_slots(program: &Program, ctx: &Context) -> Vec<check::Known> {
    use check::Known;
    let mut slots = vec![Known::Is(Value::Nil); program.slots.len()];
    for (i, n) in ctx.names.iter().enumerate() {
        if let Some(s) = slots.get_mut(i) {
            *s = n.value.clone().map_or(Known::Unknown, Known::Is);
        }
    }
    for p in &program.params {
        slots[p.slot as usize] = match &ctx.params {
            None => Known::Unknown,
            Some(given) => Known::Is(
                given
                    .iter()
                    .find(|(k, _)| *k == p.name)
                    .map_or(Value::Nil, |(_, v)| v.clone()),
            ),
        };
    }
    slots
}

/// Collect the names a block assigns (`x = …`, `-> x`); true if it has Rhai.
fn assigned_names<'s>(stmts: &'s [Stmt], out: &mut std::collections::HashSet<&'s str>) -> bool {
    let mut rhai = false;
    for s in stmts {
        match &s.kind {
            StmtKind::Assign(n, _) => {
                out.insert(&n.name);
            }
            StmtKind::If(_, a, b) => {
                rhai |= assigned_names(a, out);
                if let Some(b) = b {
                    rhai |= assigned_names(b, out);
                }
            }
            StmtKind::Repeat(_, b) | StmtKind::While(_, b) | StmtKind::Def(_, _, b) => {
                rhai |= assigned_names(b, out)
            }
            StmtKind::For(v, _, b) => {
                out.insert(&v.name);
                rhai |= assigned_names(b, out);
            }
            StmtKind::Command(c) => {
                if let Some(b) = &c.bind {
                    out.insert(&b.name);
                }
                if let Some(b) = &c.else_block {
                    rhai |= assigned_names(b, out);
                }
            }
            StmtKind::Rhai(_) | StmtKind::Use(_) => rhai = true,
            StmtKind::Let(..)
            | StmtKind::Param(..)
            | StmtKind::Print(_)
            | StmtKind::Report(_)
            | StmtKind::Break
            | StmtKind::Continue
            | StmtKind::Return(_)
            | StmtKind::Call(..)
            | StmtKind::Unparsed(..) => {}
        }
    }
    rhai
}

/// What a word of the language is, if `name` is one: a statement (the
/// table's, the point statements' too), a keyword, a sensor, the arm's
/// pose or a built-in function. Such a name cannot be a variable, a point,
/// a procedure or a Rhai function: names share one namespace.
pub fn reserved(name: &str) -> Option<&'static str> {
    if crate::lang::lookup(name).is_some() {
        Some("a statement of the language")
    } else if crate::lang::KEYWORDS.contains(&name) {
        Some("a keyword of the language")
    } else if is_sensor(name) {
        Some("a sensor")
    } else if name == "pose" {
        Some("the arm's pose, a built-in value")
    } else if Builtin::lookup(name).is_some() || name == "defined" {
        Some("a built-in function")
    } else {
        None
    }
}

/// A name that is something else already (`is`), so it cannot name a
/// `what` ("variable", "procedure", "Rhai function").
fn clash(id: &Ident, is: &str, what: &str) -> Error {
    Error::script(
        Code::BadParam,
        format!("`{}` is {is}, so it cannot also name a {what}", id.name),
        id.span,
    )
    .help(format!(
        "give the {what} another name, e.g. `my_{}`",
        id.name
    ))
}

struct Compiler<'a> {
    src: &'a Source,
    arm: &'a Arm,
    code: Seg<Instr>,
    spans: Seg<Span>,
    slots: Seg<String>,
    names: resume::Names,
    params: Vec<ParamInfo>,
    rhai: Vec<RhaiChunk>,
    /// Variables assigned exactly once, by a `let` with a constant value.
    consts: FastMap<Slot, f64>,
    assigned: FastMap<Slot, usize>,
    temps: usize,
    /// Errors found so far, and how many to find before stopping.
    errors: Vec<Error>,
    cap: usize,
    /// What the Rhai chunks define and what the script calls of them.
    rhai_state: rhai::RhaiState,
    /// The loops being compiled, innermost last: their `break`s and `continue`s.
    loops: Vec<LoopJumps>,
    /// The procedures (`def`), known before the script is compiled so a
    /// call may come before its definition; by name, their index.
    procs: Vec<ProcInfo>,
    proc_names: FastMap<String, u16>,
    /// Compiling a procedure's body: its first slot (the slots from there on
    /// are its locals).
    in_proc: Option<Slot>,
    /// In a procedure's body: each name it bound and what the name had
    /// before, and each slot it assigned, to undo at its end (a copy of
    /// the script's names per `def` made compiling quadratic; issue 26).
    bound_in_proc: Vec<(String, Option<Slot>)>,
    assigned_in_proc: Vec<Slot>,
    /// How deep in blocks the statement being compiled is (1: top level).
    nesting: usize,
    /// Each statement's first instruction and span (`Program::statements`).
    statements: Vec<(usize, Span)>,
    /// Slots below this are the session's names, declared before the source.
    session: usize,
    /// The top-level statements (`Program::tops`), and what else their
    /// state starts with (`resume`).
    tops: Vec<Top>,
    more: Vec<resume::TopMore>,
    /// Each change of a slot's constant or count (`resume`).
    log: Vec<resume::Change>,
    /// The code ends with the last program's, its `Halt` included.
    spliced: bool,
}

/// The jumps of one loop's `break`s and `continue`s, patched at its end.
#[derive(Default)]
struct LoopJumps {
    breaks: Vec<usize>,
    continues: Vec<usize>,
}

/// A vector of which a compile holds only the end: the first `base`
/// elements are the last program's, left where they are (a resumed
/// compile, `resume`; copying them was most of an edit's memory traffic).
#[derive(Debug)]
pub(super) struct Seg<T> {
    pub base: usize,
    pub v: Vec<T>,
}

impl<T> Default for Seg<T> {
    fn default() -> Seg<T> {
        Seg::whole(vec![])
    }
}

impl<T> Seg<T> {
    pub fn whole(v: Vec<T>) -> Seg<T> {
        Seg { base: 0, v }
    }

    pub fn len(&self) -> usize {
        self.base + self.v.len()
    }

    pub fn push(&mut self, x: T) {
        self.v.push(x);
    }

    /// To `at` elements in all (never below the base: a statement's code
    /// is cut back only to its own start).
    pub fn truncate(&mut self, at: usize) {
        self.v.truncate(at.saturating_sub(self.base));
    }

    pub fn get(&self, at: usize) -> Option<&T> {
        self.v.get(at.checked_sub(self.base)?)
    }

    pub fn get_mut(&mut self, at: usize) -> Option<&mut T> {
        self.v.get_mut(at.checked_sub(self.base)?)
    }

    /// The vector, when it is whole (the resumed compile makes it whole
    /// before the program is finished).
    fn into_whole(self) -> Vec<T> {
        debug_assert_eq!(self.base, 0, "a part of a vector finished");
        self.v
    }
}

impl<'a> Compiler<'a> {
    fn new(src: &'a Source, arm: &'a Arm) -> Compiler<'a> {
        Compiler {
            src,
            arm,
            code: Seg::whole(vec![]),
            spans: Seg::whole(vec![]),
            slots: Seg::whole(vec![]),
            names: resume::Names::default(),
            params: vec![],
            rhai: vec![],
            consts: Default::default(),
            assigned: Default::default(),
            bound_in_proc: vec![],
            assigned_in_proc: vec![],
            temps: 0,
            errors: vec![],
            cap: 1,
            rhai_state: rhai::RhaiState::default(),
            loops: vec![],
            procs: vec![],
            proc_names: Default::default(),
            in_proc: None,
            nesting: 0,
            statements: vec![],
            session: 0,
            tops: vec![],
            more: vec![],
            log: vec![],
            spliced: false,
        }
    }

    /// The program, unchecked.
    fn finish(mut self) -> Program {
        let end = Span::new(self.src.text.len(), self.src.text.len());
        if !self.spliced {
            self.emit(Instr::Halt, end);
        }
        // An outer statement starts before the first one of its block.
        self.statements.sort_by_key(|(pc, _)| *pc);
        self.statements.dedup_by_key(|(pc, _)| *pc);
        Program {
            code: self.code.into_whole(),
            spans: self.spans.into_whole(),
            slots: self.slots.into_whole(),
            params: self.params,
            rhai: self.rhai,
            procs: self.procs,
            source: self.src.text.clone(),
            lines: crate::source::LineIndex::new(&self.src.text),
            coverage: Coverage::default(),
            statements: self.statements,
            tops: self.tops,
        }
    }

    fn emit(&mut self, i: Instr, span: Span) -> usize {
        self.code.push(i);
        self.spans.push(span);
        self.code.len() - 1
    }

    fn here(&self) -> usize {
        self.code.len()
    }

    fn patch(&mut self, at: usize, target: usize) {
        // A jump is patched within its own statement, never below the base.
        let Some(i) = self.code.get_mut(at) else {
            return;
        };
        match i {
            Instr::Jump(t)
            | Instr::JumpIfFalse(t)
            | Instr::JumpIfFalseKeep(t)
            | Instr::JumpIfTrueKeep(t) => *t = target,
            Instr::Act(a) => {
                if let Action::Line { on_miss, .. } = &mut **a {
                    *on_miss = Some(target);
                }
            }
            Instr::ForTest { exit, .. } | Instr::ForEach { exit, .. } => *exit = target,
            Instr::Def { end, .. } => *end = target,
            _ => {}
        }
    }

    fn check_size(&self, span: Span) -> Result<(), Error> {
        if self.code.len() > MAX_CODE || self.slots.len() > MAX_SLOTS {
            return Err(Error::script(
                Code::Budget,
                format!(
                    "the script is too large: more than {MAX_CODE} instructions or {MAX_SLOTS} variables"
                ),
                span,
            )
            .help("split it into smaller scripts, or loop over a list instead of repeating statements"));
        }
        Ok(())
    }

    fn declare_raw(&mut self, name: &str) -> Slot {
        if let Some(s) = self.names.get(name) {
            return *s;
        }
        let s = self.slots.len() as Slot;
        self.slots.push(name.to_string());
        self.bind_name(name, s);
        s
    }

    /// A name for a slot; in a procedure's body, undone at its end.
    fn bind_name(&mut self, name: &str, s: Slot) {
        let old = self.names.insert(name.to_string(), s);
        if self.in_proc.is_some() {
            self.bound_in_proc.push((name.to_string(), old));
        }
    }

    fn declare(&mut self, id: &Ident) -> Result<Slot, Error> {
        if let Some(is) = reserved(&id.name) {
            return Err(clash(id, is, "variable"));
        }
        if let Some(&p) = self.proc_names.get(&id.name) {
            let l = self.line_of(self.procs[p as usize].span);
            return Err(clash(
                id,
                &format!("a procedure (its `def` is on line {l})"),
                "variable",
            ));
        }
        if let Some(start) = self.in_proc {
            // In a procedure a name of the script's is shadowed, not reused.
            match self.names.get(&id.name) {
                Some(s) if *s >= start => {}
                _ => {
                    self.check_size(id.span)?;
                    return Ok(self.fresh(&id.name));
                }
            }
        }
        if self.names.contains_key(&id.name) {
            return Err(Error::script(
                Code::BadParam,
                format!("`{}` is already declared", id.name),
                id.span,
            )
            .help(format!(
                "to change it, write `{} = …` without `let`",
                id.name
            )));
        }
        self.check_size(id.span)?;
        Ok(self.declare_raw(&id.name))
    }

    /// A new slot for a name, even if the name has one (a procedure's local).
    fn fresh(&mut self, name: &str) -> Slot {
        let s = self.slots.len() as Slot;
        self.slots.push(name.to_string());
        self.bind_name(name, s);
        s
    }

    fn temp(&mut self) -> Slot {
        let name = format!("$t{}", self.temps);
        self.temps += 1;
        self.declare_raw(&name)
    }

    fn resolve(&self, id: &str, span: Span) -> Result<Slot, Error> {
        self.names.get(id).copied().ok_or_else(|| {
            let mut e = Error::script(Code::UnknownName, format!("unknown variable `{id}`"), span);
            // In name order: the map's order is another each run, and of
            // names as near the first would be said.
            let mut names: Vec<&str> = self
                .names
                .keys()
                .filter(|k| !k.starts_with('$'))
                .map(String::as_str)
                .collect();
            names.sort_unstable();
            let cands = names
                .into_iter()
                .chain(crate::machine::SENSORS.iter().map(|s| s.name));
            if let Some(m) = did_you_mean(id, cands) {
                e = e.help(format!("did you mean `{m}`?"));
            } else {
                e = e.help(format!("declare it first: `let {id} = …`"));
            }
            e
        })
    }

    fn note_assign(&mut self, slot: Slot) {
        self.change_slot(slot, |c| {
            *c.assigned.entry(slot).or_insert(0) += 1;
            c.consts.remove(&slot);
        });
        if self.in_proc.is_some() {
            self.assigned_in_proc.push(slot);
        }
    }

    fn bind_slot(&mut self, b: &Ident) -> Result<Slot, Error> {
        match self.names.get(&b.name) {
            Some(s) => {
                let s = *s;
                self.note_assign(s);
                Ok(s)
            }
            None => {
                let s = self.declare(b)?;
                self.note_assign(s);
                Ok(s)
            }
        }
    }

    /// The source line of a span.
    fn line_of(&self, span: Span) -> usize {
        crate::source::line_col(&self.src.text, span.start).0
    }

    /// A statement as messages quote it: its first line, trimmed.
    fn quote(&self, span: Span) -> &str {
        crate::source::quote(&self.src.text, span)
    }
}

#[cfg(test)]
mod text_tests {
    use super::*;

    #[test]
    fn a_bom_is_dropped_and_lone_carriage_returns_end_lines() {
        let src = source_from_bytes("t", b"\xef\xbb\xbfhome\rprint zz\r\n".to_vec()).unwrap();
        assert_eq!(src.text, "home\nprint zz\r\n");
        let at = src.text.find("zz").unwrap();
        assert_eq!(crate::source::line_col(&src.text, at), (2, 7));
    }
}
