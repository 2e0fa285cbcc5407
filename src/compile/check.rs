//! The whole-program check, before anything moves: an abstract run of the
//! program over the pose. Values are known (exactly what the run will have)
//! or unknown (a sensor, Rhai, a `param` not yet given); each motor's counter
//! likewise. Where a branch is decided by known values only that branch is
//! followed — `if pose.z < 0` at home, a `let` that is false, a `while` false
//! on entry — and a `repeat` with a known count is followed to its end. Where
//! it depends on a sensor or Rhai, both ways are followed. Every statement of
//! the table whose operands are known is checked against the table and
//! planned with [`crate::motion::plan`], the planner the run uses, from the
//! pose the check knows; so a script whose motion the check could know
//! never fails a limit, reach or straight-line error while it runs
//! (docs/language.md, "What the check promises").
//!
//! Paths through a branch the check cannot decide are followed exactly a
//! few times; after that their states are joined (what differs becomes
//! unknown), which ends every loop. The check follows at most
//! [`MAX_PLANNED`] planned increments and [`MAX_STEPS`] instructions; past
//! that it says where it stopped ([`Coverage`]) and the rest is checked as
//! it runs.

use super::FastMap;
use super::instr::{
    Action, Coverage, Grip, Instr, MAX_CALL_DEPTH, Passes, PoseSeen, Program, for_continues,
    for_item, too_deep,
};
use crate::diag::{Error, Phase, Problem};
use crate::kinematics::{Arm, MAX_MOTORS, Steps};
use crate::machine::timing::Clock;
use crate::motion::charge::{Charging, charge};
use crate::motion::errors::{MotionError, describe};
use crate::motion::results::{LineOutcome, PoseInfo};
use crate::motion::{self, Motors, Plan};
use crate::value::{Value, ops};
use crate::world::World;
use std::rc::Rc;

mod collide;
mod slots;

use slots::Slots;

/// Planned increments the check follows before it stops.
pub const MAX_PLANNED: usize = 1_000_000;
/// Instructions the check follows before it stops (about a tenth of a
/// second of checking).
pub const MAX_STEPS: u64 = 2_000_000;
/// How much the check follows before it stops and says where it stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Limit {
    /// Planned increments.
    pub planned: usize,
    /// Instructions.
    pub steps: u64,
}

impl Default for Limit {
    /// `arm check`'s and the run's: [`MAX_PLANNED`], [`MAX_STEPS`].
    fn default() -> Limit {
        Limit {
            planned: MAX_PLANNED,
            steps: MAX_STEPS,
        }
    }
}

/// States remembered at each loop's head: a path that comes back to one
/// unchanged loops forever, and is followed no further.
const LOOP_MEMORY: usize = 4;
/// Exact passes through one undecided branch before its states are joined.
const EXACT_FORKS: u32 = 8;

/// A value as the check knows it.
#[derive(Debug, Clone, PartialEq)]
pub enum Known {
    Is(Value),
    Unknown,
}

/// Where the program is and what the check knows there.
#[derive(Debug, Clone, PartialEq, Default)]
struct State {
    pc: usize,
    slots: Slots,
    stack: Vec<Known>,
    /// Each motor's counter, when known.
    pose: [Option<i64>; MAX_MOTORS],
    /// The procedure calls under way, innermost last.
    frames: Vec<Frame>,
    /// The path took a way the check could not decide (so how deep its
    /// calls nest is not known to be the run's).
    guessed: bool,
    /// The arm's time along the path, when the check estimates it.
    time: Timed,
}

impl State {
    /// The check's first state: at the program's start, from a start pose
    /// (`None`: unknown) with what is known of each slot.
    fn at_start(start: Option<Steps>, slots: Vec<Known>) -> State {
        State {
            pc: 0,
            slots: Slots::from(slots),
            stack: vec![],
            pose: start.map_or([None; MAX_MOTORS], |s| s.0.map(Some)),
            frames: vec![],
            guessed: false,
            time: Timed::default(),
        }
    }
}

/// How sure the estimate is of a statement's time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Mark {
    Exact,
    /// A search or a closing grip: it may end sooner.
    AtMost,
    /// Not known before it runs.
    Unknown,
}

/// One statement's time on one path, linked to the one before it.
#[derive(Debug)]
pub struct Entry {
    pub pc: usize,
    pub seconds: f64,
    pub mark: Mark,
    /// Why its time is at most or unknown.
    pub why: &'static str,
    /// The seconds more it takes if no ranging of it hears an echo.
    pub no_echo: f64,
    /// Its rangings.
    pub rangings: usize,
    /// The path had taken a way the check could not decide.
    pub guessed: bool,
    prev: Option<Rc<Entry>>,
}

impl Drop for Entry {
    /// One link at a time: a long path's chain (a loop of 400 000 moves)
    /// dropped recursively would overflow the stack.
    fn drop(&mut self) {
        let mut next = self.prev.take();
        while let Some(rc) = next {
            match Rc::try_unwrap(rc) {
                Ok(mut e) => next = e.prev.take(),
                // Another path shares the rest: it drops it.
                Err(_) => break,
            }
        }
    }
}

/// The arm's time along one path: the clock fed with the commands the run
/// would send ([`charge`], as the host charges them), the speed, and what
/// each statement took.
#[derive(Debug, Clone)]
struct PathTime {
    clock: Clock,
    speed: Option<u32>,
    /// The motion the host would hold (speed carried into the next).
    carry: crate::motion::charge::Carry,
    trail: Option<Rc<Entry>>,
    /// Cut short: a loop the sensors end, or the check's budget.
    open: bool,
}

impl PathTime {
    fn push(&mut self, pc: usize, seconds: f64, mark: Mark, why: &'static str, guessed: bool) {
        self.trail = Some(Rc::new(Entry {
            pc,
            seconds,
            mark,
            why,
            no_echo: 0.0,
            rangings: 0,
            guessed,
            prev: self.trail.take(),
        }));
    }

    /// A statement whose time is not known: the arm is taken to stand
    /// still after it.
    fn unknown(&mut self, pc: usize, why: &'static str, guessed: bool) {
        self.clock.settle();
        self.carry.rest();
        self.push(pc, 0.0, Mark::Unknown, why, guessed);
    }
}

/// A path's time, or none when the check does not estimate. Two paths
/// that reach one state at different times are followed each (up to
/// [`EXACT_FORKS`] passes of a branch): equal when the arm's time and speed
/// are. Loops and joins compare states without it ([`same`]).
#[derive(Debug, Clone, Default)]
struct Timed(Option<Box<PathTime>>);

impl PartialEq for Timed {
    fn eq(&self, other: &Timed) -> bool {
        match (&self.0, &other.0) {
            (Some(a), Some(b)) => {
                a.clock.end() == b.clock.end() && a.speed == b.speed && a.carry == b.carry
            }
            _ => true,
        }
    }
}

/// Whether two states are one, whatever time their paths took.
fn same(a: &State, b: &State) -> bool {
    a.pc == b.pc
        && a.slots == b.slots
        && a.stack == b.stack
        && a.pose == b.pose
        && a.frames == b.frames
        && a.guessed == b.guessed
}

/// One path's time to its end: its statements in the order they ran.
#[derive(Debug)]
pub struct PathEnd {
    pub entries: Vec<Rc<Entry>>,
    /// When the arm has done everything the path sent.
    pub end: f64,
    /// Cut short (a loop the sensors end, or the check's budget).
    pub open: bool,
}

/// Every path's time ([`estimate`]).
#[derive(Debug)]
pub struct Paths {
    pub ended: Vec<PathEnd>,
    /// Where the check stopped, if it did.
    pub stopped: Option<(usize, String)>,
}

/// A procedure call the check follows: where it returns to and what it
/// knew of the caller's values of the procedure's locals.
#[derive(Debug, Clone, PartialEq)]
struct Frame {
    ret: usize,
    proc: u16,
    saved: Vec<Known>,
}

