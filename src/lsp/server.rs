//! The server: the documents the client has open, the lifecycle
//! (initialize, shutdown, exit), and the dispatch of each request to its
//! feature. [`Server::handle`] takes one message and queues what to send;
//! [`serve`] runs it over a byte stream, reading on a thread of its own.
//!
//! The check of a document (the compiler's and the whole-program check's
//! errors, the poses: [`document::check`], on a budget) runs on a worker
//! thread of its own, one version at a time: a change only marks the
//! document, and when no message is waiting the changed documents are sent
//! to the worker; its verdict is published when it comes, if the document
//! has not changed since. Meanwhile every request is answered at once from
//! the current text's syntax and the last verdict (hover reads the pose
//! where the line is still the same); only a document never checked yet
//! waits for its first.
//!
//! Nothing a client sends ends the server but `exit` or the end of the
//! input: bad frames are answered by the transport, unknown methods with
//! `MethodNotFound`, bad parameters with `InvalidParams`, requests before
//! `initialize` with `ServerNotInitialized`, and a handler that panics (a
//! bug) with `InternalError`.

use super::convert::Text;
use super::diagnostics;
use super::document::{self, Analysis, Checked};
use super::format::{self, FORMATTER};
use super::target::{self, Target};
use super::transport::{self, Frame};
use super::{complete, hover, outline, signature, uri};
use crate::kinematics::Arm;
use crate::profile::Profile;
use lsp_server::{ErrorCode, Message, Notification, Request, RequestId, Response, ResponseError};
use lsp_types::notification::{self as note, Notification as _};
use lsp_types::request::{self as req, Request as _};
use lsp_types::*;
use serde_json::Value;
use std::collections::VecDeque;
use std::collections::{BTreeMap, HashMap};
use std::io::{BufRead, Write};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::PathBuf;
use std::sync::{Arc, mpsc};

/// Where the conversation is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    /// Before `initialize`.
    Starting,
    Running,
    /// After `shutdown`: only `exit` is left.
    ShutDown,
}

/// An open document.
#[derive(Debug)]
struct Doc {
    uri: Uri,
    version: i32,
    text: String,
    /// An `.arm` script (a `.rhai` file is kept, not analysed).
    script: bool,
    /// Counts its changes (and saves, which may change a file it `use`s).
    generation: u64,
    /// The current text's syntax; `None`: changed since.
    analysis: Option<Analysis>,
    /// The last check, of whatever generation.
    checked: Option<Arc<Checked>>,
    /// The generation sent to the worker and not back yet.
    sent: Option<u64>,
    /// Its last text that parsed cleanly: the next read starts there.
    last: document::LastClean,
}

/// What the worker checks: one version of a document.
struct Job {
    key: String,
    version: i32,
    generation: u64,
    text: String,
    name: String,
    path: Option<PathBuf>,
}

/// What the server's loop waits for: a frame from the client, or a
/// verdict from the worker.
pub enum Event {
    Frame(Frame),
    /// The client's input ended.
    End,
    Checked(String, Box<Checked>),
}

/// The language server's state.
pub struct Server {
    arm: Arm,
    /// By URI (as text: `Uri` caches inside, so it is no key).
    docs: HashMap<String, Doc>,
    state: State,
    exit: Option<i32>,
    /// Diagnostics on files the scripts `use`: file → script → its list.
    foreign: HashMap<String, (Uri, BTreeMap<String, Vec<Diagnostic>>)>,
    outbox: Vec<Message>,
    jobs: mpsc::Sender<Job>,
    events: mpsc::Receiver<Event>,
    events_in: mpsc::Sender<Event>,
    /// Frames read while waiting for a first verdict, to handle next.
    waiting: VecDeque<Frame>,
    /// The input ended while waiting.
    ended: bool,
}

type Answer = Result<Value, ResponseError>;

fn error(code: ErrorCode, message: impl Into<String>) -> ResponseError {
    ResponseError {
        code: code as i32,
        message: message.into(),
        data: None,
    }
}

