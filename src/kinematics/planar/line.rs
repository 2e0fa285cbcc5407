//! Straight-line wrist moves by the paper's incremental method: horizontal
//! (3.5)-(3.9) and vertical (3.10)-(3.13). Each increment changes theta2 by
//! the differential estimate, quantised to whole shoulder steps, then solves
//! theta3 on the line for the new theta2 and quantises its change to whole
//! elbow steps (docs/method.md §4.4). The planner is an iterator: it streams
//! increments, so memory stays flat however long the move.
//!
//! Two paths give the same steps. The exact one is the method as written,
//! with libm's sin, cos, asin and acos ([`PaperLine::increment`]). The fast
//! one ([`PaperLine::fast_increment`]) needs no libm: the shoulder's and
//! elbow's sines and cosines are carried from the last increment, turned by
//! its steps (and read from the tables every `REFRESH` increments), the
//! forearm's come from them by the angle-sum formulas, and the new forearm
//! angle from a short series about the current one. Its values differ from the exact path's by a few units in
//! the last place; each rounding INT(v + 0.5) and each test it decides is
//! taken only when the value lies farther from the tie than a proven bound
//! on that difference (`Bounds`), and otherwise the increment is planned
//! the exact way. So every step is the exact path's, bit for bit.

use super::{ELBOW, Planar, SHOULDER, TrigEntry, TrigTable, limit_ok};
use crate::kinematics::line::{Axis, END_TOLERANCE_MM, Extent, Increment, LineSpec};
use crate::kinematics::{Joint, KinError, LinePlan, Steps, round_half_up};

/// Streams the increments of a line from a start pose.
pub struct PaperLine<'a> {
    arm: &'a Planar,
    spec: LineSpec,
    c: Steps,
    /// Trigonometry of the current (quantised) pose for the exact path, a
    /// function of the counters alone (`Trig::of`).
    at: Trig,
    /// Whether `at` is the current counters' (the fast path leaves it stale).
    at_fresh: bool,
    /// The fast path's tables and constants; `None` plans every increment
    /// the exact way (the oracle, or an arm without tables).
    fast: Option<Fast<'a>>,
    /// Increments the fast path handed to the exact one.
    fell_back: u64,
    /// The fast path's guess of the next shoulder change: the last one's.
    k2_guess: i64,
    done: u64,
    /// Upper bound on increments for `To`, so a line can never run forever.
    budget: u64,
    finished: bool,
    min_elbow: f64,
    min_forearm_sin: f64,
}

/// A pose's angles and the values the planner needs of them.
#[derive(Debug, Clone, Copy)]
struct Trig {
    t2: f64,
    t3: f64,
    /// sin and cos of the forearm angle theta2 - theta3.
    sf: f64,
    cf: f64,
    s3: f64,
    x: f64,
    z: f64,
}

impl Trig {
    fn new(arm: &Planar, t2: f64, t3: f64, s2: f64, c2: f64) -> Trig {
        // Remembered: the simulator asks this pose's forearm again.
        let (sf, cf) = crate::kinematics::sin_cos((t2 - t3).to_radians());
        Trig {
            t2,
            t3,
            sf,
            cf,
            // sin(theta3) = sin(theta2 - forearm): one trig call fewer per increment.
            s3: s2 * cf - c2 * sf,
            x: arm.l2() * c2 + arm.l3() * cf,
            z: arm.l2() * s2 + arm.l3() * sf,
        }
    }

    fn of(arm: &Planar, c: &Steps) -> Trig {
        let t2 = arm.shoulder_deg(c[SHOULDER]);
        let (s2, c2) = arm.shoulder_sin_cos(c[SHOULDER]);
        Trig::new(arm, t2, arm.theta3(t2, arm.elbow_deg(c[ELBOW])), s2, c2)
    }
}

impl Planar {
    /// Start planning a line from the counters `from`. Fails at once if the
    /// start is off the line or the spec is unusable.
    pub fn line_planner(&self, from: &Steps, spec: LineSpec) -> Result<PaperLine<'_>, KinError> {
        let mut line = self.line_planner_exact(from, spec)?;
        line.fast = Fast::new(self, &spec);
        Ok(line)
    }

    /// [`Planar::line_planner`] with every increment planned the exact way:
    /// the oracle the fast path is tested against.
    pub fn line_planner_exact(
        &self,
        from: &Steps,
        spec: LineSpec,
    ) -> Result<PaperLine<'_>, KinError> {
        let at = Trig::of(self, from);
        let budget = spec.budget_from(at.x, at.z, self.line_tolerance)?;
        Ok(PaperLine {
            arm: self,
            spec,
            c: *from,
            at,
            at_fresh: true,
            fast: None,
            fell_back: 0,
            k2_guess: 0,
            done: 0,
            budget,
            finished: false,
            min_elbow: self.min_elbow,
            min_forearm_sin: self.min_forearm.to_radians().sin(),
        })
    }
}

impl PaperLine<'_> {
    /// Increments so far that the fast path left to the exact one.
    pub fn fell_back(&self) -> u64 {
        self.fell_back
    }

    /// Plan one increment of nominal size `d` from the current counters.
    #[inline]
    fn increment(&self, d: f64) -> Result<(Increment, Trig), KinError> {
        let arm = self.arm;
        let n2 = self.c[SHOULDER];
        let Trig {
            t2, t3, sf, cf, s3, ..
        } = self.at;
        if t3 < self.min_elbow {
            return Err(KinError::ArmStraight {
                elbow: t3,
                min: self.min_elbow,
                forearm: t2 - t3,
            });
        }
        // (3.8) / (3.13): the differential change of theta2, in radians.
        let dt2 = match self.spec.axis {
            Axis::Horizontal => {
                if cf.abs() < self.min_forearm_sin {
                    return Err(KinError::Forearm {
                        what: "nearly vertical",
                        dir: "horizontally",
                        forearm: t2 - t3,
                    });
                }
                -cf * d / (arm.l2() * s3)
            }
            Axis::Vertical => {
                if sf.abs() < self.min_forearm_sin {
                    return Err(KinError::Forearm {
                        what: "level",
                        dir: "vertically",
                        forearm: t2 - t3,
                    });
                }
                -sf * d / (arm.l2() * s3)
            }
        };
        // (3.9): quantise the change to whole steps, INT(v + 0.5).
        let k2 = round_half_up(dt2.to_degrees() / arm.step_shoulder);
        let t2n = arm.shoulder_deg(n2 + k2);
        let (s2, c2) = arm.shoulder_sin_cos(n2 + k2);
        // (3.6)-(3.7) / (3.11)-(3.12): theta3 on the line, on the forearm's current branch.
        let fa_new = match self.spec.axis {
            Axis::Horizontal => {
                let st = (self.spec.at - arm.l2() * s2) / arm.l3();
                if !(-1.0..=1.0).contains(&st) {
                    return Err(self.out_of_reach(self.at.x, self.spec.at));
                }
                let a = st.asin();
                if cf >= 0.0 {
                    a
                } else {
                    std::f64::consts::PI - a
                }
            }
            Axis::Vertical => {
                let ct = (self.spec.at - arm.l2() * c2) / arm.l3();
                if !(-1.0..=1.0).contains(&ct) {
                    return Err(self.out_of_reach(self.spec.at, self.at.z));
                }
                let a = ct.acos();
                if sf <= 0.0 { -a } else { a }
            }
        };
        let t3_target = t2n - fa_new.to_degrees();
        // The elbow motor's angle now and on the line: theta3 itself, or
        // for a parallel linkage the forearm below the horizontal.
        let (e_now, e_target) = (arm.elbow_for(t2, t3), arm.elbow_for(t2n, t3_target));
        let k3 = round_half_up((e_target - e_now) / arm.step_elbow);
        // A positive M3 count lowers theta3.
        let (m2, m3) = (k2, -k3);
        let (s, counters, e_n, t3n) = self.command(m2, m3, t2n);
        if t3n < self.min_elbow {
            return Err(KinError::ArmStraight {
                elbow: t3n,
                min: self.min_elbow,
                forearm: t2 - t3,
            });
        }
        // A line never turns the waist: only the shoulder and elbow can leave their limits.
        for (joint, v, r) in [
            ("shoulder", t2n, arm.lim_shoulder),
            ("elbow", e_n, arm.lim_elbow),
        ] {
            if !r.contains(v) {
                return Err(KinError::JointLimit {
                    joint: Joint::named(joint),
                    value: v,
                    min: r.0,
                    max: r.1,
                });
            }
        }
        arm.check_wrist(&self.c, &s)?;
        Ok((
            Increment { steps: s, counters },
            Trig::new(arm, t2n, t3n, s2, c2),
        ))
    }

    /// The step command of an increment turning the shoulder by `m2` and the
    /// elbow by `m3` (the wrist following), the counters after it, and the
    /// elbow and forearm angles there: shared by the exact and fast paths.
    #[inline]
    fn command(&self, m2: i64, m3: i64, t2n: f64) -> (Steps, Steps, f64, f64) {
        let arm = self.arm;
        let (n2, n3) = (self.c[SHOULDER], self.c[ELBOW]);
        let w = arm.wrist_steps(&self.c, n2 + m2, n3 + m3);
        let s = self.steps_of(m2, m3, w);
        let counters = self.c.apply(&s);
        let e_n = arm.elbow_deg(counters[ELBOW]);
        (s, counters, e_n, arm.theta3(t2n, e_n))
    }

    /// The step command turning the shoulder by `m2`, the elbow by `m3` and
    /// the wrist's pitch part by `w`.
    #[inline]
    fn steps_of(&self, m2: i64, m3: i64, w: i64) -> Steps {
        let mut s = Steps::ZERO;
        s[SHOULDER] = m2;
        s[ELBOW] = m3;
        self.arm.wrist_command(&mut s, w, 0);
        s
    }

    fn out_of_reach(&self, x: f64, z: f64) -> KinError {
        let a = self.arm;
        KinError::OutOfReach {
            x,
            z,
            dist: x.hypot(z),
            min: (a.l2() - a.l3()).abs(),
            max: a.l2() + a.l3(),
        }
    }
}

