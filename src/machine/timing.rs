//! The arm's clock: how long the commands a run sends take on a real arm
//! (docs/profile.md, "Timing"). A small discrete-event model of the host,
//! the serial line and the board: a command's line is on the wire for its
//! bytes × 10 / baud; the board starts a motion when its line has arrived
//! and the motion before it has ended, and runs it for its ticks at
//! `speed × step_rate` steps a second; its reply is on the wire after that.
//! Version 1 sends one command and waits for its reply (a window of one);
//! version 2 keeps up to [`WINDOW`] motions on the board, so a line crosses
//! the wire while the motion before it runs. Version 3 sends a line's
//! increments several to a command ([`Clock::batch`] says which the host
//! packs together): the command's line arrives before its first increment
//! runs, the rest follow it on the board, and one reply comes when the last
//! ends. The host, the check and the
//! tests use this one model, so an estimate and a run's `t` cannot disagree.
//!
//! Line lengths are those of the protocol's own lines, counted without
//! writing them ([`Request::wire_len`], [`Response::wire_len`], tested equal
//! to the written lines' lengths): an estimate is exact in bytes, not an average.

use super::protocol::{
    Command, FRAME, Reply, Request, Response, Seq, V2, V3, WINDOW, WIRE_MOTORS, Why, dec_len,
    move_line_len, next_seq,
};
use super::{StepCommand, ticks};
use crate::kinematics::Steps;
use crate::profile::Timing;
use std::collections::VecDeque;

/// The sequence number the clock counts its lines from. A host numbers
/// its commands from a random start below 60 000 (`serial::first_seq`), so
/// most hosts' lines carry five digits: so do the clock's, on the simulator
/// and on a board alike (a board whose numbers are shorter gives lines a
/// byte shorter than the clock says).
pub const FIRST_SEQ: Seq = 10_000;

/// The link the clock models: what the profile assumes on the simulator, or
/// what a board said in its HELLO and the port's speed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// Bits per second (10 bits a byte).
    pub baud: u32,
    pub version: super::protocol::Version,
    /// Motions the board holds at once (1: none queued).
    pub window: usize,
    /// Version 3: the most increments one command carries (1: one).
    pub frame: usize,
    /// Motor steps per second at speed 1.
    pub step_rate: u32,
}

impl Link {
    /// The link a profile assumes.
    pub fn assumed(t: &Timing) -> Link {
        Link {
            baud: t.baud,
            // A profile's `timing.protocol` is checked to be 1, 2 or 3 when it loads.
            version: super::protocol::Version::from_number(t.protocol).unwrap_or(V2),
            window: if t.protocol >= V2.number() { WINDOW } else { 1 },
            frame: if t.protocol >= V3.number() { FRAME } else { 1 },
            step_rate: t.step_rate,
        }
    }

    /// Seconds a line of `bytes` is on the wire.
    pub fn line_s(&self, bytes: usize) -> f64 {
        bytes as f64 * 10.0 / self.baud.max(1) as f64
    }

    /// Seconds a motion of `ticks` motor steps takes at `speed`.
    pub fn motion_s(&self, ticks: u64, speed: u32) -> f64 {
        ticks as f64 / self.steps_per_s(speed)
    }

    /// Motor steps a second at `speed` ([`Link::motion_s`]'s divisor).
    fn steps_per_s(&self, speed: u32) -> f64 {
        speed.max(1) as f64 * self.step_rate.max(1) as f64
    }
}

/// `ticks(steps) as f64`, without the unsigned conversion: the largest
/// |count| as a float. Rounding to a float is monotone and symmetric, so the
/// largest of the rounded magnitudes is the rounded largest magnitude, bit
/// for bit (`tests::ticks_as_a_float_are_the_ticks`); a signed conversion is
/// one instruction where an unsigned one is six.
fn ticks_f64(steps: &Steps) -> f64 {
    steps.0.iter().fold(0.0, |top, &c| {
        let a = (c as f64).abs();
        if a > top { a } else { top }
    })
}

/// The later of two times, as `a.max(b)` gives it: the clock's times are
/// never NaN (sums of lines' and motions' seconds, which are finite and not
/// negative, a dwell's `max(0.0)` and the profile's delays, checked finite
/// when it loads), and without NaN this is `max` in one instruction where
/// `max`'s NaN handling costs five.
fn later(a: f64, b: f64) -> f64 {
    if b > a { b } else { a }
}

/// Whether every compact count of `steps` is one base-32 character (its
/// zigzag below 32: the count within -16..=15): [`counts_len`] is then
/// [`WIRE_MOTORS`]. A line's increments at fine steps mostly are.
fn counts_small(steps: &Steps) -> bool {
    // Each count plus 16 below 32 (a count near the top wraps to one far
    // above), so their bits together too.
    let any = steps
        .first(WIRE_MOTORS)
        .iter()
        .fold(0u64, |a, &c| a | c.wrapping_add(16) as u64);
    any < 32
}

/// Whether every one of the counts (all [`crate::kinematics::MAX_MOTORS`]) is within
/// -16..=15, so that each compact count is one base-32 character
/// ([`counts_small`], and the motors off the wire too), and if so the
/// ticks as a float, [`ticks_f64`]'s to the bit (such a count converts
/// exactly through an `i32`). Done in pairs of counts so the compiler
/// makes both in two-lane SSE2 (`tests::small_ticks_are_the_ticks`): a
/// line's increments at fine steps mostly are small.
#[inline]
fn small_ticks(steps: &Steps) -> Option<f64> {
    let (mut any, mut top) = ([0u64; 2], [0.0f64; 2]);
    for pair in steps.0.chunks_exact(2) {
        for k in 0..2 {
            any[k] |= pair[k].wrapping_add(16) as u64;
            // Only read where the count is small (it then fits).
            let a = (pair[k] as i32 as f64).abs();
            top[k] = if a > top[k] { a } else { top[k] };
        }
    }
    ((any[0] | any[1]) < 32).then(|| later(top[0], top[1]))
}

