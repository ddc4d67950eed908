//! `lockrace replay hash FILE --tick T` (issue 18): the state hash at a tick of a recorded race
//! is the one a straight `lockrace sim` of the same race prints at that tick, for 20 seeded
//! random ticks of the circuit's golden replay; a tick past the end is a clear error.

use crate::support::lockrace;

const REPLAY: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/golden/replays/circuit.lrr");

fn run(args: &[&str]) -> String {
    let out = lockrace().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "lockrace {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

#[test]
fn replay_hash_at_a_tick_equals_a_straight_sim_run() {
    // The golden circuit race: 8 bots, coupe and hatch alternating, 3 laps, no countdown.
    let sim = run(&[
        "sim",
        "--track",
        "circuit",
        "--cars",
        "8",
        "--bots",
        "--laps",
        "3",
        "--countdown",
        "0",
        "--hash-every",
        "1",
        "--json",
    ]);
    let hashes: Vec<(u32, String)> = sim
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter_map(|v| Some((v["tick"].as_u64()? as u32, v["hash"].as_str()?.to_string())))
        .collect();
    let info = run(&["replay", "info", REPLAY]);
    let ticks: u32 = info
        .split_whitespace()
        .skip_while(|w| *w != "ticks")
        .nth(1)
        .and_then(|t| t.parse().ok())
        .expect("replay info names its ticks");
    assert_eq!(
        hashes.len() as u32,
        ticks,
        "the sim run and the replay are the same race"
    );
    let mut state = 0x2545_f491_4f6c_dd1du64;
    for _ in 0..20 {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let tick = 1 + (state % u64::from(ticks)) as u32;
        let out = run(&["replay", "hash", REPLAY, "--tick", &tick.to_string(), "--json"]);
        let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
        assert_eq!(v["tick"], tick);
        assert_eq!(
            v["hash"].as_str(),
            Some(hashes[tick as usize - 1].1.as_str()),
            "tick {tick}"
        );
    }
    let past = lockrace()
        .args(["replay", "hash", REPLAY, "--tick", &(ticks + 1).to_string()])
        .output()
        .unwrap();
    assert!(!past.status.success());
    assert!(String::from_utf8_lossy(&past.stderr).contains("past the end of the replay"));
}
