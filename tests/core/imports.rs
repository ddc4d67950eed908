//! Who may import whom, read from the code itself: every file under `src/` says in its module
//! docs which parts of the crate it uses (`//! May import: sim::{input, race}, net::messages,
//! serde.`), and this test fails on a `crate::` path (or, in the binary, a `lockrace::` path)
//! that its line does not list. On top of that, the folder rules of `docs/architecture.md`
//! (what `client/ui`, `peer`, `record`, `net` and `transport` must never use, who may use
//! `harness`) and no circles between the crate's top-level modules.
//!
//! Entries of a "May import" line: a module path (`peer::node`, `sim`), a brace group
//! (`peer::{node, lan}`), external crates (`serde`, ignored here), remarks in parentheses
//! (ignored), or `everything in the crate`; the line goes on over the next `//!` lines until
//! one ends with a full stop, and an entry must name a module the crate has. A file may always
//! use its own folder's modules. Paths are read as the compiler resolves them: `crate::`,
//! `super::` and `self::` (inline `mod x { .. }` blocks counted), and what a `use super::*;`
//! brings in from the parent's `use crate::..` imports counts as the child's own use. Inside a
//! folder, no two of its modules may use each other, directly or round a circle, by the paths
//! they write (`crate::`, `super::x`); the files of a folder that share their parent's names
//! through `use super::*;` (`net::session`: one type's impl spread over files by concern, as
//! rapier's pipeline is) are one unit to it, checked against their lines but not for circles.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use crate::common;

/// The crate's top-level modules (a `May import` entry naming one of these is a crate path).
const CRATE_MODULES: &[&str] = &[
    "assets",
    "audio",
    "baseline",
    "cli",
    "client",
    "commands",
    "harness",
    "net",
    "peer",
    "record",
    "render",
    "sim",
    "tools",
    "transport",
];

/// Paths a folder must never use, whatever its files' lines say, with the reason.
const FOLDER_RULES: &[(&str, &[&str], &str)] = &[
    (
        "src/client/ui",
        &[
            "crate::peer",
            "crate::net::session",
            "std::thread",
            "std::net",
            "crate::transport",
        ],
        "screens ask by actions; they own no peer, session, socket or thread",
    ),
    (
        "src/peer",
        &["crate::client", "crate::tools", "crate::harness"],
        "a peer runs without the game or the tools",
    ),
    (
        "src/record",
        &["crate::peer", "crate::client", "crate::tools", "crate::net"],
        "a replay verifies from the sim and assets alone",
    ),
    (
        "src/assets",
        &[
            "crate::net",
            "crate::peer",
            "crate::client",
            "crate::tools",
            "crate::record",
        ],
        "assets describe races (sim::setup::SetupDesc) without the protocol",
    ),
    (
        "src/net",
        &[
            "crate::peer",
            "crate::client",
            "crate::tools",
            "crate::record",
            "crate::harness",
            "crate::render",
        ],
        "the protocol is sans-I/O",
    ),
    (
        "src/transport",
        &[
            "crate::sim",
            "crate::net",
            "crate::peer",
            "crate::client",
            "crate::tools",
            "crate::harness",
        ],
        "transports move bytes and know nothing of what they carry",
    ),
    (
        "src/render",
        VIEW_READERS,
        "rendering reads views; it never holds a mutable sim",
    ),
    (
        "src/audio",
        VIEW_READERS,
        "sound hears views; it never holds a mutable sim",
    ),
];

/// What the layers that only read race views (the picture, the sound) must not use.
const VIEW_READERS: &[&str] = &[
    "crate::net",
    "crate::transport",
    "crate::peer",
    "crate::client",
    "crate::tools",
    "crate::harness",
    "&mut Sim",
];

/// The code of a file without comments (line comments; doc comments included).
fn code_of(text: &str) -> String {
    text.lines()
        .map(|line| line.split("//").next().unwrap_or(""))
        .collect::<Vec<_>>()
        .join("\n")
}

