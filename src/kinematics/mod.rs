//! The kinematic seam: every arm a profile can describe sits behind one
//! small fixed interface ([`Kinematics`]), as Klipper's kinematics do, and
//! the rest of armscript sees it only through [`Arm`]: motor counters ↔
//! joint positions ↔ the tool's pose, point-to-point targets, straight-line
//! planning, limits and the hand's place for the simulator and pictures.
//!
//! Families: [`planar`] (the RM-101's waist + two-link arm + wrist, and
//! arms of its shape; formulas in docs/method.md §1–§4) and [`serial`]
//! (any chain of turning joints from a URDF file). A motor vector is
//! [`Steps`], up to [`MAX_MOTORS`] motors; the profile says how many.

mod hand;
pub mod line;
pub mod planar;
pub mod serial;

pub use hand::{Fingertips, Hand};

use crate::profile::Profile;
use crate::value::Fixed;
use line::{Increment, LineSpec};
use std::fmt;
use std::sync::Arc;

/// Slots of [`sin_cos`]'s memory (a power of two).
const MEMO_SLOTS: usize = 4096;

thread_local! {
    /// The last sines and cosines asked, by the argument's bits. A slot
    /// starts as 0.0's: (+0.0).sin_cos() is (0.0, 1.0) exactly.
    static MEMO: [std::cell::Cell<(u64, f64, f64)>; MEMO_SLOTS] =
        const { [const { std::cell::Cell::new((0, 0.0, 1.0)) }; MEMO_SLOTS] };
}

/// `x.sin_cos()`, bit for bit, remembered by `x`'s bits: a run asks the
/// same angles many times (the planner's new forearm, then the simulator's
/// pose, the hand and the travel bound at each end of every command, in
/// the check and again in the run), and a lookup costs a tenth of libm.
/// Hand-written: a memo keyed by exact bits needs no crate.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    let bits = x.to_bits();
    let slot =
        (bits.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> (64 - MEMO_SLOTS.trailing_zeros())) as usize;
    MEMO.with(|m| {
        let cell = &m[slot];
        let (k, s, c) = cell.get();
        if k == bits {
            return (s, c);
        }
        let (s, c) = x.sin_cos();
        cell.set((bits, s, c));
        (s, c)
    })
}

/// Most motors an arm may have (the motor set is a byte, [`Motors`]).
pub const MAX_MOTORS: usize = 8;
/// Most named joints an arm may have.
pub const MAX_JOINTS: usize = 8;

/// Signed step counts of the arm's motors, M1 … M8; the motors past the
/// profile's count stay zero. As counters: where each motor stands,
/// counted from home; as a command: the steps each is to make.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Steps(pub [i64; MAX_MOTORS]);

impl Steps {
    /// Every motor at zero: home, or a command that moves nothing.
    pub const ZERO: Steps = Steps([0; MAX_MOTORS]);

    /// Counts for the first motors (the rest zero); more than
    /// [`MAX_MOTORS`] are cut off.
    pub fn from_slice(counts: &[i64]) -> Steps {
        let mut s = Steps::ZERO;
        for (v, c) in s.0.iter_mut().zip(counts) {
            *v = *c;
        }
        s
    }

    /// The counts of the first `n` motors.
    pub fn first(&self, n: usize) -> &[i64] {
        &self.0[..n.min(MAX_MOTORS)]
    }

    /// Every count, the unused motors' zeros included.
    pub fn iter(&self) -> std::slice::Iter<'_, i64> {
        self.0.iter()
    }

    pub fn is_zero(&self) -> bool {
        self.0 == [0; MAX_MOTORS]
    }

    /// These counters after a command `d`.
    #[inline]
    pub fn apply(&self, d: &Steps) -> Steps {
        let mut out = *self;
        for (o, s) in out.0.iter_mut().zip(d.0) {
            *o += s;
        }
        out
    }

    /// The command that takes these counters to `to`.
    #[inline]
    pub fn to(&self, to: &Steps) -> Steps {
        let mut out = *to;
        for (o, s) in out.0.iter_mut().zip(self.0) {
            *o -= s;
        }
        out
    }
}

