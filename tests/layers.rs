//! The crate's layers (docs/ARCHITECTURE.md): each top-level module of src/ uses only
//! modules of the layers below its own, so that there is no cycle between them. Read
//! from the paths of every file's code (comments left out): a `use` line or a path
//! written out in full both count. The library's files name its modules `crate::`;
//! the binary's (`cli`, the command line and the benchmark) name them `capflow::`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The layers, bottom first. A module uses only modules of lower layers (not those
/// of its own): the modules of one layer are independent of each other.
const LAYERS: &[&[&str]] = &[
    // `test_rng` is compiled for the crate's own tests only, which every layer's
    // tests may use.
    &["test_rng"],
    &["lattice"],
    &["domain"],
    &["ib", "output"],
    &["backend"],
    &["membrane"],
    &["scene"],
    &["run"],
    &["converge", "stability", "study"],
    // the binary's modules (src/main.rs declares them), over the library
    &["cli"],
];

/// The top-level modules of the binary rather than the library.
const BINARY: &[&str] = &["cli"];

/// Every `.rs` file under `dir`.
fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// The top-level modules named by `crate::NAME` in the code of `text`.
fn crate_paths(text: &str) -> BTreeSet<String> {
    paths(text, "crate::")
}

/// The top-level modules named by `ROOT NAME` in the code of `text`, `root` a crate's
/// root followed by `::` (`crate::`, `capflow::`).
fn paths(text: &str, root: &str) -> BTreeSet<String> {
    let mut used = BTreeSet::new();
    for line in text.lines() {
        let code = line.split("//").next().unwrap();
        let mut rest = code;
        while let Some(k) = rest.find(root) {
            let before = rest[..k].chars().next_back();
            rest = &rest[k + root.len()..];
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
                continue; // `foo_crate::`, not the crate root
            }
            let name: String = rest
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if name.is_empty() {
                // `crate::{a::X, b::Y}`: every first segment of the group
                let group = rest.strip_prefix('{').unwrap_or("");
                let group = group.split('}').next().unwrap_or("");
                for part in group.split(',') {
                    let first = part.trim().split("::").next().unwrap().trim();
                    if !first.is_empty() {
                        used.insert(first.to_string());
                    }
                }
            } else {
                used.insert(name);
            }
        }
    }
    used
}

/// Which top-level modules each top-level module uses, with one file per use (for
/// the message): `graph[from][to] = file`.
fn module_graph(src: &Path) -> BTreeMap<String, BTreeMap<String, String>> {
    let mut files = Vec::new();
    rust_files(src, &mut files);
    files.sort();
    let mut graph: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    for f in files {
        let rel = f.strip_prefix(src).unwrap();
        let top = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy();
        let top = top.trim_end_matches(".rs").to_string();
        if top == "lib" || top == "main" {
            continue;
        }
        let text = std::fs::read_to_string(&f).unwrap();
        let entry = graph.entry(top.clone()).or_default();
        let mut uses = crate_paths(&text);
        if BINARY.contains(&top.as_str()) {
            uses.extend(paths(&text, "capflow::"));
        }
        for used in uses {
            if used != top {
                let at = format!("src/{}", rel.display());
                entry.entry(used).or_insert(at);
            }
        }
    }
    graph
}

/// The layer of each module named in [`LAYERS`].
fn layer_of() -> BTreeMap<&'static str, usize> {
    let mut at = BTreeMap::new();
    for (k, layer) in LAYERS.iter().enumerate() {
        for m in *layer {
            assert!(at.insert(*m, k).is_none(), "{m} is in two layers");
        }
    }
    at
}

/// The uses that break the layers: a module not in [`LAYERS`], or one that uses a
/// module of its own layer or of one above.
fn layer_breaks(graph: &BTreeMap<String, BTreeMap<String, String>>) -> Vec<String> {
    let at = layer_of();
    let mut bad = Vec::new();
    for (from, uses) in graph {
        let Some(&lf) = at.get(from.as_str()) else {
            bad.push(format!("src/{from} is in no layer of tests/layers.rs"));
            continue;
        };
        // the root the file names the module by
        let root = if BINARY.contains(&from.as_str()) {
            "capflow"
        } else {
            "crate"
        };
        for (to, file) in uses {
            match at.get(to.as_str()) {
                None => bad.push(format!("{file} uses {root}::{to}, which is in no layer")),
                Some(&lt) if lt >= lf => bad.push(format!(
                    "{file} uses {root}::{to}: {from} (layer {lf}) may use only layers below it, \
                     {to} is layer {lt}"
                )),
                Some(_) => {}
            }
        }
    }
    bad
}

/// A cycle of top-level modules, if there is one (depth-first search).
fn find_cycle(graph: &BTreeMap<String, BTreeMap<String, String>>) -> Option<Vec<String>> {
    fn visit(
        m: &str,
        graph: &BTreeMap<String, BTreeMap<String, String>>,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(k) = path.iter().position(|p| p == m) {
            let mut cycle = path[k..].to_vec();
            cycle.push(m.to_string());
            return Some(cycle);
        }
        if done.contains(m) {
            return None;
        }
        path.push(m.to_string());
        for to in graph.get(m).into_iter().flat_map(|u| u.keys()) {
            if let Some(c) = visit(to, graph, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(m.to_string());
        None
    }
    let mut done = BTreeSet::new();
    graph
        .keys()
        .find_map(|m| visit(m, graph, &mut Vec::new(), &mut done))
}

fn src() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

#[test]
fn top_level_modules_form_no_cycle() {
    let graph = module_graph(&src());
    if let Some(c) = find_cycle(&graph) {
        let steps: Vec<String> = c
            .windows(2)
            .map(|w| format!("{} -> {} ({})", w[0], w[1], graph[&w[0]][&w[1]]))
            .collect();
        panic!("a cycle of modules:\n  {}", steps.join("\n  "));
    }
}

#[test]
fn each_module_uses_only_the_layers_below_it() {
    let graph = module_graph(&src());
    assert!(graph.len() >= 10, "read too few modules: {graph:?}");
    let bad = layer_breaks(&graph);
    assert!(bad.is_empty(), "layers broken:\n  {}", bad.join("\n  "));
}

/// The reading itself: grouped paths, paths written out in full, comments and
/// look-alike names.
#[test]
fn crate_paths_are_read_from_code_only() {
    let text = "use crate::{domain::Domain, lattice::Q};\n\
                let x = crate::ib::build(); // crate::run::x\n\
                /// [`crate::scene::load`]\n\
                use other_crate::thing;\n";
    let got: Vec<String> = crate_paths(text).into_iter().collect();
    assert_eq!(got, ["domain", "ib", "lattice"]);
    let bin = "use capflow::backend::{self, BackendKind};\n\
               let r = capflow::scene::load(p); // capflow::study\n\
               use crate::cli::args;\n";
    let got: Vec<String> = paths(bin, "capflow::").into_iter().collect();
    assert_eq!(got, ["backend", "scene"]);
    let mut g: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    g.entry("ib".into())
        .or_default()
        .insert("backend".into(), "a".into());
    g.entry("backend".into())
        .or_default()
        .insert("ib".into(), "b".into());
    assert_eq!(find_cycle(&g).unwrap(), ["backend", "ib", "backend"]);
    assert_eq!(layer_breaks(&g).len(), 1, "ib uses backend, above it");
}
