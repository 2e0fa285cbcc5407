//! The `arm` command line: argument parsing, file reading, rendering and exit
//! codes only; everything else is the library's.
//! Exit codes: 0 ok, 64 usage, 65 script error, 70 runtime error, 74 I/O.

use armscript::compile::Source;
use armscript::diag::{self, Error, Phase};
use armscript::profile::Profile;
use armscript::run::{self, RunOptions};
use armscript::vm::Limits;
use armscript::world::World;
use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

const EX_USAGE: u8 = 64;
const EX_IO: u8 = 74;

#[derive(Parser)]
#[command(
    name = "arm",
    version,
    about = "armscript: program sensor-guided stepper robot arms"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(clap::Args)]
struct Common {
    /// The script (.arm).
    file: PathBuf,
    /// A robot profile (TOML); default: the built-in RM-101.
    #[arg(long, value_name = "FILE")]
    profile: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a script on the simulator.
    Run {
        #[command(flatten)]
        common: Common,
        /// A world file (TOML); default: the built-in world.
        #[arg(long, value_name = "W.toml")]
        world: Option<PathBuf>,
        /// Write the step trace as CSV to a file, or `-` for standard output.
        #[arg(long, value_name = "OUT.csv|-")]
        trace: Option<String>,
        /// Print one JSON object at the end (status, report, pose, held).
        #[arg(long)]
        json: bool,
        /// Give a script `param` a value: --set name=value (repeatable).
        #[arg(long = "set", value_name = "NAME=VALUE")]
        sets: Vec<String>,
        /// Stop the run after this many seconds.
        #[arg(long, value_name = "SECS")]
        timeout: Option<f64>,
        /// Instruction budget of the run.
        #[arg(long, value_name = "N")]
        max_instructions: Option<u64>,
    },
    /// Parse, compile and check a script; moves nothing.
    Check {
        #[command(flatten)]
        common: Common,
    },
    /// Print the instruction stream, one instruction per line with its source line.
    Compile {
        #[command(flatten)]
        common: Common,
    },
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { EX_USAGE } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match cli.command {
        Cmd::Check { common } => match load(&common) {
            Ok((src, profile)) => match run::check(&src, &profile) {
                Ok(_) => {
                    println!("{}: ok", src.name);
                    ExitCode::SUCCESS
                }
                Err(e) => fail(&e, &src),
            },
            Err(code) => code,
        },
        Cmd::Compile { common } => match load(&common) {
            Ok((src, profile)) => match run::check(&src, &profile) {
                Ok(p) => {
                    print!("{}", p.disassemble());
                    ExitCode::SUCCESS
                }
                Err(e) => fail(&e, &src),
            },
            Err(code) => code,
        },
        Cmd::Run {
            common,
            world,
            trace,
            json,
            sets,
            timeout,
            max_instructions,
        } => cmd_run(common, world, trace, json, sets, timeout, max_instructions),
    }
}

/// Print an error and return its exit code.
fn fail(e: &Error, src: &Source) -> ExitCode {
    eprint!("{}", diag::render(e, &src.name, &src.text));
    ExitCode::from(e.phase.exit_code() as u8)
}

fn usage(msg: &str) -> ExitCode {
    eprintln!("arm: {msg}");
    ExitCode::from(EX_USAGE)
}

fn read(path: &Path, what: &str) -> Result<String, ExitCode> {
    let bytes = std::fs::read(path).map_err(|e| {
        eprintln!("arm: cannot read {what} {}: {e}", path.display());
        ExitCode::from(EX_IO)
    })?;
    let name = path.display().to_string();
    Source::from_bytes(name.clone(), bytes)
        .map(|s| s.text)
        .map_err(|e| fail(&e, &Source::new(name, "")))
}

fn load(common: &Common) -> Result<(Source, Profile), ExitCode> {
    let text = read(&common.file, "script")?;
    let name = common.file.display().to_string();
    let mut src = Source::new(name, text);
    if let Some(dir) = common.file.parent() {
        src = src.with_dir(if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        });
    }
    let profile = match &common.profile {
        None => Profile::rm101(),
        Some(p) => {
            let text = read(p, "profile")?;
            Profile::from_toml(&text).map_err(|e| {
                let err = Error::new(
                    Phase::Script,
                    diag::Code::BadParam,
                    format!("bad profile: {}", e.message),
                );
                let err = match e.span {
                    Some(s) => err.at(armscript::syntax::ast::Span::new(s.start, s.end)),
                    None => err,
                };
                eprint!("{}", diag::render(&err, &p.display().to_string(), &text));
                ExitCode::from(EX_USAGE)
            })?
        }
    };
    Ok((src, profile))
}

