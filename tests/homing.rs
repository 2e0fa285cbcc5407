//! Homing and stalls on the emulator (docs/protocol.md, "Homing and
//! stalls"), with the real processes a bench uses: `arm board --profile
//! firmware/board.toml --start POSE` starts the emulated arm somewhere the
//! host does not know, `arm home --port` finds its six switches and moves
//! it home, `arm where` then says `counters 0 0 0 0 0 0`, as the board's own
//! counters say when it stops, and the grasp after it is the simulator's.
//! An injected stall ends the run "stalled: position unknown; home first"
//! (exit 70), and the next run refuses until the arm has homed.

use crate::common;
use std::path::Path;
use std::process::{Command, Output};
use std::sync::mpsc;
use std::time::Duration;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const PROFILE: &str = "firmware/board.toml";

fn arm(args: &[&str], state: &Path) -> Output {
    Command::new(env!("CARGO_BIN_EXE_arm"))
        .current_dir(ROOT)
        .args(args)
        .env("XDG_STATE_HOME", state)
        .output()
        .expect("arm runs")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Stop the board with Ctrl-C: its summary's lines.
fn stop(mut child: std::process::Child, lines: mpsc::Receiver<String>) -> Vec<String> {
    // SAFETY: a signal to a child this test started.
    unsafe {
        libc::kill(child.id() as i32, libc::SIGINT);
    }
    let _ = child.wait();
    (0..10)
        .map_while(|_| lines.recv_timeout(Duration::from_secs(2)).ok())
        .collect()
}

fn line<'a>(lines: &'a [String], head: &str) -> &'a str {
    lines
        .iter()
        .find(|l| l.starts_with(head))
        .unwrap_or_else(|| panic!("no `{head}` line in {lines:?}"))
}

/// The grasp's JSON without its time (the board's link differs).
fn grasp_json(o: &Output) -> serde_json::Value {
    assert_eq!(o.status.code(), Some(0), "{}", text(o));
    let mut v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("the run's JSON");
    v.as_object_mut().expect("an object").remove("duration_s");
    v
}

#[test]
fn homing_from_five_random_starts_finds_home_and_the_grasp_is_the_simulators() {
    let sim = arm(
        &[
            "run",
            "--json",
            "--profile",
            PROFILE,
            "scripts/search_and_grasp.arm",
        ],
        Path::new("/nonexistent"),
    );
    let want = grasp_json(&sim);
    // Deterministic "random" poses within the limits (a failure reproduces).
    let mut seed: u64 = 0x2545_f491_4f6c_dd1d;
    let mut next = |lo: f64, hi: f64| {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        lo + (hi - lo) * (seed % 10_000) as f64 / 10_000.0
    };
    for i in 0..5 {
        let pose = format!(
            "waist={:.1} shoulder={:.1} elbow={:.1}",
            next(-100.0, 100.0),
            next(20.0, 110.0),
            next(20.0, 120.0)
        );
        let dir = common::scratch("home", &format!("start{i}"));
        let link = dir.join("link");
        let state = dir.join("state");
        let (child, lines) = common::start_board(
            &link,
            &["--profile", PROFILE, "--time-scale", "0", "--start", &pose],
        );
        let port = link.to_str().expect("utf-8");
        let before = arm(&["where", "--port", port, "--profile", PROFILE], &state);
        assert_eq!(before.status.code(), Some(70), "{pose}: {}", text(&before));
        assert!(text(&before).contains("home first"), "{}", text(&before));
        let home = arm(&["home", "--port", port, "--profile", PROFILE], &state);
        assert_eq!(home.status.code(), Some(0), "{pose}: {}", text(&home));
        let at = arm(&["where", "--port", port, "--profile", PROFILE], &state);
        assert_eq!(at.status.code(), Some(0), "{pose}: {}", text(&at));
        assert!(
            text(&at).starts_with("counters 0 0 0 0 0 0\n"),
            "{pose}: {}",
            text(&at)
        );
        let run = arm(
            &[
                "run",
                "--json",
                "--port",
                port,
                "--profile",
                PROFILE,
                "scripts/search_and_grasp.arm",
            ],
            &state,
        );
        assert_eq!(grasp_json(&run), want, "{pose}: the grasp after homing");
        let summary = stop(child, lines);
        // The arm's true counters and the board's own agree after it all.
        let truth = line(&summary, "counters ").trim_start_matches("counters ");
        let board = line(&summary, "board ").trim_start_matches("board ");
        assert!(board.starts_with(truth), "{pose}: {summary:?}");
    }
}

