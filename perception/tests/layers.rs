//! The crate's files import only downwards: each file of `src/` belongs to the layer its top
//! directory names, imports only from its own layer or lower ones, inference never imports
//! training, and no files import each other in a circle.
//!
//! Imports are the `crate::`, `super::` and `self::` paths of the library code (`use` trees
//! and paths written inline), and paths through a child module (`pub use x::Y` in a
//! `mod.rs`). Comments, string literals and `#[cfg(test)]` items are left out: a unit test
//! may reach up to check a round trip (a trained network loaded for inference). A path is
//! resolved to the deepest module file it names, so an import through a layer's `mod.rs`
//! re-exports counts as one of that `mod.rs` (and from inside the layer closes a circle).

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// The layers from the bottom up, by top directory of `src/`. The crate root (`lib.rs`)
/// is above them all.
const LAYERS: [&str; 6] = [
    "core",
    "data",
    "models",
    "training",
    "inference",
    "evaluation",
];

/// A module path from the crate root, e.g. `["inference", "segmentation", "decode"]`.
type ModPath = Vec<String>;

/// The files of the crate: module path → file, relative to `src/`.
struct Crate {
    src: PathBuf,
    files: BTreeMap<ModPath, String>,
}

impl Crate {
    fn read(src: &Path) -> Self {
        let mut files = BTreeMap::new();
        let mut stack = vec![src.to_path_buf()];
        while let Some(dir) = stack.pop() {
            let entries = fs::read_dir(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
            for entry in entries {
                let path = entry.map(|e| e.path()).unwrap_or_default();
                if path.is_dir() {
                    stack.push(path);
                } else if path.extension().is_some_and(|e| e == "rs") {
                    let rel = path.strip_prefix(src).unwrap_or(&path);
                    let rel = rel.to_string_lossy().replace('\\', "/");
                    files.insert(module_of(&rel), rel);
                }
            }
        }
        Self {
            src: src.to_path_buf(),
            files,
        }
    }

    /// The file of the deepest module that `path` (segments after the start) names, from
    /// the module `base`.
    fn resolve(&self, base: &[String], rest: &[String]) -> Option<&String> {
        let mut at: ModPath = base.to_vec();
        for seg in rest {
            let mut next = at.clone();
            next.push(seg.clone());
            if !self.files.contains_key(&next) {
                break;
            }
            at = next;
        }
        self.files.get(&at)
    }
}

/// The module path of a file relative to `src/`: `lib.rs` → `[]`, `a/mod.rs` → `[a]`,
/// `a/b.rs` → `[a, b]`.
fn module_of(rel: &str) -> ModPath {
    let mut parts: Vec<String> = rel
        .trim_end_matches(".rs")
        .split('/')
        .map(str::to_owned)
        .collect();
    if parts.last().is_some_and(|p| p == "mod" || p == "lib") {
        parts.pop();
    }
    parts
}

/// The layer of a file: its index in [`LAYERS`], or `LAYERS.len()` for the crate root;
/// `None` for a file outside every layer.
fn layer_of(module: &[String]) -> Option<usize> {
    match module.first() {
        None => Some(LAYERS.len()),
        Some(top) => LAYERS.iter().position(|l| l == top),
    }
}

/// `text` without comments, the contents of string and character literals, and
/// `#[cfg(test)]` items.
fn code_of(text: &str) -> String {
    let chars: Vec<char> = text.chars().collect();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let next = chars.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < chars.len() && chars[i] != '\n' {
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            i += 2;
            while i + 1 < chars.len() && !(chars[i] == '*' && chars[i + 1] == '/') {
                i += 1;
            }
            i += 2;
        } else if c == '"' {
            // A raw string (`r"…"`, `r#"…"#`) is left out too: its `r` and hashes stay behind.
            let raw_hashes = raw_string_hashes(&chars, i);
            i += 1;
            while i < chars.len() {
                if raw_hashes.is_none() && chars[i] == '\\' {
                    i += 2;
                    continue;
                }
                if chars[i] == '"' {
                    let hashes = raw_hashes.unwrap_or(0);
                    if (1..=hashes).all(|k| chars.get(i + k) == Some(&'#')) {
                        i += 1 + hashes;
                        break;
                    }
                }
                i += 1;
            }
            out.push_str("\"\"");
        } else if c == '\'' && is_char_literal(&chars, i) {
            i += 1;
            while i < chars.len() && chars[i] != '\'' {
                i += if chars[i] == '\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("' '");
        } else {
            out.push(c);
            i += 1;
        }
    }
    without_test_items(&out)
}

/// For a `"` at `at`: the number of `#` of a raw string opening there, `None` for a plain one.
fn raw_string_hashes(chars: &[char], at: usize) -> Option<usize> {
    let mut k = at;
    let mut hashes = 0;
    while k > 0 && chars[k - 1] == '#' {
        hashes += 1;
        k -= 1;
    }
    let raw = k > 0 && chars[k - 1] == 'r' && (k < 2 || !chars[k - 2].is_alphanumeric());
    raw.then_some(hashes)
}

/// Whether the `'` at `at` opens a character literal (not a lifetime or a label).
fn is_char_literal(chars: &[char], at: usize) -> bool {
    matches!(
        (chars.get(at + 1), chars.get(at + 2)),
        (Some('\\'), _) | (Some(_), Some('\''))
    )
}

/// `code` (without comments and literals) with every item under `#[cfg(test)]` removed: up
/// to its `;` or through its braces.
fn without_test_items(code: &str) -> String {
    let mut out = String::with_capacity(code.len());
    let mut rest = code;
    while let Some(at) = rest.find("#[cfg(test)]") {
        out.push_str(&rest[..at]);
        let item = &rest[at..];
        let mut depth = 0usize;
        let mut end = item.len();
        for (k, c) in item.char_indices() {
            match c {
                '{' => depth += 1,
                '}' => {
                    depth = depth.saturating_sub(1);
                    if depth == 0 {
                        end = k + 1;
                        break;
                    }
                }
                ';' if depth == 0 => {
                    end = k + 1;
                    break;
                }
                _ => {}
            }
        }
        rest = &item[end..];
    }
    out.push_str(rest);
    out
}

/// Every path a `use` tree names, e.g. `crate::a::{b::C, d}` → `crate::a::b::C`,
/// `crate::a::d`. `tree` has no whitespace; `as` renames are already gone.
fn expand_tree(tree: &str) -> Vec<String> {
    let Some(open) = tree.find('{') else {
        return vec![tree.to_owned()];
    };
    let prefix = &tree[..open];
    let inner = tree[open + 1..]
        .strip_suffix('}')
        .unwrap_or(&tree[open + 1..]);
    let mut parts = Vec::new();
    let (mut depth, mut start) = (0, 0);
    for (k, c) in inner.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                parts.push(&inner[start..k]);
                start = k + 1;
            }
            _ => {}
        }
    }
    parts.push(&inner[start..]);
    parts
        .into_iter()
        .filter(|p| !p.is_empty())
        .flat_map(|p| expand_tree(p).into_iter().map(|q| format!("{prefix}{q}")))
        .collect()
}

