//! The serial backend: a [`Machine`] that drives a board over a serial line
//! with the protocol of [`super::protocol`]. Handshake (the version: 2 when
//! the board speaks it, else 2, else 1; capabilities, boot id, the board's
//! counters), numbered commands (version 1: one at a time; version 2: step
//! commands in their compact form, a window of them queued on the board;
//! version 3: several increments to a command), retries with
//! the same number (the board answers a repeat without executing it),
//! heartbeats while the motors run, STOP on cancel, reset and disconnect
//! detection, and the step journal ([`crate::machine::journal`]): one
//! record per session, since within a board boot host − board is constant.
//! docs/protocol.md is the contract.

use super::protocol::{
    self, Caps, Command, ErrCode, Reply, Request, Response, Seq, V1, V2, V3, WINDOW, Why,
    cond_table, next_seq, sensors_from_bits,
};
use super::{Echo, Machine, MachineError, Sensors, StepCommand, StepResult};
use crate::kinematics::Steps;
use crate::machine::journal::{self, Journal, Record};
use serialport::{ClearBuffer, SerialPort};
use std::collections::VecDeque;
use std::io::{self, Read, Write};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Link settings (docs/protocol.md gives the reasons for the defaults).
#[derive(Debug, Clone, Copy)]
pub struct SerialOptions {
    pub baud: u32,
    /// Silence after which a command is sent again (the board sends BUSY
    /// every 100 ms while it moves).
    pub silence: Duration,
    /// Sends of one command (and unusable lines in a row) before giving up.
    pub attempts: u32,
    /// How long to wait for the board's HELLO (an Arduino resets when the
    /// port opens and takes up to 2 s to boot).
    pub handshake: Duration,
    /// The highest protocol version to offer (a board that speaks only
    /// version 1 is then spoken to in version 1).
    pub version: protocol::Version,
    /// The motors of the arm the host drives: a board with fewer is refused
    /// at HELLO.
    pub motors: usize,
}

impl Default for SerialOptions {
    fn default() -> Self {
        SerialOptions {
            baud: 115_200,
            silence: Duration::from_millis(200),
            attempts: 3,
            handshake: Duration::from_secs(3),
            version: protocol::VERSION,
            motors: protocol::WIRE_MOTORS,
        }
    }
}

/// Link counters, for tests and messages.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// Lines sent again (after silence, garbage or a garbled command).
    pub resends: u64,
    /// Lines received that could not be used.
    pub bad_lines: u64,
    pub commands: u64,
}

/// How a command ended, seen from the host.
enum Answer {
    Reply(Reply),
    /// Cancelled: STOP was sent. The motion's own reply, if it came, and the
    /// board's counters after the stop.
    Stopped {
        done: Option<Reply>,
        pos: Steps,
    },
}

/// The board on a serial port.
pub struct Serial {
    port: Box<dyn SerialPort>,
    name: String,
    rx: Vec<u8>,
    seq: Seq,
    boot: u32,
    caps: Caps,
    /// The protocol version of the session.
    version: protocol::Version,
    /// The board's counters, as it reported them and as its replies moved them.
    board_pos: Steps,
    /// host - board, when the pose is known.
    offset: Option<Steps>,
    journal: Option<Journal>,
    cancel: Arc<AtomicBool>,
    /// Why the link is unusable, once it is.
    dead: Option<String>,
    opts: SerialOptions,
    pub stats: LinkStats,
    /// Version 2: motions sent ahead ([`Machine::step_ahead`]) whose final
    /// reply has not been handed on yet, oldest first.
    pending: VecDeque<Pend>,
}

/// A command sent in a version-2 stream and not yet handed on.
struct Pend {
    /// Set once it is the first unanswered motion: its progress.
    watch: Option<Progress>,
    seq: Seq,
    /// The motion's increments (several in version 3); none for STOP.
    cmds: Vec<StepCommand>,
    line: String,
    reply: Option<Reply>,
    /// Sent again because a later one's reply came first: once is enough
    /// until the line falls silent.
    asked: bool,
}

/// A sequence number to start from that a previous host is unlikely to have used.
fn first_seq() -> Seq {
    let n = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.subsec_nanos());
    (n % 60_000 + 1) as Seq
}

/// A running motion's progress: when its BUSY count last rose.
#[derive(Clone)]
struct Progress {
    since: Instant,
    done: u64,
    bound: Duration,
}

impl Progress {
    fn new(bound: Duration) -> Progress {
        Progress {
            since: Instant::now(),
            done: 0,
            bound,
        }
    }
    fn busy(&mut self, done: u64) {
        if done > self.done {
            (self.done, self.since) = (done, Instant::now());
        }
    }
    fn stalled(&self) -> bool {
        self.since.elapsed() > self.bound
    }
}

/// A line heard from the board.
enum Heard {
    Reply(Response),
    Garbled(String),
}

impl Serial {
    /// Open the port and shake hands; `cancel` set means STOP the motion now.
    pub fn open(
        path: &str,
        opts: SerialOptions,
        cancel: Arc<AtomicBool>,
    ) -> Result<Serial, MachineError> {
        let port = serialport::new(path, opts.baud)
            .timeout(Duration::from_millis(20))
            .open()
            .map_err(|e| MachineError::Io(format!("cannot open the port {path}: {e}")))?;
        let mut s = Serial {
            port,
            name: path.to_string(),
            rx: Vec::new(),
            seq: first_seq(),
            boot: 0,
            caps: Caps::default(),
            version: V1,
            board_pos: Steps::ZERO,
            offset: None,
            journal: None,
            cancel,
            dead: None,
            opts,
            stats: LinkStats::default(),
            pending: VecDeque::new(),
        };
        let _ = s.port.clear(ClearBuffer::All);
        s.handshake()?;
        Ok(s)
    }

