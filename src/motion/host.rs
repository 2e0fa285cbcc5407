//! The host side of motion: owns the machine, the host's step counters (all
//! an open-loop arm knows of its pose), the speed, the assumed temperature
//! and the trace sink. [`Host::execute`] plans an [`Op`] with the one
//! planner and sends its commands; nothing else moves the arm.

use super::errors::MotionError;
use super::ramp::{Held, Ramp, guarded_speed, unguarded};
use super::record::{EventKind, NoTrace, SensorEvent, TraceRow, TraceSink};
use super::results::{Echo, LineOutcome, PoseInfo, Ranging, SweepResult};
use super::sweep::SonarModel;
use super::{Op, Plan, plan};
use crate::kinematics::{Arm, Pose, Steps};
use crate::machine::timing::{Clock, Link};
use crate::machine::{Cond, Machine, MachineError, Sensors, StepCommand, StepResult, Told};
use std::collections::VecDeque;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// What an executed [`Op`] gave back.
#[derive(Debug, Clone, PartialEq)]
pub enum Done {
    /// It moved (or set a setting) and has nothing to tell.
    Moved,
    Line(LineOutcome),
    /// The gripper closed; whether its condition held.
    Grip {
        fired: bool,
    },
    Range(Ranging),
    Sweep(SweepResult),
}

pub struct Host {
    arm: Arm,
    machine: Box<dyn Machine>,
    counters: Steps,
    speed: u32,
    /// The air temperature the host assumes for ranging, °C.
    temperature_c: f64,
    trace: Box<dyn TraceSink>,
    cancel: Arc<AtomicBool>,
    /// Source line of the statement now running (for the trace).
    line: usize,
    /// Step commands sent.
    commands: u64,
    /// The last sensor reading taken.
    last_sensors: Option<Sensors>,
    /// The last ranging.
    last_range: Option<Ranging>,
    /// The step command (counted from 1, as `commands`) during which the
    /// link failed: how far it moved is not known, so from it on the pose is
    /// unknown; `counters` stay where the last answered command left them.
    unknown_since: Option<u64>,
    /// The caller's mark of the statement now running (the VM: its
    /// instruction), kept with every command it sends.
    origin: usize,
    /// The mark of the statement whose command sent ahead failed after
    /// that statement had returned: the last error is its.
    late: Option<usize>,
    /// Step commands sent ahead ([`Machine::step_ahead`]) and not yet
    /// answered, oldest first.
    ahead: VecDeque<Sent>,
    sent_ids: u64,
    /// The arm's time: how long what has been sent takes on a real arm
    /// (docs/profile.md, "Timing"), whichever machine runs it.
    clock: Clock,
    /// Told of each point the clock reaches (`--realtime`, the progress
    /// line); `None`, the usual case, costs one branch.
    watch: Option<Box<dyn Watch>>,
    /// The trace's columns for this arm.
    layout: &'static super::record::TraceLayout,
    /// The profile's ramps on this link (`[motion]`), if it has them.
    ramp: Option<Ramp>,
    /// What the run should be told once (a search's speed clamped).
    notes: Vec<String>,
    /// The last unguarded motion, not sent yet: the next statement says
    /// whether the speed is carried into it ([`super::ramp::Held`]); with
    /// the line and the mark of the statement it is.
    held: Option<(Held, usize, usize)>,
}

/// Who watches a run as it happens: told as each motion statement begins
/// and after each step command's result, sensor read, ranging and `wait`,
/// when `host.clock` has moved on.
pub trait Watch {
    fn at(&mut self, host: &Host);
}

/// A step command on its way: who sent it, and its steps.
struct Sent {
    id: u64,
    line: usize,
    origin: usize,
    steps: Steps,
}

impl Host {
    pub fn new(arm: Arm, machine: Box<dyn Machine>) -> Host {
        let speed = arm.profile.default_speed;
        let t = arm.profile.sonar.calibrated_at_c;
        let timing = &arm.profile.timing;
        let link = machine.link().unwrap_or_else(|| Link::assumed(timing));
        let clock = Clock::new(link, timing);
        let layout = super::record::TraceLayout::of(&arm);
        let ramp = Ramp::of(&arm.profile.motion, link.step_rate);
        Host {
            arm,
            machine,
            counters: Steps::ZERO,
            speed,
            temperature_c: t,
            trace: Box::new(NoTrace),
            cancel: Arc::new(AtomicBool::new(false)),
            line: 0,
            commands: 0,
            last_sensors: None,
            last_range: None,
            unknown_since: None,
            origin: 0,
            late: None,
            ahead: VecDeque::new(),
            sent_ids: 0,
            clock,
            watch: None,
            layout,
            ramp,
            notes: Vec::new(),
            held: None,
        }
    }

