//! The runtime: one run of a script end to end, as a library call — check
//! it (with the `--set` values), build the host over a machine, run it,
//! collect the report, the trace, the sensor events, the sweeps and the
//! final pose. The CLI, the REPL, the tests and the benchmarks use this.

use crate::compile::{self, Context, Source, instr::Program};
use crate::diag::Error;
use crate::kinematics::{Arm, JointNames, Pose, Steps};
use crate::machine::Machine;
use crate::machine::sim::{Environment, Sim};
use crate::motion::host::{Host, Watch};
pub use crate::motion::record::CsvTrace;
use crate::motion::record::{Frames, SensorEvent, TraceLayout, TraceRow, TraceSink};
use crate::motion::results::SweepResult;
use crate::profile::Profile;
use crate::value::Value;
use crate::vm::{Budgets, Exec};
use crate::world::World;
use std::cell::RefCell;
use std::io::Write;
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

mod json;
pub use json::{Diagnostic, JsonRun, exact_pose, failed_run};

/// How to run.
pub struct RunOptions {
    pub profile: Profile,
    /// `--set name=value`.
    pub sets: Vec<(String, Value)>,
    pub budgets: Budgets,
    pub cancel: Arc<AtomicBool>,
    /// Where `print` goes.
    pub output: Box<dyn Write>,
    /// Keep the trace rows.
    pub trace: bool,
    /// Keep at most this many trace rows, thinned evenly
    /// ([`crate::motion::record::Frames`]); `None`: all of them.
    pub max_rows: Option<usize>,
    /// Write the trace rows here as CSV, as they are made (`--trace FILE`).
    pub csv: Option<CsvTrace>,
    /// Watches the run as it happens (`--realtime`, the progress line).
    pub watch: Option<Box<dyn Watch>>,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            profile: Profile::rm101(),
            sets: vec![],
            budgets: Budgets::default(),
            cancel: Arc::new(AtomicBool::new(false)),
            output: Box::new(std::io::sink()),
            trace: true,
            max_rows: None,
            csv: None,
            watch: None,
        }
    }
}

/// What a run produced; on error, everything up to the error.
#[derive(Debug, Clone)]
pub struct RunResult {
    pub report: Vec<(String, Value)>,
    pub trace: Vec<TraceRow>,
    pub pose: Pose,
    /// The arm's joint names, in the order of `pose.joints`.
    pub names: &'static JointNames,
    /// The trace's columns.
    pub layout: &'static TraceLayout,
    pub held: Option<String>,
    /// Each sweep's result (profile, edges, centre, fit), in order, when
    /// the trace is kept.
    pub sweeps: Vec<SweepResult>,
    /// The step counters the run started from (the trace's rows are relative).
    pub start: Steps,
    /// Sensor events (conditions met, rangings), when the trace is kept.
    pub events: Vec<SensorEvent>,
    pub error: Option<Error>,
    /// Step commands made in all: more than `trace` holds when it was thinned.
    pub made: u64,
    /// The run's whole time on the arm's clock, seconds: until everything
    /// sent was answered (docs/profile.md, "Timing"); up to the error if
    /// it stopped early.
    pub duration_s: f64,
    /// What the host noted for the run's end (a search's speed clamped).
    pub notes: Vec<String>,
}

impl RunResult {
    /// A run that stopped before anything moved.
    fn before_start(arm: &Arm, start: Steps, error: Error) -> RunResult {
        RunResult {
            report: vec![],
            trace: vec![],
            pose: arm.pose(&start),
            names: arm.joint_names(),
            layout: TraceLayout::of(arm),
            held: None,
            sweeps: vec![],
            start,
            events: vec![],
            error: Some(error),
            made: 0,
            duration_s: 0.0,
            notes: vec![],
        }
    }

    /// The report as `arm run` prints it after a run that finished: one
    /// `name = value` line each (nothing after an error).
    /// Seconds the run takes on the arm (docs/profile.md, "Timing"): the
    /// host's clock when everything it sent has ended.
    pub fn duration_s(&self) -> f64 {
        self.duration_s
    }

    pub fn report_text(&self) -> String {
        if self.error.is_some() {
            return String::new();
        }
        report_text(&self.report)
    }
}

