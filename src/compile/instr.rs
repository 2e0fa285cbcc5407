//! The instruction set and the compiled [`Program`]. Expressions run on a
//! value stack; a statement of the table is one [`Action`] whose operands
//! are [`Arg`]s (a constant or a variable slot), so the disassembly reads
//! like the source. [`Action::op`] turns operand values into a motion
//! [`Op`], checked against the table's parameter ranges: the compiler, the
//! check and the VM all go through it. Source spans sit beside the code in
//! `Program::spans`, not in the hot path.

use crate::diag::{Code, Problem};
use crate::kinematics::line::Axis;
use crate::kinematics::{JointTarget, MAX_MOTORS, MotorRoles, Steps};
use crate::lang::{Kind, Positional};
use crate::machine::Cond;
use crate::motion::{self, GripOp, LineBound, Motors, Op};
use crate::profile::Profile;
use crate::source::{LineIndex, Span};
use crate::value::{BinOp, Builtin, Value, fmt_num};

/// A variable slot.
pub type Slot = u32;

/// An operand of a statement.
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
    /// None: a search goes as far as the arm can along the line.
    Edge,
}

/// One joint of a `joints` statement: its name, its index among the arm's
/// joints, its target.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointArg {
    pub name: &'static str,
    pub joint: usize,
    pub arg: Arg,
}

/// What `grip` does.
#[derive(Debug, Clone, PartialEq)]
pub enum Grip {
    /// Open fully.
    Open,
    /// Close until the condition holds, at most `max` steps.
    Close { until: Cond, max: Option<Arg> },
    /// Set the opening, mm.
    Width(Arg),
}

/// A statement of the table that acts on the arm or the host, lowered.
#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    /// Point-to-point to the home pose.
    Home,
    /// Point-to-point to joint angles, the arm's joints by name, in the
    /// order written; the others keep theirs.
    Joints {
        joints: Vec<JointArg>,
    },
    /// Point-to-point to a wrist position (`relative`: `x`, `z` are the
    /// offsets `dx=`, `dz=` from where the wrist is); the hand's pitch and
    /// roll kept unless given.
    Move {
        x: Arg,
        z: Arg,
        waist: Option<Arg>,
        pitch: Option<Arg>,
        roll: Option<Arg>,
        relative: bool,
    },
    /// A straight-line move. `at` is the held coordinate (`None`: the
    /// current one); `d` the increment as written (`down`: a vertical move's
    /// way). With a guard, a bound that runs out, or the edge of what the
    /// arm can do along the line, jumps to `on_miss` (the `else` block), or
    /// is a runtime error if there is none.
    Line {
        axis: Axis,
        at: Option<Arg>,
        d: Arg,
        down: bool,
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
    Grip(Grip),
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
    /// Dwell this many seconds (`wait`).
    Wait(Arg),
}

/// An operand and the parameter of the table it gives.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Operand {
    pub param: &'static str,
    /// What messages call it (the parameter's name, or what it stands for).
    pub what: &'static str,
    pub arg: Arg,
}

impl Action {
    /// Which statement of the table it is.
    pub fn kind(&self) -> Kind {
        match self {
            Action::Home => Kind::Home,
            Action::Joints { .. } => Kind::Joints,
            Action::Move { .. } => Kind::Move,
            Action::Line {
                axis: Axis::Horizontal,
                ..
            } => Kind::HMove,
            Action::Line {
                axis: Axis::Vertical,
                ..
            } => Kind::VMove,
            Action::Turn { .. } => Kind::Turn,
            Action::Grip(_) => Kind::Grip,
            Action::Sweep { .. } => Kind::Sweep,
            Action::Range { .. } => Kind::Range,
            Action::Speed(_) => Kind::Speed,
            Action::Temperature(_) => Kind::Temperature,
            Action::Wait(_) => Kind::Wait,
        }
    }