    // The host's state, read: what the VM, the REPL and the pictures show.

    pub fn arm(&self) -> &Arm {
        &self.arm
    }
    /// The host's step counters: all an open-loop arm knows of its pose.
    pub fn counters(&self) -> Steps {
        self.counters
    }
    /// The speed setting sent with every step command.
    pub fn speed(&self) -> u32 {
        self.speed
    }
    /// The air temperature the host assumes for ranging, °C.
    pub fn temperature_c(&self) -> f64 {
        self.temperature_c
    }
    /// Step commands sent.
    pub fn commands(&self) -> u64 {
        self.commands
    }
    /// Source line of the statement now running.
    pub fn statement_line(&self) -> usize {
        self.line
    }
    /// The sensors as last read, if they have been.
    pub fn last_sensors(&self) -> Option<Sensors> {
        self.last_sensors
    }
    /// The last ranging, if any.
    pub fn last_range(&self) -> Option<Ranging> {
        self.last_range
    }
    /// The arm's clock.
    pub fn clock(&self) -> &Clock {
        &self.clock
    }
    /// Notes for the run's end (each once): a search's speed clamped.
    pub fn notes(&self) -> &[String] {
        &self.notes
    }
    /// The trace's columns for this arm.
    pub fn layout(&self) -> &'static super::record::TraceLayout {
        self.layout
    }
    /// The flag a cancel (Ctrl-C, `--timeout`) sets.
    pub fn cancel(&self) -> &Arc<AtomicBool> {
        &self.cancel
    }
    pub fn machine(&self) -> &dyn Machine {
        self.machine.as_ref()
    }
    /// The machine, for what only it can answer or do (`held`, `stop`).
    pub fn machine_mut(&mut self) -> &mut dyn Machine {
        self.machine.as_mut()
    }

    // The host set up by its owner, before it runs.

    /// The arm stands at `c` (where a board's journal, or a session, says).
    pub fn start_at(&mut self, c: Steps) {
        self.counters = c;
    }
    pub fn set_cancel(&mut self, cancel: Arc<AtomicBool>) {
        self.cancel = cancel;
    }
    pub fn set_watch(&mut self, watch: Option<Box<dyn Watch>>) {
        self.watch = watch;
    }
    /// Where the trace goes; replacing it drops (and so flushes) the last.
    pub fn set_trace(&mut self, trace: Box<dyn TraceSink>) {
        self.trace = trace;
    }

    // The caller's marks.

    /// A statement begins: its line (for the trace) and the caller's mark
    /// (the VM's instruction), kept with every command it sends.
    pub fn begin_statement(&mut self, line: usize, origin: usize) {
        self.line = line;
        self.origin = origin;
    }
    /// The mark of the statement whose command sent ahead failed after it
    /// had returned (the last error is its), taken.
    pub fn take_late(&mut self) -> Option<usize> {
        self.late.take()
    }
    /// The last ranging is not news any more (the REPL has shown it).
    pub fn forget_range(&mut self) {
        self.last_range = None;
    }

    /// Where the arm will stand when the commands sent ahead have run (all
    /// of an unguarded command's steps, or an error): the counters.
    fn planned(&self) -> Steps {
        let sent = self
            .ahead
            .iter()
            .fold(self.counters, |c, s| c.apply(&s.steps));
        match &self.held {
            Some((h, ..)) => h.moves.iter().fold(sent, |c, m| c.apply(m)),
            None => sent,
        }
    }

    /// Whether commands sent ahead are still unanswered, on the machine or
    /// on the arm's clock (where a board with a queue would still run them).
    pub fn has_ahead(&self) -> bool {
        self.held.is_some() || !self.ahead.is_empty() || self.clock.busy()
    }

    /// Wait for the commands sent ahead to end and account for them. A
    /// failure among them is the error of the statement that sent it
    /// (its mark in [`Host::late`]).
    pub fn settle(&mut self) -> Result<(), MotionError> {
        // A held motion comes to rest and goes first.
        self.release()?;
        // The clock waits as a board's host would, whichever machine runs
        // (for what is still ahead, once it is accounted for, below).
        if self.ahead.is_empty() {
            self.clock.settle();
            return Ok(());
        }
        let mut machine = std::mem::replace(&mut self.machine, Box::new(Unplugged));
        let mut failed: Option<(usize, MachineError)> = None;
        machine.settle(&mut |cmd, r| {
            let (line, origin) = match self.ahead.pop_front() {
                Some(s) => (s.line, s.origin),
                None => (self.line, self.origin),
            };
            self.account_at(cmd, &r, line);
            let bad = match r {
                Ok(x) if !x.fired && x.made == cmd.steps => None,
                Ok(x) => Some(MachineError::Board(format!(
                    "the machine made {:?} of {:?} steps without its condition firing",
                    x.made, cmd.steps
                ))),
                Err(e) => Some(e),
            };
            if failed.is_none()
                && let Some(e) = bad
            {
                failed = Some((origin, e));
            }
            failed.is_none()
        });
        self.machine = machine;
        // What the machine discarded after a failure never ran.
        self.ahead.clear();
        // Their answers are in: the clock waited for them too.
        self.clock.settle();
        if let Some((origin, e)) = failed {
            self.late = Some(origin);
            return Err(e.into());
        }
        Ok(())
    }

    pub fn pose(&self) -> Pose {
        self.arm.pose(&self.counters)
    }

    /// The pose as a script reads it.
    pub fn pose_info(&self) -> PoseInfo {
        PoseInfo::at(&self.arm, &self.counters)
    }

    fn check_cancel(&self) -> Result<(), MotionError> {
        if self.cancel.load(Ordering::Relaxed) {
            return Err(MotionError::Cancelled);
        }
        Ok(())
    }

    /// Tell the watcher, if any, where the clock stands.
    fn watched(&mut self) {
        if let Some(mut w) = self.watch.take() {
            w.at(self);
            self.watch = Some(w);
        }
    }

    /// A cancel that came while the watcher paced a motion or a wait stops
    /// the run there, even at its last statement.
    fn paced_cancel(&self) -> Result<(), MotionError> {
        if self.watch.is_some() {
            return self.check_cancel();
        }
        Ok(())
    }

    /// Plan an operation from where the arm stands and carry it out.
    pub fn execute(&mut self, op: &Op) -> Result<Done, MotionError> {
        // A statement begins (the progress line shows it).
        self.watched();
        let planned = plan(&self.arm, &self.planned(), op)?;
        // With ramps on a link with a queue, an unguarded motion is held
        // until the next statement shows how it ends; anything else brings
        // the held one to rest first.
        if let Some(ramp) = self.ramp.filter(|_| self.clock.link().window > 1) {
            match planned {
                Plan::Ptp(d) => {
                    self.hold(&ramp, &[d])?;
                    return Ok(Done::Moved);
                }
                Plan::Line {
                    increments,
                    guard: None,
                    edge,
                } => {
                    self.hold(&ramp, &increments)?;
                    return Ok(Done::Line(LineOutcome {
                        found: false,
                        increments: increments.len() as u64,
                        pose: PoseInfo::at(&self.arm, &self.planned()),
                        edge,
                    }));
                }
                Plan::Line { guard: Some(_), .. }
                | Plan::GripClose { .. }
                | Plan::Sweep(_)
                | Plan::Range
                | Plan::Speed(_)
                | Plan::Temperature(_)
                | Plan::Wait(_) => self.release()?,
            }
        }
        // Unguarded motions go ahead on a machine with a queue; everything
        // else waits for the arm to stand still (settings need not).
        let ahead = self.machine.sends_ahead();
        // The clock goes ahead where a board with a queue would, whatever
        // machine runs (one that does not send ahead has nothing to settle).
        let clock_ahead = self.clock.link().window > 1;
        match planned {
            Plan::Ptp(d) if ahead => {
                if !d.is_zero() {
                    self.line(&[d], None, None, true)?;
                }
                return Ok(Done::Moved);
            }
            Plan::Line {
                increments,
                guard: None,
                edge,
            } if ahead => return self.line(&increments, None, edge, true),
            // Where the estimate waits too (`arm check --time`); the clock
            // sends ahead when its link has a queue, whatever the machine.
            Plan::Ptp(_)
            | Plan::Line { .. }
            | Plan::GripClose { .. }
            | Plan::Sweep(_)
            | Plan::Range
            | Plan::Speed(_)
            | Plan::Temperature(_)
            | Plan::Wait(_) => {
                if super::charge::waits_before(&planned, ahead || clock_ahead) {
                    self.settle()?;
                }
            }
        }
        match planned {
            Plan::Ptp(d) => {
                self.send_ptp(d)?;
                Ok(Done::Moved)
            }
            Plan::Line {
                increments,
                guard,
                edge,
            } => self.line(&increments, guard.as_ref(), edge, false),
            Plan::GripClose { steps, until } => {
                let fired = if steps.is_zero() {
                    until.holds(&self.sensors()?)
                } else {
                    let fired = self.send(steps, Some(&until))?.fired;
                    self.clock.settle();
                    fired
                };
                Ok(Done::Grip { fired })
            }
            Plan::Sweep(turns) => {
                let mut readings = Vec::with_capacity(turns.len());
                for (_, d) in turns {
                    self.send_ptp(d)?;
                    readings.push(self.range()?);
                }
                let result = super::sweep::analyse_with(readings, &self.sonar_model());
                self.trace.sweep(&result);
                Ok(Done::Sweep(result))
            }
            Plan::Range => Ok(Done::Range(self.range()?)),
            Plan::Speed(s) => {
                self.speed = s;
                Ok(Done::Moved)
            }
            Plan::Temperature(t) => {
                self.temperature_c = t;
                Ok(Done::Moved)
            }
            Plan::Wait(seconds) => {
                self.dwell(seconds)?;
                Ok(Done::Moved)
            }
        }
    }

    /// Hold an unguarded motion's `moves`, sending the one held before it,
    /// ended at the junction's level (the speed carried into these).
    fn hold(&mut self, ramp: &Ramp, moves: &[Steps]) -> Result<(), MotionError> {
        self.check_cancel()?;
        let mut next = Held {
            moves: moves.to_vec(),
            speed: self.speed,
            entry: ramp.start_speed(),
        };
        if let Some((h, line, origin)) = self.held.take() {
            next.entry = ramp.junction(&h, &next);
            self.send_held(ramp, h, line, origin, next.entry)?;
        }
        if next.moves.iter().any(|m| !m.is_zero()) {
            self.held = Some((next, self.line, self.origin));
        }
        Ok(())
    }

    /// Send the held motion, if any, ending at rest.
    fn release(&mut self) -> Result<(), MotionError> {
        match (self.held.take(), self.ramp) {
            (Some((h, line, origin)), Some(ramp)) => {
                self.send_held(&ramp, h, line, origin, ramp.start_speed())
            }
            (Some(_), None) | (None, _) => Ok(()),
        }
    }

    /// Send a held motion's commands, ending at level `exit`, as its own
    /// statement's (the trace's line; a failure is its error).
    fn send_held(
        &mut self,
        ramp: &Ramp,
        h: Held,
        line: usize,
        origin: usize,
        exit: u32,
    ) -> Result<(), MotionError> {
        let cmds = h.commands(ramp, self.machine.max_steps(), exit);
        let mine = (self.line, self.origin);
        (self.line, self.origin) = (line, origin);
        let ahead = self.machine.sends_ahead();
        let r = self
            .send_cmds(&cmds, false, ahead)
            .and_then(|(n, _, queued)| {
                if queued == 0 && (n as usize) < cmds.len() {
                    self.check_cancel()?;
                    return Err(MotionError::Machine(MachineError::Board(format!(
                        "the machine ran {n} of the motion's {} commands",
                        cmds.len()
                    ))));
                }
                Ok(())
            });
        (self.line, self.origin) = mine;
        if r.is_err() && self.late.is_none() {
            self.late = Some(origin);
        }
        r
    }

    /// A dwell: real time on a machine that keeps it (a board; the host
    /// sleeps, in short slices so a cancel is heard), none on the simulator.
    /// Either way the trace records it as an event with its seconds, so a
    /// time estimate can add them (docs/language.md, `wait`).
    fn dwell(&mut self, seconds: f64) -> Result<(), MotionError> {
        self.check_cancel()?;
        self.clock.dwell(seconds);
        if self.machine.keeps_time() {
            let end = std::time::Instant::now() + std::time::Duration::from_secs_f64(seconds);
            loop {
                let now = std::time::Instant::now();
                if now >= end {
                    break;
                }
                std::thread::sleep((end - now).min(std::time::Duration::from_millis(50)));
                self.check_cancel()?;
            }
        }
        let event = SensorEvent {
            frame: self.commands as usize,
            line: self.line,
            kind: EventKind::Dwell { seconds },
        };
        self.trace.event(&event);
        self.watched();
        self.paced_cancel()
    }

    /// Send one step command; the counters follow what the machine made.
    /// A command longer than the machine's `max_steps` goes in parts
    /// ([`crate::machine::split`]) until one's condition fires.
    pub fn send(&mut self, steps: Steps, until: Option<&Cond>) -> Result<StepResult, MotionError> {
        let cmds = self.commands_for(&[steps], until);
        let mut made = Steps::ZERO;
        for cmd in cmds {
            self.check_cancel()?;
            let result = self.machine.step(&cmd);
            self.account_at(&cmd, &result, self.line);
            let r = result?;
            self.paced_cancel()?;
            made = made.apply(&r.made);
            if r.fired {
                return Ok(StepResult { made, fired: true });
            }
        }
        Ok(StepResult { made, fired: false })
    }

    /// The step commands of a motion's moves: an unguarded one ramped as the
    /// profile says ([`super::ramp`]), a guarded one at or below the start
    /// rate; each within the machine's `max_steps`.
    fn commands_for(&mut self, moves: &[Steps], until: Option<&Cond>) -> Vec<StepCommand> {
        let max = self.machine.max_steps();
        match until {
            None => unguarded(self.ramp.as_ref(), moves, self.speed, max),
            Some(c) => {
                let speed = guarded_speed(self.ramp.as_ref(), self.speed);
                if speed < self.speed {
                    let note = format!(
                        "guarded moves ran at speed {speed}, not {}: a motion a sensor may stop at \
                         any motor step runs at or below the profile's start rate \
                         (`motion.start_steps_per_s`)",
                        self.speed
                    );
                    if !self.notes.contains(&note) {
                        self.notes.push(note);
                    }
                }
                let command = |steps| StepCommand {
                    speed,
                    steps,
                    until: Some(c.clone()),
                };
                // No allocation for an increment that needs no splitting.
                let mut cmds = Vec::with_capacity(moves.len());
                for s in moves {
                    match max {
                        Some(m) if crate::machine::ticks(s) > m => {
                            cmds.extend(crate::machine::split(s, m).into_iter().map(command))
                        }
                        Some(_) | None => cmds.push(command(*s)),
                    }
                }
                cmds
            }
        }
    }

    /// The counters, the trace row and the sensor event of a command's
    /// result; `line` is the statement that sent it.
    fn account_at(
        &mut self,
        cmd: &StepCommand,
        result: &Result<StepResult, MachineError>,
        line: usize,
    ) {
        let made = match result {
            Ok(r) => r.made,
            Err(MachineError::Collision { made, .. })
            | Err(MachineError::Cancelled { made })
            | Err(MachineError::Stalled { made, .. }) => *made,
            Err(_) => Steps::ZERO,
        };
        self.counters = self.counters.apply(&made);
        self.commands += 1;
        let fired = matches!(result, Ok(StepResult { fired: true, .. }));
        let t = self.clock.motion(cmd, &made, fired);
        if matches!(result, Err(MachineError::Io(_))) && self.unknown_since.is_none() {
            self.unknown_since = Some(self.commands);
        }
        if self.trace.keeps_rows() {
            let row = TraceRow {
                line,
                speed: cmd.speed,
                steps: made,
                pose: self.pose(),
                t,
                layout: self.layout,
            };
            self.trace.row(&row);
        }
        if let (Ok(StepResult { fired: true, .. }), Some(c)) = (result, &cmd.until) {
            let event = SensorEvent {
                frame: self.commands as usize,
                line,
                kind: EventKind::Fired(c.to_string()),
            };
            self.trace.event(&event);
        }
        self.watched();
    }

    /// Send a point-to-point command, unless it is empty.
    fn send_ptp(&mut self, d: Steps) -> Result<(), MotionError> {
        if !d.is_zero() {
            self.send(d, None)?;
        }
        Ok(())
    }

    /// Stream a line's increments; a guarded one stops where its condition
    /// holds. They go to the machine together ([`Machine::step_all`]), so a
    /// board with a queue moves from one to the next without a pause. With
    /// `ahead` (unguarded only) it may return before they have run
    /// ([`Machine::step_ahead`]), with the pose they end at; results of
    /// earlier statements' commands come first.
    fn line(
        &mut self,
        increments: &[Steps],
        guard: Option<&Cond>,
        edge: Option<crate::kinematics::KinError>,
        ahead: bool,
    ) -> Result<Done, MotionError> {
        self.check_cancel()?;
        let cmds = self.commands_for(increments, guard);
        let (n, found, queued) = self.send_cmds(&cmds, guard.is_some(), ahead)?;
        if queued > 0 {
            // Sent ahead: the pose is where they end.
            return Ok(Done::Line(LineOutcome {
                found: false,
                increments: if self.ramp.is_none() {
                    cmds.len()
                } else {
                    increments.len()
                } as u64,
                pose: PoseInfo::at(&self.arm, &self.planned()),
                edge,
            }));
        }
        if !found && (n as usize) < cmds.len() {
            self.check_cancel()?;
            return Err(MotionError::Machine(MachineError::Board(format!(
                "the machine ran {n} of the line's {} increments",
                cmds.len()
            ))));
        }
        Ok(Done::Line(LineOutcome {
            found,
            // A ramp cuts increments into commands: all of them ran.
            increments: if found || self.ramp.is_none() {
                n
            } else {
                increments.len() as u64
            },
            pose: self.pose_info(),
            edge: if found { None } else { edge },
        }))
    }

    /// Send step commands together (ahead, on a machine with a queue, when
    /// `ahead`); `guarded` ones' host waits for their answers. Gives how
    /// many of them were answered, whether a condition fired, and how many
    /// are still queued.
    fn send_cmds(
        &mut self,
        cmds: &[StepCommand],
        guarded: bool,
        ahead: bool,
    ) -> Result<(u64, bool, usize), MotionError> {
        let first = self.sent_ids;
        // The book of commands on their way, kept where a result told may
        // be an earlier statement's or may be left unanswered, or a watcher
        // may look; otherwise every result told is this line's, of this
        // statement (what an empty book gives), and none is left.
        let book =
            ahead || !self.ahead.is_empty() || self.machine.sends_ahead() || self.watch.is_some();
        if book {
            self.ahead.reserve(cmds.len());
            for c in cmds {
                self.ahead.push_back(Sent {
                    id: self.sent_ids,
                    line: self.line,
                    origin: self.origin,
                    steps: c.steps,
                });
                self.sent_ids += 1;
            }
        } else {
            self.sent_ids += cmds.len() as u64;
        }
        // Version 3 packs them several to a command: the clock too.
        self.clock.batch(cmds);
        let mut machine = std::mem::replace(&mut self.machine, Box::new(Unplugged));
        let cancel = self.cancel.clone();
        let mut told = Telling {
            host: self,
            first,
            n: 0,
            found: false,
            failed: None,
            cancel,
        };
        if ahead {
            machine.step_ahead(cmds, &mut |c, r| told.one(c, r));
        } else {
            machine.step_told(cmds, &mut told);
        }
        let Telling {
            n, found, failed, ..
        } = told;
        self.machine = machine;
        let queued = self.machine.queued();
        if queued == 0 {
            // What the machine discarded after a stop never ran.
            self.ahead.clear();
        }
        if guarded {
            // A guarded line's host waits for its answers.
            self.clock.settle();
        }
        if let Some(e) = failed {
            return Err(e);
        }
        self.paced_cancel()?;
        Ok((n, found, queued))
    }

    pub fn sensors(&mut self) -> Result<Sensors, MotionError> {
        self.settle()?;
        let s = self.machine.sensors()?;
        self.clock.sense();
        self.watched();
        self.last_sensors = Some(s);
        Ok(s)
    }

    /// The sensor model the sweep analysis fits, at the assumed temperature.
    pub fn sonar_model(&self) -> SonarModel {
        SonarModel::new(&self.arm.profile, self.temperature_c)
    }

    /// One ranging in the waist's direction.
    fn range(&mut self) -> Result<Ranging, MotionError> {
        self.check_cancel()?;
        self.clock.settle();
        let echo = self.machine.range()?;
        self.clock.range(echo);
        self.watched();
        let direction = self.pose().bearing;
        let sonar = &self.arm.profile.sonar;
        let fwd = self.arm.profile.geometry.sonar_forward_mm;
        let echo = echo.map(|count| {
            let sensor_mm = sonar.distance_mm(count, self.temperature_c);
            Echo {
                count,
                sensor_mm,
                distance: sensor_mm + fwd,
            }
        });
        let r = Ranging { direction, echo };
        self.last_range = Some(r);
        let event = SensorEvent {
            frame: self.commands as usize,
            line: self.line,
            kind: EventKind::Range {
                direction,
                distance: r.distance(),
            },
        };
        self.trace.event(&event);
        Ok(r)
    }

    /// When the pose is unknown (the link failed during a step command):
    /// since which command, and the last pose the board acknowledged.
    pub fn unknown_text(&self) -> Option<String> {
        let n = self.unknown_since?;
        Some(format!(
            "the arm's position is unknown since step command {n}: the link to the machine \
             failed during it, so how far it moved is not known; after command {} (the last \
             answered) it stood at {}",
            n - 1,
            self.where_text()
        ))
    }

    /// "X=… Z=… (waist …°, shoulder …°, elbow …°)".
    pub fn where_text(&self) -> String {
        self.arm.where_text(&self.counters)
    }

    /// A runtime error's note: where the arm stopped and what it sensed. With
    /// `read_now` the sensors are read where it stands (the machine still
    /// answers); otherwise the last reading is quoted.
    pub fn state_note(&mut self, read_now: bool) -> String {
        if let Some(text) = self.unknown_text() {
            return text;
        }
        let mut note = format!("the arm stopped at {}", self.where_text());
        let now = if read_now { self.sensors().ok() } else { None };
        match (now, self.last_sensors) {
            (Some(s), _) => note.push_str(&format!("; it senses: {}", sensed_text(&s))),
            (None, Some(s)) => note.push_str(&format!("; it last sensed: {}", sensed_text(&s))),
            (None, None) => note.push_str("; its sensors were not read"),
        }
        if let Some(r) = self.last_range {
            let dir = r.direction;
            note.push_str(&match r.distance() {
                Some(d) => format!("; the last ranging, at waist {dir:.2}°, saw {d:.1} mm"),
                None => format!("; the last ranging, at waist {dir:.2}°, had no echo"),
            });
        }
        note
    }
}

