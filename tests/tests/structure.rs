//! The repository's structure rules, checked on the source text: no import circles between the
//! files of a crate.
//!
//! An edge runs from file A to file B when A names an item of B by path (`crate::…`,
//! `super::…`, `self::…`, in a `use` or inline). A `pub use` re-export is followed to the file
//! that defines the item rather than counted as an edge (a façade is not a dependency), and
//! `#[cfg(test)]` modules at the end of a file are left out (they see their file's privates by
//! design). Circles are the strongly connected components of more than one file.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test: fail loudly

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// One source file of a crate: its module path and the paths it names.
struct SourceFile {
    module: Vec<String>,
    /// Absolute module paths named in code (not in re-exports).
    uses: Vec<Vec<String>>,
    /// `pub use` re-exports: the name it exports → the absolute path it points at.
    reexports: BTreeMap<String, Vec<String>>,
}

fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap();
    let mut parts: Vec<String> = rel
        .iter()
        .map(|p| p.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if matches!(
        parts.last().map(String::as_str),
        Some("mod" | "lib" | "main")
    ) {
        parts.pop();
    }
    parts
}

/// The code of a file without its trailing `#[cfg(test)]` module and without comments.
fn code_of(text: &str) -> String {
    let cut = text
        .find("#[cfg(test)]\nmod ")
        .or_else(|| text.find("#[cfg(test)]\npub mod "))
        .unwrap_or(text.len());
    text[..cut]
        .lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Expands a `use` tree (`a::{b, c::{d, e}}`) into its paths.
fn expand_use(tree: &str) -> Vec<Vec<String>> {
    let tree: String = tree
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .replace(" as ", "\u{1}")
        .chars()
        .filter(|c| !c.is_whitespace())
        .collect();
    fn go(prefix: &[String], t: &str, out: &mut Vec<Vec<String>>) {
        if let Some(open) = t.find('{') {
            let head: Vec<String> = t[..open]
                .split("::")
                .filter(|s| !s.is_empty())
                .map(String::from)
                .collect();
            let inner = &t[open + 1..t.rfind('}').unwrap_or(t.len())];
            let mut p = prefix.to_vec();
            p.extend(head);
            let mut depth = 0;
            let mut start = 0;
            for (i, c) in inner.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        go(&p, &inner[start..i], out);
                        start = i + 1;
                    }
                    _ => {}
                }
            }
            go(&p, &inner[start..], out);
        } else if !t.is_empty() {
            let mut p = prefix.to_vec();
            // `a::b as c` became `a::b\u{1}c` above.
            let item = t.split('\u{1}').next().unwrap_or(t);
            p.extend(item.split("::").filter(|s| !s.is_empty()).map(String::from));
            out.push(p);
        }
    }
    let mut out = Vec::new();
    go(&[], &tree, &mut out);
    out
}

/// Makes a path that starts with `crate`, `super`, `self` or a child module of `module`
/// absolute; other paths (other crates, std) give `None`.
fn absolute(
    module: &[String],
    path: &[String],
    modules: &BTreeSet<Vec<String>>,
) -> Option<Vec<String>> {
    let first = path.first()?;
    let mut child = module.to_vec();
    child.push(first.clone());
    if modules.contains(&child) {
        let mut abs = module.to_vec();
        abs.extend(path.iter().cloned());
        return Some(abs);
    }
    match first.as_str() {
        "crate" => Some(path[1..].to_vec()),
        "super" | "self" => {
            // `self` in a file is its own module; each `super` goes one up.
            let mut base = module.to_vec();
            let mut rest = path;
            while let Some(s) = rest.first() {
                match s.as_str() {
                    "super" => {
                        base.pop()?;
                    }
                    "self" => {}
                    _ => break,
                }
                rest = &rest[1..];
            }
            base.extend(rest.iter().cloned());
            Some(base)
        }
        _ => None,
    }
}