    fn handshake(&mut self) -> Result<(), MachineError> {
        let mut offer = self.opts.version.min(protocol::VERSION);
        let mut seq = self.seq;
        let hello = |seq: Seq, version: protocol::Version| {
            Request {
                seq,
                cmd: Command::Hello {
                    version: version.number(),
                },
            }
            .line()
        };
        let mut line = hello(seq, offer);
        let start = Instant::now();
        self.write(&line)?;
        let mut sent = Instant::now();
        // The last line heard that was not a usable answer, and why.
        let mut unusable: Option<String> = None;
        loop {
            if start.elapsed() >= self.opts.handshake
                && let Some(why) = unusable.take()
            {
                return Err(self.fail(format!(
                    "the board on {} answered, but not with a HELLO armscript can read within \
                     {:.1} s: the last line heard was {why} (is it running the armscript \
                     firmware, protocol 1 to 3?)",
                    self.name,
                    self.opts.handshake.as_secs_f64(),
                )));
            }
            if start.elapsed() >= self.opts.handshake {
                return Err(self.fail(format!(
                    "no board answered on {} within {:.1} s (is it running the armscript \
                     firmware at {} baud?)",
                    self.name,
                    self.opts.handshake.as_secs_f64(),
                    self.opts.baud
                )));
            }
            let Some(raw) = self.poll_line(Duration::from_millis(20))? else {
                if sent.elapsed() >= self.opts.silence {
                    self.write(&line)?;
                    sent = Instant::now();
                }
                continue;
            };
            match protocol::parse_reply(&raw) {
                Ok(Response {
                    seq: s,
                    reply:
                        Reply::Hello {
                            version,
                            boot,
                            caps,
                            pos,
                        },
                }) if s == seq => {
                    if version != offer {
                        return Err(self.fail(format!(
                            "the board on {} answered HELLO {offer} with protocol {version}",
                            self.name
                        )));
                    }
                    let motors = self.opts.motors;
                    if (caps.motors as usize) < motors {
                        return Err(self.fail(format!(
                            "the profile's arm has {motors} motors, and the board on {} drives {}: \
                             a board with at least {motors} motor outputs is needed (armscript's \
                             firmware drives {})",
                            self.name,
                            caps.motors,
                            protocol::WIRE_MOTORS
                        )));
                    }
                    if caps.motors as usize > protocol::WIRE_MOTORS || caps.sensors != 4 {
                        return Err(self.fail(format!(
                            "the board on {} drives {} motors and {} sensors; armscript speaks to \
                             up to {} motors and 4 sensors",
                            self.name,
                            caps.motors,
                            caps.sensors,
                            protocol::WIRE_MOTORS
                        )));
                    }
                    self.seq = seq;
                    self.version = version;
                    self.boot = boot;
                    self.caps = caps;
                    self.board_pos = pos;
                    return Ok(());
                }
                // An older board: speak its version (the next number, a new HELLO).
                Ok(Response {
                    seq: s,
                    reply:
                        Reply::Err {
                            code: ErrCode::Version,
                            ..
                        },
                }) if s == seq && offer.below().is_some() => {
                    offer = offer.below().unwrap_or(V1);
                    seq = next_seq(seq);
                    line = hello(seq, offer);
                    self.write(&line)?;
                    sent = Instant::now();
                }
                Ok(Response {
                    seq: s,
                    reply: Reply::Err { code, text },
                }) if s == seq => {
                    return Err(self.fail(format!(
                        "the board on {} refused the handshake ({}): {text}",
                        self.name,
                        code.word()
                    )));
                }
                // It has just started (the port opening reset it): ask again now.
                Ok(Response {
                    reply: Reply::Boot { .. },
                    ..
                }) => {
                    self.write(&line)?;
                    sent = Instant::now();
                }
                // Stale lines from before, or noise while it boots: noted,
                // in case nothing better comes.
                Err(e) => {
                    let text = String::from_utf8_lossy(&raw);
                    let text: String = text.trim_end().chars().take(80).collect();
                    unusable = Some(format!("{e}: `{}`", text.escape_default()));
                }
                Ok(r) => {
                    unusable = Some(format!(
                        "`{}`, not the answer to `{}`",
                        shown(&r.line()),
                        shown(&line)
                    ));
                }
            }
        }
    }

    /// Read the step journal and learn where the arm is: the host's counters,
    /// or why they cannot be known (then the machine refuses to move).
    pub fn attach_journal(&mut self, path: &Path) -> Result<Result<Steps, String>, MachineError> {
        let io =
            |e: io::Error| MachineError::Io(format!("the step journal {}: {e}", path.display()));
        let (mut j, known) = Journal::open(path).map_err(io)?;
        let pos = journal::position(&known, self.boot, self.board_pos);
        if let Ok(host) = pos {
            self.offset = Some(sub(&host, &self.board_pos));
            j.restart(&Record::At {
                seq: 0,
                boot: self.boot,
                made: Steps::ZERO,
                board: self.board_pos,
                host,
            })
            .map_err(io)?;
        }
        self.journal = Some(j);
        Ok(pos)
    }