/// A report as `arm run` and the REPL print it: one `name = value` line each.
pub fn report_text(report: &[(String, Value)]) -> String {
    report.iter().map(|(k, v)| format!("{k} = {v}\n")).collect()
}

/// Compile and check a script for a profile, from home, whatever its
/// `param`s will be.
pub fn check(src: &Source, profile: &Profile) -> Result<Program, Error> {
    compile::compile(src, &Arm::new(profile.clone()))
}

/// Compile and check a script from home, whatever its `param`s will be
/// (`arm check`): the checked program, or every independent error.
pub fn check_all(src: &Source, profile: &Profile) -> Result<Program, Vec<Error>> {
    check_all_in(src, profile, None, None)
}

/// As [`check_all`], following known motions in a world (`arm check
/// --world`; the check refuses a collision it knows of), with the values
/// `--set` gives (`None`: whatever they will be).
pub fn check_all_in(
    src: &Source,
    profile: &Profile,
    world: Option<Rc<World>>,
    sets: Option<&[(String, Value)]>,
) -> Result<Program, Vec<Error>> {
    let ctx = Context {
        start: Some(Steps::ZERO),
        params: sets.map(<[_]>::to_vec),
        world,
        ..Context::default()
    };
    if let Some(sets) = sets
        && let Ok(p) = compile::lower(src, &Arm::new(profile.clone()), &ctx)
    {
        check_sets(&p, sets, src).map_err(|e| vec![e])?;
    }
    match compile::analyse(src, &Arm::new(profile.clone()), &ctx) {
        (Some(p), _) => Ok(p),
        (None, errors) => Err(errors),
    }
}

/// Compile a script, check `--set` against its `param`s, and check the
/// whole program from a start pose (a real arm's journaled counters;
/// `None`: unknown) with the values `--set` gives.
pub fn check_run(
    src: &Source,
    profile: &Profile,
    start: Option<Steps>,
    sets: &[(String, Value)],
) -> Result<Program, Error> {
    check_run_in(src, profile, start, sets, None)
}

/// As [`check_run`], following known motions in the world the run will
/// meet (`None`: free space): a collision the check knows of is refused
/// before anything moves.
pub fn check_run_in(
    src: &Source,
    profile: &Profile,
    start: Option<Steps>,
    sets: &[(String, Value)],
    world: Option<Rc<World>>,
) -> Result<Program, Error> {
    let ctx = Context {
        start,
        params: Some(sets.to_vec()),
        world,
        ..Context::default()
    };
    let arm = Arm::new(profile.clone());
    let mut program = compile::lower(src, &arm, &ctx)?;
    check_sets(&program, sets, src)?;
    program.coverage = compile::check_program(&program, &arm, &ctx)?;
    Ok(program)
}

/// Run a compiled program on the simulator in an environment.
pub fn run_sim(program: &Program, env: Box<dyn Environment>, opts: RunOptions) -> RunResult {
    let arm = Arm::new(opts.profile.clone());
    let mut sim = Sim::new(arm, env);
    // The check followed the known motions in its world: where that is
    // this world, its answers are the run's.
    if let Some(clear) = &program.coverage.clear {
        sim.take_clear(clear);
    }
    run_on(program, Box::new(sim), opts)
}

/// Output shared with the caller, who reads it back (`print` output in
/// tests and in the docs' examples).
#[derive(Clone, Default)]
pub struct Captured(pub Rc<RefCell<Vec<u8>>>);

impl Captured {
    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.0.borrow()).into_owned()
    }
}

