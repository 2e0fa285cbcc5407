//! The board emulator: any [`Machine`] (the simulator) served as a driver
//! board speaking the protocol of [`super::protocol`], one motor step at a
//! time in (scaled) real time, over a pseudo-terminal. [`Board`] is the
//! protocol state machine without I/O (sessions, sequence numbers, replays,
//! motions, heartbeats, injected faults); [`Link`] and [`serve`] put it on a pty.

use super::protocol::{
    self, Caps, Command, CondTable, ErrCode, Reply, Request, Response, Seq, Why, next_seq,
    sensor_bits, table_holds,
};
use super::{Machine, MachineError, StepCommand, interpolate, ticks};
use crate::kinematics::{Arm, Steps};
use std::time::{Duration, Instant};

/// Faults to inject, for tests and for trying the host's recovery by hand.
/// `N` counts the commands executed since the board started, from 1, HELLO
/// excepted; a reply fault hits the final reply to command `N`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Faults {
    /// Corrupt one character of the reply to these commands (the stored copy stays good).
    pub corrupt_reply: Vec<u64>,
    /// Do not send the reply to these commands (they were still executed).
    pub drop_reply: Vec<u64>,
    /// Treat these received lines (counted from 1, HELLO included) as
    /// corrupted on the way in.
    pub corrupt_command: Vec<u64>,
    /// Reset (new boot, counters and session lost) during this executed
    /// command: half-way through a motion, before the reply otherwise.
    pub reset_in: Option<u64>,
    /// Fall silent for good during this executed command (like a crash that
    /// keeps the port open).
    pub hang_in: Option<u64>,
    /// Corrupt every line sent from command `N` on.
    pub garble_from: Option<u64>,
}

impl Faults {
    /// `corrupt-reply=3,drop-reply=5,corrupt-command=2,reset-in=4,hang-in=6,garble-from=9`
    /// (keys may repeat).
    pub fn parse(spec: &str) -> Result<Faults, String> {
        let mut f = Faults::default();
        for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let (k, v) = item
                .split_once('=')
                .ok_or_else(|| format!("fault `{item}`: expected NAME=N"))?;
            let n: u64 = v
                .trim()
                .parse()
                .ok()
                .filter(|n| *n > 0)
                .ok_or_else(|| format!("fault `{item}`: N must be a whole number from 1"))?;
            match k.trim() {
                "corrupt-reply" => f.corrupt_reply.push(n),
                "drop-reply" => f.drop_reply.push(n),
                "corrupt-command" => f.corrupt_command.push(n),
                "reset-in" => f.reset_in = Some(n),
                "hang-in" => f.hang_in = Some(n),
                "garble-from" => f.garble_from = Some(n),
                other => {
                    return Err(format!(
                        "unknown fault `{other}` (known: corrupt-reply, drop-reply, \
                         corrupt-command, reset-in, hang-in, garble-from)"
                    ));
                }
            }
        }
        Ok(f)
    }
}

/// How the emulator behaves.
#[derive(Debug, Clone)]
pub struct BoardOptions {
    /// Multiplies every motion's duration: 1 is real time, 0 as fast as possible.
    pub time_scale: f64,
    pub faults: Faults,
    /// The first boot id (a real board takes a new one at every start).
    pub boot: u32,
    pub caps: Caps,
}

impl Default for BoardOptions {
    fn default() -> Self {
        BoardOptions {
            time_scale: 1.0,
            faults: Faults::default(),
            boot: fresh_boot_id(),
            caps: Caps {
                held: true,
                ..Caps::default()
            },
        }
    }
}

/// A boot id unlikely to repeat: time and process id mixed.
pub fn fresh_boot_id() -> u32 {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    let x = t ^ (std::process::id() as u64).rotate_left(32);
    let x = x.wrapping_mul(0x9E37_79B9_7F4A_7C15);
    ((x >> 32) as u32).max(1)
}

