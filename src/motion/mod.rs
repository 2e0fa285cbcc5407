//! The motion layer, armscript's toolhead: every motion a script asks for —
//! from the whole-program check or from the run, from `.arm` or from Rhai —
//! is an [`Op`], turned into step commands by the one [`plan`] function, so
//! the check and the run can never disagree about a limit, a reach or a
//! straight line. [`host::Host`] sends the planned commands to a machine and
//! records them; [`results`] are the typed outcomes; [`sweep`] analyses a
//! sweep's profile; [`errors`] maps a motion failure to an error code;
//! [`live`] keeps a simulated run in step with the arm's clock.

pub mod charge;
pub mod errors;
pub mod host;
pub mod live;
pub mod ramp;
pub mod record;
pub mod results;
pub mod sweep;

pub use crate::kinematics::Motors;
use crate::kinematics::line::{Axis, Extent, LineSpec};
use crate::kinematics::{Arm, JointTarget, KinError, MotorRoles, Steps, ToolTarget};
use crate::machine::Cond;

/// Most increments one straight move may plan (the table's `count=` limit;
/// a `to=` or `max=` bound is held to the same).
pub const MAX_INCREMENTS: u64 = 100_000;
/// Most readings one sweep may take.
pub const MAX_READINGS: usize = 100_000;

/// How far a straight move goes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LineBound {
    /// This many increments.
    Count(u64),
    /// At most this far, mm, from where the wrist is.
    Max(f64),
    /// Until the moving coordinate reaches this value.
    To(f64),
    /// No bound: as far as the arm can go along the line (a guarded
    /// search only; see [`plan`]).
    Edge,
}

/// What the gripper does.
#[derive(Debug, Clone, PartialEq)]
pub enum GripOp {
    Open,
    /// Set the opening, mm.
    Width(f64),
    /// Close until the condition holds, at most `max` steps.
    Close {
        until: Cond,
        max: Option<u64>,
    },
}

/// One motion or machine operation, its operands evaluated.
#[derive(Debug, Clone, PartialEq)]
pub enum Op {
    Home,
    Joints(JointTarget),
    /// Point to point to a tool position (`relative`: `x`, `z` are
    /// offsets from where it is), the hand's pitch and roll kept unless
    /// given.
    Move {
        x: f64,
        z: f64,
        waist: Option<f64>,
        pitch: Option<f64>,
        roll: Option<f64>,
        relative: bool,
    },
    /// A straight line; `at` is the held coordinate (`None`: where it is).
    Line {
        axis: Axis,
        at: Option<f64>,
        d: f64,
        bound: LineBound,
        guard: Option<Cond>,
    },
    Turn {
        angle: f64,
        relative: bool,
    },
    Grip(GripOp),
    /// Turn the waist in steps, ranging at each angle.
    Sweep {
        from: f64,
        to: f64,
        step: f64,
    },
    Range,
    Speed(u32),
    Temperature(f64),
    /// Dwell, seconds: no motion; real time on a board, none on the simulator.
    Wait(f64),
}

/// What an [`Op`] becomes: the step commands to send.
#[derive(Debug, Clone, PartialEq)]
pub enum Plan {
    /// One point-to-point command (nothing is sent when it is all zero).
    Ptp(Steps),
    /// The increments of a straight line, each one command. `edge`: a
    /// guarded line stops short of its bound where the arm can go no
    /// further, and this is why the next increment failed. Shared, not
    /// copied: the check's plan is the run's, and the check's answers in
    /// the world refer to it ([`crate::machine::sim::Clear`]).
    Line {
        increments: std::rc::Rc<[Steps]>,
        guard: Option<Cond>,
        edge: Option<KinError>,
    },
    /// One closing command of the gripper, stopped by the condition
    /// (zero steps: the fingers are closed already; only the sensors are read).
    GripClose {
        steps: Steps,
        until: Cond,
    },
    /// Before each reading, the waist's command (possibly all zero) and the angle.
    Sweep(Vec<(f64, Steps)>),
    Range,
    Speed(u32),
    Temperature(f64),
    /// Dwell, seconds: no motion; real time on a board, none on the simulator.
    Wait(f64),
}

