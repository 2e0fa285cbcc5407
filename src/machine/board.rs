//! The board emulator: any [`Machine`] (the simulator) served as a driver
//! board speaking the protocol of [`super::protocol`] (versions 1 to 3),
//! one motor step at a time in (scaled) real time, over a pseudo-terminal.
//! [`Board`] is the protocol state machine without I/O (sessions, sequence
//! numbers, the window of replies, the version-2 queue of motions, motions,
//! heartbeats, injected faults); [`Link`] and [`serve`] put it on a pty.
//! It keeps the arm's time (docs/profile.md, "Timing"): a line reaches it
//! only after its bytes' time on the wire ([`Wire`]), its replies leave the
//! same way, and a RANGE takes the profile's ranging time, all scaled by
//! `time_scale` like the motions; [`Stats::measured`] is its own clock.

use super::protocol::{
    self, Caps, Command, CondTable, ErrCode, FRAME, Reply, Request, Response, Seq, V1, V2, V3,
    WINDOW, Why, next_seq, sensor_bits, table_holds,
};
use super::{Machine, MachineError, StepCommand, interpolate, ticks};
use crate::kinematics::{Arm, Steps};
use std::collections::VecDeque;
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
    /// Speak only protocol versions up to this one (`protocol=1`: an old board).
    pub protocol: Option<protocol::Version>,
    /// Stop the motors half-way through this executed command but go on
    /// answering BUSY (with the count no longer rising) for ever.
    pub stall_in: Option<u64>,
    /// Answer HELLO with a well-framed line that is not a readable HELLO.
    pub bad_hello: bool,
    /// `stall=M:AFTER`: motor M (1…6) stalls once it has made AFTER steps
    /// of the run (docs/protocol.md, "Homing and stalls").
    pub stall: Option<(usize, u64)>,
}

