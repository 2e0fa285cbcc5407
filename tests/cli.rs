//! The `arm` command line, run as a process: exit codes (0, 64, 65, 70, 74,
//! 130), the trace CSV, `--json`, `--set`, `--world` and `--profile`, `arm
//! plot` and `arm run --html`; the check in a world; the shell's
//! conventions: `-` for standard input, completions, the manual page,
//! `--color` and NO_COLOR, `-q`/`-v`, Ctrl-C, `arm` alone, `arm doc`.

use assert_cmd::Command;
use std::path::PathBuf;

fn arm() -> Command {
    Command::cargo_bin("arm").expect("the arm binary is built")
}

fn repo(p: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(p)
}

fn temp(name: &str, text: &[u8]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("armscript-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let p = dir.join(name);
    std::fs::write(&p, text).expect("write temp file");
    p
}

fn code(cmd: &mut Command) -> i32 {
    cmd.output()
        .expect("runs")
        .status
        .code()
        .expect("exit code")
}

#[test]
fn ok_runs_exit_0() {
    arm()
        .args(["run"])
        .arg(repo("scripts/figure7.arm"))
        .assert()
        .code(0);
    arm()
        .args(["check"])
        .arg(repo("scripts/figure7.arm"))
        .assert()
        .code(0)
        .stdout(predicates::str::contains("ok"));
}

#[test]
fn usage_errors_exit_64() {
    assert_eq!(code(arm().args(["frobnicate"])), 64);
    assert_eq!(code(arm().args(["run"])), 64);
    let f = repo("scripts/figure7.arm");
    assert_eq!(
        code(arm().arg("run").arg(&f).args(["--set", "nonsense"])),
        64
    );
    assert_eq!(code(arm().arg("run").arg(&f).args(["--set", "x=1"])), 64);
    assert_eq!(code(arm().arg("run").arg(&f).args(["--timeout", "-1"])), 64);
    let p = temp("need_param.arm", b"param height\nhome\n");
    let out = arm().arg("run").arg(&p).output().expect("runs");
    assert_eq!(out.status.code(), Some(64));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--set height="));
    // --help is not an error.
    assert_eq!(code(arm().arg("--help")), 0);
}

#[test]
fn a_set_of_another_type_than_the_default_is_a_usage_error_before_anything_moves() {
    let p = temp(
        "typed.arm",
        b"param platform = 0\nparam lift = true\nparam label = \"box\"\nhome\nturn 10\nreport p=platform\n",
    );
    let trace = temp("typed.csv", b"");
    std::fs::remove_file(&trace).expect("no trace yet");
    for (set, want, got) in [
        ("platform=abc", "is a number", "not a string"),
        ("platform=true", "is a number", "not a boolean"),
        ("lift=3", "is a boolean", "not a number"),
        ("label=7", "is a string", "not a number"),
    ] {
        let out = arm()
            .arg("run")
            .arg(&p)
            .args(["--set", set, "--trace"])
            .arg(&trace)
            .output()
            .expect("runs");
        assert_eq!(out.status.code(), Some(64), "{set}");
        let err = String::from_utf8_lossy(&out.stderr);
        let name = set.split('=').next().unwrap_or_default();
        assert!(
            err.contains(&format!("`param {name}` {want}")) && err.contains(got),
            "{set}: {err}"
        );
        assert!(out.stdout.is_empty(), "{set}");
        // Nothing moved: no step command was recorded.
        let rows = std::fs::read_to_string(&trace).unwrap_or_default();
        assert!(rows.lines().nth(1).is_none(), "{set}: {rows}");
    }
    // Of the default's type, it runs.
    let out = arm()
        .arg("run")
        .arg(&p)
        .args([
            "--set",
            "platform=29",
            "--set",
            "lift=false",
            "--set",
            "label=can",
        ])
        .output()
        .expect("runs");
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("p = 29"));
}