/// A compact command's request seconds and its ticks as a float where its
/// counts are not all small ([`small_ticks`]), out of the stretch's loop.
#[cold]
#[inline(never)]
fn large_counts(link: &Link, shape: &Shape, steps: &Steps) -> (f64, f64) {
    let request_s = if counts_small(steps) {
        shape.small_s
    } else {
        link.line_s(shape.base + counts_len(steps))
    };
    (request_s, ticks_f64(steps))
}

/// The replies still to come, oldest first: a ring whose size is a power
/// of two, grown when full (one push and one pop a command; `VecDeque`'s
/// index arithmetic cost about twice this).
#[derive(Debug, Clone, Default)]
struct Replies {
    at: Vec<f64>,
    head: usize,
    len: usize,
}

impl Replies {
    fn len(&self) -> usize {
        self.len
    }

    fn is_empty(&self) -> bool {
        self.len == 0
    }

    fn clear(&mut self) {
        self.len = 0;
    }

    #[inline]
    fn push_back(&mut self, t: f64) {
        if self.len == self.at.len() {
            self.grow();
        }
        let i = (self.head + self.len) & (self.at.len() - 1);
        self.at[i] = t;
        self.len += 1;
    }

    /// Twice the room (eight at first), the oldest first.
    #[cold]
    fn grow(&mut self) {
        let mut at: Vec<f64> = self.iter().collect();
        at.resize((2 * self.len).max(8), 0.0);
        (self.at, self.head) = (at, 0);
    }

    #[inline]
    fn pop_front(&mut self) -> Option<f64> {
        if self.len == 0 {
            return None;
        }
        let t = self.at[self.head];
        self.head = (self.head + 1) & (self.at.len() - 1);
        self.len -= 1;
        Some(t)
    }

    /// Room for `n` replies without growing, the oldest first.
    fn reserve(&mut self, n: usize) {
        if self.at.len() < n {
            let mut at: Vec<f64> = self.iter().collect();
            at.resize(n.next_power_of_two().max(8), 0.0);
            (self.at, self.head) = (at, 0);
        }
    }

    fn iter(&self) -> impl Iterator<Item = f64> + '_ {
        (0..self.len).map(|i| self.at[(self.head + i) & (self.at.len() - 1)])
    }
}

/// What a compact command's times depend on besides its counts (version 2
/// on, its condition not fired), kept from the last command: a line's
/// commands share their speed, their condition's presence and their
/// sequence numbers' count of digits, so its lines' seconds are computed
/// once, not per command. Each value is the one [`Link::line_s`] and
/// [`Link::steps_per_s`] give, so a time made with it is the same to the bit.
#[derive(Debug, Clone, Copy)]
struct Shape {
    speed: u32,
    until: bool,
    /// The sequence numbers of as many digits: `lo..=hi`.
    lo: Seq,
    hi: Seq,
    /// The request's bytes without its counts.
    base: usize,
    /// Seconds of the request whose counts are one character each.
    small_s: f64,
    /// Seconds of the ended reply.
    reply_s: f64,
    /// The motion's divisor.
    per_s: f64,
}

/// The sequence numbers with as many decimal digits as `seq`.
fn same_digits(seq: Seq) -> (Seq, Seq) {
    let mut lo: u32 = 1;
    while lo * 10 <= seq as u32 {
        lo *= 10;
    }
    let hi = (lo * 10 - 1).min(Seq::MAX as u32);
    (if lo == 1 { 0 } else { lo as Seq }, hi as Seq)
}

/// Characters of a compact command's counts (`protocol::move_body_len`'s
/// for one increment): each count zigzagged, in base 32, its digits read
/// from a table by its bit length, not a division a motor (the clock
/// counts every increment's line; `tests::lengths_counted_fast_are_counted`).
fn counts_len(steps: &Steps) -> usize {
    /// Base-32 digits of a number of `b` bits (`b` from 1 to 64).
    const DIGITS: [u8; 65] = {
        let mut t = [0u8; 65];
        let mut b = 1;
        while b <= 64 {
            t[b] = ((b - 1) / 5 + 1) as u8;
            b += 1;
        }
        t
    };
    steps
        .first(WIRE_MOTORS)
        .iter()
        .map(|&c| {
            let z = ((c << 1) ^ (c >> 63)) as u64;
            DIGITS[(64 - (z | 1).leading_zeros()) as usize] as usize
        })
        .sum()
}

/// The modelled time of a run, in seconds from its start.
#[derive(Debug, Clone)]
pub struct Clock {
    link: Link,
    ranging_s: f64,
    no_echo_s: f64,
    /// When the host is free to write its next line.
    host: f64,
    /// When the board has ended its last motion or query.
    board: f64,
    /// When the replies of motions still on the board arrive, oldest first.
    on_board: Replies,
    seq: Seq,
    /// Version 3: the commands the host will pack the next motions into,
    /// as (increments, the line's bytes less its sequence number's).
    plan: VecDeque<(usize, usize)>,
    /// Increments of the current command still to come, and when its line arrived.
    left: usize,
    arrived: f64,
    /// Increments of the current command.
    frame_k: usize,
    /// An ended motion's reply (version 2 on) less its sequence number's digits.
    ended_len: usize,
    /// The last compact command's shape (none after a change of link).
    shape: Option<Shape>,
}

impl Clock {
    pub fn new(link: Link, timing: &Timing) -> Clock {
        Clock {
            link,
            ranging_s: timing.ranging_ms / 1000.0,
            no_echo_s: timing.no_echo_ms / 1000.0,
            host: 0.0,
            board: 0.0,
            on_board: Replies::default(),
            seq: FIRST_SEQ - 1,
            plan: VecDeque::new(),
            left: 0,
            arrived: 0.0,
            frame_k: 0,
            ended_len: Response {
                seq: 0,
                reply: Reply::Ended {
                    why: Why::End,
                    sensors: 0,
                    made: None,
                    note: String::new(),
                    at: None,
                },
            }
            .wire_len()
                - 1,
            shape: None,
        }
    }

