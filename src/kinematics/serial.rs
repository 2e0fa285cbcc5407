//! The serial family (`[kinematics] urdf = …`): any chain of turning
//! joints read from a URDF file, from its base link to the profile's
//! `tool_link`. The moving joints in chain order are the arm's joints, one
//! motor each (two joints may share two motors through a differential, as
//! the RM-101's wrist), the gripper's motor last. The first joint turns the
//! arm's vertical plane; the next two move the tool point in it; the rest
//! orient the hand.
//!
//! Inverse kinematics is numeric (damped least squares on nalgebra), and
//! straight lines are made as the paper makes them (docs/method.md §3–§4):
//! for a chain shaped like the RM-101 this is the paper's method step for
//! step (`profiles/rm101-urdf.toml` gives Figures 7 and 9's step columns).
//!
//! Frames. The base link's frame is the URDF's (x ahead, y to the robot's
//! left, z up). The arm's plane frame is the base frame turned with the
//! first joint, its origin on that joint's axis: the tool point's `x` is
//! its distance ahead of the axis in it, `z` its height above the base
//! link's origin. The tool link's axes: x along the hand toward the
//! fingertips, y toward the left finger, z up when the hand is level; the
//! hand's pitch is the x axis's angle above the horizontal, its roll the
//! turn about x, positive turning the top (z) to the right. The world of
//! the simulator has y to the robot's right (docs/worlds.md), so the
//! bearing is the first joint's angle when its axis points down (`0 0 -1`)
//! and its negative when it points up (ROS's habit).
//!
//! Why not the `k` crate (openrr/k: URDF, forward kinematics, Jacobian IK
//! on nalgebra)? Evaluated at 0.32: it depends on nalgebra 0.30 (we build
//! 0.35, so two copies), on urdf-rs with three XML parsers, and keeps the
//! chain as `Arc<Mutex<…>>` nodes whose joint positions its solver sets in
//! place, where our kinematics are shared, immutable and called from the
//! check's threads. Its solver drives the whole chain at once toward one
//! full target pose (1 mm, 0.005 rad by default), while the paper's method
//! needs joint-by-joint work: the shoulder from a differential estimate,
//! rounded to steps, then the elbow solved on the line with the shoulder
//! held, then the hand. So the solver here is our own: a damped-least-
//! squares (Levenberg–Marquardt) step on nalgebra's fixed-size matrices,
//! and one-joint Newton solves for the line.

use super::line::{Axis, END_TOLERANCE_MM, Extent, Increment, LineSpec};
use super::{
    HandFrame, Joint, JointInfo, JointTarget, Joints, KinError, Kinematics, LinePlanner,
    MAX_JOINTS, MAX_MOTORS, MotorRoles, Motors, Pose, Steps, ToolTarget, intern, round_half_up,
};
use crate::profile::urdf::{self, JointKind};
use crate::profile::{Profile, Range, WristTracking};
use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Vector3};

const _: () = assert!(urdf::MAX_CHAIN_JOINTS < MAX_MOTORS && urdf::MAX_CHAIN_JOINTS < MAX_JOINTS);

/// The first joint (turns the plane), the shoulder and the elbow (move
/// the tool point in it); the hand's joints follow.
const TURN: usize = 0;
const SHOULDER: usize = 1;
const ELBOW: usize = 2;
const FIRST_HAND: usize = 3;

/// A rigid transform: rotation, then translation (mm).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Frame {
    r: Matrix3<f64>,
    p: Vector3<f64>,
}

impl Frame {
    const IDENTITY: Frame = Frame {
        r: Matrix3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0),
        p: Vector3::new(0.0, 0.0, 0.0),
    };

    fn of_joint(j: &urdf::Joint) -> Frame {
        Frame {
            r: *urdf::rpy_rotation(j.rpy).matrix(),
            p: Vector3::from(j.xyz_mm),
        }
    }

    #[inline]
    fn then(&self, next: &Frame) -> Frame {
        Frame {
            r: self.r * next.r,
            p: self.p + self.r * next.p,
        }
    }
}

/// One moving joint: the fixed transform from the previous moving joint's
/// frame (or the base link's) to its own, fixed joints folded in, and its
/// axis in its own frame.
#[derive(Debug, Clone)]
struct Link {
    before: Frame,
    axis: Vector3<f64>,
}

/// A serial arm of a profile.
#[derive(Debug, Clone)]
pub struct Serial {
    links: Vec<Link>,
    /// From the last moving joint's frame to the tool link's.
    tool: Frame,
    joints: Vec<JointInfo>,
    trace: Vec<usize>,
    /// Degrees per count of each joint, and each motor's direction.
    step: Vec<f64>,
    dir: Vec<i64>,
    home: Vec<f64>,
    limits: Vec<Range>,
    /// The joints a differential drives: the first turns by half the
    /// motors' difference, the second by half their sum.
    diff: Option<(usize, usize)>,
    /// +1 when the first joint's axis points up in the base frame.
    up: f64,
    /// Where the first joint's axis crosses the base's horizontal plane.
    axis_x: f64,
    axis_y: f64,
    tracking: WristTracking,
    min_elbow: f64,
    min_forearm_sin: f64,
    line_tolerance: f64,
    lim_pitch: Range,
    lim_roll: Range,
    /// Per joint: the most the tool point can be from its axis (the chain's
    /// lengths from it to the tool added up), mm.
    lever: Vec<f64>,
    reach: (f64, f64),
}

/// The chain at one set of joint angles, in the arm's plane frame (the
/// first joint's angle left out): each moving joint's origin and axis,
/// the tool point and the tool's rotation.
#[derive(Debug, Clone, Copy)]
struct Fk {
    /// Degrees.
    q: Joints,
    o: [Vector3<f64>; MAX_JOINTS],
    z: [Vector3<f64>; MAX_JOINTS],
    p: Vector3<f64>,
    r: Matrix3<f64>,
}

