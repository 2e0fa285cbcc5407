//! A REPL session: the host (machine, step counters, speed, trace) that
//! outlives each statement, the session's variables and named points, and
//! the transcript of what ran, which `:save` writes as a script.
//!
//! Every input is compiled and checked as a script is, from the arm's
//! current pose, with the session's variables declared; only then does it
//! run. Its trace rows carry the line it will have in the saved script, so
//! `arm run --trace` of that script gives the same rows.

use super::help;
use super::input::comment_start;
use super::show;
use super::words;
use crate::compile::instr::{Instr, Program};
use crate::compile::{Context, Predeclared, Source, compile_in};
use crate::diag::did_you_mean;
use crate::diag::{self, Code, Error, Phase};
use crate::kinematics::{Arm, Steps};
use crate::machine::{Machine, Sensors};
use crate::motion::Motors;
use crate::motion::host::Host;
use crate::motion::record::{SensorEvent, TraceRow, TraceSink};
use crate::motion::results::SweepResult;
use crate::plot;
use crate::runtime::RunResult;
use crate::source::Span;
use crate::value::Value;
use crate::value::fmt_num;
use crate::vm::{Budgets, Exec};
use crate::world::World;
use std::cell::{Cell, RefCell};
use std::collections::VecDeque;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// Lines of the header `:save` writes before the transcript.
pub const HEADER_LINES: usize = 2;
/// Trace rows a session keeps for `:trace` (the oldest go first).
pub const MAX_TRACE_ROWS: usize = 100_000;
/// Sweep results a session keeps for `:plot` and `:html` (the oldest go first).
const MAX_SWEEPS: usize = 1000;
/// Rows `:trace` shows without a count.
const TRACE_DEFAULT: usize = 10;

/// Where the session writes: one stream for output, results and errors, so
/// a transcript reads in order; `print` (from `.arm` or Rhai) writes here too.
#[derive(Clone)]
pub struct Out(pub crate::vm::Output);

impl Out {
    pub fn new(w: Box<dyn Write>) -> Out {
        Out(Rc::new(RefCell::new(w)))
    }
}

impl Write for Out {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.borrow_mut().write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.borrow_mut().flush()
    }
}

/// The session's trace: the last rows, renumbered to the lines they will
/// have in the saved script, and the sensor events among them.
struct Recorded {
    /// Rows kept at most (the oldest go first).
    cap: usize,
    rows: VecDeque<TraceRow>,
    /// Sensor events, each at its frame counted over the whole session.
    events: VecDeque<SensorEvent>,
    /// Sweep results, each with the frame it ended at (counted likewise).
    sweeps: VecDeque<(usize, SweepResult)>,
    /// Rows recorded over the whole session (the oldest may be gone).
    pushed: usize,
    /// Sweeps made over the whole session.
    sweeps_made: usize,
}

impl Default for Recorded {
    fn default() -> Self {
        Recorded {
            cap: MAX_TRACE_ROWS,
            rows: VecDeque::new(),
            events: VecDeque::new(),
            sweeps: VecDeque::new(),
            pushed: 0,
            sweeps_made: 0,
        }
    }
}

impl Recorded {
    /// Frame 0 of what is kept: how many rows went before the first kept one.
    fn first_frame(&self) -> usize {
        self.pushed - self.rows.len()
    }
}

struct SessionTrace {
    rec: Rc<RefCell<Recorded>>,
    offset: Rc<Cell<usize>>,
}

impl TraceSink for SessionTrace {
    fn row(&mut self, row: &TraceRow) {
        let mut r = *row;
        r.line += self.offset.get();
        let mut rec = self.rec.borrow_mut();
        if rec.rows.len() == rec.cap {
            rec.rows.pop_front();
        }
        rec.rows.push_back(r);
        rec.pushed += 1;
        let first = rec.first_frame();
        while rec.events.front().is_some_and(|e| e.frame < first) {
            rec.events.pop_front();
        }
        while rec.sweeps.front().is_some_and(|(f, _)| *f < first) {
            rec.sweeps.pop_front();
        }
    }
    fn event(&mut self, event: &SensorEvent) {
        let mut rec = self.rec.borrow_mut();
        let mut e = event.clone();
        e.frame = rec.pushed;
        e.line += self.offset.get();
        rec.events.push_back(e);
    }
    fn sweep(&mut self, result: &SweepResult) {
        let mut rec = self.rec.borrow_mut();
        if rec.sweeps.len() == MAX_SWEEPS {
            rec.sweeps.pop_front();
        }
        let at = rec.pushed;
        rec.sweeps.push_back((at, result.clone()));
        rec.sweeps_made += 1;
    }
}

/// What `:plot` and `:html` write.
#[derive(Clone, Copy)]
enum Picture {
    Svg,
    Html,
}

/// What the session does after an input.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    Continue,
    Quit,
}

/// What a session is built from.
pub struct Setup {
    pub arm: Arm,
    pub machine: Box<dyn Machine>,
    /// Where the arm stands (step counters; home on the simulator).
    pub start: Steps,
    /// Added to `arm run FILE` in the saved header (e.g. ` --world w.toml`).
    pub run_args: String,
    pub out: Out,
    /// Set (by Ctrl-C) to stop a move at its next increment.
    pub cancel: Arc<AtomicBool>,
    /// True while a statement runs (so Ctrl-C knows what to stop).
    pub running: Arc<AtomicBool>,
    /// What `:plot` and `:html` draw: the simulator's world (empty for a board).
    pub world: World,
    /// Pace each input by the arm's clock (`--realtime`; the simulator only).
    pub realtime: bool,
    /// The live page (`--view`): told of the arm as it moves and after each
    /// input.
    pub view: Option<Arc<crate::view::Hub>>,
}

/// The host state a statement can change besides variables.
#[derive(Debug, Clone, Copy, PartialEq)]
struct HostState {
    counters: Steps,
    speed: u32,
    temperature_c: f64,
    commands: u64,
}