/// The paths `code` imports: those of its `use` trees, and the `crate::`, `super::` and
/// `self::` paths elsewhere, each as its segments.
fn imported_paths(code: &str) -> Vec<Vec<String>> {
    let is_ident = |c: char| c.is_alphanumeric() || c == '_';
    let mut paths = Vec::new();
    let mut rest_of_code = String::new();
    let mut rest = code;
    // `use` trees, up to their `;`.
    while let Some(at) = find_word(rest, "use") {
        rest_of_code.push_str(&rest[..at]);
        let tree_text = &rest[at + 3..];
        let end = tree_text.find(';').unwrap_or(tree_text.len());
        let mut words: Vec<&str> = Vec::new();
        let mut tokens = tree_text[..end].split_whitespace().peekable();
        while let Some(t) = tokens.next() {
            if t == "as" {
                // Drop the new name, keeping what closes the group after it.
                let name = tokens.next().unwrap_or("");
                words.push(name.trim_start_matches(is_ident));
            } else {
                words.push(t);
            }
        }
        let tree: String = words.concat();
        for path in expand_tree(tree.trim_start_matches("::")) {
            paths.push(path.split("::").map(str::to_owned).collect());
        }
        rest = &tree_text[(end + 1).min(tree_text.len())..];
    }
    rest_of_code.push_str(rest);
    // Paths written inline.
    for start in ["crate", "super", "self"] {
        let mut from = 0;
        while let Some(k) = rest_of_code[from..].find(&format!("{start}::")) {
            let at = from + k;
            from = at + start.len();
            let before = rest_of_code[..at].chars().next_back();
            if before.is_some_and(|c| is_ident(c) || c == ':') {
                continue;
            }
            let path: String = rest_of_code[at..]
                .chars()
                .take_while(|&c| is_ident(c) || c == ':')
                .collect();
            paths.push(path.split("::").map(str::to_owned).collect());
        }
    }
    paths
}

/// The byte offset of the first `word` in `text` that stands alone (not inside a name).
fn find_word(text: &str, word: &str) -> Option<usize> {
    let is_ident = |c: char| c.is_alphanumeric() || c == '_';
    let mut from = 0;
    while let Some(k) = text[from..].find(word) {
        let at = from + k;
        let before = text[..at].chars().next_back();
        let after = text[at + word.len()..].chars().next();
        if !before.is_some_and(is_ident) && !after.is_some_and(is_ident) {
            return Some(at);
        }
        from = at + word.len();
    }
    None
}

