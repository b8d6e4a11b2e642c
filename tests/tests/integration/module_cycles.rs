//! No module of a workspace crate imports a module that imports it back (issue 12: `bus`
//! implemented `run::Connect` while `run` used `bus`'s frame type).
//!
//! How the graph is made, from the text of each member crate's `src/` (no compiler involved):
//!
//! - Every crate root (`src/lib.rs`, `src/main.rs`, `src/bin/*.rs`) is a graph of its own; its
//!   modules are found by following `mod x;` declarations to `x.rs` or `x/mod.rs`, and inline
//!   `mod x { … }` blocks are modules too (so a `mod tests` is a child like any other).
//! - A reference is a `use` tree or any other path written in module `a` that starts with
//!   `crate::`, `super::`, `self::` or the name of a child module of `a`, resolved to the
//!   longest prefix that names a module `b` (`crate::bus::CanFrame` is module `bus`,
//!   `crate::run::core::Core` is `run::core`). Comments and string literals are left out, so doc
//!   links are not references; `::name` and other crates' paths are not either.
//! - A module stands for itself and everything inside it: a reference from `a` to `b` is an
//!   edge from `a` and from each module enclosing `a`, to `b` and to each module enclosing `b`
//!   (`bus::memory` using `run::Connect` is an edge `bus → run`, which is the issue's example).
//!
//! **The rule**: that graph has no cycle. Pairs where one module contains the other get no
//! edge: a child using its parent's items (`use super::*;` in a test module, `super::Error`)
//! and a parent using or re-exporting its child (`pub use self::core::Core`) are the inside of
//! one module, not two modules importing each other. Declaring a child (`mod x;`) is not a
//! reference either. Everything else, siblings and cousins at any depth, must not import each
//! other back.
//!
//! The test fails naming each cycle as `root: a → b → a`, with the reference behind each edge.
//! Tangles that were there when the test was written and belong to another crate's clean-up
//! are listed, exactly, in [`KNOWN`]; the test keeps that list true.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// A module: its path from the crate root (`[]` is the root) and its file.
#[derive(Debug)]
struct Module {
    path: Vec<String>,
    file: PathBuf,
}

/// One crate target: its modules and the edges between them (indices into `modules`).
#[derive(Debug, Default)]
struct Graph {
    name: String,
    modules: Vec<Module>,
    /// Each edge, with the reference it comes from (the same pair, or modules inside them).
    edges: BTreeMap<(usize, usize), (usize, usize)>,
}

impl Graph {
    fn index(&self, path: &[String]) -> Option<usize> {
        self.modules.iter().position(|m| m.path == path)
    }

    /// The longest prefix of `path` (absolute, from the root) that names a module.
    fn resolve(&self, path: &[String]) -> Option<usize> {
        (0..=path.len())
            .rev()
            .find_map(|n| path.get(..n).and_then(|p| self.index(p)))
    }

    fn has_child(&self, module: &[String], name: &str) -> bool {
        self.modules.iter().any(|m| {
            m.path.len() == module.len() + 1
                && m.path.starts_with(module)
                && m.path.last().is_some_and(|l| l == name)
        })
    }
}