    /// Its operands in order, each with its parameter's name.
    pub fn operands(&self) -> Vec<Operand> {
        let o = |param, arg: &Arg| Operand {
            param,
            what: param,
            arg: *arg,
        };
        let opt = |param, arg: &Option<Arg>| {
            arg.map(|arg| Operand {
                param,
                what: param,
                arg,
            })
        };
        match self {
            Action::Home | Action::Range { .. } | Action::Grip(Grip::Open) => vec![],
            Action::Joints { joints } => joints.iter().map(|j| o(j.name, &j.arg)).collect(),
            Action::Move {
                x,
                z,
                waist,
                pitch,
                roll,
                relative,
            } => {
                let (kx, kz) = if *relative { ("dx", "dz") } else { ("x", "z") };
                let mut v = vec![o(kx, x), o(kz, z)];
                v.extend(opt("waist", waist));
                v.extend(opt("pitch", pitch));
                v.extend(opt("roll", roll));
                v
            }
            Action::Line {
                axis, at, d, bound, ..
            } => {
                let (at_key, d_key) = line_keys(*axis);
                let mut v: Vec<Operand> = opt(at_key, at).into_iter().collect();
                v.push(o(d_key, d));
                v.extend(match bound {
                    Bound::Count(a) => Some(o("count", a)),
                    Bound::Max(a) => Some(o("max", a)),
                    Bound::To(a) => Some(o("to", a)),
                    Bound::Edge => None,
                });
                v
            }
            Action::Turn { angle, relative } => vec![Operand {
                param: if *relative { "by" } else { "to" },
                what: "the angle",
                arg: *angle,
            }],
            Action::Grip(Grip::Width(a)) => vec![o("width", a)],
            Action::Grip(Grip::Close { max, .. }) => opt("max", max).into_iter().collect(),
            Action::Sweep { from, to, step, .. } => {
                vec![o("from", from), o("to", to), o("step", step)]
            }
            Action::Speed(a) => vec![o("speed", a)],
            Action::Temperature(a) => vec![o("temperature", a)],
            Action::Wait(a) => vec![o("wait", a)],
        }
    }

    /// The motion these operand values (in [`Action::operands`] order) ask
    /// for, each value checked against its parameter in the table.
    pub fn op(&self, vals: &[f64], profile: &Profile) -> Result<Op, Problem> {
        let spec = self.kind().spec();
        let ops = self.operands();
        for (o, v) in ops.iter().zip(vals) {
            if let Some(p) = spec.param(o.param) {
                // Written `speed 10`: the table's positional value.
                let positional =
                    matches!(spec.positional, Positional::Value(ps) if ps.name == o.param);
                p.check(*v, profile, positional)?;
            }
        }
        let mut v = Take(vals.iter());
        Ok(match self {
            Action::Home => Op::Home,
            Action::Joints { joints } => {
                let mut t = JointTarget::KEEP;
                for j in joints {
                    t = t.set(j.joint, v.next());
                }
                Op::Joints(t)
            }
            Action::Move {
                waist,
                pitch,
                roll,
                relative,
                ..
            } => {
                let (x, z) = (v.next(), v.next());
                Op::Move {
                    x,
                    z,
                    waist: v.opt(waist),
                    pitch: v.opt(pitch),
                    roll: v.opt(roll),
                    relative: *relative,
                }
            }
            Action::Line {
                axis,
                at,
                down,
                bound,
                guard,
                ..
            } => {
                let at = v.opt(at);
                let d = v.next();
                Op::Line {
                    axis: *axis,
                    at,
                    d: if *down { -d } else { d },
                    bound: match bound {
                        Bound::Count(_) => LineBound::Count(v.next() as u64),
                        Bound::Max(_) => LineBound::Max(v.next()),
                        Bound::To(_) => LineBound::To(v.next()),
                        Bound::Edge => LineBound::Edge,
                    },
                    guard: guard.clone(),
                }
            }
            Action::Turn { relative, .. } => Op::Turn {
                angle: v.next(),
                relative: *relative,
            },
            Action::Grip(Grip::Open) => Op::Grip(GripOp::Open),
            Action::Grip(Grip::Width(_)) => Op::Grip(GripOp::Width(v.next())),
            Action::Grip(Grip::Close { until, max }) => Op::Grip(GripOp::Close {
                until: until.clone(),
                max: v.opt(max).map(|m| m as u64),
            }),
            Action::Sweep { .. } => {
                let (from, to, step) = (v.next(), v.next(), v.next());
                if motion::sweep_steps(from, to, step) >= motion::MAX_READINGS {
                    return Err(Problem::new(
                        Code::BadParam,
                        format!(
                            "the sweep would take more than {} readings",
                            motion::MAX_READINGS
                        ),
                        "take a larger `step=` or a narrower arc",
                    ));
                }
                Op::Sweep { from, to, step }
            }
            Action::Range { .. } => Op::Range,
            Action::Speed(_) => Op::Speed(v.next() as u32),
            Action::Temperature(_) => Op::Temperature(v.next()),
            Action::Wait(_) => Op::Wait(v.next()),
        })
    }

