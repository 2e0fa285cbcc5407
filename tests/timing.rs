//! The arm's clock checked from outside (docs/profile.md, "Timing"): a
//! run's `duration_s` and its trace's `t` against sums written here from the
//! documented model, over what the machine was asked (a logging wrapper round
//! the simulator), on every shipped script and on guarded moves that stop
//! early; and the estimate against the board emulator's own clock at real
//! time, through a pty.

use armscript::compile::Source;
use armscript::compile::instr::Program;
use armscript::golden::file::directives;
use armscript::kinematics::{Arm, Steps};
use armscript::machine::protocol::{
    Command, Reply, Request, Response, Seq, Why, cond_table, next_seq,
};
use armscript::machine::sim::{Environment, Sim};
use armscript::machine::timing::FIRST_SEQ;
use armscript::machine::{Echo, Machine, MachineError, Sensors, StepCommand, StepResult};
use armscript::motion::record::EventKind;
use armscript::profile::Profile;
use armscript::runtime::{self, RunOptions, RunResult};
use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::rc::Rc;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// What the host asked of the machine, in order.
#[derive(Debug, Clone)]
enum Asked {
    /// A step command and the steps it made, and whether its condition fired.
    Step(StepCommand, Steps, bool),
    Sense,
    Range(Echo),
}

/// The simulator, with a log of every request.
struct Logging {
    sim: Sim,
    log: Rc<RefCell<Vec<Asked>>>,
}

impl Machine for Logging {
    fn name(&self) -> String {
        self.sim.name()
    }
    fn step(&mut self, cmd: &StepCommand) -> Result<StepResult, MachineError> {
        let r = self.sim.step(cmd);
        let (made, fired) = match &r {
            Ok(x) => (x.made, x.fired),
            Err(MachineError::Collision { made, .. }) => (*made, false),
            Err(_) => (armscript::kinematics::Steps::ZERO, false),
        };
        self.log
            .borrow_mut()
            .push(Asked::Step(cmd.clone(), made, fired));
        r
    }
    fn sensors(&mut self) -> Result<Sensors, MachineError> {
        self.log.borrow_mut().push(Asked::Sense);
        self.sim.sensors()
    }
    fn range(&mut self) -> Result<Echo, MachineError> {
        let r = self.sim.range();
        if let Ok(e) = &r {
            self.log.borrow_mut().push(Asked::Range(*e));
        }
        r
    }
    fn stop(&mut self) -> Result<(), MachineError> {
        self.sim.stop()
    }
    fn held(&mut self) -> Option<String> {
        self.sim.held()
    }
}

/// A script to time: its name, arm, program, environment and `--set` values.
struct Case {
    name: String,
    profile: Profile,
    program: Program,
    world: Option<PathBuf>,
    sets: Vec<(String, armscript::value::Value)>,
}

impl Case {
    fn env(&self, arm: &Arm) -> Box<dyn Environment> {
        Box::new(armscript::cli::load_world(self.world.as_deref(), arm).expect("the world loads"))
    }
}

/// Every shipped script, with its world and `--set` directives as `arm
/// test` reads them.
fn shipped() -> Vec<Case> {
    let dir = Path::new(ROOT).join("scripts");
    let mut names: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "arm"))
        .collect();
    names.sort();
    assert!(names.len() >= 6, "{names:?}");
    names
        .into_iter()
        .map(|p| {
            let text = std::fs::read_to_string(&p).unwrap();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            let d = directives(&text, &dir, &name, true).unwrap();
            let profile = crate::common::profile_of(&p);
            let sets = runtime::set_values(&d.sets);
            let src = Source::new(&name, text).with_dir(dir.clone());
            let program = runtime::check_run(
                &src,
                &profile,
                Some(armscript::kinematics::Steps::ZERO),
                &sets,
            )
            .unwrap_or_else(|e| panic!("{name}: {e:?}"));
            Case {
                name,
                profile,
                program,
                world: d.world,
                sets,
            }
        })
        .collect()
}