/// A target of the numeric solver, in the plane frame.
#[derive(Debug, Clone, Copy)]
struct Goal {
    p: Option<Vector3<f64>>,
    r: Option<Matrix3<f64>>,
    /// Keep the joints within their limits on the way (a point-to-point
    /// target: so the solver finds the arm's own branch, as the closed
    /// form's elbow down, not one past a limit). The hand keeping its
    /// rotation does not: a joint that would have to pass its limit is
    /// refused, as the RM-101's wrist is.
    within: bool,
}

/// Millimetres a radian of orientation error counts as, so the solver
/// weighs a hand's turn like the tool point's travel 100 mm from it.
const RAD_MM: f64 = 100.0;
/// Converged: within 0.1 nm and 0.1 pico-radian, or as near as rounding
/// lets it come (the rounding to motor steps that follows must see the
/// exact solution).
const POS_EPS: f64 = 1e-10;
const ROT_EPS: f64 = 1e-13;
/// Iterations of the damped-least-squares solver.
const MAX_ITER: usize = 200;

impl Serial {
    /// The chain of a URDF profile. The profile's load checked it
    /// (`profile::urdf::check`): the tool link, the joints' kinds, names and
    /// count, one motor, home and range each, the differential.
    pub fn new(profile: &Profile) -> Serial {
        let robot = profile
            .urdf
            .as_deref()
            .expect("a URDF profile carries its robot"); // ok: Profile::resolve reads it for every URDF profile
        let tool = profile.kinematics.tool_link.as_deref().unwrap_or("");
        let chain = robot
            .chain(tool)
            .expect("the profile's check found the tool link's chain"); // ok: urdf::check ran at load
        let moving: Vec<&urdf::Joint> = chain.iter().copied().filter(|j| j.kind.moves()).collect();
        let limits = urdf::joint_limits(&moving, &profile.limits.joints_deg)
            .expect("the profile's check read every limit"); // ok: urdf::check ran at load
        let mut links = vec![];
        let mut pending = Frame::IDENTITY;
        for j in &chain {
            pending = pending.then(&Frame::of_joint(j));
            if j.kind.moves() {
                links.push(Link {
                    before: pending,
                    axis: Vector3::from(j.axis),
                });
                pending = Frame::IDENTITY;
            }
        }
        let n = links.len();
        let index = |name: &str| moving.iter().position(|j| j.name == name);
        let diff = profile
            .differential
            .as_ref()
            .and_then(|[a, b]| Some((index(a)?, index(b)?)));
        let joints: Vec<JointInfo> = moving
            .iter()
            .zip(&limits)
            .enumerate()
            .map(|(i, (j, r))| JointInfo {
                name: intern(&j.name),
                min: r.0,
                max: r.1,
                doc: match (i, j.kind) {
                    (TURN, _) => "the URDF chain's first joint: turns the arm's plane (`turn`)",
                    (SHOULDER | ELBOW, _) => "a URDF joint that moves the tool in the arm's plane",
                    (_, JointKind::Continuous) => "a URDF joint of the hand (continuous)",
                    _ => "a URDF joint of the hand",
                },
                hand: i >= FIRST_HAND,
            })
            .collect();
        let first = &links[TURN];
        let axis0 = first.before.r * first.axis;
        let dir = |i: usize| profile.direction.get(i).copied().unwrap_or(1) as i64;
        let st = &profile.straight;
        let mut arm = Serial {
            tool: pending,
            joints,
            trace: (0..n).collect(),
            step: profile.steps_per_deg.iter().map(|s| 1.0 / s).collect(),
            dir: (0..n).map(dir).collect(),
            home: profile.home.joints_deg.clone(),
            limits,
            diff,
            up: if axis0.z > 0.0 { 1.0 } else { -1.0 },
            axis_x: first.before.p.x,
            axis_y: first.before.p.y,
            tracking: st.wrist,
            min_elbow: st.min_elbow_deg,
            min_forearm_sin: st.min_forearm_deg.to_radians().sin(),
            line_tolerance: st.line_tolerance_mm,
            lim_pitch: profile.limits.pitch_deg,
            lim_roll: profile.limits.roll_deg,
            lever: vec![],
            reach: (0.0, 0.0),
            links,
        };
        // The distances between successive joint origins and to the tool
        // do not depend on the pose (a joint turns about its own origin).
        let mut seg: Vec<f64> = arm.links[1..].iter().map(|l| l.before.p.norm()).collect();
        seg.push(arm.tool.p.norm());
        arm.lever = (0..n).map(|i| seg[i..].iter().sum()).collect();
        // seg[i]: joint i's origin to the next one's (the last: to the tool).
        let upper = seg[SHOULDER];
        let rest: f64 = seg[ELBOW..].iter().sum();
        arm.reach = ((upper - rest).abs(), upper + rest);
        arm
    }

    fn n(&self) -> usize {
        self.links.len()
    }

    fn home_angles(&self) -> Joints {
        let mut q = [0.0; MAX_JOINTS];
        q[..self.n()].copy_from_slice(&self.home);
        q
    }

    /// Each joint's count (in its own steps) at motor counters: a motor's
    /// count in its direction, or for a differential half the difference
    /// and half the sum.
    fn counts(&self, c: &Steps) -> [f64; MAX_JOINTS] {
        let mut k = [0.0; MAX_JOINTS];
        for (j, kj) in k.iter_mut().enumerate().take(self.n()) {
            *kj = (self.dir[j] * c[j]) as f64;
        }
        if let Some((a, b)) = self.diff {
            let (ma, mb) = (self.dir[a] * c[a], self.dir[b] * c[b]);
            k[a] = (ma - mb) as f64 / 2.0;
            k[b] = (ma + mb) as f64 / 2.0;
        }
        k
    }

    /// The joints' angles at motor counters, degrees.
    fn angles(&self, c: &Steps) -> Joints {
        let k = self.counts(c);
        let mut q = [0.0; MAX_JOINTS];
        for j in 0..self.n() {
            q[j] = self.home[j] + k[j] * self.step[j];
        }
        q
    }

