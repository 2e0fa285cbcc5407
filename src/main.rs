//! The `arm` command line: the arguments (clap) and the dispatch to
//! [`armscript::cli`], which does the work. Exit codes come from the error's
//! phase: 0 ok, 1 `arm fmt --check` found files to change (or `arm test` a
//! run that differs from its golden), 64 usage, 65 script error, 70 runtime
//! error, 74 I/O, 130 stopped by Ctrl-C, 141 standard output closed
//! (`cli::exit_code`).

#![allow(clippy::result_large_err)] // errors are the cold path, as in the library

use armscript::cli::{self, Color, Port, RunFlags, Say, Script, Target, View};
use armscript::diag::Error;
use armscript::explain;
use armscript::golden;
use armscript::runtime;
use armscript::runtime::SetValue;
use clap::{CommandFactory, Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "arm",
    version,
    about = "armscript: program sensor-guided stepper robot arms",
    after_help = "`arm doc` lists the documentation the binary carries; `arm doc language` is the language reference.\n\
                  Exit codes: 0 ok, 1 differences (`fmt --check`, `test`), 64 usage, 65 script error, \
                  70 runtime error, 74 I/O error, 130 Ctrl-C, 141 standard output closed."
)]
struct Cli {
    /// Colour in errors: auto (on a terminal, unless NO_COLOR is set), always or never.
    #[arg(long, value_enum, global = true, value_name = "WHEN", default_value_t = Color::Auto)]
    color: Color,
    /// Say less: errors and what was asked for only (no `ok` lines, notes or progress line).
    #[arg(short, long, global = true, conflicts_with = "verbose")]
    quiet: bool,
    /// Say more: what a check or run used; `arm test`: every difference.
    #[arg(short, long, global = true)]
    verbose: bool,
    #[command(subcommand)]
    command: Option<Cmd>,
}

#[derive(clap::Args)]
struct Common {
    /// The script (.arm); `-`: standard input.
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
    /// The highest protocol version to speak (`arm doc protocol`).
    #[arg(long, value_name = "N", default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=3))]
    protocol: u32,
    /// The step journal; default: $XDG_STATE_HOME/armscript/PORT.journal
    /// (or ~/.local/state/armscript/).
    #[arg(long, value_name = "FILE")]
    state: Option<PathBuf>,
}

/// The simulator (in a world) or a board on a serial port.
#[derive(clap::Args)]
struct TargetArgs {
    /// A world file (TOML); default: the built-in world. With --port, the
    /// board's fixed workspace (table, fixtures), checked before anything moves.
    #[arg(long, value_name = "W.toml")]
    world: Option<PathBuf>,
    #[command(flatten)]
    board: BoardOpts,
}

/// A board instead of the simulator, when `--port` is given.
#[derive(clap::Args)]
struct BoardOpts {
    /// Drive the board on this serial port instead of the simulator.
    #[arg(long, value_name = "PATH")]
    port: Option<String>,
    /// Line speed of --port.
    #[arg(long, value_name = "N", default_value_t = 115_200, requires = "port")]
    baud: u32,
    /// The highest protocol version to speak on --port (`arm doc protocol`).
    #[arg(long, value_name = "N", default_value_t = 3, requires = "port",
          value_parser = clap::value_parser!(u32).range(1..=3))]
    protocol: u32,
    /// The step journal of --port; default: $XDG_STATE_HOME/armscript/PORT.journal.
    #[arg(long, value_name = "FILE", requires = "port")]
    state: Option<PathBuf>,
}

impl BoardOpts {
    fn port(self) -> Option<Port> {
        let BoardOpts {
            port,
            baud,
            protocol,
            state,
        } = self;
        port.map(|port| Port {
            port,
            baud,
            protocol,
            state,
        })
    }
}

impl TargetArgs {
    fn target(self) -> Target {
        match self.board.port() {
            Some(port) => Target::Board(port, self.world),
            None => Target::Sim(self.world),
        }
    }
}

impl PortArgs {
    fn port(self) -> Port {
        Port {
            port: self.port,
            baud: self.baud,
            protocol: self.protocol,
            state: self.state,
        }
    }
}