/// The help of a statement stopped by Ctrl-C in the REPL (which has no
/// `--timeout`, unlike `arm run`).
use crate::motion::errors::CANCELLED_HELP;

const REPL_CANCELLED_HELP: &str = "it was stopped by Ctrl-C: the arm stands where the pose below says; type the statement again to go on";

pub struct Session {
    arm: Arm,
    /// The host, output and budgets every input runs on.
    exec: Exec,
    /// The same host as `exec`'s.
    host: Rc<RefCell<Host>>,
    vars: Vec<(String, Value)>,
    points: Vec<(String, Steps)>,
    transcript: Vec<String>,
    trace: Rc<RefCell<Recorded>>,
    offset: Rc<Cell<usize>>,
    /// What `:plot` and `:html` draw the arm among (nothing for a board).
    world: World,
    cancel: Arc<AtomicBool>,
    running: Arc<AtomicBool>,
    out: Out,
    run_args: String,
    sensors: Option<Sensors>,
    status: i32,
    /// The output could not be written (`status` says how).
    output_failed: bool,
    /// Where `:step` reads the debugger's commands (docs/debugging.md).
    commands: crate::debug::Commands<'static>,
    view: Option<Arc<crate::view::Hub>>,
    /// The page's jogs waiting for the next input (at a terminal, where the
    /// prompt owns the input; piped, they come in with the lines).
    queued: Option<std::sync::mpsc::Receiver<String>>,
}

fn split_word(t: &str) -> (&str, &str) {
    let t = t.trim_start();
    match t.find(char::is_whitespace) {
        Some(i) => (&t[..i], t[i..].trim()),
        None => (t, ""),
    }
}

/// What a REPL word became, shown before it runs.
fn expansion_note(ex: &words::Expansion) -> String {
    let mut s = format!("  = {}\n", ex.text);
    if let Some(n) = &ex.note {
        s.push_str(&format!("  ({n})\n"));
    }
    s
}

/// The plural ending for a count.
/// Why a name `:save` was given is not one to create, if it is not: quotes
/// (`:save ""` would make a file named `""`), control characters, a folder.
fn odd_name(file: &str) -> Option<&'static str> {
    if file.contains(['"', '\'']) {
        Some("it has quotes in it")
    } else if file.chars().any(char::is_control) {
        Some("it has control characters in it")
    } else if file.ends_with('/') || Path::new(file).is_dir() {
        Some("it names a folder")
    } else if file.starts_with('-') {
        Some("it starts with `-`")
    } else {
        None
    }
}

/// The debugger's commands from the terminal: the prompt on the session's
/// output, a line of standard input (what is typed shows itself).
fn terminal_commands(mut out: Out) -> crate::debug::Commands<'static> {
    use crate::source::{Line, MAX_INPUT_LINE, read_line};
    Box::new(move |prompt| {
        loop {
            let _ = write!(out, "{prompt}");
            let _ = out.flush();
            match read_line(&mut std::io::stdin().lock(), MAX_INPUT_LINE) {
                Ok(None) | Err(_) => {
                    let _ = writeln!(out);
                    return None;
                }
                Ok(Some(Line::Text(t))) => {
                    return Some(String::from_utf8_lossy(&t).trim_end().to_string());
                }
                Ok(Some(l @ Line::TooLong(_))) => {
                    let _ = writeln!(out, "{}", l.refusal().unwrap_or_default());
                }
                Ok(Some(l @ Line::Endless)) => {
                    let _ = writeln!(out, "{}", l.refusal().unwrap_or_default());
                    return None;
                }
            }
        }
    })
}

fn plural(n: usize) -> &'static str {
    if n == 1 { "" } else { "s" }
}

fn usage(msg: impl Into<String>) -> Error {
    Error::new(Phase::Script, Code::BadParam, msg)
}

impl Session {
    /// The arm the session drives.
    pub fn arm(&self) -> &Arm {
        &self.arm
    }

    pub fn new(s: Setup) -> Session {
        let mut host = Host::new(s.arm.clone(), s.machine);
        host.start_at(s.start);
        host.set_cancel(s.cancel.clone());
        let mut watches: Vec<Box<dyn crate::motion::host::Watch>> = vec![];
        if let Some(hub) = &s.view {
            watches.push(Box::new(crate::view::Publisher::new(hub.clone())));
        }
        if s.realtime {
            let pace = crate::motion::live::Pace::new(host.clock().end());
            watches.push(Box::new(pace));
        }
        if !watches.is_empty() {
            host.set_watch(Some(Box::new(crate::view::Watches(watches))));
        }
        let trace = Rc::new(RefCell::new(Recorded::default()));
        let offset = Rc::new(Cell::new(0));
        host.set_trace(Box::new(SessionTrace {
            rec: trace.clone(),
            offset: offset.clone(),
        }));
        let sensors = host.sensors().ok();
        if let Some(hub) = &s.view {
            hub.show(&host);
        }
        // A saved session replays from where this one started.
        let mut transcript = vec![];
        if s.start != Steps::ZERO {
            transcript.push(format!(
                "{}; {}  # where the session started",
                words::goto(&s.arm, &s.start),
                words::grip_text(&s.arm, s.start[s.arm.gripper().motor])
            ));
        }
        let exec = Exec {
            host: Rc::new(RefCell::new(host)),
            out: s.out.0.clone(),
            budgets: Budgets::default(),
            executed: Rc::new(Cell::new(0)),
        };
        Session {
            arm: s.arm,
            host: exec.host.clone(),
            exec,
            vars: vec![],
            points: vec![],
            transcript,
            trace,
            offset,
            world: s.world,
            cancel: s.cancel,
            running: s.running,
            out: s.out.clone(),
            run_args: s.run_args,
            sensors,
            status: 0,
            output_failed: false,
            commands: terminal_commands(s.out),
            view: s.view,
            queued: None,
        }
    }