impl std::ops::Index<usize> for Steps {
    type Output = i64;
    #[inline]
    fn index(&self, i: usize) -> &i64 {
        &self.0[i]
    }
}

impl std::ops::IndexMut<usize> for Steps {
    #[inline]
    fn index_mut(&mut self, i: usize) -> &mut i64 {
        &mut self.0[i]
    }
}

impl fmt::Debug for Steps {
    /// The motors up to the last one that moves, at least six (the
    /// RM-101's), so a message reads like the trace's columns.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let last = self.0.iter().rposition(|v| *v != 0).map_or(0, |i| i + 1);
        f.debug_list().entries(&self.0[..last.max(6)]).finish()
    }
}

impl<'a> IntoIterator for &'a Steps {
    type Item = &'a i64;
    type IntoIter = std::slice::Iter<'a, i64>;
    fn into_iter(self) -> Self::IntoIter {
        self.0.iter()
    }
}

/// A set of motors, as a bit mask (motor `i` is bit `i`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Motors(u8);

impl Motors {
    pub const NONE: Motors = Motors(0);

    /// The first `n` motors.
    pub fn first(n: usize) -> Motors {
        Motors(if n >= 8 { 0xff } else { (1u8 << n) - 1 })
    }
    pub fn one(motor: usize) -> Motors {
        Motors(1 << motor)
    }
    pub fn contains(self, motor: usize) -> bool {
        motor < MAX_MOTORS && self.0 & (1 << motor) != 0
    }
    pub fn with(self, other: Motors) -> Motors {
        Motors(self.0 | other.0)
    }
    pub fn without(self, other: Motors) -> Motors {
        Motors(self.0 & !other.0)
    }
    pub fn is_subset(self, of: Motors) -> bool {
        self.0 & !of.0 == 0
    }
    /// The motors whose counters are known.
    pub fn known(pose: &[Option<i64>; MAX_MOTORS]) -> Motors {
        let mut m = 0;
        for (i, k) in pose.iter().enumerate() {
            if k.is_some() {
                m |= 1 << i;
            }
        }
        Motors(m)
    }

    /// The motors a step command moves.
    pub fn moved_by(steps: &Steps) -> Motors {
        let mut m = 0;
        for (i, s) in steps.iter().enumerate() {
            if *s != 0 {
                m |= 1 << i;
            }
        }
        Motors(m)
    }
}

/// What the motors do, as the motion layer and the check need to know it:
/// which one turns the arm's plane (the first joint), which ones carry the
/// arm (lines and joint moves read them), which one is the gripper.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MotorRoles {
    pub turn: Motors,
    pub arm: Motors,
    pub grip: Motors,
    pub all: Motors,
}

impl MotorRoles {
    /// Every motor in every role: for questions whose answer does not
    /// depend on the arm ("does it move anything at all").
    pub const ANY: MotorRoles = MotorRoles {
        turn: Motors(0xff),
        arm: Motors(0xff),
        grip: Motors(0xff),
        all: Motors(0xff),
    };
}

/// A name kept for the rest of the process: joint names come from profile
/// files, and the values a script reads (`pose.NAME`) and the errors that
/// name a joint hold them as `&'static str`. Each distinct name is kept once,
/// so the memory is bounded by the names ever loaded.
pub fn intern(name: &str) -> &'static str {
    static NAMES: std::sync::Mutex<Vec<&'static str>> = std::sync::Mutex::new(Vec::new());
    let mut names = NAMES
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    if let Some(n) = names.iter().find(|n| **n == name) {
        return n;
    }
    let n: &'static str = Box::leak(name.to_owned().into_boxed_str());
    names.push(n);
    n
}