impl Op {
    /// The motors whose counters planning it reads: with these known, the
    /// check can plan it exactly, whatever the others are.
    pub fn reads(&self, r: &MotorRoles) -> Motors {
        match self {
            Op::Home
            | Op::Sweep { .. }
            | Op::Range
            | Op::Speed(_)
            | Op::Temperature(_)
            | Op::Wait(_) => Motors::NONE,
            Op::Grip(GripOp::Open | GripOp::Width(_)) => Motors::NONE,
            Op::Grip(GripOp::Close { .. }) => r.grip,
            Op::Turn { relative, .. } => {
                if *relative {
                    r.turn
                } else {
                    Motors::NONE
                }
            }
            // Joint moves keep the hand's pitch and roll from where it is,
            // and keep the joints they do not name.
            Op::Joints(t) => {
                if t.get(0).is_none() {
                    r.arm.with(r.turn)
                } else {
                    r.arm
                }
            }
            Op::Move { waist, .. } => {
                if waist.is_none() {
                    r.arm.with(r.turn)
                } else {
                    r.arm
                }
            }
            Op::Line { .. } => r.arm,
        }
    }

    /// The motors it sets to a value that does not depend on where they were.
    pub fn sets(&self, r: &MotorRoles) -> Motors {
        match self {
            Op::Home => r.all,
            Op::Sweep { .. } => r.turn,
            Op::Turn { relative, .. } => {
                if *relative {
                    Motors::NONE
                } else {
                    r.turn
                }
            }
            Op::Grip(GripOp::Open | GripOp::Width(_)) => r.grip,
            Op::Joints(t) => {
                if t.get(0).is_some() {
                    r.turn
                } else {
                    Motors::NONE
                }
            }
            Op::Move { waist, .. } => {
                if waist.is_some() {
                    r.turn
                } else {
                    Motors::NONE
                }
            }
            Op::Grip(GripOp::Close { .. })
            | Op::Line { .. }
            | Op::Range
            | Op::Speed(_)
            | Op::Temperature(_)
            | Op::Wait(_) => Motors::NONE,
        }
    }

    /// Check what can be checked without a start pose: targets given as
    /// absolute joint angles, positions or openings. The check uses it where
    /// it cannot [`plan`] (the arm's pose is not known there).
    pub fn check_targets(&self, arm: &Arm) -> Result<(), KinError> {
        let joints = arm.joints();
        let limit = |j: usize, v: f64| {
            let info = &joints[j];
            if !v.is_finite() || !crate::profile::Range(info.min, info.max).contains(v) {
                return Err(KinError::JointLimit {
                    joint: crate::kinematics::Joint::named(info.name),
                    value: v,
                    min: info.min,
                    max: info.max,
                });
            }
            Ok(())
        };
        match self {
            Op::Joints(t) => t.named().try_for_each(|(j, v)| limit(j, v)),
            Op::Move {
                relative: true,
                waist,
                ..
            // `waist=` is the bearing, the first joint's angle or its
            // negative: the kinematics turns it into the joint's.
            } => waist.map_or(Ok(()), |w| arm.waist_move(&Steps::ZERO, w).map(|_| ())),
            Op::Move {
                x,
                z,
                waist,
                pitch,
                roll,
                relative: false,
            } => arm.kinematics().check_tool_target(&ToolTarget {
                x: *x,
                z: *z,
                bearing: *waist,
                pitch: *pitch,
                roll: *roll,
            }),
            Op::Turn {
                angle,
                relative: false,
            } => arm.waist_move(&Steps::ZERO, *angle).map(|_| ()),
            Op::Sweep { from, to, .. } => {
                arm.waist_move(&Steps::ZERO, *from)?;
                arm.waist_move(&Steps::ZERO, *to).map(|_| ())
            }
            Op::Grip(GripOp::Width(mm)) => arm.grip_move(&Steps::ZERO, *mm).map(|_| ()),
            Op::Home
            | Op::Line { .. }
            | Op::Turn { .. }
            | Op::Grip(_)
            | Op::Range
            | Op::Speed(_)
            | Op::Temperature(_)
            | Op::Wait(_) => Ok(()),
        }
    }
}

/// Readings of a sweep from `from` to `to` in steps of `step`, less one.
pub fn sweep_steps(from: f64, to: f64, step: f64) -> usize {
    ((to - from).abs() / step + 1e-9).floor() as usize
}

