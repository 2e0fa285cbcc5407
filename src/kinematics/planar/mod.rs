//! The planar family: a waist turning a vertical plane, a two-link arm in
//! it (shoulder and elbow) and a wrist, as on the RM-101. Counters to
//! angles, the wrist position (3.1)-(3.2), elbow-down inverse kinematics,
//! joint moves with the wrist's differential (M4 and M5: opposite ways
//! pitch the hand, the same way roll it), and the paper's straight lines
//! ([`line`]). Formulas and sign conventions: docs/method.md §1–§4.

mod line;

use super::line::LineSpec;
use super::{
    Joint, JointInfo, JointTarget, KinError, Kinematics, LinePlanner, MotorRoles, Motors, Pose,
    Steps, ToolTarget, round_half_up,
};
use crate::profile::{ElbowReference, Profile, Range, WristDrive, WristTracking};
use std::sync::atomic::AtomicU64;
use std::sync::atomic::Ordering::Relaxed;

/// The arm's motors as positions in [`Steps`]: the waist, shoulder and
/// elbow first; then the wrist's (two for a differential, as the RM-101's
/// M4 and M5, one that rolls a level hand, or none); the gripper last.
pub const WAIST: usize = 0;
pub const SHOULDER: usize = 1;
pub const ELBOW: usize = 2;
pub const WRIST_A: usize = 3;
pub const WRIST_B: usize = 4;

/// The joints' positions in [`Pose::joints`]: waist, shoulder, elbow,
/// then the hand's pitch and roll where motors set them.
pub const J_WAIST: usize = 0;
pub const J_SHOULDER: usize = 1;
pub const J_ELBOW: usize = 2;
pub const J_PITCH: usize = 3;
pub const J_ROLL: usize = 4;

/// Largest shoulder or elbow table the arm keeps (a profile with tiny
/// steps computes instead).
const MAX_TRIG_TABLE: i64 = 1 << 20;

/// Shoulder and elbow tables already made, most recent last: a run makes an
/// `Arm` for the compiler, the simulator and the host, all of one profile,
/// and they share one table of each (and the entries made in it).
static TRIG_TABLES: std::sync::Mutex<Vec<(TableKey, SharedTable)>> =
    std::sync::Mutex::new(Vec::new());
/// Tables kept (four a profile: the angles' and the turns', for the
/// profiles a process uses at once).
const TRIG_TABLES_KEPT: usize = 16;

/// sin and cos by counter, shared, each entry made when first asked for:
/// a process uses a part of the range (the grasp about a fifth of it),
/// and the whole cost 5 257 libm sin_cos for the RM-101.
type SharedTable = std::sync::Arc<TrigTable>;

/// Entries in one chunk of a [`TrigTable`]: 4 kB, a page.
const CHUNK: usize = 256;

/// A trig table by index, in chunks allocated (every entry NaN) when an
/// entry of theirs is first read. The RM-101's shoulder and elbow tables
/// are 84 kB: written whole when made, they were a third of a short
/// process's heap and a page fault for each of their pages, where a grasp
/// reads entries of about a fifth of the counters, scattered; chunks made
/// as they are read lie together on the heap. A turn table is one chunk
/// (the planner reads it at every increment, as a slice).
#[derive(Debug)]
pub(crate) struct TrigTable {
    len: usize,
    chunks: Box<[std::sync::OnceLock<Box<[TrigEntry; CHUNK]>>]>,
}

impl TrigTable {
    fn new(len: usize) -> TrigTable {
        TrigTable {
            len,
            chunks: (0..len.div_ceil(CHUNK))
                .map(|_| std::sync::OnceLock::new())
                .collect(),
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.len
    }

    pub(crate) fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The entry at `i`, its chunk allocated if not yet; `None` past the end.
    #[inline(always)]
    pub(crate) fn get(&self, i: usize) -> Option<&TrigEntry> {
        if i >= self.len {
            return None;
        }
        Some(&self.chunk(i / CHUNK)[i % CHUNK])
    }

    /// The whole table as one slice, where it is one chunk (else empty).
    pub(crate) fn whole(&self) -> &[TrigEntry] {
        match &*self.chunks {
            [_] => &self.chunk(0)[..self.len],
            _ => &[],
        }
    }

    /// Every entry in order (the tests read tables whole).
    #[cfg(test)]
    pub(crate) fn iter(&self) -> impl Iterator<Item = &TrigEntry> {
        (0..self.len).filter_map(|i| self.get(i))
    }

    /// How many chunks are allocated so far.
    #[cfg(test)]
    pub(crate) fn chunks_made(&self) -> usize {
        self.chunks.iter().filter(|c| c.get().is_some()).count()
    }

    #[inline(always)]
    fn chunk(&self, c: usize) -> &[TrigEntry; CHUNK] {
        // A copy of a constant, where a loop of stores cost 4 instructions
        // an entry.
        self.chunks[c].get_or_init(
            #[cold]
            || Box::new([const { TrigEntry::empty() }; CHUNK]),
        )
    }
}

/// One counter's sine and cosine, libm's bits, or NaN until made.
/// Atomics because the tables are shared between threads: each value is a
/// pure function of the counter, so whichever thread makes it stores the
/// same bits, and a reader that finds a NaN (not made yet, or half stored)
/// makes it itself or, on the planner's fast path, declines the increment.
/// Relaxed loads are plain loads on x86-64 and ARM.
#[derive(Debug)]
pub(crate) struct TrigEntry([AtomicU64; 2]);

/// An entry's words until it is made.
const NAN_BITS: u64 = f64::NAN.to_bits();

impl TrigEntry {
    const fn empty() -> TrigEntry {
        TrigEntry([AtomicU64::new(NAN_BITS), AtomicU64::new(NAN_BITS)])
    }

