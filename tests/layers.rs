//! Enforces the layering of `src/`: the top-level modules form a stack, bottom first, as listed
//! in `LAYERS`. A file in top-level module `A` may name (through `crate::`, `super::` or `self::`
//! paths) only `A` itself or a module in a strictly lower layer, and the files inside one
//! top-level module must not depend on each other in a cycle. `src/main.rs`, `src/lib.rs` and
//! `src/bin/` are exempt. Every top-level module found in `src/` must appear in `LAYERS`.
//!
//! External crates are layered too: `CRATES` lists the layers that may name each dependency
//! (clap only the CLI, wgpu only the engine, the file formats only report, …), and every
//! `[dependencies]` entry of Cargo.toml must appear there.
//!
//! To change the layering, edit `LAYERS` (order is the rule). To check another tree, set
//! `LAYERS_SRC=/path/to/src`; otherwise `$CARGO_MANIFEST_DIR/src` is checked. The checker is
//! std-only and token-based (no parser crate), so it also builds with plain `rustc --test`.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// Bottom layer first: each may use only the ones before it.
const LAYERS: &[&str] = &[
    "error",
    "files",
    "model",
    "integrate",
    "engine",
    "analysis",
    "report",
    "commands",
    "cli",
];

/// The layers that may name each external crate (`*`: every layer).
const CRATES: &[(&str, &[&str])] = &[
    ("serde", &["*"]),
    ("thiserror", &["*"]),
    ("toml", &["model"]),
    ("rayon", &["integrate", "engine", "analysis", "commands"]),
    ("nalgebra", &["integrate", "analysis"]),
    ("wgpu", &["engine"]),
    ("bytemuck", &["engine"]),
    ("pollster", &["engine"]),
    ("rustfft", &["analysis"]),
    ("serde_json", &["report", "commands"]),
    ("rmp_serde", &["report"]),
    ("blake3", &["report"]),
    ("csv", &["report", "cli"]),
    ("parquet", &["report"]),
    ("plotters", &["report"]),
    ("resvg", &["report"]),
    ("tempfile", &["report"]),
    ("indicatif", &["commands"]),
    ("signal_hook", &["commands"]),
    ("libc", &["files", "commands"]),
    ("cpu_time", &["commands"]),
    ("clap", &["cli"]),
    // Feature unification only (Cargo.toml says why): no layer names them.
    ("simba", &[]),
    ("matrixmultiply", &[]),
];

fn manifest_dir() -> PathBuf {
    match option_env!("CARGO_MANIFEST_DIR") {
        Some(dir) => PathBuf::from(dir),
        None => panic!("not built by cargo: set LAYERS_SRC to the src/ directory to check"),
    }
}