    /// The motors it may move, whatever its operands.
    pub fn may_move(&self, r: &MotorRoles) -> Motors {
        match self {
            Action::Home => r.all,
            Action::Joints { .. } | Action::Move { .. } => r.arm.with(r.turn),
            Action::Line { .. } => r.arm,
            Action::Turn { .. } | Action::Sweep { .. } => r.turn,
            Action::Grip(_) => r.grip,
            Action::Range { .. } | Action::Speed(_) | Action::Temperature(_) | Action::Wait(_) => {
                Motors::NONE
            }
        }
    }

    /// Where a guarded statement goes when its condition never held (its
    /// `else`), if it has one.
    pub fn on_miss(&self) -> Option<usize> {
        match self {
            Action::Line {
                guard: Some(_),
                on_miss,
                ..
            } => *on_miss,
            Action::Line { guard: None, .. }
            | Action::Home
            | Action::Joints { .. }
            | Action::Move { .. }
            | Action::Turn { .. }
            | Action::Grip(_)
            | Action::Sweep { .. }
            | Action::Range { .. }
            | Action::Speed(_)
            | Action::Temperature(_)
            | Action::Wait(_) => None,
        }
    }

    /// The variable its result is bound to (`-> name`).
    pub fn bind(&self) -> Option<Slot> {
        match self {
            Action::Line { bind, .. } | Action::Sweep { bind, .. } | Action::Range { bind } => {
                *bind
            }
            Action::Home
            | Action::Joints { .. }
            | Action::Move { .. }
            | Action::Turn { .. }
            | Action::Grip(_)
            | Action::Speed(_)
            | Action::Temperature(_)
            | Action::Wait(_) => None,
        }
    }
}

/// Operand values, taken in order.
struct Take<'a>(std::slice::Iter<'a, f64>);

impl Take<'_> {
    fn next(&mut self) -> f64 {
        self.0.next().copied().unwrap_or(f64::NAN)
    }
    fn opt(&mut self, a: &Option<Arg>) -> Option<f64> {
        a.map(|_| self.next())
    }
}