    /// sin and cos, either NaN where not made yet.
    #[inline(always)]
    pub(crate) fn get(&self) -> (f64, f64) {
        (
            f64::from_bits(self.0[0].load(Relaxed)),
            f64::from_bits(self.0[1].load(Relaxed)),
        )
    }

    /// sin and cos, made from `deg()` (libm's sin_cos of it in radians)
    /// where not made yet: the test inline, the making out of line (a
    /// line's planner reads an entry made at every increment but its first
    /// ones in a process).
    #[inline(always)]
    pub(crate) fn made(&self, deg: impl Fn() -> f64) -> (f64, f64) {
        let (s, c) = self.get();
        if !(s + c).is_nan() {
            return (s, c);
        }
        self.make(deg())
    }

    /// [`TrigEntry::made`] for the planner's fast path, which turns a NaN
    /// into a declined increment (the exact way): only the sine tested, so
    /// a cosine half stored by another thread gives a NaN, not a wrong value.
    #[inline(always)]
    pub(crate) fn made_fast(&self, deg: impl Fn() -> f64) -> (f64, f64) {
        let (s, c) = self.get();
        if !s.is_nan() {
            return (s, c);
        }
        self.make(deg())
    }

    /// Stores libm's sin and cos of `deg` degrees, and gives them.
    #[cold]
    #[inline(never)]
    fn make(&self, deg: f64) -> (f64, f64) {
        let (s, c) = deg.to_radians().sin_cos();
        self.0[1].store(c.to_bits(), Relaxed);
        self.0[0].store(s.to_bits(), Relaxed);
        (s, c)
    }
}

/// Makes every entry of `t` (its first counter `first`) not made yet.
#[cfg(test)]
fn make_entries(t: &TrigTable, first: i64, deg: impl Fn(i64) -> f64) {
    for (n, e) in (first..).zip(t.iter()) {
        e.made(|| deg(n));
    }
}

/// What a table depends on: the motor (shoulder or elbow), the home angle
/// and the step (as bits), and the counter range.
type TableKey = (u8, u64, u64, i64, i64);
const TABLE_SHOULDER: u8 = 0;
const TABLE_ELBOW: u8 = 1;
/// The turns of a few steps (the fast path's rotations): the home angle 0.
const TABLE_SHOULDER_TURN: u8 = 2;
const TABLE_ELBOW_TURN: u8 = 3;

/// Most steps of one motor a turn table holds either way: a line's
/// increment seldom turns the shoulder or elbow more; the fast path reads
/// the angle's own table beyond it.
const MAX_TURN_STEPS: i64 = 64;
// A turn table is one chunk.
const _: () = assert!((2 * MAX_TURN_STEPS as usize) < CHUNK);

/// The planar arm of a profile.
#[derive(Debug, Clone)]
pub struct Planar {
    l2: f64,
    l3: f64,
    /// The tool point from the wrist: ahead in the arm's plane, and down
    /// (a hand a linkage holds; zero for the RM-101).
    off_x: f64,
    off_down: f64,
    /// Degrees per step of the waist, shoulder, elbow and wrist motors,
    /// signed by each motor's direction (the elbow's with the RM-101's
    /// convention that a positive count lowers theta3).
    step_waist: f64,
    step_shoulder: f64,
    pub(crate) step_elbow: f64,
    step_wrist: f64,
    /// The wrist motors' directions (differential: both; level-roll: the first).
    dir_a: i64,
    dir_b: i64,
    elbow_ref: ElbowReference,
    wrist: WristDrive,
    /// The hand's pitch where the linkage keeps it.
    hand_pitch: f64,
    grip_motor: usize,
    home_waist: f64,
    home_shoulder: f64,
    home_elbow: f64,
    lim_waist: Range,
    lim_shoulder: Range,
    lim_elbow: Range,
    lim_wrist: Range,
    lim_pitch: Range,
    lim_roll: Range,
    tracking: WristTracking,
    pub(crate) min_elbow: f64,
    pub(crate) min_forearm: f64,
    pub(crate) line_tolerance: f64,
    joints: Vec<JointInfo>,
    /// sin and cos of every shoulder angle within the limits, by counter,
    /// each made when first asked for: the planner's hottest trig call
    /// becomes a lookup with the same bits.
    shoulder_trig: SharedTable,
    shoulder_first: i64,
    /// sin and cos of every elbow motor angle within the limits, by
    /// counter (the first counter, the table), for the straight-line
    /// planner's fast path: made when the arm plans its first line, so a
    /// process that plans none does not pay for it. Empty where too big.
    elbow_trig: std::sync::OnceLock<(i64, SharedTable)>,
    /// sin and cos of a turn by k shoulder steps and by k elbow counts
    /// (-k elbow steps of angle), |k| at most the first counter's size
    /// each: the fast path turns the last increment's sines by them
    /// instead of reading the angle's tables at every increment. Made on
    /// first use, each entry when first asked for.
    turn_trig: std::sync::OnceLock<(i64, SharedTable, i64, SharedTable)>,
}

/// sin and cos of the shoulder angle at every counter in `first..=last`,
/// shared with every arm of the same profile.
fn shoulder_table(arm: &Planar, first: i64, last: i64) -> SharedTable {
    let key = (
        TABLE_SHOULDER,
        arm.home_shoulder.to_bits(),
        arm.step_shoulder.to_bits(),
        first,
        last,
    );
    trig_table(key, first, last)
}

/// The trig table of an angle by counter, for `n` in `first..=last`, from
/// the shared tables or made (its entries not yet) and kept.
fn trig_table(key: TableKey, first: i64, last: i64) -> SharedTable {
    // A poisoned lock only means another thread panicked mid-insert: the
    // entries are whole either way.
    let mut kept = TRIG_TABLES
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    if let Some((_, t)) = kept.iter().find(|(k, _)| *k == key) {
        return t.clone();
    }
    let len = usize::try_from(last - first + 1).unwrap_or(0);
    let table = std::sync::Arc::new(TrigTable::new(len));
    if kept.len() == TRIG_TABLES_KEPT {
        kept.remove(0);
    }
    kept.push((key, table.clone()));
    table
}

fn info(name: &'static str, r: Range, doc: &'static str, hand: bool) -> JointInfo {
    JointInfo {
        name,
        min: r.0,
        max: r.1,
        doc,
        hand,
    }
}

impl Planar {
    pub fn new(profile: &Profile) -> Planar {
        let (h, s) = (profile.home.shoulder_deg, profile.steps.shoulder_deg);
        let lim = &profile.limits;
        let r = lim.shoulder_deg;
        // Counters whose shoulder angle lies within the limits, either direction.
        let (a, b) = ((r.0 - h) / s, (r.1 - h) / s);
        let first = a.min(b).floor() as i64 - 1;
        let last = a.max(b).ceil() as i64 + 1;
        let wrist = profile.kinematics.wrist;
        let mut joints = vec![
            info(
                "waist",
                lim.waist_deg,
                "waist angle, positive to the right",
                false,
            ),
            info(
                "shoulder",
                lim.shoulder_deg,
                "theta2: upper arm above horizontal",
                false,
            ),
            info(
                "elbow",
                lim.elbow_deg,
                match profile.kinematics.elbow {
                    ElbowReference::Relative => "theta3: forearm below the upper arm's extension",
                    ElbowReference::Horizontal => {
                        "forearm below the horizontal (the parallel linkage keeps it)"
                    }
                },
                false,
            ),
        ];
        if wrist == WristDrive::Differential {
            joints.push(info(
                "pitch",
                lim.pitch_deg,
                "the hand's angle to the horizontal, positive up (0: level)",
                true,
            ));
        }
        if wrist != WristDrive::Level {
            joints.push(info(
                "roll",
                lim.roll_deg,
                "the hand turned about its own axis, positive turns its top to the right",
                true,
            ));
        }
        let dir = |i: usize| profile.direction.get(i).copied().unwrap_or(1) as i64;
        let wrist_motors = match wrist {
            WristDrive::Differential => 2,
            WristDrive::LevelRoll => 1,
            WristDrive::Level => 0,
        };
        let mut arm = Planar {
            l2: profile.links.upper_arm_mm,
            l3: profile.links.forearm_mm,
            off_x: profile.links.hand_offset_mm,
            off_down: profile.links.hand_drop_mm,
            step_waist: dir(0) as f64 * profile.steps.waist_deg,
            step_shoulder: dir(1) as f64 * s,
            step_elbow: dir(2) as f64 * profile.steps.elbow_deg,
            step_wrist: profile.steps.wrist_deg,
            dir_a: dir(3),
            dir_b: dir(4),
            elbow_ref: profile.kinematics.elbow,
            wrist,
            hand_pitch: profile.kinematics.hand_pitch_deg,
            grip_motor: 3 + wrist_motors,
            home_waist: profile.home.waist_deg,
            home_shoulder: h,
            home_elbow: profile.home.elbow_deg,
            lim_waist: lim.waist_deg,
            lim_shoulder: lim.shoulder_deg,
            lim_elbow: lim.elbow_deg,
            lim_wrist: lim.wrist_deg,
            lim_pitch: lim.pitch_deg,
            lim_roll: lim.roll_deg,
            tracking: profile.straight.wrist,
            min_elbow: profile.straight.min_elbow_deg,
            min_forearm: profile.straight.min_forearm_deg,
            line_tolerance: profile.straight.line_tolerance_mm,
            joints,
            shoulder_trig: std::sync::Arc::new(TrigTable::new(0)),
            shoulder_first: first,
            elbow_trig: std::sync::OnceLock::new(),
            turn_trig: std::sync::OnceLock::new(),
        };
        if last - first < MAX_TRIG_TABLE {
            arm.shoulder_trig = shoulder_table(&arm, first, last);
        }
        arm
    }

