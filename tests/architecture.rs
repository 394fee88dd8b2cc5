//! ARCHITECTURE.md stays true: every `file::function` hop it names exists, the session
//! names none of its observers, and no file-level import circle runs through any crate's
//! sources (a file that imports another which, by any way round, imports it back).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn every_hop_architecture_md_names_exists() {
    let text = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let hops: Vec<(&str, &str)> = text
        .split('`')
        .skip(1)
        .step_by(2)
        .filter_map(|quoted| quoted.split_once(".rs::"))
        .collect();
    assert!(
        hops.len() >= 20,
        "the sample's path names {} hops",
        hops.len()
    );
    for (file, function) in hops {
        let path = root().join(format!("{file}.rs"));
        let source = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("ARCHITECTURE.md names {}: {e}", path.display()));
        let defined = source
            .match_indices(&format!("fn {function}"))
            .any(|(at, m)| {
                let next = source[at + m.len()..].chars().next();
                matches!(next, Some('(' | '<'))
            });
        assert!(
            defined,
            "ARCHITECTURE.md names {file}.rs::{function}, which is not there"
        );
    }
}

/// The module path of each `.rs` file under `src` (`a/b.rs` and `a/b/mod.rs` are `a::b`).
fn modules(src: &Path) -> BTreeMap<Vec<String>, PathBuf> {
    let mut found = BTreeMap::new();
    let mut dirs = vec![src.to_owned()];
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                dirs.push(path);
            } else if path.extension().is_some_and(|e| e == "rs") {
                let rel = path.strip_prefix(src).unwrap().with_extension("");
                let mut parts: Vec<String> = rel
                    .components()
                    .map(|c| c.as_os_str().to_string_lossy().into_owned())
                    .collect();
                if matches!(
                    parts.last().map(String::as_str),
                    Some("mod" | "lib" | "main")
                ) {
                    parts.pop();
                }
                found.insert(parts, path);
            }
        }
    }
    found
}

