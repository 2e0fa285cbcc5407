//! The host–board line protocol (docs/protocol.md), as pure functions shared
//! by the serial backend and the board emulator: framing with a CRC-16 per
//! line, sequence numbers, requests and replies (version 1's words,
//! version 2's compact step commands and their replies, version 3's several
//! increments to a command), and the stop
//! condition as a 16-bit truth table over the four sensor bits. Nothing here
//! does I/O, so the reply parser can be fuzzed on its own.

use super::Sensors;
use crate::kinematics::Steps;

/// Motors a command and a reply carry: the board's six channels (a profile
/// with more is refused at HELLO; one with fewer sends zeros for the rest).
pub const WIRE_MOTORS: usize = 6;
use crate::machine::Cond;
use std::fmt::Write as _;

/// A version of the protocol: what a host and a board agree on at HELLO
/// (the host asks for a number; a board answers with one it speaks).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Version {
    /// The first protocol: one command at a time, every line in words.
    V1 = 1,
    /// A queue of step commands on the board and their compact form.
    V2 = 2,
    /// Version 2 with several increments to a compact step command, one
    /// reply a command (docs/protocol.md, "Version 3").
    V3 = 3,
}

pub use Version::{V1, V2, V3};

/// The highest version this side speaks (a host offers it; a board accepts
/// it and every one below).
pub const VERSION: Version = V3;

/// Version 3: the most increments one compact step command carries (the
/// board says its own in HELLO, `frame=`; this is the emulator's and the
/// firmware's, and the most a host packs).
pub const FRAME: usize = 4;

impl Version {
    /// Its number on the wire and in a profile's `timing.protocol`.
    pub fn number(self) -> u32 {
        self as u32
    }

    /// The next version down (a host offers it to an older board).
    pub fn below(self) -> Option<Version> {
        match self {
            V1 => None,
            V2 => Some(V1),
            V3 => Some(V2),
        }
    }

    /// The version a number names, if armscript speaks it.
    pub fn from_number(n: u32) -> Option<Version> {
        match n {
            1 => Some(V1),
            2 => Some(V2),
            3 => Some(V3),
            _ => None,
        }
    }
}

impl std::fmt::Display for Version {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.number())
    }
}
/// Commands a version-2 board holds at once: the running motion and the
/// ones queued behind it; also how many of the last numbers it can repeat.
pub const WINDOW: usize = 4;
/// What [`frame`] adds to a line's body: `*`, four hex digits, newline.
pub const FRAME_BYTES: usize = 6;
/// The longest line either side accepts, checksum included (bytes).
pub const MAX_LINE: usize = 200;

/// A sequence number: 1…65535, wrapping past 0 (0 marks unsolicited lines).
pub type Seq = u16;

/// Largest |step counter| either side accepts on the wire: far beyond any
/// arm, small enough that sums of a few never overflow.
pub const MAX_COUNTER: i64 = 1 << 40;

/// A step counter from text, within ±[`MAX_COUNTER`].
pub fn counter(w: &str) -> Option<i64> {
    w.parse::<i64>()
        .ok()
        .filter(|v| v.unsigned_abs() <= MAX_COUNTER as u64)
}

/// The sequence number after `s`.
pub fn next_seq(s: Seq) -> Seq {
    if s == Seq::MAX { 1 } else { s + 1 }
}

/// The sequence number before `s`.
pub fn prev_seq(s: Seq) -> Seq {
    if s <= 1 { Seq::MAX } else { s - 1 }
}

/// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF): avr-libc's
/// `_crc_xmodem_update` started from 0xFFFF computes the same.
pub fn crc16(data: &[u8]) -> u16 {
    let mut crc: u16 = 0xFFFF;
    for &b in data {
        crc ^= (b as u16) << 8;
        for _ in 0..8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x1021
            } else {
                crc << 1
            };
        }
    }
    crc
}

/// A line on the wire: `body*CCCC\n`, CCCC the CRC of `body` in hex.
pub fn frame(body: &str) -> String {
    debug_assert_eq!(
        format!("*{:04X}\n", crc16(body.as_bytes())).len(),
        FRAME_BYTES
    );
    format!("{body}*{:04X}\n", crc16(body.as_bytes()))
}

/// A line from what writes its body.
fn framed(body: impl FnOnce(&mut String)) -> String {
    let mut s = String::new();
    body(&mut s);
    frame(&s)
}

/// The length in bytes of the line `body` writes, measured in `scratch`
/// (the clock's: no allocation a line).
fn framed_len(scratch: &mut String, body: impl FnOnce(&mut String)) -> usize {
    scratch.clear();
    body(scratch);
    scratch.len() + FRAME_BYTES
}

/// Why a received line was rejected before its meaning was looked at.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LineError {
    #[error("a line longer than {MAX_LINE} bytes")]
    TooLong,
    #[error("a line that is not ASCII text")]
    NotText,
    #[error("a line without a checksum")]
    NoChecksum,
    #[error("a bad checksum (sent {sent:04X}, computed {computed:04X})")]
    BadChecksum { sent: u16, computed: u16 },
    #[error("a malformed line: {0}")]
    Syntax(String),
}

/// Check a line's checksum and return its body. Trailing `\r`/`\n` are ignored.
pub fn unframe(line: &[u8]) -> Result<&str, LineError> {
    let mut end = line.len();
    while end > 0 && matches!(line[end - 1], b'\n' | b'\r') {
        end -= 1;
    }
    let line = &line[..end];
    if line.len() > MAX_LINE {
        return Err(LineError::TooLong);
    }
    if !line.iter().all(|b| (0x20..0x7F).contains(b)) {
        return Err(LineError::NotText);
    }
    let text = std::str::from_utf8(line).map_err(|_| LineError::NotText)?;
    let Some(star) = text.rfind('*') else {
        return Err(LineError::NoChecksum);
    };
    let (body, ck) = (&text[..star], &text[star + 1..]);
    if ck.len() != 4 || !ck.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(LineError::NoChecksum);
    }
    let sent = u16::from_str_radix(ck, 16).map_err(|_| LineError::NoChecksum)?;
    let computed = crc16(body.as_bytes());
    if sent != computed {
        return Err(LineError::BadChecksum { sent, computed });
    }
    Ok(body)
}

/// The sensor bits, as the board reads them in one port read.
pub const UPPER: u8 = 1;
pub const LOWER: u8 = 2;
pub const TOUCH_LEFT: u8 = 4;
pub const TOUCH_RIGHT: u8 = 8;

pub fn sensor_bits(s: &Sensors) -> u8 {
    [
        (s.upper_blocked, UPPER),
        (s.lower_blocked, LOWER),
        (s.touch_left, TOUCH_LEFT),
        (s.touch_right, TOUCH_RIGHT),
    ]
    .iter()
    .filter(|(on, _)| *on)
    .fold(0, |b, (_, bit)| b | bit)
}

pub fn sensors_from_bits(b: u8) -> Sensors {
    Sensors {
        upper_blocked: b & UPPER != 0,
        lower_blocked: b & LOWER != 0,
        touch_left: b & TOUCH_LEFT != 0,
        touch_right: b & TOUCH_RIGHT != 0,
    }
}

/// A stop condition as the board holds it: bit `s` is set when the condition
/// holds for sensor bits `s`. Any `not`/`and`/`or` of the four sensors is
/// one such table, and the board evaluates it with one shift per motor step.
pub type CondTable = u16;

pub fn cond_table(c: &Cond) -> CondTable {
    (0..16u8).fold(0, |t, s| {
        if c.holds(&sensors_from_bits(s)) {
            t | 1 << s
        } else {
            t
        }
    })
}

pub fn table_holds(t: CondTable, bits: u8) -> bool {
    t >> (bits & 0x0F) & 1 != 0
}

/// Host → board.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Command {
    /// Start a session: stop any motion, forget old sequence numbers.
    Hello {
        version: u32,
    },
    /// Move all six motors, interpolated one motor step at a time.
    Step {
        speed: u32,
        steps: Steps,
        until: Option<CondTable>,
    },
    /// Move only the gripper (M6).
    Grip {
        speed: u32,
        steps: i64,
        until: Option<CondTable>,
    },
    /// Version 2's compact step command (`S…`, or `Q…` with `after`): queued
    /// behind a running one; with `after` it runs only if the command
    /// numbered one less was a motion that made all its steps. Version 3:
    /// `rest` holds further increments, each run as its own motion after
    /// the one before (same speed and condition), one reply for all.
    Move {
        speed: u32,
        steps: Steps,
        until: Option<CondTable>,
        after: bool,
        rest: Vec<Steps>,
    },
    Sense,
    Range,
    /// Emergency stop: at the next motor step.
    Stop,
    /// Emulator only: the object between the closed fingers.
    Held,
    /// The homing cycle of one motor (docs/protocol.md, "Homing and
    /// stalls"): seek the switch at `fast` (at most `max` steps), back off
    /// `backoff` at `slow`, seek again at `slow`; the counter is then `at`.
    Home {
        motor: u8,
        /// 1 or -1: the counter's direction toward the switch.
        dir: i8,
        fast: u32,
        slow: u32,
        backoff: u64,
        max: u64,
        at: i64,
    },
}

impl Command {
    /// How version 1 asks for a step command: `GRIP` when only the gripper
    /// moves, `STEP` otherwise.
    pub fn v1_motion(cmd: &super::StepCommand) -> Command {
        Command::v1_with(cmd, cmd.until.as_ref().map(cond_table))
    }

