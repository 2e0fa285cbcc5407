//! The layers point one way: every module of `src/` refers (`crate::…`)
//! only to the modules listed before it in docs/architecture.md, so no two
//! import each other; and that list is the one this test checks.

use std::collections::BTreeMap;
use std::path::Path;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The numbered list under "## Layers" in docs/architecture.md.
fn documented_layers() -> Vec<String> {
    let doc = std::fs::read_to_string(Path::new(ROOT).join("docs/architecture.md")).unwrap();
    let section = doc.split("## Layers").nth(1).expect("a Layers section");
    section
        .lines()
        .filter_map(|l| {
            let (n, rest) = l.split_once(". ")?;
            n.trim().parse::<u32>().ok()?;
            let name = rest.trim().strip_prefix('`')?.split('`').next()?;
            Some(name.trim_end_matches(".rs").to_string())
        })
        .collect()
}

/// What each top-level module of `src/` refers to, outside its tests.
fn references() -> BTreeMap<String, Vec<(String, String)>> {
    let mut out: BTreeMap<String, Vec<(String, String)>> = BTreeMap::new();
    let src = Path::new(ROOT).join("src");
    let mut stack = vec![src.clone()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            if path.extension().is_none_or(|e| e != "rs") {
                continue;
            }
            let rel = path.strip_prefix(&src).unwrap();
            let first = rel
                .components()
                .next()
                .unwrap()
                .as_os_str()
                .to_string_lossy();
            let module = first.trim_end_matches(".rs").to_string();
            if module == "lib" || module == "main" {
                continue;
            }
            let text = std::fs::read_to_string(&path).unwrap();
            let code = text.split("#[cfg(test)]").next().unwrap_or("");
            for line in code.lines() {
                let line = line.split("//").next().unwrap_or("");
                let mut rest = line;
                while let Some(i) = rest.find("crate::") {
                    rest = &rest[i + 7..];
                    let name: String = rest
                        .chars()
                        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                        .collect();
                    if !name.is_empty() && name != module {
                        out.entry(module.clone())
                            .or_default()
                            .push((name, rel.display().to_string()));
                    }
                }
            }
        }
    }
    out
}

#[test]
fn every_module_uses_only_the_layers_before_it() {
    let layers = documented_layers();
    assert!(layers.len() > 10, "the list was read: {layers:?}");
    let rank = |m: &str| layers.iter().position(|l| l == m);
    let mut wrong = vec![];
    for (module, refs) in references() {
        let Some(mine) = rank(&module) else {
            // `explain` stands beside the layers, on `diag` alone.
            if module == "explain" {
                for (r, file) in &refs {
                    if r != "diag" {
                        wrong.push(format!("{file}: explain uses {r}"));
                    }
                }
                continue;
            }
            wrong.push(format!(
                "src/{module} is not in docs/architecture.md's layers"
            ));
            continue;
        };
        for (r, file) in refs {
            match rank(&r) {
                Some(theirs) if theirs < mine => {}
                _ => wrong.push(format!("{file}: {module} uses {r}, a layer above it")),
            }
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
}

#[test]
fn the_vm_drives_a_board_without_the_simulators_geometry() {
    let refs = references();
    for (r, file) in &refs["vm"] {
        assert!(
            !["world", "syntax", "repl", "plot"].contains(&r.as_str()),
            "{file} uses {r}"
        );
    }
    let text = std::fs::read_to_string(Path::new(ROOT).join("src/vm/mod.rs")).unwrap();
    assert!(
        !text.contains("compile::check"),
        "the VM reaches into the check"
    );
}