#[test]
fn every_dependency_has_its_layers() {
    let toml = fs::read_to_string(manifest_dir().join("Cargo.toml")).unwrap();
    let bad = unlisted_dependencies(&toml, CRATES);
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// The `[dependencies]` of a Cargo.toml (as crate names: `-` becomes `_`) missing from `crates`.
fn unlisted_dependencies(toml: &str, crates: &[(&str, &[&str])]) -> Vec<String> {
    let mut section = "";
    let mut bad = Vec::new();
    for line in toml.lines().map(str::trim) {
        if line.starts_with('[') {
            section = line;
        } else if section == "[dependencies]" && !line.is_empty() && !line.starts_with('#') {
            let name = line.split('=').next().unwrap().trim().replace('-', "_");
            if !crates.iter().any(|(c, _)| *c == name) {
                bad.push(format!(
                    "dependency {name} is not in CRATES (add it with its layers)"
                ));
            }
        }
    }
    bad
}

/// With `autotests = false` a file of tests/ that no test target reaches never runs: every
/// `tests/*.rs` (`files`: name and text) must be a `[[test]]` path of the Cargo.toml or a module
/// (`mod name;`) of one. Returns the files reached by neither.
fn unreached_test_files(toml: &str, files: &[(String, String)]) -> Vec<String> {
    let roots: Vec<&str> = toml
        .lines()
        .filter_map(|l| l.trim().strip_prefix("path = \"tests/"))
        .filter_map(|p| p.strip_suffix('"'))
        .collect();
    let modules: BTreeSet<String> = files
        .iter()
        .filter(|(name, _)| roots.contains(&name.as_str()))
        .flat_map(|(_, text)| {
            text.lines()
                .filter_map(|l| l.trim().strip_prefix("mod "))
                .filter_map(|m| m.strip_suffix(';'))
                .map(|m| format!("{m}.rs"))
                .collect::<Vec<_>>()
        })
        .collect();
    files
        .iter()
        .map(|(name, _)| name)
        .filter(|name| !roots.contains(&name.as_str()) && !modules.contains(*name))
        .map(|name| {
            format!("tests/{name} is in no test binary (a [[test]] of Cargo.toml or its `mod`)")
        })
        .collect()
}

#[test]
fn every_test_file_is_in_a_test_binary() {
    let dir = manifest_dir();
    let toml = fs::read_to_string(dir.join("Cargo.toml")).unwrap();
    let mut files: Vec<(String, String)> = fs::read_dir(dir.join("tests"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".rs"))
        .map(|n| {
            let text = fs::read_to_string(dir.join("tests").join(&n)).unwrap();
            (n, text)
        })
        .collect();
    files.sort();
    assert!(files.len() > 4, "{files:?}");
    let bad = unreached_test_files(&toml, &files);
    assert!(bad.is_empty(), "{}", bad.join("\n"));
    // A file no root names is found, and so is one whose root is not a target.
    let toml_one = "[[test]]\nname = \"a\"\npath = \"tests/a.rs\"\n";
    let tree = |a: &str| {
        vec![
            ("a.rs".to_string(), a.to_string()),
            ("b.rs".to_string(), String::new()),
        ]
    };
    assert_eq!(
        unreached_test_files(toml_one, &tree("mod b;\n")),
        Vec::<String>::new()
    );
    assert_eq!(unreached_test_files(toml_one, &tree("mod c;\n")).len(), 1);
    assert_eq!(unreached_test_files("", &tree("mod b;\n")).len(), 2);
}

#[test]
fn src_layers_point_down_and_have_no_cycles() {
    let src = match std::env::var_os("LAYERS_SRC") {
        Some(dir) => PathBuf::from(dir),
        None => manifest_dir().join("src"),
    };
    let bad = check(&src, LAYERS, CRATES);
    assert!(
        bad.is_empty(),
        "{} layering violation(s) in {}:\n{}",
        bad.len(),
        src.display(),
        bad.join("\n")
    );
}

/// One `crate::`/`super::`/`self::` path: as written (for the message) and resolved to an
/// absolute module path (for the rules).
struct Ref {
    line: usize,
    written: String,
    target: Vec<String>,
}

struct SrcFile {
    display: String,
    module: Vec<String>,
    refs: Vec<Ref>,
    /// External crates the file names as a path root, with the line of the first use.
    externals: BTreeMap<String, usize>,
}

/// All violations under `src`, one message per offending reference or cycle.
fn check(src: &Path, layers: &[&str], crates: &[(&str, &[&str])]) -> Vec<String> {
    let files = load(src);
    if files.is_empty() {
        return vec![format!(
            "{}: no module files found; is this a crate's src/?",
            src.display()
        )];
    }
    let mut bad = Vec::new();
    let mut seen = BTreeSet::new();
    for f in &files {
        let top = f.module[0].as_str();
        if !layers.contains(&top) && seen.insert(top) {
            bad.push(format!(
                "{}: top-level module {top} is not in LAYERS (add it to LAYERS)",
                f.display
            ));
        }
    }
    files
        .iter()
        .for_each(|f| bad.extend(layer_violations(f, layers)));
    files
        .iter()
        .for_each(|f| bad.extend(crate_violations(f, crates)));
    bad.extend(cycles(&files));
    bad
}

fn crate_violations(f: &SrcFile, crates: &[(&str, &[&str])]) -> Vec<String> {
    let a = f.module[0].as_str();
    let mut bad = Vec::new();
    for (name, line) in &f.externals {
        match crates.iter().find(|(c, _)| c == name) {
            Some((_, ok)) if ok.contains(&"*") || ok.contains(&a) => {}
            Some((_, ok)) => bad.push(format!(
                "{}:{line}: {a} uses crate {name} (only {} may)",
                f.display,
                ok.join(", ")
            )),
            None => bad.push(format!(
                "{}:{line}: {a} uses crate {name}, which is not in CRATES",
                f.display
            )),
        }
    }
    bad
}

fn layer_violations(f: &SrcFile, layers: &[&str]) -> Vec<String> {
    let a = f.module[0].as_str();
    // An unlisted module has already been reported; judging its references would only add noise.
    let Some(ia) = layers.iter().position(|l| *l == a) else {
        return Vec::new();
    };
    let mut bad = Vec::new();
    for r in &f.refs {
        let Some(b) = r.target.first().map(String::as_str).filter(|b| *b != a) else {
            continue;
        };
        let why = match layers.iter().position(|l| *l == b) {
            Some(ib) if ib < ia => continue,
            Some(_) => format!("{b} is above {a}"),
            None => format!("{b} is not in LAYERS"),
        };
        bad.push(format!(
            "{}:{}: {a} -> {b} ({why}): {}",
            f.display, r.line, r.written
        ));
    }
    bad
}

/// Cycles between the file modules of each top-level module, one per back edge found.
fn cycles(files: &[SrcFile]) -> Vec<String> {
    let modules: BTreeSet<String> = files.iter().map(|f| f.module.join("::")).collect();
    // from -> to -> where the first reference making that edge is
    let mut edges: BTreeMap<String, BTreeMap<String, String>> = BTreeMap::new();
    for f in files {
        let from = f.module.join("::");
        for r in f
            .refs
            .iter()
            .filter(|r| r.target.first() == f.module.first())
        {
            // The node is the deepest file module on the path; the rest names items inside it.
            let to = (1..=r.target.len())
                .rev()
                .map(|n| r.target[..n].join("::"))
                .find(|m| modules.contains(m))
                .unwrap_or_else(|| r.target[0].clone());
            if to != from {
                let at = format!("{}:{}: {}", f.display, r.line, r.written);
                edges
                    .entry(from.clone())
                    .or_default()
                    .entry(to)
                    .or_insert(at);
            }
        }
    }
    let (mut state, mut out) = (BTreeMap::new(), Vec::new());
    for m in &modules {
        if !state.contains_key(m.as_str()) {
            visit(m, &edges, &mut state, &mut Vec::new(), &mut out);
        }
    }
    out
}

/// Depth-first search; `state` is false while a node is on the stack, true once finished.
fn visit<'g>(
    n: &'g str,
    edges: &'g BTreeMap<String, BTreeMap<String, String>>,
    state: &mut BTreeMap<&'g str, bool>,
    stack: &mut Vec<&'g str>,
    out: &mut Vec<String>,
) {
    state.insert(n, false);
    stack.push(n);
    for m in edges.get(n).into_iter().flat_map(|e| e.keys()) {
        match state.get(m.as_str()) {
            None => visit(m, edges, state, stack, out),
            Some(false) => {
                let start = stack.iter().position(|s| s == m).unwrap();
                // Start the cycle at its smallest node so each cycle has one spelling.
                let mut path = stack[start..].to_vec();
                let first = (0..path.len()).min_by_key(|&k| path[k]).unwrap();
                path.rotate_left(first);
                path.push(path[0]);
                let at: Vec<&str> = path
                    .windows(2)
                    .map(|w| edges[w[0]][w[1]].as_str())
                    .collect();
                out.push(format!("cycle {}: {}", path.join(" -> "), at.join("; ")));
            }
            Some(true) => {}
        }
    }
    stack.pop();
    state.insert(n, true);
}

