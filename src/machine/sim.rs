//! The in-process simulator of the arm: exact step counters, motor-step
//! interpolation of every command (as a board does it), stop conditions
//! evaluated at each motor step, and sensors and collisions from an
//! [`Environment`] (the world). It receives exactly the stream a board would.

use super::{
    Echo, Machine, MachineError, Sensors, StepCommand, StepResult, Told, interpolate, same, ticks,
};
use crate::kinematics::{Arm, Steps};
use crate::profile::Profile;
use std::cell::{Cell, OnceCell};
use std::collections::HashMap;
use std::rc::Rc;

/// What the simulated arm senses and bumps into.
pub trait Environment {
    /// True when nothing in it can be sensed or hit (the sensors never change).
    fn is_empty(&self) -> bool;
    /// True when a step command from `start` certainly meets nothing: the
    /// sensors stay as they are and nothing is hit (a fast path; `false` is
    /// always safe).
    fn untouched(&self, arm: &Arm, start: &Steps, steps: &Steps) -> bool {
        let _ = (arm, start, steps);
        self.is_empty()
    }
    /// All that [`Environment::untouched`] reads of it, as exact text (a
    /// world: its solids): two environments with the same text give the
    /// same answers, so one's may stand for the other's ([`Clear`]).
    fn answers_key(&self) -> Option<String> {
        None
    }
    /// The fingertip sensors at a pose.
    fn sense(&self, arm: &Arm, c: &Steps) -> Sensors;
    /// What the hand would run into at this pose, as a phrase naming the
    /// part and the object ("the left finger would run into `box`").
    fn collision(&self, arm: &Arm, c: &Steps) -> Option<String>;
    /// A motor step's two questions at once: what the hand would run into
    /// at this pose ([`Environment::collision`]), else, when `sense`, the
    /// sensors there (else the default). A world answers both from one hand.
    fn meet(&self, arm: &Arm, c: &Steps, sense: bool) -> Result<Sensors, String> {
        match self.collision(arm, c) {
            Some(message) => Err(message),
            None if sense => Ok(self.sense(arm, c)),
            None => Ok(Sensors::default()),
        }
    }
    /// What [`Environment::meet`] answers at every motor step of a stretch
    /// from `from` by `steps` (each motor monotonic), when it certainly
    /// cannot change over it (`None`: it may, or it cannot tell; always
    /// safe). Asked only where the hand is of the plane model, unrolled, at
    /// one bearing all along ([`Sim::level`]).
    fn steady(&self, arm: &Arm, from: &Steps, steps: &Steps, sense: bool) -> Option<Sensors> {
        let _ = (arm, from, steps, sense);
        None
    }
    /// Distance from the ultrasonic sensor to the nearest echoing surface, mm.
    fn echo_mm(&self, arm: &Arm, c: &Steps) -> Option<f64>;
    /// Air temperature, °C.
    fn temperature_c(&self) -> f64;
    /// The object between both closed fingers, if any.
    fn held(&self, arm: &Arm, c: &Steps) -> Option<String>;
}

/// A world with nothing in it.
#[derive(Debug, Clone)]
pub struct EmptyWorld {
    pub temperature_c: f64,
}

impl Default for EmptyWorld {
    fn default() -> Self {
        EmptyWorld {
            temperature_c: 31.0,
        }
    }
}

impl Environment for EmptyWorld {
    fn is_empty(&self) -> bool {
        true
    }
    fn sense(&self, _: &Arm, _: &Steps) -> Sensors {
        Sensors::default()
    }
    fn collision(&self, _: &Arm, _: &Steps) -> Option<String> {
        None
    }
    fn echo_mm(&self, _: &Arm, _: &Steps) -> Option<f64> {
        None
    }
    fn temperature_c(&self) -> f64 {
        self.temperature_c
    }
    fn held(&self, _: &Arm, _: &Steps) -> Option<String> {
        None
    }
}

/// Motor steps the simulator tries to clear in one go before it looks at each.
pub const CHUNK: u64 = 16;

/// Most motor steps a guarded move near something asks
/// [`Environment::steady`] of at once (doubling from [`CHUNK`]).
const STEADY_MAX: u64 = 256;

/// Fewest motor steps it asks of: a stretch this short that may change is
/// looked at step by step.
const STEADY_MIN: u64 = 2;

/// Most commands one [`Clear`] holds: past it, the run asks the world.
const CLEAR_MAX: usize = 1 << 20;

/// Commands asked together at most by [`Sim::follow`] (a bound over more
/// grows so wide that it is seldom clear near anything; a run refused is
/// halved, so near something the runs stay as long as are clear).
const RUN_MAX: usize = 64;

/// Commands made alone after a run of two is refused, before runs are
/// tried again.
const ALONE: usize = 8;

/// A stretch of commands answered clear, one after another: `cmds[lo..hi]`
/// from the counters `start`. The commands are the plan's own (a line's
/// increments, shared with the run), not copies.
#[derive(Debug, Clone)]
struct Stretch {
    start: Steps,
    /// The counters after its last command (`cmds[hi - 1]`).
    end: Steps,
    cmds: Rc<[Steps]>,
    lo: usize,
    hi: usize,
}

/// Step commands a simulator's world answered certainly clear
/// ([`Environment::untouched`]), in the order they were asked, with the
/// arm's profile and the world's solids they were asked of. The check
/// follows every known motion on a simulator in the run's world
/// (`compile::check`'s collide), so the run's simulator, when its profile
/// and solids are equal, takes these answers instead of asking again: the
/// answer is a pure function of the profile, the solids and the command.
#[derive(Debug, Clone)]
pub struct Clear {
    profile: Profile,
    world: String,
    stretches: Vec<Stretch>,
    count: usize,
}

impl PartialEq for Clear {
    fn eq(&self, other: &Clear) -> bool {
        self.count == other.count
            && self.world == other.world
            && self.commands().eq(other.commands())
    }
}

impl Clear {
    /// Commands it holds.
    pub fn len(&self) -> usize {
        self.count
    }

    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    /// Each command answered clear, as (the counters it starts from, its steps).
    fn commands(&self) -> impl Iterator<Item = (Steps, Steps)> + '_ {
        self.stretches.iter().flat_map(|s| {
            s.cmds[s.lo..s.hi].iter().scan(s.start, |at, d| {
                let from = *at;
                *at = at.apply(d);
                Some((from, *d))
            })
        })
    }
}

/// A place in a [`Clear`]: the stretch, the command in it, and the
/// counters that command starts from.
#[derive(Debug, Clone, Copy)]
struct Place {
    stretch: usize,
    cmd: usize,
    at: Steps,
}

impl Place {
    /// No place (nothing taken).
    const NONE: Place = Place {
        stretch: usize::MAX,
        cmd: 0,
        at: Steps::ZERO,
    };
}