    /// The shoulder's table: its first counter and its entries (empty
    /// where the range was too big to keep).
    pub(crate) fn shoulder_table(&self) -> (i64, &TrigTable) {
        (self.shoulder_first, &self.shoulder_trig)
    }

    /// The elbow's table as [`Planar::shoulder_table`]'s, made on first use.
    pub(crate) fn elbow_table(&self) -> (i64, &TrigTable) {
        let (first, table) = self.elbow_trig.get_or_init(|| {
            let (h, s) = (self.home_elbow, self.step_elbow);
            let r = self.lim_elbow;
            // Counters whose elbow angle, h - n s, lies within the limits.
            let (a, b) = ((h - r.0) / s, (h - r.1) / s);
            let first = a.min(b).floor() as i64 - 1;
            let last = a.max(b).ceil() as i64 + 1;
            if last - first >= MAX_TRIG_TABLE {
                return (first, std::sync::Arc::new(TrigTable::new(0)));
            }
            let key = (TABLE_ELBOW, h.to_bits(), s.to_bits(), first, last);
            (first, trig_table(key, first, last))
        });
        (*first, table)
    }

    /// The turn tables ([`Planar::turn_trig`]): the shoulder's (`-ks..=ks`
    /// steps) and the elbow's (`-ke..=ke` counts), each turn at most a
    /// radian (so the bound of `line`'s fast path holds), as `(-ks, table,
    /// -ke, table)`; the entry for k shoulder steps is sin and cos of k
    /// `step_shoulder` degrees, for k elbow counts of -k `step_elbow`.
    pub(crate) fn turn_tables(&self) -> (i64, &[TrigEntry], i64, &[TrigEntry]) {
        let (fs, s, fe, e) = self.turn_trig.get_or_init(|| {
            // At most a radian either way: 57 degrees.
            let most = |step: f64| ((57.0 / step.abs()).floor() as i64).clamp(0, MAX_TURN_STEPS);
            let (ks, ke) = (most(self.step_shoulder), most(self.step_elbow));
            let key = |kind: u8, step: f64, k: i64| (kind, 0, step.to_bits(), -k, k);
            (
                -ks,
                trig_table(key(TABLE_SHOULDER_TURN, self.step_shoulder, ks), -ks, ks),
                -ke,
                trig_table(key(TABLE_ELBOW_TURN, self.step_elbow, ke), -ke, ke),
            )
        });
        (*fs, s.whole(), *fe, e.whole())
    }