/// Where a state is: its instruction and the calls it is in (the same
/// instruction reached from another call site is checked on its own).
type Place = (usize, Vec<usize>);

fn place(pc: usize, st: &State) -> Place {
    (pc, st.frames.iter().map(|f| f.ret).collect())
}

impl State {
    /// A copy without the path's time (cloning a clock to overwrite it
    /// was most of a timed statement's cost).
    fn without_time(&self) -> State {
        State {
            pc: self.pc,
            slots: self.slots.clone(),
            stack: self.stack.clone(),
            pose: self.pose,
            frames: self.frames.clone(),
            guessed: self.guessed,
            time: Timed::default(),
        }
    }

    fn pop(&mut self) -> Known {
        self.stack.pop().unwrap_or(Known::Is(Value::Nil))
    }

    fn counters(&self) -> Option<Steps> {
        let mut c = Steps::ZERO;
        for (v, k) in c.0.iter_mut().zip(&self.pose) {
            *v = (*k)?;
        }
        Some(c)
    }

    fn forget(&mut self, motors: Motors) {
        for (m, k) in self.pose.iter_mut().enumerate() {
            if motors.contains(m) {
                *k = None;
            }
        }
    }

    /// The state that covers both: what differs becomes unknown. `None` if
    /// they cannot be joined (stacks of different depth).
    fn join(&self, other: &State) -> Option<State> {
        if self.stack.len() != other.stack.len()
            || self.slots.len() != other.slots.len()
            || self.frames.len() != other.frames.len()
        {
            return None;
        }
        let mut frames = self.frames.clone();
        for (a, b) in frames.iter_mut().zip(&other.frames) {
            if a.ret != b.ret || a.proc != b.proc || a.saved.len() != b.saved.len() {
                return None;
            }
            for (x, y) in a.saved.iter_mut().zip(&b.saved) {
                if x != y {
                    *x = Known::Unknown;
                }
            }
        }
        let j = |a: &Known, b: &Known| if a == b { a.clone() } else { Known::Unknown };
        let mut pose = self.pose;
        for (a, b) in pose.iter_mut().zip(&other.pose) {
            if *a != *b {
                *a = None;
            }
        }
        Some(State {
            pc: self.pc,
            slots: self.slots.join(&other.slots)?,
            stack: self
                .stack
                .iter()
                .zip(&other.stack)
                .map(|(a, b)| j(a, b))
                .collect(),
            pose,
            frames,
            guessed: self.guessed || other.guessed,
            time: other.time.clone(),
        })
    }
}

/// What one instruction leads to: on, or also a second way (the state of
/// the taken branch; the state stepped is the other), or the path's end.
enum Next {
    Go,
    Fork(Box<State>),
    End,
}

/// One undecided branch: how often paths reached it, the states followed
/// exactly, and the join of those that came after (each way).
#[derive(Default)]
struct ForkPoint {
    passes: u32,
    exact: Vec<State>,
    taken: Option<State>,
    fall: Option<State>,
}

struct Checker<'a> {
    program: &'a Program,
    arm: &'a Arm,
    steps: u64,
    planned: usize,
    forks: FastMap<Place, ForkPoint>,
    /// The last states seen at each loop's head (a backward jump's target).
    loops: FastMap<Place, Vec<State>>,
    poses: Vec<PoseSeen>,
    /// What each statement of the table did on the paths that ran it.
    passes: std::collections::BTreeMap<usize, Passes>,
    stopped: Option<(usize, String)>,
    limit: Limit,
    /// Errors found, and how many to find before stopping.
    errors: Vec<Error>,
    cap: usize,
    /// With an estimate: the echo count each ranging is assumed to hear,
    /// and the paths' times as they end.
    echo: Option<u32>,
    ended: Vec<PathEnd>,
    /// The last fork dropped a path that had passed its branch too often.
    cut: bool,
    /// The world known motions are followed in (`None`: free space).
    world: Option<collide::Collide>,
    /// Where to keep the state for a later check of an edited program.
    record: Option<Record>,
    /// A resumed check's way back to the earlier check's results.
    meet: Option<Meet>,
    /// By instruction: a top-level statement starts there.
    top: Vec<bool>,
    pose_memo: crate::motion::results::PoseMemo,
    /// The snapshots' patch when nothing is patched (one for all).
    unpatched: Rc<Vec<(usize, Known)>>,
    /// The last such statement the only path passed, outside any call.
    behind: usize,
    /// Every instruction below this has been followed (by any path).
    high: usize,
    /// The poses below this are this check's; from it on, an earlier
    /// check's, reset when a path first reaches past them.
    fresh: usize,
}

/// The check's state where it stood before a top-level statement, on the
/// only path (nothing else waiting, nothing at or past it followed yet, no
/// call under way, no estimate): a
/// later check of a program whose code is the same up to there goes on
/// from it (the language server; issue 26). In a program without
/// procedures nothing before such a point is reached again from it, so
/// the forks and loops met before it are not needed.
#[derive(Debug, Clone)]
pub struct Snapshot {
    pub pc: usize,
    /// Boxed: the snapshots are one a top-level statement, moved and split
    /// on each edit, so each is kept small.
    state: Box<State>,
    steps: u64,
    planned: usize,
    /// The errors found before it (a prefix of the run's, as found).
    errors: usize,
    /// Slots a later check set otherwise (slots no code from here on
    /// mentions: that check took this one's states for the rest with
    /// these values), shared by the snapshots it took over.
    patch: Rc<Vec<(usize, Known)>>,
    /// What the check that took it knew of the slots at the start: the
    /// slots declared after its statement hold those values there (a
    /// snapshot kept over several checks may be older than the last
    /// one's start).
    initial: Rc<Vec<Known>>,
}

/// The snapshots a check takes, and where it may take them.
#[derive(Debug, Default)]
struct Record {
    /// By instruction: a top-level statement starts there.
    at: Vec<bool>,
    snaps: Vec<Snapshot>,
    /// What the check knew of the slots at the start.
    initial: Rc<Vec<Known>>,
}

/// Where a check starts from an earlier one's snapshot: that check's
/// results (taken over), which of its snapshots, and the slots made for
/// this program (`None`: the snapshot's own).
pub struct Resume {
    pub old: Old,
    pub at: usize,
    pub slots: Option<Vec<Known>>,
    /// By slot, past the last instruction that may mention it (at least
    /// [`mentions`]'s; from the compiler's names, so the code is not read
    /// whole on each edit). `None`: read from the code when asked.
    pub mentioned: Option<Vec<usize>>,
}

/// An earlier check's results, for a check of the program edited.
pub struct Old {
    pub snaps: Vec<Snapshot>,
    pub poses: Vec<PoseSeen>,
    pub passes: std::collections::BTreeMap<usize, Passes>,
    /// Its errors, as found.
    pub found: Vec<Error>,
    pub stopped: Option<(usize, String)>,
    /// Its work when it ended.
    pub steps: u64,
    pub planned: usize,
    /// Where its code is this program's to the end (`None`: nowhere).
    pub tail: Option<Tail>,
}

/// From `from` on, the earlier program's code is this one's, its spans
/// `bytes` and its lines `lines` away (the text after an edit, moved).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tail {
    pub from: usize,
    pub bytes: isize,
    pub lines: isize,
}

impl Snapshot {
    /// What the check that took it knew of the slots at the start.
    pub fn initial(&self) -> &[Known] {
        &self.initial
    }

    /// A slot's value there.
    pub fn slot(&self, i: usize) -> Known {
        match self.patch.iter().rev().find(|(s, _)| *s == i) {
            Some((_, v)) => v.clone(),
            None => self.state.slots.get(i).clone(),
        }
    }

    /// Its state, with the later checks' values set.
    fn state(&self) -> State {
        let mut st = (*self.state).clone();
        for (i, v) in self.patch.iter() {
            st.slots.set(*i, v.clone());
        }
        st
    }
}

