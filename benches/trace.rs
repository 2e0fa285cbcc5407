//! The trace CSV (issue 15): a row formatted with `format!("{:.4}")` (the
//! old `TraceRow::csv`) against `TraceRow::push_csv` (itoa and a fixed
//! four-decimal formatter), over the rows of the search and grasp in the
//! built-in world. Recorded in docs/performance.md.

use armscript::compile::Source;
use armscript::profile::Profile;
use armscript::runtime::{self, RunOptions};
use armscript::world::default_world;
use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;

fn trace(c: &mut Criterion) {
    let text = std::fs::read_to_string("scripts/search_and_grasp.arm").expect("the script");
    let src = Source::new("search_and_grasp.arm", text);
    let program = runtime::check(&src, &Profile::rm101()).expect("it compiles");
    let r = runtime::run_sim(&program, Box::new(default_world()), RunOptions::default());
    let rows = r.trace;
    assert!(!rows.is_empty());
    let mut g = c.benchmark_group(format!("trace CSV, {} rows", rows.len()));
    g.bench_function("format! {:.4}", |b| {
        b.iter(|| {
            let mut s = String::with_capacity(rows.len() * 80);
            for r in black_box(&rows) {
                s.push_str(&r.csv());
                s.push('\n');
            }
            s
        })
    });
    g.bench_function("push_csv", |b| {
        b.iter(|| {
            let mut s = String::with_capacity(rows.len() * 80);
            for r in black_box(&rows) {
                r.push_csv(&mut s);
            }
            s
        })
    });
    g.finish();
}

criterion_group!(benches, trace);
criterion_main!(benches);
