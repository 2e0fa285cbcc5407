//! The instruction set and the compiled [`Program`]. Expressions run on a
//! value stack; motion instructions carry their operands as [`Arg`]s (a
//! constant or a variable slot) so the disassembly reads like the source.
//! Source spans sit beside the code in `Program::spans`, not in the hot path.

use crate::kinematics::line::Axis;
use crate::source::Span;
use crate::machine::Cond;
use crate::value::{BinOp, Builtin, fmt_num};
use crate::value::Value;


/// A variable slot.
pub type Slot = u16;

/// An operand of a motion instruction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Arg {
    Const(f64),
    Var(Slot),
}

/// A travel bound of a straight move.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Bound {
    /// This many increments.
    Count(Arg),
    /// At most this far, mm.
    Max(Arg),
    /// Until the moving coordinate reaches this value.
    To(Arg),
}

/// What `grip` does.
#[derive(Debug, Clone, PartialEq)]
pub enum GripOp {
    /// Open fully.
    Open,
    /// Close until the condition holds, at most `max` steps.
    Close { until: Cond, max: Option<Arg> },
    /// Set the opening, mm.
    Width(Arg),
}

/// One instruction. Jump targets are instruction indices.
#[derive(Debug, Clone, PartialEq)]
pub enum Instr {
    // --- expressions and variables ---
    /// Push a constant.
    Push(Value),
    /// Push a variable's value.
    Load(Slot),
    /// Pop into a variable.
    Store(Slot),
    /// Discard the top of the stack.
    Pop,
    /// Negate or logically invert the top of the stack.
    Neg,
    Not,
    /// Pop b, pop a, push a op b (`and`/`or` are compiled to jumps instead).
    Binary(BinOp),
    /// Pop `argc` arguments, push the built-in's result.
    Call(Builtin, u8),
    /// Pop `argc` arguments, call a Rhai function, push its result.
    CallRhai(String, u8),
    /// Pop a map, push its field.
    Field(String),
    /// Pop an index, pop a list (or map), push the element.
    Index,
    /// Pop `n` values, push them as a list.
    MakeList(u16),
    /// Push whether a variable has a value (`defined(name)`).
    Defined(Slot),
    /// Read the sensors and push whether the condition holds.
    Sense(Cond),
    /// Push the pose as a map.
    Pose,
    // --- control flow ---
    Jump(usize),
    /// Pop; jump if false.
    JumpIfFalse(usize),
    /// Jump if the top is false, else pop it (for `and`).
    JumpIfFalseKeep(usize),
    /// Jump if the top is true, else pop it (for `or`).
    JumpIfTrueKeep(usize),
    // --- output ---
    /// Pop `n` values and print them, separated by spaces.
    Print(u8),
    /// Pop a value and record it in the report under this key.
    Report(String),
    // --- motion and machine ---
    /// Point-to-point to the home pose.
    Home,
    /// Point-to-point to joint angles; `None` keeps the joint.
    Joints {
        waist: Option<Arg>,
        shoulder: Option<Arg>,
        elbow: Option<Arg>,
    },
    /// Point-to-point to a wrist position.
    Move {
        x: Arg,
        z: Arg,
        waist: Option<Arg>,
    },
    /// A straight-line move. `at` is the held coordinate (`None`: the current
    /// one); `d` the signed increment. With a guard, a bound that runs out jumps
    /// to `on_miss` (the `else` block), or is a runtime error if there is none.
    Line {
        axis: Axis,
        at: Option<Arg>,
        d: Arg,
        bound: Bound,
        guard: Option<Cond>,
        on_miss: Option<usize>,
        bind: Option<Slot>,
    },
    /// Turn the waist to an angle (`relative`: by an amount).
    Turn {
        angle: Arg,
        relative: bool,
    },
    /// The gripper.
    Grip(GripOp),
    /// Sweep the waist, ranging at each step; bind the result.
    Sweep {
        from: Arg,
        to: Arg,
        step: Arg,
        bind: Option<Slot>,
    },
    /// One ultrasonic reading; bind the result.
    Range {
        bind: Option<Slot>,
    },
    /// Set the speed setting.
    Speed(Arg),
    /// Set the assumed air temperature.
    Temperature(Arg),
    /// Run an inline Rhai block (index into `Program::rhai`).
    Rhai(usize),
    /// Pop a message and stop the run with it as a runtime error.
    Fail,
    /// End of program.
    Halt,
}

