//! The VM: runs a checked [`Program`] instruction by instruction over a value
//! stack and variable slots, sending motion through the [`Host`]. Runtime
//! errors carry the statement's span and say where the arm stopped.

pub mod host;

use crate::compile::instr::{Arg, Bound, GripOp, Instr, Program};
use crate::diag::{Code, Error, Phase};
use crate::kinematics::JointTarget;
use crate::kinematics::line::{Axis, Extent, LineSpec};
use crate::value::BinOp;
use host::{Host, MotionError};
use std::cell::RefCell;
use std::io::Write;
use std::rc::Rc;
use std::sync::atomic::Ordering;
use crate::value::{Builtin, Value};

/// Most values on the stack at once (expressions are shallow; this is a guard).
const MAX_STACK: usize = 4096;

/// Limits of one run.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Instructions executed before the run stops with an error.
    pub max_instructions: u64,
    /// Step commands sent before the run stops with an error.
    pub max_commands: u64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_instructions: 200_000_000,
            max_commands: 10_000_000,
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

/// Where `print` writes; shared with Rhai and the statements it issues.
pub type Output = Rc<RefCell<Box<dyn Write>>>;

/// What a script host may touch while Rhai runs.
pub struct VmState<'a> {
    pub program: &'a Program,
    pub slots: &'a mut Vec<Value>,
    pub host: &'a Rc<RefCell<Host>>,
    pub out: &'a Output,
    pub limits: Limits,
}

/// The result of a finished run.
#[derive(Debug, Clone, Default)]
pub struct Outcome {
    /// `report` values in the order first reported.
    pub report: Vec<(String, Value)>,
}

pub struct Vm<'p> {
    program: &'p Program,
    pub host: Rc<RefCell<Host>>,
    slots: Vec<Value>,
    stack: Vec<Value>,
    report: Vec<(String, Value)>,
    out: Output,
    pub limits: Limits,
    script: Option<Box<dyn ScriptHost>>,
    executed: u64,
    /// The source line the trace shows for this VM's motion, when it is not
    /// the program's own (statements issued from Rhai show the `.arm` line).
    pub trace_line: Option<usize>,
}

