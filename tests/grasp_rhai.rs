//! The Rhai variant of the grasp (`scripts/search_and_grasp_rhai.arm`, its
//! edges found by `scripts/lib/edges.rhai`) on the paper's worlds and cans:
//! within the same bounds as the plain program, and the object held.

use armscript::compile::Source;
use armscript::profile::Profile;
use armscript::runtime::{self, RunOptions, RunResult};
use armscript::world::World;

fn run(script: &str, world: &str) -> (RunResult, World) {
    let root = env!("CARGO_MANIFEST_DIR");
    let path = format!("{root}/scripts/{script}");
    let text = std::fs::read_to_string(&path).expect("script exists");
    let src = Source::new(path, text).with_dir(format!("{root}/scripts"));
    let program = runtime::check(&src, &Profile::rm101()).expect("compiles");
    let w = World::from_toml(
        &std::fs::read_to_string(format!("{root}/scripts/worlds/{world}.toml")).expect("world"),
    )
    .expect("valid world");
    (
        runtime::run_sim(&program, Box::new(w.clone()), RunOptions::default()),
        w,
    )
}

fn report(r: &RunResult, key: &str) -> f64 {
    match r.report.iter().find(|(k, _)| k == key) {
        Some((_, armscript::value::Value::Num(n))) => *n,
        other => panic!("no number `{key}`: {other:?} (error {:?})", r.error),
    }
}

#[test]
fn the_rhai_grasp_meets_the_plain_programs_bounds() {
    for (world, top_tol) in [
        ("paper-a", 2.0),
        ("paper-b", 2.0),
        ("paper-c", 2.0),
        ("can-53", 1.0),
        ("can-74", 1.0),
    ] {
        let (r, w) = run("search_and_grasp_rhai.arm", world);
        assert!(r.error.is_none(), "{world}: {:?}", r.error);
        let o = &w.objects[0];
        assert_eq!(r.held.as_deref(), Some(o.name.as_str()), "{world}: held");
        let d = report(&r, "distance") - o.distance_mm;
        let a = report(&r, "direction") - o.direction_deg;
        let t = report(&r, "top") - o.top_mm();
        assert!(d.abs() <= 2.0, "{world}: distance off by {d}");
        assert!(a.abs() <= 0.8, "{world}: direction off by {a}");
        assert!(t.abs() <= top_tol, "{world}: top off by {t}");
        // As good as the plain program: the same top, and the same held object.
        let (plain, _) = run("search_and_grasp.arm", world);
        assert_eq!(plain.held, r.held, "{world}");
        assert!(
            (report(&plain, "top") - report(&r, "top")).abs() <= top_tol,
            "{world}"
        );
    }
}