    /// The motor command for changes of the joints' counts.
    fn command(&self, dk: &[i64; MAX_JOINTS]) -> Steps {
        let mut s = Steps::ZERO;
        for j in 0..self.n() {
            s[j] = self.dir[j] * dk[j];
        }
        if let Some((a, b)) = self.diff {
            s[a] = self.dir[a] * (dk[a] + dk[b]);
            s[b] = self.dir[b] * (-dk[a] + dk[b]);
        }
        s
    }

    /// Forward kinematics in the plane frame (the first joint's angle left out).
    fn fk(&self, q: &Joints) -> Fk {
        let mut t = Frame::IDENTITY;
        let mut o = [Vector3::zeros(); MAX_JOINTS];
        let mut z = [Vector3::zeros(); MAX_JOINTS];
        let shift = Vector3::new(self.axis_x, self.axis_y, 0.0);
        for (i, l) in self.links.iter().enumerate() {
            t = t.then(&l.before);
            o[i] = t.p - shift;
            z[i] = t.r * l.axis;
            if i != TURN {
                let rot = Rotation3::from_axis_angle(
                    &nalgebra::Unit::new_unchecked(l.axis),
                    q[i].to_radians(),
                );
                t.r *= rot.matrix();
            }
        }
        let end = t.then(&self.tool);
        Fk {
            q: *q,
            o,
            z,
            p: end.p - shift,
            r: end.r,
        }
    }

    /// The joints' angles and the chain at motor counters.
    fn at(&self, c: &Steps) -> Fk {
        self.fk(&self.angles(c))
    }

    /// The first joint's angle for a bearing, and back.
    fn turn_for(&self, bearing: f64) -> f64 {
        -self.up * bearing
    }
    fn bearing_of(&self, q0: f64) -> f64 {
        -self.up * q0
    }

    /// The tool's pitch and roll (degrees) and its yaw in the plane (radians).
    fn attitude(r: &Matrix3<f64>) -> (f64, f64, f64) {
        let pitch = r[(2, 0)].clamp(-1.0, 1.0).asin().to_degrees();
        let roll = r[(2, 1)].atan2(r[(2, 2)]).to_degrees() + 0.0;
        (pitch, roll, r[(1, 0)].atan2(r[(0, 0)]))
    }

