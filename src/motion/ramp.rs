//! Acceleration planned by the host (docs/profile.md, "Motion"): an
//! unguarded motion's moves become step commands whose speed climbs from
//! the start rate to the script's speed and falls back at the end, so the
//! simulator still receives exactly the stream a board would, and the
//! arm's clock, charging each command at its own speed, includes the ramps
//! exactly. The protocol's speed is an integer times the board's rate, so a
//! ramp is a staircase: level `k` (`k × rate` steps/s) begins at the first
//! motor step `x_k = ⌈((k·rate)² − (s₀·rate)²) / (2·accel)⌉` of the
//! continuous ramp from the start level `s₀`, and ends symmetrically before
//! the end. Each stair is held at the lower speed until the continuous ramp
//! has passed the next, so the staircase's average acceleration over a stair
//! never exceeds `accel`, and each jump is one `rate`, within the start rate.
//!
//! Moves in a row at whose junctions no motor's own rate would jump by more
//! than the start rate (at the script's speed) are one ramp: the speed is
//! carried across them. Anywhere else (a motor turning back at speed, a
//! corner) the arm comes to rest at the start level between them.
//!
//! Across statements ([`Held`], [`Ramp::junction`]): an unguarded motion
//! followed by another with only computation between them (docs/profile.md,
//! "Speed carried across statements") ends at the junction's level, the
//! highest at which no motor turns back, no motor's rate jumps by more than
//! the start rate, the first motion reaches it by its last step and the
//! second can shed it to rest within its first chain. The host holds the
//! last such motion until the next statement shows how it ends.

use crate::kinematics::{MAX_MOTORS, Steps};
use crate::machine::{StepCommand, interpolate, split, ticks};
use crate::profile::MotionSpec;

/// A profile's ramps on a link of `rate` steps a second at speed 1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ramp {
    /// The start level: the highest speed setting at or below the start rate.
    start: u32,
    rate: f64,
    accel: f64,
}

impl Ramp {
    /// The ramps `[motion]` asks for; `None` without them (the RM-101).
    pub fn of(spec: &MotionSpec, rate: u32) -> Option<Ramp> {
        let (start, accel) = (spec.start_steps_per_s?, spec.accel_steps_per_s2?);
        let rate = rate.max(1) as f64;
        Some(Ramp {
            start: ((start / rate).floor() as u32).max(1),
            rate,
            accel,
        })
    }

    /// The start level: the speed setting guarded moves run at, at most.
    pub fn start_speed(&self) -> u32 {
        self.start
    }

    /// Motor steps from level `from` before level `k` may begin.
    fn ticks_between(&self, from: u32, k: u32) -> u64 {
        let (k, s) = (k as f64, from as f64);
        let x = (k * k - s * s) * self.rate * self.rate / (2.0 * self.accel);
        // Within a rounding of a whole step, that step.
        (x - 1e-9).ceil().max(0.0) as u64
    }

    /// Motor steps from rest (the start level) before level `k` may begin.
    fn ticks_to(&self, k: u32) -> u64 {
        self.ticks_between(self.start, k)
    }

    /// The highest level reachable `steps` motor steps after level `from`.
    fn level_after(&self, from: u32, steps: u64, cruise: u32) -> u32 {
        let mut k = from;
        while k < cruise && self.ticks_between(from, k + 1) <= steps {
            k += 1;
        }
        k
    }

    /// The level the speed is carried at from motion `a` into motion `b`
    /// (the start level: `a` comes to rest). Both must ramp; no motor may
    /// turn back at the junction, nor its rate jump there by more than the
    /// start level; `a`'s last chain must reach the level by its last step
    /// and `b`'s first chain shed it to rest by its end.
    pub fn junction(&self, a: &Held, b: &Held) -> u32 {
        let rest = self.start;
        let top = a.speed.min(b.speed);
        if top <= rest {
            return rest;
        }
        let (ca, cb) = (
            chains(&a.moves, a.speed, rest),
            chains(&b.moves, b.speed, rest),
        );
        let (Some(la), Some(fb)) = (ca.last(), cb.first()) else {
            return rest;
        };
        let nonzero = |m: &&Steps| !m.is_zero();
        let (Some(ma), Some(mb)) = (
            a.moves[la.clone()].iter().rev().find(nonzero),
            b.moves[fb.clone()].iter().find(nonzero),
        ) else {
            return rest;
        };
        let (na, nb) = (ticks(ma) as f64, ticks(mb) as f64);
        let mut limit = top as f64;
        for i in 0..MAX_MOTORS {
            if ma[i].signum() * mb[i].signum() < 0 {
                // A motor turns back: it stops first.
                return rest;
            }
            let jump = (ma[i] as f64 / na - mb[i] as f64 / nb).abs();
            if jump > 0.0 {
                limit = limit.min(rest as f64 / jump + 1e-9);
            }
        }
        let entry = if ca.len() == 1 { a.entry } else { rest };
        let ta: u64 = a.moves[la.clone()].iter().map(ticks).sum();
        let tb: u64 = b.moves[fb.clone()].iter().map(ticks).sum();
        let mut v = (limit.floor() as u32).clamp(rest, top);
        while v > rest
            && (self.ticks_between(entry, v) + 1 > ta || self.ticks_between(rest, v) + 1 > tb)
        {
            v -= 1;
        }
        v
    }
}

