//! The robot profile: link lengths, step sizes, home pose, joint limits and
//! sensor geometry, as data. The RM-101 profile is built in; `--profile FILE`
//! loads another from TOML. Values the paper does not give are marked
//! "assumption" here and in `docs/profile.md`.

use serde::{Deserialize, Serialize};

/// How the wrist motors M4/M5 follow the forearm to keep the hand level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum WristTracking {
    /// The paper's rule (Figure 7): round each increment's change of
    /// (theta2 - theta3) to whole wrist steps. Rounding errors accumulate.
    #[default]
    PerIncrement,
    /// Round the absolute hand angle instead: never drifts more than half a step.
    Absolute,
}

/// Link lengths in mm (paper: L2 = 200, L3 = 150).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Links {
    pub upper_arm_mm: f64,
    pub forearm_mm: f64,
    /// Where a linkage holds the hand away from the forearm's end: ahead
    /// of it in the arm's plane, and below it (a level or level-roll
    /// wrist only), mm.
    #[serde(default)]
    pub hand_offset_mm: f64,
    #[serde(default)]
    pub hand_drop_mm: f64,
}

/// Degrees (or mm for the gripper) per motor step.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct StepSizes {
    pub waist_deg: f64,
    pub shoulder_deg: f64,
    pub elbow_deg: f64,
    pub wrist_deg: f64,
    /// Gripper opening per step; negative steps close (paper: 80 mm per -2000).
    pub grip_mm: f64,
}

/// The home pose; the step counters are zero here.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Home {
    pub waist_deg: f64,
    pub shoulder_deg: f64,
    pub elbow_deg: f64,
    /// Gripper opening at home (fully open), mm.
    pub grip_open_mm: f64,
    /// A URDF arm's joints at home, degrees, in chain order.
    #[serde(default)]
    pub joints_deg: Vec<f64>,
}

/// An inclusive range `[min, max]`.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct Range(pub f64, pub f64);

impl Range {
    #[inline]
    pub fn contains(&self, v: f64) -> bool {
        v >= self.0 - 1e-9 && v <= self.1 + 1e-9
    }
}

/// Joint limits in degrees, gripper limit in steps (assumptions: the paper gives none).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Limits {
    pub waist_deg: Range,
    pub shoulder_deg: Range,
    pub elbow_deg: Range,
    /// Wrist pitch relative to the forearm, degrees.
    pub wrist_deg: Range,
    /// The hand's pitch to the horizontal, degrees (0 level, positive up).
    #[serde(default = "default_pitch")]
    pub pitch_deg: Range,
    /// The hand's roll about its own axis, degrees.
    #[serde(default = "default_roll")]
    pub roll_deg: Range,
    pub speed: Range,
    /// A URDF arm's joint limits, degrees, in chain order, where the
    /// profile overrides the file's `<limit>`s.
    #[serde(default)]
    pub joints_deg: Vec<Range>,
}

/// The hand's pitch where a profile gives none: from straight down to straight up.
fn default_pitch() -> Range {
    Range(-90.0, 90.0)
}

/// The hand's roll where a profile gives none: half a turn either way.
fn default_roll() -> Range {
    Range(-180.0, 180.0)
}

/// Stop conditions of the straight-line planner (paper §3: forearm level,
/// arm nearly straight). Assumptions.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Straight {
    /// The planner refuses poses with theta3 below this (arm nearly straight).
    pub min_elbow_deg: f64,
    /// A horizontal move stops when the forearm is within this of vertical,
    /// a vertical move when it is within this of level.
    pub min_forearm_deg: f64,
    /// How far the start may be off the line before the move is refused, mm.
    pub line_tolerance_mm: f64,
    pub wrist: WristTracking,
}

/// Sensor and hand geometry used by the simulator (all assumptions).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Geometry {
    /// Shoulder axis height above the floor; it lies on the waist axis.
    pub shoulder_height_mm: f64,
    /// Wrist axis to the light beams and touch switches, along the hand.
    pub finger_reach_mm: f64,
    /// Height of the upper beam above the wrist axis.
    pub upper_beam_mm: f64,
    /// Height of the lower beam below the wrist axis (positive number).
    pub lower_beam_mm: f64,
    /// How far the fingers move forward as the gripper closes fully.
    pub finger_forward_mm: f64,
    /// Half the height of a finger, about the wrist axis.
    pub finger_half_height_mm: f64,
    /// Length along the hand of the touch pad at the fingertip, centred on the beams.
    pub finger_length_mm: f64,
    /// Thickness of a finger across the hand.
    pub finger_thickness_mm: f64,
    /// Wrist axis to where the fingers begin (the palm ends), along the hand.
    pub palm_length_mm: f64,
    /// Half the height of the palm, about the wrist axis.
    pub palm_half_height_mm: f64,
    /// How far a free-standing object may be pushed sideways by a finger
    /// before that counts as a collision.
    pub max_slide_mm: f64,
    /// How far a finger may press into an object's surface (the switch's
    /// travel and the object's give) before that counts as a collision.
    pub squeeze_mm: f64,
    /// Ultrasonic sensor: in front of the waist axis, mm.
    pub sonar_forward_mm: f64,
    /// Ultrasonic sensor height above the floor, mm.
    pub sonar_height_mm: f64,
    /// Half-angle of the ultrasonic cone, degrees.
    pub sonar_half_angle_deg: f64,
    /// Nearest and farthest echo, mm from the sensor.
    pub sonar_min_mm: f64,
    pub sonar_max_mm: f64,
}

/// The ultrasonic calibration: distance = slope × count + offset at the given temperature.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Sonar {
    pub slope_mm: f64,
    pub offset_mm: f64,
    pub calibrated_at_c: f64,
    /// Standard deviation of simulated noise, mm (0 = off).
    pub noise_mm: f64,
    pub noise_seed: u64,
    /// Simulate the paper's end-of-range residuals (> 2 mm outside 175–500 mm).
    pub end_residuals: bool,
}

impl Sonar {
    /// Speed-of-sound factor at `t_c` relative to the calibration
    /// temperature (docs/method.md §5.1): sound is faster in warmer air.
    pub fn sound_factor(&self, t_c: f64) -> f64 {
        ((273.2 + t_c) / (273.2 + self.calibrated_at_c)).sqrt()
    }

