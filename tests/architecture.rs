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

/// Where the block that opens at `open` (a `{`) in `text` ends: just past its `}`.
fn block_end(text: &str, open: usize) -> Option<usize> {
    let mut depth = 0;
    for (i, c) in text[open..].char_indices() {
        depth += match c {
            '{' => 1,
            '}' => -1,
            _ => 0,
        };
        if depth == 0 {
            return Some(open + i + 1);
        }
    }
    None
}

/// The source without comments (line and block) and `#[cfg(test)] mod … { … }` blocks.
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
        let end = block_end(after, open).unwrap_or(after.len());
        rest = &after[end..];
    }
    out.push_str(rest);
    while let Some(open) = out.find("/*") {
        let close = out[open..].find("*/").map_or(out.len(), |c| open + c + 2);
        out.replace_range(open..close, " ");
    }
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

/// The bodies of every `fn name` defined in `source` (comments and tests left out; a
/// declaration without a body has none).
fn bodies(source: &str, name: &str) -> Vec<String> {
    // Braces in char literals would unbalance the count.
    let code = code(source).replace("'{'", "' '").replace("'}'", "' '");
    let mut found = Vec::new();
    for (at, m) in code.match_indices(&format!("fn {name}")) {
        let after = &code[at + m.len()..];
        if !matches!(after.chars().next(), Some('(' | '<')) {
            continue;
        }
        let (Some(open), semi) = (after.find('{'), after.find(';')) else {
            continue;
        };
        if semi.is_some_and(|s| s < open) {
            continue;
        }
        if let Some(end) = block_end(after, open) {
            found.push(after[open..end].to_owned());
        }
    }
    found
}

/// Whether `body` calls a function or method named `name` (`name(`, `.name(`, `::name(`,
/// `name::<`).
fn calls(body: &str, name: &str) -> bool {
    body.match_indices(name).any(|(at, _)| {
        let before = body[..at].chars().next_back();
        let after = &body[at + name.len()..];
        let word_starts = !before.is_some_and(|c| c.is_alphanumeric() || c == '_');
        word_starts && (after.starts_with('(') || after.starts_with("::<"))
    })
}

/// One step of the sample's way: its depth in the list, its file and its function.
#[derive(Debug, Clone)]
struct Hop {
    depth: usize,
    file: String,
    function: String,
}

/// The steps of ARCHITECTURE.md's "One sample" list: each item's first `file.rs::function`,
/// its depth the item's indentation.
fn hops(text: &str) -> Vec<Hop> {
    let section = text
        .split("\n## ")
        .find(|s| s.starts_with("One sample"))
        .expect("ARCHITECTURE.md has a section \"One sample\"");
    section
        .lines()
        .filter_map(|line| {
            let item = line.trim_start();
            let depth = (line.len() - item.len()) / 2;
            let quoted = item.strip_prefix("- `")?;
            let (file, function) = quoted.split('`').next()?.split_once(".rs::")?;
            Some(Hop {
                depth,
                file: format!("{file}.rs"),
                function: function.to_owned(),
            })
        })
        .collect()
}

/// Every step whose caller (the step it is listed under) neither calls it nor is called by
/// it, as "caller → step".
fn broken_steps(hops: &[Hop], source: impl Fn(&str) -> String) -> Vec<String> {
    let mut broken = Vec::new();
    let mut stack: Vec<&Hop> = Vec::new();
    for hop in hops {
        while stack.last().is_some_and(|h| h.depth >= hop.depth) {
            stack.pop();
        }
        if let Some(caller) = stack.last() {
            let calls_it = bodies(&source(&caller.file), &caller.function)
                .iter()
                .any(|b| calls(b, &hop.function));
            let called_by = bodies(&source(&hop.file), &hop.function)
                .iter()
                .any(|b| calls(b, &caller.function));
            if !calls_it && !called_by {
                broken.push(format!(
                    "{}::{} → {}::{}",
                    caller.file, caller.function, hop.file, hop.function
                ));
            }
        }
        stack.push(hop);
    }
    broken
}

#[test]
fn each_step_of_the_samples_way_is_called_by_the_step_above_it() {
    let text = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let hops = hops(&text);
    assert!(
        hops.len() >= 30,
        "the sample's way has {} steps",
        hops.len()
    );
    let threads = hops.iter().filter(|h| h.depth == 0).count();
    assert_eq!(
        threads, 3,
        "the reader's, the processing and the robot thread's loops"
    );
    let source = |file: &str| {
        std::fs::read_to_string(root().join(file))
            .unwrap_or_else(|e| panic!("ARCHITECTURE.md names {file}: {e}"))
    };
    let broken = broken_steps(&hops, source);
    assert!(broken.is_empty(), "steps not called as listed: {broken:#?}");
}

#[test]
fn a_step_its_caller_does_not_call_is_found() {
    let text = "# Map\n\n## One sample\n\n- `a.rs::outer`\n  - `a.rs::inner`\n    - `b.rs::leaf`\n  \
                - `b.rs::stray`\n\n## Next\n";
    let hops = hops(text);
    assert_eq!(hops.len(), 4);
    let source = |file: &str| {
        match file {
            "a.rs" => "fn outer() { let x = inner(); }\nfn inner() -> u8 { b::leaf::<u8>() }\n",
            _ => "pub fn leaf<T>() -> T { todo!() }\nfn stray() { /* outer() */ let inner = 1; }\n",
        }
        .to_owned()
    };
    assert_eq!(broken_steps(&hops, source), ["a.rs::outer → b.rs::stray"]);
}

