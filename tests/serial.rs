//! The serial path end to end in one process, through a real pseudo-terminal:
//! the board emulator serves a simulator on a pty (in a thread), the host's
//! serial backend drives it, and the trace, report, held object and error of
//! every script equal the in-process simulator's run, in protocol version 3
//! (several increments to a command), 2 (step commands queued on the
//! board) and 1. Then the faults:
//! garbled and lost lines, a reset, a board that falls silent, a cancel
//! mid-move, and the journal: one record a session, the count exact.

use armscript::compile::Source;
use armscript::kinematics::{Arm, Steps};
use armscript::machine::board::{self, Board, BoardOptions, Faults, Stats};
use armscript::machine::serial::{Serial, SerialOptions};
use armscript::machine::sim::{Environment, Sim};
use armscript::machine::{Machine, Sensors, StepCommand};
use armscript::profile::Profile;
use armscript::runtime::{self, RunOptions, RunResult};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, mpsc};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("armscript-serial-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let p = d.join(name);
    let _ = std::fs::remove_file(&p);
    p
}

/// A test rig: a block whose face the upper beam meets at tip x ≥ 250 mm
/// while the wrist is below z = 15 mm, a wall beyond x = 320 mm below z = 50 mm
/// (home is x = 291, z = 141); touch switches that close once the
/// gripper has closed by 1200 steps; an echo that is nearest straight ahead.
struct Rig;

impl Environment for Rig {
    fn is_empty(&self) -> bool {
        false
    }
    fn sense(&self, arm: &Arm, c: &Steps) -> Sensors {
        let p = arm.pose(c);
        let blocked = p.x >= 250.0 && p.z < 15.0;
        let touch = c[5] <= -1200;
        Sensors {
            upper_blocked: blocked,
            lower_blocked: blocked && p.z < 0.0,
            touch_left: touch,
            touch_right: touch && c[5] <= -1210,
        }
    }
    fn collision(&self, arm: &Arm, c: &Steps) -> Option<String> {
        let p = arm.pose(c);
        (p.x > 320.0 && p.z < 50.0).then(|| "rig wall".to_string())
    }
    fn echo_mm(&self, arm: &Arm, c: &Steps) -> Option<f64> {
        let w = arm.pose(c).bearing;
        (w.abs() < 4.0).then(|| 200.0 + 3.0 * w.abs())
    }
    fn temperature_c(&self) -> f64 {
        25.0
    }
    fn held(&self, _: &Arm, c: &Steps) -> Option<String> {
        (c[5] <= -1210).then(|| "rig block".to_string())
    }
}

/// Builds the environment inside the emulator's thread.
type EnvFn = fn() -> Box<dyn Environment>;

fn rig() -> Box<dyn Environment> {
    Box::new(Rig)
}

fn world() -> Box<dyn Environment> {
    Box::new(armscript::world::default_world())
}

/// Scripts with guarded moves, sensor reads, ranging and a grasp, for the rig.
const GUARDED: &[(&str, &str)] = &[
    (
        "guarded-line",
        "home\nmove x=220 z=-10\nhmove dx=5 max=80 until light -> h else { print \"missed\" }\n\
         report found=h.found x=pose.x\nhmove dx=2 count=2\nvmove up dz=5 count=8 until clear -> v\n\
         report top=pose.z lit=light\nhome\n",
    ),
    (
        "grasp",
        "home\ngrip max=1800 until touch_both\nreport held=touch_both\nrange -> r\n\
         report d=r.distance\nsweep from=-6 to=6 step=2 -> s\nturn 0\ngrip open\nhome\n",
    ),
    (
        "hold",
        "home\nspeed 4\ngrip max=1800 until touch_both\nreport g=pose.grip lit=touch_left\n",
    ),
    (
        "collide",
        "home\nmove x=300 z=-10\nhmove dx=5 count=6\nhome\n",
    ),
];

struct Emu {
    path: PathBuf,
    stop: Arc<AtomicBool>,
    handle: Option<JoinHandle<std::io::Result<(Stats, Steps)>>>,
}

impl Emu {
    fn start(name: &str, env: EnvFn, opts: BoardOptions) -> Emu {
        let path = scratch(name);
        let stop = Arc::new(AtomicBool::new(false));
        let (tx, rx) = mpsc::channel();
        let (p, s) = (path.clone(), stop.clone());
        let handle = std::thread::spawn(move || {
            let sim = Sim::new(Arm::new(Profile::rm101()), env());
            let board = Board::new(Box::new(sim), opts);
            let b = board::emulate(&p, board, &s, |_| {
                let _ = tx.send(());
            })?;
            Ok((b.stats.clone(), b.physical()))
        });
        rx.recv_timeout(Duration::from_secs(5))
            .expect("the emulator did not come up");
        Emu {
            path,
            stop,
            handle: Some(handle),
        }
    }

    fn port(&self) -> &str {
        self.path.to_str().unwrap()
    }

    /// Stop it: what it did and where the arm really stands.
    fn finish(mut self) -> (Stats, Steps) {
        self.stop.store(true, Ordering::Relaxed);
        let h = self.handle.take().unwrap();
        h.join().expect("the emulator panicked").unwrap()
    }
}

impl Drop for Emu {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
        let _ = std::fs::remove_file(journal_of(&self.path));
    }
}