    /// Sensor distance, mm, of an echo count heard in air at `t_c`.
    pub fn distance_mm(&self, count: u32, t_c: f64) -> f64 {
        (self.slope_mm * count as f64 + self.offset_mm) * self.sound_factor(t_c)
    }
}

/// How long the arm takes (docs/profile.md, "Timing"): the model behind
/// time estimates, the trace's `t` column and `--realtime`. All assumptions:
/// the paper gives no times. A profile without `[timing]` gets these values.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Timing {
    /// Motor steps per second at speed 1 (speed 10: 1000 steps/s); the
    /// board's `rate` (docs/protocol.md).
    pub step_rate: u32,
    /// The serial line's speed, bits per second; 10 bits a byte (8N1).
    pub baud: u32,
    /// The protocol version the estimate assumes on the simulator: 1, each
    /// command waits for its reply; 2, motions queue on the board.
    pub protocol: u32,
    /// One ranging with an echo: the burst and the echo's way back, ms.
    pub ranging_ms: f64,
    /// One ranging without an echo: the board waits this long for one, ms.
    pub no_echo_ms: f64,
}

impl Default for Timing {
    fn default() -> Self {
        Timing {
            step_rate: 100,
            baud: 115_200,
            protocol: 2,
            ranging_ms: 5.0,
            no_echo_ms: 30.0,
        }
    }
}

/// How the host shapes a motion's speed (docs/profile.md, "Motion"): the
/// rate a motor starts and stops at without a ramp, and the acceleration
/// the ramps keep to. Neither given (the RM-101, whose drive unit shaped
/// its own pulses): no ramps, every command at the script's speed.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct MotionSpec {
    /// Motor steps per second a motor starts and stops at without a ramp.
    pub start_steps_per_s: Option<f64>,
    /// Motor steps per second per second a ramp keeps to.
    pub accel_steps_per_s2: Option<f64>,
}

/// Which end of a motor's travel its homing switch is at: `min`, reached
/// with the counter falling; `max`, rising.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Side {
    Min,
    Max,
}

/// One motor's homing switch (`[[endstops]]`; docs/profile.md, "Homing"):
/// where it is and how the homing cycle approaches it.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Endstop {
    /// The motor, 1… in the profile's motor order (M1 the waist).
    pub motor: u8,
    /// The end of the travel the switch is at; the cycle approaches it so.
    pub side: Side,
    /// The first seek's speed, motor steps a second.
    pub fast_steps_per_s: u32,
    /// The back-off's and the second seek's speed.
    pub slow_steps_per_s: u32,
    /// Steps backed off the switch before the slow seek.
    pub backoff_steps: u64,
    /// The most steps the first seek may take (the whole travel and more).
    pub max_steps: u64,
    /// The motor's counter (steps from home) where the switch closes.
    pub at_steps: i64,
}

impl Endstop {
    /// The counter's direction toward the switch.
    pub fn dir(&self) -> i8 {
        match self.side {
            Side::Min => -1,
            Side::Max => 1,
        }
    }
}

/// Which family of arms the profile describes, and its options
/// (`[kinematics]`; docs/profile.md, "Describe your own arm").
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct KinematicsSpec {
    /// `planar` (the default) or `urdf` (implied by `urdf`).
    #[serde(rename = "type")]
    pub family: Option<Family>,
    /// Planar: what the elbow motor's angle is measured from.
    pub elbow: ElbowReference,
    /// Planar: what keeps the hand's pitch.
    pub wrist: WristDrive,
    /// Planar, with `wrist = "level"` or `"level-roll"`: the hand's fixed
    /// pitch to the horizontal, degrees (0 level, -90 pointing down).
    pub hand_pitch_deg: f64,
    /// URDF: the file, relative to the profile.
    pub urdf: Option<String>,
    /// URDF: the link whose origin is the tool point (the hand's origin).
    pub tool_link: Option<String>,
}

/// A family of arms.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Family {
    Planar,
    Urdf,
}

/// What a planar arm's elbow angle is measured from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ElbowReference {
    /// From the upper arm's extension, positive down (the RM-101's theta3).
    #[default]
    Relative,
    /// From the horizontal, positive down: a parallel linkage's elbow motor
    /// sets the forearm's angle to the ground, whatever the shoulder does.
    Horizontal,
}

/// What keeps a planar arm's hand at its pitch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum WristDrive {
    /// Two motors through a differential (the RM-101's M4 and M5):
    /// opposite ways pitch the hand, the same way roll it.
    #[default]
    Differential,
    /// The linkage keeps the hand at `hand_pitch_deg`; no wrist motor.
    Level,
    /// As `level`, with one motor that rolls the hand about its own axis.
    LevelRoll,
}

/// Per motor, in the arm's motor order without the gripper: how many steps
/// make a degree of its joint, and which way it turns (`[motors]`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct MotorsSpec {
    /// Steps per degree of the joint, given directly…
    pub steps_per_deg: Option<Vec<f64>>,
    /// …or derived: full steps per motor revolution, the driver's
    /// microstepping, and the gear ratio (motor turns per joint turn).
    pub full_steps: Option<Vec<f64>>,
    pub microsteps: Option<Vec<f64>>,
    pub gear: Option<Vec<f64>>,
    /// 1, or -1 for a motor wired the other way round.
    pub direction: Option<Vec<i8>>,
    /// URDF: two joints whose two motors drive them together, as the
    /// RM-101's M4 and M5 drive its wrist: the first joint turns by half
    /// their difference, the second by half their sum.
    pub differential: Option<Vec<String>>,
}

/// The gripper, when it is not given by `steps.grip_mm` and
/// `home.grip_open_mm` (`[gripper]`): a linear gripper in millimetres per
/// step, or a jaw turned by its motor, in steps per degree and the
/// opening each degree makes.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Default)]
#[serde(deny_unknown_fields, default)]
pub struct GripperSpec {
    pub mm_per_step: Option<f64>,
    pub steps_per_deg: Option<f64>,
    pub mm_per_deg: Option<f64>,
    pub open_mm: Option<f64>,
}