    /// Declare that the arm stands at home now (put there by hand).
    pub fn zero(&mut self) -> Result<(), MachineError> {
        self.offset = Some(sub(&Steps::ZERO, &self.board_pos));
        let r = Record::Zero {
            boot: self.boot,
            board: self.board_pos,
        };
        if let Some(j) = &mut self.journal {
            j.restart(&r).map_err(|e| {
                MachineError::Io(format!("the step journal {}: {e}", j.path().display()))
            })?;
        }
        Ok(())
    }

    /// Declare the host's counters `host` at the board's counters now (after
    /// homing: where the switches say the arm stands), in the journal too.
    pub fn declare(&mut self, host: Steps) -> Result<(), MachineError> {
        self.offset = Some(sub(&host, &self.board_pos));
        let r = Record::At {
            seq: 0,
            boot: self.boot,
            made: Steps::ZERO,
            board: self.board_pos,
            host,
        };
        if let Some(j) = &mut self.journal {
            j.restart(&r).map_err(|e| {
                MachineError::Io(format!("the step journal {}: {e}", j.path().display()))
            })?;
        }
        Ok(())
    }

    /// The host's step counters, when known.
    pub fn counters(&self) -> Option<Steps> {
        self.offset.map(|o| add(&self.board_pos, &o))
    }

    pub fn boot(&self) -> u32 {
        self.boot
    }

    pub fn caps(&self) -> Caps {
        self.caps
    }

    /// The protocol version of the session.
    pub fn version(&self) -> protocol::Version {
        self.version
    }

    /// Version 3: the most increments the host packs into one command
    /// (the board's `frame`, at most [`protocol::FRAME`]); 1 before.
    fn frame(&self) -> usize {
        if self.version >= V3 {
            (self.caps.frame as usize).clamp(1, protocol::FRAME)
        } else {
            1
        }
    }

    /// The board's own counters since it started.
    pub fn board_counters(&self) -> Steps {
        self.board_pos
    }

    fn fail(&mut self, why: String) -> MachineError {
        self.dead = Some(why.clone());
        MachineError::Io(why)
    }

    fn lost(&mut self, e: io::Error) -> MachineError {
        self.fail(format!(
            "lost the link to the board on {} ({e}): it was unplugged, switched off or killed",
            self.name
        ))
    }

    /// Write a line. The port has no buffer of its own (the bytes go to the
    /// kernel at once), and no flush: a tty's flush waits until the line has
    /// crossed the wire (`tcdrain`), and the host would not hear the board's
    /// replies meanwhile (a 38-byte command is 3.3 ms at 115 200 baud).
    fn write(&mut self, line: &str) -> Result<(), MachineError> {
        let r = self.port.write_all(line.as_bytes());
        r.map_err(|e| self.lost(e))
    }

    /// One line if it arrives within `wait`.
    fn poll_line(&mut self, wait: Duration) -> Result<Option<Vec<u8>>, MachineError> {
        let deadline = Instant::now() + wait;
        let mut buf = [0u8; 256];
        loop {
            if let Some(i) = self.rx.iter().position(|&b| b == b'\n') {
                return Ok(Some(self.rx.drain(..=i).collect()));
            }
            if self.rx.len() > 2 * protocol::MAX_LINE {
                // Noise without newlines: hand it up as one bad line.
                return Ok(Some(std::mem::take(&mut self.rx)));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            let _ = self.port.set_timeout(left);
            match self.port.read(&mut buf) {
                Ok(0) => {
                    return Err(
                        self.lost(io::Error::new(io::ErrorKind::UnexpectedEof, "end of file"))
                    );
                }
                Ok(n) => self.rx.extend_from_slice(&buf[..n]),
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::TimedOut | io::ErrorKind::Interrupted
                    ) => {}
                Err(e) => return Err(self.lost(e)),
            }
        }
    }

    /// One more unusable line in a row: too many end the exchange.
    fn garbled(&mut self, bad: &mut u32, attempts: u32, what: &str) -> Result<(), MachineError> {
        *bad += 1;
        self.stats.bad_lines += 1;
        if *bad > attempts {
            return Err(self.fail(format!(
                "the link to the board on {} is garbled: {bad} unusable lines in a row, \
                 the last {what}",
                self.name
            )));
        }
        Ok(())
    }

    /// What a line from the board is: a reply to look at, or garbage and
    /// why. A reset it reports ends the exchange.
    fn hear(&mut self, raw: &[u8]) -> Result<Heard, MachineError> {
        match protocol::parse_reply(raw) {
            Err(e) => Ok(Heard::Garbled(format!("a reply with {e}"))),
            Ok(Response {
                reply: Reply::Boot { boot, .. },
                ..
            }) => Err(self.reset_detected(Some(boot))),
            Ok(Response {
                reply:
                    Reply::Err {
                        code: ErrCode::NoSession,
                        ..
                    },
                ..
            }) => Err(self.reset_detected(None)),
            Ok(Response {
                seq: 0,
                reply:
                    Reply::Err {
                        code: code @ (ErrCode::Crc | ErrCode::Syntax),
                        text,
                    },
            }) => Ok(Heard::Garbled(format!(
                "the board receiving a garbled command ({}: {text})",
                code.word()
            ))),
            Ok(r) => Ok(Heard::Reply(r)),
        }
    }