    /// [`Command::v1_motion`] with its condition's table given (the clock
    /// counts only its length).
    pub fn v1_with(cmd: &super::StepCommand, until: Option<CondTable>) -> Command {
        let s = &cmd.steps;
        if s.0[..5].iter().all(|&v| v == 0) && s[5] != 0 && s.0[6..].iter().all(|&v| v == 0) {
            Command::Grip {
                speed: cmd.speed,
                steps: s[5],
                until,
            }
        } else {
            Command::Step {
                speed: cmd.speed,
                steps: *s,
                until,
            }
        }
    }

    /// The motion a command asks for, if it moves motors.
    pub fn motion(&self) -> Option<(Steps, Option<CondTable>, u32)> {
        match *self {
            Command::Step {
                speed,
                steps,
                until,
            } => Some((steps, until, speed)),
            Command::Grip {
                speed,
                steps,
                until,
            } => Some((Steps::from_slice(&[0, 0, 0, 0, 0, steps]), until, speed)),
            Command::Move {
                speed,
                steps,
                until,
                ..
            } => Some((steps, until, speed)),
            _ => None,
        }
    }
}

/// A numbered command.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Request {
    pub seq: Seq,
    pub cmd: Command,
}

fn push_until(s: &mut String, until: Option<CondTable>) {
    if let Some(t) = until {
        let _ = write!(s, " {t:04X}");
    }
}

impl Request {
    /// The framed line.
    pub fn line(&self) -> String {
        framed(|s| self.body(s))
    }

    /// The framed line's length in bytes, measured in `scratch`.
    pub fn line_len(&self, scratch: &mut String) -> usize {
        framed_len(scratch, |s| self.body(s))
    }

    /// The framed line's length in bytes, counted without writing it (the
    /// clock's, once a command: `tests::lengths_are_the_lines`).
    pub fn wire_len(&self) -> usize {
        let until = |u: &Option<CondTable>| if u.is_some() { 5 } else { 0 };
        let body = match &self.cmd {
            Command::Hello { version } => 6 + dec_len(*version as u64),
            Command::Step {
                speed,
                steps,
                until: u,
            } => {
                5 + dec_len(*speed as u64)
                    + steps
                        .first(WIRE_MOTORS)
                        .iter()
                        .map(|v| 1 + signed_len(*v))
                        .sum::<usize>()
                    + until(u)
            }
            Command::Grip {
                speed,
                steps,
                until: u,
            } => 6 + dec_len(*speed as u64) + signed_len(*steps) + until(u),
            Command::Move {
                speed,
                steps,
                until: u,
                after: _,
                rest,
            } => move_body_len(*speed, std::iter::once(steps).chain(rest), u.is_some()),
            Command::Sense | Command::Range => 5,
            Command::Stop | Command::Held => 4,
            Command::Home {
                motor,
                dir,
                fast,
                slow,
                backoff,
                max,
                at,
            } => {
                4 + 7
                    + dec_len(*motor as u64)
                    + signed_len(*dir as i64)
                    + dec_len(*fast as u64)
                    + dec_len(*slow as u64)
                    + dec_len(*backoff)
                    + dec_len(*max)
                    + signed_len(*at)
            }
        };
        dec_len(self.seq as u64) + 1 + body + FRAME_BYTES
    }

    /// The line before its checksum.
    fn body(&self, s: &mut String) {
        let _ = write!(s, "{} ", self.seq);
        match &self.cmd {
            Command::Hello { version } => {
                let _ = write!(s, "HELLO {version}");
            }
            Command::Step {
                speed,
                steps,
                until,
            } => {
                let _ = write!(s, "STEP {speed}");
                for v in steps.first(WIRE_MOTORS) {
                    let _ = write!(s, " {v}");
                }
                push_until(s, *until);
            }
            Command::Grip {
                speed,
                steps,
                until,
            } => {
                let _ = write!(s, "GRIP {speed} {steps}");
                push_until(s, *until);
            }
            Command::Move {
                speed,
                steps,
                until,
                after,
                rest,
            } => {
                s.push(if *after { 'Q' } else { 'S' });
                push_num(s, *speed as u64);
                for inc in std::iter::once(steps).chain(rest) {
                    for v in inc.first(WIRE_MOTORS) {
                        push_count(s, *v);
                    }
                }
                push_until(s, *until);
            }
            Command::Sense => s.push_str("SENSE"),
            Command::Range => s.push_str("RANGE"),
            Command::Stop => s.push_str("STOP"),
            Command::Held => s.push_str("HELD"),
            Command::Home {
                motor,
                dir,
                fast,
                slow,
                backoff,
                max,
                at,
            } => {
                let _ = write!(s, "HOME {motor} {dir} {fast} {slow} {backoff} {max} {at}");
            }
        }
    }
}

/// Error replies.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ErrCode {
    /// The board received a line with a bad checksum (reply seq 0).
    Crc,
    /// A well-framed line the board could not read.
    Syntax,
    /// An argument out of range (too many steps, speed 0).
    Range,
    /// No HELLO since the board started: it was reset.
    NoSession,
    /// Neither the last sequence number nor the next one.
    Seq,
    /// A command other than STOP or HELLO while the motors run.
    Busy,
    /// A HELLO with a protocol version the board does not speak.
    Version,
    /// A homing cycle failed (the motor's position is unknown).
    Home,
    /// A motion refused after a stall or a reset: home first.
    Unhomed,
    /// A code this host does not know.
    Other(String),
}

impl ErrCode {
    pub fn word(&self) -> &str {
        match self {
            ErrCode::Crc => "crc",
            ErrCode::Syntax => "syntax",
            ErrCode::Range => "range",
            ErrCode::NoSession => "nosession",
            ErrCode::Seq => "seq",
            ErrCode::Busy => "busy",
            ErrCode::Version => "version",
            ErrCode::Home => "home",
            ErrCode::Unhomed => "unhomed",
            ErrCode::Other(s) => s,
        }
    }

    fn from_word(w: &str) -> ErrCode {
        match w {
            "crc" => ErrCode::Crc,
            "syntax" => ErrCode::Syntax,
            "range" => ErrCode::Range,
            "nosession" => ErrCode::NoSession,
            "seq" => ErrCode::Seq,
            "busy" => ErrCode::Busy,
            "version" => ErrCode::Version,
            "home" => ErrCode::Home,
            "unhomed" => ErrCode::Unhomed,
            other => ErrCode::Other(other.to_string()),
        }
    }
}

/// Why a motion ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Why {
    /// Every step made.
    End,
    /// The stop condition held (before the first step or after one).
    Cond,
    /// Stopped by STOP, a new HELLO or the board's emergency-stop input.
    Stop,
    /// Emulator only: the hand ran into something.
    Hit,
    /// A motor stalled (a driver's diagnostic, or a switch closed where
    /// none should): the counts are not trusted; home first.
    Stall,
}

impl Why {
    /// Version 2's one-letter form (docs/protocol.md, "Version 2").
    pub fn letter(self) -> char {
        match self {
            Why::End => 'F',
            Why::Cond => 'C',
            Why::Stop => 'X',
            Why::Hit => 'W',
            Why::Stall => 'T',
        }
    }

    fn from_letter(c: u8) -> Option<Why> {
        Some(match c {
            b'F' => Why::End,
            b'C' => Why::Cond,
            b'X' => Why::Stop,
            b'W' => Why::Hit,
            b'T' => Why::Stall,
            _ => return None,
        })
    }

    pub fn word(self) -> &'static str {
        match self {
            Why::End => "end",
            Why::Cond => "cond",
            Why::Stop => "stop",
            Why::Hit => "hit",
            Why::Stall => "stall",
        }
    }
}

/// What a board can do, from its HELLO reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Caps {
    pub motors: u32,
    pub sensors: u32,
    /// Largest |steps| of one motor in one command.
    pub max_steps: i64,
    /// Motor steps per second per unit of speed.
    pub rate: u32,
    /// Resolution of the echo count, µs.
    pub sonar_us: u32,
    /// Interval of BUSY lines during a motion, ms.
    pub heartbeat_ms: u32,
    /// The board answers HELD (the emulator).
    pub held: bool,
    /// Commands the board holds at once (version 2; 1 means no queue).
    pub window: u32,
    /// Version 3: the most increments one compact step command may carry
    /// (1: one, as in version 2).
    pub frame: u32,
    /// Bit m-1: motor m has a homing switch (`endstops=`, absent 0).
    pub endstops: u8,
    /// Bit m-1: motor m has homed since the board started or last stalled.
    pub homed: u8,
}

impl Default for Caps {
    fn default() -> Self {
        Caps {
            motors: 6,
            sensors: 4,
            max_steps: 32767,
            rate: 100,
            sonar_us: 10,
            heartbeat_ms: 100,
            held: false,
            window: 1,
            frame: 1,
            endstops: 0,
            homed: 0,
        }
    }
}

/// Board → host.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Reply {
    Hello {
        version: Version,
        /// Changes at every board start.
        boot: u32,
        caps: Caps,
        /// The board's step counters since it started.
        pos: Steps,
    },
    /// Sent every heartbeat while a motion runs: motor steps done of total.
    Busy {
        done: u64,
        total: u64,
    },
    /// A motion ended.
    Done {
        why: Why,
        /// Sensor bits when it stopped.
        sensors: u8,
        made: Steps,
        /// With `hit`: what was hit.
        note: String,
    },
    Sense {
        sensors: u8,
    },
    /// Echo count in `sonar_us` units, or no echo.
    Range {
        count: Option<u32>,
    },
    /// STOP done; the board's counters after it.
    Stopped {
        pos: Steps,
    },
    Held {
        name: Option<String>,
    },
    /// A homing cycle ended: the motor, and the board's counters after it.
    Homed {
        motor: u8,
        pos: Steps,
    },
    Err {
        code: ErrCode,
        text: String,
    },
    /// Unsolicited (seq 0), at every board start.
    Boot {
        boot: u32,
        version: Version,
    },
    /// Version 2's compact end of a `S`/`Q` motion: `F<s>` when every step
    /// was made (`made` is then `None`: the counts sent), otherwise `C`, `X`
    /// or `W` with the sensor bits and the steps made. Version 3, a command
    /// of several increments: `at` is the one it ended in (those before it
    /// made all their steps, those after it never ran).
    Ended {
        why: Why,
        sensors: u8,
        made: Option<Steps>,
        note: String,
        at: Option<u32>,
    },
    /// Version 2: a queued command discarded unexecuted, because the motion
    /// before it did not make all its steps (`K`).
    Skipped,
}

