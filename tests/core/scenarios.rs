//! The desync-fuzzing scenario generator on stable: fixed seeds, each a whole lockstep race of 2-16
//! peers with faults, a partition, injected desyncs, spectators arriving, a vanishing host, a
//! restarted joiner and an attacker (see `lockrace::harness::scenario`). The same generator
//! drives the `lockstep_scenario` fuzz target (`fuzz/`). 240 seeds in a release build (the
//! README's test command, `scripts/test.sh`, runs this file in release), 24 in a debug build,
//! where the same 240 took four minutes of CI's two cores against 46 s in release. More seeds:
//! `LOCKRACE_SCENARIO_SEEDS=5000 cargo test --release --test core scenarios::`; one seed:
//! `LOCKRACE_SCENARIO_SEED=1234`.

use lockrace::assets::Assets;
use lockrace::harness::scenario::{Scenario, ScenarioFailure, ScenarioReport};

fn seeds() -> Vec<u64> {
    if let Ok(one) = std::env::var("LOCKRACE_SCENARIO_SEED") {
        return vec![one.parse().expect("LOCKRACE_SCENARIO_SEED must be a number")];
    }
    let n: u64 = std::env::var("LOCKRACE_SCENARIO_SEEDS")
        .ok()
        .map(|v| v.parse().expect("LOCKRACE_SCENARIO_SEEDS must be a number"))
        .unwrap_or(if cfg!(debug_assertions) { 24 } else { 240 });
    (0..n).collect()
}

type Checked = (u64, Scenario, Result<ScenarioReport, ScenarioFailure>);