    /// A motor stalled: the steps counted are no longer the arm's, and the
    /// journal says so, so the next run refuses until the arm has homed.
    fn stall_detected(&mut self, made: Steps) -> MachineError {
        if let Some(j) = &mut self.journal {
            // Best effort: the board refuses motions until it has homed anyway.
            let _ = j.append(&Record::Lost {
                boot: self.boot,
                why: format!("a motor stalled on the board on {}", self.name),
            });
        }
        self.offset = None;
        MachineError::Stalled {
            made,
            port: self.name.clone(),
        }
    }

    /// The motors with a switch that have not homed since the board
    /// started or last stalled (bit m-1 for motor m).
    pub fn unhomed(&self) -> u8 {
        self.caps.endstops & !self.caps.homed
    }

    /// One motor's homing cycle (docs/protocol.md, "Homing and stalls"):
    /// the board's counters after it.
    pub fn home(&mut self, cmd: Command) -> Result<Steps, MachineError> {
        let Command::Home { motor, .. } = cmd else {
            return Err(MachineError::Board("not a HOME command".into()));
        };
        match self.transact(cmd)? {
            Answer::Reply(Reply::Homed { motor: m, pos }) if m == motor => {
                self.board_pos = pos;
                self.caps.homed |= 1 << (motor - 1);
                Ok(pos)
            }
            Answer::Reply(Reply::Err { code, text }) => {
                self.offset = None;
                Err(MachineError::Board(format!(
                    "homing motor M{motor} failed ({}): {text}",
                    code.word()
                )))
            }
            Answer::Reply(r) => Err(self.unexpected("HOME", &r)),
            Answer::Stopped { pos, .. } => {
                self.board_pos = pos;
                self.offset = None;
                Err(MachineError::Cancelled { made: Steps::ZERO })
            }
        }
    }

    fn reset_detected(&mut self, now: Option<u32>) -> MachineError {
        let seen = match now {
            Some(b) => format!(" (boot {:08X}, now {b:08X})", self.boot),
            None => String::new(),
        };
        let why = format!(
            "the board on {} reset during the run{seen}: the steps it counted are lost, \
             so the arm's position is unknown",
            self.name
        );
        if let Some(j) = &mut self.journal {
            // Best effort: a new boot id alone makes the next run refuse too.
            let _ = j.append(&Record::Lost {
                boot: now.unwrap_or(self.boot),
                why: why.clone(),
            });
        }
        self.offset = None;
        self.fail(why)
    }

    /// Send one command and wait for its answer: resend on silence or a
    /// garbled line, follow heartbeats, STOP on cancel.
    fn transact(&mut self, cmd: Command) -> Result<Answer, MachineError> {
        if let Some(why) = &self.dead {
            return Err(MachineError::Io(why.clone()));
        }
        let moving = cmd.motion().is_some();
        let mut watch = cmd
            .motion()
            .map(|(steps, _, speed)| Progress::new(self.stall_bound(&steps, speed)));
        let seq = next_seq(self.seq);
        self.seq = seq;
        self.stats.commands += 1;
        let mut line = Request { seq, cmd }.line();
        self.write(&line)?;
        let (silence, attempts) = (self.opts.silence, self.opts.attempts);
        let mut heard = Instant::now();
        let mut sent = 1;
        let mut bad = 0;
        let mut stop: Option<Seq> = None;
        let mut done = None;
        loop {
            if moving && stop.is_none() && self.cancel.load(Ordering::Relaxed) {
                let s = next_seq(seq);
                self.seq = s;
                line = Request {
                    seq: s,
                    cmd: Command::Stop,
                }
                .line();
                self.write(&line)?;
                stop = Some(s);
                (sent, heard) = (1, Instant::now());
            }
            if stop.is_none()
                && let Some(w) = &watch
                && w.stalled()
            {
                let line = line.clone();
                return Err(self.stalled(&line, w));
            }
            let Some(raw) = self.poll_line(Duration::from_millis(20))? else {
                if heard.elapsed() >= silence {
                    if sent >= attempts {
                        let t = silence.as_secs_f64() * sent as f64;
                        return Err(self.fail(format!(
                            "the board on {} stopped answering: no reply to `{}` in {t:.2} s",
                            self.name,
                            shown(&line)
                        )));
                    }
                    sent += 1;
                    self.stats.resends += 1;
                    self.write(&line)?;
                    heard = Instant::now();
                }
                continue;
            };
            let garbled = match self.hear(&raw)? {
                Heard::Garbled(what) => Some(what),
                Heard::Reply(Response { seq: s, reply }) => {
                    let ours = s == seq || Some(s) == stop;
                    if ours {
                        (bad, heard) = (0, Instant::now());
                    }
                    match reply {
                        _ if !ours => {} // stale: an answer to an earlier send
                        Reply::Busy { done, .. } => {
                            if let Some(w) = &mut watch {
                                w.busy(done);
                            }
                        }
                        Reply::Stopped { pos } if Some(s) == stop => {
                            return Ok(Answer::Stopped { done, pos });
                        }
                        r if stop.is_some() && s == seq => done = Some(r),
                        r => return Ok(Answer::Reply(r)),
                    }
                    None
                }
            };
            if let Some(what) = garbled {
                self.garbled(&mut bad, attempts, &what)?;
                // The lost line may have been the answer: ask again (same number).
                self.stats.resends += 1;
                self.write(&line)?;
                heard = Instant::now();
            }
        }
    }

