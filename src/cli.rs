//! The `arm` commands as library calls: reading the files a command names,
//! choosing the simulator (in a world) or a board (on a port, with its step
//! journal), running, and writing what was asked for. Each returns an
//! [`Error`] whose phase fixes the exit code; `main.rs` is only the command
//! line and the dispatch.

use crate::compile::{self, Source};
use crate::diag::{self, Code, Error, FileError, Phase, out};
use crate::kinematics::{Arm, Steps};
use crate::machine::board::{self, Board, BoardOptions, Faults};
use crate::machine::serial::{self, Serial, SerialOptions};
use crate::machine::sim::{Clear, Sim};
use crate::machine::{Machine, journal};
use crate::plot;
use crate::profile::Profile;
use crate::repl;
use crate::runtime::{self, CsvTrace, RunOptions, SetValue};
use crate::value::Value;
use crate::vm::Budgets;
use crate::world::World;
use std::cell::RefCell;
use std::path::{Path, PathBuf};
use std::rc::Rc;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

mod progress;
pub use progress::{Live, Progress};

/// The script a command reads, and the robot profile.
pub struct Script {
    pub file: PathBuf,
    pub profile: Option<PathBuf>,
}

/// A board's serial line and its step journal.
pub struct Port {
    pub port: String,
    pub baud: u32,
    /// The highest protocol version to offer.
    pub protocol: u32,
    /// Default: $XDG_STATE_HOME/armscript/PORT.journal.
    pub state: Option<PathBuf>,
}

/// What a run drives.
pub enum Target {
    /// The simulator in a world (`None`: the built-in one).
    Sim(Option<PathBuf>),
    /// A board, and the world file of its fixed workspace, if given (the
    /// check follows known motions in it before anything moves).
    Board(Port, Option<PathBuf>),
}

/// `--color`: when errors are rendered in colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Color {
    /// On a terminal, unless NO_COLOR is set (to anything but nothing).
    Auto,
    Always,
    Never,
}

/// Set the colour of errors for this process, as `--color` asks; `auto`
/// looks at standard error (where errors go), `NO_COLOR` and `TERM=dumb`.
pub fn use_colour(when: Color) {
    use std::io::IsTerminal as _;
    let on = match when {
        Color::Always => true,
        Color::Never => false,
        Color::Auto => {
            let no_color = std::env::var_os("NO_COLOR").is_some_and(|v| !v.is_empty());
            let dumb = std::env::var_os("TERM").is_some_and(|t| t == "dumb");
            !no_color && !dumb && std::io::stderr().is_terminal()
        }
    };
    diag::set_colour(on);
}

/// `-q` and `-v`: how much a command says besides what it was asked for.
#[derive(Debug, Clone, Copy, Default)]
pub struct Say {
    /// Errors and what was asked for only.
    pub quiet: bool,
    /// Also what a command used (the world, the profile).
    pub verbose: bool,
}

/// What a command prints on standard output, and the exit code after it
/// (a `--json` object carries its error, and its exit code is the error's).
pub struct Printed {
    pub text: String,
    pub exit: u8,
}

/// Set by Ctrl-C: a run it cancels exits 130 (128 + SIGINT), as shells
/// expect of a program stopped that way.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// The exit code of an error: its phase's, or 130 for a run that Ctrl-C
/// stopped (A018; a `--timeout` is a runtime error, 70).
pub fn exit_code(e: &Error) -> u8 {
    if e.code == Code::Cancelled && INTERRUPTED.load(Ordering::Relaxed) {
        return 130;
    }
    e.phase.exit_code().clamp(0, 255) as u8
}

/// What `arm run` writes besides the report, and its limits.
#[derive(Default, clap::Args)]
pub struct RunFlags {
    /// Write the step trace as CSV to a file, or `-` for standard output.
    #[arg(long, value_name = "OUT.csv|-")]
    pub trace: Option<String>,
    /// Write a page that replays the run (self-contained HTML: views, slider, trace, report).
    #[arg(long, value_name = "OUT.html")]
    pub html: Option<PathBuf>,
    /// Print one JSON object at the end (status, report, pose, held).
    #[arg(long)]
    pub json: bool,
    /// Give a script `param` a value: --set name=value (repeatable).
    #[arg(long = "set", value_name = "NAME=VALUE", value_parser = runtime::parse_set)]
    pub sets: Vec<(String, SetValue)>,
    /// Stop the run after this many seconds.
    #[arg(long, value_name = "SECS", value_parser = parse_timeout)]
    pub timeout: Option<Duration>,
    /// Instruction budget of the run.
    #[arg(long, value_name = "N")]
    pub max_instructions: Option<u64>,
    /// Take as long as the arm would: pace the simulator by the arm's clock
    /// (`arm doc realtime`); a board is real time already.
    #[arg(long)]
    pub realtime: bool,
    /// Watch the run in a browser: serve a live page on a loopback address
    /// (default 127.0.0.1 and a free port; `--view=127.0.0.1:8000`), printed
    /// on standard error as `view: URL` (`arm doc plots`).
    #[arg(long, value_name = "ADDR", num_args = 0..=1, require_equals = true,
          default_missing_value = "127.0.0.1:0", value_parser = crate::view::server::parse_addr)]
    pub view: Option<std::net::SocketAddr>,
    /// Stop before this line's statement and take commands on standard
    /// input (repeatable; `arm doc debugging`).
    #[arg(long = "break", value_name = "LINE", value_parser = parse_line)]
    pub breaks: Vec<usize>,
    /// Stop before every statement, as --break on each (`arm doc debugging`).
    #[arg(long)]
    pub step: bool,
}

/// `--timeout SECS`: positive, and short of forever.
pub fn parse_timeout(s: &str) -> Result<Duration, String> {
    let t: f64 = s.parse().map_err(|_| format!("{s}: expected seconds"))?;
    if !(t.is_finite() && t > 0.0) {
        return Err(format!("{s}: expected a positive number of seconds"));
    }
    Duration::try_from_secs_f64(t).map_err(|_| format!("{s}: too long a timeout"))
}

/// `--break LINE`: a line number, from 1 (whether the script has it is
/// known once it is read).
pub fn parse_line(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(n) if n > 0 => Ok(n),
        _ => Err(format!("{s}: expected a line number (1 is the first line)")),
    }
}

/// A usage error: exit 64.
pub fn usage(msg: impl Into<String>) -> Error {
    Error::new(Phase::Usage, Code::BadParam, msg)
}

fn io(msg: impl Into<String>) -> Error {
    Error::new(Phase::Io, Code::Io, msg)
}

/// An error in the script, pointing into it (unless it names a file of its own).
fn in_script(e: Error, src: &Source) -> Error {
    if e.file.is_some() || e.span.is_none() {
        e
    } else {
        e.in_file(src.name.clone(), src.text.clone())
    }
}

/// An error as the terminal shows it, and its exit code.
pub fn render(e: &Error) -> String {
    if e.span.is_none() && e.help.is_none() {
        return format!("arm: {}\n", e.message);
    }
    diag::render(e, "arm", "")
}

