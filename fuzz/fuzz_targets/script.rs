//! Arbitrary bytes as a script: parse, compile and check must answer with a
//! located error or a program, never a panic or a hang.
#![no_main]
use armscript::compile::Source;
use armscript::kinematics::Arm;
use armscript::profile::Profile;
use libfuzzer_sys::fuzz_target;
use std::sync::OnceLock;

fn arm() -> &'static Arm {
    static ARM: OnceLock<Arm> = OnceLock::new();
    ARM.get_or_init(|| Arm::new(Profile::rm101()))
}

fuzz_target!(|data: &[u8]| {
    let Ok(src) = armscript::compile::source_from_bytes("fuzz.arm", data.to_vec()) else {
        return;
    };
    if let Err(e) = armscript::compile::compile(&src, arm()) {
        // Rendering must not panic either, whatever the span.
        let _ = armscript::diag::render(&e, &src.name, &src.text);
    }
});
