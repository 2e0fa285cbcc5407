//! What a planned motion costs on the arm's clock ([`Clock`],
//! docs/timing.md). The host charges the commands it really sends, one by
//! one as their results come back ([`super::host::Host`]); the check's
//! estimate (`arm check --time`) charges a [`Plan`] as if it ran in full,
//! with [`charge`]. Both wait for the arm at the points [`waits_before`]
//! names, so the two cannot disagree about where the host stands still.

use super::Plan;
use super::ramp::{Held, Ramp, carried_moves, guarded_speed, unguarded};
use crate::kinematics::Steps;
use crate::machine::timing::Clock;
use crate::machine::{Cond, StepCommand, split};

/// Whether the host waits for the arm to stand still before it sends a
/// plan's commands: always, but for a setting (speed, temperature), and
/// for an unguarded motion on a machine that sends ahead (`ahead`).
pub fn waits_before(plan: &Plan, ahead: bool) -> bool {
    match plan {
        Plan::Speed(_) | Plan::Temperature(_) => false,
        Plan::Ptp(_) | Plan::Line { guard: None, .. } => !ahead,
        Plan::Line { guard: Some(_), .. }
        | Plan::GripClose { .. }
        | Plan::Sweep(_)
        | Plan::Range
        | Plan::Wait(_) => true,
    }
}

/// How the estimate charges a plan: the host's speed, the machine's
/// largest command (`None`: any size, as the simulator), whether it sends
/// ahead, and the echo count each ranging is assumed to hear (`None`: no
/// echo).
#[derive(Debug, Clone, Copy)]
pub struct Charging {
    pub speed: u32,
    pub max_steps: Option<u64>,
    pub ahead: bool,
    pub echo: Option<u32>,
    /// The profile's ramps on the clock's link ([`super::ramp`]).
    pub ramp: Option<Ramp>,
}

/// Charge the clock for a plan run in full: every step made and no
/// condition met (so a guarded motion's time is its most), each ranging
/// answered as `how.echo` says. The same commands, in the same order and
/// with the same waits, as [`super::host::Host::execute`] sends for it.
pub fn charge(clock: &mut Clock, plan: &Plan, how: &Charging) {
    if waits_before(plan, how.ahead) {
        clock.settle();
    }
    // The commands the host sends for the moves (`Host::commands_for`);
    // `together`: as one batch (`Host::line`), which version 3 packs.
    let send_all = |clock: &mut Clock, moves: &[Steps], until: Option<&Cond>, together: bool| {
        let cmds = match until {
            None => unguarded(how.ramp.as_ref(), moves, how.speed, how.max_steps),
            Some(c) => {
                let speed = guarded_speed(how.ramp.as_ref(), how.speed);
                let mut cmds = Vec::with_capacity(moves.len());
                for steps in moves {
                    let parts = match how.max_steps {
                        Some(max) => split(steps, max),
                        None => vec![*steps],
                    };
                    cmds.extend(parts.into_iter().map(|part| StepCommand {
                        speed,
                        steps: part,
                        until: Some(c.clone()),
                    }));
                }
                cmds
            }
        };
        if together {
            clock.batch(&cmds);
        }
        clock.made(&cmds);
    };
    let send = |clock: &mut Clock, steps: Steps, until: Option<&Cond>, together: bool| {
        send_all(clock, &[steps], until, together)
    };
    match plan {
        Plan::Ptp(d) => {
            if !d.is_zero() {
                // A host that sends ahead sends it as a line (`Host::execute`).
                send(clock, *d, None, how.ahead);
            }
        }
        Plan::Line {
            increments, guard, ..
        } => {
            send_all(clock, increments, guard.as_ref(), true);
            if guard.is_some() {
                // A guarded line's host waits for its answers.
                clock.settle();
            }
        }
        Plan::GripClose { steps, until } => {
            if steps.is_zero() {
                clock.sense();
            } else {
                send(clock, *steps, Some(until), false);
                clock.settle();
            }
        }
        Plan::Sweep(turns) => {
            for (_, d) in turns {
                if !d.is_zero() {
                    send(clock, *d, None, false);
                }
                clock.settle();
                clock.range(how.echo);
            }
        }
        Plan::Range => {
            clock.settle();
            clock.range(how.echo);
        }
        Plan::Wait(seconds) => clock.dwell(*seconds),
        Plan::Speed(_) | Plan::Temperature(_) => {}
    }
}

/// The estimate's side of the motion the host holds ([`Held`]): charged at
/// once as if it came to rest, with the clock as it stood before it, so the
/// next statement can charge it again ending at the junction's level.
#[derive(Debug, Clone, Default)]
pub struct Carry(Option<(Clock, Held)>);

