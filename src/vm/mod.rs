//! The VM: runs a checked [`Program`] instruction by instruction over a value
//! stack and variable slots. Expressions go through [`crate::value::ops`]
//! (the check runs the same); statements of the table become a motion
//! [`crate::motion::Op`] through [`Action::op`] and run on the run's
//! [`Host`]. Runtime errors carry the statement's span and say where the arm
//! stopped.

use crate::compile::instr::{
    Action, Arg, Grip, Instr, MAX_CALL_DEPTH, Program, for_continues, for_item, too_deep,
};
use crate::diag::{Code, Error, Phase, Problem};
use crate::kinematics::line::Axis;
use crate::motion::errors::{CANCELLED_HELP, MotionError, describe, edge_words};
use crate::motion::host::{Done, Host};
use crate::motion::results::LineOutcome;
use crate::value::{Value, ops};
use std::cell::{Cell, RefCell};
use std::io::Write;
use std::rc::Rc;
use std::sync::atomic::Ordering;

/// Most values on the stack at once (expressions are shallow; this is a guard).
const MAX_STACK: usize = 4096;

/// What one run may spend.
#[derive(Debug, Clone, Copy)]
pub struct Budgets {
    /// Instructions executed (by every VM of the run) before it stops with an error.
    pub max_instructions: u64,
    /// Step commands sent before the run stops with an error.
    pub max_commands: u64,
}

impl Default for Budgets {
    fn default() -> Self {
        Budgets {
            max_instructions: 200_000_000,
            max_commands: 10_000_000,
        }
    }
}

/// Where `print` writes; shared with Rhai and the statements it issues.
pub type Output = Rc<RefCell<Box<dyn Write>>>;

/// What every VM of one run shares: the host (machine, counters, trace), the
/// output, the budgets and how much of them is spent. A run, a REPL session
/// and the statements Rhai issues all run VMs over one of these.
#[derive(Clone)]
pub struct Exec {
    pub host: Rc<RefCell<Host>>,
    pub out: Output,
    pub budgets: Budgets,
    /// Instructions executed so far, by every VM over this.
    pub executed: Rc<Cell<u64>>,
}

impl Exec {
    pub fn new(host: Host, out: Box<dyn Write>, budgets: Budgets) -> Exec {
        Exec {
            host: Rc::new(RefCell::new(host)),
            out: Rc::new(RefCell::new(out)),
            budgets,
            executed: Rc::new(Cell::new(0)),
        }
    }
}

/// Hooks for Rhai (implemented in `script`): the VM knows nothing of the engine.
pub trait ScriptHost {
    /// Run inline block `idx`, with the VM's variables visible and settable.
    fn run_block(&mut self, idx: usize, pc: usize, vm: &mut VmState<'_>) -> Result<(), Error>;
    /// Call a function with arguments.
    fn call(
        &mut self,
        name: &str,
        args: Vec<Value>,
        pc: usize,
        vm: &mut VmState<'_>,
    ) -> Result<Value, Error>;
}

/// A debugger (implemented in `debug`): while one is attached the VM asks
/// it before each statement whether to stop there. A run without one runs
/// a copy of the loop that never asks.
pub trait Stops {
    /// Before the statement that starts at `pc` (one of
    /// `Program::statements`), with `depth` procedure calls under way.
    fn wants(&mut self, pc: usize, depth: usize) -> bool;
    /// Stopped there, the arm standing still: take commands until the run
    /// goes on (`Ok`) or is to end with this error (`quit`).
    fn stopped(&mut self, at: &Stop<'_>) -> Result<(), Error>;
}

/// Where a run stands when it stops for the debugger.
pub struct Stop<'a> {
    pub pc: usize,
    pub program: &'a Program,
    /// Every variable's value (a procedure's locals are those of the call
    /// under way).
    pub slots: &'a [Value],
    pub exec: &'a Exec,
    /// The procedure calls under way, outermost first: the procedure and
    /// the instruction that called it.
    pub calls: Vec<(u16, usize)>,
}

/// What a script host may touch while Rhai runs.
pub struct VmState<'a> {
    pub program: &'a Program,
    pub slots: &'a mut Vec<Value>,
    pub exec: &'a Exec,
}

