//! What motions and sensings give back, as types: the pose a script reads,
//! a ranging, a guarded move's outcome, a sweep and its analysis. The plot,
//! the REPL and the VM read these structs; [`From`] turns each into an
//! `.arm` value here, and only here, so a field's name is written once.

use super::sweep::{Estimate, Shape};
use crate::kinematics::{Arm, Fingertips, Hand, JointNames, KinError, Pose, Steps};
use crate::value::Value;
use std::rc::Rc;

/// The pose as a script sees it (`pose`, and what `-> r` binds after a
/// move): the arm's named joints, the tool point, the hand's pitch and
/// roll, the gripper, and where the simulator puts the fingertips' sensors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PoseInfo {
    pub pose: Pose,
    /// The joints' names, in the order of `pose.joints`.
    names: &'static JointNames,
    /// Horizontal distance from the waist axis to the beams and switches,
    /// and the heights above the floor of the wrist axis and of the beams.
    pub tips: Fingertips,
}

impl PoseInfo {
    /// The pose at step counters, with the fingertips where the simulator
    /// puts the beams (the hand's pitch included).
    pub fn at(arm: &Arm, c: &Steps) -> PoseInfo {
        PoseInfo {
            pose: arm.pose(c),
            names: arm.joint_names(),
            tips: Hand::new(arm, c).fingertips(arm),
        }
    }

    pub fn x(&self) -> f64 {
        self.pose.x
    }
    pub fn z(&self) -> f64 {
        self.pose.z
    }

    fn entries(&self) -> Vec<(&'static str, Value)> {
        let t = &self.tips;
        self.pose
            .named(self.names)
            .into_iter()
            .chain([
                ("tip_x", t.tip_x),
                ("wrist_z", t.wrist_z),
                ("beam_z", t.beam_z),
                ("lower_beam_z", t.lower_beam_z),
            ])
            .map(|(k, v)| (k, Value::Num(v)))
            .collect()
    }
}

/// The last `pose` value made and the counters it was made at, for the
/// VM and the check: a pose is a pure function of the arm and the
/// counters, and a script reads several fields of one pose in a row (each
/// read made a map of 25 fields).
#[derive(Debug, Default)]
pub struct PoseMemo(Option<(Steps, Value)>);

impl PoseMemo {
    /// The pose value at `at`, made again only where the counters moved.
    pub fn value(&mut self, arm: &Arm, at: Steps) -> Value {
        match &self.0 {
            Some((c, v)) if *c == at => v.clone(),
            _ => {
                let v = Value::from(&PoseInfo::at(arm, &at));
                self.0 = Some((at, v.clone()));
                v
            }
        }
    }
}

impl From<&PoseInfo> for Value {
    fn from(p: &PoseInfo) -> Value {
        Value::map(p.entries())
    }
}

/// An echo the ultrasonic sensor heard.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Echo {
    pub count: u32,
    /// From the sensor, corrected for the assumed temperature, mm.
    pub sensor_mm: f64,
    /// From the waist axis, mm.
    pub distance: f64,
}

/// One ranging: the waist angle it looked along, and the echo if any.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ranging {
    pub direction: f64,
    pub echo: Option<Echo>,
}

impl Ranging {
    pub fn distance(&self) -> Option<f64> {
        self.echo.map(|e| e.distance)
    }
}

impl From<&Ranging> for Value {
    fn from(r: &Ranging) -> Value {
        let num = |v: Option<f64>| v.map_or(Value::Nil, Value::Num);
        Value::map([
            ("found", Value::Bool(r.echo.is_some())),
            ("count", num(r.echo.map(|e| e.count as f64))),
            ("sensor_mm", num(r.echo.map(|e| e.sensor_mm))),
            ("distance", num(r.distance())),
            ("direction", Value::Num(r.direction)),
        ])
    }
}

/// The outcome of a straight move.
#[derive(Debug, Clone, PartialEq)]
pub struct LineOutcome {
    /// The condition held (always false without one).
    pub found: bool,
    /// Increments sent.
    pub increments: u64,
    /// Where the arm stopped.
    pub pose: PoseInfo,
    /// A search that found nothing and stopped short of its bound: why the
    /// arm could go no further along the line.
    pub edge: Option<KinError>,
}

impl From<&LineOutcome> for Value {
    fn from(o: &LineOutcome) -> Value {
        let mut entries = o.pose.entries();
        entries.push(("found", Value::Bool(o.found)));
        entries.push(("increments", Value::Num(o.increments as f64)));
        Value::map(entries)
    }
}

/// What a sweep found of the nearest object (docs/method.md §6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepFit {
    pub nearest_direction: f64,
    pub nearest_distance: f64,
    /// The first and last angle of the readings that belong to it.
    pub left_edge: f64,
    pub right_edge: f64,
    /// The paper's centre: the mean of the edges.
    pub centre: f64,
    /// Readings that belong to it.
    pub readings: usize,
    /// Our fit of the sensor's model to the whole profile.
    pub estimate: Estimate,
}

/// A sweep: every reading in angle order, and the nearest object's analysis
/// (none: no echo anywhere).
#[derive(Debug, Clone, PartialEq)]
pub struct SweepResult {
    pub profile: Vec<Ranging>,
    pub fit: Option<SweepFit>,
}

impl From<&SweepResult> for Value {
    fn from(s: &SweepResult) -> Value {
        let num = |v: Option<f64>| v.map_or(Value::Nil, Value::Num);
        let profile = Value::list(
            s.profile
                .iter()
                .map(|r| {
                    Value::map([
                        ("angle", Value::Num(r.direction)),
                        ("distance", num(r.distance())),
                        ("count", num(r.echo.map(|e| e.count as f64))),
                    ])
                })
                .collect(),
        );
        let Some(f) = &s.fit else {
            return Value::map([("found", Value::Bool(false)), ("profile", profile)]);
        };
        let shape = match f.estimate.shape {
            Shape::Flat => "flat",
            Shape::Round => "round",
        };
        Value::map([
            ("found", Value::Bool(true)),
            ("profile", profile),
            ("nearest_direction", Value::Num(f.nearest_direction)),
            ("nearest_distance", Value::Num(f.nearest_distance)),
            ("left_edge", Value::Num(f.left_edge)),
            ("right_edge", Value::Num(f.right_edge)),
            ("centre", Value::Num(f.centre)),
            ("readings", Value::Num(f.readings as f64)),
            ("direction", Value::Num(f.estimate.direction)),
            ("distance", Value::Num(f.estimate.distance)),
            ("width", Value::Num(f.estimate.width)),
            ("shape", Value::Str(Rc::from(shape))),
            ("complete", Value::Bool(f.estimate.complete)),
        ])
    }
}
