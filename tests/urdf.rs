//! URDF arms (`kinematics::serial`; docs/profile.md, "Describe your own
//! arm"): the RM-101 described as a URDF chain gives Figures 7 and 9's step
//! columns exactly through the general chain; straight lines on every
//! shipped URDF arm stay on their line by a forward kinematics of this
//! file's own; adding a wrist joint to a profile is a change of data only;
//! a profile whose chain is wrong is a located usage error (64).

use armscript::kinematics::line::{Axis, Extent, LineSpec};
use armscript::kinematics::{Arm, Steps, ToolTarget};
use armscript::profile::Profile;
use proptest::prelude::*;
use std::path::Path;
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn arm_bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_arm"));
    c.current_dir(ROOT);
    c
}

/// A profile file, read the way `--profile` reads it.
fn load(path: &str) -> Profile {
    armscript::cli::load_profile(Some(&Path::new(ROOT).join(path)))
        .unwrap_or_else(|e| panic!("{path}: {}", e.message))
}

/// `arm run SCRIPT [--profile P] --trace -`: the header and the rows.
fn trace(script: &str, profile: Option<&str>) -> (Vec<String>, Vec<Vec<String>>) {
    let mut c = arm_bin();
    c.args(["run", script, "--trace", "-"]);
    if let Some(p) = profile {
        c.args(["--profile", p]);
    }
    let out = c.output().expect("arm runs");
    assert!(
        out.status.success(),
        "{script}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8(out.stdout).unwrap();
    let mut lines = text.lines().filter(|l| l.contains(','));
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    (header, rows)
}

/// Through the general chain, the paper's figures give the built-in closed
/// form's step columns exactly (m1…m6 of every row), and the same poses:
/// the shared columns of the trace, and each row's pose at full precision.
#[test]
fn the_urdf_rm101_reproduces_figures_7_and_9() {
    let general = Arm::new(load("profiles/rm101-urdf.toml"));
    let closed = Arm::new(Profile::rm101());
    for script in ["scripts/figure7.arm", "scripts/figure9.arm"] {
        let (hu, ru) = trace(script, Some("profiles/rm101-urdf.toml"));
        let (hp, rp) = trace(script, None);
        assert_eq!(ru.len(), rp.len(), "{script}");
        assert!(ru.len() >= 11, "{script}: {} rows", ru.len());
        let col = |h: &[String], name: &str| h.iter().position(|c| c == name).unwrap();
        let mut c = Steps::ZERO;
        for (u, p) in ru.iter().zip(&rp) {
            for name in ["line", "speed", "m1", "m2", "m3", "m4", "m5", "m6"] {
                assert_eq!(
                    u[col(&hu, name)],
                    p[col(&hp, name)],
                    "{script}: {name} of {p:?}"
                );
            }
            for name in ["waist", "shoulder", "elbow", "x", "z", "t"] {
                let (a, b): (f64, f64) = (
                    u[col(&hu, name)].parse().unwrap(),
                    p[col(&hp, name)].parse().unwrap(),
                );
                assert!((a - b).abs() <= 1e-6, "{script}: {name} {a} vs {b}");
            }
            let steps: Vec<i64> = (1..=6)
                .map(|m| p[col(&hp, &format!("m{m}"))].parse().unwrap())
                .collect();
            c = c.apply(&Steps::from_slice(&steps));
            let (a, b) = (general.pose(&c), closed.pose(&c));
            for (what, x, y) in [
                ("x", a.x, b.x),
                ("z", a.z, b.z),
                ("pitch", a.pitch, b.pitch),
                ("roll", a.roll, b.roll),
                ("bearing", a.bearing, b.bearing),
                ("shoulder", a.joints[1], b.joints[1]),
                ("elbow", a.joints[2], b.joints[2]),
                ("grip", a.grip_mm, b.grip_mm),
            ] {
                assert!(
                    (x - y).abs() <= 1e-6,
                    "{script}: {what} {x} vs {y} at {c:?}"
                );
            }
        }
        // The general chain's trace shows every joint, named as in the file.
        assert_eq!(
            &hu[8..13],
            ["waist", "shoulder", "elbow", "wrist_pitch", "wrist_roll"]
        );
    }
}

/// A forward kinematics of this test's own, from the URDF file's text:
/// plain 4×4 matrices of the joints' origins (xyz, rpy) and Rodrigues
/// rotations about their axes, the motors' counts turned into angles by
/// the profile's numbers. Nothing of `kinematics::serial` is used.
struct OwnFk {
    /// From the base link to the tool: (origin, axis if it moves).
    chain: Vec<(M4, Option<[f64; 3]>)>,
    steps_per_deg: Vec<f64>,
    direction: Vec<f64>,
    home: Vec<f64>,
    differential: Option<(usize, usize)>,
}

type M4 = [[f64; 4]; 4];

fn mul(a: &M4, b: &M4) -> M4 {
    let mut m = [[0.0; 4]; 4];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = (0..4).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

fn rot3(r: [[f64; 3]; 3], t: [f64; 3]) -> M4 {
    [
        [r[0][0], r[0][1], r[0][2], t[0]],
        [r[1][0], r[1][1], r[1][2], t[1]],
        [r[2][0], r[2][1], r[2][2], t[2]],
        [0.0, 0.0, 0.0, 1.0],
    ]
}

/// Rotation by `a` radians about the unit axis `k` (Rodrigues).
fn about(k: [f64; 3], a: f64) -> [[f64; 3]; 3] {
    let (s, c) = a.sin_cos();
    let v = 1.0 - c;
    let [x, y, z] = k;
    [
        [c + x * x * v, x * y * v - z * s, x * z * v + y * s],
        [y * x * v + z * s, c + y * y * v, y * z * v - x * s],
        [z * x * v - y * s, z * y * v + x * s, c + z * z * v],
    ]
}

fn numbers(s: Option<&str>) -> [f64; 3] {
    let v: Vec<f64> = s
        .unwrap_or("0 0 0")
        .split_whitespace()
        .map(|w| w.parse().unwrap())
        .collect();
    [v[0], v[1], v[2]]
}

impl OwnFk {
    fn new(profile_path: &str, p: &Profile) -> OwnFk {
        let dir = Path::new(ROOT).join(profile_path);
        let urdf = dir
            .parent()
            .unwrap()
            .join(p.kinematics.urdf.as_deref().unwrap());
        let text = std::fs::read_to_string(urdf).unwrap();
        let doc = roxmltree::Document::parse(&text).unwrap();
        let joints: Vec<roxmltree::Node> = doc
            .root_element()
            .children()
            .filter(|n| n.has_tag_name("joint"))
            .collect();
        let link = |j: &roxmltree::Node, tag: &str| -> String {
            let n = j.children().find(|c| c.has_tag_name(tag)).unwrap();
            n.attribute("link").unwrap().to_string()
        };
        let mut at = p.kinematics.tool_link.clone().unwrap();
        let mut chain = vec![];
        while let Some(j) = joints.iter().find(|j| link(j, "child") == at) {
            let origin = j.children().find(|c| c.has_tag_name("origin"));
            let xyz = numbers(origin.and_then(|o| o.attribute("xyz")));
            let [r, pi, y] = numbers(origin.and_then(|o| o.attribute("rpy")));
            let rpy = mul(
                &rot3(about([0.0, 0.0, 1.0], y), [0.0; 3]),
                &mul(
                    &rot3(about([0.0, 1.0, 0.0], pi), [0.0; 3]),
                    &rot3(about([1.0, 0.0, 0.0], r), [0.0; 3]),
                ),
            );
            let mut m = rpy;
            for (i, v) in xyz.iter().enumerate() {
                m[i][3] = v * 1000.0;
            }
            let axis = (j.attribute("type") != Some("fixed")).then(|| {
                let a = numbers(
                    j.children()
                        .find(|c| c.has_tag_name("axis"))
                        .and_then(|a| a.attribute("xyz")),
                );
                let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
                [a[0] / n, a[1] / n, a[2] / n]
            });
            chain.push((m, axis));
            at = link(j, "parent");
        }
        chain.reverse();
        let names: Vec<String> = {
            let mut v = vec![];
            let mut at = p.kinematics.tool_link.clone().unwrap();
            while let Some(j) = joints.iter().find(|j| link(j, "child") == at) {
                if j.attribute("type") != Some("fixed") {
                    v.push(j.attribute("name").unwrap().to_string());
                }
                at = link(j, "parent");
            }
            v.reverse();
            v
        };
        let differential = p.differential.as_ref().map(|[a, b]| {
            let i = |n: &str| names.iter().position(|x| x == n).unwrap();
            (i(a), i(b))
        });
        OwnFk {
            chain,
            steps_per_deg: p.steps_per_deg.clone(),
            direction: (0..names.len())
                .map(|i| p.direction.get(i).copied().unwrap_or(1) as f64)
                .collect(),
            home: p.home.joints_deg.clone(),
            differential,
        }
    }

    /// The joints' angles at motor counters, degrees.
    fn angles(&self, c: &Steps) -> Vec<f64> {
        let n = self.home.len();
        let mut k: Vec<f64> = (0..n).map(|i| self.direction[i] * c[i] as f64).collect();
        if let Some((a, b)) = self.differential {
            let (ka, kb) = (k[a], k[b]);
            k[a] = (ka - kb) / 2.0;
            k[b] = (ka + kb) / 2.0;
        }
        (0..n)
            .map(|i| self.home[i] + k[i] / self.steps_per_deg[i])
            .collect()
    }

    /// The tool point in the base link's frame, and the horizontal
    /// direction of the arm's plane (the first moving joint's x axis).
    fn tool(&self, c: &Steps) -> ([f64; 3], [f64; 2]) {
        let q = self.angles(c);
        let mut t = rot3(about([1.0, 0.0, 0.0], 0.0), [0.0; 3]);
        let mut i = 0;
        let mut plane = None;
        for (origin, axis) in &self.chain {
            t = mul(&t, origin);
            if let Some(a) = axis {
                t = mul(&t, &rot3(about(*a, q[i].to_radians()), [0.0; 3]));
                if i == 0 {
                    let h = t[0][0].hypot(t[1][0]);
                    plane = Some([t[0][0] / h, t[1][0] / h]);
                }
                i += 1;
            }
        }
        ([t[0][3], t[1][3], t[2][3]], plane.unwrap())
    }

    /// The arm's own resolution at counters (docs/method.md §3.5, for any
    /// chain): the shoulder's rounding is undone by the elbow's solution on
    /// the line, so the tool point is off it by at most half an elbow step
    /// times the elbow's lever (to the tool, and on to the hand's farthest
    /// joint, which the hand's turning adds), and half a step of each of the
    /// hand's joints times its distance from the tool point.
    fn resolution(&self, c: &Steps) -> f64 {
        let q = self.angles(c);
        let mut t = rot3(about([1.0, 0.0, 0.0], 0.0), [0.0; 3]);
        let mut origins = vec![];
        let mut i = 0;
        for (origin, axis) in &self.chain {
            t = mul(&t, origin);
            if let Some(a) = axis {
                origins.push([t[0][3], t[1][3], t[2][3]]);
                t = mul(&t, &rot3(about(*a, q[i].to_radians()), [0.0; 3]));
                i += 1;
            }
        }
        let p = [t[0][3], t[1][3], t[2][3]];
        let dist = |o: [f64; 3]| {
            ((p[0] - o[0]).powi(2) + (p[1] - o[1]).powi(2) + (p[2] - o[2]).powi(2)).sqrt()
        };
        let half = |j: usize| (0.5 / self.steps_per_deg[j]).to_radians();
        let hand_far = origins[3..].iter().map(|o| dist(*o)).fold(0.0, f64::max);
        let hand: f64 = (3..origins.len()).map(|j| half(j) * dist(origins[j])).sum();
        half(2) * (dist(origins[2]) + hand_far) + hand + 1e-9
    }

    /// How far the tool point at `c` lies from the line through `start`
    /// along the plane's horizontal (`Horizontal`) or the vertical.
    fn off_line(&self, start: &Steps, c: &Steps, axis: Axis) -> f64 {
        let (p0, d) = self.tool(start);
        let (p, _) = self.tool(c);
        let v = [p[0] - p0[0], p[1] - p0[1], p[2] - p0[2]];
        match axis {
            Axis::Horizontal => {
                let along = v[0] * d[0] + v[1] * d[1];
                (v[0] - along * d[0]).hypot(v[1] - along * d[1]).hypot(v[2])
            }
            Axis::Vertical => v[0].hypot(v[1]),
        }
    }
}

/// An arm's profile, and the X and Z ranges its lines start in.
type Region = (&'static str, (f64, f64), (f64, f64));

/// The shipped URDF arms and the test arm, with the region their lines start in.
fn arms() -> Vec<Region> {
    vec![
        ("profiles/rm101-urdf.toml", (180.0, 300.0), (-100.0, 100.0)),
        ("profiles/example5.toml", (170.0, 300.0), (60.0, 260.0)),
        ("tests/data/urdf/arm5.toml", (180.0, 330.0), (-120.0, 120.0)),
    ]
}

/// A random line from a random start: every increment's tool point, by
/// this file's own forward kinematics, within the profile's tolerance of
/// the line; the most it was off, and how many increments it planned.
fn line_off(
    path: &str,
    x: f64,
    z: f64,
    bearing: f64,
    vertical: bool,
    d: f64,
    n: u64,
) -> Result<(f64, usize), TestCaseError> {
    let p = load(path);
    let own = OwnFk::new(path, &p);
    let tol = p.straight.line_tolerance_mm;
    let arm = Arm::new(p);
    let t = ToolTarget {
        x,
        z,
        bearing: Some(bearing),
        pitch: None,
        roll: None,
    };
    let Ok(start) = arm.tool_move(&Steps::ZERO, &t) else {
        return Ok((0.0, 0));
    };
    let pose = arm.pose(&start);
    let axis = if vertical {
        Axis::Vertical
    } else {
        Axis::Horizontal
    };
    let (held, _) = axis.split(pose.x, pose.z);
    let spec = LineSpec {
        axis,
        at: held,
        d,
        extent: Extent::Count(n),
    };
    let (mut worst, mut count) = (0.0f64, 0);
    for inc in arm.line(&start, spec).expect("starts on its line") {
        // Wherever the line is reachable: the planner stops with an error at the edge.
        let Ok(inc) = inc else { break };
        prop_assert_eq!(
            inc.counters[0],
            start[0],
            "a line never turns the first joint"
        );
        let off = own.off_line(&start, &inc.counters, axis);
        prop_assert!(
            off <= tol,
            "{path}: off its line by {off} mm (tolerance {tol}) at {:?}",
            inc.counters
        );
        let res = own.resolution(&inc.counters);
        prop_assert!(
            off <= res,
            "{path}: off its line by {off} mm, more than the arm's resolution {res} mm, at {:?}",
            inc.counters
        );
        worst = worst.max(off);
        count += 1;
    }
    Ok((worst, count))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 150, ..ProptestConfig::default() })]

    #[test]
    fn straight_lines_stay_on_their_line(which in 0usize..3, fx in 0.0f64..1.0, fz in 0.0f64..1.0,
                                         bearing in -60.0f64..60.0, vertical: bool,
                                         d in prop_oneof![-10.0f64..-1.0, 1.0f64..10.0], n in 1u64..30) {
        let (path, (x0, x1), (z0, z1)) = arms()[which];
        line_off(path, x0 + fx * (x1 - x0), z0 + fz * (z1 - z0), bearing, vertical, d, n)?;
    }
}

