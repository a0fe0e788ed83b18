//! The crate's layers point one way (docs/ARCHITECTURE.md): each top-level module imports only
//! the layers below its own, read from the source (`crate::NAME` paths outside comments and
//! test code). The planning core knows nothing of the twin, the scene, the cell or the
//! maneuver; the cell trait's module knows nothing of the twin, which implements it from `sim`.
//!
//! The rules, as the test reads them: every `crate::NAME` a file of module M names is M itself
//! or a module of M's layer or one below; no chain of imports leads back to where it started.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The layers, bottom first; a module may import its own layer's (the core's modules each
/// other) and those below.
const LAYERS: &[&[&str]] = &[
    &["files"],
    &[
        "optics", "cad", "surface", "geodesic", "plan", "vision", "robot", "rmi",
    ],
    &["cell"],
    &["maneuver"],
    &["scene"],
    &["sim"],
    &["author"],
    &["record"],
    &["sweep"],
    &["report"],
    &["console"],
    &["cli"],
];

fn layer(module: &str) -> Option<usize> {
    LAYERS.iter().position(|l| l.contains(&module))
}

fn src() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src")
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The source without comments, string literals and test-only items (each item after a
/// `#[cfg(test)]`: to the end of its braces, or of its line for `mod tests;`).
fn code(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut rest = text;
    while !rest.is_empty() {
        if let Some(after) = rest.strip_prefix("//") {
            rest = after.find('\n').map_or("", |n| &after[n..]);
        } else if let Some(after) = rest.strip_prefix("/*") {
            rest = after.find("*/").map_or("", |n| &after[n + 2..]);
        } else if let Some(after) = rest.strip_prefix('"') {
            // A string literal, skipped whole (escaped quotes kept inside).
            let mut end = 0;
            let bytes = after.as_bytes();
            while end < bytes.len() && bytes[end] != b'"' {
                end += if bytes[end] == b'\\' { 2 } else { 1 };
            }
            rest = after.get(end + 1..).unwrap_or("");
        } else {
            let c = rest.chars().next().unwrap();
            out.push(c);
            rest = &rest[c.len_utf8()..];
        }
    }
    without_test_items(&out)
}

/// `code` without the items that follow `#[cfg(test)]`.
fn without_test_items(code: &str) -> String {
    let mut out = String::with_capacity(code.len());
    let mut rest = code;
    while let Some(at) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..at]);
        let item = &rest[at + "#[cfg(test)]".len()..];
        let brace = item.find('{');
        let semicolon = item.find(';');
        rest = match (brace, semicolon) {
            (Some(b), Some(s)) if s < b => &item[s + 1..],
            (Some(b), _) => {
                let mut depth = 0usize;
                let mut end = item.len();
                for (i, c) in item[b..].char_indices() {
                    match c {
                        '{' => depth += 1,
                        '}' => {
                            depth -= 1;
                            if depth == 0 {
                                end = b + i + 1;
                                break;
                            }
                        }
                        _ => {}
                    }
                }
                &item[end..]
            }
            (None, Some(s)) => &item[s + 1..],
            (None, None) => "",
        };
    }
    out.push_str(rest);
    out
}

/// The top-level modules a piece of code names through `crate::`.
fn imported(code: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    let mut rest = code;
    while let Some(at) = rest.find("crate::") {
        rest = &rest[at + "crate::".len()..];
        if let Some(group) = rest.strip_prefix('{') {
            // `use crate::{a::b, c};`: each first segment of the group.
            let end = group.find("};").unwrap_or(group.len());
            let mut depth = 0;
            let mut start = true;
            let mut name = String::new();
            for c in group[..end].chars() {
                match c {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        if !name.is_empty() {
                            out.insert(std::mem::take(&mut name));
                        }
                        start = true;
                    }
                    c if start && (c.is_ascii_alphanumeric() || c == '_') => name.push(c),
                    _ if start && !name.is_empty() => {
                        out.insert(std::mem::take(&mut name));
                        start = false;
                    }
                    _ => {}
                }
            }
            if !name.is_empty() {
                out.insert(name);
            }
        } else {
            let name: String = rest
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                .collect();
            out.insert(name);
        }
    }
    out
}