impl Iterator for PaperLine<'_> {
    type Item = Result<Increment, KinError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.finished || self.done >= self.budget {
            return None;
        }
        if let Some(f) = &self.fast {
            if let Some((m2, m3, w)) = self.fast_one(f) {
                let steps = self.steps_of(m2, m3, w);
                self.c = self.c.apply(&steps);
                self.k2_guess = m2;
                self.at_fresh = false;
                self.done += 1;
                return Some(Ok(Increment {
                    steps,
                    counters: self.c,
                }));
            }
            self.fell_back += 1;
        }
        self.slow_next()
    }
}

impl LinePlan for PaperLine<'_> {
    fn counters(&self) -> Steps {
        self.c
    }

    /// As many increments as `next` would give, the fast ones in one loop
    /// (`PaperLine::fast_run`) and the others the exact way.
    fn fill(&mut self, out: &mut [Steps]) -> (usize, Option<KinError>) {
        let mut n = 0;
        while n < out.len() {
            n += self.fast_run(&mut out[n..]);
            // Full, or at the line's end: `next` would stop here too.
            if n == out.len() || self.finished || self.done >= self.budget {
                break;
            }
            // The fast way declined this increment: as in `next`.
            if self.fast.is_some() {
                self.fell_back += 1;
            }
            match self.slow_next() {
                Some(Ok(inc)) => {
                    out[n] = inc.steps;
                    n += 1;
                }
                Some(Err(e)) => return (n, Some(e)),
                None => break,
            }
        }
        (n, None)
    }
}

impl PaperLine<'_> {
    /// The fast increments from the current counters into `out`, until it
    /// is full, the line's budget is spent or the fast way declines one:
    /// how many. The counters and the guess are carried in locals, so
    /// nothing but the steps is written per increment.
    fn fast_run(&mut self, out: &mut [Steps]) -> usize {
        let Some(f) = &self.fast else {
            return 0;
        };
        // The axis and the elbow's reference as constants: no tests of them
        // per increment.
        match (self.spec.axis, f.relative) {
            (Axis::Horizontal, true) => self.fast_run_as::<true, true>(out),
            (Axis::Horizontal, false) => self.fast_run_as::<true, false>(out),
            (Axis::Vertical, true) => self.fast_run_as::<false, true>(out),
            (Axis::Vertical, false) => self.fast_run_as::<false, false>(out),
        }
    }

    /// [`PaperLine::fast_run`] for a horizontal line (`H`) or a vertical
    /// one, of an arm whose theta3 is the elbow motor's angle (`REL`) or not.
    fn fast_run_as<const H: bool, const REL: bool>(&mut self, out: &mut [Steps]) -> usize {
        let Some(f) = &self.fast else {
            return 0;
        };
        if self.finished {
            return 0;
        }
        let left = self.budget.saturating_sub(self.done);
        let room = out.len().min(usize::try_from(left).unwrap_or(usize::MAX));
        let Some(mut now) = Carried::of::<REL>(self.arm, f, &self.c) else {
            return 0;
        };
        let mut g = self.k2_guess;
        // The wrist's pitch parts summed: its counters are linear in them.
        let mut wrist = 0;
        let mut n = 0;
        // The sines read from the tables every `REFRESH` increments and
        // turned between (the bounds); outside the inner loop, whose
        // registers then hold across it.
        'run: for chunk in out[..room].chunks_mut(REFRESH) {
            if n > 0 {
                let (Some(shoulder), Some(elbow)) = (f.shoulder_at(now.n2), f.elbow_at(now.n3))
                else {
                    break;
                };
                ((now.s2, now.c2), (now.se, now.ce)) = (shoulder, elbow);
            }
            for o in chunk {
                let Some(((m2, m3, w), next)) = self.fast_next::<H, REL>(f, &now, g) else {
                    break 'run;
                };
                *o = self.steps_of(m2, m3, w);
                g = m2;
                wrist += w;
                now = next;
                n += 1;
            }
        }
        if n > 0 {
            let moved = self.steps_of(now.n2 - self.c[SHOULDER], now.n3 - self.c[ELBOW], wrist);
            self.c = self.c.apply(&moved);
            self.k2_guess = g;
            self.done += n as u64;
            self.at_fresh = false;
        }
        n
    }

    /// The next increment the fast way, for `next`. Inlined: returned
    /// from a call, the counts went through memory, stored one by one and
    /// loaded two at a time, which the processor cannot forward from the
    /// stores, and that wait was on the chain from one increment to the
    /// next (docs/performance.md, "Seventh round").
    #[inline(always)]
    fn fast_one(&self, f: &Fast) -> Option<(i64, i64, i64)> {
        #[inline(always)]
        fn one<const H: bool, const REL: bool>(l: &PaperLine, f: &Fast) -> Option<(i64, i64, i64)> {
            let now = Carried::of::<REL>(l.arm, f, &l.c)?;
            Some(l.fast_next::<H, REL>(f, &now, l.k2_guess)?.0)
        }
        match (self.spec.axis, f.relative) {
            (Axis::Horizontal, true) => one::<true, true>(self, f),
            (Axis::Horizontal, false) => one::<true, false>(self, f),
            (Axis::Vertical, true) => one::<false, true>(self, f),
            (Axis::Vertical, false) => one::<false, false>(self, f),
        }
    }

    /// The next increment the exact way. Not inlined: the fast path's
    /// `next` then saves and restores only the registers it uses.
    #[inline(never)]
    fn slow_next(&mut self) -> Option<Result<Increment, KinError>> {
        if !self.at_fresh {
            self.at = Trig::of(self.arm, &self.c);
            self.at_fresh = true;
        }
        self.exact_next()
    }

    /// The next increment the exact way, from `at` (fresh).
    fn exact_next(&mut self) -> Option<Result<Increment, KinError>> {
        let d = match self.spec.extent {
            Extent::Count(_) | Extent::Edge => self.spec.d,
            Extent::To(t) => {
                let cur = match self.spec.axis {
                    Axis::Horizontal => self.at.x,
                    Axis::Vertical => self.at.z,
                };
                let rem = t - cur;
                if rem.abs() <= END_TOLERANCE_MM || rem.signum() != self.spec.d.signum() {
                    self.finished = true;
                    return None;
                }
                rem.signum() * rem.abs().min(self.spec.d.abs())
            }
        };
        let mut d = d;
        // A `To` line never ends past its end: an increment that would overshoot
        // by more than the tolerance is shortened by the overshoot and planned again.
        let mut tries = 0;
        let planned = loop {
            match self.increment(d) {
                Ok((inc, at)) => {
                    let over = match self.spec.extent {
                        Extent::To(t) => {
                            let moved = match self.spec.axis {
                                Axis::Horizontal => at.x,
                                Axis::Vertical => at.z,
                            };
                            (moved - t) * self.spec.d.signum()
                        }
                        Extent::Count(_) | Extent::Edge => 0.0,
                    };
                    if over <= END_TOLERANCE_MM {
                        break Ok((inc, at));
                    }
                    tries += 1;
                    let shorter = d - over * d.signum();
                    if tries > 4 || shorter * d <= 0.0 {
                        self.finished = true;
                        return None;
                    }
                    d = shorter;
                }
                Err(e) => break Err(e),
            }
        };
        match planned {
            Ok((inc, at)) => {
                if inc.steps[SHOULDER] == 0 && inc.steps[ELBOW] == 0 {
                    self.finished = true;
                    // In a `To` line a tiny last remainder just ends the line.
                    return match self.spec.extent {
                        Extent::To(_) if d.abs() < self.spec.d.abs() => None,
                        _ => Some(Err(KinError::NoProgress { d })),
                    };
                }
                self.c = inc.counters;
                self.at = at;
                self.done += 1;
                Some(Ok(inc))
            }
            Err(e) => {
                self.finished = true;
                Some(Err(e))
            }
        }
    }
}