/// Guarded moves that stop early, in the built-in world (the box at 10°).
fn guarded() -> Vec<Case> {
    let scripts = [
        (
            "light",
            "home\nturn 10\nhmove dx=-10 to=200\nvmove down dz=10 to=-60\n\
             hmove dx=5 max=40 until light -> h else { print \"missed\" }\n\
             vmove up dz=10 to=95 until clear -> v else { print \"no top\" }\n\
             vmove up dz=10 count=4\nhmove dx=-10 count=2\nhome\n",
        ),
        (
            "top",
            "home\nturn 10\nhmove dx=-10 to=230\n\
             vmove down dz=10 to=-120 until light -> d else { print \"none\" }\n\
             wait 0.25\nvmove up dz=10 count=2\nhome\n",
        ),
        (
            "sensed",
            "home\nturn 10\nhmove dx=-10 to=200\nvmove down dz=10 to=-60\n\
             repeat 3 { hmove dx=5 count=1\nreport lit=light }\nrange -> r\n\
             vmove up dz=10 to=60\nturn -60\nrange -> far\n\
             turn 10\nvmove down dz=10 to=-60\nhmove dx=5 max=40 until light else { print \"none\" }\n\
             vmove up dz=10 count=4\nhmove dx=-10 count=2\nhome\n",
        ),
    ];
    scripts
        .iter()
        .map(|(name, text)| {
            let src = Source::new(format!("{name}.arm"), text.to_string());
            Case {
                name: name.to_string(),
                profile: Profile::rm101(),
                program: runtime::check(&src, &Profile::rm101())
                    .unwrap_or_else(|e| panic!("{name}: {e:?}")),
                world: None,
                sets: vec![],
            }
        })
        .collect()
}

/// Run on the simulator with the profile's timing assuming `version`: the
/// result and what the machine was asked.
fn run(case: &Case, version: u32) -> (RunResult, Vec<Asked>) {
    let mut profile = case.profile.clone();
    profile.timing.protocol = version;
    let arm = Arm::new(profile.clone());
    let log = Rc::new(RefCell::new(vec![]));
    let machine = Logging {
        sim: Sim::new(arm.clone(), case.env(&arm)),
        log: log.clone(),
    };
    let opts = RunOptions {
        profile,
        sets: case.sets.clone(),
        ..RunOptions::default()
    };
    let r = runtime::run_on(&case.program, Box::new(machine), opts);
    assert!(r.error.is_none(), "{}: {:?}", case.name, r.error);
    let asked = log.borrow().clone();
    (r, asked)
}

/// The model's numbers, from the profile (docs/profile.md, "Timing").
struct Model {
    baud: f64,
    rate: f64,
    ranging: f64,
    no_echo: f64,
}

impl Model {
    fn new() -> Model {
        let t = Profile::rm101().timing;
        Model {
            baud: t.baud as f64,
            rate: t.step_rate as f64,
            ranging: t.ranging_ms / 1000.0,
            no_echo: t.no_echo_ms / 1000.0,
        }
    }
    /// A line's time on the wire: 10 bits a byte.
    fn wire(&self, line: String) -> f64 {
        line.len() as f64 * 10.0 / self.baud
    }
    /// The board's time for a motion: its ticks (the largest count made) at
    /// speed × rate steps a second.
    fn motion(&self, speed: u32, made: &Steps) -> f64 {
        let ticks = made.iter().map(|s| s.unsigned_abs()).max().unwrap_or(0);
        ticks as f64 / (speed as f64 * self.rate)
    }
    fn query(&self, seq: Seq, cmd: Command, reply: Reply) -> f64 {
        self.wire(Request { seq, cmd }.line()) + self.wire(Response { seq, reply }.line())
    }
}

/// A version-1 step command's request and final reply, as the protocol
/// writes them (a gripper-only command is a GRIP).
fn v1_lines(m: &Model, seq: Seq, cmd: &StepCommand, made: &Steps, fired: bool) -> f64 {
    let until = cmd.until.as_ref().map(cond_table);
    let s = cmd.steps;
    let request = if s.first(5).iter().all(|&v| v == 0) && s[5] != 0 {
        Command::Grip {
            speed: cmd.speed,
            steps: s[5],
            until,
        }
    } else {
        Command::Step {
            speed: cmd.speed,
            steps: s,
            until,
        }
    };
    let why = if fired { Why::Cond } else { Why::End };
    let reply = Reply::Done {
        why,
        sensors: 0,
        made: *made,
        note: String::new(),
    };
    m.query(seq, request, reply)
}