/// A robot profile.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    pub name: String,
    pub kinematics: KinematicsSpec,
    /// The planar family's links (for other families, unused).
    pub links: Links,
    /// Degrees per step of the planar family's joints, and the gripper's mm.
    pub steps: StepSizes,
    /// The motors' directions, in motor order without the gripper (all 1
    /// unless `[motors] direction` says otherwise).
    pub direction: Vec<i8>,
    /// Steps per degree of each joint motor, for families that take them
    /// from `[motors]` (URDF).
    pub steps_per_deg: Vec<f64>,
    pub home: Home,
    pub limits: Limits,
    pub straight: Straight,
    pub geometry: Geometry,
    pub sonar: Sonar,
    /// Speed setting used until a script says `speed` (the paper's constant 10).
    pub default_speed: u32,
    pub timing: Timing,
    /// Acceleration planned by the host (`[motion]`).
    pub motion: MotionSpec,
    /// The homing switches (`[[endstops]]`), none by default.
    pub endstops: Vec<Endstop>,
    /// The URDF file the profile names, read and parsed ([`Profile::load`]).
    pub urdf: Option<std::sync::Arc<urdf::Robot>>,
    /// URDF: the two joints a differential drives (`[motors] differential`).
    pub differential: Option<[String; 2]>,
}

mod rm101;
pub mod urdf;

/// A profile as its file says it, before the defaults and the derived
/// values: every table a family may leave out is optional here.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProfile {
    name: String,
    #[serde(default)]
    kinematics: KinematicsSpec,
    links: Option<Links>,
    steps: Option<RawSteps>,
    motors: Option<MotorsSpec>,
    gripper: Option<GripperSpec>,
    home: Option<RawHome>,
    limits: Option<RawLimits>,
    straight: Option<Straight>,
    geometry: Option<Geometry>,
    sonar: Option<Sonar>,
    default_speed: Option<u32>,
    #[serde(default)]
    timing: Timing,
    #[serde(default)]
    motion: MotionSpec,
    #[serde(default)]
    endstops: Vec<Endstop>,
}

#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawSteps {
    waist_deg: Option<f64>,
    shoulder_deg: Option<f64>,
    elbow_deg: Option<f64>,
    wrist_deg: Option<f64>,
    grip_mm: Option<f64>,
}

#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawHome {
    waist_deg: Option<f64>,
    shoulder_deg: Option<f64>,
    elbow_deg: Option<f64>,
    grip_open_mm: Option<f64>,
    joints_deg: Option<Vec<f64>>,
}

#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct RawLimits {
    waist_deg: Option<Range>,
    shoulder_deg: Option<Range>,
    elbow_deg: Option<Range>,
    wrist_deg: Option<Range>,
    pitch_deg: Option<Range>,
    roll_deg: Option<Range>,
    speed: Option<Range>,
    /// URDF: per joint, overriding the file's `<limit>`.
    joints_deg: Option<Vec<Range>>,
}

/// The built-in RM-101 profile, as TOML: the single source of its values.
pub const RM101_TOML: &str = include_str!("../../profiles/rm101.toml");

/// A shipped arm: its name, its profile's TOML, and a URDF arm's file
/// (the name the profile gives it, and its text).
pub type Shipped = (
    &'static str,
    &'static str,
    Option<(&'static str, &'static str)>,
);

/// The arms armscript ships (`profiles/`), by name: `--profile NAME` and a
/// test's `# profile: NAME` take them from the binary, wherever it runs.
/// Each is its TOML and, for a URDF arm, its file's name and text.
pub const BUILTIN: &[Shipped] = &[
    ("rm101", RM101_TOML, None),
    (
        "dobot-magician",
        include_str!("../../profiles/dobot-magician.toml"),
        None,
    ),
    (
        "rm101-urdf",
        include_str!("../../profiles/rm101-urdf.toml"),
        Some(("rm101.urdf", include_str!("../../profiles/rm101.urdf"))),
    ),
    (
        "example5",
        include_str!("../../profiles/example5.toml"),
        Some((
            "example5.urdf",
            include_str!("../../profiles/example5.urdf"),
        )),
    ),
];

/// A shipped arm's profile by its name (`rm101`, `dobot-magician`, …).
pub fn builtin(name: &str) -> Option<Result<Profile, ProfileError>> {
    let (_, text, urdf) = BUILTIN.iter().find(|(n, _, _)| *n == name)?;
    let mut read = |file: &str| match urdf {
        Some((f, t)) if *f == file => Ok(t.to_string()),
        _ => Err(format!("the shipped arm `{name}` has no file {file}")),
    };
    Some(Profile::from_toml_with(text, &mut read))
}

/// Whether a `--profile` argument names a shipped arm rather than a file:
/// one of [`BUILTIN`]'s names, no folder, no extension.
pub fn is_builtin_name(arg: &str) -> bool {
    BUILTIN.iter().any(|(n, _, _)| *n == arg)
}

/// The RM-101's tables: the defaults of every table a profile may leave out.
#[derive(Debug, Clone, Deserialize)]
struct Defaults {
    links: Links,
    steps: StepSizes,
    home: Home,
    limits: Limits,
    straight: Straight,
    geometry: Geometry,
    sonar: Sonar,
    default_speed: u32,
}

fn rm101_defaults() -> Defaults {
    static D: std::sync::OnceLock<Defaults> = std::sync::OnceLock::new();
    D.get_or_init(|| Defaults::of(rm101_raw()).expect("the built-in RM-101 gives every table")) // ok: tested by profile::tests::builtin_parses
        .clone()
}

/// The built-in RM-101's tables, made once: both its profile and the
/// defaults of every other profile are made from them (issue 26: a process
/// on the built-in arm parsed the same text twice). They are the values
/// of its TOML without the parse ([`rm101::raw`], tested against it).
fn rm101_raw() -> &'static RawProfile {
    static R: std::sync::OnceLock<RawProfile> = std::sync::OnceLock::new();
    R.get_or_init(rm101::raw)
}