/// A [`Clear`] being followed: the next command expected. The run asks in
/// the check's order, line by line: a command the check did not follow is
/// a miss (asked of the world), and the order goes on after it; one the
/// run did not send is skipped ([`AHEAD`]). On a miss the run looks for a
/// stretch starting where it stands with the command it makes
/// ([`Known::find`]): a loop's later passes, which the check stopped
/// following once its state repeated, begin where an earlier pass's
/// stretches did. Only misses look (a look-up of every command was
/// tried: hashing each cost more than the questions it saved on a loop
/// the check followed otherwise).
struct Known {
    clear: Rc<Clear>,
    next: Place,
    /// Each stretch's first place by its start and its first command,
    /// built at the first look ([`Known::find`]).
    // aHash: std's SipHash of two counters was 600 instructions a look-up.
    starts: OnceCell<HashMap<(Steps, Steps), Place, ahash::RandomState>>,
}

/// Commands of the check's looked at past the next before a miss.
const AHEAD: usize = 4;

impl Known {
    fn new(clear: Rc<Clear>) -> Known {
        let next = match clear.stretches.first() {
            Some(s) => Place {
                stretch: 0,
                cmd: s.lo,
                at: s.start,
            },
            None => Place {
                stretch: 0,
                cmd: 0,
                at: Steps::ZERO,
            },
        };
        Known {
            clear,
            next,
            starts: OnceCell::new(),
        }
    }

    /// The place of a stretch that starts at `at` with `steps`, if one
    /// does (the first such): the answers there are the same commands from
    /// the same counters, asked of the same profile and solids, so they
    /// are this command's wherever in the run it comes.
    fn find(&self, at: &Steps, steps: &Steps) -> Option<Place> {
        let starts = self.starts.get_or_init(|| {
            let mut m = HashMap::default();
            for (i, s) in self.clear.stretches.iter().enumerate() {
                if s.lo < s.hi {
                    m.entry((s.start, s.cmds[s.lo])).or_insert(Place {
                        stretch: i,
                        cmd: s.lo,
                        at: s.start,
                    });
                }
            }
            m
        });
        starts.get(&(*at, *steps)).copied()
    }

    /// The place after `p` (past the last: the stretch index is past them).
    fn after(&self, p: Place) -> Place {
        let ss = &self.clear.stretches;
        let s = &ss[p.stretch];
        if p.cmd + 1 < s.hi {
            return Place {
                stretch: p.stretch,
                cmd: p.cmd + 1,
                at: p.at.apply(&s.cmds[p.cmd]),
            };
        }
        match ss.get(p.stretch + 1) {
            Some(n) => Place {
                stretch: p.stretch + 1,
                cmd: n.lo,
                at: n.start,
            },
            None => Place {
                stretch: ss.len(),
                ..p
            },
        }
    }

    fn holds(&mut self, start: &Steps, steps: &Steps) -> bool {
        let mut p = self.next;
        for _ in 0..=AHEAD {
            let Some(s) = self.clear.stretches.get(p.stretch) else {
                return false;
            };
            if same(&p.at, start) && same(&s.cmds[p.cmd], steps) {
                self.next = self.after(p);
                return true;
            }
            p = self.after(p);
        }
        match self.find(start, steps) {
            Some(p) => {
                self.next = self.after(p);
                true
            }
            None => false,
        }
    }
}

/// The commands of `run` (from `cmds[i]`) up to the first that turns a
/// motor back against those before it: their sum, and where they end.
/// Branch-free over the motors (the compiler makes it a few vector
/// operations a command): a motor's sign bit in `down` says it went down
/// in the run so far, in `up` that it went up (`-d & !d` is negative
/// exactly when `d > 0`, `i64::MIN` too); a command turns one back when
/// it has then gone both ways. Before it none had, so each motor's earlier
/// counts are of one sign and their sum has it: this is
/// [`turned_back_plain`]'s test of the command against the sum.
fn turned_back(run: &[Steps], i: usize) -> (Steps, usize) {
    const M: usize = crate::kinematics::MAX_MOTORS;
    let mut sum = Steps::ZERO;
    let (mut down, mut up) = ([0i64; M], [0i64; M]);
    let mut end = i;
    for d in run {
        let (mut now_down, mut now_up, mut both) = ([0i64; M], [0i64; M], 0);
        for m in 0..M {
            now_down[m] = down[m] | d[m];
            now_up[m] = up[m] | (d[m].wrapping_neg() & !d[m]);
            both |= now_down[m] & now_up[m];
        }
        if both < 0 {
            break;
        }
        (down, up) = (now_down, now_up);
        sum = sum.apply(d);
        end += 1;
    }
    (sum, end)
}

/// [`turned_back`] as it reads: each motor's count against the sum.
#[cfg(test)]
fn turned_back_plain(run: &[Steps], i: usize) -> (Steps, usize) {
    let mut sum = Steps::ZERO;
    let mut end = i;
    for d in run {
        let turns_back = (0..crate::kinematics::MAX_MOTORS)
            .any(|m| (d[m] > 0 && sum[m] < 0) || (d[m] < 0 && sum[m] > 0));
        if turns_back {
            break;
        }
        sum = sum.apply(d);
        end += 1;
    }
    (sum, end)
}

/// What a simulator asked its world's fast path ([`Environment::untouched`])
/// and how many step commands it was given, counted (shared, so that it can
/// be read after the simulator is handed to a run): `arm run`'s
/// `ARM_SIM_STATS` prints them, the guard that the run takes the check's
/// answers (without them every command asks at least once).
#[derive(Debug, Default)]
pub struct Asked {
    pub questions: Cell<u64>,
    pub commands: Cell<u64>,
}

impl Asked {
    fn add(c: &Cell<u64>, n: u64) {
        c.set(c.get() + n);
    }
}

/// The simulator.
pub struct Sim {
    pub arm: Arm,
    counters: Steps,
    env: Box<dyn Environment>,
    /// Motor steps cleared in one go when nothing can be met (1: look at every one).
    pub chunk: u64,
    noise: Noise,
    /// Commands its world answered clear, kept for another simulator
    /// ([`Sim::learn`]), and how many.
    learnt: Option<(Vec<Stretch>, usize)>,
    /// Whether the last command [`Sim::step`] made was answered clear whole.
    was_clear: bool,
    /// Another simulator's answers, taken ([`Sim::take_clear`]).
    known: Option<Known>,
    asked: Rc<Asked>,
}

/// A small deterministic generator for sonar noise (seeded; no crate needed
/// for one normal variate per reading).
struct Noise(u64);