/// The capabilities `initialize` answers with.
pub fn capabilities() -> ServerCapabilities {
    ServerCapabilities {
        position_encoding: Some(PositionEncodingKind::UTF16),
        text_document_sync: Some(TextDocumentSyncCapability::Options(
            TextDocumentSyncOptions {
                open_close: Some(true),
                change: Some(TextDocumentSyncKind::INCREMENTAL),
                save: Some(TextDocumentSyncSaveOptions::Supported(true)),
                ..TextDocumentSyncOptions::default()
            },
        )),
        hover_provider: Some(HoverProviderCapability::Simple(true)),
        completion_provider: Some(CompletionOptions {
            trigger_characters: Some(vec![" ".into(), "=".into(), ".".into(), "\"".into()]),
            ..CompletionOptions::default()
        }),
        signature_help_provider: Some(SignatureHelpOptions {
            trigger_characters: Some(vec![" ".into(), "=".into()]),
            ..SignatureHelpOptions::default()
        }),
        definition_provider: Some(OneOf::Left(true)),
        references_provider: Some(OneOf::Left(true)),
        document_symbol_provider: Some(OneOf::Left(true)),
        document_formatting_provider: FORMATTER.map(|_| OneOf::Left(true)),
        ..ServerCapabilities::default()
    }
}

/// Parameters of a request or notification, or `InvalidParams`.
fn params<P: serde::de::DeserializeOwned>(v: Value) -> Result<P, ResponseError> {
    serde_json::from_value(v).map_err(|e| error(ErrorCode::InvalidParams, e.to_string()))
}

fn json<T: serde::Serialize>(v: T) -> Answer {
    serde_json::to_value(v).map_err(|e| error(ErrorCode::InternalError, e.to_string()))
}

/// The worker: checks each job, the latest version of each document
/// first-come, and sends the verdict back.
fn worker(arm: Arm, jobs: mpsc::Receiver<Job>, out: mpsc::Sender<Event>) {
    let mut queue: VecDeque<Job> = VecDeque::new();
    // Each document's last clean text, where its next parse starts.
    let mut last: HashMap<String, (document::LastClean, crate::compile::Kept)> = HashMap::new();
    loop {
        if queue.is_empty() {
            match jobs.recv() {
                Ok(j) => queue.push_back(j),
                Err(_) => return,
            }
        }
        queue.extend(jobs.try_iter());
        let Some(job) = queue.pop_front() else {
            continue;
        };
        // A later version of the same document makes this one moot.
        if queue.iter().any(|j| j.key == job.key) {
            continue;
        }
        // Bounded: the documents of a long session, not all it ever opened.
        if last.len() > 64 && !last.contains_key(&job.key) {
            last.clear();
        }
        let (clean, kept) = last.entry(job.key.clone()).or_default();
        let checked = catch_unwind(AssertUnwindSafe(|| {
            document::check_kept(
                &job.text,
                &job.name,
                job.path.as_deref(),
                &arm,
                document::LIMIT,
                clean,
                kept,
            )
        }));
        if checked.is_err() {
            *kept = crate::compile::Kept::default();
        }
        let mut c = checked.unwrap_or_else(|_| {
            log("the server failed checking a document (a bug)");
            Checked {
                text: job.text.clone(),
                ..Checked::default()
            }
        });
        c.version = job.version;
        c.generation = job.generation;
        if out.send(Event::Checked(job.key, Box::new(c))).is_err() {
            return;
        }
    }
}

impl Server {
    pub fn new(profile: Profile) -> Server {
        let arm = Arm::new(profile);
        let (jobs, jobs_out) = mpsc::channel();
        let (events_in, events) = mpsc::channel();
        let (a, tx) = (arm.clone(), events_in.clone());
        std::thread::spawn(move || worker(a, jobs_out, tx));
        Server {
            arm,
            docs: HashMap::new(),
            state: State::Starting,
            exit: None,
            foreign: HashMap::new(),
            outbox: vec![],
            jobs,
            events,
            events_in,
            waiting: VecDeque::new(),
            ended: false,
        }
    }

    /// Where the reader sends the client's frames.
    pub fn sender(&self) -> mpsc::Sender<Event> {
        self.events_in.clone()
    }

    /// The next event: a frame put aside first, else what comes.
    pub fn next_event(&mut self) -> Option<Event> {
        self.try_event().or_else(|| self.events.recv().ok())
    }