#[test]
fn the_layers_point_one_way() {
    let root = src();
    let mut files = Vec::new();
    rust_files(&root, &mut files);
    files.sort();
    let mut upward: BTreeSet<(String, String, String)> = BTreeSet::new();
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for file in &files {
        let relative = file.strip_prefix(&root).unwrap();
        let name = relative.to_string_lossy().replace('\\', "/");
        // Test-only files (declared `#[cfg(test)] mod tests;`).
        if name.ends_with("/tests.rs") || name == "lib.rs" || name == "main.rs" {
            continue;
        }
        let module = name
            .split('/')
            .next()
            .unwrap()
            .trim_end_matches(".rs")
            .to_string();
        let Some(own) = layer(&module) else {
            panic!("src/{name}: its module `{module}` is in no layer of LAYERS: add it");
        };
        let text = std::fs::read_to_string(file).unwrap();
        for other in imported(&code(&text)) {
            if other == module {
                continue;
            }
            let Some(theirs) = layer(&other) else {
                continue;
            };
            edges
                .entry(module.clone())
                .or_default()
                .insert(other.clone());
            if theirs > own {
                upward.insert((module.clone(), other, name.clone()));
            }
        }
    }
    assert!(
        upward.is_empty(),
        "imports that point up a layer (module, imports, file): {upward:?}; the layers, bottom first: {LAYERS:?}"
    );
    // Within a layer (the core's modules import each other) no circle either: no module
    // reaches itself through a chain of imports.
    for start in edges.keys() {
        let mut stack: Vec<String> = vec![start.clone()];
        let mut seen: BTreeSet<String> = BTreeSet::new();
        while let Some(at) = stack.pop() {
            for next in edges.get(&at).into_iter().flatten() {
                assert!(
                    next != start,
                    "`{start}` imports itself through `{at}`: a circle of modules"
                );
                if seen.insert(next.clone()) {
                    stack.push(next.clone());
                }
            }
        }
    }
    // The rules the layers stand for, spelled out.
    let core = [
        "optics", "cad", "surface", "geodesic", "plan", "vision", "robot",
    ];
    for module in core {
        for above in ["scene", "cell", "sim", "maneuver"] {
            assert!(
                !edges.get(module).is_some_and(|e| e.contains(above)),
                "the planning core's `{module}` imports `{above}`"
            );
        }
    }
    for above in ["sim", "scene", "maneuver"] {
        assert!(
            !edges.get("cell").is_some_and(|e| e.contains(above)),
            "`cell` imports `{above}`: the trait's module must not know the twin"
        );
    }
}

#[test]
fn imports_are_read_as_the_compiler_reads_them() {
    let text = "use crate::a::B; // crate::commented\n/* crate::block */\nuse crate::{c::D, e, f::{G, h::I}};\nlet s = \"crate::string\";\nx = crate::j::k();\n#[cfg(test)]\nmod tests { use crate::test_only; fn f() { crate::deep(); } }\n#[cfg(test)]\nmod more;\nuse crate::after_tests::X;";
    let found: Vec<String> = imported(&code(text)).into_iter().collect();
    assert_eq!(found, ["a", "after_tests", "c", "e", "f", "j"]);
}

/// `cli` is a thin edge: each command in its own file, no command file naming another (what
/// two commands share lives in a file of its own: the run's arguments, the real cell's).
#[test]
fn no_command_imports_another() {
    const SHARED: [&str; 2] = ["run_args", "cell_args"];
    let dir = src().join("cli");
    let mut files = Vec::new();
    rust_files(&dir, &mut files);
    let commands: BTreeSet<String> = files
        .iter()
        .filter_map(|f| f.file_stem().map(|s| s.to_string_lossy().to_string()))
        .filter(|name| name != "mod" && !SHARED.contains(&name.as_str()))
        .collect();
    let mut crossings = Vec::new();
    for file in &files {
        let own = file.file_stem().unwrap().to_string_lossy().to_string();
        if own == "mod" {
            continue;
        }
        let text = code(&std::fs::read_to_string(file).unwrap());
        let mut named = BTreeSet::new();
        for prefix in ["super::", "crate::cli::"] {
            for (at, _) in text.match_indices(prefix) {
                let after = &text[at + prefix.len()..];
                if let Some(group) = after.strip_prefix('{') {
                    let group = group.split('}').next().unwrap_or("");
                    named.extend(
                        group
                            .split(',')
                            .map(|item| item.trim().split("::").next().unwrap_or("").to_string()),
                    );
                } else {
                    named.insert(
                        after
                            .chars()
                            .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                            .collect::<String>(),
                    );
                }
            }
        }
        for other in named {
            if other != own && commands.contains(&other) {
                crossings.push(format!("cli/{own}.rs names cli::{other}"));
            }
        }
    }
    assert!(crossings.is_empty(), "{crossings:?}");
}