/// Plan an operation from the step counters `from`: every limit, reach and
/// straight-line check happens here, for the check and for the run alike.
/// A line is planned whole, so a path that would fail never starts. A
/// guarded line (a search) is planned up to its bound or to the edge of
/// what the arm can do along it, whichever comes first: the increment that
/// would fail is not planned, and the plan says why ([`Plan::Line`]'s
/// `edge`). An unguarded line must reach its bound.
pub fn plan(arm: &Arm, from: &Steps, op: &Op) -> Result<Plan, KinError> {
    if let Op::Line { bound, .. } = op
        && !matches!(bound, LineBound::Count(n) if *n < REMEMBERED_FROM)
    {
        return plan_line_once(arm, from, op);
    }
    plan_anew(arm, from, op)
}

/// Lines of at least this many increments are remembered: planning a
/// shorter one costs less than finding it.
const REMEMBERED_FROM: u64 = 16;
/// Lines remembered at once, and their increments in all (4 MiB of a
/// thread's memory at most).
const REMEMBERED: usize = 32;
const REMEMBERED_INCREMENTS: usize = 1 << 16;

/// A line planned, by what it was planned from: the profile (an arm is
/// made from its profile alone), the counters and the op (to the bit:
/// [`same_line`]).
struct Remembered {
    profile: crate::profile::Profile,
    from: Steps,
    op: Op,
    plan: Plan,
}

/// Whether `a` and `b` are the same line to every float's bit: `==` takes
/// -0.0 for 0.0, and a plan may tell them apart. Other ops are never the
/// same (only lines are remembered).
fn same_line(a: &Op, b: &Op) -> bool {
    let bits = |op: &Op| match op {
        Op::Line { at, d, bound, .. } => Some([
            at.map_or(0, f64::to_bits),
            d.to_bits(),
            match bound {
                LineBound::Max(v) | LineBound::To(v) => v.to_bits(),
                LineBound::Count(_) | LineBound::Edge => 0,
            },
        ]),
        _ => None,
    };
    a == b && matches!((bits(a), bits(b)), (Some(x), Some(y)) if x == y)
}

thread_local! {
    static LINES: std::cell::RefCell<std::collections::VecDeque<Remembered>> =
        const { std::cell::RefCell::new(std::collections::VecDeque::new()) };
}

/// A straight line planned once: the check plans every line it can from a
/// known pose, and the run plans it again from the same counters (the
/// same arm, the same op), so the run takes the check's plan. `plan` is a
/// pure function of these, so the plan taken is the one it would make.
fn plan_line_once(arm: &Arm, from: &Steps, op: &Op) -> Result<Plan, KinError> {
    let found = LINES.with(|l| {
        l.borrow()
            .iter()
            .find(|r| r.from == *from && same_line(&r.op, op) && r.profile == arm.profile)
            .map(|r| r.plan.clone())
    });
    if let Some(p) = found {
        return Ok(p);
    }
    let p = plan_anew(arm, from, op)?;
    if p.size() <= REMEMBERED_INCREMENTS {
        LINES.with(|l| {
            let mut l = l.borrow_mut();
            let mut total = p.size();
            // The newest first; the oldest forgotten past either bound.
            let keep = l
                .iter()
                .rev()
                .take_while(|r| {
                    total += r.plan.size();
                    total <= REMEMBERED_INCREMENTS
                })
                .count()
                .min(REMEMBERED - 1);
            let drop = l.len() - keep;
            l.drain(..drop);
            l.push_back(Remembered {
                profile: arm.profile.clone(),
                from: *from,
                op: op.clone(),
                plan: p.clone(),
            });
        });
    }
    Ok(p)
}