    /// How long a motion may go without progress (its BUSY count not
    /// rising, no end): twice the time its ticks take at its speed, and a
    /// second more for the line and the heartbeat.
    fn stall_bound(&self, steps: &Steps, speed: u32) -> Duration {
        let rate = speed.max(1) as f64 * self.caps.rate.max(1) as f64;
        let t = super::ticks(steps) as f64 / rate;
        Duration::from_secs_f64(1.0 + 2.0 * t.min(86_400.0))
    }

    /// A board that answers (BUSY) but whose motion does not progress: a
    /// fault. Its counters are no longer trusted in this session.
    fn stalled(&mut self, line: &str, w: &Progress) -> MachineError {
        self.offset = None;
        self.fail(format!(
            "the board on {} made no progress on `{}` for {:.1} s (its BUSY count stayed at {}): \
             it answers but its motors do not move, so the arm's position is unknown",
            self.name,
            shown(line),
            w.since.elapsed().as_secs_f64(),
            w.done
        ))
    }

    fn unexpected(&mut self, what: &str, r: &Reply) -> MachineError {
        let line = Response {
            seq: self.seq,
            reply: r.clone(),
        }
        .line();
        MachineError::Board(format!("the board answered {what} with `{}`", shown(&line)))
    }

    /// Count steps the board made. Nothing is journaled: the session's one
    /// record and the board's counters in its next HELLO give the count.
    fn made(&mut self, made: &Steps) {
        self.board_pos = add(&self.board_pos, made);
    }
}

impl Serial {
    /// Refuse a step command the board would: no known pose, too many steps.
    fn check_step(&self, cmd: &StepCommand) -> Result<(), MachineError> {
        if self.offset.is_none() {
            return Err(MachineError::Board(
                "the arm's position is unknown: it must be put at home and zeroed first".into(),
            ));
        }
        let max = self.caps.max_steps;
        if cmd
            .steps
            .iter()
            .any(|s| s.unsigned_abs() > max.unsigned_abs())
        {
            return Err(MachineError::Board(format!(
                "a step command of {:?} exceeds the board's limit of ±{max} steps a motor",
                cmd.steps
            )));
        }
        Ok(())
    }

    /// A motion's final reply (either version's form) as its result; the
    /// steps made are counted.
    fn motion_result(
        &mut self,
        cmd: &StepCommand,
        reply: Reply,
    ) -> Result<StepResult, MachineError> {
        let s = &cmd.steps;
        let (why, made, note) = match reply {
            Reply::Done {
                why, made, note, ..
            } => (why, made, note),
            Reply::Ended {
                why, made, note, ..
            } => (why, made.unwrap_or(*s), note),
            Reply::Err { code, text } => {
                return Err(MachineError::Board(format!(
                    "the board refused a step command ({}): {text}",
                    code.word()
                )));
            }
            r => {
                // Made steps the host cannot account for: stop trusting the pose.
                self.offset = None;
                return Err(self.unexpected("a step command", &r));
            }
        };
        if !within(&made, s) || (why == Why::End && made != *s) {
            self.offset = None;
            return Err(MachineError::Board(format!(
                "the board reports {made:?} made of a step command of {s:?}"
            )));
        }
        self.made(&made);
        match why {
            Why::End => Ok(StepResult { made, fired: false }),
            Why::Cond => Ok(StepResult { made, fired: true }),
            // STOP (cancel) or the board's own emergency-stop input.
            Why::Stop => Err(MachineError::Cancelled { made }),
            Why::Hit => Err(MachineError::Collision {
                message: note,
                made,
            }),
            Why::Stall => Err(self.stall_detected(made)),
        }
    }