/// The longest version-2 lines a motion can have (with or without `after`).
fn v2_lines(m: &Model, seq: Seq, cmd: &StepCommand, made: &Steps, fired: bool) -> f64 {
    let why = if fired { Why::Cond } else { Why::End };
    [false, true]
        .into_iter()
        .map(|after| {
            let request = Command::Move {
                speed: cmd.speed,
                steps: cmd.steps,
                until: cmd.until.as_ref().map(cond_table),
                after,
                rest: vec![],
            };
            let reply = Reply::Ended {
                why,
                sensors: 0,
                made: Some(*made),
                note: String::new(),
                at: None,
            };
            m.query(seq, request, reply)
        })
        .fold(0.0, f64::max)
}

/// A query's lines and the board's work (a sensor read, a ranging).
fn query_s(m: &Model, seq: Seq, a: &Asked) -> f64 {
    match a {
        Asked::Sense => m.query(seq, Command::Sense, Reply::Sense { sensors: 0 }),
        Asked::Range(count) => {
            let work = if count.is_some() {
                m.ranging
            } else {
                m.no_echo
            };
            work + m.query(seq, Command::Range, Reply::Range { count: *count })
        }
        Asked::Step(..) => 0.0,
    }
}

fn dwell_s(r: &RunResult) -> f64 {
    r.events
        .iter()
        .map(|e| match e.kind {
            EventKind::Dwell { seconds } => seconds,
            _ => 0.0,
        })
        .sum()
}

/// Version 1 is serial: every line, motion, ranging and wait one after
/// another, so the sum reproduces the clock exactly, and each row's `t` is
/// the sum up to its motion's end (its reply still to come).
fn check_v1(case: &Case) -> f64 {
    let m = Model::new();
    let (r, asked) = run(case, 1);
    // Lines are numbered from the documented first number (five digits).
    let (mut seq, mut total, mut row) = (FIRST_SEQ - 1, 0.0, 0);
    // Waits come after the row count their event names.
    let dwells: Vec<(usize, f64)> = r
        .events
        .iter()
        .filter_map(|e| match e.kind {
            EventKind::Dwell { seconds } => Some((e.frame, seconds)),
            _ => None,
        })
        .collect();
    let mut waited = 0.0;
    for a in &asked {
        seq = next_seq(seq);
        match a {
            Asked::Step(cmd, made, fired) => {
                waited = dwells
                    .iter()
                    .filter(|(f, _)| *f <= row)
                    .map(|(_, s)| s)
                    .sum();
                let lines = v1_lines(&m, seq, cmd, made, *fired);
                let reply = m.wire(
                    Response {
                        seq,
                        reply: Reply::Done {
                            why: if *fired { Why::Cond } else { Why::End },
                            sensors: 0,
                            made: *made,
                            note: String::new(),
                        },
                    }
                    .line(),
                );
                total += lines + m.motion(cmd.speed, made);
                let t = r.trace[row].t;
                let want = total - reply + waited;
                assert!(
                    (t - want).abs() < 1e-9,
                    "{}: row {} t {t} vs {want}",
                    case.name,
                    row + 1
                );
                assert_eq!(r.trace[row].steps, *made, "{}", case.name);
                row += 1;
            }
            q => total += query_s(&m, seq, q),
        }
    }
    assert_eq!(row, r.trace.len(), "{}: a row per step command", case.name);
    let _ = waited;
    let want = total + dwell_s(&r);
    assert!(
        (r.duration_s - want).abs() < 1e-9,
        "{}: duration_s {} vs the sum {want}",
        case.name,
        r.duration_s
    );
    r.duration_s
}