impl Defaults {
    /// The tables of a profile that gives them all (the RM-101's), with the
    /// values serde gives the keys it leaves out.
    fn of(raw: &RawProfile) -> Option<Defaults> {
        let (s, h, l) = (
            raw.steps.as_ref()?,
            raw.home.as_ref()?,
            raw.limits.as_ref()?,
        );
        Some(Defaults {
            links: raw.links.clone()?,
            steps: StepSizes {
                waist_deg: s.waist_deg?,
                shoulder_deg: s.shoulder_deg?,
                elbow_deg: s.elbow_deg?,
                wrist_deg: s.wrist_deg?,
                grip_mm: s.grip_mm?,
            },
            home: Home {
                waist_deg: h.waist_deg?,
                shoulder_deg: h.shoulder_deg?,
                elbow_deg: h.elbow_deg?,
                grip_open_mm: h.grip_open_mm?,
                joints_deg: h.joints_deg.clone().unwrap_or_default(),
            },
            limits: Limits {
                waist_deg: l.waist_deg?,
                shoulder_deg: l.shoulder_deg?,
                elbow_deg: l.elbow_deg?,
                wrist_deg: l.wrist_deg?,
                pitch_deg: l.pitch_deg.unwrap_or_else(default_pitch),
                roll_deg: l.roll_deg.unwrap_or_else(default_roll),
                speed: l.speed?,
                joints_deg: l.joints_deg.clone().unwrap_or_default(),
            },
            straight: raw.straight.clone()?,
            geometry: raw.geometry.clone()?,
            sonar: raw.sonar.clone()?,
            default_speed: raw.default_speed?,
        })
    }
}

/// Steps per degree of each joint motor that `[motors]` gives or derives
/// (`None`: it gives neither).
fn motor_steps(m: &MotorsSpec) -> Result<Option<Vec<f64>>, String> {
    let derived = match (&m.full_steps, &m.microsteps, &m.gear) {
        (None, None, None) => None,
        (Some(f), micro, gear) => {
            let n = f.len();
            let get = |v: &Option<Vec<f64>>, key: &str| -> Result<Vec<f64>, String> {
                match v {
                    None => Ok(vec![1.0; n]),
                    Some(v) if v.len() == n => Ok(v.clone()),
                    Some(v) => Err(format!(
                        "`motors.{key}` has {} entries, `motors.full_steps` {n}: one per motor",
                        v.len()
                    )),
                }
            };
            let (micro, gear) = (get(micro, "microsteps")?, get(gear, "gear")?);
            Some((0..n).map(|i| f[i] * micro[i] * gear[i] / 360.0).collect())
        }
        (None, _, _) => {
            return Err("`motors.full_steps` is needed with `microsteps` or `gear`".into());
        }
    };
    match (&m.steps_per_deg, derived) {
        (Some(_), Some(_)) => Err(
            "`motors.steps_per_deg` and `motors.full_steps` both give the steps: give one".into(),
        ),
        (Some(v), None) => Ok(Some(v.clone())),
        (None, d) => Ok(d),
    }
}

/// What a family needs that the profile left out: its table's name.
fn missing(what: &str, family: &str) -> String {
    format!("`{what}` is missing: a {family} profile gives it")
}

impl Profile {
    /// The built-in Mitsubishi Movemaster RM-101 profile.
    pub fn rm101() -> Profile {
        let p = Profile::resolve(rm101_raw().clone(), &mut |_| Err(String::new()))
            .expect("built-in RM-101 profile resolves"); // ok: tested by profile::tests::builtin_parses
        // A constant's check: the tests' debug builds make it (and
        // `builtin_parses` asserts it); a short process need not run its
        // code (150 cache lines, of the 7 000 a grasp runs beyond
        // `arm --version`'s, each read from memory once).
        debug_assert!(p.validate().is_ok(), "built-in RM-101 profile is valid");
        p
    }

    /// Parse a profile from TOML, checking that its values make sense. A
    /// profile naming a URDF file needs [`Profile::load`], which reads it.
    pub fn from_toml(text: &str) -> Result<Profile, ProfileError> {
        Profile::from_toml_with(text, &mut |_| {
            Err("`kinematics.urdf`: a URDF profile is read from its file (`--profile FILE`)".into())
        })
    }

    /// Read a profile file and, for a URDF profile, the URDF file it names
    /// (relative to the profile's folder, through `read`: the caller's
    /// bounded reader of regular files).
    pub fn from_toml_with(
        text: &str,
        read: &mut dyn FnMut(&str) -> Result<String, String>,
    ) -> Result<Profile, ProfileError> {
        let raw: RawProfile = toml::from_str(text).map_err(|e| ProfileError {
            message: e.message().to_string(),
            span: e.span(),
        })?;
        let located = |message: String| {
            // The message names its key first, in backticks: point at its line.
            let key = message.split('`').nth(1).unwrap_or("");
            ProfileError {
                span: crate::diag::toml_span(text, key),
                message,
            }
        };
        let p = Profile::resolve(raw, read).map_err(located)?;
        p.validate().map_err(located)?;
        Ok(p)
    }

