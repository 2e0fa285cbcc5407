//! Arbitrary bytes as a line from the board, and as a line to it: the
//! protocol's parsers answer with a value or an error, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = armscript::machine::protocol::parse_reply(data);
    let _ = armscript::machine::protocol::parse_request(data);
});
