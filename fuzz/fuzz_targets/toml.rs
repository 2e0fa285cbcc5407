//! Arbitrary text as a world file and as a robot profile: an error naming the
//! key, or a valid value, never a panic.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let _ = armscript::world::World::from_toml(text);
    if let Ok(p) = armscript::profile::Profile::from_toml(text) {
        // A profile that validates must build an arm without panicking.
        let _ = armscript::kinematics::Arm::new(p);
    }
});