/// The property is not vacuous: fixed lines on each arm plan many
/// increments, and how far off they came is well inside the tolerance.
#[test]
fn lines_on_every_urdf_arm_plan_and_stay_close() {
    for (path, (x0, x1), (z0, z1)) in arms() {
        let (xm, zm) = ((x0 + x1) / 2.0, (z0 + z1) / 2.0);
        let mut total = 0;
        for (vertical, d) in [(false, 5.0), (false, -5.0), (true, 5.0), (true, -5.0)] {
            let (worst, count) = line_off(path, xm, zm, 10.0, vertical, d, 8).unwrap();
            assert!(worst < 0.5, "{path}: {worst} mm off");
            total += count;
        }
        assert!(total >= 24, "{path}: only {total} increments planned");
    }
}

/// A `to=` line never runs past its budget (twice the nominal count and
/// eight) and ends within 0.05 mm of its end, unless the arm stops it.
#[test]
fn a_to_line_ends_at_its_end_within_its_budget() {
    let p = load("profiles/example5.toml");
    let arm = Arm::new(p);
    let start = Steps::ZERO;
    let pose = arm.pose(&start);
    for (axis, end, d) in [
        (Axis::Horizontal, pose.x - 60.0, -5.0),
        (Axis::Horizontal, pose.x + 20.0, 3.0),
        (Axis::Vertical, pose.z - 80.0, -10.0),
        (Axis::Vertical, pose.z + 15.0, 2.5),
    ] {
        let (held, moving) = axis.split(pose.x, pose.z);
        let spec = LineSpec {
            axis,
            at: held,
            d,
            extent: Extent::To(end),
        };
        let mut c = start;
        let mut n = 0u64;
        for inc in arm.line(&start, spec).unwrap() {
            c = inc.unwrap().counters;
            n += 1;
        }
        let budget = ((end - moving).abs() / d.abs()).ceil() as u64 * 2 + 8;
        assert!(n <= budget, "{n} increments, budget {budget}");
        let q = arm.pose(&c);
        let (_, got) = axis.split(q.x, q.z);
        assert!(
            (got - end).abs() <= 0.05 + 1e-9,
            "{axis:?}: ended at {got}, not {end}"
        );
    }
}

