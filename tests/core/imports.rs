//! Who may import whom, read from the code itself: every file under `src/` says in its module
//! docs which parts of the crate it uses (`//! May import: sim::{input, race}, net::messages,
//! serde.`), and this test fails on a `crate::` path (or, in the binary, a `lockrace::` path)
//! that its line does not list. On top of that, the folder rules of `docs/architecture.md`
//! (what `client/ui`, `peer`, `record`, `net` and `transport` must never use, who may use
//! `harness`) and no circles between the crate's top-level modules.
//!
//! Entries of a "May import" line: a module path (`peer::node`, `sim`), a brace group
//! (`peer::{node, lan}`), external crates (`serde`, ignored here), remarks in parentheses
//! (ignored), or `everything in the crate`. A file may always use its own folder's modules.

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
        &["crate::peer", "crate::client", "crate::tools"],
        "a replay verifies from the sim and assets alone",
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
            let path = tail[..end].trim_end_matches(':');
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

/// The import violations of one file: `rel` its path under the package, `text` its contents.
fn violations(rel: &Path, text: &str) -> Vec<String> {
    let binary = rel.starts_with("src/commands") || rel == Path::new("src/main.rs");
    let module = module_of(rel);
    let line = text
        .lines()
        .take_while(|l| l.starts_with("//!") || l.trim().is_empty() || l.starts_with("#!"))
        .find_map(|l| l.strip_prefix("//! May import:"));
    let Some(line) = line else {
        return vec![format!(
            "{}: no `//! May import:` line in its module docs",
            rel.display()
        )];
    };
    let Some(allowed) = allowed(line) else {
        return Vec::new();
    };
    // A file may use its own folder's modules (siblings and their children) and its own.
    let folder = if rel.file_name().is_some_and(|f| f == "mod.rs") {
        module.clone()
    } else {
        module
            .rsplit_once("::")
            .map_or(String::new(), |(parent, _)| parent.to_string())
    };
    let mut report = BTreeSet::new();
    for path in used_paths(&code_of(text), binary) {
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
    let report: Vec<String> = files.iter().flat_map(|(rel, text)| violations(rel, text)).collect();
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
        for (folder, forbidden, why) in FOLDER_RULES {
            if !rel.starts_with(folder) {
                continue;
            }
            for needle in *forbidden {
                if code.contains(needle) {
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