/// What [`check_recorded`] gives: as [`check_all_within`], with the errors
/// as found, the snapshots and the work done.
pub struct Recorded {
    pub coverage: Coverage,
    pub errors: Vec<Error>,
    pub found: Vec<Error>,
    pub snaps: Vec<Snapshot>,
    pub steps: u64,
    pub planned: usize,
    /// The instruction from which the earlier check's results were taken.
    pub met: Option<usize>,
}

/// Most slots a resumed check's state may differ in from the earlier
/// check's where it takes that check's results over.
const MOST_PATCHED: usize = 64;

/// A resumed check's way back to the earlier check: past the edit, once
/// its state before a top-level statement is that check's there but for
/// slots no code from there on mentions, what follows is that check's.
struct Meet {
    /// The earlier check's snapshots from where this one went on.
    later: Vec<Snapshot>,
    tail: Tail,
    /// By slot: one past the last instruction that mentions it (made
    /// when first asked).
    mentioned: Option<Vec<usize>>,
    /// The earlier check's errors (as found) and work at its end, and
    /// whether it stopped on its limit.
    found: usize,
    steps: u64,
    planned: usize,
    stopped: bool,
    /// Where it met: the earlier snapshot's index in `later`, and the
    /// slots (and this check's values) that differ there.
    met: Option<(usize, Vec<(usize, Known)>)>,
}

/// By slot, one past the last instruction that mentions it (reads or
/// writes it); 0 for none. Only for programs without procedures or Rhai.
fn mentions(program: &Program) -> Vec<usize> {
    let mut last = vec![0; program.slots.len()];
    let mut note = |s: super::instr::Slot, pc: usize| {
        if let Some(l) = last.get_mut(s as usize) {
            *l = pc + 1;
        }
    };
    for (pc, i) in program.code.iter().enumerate() {
        match i {
            Instr::Load(s) | Instr::Store(s) | Instr::Defined(s) => note(*s, pc),
            Instr::ForTest { var, end, step, .. } => {
                [*var, *end, *step].into_iter().for_each(|s| note(s, pc))
            }
            Instr::ForEach {
                var, list, index, ..
            } => [*var, *list, *index].into_iter().for_each(|s| note(s, pc)),
            Instr::Act(a) => {
                for o in a.operands() {
                    if let super::instr::Arg::Var(s) = o.arg {
                        note(s, pc);
                    }
                }
                if let Some(b) = a.bind() {
                    note(b, pc);
                }
            }
            // Procedures and Rhai are checked whole (`compile::Kept`).
            Instr::Rhai(_) | Instr::CallRhai(..) | Instr::CallProc(..) | Instr::Def { .. } => {
                return vec![usize::MAX; program.slots.len()];
            }
            Instr::Push(_)
            | Instr::Pop
            | Instr::Neg
            | Instr::Not
            | Instr::Binary(_)
            | Instr::Call(..)
            | Instr::Field(_)
            | Instr::Index
            | Instr::MakeList(_)
            | Instr::Sense(_)
            | Instr::Pose
            | Instr::MakePoint(_)
            | Instr::Jump(_)
            | Instr::JumpIfFalse(_)
            | Instr::JumpIfFalseKeep(_)
            | Instr::JumpIfTrueKeep(_)
            | Instr::Return
            | Instr::Print(_)
            | Instr::Report(_)
            | Instr::Fail
            | Instr::Halt => {}
        }
    }
    last
}

/// An error's spans (and those shown with it), moved.
fn moved(e: &mut Error, by: isize) {
    let m = |at: usize| (at as isize + by).max(0) as usize;
    if let Some(s) = &mut e.span {
        *s = crate::source::Span::new(m(s.start), m(s.end));
    }
    e.more.iter_mut().for_each(|e| moved(e, by));
}

/// As [`check_all_within`] in free space, taking a [`Snapshot`] before
/// each top-level statement (`Program::tops`) on the only path; `from`: go
/// on from an earlier check's snapshot (the caller has made sure the code
/// before it is this program's), and where the earlier check's code is
/// this program's again and the states agree, take its results from there.
pub fn check_recorded(
    program: &Program,
    arm: &Arm,
    start: Option<Steps>,
    slots: Vec<Known>,
    cap: usize,
    limit: Limit,
    from: Option<Resume>,
) -> Recorded {
    // A resumed check takes the earlier check's poses in place (a pose for
    // every instruction: copying them in and out was most of an edit's
    // cache misses on a long document) and resets them as it goes.
    let mut c = Checker::with_poses(program, arm, cap.max(1), None, from.is_some());
    c.limit = limit;
    let mut at = vec![false; program.code.len()];
    for t in &program.tops {
        if let Some(a) = at.get_mut(t.pc) {
            *a = true;
        }
    }
    let mut taken = None;
    let initial = Rc::new(slots);
    let first = match from {
        None => {
            c.record = Some(Record {
                at,
                snaps: vec![],
                initial: initial.clone(),
            });
            State::at_start(start, (*initial).clone())
        }
        Some(Resume {
            old,
            at: i,
            slots: made,
            mentioned,
        }) => {
            let Old {
                mut snaps,
                poses,
                mut passes,
                found,
                stopped,
                steps,
                planned,
                tail,
            } = old;
            let later = snaps.split_off(i.min(snaps.len()));
            let Some(snap) = later.first() else {
                c.record = Some(Record { at, snaps, initial });
                return c.recorded(None);
            };
            let p = snap.pc;
            c.steps = snap.steps;
            c.high = p;
            c.planned = snap.planned;
            c.errors = found[..snap.errors.min(found.len())].to_vec();
            // Below `p` the earlier check's poses are this one's; from `p`
            // on they are reset as the check reaches them (`fresh`), and
            // where it meets the earlier check the rest are kept.
            c.poses = poses;
            c.poses.resize(program.code.len(), PoseSeen::Unreached);
            c.fresh = p;
            let after = passes.split_off(&p);
            c.passes = passes;
            let mut first = snap.state();
            if let Some(made) = made {
                first.slots = Slots::from(made);
            }
            if let Some(tail) = tail {
                c.meet = Some(Meet {
                    later,
                    tail,
                    mentioned,
                    found: found.len(),
                    steps,
                    planned,
                    stopped: stopped.is_some(),
                    met: None,
                });
                taken = Some((after, found, stopped));
            }
            c.record = Some(Record { at, snaps, initial });
            first
        }
    };
    c.explore(first);
    let Some((meet, (mut passes, found, stopped))) = c.meet.take().zip(taken) else {
        return c.recorded(None);
    };
    let Some((j, diff)) = meet.met else {
        return c.recorded(None);
    };
    // Met: the rest is the earlier check's, moved.
    let tail = meet.tail;
    let snap = &meet.later[j];
    let p = snap.pc;
    // This check's work and errors at the meeting point, less the earlier's.
    let dsteps = c.steps as i64 - snap.steps as i64;
    let dplanned = c.planned as i64 - snap.planned as i64;
    let derrors = c.errors.len() as i64 - snap.errors as i64;
    // The poses from `p` on are still the earlier check's (nothing at or
    // past a meeting point was followed: `snapshot`); those this check
    // passed over below it are unreached.
    let fresh = c.fresh.min(p);
    c.poses[fresh..p].fill(PoseSeen::Unreached);
    c.fresh = c.poses.len();
    c.passes.append(&mut passes.split_off(&p));
    for e in &found[snap.errors..] {
        let mut e = e.clone();
        moved(&mut e, tail.bytes);
        c.errors.push(e);
    }
    c.stopped = stopped.map(|(line, why)| ((line as isize + tail.lines).max(0) as usize, why));
    c.steps = (meet.steps as i64 + dsteps) as u64;
    c.planned = (meet.planned as i64 + dplanned) as usize;
    // The patches the taken snapshots get, made once for each they had
    // (consecutive ones share theirs).
    let fresh: Rc<Vec<(usize, Known)>> = Rc::new(diff.clone());
    type Patch = Rc<Vec<(usize, Known)>>;
    let mut last: Option<(Patch, Patch)> = None;
    if let Some(r) = &mut c.record {
        for mut s in meet.later.into_iter().skip(j + 1) {
            s.steps = (s.steps as i64 + dsteps) as u64;
            s.planned = (s.planned as i64 + dplanned) as usize;
            s.errors = (s.errors as i64 + derrors) as usize;
            if s.patch.is_empty() {
                s.patch = fresh.clone();
            } else if !diff.is_empty() {
                s.patch = match &last {
                    Some((k, p)) if Rc::ptr_eq(k, &s.patch) => p.clone(),
                    _ => {
                        let mut p: Vec<(usize, Known)> = s
                            .patch
                            .iter()
                            .filter(|(i, _)| !diff.iter().any(|(d, _)| d == i))
                            .cloned()
                            .collect();
                        p.extend(diff.iter().cloned());
                        let p = Rc::new(p);
                        last = Some((s.patch.clone(), p.clone()));
                        p
                    }
                };
            }
            r.snaps.push(s);
        }
    }
    c.recorded(Some(p))
}

