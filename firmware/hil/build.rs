//! Build script: compiles shim.c against Debian's libsimavr (found with
//! pkg-config) and links simavr, libelf and libutil.

use std::process::Command;

fn pkg_config(args: &[&str]) -> Vec<String> {
    let out = Command::new("pkg-config")
        .args(args)
        .args(["simavr", "simavrparts"])
        .output();
    match out {
        Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout)
            .split_whitespace()
            .map(str::to_string)
            .collect(),
        _ => panic!(
            "pkg-config cannot find simavr: install Debian's `simavr libsimavr-dev libelf-dev` \
             (firmware/test.sh and .ci/run do)"
        ),
    }
}

fn main() {
    println!("cargo:rerun-if-changed=shim.c");
    let mut build = cc::Build::new();
    build
        .file("shim.c")
        .warnings(true)
        .flag_if_supported("-Wno-unused-parameter");
    for f in pkg_config(&["--cflags"]) {
        if let Some(dir) = f.strip_prefix("-I") {
            build.include(dir);
        } else {
            build.flag(&f);
        }
    }
    build.compile("hilshim");
    for f in pkg_config(&["--libs"]) {
        if let Some(dir) = f.strip_prefix("-L") {
            println!("cargo:rustc-link-search=native={dir}");
        } else if let Some(lib) = f.strip_prefix("-l") {
            println!("cargo:rustc-link-lib={lib}");
        }
    }
    for lib in ["elf", "pthread", "util"] {
        println!("cargo:rustc-link-lib={lib}");
    }
}