#[test]
fn script_errors_exit_65_with_location() {
    let p = temp("bad.arm", b"home\nhmov z=-10 dx=5 count=3\n");
    let out = arm().arg("check").arg(&p).output().expect("runs");
    assert_eq!(out.status.code(), Some(65));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.arm:2:1: error[A003]: unknown statement `hmov`"),
        "{err}"
    );
    assert!(err.contains("did you mean `hmove`?"), "{err}");
    assert_eq!(code(arm().arg("compile").arg(&p)), 65);
    assert_eq!(code(arm().arg("run").arg(&p)), 65);
    // Not UTF-8.
    let p = temp("bytes.arm", b"home\n\xff\xfe\n");
    let out = arm().arg("check").arg(&p).output().expect("runs");
    assert_eq!(out.status.code(), Some(65));
    assert!(String::from_utf8_lossy(&out.stderr).contains(":2:1:"));
}

#[test]
fn runtime_errors_exit_70() {
    let p = temp(
        "miss.arm",
        b"home; turn -30\nmove x=250 z=-10\nhmove dx=5 count=4 until light\n",
    );
    let out = arm().arg("run").arg(&p).output().expect("runs");
    assert_eq!(out.status.code(), Some(70));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("miss.arm:3:1"), "{err}");
    assert!(err.contains("the arm stopped at X="), "{err}");
}

#[test]
fn io_errors_exit_74() {
    assert_eq!(code(arm().args(["run", "/nonexistent/x.arm"])), 74);
    let f = repo("scripts/figure7.arm");
    assert_eq!(
        code(
            arm()
                .arg("run")
                .arg(&f)
                .args(["--world", "/nonexistent/w.toml"])
        ),
        74
    );
    assert_eq!(
        code(
            arm()
                .arg("run")
                .arg(&f)
                .args(["--trace", "/nonexistent/dir/t.csv"])
        ),
        74
    );
}

#[test]
fn timeout_stops_an_endless_loop() {
    let p = temp("loop.arm", b"let i = 0\nwhile true {\n  i = i + 1\n}\n");
    let out = arm()
        .arg("run")
        .arg(&p)
        .args(["--timeout", "0.3", "--max-instructions", "100000000000"])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(70));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cancelled"));
}

#[test]
fn trace_csv_is_the_papers_figure7() {
    let out = arm()
        .arg("run")
        .arg(repo("scripts/figure7.arm"))
        .args(["--trace", "-"])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(0));
    let text = String::from_utf8_lossy(&out.stdout);
    let mut lines = text.lines();
    assert_eq!(
        lines.next(),
        Some("line,speed,m1,m2,m3,m4,m5,m6,waist,shoulder,elbow,x,z,t")
    );
    // It first turns away from the built-in world's box (the paper's case a).
    let turn: Vec<&str> = lines.next().expect("a row").split(',').collect();
    assert_eq!(&turn[..8], ["3", "10", "-750", "0", "0", "0", "0", "0"]);
    let first: Vec<&str> = lines.next().expect("a row").split(',').collect();
    assert_eq!(
        &first[..8],
        ["4", "10", "0", "-100", "-829", "-1406", "1406", "0"]
    );
    assert_eq!(lines.count(), 10);
}

#[test]
fn json_report_pose_and_error() {
    let p = temp(
        "report.arm",
        b"param offset = 1\nhome; turn -30\nmove x=250 z=-10\nreport x=pose.x + offset\n",
    );
    let out = arm()
        .arg("run")
        .arg(&p)
        .args(["--json", "--set", "offset=2"])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["status"], "ok");
    let x = v["report"]["x"].as_f64().expect("x reported");
    assert!((x - 252.0).abs() < 0.3, "{x}");
    assert!((v["pose"]["z"].as_f64().expect("pose z") + 10.0).abs() < 0.3);
    assert!(v["held"].is_null());

    let p = temp(
        "err.arm",
        b"home; turn -30\nmove x=250 z=-10\nhmove dx=5 count=2 until touch\n",
    );
    let out = arm()
        .arg("run")
        .arg(&p)
        .arg("--json")
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(70));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["status"], "error");
    assert_eq!(v["error"]["line"], 3);
    assert_eq!(v["error"]["column"], 1);
    assert!(
        v["error"]["message"]
            .as_str()
            .expect("message")
            .contains("touch")
    );
}

