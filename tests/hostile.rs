//! The hostile corpus (`tests/data/hostile/cases.toml`): every case runs
//! the `arm` binary with a time limit and an address-space limit and must
//! end with its exit code, never a panic (101), an abort (134) or a hang.
//! Cases that need the file system at test time (a FIFO, a file too large
//! to keep in the repository) are the tests below the corpus.

use crate::common::scratch;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[derive(serde::Deserialize)]
struct Cases {
    case: Vec<Case>,
}

#[derive(serde::Deserialize)]
struct Case {
    file: Option<String>,
    args: Vec<String>,
    exit: i32,
    #[serde(default)]
    time: Option<String>,
}

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/hostile")
}

/// What a run of `arm` did: its exit code (None: killed at the time
/// limit, or by a signal), stderr, and how long it took.
struct Ran {
    code: Option<i32>,
    stderr: String,
    took: Duration,
}

/// Run `arm ARGS` in `cwd` under a 1 GiB address-space limit (`ulimit -v`),
/// killed after `limit`.
fn run_arm(cwd: &Path, args: &[String], limit: Duration) -> Ran {
    let began = Instant::now();
    let mut child = Command::new("sh")
        .arg("-c")
        .arg("ulimit -v 1048576; exec \"$0\" \"$@\"")
        .arg(env!("CARGO_BIN_EXE_arm"))
        .args(args)
        .current_dir(cwd)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("arm starts");
    let mut err = child.stderr.take().expect("stderr is piped");
    let reader = std::thread::spawn(move || {
        let mut s = Vec::new();
        let _ = err.read_to_end(&mut s);
        s
    });
    let code = loop {
        if let Some(status) = child.try_wait().expect("wait") {
            break status.code();
        }
        if began.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let took = began.elapsed();
    let stderr = String::from_utf8_lossy(&reader.join().unwrap_or_default()).into_owned();
    Ran { code, stderr, took }
}

fn no_crash(what: &str, r: &Ran) {
    assert!(
        !r.stderr.contains("panicked") && !r.stderr.contains("overflowed its stack"),
        "{what} crashed:\n{}",
        r.stderr
    );
}

#[test]
fn every_case_of_the_corpus_ends_with_its_exit_code() {
    let text = std::fs::read_to_string(dir().join("cases.toml")).expect("cases.toml");
    let cases: Cases = toml::from_str(&text).expect("cases.toml parses");
    assert!(cases.case.len() >= 20, "the corpus lost cases");
    let mut failed = vec![];
    for c in &cases.case {
        let mut args = c.args.clone();
        if let Some(f) = &c.file {
            args.push(f.clone());
        }
        let limit = match c.time.as_deref() {
            Some("slow") => Duration::from_secs(90),
            _ => Duration::from_secs(20),
        };
        let what = format!("arm {}", args.join(" "));
        let r = run_arm(&dir(), &args, limit);
        no_crash(&what, &r);
        if r.code != Some(c.exit) {
            failed.push(format!(
                "{what}: exit {:?} after {:.1?}, expected {}\n{}",
                r.code,
                r.took,
                c.exit,
                r.stderr.lines().take(4).collect::<Vec<_>>().join("\n")
            ));
        }
    }
    assert!(failed.is_empty(), "{}", failed.join("\n\n"));
}

#[test]
fn a_fifo_used_from_the_script_folder_is_refused_without_waiting() {
    let d = scratch("hostile", "fifo");
    let fifo = d.join("lib.rhai");
    let made = Command::new("mkfifo").arg(&fifo).status();
    if !made.is_ok_and(|s| s.success()) {
        eprintln!("no mkfifo here: skipped");
        return;
    }
    std::fs::write(d.join("s.arm"), "use \"lib.rhai\"\nhome\n").unwrap();
    let r = run_arm(
        &d,
        &["check".into(), "s.arm".into()],
        Duration::from_secs(20),
    );
    no_crash("use of a FIFO", &r);
    assert_eq!(r.code, Some(65), "{}", r.stderr);
    assert!(r.stderr.contains("not a regular file"), "{}", r.stderr);
}

#[test]
fn a_script_over_the_limit_is_refused_before_it_is_all_read() {
    let d = scratch("hostile", "big");
    // 8 MiB, one line: more than the 1 MiB limit.
    std::fs::write(d.join("big.arm"), "a".repeat(8 << 20)).unwrap();
    let r = run_arm(
        &d,
        &["run".into(), "big.arm".into()],
        Duration::from_secs(20),
    );
    no_crash("a large script", &r);
    assert_eq!(r.code, Some(65), "{}", r.stderr);
    assert!(r.stderr.contains("larger than the limit"), "{}", r.stderr);
}

#[test]
fn an_error_on_a_long_line_shows_a_cut_line() {
    let d = scratch("hostile", "long");
    // A 600 000-character line with an error at its middle.
    let half = "1 + ".repeat(75_000);
    std::fs::write(d.join("long.arm"), format!("let a = {half}zz\n")).unwrap();
    let r = run_arm(
        &d,
        &["check".into(), "long.arm".into()],
        Duration::from_secs(20),
    );
    no_crash("a long line", &r);
    assert_eq!(r.code, Some(65), "{}", r.stderr);
    assert!(r.stderr.len() < 4000, "{} bytes of error", r.stderr.len());
    assert!(r.stderr.contains('…'), "{}", r.stderr);
}

#[test]
fn control_characters_never_reach_the_terminal_raw() {
    let r = run_arm(
        &dir(),
        &["run".into(), "control_chars.arm".into()],
        Duration::from_secs(20),
    );
    assert_eq!(r.code, Some(65), "{}", r.stderr);
    assert!(
        !r.stderr.contains(['\u{1b}', '\u{7}']),
        "raw control characters in:\n{:?}",
        r.stderr
    );
}