impl Common {
    fn script(self) -> Script {
        Script {
            file: self.file,
            profile: self.profile,
        }
    }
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
        #[arg(long = "set", value_name = "NAME=VALUE", value_parser = runtime::parse_set)]
        sets: Vec<(String, SetValue)>,
        /// Where to write the SVG (`-`: standard output).
        #[arg(short, long, value_name = "OUT.svg|-")]
        output: PathBuf,
        /// Which view to draw.
        #[arg(long, value_enum, default_value_t = View::Both)]
        view: View,
    },
    /// Parse, compile and check a script, its known motions in a world; moves nothing.
    Check {
        #[command(flatten)]
        common: Common,
        /// The world to check known motions in (TOML); default: the built-in
        /// world, the one `arm run` uses.
        #[arg(long, value_name = "W.toml")]
        world: Option<PathBuf>,
        /// Check with a script `param` given: --set name=value (repeatable);
        /// without any, each `param` may be anything.
        #[arg(long = "set", value_name = "NAME=VALUE", value_parser = runtime::parse_set)]
        sets: Vec<(String, SetValue)>,
        /// Also say how long it takes on the arm, statement by statement (`arm doc timing`).
        #[arg(long)]
        time: bool,
        /// Print one JSON object: the diagnostics, where the check stopped, the time (`arm doc json`).
        #[arg(long)]
        json: bool,
    },
    /// Lay scripts out in the one canonical layout, in place (`arm doc editors`).
    Fmt {
        /// Scripts (.arm), or folders of them; `-`: standard input to standard output.
        #[arg(required = true, value_name = "FILE")]
        files: Vec<PathBuf>,
        /// Change nothing: list the files that are not formatted (exit 1 if any).
        #[arg(long)]
        check: bool,
    },
    /// Golden tests: run every NAME.arm that has a NAME.golden beside it and
    /// compare (status, instructions, trace, report); exit 1 if any differs.
    Test {
        /// Scripts (.arm), or folders of them; default: the current folder.
        #[arg(value_name = "PATH")]
        paths: Vec<PathBuf>,
        /// Write NAME.golden.new for each script without a golden or whose run differs.
        #[arg(long, conflicts_with_all = ["accept", "port"])]
        record: bool,
        /// Make each (read) NAME.golden.new the golden, then test.
        #[arg(long)]
        accept: bool,
        /// How many scripts run at once (default and most: one per core).
        #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..))]
        jobs: Option<u32>,
        /// Let `# world:` and `# profile:` name files outside the script's folder.
        #[arg(long)]
        allow_outside: bool,
        /// With --port: run on the board, one script after another, and compare its step counts.
        #[command(flatten)]
        board: BoardOpts,
        /// Print one JSON object: each script's outcome and the counts (`arm doc json`).
        #[arg(long)]
        json: bool,
    },
    /// Print the instruction stream, one instruction per line with its source line.
    Compile {
        #[command(flatten)]
        common: Common,
        /// Print one JSON object: the instructions, or the diagnostics (`arm doc json`).
        #[arg(long)]
        json: bool,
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
        /// Multiply motion, line and ranging times (1: real time; 0: as fast as possible).
        #[arg(long, value_name = "F", default_value_t = 1.0)]
        time_scale: f64,
        /// The serial line's speed the board keeps time for, bits per second.
        #[arg(long, value_name = "N", default_value_t = 115_200)]
        baud: u32,
        /// Inject faults, e.g. corrupt-reply=3,drop-reply=5,reset-in=4,hang-in=6,stall=2:400.
        #[arg(long, value_name = "SPEC", hide = true)]
        fault: Option<String>,
        /// Start the emulated arm at this pose, unknown to the host: "waist=12 shoulder=50 elbow=40".
        #[arg(long, value_name = "POSE")]
        start: Option<String>,
        /// Watch the emulated arm in a browser: a live page on a loopback
        /// address (default 127.0.0.1 and a free port), printed as `view: URL`
        /// on standard error (`arm doc plots`).
        #[arg(long, value_name = "ADDR", num_args = 0..=1, require_equals = true,
              default_missing_value = "127.0.0.1:0",
              value_parser = armscript::view::server::parse_addr)]
        view: Option<std::net::SocketAddr>,
    },
    /// Explain an error code at length (e.g. `arm explain A013`); without one, list them.
    Explain {
        /// The code, as errors show it: A001…A020.
        code: Option<String>,
    },
    /// Print a page of the documentation (e.g. `arm doc worlds`); without one, list them.
    Doc {
        /// The page: language, errors, worlds, profile, repl, json, timing, …
        topic: Option<String>,
    },
    /// Print a shell's completion script: `arm completions bash > ~/.local/share/bash-completion/completions/arm`.
    Completions {
        /// The shell.
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
    /// Print the manual page (roff): `arm man > arm.1; man ./arm.1`.
    Man,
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
        /// Take as long as the arm would: pace the simulator by the arm's
        /// clock (`arm doc realtime`); a board is real time already.
        #[arg(long)]
        realtime: bool,
        /// Watch the arm in a browser and jog it from the page's keys: a
        /// live page on a loopback address (default 127.0.0.1 and a free
        /// port; `--view=127.0.0.1:8000`), printed as `view: URL` on
        /// standard error (`arm doc repl`).
        #[arg(long, value_name = "ADDR", num_args = 0..=1, require_equals = true,
              default_missing_value = "127.0.0.1:0",
              value_parser = armscript::view::server::parse_addr)]
        view: Option<std::net::SocketAddr>,
    },
    /// Serve the Language Server Protocol on standard input and output (for editors).
    Lsp {
        /// A robot profile (TOML); default: the built-in RM-101.
        #[arg(long, value_name = "FILE")]
        profile: Option<PathBuf>,
        /// Standard input and output, the only transport (vscode-languageclient
        /// adds this flag for a server it starts over stdio).
        #[arg(long)]
        stdio: bool,
    },
    /// List the serial ports of this system.
    Ports,
    /// Declare that the arm stands at its home pose (put there by hand).
    Zero {
        #[command(flatten)]
        link: PortArgs,
    },
    /// Find the arm's homing switches (the profile's `[[endstops]]`) and move it home.
    Home {
        #[command(flatten)]
        link: PortArgs,
        /// A robot profile (TOML); default: the built-in RM-101.
        #[arg(long, value_name = "FILE")]
        profile: Option<PathBuf>,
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
            let code = if e.use_stderr() { 64 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    cli::use_colour(cli.color);
    let say = Say {
        quiet: cli.quiet,
        verbose: cli.verbose,
    };
    // `arm` alone: the help, as cargo does.
    let Some(command) = cli.command else {
        let help = Cli::command().render_help().to_string();
        return finish(Ok(help));
    };
    // Each command returns what it prints last, or the error that ends it.
    let done: Result<String, Error> = match command {
        Cmd::Check {
            common,
            world,
            sets,
            time,
            json,
        } => {
            let opts = cli::CheckOpts {
                world,
                sets,
                time,
                json,
            };
            return exit_with(cli::check(&common.script(), &opts, say));
        }
        Cmd::Compile { common, json } => {
            return exit_with(cli::compile(&common.script(), json));
        }
        Cmd::Fmt { files, check } => cli::fmt(&files, check),
        Cmd::Test {
            paths,
            record,
            accept,
            jobs,
            allow_outside,
            board,
            json,
        } => {
            let opts = golden::Options {
                paths,
                record,
                accept,
                verbose: say.verbose,
                jobs: jobs.map(|n| n as usize),
                port: board.port(),
                allow_outside,
            };
            return exit_with(test(&opts, json, say));
        }
        Cmd::Run {
            common,
            target,
            flags,
        } => {
            let json = flags.json;
            match cli::run(&common.script(), &target.target(), flags, say) {
                Ok(()) => Ok(String::new()),
                // The JSON on standard output holds the error.
                Err(e) if json => return ExitCode::from(cli::exit_code(&e)),
                Err(e) => Err(e),
            }
        }
        Cmd::Plot {
            common,
            world,
            sets,
            output,
            view,
        } => {
            let sets = runtime::set_values(&sets);
            cli::plot(&common.script(), world.as_deref(), sets, &output, view)
                .map(|_| String::new())
        }
        Cmd::Board {
            link,
            world,
            profile,
            time_scale,
            baud,
            fault,
            start,
            view,
        } => cli::board(
            &link,
            world.as_deref(),
            profile.as_deref(),
            (time_scale, baud),
            (fault.as_deref(), start.as_deref()),
            say,
            view,
        )
        .map(|_| String::new()),
        Cmd::Explain { code: None } => Ok(explain::index()),
        Cmd::Explain { code: Some(c) } => {
            explain::lookup(&c).map(explain::text).map_err(cli::usage)
        }
        Cmd::Doc { topic: None } => Ok(explain::doc_index()),
        Cmd::Doc { topic: Some(t) } => explain::doc(&t).map(str::to_string).map_err(cli::usage),
        Cmd::Completions { shell } => {
            let mut out = Vec::new();
            clap_complete::generate(shell, &mut Cli::command(), "arm", &mut out);
            Ok(String::from_utf8_lossy(&out).into_owned())
        }
        Cmd::Man => {
            let mut out = Vec::new();
            match clap_mangen::Man::new(Cli::command()).render(&mut out) {
                Ok(()) => Ok(String::from_utf8_lossy(&out).into_owned()),
                Err(e) => Err(cli::usage(format!("cannot make the manual page: {e}"))),
            }
        }
        Cmd::Repl {
            target,
            profile,
            echo,
            realtime,
            view,
        } => match cli::repl(&target.target(), profile.as_deref(), echo, realtime, view) {
            Ok(code) => return ExitCode::from(code.clamp(0, 255) as u8),
            Err(e) => Err(e),
        },
        Cmd::Lsp { profile, stdio: _ } => match cli::load_profile(profile.as_deref()) {
            Ok(p) => return ExitCode::from(armscript::lsp::run(p) as u8),
            Err(e) => Err(e),
        },
        Cmd::Ports => cli::ports(),
        Cmd::Zero { link } => cli::zero(&link.port()),
        Cmd::Where { link, profile } => cli::where_is(&link.port(), profile.as_deref()),
        Cmd::Home { link, profile } => cli::home(&link.port(), profile.as_deref()),
    };
    finish(done)
}

/// Print what a command returned, or its error, and exit with its code.
fn finish(done: Result<String, Error>) -> ExitCode {
    let done = done.and_then(|text| armscript::diag::out::print(&text, "the output"));
    match done {
        Ok(()) => ExitCode::SUCCESS,
        // The reader went away: end quietly, as `cat` does.
        Err(e) if armscript::diag::out::is_closed(&e) => ExitCode::from(cli::exit_code(&e)),
        Err(e) => {
            eprint!("{}", cli::render(&e));
            ExitCode::from(cli::exit_code(&e))
        }
    }
}

/// A command that prints its own outcome (text or JSON) and its exit code.
fn exit_with(done: Result<cli::Printed, Error>) -> ExitCode {
    match done {
        Ok(p) => match armscript::diag::out::print(&p.text, "the output") {
            Ok(()) => ExitCode::from(p.exit),
            Err(e) => finish(Err(e)),
        },
        Err(e) => finish(Err(e)),
    }
}

/// `arm test`: the golden tests (`crate::golden`), as text or one JSON
/// object; `-q` prints only the scripts that failed and the counts.
fn test(opts: &golden::Options, json: bool, say: Say) -> Result<cli::Printed, Error> {
    let summary = match golden::test(opts) {
        Ok(s) => s,
        Err(e) if json => {
            return Ok(cli::Printed {
                text: cli::json_line(&TestJson {
                    status: "error",
                    exit: cli::exit_code(&e),
                    passed: 0,
                    failed: 0,
                    scripts: vec![],
                    diagnostics: runtime::Diagnostic::all(&e, "", ""),
                }),
                exit: cli::exit_code(&e),
            });
        }
        Err(e) => return Err(e),
    };
    let exit = summary.exit.clamp(0, 255) as u8;
    let text = if json {
        cli::json_line(&TestJson {
            status: if summary.failed == 0 { "ok" } else { "failed" },
            exit,
            passed: summary.passed,
            failed: summary.failed,
            scripts: summary
                .results
                .iter()
                .map(|r| ScriptJson {
                    path: r.path.display().to_string(),
                    passed: r.passed,
                    detail: r
                        .detail
                        .iter()
                        .map(|l| l.trim_start().to_string())
                        .collect(),
                })
                .collect(),
            diagnostics: vec![],
        })
    } else if say.quiet {
        let mut t = String::new();
        for r in summary.results.iter().filter(|r| !r.passed) {
            t.push_str(&format!("FAILED  {}\n", r.path.display()));
            for l in &r.detail {
                t.push_str(l);
                t.push('\n');
            }
        }
        t.push_str(&format!(
            "{} passed, {} failed\n",
            summary.passed, summary.failed
        ));
        t
    } else {
        summary.text
    };
    Ok(cli::Printed { text, exit })
}

/// What `arm test --json` prints (docs/json.md).
#[derive(serde::Serialize)]
struct TestJson {
    /// `ok`, `failed` (some differ) or `error` (nothing could be tested).
    status: &'static str,
    exit: u8,
    passed: usize,
    failed: usize,
    scripts: Vec<ScriptJson>,
    diagnostics: Vec<runtime::Diagnostic>,
}

#[derive(serde::Serialize)]
struct ScriptJson {
    path: String,
    passed: bool,
    /// What `arm test` prints under the script's line: its differences or its error.
    detail: Vec<String>,
}