impl Instr {
    /// Instructions that act on the machine (their errors quote the statement).
    pub fn is_motion(&self) -> bool {
        matches!(
            self,
            Instr::Home
                | Instr::Joints { .. }
                | Instr::Move { .. }
                | Instr::Line { .. }
                | Instr::Turn { .. }
                | Instr::Grip(_)
                | Instr::Sweep { .. }
                | Instr::Range { .. }
                | Instr::Speed(_)
                | Instr::Temperature(_)
        )
    }
}

/// An inline Rhai block or a `use`d file, kept for the script engine.
#[derive(Debug, Clone, PartialEq)]
pub struct RhaiChunk {
    /// The code.
    pub code: String,
    /// Where it starts in its file.
    pub offset: usize,
    /// `None`: the script itself; `Some`: a used file (path, text).
    pub file: Option<(String, String)>,
    /// A library (`use`) defines functions only; a block runs.
    pub library: bool,
    /// The `.arm` variables a block sees and may set (those it names).
    pub vars: Vec<Slot>,
}

/// A script parameter that `--set` may give.
#[derive(Debug, Clone, PartialEq)]
pub struct ParamInfo {
    pub name: String,
    pub slot: Slot,
    pub span: Span,
    /// Written with `= default`; otherwise `--set` must give it.
    pub has_default: bool,
}

/// A compiled, checked program.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Program {
    pub code: Vec<Instr>,
    /// The source span of the statement each instruction came from.
    pub spans: Vec<Span>,
    /// Variable names by slot.
    pub slots: Vec<String>,
    pub params: Vec<ParamInfo>,
    pub rhai: Vec<RhaiChunk>,
    /// The script's source, for line numbers and messages.
    pub source: String,
}

impl Program {
    /// 1-based source line of an instruction.
    pub fn line_of(&self, pc: usize) -> usize {
        self.spans
            .get(pc)
            .map_or(0, |s| crate::source::line_col(&self.source, s.start).0)
    }

    /// The source text of the statement an instruction came from (first line).
    pub fn statement_text(&self, pc: usize) -> &str {
        let Some(s) = self.spans.get(pc) else {
            return "";
        };
        let t = self.source.get(s.start..s.end).unwrap_or("");
        t.lines().next().unwrap_or("").trim()
    }

    fn arg(&self, a: &Arg) -> String {
        match a {
            Arg::Const(v) => fmt_num(*v),
            Arg::Var(s) => self.slot_name(*s),
        }
    }

    fn slot_name(&self, s: Slot) -> String {
        self.slots
            .get(s as usize)
            .cloned()
            .unwrap_or_else(|| format!("${s}"))
    }

    fn opt(&self, key: &str, a: &Option<Arg>) -> String {
        a.as_ref()
            .map(|a| format!(" {key}={}", self.arg(a)))
            .unwrap_or_default()
    }