    /// The wrist's line for the tool's: the paper's method plans the
    /// wrist, so the tool's line moves by the hand's fixed offset (none on
    /// the RM-101).
    pub fn wrist_line(&self, spec: LineSpec) -> LineSpec {
        let mut spec = spec;
        if self.off_x != 0.0 || self.off_down != 0.0 {
            let (held, moving) = match spec.axis {
                super::line::Axis::Horizontal => (self.off_down, -self.off_x),
                super::line::Axis::Vertical => (-self.off_x, self.off_down),
            };
            spec.at += held;
            if let super::line::Extent::To(t) = &mut spec.extent {
                *t += moving;
            }
        }
        spec
    }

    /// sin and cos of the shoulder angle at counter `n`.
    #[inline]
    pub fn shoulder_sin_cos(&self, n: i64) -> (f64, f64) {
        let i = n.wrapping_sub(self.shoulder_first);
        match usize::try_from(i)
            .ok()
            .and_then(|i| self.shoulder_trig.get(i))
        {
            Some(e) => e.made(|| self.shoulder_deg(n)),
            None => self.shoulder_deg(n).to_radians().sin_cos(),
        }
    }

    /// Makes every entry of both tables (the tests compare them whole).
    #[cfg(test)]
    pub(crate) fn make_tables_whole(&self) {
        let (first, t) = self.elbow_table();
        make_entries(t, first, |n| self.elbow_deg(n));
        let (first, t) = self.shoulder_table();
        make_entries(t, first, |n| self.shoulder_deg(n));
    }

    pub fn l2(&self) -> f64 {
        self.l2
    }
    pub fn l3(&self) -> f64 {
        self.l3
    }

    /// The waist, shoulder and elbow angles from their counters.
    #[inline]
    pub fn waist_deg(&self, n: i64) -> f64 {
        self.home_waist + n as f64 * self.step_waist
    }
    #[inline]
    pub fn shoulder_deg(&self, n: i64) -> f64 {
        self.home_shoulder + n as f64 * self.step_shoulder
    }
    /// The elbow motor's angle: theta3 (RM-101), or the forearm below the
    /// horizontal (a parallel linkage).
    #[inline]
    pub fn elbow_deg(&self, n: i64) -> f64 {
        // A positive M3 count lowers it (docs/method.md §1.3).
        self.home_elbow - n as f64 * self.step_elbow
    }

    /// theta3, the forearm below the upper arm's extension, from the
    /// shoulder angle and the elbow motor's angle.
    #[inline]
    pub fn theta3(&self, shoulder: f64, elbow: f64) -> f64 {
        match self.elbow_ref {
            ElbowReference::Relative => elbow,
            ElbowReference::Horizontal => shoulder + elbow,
        }
    }

    /// The elbow motor's angle that gives theta3 at a shoulder angle.
    #[inline]
    pub fn elbow_for(&self, shoulder: f64, theta3: f64) -> f64 {
        match self.elbow_ref {
            ElbowReference::Relative => theta3,
            ElbowReference::Horizontal => theta3 - shoulder,
        }
    }

    /// The forearm's angle above the horizontal at counters.
    #[inline]
    fn forearm_at(&self, shoulder: i64, elbow: i64) -> f64 {
        let t2 = self.shoulder_deg(shoulder);
        t2 - self.theta3(t2, self.elbow_deg(elbow))
    }

    /// Wrist X, Z (3.1)-(3.2) for theta2 and theta3 in degrees.
    #[inline]
    pub fn forward(&self, shoulder: f64, elbow: f64) -> (f64, f64) {
        let (s2, c2) = crate::kinematics::sin_cos(shoulder.to_radians());
        let (sf, cf) = crate::kinematics::sin_cos((shoulder - elbow).to_radians());
        (self.l2 * c2 + self.l3 * cf, self.l2 * s2 + self.l3 * sf)
    }