/// `a::{b, c::{d, e}}` -> `a::b`, `a::c::d`, `a::c::e` (spaces ignored; `self` names the group).
fn expand(path: &str) -> Vec<String> {
    let path: String = path.chars().filter(|c| !c.is_whitespace()).collect();
    let Some(open) = path.find('{') else {
        return vec![path];
    };
    let prefix = &path[..open];
    let inner = &path[open + 1..path.rfind('}').unwrap_or(path.len())];
    let mut parts = Vec::new();
    let (mut depth, mut start) = (0, 0);
    for (i, c) in inner.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                parts.push(&inner[start..i]);
                start = i + 1;
            }
            _ => {}
        }
    }
    parts.push(&inner[start..]);
    parts
        .into_iter()
        .filter(|p| !p.is_empty())
        .flat_map(|p| {
            expand(p).into_iter().map(move |e| {
                if e == "self" {
                    prefix.trim_end_matches("::").to_string()
                } else {
                    format!("{prefix}{e}")
                }
            })
        })
        .collect()
}

/// The crate paths a "May import" line allows, or `None` for "everything in the crate".
fn allowed(line: &str) -> Option<Vec<String>> {
    if line.contains("everything in the crate") {
        return None;
    }
    // Remarks in parentheses go; commas inside braces do not split entries.
    let mut text = String::new();
    let mut paren = 0;
    for c in line.trim_end_matches('.').chars() {
        match c {
            '(' => paren += 1,
            ')' => paren -= 1,
            _ if paren == 0 => text.push(c),
            _ => {}
        }
    }
    let mut entries = Vec::new();
    let (mut depth, mut start) = (0, 0);
    for (i, c) in text.char_indices() {
        match c {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' | ';' if depth == 0 => {
                entries.push(text[start..i].to_string());
                start = i + 1;
            }
            _ => {}
        }
    }
    entries.push(text[start..].to_string());
    let mut paths = Vec::new();
    for entry in entries {
        let entry = entry
            .trim()
            .trim_start_matches("lockrace::")
            .trim_start_matches("lockrace");
        let entry = if entry.is_empty() { "" } else { entry };
        for path in expand(entry) {
            // `tools::tradeoff's figures` names a module with a remark.
            let path = path.split('\'').next().unwrap_or("").to_string();
            let first = path.split("::").next().unwrap_or("");
            if CRATE_MODULES.contains(&first) {
                paths.push(path);
            }
        }
    }
    Some(paths)
}

/// Every `crate::` path the code uses (and `lockrace::` paths where `binary` is set), with
/// brace groups expanded, as module paths without the prefix.
fn used_paths(code: &str, binary: bool) -> Vec<String> {
    let prefixes: &[&str] = if binary { &["lockrace::"] } else { &["crate::"] };
    let mut found = Vec::new();
    for prefix in prefixes {
        let mut rest = code;
        while let Some(at) = rest.find(prefix) {
            // Not the tail of a longer name (`mycrate::`).
            let before = rest[..at].chars().last();
            let start = at + prefix.len();
            let tail = &rest[start..];
            rest = tail;
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
                continue;
            }
            // The path: names and `::`, and a brace group (spaces and commas inside it).
            let path = path_at(tail, 0).trim_end_matches(':');
            found.extend(expand(path).into_iter().filter(|p| !p.is_empty()));
        }
    }
    found
}

/// Whether module path `path` lies under `prefix` (segment-wise).
fn under(path: &str, prefix: &str) -> bool {
    path == prefix || path.starts_with(&format!("{prefix}::"))
}