/// Every `.rs` file under `src` with its module path (`a/b/mod.rs` and `a/b.rs` are both
/// `a::b`) and the references it makes; crate roots and other binaries are left out.
fn load(src: &Path) -> Vec<SrcFile> {
    let mut paths = Vec::new();
    walk(src, &mut paths);
    paths.sort();
    let mut files = Vec::new();
    for p in paths {
        let rel: Vec<String> = p
            .strip_prefix(src)
            .unwrap()
            .iter()
            .map(|s| s.to_string_lossy().into_owned())
            .collect();
        let mut module = rel.clone();
        let last = module.pop().unwrap();
        let stem = last.strip_suffix(".rs").unwrap();
        if stem != "mod" {
            module.push(stem.to_string());
        }
        if module.is_empty() || module == ["main"] || module == ["lib"] || module[0] == "bin" {
            continue;
        }
        let text = fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        let code = strip(&text);
        let refs = references(&module, &code);
        let externals = externals(&code, &refs);
        files.push(SrcFile {
            display: format!("src/{}", rel.join("/")),
            module,
            refs,
            externals,
        });
    }
    files
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for p in entries.map(|e| e.unwrap().path()) {
        if p.is_dir() {
            walk(&p, out);
        } else if p.extension().is_some_and(|e| e == "rs") {
            out.push(p);
        }
    }
}

