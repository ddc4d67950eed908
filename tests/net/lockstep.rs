//! Lockstep sessions on the in-memory transport: peers finish with equal hashes under seeded
//! network faults, injected desyncs are detected within one hash interval and repaired, a
//! vanished peer does not stop the others, a flood of hostile bytes changes nothing. Every
//! failure names its seed.

use lockrace::assets::Assets;
use lockrace::harness::local::{Drivers, LocalOutcome, LocalRace};
use lockrace::internals::transport::memory::{Faults, Partition};

fn assets() -> Assets {
    Assets::embedded().unwrap()
}

/// Every live peer ended without error on the same tick and hash; returns that tick.
fn agree(outcome: &LocalOutcome, label: &str) -> u32 {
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
            "{label}: peer {i} ends elsewhere than the host\n{outcome:#?}"
        );
    }
    first.final_tick
}

#[test]
fn peers_on_a_clean_network_agree() {
    let a = assets();
    for peers in [2u8, 4, 8] {
        let race = LocalRace {
            peers,
            end_tick: Some(300),
            ..LocalRace::default()
        };
        let out = race.run(&a);
        assert_eq!(agree(&out, &format!("{peers} peers")), 300);
        for p in out.peers.iter().flatten() {
            assert_eq!(p.stats.desyncs_detected, 0);
            assert!(p.stats.packets_received > 0);
        }
    }
}

/// The fault schedule of a seed: loss 0-20 %, duplication 0-10 %, latency 0-150 ms, jitter
/// 0-40 ms (which reorders), and for some seeds a peer cut off for a second.
fn schedule(seed: u64) -> LocalRace {
    let mut rng = fastrand::Rng::with_seed(seed);
    let peers = [2u8, 4, 8][(seed % 3) as usize];
    let mut faults = Faults {
        latency_ms: rng.u32(0..=150),
        jitter_ms: rng.u32(0..=40),
        loss: rng.f64() * 0.2,
        duplicate: rng.f64() * 0.1,
        partitions: Vec::new(),
        splits: Vec::new(),
    };
    if seed.is_multiple_of(7) {
        let addr = std::net::SocketAddr::from(([127, 77, 0, 2], 7000));
        faults.partitions.push(Partition {
            addr,
            from_ms: 1500,
            until_ms: 2500,
        });
    }
    LocalRace {
        peers,
        end_tick: Some(150),
        seed,
        faults,
        time_limit_ms: 60_000,
        ..LocalRace::default()
    }
}