fn read_text(path: &Path, what: &str) -> Result<(String, Vec<u8>), Error> {
    use crate::source::{MAX_FILE_BYTES, MAX_SCRIPT_BYTES, ReadError, read_bounded};
    // A world of the most objects (world::MAX_OBJECTS) needs more than a script.
    let limit = match what {
        "world" => 8 * MAX_FILE_BYTES,
        "script" => MAX_SCRIPT_BYTES,
        _ => MAX_FILE_BYTES,
    };
    let bytes = read_bounded(path, limit).map_err(|e| {
        let mut err = io(format!("cannot read {what} {}: {e}", path.display()));
        if let ReadError::TooLarge(_) = e {
            // Too large is a fault of the file, not of the disk.
            err.phase = if what == "script" {
                Phase::Script
            } else {
                Phase::Usage
            };
            err = err.help("split it into smaller files");
        }
        err
    })?;
    Ok((path.display().to_string(), bytes))
}

/// Standard input, as a script's bytes (at most a script's size).
fn read_stdin() -> Result<(String, Vec<u8>), Error> {
    let mut bytes = vec![];
    let limit = crate::source::MAX_SCRIPT_BYTES as u64;
    std::io::Read::read_to_end(
        &mut std::io::Read::take(std::io::stdin(), limit + 1),
        &mut bytes,
    )
    .map_err(|e| io(format!("cannot read standard input: {e}")))?;
    if bytes.len() as u64 > limit {
        return Err(Error::new(
            Phase::Script,
            Code::Io,
            format!("the script on standard input is larger than {limit} bytes"),
        )
        .help("split it into smaller files"));
    }
    Ok(("<stdin>".to_string(), bytes))
}

/// Whether a path names standard input (`-`).
pub fn is_stdin(path: &Path) -> bool {
    path == Path::new("-")
}

/// Read a script (`-`: standard input); `use` resolves in its folder (the
/// current one for standard input).
pub fn read_script(path: &Path) -> Result<Source, Error> {
    let (name, bytes) = if is_stdin(path) {
        read_stdin()?
    } else {
        read_text(path, "script")?
    };
    let src = compile::source_from_bytes(name, bytes)?;
    Ok(match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => src.with_dir(d),
        _ => src.with_dir("."),
    })
}

fn read_data(path: &Path, what: &str) -> Result<String, Error> {
    let (name, bytes) = read_text(path, what)?;
    compile::source_from_bytes(name, bytes)
        .map(|s| s.text)
        .map_err(|e| Error {
            // A world or profile in another encoding is a bad file (64), not a bad script.
            phase: Phase::Usage,
            message: format!("the {what} is not valid UTF-8 text"),
            ..e
        })
}

/// A profile file that could not be used, pointing at its key. A file
/// that is not TOML at all is not quoted (it is not the kind of file meant:
/// `# world: /etc/passwd`): only the place is named.
fn bad_file(what: &str, e: FileError, path: &Path, text: &str) -> Error {
    if text.parse::<toml::Table>().is_err() {
        let at = e.span.map_or(String::new(), |s| {
            let (l, c) = crate::source::line_col(text, s.start);
            format!(" (line {l}, column {c})")
        });
        return Error::new(
            Phase::Usage,
            Code::BadParam,
            format!(
                "bad {what}: {} is not a TOML file{at}: {}",
                path.display(),
                e.message.lines().next().unwrap_or("")
            ),
        )
        .help(format!(
            "give a {what} file; docs/{} lists its keys and units",
            if what == "world" {
                "worlds.md"
            } else {
                "profile.md"
            }
        ));
    }
    let err = Error::new(
        Phase::Usage,
        Code::BadParam,
        format!("bad {what}: {}", e.message),
    );
    let err = match e.span {
        Some(s) => err.at(crate::source::Span::new(s.start, s.end)),
        None => err,
    };
    err.help(format!(
        "fix the {what} file; `arm doc {}` lists its keys and units",
        if what == "world" { "worlds" } else { "profile" }
    ))
    .in_file(path.display().to_string(), text.to_string())
}

pub fn load_profile(path: Option<&Path>) -> Result<Profile, Error> {
    let Some(p) = path else {
        return Ok(Profile::rm101());
    };
    // A shipped arm by its name (`--profile dobot-magician`), where no such file is.
    if let Some(name) = p.to_str().filter(|n| crate::profile::is_builtin_name(n))
        && !p.exists()
        && let Some(loaded) = crate::profile::builtin(name)
    {
        return loaded.map_err(|e| usage(format!("the shipped profile `{name}`: {}", e.message)));
    }
    let text = read_data(p, "profile")?;
    let folder = p.parent().unwrap_or(Path::new("."));
    // A URDF profile's file, beside it (bounded, a regular file).
    let mut read = |file: &str| -> Result<String, String> {
        let path = folder.join(file);
        let bytes = crate::source::read_bounded(&path, crate::profile::urdf::MAX_URDF_BYTES)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        String::from_utf8(bytes).map_err(|_| format!("{} is not UTF-8 text", path.display()))
    };
    Profile::from_toml_with(&text, &mut read).map_err(|e| bad_file("profile", e, p, &text))
}

/// Read a world for an arm: besides the file's own checks, no object may be
/// where the arm's hand is at home (world and profile meet here).
pub fn load_world(path: Option<&Path>, arm: &Arm) -> Result<World, Error> {
    let Some(p) = path else {
        let w = crate::world::default_world();
        return match w.check_home(arm, "") {
            Ok(()) => Ok(w),
            Err(e) => Err(Error::new(
                Phase::Usage,
                Code::BadParam,
                format!(
                    "bad world (the built-in one, for this profile): {}",
                    e.message
                ),
            )
            .help("give a world with --world, or fix the profile's home pose")),
        };
    };
    let text = read_data(p, "world")?;
    World::from_toml(&text)
        .and_then(|w| w.check_home(arm, &text).map(|()| w))
        .map_err(|e| bad_file("world", e, p, &text))
}

fn load(s: &Script) -> Result<(Source, Profile), Error> {
    Ok((read_script(&s.file)?, load_profile(s.profile.as_deref())?))
}

/// What `arm check` was asked besides the script.
#[derive(Default)]
pub struct CheckOpts {
    /// The world the known motions are followed in (`None`: the built-in one).
    pub world: Option<PathBuf>,
    /// `--set`: the check knows these `param`s (none: each may be anything).
    pub sets: Vec<(String, SetValue)>,
    pub time: bool,
    pub json: bool,
}

/// The name a script's errors are shown under before it is read.
fn script_name(path: &Path) -> String {
    if is_stdin(path) {
        "<stdin>".into()
    } else {
        path.display().to_string()
    }
}

/// `arm check`: parse, compile and check, following known motions in the
/// world (`arm run`'s default one unless `--world`); every independent
/// error at once (the exit code is the first's), or how far the check
/// followed; with `time`, how long it takes on the arm (`arm doc timing`);
/// with `json`, one JSON object either way (`arm doc json`).
pub fn check(s: &Script, opts: &CheckOpts, say: Say) -> Result<Printed, Error> {
    let checked = check_script(s, opts);
    if opts.json {
        let name = script_name(&s.file);
        return Ok(match checked {
            Ok(c) => Printed {
                text: json_line(&c.json(&name)),
                exit: 0,
            },
            Err(e) => Printed {
                text: json_line(&CheckJson::failed(&name, &e)),
                exit: exit_code(&e),
            },
        });
    }
    let c = checked?;
    let mut out = String::new();
    if say.verbose {
        out.push_str(&format!("checked in {}, with {}\n", c.world, c.profile));
    }
    if !say.quiet {
        out.push_str(&format!("{}: ok\n", c.src.name));
        if let Some((line, what)) = &c.program.coverage.stopped {
            out.push_str(&format!(
                "note: the check followed {what} and stopped at line {line}; what follows is checked as it runs\n"
            ));
        }
    }
    if let Some(e) = &c.estimate {
        out.push_str(&e.text(&c.src.name));
    }
    Ok(Printed { text: out, exit: 0 })
}