    /// The next event if one is there already.
    pub fn try_event(&mut self) -> Option<Event> {
        if let Some(f) = self.waiting.pop_front() {
            return Some(Event::Frame(f));
        }
        if std::mem::take(&mut self.ended) {
            return Some(Event::End);
        }
        self.events.try_recv().ok()
    }

    /// A verdict from the worker: kept, and published if it is of the
    /// document as it is.
    pub fn checked(&mut self, key: &str, c: Checked) {
        let Some(d) = self.docs.get_mut(key) else {
            return;
        };
        if d.sent == Some(c.generation) {
            d.sent = None;
        }
        if d.checked
            .as_ref()
            .is_some_and(|old| old.generation > c.generation)
        {
            return;
        }
        let current = c.generation == d.generation;
        let c = Arc::new(c);
        d.checked = Some(c.clone());
        if let Some(a) = &mut d.analysis {
            a.checked = Some(c);
        }
        if current {
            let u = d.uri.clone();
            self.publish(&u);
        }
    }

    /// The exit code, once `exit` has come: 0 after `shutdown`, else 1.
    pub fn exit_code(&self) -> Option<i32> {
        self.exit
    }

    /// The messages to send, in order.
    pub fn take_outbox(&mut self) -> Vec<Message> {
        std::mem::take(&mut self.outbox)
    }

    /// Handle one message from the client.
    pub fn handle(&mut self, msg: Message) {
        match msg {
            Message::Request(r) => {
                let id = r.id.clone();
                let method = r.method.clone();
                let answer =
                    catch_unwind(AssertUnwindSafe(|| self.request(r))).unwrap_or_else(|_| {
                        Err(error(
                            ErrorCode::InternalError,
                            format!("the server failed on `{method}` (a bug: please report it)"),
                        ))
                    });
                self.answer(id, answer);
            }
            Message::Notification(n) => {
                let method = n.method.clone();
                if catch_unwind(AssertUnwindSafe(|| self.notification(n))).is_err() {
                    log(&format!("the server failed on `{method}` (a bug)"));
                }
            }
            // The server sends no requests, so a response answers nothing.
            Message::Response(_) => {}
        }
    }

    /// Send every changed script to the worker (once per change).
    pub fn flush(&mut self) {
        for (key, d) in self.docs.iter_mut() {
            let done = d.checked.as_ref().map(|c| c.generation) == Some(d.generation);
            if !d.script || done || d.sent == Some(d.generation) {
                continue;
            }
            let path = uri::to_path(&d.uri);
            let name = path
                .as_ref()
                .map_or_else(|| d.uri.as_str().to_string(), |p| p.display().to_string());
            let job = Job {
                key: key.clone(),
                version: d.version,
                generation: d.generation,
                text: d.text.clone(),
                name,
                path,
            };
            if self.jobs.send(job).is_ok() {
                d.sent = Some(d.generation);
            }
        }
    }

    /// Wait until every document sent to the worker has come back (and its
    /// diagnostics are in the outbox): for a caller that runs the server in
    /// process, without [`serve`]'s loop.
    pub fn settle(&mut self) {
        while self.docs.values().any(|d| d.sent.is_some()) {
            match self.events.recv() {
                Ok(Event::Frame(f)) => self.waiting.push_back(f),
                Ok(Event::Checked(k, c)) => self.checked(&k, *c),
                Ok(Event::End) => self.ended = true,
                Err(_) => return,
            }
        }
    }

    /// Wait for a document's first verdict (a request before it came),
    /// putting aside the frames that arrive meanwhile.
    fn first_check(&mut self, key: &str) {
        loop {
            match self.docs.get(key) {
                Some(d) if d.script && d.checked.is_none() => {}
                _ => return,
            }
            self.flush();
            match self.events.recv() {
                Ok(Event::Frame(f)) => self.waiting.push_back(f),
                Ok(Event::Checked(k, c)) => self.checked(&k, *c),
                Ok(Event::End) => {
                    self.ended = true;
                    return;
                }
                Err(_) => return,
            }
        }
    }

    fn answer(&mut self, id: RequestId, answer: Answer) {
        self.outbox.push(Message::Response(Response {
            id,
            response_result: answer,
        }));
    }

    fn notify<N: lsp_types::notification::Notification>(&mut self, params: N::Params) {
        if let Ok(v) = serde_json::to_value(params) {
            self.outbox.push(Message::Notification(Notification {
                method: N::METHOD.to_string(),
                params: v,
            }));
        }
    }

