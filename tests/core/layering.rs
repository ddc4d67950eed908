//! The deterministic core stays pure: nothing in `src/sim/` may import other layers of the
//! crate, read the wall clock, start threads, iterate hash maps, use unseeded randomness, do
//! I/O, or call std's platform-dependent transcendentals (libm is used instead).

use std::path::PathBuf;

use crate::common;

/// Forbidden text in `src/sim/` code (comments excluded), with the reason.
const FORBIDDEN: &[(&str, &str)] = &[
    ("crate::net", "sim must not import the network layer"),
    ("crate::transport", "sim must not import transports"),
    ("crate::render", "sim must not import rendering"),
    ("crate::client::ui", "sim must not import the UI"),
    ("crate::peer", "sim must not import the running peer"),
    ("crate::client", "sim must not import the client"),
    ("crate::record", "sim must not import replays"),
    ("crate::tools", "sim must not import the tools"),
    ("crate::harness", "sim must not import the harness"),
    ("crate::baseline", "sim must not import the baseline model"),
    ("crate::assets", "sim must not read asset files"),
    ("crate::cli", "sim must not see the command line"),
    ("std::time", "no wall clock in sim"),
    ("Instant", "no wall clock in sim"),
    ("SystemTime", "no wall clock in sim"),
    ("std::thread", "no threads in sim"),
    ("rayon", "no threads in sim"),
    ("HashMap", "no hash-map iteration in sim"),
    ("HashSet", "no hash-set iteration in sim"),
    ("rand::", "no unseeded randomness in sim"),
    ("thread_rng", "no unseeded randomness in sim"),
    ("std::fs", "no I/O in sim"),
    ("std::net", "no I/O in sim"),
    ("std::io", "no I/O in sim"),
    ("std::env", "no environment in sim"),
];

/// std float methods whose results differ across platforms; `libm::*` must be used.
const TRANSCENDENTALS: &[&str] = &[
    "sin", "cos", "tan", "asin", "acos", "atan", "atan2", "sinh", "cosh", "tanh", "asinh", "acosh", "atanh", "exp",
    "exp2", "exp_m1", "ln", "log", "log2", "log10", "ln_1p", "powf", "powi", "cbrt", "hypot", "sin_cos",
];

/// The code of a line without its `//` comment (string literals in sim never contain `//`).
fn code_of(line: &str) -> &str {
    line.split("//").next().unwrap_or("")
}

/// Violations in one file's text.
fn violations(text: &str) -> Vec<String> {
    let mut found = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let code = code_of(line);
        for (needle, why) in FORBIDDEN {
            if code.contains(needle) {
                found.push(format!("line {}: `{needle}`: {why}", n + 1));
            }
        }
        for name in TRANSCENDENTALS {
            let call = format!(".{name}(");
            if code.contains(&call) {
                found.push(format!("line {}: `{call}`: use libm::{name}f instead of std's", n + 1));
            }
        }
    }
    found
}

#[test]
fn sim_core_imports_nothing_it_must_not() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src/sim");
    let mut files = Vec::new();
    common::rust_files(&root, &mut files);
    assert!(files.len() >= 10, "expected the sim sources under {}", root.display());
    let mut report = Vec::new();
    for file in files {
        let text = std::fs::read_to_string(&file).unwrap();
        for v in violations(&text) {
            report.push(format!("{}: {v}", file.display()));
        }
    }
    assert!(
        report.is_empty(),
        "the deterministic core breaks its rules:\n{}",
        report.join("\n")
    );
}

#[test]
fn the_checker_catches_what_it_claims_to() {
    assert!(!violations("let t = std::time::Instant::now();").is_empty());
    assert!(!violations("use crate::net::Session;").is_empty());
    assert!(!violations("let s = x.sin();").is_empty());
    assert!(!violations("let m: HashMap<u8, u8> = HashMap::new();").is_empty());
    assert!(violations("let s = libm::sinf(x); // not x.sin()").is_empty());
}
