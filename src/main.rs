//! The `lockrace` binary: parse the command line, run the command, map the result to an exit
//! code (0 done, 1 a check failed, 2 an error, printed on stderr).
//! May import: lockrace::cli, lockrace::tools::alloc_count, commands, clap.
// clippy.toml's list is the sim's rules; this crate is not the sim.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)]

mod commands;

use std::alloc::{GlobalAlloc, Layout, System};
use std::process::ExitCode;

use lockrace::tools::alloc_count;

/// The system allocator, counting allocations for `lockrace bench sim` (one relaxed atomic
/// add each).
struct CountingAllocator;

// SAFETY: every call goes to `System` unchanged; counting touches no memory of the caller's.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        alloc_count::count_one();
        // SAFETY: the caller's contract is System's.
        unsafe { System.alloc(layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        alloc_count::count_one();
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        alloc_count::count_one();
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

use clap::Parser;

/// Installs the log on stderr: `RUST_LOG` (tracing's filter syntax) says what, warnings and
/// errors by default; `--log-json` writes one JSON object a line.
fn install_log(json: bool) -> anyhow::Result<()> {
    use anyhow::Context;
    use tracing_subscriber::EnvFilter;
    let filter = match std::env::var("RUST_LOG") {
        Ok(spec) => EnvFilter::try_new(&spec).with_context(|| format!("RUST_LOG={spec:?} is not a log filter"))?,
        Err(_) => EnvFilter::new("warn"),
    };
    let log = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    if json {
        log.json().init();
    } else {
        log.init();
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = lockrace::cli::Cli::parse();
    if let Err(e) = install_log(cli.log_json) {
        eprintln!("lockrace: error: {e:#}");
        return ExitCode::from(2);
    }
    match commands::run(cli.command, cli.assets) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("lockrace: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