/// The source with comments, string and character literals blanked out (newlines kept).
fn strip(src: &str) -> String {
    let b: Vec<char> = src.chars().collect();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    let blank = |c: char| if c == '\n' { '\n' } else { ' ' };
    while i < b.len() {
        let c = b[i];
        let next = b.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < b.len() && b[i] != '\n' {
                out.push(' ');
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0;
            while i < b.len() {
                if b[i] == '/' && b.get(i + 1) == Some(&'*') {
                    depth += 1;
                    out.push_str("  ");
                    i += 2;
                } else if b[i] == '*' && b.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    out.push_str("  ");
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    out.push(blank(b[i]));
                    i += 1;
                }
            }
        } else if c == 'r' && (next == Some('"') || next == Some('#')) && !ident_before(&b, i) {
            // A raw string r"…" or r#"…"#.
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&'"') {
                out.push(c);
                i += 1;
                continue;
            }
            j += 1;
            while j < b.len() {
                if b[j] == '"' && (1..=hashes).all(|h| b.get(j + h) == Some(&'#')) {
                    j += 1 + hashes;
                    break;
                }
                j += 1;
            }
            for &ch in &b[i..j.min(b.len())] {
                out.push(blank(ch));
            }
            i = j;
        } else if c == '"' {
            out.push(' ');
            i += 1;
            while i < b.len() && b[i] != '"' {
                if b[i] == '\\' {
                    out.push(' ');
                    i += 1;
                }
                if let Some(&ch) = b.get(i) {
                    out.push(blank(ch));
                }
                i += 1;
            }
            out.push(' ');
            i += 1;
        } else if c == '\'' {
            // A character literal ('x', '\n', '\u{..}'), not a lifetime ('a).
            let end = if next == Some('\\') {
                (i + 2..b.len()).find(|&j| b[j] == '\'')
            } else if b.get(i + 2) == Some(&'\'') {
                Some(i + 2)
            } else {
                None
            };
            match end {
                Some(e) => {
                    for _ in i..=e {
                        out.push(' ');
                    }
                    i = e + 1;
                }
                None => {
                    out.push(c);
                    i += 1;
                }
            }
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

fn ident_before(b: &[char], i: usize) -> bool {
    i > 0
        && b.get(i - 1)
            .is_some_and(|c| c.is_alphanumeric() || *c == '_')
}

/// Tokens: identifiers, `::`, and single punctuation characters.
fn tokens(src: &str) -> Vec<String> {
    let b: Vec<char> = src.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        if c.is_whitespace() {
            i += 1;
        } else if c.is_alphanumeric() || c == '_' {
            let start = i;
            while i < b.len() && (b[i].is_alphanumeric() || b[i] == '_') {
                i += 1;
            }
            out.push(b[start..i].iter().collect());
        } else if c == ':' && b.get(i + 1) == Some(&':') {
            out.push("::".to_owned());
            i += 2;
        } else {
            out.push(c.to_string());
            i += 1;
        }
    }
    out
}

/// Parses a `use` tree at `t[*i]` into full paths (relative, as written).
fn use_tree(t: &[String], i: &mut usize, prefix: &[String], out: &mut Vec<Vec<String>>) {
    let mut path = prefix.to_vec();
    loop {
        match t.get(*i).map(String::as_str) {
            Some("::") => *i += 1,
            Some("{") => {
                *i += 1;
                loop {
                    match t.get(*i).map(String::as_str) {
                        Some("}") => {
                            *i += 1;
                            break;
                        }
                        Some(",") => *i += 1,
                        None => return,
                        _ => use_tree(t, i, &path, out),
                    }
                }
                return;
            }
            Some("*") => {
                *i += 1;
                out.push(path);
                return;
            }
            Some("as") => {
                *i += 2;
                out.push(path);
                return;
            }
            Some(tok) if tok.chars().all(|c| c.is_alphanumeric() || c == '_') => {
                path.push(tok.to_owned());
                *i += 1;
            }
            _ => {
                out.push(path);
                return;
            }
        }
    }
}

/// A reference: the module it is written in, and the path as written.
type Ref = (Vec<String>, Vec<String>);