    /// The host is about to send `cmds` together (a line's increments):
    /// version 3 packs them into commands of several increments as
    /// [`super::protocol::packing`] does, and the next motions are charged so.
    /// A motion outside a batch is a command of its own.
    pub fn batch(&mut self, cmds: &[super::StepCommand]) {
        if self.link.version < V3 || self.link.frame <= 1 {
            return;
        }
        // From an idle board the first commands may be smaller.
        let idle = self
            .on_board
            .is_empty()
            .then_some((self.link.baud, self.link.step_rate));
        let mut at = 0;
        for k in super::protocol::packing(cmds, self.link.frame, idle) {
            let c = &cmds[at];
            // The sequence number's digits are added when it is sent.
            let bytes = move_line_len(
                0,
                c.speed,
                cmds[at..at + k].iter().map(|c| &c.steps),
                c.until.is_some(),
            ) - 1;
            self.plan.push_back((k, bytes));
            at += k;
        }
    }

    /// The clock a profile's own timing gives (the simulator's).
    pub fn assumed(timing: &Timing) -> Clock {
        Clock::new(Link::assumed(timing), timing)
    }

    pub fn link(&self) -> Link {
        self.link
    }

    /// Use another link from now on (a board's, once its HELLO is known).
    pub fn set_link(&mut self, link: Link) {
        self.link = link;
        self.shape = None;
    }

    /// The host's time: when what has been sent so far lets it go on.
    pub fn now(&self) -> f64 {
        self.host
    }

    /// Whether motions sent are still unanswered (a board's host would
    /// wait for them before it looks at the arm).
    pub fn busy(&self) -> bool {
        !self.on_board.is_empty()
    }

    /// When everything sent so far has ended and been answered.
    pub fn end(&self) -> f64 {
        self.on_board
            .iter()
            .fold(self.host.max(self.board), |a, b| a.max(b))
    }

    fn next_seq(&mut self) -> Seq {
        self.seq = next_seq(self.seq);
        self.seq
    }

    /// One step command, `made` of its steps made (all of them unless its
    /// condition fired or it failed). The host goes on at once unless the
    /// board's window is full; [`Clock::settle`] waits for the replies.
    /// Returns when the motion ends on the board (the trace's `t`).
    pub fn motion(&mut self, cmd: &StepCommand, made: &Steps, fired: bool) -> f64 {
        if self.link.version >= V3 && (self.left > 0 || !self.plan.is_empty()) {
            return self.framed(cmd, made, fired);
        }
        if self.on_board.len() >= self.link.window.max(1) {
            let oldest = self.on_board.pop_front().unwrap_or(self.host);
            self.host = later(self.host, oldest);
        }
        let seq = self.next_seq();
        let (request_s, reply_s, per_s) = if self.link.version >= V2 && !fired {
            self.compact(seq, cmd)
        } else {
            let (request, reply) = self.count(seq, cmd, made, fired);
            (
                self.link.line_s(request),
                self.link.line_s(reply),
                self.link.steps_per_s(cmd.speed),
            )
        };
        let arrived = self.host + request_s;
        self.host = arrived;
        let start = later(arrived, self.board);
        // `Link::motion_s(ticks(made), cmd.speed)`, to the bit.
        self.board = start + ticks_f64(made) / per_s;
        self.on_board.push_back(self.board + reply_s);
        self.board
    }

    /// `cmds`, one after another, each made whole without its condition
    /// firing: [`Clock::motion`] of each with its own steps made, to the bit
    /// (`tests::the_clock_is_the_reference_clock`), charged in one call: the
    /// times and the window held in locals, the line's [`Shape`] checked
    /// once a run of commands whose sequence numbers keep their digits (each
    /// command's speed and condition still compared with it). Version 1 and
    /// version 3's packed commands are charged one by one.
    pub fn made(&mut self, cmds: &[StepCommand]) {
        if self.link.version < V2
            || (self.link.version >= V3 && (self.left > 0 || !self.plan.is_empty()))
        {
            for c in cmds {
                self.motion(c, &c.steps, false);
            }
            return;
        }
        let mut rest = cmds;
        while let Some(first) = rest.first() {
            let seq = next_seq(self.seq);
            let until = first.until.is_some();
            let shape = match self.shape {
                Some(s)
                    if s.speed == first.speed
                        && s.until == until
                        && seq.wrapping_sub(s.lo) <= s.hi - s.lo =>
                {
                    s
                }
                Some(_) | None => self.new_shape(seq, first.speed, until),
            };
            // Up to `hi` the numbers are `seq`, `seq + 1`, … without a wrap.
            let room = (shape.hi - seq) as usize + 1;
            let n = self.run_of(&rest[..room.min(rest.len())], &shape);
            self.seq = seq + (n - 1) as Seq;
            rest = &rest[n..];
        }
    }

    /// [`Clock::made`] of commands whose sequence numbers have `shape`'s
    /// digits, as far as their speed and condition are `shape`'s (the
    /// first's are): how many were charged (one or more). The same sums
    /// in the same order as [`Clock::motion`]'s compact path.
    #[inline]
    fn run_of(&mut self, cmds: &[StepCommand], shape: &Shape) -> usize {
        let link = self.link;
        let window = link.window.max(1);
        let r = &mut self.on_board;
        // The queue is never longer than it is now or than the window, so
        // no push below grows it.
        r.reserve(r.len.max(window));
        let (mut head, mut len) = (r.head, r.len);
        let at = &mut r.at[..];
        let mask = at.len() - 1;
        let (mut host, mut board) = (self.host, self.board);
        let mut n = 0;
        for c in cmds {
            if c.speed != shape.speed || c.until.is_some() != shape.until {
                break;
            }
            if len >= window {
                host = later(host, at[head]);
                head = (head + 1) & mask;
                len -= 1;
            }
            let (request_s, ticks) = match small_ticks(&c.steps) {
                Some(t) => (shape.small_s, t),
                None => large_counts(&link, shape, &c.steps),
            };
            host += request_s;
            board = later(host, board) + ticks / shape.per_s;
            at[(head + len) & mask] = board + shape.reply_s;
            len += 1;
            n += 1;
        }
        (r.head, r.len) = (head, len);
        (self.host, self.board) = (host, board);
        n
    }

