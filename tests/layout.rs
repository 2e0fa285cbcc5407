//! The `arm` binary is linked with `benches/layout/hot-text.ld` (build.rs):
//! its text has a `.text.hot` section before `.text`, holding functions the
//! script names. Read from the ELF section headers of the binary the other
//! tests run (the same build.rs, the same link, in the debug profile).

/// A section of a 64-bit little-endian ELF file.
#[derive(Clone)]
struct Section {
    name: String,
    addr: u64,
    offset: usize,
    size: u64,
    link: usize,
}

/// The sections of a 64-bit little-endian ELF file.
fn sections(elf: &[u8]) -> Vec<Section> {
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
            Section {
                name: String::from_utf8_lossy(&elf[start..end]).into_owned(),
                addr: u64_at(h + 0x10),
                offset: u64_at(h + 0x18) as usize,
                size: u64_at(h + 0x20),
                link: u32_at(h + 0x28),
            }
        })
        .collect()
}

/// The addresses and names of the functions in the symbol table.
fn functions(elf: &[u8], s: &[Section]) -> Vec<(u64, String)> {
    let Some(symtab) = s.iter().find(|x| x.name == ".symtab") else {
        return vec![];
    };
    let strtab = &s[symtab.link];
    (0..symtab.size as usize / 24)
        .map(|i| &elf[symtab.offset + i * 24..][..24])
        .filter(|e| e[4] & 0xf == 2) // STT_FUNC
        .map(|e| {
            let name_at = strtab.offset + u32::from_le_bytes(e[..4].try_into().unwrap()) as usize;
            let end = name_at + elf[name_at..].iter().position(|&b| b == 0).unwrap();
            let addr = u64::from_le_bytes(e[8..16].try_into().unwrap());
            (
                addr,
                String::from_utf8_lossy(&elf[name_at..end]).into_owned(),
            )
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
    let find = |n: &str| s.iter().find(|x| x.name == n).cloned();
    let hot = find(".text.hot").expect("a .text.hot section: build.rs passes hot-text.ld");
    let text = find(".text").expect("a .text section");
    assert!(hot.addr < text.addr, ".text.hot first");
    // The script's patterns still name functions of this binary: most of the
    // grasp's code (a debug build's as well) is in it, not a few stray ones.
    assert!(hot.size > 64 * 1024, ".text.hot holds {} bytes", hot.size);
    assert!(
        hot.size < text.size,
        "{} of {} bytes hot",
        hot.size,
        text.size
    );
    // Our own functions among them, not only the standard library's (whose
    // names the patterns would still match if ours were mangled otherwise).
    let ours = functions(&elf, &s)
        .into_iter()
        .filter(|(a, name)| {
            (hot.addr..hot.addr + hot.size).contains(a) && name.contains("9armscript")
        })
        .count();
    assert!(
        ours > 100,
        "{ours} of armscript's functions in .text.hot: write the patterns again for this \
         build's symbol mangling (python3 benches/layout/regenerate.py)"
    );
}