/// A script that passed its check.
struct Checked {
    src: Source,
    program: crate::compile::instr::Program,
    estimate: Option<crate::compile::estimate::Estimate>,
    /// What it was checked in and with, in words.
    world: String,
    profile: String,
}

fn check_script(s: &Script, opts: &CheckOpts) -> Result<Checked, Error> {
    let (src, profile) = load(s)?;
    let arm = Arm::new(profile.clone());
    let world = load_world(opts.world.as_deref(), &arm)?;
    let sets = runtime::set_values(&opts.sets);
    let given = (!opts.sets.is_empty()).then_some(&sets[..]);
    let mut program =
        runtime::check_all_in(&src, &profile, Some(Rc::new(world)), given).map_err(|errors| {
            let mut errors = errors.into_iter().map(|e| in_script(e, &src));
            let mut first = errors
                .next()
                .unwrap_or_else(|| usage("no error and no program"));
            first.more = errors.collect();
            first
        })?;
    let estimate = if opts.time {
        // Nothing here reads the poses the check saw: freed before the
        // estimate's own check, not held beside it.
        program.coverage.poses = vec![];
        program.coverage.passes.clear();
        Some(crate::compile::estimate::of_run(&program, &arm).map_err(|e| in_script(e, &src))?)
    } else {
        None
    };
    Ok(Checked {
        src,
        program,
        estimate,
        world: opts
            .world
            .as_ref()
            .map_or("the built-in world (the paper's case a)".into(), |w| {
                format!("the world {}", w.display())
            }),
        profile: s
            .profile
            .as_ref()
            .map_or("the built-in RM-101 profile".into(), |p| {
                format!("the profile {}", p.display())
            }),
    })
}

/// One JSON object and a new line.
pub fn json_line(v: &impl serde::Serialize) -> String {
    // ok: these types serialise to JSON without fail (no maps with non-string keys).
    let mut s = serde_json::to_string(v).unwrap_or_default();
    s.push('\n');
    s
}

/// What `arm check --json` prints (docs/json.md).
#[derive(serde::Serialize)]
struct CheckJson {
    file: String,
    status: &'static str,
    exit: u8,
    diagnostics: Vec<runtime::Diagnostic>,
    /// Where the check stopped following, if it did.
    stopped: Option<Stopped>,
    /// With `--time`.
    #[serde(skip_serializing_if = "Option::is_none")]
    time: Option<TimeJson>,
}

#[derive(serde::Serialize)]
struct Stopped {
    line: usize,
    after: String,
}

/// `arm check --time --json`'s estimate.
#[derive(serde::Serialize)]
struct TimeJson {
    /// Seconds: what the listing's total says.
    total_s: f64,
    /// `exact`, `at_most` (a search may end sooner, or another way is
    /// shorter) or `at_least` (statements of unknown time come on top).
    bound: &'static str,
    unknown_statements: usize,
    /// A loop the sensors end was followed only part of the way.
    open: bool,
    rows: Vec<RowJson>,
}

#[derive(serde::Serialize)]
struct RowJson {
    line: usize,
    runs: u32,
    /// `null` when unknown.
    seconds: Option<f64>,
    /// `exact`, `at_most` or `unknown`.
    mark: &'static str,
    why: &'static str,
}

impl Checked {
    fn json(&self, name: &str) -> CheckJson {
        use crate::compile::check::Mark;
        let mark = |m: Mark| match m {
            Mark::Exact => "exact",
            Mark::AtMost => "at_most",
            Mark::Unknown => "unknown",
        };
        CheckJson {
            file: name.to_string(),
            status: "ok",
            exit: 0,
            diagnostics: vec![],
            stopped: self
                .program
                .coverage
                .stopped
                .as_ref()
                .map(|(line, what)| Stopped {
                    line: *line,
                    after: what.clone(),
                }),
            time: self.estimate.as_ref().map(|e| TimeJson {
                total_s: e.total,
                bound: if e.unknown() > 0 && !e.at_most() {
                    "at_least"
                } else if e.at_most() {
                    "at_most"
                } else {
                    "exact"
                },
                unknown_statements: e.unknown(),
                open: e.open,
                rows: e
                    .rows
                    .iter()
                    .map(|r| RowJson {
                        line: r.line,
                        runs: r.runs,
                        seconds: (r.mark != Mark::Unknown).then_some(r.seconds),
                        mark: mark(r.mark),
                        why: r.why,
                    })
                    .collect(),
            }),
        }
    }
}

impl CheckJson {
    fn failed(name: &str, e: &Error) -> CheckJson {
        CheckJson {
            file: name.to_string(),
            status: "error",
            exit: exit_code(e),
            diagnostics: runtime::Diagnostic::all(e, name, ""),
            stopped: None,
            time: None,
        }
    }
}

/// `arm compile`: the instruction stream (`json`: as one JSON object,
/// its diagnostics if it fails).
pub fn compile(s: &Script, json: bool) -> Result<Printed, Error> {
    let name = script_name(&s.file);
    let compiled = load(s).and_then(|(src, profile)| {
        runtime::check(&src, &profile)
            .map(|p| (src.clone(), p))
            .map_err(|e| in_script(e, &src))
    });
    if !json {
        let (_, p) = compiled?;
        return Ok(Printed {
            text: p.disassemble(),
            exit: 0,
        });
    }
    let out = match compiled {
        Ok((_, p)) => CompileJson {
            file: name,
            status: "ok",
            exit: 0,
            instructions: (0..p.code.len())
                .map(|pc| InstrJson {
                    index: pc,
                    line: p.line_of(pc),
                    text: p.show(&p.code[pc]),
                })
                .collect(),
            diagnostics: vec![],
        },
        Err(e) => CompileJson {
            diagnostics: runtime::Diagnostic::all(&e, &name, ""),
            file: name,
            status: "error",
            exit: exit_code(&e),
            instructions: vec![],
        },
    };
    Ok(Printed {
        exit: out.exit,
        text: json_line(&out),
    })
}

/// What `arm compile --json` prints (docs/json.md).
#[derive(serde::Serialize)]
struct CompileJson {
    file: String,
    status: &'static str,
    exit: u8,
    instructions: Vec<InstrJson>,
    diagnostics: Vec<runtime::Diagnostic>,
}

#[derive(serde::Serialize)]
struct InstrJson {
    index: usize,
    line: usize,
    text: String,
}

/// The instruction stream as `arm compile` prints it (`arm test` compares it).
pub fn instructions(src: &Source, profile: &Profile) -> Result<String, Error> {
    let p = runtime::check(src, profile).map_err(|e| in_script(e, src))?;
    Ok(p.disassemble())
}