/// A reply to command `seq` (0: unsolicited or not attributable).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Response {
    pub seq: Seq,
    pub reply: Reply,
}

/// Six counters, joined by `sep` (the journal writes them the same way).
pub fn push_steps(s: &mut String, v: &Steps, sep: char) {
    for (i, x) in v.first(WIRE_MOTORS).iter().enumerate() {
        if i > 0 {
            s.push(sep);
        }
        let _ = write!(s, "{x}");
    }
}

impl Response {
    /// The framed line.
    pub fn line(&self) -> String {
        framed(|s| self.body(s))
    }

    /// The framed line's length in bytes, measured in `scratch`.
    pub fn line_len(&self, scratch: &mut String) -> usize {
        framed_len(scratch, |s| self.body(s))
    }

    /// The framed line's length in bytes, counted without writing it
    /// (a HELLO, once a session, is written).
    pub fn wire_len(&self) -> usize {
        let steps = |v: &Steps| {
            let v = v.first(WIRE_MOTORS);
            v.iter().map(|x| signed_len(*x)).sum::<usize>() + v.len().saturating_sub(1)
        };
        let note = |n: &str| {
            if n.is_empty() {
                0
            } else {
                1 + escaped_len(n, MAX_TEXT)
            }
        };
        let body = match &self.reply {
            Reply::Hello { .. } => return self.line().len(),
            Reply::Busy { done, total } => 6 + dec_len(*done) + dec_len(*total),
            Reply::Done {
                why,
                sensors,
                made,
                note: n,
            } => 7 + why.word().len() + hex_len(*sensors as u64) + steps(made) + note(n),
            Reply::Sense { sensors } => 6 + hex_len(*sensors as u64),
            Reply::Range { count } => 6 + count.map_or(1, |c| dec_len(c as u64)),
            Reply::Stopped { pos } => 8 + steps(pos),
            Reply::Homed { motor, pos } => 7 + dec_len(*motor as u64) + steps(pos),
            Reply::Held { name } => match name {
                Some(n) if !n.is_empty() && n != "-" => 5 + escaped_len(n, MAX_TEXT),
                _ => 6,
            },
            Reply::Err { code, text } => 4 + code.word().len() + note(text),
            // `{boot:08X}`: a u32 is at most eight hex digits.
            Reply::Boot { version, .. } => 14 + dec_len(version.number() as u64),
            Reply::Ended {
                why,
                sensors,
                made,
                note: n,
                at,
            } => {
                let counts = match (made, *why == Why::End) {
                    (Some(m), false) => {
                        m.first(WIRE_MOTORS)
                            .iter()
                            .map(|v| count_len(*v))
                            .sum::<usize>()
                            + at.map_or(0, |a| num_len(a as u64))
                    }
                    (Some(_), true) | (None, _) => 0,
                };
                1 + hex_len(*sensors as u64) + counts + note(n)
            }
            Reply::Skipped => 1,
        };
        dec_len(self.seq as u64) + 1 + body + FRAME_BYTES
    }

    /// The line before its checksum.
    fn body(&self, s: &mut String) {
        let _ = write!(s, "{} ", self.seq);
        match &self.reply {
            Reply::Hello {
                version,
                boot,
                caps,
                pos,
            } => {
                let _ = write!(
                    s,
                    "HELLO {version} boot={boot:08X} motors={} sensors={} max_steps={} rate={} \
                     sonar_us={} heartbeat_ms={} held={} ",
                    caps.motors,
                    caps.sensors,
                    caps.max_steps,
                    caps.rate,
                    caps.sonar_us,
                    caps.heartbeat_ms,
                    caps.held as u8
                );
                if caps.window > 1 {
                    let _ = write!(s, "window={} ", caps.window);
                }
                if caps.frame > 1 {
                    let _ = write!(s, "frame={} ", caps.frame);
                }
                // Only a board with switches says so: the others' HELLO is as before.
                if caps.endstops != 0 {
                    let _ = write!(s, "endstops={:X} homed={:X} ", caps.endstops, caps.homed);
                }
                s.push_str("pos=");
                push_steps(s, pos, ',');
            }
            Reply::Busy { done, total } => {
                let _ = write!(s, "BUSY {done} {total}");
            }
            Reply::Done {
                why,
                sensors,
                made,
                note,
            } => {
                let _ = write!(s, "DONE {} {sensors:X} ", why.word());
                push_steps(s, made, ' ');
                if !note.is_empty() {
                    let _ = write!(s, " {}", escape(note, MAX_TEXT));
                }
            }
            Reply::Sense { sensors } => {
                let _ = write!(s, "SENSE {sensors:X}");
            }
            Reply::Range { count } => match count {
                Some(c) => {
                    let _ = write!(s, "RANGE {c}");
                }
                None => s.push_str("RANGE -"),
            },
            Reply::Stopped { pos } => {
                s.push_str("STOPPED ");
                push_steps(s, pos, ' ');
            }
            Reply::Held { name } => match name {
                Some(n) if !n.is_empty() && n != "-" => {
                    let _ = write!(s, "HELD {}", escape(n, MAX_TEXT));
                }
                _ => s.push_str("HELD -"),
            },
            Reply::Homed { motor, pos } => {
                let _ = write!(s, "HOMED {motor} ");
                push_steps(s, pos, ' ');
            }
            Reply::Err { code, text } => {
                let _ = write!(s, "ERR {}", code.word());
                if !text.is_empty() {
                    let _ = write!(s, " {}", escape(text, MAX_TEXT));
                }
            }
            Reply::Boot { boot, version } => {
                let _ = write!(s, "BOOT {boot:08X} {version}");
            }
            Reply::Ended {
                why,
                sensors,
                made,
                note,
                at,
            } => {
                let _ = write!(s, "{}{sensors:X}", why.letter());
                if let (Some(m), false) = (made, *why == Why::End) {
                    if let Some(a) = at {
                        push_num(s, *a as u64);
                    }
                    for v in m.first(WIRE_MOTORS) {
                        push_count(s, *v);
                    }
                }
                if !note.is_empty() {
                    let _ = write!(s, " {}", escape(note, MAX_TEXT));
                }
            }
            Reply::Skipped => s.push('K'),
        }
    }
}

/// Version 3: how many of `cmds`, from the first, a host sends as one
/// command: those with the first one's speed and condition, at most
/// `frame`, and the line within [`MAX_LINE`] (with a five-digit number).
pub fn pack(cmds: &[super::StepCommand], frame: usize) -> usize {
    let Some(first) = cmds.first() else { return 0 };
    let mut len = move_line_len(Seq::MAX, first.speed, [&first.steps], first.until.is_some());
    let mut k = 1;
    for c in &cmds[1..] {
        if k >= frame || c.speed != first.speed || c.until != first.until {
            break;
        }
        len += move_body_len(0, [&c.steps], false) - 2;
        if len > MAX_LINE {
            break;
        }
        k += 1;
    }
    k
}

/// Version 3: the commands a host packs a line's increments into (how many
/// each carries, from the first). [`pack`] greedily, except from an idle
/// board (`idle`: the link's baud and the motors' steps a second at speed 1,
/// given when nothing sent before is still on the board): its motors wait
/// for the whole of the first line, so the first two commands carry fewer
/// increments when that makes the line's first [`LOOK`] increments end
/// sooner — a short first line starts the motors early, and the lines after
/// it must still arrive before they are needed. The host and the clock
/// (`timing::Clock::batch`) both pack so.
pub fn packing(cmds: &[super::StepCommand], frame: usize, idle: Option<(u32, u32)>) -> Vec<usize> {
    let greedy = |mut at: usize, upto: usize, out: &mut Vec<usize>| {
        while at < upto {
            let k = pack(&cmds[at..], frame);
            out.push(k);
            at += k;
        }
    };
    let mut plan = vec![];
    let Some((baud, rate)) = idle.filter(|_| frame > 1 && cmds.len() > 1) else {
        greedy(0, cmds.len(), &mut plan);
        return plan;
    };
    let look = cmds.len().min(LOOK);
    let mut best: Option<(f64, usize, usize)> = None;
    // Larger first: a smaller command is taken only when strictly sooner.
    for k1 in (1..=pack(cmds, frame)).rev() {
        let more = pack(&cmds[k1..], frame);
        for k2 in (more.min(1)..=more).rev() {
            let mut p = vec![k1];
            if k2 > 0 {
                p.push(k2);
            }
            greedy(k1 + k2, look, &mut p);
            let t = first_ends(cmds, &p, look, baud, rate);
            if best.is_none_or(|(b, ..)| t < b) {
                best = Some((t, k1, k2));
            }
        }
    }
    let (_, k1, k2) = best.unwrap_or((0.0, pack(cmds, frame), 0));
    plan.push(k1);
    if k2 > 0 {
        plan.push(k2);
    }
    greedy(k1 + k2, cmds.len(), &mut plan);
    plan
}