fn journal_of(link: &Path) -> PathBuf {
    link.with_extension("journal")
}

fn opts(time_scale: f64, faults: Faults) -> BoardOptions {
    BoardOptions {
        time_scale,
        faults,
        ..BoardOptions::default()
    }
}

/// A connected host whose arm was just zeroed, with its journal.
fn host(emu: &Emu, cancel: Arc<AtomicBool>) -> (Serial, PathBuf) {
    host_v(emu, cancel, SerialOptions::default())
}

fn host_v(emu: &Emu, cancel: Arc<AtomicBool>, opts: SerialOptions) -> (Serial, PathBuf) {
    let mut s = Serial::open(emu.port(), opts, cancel).unwrap();
    let state = journal_of(&emu.path);
    let _ = std::fs::remove_file(&state);
    let pos = s.attach_journal(&state).unwrap();
    assert!(pos.is_err(), "a new journal cannot know the pose");
    s.zero().unwrap();
    (s, state)
}

/// An emulator with faults and a zeroed host on it.
fn faulty(
    name: &str,
    env: EnvFn,
    time_scale: f64,
    faults: Faults,
) -> (Emu, Serial, PathBuf, Arc<AtomicBool>) {
    let emu = Emu::start(name, env, opts(time_scale, faults));
    let cancel = Arc::new(AtomicBool::new(false));
    let (serial, state) = host(&emu, cancel.clone());
    (emu, serial, state, cancel)
}

fn compile(text: &str) -> armscript::compile::instr::Program {
    // Shipped scripts `use` Rhai files beside them.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts");
    let src = Source::new("t.arm", text.to_string()).with_dir(dir);
    runtime::check(&src, &Profile::rm101()).unwrap()
}

/// The simulator's run, its clock assuming the version the host and the
/// emulator agree on (the trace's `t` is on the link's clock).
fn on_sim(text: &str, env: EnvFn) -> RunResult {
    let mut profile = Profile::rm101();
    profile.timing.protocol = armscript::machine::protocol::VERSION.number();
    let opts = RunOptions {
        profile,
        ..RunOptions::default()
    };
    runtime::run_sim(&compile(text), env(), opts)
}

fn on_board(serial: Serial, text: &str, cancel: Arc<AtomicBool>) -> RunResult {
    let opts = RunOptions {
        cancel,
        ..RunOptions::default()
    };
    runtime::run_on_at(
        &compile(text),
        Box::new(serial),
        opts,
        armscript::kinematics::Steps::ZERO,
    )
}

fn assert_same(name: &str, a: &RunResult, b: &RunResult) {
    assert_eq!(a.trace, b.trace, "{name}: traces differ");
    assert_eq!(a.report, b.report, "{name}: reports differ");
    assert_eq!(a.held, b.held, "{name}: held differs");
    assert_eq!(a.error, b.error, "{name}: errors differ");
    assert_eq!(a.pose, b.pose, "{name}: poses differ");
}

fn sum(r: &RunResult) -> Steps {
    r.trace
        .iter()
        .fold(armscript::kinematics::Steps::ZERO, |a, row| {
            Arm::apply(&a, &row.steps)
        })
}

/// Every script the project ships (scripts/*.arm; search_and_grasp.arm too
/// once it is there), in the default world.
fn shipped() -> Vec<(String, String)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts");
    let mut v: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "arm"))
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read_to_string(&p).unwrap())
        })
        .collect();
    v.sort();
    assert!(v.len() >= 3, "{v:?}");
    v
}

#[test]
fn every_script_runs_through_the_pty_as_on_the_simulator() {
    let mut cases: Vec<(String, String, EnvFn)> = shipped()
        .into_iter()
        .map(|(n, t)| (n, t, world as EnvFn))
        .collect();
    for (n, t) in GUARDED {
        cases.push((n.to_string(), t.to_string(), rig));
    }
    for (name, text, env) in cases {
        let expected = on_sim(&text, env);
        let (emu, serial, _, cancel) = faulty(&format!("eq-{name}"), env, 0.0, Faults::default());
        let got = on_board(serial, &text, cancel);
        assert_same(&name, &expected, &got);
        let (stats, physical) = emu.finish();
        assert_eq!(physical, sum(&expected), "{name}: the arm is elsewhere");
        assert_eq!(stats.replays, 0, "{name}");
        assert!(!expected.trace.is_empty(), "{name}: nothing moved");
    }
}

#[test]
fn the_guarded_scripts_really_trip_the_sensors() {
    let r = on_sim(GUARDED[0].1, rig);
    let found = r.report.iter().find(|(k, _)| k == "found").unwrap();
    assert_eq!(found.1, armscript::value::Value::Bool(true));
    let r = on_sim(GUARDED[1].1, rig);
    assert!(r.error.is_none(), "{:?}", r.error);
    assert_eq!(r.held.as_deref(), None, "it opened again");
    let r = on_sim(GUARDED[2].1, rig);
    assert_eq!(r.held.as_deref(), Some("rig block"));
    let r = on_sim(GUARDED[3].1, rig);
    assert!(r.error.unwrap().message.contains("rig wall"));
}

fn unique(stats: &Stats) -> bool {
    let mut e = stats.executed.clone();
    e.sort();
    e.dedup();
    e.len() == stats.executed.len()
}

