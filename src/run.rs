//! One run of a script, end to end, as a library call: compile and check,
//! build the host over a machine, run the VM, collect the report, the trace
//! and the final pose. The CLI, the tests and the benchmarks use this.

use crate::compile::{self, Source, instr::Program};
use crate::diag::{Error, Phase};
use crate::kinematics::{Arm, Pose, Steps};
use crate::machine::Machine;
use crate::machine::sim::{Environment, Sim};
use crate::profile::Profile;
use crate::vm::host::{Host, SensorEvent, TraceRow};
use crate::value::Value;
use crate::vm::{Limits, Vm};
use std::cell::RefCell;
use std::io::Write;
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// How to run.
pub struct RunOptions {
    pub profile: Profile,
    /// `--set name=value`.
    pub sets: Vec<(String, Value)>,
    pub limits: Limits,
    pub cancel: Arc<AtomicBool>,
    /// Where `print` goes.
    pub output: Box<dyn Write>,
    /// Keep the trace rows.
    pub trace: bool,
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            profile: Profile::rm101(),
            sets: vec![],
            limits: Limits::default(),
            cancel: Arc::new(AtomicBool::new(false)),
            output: Box::new(std::io::sink()),
            trace: true,
        }
    }
}

/// What a run produced; on error, everything up to the error.
#[derive(Debug, Clone)]
pub struct RunResult {
    pub report: Vec<(String, Value)>,
    pub trace: Vec<TraceRow>,
    pub pose: Pose,
    pub held: Option<String>,
    /// Each sweep's result map (profile, edges, centre, fit), in order,
    /// when the trace is kept.
    pub sweeps: Vec<Value>,
    /// The step counters the run started from (the trace's rows are relative).
    pub start: Steps,
    /// Sensor events (conditions met, rangings), when the trace is kept.
    pub events: Vec<SensorEvent>,
    pub error: Option<Error>,
}

impl RunResult {
    /// A run that stopped before anything moved.
    fn before_start(start: Steps, pose: Pose, error: Error) -> RunResult {
        RunResult {
            report: vec![],
            trace: vec![],
            pose,
            held: None,
            sweeps: vec![],
            start,
            events: vec![],
            error: Some(error),
        }
    }

    /// The report as `arm run` prints it after a run that finished: one
    /// `name = value` line each (nothing after an error).
    pub fn report_text(&self) -> String {
        if self.error.is_some() {
            return String::new();
        }
        self.report
            .iter()
            .map(|(k, v)| format!("{k} = {v}\n"))
            .collect()
    }
}

/// A `--set` value: a number, `true`/`false`, or else a string.
pub fn parse_set_value(s: &str) -> Value {
    match s {
        "true" => Value::Bool(true),
        "false" => Value::Bool(false),
        _ => match s.parse::<f64>() {
            Ok(v) if v.is_finite() => Value::Num(v),
            _ => Value::Str(Rc::from(s)),
        },
    }
}

/// Compile and check a script for a profile.
pub fn check(src: &Source, profile: &Profile) -> Result<Program, Error> {
    compile::compile(src, &Arm::new(profile.clone()))
}

/// Compile and check a script from a start pose (a real arm's journaled counters).
pub fn check_at(src: &Source, profile: &Profile, start: Steps) -> Result<Program, Error> {
    compile::compile_at(src, &Arm::new(profile.clone()), Some(start))
}

/// Run a compiled program on the simulator in an environment.
pub fn run_sim(program: &Program, env: Box<dyn Environment>, opts: RunOptions) -> RunResult {
    let arm = Arm::new(opts.profile.clone());
    let sim = Sim::new(arm, env);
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
    pub Rc<RefCell<Vec<Value>>>,
);

impl crate::vm::host::TraceSink for SharedTrace {
    fn row(&mut self, row: &TraceRow) {
        self.0.borrow_mut().push(*row);
    }
    fn event(&mut self, event: &SensorEvent) {
        self.1.borrow_mut().push(event.clone());
    }
    fn sweep(&mut self, result: &Value) {
        self.2.borrow_mut().push(result.clone());
    }
}

/// Run a compiled program on any machine, starting from home.
pub fn run_on(program: &Program, machine: Box<dyn Machine>, opts: RunOptions) -> RunResult {
    run_on_at(program, machine, opts, [0; 6])
}

/// Run a compiled program on a machine whose arm stands at `start` (step counters).
pub fn run_on_at(
    program: &Program,
    machine: Box<dyn Machine>,
    opts: RunOptions,
    start: Steps,
) -> RunResult {
    let arm = Arm::new(opts.profile.clone());
    let mut host = Host::new(arm, machine);
    host.counters = start;
    host.cancel = opts.cancel.clone();
    let trace = SharedTrace::default();
    if opts.trace {
        host.trace = Box::new(trace.clone());
    }
    let mut vm = Vm::new(program, host);
    vm.limits = opts.limits;
    vm.set_output(opts.output);
    for (k, v) in opts.sets {
        if let Err(m) = vm.set_param(&k, v) {
            let e = Error::new(Phase::Script, crate::diag::Code::UnknownName, m)
                .help("`--set` gives values to the script's `param`s only");
            return RunResult::before_start(start, vm.host.borrow().pose(), e);
        }
    }
    if !program.rhai.is_empty() {
        match crate::script::Engine::load(program, &opts.cancel) {
            Ok(engine) => vm.set_script_host(Box::new(engine)),
            Err(e) => {
                return RunResult::before_start(start, vm.host.borrow().pose(), e);
            }
        }
    }
    let result = vm.run();
    let pose = vm.host.borrow().pose();
    let held = vm.host.borrow_mut().machine.held();
    let rows = std::mem::take(&mut *trace.0.borrow_mut());
    let sweeps = std::mem::take(&mut *trace.2.borrow_mut());
    let events = std::mem::take(&mut *trace.1.borrow_mut());
    let (report, error) = match result {
        Ok(o) => (o.report, None),
        Err(e) => (vm.take_report(), Some(e)),
    };
    RunResult {
        report,
        trace: rows,
        pose,
        held,
        sweeps,
        start,
        events,
        error,
    }
}

/// The trace as CSV text, header first.
pub fn trace_csv(rows: &[TraceRow]) -> String {
    let mut s = String::with_capacity(rows.len() * 80 + 64);
    s.push_str(crate::vm::host::TRACE_HEADER);
    s.push('\n');
    for r in rows {
        s.push_str(&r.csv());
        s.push('\n');
    }
    s
}