fn parse(src: &Path, file: &Path, modules: &BTreeSet<Vec<String>>) -> SourceFile {
    let module = module_of(src, file);
    let code = code_of(&std::fs::read_to_string(file).unwrap());
    let mut uses = Vec::new();
    let mut reexports = BTreeMap::new();
    // `use` statements, possibly over several lines.
    let mut rest = code.as_str();
    let mut outside_use = String::new();
    while let Some(i) = find_use(rest) {
        outside_use.push_str(&rest[..i]);
        let stmt_start = i;
        let end = rest[stmt_start..]
            .find(';')
            .map_or(rest.len(), |e| stmt_start + e);
        let stmt = &rest[stmt_start..end];
        let public = stmt.trim_start().starts_with("pub");
        let tree = stmt
            .trim_start()
            .trim_start_matches("pub(crate)")
            .trim_start_matches("pub");
        let tree = tree.trim_start().trim_start_matches("use").trim();
        for path in expand_use(tree) {
            if let Some(abs) = absolute(&module, &path, modules) {
                if public && abs.len() > module.len() {
                    let name = path.last().cloned().unwrap_or_default();
                    reexports.insert(name, abs);
                } else {
                    uses.push(abs);
                }
            }
        }
        rest = &rest[(end + 1).min(rest.len())..];
    }
    outside_use.push_str(rest);
    // Inline paths: `crate::a::b`, `super::x`, `self::y`, and `child::z` for a child module.
    let bytes = outside_use.as_bytes();
    let children: Vec<String> = modules
        .iter()
        .filter(|m| m.len() == module.len() + 1 && m.starts_with(&module))
        .map(|m| format!("{}::", m[module.len()]))
        .collect();
    let starts = ["crate::", "super::", "self::"]
        .into_iter()
        .map(String::from)
        .chain(children);
    for start in starts {
        let start = start.as_str();
        let mut from = 0;
        while let Some(i) = outside_use[from..].find(start) {
            let at = from + i;
            from = at + start.len();
            if at > 0
                && (bytes[at - 1].is_ascii_alphanumeric() || matches!(bytes[at - 1], b'_' | b':'))
            {
                continue;
            }
            let path: String = outside_use[at..]
                .chars()
                .take_while(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == ':')
                .collect();
            let segments: Vec<String> = path
                .split("::")
                .filter(|s| !s.is_empty())
                .map(String::from)
                .collect();
            if let Some(abs) = absolute(&module, &segments, modules) {
                uses.push(abs);
            }
        }
    }
    SourceFile {
        module,
        uses,
        reexports,
    }
}

/// The start of the next `use` statement (at a line start, optionally `pub`).
fn find_use(text: &str) -> Option<usize> {
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        let t = line.trim_start();
        let t2 = t
            .strip_prefix("pub(crate) ")
            .or_else(|| t.strip_prefix("pub "))
            .unwrap_or(t);
        if t2.starts_with("use ") {
            return Some(offset + (line.len() - t.len()));
        }
        offset += line.len();
    }
    None
}

/// The file a path's item lives in: the longest module prefix that is a file, following
/// re-exports.
fn resolve(
    files: &BTreeMap<Vec<String>, SourceFile>,
    path: &[String],
    depth: usize,
) -> Option<Vec<String>> {
    let mut n = path.len();
    while n > 0 && !files.contains_key(&path[..n]) {
        n -= 1;
    }
    let owner = path[..n].to_vec();
    if depth < 8 {
        if let Some(next) = path.get(n) {
            if let Some(target) = files[&owner].reexports.get(next) {
                let mut followed = target.clone();
                followed.extend(path[n + 1..].iter().cloned());
                return resolve(files, &followed, depth + 1);
            }
        }
    }
    Some(owner)
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let p = entry.unwrap().path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

/// The import circles of the crate whose sources are in `src`, as lists of files.
fn circles(src: &Path) -> Vec<Vec<String>> {
    let mut paths = Vec::new();
    rust_files(src, &mut paths);
    // A binary's main.rs is its own crate beside lib.rs: leave it out when there is a lib.rs.
    if src.join("lib.rs").exists() {
        paths.retain(|p| p != &src.join("main.rs"));
    }
    paths.retain(|p| !p.starts_with(src.join("bin")));
    let modules: BTreeSet<Vec<String>> = paths.iter().map(|p| module_of(src, p)).collect();
    let files: BTreeMap<Vec<String>, SourceFile> = paths
        .iter()
        .map(|p| {
            let f = parse(src, p, &modules);
            (f.module.clone(), f)
        })
        .collect();
    let mut edges: BTreeMap<Vec<String>, BTreeSet<Vec<String>>> = BTreeMap::new();
    for (module, f) in &files {
        let out = edges.entry(module.clone()).or_default();
        for used in &f.uses {
            if let Some(target) = resolve(&files, used, 0) {
                if &target != module {
                    out.insert(target);
                }
            }
        }
    }
    strongly_connected(&edges)
        .into_iter()
        .filter(|c| c.len() > 1)
        .map(|c| {
            c.iter()
                .map(|m| {
                    if m.is_empty() {
                        "lib".into()
                    } else {
                        m.join("/")
                    }
                })
                .collect()
        })
        .collect()
}

/// Tarjan's strongly connected components.
fn strongly_connected(
    edges: &BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
) -> Vec<Vec<Vec<String>>> {
    struct Tarjan<'a> {
        edges: &'a BTreeMap<Vec<String>, BTreeSet<Vec<String>>>,
        index: BTreeMap<Vec<String>, usize>,
        low: BTreeMap<Vec<String>, usize>,
        stack: Vec<Vec<String>>,
        on_stack: BTreeSet<Vec<String>>,
        next: usize,
        out: Vec<Vec<Vec<String>>>,
    }
    impl Tarjan<'_> {
        fn visit(&mut self, v: &Vec<String>) {
            self.index.insert(v.clone(), self.next);
            self.low.insert(v.clone(), self.next);
            self.next += 1;
            self.stack.push(v.clone());
            self.on_stack.insert(v.clone());
            let empty = BTreeSet::new();
            let next: Vec<Vec<String>> = self
                .edges
                .get(v)
                .unwrap_or(&empty)
                .iter()
                .cloned()
                .collect();
            for w in &next {
                if !self.index.contains_key(w) {
                    self.visit(w);
                    let l = self.low[v].min(self.low[w]);
                    self.low.insert(v.clone(), l);
                } else if self.on_stack.contains(w) {
                    let l = self.low[v].min(self.index[w]);
                    self.low.insert(v.clone(), l);
                }
            }
            if self.low[v] == self.index[v] {
                let mut component = Vec::new();
                while let Some(w) = self.stack.pop() {
                    self.on_stack.remove(&w);
                    let done = &w == v;
                    component.push(w);
                    if done {
                        break;
                    }
                }
                self.out.push(component);
            }
        }
    }
    let mut t = Tarjan {
        edges,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on_stack: BTreeSet::new(),
        next: 0,
        out: Vec::new(),
    };
    for v in edges.keys() {
        if !t.index.contains_key(v) {
            t.visit(v);
        }
    }
    t.out
}