    fn request(&mut self, r: Request) -> Answer {
        match (self.state, r.method.as_str()) {
            (State::Starting, req::Initialize::METHOD) => {
                // Nothing in the client's parameters changes the answer, so
                // none of them is refused: a client with a field of its own
                // still gets a server.
                drop(r.params);
                self.state = State::Running;
                json(InitializeResult {
                    capabilities: capabilities(),
                    server_info: Some(ServerInfo {
                        name: "arm".into(),
                        version: Some(env!("CARGO_PKG_VERSION").into()),
                    }),
                })
            }
            (State::Starting, _) => Err(error(
                ErrorCode::ServerNotInitialized,
                "the server is not initialized: send `initialize` first",
            )),
            (State::ShutDown, _) => Err(error(
                ErrorCode::InvalidRequest,
                "the server is shut down: only `exit` is left",
            )),
            (State::Running, req::Initialize::METHOD) => Err(error(
                ErrorCode::InvalidRequest,
                "the server is initialized already",
            )),
            (State::Running, req::Shutdown::METHOD) => {
                self.state = State::ShutDown;
                Ok(Value::Null)
            }
            (State::Running, req::HoverRequest::METHOD) => {
                let p: HoverParams = params(r.params)?;
                json(self.hover(p.text_document_position_params))
            }
            (State::Running, req::Completion::METHOD) => {
                let p: CompletionParams = params(r.params)?;
                json(self.completion(p.text_document_position))
            }
            (State::Running, req::SignatureHelpRequest::METHOD) => {
                let p: SignatureHelpParams = params(r.params)?;
                json(self.signature(p.text_document_position_params))
            }
            (State::Running, req::GotoDefinition::METHOD) => {
                let p: GotoDefinitionParams = params(r.params)?;
                json(self.definition(p.text_document_position_params))
            }
            (State::Running, req::References::METHOD) => {
                let p: ReferenceParams = params(r.params)?;
                json(self.references(p))
            }
            (State::Running, req::DocumentSymbolRequest::METHOD) => {
                let p: DocumentSymbolParams = params(r.params)?;
                json(self.with(&p.text_document.uri, |_, a| {
                    DocumentSymbolResponse::Nested(outline::outline(a))
                }))
            }
            (State::Running, req::Formatting::METHOD) => {
                let p: DocumentFormattingParams = params(r.params)?;
                self.formatting(&p.text_document.uri)
            }
            (State::Running, m) => Err(error(
                ErrorCode::MethodNotFound,
                format!("`arm lsp` does not answer `{m}`"),
            )),
        }
    }

    fn notification(&mut self, n: Notification) {
        if n.method == note::Exit::METHOD {
            self.exit = Some(if self.state == State::ShutDown { 0 } else { 1 });
            return;
        }
        if self.state != State::Running {
            return;
        }
        let bad = |e: ResponseError| log(&format!("`{}`: {}", n.method, e.message));
        match n.method.as_str() {
            note::DidOpenTextDocument::METHOD => {
                match params::<DidOpenTextDocumentParams>(n.params.clone()) {
                    Ok(p) => self.open(p.text_document),
                    Err(e) => bad(e),
                }
            }
            note::DidChangeTextDocument::METHOD => {
                match params::<DidChangeTextDocumentParams>(n.params.clone()) {
                    Ok(p) => self.change(p),
                    Err(e) => bad(e),
                }
            }
            note::DidCloseTextDocument::METHOD => {
                match params::<DidCloseTextDocumentParams>(n.params.clone()) {
                    Ok(p) => self.close(&p.text_document.uri),
                    Err(e) => bad(e),
                }
            }
            note::DidSaveTextDocument::METHOD => {
                // A saved `.rhai` file may be one a script uses: check again.
                for d in self.docs.values_mut() {
                    d.analysis = None;
                    d.generation += 1;
                }
            }
            _ => {} // `initialized`, `$/cancelRequest`, `$/setTrace`, …
        }
    }

    fn open(&mut self, d: TextDocumentItem) {
        let script = d.language_id != "rhai" && !d.uri.as_str().ends_with(".rhai");
        self.docs.insert(
            d.uri.as_str().to_string(),
            Doc {
                uri: d.uri,
                version: d.version,
                text: d.text,
                script,
                generation: 0,
                analysis: None,
                checked: None,
                sent: None,
                last: document::LastClean::default(),
            },
        );
    }