    /// The tool's rotation in the plane frame for a pitch and roll
    /// (degrees) and a yaw (radians): Rz(yaw)·Ry(−pitch)·Rx(roll).
    fn rotation(pitch: f64, roll: f64, yaw: f64) -> Matrix3<f64> {
        let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), yaw);
        let ry = Rotation3::from_axis_angle(&Vector3::y_axis(), -pitch.to_radians());
        let rx = Rotation3::from_axis_angle(&Vector3::x_axis(), roll.to_radians());
        *(rz * ry * rx).matrix()
    }

    /// The position and rotation columns of joint `k`'s turning.
    #[inline]
    fn column(f: &Fk, k: usize) -> (Vector3<f64>, Vector3<f64>) {
        (f.z[k].cross(&(f.p - f.o[k])), f.z[k])
    }

    /// Move the `free` joints of `q` toward a goal by damped least squares
    /// (Levenberg–Marquardt); returns the chain where it ends and the
    /// remaining position and orientation errors (mm, rad).
    fn solve(&self, q: &Joints, free: &[usize], goal: &Goal) -> (Fk, f64, f64) {
        let err = |f: &Fk| -> (SVector<f64, 6>, f64, f64) {
            let mut e = SVector::<f64, 6>::zeros();
            let (mut ep, mut er) = (0.0, 0.0);
            if let Some(p) = goal.p {
                let d = p - f.p;
                e.fixed_rows_mut::<3>(0).copy_from(&d);
                ep = d.norm();
            }
            if let Some(r) = goal.r {
                let w = rotation_vector(&(r * f.r.transpose()));
                e.fixed_rows_mut::<3>(3).copy_from(&(w * RAD_MM));
                er = w.norm();
            }
            (e, ep, er)
        };
        let mut f = self.fk(q);
        let (mut e, mut ep, mut er) = err(&f);
        let mut lambda = 1e-2;
        for _ in 0..MAX_ITER {
            if ep <= POS_EPS && er <= ROT_EPS {
                break;
            }
            let cols: Vec<SVector<f64, 6>> = free
                .iter()
                .map(|&k| {
                    let (cp, cr) = Self::column(&f, k);
                    let mut c = SVector::<f64, 6>::zeros();
                    if goal.p.is_some() {
                        c.fixed_rows_mut::<3>(0).copy_from(&cp);
                    }
                    if goal.r.is_some() {
                        c.fixed_rows_mut::<3>(3).copy_from(&(cr * RAD_MM));
                    }
                    c
                })
                .collect();
            let mut jjt = SMatrix::<f64, 6, 6>::zeros();
            for c in &cols {
                jjt += c * c.transpose();
            }
            let mut improved = false;
            for _ in 0..12 {
                let m = jjt + SMatrix::<f64, 6, 6>::identity() * (lambda * lambda);
                let Some(ch) = m.cholesky() else {
                    lambda *= 10.0;
                    continue;
                };
                let y = ch.solve(&e);
                let mut q2 = f.q;
                for (c, &k) in cols.iter().zip(free) {
                    q2[k] += c.dot(&y).to_degrees();
                    if goal.within {
                        q2[k] = q2[k].clamp(self.limits[k].0, self.limits[k].1);
                    }
                }
                let f2 = self.fk(&q2);
                let (e2, ep2, er2) = err(&f2);
                if e2.norm() < e.norm() {
                    (f, e, ep, er) = (f2, e2, ep2, er2);
                    lambda = (lambda / 4.0).max(1e-9);
                    improved = true;
                    break;
                }
                lambda *= 5.0;
            }
            if !improved {
                break;
            }
        }
        (f, ep, er)
    }

    /// The hand's joints a move does not name: they keep the tool's rotation.
    fn hand_free(&self, named: &JointTarget) -> Vec<usize> {
        (FIRST_HAND..self.n())
            .filter(|j| named.get(*j).is_none())
            .collect()
    }

    fn limit(&self, j: usize, v: f64) -> Result<(), KinError> {
        let r = self.limits[j];
        if !v.is_finite() || !r.contains(v) {
            return Err(KinError::JointLimit {
                joint: Joint::named(self.joints[j].name),
                value: v,
                min: r.0,
                max: r.1,
            });
        }
        Ok(())
    }

    /// Every joint at counters within its limits, in chain order.
    fn check_all(&self, q: &Joints) -> Result<(), KinError> {
        (0..self.n()).try_for_each(|j| self.limit(j, q[j]))
    }

    /// The steps of a point-to-point move: the joints `named` go to their
    /// targets (rounded to the nearest count); the hand's joints it does
    /// not name turn so the tool keeps the rotation `keep` (its rotation at
    /// `from` when `None`), each one's change rounded to whole counts,
    /// half up, as the paper's wrist (docs/method.md §1.4).
    fn settle(
        &self,
        from: &Steps,
        named: &JointTarget,
        keep: Option<Matrix3<f64>>,
    ) -> Result<Steps, KinError> {
        for (j, v) in named.named() {
            if j < self.n() {
                self.limit(j, v)?;
            }
        }
        let k = self.counts(from);
        let start = self.at(from);
        let mut dk = [0i64; MAX_JOINTS];
        for (j, v) in named.named().filter(|(j, _)| *j < self.n()) {
            let target = (v - self.home[j]) / self.step[j];
            dk[j] = if k[j].fract() == 0.0 {
                target.round() as i64 - k[j] as i64
            } else {
                (target - k[j]).round() as i64
            };
        }
        let free = self.hand_free(named);
        if !free.is_empty() {
            let arm = self.angles(&from.apply(&self.command(&dk)));
            let goal = Goal {
                p: None,
                r: Some(keep.unwrap_or(start.r)),
                within: false,
            };
            let (f, _, _) = self.solve(&arm, &free, &goal);
            for &j in &free {
                dk[j] = round_half_up((f.q[j] - start.q[j]) / self.step[j]);
            }
        }
        let d = self.command(&dk);
        self.check_all(&self.angles(&from.apply(&d)))?;
        Ok(d)
    }

    /// Joint angles that put the tool at a target in the plane (the first
    /// joint's angle is not touched), from `q`; the tool's rotation `r` too
    /// where given.
    fn inverse(&self, q: &Joints, x: f64, z: f64, r: Option<Matrix3<f64>>) -> Result<Fk, KinError> {
        if !(x.is_finite() && z.is_finite()) {
            return Err(KinError::Invalid(format!(
                "tool target X={x} Z={z} is not a finite number"
            )));
        }
        let here = self.fk(q);
        let goal = Goal {
            p: Some(Vector3::new(x, here.p.y, z)),
            r,
            within: true,
        };
        let free: Vec<usize> = (SHOULDER..self.n()).collect();
        let (mut f, ep, mut er) = self.solve(q, &free, &goal);
        if ep > 1e-6 {
            // Out of reach, or reachable only past a joint's limit (or on a
            // way the limits' walls hid): the limit-free solution says which.
            let free_goal = Goal {
                within: false,
                ..goal
            };
            let (g, ep, eg) = self.solve(q, &free, &free_goal);
            if ep > 1e-6 {
                return Err(self.out_of_reach(x, z));
            }
            self.check_all(&g.q)?;
            (f, er) = (g, eg);
        }
        if let Some(r) = r.filter(|_| er > 1e-8) {
            let (p, rl, _) = Self::attitude(&r);
            return Err(KinError::Invalid(format!(
                "this arm's hand cannot reach pitch {}° and roll {}° at X={x:.2} Z={z:.2} mm",
                crate::value::fmt_num((p * 100.0).round() / 100.0),
                crate::value::fmt_num((rl * 100.0).round() / 100.0)
            )));
        }
        Ok(f)
    }

    fn out_of_reach(&self, x: f64, z: f64) -> KinError {
        let s = self.fk(&self.home_angles()).o[SHOULDER];
        KinError::OutOfReach {
            x,
            z,
            dist: (x - s.x).hypot(z - s.z),
            min: self.reach.0,
            max: self.reach.1,
        }
    }

    /// The rotation a tool target asks for: its pitch and roll where given,
    /// the tool's own (and its yaw) where not; none for an arm without a
    /// hand's joints, which cannot keep it, unless asked for.
    fn target_rotation(
        &self,
        now: &Matrix3<f64>,
        t: &ToolTarget,
    ) -> Result<Option<Matrix3<f64>>, KinError> {
        let (p, r, yaw) = Self::attitude(now);
        let check = |what: &'static str, v: f64, lim: Range| {
            if !v.is_finite() || !lim.contains(v) {
                return Err(KinError::JointLimit {
                    joint: Joint::named(what),
                    value: v,
                    min: lim.0,
                    max: lim.1,
                });
            }
            Ok(())
        };
        if let Some(v) = t.pitch {
            check("pitch", v, self.lim_pitch)?;
        }
        if let Some(v) = t.roll {
            check("roll", v, self.lim_roll)?;
        }
        if t.pitch.is_none() && t.roll.is_none() {
            return Ok((self.n() > FIRST_HAND).then_some(*now));
        }
        Ok(Some(Self::rotation(
            t.pitch.unwrap_or(p),
            t.roll.unwrap_or(r),
            yaw,
        )))
    }
}