/// Open a board: the port, the handshake, the journal's count.
fn open_board(
    link: &Port,
    motors: usize,
    cancel: Arc<AtomicBool>,
) -> Result<(Serial, Result<Steps, String>), Error> {
    let state = link
        .state
        .clone()
        .or_else(|| journal::default_path(&link.port))
        .ok_or_else(|| {
            usage("no state directory ($XDG_STATE_HOME and $HOME are unset): give --state FILE")
        })?;
    let opts = SerialOptions {
        baud: link.baud,
        version: crate::machine::protocol::Version::from_number(link.protocol)
            .unwrap_or(crate::machine::protocol::VERSION),
        motors,
        ..SerialOptions::default()
    };
    serial::connect(&link.port, opts, &state, cancel).map_err(|e| io(e.to_string()))
}

/// The refusal to move an arm whose position is unknown.
fn unknown_position(port: &str, why: &str) -> Error {
    Error::new(
        Phase::Runtime,
        Code::Machine,
        format!("the arm's position is unknown, so it will not move: {why}"),
    )
    .help(format!(
        "put the arm at its home pose (waist 0°, shoulder 45°, elbow 45°, gripper open), \
         then run `arm zero --port {port}`"
    ))
}

/// A board whose position is known.
/// A board whose step count the journal knows, for an arm of `motors` motors.
pub fn known_board(
    link: &Port,
    motors: usize,
    cancel: Arc<AtomicBool>,
) -> Result<(Serial, Steps), Error> {
    match open_board(link, motors, cancel)? {
        (board, _) if board.unhomed() != 0 => Err(home_first(&link.port, board.unhomed())),
        (board, Ok(start)) => Ok((board, start)),
        (_, Err(why)) => Err(unknown_position(&link.port, &why)),
    }
}

/// The refusal to move an arm whose switches have not all been found since
/// the board started or a motor stalled (docs/protocol.md, "Homing and stalls").
fn home_first(port: &str, unhomed: u8) -> Error {
    let motors: Vec<String> = (0..8)
        .filter(|m| unhomed & (1 << m) != 0)
        .map(|m| format!("M{}", m + 1))
        .collect();
    Error::new(
        Phase::Runtime,
        Code::Machine,
        format!(
            "{HOME_FIRST} the board on {port} has not homed {} since it started or a motor \
             stalled, so the arm's position is unknown",
            motors.join(", ")
        ),
    )
    .help(format!(
        "run `arm home --port {port}`: it finds each switch and moves the arm home"
    ))
}

/// A board's "home first" refusal, located at the script's first `home`
/// statement when it has one: that statement moves to the counters' zero
/// and does not run the homing cycle itself (docs/language.md, `home`).
fn home_first_at_home(e: Error, program: &compile::instr::Program, target: &Target) -> Error {
    let (Target::Board(link, _), true) = (target, e.message.starts_with(HOME_FIRST)) else {
        return e;
    };
    let home = program.code.iter().position(
        |i| matches!(i, compile::instr::Instr::Act(a) if **a == compile::instr::Action::Home),
    );
    let Some(pc) = home else {
        return e;
    };
    let port = &link.port;
    let p = diag::Problem::new(
        Code::Machine,
        format!(
            "cannot find home on the board on {port}: its switches have not homed since it \
             started or a motor stalled, and this statement moves to the step counters' zero, \
             which only the homing cycle puts where the arm is"
        ),
        format!(
            "run `arm home --port {port}` first (it finds each switch and moves the arm home), \
             then this script; nothing has moved"
        ),
    );
    let mut located = program.error_at(pc, p, Phase::Runtime);
    located.note = Some(e.message);
    located
}

/// How a board's refusal to move before homing begins.
const HOME_FIRST: &str = "home first:";

/// `arm home`: each motor with a switch runs its homing cycle (seek fast,
/// back off, seek slow: docs/protocol.md, "Homing and stalls"), in the
/// profile's order; then the arm moves home and the journal says so.
pub fn home(link: &Port, profile: Option<&Path>) -> Result<String, Error> {
    let arm = Arm::new(load_profile(profile)?);
    let ends = arm.profile.endstops.clone();
    let port = &link.port;
    if ends.is_empty() {
        return Err(usage(format!(
            "the profile declares no homing switches (`[[endstops]]`, docs/profile.md): put the \
             arm at home by hand, then `arm zero --port {port}`"
        )));
    }
    let cancel = cancel_on_signal(None);
    let (mut board, known) = open_board(link, arm.motor_count(), cancel)?;
    let caps = board.caps();
    for e in &ends {
        if caps.endstops & (1 << (e.motor - 1)) == 0 {
            return Err(Error::new(
                Phase::Runtime,
                Code::Machine,
                format!(
                    "the profile declares a switch on M{}, and the board on {port} has none there",
                    e.motor
                ),
            )
            .help(
                "check the profile's `[[endstops]]` against the board's wiring (docs/firmware.md)",
            ));
        }
    }
    // The motors without a switch keep where the journal says they stand.
    let mut host = match known {
        Ok(c) => c,
        Err(why) => {
            let all =
                (0..arm.motor_count()).all(|m| ends.iter().any(|e| e.motor as usize == m + 1));
            if !all {
                return Err(unknown_position(port, &why));
            }
            Steps::ZERO
        }
    };
    let failed = |e: crate::machine::MachineError| {
        Error::new(Phase::Runtime, Code::Machine, e.to_string())
            .help("check the switch's wiring and the profile's `[[endstops]]` (docs/profile.md, \"Homing\")")
    };
    // Home at the start rate: a motion a ramp is not needed for.
    let rate = board.caps().rate.max(1);
    let speed = crate::motion::ramp::Ramp::of(&arm.profile.motion, rate)
        .map_or(arm.profile.default_speed, |r| r.start_speed());
    for e in &ends {
        let pos = board
            .home(crate::machine::protocol::Command::Home {
                motor: e.motor,
                dir: e.dir(),
                fast: e.fast_steps_per_s,
                slow: e.slow_steps_per_s,
                backoff: e.backoff_steps,
                max: e.max_steps,
                at: e.at_steps,
            })
            .map_err(failed)?;
        let m = e.motor as usize - 1;
        host[m] = pos[m];
        // Off the switch again before the next one homes: on a board whose
        // switches share one input (docs/firmware.md, "Endstops") it would
        // otherwise hold that input closed.
        board.declare(host).map_err(|e| io(e.to_string()))?;
        let mut off = Steps::ZERO;
        off[m] = -(e.dir() as i64) * e.backoff_steps as i64;
        let cmd = crate::machine::StepCommand {
            speed,
            steps: off,
            until: None,
        };
        board.step(&cmd).map_err(failed)?;
        host[m] += off[m];
    }
    board.declare(host).map_err(|e| io(e.to_string()))?;
    let back = host.to(&Steps::ZERO);
    for part in crate::machine::split(&back, board.caps().max_steps.max(1) as u64) {
        let cmd = crate::machine::StepCommand {
            speed,
            steps: part,
            until: None,
        };
        board.step(&cmd).map_err(failed)?;
    }
    board.zero().map_err(|e| io(e.to_string()))?;
    Ok(format!(
        "the arm on {port} stands at home: {} homed, step counters zeroed (board boot {:08X})\n",
        ends.iter()
            .map(|e| format!("M{}", e.motor))
            .collect::<Vec<_>>()
            .join(", "),
        board.boot()
    ))
}

/// What a target opened into.
struct Opened {
    machine: Box<dyn Machine>,
    start: Steps,
    /// What pictures draw the arm among (nothing for a board).
    world: World,
    /// Where it runs, in words and as `arm run` arguments.
    on: String,
    args: String,
    /// The simulator's counts of its world's questions (`ARM_SIM_STATS`).
    asked: Option<Rc<crate::machine::sim::Asked>>,
}

