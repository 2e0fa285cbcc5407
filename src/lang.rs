//! The language's words: the statement table (every command, its words,
//! parameters, units and ranges) and the keywords. The parser's messages,
//! the compiler's validation, `:help`, completion and the "did you mean"
//! hints all read this one table.

/// What a parameter's value means.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    Mm,
    Deg,
    Count,
    Steps,
    Plain,
    Celsius,
}

impl Unit {
    pub fn suffix(self) -> &'static str {
        match self {
            Unit::Mm => " mm",
            Unit::Deg => "°",
            Unit::Count | Unit::Plain => "",
            Unit::Steps => " steps",
            Unit::Celsius => " °C",
        }
    }
}

/// One `key=value` parameter.
#[derive(Debug, Clone, Copy)]
pub struct ParamSpec {
    pub name: &'static str,
    pub unit: Unit,
    pub required: bool,
    /// Inclusive range checked where the value enters (at compile time when it
    /// is constant, otherwise when the statement runs).
    pub range: Option<(f64, f64)>,
    pub doc: &'static str,
}

const fn p(name: &'static str, unit: Unit, doc: &'static str) -> ParamSpec {
    ParamSpec {
        name,
        unit,
        required: false,
        range: None,
        doc,
    }
}

const fn req(name: &'static str, unit: Unit, doc: &'static str) -> ParamSpec {
    ParamSpec {
        name,
        unit,
        required: true,
        range: None,
        doc,
    }
}

const fn ranged(mut s: ParamSpec, lo: f64, hi: f64) -> ParamSpec {
    s.range = Some((lo, hi));
    s
}

/// The positional part of a command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Positional {
    None,
    /// One of these words, required.
    Word(&'static [&'static str]),
    /// One of these words, optional.
    OptWord(&'static [&'static str]),
    /// A number (expression), required.
    Value(Unit, Option<(f64, f64)>),
    /// Any expression (a message), required.
    Message,
}

/// A command of the language.
#[derive(Debug, Clone, Copy)]
pub struct StatementSpec {
    pub name: &'static str,
    pub usage: &'static str,
    pub summary: &'static str,
    pub positional: Positional,
    pub params: &'static [ParamSpec],
    /// Exactly one of these must be given (the travel bound of a line move).
    pub one_of: &'static [&'static str],
    pub until: bool,
    pub bind: bool,
}

/// Largest number of increments one straight move may have.
pub const MAX_COUNT: f64 = 100_000.0;
/// Largest straight increment, mm.
pub const MAX_INCREMENT_MM: f64 = 50.0;
const LEN: f64 = 10_000.0;

pub const BOUNDS_H: &[&str] = &["count", "max", "to"];