#[test]
fn worlds_and_profiles_are_checked() {
    let f = repo("scripts/figure7.arm");
    let w = temp("empty.toml", b"temperature_c = 31.0\n");
    assert_eq!(code(arm().arg("run").arg(&f).arg("--world").arg(&w)), 0);
    let w = temp("bad.toml", b"temperature_c = 31.0\ncolour = 3\n");
    let out = arm()
        .arg("run")
        .arg(&f)
        .arg("--world")
        .arg(&w)
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(64));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml:2:1"), "{err}");
    assert!(err.contains("colour"), "{err}");

    let text = armscript::profile::RM101_TOML.replace("[1.0, 20.0]", "[1.0, 5.0]");
    let prof = temp("slow.toml", text.as_bytes());
    // The profile's speed limits apply: the default speed 10 is now out of range.
    let out = arm()
        .arg("check")
        .arg(&f)
        .arg("--profile")
        .arg(&prof)
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(64));
    assert!(String::from_utf8_lossy(&out.stderr).contains("default_speed"));
}

#[test]
fn plot_and_html_exit_codes() {
    let f = repo("scripts/search_and_grasp.arm");
    let svg = temp("out.svg", b"");
    let html = temp("out.html", b"");
    arm()
        .arg("plot")
        .arg(&f)
        .arg("-o")
        .arg(&svg)
        .assert()
        .code(0);
    let text = std::fs::read_to_string(&svg).expect("the SVG");
    assert!(text.starts_with("<svg") && text.contains("class=\"sweep wide\""));
    // `-o -`: the same picture on standard output.
    let out = arm()
        .arg("plot")
        .arg(&f)
        .args(["-o", "-"])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(0));
    assert_eq!(String::from_utf8_lossy(&out.stdout), text);
    // `--set` is checked as for `arm run`: a required `param`, an unknown name.
    let need = temp("need_plot.arm", b"param h\nhome\n");
    assert_eq!(code(arm().arg("plot").arg(&need).arg("-o").arg(&svg)), 64);
    assert_eq!(
        code(
            arm()
                .arg("plot")
                .arg(&f)
                .arg("-o")
                .arg(&svg)
                .args(["--set", "x=1"])
        ),
        64
    );
    // No output file named: usage.
    assert_eq!(code(arm().arg("plot").arg(&f)), 64);
    assert_eq!(
        code(
            arm()
                .arg("plot")
                .arg(&f)
                .args(["-o", "/nonexistent/d/p.svg"])
        ),
        74
    );
    assert_eq!(
        code(
            arm()
                .arg("run")
                .arg(&f)
                .args(["--html", "/nonexistent/d/r.html"])
        ),
        74
    );
    // A script that does not compile moves nothing and writes nothing.
    let bad = temp("bad_plot.arm", b"home\nhmov dx=5\n");
    let none = temp("none.html", b"");
    std::fs::remove_file(&none).expect("start without the page");
    assert_eq!(
        code(arm().arg("run").arg(&bad).arg("--html").arg(&none)),
        65
    );
    assert!(!none.exists(), "no page for a script that never ran");
    assert_eq!(code(arm().arg("plot").arg(&bad).arg("-o").arg(&none)), 65);
    assert!(!none.exists());
    // A run that fails at run time still gets its page (up to the error), and exits 70.
    let miss = temp(
        "miss_html.arm",
        b"home; turn -30\nmove x=250 z=-10\nhmove dx=5 count=4 until light\n",
    );
    assert_eq!(
        code(arm().arg("run").arg(&miss).arg("--html").arg(&html)),
        70
    );
    let page = std::fs::read_to_string(&html).expect("the page");
    assert!(
        page.contains("\"status\":\"error\""),
        "the page knows the run failed"
    );
    assert!(
        page.contains("never held within the move"),
        "the page shows the error"
    );
}

