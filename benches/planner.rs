//! Straight-line increments planned per second: the paper's method (3.5)-(3.13)
//! on the RM-101 profile, streamed (nothing is stored per increment).
//! For callgrind, `PLAN_COST=h:N` (or `v:N`) plans that line N times and
//! exits, so instructions per increment are the difference of two counts
//! over the difference of their increments (docs/performance.md);
//! `hf:N` and `vf:N` move the line 1 µm each time, so that no angle
//! repeats (libm's answers are remembered by the argument). The lines are
//! planned as the motion layer plans them, into a slice of steps
//! (`LinePlan::fill`); `hi:N` and `vi:N` (and the benches named "by
//! next") take the increments one at a time from the iterator instead.

use armscript::kinematics::line::{Axis, Extent, LineSpec};
use armscript::kinematics::{Arm, JointTarget, Steps};
use armscript::profile::Profile;
use criterion::{Criterion, Throughput, criterion_group};
use std::hint::black_box;

fn start(arm: &Arm, shoulder: f64, elbow: f64) -> Steps {
    let t = JointTarget::KEEP.set(1, shoulder).set(2, elbow);
    arm.joint_move(&Steps::ZERO, &t)
        .expect("start pose is reachable")
}

/// Figure 7's line (Zc = -10 mm, X from 201 mm in 190 increments of 0.5 mm)
/// or Figure 9's (Xc = 250 mm, Z down from 23 mm in 210).
fn case(arm: &Arm, which: &str) -> (Steps, LineSpec) {
    match which {
        "h" => (
            start(arm, 41.0, 111.32),
            LineSpec {
                axis: Axis::Horizontal,
                at: -10.0,
                d: 0.5,
                extent: Extent::Count(190),
            },
        ),
        "v" => (
            start(arm, 41.92, 89.48),
            LineSpec {
                axis: Axis::Vertical,
                at: 250.0,
                d: -0.5,
                extent: Extent::Count(210),
            },
        ),
        other => panic!("no case {other}"),
    }
}

/// Plans the whole line into `out` (as the motion layer does), giving
/// its last counters.
fn plan(arm: &Arm, from: &Steps, spec: LineSpec, out: &mut [Steps]) -> Steps {
    let mut line = arm.line(from, spec).expect("plans");
    let (n, err) = line.fill(out);
    assert!(
        err.is_none() && n < out.len(),
        "reachable, and room for all"
    );
    line.counters()
}

/// Plans the whole line one increment at a time, giving its last counters.
fn plan_by_next(arm: &Arm, from: &Steps, spec: LineSpec) -> Steps {
    let mut last = Steps::ZERO;
    for inc in arm.line(from, spec).expect("plans") {
        last = inc.expect("reachable").counters;
    }
    last
}

fn bench(c: &mut Criterion) {
    let arm = Arm::new(Profile::rm101());
    let mut g = c.benchmark_group("planner");
    let mut out = vec![Steps::ZERO; 256];
    for (which, name) in [("h", "horizontal increments"), ("v", "vertical increments")] {
        let (from, spec) = case(&arm, which);
        let n = arm.line(&from, spec).expect("plans").count() as u64;
        g.throughput(Throughput::Elements(n));
        g.bench_function(name, |b| {
            b.iter(|| plan(&arm, black_box(&from), black_box(spec), &mut out))
        });
        g.bench_function(format!("{name} by next"), |b| {
            b.iter(|| plan_by_next(&arm, black_box(&from), black_box(spec)))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);

fn main() {
    if let Ok(cost) = std::env::var("PLAN_COST") {
        let (which, n) = cost.split_once(':').expect("PLAN_COST=h:N");
        let n: u64 = n.parse().expect("a count");
        let arm = Arm::new(Profile::rm101());
        let (fresh, which) = match which.strip_suffix('f') {
            Some(w) => (true, w),
            None => (false, which),
        };
        let (by_next, which) = match which.strip_suffix('i') {
            Some(w) => (true, w),
            None => (false, which),
        };
        let (from, spec) = case(&arm, which);
        let mut last = Steps::ZERO;
        let mut out = vec![Steps::ZERO; 256];
        for i in 0..n {
            let mut spec = spec;
            if fresh {
                spec.at += (i % 500) as f64 * 1e-3;
            }
            last = if by_next {
                plan_by_next(&arm, black_box(&from), black_box(spec))
            } else {
                plan(&arm, black_box(&from), black_box(spec), &mut out)
            };
        }
        println!("{cost}: {last:?}");
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