#[allow(clippy::too_many_arguments)]
fn cmd_run(
    common: Common,
    world: Option<PathBuf>,
    trace: Option<String>,
    json: bool,
    sets: Vec<String>,
    timeout: Option<f64>,
    max_instructions: Option<u64>,
) -> ExitCode {
    let mut parsed_sets = vec![];
    for s in &sets {
        let Some((k, v)) = s.split_once('=') else {
            return usage(&format!("--set {s}: expected NAME=VALUE"));
        };
        parsed_sets.push((k.trim().to_string(), run::parse_set_value(v.trim())));
    }
    if let Some(t) = timeout
        && !(t.is_finite() && t > 0.0)
    {
        return usage(&format!(
            "--timeout {t}: expected a positive number of seconds"
        ));
    }
    let (src, profile) = match load(&common) {
        Ok(x) => x,
        Err(c) => return c,
    };
    let world = match &world {
        None => armscript::world::default_world(),
        Some(path) => {
            let text = match read(path, "world") {
                Ok(t) => t,
                Err(c) => return c,
            };
            match World::from_toml(&text) {
                Ok(w) => w,
                Err(e) => {
                    let err = Error::new(
                        Phase::Script,
                        diag::Code::BadParam,
                        format!("bad world: {}", e.message),
                    );
                    let err = match e.span {
                        Some(s) => err.at(armscript::syntax::ast::Span::new(s.start, s.end)),
                        None => err,
                    };
                    eprint!("{}", diag::render(&err, &path.display().to_string(), &text));
                    return ExitCode::from(EX_USAGE);
                }
            }
        }
    };
    let program = match run::check(&src, &profile) {
        Ok(p) => p,
        Err(e) => return fail(&e, &src),
    };
    for (k, _) in &parsed_sets {
        if !program.params.iter().any(|p| &p.name == k) {
            let known: Vec<&str> = program.params.iter().map(|p| p.name.as_str()).collect();
            return usage(&format!(
                "--set {k}: the script has no `param {k}`{}",
                if known.is_empty() {
                    String::new()
                } else {
                    format!(" (it has: {})", known.join(", "))
                }
            ));
        }
    }
    for p in &program.params {
        if !p.has_default && !parsed_sets.iter().any(|(k, _)| *k == p.name) {
            let (line, _) = diag::line_col(&src.text, p.span.start);
            return usage(&format!(
                "{}:{line}: `param {}` has no default: give it with --set {}=VALUE",
                src.name, p.name, p.name
            ));
        }
    }
    let cancel = Arc::new(AtomicBool::new(false));
    {
        let c = cancel.clone();
        let _ = ctrlc::set_handler(move || c.store(true, Ordering::Relaxed));
    }
    if let Some(t) = timeout {
        let c = cancel.clone();
        std::thread::spawn(move || {
            std::thread::sleep(std::time::Duration::from_secs_f64(t));
            c.store(true, Ordering::Relaxed);
        });
    }
    let mut limits = Limits::default();
    if let Some(n) = max_instructions {
        limits.max_instructions = n;
    }
    let trace_to_stdout = trace.as_deref() == Some("-");
    let output: Box<dyn std::io::Write> = if json || trace_to_stdout {
        Box::new(std::io::stderr())
    } else {
        Box::new(std::io::stdout())
    };
    let opts = RunOptions {
        profile,
        sets: parsed_sets,
        limits,
        cancel,
        output,
        trace: trace.is_some(),
    };
    let result = run::run_sim(&program, Box::new(world), opts);
    if let Some(t) = &trace {
        let csv = run::trace_csv(&result.trace);
        if t == "-" {
            print!("{csv}");
        } else if let Err(e) = std::fs::write(t, csv) {
            eprintln!("arm: cannot write the trace to {t}: {e}");
            return ExitCode::from(EX_IO);
        }
    }
    if json {
        println!("{}", json_result(&result, &src));
    } else if result.error.is_none() && !result.report.is_empty() {
        for (k, v) in &result.report {
            println!("{k} = {v}");
        }
    }
    match &result.error {
        None => ExitCode::SUCCESS,
        Some(e) => {
            if e.phase == Phase::Script && e.span.is_none() {
                return usage(&e.message);
            }
            fail(e, &src)
        }
    }
}

fn json_result(r: &run::RunResult, src: &Source) -> serde_json::Value {
    use serde_json::json;
    let report: serde_json::Map<String, serde_json::Value> = r
        .report
        .iter()
        .map(|(k, v)| (k.clone(), v.to_json()))
        .collect();
    let p = &r.pose;
    let mut out = json!({
        "status": if r.error.is_none() { "ok" } else { "error" },
        "report": report,
        "pose": {
            "waist": p.waist, "shoulder": p.shoulder, "elbow": p.elbow,
            "wrist": p.wrist, "x": p.x, "z": p.z, "grip": p.grip_mm,
        },
        "held": r.held,
    });
    if let Some(e) = &r.error {
        let (line, column) = match e.span {
            Some(s) => {
                let text = e.file.as_ref().map_or(src.text.as_str(), |f| f.1.as_str());
                let (l, c) = diag::line_col(text, s.start);
                (json!(l), json!(c))
            }
            None => (json!(null), json!(null)),
        };
        out["error"] = json!({
            "message": e.message,
            "code": e.code.id(),
            "line": line,
            "column": column,
            "help": e.help,
        });
    }
    out
}