impl PartialEq for Carry {
    fn eq(&self, other: &Carry) -> bool {
        match (&self.0, &other.0) {
            (Some((a, x)), Some((b, y))) => x == y && a.end() == b.end(),
            (None, None) => true,
            (Some(_), None) | (None, Some(_)) => false,
        }
    }
}

impl Carry {
    /// The arm waits (the host settles): nothing is held any more.
    pub fn rest(&mut self) {
        self.0 = None;
    }
}

/// Charge a plan as [`charge`] does, carrying the speed from the motion
/// before it as the host does (ramps on a link with a queue, `how.ahead`).
/// When the carried speed changed the statement before's time, gives its
/// seconds now and the clock's end where this statement's began.
pub fn charge_carried(
    clock: &mut Clock,
    plan: &Plan,
    how: &Charging,
    carry: &mut Carry,
) -> Option<(f64, f64)> {
    let (Some(ramp), true, Some(moves)) = (how.ramp, how.ahead, carried_moves(plan)) else {
        carry.rest();
        charge(clock, plan, how);
        return None;
    };
    let mut next = Held {
        moves: moves.to_vec(),
        speed: how.speed,
        entry: ramp.start_speed(),
    };
    let mut revised = None;
    if let Some((before, h)) = carry.0.take() {
        next.entry = ramp.junction(&h, &next);
        if next.entry != ramp.start_speed() {
            *clock = before;
            let start = clock.end();
            charge_held(clock, &ramp, &h, how.max_steps, next.entry);
            revised = Some((clock.end() - start, clock.end()));
        }
    }
    if next.moves.iter().any(|m| !m.is_zero()) {
        let before = clock.clone();
        charge_held(clock, &ramp, &next, how.max_steps, ramp.start_speed());
        carry.0 = Some((before, next));
    }
    revised
}

fn charge_held(clock: &mut Clock, ramp: &Ramp, h: &Held, max: Option<u64>, exit: u32) {
    clock.made(&h.commands(ramp, max, exit));
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Arm;
    use crate::kinematics::line::Axis;
    use crate::machine::sim::{EmptyWorld, Sim};
    use crate::motion::host::Host;
    use crate::motion::{GripOp, LineBound, Op, plan};
    use crate::profile::Profile;

    /// Each kind of plan, run by the host on the simulator and charged in
    /// full by [`charge`] on a clock of its own: the same time.
    #[test]
    fn a_full_plan_costs_what_the_host_charges_for_it() {
        for protocol in [2, 3] {
            full_plan_in(protocol);
        }
    }

    /// The same with the clock on a link of `protocol` (version 3 packs a
    /// line's increments in both).
    fn full_plan_in(protocol: u32) {
        let mut profile = Profile::rm101();
        profile.timing.protocol = protocol;
        let arm = Arm::new(profile);
        let touch = crate::machine::sensor_cond("touch").expect("a sensor");
        let line = |axis, d, bound, guard| Op::Line {
            axis,
            at: None,
            d,
            bound,
            guard,
        };
        let ops = [
            Op::Home,
            Op::Turn {
                angle: -30.0,
                relative: false,
            },
            Op::Move {
                x: 220.0,
                z: -10.0,
                waist: None,
                pitch: None,
                roll: None,
                relative: false,
            },
            line(Axis::Horizontal, 5.0, LineBound::Count(6), None),
            Op::Wait(0.25),
            Op::Speed(5),
            line(
                Axis::Vertical,
                -10.0,
                LineBound::Max(40.0),
                Some(touch.clone()),
            ),
            Op::Grip(GripOp::Width(30.0)),
            Op::Speed(10),
            Op::Grip(GripOp::Close {
                until: touch.clone(),
                max: None,
            }),
            Op::Grip(GripOp::Close {
                until: touch,
                max: None,
            }),
            Op::Range,
            Op::Sweep {
                from: -10.0,
                to: 10.0,
                step: 5.0,
            },
            Op::Temperature(20.0),
            Op::Home,
        ];
        let mut host = Host::new(
            arm.clone(),
            Box::new(Sim::new(arm.clone(), Box::new(EmptyWorld::default()))),
        );
        let mut clock = Clock::assumed(&arm.profile.timing);
        for op in &ops {
            let p = plan(&arm, &host.counters(), op).expect("plans");
            let how = Charging {
                speed: host.speed(),
                max_steps: None,
                ahead: host.clock().link().window > 1,
                echo: None,
                ramp: None,
            };
            charge(&mut clock, &p, &how);
            host.execute(op).expect("runs");
            assert_eq!(clock.end(), host.clock().end(), "after {op:?}");
            assert_eq!(clock.now(), host.clock().now(), "after {op:?}");
        }
        assert!(clock.end() > 0.25, "{}", clock.end());
    }
}
