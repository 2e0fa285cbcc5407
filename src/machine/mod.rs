//! The machine layer: the one interface between the VM and hardware. A step
//! command (speed and six signed step counts, optionally with a stop condition
//! the machine evaluates at every motor step), sensor reads, ranging, stop.
//! Implementations: the in-process simulator ([`sim`]), a scripted test machine
//! ([`scripted`]), the serial board driver ([`serial`]) with its line
//! protocol ([`protocol`]), and the board emulator ([`board`]).

pub mod board;
mod cond;
pub mod journal;
pub mod protocol;
pub mod scripted;
pub mod serial;
pub mod sim;
pub mod timing;

use crate::kinematics::Steps;
pub use cond::{Beam, Cond, Finger, SENSORS, Sensor, is_sensor, sensor_cond};

/// The binary sensors at the fingertips.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Sensors {
    pub upper_blocked: bool,
    pub lower_blocked: bool,
    pub touch_left: bool,
    pub touch_right: bool,
}

/// One command to the motors.
#[derive(Debug, Clone, PartialEq)]
pub struct StepCommand {
    pub speed: u32,
    /// M1 … (the RM-101: M1 the waist … M6 the gripper).
    pub steps: Steps,
    /// Stop at the first motor step at which this holds.
    pub until: Option<Cond>,
}

/// What a step command did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepResult {
    /// Steps actually made by each motor (all of them unless the condition fired).
    pub made: Steps,
    /// The stop condition fired.
    pub fired: bool,
}

/// Why the machine could not do what it was asked.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MachineError {
    /// The arm ran into something; the message names it.
    #[error("{message}")]
    Collision { message: String, made: Steps },
    /// A sensor reported something impossible.
    #[error("sensor fault: {0}")]
    Sensor(String),
    /// The link to the board failed (exit 74).
    #[error("{0}")]
    Io(String),
    /// The board refused or reported an error.
    #[error("board error: {0}")]
    Board(String),
    /// The run was cancelled while the machine was moving.
    #[error("cancelled")]
    Cancelled { made: Steps },
    /// A motor stalled (docs/protocol.md, "Homing and stalls"): where the
    /// arm stands is not known until it has homed (exit 70).
    #[error("stalled: position unknown; home first (`arm home --port {port}`)")]
    Stalled { made: Steps, port: String },
}

/// An ultrasonic reading: the echo count, or none.
pub type Echo = Option<u32>;

/// The hardware interface.
pub trait Machine {
    /// A short name for messages ("simulator", "board on /dev/ttyUSB0").
    fn name(&self) -> String;
    /// Run one step command; returns the steps made.
    fn step(&mut self, cmd: &StepCommand) -> Result<StepResult, MachineError>;
    /// Run step commands in order, telling `each` every result in order,
    /// until one's condition fires, one fails or `each` says no (false). A
    /// machine with a queue (a version-2 board) sends the next commands while
    /// one runs, so the motors never wait for the line; commands it had sent
    /// past a stop are discarded unexecuted and get no result.
    fn step_all(
        &mut self,
        cmds: &[StepCommand],
        each: &mut dyn FnMut(&StepCommand, Result<StepResult, MachineError>) -> bool,
    ) {
        for c in cmds {
            let r = self.step(c);
            let go = matches!(r, Ok(StepResult { fired: false, .. }));
            if !each(c, r) || !go {
                return;
            }
        }
    }
    /// As [`Machine::step_all`], telling a [`Told`]: a machine that knows
    /// a stretch of commands made whole at once (the simulator taking the
    /// check's answers) tells them together ([`Told::made`]); any other
    /// tells each, as `step_all` does.
    fn step_told(&mut self, cmds: &[StepCommand], told: &mut dyn Told) {
        self.step_all(cmds, &mut |c, r| told.one(c, r))
    }
    /// As [`Machine::step_all`], but a machine with a queue may return once
    /// the last command is on its way, before they have run: the results
    /// not yet told go to `each` of a later `step_ahead` or [`Machine::settle`],
    /// first and in order. Only for commands without a condition.
    fn step_ahead(
        &mut self,
        cmds: &[StepCommand],
        each: &mut dyn FnMut(&StepCommand, Result<StepResult, MachineError>) -> bool,
    ) {
        self.step_all(cmds, each)
    }
    /// Wait until every command sent ahead has ended, telling `each` their
    /// results in order; nothing to do for a machine without a queue.
    fn settle(
        &mut self,
        each: &mut dyn FnMut(&StepCommand, Result<StepResult, MachineError>) -> bool,
    ) {
        let _ = each;
    }
    /// Whether [`Machine::step_ahead`] may return before the commands ran.
    fn sends_ahead(&self) -> bool {
        false
    }
    /// Commands sent ahead whose results are not told yet.
    fn queued(&self) -> usize {
        0
    }
    /// Read the fingertip sensors.
    fn sensors(&mut self) -> Result<Sensors, MachineError>;
    /// One ultrasonic ranging: the echo count.
    fn range(&mut self) -> Result<Echo, MachineError>;
    /// Stop everything now.
    fn stop(&mut self) -> Result<(), MachineError>;
    /// Whether a dwell (`wait`) takes real time on it: a board's does; the
    /// simulator's takes none.
    fn keeps_time(&self) -> bool {
        false
    }
    /// The object held between both closed touch switches, if the machine can tell.
    fn held(&mut self) -> Option<String> {
        None
    }
    /// The largest |count| of one motor in one command (a board's
    /// `max_steps`); the host splits longer commands ([`split`]).
    fn max_steps(&self) -> Option<u64> {
        None
    }
    /// The serial link's real values (a board's, from its HELLO and the
    /// port), for the clock ([`timing`]); `None`: the profile's assumption.
    fn link(&self) -> Option<timing::Link> {
        None
    }
}