fn run_out(cmd: &mut Command) -> (i32, String, String) {
    let out = cmd.output().expect("runs");
    (
        out.status.code().expect("exit code"),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// `home` then a joint move that puts the fingers below the floor: in the
/// built-in world the hand meets the box first.
const INTO_THE_FLOOR: &[u8] = b"home\njoints shoulder=-9.88 elbow=89.3\n";

#[test]
fn the_check_refuses_a_known_collision_in_its_world_as_the_run_fails_it() {
    let p = temp("floor.arm", INTO_THE_FLOOR);
    let empty = repo("tests/data/worlds/empty.toml");
    // An empty world has a floor.
    let (code, out, err) = run_out(arm().arg("check").arg(&p).arg("--world").arg(&empty));
    assert_eq!(code, 65, "{out}{err}");
    assert!(
        err.contains("error[A015]") && err.contains("into the floor"),
        "{err}"
    );
    assert!(
        err.contains("found by the check, before anything moved"),
        "{err}"
    );
    // The built-in world (no --world): the box, as `arm run` meets it.
    let (code, _, err) = run_out(arm().arg("check").arg(&p));
    assert_eq!(code, 65, "{err}");
    assert!(err.contains("the hand would run into `box`"), "{err}");
    // `arm run` checks in its world too: refused before a single step command.
    let csv = temp("floor.csv", b"");
    let (code, _, err) = run_out(
        arm()
            .arg("run")
            .arg(&p)
            .arg("--world")
            .arg(&empty)
            .arg("--trace")
            .arg(&csv),
    );
    assert_eq!(code, 65, "{err}");
    assert!(err.contains("into the floor"), "{err}");
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "", "nothing moved");
    // A world far away: the floor still.
    let far = temp(
        "far.toml",
        b"[[object]]\nname = \"far\"\nshape = \"box\"\ndirection_deg = 170\ndistance_mm = 500\nwidth_mm = 20\ndepth_mm = 20\nheight_mm = 20\n",
    );
    let (code, _, err) = run_out(arm().arg("check").arg(&p).arg("--world").arg(&far));
    assert_eq!(code, 65, "{err}");
    assert!(err.contains("into the floor"), "{err}");
    // A motion that keeps clear passes both.
    let fine = temp("fine.arm", b"home\nturn -30\nmove x=250 z=-10\n");
    assert_eq!(code_of(arm().arg("check").arg(&fine)), 0);
    assert_eq!(code_of(arm().arg("run").arg(&fine)), 0);
}

fn code_of(cmd: &mut Command) -> i32 {
    code(cmd)
}

#[test]
fn what_a_sensor_decides_the_check_leaves_to_the_run() {
    // The README's first example: its search passes over case a's box and
    // the hand runs into it; where it searches depends on the sweep.
    let readme = std::fs::read_to_string(repo("README.md")).unwrap();
    let first = readme
        .split("```\n")
        .nth(1)
        .expect("the README's first example");
    assert!(first.starts_with("sweep step=0.8"), "{first}");
    let p = temp("card.arm", first.as_bytes());
    assert_eq!(code_of(arm().arg("check").arg(&p)), 0);
    let (code, _, err) = run_out(arm().arg("run").arg(&p));
    assert_eq!(code, 70, "{err}");
    assert!(
        err.contains("error[A015]") && err.contains("`box`"),
        "{err}"
    );
    // In the world it was written for, both pass.
    let b = repo("scripts/worlds/paper-b.toml");
    assert_eq!(
        code_of(arm().arg("check").arg(&p).arg("--world").arg(&b)),
        0
    );
    assert_eq!(code_of(arm().arg("run").arg(&p).arg("--world").arg(&b)), 0);
    // A waist the check does not know (a `param` it may be given): a
    // straight move down is still followed against the floor, the same at
    // every waist angle; `arm run` knows `w`, and refuses it too.
    let down = temp(
        "down.arm",
        b"param w = -20\nmove x=197 z=-172 waist=-30\nturn w\nvmove down dz=2 count=6\n",
    );
    for cmd in ["check", "run"] {
        let (code, _, err) = run_out(arm().arg(cmd).arg(&down));
        assert_eq!(code, 65, "{cmd}: {err}");
        assert!(
            err.contains(":4:1: error[A015]") && err.contains("floor"),
            "{err}"
        );
    }
}

#[test]
fn check_set_gives_a_param_a_value() {
    let p = temp(
        "param.arm",
        b"param low = 0\nhome\nif low == 1 {\n  joints shoulder=-9.88 elbow=89.3\n}\n",
    );
    let empty = repo("tests/data/worlds/empty.toml");
    // Whatever `low` will be: the check follows both ways and finds the floor.
    assert_eq!(
        code_of(arm().arg("check").arg(&p).arg("--world").arg(&empty)),
        65
    );
    let with = |v: &str| {
        code_of(
            arm()
                .arg("check")
                .arg(&p)
                .arg("--world")
                .arg(&empty)
                .args(["--set", v]),
        )
    };
    assert_eq!(with("low=0"), 0);
    assert_eq!(with("low=1"), 65);
    assert_eq!(with("high=1"), 64);
}

fn json_of(stdout: &str) -> serde_json::Value {
    assert_eq!(stdout.lines().count(), 1, "one line: {stdout}");
    serde_json::from_str(stdout).expect("one JSON object")
}

#[test]
fn check_compile_and_test_print_json() {
    let p = temp("floor-json.arm", INTO_THE_FLOOR);
    let (code, out, err) = run_out(arm().arg("check").arg(&p).arg("--json"));
    assert_eq!(code, 65);
    assert_eq!(err, "", "with --json the error is in the JSON only");
    let v = json_of(&out);
    assert_eq!(v["status"], "error");
    assert_eq!(v["exit"], 65);
    let d = &v["diagnostics"][0];
    assert_eq!(d["code"], "A015");
    assert_eq!(d["severity"], "error");
    assert_eq!(
        (d["line"].as_u64(), d["column"].as_u64()),
        (Some(2), Some(1))
    );
    assert_eq!(
        (d["end_line"].as_u64(), d["end_column"].as_u64()),
        (Some(2), Some(33))
    );
    assert!(d["help"].is_string() && d["note"].is_string());

    let ok = repo("scripts/figure7.arm");
    let (code, out, _) = run_out(arm().arg("check").arg(&ok).args(["--json", "--time"]));
    assert_eq!(code, 0);
    let v = json_of(&out);
    assert_eq!(v["status"], "ok");
    assert_eq!(v["diagnostics"], serde_json::json!([]));
    assert_eq!(v["time"]["bound"], "exact");
    assert!(v["time"]["total_s"].as_f64().unwrap() > 0.5);

    let (code, out, _) = run_out(arm().arg("compile").arg(&ok).arg("--json"));
    assert_eq!(code, 0);
    let v = json_of(&out);
    let text = run_out(arm().arg("compile").arg(&ok)).1;
    let listed: Vec<String> = v["instructions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| {
            format!(
                "{:04}  line {:<4} {}",
                i["index"].as_u64().unwrap(),
                i["line"].as_u64().unwrap(),
                i["text"].as_str().unwrap()
            )
        })
        .collect();
    assert_eq!(
        listed.join("\n") + "\n",
        text,
        "the same instructions as the text"
    );

    let bad = temp("bad-json.arm", b"home\nhmov dx=5\n");
    let (code, out, _) = run_out(arm().arg("compile").arg(&bad).arg("--json"));
    assert_eq!(code, 65);
    let v = json_of(&out);
    assert_eq!(v["diagnostics"][0]["code"], "A003");

    let d = repo("scripts");
    let (code, out, _) = run_out(arm().arg("test").arg(&d).arg("--json"));
    assert_eq!(code, 0, "{out}");
    let v = json_of(&out);
    assert_eq!(v["status"], "ok");
    let scripts = v["scripts"].as_array().unwrap();
    assert_eq!(v["passed"].as_u64(), Some(scripts.len() as u64));
    assert!(scripts.iter().all(|s| s["passed"] == true));
    let (code, out, _) = run_out(
        arm()
            .arg("test")
            .arg(repo("tests/data/nothing-here"))
            .arg("--json"),
    );
    assert_eq!(code, 74);
    assert_eq!(json_of(&out)["status"], "error");
}