#[test]
fn garbled_and_lost_lines_are_recovered_and_nothing_runs_twice() {
    let text = GUARDED[0].1;
    let expected = on_sim(text, rig);
    for spec in [
        "corrupt-reply=3,corrupt-reply=6,corrupt-reply=7",
        "drop-reply=4,drop-reply=9",
        "corrupt-command=3,corrupt-command=8",
    ] {
        let (emu, serial, _, cancel) = faulty("faulty", rig, 0.0, Faults::parse(spec).unwrap());
        let got = on_board(serial, text, cancel);
        assert_same(spec, &expected, &got);
        let (stats, physical) = emu.finish();
        assert_eq!(
            physical,
            sum(&expected),
            "{spec}: a command ran twice or not at all"
        );
        assert!(unique(&stats), "{spec}: {:?}", stats.executed);
        if spec.starts_with("corrupt-command") {
            assert!(stats.bad_lines >= 2, "{spec}: {stats:?}");
        } else {
            assert!(
                stats.replays >= 2,
                "{spec}: the host did not ask again: {stats:?}"
            );
        }
    }
}

#[test]
fn a_lost_step_reply_is_answered_from_the_board_memory() {
    // Commands 1–3 are the moves (`home` at home sends nothing), 4 the HELD
    // at the end. Each lost reply is asked for again.
    let text = "home\njoints waist=10\njoints waist=-10\nhome\n";
    let expected = on_sim(text, world);
    for k in 1..=4 {
        let faults = Faults {
            drop_reply: vec![k],
            ..Faults::default()
        };
        let (emu, serial, _, cancel) = faulty("lost-step", world, 0.0, faults);
        let got = on_board(serial, text, cancel);
        assert_same("lost step", &expected, &got);
        let (stats, physical) = emu.finish();
        assert_eq!(
            physical,
            armscript::kinematics::Steps::ZERO,
            "drop-reply={k}: moved twice"
        );
        assert_eq!(
            stats.executed.len(),
            expected.trace.len() + 1,
            "drop-reply={k}"
        );
        assert!(unique(&stats));
        assert_eq!(stats.replays, 1, "drop-reply={k}: {stats:?}");
    }
}

#[test]
fn a_garbled_link_fails_clearly_and_soon() {
    let faults = Faults {
        garble_from: Some(2),
        ..Faults::default()
    };
    let (_emu, serial, _, cancel) = faulty("garbled", world, 0.0, faults);
    let t = Instant::now();
    let got = on_board(serial, "home\njoints waist=10\njoints waist=20\n", cancel);
    let e = got.error.expect("a garbled link must fail");
    assert_eq!(e.phase.exit_code(), 74, "{e:?}");
    assert!(e.message.contains("garbled"), "{}", e.message);
    assert!(e.message.contains("checksum"), "{}", e.message);
    assert!(t.elapsed() < Duration::from_secs(2), "{:?}", t.elapsed());
}

#[test]
fn a_reset_mid_move_stops_the_run_and_the_pose_is_then_unknown() {
    let faults = Faults {
        reset_in: Some(2),
        ..Faults::default()
    };
    let (emu, serial, state, cancel) = faulty("reset", world, 0.0, faults);
    let got = on_board(
        serial,
        "home\njoints waist=10\njoints waist=20\njoints waist=30\n",
        cancel.clone(),
    );
    let e = got.error.expect("a reset must stop the run");
    assert_eq!(e.phase.exit_code(), 74);
    assert!(e.message.contains("reset"), "{}", e.message);
    // The interrupted command's row says nothing made: the host cannot know.
    assert_eq!(got.trace.len(), 2, "nothing runs after the reset");
    assert_eq!(got.trace[1].steps, armscript::kinematics::Steps::ZERO);
    // The next host cannot know where the arm is, and will not move it.
    let mut s = Serial::open(emu.port(), SerialOptions::default(), cancel).unwrap();
    let why = s.attach_journal(&state).unwrap().unwrap_err();
    assert!(why.contains("reset") || why.contains("restarted"), "{why}");
    let refused = s.step(&StepCommand {
        speed: 10,
        steps: Steps::from_slice(&[1, 0, 0, 0, 0, 0]),
        until: None,
    });
    assert!(refused.is_err());
    drop(s);
    let (stats, physical) = emu.finish();
    assert_eq!(stats.resets, 1);
    // Half of the second command was made before the reset.
    assert_eq!(physical[0], 250 + 125);
}

#[test]
fn a_board_that_falls_silent_is_noticed_within_a_second() {
    let faults = Faults {
        hang_in: Some(2),
        ..Faults::default()
    };
    // Second command: 1000 waist steps at speed 10 = 1 s; it hangs half-way.
    let (emu, serial, _, cancel) = faulty("silent", world, 1.0, faults);
    let got = on_board(serial, "joints waist=2\njoints waist=42\n", cancel);
    let failed = Instant::now();
    let e = got.error.expect("a silent board must fail the run");
    assert_eq!(e.phase.exit_code(), 74);
    assert!(e.message.contains("stopped answering"), "{}", e.message);
    let (stats, _) = emu.finish();
    let detect = failed - stats.hung_at.expect("it hung");
    eprintln!("a silent board was noticed {detect:?} after it fell silent");
    // At most 3 × 0.2 s of silence after the last heartbeat.
    assert!(detect < Duration::from_secs(1), "{detect:?}");
}