/// The rows of the markdown table whose header row starts with `header`: each row's cells.
fn table(text: &str, header: &str) -> Vec<Vec<String>> {
    let start = text
        .find(header)
        .unwrap_or_else(|| panic!("ARCHITECTURE.md has a table headed {header:?}"));
    text[start..]
        .lines()
        .skip(2)
        .take_while(|l| l.starts_with('|'))
        .map(|l| {
            l.trim_matches('|')
                .split(" | ")
                .map(|c| c.trim().to_owned())
                .collect()
        })
        .collect()
}

/// The names a cell quotes (`` `a`, `b/` ``), as written.
fn quoted(cell: &str) -> Vec<String> {
    cell.split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_owned)
        .collect()
}

/// What a cell of the imports column allows: `None` for "all", else the names it quotes
/// (and nothing for "none").
fn allowed(cell: &str) -> Option<BTreeSet<String>> {
    if cell == "all" {
        return None;
    }
    let names: BTreeSet<String> = quoted(cell).into_iter().collect();
    assert!(
        !names.is_empty() || cell == "none",
        "an imports cell neither quotes names nor says none or all: {cell:?}"
    );
    Some(names)
}

/// The workspace crates by the short names the layer table gives them.
const CRATES: [(&str, &str, &str); 6] = [
    ("protocol", "contingency-protocol", "contingency_protocol"),
    ("lsl", "contingency-lsl", "contingency_lsl"),
    ("model", "contingency-model", "contingency_model"),
    ("drivers", "contingency-drivers", "contingency_drivers"),
    ("hw-sim", "hw-sim", "hw_sim"),
    ("contingency", "contingency", "contingency"),
];

#[test]
fn each_crate_depends_only_on_the_crates_its_layer_names() {
    let text = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let rows = table(&text, "| crate | directory |");
    assert_eq!(
        rows.len(),
        CRATES.len(),
        "one row per crate of the workspace"
    );
    for row in rows {
        let name = quoted(&row[0]).remove(0);
        let dir = quoted(&row[1]).remove(0);
        let allowed = allowed(&row[3]).unwrap_or_default();
        let manifest = match dir.as_str() {
            "src/" => root().join("Cargo.toml"),
            dir => root().join(dir).join("Cargo.toml"),
        };
        let cargo: toml::Table = std::fs::read_to_string(&manifest).unwrap().parse().unwrap();
        let deps = cargo
            .get("dependencies")
            .and_then(toml::Value::as_table)
            .cloned()
            .unwrap_or_default();
        let mut used = 0;
        for (short, package, _) in CRATES {
            if deps.contains_key(package) {
                used += 1;
                assert!(
                    allowed.contains(short),
                    "{name} depends on {package}, which its layer's row does not name"
                );
            }
        }
        assert_eq!(used, allowed.len(), "{name}: its row names {allowed:?}");
    }
}

#[test]
fn each_module_of_src_imports_only_what_its_layer_names() {
    let text = std::fs::read_to_string(root().join("ARCHITECTURE.md")).unwrap();
    let rows = table(&text, "| module | its one job | imports |");
    // Each top-level module's row: its row-mates and what the row allows.
    let mut layer: BTreeMap<String, (BTreeSet<String>, Option<BTreeSet<String>>)> = BTreeMap::new();
    let mut utilities = BTreeSet::new();
    for (i, row) in rows.iter().enumerate() {
        let names: BTreeSet<String> = quoted(&row[0])
            .iter()
            .map(|n| {
                n.trim_end_matches(['/', '*'])
                    .trim_end_matches(".rs")
                    .to_owned()
            })
            .collect();
        if i == 0 {
            utilities = names.clone();
        }
        for name in &names {
            layer.insert(name.clone(), (names.clone(), allowed(&row[2])));
        }
    }
    let src = root().join("src");
    let modules = modules(&src);
    let top_of: BTreeMap<PathBuf, String> = modules
        .iter()
        .filter_map(|(m, f)| Some((f.clone(), m.first()?.clone())))
        .collect();
    for top in top_of.values() {
        assert!(
            layer.contains_key(top),
            "src/{top} has no row in the layer table"
        );
    }
    for (file, targets) in graph(&src) {
        let Some(top) = top_of.get(&file) else {
            continue;
        };
        let (mates, allowed) = &layer[top];
        let Some(allowed) = allowed else {
            continue;
        };
        let code = code(&std::fs::read_to_string(&file).unwrap());
        let crates = CRATES
            .iter()
            .filter(|(short, _, path)| *short != "contingency" && calls_crate(&code, path))
            .map(|(short, _, _)| (*short).to_owned());
        let modules = targets.iter().filter_map(|t| top_of.get(t).cloned());
        for used in crates.chain(modules) {
            let permitted =
                mates.contains(&used) || utilities.contains(&used) || allowed.contains(&used);
            assert!(
                permitted,
                "{} imports {used}, which the row of src/{top} does not name",
                file.display()
            );
        }
    }
}

/// Whether `code` names the crate whose paths begin `path::` (not a longer name's).
fn calls_crate(code: &str, path: &str) -> bool {
    code.match_indices(&format!("{path}::")).any(|(at, _)| {
        let before = code[..at].chars().next_back();
        !before.is_some_and(|c| c.is_alphanumeric() || c == '_')
    })
}