/// [`plan`] without remembering: every op planned from scratch.
pub fn plan_anew(arm: &Arm, from: &Steps, op: &Op) -> Result<Plan, KinError> {
    Ok(match op {
        Op::Home => Plan::Ptp(from.to(&Steps::ZERO)),
        Op::Joints(t) => Plan::Ptp(arm.joint_move(from, t)?),
        Op::Move {
            x,
            z,
            waist,
            pitch,
            roll,
            relative,
        } => {
            let (x, z) = if *relative {
                let p = arm.pose(from);
                (p.x + x, p.z + z)
            } else {
                (*x, *z)
            };
            let t = ToolTarget {
                x,
                z,
                bearing: *waist,
                pitch: *pitch,
                roll: *roll,
            };
            Plan::Ptp(arm.tool_move(from, &t)?)
        }
        Op::Turn { angle, relative } => {
            let target = if *relative {
                arm.pose(from).bearing + angle
            } else {
                *angle
            };
            Plan::Ptp(arm.waist_move(from, target)?)
        }
        Op::Line {
            axis,
            at,
            d,
            bound,
            guard,
        } => {
            let pose = arm.pose(from);
            let (held, moving) = match axis {
                Axis::Horizontal => (pose.z, pose.x),
                Axis::Vertical => (pose.x, pose.z),
            };
            let extent = match *bound {
                LineBound::Count(n) => Extent::Count(n),
                LineBound::Max(m) => Extent::To(moving + m * d.signum()),
                LineBound::To(t) => Extent::To(t),
                LineBound::Edge if guard.is_some() => Extent::Edge,
                LineBound::Edge => {
                    return Err(KinError::Invalid(
                        "a straight move without `until` needs a travel bound".into(),
                    ));
                }
            };
            let spec = LineSpec {
                axis: *axis,
                at: at.unwrap_or(held),
                d: *d,
                extent,
            };
            // A count and no guard: the increments written straight into
            // the shared slice (a `Vec` collected and then copied into the
            // `Rc` cost a copy of every increment). A line short of its
            // count, or failing, is planned again below (the planner is a
            // pure function), which says what it does.
            if let (LineBound::Count(n), None) = (*bound, guard)
                && n <= MAX_INCREMENTS
            {
                let mut planner = arm.line(from, spec)?;
                let mut increments: std::rc::Rc<[Steps]> =
                    std::iter::repeat_n(Steps::ZERO, n as usize).collect();
                // ok: just made, so not shared.
                let slice = std::rc::Rc::get_mut(&mut increments).expect("unshared");
                let (got, err) = planner.fill(slice);
                if got as u64 == n && err.is_none() && planner.next().is_none() {
                    return Ok(Plan::Line {
                        increments,
                        guard: None,
                        edge: None,
                    });
                }
            }
            let mut increments = match *bound {
                LineBound::Count(n) => Vec::with_capacity(n.min(MAX_INCREMENTS) as usize),
                LineBound::Max(_) | LineBound::To(_) | LineBound::Edge => Vec::new(),
            };
            let mut edge = None;
            // Filled in chunks (the planner's fast loop), as the iterator
            // would give them: one more than the limit asked at most, so
            // a line past it fails as when taken one by one.
            let mut planner = arm.line(from, spec)?;
            loop {
                let len = increments.len();
                let left = MAX_INCREMENTS as usize + 1 - len;
                let room = left.min(len.max(64));
                increments.resize(len + room, Steps::ZERO);
                let (got, err) = planner.fill(&mut increments[len..]);
                increments.truncate(len + got);
                if increments.len() > MAX_INCREMENTS as usize
                    || (increments.len() == MAX_INCREMENTS as usize && err.is_some())
                {
                    return Err(KinError::Invalid(format!(
                        "the move would take more than {MAX_INCREMENTS} increments: take larger ones"
                    )));
                }
                match err {
                    None if got == room => continue,
                    None => break,
                    // A search ends where the arm can go no further.
                    Some(e) if guard.is_some() => {
                        edge = Some(e);
                        break;
                    }
                    Some(e) => return Err(e),
                }
            }
            Plan::Line {
                increments: increments.into(),
                guard: guard.clone(),
                edge,
            }
        }
        Op::Grip(GripOp::Open) => {
            let g = arm.gripper().motor;
            let mut d = Steps::ZERO;
            d[g] = -from[g];
            Plan::Ptp(d)
        }
        Op::Grip(GripOp::Width(mm)) => Plan::Ptp(arm.grip_move(from, *mm)?),
        Op::Grip(GripOp::Close { until, max }) => {
            let closed = arm.grip_closed_steps();
            let g = arm.gripper().motor;
            let room = (from[g] - closed).max(0) as u64;
            let n = max.map_or(room, |m| m.min(room));
            let mut steps = Steps::ZERO;
            steps[g] = -(n as i64);
            Plan::GripClose {
                steps,
                until: until.clone(),
            }
        }
        Op::Sweep {
            from: a,
            to: b,
            step,
        } => {
            let n = sweep_steps(*a, *b, *step);
            let dir = if b >= a { 1.0 } else { -1.0 };
            let mut c = *from;
            let mut turns = Vec::with_capacity(n + 1);
            for i in 0..=n {
                let angle = a + dir * step * i as f64;
                let d = arm.waist_move(&c, angle)?;
                c = c.apply(&d);
                turns.push((angle, d));
            }
            Plan::Sweep(turns)
        }
        Op::Range => Plan::Range,
        Op::Speed(s) => Plan::Speed(*s),
        Op::Temperature(t) => Plan::Temperature(*t),
        Op::Wait(s) => Plan::Wait(*s),
    })
}