/// The parameter names of a line's held coordinate and increment.
pub fn line_keys(axis: Axis) -> (&'static str, &'static str) {
    match axis {
        Axis::Horizontal => ("z", "dx"),
        Axis::Vertical => ("x", "dz"),
    }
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
    /// Pop the values of the named parameters (the arm's joints a
    /// `point` gives, then the gripper's opening, nil for open) and push
    /// the point they make (`point NAME …`): the pose, as `pose` gives it,
    /// at the counters the angles mean; see [`make_point`].
    MakePoint(std::rc::Rc<[&'static str]>),
    // --- control flow ---
    Jump(usize),
    /// Pop; jump if false.
    JumpIfFalse(usize),
    /// Jump if the top is false, else pop it (for `and`).
    JumpIfFalseKeep(usize),
    /// Jump if the top is true, else pop it (for `or`).
    JumpIfTrueKeep(usize),
    /// `for var = … to end step step`: stay in the loop while `var` has not
    /// passed `end` (counting up for a positive step, down for a negative
    /// one), else jump to `exit`; see [`for_continues`].
    ForTest {
        var: Slot,
        end: Slot,
        step: Slot,
        exit: usize,
    },
    /// `for var in list`: set `var` to item `index` of `list` and count
    /// `index` on, or jump to `exit` after the last; see [`for_item`].
    ForEach {
        var: Slot,
        list: Slot,
        index: Slot,
        exit: usize,
    },
    // --- procedures ---
    /// `def`: procedure `proc`'s body follows; running into it jumps to
    /// `end` (a body runs only when called).
    Def {
        proc: u16,
        end: usize,
    },
    /// Pop `argc` arguments and call procedure `proc` (its locals saved and
    /// cleared, its parameters set); its value is pushed when it returns.
    CallProc(u16, u8),
    /// Pop the procedure's value, restore the caller's locals, push the
    /// value and go on after the call.
    Return,
    // --- output ---
    /// Pop `n` values and print them, separated by spaces.
    Print(u8),
    /// Pop a value and record it in the report under this key.
    Report(String),
    // --- the arm ---
    /// A statement of the table: motion, sensing or a setting.
    Act(Box<Action>),
    /// Run an inline Rhai block (index into `Program::rhai`).
    Rhai(usize),
    /// Pop a message and stop the run with it as a runtime error.
    Fail,
    /// End of program.
    Halt,
}

/// Most procedure calls under way at once (a recursion deeper than this
/// is an error, in the check when it can know and in the run).
pub const MAX_CALL_DEPTH: usize = 100;

/// The point of joint angles and a gripper opening (nil: open) given by
/// name (`names`, the gripper's last): the pose at the counters the arm
/// would stand at there, the joints not given as at home (the hand's pitch
/// and roll: level and unrolled), as a value (`p.x`, `p.waist`, …).
/// Angles past a limit are an error here.
pub fn make_point(
    arm: &crate::kinematics::Arm,
    names: &[&'static str],
    vals: &[Value],
) -> Result<Value, Problem> {
    let kin = |e| crate::motion::errors::describe(&crate::motion::errors::MotionError::Kin(e)).1;
    let mut t = JointTarget::KEEP;
    let mut grip = None;
    for (name, v) in names.iter().zip(vals) {
        let what = || format!("the point's `{name}`");
        match arm.joint_index(name) {
            Some(j) => t = t.set(j, crate::value::ops::number(v, what)?),
            None if *v == Value::Nil => {}
            None => grip = Some(crate::value::ops::number(v, what)?),
        }
    }
    let home = Steps::ZERO;
    let mut c = home.apply(&arm.joint_move(&home, &t).map_err(kin)?);
    if let Some(g) = grip {
        c = c.apply(&arm.grip_move(&c, g).map_err(kin)?);
    }
    Ok(Value::from(&crate::motion::results::PoseInfo::at(arm, &c)))
}

/// Calls nested deeper than [`MAX_CALL_DEPTH`]: the check says it when it
/// can know, the run when it gets there.
pub fn too_deep(name: &str) -> Problem {
    Problem::new(
        Code::Budget,
        format!("calling `{name}` would nest procedure calls deeper than {MAX_CALL_DEPTH}"),
        "a procedure that calls itself must stop: test for the end first, e.g. `if n > 0 { … }`, or loop with `for`",
    )
}

/// Whether a `for … to` loop goes round again: `var` has not passed `end`
/// in the direction of `step`. A zero step would never end.
pub fn for_continues(var: &Value, end: &Value, step: &Value) -> Result<bool, Problem> {
    let v = crate::value::ops::number(var, || "the loop variable".into())?;
    let e = crate::value::ops::number(end, || "the loop's end (`to`)".into())?;
    let s = crate::value::ops::number(step, || "the loop's `step`".into())?;
    if s == 0.0 {
        return Err(Problem::new(
            Code::BadParam,
            "`step 0` would never end the loop",
            "give a step that is not zero, e.g. `step 1` (or `step -1` to count down)",
        ));
    }
    let more = if s > 0.0 { v <= e } else { v >= e };
    // Past 2^53 a step of 1 is lost in the number's precision: the
    // variable would never move, and the loop never end.
    if more && v + s == v {
        return Err(Problem::new(
            Code::BadParam,
            format!(
                "this loop would never end: adding `step {}` to {} gives {} again (the step is lost in the number's precision)",
                fmt_num(s),
                fmt_num(v),
                fmt_num(v)
            ),
            "numbers keep about 15 significant digits: count from 0 and add the large value inside the loop, or take a larger step",
        ));
    }
    Ok(more)
}

/// Item `index` of a `for … in` list and the index after it, or `None`
/// past the last item.
pub fn for_item(list: &Value, index: &Value) -> Result<Option<(Value, Value)>, Problem> {
    let Value::List(items) = list else {
        return Err(Problem::new(
            Code::Type,
            format!("`for … in` needs a list, not {}", list.type_name()),
            "loop over a list, e.g. `for h in [10, 20, 30] { … }`",
        ));
    };
    let i = match index {
        Value::Num(n) => *n as usize,
        _ => 0,
    };
    Ok(items
        .get(i)
        .map(|v| (v.clone(), Value::Num((i + 1) as f64))))
}

/// A procedure (`def`): where its body starts and its variables.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcInfo {
    pub name: String,
    /// The parameters' slots, in order.
    pub params: Vec<Slot>,
    /// Every slot the procedure owns (its parameters, `let`s, `for`
    /// variables and temporaries): saved at a call, restored at its return.
    pub locals: std::ops::Range<Slot>,
    /// The first instruction of its body.
    pub entry: usize,
    /// Its name where it is defined.
    pub span: Span,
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
    /// The default's type ("a number"), when the compiler can tell it: a
    /// `--set` of another type is refused before anything moves.
    pub kind: Option<&'static str>,
}

/// What the whole-program check saw of the pose before an instruction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PoseSeen {
    /// No path the check followed reached it.
    #[default]
    Unreached,
    /// Every path reached it with the arm at these counters.
    At(crate::kinematics::Steps),
    /// Paths reached it with the arm at different or unknown counters.
    Varies,
}

impl PoseSeen {
    fn with(self, pose: &[Option<i64>; MAX_MOTORS]) -> PoseSeen {
        let mut c = Steps::ZERO;
        let known = pose.iter().zip(&mut c.0).all(|(k, v)| {
            *v = k.unwrap_or(0);
            k.is_some()
        });
        let now = if known {
            PoseSeen::At(c)
        } else {
            PoseSeen::Varies
        };
        match self {
            PoseSeen::Unreached => now,
            same if same == now => same,
            _ => PoseSeen::Varies,
        }
    }

    /// Join what a path brings to an instruction.
    pub fn join(&mut self, pose: &[Option<i64>; MAX_MOTORS]) {
        *self = self.with(pose);
    }
}

/// How far the whole-program check followed the program.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Coverage {
    /// Where it stopped following, and why (`None`: it followed every path).
    pub stopped: Option<(usize, String)>,
    /// The pose before each instruction, as far as the check followed (the
    /// language server shows it where the cursor is).
    pub poses: Vec<PoseSeen>,
    /// By instruction, what each statement of the table did on the paths
    /// that ran it (a loop's passes one by one).
    pub passes: std::collections::BTreeMap<usize, Passes>,
    /// The step commands the check's simulator in the world found clear,
    /// which the run's takes when its world and profile are equal
    /// ([`crate::machine::sim::Clear`]; `None`: checked in free space).
    pub clear: Option<std::rc::Rc<crate::machine::sim::Clear>>,
}