/// The module path of a file under `src/` (`src/net/session/host.rs` -> `net::session::host`).
fn module_of(rel: &Path) -> String {
    let mut parts: Vec<String> = rel
        .iter()
        .skip(1)
        .map(|p| p.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if parts.last().is_some_and(|p| p == "mod") {
        parts.pop();
    }
    parts.join("::")
}

/// The "May import" line of a file's module docs, with its continuation lines (the next `//!`
/// lines until one ends with a full stop), or `None` when it has none.
fn may_import_line(text: &str) -> Option<String> {
    let mut lines = text
        .lines()
        .take_while(|l| l.starts_with("//!") || l.trim().is_empty() || l.starts_with("#!"));
    let mut line = lines
        .find_map(|l| l.strip_prefix("//! May import:"))?
        .trim()
        .to_string();
    for next in lines {
        let Some(more) = next.strip_prefix("//!").map(str::trim) else {
            break;
        };
        if line.ends_with('.') || more.is_empty() {
            break;
        }
        line.push(' ');
        line.push_str(more);
    }
    Some(line)
}

/// Whether the crate has the module `path` names (an item's name after a module is fine: it
/// starts with a capital, as types and constants do).
fn names_a_module(path: &str) -> bool {
    let mut dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src");
    for segment in path.split("::") {
        if segment == "*" {
            return true;
        }
        // `a/b/mod.rs` or `a/b.rs` (whose submodules, if any, are in `a/b/`).
        if dir.join(segment).join("mod.rs").exists() || dir.join(format!("{segment}.rs")).exists() {
            dir = dir.join(segment);
        } else {
            return segment.starts_with(|c: char| c.is_ascii_uppercase());
        }
    }
    true
}

/// The module a `super::`/`self::` path names from `module` (with the inline modules `inline`
/// open where it is written), the prefix resolved: `super::super::client` in `sim::race` is
/// `client`.
fn resolve(path: &str, module: &str, inline: &[String]) -> String {
    let mut base: Vec<&str> = module.split("::").filter(|s| !s.is_empty()).collect();
    base.extend(inline.iter().map(String::as_str));
    let mut rest = path;
    loop {
        if let Some(r) = rest.strip_prefix("super::") {
            base.pop();
            rest = r;
        } else if let Some(r) = rest.strip_prefix("self::") {
            rest = r;
        } else {
            break;
        }
    }
    let rest = rest.trim_end_matches(':');
    match (base.is_empty(), rest.is_empty()) {
        (_, true) => base.join("::"),
        (true, false) => rest.to_string(),
        (false, false) => format!("{}::{rest}", base.join("::")),
    }
}

/// The end of the string literal starting at `i` (a `"`), escapes skipped.
fn skip_string(b: &[u8], i: usize) -> usize {
    let mut j = i + 1;
    while j < b.len() && b[j] != b'"' {
        j += if b[j] == b'\\' { 2 } else { 1 };
    }
    j + 1
}

/// The end of a char literal starting at `i` (`'x'`, `'\n'`), or none (a lifetime).
fn char_literal_end(b: &[u8], i: usize) -> Option<usize> {
    match b.get(i + 1..i + 4) {
        Some([b'\\', _, b'\'']) => Some(i + 4),
        Some([c, b'\'', _]) if *c != b'\\' => Some(i + 3),
        _ => match b.get(i + 1..i + 3) {
            Some([c, b'\'']) if *c != b'\\' => Some(i + 3),
            _ => None,
        },
    }
}

fn is_ident(c: u8) -> bool {
    c.is_ascii_alphanumeric() || c == b'_'
}

/// The path written from `at` on: names, `::` and a brace group (spaces and commas inside it).
fn path_at(code: &str, at: usize) -> &str {
    let tail = &code[at..];
    let (mut end, mut depth) = (0, 0);
    for (i, c) in tail.char_indices() {
        let part = match c {
            '{' => {
                depth += 1;
                true
            }
            '}' if depth > 0 => {
                depth -= 1;
                true
            }
            c if c.is_alphanumeric() || c == '_' || c == ':' => true,
            c if depth > 0 && (c.is_whitespace() || c == ',') => true,
            _ => false,
        };
        if !part {
            break;
        }
        end = i + c.len_utf8();
        if c == '}' && depth == 0 {
            break;
        }
    }
    &tail[..end]
}

/// Every `super::` and `self::` path of the code of `module`'s file, resolved to a module path
/// (inline `mod x { .. }` blocks move `super` as they do for the compiler).
fn relative_paths(code: &str, module: &str) -> Vec<String> {
    let b = code.as_bytes();
    let (mut i, mut depth) = (0, 0usize);
    let mut inline: Vec<(String, usize)> = Vec::new();
    let mut pending_mod: Option<String> = None;
    let mut found = Vec::new();
    while i < b.len() {
        match b[i] {
            b'"' => {
                i = skip_string(b, i);
                continue;
            }
            b'\'' => {
                if let Some(end) = char_literal_end(b, i) {
                    i = end;
                    continue;
                }
            }
            b'{' => {
                depth += 1;
                if let Some(name) = pending_mod.take() {
                    inline.push((name, depth));
                }
            }
            b'}' => {
                if inline.last().is_some_and(|(_, d)| *d == depth) {
                    inline.pop();
                }
                depth = depth.saturating_sub(1);
            }
            b';' => pending_mod = None,
            _ => {}
        }
        if is_ident(b[i]) && (i == 0 || !is_ident(b[i - 1])) {
            let len = b[i..].iter().take_while(|c| is_ident(**c)).count();
            let word = &code[i..i + len];
            let after_colons = i >= 2 && &code[i - 2..i] == "::";
            if word == "mod" {
                let rest = code[i + len..].trim_start();
                let name: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
                pending_mod = (!name.is_empty()).then_some(name);
            } else if (word == "super" || word == "self") && !after_colons && code[i + len..].starts_with("::") {
                let names: Vec<String> = inline.iter().map(|(n, _)| n.clone()).collect();
                let path = path_at(code, i);
                let (prefix, group) = match path.find('{') {
                    Some(open) => (&path[..open], &path[open..]),
                    None => (path, ""),
                };
                let resolved = resolve(prefix, module, &names);
                let joined = match (resolved.is_empty(), group.is_empty()) {
                    (_, true) => resolved,
                    (true, false) => group.to_string(),
                    (false, false) => format!("{resolved}::{group}"),
                };
                found.extend(expand(&joined).into_iter().filter(|p| !p.is_empty()));
                i += path.len().max(len);
                continue;
            }
            i += len;
            continue;
        }
        i += 1;
    }
    found
}

/// What a top-level `use crate::..;` (or `pub use`) of `parent_code` brings in: (the name it
/// goes by, its crate path).
fn crate_imports(parent_code: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut rest = parent_code;
    while let Some(at) = rest.find("use crate::") {
        let line_start = rest[..at].rfind('\n').map_or(0, |n| n + 1);
        let top_level = !rest[line_start..at].starts_with(char::is_whitespace);
        let tail = &rest[at + "use crate::".len()..];
        let end = tail.find(';').unwrap_or(tail.len());
        if top_level {
            let statement = tail[..end].replace(" as ", "@");
            for path in expand(&statement) {
                let (path, alias) = match path.split_once('@') {
                    Some((p, a)) => (p.to_string(), a.to_string()),
                    None => (path.clone(), path.rsplit("::").next().unwrap_or("").to_string()),
                };
                if !alias.is_empty() && alias != "*" {
                    out.push((alias, path));
                }
            }
        }
        rest = &tail[end..];
    }
    out
}

/// Whether `word` occurs in `code` as a whole identifier.
fn mentions(code: &str, word: &str) -> bool {
    code.match_indices(word).any(|(at, _)| {
        let before = code[..at].bytes().last();
        let after = code[at + word.len()..].bytes().next();
        !before.is_some_and(is_ident) && !after.is_some_and(is_ident)
    })
}

/// The file of module `module` among `files`, if it has one.
fn file_of<'a>(module: &str, files: &'a [(PathBuf, String)]) -> Option<&'a str> {
    files
        .iter()
        .find(|(rel, _)| module_of(rel) == module && !rel.starts_with("src/main.rs"))
        .map(|(_, text)| text.as_str())
}

