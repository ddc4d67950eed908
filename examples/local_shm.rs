//! Many instances on one machine over shared memory (iceoryx2), on the public API: a host and
//! JOINERS joiners, each on a thread of its own with its own shared-memory endpoint, race a lap
//! of the arena with bots driving, and the program checks that every final hash agrees.
//!
//!     cargo run --release --example local_shm -- [JOINERS]
// clippy.toml's list is the sim's rules; a game around the sim may read the clock.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)]

use lockrace::peer::lan::{fresh_run_id, run_host, run_join, HostConfig, JoinConfig, Link, SHM_HOST_ENDPOINT};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let joiners: u16 = std::env::args().nth(1).map_or(Ok(2), |a| a.parse())?;
    // A run id names this run's iceoryx2 services, so runs side by side never meet.
    let run = fresh_run_id();

    let mut host = HostConfig::new(Link::Shm {
        run: run.clone(),
        endpoint: SHM_HOST_ENDPOINT,
    });
    host.plan.track = "arena".into();
    host.plan.laps = Some(1);
    host.plan.players = 1 + joiners as u8;
    host.plan.autopilot = true;
    host.max_seconds = 300;
    let host = std::thread::spawn(move || run_host(&host, &mut |_| {}).map(|s| s.result));

    let peers: Vec<_> = (0..joiners)
        .map(|i| {
            let mut join = JoinConfig::new(Link::shm_host());
            join.link = Some(Link::Shm {
                run: run.clone(),
                endpoint: SHM_HOST_ENDPOINT + 1 + i,
            });
            join.nick = format!("peer{i}");
            join.bot = true;
            join.max_seconds = 300;
            std::thread::spawn(move || run_join(&join, &mut |_| {}).map(|s| s.result))
        })
        .collect();

    let mut hashes = vec![host.join().expect("the host thread")?.final_hash];
    for peer in peers {
        hashes.push(peer.join().expect("a peer thread")?.final_hash);
    }
    println!("final hashes: {}", hashes.join(" "));
    if hashes.iter().any(|h| *h != hashes[0]) {
        return Err("the instances disagree".into());
    }
    println!("all {} instances agree", hashes.len());
    Ok(())
}