impl Faults {
    /// `corrupt-reply=3,drop-reply=5,corrupt-command=2,reset-in=4,hang-in=6,garble-from=9,stall-in=2,bad-hello=1`
    /// (keys may repeat).
    pub fn parse(spec: &str) -> Result<Faults, String> {
        let mut f = Faults::default();
        for item in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let (k, v) = item
                .split_once('=')
                .ok_or_else(|| format!("fault `{item}`: expected NAME=N"))?;
            if k.trim() == "stall" {
                let parsed = v.split_once(':').and_then(|(m, a)| {
                    let m: usize = m.trim().parse().ok().filter(|m| (1..=6).contains(m))?;
                    Some((m, a.trim().parse::<u64>().ok().filter(|a| *a > 0)?))
                });
                f.stall = Some(parsed.ok_or_else(|| {
                    format!(
                        "fault `{item}`: expected stall=M:AFTER, M a motor 1…6, AFTER steps from 1"
                    )
                })?);
                continue;
            }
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
                "stall-in" => f.stall_in = Some(n),
                "bad-hello" => f.bad_hello = true,
                "protocol" if n <= protocol::VERSION.number() as u64 => {
                    f.protocol = u32::try_from(n)
                        .ok()
                        .and_then(protocol::Version::from_number)
                }
                other => {
                    return Err(format!(
                        "unknown fault `{other}` (known: corrupt-reply, drop-reply, \
                         corrupt-command, reset-in, hang-in, garble-from, stall-in, stall=M:AFTER, bad-hello=1, protocol=1)"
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
    /// Multiplies every motion's, line's and ranging's duration: 1 is real
    /// time, 0 as fast as possible.
    pub time_scale: f64,
    /// The serial line's speed each way, bits per second (10 bits a byte);
    /// 0: lines take no time (the default here; `arm board` gives 115200).
    pub baud: u32,
    /// A RANGE with an echo takes this long (`timing.ranging_ms`).
    pub ranging: Duration,
    /// A RANGE without one (`timing.no_echo_ms`).
    pub no_echo: Duration,
    pub faults: Faults,
    /// The first boot id (a real board takes a new one at every start).
    pub boot: u32,
    pub caps: Caps,
    /// The homing switches, where the profile declares them.
    pub endstops: Vec<Switch>,
    /// Where the emulated arm stands when it starts (counters from home),
    /// unknown to the host (`arm board --start`).
    pub start: Steps,
}

/// One homing switch of the emulated arm: motor `motor` (1…6) closes it at
/// counter `at` and beyond, going `dir` (1 or -1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Switch {
    pub motor: u8,
    pub dir: i8,
    pub at: i64,
}

impl Switch {
    /// Whether it is closed with the motor's true counter at `p`.
    fn closed(&self, p: i64) -> bool {
        if self.dir > 0 {
            p >= self.at
        } else {
            p <= self.at
        }
    }
}

impl Default for BoardOptions {
    fn default() -> Self {
        BoardOptions {
            time_scale: 1.0,
            baud: 0,
            ranging: Duration::ZERO,
            no_echo: Duration::ZERO,
            faults: Faults::default(),
            boot: fresh_boot_id(),
            caps: Caps {
                held: true,
                ..Caps::default()
            },
            endstops: vec![],
            start: Steps::ZERO,
        }
    }
}

impl BoardOptions {
    /// The profile's timing: the board's `rate`, its rangings' times, and
    /// its line at `baud`.
    pub fn timed(mut self, timing: &crate::profile::Timing, baud: u32) -> BoardOptions {
        self.caps.rate = timing.step_rate;
        self.ranging = Duration::from_secs_f64(timing.ranging_ms.max(0.0) / 1000.0);
        self.no_echo = Duration::from_secs_f64(timing.no_echo_ms.max(0.0) / 1000.0);
        self.baud = baud;
        self
    }

    /// `d` at this time scale.
    fn scaled(&self, d: Duration) -> Duration {
        Duration::try_from_secs_f64(d.as_secs_f64() * self.time_scale.max(0.0))
            .unwrap_or(Duration::from_secs(3600))
    }
}

/// One direction of the serial line: bytes cross it one after another, each
/// in `byte` (10 bits at the baud, scaled), so a line sent while another is
/// on the wire waits for it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Wire {
    byte: Duration,
    /// When the last byte handed to it has crossed.
    free: Option<Instant>,
}

impl Wire {
    /// A line at `baud` (0: it takes no time), at `time_scale`.
    pub fn new(baud: u32, time_scale: f64) -> Wire {
        let s = if baud == 0 {
            0.0
        } else {
            10.0 / baud as f64 * time_scale.max(0.0)
        };
        Wire {
            byte: Duration::try_from_secs_f64(s).unwrap_or(Duration::from_secs(1)),
            free: None,
        }
    }

    /// When `bytes` handed to the wire at `at` have all crossed it.
    pub fn pass(&mut self, bytes: usize, at: Instant) -> Instant {
        if self.byte.is_zero() {
            // A line that takes no time keeps no order of its own either.
            return at;
        }
        let start = self.free.map_or(at, |f| f.max(at));
        let end = start + self.byte.mul_f64(bytes as f64);
        self.free = Some(end);
        end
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
    /// Version 2: motions discarded unexecuted (`K`).
    pub skipped: u64,
    /// Version 2: the most motions held at once (running and queued).
    pub most_held: usize,
    /// When the `hang-in` fault struck.
    pub hung_at: Option<Instant>,
    /// Reply lines dropped because the host was not reading them.
    pub dropped: u64,
    /// The board's own clock of the latest session: when the first command
    /// after its HELLO began to arrive, and when the last reply had crossed
    /// the wire.
    pub clock: Option<(Instant, Instant)>,
    /// Bytes received and sent since the latest HELLO.
    pub bytes: (u64, u64),
}

impl Stats {
    /// The time from the first command after the HELLO to the last reply.
    pub fn measured(&self) -> Option<Duration> {
        self.clock
            .map(|(from, to)| to.saturating_duration_since(from))
    }
}

struct Session {
    version: protocol::Version,
    last: Seq,
    /// The last accepted numbers, oldest first (one in version 1, [`WINDOW`]
    /// in version 2), with what a repeat of each is answered.
    window: VecDeque<Slot>,
    /// The last motion that made all its steps: a `Q` numbered one more runs.
    full: Option<Seq>,
}

struct Slot {
    seq: Seq,
    answer: Answer,
}

enum Answer {
    /// Running or queued: a repeat gets BUSY.
    Pending,
    /// The final reply (a motion's end or `K`; the latest other reply, `text`).
    Line { line: String, text: bool },
    /// A reply other than a motion's end, no longer held (the firmware keeps
    /// only the latest): a repeat gets `ERR seq`.
    Gone,
}

impl Answer {
    /// `None` while pending, `Some(None)` when gone, else the line.
    fn clone_line(&self) -> Option<Option<String>> {
        match self {
            Answer::Pending => None,
            Answer::Line { line, .. } => Some(Some(line.clone())),
            Answer::Gone => Some(None),
        }
    }
}

/// A version-2 motion waiting behind the running one.
struct Queued {
    seq: Seq,
    motion: (Steps, Option<CondTable>, u32),
    after: bool,
    compact: bool,
    /// Version 3: the increments after the first.
    rest: Vec<Steps>,
}

struct Motion {
    seq: Seq,
    /// Which executed command it is.
    nth: u64,
    /// Asked for in version 2's compact form: the reply is compact too.
    compact: bool,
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
    /// The `stall-in` fault struck: no more ticks, BUSY for ever.
    stalled: bool,
    /// Version 3: the increments still to run after this one, the index of
    /// this one (reported when there are several), the ticks of those
    /// before it, and all of the command's ticks (BUSY counts them all).
    rest: VecDeque<Steps>,
    index: u32,
    several: bool,
    done_before: u64,
    total: u64,
}

#[derive(Debug, Clone, Copy)]
enum Fault {
    Reset,
    Hang,
    Stall,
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
    queue: VecDeque<Queued>,
    rx: Vec<u8>,
    rx_overflow: bool,
    /// When the line being received began to arrive.
    rx_from: Option<Instant>,
    /// Lines received but still on the wire: the line, too long, when it
    /// began and when it has arrived.
    inbox: VecDeque<(Vec<u8>, bool, Instant, Instant)>,
    wire_in: Wire,
    wire_out: Wire,
    /// Replies on their way out, with when each has crossed the wire.
    out: VecDeque<(String, Instant)>,
    /// The time of what the board is doing now (a line's arrival, a
    /// motion's last step, a poll).
    now: Instant,
    /// A RANGE (or SENSE) being carried out: its reply and when it is ready.
    query: Option<(Seq, Reply, u64, Instant)>,
    /// Whether the latest session's first command has come.
    clock_started: bool,
    lines_in: u64,
    commands: u64,
    hung: bool,
    /// Bit m-1: motor m has homed since the start or the last stall.
    homed: u8,
    /// After a stall: motions are refused until every switch has homed.
    lost: bool,
    /// Steps the `stall` fault's motor has made in this session.
    stall_steps: u64,
    /// This session homed (`arm home`): it is not a run the `stall` fault counts.
    homing: bool,
    /// A HOME being answered: its total (`max` + 3 × `backoff`), when it
    /// began and its last heartbeat.
    home_beat: Option<(u64, Instant, Instant)>,
    pub stats: Stats,
}

impl Board {
    /// A board that has just started: it announces itself with BOOT.
    pub fn new(machine: Box<dyn Machine>, opts: BoardOptions) -> Board {
        let (boot, start) = (opts.boot, opts.start);
        let (wire_in, wire_out) = (
            Wire::new(opts.baud, opts.time_scale),
            Wire::new(opts.baud, opts.time_scale),
        );
        let mut b = Board {
            machine,
            opts,
            boot,
            pos: Steps::ZERO,
            physical: start,
            session: None,
            motion: None,
            queue: VecDeque::new(),
            rx: Vec::new(),
            rx_overflow: false,
            rx_from: None,
            inbox: VecDeque::new(),
            wire_in,
            wire_out,
            out: VecDeque::new(),
            now: Instant::now(),
            query: None,
            clock_started: false,
            lines_in: 0,
            commands: 0,
            hung: false,
            homed: 0,
            lost: false,
            stall_steps: 0,
            homing: false,
            home_beat: None,
            stats: Stats::default(),
        };
        let version = b.max_version();
        b.send(0, Reply::Boot { boot, version });
        b
    }

    /// The highest protocol version this board speaks.
    fn max_version(&self) -> protocol::Version {
        self.opts.faults.protocol.unwrap_or(protocol::VERSION)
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
        let c = |v: &Steps| {
            let counts: Vec<String> = v
                .first(super::protocol::WIRE_MOTORS)
                .iter()
                .map(|x| x.to_string())
                .collect();
            counts.join(" ")
        };
        let clock = match self.stats.measured() {
            Some(d) => format!(
                "clock {:.4} s from the first command to the last reply, bytes in {} out {}\n",
                d.as_secs_f64(),
                self.stats.bytes.0,
                self.stats.bytes.1
            ),
            None => "clock none: no command after a HELLO\n".to_string(),
        };
        format!(
            "counters {}\nboard {} boot {:08X}\nexecuted {} replayed {} bad-lines {} resets {} \
             skipped {} most-held {}\n{clock}",
            c(&self.physical),
            c(&self.pos),
            self.boot,
            self.stats.executed.len(),
            self.stats.replays,
            self.stats.bad_lines,
            self.stats.resets,
            self.stats.skipped,
            self.stats.most_held
        )
    }

    pub fn is_moving(&self) -> bool {
        self.motion.is_some()
    }

    pub fn machine(&mut self) -> &mut dyn Machine {
        self.machine.as_mut()
    }

    /// Lines to transmit, in order, whether or not they have crossed the
    /// wire yet (tests at time scale 0; [`Board::take_due`] paces them).
    pub fn take_output(&mut self) -> Vec<String> {
        let out = std::mem::take(&mut self.out);
        if let Some((_, at)) = out.back() {
            self.clocked(*at);
        }
        out.into_iter().map(|(l, _)| l).collect()
    }

    /// The lines that have crossed the wire by `now`, in order.
    pub fn take_due(&mut self, now: Instant) -> Vec<String> {
        let mut due = vec![];
        while let Some((_, at)) = self.out.front()
            && *at <= now
        {
            let at = *at;
            if let Some((line, _)) = self.out.pop_front() {
                due.push(line);
            }
            self.clocked(at);
        }
        due
    }

    /// A reply has reached the host at `at`: the clock runs to it.
    fn clocked(&mut self, at: Instant) {
        if let Some((_, to)) = &mut self.stats.clock {
            *to = (*to).max(at);
        }
    }

    /// How long the I/O loop may wait for input before calling
    /// [`Board::poll`]: until the next step, line or reply is due.
    pub fn next_wake(&self, now: Instant) -> Duration {
        let idle = Duration::from_millis(20);
        let mut wake = match &self.motion {
            Some(m) if !self.hung => {
                let next = m.period.as_secs_f64() * (m.t + 1) as f64;
                let left = next - now.saturating_duration_since(m.start).as_secs_f64();
                Duration::from_secs_f64(left.clamp(0.0, idle.as_secs_f64()))
            }
            _ => idle,
        };
        let dues = [
            self.inbox.front().map(|l| l.3),
            self.out.front().map(|l| l.1),
            self.query.as_ref().map(|q| q.3),
        ];
        for at in dues.into_iter().flatten() {
            wake = wake.min(at.saturating_duration_since(now));
        }
        wake
    }

    /// Bytes received at `now`: each line is taken once its last byte has
    /// crossed the wire.
    pub fn input(&mut self, bytes: &[u8], now: Instant) {
        if self.hung {
            return;
        }
        for &b in bytes {
            let at = self.wire_in.pass(1, now);
            self.stats.bytes.0 += 1;
            let from = at.checked_sub(self.wire_in.byte).unwrap_or(at);
            let first = *self.rx_from.get_or_insert(from);
            if b == b'\n' {
                let line = std::mem::take(&mut self.rx);
                let long = std::mem::take(&mut self.rx_overflow);
                self.rx_from = None;
                self.inbox.push_back((line, long, first, at));
            } else if self.rx.len() > protocol::MAX_LINE + 2 {
                self.rx_overflow = true;
            } else {
                self.rx.push(b);
            }
        }
        self.poll(now);
    }

    /// A line that has arrived.
    fn arrived(&mut self, line: Vec<u8>, long: bool, from: Instant, at: Instant) {
        self.now = at;
        if long {
            self.stats.bad_lines += 1;
            self.send(
                0,
                Reply::Err {
                    code: ErrCode::Syntax,
                    text: "line too long".into(),
                },
            );
        } else if !line.is_empty() && line != b"\r" {
            self.line(line, from, at);
        }
    }

    fn line(&mut self, mut raw: Vec<u8>, from: Instant, now: Instant) {
        self.lines_in += 1;
        if self.opts.faults.corrupt_command.contains(&self.lines_in) {
            corrupt(&mut raw);
        }
        let parsed = protocol::parse_request(&raw);
        // The board's clock: from the first command after a HELLO.
        match &parsed {
            Ok(Request {
                cmd: Command::Hello { .. },
                ..
            }) => {
                self.clock_started = false;
                self.stats.clock = None;
                self.stats.bytes = (0, 0);
            }
            _ if !self.clock_started && self.session.is_some() => {
                self.clock_started = true;
                self.stats.clock = Some((from, from));
            }
            _ => {}
        }
        match parsed {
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
        if let Command::Hello { version: asked } = req.cmd {
            let max = self.max_version();
            let spoken = protocol::Version::from_number(asked).filter(|v| *v <= max);
            let Some(version) = spoken else {
                let text = if max == V1 {
                    "this board speaks protocol 1".to_string()
                } else {
                    format!("this board speaks protocols 1 to {max}")
                };
                let reply = Reply::Err {
                    code: ErrCode::Version,
                    text,
                };
                self.send(req.seq, reply);
                return;
            };
            self.end_motion(Why::Stop);
            self.query = None;
            self.home_beat = None;
            // The `stall` fault counts the steps of a session (a run).
            self.stall_steps = 0;
            self.homing = false;
            let mut window = VecDeque::new();
            window.push_back(Slot {
                seq: req.seq,
                answer: Answer::Pending,
            });
            self.session = Some(Session {
                version,
                last: req.seq,
                window,
                full: None,
            });
            let caps = Caps {
                window: if version >= V2 { WINDOW as u32 } else { 1 },
                frame: if version >= V3 { FRAME as u32 } else { 1 },
                endstops: self.endstop_bits(),
                homed: self.homed,
                ..self.opts.caps
            };
            let hello = Reply::Hello {
                version,
                boot: self.boot,
                caps,
                pos: self.pos,
            };
            if self.opts.faults.bad_hello {
                // Well framed, but not a HELLO anyone can read.
                let body = format!("{} HELLO {version} boot=?", req.seq);
                return self.transmit(protocol::frame(&body));
            }
            self.finish(req.seq, hello, 0);
            return;
        }
        self.sequenced(req.seq, now, Ok(req.cmd));
    }

    /// Commands accepted and not yet ended: the running motion and the
    /// queue, or a ranging.
    fn pending(&self) -> usize {
        self.motion.is_some() as usize + self.queue.len() + self.query.is_some() as usize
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
        let (last, version) = (session.last, session.version);
        // A compact command in a version-1 session is a word it does not know.
        let cmd = match cmd {
            Ok(Command::Move { .. }) if version < V2 => Err(self.unknown_in_v1(&cmd)),
            // Several increments: version 3's, at most its frame.
            Ok(Command::Move { ref rest, .. })
                if !rest.is_empty() && (version < V3 || rest.len() >= FRAME) =>
            {
                Err(self.not_compact(&cmd))
            }
            c => c,
        };
        let held = session
            .window
            .iter()
            .find(|s| s.seq == seq)
            .map(|s| s.answer.clone_line());
        if let Some(answer) = held {
            return self.repeat(seq, &answer);
        }
        if seq != next_seq(last) {
            let text = if version < V2 {
                format!("expected {} (or {last} again)", next_seq(last))
            } else {
                format!("expected {} (or a repeat of the last 4)", next_seq(last))
            };
            self.send(
                seq,
                Reply::Err {
                    code: ErrCode::Seq,
                    text,
                },
            );
            return;
        }
        let is_motion = matches!(&cmd, Ok(c) if c.motion().is_some());
        let pending = self.pending();
        if pending > 0 && cmd != Ok(Command::Stop) {
            let text = if version < V2 || !is_motion {
                Some("the motors are running: only STOP or HELLO now")
            } else if pending >= WINDOW {
                Some("the queue is full: 4 motions")
            } else {
                None
            };
            if let Some(text) = text {
                let reply = Reply::Err {
                    code: ErrCode::Busy,
                    text: text.to_string(),
                };
                self.send(seq, reply);
                return;
            }
        }
        self.accept(seq);
        let cmd = match cmd {
            Ok(c) => c,
            Err(reply) => return self.finish(seq, reply, 0),
        };
        // A motion of homed motors only is not refused: the host moves a
        // motor off its switch before the next one homes (the firmware's
        // switches share one input).
        let unhomed = cmd.motion().is_some_and(|(steps, _, _)| {
            (0..6).any(|i| steps[i] != 0 && self.homed & (1 << i) == 0)
        });
        if unhomed && self.lost && self.homed & self.endstop_bits() != self.endstop_bits() {
            let reply = Reply::Err {
                code: ErrCode::Unhomed,
                text: "position unknown: home first".into(),
            };
            return self.finish(seq, reply, 0);
        }
        if let Some(m) = cmd.motion() {
            let (after, compact, rest) = match cmd {
                Command::Move { after, rest, .. } => (after, true, rest),
                _ => (false, false, Vec::new()),
            };
            let q = Queued {
                seq,
                motion: m,
                after,
                compact,
                rest,
            };
            self.stats.most_held = self.stats.most_held.max(pending + 1);
            if pending > 0 {
                self.queue.push_back(q);
            } else {
                self.run_queued(q, now);
            }
            return;
        }
        self.commands += 1;
        self.stats.executed.push((self.boot, seq));
        match self.fault_now() {
            Some(Fault::Reset) => return self.reset(),
            Some(Fault::Hang) => return self.hang(),
            // Only a motion can stall.
            Some(Fault::Stall) | None => {}
        }
        let reply = match cmd {
            Command::Stop => {
                // A homing cycle stopped: its motor is not homed (the
                // emulator made the cycle's steps at once, so they stand).
                if let Some((_, Reply::Homed { motor, .. }, _, _)) = &self.query {
                    self.homed &= !(1u8 << (motor - 1));
                    self.query = None;
                    self.home_beat = None;
                }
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
                Ok(count) => {
                    let reply = Reply::Range { count };
                    let work = if count.is_some() {
                        self.opts.ranging
                    } else {
                        self.opts.no_echo
                    };
                    let work = self.opts.scaled(work);
                    if !work.is_zero() {
                        // The burst and the echo (or the wait for one).
                        self.query = Some((seq, reply, self.commands, now + work));
                        return;
                    }
                    reply
                }
                Err(e) => machine_err(e),
            },
            Command::Held => Reply::Held {
                name: self.machine.held(),
            },
            Command::Home {
                motor,
                dir,
                fast,
                slow,
                backoff,
                max,
                at,
            } => {
                self.homing = true;
                let (reply, seconds) = self.home(motor, dir, (fast, slow), (backoff, max), at);
                let work = self
                    .opts
                    .scaled(Duration::try_from_secs_f64(seconds).unwrap_or(Duration::ZERO));
                if !work.is_zero() {
                    self.query = Some((seq, reply, self.commands, now + work));
                    self.home_beat = Some((max + 3 * backoff, now, now));
                    return;
                }
                reply
            }
            // ok: HELLO and motions are handled above.
            _ => return,
        };
        self.finish(seq, reply, self.commands);
    }

    /// The parse error a version-1 board gives a compact command.
    fn unknown_in_v1(&self, cmd: &Result<Command, Reply>) -> Reply {
        let word = match cmd {
            Ok(c) => {
                let line = Request {
                    seq: 1,
                    cmd: c.clone(),
                }
                .line();
                line.split(' ').nth(1).unwrap_or("").to_string()
            }
            Err(_) => String::new(),
        };
        let word = word.split('*').next().unwrap_or("").to_string();
        Reply::Err {
            code: ErrCode::Syntax,
            text: protocol::LineError::Syntax(format!("unknown command `{word}`")).to_string(),
        }
    }

    /// The syntax error a compact command of more increments than the
    /// session's frame gets (the parser's text for a malformed one).
    fn not_compact(&self, cmd: &Result<Command, Reply>) -> Reply {
        let word = match cmd {
            Ok(c) => {
                let line = Request {
                    seq: 1,
                    cmd: c.clone(),
                }
                .line();
                let w = line.split(' ').nth(1).unwrap_or("");
                w.split('*').next().unwrap_or("").to_string()
            }
            Err(_) => String::new(),
        };
        Reply::Err {
            code: ErrCode::Syntax,
            text: protocol::LineError::Syntax(format!("`{word}` is not a speed and six counts"))
                .to_string(),
        }
    }

    /// A repeated number: BUSY while its motion runs or waits, else its reply.
    fn repeat(&mut self, seq: Seq, answer: &Option<Option<String>>) {
        if let Some(m) = self.motion.as_ref().filter(|m| m.seq == seq) {
            let busy = Reply::Busy {
                done: m.done_before + m.t,
                total: m.total,
            };
            return self.send(seq, busy);
        }
        if let Some(q) = self.queue.iter().find(|q| q.seq == seq) {
            let busy = Reply::Busy {
                done: 0,
                total: ticks(&q.motion.0) + q.rest.iter().map(ticks).sum::<u64>(),
            };
            return self.send(seq, busy);
        }
        match answer {
            Some(Some(line)) => {
                self.stats.replays += 1;
                self.transmit(line.clone());
            }
            Some(None) => {
                let last = self.session.as_ref().map_or(0, |s| s.last);
                let text = format!("expected {} (or a repeat of the last 4)", next_seq(last));
                self.send(
                    seq,
                    Reply::Err {
                        code: ErrCode::Seq,
                        text,
                    },
                );
            }
            // ok: the reply is not known yet (cannot happen outside a motion).
            None => {}
        }
    }

    /// `seq` is the session's new last number.
    fn accept(&mut self, seq: Seq) {
        let Some(s) = &mut self.session else { return };
        s.last = seq;
        s.window.push_back(Slot {
            seq,
            answer: Answer::Pending,
        });
        let cap = if s.version >= V2 { WINDOW } else { 1 };
        while s.window.len() > cap {
            s.window.pop_front();
        }
    }

    /// Start a motion that was accepted, or discard it (`K`) when it is a
    /// `Q` whose predecessor did not make all its steps.
    fn run_queued(&mut self, q: Queued, now: Instant) {
        let full = self.session.as_ref().and_then(|s| s.full);
        if q.after && full != Some(protocol::prev_seq(q.seq)) {
            self.stats.skipped += 1;
            return self.finish(q.seq, Reply::Skipped, 0);
        }
        self.commands += 1;
        self.stats.executed.push((self.boot, q.seq));
        let fault = self.fault_now();
        self.start_motion(q.seq, q.motion, q.compact, q.rest, fault, now);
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
        if f.stall_in == Some(self.commands) {
            return Some(Fault::Stall);
        }
        None
    }

    fn start_motion(
        &mut self,
        seq: Seq,
        (steps, until, speed): (Steps, Option<CondTable>, u32),
        compact: bool,
        rest: Vec<Steps>,
        fault: Option<Fault>,
        now: Instant,
    ) {
        let max = self.opts.caps.max_steps;
        let beyond = |s: &Steps| s.iter().any(|s| s.unsigned_abs() > max.unsigned_abs());
        if speed == 0 || beyond(&steps) || rest.iter().any(beyond) {
            let text = format!("speed must be 1 or more and each count within ±{max}");
            let nth = self.commands;
            self.finish(
                seq,
                Reply::Err {
                    code: ErrCode::Range,
                    text,
                },
                nth,
            );
            // A refused motion made none of its steps: what waits behind it goes.
            return self.discard_queue();
        }
        let rate = speed as f64 * self.opts.caps.rate as f64;
        // An hour a step is as slow as anyone will want to watch.
        let slowest = Duration::from_secs(3600);
        let period = Duration::try_from_secs_f64(self.opts.time_scale.max(0.0) / rate)
            .map_or(slowest, |p| p.min(slowest));
        self.motion = Some(Motion {
            seq,
            nth: self.commands,
            compact,
            speed,
            steps,
            n: ticks(&steps),
            t: 0,
            until,
            start: now,
            period,
            last_beat: now,
            made: Steps::ZERO,
            fault,
            stalled: false,
            several: !rest.is_empty(),
            total: ticks(&steps) + rest.iter().map(ticks).sum::<u64>(),
            rest: rest.into(),
            index: 0,
            done_before: 0,
        });
        // The condition is looked at before the first step too.
        if self.condition_holds() {
            return self.end_motion(Why::Cond);
        }
        self.advance(now);
    }

    /// The motors with a switch (bit m-1 for motor m).
    fn endstop_bits(&self) -> u8 {
        self.opts.endstops.iter().fold(0, |b, s| {
            b | 1u8.checked_shl(s.motor as u32 - 1).unwrap_or(0)
        })
    }

    /// Move motor `m` (0-based) `n` steps one at a time (`dir`), until
    /// `stop` holds of its true counter: the steps made, and whether it held.
    fn seek(
        &mut self,
        m: usize,
        dir: i64,
        n: u64,
        stop: &dyn Fn(i64) -> bool,
    ) -> Result<(u64, bool), String> {
        for k in 0..n {
            if stop(self.physical[m]) {
                return Ok((k, true));
            }
            let mut d = Steps::ZERO;
            d[m] = dir;
            let cmd = StepCommand {
                speed: 1,
                steps: d,
                until: None,
            };
            match self.machine.step(&cmd) {
                Ok(r) => self.moved(&r.made),
                Err(e) => return Err(e.to_string()),
            }
        }
        Ok((n, stop(self.physical[m])))
    }

    /// The homing cycle of one motor, GRBL's `$H` (docs/protocol.md,
    /// "Homing and stalls"), done at once: its reply and the seconds it
    /// takes on the arm.
    fn home(
        &mut self,
        motor: u8,
        dir: i8,
        (fast, slow): (u32, u32),
        (backoff, max): (u64, u64),
        at: i64,
    ) -> (Reply, f64) {
        let err = |text: String| Reply::Err {
            code: ErrCode::Home,
            text,
        };
        let Some(sw) = self
            .opts
            .endstops
            .iter()
            .find(|s| s.motor == motor)
            .copied()
        else {
            return (err(format!("motor {motor} has no switch")), 0.0);
        };
        if !(1..=6).contains(&motor) || fast == 0 || slow == 0 || backoff == 0 || max == 0 {
            return (
                err(
                    "HOME wants a motor 1…6 and speeds, back-off and most steps of 1 or more"
                        .into(),
                ),
                0.0,
            );
        }
        let m = motor as usize - 1;
        let bit = 1u8 << m;
        self.homed &= !bit;
        let dir = dir as i64;
        let closed = move |p: i64| sw.closed(p);
        let mut seconds = 0.0;
        let mut phase = |b: &mut Board, d: i64, n: u64, stop: &dyn Fn(i64) -> bool, speed: u32| {
            let r = b.seek(m, d, n, stop);
            if let Ok((k, _)) = r {
                seconds += k as f64 / speed as f64;
            }
            r
        };
        let r = (|| -> Result<(), String> {
            if !phase(self, dir, max, &closed, fast)?.1 {
                return Err(format!("no switch after {max} steps"));
            }
            phase(self, -dir, backoff, &|_| false, slow)?;
            if closed(self.physical[m]) {
                return Err(format!(
                    "switch still closed after backing off {backoff} steps"
                ));
            }
            if !phase(self, dir, 2 * backoff, &closed, slow)?.1 {
                return Err("switch lost on the slow seek".into());
            }
            Ok(())
        })();
        match r {
            Ok(()) => {
                self.pos[m] = at;
                self.homed |= bit;
                (
                    Reply::Homed {
                        motor,
                        pos: self.pos,
                    },
                    seconds,
                )
            }
            Err(text) => (err(text), seconds),
        }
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

    /// Take the lines that have arrived by `now` (each at its own time) and
    /// advance the running motion (and the ones queued behind it) to `now`.
    pub fn poll(&mut self, now: Instant) {
        while let Some(l) = self.inbox.front()
            && l.3 <= now
        {
            let Some((line, long, from, at)) = self.inbox.pop_front() else {
                break;
            };
            // A STOP acts at the step it arrives.
            self.advance(at);
            if self.hung {
                return;
            }
            self.arrived(line, long, from, at);
        }
        self.advance(now);
    }

    /// Advance the ranging and the running motion (and the ones queued
    /// behind it) to `now`.
    fn advance(&mut self, now: Instant) {
        if self.hung {
            return;
        }
        if let Some((seq, reply, nth, at)) = self.query.take() {
            if at <= now {
                self.home_beat = None;
                self.now = at;
                self.finish(seq, reply, nth);
                // ok: a motion sent during the ranging waited for it.
                if self.motion.is_none()
                    && let Some(q) = self.queue.pop_front()
                {
                    self.run_queued(q, at);
                }
            } else {
                // A homing cycle's heartbeats, as a motion's.
                let beat = Duration::from_millis(self.opts.caps.heartbeat_ms as u64);
                if let Some((total, from, last)) = &mut self.home_beat
                    && now.saturating_duration_since(*last) >= beat
                {
                    *last = now;
                    let part = now.saturating_duration_since(*from).as_secs_f64()
                        / at.saturating_duration_since(*from).as_secs_f64().max(1e-9);
                    let done = ((*total as f64 * part) as u64).min(*total);
                    let total = *total;
                    self.send(seq, Reply::Busy { done, total });
                }
                self.query = Some((seq, reply, nth, at));
            }
        }
        self.now = self.now.max(now);
        loop {
            let Some(m) = &mut self.motion else { return };
            if m.t >= m.n
                && let Some(next) = m.rest.pop_front()
            {
                // Version 3: the command's next increment, one step period
                // after the last step of the one before, its condition
                // looked at first on the same pose.
                m.start += m.period.mul_f64(m.n as f64);
                m.done_before += m.n;
                (m.steps, m.n, m.t, m.made) = (next, ticks(&next), 0, Steps::ZERO);
                m.index += 1;
                if self.condition_holds() {
                    self.end_motion(Why::Cond);
                }
                continue;
            }
            if m.t >= m.n {
                self.end_motion(Why::End);
                continue;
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
                match f {
                    Fault::Reset => return self.reset(),
                    Fault::Hang => return self.hang(),
                    Fault::Stall => m.stalled = true,
                }
            }
            if m.stalled {
                break;
            }
            m.t += 1;
            let (a, b) = (
                interpolate(&m.steps, m.t - 1, m.n),
                interpolate(&m.steps, m.t, m.n),
            );
            let d = a.to(&b);
            let cmd = StepCommand {
                speed: m.speed,
                steps: d,
                until: None,
            };
            match self.machine.step(&cmd) {
                Ok(r) => {
                    self.moved(&r.made);
                    if let Some((sm, after)) = self.opts.faults.stall.filter(|_| !self.homing) {
                        self.stall_steps += r.made[sm - 1].unsigned_abs();
                        if self.stall_steps >= after {
                            self.opts.faults.stall = None;
                            // Every motor's place is now in doubt, as on the firmware.
                            self.homed = 0;
                            self.lost = true;
                            self.end_motion_with(Why::Stall, "stalled: position unknown".into());
                            continue;
                        }
                    }
                }
                Err(MachineError::Collision { message, made }) => {
                    self.moved(&made);
                    self.end_motion_with(Why::Hit, message);
                    continue;
                }
                Err(e) => {
                    self.end_motion_with(Why::Hit, e.to_string());
                    continue;
                }
            }
            if self.condition_holds() {
                self.end_motion(Why::Cond);
            }
        }
        if let Some(m) = &mut self.motion {
            let beat = Duration::from_millis(self.opts.caps.heartbeat_ms as u64);
            if now.saturating_duration_since(m.last_beat) >= beat {
                m.last_beat = now;
                let (seq, done, total) = (m.seq, m.done_before + m.t, m.total);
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

    /// End the running motion with its reply. One that made all its steps
    /// starts the next queued one a step period after its last step (no
    /// gap); any other end discards the queue.
    fn end_motion_with(&mut self, why: Why, note: String) {
        let Some(m) = self.motion.take() else { return };
        // Its reply leaves when its last step was made.
        let last = m.start + m.period.mul_f64(m.t as f64);
        self.now = self.now.min(last.max(m.start));
        let sensors = self.machine.sensors().map_or(0, |s| sensor_bits(&s));
        let done = if m.compact {
            Reply::Ended {
                why,
                sensors,
                made: (why != Why::End).then_some(m.made),
                note,
                at: (m.several && why != Why::End).then_some(m.index),
            }
        } else {
            Reply::Done {
                why,
                sensors,
                made: m.made,
                note,
            }
        };
        self.finish(m.seq, done, m.nth);
        if why != Why::End {
            return self.discard_queue();
        }
        if let Some(s) = &mut self.session {
            s.full = Some(m.seq);
        }
        if let Some(q) = self.queue.pop_front() {
            let at = m.start + m.period.mul_f64(m.n as f64);
            self.run_queued(q, at);
        }
    }

    /// Every queued motion is answered `K`, unexecuted.
    fn discard_queue(&mut self) {
        while let Some(q) = self.queue.pop_front() {
            self.stats.skipped += 1;
            self.finish(q.seq, Reply::Skipped, 0);
        }
    }

    /// A reset: motion stops where it is, the counters, queue and session
    /// are gone, and the board announces a new boot.
    fn reset(&mut self) {
        self.motion = None;
        self.query = None;
        self.queue.clear();
        self.session = None;
        self.pos = Steps::ZERO;
        // A board that restarts has forgotten its switches too.
        self.homed = 0;
        self.boot = self.boot.wrapping_mul(0x0101_0101).wrapping_add(0x9E37) | 1;
        self.stats.resets += 1;
        self.rx.clear();
        let (boot, version) = (self.boot, self.max_version());
        self.send(0, Reply::Boot { boot, version });
    }

    fn hang(&mut self) {
        self.hung = true;
        self.stats.hung_at = Some(Instant::now());
        self.out.clear();
        self.inbox.clear();
    }

    /// The final reply to `seq`: kept for repeats while `seq` is in the
    /// window, then sent (or not: faults). Of the replies that are not a
    /// motion's end only the latest is kept, as on the firmware.
    fn finish(&mut self, seq: Seq, reply: Reply, nth: u64) {
        let text = !matches!(
            reply,
            Reply::Done { .. } | Reply::Ended { .. } | Reply::Skipped
        );
        let line = Response { seq, reply }.line();
        if let Some(s) = &mut self.session {
            for slot in s.window.iter_mut() {
                if slot.seq == seq {
                    slot.answer = Answer::Line {
                        line: line.clone(),
                        text,
                    };
                } else if text && matches!(slot.answer, Answer::Line { text: true, .. }) {
                    slot.answer = Answer::Gone;
                }
            }
        }
        let f = &self.opts.faults;
        if nth > 0 && f.drop_reply.contains(&nth) {
            return;
        }
        let mut line = line;
        if nth > 0 && f.corrupt_reply.contains(&nth) {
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
        let line = if garble { corrupted(&line) } else { line };
        let at = self.wire_out.pass(line.len(), self.now);
        self.stats.bytes.1 += line.len() as u64;
        self.out.push_back((line, at));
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
    use std::collections::VecDeque;
    use std::io::{self, Read, Write};
    use std::os::unix::io::AsRawFd;
    use std::path::{Path, PathBuf};
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::time::{Duration, Instant};

    /// Bytes of replies the emulator holds for a host that is not reading.
    const OUTBOX: usize = 16 * 1024;

    /// A pseudo-terminal pair with a symlink at `path` to the side the host opens.
    pub struct Link {
        master: TTYPort,
        // Held open so the pty survives hosts coming and going.
        slave: TTYPort,
        path: PathBuf,
        target: String,
        /// `PATH.lock`, locked (flock) while this emulator serves the link,
        /// so a second `arm board --link PATH` refuses it.
        lock: (PathBuf, std::fs::File),
    }

    /// Lock `PATH.lock` for this process's life, or say who holds it.
    fn lock_link(path: &Path) -> io::Result<(PathBuf, std::fs::File)> {
        use std::os::unix::io::AsRawFd as _;
        let mut name = path.as_os_str().to_owned();
        name.push(".lock");
        let lock = PathBuf::from(name);
        let f = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&lock)?;
        // SAFETY: flock on an open descriptor; it does not block (LOCK_NB).
        if unsafe { libc::flock(f.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } != 0 {
            return Err(io::Error::new(
                io::ErrorKind::AddrInUse,
                format!(
                    "the link is in use: another `arm board` serves {} (it holds {}); \
                     stop it, or choose another --link",
                    path.display(),
                    lock.display()
                ),
            ));
        }
        Ok((lock, f))
    }

    impl Link {
        pub fn create(path: &Path) -> io::Result<Link> {
            let lock = lock_link(path)?;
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
                lock,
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
            // Still locked by us: the next emulator creates it afresh.
            let _ = std::fs::remove_file(&self.lock.0);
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
        // Lines not yet taken by the host; written without waiting, so a
        // host that writes but never reads cannot stop the motors.
        let mut outbox: VecDeque<u8> = VecDeque::new();
        link.clear_exclusive();
        while !stop.load(Ordering::Relaxed) {
            let now = Instant::now();
            // A wait under a millisecond is slept here, more exactly than
            // the port's timeout can, and the port only looked at.
            let mut wait = board.next_wake(now);
            if wait < Duration::from_millis(1) {
                std::thread::sleep(wait);
                wait = Duration::ZERO;
            }
            if !outbox.is_empty() {
                wait = wait.min(Duration::from_millis(5));
            }
            link.master.set_timeout(wait).map_err(io::Error::other)?;
            match link.master.read(&mut buf) {
                Ok(n) => board.input(&buf[..n], Instant::now()),
                Err(e) if e.kind() == io::ErrorKind::TimedOut => {}
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                // No host side open (cannot happen while `slave` is held): wait.
                Err(_) => std::thread::sleep(Duration::from_millis(20)),
            }
            board.poll(Instant::now());
            for line in board.take_due(Instant::now()) {
                // A host that does not read leaves the outbox full: whole
                // lines are dropped (a lost line is recovered by the
                // protocol's resend) rather than the motors blocked.
                if outbox.len() + line.len() > OUTBOX {
                    board.stats.dropped += 1;
                } else {
                    outbox.extend(line.as_bytes());
                }
            }
            if !outbox.is_empty() {
                link.master.set_timeout(Duration::ZERO).ok();
                let (front, _) = outbox.as_slices();
                if let Ok(n) = link.master.write(front) {
                    outbox.drain(..n);
                }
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
                version: V3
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
        let r = say(&mut b, 5, Command::Hello { version: 4 });
        assert!(matches!(
            &r[0].reply,
            Reply::Err {
                code: ErrCode::Version,
                text,
            } if text == "this board speaks protocols 1 to 3"
        ));
        // An old board (`protocol=1`) refuses version 2 and says BOOT … 1.
        let mut old = board(
            Box::new(EmptyWorld::default()),
            Faults::parse("protocol=1").unwrap(),
        );
        let boot = parse_reply(old.take_output()[0].as_bytes()).unwrap();
        assert!(matches!(boot.reply, Reply::Boot { version: V1, .. }));
        let r = say(&mut old, 5, Command::Hello { version: 2 });
        assert!(matches!(
            &r[0].reply,
            Reply::Err { code: ErrCode::Version, text } if text == "this board speaks protocol 1"
        ));
    }

    fn mv(steps: Steps, until: Option<CondTable>, after: bool) -> Command {
        Command::Move {
            speed: 10,
            steps,
            until,
            after,
            rest: vec![],
        }
    }

    fn ended(r: &Response) -> (Seq, Option<Why>, Option<Steps>) {
        match &r.reply {
            Reply::Ended { why, made, .. } => (r.seq, Some(*why), *made),
            _ => (r.seq, None, None),
        }
    }

    /// Version 2: motions queued behind the running one start where it ends,
    /// a step period after its last step.
    #[test]
    fn queued_motions_run_back_to_back() {
        let sim = Sim::new(Arm::new(Profile::rm101()), Box::new(EmptyWorld::default()));
        let mut b = Board::new(Box::new(sim), BoardOptions::default());
        b.take_output();
        let t0 = Instant::now();
        let r = say_at(&mut b, 1, Command::Hello { version: 2 }, t0);
        assert!(matches!(r[0].reply, Reply::Hello { version: V2, caps, .. } if caps.window == 4));
        // 100 steps at 1000 steps/s: 0.1 s each.
        for (seq, after) in [(2, false), (3, true), (4, true)] {
            let r = say_at(
                &mut b,
                seq,
                mv(Steps::from_slice(&[100, 0, 0, 0, 0, 0]), None, after),
                t0,
            );
            assert!(r.is_empty(), "{r:?}");
        }
        // A repeat of a queued one is BUSY with nothing done.
        let r = say_at(
            &mut b,
            4,
            mv(Steps::from_slice(&[100, 0, 0, 0, 0, 0]), None, true),
            t0,
        );
        assert_eq!(
            r[0].reply,
            Reply::Busy {
                done: 0,
                total: 100
            }
        );
        // The window holds four (the running one and three behind it).
        let r = say_at(
            &mut b,
            5,
            mv(Steps::from_slice(&[1, 0, 0, 0, 0, 0]), None, true),
            t0,
        );
        assert!(r.is_empty(), "{r:?}");
        let r = say_at(
            &mut b,
            6,
            mv(Steps::from_slice(&[1, 0, 0, 0, 0, 0]), None, true),
            t0,
        );
        assert!(
            matches!(
                r[0].reply,
                Reply::Err {
                    code: ErrCode::Busy,
                    ..
                }
            ),
            "{r:?}"
        );
        b.poll(t0 + Duration::from_millis(150));
        assert_eq!(b.pos()[0], 150, "the second started where the first ended");
        b.poll(t0 + Duration::from_millis(310));
        let out: Vec<_> = b
            .take_output()
            .iter()
            .map(|l| parse_reply(l.as_bytes()).unwrap())
            .filter(|r| !matches!(r.reply, Reply::Busy { .. }))
            .map(|r| ended(&r))
            .collect();
        assert_eq!(
            out,
            vec![
                (2, Some(Why::End), None),
                (3, Some(Why::End), None),
                (4, Some(Why::End), None),
                (5, Some(Why::End), None)
            ]
        );
        assert_eq!(b.pos(), Steps::from_slice(&[301, 0, 0, 0, 0, 0]));
        // Finished: a repeat gets the stored reply.
        let r = say(
            &mut b,
            3,
            mv(Steps::from_slice(&[100, 0, 0, 0, 0, 0]), None, true),
        );
        assert_eq!(ended(&r[0]), (3, Some(Why::End), None));
    }

    /// A condition that stops a motion discards what is queued behind it,
    /// and a `Q` that arrives after such a stop is discarded too.
    #[test]
    fn a_stop_discards_the_queue() {
        let mut b = board(Box::new(Post), Faults::default());
        b.take_output();
        say(&mut b, 1, Command::Hello { version: 2 });
        let blocked = cond_table(&Cond::Blocked(Beam::Upper));
        // At time scale 0 each runs as it arrives: 2 stops at waist 40.
        let r = say(
            &mut b,
            2,
            mv(
                Steps::from_slice(&[60, 0, 0, 0, 0, 0]),
                Some(blocked),
                false,
            ),
        );
        assert_eq!(
            ended(&r[0]),
            (
                2,
                Some(Why::Cond),
                Some(Steps::from_slice(&[40, 0, 0, 0, 0, 0]))
            )
        );
        let r = say(
            &mut b,
            3,
            mv(Steps::from_slice(&[5, 0, 0, 0, 0, 0]), Some(blocked), true),
        );
        assert_eq!(r[0].reply, Reply::Skipped);
        let r = say(
            &mut b,
            4,
            mv(Steps::from_slice(&[5, 0, 0, 0, 0, 0]), None, true),
        );
        assert_eq!(r[0].reply, Reply::Skipped, "the one before was discarded");
        assert_eq!(b.pos()[0], 40);
        // An `S` runs whatever came before.
        let r = say(
            &mut b,
            5,
            mv(Steps::from_slice(&[-5, 0, 0, 0, 0, 0]), None, false),
        );
        assert_eq!(ended(&r[0]), (5, Some(Why::End), None));
        assert_eq!(b.stats.executed.len(), 2);
        // A version-1 session does not know the compact form.
        say(&mut b, 9, Command::Hello { version: 1 });
        let r = say(
            &mut b,
            10,
            mv(Steps::from_slice(&[1, 0, 0, 0, 0, 0]), None, false),
        );
        assert!(
            matches!(&r[0].reply, Reply::Err { code: ErrCode::Syntax, text } if text.contains("unknown command `S:200000`")),
            "{r:?}"
        );
    }

    #[test]
    fn stop_ends_the_running_motion_and_discards_the_queue() {
        let sim = Sim::new(Arm::new(Profile::rm101()), Box::new(EmptyWorld::default()));
        let mut b = Board::new(Box::new(sim), BoardOptions::default());
        b.take_output();
        let t0 = Instant::now();
        say_at(&mut b, 1, Command::Hello { version: 2 }, t0);
        say_at(
            &mut b,
            2,
            mv(Steps::from_slice(&[100, 0, 0, 0, 0, 0]), None, false),
            t0,
        );
        say_at(
            &mut b,
            3,
            mv(Steps::from_slice(&[100, 0, 0, 0, 0, 0]), None, true),
            t0,
        );
        say_at(
            &mut b,
            4,
            mv(Steps::from_slice(&[100, 0, 0, 0, 0, 0]), None, true),
            t0,
        );
        let r = say_at(&mut b, 5, Command::Stop, t0 + Duration::from_millis(130));
        let r: Vec<_> = r
            .into_iter()
            .filter(|r| !matches!(r.reply, Reply::Busy { .. }))
            .collect();
        assert_eq!(ended(&r[0]), (2, Some(Why::End), None));
        assert_eq!(
            ended(&r[1]),
            (
                3,
                Some(Why::Stop),
                Some(Steps::from_slice(&[30, 0, 0, 0, 0, 0]))
            )
        );
        assert_eq!((r[2].seq, &r[2].reply), (4, &Reply::Skipped));
        assert_eq!(
            (r[3].seq, &r[3].reply),
            (
                5,
                &Reply::Stopped {
                    pos: Steps::from_slice(&[130, 0, 0, 0, 0, 0])
                }
            )
        );
        assert_eq!(r.len(), 4);
    }

    #[test]
    fn a_repeated_number_is_answered_not_executed() {
        let mut b = board(Box::new(EmptyWorld::default()), Faults::default());
        say(&mut b, 9, Command::Hello { version: 1 });
        let first = say(
            &mut b,
            10,
            step(Steps::from_slice(&[5, 0, 0, 0, 0, 0]), None),
        );
        let again = say(
            &mut b,
            10,
            step(Steps::from_slice(&[5, 0, 0, 0, 0, 0]), None),
        );
        assert_eq!(first, again);
        assert_eq!(b.pos(), Steps::from_slice(&[5, 0, 0, 0, 0, 0]));
        assert_eq!(b.stats.executed, vec![(0xB007, 10)]);
        assert_eq!(b.stats.replays, 1);
        // Skipping a number is refused and executes nothing.
        let r = say(
            &mut b,
            12,
            step(Steps::from_slice(&[5, 0, 0, 0, 0, 0]), None),
        );
        assert!(matches!(
            r[0].reply,
            Reply::Err {
                code: ErrCode::Seq,
                ..
            }
        ));
        assert_eq!(b.pos(), Steps::from_slice(&[5, 0, 0, 0, 0, 0]));
    }

    #[test]
    fn a_condition_stops_at_the_step_it_first_holds() {
        let mut b = board(Box::new(Post), Faults::default());
        say(&mut b, 1, Command::Hello { version: 1 });
        let blocked = cond_table(&Cond::Blocked(Beam::Upper));
        let r = say(
            &mut b,
            2,
            step(Steps::from_slice(&[60, 30, 0, 0, 0, 0]), Some(blocked)),
        );
        assert_eq!(
            r[0].reply,
            Reply::Done {
                why: Why::Cond,
                sensors: protocol::UPPER,
                made: Steps::from_slice(&[40, 20, 0, 0, 0, 0]),
                note: String::new()
            }
        );
        // Held already: nothing moves.
        let r = say(
            &mut b,
            3,
            step(Steps::from_slice(&[10, 0, 0, 0, 0, 0]), Some(blocked)),
        );
        assert!(
            matches!(r[0].reply, Reply::Done { why: Why::Cond, made, .. } if made == Steps::ZERO)
        );
        // The same stream on the simulator in one piece stops at the same step.
        let mut sim = Sim::new(Arm::new(Profile::rm101()), Box::new(Post));
        let res = sim
            .step(&StepCommand {
                speed: 10,
                steps: Steps::from_slice(&[60, 30, 0, 0, 0, 0]),
                until: Some(Cond::Blocked(Beam::Upper)),
            })
            .unwrap();
        assert_eq!(
            (res.made, res.fired),
            (Steps::from_slice(&[40, 20, 0, 0, 0, 0]), true)
        );
    }

    /// Version 3: a command of several increments runs them in turn, one
    /// reply for all; a condition names the increment it held in, and what
    /// was queued behind it is discarded.
    #[test]
    fn several_increments_to_a_command() {
        let mut b = board(Box::new(Post), Faults::default());
        b.take_output();
        let r = say(&mut b, 1, Command::Hello { version: 3 });
        assert!(matches!(r[0].reply, Reply::Hello { version: V3, caps, .. } if caps.frame == 4));
        let inc = Steps::from_slice(&[15, 7, 0, 0, 0, 0]);
        let frame = |after, until| Command::Move {
            speed: 10,
            steps: inc,
            until,
            after,
            rest: vec![inc, inc],
        };
        let r = say(&mut b, 2, frame(false, None));
        assert_eq!(ended(&r[0]), (2, Some(Why::End), None));
        assert_eq!(b.pos()[0], 45);
        // The beam is blocked from M1 = 40 on (the post): back to 0, a
        // guarded command holds in its third increment, 10 steps in.
        say(
            &mut b,
            3,
            mv(Steps::from_slice(&[-45, -21, 0, 0, 0, 0]), None, false),
        );
        let blocked = cond_table(&Cond::Blocked(Beam::Upper));
        let r = say(&mut b, 4, frame(false, Some(blocked)));
        let Reply::Ended { why, made, at, .. } = &r[0].reply else {
            panic!("{r:?}")
        };
        assert_eq!((*why, *at), (Why::Cond, Some(2)), "{r:?}");
        assert_eq!(made.map(|m| m[0]), Some(10));
        assert_eq!(b.pos()[0], 40);
        // Several increments are version 3's, at most four.
        let mut old = board(Box::new(Post), Faults::default());
        say(&mut old, 1, Command::Hello { version: 2 });
        let r = say(&mut old, 2, frame(false, None));
        assert!(
            matches!(&r[0].reply, Reply::Err { code: ErrCode::Syntax, text } if text.contains("is not a speed and six counts")),
            "{r:?}"
        );
        let five = Command::Move {
            speed: 10,
            steps: inc,
            until: None,
            after: false,
            rest: vec![inc; 4],
        };
        let r = say(&mut b, 5, five);
        assert!(
            matches!(
                &r[0].reply,
                Reply::Err {
                    code: ErrCode::Syntax,
                    ..
                }
            ),
            "{r:?}"
        );
    }

    #[test]
    fn a_collision_ends_the_motion_with_what_was_made() {
        let mut b = board(Box::new(Post), Faults::default());
        say(&mut b, 1, Command::Hello { version: 1 });
        let r = say(
            &mut b,
            2,
            step(Steps::from_slice(&[100, 0, 0, 0, 0, 0]), None),
        );
        match &r[0].reply {
            Reply::Done {
                why: Why::Hit,
                made,
                note,
                ..
            } => {
                assert_eq!(*made, Steps::from_slice(&[89, 0, 0, 0, 0, 0]));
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
                cmd: step(Steps::from_slice(&[1000, 0, 0, 0, 0, 0]), None),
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
                    pos: Steps::from_slice(&[250, 0, 0, 0, 0, 0])
                }));
        assert!(!b.is_moving());
        // A new session stops a motion too and reports the counters.
        say_at(
            &mut b,
            4,
            step(Steps::from_slice(&[100, 0, 0, 0, 0, 0]), None),
            t0,
        );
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
        let r = say(
            &mut b,
            4,
            step(Steps::from_slice(&[10, 0, 0, 0, 0, 0]), None),
        );
        assert!(matches!(r[0].reply, Reply::Boot { .. }), "{r:?}");
        assert_eq!(b.pos(), Steps::ZERO);
        assert!(Faults::parse("melt=1").is_err());
        assert!(Faults::parse("reset-in=0").is_err());
    }

    /// A board that keeps time: real time, a line at `baud`, rangings of
    /// 5 ms (30 ms without an echo), 100 steps a second at speed 1.
    fn timed(baud: u32, time_scale: f64) -> Board {
        let sim = Sim::new(Arm::new(Profile::rm101()), Box::new(EmptyWorld::default()));
        let opts = BoardOptions {
            time_scale,
            ..BoardOptions::default()
        }
        .timed(&crate::profile::Timing::default(), baud);
        let mut b = Board::new(Box::new(sim), opts);
        b.take_output();
        b
    }

    fn secs(s: f64) -> Duration {
        Duration::from_secs_f64(s)
    }

    #[test]
    fn a_wire_takes_ten_bits_a_byte_one_line_after_another() {
        let t0 = Instant::now();
        let mut w = Wire::new(9600, 1.0);
        let a = w.pass(12, t0);
        // Each byte's time is whole nanoseconds: within a microsecond.
        assert!(((a - t0).as_secs_f64() - 0.0125).abs() < 1e-6, "{a:?}");
        // Handed over at once, the second line follows the first.
        let b = w.pass(24, t0);
        assert!(((b - t0).as_secs_f64() - 0.0375).abs() < 1e-6);
        // After a pause it starts when it is handed over.
        let c = w.pass(1, t0 + secs(1.0));
        assert!(((c - t0).as_secs_f64() - (1.0 + 10.0 / 9600.0)).abs() < 1e-6);
        // Half time at a time scale of one half; none at 0 or without a baud.
        let half = Wire::new(9600, 0.5).pass(96, t0) - t0;
        assert!((half.as_secs_f64() - 0.05).abs() < 1e-6, "{half:?}");
        assert_eq!(Wire::new(9600, 0.0).pass(96, t0), t0);
        assert_eq!(Wire::new(0, 1.0).pass(96, t0), t0);
    }

    #[test]
    fn a_line_is_taken_when_its_last_byte_has_arrived_and_its_reply_leaves_the_same_way() {
        let mut b = timed(9600, 1.0);
        // Once the BOOT line has crossed.
        let t0 = Instant::now() + secs(0.1);
        let hello = Request {
            seq: 1,
            cmd: Command::Hello { version: 2 },
        }
        .line();
        // (Each byte's time is whole nanoseconds: a microsecond's margin.)
        let arrives = t0 + secs(hello.len() as f64 * 10.0 / 9600.0 + 1e-6);
        b.input(hello.as_bytes(), t0);
        b.poll(arrives - secs(0.0005));
        assert!(b.take_output().is_empty(), "not yet arrived");
        b.poll(arrives);
        let reply = b.out.front().expect("answered").clone();
        let leaves = reply.1;
        let want = arrives + secs(reply.0.len() as f64 * 10.0 / 9600.0);
        assert!(leaves.max(want) - leaves.min(want) < secs(2e-6));
        assert!(
            b.take_due(leaves - secs(0.0005)).is_empty(),
            "still on the wire"
        );
        let due = b.take_due(leaves);
        assert_eq!(due, vec![reply.0]);
        assert!(matches!(
            parse_reply(due[0].as_bytes()).unwrap().reply,
            Reply::Hello { version: V2, .. }
        ));
        // HELLO does not start the board's clock; the first command does.
        assert_eq!(b.stats.measured(), None);
        // 100 steps at speed 10: 0.1 s on the board, between two lines.
        let t1 = leaves + secs(0.01);
        let cmd = Request {
            seq: 2,
            cmd: step(Steps::from_slice(&[100, 0, 0, 0, 0, 0]), None),
        }
        .line();
        b.input(cmd.as_bytes(), t1);
        let mut at = t1;
        let mut lines = vec![];
        while at < t1 + secs(0.5) {
            at += secs(0.001);
            b.poll(at);
            lines.extend(b.take_due(at));
        }
        let done = lines
            .iter()
            .map(|l| (l.len(), parse_reply(l.as_bytes()).unwrap()))
            .find(|(_, r)| matches!(r.reply, Reply::Done { .. }))
            .expect("the motion ended");
        let want = 0.1 + (cmd.len() + done.0) as f64 * 10.0 / 9600.0;
        let measured = b.stats.measured().expect("measured").as_secs_f64();
        assert!((measured - want).abs() < 1e-6, "{measured} vs {want}");
        assert!(b.summary().contains(&format!("clock {measured:.4} s")));
    }

    #[test]
    fn a_ranging_takes_its_time_and_time_scale_0_none() {
        for (scale, wait) in [(1.0, 0.030), (0.5, 0.015), (0.0, 0.0)] {
            let mut b = timed(115_200, scale);
            let t0 = Instant::now() + secs(0.1);
            say_at(&mut b, 1, Command::Hello { version: 1 }, t0);
            b.poll(t0 + secs(0.01));
            b.take_output();
            // The empty world gives no echo: the board waits `no_echo_ms`.
            let t0 = t0 + secs(0.01);
            let range = Request {
                seq: 2,
                cmd: Command::Range,
            }
            .line();
            b.input(range.as_bytes(), t0);
            let line = range.len() as f64 * 10.0 / 115_200.0 * scale;
            if scale > 0.0 {
                b.poll(t0 + secs(wait + line - 1e-4));
                assert!(b.take_output().is_empty(), "at {scale}: too soon");
            }
            b.poll(t0 + secs(wait + line + 1e-6));
            let r: Vec<_> = b
                .take_output()
                .iter()
                .map(|l| parse_reply(l.as_bytes()).unwrap().reply)
                .collect();
            assert_eq!(r, vec![Reply::Range { count: None }], "at {scale}");
        }
    }
}