impl Plan {
    /// The counters after it, when the plan runs to its end.
    pub fn end(&self, from: &Steps) -> Steps {
        match self {
            Plan::Ptp(d) | Plan::GripClose { steps: d, .. } => from.apply(d),
            Plan::Line { increments, .. } => increments.iter().fold(*from, |c, d| c.apply(d)),
            Plan::Sweep(turns) => turns.iter().fold(*from, |c, (_, d)| c.apply(d)),
            Plan::Range | Plan::Speed(_) | Plan::Temperature(_) | Plan::Wait(_) => *from,
        }
    }

    /// Whether a sensor condition may stop it short of its end.
    pub fn guarded(&self) -> bool {
        match self {
            Plan::Line { guard, .. } => guard.is_some(),
            Plan::GripClose { .. } => true,
            Plan::Ptp(_)
            | Plan::Sweep(_)
            | Plan::Range
            | Plan::Speed(_)
            | Plan::Temperature(_)
            | Plan::Wait(_) => false,
        }
    }

    /// The motors it moves.
    pub fn moves(&self) -> Motors {
        match self {
            Plan::Ptp(d) | Plan::GripClose { steps: d, .. } => Motors::moved_by(d),
            Plan::Line { increments, .. } => increments
                .iter()
                .fold(Motors::NONE, |m, d| m.with(Motors::moved_by(d))),
            Plan::Sweep(turns) => turns
                .iter()
                .fold(Motors::NONE, |m, (_, d)| m.with(Motors::moved_by(d))),
            Plan::Range | Plan::Speed(_) | Plan::Temperature(_) | Plan::Wait(_) => Motors::NONE,
        }
    }