impl Checker<'_> {
    /// What a recorded check gives, from where it ended.
    fn recorded(mut self, met: Option<usize>) -> Recorded {
        // The poses no path of this check reached, not yet reset.
        if self.echo.is_none() {
            self.poses
                .resize(self.program.code.len(), PoseSeen::Unreached);
        }
        let fresh = self.fresh.min(self.poses.len());
        self.poses[fresh..].fill(PoseSeen::Unreached);
        let found = std::mem::take(&mut self.errors);
        let mut errors = found.clone();
        errors.sort_by_key(|e| e.span.map(|s| s.start));
        Recorded {
            coverage: Coverage {
                stopped: self.stopped,
                poses: self.poses,
                passes: self.passes,
                clear: self.world.as_ref().and_then(collide::Collide::clear),
            },
            errors,
            found,
            snaps: self.record.map(|r| r.snaps).unwrap_or_default(),
            steps: self.steps,
            planned: self.planned,
            met,
        }
    }

    /// Whether the state before a top-level statement past the edit is the
    /// earlier check's there, but for slots nothing from there on
    /// mentions, and the earlier check's limits and errors from there on
    /// are what this check's would be: then it stops, to take that
    /// check's results over.
    fn meets(&mut self, st: &State) {
        let Some(m) = &mut self.meet else { return };
        if st.pc < m.tail.from || m.met.is_some() {
            return;
        }
        let Ok(j) = m.later.binary_search_by_key(&st.pc, |s| s.pc) else {
            return;
        };
        let old = &m.later[j];
        // The earlier check from there to its end, done by this one: the
        // same limits met, the same cap of errors.
        let (steps, planned) = (
            self.steps as i64 - old.steps as i64,
            self.planned as i64 - old.planned as i64,
        );
        let within = (steps == 0 && planned == 0)
            || (!m.stopped
                && (m.steps as i64 + steps) < self.limit.steps as i64
                && (m.planned as i64 + planned) < self.limit.planned as i64);
        let errors = self.errors.len() + (m.found - old.errors);
        if !within || m.found >= self.cap || errors >= self.cap {
            return;
        }
        let was = old.state();
        if was.pose != st.pose
            || was.guessed != st.guessed
            || was.stack != st.stack
            || was.frames != st.frames
        {
            return;
        }
        let Some(differ) = st.slots.differ(&was.slots, MOST_PATCHED) else {
            return;
        };
        let mentioned = m.mentioned.get_or_insert_with(|| mentions(self.program));
        // The compiler's bound is never below the code's own (every test).
        #[cfg(debug_assertions)]
        for (s, l) in mentions(self.program).into_iter().enumerate() {
            debug_assert!(
                mentioned.get(s).is_none_or(|&b| b >= l),
                "slot {s} mentioned at {l}"
            );
        }
        if differ
            .iter()
            .any(|&s| mentioned.get(s).is_none_or(|&l| l > st.pc))
        {
            return;
        }
        let diff = differ
            .into_iter()
            .map(|s| (s, st.slots.get(s).clone()))
            .collect();
        m.met = Some((j, diff));
    }
}

/// Check a program from a start pose (`None`: unknown, as on a real arm
/// before its journal is read), with what is known of each slot at the
/// start; the first error ends it.
pub fn check(
    program: &Program,
    arm: &Arm,
    start: Option<Steps>,
    slots: Vec<Known>,
    world: Option<&World>,
) -> Result<Coverage, Error> {
    let (coverage, mut errors) = check_all(program, arm, start, slots, 1, world);
    match errors.is_empty() {
        true => Ok(coverage),
        false => Err(errors.remove(0)),
    }
}

impl<'a> Checker<'a> {
    /// A checker that reports up to `cap` errors; `echo`: the echo count
    /// the estimate assumes each ranging hears (`None`: no estimate).
    fn new(program: &'a Program, arm: &'a Arm, cap: usize, echo: Option<u32>) -> Checker<'a> {
        Checker::with_poses(program, arm, cap, echo, false)
    }

    /// As [`Checker::new`]; `later`: the poses are set by the caller (a
    /// resumed check takes the earlier one's).
    fn with_poses(
        program: &'a Program,
        arm: &'a Arm,
        cap: usize,
        echo: Option<u32>,
        later: bool,
    ) -> Checker<'a> {
        let poses = match (echo, later) {
            (None, false) => vec![PoseSeen::Unreached; program.code.len()],
            _ => vec![],
        };
        Checker {
            program,
            arm,
            steps: 0,
            planned: 0,
            forks: Default::default(),
            loops: Default::default(),
            // The estimate reads neither (they were a good part of its
            // memory on a long script, and memory is its time there).
            fresh: poses.len(),
            poses,
            passes: Default::default(),
            stopped: None,
            pose_memo: Default::default(),
            limit: Limit::default(),
            errors: vec![],
            cap,
            echo,
            ended: vec![],
            cut: false,
            world: None,
            record: None,
            meet: None,
            top: {
                let mut top = vec![false; program.code.len()];
                for t in &program.tops {
                    if let Some(a) = top.get_mut(t.pc) {
                        *a = true;
                    }
                }
                top
            },
            behind: 0,
            unpatched: Rc::default(),
            high: 0,
        }
    }
}

/// As [`check`], going on past an error (what the statement would have
/// given becomes unknown, so nothing follows from the error itself) to
/// find up to `cap` errors, in source order.
pub fn check_all(
    program: &Program,
    arm: &Arm,
    start: Option<Steps>,
    slots: Vec<Known>,
    cap: usize,
    world: Option<&World>,
) -> (Coverage, Vec<Error>) {
    check_all_within(program, arm, start, slots, cap, Limit::default(), world)
}

/// As [`check_all`], following at most `limit` (past it, the coverage says
/// where it stopped).
pub fn check_all_within(
    program: &Program,
    arm: &Arm,
    start: Option<Steps>,
    slots: Vec<Known>,
    cap: usize,
    limit: Limit,
    world: Option<&World>,
) -> (Coverage, Vec<Error>) {
    let mut c = Checker::new(program, arm, cap.max(1), None);
    c.world = world.map(|w| collide::Collide::new(arm, w));
    c.limit = limit;
    let first = State::at_start(start, slots);
    c.explore(first);
    let mut errors = std::mem::take(&mut c.errors);
    errors.sort_by_key(|e| e.span.map(|s| s.start));
    (
        Coverage {
            clear: c.world.as_ref().and_then(collide::Collide::clear),
            stopped: c.stopped,
            poses: c.poses,
            passes: c.passes,
        },
        errors,
    )
}