#[test]
fn cancel_stops_the_arm_at_the_next_motor_step() {
    let (emu, serial, state, cancel) = faulty("cancel", world, 1.0, Faults::default());
    let c = cancel.clone();
    let timer = std::thread::spawn(move || {
        std::thread::sleep(Duration::from_millis(400));
        c.store(true, Ordering::Relaxed);
        Instant::now()
    });
    // 1000 waist steps at speed 10: one second.
    let got = on_board(serial, "joints waist=40\njoints waist=0\n", cancel);
    let ended = Instant::now();
    let set = timer.join().unwrap();
    let e = got.error.expect("cancelled");
    assert!(e.message.contains("cancelled"), "{}", e.message);
    assert!(
        ended - set < Duration::from_millis(200),
        "{:?}",
        ended - set
    );
    assert_eq!(got.trace.len(), 1);
    let made = got.trace[0].steps;
    // The next host knows exactly where the arm stopped.
    let mut s = Serial::open(emu.port(), SerialOptions::default(), cancel_flag()).unwrap();
    assert_eq!(s.attach_journal(&state).unwrap(), Ok(made));
    drop(s);
    let (_, physical) = emu.finish();
    assert_eq!(physical, made, "host and arm disagree");
    assert!(
        (300..600).contains(&physical[0]),
        "stopped at {physical:?}, not mid-move"
    );
}

fn cancel_flag() -> Arc<AtomicBool> {
    Arc::new(AtomicBool::new(false))
}

/// The journal holds one record a session (written and synced when the
/// host attaches or zeroes), not one a command: host − board is constant
/// within a boot and the board counts every step, so the record and the
/// board's counters in the next HELLO give the exact count.
#[test]
fn the_journal_is_written_once_a_session_and_gives_the_exact_count() {
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts/figure7.arm"))
            .unwrap();
    let (emu, serial, state, cancel) = faulty("journal", world, 0.0, Faults::default());
    let zeroed = std::fs::read_to_string(&state).unwrap();
    let got = on_board(serial, &text, cancel.clone());
    assert!(got.error.is_none());
    assert!(got.trace.len() > 10);
    let after = std::fs::read_to_string(&state).unwrap();
    assert_eq!(after, zeroed, "a run writes nothing per command");
    assert_eq!(after.lines().filter(|l| !l.starts_with('#')).count(), 1);
    // A second session starts with one record of where the first ended.
    let mut s = Serial::open(emu.port(), SerialOptions::default(), cancel).unwrap();
    assert_eq!(s.attach_journal(&state).unwrap(), Ok(sum(&got)));
    let j = std::fs::read_to_string(&state).unwrap();
    let records: Vec<&str> = j.lines().filter(|l| !l.starts_with('#')).collect();
    assert_eq!(records.len(), 1, "{j}");
    let host = format!(
        "host={}",
        sum(&got)
            .first(6)
            .iter()
            .map(|x| x.to_string())
            .collect::<Vec<_>>()
            .join(",")
    );
    assert!(records[0].contains(&host), "{j}");
    drop(s);
    assert_eq!(emu.finish().1, sum(&got));
}

/// Versions 3, 2 and 1, and each side with an older other side: the host
/// speaks version 2 or 1 to a board that knows no more, and a version-1 or
/// version-2 host is served by a version-3 board. Every run equals the
/// simulator's.
#[test]
fn both_versions_give_the_simulators_runs() {
    let text = GUARDED[0].1;
    // The trace's `t` is on the link's clock: the simulator assuming the
    // version spoken keeps the same time (docs/profile.md, "Timing").
    let on_sim_as = |version: u32| {
        let mut profile = Profile::rm101();
        profile.timing.protocol = version;
        let opts = RunOptions {
            profile,
            ..RunOptions::default()
        };
        runtime::run_sim(&compile(text), rig(), opts)
    };
    for (host_version, board_fault, spoken) in [
        (3, "", 3),
        (2, "", 2),
        (1, "", 1),
        (3, "protocol=2", 2),
        (3, "protocol=1", 1),
        (2, "protocol=1", 1),
    ] {
        let expected = on_sim_as(spoken);
        let emu = Emu::start(
            &format!("versions-{host_version}-{spoken}"),
            rig,
            opts(0.0, Faults::parse(board_fault).unwrap()),
        );
        let cancel = cancel_flag();
        let o = SerialOptions {
            version: armscript::machine::protocol::Version::from_number(host_version).unwrap(),
            ..SerialOptions::default()
        };
        let (serial, _) = host_v(&emu, cancel.clone(), o);
        assert_eq!(
            serial.version().number(),
            spoken,
            "{host_version} {board_fault}"
        );
        assert_eq!(serial.caps().window, if spoken >= 2 { 4 } else { 1 });
        assert_eq!(serial.caps().frame, if spoken >= 3 { 4 } else { 1 });
        let got = on_board(serial, text, cancel);
        assert_same(&format!("v{spoken}"), &expected, &got);
        let (stats, physical) = emu.finish();
        assert_eq!(physical, sum(&expected));
        assert!(unique(&stats));
    }
}

