//! The compiler's side of Rhai. Inline blocks and `use`d files are parsed
//! here (syntax, the functions they define, the `.arm` variables a block
//! names); calls from `.arm` expressions are checked against those functions
//! once every chunk is known; literal `arm("…")` statements are compiled like
//! the script's own; and [`compile_snippet`] compiles what Rhai issues at run
//! time, checked from the arm's actual pose.

use super::*;
use crate::kinematics::Steps;
pub mod analyse;
pub mod locate;
pub mod sandbox;

use analyse::{ArmLiteral, FnInfo};

/// The slot a Rhai-issued command's result is bound to.
pub const RESULT: &str = "$result";

/// What the chunks define and what the script calls of them.
#[derive(Debug, Default)]
pub(super) struct RhaiState {
    /// The script has Rhai: unknown function names are Rhai calls.
    pub present: bool,
    /// Calls from `.arm` expressions: name, argument count, where.
    pub calls: Vec<(String, usize, Span)>,
    /// Functions defined, with the chunk that defines them.
    pub fns: Vec<(FnInfo, usize)>,
    /// Literal `arm("…")` statements, with their chunk.
    pub literals: Vec<(ArmLiteral, usize)>,
}

/// The first statement, at any depth, that matches.
fn find_stmt<'s>(stmts: &'s [Stmt], pred: &dyn Fn(&Stmt) -> bool) -> Option<&'s Stmt> {
    stmts.iter().find_map(|s| {
        if pred(s) {
            return Some(s);
        }
        match &s.kind {
            StmtKind::If(_, a, b) => {
                find_stmt(a, pred).or_else(|| b.as_deref().and_then(|b| find_stmt(b, pred)))
            }
            StmtKind::Repeat(_, b) | StmtKind::While(_, b) => find_stmt(b, pred),
            StmtKind::Command(c) => c.else_block.as_deref().and_then(|b| find_stmt(b, pred)),
            _ => None,
        }
    })
}

pub(super) fn has_rhai(stmts: &[Stmt]) -> bool {
    find_stmt(stmts, &|s| {
        matches!(s.kind, StmtKind::Rhai(_) | StmtKind::Use(_))
    })
    .is_some()
}