/// The world a target's check follows known motions in: the simulator's
/// (the built-in one by default), or a board's workspace when given.
fn target_world(target: &Target, arm: &Arm) -> Result<Option<World>, Error> {
    match target {
        Target::Sim(w) => load_world(w.as_deref(), arm).map(Some),
        Target::Board(_, Some(w)) => load_world(Some(w), arm).map(Some),
        Target::Board(_, None) => Ok(None),
    }
}

/// Open a target (a board only once the script's check has passed), in
/// its world (what pictures draw the arm among).
fn open(
    target: &Target,
    world: Option<World>,
    clear: Option<&Rc<Clear>>,
    cancel: &Arc<AtomicBool>,
    arm: &Arm,
) -> Result<Opened, Error> {
    Ok(match target {
        Target::Sim(w) => {
            let world = match world {
                Some(w) => w,
                None => load_world(w.as_deref(), arm)?,
            };
            let mut sim = Sim::new(arm.clone(), Box::new(world.clone()));
            // The check's answers in its world, where that is this one
            // (`Sim::take_clear` compares the profile and the solids).
            if let Some(c) = clear {
                sim.take_clear(c);
            }
            Opened {
                asked: Some(sim.asked()),
                machine: Box::new(sim),
                start: Steps::ZERO,
                world,
                on: w
                    .as_ref()
                    .map_or("the built-in world".into(), |w| w.display().to_string()),
                args: w
                    .as_ref()
                    .map_or(String::new(), |w| format!(" --world {}", w.display())),
            }
        }
        Target::Board(link, w) => {
            let (board, start) = known_board(link, arm.motor_count(), cancel.clone())?;
            Opened {
                machine: Box::new(board),
                start,
                world: world.unwrap_or_default(),
                asked: None,
                on: format!("the board on {}", link.port),
                args: format!(
                    " --port {}{}",
                    link.port,
                    w.as_ref()
                        .map_or(String::new(), |w| format!(" --world {}", w.display()))
                ),
            }
        }
    })
}

/// Stop on Ctrl-C (and after `timeout`). Once per process: a second
/// handler could not be installed.
pub fn cancel_on_signal(timeout: Option<Duration>) -> Arc<AtomicBool> {
    let cancel = Arc::new(AtomicBool::new(false));
    on_interrupt(&cancel);
    if let Some(t) = timeout {
        let c = cancel.clone();
        std::thread::spawn(move || {
            std::thread::sleep(t);
            c.store(true, Ordering::Relaxed);
        });
    }
    cancel
}

/// Ctrl-C (SIGINT, and SIGTERM and SIGHUP, as `ctrlc`'s `termination`
/// did) sets `cancel` and [`INTERRUPTED`], from the signal handler itself.
/// Not `ctrlc`, which starts a thread to run its handler: the thread was
/// about 5 % of a grasp process's CPU time (issue 26). As `ctrlc`, the first
/// flag given keeps the signals, and an ignored signal is taken too: a
/// shell ignores SIGINT for `cmd &`, and `kill -INT` must still stop a
/// background `arm board` (firmware/test.sh does). A signal another
/// handler already takes is left to it.
#[cfg(unix)]
fn on_interrupt(cancel: &Arc<AtomicBool>) {
    static CANCEL: std::sync::OnceLock<Arc<AtomicBool>> = std::sync::OnceLock::new();
    extern "C" fn on_signal(_: libc::c_int) {
        // Only atomic loads and stores: async-signal-safe.
        INTERRUPTED.store(true, Ordering::Relaxed);
        if let Some(c) = CANCEL.get() {
            c.store(true, Ordering::Relaxed);
        }
    }
    if CANCEL.set(cancel.clone()).is_err() {
        return;
    }
    const SIGNALS: [libc::c_int; 3] = [libc::SIGINT, libc::SIGTERM, libc::SIGHUP];
    // SAFETY: zeroed sigactions are valid, the handler is async-signal-safe,
    // and each old action is put back as it was.
    unsafe {
        let mut sa: libc::sigaction = std::mem::zeroed();
        sa.sa_sigaction = on_signal as *const () as libc::sighandler_t;
        sa.sa_flags = libc::SA_RESTART;
        libc::sigemptyset(&mut sa.sa_mask);
        let mut old: [libc::sigaction; 3] = std::mem::zeroed();
        for (i, sig) in SIGNALS.iter().enumerate() {
            let set = libc::sigaction(*sig, &sa, &mut old[i]) == 0;
            let taken = ![libc::SIG_DFL, libc::SIG_IGN].contains(&old[i].sa_sigaction);
            if !set || taken {
                let done = if set { i + 1 } else { i };
                for (sig, was) in SIGNALS.iter().zip(&old).take(done) {
                    libc::sigaction(*sig, was, std::ptr::null_mut());
                }
                return;
            }
        }
    }
}

#[cfg(not(unix))]
fn on_interrupt(cancel: &Arc<AtomicBool>) {
    let c = cancel.clone();
    let _ = ctrlc::set_handler(move || {
        INTERRUPTED.store(true, Ordering::Relaxed);
        c.store(true, Ordering::Relaxed);
    });
}

fn write_file(path: &Path, what: &str, data: &[u8]) -> Result<(), Error> {
    out::write_atomic(path, data)
        .map_err(|e| io(format!("cannot write {what} to {}: {e}", path.display())))
}

/// The trace file, shared by the run's CSV sink and `run`, which commits it.
struct SharedFile(Rc<RefCell<out::AtomicFile>>);

impl std::io::Write for SharedFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0.borrow_mut().write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.0.borrow_mut().flush()
    }
}

