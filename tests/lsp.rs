//! `arm lsp` as an editor meets it: a real JSON-RPC conversation over the
//! server's standard input and output, each message framed with
//! `Content-Length`. The session of docs/editors.md ("A recorded session")
//! is the one [`a_recorded_session`] has, message for message: the test
//! fails when the page and the server differ (`UPDATE_DOCS=1` rewrites the
//! page's block; read `git diff docs` before keeping it).

use armscript::compile::instr::{Instr, PoseSeen};
use armscript::compile::{self, Source};
use armscript::kinematics::Arm;
use armscript::lsp::document::{self, LIMIT, LastClean};
use armscript::profile::Profile;
use serde_json::{Value, json};
use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
/// How long a test waits for one message.
const WAIT: Duration = Duration::from_secs(20);

/// A client: the server's process, its input, and its messages.
struct Client {
    child: Child,
    stdin: Option<ChildStdin>,
    rx: mpsc::Receiver<Value>,
    next_id: i64,
    /// Notifications read while waiting for something else.
    pending: Vec<Value>,
    /// What went over the wire, for the recorded session.
    transcript: Vec<String>,
    recording: bool,
}

/// Read one `Content-Length` frame; `None` at the end.
fn read_frame(r: &mut impl BufRead) -> Option<Value> {
    let mut length = None;
    loop {
        let mut line = String::new();
        if r.read_line(&mut line).ok()? == 0 {
            return None;
        }
        let line = line.trim_end();
        if line.is_empty() {
            break;
        }
        if let Some(v) = line.strip_prefix("Content-Length: ") {
            length = v.parse::<usize>().ok();
        }
    }
    let mut body = vec![0; length?];
    r.read_exact(&mut body).ok()?;
    serde_json::from_slice(&body).ok()
}

fn frame(body: &[u8]) -> Vec<u8> {
    let mut v = format!("Content-Length: {}\r\n\r\n", body.len()).into_bytes();
    v.extend_from_slice(body);
    v
}

/// JSON as the recorded session shows it: a value on one line when it
/// fits in 96 columns, else one member a line.
fn show(v: &Value, indent: usize, out: &mut String) {
    let flat = v.to_string();
    let pad = "  ".repeat(indent + 1);
    if indent * 2 + flat.chars().count() <= 96 {
        out.push_str(&flat);
        return;
    }
    match v {
        Value::Object(m) => {
            out.push_str("{\n");
            for (i, (k, x)) in m.iter().enumerate() {
                out.push_str(&format!("{pad}{}: ", Value::String(k.clone())));
                show(x, indent + 1, out);
                out.push_str(if i + 1 < m.len() { ",\n" } else { "\n" });
            }
            out.push_str(&format!("{}}}", "  ".repeat(indent)));
        }
        Value::Array(a) => {
            out.push_str("[\n");
            for (i, x) in a.iter().enumerate() {
                out.push_str(&pad);
                show(x, indent + 1, out);
                out.push_str(if i + 1 < a.len() { ",\n" } else { "\n" });
            }
            out.push_str(&format!("{}]", "  ".repeat(indent)));
        }
        _ => out.push_str(&flat),
    }
}

/// A script's URI, under the repository.
fn uri(rel: &str) -> String {
    format!("file://{ROOT}/{rel}")
}

