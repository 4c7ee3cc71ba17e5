use super::*;

/// Writes a crate's files (path under `src/`, text) into a fresh folder; returns it.
fn krate(files: &[(&str, &str)]) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    for (path, text) in files {
        let p = dir.path().join("src").join(path);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, text).unwrap();
    }
    dir
}

fn graph(dir: &tempfile::TempDir) -> ModuleGraph {
    ModuleGraph::from_root(&dir.path().join("src/lib.rs")).unwrap()
}

fn m(s: &str) -> ModulePath {
    if s == "crate" {
        Vec::new()
    } else {
        s.split("::").map(String::from).collect()
    }
}

fn names(cycles: &[Vec<ModulePath>]) -> Vec<Vec<String>> {
    cycles
        .iter()
        .map(|c| c.iter().map(|p| display(p)).collect())
        .collect()
}

#[test]
fn finds_every_module_the_way_rustc_does() {
    let d = krate(&[
        ("lib.rs", "mod a; pub mod b; mod inline { mod deep; }"),
        ("a.rs", "mod child;"),
        ("a/child.rs", ""),
        ("b/mod.rs", "mod c;"),
        ("b/c.rs", ""),
        ("inline/deep.rs", ""),
    ]);
    let g = graph(&d);
    let got: Vec<String> = g.modules().map(|p| display(p)).collect();
    assert_eq!(
        got,
        [
            "crate",
            "a",
            "a::child",
            "b",
            "b::c",
            "inline",
            "inline::deep"
        ]
    );
}

#[test]
fn a_two_module_cycle_through_use_and_a_plain_path() {
    let d = krate(&[
        ("lib.rs", "mod a; mod b; mod c;"),
        ("a.rs", "use crate::b::Thing;"),
        // No `use`: a path in a function body.
        ("b.rs", "pub struct Thing; fn f() { crate::a::g(); }"),
        ("c.rs", "use super::a;"),
    ]);
    let g = graph(&d);
    assert_eq!(names(&g.cycles()), vec![vec!["a", "b"]]);
    let e = g.edges();
    assert_eq!(e[&m("c")], BTreeSet::from([m("a")]));
}

#[test]
fn use_groups_globs_renames_and_self_resolve() {
    let d = krate(&[
        ("lib.rs", "mod a; mod b; mod c; mod d;"),
        (
            "a.rs",
            "use crate::{b::{self, X as Y}, c::*}; use super::d::inner::Z;",
        ),
        ("b.rs", ""),
        ("c.rs", ""),
        ("d.rs", "pub mod inner { pub struct Z; }"),
    ]);
    let e = graph(&d).edges();
    assert_eq!(e[&m("a")], BTreeSet::from([m("b"), m("c"), m("d::inner")]));
}

#[test]
fn containment_is_not_a_dependency() {
    // The parent re-exports its child and the child uses the parent: no cycle.
    let d = krate(&[
        ("lib.rs", "mod a;"),
        (
            "a/mod.rs",
            "mod b; pub use b::f; pub use self::b::g; pub struct T;",
        ),
        ("a/b.rs", "use super::T; pub fn f() {} pub fn g() {}"),
    ]);
    let g = graph(&d);
    assert!(g.cycles().is_empty(), "{:?}", g.cycles());
    assert_eq!(g.edges()[&m("a::b")], BTreeSet::from([m("a")]));
    assert!(!g.edges().contains_key(&m("a")));
}

#[test]
fn an_inline_test_module_is_its_own_node() {
    // `super` inside the inline module is the file's module; what only the tests name makes no
    // cycle.
    let d = krate(&[
        ("lib.rs", "mod a; mod b;"),
        (
            "a.rs",
            "pub fn f() {} #[cfg(test)] mod tests { use super::f; use crate::b::h; }",
        ),
        ("b.rs", "pub fn h() { crate::a::f() }"),
    ]);
    let g = graph(&d);
    assert!(g.cycles().is_empty(), "{:?}", g.cycles());
    assert_eq!(g.edges()[&m("a::tests")], BTreeSet::from([m("a"), m("b")]));
}

#[test]
fn a_three_module_cycle_with_a_tail_outside_it() {
    let d = krate(&[
        ("lib.rs", "mod p; mod q; mod r; mod s;"),
        ("p.rs", "use crate::q::A;"),
        ("q.rs", "use crate::r::B; pub struct A;"),
        ("r.rs", "use crate::p::C; pub struct B;"),
        ("s.rs", "use crate::p::C;"),
    ]);
    assert_eq!(names(&graph(&d).cycles()), vec![vec!["p", "q", "r"]]);
}

#[test]
fn other_crates_and_locals_are_not_module_references() {
    let d = krate(&[
        ("lib.rs", "mod a; mod b;"),
        (
            "a.rs",
            "use std::fmt; use ::serde::Serialize; fn f(x: Vec<u8>) { let b = 1; b; x.len(); }",
        ),
        ("b.rs", ""),
    ]);
    assert!(!graph(&d).edges().contains_key(&m("a")));
}

#[test]
fn a_missing_module_file_is_named() {
    let d = krate(&[("lib.rs", "mod gone;")]);
    let err = ModuleGraph::from_root(&d.path().join("src/lib.rs"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("lib.rs") && err.contains("mod gone;"), "{err}");
    assert!(err.contains("gone.rs") && err.contains("mod.rs"), "{err}");
}

#[test]
fn a_syntax_error_names_the_file_and_line() {
    let d = krate(&[("lib.rs", "mod a;"), ("a.rs", "\n\nfn broken( {")]);
    let err = ModuleGraph::from_root(&d.path().join("src/lib.rs"))
        .unwrap_err()
        .to_string();
    assert!(err.contains("a.rs:3:"), "{err}");
}

#[test]
fn super_above_the_root_is_ignored() {
    let d = krate(&[("lib.rs", "use super::x;")]);
    assert!(graph(&d).edges().is_empty());
}
