//! The host side of motion: owns the machine, the host's step counters (all
//! an open-loop arm knows of its pose), the speed, the assumed temperature and
//! the trace. Every motion, from the VM or from Rhai, goes through here.

use crate::machine::Cond;
use crate::kinematics::line::{Extent, Increment, LineSpec};
use crate::kinematics::{Arm, GRIP, KinError, Pose, Steps};
use crate::machine::{Machine, MachineError, Sensors, StepCommand, StepResult};
use crate::value::Value;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// One row of the trace: a step command and the pose after it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    pub line: usize,
    pub speed: u32,
    pub steps: Steps,
    pub pose: Pose,
}

/// The trace CSV header (the format golden tests compare).
pub const TRACE_HEADER: &str = "line,speed,m1,m2,m3,m4,m5,m6,waist,shoulder,elbow,x,z";

impl TraceRow {
    /// The row as CSV, 4 decimals.
    pub fn csv(&self) -> String {
        let s = &self.steps;
        let p = &self.pose;
        format!(
            "{},{},{},{},{},{},{},{},{:.4},{:.4},{:.4},{:.4},{:.4}",
            self.line,
            self.speed,
            s[0],
            s[1],
            s[2],
            s[3],
            s[4],
            s[5],
            p.waist + 0.0,
            p.shoulder + 0.0,
            p.elbow + 0.0,
            p.x + 0.0,
            p.z + 0.0
        )
    }
}

/// Where trace rows go.
pub trait TraceSink {
    fn row(&mut self, row: &TraceRow);
    /// A sensor event (kept for the pictures; most sinks drop them).
    fn event(&mut self, _event: &SensorEvent) {}
    /// A sweep's analysed result (kept for the pictures; most sinks drop them).
    fn sweep(&mut self, _result: &Value) {}
}

/// Something the sensors told during a run, and where in the trace.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorEvent {
    /// Trace rows before it: 0 is the start pose, k the pose after row k − 1.
    pub frame: usize,
    /// Source line of the statement that caused it.
    pub line: usize,
    pub kind: EventKind,
}

#[derive(Debug, Clone, PartialEq)]
pub enum EventKind {
    /// A step command stopped at the first motor step at which its condition
    /// (shown as written, e.g. `light`) held.
    Fired(String),
    /// A ranging at this waist angle: the distance from the waist axis, or
    /// none (no echo).
    Range {
        direction: f64,
        distance: Option<f64>,
    },
}

impl TraceSink for Vec<TraceRow> {
    fn row(&mut self, row: &TraceRow) {
        self.push(*row);
    }
}

/// A sink that drops rows.
pub struct NoTrace;
impl TraceSink for NoTrace {
    fn row(&mut self, _: &TraceRow) {}
}

/// Why a motion did not complete.
#[derive(Debug)]
pub enum MotionError {
    Kin(KinError),
    Machine(MachineError),
    Cancelled,
}

impl From<KinError> for MotionError {
    fn from(e: KinError) -> Self {
        MotionError::Kin(e)
    }
}
impl From<MachineError> for MotionError {
    fn from(e: MachineError) -> Self {
        match e {
            MachineError::Cancelled { .. } => MotionError::Cancelled,
            e => MotionError::Machine(e),
        }
    }
}

/// The outcome of a guarded or unguarded line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LineOutcome {
    /// The condition fired (always false without one).
    pub found: bool,
    /// Increments sent.
    pub increments: u64,
}

pub struct Host {
    pub arm: Arm,
    pub machine: Box<dyn Machine>,
    pub counters: Steps,
    pub speed: u32,
    /// The air temperature the host assumes for ranging, °C.
    pub temperature_c: f64,
    pub trace: Box<dyn TraceSink>,
    pub cancel: Arc<AtomicBool>,
    /// Source line of the statement now running (for the trace).
    pub line: usize,
    /// Step commands sent.
    pub commands: u64,
    /// The last sensor reading taken.
    pub last_sensors: Option<Sensors>,
    /// The last ranging: waist angle and distance from the waist axis (none: no echo).
    pub last_range: Option<(f64, Option<f64>)>,
}

impl Host {
    pub fn new(arm: Arm, machine: Box<dyn Machine>) -> Host {
        let speed = arm.profile.default_speed;
        let t = arm.profile.sonar.calibrated_at_c;
        Host {
            arm,
            machine,
            counters: [0; 6],
            speed,
            temperature_c: t,
            trace: Box::new(NoTrace),
            cancel: Arc::new(AtomicBool::new(false)),
            line: 0,
            commands: 0,
            last_sensors: None,
            last_range: None,
        }
    }

    pub fn pose(&self) -> Pose {
        self.arm.pose(&self.counters)
    }

    fn check_cancel(&self) -> Result<(), MotionError> {
        if self.cancel.load(Ordering::Relaxed) {
            return Err(MotionError::Cancelled);
        }
        Ok(())
    }