/// Smallest |sine| or |cosine| the fast path divides by or takes a branch
/// on (the forearm's leading term in (3.8) or (3.13), sin theta3, the new
/// forearm's cosine or sine on the line); below it, the exact way.
const FLOOR: f64 = 1.0 / 32.0;
/// Largest |sin| of the forearm's turn in one increment the series covers
/// (about 9 mm of a 150 mm forearm); beyond it, the exact way.
const TURN_MAX: f64 = 1.0 / 16.0;
/// Below this |sin| of the turn the series' first two terms suffice.
const TURN_SHORT: f64 = 1.0 / 128.0;

/// Increments a carried sine is turned before it is read from the tables
/// again: the carried error grows by a turn's rounding each time (the
/// bounds), and a line reads two table entries every `REFRESH` increments
/// instead of two every increment (libm's `sin_cos` when not made yet).
const REFRESH: usize = 32;

// The bounds (u = 2^-53; every angle within ±360°, and the homes, as
// `Fast::new` asks, so a forearm angle within ±720°). The true angle of
// counter n is A(n) = home + n step (reals, of the floats home and step);
// `shoulder_deg(n)` lies within 1 080u degrees of it.
// - A table's sine or cosine (libm's, 1 ulp, of the float radians of the
//   float degrees) is within 4.5e-15 of the true one of A(n); the exact
//   path's values are these, and its angle-sums (sin theta3, the forearm)
//   within 2.5e-14 of the true ones.
// - The fast path carries the shoulder's and the elbow motor's sine and
//   cosine from one increment to the next by turning them (`turned`) by a
//   turn table's entry: k steps (libm's, within u of its float radians,
//   which lie within 3u|k step| <= 3u of k step's, |k step| <= 1 rad,
//   `Planar::turn_tables`). A(n + k) - A(n) is k step exactly, so a turn
//   adds at most its products' and sum's rounding (2.5u a value) and the
//   entry's error (5.7u): the pair's error (2-norm) grows by at most
//   1.42e-15 a turn, and the computed rotation's norm is within 8u of 1.
//   Every value is read from the tables again after `REFRESH` turns, and
//   the second half's new shoulder is one turn more: every carried sine or
//   cosine is within D = 6.4e-15 + 32 × 1.42e-15 <= 6e-14 of the true one,
//   within 6.5e-14 of the exact path's.
// - The forearm's by the angle-sum of carried values: within 2√2 D + 3√2 u
//   <= 1.71e-13 of the true one; so the two paths' forearm sines and
//   cosines and sin theta3 differ by E = 2e-13 at most.
// - (3.8)/(3.13)'s shoulder change v = lead d/(L2 sin theta3) in steps:
//   with |lead| and |sin theta3| >= FLOOR its relative difference is at
//   most 2 × 32 E + 12u <= 1.3e-11. Margin 1e-9 |v| + 1e-9 (the absolute
//   part for v + 0.5's rounding): 77 times the bound.
// - The new forearm angle: st (times 1/L3, not over L3) within r 6.5e-14
//   + 3u of the exact path's, r = L2/L3 (the carried new shoulder's sine),
//   so |st| < 1 there too when 1 - st² >= FLOOR²; its cosine on the line
//   sqrt(1 - st²) (>= FLOOR) within 32 times that + 17u; the turn's sine
//   st c0 - cn s0 within 33 (r 6.5e-14 + 3u) + 2E + 20u <= r 2.2e-12 +
//   4.2e-13; the series within 1e-16 of asin, whose slope is <= 1.002
//   here; the current angle's float radians within 4.2e-15 of it; the
//   sum's rounding and 2π's 2e-15: within r 2.21e-12 + 4.3e-13 rad = r
//   1.27e-10 + 2.5e-11 degrees of the true angle, libm's asin, acos and π -
//   a within 1e-15. The elbow's change in steps w then differs by at most
//   (r 1.27e-10 + 2.6e-11)/|step| + 3u|w| (with the degrees, the sum and
//   the differences of values within 720° rounding in each path, 8 × 720u,
//   and the step's reciprocal). Margin (4e-9 + r 1.5e-8)/|step| +
//   1e-12|w|: over 100 times the bound.
// - The forearm test |lead| < sin(min_forearm): decided 1e-11 (50 E) away.
// - A place L2 c2 + L3 cf (`to` lines, from carried values) within
//   L2 6.5e-14 + E L3 + 4u(L2 + L3) <= 2.1e-13 (L2 + L3); margin 1e-11
//   (L2 + L3) + 4u |end| (the remainder's rounding): 47 times.

/// The shoulder rounding's margin: absolute, and relative to |v|.
const MARGIN_V_ABS: f64 = 1e-9;
const MARGIN_V_REL: f64 = 1e-9;
/// The elbow rounding's margin: degrees, and degrees for each L2/L3 (the
/// carried shoulder's error through st), over the step; and relative to |w|.
const MARGIN_W_DEG: f64 = 4e-9;
const MARGIN_W_ST: f64 = 1.5e-8;
const MARGIN_W_REL: f64 = 1e-12;
/// The forearm test's margin.
const MARGIN_TEST: f64 = 1e-11;

/// What the fast path needs, fixed for a line.
struct Fast<'a> {
    /// The arm, for the angle of an entry to make.
    arm: &'a Planar,
    shoulder_first: i64,
    /// The tables: an entry not made yet is made as it is read, so a line
    /// makes just the entries at the counters where it reads them (its
    /// start, and every `REFRESH` increments).
    shoulder: &'a TrigTable,
    elbow_first: i64,
    elbow: &'a TrigTable,
    /// The turn tables (`Planar::turn_tables`): sin and cos of a turn by k
    /// shoulder steps (k from `shoulder_turn_first`) and by k elbow counts.
    shoulder_turn_first: i64,
    shoulder_turn: &'a [TrigEntry],
    elbow_turn_first: i64,
    elbow_turn: &'a [TrigEntry],
    /// theta3 is the elbow motor's angle (else the motor holds the forearm
    /// below the horizontal, a parallel linkage).
    relative: bool,
    /// The shoulder's change in steps is lead × `k_v` / sin theta3.
    k_v: f64,
    /// |lead| below this: the exact way (the forearm test, or `FLOOR`).
    lead_min: f64,
    /// The elbow rounding's absolute margin, steps.
    margin_w: f64,
    /// Its part relative to |w| (`MARGIN_W_REL`; a field so that a test
    /// can make the bound too tight).
    margin_w_rel: f64,
    /// 1/L3 and 1/the elbow's step: multiplying is shorter than dividing,
    /// and the bounds allow for the extra rounding.
    inv_l3: f64,
    inv_step_elbow: f64,
    /// A place's margin, mm.
    margin_place: f64,
    /// The counters after an increment at which the exact path's limit
    /// tests pass, as ranges (`counters_where`): the shoulder's limits, the
    /// elbow motor's (and, theta3 being its angle, the elbow's floor), and
    /// the wrist's pitch count's.
    shoulder_ok: (i64, i64),
    elbow_ok: (i64, i64),
    pitch_ok: (i64, i64),
    /// The wrist has a differential's pitch: its count grows by `kp` per
    /// step of its pitch part.
    differential: bool,
    kp: i64,
}

/// Whether `n` lies in the range `r`.
#[inline]
fn within(n: i64, r: (i64, i64)) -> bool {
    n >= r.0 && n <= r.1
}

/// A range of counters within `first..=last` at every one of which `ok`
/// holds, from estimates `a` and `b` of its ends: each end moved inward
/// until `ok` holds there (at most 64 counters). `ok` must hold on a range
/// (a monotone function of the counter tested against an interval): then
/// it holds between two counters where it holds. Where the estimates are
/// too far out, empty (every increment the exact way); where they are
/// inside, shorter (the same). Either way every counter in it passes.
fn counters_where(a: f64, b: f64, first: i64, last: i64, ok: impl Fn(i64) -> bool) -> (i64, i64) {
    let mut lo = (a.min(b).floor() as i64).saturating_sub(1).max(first);
    let mut hi = (a.max(b).ceil() as i64).saturating_add(1).min(last);
    for _ in 0..64 {
        if lo > hi || ok(lo) {
            break;
        }
        lo += 1;
    }
    for _ in 0..64 {
        if hi < lo || ok(hi) {
            break;
        }
        hi -= 1;
    }
    if lo <= hi && ok(lo) && ok(hi) {
        (lo, hi)
    } else {
        (1, 0)
    }
}

