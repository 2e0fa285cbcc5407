//! Arbitrary bytes as a script to format: a layout or a located error, never
//! a panic; and a layout formats to itself.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(out) = armscript::fmt::format_source(text) {
        assert_eq!(armscript::fmt::format_source(&out).ok(), Some(out));
    }
});
