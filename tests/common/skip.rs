//! Saying that a test skipped what it tests, where a run can see it: outside CI a test whose
//! tool is missing (a Vulkan adapter, Xvfb, xdotool, network namespaces) passes without testing,
//! and cargo hides a passing test's output, so each skip is also appended to the file
//! `LOCKRACE_SKIP_LOG` names; `scripts/test.sh` sets it and prints the count and the reasons at
//! its end. In CI (`LOCKRACE_CI=1`) the tests fail instead of skipping.

use std::io::Write;

/// Records that the calling test skipped, and why.
pub fn skipped(reason: &str) {
    eprintln!("skipped: {reason}");
    let Some(path) = std::env::var_os("LOCKRACE_SKIP_LOG") else {
        return;
    };
    let test = std::thread::current().name().unwrap_or("a test").to_string();
    // One short append a line: concurrent tests' lines do not interleave.
    if let Ok(mut f) = std::fs::OpenOptions::new().create(true).append(true).open(path) {
        let _ = f.write_all(format!("{test}: {reason}\n").as_bytes());
    }
}
