//! Module dependency graphs of a crate's sources, and the cycles in them (issue 49: "no
//! module cycles anywhere, and a check in CI that fails on a new one").
//!
//! A module *names* another when its code holds a `crate::`, `super::` or `self::` path (in a
//! `use` or anywhere else) that resolves into it. The graph's nodes are the crate's modules,
//! files and inline `mod x { … }` blocks alike (so a `#[cfg(test)] mod tests` is a module of
//! its own, and what only the tests use makes no cycle); an edge from a module to one of its
//! own descendants is containment (`mod x;`, `pub use x::Y`), not a dependency, and is left
//! out. A cycle is a strongly connected component of more than one module.
//!
//! Written here rather than taken from `cargo-modules` (which reports cycles too) because that
//! tool builds on rust-analyzer and takes longer to build than this workspace's test suite;
//! the question asked here is syntactic, and `syn` answers it in a second. Paths inside macro
//! invocations (`vec![crate::x::f()]`) are token streams to `syn` and are not seen.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use petgraph::algo::tarjan_scc;
use petgraph::graphmap::DiGraphMap;
use syn::visit::Visit;

/// Why a crate's module graph could not be built.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A source file could not be read.
    #[error("{path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    /// A source file is not valid Rust.
    #[error("{path}:{line}:{column}: {message}")]
    Parse {
        path: PathBuf,
        line: usize,
        column: usize,
        message: String,
    },
    /// `mod name;` with neither `name.rs` nor `name/mod.rs` where Rust looks for it.
    #[error("{path}: `mod {name};` has no file: neither {} nor {}", .candidates[0].display(), .candidates[1].display())]
    MissingModule {
        path: PathBuf,
        name: String,
        candidates: [PathBuf; 2],
    },
    /// `#[path = "…"]` on a module, which this scan does not follow.
    #[error("{path}: `#[path]` on `mod {name}` is not supported by the module scan")]
    PathAttribute { path: PathBuf, name: String },
}

/// A module's path inside its crate, `a::b`; the crate root is the empty path, shown as `crate`.
pub type ModulePath = Vec<String>;

/// Renders a module path as Rust writes it (`crate` for the root).
pub fn display(module: &[String]) -> String {
    if module.is_empty() {
        "crate".to_string()
    } else {
        module.join("::")
    }
}

/// The modules of one crate and which of them name which.
#[derive(Debug, Default, Clone)]
pub struct ModuleGraph {
    modules: BTreeSet<ModulePath>,
    /// Every module path a module's code names, resolved to absolute paths (not yet to modules).
    references: BTreeMap<ModulePath, BTreeSet<ModulePath>>,
}

impl ModuleGraph {
    /// Reads a crate from its root file (`src/lib.rs` or `src/main.rs`), following `mod x;`
    /// declarations the way rustc does (without `#[path]`).
    pub fn from_root(root_file: &Path) -> Result<Self, Error> {
        let mut graph = ModuleGraph::default();
        let dir = root_file.parent().unwrap_or(Path::new(".")).to_path_buf();
        graph.read_file(root_file, Vec::new(), dir)?;
        Ok(graph)
    }

    /// Every module of the crate, the root included.
    pub fn modules(&self) -> impl Iterator<Item = &ModulePath> {
        self.modules.iter()
    }

    /// The dependency edges: for each module, the other modules it names, leaving out itself
    /// and its own descendants.
    pub fn edges(&self) -> BTreeMap<ModulePath, BTreeSet<ModulePath>> {
        let mut out: BTreeMap<ModulePath, BTreeSet<ModulePath>> = BTreeMap::new();
        for (from, targets) in &self.references {
            for target in targets {
                let Some(to) = self.owning_module(target) else {
                    continue;
                };
                if to.starts_with(from) {
                    continue; // itself or a descendant: containment
                }
                out.entry(from.clone()).or_default().insert(to);
            }
        }
        out
    }

    /// The module cycles: strongly connected components of more than one module, each sorted,
    /// the list sorted.
    pub fn cycles(&self) -> Vec<Vec<ModulePath>> {
        let edges = self.edges();
        let mut graph: DiGraphMap<&[String], ()> = DiGraphMap::new();
        for m in &self.modules {
            graph.add_node(m.as_slice());
        }
        for (from, tos) in &edges {
            for to in tos {
                graph.add_edge(from.as_slice(), to.as_slice(), ());
            }
        }
        let mut cycles: Vec<Vec<ModulePath>> = tarjan_scc(&graph)
            .into_iter()
            .filter(|c| c.len() > 1)
            .map(|c| {
                let mut c: Vec<ModulePath> = c.into_iter().map(|m| m.to_vec()).collect();
                c.sort();
                c
            })
            .collect();
        cycles.sort();
        cycles
    }

    /// The deepest module that `path` lies in (`crate::a::b::Item` → `a::b` when that is a
    /// module, else `a`, else the root).
    fn owning_module(&self, path: &[String]) -> Option<ModulePath> {
        (0..=path.len())
            .rev()
            .map(|n| path[..n].to_vec())
            .find(|p| self.modules.contains(p))
    }

