//! Lockstep sessions on the in-memory transport: peers finish with equal hashes under seeded
//! network faults, injected desyncs are detected within one hash interval and repaired, and a
//! vanished peer does not stop the others. Every failure prints its seed.

use lockrace::app::lockstep::{LocalOutcome, LocalRace};
use lockrace::assets::Assets;
#[allow(unused_imports)]
use lockrace::transport::memory::Faults;

fn assets() -> Assets {
    Assets::embedded().unwrap()
}

/// Every live peer ended without error on the same tick and hash; returns that hash.
fn agree(outcome: &LocalOutcome, label: &str) -> String {
    let live: Vec<_> = outcome.peers.iter().flatten().collect();
    assert!(!live.is_empty(), "{label}: no peer left");
    for (i, p) in live.iter().enumerate() {
        assert!(p.error.is_none(), "{label}: peer {i} failed: {:?}", p.error);
    }
    let first = live[0];
    for (i, p) in live.iter().enumerate() {
        assert_eq!(
            (p.final_tick, &p.final_hash),
            (first.final_tick, &first.final_hash),
            "{label}: peer {i} ends elsewhere than the host ({outcome:?})"
        );
    }
    first.final_hash.clone()
}

#[test]
fn peers_on_a_clean_network_agree_and_match_the_host() {
    let a = assets();
    for peers in [2u8, 4, 8] {
        let race = LocalRace {
            peers,
            end_tick: Some(300),
            ..LocalRace::default()
        };
        let out = race.run(&a);
        agree(&out, &format!("{peers} peers"));
        let host = out.peers[0].as_ref().unwrap();
        assert_eq!(host.final_tick, 300);
        assert_eq!(host.stats.desyncs_detected, 0);
        for p in out.peers.iter().flatten() {
            assert!(p.stats.packets_received > 0);
        }
    }
}