impl Client {
    fn start() -> Client {
        let mut child = Command::new(env!("CARGO_BIN_EXE_arm"))
            .arg("lsp")
            .current_dir(ROOT)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::null())
            .spawn()
            .expect("arm lsp starts");
        let stdin = child.stdin.take();
        let stdout = child.stdout.take().unwrap();
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            let mut r = BufReader::new(stdout);
            while let Some(v) = read_frame(&mut r) {
                if tx.send(v).is_err() {
                    return;
                }
            }
        });
        Client {
            child,
            stdin,
            rx,
            next_id: 0,
            pending: vec![],
            transcript: vec![],
            recording: false,
        }
    }

    fn record(&mut self, arrow: &str, what: String, body: &Value) {
        if self.recording {
            // The checkout's own path out first: the layout must not depend on it.
            let text = body
                .to_string()
                .replace(&format!("file://{ROOT}"), "file:///home/you/armscript");
            let body: Value = serde_json::from_str(&text).unwrap_or(Value::Null);
            let mut shown = String::new();
            show(&body, 0, &mut shown);
            self.transcript.push(format!("{arrow} {what}\n{shown}"));
        }
    }

    fn write(&mut self, bytes: &[u8]) {
        let stdin = self.stdin.as_mut().expect("the input is open");
        stdin.write_all(bytes).unwrap();
        stdin.flush().unwrap();
    }

    fn send(&mut self, v: &Value) {
        self.write(&frame(v.to_string().as_bytes()));
    }

    fn notify(&mut self, method: &str, params: Value) {
        self.record("→", format!("notification {method}"), &params);
        self.send(&json!({"jsonrpc": "2.0", "method": method, "params": params}));
    }

    /// The next message from the server.
    fn next(&mut self) -> Value {
        self.rx
            .recv_timeout(WAIT)
            .expect("the server answers within the wait")
    }

    /// Send a request and wait for its response (`result`, or `error`).
    fn request(&mut self, method: &str, params: Value) -> Value {
        self.next_id += 1;
        let id = self.next_id;
        self.record("→", format!("request {id} {method}"), &params);
        self.send(&json!({"jsonrpc": "2.0", "id": id, "method": method, "params": params}));
        loop {
            let m = self.next();
            if m.get("id") == Some(&json!(id)) {
                let shown = m
                    .get("result")
                    .or(m.get("error"))
                    .cloned()
                    .unwrap_or_default();
                self.record("←", format!("response {id}"), &shown);
                return m;
            }
            self.pending.push(m);
        }
    }

    fn result(&mut self, method: &str, params: Value) -> Value {
        let r = self.request(method, params);
        assert!(r.get("error").is_none(), "{method}: {r}");
        r["result"].clone()
    }

    /// Wait for the diagnostics of a document.
    fn diagnostics(&mut self, uri: &str) -> Vec<Value> {
        let is_it = |m: &Value| {
            m["method"] == "textDocument/publishDiagnostics" && m["params"]["uri"] == uri
        };
        let m = match self.pending.iter().position(is_it) {
            Some(i) => self.pending.remove(i),
            None => loop {
                let m = self.next();
                if is_it(&m) {
                    break m;
                }
                self.pending.push(m);
            },
        };
        let params = m["params"].clone();
        self.record(
            "←",
            "notification textDocument/publishDiagnostics".into(),
            &params,
        );
        params["diagnostics"]
            .as_array()
            .cloned()
            .unwrap_or_default()
    }

    fn initialize(&mut self) -> Value {
        let r = self.result(
            "initialize",
            json!({"processId": null, "rootUri": null, "capabilities": {}}),
        );
        self.notify("initialized", json!({}));
        r
    }

    fn open(&mut self, uri: &str, text: &str) {
        self.notify(
            "textDocument/didOpen",
            json!({"textDocument": {"uri": uri, "languageId": "armscript", "version": 1, "text": text}}),
        );
    }

    fn at(&mut self, method: &str, uri: &str, line: u32, character: u32) -> Value {
        self.result(
            method,
            json!({"textDocument": {"uri": uri}, "position": {"line": line, "character": character}}),
        )
    }

    /// `shutdown`, `exit`, and the exit code.
    fn finish(mut self) -> i32 {
        assert_eq!(self.result("shutdown", Value::Null), Value::Null);
        self.notify("exit", Value::Null);
        self.wait()
    }

    fn wait(mut self) -> i32 {
        drop(self.stdin.take());
        for _ in 0..200 {
            if let Some(s) = self.child.try_wait().unwrap() {
                return s.code().unwrap_or(-1);
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        let _ = self.child.kill();
        panic!("arm lsp did not exit");
    }
}

impl Drop for Client {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn hover_text(h: &Value) -> String {
    h["contents"]["value"].as_str().unwrap_or("").to_string()
}

fn labels(items: &Value) -> Vec<String> {
    items
        .as_array()
        .unwrap()
        .iter()
        .map(|i| i["label"].as_str().unwrap().to_string())
        .collect()
}

/// The pose text the hover shows at step counters.
fn pose_line(c: &armscript::kinematics::Steps) -> String {
    let arm = Arm::new(Profile::rm101());
    let p = arm.pose(c);
    format!(
        "X {:.2} mm, Z {:.2} mm; waist {:.2}°, shoulder {:.2}°, elbow {:.2}°",
        p.x, p.z, p.bearing, p.joints[1], p.joints[2]
    )
}

/// What the check knows of the pose before and after the motion on a line.
fn poses_on_line(text: &str, line: usize) -> (PoseSeen, PoseSeen) {
    let arm = Arm::new(Profile::rm101());
    let p = compile::compile(&Source::new("x.arm", text), &arm).expect("it checks");
    let pc = (0..p.code.len())
        .find(|&pc| matches!(p.code[pc], Instr::Act(_)) && p.line_of(pc) == line)
        .expect("a motion on the line");
    (p.coverage.poses[pc], p.coverage.poses[pc + 1])
}

/// The script of the recorded session: an error, then fixed.
/// (Two spaces in `hmove`'s line, for the formatter to take out.)
const SESSION: &str =
    "# Find the object's top with the light beam.\nhome\nhmove dx=-10  count=4\nvmove down dz=10\n";
const FIXED: &str = "# Find the object's top with the light beam.\nhome\nhmove dx=-10  count=4\nvmove down dz=10 max=60 until light\n";

#[test]
fn a_recorded_session() {
    let doc = uri("scripts/top.arm");
    let mut c = Client::start();
    c.recording = true;
    let init = c.initialize();
    let caps = &init["capabilities"];
    for k in [
        "hoverProvider",
        "completionProvider",
        "definitionProvider",
        "referencesProvider",
        "documentSymbolProvider",
        "signatureHelpProvider",
    ] {
        assert!(caps.get(k).is_some(), "{k}: {caps}");
    }
    // An error: the vertical move has no travel bound (and is no search).
    c.open(&doc, SESSION);
    let d = c.diagnostics(&doc);
    assert_eq!(d.len(), 1, "{d:?}");
    assert_eq!(d[0]["code"], "A005");
    assert_eq!(
        d[0]["range"],
        json!({"start": {"line": 3, "character": 0}, "end": {"line": 3, "character": 16}})
    );
    let msg = d[0]["message"].as_str().unwrap();
    assert!(msg.contains("needs a travel bound"), "{msg}");
    assert!(msg.contains("\nhelp: "), "{msg}");
    assert!(msg.ends_with("more: `arm explain A005`"), "{msg}");
    // Fixed: no diagnostics.
    c.notify(
        "textDocument/didChange",
        json!({
            "textDocument": {"uri": doc, "version": 2},
            "contentChanges": [{
                "range": {"start": {"line": 3, "character": 16}, "end": {"line": 3, "character": 16}},
                "text": " max=60 until light"
            }]
        }),
    );
    assert!(c.diagnostics(&doc).is_empty());
    // Hover on the horizontal move: where the arm is, before and after.
    let h = c.at("textDocument/hover", &doc, 2, 2);
    let text = hover_text(&h);
    let (PoseSeen::At(before), PoseSeen::At(after)) = poses_on_line(FIXED, 3) else {
        panic!("the check knows the pose on line 3")
    };
    assert_eq!(
        before,
        armscript::kinematics::Steps::ZERO,
        "home is the start"
    );
    assert!(
        text.contains(&format!("before: {}", pose_line(&before))),
        "{text}"
    );
    assert!(
        text.contains(&format!("after: {}", pose_line(&after))),
        "{text}"
    );
    // The guarded move: where it stops depends on the sensor.
    let h = c.at("textDocument/hover", &doc, 3, 2);
    assert!(hover_text(&h).contains("depends on the sensors"), "{h}");
    // Formatting, once the server has `arm fmt`'s formatter: one edit.
    if caps.get("documentFormattingProvider").is_some() {
        let edits = c.result(
            "textDocument/formatting",
            json!({"textDocument": {"uri": doc}, "options": {"tabSize": 2, "insertSpaces": true}}),
        );
        assert_eq!(edits.as_array().map(Vec::len), Some(1), "{edits}");
    }
    // After `until `: the sensors.
    let items = c.at("textDocument/completion", &doc, 3, 30);
    let l = labels(&items);
    for want in ["light", "clear", "touch", "touch_left", "not"] {
        assert!(l.contains(&want.to_string()), "{want}: {l:?}");
    }
    // A new line, `hmove `: an error again, and what the statement lacks.
    c.notify(
        "textDocument/didChange",
        json!({
            "textDocument": {"uri": doc, "version": 3},
            "contentChanges": [{
                "range": {"start": {"line": 4, "character": 0}, "end": {"line": 4, "character": 0}},
                "text": "hmove "
            }]
        }),
    );
    let d = c.diagnostics(&doc);
    assert_eq!(d.len(), 1, "{d:?}");
    assert_eq!(d[0]["range"]["start"]["line"], 4);
    let items = c.at("textDocument/completion", &doc, 4, 6);
    let l = labels(&items);
    assert_eq!(
        l,
        ["dx=", "count=", "max=", "to=", "z=", "until"],
        "{items}"
    );
    assert_eq!(c.finish_recorded(), 0);
}

impl Client {
    /// Finish, and compare the transcript with docs/editors.md.
    fn finish_recorded(mut self) -> i32 {
        assert_eq!(self.result("shutdown", Value::Null), Value::Null);
        self.notify("exit", Value::Null);
        let transcript = self.transcript.join("\n\n");
        check_session_in_docs(&transcript);
        self.wait()
    }
}

const BEGIN: &str = "<!-- session: written by tests/lsp.rs -->\n```text\n";
const END: &str = "```\n<!-- /session -->";

fn check_session_in_docs(transcript: &str) {
    let path = Path::new(ROOT).join("docs/editors.md");
    let page = std::fs::read_to_string(&path).expect("docs/editors.md");
    let (head, rest) = page
        .split_once(BEGIN)
        .expect("docs/editors.md has the session block");
    let (shown, tail) = rest.split_once(END).expect("the session block ends");
    let want = format!("{transcript}\n");
    if shown != want {
        if std::env::var_os("UPDATE_DOCS").is_some() {
            std::fs::write(&path, format!("{head}{BEGIN}{want}{END}{tail}")).unwrap();
            return;
        }
        panic!(
            "docs/editors.md's recorded session is not what the server says now: UPDATE_DOCS=1 cargo test lsp, then read `git diff docs`"
        );
    }
}

#[test]
fn hover_on_statements_sensors_variables_and_functions() {
    let doc = uri("scripts/search_and_grasp_rhai.arm");
    let text =
        std::fs::read_to_string(Path::new(ROOT).join("scripts/search_and_grasp_rhai.arm")).unwrap();
    let find = |needle: &str| -> (u32, u32) {
        let at = text.find(needle).unwrap_or_else(|| panic!("{needle}"));
        let line = text[..at].matches('\n').count() as u32;
        let col = (at - text[..at].rfind('\n').map_or(0, |i| i + 1)) as u32;
        (line, col)
    };
    let mut c = Client::start();
    c.initialize();
    c.open(&doc, &text);
    assert!(c.diagnostics(&doc).is_empty(), "the script checks");
    // A statement: its usage, parameters, units and ranges.
    let (l, ch) = find("sweep from=-60");
    let h = hover_text(&c.at("textDocument/hover", &doc, l, ch + 1));
    assert!(
        h.contains("sweep [from=<deg>] [to=<deg>] step=<deg> [-> name]"),
        "{h}"
    );
    assert!(h.contains("`step=` (required)"), "{h}");
    assert!(h.contains("(degrees, 0.04…90)"), "{h}");
    // A parameter.
    let h = hover_text(&c.at("textDocument/hover", &doc, l, ch + 7));
    assert!(h.contains("`from=`"), "{h}");
    assert!(h.contains("first waist angle"), "{h}");
    // A sensor.
    let (l, ch) = find("until light -> pass");
    let h = hover_text(&c.at("textDocument/hover", &doc, l, ch + 7));
    assert!(h.contains("`light` — sensor"), "{h}");
    assert!(
        h.contains("the upper light beam between the fingers is blocked"),
        "{h}"
    );
    // A variable: its declaration.
    let (l, ch) = find("to=start");
    let h = hover_text(&c.at("textDocument/hover", &doc, l, ch + 4));
    assert!(h.contains("`start` — variable"), "{h}");
    assert!(h.contains("let start = distance - margin - reach"), "{h}");
    // A param.
    let (l, ch) = find("temperature air");
    let h = hover_text(&c.at("textDocument/hover", &doc, l, ch + 13));
    assert!(h.contains("script parameter, with a default"), "{h}");
    // A result: its fields.
    let (l, ch) = find("wide.profile");
    let h = hover_text(&c.at("textDocument/hover", &doc, l, ch + 1));
    assert!(h.contains("the result of `sweep`"), "{h}");
    assert!(h.contains("`centre`"), "{h}");
    // A Rhai function of the `use`d file, with its doc comment.
    let (l, ch) = find("find_edges(wide");
    let h = hover_text(&c.at("textDocument/hover", &doc, l, ch + 2));
    assert!(h.contains("fn find_edges(profile, jump_mm)"), "{h}");
    assert!(h.contains("The object nearest the sensor"), "{h}");
    assert!(h.contains("`lib/edges.rhai`"), "{h}");
    // A built-in function.
    let (l, ch) = find("round(width)");
    let h = hover_text(&c.at("textDocument/hover", &doc, l, ch + 1));
    assert!(h.contains("nearest whole number"), "{h}");
    // A motion after the sweeps: the check cannot say where the arm is.
    let (l, ch) = find("hmove dx=-10");
    let h = hover_text(&c.at("textDocument/hover", &doc, l, ch + 1));
    assert!(h.contains("The arm here"), "{h}");
    assert!(h.contains("depends on the sensors"), "{h}");
    // `home` at the start: the check knows it.
    let (l, _) = find("\nhome\n");
    let h = hover_text(&c.at("textDocument/hover", &doc, l + 1, 1));
    assert!(
        h.contains(&format!(
            "after: {}",
            pose_line(&armscript::kinematics::Steps::ZERO)
        )),
        "{h}"
    );
    assert_eq!(c.finish(), 0);
}

#[test]
fn definition_references_and_symbols() {
    let doc = uri("scripts/search_and_grasp_rhai.arm");
    let text =
        std::fs::read_to_string(Path::new(ROOT).join("scripts/search_and_grasp_rhai.arm")).unwrap();
    let pos = |at: usize| -> (u32, u32) {
        let line = text[..at].matches('\n').count() as u32;
        let col = (at - text[..at].rfind('\n').map_or(0, |i| i + 1)) as u32;
        (line, col)
    };
    let mut c = Client::start();
    c.initialize();
    c.open(&doc, &text);
    c.diagnostics(&doc);
    // `reach`: declared once, read once (and named in a string, which is
    // no use of it).
    let decl = text.find("let reach").unwrap() + 4;
    let uses = [text.find("margin - reach").unwrap() + 9];
    let (l, ch) = pos(uses[0]);
    let d = c.at("textDocument/definition", &doc, l, ch + 1);
    let (dl, dch) = pos(decl);
    assert_eq!(d.as_array().unwrap().len(), 1, "{d}");
    assert_eq!(d[0]["uri"], doc.as_str());
    assert_eq!(
        d[0]["range"],
        json!({"start": {"line": dl, "character": dch}, "end": {"line": dl, "character": dch + 5}})
    );
    let refs = c.result(
        "textDocument/references",
        json!({"textDocument": {"uri": doc}, "position": {"line": l, "character": ch},
               "context": {"includeDeclaration": true}}),
    );
    let lines: Vec<u64> = refs
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["range"]["start"]["line"].as_u64().unwrap())
        .collect();
    assert_eq!(lines.len(), uses.len() + 1, "{refs}");
    assert_eq!(lines[0], dl as u64);
    // `depth`: declared, then set in a branch: both are where it gets a value.
    let at = text.find("depth = width / 2").unwrap();
    let (l, ch) = pos(at);
    let d = c.at("textDocument/definition", &doc, l, ch);
    assert_eq!(d.as_array().unwrap().len(), 2, "{d}");
    // A function of the `use`d file: its definition there.
    let (l, ch) = pos(text.find("find_edges(wide").unwrap());
    let d = c.at("textDocument/definition", &doc, l, ch);
    assert_eq!(d[0]["uri"], uri("scripts/lib/edges.rhai").as_str(), "{d}");
    let lib = std::fs::read_to_string(Path::new(ROOT).join("scripts/lib/edges.rhai")).unwrap();
    let def_line = lib[..lib.find("fn find_edges").unwrap()]
        .matches('\n')
        .count();
    assert_eq!(d[0]["range"]["start"]["line"], def_line, "{d}");
    assert_eq!(d[0]["range"]["start"]["character"], 3, "{d}");
    let refs = c.result(
        "textDocument/references",
        json!({"textDocument": {"uri": doc}, "position": {"line": l, "character": ch},
               "context": {"includeDeclaration": false}}),
    );
    assert_eq!(refs.as_array().unwrap().len(), 2, "two calls: {refs}");
    // The outline: params, variables, the `use`.
    let syms = c.result(
        "textDocument/documentSymbol",
        json!({"textDocument": {"uri": doc}}),
    );
    let names: Vec<&str> = syms
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    assert_eq!(names[0], "use \"lib/edges.rhai\"", "{names:?}");
    for want in ["platform", "air", "open", "wide", "local", "top", "pass"] {
        assert!(names.contains(&want), "{want}: {names:?}");
    }
    let platform = syms
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == "platform")
        .unwrap();
    assert_eq!(platform["detail"], "param");
    assert_eq!(c.finish(), 0);
}