    /// One instruction as text.
    pub fn show(&self, i: &Instr) -> String {
        match i {
            Instr::Push(v) => format!("PUSH {}", v.repr()),
            Instr::Load(s) => format!("LOAD {}", self.slot_name(*s)),
            Instr::Store(s) => format!("STORE {}", self.slot_name(*s)),
            Instr::Pop => "POP".into(),
            Instr::Neg => "NEG".into(),
            Instr::Not => "NOT".into(),
            Instr::Binary(op) => format!("BINARY {}", op.symbol()),
            Instr::Call(b, n) => format!("CALL {}/{n}", b.name()),
            Instr::CallRhai(f, n) => format!("CALL_RHAI {f}/{n}"),
            Instr::Field(f) => format!("FIELD {f}"),
            Instr::Index => "INDEX".into(),
            Instr::MakeList(n) => format!("LIST {n}"),
            Instr::Defined(s) => format!("DEFINED {}", self.slot_name(*s)),
            Instr::Sense(c) => format!("SENSE {c}"),
            Instr::Pose => "POSE".into(),
            Instr::Jump(t) => format!("JUMP {t:04}"),
            Instr::JumpIfFalse(t) => format!("JUMP_IF_FALSE {t:04}"),
            Instr::JumpIfFalseKeep(t) => format!("JUMP_IF_FALSE_KEEP {t:04}"),
            Instr::JumpIfTrueKeep(t) => format!("JUMP_IF_TRUE_KEEP {t:04}"),
            Instr::Print(n) => format!("PRINT {n}"),
            Instr::Report(k) => format!("REPORT {k}"),
            Instr::Home => "HOME".into(),
            Instr::Joints {
                waist,
                shoulder,
                elbow,
            } => format!(
                "JOINTS{}{}{}",
                self.opt("waist", waist),
                self.opt("shoulder", shoulder),
                self.opt("elbow", elbow)
            ),
            Instr::Move { x, z, waist } => format!(
                "MOVE x={} z={}{}",
                self.arg(x),
                self.arg(z),
                self.opt("waist", waist)
            ),
            Instr::Line {
                axis,
                at,
                d,
                bound,
                guard,
                on_miss,
                bind,
            } => {
                let (name, at_key, d_key) = match axis {
                    Axis::Horizontal => ("HLINE", "z", "dx"),
                    Axis::Vertical => ("VLINE", "x", "dz"),
                };
                let b = match bound {
                    Bound::Count(a) => format!("count={}", self.arg(a)),
                    Bound::Max(a) => format!("max={}", self.arg(a)),
                    Bound::To(a) => format!("to={}", self.arg(a)),
                };
                let mut s = format!("{name}{} {d_key}={} {b}", self.opt(at_key, at), self.arg(d));
                if let Some(g) = guard {
                    s.push_str(&format!(" until {g}"));
                }
                if let Some(t) = on_miss {
                    s.push_str(&format!(" else {t:04}"));
                }
                if let Some(b) = bind {
                    s.push_str(&format!(" -> {}", self.slot_name(*b)));
                }
                s
            }
            Instr::Turn { angle, relative } => {
                format!(
                    "TURN {}={}",
                    if *relative { "by" } else { "to" },
                    self.arg(angle)
                )
            }
            Instr::Grip(GripOp::Open) => "GRIP open".into(),
            Instr::Grip(GripOp::Close { until, max }) => {
                format!("GRIP until {until}{}", self.opt("max", max))
            }
            Instr::Grip(GripOp::Width(a)) => format!("GRIP width={}", self.arg(a)),
            Instr::Sweep {
                from,
                to,
                step,
                bind,
            } => format!(
                "SWEEP from={} to={} step={}{}",
                self.arg(from),
                self.arg(to),
                self.arg(step),
                bind.map(|b| format!(" -> {}", self.slot_name(b)))
                    .unwrap_or_default()
            ),
            Instr::Range { bind } => format!(
                "RANGE{}",
                bind.map(|b| format!(" -> {}", self.slot_name(b)))
                    .unwrap_or_default()
            ),
            Instr::Speed(a) => format!("SPEED {}", self.arg(a)),
            Instr::Temperature(a) => format!("TEMPERATURE {}", self.arg(a)),
            Instr::Rhai(i) => format!("RHAI #{i}"),
            Instr::Fail => "FAIL".into(),
            Instr::Halt => "HALT".into(),
        }
    }

    /// The disassembly: one instruction per line with its source line.
    pub fn disassemble(&self) -> String {
        let mut out = String::new();
        for (pc, i) in self.code.iter().enumerate() {
            out.push_str(&format!(
                "{pc:04}  line {:<4} {}\n",
                self.line_of(pc),
                self.show(i)
            ));
        }
        out
    }
}

