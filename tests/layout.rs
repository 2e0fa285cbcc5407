//! The `arm` binary is linked with `benches/layout/hot-text.ld` (build.rs):
//! its text has a `.text.hot` section before `.text`, holding functions the
//! script names. Read from the ELF section headers of the binary the other
//! tests run (the same build.rs, the same link, in the debug profile).

/// The sections of a 64-bit little-endian ELF file: (name, address, size).
fn sections(elf: &[u8]) -> Vec<(String, u64, u64)> {
    let u16_at = |o: usize| u16::from_le_bytes([elf[o], elf[o + 1]]) as usize;
    let u32_at = |o: usize| u32::from_le_bytes(elf[o..o + 4].try_into().unwrap()) as usize;
    let u64_at = |o: usize| u64::from_le_bytes(elf[o..o + 8].try_into().unwrap());
    assert_eq!(&elf[..4], b"\x7fELF", "an ELF file");
    assert_eq!((elf[4], elf[5]), (2, 1), "64-bit, little-endian");
    let (shoff, shentsize, shnum, shstrndx) = (
        u64_at(0x28) as usize,
        u16_at(0x3a),
        u16_at(0x3c),
        u16_at(0x3e),
    );
    let header = |i: usize| shoff + i * shentsize;
    let names = u64_at(header(shstrndx) + 0x18) as usize;
    (0..shnum)
        .map(|i| {
            let h = header(i);
            let start = names + u32_at(h);
            let end = start + elf[start..].iter().position(|&b| b == 0).unwrap();
            let name = String::from_utf8_lossy(&elf[start..end]).into_owned();
            (name, u64_at(h + 0x10), u64_at(h + 0x20))
        })
        .collect()
}

#[test]
fn the_arm_binary_keeps_its_hot_text_together() {
    let plain = std::env::var_os("ARMSCRIPT_PLAIN_LINK").is_some_and(|v| v != "0");
    if !cfg!(all(
        target_os = "linux",
        target_env = "gnu",
        target_endian = "little"
    )) || plain
    {
        return; // build.rs links the default layout there
    }
    let elf = std::fs::read(env!("CARGO_BIN_EXE_arm")).expect("the arm binary is readable");
    let s = sections(&elf);
    let find = |n: &str| s.iter().find(|(name, ..)| name == n).cloned();
    let (_, hot_at, hot_size) =
        find(".text.hot").expect("a .text.hot section: build.rs passes hot-text.ld");
    let (_, text_at, text_size) = find(".text").expect("a .text section");
    assert!(hot_at < text_at, ".text.hot first");
    // The script's patterns still name functions of this binary: most of the
    // grasp's code (a debug build's as well) is in it, not a few stray ones.
    assert!(hot_size > 64 * 1024, ".text.hot holds {hot_size} bytes");
    assert!(hot_size < text_size, "{hot_size} of {text_size} bytes hot");
}