#[test]
fn completion_signature_help_and_a_script_being_typed() {
    let doc = uri("scripts/typing.arm");
    let mut c = Client::start();
    c.initialize();
    // The last line does not parse yet: names before it are still offered.
    let text = "param h = 40\nlet reach = 12\nsweep step=5 -> s\nvmove up dz=2 max=h + \n";
    c.open(&doc, text);
    assert_eq!(c.diagnostics(&doc).len(), 1);
    let l = labels(&c.at("textDocument/completion", &doc, 3, 22));
    for want in ["h", "reach", "s", "pose", "round", "light"] {
        assert!(l.contains(&want.to_string()), "{want}: {l:?}");
    }
    // At a statement's start: statements and keywords.
    let l = labels(&c.at("textDocument/completion", &doc, 4, 0));
    for want in ["hmove", "vmove", "sweep", "let", "repeat", "reach"] {
        assert!(l.contains(&want.to_string()), "{want}: {l:?}");
    }
    // `vmove `: its words first.
    c.notify(
        "textDocument/didChange",
        json!({"textDocument": {"uri": doc, "version": 2},
               "contentChanges": [{"text": "sweep step=5 -> s\nvmove \nprint s.\n"}]}),
    );
    let l = labels(&c.at("textDocument/completion", &doc, 1, 6));
    for want in ["up", "down", "dz=", "x=", "until"] {
        assert!(l.contains(&want.to_string()), "{want}: {l:?}");
    }
    // A result's fields.
    let l = labels(&c.at("textDocument/completion", &doc, 2, 8));
    for want in ["centre", "profile", "width"] {
        assert!(l.contains(&want.to_string()), "{want}: {l:?}");
    }
    // Signature help: the usage line and the parameter at the cursor.
    let s = c.at("textDocument/signatureHelp", &doc, 1, 6);
    let sig = &s["signatures"][0];
    assert!(
        sig["label"]
            .as_str()
            .unwrap()
            .starts_with("vmove up|down dz=<mm>"),
        "{s}"
    );
    let active = sig["activeParameter"].as_u64().unwrap() as usize;
    let range = &sig["parameters"][active]["label"];
    let label = sig["label"].as_str().unwrap();
    let part = &label[range[0].as_u64().unwrap() as usize..range[1].as_u64().unwrap() as usize];
    assert_eq!(part, "dz=<mm>", "the required parameter not given yet");
    assert_eq!(c.finish(), 0);
}

