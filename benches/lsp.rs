//! The language server's answers, in process (issue 17): a hover and a
//! completion on `scripts/search_and_grasp_rhai.arm` (117 lines, a `use`d
//! Rhai file, two sweeps) — target under 20 ms, also just after a change
//! (the syntax is read again; the check runs on the worker meanwhile) — and
//! the re-check of a generated 1 000-line script on a change (parse,
//! compile, the whole-program check on the worker, the AST and names, the
//! diagnostics) — target under 100 ms. Recorded in docs/performance.md.
//!
//! For callgrind, `LSP_EDITS=10000:9` opens the 10k-line script of the
//! edit bench, makes that many edits (each until its diagnostics) and
//! exits, so an edit's cost is the difference of two counts (9 and 1)
//! over their difference in edits (docs/performance.md).

#[path = "common/scripts.rs"]
mod scripts;

use armscript::lsp::Server;
use armscript::profile::Profile;
use criterion::{Criterion, criterion_group};
use lsp_server::{Message, Notification, Request, RequestId};
use serde_json::{Value, json};
use std::hint::black_box;

const SCRIPT: &str = "scripts/search_and_grasp_rhai.arm";

fn uri(rel: &str) -> String {
    format!("file://{}/{rel}", env!("CARGO_MANIFEST_DIR"))
}

fn notify(s: &mut Server, method: &str, params: Value) {
    s.handle(Message::Notification(Notification {
        method: method.into(),
        params,
    }));
}

fn request(s: &mut Server, method: &str, params: Value) -> Value {
    s.handle(Message::Request(Request {
        id: RequestId::from(1),
        method: method.into(),
        params,
    }));
    let out = s.take_outbox();
    match out.into_iter().last() {
        Some(Message::Response(r)) => r.response_result.expect("an answer"),
        other => panic!("no response: {other:?}"),
    }
}

fn server() -> Server {
    let mut s = Server::new(Profile::rm101());
    request(
        &mut s,
        "initialize",
        json!({"processId": null, "capabilities": {}}),
    );
    s
}

fn open(s: &mut Server, uri: &str, text: &str) {
    notify(
        s,
        "textDocument/didOpen",
        json!({"textDocument": {"uri": uri, "languageId": "armscript", "version": 1, "text": text}}),
    );
    s.flush();
    s.settle();
    s.take_outbox();
}

fn change(s: &mut Server, uri: &str, version: i32, text: &str) {
    notify(
        s,
        "textDocument/didChange",
        json!({"textDocument": {"uri": uri, "version": version}, "contentChanges": [{"text": text}]}),
    );
}

/// A change, then the diagnostics the check of it publishes.
fn diagnostics_after(s: &mut Server, uri: &str, version: i32, text: &str) -> Value {
    change(s, uri, version, text);
    s.flush();
    s.settle();
    let out = s.take_outbox();
    let Some(Message::Notification(n)) = out.last() else {
        panic!("diagnostics")
    };
    n.params["diagnostics"].clone()
}

fn at(uri: &str, line: usize, character: usize) -> Value {
    json!({"textDocument": {"uri": uri}, "position": {"line": line, "character": character}})
}

/// A script of `lines` lines that checks: variables, motions the check
/// plans, branches, output.
fn generated(lines: usize) -> String {
    // From a pose where the forearm is tilted, as vertical lines need.
    let mut s = String::from("home\njoints shoulder=41.92 elbow=89.48\n");
    let mut i = 0;
    while s.lines().count() + 10 <= lines {
        s.push_str(&format!(
            "let v{i} = {i} * 2\nturn {}\nhmove dx=5 count=2\nvmove down dz=5 count=2\nvmove up dz=5 count=2\nhmove dx=-5 count=2\nif v{i} > 10 {{\n  print \"v\", v{i}\n}}\nreport r{i}=v{i}\n",
            (i % 40) as i64 - 20
        ));
        i += 1;
    }
    while s.lines().count() < lines {
        s.push_str("# padding\n");
    }
    s
}

