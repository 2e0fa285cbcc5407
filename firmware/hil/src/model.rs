//! The world outside the chip, from armscript's own model: the arm's pose at
//! the motor counters, the sensors, collisions, what the hand holds, and
//! the echo count for the nearest surface (the world's geometry through the
//! sensor's calibration line, computed here, not the simulator's count).
//! This is the harness's only use of the armscript library: its module
//! paths are being reorganised, and this file is the one to update.

use armscript::kinematics::{Arm, Steps};
use armscript::machine::protocol::{Command, Reply, Why, parse_reply, parse_request, sensor_bits};
use armscript::machine::sim::Sim;
use armscript::machine::{Machine, interpolate, ticks};
use armscript::profile::Profile;
use armscript::world::{self, World};
use std::path::Path;

/// The simulated arm in its world, moved only by the firmware's step pulses.
pub struct Model {
    sim: Sim,
}

fn read(path: &Path, what: &str) -> Result<String, String> {
    std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read the {what} {}: {e}", path.display()))
}

impl Model {
    /// The world file (default: the built-in world) and profile (default:
    /// the RM-101), as `arm run` loads them.
    pub fn load(world: Option<&Path>, profile: Option<&Path>) -> Result<Model, String> {
        let world = match world {
            None => world::default_world(),
            Some(p) => World::from_toml(&read(p, "world")?)
                .map_err(|e| format!("bad world {}: {}", p.display(), e.message))?,
        };
        let profile = match profile {
            None => Profile::rm101(),
            Some(p) => Profile::from_toml(&read(p, "profile")?)
                .map_err(|e| format!("bad profile {}: {}", p.display(), e.message))?,
        };
        Ok(Model {
            sim: Sim::new(Arm::new(profile), Box::new(world)),
        })
    }

    /// The air temperature of the world, °C.
    pub fn temperature_c(&self) -> f64 {
        self.sim.environment().temperature_c()
    }

    /// Put the arm where the motor counters say it is.
    pub fn set_counters(&mut self, c: [i64; 6]) {
        self.sim.set_counters(Steps::from_slice(&c));
    }

    /// The protocol's sensor bits at the current pose.
    pub fn sensor_bits(&mut self) -> u8 {
        self.sim.sensors().map_or(0, |s| sensor_bits(&s))
    }

    /// What the hand would run into at the current pose.
    pub fn collision(&self) -> Option<String> {
        let c = self.sim.counters();
        self.sim.environment().collision(&self.sim.arm, &c)
    }

    /// The echo count for the nearest surface in the sonar's cone, or none:
    /// the distance from the world's geometry, the count from the profile's
    /// `[sonar]` line (what the transducer, its amplifier and a board counting
    /// 10 µs units give) at the air's temperature (the speed of sound goes
    /// as √T), rounded. Computed here, not taken from the simulator's count
    /// (`Sim::range`), so a fault in either conversion shows as a different
    /// result; the profiles' sonar noise is 0 (a seeded noise would have to
    /// be drawn here as the simulator draws it).
    pub fn echo_count(&mut self) -> Option<u32> {
        let c = self.sim.counters();
        let d = self.sim.environment().echo_mm(&self.sim.arm, &c)?;
        let g = &self.sim.arm.profile.geometry;
        if d < g.sonar_min_mm || d > g.sonar_max_mm {
            return None;
        }
        let s = &self.sim.arm.profile.sonar;
        let t = self.sim.environment().temperature_c();
        let k = ((273.2 + t) / (273.2 + s.calibrated_at_c)).sqrt();
        Some(((d / k - s.offset_mm) / s.slope_mm).round().max(0.0) as u32)
    }

    /// The object between the closed fingers.
    pub fn held(&mut self) -> Option<String> {
        self.sim.held()
    }
}

/// Where the motors must be after tick `t` of a step command from `start`:
/// the host's own interpolation (`round(m·t/n)`), which the firmware must
/// reproduce bit for bit.
pub fn expected(start: &[i64; 6], steps: &[i64; 6], t: u64) -> [i64; 6] {
    let s = Steps::from_slice(steps);
    let m = interpolate(&s, t, ticks(&s));
    std::array::from_fn(|i| start[i] + m[i])
}

/// A motion the host asked for: its number, counts, speed, and whether it
/// waits for the one before (version 2's `Q`).
pub struct Asked {
    pub seq: u16,
    pub steps: [i64; 6],
    pub speed: u32,
    pub after: bool,
}

/// The motions a line from the host asks for (STEP, GRIP, or version 2's
/// compact S/Q; version 3's several increments, one each, the later ones
/// after the one before), read with the library's own parser.
pub fn motion_of(line: &str) -> Option<Vec<Asked>> {
    let r = parse_request(line.as_bytes()).ok()?;
    let after = matches!(r.cmd, Command::Move { after: true, .. });
    let (steps, _, speed) = r.cmd.motion()?;
    let rest = match &r.cmd {
        Command::Move { rest, .. } => rest.clone(),
        _ => Vec::new(),
    };
    let asked = |steps: &armscript::kinematics::Steps, after| Asked {
        seq: r.seq,
        steps: std::array::from_fn(|i| steps[i]),
        speed,
        after,
    };
    let mut all = vec![asked(&steps, after)];
    all.extend(rest.iter().map(|s| asked(s, true)));
    Some(all)
}

/// The number of a host's HOME line (a homing cycle: its ticks are the
/// board's own, not asked tick by tick).
pub fn home_of(line: &str) -> Option<u16> {
    parse_request(line.as_bytes())
        .ok()
        .filter(|r| matches!(r.cmd, Command::Home { .. }))
        .map(|r| r.seq)
}

/// Whether a board's line is the final answer to number `seq` (not a
/// heartbeat).
pub fn answers(line: &str, seq: u16) -> bool {
    parse_reply(line.as_bytes())
        .is_ok_and(|r| r.seq == seq && !matches!(r.reply, Reply::Busy { .. }))
}

/// Whether a line from the host opens a session (HELLO).
pub fn is_hello(line: &str) -> bool {
    parse_request(line.as_bytes()).is_ok_and(|r| matches!(r.cmd, Command::Hello { .. }))
}

/// The number a board's line answers and whether it ends a motion there:
/// `Some(true)` when every step was made, `Some(false)` when it ended
/// otherwise or never ran (K).
pub fn end_of(line: &str) -> Option<(u16, bool)> {
    let r = parse_reply(line.as_bytes()).ok()?;
    match r.reply {
        Reply::Done { why, .. } | Reply::Ended { why, .. } => Some((r.seq, why == Why::End)),
        Reply::Skipped => Some((r.seq, false)),
        _ => None,
    }
}