    /// Version 2: send step commands in their compact form, up to the
    /// board's window ahead of the one running (each after the first a `Q`:
    /// it runs only if the one before made all its steps), and hand each
    /// result to `each` in order. After a command that does not make all its
    /// steps nothing more is sent, and the board discards what was queued
    /// (`K`): those never ran and get no result. Lost and garbled lines are
    /// recovered by sending the unanswered lines again (a repeat is answered
    /// from the board's memory, never executed twice). `Err` is a dead link.
    /// With `ahead`, it returns once the last of `cmds` is sent, the
    /// unanswered ones kept in `self.pending` for the next call (their
    /// results go to that call's `each`, first); a later command is a `Q`
    /// behind them, so it runs only if they made all their steps.
    fn stream(
        &mut self,
        cmds: &[StepCommand],
        each: &mut dyn FnMut(&StepCommand, Result<StepResult, MachineError>) -> bool,
        ahead: bool,
    ) -> Result<(), MachineError> {
        if let Some(why) = &self.dead {
            self.pending.clear();
            return Err(MachineError::Io(why.clone()));
        }
        let window = (self.caps.window as usize).clamp(1, WINDOW);
        let frame = self.frame();
        let (silence, attempts) = (self.opts.silence, self.opts.attempts);
        let mut pending: VecDeque<Pend> = std::mem::take(&mut self.pending);
        let mut next = 0;
        let mut sending = true;
        let mut stopped: Option<Steps> = None;
        let mut stop_sent = false;
        let mut heard = Instant::now();
        let (mut sent, mut bad, mut seq_errs) = (1, 0, 0);
        // Send again the unanswered lines among the first `upto`.
        let resend = |me: &mut Serial, pending: &VecDeque<Pend>, upto: usize| {
            for p in pending.iter().take(upto).filter(|p| p.reply.is_none()) {
                me.stats.resends += 1;
                me.write(&p.line)?;
            }
            Ok::<(), MachineError>(())
        };
        // A command the board would refuse, found before it was sent: its
        // error comes after the results of those sent before it.
        let mut refused: Option<(usize, MachineError)> = None;
        let mut went_on = true;
        // Version 3: the commands the increments go as (smaller first ones
        // to an idle board), as the clock packs them.
        let idle = pending
            .is_empty()
            .then_some((self.opts.baud, self.caps.rate));
        let mut plan = protocol::packing(cmds, frame, idle).into_iter();
        loop {
            if sending && self.cancel.load(Ordering::Relaxed) {
                sending = false;
            }
            while sending && pending.len() < window && next < cmds.len() {
                // Version 3: the next increments of the same speed and
                // condition go as one command.
                let k = plan.next().unwrap_or(1);
                let ok = cmds[next..next + k]
                    .iter()
                    .position(|c| self.check_step(c).is_err())
                    .unwrap_or(k);
                if ok == 0 {
                    if let Err(e) = self.check_step(&cmds[next]) {
                        refused = Some((next, e));
                    }
                    sending = false;
                    break;
                }
                let group = &cmds[next..next + ok];
                let c = &group[0];
                let seq = next_seq(self.seq);
                self.seq = seq;
                self.stats.commands += 1;
                let cmd = Command::Move {
                    speed: c.speed,
                    steps: c.steps,
                    until: c.until.as_ref().map(cond_table),
                    after: next > 0 || !pending.is_empty(),
                    rest: group[1..].iter().map(|c| c.steps).collect(),
                };
                let line = Request { seq, cmd }.line();
                self.write(&line)?;
                pending.push_back(Pend {
                    watch: None,
                    seq,
                    cmds: group.to_vec(),
                    line,
                    reply: None,
                    asked: false,
                });
                next += ok;
            }
            // Results in order, as far as they are known.
            while pending.front().is_some_and(|p| p.reply.is_some()) {
                let Some(Pend {
                    cmds: group, reply, ..
                }) = pending.pop_front()
                else {
                    break;
                };
                let Some(r) = reply else { continue };
                if group.is_empty() || r == Reply::Skipped {
                    continue;
                }
                // Version 3: the increments before the one it ended in made
                // all their steps; those after it never ran.
                let ended_at = match &r {
                    Reply::Ended { why: Why::End, .. } => group.len() - 1,
                    Reply::Ended { at, .. } => at.map_or(0, |a| a as usize),
                    _ => 0,
                };
                if ended_at >= group.len() {
                    self.offset = None;
                    return Err(self.unexpected("a step command", &r));
                }
                for (i, c) in group.iter().enumerate().take(ended_at + 1) {
                    let r = if i == ended_at {
                        self.motion_result(c, r.clone())
                    } else {
                        self.motion_result(c, all_made())
                    };
                    if !matches!(r, Ok(StepResult { fired: false, .. })) {
                        (sending, went_on) = (false, false);
                    }
                    if !each(c, r) {
                        (sending, went_on) = (false, false);
                    }
                }
            }
            // Sent ahead: the rest is heard by the next call.
            if ahead && sending && next == cmds.len() && !stop_sent && refused.is_none() {
                self.pending = pending;
                return Ok(());
            }
            if pending.is_empty() && (!sending || next == cmds.len()) {
                if let Some((i, e)) = refused.take()
                    && went_on
                {
                    each(&cmds[i], Err(e));
                }
                if let Some(pos) = stopped
                    && pos != self.board_pos
                {
                    self.offset = None;
                    return Err(MachineError::Board(format!(
                        "the board stands at {pos:?}, the host counted {:?}",
                        self.board_pos
                    )));
                }
                return Ok(());
            }
            // Cancel: STOP ends the running motion and discards the queue.
            if !stop_sent && self.cancel.load(Ordering::Relaxed) {
                stop_sent = true;
                sending = false;
                let seq = next_seq(self.seq);
                self.seq = seq;
                let line = Request {
                    seq,
                    cmd: Command::Stop,
                }
                .line();
                self.write(&line)?;
                pending.push_back(Pend {
                    watch: None,
                    seq,
                    cmds: Vec::new(),
                    line,
                    reply: None,
                    asked: false,
                });
                (sent, heard) = (1, Instant::now());
            }
            // The motion running now (the first unanswered) must progress.
            if !stop_sent
                && let Some(p) = pending.iter_mut().find(|p| p.reply.is_none())
                && !p.cmds.is_empty()
            {
                let bound = p
                    .cmds
                    .iter()
                    .map(|c| self.stall_bound(&c.steps, c.speed))
                    .sum();
                let w = p.watch.get_or_insert_with(|| Progress::new(bound));
                if w.stalled() {
                    let (line, w) = (p.line.clone(), w.clone());
                    return Err(self.stalled(&line, &w));
                }
            }
            let Some(raw) = self.poll_line(Duration::from_millis(20))? else {
                if heard.elapsed() >= silence {
                    if sent >= attempts {
                        let t = silence.as_secs_f64() * sent as f64;
                        let line = pending
                            .iter()
                            .find(|p| p.reply.is_none())
                            .map_or(String::new(), |p| p.line.clone());
                        return Err(self.fail(format!(
                            "the board on {} stopped answering: no reply to `{}` in {t:.2} s",
                            self.name,
                            shown(&line)
                        )));
                    }
                    sent += 1;
                    resend(self, &pending, pending.len())?;
                    heard = Instant::now();
                }
                continue;
            };
            let garbled = match self.hear(&raw)? {
                Heard::Garbled(what) => Some((what, usize::MAX)),
                Heard::Reply(Response { seq: s, reply }) => {
                    match pending.iter().position(|p| p.seq == s) {
                        // Stale: an answer to an earlier send.
                        None => None,
                        Some(i) => {
                            heard = Instant::now();
                            sent = 1;
                            match reply {
                                Reply::Busy { done, .. } => {
                                    bad = 0;
                                    if let Some(w) = &mut pending[i].watch {
                                        w.busy(done);
                                    }
                                    None
                                }
                                // A line before it was lost: send again up to
                                // it. Not garbage (the board is fine), but
                                // bounded: no progress after many means the
                                // board counts numbers of its own.
                                Reply::Err {
                                    code: ErrCode::Seq,
                                    text,
                                } => {
                                    seq_errs += 1;
                                    if seq_errs > attempts as usize * WINDOW {
                                        return Err(self.fail(format!(
                                            "the board on {} keeps refusing the numbers sent \
                                             ({seq_errs} times `ERR seq {text}`)",
                                            self.name
                                        )));
                                    }
                                    resend(self, &pending, i + 1)?;
                                    None
                                }
                                r => {
                                    (bad, seq_errs) = (0, 0);
                                    if let Reply::Stopped { pos } = &r {
                                        stopped = Some(*pos);
                                    }
                                    if pending[i].reply.is_none() {
                                        pending[i].reply = Some(r);
                                    }
                                    // Replies come in order: an earlier one unanswered was lost.
                                    for p in pending.iter_mut().take(i) {
                                        if p.reply.is_none() && !p.asked {
                                            p.asked = true;
                                            self.stats.resends += 1;
                                            self.write(&p.line)?;
                                        }
                                    }
                                    None
                                }
                            }
                        }
                    }
                }
            };
            if let Some((what, upto)) = garbled {
                self.garbled(&mut bad, attempts, &what)?;
                resend(self, &pending, upto)?;
                heard = Instant::now();
            }
        }
    }
}