/// `arm run`. With `--json` an error that stops it before it starts is
/// printed as JSON too (and not rendered).
pub fn run(s: &Script, target: &Target, flags: RunFlags, say: Say) -> Result<(), Error> {
    let json = flags.json;
    let name = script_name(&s.file);
    let before = |e: Error| {
        if json {
            let text = e.file.as_ref().map_or("", |(_, t)| t.as_str());
            let _ = out::print(
                &json_line(&runtime::failed_run(&e, &name, text)),
                "the result",
            );
        }
        e
    };
    if is_stdin(&s.file) && (flags.step || !flags.breaks.is_empty()) {
        return Err(before(usage(
            "the debugger reads its commands on standard input: give the script as a file, not `-`",
        )));
    }
    // Ctrl-C ends the check as well as the run.
    let cancel = cancel_on_signal(flags.timeout);
    let (src, profile) = load(s).map_err(before)?;
    let arm = Arm::new(profile.clone());
    let world = target_world(target, &arm).map_err(before)?;
    let shared = world.clone().map(Rc::new);
    // First from an unknown pose on a board, so a broken script never opens the port.
    let first = match target {
        Target::Sim(_) => Some(Steps::ZERO),
        Target::Board(..) => None,
    };
    let sets = runtime::set_values(&flags.sets);
    let program = runtime::check_run_in(&src, &profile, first, &sets, shared.clone())
        .map_err(|e| before(in_script(e, &src)))?;
    // A breakpoint that cannot be is a usage error before anything moves.
    let (breaks, notes) =
        crate::debug::breakpoints(&program, &src.name, &flags.breaks).map_err(before)?;
    if !say.quiet {
        eprint!("{notes}");
    }
    if say.verbose {
        eprintln!(
            "arm: running {} on {}",
            src.name,
            match target {
                Target::Sim(None) => "the simulator in the built-in world".to_string(),
                Target::Sim(Some(w)) => format!("the simulator in {}", w.display()),
                Target::Board(p, _) => format!("the board on {}", p.port),
            }
        );
    }
    if flags.view.is_some() && matches!(target, Target::Sim(_)) && !flags.realtime {
        return Err(before(usage(
            "--view on the simulator needs --realtime: without it the run is over before \
             the page opens (a board is real time already)",
        )));
    }
    let opened = open(
        target,
        world,
        program.coverage.clear.as_ref(),
        &cancel,
        &arm,
    )
    .map_err(|e| before(in_script(home_first_at_home(e, &program, target), &src)))?;
    let program = match target {
        // From where the journal says the arm stands.
        Target::Board(..) => {
            runtime::check_run_in(&src, &profile, Some(opened.start), &sets, shared)
                .map_err(|e| before(in_script(e, &src)))?
        }
        Target::Sim(_) => program,
    };
    let mut budgets = Budgets::default();
    if let Some(n) = flags.max_instructions {
        budgets.max_instructions = n;
    }
    let trace_to_stdout = flags.trace.as_deref() == Some("-");
    let mut output: Box<dyn std::io::Write> = if flags.json || trace_to_stdout {
        Box::new(std::io::stderr())
    } else {
        Box::new(std::io::stdout())
    };
    let total = || {
        let ctx = crate::compile::Context {
            start: Some(opened.start),
            params: Some(sets.clone()),
            ..Default::default()
        };
        // On a board, its link: the baud, version and rate it announced.
        let mut profile = arm.profile.clone();
        if let Some(link) = opened.machine.link() {
            profile.timing.baud = link.baud;
            profile.timing.protocol = link.version.number();
            profile.timing.step_rate = link.step_rate;
        }
        // Only a total the check knows (exact, or at most): never a guess.
        crate::compile::estimate(&program, &Arm::new(profile), &ctx)
            .ok()
            .filter(|e| e.unknown() == 0 && !e.open)
            .map(|e| e.total)
    };
    let mut live = live(&src, target, &flags, (trace_to_stdout, say.quiet), total);
    // The live page, before the run begins.
    let view = match flags.view {
        Some(addr) => {
            let planned = planned_path(&program, &arm, &opened, &sets);
            let title = format!("{} on {}", src.name, opened.on);
            let data =
                crate::view::page_data(&arm, &opened.world, &title, &src.text, &planned, false);
            let hub = crate::view::Hub::new(data, &arm);
            let server = crate::view::server::Server::start(addr, hub.clone())
                .map_err(|e| io(format!("cannot serve the page on {addr}: {e}")))?;
            eprintln!("view: {}", server.url());
            live.view = Some(crate::view::Publisher::new(hub.clone()));
            Some((hub, server))
        }
        None => None,
    };
    let bar = live.progress.as_ref().map(Progress::bar);
    if let Some(bar) = &bar {
        output = Box::new(progress::Around::new(bar.clone(), output));
    }
    // The trace goes out as it is made: to standard output, or to a file
    // that replaces FILE (atomically) when the run ends.
    let trace_file = match flags.trace.as_deref() {
        Some(t) if t != "-" => Some(Rc::new(RefCell::new(
            out::AtomicFile::create(Path::new(t))
                .map_err(|e| io(format!("cannot write the trace to {t}: {e}")))?,
        ))),
        _ => None,
    };
    let csv = flags.trace.as_ref().map(|_| {
        let out: Box<dyn std::io::Write> = match &trace_file {
            Some(f) => Box::new(SharedFile(f.clone())),
            None => Box::new(std::io::BufWriter::new(std::io::stdout())),
        };
        CsvTrace::new(out, crate::motion::record::TraceLayout::of(&arm))
    });
    let opts = RunOptions {
        profile,
        sets,
        budgets,
        cancel: cancel.clone(),
        output,
        trace: flags.html.is_some(),
        max_rows: Some(plot::replay::MAX_FRAMES),
        csv,
        watch: live
            .any()
            .then(|| Box::new(live) as Box<dyn crate::motion::host::Watch>),
    };
    let debugger = (flags.step || !breaks.is_empty()).then(|| {
        Box::new(crate::debug::Debugger::new(
            &program,
            &src.name,
            &breaks,
            flags.step,
            Box::new(std::io::stderr()),
            crate::debug::stdin_commands(cancel.clone()),
        )) as Box<dyn crate::vm::Stops>
    });
    let result = runtime::run_debugged(&program, opened.machine, opts, opened.start, debugger);
    // Gone before anything else is said on standard error.
    if let Some(bar) = bar {
        bar.finish_and_clear();
    }
    // What the run's simulator asked its world, for a test's guard that it
    // takes the check's answers (tests/run_answers.rs).
    if let Some(a) = &opened.asked
        && std::env::var_os("ARM_SIM_STATS").is_some()
    {
        eprintln!(
            "arm: the simulator asked its world {} questions for {} step commands",
            a.questions.get(),
            a.commands.get()
        );
    }
    // The page's last state, sent to the pages open; the server ends here.
    if let Some((hub, server)) = view {
        hub.finish(&arm, Duration::from_secs(2));
        drop(server);
    }
    if let Some(f) = trace_file {
        let f = Rc::try_unwrap(f).map_err(|_| io("the trace file is still in use"))?;
        f.into_inner().commit().map_err(|e| {
            io(format!(
                "cannot write the trace to {}: {e}",
                flags.trace.as_deref().unwrap_or("")
            ))
        })?;
    }
    if let Some(out) = &flags.html {
        let title = format!("{} on {}", src.name, opened.on);
        let error = result
            .error
            .as_ref()
            .map(|e| diag::render(&in_script(e.clone(), &src), "", ""));
        let scene = plot::Scene::new(&arm, &opened.world, &result);
        let page = plot::replay::html(&scene, &src.text, &title, error);
        write_file(out, "the replay page", page.as_bytes())?;
    }
    if !say.quiet {
        for n in &result.notes {
            eprintln!("note: {n}");
        }
    }
    // A closed standard output ended the run: nothing more to say on it.
    if let Some(e) = result.error.as_ref().filter(|e| out::is_closed(e)) {
        return Err(e.clone());
    }
    if flags.json {
        out::print(&json_line(&result.json(&src, &arm.profile)), "the result")?;
    } else {
        out::print(&result.report_text(), "the result")?;
    }
    match result.error {
        None => Ok(()),
        Some(e) => Err(in_script(e, &src)),
    }
}

/// The wrist's path as the simulator runs the script from the same start
/// in the target's world: the live page's path remaining (a board's sensors
/// may take it elsewhere).
fn planned_path(
    program: &crate::compile::instr::Program,
    arm: &Arm,
    opened: &Opened,
    sets: &[(String, Value)],
) -> Vec<crate::view::P3> {
    let opts = RunOptions {
        profile: arm.profile.clone(),
        sets: sets.to_vec(),
        trace: true,
        max_rows: Some(plot::replay::MAX_FRAMES),
        ..RunOptions::default()
    };
    let sim = Sim::new(arm.clone(), Box::new(opened.world.clone()));
    let r = runtime::run_on_at(program, Box::new(sim), opts, opened.start);
    let mut c = opened.start;
    let frames = std::iter::once(c).chain(r.trace.iter().map(move |row| {
        c = Arm::apply(&c, &row.steps);
        c
    }));
    crate::view::wrist_path(arm, frames)
}