/// Who is told the results of [`Machine::step_told`]: one by one, or a
/// stretch of commands at once where each was made whole.
pub trait Told {
    /// One command's result; whether to go on.
    fn one(&mut self, cmd: &StepCommand, r: Result<StepResult, MachineError>) -> bool;
    /// `cmds`, one after another, each made whole without its condition
    /// firing (`Ok`, all its steps made), `sum` their steps added up: how
    /// many were told and whether to go on (all of them told, or stopped
    /// at the last told, which said no). The same as [`Told::one`] of
    /// each in order, which it does unless told faster.
    fn made(&mut self, cmds: &[StepCommand], sum: &Steps) -> (usize, bool) {
        let _ = sum;
        each_made(self, cmds)
    }
}

/// [`Told::made`] told as each command's own [`Told::one`].
pub fn each_made<T: Told + ?Sized>(told: &mut T, cmds: &[StepCommand]) -> (usize, bool) {
    for (i, c) in cmds.iter().enumerate() {
        let whole = StepResult {
            made: c.steps,
            fired: false,
        };
        if !told.one(c, Ok(whole)) {
            return (i + 1, false);
        }
    }
    (cmds.len(), true)
}

/// A closure told one by one ([`Machine::step_all`]'s `each`).
impl<F: FnMut(&StepCommand, Result<StepResult, MachineError>) -> bool> Told for F {
    fn one(&mut self, cmd: &StepCommand, r: Result<StepResult, MachineError>) -> bool {
        self(cmd, r)
    }
}

/// A step command's steps cut into the fewest parts within `max` a motor,
/// each part the next stretch of the one command's interpolation, so the
/// motors follow the same path (`interpolate` over the parts).
pub fn split(steps: &Steps, max: u64) -> Vec<Steps> {
    let n = ticks(steps);
    let max = max.max(1);
    if n <= max {
        return vec![*steps];
    }
    let k = n.div_ceil(max);
    (1..=k)
        .map(|j| {
            let (a, b) = (interpolate(steps, j - 1, k), interpolate(steps, j, k));
            a.to(&b)
        })
        .collect()
}

/// Motor positions along a step command, one motor step at a time: after tick
/// `t` of `n`, motor `i` has made `round(steps[i]·t/n)` steps. The board does
/// the same, so the simulator and a real arm stop at the same point.
pub fn interpolate(steps: &Steps, tick: u64, ticks: u64) -> Steps {
    let mut out = Steps::ZERO;
    if ticks == 0 {
        return out;
    }
    for i in 0..crate::kinematics::MAX_MOTORS {
        if steps[i] == 0 {
            continue;
        }
        // Round half away from zero, in integers (i64 unless it would overflow).
        let q = match (
            steps[i].unsigned_abs().checked_mul(tick),
            ticks.checked_mul(2),
        ) {
            (Some(s), Some(n2)) if s <= u64::MAX / 4 => (2 * s + ticks) / n2,
            _ => {
                let s = steps[i].unsigned_abs() as u128 * tick as u128;
                ((2 * s + ticks as u128) / (2 * ticks as u128)) as u64
            }
        } as i64;
        out[i] = if steps[i] < 0 { -q } else { q };
    }
    out
}

/// `a == b`, every motor compared without a branch (the derived `==` of
/// eight counts calls `memcmp`, which cost the run's simulator and host
/// more than the rest of a command's look-up).
pub fn same(a: &Steps, b: &Steps) -> bool {
    a.0.iter().zip(&b.0).fold(0, |d, (x, y)| d | (x ^ y)) == 0
}

/// Ticks of a step command: the largest motor count.
pub fn ticks(steps: &Steps) -> u64 {
    steps.iter().map(|s| s.unsigned_abs()).max().unwrap_or(0)
}

#[cfg(test)]
mod split_tests {
    use super::*;

    #[test]
    fn split_parts_fit_and_add_up() {
        for (steps, max) in [
            (&[70_000, -3, 0, 12, 0, -65_535][..], 32_767u64),
            (&[5, 5, 5, 5, 5, 5], 2),
            (&[100, 0, 0, 0, 0, 0], 100),
            (&[-7, 3, 0, 0, 0, 1, 0, 9], 1),
        ] {
            let steps = Steps::from_slice(steps);
            let parts = split(&steps, max);
            assert_eq!(parts.len() as u64, ticks(&steps).div_ceil(max).max(1));
            let mut sum = Steps::ZERO;
            for p in &parts {
                assert!(ticks(p) <= max, "{p:?} within {max}");
                sum = sum.apply(p);
            }
            assert_eq!(sum, steps);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolation_ends_exactly_and_moves_one_step_per_tick() {
        let s = Steps::from_slice(&[0, -100, -829, -1406, 1406, 7]);
        let n = ticks(&s);
        assert_eq!(interpolate(&s, n, n), s);
        let mut prev = Steps::ZERO;
        for t in 1..=n {
            let p = interpolate(&s, t, n);
            for i in 0..6 {
                assert!((p[i] - prev[i]).abs() <= 1);
            }
            prev = p;
        }
    }
}
