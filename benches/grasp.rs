//! The whole search and grasp in simulation (issue 3, point 7): the paper's
//! ten steps of `scripts/search_and_grasp.arm` on the built-in world (the
//! paper's case a), as one in-process run, and with the compile included.
//! Target: under 1 ms a grasp. Recorded in docs/performance.md.

use armscript::compile::Source;
use armscript::profile::Profile;
use armscript::run::{self, RunOptions};
use armscript::world::default_world;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

const SCRIPT: &str = "scripts/search_and_grasp.arm";

fn opts() -> RunOptions {
    RunOptions {
        trace: false,
        ..RunOptions::default()
    }
}

fn grasp(c: &mut Criterion) {
    let text = std::fs::read_to_string(SCRIPT).expect("the script");
    let profile = Profile::rm101();
    let src = Source::new(SCRIPT, text);
    let program = run::check(&src, &profile).expect("it compiles");
    let world = default_world();
    let r = run::run_sim(&program, Box::new(world.clone()), opts());
    assert_eq!(r.held.as_deref(), Some("box"), "{:?}", r.error);
    c.bench_function("grasp case a: run", |b| {
        b.iter(|| run::run_sim(black_box(&program), Box::new(world.clone()), opts()))
    });
    c.bench_function("grasp case a: compile and run", |b| {
        b.iter(|| {
            let p = run::check(black_box(&src), &profile).expect("it compiles");
            run::run_sim(&p, Box::new(world.clone()), opts())
        })
    });
}

criterion_group!(benches, grasp);
criterion_main!(benches);