/// A named joint coordinate: what `joints NAME=…` sets and `pose.NAME`
/// reads.
#[derive(Debug, Clone, PartialEq)]
pub struct JointInfo {
    pub name: &'static str,
    /// Limits, in its unit.
    pub min: f64,
    pub max: f64,
    /// What it is, for help and hover.
    pub doc: &'static str,
    /// It orients the hand (the planar family's pitch and roll, a URDF
    /// arm's joints after the third): a joint move that does not name it
    /// keeps the hand's orientation, and a point need not give it.
    pub hand: bool,
}

/// Joint positions in degrees, in the order of [`Kinematics::joints`].
pub type Joints = [f64; MAX_JOINTS];

/// The joints' names in the same order, `""` past the last.
pub type JointNames = [&'static str; MAX_JOINTS];

/// The pose the step counters stand for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// The named joints' positions, in [`Kinematics::joints`] order.
    pub joints: Joints,
    /// The tool point in the arm's plane, mm: its distance from the first
    /// joint's axis and its height (the planar family: the wrist axis,
    /// from the shoulder axis (3.1)-(3.2)).
    pub x: f64,
    pub z: f64,
    /// The hand's angle to the horizontal (0 level, positive up) and its
    /// roll about its own axis, degrees.
    pub pitch: f64,
    pub roll: f64,
    /// The bearing of the arm's plane: the first joint's angle, degrees.
    pub bearing: f64,
    /// The hand's pitch relative to the forearm, where the arm has one
    /// (the RM-101's `wrist`).
    pub wrist: Option<f64>,
    /// Gripper opening, mm.
    pub grip_mm: f64,
}

impl Pose {
    /// A joint's position by index.
    pub fn joint(&self, i: usize) -> f64 {
        self.joints[i]
    }

    /// The pose's values by name, as a script and `--json` see them: the
    /// joints in order, the wrist where there is one, the hand's pitch and
    /// roll where they are not joints, the tool point and the gripper.
    pub fn named(&self, names: &JointNames) -> Vec<(&'static str, f64)> {
        let mut v: Vec<(&'static str, f64)> = names
            .iter()
            .zip(self.joints)
            .filter(|(n, _)| !n.is_empty())
            .map(|(n, deg)| (*n, deg))
            .collect();
        if let Some(w) = self.wrist {
            v.push(("wrist", w));
        }
        for (k, x) in [
            ("pitch", self.pitch),
            ("roll", self.roll),
            ("x", self.x),
            ("z", self.z),
            ("grip", self.grip_mm),
        ] {
            if !v.iter().any(|(n, _)| *n == k) {
                v.push((k, x));
            }
        }
        v
    }
}

/// A joint, for messages: its name and whether it is the gripper (mm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Joint {
    pub name: &'static str,
    pub mm: bool,
}

impl Joint {
    pub fn named(name: &'static str) -> Joint {
        Joint { name, mm: false }
    }
    pub fn gripper() -> Joint {
        Joint {
            name: "gripper",
            mm: true,
        }
    }
    /// The unit of the joint's position.
    pub fn unit(&self) -> &'static str {
        if self.mm { " mm" } else { "°" }
    }
    pub fn is(&self, name: &str) -> bool {
        self.name == name
    }
}

impl fmt::Display for Joint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name)
    }
}

