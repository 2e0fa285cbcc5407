//! Acceleration planned by the host (docs/profile.md, "Motion"): on an arm
//! whose profile ramps (`firmware/board.toml`), the trace's rows climb from
//! the start rate to the script's speed and fall back, guarded moves run at
//! the start rate, and the estimate is the run's clock to the bit with the
//! ramps in it. The built-in RM-101 keeps the paper's stream (its goldens).

use armscript::compile::estimate;
use armscript::kinematics::Arm;
use armscript::machine::sim::EmptyWorld;
use armscript::profile::Profile;
use armscript::runtime::{self, RunOptions};
use std::path::Path;
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn board_profile() -> Profile {
    let text = std::fs::read_to_string(Path::new(ROOT).join("firmware/board.toml")).expect("read");
    Profile::from_toml(&text).expect("firmware/board.toml parses")
}

/// `arm run --trace -` of a shipped test script: its rows' speeds, one
/// run of rows per statement line.
fn traced_speeds(profile: Option<&str>, script: &str) -> Vec<(usize, u32)> {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_arm"));
    cmd.current_dir(ROOT).args(["run", "--trace", "-"]);
    if let Some(p) = profile {
        cmd.args(["--profile", p]);
    }
    let out = cmd.arg(script).output().expect("arm runs");
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let text = String::from_utf8(out.stdout).expect("utf-8");
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().expect("a header").split(',').collect();
    assert_eq!(&header[..2], ["line", "speed"]);
    lines
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            (f[0].parse().expect("line"), f[1].parse().expect("speed"))
        })
        .collect()
}

#[test]
fn the_trace_shows_a_ramp_up_and_down() {
    let rows = traced_speeds(Some("firmware/board.toml"), "tests/data/time/ptp.arm");
    // `turn 30` (line 3): one ramp of 750 waist steps (0.04° a step).
    let turn: Vec<u32> = rows.iter().filter(|r| r.0 == 3).map(|r| r.1).collect();
    assert_eq!(
        turn,
        [3, 4, 5, 6, 7, 8, 9, 10, 9, 8, 7, 6, 5, 4, 3],
        "{rows:?}"
    );
    // The paper's arm: one command a statement, all at speed 10.
    let paper = traced_speeds(None, "tests/data/time/ptp.arm");
    assert!(paper.iter().all(|r| r.1 == 10), "{paper:?}");
    assert_eq!(paper.iter().filter(|r| r.0 == 3).count(), 1);
    assert!(
        rows.len() > 5 * paper.len(),
        "{} vs {}",
        rows.len(),
        paper.len()
    );
}

#[test]
fn a_line_carries_its_speed_across_its_increments() {
    let rows = traced_speeds(Some("firmware/board.toml"), "tests/data/time/lines.arm");
    let paper = traced_speeds(None, "tests/data/time/lines.arm");
    // Every straight move: rising to 10 once and falling once, not a ramp
    // an increment (the paper's trace has a row an increment).
    for line in [6usize, 7, 8] {
        let s: Vec<u32> = rows.iter().filter(|r| r.0 == line).map(|r| r.1).collect();
        let n = paper.iter().filter(|r| r.0 == line).count();
        assert!(n >= 3, "line {line}: {n} increments");
        assert_eq!(s.first(), Some(&3), "line {line}: {s:?}");
        assert_eq!(s.last(), Some(&3), "line {line}: {s:?}");
        let turns = s.windows(2).filter(|w| w[0] > w[1]).count();
        let peak = s.iter().position(|&v| v == *s.iter().max().expect("rows"));
        let rising = s[..=peak.expect("a peak")].windows(2).all(|w| w[0] <= w[1]);
        assert!(rising && turns > 0, "line {line}: {s:?}");
        let falling = s[peak.expect("a peak")..].windows(2).all(|w| w[0] >= w[1]);
        assert!(
            falling,
            "line {line}: one ramp, not a ramp an increment: {s:?}"
        );
    }
}

#[test]
fn guarded_moves_run_at_the_start_rate_with_a_note() {
    let out = Command::new(env!("CARGO_BIN_EXE_arm"))
        .current_dir(ROOT)
        .args(["run", "--trace", "-", "--profile", "firmware/board.toml"])
        .arg("tests/data/time/search.arm")
        .output()
        .expect("arm runs");
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    let text = String::from_utf8_lossy(&out.stdout);
    let search: Vec<&str> = text.lines().filter(|l| l.starts_with("7,")).collect();
    assert!(!search.is_empty(), "{text}");
    assert!(search.iter().all(|l| l.starts_with("7,3,")), "{search:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("note: guarded moves ran at speed 3, not 10"),
        "{err}"
    );
}

