//! The simulator's fast path takes a count's wiggle into account
//! (`count_wiggle` in src/world/geometry.rs): the motor steps of a command
//! lie within a count of each motor of the straight line in counts between
//! its ends, and a pitch made of the elbow's and the wrist's counts, whose
//! step angles differ, leaves the ends' range on the way. Constructed, not
//! searched for: an elbow step that the wrist follows to keep the pitch
//! (`joints elbow=…`) is one command of an elbow count and wrist counts
//! each way; the elbow's count is made at its middle motor step
//! (`interpolate` rounds half away from nought) and the wrist's half, so
//! there the hand is turned by half an elbow step more than at either end,
//! the way the forearm went. A box under the fingertips, placed by
//! bisection between where the fast path's answer changes and where a
//! motor step first collides, shows each answer sound; without the wiggle
//! `untouched` (on the coarse test arm, `tests/data/wiggle/coarse.toml`)
//! and `steady` (on it, and on the RM-101 itself) clear a command whose
//! motor steps hit the box. The positions are worked out here from the
//! poses and the profile's sizes, not asked of the code under test.

use armscript::kinematics::{Arm, Steps};
use armscript::machine::sim::Environment;
use armscript::machine::{interpolate, ticks};
use armscript::profile::Profile;
use armscript::world::World;
use armscript::world::geometry::TOUCH_MM;
use assert_cmd::Command;

const COARSE: &str = "tests/data/wiggle/coarse.toml";
const LEDGE: &str = "tests/data/wiggle/ledge.toml";

fn coarse() -> Arm {
    Arm::new(Profile::from_toml(&std::fs::read_to_string(COARSE).unwrap()).unwrap())
}

/// A box 120 mm wide (wider than the hand) under the fingers, `top` high.
fn ledge(top: f64) -> World {
    World::from_toml(&format!(
        "[[object]]\nname = \"ledge\"\nshape = \"box\"\ndirection_deg = 0.0\n\
         distance_mm = 340.0\nwidth_mm = 120.0\ndepth_mm = 100.0\nheight_mm = {top:?}\n"
    ))
    .unwrap()
}

/// The lowest point of the hand above the floor (a hand of the plane
/// model, open, unrolled): the lowest lower corner of the palm and the
/// fingers, from the wrist's place and the pitch.
fn low(arm: &Arm, c: &Steps) -> f64 {
    let g = &arm.profile.geometry;
    let p = arm.pose(c);
    let (s, co) = p.pitch.to_radians().sin_cos();
    let tip = g.finger_reach_mm + g.finger_length_mm / 2.0;
    [
        (0.0, g.palm_half_height_mm),
        (g.palm_length_mm, g.palm_half_height_mm),
        (g.palm_length_mm, g.finger_half_height_mm),
        (tip, g.finger_half_height_mm),
    ]
    .iter()
    .map(|&(a, h)| g.shoulder_height_mm + p.z + a * s - h * co)
    .fold(f64::INFINITY, f64::min)
}

/// The travel bound of the command's two ends alone, for the hand's
/// farthest point as the fast path takes it (without the wiggle).
fn travel(arm: &Arm, start: &Steps, cmd: &Steps) -> f64 {
    let g = &arm.profile.geometry;
    let tip = g.finger_reach_mm + g.finger_forward_mm + g.finger_length_mm / 2.0;
    let r = tip
        .hypot(arm.gripper().open_mm / 2.0 + g.finger_thickness_mm)
        .hypot(g.palm_half_height_mm.max(g.finger_half_height_mm));
    arm.kinematics().travel(start, &start.apply(cmd), r)
}

/// The highest top at which `clear` holds, by bisection from `lo` (where
/// it must) to `hi` (where it must not), to 1e-9 mm.
fn edge(lo: f64, hi: f64, clear: impl Fn(f64) -> bool) -> f64 {
    assert!(clear(lo), "clear at {lo}");
    edge_below(lo, hi, clear)
}

/// [`edge`], where `clear` may hold nowhere (`lo`: it does not).
fn edge_below(lo: f64, hi: f64, clear: impl Fn(f64) -> bool) -> f64 {
    if !clear(lo) {
        return lo;
    }
    assert!(!clear(hi), "clear at {hi}");
    let (mut lo, mut hi) = (lo, hi);
    while hi - lo > 1e-9 {
        let m = (lo + hi) / 2.0;
        if clear(m) {
            lo = m;
        } else {
            hi = m;
        }
    }
    lo
}