/// Why a target or a path cannot be reached.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum KinError {
    #[error(
        "wrist target X={} Z={} mm is {} mm from the shoulder; the arm reaches {min:.2}…{max:.2} mm",
        Fixed(*x, 2), Fixed(*z, 2), Fixed(*dist, 2)
    )]
    OutOfReach {
        x: f64,
        z: f64,
        dist: f64,
        min: f64,
        max: f64,
    },
    #[error("{joint} would go to {}{u}, outside its limits {min}…{max}{u}", Fixed(*value, 2), u = joint.unit())]
    JointLimit {
        joint: Joint,
        value: f64,
        min: f64,
        max: f64,
    },
    /// The elbow would go below `min`: the arm nearly straight, or (the
    /// forearm, `forearm`° from horizontal at the start, leaning back past
    /// vertical) the line's next point lies on the elbow's other side.
    #[error("{}", straight_words(*.elbow, *.min, *.forearm))]
    ArmStraight { elbow: f64, min: f64, forearm: f64 },
    #[error(
        "the forearm is {what} ({forearm:.2}° from horizontal): the wrist cannot go further {dir} this way"
    )]
    Forearm {
        what: &'static str,
        dir: &'static str,
        forearm: f64,
    },
    #[error(
        "the move starts {off:.2} mm off its line {axis}={line:.2} (tolerance {tol} mm); move onto the line first"
    )]
    OffLine {
        axis: &'static str,
        line: f64,
        off: f64,
        tol: f64,
    },
    #[error("the end {axis}={end:.2} lies behind the start ({axis}={start:.2}) for a move {way}")]
    Behind {
        axis: &'static str,
        end: f64,
        start: f64,
        way: &'static str,
    },
    #[error("an increment of {d} mm is smaller than one motor step here: the wrist would not move")]
    NoProgress { d: f64 },
    #[error("{0}")]
    Invalid(String),
}

/// Whether a forearm this many degrees from horizontal leans back past vertical.
pub fn past_vertical(forearm_deg: f64) -> bool {
    forearm_deg.to_radians().cos() < 0.0
}

fn straight_words(elbow: f64, min: f64, forearm: f64) -> String {
    if past_vertical(forearm) {
        format!(
            "the forearm leans back past vertical ({forearm:.2}° from horizontal): the line's next point would put the elbow at {elbow:.2}°, on its other side"
        )
    } else {
        format!(
            "the arm would be nearly straight (elbow {elbow:.2}°, below {min}°): the straight-line method is inaccurate there"
        )
    }
}

/// Joint targets, by index in [`Kinematics::joints`]; `None` keeps the
/// joint (the planar family's wrist keeps the hand's pitch and roll).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct JointTarget(pub [Option<f64>; MAX_JOINTS]);

impl JointTarget {
    /// No joint named: every joint stays.
    pub const KEEP: JointTarget = JointTarget([None; MAX_JOINTS]);

    pub fn set(mut self, joint: usize, deg: f64) -> JointTarget {
        self.0[joint] = Some(deg);
        self
    }
    pub fn get(&self, joint: usize) -> Option<f64> {
        self.0[joint]
    }
    /// The joints it names, with their targets.
    pub fn named(&self) -> impl Iterator<Item = (usize, f64)> + '_ {
        self.0
            .iter()
            .enumerate()
            .filter_map(|(i, v)| v.map(|v| (i, v)))
    }
}

/// A point-to-point target for the tool: a position in the arm's plane,
/// optionally the plane's bearing and the hand's pitch and roll (`None`
/// keeps them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ToolTarget {
    pub x: f64,
    pub z: f64,
    pub bearing: Option<f64>,
    pub pitch: Option<f64>,
    pub roll: Option<f64>,
}

/// The hand's place in space, in the world's frame (mm: x ahead at
/// bearing 0, y to the robot's right, z the height above the floor, as
/// docs/worlds.md has it): its origin (the wrist axis, the tool point) and
/// its unit axes: `along` the hand toward the fingertips, `across` it from
/// the left finger to the right one (the fingers close along it), and `up`
/// (the hand's top: up when the hand is level and not rolled).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandFrame {
    pub origin: [f64; 3],
    pub along: [f64; 3],
    pub across: [f64; 3],
    pub up: [f64; 3],
}