    /// Straight-line increments it plans (the check's budget counts them).
    pub fn size(&self) -> usize {
        match self {
            Plan::Line { increments, .. } => increments.len(),
            Plan::Sweep(turns) => turns.len(),
            Plan::Ptp(_)
            | Plan::GripClose { .. }
            | Plan::Range
            | Plan::Speed(_)
            | Plan::Temperature(_)
            | Plan::Wait(_) => 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::profile::Profile;

    #[test]
    fn a_remembered_line_is_the_line_planned_anew() {
        let arm = Arm::new(Profile::rm101());
        let other = Arm::new(Profile {
            default_speed: arm.profile.default_speed + 1,
            ..arm.profile.clone()
        });
        let a = Steps::from_slice(&[0, -100, -829, -1406, 1406, 0]);
        let b = Steps::from_slice(&[0, -77, -556, -951, 951, 0]);
        let line = |axis, at, d, n| Op::Line {
            axis,
            at,
            d,
            bound: LineBound::Count(n),
            guard: None,
        };
        let ops = [
            line(Axis::Horizontal, Some(-10.0), 0.5, 190),
            line(Axis::Horizontal, None, 0.5, 190),
            line(Axis::Horizontal, Some(-10.0), -0.5, 40),
            line(Axis::Vertical, Some(250.0), -0.5, 210),
            line(Axis::Vertical, None, 0.5, 20),
        ];
        for _ in 0..3 {
            for (arm, from) in [(&arm, &a), (&other, &a), (&arm, &b)] {
                for op in &ops {
                    assert_eq!(
                        plan(arm, from, op),
                        plan_anew(arm, from, op),
                        "{op:?} {from:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn a_remembered_line_is_the_same_to_the_bit() {
        let line = |at: Option<f64>, d: f64, bound| Op::Line {
            axis: Axis::Horizontal,
            at,
            d,
            bound,
            guard: None,
        };
        let a = line(Some(-10.0), 0.5, LineBound::Max(20.0));
        assert!(same_line(&a, &a.clone()));
        assert!(!same_line(
            &a,
            &line(Some(-10.0), 0.5, LineBound::Max(20.5))
        ));
        assert!(!same_line(&a, &line(None, 0.5, LineBound::Max(20.0))));
        // `==` takes each pair for one line; the bits do not.
        for (b, c) in [
            (
                line(Some(0.0), 0.5, LineBound::Max(20.0)),
                line(Some(-0.0), 0.5, LineBound::Max(20.0)),
            ),
            (
                line(Some(1.0), 0.0, LineBound::To(1.0)),
                line(Some(1.0), -0.0, LineBound::To(1.0)),
            ),
            (
                line(Some(1.0), 0.5, LineBound::To(0.0)),
                line(Some(1.0), 0.5, LineBound::To(-0.0)),
            ),
        ] {
            assert_eq!(b, c);
            assert!(!same_line(&b, &c), "{b:?} {c:?}");
            assert!(same_line(&c, &c.clone()));
        }
        assert!(
            !same_line(&Op::Home, &Op::Home),
            "only lines are remembered"
        );
    }

    #[test]
    fn a_line_to_an_end_is_filled_as_the_iterator_gives_it() {
        // Planned in chunks through `fill`: the iterator's increments.
        let arm = Arm::new(Profile::rm101());
        let from = Steps::from_slice(&[0, -100, -829, -1406, 1406, 0]);
        for (axis, d, m) in [
            (Axis::Horizontal, 0.5, 60.0),
            (Axis::Horizontal, -0.5, 40.0),
            (Axis::Vertical, -0.5, 40.0),
            (Axis::Vertical, 0.5, 40.0),
        ] {
            let op = Op::Line {
                axis,
                at: None,
                d,
                bound: LineBound::Max(m),
                guard: None,
            };
            let got = plan_anew(&arm, &from, &op);
            let Ok(Plan::Line { increments, .. }) = got else {
                panic!("{op:?} plans: {got:?}");
            };
            let pose = arm.pose(&from);
            let (held, moving) = match axis {
                Axis::Horizontal => (pose.z, pose.x),
                Axis::Vertical => (pose.x, pose.z),
            };
            let spec = LineSpec {
                axis,
                at: held,
                d,
                extent: Extent::To(moving + m * d.signum()),
            };
            let want: Vec<Steps> = arm
                .line(&from, spec)
                .unwrap()
                .map(|r| r.unwrap().steps)
                .collect();
            assert!(want.len() > 64, "{}", want.len());
            assert_eq!(&increments[..], &want[..], "{op:?}");
        }
    }

    #[test]
    fn a_plan_from_a_partly_known_pose_agrees_on_what_it_reads() {
        // Planned from two poses that agree on the motors it reads, an op
        // ends the same on the motors it reads or sets.
        let arm = Arm::new(Profile::rm101());
        let a = Steps::from_slice(&[120, -100, -829, -1406, 1406, -300]);
        let b = Steps::from_slice(&[-50, -100, -829, -1406, 1406, -900]);
        let ops = [
            Op::Line {
                axis: Axis::Horizontal,
                at: None,
                d: 5.0,
                bound: LineBound::Count(3),
                guard: None,
            },
            Op::Joints(JointTarget::KEEP.set(0, 10.0).set(1, 40.0)),
            Op::Grip(GripOp::Width(30.0)),
            Op::Turn {
                angle: 12.0,
                relative: false,
            },
            Op::Home,
        ];
        for op in &ops {
            let r = arm.roles();
            let keep = op.reads(&r).with(op.sets(&r));
            let (ea, eb) = (
                plan(&arm, &a, op).unwrap().end(&a),
                plan(&arm, &b, op).unwrap().end(&b),
            );
            for m in 0..6 {
                if keep.contains(m) {
                    assert_eq!(ea[m], eb[m], "{op:?} motor {m}");
                }
            }
        }
    }
}
