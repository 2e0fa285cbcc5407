//! The static check: before anything moves, follow the program's pose
//! through every path (a small dataflow over the instructions) and try each
//! motion whose start and targets are known, with the same planner the VM
//! uses. An unreachable `move` on line 40 fails here, before line 1 runs.

use super::instr::{Arg, Bound, Instr, Program, Slot};
use crate::diag::{Code, Error};
use crate::kinematics::line::{Axis, Extent, LineSpec};
use crate::kinematics::{Arm, JointTarget, KinError, Steps};
use std::collections::HashMap;

/// What the checker knows of the pose before an instruction.
#[derive(Debug, Clone, Copy, PartialEq)]
enum State {
    Known(Steps),
    Unknown,
}

fn merge(a: Option<State>, b: State) -> State {
    match a {
        None => b,
        Some(s) if s == b => s,
        Some(_) => State::Unknown,
    }
}

/// The error code and help for a kinematic error: what to do about it.
pub fn kin_code(e: &KinError) -> (Code, Option<String>) {
    match e {
        KinError::OutOfReach { min, max, .. } => (
            Code::Unreachable,
            Some(format!(
                "choose a target the wrist can reach: sqrt(X² + Z²) must be {min:.0}…{max:.0} mm (X and Z from the shoulder axis)"
            )),
        ),
        KinError::JointLimit {
            joint, min, max, ..
        } => (
            Code::Limit,
            Some(format!(
                "keep the {joint} within {min}…{max}{} (the profile's limits): choose a target inside them",
                joint.unit()
            )),
        ),
        KinError::OffLine { axis, line, .. } => (
            Code::Motion,
            Some(match *axis {
                "Z" => format!(
                    "a straight move starts on its line: `move` to Z={line:.0} first, or leave out `z=` to keep the wrist's height"
                ),
                _ => format!(
                    "a straight move starts on its line: `move` to X={line:.0} first, or leave out `x=` to keep the wrist's distance"
                ),
            }),
        ),
        KinError::ArmStraight { min, .. } => (
            Code::Motion,
            Some(format!(
                "keep the elbow bent by {min}° or more: end the line nearer the shoulder, or lower it"
            )),
        ),
        KinError::Forearm { what, .. } => (
            Code::Motion,
            Some(if *what == "level" {
                "a vertical line needs the forearm tilted: start it from a pose like the paper's Figure 9 (`joints shoulder=41.92 elbow=89.48`), or end it sooner".into()
            } else {
                "a horizontal line needs the forearm away from vertical: end it sooner (a smaller `count=` or `max=`), or run it at another height".into()
            }),
        ),
        KinError::Behind { axis, way, .. } => (
            Code::Motion,
            Some(format!(
                "give a `to=` {axis} the move reaches going {way}, or turn the move around"
            )),
        ),
        KinError::NoProgress { .. } => (
            Code::Motion,
            Some(
                "take a larger increment: one motor step moves the wrist a few tenths of a mm"
                    .into(),
            ),
        ),
        KinError::Invalid(_) => (
            Code::Motion,
            Some("check the values that computed this move's numbers".into()),
        ),
    }
}

/// A kinematic error as a located script error quoting the statement.
pub fn kin_error(p: &Program, pc: usize, e: &KinError, phase: crate::diag::Phase) -> Error {
    let (code, help) = kin_code(e);
    let mut err =
        Error::new(phase, code, format!("`{}`: {e}", p.statement_text(pc))).at(p.spans[pc]);
    if let Some(h) = help {
        err = err.help(h);
    }
    err
}

/// Steps of a sweep from `from` to `to` (readings = this + 1); the VM and the
/// checker count them alike.
pub fn sweep_count(from: f64, to: f64, step: f64) -> usize {
    ((to - from).abs() / step + 1e-9).floor() as usize
}

/// Check with a given start pose (`None`: unknown, as on a real arm).
pub fn check_from(
    p: &Program,
    arm: &Arm,
    consts: &HashMap<Slot, f64>,
    start: Option<Steps>,
) -> Result<(), Error> {
    let n = p.code.len();
    let mut states: Vec<Option<State>> = vec![None; n + 1];
    if n == 0 {
        return Ok(());
    }
    states[0] = Some(start.map_or(State::Unknown, State::Known));
    let mut work = vec![0usize];
    // Each pc is revisited only when its state falls from Known to Unknown,
    // so this ends after at most 2·n visits.
    while let Some(pc) = work.pop() {
        let Some(state) = states[pc] else { continue };
        let instr = &p.code[pc];
        let out = step(p, arm, consts, pc, instr, state)?;
        let mut succ: [Option<usize>; 2] = [None, None];
        match instr {
            Instr::Halt | Instr::Fail => {}
            Instr::Jump(t) => succ[0] = Some(*t),
            Instr::JumpIfFalse(t) | Instr::JumpIfFalseKeep(t) | Instr::JumpIfTrueKeep(t) => {
                succ = [Some(pc + 1), Some(*t)];
            }
            Instr::Line {
                on_miss: Some(t), ..
            } => succ = [Some(pc + 1), Some(*t)],
            _ => succ[0] = Some(pc + 1),
        }
        for s in succ.into_iter().flatten() {
            if s >= n {
                continue;
            }
            let m = merge(states[s], out);
            if states[s] != Some(m) {
                states[s] = Some(m);
                work.push(s);
            }
        }
    }
    Ok(())
}

fn val(a: &Arg, consts: &HashMap<Slot, f64>) -> Option<f64> {
    match a {
        Arg::Const(v) => Some(*v),
        Arg::Var(s) => consts.get(s).copied(),
    }
}