/// How many of a line's increments [`packing`] looks at.
pub const LOOK: usize = 32;

/// When increment `upto` − 1 of `cmds` ends, sent as commands of `plan`'s
/// sizes to an idle board from time 0: each line after the one before on
/// the wire, at most [`WINDOW`] unanswered, each command's increments after
/// its line has arrived and the motion before has ended.
fn first_ends(
    cmds: &[super::StepCommand],
    plan: &[usize],
    upto: usize,
    baud: u32,
    rate: u32,
) -> f64 {
    let byte = 10.0 / baud.max(1) as f64;
    // A final reply `N F0`, with a five-digit number.
    let reply = (dec_len(Seq::MAX as u64) + 3 + FRAME_BYTES) as f64 * byte;
    let (mut wire, mut motors, mut at) = (0.0f64, 0.0f64, 0);
    let mut answered = std::collections::VecDeque::new();
    for &k in plan {
        let c = &cmds[at];
        let group = &cmds[at..at + k];
        let bytes = move_line_len(
            Seq::MAX,
            c.speed,
            group.iter().map(|c| &c.steps),
            c.until.is_some(),
        );
        if answered.len() >= WINDOW {
            wire = wire.max(answered.pop_front().unwrap_or(0.0));
        }
        wire += bytes as f64 * byte;
        motors = motors.max(wire);
        for g in group {
            motors += super::ticks(&g.steps) as f64 / (g.speed.max(1) as f64 * rate.max(1) as f64);
            at += 1;
            if at >= upto {
                return motors;
            }
        }
        answered.push_back(motors + reply);
    }
    motors
}

/// Decimal digits of `v`.
pub fn dec_len(v: u64) -> usize {
    v.checked_ilog10().map_or(1, |d| d as usize + 1)
}

/// Bytes of `v` in decimal, a minus sign included.
fn signed_len(v: i64) -> usize {
    dec_len(v.unsigned_abs()) + usize::from(v < 0)
}

/// Upper-case hex digits of `v` (`{:X}`).
fn hex_len(v: u64) -> usize {
    v.checked_ilog2().map_or(1, |b| b as usize / 4 + 1)
}

/// Characters of [`push_num`]'s base-32 form of `v`.
fn num_len(v: u64) -> usize {
    v.checked_ilog2().map_or(1, |b| b as usize / 5 + 1)
}

/// Characters of [`push_count`]'s form of `c`.
fn count_len(c: i64) -> usize {
    num_len(((c << 1) ^ (c >> 63)) as u64)
}

/// The body of a compact step command after its sequence number and space:
/// `S`/`Q`, the speed, every increment's counts, the condition (the clock
/// counts a version-3 command of several increments with it).
pub fn move_body_len<'a>(
    speed: u32,
    incs: impl IntoIterator<Item = &'a Steps>,
    until: bool,
) -> usize {
    1 + num_len(speed as u64)
        + incs
            .into_iter()
            .map(|s| {
                s.first(WIRE_MOTORS)
                    .iter()
                    .map(|v| count_len(*v))
                    .sum::<usize>()
            })
            .sum::<usize>()
        + if until { 5 } else { 0 }
}

/// The framed line of a compact step command numbered `seq` (bytes).
pub fn move_line_len<'a>(
    seq: Seq,
    speed: u32,
    incs: impl IntoIterator<Item = &'a Steps>,
    until: bool,
) -> usize {
    dec_len(seq as u64) + 1 + move_body_len(speed, incs, until) + FRAME_BYTES
}

/// The length of [`escape`]`(text, max)`, without building it.
fn escaped_len(text: &str, max: usize) -> usize {
    let mut n = 0;
    for b in text.bytes() {
        let piece = if (0x20..0x7F).contains(&b) && b != b'%' {
            1
        } else {
            3
        };
        if n + piece > max {
            break;
        }
        n += piece;
    }
    n
}

/// Free text at the end of a reply (an error's text, a name): bytes outside
/// printable ASCII, and `%`, as `%XX`; cut to `max` bytes so the line fits.
pub fn escape(text: &str, max: usize) -> String {
    let mut out = String::new();
    for b in text.bytes() {
        let piece = if (0x20..0x7F).contains(&b) && b != b'%' {
            (b as char).to_string()
        } else {
            format!("%{b:02X}")
        };
        if out.len() + piece.len() > max {
            break;
        }
        out.push_str(&piece);
    }
    out
}

/// The inverse of [`escape`]; a `%` not followed by two hex digits stays.
pub fn unescape(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        let hex = b
            .get(i + 1..i + 3)
            .and_then(|h| std::str::from_utf8(h).ok())
            .filter(|h| h.bytes().all(|c| c.is_ascii_hexdigit()))
            .and_then(|h| u8::from_str_radix(h, 16).ok());
        match (b[i], hex) {
            (b'%', Some(v)) => {
                out.push(v);
                i += 3;
            }
            (c, _) => {
                out.push(c);
                i += 1;
            }
        }
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Version 2's compact numbers: base 32, most significant digit first; the
/// last digit of a number is one of `0` … `O` (0x30 + d), the others one of
/// `P` … `o` (0x50 + d), so numbers follow each other without separators.
/// Signed counts are zigzagged first (0, -1, 1, -2 … → 0, 1, 2, 3 …), so a
/// count within ±15 is one character and one within ±511 two.
pub fn push_num(s: &mut String, v: u64) {
    let mut d = [0u8; 13];
    let mut n = 0;
    let mut x = v;
    loop {
        d[n] = (x & 31) as u8;
        n += 1;
        x >>= 5;
        if x == 0 {
            break;
        }
    }
    for k in (0..n).rev() {
        let base = if k == 0 { b'0' } else { b'P' };
        s.push((base + d[k]) as char);
    }
}

pub fn push_count(s: &mut String, c: i64) {
    push_num(s, ((c << 1) ^ (c >> 63)) as u64);
}

/// The next compact number in `b` from `*at`: at most 9 digits (45 bits),
/// no leading zero digit (`P`), so every number has one spelling.
fn read_num(b: &[u8], at: &mut usize) -> Option<u64> {
    let mut v: u64 = 0;
    for k in 0..9 {
        let c = *b.get(*at)?;
        *at += 1;
        match c {
            b'0'..=b'O' => return Some(v << 5 | (c - b'0') as u64),
            b'P'..=b'o' if !(k == 0 && c == b'P') => v = v << 5 | (c - b'P') as u64,
            _ => return None,
        }
    }
    None
}

fn read_count(b: &[u8], at: &mut usize) -> Option<i64> {
    let z = read_num(b, at)?;
    let c = (z >> 1) as i64 ^ -((z & 1) as i64);
    (c.unsigned_abs() <= MAX_COUNTER as u64).then_some(c)
}

/// `S<speed><m1>…<m6>` or `Q…`, then (version 3) more sets of six counts:
/// whether it waits for the one before, the speed, the counts.
type CompactMove = (bool, u32, Steps, Vec<Steps>);

fn compact_move(w: &str) -> Option<CompactMove> {
    let b = w.as_bytes();
    let after = match b.first()? {
        b'S' => false,
        b'Q' => true,
        _ => return None,
    };
    let mut at = 1;
    let speed = u32::try_from(read_num(b, &mut at)?).ok()?;
    let mut incs = Vec::new();
    loop {
        let mut steps = Steps::ZERO;
        for x in &mut steps.0[..WIRE_MOTORS] {
            *x = read_count(b, &mut at)?;
        }
        incs.push(steps);
        if at == b.len() {
            break;
        }
    }
    let first = incs.remove(0);
    Some((after, speed, first, incs))
}

/// `F<s>`, or `C`/`X`/`W` with the sensor digit, (version 3, several
/// increments) the one it ended in, and six counts.
fn compact_end(w: &str) -> Option<(Why, u8, Option<Steps>, Option<u32>)> {
    let b = w.as_bytes();
    let why = Why::from_letter(*b.first()?)?;
    let s = (*b.get(1)? as char).to_digit(16)? as u8;
    if !b[1].is_ascii_digit() && !b[1].is_ascii_uppercase() {
        return None;
    }
    if why == Why::End {
        return (b.len() == 2).then_some((why, s, None, None));
    }
    // Six counts, or an increment's index and six counts.
    let mut at = 2;
    let mut nums = [0u64; WIRE_MOTORS + 1];
    let mut n = 0;
    while at < b.len() && n <= WIRE_MOTORS {
        nums[n] = read_num(b, &mut at)?;
        n += 1;
    }
    if at != b.len() || n < WIRE_MOTORS {
        return None;
    }
    let (index, counts) = if n == WIRE_MOTORS + 1 {
        (Some(u32::try_from(nums[0]).ok()?), &nums[1..])
    } else {
        (None, &nums[..WIRE_MOTORS])
    };
    let mut made = Steps::ZERO;
    for (x, &z) in made.0[..WIRE_MOTORS].iter_mut().zip(counts) {
        let c = (z >> 1) as i64 ^ -((z & 1) as i64);
        if c.unsigned_abs() > MAX_COUNTER as u64 {
            return None;
        }
        *x = c;
    }
    Some((why, s, Some(made), index))
}

/// Longest free text in a reply, escaped.
const MAX_TEXT: usize = 100;

/// Words of a body, with the position of the rest of the line.
struct Words<'a> {
    text: &'a str,
    at: usize,
}

impl<'a> Words<'a> {
    fn new(text: &'a str) -> Self {
        Words { text, at: 0 }
    }