impl HandFrame {
    /// The hand of a pose whose tool point lies in the vertical plane of
    /// its bearing, `x` from the first joint's axis and `z` above a base
    /// `base_height` above the floor, pitched and rolled as the pose says.
    /// A positive roll turns the hand's top toward its right.
    pub fn of_pose(p: &Pose, base_height: f64) -> HandFrame {
        let (sb, cb) = sin_cos(p.bearing.to_radians());
        let (sp, cp) = sin_cos(p.pitch.to_radians());
        let (sr, cr) = sin_cos(p.roll.to_radians());
        let along = [cp * cb, cp * sb, sp];
        let right = [-sb, cb, 0.0];
        let top = [-sp * cb, -sp * sb, cp];
        let mix = |a: [f64; 3], b: [f64; 3], ka: f64, kb: f64| {
            [
                a[0] * ka + b[0] * kb,
                a[1] * ka + b[1] * kb,
                a[2] * ka + b[2] * kb,
            ]
        };
        HandFrame {
            origin: [p.x * cb, p.x * sb, base_height + p.z],
            along,
            across: mix(right, top, cr, -sr),
            up: mix(top, right, cr, sr),
        }
    }

    /// A point `a` along the hand, `v` across it and `n` up from its origin.
    pub fn point(&self, a: f64, v: f64, n: f64) -> [f64; 3] {
        std::array::from_fn(|i| {
            self.origin[i] + a * self.along[i] + v * self.across[i] + n * self.up[i]
        })
    }
}

/// The increments of a straight line, planned one at a time.
pub type LinePlanner<'a> = Box<dyn LinePlan + 'a>;

/// A straight line's planner: the increments one at a time (the
/// iterator), or many steps at once ([`LinePlan::fill`]), which saves
/// the 128-byte item and the call per increment where only the step
/// commands are wanted.
pub trait LinePlan: Iterator<Item = Result<Increment, KinError>> {
    /// The counters after the increments planned so far.
    fn counters(&self) -> Steps;

    /// Writes the next increments' step commands into `out`, as many as
    /// the line has (at most `out.len()`): how many it wrote, and the
    /// error that ended the line if one did (the line is then over, as
    /// after the iterator's `Err`). Fewer than `out.len()` and no error:
    /// the line ended. The same increments as the iterator's.
    fn fill(&mut self, out: &mut [Steps]) -> (usize, Option<KinError>) {
        for (i, o) in out.iter_mut().enumerate() {
            match self.next() {
                Some(Ok(inc)) => *o = inc.steps,
                Some(Err(e)) => return (i, Some(e)),
                None => return (i, None),
            }
        }
        (out.len(), None)
    }
}

/// One family of arms: everything armscript needs to know of an arm's
/// geometry, and nothing else. Implementations: [`planar::Planar`],
/// [`serial::Serial`].
pub trait Kinematics: fmt::Debug + Send + Sync {
    /// The family's name, as the profile's `[kinematics] type` says it.
    fn family(&self) -> &'static str;
    /// How many motors, the gripper's included.
    fn motor_count(&self) -> usize;
    fn roles(&self) -> MotorRoles;
    /// The named joints, in order.
    fn joints(&self) -> &[JointInfo];
    /// The joints the trace shows, as indices into [`Kinematics::joints`].
    fn trace_joints(&self) -> &[usize];
    /// The pose at counters (the gripper's opening is [`Arm`]'s).
    fn pose(&self, c: &Steps) -> Pose;
    /// The steps of a point-to-point move to joint targets, limits checked.
    fn joint_move(&self, from: &Steps, t: &JointTarget) -> Result<Steps, KinError>;
    /// The steps of a point-to-point move of the tool, limits checked.
    fn tool_move(&self, from: &Steps, t: &ToolTarget) -> Result<Steps, KinError>;
    /// The steps that turn the arm's plane (the first joint) to an angle,
    /// nothing else moving.
    fn turn(&self, from: &Steps, deg: f64) -> Result<Steps, KinError>;
    /// What can be checked of a tool target without a start pose: reach
    /// and the limits of the joints it decides.
    fn check_tool_target(&self, t: &ToolTarget) -> Result<(), KinError>;
    /// Start planning a straight line from `from`; fails at once if the
    /// start is off the line or the spec is unusable.
    fn line<'a>(&'a self, from: &Steps, spec: LineSpec) -> Result<LinePlanner<'a>, KinError>;
    /// The nearest and farthest the tool point can be from the arm's
    /// reference (the planar family: the shoulder axis), mm.
    fn reach(&self) -> (f64, f64);
    /// The arm's joints in its plane, from the base up to the tool point,
    /// as (distance from the first joint's axis, height above the floor),
    /// mm: what the pictures draw.
    fn side_points(&self, c: &Steps, shoulder_height: f64) -> Vec<(f64, f64)>;
    /// A bound on how far any point of the hand, `hand_r` from its origin,
    /// moves while the motors go monotonically from `a` to `b` (mm): the
    /// simulator's fast path skips motor steps within it.
    fn travel(&self, a: &Steps, b: &Steps, hand_r: f64) -> f64;
    /// The hand's place in space at counters, its base `base_height`
    /// above the floor (the planar family: the shoulder axis's height).
    fn hand_frame(&self, c: &Steps, base_height: f64) -> HandFrame {
        HandFrame::of_pose(&self.pose(c), base_height)
    }
    /// The motor that drives joint `j`, its degrees per step and the sign
    /// (a positive step turns the joint the negative way: -1), where one
    /// motor alone drives it (jogging by steps).
    fn joint_motor(&self, j: usize) -> Option<(usize, f64)>;
}