/// The crate paths a file uses: `crate::` (or the binary's `lockrace::`) paths, resolved
/// `super::`/`self::` paths, and what a top-level `use super::*;` brings in from the parent's
/// crate imports that the file names (`parent`: the parent module's file, if any).
fn all_used_paths(rel: &Path, text: &str, parent: &[&str]) -> Vec<String> {
    let binary = rel.starts_with("src/commands") || rel == Path::new("src/main.rs");
    let module = module_of(rel);
    let code = code_of(text);
    let mut paths = used_paths(&code, binary);
    if !binary {
        paths.extend(relative_paths(&code, &module));
    }
    if has_glob(&code) {
        for parent in parent {
            for (name, path) in crate_imports(&code_of(parent)) {
                if mentions(&code, &name) {
                    paths.push(path);
                }
            }
        }
    }
    paths
}

/// Whether the code brings in everything of its parent module at the top level
/// (`use super::*;`, `pub use super::*;`, `pub(crate) use super::*;`).
fn has_glob(code: &str) -> bool {
    code.lines().any(|l| {
        let l = l.trim_end();
        l.ends_with("use super::*;") && !l.starts_with(char::is_whitespace) && l.split_whitespace().count() <= 3
    })
}

/// The files a glob of the module of `rel` reaches: its parent's, and on up while each of them
/// has a glob of its own (`session/tests/admission.rs` sees `session/mod.rs`'s imports through
/// `session/tests/mod.rs`).
fn glob_parents<'a>(rel: &Path, files: &'a [(PathBuf, String)]) -> Vec<&'a str> {
    let mut found = Vec::new();
    let mut module = module_of(rel);
    while !module.is_empty() {
        let parent = resolve("super::", &module, &[]);
        let Some(text) = file_of(&parent, files) else { break };
        found.push(text);
        if !has_glob(&code_of(text)) {
            break;
        }
        module = parent;
    }
    found
}