    /// [`Planar::forward`] at shoulder counter `n` (`shoulder` its angle):
    /// the shoulder's sine and cosine from the table, the same bits.
    #[inline]
    fn forward_at(&self, n: i64, shoulder: f64, elbow: f64) -> (f64, f64) {
        let (s2, c2) = self.shoulder_sin_cos(n);
        let (sf, cf) = crate::kinematics::sin_cos((shoulder - elbow).to_radians());
        (self.l2 * c2 + self.l3 * cf, self.l2 * s2 + self.l3 * sf)
    }

    /// What [`Kinematics::travel`] reads of a pose, as [`Kinematics::pose`]
    /// computes it, without the wrist's place (no trigonometry): the
    /// shoulder, theta3, the pitch, the roll and the bearing.
    #[inline]
    fn travel_angles(&self, c: &Steps) -> (f64, f64, f64, f64, f64) {
        let shoulder = self.shoulder_deg(c[SHOULDER]);
        let theta3 = self.theta3(shoulder, self.elbow_deg(c[ELBOW]));
        let pitch = match self.wrist {
            WristDrive::Differential => {
                let wrist = self.pitch_counts(c) as f64 / 2.0 * self.step_wrist;
                shoulder - theta3 - wrist
            }
            WristDrive::Level | WristDrive::LevelRoll => self.hand_pitch,
        };
        (
            shoulder,
            theta3,
            pitch,
            self.roll_deg(c),
            self.waist_deg(c[WAIST]),
        )
    }

    /// Elbow-down inverse kinematics: joint angles (shoulder, elbow) for a wrist
    /// position relative to the shoulder axis.
    pub fn inverse(&self, x: f64, z: f64) -> Result<(f64, f64), KinError> {
        if !(x.is_finite() && z.is_finite()) {
            return Err(KinError::Invalid(format!(
                "wrist target X={x} Z={z} is not a finite number"
            )));
        }
        let (l2, l3) = (self.l2, self.l3);
        let d2 = x * x + z * z;
        let c3 = (d2 - l2 * l2 - l3 * l3) / (2.0 * l2 * l3);
        if !(-1.0..=1.0).contains(&c3) {
            return Err(KinError::OutOfReach {
                x,
                z,
                // Not `d2.sqrt()`: the square of a huge X is infinite.
                dist: x.hypot(z),
                min: (l2 - l3).abs(),
                max: l2 + l3,
            });
        }
        let e = c3.acos();
        let s = z.atan2(x) + (l3 * e.sin()).atan2(l2 + l3 * e.cos());
        Ok((s.to_degrees(), e.to_degrees()))
    }

    /// Check joint angles against the profile's limits.
    pub fn check_limits(&self, waist: f64, shoulder: f64, elbow: f64) -> Result<(), KinError> {
        for (name, value, r) in [
            ("waist", waist, self.lim_waist),
            ("shoulder", shoulder, self.lim_shoulder),
            ("elbow", elbow, self.lim_elbow),
        ] {
            limit(name, value, r)?;
        }
        Ok(())
    }

    /// Counter value nearest to an angle of the waist, shoulder or elbow.
    pub fn counter_for(&self, motor: usize, deg: f64) -> i64 {
        match motor {
            WAIST => ((deg - self.home_waist) / self.step_waist).round() as i64,
            SHOULDER => ((deg - self.home_shoulder) / self.step_shoulder).round() as i64,
            _ => (-(deg - self.home_elbow) / self.step_elbow).round() as i64,
        }
    }

    /// The wrist's pitch part (M4; M5 is its negative) that keeps the
    /// hand's pitch when the forearm angle changes from `from` to the
    /// `shoulder` and `elbow` counters.
    #[inline]
    pub fn wrist_steps(&self, from: &Steps, shoulder: i64, elbow: i64) -> i64 {
        if self.wrist != WristDrive::Differential {
            return 0;
        }
        let fa0 = self.forearm_at(from[SHOULDER], from[ELBOW]);
        self.wrist_for(from, fa0, self.forearm_at(shoulder, elbow))
    }

    /// [`Planar::wrist_steps`] of a differential wrist from the forearm's
    /// angles at `from` (`fa0`) and after (`fa`), as [`Planar::forearm_at`]
    /// gives them: the line planner's fast path has them already.
    #[inline(always)]
    pub(crate) fn wrist_for(&self, from: &Steps, fa0: f64, fa: f64) -> i64 {
        self.wrist_with(self.pitch_counts(from), fa0, fa, round_half_up)
    }

    /// [`Planar::wrist_for`] from the pitch count at `from`
    /// ([`Planar::pitch_counts`]), with `round` for INT(v + 0.5) (the fast
    /// path's own, where it knows the value is small).
    #[inline(always)]
    pub(crate) fn wrist_with(
        &self,
        pitch: i64,
        fa0: f64,
        fa: f64,
        round: impl Fn(f64) -> i64,
    ) -> i64 {
        match self.tracking {
            WristTracking::PerIncrement => round((fa - fa0) / self.step_wrist),
            WristTracking::Absolute => {
                let home_fa = self.forearm_at(0, 0);
                let target = round((fa - home_fa) / self.step_wrist);
                target - pitch / 2
            }
        }
    }

    /// The differential's pitch count, (M4 − M5) in the motors' own
    /// directions (twice the pitch part: [`Planar::wrist_steps`] halves it).
    #[inline]
    fn pitch_counts(&self, c: &Steps) -> i64 {
        self.dir_a * c[WRIST_A] - self.dir_b * c[WRIST_B]
    }

