//! The serial path as a user runs it: `arm board` in one process, `arm run
//! --port` in another, through the pty. Runs equal the simulator's; the
//! faults are real ones: the board killed or frozen mid-move, Ctrl-C on the
//! host, the host killed with -9 and restarted (also while version-2 step
//! commands wait queued on the board), a board reset. Every child is
//! bounded in time and killed on the way out.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

const ARM: &str = env!("CARGO_BIN_EXE_arm");

use crate::common;
use common::Scratch;

fn dir(test: &str) -> Scratch {
    common::scratch("proc", test)
}

fn signal(pid: u32, sig: i32) {
    // SAFETY: sending a signal to a child this test started.
    unsafe {
        libc::kill(pid as i32, sig);
    }
}

/// A child that is killed and reaped when dropped.
struct Proc {
    child: Option<Child>,
}

impl Proc {
    fn pid(&self) -> u32 {
        self.child.as_ref().unwrap().id()
    }

    /// Wait for the exit, at most `limit`: the code (or -signal) and when.
    fn wait(&mut self, limit: Duration) -> (i32, Instant) {
        let c = self.child.as_mut().unwrap();
        let end = Instant::now() + limit;
        loop {
            if let Some(s) = c.try_wait().unwrap() {
                let code = s.code().unwrap_or_else(|| {
                    use std::os::unix::process::ExitStatusExt;
                    -s.signal().unwrap_or(0)
                });
                return (code, Instant::now());
            }
            assert!(Instant::now() < end, "a child ran longer than {limit:?}");
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    fn stderr(&mut self) -> String {
        let mut s = String::new();
        if let Some(mut e) = self.child.as_mut().unwrap().stderr.take() {
            let _ = std::io::Read::read_to_string(&mut e, &mut s);
        }
        s
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            signal(c.id(), libc::SIGCONT);
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// `arm board` on a link in `d`.
struct BoardProc {
    proc: Proc,
    lines: mpsc::Receiver<String>,
    link: PathBuf,
}

impl BoardProc {
    fn start(d: &Path, extra: &[&str]) -> BoardProc {
        let link = d.join("link");
        let (child, lines) = common::start_board(&link, extra);
        BoardProc {
            proc: Proc { child: Some(child) },
            lines,
            link,
        }
    }

    fn port(&self) -> &str {
        self.link.to_str().unwrap()
    }

    /// Stop it with Ctrl-C: the arm's true counters since it started.
    fn stop(self) -> [i64; 6] {
        self.stop_with_summary().0
    }

    /// Stop it: its counters and the rest of its summary.
    fn stop_with_summary(mut self) -> ([i64; 6], String) {
        signal(self.proc.pid(), libc::SIGINT);
        let (code, _) = self.proc.wait(Duration::from_secs(5));
        assert_eq!(code, 0);
        let lines: Vec<String> = (0..10)
            .map_while(|_| self.lines.recv_timeout(Duration::from_secs(2)).ok())
            .collect();
        let line = lines
            .iter()
            .find(|l| l.starts_with("counters "))
            .expect("the board printed its counters");
        (counters(line), lines.join("\n"))
    }
}

fn counters(line: &str) -> [i64; 6] {
    let v: Vec<i64> = line
        .trim()
        .strip_prefix("counters ")
        .unwrap()
        .split(' ')
        .map(|x| x.parse().unwrap())
        .collect();
    v.try_into().unwrap()
}

/// Run `arm` to the end (at most 20 s): code, stdout, stderr.
fn arm(d: &Path, args: &[&str]) -> (i32, String, String) {
    let mut p = spawn(d, args);
    let (code, _) = p.wait(Duration::from_secs(20));
    let mut out = String::new();
    if let Some(mut o) = p.child.as_mut().unwrap().stdout.take() {
        let _ = std::io::Read::read_to_string(&mut o, &mut out);
    }
    let err = p.stderr();
    (code, out, err)
}

fn spawn(d: &Path, args: &[&str]) -> Proc {
    let child = Command::new(ARM)
        .args(args)
        .current_dir(d)
        .env("XDG_STATE_HOME", d.join("state"))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    Proc { child: Some(child) }
}

fn zero(d: &Path, b: &BoardProc) {
    let (code, out, err) = arm(d, &["zero", "--port", b.port()]);
    assert_eq!(code, 0, "{out}{err}");
}

fn script(d: &Path, name: &str, text: &str) -> String {
    let p = d.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_string()
}

fn shipped() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts");
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "arm"))
        .collect();
    v.sort();
    v
}

/// Three seconds of waist motion: 1500 steps at speed 5 (500 steps/s).
const SLOW: &str = "speed 5\njoints waist=60\n";

/// A real-time board, zeroed, and a host 0.8 s into SLOW on it.
fn mid_move(test: &str) -> (Scratch, BoardProc, Proc, String) {
    let d = dir(test);
    let b = BoardProc::start(&d, &[]);
    zero(&d, &b);
    let slow = script(&d, "slow.arm", SLOW);
    let host = spawn(&d, &["run", &slow, "--port", b.port()]);
    std::thread::sleep(Duration::from_millis(800));
    (d, b, host, slow)
}

#[test]
fn runs_through_the_emulator_equal_runs_on_the_simulator() {
    let d = dir("equal");
    for s in shipped() {
        // Each in its world and on its arm, as `arm test` runs it.
        let text = std::fs::read_to_string(&s).unwrap();
        let dd = armscript::golden::file::directives(&text, s.parent().unwrap(), "", false)
            .expect("its directives");
        let mut with: Vec<String> = vec![];
        for (flag, v) in [("--world", &dd.world), ("--profile", &dd.profile)] {
            if let Some(v) = v {
                with.extend([flag.to_string(), v.to_str().unwrap().to_string()]);
            }
        }
        let with: Vec<&str> = with.iter().map(String::as_str).collect();
        let s = s.to_str().unwrap();
        // A fresh board for each: a script may end away from home (the grasp
        // ends holding the box), and `zero` only tells the host it is home;
        // in the built-in world the emulated arm must really be there.
        let b = BoardProc::start(&d, &[&["--time-scale", "0"], &with[..]].concat());
        zero(&d, &b);
        let run = |extra: &[&str]| {
            let mut args = vec!["run", s, "--json"];
            args.extend(extra);
            args.extend(&with);
            arm(&d, &args)
        };
        // The simulator's clock assumes the profile's `timing.protocol` (2):
        // in version 2 the board's `t` is the same to the last digit.
        let (c1, sim_json, e1) = run(&["--trace", "sim.csv"]);
        let (c2, board_json, e2) = run(&[
            "--trace",
            "board.csv",
            "--port",
            b.port(),
            "--protocol",
            "2",
        ]);
        assert_eq!((c1, &e1), (c2, &e2), "{s}");
        assert_eq!(sim_json, board_json, "{s}");
        let (t1, t2) = (
            std::fs::read_to_string(d.join("sim.csv")).unwrap(),
            std::fs::read_to_string(d.join("board.csv")).unwrap(),
        );
        assert!(t1.lines().count() > 1, "{s}: no motion");
        assert_eq!(t1, t2, "{s}: traces differ");
        // Version 3 (the default) packs a line's increments, so its `t` is
        // its own; everything else is the same.
        drop(b);
        let b = BoardProc::start(&d, &[&["--time-scale", "0"], &with[..]].concat());
        zero(&d, &b);
        let (c3, v3_json, e3) = run(&["--trace", "board3.csv", "--port", b.port()]);
        assert_eq!((c1, &e1), (c3, &e3), "{s}");
        let no_duration = |j: &str| j.split(",\"duration_s\"").next().unwrap_or("").to_string();
        assert_eq!(no_duration(&sim_json), no_duration(&v3_json), "{s}");
        let no_t = |t: &str| -> Vec<String> {
            t.lines()
                .map(|l| l.rsplit_once(',').map_or(l, |p| p.0).to_string())
                .collect()
        };
        let t3 = std::fs::read_to_string(d.join("board3.csv")).unwrap();
        assert_eq!(no_t(&t1), no_t(&t3), "{s}: version 3's trace differs");
    }
    // Faults on the wire change nothing either.
    let b = BoardProc::start(
        &d,
        &[
            "--time-scale",
            "0",
            "--fault",
            "corrupt-reply=2,drop-reply=4,corrupt-command=5,corrupt-reply=9",
        ],
    );
    zero(&d, &b);
    let f7 = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/figure7.arm");
    let f7 = f7.to_str().unwrap();
    let (_, _, _) = arm(&d, &["run", f7, "--trace", "sim.csv"]);
    let (code, _, err) = arm(&d, &["run", f7, "--trace", "board.csv", "--port", b.port()]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(
        std::fs::read_to_string(d.join("sim.csv")).unwrap(),
        std::fs::read_to_string(d.join("board.csv")).unwrap()
    );
}

/// Send `sig` to `pid` and time the host's exit: its code, how long, its stderr.
fn host_exit_after(host: &mut Proc, pid: u32, sig: i32, what: &str) -> (i32, Duration, String) {
    signal(pid, sig);
    let sent = Instant::now();
    let (code, exited) = host.wait(Duration::from_secs(5));
    let took = exited - sent;
    eprintln!("{what} mid-move: the host exited {took:?} later");
    (code, took, host.stderr())
}

#[test]
fn killing_the_board_mid_move_is_reported_within_a_second() {
    let (d, b, mut host, slow) = mid_move("kill-board");
    let BoardProc { mut proc, .. } = b;
    let (code, took, err) = host_exit_after(&mut host, proc.pid(), libc::SIGKILL, "board killed");
    assert_eq!(code, 74, "{err}");
    assert!(err.contains("lost the link"), "{err}");
    assert!(took < Duration::from_secs(1), "{took:?}");
    proc.wait(Duration::from_secs(2));
    // A new board is a new boot: the next run will not move the arm.
    let b = BoardProc::start(&d, &[]);
    let (code, _, err) = arm(&d, &["run", &slow, "--port", b.port()]);
    assert_eq!(code, 70, "{err}");
    assert!(err.contains("unknown") && err.contains("arm zero"), "{err}");
}

#[test]
fn a_frozen_board_is_reported_within_a_second() {
    let (_, b, mut host, _) = mid_move("freeze-board");
    let (code, took, err) = host_exit_after(&mut host, b.proc.pid(), libc::SIGSTOP, "board frozen");
    signal(b.proc.pid(), libc::SIGCONT);
    assert_eq!(code, 74, "{err}");
    assert!(err.contains("stopped answering"), "{err}");
    assert!(took < Duration::from_secs(1), "{took:?}");
}

#[test]
fn ctrl_c_on_the_host_stops_the_arm_at_once() {
    let (d, b, mut host, _) = mid_move("ctrl-c");
    let pid = host.pid();
    let (code, took, err) = host_exit_after(&mut host, pid, libc::SIGINT, "Ctrl-C");
    // Ctrl-C: 128 + SIGINT.
    assert_eq!(code, 130, "{err}");
    assert!(err.contains("cancelled"), "{err}");
    assert!(took < Duration::from_secs(1), "{took:?}");
    let (code, out, err) = arm(&d, &["where", "--port", b.port()]);
    assert_eq!(code, 0, "{err}");
    let host_says = counters(out.lines().next().unwrap());
    let physical = b.stop();
    assert_eq!(host_says, physical, "the host lost count");
    assert!(
        physical[0] > 0 && physical[0] < 1500,
        "the arm did not stop mid-move: {physical:?}"
    );
}

#[test]
fn the_step_count_survives_kill_9_of_the_host() {
    let d = dir("kill-host");
    let b = BoardProc::start(&d, &[]);
    zero(&d, &b);
    let long = script(
        &d,
        "long.arm",
        "speed 10\njoints waist=20\njoints waist=-20 shoulder=60\njoints waist=30 elbow=70\nhome\n",
    );
    let mut host = spawn(&d, &["run", &long, "--port", b.port()]);
    std::thread::sleep(Duration::from_millis(1300));
    signal(host.pid(), libc::SIGKILL);
    let (code, _) = host.wait(Duration::from_secs(2));
    assert_eq!(code, -libc::SIGKILL);
    // The restarted host knows where the arm is.
    let (code, out, err) = arm(&d, &["where", "--port", b.port()]);
    assert_eq!(code, 0, "{err}");
    let known = counters(out.lines().next().unwrap());
    assert_ne!(known, [0; 6], "killed before anything moved?");
    // …exactly: sending it home lands on the emulator's zero.
    let home = script(&d, "home.arm", "home\n");
    let (code, out, err) = arm(&d, &["run", &home, "--port", b.port(), "--trace", "-"]);
    assert_eq!(code, 0, "{err}");
    let row: Vec<i64> = out.lines().nth(1).unwrap().split(',').collect::<Vec<_>>()[2..8]
        .iter()
        .map(|x| x.parse().unwrap())
        .collect();
    assert_eq!(row, known.map(|x| -x).to_vec());
    assert_eq!(
        b.stop(),
        [0; 6],
        "home is not where the emulator's arm started"
    );
}

/// Killed while version 2's step commands wait on the board: the board goes
/// on with them (it counts every step), the next host's HELLO stops it and
/// reads its counters, and the session's one journal record gives the
/// exact count: home lands on the emulator's zero.
#[test]
fn the_step_count_survives_kill_9_with_commands_queued() {
    let d = dir("kill-host-queued");
    let b = BoardProc::start(&d, &[]);
    zero(&d, &b);
    // A straight line at speed 2 (200 steps/s): its increments stream, up
    // to four held by the board; then it ends away from home.
    let line = script(&d, "line.arm", "speed 2\nhmove dx=-5 count=30\n");
    let mut host = spawn(&d, &["run", &line, "--port", b.port()]);
    std::thread::sleep(Duration::from_millis(1500));
    signal(host.pid(), libc::SIGKILL);
    let (code, _) = host.wait(Duration::from_secs(2));
    assert_eq!(code, -libc::SIGKILL);
    let (code, out, err) = arm(&d, &["where", "--port", b.port()]);
    assert_eq!(code, 0, "{err}");
    let known = counters(out.lines().next().unwrap());
    assert_ne!(known, [0; 6], "killed before anything moved?");
    let home = script(&d, "home.arm", "home\n");
    let (code, _, err) = arm(&d, &["run", &home, "--port", b.port()]);
    assert_eq!(code, 0, "{err}");
    let (physical, summary) = b.stop_with_summary();
    assert_eq!(physical, [0; 6], "the count was lost: {summary}");
    // Commands were queued when the host died (the board held several).
    let held: usize = summary
        .split_whitespace()
        .skip_while(|w| *w != "most-held")
        .nth(1)
        .and_then(|n| n.parse().ok())
        .unwrap_or(0);
    assert!(held >= 3, "nothing was queued: {summary}");
}

#[test]
fn a_board_reset_stops_the_run_and_the_next_run_refuses() {
    let d = dir("reset");
    let b = BoardProc::start(&d, &["--time-scale", "0.01", "--fault", "reset-in=3"]);
    zero(&d, &b);
    let f7 = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/figure7.arm");
    let f7 = f7.to_str().unwrap();
    let (code, _, err) = arm(&d, &["run", f7, "--port", b.port()]);
    assert_eq!(code, 74, "{err}");
    assert!(err.contains("reset"), "{err}");
    let (code, _, err) = arm(&d, &["run", f7, "--port", b.port()]);
    assert_eq!(code, 70, "{err}");
    assert!(err.contains("unknown"), "{err}");
    zero(&d, &b);
    let (code, _, err) = arm(&d, &["run", f7, "--port", b.port()]);
    assert_eq!(code, 0, "{err}");
}

#[test]
fn ports_lists_or_says_none() {
    let d = dir("ports");
    let (code, out, err) = arm(&d, &["ports"]);
    assert_eq!(code, 0, "{err}");
    assert!(!out.trim().is_empty());
    let (code, _, err) = arm(&d, &["run", "x.arm", "--baud", "9600"]);
    assert_eq!(code, 64, "--baud without --port: {err}");
}

#[test]
fn a_run_is_checked_from_where_the_journal_says_the_arm_is() {
    let d = dir("check-from");
    let b = BoardProc::start(&d, &["--time-scale", "0"]);
    zero(&d, &b);
    // Facing away from the built-in world's box (the paper's case a, 10° right).
    let start = script(
        &d,
        "start.arm",
        "turn -30\njoints shoulder=41 elbow=111.32\n",
    );
    let line = script(&d, "line.arm", "hmove z=-10 dx=5 count=3\n");
    // From home the wrist is not on the line z = -10: the check refuses it.
    let (code, _, err) = arm(&d, &["check", &line]);
    assert_eq!(code, 65, "{err}");
    let (code, _, err) = arm(&d, &["run", &start, "--port", b.port()]);
    assert_eq!(code, 0, "{err}");
    // From the journaled pose (Figure 7's start) it is fine, and runs.
    let (code, out, err) = arm(&d, &["run", &line, "--port", b.port(), "--trace", "-"]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(out.lines().count(), 4, "{out}");
    assert!(
        out.contains(",0,-13,26,31,-31,0,"),
        "Figure 7's first increment: {out}"
    );
    // A broken script fails before the port is opened.
    let bad = script(&d, "bad.arm", "hmove dx=\n");
    let (code, _, err) = arm(&d, &["run", &bad, "--port", "/nonexistent/port"]);
    assert_eq!(code, 65, "{err}");
    let (code, _, err) = arm(&d, &["run", &line, "--port", "/nonexistent/port"]);
    assert_eq!(code, 74, "{err}");
    assert!(err.contains("cannot open"), "{err}");
}

/// `--html` on a board: the page holds the same step commands and sensor
/// events as the simulator's (only the world's outlines, which a board
/// cannot know, are missing).
#[test]
fn a_board_run_replays_like_a_simulated_one() {
    let d = dir("html");
    let b = BoardProc::start(&d, &["--time-scale", "0"]);
    zero(&d, &b);
    let grasp = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/search_and_grasp.arm");
    let grasp = grasp.to_str().unwrap();
    let (c1, _, e1) = arm(&d, &["run", grasp, "--html", "sim.html"]);
    let (c2, _, e2) = arm(
        &d,
        &["run", grasp, "--html", "board.html", "--port", b.port()],
    );
    assert_eq!((c1, c2), (0, 0), "{e1}{e2}");
    let data = |name: &str| {
        let page = std::fs::read_to_string(d.join(name)).unwrap();
        armscript::plot::replay::page_data(&page).expect("the page's data")
    };
    let (sim, board) = (data("sim.html"), data("board.html"));
    assert!(sim["rows"].as_array().is_some_and(|r| r.len() > 50));
    assert_eq!(sim["rows"], board["rows"], "the same step commands");
    assert_eq!(
        sim["events"].as_array().map(Vec::len),
        board["events"].as_array().map(Vec::len)
    );
    for (s, b) in sim["events"]
        .as_array()
        .unwrap()
        .iter()
        .zip(board["events"].as_array().unwrap())
    {
        assert_eq!(
            (&s["frame"], &s["text"]),
            (&b["frame"], &b["text"]),
            "the same events"
        );
    }
    assert!(
        board["title"]
            .as_str()
            .is_some_and(|t| t.contains("the board on"))
    );
}

#[test]
fn output_with_motions_sent_ahead_comes_in_the_simulators_order() {
    // Version 2 sends each unguarded `joints` ahead (0.25 s of motion at
    // real time); `print` waits for them, so what is printed, and the pose
    // it prints, are the simulator's.
    let d = dir("ahead");
    let b = BoardProc::start(&d, &["--time-scale", "1"]);
    zero(&d, &b);
    let s = script(
        &d,
        "ahead.arm",
        "print \"start\"\njoints waist=10\njoints waist=20\nlet n = 3\nprint \"at\", pose.waist, n\n\
         joints waist=-10\nhome\nprint \"home\", pose.waist\n",
    );
    let sim = arm(&d, &["run", &s]);
    let board = arm(&d, &["run", &s, "--port", b.port()]);
    assert_eq!(sim.0, 0, "{}", sim.2);
    assert!(sim.1.contains("at 20"), "{}", sim.1);
    assert_eq!(sim, board);
}

#[test]
fn a_journal_too_large_is_refused_and_zero_starts_afresh() {
    let d = dir("big-journal");
    let b = BoardProc::start(&d, &["--time-scale", "0"]);
    let state = d.join("big.journal");
    std::fs::write(&state, vec![b'#'; 2 << 20]).unwrap();
    let state = state.to_str().unwrap();
    let (code, _, err) = arm(&d, &["where", "--port", b.port(), "--state", state]);
    assert_eq!(code, 74, "{err}");
    assert!(
        err.contains("big.journal") && err.contains("`arm zero` starts afresh"),
        "{err}"
    );
    let (code, out, err) = arm(&d, &["zero", "--port", b.port(), "--state", state]);
    assert_eq!(code, 0, "{out}{err}");
    let (code, out, err) = arm(&d, &["where", "--port", b.port(), "--state", state]);
    assert_eq!(code, 0, "{out}{err}");
    assert!(out.starts_with("counters 0 0 0 0 0 0"), "{out}");
    // A state path that is not a regular file is refused the same way.
    let (code, _, err) = arm(&d, &["where", "--port", b.port(), "--state", "."]);
    assert_eq!(code, 74, "{err}");
    assert!(err.contains("not a regular file"), "{err}");
    b.stop();
}