/// The check with the arm's time along every path it follows (`arm check
/// --time`, docs/timing.md): each statement it plans is charged as the
/// host charges it ([`charge`], with the simulator's machine), a search as
/// its whole length. The first error ends it.
pub fn estimate(
    program: &Program,
    arm: &Arm,
    start: Option<Steps>,
    slots: Vec<Known>,
) -> Result<Paths, Error> {
    let mut c = Checker::new(program, arm, 1, farthest_echo(arm));
    let time = PathTime {
        clock: Clock::assumed(&arm.profile.timing),
        speed: Some(arm.profile.default_speed),
        carry: Default::default(),
        trail: None,
        open: false,
    };
    let first = State {
        time: Timed(Some(Box::new(time))),
        ..State::at_start(start, slots)
    };
    c.explore(first);
    if !c.errors.is_empty() {
        return Err(c.errors.remove(0));
    }
    Ok(Paths {
        ended: c.ended,
        stopped: c.stopped,
    })
}

/// The count of an echo from the sensor's farthest distance: the longest
/// reply line a ranging gets.
fn farthest_echo(arm: &Arm) -> Option<u32> {
    let sonar = &arm.profile.sonar;
    let far = arm.profile.geometry.sonar_max_mm;
    let count = (far - sonar.offset_mm) / sonar.slope_mm.max(1e-9);
    Some(count.clamp(1.0, u32::MAX as f64).ceil() as u32)
}