#[test]
fn homing_alone_leaves_the_arm_and_the_board_at_zero() {
    let dir = common::scratch("home", "zero");
    let link = dir.join("link");
    let state = dir.join("state");
    let (child, lines) = common::start_board(
        &link,
        &[
            "--profile",
            PROFILE,
            "--time-scale",
            "0",
            "--start",
            "waist=12 shoulder=50 elbow=40",
        ],
    );
    let port = link.to_str().expect("utf-8");
    let home = arm(&["home", "--port", port, "--profile", PROFILE], &state);
    assert_eq!(home.status.code(), Some(0), "{}", text(&home));
    let at = arm(&["where", "--port", port, "--profile", PROFILE], &state);
    assert!(
        text(&at).starts_with("counters 0 0 0 0 0 0\n"),
        "{}",
        text(&at)
    );
    let summary = stop(child, lines);
    assert_eq!(line(&summary, "counters "), "counters 0 0 0 0 0 0");
    assert!(
        line(&summary, "board ").starts_with("board 0 0 0 0 0 0 "),
        "{summary:?}"
    );
}

#[test]
fn a_stall_stops_the_run_and_the_next_refuses_until_homed() {
    let dir = common::scratch("home", "stall");
    let link = dir.join("link");
    let state = dir.join("state");
    // The shoulder stalls 300 steps into the run (a session that homes is not counted).
    let (child, lines) = common::start_board(
        &link,
        &[
            "--profile",
            PROFILE,
            "--time-scale",
            "0",
            "--fault",
            "stall=2:300",
        ],
    );
    let port = link.to_str().expect("utf-8");
    let home = arm(&["home", "--port", port, "--profile", PROFILE], &state);
    assert_eq!(home.status.code(), Some(0), "{}", text(&home));
    let grasp = [
        "run",
        "--port",
        port,
        "--profile",
        PROFILE,
        "scripts/search_and_grasp.arm",
    ];
    let run = arm(&grasp, &state);
    assert_eq!(run.status.code(), Some(70), "{}", text(&run));
    assert!(
        text(&run).contains("stalled: position unknown; home first (`arm home --port"),
        "{}",
        text(&run)
    );
    let again = arm(&grasp, &state);
    assert_eq!(again.status.code(), Some(70), "{}", text(&again));
    assert!(text(&again).contains("home first"), "{}", text(&again));
    let home = arm(&["home", "--port", port, "--profile", PROFILE], &state);
    assert_eq!(home.status.code(), Some(0), "{}", text(&home));
    let run = arm(&grasp, &state);
    assert_eq!(run.status.code(), Some(0), "after homing: {}", text(&run));
    stop(child, lines);
}

/// The `home` statement on a board whose switches have not homed: the run
/// refuses before anything moves, located at the statement, and says what
/// to do (docs/language.md, `home`); after `arm home` the same run goes.
#[test]
fn the_home_statement_on_an_unhomed_board_says_to_home_first() {
    let dir = common::scratch("home", "statement");
    let link = dir.join("link");
    let state = dir.join("state");
    let (child, lines) = common::start_board(
        &link,
        &[
            "--profile",
            PROFILE,
            "--time-scale",
            "0",
            "--start",
            "waist=12 shoulder=50 elbow=40",
        ],
    );
    let port = link.to_str().expect("utf-8");
    let script = dir.join("home.arm");
    std::fs::write(&script, "# back home\nhome\nturn 10\n").expect("write");
    let script = script.to_str().expect("utf-8");
    let run = arm(
        &["run", "--port", port, "--profile", PROFILE, script],
        &state,
    );
    assert_eq!(run.status.code(), Some(70), "{}", text(&run));
    let err = text(&run);
    assert!(err.contains("home.arm:2:1"), "{err}");
    assert!(
        err.contains("`home`: cannot find home on the board on"),
        "{err}"
    );
    assert!(
        err.contains(&format!("run `arm home --port {port}` first")),
        "{err}"
    );
    assert!(err.contains("nothing has moved"), "{err}");
    let home = arm(&["home", "--port", port, "--profile", PROFILE], &state);
    assert_eq!(home.status.code(), Some(0), "{}", text(&home));
    let run = arm(
        &["run", "--port", port, "--profile", PROFILE, script],
        &state,
    );
    assert_eq!(run.status.code(), Some(0), "after homing: {}", text(&run));
    // Nothing moved before the refusal: the board's own counters are the
    // script's end (`turn 10` from home), as the host's.
    let summary = stop(child, lines);
    let counters = line(&summary, "counters ").to_string();
    assert!(counters.starts_with("counters 250 0 0"), "{summary:?}");
}

/// The emulator's inner arm, counting the motor steps each homing phase
/// makes (a phase: a run of single steps one way).
struct Counted {
    sim: armscript::machine::sim::Sim,
    phases: std::rc::Rc<std::cell::RefCell<Vec<(i64, u64)>>>,
}