/// A procedure call under way: where it returns to, and the caller's
/// values of the procedure's locals.
/// The total size of the values all variables hold at once (saved locals
/// of the calls under way included), counted as [`Value::measure`] counts.
pub const MAX_LIVE_SIZE: usize = 8 * crate::value::MAX_VALUE_SIZE;

/// A value's size for the live total: strings by their bytes, lists and
/// maps measured (at most [`crate::value::MAX_VALUE_SIZE`] steps).
fn size_of(v: &Value) -> usize {
    match v {
        Value::Nil | Value::Num(_) | Value::Bool(_) => 1,
        Value::Str(t) => 1 + t.len(),
        v => v.measure(crate::value::MAX_VALUE_SIZE).0,
    }
}

struct Frame {
    ret: usize,
    proc: u16,
    saved: Vec<Value>,
    /// Their sizes, still counted in the live total while they wait.
    saved_sizes: Vec<usize>,
}

/// The result of a finished run.
#[derive(Debug, Clone, Default)]
pub struct Outcome {
    /// `report` values in the order first reported.
    pub report: Vec<(String, Value)>,
}

pub struct Vm<'p> {
    program: &'p Program,
    exec: Exec,
    slots: Vec<Value>,
    /// Each slot's value's size ([`Value::measure`]) and their total with
    /// the saved locals' (the live size, bounded by [`MAX_LIVE_SIZE`]).
    sizes: Vec<usize>,
    live: usize,
    stack: Vec<Value>,
    report: Vec<(String, Value)>,
    script: Option<Box<dyn ScriptHost>>,
    /// The procedure calls under way, innermost last.
    frames: Vec<Frame>,
    /// The source line the trace shows for this VM's motion, when it is not
    /// the program's own (statements issued from Rhai show the `.arm` line).
    pub trace_line: Option<usize>,
    /// The debugger, if attached, and which instructions start a statement.
    debug: Option<(Box<dyn Stops + 'p>, Vec<bool>)>,
    /// The last `pose` value (the arm is the host's, fixed).
    pose_memo: crate::motion::results::PoseMemo,
}