/// The import violations of one file: `rel` its path under the package, `text` its contents,
/// `parent` its parent module's file (what a `use super::*;` brings in).
fn violations_with(rel: &Path, text: &str, parent: &[&str]) -> Vec<String> {
    let module = module_of(rel);
    let Some(line) = may_import_line(text) else {
        return vec![format!(
            "{}: no `//! May import:` line in its module docs",
            rel.display()
        )];
    };
    let Some(allowed) = allowed(&line) else {
        return Vec::new();
    };
    let mut report = BTreeSet::new();
    for entry in allowed.iter().filter(|a| !names_a_module(a)) {
        report.insert(format!(
            "{}: its `May import:` line names `{entry}`, which is not a module of the crate",
            rel.display()
        ));
    }
    // A file may use its own folder's modules (siblings and their children) and its own.
    let folder = if rel.file_name().is_some_and(|f| f == "mod.rs") {
        module.clone()
    } else {
        module
            .rsplit_once("::")
            .map_or(String::new(), |(parent, _)| parent.to_string())
    };
    for path in all_used_paths(rel, text, parent) {
        let first = path.split("::").next().unwrap_or("");
        if !CRATE_MODULES.contains(&first) {
            continue; // an item of the crate root, or a path inside the file
        }
        let own = !folder.is_empty() && under(&path, &folder) || under(&path, &module);
        if own || allowed.iter().any(|a| under(&path, a)) {
            continue;
        }
        report.insert(format!(
            "{}: uses `{path}`, which its `May import:` line does not list",
            rel.display()
        ));
    }
    report.into_iter().collect()
}

/// [`violations_with`] for a file whose parent brings it nothing.
fn violations(rel: &Path, text: &str) -> Vec<String> {
    violations_with(rel, text, &[])
}

/// The files of the package's `src/`, as (path relative to the package, text).
fn sources() -> Vec<(PathBuf, String)> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    common::rust_files(&root.join("src"), &mut files);
    files.sort();
    files
        .into_iter()
        .map(|f| {
            let text = std::fs::read_to_string(&f).unwrap();
            (f.strip_prefix(&root).unwrap().to_path_buf(), text)
        })
        .collect()
}