/// The speeds of a statement line's rows.
fn speeds_of(rows: &[(usize, u32)], line: usize) -> Vec<u32> {
    rows.iter().filter(|r| r.0 == line).map(|r| r.1).collect()
}

#[test]
fn the_speed_is_carried_across_statements_where_no_motor_turns_back() {
    let rows = traced_speeds(Some("firmware/board.toml"), "tests/data/time/carry.arm");
    // `turn 10`, `turn 20`, (a `let`), `turn w + 5`: one ramp over three
    // statements, no dip to the start rate at either junction.
    let (a, b, c) = (
        speeds_of(&rows, 5),
        speeds_of(&rows, 6),
        speeds_of(&rows, 8),
    );
    assert_eq!(a, [3, 4, 5, 6, 7, 8, 9, 10], "{rows:?}");
    assert_eq!(b, [10], "{rows:?}");
    assert_eq!(c, [10, 9, 8, 7, 6, 5, 4, 3], "{rows:?}");
    // `turn 20` turns the waist back: at rest on both sides of it.
    let back = speeds_of(&rows, 9);
    assert_eq!((back[0], *back.last().expect("rows")), (3, 3), "{back:?}");
    // A print between two turns the same way: at rest on both sides.
    let after = speeds_of(&rows, 11);
    assert_eq!(after.first(), Some(&3), "{after:?}");
    // The paper's arm: as before, one command a statement at speed 10.
    let paper = traced_speeds(None, "tests/data/time/carry.arm");
    assert!(paper.iter().all(|r| r.1 == 10), "{paper:?}");
    assert_eq!(speeds_of(&paper, 6), [10]);
}

#[test]
fn a_search_between_two_motions_brings_the_arm_to_rest() {
    let rows = traced_speeds(
        Some("firmware/board.toml"),
        "tests/data/time/carry_search.arm",
    );
    // `turn -20` into `turn -10`: carried.
    assert_eq!(speeds_of(&rows, 6).last(), Some(&10), "{rows:?}");
    assert_eq!(speeds_of(&rows, 7).first(), Some(&10), "{rows:?}");
    // `turn -10` ends at rest before the search, `turn 0` starts from rest.
    assert_eq!(speeds_of(&rows, 7).last(), Some(&3), "{rows:?}");
    let search = speeds_of(&rows, 8);
    assert!(
        !search.is_empty() && search.iter().all(|&s| s == 3),
        "{search:?}"
    );
    assert_eq!(speeds_of(&rows, 11).first(), Some(&3), "{rows:?}");
}

/// With the ramps on, the estimate of every script whose motions the check
/// knows is the run's clock to the bit, and more than without them.
#[test]
fn the_estimate_is_the_runs_time_with_ramps_on() {
    let board = board_profile();
    let mut compared = vec![];
    for name in [
        "ptp",
        "lines",
        "loop",
        "procedure",
        "speed",
        "wait",
        "carry",
    ] {
        let path = Path::new(ROOT).join(format!("tests/data/time/{name}.arm"));
        let text = std::fs::read_to_string(&path).expect("read");
        let src = armscript::compile::Source::new(format!("{name}.arm"), &text)
            .with_dir(path.parent().expect("a folder"));
        let mut times = vec![];
        for profile in [board.clone(), Profile::rm101()] {
            let program = runtime::check(&src, &profile).expect("checks");
            let e = estimate::of_run(&program, &Arm::new(profile.clone())).expect("estimates");
            let r = runtime::run_sim(
                &program,
                Box::new(EmptyWorld::default()),
                RunOptions {
                    profile,
                    ..RunOptions::default()
                },
            );
            assert!(r.error.is_none(), "{name}: {:?}", r.error);
            assert!(e.unknown_most == 0 && !e.at_most() && !e.open, "{name}");
            assert_eq!(
                r.duration_s(),
                e.total,
                "{name}: the run's clock and the estimate"
            );
            times.push(e.total);
        }
        assert!(
            times[0] > times[1],
            "{name}: the ramps take time: {times:?}"
        );
        compared.push(name);
    }
    assert_eq!(compared.len(), 7);
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig { cases: 150, ..Default::default() })]

    /// The generated programs of `tests/check_vs_run.rs` on the ramping
    /// arm: the estimate is the run's clock where it knows every motion.
    #[test]
    fn generated_programs_take_the_time_estimated_with_ramps(
        text in crate::check_vs_run::program()
    ) {
        crate::time::timed_like_the_run_on(&text, board_profile())?;
    }
}