/// What the board did, for tests and the summary at exit.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Stats {
    /// (boot, seq) of every command executed, HELLO excepted.
    pub executed: Vec<(u32, Seq)>,
    /// Stored replies sent again for a repeated sequence number.
    pub replays: u64,
    /// Lines received that could not be used.
    pub bad_lines: u64,
    pub resets: u64,
    /// When the `hang-in` fault struck.
    pub hung_at: Option<Instant>,
}

struct Session {
    last: Seq,
    /// The reply to `last`, once it is known.
    reply: Option<String>,
}

struct Motion {
    seq: Seq,
    /// Which executed command it is.
    nth: u64,
    speed: u32,
    steps: Steps,
    n: u64,
    t: u64,
    until: Option<CondTable>,
    start: Instant,
    period: Duration,
    last_beat: Instant,
    made: Steps,
    /// Inject this fault at tick `n / 2`.
    fault: Option<Fault>,
}

#[derive(Debug, Clone, Copy)]
enum Fault {
    Reset,
    Hang,
}

/// The board: protocol state and the machine it drives.
pub struct Board {
    machine: Box<dyn Machine>,
    opts: BoardOptions,
    boot: u32,
    pos: Steps,
    /// Where the arm really is: every step made since the emulator started,
    /// across resets (which only a board's memory forgets).
    physical: Steps,
    session: Option<Session>,
    motion: Option<Motion>,
    rx: Vec<u8>,
    rx_overflow: bool,
    out: Vec<String>,
    lines_in: u64,
    commands: u64,
    hung: bool,
    pub stats: Stats,
}

impl Board {
    /// A board that has just started: it announces itself with BOOT.
    pub fn new(machine: Box<dyn Machine>, opts: BoardOptions) -> Board {
        let boot = opts.boot;
        let mut b = Board {
            machine,
            opts,
            boot,
            pos: [0; 6],
            physical: [0; 6],
            session: None,
            motion: None,
            rx: Vec::new(),
            rx_overflow: false,
            out: Vec::new(),
            lines_in: 0,
            commands: 0,
            hung: false,
            stats: Stats::default(),
        };
        b.send(
            0,
            Reply::Boot {
                boot,
                version: protocol::VERSION,
            },
        );
        b
    }

    /// The board's step counters since it started.
    pub fn pos(&self) -> Steps {
        self.pos
    }

    pub fn boot(&self) -> u32 {
        self.boot
    }

    /// The arm's true step counters since the emulator started.
    pub fn physical(&self) -> Steps {
        self.physical
    }

    /// What the emulator says when it stops (tests read the `counters` line).
    pub fn summary(&self) -> String {
        let c = |v: &Steps| v.map(|x| x.to_string()).join(" ");
        format!(
            "counters {}\nboard {} boot {:08X}\nexecuted {} replayed {} bad-lines {} resets {}\n",
            c(&self.physical),
            c(&self.pos),
            self.boot,
            self.stats.executed.len(),
            self.stats.replays,
            self.stats.bad_lines,
            self.stats.resets
        )
    }

    pub fn is_moving(&self) -> bool {
        self.motion.is_some()
    }

    pub fn machine(&mut self) -> &mut dyn Machine {
        self.machine.as_mut()
    }

    /// Lines to transmit, in order.
    pub fn take_output(&mut self) -> Vec<String> {
        std::mem::take(&mut self.out)
    }

    /// How long the I/O loop may wait for input before calling [`Board::poll`].
    pub fn next_wake(&self, now: Instant) -> Duration {
        let idle = Duration::from_millis(20);
        match &self.motion {
            Some(m) if !self.hung => {
                let next = m.period.as_secs_f64() * (m.t + 1) as f64;
                let left = next - now.saturating_duration_since(m.start).as_secs_f64();
                Duration::from_secs_f64(left.clamp(0.0, idle.as_secs_f64()))
            }
            _ => idle,
        }
    }