#[test]
fn every_file_imports_only_what_its_line_lists() {
    let files = sources();
    assert!(files.len() > 60, "expected the crate's sources, found {}", files.len());
    let report: Vec<String> = files
        .iter()
        .flat_map(|(rel, text)| violations_with(rel, text, &glob_parents(rel, &files)))
        .collect();
    assert!(
        report.is_empty(),
        "imports outside their `May import:` lines:\n{}",
        report.join("\n")
    );
}

#[test]
fn folders_keep_their_rules() {
    let mut report = Vec::new();
    for (rel, text) in sources() {
        let code = code_of(&text);
        // `super::` paths count as what they name.
        let resolved: Vec<String> = relative_paths(&code, &module_of(&rel))
            .into_iter()
            .map(|p| format!("crate::{p}"))
            .collect();
        for (folder, forbidden, why) in FOLDER_RULES {
            if !rel.starts_with(folder) {
                continue;
            }
            for needle in *forbidden {
                let by_super = resolved.iter().any(|p| p.starts_with(needle));
                if code.contains(needle) || by_super {
                    report.push(format!("{}: `{needle}`: {why}", rel.display()));
                }
            }
        }
        // Nothing in the library imports the harness but the tools (and tests and fuzz/).
        if !rel.starts_with("src/harness") && !rel.starts_with("src/tools") && code.contains("crate::harness") {
            report.push(format!(
                "{}: `crate::harness` is for tests, fuzz/ and tools only",
                rel.display()
            ));
        }
    }
    assert!(report.is_empty(), "folder rules broken:\n{}", report.join("\n"));
}

/// The top-level module graph of the library (who uses whom), from the code.
fn module_graph() -> BTreeMap<String, BTreeSet<String>> {
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (rel, text) in sources() {
        if rel.starts_with("src/commands") || rel == Path::new("src/main.rs") || rel == Path::new("src/lib.rs") {
            continue;
        }
        let from = module_of(&rel).split("::").next().unwrap_or("").to_string();
        for path in used_paths(&code_of(&text), false) {
            let to = path.split("::").next().unwrap_or("").to_string();
            if to != from && CRATE_MODULES.contains(&to.as_str()) {
                graph.entry(from.clone()).or_default().insert(to);
            }
        }
    }
    graph
}

/// A circle in `graph`, if any, as the modules along it.
fn find_circle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        path: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) -> Option<Vec<String>> {
        if let Some(at) = path.iter().position(|n| n == node) {
            let mut circle = path[at..].to_vec();
            circle.push(node.to_string());
            return Some(circle);
        }
        if done.contains(node) {
            return None;
        }
        path.push(node.to_string());
        for next in graph.get(node).into_iter().flatten() {
            if let Some(c) = visit(next, graph, path, done) {
                return Some(c);
            }
        }
        path.pop();
        done.insert(node.to_string());
        None
    }
    let mut done = BTreeSet::new();
    graph.keys().find_map(|n| visit(n, graph, &mut Vec::new(), &mut done))
}

#[test]
fn no_import_circles_between_top_level_modules() {
    let graph = module_graph();
    assert!(
        graph.contains_key("peer") && graph.contains_key("client"),
        "graph: {graph:?}"
    );
    if let Some(circle) = find_circle(&graph) {
        panic!("import circle: {}", circle.join(" -> "));
    }
}

/// Inside each folder of the library, who uses whom among its modules (files and subfolders,
/// the folder's own `mod.rs` aside: it is the folder's face), from the code: folder -> module
/// -> the modules of the same folder it uses.
type FolderGraphs = BTreeMap<String, BTreeMap<String, BTreeSet<String>>>;