impl<'p> Vm<'p> {
    pub fn new(program: &'p Program, exec: Exec) -> Vm<'p> {
        Vm {
            program,
            exec,
            slots: vec![Value::Nil; program.slots.len()],
            sizes: vec![0; program.slots.len()],
            live: 0,
            stack: Vec::with_capacity(64),
            report: vec![],
            script: None,
            frames: vec![],
            pose_memo: Default::default(),
            trace_line: None,
            debug: None,
        }
    }

    /// Attach a debugger: the run asks it before every statement.
    pub fn set_stops(&mut self, s: Box<dyn Stops + 'p>) {
        let mut starts = vec![false; self.program.code.len()];
        for (pc, _) in &self.program.statements {
            if let Some(b) = starts.get_mut(*pc) {
                *b = true;
            }
        }
        self.debug = Some((s, starts));
    }

    /// Run an expression's program (the debugger's `print`) where the run
    /// stands: no settling, no stop of the machine on an error.
    pub fn eval(&mut self) -> Result<(), Error> {
        self.run_from::<false>(0)
    }

    pub fn set_script_host(&mut self, s: Box<dyn ScriptHost>) {
        self.script = Some(s);
    }

    /// Give a variable a value; false if the program has no such variable.
    pub fn set_var(&mut self, name: &str, v: Value) -> bool {
        match self.program.slots.iter().position(|s| s == name) {
            Some(i) => {
                // Values given from outside (`--set`) are small; counted all the same.
                let n = size_of(&v);
                self.live = self.live - self.sizes[i] + n;
                self.sizes[i] = n;
                self.slots[i] = v;
                true
            }
            None => false,
        }
    }

    /// Store into a slot, keeping the live total: refused past
    /// [`MAX_LIVE_SIZE`]. Measuring a list or map walks its values, so
    /// each value walked is charged to the instruction budget (a loop of `y = big` ends by
    /// `--timeout`, Ctrl-C or the budget, as a loop of compares does).
    fn put(&mut self, pc: usize, s: crate::compile::instr::Slot, v: Value) -> Result<(), Error> {
        let i = s as usize;
        let n = match &v {
            Value::List(_) | Value::Map(_) => {
                let (n, _, visited) = v.walk(crate::value::MAX_VALUE_SIZE);
                self.spend(pc, visited as u64)?;
                n
            }
            v => size_of(v),
        };
        let live = self.live - self.sizes[i] + n;
        if live > MAX_LIVE_SIZE {
            return Err(self.located(
                pc,
                Problem::new(
                    Code::Budget,
                    format!(
                        "the variables' values would be larger than the limit together ({MAX_LIVE_SIZE} items, entries and string bytes in all)"
                    ),
                    "values have size limits (docs/language.md, \"Values\"): a loop that keeps many large values?",
                ),
            ));
        }
        self.live = live;
        self.sizes[i] = n;
        self.slots[i] = v;
        Ok(())
    }

    /// The report so far (after an error: what was reported before it).
    pub fn take_report(&mut self) -> Vec<(String, Value)> {
        std::mem::take(&mut self.report)
    }

    pub fn slots(&self) -> &[Value] {
        &self.slots
    }

    /// Run to the end.
    pub fn run(&mut self) -> Result<Outcome, Error> {
        // A late failure's mark is of this program only.
        self.exec.host.borrow_mut().take_late();
        // The run ends when the arm stands still: the motions sent ahead
        // have ended (an error among them is an earlier statement's).
        // The loop is compiled twice: only the debugger's copy asks it.
        let r = if self.debug.is_some() {
            self.run_from::<true>(0)
        } else {
            self.run_from::<false>(0)
        };
        let r = match (r, self.settle()) {
            (_, Err(e)) | (Err(e), Ok(())) => Err(e),
            (Ok(()), Ok(())) => Ok(()),
        };
        self.exec.host.borrow_mut().take_late();
        if let Err(mut e) = r {
            // The arm stays where it stopped; tell the machine to halt.
            let mut host = self.exec.host.borrow_mut();
            let _ = host.machine_mut().stop();
            if e.note.is_none() && e.phase != Phase::Script {
                // Read the sensors again only while the machine still answers.
                let answers = e.phase == Phase::Runtime
                    && !matches!(
                        e.code,
                        Code::Io | Code::Machine | Code::Sensor | Code::Cancelled
                    );
                e.note = Some(host.state_note(answers));
            }
            drop(host);
            if let Some(calls) = self.calls() {
                e.note = Some(match e.note.take() {
                    Some(n) => format!("{n}; {calls}"),
                    None => calls,
                });
            }
            return Err(e);
        }
        let _ = self.exec.out.borrow_mut().flush();
        Ok(Outcome {
            report: std::mem::take(&mut self.report),
        })
    }

    /// The calls under way, innermost first (`in `f`, called from line 9`),
    /// so an error in a procedure says which call it is; repeats counted.
    fn calls(&self) -> Option<String> {
        let calls = self.frames.iter().rev().map(|f| (f.proc, f.ret));
        self.program.call_note(calls)
    }

    /// An error at an instruction; statements of the table are quoted (an
    /// expression's caret already shows it).
    fn located(&self, pc: usize, p: Problem) -> Error {
        self.program.error_at(pc, p, Phase::Runtime)
    }

    fn err(&self, pc: usize, code: Code, msg: impl Into<String>, help: &str) -> Error {
        self.located(pc, Problem::new(code, msg, help))
    }

    fn motion_err(&self, pc: usize, e: MotionError) -> Error {
        // A motion sent ahead that failed later is its own statement's error.
        let pc = self.exec.host.borrow_mut().take_late().unwrap_or(pc);
        let (phase, p) = describe(&e);
        self.program.error_at(pc, p, phase)
    }

    /// Wait for the motions sent ahead to end (on a machine with a queue):
    /// before anything that observes the arm, prints, or ends the run.
    fn settle(&self) -> Result<(), Error> {
        let r = self.exec.host.borrow_mut().settle();
        r.map_err(|e| self.motion_err(0, e))
    }

    fn cancelled(&self, pc: usize) -> Error {
        self.err(pc, Code::Cancelled, "the run was cancelled", CANCELLED_HELP)
    }

    /// Count `work` more instructions for an operation over a whole value
    /// (compare, print, build a list), and stop as the instruction loop
    /// would: cancelled, or out of budget.
    fn spend(&self, pc: usize, work: u64) -> Result<(), Error> {
        if work == 0 {
            return Ok(());
        }
        let executed = self.exec.executed.get().saturating_add(work);
        self.exec.executed.set(executed);
        self.budget_check(pc, executed)
    }

    fn budget_check(&self, pc: usize, executed: u64) -> Result<(), Error> {
        if self.exec.host.borrow().cancel().load(Ordering::Relaxed) {
            return Err(self.cancelled(pc));
        }
        let max = self.exec.budgets.max_instructions;
        if executed > max {
            return Err(self.err(
                pc,
                Code::Budget,
                format!("the script ran {max} instructions without finishing"),
                "an endless loop? raise the budget with --max-instructions",
            ));
        }
        Ok(())
    }

    fn pop(&mut self) -> Value {
        self.stack.pop().unwrap_or(Value::Nil)
    }

    /// An operand's value as a number; `what` names its parameter.
    fn arg(&self, pc: usize, a: &Arg, what: &str) -> Result<f64, Error> {
        match a {
            Arg::Const(v) => Ok(*v),
            Arg::Var(s) => ops::number(&self.slots[*s as usize], || self.program.operand(*s, what))
                .map_err(|p| self.located(pc, p)),
        }
    }

    fn run_from<const DEBUG: bool>(&mut self, mut pc: usize) -> Result<(), Error> {
        let code = &self.program.code;
        loop {
            let Some(instr) = code.get(pc) else {
                return Ok(());
            };
            if DEBUG {
                self.debug_stop(pc)?;
            }
            let executed = self.exec.executed.get() + 1;
            self.exec.executed.set(executed);
            if executed & 1023 == 0 {
                self.budget_check(pc, executed)?;
            }
            if self.stack.len() > MAX_STACK {
                return Err(self.err(
                    pc,
                    Code::Budget,
                    "the expression stack overflowed",
                    "split the expression with `let` into smaller parts",
                ));
            }
            let mut next = pc + 1;
            if !instr.keeps_arm_unobserved() && self.exec.host.borrow().has_ahead() {
                self.settle()?;
            }
            match instr {
                Instr::Push(v) => self.stack.push(v.clone()),
                Instr::Load(s) => self.stack.push(self.slots[*s as usize].clone()),
                Instr::Store(s) => {
                    let v = self.pop();
                    self.put(pc, *s, v)?;
                }
                Instr::Pop => {
                    self.pop();
                }
                Instr::Neg => {
                    let v = self.pop();
                    let r = ops::neg(&v).map_err(|p| self.located(pc, p))?;
                    self.stack.push(r);
                }
                Instr::Not => {
                    let v = self.pop();
                    let r = ops::not(&v).map_err(|p| self.located(pc, p))?;
                    self.stack.push(r);
                }
                Instr::Binary(op) => {
                    let b = self.pop();
                    let a = self.pop();
                    self.spend(pc, a.cost() + b.cost())?;
                    let r = ops::binary(*op, &a, &b).map_err(|p| self.located(pc, p))?;
                    self.stack.push(r);
                }
                Instr::Call(f, n) => {
                    let split = self.stack.len().saturating_sub(*n as usize);
                    let args: Vec<Value> = self.stack.split_off(split);
                    let r = ops::builtin(*f, &args).map_err(|p| self.located(pc, p))?;
                    self.stack.push(r);
                }
                Instr::CallRhai(name, n) => {
                    let split = self.stack.len().saturating_sub(*n as usize);
                    let args: Vec<Value> = self.stack.split_off(split);
                    let v = self.with_script(pc, |s, st| s.call(name, args, pc, st))?;
                    self.stack.push(v);
                }
                Instr::Rhai(idx) => {
                    let idx = *idx;
                    self.with_script(pc, |s, st| s.run_block(idx, pc, st))?;
                }
                Instr::Field(f) => {
                    let v = self.pop();
                    let r = ops::field(&v, f).map_err(|p| self.located(pc, p))?;
                    self.stack.push(r);
                }
                Instr::Index => {
                    let i = self.pop();
                    let v = self.pop();
                    let r = ops::index(&v, &i).map_err(|p| self.located(pc, p))?;
                    self.stack.push(r);
                }
                Instr::MakeList(n) => {
                    let split = self.stack.len().saturating_sub(*n as usize);
                    let items = self.stack.split_off(split);
                    let (list, work) = ops::make_list(items).map_err(|p| self.located(pc, p))?;
                    self.spend(pc, work)?;
                    self.stack.push(list);
                }
                Instr::Defined(s) => {
                    let d = !matches!(self.slots[*s as usize], Value::Nil);
                    self.stack.push(Value::Bool(d));
                }
                Instr::Sense(c) => {
                    // The borrow ends with the statement: before motion_err borrows.
                    let s = self.exec.host.borrow_mut().sensors();
                    let s = s.map_err(|e| self.motion_err(pc, e))?;
                    self.stack.push(Value::Bool(c.holds(&s)));
                }
                Instr::Pose => {
                    let host = self.exec.host.borrow();
                    let v = self.pose_memo.value(host.arm(), host.counters());
                    drop(host);
                    self.stack.push(v);
                }
                Instr::MakePoint(names) => {
                    let split = self.stack.len().saturating_sub(names.len());
                    let vals = self.stack.split_off(split);
                    let host = self.exec.host.borrow();
                    let p = crate::compile::instr::make_point(host.arm(), names, &vals);
                    drop(host);
                    let p = p.map_err(|p| self.located(pc, p))?;
                    self.stack.push(p);
                }
                Instr::Jump(t) => next = *t,
                Instr::JumpIfFalse(t) => {
                    let v = self.pop();
                    if !ops::truthy(&v).map_err(|p| self.located(pc, p))? {
                        next = *t;
                    }
                }
                Instr::JumpIfFalseKeep(t) | Instr::JumpIfTrueKeep(t) => {
                    let want = matches!(instr, Instr::JumpIfTrueKeep(_));
                    let v = self.stack.last().cloned().unwrap_or(Value::Nil);
                    if ops::truthy(&v).map_err(|p| self.located(pc, p))? == want {
                        next = *t;
                    } else {
                        self.pop();
                    }
                }
                Instr::ForTest {
                    var,
                    end,
                    step,
                    exit,
                } => {
                    let s = &self.slots;
                    let go =
                        for_continues(&s[*var as usize], &s[*end as usize], &s[*step as usize])
                            .map_err(|p| self.located(pc, p))?;
                    if !go {
                        next = *exit;
                    }
                }
                Instr::ForEach {
                    var,
                    list,
                    index,
                    exit,
                } => {
                    let item = for_item(&self.slots[*list as usize], &self.slots[*index as usize])
                        .map_err(|p| self.located(pc, p))?;
                    match item {
                        Some((v, i)) => {
                            self.put(pc, *var, v)?;
                            self.slots[*index as usize] = i;
                        }
                        None => next = *exit,
                    }
                }
                Instr::Def { end, .. } => next = *end,
                Instr::CallProc(p, n) => {
                    let split = self.stack.len().saturating_sub(*n as usize);
                    let args: Vec<Value> = self.stack.split_off(split);
                    let Some(info) = self.program.procs.get(*p as usize) else {
                        return Err(self.err(
                            pc,
                            Code::UnknownName,
                            "internal: no such procedure",
                            "please report this with the script",
                        ));
                    };
                    if self.frames.len() >= MAX_CALL_DEPTH {
                        return Err(self.located(pc, too_deep(&info.name)));
                    }
                    let saved = info
                        .locals
                        .clone()
                        .map(|s| std::mem::take(&mut self.slots[s as usize]))
                        .collect();
                    let saved_sizes = info
                        .locals
                        .clone()
                        .map(|s| std::mem::take(&mut self.sizes[s as usize]))
                        .collect();
                    self.frames.push(Frame {
                        ret: pc + 1,
                        proc: *p,
                        saved,
                        saved_sizes,
                    });
                    for (s, v) in info.params.iter().zip(args) {
                        self.put(pc, *s, v)?;
                    }
                    next = info.entry;
                }
                Instr::Return => {
                    let v = self.pop();
                    let Some(f) = self.frames.pop() else {
                        return Ok(());
                    };
                    if let Some(info) = self.program.procs.get(f.proc as usize) {
                        for ((s, old), n) in info.locals.clone().zip(f.saved).zip(f.saved_sizes) {
                            self.live -= self.sizes[s as usize];
                            self.sizes[s as usize] = n;
                            self.slots[s as usize] = old;
                        }
                    }
                    self.stack.push(v);
                    next = f.ret;
                }
                Instr::Print(n) => {
                    let split = self.stack.len().saturating_sub(*n as usize);
                    let items = self.stack.split_off(split);
                    self.spend(pc, items.iter().map(Value::cost).sum())?;
                    let line: Vec<String> = items.iter().map(|v| v.to_string()).collect();
                    let written = writeln!(self.exec.out.borrow_mut(), "{}", line.join(" "));
                    written.map_err(|e| {
                        let mut er = self.err(
                            pc,
                            Code::Io,
                            format!("cannot print: {e}"),
                            "standard output could not be written (a full disk or device?)",
                        );
                        er.phase = crate::diag::out::error(&e, "print").phase;
                        er
                    })?;
                }
                Instr::Report(k) => {
                    let v = self.pop();
                    match self.report.iter_mut().find(|(n, _)| n == k) {
                        Some(slot) => slot.1 = v,
                        None => self.report.push((k.clone(), v)),
                    }
                }
                Instr::Act(a) => {
                    if let Some(t) = self.act(pc, a)? {
                        next = t;
                    }
                }
                Instr::Halt => return Ok(()),
                Instr::Fail => {
                    let v = self.pop();
                    return Err(Error::runtime(
                        Code::SearchFailed,
                        v.to_string(),
                        self.program.span(pc),
                    )
                    .help("the script stopped itself here with `fail`: its message says why"));
                }
            }
            pc = next;
        }
    }

    /// Before instruction `pc` with a debugger attached: stop there if it
    /// starts a statement the debugger wants, once the arm stands still.
    fn debug_stop(&mut self, pc: usize) -> Result<(), Error> {
        let depth = self.frames.len();
        let Some((hook, starts)) = &mut self.debug else {
            return Ok(());
        };
        if !starts.get(pc).copied().unwrap_or(false) || !hook.wants(pc, depth) {
            return Ok(());
        }
        // The pose shown must be true: the motions sent ahead end first.
        self.settle()?;
        let _ = self.exec.out.borrow_mut().flush();
        let Some((mut hook, starts)) = self.debug.take() else {
            return Ok(());
        };
        let at = Stop {
            pc,
            program: self.program,
            slots: &self.slots,
            exec: &self.exec,
            calls: self
                .frames
                .iter()
                .map(|f| (f.proc, f.ret.saturating_sub(1)))
                .collect(),
        };
        let r = hook.stopped(&at);
        self.debug = Some((hook, starts));
        r
    }

    fn with_script<T>(
        &mut self,
        pc: usize,
        f: impl FnOnce(&mut dyn ScriptHost, &mut VmState<'_>) -> Result<T, Error>,
    ) -> Result<T, Error> {
        let Some(mut script) = self.script.take() else {
            return Err(self.err(
                pc,
                Code::Rhai,
                "this run has no Rhai engine",
                "run the script with `arm run`, which loads its Rhai code",
            ));
        };
        let mut st = VmState {
            program: self.program,
            slots: &mut self.slots,
            exec: &self.exec,
        };
        let r = f(script.as_mut(), &mut st);
        self.script = Some(script);
        r
    }

    /// A statement of the table; returns a jump target when one is taken.
    fn act(&mut self, pc: usize, a: &Action) -> Result<Option<usize>, Error> {
        let line = self.trace_line.unwrap_or_else(|| self.program.line_of(pc));
        let max = self.exec.budgets.max_commands;
        if self.exec.host.borrow().commands() >= max {
            return Err(self.err(
                pc,
                Code::Budget,
                format!("the run sent {max} step commands without finishing"),
                "an endless loop of motions? each loop should end, e.g. with a `repeat` count",
            ));
        }
        let mut vals = Vec::with_capacity(4);
        for o in a.operands() {
            vals.push(self.arg(pc, &o.arg, o.what)?);
        }
        let op = {
            let h = self.exec.host.borrow();
            a.op(&vals, &h.arm().profile)
        };
        let op = op.map_err(|p| self.located(pc, p))?;
        let done = {
            let mut h = self.exec.host.borrow_mut();
            h.begin_statement(line, pc);
            h.execute(&op)
        };
        let done = done.map_err(|e| self.motion_err(pc, e))?;
        let found = match a {
            Action::Line { guard, .. } => {
                guard.is_none() || matches!(&done, Done::Line(o) if o.found)
            }
            Action::Grip(Grip::Close { .. }) => matches!(done, Done::Grip { fired: true }),
            Action::Sweep { .. } => matches!(&done, Done::Sweep(r) if r.fit.is_some()),
            Action::Home
            | Action::Joints { .. }
            | Action::Move { .. }
            | Action::Turn { .. }
            | Action::Grip(Grip::Open | Grip::Width(_))
            | Action::Range { .. }
            | Action::Speed(_)
            | Action::Temperature(_)
            | Action::Wait(_) => true,
        };
        if let Some(b) = a.bind() {
            let v = match &done {
                Done::Line(o) => Value::from(o),
                Done::Range(r) => Value::from(r),
                Done::Sweep(r) => Value::from(r),
                Done::Moved | Done::Grip { .. } => Value::Nil,
            };
            // A result is small (a sweep's list is bounded by its count).
            let n = size_of(&v);
            self.live = self.live - self.sizes[b as usize] + n;
            self.sizes[b as usize] = n;
            self.slots[b as usize] = v;
        }
        if found {
            return Ok(None);
        }
        match a {
            // The miss runs the `else` block.
            Action::Line {
                guard: Some(_),
                on_miss: Some(t),
                ..
            } => Ok(Some(*t)),
            Action::Line {
                guard: Some(g),
                on_miss: None,
                axis,
                ..
            } => match &done {
                Done::Line(LineOutcome {
                    edge: Some(why),
                    increments,
                    pose,
                    ..
                }) => {
                    let at = match axis {
                        Axis::Horizontal => format!("X={:.2}", pose.x()),
                        Axis::Vertical => format!("Z={:.2}", pose.z()),
                    };
                    let s = if *increments == 1 { "" } else { "s" };
                    Err(self.err(
                        pc,
                        Code::SearchFailed,
                        format!(
                            "`{g}` never held: the search reached {} at {at} after {increments} increment{s}",
                            edge_words(why)
                        ),
                        &format!(
                            "add `else {{ … }}` to handle a miss, or search along another line; the next increment would fail: {why}"
                        ),
                    ))
                }
                _ => Err(self.err(
                    pc,
                    Code::SearchFailed,
                    format!("`{g}` never held within the move's bound"),
                    "add `else { … }` to handle a miss, or search further with a larger bound",
                )),
            },
            Action::Grip(Grip::Close { until, .. }) => {
                let g = self.exec.host.borrow().pose().grip_mm;
                Err(self.err(
                    pc,
                    Code::SearchFailed,
                    format!("the gripper closed to {g:.1} mm and `{until}` never held"),
                    "nothing closed the switches: check that the beam is blocked (`if light { … }`) before closing",
                ))
            }
            Action::Sweep { .. } => {
                let (from, to) = (vals[0], vals[1]);
                let help = {
                    let g = self.exec.host.borrow().arm().profile.geometry.clone();
                    format!(
                        "nothing stood {:.0}…{:.0} mm from the sensor in that arc: sweep a wider one (`from=`, `to=`)",
                        g.sonar_min_mm, g.sonar_max_mm
                    )
                };
                Err(self.err(
                    pc,
                    Code::SearchFailed,
                    format!("no echo between {from}° and {to}°"),
                    &help,
                ))
            }
            // These always find what they look for.
            Action::Home
            | Action::Joints { .. }
            | Action::Move { .. }
            | Action::Line { guard: None, .. }
            | Action::Turn { .. }
            | Action::Grip(Grip::Open | Grip::Width(_))
            | Action::Range { .. }
            | Action::Speed(_)
            | Action::Temperature(_)
            | Action::Wait(_) => Ok(None),
        }
    }
}