/// The source without comments and `#[cfg(test)] mod … { … }` blocks.
fn code(source: &str) -> String {
    let mut out = String::new();
    let mut rest = source;
    while let Some(at) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..at]);
        let after = &rest[at..];
        let open = after.find('{').unwrap_or(after.len());
        let is_mod = after[..open].contains("mod ");
        if !is_mod {
            out.push_str("#[cfg(test)]");
            rest = &after["#[cfg(test)]".len()..];
            continue;
        }
        let mut depth = 0;
        let mut end = after.len();
        for (i, c) in after[open..].char_indices() {
            depth += match c {
                '{' => 1,
                '}' => -1,
                _ => 0,
            };
            if depth == 0 {
                end = open + i + 1;
                break;
            }
        }
        rest = &after[end..];
    }
    out.push_str(rest);
    out.lines()
        .map(|line| line.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// Every path a file's code names from `crate`, `super` or `self`: `use` trees expanded.
fn paths(code: &str) -> Vec<Vec<String>> {
    let mut found = Vec::new();
    for (at, _) in code.match_indices("use ") {
        // A `use` item, not a word that ends in "use" (`pause `, `because `).
        let before = code[..at].chars().next_back();
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        let tree = &code[at + 4..];
        let end = tree.find(';').unwrap_or(tree.len());
        expand(&tree[..end], &mut Vec::new(), &mut found);
    }
    let words: Vec<&str> = code
        .split(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
        .collect();
    for word in words {
        if word.starts_with("crate::") || word.starts_with("super::") {
            found.push(word.split("::").map(str::to_owned).collect());
        }
    }
    found
        .into_iter()
        .filter(|p| {
            matches!(
                p.first().map(String::as_str),
                Some("crate" | "super" | "self")
            )
        })
        .collect()
}

/// The paths of one `use` tree (`a::{b, c::{d, e}}`), each prefixed by `prefix`.
fn expand(tree: &str, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    let tree = tree.trim();
    let Some(open) = tree.find('{') else {
        let path = tree.split(" as ").next().unwrap_or("").trim();
        let mut whole = prefix.clone();
        whole.extend(
            path.split("::")
                .map(str::trim)
                .filter(|p| !p.is_empty() && *p != "*")
                .map(str::to_owned),
        );
        out.push(whole);
        return;
    };
    let head: Vec<String> = tree[..open]
        .split("::")
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .map(str::to_owned)
        .collect();
    let close = tree.rfind('}').filter(|c| *c > open).unwrap_or(tree.len());
    let inner = &tree[open + 1..close];
    let depth = prefix.len();
    prefix.extend(head);
    let (mut level, mut start) = (0, 0);
    for (i, c) in inner.char_indices() {
        match c {
            '{' => level += 1,
            '}' => level -= 1,
            ',' if level == 0 => {
                expand_item(&inner[start..i], prefix, out);
                start = i + 1;
            }
            _ => {}
        }
    }
    expand_item(&inner[start..], prefix, out);
    prefix.truncate(depth);
}

fn expand_item(item: &str, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match item.trim() {
        "" => {}
        "self" => out.push(prefix.clone()),
        item => expand(item, prefix, out),
    }
}

/// The file-level import graph of the crate whose sources are under `src`.
fn graph(src: &Path) -> BTreeMap<PathBuf, BTreeSet<PathBuf>> {
    let modules = modules(src);
    let mut edges = BTreeMap::new();
    for (module, file) in &modules {
        let code = code(&std::fs::read_to_string(file).unwrap());
        let mut targets = BTreeSet::new();
        for path in paths(&code) {
            let mut at: Vec<String> = match path[0].as_str() {
                "crate" => Vec::new(),
                _ => module.clone(),
            };
            let mut rest = &path[1..];
            if path[0] == "super" {
                at.pop();
                while rest.first().is_some_and(|p| p == "super") {
                    at.pop();
                    rest = &rest[1..];
                }
            }
            at.extend(rest.iter().cloned());
            let target = (1..=at.len())
                .rev()
                .find_map(|n| modules.get(&at[..n]))
                .filter(|t| *t != file && !t.ends_with("lib.rs") && !t.ends_with("main.rs"));
            if let Some(t) = target {
                targets.insert(t.clone());
            }
        }
        edges.insert(file.clone(), targets);
    }
    edges
}

/// A circle of files, if there is one.
fn circle(edges: &BTreeMap<PathBuf, BTreeSet<PathBuf>>) -> Option<Vec<PathBuf>> {
    // 0 unvisited, 1 on the path, 2 done.
    let mut state: BTreeMap<&PathBuf, u8> = BTreeMap::new();
    fn visit<'a>(
        at: &'a PathBuf,
        edges: &'a BTreeMap<PathBuf, BTreeSet<PathBuf>>,
        state: &mut BTreeMap<&'a PathBuf, u8>,
        path: &mut Vec<&'a PathBuf>,
    ) -> Option<Vec<PathBuf>> {
        state.insert(at, 1);
        path.push(at);
        for next in edges.get(at).into_iter().flatten() {
            match state.get(next).copied().unwrap_or(0) {
                1 => {
                    let from = path.iter().position(|p| *p == next).unwrap_or(0);
                    return Some(path[from..].iter().map(|p| (*p).clone()).collect());
                }
                0 => {
                    if let Some(c) = visit(next, edges, state, path) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        path.pop();
        state.insert(at, 2);
        None
    }
    for file in edges.keys() {
        if state.get(file).copied().unwrap_or(0) == 0
            && let Some(c) = visit(file, edges, &mut state, &mut Vec::new())
        {
            return Some(c);
        }
    }
    None
}

#[test]
fn no_file_imports_itself_round_a_circle() {
    for crate_src in [
        "src",
        "drivers/src",
        "model/src",
        "protocol/src",
        "hw-sim/src",
        "lsl/src",
    ] {
        let edges = graph(&root().join(crate_src));
        assert!(edges.len() >= 3, "{crate_src}: {} files", edges.len());
        if let Some(c) = circle(&edges) {
            let names: Vec<String> = c.iter().map(|p| p.display().to_string()).collect();
            panic!("{crate_src}: an import circle: {}", names.join(" → "));
        }
    }
}

#[test]
fn the_circle_finder_finds_a_circle() {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("architecture-circle");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("a")).unwrap();
    std::fs::write(dir.join("lib.rs"), "pub mod a;\npub mod b;\n").unwrap();
    std::fs::write(
        dir.join("a/mod.rs"),
        "pub mod c;\nuse crate::b::{X, y::{Z}};\n",
    )
    .unwrap();
    std::fs::write(dir.join("a/c.rs"), "pub struct W;\n").unwrap();
    std::fs::write(dir.join("b.rs"), "fn f() { let _ = super::a::c::W; }\n").unwrap();
    assert!(
        circle(&graph(&dir)).is_none(),
        "b uses a/c, a uses b: no circle"
    );
    std::fs::write(dir.join("a/c.rs"), "use super::super::b::X;\n").unwrap();
    let found = circle(&graph(&dir)).expect("b → a/c → b");
    assert_eq!(found.len(), 2, "{found:?}");
}

#[test]
fn the_session_knows_nothing_of_its_observers() {
    let mut dirs = vec![root().join("src/session")];
    let mut files = 0;
    while let Some(dir) = dirs.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                dirs.push(path);
                continue;
            }
            let source = std::fs::read_to_string(&path).unwrap();
            for observer in ["crate::dashboard", "crate::markers"] {
                assert!(
                    !source.contains(observer),
                    "{} names {observer}",
                    path.display()
                );
            }
            files += 1;
        }
    }
    assert!(files > 20, "{files} files under src/session");
}