fn folder_graphs(files: &[(PathBuf, String)]) -> FolderGraphs {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src");
    let is_child = |folder: &str, key: &str| {
        let dir = folder
            .split("::")
            .filter(|s| !s.is_empty())
            .fold(src.clone(), |d, s| d.join(s));
        dir.join(format!("{key}.rs")).exists() || dir.join(key).join("mod.rs").exists()
    };
    let mut graphs = FolderGraphs::new();
    for (rel, text) in files {
        if rel.starts_with("src/commands") || rel == Path::new("src/main.rs") || rel == Path::new("src/lib.rs") {
            continue;
        }
        let module = module_of(rel);
        let segments: Vec<&str> = module.split("::").collect();
        for depth in 1..segments.len() {
            let folder = segments[..depth].join("::");
            let from = segments[depth].to_string();
            for path in all_used_paths(rel, text, &[]) {
                let Some(rest) = path.strip_prefix(&format!("{folder}::")) else {
                    continue;
                };
                let to = rest.split("::").next().unwrap_or("").to_string();
                if to != from && is_child(&folder, &to) {
                    graphs
                        .entry(folder.clone())
                        .or_default()
                        .entry(from.clone())
                        .or_default()
                        .insert(to);
                }
            }
        }
    }
    graphs
}

#[test]
fn no_import_circles_inside_folders() {
    let files = sources();
    let graphs = folder_graphs(&files);
    assert!(
        graphs.contains_key("render") && graphs.contains_key("peer"),
        "graphs: {graphs:?}"
    );
    let circles: Vec<String> = graphs
        .iter()
        .filter_map(|(folder, graph)| find_circle(graph).map(|c| format!("in {folder}: {}", c.join(" -> "))))
        .collect();
    assert!(
        circles.is_empty(),
        "import circles inside folders:\n{}",
        circles.join("\n")
    );
}

#[test]
fn the_checker_reads_super_paths_globs_and_continuation_lines() {
    // `super::super::client` from the sim is the client, however it is spelled.
    let race = Path::new("src/sim/race.rs");
    let sneaky = "//! Race.\n//! May import: sim::input.\n\nuse super::super::client::game::Game;\n";
    let found = violations(race, sneaky);
    assert!(
        found.len() == 1 && found[0].contains("`client::game::Game`"),
        "{found:?}"
    );
    let fine =
        "//! Race.\n//! May import: sim::input.\n\nuse super::input::PlayerInput;\nmod tests {\n    use super::*;\n}\n";
    assert!(violations(race, fine).is_empty(), "{:?}", violations(race, fine));
    // Inside an inline module, `super` is the file's module.
    let inline = "//! Race.\n//! May import: sim::input.\n\nmod tests {\n    use super::super::input::X;\n}\n";
    assert!(violations(race, inline).is_empty(), "{:?}", violations(race, inline));
    // What `use super::*;` brings in from the parent's imports is the child's own use.
    let child = Path::new("src/net/session/host.rs");
    let parent = "//! Session.\n//! May import: sim, peer.\nuse crate::sim::time::Tick;\nuse crate::peer::node::{Node as PeerNode, NodeError};\n";
    let uses_tick = "//! Host.\n//! May import: sim::time.\nuse super::*;\nfn f(_: Tick) {}\n";
    assert!(violations_with(child, uses_tick, &[parent]).is_empty());
    let uses_node = "//! Host.\n//! May import: sim::time.\nuse super::*;\nfn f(_: Tick, _: PeerNode) {}\n";
    let found = violations_with(child, uses_node, &[parent]);
    assert!(found.len() == 1 && found[0].contains("`peer::node::Node`"), "{found:?}");
    // A May-import line goes on over the next lines until a full stop; every entry, those
    // on a continuation too, must name a module of the crate.
    let hud = Path::new("src/client/ui/hud.rs");
    let continued =
        "//! HUD.\n//! May import: egui, sim::view,\n//! net::messages.\n\nuse crate::net::messages::LobbyEntry;\n";
    assert!(
        violations(hud, continued).is_empty(),
        "{:?}",
        violations(hud, continued)
    );
    let misspelt = "//! HUD.\n//! May import: egui, sim::view,\n//! net::mesages.\n\nuse crate::sim::view::RaceView;\n";
    let found = violations(hud, misspelt);
    assert!(found.len() == 1 && found[0].contains("`net::mesages`"), "{found:?}");
    // Two globs up: a grandparent's import used through `use super::*;` twice.
    let grand = "//! Session.\n//! May import: net::secure.\nuse crate::net::secure::Inbound;\n";
    let middle = "//! Tests.\n//! May import: net::session.\nuse super::*;\n";
    let leaf = Path::new("src/net/session/tests/admission.rs");
    let uses_inbound = "//! Admission.\n//! May import: net::session.\nuse super::*;\nfn f(_: Inbound) {}\n";
    let found = violations_with(leaf, uses_inbound, &[middle, grand]);
    assert!(
        found.len() == 1 && found[0].contains("`net::secure::Inbound`"),
        "{found:?}"
    );
    // An entry naming a submodule a file module does not have is wrong too.
    let window = "//! X.\n//! May import: client::window::kep.\n";
    assert_eq!(violations(hud, window).len(), 1, "{:?}", violations(hud, window));
    // Folders: a module using a sibling that uses it back is a circle.
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    g.entry("gpu".into()).or_default().insert("look".into());
    assert!(find_circle(&g).is_none());
    g.entry("look".into()).or_default().insert("gpu".into());
    assert_eq!(find_circle(&g).unwrap(), ["gpu", "look", "gpu"]);
}