impl Checker<'_> {
    /// A path has ended (`open`: cut short): keep its time.
    fn finish(&mut self, st: &State, open: bool) {
        let Some(t) = &st.time.0 else { return };
        let mut entries = vec![];
        let mut at = t.trail.clone();
        while let Some(e) = at {
            at = e.prev.clone();
            entries.push(e);
        }
        entries.reverse();
        self.ended.push(PathEnd {
            entries,
            end: t.clock.end(),
            open: open || t.open,
        });
    }

    /// Follow every path from a state, until the paths end, the budget is
    /// spent or enough errors are found.
    fn explore(&mut self, first: State) {
        let mut work = vec![first];
        while let Some(mut st) = work.pop() {
            loop {
                if work.is_empty() {
                    self.forget_behind(&st);
                    self.snapshot(&st);
                    if self.meet.as_ref().is_some_and(|m| m.met.is_some()) {
                        return;
                    }
                }
                if self.steps >= self.limit.steps || self.planned >= self.limit.planned {
                    let what = if self.planned >= self.limit.planned {
                        format!("{} planned increments", self.limit.planned)
                    } else {
                        format!("{} instructions", self.limit.steps)
                    };
                    self.stopped = Some((self.program.line_of(st.pc), what));
                    self.finish(&st, true);
                    return;
                }
                self.steps += 1;
                let pc = st.pc;
                self.high = self.high.max(pc + 1);
                let next = match self.step(&mut st) {
                    Ok(next) => next,
                    Err(mut e) => {
                        if let Some(calls) = self.calls(&st) {
                            e.note = Some(match e.note.take() {
                                Some(n) => format!("{n}; {calls}"),
                                None => calls,
                            });
                        }
                        if !self.errors.contains(&e) {
                            self.errors.push(e);
                        }
                        if self.errors.len() >= self.cap {
                            return;
                        }
                        self.recover(pc, &mut st)
                    }
                };
                match next {
                    Next::Go => {}
                    Next::End => {
                        self.finish(&st, false);
                        break;
                    }
                    Next::Fork(mut taken) => {
                        taken.guessed = true;
                        st.guessed = true;
                        // The branch point is the instruction both came from.
                        let fall = std::mem::take(&mut st);
                        let late = fall.time.0.is_some().then(|| fall.clone());
                        self.cut = false;
                        match self.fork(pc, *taken, fall) {
                            Some((a, b)) => {
                                work.push(a);
                                st = b;
                            }
                            None => {
                                // Round a loop the sensors end: how often
                                // it runs is not known.
                                if let (Some(late), true) = (late, self.cut) {
                                    self.finish(&late, true);
                                }
                                break;
                            }
                        }
                    }
                }
            }
        }
    }

    /// On the only path at a top-level statement, outside any call, nothing
    /// before it is reached again (no loop holds it, and a call made from
    /// here on returns past it): the states kept at the loops' heads and
    /// branches behind it are dropped (a script of 20 000 loops kept them
    /// all, hundreds of MB; issue 26).
    fn forget_behind(&mut self, st: &State) {
        let pc = st.pc;
        if pc <= self.behind || !st.frames.is_empty() || self.top.get(pc) != Some(&true) {
            return;
        }
        self.behind = pc;
        let dead = |p: &Place| p.1.first().map_or(p.0 < pc, |&ret| ret <= pc);
        // Kept small: a map's walk costs its capacity.
        if !self.loops.is_empty() {
            self.loops.retain(|p, _| !dead(p));
            if self.loops.capacity() > 4 * self.loops.len() + 64 {
                self.loops.shrink_to_fit();
            }
        }
        if !self.forks.is_empty() {
            self.forks.retain(|p, _| !dead(p));
            if self.forks.capacity() > 4 * self.forks.len() + 64 {
                self.forks.shrink_to_fit();
            }
        }
    }

    /// Keep the state before a top-level statement on the only path.
    fn snapshot(&mut self, st: &State) {
        let Some(r) = &mut self.record else { return };
        // Nothing at or past it followed yet: what follows from it is all
        // this path's.
        if st.pc < self.high
            || r.at.get(st.pc) != Some(&true)
            || !st.frames.is_empty()
            || !st.stack.is_empty()
            || st.time.0.is_some()
            || self.stopped.is_some()
            || r.snaps.last().is_some_and(|s| s.pc >= st.pc)
        {
            return;
        }
        r.snaps.push(Snapshot {
            pc: st.pc,
            state: Box::new(st.clone()),
            steps: self.steps,
            planned: self.planned,
            errors: self.errors.len(),
            patch: self.unpatched.clone(),
            initial: r.initial.clone(),
        });
        self.meets(st);
    }

    /// The calls a state is in, innermost first: `in `lift`, called from
    /// line 24`, so an error in a procedure says which call it is.
    fn calls(&self, st: &State) -> Option<String> {
        let calls = st.frames.iter().rev().map(|f| (f.proc, f.ret));
        self.program.call_note(calls)
    }

    /// After an error at `pc`: go on as if the instruction had given
    /// something unknown (its operands are off the stack already).
    fn recover(&self, pc: usize, st: &mut State) -> Next {
        st.pc = pc + 1;
        let Some(instr) = self.program.code.get(pc) else {
            return Next::End;
        };
        match instr {
            Instr::Neg
            | Instr::Not
            | Instr::Binary(_)
            | Instr::Call(..)
            | Instr::Field(_)
            | Instr::Index
            | Instr::MakeList(_)
            | Instr::MakePoint(_) => {
                st.stack.push(Known::Unknown);
                Next::Go
            }
            // A condition of the wrong kind: either way may follow.
            Instr::JumpIfFalse(t) => {
                let mut taken = st.clone();
                taken.pc = *t;
                Next::Fork(Box::new(taken))
            }
            Instr::JumpIfFalseKeep(t) | Instr::JumpIfTrueKeep(t) => {
                let mut taken = st.clone();
                taken.pc = *t;
                st.pop();
                Next::Fork(Box::new(taken))
            }
            // A bad bound or list: the loop may run or not.
            Instr::ForTest { var, exit, .. } | Instr::ForEach { var, exit, .. } => {
                st.slots.set(*var as usize, Known::Unknown);
                let mut taken = st.clone();
                taken.pc = *exit;
                if let Instr::ForEach { index, .. } = instr {
                    st.slots.set(*index as usize, Known::Unknown);
                }
                Next::Fork(Box::new(taken))
            }
            // Calls nested too deep: the run stops there.
            Instr::CallProc(..) => Next::End,
            Instr::Act(a) => {
                st.forget(a.may_move(&self.arm.roles()));
                if let Some(b) = a.bind() {
                    st.slots.set(b as usize, Known::Unknown);
                }
                match a.on_miss() {
                    Some(t) => {
                        let mut taken = st.clone();
                        taken.pc = t;
                        Next::Fork(Box::new(taken))
                    }
                    None => Next::Go,
                }
            }
            Instr::Push(_)
            | Instr::Load(_)
            | Instr::Store(_)
            | Instr::Pop
            | Instr::CallRhai(..)
            | Instr::Rhai(_)
            | Instr::Defined(_)
            | Instr::Sense(_)
            | Instr::Pose
            | Instr::Jump(_)
            | Instr::Def { .. }
            | Instr::Return
            | Instr::Print(_)
            | Instr::Report(_)
            | Instr::Fail
            | Instr::Halt => Next::Go,
        }
    }

    /// Both ways from an undecided branch, or `None` if this state adds
    /// nothing to what was followed from there already.
    fn fork(&mut self, at: usize, taken: State, fall: State) -> Option<(State, State)> {
        let point = self.forks.entry(place(at, &fall)).or_default();
        point.passes += 1;
        if point.passes <= EXACT_FORKS {
            if point.exact.contains(&fall) && point.exact.contains(&taken) {
                return None;
            }
            point.exact.push(fall.clone());
            point.exact.push(taken.clone());
            return Some((taken, fall));
        }
        let joined = |old: &Option<State>, new: &State| match old {
            None => Some(new.clone()),
            Some(old) => old.join(new),
        };
        // From here on a path that ends is cut short (passes of a loop the
        // sensors end): its time is a part.
        self.cut = true;
        let (Some(t), Some(f)) = (joined(&point.taken, &taken), joined(&point.fall, &fall)) else {
            return None;
        };
        if point.taken.as_ref().is_some_and(|o| same(o, &t))
            && point.fall.as_ref().is_some_and(|o| same(o, &f))
        {
            return None;
        }
        point.taken = Some(t.clone());
        point.fall = Some(f.clone());
        // Joined: passes of a loop the sensors end, counted no further.
        let open = |mut s: State| {
            if let Some(time) = &mut s.time.0 {
                time.open = true;
            }
            s
        };
        Some((open(t), open(f)))
    }

    fn error(&self, pc: usize, p: Problem) -> Error {
        self.program.error_at(pc, p, Phase::Script)
    }

    fn step(&mut self, st: &mut State) -> Result<Next, Error> {
        let pc = st.pc;
        let Some(instr) = self.program.code.get(pc) else {
            return Ok(Next::End);
        };
        if pc >= self.fresh && pc < self.poses.len() {
            self.poses[self.fresh..pc].fill(PoseSeen::Unreached);
            self.fresh = pc + 1;
            self.poses[pc] = PoseSeen::Unreached;
        }
        if let Some(p) = self.poses.get_mut(pc) {
            p.join(&st.pose);
        }
        st.pc += 1;
        // The run's host waits for the arm here (the VM settles), so the
        // estimate's clock does too.
        if !instr.keeps_arm_unobserved()
            && let Some(t) = st.time.0.as_mut()
        {
            t.clock.settle();
            t.carry.rest();
        }
        // Apply an operation to known values; an error with known operands
        // is one the run would meet here.
        let apply = |this: &Self, r: Result<Value, Problem>| -> Result<Known, Error> {
            r.map(Known::Is).map_err(|p| this.error(pc, p))
        };
        match instr {
            Instr::Push(v) => st.stack.push(Known::Is(v.clone())),
            Instr::Load(s) => st.stack.push(st.slots.get(*s as usize).clone()),
            Instr::Store(s) => {
                let v = st.pop();
                st.slots.set(*s as usize, v);
            }
            Instr::Pop => {
                st.pop();
            }
            Instr::Neg | Instr::Not => {
                let v = match st.pop() {
                    Known::Is(v) if matches!(instr, Instr::Neg) => apply(self, ops::neg(&v))?,
                    Known::Is(v) => apply(self, ops::not(&v))?,
                    Known::Unknown => Known::Unknown,
                };
                st.stack.push(v);
            }
            Instr::Binary(op) => {
                let b = st.pop();
                let a = st.pop();
                let v = match (a, b) {
                    (Known::Is(a), Known::Is(b)) => {
                        // Comparing or joining whole values is work too.
                        self.steps = self.steps.saturating_add(a.cost() + b.cost());
                        apply(self, ops::binary(*op, &a, &b))?
                    }
                    _ => Known::Unknown,
                };
                st.stack.push(v);
            }
            Instr::Call(f, n) => {
                let args = split(st, *n as usize);
                let v = match known_all(args) {
                    Some(args) => apply(self, ops::builtin(*f, &args))?,
                    None => Known::Unknown,
                };
                st.stack.push(v);
            }
            Instr::CallRhai(_, n) => {
                split(st, *n as usize);
                st.stack.push(Known::Unknown);
                // Rhai may move the arm (`arm("…")`).
                st.forget(self.arm.roles().all);
                rhai_time(pc, st);
            }
            Instr::Rhai(idx) => {
                if let Some(chunk) = self.program.rhai.get(*idx) {
                    for s in &chunk.vars {
                        st.slots.set(*s as usize, Known::Unknown);
                    }
                }
                st.forget(self.arm.roles().all);
                rhai_time(pc, st);
            }
            Instr::Field(f) => {
                let v = match st.pop() {
                    Known::Is(v) => apply(self, ops::field(&v, f))?,
                    Known::Unknown => Known::Unknown,
                };
                st.stack.push(v);
            }
            Instr::Index => {
                let i = st.pop();
                let v = st.pop();
                let r = match (v, i) {
                    (Known::Is(v), Known::Is(i)) => apply(self, ops::index(&v, &i))?,
                    _ => Known::Unknown,
                };
                st.stack.push(r);
            }
            Instr::MakeList(n) => {
                let items = split(st, *n as usize);
                let v = match known_all(items) {
                    Some(items) => {
                        let (list, work) = ops::make_list(items).map_err(|p| self.error(pc, p))?;
                        self.steps = self.steps.saturating_add(work);
                        Known::Is(list)
                    }
                    None => Known::Unknown,
                };
                st.stack.push(v);
            }
            Instr::Defined(s) => {
                let d = match st.slots.get(*s as usize) {
                    Known::Is(v) => Known::Is(Value::Bool(*v != Value::Nil)),
                    Known::Unknown => Known::Unknown,
                };
                st.stack.push(d);
            }
            Instr::Sense(_) => {
                st.stack.push(Known::Unknown);
                // The run reads the sensors here (the host waits for the arm).
                let guessed = st.guessed;
                if let Some(t) = &mut st.time.0 {
                    let before = t.clock.end();
                    t.clock.sense();
                    let s = t.clock.end() - before;
                    t.push(pc, s, Mark::Exact, "", guessed);
                }
            }
            Instr::MakePoint(names) => {
                let vals = split(st, names.len());
                let v = match known_all(vals) {
                    Some(vals) if vals.len() == names.len() => {
                        apply(self, super::instr::make_point(self.arm, names, &vals))?
                    }
                    _ => Known::Unknown,
                };
                st.stack.push(v);
            }
            Instr::Pose => {
                let v = match st.counters() {
                    Some(c) => Known::Is(self.pose_memo.value(self.arm, c)),
                    None => Known::Unknown,
                };
                st.stack.push(v);
            }
            Instr::Jump(t) => {
                st.pc = *t;
                if *t <= pc {
                    let seen = self.loops.entry(place(*t, st)).or_default();
                    if seen.iter().any(|s| same(s, st)) {
                        // Round the loop to where it was: nothing new from here.
                        if let Some(time) = &mut st.time.0 {
                            time.open = true;
                        }
                        return Ok(Next::End);
                    }
                    if seen.len() == LOOP_MEMORY {
                        seen.remove(0);
                    }
                    // Compared without their time (`same`): kept without it.
                    seen.push(st.without_time());
                }
            }
            Instr::JumpIfFalse(t) => match st.pop() {
                Known::Is(v) => {
                    if !ops::truthy(&v).map_err(|p| self.error(pc, p))? {
                        st.pc = *t;
                    }
                }
                Known::Unknown => {
                    let mut taken = st.clone();
                    taken.pc = *t;
                    return Ok(Next::Fork(Box::new(taken)));
                }
            },
            Instr::JumpIfFalseKeep(t) | Instr::JumpIfTrueKeep(t) => {
                let want = matches!(instr, Instr::JumpIfTrueKeep(_));
                match st.stack.last().cloned().unwrap_or(Known::Is(Value::Nil)) {
                    Known::Is(v) => {
                        if ops::truthy(&v).map_err(|p| self.error(pc, p))? == want {
                            st.pc = *t;
                        } else {
                            st.pop();
                        }
                    }
                    Known::Unknown => {
                        let mut taken = st.clone();
                        taken.pc = *t;
                        st.pop();
                        return Ok(Next::Fork(Box::new(taken)));
                    }
                }
            }
            Instr::ForTest {
                var,
                end,
                step,
                exit,
            } => {
                let s = &st.slots;
                match (
                    s.get(*var as usize),
                    s.get(*end as usize),
                    s.get(*step as usize),
                ) {
                    (Known::Is(v), Known::Is(e), Known::Is(stp)) => {
                        if !for_continues(v, e, stp).map_err(|p| self.error(pc, p))? {
                            st.pc = *exit;
                        }
                    }
                    _ => {
                        let mut taken = st.clone();
                        taken.pc = *exit;
                        return Ok(Next::Fork(Box::new(taken)));
                    }
                }
            }
            Instr::ForEach {
                var,
                list,
                index,
                exit,
            } => match (st.slots.get(*list as usize), st.slots.get(*index as usize)) {
                (Known::Is(l), Known::Is(i)) => {
                    match for_item(l, i).map_err(|p| self.error(pc, p))? {
                        Some((v, i)) => {
                            st.slots.set(*var as usize, Known::Is(v));
                            st.slots.set(*index as usize, Known::Is(i));
                        }
                        None => st.pc = *exit,
                    }
                }
                _ => {
                    let mut taken = st.clone();
                    taken.pc = *exit;
                    st.slots.set(*var as usize, Known::Unknown);
                    st.slots.set(*index as usize, Known::Unknown);
                    return Ok(Next::Fork(Box::new(taken)));
                }
            },
            Instr::Def { end, .. } => st.pc = *end,
            Instr::CallProc(p, n) => {
                let args = split(st, *n as usize);
                let Some(info) = self.program.procs.get(*p as usize) else {
                    return Ok(Next::End);
                };
                if st.frames.len() >= MAX_CALL_DEPTH {
                    if st.guessed {
                        // How deep it goes depends on what the run senses.
                        if self.stopped.is_none() {
                            self.stopped = Some((
                                self.program.line_of(pc),
                                format!("calls nested {MAX_CALL_DEPTH} deep"),
                            ));
                        }
                        return Ok(Next::End);
                    }
                    return Err(self.error(pc, too_deep(&info.name)));
                }
                let saved = info
                    .locals
                    .clone()
                    .map(|s| st.slots.replace(s as usize, Known::Is(Value::Nil)))
                    .collect();
                for (s, v) in info.params.iter().zip(args) {
                    st.slots.set(*s as usize, v);
                }
                st.frames.push(Frame {
                    ret: pc + 1,
                    proc: *p,
                    saved,
                });
                st.pc = info.entry;
            }
            Instr::Return => {
                let v = st.pop();
                let Some(f) = st.frames.pop() else {
                    return Ok(Next::End);
                };
                if let Some(info) = self.program.procs.get(f.proc as usize) {
                    for (s, old) in info.locals.clone().zip(f.saved) {
                        st.slots.set(s as usize, old);
                    }
                }
                st.stack.push(v);
                st.pc = f.ret;
            }
            Instr::Print(n) => {
                split(st, *n as usize);
            }
            Instr::Report(_) => {
                st.pop();
            }
            Instr::Act(a) => return self.act(pc, a, st),
            Instr::Fail | Instr::Halt => return Ok(Next::End),
        }
        Ok(Next::Go)
    }

    /// A statement of the table, from what the check knows.
    fn act(&mut self, pc: usize, a: &Action, st: &mut State) -> Result<Next, Error> {
        let mut vals = Vec::with_capacity(4);
        for o in a.operands() {
            let v = match o.arg {
                super::instr::Arg::Const(v) => Some(v),
                super::instr::Arg::Var(s) => match st.slots.get(s as usize) {
                    Known::Is(v) => {
                        let n = ops::number(v, || self.program.operand(s, o.what));
                        Some(n.map_err(|p| self.error(pc, p))?)
                    }
                    Known::Unknown => None,
                },
            };
            vals.push(v);
        }
        let vals: Option<Vec<f64>> = vals.into_iter().collect();
        let kin = |this: &Self, e| {
            let (_, p) = describe(&MotionError::Kin(e));
            this.error(pc, p)
        };
        // What the statement does to the pose, on each way it can end (their
        // times are set below, from the statement's charge).
        let mut end = st.without_time();
        let mut planned: Option<Plan> = None;
        // The time of a plan from where the check knows every motor it moves.
        let mut timed = false;
        match &vals {
            Some(vals) => {
                let op = a
                    .op(vals, &self.arm.profile)
                    .map_err(|p| self.error(pc, p))?;
                let known = Motors::known(&st.pose);
                let roles = self.arm.roles();
                if op.reads(&roles).is_subset(known) {
                    let from = Steps(st.pose.map(|k| k.unwrap_or(0)));
                    let plan = motion::plan(self.arm, &from, &op).map_err(|e| kin(self, e))?;
                    let followed = self.follow_in_world(pc, &st.pose, &plan)?;
                    timed = op.sets(&roles).is_subset(known);
                    self.planned += plan.size();
                    // Followed to its end, its simulator counted it.
                    let to = followed.unwrap_or_else(|| plan.end(&from));
                    let sets = op.sets(&roles);
                    for (m, k) in end.pose.iter_mut().enumerate() {
                        if k.is_some() || sets.contains(m) {
                            *k = Some(to[m]);
                        }
                    }
                    planned = Some(plan);
                } else {
                    op.check_targets(self.arm).map_err(|e| kin(self, e))?;
                    end.forget(a.may_move(&self.arm.roles()));
                }
            }
            None => end.forget(a.may_move(&self.arm.roles())),
        }
        // A condition met stops the move anywhere along it.
        let mut found = end.clone();
        match &planned {
            Some(p) if p.guarded() => found.forget(p.moves()),
            Some(_) => {}
            None => found.forget(a.may_move(&self.arm.roles())),
        }
        if let Some(t) = &st.time.0 {
            let mut t = (**t).clone();
            let why = match (&vals, timed) {
                (None, _) => "its operands are known only when it runs",
                (Some(_), false) => "where the arm stands is known only when it runs",
                _ => "",
            };
            let plan = planned.as_ref().filter(|_| timed);
            self.charge_act(&mut t, pc, a, plan, why, st.guessed);
            // Found or not, a search's time is at most its whole length.
            found.time = Timed(Some(Box::new(t.clone())));
            end.time = Timed(Some(Box::new(t)));
        }
        let bind = |s: &mut State, v: Known| {
            if let Some(b) = a.bind() {
                s.slots.set(b as usize, v);
            }
        };
        if self.echo.is_none() {
            self.passes.entry(pc).or_default().add(
                &st.pose,
                &found.pose,
                planned.as_ref().is_some_and(Plan::guarded),
            );
        }
        Ok(match a {
            Action::Line { guard, on_miss, .. } => {
                // Its value only where a name takes it: a map of a dozen
                // entries for every line was most of the allocator's work.
                let outcome = match (&planned, found.counters(), a.bind()) {
                    (Some(p), Some(c), Some(_)) if guard.is_none() => {
                        Known::Is(Value::from(&LineOutcome {
                            found: false,
                            increments: p.size() as u64,
                            pose: PoseInfo::at(self.arm, &c),
                            edge: None,
                        }))
                    }
                    _ => Known::Unknown,
                };
                bind(&mut found, outcome);
                if guard.is_none() {
                    *st = found;
                    return Ok(Next::Go);
                }
                bind(&mut end, Known::Unknown);
                // A search already at the edge sends nothing and cannot find:
                // only its `else` follows (or the run stops there).
                if matches!(&planned, Some(Plan::Line { increments, .. }) if increments.is_empty())
                {
                    return Ok(match on_miss {
                        Some(t) => {
                            *st = end;
                            st.pc = *t;
                            Next::Go
                        }
                        None => Next::End,
                    });
                }
                match on_miss {
                    // Not found: the whole line was travelled, to its bound or
                    // the edge. That way, whose pose is known, is followed
                    // first; the found way (the pose partly unknown) after.
                    Some(t) => {
                        end.pc = *t;
                        *st = end;
                        Next::Fork(Box::new(found))
                    }
                    // Not found without `else`: the run stops there.
                    None => {
                        *st = found;
                        Next::Go
                    }
                }
            }
            // Closed without the switches: the run stops there.
            Action::Grip(Grip::Close { .. }) => {
                *st = found;
                Next::Go
            }
            Action::Sweep { .. } | Action::Range { .. } => {
                bind(&mut found, Known::Unknown);
                *st = found;
                Next::Go
            }
            Action::Home
            | Action::Joints { .. }
            | Action::Move { .. }
            | Action::Turn { .. }
            | Action::Grip(Grip::Open | Grip::Width(_))
            | Action::Speed(_)
            | Action::Temperature(_)
            | Action::Wait(_) => {
                *st = found;
                Next::Go
            }
        })
    }
}

