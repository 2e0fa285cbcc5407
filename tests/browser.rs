//! The replay page (`arm run --html`) in headless Chromium, driven through
//! ChromeDriver as a user would: it loads without errors and without fetching
//! anything, the arrow keys and a click on the slider move the drawn arm to
//! the frames the run computed, play advances it, and a screenshot is taken.
//!
//! Needs Debian's `chromium` and `chromium-driver`. Without them the test
//! says so and passes, unless `ARMSCRIPT_BROWSER_TESTS=1` (set by `.ci/run`,
//! which installs both): then their absence fails it.
//!
//! The WebDriver calls are a few lines over ureq: the WebDriver crates
//! (fantoccini, thirtyfour) are async and would bring tokio and hyper into
//! the tests for eight requests.

use armscript::compile::Source;
use armscript::kinematics::Arm;
use armscript::plot::Scene;
use armscript::profile::Profile;
use armscript::runtime::{self, RunOptions};
use armscript::world::World;
use base64::Engine as _;
use serde_json::{Value, json};
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const CHROMIUM: &str = "/usr/bin/chromium";
const CHROMEDRIVER: &str = "/usr/bin/chromedriver";
/// The W3C name of an element reference in WebDriver answers.
const ELEMENT: &str = "element-6066-11e4-a52e-4f735466cecf";

/// A ChromeDriver process and one browser session; both end on drop.
struct Browser {
    driver: Child,
    agent: ureq::Agent,
    base: String,
    session: String,
}