fn is_ident_char(c: char) -> bool {
    c.is_alphanumeric() || c == '_'
}

/// Blanks out comments and string/char literals, keeping newlines so line numbers survive.
fn strip(text: &str) -> String {
    let c: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < c.len() {
        let n = skipped_len(&c, i);
        if n == 0 {
            out.push(c[i]);
            i += 1;
        } else {
            out.extend(
                c[i..i + n]
                    .iter()
                    .map(|&ch| if ch == '\n' { '\n' } else { ' ' }),
            );
            i += n;
        }
    }
    out
}

/// Length of the comment or literal starting at `i`, or 0 if none starts there.
fn skipped_len(c: &[char], i: usize) -> usize {
    let at = |k: usize| c.get(k).copied().unwrap_or('\0');
    let len_to = |k: usize| k.min(c.len()) - i;
    match (at(i), at(i + 1)) {
        ('/', '/') => return len_to((i..c.len()).find(|&k| c[k] == '\n').unwrap_or(c.len())),
        ('/', '*') => {
            let (mut k, mut depth) = (i + 2, 1); // block comments nest
            while k < c.len() && depth > 0 {
                match (c[k], at(k + 1)) {
                    ('/', '*') => (depth, k) = (depth + 1, k + 2),
                    ('*', '/') => (depth, k) = (depth - 1, k + 2),
                    _ => k += 1,
                }
            }
            return len_to(k);
        }
        _ if i > 0 && is_ident_char(c[i - 1]) => return 0, // `r`/`b` inside an identifier
        _ => {}
    }
    let mut k = i + usize::from(at(i) == 'b' && at(i + 1) == '\'');
    if at(k) == '\'' {
        return char_len(c, k).map_or(0, |n| n + k - i);
    }
    k += usize::from(matches!(at(k), 'b' | 'c'));
    let raw = at(k) == 'r';
    k += usize::from(raw);
    let hashes = (k..).take_while(|&h| raw && at(h) == '#').count();
    k += hashes;
    if at(k) != '"' {
        return 0;
    }
    k += 1;
    if raw {
        while k < c.len() && !(c[k] == '"' && (1..=hashes).all(|h| at(k + h) == '#')) {
            k += 1;
        }
        return len_to(k + 1 + hashes);
    }
    while k < c.len() && c[k] != '"' {
        k += if c[k] == '\\' { 2 } else { 1 };
    }
    len_to(k + 1)
}

/// Length of the char literal opening at `k`, or None for a lifetime or label (`'a`, `'outer:`).
fn char_len(c: &[char], k: usize) -> Option<usize> {
    let at = |j: usize| c.get(j).copied().unwrap_or('\0');
    if at(k + 1) == '\\' {
        // The escaped char may itself be a quote (`'\''`); `'\u{10FFFF}'` is the longest form.
        return (k + 3..(k + 12).min(c.len()))
            .find(|&j| c[j] == '\'')
            .map(|j| j + 1 - k);
    }
    (at(k + 1) != '\'' && at(k + 2) == '\'').then_some(3)
}

fn tokens(code: &str) -> Vec<(String, usize)> {
    let c: Vec<char> = code.chars().collect();
    let (mut out, mut i, mut line) = (Vec::new(), 0, 1);
    while i < c.len() {
        let start = i;
        if c[i].is_whitespace() {
            line += usize::from(c[i] == '\n');
            i += 1;
            continue;
        }
        if is_ident_char(c[i]) {
            i += (i..c.len()).take_while(|&j| is_ident_char(c[j])).count();
        } else {
            i += if c[i] == ':' && c.get(i + 1) == Some(&':') {
                2
            } else {
                1
            };
        }
        out.push((c[start..i].iter().collect(), line));
    }
    out
}

