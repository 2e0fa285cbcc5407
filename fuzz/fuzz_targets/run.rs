//! Arbitrary bytes as a script, run: what parses, compiles and passes the
//! check runs on the simulator in the paper's world, within small budgets
//! (instructions, step commands, Rhai's own), and must end with a result
//! or a located error — never a panic, a stack overflow or a hang.
#![no_main]
use armscript::compile::Source;
use armscript::profile::Profile;
use armscript::runtime::{RunOptions, check_run, run_sim};
use armscript::vm::Budgets;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(src) = armscript::compile::source_from_bytes("fuzz.arm", data.to_vec()) else {
        return;
    };
    // `use` resolves nowhere: the fuzzer must not read files.
    let src: Source = src.with_dir("/nonexistent-armscript-fuzz");
    let profile = Profile::rm101();
    let program = match check_run(&src, &profile, None, &[]) {
        Ok(p) => p,
        Err(e) => {
            let _ = armscript::diag::render(&e, &src.name, &src.text);
            return;
        }
    };
    let opts = RunOptions {
        budgets: Budgets {
            max_instructions: 200_000,
            max_commands: 20_000,
        },
        trace: false,
        ..RunOptions::default()
    };
    let env = Box::new(armscript::world::default_world());
    let r = run_sim(&program, env, opts);
    if let Some(e) = &r.error {
        let _ = armscript::diag::render(e, &src.name, &src.text);
    }
});