impl Browser {
    fn start() -> Browser {
        let port = TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .expect("a free port")
            .port();
        let driver = Command::new(CHROMEDRIVER)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("chromedriver starts");
        let agent: ureq::Agent = ureq::Agent::config_builder()
            .http_status_as_error(false)
            .timeout_global(Some(Duration::from_secs(60)))
            .build()
            .into();
        let base = format!("http://127.0.0.1:{port}");
        let mut b = Browser {
            driver,
            agent,
            base,
            session: String::new(),
        };
        let t0 = Instant::now();
        while b.call("GET", "/status", None).is_err() {
            assert!(
                t0.elapsed() < Duration::from_secs(20),
                "chromedriver never answered"
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        // A new, empty browser profile each browser: two on one profile
        // would be one browser (the tests run in parallel).
        static BROWSERS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = BROWSERS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let profile_dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
            .join(format!("chromium-profile-{}-{n}", std::process::id()));
        let _ = std::fs::remove_dir_all(&profile_dir);
        // The flags the machine's notes give for a closed network.
        let caps = json!({"capabilities": {"alwaysMatch": {
            "goog:chromeOptions": {
                "binary": CHROMIUM,
                "args": ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
                         "--no-first-run", "--disable-background-networking",
                         "--disable-component-update", "--disable-sync",
                         "--window-size=1280,1100", "--hide-scrollbars",
                         format!("--user-data-dir={}", profile_dir.display())],
            },
            "goog:loggingPrefs": {"browser": "ALL"},
        }}});
        let v = b.call("POST", "/session", Some(caps)).expect("a session");
        b.session = v["sessionId"].as_str().expect("session id").to_string();
        b
    }

    /// One WebDriver command; its `value`, or the error it answered.
    fn call(&self, method: &str, path: &str, body: Option<Value>) -> Result<Value, String> {
        let url = format!("{}{path}", self.base);
        let resp = match (method, body) {
            ("GET", _) => self.agent.get(&url).call(),
            ("DELETE", _) => self.agent.delete(&url).call(),
            (_, b) => self.agent.post(&url).send_json(b.unwrap_or(json!({}))),
        };
        let mut resp = resp.map_err(|e| e.to_string())?;
        let ok = resp.status().is_success();
        let v: Value = resp.body_mut().read_json().map_err(|e| e.to_string())?;
        if ok {
            Ok(v["value"].clone())
        } else {
            Err(v["value"].to_string())
        }
    }

    fn session(&self, method: &str, path: &str, body: Option<Value>) -> Value {
        let p = format!("/session/{}{path}", self.session);
        self.call(method, &p, body)
            .unwrap_or_else(|e| panic!("{method} {path}: {e}"))
    }

    fn goto(&self, url: &str) {
        self.session("POST", "/url", Some(json!({ "url": url })));
    }

    fn js(&self, script: &str) -> Value {
        self.session(
            "POST",
            "/execute/sync",
            Some(json!({"script": script, "args": []})),
        )
    }

    /// The whole numbers in the array a script returns.
    fn js_numbers(&self, script: &str) -> Vec<u64> {
        self.js(script)
            .as_array()
            .unwrap_or_else(|| panic!("an array from {script}"))
            .iter()
            .filter_map(Value::as_u64)
            .collect()
    }

    fn element(&self, css: &str) -> String {
        let v = self.session(
            "POST",
            "/element",
            Some(json!({"using": "css selector", "value": css})),
        );
        v[ELEMENT].as_str().expect("an element").to_string()
    }

    fn keys(&self, element: &str, text: &str) {
        self.session(
            "POST",
            &format!("/element/{element}/value"),
            Some(json!({ "text": text })),
        );
    }

    fn click(&self, element: &str) {
        self.session("POST", &format!("/element/{element}/click"), None);
    }

    /// A pointer click `dx` pixels right of an element's centre.
    fn click_at(&self, element: &str, dx: i64) {
        let origin = json!({ ELEMENT: element });
        let actions = json!({"actions": [{
            "type": "pointer", "id": "mouse", "parameters": {"pointerType": "mouse"},
            "actions": [
                {"type": "pointerMove", "duration": 0, "origin": origin, "x": dx, "y": 0},
                {"type": "pointerDown", "button": 0},
                {"type": "pointerUp", "button": 0},
            ],
        }]});
        self.session("POST", "/actions", Some(actions));
    }

    fn screenshot(&self) -> Vec<u8> {
        let v = self.session("GET", "/screenshot", None);
        base64::engine::general_purpose::STANDARD
            .decode(v.as_str().expect("base64 text"))
            .expect("a PNG in base64")
    }

    /// The browser's console: entries at level SEVERE (errors).
    fn console_errors(&self) -> Vec<String> {
        let v = self.session("POST", "/se/log", Some(json!({"type": "browser"})));
        v.as_array()
            .map(|a| {
                a.iter()
                    .filter(|e| e["level"] == "SEVERE")
                    .map(|e| e["message"].to_string())
                    .collect()
            })
            .unwrap_or_default()
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        if !self.session.is_empty() {
            let _ = self.call("DELETE", &format!("/session/{}", self.session), None);
        }
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}

/// Whether the browser is here; if not, whether that fails the test.
fn browser_available() -> bool {
    let here = Path::new(CHROMIUM).exists() && Path::new(CHROMEDRIVER).exists();
    if !here {
        let required = std::env::var("ARMSCRIPT_BROWSER_TESTS").is_ok_and(|v| v == "1");
        assert!(
            !required,
            "ARMSCRIPT_BROWSER_TESTS=1 but {CHROMIUM} or {CHROMEDRIVER} is missing \
             (apt-get install chromium chromium-driver)"
        );
        eprintln!(
            "skipped: no {CHROMIUM} and {CHROMEDRIVER} (apt-get install chromium chromium-driver)"
        );
    }
    here
}

/// The arm polyline's points, as numbers.
fn numbers(points: &Value) -> Vec<f64> {
    points
        .as_str()
        .expect("a points attribute")
        .split([' ', ','])
        .map(|n| n.parse().expect("a number"))
        .collect()
}

/// The pixels the page must draw the side view's arm at, for frame `k`.
fn expected_side(scene: &Scene, k: usize) -> Vec<f64> {
    scene
        .arm_pixels(k)
        .0
        .iter()
        .flat_map(|(x, y)| [*x, *y])
        .collect()
}

fn assert_close(got: &[f64], want: &[f64], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}");
    for (g, w) in got.iter().zip(want) {
        assert!((g - w).abs() <= 0.051, "{what}: {got:?} vs {want:?}");
    }
}

#[test]
fn the_replay_page_plays_the_run_in_chromium() {
    if !browser_available() {
        return;
    }
    // The page, made by the command a user runs.
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("replay");
    std::fs::create_dir_all(&dir).expect("a folder for the page");
    let page = dir.join("can-53.html");
    let status = Command::new(env!("CARGO_BIN_EXE_arm"))
        .args(["run", "scripts/search_and_grasp.arm"])
        .args(["--world", "scripts/worlds/can-53.toml", "--html"])
        .arg(&page)
        .stdout(Stdio::null())
        .status()
        .expect("arm runs");
    assert!(status.success());
    // The same run in-process, for the frames the page must show.
    let text = std::fs::read_to_string("scripts/search_and_grasp.arm").expect("script");
    let src = Source::new("search_and_grasp.arm", text);
    let world =
        World::from_toml(&std::fs::read_to_string("scripts/worlds/can-53.toml").expect("world"))
            .expect("a world");
    let program = runtime::check(&src, &Profile::rm101()).expect("checks");
    let result = runtime::run_sim(&program, Box::new(world.clone()), RunOptions::default());
    let arm = Arm::new(Profile::rm101());
    let scene = Scene::new(&arm, &world, &result);
    let last = scene.len() - 1;
    assert!(last > 50, "a run with some frames: {last}");

    let b = Browser::start();
    b.goto(&format!(
        "file://{}",
        page.canonicalize().expect("path").display()
    ));
    let state = b.js(
        "return {ready: document.body.dataset.ready, errors: window.replayErrors, \
         fetched: performance.getEntriesByType('resource').map(r => r.name), \
         frame: document.body.dataset.frame, max: document.getElementById('frame').max, \
         events: document.querySelectorAll('#events li').length, \
         rows: document.querySelectorAll('#trace tbody tr').length, \
         status: document.getElementById('status').textContent, \
         held: document.getElementById('held').textContent}",
    );
    assert_eq!(
        state["ready"], "1",
        "the page's script ran to the end: {state}"
    );
    assert_eq!(state["errors"], json!([]), "no script errors");
    assert_eq!(
        state["fetched"],
        json!([]),
        "nothing fetched: self-contained"
    );
    assert_eq!(state["frame"], "0");
    assert_eq!(state["max"], last.to_string());
    assert_eq!(state["events"], result.events.len());
    assert!(
        state["rows"].as_u64().unwrap_or(0) > 5,
        "the trace table: {state}"
    );
    assert_eq!(state["status"], "finished");
    assert_eq!(state["held"], "holding: can");

    let side = |b: &Browser| {
        numbers(&b.js("return document.getElementById('arm-side').getAttribute('points')"))
    };
    assert_close(&side(&b), &expected_side(&scene, 0), "frame 0");

    // Keys on the focused slider, as a user would press them.
    let slider = b.element("#frame");
    b.click(&slider);
    b.keys(&slider, "\u{E011}"); // Home
    assert_eq!(b.js("return document.body.dataset.frame"), "0");
    b.keys(&slider, "\u{E014}\u{E014}\u{E014}"); // three times ArrowRight
    assert_eq!(b.js("return document.body.dataset.frame"), "3");
    assert_close(&side(&b), &expected_side(&scene, 3), "frame 3");
    b.keys(&slider, "\u{E010}"); // End
    assert_eq!(b.js("return document.body.dataset.frame"), last.to_string());
    assert_close(&side(&b), &expected_side(&scene, last), "the last frame");
    assert_ne!(
        expected_side(&scene, 3),
        expected_side(&scene, last),
        "the arm moved"
    );
    let current =
        b.js("return document.querySelector('#trace tr.current td:nth-child(1)').textContent");
    assert_eq!(
        current,
        last.to_string(),
        "the table marks the row that made the frame"
    );
    // The script beside the 3-D view marks the frame's line.
    let line = b.js("return document.querySelector('#source li.current').dataset.line");
    assert_eq!(
        line,
        result.trace.last().expect("rows").line.to_string(),
        "the source panel follows the frame"
    );
    b.keys(&slider, "\u{E011}\u{E014}\u{E014}\u{E014}"); // Home, 3 × ArrowRight
    let line = b.js("return document.querySelector('#source li.current').dataset.line");
    assert_eq!(line, result.trace[2].line.to_string(), "frame 3's line");
    b.keys(&slider, "\u{E010}"); // End
    let t = b.js("return document.querySelector('#trace tr.current td:last-child').textContent");
    let want = result.trace.last().expect("rows").t;
    assert_eq!(t, format!("{want:.2}"), "the row's time on the arm's clock");

    // A mouse click left of the slider's middle lands on a frame before the middle.
    b.click_at(&slider, -100);
    let k: usize = b
        .js("return document.body.dataset.frame")
        .as_str()
        .and_then(|s| s.parse().ok())
        .expect("a frame");
    assert!(k > 0 && k < last / 2, "clicked to frame {k} of {last}");
    assert_close(&side(&b), &expected_side(&scene, k), "the clicked frame");

    // Play from the start: the frame advances by itself, and pause holds it.
    b.keys(&slider, "\u{E011}");
    b.click(&b.element("#play"));
    let playing =
        |on: &'static str| move |b: &Browser| b.js("return document.body.dataset.playing") == on;
    wait_for(&b, Duration::from_secs(20), "play", playing("1"));
    std::thread::sleep(Duration::from_millis(1200));
    b.click(&b.element("#play"));
    // On a busy machine the click's handler can run after the click returns.
    wait_for(&b, Duration::from_secs(20), "pause", playing("0"));
    let played: usize = b
        .js("return document.body.dataset.frame")
        .as_str()
        .and_then(|s| s.parse().ok())
        .expect("a frame");
    assert!(played > 0, "play advanced the arm");
    std::thread::sleep(Duration::from_millis(300));
    assert_eq!(
        b.js("return document.body.dataset.frame"),
        played.to_string(),
        "paused"
    );

    // At the arm's own time the first command (the waist's 1500 steps to
    // -60°, 1.5 s) is still running after 0.8 s: between frames 0 and 1.
    b.js("document.getElementById('speed').value = 'arm'; return 0");
    b.keys(&slider, "\u{E011}");
    assert_eq!(b.js("return document.body.dataset.frame"), "0", "Home");
    b.click(&b.element("#play"));
    wait_for(
        &b,
        Duration::from_secs(20),
        "play at the arm's time",
        playing("1"),
    );
    std::thread::sleep(Duration::from_millis(800));
    // Read at once, in one call: a click takes its own time on a busy machine.
    let at = b.js("return [document.body.dataset.frame, \
         document.getElementById('arm-top').getAttribute('points'), \
         document.getElementById('now').textContent]");
    b.click(&b.element("#play"));
    assert_eq!(at[0], "0", "still in the first command");
    // A turn of the waist: the top view shows it (the side view is the arm's plane).
    let between = numbers(&at[1]);
    for k in [0, 1] {
        let want: Vec<f64> = scene
            .arm_pixels(k)
            .1
            .iter()
            .flat_map(|(x, y)| [*x, *y])
            .collect();
        let moved = between.iter().zip(&want).any(|(a, b)| (a - b).abs() > 1.0);
        assert!(
            moved,
            "drawn between frames 0 and 1, not at {k}: {between:?}"
        );
    }
    let now = &at[2];
    assert!(
        now.as_str()
            .is_some_and(|t| t.starts_with("frame 0 / ") && t.contains("t 0.000 s")),
        "{now}"
    );
    b.js("document.getElementById('speed').value = '12'; return 0");

    // Space on the slider plays too.
    b.keys(&slider, "\u{E011} ");
    wait_for(&b, Duration::from_secs(20), "space to play", playing("1"));
    b.keys(&slider, " ");
    wait_for(&b, Duration::from_secs(20), "space to pause", playing("0"));

    // A frame with a sensor event says so.
    let fired = result
        .events
        .iter()
        .find(|e| matches!(e.kind, armscript::motion::record::EventKind::Fired(_)))
        .expect("the grasp met a condition");
    b.js(&format!(
        "document.querySelectorAll('#events li')[{}].click(); return 0",
        result
            .events
            .iter()
            .position(|e| e == fired)
            .expect("listed")
    ));
    let now = b.js("return document.getElementById('now').textContent");
    assert!(now.as_str().is_some_and(|t| t.contains("met")), "{now}");

    b.keys(&slider, "\u{E010}");
    let png = b.screenshot();
    assert!(
        png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 20_000,
        "a screenshot"
    );
    std::fs::write(dir.join("screenshot.png"), &png).expect("screenshot saved");
    if std::env::var("UPDATE_DOCS").is_ok_and(|v| v == "1") {
        std::fs::write("docs/img/replay.png", &png).expect("docs/img/replay.png");
    }
    assert_eq!(
        b.js("return window.replayErrors"),
        json!([]),
        "no script errors"
    );
    assert_eq!(
        b.console_errors(),
        Vec::<String>::new(),
        "no console errors"
    );
}

/// Poll `ok` until it holds, at most `limit` (a generous, finite deadline:
/// the page's timing depends on the machine's load, its answer does not).
fn wait_for(b: &Browser, limit: Duration, what: &str, ok: impl Fn(&Browser) -> bool) {
    let t0 = Instant::now();
    while !ok(b) {
        assert!(t0.elapsed() < limit, "waited {limit:?} for {what}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The live page (`--view`) of a grasp on the emulator, in Chromium, as it
/// runs: the highlighted line follows the run's statements, and the page's
/// last state is the run's final pose and its trace's last row.
#[test]
fn the_live_page_follows_a_grasp_on_the_emulator() {
    if !browser_available() {
        return;
    }
    let d = crate::common::scratch("view", "live");
    // Half real time: the grasp's 10.5 s on the arm take about 5 s.
    let world = "scripts/worlds/paper-a.toml";
    let board = crate::common::zeroed_board(&d, &["--time-scale", "0.5", "--world", world]);
    let b = Browser::start();
    let trace = d.join("live.csv");
    let state = board.state.to_str().expect("utf-8").to_string();
    // Held at a breakpoint after both sweeps (line 53, `turn direction`)
    // until the page is open, as a user who wants to watch the approach
    // would: what the page must see live cannot pass before it is ready,
    // however loaded the machine (a wall-clock race before, which lost at
    // load average 13-20), and the page still opens late in the run.
    let mut run = crate::view::Arm::spawn_with(
        &[
            "run",
            "scripts/search_and_grasp.arm",
            "--port",
            &board.port,
            "--world",
            world,
            "--view",
            "--json",
            "--trace",
            trace.to_str().expect("utf-8"),
            "--break",
            "53",
        ],
        &[("XDG_STATE_HOME", &state)],
        Stdio::piped(),
    );
    let url = run.url();
    // Generous deadlines, each finite: a stuck run or page still fails.
    let long = Duration::from_secs(120);
    let t0 = Instant::now();
    loop {
        let left = long.saturating_sub(t0.elapsed());
        let l = run
            .err
            .recv_timeout(left)
            .expect("the run stops at line 53");
        if l.starts_with("stopped at") {
            assert!(l.ends_with(":53 (breakpoint)"), "{l}");
            break;
        }
    }
    b.goto(&url);
    // Open once its event stream has delivered (the stream begins with the
    // state now, after the history).
    wait_for(&b, long, "the page's event stream", |b| {
        b.js("const v = window.armView; \
              return !!v && v.history !== undefined && v.states > v.history")
            .as_bool()
            == Some(true)
    });
    // Every change of the highlighted line from here on, recorded by the page
    // itself (no sampling to lose a short statement to a busy machine).
    b.js("window.testHighlights = []; \
          const note = () => { \
            const li = document.querySelector('#source li.current'); \
            const n = li ? Number(li.dataset.line) : 0; \
            const h = window.testHighlights; \
            if (n > 0 && h[h.length - 1] !== n) h.push(n); }; \
          note(); \
          new MutationObserver(note).observe(document.getElementById('source'), \
            { subtree: true, attributes: true, attributeFilter: ['class'] }); \
          return null");
    {
        use std::io::Write as _;
        let mut stdin = run.child.stdin.take().expect("piped");
        stdin.write_all(b"continue\n").expect("the debugger reads");
    }
    let (code, out) = run.finish(Duration::from_secs(300));
    assert_eq!(code, 0, "{out}");
    let json: Value = serde_json::from_str(out.trim()).expect("--json");
    // The page hears the end a moment after the run ends.
    wait_for(&b, long, "the page to see the end", |b| {
        b.js("return window.armView.last").get("done") == Some(&Value::Bool(true))
    });
    let last = b.js("return window.armView.last");
    crate::view::assert_state_is_pose(&last, &json);
    // The trace's last row: its x and z (from the shoulder axis) and joints.
    let csv = std::fs::read_to_string(&trace).expect("the trace");
    let header: Vec<&str> = csv.lines().next().expect("a header").split(',').collect();
    let row: Vec<&str> = csv.lines().last().expect("a row").split(',').collect();
    for (i, col) in header.iter().enumerate() {
        let want: f64 = row[i].parse().expect("a number");
        let got = match *col {
            "x" | "z" => last[*col].as_f64(),
            j => last["joints"][j].as_f64(),
        };
        if let Some(got) = got {
            assert!((got - want).abs() < 1e-3, "{col}: {got} vs {want}");
        }
    }
    // The highlighted line followed the run: several of the script's
    // statements in turn, each a line of code, ending at the last state's.
    let highlighted = b.js_numbers("return window.testHighlights");
    let text = std::fs::read_to_string("scripts/search_and_grasp.arm").expect("script");
    let lines: Vec<&str> = text.lines().collect();
    assert!(highlighted.len() >= 3, "the line moved on: {highlighted:?}");
    for l in &highlighted {
        let code = lines[*l as usize - 1].trim();
        assert!(
            !code.is_empty() && !code.starts_with('#'),
            "line {l} is a statement"
        );
    }
    assert_eq!(
        highlighted.last().copied(),
        last["line"].as_u64(),
        "{highlighted:?}"
    );
    // Each highlighted in the order of the states the page was sent.
    let seen = b.js_numbers("return window.armView.lines");
    let mut rest = seen.iter();
    for l in &highlighted {
        assert!(rest.any(|s| s == l), "{highlighted:?} in {seen:?}");
    }
    // Opened late, the page still has the run from its start (`/history`).
    let first = b.js("return window.armView.first");
    assert!(first["t"].as_f64().is_some_and(|t| t < 0.5), "{first}");
    let fetched =
        b.js("return performance.getEntriesByType('resource').map(r => new URL(r.name).pathname)");
    for p in fetched.as_array().expect("a list") {
        assert!(
            ["/history", "/events"].contains(&p.as_str().unwrap_or("")),
            "{p}"
        );
    }
    let png = b.screenshot();
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n"), "a screenshot");
    std::fs::write(dir_of_screenshots().join("live.png"), &png).expect("saved");
    if std::env::var("UPDATE_DOCS").is_ok_and(|v| v == "1") {
        std::fs::write("docs/img/live.png", &png).expect("docs/img/live.png");
    }
    assert_eq!(
        b.console_errors(),
        Vec::<String>::new(),
        "no console errors"
    );
}

/// Where the browser tests keep their screenshots (the docs' copies are
/// made with UPDATE_DOCS=1).
fn dir_of_screenshots() -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("screenshots");
    std::fs::create_dir_all(&d).expect("a folder");
    d
}