fn opt_val(a: &Option<Arg>, consts: &HashMap<Slot, f64>) -> Option<Option<f64>> {
    match a {
        None => Some(None),
        Some(a) => val(a, consts).map(Some),
    }
}

fn step(
    p: &Program,
    arm: &Arm,
    consts: &HashMap<Slot, f64>,
    pc: usize,
    instr: &Instr,
    state: State,
) -> Result<State, Error> {
    let fail = |e: KinError| kin_error(p, pc, &e, crate::diag::Phase::Script);
    let lim = &arm.profile.limits;
    Ok(match instr {
        Instr::Home => State::Known([0; 6]),
        Instr::Joints {
            waist,
            shoulder,
            elbow,
        } => {
            // Limits of the joints that are known, whatever the pose.
            for (a, r, j) in [
                (waist, lim.waist_deg, crate::kinematics::Joint::Waist),
                (
                    shoulder,
                    lim.shoulder_deg,
                    crate::kinematics::Joint::Shoulder,
                ),
                (elbow, lim.elbow_deg, crate::kinematics::Joint::Elbow),
            ] {
                if let Some(Some(v)) = opt_val(a, consts)
                    && !r.contains(v)
                {
                    return Err(fail(KinError::JointLimit {
                        joint: j,
                        value: v,
                        min: r.0,
                        max: r.1,
                    }));
                }
            }
            match (
                state,
                opt_val(waist, consts),
                opt_val(shoulder, consts),
                opt_val(elbow, consts),
            ) {
                (State::Known(c), Some(w), Some(s), Some(e)) => {
                    let t = JointTarget {
                        waist: w,
                        shoulder: s,
                        elbow: e,
                    };
                    let d = arm.joint_move(&c, &t).map_err(fail)?;
                    State::Known(Arm::apply(&c, &d))
                }
                _ => State::Unknown,
            }
        }
        Instr::Move { x, z, waist } => match (val(x, consts), val(z, consts)) {
            (Some(x), Some(z)) => {
                let (s, e) = arm.inverse(x, z).map_err(fail)?;
                let w = opt_val(waist, consts);
                if let Some(Some(w)) = w {
                    arm.check_limits(w, s, e).map_err(fail)?;
                } else {
                    arm.check_limits(0.0, s, e)
                        .or_else(|err| match err {
                            KinError::JointLimit {
                                joint: crate::kinematics::Joint::Waist,
                                ..
                            } => Ok(()),
                            other => Err(other),
                        })
                        .map_err(fail)?;
                }
                match (state, w) {
                    (State::Known(c), Some(w)) => {
                        let d = arm.cartesian_move(&c, x, z, w).map_err(fail)?;
                        State::Known(Arm::apply(&c, &d))
                    }
                    _ => State::Unknown,
                }
            }
            _ => State::Unknown,
        },
        Instr::Line {
            axis,
            at,
            d,
            bound,
            guard,
            ..
        } => {
            let State::Known(c) = state else {
                return Ok(State::Unknown);
            };
            let pose = arm.pose(&c);
            let (Some(at), Some(d)) = (opt_val(at, consts), val(d, consts)) else {
                return Ok(State::Unknown);
            };
            let at = at.unwrap_or(match axis {
                Axis::Horizontal => pose.z,
                Axis::Vertical => pose.x,
            });
            let extent = match bound {
                Bound::Count(a) => val(a, consts).map(|v| Extent::Count(v as u64)),
                Bound::Max(a) => val(a, consts).map(|v| {
                    let cur = if *axis == Axis::Horizontal {
                        pose.x
                    } else {
                        pose.z
                    };
                    Extent::To(cur + v * d.signum())
                }),
                Bound::To(a) => val(a, consts).map(Extent::To),
            };
            let Some(extent) = extent else {
                return Ok(State::Unknown);
            };
            let spec = LineSpec {
                axis: *axis,
                at,
                d,
                extent,
            };
            let mut end = c;
            for inc in arm.line(&c, spec).map_err(fail)? {
                end = inc.map_err(fail)?.counters;
            }
            if guard.is_some() {
                State::Unknown
            } else {
                State::Known(end)
            }
        }
        Instr::Turn { angle, relative } => match (val(angle, consts), state) {
            (Some(a), State::Known(c)) => {
                let target = if *relative { arm.pose(&c).waist + a } else { a };
                let d = arm.waist_move(&c, target).map_err(fail)?;
                State::Known(Arm::apply(&c, &d))
            }
            (Some(a), State::Unknown) if !relative => {
                arm.waist_move(&[0; 6], a).map_err(fail)?;
                State::Unknown
            }
            _ => State::Unknown,
        },
        Instr::Sweep { from, to, step, .. } => {
            for a in [from, to] {
                if let Some(v) = val(a, consts) {
                    arm.waist_move(&[0; 6], v).map_err(fail)?;
                }
            }
            match (state, val(from, consts), val(to, consts), val(step, consts)) {
                (State::Known(c), Some(f), Some(t), Some(s)) if s > 0.0 => {
                    // The last reading is on the grid from `from`, at or before `to`.
                    let last = f + (t - f).signum() * s * sweep_count(f, t, s) as f64;
                    let d = arm.waist_move(&c, last).map_err(fail)?;
                    State::Known(Arm::apply(&c, &d))
                }
                _ => State::Unknown,
            }
        }
        Instr::Rhai(_) | Instr::CallRhai(..) => State::Unknown,
        _ => state,
    })
}