impl<'a> Fast<'a> {
    /// The fast path for a line of this arm, where its tables exist and the
    /// bounds hold.
    fn new(arm: &'a Planar, spec: &LineSpec) -> Option<Fast<'a>> {
        let (shoulder_first, shoulder) = arm.shoulder_table();
        let (elbow_first, elbow) = arm.elbow_table();
        let (shoulder_turn_first, shoulder_turn, elbow_turn_first, elbow_turn) = arm.turn_tables();
        let within = |r: crate::profile::Range| r.0.abs() <= 360.0 && r.1.abs() <= 360.0;
        const BELOW: f64 = (1u64 << 50) as f64;
        let k_v = -spec.d * (180.0 / std::f64::consts::PI) / (arm.l2() * arm.step_shoulder);
        let margin_w =
            (MARGIN_W_DEG + MARGIN_W_ST * (arm.l2() / arm.l3()).abs()) / arm.step_elbow.abs();
        let margin_place = 1e-11 * (arm.l2().abs() + arm.l3().abs());
        let usable = !shoulder.is_empty()
            && !elbow.is_empty()
            && within(arm.lim_shoulder)
            && within(arm.lim_elbow)
            // The homes too, so that every angle at a counter is within
            // 1 080 u of home + n step (the bounds).
            && arm.home_shoulder.abs() <= 360.0
            && arm.home_elbow.abs() <= 360.0
            && k_v.is_finite()
            && margin_w.is_finite()
            && (1.0 / arm.l3()).is_finite()
            && margin_place.is_finite()
            // The roundings' values stay below 2^50 (`round_checked`,
            // `round_half_up_near`): the shoulder's |v| <= |k_v| / FLOOR,
            // and the angles' differences lie within 4 000 degrees (the
            // limits' 360 each and the home's forearm).
            && 64.0 * k_v.abs() < BELOW
            && 4000.0 / arm.step_elbow.abs() < BELOW
            && (4000.0 + arm.forearm_at(0, 0).abs()) / arm.step_wrist.abs() < BELOW;
        let table_end = |first: i64, t: &TrigTable| first.saturating_add(t.len() as i64 - 1);
        let (h, r) = (arm.home_shoulder, arm.lim_shoulder);
        let shoulder_ok = counters_where(
            (r.0 - h) / arm.step_shoulder,
            (r.1 - h) / arm.step_shoulder,
            shoulder_first,
            table_end(shoulder_first, shoulder),
            |n| arm.lim_shoulder.contains(arm.shoulder_deg(n)),
        );
        let relative = arm.elbow_ref == crate::profile::ElbowReference::Relative;
        let (h, r) = (arm.home_elbow, arm.lim_elbow);
        let low = if relative {
            r.0.max(arm.min_elbow)
        } else {
            r.0
        };
        let elbow_ok = counters_where(
            (h - low) / arm.step_elbow,
            (h - r.1) / arm.step_elbow,
            elbow_first,
            table_end(elbow_first, elbow),
            |n| {
                let e = arm.elbow_deg(n);
                arm.lim_elbow.contains(e) && !(relative && e < arm.min_elbow)
            },
        );
        let differential = arm.wrist == crate::profile::WristDrive::Differential;
        let (sw, r) = (arm.step_wrist, arm.lim_wrist);
        let pitch_ok = counters_where(
            2.0 * r.0 / sw,
            2.0 * r.1 / sw,
            i64::MIN / 4,
            i64::MAX / 4,
            // As `Planar::check_wrist` tests it.
            |p| limit_ok(p as f64 / 2.0 * sw, r),
        );
        usable.then(|| Fast {
            arm,
            shoulder_ok,
            elbow_ok,
            pitch_ok,
            differential,
            kp: arm.dir_a * arm.dir_a + arm.dir_b * arm.dir_b,
            shoulder_first,
            shoulder,
            elbow_first,
            elbow,
            shoulder_turn_first,
            shoulder_turn,
            elbow_turn_first,
            elbow_turn,
            relative,
            k_v,
            lead_min: (arm.min_forearm.to_radians().sin() + MARGIN_TEST).max(FLOOR),
            margin_w,
            margin_w_rel: MARGIN_W_REL,
            margin_place,
            inv_l3: 1.0 / arm.l3(),
            inv_step_elbow: 1.0 / arm.step_elbow,
        })
    }

    /// The shoulder's sine and cosine at counter `n`, made if not yet;
    /// `None` past the table. Out of line: a line reads the angle tables
    /// every `REFRESH` increments, and the chunked tables' lookup inlined
    /// in the loop made every increment dearer (22 instructions).
    #[inline(never)]
    fn shoulder_at(&self, n: i64) -> Option<(f64, f64)> {
        let i = usize::try_from(n.wrapping_sub(self.shoulder_first)).ok()?;
        let e = self.shoulder.get(i)?;
        Some(e.made_fast(|| self.arm.shoulder_deg(n)))
    }

    /// The elbow motor's angle's, as [`Fast::shoulder_at`].
    #[inline(never)]
    fn elbow_at(&self, n: i64) -> Option<(f64, f64)> {
        let i = usize::try_from(n.wrapping_sub(self.elbow_first)).ok()?;
        let e = self.elbow.get(i)?;
        Some(e.made_fast(|| self.arm.elbow_deg(n)))
    }

    /// sin and cos after turning `(s, c)` by `k` shoulder steps, from the
    /// turn table; beyond it, the shoulder's table at `n`, the counter
    /// reached. `None` past that table.
    #[inline(always)]
    fn shoulder_turned(&self, sc: (f64, f64), k: i64, n: i64) -> Option<(f64, f64)> {
        match entry(self.shoulder_turn_first, self.shoulder_turn, k) {
            Some(e) => Some(turned(
                sc,
                e.made_fast(|| k as f64 * self.arm.step_shoulder),
            )),
            None => self.shoulder_at(n),
        }
    }

    /// The elbow motor angle's, as [`Fast::shoulder_turned`], for `k`
    /// elbow counts (a positive count lowers the angle).
    #[inline(always)]
    fn elbow_turned(&self, sc: (f64, f64), k: i64, n: i64) -> Option<(f64, f64)> {
        match entry(self.elbow_turn_first, self.elbow_turn, k) {
            Some(e) => Some(turned(
                sc,
                e.made_fast(|| -(k as f64) * self.arm.step_elbow),
            )),
            None => self.elbow_at(n),
        }
    }

    /// sin and cos of the forearm's angle (theta2 - theta3), and sin
    /// theta3, from the shoulder's and the elbow motor's sines and cosines.
    #[inline(always)]
    fn forearm<const REL: bool>(s2: f64, c2: f64, se: f64, ce: f64) -> [f64; 3] {
        if REL {
            [s2 * ce - c2 * se, c2 * ce + s2 * se, se]
        } else {
            [-se, ce, s2 * ce + c2 * se]
        }
    }

    /// sin and cos of the shoulder angle and of the forearm's (theta2 -
    /// theta3), and sin theta3, at counters, from the tables.
    #[cfg(test)]
    fn trig(&self, n2: i64, n3: i64) -> Option<[f64; 5]> {
        let (s2, c2) = self.shoulder_at(n2)?;
        let (se, ce) = self.elbow_at(n3)?;
        Some(if self.relative {
            // The forearm at theta2 - e, theta3 = e.
            [s2, c2, s2 * ce - c2 * se, c2 * ce + s2 * se, se]
        } else {
            // The forearm at -e, theta3 = theta2 + e.
            [s2, c2, -se, ce, s2 * ce + c2 * se]
        })
    }
}

/// The entry of counter (or turn) `n` in a table starting at `first`.
#[inline(always)]
fn entry(first: i64, table: &[TrigEntry], n: i64) -> Option<&TrigEntry> {
    let i = usize::try_from(n.wrapping_sub(first)).ok();
    i.and_then(|i| table.get(i))
}

/// `(s, c)`, a sine and cosine, turned by the angle whose sine and cosine
/// are `(sk, ck)`: the angle-sum formulas.
#[inline(always)]
fn turned((s, c): (f64, f64), (sk, ck): (f64, f64)) -> (f64, f64) {
    (s * ck + c * sk, c * ck - s * sk)
}

/// INT(v + 0.5), as [`round_half_up`] gives it, when `v` lies more than
/// `margin` from the tie: then every value within `margin` of `v` rounds
/// the same way. For |v| below 2^50 or NaN (`Fast::new` makes sure the
/// fast path's values are).
#[inline]
fn round_checked(v: f64, margin: f64) -> Option<i64> {
    // 1.5 × 2^52: below 2^51 in size, v + SHIFT lies where the floats are
    // the integers, so the sum is v rounded to the nearest integer k (plus
    // SHIFT), its bits count k, and v - k is exact. Away from the tie, k is
    // also INT(v + 0.5). (`f64::round` is a libm call on plain x86-64.)
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let t = v + SHIFT;
    let off = (v - (t - SHIFT)).abs();
    let k = (t.to_bits() as i64).wrapping_sub(SHIFT.to_bits() as i64);
    // NaN fails the test.
    (off < 0.5 - margin).then_some(k)
}

/// [`round_half_up`] of a value below 2^50 in size (the fast path's wrist
/// change, `Fast::new`): floor(v + 0.5) by the same 2^52 shift, without
/// the saturating conversion's tests.
#[inline(always)]
fn round_half_up_near(v: f64) -> i64 {
    const SHIFT: f64 = 6_755_399_441_055_744.0;
    let t = v + 0.5;
    let r = t + SHIFT;
    // The nearest integer to t, and as a float (exact).
    let k = (r.to_bits() as i64).wrapping_sub(SHIFT.to_bits() as i64);
    if r - SHIFT > t { k - 1 } else { k }
}

/// asin(x) for |x| <= `TURN_MAX`, by its series: every term is positive
/// and the next left out, over 1 - x², bounds the rest (5/112 x^7 <= 8e-17
/// at 1/128; 231/13312 x^13 <= 4e-18 at 1/16). Hand-written: a library
/// asin is the libm call this path exists to avoid.
#[inline]
fn asin_small(x: f64) -> f64 {
    let x2 = x * x;
    let p = if x.abs() <= TURN_SHORT {
        1.0 / 6.0 + x2 * (3.0 / 40.0)
    } else {
        1.0 / 6.0
            + x2 * (3.0 / 40.0 + x2 * (5.0 / 112.0 + x2 * (35.0 / 1152.0 + x2 * (63.0 / 2816.0))))
    };
    x + x * x2 * p
}

impl PaperLine<'_> {
    /// The next increment the fast way, or `None` to plan it the exact way:
    /// an error, a value too near its tie, a `to` line's end.
    #[inline(always)]
    fn fast_next<const H: bool, const REL: bool>(
        &self,
        f: &Fast,
        now: &Carried,
        g: i64,
    ) -> Option<((i64, i64, i64), Carried)> {
        let Extent::To(t) = self.spec.extent else {
            return self.fast_increment::<H, REL>(f, now, g);
        };
        // Only in the line's middle, where the exact path plans a whole
        // increment and cannot overshoot; it shortens the last ones itself.
        let d = self.spec.d;
        let m = f.margin_place + 2.0 * f64::EPSILON * t.abs();
        let rem = t - self.fast_moving::<REL>(now);
        if rem.is_nan()
            || rem.abs() <= d.abs().max(END_TOLERANCE_MM) + m
            || rem.signum() != d.signum()
        {
            return None;
        }
        let inc = self.fast_increment::<H, REL>(f, now, g)?;
        let over = (self.fast_moving::<REL>(&inc.1) - t) * d.signum();
        (over < END_TOLERANCE_MM - m).then_some(inc)
    }