/// The gripper: a motor whose steps open and close the fingers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gripper {
    pub motor: usize,
    /// Opening per step, mm (negative steps close).
    pub mm_per_step: f64,
    /// The opening at home (fully open), mm.
    pub open_mm: f64,
}

/// The arm model built from a profile: the interface the VM, the
/// simulator and the checker use.
#[derive(Debug, Clone)]
pub struct Arm {
    pub profile: Profile,
    kin: Arc<dyn Kinematics>,
    roles: MotorRoles,
    grip: Gripper,
    names: &'static JointNames,
}

/// The joint names of an arm, kept once per distinct list (poses a script
/// reads refer to them).
fn names_of(kin: &dyn Kinematics) -> &'static JointNames {
    static KEPT: std::sync::Mutex<Vec<&'static JointNames>> = std::sync::Mutex::new(Vec::new());
    let mut names = [""; MAX_JOINTS];
    for (n, j) in names.iter_mut().zip(kin.joints()) {
        *n = j.name;
    }
    let mut kept = KEPT.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
    if let Some(k) = kept.iter().find(|k| ***k == names) {
        return k;
    }
    let k: &'static JointNames = Box::leak(Box::new(names));
    kept.push(k);
    k
}

/// BASIC's INT(v + 0.5): the paper's (3.9) rounding. Written with a
/// truncating cast, because without SSE4.1 `f64::floor` is a libm call and
/// this runs three times per planned increment.
#[inline]
pub fn round_half_up(v: f64) -> i64 {
    let t = v + 0.5;
    let i = t as i64;
    if (i as f64) > t { i - 1 } else { i }
}

impl Arm {
    pub fn new(profile: Profile) -> Arm {
        let kin: Arc<dyn Kinematics> = match profile.family() {
            crate::profile::Family::Planar => Arc::new(planar::Planar::new(&profile)),
            crate::profile::Family::Urdf => Arc::new(serial::Serial::new(&profile)),
        };
        let roles = kin.roles();
        let motor = (0..MAX_MOTORS)
            .find(|m| roles.grip.contains(*m))
            .unwrap_or(kin.motor_count().saturating_sub(1));
        let grip = Gripper {
            motor,
            mm_per_step: profile.steps.grip_mm,
            open_mm: profile.home.grip_open_mm,
        };
        let names = names_of(kin.as_ref());
        Arm {
            profile,
            kin,
            roles,
            grip,
            names,
        }
    }

    /// The arm's kinematics.
    pub fn kinematics(&self) -> &dyn Kinematics {
        self.kin.as_ref()
    }

