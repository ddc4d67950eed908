//! `lockrace lan`: asks the LAN for hosted games and lists them (a table, or JSON).
//! May import: lockrace::{cli, peer::discovery}, anyhow, serde_json.

use std::process::ExitCode;

use anyhow::{Context, Result};

use lockrace::cli::LanArgs;

pub fn run(args: &LanArgs) -> Result<ExitCode> {
    let (target, timeout) = args.to_scan()?;
    let games = lockrace::internals::peer::discovery::scan(target, timeout)
        .with_context(|| format!("discovery query to {target}"))?;
    if args.json {
        println!("{}", serde_json::to_string(&games)?);
    } else if games.is_empty() {
        println!("no games found (asked {target} for {} s)", args.timeout);
    } else {
        println!(
            "{:<22} {:<16} {:<10} {:>7}  {:<8} code",
            "address", "host", "track", "players", "state"
        );
        for g in &games {
            println!(
                "{:<22} {:<16} {:<10} {:>3}/{:<3}  {:<8} {}",
                g.addr.to_string(),
                g.info.nick,
                g.info.track,
                g.info.players,
                g.info.slots,
                format!("{:?}", g.info.state).to_lowercase(),
                if g.info.code_required { "yes" } else { "no" }
            );
        }
    }
    Ok(ExitCode::SUCCESS)
}