/// The rotation vector (axis × angle, radians) of a rotation matrix, exact
/// for small angles too: from its skew part and its trace by atan2, where
/// nalgebra's `scaled_axis` takes acos of the trace, which cannot tell
/// angles below about 1e-8 rad from 0 (and the solver must converge past
/// them).
fn rotation_vector(m: &Matrix3<f64>) -> Vector3<f64> {
    let v = Vector3::new(
        m[(2, 1)] - m[(1, 2)],
        m[(0, 2)] - m[(2, 0)],
        m[(1, 0)] - m[(0, 1)],
    ) / 2.0;
    let (s, c) = (v.norm(), (m.trace() - 1.0) / 2.0);
    if c < 0.0 {
        // More than a quarter turn: the trace is precise there.
        return Rotation3::from_matrix_unchecked(*m).scaled_axis();
    }
    if s == 0.0 {
        return Vector3::zeros();
    }
    v * (s.atan2(c) / s)
}

/// The effective levers of the shoulder and the elbow: for each, the
/// vector in the plane from its axis to the tool point as its turning
/// moves it (the hand held at its rotation), from the columns of the
/// constrained Jacobian (a column is axis × lever, so lever = column ×
/// axis). For the RM-101 they are the wrist from the shoulder axis and the
/// forearm.
#[derive(Debug, Clone, Copy)]
struct Levers {
    /// d(tool point)/d(angle) of the shoulder and the elbow, mm per radian.
    col_s: Vector3<f64>,
    col_e: Vector3<f64>,
    /// The elbow's lever (the forearm) and the upper arm (shoulder's lever
    /// less the elbow's), in the plane.
    forearm: Vector3<f64>,
    upper: Vector3<f64>,
}

impl Serial {
    /// The tool point's motion per radian of the shoulder and the elbow,
    /// the hand's free joints turning to keep its rotation.
    fn levers(&self, f: &Fk) -> Levers {
        let hand: Vec<usize> = (FIRST_HAND..self.n()).collect();
        let held = |k: usize| -> Vector3<f64> {
            let (cp, cr) = Self::column(f, k);
            if hand.is_empty() {
                return cp;
            }
            // dh = −(J_ω,hand)⁺ · axis_k: what the hand turns to cancel it.
            let mut jjt = Matrix3::zeros();
            for &h in &hand {
                jjt += f.z[h] * f.z[h].transpose();
            }
            let m = jjt + Matrix3::identity() * 1e-12;
            let Some(ch) = m.cholesky() else { return cp };
            let y = ch.solve(&(-cr));
            let mut out = cp;
            for &h in &hand {
                let (hp, _) = Self::column(f, h);
                out += hp * f.z[h].dot(&y);
            }
            out
        };
        let (col_s, col_e) = (held(SHOULDER), held(ELBOW));
        let forearm = col_e.cross(&f.z[ELBOW]);
        let upper = col_s.cross(&f.z[SHOULDER]) - forearm;
        Levers {
            col_s,
            col_e,
            forearm,
            upper,
        }
    }
}

impl Levers {
    /// The forearm's angle above the horizontal, degrees (the RM-101's phi).
    fn forearm_deg(&self) -> f64 {
        self.forearm.z.atan2(self.forearm.x).to_degrees()
    }

    /// How far the forearm bends down from the upper arm's line, degrees
    /// (the RM-101's theta3), in −180…180.
    fn bend_deg(&self) -> f64 {
        let b = self.upper.z.atan2(self.upper.x) - self.forearm.z.atan2(self.forearm.x);
        let b = b.to_degrees();
        if b > 180.0 {
            b - 360.0
        } else if b <= -180.0 {
            b + 360.0
        } else {
            b
        }
    }
}

/// Streams the increments of a line from a start pose (docs/method.md §3.3,
/// for any chain): the shoulder's change from the differential estimate,
/// rounded half up; the elbow solved on the line with the shoulder there,
/// rounded; the hand keeping its rotation, each joint rounded.
pub struct SerialLine<'a> {
    arm: &'a Serial,
    spec: LineSpec,
    c: Steps,
    at: Fk,
    /// The tool's rotation at the start (absolute wrist tracking keeps it)
    /// and its sideways offset in the plane (the line keeps it).
    start_r: Matrix3<f64>,
    start_y: f64,
    done: u64,
    budget: u64,
    finished: bool,
}

impl Serial {
    pub fn line_planner(&self, from: &Steps, spec: LineSpec) -> Result<SerialLine<'_>, KinError> {
        let at = self.at(from);
        let budget = spec.budget_from(at.p.x, at.p.z, self.line_tolerance)?;
        Ok(SerialLine {
            arm: self,
            spec,
            c: *from,
            start_r: at.r,
            start_y: at.p.y,
            at,
            done: 0,
            budget,
            finished: false,
        })
    }
}

/// The coordinate a line moves along, at a pose.
fn moving(spec: &LineSpec, f: &Fk) -> f64 {
    match spec.axis {
        Axis::Horizontal => f.p.x,
        Axis::Vertical => f.p.z,
    }
}

/// The coordinate a line holds, at a pose.
fn held(spec: &LineSpec, v: &Vector3<f64>) -> f64 {
    match spec.axis {
        Axis::Horizontal => v.z,
        Axis::Vertical => v.x,
    }
}

