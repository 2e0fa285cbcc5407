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

/// The sweep analysis alone, on the local sweep's profile in case a.
fn analysis(c: &mut Criterion) {
    use armscript::value::Value;
    let text = "home\nsweep from=-5 to=25 step=0.8 -> local\nreport p=local.profile\n";
    let profile = Profile::rm101();
    let program = run::check(&Source::new("s.arm", text), &profile).expect("it compiles");
    let r = run::run_sim(&program, Box::new(default_world()), opts());
    let Some((_, Value::List(points))) = r.report.first() else {
        panic!("no profile: {:?}", r.error)
    };
    // Back into the `range` maps the analysis takes.
    let readings: Vec<Value> = points
        .iter()
        .map(|p| match p {
            Value::Map(m) => Value::map([
                ("direction", m["angle"].clone()),
                ("distance", m["distance"].clone()),
                ("count", m["count"].clone()),
            ]),
            _ => Value::Nil,
        })
        .collect();
    let model = armscript::vm::sweep::SonarModel::new(&profile, 31.0);
    c.bench_function("sweep analysis: 38 readings, case a", |b| {
        b.iter(|| armscript::vm::sweep::analyse_with(black_box(readings.clone()), &model))
    });
}

criterion_group!(benches, grasp, analysis);
criterion_main!(benches);