    fn change(&mut self, p: DidChangeTextDocumentParams) {
        let Some(doc) = self.docs.get_mut(p.text_document.uri.as_str()) else {
            log("a change to a document that is not open");
            return;
        };
        for c in p.content_changes {
            match c.range {
                None => doc.text = c.text,
                Some(r) => {
                    let t = Text::new(std::mem::take(&mut doc.text));
                    let span = t.span(r);
                    let mut text = t.text;
                    text.replace_range(span.start..span.end, &c.text);
                    doc.text = text;
                }
            }
        }
        doc.version = p.text_document.version;
        doc.analysis = None;
        doc.generation += 1;
    }

    fn close(&mut self, u: &Uri) {
        if self.docs.remove(u.as_str()).is_some() {
            self.notify::<note::PublishDiagnostics>(PublishDiagnosticsParams::new(
                u.clone(),
                vec![],
                None,
            ));
            self.set_foreign(u, vec![]);
        }
    }

    /// The current text's syntax, read if it changed, with the last check.
    fn ensure(&mut self, u: &Uri) {
        if let Some(d) = self.docs.get_mut(u.as_str())
            && d.script
            && d.analysis.is_none()
        {
            let path = uri::to_path(u);
            let mut a = document::read_from(&d.text, path.as_deref(), &mut d.last);
            a.checked = d.checked.clone();
            d.analysis = Some(a);
        }
    }

    /// Send a document's diagnostics (of its last check, which is of its
    /// text as it is).
    fn publish(&mut self, u: &Uri) {
        self.ensure(u);
        let Some(d) = self.docs.get(u.as_str()) else {
            return;
        };
        let Some(a) = &d.analysis else { return };
        let version = d.version;
        let p = match catch_unwind(AssertUnwindSafe(|| diagnostics::publish(a))) {
            Ok(p) => p,
            Err(_) => {
                log("the server failed publishing diagnostics (a bug)");
                return;
            }
        };
        self.notify::<note::PublishDiagnostics>(PublishDiagnosticsParams::new(
            u.clone(),
            p.local,
            Some(version),
        ));
        self.set_foreign(u, p.foreign);
    }

    /// Replace what a script reports on other files, and send each file's
    /// diagnostics again (those of every open script that uses it).
    fn set_foreign(&mut self, script: &Uri, items: Vec<(Uri, Diagnostic)>) {
        let key = script.as_str().to_string();
        let mut touched: BTreeMap<String, Uri> = BTreeMap::new();
        for (k, (u, m)) in self.foreign.iter_mut() {
            if m.remove(&key).is_some() {
                touched.insert(k.clone(), u.clone());
            }
        }
        for (u, d) in items {
            let k = u.as_str().to_string();
            touched.insert(k.clone(), u.clone());
            self.foreign
                .entry(k)
                .or_insert_with(|| (u, BTreeMap::new()))
                .1
                .entry(key.clone())
                .or_default()
                .push(d);
        }
        for (k, u) in touched {
            let all: Vec<Diagnostic> = self
                .foreign
                .get(&k)
                .map(|(_, m)| m.values().flatten().cloned().collect())
                .unwrap_or_default();
            if all.is_empty() {
                self.foreign.remove(&k);
            }
            self.notify::<note::PublishDiagnostics>(PublishDiagnosticsParams::new(u, all, None));
        }
    }

    /// Run a feature on a script's analysis (`None`: not an open script).
    fn with<T>(&mut self, u: &Uri, f: impl FnOnce(&Arm, &Analysis) -> T) -> Option<T> {
        self.first_check(u.as_str());
        self.ensure(u);
        let a = self.docs.get(u.as_str())?.analysis.as_ref()?;
        Some(f(&self.arm, a))
    }

    fn hover(&mut self, p: TextDocumentPositionParams) -> Option<Hover> {
        self.with(&p.text_document.uri, |arm, a| {
            let offset = a.text.offset(p.position);
            let (text, span) = hover::hover(a, offset, arm)?;
            Some(Hover {
                contents: HoverContents::Markup(MarkupContent {
                    kind: MarkupKind::Markdown,
                    value: text,
                }),
                range: span.map(|s| a.text.range(s)),
            })
        })
        .flatten()
    }