impl Checker<'_> {
    /// Charge a statement's time to a path: its plan in full, as the
    /// host sends it; unknown without a plan (`why`) or a speed.
    fn charge_act(
        &self,
        t: &mut PathTime,
        pc: usize,
        a: &Action,
        plan: Option<&Plan>,
        why: &'static str,
        guessed: bool,
    ) {
        let Some(plan) = plan else {
            return match a {
                // A setting takes no time, whatever it sets.
                Action::Speed(_) => {
                    t.speed = None;
                    t.push(
                        pc,
                        0.0,
                        Mark::Exact,
                        "the speed it sets is known only when it runs",
                        guessed,
                    );
                }
                Action::Temperature(_) => t.push(pc, 0.0, Mark::Exact, "", guessed),
                Action::Home
                | Action::Joints { .. }
                | Action::Move { .. }
                | Action::Line { .. }
                | Action::Turn { .. }
                | Action::Grip(_)
                | Action::Sweep { .. }
                | Action::Range { .. }
                | Action::Wait(_) => t.unknown(pc, why, guessed),
            };
        };
        let speed = match (t.speed, plan) {
            (_, Plan::Speed(s)) => {
                t.speed = Some(*s);
                *s
            }
            (Some(s), _) => s,
            (None, p) => match p {
                // Step commands carry the speed: their time depends on it.
                Plan::Ptp(_) | Plan::Line { .. } | Plan::GripClose { .. } | Plan::Sweep(_) => {
                    return t.unknown(pc, "the speed is known only when it runs", guessed);
                }
                // These send no step command: `charge` never reads the speed.
                Plan::Range | Plan::Temperature(_) | Plan::Wait(_) | Plan::Speed(_) => 0,
            },
        };
        let how = Charging {
            speed,
            max_steps: None,
            // As the host: ahead where the clock's link has a queue.
            ahead: t.clock.link().window > 1,
            echo: self.echo,
            ramp: crate::motion::ramp::Ramp::of(&self.arm.profile.motion, t.clock.link().step_rate),
        };
        let mut before = t.clock.end();
        let mut silent = (rangings(plan) > 0).then(|| t.clock.clone());
        if let Some((prev, start)) =
            crate::motion::charge::charge_carried(&mut t.clock, plan, &how, &mut t.carry)
        {
            // The speed carried out of the statement before changed its time.
            before = start;
            if let Some(last) = t.trail.take() {
                t.trail = Some(Rc::new(Entry {
                    pc: last.pc,
                    seconds: prev,
                    mark: last.mark,
                    why: last.why,
                    no_echo: last.no_echo,
                    rangings: last.rangings,
                    guessed: last.guessed,
                    prev: last.prev.clone(),
                }));
            }
        }
        let seconds = t.clock.end() - before;
        let (mark, why) = match plan {
            Plan::Line {
                guard: Some(_),
                increments,
                edge,
            } if !increments.is_empty() => match edge {
                Some(_) => (Mark::AtMost, "a search: as far as the arm can go"),
                None => (Mark::AtMost, "a search: its whole length"),
            },
            Plan::GripClose { steps, .. } if *steps != Steps::ZERO => {
                (Mark::AtMost, "closing all the way")
            }
            // An unguarded line, or a search that sends nothing.
            Plan::Line { .. }
            // The fingers are closed already: only the sensors are read.
            | Plan::GripClose { .. }
            | Plan::Ptp(_)
            | Plan::Sweep(_)
            | Plan::Range
            | Plan::Speed(_)
            | Plan::Temperature(_)
            | Plan::Wait(_) => (Mark::Exact, ""),
        };
        t.push(pc, seconds, mark, why, guessed);
        if let (Some(c), Some(last)) = (&mut silent, &mut t.trail) {
            charge(c, plan, &Charging { echo: None, ..how });
            let more = (c.end() - t.clock.end()).max(0.0);
            if let Some(e) = Rc::get_mut(last) {
                e.no_echo = more;
                e.rangings = rangings(plan);
            }
        }
    }
}

