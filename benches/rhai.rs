//! Rhai costs: how long an endless loop runs before the sandbox stops it,
//! a call from `.arm` into Rhai, and a statement issued from Rhai.

use armscript::compile::Source;
use armscript::machine::sim::EmptyWorld;
use armscript::profile::Profile;
use armscript::runtime::{self, RunOptions};
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn program(text: &str) -> armscript::compile::instr::Program {
    match runtime::check(&Source::new("bench.arm", text), &Profile::rm101()) {
        Ok(p) => p,
        Err(e) => panic!("{}", e.message),
    }
}

fn go(p: &armscript::compile::instr::Program) -> runtime::RunResult {
    let opts = RunOptions {
        trace: false,
        ..RunOptions::default()
    };
    runtime::run_sim(p, Box::new(EmptyWorld::default()), opts)
}

fn benches(c: &mut Criterion) {
    let mut g = c.benchmark_group("rhai");
    g.sample_size(10);
    let endless = program("home\nrhai { loop { } }\n");
    g.bench_function("endless loop until stopped", |b| {
        b.iter(|| {
            let r = go(&endless);
            assert!(r.error.is_some());
            black_box(r)
        })
    });
    let calls = program("rhai { fn inc(x) { x + 1 } }\nlet s = 0\nrepeat 1000 { s = inc(s) }\n");
    g.bench_function("1000 calls from .arm", |b| b.iter(|| black_box(go(&calls))));
    let issued = program("home\nrhai { for i in 0..100 { arm(\"turn to=a\", #{ a: i % 2 }); } }\n");
    g.bench_function("100 statements issued from Rhai", |b| {
        b.iter(|| black_box(go(&issued)))
    });
    g.finish();
}

criterion_group!(rhai_benches, benches);
criterion_main!(rhai_benches);