impl armscript::machine::Machine for Counted {
    fn name(&self) -> String {
        "counted".into()
    }
    fn step(
        &mut self,
        cmd: &armscript::machine::StepCommand,
    ) -> Result<armscript::machine::StepResult, armscript::machine::MachineError> {
        let d = cmd.steps.iter().copied().find(|&s| s != 0).unwrap_or(0);
        let mut p = self.phases.borrow_mut();
        match p.last_mut() {
            Some((dir, n)) if *dir == d => *n += 1,
            Some(_) | None => p.push((d, 1)),
        }
        self.sim.step(cmd)
    }
    fn sensors(&mut self) -> Result<armscript::machine::Sensors, armscript::machine::MachineError> {
        self.sim.sensors()
    }
    fn range(&mut self) -> Result<armscript::machine::Echo, armscript::machine::MachineError> {
        self.sim.range()
    }
    fn stop(&mut self) -> Result<(), armscript::machine::MachineError> {
        self.sim.stop()
    }
}

/// Homing in the in-process simulator: from the same start, each motor's
/// seek fast, back off and seek slow take the steps the emulator's cycle
/// takes against the same profile's switches, end at the same counters,
/// and take the seconds the emulator charges (each phase at its rate).
#[test]
fn the_simulators_homing_takes_the_emulators_steps() {
    use armscript::kinematics::{Arm, Steps};
    use armscript::machine::board::{Board, BoardOptions, Switch};
    use armscript::machine::sim::{EmptyWorld, Sim};
    let text = std::fs::read_to_string(Path::new(ROOT).join(PROFILE)).expect("read");
    let profile = armscript::profile::Profile::from_toml(&text).expect("parses");
    let arm = Arm::new(profile.clone());
    for start in [
        Steps::from_slice(&[300, 800, -500, 0, 0, 0]),
        Steps::from_slice(&[-2000, -100, 300, 10, -10, 5]),
    ] {
        let phases = std::rc::Rc::new(std::cell::RefCell::new(vec![]));
        let mut inner = Sim::new(arm.clone(), Box::new(EmptyWorld::default()));
        inner.set_counters(start);
        let opts = BoardOptions {
            time_scale: 0.0,
            endstops: profile
                .endstops
                .iter()
                .map(|e| Switch {
                    motor: e.motor,
                    dir: e.dir(),
                    at: e.at_steps,
                })
                .collect(),
            start,
            ..BoardOptions::default()
        };
        let mut board = Board::new(
            Box::new(Counted {
                sim: inner,
                phases: phases.clone(),
            }),
            opts,
        );
        let mut sim = Sim::new(arm.clone(), Box::new(EmptyWorld::default()));
        sim.set_counters(start);
        let now = std::time::Instant::now();
        let hello = armscript::machine::protocol::Request {
            seq: 9_999,
            cmd: armscript::machine::protocol::Command::Hello { version: 2 },
        };
        board.input(hello.line().as_bytes(), now);
        board.poll(now);
        board.take_output();
        for (i, e) in profile.endstops.iter().enumerate() {
            phases.borrow_mut().clear();
            let line = armscript::machine::protocol::Request {
                seq: 10_000 + i as u16,
                cmd: armscript::machine::protocol::Command::Home {
                    motor: e.motor,
                    dir: e.dir(),
                    fast: e.fast_steps_per_s,
                    slow: e.slow_steps_per_s,
                    backoff: e.backoff_steps,
                    max: e.max_steps,
                    at: e.at_steps,
                },
            }
            .line();
            board.input(line.as_bytes(), now);
            board.poll(now);
            let out = board.take_output();
            assert!(
                out.iter()
                    .any(|l| l.contains(&format!("HOMED {}", e.motor))),
                "{line}: {out:?}"
            );
            let h = sim.home(e).expect("the simulator homes");
            let emulated: Vec<u64> = phases.borrow().iter().map(|p| p.1).collect();
            assert_eq!(
                vec![h.seek, h.backoff, h.slow]
                    .into_iter()
                    .filter(|&n| n > 0)
                    .collect::<Vec<_>>(),
                emulated,
                "M{} from {start:?}",
                e.motor
            );
            let (f, s) = (e.fast_steps_per_s as f64, e.slow_steps_per_s as f64);
            // As the emulator adds them: phase by phase, at each one's rate.
            let want = emulated[1..]
                .iter()
                .fold(emulated[0] as f64 / f, |t, &n| t + n as f64 / s);
            if h.seek > 0 {
                assert_eq!(h.seconds, want, "M{}", e.motor);
            }
        }
        assert_eq!(sim.counters(), board.pos(), "from {start:?}");
        assert_eq!(sim.counters(), board.physical(), "from {start:?}");
    }
}
