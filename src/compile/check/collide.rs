//! The check's view of the world (`arm check --world W`, and `arm run`,
//! which checks in the world it runs in): each motion the check plans from
//! a known pose is sent, command by command, to a simulator of its own in
//! that world — the simulator the run uses, so its motor-step
//! interpolation and its collision queries ([`crate::world::geometry`])
//! decide, and the check cannot disagree with the run about a collision.
//! Only motions that no sensor can stop are followed; a search or a
//! closing grip ends where a sensor says, known only as it runs. Where the
//! waist is not known but the other motors are, a straight line (which
//! never turns the waist) is followed against the floor alone: the floor's
//! height is the same at every waist angle.

use crate::kinematics::{Arm, MAX_MOTORS, Motors, Steps};
use crate::machine::MachineError;
use crate::machine::sim::{Clear, Sim};
use crate::motion::Plan;
use crate::world::World;

/// A collision the check found: what runs into what, and the step counters
/// where the arm would stop, short of it.
pub(super) struct Met {
    pub message: String,
    pub at: Steps,
}

/// Two simulators: one in the world, one with only its floor.
pub(super) struct Collide {
    world: Sim,
    floor: Sim,
    /// The motor that turns the arm's plane.
    turn: Motors,
}

impl Collide {
    pub(super) fn new(arm: &Arm, world: &World) -> Collide {
        let mut in_world = Sim::new(arm.clone(), Box::new(world.clone()));
        // The run's simulator takes these answers (`Coverage::clear`).
        in_world.learn();
        Collide {
            world: in_world,
            floor: Sim::new(arm.clone(), Box::new(World::default())),
            turn: arm.roles().turn,
        }
    }

    /// The commands the world answered clear, for the run's simulator
    /// (the floor's are of another world, and are not kept).
    pub(super) fn clear(&self) -> Option<std::rc::Rc<Clear>> {
        self.world
            .clear()
            .filter(|c| !c.is_empty())
            .map(std::rc::Rc::new)
    }

    /// The collision a plan from `pose` certainly meets, if any; else
    /// where it ends when it was followed to its end (`pose` with its
    /// unknown motors at zero, plus the plan's steps: [`Plan::end`] from
    /// there, which the simulator has counted), `None` where it cannot be
    /// known (a sensor may stop the motion, or the pose is not known enough).
    pub(super) fn meets(
        &mut self,
        pose: &[Option<i64>; MAX_MOTORS],
        plan: &Plan,
    ) -> Result<Option<Steps>, Met> {
        let commands: std::rc::Rc<[Steps]> = match plan {
            Plan::Ptp(d) => std::rc::Rc::new([*d]),
            Plan::Line {
                increments,
                guard: None,
                ..
            } => increments.clone(),
            Plan::Sweep(t) => t.iter().map(|(_, d)| *d).collect(),
            // A sensor ends these: where, the run finds out.
            Plan::Line { guard: Some(_), .. } | Plan::GripClose { .. } => return Ok(None),
            Plan::Range | Plan::Speed(_) | Plan::Temperature(_) | Plan::Wait(_) => return Ok(None),
        };
        let known = pose.iter().all(Option::is_some);
        let but_waist = pose
            .iter()
            .enumerate()
            .all(|(m, k)| self.turn.contains(m) || k.is_some());
        let sim = match plan {
            _ if known => &mut self.world,
            Plan::Line { .. } if but_waist => &mut self.floor,
            _ => return Ok(None),
        };
        sim.set_counters(Steps(pose.map(|k| k.unwrap_or(0))));
        match sim.follow(&commands) {
            // Made whole: no condition stops a command `follow` makes.
            Ok(()) => Ok(Some(sim.counters())),
            Err(MachineError::Collision { message, .. }) => Err(Met {
                message,
                at: sim.counters(),
            }),
            // The simulator fails a motion only by a collision.
            Err(
                MachineError::Sensor(_)
                | MachineError::Io(_)
                | MachineError::Board(_)
                | MachineError::Stalled { .. }
                | MachineError::Cancelled { .. },
            ) => Ok(None),
        }
    }
}