/// Version 2 overlaps a motion's line with the motion before it, so the sum
/// bounds instead: at least the board's own time (motions, rangings) and
/// every query's lines and every wait, which nothing overlaps; at most all
/// of it one after another, with each motion's longest lines.
fn check_v2(case: &Case) -> (f64, f64, f64) {
    let m = Model::new();
    let (r, asked) = run(case, 2);
    let (mut seq, mut low, mut high) = (FIRST_SEQ - 1, dwell_s(&r), dwell_s(&r));
    for a in &asked {
        seq = next_seq(seq);
        match a {
            Asked::Step(cmd, made, fired) => {
                let motion = m.motion(cmd.speed, made);
                low += motion;
                high += motion + v2_lines(&m, seq, cmd, made, *fired);
            }
            q => {
                low += query_s(&m, seq, q);
                high += query_s(&m, seq, q);
            }
        }
    }
    let d = r.duration_s;
    assert!(
        low <= d + 1e-9 && d <= high + 1e-9,
        "{}: duration_s {d} not within [{low}, {high}]",
        case.name
    );
    // The rows' times rise, and the last one is within the run.
    for w in r.trace.windows(2) {
        assert!(w[0].t <= w[1].t, "{}: {w:?}", case.name);
    }
    if let Some(last) = r.trace.last() {
        assert!(last.t <= d, "{}", case.name);
    }
    (low, d, high)
}

#[test]
fn duration_s_is_the_sum_over_what_the_shipped_scripts_sent() {
    for case in shipped() {
        let v1 = check_v1(&case);
        let (low, v2, high) = check_v2(&case);
        // Version 2 hides lines behind motions: never slower than version 1.
        assert!(v2 <= v1 + 1e-9, "{}: v2 {v2} vs v1 {v1}", case.name);
        assert!(low > 0.0 && high < 2.0 * low, "{}: {low} {high}", case.name);
    }
}

#[test]
fn guarded_moves_that_stop_early_cost_only_the_ticks_made() {
    for case in guarded() {
        let (r, asked) = run(&case, 1);
        let fired = asked
            .iter()
            .filter(|a| matches!(a, Asked::Step(c, made, true) if *made != c.steps))
            .count();
        assert!(fired >= 1, "{}: a guarded move stopped early", case.name);
        assert!(
            r.events
                .iter()
                .any(|e| matches!(e.kind, EventKind::Fired(_))),
            "{}",
            case.name
        );
        check_v1(&case);
        check_v2(&case);
    }
    let sensed = guarded().into_iter().find(|c| c.name == "sensed").unwrap();
    let (r, asked) = run(&sensed, 2);
    assert!(
        asked.iter().any(|a| matches!(a, Asked::Range(None))),
        "no echo once"
    );
    assert!(asked.iter().any(|a| matches!(a, Asked::Range(Some(_)))));
    assert!(asked.iter().filter(|a| matches!(a, Asked::Sense)).count() >= 3);
    assert!(r.duration_s > 0.0);
}

#[test]
fn json_says_duration_s() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_arm"))
        .args(["run", "scripts/figure7.arm", "--json"])
        .current_dir(ROOT)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let d = v["duration_s"].as_f64().expect("a number");
    let case = shipped()
        .into_iter()
        .find(|c| c.name == "figure7.arm")
        .unwrap();
    let (r, _) = run(&case, 2);
    assert_eq!(d, r.duration_s);
    // 750 + 1406 + 10 × about 30 ticks at 1000 steps/s, and the lines.
    assert!(d > 2.4 && d < 2.5, "{d}");
}

#[cfg(unix)]
mod emulator {
    //! The estimate against the board emulator's own clock, at real time:
    //! each run's `duration_s` (on the board's link) and the emulator's
    //! measured time from the first command to the last reply agree within
    //! 5 %. The runs sleep mostly, so they go at once, on threads.

    use super::*;
    use armscript::machine::board::{self, Board, BoardOptions};
    use armscript::machine::serial::{Serial, SerialOptions};
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::time::{Duration, Instant};