impl SerialLine<'_> {
    /// Plan one increment of nominal size `d`: the increment, the chain
    /// after it, and whether the shoulder or the elbow moved.
    fn increment(&self, d: f64) -> Result<(Increment, Fk, bool), KinError> {
        let arm = self.arm;
        let f = &self.at;
        let lv = arm.levers(f);
        let bend = lv.bend_deg();
        if bend.abs() < arm.min_elbow {
            return Err(KinError::ArmStraight {
                elbow: bend,
                min: arm.min_elbow,
                forearm: lv.forearm_deg(),
            });
        }
        // The elbow must be able to move the held coordinate: the forearm
        // away from its dead angle (docs/method.md §3.4).
        let norm_e = lv.col_e.x.hypot(lv.col_e.z);
        if held(&self.spec, &lv.col_e).abs() < arm.min_forearm_sin * norm_e {
            let (what, dir) = match self.spec.axis {
                Axis::Horizontal => ("nearly vertical", "horizontally"),
                Axis::Vertical => ("level", "vertically"),
            };
            return Err(KinError::Forearm {
                what,
                dir,
                forearm: lv.forearm_deg(),
            });
        }
        // (3.8) / (3.13) for any chain: the shoulder's change that moves the
        // tool point by d along the line with the held coordinate kept, from
        // the 2×2 Jacobian of (X, Z) in the shoulder and the elbow.
        let (xs, zs, xe, ze) = (lv.col_s.x, lv.col_s.z, lv.col_e.x, lv.col_e.z);
        let det = xs * ze - xe * zs;
        let dq = match self.spec.axis {
            Axis::Horizontal => ze * d / det,
            Axis::Vertical => -xe * d / det,
        };
        // (3.9): whole steps, INT(v + 0.5).
        let ks = round_half_up(dq.to_degrees() / arm.step[SHOULDER]);
        let mut dk = [0i64; MAX_JOINTS];
        dk[SHOULDER] = ks;
        let c1 = self.c.apply(&arm.command(&dk));
        // (3.6)–(3.7) / (3.11)–(3.12): the elbow on the line, the shoulder
        // where it now is, found from the elbow's present angle (its branch).
        let target = self.elbow_on_line(&arm.angles(&c1))?;
        let ke = round_half_up((target - f.q[ELBOW]) / arm.step[ELBOW]);
        dk[ELBOW] = ke;
        let c2 = self.c.apply(&arm.command(&dk));
        // The hand keeps the tool's rotation: the last increment's (the
        // paper's rule) or the line's start (`straight.wrist = "absolute"`).
        let keep = match arm.tracking {
            WristTracking::PerIncrement => f.r,
            WristTracking::Absolute => self.start_r,
        };
        let hand: Vec<usize> = (FIRST_HAND..arm.n()).collect();
        if !hand.is_empty() {
            let goal = Goal {
                p: None,
                r: Some(keep),
                within: false,
            };
            let (h, _, _) = arm.solve(&arm.angles(&c2), &hand, &goal);
            for &j in &hand {
                dk[j] = round_half_up((h.q[j] - f.q[j]) / arm.step[j]);
            }
        }
        let s = arm.command(&dk);
        let counters = self.c.apply(&s);
        let next = arm.at(&counters);
        let after = arm.levers(&next);
        let bend = after.bend_deg();
        if bend.abs() < arm.min_elbow {
            return Err(KinError::ArmStraight {
                elbow: bend,
                min: arm.min_elbow,
                forearm: after.forearm_deg(),
            });
        }
        // A line never turns the first joint.
        for j in SHOULDER..arm.n() {
            arm.limit(j, next.q[j])?;
        }
        // The paper's check: the tool point within the tolerance of its line.
        let off = (held(&self.spec, &next.p) - self.spec.at)
            .abs()
            .max((next.p.y - self.start_y).abs());
        if off > arm.line_tolerance {
            return Err(KinError::Invalid(format!(
                "the tool would leave its line by {off:.2} mm (tolerance {} mm) at X={:.2} Z={:.2} mm: the hand's steps are too coarse here",
                arm.line_tolerance, next.p.x, next.p.z
            )));
        }
        Ok((Increment { steps: s, counters }, next, ks != 0 || ke != 0))
    }

    /// The elbow angle (degrees) that puts the tool point on the line with
    /// the other joints at `q` (the hand turning to keep the tool's
    /// rotation): Newton's method from the elbow's present angle, on its
    /// branch; no root there is the edge of reach.
    fn elbow_on_line(&self, q: &Joints) -> Result<f64, KinError> {
        let arm = self.arm;
        let hand: Vec<usize> = (FIRST_HAND..arm.n()).collect();
        let keep = self.at.r;
        let mut q = *q;
        q[ELBOW] = self.at.q[ELBOW];
        let mut slope0 = None;
        let mut last = f64::INFINITY;
        let unreachable = || {
            let (x, z) = match self.spec.axis {
                Axis::Horizontal => (self.at.p.x, self.spec.at),
                Axis::Vertical => (self.spec.at, self.at.p.z),
            };
            arm.out_of_reach(x, z)
        };
        for _ in 0..60 {
            let f = if hand.is_empty() {
                arm.fk(&q)
            } else {
                let goal = Goal {
                    p: None,
                    r: Some(keep),
                    within: false,
                };
                arm.solve(&q, &hand, &goal).0
            };
            q = f.q;
            let g = held(&self.spec, &f.p) - self.spec.at;
            let slope = held(&self.spec, &arm.levers(&f).col_e);
            // The held coordinate's extreme lies between: no root on this branch.
            if slope0.is_some_and(|s0: f64| s0.signum() != slope.signum()) || slope == 0.0 {
                return Err(unreachable());
            }
            slope0.get_or_insert(slope);
            let step = (-g / slope).to_degrees().clamp(-10.0, 10.0);
            q[ELBOW] += step;
            // Converged, or as near as the hand's own solution lets it come.
            if step.abs() < 1e-11 || g.abs() < 1e-10 {
                return Ok(q[ELBOW]);
            }
            last = g;
        }
        if last.abs() < 1e-7 {
            return Ok(q[ELBOW]);
        }
        Err(unreachable())
    }
}

impl super::LinePlan for SerialLine<'_> {
    fn counters(&self) -> Steps {
        self.c
    }
}