/// At a twentieth of real time the board is still running one increment
/// when the next ones arrive: they are queued, and a guarded line's stop
/// discards the ones queued past it. The host accounts for it exactly: the
/// same trace, report and pose as the simulator, the arm where it says.
#[test]
fn a_guarded_stop_with_commands_queued_equals_the_simulator() {
    let mut skipped = 0;
    for (name, text) in GUARDED.iter().take(3) {
        let expected = on_sim(text, rig);
        let (emu, serial, _, cancel) =
            faulty(&format!("queued-{name}"), rig, 0.02, Faults::default());
        let got = on_board(serial, text, cancel);
        assert_same(name, &expected, &got);
        let (stats, physical) = emu.finish();
        assert_eq!(physical, sum(&expected), "{name}");
        assert!(unique(&stats), "{name}");
        if *name == "guarded-line" {
            assert!(
                stats.most_held >= 3,
                "{name}: nothing was queued: {stats:?}"
            );
        }
        skipped += stats.skipped;
    }
    assert!(skipped > 0, "no queued command was ever discarded");
}

#[test]
fn a_second_host_on_the_same_board_knows_the_pose() {
    let (emu, serial, state, cancel) = faulty("second", world, 0.0, Faults::default());
    let first = on_board(serial, "joints waist=12 shoulder=50\n", cancel.clone());
    let c = sum(&first);
    let mut s = Serial::open(emu.port(), SerialOptions::default(), cancel).unwrap();
    assert_eq!(s.attach_journal(&state).unwrap(), Ok(c));
    assert_eq!(s.counters(), Some(c));
    drop(s);
    assert_eq!(emu.finish().1, c);
}

#[test]
fn a_port_with_no_board_fails_within_the_handshake_time() {
    let (_master, slave) = serialport::TTYPort::pair().unwrap();
    let name = serialport::SerialPort::name(&slave).unwrap();
    drop(slave);
    let t = Instant::now();
    let opts = SerialOptions {
        handshake: Duration::from_millis(600),
        ..SerialOptions::default()
    };
    let err = Serial::open(&name, opts, Arc::new(AtomicBool::new(false)))
        .err()
        .expect("nobody answers");
    assert!(err.to_string().contains("no board answered"), "{err}");
    assert!(t.elapsed() < Duration::from_secs(2));
    let err = Serial::open(
        "/nonexistent/tty",
        SerialOptions::default(),
        Arc::new(AtomicBool::new(false)),
    )
    .err()
    .unwrap();
    assert!(err.to_string().contains("cannot open"), "{err}");
}

/// Not a check: the numbers docs/performance.md gives ("The serial link"),
/// measured in one run so their ratios can be compared on a noisy machine.
/// `cargo test --release --test suite measure_the_link -- --ignored --nocapture`
#[test]
#[ignore]
fn measure_the_link_and_the_journal() {
    use armscript::machine::journal::{Journal, Record};
    let n = 400;
    // Figure 7's increments, back and forth, so the arm stays in range.
    let cmds: Vec<StepCommand> = (0..n)
        .map(|i| {
            let s = if i % 2 == 0 { 1 } else { -1 };
            StepCommand {
                speed: 10,
                steps: Steps::from_slice(&[0, -13 * s, 26 * s, 31 * s, -31 * s, 0]),
                until: None,
            }
        })
        .collect();
    let disk = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/measure-journal");
    let tmpfs = PathBuf::from("/dev/shm/armscript-measure-journal");
    // The old scheme: a record appended and fsynced after every command.
    let run = |version: u32, journal: Option<&Path>| {
        let emu = Emu::start(
            &format!("measure-{version}"),
            world,
            opts(0.0, Faults::default()),
        );
        let o = SerialOptions {
            version: armscript::machine::protocol::Version::from_number(version).unwrap(),
            ..SerialOptions::default()
        };
        let (mut s, _) = host_v(&emu, cancel_flag(), o);
        let mut j = journal.map(|p| {
            let _ = std::fs::remove_file(p);
            Journal::open(p).unwrap().0
        });
        let t = Instant::now();
        let mut made = 0;
        let mut seq = 0;
        s.step_all(&cmds, &mut |_, r| {
            made += r.is_ok() as usize;
            seq += 1;
            if let Some(j) = &mut j {
                let rec = Record::At {
                    seq,
                    boot: 1,
                    made: Steps::from_slice(&[0, -13, 26, 31, -31, 0]),
                    board: Steps::from_slice(&[0, -13, 26, 31, -31, 0]),
                    host: Steps::from_slice(&[0, -13, 26, 31, -31, 0]),
                };
                j.append(&rec).unwrap();
            }
            true
        });
        let per = t.elapsed() / n as u32;
        assert_eq!(made, n);
        drop(s);
        per
    };
    let rows = [
        ("v1, no journal", run(1, None)),
        ("v2, no journal", run(2, None)),
        ("v1, fsync per command, disk", run(1, Some(&disk))),
        ("v1, fsync per command, tmpfs", run(1, Some(&tmpfs))),
        ("v2, fsync per command, disk", run(2, Some(&disk))),
        ("v1, no journal (again)", run(1, None)),
        ("v2, no journal (again)", run(2, None)),
    ];
    for (what, per) in rows {
        eprintln!("{what}: {per:?} a command");
    }
    // What a session costs now instead: one atomic rewrite (two fsyncs).
    for (what, p) in [("disk", &disk), ("tmpfs", &tmpfs)] {
        let (mut j, _) = Journal::open(p).unwrap();
        let t = Instant::now();
        for _ in 0..20 {
            j.restart(&Record::Zero {
                boot: 1,
                board: armscript::kinematics::Steps::ZERO,
            })
            .unwrap();
        }
        eprintln!(
            "the session's record, {what}: {:?} once a run",
            t.elapsed() / 20
        );
    }
    let _ = std::fs::remove_file(&disk);
    let _ = std::fs::remove_file(&tmpfs);
}

