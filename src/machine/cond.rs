//! Stop conditions on the fingertip sensors: the [`Cond`] a step command
//! carries (the board evaluates it at every motor step, as a truth table),
//! and [`SENSORS`], the one table of the names a script may write for them.

use super::Sensors;
use std::fmt;

/// A light beam.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Beam {
    Upper,
    Lower,
}

/// A touch switch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Finger {
    Left,
    Right,
}

/// A stop condition on the sensors, evaluated by the machine at every motor step.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub enum Cond {
    /// The beam is blocked.
    Blocked(Beam),
    /// The switch is closed.
    Touch(Finger),
    Not(Box<Cond>),
    And(Box<Cond>, Box<Cond>),
    Or(Box<Cond>, Box<Cond>),
}

impl Cond {
    /// Evaluate on a sensor reading.
    pub fn holds(&self, s: &Sensors) -> bool {
        match self {
            Cond::Blocked(Beam::Upper) => s.upper_blocked,
            Cond::Blocked(Beam::Lower) => s.lower_blocked,
            Cond::Touch(Finger::Left) => s.touch_left,
            Cond::Touch(Finger::Right) => s.touch_right,
            Cond::Not(c) => !c.holds(s),
            Cond::And(a, b) => a.holds(s) && b.holds(s),
            Cond::Or(a, b) => a.holds(s) || b.holds(s),
        }
    }
}

impl fmt::Display for Cond {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // The name a script writes, where one stands for the condition.
        if let Some(s) = SENSORS.iter().find(|s| (s.cond)() == *self) {
            return f.write_str(s.name);
        }
        match self {
            Cond::Not(c) => write!(f, "not {c}"),
            Cond::And(a, b) => write!(f, "({a} and {b})"),
            Cond::Or(a, b) => write!(f, "({a} or {b})"),
            // Every single beam and switch has a name in the table.
            other => write!(f, "{other:?}"),
        }
    }
}

/// A sensor name a script may write, what it means, and its condition.
#[derive(Debug, Clone, Copy)]
pub struct Sensor {
    pub name: &'static str,
    pub doc: &'static str,
    pub cond: fn() -> Cond,
}

fn upper() -> Cond {
    Cond::Blocked(Beam::Upper)
}
fn lower() -> Cond {
    Cond::Blocked(Beam::Lower)
}
fn not_upper() -> Cond {
    Cond::Not(Box::new(upper()))
}
fn not_lower() -> Cond {
    Cond::Not(Box::new(lower()))
}
fn left() -> Cond {
    Cond::Touch(Finger::Left)
}
fn right() -> Cond {
    Cond::Touch(Finger::Right)
}
fn either() -> Cond {
    Cond::Or(Box::new(left()), Box::new(right()))
}
fn both() -> Cond {
    Cond::And(Box::new(left()), Box::new(right()))
}

/// Sensor names usable in conditions and expressions. Where two names stand
/// for one condition, the first is the one messages show.
pub static SENSORS: &[Sensor] = &[
    Sensor {
        name: "light",
        doc: "the upper light beam between the fingers is blocked",
        cond: upper,
    },
    Sensor {
        name: "clear",
        doc: "the upper light beam is clear",
        cond: not_upper,
    },
    Sensor {
        name: "light_upper",
        doc: "the upper beam is blocked",
        cond: upper,
    },
    Sensor {
        name: "light_lower",
        doc: "the lower beam is blocked",
        cond: lower,
    },
    Sensor {
        name: "clear_upper",
        doc: "the upper beam is clear",
        cond: not_upper,
    },
    Sensor {
        name: "clear_lower",
        doc: "the lower beam is clear",
        cond: not_lower,
    },
    Sensor {
        name: "touch",
        doc: "either touch switch is closed",
        cond: either,
    },
    Sensor {
        name: "touch_left",
        doc: "the left finger's switch is closed",
        cond: left,
    },
    Sensor {
        name: "touch_right",
        doc: "the right finger's switch is closed",
        cond: right,
    },
    Sensor {
        name: "touch_both",
        doc: "both touch switches are closed",
        cond: both,
    },
];

/// The condition a sensor name stands for.
pub fn sensor_cond(name: &str) -> Option<Cond> {
    SENSORS.iter().find(|s| s.name == name).map(|s| (s.cond)())
}

/// Whether a name is a sensor's.
pub fn is_sensor(name: &str) -> bool {
    SENSORS.iter().any(|s| s.name == name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_condition_shows_as_its_first_name() {
        for s in SENSORS {
            let shown = (s.cond)().to_string();
            let first = SENSORS
                .iter()
                .find(|t| (t.cond)() == (s.cond)())
                .map(|t| t.name);
            assert_eq!(Some(shown.as_str()), first, "{}", s.name);
        }
        let c = Cond::Not(Box::new(both()));
        assert_eq!(c.to_string(), "not touch_both");
        let c = Cond::And(Box::new(upper()), Box::new(left()));
        assert_eq!(c.to_string(), "(light and touch_left)");
    }
}