    /// Seconds of a compact command's line and of its ended reply, and its
    /// motion's divisor: those of [`Clock::lines`]' lengths, from the
    /// line's [`Shape`] (`tests::compact_times_are_the_lines`).
    fn compact(&mut self, seq: Seq, cmd: &StepCommand) -> (f64, f64, f64) {
        let until = cmd.until.is_some();
        let shape = match self.shape {
            Some(s)
                if s.speed == cmd.speed
                    && s.until == until
                    && seq.wrapping_sub(s.lo) <= s.hi - s.lo =>
            {
                s
            }
            Some(_) | None => self.new_shape(seq, cmd.speed, until),
        };
        let request_s = if counts_small(&cmd.steps) {
            shape.small_s
        } else {
            self.link.line_s(shape.base + counts_len(&cmd.steps))
        };
        (request_s, shape.reply_s, shape.per_s)
    }

    /// Version 3: an increment of a command that carries several (the
    /// first sends the command's line; the last, or one whose condition
    /// fired, sends its reply).
    #[inline(never)]
    fn framed(&mut self, cmd: &StepCommand, made: &Steps, fired: bool) -> f64 {
        if self.left == 0 {
            let (k, bytes) = self.plan.pop_front().unwrap_or((1, 0));
            if self.on_board.len() >= self.link.window.max(1) {
                let oldest = self.on_board.pop_front().unwrap_or(self.host);
                self.host = self.host.max(oldest);
            }
            let seq = self.next_seq();
            let bytes = if bytes == 0 {
                self.lines(seq, cmd, made, fired).0
            } else {
                bytes + super::protocol::dec_len(seq as u64)
            };
            self.host += self.link.line_s(bytes);
            (self.arrived, self.left, self.frame_k) = (self.host, k, k);
        }
        self.left -= 1;
        let k = self.frame_k;
        let start = self.arrived.max(self.board);
        self.board = start + self.link.motion_s(ticks(made), cmd.speed);
        if self.left == 0 || fired {
            let reply = Reply::Ended {
                why: if fired { Why::Cond } else { Why::End },
                sensors: 0,
                made: Some(*made),
                note: String::new(),
                at: (k > 1).then_some((k - 1 - self.left) as u32),
            };
            let bytes = Response {
                seq: self.seq,
                reply,
            }
            .wire_len();
            self.on_board
                .push_back(self.board + self.link.line_s(bytes));
            if fired {
                // The rest of the line is never sent.
                self.left = 0;
                self.plan.clear();
            }
        }
        self.board
    }

    /// Wait until every motion sent has been answered.
    pub fn settle(&mut self) {
        self.host = self.end();
        self.on_board.clear();
        self.plan.clear();
        self.left = 0;
    }

    /// A sensor read (SENSE): the host waits for the arm to stand still.
    pub fn sense(&mut self) {
        let seq = self.next_seq();
        let req = Request {
            seq,
            cmd: Command::Sense,
        }
        .wire_len();
        let rep = Response {
            seq,
            reply: Reply::Sense { sensors: 0 },
        }
        .wire_len();
        self.query(req, 0.0, rep);
    }

    /// A ranging (RANGE), with or without an echo.
    pub fn range(&mut self, count: Option<u32>) {
        let seq = self.next_seq();
        let req = Request {
            seq,
            cmd: Command::Range,
        }
        .wire_len();
        let rep = Response {
            seq,
            reply: Reply::Range { count },
        }
        .wire_len();
        let work = if count.is_some() {
            self.ranging_s
        } else {
            self.no_echo_s
        };
        self.query(req, work, rep);
    }

    /// A `wait`: the host waits for the arm, then sleeps.
    pub fn dwell(&mut self, seconds: f64) {
        self.settle();
        self.host += seconds.max(0.0);
    }

    fn query(&mut self, request: usize, work: f64, reply: usize) {
        self.settle();
        let start = (self.host + self.link.line_s(request)).max(self.board);
        self.board = start + work;
        self.host = self.board + self.link.line_s(reply);
    }

    /// A compact command's [`Shape`], remembered.
    #[cold]
    fn new_shape(&mut self, seq: Seq, speed: u32, until: bool) -> Shape {
        let (lo, hi) = same_digits(seq);
        let base = move_line_len(seq, speed, std::iter::empty(), until);
        let s = Shape {
            speed,
            until,
            lo,
            hi,
            base,
            small_s: self.link.line_s(base + WIRE_MOTORS),
            reply_s: self.link.line_s(dec_len(seq as u64) + self.ended_len),
            per_s: self.link.steps_per_s(speed),
        };
        self.shape = Some(s);
        s
    }

    /// The bytes of a motion's command line and of its final reply, as the
    /// serial host and the board write them for this link's version: a
    /// compact command's line counted straight from its numbers (a few
    /// instructions a motor: cheaper than remembering lengths by the
    /// command, whose key held two whole `Steps`), and an ended reply's
    /// from its sequence number alone; anything else by [`Clock::count`]
    /// (`tests::lengths_counted_fast_are_counted`).
    fn lines(&self, seq: Seq, cmd: &StepCommand, made: &Steps, fired: bool) -> (usize, usize) {
        if self.link.version >= V2 && !fired {
            // The line without counts, then each count's characters.
            let request = move_line_len(seq, cmd.speed, std::iter::empty(), cmd.until.is_some())
                + counts_len(&cmd.steps);
            return (request, dec_len(seq as u64) + self.ended_len);
        }
        self.count(seq, cmd, made, fired)
    }