/// What watches `arm run` as it goes: with `--realtime` on the simulator
/// the pacing; on a terminal's standard error, for a run that takes time (a
/// board, or `--realtime`), the progress line, unless `--json` or a trace
/// on the same terminal asks for a quiet one.
fn live(
    src: &Source,
    target: &Target,
    flags: &RunFlags,
    (trace_to_stdout, hushed): (bool, bool),
    total: impl FnOnce() -> Option<f64>,
) -> Live {
    use std::io::IsTerminal as _;
    let board = matches!(target, Target::Board(..));
    let slow = flags.realtime || board;
    // The debugger's prompts own standard error while it runs.
    let debugging = flags.step || !flags.breaks.is_empty();
    let quiet =
        hushed || flags.json || debugging || (trace_to_stdout && std::io::stdout().is_terminal());
    Live {
        pace: (flags.realtime && !board).then(|| crate::motion::live::Pace::new(0.0)),
        progress: (slow && !quiet && std::io::stderr().is_terminal())
            .then(|| Progress::new(src, total())),
        view: None,
    }
}

/// Which views `arm plot` draws.
pub use crate::plot::View;

/// `arm plot`: run on the simulator, draw the run (even a failed one, up to
/// its error), then report the error if there was one.
pub fn plot(
    s: &Script,
    world: Option<&Path>,
    sets: Vec<(String, Value)>,
    output: &Path,
    view: View,
) -> Result<(), Error> {
    let (src, profile) = load(s)?;
    let world_name = world.map_or("the built-in world".to_string(), |w| {
        w.display().to_string()
    });
    let world = load_world(world, &Arm::new(profile.clone()))?;
    let program = runtime::check_run(&src, &profile, Some(Steps::ZERO), &sets)
        .map_err(|e| in_script(e, &src))?;
    let arm = Arm::new(profile.clone());
    let opts = RunOptions {
        profile,
        sets,
        ..RunOptions::default()
    };
    let result = runtime::run_sim(&program, Box::new(world.clone()), opts);
    let title = format!("{} in {} on {}", src.name, world_name, arm.profile.name);
    let svg = plot::titled_svg(&arm, &world, &result, view, &title);
    if output == Path::new("-") {
        out::print(&svg, "the plot")?;
    } else {
        write_file(output, "the plot", svg.as_bytes())?;
    }
    match result.error {
        None => Ok(()),
        Some(e) => Err(in_script(e, &src)),
    }
}

/// `arm repl`: the session's exit code. `realtime` paces the simulator by
/// the arm's clock (a board is real time already); `view` serves the live
/// page, whose keys send the REPL `jog` statements.
pub fn repl(
    target: &Target,
    profile: Option<&Path>,
    echo: bool,
    realtime: bool,
    view: Option<std::net::SocketAddr>,
) -> Result<i32, Error> {
    let arm = Arm::new(load_profile(profile)?);
    let cancel = Arc::new(AtomicBool::new(false));
    let opened = open(target, None, None, &cancel, &arm)?;
    // The page, with jogs: the only server that takes commands.
    let mut page = None;
    let served = match view {
        Some(addr) => {
            let (tx, rx) = std::sync::mpsc::channel();
            let title = format!("arm repl on {}", opened.on);
            let data = crate::view::page_data(&arm, &opened.world, &title, "", &[], true);
            let hub = crate::view::Hub::with_commands(data, &arm, tx);
            let server = crate::view::server::Server::start(addr, hub.clone())
                .map_err(|e| io(format!("cannot serve the page on {addr}: {e}")))?;
            eprintln!("view: {}", server.url());
            page = Some(rx);
            Some((hub, server))
        }
        None => None,
    };
    let mut run_args = profile.map_or(String::new(), |p| format!(" --profile {}", p.display()));
    run_args.push_str(&opened.args);
    let setup = repl::Setup {
        arm: arm.clone(),
        machine: opened.machine,
        start: opened.start,
        run_args,
        out: repl::Out::new(Box::new(std::io::stdout())),
        cancel,
        running: Arc::new(AtomicBool::new(false)),
        world: opened.world,
        realtime: realtime && matches!(target, Target::Sim(_)),
        view: served.as_ref().map(|(hub, _)| hub.clone()),
    };
    let code = repl::run(setup, echo, page);
    if let Some((hub, server)) = served {
        hub.finish(&arm, Duration::from_secs(1));
        drop(server);
    }
    Ok(code)
}

/// `arm board`: serve the simulator as a board until stopped, keeping the
/// profile's time at `(time scale, baud)`; `-q` leaves out the line on
/// standard error that says so.
pub fn board(
    link: &Path,
    world: Option<&Path>,
    profile: Option<&Path>,
    (time_scale, baud): (f64, u32),
    // The emulated arm's faults and where it starts, unknown to the host.
    (fault, start): (Option<&str>, Option<&str>),
    say: Say,
    view: Option<std::net::SocketAddr>,
) -> Result<(), Error> {
    if !(time_scale.is_finite() && time_scale >= 0.0) {
        return Err(usage(format!(
            "--time-scale {time_scale}: expected a number 0 or more"
        )));
    }
    if baud == 0 {
        return Err(usage("--baud 0: expected bits per second, 1 or more"));
    }
    let faults = match fault.map(Faults::parse).transpose() {
        Ok(f) => f.unwrap_or_default(),
        Err(m) => return Err(usage(format!("--fault: {m}"))),
    };
    let arm = Arm::new(load_profile(profile)?);
    let world = load_world(world, &arm)?;
    let timing = arm.profile.timing.clone();
    let start = match start {
        Some(spec) => start_counters(&arm, spec)?,
        None => Steps::ZERO,
    };
    let endstops = arm
        .profile
        .endstops
        .iter()
        .map(|e| board::Switch {
            motor: e.motor,
            dir: e.dir(),
            at: e.at_steps,
        })
        .collect();
    let mut sim = Sim::new(arm.clone(), Box::new(world.clone()));
    sim.set_counters(start);
    let sim: Box<dyn Machine> = Box::new(sim);
    // The page of the emulated arm: no script, and no commands.
    let (sim, served) = match view {
        Some(addr) => {
            let title = format!("arm board on {}", link.display());
            let data = crate::view::page_data(&arm, &world, &title, "", &[], false);
            let hub = crate::view::Hub::new(data, &arm);
            let server = crate::view::server::Server::start(addr, hub.clone())
                .map_err(|e| io(format!("cannot serve the page on {addr}: {e}")))?;
            eprintln!("view: {}", server.url());
            let watched = crate::view::Watched::new(sim, arm.clone(), hub.clone());
            (Box::new(watched) as Box<dyn Machine>, Some((hub, server)))
        }
        None => (sim, None),
    };
    let opts = BoardOptions {
        time_scale,
        faults,
        endstops,
        start,
        ..BoardOptions::default()
    }
    .timed(&timing, baud);
    let stop = cancel_on_signal(None);
    let board = Board::new(sim, opts);
    let board_served = board::emulate(link, board, &stop, |l| {
        // A closed standard output does not stop the board: the link line
        // is for whoever started it, and the board serves on without it.
        let _ = out::print(
            &format!("link {} -> {}\n", l.path().display(), l.device()),
            "the link",
        );
        if !say.quiet {
            eprintln!(
                "arm board: serving the simulator on {}; Ctrl-C stops",
                l.path().display()
            );
        }
    });
    if let Some((hub, server)) = served {
        hub.finish(&arm, Duration::from_secs(1));
        drop(server);
    }
    match board_served {
        Ok(board) => out::print(&board.summary(), "the summary"),
        Err(e) => Err(io(format!("arm board: {}: {e}", link.display()))),
    }
}