/// Most distinct passes kept of one statement.
pub const MAX_PASSES: usize = 8;

/// The poses before and after a statement of the table on the check's
/// paths through it: each distinct pair, the first [`MAX_PASSES`] of them.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Passes {
    pub seen: Vec<(PoseSeen, PoseSeen)>,
    /// How many times a path ran it.
    pub runs: u64,
    /// More distinct passes than were kept.
    pub more: bool,
    /// A path planned it as a guarded motion (`Plan::guarded`): where it
    /// ends depends on the sensors.
    pub sensed: bool,
}

impl Passes {
    /// A path ran it from one pose to another.
    pub fn add(
        &mut self,
        before: &[Option<i64>; MAX_MOTORS],
        after: &[Option<i64>; MAX_MOTORS],
        sensed: bool,
    ) {
        let mut b = PoseSeen::Unreached;
        b.join(before);
        let mut a = PoseSeen::Unreached;
        a.join(after);
        self.runs += 1;
        self.sensed |= sensed;
        if self.seen.contains(&(b, a)) {
            return;
        }
        if self.seen.len() < MAX_PASSES {
            self.seen.push((b, a));
        } else {
            self.more = true;
        }
    }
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
    /// The procedures, by the index `CallProc` names.
    pub procs: Vec<ProcInfo>,
    /// The script's source, for line numbers and messages.
    pub source: String,
    pub lines: LineIndex,
    /// What the check could not follow.
    pub coverage: Coverage,
    /// Where each statement starts, by instruction: its first instruction
    /// and its span (`def`s and statements without code of their own left
    /// out). The debugger stops there (src/debug.rs); the VM's loop never
    /// reads it.
    pub statements: Vec<(usize, Span)>,
    /// Each top-level statement, in order: where the check of an edited
    /// text may go on from an earlier check (`compile::Kept`).
    pub tops: Vec<Top>,
}

/// A top-level statement: its first instruction, where its text starts,
/// and how many slots were declared before it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Top {
    pub pc: usize,
    pub start: usize,
    pub slots: usize,
}

