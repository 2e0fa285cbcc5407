//! The `arm` command line: argument parsing, file reading, rendering and exit
//! codes only; everything else is the library's.
//! Exit codes: 0 ok, 64 usage, 65 script error, 70 runtime error, 74 I/O.

use armscript::compile::Source;
use armscript::diag::{self, Error, Phase};
use armscript::explain;
use armscript::machine::journal;
use armscript::kinematics::{Arm, Steps};
use armscript::machine::board::{self, Board, BoardOptions, Faults};
use armscript::machine::serial::{self, Serial, SerialOptions};
use armscript::machine::sim::Sim;
use armscript::machine::{Machine, MachineError};
use armscript::plot;
use armscript::profile::Profile;
use armscript::repl;
use armscript::run::{self, RunOptions};
use armscript::vm::Limits;
use armscript::vm::host::Host;
use armscript::world::World;
use clap::{Parser, Subcommand};
use std::io::Write as _;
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

/// The board's serial line and the step journal.
#[derive(clap::Args)]
struct PortArgs {
    /// The board's serial port (or the link of `arm board`).
    #[arg(long, value_name = "PATH")]
    port: String,
    /// Line speed.
    #[arg(long, value_name = "N", default_value_t = 115_200)]
    baud: u32,
    /// The step journal; default: $XDG_STATE_HOME/armscript/PORT.journal
    /// (or ~/.local/state/armscript/).
    #[arg(long, value_name = "FILE")]
    state: Option<PathBuf>,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum ViewArg {
    Side,
    Top,
    Both,
}

/// The simulator (in a world) or a board on a serial port.
#[derive(clap::Args)]
struct TargetArgs {
    /// A world file (TOML); default: the built-in world.
    #[arg(long, value_name = "W.toml", conflicts_with = "port")]
    world: Option<PathBuf>,
    /// Drive the board on this serial port instead of the simulator.
    #[arg(long, value_name = "PATH")]
    port: Option<String>,
    /// Line speed of --port.
    #[arg(long, value_name = "N", default_value_t = 115_200, requires = "port")]
    baud: u32,
    /// The step journal of --port; default: $XDG_STATE_HOME/armscript/PORT.journal.
    #[arg(long, value_name = "FILE", requires = "port")]
    state: Option<PathBuf>,
}

impl TargetArgs {
    fn target(self) -> Target {
        match self.port {
            Some(port) => Target::Board(PortArgs {
                port,
                baud: self.baud,
                state: self.state,
            }),
            None => Target::Sim(self.world),
        }
    }
}

/// What `arm run` writes besides the report, and its limits.
#[derive(clap::Args)]
struct RunFlags {
    /// Write the step trace as CSV to a file, or `-` for standard output.
    #[arg(long, value_name = "OUT.csv|-")]
    trace: Option<String>,
    /// Write a page that replays the run (self-contained HTML: views, slider, trace, report).
    #[arg(long, value_name = "OUT.html")]
    html: Option<PathBuf>,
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
}

#[derive(Subcommand)]
enum Cmd {
    /// Run a script on the simulator, or on a board with --port.
    Run {
        #[command(flatten)]
        common: Common,
        #[command(flatten)]
        target: TargetArgs,
        #[command(flatten)]
        flags: RunFlags,
    },
    /// Run a script on the simulator and draw it as SVG: side view (wrist
    /// path, arm, objects in section) and top view (sweeps, edges, centre, outlines).
    Plot {
        #[command(flatten)]
        common: Common,
        /// A world file (TOML); default: the built-in world.
        #[arg(long, value_name = "W.toml")]
        world: Option<PathBuf>,
        /// Give a script `param` a value: --set name=value (repeatable).
        #[arg(long = "set", value_name = "NAME=VALUE")]
        sets: Vec<String>,
        /// Where to write the SVG (`-`: standard output).
        #[arg(short, long, value_name = "OUT.svg|-")]
        output: PathBuf,
        /// Which view to draw.
        #[arg(long, value_enum, default_value_t = ViewArg::Both)]
        view: ViewArg,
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
    /// Serve the simulator as a board on a pseudo-terminal at PATH until stopped.
    Board {
        /// Where to put the link (a symlink to the pty) for `--port`.
        #[arg(long, value_name = "PATH")]
        link: PathBuf,
        /// A world file (TOML); default: the built-in world.
        #[arg(long, value_name = "W.toml")]
        world: Option<PathBuf>,
        /// A robot profile (TOML); default: the built-in RM-101.
        #[arg(long, value_name = "FILE")]
        profile: Option<PathBuf>,
        /// Multiply motion times (1: real time; 0: as fast as possible).
        #[arg(long, value_name = "F", default_value_t = 1.0)]
        time_scale: f64,
        /// Inject faults, e.g. corrupt-reply=3,drop-reply=5,reset-in=4,hang-in=6.
        #[arg(long, value_name = "SPEC", hide = true)]
        fault: Option<String>,
    },
    /// Explain an error code at length (e.g. `arm explain A013`); without one, list them.
    Explain {
        /// The code, as errors show it: A001…A020.
        code: Option<String>,
    },
    /// Type statements and watch the arm move: the simulator, or a board with --port.
    Repl {
        #[command(flatten)]
        target: TargetArgs,
        /// A robot profile (TOML); default: the built-in RM-101.
        #[arg(long, value_name = "FILE")]
        profile: Option<PathBuf>,
        /// With piped input, show each line after the prompt, as a terminal would.
        #[arg(long)]
        echo: bool,
    },
    /// List the serial ports of this system.
    Ports,
    /// Declare that the arm stands at its home pose (put there by hand).
    Zero {
        #[command(flatten)]
        link: PortArgs,
    },
    /// Say where the arm on a board stands, from the step journal.
    Where {
        #[command(flatten)]
        link: PortArgs,
        /// A robot profile (TOML); default: the built-in RM-101.
        #[arg(long, value_name = "FILE")]
        profile: Option<PathBuf>,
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
            target,
            flags,
        } => cmd_run(common, target.target(), flags),
        Cmd::Plot {
            common,
            world,
            sets,
            output,
            view,
        } => cmd_plot(common, world, sets, &output, view),
        Cmd::Board {
            link,
            world,
            profile,
            time_scale,
            fault,
        } => cmd_board(&link, world, profile, time_scale, fault),
        Cmd::Explain { code: None } => {
            print!("{}", explain::index());
            ExitCode::SUCCESS
        }
        Cmd::Explain { code: Some(c) } => match explain::lookup(&c) {
            Ok(code) => {
                print!("{}", explain::text(code));
                ExitCode::SUCCESS
            }
            Err(msg) => usage(&msg),
        },
        Cmd::Repl {
            target,
            profile,
            echo,
        } => cmd_repl(target.target(), profile, echo),
        Cmd::Ports => match serial::list_ports() {
            Ok(ports) if ports.is_empty() => {
                println!("no serial ports found");
                ExitCode::SUCCESS
            }
            Ok(ports) => {
                for p in ports {
                    println!("{p}");
                }
                ExitCode::SUCCESS
            }
            Err(e) => {
                eprintln!("arm: cannot list the serial ports: {e}");
                ExitCode::from(EX_IO)
            }
        },
        Cmd::Zero { link } => match open_board(&link, Arc::new(AtomicBool::new(false))) {
            Ok((mut board, _)) => match board.zero() {
                Ok(()) => {
                    println!(
                        "the arm on {} stands at home: step counters zeroed (board boot {:08X})",
                        link.port,
                        board.boot()
                    );
                    ExitCode::SUCCESS
                }
                Err(e) => io_fail(&e),
            },
            Err(code) => code,
        },
        Cmd::Where { link, profile } => {
            let profile = match load_profile(profile.as_deref()) {
                Ok(p) => p,
                Err(code) => return code,
            };
            match open_board(&link, Arc::new(AtomicBool::new(false))) {
                Ok((board, Ok(c))) => {
                    let mut host = Host::new(Arm::new(profile), Box::new(board));
                    host.counters = c;
                    println!("counters {}", c.map(|x| x.to_string()).join(" "));
                    println!("{}", host.where_text());
                    ExitCode::SUCCESS
                }
                Ok((_, Err(why))) => unknown_position(&link.port, &why),
                Err(code) => code,
            }
        }
    }
}

/// Where a run goes.
enum Target {
    Sim(Option<PathBuf>),
    Board(PortArgs),
}

fn io_fail(e: &MachineError) -> ExitCode {
    eprintln!("arm: {e}");
    ExitCode::from(EX_IO)
}

/// Open the port, shake hands, read the journal.
fn open_board(
    link: &PortArgs,
    cancel: Arc<AtomicBool>,
) -> Result<(Serial, Result<Steps, String>), ExitCode> {
    let state = match link
        .state
        .clone()
        .or_else(|| journal::default_path(&link.port))
    {
        Some(s) => s,
        None => {
            return Err(usage(
                "no state directory ($XDG_STATE_HOME and $HOME are unset): give --state FILE",
            ));
        }
    };
    let opts = SerialOptions {
        baud: link.baud,
        ..SerialOptions::default()
    };
    serial::connect(&link.port, opts, &state, cancel).map_err(|e| io_fail(&e))
}

fn unknown_position(port: &str, why: &str) -> ExitCode {
    let e = Error::new(
        Phase::Runtime,
        diag::Code::Machine,
        format!("the arm's position is unknown, so it will not move: {why}"),
    )
    .help(format!(
        "put the arm at its home pose (waist 0°, shoulder 45°, elbow 45°, gripper open), \
         then run `arm zero --port {port}`"
    ));
    eprint!("{}", diag::render(&e, "arm", ""));
    ExitCode::from(e.phase.exit_code() as u8)
}

fn cmd_repl(target: Target, profile: Option<PathBuf>, echo: bool) -> ExitCode {
    let arm = match load_profile(profile.as_deref()) {
        Ok(p) => Arm::new(p),
        Err(code) => return code,
    };
    let mut run_args = profile.map_or(String::new(), |p| format!(" --profile {}", p.display()));
    let cancel = Arc::new(AtomicBool::new(false));
    // What `:plot` and `:html` draw: the simulator's world; nothing for a board.
    let mut drawn = World::default();
    let (machine, start): (Box<dyn Machine>, Steps) = match &target {
        Target::Sim(w) => match load_world(w.as_deref()) {
            Ok(world) => {
                if let Some(w) = w {
                    run_args.push_str(&format!(" --world {}", w.display()));
                }
                drawn = world.clone();
                (Box::new(Sim::new(arm.clone(), Box::new(world))), [0; 6])
            }
            Err(code) => return code,
        },
        Target::Board(link) => match open_board(link, cancel.clone()) {
            Ok((board, Ok(start))) => {
                run_args.push_str(&format!(" --port {}", link.port));
                (Box::new(board), start)
            }
            Ok((_, Err(why))) => return unknown_position(&link.port, &why),
            Err(code) => return code,
        },
    };
    let setup = repl::Setup {
        arm,
        machine,
        start,
        run_args,
        out: repl::Out::new(Box::new(std::io::stdout())),
        cancel,
        running: Arc::new(AtomicBool::new(false)),
        world: drawn,
    };
    ExitCode::from(repl::run(setup, echo).clamp(0, 255) as u8)
}

fn cmd_board(
    link: &Path,
    world: Option<PathBuf>,
    profile: Option<PathBuf>,
    time_scale: f64,
    fault: Option<String>,
) -> ExitCode {
    if !(time_scale.is_finite() && time_scale >= 0.0) {
        return usage(&format!(
            "--time-scale {time_scale}: expected a number 0 or more"
        ));
    }
    let faults = match fault.as_deref().map(Faults::parse).transpose() {
        Ok(f) => f.unwrap_or_default(),
        Err(m) => return usage(&format!("--fault: {m}")),
    };
    let world = match load_world(world.as_deref()) {
        Ok(w) => w,
        Err(code) => return code,
    };
    let profile = match load_profile(profile.as_deref()) {
        Ok(p) => p,
        Err(code) => return code,
    };
    let sim = Sim::new(Arm::new(profile), Box::new(world));
    let opts = BoardOptions {
        time_scale,
        faults,
        ..BoardOptions::default()
    };
    let stop = Arc::new(AtomicBool::new(false));
    {
        let s = stop.clone();
        let _ = ctrlc::set_handler(move || s.store(true, Ordering::Relaxed));
    }
    let board = Board::new(Box::new(sim), opts);
    let served = board::emulate(link, board, &stop, |l| {
        println!("link {} -> {}", l.path().display(), l.device());
        eprintln!(
            "arm board: serving the simulator on {}; Ctrl-C stops",
            l.path().display()
        );
        let _ = std::io::stdout().flush();
    });
    match served {
        Ok(board) => {
            print!("{}", board.summary());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("arm board: {}: {e}", link.display());
            ExitCode::from(EX_IO)
        }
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
    armscript::compile::source_from_bytes(name.clone(), bytes)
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
    let profile = load_profile(common.profile.as_deref())?;
    Ok((src, profile))
}

fn load_profile(path: Option<&Path>) -> Result<Profile, ExitCode> {
    Ok(match path {
        None => Profile::rm101(),
        Some(p) => {
            let text = read(p, "profile")?;
            Profile::from_toml(&text)
                .map_err(|e| bad_file("profile", &e.message, e.span, p, &text))?
        }
    })
}

fn load_world(path: Option<&Path>) -> Result<World, ExitCode> {
    let Some(path) = path else {
        return Ok(armscript::world::default_world());
    };
    let text = read(path, "world")?;
    World::from_toml(&text).map_err(|e| bad_file("world", &e.message, e.span, path, &text))
}

/// A profile or world file that could not be used, pointing at its key.
fn bad_file(
    what: &str,
    message: &str,
    span: Option<std::ops::Range<usize>>,
    path: &Path,
    text: &str,
) -> ExitCode {
    let err = Error::new(
        Phase::Script,
        diag::Code::BadParam,
        format!("bad {what}: {message}"),
    );
    let err = match span {
        Some(s) => err.at(armscript::source::Span::new(s.start, s.end)),
        None => err,
    }
    .help(format!(
        "fix the {what} file; docs/{} lists its keys and units",
        if what == "world" {
            "worlds.md"
        } else {
            "profile.md"
        }
    ));
    eprint!("{}", diag::render(&err, &path.display().to_string(), text));
    ExitCode::from(EX_USAGE)
}

/// `--set NAME=VALUE` arguments as parameter values.
fn parse_sets(sets: &[String]) -> Result<Vec<(String, armscript::value::Value)>, ExitCode> {
    let mut parsed = vec![];
    for s in sets {
        let Some((k, v)) = s.split_once('=') else {
            return Err(usage(&format!("--set {s}: expected NAME=VALUE")));
        };
        parsed.push((k.trim().to_string(), run::parse_set_value(v.trim())));
    }
    Ok(parsed)
}

/// `--set` names only the script's `param`s, and gives every required one.
fn check_sets(
    program: &armscript::compile::instr::Program,
    parsed_sets: &[(String, armscript::value::Value)],
    src: &Source,
) -> Result<(), ExitCode> {
    for (k, _) in parsed_sets {
        if !program.params.iter().any(|p| &p.name == k) {
            let known: Vec<&str> = program.params.iter().map(|p| p.name.as_str()).collect();
            return Err(usage(&format!(
                "--set {k}: the script has no `param {k}`{}",
                if known.is_empty() {
                    String::new()
                } else {
                    format!(" (it has: {})", known.join(", "))
                }
            )));
        }
    }
    for p in &program.params {
        // A `param` without a default is required, unless the script asks
        // `defined(name)`: then it handles its absence itself.
        let optional = p.has_default
            || program
                .code
                .iter()
                .any(|i| matches!(i, armscript::compile::instr::Instr::Defined(s) if *s == p.slot));
        if !optional && !parsed_sets.iter().any(|(k, _)| *k == p.name) {
            let (line, _) = armscript::source::line_col(&src.text, p.span.start);
            return Err(usage(&format!(
                "{}:{line}: `param {}` has no default: give it with --set {}=VALUE",
                src.name, p.name, p.name
            )));
        }
    }
    Ok(())
}

/// `arm plot`: run on the simulator, draw the run (even a failed one, up to
/// its error), then report the error if there was one.
fn cmd_plot(
    common: Common,
    world: Option<PathBuf>,
    sets: Vec<String>,
    output: &Path,
    view: ViewArg,
) -> ExitCode {
    let sets = match parse_sets(&sets) {
        Ok(s) => s,
        Err(c) => return c,
    };
    let (src, profile) = match load(&common) {
        Ok(x) => x,
        Err(c) => return c,
    };
    let world = match load_world(world.as_deref()) {
        Ok(w) => w,
        Err(c) => return c,
    };
    let program = match run::check(&src, &profile) {
        Ok(p) => p,
        Err(e) => return fail(&e, &src),
    };
    if let Err(code) = check_sets(&program, &sets, &src) {
        return code;
    }
    let arm = Arm::new(profile.clone());
    let opts = RunOptions {
        profile,
        sets,
        ..RunOptions::default()
    };
    let result = run::run_sim(&program, Box::new(world.clone()), opts);
    let view = match view {
        ViewArg::Side => plot::View::Side,
        ViewArg::Top => plot::View::Top,
        ViewArg::Both => plot::View::Both,
    };
    let svg = plot::svg(&arm, &world, &result, view);
    let written = if output == Path::new("-") {
        std::io::stdout().write_all(svg.as_bytes())
    } else {
        std::fs::write(output, svg)
    };
    if let Err(e) = written {
        eprintln!("arm: cannot write the plot to {}: {e}", output.display());
        return ExitCode::from(EX_IO);
    }
    match &result.error {
        None => ExitCode::SUCCESS,
        Some(e) if e.phase == Phase::Script && e.span.is_none() => usage(&e.message),
        Some(e) => fail(e, &src),
    }
}

fn cmd_run(common: Common, target: Target, flags: RunFlags) -> ExitCode {
    let RunFlags {
        trace,
        html,
        json,
        sets,
        timeout,
        max_instructions,
    } = flags;
    let parsed_sets = match parse_sets(&sets) {
        Ok(s) => s,
        Err(c) => return c,
    };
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
    let world_path = match &target {
        Target::Sim(w) => w.clone(),
        Target::Board(_) => None,
    };
    let world = match &target {
        Target::Sim(w) => match load_world(w.as_deref()) {
            Ok(w) => Some(w),
            Err(c) => return c,
        },
        Target::Board(_) => None,
    };
    // From home on the simulator; on a board, first from an unknown pose, so
    // a broken script never opens the port.
    let first = match &target {
        Target::Sim(_) => run::check(&src, &profile),
        Target::Board(_) => armscript::compile::compile_at(&src, &Arm::new(profile.clone()), None),
    };
    let mut program = match first {
        Ok(p) => p,
        Err(e) => return fail(&e, &src),
    };
    if let Err(code) = check_sets(&program, &parsed_sets, &src) {
        return code;
    }
    let cancel = Arc::new(AtomicBool::new(false));
    {
        let c = cancel.clone();
        let _ = ctrlc::set_handler(move || c.store(true, Ordering::Relaxed));
    }
    // What the replay page draws: the simulator's world; nothing for a board.
    let mut drawn = World::default();
    let (machine, start): (Box<dyn Machine>, Steps) = match (&target, world) {
        (Target::Board(link), _) => match open_board(link, cancel.clone()) {
            Ok((board, Ok(start))) => {
                program = match run::check_at(&src, &profile, start) {
                    Ok(p) => p,
                    Err(e) => return fail(&e, &src),
                };
                (Box::new(board), start)
            }
            Ok((_, Err(why))) => return unknown_position(&link.port, &why),
            Err(code) => return code,
        },
        (_, world) => {
            let world = world.unwrap_or_default();
            let sim = Sim::new(Arm::new(profile.clone()), Box::new(world.clone()));
            drawn = world;
            (Box::new(sim), [0; 6])
        }
    };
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
    let arm = Arm::new(profile.clone());
    let opts = RunOptions {
        profile,
        sets: parsed_sets,
        limits,
        cancel,
        output,
        trace: trace.is_some() || html.is_some(),
    };
    let result = run::run_on_at(&program, machine, opts, start);
    if let Some(out) = &html {
        let on = match (&target, &world_path) {
            (Target::Board(link), _) => format!("the board on {}", link.port),
            (_, Some(w)) => w.display().to_string(),
            (_, None) => "the built-in world".into(),
        };
        let title = format!("{} on {on}", src.name);
        let error = result
            .error
            .as_ref()
            .map(|e| diag::render(e, &src.name, &src.text));
        let scene = plot::Scene::new(&arm, &drawn, &result);
        let page = plot::replay::html(&scene, &src.text, &title, error);
        if let Err(e) = std::fs::write(out, page) {
            eprintln!(
                "arm: cannot write the replay page to {}: {e}",
                out.display()
            );
            return ExitCode::from(EX_IO);
        }
    }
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
    } else {
        print!("{}", result.report_text());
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
                let (l, c) = armscript::source::line_col(text, s.start);
                (json!(l), json!(c))
            }
            None => (json!(null), json!(null)),
        };
        out["error"] = json!({
            "message": e.message,
            "code": e.code.id(),
            "file": e.file.as_ref().map_or(src.name.as_str(), |f| f.0.as_str()),
            "line": line,
            "column": column,
            "help": e.help,
            "note": e.note,
        });
    }
    out
}