/// Checks every seed, spread over the machine's cores (each scenario is independent and
/// deterministic, so the order of work changes nothing), and returns them in seed order.
/// One thread ran 240 seeds for five minutes of CI's two cores while the other idled.
fn check_on_every_core(seeds: &[u64], assets: &Assets) -> Vec<Checked> {
    let workers = std::thread::available_parallelism().map_or(1, |n| n.get()).clamp(1, 8);
    let mut checked: Vec<Checked> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..workers)
            .map(|k| {
                scope.spawn(move || {
                    seeds
                        .iter()
                        .skip(k)
                        .step_by(workers)
                        .map(|&seed| {
                            let scenario = Scenario::from_seed(seed);
                            let outcome = scenario.check(assets);
                            (seed, scenario, outcome)
                        })
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a scenario worker panicked"))
            .collect()
    });
    checked.sort_by_key(|c| c.0);
    checked
}

#[test]
fn every_seeded_scenario_keeps_the_lockstep_promises() {
    let assets = Assets::embedded().unwrap();
    let (mut injected, mut found, mut by_tick_hash, mut partitions) = (0, 0, 0, 0);
    let (mut crowded, mut spectators, mut host_lost, mut restarts, mut attacked) = (0, 0, 0, 0, 0);
    let mut failures = Vec::new();
    let seeds = seeds();
    for (seed, scenario, outcome) in check_on_every_core(&seeds, &assets) {
        injected += scenario.race.desyncs.len();
        partitions += scenario.race.faults.partitions.len();
        crowded += usize::from(scenario.race.peers >= 12);
        spectators += scenario.race.spectators.len();
        host_lost += scenario.race.vanish.len();
        restarts += scenario.race.restarts.len();
        attacked += usize::from(scenario.race.attack_every_ms.is_some());
        match outcome {
            Ok(report) => {
                found += report.desyncs;
                by_tick_hash += report.by_tick_hash;
            }
            Err(e) => failures.push(format!("seed {seed}: {e}\n  scenario: {scenario}")),
        }
    }
    assert!(
        failures.is_empty(),
        "{} scenario(s) failed (rerun one with LOCKRACE_SCENARIO_SEED=N):\n{}",
        failures.len(),
        failures.join("\n")
    );
    eprintln!("{injected} desyncs injected, {found} found, {by_tick_hash} of them by the per-tick hash");
    // The per-tick hash alone finds every one (the deep hash of the interval only repairs).
    assert_eq!(
        by_tick_hash, found,
        "desyncs the per-tick hash missed and the deep hash found"
    );
    // The generator must actually exercise what it claims to.
    if seeds.len() >= 100 {
        assert!(
            injected >= 50 && found as usize >= injected,
            "{injected} injected, {found} found"
        );
        assert!(partitions >= 30, "{partitions} partitions");
        assert!(
            crowded >= 10 && spectators >= 30 && host_lost >= 10 && restarts >= 10 && attacked >= 10,
            "{crowded} races of 12+ peers, {spectators} spectators, {host_lost} hosts lost, {restarts} restarts, {attacked} attacked"
        );
    }
}

/// Found by this generator (seed 43, before the fix): a peer's SnapshotAck was lost, the host
/// kept resending the snapshot instead of frames, and the peer ignored the chunks of a transfer
/// it had finished, so it never advanced again. The peer now repeats its acknowledgement. The
/// race is spelled out so the test does not depend on the generator.
#[test]
fn regression_lost_snapshot_ack_deadlocked_a_resyncing_peer() {
    use lockrace::harness::local::LocalRace;
    use lockrace::internals::transport::memory::{Faults, Partition};
    let s = Scenario {
        race: LocalRace {
            peers: 5,
            end_tick: Some(360),
            seed: 3471665487,
            deep_hash_every: 20,
            input_delay: Some(6),
            faults: Faults {
                latency_ms: 14,
                jitter_ms: 33,
                loss: 0.1,
                duplicate: 0.06,
                partitions: vec![Partition {
                    addr: "127.77.0.4:7000".parse().unwrap(),
                    from_ms: 963,
                    until_ms: 2162,
                }],
                splits: Vec::new(),
            },
            desyncs: vec![(3, 20)],
            ..Scenario::from_seed(43).race
        },
    };
    let report = s
        .check(&Assets::embedded().unwrap())
        .unwrap_or_else(|e| panic!("{e}\n{s}"));
    assert!(
        report.resyncs >= 1,
        "the scenario must still exercise a resync: {report:?}"
    );
}

/// Found by this generator (seed 231 with a split drawn in): 15 peers, one of them cut off from
/// 1,315 to 2,530 ms, the network split between peers 0..4 and the rest from 1,651 to 3,904 ms,
/// a spectator arriving at 2,515 ms on the far side of the split and the host vanishing at
/// 4,984 ms: the spectator found a desync nobody injected. It had joined with the old host's
/// snapshot of tick 250 (the frames below it stand-ins); the new host served the latest it
/// kept, of tick 240, and the spectator simulated 240 to 250 on stand-ins, while the host,
/// which took the highest count of frames a peer ever said it held, never sent the real ones.
/// What the generator drew is spelled out (its constants come from it).
#[test]
fn regression_a_spectator_arriving_across_a_split_before_the_host_vanishes_agrees() {
    use lockrace::harness::local::LocalRace;
    use lockrace::internals::transport::memory::{Faults, Partition, Split};
    let addr = |i: u8| std::net::SocketAddr::from(([127, 77, 0, i], 7000));
    let s = Scenario {
        race: LocalRace {
            peers: 15,
            end_tick: Some(360),
            seed: 3370319345,
            deep_hash_every: 10,
            input_delay: Some(4),
            faults: Faults {
                latency_ms: 15,
                jitter_ms: 32,
                loss: 0.11,
                duplicate: 0.009,
                partitions: vec![Partition {
                    addr: addr(9),
                    from_ms: 1315,
                    until_ms: 2530,
                }],
                splits: vec![Split {
                    side: (1..=4).map(addr).collect(),
                    from_ms: 1651,
                    until_ms: 3904,
                }],
            },
            desyncs: Vec::new(),
            spectators: vec![2515],
            vanish: vec![(0, 4984)],
            leave: Vec::new(),
            restarts: Vec::new(),
            track: "circuit".into(),
            laps: 1,
            join_code: None,
            attack_every_ms: None,
            insider_every_ms: None,
            ..Scenario::from_seed(231).race
        },
    };
    let report = s
        .check(&Assets::embedded().unwrap())
        .unwrap_or_else(|e| panic!("{e}\n{s}"));
    assert!(
        report.resyncs >= 15,
        "every peer and the spectator must still load a new host's snapshot: {report:?}"
    );
}