/// The host told a line's results ([`Host::send_cmds`]): how many of its
/// own were answered, whether a condition fired, the first failure.
struct Telling<'a> {
    host: &'a mut Host,
    /// The line's first command's id: those before it are earlier
    /// statements' (sent ahead).
    first: u64,
    n: u64,
    found: bool,
    failed: Option<MotionError>,
    cancel: Arc<AtomicBool>,
}

impl Telling<'_> {
    fn go_on(&self) -> bool {
        self.failed.is_none() && !self.found && !self.cancel.load(Ordering::Relaxed)
    }
}

impl Told for Telling<'_> {
    fn one(&mut self, cmd: &StepCommand, r: Result<StepResult, MachineError>) -> bool {
        let host = &mut *self.host;
        let (line, origin, id) = match host.ahead.pop_front() {
            Some(s) => (s.line, s.origin, s.id),
            None => (host.line, host.origin, self.first),
        };
        host.account_at(cmd, &r, line);
        let mine = id >= self.first;
        if mine {
            self.n += 1;
        } else if !matches!(&r, Ok(x) if !x.fired && crate::machine::same(&x.made, &cmd.steps)) {
            // An earlier statement's command, sent ahead, failed late.
            host.late = Some(origin);
        }
        match r {
            Ok(r) if r.fired => self.found = true,
            // A machine makes every step of an increment unless its condition fires.
            Ok(r) if !crate::machine::same(&r.made, &cmd.steps) => {
                self.failed = Some(MotionError::Machine(MachineError::Board(format!(
                    "the machine made {:?} of {:?} steps without its condition firing",
                    r.made, cmd.steps
                ))));
            }
            Ok(_) => {}
            // The first failure is the run's (a stall, then the refusals behind it).
            Err(e) if self.failed.is_none() => self.failed = Some(e.into()),
            Err(_) => {}
        }
        self.go_on()
    }

    /// A stretch made whole, told at once where nothing looks at each
    /// command: no book (each is this line's own, of this statement), no
    /// watcher, no trace rows (the sink asked once a stretch). Then each
    /// one's account is what [`Host::account_at`] does for a whole,
    /// unfired result: the counters (by the stretch's sum), the count,
    /// the clock. A cancel is heard at the stretch's end rather than
    /// after each command (the simulator makes a stretch in microseconds).
    fn made(&mut self, cmds: &[StepCommand], sum: &Steps) -> (usize, bool) {
        let host = &mut *self.host;
        if !host.ahead.is_empty() || host.watch.is_some() || host.trace.keeps_rows() {
            return crate::machine::each_made(self, cmds);
        }
        host.counters = host.counters.apply(sum);
        host.clock.made(cmds);
        host.commands += cmds.len() as u64;
        self.n += cmds.len() as u64;
        (cmds.len(), self.go_on())
    }
}

