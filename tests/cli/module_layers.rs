//! The house's arrows point one way: the `crate::…` and `super::…` paths in the code of every
//! module (comments left out) form no cycle between the top-level modules, nor (unit tests left
//! out) between the files of one folder; and the algorithm rooms stay pure (no iceoryx2, Rerun,
//! file system, clock or global randomness).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use super::support::repo;

/// Every `.rs` file under `dir`, sorted.
fn sources(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).expect("read src").flatten() {
            let p = entry.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.extension().is_some_and(|e| e == "rs") {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// The code of a file without its comments (line comments and doc comments; string contents are
/// kept, which no module path hides in).
fn code(text: &str) -> String {
    text.lines()
        .map(|l| match l.find("//") {
            Some(i) if !l[..i].contains('"') => &l[..i],
            _ => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// The module path of a file under `src/` (`dmoc/on_group/mod.rs` → [dmoc, on_group]).
fn module_of(rel: &Path) -> Vec<String> {
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().into_owned())
        .collect();
    let last = parts.pop().expect("a file name");
    let stem = last.trim_end_matches(".rs");
    if stem != "mod" && stem != "lib" && stem != "main" {
        parts.push(stem.to_string());
    }
    parts
}

/// The module paths named in `code`: every `crate::a::b…` and, for a file of module `here`,
/// every `super::…` resolved against it. Paths are cut to their identifiers.
fn named_paths(code: &str, here: &[String]) -> Vec<(Vec<String>, usize)> {
    let mut out = Vec::new();
    let bytes = code.as_bytes();
    let ident = |c: u8| c.is_ascii_alphanumeric() || c == b'_';
    for (start, _) in code
        .match_indices("crate::")
        .chain(code.match_indices("super::"))
    {
        if start > 0 && (ident(bytes[start - 1]) || bytes[start - 1] == b':') {
            continue;
        }
        let line = code[..start].matches('\n').count() + 1;
        let mut segments: Vec<String> = Vec::new();
        let mut rest = &code[start..];
        loop {
            let end = rest.find(|c: char| !c.is_alphanumeric() && c != '_');
            let Some(end) = end else { break };
            segments.push(rest[..end].to_string());
            if !rest[end..].starts_with("::") {
                break;
            }
            rest = &rest[end + 2..];
            if !rest.starts_with(|c: char| c.is_alphabetic() || c == '_') {
                break;
            }
        }
        let mut path: Vec<String> = if segments[0] == "crate" {
            Vec::new()
        } else {
            // `here` is the file's module (a `mod.rs` is its folder's): `super` is its parent.
            let mut p = here.to_vec();
            p.pop();
            p
        };
        let mut iter = segments.iter().skip(1).peekable();
        if segments[0] == "super" {
            while iter.peek().is_some_and(|s| *s == "super") {
                path.pop();
                iter.next();
            }
        }
        path.extend(iter.cloned());
        out.push((path, line));
    }
    out
}

struct Edge {
    from: String,
    to: String,
    at: String,
}

/// A cycle of `edges` (as its nodes in order), if there is one.
fn find_cycle(edges: &[Edge]) -> Option<Vec<String>> {
    let mut graph: BTreeMap<&str, BTreeSet<&str>> = BTreeMap::new();
    for e in edges {
        graph.entry(&e.from).or_default().insert(&e.to);
    }
    // Depth-first search with colours; the grey stack is the current path.
    fn visit<'a>(
        node: &'a str,
        graph: &BTreeMap<&'a str, BTreeSet<&'a str>>,
        colour: &mut BTreeMap<&'a str, u8>,
        stack: &mut Vec<&'a str>,
    ) -> Option<Vec<String>> {
        colour.insert(node, 1);
        stack.push(node);
        for &next in graph.get(node).into_iter().flatten() {
            match colour.get(next).copied().unwrap_or(0) {
                1 => {
                    let from = stack.iter().position(|&n| n == next).expect("on the stack");
                    let mut cycle: Vec<String> =
                        stack[from..].iter().map(|s| s.to_string()).collect();
                    cycle.push(next.to_string());
                    return Some(cycle);
                }
                0 => {
                    if let Some(c) = visit(next, graph, colour, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        colour.insert(node, 2);
        None
    }
    let mut colour = BTreeMap::new();
    let nodes: Vec<&str> = graph.keys().copied().collect();
    for node in nodes {
        if colour.get(node).copied().unwrap_or(0) == 0 {
            let mut stack = Vec::new();
            if let Some(c) = visit(node, &graph, &mut colour, &mut stack) {
                return Some(c);
            }
        }
    }
    None
}

/// Where each edge of a cycle is made, for the failure message.
fn explain(cycle: &[String], edges: &[Edge]) -> String {
    cycle
        .windows(2)
        .map(|w| {
            let at: Vec<&str> = edges
                .iter()
                .filter(|e| e.from == w[0] && e.to == w[1])
                .map(|e| e.at.as_str())
                .take(3)
                .collect();
            format!("{} → {} (at {})", w[0], w[1], at.join(", "))
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// The edges between top-level modules and, per folder, between the modules of its files.
fn module_edges() -> (Vec<Edge>, BTreeMap<String, Vec<Edge>>) {
    let src = repo().join("src");
    let mut top = Vec::new();
    let mut inner: BTreeMap<String, Vec<Edge>> = BTreeMap::new();
    for file in sources(&src) {
        let rel = file.strip_prefix(&src).expect("under src");
        let here = module_of(rel);
        // The binary's commands (`main.rs`, `cli/`) and the crate root sit above every module.
        if here.is_empty() || here[0] == "cli" {
            continue;
        }
        let text = code(&std::fs::read_to_string(&file).expect("read a source"));
        // Unit tests may use a sibling of the module they test; between top-level modules,
        // tests count like any code.
        let tests_from = text.find("#[cfg(test)]").unwrap_or(text.len());
        let tests_line = text[..tests_from].matches('\n').count() + 1;
        for (path, line) in named_paths(&text, &here) {
            let at = format!("src/{}:{line}", rel.display());
            let Some(target) = path.first() else { continue };
            if *target != here[0] {
                top.push(Edge {
                    from: here[0].clone(),
                    to: target.clone(),
                    at,
                });
                continue;
            }
            if line >= tests_line {
                continue;
            }
            // Inside one folder: the first level below the common parent of the two modules.
            if here.len() >= 2 && path.len() >= 2 {
                let common = here.iter().zip(&path).take_while(|(a, b)| a == b).count();
                if common >= 1 && common < here.len() && common < path.len() {
                    let folder = here[..common].join("::");
                    inner.entry(folder).or_default().push(Edge {
                        from: here[common].clone(),
                        to: path[common].clone(),
                        at,
                    });
                }
            }
        }
    }
    // Only paths that name modules count: a name in a folder that is no file (a type re-exported
    // by `mod.rs`) is the folder's own.
    let modules: BTreeSet<String> = sources(&src)
        .iter()
        .map(|f| module_of(f.strip_prefix(&src).expect("under src")).join("::"))
        .collect();
    top.retain(|e| modules.contains(&e.to));
    for (folder, edges) in inner.iter_mut() {
        edges.retain(|e| modules.contains(&format!("{folder}::{}", e.to)));
    }
    (top, inner)
}

#[test]
fn top_level_modules_import_one_way() {
    let (top, _) = module_edges();
    assert!(
        top.iter()
            .any(|e| e.from == "executive" && e.to == "navigate"),
        "the scan sees the imports"
    );
    if let Some(cycle) = find_cycle(&top) {
        panic!(
            "the top-level modules import each other in a circle: {}",
            explain(&cycle, &top)
        );
    }
}

#[test]
fn the_files_of_a_folder_import_one_way() {
    let (_, inner) = module_edges();
    assert!(inner.contains_key("ltl"), "the scan sees the folders");
    let circles: Vec<String> = inner
        .iter()
        .filter_map(|(folder, edges)| {
            find_cycle(edges).map(|c| format!("in {folder}/: {}", explain(&c, edges)))
        })
        .collect();
    assert!(circles.is_empty(), "{}", circles.join("\n"));
}

#[test]
fn the_algorithm_rooms_are_pure() {
    let src = repo().join("src");
    let rooms = [
        "ltl",
        "world",
        "plan",
        "path",
        "trajectory",
        "optim",
        "dmoc",
        "dynamics",
        "geometry",
        "vision",
        "sensing",
        "mf_bug2",
        "servo",
        "leg",
        "seed",
    ];
    let forbidden = [
        "iceoryx2",
        "rerun",
        "std::fs",
        "File::",
        "Instant",
        "SystemTime",
        "thread_rng",
        "rand::rng(",
        "from_entropy",
        "from_os_rng",
    ];
    let mut found = Vec::new();
    for file in sources(&src) {
        let rel = file.strip_prefix(&src).expect("under src");
        let module = module_of(rel);
        if !module.first().is_some_and(|m| rooms.contains(&m.as_str())) {
            continue;
        }
        let text = std::fs::read_to_string(&file).expect("read a source");
        // Unit tests may read files and time themselves: only the code above them counts.
        let code = code(&text);
        let code = code.split("#[cfg(test)]").next().unwrap_or("");
        for word in forbidden {
            if let Some(i) = code.find(word) {
                let line = code[..i].matches('\n').count() + 1;
                found.push(format!("src/{}:{line}: {word}", rel.display()));
            }
        }
    }
    assert!(found.is_empty(), "I/O in a pure module: {found:#?}");
}

#[test]
fn a_cycle_is_found_and_named() {
    let edge = |from: &str, to: &str| Edge {
        from: from.into(),
        to: to.into(),
        at: format!("{from}.rs:1"),
    };
    let edges = [
        edge("a", "b"),
        edge("b", "c"),
        edge("c", "a"),
        edge("c", "d"),
    ];
    let cycle = find_cycle(&edges).expect("a cycle");
    assert_eq!(cycle, ["a", "b", "c", "a"]);
    assert_eq!(
        explain(&cycle, &edges),
        "a → b (at a.rs:1); b → c (at b.rs:1); c → a (at c.rs:1)"
    );
    assert!(find_cycle(&[edge("a", "b"), edge("b", "c"), edge("a", "c")]).is_none());
    // `super::` resolves against the file's module: a file's folder, a `mod.rs`'s parent folder.
    let here = vec!["dmoc".to_string(), "segment".to_string()];
    let paths = named_paths("use super::settings::X;", &here);
    assert_eq!(paths[0].0, ["dmoc", "settings", "X"]);
    let here = vec!["dmoc".to_string(), "on_group".to_string()];
    let paths = named_paths("use super::super::optim;", &here);
    assert_eq!(paths[0].0, ["optim"]);
}
