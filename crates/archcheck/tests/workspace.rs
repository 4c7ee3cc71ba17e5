//! The workspace's module cycles against the list of those known (`known-cycles.txt`): a new
//! cycle, or a known one that grew, fails; so does a listed cycle that no longer exists, so the
//! list only ever shrinks towards issue 49's "zero module cycles".

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use egomocap_archcheck::{display, ModuleGraph};

/// The crates of the workspace: every `crates/*` folder with a `src/lib.rs` or `src/main.rs`.
fn crate_roots(crates: &Path) -> Vec<(String, PathBuf)> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(crates).unwrap() {
        let dir = entry.unwrap().path();
        for root in ["src/lib.rs", "src/main.rs"] {
            let file = dir.join(root);
            if file.is_file() {
                let name = dir.file_name().unwrap().to_string_lossy().into_owned();
                out.push((name, file));
            }
        }
    }
    out.sort();
    out
}

/// `known-cycles.txt`: one cycle a line, `crate: module, module, …` (the crate's folder under
/// crates/); `#` starts a comment.
fn known_cycles(text: &str) -> Vec<(String, BTreeSet<String>)> {
    text.lines()
        .enumerate()
        .filter_map(|(i, line)| {
            let line = line.split('#').next().unwrap().trim();
            if line.is_empty() {
                return None;
            }
            let (krate, modules) = line.split_once(':').unwrap_or_else(|| {
                panic!("known-cycles.txt line {}: expected `crate: a, b`", i + 1)
            });
            let modules: BTreeSet<String> =
                modules.split(',').map(|m| m.trim().to_string()).collect();
            Some((krate.trim().to_string(), modules))
        })
        .collect()
}

#[test]
fn no_module_cycle_beyond_the_known_ones() {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    let known = known_cycles(&std::fs::read_to_string(here.join("known-cycles.txt")).unwrap());
    let roots = crate_roots(&here.join(".."));
    assert!(roots.len() >= 10, "found only {} crates", roots.len());

    let mut problems = Vec::new();
    let mut matched = vec![false; known.len()];
    for (krate, root) in &roots {
        let graph = ModuleGraph::from_root(root).unwrap_or_else(|e| panic!("{e}"));
        for cycle in graph.cycles() {
            let cycle: BTreeSet<String> = cycle.iter().map(|m| display(m)).collect();
            let listed = known
                .iter()
                .position(|(k, c)| k == krate && c.is_superset(&cycle));
            match listed {
                Some(i) if known[i].1 == cycle => matched[i] = true,
                Some(i) => {
                    matched[i] = true;
                    problems.push(format!(
                        "{krate}: the known cycle {:?} is now {:?}: write the smaller one into known-cycles.txt",
                        known[i].1, cycle
                    ));
                }
                None => problems.push(format!(
                    "{krate}: new module cycle {cycle:?} (edges: `ModuleGraph::edges`); break it"
                )),
            }
        }
    }
    for (i, (krate, cycle)) in known.iter().enumerate() {
        if !matched[i] {
            problems.push(format!(
                "{krate}: the known cycle {cycle:?} is gone: remove it from known-cycles.txt"
            ));
        }
    }
    assert!(problems.is_empty(), "\n{}", problems.join("\n"));
}

/// Issue 49: the binary's command modules only parse, call the libraries and print; what two
/// of them share lives in the binary's leaf modules, so no command module names another (nor
/// `commands` itself, which dispatches to them).
#[test]
fn no_command_module_of_the_binary_names_another() {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    let graph = ModuleGraph::from_root(&here.join("../cli/src/main.rs")).unwrap();
    let mut named = Vec::new();
    for (from, tos) in graph.edges() {
        let [first, command, ..] = from.as_slice() else {
            continue;
        };
        if first != "commands" {
            continue;
        }
        for to in tos {
            if to.first().is_some_and(|m| m == "commands") && to.get(1) != Some(command) {
                named.push(format!("{} names {}", display(&from), display(&to)));
            }
        }
    }
    assert!(named.is_empty(), "\n{}", named.join("\n"));
}

#[test]
fn the_list_format_reads_back() {
    let k = known_cycles("# c\n\nnets: a, b::c  # why\ncli: x,y\n");
    assert_eq!(k.len(), 2);
    assert_eq!(k[0].0, "nets");
    assert_eq!(
        k[0].1,
        BTreeSet::from(["a".to_string(), "b::c".to_string()])
    );
    assert_eq!(k[1].1, BTreeSet::from(["x".to_string(), "y".to_string()]));
}
