//! The in-process simulator of the arm: exact step counters, motor-step
//! interpolation of every command (as a board does it), stop conditions
//! evaluated at each motor step, and sensors and collisions from an
//! [`Environment`] (the world). It receives exactly the stream a board would.

use super::{Echo, Machine, MachineError, Sensors, StepCommand, StepResult, interpolate, ticks};
use crate::kinematics::{Arm, Steps};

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
    /// The fingertip sensors at a pose.
    fn sense(&self, arm: &Arm, c: &Steps) -> Sensors;
    /// What the hand would run into at this pose, as a phrase naming the
    /// part and the object ("the left finger would run into `box`").
    fn collision(&self, arm: &Arm, c: &Steps) -> Option<String>;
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

/// The simulator.
pub struct Sim {
    pub arm: Arm,
    counters: Steps,
    env: Box<dyn Environment>,
    /// Motor steps simulated so far (for statistics).
    pub ticks: u64,
    /// Motor steps cleared in one go when nothing can be met (1: look at every one).
    pub chunk: u64,
    noise: Noise,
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
            ticks: 0,
            chunk: CHUNK,
            noise: Noise(seed),
        }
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

    fn step(&mut self, cmd: &StepCommand) -> Result<StepResult, MachineError> {
        let n = ticks(&cmd.steps);
        let start = self.counters;
        // When nothing can be met, the sensors cannot change during the move.
        let untouched = self.env.untouched(&self.arm, &start, &cmd.steps);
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
            self.ticks += n;
            return Ok(StepResult {
                made: cmd.steps,
                fired: false,
            });
        }
        let mut made = Steps::ZERO;
        let mut t = 0;
        while t < n {
            // A stretch of motor steps that certainly meets nothing is made in
            // one go: the sensors cannot change in it (every motor moves
            // monotonically within it).
            let end = (t + self.chunk.max(1)).min(n);
            let m_end = interpolate(&cmd.steps, end, n);
            let delta = made.to(&m_end);
            if end - t > 1 && self.env.untouched(&self.arm, &self.counters, &delta) {
                made = m_end;
                self.counters = start.apply(&made);
                self.ticks += end - t;
                t = end;
                continue;
            }
            for tick in t + 1..=end {
                let m = interpolate(&cmd.steps, tick, n);
                let c = start.apply(&m);
                if let Some(message) = self.env.collision(&self.arm, &c) {
                    self.counters = start.apply(&made);
                    return Err(MachineError::Collision { message, made });
                }
                made = m;
                self.counters = c;
                self.ticks += 1;
                if let Some(cond) = &cmd.until
                    && cond.holds(&self.env.sense(&self.arm, &c))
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