    /// The page's jogs to run before the next input (at a terminal).
    pub fn queue_page_jogs(&mut self, rx: std::sync::mpsc::Receiver<String>) {
        self.queued = Some(rx);
    }

    /// Where `:step` reads its commands: the session's own input, when it
    /// is piped (the default reads the terminal).
    pub fn set_commands(&mut self, c: crate::debug::Commands<'static>) {
        self.commands = c;
    }

    /// The session's output stream (a handle on it).
    pub fn out(&self) -> Out {
        self.out.clone()
    }

    /// An input the REPL cannot take at all: an error, and nothing runs.
    pub fn reject(&mut self, msg: &str) {
        self.refuse(msg, "type or pipe UTF-8 text; the input line was skipped");
    }

    /// An input refused before it is read as a statement (too long, not text).
    pub fn refuse(&mut self, msg: &str, help: &str) {
        let e = Error::new(Phase::Script, Code::Syntax, msg).help(help);
        self.fail(&e, "input", "");
    }

    /// What the session drives (`simulator`, or the board's port).
    pub fn machine_name(&self) -> String {
        self.host.borrow().machine().name()
    }

    /// 0 while nothing failed, else the exit code of the first error.
    pub fn status(&self) -> i32 {
        self.status
    }

    pub fn variable_names(&self) -> Vec<String> {
        self.vars.iter().map(|v| v.0.clone()).collect()
    }

    pub fn point_names(&self) -> Vec<String> {
        self.points.iter().map(|p| p.0.clone()).collect()
    }

    /// The script `:save` would write now.
    pub fn script(&self, file: &str) -> String {
        let mut s = format!(
            "# armscript session saved by `arm repl`: run it with `arm run {file}{}`.\n\
             # Its `point` lines are the named points; `:load` restores them.\n",
            self.run_args
        );
        for l in &self.transcript {
            s.push_str(l);
            s.push('\n');
        }
        // Where the session ended is not known: say so, never a guess.
        if let Some(t) = self.host.borrow().unknown_text() {
            s.push_str(&format!("# At the end of the session {t}.\n"));
        }
        s
    }

    pub fn write(&mut self, text: &str) {
        let written = self
            .out
            .write_all(text.as_bytes())
            .and_then(|()| self.out.flush());
        if let Err(e) = written
            && !self.output_failed
        {
            // Nothing more can be shown: the session ends after this input,
            // quietly if the reader went away, else with A020 on stderr.
            self.output_failed = true;
            let e = crate::diag::out::error(&e, "the session's output");
            if !crate::diag::out::is_closed(&e) {
                eprint!("{}", diag::render(&e, "", ""));
            }
            self.status = e.phase.exit_code();
        }
    }

    fn fail(&mut self, e: &Error, name: &str, text: &str) {
        // The REPL has no `--timeout`: only Ctrl-C stops a statement here.
        let mut e = e.clone();
        if e.code == Code::Cancelled && e.help.as_deref() == Some(CANCELLED_HELP) {
            e.help = Some(REPL_CANCELLED_HELP.into());
        }
        let r = diag::render(&e, name, text);
        self.write(&r);
        if self.status == 0 {
            self.status = e.phase.exit_code();
        }
    }

    /// An error about a whole input (no caret: it would underline all of it).
    fn fail_line(&mut self, e: Error) {
        self.fail(&e, "input", "");
    }

    /// Handle one complete input: a statement or block, a REPL word, or a
    /// `:command`. The session ends once its output cannot be written.
    pub fn handle(&mut self, input: &str) -> Flow {
        let jogs: Vec<String> = self
            .queued
            .as_ref()
            .map(|rx| rx.try_iter().collect())
            .unwrap_or_default();
        for jog in jogs {
            self.write(&format!("(from the page) {jog}\n"));
            self.handle_input(&jog);
            self.show_on_page();
        }
        let flow = self.handle_input(input);
        self.show_on_page();
        if self.output_failed { Flow::Quit } else { flow }
    }

    /// The arm as it stands now, on the page (if there is one).
    fn show_on_page(&self) {
        if let Some(hub) = &self.view {
            hub.show(&self.host.borrow());
        }
    }

    fn handle_input(&mut self, input: &str) -> Flow {
        let text = input.trim_end();
        let t = text.trim_start();
        if t.is_empty() {
            return Flow::Continue;
        }
        if t.starts_with(':') {
            return self.command(t);
        }
        let (first, _) = split_word(t);
        match first {
            "jog" | "here" => {
                let line = match comment_start(t) {
                    Some(i) => t[..i].trim_end(),
                    None => t,
                };
                let (_, args) = split_word(line);
                if line.contains(['\n', ';', '{']) {
                    let e = usage(format!("`{first}` works only on a line of its own"))
                        .help("type it alone on its line; `goto NAME` works inside blocks");
                    self.fail_line(e);
                } else if first == "jog" {
                    self.jog(line, args);
                } else {
                    self.here(args);
                }
            }
            _ => self.statements(text),
        }
        Flow::Continue
    }