/// The faults again, with version 2's commands really queued (a twentieth
/// of real time): a lost or garbled reply to a queued command, a command
/// garbled on its way while others wait, are recovered by sending the
/// unanswered lines again; nothing runs twice, nothing is missed.
#[test]
fn lost_and_garbled_lines_with_commands_queued_are_recovered() {
    let text = GUARDED[0].1;
    let expected = on_sim(text, rig);
    for spec in [
        "corrupt-reply=4,corrupt-reply=5,corrupt-reply=9",
        "drop-reply=4,drop-reply=6,drop-reply=10",
        "corrupt-command=5,corrupt-command=9,corrupt-command=12",
    ] {
        let (emu, serial, _, cancel) =
            faulty("queued-faults", rig, 0.02, Faults::parse(spec).unwrap());
        let got = on_board(serial, text, cancel);
        assert_same(spec, &expected, &got);
        let (stats, physical) = emu.finish();
        assert_eq!(
            physical,
            sum(&expected),
            "{spec}: a command ran twice or not at all"
        );
        assert!(unique(&stats), "{spec}: {:?}", stats.executed);
        assert!(
            stats.most_held >= 3,
            "{spec}: nothing was queued: {stats:?}"
        );
        if spec.starts_with("corrupt-command") {
            assert!(stats.bad_lines >= 3, "{spec}: {stats:?}");
        } else {
            assert!(
                stats.replays >= 1,
                "{spec}: the host did not ask again: {stats:?}"
            );
        }
    }
}

/// Run `f` in a thread; its value, or a failure if it takes longer than `limit`
/// (a hang must fail the test, not stall the suite).
fn within<T: Send + 'static>(limit: Duration, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(limit)
        .unwrap_or_else(|_| panic!("did not finish within {limit:?}"))
}

#[test]
fn a_board_that_answers_busy_for_ever_is_a_fault_and_the_pose_unknown() {
    for version in [2, 1] {
        let faults = Faults {
            stall_in: Some(2),
            ..Faults::default()
        };
        // The second command: 1000 waist steps at speed 10, 1 s; it stalls
        // half-way and the board answers BUSY for ever.
        let emu = Emu::start(&format!("stall{version}"), world, opts(1.0, faults));
        let cancel = Arc::new(AtomicBool::new(false));
        let sopts = SerialOptions {
            version: armscript::machine::protocol::Version::from_number(version).unwrap(),
            ..SerialOptions::default()
        };
        let (serial, _) = host_v(&emu, cancel.clone(), sopts);
        let t = Instant::now();
        let (code, message, note) = within(Duration::from_secs(20), move || {
            let got = on_board(
                serial,
                "joints waist=2\njoints waist=42\njoints waist=0\n",
                cancel,
            );
            let e = got.error.expect("a stalled board must fail the run");
            (e.phase.exit_code(), e.message, e.note)
        });
        assert_eq!(code, 74, "v{version}: {message}");
        assert!(
            message.contains("made no progress"),
            "v{version}: {message}"
        );
        // 1 s + 2 × 1 s without progress, after the half second it moved.
        assert!(
            t.elapsed() < Duration::from_secs(6),
            "v{version}: {:?}",
            t.elapsed()
        );
        let note = note.unwrap_or_default();
        assert!(
            note.contains("unknown since step command 2"),
            "v{version}: {note}"
        );
        assert!(
            !note.contains("stopped at"),
            "v{version}: no guessed pose: {note}"
        );
        emu.finish();
    }
}

#[test]
fn a_malformed_hello_is_reported_as_such() {
    let faults = Faults {
        bad_hello: true,
        ..Faults::default()
    };
    let emu = Emu::start("badhello", world, opts(0.0, faults));
    let o = SerialOptions {
        handshake: Duration::from_millis(600),
        ..SerialOptions::default()
    };
    let err = Serial::open(emu.port(), o, Arc::new(AtomicBool::new(false)))
        .err()
        .expect("no usable HELLO");
    let m = err.to_string();
    assert!(m.contains("not with a HELLO armscript can read"), "{m}");
    assert!(m.contains("HELLO 3 boot=?"), "the line is quoted: {m}");
    assert!(!m.contains("no board answered"), "{m}");
    emu.finish();
}