    fn completion(&mut self, p: TextDocumentPositionParams) -> Option<CompletionResponse> {
        self.with(&p.text_document.uri, |arm, a| {
            let offset = a.text.offset(p.position);
            CompletionResponse::Array(complete::complete(a, offset, arm))
        })
    }

    fn signature(&mut self, p: TextDocumentPositionParams) -> Option<SignatureHelp> {
        self.with(&p.text_document.uri, |_, a| {
            let offset = a.text.offset(p.position);
            let (start, _) = a.text.line_range(a.text.position(offset).line as usize);
            signature::help(&a.text.text[start..offset.max(start)])
        })
        .flatten()
    }

    fn definition(&mut self, p: TextDocumentPositionParams) -> Option<GotoDefinitionResponse> {
        let u = p.text_document.uri.clone();
        self.with(&p.text_document.uri, |_, a| {
            let offset = a.text.offset(p.position);
            let locations: Vec<Location> = match target::at(a, offset)? {
                Target::Var(v) => v
                    .definitions()
                    .map(|s| Location::new(u.clone(), a.text.range(s.span)))
                    .collect(),
                Target::Function(f) => vec![function_location(a, &u, f)?],
                Target::Use(us) => {
                    let file = uri::from_path(us.file.as_deref()?)?;
                    vec![Location::new(file, Range::default())]
                }
                _ => return None,
            };
            Some(GotoDefinitionResponse::Array(locations))
        })
        .flatten()
    }

    fn references(&mut self, p: ReferenceParams) -> Option<Vec<Location>> {
        let pos = p.text_document_position;
        let u = pos.text_document.uri.clone();
        let with_decl = p.context.include_declaration;
        self.with(&pos.text_document.uri, |_, a| {
            let offset = a.text.offset(pos.position);
            let here = |s: crate::source::Span| Location::new(u.clone(), a.text.range(s));
            match target::at(a, offset)? {
                Target::Var(v) => Some(
                    v.sites
                        .iter()
                        .filter(|s| with_decl || s.role != super::symbols::Role::Declare)
                        .map(|s| here(s.span))
                        .collect(),
                ),
                Target::Function(f) => {
                    let mut out: Vec<Location> = vec![];
                    if with_decl && let Some(l) = function_location(a, &u, f) {
                        out.push(l);
                    }
                    out.extend(
                        a.symbols()
                            .calls
                            .iter()
                            .filter(|c| c.name == f.name)
                            .map(|c| here(c.span)),
                    );
                    Some(out)
                }
                _ => None,
            }
        })
        .flatten()
    }

    fn formatting(&mut self, u: &Uri) -> Answer {
        let Some(f) = FORMATTER else {
            return Err(error(
                ErrorCode::RequestFailed,
                "this `arm` does not format",
            ));
        };
        let Some(d) = self.docs.get(u.as_str()) else {
            return Ok(Value::Null);
        };
        let text = Text::new(d.text.as_str());
        match format::edits(&text, f) {
            Ok(e) => json(e),
            Err(e) => Err(error(
                ErrorCode::RequestFailed,
                format!("cannot format: {}", diagnostics::message(&e)),
            )),
        }
    }
}

/// Where a Rhai function is defined: in the script, or in a used file.
fn function_location(a: &Analysis, doc: &Uri, f: &super::symbols::RhaiFn) -> Option<Location> {
    match &f.file {
        None => Some(Location::new(doc.clone(), a.text.range(f.span))),
        Some(p) => {
            let text = super::symbols::read_text(p)?;
            let t = Text::new(text);
            Some(Location::new(uri::from_path(p)?, t.range(f.span)))
        }
    }
}

/// A line for the client's log (the server's standard error; if that is
/// closed, the line is lost, and nothing else happens).
fn log(msg: &str) {
    let _ = writeln!(std::io::stderr(), "arm lsp: {msg}");
}