impl Write for Captured {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.borrow_mut().extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

/// The trace's rows, sensor events and sweep results, shared with the caller.
#[derive(Clone, Default)]
pub struct SharedTrace(
    pub Rc<RefCell<Vec<TraceRow>>>,
    pub Rc<RefCell<Vec<SensorEvent>>>,
    pub Rc<RefCell<Vec<SweepResult>>>,
);

impl TraceSink for SharedTrace {
    fn row(&mut self, row: &TraceRow) {
        self.0.borrow_mut().push(*row);
    }
    fn event(&mut self, event: &SensorEvent) {
        self.1.borrow_mut().push(event.clone());
    }
    fn sweep(&mut self, result: &SweepResult) {
        self.2.borrow_mut().push(result.clone());
    }
}

/// Run a compiled program on any machine, starting from home.
pub fn run_on(program: &Program, machine: Box<dyn Machine>, opts: RunOptions) -> RunResult {
    run_on_at(program, machine, opts, Steps::ZERO)
}

/// Run a compiled program on a machine whose arm stands at `start` (step counters).
pub fn run_on_at(
    program: &Program,
    machine: Box<dyn Machine>,
    opts: RunOptions,
    start: Steps,
) -> RunResult {
    run_debugged(program, machine, opts, start, None)
}

/// As [`run_on_at`], with a debugger attached when `stops` is given
/// (`arm run --break`, docs/debugging.md).
pub fn run_debugged<'p>(
    program: &'p Program,
    machine: Box<dyn Machine>,
    opts: RunOptions,
    start: Steps,
    stops: Option<Box<dyn crate::vm::Stops + 'p>>,
) -> RunResult {
    let arm = Arm::new(opts.profile.clone());
    let mut host = Host::new(arm, machine);
    host.start_at(start);
    host.set_cancel(opts.cancel.clone());
    host.set_watch(opts.watch);
    let frames = Rc::new(RefCell::new(Frames::new(
        opts.max_rows.unwrap_or(usize::MAX),
    )));
    let csv_error = opts.csv.as_ref().map(|c| c.error());
    host.set_trace(Box::new(RunTrace {
        frames: opts.trace.then(|| frames.clone()),
        csv: opts.csv,
        cancel: opts.cancel.clone(),
    }));
    let exec = Exec::new(host, opts.output, opts.budgets);
    for (k, _) in &opts.sets {
        if !program.params.iter().any(|p| p.name == *k) {
            let e = Error::new(
                crate::diag::Phase::Usage,
                crate::diag::Code::UnknownName,
                unknown_param(program, k),
            )
            .help("`--set` gives values to the script's `param`s only");
            return RunResult::before_start(exec.host.borrow().arm(), start, e);
        }
    }
    let ran = crate::script::run_program_with(program, &exec, &opts.sets, None, stops);
    let (pose, names, layout, held, made, duration_s, notes) = {
        let mut h = exec.host.borrow_mut();
        // Dropping the sink flushes the CSV.
        h.set_trace(Box::new(crate::motion::record::NoTrace));
        // When the last reply is in: a final settle on the clock.
        let (names, layout) = (h.arm().joint_names(), h.layout());
        (
            h.pose(),
            names,
            layout,
            h.machine_mut().held(),
            h.commands(),
            h.clock().end(),
            h.notes().to_vec(),
        )
    };
    let frames = std::mem::replace(&mut *frames.borrow_mut(), Frames::new(0));
    let (rows, events, sweeps) = frames.finish();
    let mut error = ran.error;
    // A trace that could not be written stopped the run (as Ctrl-C would):
    // its error is the run's.
    if let Some(e) = csv_error.and_then(|e| e.borrow_mut().take()) {
        error = Some(crate::diag::out::error(&e, "the trace"));
    }
    RunResult {
        report: ran.report,
        trace: rows,
        pose,
        names,
        layout,
        held,
        sweeps,
        start,
        events,
        error,
        made,
        duration_s,
        notes,
    }
}

/// A run's trace: the kept frames (for `--html` and the tests), the CSV
/// stream (for `--trace`), either or both.
struct RunTrace {
    frames: Option<Rc<RefCell<Frames>>>,
    csv: Option<CsvTrace>,
    /// Set when the CSV cannot be written: the run stops at its next step.
    cancel: Arc<AtomicBool>,
}

impl TraceSink for RunTrace {
    fn keeps_rows(&self) -> bool {
        self.frames.is_some() || self.csv.is_some()
    }
    fn row(&mut self, row: &TraceRow) {
        if let Some(f) = &self.frames {
            f.borrow_mut().row(row);
        }
        if let Some(c) = &mut self.csv {
            c.row(row);
            if c.error().borrow().is_some() {
                self.cancel
                    .store(true, std::sync::atomic::Ordering::Relaxed);
            }
        }
    }
    fn event(&mut self, event: &SensorEvent) {
        if let Some(f) = &self.frames {
            f.borrow_mut().event(event);
        }
    }
    fn sweep(&mut self, result: &SweepResult) {
        if let Some(f) = &self.frames {
            f.borrow_mut().sweep(result);
        }
    }
}