    /// Send one step command; the counters follow what the machine made.
    pub fn send(&mut self, steps: Steps, until: Option<&Cond>) -> Result<StepResult, MotionError> {
        self.check_cancel()?;
        let cmd = StepCommand {
            speed: self.speed,
            steps,
            until: until.cloned(),
        };
        let result = self.machine.step(&cmd);
        let made = match &result {
            Ok(r) => r.made,
            Err(MachineError::Collision { made, .. }) | Err(MachineError::Cancelled { made }) => {
                *made
            }
            Err(_) => [0; 6],
        };
        self.counters = Arm::apply(&self.counters, &made);
        self.commands += 1;
        let row = TraceRow {
            line: self.line,
            speed: self.speed,
            steps: made,
            pose: self.pose(),
        };
        self.trace.row(&row);
        if let (Ok(StepResult { fired: true, .. }), Some(c)) = (&result, until) {
            let event = SensorEvent {
                frame: self.commands as usize,
                line: self.line,
                kind: EventKind::Fired(c.to_string()),
            };
            self.trace.event(&event);
        }
        Ok(result?)
    }

    /// Send a point-to-point command, unless it is empty.
    fn send_ptp(&mut self, d: Steps) -> Result<(), MotionError> {
        if d != [0; 6] {
            self.send(d, None)?;
        }
        Ok(())
    }

    pub fn home(&mut self) -> Result<(), MotionError> {
        let mut d = [0; 6];
        for (i, v) in d.iter_mut().enumerate() {
            *v = -self.counters[i];
        }
        self.send_ptp(d)
    }

    pub fn joints(&mut self, t: &crate::kinematics::JointTarget) -> Result<(), MotionError> {
        let d = self.arm.joint_move(&self.counters, t)?;
        self.send_ptp(d)
    }

    pub fn move_to(&mut self, x: f64, z: f64, waist: Option<f64>) -> Result<(), MotionError> {
        let d = self.arm.cartesian_move(&self.counters, x, z, waist)?;
        self.send_ptp(d)
    }

    pub fn turn_to(&mut self, deg: f64) -> Result<(), MotionError> {
        let d = self.arm.waist_move(&self.counters, deg)?;
        self.send_ptp(d)
    }

    /// A straight line: planned whole first (so a path that would fail never
    /// starts), then streamed increment by increment.
    pub fn line(
        &mut self,
        spec: LineSpec,
        guard: Option<&Cond>,
    ) -> Result<LineOutcome, MotionError> {
        let start = self.counters;
        for inc in self.arm.line(&start, spec)? {
            inc?;
        }
        let arm = self.arm.clone();
        let mut n = 0;
        let mut planner = arm.line(&start, spec)?;
        // A machine makes every step of an increment unless its condition fires.
        for inc in planner.by_ref() {
            let Increment { steps, .. } = inc?;
            let r = self.send(steps, guard)?;
            n += 1;
            if r.fired {
                return Ok(LineOutcome {
                    found: true,
                    increments: n,
                });
            }
            if r.made != steps {
                return Err(MotionError::Machine(MachineError::Board(format!(
                    "the machine made {:?} of {:?} steps without its condition firing",
                    r.made, steps
                ))));
            }
        }
        Ok(LineOutcome {
            found: false,
            increments: n,
        })
    }

    /// The extent of a line bounded by travel from the current pose.
    pub fn max_extent(&self, horizontal: bool, d: f64, max: f64) -> Extent {
        let p = self.pose();
        let cur = if horizontal { p.x } else { p.z };
        Extent::To(cur + max * d.signum())
    }

    pub fn grip_open(&mut self) -> Result<(), MotionError> {
        let mut d = [0; 6];
        d[GRIP] = -self.counters[GRIP];
        self.send_ptp(d)
    }

    /// Set the gripper opening in mm.
    pub fn grip_width(&mut self, mm: f64) -> Result<(), MotionError> {
        let p = &self.arm.profile;
        if !(0.0..=p.home.grip_open_mm).contains(&mm) {
            return Err(MotionError::Kin(KinError::JointLimit {
                joint: crate::kinematics::Joint::Grip,
                value: mm,
                min: 0.0,
                max: p.home.grip_open_mm,
            }));
        }
        let target = ((mm - p.home.grip_open_mm) / p.steps.grip_mm).round() as i64;
        let mut d = [0; 6];
        d[GRIP] = target - self.counters[GRIP];
        self.send_ptp(d)
    }

    /// Close the gripper until the condition holds; returns whether it did.
    pub fn grip_close(&mut self, until: &Cond, max: Option<u64>) -> Result<bool, MotionError> {
        let closed = self.arm.profile.grip_closed_steps();
        let room = (self.counters[GRIP] - closed).max(0) as u64;
        let n = max.map_or(room, |m| m.min(room));
        let mut d = [0; 6];
        d[GRIP] = -(n as i64);
        if n == 0 {
            return Ok(until.holds(&self.sensors()?));
        }
        Ok(self.send(d, Some(until))?.fired)
    }