    fn next(&mut self) -> Option<&'a str> {
        let rest = &self.text[self.at..];
        let skip = rest.len() - rest.trim_start_matches(' ').len();
        let rest = &rest[skip..];
        if rest.is_empty() {
            self.at = self.text.len();
            return None;
        }
        let len = rest.find(' ').unwrap_or(rest.len());
        self.at += skip + len;
        Some(&rest[..len])
    }

    fn word(&mut self, what: &str) -> Result<&'a str, LineError> {
        self.next()
            .ok_or_else(|| LineError::Syntax(format!("missing {what}")))
    }

    fn num<T: std::str::FromStr>(&mut self, what: &str) -> Result<T, LineError> {
        let w = self.word(what)?;
        w.parse()
            .map_err(|_| LineError::Syntax(format!("{what} `{w}` is not a number")))
    }

    /// A protocol version armscript speaks.
    fn version(&mut self) -> Result<Version, LineError> {
        let n: u32 = self.num("version")?;
        Version::from_number(n).ok_or_else(|| {
            LineError::Syntax(format!("protocol version {n} is not one armscript speaks"))
        })
    }

    fn counter(&mut self, what: &str) -> Result<i64, LineError> {
        let w = self.word(what)?;
        counter(w).ok_or_else(|| LineError::Syntax(format!("{what} `{w}` is not a step count")))
    }

    fn steps(&mut self) -> Result<Steps, LineError> {
        let mut v = Steps::ZERO;
        for (i, x) in v.0[..WIRE_MOTORS].iter_mut().enumerate() {
            *x = self.counter(&format!("M{}", i + 1))?;
        }
        Ok(v)
    }

    /// The rest of the line, trimmed.
    fn rest(&mut self) -> &'a str {
        let r = self.text[self.at..].trim();
        self.at = self.text.len();
        r
    }

    fn end(&mut self) -> Result<(), LineError> {
        match self.next() {
            None => Ok(()),
            Some(w) => Err(LineError::Syntax(format!("unexpected `{w}`"))),
        }
    }
}

fn hex<T: TryFrom<u32>>(w: &str, digits: usize, what: &str) -> Result<T, LineError> {
    let bad = || LineError::Syntax(format!("{what} `{w}` is not {digits} hex digits"));
    if w.is_empty() || w.len() > digits || !w.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(bad());
    }
    let v = u32::from_str_radix(w, 16).map_err(|_| bad())?;
    T::try_from(v).map_err(|_| bad())
}

/// Six counters written `1,-2,0,0,0,5`.
pub fn steps_csv(w: &str) -> Result<Steps, LineError> {
    let mut v = Steps::ZERO;
    let mut parts = w.split(',');
    for (i, x) in v.0[..WIRE_MOTORS].iter_mut().enumerate() {
        let p = parts
            .next()
            .ok_or_else(|| LineError::Syntax(format!("pos has no M{}", i + 1)))?;
        *x = counter(p).ok_or_else(|| {
            LineError::Syntax(format!("pos M{} `{p}` is not a step count", i + 1))
        })?;
    }
    if parts.next().is_some() {
        return Err(LineError::Syntax("pos has more than six counters".into()));
    }
    Ok(v)
}

fn seq_of(w: &mut Words<'_>) -> Result<Seq, LineError> {
    w.num("sequence number")
}

fn hello(w: &mut Words<'_>) -> Result<Reply, LineError> {
    let version = w.version()?;
    let mut caps = Caps::default();
    let (mut boot, mut pos) = (None, None);
    while let Some(kv) = w.next() {
        let Some((k, v)) = kv.split_once('=') else {
            return Err(LineError::Syntax(format!("`{kv}` is not key=value")));
        };
        let n = || {
            v.parse::<u32>()
                .map_err(|_| LineError::Syntax(format!("{k}=`{v}` is not a number")))
        };
        match k {
            "boot" => boot = Some(hex::<u32>(v, 8, "boot")?),
            "pos" => pos = Some(steps_csv(v)?),
            "motors" => caps.motors = n()?,
            "sensors" => caps.sensors = n()?,
            "max_steps" => caps.max_steps = n()? as i64,
            "rate" => caps.rate = n()?,
            "sonar_us" => caps.sonar_us = n()?,
            "heartbeat_ms" => caps.heartbeat_ms = n()?,
            "held" => caps.held = n()? != 0,
            "window" => caps.window = n()?.max(1),
            "frame" => caps.frame = n()?.max(1),
            "endstops" => caps.endstops = hex::<u8>(v, 2, "endstops")?,
            "homed" => caps.homed = hex::<u8>(v, 2, "homed")?,
            // Later versions may add capabilities: ignore what we do not know.
            _ => {}
        }
    }
    Ok(Reply::Hello {
        version,
        boot: boot.ok_or_else(|| LineError::Syntax("HELLO without boot=".into()))?,
        caps,
        pos: pos.ok_or_else(|| LineError::Syntax("HELLO without pos=".into()))?,
    })
}

/// Parse a reply line (host side). Pure; any bytes give `Ok` or `Err`.
pub fn parse_reply(line: &[u8]) -> Result<Response, LineError> {
    let body = unframe(line)?;
    let mut w = Words::new(body);
    let seq = seq_of(&mut w)?;
    let verb = w.word("reply word")?;
    let reply = match verb {
        "HELLO" => hello(&mut w)?,
        "BUSY" => {
            let done = w.num("done")?;
            let total = w.num("total")?;
            if done > total {
                return Err(LineError::Syntax(format!("BUSY {done} of {total}")));
            }
            Reply::Busy { done, total }
        }
        "DONE" => {
            let why = match w.word("why")? {
                "end" => Why::End,
                "cond" => Why::Cond,
                "stop" => Why::Stop,
                "hit" => Why::Hit,
                "stall" => Why::Stall,
                other => return Err(LineError::Syntax(format!("unknown DONE reason `{other}`"))),
            };
            let sensors = hex::<u8>(w.word("sensor bits")?, 1, "sensor bits")?;
            let made = w.steps()?;
            let note = unescape(w.rest());
            Reply::Done {
                why,
                sensors,
                made,
                note,
            }
        }
        "SENSE" => Reply::Sense {
            sensors: hex::<u8>(w.word("sensor bits")?, 1, "sensor bits")?,
        },
        "RANGE" => {
            let c = w.word("count")?;
            let count = if c == "-" {
                None
            } else {
                Some(
                    c.parse()
                        .map_err(|_| LineError::Syntax(format!("count `{c}` is not a number")))?,
                )
            };
            Reply::Range { count }
        }
        "STOPPED" => Reply::Stopped { pos: w.steps()? },
        "HOMED" => Reply::Homed {
            motor: w.num("motor")?,
            pos: w.steps()?,
        },
        "HELD" => {
            let n = w.rest();
            if n.is_empty() {
                return Err(LineError::Syntax("HELD without a name or `-`".into()));
            }
            Reply::Held {
                name: (n != "-").then(|| unescape(n)),
            }
        }
        "ERR" => Reply::Err {
            code: ErrCode::from_word(w.word("error code")?),
            text: unescape(w.rest()),
        },
        "BOOT" => Reply::Boot {
            boot: hex::<u32>(w.word("boot")?, 8, "boot")?,
            version: w.version()?,
        },
        "K" => Reply::Skipped,
        other => match compact_end(other) {
            Some((why, sensors, made, at)) => Reply::Ended {
                why,
                sensors,
                made,
                note: unescape(w.rest()),
                at,
            },
            None => return Err(LineError::Syntax(format!("unknown reply `{other}`"))),
        },
    };
    w.end()?;
    Ok(Response { seq, reply })
}

/// A request line that could not be used (board side): the sequence number
/// if one could be read, and the error to reply with.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BadRequest {
    pub seq: Option<Seq>,
    pub code: ErrCode,
    pub text: String,
}