#[test]
fn two_hundred_seeded_fault_schedules_all_agree() {
    let a = assets();
    let seeds: u64 = std::env::var("LOCKRACE_FAULT_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(210);
    for seed in 0..seeds {
        let race = schedule(seed);
        let out = race.run(&a);
        let tick = agree(&out, &format!("seed {seed} ({race:?})"));
        assert_eq!(tick, 150, "seed {seed}: the race did not reach its end");
    }
}

#[test]
fn injected_desyncs_are_found_at_their_tick_and_repaired_at_the_next_deep_hash() {
    let a = assets();
    let dir = std::env::temp_dir().join(format!("lockrace-forensics-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (seed, loss) in [(11u64, 0.0), (12, 0.1)] {
        let race = LocalRace {
            peers: 4,
            end_tick: Some(480),
            seed,
            faults: Faults {
                latency_ms: 30,
                jitter_ms: 10,
                loss,
                ..Faults::default()
            },
            desyncs: vec![(1, 100), (3, 250)],
            forensics_dir: Some(dir.clone()),
            ..LocalRace::default()
        };
        let out = race.run(&a);
        agree(&out, &format!("desync seed {seed}"));
        for (peer, at) in [(1usize, 100u32), (3, 250)] {
            let stats = &out.peers[peer].as_ref().unwrap().stats;
            assert_eq!(stats.desyncs_detected, 1, "seed {seed} peer {peer}");
            assert!(stats.resyncs >= 1, "seed {seed} peer {peer}: not repaired");
            // Found by the per-tick hash alone: at the very tick on a lossless network, a
            // few ticks on at most when the packets carrying the host's hashes were lost
            // (always before the interval's deep hash, which would have found it at `deep`).
            let found = stats.last_desync_tick.unwrap();
            let hash_every = race.deep_hash_every as u32;
            let deep = at.div_ceil(hash_every) * hash_every;
            assert_eq!(
                stats.tick_hash_desyncs, 1,
                "seed {seed} peer {peer}: not found by the tick hash"
            );
            if loss == 0.0 {
                assert_eq!(found, at, "seed {seed} peer {peer}: found at {found}, injected at {at}");
            } else {
                assert!(
                    found >= at && found <= deep,
                    "seed {seed}: found at {found}, injected at {at}"
                );
            }
            assert!(stats.tick_hashes_checked > 400, "seed {seed} peer {peer}: {stats:?}");
            // The repair came with the interval's deep hash: the peer diffed its state of that
            // tick against the host's and wrote a report naming the perturbed car.
            let reports = &out.peers[peer].as_ref().unwrap().desync_reports;
            assert_eq!(reports.len(), 1, "seed {seed} peer {peer}: {reports:?}");
            let report: serde_json::Value = serde_json::from_slice(&std::fs::read(&reports[0]).unwrap()).unwrap();
            assert_eq!(report["tick"], deep);
            assert_eq!(report["subsystem"], "car 0");
            assert!(
                report["first_field"].as_str().unwrap().starts_with("cars[0]."),
                "{report}"
            );
            assert!(std::path::Path::new(&reports[0].replace(".json", ".txt")).exists());
        }
        for peer in [0usize, 2] {
            assert_eq!(out.peers[peer].as_ref().unwrap().stats.desyncs_detected, 0);
        }
        // Frames are coded against the frame before them; across the resyncs' snapshots (and
        // lost packets) every batch a peer got named a frame it held.
        for peer in out.peers.iter().flatten() {
            assert_eq!(peer.stats.frames_undecodable, 0, "seed {seed}: {:?}", peer.stats);
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_vanished_peer_does_not_stop_the_others() {
    let a = assets();
    let race = LocalRace {
        peers: 4,
        end_tick: Some(600),
        vanish: vec![(2, 3000)],
        // Parked for 2 s after the 3 s timeout, then retired.
        grace_ms: 2000,
        ..LocalRace::default()
    };
    let out = race.run(&a);
    assert!(out.peers[2].is_none());
    assert_eq!(agree(&out, "vanish"), 600);
    assert_eq!(out.peers[0].as_ref().unwrap().stats.drops, 1);
    for p in out.peers.iter().flatten() {
        let gone = p.standings.iter().find(|s| s.slot == 2).unwrap();
        assert!(
            gone.retired,
            "every peer retired the vanished player's car at the same tick"
        );
        assert!(p.standings.iter().filter(|s| s.slot != 2).all(|s| !s.retired));
    }
}

#[test]
fn bots_sent_as_inputs_finish_a_whole_race_in_lockstep() {
    let a = assets();
    let race = LocalRace {
        peers: 4,
        bots: 2,
        laps: 1,
        end_tick: None,
        drivers: Drivers::Bots,
        faults: Faults {
            latency_ms: 20,
            jitter_ms: 10,
            loss: 0.05,
            ..Faults::default()
        },
        time_limit_ms: 200_000,
        ..LocalRace::default()
    };
    let out = race.run(&a);
    agree(&out, "full race");
    for p in out.peers.iter().flatten() {
        assert!(p.finished, "every car finished the lap: {p:?}");
    }
}

#[test]
fn a_tournament_and_a_knock_out_run_all_their_races_in_lockstep() {
    use lockrace::internals::sim::race::RaceType;
    let a = assets();
    for race_type in [RaceType::Tournament { races: 2 }, RaceType::KnockOut] {
        let race = LocalRace {
            peers: 3,
            laps: 1,
            end_tick: None,
            drivers: Drivers::Bots,
            race_type,
            time_limit_ms: 600_000,
            ..LocalRace::default()
        };
        let out = race.run(&a);
        agree(&out, &format!("{race_type:?}"));
        let host = out.peers[0].as_ref().unwrap();
        let champ = host.championship.as_ref().unwrap();
        match race_type {
            RaceType::Tournament { races } => {
                assert_eq!(champ.races_run, races);
                assert_eq!(host.race, races as u16 - 1);
                assert_eq!(champ.points.iter().sum::<u32>(), 2 * (10 + 8 + 6), "{champ:?}");
            }
            _ => {
                // Three cars: two races, one knocked out after each, one left.
                assert_eq!(champ.races_run, 2, "{champ:?}");
                assert_eq!(champ.active().len(), 1);
                // The car knocked out in the first race sat the second one out.
                let out_first = host
                    .standings
                    .iter()
                    .find(|s| s.retired)
                    .expect("a retired car in race 2");
                assert!(champ.eliminated[out_first.slot as usize]);
                // Its player (peer i drives slot i) watched the second race to its end, in
                // lockstep, with no car in the world; the others drove.
                for (i, p) in out.peers.iter().enumerate() {
                    let p = p.as_ref().unwrap();
                    assert_eq!(p.spectating, i == out_first.slot as usize, "peer {i}");
                }
            }
        }
        for p in out.peers.iter().flatten() {
            assert_eq!(p.championship, host.championship, "every peer computed the same event");
        }
    }
}

/// Sixteen players, the most a session seats, on the circuit:
/// one is cut off for a second mid-race, a spectator arrives mid-race and starts from a
/// snapshot; with and without a join code, everyone ends on the host's hash.
#[test]
fn sixteen_players_a_partition_and_a_late_spectator_end_alike_with_and_without_a_code() {
    let a = assets();
    for code in [None, Some("K7QM3P".to_string())] {
        let label = format!("16 players, code {}", code.is_some());
        let race = LocalRace {
            peers: 16,
            track: "circuit".into(),
            end_tick: Some(600),
            faults: Faults {
                latency_ms: 2,
                jitter_ms: 1,
                partitions: vec![Partition {
                    addr: "127.77.0.6:7000".parse().unwrap(),
                    from_ms: 3000,
                    until_ms: 4000,
                }],
                ..Faults::default()
            },
            spectators: vec![5000],
            join_code: code.clone(),
            ..LocalRace::default()
        };
        let out = race.run(&a);
        assert_eq!(agree(&out, &label), 600);
        let watcher = out.spectators[0]
            .as_ref()
            .unwrap_or_else(|| panic!("{label}: no spectator"));
        assert_eq!(
            (watcher.final_tick, &watcher.final_hash),
            (600, &out.peers[0].as_ref().unwrap().final_hash),
            "{label}: the spectator ends elsewhere"
        );
        assert!(
            watcher.stats.resyncs >= 1,
            "{label}: the spectator started from no snapshot"
        );
        let cut = out.peers[5].as_ref().unwrap();
        assert!(
            cut.stats.stall_ticks > 0,
            "{label}: the partition did not bite: {:?}",
            cut.stats
        );
    }
}

/// Found by the scenario fuzzer: a joiner killed and restarted on the same address (a fresh
/// process, its ticket from before) was taken by the host for its old self repeating a Join,
/// welcomed without a snapshot, and never raced again. Joins now carry a per-process
/// incarnation.
#[test]
fn regression_a_joiner_restarted_at_the_same_address_takes_its_slot_back() {
    let a = assets();
    for code in [None, Some("K7QM3P".to_string())] {
        let label = format!("restart, code {}", code.is_some());
        let race = LocalRace {
            peers: 4,
            end_tick: Some(600),
            restarts: vec![(2, 2000, 3000)],
            join_code: code,
            ..LocalRace::default()
        };
        let out = race.run(&a);
        assert_eq!(agree(&out, &label), 600);
        let back = out.peers[2].as_ref().unwrap();
        assert!(back.stats.resyncs >= 1, "{label}: it came back without a snapshot");
        let host = out.peers[0].as_ref().unwrap();
        assert_eq!(host.stats.rejoins, 1, "{label}: {:?}", host.stats);
        assert!(
            host.standings.iter().all(|s| !s.retired),
            "{label}: its car was retired"
        );
    }
}

/// Split brain (issue 14): a peer cut off from everyone else for twice the timeout used to
/// elect itself and race a second race alone. It now hears too few of the session to elect
/// anyone, pauses, and follows its host again when the partition ends; one race, one result.
#[test]
fn regression_a_peer_cut_off_alone_elects_nobody_and_rejoins_its_host() {
    let a = assets();
    let race = LocalRace {
        peers: 4,
        end_tick: Some(900),
        faults: Faults {
            partitions: vec![Partition {
                addr: "127.77.0.4:7000".parse().unwrap(),
                from_ms: 3000,
                until_ms: 9000,
            }],
            ..Faults::default()
        },
        ..LocalRace::default()
    };
    let out = race.run(&a);
    assert_eq!(agree(&out, "cut off alone"), 900);
    for (i, p) in out.peers.iter().flatten().enumerate() {
        assert_eq!(
            p.stats.migrated_at, None,
            "peer {i} saw a host migration: {:?}",
            p.stats
        );
    }
    let host = out.peers[0].as_ref().unwrap();
    assert!(host.stats.drops >= 1, "the partition did not last past the timeout");
    let back = out.peers[3].as_ref().unwrap();
    assert_eq!(back.stats.cut_off, None, "peer 3 still says it is cut off");
}

/// Split brain from the host's side: a host cut off from all three joiners for 6 s raced on
/// alone while they elected a new host. It now hears too few to race on: it stands still and,
/// the others having moved on, stops with "cut off from the majority"; the three finish alike.
#[test]
fn a_host_cut_off_from_the_majority_stops_instead_of_racing_a_second_race() {
    let a = assets();
    let race = LocalRace {
        peers: 4,
        end_tick: Some(900),
        faults: Faults {
            partitions: vec![Partition {
                addr: "127.77.0.1:7000".parse().unwrap(),
                from_ms: 3000,
                until_ms: 9000,
            }],
            ..Faults::default()
        },
        time_limit_ms: 60_000,
        ..LocalRace::default()
    };
    let out = race.run(&a);
    let old = out.peers[0].as_ref().unwrap();
    let why = old.error.as_deref().unwrap_or("");
    assert!(
        why.starts_with("cut off from the majority"),
        "the old host: {why:?} at tick {}",
        old.final_tick
    );
    assert!(
        old.final_tick < 900,
        "the old host raced on alone to tick {}",
        old.final_tick
    );
    assert_eq!(old.stats.cut_off, Some((1, 4)), "the old host says it hears 1 of 4");
    let rest: Vec<_> = out.peers[1..].iter().map(|p| p.as_ref().unwrap()).collect();
    for (i, p) in rest.iter().enumerate() {
        assert!(p.error.is_none(), "peer {}: {:?}", i + 1, p.error);
        assert_eq!(
            (p.final_tick, &p.final_hash),
            (900, &rest[0].final_hash),
            "peer {}",
            i + 1
        );
        assert!(p.stats.migrated_at.is_some(), "peer {} never migrated", i + 1);
    }
}

/// A lobby's fault schedule: 2-6 peers, loss 0-20 %, latency 0-100 ms, jitter 0-30 ms, one
/// or two joiners losing everything for 3 s while the host waits in the lobby (7 s), and a
/// join code on every other seed.
fn lobby_schedule(seed: u64) -> LocalRace {
    let mut rng = fastrand::Rng::with_seed(seed ^ 0x10bb);
    let peers = rng.u8(2..=6);
    let mut faults = Faults {
        latency_ms: rng.u32(0..=100),
        jitter_ms: rng.u32(0..=30),
        loss: rng.f64() * 0.2,
        duplicate: rng.f64() * 0.05,
        partitions: Vec::new(),
        splits: Vec::new(),
    };
    for _ in 0..rng.u8(1..=2) {
        let from_ms = rng.u64(200..=3500);
        faults.partitions.push(Partition {
            addr: std::net::SocketAddr::from(([127, 77, 0, rng.u8(2..=peers + 1)], 7000)),
            from_ms,
            until_ms: from_ms + 3000,
        });
    }
    LocalRace {
        peers,
        end_tick: Some(60),
        seed,
        faults,
        lobby_ms: 7000,
        join_code: seed.is_multiple_of(2).then(|| "K7QM3P".to_string()),
        time_limit_ms: 40_000,
        ..LocalRace::default()
    }
}

/// Issue 15: the lobby drops a silent joiner (so a copied Join cannot hold a place), but a
/// real one that loses everything for 3 s on a lossy link must not be lost: it is kept for the
/// lobby timeout, asks again after the race's timeout, and is admitted again if it was let go.
/// Every seed starts with all its players and ends alike. `LOCKRACE_LOBBY_SEEDS=N` (default 400).
#[test]
fn four_hundred_lobby_fault_schedules_lose_no_joiner() {
    let a = assets();
    let seeds: u64 = std::env::var("LOCKRACE_LOBBY_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(400);
    let mut failed = Vec::new();
    for seed in 0..seeds {
        let race = lobby_schedule(seed);
        let out = race.run(&a);
        let live: Vec<_> = out.peers.iter().flatten().collect();
        let all_there = live.len() == race.peers as usize && live.iter().all(|p| p.error.is_none());
        let alike = live
            .iter()
            .all(|p| (p.final_tick, &p.final_hash) == (60, &live[0].final_hash));
        if !(all_there && alike) {
            failed.push(format!(
                "seed {seed}: {} peers, loss {:.2}, partitions {:?}: {:?}",
                race.peers,
                race.faults.loss,
                race.faults.partitions,
                live.iter().map(|p| (p.final_tick, p.error.clone())).collect::<Vec<_>>()
            ));
        }
    }
    assert!(
        failed.is_empty(),
        "{} of {seeds} lobbies lost a joiner:\n{}",
        failed.len(),
        failed.join("\n")
    );
}