    /// The moving coordinate at a carried pose, from its sines.
    #[inline]
    fn fast_moving<const REL: bool>(&self, at: &Carried) -> f64 {
        let [sf, cf, _] = Fast::forearm::<REL>(at.s2, at.c2, at.se, at.ce);
        let arm = self.arm;
        match self.spec.axis {
            Axis::Horizontal => arm.l2() * at.c2 + arm.l3() * cf,
            Axis::Vertical => arm.l2() * at.s2 + arm.l3() * sf,
        }
    }

    /// [`PaperLine::increment`] of the nominal size without libm: the same
    /// increment's shoulder, elbow and wrist pitch steps, or `None` where the
    /// exact path must decide.
    ///
    /// The increment has two halves: the shoulder's change k2 (the division
    /// of (3.8)/(3.13) and its rounding) and the elbow's on the line at the
    /// shoulder's new counter (a square root, the series, a second
    /// rounding). The second needs the first's k2, and the next increment
    /// needs both, so done in order they are one chain of dependent
    /// operations, and its latency, not the instruction count, sets the
    /// pace. So the second half is planned first with k2 guessed to be the
    /// last increment's (`k2_guess`: on a line of many small increments k2
    /// seldom changes), beside the first half rather than after it, and the
    /// guess is checked once k2 is known: a miss plans the second half
    /// again with the true k2. Either way the steps are those of the true
    /// k2; the guess only decides which work the processor can overlap.
    #[inline(always)]
    fn fast_increment<const H: bool, const REL: bool>(
        &self,
        f: &Fast,
        now: &Carried,
        g: i64,
    ) -> Option<((i64, i64, i64), Carried)> {
        use std::f64::consts::{FRAC_PI_2, PI, TAU};
        let arm = self.arm;
        let Carried {
            n2,
            n3,
            t2,
            t3,
            s2,
            c2,
            se,
            ce,
            pitch,
        } = *now;
        let [sf, cf, s3] = Fast::forearm::<REL>(s2, c2, se, ce);
        let lead = if H { cf } else { sf };
        if t3 < self.min_elbow || s3.abs() < FLOOR || lead.abs() < f.lead_min {
            return None;
        }
        // The exact path's branch of the new forearm angle (the side the
        // forearm is on): `lo` starts its range, and the current angle is
        // brought within a radian of it (the new one lies within a turn).
        let lo = match (H, if H { cf >= 0.0 } else { sf > 0.0 }) {
            (true, true) => -FRAC_PI_2,
            (true, false) => FRAC_PI_2,
            (false, true) => 0.0,
            (false, false) => -PI,
        };
        let mut fa0 = (t2 - t3).to_radians();
        while fa0 < lo - 1.0 {
            fa0 += TAU;
        }
        while fa0 > lo + PI + 1.0 {
            fa0 -= TAU;
        }
        let here = Now {
            s2,
            c2,
            sf,
            cf,
            fa0,
            lo,
            e_now: elbow_for::<REL>(t2, t3),
        };
        // The second half on the guess, then the first half.
        let guessed = self.fast_elbow::<H, REL>(f, &here, n2, g);
        // (3.8) / (3.13) in steps, and (3.9).
        let v = lead * f.k_v / s3;
        let k2 = round_checked(v, MARGIN_V_ABS + MARGIN_V_REL * v.abs())?;
        // On a hit every value below is the guess's (`g`, not `k2`), so
        // nothing after waits for the division.
        let (m2, e) = if k2 == g {
            (g, guessed?)
        } else {
            (k2, self.fast_elbow::<H, REL>(f, &here, n2, k2)?)
        };
        // From here as the exact path (`PaperLine::command`), the limit
        // tests on the counters (`Fast::new`). A positive M3 count lowers theta3.
        let m3 = -e.k3;
        if m2 == 0 && m3 == 0 {
            return None;
        }
        let (n2n, n3n) = (n2 + m2, n3 + m3);
        if !(within(n2n, f.shoulder_ok) && within(n3n, f.elbow_ok)) {
            return None;
        }
        let t3n = theta3::<REL>(e.t2n, arm.elbow_deg(n3n));
        if !REL && t3n < self.min_elbow {
            return None;
        }
        let (w, pitch) = if f.differential {
            let w = arm.wrist_with(pitch, t2 - t3, e.t2n - t3n, round_half_up_near);
            let p = pitch + f.kp * w;
            if !within(p, f.pitch_ok) {
                return None;
            }
            (w, p)
        } else {
            (0, pitch)
        };
        // The next pose's values: the angles by the expressions
        // `Carried::of` uses, the sines turned from these (`fast_run_as`
        // reads them from the tables again every `REFRESH` increments).
        let (se, ce) = f.elbow_turned((se, ce), m3, n3n)?;
        let next = Carried {
            n2: n2n,
            n3: n3n,
            t2: e.t2n,
            t3: t3n,
            s2: e.s2,
            c2: e.c2,
            se,
            ce,
            pitch,
        };
        Some(((m2, m3, w), next))
    }

    /// The second half of [`PaperLine::fast_increment`] for a shoulder
    /// change `k2` from counter `n2`: the shoulder's new angle, its sine
    /// and cosine, and the elbow's change on the line there (in the exact
    /// path's `k3`), or `None` for the exact way.
    #[inline(always)]
    fn fast_elbow<const H: bool, const REL: bool>(
        &self,
        f: &Fast,
        now: &Now,
        n2: i64,
        k2: i64,
    ) -> Option<Elbow> {
        use std::f64::consts::PI;
        let arm = self.arm;
        let n2n = n2.wrapping_add(k2);
        let t2n = arm.shoulder_deg(n2n);
        let (s2, c2) = f.shoulder_turned((now.s2, now.c2), k2, n2n)?;
        let Now { sf, cf, .. } = *now;
        // The new forearm angle on the line, as the current one plus a turn
        // whose sine is the angle-difference formula's.
        let (turn_sin, turn_cos) = if H {
            let st = (self.spec.at - arm.l2() * s2) * f.inv_l3;
            let q = 1.0 - st * st;
            if q.is_nan() || q < FLOOR * FLOOR {
                return None;
            }
            let cn = q.sqrt().copysign(cf);
            (st * cf - cn * sf, cn * cf + st * sf)
        } else {
            let ct = (self.spec.at - arm.l2() * c2) * f.inv_l3;
            let q = 1.0 - ct * ct;
            if q.is_nan() || q < FLOOR * FLOOR {
                return None;
            }
            let sn = q.sqrt().copysign(sf);
            (sn * cf - ct * sf, ct * cf + sn * sf)
        };
        if !(turn_sin.abs() <= TURN_MAX && turn_cos > 0.0) {
            return None;
        }
        let fa_new = now.fa0 + asin_small(turn_sin);
        if !(fa_new > now.lo && fa_new < now.lo + PI) {
            return None;
        }
        let t3_target = t2n - fa_new.to_degrees();
        let w = (elbow_for::<REL>(t2n, t3_target) - now.e_now) * f.inv_step_elbow;
        let k3 = round_checked(w, f.margin_w + f.margin_w_rel * w.abs())?;
        Some(Elbow { t2n, s2, c2, k3 })
    }
}