    /// Bytes received.
    pub fn input(&mut self, bytes: &[u8], now: Instant) {
        if self.hung {
            return;
        }
        // Bring the motion up to now first: a STOP acts at the step it arrives.
        self.poll(now);
        for &b in bytes {
            if b == b'\n' {
                let line = std::mem::take(&mut self.rx);
                if std::mem::take(&mut self.rx_overflow) {
                    self.stats.bad_lines += 1;
                    self.send(
                        0,
                        Reply::Err {
                            code: ErrCode::Syntax,
                            text: "line too long".into(),
                        },
                    );
                } else if !line.is_empty() && line != b"\r" {
                    self.line(line, now);
                }
            } else if self.rx.len() > protocol::MAX_LINE + 2 {
                self.rx_overflow = true;
            } else {
                self.rx.push(b);
            }
        }
        self.poll(now);
    }

    fn line(&mut self, mut raw: Vec<u8>, now: Instant) {
        self.lines_in += 1;
        if self.opts.faults.corrupt_command.contains(&self.lines_in) {
            corrupt(&mut raw);
        }
        match protocol::parse_request(&raw) {
            Ok(req) => self.request(req, now),
            Err(bad) => {
                self.stats.bad_lines += 1;
                let err = Reply::Err {
                    code: bad.code,
                    text: bad.text,
                };
                match bad.seq {
                    // A readable number on a well-framed line: it is consumed like
                    // any command, so a repeat gets the same answer.
                    Some(seq) => self.sequenced(seq, now, Err(err)),
                    None => self.send(0, err),
                }
            }
        }
    }

    fn request(&mut self, req: Request, now: Instant) {
        if let Command::Hello { version } = req.cmd {
            if version != protocol::VERSION {
                let text = format!("this board speaks protocol {}", protocol::VERSION);
                self.send(
                    req.seq,
                    Reply::Err {
                        code: ErrCode::Version,
                        text,
                    },
                );
                return;
            }
            self.end_motion(Why::Stop);
            self.session = Some(Session {
                last: req.seq,
                reply: None,
            });
            let hello = Reply::Hello {
                version: protocol::VERSION,
                boot: self.boot,
                caps: self.opts.caps,
                pos: self.pos,
            };
            self.finish(req.seq, hello, 0);
            return;
        }
        self.sequenced(req.seq, now, Ok(req.cmd));
    }

    /// The sequence-number rules, then the command (or its parse error).
    fn sequenced(&mut self, seq: Seq, now: Instant, cmd: Result<Command, Reply>) {
        let Some(session) = &self.session else {
            let text = "no HELLO since the board started".to_string();
            self.send(
                seq,
                Reply::Err {
                    code: ErrCode::NoSession,
                    text,
                },
            );
            return;
        };
        let last = session.last;
        if seq == last {
            match (&self.motion, &session.reply) {
                (Some(m), _) if m.seq == seq => {
                    let busy = Reply::Busy {
                        done: m.t,
                        total: m.n,
                    };
                    self.send(seq, busy);
                }
                (_, Some(line)) => {
                    let line = line.clone();
                    self.stats.replays += 1;
                    self.transmit(line);
                }
                // ok: a session's last number has a reply unless its motion runs.
                (_, None) => {}
            }
            return;
        }
        if seq != next_seq(last) {
            let text = format!("expected {} (or {last} again)", next_seq(last));
            self.send(
                seq,
                Reply::Err {
                    code: ErrCode::Seq,
                    text,
                },
            );
            return;
        }
        if self.motion.is_some() && cmd != Ok(Command::Stop) {
            let text = "the motors are running: only STOP or HELLO now".to_string();
            self.send(
                seq,
                Reply::Err {
                    code: ErrCode::Busy,
                    text,
                },
            );
            return;
        }
        self.session = Some(Session {
            last: seq,
            reply: None,
        });
        let cmd = match cmd {
            Ok(c) => c,
            Err(reply) => return self.finish(seq, reply, 0),
        };
        self.commands += 1;
        self.stats.executed.push((self.boot, seq));
        let fault = self.fault_now();
        if let Some(m) = cmd.motion() {
            return self.start_motion(seq, m, fault, now);
        }
        match fault {
            Some(Fault::Reset) => return self.reset(),
            Some(Fault::Hang) => return self.hang(),
            None => {}
        }
        let reply = match cmd {
            Command::Stop => {
                self.end_motion(Why::Stop);
                Reply::Stopped { pos: self.pos }
            }
            Command::Sense => match self.machine.sensors() {
                Ok(s) => Reply::Sense {
                    sensors: sensor_bits(&s),
                },
                Err(e) => machine_err(e),
            },
            Command::Range => match self.machine.range() {
                Ok(count) => Reply::Range { count },
                Err(e) => machine_err(e),
            },
            Command::Held => Reply::Held {
                name: self.machine.held(),
            },
            // ok: HELLO and motions are handled above.
            _ => return,
        };
        self.finish(seq, reply, self.commands);
    }

