//! `arm run` on the simulator takes the check's collision answers (the
//! real binary's path: `cli::open` hands them to the simulator through
//! `Sim::take_clear`). Without them the run's simulator asks its world's
//! fast path at least once for every step command it makes (`Sim::step`
//! asks before it moves), so a run that asks far fewer questions than it
//! makes commands took them. `ARM_SIM_STATS` makes `arm run` print both
//! counts on standard error.

use crate::common::scratch;
use std::process::Command;

/// The questions and the step commands `arm run` says its simulator had.
fn asked(script: &str, test: &str) -> (i64, i64) {
    let d = scratch("answers", test);
    let file = d.join("s.arm");
    std::fs::write(&file, script).expect("the script is written");
    let out = Command::new(env!("CARGO_BIN_EXE_arm"))
        .args(["run", "-q"])
        .arg(&file)
        .env("ARM_SIM_STATS", "1")
        .output()
        .expect("arm runs");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    let line = err
        .lines()
        .find_map(|l| l.strip_prefix("arm: the simulator asked its world "))
        .unwrap_or_else(|| panic!("no counts in {err:?}"));
    let words: Vec<&str> = line.split(' ').collect();
    let n = |i: usize| -> i64 { words[i].parse().unwrap_or_else(|_| panic!("{line}")) };
    // "Q questions for C step commands"
    (n(0), n(3))
}

/// The three cases, each with a line of `n` increments: Figures 7 and 9,
/// and a loop whose later passes (which the check stopped following once
/// its state repeated) find the first pass's answers.
fn script(case: &str, n: u32) -> String {
    match case {
        "fig7" => format!(
            "home\nturn -30\njoints shoulder=41 elbow=111.32\nhmove z=-10 dx=0.5 count={n}\n"
        ),
        "fig9" => format!(
            "home\nturn -30\njoints shoulder=41.92 elbow=89.48\nvmove down dz=0.5 x=250 count={n}\n"
        ),
        _ => format!(
            "repeat 5 {{\n  home\n  turn -30\n  joints shoulder=41 elbow=111.32\n  \
             hmove z=-10 dx=0.5 count={n}\n}}\n"
        ),
    }
}

/// The joint moves before a line ask their world in parts (the check did
/// not find them clear whole either), so the guard is the line's own
/// increments: from 20 to 190 of them, the commands grow by 170 a line
/// and, without the answers, the questions by at least as many.
#[test]
fn arm_run_takes_the_checks_collision_answers() {
    for case in ["fig7", "fig9", "loop"] {
        let (q_short, c_short) = asked(&script(case, 20), &format!("{case}-20"));
        let (q_long, c_long) = asked(&script(case, 190), &format!("{case}-190"));
        let (questions, commands) = (q_long - q_short, c_long - c_short);
        assert!(commands >= 170, "{case}: {commands} commands more");
        assert!(
            questions * 10 < commands,
            "{case}: {questions} questions more for {commands} commands more"
        );
    }
}