/// What a case's bisections found: the highest top no motor step of the
/// command collides with, and the highest at which each fast answer says
/// clear (`untouched`; `steady`, unsensed and sensed), mm; an answer that
/// is not clear even 40 mm below the hand, the bisection's lower end.
#[derive(Debug)]
struct Edges {
    hit: f64,
    untouched: f64,
    steady: f64,
    steady_sensed: f64,
}

/// One command from `start` over the ledge at every height: the motor
/// steps as the simulator makes them (`interpolate`, ticks 1 to n), each
/// asked exactly (`meet`); each fast answer asked at the highest top it
/// clears, where every motor step must then bear it out (nothing hit, and
/// the sensors as the answer says).
fn edges(arm: &Arm, start: &Steps, cmd: &Steps) -> Edges {
    let n = ticks(cmd);
    let at = |k: u64| start.apply(&interpolate(cmd, k, n));
    let (lo, hi) = (low(arm, start) - 40.0, low(arm, start) + 2.0);
    let hit = edge(lo, hi, |top| {
        let w = ledge(top);
        (1..=n).all(|k| w.meet(arm, &at(k), false).is_ok())
    });
    let bears_out = |top: f64, sense: bool, want: armscript::machine::Sensors| {
        let w = ledge(top);
        for k in 1..=n {
            assert_eq!(
                w.meet(arm, &at(k), sense),
                Ok(want),
                "motor step {k} of {n} of {cmd:?} from {start:?}, the top at {top} mm (the first collision above {hit} mm)"
            );
        }
    };
    let untouched = edge(lo, hi, |top| ledge(top).untouched(arm, start, cmd));
    bears_out(untouched, true, ledge(untouched).sense(arm, start));
    // (`steady` declines a stretch longer than a band it bounds.)
    let steady_at = |sense: bool| {
        let top = edge_below(lo, hi, |top| {
            ledge(top).steady(arm, start, cmd, sense).is_some()
        });
        if let Some(want) = ledge(top).steady(arm, start, cmd, sense) {
            bears_out(top, sense, want);
        }
        top
    };
    let (steady, steady_sensed) = (steady_at(false), steady_at(true));
    Edges {
        hit,
        untouched,
        steady,
        steady_sensed,
    }
}

/// The coarse arm, its hand pitched 20° down at home (M4 40, M5 -40), and
/// `joints elbow=47` from there: M3 -1 (the forearm 2° down), M4 -4 and
/// M5 +4 (the hand 2° up against it, the pitch kept). At its second motor
/// step of four the elbow's count is made and half the wrist's: the hand
/// is 1° further down than at the ends, its fingertips 6.86 mm lower
/// where the bound from the ends is 5.24 mm, more than that bound with
/// the squeeze taken twice (untouched's slack, and how far a finger
/// presses in before it collides) and the touch margin. So without the
/// wiggle `untouched` clears it over a ledge its fingers hit.
#[test]
fn untouched_and_steady_take_a_counts_wiggle_on_a_coarse_arm() {
    let arm = coarse();
    let sq = arm.profile.geometry.squeeze_mm;
    let start = Steps::from_slice(&[0, 0, 0, 40, -40, 0]);
    let cmd = Steps::from_slice(&[0, 0, -1, -4, 4, 0]);
    let (p0, p1) = (arm.pose(&start), arm.pose(&start.apply(&cmd)));
    assert!((p0.pitch + 20.0).abs() < 1e-9 && (p1.pitch + 20.0).abs() < 1e-9);
    assert_eq!((p1.joint(2) - p0.joint(2)).round(), 2.0, "{p0:?} {p1:?}");
    let mid = start.apply(&interpolate(&cmd, 2, 4));
    assert!((arm.pose(&mid).pitch + 21.0).abs() < 1e-9, "{mid:?}");
    // The case: the lowest point goes further than the ends' bound and
    // all of untouched's slack, and far enough to collide.
    let drop = low(&arm, &start) - low(&arm, &mid);
    let bound = travel(&arm, &start, &cmd);
    eprintln!("coarse: drop {drop:.4} mm, bound {bound:.4} mm, squeeze {sq}");
    assert!(drop > bound + 2.0 * sq + TOUCH_MM, "{drop} {bound}");
    let e = edges(&arm, &start, &cmd);
    eprintln!("coarse: {e:?}");
    // Where a motor step first collides, neither end does: the middle one.
    let ends = edge(e.hit - 10.0, e.hit + 10.0, |top| {
        let w = ledge(top);
        w.collision(&arm, &start).is_none() && w.collision(&arm, &start.apply(&cmd)).is_none()
    });
    assert!(ends > e.hit + 0.5, "{ends} {e:?}");
    // Sound: each answer clears a lower top than any motor step meets.
    assert!(e.untouched < e.hit && e.steady < e.hit && e.steady_sensed < e.hit);
}