    fn fault_now(&mut self) -> Option<Fault> {
        let f = &mut self.opts.faults;
        if f.reset_in == Some(self.commands) {
            f.reset_in = None;
            return Some(Fault::Reset);
        }
        if f.hang_in == Some(self.commands) {
            return Some(Fault::Hang);
        }
        None
    }

    fn start_motion(
        &mut self,
        seq: Seq,
        (steps, until, speed): (Steps, Option<CondTable>, u32),
        fault: Option<Fault>,
        now: Instant,
    ) {
        let max = self.opts.caps.max_steps;
        if speed == 0 || steps.iter().any(|s| s.unsigned_abs() > max.unsigned_abs()) {
            let text = format!("speed must be 1 or more and each count within ±{max}");
            return self.finish(
                seq,
                Reply::Err {
                    code: ErrCode::Range,
                    text,
                },
                self.commands,
            );
        }
        let rate = speed as f64 * self.opts.caps.rate as f64;
        // An hour a step is as slow as anyone will want to watch.
        let slowest = Duration::from_secs(3600);
        let period = Duration::try_from_secs_f64(self.opts.time_scale.max(0.0) / rate)
            .map_or(slowest, |p| p.min(slowest));
        self.motion = Some(Motion {
            seq,
            nth: self.commands,
            speed,
            steps,
            n: ticks(&steps),
            t: 0,
            until,
            start: now,
            period,
            last_beat: now,
            made: [0; 6],
            fault,
        });
        // The condition is looked at before the first step too.
        if self.condition_holds() {
            return self.end_motion(Why::Cond);
        }
        self.poll(now);
    }

    fn condition_holds(&mut self) -> bool {
        let Some(t) = self.motion.as_ref().and_then(|m| m.until) else {
            return false;
        };
        match self.machine.sensors() {
            Ok(s) => table_holds(t, sensor_bits(&s)),
            Err(_) => true,
        }
    }

    /// Advance the running motion to `now`.
    pub fn poll(&mut self, now: Instant) {
        if self.hung {
            return;
        }
        loop {
            let Some(m) = &mut self.motion else { return };
            if m.t >= m.n {
                return self.end_motion(Why::End);
            }
            let due = if m.period.is_zero() {
                m.n
            } else {
                let p = m.period.as_secs_f64();
                ((now.saturating_duration_since(m.start).as_secs_f64() / p) as u64).min(m.n)
            };
            if m.t >= due {
                break;
            }
            if m.t == m.n / 2
                && let Some(f) = m.fault.take()
            {
                return match f {
                    Fault::Reset => self.reset(),
                    Fault::Hang => self.hang(),
                };
            }
            m.t += 1;
            let (a, b) = (
                interpolate(&m.steps, m.t - 1, m.n),
                interpolate(&m.steps, m.t, m.n),
            );
            let d: Steps = std::array::from_fn(|i| b[i] - a[i]);
            let cmd = StepCommand {
                speed: m.speed,
                steps: d,
                until: None,
            };
            match self.machine.step(&cmd) {
                Ok(r) => self.moved(&r.made),
                Err(MachineError::Collision { message, made }) => {
                    self.moved(&made);
                    return self.end_motion_with(Why::Hit, message);
                }
                Err(e) => return self.end_motion_with(Why::Hit, e.to_string()),
            }
            if self.condition_holds() {
                return self.end_motion(Why::Cond);
            }
        }
        if let Some(m) = &mut self.motion {
            let beat = Duration::from_millis(self.opts.caps.heartbeat_ms as u64);
            if now.saturating_duration_since(m.last_beat) >= beat {
                m.last_beat = now;
                let (seq, done, total) = (m.seq, m.t, m.n);
                self.send(seq, Reply::Busy { done, total });
            }
        }
    }

