//! Pictures of a run (issue 7): `arm plot`'s SVG and `arm run --html`'s page
//! for the search and grasp in the built-in world (the paper's case a), from
//! a finished run, against the run itself (with its trace kept). Recorded in
//! docs/performance.md.

use armscript::compile::Source;
use armscript::kinematics::Arm;
use armscript::plot::{self, Scene, View};
use armscript::profile::Profile;
use armscript::runtime::{self, RunOptions};
use armscript::world::default_world;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

const SCRIPT: &str = "scripts/search_and_grasp.arm";

fn pictures(c: &mut Criterion) {
    let text = std::fs::read_to_string(SCRIPT).expect("the script");
    let src = Source::new(SCRIPT, text.clone());
    let program = runtime::check(&src, &Profile::rm101()).expect("it compiles");
    let world = default_world();
    let arm = Arm::new(Profile::rm101());
    let r = runtime::run_sim(&program, Box::new(world.clone()), RunOptions::default());
    assert_eq!(r.held.as_deref(), Some("box"), "{:?}", r.error);
    c.bench_function("grasp case a: run, trace kept", |b| {
        b.iter(|| {
            runtime::run_sim(
                black_box(&program),
                Box::new(world.clone()),
                RunOptions::default(),
            )
        })
    });
    c.bench_function("grasp case a: plot SVG", |b| {
        b.iter(|| plot::svg(&arm, &world, black_box(&r), View::Both))
    });
    c.bench_function("grasp case a: replay page", |b| {
        b.iter(|| {
            let scene = Scene::new(&arm, &world, black_box(&r));
            plot::replay::html(&scene, &text, "case a", None)
        })
    });
}

criterion_group!(benches, pictures);
criterion_main!(benches);