    /// The profile's values with a family's defaults and derived values.
    fn resolve(
        raw: RawProfile,
        read: &mut dyn FnMut(&str) -> Result<String, String>,
    ) -> Result<Profile, String> {
        let rm = rm101_defaults();
        let urdf_file = raw.kinematics.urdf.clone();
        let family = match (raw.kinematics.family, &urdf_file) {
            (Some(Family::Planar), Some(_)) => {
                return Err("`kinematics.urdf` is for `type = \"urdf\"`, not planar".into());
            }
            (Some(f), _) => f,
            (None, Some(_)) => Family::Urdf,
            (None, None) => Family::Planar,
        };
        let mut kinematics = raw.kinematics;
        kinematics.family = Some(family);
        let motors = raw.motors.unwrap_or_default();
        let steps_raw = raw.steps.unwrap_or_default();
        let home_raw = raw.home.unwrap_or_default();
        let limits_raw = raw.limits.unwrap_or_default();
        // The gripper: [gripper], else steps.grip_mm and home.grip_open_mm.
        let g = raw.gripper.unwrap_or_default();
        let grip_mm = match (g.mm_per_step, g.steps_per_deg, g.mm_per_deg) {
            (Some(mm), None, None) => mm,
            (None, Some(spd), Some(mpd)) => mpd / spd,
            (None, None, None) => steps_raw.grip_mm.unwrap_or(rm.steps.grip_mm),
            _ => {
                return Err(
                    "`gripper.mm_per_step` or `gripper.steps_per_deg` with `mm_per_deg`: give one way".into(),
                );
            }
        };
        let grip_open = g
            .open_mm
            .or(home_raw.grip_open_mm)
            .unwrap_or(rm.home.grip_open_mm);
        let per_motor = motor_steps(&motors)?;
        let (links, steps, steps_per_deg, home) = match family {
            Family::Planar => {
                let links = raw.links.ok_or_else(|| missing("links", "planar"))?;
                // The joint motors in order: waist, shoulder, elbow, then the wrist's.
                let wrist_motors = match kinematics.wrist {
                    WristDrive::Differential => 2,
                    WristDrive::Level => 0,
                    WristDrive::LevelRoll => 1,
                };
                let derived = |i: usize| per_motor.as_ref().and_then(|v| v.get(i)).map(|s| 1.0 / s);
                if let Some(v) = &per_motor
                    && v.len() != 3 + wrist_motors
                {
                    return Err(format!(
                        "`motors` gives {} motors; this planar arm has {} besides the gripper (waist, shoulder, elbow{})",
                        v.len(),
                        3 + wrist_motors,
                        match wrist_motors {
                            2 => ", two wrist motors",
                            1 => ", the hand's roll",
                            _ => "",
                        }
                    ));
                }
                let step = |key: &str, given: Option<f64>, i: usize| match (given, derived(i)) {
                    (Some(_), Some(_)) => Err(format!(
                        "`steps.{key}` and `[motors]` both give it: give the step size once"
                    )),
                    (Some(v), None) | (None, Some(v)) => Ok(v),
                    (None, None) if key == "wrist_deg" && wrist_motors == 0 => {
                        Ok(rm.steps.wrist_deg)
                    }
                    (None, None) => Err(missing(&format!("steps.{key}"), "planar")),
                };
                let steps = StepSizes {
                    waist_deg: step("waist_deg", steps_raw.waist_deg, 0)?,
                    shoulder_deg: step("shoulder_deg", steps_raw.shoulder_deg, 1)?,
                    elbow_deg: step("elbow_deg", steps_raw.elbow_deg, 2)?,
                    wrist_deg: step("wrist_deg", steps_raw.wrist_deg, 3)?,
                    grip_mm,
                };
                if wrist_motors == 2
                    && let Some(v) = &per_motor
                    && v[3] != v[4]
                {
                    return Err(
                        "`motors`: the two wrist motors of a differential take the same step"
                            .into(),
                    );
                }
                let angle = |key: &str, v: Option<f64>| {
                    v.ok_or_else(|| missing(&format!("home.{key}"), "planar"))
                };
                let home = Home {
                    waist_deg: angle("waist_deg", home_raw.waist_deg)?,
                    shoulder_deg: angle("shoulder_deg", home_raw.shoulder_deg)?,
                    elbow_deg: angle("elbow_deg", home_raw.elbow_deg)?,
                    grip_open_mm: grip_open,
                    joints_deg: vec![],
                };
                if home_raw.joints_deg.is_some() {
                    return Err("`home.joints_deg` is for a URDF profile; a planar one gives `home.waist_deg`, `shoulder_deg` and `elbow_deg`".into());
                }
                (links, steps, vec![], home)
            }
            Family::Urdf => {
                if raw.links.is_some() {
                    return Err(
                        "`links` is for a planar profile: a URDF profile's lengths are in its file"
                            .into(),
                    );
                }
                let spd = per_motor.ok_or_else(|| missing("motors.steps_per_deg", "URDF"))?;
                let joints = home_raw
                    .joints_deg
                    .ok_or_else(|| missing("home.joints_deg", "URDF"))?;
                let steps = StepSizes {
                    grip_mm,
                    ..rm.steps.clone()
                };
                let home = Home {
                    grip_open_mm: grip_open,
                    joints_deg: joints,
                    ..rm.home.clone()
                };
                // Parsed below, once the rest is known.
                (rm.links.clone(), steps, spd, home)
            }
        };
        let direction = match motors.direction {
            Some(d) => {
                if let Some(bad) = d.iter().find(|v| **v != 1 && **v != -1) {
                    return Err(format!(
                        "`motors.direction` takes 1 or -1 per motor, got {bad}"
                    ));
                }
                d
            }
            None => vec![],
        };
        let differential = match motors.differential {
            None => None,
            Some(_) if family == Family::Planar => {
                return Err("`motors.differential` is for a URDF profile: a planar arm's wrist is `kinematics.wrist`".into());
            }
            Some(v) => match <[String; 2]>::try_from(v) {
                Ok(pair) => Some(pair),
                Err(v) => {
                    return Err(format!(
                        "`motors.differential` names two joints, got {}",
                        v.len()
                    ));
                }
            },
        };
        let lim = |v: Option<Range>, d: Range| v.unwrap_or(d);
        let limits = Limits {
            waist_deg: lim(limits_raw.waist_deg, rm.limits.waist_deg),
            shoulder_deg: lim(limits_raw.shoulder_deg, rm.limits.shoulder_deg),
            elbow_deg: lim(limits_raw.elbow_deg, rm.limits.elbow_deg),
            wrist_deg: lim(limits_raw.wrist_deg, rm.limits.wrist_deg),
            pitch_deg: lim(limits_raw.pitch_deg, default_pitch()),
            roll_deg: lim(limits_raw.roll_deg, default_roll()),
            speed: lim(limits_raw.speed, rm.limits.speed),
            joints_deg: limits_raw.joints_deg.unwrap_or_default(),
        };
        if family == Family::Planar {
            for (key, v) in [
                ("limits.waist_deg", limits_raw.waist_deg),
                ("limits.shoulder_deg", limits_raw.shoulder_deg),
                ("limits.elbow_deg", limits_raw.elbow_deg),
            ] {
                if v.is_none() {
                    return Err(missing(key, "planar"));
                }
            }
        }
        let mut p = Profile {
            name: raw.name,
            kinematics,
            links,
            steps,
            direction,
            steps_per_deg,
            home,
            limits,
            straight: raw.straight.unwrap_or(rm.straight),
            geometry: raw.geometry.unwrap_or(rm.geometry),
            sonar: raw.sonar.unwrap_or(rm.sonar),
            default_speed: raw.default_speed.unwrap_or(rm.default_speed),
            timing: raw.timing,
            motion: raw.motion,
            endstops: raw.endstops,
            urdf: None,
            differential,
        };
        if family == Family::Urdf {
            let file = urdf_file.as_deref().unwrap_or("");
            let text = read(file).map_err(|e| format!("`kinematics.urdf`: {e}"))?;
            let robot =
                urdf::parse(&text).map_err(|e| format!("`kinematics.urdf`: {file}: {e}"))?;
            urdf::check(&robot, &p)?;
            p.urdf = Some(std::sync::Arc::new(robot));
        }
        Ok(p)
    }

    /// The family the profile describes.
    pub fn family(&self) -> Family {
        self.kinematics.family.unwrap_or(Family::Planar)
    }