    /// The lengths of a command's request line and its reply's.
    #[inline(never)]
    fn count(&self, seq: Seq, cmd: &StepCommand, made: &Steps, fired: bool) -> (usize, usize) {
        // Only the condition's length counts (four hex digits), not its table.
        let until = cmd.until.as_ref().map(|_| 0);
        let s = &cmd.steps;
        let why = if fired { Why::Cond } else { Why::End };
        if self.link.version >= V2 {
            let request = Command::Move {
                speed: cmd.speed,
                steps: *s,
                until,
                after: !self.on_board.is_empty(),
                rest: Vec::new(),
            };
            let reply = Reply::Ended {
                why,
                sensors: 0,
                made: Some(*made),
                note: String::new(),
                at: None,
            };
            return (
                Request { seq, cmd: request }.wire_len(),
                Response { seq, reply }.wire_len(),
            );
        }
        let request = Command::v1_with(cmd, until);
        let reply = Reply::Done {
            why,
            sensors: 0,
            made: *made,
            note: String::new(),
        };
        (
            Request { seq, cmd: request }.wire_len(),
            Response { seq, reply }.wire_len(),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::MAX_MOTORS;
    use proptest::prelude::*;

    fn cmd(steps: Steps) -> StepCommand {
        StepCommand {
            speed: 10,
            steps,
            until: None,
        }
    }

    fn timing(protocol: u32) -> Timing {
        Timing {
            protocol,
            ..Timing::default()
        }
    }

    #[test]
    fn lengths_counted_fast_are_counted() {
        // A few shapes, asked again and again with every kind of sequence
        // number (one to five digits, across the wrap), on each version.
        let mut r = 0x2545_F491_4F6C_DD1Du64;
        let mut next = move |n: u64| {
            r ^= r << 13;
            r ^= r >> 7;
            r ^= r << 17;
            r % n
        };
        for version in 1..=3 {
            let t = timing(version);
            let mut c = Clock::assumed(&t);
            let shapes: Vec<Steps> = (0..12)
                .map(|_| {
                    let mut s = Steps::ZERO;
                    // Counts of every size, up to 2^59 and down to -2^59.
                    for m in 0..6 {
                        s[m] = (next(2001) as i64 - 1000) << next(50);
                    }
                    s
                })
                .collect();
            for _ in 0..20_000 {
                let steps = shapes[next(12) as usize];
                let made = if next(4) == 0 {
                    shapes[next(12) as usize]
                } else {
                    steps
                };
                let cmd = StepCommand {
                    speed: 1 + next(3) as u32,
                    steps,
                    until: (next(3) == 0)
                        .then(|| crate::machine::sensor_cond("touch_both").unwrap()),
                };
                let seq = 1 + next(Seq::MAX as u64) as Seq;
                let seq =
                    [seq, seq % 10, seq % 100, seq % 1000, seq % 10_000][next(5) as usize].max(1);
                let fired = next(2) == 0;
                if next(3) == 0 {
                    c.on_board.push_back(0.0);
                } else {
                    c.on_board.clear();
                }
                assert_eq!(
                    c.lines(seq, &cmd, &made, fired),
                    c.count(seq, &cmd, &made, fired)
                );
            }
        }
    }

    /// The clock as it was before it remembered a line's shape: every
    /// length counted from the protocol's own requests and replies
    /// ([`Clock::count`]), every time from [`Link::line_s`] and
    /// [`Link::motion_s`], the window a `VecDeque`. The clock must give its
    /// times to the bit.
    struct Reference {
        link: Link,
        timing: Timing,
        host: f64,
        board: f64,
        on_board: VecDeque<f64>,
        seq: Seq,
        plan: VecDeque<(usize, usize)>,
        left: usize,
        arrived: f64,
        frame_k: usize,
    }

    impl Reference {
        fn new(link: Link, timing: &Timing) -> Reference {
            Reference {
                link,
                timing: timing.clone(),
                host: 0.0,
                board: 0.0,
                on_board: VecDeque::new(),
                seq: FIRST_SEQ - 1,
                plan: VecDeque::new(),
                left: 0,
                arrived: 0.0,
                frame_k: 0,
            }
        }

        /// `Clock::count`'s lengths: a clock of this link and window state.
        fn count(&self, seq: Seq, cmd: &StepCommand, made: &Steps, fired: bool) -> (usize, usize) {
            let mut c = Clock::new(self.link, &self.timing);
            if !self.on_board.is_empty() {
                c.on_board.push_back(0.0);
            }
            c.count(seq, cmd, made, fired)
        }

        fn next_seq(&mut self) -> Seq {
            self.seq = next_seq(self.seq);
            self.seq
        }

        fn end(&self) -> f64 {
            self.on_board
                .iter()
                .fold(self.host.max(self.board), |a, &b| a.max(b))
        }

        fn batch(&mut self, cmds: &[StepCommand]) {
            if self.link.version < V3 || self.link.frame <= 1 {
                return;
            }
            let idle = self
                .on_board
                .is_empty()
                .then_some((self.link.baud, self.link.step_rate));
            let mut at = 0;
            for k in super::super::protocol::packing(cmds, self.link.frame, idle) {
                let c = &cmds[at];
                let bytes = move_line_len(
                    0,
                    c.speed,
                    cmds[at..at + k].iter().map(|c| &c.steps),
                    c.until.is_some(),
                ) - 1;
                self.plan.push_back((k, bytes));
                at += k;
            }
        }

        fn motion(&mut self, cmd: &StepCommand, made: &Steps, fired: bool) -> f64 {
            if self.link.version >= V3 && (self.left > 0 || !self.plan.is_empty()) {
                return self.framed(cmd, made, fired);
            }
            if self.on_board.len() >= self.link.window.max(1) {
                let oldest = self.on_board.pop_front().unwrap_or(self.host);
                self.host = self.host.max(oldest);
            }
            let seq = self.next_seq();
            let (request, reply) = self.count(seq, cmd, made, fired);
            let arrived = self.host + self.link.line_s(request);
            self.host = arrived;
            let start = arrived.max(self.board);
            self.board = start + self.link.motion_s(ticks(made), cmd.speed);
            self.on_board
                .push_back(self.board + self.link.line_s(reply));
            self.board
        }

        fn framed(&mut self, cmd: &StepCommand, made: &Steps, fired: bool) -> f64 {
            if self.left == 0 {
                let (k, bytes) = self.plan.pop_front().unwrap_or((1, 0));
                if self.on_board.len() >= self.link.window.max(1) {
                    let oldest = self.on_board.pop_front().unwrap_or(self.host);
                    self.host = self.host.max(oldest);
                }
                let seq = self.next_seq();
                let bytes = if bytes == 0 {
                    self.count(seq, cmd, made, fired).0
                } else {
                    bytes + dec_len(seq as u64)
                };
                self.host += self.link.line_s(bytes);
                (self.arrived, self.left, self.frame_k) = (self.host, k, k);
            }
            self.left -= 1;
            let k = self.frame_k;
            let start = self.arrived.max(self.board);
            self.board = start + self.link.motion_s(ticks(made), cmd.speed);
            if self.left == 0 || fired {
                let reply = Reply::Ended {
                    why: if fired { Why::Cond } else { Why::End },
                    sensors: 0,
                    made: Some(*made),
                    note: String::new(),
                    at: (k > 1).then_some((k - 1 - self.left) as u32),
                };
                let bytes = Response {
                    seq: self.seq,
                    reply,
                }
                .wire_len();
                self.on_board
                    .push_back(self.board + self.link.line_s(bytes));
                if fired {
                    self.left = 0;
                    self.plan.clear();
                }
            }
            self.board
        }

        fn settle(&mut self) {
            self.host = self.end();
            self.on_board.clear();
            self.plan.clear();
            self.left = 0;
        }

        fn query(&mut self, request: usize, work: f64, reply: usize) {
            self.settle();
            let start = (self.host + self.link.line_s(request)).max(self.board);
            self.board = start + work;
            self.host = self.board + self.link.line_s(reply);
        }

        fn sense(&mut self) {
            let seq = self.next_seq();
            let req = Request {
                seq,
                cmd: Command::Sense,
            }
            .wire_len();
            let rep = Response {
                seq,
                reply: Reply::Sense { sensors: 0 },
            }
            .wire_len();
            self.query(req, 0.0, rep);
        }

        fn range(&mut self, count: Option<u32>) {
            let seq = self.next_seq();
            let req = Request {
                seq,
                cmd: Command::Range,
            }
            .wire_len();
            let rep = Response {
                seq,
                reply: Reply::Range { count },
            }
            .wire_len();
            let work = if count.is_some() {
                self.timing.ranging_ms / 1000.0
            } else {
                self.timing.no_echo_ms / 1000.0
            };
            self.query(req, work, rep);
        }

        fn dwell(&mut self, seconds: f64) {
            self.settle();
            self.host += seconds.max(0.0);
        }
    }

    /// What a run asks its clock, drawn at random.
    #[derive(Debug, Clone)]
    enum Ask {
        /// A line's commands, sent together; a condition firing at one of them.
        Line(Vec<StepCommand>, Option<(usize, Steps)>),
        /// A stretch of commands made whole, charged at once
        /// ([`Clock::made`]), after the host said it sends them together
        /// (version 3 packs them) or not.
        Made(Vec<StepCommand>, bool),
        /// A command alone, made whole or not, fired or not.
        Motion(StepCommand, Steps, bool),
        Settle,
        Sense,
        Range(Option<u32>),
        Dwell(f64),
        /// Another link: a version, a window, a frame, a speed of the line.
        Link(u32, usize, usize, u32),
    }

    fn counts() -> impl Strategy<Value = Steps> {
        let count = prop_oneof![
            6 => -17i64..=16,
            2 => -2000i64..=2000,
            1 => (any::<i64>(), 0u32..64).prop_map(|(c, k)| c >> k),
            1 => Just(i64::MIN),
        ];
        proptest::collection::vec(count, MAX_MOTORS).prop_map(|v| Steps::from_slice(&v))
    }

    /// Counts mostly all within -16..=15 (a fine line's increments), now
    /// and then one just outside.
    fn small_counts() -> impl Strategy<Value = Steps> {
        proptest::collection::vec(-17i64..=16, MAX_MOTORS).prop_map(|v| Steps::from_slice(&v))
    }

    fn command_of(counts: impl Strategy<Value = Steps>) -> impl Strategy<Value = StepCommand> {
        (counts, 1u32..40, any::<bool>()).prop_map(|(steps, speed, until)| StepCommand {
            speed,
            steps,
            until: until.then(|| crate::machine::sensor_cond("touch_both").unwrap()),
        })
    }

    fn command() -> impl Strategy<Value = StepCommand> {
        command_of(counts())
    }

    /// A stretch's command: mostly of small counts, as a line's are.
    fn stretch_command() -> impl Strategy<Value = StepCommand> {
        command_of(prop_oneof![3 => small_counts(), 1 => counts()])
    }

    fn ask() -> impl Strategy<Value = Ask> {
        prop_oneof![
            6 => (
                // Lines of one shape, as a planner's are, or of any.
                (command(), 1usize..30, proptest::collection::vec(command(), 1..30), any::<bool>())
                    .prop_map(|(c, n, any, same)| if same { vec![c; n] } else { any }),
                proptest::option::of((0usize..30, counts())),
            )
                .prop_map(|(cmds, fire)| Ask::Line(cmds, fire)),
            4 => (
                // A line's stretch (one shape, its numbers crossing a digit
                // now and then), one of any commands, or a speed changing.
                prop_oneof![
                    (stretch_command(), 1usize..40).prop_map(|(c, n)| vec![c; n]),
                    proptest::collection::vec(stretch_command(), 0..30),
                    (stretch_command(), 1usize..20, 1u32..40).prop_map(|(c, n, speed)| {
                        let mut v = vec![c.clone(); n];
                        v.extend(std::iter::repeat_n(StepCommand { speed, ..c }, n));
                        v
                    }),
                ],
                any::<bool>(),
            )
                .prop_map(|(cmds, together)| Ask::Made(cmds, together)),
            3 => (command(), counts(), any::<bool>(), any::<bool>()).prop_map(
                |(c, other, whole, fired)| {
                    let made = if whole { c.steps } else { other };
                    Ask::Motion(c, made, fired)
                }
            ),
            1 => Just(Ask::Settle),
            1 => Just(Ask::Sense),
            1 => proptest::option::of(0u32..70_000).prop_map(Ask::Range),
            1 => (-1.0f64..3.0).prop_map(Ask::Dwell),
            1 => (1u32..=3, 0usize..7, 0usize..6, prop_oneof![Just(115_200u32), 1u32..1_000_000])
                .prop_map(|(v, w, f, b)| Ask::Link(v, w, f, b)),
        ]
    }

    /// A first sequence number: any, or a few before one gains a digit
    /// (or wraps), so that lines cross there.
    fn first_seq() -> impl Strategy<Value = Seq> {
        prop_oneof![
            any::<Seq>(),
            (0usize..5, 0u16..40).prop_map(|(k, back)| [10u16, 100, 1000, 10_000, Seq::MAX][k]
                .saturating_sub(back)
                .max(1)),
        ]
    }

    proptest! {
        /// The clock's times, every one of them, are the reference clock's
        /// to the bit, over random runs on every version (sequence numbers
        /// of every length: a run starts at a random one). A stretch charged
        /// at once ([`Clock::made`]) leaves the clock as the reference's
        /// commands one by one, and as a clock told each by
        /// [`Clock::motion`].
        #[test]
        fn the_clock_is_the_reference_clock(
            protocol in 1u32..=3,
            seq in first_seq(),
            asks in proptest::collection::vec(ask(), 1..40),
        ) {
            let t = Timing { protocol, step_rate: 2000, ..Timing::default() };
            let mut c = Clock::assumed(&t);
            let mut r = Reference::new(Link::assumed(&t), &t);
            // The clock told each command of a stretch by `motion`.
            let mut o = c.clone();
            (c.seq, r.seq) = (seq, seq);
            let same = |a: f64, b: f64| a.to_bits() == b.to_bits();
            for ask in asks {
                match ask {
                    Ask::Made(cmds, together) => {
                        o.clone_from(&c);
                        if together {
                            c.batch(&cmds);
                            r.batch(&cmds);
                            o.batch(&cmds);
                        }
                        c.made(&cmds);
                        for cmd in &cmds {
                            r.motion(cmd, &cmd.steps, false);
                            o.motion(cmd, &cmd.steps, false);
                        }
                        prop_assert!(same(c.now(), o.now()), "{} vs {}", c.now(), o.now());
                        prop_assert!(same(c.end(), o.end()), "{} vs {}", c.end(), o.end());
                        prop_assert_eq!(c.seq, o.seq);
                        prop_assert_eq!(c.seq, r.seq);
                        prop_assert_eq!(c.busy(), o.busy());
                    }
                    Ask::Line(cmds, fire) => {
                        c.batch(&cmds);
                        r.batch(&cmds);
                        for (i, cmd) in cmds.iter().enumerate() {
                            let (made, fired) = match fire {
                                Some((at, made)) if at == i => (made, true),
                                Some(_) | None => (cmd.steps, false),
                            };
                            let (a, b) = (c.motion(cmd, &made, fired), r.motion(cmd, &made, fired));
                            prop_assert!(same(a, b), "command {i}: {a} vs {b}");
                            if fired {
                                break;
                            }
                        }
                    }
                    Ask::Motion(cmd, made, fired) => {
                        let (a, b) = (c.motion(&cmd, &made, fired), r.motion(&cmd, &made, fired));
                        prop_assert!(same(a, b), "{a} vs {b}");
                    }
                    Ask::Settle => {
                        c.settle();
                        r.settle();
                    }
                    Ask::Sense => {
                        c.sense();
                        r.sense();
                    }
                    Ask::Range(n) => {
                        c.range(n);
                        r.range(n);
                    }
                    Ask::Dwell(s) => {
                        c.dwell(s);
                        r.dwell(s);
                    }
                    Ask::Link(version, window, frame, baud) => {
                        let link = Link {
                            baud,
                            version: crate::machine::protocol::Version::from_number(version)
                                .unwrap(),
                            window,
                            frame,
                            step_rate: 2000,
                        };
                        c.set_link(link);
                        r.link = link;
                    }
                }
                prop_assert!(same(c.now(), r.host), "{} vs {}", c.now(), r.host);
                prop_assert!(same(c.end(), r.end()), "{} vs {}", c.end(), r.end());
                prop_assert_eq!(c.busy(), !r.on_board.is_empty());
            }
        }

        /// A count's magnitude as a float is `ticks` converted, to the bit.
        #[test]
        fn ticks_as_a_float_are_the_ticks(s in counts()) {
            prop_assert_eq!(ticks_f64(&s).to_bits(), (ticks(&s) as f64).to_bits());
        }

        /// Counts all within -16..=15 have [`small_ticks`], which are
        /// [`ticks_f64`]'s to the bit; any others have none.
        #[test]
        fn small_ticks_are_the_ticks(s in prop_oneof![counts(), small_counts()]) {
            let small = s.iter().all(|&c| (-16..=15).contains(&c));
            prop_assert_eq!(small_ticks(&s).map(f64::to_bits), small.then(|| ticks_f64(&s).to_bits()));
            if small {
                prop_assert!(counts_small(&s));
            }
        }

        /// A command whose counts are one character each is one whose
        /// counts' length is one a motor, and only such a one.
        #[test]
        fn small_counts_are_one_character(s in counts()) {
            prop_assert_eq!(counts_small(&s), counts_len(&s) == WIRE_MOTORS);
        }

        /// A compact command's seconds from its line's shape are those of
        /// the lengths [`Clock::lines`] counts, to the bit, over commands of
        /// one shape and of many, with sequence numbers of every length.
        #[test]
        fn compact_times_are_the_lines(
            baud in 1u32..1_000_000,
            seq in first_seq(),
            cmds in proptest::collection::vec(command(), 1..60),
        ) {
            let t = Timing { protocol: 2, baud, ..Timing::default() };
            let mut c = Clock::assumed(&t);
            let mut seq = seq;
            for (i, cmd) in cmds.iter().enumerate() {
                // Runs of one command, then another.
                for _ in 0..(i % 4) {
                    seq = next_seq(seq);
                    let (request, reply) = c.lines(seq, cmd, &cmd.steps, false);
                    let (a, b, per) = c.compact(seq, cmd);
                    prop_assert_eq!(a.to_bits(), c.link.line_s(request).to_bits());
                    prop_assert_eq!(b.to_bits(), c.link.line_s(reply).to_bits());
                    prop_assert_eq!(
                        (1.0 / per).to_bits(),
                        (1.0 / c.link.steps_per_s(cmd.speed)).to_bits()
                    );
                    prop_assert_eq!(
                        (ticks_f64(&cmd.steps) / per).to_bits(),
                        c.link.motion_s(ticks(&cmd.steps), cmd.speed).to_bits()
                    );
                }
            }
        }
    }

    #[test]
    fn sequence_numbers_of_as_many_digits() {
        for seq in 0..=Seq::MAX {
            let (lo, hi) = same_digits(seq);
            assert!(lo <= seq && seq <= hi, "{seq}: {lo}..={hi}");
            assert_eq!(dec_len(lo as u64), dec_len(seq as u64));
            assert_eq!(dec_len(hi as u64), dec_len(seq as u64));
            assert!(lo == 0 || dec_len(lo as u64 - 1) < dec_len(seq as u64));
            assert!(hi == Seq::MAX || dec_len(hi as u64 + 1) > dec_len(seq as u64));
        }
    }

    #[test]
    fn a_motion_takes_its_ticks_over_the_rate_plus_its_lines() {
        let t = timing(1);
        let mut c = Clock::assumed(&t);
        let s = Steps::from_slice(&[1000, -500, 0, 0, 0, 0]);
        c.motion(&cmd(s), &s, false);
        c.settle();
        let link = Link::assumed(&t);
        let req = Request {
            seq: FIRST_SEQ,
            cmd: Command::Step {
                speed: 10,
                steps: s,
                until: None,
            },
        }
        .line()
        .len();
        let rep = Response {
            seq: FIRST_SEQ,
            reply: Reply::Done {
                why: Why::End,
                sensors: 0,
                made: s,
                note: String::new(),
            },
        }
        .line()
        .len();
        let want = 1.0 + (req + rep) as f64 * 10.0 / 115_200.0;
        assert!((c.now() - want).abs() < 1e-12, "{} vs {want}", c.now());
        assert!(
            link.line_s(req) > 0.001,
            "a STEP line is a millisecond or more"
        );
    }

    #[test]
    fn version_2_hides_the_lines_behind_the_motions() {
        let s = Steps::from_slice(&[100, 0, 0, 0, 0, 0]);
        let run = |protocol| {
            let mut c = Clock::assumed(&timing(protocol));
            for _ in 0..50 {
                c.motion(&cmd(s), &s, false);
            }
            c.settle();
            c.now()
        };
        let (v1, v2) = (run(1), run(2));
        // 50 motions of 0.1 s each: version 2 pays one line each way in
        // all, version 1 two lines per motion.
        assert!(v2 < v1, "{v2} vs {v1}");
        assert!(v2 - 5.0 < 0.004, "{v2}");
        assert!(v1 - 5.0 > 50.0 * 0.003, "{v1}");
    }

    /// Version 3: four increments to a line; the line paced at 0.5 mm
    /// increments in version 2 is paced by the motors in version 3, and
    /// the bytes counted are the packed commands' own.
    #[test]
    fn version_3_packs_increments() {
        let s = Steps::from_slice(&[0, -3, 1, 2, -2, 0]);
        let cmds: Vec<StepCommand> = (0..100)
            .map(|_| StepCommand {
                speed: 20,
                steps: s,
                until: None,
            })
            .collect();
        let run = |protocol| {
            let mut c = Clock::assumed(&timing(protocol));
            c.batch(&cmds);
            for cmd in &cmds {
                c.motion(cmd, &s, false);
            }
            c.settle();
            c.now()
        };
        let motors = 100.0 * 3.0 / 2000.0;
        let (v2, v3) = (run(2), run(3));
        // 20 bytes a `Q` (1.74 ms) against 1.5 ms of motion: the line sets the pace.
        assert!(v2 / motors > 1.1, "{v2}");
        // 38 bytes for four: the first line and the last reply (14) are all
        // that shows; from an idle board the first line is shorter (a
        // single increment's is 20 bytes), and no later one comes late.
        let byte = 10.0 / 115_200.0;
        let (first, last) = (38.0 * byte, 14.0 * byte);
        assert!(v3 < motors + first + last - 1e-9, "{v3}");
        assert!(v3 > motors + 20.0 * byte + last - 1e-9, "{v3}");
        // Behind a motion still on the board it packs four to a line: a
        // condition that fires in a command's third increment: its reply
        // names it, and nothing more is charged.
        let mut c = Clock::assumed(&timing(3));
        c.motion(&cmds[0], &s, false);
        c.batch(&cmds[..4]);
        c.motion(&cmds[0], &s, false);
        c.motion(&cmds[1], &s, false);
        let t = c.motion(&cmds[2], &Steps::from_slice(&[0, -1, 0, 1, -1, 0]), true);
        c.settle();
        let reply = Response {
            seq: FIRST_SEQ,
            reply: Reply::Ended {
                why: Why::Cond,
                sensors: 0,
                made: Some(Steps::from_slice(&[0, -1, 0, 1, -1, 0])),
                note: String::new(),
                at: Some(2),
            },
        }
        .line()
        .len();
        assert!((c.now() - t - reply as f64 * 10.0 / 115_200.0).abs() < 1e-12);
    }

    #[test]
    fn a_guarded_stop_costs_only_the_ticks_made() {
        let t = timing(2);
        let mut c = Clock::assumed(&t);
        c.motion(
            &cmd(Steps::from_slice(&[0, 0, 0, 0, 0, -2000])),
            &Steps::from_slice(&[0, 0, 0, 0, 0, -500]),
            true,
        );
        c.settle();
        assert!(c.now() > 0.5 && c.now() < 0.51, "{}", c.now());
    }

    #[test]
    fn queries_and_waits_wait_for_the_arm() {
        let mut c = Clock::assumed(&timing(2));
        let s = Steps::from_slice(&[1000, 0, 0, 0, 0, 0]);
        c.motion(&cmd(s), &s, false);
        assert!(c.now() < 0.01, "the host goes on while the arm moves");
        c.range(None);
        assert!(c.now() > 1.03, "{}", c.now());
        let before = c.now();
        c.dwell(2.0);
        assert_eq!(c.now(), before + 2.0);
        c.range(Some(100));
        assert!(c.now() - before - 2.0 > 0.005);
        c.sense();
        assert_eq!(c.end(), c.now());
    }
}