fn grasp_script(c: &mut Criterion) {
    let text = std::fs::read_to_string(SCRIPT).expect("the script");
    let u = uri(SCRIPT);
    let mut s = server();
    open(&mut s, &u, &text);
    // A motion line (the check cannot know the pose there: sensors), and
    // a new `hmove ` line to complete.
    let (line, _) = text
        .lines()
        .enumerate()
        .find(|(_, l)| l.starts_with("hmove dx=-10"))
        .expect("a motion line");
    let hover = request(&mut s, "textDocument/hover", at(&u, line, 1));
    assert!(hover.to_string().contains("The arm here"), "{hover}");
    c.bench_function("lsp: hover on a motion line (117-line Rhai script)", |b| {
        b.iter(|| request(&mut s, "textDocument/hover", black_box(at(&u, line, 1))))
    });
    let typed = format!("{text}hmove ");
    let last = typed.lines().count() - 1;
    change(&mut s, &u, 2, &typed);
    let items = request(&mut s, "textDocument/completion", at(&u, last, 6));
    assert!(items.to_string().contains("\"dx=\""), "{items}");
    c.bench_function(
        "lsp: completion after `hmove ` (117-line Rhai script)",
        |b| {
            b.iter(|| {
                request(
                    &mut s,
                    "textDocument/completion",
                    black_box(at(&u, last, 6)),
                )
            })
        },
    );
    // The first answer after an edit: the syntax read again (the check
    // runs on the worker, and hover reads the last one meanwhile).
    let mut version = 3;
    c.bench_function("lsp: change, then hover (117-line Rhai script)", |b| {
        b.iter(|| {
            version += 1;
            change(&mut s, &u, version, &text);
            request(&mut s, "textDocument/hover", at(&u, line, 1))
        })
    });
}

fn big_script(c: &mut Criterion) {
    let text = generated(1000);
    assert_eq!(text.lines().count(), 1000);
    let u = uri("generated.arm");
    let mut s = server();
    open(&mut s, &u, &text);
    let mut version = 1;
    c.bench_function("lsp: re-check a 1000-line script on change", |b| {
        b.iter(|| {
            version += 1;
            let d = diagnostics_after(&mut s, &u, version, black_box(&text));
            assert_eq!(d, json!([]), "the script checks");
        })
    });
    // With an error on its last line: the check runs to it, and the list
    // of errors is asked for too (`compile::diagnostics`).
    let broken = format!(
        "{}hmove dx=5\n",
        text.strip_suffix("# padding\n").expect("padding")
    );
    assert_eq!(broken.lines().count(), 1000);
    c.bench_function(
        "lsp: re-check a 1000-line script with an error on change",
        |b| {
            b.iter(|| {
                version += 1;
                let d = diagnostics_after(&mut s, &u, version, black_box(&broken));
                assert_eq!(d.as_array().map(Vec::len), Some(1));
            })
        },
    );
}

/// The edit bench's server, document and its two texts (`* 2` ↔ `* 3` on
/// the middle line), the first open.
fn edit_case(lines: usize) -> (Server, String, [String; 2]) {
    let text = scripts::structured(lines);
    let u = uri(&format!("generated-{lines}.arm"));
    let mut s = server();
    open(&mut s, &u, &text);
    let mid = text.len() / 2;
    let at = mid + text[mid..].find(" * 2").expect("a value");
    let edited = format!("{} * 3{}", &text[..at], &text[at + 4..]);
    (s, u, [text, edited])
}

/// One edit (a value changed on a middle line) of a generated script of
/// 1 000 and 10 000 lines, until its diagnostics (issue 26: at most 12×
/// for 10× the lines; a 10k-line edit answered under 50 ms).
fn edit_scaling(c: &mut Criterion) {
    let mut g = c.benchmark_group("lsp: an edit, until its diagnostics");
    g.sample_size(10);
    for lines in [1_000, 10_000] {
        let (mut s, u, edited) = edit_case(lines);
        let mut version = 1;
        g.bench_function(format!("{lines} lines"), |b| {
            b.iter(|| {
                version += 1;
                let d = diagnostics_after(&mut s, &u, version, &edited[version as usize % 2]);
                assert_eq!(d, json!([]), "the script checks");
            })
        });
    }
    g.finish();
}

criterion_group! {
    name = lsp;
    config = Criterion::default().sample_size(30);
    targets = grasp_script, big_script, edit_scaling
}
fn main() {
    if let Ok(case) = std::env::var("LSP_EDITS") {
        let (lines, n) = case.split_once(':').expect("LSP_EDITS=10000:9");
        let lines: usize = lines.parse().expect("a line count");
        let n: i32 = n.parse().expect("an edit count");
        let (mut s, u, edited) = edit_case(lines);
        for version in 2..n + 2 {
            let d = diagnostics_after(&mut s, &u, version, &edited[version as usize % 2]);
            assert_eq!(d, json!([]), "the script checks");
        }
        println!("{case}: {n} edits");
        return;
    }
    lsp();
    Criterion::default().configure_from_args().final_summary();
}