/// An unguarded motion of a queue, held by the host until the statement
/// after it shows whether the speed is carried into it: its moves, the
/// script's speed and the level it is entered at.
#[derive(Debug, Clone, PartialEq)]
pub struct Held {
    pub moves: Vec<Steps>,
    pub speed: u32,
    pub entry: u32,
}

impl Held {
    /// Its step commands, ending at level `exit`, each within `max` steps a motor.
    pub fn commands(&self, ramp: &Ramp, max: Option<u64>, exit: u32) -> Vec<StepCommand> {
        unguarded_between(Some(ramp), &self.moves, self.speed, max, self.entry, exit)
    }
}

/// The moves of a motion the speed may be carried into and out of (an
/// unguarded one); `None` for anything else, before which the arm comes to
/// rest. The host and the estimate ask the same question here.
pub fn carried_moves(plan: &super::Plan) -> Option<&[Steps]> {
    use super::Plan;
    match plan {
        Plan::Ptp(d) => Some(std::slice::from_ref(d)),
        Plan::Line {
            increments,
            guard: None,
            ..
        } => Some(increments),
        Plan::Line { guard: Some(_), .. }
        | Plan::GripClose { .. }
        | Plan::Sweep(_)
        | Plan::Range
        | Plan::Speed(_)
        | Plan::Temperature(_)
        | Plan::Wait(_) => None,
    }
}

/// The chains of `moves` the speed is carried across (see [`joins`]).
fn chains(moves: &[Steps], speed: u32, start: u32) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut i = 0;
    while i < moves.len() {
        let mut j = i + 1;
        while j < moves.len() && joins(&moves[j - 1], &moves[j], speed, start) {
            j += 1;
        }
        out.push(i..j);
        i = j;
    }
    out
}

/// The speed a guarded move runs at: the script's, clamped to the start
/// level where the profile ramps (a motion that may stop at any motor step
/// must be one a motor stops from without a ramp).
pub fn guarded_speed(ramp: Option<&Ramp>, speed: u32) -> u32 {
    match ramp {
        Some(r) => speed.min(r.start),
        None => speed,
    }
}

/// Whether the speed may be carried from move `a` into move `b` at up to
/// `speed`: no motor's own rate jumps there by more than the start level
/// (a motor that turns back, starts or stops does so slowly, as a
/// straight line's small corrections; a real corner comes to rest).
fn joins(a: &Steps, b: &Steps, speed: u32, start: u32) -> bool {
    let (ta, tb) = (ticks(a), ticks(b));
    if ta == 0 || tb == 0 {
        return true;
    }
    (0..MAX_MOTORS).all(|i| {
        let jump = (a[i] as f64 / ta as f64 - b[i] as f64 / tb as f64).abs();
        jump * speed as f64 <= start as f64 + 1e-9
    })
}

/// The step commands of an unguarded motion's `moves` at the script's
/// `speed`, each within `max` steps a motor: without a ramp (or at a speed
/// a motor starts at) one command a move, as the paper sends them; with one,
/// each move cut where the staircase changes level.
pub fn unguarded(
    ramp: Option<&Ramp>,
    moves: &[Steps],
    speed: u32,
    max: Option<u64>,
) -> Vec<StepCommand> {
    let rest = ramp.map_or(0, |r| r.start);
    unguarded_between(ramp, moves, speed, max, rest, rest)
}

/// One command a move at `speed`, each within `max` steps a motor: a move
/// that needs no cutting copied straight in (`split` gives it whole), not
/// built on the stack and copied twice more as the ramp's `push` does.
fn unramped(moves: &[Steps], speed: u32, max: Option<u64>) -> Vec<StepCommand> {
    let whole = |steps: Steps| StepCommand {
        speed,
        steps,
        until: None,
    };
    let mut out = Vec::with_capacity(moves.len());
    match max {
        None => out.extend(moves.iter().copied().map(whole)),
        Some(m) => {
            for s in moves {
                if ticks(s) <= m.max(1) {
                    out.push(whole(*s));
                } else {
                    out.extend(split(s, m).into_iter().map(whole));
                }
            }
        }
    }
    out
}