/// Reads the module in `file` (path `module`) and, recursively, the modules it declares; the
/// references go to `refs`.
fn read_module(
    graph: &mut Graph,
    refs: &mut Vec<Ref>,
    file: &Path,
    module: Vec<String>,
    dir: &Path,
) {
    let Ok(src) = std::fs::read_to_string(file) else {
        return;
    };
    let t = tokens(&strip(&src));
    let mut stack: Vec<(Vec<String>, usize)> = vec![(module.clone(), 0)];
    let mut depth = 0_usize;
    graph.modules.push(Module {
        path: module.clone(),
        file: file.to_owned(),
    });
    let mut children: Vec<(String, Vec<String>)> = Vec::new();
    let mut i = 0;
    while i < t.len() {
        let current = stack.last().map(|s| s.0.clone()).unwrap_or_default();
        let tok = t[i].as_str();
        let prev = i.checked_sub(1).map(|p| t[p].as_str());
        match tok {
            "{" => depth += 1,
            "}" => {
                depth = depth.saturating_sub(1);
                if stack.len() > 1 && stack.last().is_some_and(|s| s.1 == depth) {
                    stack.pop();
                }
            }
            "mod" if t.get(i + 1).is_some() => {
                let name = t[i + 1].clone();
                let mut path = current.clone();
                path.push(name.clone());
                match t.get(i + 2).map(String::as_str) {
                    Some(";") => children.push((name, path)),
                    Some("{") => {
                        graph.modules.push(Module {
                            path: path.clone(),
                            file: file.to_owned(),
                        });
                        stack.push((path, depth));
                        depth += 1;
                        i += 3;
                        continue;
                    }
                    _ => {}
                }
            }
            "use" => {
                let mut j = i + 1;
                let mut paths = Vec::new();
                use_tree(&t, &mut j, &[], &mut paths);
                for p in paths {
                    refs.push((current.clone(), p));
                }
                i = j;
                continue;
            }
            _ if prev != Some("::")
                && prev != Some("$")
                && t.get(i + 1).is_some_and(|n| n == "::")
                && tok.chars().all(|c| c.is_alphanumeric() || c == '_') =>
            {
                let mut path = vec![tok.to_owned()];
                let mut j = i + 1;
                while t.get(j).is_some_and(|n| n == "::")
                    && t.get(j + 1)
                        .is_some_and(|n| n.chars().all(|c| c.is_alphanumeric() || c == '_'))
                {
                    path.push(t[j + 1].clone());
                    j += 2;
                }
                refs.push((current.clone(), path));
                i = j;
                continue;
            }
            _ => {}
        }
        i += 1;
    }
    for (name, path) in children {
        let (a, b) = (
            dir.join(format!("{name}.rs")),
            dir.join(&name).join("mod.rs"),
        );
        let (child_file, child_dir) = if a.exists() {
            (a, dir.join(&name))
        } else {
            (b, dir.join(&name))
        };
        read_module(graph, refs, &child_file, path, &child_dir);
    }
}

/// Resolves `path`, written in module `from`, to a module of the graph (`None` for other
/// crates' paths).
fn target(graph: &Graph, from: &[String], path: &[String]) -> Option<usize> {
    let first = path.first()?.as_str();
    let absolute: Vec<String> = match first {
        "crate" => path.get(1..)?.to_vec(),
        "self" => from.iter().chain(path.get(1..)?).cloned().collect(),
        "super" => {
            let ups = path.iter().take_while(|s| *s == "super").count();
            let base = from.get(..from.len().checked_sub(ups)?)?;
            base.iter().chain(path.get(ups..)?).cloned().collect()
        }
        name if graph.has_child(from, name) => from.iter().chain(path).cloned().collect(),
        _ => return None,
    };
    graph.resolve(&absolute)
}

fn build(name: String, root: &Path) -> Graph {
    let mut graph = Graph {
        name,
        ..Graph::default()
    };
    let dir = root.parent().map(Path::to_owned).unwrap_or_default();
    // A bin root `src/bin/x.rs` keeps its modules in `src/bin/x/`; lib.rs and main.rs in src/.
    let dir = match root.file_stem().and_then(|s| s.to_str()) {
        Some("lib" | "main" | "mod") => dir,
        Some(stem) => dir.join(stem),
        None => dir,
    };
    let mut refs = Vec::new();
    read_module(&mut graph, &mut refs, root, Vec::new(), &dir);
    for (from, path) in refs {
        let (Some(a), Some(b)) = (graph.index(&from), target(&graph, &from, &path)) else {
            continue;
        };
        // Lifted: every enclosing module of one side to every enclosing module of the other,
        // except pairs where one contains the other.
        let (pa, pb) = (graph.modules[a].path.clone(), graph.modules[b].path.clone());
        for la in 1..=pa.len() {
            for lb in 1..=pb.len() {
                let (x, y) = (&pa[..la], &pb[..lb]);
                if x.starts_with(y) || y.starts_with(x) {
                    continue;
                }
                if let (Some(i), Some(j)) = (graph.index(x), graph.index(y)) {
                    graph.edges.entry((i, j)).or_insert((a, b));
                }
            }
        }
    }
    graph
}