#[test]
fn a_run_that_fails_before_it_starts_prints_its_error_as_json() {
    let p = temp("fails-check.arm", b"home\nhmove dx=5 count=2\nhmov\n");
    let (code, out, err) = run_out(arm().arg("run").arg(&p).arg("--json"));
    assert_eq!(code, 65, "{err}");
    let v = json_of(&out);
    assert_eq!(v["status"], "error");
    assert!(v["pose"].is_null());
    assert_eq!(v["error"]["code"], "A003");
    assert_eq!(v["error"]["line"], 3);
    let missing = repo("tests/data/no-such-script.arm");
    let (code, out, _) = run_out(arm().arg("run").arg(&missing).arg("--json"));
    assert_eq!(code, 74);
    assert_eq!(json_of(&out)["error"]["code"], "A020");
}

#[test]
fn json_pose_numbers_are_exact_decimals() {
    let p = temp("decimals.arm", b"move x=170 z=-100\n");
    let empty = repo("tests/data/worlds/empty.toml");
    let (code, out, _) = run_out(
        arm()
            .arg("run")
            .arg(&p)
            .arg("--json")
            .arg("--world")
            .arg(&empty),
    );
    assert_eq!(code, 0);
    // 13.88 is -778 steps of 0.04 from 45: 13.879999999999999 in binary.
    assert!(out.contains("\"shoulder\":13.88,"), "{out}");
    assert!(out.contains("\"elbow\":113.16,"), "{out}");
    assert!(
        out.contains("\"wrist\":-99.28,") || out.contains("\"wrist\":-99.3,"),
        "{out}"
    );
}