/// As [`unguarded`], but entered at level `entry` and left at level `exit`
/// (both the start level: from rest to rest).
pub fn unguarded_between(
    ramp: Option<&Ramp>,
    moves: &[Steps],
    speed: u32,
    max: Option<u64>,
    entry: u32,
    exit: u32,
) -> Vec<StepCommand> {
    let ramp = match ramp {
        Some(r) if speed > r.start => r,
        _ => return unramped(moves, speed, max),
    };
    let mut out = Vec::with_capacity(moves.len());
    let mut push = |speed: u32, steps: Steps| match max {
        Some(m) if ticks(&steps) > m.max(1) => {
            out.extend(split(&steps, m).into_iter().map(|s| StepCommand {
                speed,
                steps: s,
                until: None,
            }))
        }
        // Within `max`, `split` gives the move whole.
        Some(_) | None => out.push(StepCommand {
            speed,
            steps,
            until: None,
        }),
    };
    let chains = chains(moves, speed, ramp.start);
    let last = chains.len().saturating_sub(1);
    for (c, range) in chains.into_iter().enumerate() {
        let chain = &moves[range];
        // Only the first chain is entered at speed, only the last left so.
        let e = if c == 0 {
            entry.max(ramp.start)
        } else {
            ramp.start
        };
        let x = if c == last {
            exit.max(ramp.start)
        } else {
            ramp.start
        };
        let total: u64 = chain.iter().map(ticks).sum();
        // The level of the motor step at `p` (0-based) of the chain.
        let level = |p: u64| {
            let rest = total.saturating_sub(p + 1);
            ramp.level_after(e, p, speed)
                .min(ramp.level_after(x, rest, speed))
        };
        // Where the staircase changes level: rising at x_k, falling at T − x_k.
        let mut cuts: Vec<u64> = Vec::new();
        if e == ramp.start && x == ramp.start {
            let mut k = ramp.start + 1;
            while k <= speed {
                let at = ramp.ticks_to(k);
                if 2 * at > total {
                    break;
                }
                cuts.push(at);
                cuts.push(total - at);
                k += 1;
            }
        } else {
            for k in ramp.start + 1..=speed {
                cuts.push(ramp.ticks_between(e, k));
                cuts.push(total.saturating_sub(ramp.ticks_between(x, k)));
            }
            cuts.retain(|&c| c > 0 && c < total && level(c) != level(c - 1));
        }
        cuts.sort_unstable();
        cuts.dedup();
        let mut at = 0u64;
        for m in chain {
            let n = ticks(m);
            if n == 0 {
                push(level(at.min(total.saturating_sub(1))), *m);
                continue;
            }
            let mut from = 0u64;
            for &c in cuts.iter().filter(|&&c| c > at && c < at + n) {
                let to = c - at;
                let part = interpolate(m, from, n).to(&interpolate(m, to, n));
                push(level(at + from), part);
                from = to;
            }
            let part = interpolate(m, from, n).to(m);
            push(level(at + from), part);
            at += n;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ramp() -> Ramp {
        Ramp::of(
            &MotionSpec {
                start_steps_per_s: Some(300.0),
                accel_steps_per_s2: Some(4000.0),
            },
            100,
        )
        .expect("a ramp")
    }

    fn sum(cmds: &[StepCommand]) -> Steps {
        cmds.iter().fold(Steps::ZERO, |c, m| c.apply(&m.steps))
    }

    #[test]
    fn a_long_move_climbs_cruises_and_falls_one_level_at_a_time() {
        let m = Steps::from_slice(&[2000, -700, 0, 3, 0, 0]);
        let cmds = unguarded(Some(&ramp()), &[m], 10, None);
        assert_eq!(sum(&cmds), m);
        let speeds: Vec<u32> = cmds.iter().map(|c| c.speed).collect();
        assert_eq!(speeds, [3, 4, 5, 6, 7, 8, 9, 10, 9, 8, 7, 6, 5, 4, 3]);
        // The stairs: level k begins at ⌈(k² − 9)·100² / 8000⌉.
        assert_eq!(ticks(&cmds[0].steps), 9);
        assert_eq!(ticks(&cmds[1].steps), 11);
        let ends: u64 = cmds.iter().map(|c| ticks(&c.steps)).sum();
        assert_eq!(ends, 2000);
        assert_eq!(ticks(&cmds[14].steps), 9, "symmetric");
    }

    #[test]
    fn a_short_move_peaks_below_the_cruise_speed() {
        let m = Steps::from_slice(&[0, 60, 0, 0, 0, 0]);
        let cmds = unguarded(Some(&ramp()), &[m], 10, None);
        let speeds: Vec<u32> = cmds.iter().map(|c| c.speed).collect();
        assert_eq!(speeds, [3, 4, 5, 4, 3]);
        assert_eq!(sum(&cmds), m);
    }

    #[test]
    fn the_speed_is_carried_where_no_motor_jumps() {
        let a = Steps::from_slice(&[200, 100, 0, 0, 0, 0]);
        let b = Steps::from_slice(&[200, 90, 0, 0, 0, 0]);
        let back = Steps::from_slice(&[-100, 90, 0, 0, 0, 0]);
        let carried = unguarded(Some(&ramp()), &[a, b], 10, None);
        let speeds: Vec<u32> = carried.iter().map(|c| c.speed).collect();
        // Cut where a ends, at full speed: one ramp over both.
        assert_eq!(speeds, [3, 4, 5, 6, 7, 8, 9, 10, 10, 9, 8, 7, 6, 5, 4, 3]);
        assert_eq!(sum(&carried), a.apply(&b));
        let rested = unguarded(Some(&ramp()), &[a, back], 10, None);
        let first_of_back = rested
            .iter()
            .position(|c| c.steps[0] < 0)
            .expect("the move back");
        assert_eq!(rested[first_of_back - 1].speed, 3);
        assert_eq!(rested[first_of_back].speed, 3);
    }

    fn held(moves: &[Steps], entry: u32) -> Held {
        Held {
            moves: moves.to_vec(),
            speed: 10,
            entry,
        }
    }

    #[test]
    fn statements_the_same_way_carry_the_speed_and_keep_their_steps() {
        let r = ramp();
        let a = held(&[Steps::from_slice(&[400, 100, 0, 0, 0, 0])], 3);
        let mut b = held(&[Steps::from_slice(&[300, 80, 0, 0, 0, 0])], 3);
        // Rates 1 and 0.25 against 1 and 0.267: a jump well within the start level.
        b.entry = r.junction(&a, &b);
        assert_eq!(b.entry, 10);
        let first = a.commands(&r, None, b.entry);
        let second = b.commands(&r, None, 3);
        assert_eq!(first.last().map(|c| c.speed), Some(10));
        assert_eq!(second.first().map(|c| c.speed), Some(10));
        assert_eq!(sum(&first), a.moves[0]);
        assert_eq!(sum(&second), b.moves[0]);
        let all: Vec<u32> = first.iter().chain(&second).map(|c| c.speed).collect();
        assert!(all.windows(2).all(|w| w[0].abs_diff(w[1]) <= 1), "{all:?}");
        // A motor turning back, a corner, or a second motion too short to
        // shed the speed: at rest.
        let back = held(&[Steps::from_slice(&[300, -80, 0, 0, 0, 0])], 3);
        let corner = held(&[Steps::from_slice(&[0, 300, 0, 0, 0, 0])], 3);
        let short = held(&[Steps::from_slice(&[30, 8, 0, 0, 0, 0])], 3);
        assert_eq!(r.junction(&a, &back), 3);
        assert_eq!(r.junction(&a, &corner), 3);
        assert!(r.junction(&a, &short) < 10);
        let level = r.junction(&a, &short);
        let s = short.commands(&r, None, 3);
        let shed = Held {
            entry: level,
            ..short.clone()
        }
        .commands(&r, None, 3);
        assert_eq!(shed.first().map(|c| c.speed), Some(level), "{s:?}");
        assert_eq!(shed.last().map(|c| c.speed), Some(3));
    }

    #[test]
    fn no_ramp_or_a_slow_speed_sends_the_moves_as_they_are() {
        let moves = [Steps::from_slice(&[500, 0, 0, 0, 0, 0]); 3];
        for (r, speed) in [(None, 10), (Some(ramp()), 3), (Some(ramp()), 1)] {
            let cmds = unguarded(r.as_ref(), &moves, speed, None);
            assert_eq!(cmds.len(), 3);
            assert!(cmds.iter().all(|c| c.speed == speed && c.steps == moves[0]));
        }
        assert_eq!(guarded_speed(Some(&ramp()), 10), 3);
        assert_eq!(guarded_speed(None, 10), 10);
    }
}