/// Adding a wrist axis to a URDF profile is a change of data: the five-axis
/// test arm and the same arm with a forearm roll (tests/data/urdf/) both
/// plan and run a script of lines, the new joint gets its own motor and
/// column and stays put, and the others make the same steps.
#[test]
fn adding_a_wrist_axis_is_a_change_of_data() {
    let script = Path::new(ROOT).join("tests/data/urdf/lines.arm");
    let script = script.to_str().unwrap();
    let (h5, r5) = trace(script, Some("tests/data/urdf/arm5.toml"));
    let (h6, r6) = trace(script, Some("tests/data/urdf/arm6w.toml"));
    assert_eq!(r5.len(), r6.len());
    assert!(r5.len() > 10, "{} rows", r5.len());
    assert!(h6.contains(&"forearm_twist".to_string()) && h6.contains(&"m7".to_string()));
    assert!(!h5.contains(&"m7".to_string()));
    let col = |h: &[String], name: &str| h.iter().position(|c| c == name).unwrap();
    // arm5's motors m1…m6 are arm6w's m1, m2, m3, m5, m6, m7; m4 is the new joint's.
    let map = [(1, 1), (2, 2), (3, 3), (4, 5), (5, 6), (6, 7)];
    for (a, b) in r5.iter().zip(&r6) {
        for (m5, m6) in map {
            assert_eq!(
                a[col(&h5, &format!("m{m5}"))],
                b[col(&h6, &format!("m{m6}"))]
            );
        }
        assert_eq!(b[col(&h6, "m4")], "0");
        for name in ["x", "z", "base_yaw", "lift", "bend", "tilt", "twist"] {
            assert_eq!(a[col(&h5, name)], b[col(&h6, name)], "{name}");
        }
    }
    // `turn -20` turns an arm whose first joint points up (ROS's habit) by
    // +20° of that joint: a bearing is positive to the right on every arm.
    assert_eq!(r5[1][col(&h5, "base_yaw")], "20.0000");
}