impl Noise {
    fn next_f64(&mut self) -> f64 {
        // xorshift64*
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        (self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.next_f64().max(1e-12), self.next_f64());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

impl Sim {
    pub fn new(arm: Arm, env: Box<dyn Environment>) -> Sim {
        let seed = arm.profile.sonar.noise_seed.max(1);
        Sim {
            arm,
            counters: Steps::ZERO,
            env,
            chunk: CHUNK,
            noise: Noise(seed),
            learnt: None,
            was_clear: false,
            known: None,
            asked: Rc::default(),
        }
    }

    /// Its counts of questions and commands ([`Asked`]).
    pub fn asked(&self) -> Rc<Asked> {
        self.asked.clone()
    }

    /// [`Environment::untouched`], counted.
    fn ask(&self, start: &Steps, steps: &Steps) -> bool {
        Asked::add(&self.asked.questions, 1);
        self.env.untouched(&self.arm, start, steps)
    }

    /// Keep the commands the world answers clear from now on (the check's
    /// simulator), for [`Sim::clear`].
    pub fn learn(&mut self) {
        self.learnt.get_or_insert_with(Default::default);
    }

    /// The commands learnt, with what they were asked of (`None`: not
    /// learning, or its world gives no [`Environment::answers_key`]).
    pub fn clear(&self) -> Option<Clear> {
        let (stretches, count) = self.learnt.clone()?;
        Some(Clear {
            profile: self.arm.profile.clone(),
            world: self.env.answers_key()?,
            stretches,
            count,
        })
    }

    /// Keep `cmds[lo..hi]` from `start` to `end` as answered clear (when learning).
    fn learnt(&mut self, start: Steps, end: Steps, cmds: &Rc<[Steps]>, lo: usize, hi: usize) {
        let Some((l, count)) = &mut self.learnt else {
            return;
        };
        if *count >= CLEAR_MAX {
            return;
        }
        *count += hi - lo;
        // Where it goes on from the last stretch, the stretch grows.
        if let Some(last) = l.last_mut()
            && Rc::ptr_eq(&last.cmds, cmds)
            && last.hi == lo
        {
            last.hi = hi;
            last.end = end;
            return;
        }
        l.push(Stretch {
            start,
            end,
            cmds: cmds.clone(),
            lo,
            hi,
        });
    }

    /// Take another simulator's answers, if they were asked of an equal
    /// profile and equal solids (then they are this one's own); whether
    /// it took them.
    pub fn take_clear(&mut self, clear: &Rc<Clear>) -> bool {
        let same = clear.profile == self.arm.profile
            && self.env.answers_key().is_some_and(|k| k == clear.world);
        if same {
            self.known = Some(Known::new(clear.clone()));
        }
        same
    }

    /// [`Environment::untouched`] for a whole command: from the answers
    /// taken when they hold it, else asked.
    fn untouched(&mut self, start: &Steps, steps: &Steps) -> bool {
        if let Some(k) = &mut self.known
            && k.holds(start, steps)
        {
            return true;
        }
        self.ask(start, steps)
    }

    /// The first of `cmds` that the answers taken hold next, in order,
    /// from where the arm stands, within one stretch, made (the counters
    /// after them, the place after them the next expected): how many.
    /// Only the stretch's start is compared with the counters; each
    /// command after it starts where the one before ended, as the
    /// stretch's do. Also the place it took from.
    fn take_known(&mut self, cmds: &[StepCommand]) -> (usize, Place) {
        let Some(k) = &mut self.known else {
            return (0, Place::NONE);
        };
        let mut p = k.next;
        let in_order = k
            .clear
            .stretches
            .get(p.stretch)
            .is_some_and(|_| same(&p.at, &self.counters));
        if !in_order {
            // Off the check's order: a stretch starting here, if any.
            match cmds.first() {
                Some(c) if c.until.is_none() => match k.find(&self.counters, &c.steps) {
                    Some(found) => p = found,
                    None => return (0, p),
                },
                _ => return (0, p),
            }
        }
        let s = &k.clear.stretches[p.stretch]; // ok: in order, or found
        let held = &s.cmds[p.cmd..s.hi];
        let n = cmds
            .iter()
            .zip(held)
            .take_while(|(c, held)| c.until.is_none() && same(&c.steps, held))
            .count();
        if n == 0 {
            return (0, p);
        }
        // The stretch's own end where they run to it (the check counted it).
        let at = if n == held.len() {
            s.end
        } else {
            held[..n].iter().fold(p.at, |at, d| at.apply(d))
        };
        let last = Place {
            stretch: p.stretch,
            cmd: p.cmd + n - 1,
            at,
        };
        k.next = if last.cmd + 1 < s.hi {
            Place {
                cmd: last.cmd + 1,
                ..last
            }
        } else {
            k.after(last)
        };
        self.counters = at;
        self.was_clear = true;
        (n, p)
    }

    /// Undo [`Sim::take_known`]'s `n` commands taken from `from` but for
    /// the first `made` of them (the run stopped after them).
    fn untake_known(&mut self, from: Place, made: &[StepCommand], n: usize) {
        if made.len() == n {
            return;
        }
        let at = made.iter().fold(from.at, |at, c| at.apply(&c.steps));
        self.counters = at;
        if let Some(k) = &mut self.known {
            // Within the stretch taken from (`n` did not pass its end).
            k.next = Place {
                stretch: from.stretch,
                cmd: from.cmd + made.len(),
                at,
            };
        }
    }

    /// Make `cmds` one after another from where the arm stands, as
    /// [`Sim::step`] makes each (at speed 1, no condition), learning those
    /// answered clear when learning; the first error ends it. Where a run
    /// of them is certainly clear as a whole it is made in one go
    /// ([`Sim::clear_run`]), else each is made alone.
    pub fn follow(&mut self, cmds: &Rc<[Steps]>) -> Result<(), MachineError> {
        let mut i = 0;
        // Commands to ask together next, doubling up to `most`; a run
        // refused is tried again halved, and runs no longer than that
        // follow (the world is near); a run of two refused, one at a time
        // for a while (near a solid most runs are refused).
        let (mut run, mut most) = (2, RUN_MAX);
        let mut alone = 0;
        while i < cmds.len() {
            if run > 1 {
                match self.clear_run(cmds, i, run) {
                    Ok(end) => {
                        i = end;
                        run = (run * 2).min(most);
                        continue;
                    }
                    Err(asked) if asked > 2 => {
                        (run, most) = (asked / 2, asked / 2);
                        continue;
                    }
                    Err(_) => (run, alone) = (1, 0),
                }
            }
            let start = self.counters;
            let cmd = StepCommand {
                speed: 1,
                steps: cmds[i],
                until: None,
            };
            self.step(&cmd)?;
            // A command of no steps is never sent by the run (`Plan::Ptp`).
            if self.was_clear && cmds[i] != Steps::ZERO {
                self.learnt(start, self.counters, cmds, i, i + 1);
            }
            i += 1;
            alone += 1;
            if alone >= ALONE {
                (run, most) = (2, RUN_MAX);
            }
        }
        Ok(())
    }

    /// Make the commands from `cmds[i]` on, at most `run` of them and
    /// none past one that turns a motor back against an earlier one, in
    /// one go if the world says the whole is certainly clear; where they
    /// end, or how many were asked of and refused (fewer than two: not
    /// asked, nothing made either way). Why a run's answer is
    /// conservative: the motor steps of commands in which no motor turns
    /// back are, one after another, a path on which every motor goes
    /// monotonically from the first's start to the last's end, which is
    /// what [`Environment::untouched`] is asked of for one command (its
    /// motor steps are such a path) and bounds (the kinematics' travel
    /// bound holds for any such path); so every motor step of every
    /// command in it meets nothing and leaves the sensors as they are,
    /// which is what each command's own exact simulation would find.
    fn clear_run(&mut self, cmds: &Rc<[Steps]>, i: usize, run: usize) -> Result<usize, usize> {
        let run = &cmds[i..cmds.len().min(i + run)];
        let (sum, end) = turned_back(run, i);
        if end - i < 2 {
            return Err(end - i);
        }
        let start = self.counters;
        if !self.ask(&start, &sum) {
            return Err(end - i);
        }
        self.counters = start.apply(&sum);
        self.learnt(start, self.counters, cmds, i, end);
        Ok(end)
    }

    /// Whether every motor step of a command from `start` leaves the hand
    /// of the plane model, unrolled, at one bearing (what
    /// [`Environment::steady`] is asked on): a planar arm whose pose at
    /// both ends is unrolled at the same bearing. The bearing is the
    /// waist's count's, monotonic along the command. The roll is a wrist
    /// count's (level-roll: nought at both ends, so it does not move), or
    /// half the two wrist motors' sum in their directions (differential:
    /// nought at both ends, so they make opposite counts, and
    /// `interpolate` rounds a count and its negative alike): nought at
    /// every motor step (`tests::a_level_command_is_level_at_every_step`).
    fn level(&self, start: &Steps, steps: &Steps) -> bool {
        if self.arm.kinematics().family() != "planar" {
            return false;
        }
        let (a, b) = (self.arm.pose(start), self.arm.pose(&start.apply(steps)));
        a.roll == 0.0 && b.roll == 0.0 && a.bearing == b.bearing
    }

    /// The simulator's own step counters (the truth).
    pub fn counters(&self) -> Steps {
        self.counters
    }

    /// Put the arm somewhere (tests).
    pub fn set_counters(&mut self, c: Steps) {
        self.counters = c;
    }

    pub fn environment(&self) -> &dyn Environment {
        self.env.as_ref()
    }

    /// The echo count the sensor would return for a true distance.
    pub fn count_for(&mut self, d_mm: f64) -> u32 {
        let s = &self.arm.profile.sonar;
        let k = s.sound_factor(self.env.temperature_c());
        let mut d = d_mm;
        if s.noise_mm > 0.0 {
            d += s.noise_mm * self.noise.normal();
        }
        if s.end_residuals {
            // The paper's ends: the horn near, a weak echo far (> 2 mm residuals).
            if d < 175.0 {
                d += 0.02 * (175.0 - d);
            } else if d > 500.0 {
                d += 0.03 * (d - 500.0);
            }
        }
        let c = ((d / k - s.offset_mm) / s.slope_mm).round();
        c.max(0.0) as u32
    }
}

/// One motor's homing cycle on the simulator: the steps of each phase and
/// the seconds they take (each phase's steps at its own rate, as the
/// emulator's cycle charges them).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Homed {
    /// The fast seek's steps, until the switch closed.
    pub seek: u64,
    /// The back-off's steps, at the slow speed.
    pub backoff: u64,
    /// The slow seek's steps, until the switch closed again.
    pub slow: u64,
    pub seconds: f64,
}

impl Sim {
    /// The homing cycle of one motor against a switch at the profile's
    /// place (docs/profile.md, "Homing"; docs/protocol.md, "Homing and
    /// stalls"): seek fast toward it until it closes (at most `max_steps`),
    /// back off `backoff_steps` at the slow speed, seek slow until it closes
    /// again (at most twice the back-off), one motor step a command, so the
    /// world can stop it as it would any motion. The counter then reads the
    /// switch's `at_steps`. The same cycle and the same step counts as the
    /// emulator's (`arm board`); the errors are its words.
    pub fn home(&mut self, e: &crate::profile::Endstop) -> Result<Homed, MachineError> {
        let m = (e.motor as usize).wrapping_sub(1);
        if m >= self.arm.motor_count() {
            return Err(MachineError::Board(format!(
                "home motor {} has no switch",
                e.motor
            )));
        }
        let dir = e.dir() as i64;
        let at = e.at_steps;
        // Closed at the switch's counter and beyond, toward it.
        let closed = move |p: i64| if dir > 0 { p >= at } else { p <= at };
        let seek = |sim: &mut Sim, d: i64, n: u64, stop: &dyn Fn(i64) -> bool| {
            for k in 0..n {
                if stop(sim.counters[m]) {
                    return Ok((k, true));
                }
                let mut one = Steps::ZERO;
                one[m] = d;
                sim.step(&StepCommand {
                    speed: 1,
                    steps: one,
                    until: None,
                })?;
            }
            Ok::<_, MachineError>((n, stop(sim.counters[m])))
        };
        let fail = |text: String| MachineError::Board(format!("home {text}"));
        let (fast, found) = seek(self, dir, e.max_steps, &closed)?;
        if !found {
            return Err(fail(format!("no switch after {} steps", e.max_steps)));
        }
        let (back, _) = seek(self, -dir, e.backoff_steps, &|_| false)?;
        if closed(self.counters[m]) {
            return Err(fail(format!(
                "switch still closed after backing off {} steps",
                e.backoff_steps
            )));
        }
        let (slow, found) = seek(self, dir, 2 * e.backoff_steps, &closed)?;
        if !found {
            return Err(fail("switch lost on the slow seek".into()));
        }
        self.counters[m] = at;
        let (f, s) = (
            e.fast_steps_per_s.max(1) as f64,
            e.slow_steps_per_s.max(1) as f64,
        );
        Ok(Homed {
            seek: fast,
            backoff: back,
            slow,
            seconds: fast as f64 / f + back as f64 / s + slow as f64 / s,
        })
    }
}

impl Machine for Sim {
    fn name(&self) -> String {
        "simulator".into()
    }

