//! The fields of `pose` and of what `-> name` binds, read off the values
//! the motion layer makes (`motion::results`: each result's one conversion
//! to an `.arm` map), so completion and hover cannot name a field that is
//! not there.

use crate::kinematics::Arm;
use crate::lang::Kind;
use crate::motion::results::{LineOutcome, PoseInfo, Ranging, SweepFit, SweepResult};
use crate::motion::sweep::{Estimate, Shape};
use crate::value::Value;

fn keys(v: &Value) -> Vec<String> {
    match v {
        Value::Map(m) => m.keys().map(|k| k.to_string()).collect(),
        _ => vec![],
    }
}

/// The fields of `pose`.
pub fn pose(arm: &Arm) -> Vec<String> {
    keys(&Value::from(&PoseInfo::at(
        arm,
        &crate::kinematics::Steps::ZERO,
    )))
}

/// The fields of a point (`point`, `here`): a pose, as `make_point` and
/// the VM's `Pose` make it.
pub fn point(arm: &Arm) -> Vec<String> {
    pose(arm)
}

/// The fields of a statement's result (empty: it has none). Every kind is
/// named: a new one must say what its `-> name` holds.
pub fn result(kind: Kind, arm: &Arm) -> Vec<String> {
    match kind {
        Kind::HMove | Kind::VMove => keys(&Value::from(&LineOutcome {
            found: false,
            increments: 0,
            pose: PoseInfo::at(arm, &crate::kinematics::Steps::ZERO),
            edge: None,
        })),
        Kind::Range => keys(&Value::from(&Ranging {
            direction: 0.0,
            echo: None,
        })),
        Kind::Sweep => {
            let estimate = Estimate {
                shape: Shape::Flat,
                direction: 0.0,
                distance: 0.0,
                width: 0.0,
                complete: true,
            };
            keys(&Value::from(&SweepResult {
                profile: vec![],
                fit: Some(SweepFit {
                    nearest_direction: 0.0,
                    nearest_distance: 0.0,
                    left_edge: 0.0,
                    right_edge: 0.0,
                    centre: 0.0,
                    readings: 0,
                    estimate,
                }),
            }))
        }
        Kind::Home
        | Kind::Joints
        | Kind::Move
        | Kind::Turn
        | Kind::Grip
        | Kind::Speed
        | Kind::Temperature
        | Kind::Wait
        | Kind::Fail
        | Kind::Point
        | Kind::Here
        | Kind::Goto => vec![],
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::profile::Profile;

    #[test]
    fn the_fields_scripts_read() {
        let arm = Arm::new(Profile::rm101());
        assert!(pose(&arm).contains(&"tip_x".to_string()));
        assert!(result(Kind::HMove, &arm).contains(&"found".to_string()));
        assert!(result(Kind::Sweep, &arm).contains(&"centre".to_string()));
        assert!(result(Kind::Range, &arm).contains(&"distance".to_string()));
        assert!(result(Kind::Home, &arm).is_empty());
        // What the table says binds a result has fields, and the rest none.
        for k in Kind::ALL {
            assert_eq!(!result(*k, &arm).is_empty(), k.spec().bind, "{k:?}");
        }
    }
}