    fn validate(&self) -> Result<(), String> {
        let positive = [
            ("links.upper_arm_mm", self.links.upper_arm_mm),
            ("links.forearm_mm", self.links.forearm_mm),
            ("steps.waist_deg", self.steps.waist_deg),
            ("steps.shoulder_deg", self.steps.shoulder_deg),
            ("steps.elbow_deg", self.steps.elbow_deg),
            ("steps.wrist_deg", self.steps.wrist_deg),
            ("steps.grip_mm", self.steps.grip_mm),
            ("sonar.slope_mm", self.sonar.slope_mm),
            ("geometry.finger_reach_mm", self.geometry.finger_reach_mm),
            (
                "geometry.finger_half_height_mm",
                self.geometry.finger_half_height_mm,
            ),
            ("geometry.finger_length_mm", self.geometry.finger_length_mm),
            (
                "geometry.finger_thickness_mm",
                self.geometry.finger_thickness_mm,
            ),
            ("geometry.palm_length_mm", self.geometry.palm_length_mm),
            (
                "geometry.palm_half_height_mm",
                self.geometry.palm_half_height_mm,
            ),
            ("geometry.squeeze_mm", self.geometry.squeeze_mm),
            (
                "geometry.sonar_half_angle_deg",
                self.geometry.sonar_half_angle_deg,
            ),
            ("geometry.sonar_max_mm", self.geometry.sonar_max_mm),
        ];
        let non_negative = [
            (
                "geometry.shoulder_height_mm",
                self.geometry.shoulder_height_mm,
            ),
            ("geometry.upper_beam_mm", self.geometry.upper_beam_mm),
            ("geometry.lower_beam_mm", self.geometry.lower_beam_mm),
            (
                "geometry.finger_forward_mm",
                self.geometry.finger_forward_mm,
            ),
            ("geometry.max_slide_mm", self.geometry.max_slide_mm),
            ("geometry.sonar_forward_mm", self.geometry.sonar_forward_mm),
            ("geometry.sonar_height_mm", self.geometry.sonar_height_mm),
            ("geometry.sonar_min_mm", self.geometry.sonar_min_mm),
            ("sonar.noise_mm", self.sonar.noise_mm),
        ];
        for (key, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("`{key}` must be 0 or more, got {v}"));
            }
        }
        if self.geometry.sonar_half_angle_deg >= 45.0 {
            return Err("`geometry.sonar_half_angle_deg` must be below 45".into());
        }
        if self.geometry.palm_length_mm >= self.geometry.finger_reach_mm {
            return Err("`geometry.palm_length_mm` must be less than `finger_reach_mm`".into());
        }
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("`{key}` must be a positive number, got {v}"));
            }
        }
        let ranges = [
            ("limits.waist_deg", self.limits.waist_deg),
            ("limits.shoulder_deg", self.limits.shoulder_deg),
            ("limits.elbow_deg", self.limits.elbow_deg),
            ("limits.wrist_deg", self.limits.wrist_deg),
            ("limits.pitch_deg", self.limits.pitch_deg),
            ("limits.roll_deg", self.limits.roll_deg),
            ("limits.speed", self.limits.speed),
        ];
        for (key, r) in ranges {
            if !(r.0.is_finite() && r.1.is_finite() && r.0 <= r.1) {
                return Err(format!("`{key}` must be [min, max] with min <= max"));
            }
        }
        let t = &self.timing;
        if !(1..=100_000).contains(&t.step_rate) {
            return Err(format!(
                "`timing.step_rate` must be within 1…100000, got {}",
                t.step_rate
            ));
        }
        if !(300..=10_000_000).contains(&t.baud) {
            return Err(format!(
                "`timing.baud` must be within 300…10000000, got {}",
                t.baud
            ));
        }
        if !(1..=3).contains(&t.protocol) {
            return Err(format!(
                "`timing.protocol` must be 1, 2 or 3, got {}",
                t.protocol
            ));
        }
        for (key, v) in [
            ("timing.ranging_ms", t.ranging_ms),
            ("timing.no_echo_ms", t.no_echo_ms),
        ] {
            if !(v.is_finite() && (0.0..=10_000.0).contains(&v)) {
                return Err(format!(
                    "`{key}` must be within 0…10000 ms, got {}",
                    crate::value::fmt_num(v)
                ));
            }
        }
        self.validate_motion()?;
        self.validate_endstops()?;
        if !self.limits.speed.contains(self.default_speed as f64) {
            return Err("`default_speed` lies outside `limits.speed`".into());
        }
        self.validate_physical()?;
        self.validate_motors()
    }

    /// `[motors]` and `[kinematics]`: step sizes a real motor can have,
    /// one direction per motor, a fixed hand pitch a hand can have.
    /// `[motion]`: both keys or neither; speed 1 (`timing.step_rate` steps
    /// a second) must be a rate the motors start at, so a ramp can begin.
    fn validate_motion(&self) -> Result<(), String> {
        let m = &self.motion;
        match (m.start_steps_per_s, m.accel_steps_per_s2) {
            (None, None) => Ok(()),
            (Some(_), None) => Err(
                "`motion.start_steps_per_s` needs `accel_steps_per_s2` beside it: give both or neither"
                    .into(),
            ),
            (None, Some(_)) => Err(
                "`motion.accel_steps_per_s2` needs `start_steps_per_s` beside it: give both or neither"
                    .into(),
            ),
            (Some(start), Some(accel)) => {
                let rate = self.timing.step_rate as f64;
                if !(start.is_finite() && start >= rate && start <= 1e6) {
                    return Err(format!(
                        "`motion.start_steps_per_s` must be within {}…1000000 (speed 1 is \
                         `timing.step_rate` = {} steps/s, and a motor must start at it), got {}",
                        self.timing.step_rate,
                        self.timing.step_rate,
                        crate::value::fmt_num(start)
                    ));
                }
                if !(accel.is_finite() && accel > 0.0 && accel <= 1e8) {
                    return Err(format!(
                        "`motion.accel_steps_per_s2` must be more than 0 and at most 100000000, got {}",
                        crate::value::fmt_num(accel)
                    ));
                }
                Ok(())
            }
        }
    }

    /// `[[endstops]]`: a motor of the board's six once each, speeds, a
    /// back-off and a travel of 1 or more.
    fn validate_endstops(&self) -> Result<(), String> {
        let mut seen = 0u8;
        for e in &self.endstops {
            if !(1..=6).contains(&e.motor) {
                return Err(format!(
                    "`endstops.motor` names a motor 1…6 (M1 the waist), got {}",
                    e.motor
                ));
            }
            if seen & (1 << (e.motor - 1)) != 0 {
                return Err(format!(
                    "`endstops.motor` {}: a motor has one homing switch",
                    e.motor
                ));
            }
            seen |= 1 << (e.motor - 1);
            for (key, v) in [
                ("endstops.fast_steps_per_s", e.fast_steps_per_s as u64),
                ("endstops.slow_steps_per_s", e.slow_steps_per_s as u64),
                ("endstops.backoff_steps", e.backoff_steps),
                ("endstops.max_steps", e.max_steps),
            ] {
                if v == 0 || v > 1_000_000 {
                    return Err(format!("`{key}` must be within 1…1000000, got {v}"));
                }
            }
            if e.at_steps.unsigned_abs() > 10_000_000 {
                return Err(format!(
                    "`endstops.at_steps` must be within ±10000000, got {}",
                    e.at_steps
                ));
            }
        }
        Ok(())
    }

    fn validate_motors(&self) -> Result<(), String> {
        for s in &self.steps_per_deg {
            if !(s.is_finite() && (1.0 / MAX_STEP..=1.0 / MIN_STEP).contains(s)) {
                return Err(format!(
                    "`motors.steps_per_deg` must be within {}…{} per degree, got {}",
                    crate::value::fmt_num(1.0 / MAX_STEP),
                    crate::value::fmt_num(1.0 / MIN_STEP),
                    crate::value::fmt_num(*s)
                ));
            }
        }
        if self.family() == Family::Planar {
            let motors = 3 + match self.kinematics.wrist {
                WristDrive::Differential => 2,
                WristDrive::Level => 0,
                WristDrive::LevelRoll => 1,
            };
            if !self.direction.is_empty() && self.direction.len() != motors {
                return Err(format!(
                    "`motors.direction` has {} entries; this arm has {motors} motors besides the gripper",
                    self.direction.len()
                ));
            }
            let p = self.kinematics.hand_pitch_deg;
            if !(p.is_finite() && (-90.0..=90.0).contains(&p)) {
                return Err(format!(
                    "`kinematics.hand_pitch_deg` must be within -90…90, got {}",
                    crate::value::fmt_num(p)
                ));
            }
            if self.kinematics.tool_link.is_some() {
                return Err("`kinematics.tool_link` is for a URDF profile".into());
            }
            let l = &self.links;
            for (key, v) in [
                ("links.hand_offset_mm", l.hand_offset_mm),
                ("links.hand_drop_mm", l.hand_drop_mm),
            ] {
                if !(v.is_finite() && (-MAX_LENGTH_MM..=MAX_LENGTH_MM).contains(&v)) {
                    return Err(format!("`{key}` must be within ±{MAX_LENGTH_MM} mm"));
                }
                if v != 0.0 && self.kinematics.wrist == WristDrive::Differential {
                    return Err(format!(
                        "`{key}` is for a hand a linkage holds (`wrist = \"level\"` or `\"level-roll\"`): a wrist with motors carries the hand's geometry in `[geometry]`"
                    ));
                }
            }
        }
        Ok(())
    }

    /// Values a real arm can have, so that no counter can overflow and no
    /// single statement can take minutes: a step is 0.0001…10 degrees (or
    /// mm), a joint turns within ±360°, links and the gripper are at most
    /// 10 m, and the home pose lies within the joint limits. With these, a
    /// joint's whole range is at most 7.2 million steps.
    fn validate_physical(&self) -> Result<(), String> {
        let steps = [
            ("steps.waist_deg", self.steps.waist_deg),
            ("steps.shoulder_deg", self.steps.shoulder_deg),
            ("steps.elbow_deg", self.steps.elbow_deg),
            ("steps.wrist_deg", self.steps.wrist_deg),
            ("steps.grip_mm", self.steps.grip_mm),
        ];
        for (key, v) in steps {
            if !(MIN_STEP..=MAX_STEP).contains(&v) {
                return Err(format!(
                    "`{key}` must be within {MIN_STEP}…{MAX_STEP} per step, got {}",
                    crate::value::fmt_num(v)
                ));
            }
        }
        let joints = [
            ("limits.waist_deg", self.limits.waist_deg),
            ("limits.shoulder_deg", self.limits.shoulder_deg),
            ("limits.elbow_deg", self.limits.elbow_deg),
            ("limits.wrist_deg", self.limits.wrist_deg),
            ("limits.pitch_deg", self.limits.pitch_deg),
            ("limits.roll_deg", self.limits.roll_deg),
        ];
        for (key, r) in joints {
            if r.0 < -360.0 || r.1 > 360.0 {
                return Err(format!("`{key}` must lie within -360…360 degrees"));
            }
        }
        let (lo, hi) = (self.limits.speed.0, self.limits.speed.1);
        if lo < 1.0 || hi > 1000.0 {
            return Err(format!(
                "`limits.speed` must lie within 1…1000, got [{lo}, {hi}]"
            ));
        }
        let lengths = [
            ("links.upper_arm_mm", self.links.upper_arm_mm),
            ("links.forearm_mm", self.links.forearm_mm),
            ("home.grip_open_mm", self.home.grip_open_mm),
        ];
        for (key, v) in lengths {
            if !(v.is_finite() && (0.0..=MAX_LENGTH_MM).contains(&v)) {
                return Err(format!(
                    "`{key}` must be within 0…{MAX_LENGTH_MM} mm, got {}",
                    crate::value::fmt_num(v)
                ));
            }
        }
        let home = [
            ("home.waist_deg", self.home.waist_deg, self.limits.waist_deg),
            (
                "home.shoulder_deg",
                self.home.shoulder_deg,
                self.limits.shoulder_deg,
            ),
            ("home.elbow_deg", self.home.elbow_deg, self.limits.elbow_deg),
        ];
        for (key, v, r) in home {
            if !(v.is_finite() && r.contains(v)) {
                return Err(format!(
                    "`{key}` = {v} lies outside its joint limits [{}, {}]",
                    r.0, r.1
                ));
            }
        }
        Ok(())
    }

    /// Maximum wrist distance from the shoulder axis.
    pub fn reach_mm(&self) -> f64 {
        self.links.upper_arm_mm + self.links.forearm_mm
    }

    /// Gripper steps that close it fully from home (negative).
    pub fn grip_closed_steps(&self) -> i64 {
        -(self.home.grip_open_mm / self.steps.grip_mm).round() as i64
    }
}