    /// A bare expression (`pose.x`, `1 + 2`, a variable's name): run as
    /// `_ = <expr>`, and its value shown. Not a statement of the table nor
    /// a keyword statement; one line that parses as an expression.
    fn expression(&self, text: &str) -> Option<String> {
        let t = text.trim();
        let (first, _) = split_word(t);
        let word = first
            .split(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
            .next()
            .unwrap_or("");
        if t.contains('\n')
            || crate::lang::find(word).is_some()
            || crate::lang::KEYWORDS.contains(&word)
        {
            return None;
        }
        // A bare unknown word is more likely a mistyped statement (`hom`).
        let bare = t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
        let known = self.vars.iter().any(|(n, _)| n == t)
            || t == "pose"
            || crate::machine::SENSORS.iter().any(|s| s.name == t);
        if bare && !known {
            return None;
        }
        let with = |head: &str| format!("{head}{t}");
        let stmt = if self.vars.iter().any(|(n, _)| n == "_") {
            with("_ = ")
        } else {
            with("let _ = ")
        };
        let parsed = crate::syntax::parse(&stmt).ok()?;
        matches!(
            parsed.as_slice(),
            [s] if matches!(s.kind, crate::syntax::ast::StmtKind::Let(..) | crate::syntax::ast::StmtKind::Assign(..))
        )
        .then_some(stmt)
    }

    fn statements(&mut self, text: &str) {
        if let Some(stmt) = self.expression(text) {
            // An error before it runs points at what was typed.
            if let Err(mut e) = compile_in(
                &Source::new("input", stmt.clone()),
                &self.arm,
                &self.context(),
            ) {
                let typed = text.trim();
                let lead = stmt.len() - typed.len();
                e.span = e
                    .span
                    .filter(|s| s.start >= lead)
                    .map(|s| Span::new(s.start - lead, s.end - lead));
                return self.fail(&e, "input", typed);
            }
            let recorded = vec![format!("{stmt}  # the value shown: `_`")];
            if self.run_chunk(&Source::new("input", stmt), recorded, 0)
                && let Some((_, v)) = self.vars.iter().find(|(n, _)| n == "_")
            {
                let shown = format!("  = {v}\n");
                self.write(&shown);
            }
            return;
        }
        let expanded = match words::expand_gotos(text, &self.arm, &self.points) {
            Ok(t) => t,
            Err(e) => return self.fail(&e, "input", text),
        };
        let (first, _) = split_word(text);
        if first == "else" || first.starts_with("else{") {
            let at = text.len() - text.trim_start().len();
            let e = Error::script(Code::Syntax, "`else` without an `if`", Span::new(at, at + 4)).help(
                "an input ends where its braces balance: write `} else {` on the line that closes the `if`",
            );
            return self.fail(&e, "input", text);
        }
        // A `goto` is saved as typed: the saved script declares its point.
        let lines = text.lines().map(str::to_string).collect();
        self.run_chunk(&Source::new("input", expanded), lines, 0);
    }

    fn context(&self) -> Context {
        Context {
            names: self
                .vars
                .iter()
                .map(|(n, v)| Predeclared {
                    name: n.clone(),
                    value: Some(v.clone()),
                })
                .collect(),
            start: Some(self.host.borrow().counters()),
            params: None,
            world: None,
        }
    }

    fn host_state(&self) -> HostState {
        let h = self.host.borrow();
        HostState {
            counters: h.counters(),
            speed: h.speed(),
            temperature_c: h.temperature_c(),
            commands: h.commands(),
        }
    }

    /// What an input's `range` or `sweep` measured, a line each (the last
    /// of each the input made): direction and distance; a sweep's object
    /// with its width and shape.
    fn measured(&self, program: &Program, sweeps_before: usize) -> String {
        let mut out = String::new();
        let ranged = program
            .code
            .iter()
            .any(|i| matches!(i, Instr::Act(a) if matches!(**a, crate::compile::instr::Action::Range { .. })));
        if ranged && let Some(r) = self.host.borrow().last_range() {
            out.push_str(&show::ranging(&r));
        }
        let rec = self.trace.borrow();
        if rec.sweeps_made > sweeps_before
            && let Some((_, s)) = rec.sweeps.back()
        {
            out.push_str(&show::sweep(s));
        }
        out
    }

    /// Compile, check and run one input. On success its `recorded` lines join
    /// the transcript; they stand at line `lead + 1` onward for the trace.
    fn run_chunk(&mut self, src: &Source, recorded: Vec<String>, lead: usize) -> bool {
        self.run_chunk_with(src, recorded, lead, false)
    }

    /// As [`Session::run_chunk`]; `step`: under the debugger, stopping
    /// before its first statement (`:step`).
    fn run_chunk_with(
        &mut self,
        src: &Source,
        recorded: Vec<String>,
        lead: usize,
        step: bool,
    ) -> bool {
        let program = match compile_in(src, &self.arm, &self.context()) {
            Ok(p) => p,
            Err(e) => {
                self.fail(&e, &src.name, &src.text);
                return false;
            }
        };
        let before = self.host_state();
        let sweeps_before = self.trace.borrow().sweeps_made;
        let mut measured = String::new();
        self.host.borrow_mut().forget_range();
        self.offset.set(HEADER_LINES + self.transcript.len() + lead);
        self.cancel.store(false, Ordering::Relaxed);
        self.running.store(true, Ordering::Relaxed);
        // Each input is a run of its own: its budget starts afresh.
        self.exec.executed.set(0);
        let ran = if step {
            let commands = &mut self.commands;
            let debugger = crate::debug::Debugger::new(
                &program,
                &src.name,
                &[],
                true,
                Box::new(self.out.clone()),
                Box::new(|prompt: &str| commands(prompt)),
            );
            let stops: Box<dyn crate::vm::Stops + '_> = Box::new(debugger);
            crate::script::run_program_with(&program, &self.exec, &self.vars, None, Some(stops))
        } else {
            crate::script::run_program(&program, &self.exec, &self.vars, None)
        };
        self.running.store(false, Ordering::Relaxed);
        let slots = ran.slots;
        let result = match ran.error {
            None => Ok(ran.report),
            Some(e) => Err(e),
        };
        let ok = match result {
            Ok(report_values) => {
                self.vars = program
                    .slots
                    .iter()
                    .zip(slots)
                    .enumerate()
                    .filter(|(i, (n, _))| {
                        !n.starts_with('$') && !program.is_local(*i as crate::compile::instr::Slot)
                    })
                    .map(|(_, (n, v))| (n.clone(), v))
                    .collect();
                self.write(&crate::runtime::report_text(&report_values));
                measured = self.measured(&program, sweeps_before);
                self.transcript.extend(recorded);
                true
            }
            Err(e) => {
                self.fail(&e, &src.name, &src.text);
                self.record_stop(&before, &src.text, &e);
                false
            }
        };
        self.after(&program, &before);
        self.write(&measured);
        ok
    }

    /// A statement that failed after it changed the arm or the host: the
    /// transcript notes it and takes the saved script to the same state, so
    /// what follows replays from where the arm really is.
    fn record_stop(&mut self, before: &HostState, text: &str, e: &Error) {
        let now = self.host_state();
        let mut restore = vec![];
        if now.speed != before.speed {
            restore.push(format!("speed {}", now.speed));
        }
        if now.temperature_c != before.temperature_c {
            restore.push(format!("temperature {}", fmt_num(now.temperature_c)));
        }
        if now.counters != before.counters {
            restore.push(words::goto(&self.arm, &now.counters));
            let grip = self.arm.gripper().motor;
            if now.counters[grip] != before.counters[grip] {
                restore.push(words::grip_text(&self.arm, now.counters[grip]));
            }
        }
        if restore.is_empty() {
            return;
        }
        let message = e.message.lines().next().unwrap_or("");
        let what = if message.starts_with('`') {
            message.to_string()
        } else {
            let first = text.lines().next().unwrap_or("").trim();
            format!("`{first}`: {message}")
        };
        self.transcript
            .push(format!("# stopped: {what} [{}]", e.code.id()));
        self.transcript
            .push(format!("{}  # where it stopped", restore.join("; ")));
    }

    /// After an input that moved (or could have moved) the arm: the pose, and
    /// any sensor that changed.
    fn after(&mut self, program: &Program, before: &HostState) {
        let moving = program
            .code
            .iter()
            .any(|i| matches!(i, Instr::Act(a) if a.may_move(&crate::kinematics::MotorRoles::ANY) != Motors::NONE));
        let now = self.host_state();
        if !moving && now.counters == before.counters && now.commands == before.commands {
            return;
        }
        let mut text = show::after_motion(&self.host.borrow());
        let reading = self.host.borrow_mut().sensors().ok();
        if let (Some(old), Some(new)) = (self.sensors, reading)
            && let Some(c) = show::sensor_changes(&old, &new)
        {
            text.push_str(&c);
        }
        if reading.is_some() {
            self.sensors = reading;
        }
        self.write(&text);
    }

    fn jog(&mut self, line: &str, args: &str) {
        let counters = self.host.borrow().counters();
        let ex = match words::parse_jog(&self.arm, args)
            .and_then(|j| words::jog(&self.arm, &counters, &j, line))
        {
            Ok(ex) => ex,
            Err(e) => return self.fail_line(e),
        };
        self.write(&expansion_note(&ex));
        let recorded = vec![format!("{}  # {line}", ex.text)];
        self.run_chunk(&Source::new("jog", ex.text), recorded, 0);
    }

    fn here(&mut self, name: &str) {
        if !words::valid_name(name) {
            let e = usage(if name.is_empty() {
                "`here` needs a name for the point: here NAME".to_string()
            } else {
                format!("`{name}` cannot name a point: use letters, digits and `_`, not a keyword")
            })
            .help("e.g. `here above_cup`, then `goto above_cup`");
            return self.fail_line(e);
        }
        let unknown = self.host.borrow().unknown_text();
        if let Some(t) = unknown {
            let e = Error::new(
                Phase::Io,
                Code::Io,
                format!("cannot teach `{name}` here: {t}"),
            )
            .help("put the arm at home by hand and run `arm zero --port …`, then start again");
            return self.fail_line(e);
        }
        let c = self.host.borrow().counters();
        match self.points.iter_mut().find(|p| p.0 == name) {
            Some(p) => p.1 = c,
            None => self.points.push((name.to_string(), c)),
        }
        // Saved as a declaration: the script's `goto NAME` goes there.
        self.transcript.push(format!(
            "{}  # here {name}",
            words::point_decl(&self.arm, name, &c)
        ));
        let value = Value::from(&crate::motion::results::PoseInfo::at(&self.arm, &c));
        match self.vars.iter_mut().find(|v| v.0 == name) {
            Some(v) => v.1 = value,
            None => self.vars.push((name.to_string(), value)),
        }
        let text = format!(
            "  point {name} = {}\n",
            show::pose_line(&self.arm, &self.host.borrow().pose())
        );
        self.write(&text);
    }

    fn command(&mut self, t: &str) -> Flow {
        let (cmd, arg) = split_word(t);
        match cmd {
            ":help" | ":h" | ":?" => {
                let text = if arg.is_empty() {
                    Some(help::overview())
                } else {
                    help::topic(&self.arm, arg)
                };
                match text {
                    Some(s) => self.write(&s),
                    None => {
                        let mut e = usage(format!("no help on `{arg}`"));
                        e = match did_you_mean(arg, help::topics()) {
                            Some(m) => e.help(format!("did you mean `{m}`?")),
                            None => e.help("`:help` lists the statements, words and commands"),
                        };
                        self.fail_line(e);
                    }
                }
            }
            ":pose" => {
                let host = self.host.borrow();
                // No guess: the last answered pose is named as such.
                let s = match host.unknown_text() {
                    Some(t) => format!("  unknown  {t}\n"),
                    None => show::full_pose(&host),
                };
                drop(host);
                self.write(&s);
            }
            ":sensors" => {
                let r = self.host.borrow_mut().sensors();
                match r {
                    Ok(s) => {
                        let held = self.host.borrow_mut().machine_mut().held();
                        self.sensors = Some(s);
                        self.write(&show::sensors(&s, held.as_deref()));
                    }
                    Err(e) => {
                        let why = match e {
                            crate::motion::errors::MotionError::Machine(m) => m.to_string(),
                            other => format!("{other:?}"),
                        };
                        let e = Error::new(
                            Phase::Io,
                            Code::Sensor,
                            format!("cannot read the sensors: {why}"),
                        )
                        .help("check the board's link and its sensor inputs (docs/firmware.md)");
                        self.fail_line(e);
                    }
                }
            }
            ":trace" => self.show_trace(arg),
            ":compile" => self.compile_only(arg),
            ":points" => {
                let mut s = String::new();
                let w = self.points.iter().map(|p| p.0.len()).max().unwrap_or(0);
                for (n, c) in &self.points {
                    let pose = show::pose_line(&self.arm, &self.arm.pose(c));
                    s.push_str(&format!("  {n:<w$} = {pose}\n"));
                }
                if s.is_empty() {
                    s = "  no points yet: `here NAME` teaches one\n".into();
                }
                self.write(&s);
            }
            ":save" => self.save(arg, false),
            ":save!" => self.save(arg, true),
            ":plot" => self.picture(arg, Picture::Svg),
            ":html" => self.picture(arg, Picture::Html),
            ":load" => self.load(arg, false),
            ":step" => self.load(arg, true),
            ":quit" | ":q" | ":exit" => return Flow::Quit,
            _ => {
                let e = Error::new(
                    Phase::Script,
                    Code::UnknownStatement,
                    format!("unknown command `{cmd}`"),
                );
                let e = match did_you_mean(cmd, help::COMMANDS.iter().map(|c| c.name)) {
                    Some(m) => e.help(format!("did you mean `{m}`?")),
                    None => e.help("`:help` lists the commands"),
                };
                self.fail_line(e);
            }
        }
        Flow::Continue
    }

    fn show_trace(&mut self, arg: &str) {
        let rec = self.trace.borrow();
        let rows = &rec.rows;
        let n = match arg {
            "" => TRACE_DEFAULT,
            "all" => rows.len(),
            _ => match arg.parse::<usize>() {
                Ok(n) => n,
                Err(_) => {
                    drop(rec);
                    let e = usage(format!("`{arg}` is not a number of rows"))
                        .help("`:trace`, `:trace 50` or `:trace all`");
                    return self.fail_line(e);
                }
            },
        };
        let from = rows.len().saturating_sub(n);
        let last: Vec<TraceRow> = rows.iter().skip(from).copied().collect();
        drop(rec);
        let layout = self.host.borrow().layout();
        self.write(&crate::motion::record::trace_csv(layout, &last));
    }

    /// `:compile`: what an input would run, compiled and checked from here.
    fn compile_only(&mut self, arg: &str) {
        if arg.is_empty() {
            return self.fail_line(
                usage("`:compile` needs a statement: :compile <statement>")
                    .help("e.g. `:compile hmove dx=5 count=3`"),
            );
        }
        let (first, rest) = split_word(arg);
        let text = if first == "jog" {
            let c = self.host.borrow().counters();
            match words::parse_jog(&self.arm, rest).and_then(|j| words::jog(&self.arm, &c, &j, arg))
            {
                Ok(ex) => {
                    self.write(&expansion_note(&ex));
                    ex.text
                }
                Err(e) => return self.fail_line(e),
            }
        } else {
            match words::expand_gotos(arg, &self.arm, &self.points) {
                Ok(x) => x,
                Err(e) => return self.fail(&e, "input", arg),
            }
        };
        let src = Source::new("input", text);
        match compile_in(&src, &self.arm, &self.context()) {
            Ok(p) => self.write(&p.disassemble()),
            Err(e) => self.fail(&e, &src.name, &src.text),
        }
    }

    /// The session so far as a run: the kept trace from where it starts,
    /// the sensor events and the sweeps, ending at the current pose.
    fn as_run(&self) -> RunResult {
        let rec = self.trace.borrow();
        let host = self.host.borrow();
        // Counters only change through trace rows, so the first kept row's
        // start is the current counters less every kept row's steps.
        let mut start = host.counters();
        for r in &rec.rows {
            start = r.steps.to(&start);
        }
        let sweeps = rec.sweeps.iter().map(|(_, v)| v.clone()).collect();
        let first = rec.first_frame();
        let events = rec
            .events
            .iter()
            .map(|e| SensorEvent {
                frame: e.frame - first,
                ..e.clone()
            })
            .collect();
        drop(host);
        let held = self.host.borrow_mut().machine_mut().held();
        let (pose, names, layout, duration_s) = {
            let h = self.host.borrow();
            (h.pose(), h.arm().joint_names(), h.layout(), h.clock().end())
        };
        RunResult {
            report: vec![],
            trace: rec.rows.iter().copied().collect(),
            pose,
            names,
            layout,
            held,
            sweeps,
            start,
            events,
            error: None,
            made: rec.rows.len() as u64,
            duration_s,
            notes: vec![],
        }
    }

    /// `:plot FILE.svg [side|top|both]` and `:html FILE.html`: the session so
    /// far as `arm plot` and `arm run --html` draw a run.
    fn picture(&mut self, arg: &str, kind: Picture) {
        let (file, view) = split_word(arg);
        let (cmd, example) = match kind {
            Picture::Svg => (":plot", ":plot session.svg"),
            Picture::Html => (":html", ":html session.html"),
        };
        if file.is_empty() {
            return self.fail_line(
                usage(format!("`{cmd}` needs a file name: {cmd} FILE"))
                    .help(format!("e.g. `{example}`")),
            );
        }
        let view = match (kind, view) {
            (_, "") | (Picture::Svg, "both") => plot::View::Both,
            (Picture::Svg, "side") => plot::View::Side,
            (Picture::Svg, "top") => plot::View::Top,
            (_, other) => {
                return self.fail_line(usage(format!("`{other}` is not a view")).help(
                    match kind {
                        Picture::Svg => "`:plot FILE`, or with a view: `side`, `top` or `both`",
                        Picture::Html => "`:html FILE` takes only the file",
                    },
                ));
            }
        };
        let run = self.as_run();
        let scene = plot::Scene::new(&self.arm, &self.world, &run);
        let text = match kind {
            Picture::Svg => scene.svg(view, true),
            Picture::Html => {
                let source = self.script("session.arm");
                plot::replay::html(&scene, &source, "arm repl session", None)
            }
        };
        let n = run.trace.len();
        self.write_file(
            file,
            &text,
            &format!("  drew {n} step command{} to {file}\n", plural(n)),
        );
    }

    /// Write a file the user named, and say so; or say why not.
    fn write_file(&mut self, file: &str, text: &str, done: &str) {
        match crate::diag::out::write_atomic(Path::new(file), text.as_bytes()) {
            Ok(()) => self.write(done),
            Err(e) => {
                let e = Error::new(Phase::Io, Code::Io, format!("cannot write {file}: {e}"))
                    .help("check that the folder exists and is writable");
                self.fail_line(e);
            }
        }
    }

    /// `:save FILE`, or with `overwrite` (`:save! FILE`) over an existing file.
    fn save(&mut self, file: &str, overwrite: bool) {
        if file.is_empty() {
            return self.fail_line(
                usage("`:save` needs a file name: :save FILE").help("e.g. `:save pick.arm`"),
            );
        }
        if let Some(why) = odd_name(file) {
            return self.fail_line(
                usage(format!(
                    "`{}` is not a file name to save to: {why}",
                    file.escape_default()
                ))
                .help("e.g. `:save pick.arm` (no quotes needed)"),
            );
        }
        if !overwrite && std::fs::symlink_metadata(file).is_ok() {
            return self.fail_line(
                usage(format!("{file} exists: `:save` does not overwrite it")).help(format!(
                    "`:save! {file}` replaces it; or choose another name"
                )),
            );
        }
        let text = self.script(file);
        let (n, p) = (self.transcript.len(), self.points.len());
        let done = format!(
            "  saved {n} line{} and {p} point{} to {file}\n",
            plural(n),
            plural(p)
        );
        self.write_file(file, &text, &done);
    }

    /// `:load FILE`, or `:step FILE` (`step`: under the debugger).
    fn load(&mut self, file: &str, step: bool) {
        let word = if step { ":step" } else { ":load" };
        if file.is_empty() {
            return self.fail_line(
                usage(format!("`{word}` needs a file name: {word} FILE"))
                    .help(format!("e.g. `{word} pick.arm`")),
            );
        }
        let io = |why: String| {
            Error::new(Phase::Io, Code::Io, format!("cannot read {file}: {why}"))
                .help("give the path of a .arm script, relative to where `arm repl` started")
        };
        // Not a device or a pipe: reading one could wait for ever.
        let bytes =
            crate::source::read_bounded(std::path::Path::new(file), crate::source::MAX_FILE_BYTES)
                .map_err(|e| io(e.to_string()));
        let text = match bytes.and_then(|b| crate::compile::source_from_bytes(file, b)) {
            Ok(src) => src.text,
            Err(e) => return self.fail(&e, file, ""),
        };
        let text = match words::expand_gotos(&text, &self.arm, &self.points) {
            Ok(x) => x,
            Err(e) => return self.fail(&e, file, &text),
        };
        let dir = match Path::new(file).parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let mut recorded = vec![format!("# :load {file}")];
        recorded.extend(text.lines().map(str::to_string));
        let src = Source::new(file, text.clone()).with_dir(dir);
        if self.run_chunk_with(&src, recorded, 1, step) {
            let mut taught = 0;
            for (name, c) in text.lines().filter_map(words::parse_marker) {
                taught += 1;
                // An older saved session's marker: declared, so a later
                // `goto` replays.
                self.transcript.push(format!(
                    "{}  # here {name}",
                    words::point_decl(&self.arm, &name, &c)
                ));
                let value = Value::from(&crate::motion::results::PoseInfo::at(&self.arm, &c));
                match self.vars.iter_mut().find(|v| v.0 == name) {
                    Some(v) => v.1 = value,
                    None => self.vars.push((name.clone(), value)),
                }
                match self.points.iter_mut().find(|p| p.0 == name) {
                    Some(p) => p.1 = c,
                    None => self.points.push((name, c)),
                }
            }
            // Its `point` declarations are points of the session too.
            for line in text.lines() {
                let Some(rest) = line.trim_start().strip_prefix("point ") else {
                    continue;
                };
                let name = rest.split_whitespace().next().unwrap_or("");
                let value = self.vars.iter().find(|v| v.0 == name).map(|v| v.1.clone());
                if let Some(c) = value.and_then(|v| words::point_counters(&self.arm, &v)) {
                    taught += 1;
                    match self.points.iter_mut().find(|p| p.0 == name) {
                        Some(p) => p.1 = c,
                        None => self.points.push((name.to_string(), c)),
                    }
                }
            }
            let lines = text.lines().count();
            let mut msg = format!("  loaded {file} ({lines} lines");
            if taught > 0 {
                msg.push_str(&format!(
                    ", {taught} point{}",
                    if taught == 1 { "" } else { "s" }
                ));
            }
            msg.push_str(")\n");
            self.write(&msg);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::machine::scripted::Scripted;
    use crate::profile::Profile;

    /// Output the test can read back.
    type Buf = crate::runtime::Captured;

    fn session(machine: Box<dyn Machine>, start: Steps) -> (Session, Buf) {
        let buf = Buf::default();
        let s = Session::new(Setup {
            arm: Arm::new(Profile::rm101()),
            machine,
            start,
            run_args: String::new(),
            out: Out::new(Box::new(buf.clone())),
            cancel: Arc::new(AtomicBool::new(false)),
            running: Arc::new(AtomicBool::new(false)),
            world: World::default(),
            realtime: false,
            view: None,
        });
        (s, buf)
    }

    fn text(b: &Buf) -> String {
        b.text()
    }

    #[test]
    fn sensors_that_change_are_shown() {
        let (mut s, out) = session(Box::new(Scripted::trip_at(0, 3)), Steps::ZERO);
        s.handle("joints shoulder=41 elbow=111.32");
        assert!(!text(&out).contains("sensors:"), "{}", text(&out));
        s.handle("hmove z=-10 dx=5 count=10 until light");
        assert!(
            text(&out).contains(
                "  sensors: light_upper blocked (was clear), light_lower blocked (was clear), \
                 touch_left closed (was open), touch_right closed (was open)\n"
            ),
            "{}",
            text(&out)
        );
        assert_eq!(s.status(), 0);
    }

    #[test]
    fn a_session_away_from_home_saves_where_it_started() {
        let start = Steps::from_slice(&[25, -100, -829, -1406, 1406, -50]);
        let (mut s, out) = session(Box::new(Scripted::new()), start);
        s.handle("hmove z=-10 dx=5 count=1");
        assert_eq!(s.status(), 0, "checked from the start pose: {}", text(&out));
        let script = s.script("f.arm");
        let lines: Vec<&str> = script.lines().collect();
        assert_eq!(
            lines[HEADER_LINES],
            "joints waist=1 shoulder=41 elbow=111.32; grip width=78  # where the session started"
        );
        assert_eq!(lines[HEADER_LINES + 1], "hmove z=-10 dx=5 count=1");
    }

    /// `:plot` and `:html` draw the session as a run: from where it
    /// started, every step command, its events on the saved script's lines.
    #[test]
    fn the_session_is_drawn_as_a_run() {
        let start = Steps::from_slice(&[25, -100, -829, -1406, 1406, -50]);
        let (mut s, out) = session(Box::new(Scripted::trip_at(0, 3)), start);
        s.handle("hmove z=-10 dx=5 count=1");
        s.handle("hmove z=-10 dx=5 count=10 until light");
        assert_eq!(s.status(), 0, "{}", text(&out));
        let run = s.as_run();
        assert_eq!(run.start, start, "frame 0 is where the session started");
        // One row, then the first increment of the guarded move, stopped
        // where the beam was blocked (3 motor steps in).
        assert_eq!(run.trace.len(), 2);
        let script = s.script("session.arm");
        let lines: Vec<&str> = script.lines().collect();
        let [fired] = run.events.as_slice() else {
            panic!("one event: {:?}", run.events)
        };
        assert_eq!(fired.frame, 2, "after the second row");
        assert_eq!(
            lines[fired.line - 1],
            "hmove z=-10 dx=5 count=10 until light"
        );
        let dir = std::env::temp_dir().join(format!("armscript-repl-plot-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("a folder");
        let (svg, html) = (dir.join("s.svg"), dir.join("s.html"));
        s.handle(&format!(":plot {}", svg.display()));
        s.handle(&format!(":html {}", html.display()));
        assert!(
            text(&out).contains("drew 2 step commands to"),
            "{}",
            text(&out)
        );
        let svg = std::fs::read_to_string(svg).expect("the SVG");
        assert!(svg.starts_with("<svg") && svg.contains(r#"class="event""#));
        let html = std::fs::read_to_string(html).expect("the page");
        assert!(html.contains(r#""frames":3"#) && html.contains("until light: met"));
        s.handle(&format!(":plot {} sideways", dir.join("x.svg").display()));
        assert!(text(&out).contains("`sideways` is not a view"));
        s.handle(":html");
        assert!(text(&out).contains("`:html` needs a file name"));
        s.handle(":plot /nonexistent/dir/x.svg");
        assert!(text(&out).contains("cannot write /nonexistent/dir/x.svg"));
        // A sweep is kept for the pictures, even one that found nothing.
        assert!(s.as_run().sweeps.is_empty());
        s.handle("sweep from=0 to=2 step=1");
        assert_eq!(s.as_run().sweeps.len(), 1, "{}", text(&out));
    }

    /// When the oldest rows go, so do their events, and the drawing starts
    /// at the first row kept, from the counters before it.
    #[test]
    fn a_long_session_is_drawn_from_its_oldest_kept_row() {
        let (mut s, out) = session(Box::new(Scripted::trip_at(0, 3)), Steps::ZERO);
        s.trace.borrow_mut().cap = 3;
        s.handle("hmove dx=5 count=1 until light"); // row 1; the beam blocked after it
        assert_eq!(s.as_run().events.len(), 1, "{}", text(&out));
        s.handle("turn by=1; turn by=1; turn by=1");
        assert_eq!(s.status(), 0, "{}", text(&out));
        let run = s.as_run();
        assert_eq!(run.trace.len(), 3);
        // The beam was blocked at the pose the drawing now starts from.
        assert_eq!(run.events.len(), 1);
        assert_eq!(run.events[0].frame, 0);
        let arm = Arm::new(Profile::rm101());
        let after_first = arm.pose(&run.start);
        assert!(
            (after_first.bearing - 0.0).abs() < 1e-9,
            "frame 0: before the first turn"
        );
        assert!((run.pose.bearing - 3.0).abs() < 1e-9);
        s.handle("turn by=1");
        let run = s.as_run();
        assert!(run.events.is_empty(), "the event went with its pose");
        assert!((arm.pose(&run.start).bearing - 1.0).abs() < 1e-9);
        let scene = plot::Scene::new(&arm, &s.world, &run);
        assert_eq!(scene.len(), 4);
    }

    #[test]
    fn variables_carry_over_and_failed_inputs_leave_none() {
        let (mut s, out) = session(Box::new(Scripted::new()), Steps::ZERO);
        s.handle("let a = 2");
        s.handle("a = a + 1; let b = 1 / 0");
        assert!(text(&out).contains("division by zero"), "{}", text(&out));
        s.handle("print a");
        assert!(text(&out).ends_with("\n2\n"), "{}", text(&out));
        assert_eq!(s.variable_names(), ["a"]);
        // The check knows `1 / 0` before the input runs.
        assert_eq!(s.status(), 65);
    }
}