impl Program {
    /// 1-based source line of an instruction.
    /// The calls under way, innermost first, as (procedure, return pc):
    /// "in `lift`, called from line 24", repeats counted, so an error in a
    /// procedure says which call it is (the check's and the run's words).
    pub fn call_note(&self, calls: impl Iterator<Item = (u16, usize)>) -> Option<String> {
        let mut parts: Vec<(String, usize)> = vec![];
        for (proc, ret) in calls {
            let name = self.procs.get(proc as usize)?.name.as_str();
            let line = self.line_of(ret.saturating_sub(1));
            let call = format!("in `{name}`, called from line {line}");
            match parts.last_mut() {
                Some((last, n)) if *last == call => *n += 1,
                _ => parts.push((call, 1)),
            }
        }
        let parts: Vec<String> = parts
            .into_iter()
            .map(|(c, n)| if n > 1 { format!("{c} ({n} times)") } else { c })
            .collect();
        (!parts.is_empty()).then(|| parts.join("; "))
    }

    pub fn line_of(&self, pc: usize) -> usize {
        self.spans.get(pc).map_or(0, |s| self.lines.line(s.start))
    }

    /// The source text of the statement an instruction came from (first line).
    pub fn statement_text(&self, pc: usize) -> &str {
        match self.spans.get(pc) {
            Some(s) => crate::source::quote(&self.source, *s),
            None => "",
        }
    }

    /// An error at an instruction, in a phase; statements of the table are
    /// quoted (an expression's caret already shows it).
    pub fn error_at(&self, pc: usize, p: Problem, phase: crate::diag::Phase) -> crate::diag::Error {
        let quote = match self.code.get(pc) {
            Some(Instr::Act(_)) => self.statement_text(pc),
            _ => "",
        };
        p.at(phase, self.span(pc), quote)
    }

    /// The span of an instruction's statement.
    pub fn span(&self, pc: usize) -> Span {
        self.spans.get(pc).copied().unwrap_or_default()
    }

    fn arg(&self, a: &Arg) -> String {
        match a {
            Arg::Const(v) => fmt_num(*v),
            Arg::Var(s) => self.slot_name(*s),
        }
    }

    /// An operand's name in a message: `what (`name`)` for a variable the
    /// script named, `what` for a value it computed.
    pub fn operand(&self, s: Slot, what: &str) -> String {
        match self.slots.get(s as usize) {
            Some(name) if !name.starts_with('$') => format!("{what} (`{name}`)"),
            _ => what.to_string(),
        }
    }

    /// A procedure's own variable (not the script's).
    pub fn is_local(&self, s: Slot) -> bool {
        self.procs.iter().any(|p| p.locals.contains(&s))
    }

    fn proc_name(&self, p: u16) -> &str {
        self.procs.get(p as usize).map_or("?", |p| p.name.as_str())
    }

    pub fn slot_name(&self, s: Slot) -> String {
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

    fn bound(&self, b: &Option<Slot>) -> String {
        b.map(|b| format!(" -> {}", self.slot_name(b)))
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
            Instr::MakePoint(_) => "MAKE_POINT".into(),
            Instr::Jump(t) => format!("JUMP {t:04}"),
            Instr::JumpIfFalse(t) => format!("JUMP_IF_FALSE {t:04}"),
            Instr::JumpIfFalseKeep(t) => format!("JUMP_IF_FALSE_KEEP {t:04}"),
            Instr::JumpIfTrueKeep(t) => format!("JUMP_IF_TRUE_KEEP {t:04}"),
            Instr::ForTest {
                var,
                end,
                step,
                exit,
            } => format!(
                "FOR_TEST {} to {} step {} else {exit:04}",
                self.slot_name(*var),
                self.slot_name(*end),
                self.slot_name(*step)
            ),
            Instr::ForEach {
                var,
                list,
                index,
                exit,
            } => format!(
                "FOR_EACH {} in {} at {} else {exit:04}",
                self.slot_name(*var),
                self.slot_name(*list),
                self.slot_name(*index)
            ),
            Instr::Def { proc, end } => {
                let params = self.procs.get(*proc as usize).map_or(String::new(), |p| {
                    p.params
                        .iter()
                        .map(|s| self.slot_name(*s))
                        .collect::<Vec<_>>()
                        .join(", ")
                });
                format!("DEF {}({params}) end {end:04}", self.proc_name(*proc))
            }
            Instr::CallProc(p, n) => format!("CALL_PROC {}/{n}", self.proc_name(*p)),
            Instr::Return => "RETURN".into(),
            Instr::Print(n) => format!("PRINT {n}"),
            Instr::Report(k) => format!("REPORT {k}"),
            Instr::Act(a) => self.show_action(a),
            Instr::Rhai(i) => format!("RHAI #{i}"),
            Instr::Fail => "FAIL".into(),
            Instr::Halt => "HALT".into(),
        }
    }

