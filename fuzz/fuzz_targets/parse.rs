//! Arbitrary text as a script, read by both parsers: the reader generated
//! from grammar/arm.pest (build.rs) and pest's own. They refuse the same
//! texts and give the same trees, node for node.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Err(e) = armscript::syntax::readers_agree(text) {
        panic!("{e}");
    }
});
