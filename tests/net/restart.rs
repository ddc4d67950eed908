//! The host's RESTART over the in-memory network: every peer drops the race it was running at
//! whatever tick it had reached and starts it again from tick 0; the restarted race ends on one
//! hash that a fresh race fed the same inputs reproduces, and in a tournament the abandoned run
//! never counts.

use lockrace::assets::Assets;
use lockrace::harness::local::{Drivers, LocalRace};
use lockrace::internals::sim::race::RaceType;
use lockrace::record::replay;

use crate::common;

#[test]
fn a_restart_mid_race_on_four_peers_ends_on_one_hash_equal_to_a_fresh_race() {
    let assets = Assets::embedded().unwrap();
    let race = LocalRace {
        peers: 4,
        end_tick: Some(600),
        faults: common::lossy(),
        record: true,
        restart_at: Some(300),
        seed: 21,
        ..LocalRace::default()
    };
    let out = race.run(&assets);
    let at = out.restarted_at.expect("the host never restarted the race");
    assert!((300..600).contains(&at), "restarted at tick {at}");
    // 600 ticks of the restarted race, not 600 - 300 more of the first.
    let hash = common::all_agree_at(&out, 600);
    for (i, p) in out.peers.iter().enumerate() {
        let p = p.as_ref().unwrap();
        assert_eq!(p.race, 1, "peer {i} is not in the restarted race");
        assert_eq!(p.stats.desyncs_detected, 0, "peer {i}");
    }
    // Each peer's replay of the restarted race starts from a fresh Sim at tick 0: re-simulated,
    // it passes every recorded hash and ends on the hash the peers agreed on.
    let first = out.recordings[0].clone().expect("the host recorded the race");
    for (i, bytes) in out.recordings.iter().enumerate() {
        let bytes = bytes.as_ref().unwrap_or_else(|| panic!("peer {i} has no recording"));
        assert_eq!(bytes, &first, "peer {i} recorded another race than the host");
        let report = replay::verify(bytes, &assets).unwrap();
        assert_eq!(report.divergence.map(|d| d.subsystem), None, "peer {i}");
        assert_eq!(
            (report.ticks, report.final_hash.as_str()),
            (600, hash.as_str()),
            "peer {i}"
        );
    }
    // The end tick stops the race, so none ended: the abandoned run is not kept either.
    assert!(out.finished_recordings.iter().all(Vec::is_empty));
}

#[test]
fn a_restarted_tournament_race_counts_once() {
    let assets = Assets::embedded().unwrap();
    let race = LocalRace {
        peers: 3,
        end_tick: None,
        drivers: Drivers::Bots,
        race_type: RaceType::Tournament { races: 2 },
        time_limit_ms: 600_000,
        record: true,
        restart_at: Some(240),
        ..LocalRace::default()
    };
    let out = race.run(&assets);
    assert!(out.restarted_at.is_some(), "the host never restarted the race");
    let host = out.peers[0].as_ref().expect("the host ran to the end");
    assert_eq!(host.error, None);
    let champ = host.championship.as_ref().expect("an event");
    // Race numbers 0 (abandoned), 1 (its restart), 2 (the second race of the tournament).
    assert_eq!(host.race, 2);
    assert_eq!(champ.races_run, 2, "{champ:?}");
    assert_eq!(champ.points.iter().sum::<u32>(), 2 * (10 + 8 + 6), "{champ:?}");
    for (i, p) in out.peers.iter().enumerate() {
        let p = p.as_ref().unwrap();
        assert_eq!(
            (p.final_tick, &p.final_hash),
            (host.final_tick, &host.final_hash),
            "peer {i}"
        );
        assert_eq!(p.championship, host.championship, "peer {i} computed another event");
        let kept: Vec<u16> = out.finished_recordings[i].iter().map(|(r, _)| *r).collect();
        assert_eq!(kept, [1, 2], "peer {i} keeps the replays of the races that ended");
        for (r, bytes) in &out.finished_recordings[i] {
            let report = replay::verify(bytes, &assets).unwrap();
            assert!(report.divergence.is_none(), "peer {i}, race {r}");
        }
    }
}

#[test]
fn a_race_restarted_after_its_finish_is_run_again_and_counted_once() {
    let assets = Assets::embedded().unwrap();
    let race = LocalRace {
        peers: 2,
        end_tick: None,
        drivers: Drivers::Bots,
        time_limit_ms: 600_000,
        record: true,
        restart_at: Some(u32::MAX),
        ..LocalRace::default()
    };
    let out = race.run(&assets);
    let at = out.restarted_at.expect("the host never restarted the race");
    let host = out.peers[0].as_ref().expect("the host ran to the end");
    assert_eq!(host.error, None);
    assert!(host.finished, "the restarted race did not end");
    // The restart came after the finish (the first race's last tick), and the run it replaced
    // is neither counted nor kept.
    assert!(
        at >= host.final_tick - 1,
        "restarted at {at}, the race ends at {}",
        host.final_tick
    );
    assert_eq!(host.race, 1);
    let champ = host.championship.as_ref().unwrap();
    assert_eq!(champ.races_run, 1, "{champ:?}");
    for (i, p) in out.peers.iter().enumerate() {
        let p = p.as_ref().unwrap();
        assert_eq!(
            (p.final_tick, &p.final_hash),
            (host.final_tick, &host.final_hash),
            "peer {i}"
        );
        let kept: Vec<u16> = out.finished_recordings[i].iter().map(|(r, _)| *r).collect();
        assert_eq!(kept, [1], "peer {i}");
    }
}
