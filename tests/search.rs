//! Guarded moves as searches (docs/language.md, "Guarded moves"): without a
//! bound a search goes to the edge of what the arm can do along its line;
//! with one, to the bound or the edge, whichever comes first. Nothing found
//! there is the `else` block, which starts at the edge, or a runtime error
//! that says where the search ended and why. An unguarded move still needs
//! a bound it can reach, refused before anything moves.

use armscript::compile::Source;
use armscript::diag::Code;
use armscript::machine::scripted::Scripted;
use armscript::profile::Profile;
use armscript::runtime::{self, RunOptions, RunResult};
use armscript::world::World;

fn checked(src: &str) -> Result<armscript::compile::instr::Program, armscript::diag::Error> {
    runtime::check(&Source::new("t.arm", src), &Profile::rm101())
}

/// Checked, and run on the scripted machine (its sensors never trip).
fn run_blind(src: &str) -> RunResult {
    let program = checked(src).expect("checks");
    runtime::run_on(&program, Box::new(Scripted::new()), RunOptions::default())
}

fn paper(case: &str) -> World {
    let path = format!("{}/scripts/worlds/{case}.toml", env!("CARGO_MANIFEST_DIR"));
    World::from_toml(&std::fs::read_to_string(path).expect("world")).expect("parses")
}

fn report(r: &RunResult, key: &str) -> f64 {
    let v = r.report.iter().find(|(k, _)| k == key);
    let v = v.unwrap_or_else(|| panic!("no `{key}` in {:?} ({:?})", r.report, r.error));
    v.1.to_string().parse().expect("a number")
}

#[test]
fn an_unbounded_search_that_finds_nothing_takes_its_else_at_the_edge() {
    let src = "move x=200 z=-40\nhmove z=-40 dx=5 until light -> h else {\n  report missed=1\n}\nreport n=h.increments x=pose.x\n";
    let r = run_blind(src);
    assert!(r.error.is_none(), "{:?}", r.error);
    assert_eq!(report(&r, "missed"), 1.0);
    // It went as far as the arm can: tens of increments, out near full reach.
    let n = report(&r, "n");
    assert_eq!(n as usize, r.trace.iter().filter(|t| t.line == 2).count());
    assert!(n > 20.0, "{n}");
    assert!(report(&r, "x") > 340.0);
    // The `else` starts at the edge: one increment more is refused by the check.
    let further =
        "move x=200 z=-40\nhmove z=-40 dx=5 until light else {\n  hmove dx=5 count=1\n}\n";
    let e = checked(further).expect_err("refused before anything moves");
    assert_eq!(e.phase.exit_code(), 65);
    assert_eq!(e.code, Code::Motion, "{}", e.message);
    assert!(e.message.contains("hmove dx=5 count=1"), "{}", e.message);
    // The same `else` going back is fine.
    checked("move x=200 z=-40\nhmove z=-40 dx=5 until light else {\n  hmove dx=-5 count=1\n}\n")
        .expect("checks");
}

#[test]
fn a_vertical_search_down_ends_at_a_limit_and_says_so() {
    let r = run_blind("move x=250 z=60\nvmove down dz=10 until light\n");
    let e = r.error.expect("nothing found: an error");
    assert_eq!(e.phase.exit_code(), 70);
    assert_eq!(e.code, Code::SearchFailed);
    let n = r.trace.iter().filter(|t| t.line == 2).count();
    assert!(
        e.message
            .contains("the search reached the shoulder's limit at Z=")
            && e.message.ends_with(&format!("after {n} increments")),
        "{}",
        e.message
    );
    assert!(
        e.help
            .as_deref()
            .unwrap_or("")
            .contains("outside its limits")
    );
}

#[test]
fn a_bound_past_the_edge_stops_at_the_object_when_it_is_nearer() {
    // Without `until` both are refused before anything moves.
    for (line, code) in [
        ("move x=200 z=-40\nhmove z=-40 dx=5 max=200", Code::Motion),
        ("move x=250 z=60\nvmove down dz=10 max=250", Code::Limit),
    ] {
        let e = checked(&format!("turn 10\n{line}\n")).expect_err("refused");
        assert_eq!((e.code, e.phase.exit_code()), (code, 65), "{}", e.message);
    }
    // With it, each stops at the box (case a: its near face 320 mm from the
    // waist axis, its top 184.5 mm above the floor).
    let src = "turn 10\nmove x=200 z=-40\nhmove z=-40 dx=5 max=200 until light -> face\nmove x=250 z=60\nvmove down dz=10 max=250 until light -> top\nreport face=face.tip_x top=top.beam_z found=face.found and top.found\n";
    let program = checked(src).expect("a search that may end early checks");
    let r = runtime::run_sim(&program, Box::new(paper("paper-a")), RunOptions::default());
    assert!(r.error.is_none(), "{:?}", r.error);
    assert!((report(&r, "face") - 320.0).abs() < 0.5, "{:?}", r.report);
    assert!((report(&r, "top") - 184.5).abs() < 0.5, "{:?}", r.report);
}

#[test]
fn an_unguarded_move_still_needs_a_bound() {
    let e = checked("hmove dx=5\n").expect_err("no bound");
    assert_eq!((e.code, e.phase.exit_code()), (Code::MissingParam, 65));
    // A search needs none; a search with two is still refused.
    checked("move x=200 z=-40\nhmove dx=5 until light else {}\n").expect("checks");
    let e = checked("hmove dx=5 count=2 max=5 until light\n").expect_err("two bounds");
    assert_eq!(e.code, Code::BadParam);
}

#[test]
fn the_cards_statements_run_as_written() {
    // The grasp of tests/data/ok/card.arm on the paper's case b: held.
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/ok/card.arm"
    ))
    .expect("card.arm");
    for stmt in [
        "hmove z=-10 dx=5 until light",
        "vmove up dz=2 until clear",
        "sweep step=0.8",
        "grip until touch",
    ] {
        assert!(text.contains(stmt), "{stmt}");
    }
    let program = checked(&text).expect("checks");
    let r = runtime::run_sim(&program, Box::new(paper("paper-b")), RunOptions::default());
    assert!(r.error.is_none(), "{:?}", r.error);
    assert_eq!(r.held.as_deref(), Some("box"));
    assert!((report(&r, "top") - 218.0).abs() < 2.0, "{:?}", r.report);
}