impl Iterator for SerialLine<'_> {
    type Item = Result<Increment, KinError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.finished || self.done >= self.budget {
            return None;
        }
        let mut d = match self.spec.extent {
            Extent::Count(_) | Extent::Edge => self.spec.d,
            Extent::To(t) => {
                let rem = t - moving(&self.spec, &self.at);
                if rem.abs() <= END_TOLERANCE_MM || rem.signum() != self.spec.d.signum() {
                    self.finished = true;
                    return None;
                }
                rem.signum() * rem.abs().min(self.spec.d.abs())
            }
        };
        // A `To` line never ends past its end: an increment that would overshoot
        // by more than the tolerance is shortened by the overshoot and planned again.
        let mut tries = 0;
        let planned = loop {
            match self.increment(d) {
                Ok((inc, at, moved)) => {
                    let over = match self.spec.extent {
                        Extent::To(t) => (moving(&self.spec, &at) - t) * self.spec.d.signum(),
                        Extent::Count(_) | Extent::Edge => 0.0,
                    };
                    if over <= END_TOLERANCE_MM {
                        break Ok((inc, at, moved));
                    }
                    tries += 1;
                    let shorter = d - over * d.signum();
                    if tries > 4 || shorter * d <= 0.0 {
                        self.finished = true;
                        return None;
                    }
                    d = shorter;
                }
                Err(e) => break Err(e),
            }
        };
        match planned {
            Ok((inc, at, moved)) => {
                if !moved {
                    self.finished = true;
                    // In a `To` line a tiny last remainder just ends the line.
                    return match self.spec.extent {
                        Extent::To(_) if d.abs() < self.spec.d.abs() => None,
                        _ => Some(Err(KinError::NoProgress { d })),
                    };
                }
                self.c = inc.counters;
                self.at = at;
                self.done += 1;
                Some(Ok(inc))
            }
            Err(e) => {
                self.finished = true;
                Some(Err(e))
            }
        }
    }
}