/// A profile whose chain does not fit is a usage error (64) naming what is
/// wrong, before anything runs.
#[test]
fn a_bad_chain_is_a_located_profile_error() {
    let dir = std::env::temp_dir().join(format!("armscript-urdf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let urdf = std::fs::read_to_string(Path::new(ROOT).join("tests/data/urdf/arm5.urdf")).unwrap();
    let profile =
        std::fs::read_to_string(Path::new(ROOT).join("tests/data/urdf/arm5.toml")).unwrap();
    let script = dir.join("home.arm");
    std::fs::write(&script, "home\n").unwrap();
    let cases: Vec<(&str, String, String, &str)> = vec![
        (
            "no tool link",
            urdf.clone(),
            profile.replace("tool_link = \"tool\"", "tool_link = \"gripper\""),
            "`gripper` is not a link",
        ),
        (
            "a branch's joint in the differential",
            urdf.clone(),
            profile.replace(
                "[motors]",
                "[motors]\ndifferential = [\"tilt\", \"camera_pan\"]",
            ),
            "`camera_pan` is not a moving joint of the chain",
        ),
        (
            "a differential of the arm's joints",
            urdf.clone(),
            profile.replace("[motors]", "[motors]\ndifferential = [\"lift\", \"bend\"]"),
            "drives two of the hand's joints",
        ),
        (
            "a joint named like a pose field",
            urdf.replace("name=\"tilt\"", "name=\"pitch\""),
            profile.clone(),
            "joint `pitch`",
        ),
        (
            "a joint named like a statement",
            urdf.replace("name=\"twist\"", "name=\"sweep\""),
            profile.clone(),
            "joint `sweep`",
        ),
        (
            "a motor too few",
            urdf.clone(),
            profile.replace("10.0, 10.0]", "10.0]"),
            "`motors.steps_per_deg` has 4 entries",
        ),
        (
            "a prismatic joint",
            urdf.replace(
                "name=\"bend\" type=\"revolute\"",
                "name=\"bend\" type=\"prismatic\"",
            ),
            profile.clone(),
            "prismatic",
        ),
        (
            "a first joint that does not turn about the vertical",
            urdf.replacen("<axis xyz=\"0 0 1\"/>", "<axis xyz=\"1 0 0\"/>", 1),
            profile.clone(),
            "about the vertical",
        ),
        (
            "home outside the limits",
            urdf.clone(),
            profile.replace("[0.0, 50.0", "[0.0, 150.0"),
            "`home.joints_deg`: joint `lift`",
        ),
    ];
    for (what, u, p, says) in cases {
        std::fs::write(dir.join("arm5.urdf"), u).unwrap();
        let pf = dir.join("arm.toml");
        std::fs::write(&pf, &p).unwrap();
        let out = arm_bin()
            .args([
                "check",
                script.to_str().unwrap(),
                "--profile",
                pf.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(64), "{what}: {err}");
        assert!(err.contains(says), "{what}: {err}");
        assert!(err.contains("arm.toml:"), "{what}: not located: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The names a joint may not have are every pose field besides the joints,
/// every statement and every keyword of the language.
#[test]
fn reserved_joint_names_are_the_languages_own() {
    use armscript::profile::urdf::RESERVED;
    for s in armscript::lang::STATEMENTS
        .iter()
        .chain(armscript::lang::POINTS)
    {
        assert!(RESERVED.contains(&s.name), "statement {}", s.name);
    }
    for k in armscript::lang::KEYWORDS {
        assert!(RESERVED.contains(k), "keyword {k}");
    }
    let arm = Arm::new(Profile::rm101());
    let pose = armscript::motion::results::PoseInfo::at(&arm, &Steps::ZERO);
    let armscript::value::Value::Map(m) = armscript::value::Value::from(&pose) else {
        panic!("a pose is a map")
    };
    for (k, _) in m.iter() {
        let joint = arm.joints().iter().any(|j| j.name == k.as_ref());
        assert!(joint || RESERVED.contains(&k.as_ref()), "pose field {k}");
    }
}

/// An arm with no hand's joints (three moving joints) moves its tool point
/// to a target and along a line; its tool's orientation follows the arm,
/// and asking for a pitch it cannot keep is refused.
#[test]
fn an_arm_without_a_hands_joints_moves_its_tool_point() {
    let dir = std::env::temp_dir().join(format!("armscript-urdf3-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let urdf = std::fs::read_to_string(Path::new(ROOT).join("tests/data/urdf/arm5.urdf")).unwrap();
    let urdf = urdf
        .replace(
            "name=\"tilt\" type=\"revolute\"",
            "name=\"tilt\" type=\"fixed\"",
        )
        .replace(
            "name=\"twist\" type=\"continuous\"",
            "name=\"twist\" type=\"fixed\"",
        );
    std::fs::write(dir.join("arm5.urdf"), urdf).unwrap();
    let profile = "name = \"three\"\n[kinematics]\nurdf = \"arm5.urdf\"\ntool_link = \"tool\"\n\
                   [motors]\nsteps_per_deg = [20.0, 20.0, 20.0]\n[home]\njoints_deg = [0.0, 50.0, 90.0]\n";
    std::fs::write(dir.join("arm3.toml"), profile).unwrap();
    let arm = Arm::new(armscript::cli::load_profile(Some(&dir.join("arm3.toml"))).unwrap());
    assert_eq!(arm.motor_count(), 4);
    let t = ToolTarget {
        x: 280.0,
        z: 30.0,
        bearing: Some(5.0),
        pitch: None,
        roll: None,
    };
    let d = arm.tool_move(&Steps::ZERO, &t).expect("reachable");
    let p = arm.pose(&d);
    assert!(
        (p.x - 280.0).abs() < 0.2 && (p.z - 30.0).abs() < 0.2,
        "{p:?}"
    );
    assert!((p.bearing - 5.0).abs() < 0.05, "{p:?}");
    let spec = LineSpec {
        axis: Axis::Horizontal,
        at: p.z,
        d: 5.0,
        extent: Extent::Count(5),
    };
    let n = arm.line(&d, spec).unwrap().filter(|i| i.is_ok()).count();
    assert_eq!(n, 5);
    let tilted = ToolTarget {
        pitch: Some(-45.0),
        ..t
    };
    assert!(arm.tool_move(&Steps::ZERO, &tilted).is_err());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Point-to-point targets on the RM-101 as a chain: wherever the closed
/// form reaches (elbow down, within the limits), damped least squares from
/// home reaches the same steps, and it refuses where the closed form does.
#[test]
fn tool_moves_agree_with_the_closed_form_over_the_workspace() {
    let general = Arm::new(load("profiles/rm101-urdf.toml"));
    let closed = Arm::new(Profile::rm101());
    let (mut same, mut both_refused) = (0, 0);
    for i in 0..=24 {
        for k in 0..=24 {
            let (x, z) = (-40.0 + 16.0 * i as f64, -200.0 + 16.0 * k as f64);
            let a = general.cartesian_move(&Steps::ZERO, x, z, Some(20.0));
            let b = closed.cartesian_move(&Steps::ZERO, x, z, Some(20.0));
            match (a, b) {
                (Ok(a), Ok(b)) => {
                    assert_eq!(a, b, "X={x} Z={z}");
                    same += 1;
                }
                (Err(a), Err(b)) => {
                    // The same reason: out of reach, or a joint's limit.
                    assert_eq!(
                        std::mem::discriminant(&a),
                        std::mem::discriminant(&b),
                        "X={x} Z={z}: {a} / {b}"
                    );
                    both_refused += 1;
                }
                (a, b) => panic!("X={x} Z={z}: the chain {a:?}, the closed form {b:?}"),
            }
        }
    }
    assert!(same > 200 && both_refused > 100, "{same} {both_refused}");
}

/// `move … waist=` gives the arm's bearing, which a first joint about +z
/// turns the other way: the check holds the bearing to the joint's limits
/// through the kinematics (here -0.5…2.5 rad, -28.6…143.2°, so bearing -100°
/// is joint 100°, inside, and bearing 100° is joint -100°, outside).
#[test]
fn a_moves_bearing_is_checked_as_its_first_joints_angle() {
    let d = crate::common::scratch("urdf", "bearing");
    let urdf = std::fs::read_to_string(Path::new(ROOT).join("tests/data/urdf/arm5.urdf")).unwrap();
    let lopsided = urdf.replacen(
        r#"<limit lower="-2.5" upper="2.5""#,
        r#"<limit lower="-0.5" upper="2.5""#,
        1,
    );
    assert_ne!(urdf, lopsided, "the first joint's limit is there to change");
    std::fs::write(d.join("arm5.urdf"), lopsided).unwrap();
    let toml = std::fs::read_to_string(Path::new(ROOT).join("tests/data/urdf/arm5.toml")).unwrap();
    std::fs::write(d.join("arm5.toml"), toml).unwrap();
    let check = |script: &str| {
        let f = d.join("s.arm");
        std::fs::write(&f, script).unwrap();
        let out = arm_bin()
            .args(["check", f.to_str().unwrap(), "--profile"])
            .arg(d.join("arm5.toml"))
            .output()
            .unwrap();
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).to_string(),
        )
    };
    let (code, err) = check("move dx=0 dz=0 waist=-100\n");
    assert_eq!(code, Some(0), "{err}");
    let (code, err) = check("move dx=0 dz=0 waist=100\n");
    assert_eq!(code, Some(65), "{err}");
    assert!(err.contains("base_yaw would go to -100.00°"), "{err}");
}