    /// One script on a fresh emulator at real time: (the run's duration_s,
    /// the emulator's clock).
    fn on_emulator(case_name: &str, baud: u32) -> (f64, f64) {
        let case = super::shipped()
            .into_iter()
            .find(|c| c.name == case_name)
            .expect("a shipped script");
        // A link of its own, though two tests run one script at once.
        static RUNS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = RUNS.fetch_add(1, Ordering::Relaxed);
        let d = std::env::temp_dir().join(format!(
            "armscript-timing-{}-{n}-{}-{baud}",
            std::process::id(),
            case.name
        ));
        let _ = std::fs::remove_file(&d);
        let stop = Arc::new(AtomicBool::new(false));
        let (tx, rx) = std::sync::mpsc::channel();
        let (p, s, world) = (d.clone(), stop.clone(), case.world.clone());
        let profile = case.profile.clone();
        let emu = std::thread::spawn(move || {
            let arm = Arm::new(profile.clone());
            let env = armscript::cli::load_world(world.as_deref(), &arm).unwrap();
            let opts = BoardOptions {
                time_scale: 1.0,
                ..BoardOptions::default()
            }
            .timed(&profile.timing, baud);
            let b = Board::new(Box::new(Sim::new(arm, Box::new(env))), opts);
            board::emulate(&p, b, &s, |_| {
                let _ = tx.send(());
            })
            .map(|b| b.stats.measured())
        });
        rx.recv_timeout(Duration::from_secs(10))
            .expect("the emulator serves");
        let cancel = Arc::new(AtomicBool::new(false));
        let o = SerialOptions {
            baud,
            ..SerialOptions::default()
        };
        let mut serial = Serial::open(d.to_str().unwrap(), o, cancel.clone()).unwrap();
        serial.zero().unwrap();
        let opts = RunOptions {
            cancel,
            profile: case.profile.clone(),
            sets: case.sets.clone(),
            trace: false,
            ..RunOptions::default()
        };
        let r = runtime::run_on_at(
            &case.program,
            Box::new(serial),
            opts,
            armscript::kinematics::Steps::ZERO,
        );
        assert!(r.error.is_none(), "{case_name}: {:?}", r.error);
        stop.store(true, Ordering::Relaxed);
        let measured = emu.join().unwrap().unwrap().expect("the board measured");
        let _ = std::fs::remove_file(&d);
        (r.duration_s, measured.as_secs_f64())
    }

    fn agree(runs: &[(&str, u32)]) {
        let started = Instant::now();
        let handles: Vec<_> = runs
            .iter()
            .map(|&(name, baud)| {
                let name = name.to_string();
                std::thread::spawn(move || {
                    let r = on_emulator(&name, baud);
                    (name, baud, r)
                })
            })
            .collect();
        let results: Vec<_> = handles.into_iter().map(|h| h.join().unwrap()).collect();
        // All of them said first, then judged.
        for (name, baud, (estimate, measured)) in &results {
            eprintln!(
                "{name} at {baud}: estimate {estimate:.4} s, emulator {measured:.4} s, ratio {:.4}",
                measured / estimate
            );
        }
        eprintln!("(all at once: {:.1} s)", started.elapsed().as_secs_f64());
        for (name, baud, (estimate, measured)) in &results {
            let ratio = measured / estimate;
            assert!(
                (ratio - 1.0).abs() <= 0.05,
                "{name} at {baud}: estimate {estimate} s, the emulator measured {measured} s"
            );
        }
    }

    /// Every shipped script at 115200 baud (the grasp takes about 11 s at
    /// real time), and figure9 and the grasp at 9600, where the line
    /// matters. A wall-time test: threads delayed by a busy machine make
    /// the emulator late (figure7 measured 1.049 beside a build), so it is
    /// left out of the default suite and `.ci/run` runs it on its own:
    /// `cargo test -- --ignored timing::emulator`.
    #[test]
    #[ignore]
    fn the_estimate_is_the_emulators_clock_on_every_shipped_script() {
        let names: Vec<String> = super::shipped().into_iter().map(|c| c.name).collect();
        let mut runs: Vec<(&str, u32)> = names.iter().map(|n| (n.as_str(), 115_200)).collect();
        runs.push(("figure9.arm", 9600));
        runs.push(("search_and_grasp.arm", 9600));
        agree(&runs);
    }
}

#[test]
fn arm_board_wants_a_baud_of_1_or_more() {
    let d = std::env::temp_dir().join(format!("armscript-timing-baud0-{}", std::process::id()));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_arm"))
        .args(["board", "--time-scale", "0", "--baud", "0", "--link"])
        .arg(&d)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(64));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--baud 0"), "{err}");
    assert!(!d.exists(), "no link made");
}
