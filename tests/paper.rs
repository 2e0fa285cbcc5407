//! The paper's tables, reproduced through the whole pipeline (script →
//! compiler → VM → simulator → trace): Figure 7 row for row with every step
//! field, and the angle, X and Z columns of Figure 9 (method.md §3).

use armscript::compile::Source;
use armscript::profile::{Profile, WristTracking};
use armscript::run::{self, RunOptions};
use armscript::vm::host::TraceRow;

fn trace(script: &str, profile: Profile) -> Vec<TraceRow> {
    let path = format!("{}/scripts/{script}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("script exists");
    let program = run::check(&Source::new(path, text), &profile).expect("compiles");
    let r = run::run_sim(
        &program,
        Box::new(armscript::world::World::default()),
        RunOptions {
            profile,
            ..RunOptions::default()
        },
    );
    assert!(r.error.is_none(), "{:?}", r.error);
    // The scripts first turn away from the built-in world's box (the paper's
    // case a, 10° right); the figures start after that turn.
    r.trace
        .into_iter()
        .skip_while(|row| row.steps[1..] == [0; 5])
        .collect()
}

/// Figure 7 as printed: steps (M2..M6), theta2, theta3, X, Z.
const FIGURE7: [([i64; 5], f64, f64, f64, f64); 11] = [
    ([-100, -829, -1406, 1406, 0], 41.00, 111.32, 201.46, -10.03),
    ([-13, 26, 31, -31, 0], 40.48, 109.24, 206.47, -9.97),
    ([-14, 26, 30, -30, 0], 39.92, 107.16, 211.42, -9.98),
    ([-14, 25, 29, -29, 0], 39.36, 105.16, 216.12, -9.98),
    ([-15, 26, 30, -30, 0], 38.76, 103.08, 220.96, -9.97),
    ([-16, 26, 29, -29, 0], 38.12, 101.00, 225.72, -10.05),
    ([-17, 28, 31, -31, 0], 37.44, 98.76, 230.79, -10.01),
    ([-17, 27, 30, -30, 0], 36.76, 96.60, 235.59, -10.00),
    ([-18, 28, 30, -30, 0], 36.04, 94.36, 240.50, -9.98),
    ([-19, 29, 31, -31, 0], 35.28, 92.04, 245.49, -9.94),
    ([-20, 29, 30, -30, 0], 34.48, 89.72, 250.39, -10.01),
];

/// Figure 9's reference columns: theta2, theta3, Z, X (its step column is not
/// self-consistent; method.md says to trust the angles).
const FIGURE9: [(f64, f64, f64, f64); 12] = [
    (41.92, 89.48, 22.92, 250.04),
    (39.80, 89.80, 13.12, 250.08),
    (37.60, 89.96, 3.25, 250.06),
    (35.32, 89.96, -6.70, 249.99),
    (33.00, 89.72, -16.47, 250.04),
    (30.60, 89.32, -26.39, 250.03),
    (28.16, 88.76, -36.30, 249.96),
    (25.68, 87.96, -46.12, 250.02),
    (23.16, 87.00, -55.97, 250.01),
    (20.60, 85.88, -65.89, 249.94),
    (18.00, 84.52, -75.78, 249.98),
    (15.36, 83.00, -85.75, 249.92),
];

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol + 1e-9
}

#[test]
fn figure7_row_for_row() {
    let rows = trace("figure7.arm", Profile::rm101());
    assert_eq!(rows.len(), FIGURE7.len());
    for (i, (r, (steps, t2, t3, x, z))) in rows.iter().zip(FIGURE7).enumerate() {
        assert_eq!(r.speed, 10, "row {i}: the paper's first field");
        assert_eq!(r.steps[0], 0, "row {i}: no waist motion");
        assert_eq!(&r.steps[1..], &steps[..], "row {i}: step counts");
        assert!(
            close(r.pose.shoulder, t2, 0.005),
            "row {i}: theta2 {}",
            r.pose.shoulder
        );
        assert!(
            close(r.pose.elbow, t3, 0.005),
            "row {i}: theta3 {}",
            r.pose.elbow
        );
        assert!(close(r.pose.x, x, 0.005), "row {i}: X {} vs {x}", r.pose.x);
        assert!(close(r.pose.z, z, 0.005), "row {i}: Z {} vs {z}", r.pose.z);
    }
}

#[test]
fn figure9_angles_x_and_z() {
    let rows = trace("figure9.arm", Profile::rm101());
    assert_eq!(rows.len(), FIGURE9.len());
    // The first row, the point-to-point move from home, is self-consistent in the paper.
    assert_eq!(rows[0].steps, [0, -77, -556, -951, 951, 0]);
    for (i, (r, (t2, t3, z, x))) in rows.iter().zip(FIGURE9).enumerate() {
        assert!(
            close(r.pose.shoulder, t2, 0.005),
            "row {i}: theta2 {}",
            r.pose.shoulder
        );
        assert!(
            close(r.pose.elbow, t3, 0.005),
            "row {i}: theta3 {}",
            r.pose.elbow
        );
        // 0.01 mm: the paper printed 250.08 where double precision gives 250.0748.
        assert!(close(r.pose.x, x, 0.01), "row {i}: X {} vs {x}", r.pose.x);
        assert!(close(r.pose.z, z, 0.01), "row {i}: Z {} vs {z}", r.pose.z);
    }
}

#[test]
fn absolute_wrist_tracking_does_not_drift() {
    let mut p = Profile::rm101();
    p.straight.wrist = WristTracking::Absolute;
    let rows = trace("figure7.arm", p);
    let last = rows.last().expect("rows");
    let wrist_steps: i64 = rows.iter().map(|r| r.steps[3]).sum();
    // The hand stays level within half a wrist step at every row...
    for r in &rows {
        assert!(r.pose.hand().abs() <= 0.025 + 1e-9, "{}", r.pose.hand());
    }
    // ...where the paper's per-increment rounding drifts by more (0.04° at row 8).
    let paper = trace("figure7.arm", Profile::rm101());
    let drift = paper
        .iter()
        .map(|r| r.pose.hand().abs())
        .fold(0.0, f64::max);
    assert!(drift > 0.035, "per-increment drift {drift}");
    assert_eq!(
        wrist_steps,
        ((last.pose.shoulder - last.pose.elbow) / 0.05).round() as i64
    );
}