#[test]
fn commands_beyond_the_boards_max_steps_are_split() {
    let script = "home\njoints waist=30 shoulder=60\nmove x=220 z=80\nhmove dx=5 count=3\n\
                  grip max=1800 until touch_both\nreport g=pose.grip\nhome\n";
    let sim = on_sim(script, rig);
    assert!(sim.error.is_none(), "{:?}", sim.error);
    for version in [2, 1] {
        let mut o = opts(0.0, Faults::default());
        o.caps.max_steps = 100;
        let emu = Emu::start(&format!("split{version}"), rig, o);
        let cancel = Arc::new(AtomicBool::new(false));
        let sopts = SerialOptions {
            version: armscript::machine::protocol::Version::from_number(version).unwrap(),
            ..SerialOptions::default()
        };
        let (serial, _) = host_v(&emu, cancel.clone(), sopts);
        let got = on_board(serial, script, cancel);
        assert!(got.error.is_none(), "v{version}: {:?}", got.error);
        assert!(
            got.trace.len() > sim.trace.len(),
            "v{version}: split into more commands"
        );
        assert!(
            got.trace
                .iter()
                .all(|r| r.steps.iter().all(|s| s.abs() <= 100))
        );
        assert_eq!(got.report, sim.report, "v{version}");
        assert_eq!(sum(&got), sum(&sim), "v{version}: the same steps in all");
        let (_, physical) = emu.finish();
        assert_eq!(physical, sum(&sim), "v{version}");
    }
}

#[test]
fn the_emulator_does_not_wait_for_a_host_that_never_reads() {
    use armscript::machine::protocol::{Command, Request, next_seq};
    let emu = Emu::start("noreader", world, opts(0.0, Faults::default()));
    let mut port = serialport::new(emu.port(), 115_200)
        .timeout(Duration::from_secs(5))
        .open()
        .unwrap();
    // A HELLO and thousands of SENSEs, never reading a reply: far more than
    // a pty holds.
    let mut text = String::new();
    let mut seq = 1;
    text.push_str(
        &Request {
            seq,
            cmd: Command::Hello { version: 1 },
        }
        .line(),
    );
    for _ in 0..4000 {
        seq = next_seq(seq);
        text.push_str(
            &Request {
                seq,
                cmd: Command::Sense,
            }
            .line(),
        );
    }
    std::io::Write::write_all(&mut port, text.as_bytes()).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let (stats, _) = within(Duration::from_secs(3), move || emu.finish());
    assert!(
        stats.dropped > 0,
        "replies were dropped, not waited on: {stats:?}"
    );
    drop(port);
}

#[test]
fn a_second_emulator_refuses_a_link_in_use() {
    let emu = Emu::start("inuse", world, opts(0.0, Faults::default()));
    let sim = Sim::new(Arm::new(Profile::rm101()), world());
    let board = Board::new(Box::new(sim), opts(0.0, Faults::default()));
    let stop = AtomicBool::new(false);
    let err = board::emulate(&emu.path, board, &stop, |_| panic!("it must not serve"))
        .err()
        .expect("the link is in use");
    assert_eq!(err.kind(), std::io::ErrorKind::AddrInUse, "{err}");
    assert!(err.to_string().contains("in use"), "{err}");
    // The first one's link is untouched and still serves.
    let (s, _) = host(&emu, Arc::new(AtomicBool::new(false)));
    drop(s);
    emu.finish();
}

/// The line of a run's error.
fn error_line(text: &str, e: &armscript::diag::Error) -> usize {
    armscript::source::line_col(text, e.span.expect("a located error").start).0
}

#[test]
fn a_reset_during_a_command_sent_ahead_is_the_error_of_the_statement_that_sent_it() {
    // Version 2 sends each unguarded `joints` ahead (0.25 s of motion each,
    // at real time): the host is statements further on, at most at the
    // `print`, when the board resets during command 2, sent by line 2.
    let text = "joints waist=10\njoints waist=20\njoints waist=30\njoints waist=40\nprint 1\n";
    let faults = Faults {
        reset_in: Some(2),
        ..Faults::default()
    };
    let (emu, serial, _, cancel) = faulty("late-reset", world, 1.0, faults);
    let got = on_board(serial, text, cancel);
    let e = got.error.expect("a reset must stop the run");
    assert_eq!(e.phase.exit_code(), 74, "{}", e.message);
    assert!(e.message.contains("reset"), "{}", e.message);
    assert_eq!(error_line(text, &e), 2, "{}", e.message);
    // Line 1's command ran; line 2's made what nobody knows; none after.
    let lines: Vec<usize> = got.trace.iter().map(|r| r.line).collect();
    assert_eq!(lines, [1, 2]);
    assert_eq!(got.trace[1].steps, armscript::kinematics::Steps::ZERO);
    let (stats, _) = emu.finish();
    assert!(
        stats.most_held >= 2,
        "the next statement's command was not sent ahead: {stats:?}"
    );
}