/// Names used as the root of a path (`name::…` not after `::` or `.`) that are not the file's
/// own: not a keyword root, not a module it declares (`mod name`), not a name it imports from
/// the crate (the last segment of a `crate::`/`super::`/`self::` path), and not a primitive or
/// std root. Whatever is left names an external crate.
fn externals(code: &str, refs: &[Ref]) -> BTreeMap<String, usize> {
    let toks = tokens(code);
    let tok = |i: usize| toks.get(i).map_or("", |t| t.0.as_str());
    let mut local: BTreeSet<&str> = refs
        .iter()
        .filter_map(|r| r.target.last().map(String::as_str))
        .collect();
    let mut in_use = false;
    for i in 0..toks.len() {
        match tok(i) {
            "mod" => {
                local.insert(tok(i + 1));
            }
            "use" => in_use = true,
            ";" => in_use = false,
            // The leaves of any use tree (`use std::sync::atomic;`) are the file's own names.
            t if in_use
                && matches!(tok(i + 1), ";" | "," | "}")
                && tok(i.wrapping_sub(1)) != "as" =>
            {
                local.insert(t);
            }
            t if in_use && tok(i.wrapping_sub(1)) == "as" => {
                local.insert(t);
            }
            _ => {}
        }
    }
    const NOT_CRATES: &[&str] = &[
        "crate", "super", "self", "Self", "std", "core", "alloc", "clippy", "rustfmt", "f32",
        "f64", "u8", "u16", "u32", "u64", "u128", "usize", "i8", "i16", "i32", "i64", "i128",
        "isize", "bool", "char", "str",
    ];
    let mut out = BTreeMap::new();
    let mut in_use = false;
    for (i, (t, line)) in toks.iter().enumerate() {
        let prev = tok(i.wrapping_sub(1));
        in_use = match (prev, t.as_str()) {
            (_, "use") => true,
            (_, ";") => false,
            _ => in_use,
        };
        // In a use tree only the first segment is a root (`use a::{b::c}` roots at a);
        // elsewhere any path start is, and `name::<T>` is a turbofish on a local function.
        let starts = if in_use {
            prev == "use"
        } else {
            !matches!(prev, "::" | ".")
        };
        let root = starts
            && tok(i + 1) == "::"
            && tok(i + 2).starts_with(|c: char| c.is_alphabetic() || matches!(c, '_' | '{' | '*'))
            && t.starts_with(|c: char| c.is_ascii_lowercase())
            && !NOT_CRATES.contains(&t.as_str())
            && !local.contains(t.as_str());
        if root {
            out.entry(t.clone()).or_insert(*line);
        }
    }
    out
}

/// The `crate::`/`super::`/`self::` paths in stripped code, resolved against `module`. Inline
/// `mod x { .. }` blocks are tracked because `super::` inside `mod tests` means the file itself.
fn references(module: &[String], code: &str) -> Vec<Ref> {
    let toks = tokens(code);
    let tok = |i: usize| toks.get(i).map_or("", |t| t.0.as_str());
    let (mut scope, mut inline, mut depth) = (module.to_vec(), Vec::new(), 0);
    let mut refs = Vec::new();
    let mut i = 0;
    while i < toks.len() {
        match tok(i) {
            "{" => depth += 1,
            "}" => {
                depth -= 1;
                if inline.last() == Some(&depth) {
                    inline.pop();
                    scope.pop();
                }
            }
            "mod" if tok(i + 2) == "{" => {
                scope.push(tok(i + 1).to_string());
                inline.push(depth);
                depth += 1;
                i += 3;
                continue;
            }
            "crate" | "super" | "self" if tok(i + 1) == "::" && tok(i.wrapping_sub(1)) != "::" => {
                i = path_root(&toks, i, &scope, &mut refs);
                continue;
            }
            _ => {}
        }
        i += 1;
    }
    refs
}

/// Resolves `crate`, `self` or a `super::super` chain at `i`, then reads the rest of the path.
fn path_root(
    toks: &[(String, usize)],
    mut i: usize,
    scope: &[String],
    out: &mut Vec<Ref>,
) -> usize {
    let mut base = scope.to_vec();
    let mut written = toks[i].0.clone();
    match written.as_str() {
        "crate" => base.clear(),
        "self" => {}
        _ => loop {
            if base.pop().is_none() {
                return i + 1; // `super` above the crate root does not compile anyway
            }
            if toks.get(i + 2).is_some_and(|t| t.0 == "super") {
                written.push_str("::super");
                i += 2;
            } else {
                break;
            }
        },
    }
    use_tree(toks, i + 1, base, written, toks[i].1, out)
}

