//! The wire per increment (issue 26, item 5): Figure 7's line in 0.5 mm
//! increments at speed 20 as protocol 2 sends it (one `Q` and one `F` an
//! increment) and as protocol 3 does (up to four increments a command, one
//! reply each): the bytes each way, printed once, and the time to encode
//! the commands and to parse them as a board does. Recorded in
//! docs/performance.md, "The wire".

use armscript::kinematics::Steps;
use armscript::machine::StepCommand;
use armscript::machine::protocol::{
    Command, FRAME, Reply, Request, Response, Why, pack, parse_reply, parse_request,
};
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use std::hint::black_box;

/// The line's 190 increments, from a run on the simulator.
fn increments() -> Vec<StepCommand> {
    use armscript::compile::Source;
    use armscript::profile::Profile;
    use armscript::runtime::{self, RunOptions};
    let text = "home\nturn -30\njoints shoulder=41 elbow=111.32\nspeed 20\n\
                hmove z=-10 dx=0.5 count=190\n";
    let src = Source::new("wire.arm", text.to_string());
    let program = runtime::check(&src, &Profile::rm101()).expect("it checks");
    let r = runtime::run_sim(
        &program,
        Box::new(armscript::world::default_world()),
        RunOptions::default(),
    );
    r.trace
        .iter()
        .filter(|row| row.line == 5)
        .map(|row| StepCommand {
            speed: 20,
            steps: row.steps,
            until: None,
        })
        .collect()
}

/// The lines a host sends and the board answers, `frame` increments a
/// command at most (1: version 2).
fn lines(cmds: &[StepCommand], frame: usize) -> (Vec<String>, Vec<String>) {
    let (mut out, mut back) = (Vec::new(), Vec::new());
    let (mut at, mut seq) = (0, 12_345u16);
    while at < cmds.len() {
        let k = pack(&cmds[at..], frame);
        let group = &cmds[at..at + k];
        let cmd = Command::Move {
            speed: 20,
            steps: group[0].steps,
            until: None,
            after: at > 0,
            rest: group[1..].iter().map(|c| c.steps).collect::<Vec<Steps>>(),
        };
        out.push(Request { seq, cmd }.line());
        let reply = Reply::Ended {
            why: Why::End,
            sensors: 0,
            made: None,
            note: String::new(),
            at: None,
        };
        back.push(Response { seq, reply }.line());
        (at, seq) = (at + k, seq + 1);
    }
    (out, back)
}

fn wire(c: &mut Criterion) {
    let cmds = increments();
    assert_eq!(cmds.len(), 190);
    let n = cmds.len() as f64;
    let mut g = c.benchmark_group(format!("wire, {} increments", cmds.len()));
    g.throughput(Throughput::Elements(cmds.len() as u64));
    for (name, frame) in [("v2", 1), ("v3", FRAME)] {
        let (out, back) = lines(&cmds, frame);
        let bytes = |v: &[String]| v.iter().map(String::len).sum::<usize>() as f64 / n;
        eprintln!(
            "{name}: {} commands, {:.2} bytes/increment to the board, {:.2} back",
            out.len(),
            bytes(&out),
            bytes(&back)
        );
        g.bench_function(format!("{name}: encode"), |b| {
            b.iter(|| lines(black_box(&cmds), frame))
        });
        g.bench_function(format!("{name}: parse (board) and replies (host)"), |b| {
            b.iter(|| {
                for l in &out {
                    black_box(parse_request(l.as_bytes()).is_ok());
                }
                for l in &back {
                    black_box(parse_reply(l.as_bytes()).is_ok());
                }
            })
        });
    }
    g.finish();
}

criterion_group!(benches, wire);
criterion_main!(benches);
