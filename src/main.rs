//! The `lockrace` binary: parse the command line, run the command, map the result to an exit
//! code (0 done, 1 a check failed, 2 an error, printed on stderr).
//! May import: lockrace::cli, commands, clap.
// clippy.toml's list is the sim's rules; this crate is not the sim.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)]

mod commands;

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = lockrace::cli::Cli::parse();
    match commands::run(cli.command) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("lockrace: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