impl Drop for RunTrace {
    fn drop(&mut self) {
        if let Some(c) = &mut self.csv {
            c.flush();
        }
    }
}

/// The message for a `--set` of a name that is no `param`.
pub fn unknown_param(program: &Program, name: &str) -> String {
    let known: Vec<&str> = program.params.iter().map(|p| p.name.as_str()).collect();
    if known.is_empty() {
        format!("--set {name}: the script declares no `param`s")
    } else {
        format!(
            "--set {name}: the script has no `param {name}` (it has: {})",
            known.join(", ")
        )
    }
}

/// `--set` names only the script's `param`s, gives each with a default a
/// value of the default's type, and gives every one without a default —
/// unless the script asks `defined(name)`, and so handles its absence
/// itself. A usage error (exit 64) before anything moves.
pub fn check_sets(program: &Program, sets: &[(String, Value)], src: &Source) -> Result<(), Error> {
    use crate::diag::{Code, Phase};
    for (k, v) in sets {
        let Some(p) = program.params.iter().find(|p| p.name == *k) else {
            return Err(Error::new(
                Phase::Usage,
                Code::UnknownName,
                unknown_param(program, k),
            ));
        };
        // A `param` with a default has the default's type.
        if let Some(want) = p.kind
            && v.type_name() != want
        {
            let line = program.lines.line(p.span.start);
            return Err(Error::new(
                Phase::Usage,
                Code::BadParam,
                format!(
                    "--set {k}={v}: `param {k}` is {want} (as its default, {}:{line}), not {}",
                    src.name,
                    v.type_name()
                ),
            )
            .help(format!(
                "give {want}; `--set` reads a number, `true` or `false`, and anything else as a string"
            )));
        }
    }
    for p in &program.params {
        let optional = p.has_default
            || program
                .code
                .iter()
                .any(|i| matches!(i, crate::compile::instr::Instr::Defined(s) if *s == p.slot));
        if !optional && !sets.iter().any(|(k, _)| *k == p.name) {
            let line = program.lines.line(p.span.start);
            return Err(Error::new(
                Phase::Usage,
                Code::MissingParam,
                format!(
                    "{}:{line}: `param {}` has no default: give it with --set {}=VALUE",
                    src.name, p.name, p.name
                ),
            ));
        }
    }
    Ok(())
}

/// A `--set` value as the command line gives it: a number, `true`/`false`,
/// or else a string.
#[derive(Debug, Clone, PartialEq)]
pub enum SetValue {
    Num(f64),
    Bool(bool),
    Str(String),
}

impl From<&SetValue> for Value {
    fn from(v: &SetValue) -> Value {
        match v {
            SetValue::Num(n) => Value::Num(*n),
            SetValue::Bool(b) => Value::Bool(*b),
            SetValue::Str(s) => Value::Str(Rc::from(s.as_str())),
        }
    }
}

/// `--set NAME=VALUE` as a parameter and its value (a clap value parser).
pub fn parse_set(s: &str) -> Result<(String, SetValue), String> {
    let Some((k, v)) = s.split_once('=') else {
        return Err(format!("{s}: expected NAME=VALUE"));
    };
    let v = v.trim();
    let value = match v {
        "true" => SetValue::Bool(true),
        "false" => SetValue::Bool(false),
        _ => match v.parse::<f64>() {
            Ok(n) if n.is_finite() => SetValue::Num(n),
            _ => SetValue::Str(v.to_string()),
        },
    };
    Ok((k.trim().to_string(), value))
}

/// `--set` values as the run gives them to its `param`s.
pub fn set_values(sets: &[(String, SetValue)]) -> Vec<(String, Value)> {
    sets.iter()
        .map(|(k, v)| (k.clone(), Value::from(v)))
        .collect()
}

/// The trace as CSV text, header first.
pub fn trace_csv(r: &RunResult) -> String {
    crate::motion::record::trace_csv(r.layout, &r.trace)
}

impl RunResult {
    /// The seconds its `wait`s dwelt (taken on a board, not on the
    /// simulator): what a time estimate adds to the motion's.
    pub fn dwell_seconds(&self) -> f64 {
        self.events
            .iter()
            .map(|e| match e.kind {
                crate::motion::record::EventKind::Dwell { seconds } => seconds,
                _ => 0.0,
            })
            .sum()
    }
}
