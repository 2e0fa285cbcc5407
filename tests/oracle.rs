//! The Python oracle (benches/oracle/line.py, the reference implementation
//! of docs/method.md's quantisation) plans Figures 7 and 9 step for step as
//! the real `arm run` does, at several increments (benches/oracle/run.sh,
//! its equality half). Skipped, saying so, where there is no python3 3.11+.

use std::process::Command;

#[test]
fn the_oracle_plans_the_figures_step_for_step_as_we_do() {
    let python = Command::new("python3")
        .args(["-c", "import tomllib"])
        .output();
    if !python.is_ok_and(|o| o.status.success()) {
        eprintln!("skipped: no python3 with tomllib (3.11+) here");
        return;
    }
    let out = Command::new("sh")
        .arg("benches/oracle/run.sh")
        .env("ARM", env!("CARGO_BIN_EXE_arm"))
        .env("ONLY_SAME", "1")
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("sh runs");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(text.matches("same: ").count(), 8, "{text}");
}