    /// As [`Sim::step`] makes each, but the commands the answers taken
    /// hold next, in order (the run following the check's order), are
    /// made at once, a stretch of them together ([`Sim::take_known`]):
    /// what `step` does for each when its look-up finds it clear.
    fn step_all(
        &mut self,
        cmds: &[StepCommand],
        each: &mut dyn FnMut(&StepCommand, Result<StepResult, MachineError>) -> bool,
    ) {
        self.step_told(cmds, &mut |c: &StepCommand, r| each(c, r))
    }

    /// [`Machine::step_all`]'s work: a stretch taken is told at once
    /// ([`Told::made`]), anything else one by one.
    fn step_told(&mut self, cmds: &[StepCommand], told: &mut dyn Told) {
        let mut i = 0;
        while i < cmds.len() {
            let (n, from) = self.take_known(&cmds[i..]);
            if n > 0 {
                let sum = from.at.to(&self.counters);
                let (k, go) = told.made(&cmds[i..i + n], &sum);
                Asked::add(&self.asked.commands, if go { n } else { k } as u64);
                if !go {
                    // Those after it were never sent: back to where it ends.
                    self.untake_known(from, &cmds[i..i + k], n);
                    return;
                }
            }
            i += n;
            let Some(c) = cmds.get(i) else {
                return;
            };
            let r = self.step(c);
            let go = matches!(r, Ok(StepResult { fired: false, .. }));
            if !told.one(c, r) || !go {
                return;
            }
            i += 1;
        }
    }