/// Parse a request line (board side).
pub fn parse_request(line: &[u8]) -> Result<Request, BadRequest> {
    let body = unframe(line).map_err(|e| BadRequest {
        seq: None,
        code: match e {
            LineError::BadChecksum { .. } | LineError::NoChecksum => ErrCode::Crc,
            _ => ErrCode::Syntax,
        },
        text: e.to_string(),
    })?;
    let mut w = Words::new(body);
    let seq = seq_of(&mut w).map_err(|e| BadRequest {
        seq: None,
        code: ErrCode::Syntax,
        text: e.to_string(),
    })?;
    let bad = |e: LineError| BadRequest {
        seq: Some(seq),
        code: ErrCode::Syntax,
        text: e.to_string(),
    };
    if seq == 0 {
        return Err(bad(LineError::Syntax("sequence number 0".into())));
    }
    let until = |w: &mut Words<'_>| -> Result<Option<CondTable>, LineError> {
        w.next().map(|t| hex::<u16>(t, 4, "condition")).transpose()
    };
    let cmd = (|| -> Result<Command, LineError> {
        Ok(match w.word("command")? {
            "HELLO" => Command::Hello {
                version: w.num("version")?,
            },
            "STEP" => Command::Step {
                speed: w.num("speed")?,
                steps: w.steps()?,
                until: until(&mut w)?,
            },
            "GRIP" => Command::Grip {
                speed: w.num("speed")?,
                steps: w.counter("steps")?,
                until: until(&mut w)?,
            },
            "SENSE" => Command::Sense,
            "RANGE" => Command::Range,
            "STOP" => Command::Stop,
            "HELD" => Command::Held,
            "HOME" => Command::Home {
                motor: w.num("motor")?,
                dir: match w.counter("direction")? {
                    1 => 1,
                    -1 => -1,
                    d => return Err(LineError::Syntax(format!("direction `{d}` is not 1 or -1"))),
                },
                fast: w.num("fast speed")?,
                slow: w.num("slow speed")?,
                backoff: w.num("back-off")?,
                max: w.num("most steps")?,
                at: w.counter("position")?,
            },
            other => match compact_move(other) {
                Some((after, speed, steps, rest)) => Command::Move {
                    speed,
                    steps,
                    until: until(&mut w)?,
                    after,
                    rest,
                },
                None if other.starts_with(['S', 'Q']) && other.len() > 1 => {
                    return Err(LineError::Syntax(format!(
                        "`{other}` is not a speed and six counts"
                    )));
                }
                None => return Err(LineError::Syntax(format!("unknown command `{other}`"))),
            },
        })
    })()
    .map_err(bad)?;
    w.end().map_err(bad)?;
    Ok(Request { seq, cmd })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::machine::{Beam, Finger};
    use proptest::prelude::*;

    #[test]
    fn homing_and_stalls_read_back_as_written() {
        let home = Request {
            seq: 12,
            cmd: Command::Home {
                motor: 2,
                dir: -1,
                fast: 300,
                slow: 50,
                backoff: 40,
                max: 4000,
                at: -1375,
            },
        };
        assert!(
            home.line()
                .starts_with("12 HOME 2 -1 300 50 40 4000 -1375*")
        );
        assert_eq!(parse_request(home.line().as_bytes()), Ok(home));
        let bad = frame("13 HOME 2 0 300 50 40 4000 0");
        assert!(parse_request(bad.as_bytes()).is_err(), "direction 0");
        let pos = Steps::from_slice(&[1, -1375, 3, 0, 0, 5]);
        for reply in [
            Reply::Homed { motor: 2, pos },
            Reply::Ended {
                why: Why::Stall,
                sensors: 0,
                made: Some(pos),
                note: String::new(),
                at: None,
            },
            Reply::Done {
                why: Why::Stall,
                sensors: 0,
                made: pos,
                note: "stalled: position unknown".into(),
            },
            Reply::Err {
                code: ErrCode::Unhomed,
                text: "position unknown: home first".into(),
            },
        ] {
            let r = Response { seq: 9, reply };
            assert_eq!(
                parse_reply(r.line().as_bytes()),
                Ok(r.clone()),
                "{}",
                r.line()
            );
        }
        let compact = Response {
            seq: 9,
            reply: Reply::Ended {
                why: Why::Stall,
                sensors: 0,
                made: Some(pos),
                note: String::new(),
                at: None,
            },
        };
        assert!(compact.line().starts_with("9 T0"), "{}", compact.line());
        // A board without switches says nothing of them: its HELLO is as before.
        let hello = |endstops, homed| Response {
            seq: 1,
            reply: Reply::Hello {
                version: V2,
                boot: 7,
                caps: Caps {
                    endstops,
                    homed,
                    ..Caps::default()
                },
                pos: Steps::ZERO,
            },
        };
        assert!(!hello(0, 0).line().contains("endstops"));
        let h = hello(0x3F, 0x05);
        assert!(
            h.line().contains(" endstops=3F homed=5 pos="),
            "{}",
            h.line()
        );
        assert_eq!(parse_reply(h.line().as_bytes()), Ok(h));
    }

    #[test]
    fn crc_is_ccitt_false() {
        assert_eq!(crc16(b"123456789"), 0x29B1);
    }

    #[test]
    fn frame_and_unframe() {
        let l = frame("7 SENSE");
        assert!(l.ends_with('\n'));
        assert_eq!(unframe(l.as_bytes()), Ok("7 SENSE"));
        assert_eq!(unframe(b"7 SENSE"), Err(LineError::NoChecksum));
        assert_eq!(unframe(b"7 SENSE*12"), Err(LineError::NoChecksum));
        assert!(matches!(
            unframe(b"7 SENSE*0000"),
            Err(LineError::BadChecksum { .. })
        ));
        assert_eq!(unframe(b"\xff*0000"), Err(LineError::NotText));
        assert_eq!(unframe(&[b'a'; MAX_LINE + 1]), Err(LineError::TooLong));
    }

    #[test]
    fn every_single_byte_change_is_caught() {
        let line = Response {
            seq: 42,
            reply: Reply::Done {
                why: Why::Cond,
                sensors: 5,
                made: Steps::from_slice(&[0, -13, 26, 31, -31, 0]),
                note: String::new(),
            },
        }
        .line();
        let body_len = line.len() - 6; // keep the checksum field: case changes there are equal
        for i in 0..body_len {
            for flip in [0x01u8, 0x02, 0x10, 0x20] {
                let mut b = line.clone().into_bytes();
                b[i] ^= flip;
                assert!(parse_reply(&b).is_err(), "undetected change at {i}: {b:?}");
            }
        }
    }

    fn conds() -> impl Strategy<Value = Cond> {
        let leaf = prop_oneof![
            Just(Cond::Blocked(Beam::Upper)),
            Just(Cond::Blocked(Beam::Lower)),
            Just(Cond::Touch(Finger::Left)),
            Just(Cond::Touch(Finger::Right)),
        ];
        leaf.prop_recursive(4, 24, 2, |inner| {
            prop_oneof![
                inner.clone().prop_map(|c| Cond::Not(Box::new(c))),
                (inner.clone(), inner.clone())
                    .prop_map(|(a, b)| Cond::And(Box::new(a), Box::new(b))),
                (inner.clone(), inner).prop_map(|(a, b)| Cond::Or(Box::new(a), Box::new(b))),
            ]
        })
    }

    proptest! {
        #[test]
        fn the_table_agrees_with_the_condition(c in conds()) {
            let t = cond_table(&c);
            for s in 0..16u8 {
                prop_assert_eq!(table_holds(t, s), c.holds(&sensors_from_bits(s)));
            }
        }

        #[test]
        fn reply_parser_takes_any_bytes(b in proptest::collection::vec(any::<u8>(), 0..300)) {
            let _ = parse_reply(&b);
            let _ = parse_request(&b);
        }

        #[test]
        fn reply_parser_takes_any_framed_text(s in "[ -~]{0,120}") {
            let _ = parse_reply(frame(&s).as_bytes());
            let _ = parse_request(frame(&s).as_bytes());
        }
    }

    #[test]
    fn sensor_bits_round_trip() {
        for b in 0..16 {
            assert_eq!(sensor_bits(&sensors_from_bits(b)), b);
        }
    }

    #[test]
    fn known_tables() {
        let touch_both = Cond::And(
            Box::new(Cond::Touch(Finger::Left)),
            Box::new(Cond::Touch(Finger::Right)),
        );
        // Holds exactly when bits 2 and 3 are both set: s = 12..15.
        assert_eq!(cond_table(&touch_both), 0xF000);
        let clear = Cond::Not(Box::new(Cond::Blocked(Beam::Upper)));
        assert_eq!(cond_table(&clear), 0x5555);
    }

    #[test]
    fn every_reply_round_trips() {
        let replies = vec![
            Reply::Hello {
                version: V1,
                boot: 0x3F2A_91C0,
                caps: Caps {
                    held: true,
                    ..Caps::default()
                },
                pos: Steps::from_slice(&[1, -2, 3, -4, 5, -2000]),
            },
            Reply::Busy {
                done: 120,
                total: 1406,
            },
            Reply::Done {
                why: Why::End,
                sensors: 0,
                made: Steps::from_slice(&[0, -100, -829, -1406, 1406, 0]),
                note: String::new(),
            },
            Reply::Done {
                why: Why::Hit,
                sensors: 15,
                made: Steps::from_slice(&[0, 0, 0, 0, 0, -7]),
                note: "the hand would run into `box a`".into(),
            },
            Reply::Sense { sensors: 0xA },
            Reply::Range { count: Some(117) },
            Reply::Range { count: None },
            Reply::Stopped {
                pos: Steps::from_slice(&[0, 1, 2, 3, 4, 5]),
            },
            Reply::Held {
                name: Some("can b".into()),
            },
            Reply::Held { name: None },
            Reply::Err {
                code: ErrCode::Seq,
                text: "expected 8".into(),
            },
            Reply::Err {
                code: ErrCode::Other("wobble".into()),
                text: String::new(),
            },
            Reply::Boot {
                boot: 7,
                version: V1,
            },
            Reply::Ended {
                why: Why::End,
                sensors: 0,
                made: None,
                note: String::new(),
                at: None,
            },
            Reply::Ended {
                why: Why::Cond,
                sensors: 1,
                made: Some(Steps::from_slice(&[0, -9, 18, 21, -21, 0])),
                note: String::new(),
                at: None,
            },
            Reply::Ended {
                why: Why::Stop,
                sensors: 0xF,
                made: Some(Steps::from_slice(&[-32767, 32767, 0, 1, -1, 1 << 40])),
                note: String::new(),
                at: None,
            },
            Reply::Ended {
                why: Why::Hit,
                sensors: 0,
                made: Some(Steps::from_slice(&[0, 0, 0, 0, 0, -7])),
                note: "the hand would run into `box a`".into(),
                at: None,
            },
            Reply::Ended {
                why: Why::Cond,
                sensors: 1,
                made: Some(Steps::from_slice(&[0, -2, 1, 1, -1, 0])),
                note: String::new(),
                at: Some(3),
            },
            Reply::Ended {
                why: Why::Hit,
                sensors: 0,
                made: Some(Steps::from_slice(&[0, 0, 0, 0, 0, -7])),
                note: "the hand would run into `box a`".into(),
                at: Some(40),
            },
            Reply::Hello {
                version: V3,
                boot: 1,
                caps: Caps {
                    window: 4,
                    frame: 4,
                    ..Caps::default()
                },
                pos: Steps::ZERO,
            },
            Reply::Skipped,
        ];
        for (i, reply) in replies.into_iter().enumerate() {
            let r = Response {
                seq: i as Seq,
                reply,
            };
            assert_eq!(
                parse_reply(r.line().as_bytes()),
                Ok(r.clone()),
                "{}",
                r.line()
            );
            assert_eq!(r.line_len(&mut String::new()), r.line().len());
        }
    }

    #[test]
    fn every_request_round_trips() {
        let cmds = vec![
            Command::Hello { version: 1 },
            Command::Step {
                speed: 10,
                steps: Steps::from_slice(&[0, -13, 26, 31, -31, 0]),
                until: None,
            },
            Command::Step {
                speed: 3,
                steps: Steps::from_slice(&[1, 2, 3, 4, 5, 6]),
                until: Some(0xAAAA),
            },
            Command::Grip {
                speed: 10,
                steps: -2000,
                until: Some(0xF000),
            },
            Command::Sense,
            Command::Range,
            Command::Stop,
            Command::Held,
            Command::Move {
                speed: 10,
                steps: Steps::from_slice(&[0, -13, 26, 31, -31, 0]),
                until: None,
                after: false,
                rest: vec![],
            },
            Command::Move {
                speed: 20,
                steps: Steps::from_slice(&[-32767, 32767, 0, 1, -1, 16]),
                until: Some(0xAAAA),
                after: true,
                rest: vec![],
            },
            Command::Move {
                speed: 20,
                steps: Steps::from_slice(&[0, -3, 1, 2, -2, 0]),
                until: None,
                after: true,
                rest: vec![
                    Steps::from_slice(&[0, -3, 2, 2, -2, 0]),
                    Steps::from_slice(&[0, -100, 1, 2, -2, 0]),
                ],
            },
        ];
        for (i, cmd) in cmds.into_iter().enumerate() {
            let r = Request {
                seq: i as Seq + 1,
                cmd,
            };
            assert_eq!(
                parse_request(r.line().as_bytes()),
                Ok(r.clone()),
                "{}",
                r.line()
            );
            assert_eq!(r.line_len(&mut String::from("left over")), r.line().len());
        }
    }

    #[test]
    fn bad_requests_say_why() {
        let e = parse_request(b"5 STEP 10 1 2*0000\n").unwrap_err();
        assert_eq!((e.seq, e.code), (None, ErrCode::Crc));
        let e = parse_request(frame("5 STEP 10 1 2").as_bytes()).unwrap_err();
        assert_eq!((e.seq, e.code), (Some(5), ErrCode::Syntax));
        let e = parse_request(frame("5 DANCE").as_bytes()).unwrap_err();
        assert!(e.text.contains("DANCE"), "{e:?}");
        let e = parse_request(frame("0 SENSE").as_bytes()).unwrap_err();
        assert_eq!(e.code, ErrCode::Syntax);
    }

    /// docs/protocol.md's session and condition examples are real.
    #[test]
    fn the_documented_session_parses() {
        let doc = include_str!("../../docs/protocol.md");
        // Version 2's session, version 3's, then version 1's.
        let mut blocks = 0;
        for block in doc.split("```text\n").skip(1) {
            let block = block.split("```").next().unwrap();
            let mut n = 0;
            for line in block.lines() {
                let (dir, l) = line.split_at(2);
                // Each line is what our own encoder writes for what it says.
                let again = if dir == "> " {
                    parse_request(l.as_bytes()).ok().map(|r| r.line())
                } else {
                    parse_reply(l.as_bytes()).ok().map(|r| r.line())
                };
                // The one deliberately garbled command.
                if l.ends_with("*0000") {
                    assert_eq!(again, None, "{line}");
                } else {
                    assert_eq!(again, Some(format!("{l}\n")), "{line}");
                }
                n += 1;
            }
            assert!(n > 10, "{block}");
            blocks += 1;
        }
        assert_eq!(blocks, 3);
        let table = |c: &str| {
            let row = doc
                .lines()
                .find(|l| l.starts_with(&format!("| `{c}`")))
                .unwrap();
            let hex = row.rsplit('`').nth(1).unwrap();
            u16::from_str_radix(hex, 16).unwrap()
        };
        let (u, tl, tr) = (
            Cond::Blocked(Beam::Upper),
            Cond::Touch(Finger::Left),
            Cond::Touch(Finger::Right),
        );
        let not = |c: Cond| Cond::Not(Box::new(c));
        let or = |a: Cond, b: Cond| Cond::Or(Box::new(a), Box::new(b));
        let and = |a: Cond, b: Cond| Cond::And(Box::new(a), Box::new(b));
        assert_eq!(table("light"), cond_table(&u));
        assert_eq!(table("clear"), cond_table(&not(u.clone())));
        assert_eq!(
            table("light_lower"),
            cond_table(&Cond::Blocked(Beam::Lower))
        );
        assert_eq!(table("touch_left"), cond_table(&tl));
        assert_eq!(table("touch_right"), cond_table(&tr));
        assert_eq!(table("touch"), cond_table(&or(tl.clone(), tr.clone())));
        assert_eq!(
            table("touch_both"),
            cond_table(&and(tl.clone(), tr.clone()))
        );
        assert_eq!(
            table("light and not touch"),
            cond_table(&and(u, not(or(tl, tr))))
        );
    }

    #[test]
    fn free_text_survives_the_wire() {
        for name in ["can b", "Dose 50%", "Würfel ⚙", "a*b"] {
            let r = Response {
                seq: 3,
                reply: Reply::Held {
                    name: Some(name.into()),
                },
            };
            assert_eq!(parse_reply(r.line().as_bytes()), Ok(r));
        }
        let long = "x".repeat(500);
        let r = Response {
            seq: 3,
            reply: Reply::Err {
                code: ErrCode::Syntax,
                text: long,
            },
        };
        assert!(r.line().len() <= MAX_LINE);
        assert!(parse_reply(r.line().as_bytes()).is_ok());
        assert_eq!(unescape("50%"), "50%");
        assert_eq!(unescape("%zz%4"), "%zz%4");
    }

    #[test]
    fn absurd_counts_are_refused() {
        let big = format!("1 DONE end 0 {} 0 0 0 0 0", i64::MIN);
        assert!(parse_reply(frame(&big).as_bytes()).is_err());
        let big = format!("1 STEP 10 0 0 0 0 0 {}", MAX_COUNTER + 1);
        assert!(parse_request(frame(&big).as_bytes()).is_err());
        let ok = format!("1 STEP 10 0 0 0 0 0 {}", -MAX_COUNTER);
        assert!(parse_request(frame(&ok).as_bytes()).is_ok());
    }

    proptest! {
        #[test]
        fn compact_numbers_round_trip(v in -MAX_COUNTER..=MAX_COUNTER, u in any::<u32>()) {
            let mut s = String::new();
            push_count(&mut s, v);
            push_num(&mut s, u as u64);
            let mut at = 0;
            prop_assert_eq!(read_count(s.as_bytes(), &mut at), Some(v));
            prop_assert_eq!(read_num(s.as_bytes(), &mut at), Some(u as u64));
            prop_assert_eq!(at, s.len());
        }
    }

    /// The sizes docs/protocol.md and docs/performance.md give: Figure 7's
    /// first increment in each version, and its reply.
    #[test]
    fn the_compact_form_is_smaller() {
        let steps = Steps::from_slice(&[0, -13, 26, 31, -31, 0]);
        let v1 = Request {
            seq: 4713,
            cmd: Command::Step {
                speed: 10,
                steps,
                until: None,
            },
        };
        let v2 = Request {
            seq: 4713,
            cmd: Command::Move {
                speed: 10,
                steps,
                until: None,
                after: true,
                rest: vec![],
            },
        };
        assert_eq!(v2.line(), frame("4713 Q:0IQDQNQM0"));
        assert_eq!((v1.line().len(), v2.line().len()), (36, 22));
        let done = |reply| Response { seq: 4713, reply }.line().len();
        let made = steps;
        let v1 = done(Reply::Done {
            why: Why::End,
            sensors: 0,
            made,
            note: String::new(),
        });
        let v2 = done(Reply::Ended {
            why: Why::End,
            sensors: 0,
            made: None,
            note: String::new(),
            at: None,
        });
        assert_eq!((v1, v2), (39, 13));
    }

    /// Version 3 packs increments of one speed and condition, at most a
    /// frame, the line within [`MAX_LINE`]; the sizes docs/protocol.md gives.
    #[test]
    fn several_increments_to_a_line() {
        use crate::machine::StepCommand;
        let c = |speed, m: &[i64], until: Option<Cond>| StepCommand {
            speed,
            steps: Steps::from_slice(m),
            until,
        };
        let inc = [0, -3, 1, 2, -2, 0];
        let cmds = vec![c(20, &inc, None); 9];
        assert_eq!(pack(&cmds, 4), 4);
        assert_eq!(pack(&cmds[..2], 4), 2);
        assert_eq!(pack(&cmds, 1), 1);
        assert_eq!(pack(&[], 4), 0);
        let mixed = vec![c(20, &inc, None), c(20, &inc, None), c(10, &inc, None)];
        assert_eq!(pack(&mixed, 4), 2);
        let light = Some(Cond::Blocked(Beam::Upper));
        let guarded = vec![c(20, &inc, None), c(20, &inc, light)];
        assert_eq!(pack(&guarded, 4), 1);
        // Counts of 32767 take four characters each: seven increments fit.
        let big = vec![c(20, &[32767; 6], None); 9];
        assert_eq!(pack(&big, 9), 7);
        let line = |k: usize| {
            Request {
                seq: 12345,
                cmd: Command::Move {
                    speed: 20,
                    steps: cmds[0].steps,
                    until: None,
                    after: true,
                    rest: vec![cmds[0].steps; k - 1],
                },
            }
            .line()
        };
        assert_eq!(line(1), frame("12345 QD052430"));
        assert_eq!(
            (line(1).len(), line(4).len()),
            (20, 38),
            "{} {}",
            line(1),
            line(4)
        );
        let stopped = Response {
            seq: 12345,
            reply: Reply::Ended {
                why: Why::Cond,
                sensors: 1,
                made: Some(Steps::from_slice(&[0, -2, 1, 1, -1, 0])),
                note: String::new(),
                at: Some(2),
            },
        };
        assert_eq!(stopped.line(), frame("12345 C12032210"));
        for k in 1..=4 {
            let r = Request {
                seq: 12345,
                cmd: Command::Move {
                    speed: 20,
                    steps: cmds[0].steps,
                    until: None,
                    after: true,
                    rest: vec![cmds[0].steps; k - 1],
                },
            };
            assert_eq!(
                move_line_len(12345, 20, vec![&cmds[0].steps; k], false),
                r.line().len()
            );
        }
    }

    /// From an idle board the first commands are smaller when the motors
    /// then start sooner (0.5 mm increments at speed 20: 1 … 5 ticks), and
    /// the line's first increments never end later than packed greedily;
    /// behind motions still on the board it packs greedily.
    #[test]
    fn an_idle_board_gets_a_short_first_command() {
        use crate::machine::StepCommand;
        let c = |t: i64| StepCommand {
            speed: 20,
            steps: Steps::from_slice(&[0, -t, t, t, -t, 0]),
            until: None,
        };
        let cmds: Vec<_> = [1, 2, 3, 4, 5, 3, 2, 4, 3, 3, 2, 5, 1, 3, 4, 2, 3, 3, 4, 2]
            .iter()
            .cycle()
            .take(60)
            .map(|&t| c(t))
            .collect();
        let greedy = packing(&cmds, 4, None);
        assert_eq!(greedy, [vec![4; 15]].concat());
        let idle = packing(&cmds, 4, Some((115_200, 100)));
        assert_eq!(idle.iter().sum::<usize>(), cmds.len());
        assert!(idle.iter().all(|&k| (1..=4).contains(&k)), "{idle:?}");
        assert!(idle[0] < 4, "{idle:?}");
        assert!(idle[2..idle.len() - 1].iter().all(|&k| k == 4), "{idle:?}");
        let ends = |p: &[usize]| first_ends(&cmds, p, LOOK, 115_200, 100);
        assert!(
            ends(&idle) < ends(&greedy),
            "{} vs {}",
            ends(&idle),
            ends(&greedy)
        );
        // Long increments: the next line always arrives in time, so the
        // first command is one increment and the rest are full.
        let slow: Vec<_> = (0..8).map(|_| c(200)).collect();
        assert_eq!(packing(&slow, 4, Some((115_200, 100))), [1, 4, 3]);
        assert_eq!(packing(&cmds[..1], 4, Some((115_200, 100))), [1]);
        assert_eq!(packing(&cmds, 1, Some((115_200, 100))), vec![1; 60]);
    }

    #[test]
    fn compact_numbers_have_one_spelling() {
        let mut at = 0;
        assert_eq!(read_num(b"P1", &mut at), None, "a leading zero digit");
        let mut at = 0;
        assert_eq!(read_num(b"QQQQQQQQQ1", &mut at), None, "ten digits");
        // 2^41 + 2 is -(2^40) - 1 after zigzag... beyond the limit.
        let mut s = String::new();
        push_num(&mut s, (1 << 41) + 1);
        let mut at = 0;
        assert_eq!(read_count(s.as_bytes(), &mut at), None);
        for bad in ["S:00000", "S:0000000", "S:x00000", "S", "Q:0000P00"] {
            let e = parse_request(frame(&format!("5 {bad}")).as_bytes()).unwrap_err();
            assert_eq!((e.seq, &e.code), (Some(5), &ErrCode::Syntax), "{bad}");
            assert!(
                e.text.contains("is not a speed and six counts") || bad == "S",
                "{e:?}"
            );
        }
        for bad in ["F", "F0x", "Fa", "C100000", "Xf000000"] {
            assert!(
                parse_reply(frame(&format!("5 {bad}")).as_bytes()).is_err(),
                "{bad}"
            );
        }
    }

    #[test]
    fn seq_wraps_past_zero() {
        assert_eq!(next_seq(1), 2);
        assert_eq!(next_seq(Seq::MAX), 1);
        assert_eq!(prev_seq(1), Seq::MAX);
        assert_eq!(prev_seq(2), 1);
    }

    fn any_steps() -> impl Strategy<Value = Steps> {
        proptest::collection::vec(
            prop_oneof![-20i64..20, -MAX_COUNTER..=MAX_COUNTER, Just(i64::MIN + 1)],
            8,
        )
        .prop_map(|v| Steps::from_slice(&v))
    }

    fn any_text() -> impl Strategy<Value = String> {
        prop_oneof![
            Just(String::new()),
            Just("-".to_string()),
            "[ -~%\\n\u{e9}]{0,140}"
        ]
    }

    fn any_why() -> impl Strategy<Value = Why> {
        prop_oneof![
            Just(Why::End),
            Just(Why::Cond),
            Just(Why::Stop),
            Just(Why::Hit),
            Just(Why::Stall)
        ]
    }

    fn any_command() -> impl Strategy<Value = Command> {
        let until = proptest::option::of(any::<u16>());
        prop_oneof![
            any::<u32>().prop_map(|version| Command::Hello { version }),
            (any::<u32>(), any_steps(), until.clone()).prop_map(|(speed, steps, until)| {
                Command::Step {
                    speed,
                    steps,
                    until,
                }
            }),
            (any::<u32>(), any::<i64>(), until.clone()).prop_map(|(speed, steps, until)| {
                Command::Grip {
                    speed,
                    steps,
                    until,
                }
            }),
            (
                any::<u32>(),
                any_steps(),
                until,
                any::<bool>(),
                proptest::collection::vec(any_steps(), 0..4)
            )
                .prop_map(|(speed, steps, until, after, rest)| Command::Move {
                    speed,
                    steps,
                    until,
                    after,
                    rest,
                }),
            Just(Command::Sense),
            Just(Command::Range),
            Just(Command::Stop),
            Just(Command::Held),
            (
                any::<u8>(),
                prop_oneof![Just(1i8), Just(-1i8)],
                any::<u32>(),
                any::<u32>(),
                any::<u64>(),
                any::<u64>(),
                any::<i64>()
            )
                .prop_map(|(motor, dir, fast, slow, backoff, max, at)| Command::Home {
                    motor,
                    dir,
                    fast,
                    slow,
                    backoff,
                    max,
                    at,
                }),
        ]
    }

    fn any_reply() -> impl Strategy<Value = Reply> {
        let v = prop_oneof![Just(V1), Just(V2), Just(V3)];
        prop_oneof![
            (v.clone(), any::<u32>(), any::<u32>(), any_steps()).prop_map(
                |(version, boot, window, pos)| Reply::Hello {
                    version,
                    boot,
                    caps: Caps {
                        window: window % 9,
                        frame: window / 9 % 9,
                        endstops: (boot % 64) as u8,
                        homed: (boot / 64 % 64) as u8,
                        ..Caps::default()
                    },
                    pos,
                }
            ),
            (any::<u64>(), any::<u64>()).prop_map(|(done, total)| Reply::Busy { done, total }),
            (any_why(), any::<u8>(), any_steps(), any_text()).prop_map(
                |(why, sensors, made, note)| Reply::Done {
                    why,
                    sensors,
                    made,
                    note,
                }
            ),
            any::<u8>().prop_map(|sensors| Reply::Sense { sensors }),
            proptest::option::of(any::<u32>()).prop_map(|count| Reply::Range { count }),
            any_steps().prop_map(|pos| Reply::Stopped { pos }),
            (any::<u8>(), any_steps()).prop_map(|(motor, pos)| Reply::Homed { motor, pos }),
            proptest::option::of(any_text()).prop_map(|name| Reply::Held { name }),
            (
                prop_oneof![
                    Just(ErrCode::Crc),
                    Just(ErrCode::Seq),
                    "[a-z]{0,12}".prop_map(ErrCode::Other)
                ],
                any_text()
            )
                .prop_map(|(code, text)| Reply::Err { code, text }),
            (any::<u32>(), v).prop_map(|(boot, version)| Reply::Boot { boot, version }),
            (
                any_why(),
                any::<u8>(),
                proptest::option::of(any_steps()),
                any_text(),
                proptest::option::of(any::<u32>()),
            )
                .prop_map(|(why, sensors, made, note, at)| Reply::Ended {
                    why,
                    sensors,
                    made,
                    note,
                    at,
                }),
            Just(Reply::Skipped),
        ]
    }

    proptest! {
        /// The clock counts a line's bytes without writing it: the count is
        /// the written line's length, for any command and reply.
        #[test]
        fn lengths_are_the_lines(
            seq in any::<u16>(),
            cmd in any_command(),
            reply in any_reply(),
        ) {
            let req = Request { seq, cmd };
            prop_assert_eq!(req.wire_len(), req.line().len(), "{:?}", req);
            let rep = Response { seq, reply };
            prop_assert_eq!(rep.wire_len(), rep.line().len(), "{:?}", rep);
        }
    }
}