    /// The wrist's command for a pitch part `w` and a roll part `r`
    /// (differential: M4 = w + r, M5 = −w + r; level-roll: its one motor
    /// r), in the motors' directions.
    #[inline]
    pub fn wrist_command(&self, s: &mut Steps, w: i64, r: i64) {
        match self.wrist {
            WristDrive::Differential => {
                s[WRIST_A] = self.dir_a * (w + r);
                s[WRIST_B] = self.dir_b * (-w + r);
            }
            WristDrive::LevelRoll => s[WRIST_A] = self.dir_a * r,
            WristDrive::Level => {}
        }
    }

    /// Check the wrist after a step command against its limits: its pitch
    /// relative to the forearm.
    #[inline]
    pub fn check_wrist(&self, from: &Steps, d: &Steps) -> Result<(), KinError> {
        if self.wrist != WristDrive::Differential {
            return Ok(());
        }
        let pitch = self.pitch_counts(&from.apply(d)) as f64 / 2.0 * self.step_wrist;
        limit("wrist", pitch, self.lim_wrist)
    }

    /// The hand's roll count at counters (the differential's (M4 + M5)/2,
    /// or the roll motor's).
    fn roll_count(&self, c: &Steps) -> i64 {
        match self.wrist {
            WristDrive::Differential => (self.dir_a * c[WRIST_A] + self.dir_b * c[WRIST_B]) / 2,
            WristDrive::LevelRoll => self.dir_a * c[WRIST_A],
            WristDrive::Level => 0,
        }
    }

    /// The hand's roll at counters, degrees.
    fn roll_deg(&self, c: &Steps) -> f64 {
        match self.wrist {
            WristDrive::Differential => {
                (self.dir_a * c[WRIST_A] + self.dir_b * c[WRIST_B]) as f64 / 2.0 * self.step_wrist
            }
            WristDrive::LevelRoll => (self.dir_a * c[WRIST_A]) as f64 * self.step_wrist,
            WristDrive::Level => 0.0,
        }
    }

    /// The index of the pitch and roll joints, where motors set them.
    fn j_pitch(&self) -> Option<usize> {
        (self.wrist == WristDrive::Differential).then_some(J_PITCH)
    }
    fn j_roll(&self) -> Option<usize> {
        match self.wrist {
            WristDrive::Differential => Some(J_ROLL),
            WristDrive::LevelRoll => Some(J_PITCH),
            WristDrive::Level => None,
        }
    }
}

impl Planar {
    /// A target for the hand's pitch or roll on an arm whose linkage sets it.
    fn fixed_hand(&self, what: &str) -> KinError {
        KinError::Invalid(match what {
            "pitch" => format!(
                "this arm's linkage keeps the hand at a pitch of {}°: `pitch=` cannot change it",
                crate::value::fmt_num(self.hand_pitch)
            ),
            _ => "this arm's hand has no motor to roll it: `roll=` cannot change it".into(),
        })
    }
}

/// Whether a joint's value passes [`limit`].
#[inline]
fn limit_ok(value: f64, r: Range) -> bool {
    value.is_finite() && r.contains(value)
}

/// A joint's value against its limits.
fn limit(name: &'static str, value: f64, r: Range) -> Result<(), KinError> {
    if !limit_ok(value, r) {
        return Err(KinError::JointLimit {
            joint: Joint::named(name),
            value,
            min: r.0,
            max: r.1,
        });
    }
    Ok(())
}

impl Kinematics for Planar {
    fn family(&self) -> &'static str {
        "planar"
    }

    fn motor_count(&self) -> usize {
        self.grip_motor + 1
    }

    fn roles(&self) -> MotorRoles {
        let all = Motors::first(self.grip_motor + 1);
        let grip = Motors::one(self.grip_motor);
        let turn = Motors::one(WAIST);
        MotorRoles {
            turn,
            arm: all.without(grip).without(turn),
            grip,
            all,
        }
    }

    fn joints(&self) -> &[JointInfo] {
        &self.joints
    }

    fn trace_joints(&self) -> &[usize] {
        &[J_WAIST, J_SHOULDER, J_ELBOW]
    }

    fn pose(&self, c: &Steps) -> Pose {
        let waist = self.waist_deg(c[WAIST]);
        let shoulder = self.shoulder_deg(c[SHOULDER]);
        let elbow = self.elbow_deg(c[ELBOW]);
        let theta3 = self.theta3(shoulder, elbow);
        let (x, z) = self.forward_at(c[SHOULDER], shoulder, theta3);
        let (x, z) = (x + self.off_x, z - self.off_down);
        let (wrist, pitch) = match self.wrist {
            WristDrive::Differential => {
                let wrist = self.pitch_counts(c) as f64 / 2.0 * self.step_wrist;
                (Some(wrist), shoulder - theta3 - wrist)
            }
            WristDrive::Level | WristDrive::LevelRoll => (None, self.hand_pitch),
        };
        let roll = self.roll_deg(c);
        let mut joints = [0.0; super::MAX_JOINTS];
        joints[..3].copy_from_slice(&[waist, shoulder, elbow]);
        if let Some(j) = self.j_pitch() {
            joints[j] = pitch;
        }
        if let Some(j) = self.j_roll() {
            joints[j] = roll;
        }
        Pose {
            joints,
            x,
            z,
            pitch,
            roll,
            bearing: waist,
            wrist,
            grip_mm: 0.0,
        }
    }