    fn step(&mut self, cmd: &StepCommand) -> Result<StepResult, MachineError> {
        Asked::add(&self.asked.commands, 1);
        let n = ticks(&cmd.steps);
        let start = self.counters;
        // When nothing can be met, the sensors cannot change during the move.
        let untouched = self.untouched(&start, &cmd.steps);
        self.was_clear = untouched;
        if let Some(cond) = &cmd.until
            && cond.holds(&self.env.sense(&self.arm, &start))
        {
            return Ok(StepResult {
                made: Steps::ZERO,
                fired: true,
            });
        }
        if untouched {
            self.counters = start.apply(&cmd.steps);
            return Ok(StepResult {
                made: cmd.steps,
                fired: false,
            });
        }
        let mut made = Steps::ZERO;
        let mut t = 0;
        // Whether a stretch's answers may be bounded whole (asked once).
        let mut level = None;
        let sense = cmd.until.is_some();
        let chunk = self.chunk.max(1);
        // The stretch asked next: doubled while answered, halved when not;
        // past the first not clear (`near`), asked of [`Environment::steady`].
        let (mut near, mut len) = (false, chunk);
        while t < n {
            // A stretch of motor steps that certainly meets nothing is made in
            // one go: the sensors cannot change in it (every motor moves
            // monotonically within it).
            let end = (t + len).min(n);
            let m_end = interpolate(&cmd.steps, end, n);
            let delta = made.to(&m_end);
            // (The whole command was asked already.)
            if !near && end - t > 1 && !(t == 0 && end == n) {
                if self.ask(&self.counters, &delta) {
                    made = m_end;
                    self.counters = start.apply(&made);
                    t = end;
                    len = (len * 2).min(STEADY_MAX.max(chunk));
                    continue;
                }
                if end - t > chunk {
                    len = ((end - t) / 2).max(chunk);
                    continue;
                }
            }
            // Near something, a stretch whose answers cannot change is made
            // in one go too: at each of its motor steps nothing is hit and
            // the sensors are the same, so a condition that held at none
            // of the steps before holds at none of them.
            if end - t > 1
                && chunk > 1
                && *level.get_or_insert_with(|| self.level(&start, &cmd.steps))
            {
                if let Some(sensors) = self.env.steady(&self.arm, &self.counters, &delta, sense)
                    && !cmd.until.as_ref().is_some_and(|c| c.holds(&sensors))
                {
                    made = m_end;
                    self.counters = start.apply(&made);
                    t = end;
                    len = if near {
                        (len * 2).min(STEADY_MAX)
                    } else {
                        chunk
                    };
                    near = true;
                    continue;
                }
                if end - t > STEADY_MIN {
                    // Something may change in it: ask its first half.
                    (near, len) = (true, (end - t) / 2);
                    continue;
                }
            }
            near = near || level == Some(true);
            len = chunk;
            for tick in t + 1..=end {
                let m = interpolate(&cmd.steps, tick, n);
                let c = start.apply(&m);
                let sensors = match self.env.meet(&self.arm, &c, sense) {
                    Ok(sensors) => sensors,
                    Err(message) => {
                        self.counters = start.apply(&made);
                        return Err(MachineError::Collision { message, made });
                    }
                };
                made = m;
                self.counters = c;
                if let Some(cond) = &cmd.until
                    && cond.holds(&sensors)
                {
                    return Ok(StepResult { made, fired: true });
                }
            }
            t = end;
        }
        Ok(StepResult { made, fired: false })
    }

    fn sensors(&mut self) -> Result<Sensors, MachineError> {
        Ok(self.env.sense(&self.arm, &self.counters))
    }

    fn range(&mut self) -> Result<Echo, MachineError> {
        let g = &self.arm.profile.geometry;
        match self.env.echo_mm(&self.arm, &self.counters) {
            Some(d) if d >= g.sonar_min_mm && d <= g.sonar_max_mm => Ok(Some(self.count_for(d))),
            _ => Ok(None),
        }
    }

    fn stop(&mut self) -> Result<(), MachineError> {
        Ok(())
    }