/// `--start "waist=12 shoulder=50 elbow=40"`: the counters of that pose,
/// the joints not named at home.
fn start_counters(arm: &Arm, spec: &str) -> Result<Steps, Error> {
    let mut t = crate::kinematics::JointTarget::KEEP;
    for item in spec.split_whitespace() {
        let bad = |why: String| usage(format!("--start `{item}`: {why}"));
        let (name, v) = item
            .split_once('=')
            .ok_or_else(|| bad("expected JOINT=DEGREES".into()))?;
        let j = arm.joint_index(name).ok_or_else(|| {
            let names: Vec<&str> = arm.joints().iter().map(|j| j.name).collect();
            bad(format!(
                "no joint `{name}` (this arm's: {})",
                names.join(", ")
            ))
        })?;
        let deg: f64 = v
            .parse()
            .ok()
            .filter(|d: &f64| d.is_finite())
            .ok_or_else(|| bad(format!("`{v}` is not a number of degrees")))?;
        t = t.set(j, deg);
    }
    arm.joint_move(&Steps::ZERO, &t)
        .map_err(|e| usage(format!("--start `{spec}`: {e}")))
}

/// `arm ports`.
pub fn ports() -> Result<String, Error> {
    let ports =
        serial::list_ports().map_err(|e| io(format!("cannot list the serial ports: {e}")))?;
    Ok(if ports.is_empty() {
        "no serial ports found\n".into()
    } else {
        ports.iter().map(|p| format!("{p}\n")).collect()
    })
}

/// `arm zero`: the arm stands at home.
pub fn zero(link: &Port) -> Result<String, Error> {
    // Zeroing starts afresh: a file too large to be a journal goes first.
    if let Some(state) = link
        .state
        .clone()
        .or_else(|| journal::default_path(&link.port))
    {
        journal::Journal::discard_oversized(&state)
            .map_err(|e| io(format!("the step journal {}: {e}", state.display())))?;
    }
    let motors = crate::machine::protocol::WIRE_MOTORS;
    let (mut board, _) = open_board(link, motors, Arc::new(AtomicBool::new(false)))?;
    board.zero().map_err(|e| io(e.to_string()))?;
    Ok(format!(
        "the arm on {} stands at home: step counters zeroed (board boot {:08X})\n",
        link.port,
        board.boot()
    ))
}

/// `arm where`: the journal's count and the pose it stands for.
pub fn where_is(link: &Port, profile: Option<&Path>) -> Result<String, Error> {
    let profile = load_profile(profile)?;
    let arm = Arm::new(profile);
    let (_board, c) = known_board(link, arm.motor_count(), Arc::new(AtomicBool::new(false)))?;
    let counts: Vec<String> = c
        .first(arm.motor_count())
        .iter()
        .map(|x| x.to_string())
        .collect();
    Ok(format!(
        "counters {}\n{}\n",
        counts.join(" "),
        arm.where_text(&c)
    ))
}

/// `arm fmt`: lay each script out in the canonical layout (`crate::fmt`),
/// rewriting it in place, or with `check` change nothing and list those
/// that are not formatted (then exit 1). Folders stand for the `.arm` files
/// under them; `-` is standard input, formatted to standard output. Every
/// error is shown (a file that does not parse is never rewritten); the
/// exit code is the last one's.
pub fn fmt(paths: &[PathBuf], check: bool) -> Result<String, Error> {
    let mut text = String::new();
    let mut unformatted = 0;
    let mut errors = vec![];
    for path in arm_files(paths, &mut errors) {
        match fmt_file(&path, check, &mut text) {
            Ok(true) if check => {
                unformatted += 1;
                out::print(&format!("{}\n", shown(&path)), "the file list")?;
            }
            Ok(_) => {}
            Err(e) => errors.push(e),
        }
    }
    if let Some(last) = errors.pop() {
        for e in &errors {
            eprint!("{}", render(e));
        }
        out::print(&text, "the formatted text")?;
        return Err(last);
    }
    if unformatted > 0 {
        let files = if unformatted == 1 {
            "file is"
        } else {
            "files are"
        };
        // Without a span or help it shows as `arm: MESSAGE`, without a code.
        return Err(Error::new(
            Phase::Differs,
            Code::Syntax,
            format!("{unformatted} {files} not formatted: `arm fmt FILE…` rewrites them"),
        ));
    }
    Ok(text)
}

fn shown(path: &Path) -> String {
    if path == Path::new("-") {
        "<stdin>".into()
    } else {
        path.display().to_string()
    }
}

/// The files `arm fmt` names: a folder stands for the `.arm` files under it
/// (sorted; hidden entries and links skipped).
pub fn arm_files(paths: &[PathBuf], errors: &mut Vec<Error>) -> Vec<PathBuf> {
    let mut out = vec![];
    for p in paths {
        if p.is_dir() {
            let mut stack = vec![p.clone()];
            let mut found = vec![];
            while let Some(dir) = stack.pop() {
                let entries = match std::fs::read_dir(&dir) {
                    Ok(e) => e,
                    Err(e) => {
                        errors.push(io(format!("cannot read {}: {e}", dir.display())));
                        continue;
                    }
                };
                for entry in entries.flatten() {
                    let path = entry.path();
                    let hidden = entry.file_name().to_string_lossy().starts_with('.');
                    match entry.file_type() {
                        Ok(t) if t.is_dir() && !hidden => stack.push(path),
                        Ok(t)
                            if t.is_file()
                                && !hidden
                                && path.extension().is_some_and(|x| x == "arm") =>
                        {
                            found.push(path)
                        }
                        _ => {}
                    }
                }
            }
            found.sort();
            out.extend(found);
        } else {
            out.push(p.clone());
        }
    }
    out
}

/// Format one file (or standard input, into `out`): whether it changed.
fn fmt_file(path: &Path, check: bool, out: &mut String) -> Result<bool, Error> {
    let stdin = is_stdin(path);
    let (name, bytes) = if stdin {
        read_stdin()?
    } else {
        read_text(path, "script")?
    };
    let src = compile::source_from_bytes(name, bytes)?;
    let formatted = crate::fmt::format_source(&src.text).map_err(|e| match e.span {
        Some(_) => in_script(e, &src),
        None => Error {
            message: format!("{}: {}", src.name, e.message),
            ..e
        },
    })?;
    let changed = formatted != src.text;
    if stdin && !check {
        out.push_str(&formatted);
    } else if changed && !check {
        write_atomically(path, &formatted)?;
    }
    Ok(changed)
}

/// Replace a file's text all at once ([`out::write_atomic`]), so no reader
/// ever sees half a script.
fn write_atomically(path: &Path, text: &str) -> Result<(), Error> {
    let failed = |e: std::io::Error| io(format!("cannot write {}: {e}", path.display()));
    // Through a link to the file it names: a rename would replace the link.
    let target = std::fs::canonicalize(path).map_err(failed)?;
    out::write_atomic(&target, text.as_bytes()).map_err(failed)
}