impl Serial {
    /// [`Serial::stream`], a failed link reported by the oldest command
    /// not yet answered (the one it was on).
    fn stream_reporting(
        &mut self,
        cmds: &[StepCommand],
        each: &mut dyn FnMut(&StepCommand, Result<StepResult, MachineError>) -> bool,
        ahead: bool,
    ) {
        let first = self
            .pending
            .iter()
            .find_map(|p| p.cmds.first().cloned())
            .or_else(|| cmds.first().cloned());
        if let Err(e) = self.stream(cmds, each, ahead) {
            self.pending.clear();
            if let Some(c) = first {
                each(&c, Err(e));
            }
        }
    }
}

/// The end of an increment that made all its steps, inside a version-3
/// command that ended in a later one.
fn all_made() -> Reply {
    Reply::Ended {
        why: Why::End,
        sensors: 0,
        made: None,
        note: String::new(),
        at: None,
    }
}

/// A line as shown in a message: without its checksum and newline.
fn shown(line: &str) -> &str {
    line.trim_end()
        .rsplit_once('*')
        .map_or(line.trim_end(), |p| p.0)
}

fn add(a: &Steps, b: &Steps) -> Steps {
    a.apply(b)
}

fn sub(a: &Steps, b: &Steps) -> Steps {
    b.to(a)
}

/// Each motor made between 0 and its count, in its direction.
fn within(made: &Steps, asked: &Steps) -> bool {
    made.iter()
        .zip(asked)
        .all(|(m, a)| m.signum() * a.signum() >= 0 && m.unsigned_abs() <= a.unsigned_abs())
}

impl Machine for Serial {
    fn keeps_time(&self) -> bool {
        true
    }

    fn name(&self) -> String {
        format!("board on {}", self.name)
    }

    fn step(&mut self, cmd: &StepCommand) -> Result<StepResult, MachineError> {
        if self.version >= V2 {
            let mut out = None;
            self.stream(
                std::slice::from_ref(cmd),
                &mut |_, r| {
                    out = Some(r);
                    true
                },
                false,
            )?;
            // A single S is never discarded: no result means it was never
            // sent, because the run was cancelled first.
            return out.unwrap_or(Err(MachineError::Cancelled { made: Steps::ZERO }));
        }
        self.check_step(cmd)?;
        let s = &cmd.steps;
        let c = Command::v1_motion(cmd);
        let before = self.board_pos;
        let reply = match self.transact(c)? {
            Answer::Stopped { done, pos } => {
                let made = match done {
                    Some(Reply::Done { made, .. }) if within(&made, s) => made,
                    _ => sub(&pos, &before),
                };
                self.made(&made);
                self.board_pos = pos;
                return Err(MachineError::Cancelled { made });
            }
            Answer::Reply(r) => r,
        };
        self.motion_result(cmd, reply)
    }