#[test]
fn ranges_on_lines_with_non_ascii_text() {
    let doc = uri("scripts/unicode.arm");
    let mut c = Client::start();
    c.initialize();
    // `é` is one UTF-16 unit and two bytes; `𝑥` two units and four bytes.
    let text = "print \"é𝑥\"; turn bye=3\n";
    c.open(&doc, text);
    let d = c.diagnostics(&doc);
    assert_eq!(d[0]["code"], "A004", "{d:?}");
    // `bye` starts after `print "é𝑥"; turn ` = 18 units (20 bytes).
    assert_eq!(
        d[0]["range"],
        json!({"start": {"line": 0, "character": 18}, "end": {"line": 0, "character": 21}})
    );
    // The same error as `arm check`: code, message, line and column (in
    // characters there: 17 before `bye`).
    let dir = Path::new(ROOT).join("target/lsp-test");
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("unicode.arm");
    std::fs::write(&file, text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_arm"))
        .arg("check")
        .arg(&file)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    let first = err.lines().next().unwrap();
    let msg = d[0]["message"].as_str().unwrap().lines().next().unwrap();
    assert_eq!(
        first,
        format!("{}:1:18: error[A004]: {msg}", file.display()),
        "{err}"
    );
    // Positions past the end of a line and of the text are clamped.
    let h = c.at("textDocument/hover", &doc, 0, 400);
    assert!(h.is_null() || h.is_object(), "{h}");
    let h = c.at("textDocument/hover", &doc, 90, 0);
    assert!(h.is_null(), "{h}");
    assert_eq!(c.finish(), 0);
}

#[test]
fn bad_input_is_answered_not_fatal() {
    let mut c = Client::start();
    // Before `initialize`: refused.
    let r = c.request("textDocument/hover", json!({}));
    assert_eq!(r["error"]["code"], -32002, "{r}");
    c.initialize();
    // Not JSON, not UTF-8, not a message: parse errors with id null.
    c.write(&frame(b"{oops"));
    let m = c.next();
    assert_eq!(m["error"]["code"], -32700, "{m}");
    assert_eq!(m["id"], Value::Null);
    c.write(&frame(&[0xc3, 0x28, 0xff]));
    assert_eq!(c.next()["error"]["code"], -32700);
    c.write(&frame(b"[1, 2, 3]"));
    assert_eq!(c.next()["error"]["code"], -32600);
    // An unknown method, bad parameters.
    let r = c.request("textDocument/teleport", json!({}));
    assert_eq!(r["error"]["code"], -32601, "{r}");
    let r = c.request("textDocument/hover", json!({"textDocument": 5}));
    assert_eq!(r["error"]["code"], -32602, "{r}");
    // A document that is not open: nothing to say.
    let r = c.at("textDocument/hover", &uri("nowhere.arm"), 0, 0);
    assert!(r.is_null(), "{r}");
    // A change to a document that was never opened, a bad notification.
    c.notify(
        "textDocument/didChange",
        json!({"textDocument": {"uri": uri("nowhere.arm"), "version": 2}, "contentChanges": [{"text": "x"}]}),
    );
    c.notify("textDocument/didOpen", json!({"textDocument": 1}));
    // Still serving.
    let doc = uri("scripts/ok.arm");
    c.open(&doc, "home\n");
    assert!(c.diagnostics(&doc).is_empty());
    // A range past the end of the text in an edit is clamped.
    c.notify(
        "textDocument/didChange",
        json!({"textDocument": {"uri": doc, "version": 2},
               "contentChanges": [{"range": {"start": {"line": 40, "character": 3}, "end": {"line": 99, "character": 0}}, "text": "turn 5\n"}]}),
    );
    assert!(c.diagnostics(&doc).is_empty());
    // Formatting is not advertised yet, and says so.
    let r = c.request(
        "textDocument/formatting",
        json!({"textDocument": {"uri": doc}, "options": {"tabSize": 2, "insertSpaces": true}}),
    );
    assert!(r.get("error").is_some() || r["result"].is_array(), "{r}");
    assert_eq!(c.finish(), 0);
}

#[test]
fn exit_without_shutdown_is_code_1() {
    let mut c = Client::start();
    c.initialize();
    c.notify("exit", Value::Null);
    assert_eq!(c.wait(), 1);
    // The end of the input after `shutdown` is a clean end.
    let mut c = Client::start();
    c.initialize();
    assert_eq!(c.result("shutdown", Value::Null), Value::Null);
    let r = c.request("textDocument/hover", json!({}));
    assert_eq!(r["error"]["code"], -32600, "after shutdown: {r}");
    assert_eq!(c.wait(), 0);
}

#[test]
fn errors_in_a_used_file_are_shown_on_it_and_at_the_use() {
    let dir = Path::new(ROOT).join("target/lsp-test/use");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("bad.rhai"), "fn f(a) {\n  a +\n}\n").unwrap();
    let script = format!("file://{}/main.arm", dir.display());
    let lib = format!("file://{}/bad.rhai", dir.display());
    let mut c = Client::start();
    c.initialize();
    c.open(&script, "home\nuse \"bad.rhai\"\nprint f(1)\n");
    let on_script = c.diagnostics(&script);
    assert_eq!(on_script.len(), 1, "{on_script:?}");
    assert_eq!(on_script[0]["code"], "A017");
    assert_eq!(on_script[0]["range"]["start"]["line"], 1, "at the `use`");
    assert!(
        on_script[0]["message"]
            .as_str()
            .unwrap()
            .starts_with("in bad.rhai:3:1: Rhai syntax error"),
        "{on_script:?}"
    );
    assert_eq!(
        on_script[0]["relatedInformation"][0]["location"]["uri"],
        lib.as_str()
    );
    let on_lib = c.diagnostics(&lib);
    assert_eq!(on_lib.len(), 1, "{on_lib:?}");
    // Fixed: both are cleared.
    c.notify(
        "textDocument/didChange",
        json!({"textDocument": {"uri": script, "version": 2}, "contentChanges": [{"text": "home\n"}]}),
    );
    assert!(c.diagnostics(&script).is_empty());
    assert!(c.diagnostics(&lib).is_empty());
    assert_eq!(c.finish(), 0);
}