#[test]
fn the_import_checker_catches_what_it_claims_to() {
    let ui = Path::new("src/client/ui/hud.rs");
    let ok = "//! HUD.\n//! May import: egui, client::game, sim::{view, race}.\n\nuse crate::sim::view::RaceView;\nuse crate::client::game::NetLine;\n";
    assert!(violations(ui, ok).is_empty(), "{:?}", violations(ui, ok));
    // A deliberately wrong import: the HUD reaching into the running peer.
    let wrong = format!("{ok}use crate::peer::node::Node;\n");
    assert_eq!(violations(ui, &wrong).len(), 1, "{:?}", violations(ui, &wrong));
    // Inside a brace group, too, and a path written inline.
    let grouped = format!("{ok}use crate::{{sim::race::RaceType, net::session::Session}};\n");
    assert!(violations(ui, &grouped)[0].contains("net::session::Session"));
    let inline = format!("{ok}fn f() {{ let _ = crate::transport::MAX_DATAGRAM; }}\n");
    assert!(violations(ui, &inline)[0].contains("transport::MAX_DATAGRAM"));
    // Comments do not count; a missing line does.
    assert!(violations(ui, &format!("{ok}// crate::peer::node in a comment\n")).is_empty());
    assert_eq!(violations(ui, "//! HUD.\nuse crate::sim::view::RaceView;\n").len(), 1);
    // The binary's files are read for `lockrace::` paths.
    let cmd = Path::new("src/commands/sim.rs");
    let bin = "//! sim.\n//! May import: lockrace::{cli, peer::headless}, anyhow.\n\nuse lockrace::tools::bench;\n";
    assert_eq!(violations(cmd, bin).len(), 1);
    // Circles are found.
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    g.entry("a".into()).or_default().insert("b".into());
    g.entry("b".into()).or_default().insert("c".into());
    assert!(find_circle(&g).is_none());
    g.entry("c".into()).or_default().insert("a".into());
    assert_eq!(find_circle(&g).unwrap(), ["a", "b", "c", "a"]);
}

#[test]
fn expansion_of_groups_and_lines() {
    assert_eq!(expand("a::{b, c::{d, e}}"), ["a::b", "a::c::d", "a::c::e"]);
    assert_eq!(expand("a::{self, b}"), ["a", "a::b"]);
    assert_eq!(
        allowed("sim (spec types), net::messages (SetupDesc), ron, std::{net, time}."),
        Some(vec!["sim".to_string(), "net::messages".to_string()])
    );
    assert_eq!(allowed("everything in the crate; winit"), None);
}