    fn step_all(
        &mut self,
        cmds: &[StepCommand],
        each: &mut dyn FnMut(&StepCommand, Result<StepResult, MachineError>) -> bool,
    ) {
        if self.version < V2 {
            for c in cmds {
                let r = self.step(c);
                let go = matches!(r, Ok(StepResult { fired: false, .. }));
                if !each(c, r) || !go {
                    return;
                }
            }
            return;
        }
        self.stream_reporting(cmds, each, false);
    }

    fn step_ahead(
        &mut self,
        cmds: &[StepCommand],
        each: &mut dyn FnMut(&StepCommand, Result<StepResult, MachineError>) -> bool,
    ) {
        if self.version < V2 {
            return self.step_all(cmds, each);
        }
        self.stream_reporting(cmds, each, true);
    }

    fn settle(
        &mut self,
        each: &mut dyn FnMut(&StepCommand, Result<StepResult, MachineError>) -> bool,
    ) {
        if !self.pending.is_empty() {
            self.stream_reporting(&[], each, false);
        }
    }

    fn sends_ahead(&self) -> bool {
        self.version >= V2
    }

    fn queued(&self) -> usize {
        self.pending.iter().map(|p| p.cmds.len()).sum()
    }

    fn sensors(&mut self) -> Result<Sensors, MachineError> {
        match self.transact(Command::Sense)? {
            Answer::Reply(Reply::Sense { sensors }) => Ok(sensors_from_bits(sensors)),
            Answer::Reply(Reply::Err { code, text }) => Err(MachineError::Sensor(format!(
                "the board could not read the sensors ({}): {text}",
                code.word()
            ))),
            Answer::Reply(r) => Err(self.unexpected("SENSE", &r)),
            Answer::Stopped { .. } => Err(MachineError::Cancelled { made: Steps::ZERO }),
        }
    }

    fn range(&mut self) -> Result<Echo, MachineError> {
        match self.transact(Command::Range)? {
            Answer::Reply(Reply::Range { count }) => Ok(count),
            Answer::Reply(Reply::Err { code, text }) => Err(MachineError::Sensor(format!(
                "the board could not range ({}): {text}",
                code.word()
            ))),
            Answer::Reply(r) => Err(self.unexpected("RANGE", &r)),
            Answer::Stopped { .. } => Err(MachineError::Cancelled { made: Steps::ZERO }),
        }
    }

    fn stop(&mut self) -> Result<(), MachineError> {
        if self.dead.is_some() {
            return Ok(());
        }
        match self.transact(Command::Stop)? {
            Answer::Reply(Reply::Stopped { pos }) => {
                if pos != self.board_pos {
                    // Only a motion the host did not count could explain it.
                    self.offset = None;
                    return Err(MachineError::Board(format!(
                        "the board stands at {pos:?}, the host counted {:?}",
                        self.board_pos
                    )));
                }
                Ok(())
            }
            Answer::Reply(r) => Err(self.unexpected("STOP", &r)),
            Answer::Stopped { .. } => Ok(()),
        }
    }

    fn max_steps(&self) -> Option<u64> {
        Some(self.caps.max_steps.max(1) as u64)
    }

    fn link(&self) -> Option<super::timing::Link> {
        Some(super::timing::Link {
            baud: self.opts.baud,
            version: self.version,
            window: (self.caps.window as usize).clamp(1, WINDOW),
            frame: self.frame(),
            step_rate: self.caps.rate,
        })
    }

    fn held(&mut self) -> Option<String> {
        if !self.caps.held || self.dead.is_some() {
            return None;
        }
        match self.transact(Command::Held) {
            Ok(Answer::Reply(Reply::Held { name })) => name,
            _ => None,
        }
    }
}

/// Open a port, shake hands and read the journal: the machine and the host's
/// counters (or why they are unknown).
pub fn connect(
    port: &str,
    opts: SerialOptions,
    state: &Path,
    cancel: Arc<AtomicBool>,
) -> Result<(Serial, Result<Steps, String>), MachineError> {
    let mut s = Serial::open(port, opts, cancel)?;
    let pos = s.attach_journal(state)?;
    Ok((s, pos))
}

/// The serial ports this system has, as `name  description` lines.
pub fn list_ports() -> Result<Vec<String>, String> {
    // Without libudev serialport scans /sys/class/tty and panics when it is missing.
    #[cfg(target_os = "linux")]
    if !Path::new("/sys/class/tty").is_dir() {
        return Ok(vec![]);
    }
    let ports = serialport::available_ports().map_err(|e| e.to_string())?;
    Ok(ports
        .into_iter()
        .map(|p| {
            let kind = match p.port_type {
                serialport::SerialPortType::UsbPort(u) => format!(
                    "usb {:04x}:{:04x}{}{}",
                    u.vid,
                    u.pid,
                    u.manufacturer.map(|m| format!(" {m}")).unwrap_or_default(),
                    u.product.map(|m| format!(" {m}")).unwrap_or_default()
                ),
                serialport::SerialPortType::PciPort => "pci".into(),
                serialport::SerialPortType::BluetoothPort => "bluetooth".into(),
                serialport::SerialPortType::Unknown => "unknown".into(),
            };
            format!("{}  {kind}", p.port_name)
        })
        .collect())
}