/// Open a file of `tests/data/errors/` and compare the server's list with
/// `arm check`'s header lines (`file:line:col: error[code]: message`);
/// the client, the document and the diagnostics, for more.
fn as_arm_check_lists_them(rel: &str) -> (Client, String, Vec<Value>) {
    let file = Path::new(ROOT).join(rel);
    let text = std::fs::read_to_string(&file).unwrap();
    let doc = format!("file://{}", file.display());
    let mut c = Client::start();
    c.initialize();
    c.open(&doc, &text);
    let d = c.diagnostics(&doc);
    let out = Command::new(env!("CARGO_BIN_EXE_arm"))
        .arg("check")
        .arg(&file)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    let prefix = format!("{}:", file.display());
    let heads: Vec<&str> = err.lines().filter(|l| l.starts_with(&prefix)).collect();
    let ours: Vec<String> = d
        .iter()
        .map(|x| {
            format!(
                "{prefix}{}:{}: error[{}]: {}",
                x["range"]["start"]["line"].as_u64().unwrap() + 1,
                x["range"]["start"]["character"].as_u64().unwrap() + 1,
                x["code"].as_str().unwrap(),
                x["message"].as_str().unwrap().lines().next().unwrap()
            )
        })
        .collect();
    assert_eq!(ours, heads, "{err}");
    (c, doc, d)
}

#[test]
fn every_error_at_once_as_arm_check_lists_them() {
    let (c, _, d) = as_arm_check_lists_them("tests/data/errors/several_compile.arm");
    assert!(d.len() > 1, "several errors: {d:?}");
    assert_eq!(c.finish(), 0);
}

/// A script of 1,000 lines whose loop near the top makes 2 million moves.
fn heavy_script() -> String {
    let mut text = "home\nrepeat 1000000 {\n  move x=200 z=50\n  move x=210 z=50\n}\n".to_string();
    for i in 0..995 {
        text.push_str(&format!("turn {}\n", i % 20));
    }
    text
}

#[test]
fn a_heavy_loop_is_checked_on_a_budget_and_hover_answers_meanwhile() {
    let doc = uri("heavy.arm");
    let text = heavy_script();
    assert_eq!(text.lines().count(), 1000);
    let mut c = Client::start();
    c.initialize();
    let t0 = std::time::Instant::now();
    c.open(&doc, &text);
    let d = c.diagnostics(&doc);
    let took = t0.elapsed();
    // The bound the editor needs (the check alone takes 0.8 s with
    // `arm check`'s budget on the debug build).
    assert!(
        took < Duration::from_millis(500),
        "diagnostics after {took:?}"
    );
    assert_eq!(d.len(), 1, "{d:?}");
    assert_eq!(d[0]["severity"], 4, "a hint: {}", d[0]);
    let m = d[0]["message"].as_str().unwrap();
    assert!(
        m.contains("stopped here") && m.contains("`arm check` follows"),
        "{m}"
    );
    assert!(
        d[0]["range"]["start"]["line"].as_u64().unwrap() <= 4,
        "{}",
        d[0]
    );
    // An edit: hover answers from the last check while the new one runs.
    c.notify(
        "textDocument/didChange",
        json!({"textDocument": {"uri": doc, "version": 2}, "contentChanges": [{
            "range": {"start": {"line": 1000, "character": 0}, "end": {"line": 1000, "character": 0}},
            "text": "turn 1\n"}]}),
    );
    let h = hover_text(&c.at("textDocument/hover", &doc, 2, 3));
    assert!(h.contains("pass by pass"), "{h}");
    assert!(
        !c.pending.iter().any(|m| m["params"]["version"] == 2),
        "the hover waited for the new check"
    );
    c.diagnostics(&doc);
    assert_eq!(c.finish(), 0);
}

#[test]
fn a_use_of_what_is_not_a_regular_file_is_an_error_not_a_hang() {
    let dir = crate::common::scratch("lsp", "not_a_file");
    let fifo = dir.join("pipe.rhai");
    assert!(
        Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap()
            .success(),
        "mkfifo"
    );
    std::os::unix::fs::symlink("/dev/zero", dir.join("zero.rhai")).unwrap();
    std::os::unix::fs::symlink("/proc/self/fd/0", dir.join("stdin.rhai")).unwrap();
    let mut c = Client::start();
    c.initialize();
    for name in ["pipe", "zero", "stdin"] {
        let file = dir.join(format!("{name}.arm"));
        let text = format!("use \"{name}.rhai\"\nhome\n");
        std::fs::write(&file, &text).unwrap();
        let doc = format!("file://{}", file.display());
        c.open(&doc, &text);
        let d = c.diagnostics(&doc);
        assert_eq!(d.len(), 1, "{name}: {d:?}");
        assert_eq!(d[0]["code"], "A020", "{name}: {}", d[0]);
        // And the server goes on: hover, completion in the `use`.
        let h = hover_text(&c.at("textDocument/hover", &doc, 1, 1));
        assert!(h.contains("**home**"), "{h}");
        let items = c.at("textDocument/completion", &doc, 0, 5);
        let l = labels(&items);
        assert!(l.contains(&"pipe.rhai".to_string()), "{l:?}");
        // The same as `arm check` says (whose own standard input is another).
        if name == "stdin" {
            continue;
        }
        let out = Command::new(env!("CARGO_BIN_EXE_arm"))
            .arg("check")
            .arg(&file)
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let first = d[0]["message"].as_str().unwrap().lines().next().unwrap();
        assert!(
            String::from_utf8_lossy(&out.stderr).contains(first),
            "{name}: {first}"
        );
    }
    assert_eq!(c.finish(), 0);
}