/// Stands in for the machine while [`Host::line`] lends it out.
struct Unplugged;

impl Machine for Unplugged {
    fn name(&self) -> String {
        "no machine".into()
    }
    fn step(&mut self, _: &StepCommand) -> Result<StepResult, MachineError> {
        Err(MachineError::Io("no machine".into()))
    }
    fn sensors(&mut self) -> Result<Sensors, MachineError> {
        Err(MachineError::Io("no machine".into()))
    }
    fn range(&mut self) -> Result<crate::machine::Echo, MachineError> {
        Err(MachineError::Io("no machine".into()))
    }
    fn stop(&mut self) -> Result<(), MachineError> {
        Ok(())
    }
}

/// The fingertip sensors in words.
pub fn sensed_text(s: &Sensors) -> String {
    let beam = |b: bool| if b { "blocked" } else { "clear" };
    let touch = match (s.touch_left, s.touch_right) {
        (false, false) => "touch switches open",
        (true, false) => "left touch switch closed",
        (false, true) => "right touch switch closed",
        (true, true) => "both touch switches closed",
    };
    format!(
        "upper beam {}, lower beam {}, {touch}",
        beam(s.upper_blocked),
        beam(s.lower_blocked)
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::JointTarget;
    use crate::kinematics::line::Axis;
    use crate::machine::sim::Sim;
    use crate::motion::LineBound;
    use crate::profile::Profile;
    use crate::world::default_world;
    use std::rc::Rc;

    /// A small deterministic generator (xorshift64*).
    struct Rand(u64);

    impl Rand {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 >> 12;
            self.0 ^= self.0 << 25;
            self.0 ^= self.0 >> 27;
            (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// What a host tells of itself after an op: its answer, the counters,
    /// the commands sent and the clock.
    fn state(host: &Host, done: &Result<Done, MotionError>) -> String {
        format!(
            "{done:?} {:?} {} {} {}",
            host.counters(),
            host.commands(),
            host.clock().now(),
            host.clock().end()
        )
    }

    /// Lines told a stretch at once (the simulator taking the check's
    /// answers, the host accounting a stretch together) end as lines told
    /// command by command (a simulator asking its world of each, and a
    /// host keeping trace rows): the same answers, counters, commands and
    /// clock after every op, and a row for every command.
    #[test]
    fn lines_told_a_stretch_at_once_are_lines_told_one_by_one() {
        let arm = Arm::new(Profile::rm101());
        let mut r = Rand(26);
        let (mut met, mut taken) = (0, 0);
        for case in 0..60 {
            let t = JointTarget::KEEP
                .set(0, (r.next() - 0.5) * 40.0)
                .set(1, 15.0 + r.next() * 30.0)
                .set(2, 60.0 + r.next() * 40.0);
            let Ok(start) = arm.joint_move(&Steps::ZERO, &t) else {
                continue;
            };
            let ops: Vec<Op> = (0..4)
                .map(|_| Op::Line {
                    axis: if r.next() < 0.5 {
                        Axis::Horizontal
                    } else {
                        Axis::Vertical
                    },
                    at: None,
                    d: (r.next() - 0.5) * 4.0,
                    bound: LineBound::Count(16 + (r.next() * 60.0) as u64),
                    guard: None,
                })
                .collect();
            // The check's simulator follows each line from where the last ended.
            let mut learning = Sim::new(arm.clone(), Box::new(default_world()));
            learning.learn();
            learning.set_counters(start);
            for op in &ops {
                let from = learning.counters();
                let Ok(Plan::Line { increments, .. }) = plan(&arm, &from, op) else {
                    break;
                };
                if learning.follow(&increments).is_err() {
                    break;
                }
            }
            let Some(answers) = learning.clear() else {
                panic!("a world answers");
            };
            taken += answers.len();
            let answers = Rc::new(answers);
            let host_on = |take: bool, rows: bool| {
                let mut sim = Sim::new(arm.clone(), Box::new(default_world()));
                if take {
                    assert!(sim.take_clear(&answers));
                }
                sim.set_counters(start);
                let mut host = Host::new(arm.clone(), Box::new(sim));
                host.start_at(start);
                let kept: Rc<std::cell::RefCell<Vec<TraceRow>>> = Rc::default();
                if rows {
                    host.set_trace(Box::new(Rows(kept.clone())));
                }
                let seen: Vec<String> = ops
                    .iter()
                    .map(|op| {
                        let done = host.execute(op);
                        state(&host, &done)
                    })
                    .collect();
                (seen, kept.borrow().len() as u64, host.commands())
            };
            let (fast, _, _) = host_on(true, false);
            let (exact, rows, commands) = host_on(false, true);
            assert_eq!(fast, exact, "case {case}");
            assert_eq!(rows, commands, "case {case}: a row a command");
            // Taking the answers with rows kept: each told one by one.
            assert_eq!(host_on(true, true).0, exact, "case {case}: rows kept");
            met += exact.iter().any(|s| s.contains("Collision")) as usize;
        }
        // The lines both run into the box and pass it clear.
        assert!(met > 3 && taken > 1000, "{met} collisions, {taken} taken");
    }

    /// A sink keeping its rows where the test reads them.
    struct Rows(Rc<std::cell::RefCell<Vec<TraceRow>>>);

    impl TraceSink for Rows {
        fn row(&mut self, row: &TraceRow) {
            self.0.borrow_mut().push(*row);
        }
    }
}