#[test]
fn a_stall_of_a_command_sent_ahead_is_the_error_of_the_statement_that_sent_it() {
    // Line 1's 1000 waist steps (1 s) stall half-way; the host has gone on
    // to line 2 (sent ahead) and waits at the `print` of line 3.
    let text = "joints waist=40\njoints waist=0\nprint 1\n";
    let faults = Faults {
        stall_in: Some(1),
        ..Faults::default()
    };
    let emu = Emu::start("late-stall", world, opts(1.0, faults));
    let cancel = Arc::new(AtomicBool::new(false));
    let (serial, _) = host(&emu, cancel.clone());
    let (line, code, message, lines) = within(Duration::from_secs(20), move || {
        let got = on_board(serial, text, cancel);
        let e = got.error.expect("a stalled board must fail the run");
        let lines: Vec<usize> = got.trace.iter().map(|r| r.line).collect();
        (error_line(text, &e), e.phase.exit_code(), e.message, lines)
    });
    assert_eq!(code, 74, "{message}");
    assert!(message.contains("made no progress"), "{message}");
    assert_eq!(line, 1, "{message}");
    assert_eq!(lines, [1], "line 2's command never ran and has no row");
    let (stats, _) = emu.finish();
    assert!(
        stats.most_held >= 2,
        "line 2's command was not sent ahead: {stats:?}"
    );
}

/// An arm with more motors than the board drives is refused at HELLO,
/// before anything moves; one with fewer is spoken to with zeros for the rest.
#[test]
fn a_profile_with_more_motors_than_the_board_is_refused_at_hello() {
    let mut o = opts(0.0, Faults::default());
    o.caps.motors = 4;
    let emu = Emu::start("four-motors", world, o);
    let five = SerialOptions {
        motors: 5,
        ..SerialOptions::default()
    };
    let e = match Serial::open(emu.port(), five, cancel_flag()) {
        Ok(_) => panic!("a 5-motor arm on a 4-motor board was accepted"),
        Err(e) => e.to_string(),
    };
    assert!(
        e.contains("the profile's arm has 5 motors") && e.contains("drives 4"),
        "{e}"
    );
    let four = SerialOptions {
        motors: 4,
        ..SerialOptions::default()
    };
    assert!(Serial::open(emu.port(), four, cancel_flag()).is_ok());
}

/// Not a check: the figures of docs/performance.md's "The wire (issue 26,
/// item 5)", versions 2 and 3 side by side in one run. Figure 7's line in
/// 0.5 mm increments at speed 20 on the emulator at real time and 115200
/// baud: the run on the board's own clock (first command to last reply)
/// over the motors' own time, and the bytes per increment each way.
/// `cargo test --release --test suite measure_the_wire -- --ignored --nocapture`
#[test]
#[ignore]
fn measure_the_wire() {
    use armscript::machine::protocol::{Reply, Response, Version};
    use armscript::machine::sim::EmptyWorld;
    let text = "home\nturn -30\njoints shoulder=41 elbow=111.32\nspeed 20\n\
                hmove z=-10 dx=0.5 count=190\n";
    let sim = runtime::run_sim(
        &compile(text),
        Box::new(EmptyWorld::default()),
        RunOptions::default(),
    );
    let cmds: Vec<StepCommand> = sim
        .trace
        .iter()
        .filter(|r| r.line == 5)
        .map(|r| StepCommand {
            speed: 20,
            steps: r.steps,
            until: None,
        })
        .collect();
    assert_eq!(cmds.len(), 190);
    let ticks: u64 = cmds
        .iter()
        .map(|c| armscript::machine::ticks(&c.steps))
        .sum();
    let motors = ticks as f64 / 2000.0;
    let empty = || -> Box<dyn Environment> { Box::new(EmptyWorld::default()) };
    for round in 0..3 {
        for version in [2, 3] {
            let o = BoardOptions {
                baud: 115_200,
                ..opts(1.0, Faults::default())
            };
            let emu = Emu::start(&format!("wire-{version}-{round}"), empty, o);
            let so = SerialOptions {
                version: Version::from_number(version).unwrap(),
                ..SerialOptions::default()
            };
            let (mut s, _) = host_v(&emu, cancel_flag(), so);
            let hello = Response {
                seq: 1,
                reply: Reply::Hello {
                    version: s.version(),
                    boot: s.boot(),
                    caps: s.caps(),
                    pos: Steps::ZERO,
                },
            }
            .line()
            .len()
                - 1
                + s.board_counters().0[..6].iter().map(|_| 0).sum::<usize>();
            let mut ok = 0;
            s.step_all(&cmds, &mut |_, r| {
                ok += r.is_ok() as usize;
                true
            });
            assert_eq!(ok, cmds.len());
            drop(s);
            let (stats, _) = emu.finish();
            let took = stats.measured().unwrap().as_secs_f64();
            // The clock's model of the same run (no latency of its own).
            let mut clock = armscript::machine::timing::Clock::assumed(&{
                let mut t = Profile::rm101().timing;
                t.protocol = version;
                t
            });
            clock.batch(&cmds);
            for c in &cmds {
                clock.motion(c, &c.steps, false);
            }
            clock.settle();
            eprintln!("v{version}: the clock says {:.3}x", clock.end() / motors);
            let n = cmds.len() as f64;
            // The HELLO reply's bytes are counted from the HELLO on: its
            // sequence number has up to five digits (`seq: 1` writes one).
            let (sent, back) = (stats.bytes.0 as f64, stats.bytes.1 as f64);
            eprintln!(
                "v{version}: {:.1} ms for {:.1} ms of motor time ({:.3}x); {:.1} bytes/increment \
                 to the board, {:.1} back (less the HELLO reply, about {hello} bytes: {:.1})",
                took * 1000.0,
                motors * 1000.0,
                took / motors,
                sent / n,
                back / n,
                (back - hello as f64 - 4.0) / n,
            );
        }
    }
}