#[test]
fn points_procedures_and_loop_variables_everywhere() {
    let doc = uri("points.arm");
    let text = "home\npoint a waist=10 shoulder=45 elbow=45\ndef lift(dz) {\n  turn dz\n}\nfor i = 1 to 2 {\n  goto a\n  here b\n  lift(i)\n}\nprint a.x, b.z\ngoto \n";
    let mut c = Client::start();
    c.initialize();
    c.open(&doc, text);
    // The last line is being typed: an error there, the rest is known.
    let d = c.diagnostics(&doc);
    assert_eq!(d.len(), 1, "{d:?}");
    assert_eq!(d[0]["range"]["start"]["line"], 11);
    // Hover on `goto` inside the loop: its usage and the pose there.
    let h = hover_text(&c.at("textDocument/hover", &doc, 6, 3));
    assert!(h.contains("goto NAME") && h.contains("The arm here"), "{h}");
    // `a` in `print a.x` is the point.
    let h = hover_text(&c.at("textDocument/hover", &doc, 10, 6));
    assert!(h.contains("a point, taught by its joint angles"), "{h}");
    // Its definition: `point a`; its references: there, `goto a`, `a.x`.
    let d = c.at("textDocument/definition", &doc, 10, 6);
    assert_eq!(
        d[0]["range"]["start"],
        json!({"line": 1, "character": 6}),
        "{d}"
    );
    let refs = c.result(
        "textDocument/references",
        json!({"textDocument": {"uri": doc}, "position": {"line": 6, "character": 7},
               "context": {"includeDeclaration": true}}),
    );
    let lines: Vec<u64> = refs
        .as_array()
        .unwrap()
        .iter()
        .map(|r| r["range"]["start"]["line"].as_u64().unwrap())
        .collect();
    assert_eq!(lines, [1, 6, 10], "{refs}");
    // A procedure's parameter, and its calls.
    let h = hover_text(&c.at("textDocument/hover", &doc, 3, 8));
    assert!(h.contains("a parameter of the procedure `lift`"), "{h}");
    let refs = c.result(
        "textDocument/references",
        json!({"textDocument": {"uri": doc}, "position": {"line": 8, "character": 3},
               "context": {"includeDeclaration": true}}),
    );
    assert_eq!(refs.as_array().unwrap().len(), 2, "{refs}");
    // The loop's variable.
    let h = hover_text(&c.at("textDocument/hover", &doc, 8, 7));
    assert!(h.contains("the variable of a `for` loop"), "{h}");
    // The outline: the point, the procedure (with its parameter), the loop
    // variable, the point taught with `here`.
    let syms = c.result(
        "textDocument/documentSymbol",
        json!({"textDocument": {"uri": doc}}),
    );
    let names: Vec<(String, String)> = syms
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            (
                s["name"].as_str().unwrap().to_string(),
                s["detail"].as_str().unwrap_or("").to_string(),
            )
        })
        .collect();
    assert_eq!(
        names,
        [
            ("a".into(), "point".into()),
            ("lift".into(), "def lift(dz)".into()),
            ("i".into(), "for".into()),
            ("b".into(), "point, here".into()),
        ],
        "{syms}"
    );
    assert_eq!(syms[1]["children"][0]["name"], "dz");
    // After `goto `: the points.
    let items = c.at("textDocument/completion", &doc, 11, 5);
    assert_eq!(labels(&items), ["a", "b"]);
    // And in an expression: the points, and a point's fields.
    let items = c.at("textDocument/completion", &doc, 10, 6);
    let point = items
        .as_array()
        .unwrap()
        .iter()
        .find(|i| i["label"] == "a")
        .cloned();
    assert_eq!(
        point.map(|p| p["detail"].clone()),
        Some(json!("point")),
        "{items}"
    );
    let items = c.at("textDocument/completion", &doc, 10, 8);
    assert!(labels(&items).contains(&"tip_x".to_string()));
    // Inside the procedure's body: the statement and the pose at each call.
    let h = hover_text(&c.at("textDocument/hover", &doc, 3, 3));
    assert!(h.contains("**turn**") && h.contains("The arm here"), "{h}");
    assert!(
        h.contains("waist 1.00°") && h.contains("waist 2.00°"),
        "{h}"
    );
    assert_eq!(c.finish(), 0);
}

#[test]
fn completion_in_a_use_string_offers_the_rhai_files() {
    let dir = crate::common::scratch("lsp", "use_string");
    std::fs::create_dir_all(dir.join("lib")).unwrap();
    std::fs::write(dir.join("lib/edges.rhai"), "fn f(x) { x }\n").unwrap();
    std::fs::write(dir.join("near.rhai"), "fn g(x) { x }\n").unwrap();
    let file = dir.join("s.arm");
    let text = "use \"li\"\nhome\n";
    std::fs::write(&file, text).unwrap();
    let doc = format!("file://{}", file.display());
    let mut c = Client::start();
    c.initialize();
    c.open(&doc, text);
    c.diagnostics(&doc);
    // Just after the quote (the trigger character) and in the path.
    for character in [5, 7] {
        let items = c.at("textDocument/completion", &doc, 0, character);
        assert_eq!(labels(&items), ["lib/edges.rhai", "near.rhai"], "{items}");
        // The edit replaces what is typed and the closing quote.
        let e = &items[0]["textEdit"];
        assert_eq!(e["newText"], "lib/edges.rhai\"");
        assert_eq!(e["range"]["start"]["character"], 5);
        assert_eq!(e["range"]["end"]["character"], 8);
    }
    assert_eq!(c.finish(), 0);
}

#[test]
fn errors_of_three_phases_as_arm_check_lists_them() {
    let (mut c, doc, d) = as_arm_check_lists_them("tests/data/errors/three_phases.arm");
    let codes: Vec<&str> = d.iter().map(|x| x["code"].as_str().unwrap()).collect();
    // The check's, the compiler's two, the parser's: in the order of their lines.
    assert_eq!(codes, ["A012", "A003", "A006", "A001"], "{d:?}");
    // The pose before the first error is known.
    let h = hover_text(&c.at("textDocument/hover", &doc, 3, 1));
    assert!(h.contains("- after: X 291.42 mm"), "{h}");
    assert_eq!(c.finish(), 0);
}