/// The same on the RM-101 itself, where only `steady` needed it: its
/// slack for a collision is nought (a solid counts when it is within the
/// bound less the squeeze, and collides when a finger presses in by more
/// than the squeeze). `joints elbow=45.08` from the hand 20° down is M3 -1,
/// M4 -2, M5 +2: at its first motor step of two the forearm is 0.08°
/// down and the hand 0.05° up against it, 0.03° down where the ends go
/// from 0 to 0.02° up; its fingertips drop a few micrometres more than
/// the bound. `untouched`'s slack (the squeeze twice and the touch
/// margin, 1.05 mm) covers it with room: the RM-101's motor steps go at
/// most 0.064 mm past the ends' bound (the grid below).
#[test]
fn steady_takes_a_counts_wiggle_on_the_rm101() {
    let arm = Arm::new(Profile::rm101());
    let start = Steps::from_slice(&[0, 0, 0, 400, -400, 0]);
    let cmd = Steps::from_slice(&[0, 0, -1, -2, 2, 0]);
    assert!((arm.pose(&start).pitch + 20.0).abs() < 1e-9);
    let mid = start.apply(&interpolate(&cmd, 1, 2));
    let drop = low(&arm, &start) - low(&arm, &mid);
    let bound = travel(&arm, &start, &cmd);
    eprintln!("RM-101: drop {drop:.6} mm, bound {bound:.6} mm");
    assert!(drop > bound + 1e-4, "{drop} {bound}");
    let e = edges(&arm, &start, &cmd);
    eprintln!("RM-101: {e:?}");
    assert!(e.untouched < e.hit && e.steady < e.hit && e.steady_sensed < e.hit);
}

fn arm_cmd() -> Command {
    Command::cargo_bin("arm").expect("the arm binary is built")
}

/// The real `arm` with the coarse profile over the ledge
/// (tests/data/wiggle/ledge.toml, the top where only the wiggle reaches):
/// the check, following the known motion, refuses the elbow step before
/// anything moves (65); with the angle from a sensor's reading the check
/// cannot know it, and the run's simulator stops there (70). Without the
/// wiggle both ran to the end (0).
#[test]
fn the_coarse_arm_over_the_ledge_as_a_process() {
    // The elbow step is the one command the tests above take.
    let out = arm_cmd()
        .args([
            "run",
            "--profile",
            COARSE,
            "--world",
            "tests/data/worlds/empty.toml",
        ])
        .args(["--trace", "-", "-"])
        .write_stdin("joints pitch=-20\njoints elbow=47\n")
        .output()
        .expect("runs");
    let trace = String::from_utf8_lossy(&out.stdout);
    assert!(trace.contains("\n1,10,0,0,0,40,-40,0,"), "{trace}");
    assert!(trace.contains("\n2,10,0,0,-1,-4,4,0,"), "{trace}");
    let crush = "the gripper would crush `ledge`";
    for (script, code, line, found) in [
        (
            "joints pitch=-20\njoints elbow=47\n",
            65,
            ":2:1: error[A015]",
            "found by the check",
        ),
        (
            "joints pitch=-20\nrange -> r\njoints elbow=47 + 0 * r.direction\n",
            70,
            ":3:1: error[A015]",
            "the arm stopped at X=291.42 Z=141.42",
        ),
    ] {
        let out = arm_cmd()
            .args([
                "run",
                "--color",
                "never",
                "--profile",
                COARSE,
                "--world",
                LEDGE,
                "-",
            ])
            .write_stdin(script)
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(code), "{script}{err}");
        for want in [crush, line, found] {
            assert!(err.contains(want), "`{want}` in {err}");
        }
    }
}