impl<'p> Vm<'p> {
    pub fn new(program: &'p Program, host: Host) -> Vm<'p> {
        let out: Box<dyn Write> = Box::new(std::io::stdout());
        Vm::with_shared(
            program,
            Rc::new(RefCell::new(host)),
            Rc::new(RefCell::new(out)),
        )
    }

    /// A VM over a host and an output that another VM also uses (statements
    /// issued from Rhai run on the script's own host).
    pub fn with_shared(program: &'p Program, host: Rc<RefCell<Host>>, out: Output) -> Vm<'p> {
        Vm {
            program,
            host,
            slots: vec![Value::Nil; program.slots.len()],
            stack: Vec::with_capacity(64),
            report: vec![],
            out,
            limits: Limits::default(),
            script: None,
            executed: 0,
            trace_line: None,
        }
    }

    /// Where `print` writes.
    pub fn set_output(&mut self, out: Box<dyn Write>) {
        self.out = Rc::new(RefCell::new(out));
    }

    pub fn set_script_host(&mut self, s: Box<dyn ScriptHost>) {
        self.script = Some(s);
    }

    /// Give a `param` its value from outside (`--set`).
    pub fn set_param(&mut self, name: &str, v: Value) -> Result<(), String> {
        match self.program.params.iter().find(|p| p.name == name) {
            Some(p) => {
                self.slots[p.slot as usize] = v;
                Ok(())
            }
            None => {
                let known: Vec<&str> = self
                    .program
                    .params
                    .iter()
                    .map(|p| p.name.as_str())
                    .collect();
                Err(if known.is_empty() {
                    format!("--set {name}: the script declares no `param`s")
                } else {
                    format!(
                        "--set {name}: the script has no `param {name}` (it has: {})",
                        known.join(", ")
                    )
                })
            }
        }
    }

    /// Current value of a variable (REPL, tests).
    pub fn var(&self, name: &str) -> Option<&Value> {
        let i = self.program.slots.iter().position(|s| s == name)?;
        self.slots.get(i)
    }

    /// Give a variable a value; false if the program has no such variable.
    pub fn set_var(&mut self, name: &str, v: Value) -> bool {
        match self.program.slots.iter().position(|s| s == name) {
            Some(i) => {
                self.slots[i] = v;
                true
            }
            None => false,
        }
    }

    /// Seed variables (REPL sessions carry values across statements).
    pub fn set_slots(&mut self, values: Vec<Value>) {
        for (i, v) in values.into_iter().enumerate() {
            if i < self.slots.len() {
                self.slots[i] = v;
            }
        }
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
        if let Err(mut e) = self.run_from(0) {
            // The arm stays where it stopped; tell the machine to halt.
            let mut host = self.host.borrow_mut();
            let _ = host.machine.stop();
            if e.note.is_none() && e.phase != Phase::Script {
                // Read the sensors again only while the machine still answers.
                let answers = e.phase == Phase::Runtime
                    && !matches!(
                        e.code,
                        Code::Io | Code::Machine | Code::Sensor | Code::Cancelled
                    );
                e.note = Some(host.state_note(answers));
            }
            return Err(e);
        }
        let _ = self.out.borrow_mut().flush();
        Ok(Outcome {
            report: std::mem::take(&mut self.report),
        })
    }

    fn err(&self, pc: usize, code: Code, msg: impl std::fmt::Display) -> Error {
        // Motion statements are quoted; an expression's caret already shows it.
        let quote = self.program.code.get(pc).is_some_and(Instr::is_motion);
        let msg = if quote {
            format!("`{}`: {msg}", self.program.statement_text(pc))
        } else {
            msg.to_string()
        };
        Error::runtime(
            code,
            msg,
            self.program.spans.get(pc).copied().unwrap_or_default(),
        )
    }

    fn motion_err(&self, pc: usize, e: MotionError) -> Error {
        match e {
            MotionError::Kin(k) => {
                crate::compile::check::kin_error(self.program, pc, &k, Phase::Runtime)
            }
            MotionError::Machine(m) => {
                use crate::machine::MachineError as M;
                let (code, phase, help) = match &m {
                    M::Collision { .. } => (
                        Code::Collision,
                        Phase::Runtime,
                        "plan a path that keeps clear of it: lift the hand first (`vmove up`), or approach from another side",
                    ),
                    M::Sensor(_) => (
                        Code::Sensor,
                        Phase::Runtime,
                        "check the sensors, their cables and the board's inputs (docs/firmware.md)",
                    ),
                    M::Io(_) => (
                        Code::Io,
                        Phase::Io,
                        "check the cable and the board; the step journal keeps the arm's position (`arm where`)",
                    ),
                    _ => (
                        Code::Machine,
                        Phase::Runtime,
                        "the board refused or failed the command: docs/protocol.md lists its errors",
                    ),
                };
                let mut e = self.err(pc, code, m).help(help);
                e.phase = phase;
                e
            }
            MotionError::Cancelled => self.cancelled(pc),
        }
    }

    fn cancelled(&self, pc: usize) -> Error {
        self.err(pc, Code::Cancelled, "the run was cancelled")
            .help("it was stopped by Ctrl-C or `--timeout`: give a longer `--timeout SECS` if it needs more time")
    }

    /// Run a host operation; its error is located at `pc`. (The host's
    /// borrow ends before the error is built: the error reads the pose.)
    fn on_host<T>(
        &self,
        pc: usize,
        f: impl FnOnce(&mut Host) -> Result<T, MotionError>,
    ) -> Result<T, Error> {
        let r = f(&mut self.host.borrow_mut());
        r.map_err(|e| self.motion_err(pc, e))
    }

    fn pop(&mut self) -> Value {
        self.stack.pop().unwrap_or(Value::Nil)
    }

    fn num(&self, pc: usize, v: &Value, what: &str) -> Result<f64, Error> {
        match v {
            Value::Num(n) if n.is_finite() => Ok(*n),
            Value::Num(n) => Err(self
                .err(
                    pc,
                    Code::Type,
                    format!("{what} is {n}, not a finite number"),
                )
                .help("check the arithmetic that computed it")),
            Value::Nil => Err(self
                .err(pc, Code::Type, format!("{what} has no value"))
                .help(
                    "give a `param` without a default a value with `--set name=value`; \
                     a `range` with no echo has no `distance`: test `r.found` first",
                )),
            Value::Str(_) => Err(self
                .err(
                    pc,
                    Code::Type,
                    format!("{what} must be a number, not a string ({v})"),
                )
                .help("write numbers without quotes: `5`, not `\"5\"`")),
            other => Err(self
                .err(
                    pc,
                    Code::Type,
                    format!(
                        "{what} must be a number, not {} ({other})",
                        other.type_name()
                    ),
                )
                .help("use a number here (a map's number is a field, e.g. `r.distance`)")),
        }
    }

    fn arg(&self, pc: usize, a: &Arg, what: &str) -> Result<f64, Error> {
        match a {
            Arg::Const(v) => Ok(*v),
            Arg::Var(s) => {
                let name = &self.program.slots[*s as usize];
                let what = if name.starts_with('$') {
                    what.to_string()
                } else {
                    format!("{what} (`{name}`)")
                };
                self.num(pc, &self.slots[*s as usize], &what)
            }
        }
    }

    fn opt_arg(&self, pc: usize, a: &Option<Arg>, what: &str) -> Result<Option<f64>, Error> {
        a.as_ref().map(|a| self.arg(pc, a, what)).transpose()
    }

    fn truthy(&self, pc: usize, v: &Value) -> Result<bool, Error> {
        match v {
            Value::Bool(b) => Ok(*b),
            other => Err(self
                .err(
                    pc,
                    Code::Type,
                    format!(
                        "a condition must be true or false, not {} ({other})",
                        other.type_name()
                    ),
                )
                .help("compare the value to make a condition, e.g. `if n > 0 { … }`")),
        }
    }

    fn run_from(&mut self, mut pc: usize) -> Result<(), Error> {
        let code = &self.program.code;
        loop {
            let Some(instr) = code.get(pc) else {
                return Ok(());
            };
            self.executed += 1;
            if self.executed & 1023 == 0 {
                if self.host.borrow().cancel.load(Ordering::Relaxed) {
                    return Err(self.cancelled(pc));
                }
                if self.executed > self.limits.max_instructions {
                    return Err(self
                        .err(
                            pc,
                            Code::Budget,
                            format!(
                                "the script ran {} instructions without finishing",
                                self.limits.max_instructions
                            ),
                        )
                        .help("an endless loop? raise the budget with --max-instructions"));
                }
            }
            if self.stack.len() > MAX_STACK {
                return Err(self
                    .err(pc, Code::Budget, "the expression stack overflowed")
                    .help("split the expression with `let` into smaller parts"));
            }
            let mut next = pc + 1;
            match instr {
                Instr::Push(v) => self.stack.push(v.clone()),
                Instr::Load(s) => self.stack.push(self.slots[*s as usize].clone()),
                Instr::Store(s) => {
                    let v = self.pop();
                    self.slots[*s as usize] = v;
                }
                Instr::Pop => {
                    self.pop();
                }
                Instr::Neg => {
                    let v = self.pop();
                    let n = self.num(pc, &v, "the operand of `-`")?;
                    self.stack.push(Value::Num(-n));
                }
                Instr::Not => {
                    let v = self.pop();
                    let b = self.truthy(pc, &v)?;
                    self.stack.push(Value::Bool(!b));
                }
                Instr::Binary(op) => {
                    let b = self.pop();
                    let a = self.pop();
                    let v = self.binary(pc, *op, a, b)?;
                    self.stack.push(v);
                }
                Instr::Call(f, n) => {
                    let at = self.stack.len().saturating_sub(*n as usize);
                    let args: Vec<Value> = self.stack.split_off(at);
                    let v = self.builtin(pc, *f, &args)?;
                    self.stack.push(v);
                }
                Instr::CallRhai(name, n) => {
                    let at = self.stack.len().saturating_sub(*n as usize);
                    let args: Vec<Value> = self.stack.split_off(at);
                    let v = self.with_script(pc, |s, st| s.call(name, args, pc, st))?;
                    self.stack.push(v);
                }
                Instr::Rhai(idx) => {
                    let idx = *idx;
                    self.with_script(pc, |s, st| s.run_block(idx, pc, st))?;
                }
                Instr::Field(f) => {
                    let v = self.pop();
                    let r = match &v {
                        Value::Map(m) => m.get(f).cloned().ok_or_else(|| {
                            let keys: Vec<&str> = m.keys().map(String::as_str).collect();
                            let mut e =
                                self.err(pc, Code::Type, format!("the map has no field `{f}`"));
                            e = match crate::diag::did_you_mean(
                                f,
                                keys.iter().copied(),
                            ) {
                                Some(k) => e.help(format!("did you mean `{k}`?")),
                                None => e.help(format!("its fields are: {}", keys.join(", "))),
                            };
                            e
                        })?,
                        other => {
                            return Err(self
                                .err(
                                    pc,
                                    Code::Type,
                                    format!("`.{f}` needs a map, not {}", other.type_name()),
                                )
                                .help("fields belong to maps: `pose`, and results bound with `-> name`"));
                        }
                    };
                    self.stack.push(r);
                }
                Instr::Index => {
                    let i = self.pop();
                    let v = self.pop();
                    let r = match (&v, &i) {
                        (Value::List(l), Value::Num(n)) => {
                            if n.fract() != 0.0 || *n < 0.0 || *n as usize >= l.len() {
                                let help = match l.len() {
                                    0 => "the list is empty: test `len(xs) > 0` first".to_string(),
                                    n => format!(
                                        "a list of {n} is indexed 0…{}: the first is `[0]`, the last `[len(xs) - 1]`",
                                        n - 1
                                    ),
                                };
                                return Err(self
                                    .err(
                                        pc,
                                        Code::Type,
                                        format!(
                                            "index {i} is outside the list (length {})",
                                            l.len()
                                        ),
                                    )
                                    .help(help));
                            }
                            l[*n as usize].clone()
                        }
                        (Value::Map(m), Value::Str(k)) => {
                            m.get(&**k).cloned().unwrap_or(Value::Nil)
                        }
                        _ => {
                            return Err(self
                                .err(
                                    pc,
                                    Code::Type,
                                    format!(
                                        "cannot index {} with {}",
                                        v.type_name(),
                                        i.type_name()
                                    ),
                                )
                                .help("index a list with a whole number (`xs[0]`), a map with a string (`m[\"x\"]`)"));
                        }
                    };
                    self.stack.push(r);
                }
                Instr::MakeList(n) => {
                    let at = self.stack.len().saturating_sub(*n as usize);
                    let items = self.stack.split_off(at);
                    self.stack.push(Value::list(items));
                }
                Instr::Defined(s) => {
                    let d = !matches!(self.slots[*s as usize], Value::Nil);
                    self.stack.push(Value::Bool(d));
                }
                Instr::Sense(c) => {
                    // The borrow ends with the statement: before motion_err borrows.
                    let s = self.host.borrow_mut().sensors();
                    let s = s.map_err(|e| self.motion_err(pc, e))?;
                    self.stack.push(Value::Bool(c.holds(&s)));
                }
                Instr::Pose => {
                    let v = self.host.borrow().pose_value();
                    self.stack.push(v);
                }
                Instr::Jump(t) => next = *t,
                Instr::JumpIfFalse(t) => {
                    let v = self.pop();
                    if !self.truthy(pc, &v)? {
                        next = *t;
                    }
                }
                Instr::JumpIfFalseKeep(t) | Instr::JumpIfTrueKeep(t) => {
                    let want = matches!(instr, Instr::JumpIfTrueKeep(_));
                    let v = self.stack.last().cloned().unwrap_or(Value::Nil);
                    if self.truthy(pc, &v)? == want {
                        next = *t;
                    } else {
                        self.pop();
                    }
                }
                Instr::Print(n) => {
                    let at = self.stack.len().saturating_sub(*n as usize);
                    let items = self.stack.split_off(at);
                    let line: Vec<String> = items.iter().map(|v| v.to_string()).collect();
                    let written = writeln!(self.out.borrow_mut(), "{}", line.join(" "));
                    written.map_err(|e| {
                        let mut er = self
                            .err(pc, Code::Io, format!("cannot print: {e}"))
                            .help("standard output is closed: run without closing it (`arm run … | head` closes it early)");
                        er.phase = Phase::Io;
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
                Instr::Halt => return Ok(()),
                Instr::Fail => {
                    let v = self.pop();
                    let span = self.program.spans.get(pc).copied().unwrap_or_default();
                    return Err(Error::runtime(Code::SearchFailed, v.to_string(), span)
                        .help("the script stopped itself here with `fail`: its message says why"));
                }
                _ => {
                    if let Some(t) = self.motion(pc, instr)? {
                        next = t;
                    }
                }
            }
            pc = next;
        }
    }

    fn with_script<T>(
        &mut self,
        pc: usize,
        f: impl FnOnce(&mut dyn ScriptHost, &mut VmState<'_>) -> Result<T, Error>,
    ) -> Result<T, Error> {
        let Some(mut script) = self.script.take() else {
            return Err(self
                .err(pc, Code::Rhai, "this run has no Rhai engine")
                .help("run the script with `arm run`, which loads its Rhai code"));
        };
        let mut st = VmState {
            program: self.program,
            slots: &mut self.slots,
            host: &self.host,
            out: &self.out,
            limits: self.limits,
        };
        let r = f(script.as_mut(), &mut st);
        self.script = Some(script);
        r
    }

    /// Motion instructions; returns a jump target when one is taken.
    fn motion(&mut self, pc: usize, instr: &Instr) -> Result<Option<usize>, Error> {
        let line = self.trace_line.unwrap_or_else(|| self.program.line_of(pc));
        {
            let mut h = self.host.borrow_mut();
            h.line = line;
            if h.commands >= self.limits.max_commands {
                drop(h);
                return Err(self
                    .err(
                        pc,
                        Code::Budget,
                        format!(
                            "the run sent {} step commands without finishing",
                            self.limits.max_commands
                        ),
                    )
                    .help("an endless loop of motions? each loop should end, e.g. with a `repeat` count"));
            }
        }
        let r: Result<Option<usize>, MotionError> = match instr {
            Instr::Home => self.host.borrow_mut().home().map(|_| None),
            Instr::Joints {
                waist,
                shoulder,
                elbow,
            } => {
                let t = JointTarget {
                    waist: self.opt_arg(pc, waist, "waist")?,
                    shoulder: self.opt_arg(pc, shoulder, "shoulder")?,
                    elbow: self.opt_arg(pc, elbow, "elbow")?,
                };
                self.host.borrow_mut().joints(&t).map(|_| None)
            }
            Instr::Move { x, z, waist } => {
                let (x, z) = (self.arg(pc, x, "x")?, self.arg(pc, z, "z")?);
                let w = self.opt_arg(pc, waist, "waist")?;
                self.host.borrow_mut().move_to(x, z, w).map(|_| None)
            }
            Instr::Line {
                axis,
                at,
                d,
                bound,
                guard,
                on_miss,
                bind,
            } => return self.line(pc, *axis, at, d, bound, guard.as_ref(), *on_miss, *bind),
            Instr::Turn { angle, relative } => {
                let a = self.arg(pc, angle, "the angle")?;
                let mut h = self.host.borrow_mut();
                let target = if *relative { h.pose().waist + a } else { a };
                h.turn_to(target).map(|_| None)
            }
            Instr::Grip(op) => match op {
                GripOp::Open => self.host.borrow_mut().grip_open().map(|_| None),
                GripOp::Width(w) => {
                    let w = self.arg(pc, w, "width")?;
                    self.host.borrow_mut().grip_width(w).map(|_| None)
                }
                GripOp::Close { until, max } => {
                    let max = self.opt_arg(pc, max, "max")?;
                    if let Some(m) = max
                        && (m < 0.0 || m.fract() != 0.0)
                    {
                        return Err(self
                            .err(
                                pc,
                                Code::BadParam,
                                format!("max={m} must be a whole number of steps ≥ 0"),
                            )
                            .help("round it: `max=round(n)`"));
                    }
                    let fired = self
                        .host
                        .borrow_mut()
                        .grip_close(until, max.map(|m| m as u64));
                    let fired = fired.map_err(|e| self.motion_err(pc, e))?;
                    if !fired {
                        let g = self.host.borrow().pose().grip_mm;
                        return Err(self
                            .err(
                                pc,
                                Code::SearchFailed,
                                format!("the gripper closed to {g:.1} mm and `{until}` never held"),
                            )
                            .help(
                                "nothing closed the switches: check that the beam is blocked (`if light { … }`) before closing",
                            ));
                    }
                    Ok(None)
                }
            },
            Instr::Sweep {
                from,
                to,
                step,
                bind,
            } => {
                let (f, t, s) = (
                    self.arg(pc, from, "from")?,
                    self.arg(pc, to, "to")?,
                    self.arg(pc, step, "step")?,
                );
                let v = self.sweep(pc, f, t, s)?;
                if let Some(b) = bind {
                    self.slots[*b as usize] = v;
                }
                Ok(None)
            }
            Instr::Range { bind } => {
                let v = self.host.borrow_mut().range();
                let v = v.map_err(|e| self.motion_err(pc, e))?;
                if let Some(b) = bind {
                    self.slots[*b as usize] = v;
                }
                Ok(None)
            }
            Instr::Speed(a) => {
                let v = self.arg(pc, a, "speed")?;
                let r = self.host.borrow().arm.profile.limits.speed;
                if !r.contains(v) || v.fract() != 0.0 {
                    return Err(self
                        .err(
                            pc,
                            Code::Limit,
                            format!("speed {v} is outside {}…{} (whole numbers)", r.0, r.1),
                        )
                        .help(crate::compile::speed_help(r)));
                }
                self.host.borrow_mut().speed = v as u32;
                Ok(None)
            }
            Instr::Temperature(a) => {
                let v = self.arg(pc, a, "temperature")?;
                if !(-40.0..=60.0).contains(&v) {
                    return Err(self
                        .err(pc, Code::BadParam, format!("{v} °C is outside -40…60 °C"))
                        .help(crate::compile::TEMPERATURE_HELP));
                }
                self.host.borrow_mut().temperature_c = v;
                Ok(None)
            }
            _ => Ok(None),
        };
        r.map_err(|e| self.motion_err(pc, e))
    }

    #[allow(clippy::too_many_arguments)]
    fn line(
        &mut self,
        pc: usize,
        axis: Axis,
        at: &Option<Arg>,
        d: &Arg,
        bound: &Bound,
        guard: Option<&crate::machine::Cond>,
        on_miss: Option<usize>,
        bind: Option<u16>,
    ) -> Result<Option<usize>, Error> {
        let horizontal = axis == Axis::Horizontal;
        let (at_key, d_key) = if horizontal { ("z", "dx") } else { ("x", "dz") };
        let at = self.opt_arg(pc, at, at_key)?;
        let d = self.arg(pc, d, d_key)?;
        if d == 0.0 || d.abs() > crate::lang::MAX_INCREMENT_MM {
            return Err(self
                .err(
                    pc,
                    Code::BadParam,
                    format!(
                        "{d_key}={d} must be non-zero and at most {} mm",
                        crate::lang::MAX_INCREMENT_MM
                    ),
                )
                .help(format!(
                    "take increments of a few mm (the paper's are {d_key}=5) and more of them"
                )));
        }
        let pose = self.host.borrow().pose();
        let at = at.unwrap_or(if horizontal { pose.z } else { pose.x });
        let extent = match bound {
            Bound::Count(a) => {
                let n = self.arg(pc, a, "count")?;
                if n < 0.0 || n.fract() != 0.0 || n > crate::lang::MAX_COUNT {
                    return Err(self
                        .err(
                            pc,
                            Code::BadParam,
                            format!(
                                "count={n} must be a whole number 0…{}",
                                crate::lang::MAX_COUNT
                            ),
                        )
                        .help("round a computed count (`count=round(n)`), or bound the move by travel with `max=`"));
                }
                Extent::Count(n as u64)
            }
            Bound::Max(a) => {
                let m = self.arg(pc, a, "max")?;
                if m < 0.0 {
                    return Err(self
                        .err(pc, Code::BadParam, format!("max={m} must not be negative"))
                        .help("`max=` is a distance to travel; the sign of the increment gives the direction"));
                }
                self.host.borrow().max_extent(horizontal, d, m)
            }
            Bound::To(a) => Extent::To(self.arg(pc, a, "to")?),
        };
        let spec = LineSpec {
            axis,
            at,
            d,
            extent,
        };
        let outcome = self.host.borrow_mut().line(spec, guard);
        let outcome = outcome.map_err(|e| self.motion_err(pc, e))?;
        if let Some(b) = bind {
            let p = self.host.borrow().pose_value();
            let mut m = match p {
                Value::Map(m) => (*m).clone(),
                _ => Default::default(),
            };
            m.insert("found".into(), Value::Bool(outcome.found));
            m.insert("increments".into(), Value::Num(outcome.increments as f64));
            self.slots[b as usize] = Value::Map(Rc::new(m));
        }
        match guard {
            Some(g) if !outcome.found => match on_miss {
                Some(t) => Ok(Some(t)),
                None => Err(self
                    .err(
                        pc,
                        Code::SearchFailed,
                        format!("`{g}` never held within the move's bound"),
                    )
                    .help(
                        "add `else { … }` to handle a miss, or search further with a larger bound",
                    )),
            },
            _ => Ok(None),
        }
    }

    /// Sweep the waist, ranging at each angle, and analyse the profile.
    fn sweep(&mut self, pc: usize, from: f64, to: f64, step: f64) -> Result<Value, Error> {
        if step.is_nan() || step <= 0.0 || !step.is_finite() {
            return Err(self
                .err(pc, Code::BadParam, format!("step={step} must be positive"))
                .help("give the angle between readings, e.g. `step=5`"));
        }
        let n = crate::compile::check::sweep_count(from, to, step);
        if n > 100_000 {
            return Err(self
                .err(
                    pc,
                    Code::BadParam,
                    "the sweep would take more than 100000 readings",
                )
                .help("take a larger `step=` or a narrower arc"));
        }
        let dir = if to >= from { 1.0 } else { -1.0 };
        let mut readings = Vec::with_capacity(n + 1);
        for i in 0..=n {
            let a = from + dir * step * i as f64;
            self.on_host(pc, |h| h.turn_to(a))?;
            readings.push(self.on_host(pc, |h| h.range())?);
        }
        let model = self.host.borrow().sonar_model();
        let v = crate::vm::sweep::analyse_with(readings, &model);
        self.host.borrow_mut().trace.sweep(&v);
        if matches!(&v, Value::Map(m) if matches!(m.get("found"), Some(Value::Bool(false)))) {
            return Err(self
                .err(
                    pc,
                    Code::SearchFailed,
                    format!("no echo between {from}° and {to}°"),
                )
                .help(self.no_echo_help()));
        }
        Ok(v)
    }

    fn no_echo_help(&self) -> String {
        let g = &self.host.borrow().arm.profile.geometry;
        format!(
            "nothing stood {:.0}…{:.0} mm from the sensor in that arc: sweep a wider one (`from=`, `to=`)",
            g.sonar_min_mm, g.sonar_max_mm
        )
    }

    fn binary(&self, pc: usize, op: BinOp, a: Value, b: Value) -> Result<Value, Error> {
        use BinOp::*;
        Ok(match op {
            Eq => Value::Bool(a == b),
            Ne => Value::Bool(a != b),
            Add if matches!((&a, &b), (Value::Str(_), _) | (_, Value::Str(_))) => {
                Value::Str(Rc::from(format!("{a}{b}").as_str()))
            }
            _ => {
                let what = format!("the operands of `{}`", op.symbol());
                let x = self.num(pc, &a, &what)?;
                let y = self.num(pc, &b, &what)?;
                let r = match op {
                    Add => x + y,
                    Sub => x - y,
                    Mul => x * y,
                    Div | Rem if y == 0.0 => {
                        return Err(self
                            .err(pc, Code::Type, "division by zero")
                            .help("test the divisor first, e.g. `if a != 0 { … }`"));
                    }
                    Div => x / y,
                    Rem => x % y,
                    Lt => return Ok(Value::Bool(x < y)),
                    Le => return Ok(Value::Bool(x <= y)),
                    Gt => return Ok(Value::Bool(x > y)),
                    Ge => return Ok(Value::Bool(x >= y)),
                    _ => unreachable!("handled above"), // ok: Eq/Ne/And/Or never reach here
                };
                if !r.is_finite() {
                    return Err(self
                        .err(
                            pc,
                            Code::Type,
                            format!(
                                "{} {} {} overflows",
                                Value::Num(x),
                                op.symbol(),
                                Value::Num(y)
                            ),
                        )
                        .help("numbers stop at about ±1.8e308: look for a value that grows without end"));
                }
                Value::Num(r)
            }
        })
    }

    fn builtin(&self, pc: usize, f: Builtin, args: &[Value]) -> Result<Value, Error> {
        let name = f.name();
        if f == Builtin::Len {
            return Ok(Value::Num(match &args[0] {
                Value::List(l) => l.len() as f64,
                Value::Map(m) => m.len() as f64,
                Value::Str(s) => s.chars().count() as f64,
                other => {
                    return Err(self
                        .err(
                            pc,
                            Code::Type,
                            format!(
                                "len() needs a list, map or string, not {}",
                                other.type_name()
                            ),
                        )
                        .help("`len` counts the items of a list or map, or the characters of a string"));
                }
            }));
        }
        let mut xs = Vec::with_capacity(args.len());
        for (i, a) in args.iter().enumerate() {
            xs.push(self.num(pc, a, &format!("argument {} of {name}()", i + 1))?);
        }
        let x = xs[0];
        let domain = |ok: bool| -> Result<(), Error> {
            if ok {
                Ok(())
            } else {
                Err(self
                    .err(pc, Code::Type, format!("{name}({x}) is undefined"))
                    .help(match name {
                        "sqrt" => "`sqrt` needs a number ≥ 0",
                        _ => "`asin` and `acos` need a number within -1…1",
                    }))
            }
        };
        let r = match f {
            Builtin::Abs => x.abs(),
            Builtin::Sqrt => {
                domain(x >= 0.0)?;
                x.sqrt()
            }
            Builtin::Sin => x.to_radians().sin(),
            Builtin::Cos => x.to_radians().cos(),
            Builtin::Tan => x.to_radians().tan(),
            Builtin::Asin => {
                domain((-1.0..=1.0).contains(&x))?;
                x.asin().to_degrees()
            }
            Builtin::Acos => {
                domain((-1.0..=1.0).contains(&x))?;
                x.acos().to_degrees()
            }
            Builtin::Atan => x.atan().to_degrees(),
            Builtin::Atan2 => x.atan2(xs[1]).to_degrees(),
            Builtin::Hypot => x.hypot(xs[1]),
            Builtin::Min => xs.iter().copied().fold(f64::INFINITY, f64::min),
            Builtin::Max => xs.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            Builtin::Round => x.round(),
            Builtin::Floor => x.floor(),
            Builtin::Ceil => x.ceil(),
            Builtin::Len => 0.0,
        };
        if !r.is_finite() {
            return Err(self
                .err(pc, Code::Type, format!("{name}() gave {r}"))
                .help("the result is too large for a number: check the argument"));
        }
        Ok(Value::Num(r))
    }
}

pub mod sweep;