    fn held(&mut self) -> Option<String> {
        self.env.held(&self.arm, &self.counters)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::{JointTarget, MAX_MOTORS};
    use crate::world::{World, default_world};

    /// Commands of a random walk about the box of the paper's case a:
    /// point-to-point moves of up to 60 steps a motor, from a pose near it.
    fn walk(seed: u64, n: usize) -> Vec<Steps> {
        let mut r = Noise(seed);
        (0..n)
            .map(|_| {
                let mut s = Steps::ZERO;
                for m in 0..6 {
                    s[m] = (r.next_f64() * 121.0) as i64 - 60;
                }
                s
            })
            .collect()
    }

    /// Each command's outcome and the counters after it, following the walk
    /// (a collision leaves the arm where it stopped; the walk goes on).
    /// One command made as the run makes it (speed 1, no condition).
    fn make(sim: &mut Sim, steps: Steps) -> Result<(), MachineError> {
        sim.step(&StepCommand {
            speed: 1,
            steps,
            until: None,
        })
        .map(|_| ())
    }

    /// A learning simulator follows each command as the check does
    /// ([`Sim::follow`]), any other steps it as the run does.
    fn follow(sim: &mut Sim, start: Steps, cmds: &[Steps]) -> Vec<(String, Steps)> {
        sim.set_counters(start);
        cmds.iter()
            .map(|&steps| {
                let r = if sim.learnt.is_some() {
                    sim.follow(&Rc::from([steps].as_slice()))
                } else {
                    make(sim, steps)
                };
                (format!("{r:?}"), sim.counters())
            })
            .collect()
    }

    #[test]
    fn answers_taken_are_the_worlds_own() {
        let arm = Arm::new(Profile::rm101());
        // The wrist before the box's near face, at its height.
        let t = JointTarget::KEEP.set(0, 10.0).set(1, 30.0).set(2, 80.0);
        let start = arm.joint_move(&Steps::ZERO, &t).unwrap();
        let (mut met, mut clear) = (0, 0);
        for seed in 1..=20 {
            let cmds = walk(seed, 200);
            let mut learning = Sim::new(arm.clone(), Box::new(default_world()));
            learning.learn();
            let asked = follow(&mut learning, start, &cmds);
            let answers = Rc::new(learning.clear().unwrap());
            clear += answers.len();
            met += asked
                .iter()
                .filter(|(r, _)| r.contains("Collision"))
                .count();
            let mut taking = Sim::new(arm.clone(), Box::new(default_world()));
            assert!(taking.take_clear(&answers));
            assert_eq!(follow(&mut taking, start, &cmds), asked, "seed {seed}");
            // Out of order too: the walk backwards, against a fresh simulator.
            let back: Vec<Steps> = cmds.iter().rev().copied().collect();
            let mut fresh = Sim::new(arm.clone(), Box::new(default_world()));
            let mut taking = Sim::new(arm.clone(), Box::new(default_world()));
            assert!(taking.take_clear(&answers));
            assert_eq!(
                follow(&mut taking, start, &back),
                follow(&mut fresh, start, &back),
                "seed {seed} backwards"
            );
        }
        // The walks both clear commands and run into things.
        assert!(met > 0 && clear > 0, "{met} collisions, {clear} clear");
    }

    /// A world whose fast path never answers: every motor step is looked at.
    struct Exact(World);

    impl Environment for Exact {
        fn is_empty(&self) -> bool {
            false
        }
        fn sense(&self, arm: &Arm, c: &Steps) -> Sensors {
            self.0.sense(arm, c)
        }
        fn collision(&self, arm: &Arm, c: &Steps) -> Option<String> {
            self.0.collision(arm, c)
        }
        fn echo_mm(&self, arm: &Arm, c: &Steps) -> Option<f64> {
            self.0.echo_mm(arm, c)
        }
        fn temperature_c(&self) -> f64 {
            self.0.temperature_c()
        }
        fn held(&self, arm: &Arm, c: &Steps) -> Option<String> {
            self.0.held(arm, c)
        }
    }

    /// A line-like run of commands: each motor's increments of one sign
    /// (now and then one turning back), a few steps each, from `n` to `n + 150`.
    fn line(r: &mut Noise, n: usize) -> Vec<Steps> {
        let mut rate = [0.0; 6];
        for v in &mut rate {
            *v = (r.next_f64() - 0.5) * 12.0;
        }
        (0..n + (r.next_f64() * 150.0) as usize)
            .map(|_| {
                if r.next_f64() < 0.03 {
                    let m = (r.next_f64() * 6.0) as usize;
                    rate[m] = -rate[m];
                }
                let mut s = Steps::ZERO;
                for m in 0..6 {
                    s[m] = (rate[m] * (0.5 + r.next_f64())) as i64;
                }
                s
            })
            .collect()
    }

    /// The outcome of following commands on a simulator: the first error,
    /// the counters after.
    fn outcome(sim: &mut Sim, start: Steps, cmds: &Rc<[Steps]>, whole: bool) -> (String, Steps) {
        sim.set_counters(start);
        let r = if whole {
            sim.follow(cmds)
        } else {
            cmds.iter().try_for_each(|&steps| make(sim, steps))
        };
        (format!("{r:?}"), sim.counters())
    }

    #[test]
    fn lines_followed_in_runs_meet_what_each_motor_step_meets() {
        let arm = Arm::new(Profile::rm101());
        let mut r = Noise(26);
        let (mut met, mut clear, mut asked) = (0, 0, 0);
        for case in 0..300 {
            // A start about the box of the paper's case a.
            let t = JointTarget::KEEP
                .set(0, (r.next_f64() - 0.5) * 40.0)
                .set(1, 15.0 + r.next_f64() * 30.0)
                .set(2, 60.0 + r.next_f64() * 40.0);
            let Ok(start) = arm.joint_move(&Steps::ZERO, &t) else {
                continue;
            };
            let cmds: Rc<[Steps]> = line(&mut r, 5).into();
            let mut fast = Sim::new(arm.clone(), Box::new(default_world()));
            fast.learn();
            let mut exact = Sim::new(arm.clone(), Box::new(Exact(default_world())));
            let got = outcome(&mut fast, start, &cmds, true);
            assert_eq!(got, outcome(&mut exact, start, &cmds, false), "case {case}");
            // Each command called clear is: at every motor step nothing is
            // hit and the sensors are as they were.
            let answers = fast.clear().unwrap(); // ok: learning in a world
            for (from, steps) in answers.commands() {
                let n = ticks(&steps);
                let before = exact.environment().sense(&arm, &from);
                for tick in 1..=n {
                    let c = from.apply(&interpolate(&steps, tick, n));
                    assert!(
                        exact.environment().collision(&arm, &c).is_none(),
                        "case {case}"
                    );
                    assert_eq!(exact.environment().sense(&arm, &c), before, "case {case}");
                }
            }
            // The run, taking them, makes each command as the exact simulator does.
            let mut taking = Sim::new(arm.clone(), Box::new(default_world()));
            assert!(taking.take_clear(&Rc::new(answers.clone())));
            let run = outcome(&mut taking, start, &cmds, false);
            assert_eq!(run, got, "case {case}: taking");
            // The run's way: a line's commands to the machine at once
            // (`Machine::step_all`, stretches of them taken together),
            // its host stopping it after `k` of them, then the rest.
            let sent: Vec<StepCommand> = cmds
                .iter()
                .map(|&steps| StepCommand {
                    speed: 1,
                    steps,
                    until: None,
                })
                .collect();
            let k = 1 + (r.next_f64() * sent.len() as f64) as usize;
            let mut all = Sim::new(arm.clone(), Box::new(default_world()));
            assert!(all.take_clear(&Rc::new(answers.clone())));
            all.set_counters(start);
            let (mut told, mut failed) = (0, None);
            all.step_all(&sent, &mut |_, res| {
                told += 1;
                if let Err(e) = res {
                    failed.get_or_insert(e);
                }
                failed.is_none() && told < k
            });
            let part: Rc<[Steps]> = cmds[..told].iter().copied().collect();
            let r1: Result<(), MachineError> = failed.take().map_or(Ok(()), Err);
            let mut exact_part = Sim::new(arm.clone(), Box::new(Exact(default_world())));
            assert_eq!(
                (format!("{r1:?}"), all.counters()),
                outcome(&mut exact_part, start, &part, false),
                "case {case}: stopped after {told}"
            );
            if r1.is_ok() {
                all.step_all(&sent[told..], &mut |_, res| {
                    if let Err(e) = res {
                        failed.get_or_insert(e);
                    }
                    failed.is_none()
                });
                let r2: Result<(), MachineError> = failed.map_or(Ok(()), Err);
                assert_eq!(
                    (format!("{r2:?}"), all.counters()),
                    got,
                    "case {case}: the rest after {told}"
                );
            }
            clear += answers.len();
            asked += cmds.len();
            met += got.0.contains("Collision") as usize;
        }
        // The lines both run into the box and pass it.
        assert!(
            met > 20 && clear > 1000,
            "{met} collisions, {clear} of {asked} clear"
        );
    }

    /// A world that counts the questions asked of its fast path.
    struct Counting(World, Rc<std::cell::Cell<usize>>);

    impl Environment for Counting {
        fn is_empty(&self) -> bool {
            false
        }
        fn untouched(&self, arm: &Arm, start: &Steps, steps: &Steps) -> bool {
            self.1.set(self.1.get() + 1);
            self.0.untouched(arm, start, steps)
        }
        fn answers_key(&self) -> Option<String> {
            self.0.answers_key()
        }
        fn sense(&self, arm: &Arm, c: &Steps) -> Sensors {
            self.0.sense(arm, c)
        }
        fn collision(&self, arm: &Arm, c: &Steps) -> Option<String> {
            self.0.collision(arm, c)
        }
        fn echo_mm(&self, arm: &Arm, c: &Steps) -> Option<f64> {
            self.0.echo_mm(arm, c)
        }
        fn temperature_c(&self) -> f64 {
            self.0.temperature_c()
        }
        fn held(&self, arm: &Arm, c: &Steps) -> Option<String> {
            self.0.held(arm, c)
        }
    }

    /// A line's commands to the machine at once, as the run sends them:
    /// the first error.
    fn send(sim: &mut Sim, cmds: &[Steps]) -> Result<(), MachineError> {
        let sent: Vec<StepCommand> = cmds
            .iter()
            .map(|&steps| StepCommand {
                speed: 1,
                steps,
                until: None,
            })
            .collect();
        let mut failed = None;
        sim.step_all(&sent, &mut |_, res| {
            if let Err(e) = res {
                failed.get_or_insert(e);
            }
            failed.is_none()
        });
        failed.map_or(Ok(()), Err)
    }

    /// A loop's pass the check followed once, made three times from the
    /// same start (as `repeat` after `home`): each pass makes what the
    /// exact simulator makes, and the later passes ask the world no more
    /// than the first (their stretches are found by where they start).
    #[test]
    fn a_loops_later_passes_take_the_first_ones_answers() {
        let arm = Arm::new(Profile::rm101());
        let mut r = Noise(53);
        let (mut whole, mut met) = (0, 0);
        for case in 0..60 {
            let t = JointTarget::KEEP
                .set(0, (r.next_f64() - 0.5) * 40.0)
                .set(1, 15.0 + r.next_f64() * 30.0)
                .set(2, 60.0 + r.next_f64() * 40.0);
            let Ok(start) = arm.joint_move(&Steps::ZERO, &t) else {
                continue;
            };
            let lines: Vec<Rc<[Steps]>> = (0..3).map(|_| line(&mut r, 5).into()).collect();
            let mut learning = Sim::new(arm.clone(), Box::new(default_world()));
            learning.learn();
            learning.set_counters(start);
            let first: Result<(), MachineError> = lines.iter().try_for_each(|l| learning.follow(l));
            let answers = Rc::new(learning.clear().unwrap()); // ok: learning in a world
            let asked = Rc::new(std::cell::Cell::new(0));
            let mut taking = Sim::new(
                arm.clone(),
                Box::new(Counting(default_world(), asked.clone())),
            );
            assert!(taking.take_clear(&answers));
            let mut exact = Sim::new(arm.clone(), Box::new(Exact(default_world())));
            let mut questions = vec![];
            for pass in 0..3 {
                asked.set(0);
                taking.set_counters(start);
                exact.set_counters(start);
                let got: Result<(), MachineError> =
                    lines.iter().try_for_each(|l| send(&mut taking, l));
                let want: Result<(), MachineError> = lines
                    .iter()
                    .try_for_each(|l| l.iter().try_for_each(|&s| make(&mut exact, s)));
                assert_eq!(
                    (format!("{got:?}"), taking.counters()),
                    (format!("{want:?}"), exact.counters()),
                    "case {case}, pass {pass}"
                );
                questions.push(asked.get());
            }
            if first.is_ok() {
                assert!(
                    questions[1] <= questions[0] && questions[2] <= questions[0],
                    "case {case}: questions a pass {questions:?}"
                );
                whole += 1;
            } else {
                met += 1;
            }
        }
        assert!(
            whole > 10 && met > 5,
            "{whole} passes clear, {met} meeting the box"
        );
    }

    /// The branch-free turn-back test ends runs where the plain one does:
    /// random runs of small counts (zeros, one sign, now and then one
    /// turning back), and runs with a count at either end of `i64` first.
    #[test]
    fn runs_turn_back_where_the_plain_test_says() {
        let mut r = Noise(61);
        let count = |r: &mut Noise, sign: i64| -> i64 {
            match (r.next_f64() * 4.0) as u32 {
                0 => 0,
                1 => -sign * (1 + (r.next_f64() * 3.0) as i64),
                _ => sign * (r.next_f64() * 4.0) as i64,
            }
        };
        let mut ended = [0; 2];
        for case in 0..4000 {
            let signs: Vec<i64> = (0..MAX_MOTORS)
                .map(|_| if r.next_f64() < 0.5 { -1 } else { 1 })
                .collect();
            let run: Vec<Steps> = (0..1 + (r.next_f64() * 40.0) as usize)
                .map(|_| {
                    let mut s = Steps::ZERO;
                    for m in 0..MAX_MOTORS {
                        // Now and then a motor that stays still.
                        if r.next_f64() < 0.8 {
                            s[m] = if r.next_f64() < 0.97 {
                                count(&mut r, signs[m]).abs() * signs[m]
                            } else {
                                count(&mut r, signs[m])
                            };
                        }
                    }
                    s
                })
                .collect();
            let i = case % 7;
            let got = turned_back(&run, i);
            assert_eq!(got, turned_back_plain(&run, i), "case {case}: {run:?}");
            ended[(got.1 - i == run.len()) as usize] += 1;
        }
        // Both runs that turn back and runs that do not.
        assert!(ended[0] > 500 && ended[1] > 500, "{ended:?}");
        // Counts at either end of `i64` (pairs whose sum does not overflow).
        for (first, then) in [(i64::MIN, 0), (i64::MIN, 1), (i64::MAX, 0), (i64::MAX, -1)] {
            let (mut a, mut b) = (Steps::ZERO, Steps::ZERO);
            (a[2], b[2], b[3]) = (first, then, first);
            let run = [a, b];
            for i in 0..2 {
                assert_eq!(turned_back(&run[i..], i), turned_back_plain(&run[i..], i));
            }
        }
    }

    /// Counters of a hand about the box of the paper's case a (its near
    /// face, its top), the gripper at some opening, and a command from
    /// there: the hand moved by up to 20 mm at the same bearing and pitch,
    /// or the gripper moved, or both; `None` out of reach.
    fn near_the_box(arm: &Arm, r: &mut Noise) -> Option<(Steps, Steps)> {
        use crate::kinematics::ToolTarget;
        let at = ToolTarget {
            x: 200.0 + r.next_f64() * 100.0,
            z: -100.0 + r.next_f64() * 110.0,
            bearing: Some(5.0 + r.next_f64() * 10.0),
            pitch: (r.next_f64() < 0.3).then(|| -30.0 + r.next_f64() * 30.0),
            roll: None,
        };
        let c = Arm::apply(&Steps::ZERO, &arm.tool_move(&Steps::ZERO, &at).ok()?);
        let open = arm.gripper().open_mm;
        let c = Arm::apply(&c, &arm.grip_move(&c, r.next_f64() * open).ok()?);
        let p = arm.pose(&c);
        let mut steps = Steps::ZERO;
        let kind = r.next_f64();
        if kind < 0.7 {
            let to = ToolTarget {
                x: p.x + (r.next_f64() - 0.5) * 40.0,
                z: p.z + (r.next_f64() - 0.5) * 40.0,
                bearing: None,
                pitch: None,
                roll: None,
            };
            steps = arm.tool_move(&c, &to).ok()?;
        }
        if kind > 0.5 {
            let g = arm.gripper().motor;
            steps[g] = arm.grip_move(&c, r.next_f64() * open).ok()?[g];
        }
        Some((c, steps))
    }

    #[test]
    fn a_level_command_is_level_at_every_step() {
        // Sim::level's argument: a command it passes leaves every motor
        // step unrolled at its bearing. Random commands from the box's
        // moves, and random wrist counts (half of them opposite).
        let arm = Arm::new(Profile::rm101());
        let sim = Sim::new(arm.clone(), Box::new(default_world()));
        let mut r = Noise(71);
        let (mut level, mut not) = (0, 0);
        for case in 0..3000 {
            let Some((c, mut steps)) = near_the_box(&arm, &mut r) else {
                continue;
            };
            if case % 2 == 1 {
                let a = (r.next_f64() * 81.0) as i64 - 40;
                steps[3] = a;
                steps[4] = if r.next_f64() < 0.5 {
                    -a
                } else {
                    (r.next_f64() * 81.0) as i64 - 40
                };
            }
            if !sim.level(&c, &steps) {
                not += 1;
                continue;
            }
            level += 1;
            let n = ticks(&steps);
            let bearing = arm.pose(&c).bearing;
            for tick in 0..=n {
                let p = arm.pose(&c.apply(&interpolate(&steps, tick, n)));
                assert!(
                    p.roll == 0.0 && p.bearing == bearing,
                    "case {case}, step {tick}"
                );
            }
        }
        assert!(level > 1000 && not > 300, "{level} level, {not} not");
    }

    #[test]
    fn guarded_moves_near_the_box_stop_where_every_step_says() {
        // The stretches asked whole near the box (`Environment::steady`,
        // doubled and halved) against a world looked at every motor step:
        // the same outcome (stopped where, fired or not, which collision).
        use crate::machine::{Beam, Cond, Finger};
        let arm = Arm::new(Profile::rm101());
        let mut r = Noise(97);
        let conds = [
            None,
            Some(Cond::Blocked(Beam::Upper)),
            Some(Cond::Blocked(Beam::Lower)),
            Some(Cond::Not(Box::new(Cond::Blocked(Beam::Upper)))),
            Some(Cond::Touch(Finger::Left)),
            Some(Cond::Or(
                Box::new(Cond::Touch(Finger::Left)),
                Box::new(Cond::Touch(Finger::Right)),
            )),
        ];
        let mut seen = [0usize; 3];
        for case in 0..1500 {
            let Some((c, steps)) = near_the_box(&arm, &mut r) else {
                continue;
            };
            let cmd = StepCommand {
                speed: 1,
                steps,
                until: conds[case % conds.len()].clone(),
            };
            let mut fast = Sim::new(arm.clone(), Box::new(default_world()));
            let mut exact = Sim::new(arm.clone(), Box::new(Exact(default_world())));
            fast.set_counters(c);
            exact.set_counters(c);
            let (got, want) = (fast.step(&cmd), exact.step(&cmd));
            assert_eq!(
                (format!("{got:?}"), fast.counters()),
                (format!("{want:?}"), exact.counters()),
                "case {case}: {cmd:?} from {c:?}"
            );
            match want {
                Ok(StepResult { fired: true, .. }) => seen[0] += 1,
                Ok(_) => seen[1] += 1,
                Err(_) => seen[2] += 1,
            }
        }
        // Moves that stop on their condition, that end, that run into the box.
        assert!(seen.iter().all(|&n| n >= 50), "{seen:?}");
    }

    #[test]
    fn answers_of_another_world_or_arm_are_not_taken() {
        let arm = Arm::new(Profile::rm101());
        let mut learning = Sim::new(arm.clone(), Box::new(default_world()));
        learning.learn();
        follow(&mut learning, Steps::ZERO, &walk(7, 20));
        let answers = Rc::new(learning.clear().unwrap());
        let mut other = Sim::new(arm.clone(), Box::new(World::default()));
        assert!(!other.take_clear(&answers));
        // (A world's solids are made once, from its objects as they were.)
        let mut objects = default_world().objects;
        objects[0].distance_mm += 1.0;
        let moved = World::new(31.0, objects);
        let mut other = Sim::new(arm.clone(), Box::new(moved));
        assert!(!other.take_clear(&answers));
        let profile = Profile {
            default_speed: arm.profile.default_speed + 1,
            ..arm.profile.clone()
        };
        let mut other = Sim::new(Arm::new(profile), Box::new(default_world()));
        assert!(!other.take_clear(&answers));
        let mut empty = Sim::new(arm, Box::new(EmptyWorld::default()));
        assert!(!empty.take_clear(&answers));
    }
}