    fn moved(&mut self, d: &Steps) {
        self.pos = Arm::apply(&self.pos, d);
        self.physical = Arm::apply(&self.physical, d);
        if let Some(m) = &mut self.motion {
            m.made = Arm::apply(&m.made, d);
        }
    }

    fn end_motion(&mut self, why: Why) {
        self.end_motion_with(why, String::new());
    }

    fn end_motion_with(&mut self, why: Why, note: String) {
        let Some(m) = self.motion.take() else { return };
        let sensors = self.machine.sensors().map_or(0, |s| sensor_bits(&s));
        let done = Reply::Done {
            why,
            sensors,
            made: m.made,
            note,
        };
        self.finish(m.seq, done, m.nth);
    }

    /// A reset: motion stops where it is, the counters and session are gone,
    /// and the board announces a new boot.
    fn reset(&mut self) {
        self.motion = None;
        self.session = None;
        self.pos = [0; 6];
        self.boot = self.boot.wrapping_mul(0x0101_0101).wrapping_add(0x9E37) | 1;
        self.stats.resets += 1;
        self.rx.clear();
        let (boot, version) = (self.boot, protocol::VERSION);
        self.send(0, Reply::Boot { boot, version });
    }

    fn hang(&mut self) {
        self.hung = true;
        self.stats.hung_at = Some(Instant::now());
        self.out.clear();
    }

    /// The final reply to `seq`: stored for replays, then sent (or not: faults).
    fn finish(&mut self, seq: Seq, reply: Reply, nth: u64) {
        let line = Response { seq, reply }.line();
        if let Some(s) = &mut self.session
            && s.last == seq
        {
            s.reply = Some(line.clone());
        }
        let f = &self.opts.faults;
        if f.drop_reply.contains(&nth) {
            return;
        }
        let mut line = line;
        if f.corrupt_reply.contains(&nth) {
            line = corrupted(&line);
        }
        self.transmit(line);
    }

    fn send(&mut self, seq: Seq, reply: Reply) {
        self.transmit(Response { seq, reply }.line());
    }

    fn transmit(&mut self, line: String) {
        if self.hung {
            return;
        }
        let garble = self
            .opts
            .faults
            .garble_from
            .is_some_and(|k| self.commands >= k);
        self.out.push(if garble { corrupted(&line) } else { line });
    }
}

fn machine_err(e: MachineError) -> Reply {
    Reply::Err {
        code: ErrCode::Other("machine".into()),
        text: e.to_string(),
    }
}

/// Flip one bit of a character in the middle of the line (never the newline).
fn corrupt(raw: &mut [u8]) {
    if raw.len() > 2 {
        let i = raw.len() / 2;
        raw[i] ^= 0x04;
    }
}

fn corrupted(line: &str) -> String {
    let mut b = line.as_bytes().to_vec();
    corrupt(&mut b);
    String::from_utf8_lossy(&b).into_owned()
}

#[cfg(unix)]
pub use pty::{Link, emulate, serve};

#[cfg(unix)]
mod pty {
    use super::Board;
    use serialport::{SerialPort, TTYPort};
    use std::io::{self, Read, Write};
    use std::os::unix::io::AsRawFd;
    use std::path::{Path, PathBuf};
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::time::{Duration, Instant};

    /// A pseudo-terminal pair with a symlink at `path` to the side the host opens.
    pub struct Link {
        master: TTYPort,
        // Held open so the pty survives hosts coming and going.
        slave: TTYPort,
        path: PathBuf,
        target: String,
    }