#[test]
fn a_dash_reads_the_script_from_standard_input() {
    let text = std::fs::read(repo("scripts/figure7.arm")).unwrap();
    for cmd in [
        &["check", "-"][..],
        &["compile", "-"],
        &["run", "-"],
        &["fmt", "-"],
    ] {
        let out = arm().args(cmd).write_stdin(text.clone()).output().unwrap();
        assert_eq!(
            out.status.code(),
            Some(0),
            "{cmd:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let from_file = run_out(arm().arg("compile").arg(repo("scripts/figure7.arm"))).1;
    let out = arm()
        .args(["compile", "-"])
        .write_stdin(text.clone())
        .output()
        .unwrap();
    assert_eq!(String::from_utf8_lossy(&out.stdout), from_file);
    let out = arm()
        .args(["check", "-"])
        .write_stdin("home\nhmov\n")
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(65));
    assert!(String::from_utf8_lossy(&out.stderr).starts_with("<stdin>:2:1: error[A003]"));
    // The debugger reads its commands there: not with a script on it.
    let out = arm()
        .args(["run", "-", "--step"])
        .write_stdin(text)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(64));
}

#[test]
fn completions_for_every_shell_and_a_manual_page() {
    for shell in ["bash", "zsh", "fish", "powershell"] {
        let (code, out, err) = run_out(arm().args(["completions", shell]));
        assert_eq!(code, 0, "{shell}: {err}");
        assert!(
            out.contains("arm") && out.contains("check") && out.contains("world"),
            "{shell}"
        );
    }
    assert_eq!(code_of(arm().args(["completions", "tcsh"])), 64);
    let (code, man, _) = run_out(arm().arg("man"));
    assert_eq!(code, 0);
    assert!(
        man.starts_with(".ie") || man.starts_with(".TH"),
        "{}",
        &man[..80]
    );
    assert!(
        man.contains(".TH arm 1") && man.contains("check"),
        "roff for arm(1)"
    );
}

#[test]
fn colour_as_asked_and_never_with_no_color() {
    let p = temp("colour.arm", b"home\nhmov dx=5\n");
    let esc = |args: &[&str], no_color: Option<&str>| {
        let mut c = arm();
        c.arg("check").arg(&p).args(args).env_remove("NO_COLOR");
        if let Some(v) = no_color {
            c.env("NO_COLOR", v);
        }
        let (code, _, err) = run_out(&mut c);
        assert_eq!(code, 65);
        err.contains('\u{1b}')
    };
    assert!(esc(&["--color", "always"], None));
    assert!(!esc(&["--color", "never"], None));
    // auto: standard error is a pipe here.
    assert!(!esc(&[], None));
    assert!(!esc(&["--color", "auto"], Some("1")));
    // An explicit always wins over NO_COLOR.
    assert!(esc(&["--color", "always"], Some("1")));
    // Without colour the text is the same as it always was.
    let plain = run_out(arm().arg("check").arg(&p).args(["--color", "never"])).2;
    assert!(
        plain.starts_with(&format!("{}:2:1: error[A003]", p.display())),
        "{plain}"
    );
}