    pub fn motor_count(&self) -> usize {
        self.kin.motor_count()
    }

    pub fn roles(&self) -> MotorRoles {
        self.roles
    }

    pub fn gripper(&self) -> Gripper {
        self.grip
    }

    /// The named joints.
    pub fn joints(&self) -> &[JointInfo] {
        self.kin.joints()
    }

    /// The named joints' names, in order (`""` past the last).
    pub fn joint_names(&self) -> &'static JointNames {
        self.names
    }

    /// A joint's index by name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.kin.joints().iter().position(|j| j.name == name)
    }

    /// The pose the counters stand for.
    pub fn pose(&self, c: &Steps) -> Pose {
        let mut p = self.kin.pose(c);
        p.grip_mm = self.grip.open_mm + c[self.grip.motor] as f64 * self.grip.mm_per_step;
        p
    }

    /// Step counts for a point-to-point move to joint targets, limits checked.
    pub fn joint_move(&self, from: &Steps, t: &JointTarget) -> Result<Steps, KinError> {
        self.kin.joint_move(from, t)
    }

    /// Step counts for a point-to-point move of the tool to X, Z (the
    /// hand's pitch and roll kept unless given), optionally turning the
    /// arm's plane.
    pub fn tool_move(&self, from: &Steps, t: &ToolTarget) -> Result<Steps, KinError> {
        self.kin.tool_move(from, t)
    }

    /// The tool's move to X, Z, the hand kept as it is.
    pub fn cartesian_move(
        &self,
        from: &Steps,
        x: f64,
        z: f64,
        bearing: Option<f64>,
    ) -> Result<Steps, KinError> {
        self.tool_move(
            from,
            &ToolTarget {
                x,
                z,
                bearing,
                pitch: None,
                roll: None,
            },
        )
    }

    /// Steps that turn the arm's plane (the first joint) to an angle.
    pub fn waist_move(&self, from: &Steps, deg: f64) -> Result<Steps, KinError> {
        self.kin.turn(from, deg)
    }

    /// Steps that set the gripper's opening, mm: 0 (closed) to the
    /// profile's full opening.
    pub fn grip_move(&self, from: &Steps, mm: f64) -> Result<Steps, KinError> {
        let g = self.grip;
        if !mm.is_finite() || !(0.0..=g.open_mm).contains(&mm) {
            return Err(KinError::JointLimit {
                joint: Joint::gripper(),
                value: mm,
                min: 0.0,
                max: g.open_mm,
            });
        }
        let target = ((mm - g.open_mm) / g.mm_per_step).round() as i64;
        let mut d = Steps::ZERO;
        d[g.motor] = target - from[g.motor];
        Ok(d)
    }

    /// Gripper steps that close it fully from home (negative).
    pub fn grip_closed_steps(&self) -> i64 {
        -(self.grip.open_mm / self.grip.mm_per_step).round() as i64
    }

    /// Start planning a straight line from the counters `from`.
    pub fn line(&self, from: &Steps, spec: LineSpec) -> Result<LinePlanner<'_>, KinError> {
        self.kin.line(from, spec)
    }

    /// The motor that alone drives joint `j`, and the joint's degrees per
    /// motor step (negative: a positive step turns it the negative way).
    pub fn joint_motor(&self, j: usize) -> Option<(usize, f64)> {
        self.kin.joint_motor(j)
    }

    /// Joint `j`'s position when its motor's counter is `n` (a joint one
    /// motor drives).
    pub fn joint_at(&self, j: usize, n: i64) -> f64 {
        let mut c = Steps::ZERO;
        if let Some((m, _)) = self.kin.joint_motor(j) {
            c[m] = n;
        }
        self.kin.pose(&c).joints[j]
    }

    /// The counter of joint `j`'s motor nearest to a position.
    pub fn joint_counter(&self, j: usize, deg: f64) -> i64 {
        let home = self.kin.pose(&Steps::ZERO).joints[j];
        match self.kin.joint_motor(j) {
            Some((_, step)) if step < 0.0 => (-(deg - home) / -step).round() as i64,
            Some((_, step)) => ((deg - home) / step).round() as i64,
            None => 0,
        }
    }

    /// Counters after a step command.
    #[inline]
    pub fn apply(c: &Steps, d: &Steps) -> Steps {
        c.apply(d)
    }

    /// The hand's place in the world at counters.
    pub fn hand_frame(&self, c: &Steps) -> HandFrame {
        self.kin
            .hand_frame(c, self.profile.geometry.shoulder_height_mm)
    }

    /// "X=… Z=… mm (waist …°, shoulder …°, elbow …°)": the tool point and
    /// the joints the trace shows.
    pub fn where_text(&self, c: &Steps) -> String {
        let p = self.pose(c);
        let joints = self.joints();
        let named: Vec<String> = self
            .kin
            .trace_joints()
            .iter()
            .map(|&j| format!("{} {:.2}°", joints[j].name, p.joints[j]))
            .collect();
        format!("X={:.2} Z={:.2} mm ({})", p.x, p.z, named.join(", "))
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn remembered_sines_are_libms() {
        // Many angles, each asked twice (slots shared and overwritten).
        for i in 0..5000 {
            let x = (i as f64 * 0.37).to_radians() - 20.0;
            for _ in 0..2 {
                let (s, c) = super::sin_cos(x);
                assert_eq!((s.to_bits(), c.to_bits()), {
                    let (s, c) = x.sin_cos();
                    (s.to_bits(), c.to_bits())
                });
            }
        }
        for x in [0.0, -0.0, f64::NAN, f64::INFINITY, 1e300] {
            let (a, b) = (super::sin_cos(x), x.sin_cos());
            assert_eq!(
                (a.0.to_bits(), a.1.to_bits()),
                (b.0.to_bits(), b.1.to_bits())
            );
        }
    }

    use super::*;

    #[test]
    fn steps_print_like_the_traces_columns() {
        let s = Steps::from_slice(&[0, -100, -829, -1406, 1406, 0]);
        assert_eq!(format!("{s:?}"), "[0, -100, -829, -1406, 1406, 0]");
        let mut t = s;
        t[7] = 3;
        assert_eq!(format!("{t:?}"), "[0, -100, -829, -1406, 1406, 0, 0, 3]");
        assert_eq!(s.to(&s.apply(&t)), t);
        assert!(Steps::ZERO.is_zero() && !t.is_zero());
    }

    #[test]
    fn a_rolled_hand_turns_its_top_to_the_right() {
        let arm = Arm::new(Profile::rm101());
        let mut p = arm.pose(&Steps::ZERO);
        let level = HandFrame::of_pose(&p, 200.0);
        let close = |a: [f64; 3], b: [f64; 3]| a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12);
        assert!(close(level.along, [1.0, 0.0, 0.0]) && close(level.across, [0.0, 1.0, 0.0]));
        assert!(close(level.up, [0.0, 0.0, 1.0]));
        assert!((level.origin[2] - (200.0 + p.z)).abs() < 1e-12);
        p.roll = 90.0;
        let rolled = HandFrame::of_pose(&p, 200.0);
        assert!(close(rolled.up, [0.0, 1.0, 0.0]) && close(rolled.across, [0.0, 0.0, -1.0]));
        p.roll = 0.0;
        p.pitch = -90.0;
        let down = HandFrame::of_pose(&p, 200.0);
        assert!(close(down.along, [0.0, 0.0, -1.0]) && close(down.up, [1.0, 0.0, 0.0]));
    }

    #[test]
    fn motor_sets() {
        assert_eq!(Motors::first(6), Motors(0b11_1111));
        assert_eq!(Motors::first(8), Motors(0xff));
        assert!(Motors::one(3).is_subset(Motors::first(4)));
        assert!(!Motors::first(4).contains(4));
    }
}