    impl Link {
        pub fn create(path: &Path) -> io::Result<Link> {
            let (master, slave) = TTYPort::pair().map_err(io::Error::other)?;
            let target = slave
                .name()
                .ok_or_else(|| io::Error::other("the pseudo-terminal has no name"))?;
            match std::fs::symlink_metadata(path) {
                Ok(m) if m.file_type().is_symlink() => std::fs::remove_file(path)?,
                Ok(_) => {
                    return Err(io::Error::new(
                        io::ErrorKind::AlreadyExists,
                        format!("{} exists and is not a symlink", path.display()),
                    ));
                }
                Err(_) => {}
            }
            std::os::unix::fs::symlink(&target, path)?;
            Ok(Link {
                master,
                slave,
                path: path.to_path_buf(),
                target,
            })
        }

        /// The pty device the symlink points to.
        pub fn device(&self) -> &str {
            &self.target
        }

        pub fn path(&self) -> &Path {
            &self.path
        }

        /// A host killed without closing leaves the tty's exclusive flag set,
        /// and only root could open it again: clear it. The host's own flock
        /// still keeps a second host out while one is connected.
        fn clear_exclusive(&self) {
            // SAFETY: TIOCNXCL takes no argument; the fd is open for `self`'s life.
            unsafe {
                libc::ioctl(self.slave.as_raw_fd(), libc::TIOCNXCL);
            }
        }
    }

    impl Drop for Link {
        fn drop(&mut self) {
            if std::fs::read_link(&self.path).is_ok_and(|t| t == Path::new(&self.target)) {
                let _ = std::fs::remove_file(&self.path);
            }
        }
    }

    /// Create the link at `path`, say where it is, serve until `stop` is set,
    /// and hand back the board (its counters and statistics).
    pub fn emulate(
        path: &Path,
        mut board: Board,
        stop: &AtomicBool,
        ready: impl FnOnce(&Link),
    ) -> io::Result<Board> {
        let mut link = Link::create(path)?;
        ready(&link);
        serve(&mut link, &mut board, stop)?;
        Ok(board)
    }