#[test]
fn quiet_and_verbose() {
    let ok = repo("scripts/figure7.arm");
    let (code, out, _) = run_out(arm().args(["check", "-q"]).arg(&ok));
    assert_eq!((code, out.as_str()), (0, ""));
    let (code, out, _) = run_out(arm().args(["-v", "check"]).arg(&ok));
    assert_eq!(code, 0);
    assert!(
        out.contains("checked in the built-in world") && out.contains(": ok"),
        "{out}"
    );
    // Errors still show with -q.
    let bad = temp("quiet-bad.arm", b"hmov\n");
    let (code, _, err) = run_out(arm().args(["check", "-q"]).arg(&bad));
    assert_eq!(code, 65);
    assert!(err.contains("error[A003]"));
    assert_eq!(code_of(arm().args(["check", "-q", "-v"]).arg(&ok)), 64);
    // arm test -q: the failures and the counts only.
    let (code, out, _) = run_out(arm().args(["test", "-q"]).arg(repo("scripts")));
    assert_eq!(code, 0);
    assert!(
        out.lines().count() == 1 && out.ends_with(" passed, 0 failed\n"),
        "{out}"
    );
}

#[test]
fn ctrl_c_exits_130_with_the_cancel_message() {
    use std::process::Stdio;
    let p = temp("long-wait.arm", b"home\nwait 30\n");
    // Ctrl-C, and the signals a terminal's close or `kill` send, alike; and
    // SIGINT where the parent ignored it, as a shell does for `cmd &`
    // (firmware/test.sh stops its background `arm board` so).
    for (sig, ignored) in [
        (libc::SIGINT, false),
        (libc::SIGTERM, false),
        (libc::SIGHUP, false),
        (libc::SIGINT, true),
    ] {
        let mut cmd = std::process::Command::new(env!("CARGO_BIN_EXE_arm"));
        if ignored {
            use std::os::unix::process::CommandExt;
            // SAFETY: only `signal`, async-signal-safe, between fork and exec.
            unsafe {
                cmd.pre_exec(|| {
                    libc::signal(libc::SIGINT, libc::SIG_IGN);
                    Ok(())
                });
            }
        }
        let child = cmd
            .arg("run")
            .arg(&p)
            .arg("--realtime")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(700));
        // SAFETY: a signal to the child this test started.
        unsafe {
            libc::kill(child.id() as i32, sig);
        }
        let out = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(
            out.status.code(),
            Some(130),
            "signal {sig} (ignored: {ignored}): {err}"
        );
        assert!(
            err.contains("error[A018]") && err.contains("cancelled"),
            "signal {sig} (ignored: {ignored}): {err}"
        );
    }
    // A --timeout is the run's limit: 70, as before.
    let (code, _, err) = run_out(
        arm()
            .arg("run")
            .arg(&p)
            .args(["--realtime", "--timeout", "0.3"]),
    );
    assert_eq!(code, 70, "{err}");
}

#[test]
fn arm_alone_prints_its_help_and_exits_0() {
    let (code, out, _) = run_out(&mut arm());
    assert_eq!(code, 0);
    assert!(
        out.contains("Usage: arm") && out.contains("arm doc"),
        "{out}"
    );
}

#[test]
fn every_exit_code_is_documented() {
    let readme = std::fs::read_to_string(repo("README.md")).unwrap();
    let help = run_out(arm().arg("--help")).1;
    for code in [
        "0 ok",
        "1 ",
        "64 usage",
        "65 script",
        "70 runtime",
        "74 I/O",
        "130",
        "141",
    ] {
        assert!(readme.contains(code), "README: {code}");
        assert!(help.contains(code), "--help: {code}");
    }
}