    fn read_file(
        &mut self,
        file: &Path,
        module: ModulePath,
        child_dir: PathBuf,
    ) -> Result<(), Error> {
        let text = std::fs::read_to_string(file).map_err(|source| Error::Read {
            path: file.to_path_buf(),
            source,
        })?;
        let parsed = syn::parse_file(&text).map_err(|e| {
            let start = e.span().start();
            Error::Parse {
                path: file.to_path_buf(),
                line: start.line,
                column: start.column + 1,
                message: e.to_string(),
            }
        })?;
        let mut scan = FileScan {
            stack: module.clone(),
            declared: Vec::new(),
            references: Vec::new(),
            inline: Vec::new(),
            path_attribute: None,
        };
        scan.visit_file(&parsed);
        if let Some(name) = scan.path_attribute {
            return Err(Error::PathAttribute {
                path: file.to_path_buf(),
                name,
            });
        }
        self.modules.insert(module.clone());
        for m in scan.inline {
            self.modules.insert(m);
        }
        for (from, target) in scan.references {
            self.references.entry(from).or_default().insert(target);
        }
        for (inline_prefix, name) in scan.declared {
            // `mod x;` inside inline `mod a { … }` blocks looks in `child_dir/a/`.
            let mut dir = child_dir.clone();
            for part in &inline_prefix[module.len()..] {
                dir.push(part);
            }
            let candidates = [
                dir.join(format!("{name}.rs")),
                dir.join(&name).join("mod.rs"),
            ];
            let (path, sub_dir) = if candidates[0].is_file() {
                (candidates[0].clone(), dir.join(&name))
            } else if candidates[1].is_file() {
                (candidates[1].clone(), dir.join(&name))
            } else {
                return Err(Error::MissingModule {
                    path: file.to_path_buf(),
                    name,
                    candidates,
                });
            };
            let mut child = inline_prefix.clone();
            child.push(name);
            self.read_file(&path, child, sub_dir)?;
        }
        Ok(())
    }
}

/// One file's walk: the modules it declares and every module-relative path it holds.
struct FileScan {
    /// The module the walk is in (the file's module, then any inline blocks).
    stack: ModulePath,
    /// `mod x;` declarations: (the module holding the declaration, x).
    declared: Vec<(ModulePath, String)>,
    /// (the module whose code holds the path, the path made absolute).
    references: Vec<(ModulePath, ModulePath)>,
    inline: Vec<ModulePath>,
    path_attribute: Option<String>,
}

impl FileScan {
    fn record(&mut self, segments: &[String]) {
        if let Some(abs) = resolve(&self.stack, segments) {
            self.references.push((self.stack.clone(), abs));
        }
    }
}

/// Makes a `crate::` / `self::` / `super::` path absolute from the module it is written in;
/// `None` for any other path (locals, external crates, a child module named directly, which
/// is containment anyway) and for a `super` above the root.
fn resolve(current: &[String], segments: &[String]) -> Option<ModulePath> {
    let first = segments.first()?;
    let mut base: ModulePath;
    let mut rest = segments;
    match first.as_str() {
        "crate" => {
            base = Vec::new();
            rest = &rest[1..];
        }
        "self" => {
            base = current.to_vec();
            rest = &rest[1..];
        }
        "super" => {
            base = current.to_vec();
            while rest.first().map(String::as_str) == Some("super") {
                base.pop()?;
                rest = &rest[1..];
            }
        }
        _ => return None,
    }
    for s in rest {
        if s != "self" {
            base.push(s.clone());
        }
    }
    Some(base)
}

/// The paths a `use` tree brings in, each as its segments (a glob ends at its module; a
/// `self` inside a group names the group's module).
fn use_paths(tree: &syn::UseTree, prefix: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match tree {
        syn::UseTree::Path(p) => {
            prefix.push(p.ident.to_string());
            use_paths(&p.tree, prefix, out);
            prefix.pop();
        }
        syn::UseTree::Name(n) => {
            let mut v = prefix.clone();
            v.push(n.ident.to_string());
            out.push(v);
        }
        syn::UseTree::Rename(r) => {
            let mut v = prefix.clone();
            v.push(r.ident.to_string());
            out.push(v);
        }
        syn::UseTree::Glob(_) => out.push(prefix.clone()),
        syn::UseTree::Group(g) => {
            for t in &g.items {
                use_paths(t, prefix, out);
            }
        }
    }
}

impl<'ast> Visit<'ast> for FileScan {
    fn visit_item_mod(&mut self, m: &'ast syn::ItemMod) {
        let name = m.ident.to_string();
        if m.attrs.iter().any(|a| a.path().is_ident("path")) {
            self.path_attribute.get_or_insert(name.clone());
        }
        match &m.content {
            None => self.declared.push((self.stack.clone(), name)),
            Some((_, items)) => {
                self.stack.push(name);
                self.inline.push(self.stack.clone());
                for item in items {
                    self.visit_item(item);
                }
                self.stack.pop();
            }
        }
    }

    fn visit_item_use(&mut self, u: &'ast syn::ItemUse) {
        if u.leading_colon.is_some() {
            return; // `use ::ext::…`: another crate
        }
        let mut paths = Vec::new();
        use_paths(&u.tree, &mut Vec::new(), &mut paths);
        for p in paths {
            self.record(&p);
        }
    }

    fn visit_path(&mut self, p: &'ast syn::Path) {
        if p.leading_colon.is_none() {
            let segments: Vec<String> = p.segments.iter().map(|s| s.ident.to_string()).collect();
            self.record(&segments);
        }
        syn::visit::visit_path(self, p);
    }
}

#[cfg(test)]
mod tests;