/// theta3 from the shoulder's and the elbow motor's angles, as
/// [`Planar::theta3`] gives it for an arm whose theta3 is the elbow
/// motor's angle (`REL`) or not.
#[inline(always)]
fn theta3<const REL: bool>(shoulder: f64, elbow: f64) -> f64 {
    if REL { elbow } else { shoulder + elbow }
}

/// The elbow motor's angle for theta3, as [`Planar::elbow_for`].
#[inline(always)]
fn elbow_for<const REL: bool>(shoulder: f64, theta3: f64) -> f64 {
    if REL { theta3 } else { theta3 - shoulder }
}

/// What the fast path carries from one increment to the next: the
/// counters it reads and the values of them that the exact path computes
/// (by the same expressions, so the same bits).
#[derive(Clone, Copy)]
struct Carried {
    n2: i64,
    n3: i64,
    /// The differential's pitch count (`Planar::pitch_counts`).
    pitch: i64,
    /// The shoulder's angle and theta3.
    t2: f64,
    t3: f64,
    /// sin and cos of the shoulder's angle and of the elbow motor's: the
    /// tables', or turned from them (fewer than `REFRESH` times).
    s2: f64,
    c2: f64,
    se: f64,
    ce: f64,
}

impl Carried {
    #[inline(always)]
    fn of<const REL: bool>(arm: &Planar, f: &Fast, c: &Steps) -> Option<Carried> {
        let (n2, n3) = (c[SHOULDER], c[ELBOW]);
        let t2 = arm.shoulder_deg(n2);
        let (s2, c2) = f.shoulder_at(n2)?;
        let (se, ce) = f.elbow_at(n3)?;
        Some(Carried {
            n2,
            n3,
            pitch: arm.pitch_counts(c),
            t2,
            t3: theta3::<REL>(t2, arm.elbow_deg(n3)),
            s2,
            c2,
            se,
            ce,
        })
    }
}

/// The second half's answer: the shoulder's new angle, its sine and
/// cosine, and the elbow's change.
#[derive(Clone, Copy)]
struct Elbow {
    t2n: f64,
    s2: f64,
    c2: f64,
    k3: i64,
}

/// The current pose's values both halves of an increment use.
#[derive(Clone, Copy)]
struct Now {
    /// sin and cos of the shoulder angle (carried).
    s2: f64,
    c2: f64,
    /// sin and cos of the forearm angle (from the carried sines).
    sf: f64,
    cf: f64,
    /// The forearm angle, radians, within a radian of `lo`.
    fa0: f64,
    /// Where the exact path's branch of the new forearm angle starts.
    lo: f64,
    /// The elbow motor's angle.
    e_now: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kinematics::planar::{J_ELBOW, J_SHOULDER};
    use crate::kinematics::{Arm, JointTarget};
    use crate::profile::Profile;

    fn start(arm: &Arm, s: f64, e: f64) -> Steps {
        let t = JointTarget::KEEP.set(J_SHOULDER, s).set(J_ELBOW, e);
        arm.joint_move(&Steps::ZERO, &t).unwrap()
    }

    /// One of the paper's tables (tests/data/paper/, shared with
    /// tests/paper.rs): its rows of numbers.
    fn paper_table(text: &str) -> Vec<Vec<f64>> {
        text.lines()
            .filter(|l| !l.starts_with('#'))
            .skip(1)
            .map(|l| l.split(',').map(|v| v.parse().expect("a number")).collect())
            .collect()
    }

    /// Figure 7 of the paper: every step field and every printed value.
    #[test]
    fn figure7() {
        let arm = Arm::new(Profile::rm101());
        let c = start(&arm, 41.0, 111.32);
        let spec = LineSpec {
            axis: Axis::Horizontal,
            at: -10.0,
            d: 5.0,
            extent: Extent::Count(10),
        };
        let rows: Vec<_> = arm.line(&c, spec).unwrap().map(|r| r.unwrap()).collect();
        // The printed rows after the first (the point-to-point move to the start).
        let expect = &paper_table(include_str!("../../../tests/data/paper/figure7.csv"))[1..];
        assert_eq!(rows.len(), 10);
        for (r, f) in rows.iter().zip(expect) {
            let s: Vec<i64> = f[..4].iter().map(|v| *v as i64).collect();
            let (t2, t3, x, z) = (f[5], f[6], f[7], f[8]);
            assert_eq!(&r.steps.first(5)[1..5], &s[..]);
            let p = arm.pose(&r.counters);
            assert!((p.joints[J_SHOULDER] - t2).abs() < 0.005, "{p:?}");
            assert!((p.joints[J_ELBOW] - t3).abs() < 0.005, "{p:?}");
            assert!((p.x - x).abs() <= 0.01, "{p:?} x {x}");
            assert!((p.z - z).abs() <= 0.01, "{p:?} z {z}");
        }
    }

    /// Figure 9 of the paper: the angle, Z and X columns (its step column is
    /// not self-consistent, docs/method.md §4.4).
    #[test]
    fn figure9() {
        let arm = Arm::new(Profile::rm101());
        let c = start(&arm, 41.92, 89.48);
        assert_eq!(c, Steps::from_slice(&[0, -77, -556, -951, 951, 0]));
        let spec = LineSpec {
            axis: Axis::Vertical,
            at: 250.0,
            d: -10.0,
            extent: Extent::Count(11),
        };
        // The rows after the start.
        let expect = &paper_table(include_str!("../../../tests/data/paper/figure9.csv"))[1..];
        let rows: Vec<_> = arm.line(&c, spec).unwrap().map(|r| r.unwrap()).collect();
        assert_eq!(rows.len(), 11);
        for (r, f) in rows.iter().zip(expect) {
            let (t2, t3, z, x) = (f[0], f[1], f[2], f[3]);
            let p = arm.pose(&r.counters);
            // 0.01 mm: the paper printed 250.08 where double precision gives 250.0748.
            assert!((p.joints[J_SHOULDER] - t2).abs() < 0.005, "{p:?}");
            assert!((p.joints[J_ELBOW] - t3).abs() < 0.005, "{p:?}");
            assert!((p.x - x).abs() <= 0.01, "{p:?} x {x}");
            assert!((p.z - z).abs() <= 0.01, "{p:?} z {z}");
        }
    }
}

/// The fast path against the exact one (the planner as it was before it
/// had a fast path): random lines of both planar profiles, every
/// increment's steps and every error the same.
#[cfg(test)]
mod fast_tests {
    use super::*;
    use crate::kinematics::planar::{J_ELBOW, J_PITCH, J_SHOULDER};
    use crate::kinematics::{JointTarget, Kinematics};
    use crate::profile::Profile;
    use proptest::prelude::*;
    use proptest::test_runner::{Config, TestRunner};
    use std::sync::OnceLock;