/// A group of modules that all reach each other (a strongly connected component of two or
/// more), and the shortest cycle through its first module.
#[derive(Debug)]
struct Tangle {
    members: BTreeSet<usize>,
    cycle: Vec<usize>,
}

fn tangles(graph: &Graph) -> Vec<Tangle> {
    let n = graph.modules.len();
    let mut adj: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
    for &(a, b) in graph.edges.keys() {
        adj.entry(a).or_default().push(b);
    }
    // Breadth-first from `from`: each reached module's predecessor and distance.
    let reach = |from: usize| -> (Vec<Option<usize>>, Vec<Option<usize>>) {
        let mut pred = vec![None; n];
        let mut dist = vec![None; n];
        dist[from] = Some(0);
        let mut queue = std::collections::VecDeque::from([from]);
        while let Some(a) = queue.pop_front() {
            let d = dist[a].unwrap_or(0);
            for &b in adj.get(&a).into_iter().flatten() {
                if dist[b].is_none() {
                    dist[b] = Some(d + 1);
                    pred[b] = Some(a);
                    queue.push_back(b);
                }
            }
        }
        (pred, dist)
    };
    let reaches: Vec<_> = (0..n).map(reach).collect();
    let mut placed: BTreeSet<usize> = BTreeSet::new();
    let mut out = Vec::new();
    for a in 0..n {
        if placed.contains(&a) {
            continue;
        }
        let (pred, dist) = &reaches[a];
        let members: BTreeSet<usize> = (0..n)
            .filter(|&b| b != a && dist[b].is_some() && reaches[b].1[a].is_some())
            .chain([a])
            .collect();
        if members.len() < 2 {
            continue;
        }
        // The shortest way back to `a`: through the nearest member with an edge to `a`.
        let back = members
            .iter()
            .copied()
            .filter(|&p| graph.edges.contains_key(&(p, a)))
            .min_by_key(|&p| dist[p]);
        let mut cycle = Vec::new();
        let mut p = back;
        while let Some(q) = p {
            cycle.push(q);
            p = pred[q];
        }
        cycle.reverse();
        placed.extend(members.iter().copied());
        out.push(Tangle { members, cycle });
    }
    out
}

fn name(m: &Module) -> String {
    if m.path.is_empty() {
        "crate".to_owned()
    } else {
        m.path.join("::")
    }
}

/// The crate roots of the workspace's members.
fn roots(workspace: &Path) -> Vec<(String, PathBuf)> {
    let manifest = std::fs::read_to_string(workspace.join("Cargo.toml")).unwrap();
    let members = manifest
        .split_once("members")
        .and_then(|(_, rest)| rest.split_once('['))
        .and_then(|(_, rest)| rest.split_once(']'))
        .map(|(list, _)| list)
        .unwrap();
    let mut out = Vec::new();
    for member in members.split(',').map(|m| m.trim().trim_matches('"')) {
        if member.is_empty() {
            continue;
        }
        let src = workspace.join(member).join("src");
        for root in ["lib.rs", "main.rs"] {
            if src.join(root).exists() {
                out.push((format!("{member}/src/{root}"), src.join(root)));
            }
        }
        if let Ok(bins) = std::fs::read_dir(src.join("bin")) {
            let mut bins: Vec<PathBuf> = bins.filter_map(Result::ok).map(|e| e.path()).collect();
            bins.sort();
            for bin in bins {
                let root = if bin.is_dir() {
                    bin.join("main.rs")
                } else {
                    bin
                };
                if root.extension().is_some_and(|e| e == "rs") && root.exists() {
                    let shown = root.strip_prefix(workspace).unwrap_or(&root);
                    out.push((shown.display().to_string(), root));
                }
            }
        }
    }
    out
}

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .unwrap()
        .to_owned()
}

