//! The crate's layers point one way (docs/ARCHITECTURE.md): each top-level module imports only
//! the layers below its own, read from the source (`crate::NAME` paths outside comments and
//! test code). The planning core knows nothing of the twin, the scene, the cell or the
//! maneuver; the cell trait's module knows nothing of the twin, which implements it from `sim`.
//!
//! The imports that still point up are listed in [`UPWARD_DEBT`], each by file: one that
//! appears anywhere else fails the test, and one that is gone must leave the list (the test
//! says so), so that the list only shrinks.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The layers, bottom first; a module may import its own layer's (the core's modules each
/// other) and those below.
const LAYERS: &[&[&str]] = &[
    &["files"],
    &[
        "cad", "surface", "geodesic", "plan", "vision", "robot", "rmi",
    ],
    &["cell"],
    &["maneuver"],
    &["scene"],
    &["sim"],
    &["record"],
    &["sweep"],
    &["report"],
    &["console"],
    &["cli"],
];

/// Imports that point up a layer, by the file that makes them (module, imported module, file
/// under `src/`): what is left of the knot between `scene` and `sim`. The scene's cameras hold
/// the renderer's `Lens` and `Sensor` (and validation projects with its `PinholeCamera`), and
/// `scene::author` and `scene::operator` (new-scene, the simulated operator's clicks) raycast
/// the twin's `World`.
const UPWARD_DEBT: &[(&str, &str, &str)] = &[
    ("scene", "sim", "scene/author.rs"),
    ("scene", "sim", "scene/author/place.rs"),
    ("scene", "sim", "scene/mod.rs"),
    ("scene", "sim", "scene/operator.rs"),
    ("scene", "sim", "scene/realism.rs"),
    ("scene", "sim", "scene/validate.rs"),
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

/// The source without comments and without its test module (everything from the first
/// `#[cfg(test)]`).
fn code(text: &str) -> String {
    let text = match text.find("#[cfg(test)]") {
        Some(at) => &text[..at],
        None => text,
    };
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
    let debt: BTreeSet<(String, String, String)> = UPWARD_DEBT
        .iter()
        .map(|(a, b, f)| (a.to_string(), b.to_string(), f.to_string()))
        .collect();
    let new: Vec<_> = upward.difference(&debt).collect();
    let paid: Vec<_> = debt.difference(&upward).collect();
    assert!(
        new.is_empty(),
        "imports that point up a layer (module, imports, file): {new:?}; the layers, bottom first: {LAYERS:?}"
    );
    assert!(
        paid.is_empty(),
        "these imports are gone: take them off UPWARD_DEBT: {paid:?}"
    );
    // Within a layer (the core's modules import each other) no circle either: every module
    // reaches itself through no chain of imports, the debt left aside.
    let debt_edges: BTreeSet<(String, String)> = debt
        .iter()
        .map(|(a, b, _)| (a.clone(), b.clone()))
        .collect();
    for start in edges.keys() {
        let mut stack: Vec<String> = vec![start.clone()];
        let mut seen: BTreeSet<String> = BTreeSet::new();
        while let Some(at) = stack.pop() {
            for next in edges.get(&at).into_iter().flatten() {
                if debt_edges.contains(&(at.clone(), next.clone())) {
                    continue;
                }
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
    let core = ["cad", "surface", "geodesic", "plan", "vision", "robot"];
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
    let text = "use crate::a::B; // crate::commented\n/* crate::block */\nuse crate::{c::D, e, f::{G, h::I}};\nlet s = \"crate::string\";\nx = crate::j::k();\n#[cfg(test)]\nmod tests { use crate::test_only; }";
    let found: Vec<String> = imported(&code(text)).into_iter().collect();
    assert_eq!(found, ["a", "c", "e", "f", "j"]);
}