/// Serve a client over a byte stream until `exit` or the end of the input;
/// the exit code: 0 after `shutdown` and `exit`, 1 otherwise.
pub fn serve<R, W>(input: R, mut output: W, profile: Profile) -> i32
where
    R: BufRead + Send + 'static,
    W: Write,
{
    let mut server = Server::new(profile);
    let tx = server.sender();
    let reader = std::thread::spawn(move || {
        let mut input = input;
        loop {
            match transport::read(&mut input) {
                Ok(Some(f)) => {
                    if tx.send(Event::Frame(f)).is_err() {
                        return;
                    }
                }
                Ok(None) => {
                    let _ = tx.send(Event::End);
                    return;
                }
                Err(e) => {
                    log(&format!("reading the input: {e}"));
                    let _ = tx.send(Event::End);
                    return;
                }
            }
        }
    });
    let code = 'run: loop {
        let Some(first) = server.next_event() else {
            break 'run 1;
        };
        let mut batch = vec![first];
        while let Some(e) = server.try_event() {
            batch.push(e);
        }
        for e in batch {
            match e {
                Event::Frame(Frame::Message(m)) => server.handle(m),
                Event::Frame(Frame::Bad { id, code, message }) => {
                    log(&message);
                    if transport::write_error(&mut output, &id, code, &message).is_err() {
                        break 'run 1;
                    }
                }
                // The input ended without `exit`.
                Event::End => {
                    break 'run if server.state == State::ShutDown {
                        0
                    } else {
                        1
                    };
                }
                Event::Checked(key, c) => server.checked(&key, *c),
            }
            if !send(&mut output, server.take_outbox()) {
                break 'run 1;
            }
            if let Some(c) = server.exit_code() {
                break 'run c;
            }
        }
        server.flush();
        if !send(&mut output, server.take_outbox()) {
            break 'run 1;
        }
    };
    // The reader may be blocked on input that never comes: leave it.
    if reader.is_finished() {
        let _ = reader.join();
    }
    code
}

fn send(out: &mut impl Write, messages: Vec<Message>) -> bool {
    messages.iter().all(|m| transport::write(out, m).is_ok())
}

/// `arm lsp`: serve on standard input and output.
pub fn run(profile: Profile) -> i32 {
    let stdin = std::io::BufReader::new(std::io::stdin());
    let stdout = std::io::stdout().lock();
    serve(stdin, stdout, profile)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn formatting_is_advertised_once_there_is_a_formatter() {
        assert_eq!(
            capabilities().document_formatting_provider.is_some(),
            FORMATTER.is_some()
        );
    }

    #[test]
    fn a_panicking_handler_is_an_internal_error_not_the_end() {
        let mut s = Server::new(Profile::rm101());
        s.handle(Message::Request(Request {
            id: 1.into(),
            method: "initialize".into(),
            params: Value::Null,
        }));
        assert_eq!(s.state, State::Running);
        // A change whose range is garbage, then a request: answered.
        s.handle(Message::Notification(Notification {
            method: "textDocument/didOpen".into(),
            params: serde_json::json!({"textDocument": {"uri": "file:///x.arm",
                "languageId": "armscript", "version": 1, "text": "h\u{e9}\nturn 5"}}),
        }));
        s.handle(Message::Notification(Notification {
            method: "textDocument/didChange".into(),
            params: serde_json::json!({"textDocument": {"uri": "file:///x.arm", "version": 2},
                "contentChanges": [{"range": {"start": {"line": 0, "character": 2},
                    "end": {"line": 0, "character": 1}}, "text": "ome"}]}),
        }));
        s.take_outbox();
        for method in [
            "textDocument/hover",
            "textDocument/completion",
            "textDocument/signatureHelp",
            "textDocument/definition",
        ] {
            for (line, character) in [(0, 0), (0, 1), (0, 2), (1, 9), (7, 7), (0, u32::MAX)] {
                s.handle(Message::Request(Request {
                    id: 2.into(),
                    method: method.into(),
                    params: serde_json::json!({"textDocument": {"uri": "file:///x.arm"},
                        "position": {"line": line, "character": character}}),
                }));
                let out = s.take_outbox();
                let Some(Message::Response(r)) = out.last() else {
                    panic!("{method}: no answer")
                };
                assert!(
                    r.response_result.is_ok(),
                    "{method} {line}:{character}: {r:?}"
                );
            }
        }
        s.flush();
        let d = s.docs.get("file:///x.arm").unwrap();
        assert_eq!(d.text, "home\nturn 5");
    }
}