#[test]
fn doc_prints_the_pages_the_binary_carries() {
    for (topic, file) in [
        ("language", "docs/language.md"),
        ("repl", "docs/repl.md"),
        ("errors", "docs/errors.md"),
        ("profile", "docs/profile.md"),
        ("worlds", "docs/worlds.md"),
        ("json", "docs/json.md"),
    ] {
        let (code, out, _) = run_out(arm().args(["doc", topic]));
        assert_eq!(code, 0, "{topic}");
        assert_eq!(out, std::fs::read_to_string(repo(file)).unwrap(), "{topic}");
    }
    let (code, out, _) = run_out(arm().arg("doc"));
    assert_eq!(code, 0);
    assert!(out.contains("language") && out.contains("worlds"), "{out}");
    let (code, _, err) = run_out(arm().args(["doc", "wrolds"]));
    assert_eq!(code, 64);
    assert!(err.contains("did you mean `worlds`?"), "{err}");
    // The help points at pages the binary has, not at files it may not have.
    for cmd in [
        &["--help"][..],
        &["check", "--help"],
        &["run", "--help"],
        &["fmt", "--help"],
    ] {
        let help = run_out(arm().args(cmd)).1;
        assert!(!help.contains("docs/"), "{cmd:?}: {help}");
    }
    let (_, check_help, _) = run_out(arm().args(["check", "--help"]));
    assert!(check_help.contains("`arm doc timing`"), "{check_help}");
}

#[test]
fn a_license_a_rust_version_and_how_to_install() {
    let cargo = std::fs::read_to_string(repo("Cargo.toml")).unwrap();
    assert!(cargo.contains("license = \"MIT\""));
    assert!(
        cargo.contains("\nrust-version = \""),
        "rust-version in Cargo.toml"
    );
    let license = std::fs::read_to_string(repo("LICENSE")).expect("a LICENSE file");
    assert!(license.starts_with("MIT License"), "{license}");
    let readme = std::fs::read_to_string(repo("README.md")).unwrap();
    assert!(
        readme.contains("cargo install --path ."),
        "the README says how to install"
    );
}

#[test]
fn on_a_board_the_world_file_is_its_workspace_checked_before_anything_moves() {
    let d = crate::common::scratch("cli", "board-world");
    let b = crate::common::zeroed_board(&d, &["--time-scale", "0"]);
    let p = temp("board-floor.arm", INTO_THE_FLOOR);
    let empty = repo("tests/data/worlds/empty.toml");
    let (code, _, err) = run_out(
        arm()
            .arg("run")
            .arg(&p)
            .args(["--port", &b.port, "--world"])
            .arg(&empty)
            .env("XDG_STATE_HOME", &b.state),
    );
    assert_eq!(code, 65, "{err}");
    assert!(
        err.contains("error[A015]") && err.contains("floor"),
        "{err}"
    );
    // The arm has not moved.
    let (code, out, err) = run_out(
        arm()
            .args(["where", "--port", &b.port])
            .env("XDG_STATE_HOME", &b.state),
    );
    assert_eq!(code, 0, "{err}");
    assert!(out.starts_with("counters 0 0 0 0 0 0\n"), "{out}");
}

/// The README's shipped arms: each `arm run …` line of its block runs to
/// the end (exit 0), on the arm and in the world it names.
#[test]
fn the_readmes_other_arms_run() {
    let readme = std::fs::read_to_string(repo("README.md")).unwrap();
    let block = readme
        .split("```sh\n")
        .find(|b| b.contains("--profile dobot-magician"))
        .and_then(|b| b.split("```").next())
        .expect("the README's block of shipped arms");
    let lines: Vec<&str> = block
        .lines()
        .filter(|l| l.starts_with("arm run "))
        .collect();
    assert_eq!(lines.len(), 3, "{block}");
    for l in lines {
        let args: Vec<&str> = l
            .split('#')
            .next()
            .unwrap()
            .split_whitespace()
            .skip(1)
            .collect();
        let (code, out, err) = run_out(arm().current_dir(repo(".")).args(&args));
        assert_eq!(code, 0, "{l}: {err}");
        assert!(!out.is_empty(), "{l} printed nothing");
    }
}