fn workspace_crates() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let manifest = std::fs::read_to_string(root.join("Cargo.toml")).unwrap();
    let members = manifest
        .lines()
        .find(|l| l.starts_with("members"))
        .expect("a members line in the workspace manifest");
    members
        .split('"')
        .skip(1)
        .step_by(2)
        .map(|m| root.join(m).join("src"))
        .collect()
}

#[test]
fn no_crate_has_import_circles_between_its_files() {
    let mut found = Vec::new();
    let crates = workspace_crates();
    assert!(crates.len() >= 10, "members: {crates:?}");
    for src in crates {
        for circle in circles(&src) {
            found.push(format!("{}: {}", src.display(), circle.join(" ↔ ")));
        }
    }
    assert!(found.is_empty(), "import circles:\n{}", found.join("\n"));
}

#[test]
fn the_checker_sees_a_circle_and_follows_re_exports() {
    let dir = tempfile::tempdir().unwrap();
    let src = dir.path();
    std::fs::create_dir_all(src.join("session")).unwrap();
    std::fs::write(
        src.join("lib.rs"),
        "mod session;\npub use session::Actor;\n",
    )
    .unwrap();
    std::fs::write(
        src.join("session/mod.rs"),
        "mod actor;\nmod windows;\npub use actor::Actor;\n",
    )
    .unwrap();
    std::fs::write(
        src.join("session/actor.rs"),
        "use super::windows::{Done, other::{X}};\npub struct Actor;\n",
    )
    .unwrap();
    std::fs::write(
        src.join("session/windows.rs"),
        "pub struct Done;\nfn f(a: &crate::Actor) {}\n",
    )
    .unwrap();
    let found = circles(src);
    assert_eq!(
        found,
        vec![vec![
            "session/windows".to_string(),
            "session/actor".to_string()
        ]]
    );
    // Without the back edge there is none; a test module may use its file's parent.
    std::fs::write(
        src.join("session/windows.rs"),
        "pub struct Done;\n#[cfg(test)]\nmod tests { use crate::Actor; }\n",
    )
    .unwrap();
    assert!(circles(src).is_empty());
    // A crate root that calls into a child which names the root's own item is a circle too;
    // another crate's module of the same name is not.
    std::fs::write(
        src.join("lib.rs"),
        "mod session;\npub struct Config;\nfn start() { session::run(); other_crate::session::x(); }\n",
    )
    .unwrap();
    std::fs::write(
        src.join("session/mod.rs"),
        "mod actor;\nmod windows;\npub fn run(c: &crate::Config) {}\n",
    )
    .unwrap();
    assert_eq!(
        circles(src),
        vec![vec!["session".to_string(), "lib".to_string()]]
    );
    std::fs::write(
        src.join("lib.rs"),
        "mod session;\npub struct Config;\nfn start() { other_crate::session::x(); }\n",
    )
    .unwrap();
    assert!(circles(src).is_empty());
}