/// Reads `::seg::seg`, `::*` or `::{tree, ..}` after a path prefix; one `Ref` per leaf.
fn use_tree(
    toks: &[(String, usize)],
    mut i: usize,
    mut path: Vec<String>,
    mut written: String,
    mut line: usize,
    out: &mut Vec<Ref>,
) -> usize {
    let tok = |i: usize| toks.get(i).map_or("", |t| t.0.as_str());
    while tok(i) == "::" {
        let seg = tok(i + 1);
        if seg == "{" {
            return group(toks, i + 2, &path, &written, out);
        }
        if seg == "*" {
            written.push_str("::*");
            i += 2;
            break;
        }
        if !seg.starts_with(|c: char| c.is_alphabetic() || c == '_') {
            break; // turbofish `::<`
        }
        path.push(seg.to_string());
        written = format!("{written}::{seg}");
        line = toks[i + 1].1;
        i += 2;
    }
    out.push(Ref {
        line,
        written,
        target: path,
    });
    i
}

/// Reads the members of a `{ .. }` use group starting at `i`; returns the index after `}`.
fn group(
    toks: &[(String, usize)],
    mut i: usize,
    path: &[String],
    written: &str,
    out: &mut Vec<Ref>,
) -> usize {
    while let Some((t, line)) = toks.get(i) {
        match t.as_str() {
            "}" => return i + 1,
            "as" => i += 2, // the rename is a local name, not a path
            "self" => {
                out.push(Ref {
                    line: *line,
                    written: written.to_string(),
                    target: path.to_vec(),
                });
                i += 1;
            }
            s if s.starts_with(|c: char| c.is_alphabetic() || c == '_') => {
                let mut p = path.to_vec();
                p.push(s.to_string());
                i = use_tree(toks, i + 1, p, format!("{written}::{s}"), *line, out);
            }
            _ => i += 1,
        }
    }
    i
}

// The checker's own tests: each builds a small tree so the real test cannot pass by finding
// nothing. They use their own layer list so that editing LAYERS does not break them.

const TEST_LAYERS: &[&str] = &[
    "error",
    "model",
    "integrate",
    "engine",
    "analysis",
    "report",
    "commands",
    "cli",
];

const TEST_CRATES: &[(&str, &[&str])] =
    &[("serde", &["*"]), ("clap", &["cli"]), ("csv", &["report"])];

/// A clean tree in the target layout; tests replace or add files to break one rule each.
const CLEAN: &[(&str, &str)] = &[
    (
        "lib.rs",
        "pub mod error;\npub mod model;\npub mod integrate;\npub mod cli;\n",
    ),
    // main.rs is skipped, so even a path that would be unknown elsewhere must not count.
    (
        "main.rs",
        "use gpusweep::cli;\nuse crate::whatever;\nfn main() { gpusweep::commands::run(); }\n",
    ),
    ("error.rs", "pub enum Error {}\n"),
    (
        "model/mod.rs",
        "pub mod config;\npub use self::config::Config;\n",
    ),
    (
        "model/config.rs",
        "use crate::error::Error;\npub struct Config;\n",
    ),
    ("integrate/mod.rs", "pub mod rk4;\n"),
    (
        "integrate/rk4.rs",
        "use crate::{error::Error, model::{self, Config as Cfg}};\n\
        pub fn step<'a>(c: &'a Cfg) -> char { let _ = crate::model::DIM; '\\'' }\n",
    ),
    (
        "engine/mod.rs",
        "pub mod cpu;\npub mod gpu;\npub trait Engine {}\n",
    ),
    (
        "engine/cpu.rs",
        "use super::Engine;\nuse crate::integrate::rk4;\n",
    ),
    ("engine/gpu/mod.rs", "pub mod host;\n"),
    (
        "engine/gpu/host.rs",
        "use super::super::Engine;\nuse crate::model::Config;\n",
    ),
    (
        "analysis/mod.rs",
        "pub mod x;\npub mod y;\npub use self::y::Z;\n",
    ),
    (
        "analysis/x.rs",
        "use super::y::Z;\nuse crate::engine::Engine;\n",
    ),
    // `super::Z` here names analysis::y itself, not analysis, so no cycle with mod.rs.
    (
        "analysis/y.rs",
        "pub struct Z;\n#[cfg(test)]\nmod tests {\n    use super::Z;\n}\n",
    ),
    (
        "report.rs",
        "use crate::analysis::x;\nuse crate::error::Error;\n",
    ),
    ("commands/mod.rs", "pub mod a;\npub mod b;\n"),
    (
        "commands/a.rs",
        "use crate::commands::b::B;\nuse crate::report;\npub struct A;\n",
    ),
    ("commands/b.rs", "pub struct B;\n"),
    (
        "cli.rs",
        "pub fn parse() -> crate::commands::a::A {\n    todo!()\n}\n",
    ),
];