/// A profile file that could not be read.
pub type ProfileError = crate::diag::FileError;

/// Smallest and largest step, degrees or mm (`validate_physical`).
pub const MIN_STEP: f64 = 1e-4;
pub const MAX_STEP: f64 = 10.0;
/// Longest link or gripper opening, mm.
pub const MAX_LENGTH_MM: f64 = 10_000.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unphysical_values_are_refused_at_their_key() {
        let with = |from: &str, to: &str| {
            assert!(RM101_TOML.contains(from), "{from}");
            Profile::from_toml(&RM101_TOML.replacen(from, to, 1))
        };
        for (from, to, key) in [
            ("waist_deg = 0.04", "waist_deg = 1e-12", "steps.waist_deg"),
            ("grip_mm = 0.04", "grip_mm = 100.0", "steps.grip_mm"),
            (
                "waist_deg = [-120.0, 120.0]",
                "waist_deg = [-1e300, 1e300]",
                "limits.waist_deg",
            ),
            (
                "shoulder_deg = 45.0",
                "shoulder_deg = 140.0",
                "home.shoulder_deg",
            ),
            ("speed = [1.0, 20.0]", "speed = [1.0, 1e12]", "limits.speed"),
        ] {
            let e = with(from, to).unwrap_err();
            assert!(e.message.contains(key), "{}", e.message);
            let span = e.span.unwrap_or_else(|| panic!("{key} not located"));
            let text = RM101_TOML.replacen(from, to, 1);
            let line = text[..span.start].matches('\n').count() + 1;
            let want = text.lines().position(|l| l.starts_with(to)).unwrap() + 1;
            // The key of that name in its table (`waist_deg` is in three).
            assert_eq!(line, want, "{key}");
        }
    }

    #[test]
    fn motion_and_endstops_are_checked_at_their_key() {
        let board = include_str!("../../firmware/board.toml");
        let p = Profile::from_toml(board).expect("firmware/board.toml parses");
        assert_eq!(p.motion.start_steps_per_s, Some(300.0));
        assert_eq!(p.endstops.len(), 6);
        assert_eq!(p.endstops[0].dir(), 1);
        assert!(
            Profile::rm101().endstops.is_empty()
                && Profile::rm101().motion.start_steps_per_s.is_none()
        );
        for (from, to, key) in [
            (
                "start_steps_per_s = 300.0",
                "start_steps_per_s = 50.0",
                "motion.start_steps_per_s",
            ),
            (
                "accel_steps_per_s2 = 4000.0",
                "accel_steps_per_s2 = 0.0",
                "motion.accel_steps_per_s2",
            ),
            (
                "accel_steps_per_s2 = 4000.0",
                "",
                "motion.start_steps_per_s",
            ),
            ("motor = 6 ", "motor = 9 ", "endstops.motor"),
            ("motor = 6 ", "motor = 2 ", "endstops.motor"),
            (
                "backoff_steps = 40",
                "backoff_steps = 0",
                "endstops.backoff_steps",
            ),
        ] {
            assert!(board.contains(from), "{from}");
            let text = board.replacen(from, to, 1);
            let e = Profile::from_toml(&text).unwrap_err();
            assert!(e.message.contains(key), "{key}: {}", e.message);
            let span = e.span.unwrap_or_else(|| panic!("{key} not located"));
            // The whole line the span starts in (at the key or its value).
            let from = text[..span.start].rfind('\n').map_or(0, |i| i + 1);
            let line = text[from..].lines().next().unwrap_or("");
            let leaf = key.split('.').next_back().unwrap_or("");
            assert!(
                line.contains(leaf) || line.starts_with('['),
                "{key}: at `{line}`"
            );
        }
        let e =
            Profile::from_toml(&board.replacen("side = \"max\"", "side = \"up\"", 1)).unwrap_err();
        assert!(e.span.is_some(), "{}", e.message);
    }

    #[test]
    fn builtin_parses() {
        let p = Profile::from_toml(RM101_TOML).unwrap();
        assert_eq!(p.links.upper_arm_mm, 200.0);
        assert_eq!(p.steps.elbow_deg, 0.08);
        assert_eq!(p.grip_closed_steps(), -2000);
        // Made without parsing its text (`rm101::raw`), it is the profile
        // its text gives, bit for bit.
        assert_eq!(format!("{:?}", Profile::rm101()), format!("{p:?}"));
        Profile::rm101().validate().unwrap();
    }

    #[test]
    fn the_rm101_values_are_its_toml() {
        // The values made without the parse are the parse's, bit for bit:
        // `{:?}` writes an f64 in the fewest digits that read back as the
        // same bits, so equal texts are equal values.
        let parsed: RawProfile = toml::from_str(RM101_TOML).unwrap();
        assert_eq!(
            format!("{:?}", rm101::raw()),
            format!("{parsed:?}"),
            "profiles/rm101.toml and src/profile/rm101.rs differ: make rm101.rs say what the file says"
        );
        // And a value changed in the text is seen.
        let text = RM101_TOML.replace("slope_mm = 1.985", "slope_mm = 1.9850000000000003");
        let changed: RawProfile = toml::from_str(&text).unwrap();
        assert_ne!(format!("{:?}", rm101::raw()), format!("{changed:?}"));
    }

    #[test]
    fn defaults_are_the_rm101_tables() {
        // The defaults built from the parsed RM-101 are what serde reads of
        // the same tables (every key a table leaves out defaulted alike).
        #[derive(Deserialize)]
        struct Whole {
            #[serde(flatten)]
            d: Defaults,
            #[serde(flatten)]
            _rest: toml::Table,
        }
        let w: Whole = toml::from_str(RM101_TOML).unwrap();
        assert_eq!(format!("{:?}", rm101_defaults()), format!("{:?}", w.d));
    }

    #[test]
    fn bad_values_are_refused() {
        let text = RM101_TOML.replace("forearm_mm = 150.0", "forearm_mm = -1.0");
        let e = Profile::from_toml(&text).unwrap_err();
        assert!(e.message.contains("links.forearm_mm"), "{}", e.message);
        let e = Profile::from_toml("name = 3").unwrap_err();
        assert!(e.span.is_some());
    }
}