    /// Step counts for a point-to-point move to joint targets. The wrist
    /// keeps the hand's pitch (as the tracking rule says) unless `pitch` is
    /// given, and its roll unless `roll` is.
    fn joint_move(&self, from: &Steps, t: &JointTarget) -> Result<Steps, KinError> {
        let waist = t.get(J_WAIST).unwrap_or(self.waist_deg(from[WAIST]));
        let shoulder = t
            .get(J_SHOULDER)
            .unwrap_or(self.shoulder_deg(from[SHOULDER]));
        let elbow = t.get(J_ELBOW).unwrap_or(self.elbow_deg(from[ELBOW]));
        self.check_limits(waist, shoulder, elbow)?;
        let mut to = *from;
        if t.get(J_WAIST).is_some() {
            to[WAIST] = self.counter_for(WAIST, waist);
        }
        if t.get(J_SHOULDER).is_some() {
            to[SHOULDER] = self.counter_for(SHOULDER, shoulder);
        }
        if t.get(J_ELBOW).is_some() {
            to[ELBOW] = self.counter_for(ELBOW, elbow);
        }
        let w = match self.j_pitch().and_then(|j| t.get(j)) {
            None => self.wrist_steps(from, to[SHOULDER], to[ELBOW]),
            Some(pitch) => {
                limit("pitch", pitch, self.lim_pitch)?;
                let fa = self.forearm_at(to[SHOULDER], to[ELBOW]);
                let target = ((fa - pitch) / self.step_wrist).round() as i64;
                target - self.pitch_counts(from) / 2
            }
        };
        let r = match self.j_roll().and_then(|j| t.get(j)) {
            None => 0,
            Some(roll) => {
                limit("roll", roll, self.lim_roll)?;
                (roll / self.step_wrist).round() as i64 - self.roll_count(from)
            }
        };
        let mut d = Steps::ZERO;
        for i in [WAIST, SHOULDER, ELBOW] {
            d[i] = to[i] - from[i];
        }
        self.wrist_command(&mut d, w, r);
        self.check_wrist(from, &d)?;
        Ok(d)
    }

    fn tool_move(&self, from: &Steps, t: &ToolTarget) -> Result<Steps, KinError> {
        let (shoulder, theta3) = self.inverse(t.x - self.off_x, t.z + self.off_down)?;
        let elbow = self.elbow_for(shoulder, theta3);
        let mut target = JointTarget::KEEP
            .set(J_SHOULDER, shoulder)
            .set(J_ELBOW, elbow);
        if let Some(w) = t.bearing {
            target = target.set(J_WAIST, w);
        }
        for (j, v, what) in [
            (self.j_pitch(), t.pitch, "pitch"),
            (self.j_roll(), t.roll, "roll"),
        ] {
            match (j, v) {
                (Some(j), Some(v)) => target = target.set(j, v),
                (None, Some(_)) => return Err(self.fixed_hand(what)),
                (_, None) => {}
            }
        }
        self.joint_move(from, &target)
    }

    fn turn(&self, from: &Steps, deg: f64) -> Result<Steps, KinError> {
        limit("waist", deg, self.lim_waist)?;
        let mut d = Steps::ZERO;
        d[WAIST] = self.counter_for(WAIST, deg) - from[WAIST];
        Ok(d)
    }

    fn check_tool_target(&self, t: &ToolTarget) -> Result<(), KinError> {
        let (s, theta3) = self.inverse(t.x - self.off_x, t.z + self.off_down)?;
        if let Some(w) = t.bearing {
            limit("waist", w, self.lim_waist)?;
        }
        limit("shoulder", s, self.lim_shoulder)?;
        limit("elbow", self.elbow_for(s, theta3), self.lim_elbow)?;
        match (self.j_pitch(), t.pitch) {
            (Some(_), Some(p)) => limit("pitch", p, self.lim_pitch)?,
            (None, Some(_)) => return Err(self.fixed_hand("pitch")),
            (_, None) => {}
        }
        match (self.j_roll(), t.roll) {
            (Some(_), Some(r)) => limit("roll", r, self.lim_roll)?,
            (None, Some(_)) => return Err(self.fixed_hand("roll")),
            (_, None) => {}
        }
        Ok(())
    }