    /// The shipped planar arms: the RM-101 (theta3 relative, a
    /// differential wrist) and the Dobot Magician (a parallel linkage, a
    /// hand offset).
    fn arms() -> &'static [Planar; 2] {
        static ARMS: OnceLock<[Planar; 2]> = OnceLock::new();
        ARMS.get_or_init(|| {
            let dobot = crate::profile::builtin("dobot-magician")
                .expect("shipped")
                .expect("parses");
            [Planar::new(&Profile::rm101()), Planar::new(&dobot)]
        })
    }

    /// Every item of a line both ways (at most `most`), and how many
    /// increments the fast way handed over.
    fn both(
        k: &Planar,
        from: &Steps,
        spec: LineSpec,
        most: usize,
    ) -> (Vec<Result<Increment, KinError>>, u64) {
        let spec = k.wrist_line(spec);
        let (fast, exact) = (k.line_planner(from, spec), k.line_planner_exact(from, spec));
        let (mut fast, mut exact) = match (fast, exact) {
            (Ok(f), Ok(e)) => (f, e),
            (f, e) => {
                assert_eq!(f.err(), e.err(), "the start's verdict");
                return (Vec::new(), 0);
            }
        };
        assert!(fast.fast.is_some(), "the shipped arms have a fast path");
        let got: Vec<_> = fast.by_ref().take(most).collect();
        let want: Vec<_> = exact.by_ref().take(most).collect();
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            assert_eq!(g, w, "increment {i} of {spec:?} from {from:?}");
        }
        assert_eq!(got.len(), want.len(), "{spec:?} from {from:?}");
        // The same line filled into slices of a few sizes (as the motion
        // layer plans it): the same steps, the same error, the same end.
        let mut filler = k.line_planner(from, spec).expect("as above");
        let (mut steps, mut ended) = (Vec::new(), None);
        for size in [1usize, 7, 64].iter().cycle() {
            let mut out = vec![Steps::ZERO; (*size).min(most - steps.len())];
            let (n, err) = filler.fill(&mut out);
            steps.extend_from_slice(&out[..n]);
            if n < out.len() || err.is_some() || steps.len() == most {
                ended = err;
                break;
            }
        }
        let want_steps: Vec<Steps> = want
            .iter()
            .map_while(|r| r.as_ref().ok())
            .map(|i| i.steps)
            .collect();
        assert_eq!(steps, want_steps, "filled, {spec:?} from {from:?}");
        let want_err = want.iter().find_map(|r| r.as_ref().err());
        assert_eq!(ended.as_ref(), want_err, "filled, {spec:?} from {from:?}");
        (got, fast.fell_back())
    }

    fn start(k: &Planar, s: f64, e: f64, pitch: Option<f64>) -> Option<Steps> {
        let mut t = JointTarget::KEEP.set(J_SHOULDER, s).set(J_ELBOW, e);
        if let Some(p) = pitch {
            t = t.set(J_PITCH, p);
        }
        k.joint_move(&Steps::ZERO, &t).ok()
    }

    /// A random line: an arm, a start anywhere within the limits (and a
    /// pitch for the RM-101), either axis, an increment of 0.05 to 12 mm
    /// either way, and a count, an end or no end.
    #[derive(Debug, Clone)]
    struct Case {
        arm: usize,
        shoulder: f64,
        elbow: f64,
        pitch: Option<f64>,
        vertical: bool,
        d: f64,
        /// 0: a count, 1: an end, 2: none.
        extent: u8,
        count: u64,
        to: f64,
        off: f64,
    }

    fn cases() -> impl Strategy<Value = Case> {
        (
            0..2usize,
            0.0..1.0f64,
            0.0..1.0f64,
            proptest::option::of(-60.0..60.0f64),
            any::<bool>(),
            prop_oneof![0.05..1.0f64, 1.0..12.0f64],
            any::<bool>(),
            0..3u8,
            1..400u64,
            0.0..250.0f64,
            -0.9..0.9f64,
        )
            .prop_map(
                |(arm, s, e, pitch, vertical, d, back, extent, count, to, off)| Case {
                    arm,
                    shoulder: s,
                    elbow: e,
                    pitch,
                    vertical,
                    d: if back { -d } else { d },
                    extent,
                    count,
                    to,
                    off,
                },
            )
    }

    /// Runs one case: the increments planned, and those handed over.
    fn run(c: &Case) -> (u64, u64) {
        let k = &arms()[c.arm];
        let (ls, le) = (k.lim_shoulder, k.lim_elbow);
        let s = ls.0 + c.shoulder * (ls.1 - ls.0);
        let e = le.0 + c.elbow * (le.1 - le.0);
        let pitch = c.pitch.filter(|_| c.arm == 0);
        let Some(from) = start(k, s, e, pitch) else {
            return (0, 0);
        };
        let p = k.pose(&from);
        let (axis, held, moving) = if c.vertical {
            (Axis::Vertical, p.x, p.z)
        } else {
            (Axis::Horizontal, p.z, p.x)
        };
        let extent = match c.extent {
            0 => Extent::Count(c.count),
            1 => Extent::To(moving + c.to * c.d.signum()),
            _ => Extent::Edge,
        };
        let spec = LineSpec {
            axis,
            at: held + c.off * k.line_tolerance,
            d: c.d,
            extent,
        };
        let (items, fell) = both(k, &from, spec, 800);
        (items.iter().filter(|r| r.is_ok()).count() as u64, fell)
    }

    #[test]
    fn fast_is_exact_over_random_lines() {
        let mut runner = TestRunner::new(Config::with_cases(400));
        let total = std::cell::Cell::new((0u64, 0u64));
        runner
            .run(&cases(), |c| {
                let (n, fell) = run(&c);
                let (a, b) = total.get();
                total.set((a + n, b + fell));
                Ok(())
            })
            .unwrap();
        // The test means something only if the fast path planned most of it.
        let (n, fell) = total.get();
        eprintln!("{n} increments, {fell} handed over");
        assert!(
            n > 20_000 && fell * 5 < n,
            "{n} increments, {fell} handed over"
        );
    }

    /// The benchmark's lines (0.5 mm) and the paper's (5 and 10 mm): all
    /// the fast way.
    #[test]
    fn the_figures_lines_need_no_libm() {
        let k = &arms()[0];
        for (s, e, axis, at, d, n) in [
            (41.0, 111.32, Axis::Horizontal, -10.0, 0.5, 190),
            (41.92, 89.48, Axis::Vertical, 250.0, -0.5, 210),
            (41.0, 111.32, Axis::Horizontal, -10.0, 5.0, 10),
            (41.92, 89.48, Axis::Vertical, 250.0, -10.0, 11),
        ] {
            let from = start(k, s, e, None).unwrap();
            let spec = LineSpec {
                axis,
                at,
                d,
                extent: Extent::Count(n),
            };
            let (items, fell) = both(k, &from, spec, 1000);
            assert_eq!(items.len() as u64, n);
            assert!(items.iter().all(|r| r.is_ok()));
            assert_eq!(fell, 0, "{spec:?}");
            // How often the guess of k2 (the last increment's) misses.
            let k2: Vec<i64> = items
                .iter()
                .map(|r| r.as_ref().map_or(0, |i| i.steps[SHOULDER]))
                .collect();
            let missed = k2.windows(2).filter(|w| w[0] != w[1]).count();
            eprintln!("{axis:?} {d} mm: k2 guessed wrong {missed} times in {n}");
        }
    }

    /// The bounds' premise: the tables' sines and cosines of a pose lie
    /// within E = 5e-14 of libm's, everywhere within the limits.
    #[test]
    fn the_tables_trig_is_within_its_bound() {
        let spec = LineSpec {
            axis: Axis::Horizontal,
            at: 0.0,
            d: 1.0,
            extent: Extent::Count(1),
        };
        let mut x: u64 = 0x2545_F491_4F6C_DD1D;
        for k in arms() {
            k.make_tables_whole();
            let f = Fast::new(k, &spec).unwrap();
            let mut worst: f64 = 0.0;
            for _ in 0..200_000 {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                let n2 = f.shoulder_first + (x % f.shoulder.len() as u64) as i64;
                let n3 = f.elbow_first + ((x >> 32) % f.elbow.len() as u64) as i64;
                let mut c = Steps::ZERO;
                c[SHOULDER] = n2;
                c[ELBOW] = n3;
                let [_, _, sf, cf, s3] = f.trig(n2, n3).unwrap();
                let t = Trig::of(k, &c);
                for (a, b) in [(sf, t.sf), (cf, t.cf), (s3, t.s3)] {
                    worst = worst.max((a - b).abs());
                }
            }
            // In practice a few ulp: a tenth of E.
            assert!(worst <= 5e-15, "worst {worst:e}");
        }
    }

    /// The elbow's margin is needed, and enough: the line's end held `at`
    /// is moved by single ulps across each place where the exact path's
    /// rounding of an increment's elbow change flips (found by bisection
    /// on `at`, so the exact value there lies within about 1e-14 steps of
    /// the tie), for Figure 7's and Figure 9's lines at 0.5 mm (most of
    /// whose increments use sines turned up to 31 times). With the margin
    /// made 0 the fast path rounds some of them the other way (the case is
    /// sharp: this test fails if the margin is made smaller than the
    /// difference the two paths really have there); with the margin as
    /// shipped, every line is the exact path's, step for step.
    #[test]
    fn the_elbow_margin_is_needed_at_ties_and_enough() {
        let k = &arms()[0];
        let plan = |from: &Steps, spec: LineSpec, scale: Option<f64>| -> Vec<Steps> {
            let mut line = match scale {
                Some(x) => {
                    let mut l = k.line_planner(from, spec).unwrap();
                    let f = l.fast.as_mut().expect("a fast path");
                    f.margin_w *= x;
                    f.margin_w_rel *= x;
                    l
                }
                None => k.line_planner_exact(from, spec).unwrap(),
            };
            let mut out = vec![Steps::ZERO; 256];
            let (n, err) = line.fill(&mut out);
            assert!(err.is_none(), "{spec:?}");
            out.truncate(n);
            out
        };
        let (mut flips, mut wrong_at_zero, mut wrong_shipped) = (0, 0, 0);
        let mut turned_at_wrong = Vec::new();
        for (s, e, axis, at, d, n) in [
            (41.0, 111.32, Axis::Horizontal, -10.0, 0.5, 190),
            (41.92, 89.48, Axis::Vertical, 250.0, -0.5, 210),
        ] {
            let from = start(k, s, e, None).unwrap();
            let spec = |at| LineSpec {
                axis,
                at,
                d,
                extent: Extent::Count(n),
            };
            // Intervals of `at` 4 µm wide over 0.2 mm: where the exact
            // steps differ at the ends, bisect to two adjacent floats.
            for i in 0..50 {
                let (mut lo, mut hi) = (at + i as f64 * 4e-3, at + (i + 1) as f64 * 4e-3);
                let ends = plan(&from, spec(lo), None);
                if ends == plan(&from, spec(hi), None) {
                    continue;
                }
                while lo.next_up() < hi {
                    let mid = lo + (hi - lo) / 2.0;
                    let mid = if mid <= lo {
                        lo.next_up()
                    } else {
                        mid.min(hi.next_down())
                    };
                    if plan(&from, spec(mid), None) == ends {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                let (a, b) = (plan(&from, spec(lo), None), plan(&from, spec(hi), None));
                let j = a
                    .iter()
                    .zip(&b)
                    .position(|(x, y)| x != y)
                    .unwrap_or(a.len());
                if a.get(j).map(|x| x[SHOULDER]) != b.get(j).map(|x| x[SHOULDER]) {
                    continue; // a shoulder flip: not the elbow's margin
                }
                flips += 1;
                // A few ulps either side of the flip.
                let mut x = lo;
                for _ in 0..4 {
                    x = x.next_down();
                }
                for _ in 0..10 {
                    let exact = plan(&from, spec(x), None);
                    if plan(&from, spec(x), Some(0.0)) != exact {
                        wrong_at_zero += 1;
                        turned_at_wrong.push(j % REFRESH);
                    }
                    if plan(&from, spec(x), Some(1.0)) != exact {
                        wrong_shipped += 1;
                    }
                    x = x.next_up();
                }
            }
        }
        eprintln!(
            "{flips} elbow flips; {wrong_at_zero} lines wrong with no margin \
             (turns {turned_at_wrong:?}), {wrong_shipped} with the margin"
        );
        assert!(flips >= 10, "{flips} flips found");
        assert!(wrong_at_zero > 0, "no case where the margin matters");
        assert_eq!(wrong_shipped, 0, "the margin as shipped is too tight");
    }

    /// The fast path's limit tests on counters are the exact path's, at
    /// every counter of the tables (and the pitch counts about its range).
    #[test]
    fn the_counter_ranges_are_the_limits() {
        let spec = LineSpec {
            axis: Axis::Vertical,
            at: 0.0,
            d: 1.0,
            extent: Extent::Count(1),
        };
        for k in arms() {
            let f = Fast::new(k, &spec).unwrap();
            let relative = k.elbow_ref == crate::profile::ElbowReference::Relative;
            for (i, _) in f.shoulder.iter().enumerate() {
                let n = f.shoulder_first + i as i64;
                let ok = k.lim_shoulder.contains(k.shoulder_deg(n));
                assert_eq!(within(n, f.shoulder_ok), ok, "shoulder {n}");
            }
            for (i, _) in f.elbow.iter().enumerate() {
                let n = f.elbow_first + i as i64;
                let e = k.elbow_deg(n);
                let mut c = Steps::ZERO;
                c[ELBOW] = n;
                let t3 = k.theta3(0.0, e);
                let ok = k.lim_elbow.contains(e) && !(relative && t3 < k.min_elbow);
                assert_eq!(within(n, f.elbow_ok), ok, "elbow {n}");
            }
            if f.differential {
                let (lo, hi) = f.pitch_ok;
                assert!(lo < hi);
                for p in (lo - 10..lo + 10).chain(hi - 10..hi + 10) {
                    let mut c = Steps::ZERO;
                    c[super::super::WRIST_A] = p * k.dir_a;
                    let ok = k.check_wrist(&c, &Steps::ZERO).is_ok();
                    assert_eq!(within(p, f.pitch_ok), ok, "pitch {p}");
                }
            }
        }
    }

    #[test]
    fn round_checked_is_int_of_v_plus_a_half_away_from_ties() {
        for (v, want) in [
            (0.3, Some(0)),
            (-0.3, Some(0)),
            (-0.7, Some(-1)),
            (2.49, Some(2)),
            (-2.51, Some(-3)),
            (1.5, None),
            (-2.5, None),
            (-0.5, None),
            (7.0 + 0.5 - 1e-12, None),
            (f64::NAN, None),
        ] {
            assert_eq!(round_checked(v, 1e-9), want, "{v}");
        }
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        for _ in 0..100_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = (x as i64 as f64) / (1u64 << 50) as f64;
            if let Some(k) = round_checked(v, 1e-9) {
                assert_eq!(k, round_half_up(v), "{v}");
            }
        }
    }

    /// The tables made entry by entry, as lines and poses ask for them,
    /// hold libm's bits: those a whole table made at once had.
    #[test]
    fn the_tables_made_as_asked_are_the_whole_tables() {
        // Tables of their own (no other test's arm has this home): the
        // tables are shared by every arm of the same home and step.
        let mut p = Profile::rm101();
        p.home.shoulder_deg = 44.5;
        p.home.elbow_deg = 45.5;
        let k = Planar::new(&p);
        let (sf, st) = k.shoulder_table();
        let (ef, et) = k.elbow_table();
        let whole = |first: i64, len: usize, deg: &dyn Fn(i64) -> f64| -> Vec<(u64, u64)> {
            (first..first + len as i64)
                .map(|n| {
                    let (s, c) = deg(n).to_radians().sin_cos();
                    (s.to_bits(), c.to_bits())
                })
                .collect()
        };
        let want_s = whole(sf, st.len(), &|n| k.shoulder_deg(n));
        let want_e = whole(ef, et.len(), &|n| k.elbow_deg(n));
        // Some entries by lines, some by poses, in no order; then the rest.
        let from = start(&k, 41.0, 111.32, None).unwrap();
        let spec = LineSpec {
            axis: Axis::Horizontal,
            at: -10.0,
            d: 0.5,
            extent: Extent::Count(190),
        };
        let mut passed = vec![from];
        for r in k.line_planner(&from, spec).unwrap() {
            passed.push(r.unwrap().counters);
        }
        // The line makes the entries at the counters it passes (and at a
        // few guessed shoulder counters), not a stretch about them.
        // Only the chunks about the line's counters are allocated.
        for (t, name) in [(st, "shoulder"), (et, "elbow")] {
            let all = t.len().div_ceil(super::super::CHUNK);
            assert!(
                t.chunks_made() * 2 < all,
                "{name}: {} of {all} chunks allocated",
                t.chunks_made()
            );
        }
        let made = |t: &TrigTable, first: i64| -> Vec<i64> {
            (first..)
                .zip(t.iter())
                .filter(|(_, e)| !e.get().0.is_nan())
                .map(|(n, _)| n)
                .collect()
        };
        let elbow_made = made(et, ef);
        assert!(elbow_made.len() > 100, "{}", elbow_made.len());
        for n in &elbow_made {
            assert!(
                passed.iter().any(|c| c[ELBOW] == *n),
                "elbow {n} not passed"
            );
        }
        let shoulder_made = made(st, sf);
        let off_line = shoulder_made
            .iter()
            .filter(|n| !passed.iter().any(|c| c[SHOULDER] == **n))
            .count();
        assert!(off_line <= 10, "{off_line} shoulder entries off the line");
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        for _ in 0..2000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let n = sf + (x % st.len() as u64) as i64;
            let (s, c) = k.shoulder_sin_cos(n);
            assert_eq!((s.to_bits(), c.to_bits()), want_s[(n - sf) as usize], "{n}");
        }
        let bits = |t: &TrigTable| -> Vec<(u64, u64)> {
            t.iter()
                .map(|e| e.get())
                .map(|(s, c)| (s.to_bits(), c.to_bits()))
                .collect()
        };
        // What is made so far is the whole table's; NaN where not made.
        for (got, want) in [(bits(st), &want_s), (bits(et), &want_e)] {
            assert!(
                got.iter().any(|g| f64::from_bits(g.0).is_nan()),
                "made lazily"
            );
            for (g, w) in got.iter().zip(want.iter()) {
                assert!(g == w || f64::from_bits(g.0).is_nan(), "{g:?} {w:?}");
            }
        }
        k.make_tables_whole();
        assert_eq!(bits(st), want_s);
        assert_eq!(bits(et), want_e);
    }

    #[test]
    fn round_half_up_near_is_round_half_up() {
        let mut x: u64 = 0x2545_F491_4F6C_DD1D;
        for i in 0..200_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            // Ties, their neighbours and plain values, either sign, up to 2^49.
            let v = match i % 3 {
                0 => (x % 4000) as f64 / 2.0 - 1000.0,
                1 => f64::from_bits(((x % 4000) as f64 / 2.0 - 1000.0).to_bits() ^ 1),
                _ => (x as i64 as f64) / (1u64 << 14) as f64,
            };
            assert_eq!(round_half_up_near(v), round_half_up(v), "{v}");
        }
    }

    #[test]
    fn asin_small_is_asin() {
        for i in -1000..=1000 {
            let x = i as f64 / 1000.0 * TURN_MAX;
            let err = (asin_small(x) - x.asin()).abs();
            // The series' remainder (below 1e-16), and a few roundings.
            assert!(err <= 1e-16 + 4.0 * f64::EPSILON * x.abs(), "{x}: {err:e}");
        }
    }
}