    fn show_action(&self, a: &Action) -> String {
        match a {
            Action::Home => "HOME".into(),
            Action::Joints { joints } => {
                let mut out = String::from("JOINTS");
                for j in joints {
                    out.push_str(&format!(" {}={}", j.name, self.arg(&j.arg)));
                }
                out
            }
            Action::Move {
                x,
                z,
                waist,
                pitch,
                roll,
                relative,
            } => format!(
                "MOVE {}={} {}={}{}{}{}",
                if *relative { "dx" } else { "x" },
                self.arg(x),
                if *relative { "dz" } else { "z" },
                self.arg(z),
                self.opt("waist", waist),
                self.opt("pitch", pitch),
                self.opt("roll", roll)
            ),
            Action::Line {
                axis,
                at,
                d,
                down,
                bound,
                guard,
                on_miss,
                bind,
            } => {
                let (at_key, d_key) = line_keys(*axis);
                let name = match (axis, down) {
                    (Axis::Horizontal, _) => "HLINE",
                    (Axis::Vertical, false) => "VLINE up",
                    (Axis::Vertical, true) => "VLINE down",
                };
                let b = match bound {
                    Bound::Count(a) => format!(" count={}", self.arg(a)),
                    Bound::Max(a) => format!(" max={}", self.arg(a)),
                    Bound::To(a) => format!(" to={}", self.arg(a)),
                    Bound::Edge => " to the edge".into(),
                };
                let mut s = format!("{name}{} {d_key}={}{b}", self.opt(at_key, at), self.arg(d));
                if let Some(g) = guard {
                    s.push_str(&format!(" until {g}"));
                }
                if let Some(t) = on_miss {
                    s.push_str(&format!(" else {t:04}"));
                }
                s.push_str(&self.bound(bind));
                s
            }
            Action::Turn { angle, relative } => format!(
                "TURN {}={}",
                if *relative { "by" } else { "to" },
                self.arg(angle)
            ),
            Action::Grip(Grip::Open) => "GRIP open".into(),
            Action::Grip(Grip::Close { until, max }) => {
                format!("GRIP until {until}{}", self.opt("max", max))
            }
            Action::Grip(Grip::Width(a)) => format!("GRIP width={}", self.arg(a)),
            Action::Sweep {
                from,
                to,
                step,
                bind,
            } => format!(
                "SWEEP from={} to={} step={}{}",
                self.arg(from),
                self.arg(to),
                self.arg(step),
                self.bound(bind)
            ),
            Action::Range { bind } => format!("RANGE{}", self.bound(bind)),
            Action::Speed(a) => format!("SPEED {}", self.arg(a)),
            Action::Temperature(a) => format!("TEMPERATURE {}", self.arg(a)),
            Action::Wait(a) => format!("WAIT {} s", self.arg(a)),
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

impl Instr {
    /// Instructions that may run while motions sent ahead still run: they
    /// neither look at the arm (its pose, sensors) nor show anything, and a
    /// statement of the table (`Act`) waits itself where it must
    /// (`Host::execute`).
    pub fn keeps_arm_unobserved(&self) -> bool {
        matches!(
            self,
            Instr::Push(_)
                | Instr::Load(_)
                | Instr::Store(_)
                | Instr::Pop
                | Instr::Neg
                | Instr::Not
                | Instr::Binary(_)
                | Instr::Call(..)
                | Instr::Field(_)
                | Instr::Index
                | Instr::MakeList(_)
                | Instr::Defined(_)
                | Instr::MakePoint(_)
                | Instr::Jump(_)
                | Instr::JumpIfFalse(_)
                | Instr::JumpIfFalseKeep(_)
                | Instr::JumpIfTrueKeep(_)
                | Instr::ForTest { .. }
                | Instr::ForEach { .. }
                | Instr::Def { .. }
                | Instr::CallProc(..)
                | Instr::Return
                | Instr::Act(_)
        )
    }
}