    fn line<'a>(&'a self, from: &Steps, spec: LineSpec) -> Result<LinePlanner<'a>, KinError> {
        Ok(Box::new(self.line_planner(from, self.wrist_line(spec))?))
    }

    fn reach(&self) -> (f64, f64) {
        ((self.l2 - self.l3).abs(), self.l2 + self.l3)
    }

    fn side_points(&self, c: &Steps, shoulder_height: f64) -> Vec<(f64, f64)> {
        let shoulder = self.shoulder_deg(c[SHOULDER]);
        let (x, z) = self.forward(shoulder, self.theta3(shoulder, self.elbow_deg(c[ELBOW])));
        let (s2, c2) = shoulder.to_radians().sin_cos();
        let mut points = vec![
            (0.0, shoulder_height),
            (self.l2 * c2, shoulder_height + self.l2 * s2),
            (x, shoulder_height + z),
        ];
        if self.off_x != 0.0 || self.off_down != 0.0 {
            points.push((x + self.off_x, shoulder_height + z - self.off_down));
        }
        points
    }

    fn travel(&self, a: &Steps, b: &Steps, hand_r: f64) -> f64 {
        // The poses' angles, and only the start's place (`tests::
        // travel_is_from_the_poses`: the same value as from two poses).
        let (s0, e0, pitch0, roll0, bearing0) = self.travel_angles(a);
        let (s1, e1, pitch1, roll1, bearing1) = self.travel_angles(b);
        let x0 = self.forward_at(a[SHOULDER], s0, e0).0 + self.off_x;
        let d = |a: f64, b: f64| (a - b).abs().to_radians();
        let wrist = self.l2 * d(s1, s0) + self.l3 * d(s1 - e1, s0 - e0);
        wrist
            + hand_r * (d(pitch1, pitch0) + d(roll1, roll0))
            + (x0.abs() + wrist + hand_r) * d(bearing1, bearing0)
    }

    fn joint_motor(&self, j: usize) -> Option<(usize, f64)> {
        match j {
            J_WAIST => Some((WAIST, self.step_waist)),
            J_SHOULDER => Some((SHOULDER, self.step_shoulder)),
            J_ELBOW => Some((ELBOW, -self.step_elbow)),
            _ if self.wrist == WristDrive::LevelRoll && Some(j) == self.j_roll() => {
                Some((WRIST_A, self.dir_a as f64 * self.step_wrist))
            }
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Arm;

    fn arm() -> Arm {
        Arm::new(Profile::rm101())
    }

    /// The travel bound as it was computed, from two whole poses.
    fn travel_of_poses(k: &Planar, a: &Steps, b: &Steps, hand_r: f64) -> f64 {
        let (p0, p1) = (k.pose(a), k.pose(b));
        let d = |a: f64, b: f64| (a - b).abs().to_radians();
        let (s0, s1) = (p0.joints[J_SHOULDER], p1.joints[J_SHOULDER]);
        let (e0, e1) = (
            k.theta3(s0, p0.joints[J_ELBOW]),
            k.theta3(s1, p1.joints[J_ELBOW]),
        );
        let wrist = k.l2 * d(s1, s0) + k.l3 * d(s1 - e1, s0 - e0);
        wrist
            + hand_r * (d(p1.pitch, p0.pitch) + d(p1.roll, p0.roll))
            + (p0.x.abs() + wrist + hand_r) * d(p1.bearing, p0.bearing)
    }

    #[test]
    fn travel_is_from_the_poses() {
        let k = Planar::new(&Profile::rm101());
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut next = |m: i64| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x % (2 * m as u64 + 1)) as i64 - m
        };
        for _ in 0..2000 {
            let a = Steps::from_slice(&[
                next(900),
                next(400),
                next(900),
                next(2000),
                next(2000),
                next(900),
            ]);
            let d = Steps::from_slice(&[next(20), next(30), next(30), next(40), next(40), next(9)]);
            let b = a.apply(&d);
            assert_eq!(
                k.travel(&a, &b, 120.0).to_bits(),
                travel_of_poses(&k, &a, &b, 120.0).to_bits(),
                "{a:?} {b:?}"
            );
            // The pose's place with the shoulder's table: libm's bits.
            let t2 = k.shoulder_deg(a[SHOULDER]);
            let (p, q) = (
                k.pose(&a),
                k.forward(t2, k.theta3(t2, k.elbow_deg(a[ELBOW]))),
            );
            assert_eq!(
                (p.x.to_bits(), p.z.to_bits()),
                ((q.0 + k.off_x).to_bits(), (q.1 - k.off_down).to_bits())
            );
        }
    }

    #[test]
    fn home_is_forearm_level() {
        let a = arm();
        let p = a.pose(&Steps::ZERO);
        assert_eq!((p.joints[J_SHOULDER], p.joints[J_ELBOW]), (45.0, 45.0));
        assert!((p.z - 200.0 * 45f64.to_radians().sin()).abs() < 1e-9);
        assert!(p.pitch.abs() < 1e-12);
    }

    #[test]
    fn figure7_first_row() {
        let a = arm();
        let t = JointTarget::KEEP.set(J_SHOULDER, 41.0).set(J_ELBOW, 111.32);
        let d = a.joint_move(&Steps::ZERO, &t).unwrap();
        assert_eq!(d, Steps::from_slice(&[0, -100, -829, -1406, 1406, 0]));
    }

    #[test]
    fn the_wrists_differential_pitches_and_rolls_the_hand() {
        let a = arm();
        let roll = a
            .joint_move(&Steps::ZERO, &JointTarget::KEEP.set(J_ROLL, 45.0))
            .unwrap();
        assert_eq!(roll, Steps::from_slice(&[0, 0, 0, 900, 900, 0]));
        let pitch = a
            .joint_move(&Steps::ZERO, &JointTarget::KEEP.set(J_PITCH, -30.0))
            .unwrap();
        assert_eq!(pitch, Steps::from_slice(&[0, 0, 0, 600, -600, 0]));
        let both = pitch.apply(&roll);
        let p = a.pose(&both);
        assert!(
            (p.pitch + 30.0).abs() < 1e-9 && (p.roll - 45.0).abs() < 1e-9,
            "{p:?}"
        );
        // A joint move that names neither keeps them both.
        let d = a
            .joint_move(&both, &JointTarget::KEEP.set(J_SHOULDER, 60.0))
            .unwrap();
        let q = a.pose(&both.apply(&d));
        assert!(
            (q.pitch + 30.0).abs() < 0.05 && (q.roll - 45.0).abs() < 1e-9,
            "{q:?}"
        );
    }

    #[test]
    fn inverse_round_trips() {
        let a = Planar::new(&Profile::rm101());
        let (s, e) = a.inverse(250.0, -10.0).unwrap();
        let (x, z) = a.forward(s, e);
        assert!((x - 250.0).abs() < 1e-9 && (z + 10.0).abs() < 1e-9);
        assert!(matches!(
            a.inverse(400.0, 0.0),
            Err(KinError::OutOfReach { .. })
        ));
    }
}
