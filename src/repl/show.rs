//! How the REPL shows the arm: the pose after a statement, the full pose of
//! `:pose`, sensor readings and their changes. Plain text, no colour.

use crate::kinematics::{Pose, Steps};
use crate::machine::Sensors;
use crate::motion::host::Host;

/// A value rounded to two decimals without a `-0.00`, which reads as a sign error.
pub fn z(v: f64) -> f64 {
    (v * 100.0).round() / 100.0 + 0.0
}

/// One line: wrist X/Z and the joint angles and gripper.
pub fn pose_line(p: &Pose) -> String {
    format!(
        "X {:.2}  Z {:.2} mm   waist {:.2}°  shoulder {:.2}°  elbow {:.2}°  grip {:.1} mm",
        z(p.x),
        z(p.z),
        z(p.waist),
        z(p.shoulder),
        z(p.elbow),
        z(p.grip_mm)
    )
}

/// The six step counters, M1 … M6.
pub fn steps_line(c: &Steps) -> String {
    let parts: Vec<String> = c
        .iter()
        .enumerate()
        .map(|(i, n)| format!("M{} {n}", i + 1))
        .collect();
    parts.join("  ")
}

/// What follows a statement that moved (or could have moved) the arm.
pub fn after_motion(host: &Host) -> String {
    format!(
        "  {}\n  steps {}\n",
        pose_line(&host.pose()),
        steps_line(&host.counters)
    )
}

/// `:pose`: everything the host knows of where the arm is.
pub fn full_pose(host: &Host) -> String {
    let p = host.pose();
    let info = host.pose_info();
    format!(
        "  wrist    X {:.2}  Z {:.2} mm from the shoulder axis\n  joints   waist {:.2}°  shoulder {:.2}°  elbow {:.2}°  wrist pitch {:.2}°  hand {:.2}° from level\n  gripper  {:.1} mm open\n  steps    {}\n  fingers  tips {:.1} mm from the waist axis; upper beam {:.1} mm, lower beam {:.1} mm above the floor\n  host     speed {}, assumed air temperature {} °C, {} step commands sent\n",
        z(p.x),
        z(p.z),
        z(p.waist),
        z(p.shoulder),
        z(p.elbow),
        z(p.wrist),
        z(p.hand()),
        z(p.grip_mm),
        steps_line(&host.counters),
        info.tip_x,
        info.beam_z,
        info.lower_beam_z,
        host.speed,
        crate::value::fmt_num(host.temperature_c),
        host.commands
    )
}

/// The four fingertip sensors by the names scripts use for them.
pub fn sensor_states(s: &Sensors) -> [(&'static str, &'static str); 4] {
    let beam = |b: bool| if b { "blocked" } else { "clear" };
    let switch = |b: bool| if b { "closed" } else { "open" };
    [
        ("light_upper", beam(s.upper_blocked)),
        ("light_lower", beam(s.lower_blocked)),
        ("touch_left", switch(s.touch_left)),
        ("touch_right", switch(s.touch_right)),
    ]
}

/// `:sensors`.
pub fn sensors(s: &Sensors, held: Option<&str>) -> String {
    let mut out = String::new();
    for (name, state) in sensor_states(s) {
        out.push_str(&format!("  {name:<12} {state}\n"));
    }
    out.push_str(&format!(
        "  {:<12} {}\n",
        "holding",
        held.map_or("nothing".to_string(), |h| format!("`{h}`"))
    ));
    out
}

/// The sensors that differ between two readings, or `None`.
pub fn sensor_changes(before: &Sensors, after: &Sensors) -> Option<String> {
    let changes: Vec<String> = sensor_states(before)
        .iter()
        .zip(sensor_states(after))
        .filter(|(b, a)| b.1 != a.1)
        .map(|(b, a)| format!("{} {} (was {})", a.0, a.1, b.1))
        .collect();
    (!changes.is_empty()).then(|| format!("  sensors: {}\n", changes.join(", ")))
}

/// A ranging in one line: the waist's direction and the distance from the
/// waist axis (or no echo).
pub fn ranging(r: &crate::motion::results::Ranging) -> String {
    match r.echo {
        Some(e) => format!(
            "  range: waist {:.2}°: {:.1} mm from the waist axis (count {})\n",
            z(r.direction),
            e.distance,
            e.count
        ),
        None => format!("  range: waist {:.2}°: no echo\n", z(r.direction)),
    }
}

/// A sweep in one line: its arc, the nearest reading, and the fitted object
/// (direction, near-face distance, width, shape).
pub fn sweep(s: &crate::motion::results::SweepResult) -> String {
    let (a, b) = match (s.profile.first(), s.profile.last()) {
        (Some(a), Some(b)) => (a.direction, b.direction),
        _ => return "  sweep: no readings\n".into(),
    };
    let arc = format!(
        "  sweep {:.2}…{:.2}°, {} readings",
        z(a),
        z(b),
        s.profile.len()
    );
    let Some(f) = &s.fit else {
        return format!("{arc}: no echo\n");
    };
    let shape = match f.estimate.shape {
        crate::motion::sweep::Shape::Flat => "flat",
        crate::motion::sweep::Shape::Round => "round",
    };
    format!(
        "{arc}: a {shape} object {:.0} mm wide at {:.2}°, {:.1} mm (edges {:.2}…{:.2}°, centre {:.2}°)\n",
        f.estimate.width,
        z(f.estimate.direction),
        f.estimate.distance,
        z(f.left_edge),
        z(f.right_edge),
        z(f.centre)
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn changes_name_only_what_changed() {
        let a = Sensors::default();
        let b = Sensors {
            upper_blocked: true,
            touch_right: true,
            ..a
        };
        assert_eq!(sensor_changes(&a, &a), None);
        assert_eq!(
            sensor_changes(&a, &b).as_deref(),
            Some("  sensors: light_upper blocked (was clear), touch_right closed (was open)\n")
        );
    }

    #[test]
    fn no_negative_zero() {
        let p = Pose {
            waist: -0.0,
            shoulder: 45.0,
            elbow: 45.0,
            wrist: 0.0,
            x: 1.0,
            z: -0.0001,
            grip_mm: 80.0,
        };
        assert!(!pose_line(&p).contains("-0.00"), "{}", pose_line(&p));
    }
}
