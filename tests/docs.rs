//! Every ```arm block in docs/ is compiled and checked, and run on the
//! simulator unless marked `norun`; a block marked `fails` must fail. Blocks
//! run in free space, or in the built-in world (the paper's case a) when
//! marked `world`. The docs cannot drift from the code.

#![allow(clippy::result_large_err)] // errors are the cold path

use armscript::compile::Source;
use armscript::profile::Profile;
use armscript::run::{self, RunOptions};

struct Block {
    file: String,
    line: usize,
    info: String,
    code: String,
}

fn blocks() -> Vec<Block> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/docs");
    let mut out = vec![];
    let mut files: Vec<_> = std::fs::read_dir(dir)
        .expect("docs/ exists")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .collect();
    files.sort();
    for path in files {
        let text = std::fs::read_to_string(&path).expect("readable");
        let mut cur: Option<Block> = None;
        for (i, line) in text.lines().enumerate() {
            let t = line.trim_start();
            match &mut cur {
                None if t.starts_with("```arm") => {
                    cur = Some(Block {
                        file: path
                            .file_name()
                            .map(|f| f.to_string_lossy().into_owned())
                            .unwrap_or_default(),
                        line: i + 1,
                        info: t.trim_start_matches("```").to_string(),
                        code: String::new(),
                    })
                }
                Some(_) if t.starts_with("```") => out.extend(cur.take()),
                Some(b) => {
                    b.code.push_str(line);
                    b.code.push('\n');
                }
                None => {}
            }
        }
    }
    out
}

#[test]
fn every_arm_block_in_the_docs() {
    let all = blocks();
    assert!(all.len() >= 20, "found only {} blocks", all.len());
    let mut failures = vec![];
    for b in &all {
        let flags: Vec<&str> = b.info.split(',').map(str::trim).collect();
        let src = Source::new(format!("{}:{}", b.file, b.line), b.code.clone())
            .with_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/docs"));
        let result = run::check(&src, &Profile::rm101()).and_then(|p| {
            if flags.contains(&"norun") {
                return Ok(());
            }
            let world = if flags.contains(&"world") {
                armscript::world::default_world()
            } else {
                armscript::world::World::default()
            };
            let r = run::run_sim(&p, Box::new(world), RunOptions::default());
            r.error.map_or(Ok(()), Err)
        });
        match (result, flags.contains(&"fails")) {
            (Ok(()), false) | (Err(_), true) => {}
            (Ok(()), true) => failures.push(format!("{}:{} should fail but ran", b.file, b.line)),
            (Err(e), false) => failures.push(armscript::diag::render(&e, &src.name, &src.text)),
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}
