//! A whole simulated run per straight-line increment (issue 26, item 1):
//! Figure 7's and Figure 9's lines in 0.5 mm increments in the built-in world
//! (the paper's case a), checked with the world as `arm run` checks it, then
//! run on the simulator with the trace off. Criterion times the whole run;
//! for callgrind, `RUN_COST=fig7:190` (or `fig9:N`) runs that case once and
//! exits, so instructions per increment are the difference of two counts
//! over the difference of their increments (docs/performance.md).
//! `RUN_WARM=N` runs the case at N increments first, uncounted by the
//! difference as long as both counts warm alike: the planner's trig
//! entries are made as a line first asks for them, once a process, so a
//! cold difference also counts the entries the longer line makes.

use armscript::compile::Source;
use armscript::profile::Profile;
use armscript::runtime::{self, RunOptions};
use armscript::world::default_world;
use criterion::{Criterion, Throughput, criterion_group};
use std::hint::black_box;
use std::rc::Rc;

/// The figure's script with its line cut into `n` increments of 0.5 mm.
fn script(fig: &str, n: u64) -> String {
    match fig {
        "fig7" => format!(
            "home\nturn -30\njoints shoulder=41 elbow=111.32\nhmove z=-10 dx=0.5 count={n}\n"
        ),
        "fig9" => format!(
            "home\nturn -30\njoints shoulder=41.92 elbow=89.48\nvmove down dz=0.5 x=250 count={n}\n"
        ),
        other => panic!("no case {other}"),
    }
}

/// The whole run, as `arm run` does it: the check in the world, then the run.
fn whole(src: &Source, profile: &Profile) -> RunResultSummary {
    let world = default_world();
    let shared = Rc::new(world.clone());
    let program = runtime::check_run_in(
        src,
        profile,
        Some(armscript::kinematics::Steps::ZERO),
        &[],
        Some(shared),
    )
    .expect("it checks");
    let opts = RunOptions {
        trace: false,
        ..RunOptions::default()
    };
    let r = runtime::run_sim(&program, Box::new(world), opts);
    assert!(r.error.is_none(), "{:?}", r.error);
    RunResultSummary(r.made)
}

struct RunResultSummary(u64);

fn bench(c: &mut Criterion) {
    let profile = Profile::rm101();
    let mut g = c.benchmark_group("run");
    for (fig, n) in [("fig7", 190u64), ("fig9", 210)] {
        let src = Source::new("s.arm", script(fig, n));
        g.throughput(Throughput::Elements(n));
        g.bench_function(format!("{fig}: check and run, {n} increments"), |b| {
            b.iter(|| whole(black_box(&src), &profile))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);

fn main() {
    if let Ok(case) = std::env::var("RUN_COST") {
        let (fig, n) = case.split_once(':').expect("RUN_COST=fig7:190");
        let n: u64 = n.parse().expect("a count");
        let profile = Profile::rm101();
        if let Ok(warm) = std::env::var("RUN_WARM") {
            let warm: u64 = warm.parse().expect("RUN_WARM=N, a count");
            black_box(whole(&Source::new("w.arm", script(fig, warm)), &profile));
        }
        let src = Source::new("s.arm", script(fig, n));
        let r = whole(&src, &profile);
        println!("{case}: {} step commands", r.0);
        return;
    }
    benches();
    criterion::Criterion::default()
        .configure_from_args()
        .final_summary();
}