/// How far beyond the travel bound of a command's ends (`Kinematics::
/// travel`) a point of the hand goes at its motor steps, and the wiggle
/// `count_wiggle` allows for it (the bound of one count of each moving
/// motor alone), mm: the corners of the box round the hand that the
/// bound's radius is of (a rigid motion moves a box's points farthest at
/// a corner), at every motor step.
fn beyond(arm: &Arm, start: &Steps, cmd: &Steps) -> (f64, f64) {
    let g = &arm.profile.geometry;
    let tip = g.finger_reach_mm + g.finger_forward_mm + g.finger_length_mm / 2.0;
    let side = arm.gripper().open_mm / 2.0 + g.finger_thickness_mm;
    let up = g.palm_half_height_mm.max(g.finger_half_height_mm);
    let r = tip.hypot(side).hypot(up);
    let corners = |c: &Steps| {
        let f = arm.kinematics().hand_frame(c, g.shoulder_height_mm);
        let mut out = [[0.0; 3]; 8];
        for (i, p) in out.iter_mut().enumerate() {
            let pick = |bit: usize, x: f64| if i >> bit & 1 == 0 { -x } else { x };
            *p = f.point((pick(0, tip / 2.0)) + tip / 2.0, pick(1, side), pick(2, up));
        }
        out
    };
    let k = arm.kinematics();
    let bound = k.travel(start, &start.apply(cmd), r);
    let mut allowed = 0.0;
    for (m, &d) in cmd.iter().enumerate() {
        if d != 0 {
            let mut one = *start;
            one[m] += d.signum();
            allowed += k.travel(start, &one, r);
        }
    }
    let (n, c0) = (ticks(cmd), corners(start));
    let mut far = 0.0f64;
    for t in 1..n {
        let ct = corners(&start.apply(&interpolate(cmd, t, n)));
        for (p, q) in c0.iter().zip(&ct) {
            far = far.max((0..3).map(|i| (p[i] - q[i]).powi(2)).sum::<f64>().sqrt());
        }
    }
    (far - bound, allowed)
}

/// Start poses about the reach (x, z, pitch, bearing).
const POSES: [(f64, f64, f64, f64); 4] = [
    (291.4, 141.4, -20.0, 0.0),
    (300.0, 0.0, 0.0, 0.0),
    (250.0, -50.0, -45.0, 10.0),
    (200.0, -100.0, -90.0, -20.0),
];

fn start_at(arm: &Arm, (x, z, pitch, bearing): (f64, f64, f64, f64)) -> Steps {
    let t = armscript::kinematics::ToolTarget {
        x,
        z,
        bearing: Some(bearing),
        pitch: Some(pitch),
        roll: None,
    };
    Steps::ZERO.apply(&arm.tool_move(&Steps::ZERO, &t).unwrap())
}

/// [`beyond`] over every command of up to five counts of the shoulder,
/// the elbow and each wrist motor (and the waist by 0 or ±3) from four
/// poses, on the RM-101 and on the coarse arm: never more than the
/// count's wiggle allows; the figures (docs/performance.md, "Eighth
/// round: count_wiggle's test").
#[test]
fn a_counts_wiggle_covers_the_motor_steps() {
    for (name, arm) in [("RM-101", Arm::new(Profile::rm101())), ("coarse", coarse())] {
        let (mut worst, mut share, mut over, mut asked) = (0.0f64, 0.0f64, 0, 0);
        for pose in POSES {
            let start = start_at(&arm, pose);
            for waist in [-3, 0, 3] {
                for s in -5..=5 {
                    for e in -5..=5 {
                        for a in -5..=5 {
                            for b in -5..=5 {
                                let cmd = Steps::from_slice(&[waist, s, e, a, b, 0]);
                                if ticks(&cmd) < 2 {
                                    continue;
                                }
                                asked += 1;
                                let (excess, allowed) = beyond(&arm, &start, &cmd);
                                assert!(
                                    excess <= allowed + 1e-9,
                                    "{name}: {cmd:?} from {start:?}: {excess} mm beyond, {allowed} allowed"
                                );
                                if excess > 0.0 {
                                    over += 1;
                                    worst = worst.max(excess);
                                    share = share.max(excess / allowed);
                                }
                            }
                        }
                    }
                }
            }
        }
        eprintln!(
            "{name}: {asked} commands, {over} beyond the ends' bound, by at most {worst:.4} mm ({:.0} % of the wiggle allowed)",
            share * 100.0
        );
        assert!(over > 0, "{name}");
    }
}