/// The identifier-like words of some code (a superset of the names it uses).
fn words(code: &str) -> impl Iterator<Item = &str> {
    code.split(|c: char| !(c.is_alphanumeric() || c == '_'))
        .filter(|w| w.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_'))
}

/// Can a Rhai `let` name be an `.arm` variable?
fn exportable(name: &str) -> bool {
    name.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') && reserved(name).is_none()
}

/// An unknown function, with the closest known name.
pub(super) fn unknown_function(name: &str, span: Span, rhai: &[&str]) -> Error {
    let e = Error::script(
        Code::UnknownName,
        format!("unknown function `{name}`"),
        span,
    );
    let cands = Builtin::ALL.iter().map(|b| b.1).chain(rhai.iter().copied());
    match did_you_mean(name, cands) {
        Some(m) => e.help(format!("did you mean `{m}`?")),
        None => e.help(format!(
            "define it with `def {name}(…) {{ … }}`, or in a `rhai {{ … }}` block or a `use`d file"
        )),
    }
}

impl Compiler<'_> {
    /// An inline `rhai { … }` block.
    pub(super) fn rhai_block(&mut self, code: &str, span: Span) -> Result<(), Error> {
        let idx = self.rhai.len();
        let mut chunk = RhaiChunk {
            code: code.to_string(),
            offset: span.start,
            file: None,
            library: false,
            vars: vec![],
        };
        let mut visible: Vec<String> = self
            .names
            .keys()
            .filter(|k| !k.starts_with('$'))
            .cloned()
            .collect();
        visible.sort();
        let info = analyse::chunk(&chunk, &visible, &self.src.text)?;
        for name in &info.lets {
            if exportable(name)
                && !self.names.contains_key(name)
                && !self.proc_names.contains_key(name)
            {
                self.check_size(span)?;
                self.declare_raw(name);
            }
        }
        let mut vars: Vec<Slot> = words(code)
            .filter_map(|w| self.names.get(w).copied())
            .filter(|s| {
                self.slots
                    .get(*s as usize)
                    .is_some_and(|n| !n.starts_with('$'))
            })
            .collect();
        vars.sort_unstable();
        vars.dedup();
        for s in &vars {
            self.note_assign(*s);
        }
        chunk.vars = vars;
        self.note_chunk(info, idx);
        self.rhai.push(chunk);
        self.emit(Instr::Rhai(idx), span);
        Ok(())
    }

    fn note_chunk(&mut self, info: analyse::ChunkInfo, idx: usize) {
        let st = &mut self.rhai_state;
        st.fns.extend(info.functions.into_iter().map(|f| (f, idx)));
        st.literals
            .extend(info.arm_literals.into_iter().map(|l| (l, idx)));
    }

    /// `use "lib.rhai"`: a file of Rhai functions inside the script's folder.
    pub(super) fn use_file(&mut self, path: &str, span: Span) -> Result<(), Error> {
        let io = |msg: String| Error::script(Code::Io, msg, span);
        let dir = self.src.dir.clone().unwrap_or_else(|| PathBuf::from("."));
        let rel = Path::new(path);
        if rel.is_absolute()
            || rel
                .components()
                .any(|c| matches!(c, std::path::Component::ParentDir))
        {
            return Err(io(format!(
                "`use \"{path}\"`: the file must be inside the script's folder"
            ))
            .help("give a path relative to the script, without `..`"));
        }
        let full = dir.join(rel);
        let canon_dir = dir.canonicalize().map_err(|e| {
            io(format!("{}: {e}", dir.display())).help("the script's folder must be readable")
        })?;
        let canon = full.canonicalize().map_err(|e| {
            io(format!("cannot read `{path}`: {e}"))
                .help("the path is relative to the script's folder: check its spelling there")
        })?;
        if !canon.starts_with(&canon_dir) {
            return Err(io(format!(
                "`use \"{path}\"` leads outside the script's folder"
            ))
            .help("put the file in the script's folder; a link out of it is refused"));
        }
        let size = std::fs::metadata(&canon).map_or(0, |m| m.len());
        if size > sandbox::MAX_SOURCE_BYTES as u64 {
            return Err(io(format!(
                "`{path}` is {size} bytes; a `use`d file may have at most {}",
                sandbox::MAX_SOURCE_BYTES
            ))
            .help("split it into smaller files, each with its own `use`"));
        }
        // Bounded, and never a FIFO or device (opening one could wait for ever).
        let bytes =
            crate::source::read_bounded(&canon, sandbox::MAX_SOURCE_BYTES).map_err(|e| {
                io(format!("cannot read `{path}`: {e}"))
                    .help("`use` reads a UTF-8 text file of Rhai functions")
            })?;
        let text = String::from_utf8(bytes).map_err(|e| {
            io(format!("cannot read `{path}`: {e}"))
                .help("`use` reads a UTF-8 text file of Rhai functions")
        })?;
        // Name it as the user would open it: beside the script.
        let name = Path::new(&self.src.name)
            .parent()
            .map_or_else(|| rel.to_path_buf(), |p| p.join(rel))
            .display()
            .to_string();
        let idx = self.rhai.len();
        let chunk = RhaiChunk {
            code: text.clone(),
            offset: 0,
            file: Some((name, text)),
            library: true,
            vars: vec![],
        };
        let info = analyse::chunk(&chunk, &[], &self.src.text)?;
        self.note_chunk(info, idx);
        self.rhai.push(chunk);
        Ok(())
    }

    /// Where a chunk's function is defined, as an error location.
    fn fn_error(&self, msg: String, f: &FnInfo, chunk: usize, code: Code) -> Error {
        let c = &self.rhai[chunk];
        let at = locate::fn_definition(&c.code, &f.name).unwrap_or(0);
        locate::in_chunk(
            Error::script(code, msg, locate::file_span(c, at, &self.src.text)),
            c,
        )
    }

    /// Checks that need every chunk: functions defined once, calls from
    /// `.arm` that exist with their argument count, literal `arm("…")`s.
    pub(super) fn finish_rhai(&self) -> Result<(), Error> {
        let st = &self.rhai_state;
        if let Some((f, ci)) = st.fns.get(sandbox::MAX_FUNCTIONS) {
            return Err(self
                .fn_error(
                    format!(
                        "the script defines more than {} Rhai functions",
                        sandbox::MAX_FUNCTIONS
                    ),
                    f,
                    *ci,
                    Code::Budget,
                )
                .help("join functions that do alike with a parameter"));
        }
        for (i, (f, ci)) in st.fns.iter().enumerate() {
            if let Some((_, prev)) = st.fns[..i]
                .iter()
                .find(|(g, pc)| g.name == f.name && pc != ci)
            {
                let where_ = match &self.rhai[*prev].file {
                    Some((n, _)) => format!("`{n}`"),
                    None => format!(
                        "the `rhai` block on line {}",
                        crate::source::line_col(&self.src.text, self.rhai[*prev].offset).0
                    ),
                };
                return Err(self
                    .fn_error(
                        format!("Rhai function `{}` is also defined in {where_}", f.name),
                        f,
                        *ci,
                        Code::Rhai,
                    )
                    .help("a function name may be defined in one place only"));
            }
        }
        // One namespace: a Rhai function is not also a word of the
        // language, a procedure or a variable of the script.
        for (f, ci) in &st.fns {
            let (is, help) = if let Some(is) = reserved(&f.name) {
                (
                    is.to_string(),
                    format!("give the Rhai function another name, e.g. `my_{}`", f.name),
                )
            } else if let Some(&p) = self.proc_names.get(&f.name) {
                let l = self.line_of(self.procs[p as usize].span);
                (
                    format!("a procedure too (its `def` is on line {l})"),
                    "a name may be defined in one place only: keep the `def` or the Rhai `fn`"
                        .to_string(),
                )
            } else if self.names.contains_key(&f.name) {
                (
                    "a variable of the script".to_string(),
                    format!(
                        "give the Rhai function or the variable another name, e.g. `my_{}`",
                        f.name
                    ),
                )
            } else {
                continue;
            };
            return Err(self
                .fn_error(
                    format!("Rhai function `{}`: `{}` is {is}", f.name, f.name),
                    f,
                    *ci,
                    Code::BadParam,
                )
                .help(help));
        }
        for (name, argc, span) in &st.calls {
            let arities: Vec<usize> = st
                .fns
                .iter()
                .filter(|(f, _)| &f.name == name)
                .map(|(f, _)| f.arity)
                .collect();
            if arities.contains(argc) {
                continue;
            }
            if arities.is_empty() {
                let names: Vec<&str> = st.fns.iter().map(|(f, _)| f.name.as_str()).collect();
                return Err(unknown_function(name, *span, &names));
            }
            let list: Vec<String> = arities.iter().map(|a| a.to_string()).collect();
            return Err(Error::script(
                Code::BadParam,
                format!(
                    "Rhai function `{name}` takes {} argument{}, got {argc}",
                    list.join(" or "),
                    if arities == [1] { "" } else { "s" }
                ),
                *span,
            )
            .help(format!(
                "call it with {} argument{}, as its `fn {name}(…)` declares",
                list.join(" or "),
                if arities == [1] { "" } else { "s" }
            )));
        }
        for (lit, ci) in &st.literals {
            let Some(names) = &lit.vars else { continue };
            // Their values are known only when Rhai runs.
            let vars: Vec<(String, Option<Value>)> =
                names.iter().map(|n| (n.clone(), None)).collect();
            if let Err(e) = snippet(&lit.text, self.arm, &vars, None) {
                let span = match (lit.exact, e.span) {
                    (Some(o), Some(s)) => Span::new(o + s.start, o + s.end),
                    _ => lit.span,
                };
                let mut e = e.at(span);
                e.file = None;
                return Err(locate::in_chunk(e, &self.rhai[*ci]));
            }
        }
        Ok(())
    }
}