/// How many ultrasonic rangings a plan makes.
fn rangings(plan: &Plan) -> usize {
    match plan {
        Plan::Sweep(turns) => turns.len(),
        Plan::Range => 1,
        Plan::Ptp(_)
        | Plan::Line { .. }
        | Plan::GripClose { .. }
        | Plan::Speed(_)
        | Plan::Temperature(_)
        | Plan::Wait(_) => 0,
    }
}

impl Checker<'_> {
    /// A motion followed in the world the check was given: a collision it
    /// certainly meets is the run's error (A015), found before anything moves;
    /// else where it ends when it was followed to its end.
    fn follow_in_world(
        &mut self,
        pc: usize,
        pose: &[Option<i64>; MAX_MOTORS],
        plan: &Plan,
    ) -> Result<Option<Steps>, Error> {
        let met = match self.world.as_mut().map(|w| w.meets(pose, plan)) {
            None => return Ok(None),
            Some(Ok(end)) => return Ok(end),
            Some(Err(met)) => met,
        };
        let fail = MotionError::Machine(crate::machine::MachineError::Collision {
            message: met.message,
            made: Steps::ZERO,
        });
        let (_, problem) = describe(&fail);
        let mut e = self.error(pc, problem);
        e.note = Some(format!(
            "found by the check, before anything moved: the arm would stop at {}",
            self.arm.where_text(&met.at)
        ));
        Err(e)
    }
}

/// Rhai ran (or may have): what it did to the arm's time and speed is not
/// known.
fn rhai_time(pc: usize, st: &mut State) {
    let guessed = st.guessed;
    if let Some(t) = &mut st.time.0 {
        t.speed = None;
        t.unknown(pc, "Rhai: it may move the arm", guessed);
    }
}

/// Pop `n` values, in order.
fn split(st: &mut State, n: usize) -> Vec<Known> {
    let at = st.stack.len().saturating_sub(n);
    st.stack.split_off(at)
}

/// The values, if every one is known.
fn known_all(items: Vec<Known>) -> Option<Vec<Value>> {
    items
        .into_iter()
        .map(|k| match k {
            Known::Is(v) => Some(v),
            Known::Unknown => None,
        })
        .collect()
}