/// Tangles known when this test was written (issue 12), left to their crate's own clean-up:
/// the crate root and the tangle's modules. A tangle listed here and found exactly so is
/// printed, not failed; one that changed (grew, shrank, split) or is gone fails the test, so
/// that the list is kept true (remove an entry when its tangle is untied).
const KNOWN: &[(&str, &[&str])] = &[];

/// `root: a → b → a (a uses b, in file); …`, then the tangle's other members.
fn describe(graph: &Graph, tangle: &Tangle, workspace: &Path) -> String {
    let cycle = &tangle.cycle;
    let mut steps = Vec::new();
    for (k, &a) in cycle.iter().enumerate() {
        let b = cycle.get(k + 1).copied().unwrap_or(cycle[0]);
        let (from, to) = graph.edges[&(a, b)];
        let file = &graph.modules[from].file;
        steps.push(format!(
            "{} → {} ({} uses {}, in {})",
            name(&graph.modules[a]),
            name(&graph.modules[b]),
            name(&graph.modules[from]),
            name(&graph.modules[to]),
            file.strip_prefix(workspace).unwrap_or(file).display()
        ));
    }
    let mut text = format!("{}: {}", graph.name, steps.join("; "));
    if tangle.members.len() > cycle.len() {
        let all: Vec<String> = tangle
            .members
            .iter()
            .map(|&m| name(&graph.modules[m]))
            .collect();
        text.push_str(&format!(" [tangle of {}: {}]", all.len(), all.join(", ")));
    }
    text
}

#[test]
fn no_module_imports_a_module_that_imports_it_back() {
    let workspace = workspace();
    let roots = roots(&workspace);
    assert!(roots.len() >= 8, "crate roots found: {roots:?}");
    let mut problems = Vec::new();
    let mut known_found = Vec::new();
    let mut modules = 0;
    for (root_name, root) in roots {
        let graph = build(root_name, &root);
        modules += graph.modules.len();
        for tangle in tangles(&graph) {
            let mut members: Vec<String> = tangle
                .members
                .iter()
                .map(|&m| name(&graph.modules[m]))
                .collect();
            members.sort();
            let text = describe(&graph, &tangle, &workspace);
            let known = KNOWN
                .iter()
                .position(|(r, m)| *r == graph.name && m.iter().eq(members.iter()));
            match known {
                Some(k) => {
                    println!("known, left to its crate: {text}");
                    known_found.push(k);
                }
                None => problems.push(text),
            }
        }
    }
    assert!(modules > 50, "only {modules} modules read");
    for (k, (root, members)) in KNOWN.iter().enumerate() {
        if !known_found.contains(&k) {
            problems.push(format!(
                "{root}: the known tangle {members:?} is not found as listed: update KNOWN"
            ));
        }
    }
    assert!(
        problems.is_empty(),
        "modules that import a module that imports them back:\n{}",
        problems.join("\n")
    );
}

/// The checker itself, on a made-up crate: a cycle through `use`, one through a plain path,
/// and the allowed shapes (a child using its parent, a doc link, another crate's `run`).
#[test]
fn the_checker_finds_cycles_and_only_cycles() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path();
    let write = |p: &str, text: &str| {
        let path = src.join(p);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, text).unwrap();
    };
    write(
        "lib.rs",
        "pub mod bus;\npub mod run;\npub mod quiet;\n/// [`crate::quiet::X`]\npub struct R;\n",
    );
    write(
        "bus/mod.rs",
        "pub mod memory;\npub struct Frame;\n#[cfg(test)]\nmod tests { use super::*; }\n",
    );
    write("bus/memory.rs", "impl crate::run::Connect for X {}\n");
    write(
        "run.rs",
        "use crate::{bus::Frame, quiet};\npub trait Connect {}\n",
    );
    write(
        "quiet.rs",
        "// crate::run\nconst S: &str = \"crate::run::x\";\nuse other::run::Y;\nuse super::R;\n",
    );
    let graph = build("made-up".to_owned(), &src.join("lib.rs"));
    let found: Vec<Vec<String>> = tangles(&graph)
        .into_iter()
        .map(|t| t.cycle.iter().map(|&m| name(&graph.modules[m])).collect())
        .collect();
    assert_eq!(found, [["bus", "run"]], "{found:?}");
}