/// Compile `.arm` statements that Rhai issues (`arm("…")`), with the given
/// variables, and check them from the arm's pose (`start`; `None`: unknown,
/// as at `arm check`). Commands with a result and no `-> name` bind it to
/// [`RESULT`]. Blocks, `use`, `param` and `report` are refused.
pub fn compile_snippet(
    text: &str,
    arm: &Arm,
    vars: &[(String, Value)],
    start: Option<Steps>,
) -> Result<Program, Error> {
    let vars: Vec<(String, Option<Value>)> = vars
        .iter()
        .map(|(n, v)| (n.clone(), Some(v.clone())))
        .collect();
    snippet(text, arm, &vars, start)
}

/// As [`compile_snippet`], with the values the check may know.
fn snippet(
    text: &str,
    arm: &Arm,
    vars: &[(String, Option<Value>)],
    start: Option<Steps>,
) -> Result<Program, Error> {
    let mut ast = crate::syntax::parse(text)?;
    let refused = |s: &Stmt| {
        matches!(
            s.kind,
            StmtKind::Rhai(_) | StmtKind::Use(_) | StmtKind::Param(..) | StmtKind::Report(_)
        )
    };
    if let Some(s) = find_stmt(&ast, &refused) {
        let what = match s.kind {
            StmtKind::Rhai(_) => "a `rhai` block",
            StmtKind::Use(_) => "`use`",
            StmtKind::Param(..) => "`param`",
            _ => "`report`",
        };
        return Err(Error::script(
            Code::BadParam,
            format!("{what} cannot be issued from Rhai"),
            s.span,
        )
        .help("`arm(…)` runs motion and sensor statements; return values to the script instead"));
    }
    bind_results(&mut ast);
    let src = Source::new("arm()", text);
    let mut c = Compiler::new(&src, arm);
    c.declare_raw(RESULT);
    for (n, v) in vars {
        let s = c.declare_raw(n);
        c.assigned.insert(s, 1);
        if let Some(Value::Num(x)) = v {
            c.consts.insert(s, *x);
        }
    }
    c.block(&ast)?;
    let mut program = c.finish();
    let mut slots = vec![check::Known::Is(Value::Nil); program.slots.len()];
    for (n, v) in vars {
        if let Some(i) = program.slots.iter().position(|s| s == n) {
            slots[i] = v.clone().map_or(check::Known::Unknown, check::Known::Is);
        }
    }
    program.coverage = check::check(&program, arm, start, slots, None)?;
    Ok(program)
}

fn bind_results(stmts: &mut [Stmt]) {
    for s in stmts {
        match &mut s.kind {
            StmtKind::Command(c) => {
                if c.bind.is_none() && crate::lang::find(&c.name.name).is_some_and(|sp| sp.bind) {
                    c.bind = Some(Ident {
                        name: RESULT.into(),
                        span: c.name.span,
                    });
                }
                if let Some(b) = &mut c.else_block {
                    bind_results(b);
                }
            }
            StmtKind::If(_, a, b) => {
                bind_results(a);
                if let Some(b) = b {
                    bind_results(b);
                }
            }
            StmtKind::Repeat(_, b) | StmtKind::While(_, b) => bind_results(b),
            _ => {}
        }
    }
}
