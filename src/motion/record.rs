//! What a run records as it goes: a trace row per step command (the format
//! golden tests pin), the sensor events (a condition met, a ranging) and
//! each sweep's result. Where they go is a [`TraceSink`]: nowhere, a vector,
//! a file, the REPL's rolling window.

use super::results::SweepResult;
use crate::kinematics::{Pose, Steps};

/// One row of the trace: a step command and the pose after it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceRow {
    pub line: usize,
    pub speed: u32,
    /// The steps each motor made (relative, as the command said).
    pub steps: Steps,
    pub pose: Pose,
}

/// The trace CSV header (the format golden tests compare).
pub const TRACE_HEADER: &str = "line,speed,m1,m2,m3,m4,m5,m6,waist,shoulder,elbow,x,z";

impl TraceRow {
    /// The row as CSV, 4 decimals.
    pub fn csv(&self) -> String {
        let s = &self.steps;
        let p = &self.pose;
        format!(
            "{},{},{},{},{},{},{},{},{:.4},{:.4},{:.4},{:.4},{:.4}",
            self.line,
            self.speed,
            s[0],
            s[1],
            s[2],
            s[3],
            s[4],
            s[5],
            p.waist + 0.0,
            p.shoulder + 0.0,
            p.elbow + 0.0,
            p.x + 0.0,
            p.z + 0.0
        )
    }
}

/// The trace as CSV text, header first.
pub fn trace_csv(rows: &[TraceRow]) -> String {
    let mut s = String::with_capacity(rows.len() * 80 + 64);
    s.push_str(TRACE_HEADER);
    s.push('\n');
    for r in rows {
        s.push_str(&r.csv());
        s.push('\n');
    }
    s
}

/// Where trace rows go.
pub trait TraceSink {
    /// Whether rows are kept at all (the host skips computing them if not).
    fn keeps_rows(&self) -> bool {
        true
    }
    fn row(&mut self, row: &TraceRow);
    /// A sensor event (kept for the pictures; most sinks drop them).
    fn event(&mut self, _event: &SensorEvent) {}
    /// A sweep's analysed result (kept for the pictures; most sinks drop them).
    fn sweep(&mut self, _result: &SweepResult) {}
}

/// Something the sensors told during a run, and where in the trace.
#[derive(Debug, Clone, PartialEq)]
pub struct SensorEvent {
    /// Trace rows before it: 0 is the start pose, k the pose after row k − 1.
    pub frame: usize,
    /// Source line of the statement that caused it.
    pub line: usize,
    pub kind: EventKind,
}

#[derive(Debug, Clone, PartialEq)]
pub enum EventKind {
    /// A step command stopped at the first motor step at which its condition
    /// (shown as written, e.g. `light`) held.
    Fired(String),
    /// A ranging at this waist angle: the distance from the waist axis, or
    /// none (no echo).
    Range {
        direction: f64,
        distance: Option<f64>,
    },
    /// A `wait` of this many seconds (taken in real time on a board, none
    /// on the simulator: the seconds are kept for a time estimate).
    Dwell { seconds: f64 },
}

impl TraceSink for Vec<TraceRow> {
    fn row(&mut self, row: &TraceRow) {
        self.push(*row);
    }
}

/// A sink that drops everything.
pub struct NoTrace;
impl TraceSink for NoTrace {
    fn keeps_rows(&self) -> bool {
        false
    }
    fn row(&mut self, _: &TraceRow) {}
}