    pub fn sensors(&mut self) -> Result<Sensors, MotionError> {
        let s = self.machine.sensors()?;
        self.last_sensors = Some(s);
        Ok(s)
    }

    /// Sensor distance for an echo count, corrected for the assumed temperature.
    pub fn echo_distance(&self, count: u32) -> f64 {
        self.arm.profile.sonar.distance_mm(count, self.temperature_c)
    }

    /// The sensor model the sweep analysis fits, at the assumed temperature.
    pub fn sonar_model(&self) -> crate::vm::sweep::SonarModel {
        crate::vm::sweep::SonarModel::new(&self.arm.profile, self.temperature_c)
    }

    /// One ranging, as a map: `found`, `count`, `sensor_mm` (from the sensor),
    /// `distance` (from the waist axis), `direction` (waist angle).
    pub fn range(&mut self) -> Result<Value, MotionError> {
        self.check_cancel()?;
        let echo = self.machine.range()?;
        let dir = self.pose().waist;
        let fwd = self.arm.profile.geometry.sonar_forward_mm;
        let distance = echo.map(|c| self.echo_distance(c) + fwd);
        self.last_range = Some((dir, distance));
        let event = SensorEvent {
            frame: self.commands as usize,
            line: self.line,
            kind: EventKind::Range {
                direction: dir,
                distance,
            },
        };
        self.trace.event(&event);
        Ok(match echo {
            Some(c) => {
                let d = self.echo_distance(c);
                Value::map([
                    ("found", Value::Bool(true)),
                    ("count", Value::Num(c as f64)),
                    ("sensor_mm", Value::Num(d)),
                    ("distance", Value::Num(d + fwd)),
                    ("direction", Value::Num(dir)),
                ])
            }
            None => Value::map([
                ("found", Value::Bool(false)),
                ("count", Value::Nil),
                ("sensor_mm", Value::Nil),
                ("distance", Value::Nil),
                ("direction", Value::Num(dir)),
            ]),
        })
    }

    /// The pose as a map for scripts, with the fingertip geometry (where the
    /// simulator puts the beams: the hand's pitch included).
    pub fn pose_value(&self) -> Value {
        let p = self.pose();
        let g = &self.arm.profile.geometry;
        let hand = crate::kinematics::Hand::new(&self.arm, &self.counters);
        let pad = g.finger_reach_mm + hand.shift;
        let (tip_x, _) = hand.point(pad, 0.0);
        let (_, beam_z) = hand.point(pad, g.upper_beam_mm);
        let (_, lower_beam_z) = hand.point(pad, -g.lower_beam_mm);
        Value::map([
            ("waist", Value::Num(p.waist)),
            ("shoulder", Value::Num(p.shoulder)),
            ("elbow", Value::Num(p.elbow)),
            ("wrist", Value::Num(p.wrist)),
            ("x", Value::Num(p.x)),
            ("z", Value::Num(p.z)),
            ("grip", Value::Num(p.grip_mm)),
            // Horizontal distance from the waist axis to the beams and switches.
            ("tip_x", Value::Num(tip_x)),
            // Heights above the floor of the wrist axis and the two beams.
            ("wrist_z", Value::Num(hand.h)),
            ("beam_z", Value::Num(beam_z)),
            ("lower_beam_z", Value::Num(lower_beam_z)),
        ])
    }

    /// "X=… Z=… (waist …°, shoulder …°, elbow …°)".
    pub fn where_text(&self) -> String {
        let p = self.pose();
        format!(
            "X={:.2} Z={:.2} mm (waist {:.2}°, shoulder {:.2}°, elbow {:.2}°)",
            p.x, p.z, p.waist, p.shoulder, p.elbow
        )
    }

    /// A runtime error's note: where the arm stopped and what it sensed. With
    /// `read_now` the sensors are read where it stands (the machine still
    /// answers); otherwise the last reading is quoted.
    pub fn state_note(&mut self, read_now: bool) -> String {
        let mut note = format!("the arm stopped at {}", self.where_text());
        let now = if read_now { self.sensors().ok() } else { None };
        match (now, self.last_sensors) {
            (Some(s), _) => note.push_str(&format!("; it senses: {}", sensed_text(&s))),
            (None, Some(s)) => note.push_str(&format!("; it last sensed: {}", sensed_text(&s))),
            (None, None) => note.push_str("; its sensors were not read"),
        }
        if let Some((dir, dist)) = self.last_range {
            note.push_str(&match dist {
                Some(d) => format!("; the last ranging, at waist {dir:.2}°, saw {d:.1} mm"),
                None => format!("; the last ranging, at waist {dir:.2}°, had no echo"),
            });
        }
        note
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