impl Kinematics for Serial {
    fn family(&self) -> &'static str {
        "urdf"
    }

    fn motor_count(&self) -> usize {
        self.n() + 1
    }

    fn roles(&self) -> MotorRoles {
        let all = Motors::first(self.n() + 1);
        let grip = Motors::one(self.n());
        let turn = Motors::one(TURN);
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
        &self.trace
    }

    fn pose(&self, c: &Steps) -> Pose {
        let f = self.at(c);
        let (pitch, roll, _) = Self::attitude(&f.r);
        Pose {
            joints: f.q,
            x: f.p.x,
            z: f.p.z,
            pitch,
            roll,
            bearing: self.bearing_of(f.q[TURN]),
            wrist: None,
            grip_mm: 0.0,
        }
    }

    /// The named joints go to their targets; the hand's joints it does not
    /// name keep the tool's rotation (in the arm's plane).
    fn joint_move(&self, from: &Steps, t: &JointTarget) -> Result<Steps, KinError> {
        self.settle(from, t, None)
    }

    /// Damped least squares from the present pose to the tool target; the
    /// shoulder and elbow (and the hand, when a pitch or roll is given) go
    /// to the solution, rounded to the nearest count, and the hand's joints
    /// then turn to the target rotation as [`Serial::settle`] says.
    fn tool_move(&self, from: &Steps, t: &ToolTarget) -> Result<Steps, KinError> {
        let here = self.at(from);
        let r = self.target_rotation(&here.r, t)?;
        let mut q = here.q;
        if let Some(b) = t.bearing {
            q[TURN] = self.turn_for(b);
            self.limit(TURN, q[TURN])?;
        }
        let f = self.inverse(&q, t.x, t.z, r)?;
        let mut target = JointTarget::KEEP;
        if t.bearing.is_some() {
            target = target.set(TURN, q[TURN]);
        }
        for j in SHOULDER..FIRST_HAND.min(self.n()) {
            target = target.set(j, f.q[j]);
        }
        let keep = r.filter(|_| t.pitch.is_some() || t.roll.is_some());
        self.settle(from, &target, keep)
    }

    fn turn(&self, from: &Steps, deg: f64) -> Result<Steps, KinError> {
        let q0 = self.turn_for(deg);
        if !deg.is_finite() || !self.limits[TURN].contains(q0) {
            return Err(KinError::JointLimit {
                joint: Joint::named(self.joints[TURN].name),
                value: q0,
                min: self.limits[TURN].0,
                max: self.limits[TURN].1,
            });
        }
        let k = self.counts(from)[TURN];
        let target = ((q0 - self.home[TURN]) / self.step[TURN]).round();
        let mut dk = [0i64; MAX_JOINTS];
        dk[TURN] = target as i64 - k as i64;
        Ok(self.command(&dk))
    }

    /// Without a start pose: the bearing's limit, the pitch and roll asked
    /// for, and the target solved from home (the hand as at home unless
    /// given) for reach and the limits of the shoulder and the elbow.
    fn check_tool_target(&self, t: &ToolTarget) -> Result<(), KinError> {
        let home = self.fk(&self.home_angles());
        if let Some(b) = t.bearing {
            self.limit(TURN, self.turn_for(b))?;
        }
        let r = self.target_rotation(&home.r, t)?;
        let f = self.inverse(&home.q, t.x, t.z, r)?;
        for j in SHOULDER..FIRST_HAND.min(self.n()) {
            self.limit(j, f.q[j])?;
        }
        Ok(())
    }

    fn line<'a>(&'a self, from: &Steps, spec: LineSpec) -> Result<LinePlanner<'a>, KinError> {
        Ok(Box::new(self.line_planner(from, spec)?))
    }

    fn reach(&self) -> (f64, f64) {
        self.reach
    }

    fn side_points(&self, c: &Steps, shoulder_height: f64) -> Vec<(f64, f64)> {
        let f = self.at(c);
        let mut pts = vec![(0.0, shoulder_height)];
        for v in f.o[..self.n()].iter().chain([&f.p]) {
            let pt = (v.x, shoulder_height + v.z);
            let last = pts[pts.len() - 1];
            if (pt.0 - last.0).abs() > 1e-9 || (pt.1 - last.1).abs() > 1e-9 {
                pts.push(pt);
            }
        }
        pts
    }

    /// Each joint turns every point of the hand about its axis by at most
    /// its own change, at most its lever (plus `hand_r`) away: the sum of
    /// the joints' changes times their levers bounds the travel. A
    /// differential's joints each change by at most half the motors'
    /// steps added.
    fn travel(&self, a: &Steps, b: &Steps, hand_r: f64) -> f64 {
        let mut total = 0.0;
        for j in 0..self.n() {
            let steps = match self.diff {
                Some((x, y)) if j == x || j == y => {
                    ((b[x] - a[x]).abs() + (b[y] - a[y]).abs()) as f64 / 2.0
                }
                _ => (b[j] - a[j]).abs() as f64,
            };
            total += (steps * self.step[j]).to_radians() * (self.lever[j] + hand_r);
        }
        total
    }

    fn hand_frame(&self, c: &Steps, base_height: f64) -> HandFrame {
        let f = self.at(c);
        let (sb, cb) = self.bearing_of(f.q[TURN]).to_radians().sin_cos();
        // The plane frame (y to the left) to the world's (y to the right),
        // turned to the bearing.
        let world = |v: Vector3<f64>| [v.x * cb + v.y * sb, v.x * sb - v.y * cb, v.z];
        let o = world(f.p);
        let col = |i: usize| -> Vector3<f64> { f.r.column(i).into() };
        HandFrame {
            origin: [o[0], o[1], base_height + o[2]],
            along: world(col(0)),
            across: world(-col(1)),
            up: world(col(2)),
        }
    }

    fn joint_motor(&self, j: usize) -> Option<(usize, f64)> {
        match self.diff {
            Some((a, b)) if j == a || j == b => None,
            _ if j < self.n() => Some((j, self.dir[j] as f64 * self.step[j])),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::Arm;
    use crate::kinematics::planar::{J_ELBOW, J_SHOULDER};

    fn rm101_urdf() -> Profile {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/profiles/");
        let text = std::fs::read_to_string(format!("{dir}rm101-urdf.toml")).unwrap();
        Profile::from_toml_with(&text, &mut |f| {
            std::fs::read_to_string(format!("{dir}{f}")).map_err(|e| e.to_string())
        })
        .unwrap()
    }

    #[test]
    fn the_rm101_as_a_chain_stands_where_the_closed_form_does() {
        let (u, p) = (Arm::new(rm101_urdf()), Arm::new(Profile::rm101()));
        assert_eq!(u.kinematics().family(), "urdf");
        for c in [
            Steps::ZERO,
            Steps::from_slice(&[120, -100, -829, -1406, 1406, -300]),
            Steps::from_slice(&[-50, 300, 200, 600, -600, 0]),
            Steps::from_slice(&[0, 0, 0, 900, 900, 0]),
        ] {
            let (a, b) = (u.pose(&c), p.pose(&c));
            for (x, y) in [
                (a.x, b.x),
                (a.z, b.z),
                (a.pitch, b.pitch),
                (a.roll, b.roll),
                (a.bearing, b.bearing),
                (a.joints[1], b.joints[J_SHOULDER]),
                (a.joints[2], b.joints[J_ELBOW]),
            ] {
                assert!((x - y).abs() < 1e-9, "{c:?}: {a:?} {b:?}");
            }
            let (fa, fb) = (u.hand_frame(&c), p.hand_frame(&c));
            for (x, y) in [
                (fa.origin, fb.origin),
                (fa.along, fb.along),
                (fa.across, fb.across),
                (fa.up, fb.up),
            ] {
                assert!(
                    x.iter().zip(y).all(|(x, y)| (x - y).abs() < 1e-9),
                    "{fa:?} {fb:?}"
                );
            }
            assert_eq!(
                u.kinematics().side_points(&c, 200.0).len(),
                p.kinematics().side_points(&c, 200.0).len()
            );
        }
        assert_eq!(u.kinematics().reach(), p.kinematics().reach());
    }

    #[test]
    fn joint_moves_match_the_closed_form() {
        let (u, p) = (Arm::new(rm101_urdf()), Arm::new(Profile::rm101()));
        let t = JointTarget::KEEP.set(1, 41.0).set(2, 111.32);
        assert_eq!(
            u.joint_move(&Steps::ZERO, &t).unwrap(),
            p.joint_move(&Steps::ZERO, &t).unwrap()
        );
        // The differential: roll 45° is 900 steps of M4 and M5 the same way.
        let roll = u
            .joint_move(&Steps::ZERO, &JointTarget::KEEP.set(4, 45.0))
            .unwrap();
        assert_eq!(roll, Steps::from_slice(&[0, 0, 0, 900, 900, 0]));
        let pitch = u
            .joint_move(&Steps::ZERO, &JointTarget::KEEP.set(3, 30.0))
            .unwrap();
        assert_eq!(pitch, Steps::from_slice(&[0, 0, 0, 600, -600, 0]));
        let m = u
            .tool_move(
                &Steps::ZERO,
                &ToolTarget {
                    x: 250.0,
                    z: -10.0,
                    bearing: Some(10.0),
                    pitch: None,
                    roll: None,
                },
            )
            .unwrap();
        let n = p
            .cartesian_move(&Steps::ZERO, 250.0, -10.0, Some(10.0))
            .unwrap();
        assert_eq!(m, n);
    }

    #[test]
    fn a_tool_move_reaches_its_pitch_and_roll() {
        let u = Arm::new(rm101_urdf());
        let t = ToolTarget {
            x: 230.0,
            z: 20.0,
            bearing: None,
            pitch: Some(-30.0),
            roll: Some(20.0),
        };
        let d = u.tool_move(&Steps::ZERO, &t).unwrap();
        let p = u.pose(&d);
        assert!(
            (p.x - 230.0).abs() < 0.3 && (p.z - 20.0).abs() < 0.3,
            "{p:?}"
        );
        assert!(
            (p.pitch + 30.0).abs() < 0.05 && (p.roll - 20.0).abs() < 0.05,
            "{p:?}"
        );
        let far = ToolTarget { x: 400.0, ..t };
        assert!(matches!(
            u.tool_move(&Steps::ZERO, &far),
            Err(KinError::OutOfReach { .. })
        ));
        assert!(matches!(
            u.kinematics().check_tool_target(&far),
            Err(KinError::OutOfReach { .. })
        ));
    }
}