/// The file each import of the file at `module` points at, with the import as written.
fn imports_of(krate: &Crate, module: &[String], code: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    for path in imported_paths(code) {
        let segments: Vec<String> = path
            .into_iter()
            .filter(|s| !s.is_empty() && s != "*")
            .collect();
        let Some(first) = segments.first() else {
            continue;
        };
        // The module the path starts from, and the segments after it.
        let (base, rest): (ModPath, &[String]) = match first.as_str() {
            "crate" => (Vec::new(), &segments[1..]),
            "self" => (module.to_vec(), &segments[1..]),
            "super" => {
                let supers = segments.iter().take_while(|s| *s == "super").count();
                let keep = module.len().saturating_sub(supers);
                (module[..keep].to_vec(), &segments[supers..])
            }
            // A child module (`pub use x::Y` in a `mod.rs`); anything else is another crate.
            child => {
                let mut m = module.to_vec();
                m.push(child.to_owned());
                if !krate.files.contains_key(&m) {
                    continue;
                }
                (module.to_vec(), &segments[..])
            }
        };
        if let Some(target) = krate.resolve(&base, rest) {
            out.push((target.clone(), segments.join("::")));
        }
    }
    out
}

/// The first circle of imports found by a depth-first search, as its files in order.
fn find_cycle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        New,
        OnPath,
        Done,
    }
    fn visit(
        file: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        marks: &mut BTreeMap<String, Mark>,
        path: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        marks.insert(file.to_owned(), Mark::OnPath);
        path.push(file.to_owned());
        for next in graph.get(file).into_iter().flatten() {
            match marks.get(next).copied().unwrap_or(Mark::New) {
                Mark::OnPath => {
                    let from = path.iter().position(|f| f == next).unwrap_or(0);
                    let mut cycle = path[from..].to_vec();
                    cycle.push(next.clone());
                    return Some(cycle);
                }
                Mark::New => {
                    if let Some(cycle) = visit(next, graph, marks, path) {
                        return Some(cycle);
                    }
                }
                Mark::Done => {}
            }
        }
        path.pop();
        marks.insert(file.to_owned(), Mark::Done);
        None
    }
    let mut marks = BTreeMap::new();
    for file in graph.keys() {
        if marks.get(file).copied().unwrap_or(Mark::New) == Mark::New
            && let Some(cycle) = visit(file, graph, &mut marks, &mut Vec::new())
        {
            return Some(cycle);
        }
    }
    None
}

#[test]
fn files_import_only_downwards_and_never_in_a_circle() {
    let krate = Crate::read(&Path::new(env!("CARGO_MANIFEST_DIR")).join("src"));
    let mut problems = Vec::new();
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (module, file) in &krate.files {
        let Some(layer) = layer_of(module) else {
            problems.push(format!(
                "{file}: not in a layer directory ({})",
                LAYERS.join(", ")
            ));
            continue;
        };
        let text =
            fs::read_to_string(krate.src.join(file)).unwrap_or_else(|e| panic!("{file}: {e}"));
        let edges = graph.entry(file.clone()).or_default();
        for (target, import) in imports_of(&krate, module, &code_of(&text)) {
            if target == *file {
                continue;
            }
            let target_module = module_of(&target);
            let target_layer = layer_of(&target_module).unwrap_or(LAYERS.len());
            let name = |l: usize| LAYERS.get(l).copied().unwrap_or("the crate root");
            if target_layer > layer {
                problems.push(format!(
                    "{file} ({}) imports `{import}` from {target} ({}), a higher layer",
                    name(layer),
                    name(target_layer)
                ));
            }
            if name(layer) == "inference" && name(target_layer) == "training" {
                problems.push(format!(
                    "{file} imports `{import}` from {target}: inference never imports training"
                ));
            }
            edges.insert(target);
        }
    }
    if let Some(cycle) = find_cycle(&graph) {
        problems.push(format!(
            "files import each other in a circle: {}",
            cycle.join(" → ")
        ));
    }
    assert!(
        krate.files.len() > LAYERS.len(),
        "no files found under {}",
        krate.src.display()
    );
    assert!(problems.is_empty(), "\n{}", problems.join("\n"));
}

#[test]
fn use_trees_expand_and_test_items_are_left_out() {
    let code = code_of(
        "use crate::a::{b::{C, D as E}, f};\n// use crate::zz;\nlet s = \"crate::yy\";\n\
         #[cfg(test)]\nmod tests { use crate::xx; }\nfn g() { super::h::i(); }\n",
    );
    let mut paths: Vec<String> = imported_paths(&code)
        .into_iter()
        .map(|p| p.join("::"))
        .collect();
    paths.sort();
    assert_eq!(
        paths,
        [
            "crate::a::b::C",
            "crate::a::b::D",
            "crate::a::f",
            "super::h::i"
        ]
    );
}
