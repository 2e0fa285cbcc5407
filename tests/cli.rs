//! The `arm` command line, run as a process: exit codes (0, 64, 65, 70, 74),
//! the trace CSV, `--json`, `--set`, `--world` and `--profile`, `arm plot`
//! and `arm run --html`.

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
    assert_eq!(code(&mut arm()), 64);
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
    assert!(text.starts_with("<svg") && text.contains("class=\"sweep\""));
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
