//! The whole search and grasp in simulation (issue 3, point 7): the paper's
//! ten steps of `scripts/search_and_grasp.arm` on the built-in world (the
//! paper's case a), as one in-process run, and with the compile included.
//! Target: under 1 ms a grasp. Recorded in docs/performance.md.

use armscript::compile::Source;
use armscript::motion::results::{Echo, Ranging};
use armscript::profile::Profile;
use armscript::runtime::{self, RunOptions};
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
    let program = runtime::check(&src, &profile).expect("it compiles");
    let world = default_world();
    let r = runtime::run_sim(&program, Box::new(world.clone()), opts());
    assert_eq!(r.held.as_deref(), Some("box"), "{:?}", r.error);
    c.bench_function("grasp case a: run", |b| {
        b.iter(|| runtime::run_sim(black_box(&program), Box::new(world.clone()), opts()))
    });
    c.bench_function("grasp case a: compile and run", |b| {
        b.iter(|| {
            let p = runtime::check(black_box(&src), &profile).expect("it compiles");
            runtime::run_sim(&p, Box::new(world.clone()), opts())
        })
    });
}

/// The sweep analysis alone, on the local sweep's profile in case a.
fn analysis(c: &mut Criterion) {
    use armscript::value::Value;
    let text = "home\nsweep from=-5 to=25 step=0.8 -> local\nreport p=local.profile\n";
    let profile = Profile::rm101();
    let program = runtime::check(&Source::new("s.arm", text), &profile).expect("it compiles");
    let r = runtime::run_sim(&program, Box::new(default_world()), opts());
    let Some((_, Value::List(points))) = r.report.first() else {
        panic!("no profile: {:?}", r.error)
    };
    // Back into the `range` maps the analysis takes.
    let readings: Vec<Ranging> = points
        .iter()
        .map(|p| {
            let num = |k: &str| match p {
                Value::Map(m) => match m.get(k) {
                    Some(Value::Num(n)) => Some(*n),
                    _ => None,
                },
                _ => None,
            };
            Ranging {
                direction: num("angle").unwrap_or(0.0),
                echo: num("distance").map(|d| Echo {
                    count: num("count").unwrap_or(0.0) as u32,
                    sensor_mm: d - profile.geometry.sonar_forward_mm,
                    distance: d,
                }),
            }
        })
        .collect();
    let model = armscript::motion::sweep::SonarModel::new(&profile, 31.0);
    c.bench_function("sweep analysis: 38 readings, case a", |b| {
        b.iter(|| armscript::motion::sweep::analyse_with(black_box(readings.clone()), &model))
    });
}

criterion_group!(benches, grasp, analysis);
criterion_main!(benches);