    /// Serve the board on the link until `stop` is set.
    pub fn serve(link: &mut Link, board: &mut Board, stop: &AtomicBool) -> io::Result<()> {
        let mut buf = [0u8; 256];
        let mut last_clear = Instant::now();
        link.clear_exclusive();
        while !stop.load(Ordering::Relaxed) {
            let now = Instant::now();
            let wait = board.next_wake(now).max(Duration::from_millis(1));
            link.master.set_timeout(wait).map_err(io::Error::other)?;
            match link.master.read(&mut buf) {
                Ok(n) => board.input(&buf[..n], Instant::now()),
                Err(e) if e.kind() == io::ErrorKind::TimedOut => {}
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                // No host side open (cannot happen while `slave` is held): wait.
                Err(_) => std::thread::sleep(Duration::from_millis(20)),
            }
            board.poll(Instant::now());
            for line in board.take_output() {
                // A host that went away leaves the output queue full: drop lines
                // rather than block the motors.
                link.master.set_timeout(Duration::from_millis(50)).ok();
                let _ = link.master.write_all(line.as_bytes());
            }
            if last_clear.elapsed() >= Duration::from_millis(100) {
                link.clear_exclusive();
                last_clear = Instant::now();
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::machine::Sensors;
    use crate::machine::protocol::{cond_table, parse_reply};
    use crate::machine::sim::{EmptyWorld, Environment, Sim};
    use crate::machine::{Beam, Cond};
    use crate::profile::Profile;

    /// The upper beam is blocked once the waist has turned 40 steps or more.
    struct Post;
    impl Environment for Post {
        fn is_empty(&self) -> bool {
            false
        }
        fn sense(&self, _: &Arm, c: &Steps) -> Sensors {
            Sensors {
                upper_blocked: c[0] >= 40,
                ..Sensors::default()
            }
        }
        fn collision(&self, _: &Arm, c: &Steps) -> Option<String> {
            (c[0] >= 90).then(|| "post".to_string())
        }
        fn echo_mm(&self, _: &Arm, _: &Steps) -> Option<f64> {
            None
        }
        fn temperature_c(&self) -> f64 {
            31.0
        }
        fn held(&self, _: &Arm, _: &Steps) -> Option<String> {
            None
        }
    }

    fn board(env: Box<dyn Environment>, faults: Faults) -> Board {
        let sim = Sim::new(Arm::new(Profile::rm101()), env);
        Board::new(
            Box::new(sim),
            BoardOptions {
                time_scale: 0.0,
                faults,
                boot: 0xB007,
                ..BoardOptions::default()
            },
        )
    }

    fn say(b: &mut Board, seq: Seq, cmd: Command) -> Vec<Response> {
        b.input(Request { seq, cmd }.line().as_bytes(), Instant::now());
        b.take_output()
            .iter()
            .map(|l| parse_reply(l.as_bytes()).expect("a good line"))
            .collect()
    }

    fn step(steps: Steps, until: Option<CondTable>) -> Command {
        Command::Step {
            speed: 10,
            steps,
            until,
        }
    }

    #[test]
    fn announces_boot_and_wants_hello() {
        let mut b = board(Box::new(EmptyWorld::default()), Faults::default());
        let out: Vec<_> = b.take_output();
        assert_eq!(
            parse_reply(out[0].as_bytes()).unwrap().reply,
            Reply::Boot {
                boot: 0xB007,
                version: 1
            }
        );
        let r = say(&mut b, 5, Command::Sense);
        assert!(matches!(
            r[0].reply,
            Reply::Err {
                code: ErrCode::NoSession,
                ..
            }
        ));
        let r = say(&mut b, 5, Command::Hello { version: 2 });
        assert!(matches!(
            r[0].reply,
            Reply::Err {
                code: ErrCode::Version,
                ..
            }
        ));
    }

    #[test]
    fn a_repeated_number_is_answered_not_executed() {
        let mut b = board(Box::new(EmptyWorld::default()), Faults::default());
        say(&mut b, 9, Command::Hello { version: 1 });
        let first = say(&mut b, 10, step([5, 0, 0, 0, 0, 0], None));
        let again = say(&mut b, 10, step([5, 0, 0, 0, 0, 0], None));
        assert_eq!(first, again);
        assert_eq!(b.pos(), [5, 0, 0, 0, 0, 0]);
        assert_eq!(b.stats.executed, vec![(0xB007, 10)]);
        assert_eq!(b.stats.replays, 1);
        // Skipping a number is refused and executes nothing.
        let r = say(&mut b, 12, step([5, 0, 0, 0, 0, 0], None));
        assert!(matches!(
            r[0].reply,
            Reply::Err {
                code: ErrCode::Seq,
                ..
            }
        ));
        assert_eq!(b.pos(), [5, 0, 0, 0, 0, 0]);
    }

    #[test]
    fn a_condition_stops_at_the_step_it_first_holds() {
        let mut b = board(Box::new(Post), Faults::default());
        say(&mut b, 1, Command::Hello { version: 1 });
        let blocked = cond_table(&Cond::Blocked(Beam::Upper));
        let r = say(&mut b, 2, step([60, 30, 0, 0, 0, 0], Some(blocked)));
        assert_eq!(
            r[0].reply,
            Reply::Done {
                why: Why::Cond,
                sensors: protocol::UPPER,
                made: [40, 20, 0, 0, 0, 0],
                note: String::new()
            }
        );
        // Held already: nothing moves.
        let r = say(&mut b, 3, step([10, 0, 0, 0, 0, 0], Some(blocked)));
        assert!(matches!(r[0].reply, Reply::Done { why: Why::Cond, made, .. } if made == [0; 6]));
        // The same stream on the simulator in one piece stops at the same step.
        let mut sim = Sim::new(Arm::new(Profile::rm101()), Box::new(Post));
        let res = sim
            .step(&StepCommand {
                speed: 10,
                steps: [60, 30, 0, 0, 0, 0],
                until: Some(Cond::Blocked(Beam::Upper)),
            })
            .unwrap();
        assert_eq!((res.made, res.fired), ([40, 20, 0, 0, 0, 0], true));
    }

    #[test]
    fn a_collision_ends_the_motion_with_what_was_made() {
        let mut b = board(Box::new(Post), Faults::default());
        say(&mut b, 1, Command::Hello { version: 1 });
        let r = say(&mut b, 2, step([100, 0, 0, 0, 0, 0], None));
        match &r[0].reply {
            Reply::Done {
                why: Why::Hit,
                made,
                note,
                ..
            } => {
                assert_eq!(*made, [89, 0, 0, 0, 0, 0]);
                assert!(note.contains("post"), "{note}");
            }
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn stop_and_hello_end_a_running_motion() {
        let sim = Sim::new(Arm::new(Profile::rm101()), Box::new(EmptyWorld::default()));
        let mut b = Board::new(
            Box::new(sim),
            BoardOptions {
                time_scale: 1.0,
                ..BoardOptions::default()
            },
        );
        b.take_output();
        let t0 = Instant::now();
        b.input(
            Request {
                seq: 1,
                cmd: Command::Hello { version: 1 },
            }
            .line()
            .as_bytes(),
            t0,
        );
        // 1000 steps at speed 10: one second; stop after 0.25 s.
        b.input(
            Request {
                seq: 2,
                cmd: step([1000, 0, 0, 0, 0, 0], None),
            }
            .line()
            .as_bytes(),
            t0,
        );
        b.poll(t0 + Duration::from_millis(250));
        assert!(b.is_moving());
        let busy = say_at(&mut b, 3, Command::Sense, t0 + Duration::from_millis(250));
        assert!(
            busy.iter().any(|r| matches!(
                r.reply,
                Reply::Err {
                    code: ErrCode::Busy,
                    ..
                }
            )),
            "{busy:?}"
        );
        let r = say_at(&mut b, 3, Command::Stop, t0 + Duration::from_millis(250));
        let done = r.iter().find(|r| r.seq == 2).unwrap();
        assert!(
            matches!(done.reply, Reply::Done { why: Why::Stop, made, .. } if made[0] == 250),
            "{r:?}"
        );
        assert!(r.iter().any(|r| r.seq == 3
            && r.reply
                == Reply::Stopped {
                    pos: [250, 0, 0, 0, 0, 0]
                }));
        assert!(!b.is_moving());
        // A new session stops a motion too and reports the counters.
        say_at(&mut b, 4, step([100, 0, 0, 0, 0, 0], None), t0);
        let r = say_at(
            &mut b,
            77,
            Command::Hello { version: 1 },
            t0 + Duration::from_millis(1),
        );
        assert!(
            r.iter()
                .any(|r| matches!(r.reply, Reply::Hello { pos, .. } if pos[0] > 250))
        );
    }

    fn say_at(b: &mut Board, seq: Seq, cmd: Command, now: Instant) -> Vec<Response> {
        b.input(Request { seq, cmd }.line().as_bytes(), now);
        b.take_output()
            .iter()
            .map(|l| parse_reply(l.as_bytes()).expect("a good line"))
            .collect()
    }

    #[test]
    fn faults_do_what_they_say() {
        let f = Faults::parse("drop-reply=1, corrupt-reply=2,reset-in=3").unwrap();
        let mut b = board(Box::new(EmptyWorld::default()), f);
        b.take_output();
        say(&mut b, 1, Command::Hello { version: 1 });
        assert!(say(&mut b, 2, Command::Sense).is_empty()); // command 1: dropped
        assert_eq!(say(&mut b, 2, Command::Sense).len(), 1); // replayed
        b.input(
            Request {
                seq: 3,
                cmd: Command::Sense,
            }
            .line()
            .as_bytes(),
            Instant::now(),
        );
        let out = b.take_output();
        assert!(parse_reply(out[0].as_bytes()).is_err()); // command 2: corrupted
        assert_eq!(say(&mut b, 3, Command::Sense)[0].seq, 3); // good on replay
        let r = say(&mut b, 4, step([10, 0, 0, 0, 0, 0], None));
        assert!(matches!(r[0].reply, Reply::Boot { .. }), "{r:?}");
        assert_eq!(b.pos(), [0; 6]);
        assert!(Faults::parse("melt=1").is_err());
        assert!(Faults::parse("reset-in=0").is_err());
    }
}