/// A temporary copy of `CLEAN` with `changes` applied, removed again when dropped.
struct Fixture(PathBuf);

impl Fixture {
    fn new(changes: &[(&str, &str)]) -> Fixture {
        static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("gpusweep-layers-{}-{n}", std::process::id()));
        for (file, body) in CLEAN.iter().chain(changes) {
            let path = dir.join("src").join(file);
            fs::create_dir_all(path.parent().unwrap()).unwrap();
            fs::write(path, body).unwrap();
        }
        Fixture(dir)
    }

    fn check(&self) -> Vec<String> {
        check(&self.0.join("src"), TEST_LAYERS, TEST_CRATES)
    }
}

impl Drop for Fixture {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

fn assert_reported(bad: &[String], expected: &str) {
    assert!(
        bad.iter().any(|b| b.contains(expected)),
        "expected `{expected}` among:\n{}",
        bad.join("\n")
    );
}

#[test]
fn checker_passes_a_clean_layered_tree() {
    let bad = Fixture::new(&[]).check();
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn checker_reports_a_back_import_with_file_and_line() {
    let bad = Fixture::new(&[(
        "model/config.rs",
        "use crate::error::Error;\nuse crate::engine::Engine;\n",
    )])
    .check();
    assert_eq!(
        bad,
        ["src/model/config.rs:2: model -> engine (engine is above model): crate::engine::Engine"]
    );
}

#[test]
fn checker_ignores_comments_and_literals() {
    let hidden = "// use crate::cli::X;\n/// crate::cli::Doc\n/* crate::cli /* nested */ crate::report */\n\
        fn f<'a>(x: &'a str) -> (&'a str, char, u8) {\n    let _ = \"crate::cli::parse \\\" crate::report\";\n\
        let _ = r#\"crate::cli \"quoted\" \"#;\n    let _ = br\"crate::report\";\n    (x, '\\'', b'\"')\n}\n";
    let bad = Fixture::new(&[("integrate/rk4.rs", hidden)]).check();
    assert!(bad.is_empty(), "{}", bad.join("\n"));
    // A real reference after all of that must still be found, on the right line.
    let bad = Fixture::new(&[(
        "integrate/rk4.rs",
        &format!("{hidden}use crate::cli::Args;\n"),
    )])
    .check();
    assert_eq!(
        bad,
        ["src/integrate/rk4.rs:10: integrate -> cli (cli is above integrate): crate::cli::Args"]
    );
}

#[test]
fn checker_reports_each_member_of_a_nested_group() {
    let grouped = "use crate::{\n    model::{self, Config},\n    analysis::{self as a, x},\n};\n";
    let bad = Fixture::new(&[("integrate/rk4.rs", grouped)]).check();
    assert_eq!(
        bad,
        [
            "src/integrate/rk4.rs:3: integrate -> analysis (analysis is above integrate): \
                crate::analysis",
            "src/integrate/rk4.rs:3: integrate -> analysis (analysis is above integrate): \
                crate::analysis::x",
        ]
    );
}

#[test]
fn checker_reports_an_intra_layer_cycle_as_a_path() {
    let bad = Fixture::new(&[(
        "commands/b.rs",
        "pub struct B;\nfn f() -> crate::commands::a::A { todo!() }\n",
    )])
    .check();
    assert_eq!(
        bad,
        [
            "cycle commands::a -> commands::b -> commands::a: src/commands/a.rs:1: crate::commands::b::B; \
        src/commands/b.rs:2: crate::commands::a::A"
        ]
    );
}

#[test]
fn checker_reports_a_cycle_between_mod_rs_and_its_child() {
    let bad = Fixture::new(&[(
        "engine/mod.rs",
        "pub mod cpu;\npub mod gpu;\npub use crate::engine::cpu::Cpu;\n",
    )])
    .check();
    assert_reported(
        &bad,
        "cycle engine -> engine::cpu -> engine: src/engine/mod.rs:3",
    );
}

#[test]
fn checker_resolves_super_inside_a_layer() {
    // x -> y comes only from `super::y::Z`, so the cycle proves the edge was seen.
    let bad = Fixture::new(&[("analysis/y.rs", "pub struct Z;\nuse super::x::Q;\n")]).check();
    assert_eq!(
        bad,
        [
            "cycle analysis::x -> analysis::y -> analysis::x: src/analysis/x.rs:1: super::y::Z; \
        src/analysis/y.rs:2: super::x::Q"
        ]
    );
}

#[test]
fn checker_resolves_super_from_mod_rs_to_the_top_level() {
    let bad = Fixture::new(&[(
        "analysis/mod.rs",
        "pub mod x;\npub mod y;\nuse super::report::W;\n",
    )])
    .check();
    assert_eq!(
        bad,
        ["src/analysis/mod.rs:3: analysis -> report (report is above analysis): super::report::W"]
    );
}

#[test]
fn checker_rejects_modules_missing_from_layers() {
    let bad = Fixture::new(&[
        ("plot.rs", "pub fn plot() {}\n"),
        ("report.rs", "use crate::nowhere::X;\n"),
    ])
    .check();
    assert_eq!(
        bad,
        [
            "src/plot.rs: top-level module plot is not in LAYERS (add it to LAYERS)",
            "src/report.rs:1: report -> nowhere (nowhere is not in LAYERS): crate::nowhere::X",
        ]
    );
}

#[test]
fn checker_fails_on_a_directory_without_sources() {
    let bad = check(
        &std::env::temp_dir().join("gpusweep-layers-does-not-exist"),
        TEST_LAYERS,
        TEST_CRATES,
    );
    assert_reported(&bad, "no module files found");
}

#[test]
fn checker_reports_a_lower_layer_naming_the_clis_crate() {
    let bad = Fixture::new(&[(
        "model/config.rs",
        "use crate::error::Error;\n#[derive(clap::ValueEnum)]\npub enum Config { A }\n",
    )])
    .check();
    assert_eq!(
        bad,
        ["src/model/config.rs:2: model uses crate clap (only cli may)"]
    );
}

#[test]
fn checker_reports_a_crate_missing_from_the_table() {
    let bad = Fixture::new(&[(
        "report.rs",
        "use plotters::prelude::*;\nuse crate::analysis::x;\n",
    )])
    .check();
    assert_eq!(
        bad,
        ["src/report.rs:1: report uses crate plotters, which is not in CRATES"]
    );
}

#[test]
fn checker_tells_a_local_module_from_a_crate_of_its_name() {
    // `csv` is a module of report here: the commands layer may use it, though the csv crate is
    // report's alone; std paths and names imported from std are no crates either.
    let uses = "use crate::report::csv;\nuse std::sync::atomic;\n\
        fn f() { csv::write(); let _ = atomic::Ordering::Relaxed; let _ = f64::consts::PI; }\n";
    let bad = Fixture::new(&[("commands/b.rs", uses)]).check();
    assert!(bad.is_empty(), "{}", bad.join("\n"));
    // Named without the import, it is the crate.
    let bad = Fixture::new(&[(
        "commands/b.rs",
        "fn f() { csv::Writer::from_path(\"x\"); }\n",
    )])
    .check();
    assert_eq!(
        bad,
        ["src/commands/b.rs:1: commands uses crate csv (only report may)"]
    );
}

#[test]
fn checker_reports_a_dependency_missing_from_the_table() {
    let toml = "[package]\nname = \"x\"\n[dependencies]\nserde = \"1\"\nsignal-hook = \"0.3\"\n\
        # a comment\n[dev-dependencies]\nproptest = \"1\"\n";
    assert_eq!(
        unlisted_dependencies(toml, TEST_CRATES),
        ["dependency signal_hook is not in CRATES (add it with its layers)"]
    );
}