pub static STATEMENTS: &[StatementSpec] = &[
    StatementSpec {
        name: "home",
        usage: "home",
        summary: "point-to-point to the profile's home pose (RM-101: waist 0°, shoulder 45°, elbow 45°, hand level, gripper open)",
        positional: Positional::None,
        params: &[],
        one_of: &[],
        until: false,
        bind: false,
    },
    StatementSpec {
        name: "joints",
        usage: "joints [waist=<deg>] [shoulder=<deg>] [elbow=<deg>]",
        summary: "point-to-point to absolute joint angles (theta1, theta2, theta3); the wrist keeps the hand level",
        positional: Positional::None,
        params: &[
            p("waist", Unit::Deg, "waist angle, positive to the right"),
            p("shoulder", Unit::Deg, "theta2: upper arm above horizontal"),
            p(
                "elbow",
                Unit::Deg,
                "theta3: forearm below the upper arm's extension",
            ),
        ],
        one_of: &[],
        until: false,
        bind: false,
    },
    StatementSpec {
        name: "move",
        usage: "move x=<mm> z=<mm> [waist=<deg>]",
        summary: "point-to-point to a wrist position relative to the shoulder axis (inverse kinematics), hand level",
        positional: Positional::None,
        params: &[
            req(
                "x",
                Unit::Mm,
                "wrist distance in front of the shoulder axis",
            ),
            req("z", Unit::Mm, "wrist height above the shoulder axis"),
            p("waist", Unit::Deg, "waist angle, positive to the right"),
        ],
        one_of: &[],
        until: false,
        bind: false,
    },
    StatementSpec {
        name: "hmove",
        usage: "hmove [z=<mm>] dx=<mm> (count=<n> | max=<mm> | to=<mm>) [until <condition>] [else { … }]",
        summary: "straight horizontal wrist move at height z by the paper's method (3.5)-(3.9)",
        positional: Positional::None,
        params: &[
            ranged(
                p(
                    "z",
                    Unit::Mm,
                    "the line's height (default: the wrist's current Z)",
                ),
                -LEN,
                LEN,
            ),
            ranged(
                req("dx", Unit::Mm, "increment along X; negative moves back"),
                -MAX_INCREMENT_MM,
                MAX_INCREMENT_MM,
            ),
            ranged(
                p("count", Unit::Count, "number of increments"),
                0.0,
                MAX_COUNT,
            ),
            ranged(p("max", Unit::Mm, "travel bound"), 0.0, LEN),
            ranged(p("to", Unit::Mm, "end X"), -LEN, LEN),
        ],
        one_of: BOUNDS_H,
        until: true,
        bind: true,
    },
    StatementSpec {
        name: "vmove",
        usage: "vmove up|down dz=<mm> [x=<mm>] (count=<n> | max=<mm> | to=<mm>) [until <condition>] [else { … }]",
        summary: "straight vertical wrist move at distance x by the paper's method (3.10)-(3.13)",
        positional: Positional::Word(&["up", "down"]),
        params: &[
            ranged(
                req(
                    "dz",
                    Unit::Mm,
                    "increment size (positive; the word gives the direction)",
                ),
                0.0,
                MAX_INCREMENT_MM,
            ),
            ranged(
                p(
                    "x",
                    Unit::Mm,
                    "the line's X (default: the wrist's current X)",
                ),
                -LEN,
                LEN,
            ),
            ranged(
                p("count", Unit::Count, "number of increments"),
                0.0,
                MAX_COUNT,
            ),
            ranged(p("max", Unit::Mm, "travel bound"), 0.0, LEN),
            ranged(p("to", Unit::Mm, "end Z"), -LEN, LEN),
        ],
        one_of: BOUNDS_H,
        until: true,
        bind: true,
    },
    StatementSpec {
        name: "turn",
        usage: "turn <deg> | turn by=<deg>",
        summary: "turn the waist to an absolute angle, or by an amount",
        positional: Positional::None,
        params: &[
            p(
                "to",
                Unit::Deg,
                "absolute waist angle, positive to the right",
            ),
            p("by", Unit::Deg, "relative turn"),
        ],
        one_of: &["to", "by"],
        until: false,
        bind: false,
    },
    StatementSpec {
        name: "grip",
        usage: "grip open | grip until touch [max=<steps>] | grip width=<mm>",
        summary: "open the gripper, close it until both touch switches close (`touch` here means both; name one switch, or `touch_left or touch_right`, to stop at the first), or set its opening",
        positional: Positional::OptWord(&["open"]),
        params: &[
            ranged(
                p(
                    "max",
                    Unit::Steps,
                    "most closing steps (default: fully closed)",
                ),
                0.0,
                100_000.0,
            ),
            ranged(p("width", Unit::Mm, "gripper opening"), 0.0, LEN),
        ],
        one_of: &[],
        until: true,
        bind: false,
    },
    StatementSpec {
        name: "sweep",
        usage: "sweep [from=<deg>] [to=<deg>] step=<deg> [-> name]",
        summary: "turn the waist in steps, ranging at each; the result holds the profile, the nearest direction and distance, the nearest object's edges and centre, and its fitted direction, distance, width and shape",
        positional: Positional::None,
        params: &[
            p("from", Unit::Deg, "first waist angle (default -40)"),
            p("to", Unit::Deg, "last waist angle (default 40)"),
            ranged(req("step", Unit::Deg, "angle step"), 0.04, 90.0),
        ],
        one_of: &[],
        until: false,
        bind: true,
    },
    StatementSpec {
        name: "range",
        usage: "range [-> name]",
        summary: "one ultrasonic reading in the waist's direction",
        positional: Positional::None,
        params: &[],
        one_of: &[],
        until: false,
        bind: true,
    },
    StatementSpec {
        name: "speed",
        usage: "speed <n>",
        summary: "the speed setting sent with every step command (the paper's first field, 10)",
        positional: Positional::Value(Unit::Plain, None),
        params: &[],
        one_of: &[],
        until: false,
        bind: false,
    },
    StatementSpec {
        name: "temperature",
        usage: "temperature <deg C>",
        summary: "the air temperature the host assumes for the speed-of-sound correction",
        positional: Positional::Value(Unit::Celsius, Some((-40.0, 60.0))),
        params: &[],
        one_of: &[],
        until: false,
        bind: false,
    },
    StatementSpec {
        name: "fail",
        usage: "fail <message>",
        summary: "stop the run with a runtime error (exit 70) saying the message and where the arm is; join text and numbers with `+`",
        positional: Positional::Message,
        params: &[],
        one_of: &[],
        until: false,
        bind: false,
    },
];

/// Look a command up by name.
pub fn find(name: &str) -> Option<&'static StatementSpec> {
    STATEMENTS.iter().find(|s| s.name == name)
}

/// The forms of the keyword statements, for help lines.
pub static KEYWORD_USAGE: &[(&str, &str)] = &[
    ("let", "let name = <expr>"),
    ("param", "param name [= <expr>]"),
    ("if", "if <condition> { … } [else { … }]"),
    ("else", "if <condition> { … } else { … }"),
    ("while", "while <condition> { … }"),
    ("repeat", "repeat <n> { … }"),
    ("print", "print <expr>, …"),
    ("report", "report name=<expr> …"),
    ("use", "use \"file.rhai\""),
    ("rhai", "rhai { … }"),
];

/// The form of a statement or keyword statement, by its first word.
pub fn usage_of(word: &str) -> Option<&'static str> {
    find(word).map(|s| s.usage).or_else(|| {
        KEYWORD_USAGE
            .iter()
            .find(|(k, _)| *k == word)
            .map(|(_, u)| *u)
    })
}

/// Keywords, for completion and "did you mean".
pub static KEYWORDS: &[&str] = &[
    "let", "param", "if", "else", "repeat", "while", "until", "and", "or", "not", "true", "false",
    "print", "report", "rhai", "use",
];


#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggestions() {
        assert_eq!(
            crate::diag::did_you_mean("hmov", STATEMENTS.iter().map(|s| s.name)),
            Some("hmove")
        );
        assert_eq!(
            crate::diag::did_you_mean("lihgt", crate::machine::SENSORS.iter().map(|s| s.name)),
            Some("light")
        );
        assert_eq!(
            crate::diag::did_you_mean("zzzzzz", STATEMENTS.iter().map(|s| s.name)),
            None
        );
    }
}