/// Every `.arm` file of `scripts/` and `tests/data/ok/`, in order.
fn scripts_and_ok_data() -> Vec<std::path::PathBuf> {
    let mut files: Vec<_> = ["scripts", "tests/data/ok"]
        .iter()
        .flat_map(|d| std::fs::read_dir(d).expect("a folder"))
        .map(|e| e.expect("an entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "arm"))
        .collect();
    files.sort();
    files
}

/// The language server reads an edited script from the nearest unchanged
/// point (`syntax::reparse`, issue 26): on every one-line edit of the
/// shipped scripts and the test data — a line deleted, doubled, a word
/// added to it, a statement inserted before it — its AST, where it gives
/// one, is the whole parse's, spans included.
#[test]
fn a_script_read_again_from_the_unchanged_point_is_the_whole_parse() {
    use armscript::syntax::{parse, reparse};
    let files = scripts_and_ok_data();
    let (mut answered, mut edits) = (0, 0);
    for f in files {
        let old = std::fs::read_to_string(&f).expect("the script");
        let Ok(old_ast) = parse(&old) else { continue };
        let lines: Vec<&str> = old.split_inclusive('\n').collect();
        for i in 0..lines.len() {
            let with = |k: usize, line: &str| {
                let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                l[k] = line.to_string();
                l.concat()
            };
            let line = lines[i];
            let news = [
                with(i, ""),
                with(i, &format!("{line}{line}")),
                with(i, &line.replacen('\n', " x\n", 1)),
                with(i, &format!("turn 1\n{line}")),
            ];
            for new in news {
                edits += 1;
                let Some(got) = reparse(&old, &old_ast, &new) else {
                    continue;
                };
                answered += 1;
                let whole = parse(&new).unwrap_or_else(|e| {
                    panic!(
                        "{}: the reparse read an edit that does not parse: {e:?}\n{new}",
                        f.display()
                    )
                });
                assert_eq!(got, whole, "{}, line {}:\n{new}", f.display(), i + 1);
            }
        }
    }
    // Most edits are read from the unchanged point.
    assert!(answered * 2 > edits, "{answered} of {edits}");
}

/// The language server's check goes on from the nearest unchanged point of
/// the last one (`compile::Kept`, issue 26): on every one-line edit of the
/// shipped scripts and the test data — a line deleted, doubled, a word
/// added to it, a statement inserted before it, one the check refuses
/// inserted before it, a comment inserted before it, its first digit
/// changed — and on the edit undone from there, its verdict (errors, poses
/// and passes at every motion, where it stopped) is the whole check's.
/// The language server's check of `text` after an edit: the document's
/// check, from what `kept` holds of the last one.
fn check_edit(
    text: &str,
    name: &str,
    path: Option<&Path>,
    arm: &Arm,
    kept: &mut compile::Kept,
) -> document::Checked {
    document::check_kept(
        text,
        name,
        path,
        arm,
        LIMIT,
        &mut LastClean::default(),
        kept,
    )
}

/// What a check says: its errors, its motions and where it stopped.
fn verdict(c: &document::Checked) -> String {
    format!("{:?}\n{:?}\n{:?}", c.errors, c.motions, c.stopped)
}

/// A kept program with its coverage (the check's record, which the tests
/// compare through [`verdict`]) left out.
fn plain(k: &compile::Kept) -> Option<compile::instr::Program> {
    k.program().map(|p| compile::instr::Program {
        coverage: Default::default(),
        ..p.clone()
    })
}

/// Where the edited check's state meets the last one's past the edit it
/// takes that check's results from there (the slots nothing after reads
/// set to its own values): so after an edit of a `let`, a motion appended
/// that reads the variable is checked again from that point too.
#[test]
fn a_check_from_the_unchanged_point_is_the_whole_check() {
    let arm = Arm::new(Profile::rm101());
    let files = scripts_and_ok_data();
    let (mut resumed, mut met, mut edits) = (0, 0, 0);
    for f in files {
        let old = std::fs::read_to_string(&f).expect("the script");
        let name = f.display().to_string();
        let check =
            |text: &str, kept: &mut compile::Kept| check_edit(text, &name, Some(&f), &arm, kept);
        let mut first = compile::Kept::default();
        let whole_old = check(&old, &mut first);
        let lines: Vec<&str> = old.split_inclusive('\n').collect();
        for i in 0..lines.len() {
            let with = |k: usize, line: &str| {
                let mut l: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
                l[k] = line.to_string();
                l.concat()
            };
            let line = lines[i];
            let mut news = vec![
                with(i, ""),
                with(i, &format!("{line}{line}")),
                with(i, &line.replacen('\n', " x\n", 1)),
                with(i, &format!("turn 1\n{line}")),
                with(i, &format!("hmove dx=5\n{line}")),
                with(i, &format!("# a note\n{line}")),
            ];
            if let Some(at) = line.find(|c: char| c.is_ascii_digit()) {
                let d = line.as_bytes()[at] - b'0';
                let changed = format!("{}{}{}", &line[..at], (d + 3) % 10, &line[at + 1..]);
                news.push(with(i, &changed));
            }
            // A variable the edit may set: read by a motion appended after.
            let var = line
                .trim_start()
                .strip_prefix("let ")
                .and_then(|r| r.split(|c: char| !c.is_alphanumeric() && c != '_').next())
                .filter(|v| !v.is_empty());
            for new in news {
                edits += 1;
                let mut kept = first.clone();
                let got = check(&new, &mut kept);
                resumed += usize::from(kept.resumed_at().is_some());
                met += usize::from(kept.met_at().is_some());
                let whole = check(&new, &mut compile::Kept::default());
                assert_eq!(
                    verdict(&got),
                    verdict(&whole),
                    "{}, line {}:\n{new}",
                    f.display(),
                    i + 1
                );
                if let Some(v) = var {
                    let then = format!("{new}hmove dx={v} count=1\n");
                    let mut kept = kept.clone();
                    let got = check(&then, &mut kept);
                    let whole = check(&then, &mut compile::Kept::default());
                    assert_eq!(
                        verdict(&got),
                        verdict(&whole),
                        "{}, line {} and a motion appended:\n{then}",
                        f.display(),
                        i + 1
                    );
                }
                // And back: from the edited text's check.
                let back = check(&old, &mut kept);
                assert_eq!(
                    verdict(&back),
                    verdict(&whole_old),
                    "{}, line {} undone",
                    f.display(),
                    i + 1
                );
            }
        }
    }
    // Many edits go on from a point past the start (scripts with a `def`
    // or Rhai are checked whole), and some meet the last check again.
    assert!(resumed * 3 > edits, "{resumed} of {edits}");
    assert!(met * 20 > edits, "{met} of {edits}");
}

/// On the language server's bench script (a value changed on a middle
/// line of a generated structured script), the check of the edit meets
/// the last one's at the next block: it follows a few statements, not the
/// rest of the script, and its verdict is the whole check's.
#[test]
fn an_edited_value_is_checked_only_to_where_nothing_reads_it() {
    let arm = Arm::new(Profile::rm101());
    let mut text = String::from("home\njoints shoulder=41.92 elbow=89.48\n");
    for i in 0..100 {
        text.push_str(&format!(
            "let v{i} = {i} * 2\njoints waist={} shoulder=41.92 elbow=89.48\nhmove dx=5 count=2\nif v{i} > 10 {{\n  print \"v\", v{i}\n}}\nreport r{i}=v{i}\n",
            (i % 40) as i64 - 20
        ));
    }
    let at = text.find("let v50 = 50 * 2").expect("the line") + "let v50 = 50 *".len();
    let edited = format!("{} 3{}", &text[..at], &text[at + 2..]);
    let check = |t: &str, kept: &mut compile::Kept| check_edit(t, "gen.arm", None, &arm, kept);
    let mut kept = compile::Kept::default();
    check(&text, &mut kept);
    let mut texts = vec![edited.clone(), text.clone(), edited.clone()];
    // Then the edited variable read at the end: checked on from there.
    texts.push(format!("{edited}hmove dx=v50 count=1\n"));
    for t in texts {
        let got = check(&t, &mut kept);
        let whole = check(&t, &mut compile::Kept::default());
        assert_eq!(verdict(&got), verdict(&whole));
        let program = kept.program().expect("it compiles");
        let (from, met) = (kept.resumed_at(), kept.met_at());
        if t.ends_with("count=1\n") {
            assert_eq!(met, None, "the appended motion reads v50");
            continue;
        }
        let (Some(from), Some(met)) = (from, met) else {
            panic!("resumed at {from:?}, met at {met:?}")
        };
        // From the edited block's statement (line 353) to the next
        // block's first.
        let lines = (program.line_of(from), program.line_of(met));
        assert_eq!(lines, (353, 360));
        // And compiled again from that statement (the 253rd: five a block
        // after two) to the next, the rest the last program's.
        assert_eq!(kept.compiled_from(), Some((252, Some(257))));
    }
}

/// The resumed compile leaves the names of the slots past the edit in its
/// map (bound again only where it meets the last compile): a name declared
/// further down must still be unknown where the edit reads it, its
/// did-you-mean the whole compile's, and a name the edit removes must be
/// gone for the next edit.
#[test]
fn a_name_declared_further_down_is_unknown_after_an_edit() {
    let arm = Arm::new(Profile::rm101());
    let mut text = String::from("home\njoints shoulder=41.92 elbow=89.48\n");
    for i in 0..60 {
        text.push_str(&format!(
            "let v{i} = {i} * 2\nhmove dx=5 count=2\nhmove dx=-5 count=2\nreport r{i}=v{i}\n"
        ));
    }
    let check = |t: &str, kept: &mut compile::Kept| check_edit(t, "names.arm", None, &arm, kept);
    let texts = [
        // A later variable read at v20's: unknown there.
        text.replace("let v20 = 20 * 2", "let v20 = v40 * 2"),
        text.clone(),
        // v20 renamed: v20's later reads are unknown; then v20 back.
        text.replace("let v20 = 20 * 2", "let w20 = 20 * 2"),
        text.clone(),
        // A new variable, then read further down, then removed again.
        text.replace("let v20 = 20 * 2", "let v20 = 20 * 2\nlet nw = 1"),
        text.replace("let v20 = 20 * 2", "let v20 = 20 * 2\nlet nw = 1")
            .replace("report r50=v50", "report r50=nw"),
        text.replace("report r50=v50", "report r50=nw"),
        text.clone(),
    ];
    let mut kept = compile::Kept::default();
    check(&text, &mut kept);
    let mut resumed = 0;
    for t in &texts {
        let got = check(t, &mut kept);
        resumed += usize::from(kept.compiled_from().is_some());
        let mut whole_kept = compile::Kept::default();
        let whole = check(t, &mut whole_kept);
        assert_eq!(verdict(&got), verdict(&whole), "{t}");
        assert_eq!(plain(&kept), plain(&whole_kept), "{t}");
    }
    let first = check(&texts[0], &mut compile::Kept::default());
    assert!(
        format!("{:?}", first.errors).contains("v40"),
        "{:?}",
        first.errors
    );
    // An edit with an error is compiled whole, and so is the next (no
    // state kept): the resumed compile was tried on the first, third,
    // fifth, sixth and seventh, and went through on the two without one.
    assert!(resumed >= 2, "{resumed} of {} resumed", texts.len());
}

/// A compile that goes on from the last one's state (`compile::Kept`, the
/// language server's worker) gives the whole compile's program, over
/// chains of random edits of every script of `scripts/` and
/// `tests/data/ok/` and of a generated structured script: values changed,
/// lines deleted, repeated and inserted (new variables, assignments,
/// blocks, `param`s, errors), names changed; and its check's verdict is the
/// whole check's.
#[test]
fn a_compile_from_the_unchanged_point_is_the_whole_compile() {
    let arm = Arm::new(Profile::rm101());
    let mut files: Vec<_> = scripts_and_ok_data()
        .into_iter()
        .map(|p| {
            (
                p.display().to_string(),
                std::fs::read_to_string(&p).expect("the script"),
            )
        })
        .collect();
    files.sort();
    let mut generated = String::from("home\njoints shoulder=41.92 elbow=89.48\n");
    for i in 0..30 {
        generated.push_str(&format!(
            "let v{i} = {i} * 2\njoints waist={} shoulder=41.92 elbow=89.48\nhmove dx=5 count=2\nif v{i} > 10 {{\n  print \"v\", v{i}\n}}\nreport r{i}=v{i}\n",
            (i % 40) as i64 - 20
        ));
    }
    files.push(("gen.arm".into(), generated));
    let inserts = [
        "let zz = 1\n",
        "zz = 2\n",
        "v3 = v3 + 1\n",
        "turn 3\n",
        "hmove dx=2 count=1\n",
        "if v2 > 2 {\n  turn 1\n}\n",
        "for q = 1 to 2 {\n  turn 1\n}\n",
        "param p = 3\n",
        "print \"x\", 1 + 2\n",
        "let w = v1 * 3\n",
        "hmove dx=5\n",
    ];
    // A fixed sequence of pseudo-random numbers (a linear congruence).
    let mut seed: u64 = 26;
    let mut next = |n: usize| {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 33) as usize) % n.max(1)
    };
    let (mut edits, mut resumed, mut met) = (0, 0, 0);
    for (name, first) in files {
        let check = |text: &str, kept: &mut compile::Kept| {
            check_edit(text, &name, Some(Path::new(&name)), &arm, kept)
        };
        let mut text = first.clone();
        let mut kept = compile::Kept::default();
        check(&text, &mut kept);
        for _ in 0..40 {
            let lines: Vec<&str> = text.split_inclusive('\n').collect();
            let l = next(lines.len());
            let mut ls: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
            match next(6) {
                0 => {
                    let digits: Vec<usize> = text
                        .char_indices()
                        .filter(|(_, c)| c.is_ascii_digit())
                        .map(|(i, _)| i)
                        .collect();
                    if let Some(&at) = digits.get(next(digits.len())) {
                        let d = (text.as_bytes()[at] - b'0' + 1 + next(8) as u8) % 10;
                        let mut t = text.clone();
                        t.replace_range(at..at + 1, &d.to_string());
                        ls = vec![t];
                    }
                }
                1 if ls.len() > 1 => {
                    ls.remove(l);
                }
                2 if !ls.is_empty() => {
                    let again = ls[l].clone();
                    ls.insert(l, again);
                }
                3 => ls.insert(l.min(ls.len()), inserts[next(inserts.len())].to_string()),
                4 if !ls.is_empty() => {
                    let n = next(40);
                    ls[l] = ls[l].replace(&format!("v{}", next(40)), &format!("v{n}"));
                }
                _ if !ls.is_empty() => {
                    // Back to the first text now and then.
                    ls = vec![first.clone()];
                }
                _ => {}
            }
            let before = std::mem::replace(&mut text, ls.concat());
            edits += 1;
            let got = check(&text, &mut kept);
            resumed += usize::from(kept.compiled_from().is_some());
            met += usize::from(kept.compiled_from().is_some_and(|(_, m)| m.is_some()));
            let mut whole_kept = compile::Kept::default();
            let whole = check(&text, &mut whole_kept);
            assert_eq!(plain(&kept), plain(&whole_kept), "{name}:\n{text}");
            assert_eq!(
                verdict(&got),
                verdict(&whole),
                "{name}:\n{before}\n---- edited to ----\n{text}"
            );
        }
    }
    // Many edits go on from the last compile, and some meet it again.
    assert!(resumed * 4 > edits, "{resumed} of {edits}");
    assert!(met * 10 > edits, "{met} of {edits}");
}
