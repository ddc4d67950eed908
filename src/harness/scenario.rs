//! Desync-fuzzing scenarios. Any byte string (from cargo-fuzz, or from a seeded generator on
//! stable) chooses a whole lockstep race: peer count, race length, hash interval, input delay,
//! network faults (loss, duplication, latency and jitter, so reordering), one peer partitioned
//! for a while, and desyncs injected into peers. [`Scenario::check`] runs it on the in-memory
//! transport (virtual clock, so it is exact and repeatable) and checks what lockstep promises:
//! the race completes, every injected desync is found at the first hash tick it can affect and
//! repaired, and every peer ends on the host's hash.
//! May import: peer::node, transport::memory, sim, assets, arbitrary, thiserror.

use std::fmt;
use std::net::SocketAddr;

use arbitrary::Unstructured;
use thiserror::Error;

use crate::assets::Assets;
use crate::harness::local::{Drivers, LocalRace};
use crate::transport::memory::{Faults, Partition};

/// Hash intervals a scenario picks from (ticks).
const HASH_INTERVALS: [u16; 4] = [10, 15, 20, 30];

/// One generated race.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// The race it runs.
    pub race: LocalRace,
}

/// A broken promise.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum ScenarioFailure {
    /// A peer did not reach the end.
    #[error("peer {peer} stopped at tick {tick} of {end}: {why}")]
    Incomplete {
        /// Peer index (0 = host).
        peer: u8,
        /// Where it stopped.
        tick: u32,
        /// Where it should have ended.
        end: u32,
        /// Its error, if any.
        why: String,
    },
    /// An injected desync was not found at the hash tick that first covers it.
    #[error("peer {peer}: desync injected at tick {injected} not found at hash tick {expected} (found at {found:?})")]
    Undetected {
        /// The peer that should have found it.
        peer: u8,
        /// Injection tick.
        injected: u32,
        /// Hash tick that covers it.
        expected: u32,
        /// Mismatches it did find.
        found: Vec<u32>,
    },
    /// A desync was found but not repaired by a snapshot.
    #[error("peer {peer} found a desync but loaded no snapshot")]
    Unrepaired {
        /// The peer.
        peer: u8,
    },
    /// A peer found a mismatch nobody injected.
    #[error("peer {peer} found desyncs at {found:?} though none was injected that it could see")]
    Spurious {
        /// The peer.
        peer: u8,
        /// Mismatching hash ticks.
        found: Vec<u32>,
    },
    /// Final hashes differ.
    #[error("final hashes differ: {hashes:?}")]
    Diverged {
        /// Per peer.
        hashes: Vec<String>,
    },
}

/// What a passing scenario did.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ScenarioReport {
    /// Desyncs found by all peers together.
    pub desyncs: u32,
    /// Snapshots loaded.
    pub resyncs: u32,
    /// Final tick.
    pub ticks: u32,
}

impl fmt::Display for Scenario {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = &self.race;
        write!(
            f,
            "{} peers, {} ticks, fault seed {}, hash every {}, delay {:?}, latency {} ms, jitter {} ms, loss {:.1}%, dup {:.1}%, partitions {:?}, desyncs {:?}",
            r.peers,
            r.end_tick.unwrap_or(0),
            r.seed,
            r.hash_every,
            r.input_delay,
            r.faults.latency_ms,
            r.faults.jitter_ms,
            r.faults.loss * 100.0,
            r.faults.duplicate * 100.0,
            r.faults.partitions.iter().map(|p| (p.addr, p.from_ms, p.until_ms)).collect::<Vec<_>>(),
            r.desyncs
        )
    }
}

/// The in-memory address of peer `i` in a [`LocalRace`] (endpoint `i + 1`).
fn peer_addr(i: u8) -> SocketAddr {
    SocketAddr::from(([127, 77, 0, i + 1], 7000))
}

impl Scenario {
    /// The scenario these bytes describe. Every byte string gives a valid scenario (missing
    /// bytes read as zeros), so a fuzzer explores races, not parse errors.
    pub fn from_bytes(bytes: &[u8]) -> Scenario {
        let mut u = Unstructured::new(bytes);
        // Unstructured yields the range's low end once the bytes run out.
        let mut int = |lo: u32, hi: u32| u.int_in_range(lo..=hi).unwrap_or(lo);
        let peers = int(2, 5) as u8;
        let hash_every = HASH_INTERVALS[int(0, 3) as usize];
        let ticks = int(8, 24) * 30;
        let input_delay = match int(0, 6) {
            0 => None,
            d => Some(d as u8),
        };
        let mut faults = Faults {
            latency_ms: int(0, 80),
            jitter_ms: int(0, 40),
            loss: int(0, 200) as f64 / 1000.0,
            duplicate: int(0, 100) as f64 / 1000.0,
            partitions: Vec::new(),
        };
        if int(0, 2) == 0 {
            // Under the 3 s timeout: the peer is cut off, not gone.
            let from_ms = int(300, 3000) as u64;
            faults.partitions.push(Partition {
                addr: peer_addr(int(0, peers as u32 - 1) as u8),
                from_ms,
                until_ms: from_ms + int(100, 1500) as u64,
            });
        }
        // Up to two injections on distinct peers, far enough apart (and from the end) that each
        // is found and repaired before the next one lands.
        let spacing = 6 * hash_every as u32;
        let mut desyncs: Vec<(u8, u32)> = Vec::new();
        for _ in 0..int(0, 2) {
            let peer = int(0, peers as u32 - 1) as u8;
            let tick = int(20, ticks.saturating_sub(4 * spacing).max(21));
            let clear = desyncs.iter().all(|(p, t)| *p != peer && t.abs_diff(tick) >= spacing);
            if clear {
                desyncs.push((peer, tick));
            }
        }
        let seed = int(0, u32::MAX) as u64;
        Scenario {
            race: LocalRace {
                peers,
                bots: 0,
                track: "arena".into(),
                laps: 1,
                end_tick: Some(ticks),
                seed,
                faults,
                hash_every,
                input_delay,
                desyncs,
                vanish: Vec::new(),
                time_limit_ms: 120_000,
                drivers: Drivers::Pattern,
                race_type: crate::sim::race::RaceType::Single,
                forensics_dir: None,
                record: false,
                join_code: None,
                attack_every_ms: None,
                grace_ms: 60_000,
            },
        }
    }

    /// The scenario of a seed: 64 bytes from a seeded generator through [`Scenario::from_bytes`].
    pub fn from_seed(seed: u64) -> Scenario {
        let mut rng = fastrand::Rng::with_seed(seed);
        let bytes: Vec<u8> = (0..64).map(|_| rng.u8(..)).collect();
        Scenario::from_bytes(&bytes)
    }

    /// Runs the race and checks every promise.
    pub fn check(&self, assets: &Assets) -> Result<ScenarioReport, ScenarioFailure> {
        let race = &self.race;
        let end = race.end_tick.unwrap_or(u32::MAX);
        let out = race.run(assets);
        // Injections that happened: a peer that jumps past the tick by a snapshot (the host no
        // longer kept the one it asked for) never simulates it.
        let fired = |peer: u8, tick: u32| {
            out.peers
                .get(peer as usize)
                .and_then(|p| p.as_ref())
                .is_some_and(|p| p.desync_injected_at == Some(tick))
        };
        let mut hashes = Vec::new();
        let (mut desyncs, mut resyncs) = (0, 0);
        for (i, peer) in out.peers.iter().enumerate() {
            let i = i as u8;
            let Some(p) = peer else {
                return Err(ScenarioFailure::Incomplete {
                    peer: i,
                    tick: 0,
                    end,
                    why: "vanished".into(),
                });
            };
            if p.final_tick < end || p.error.is_some() {
                return Err(ScenarioFailure::Incomplete {
                    peer: i,
                    tick: p.final_tick,
                    end,
                    why: p.error.clone().unwrap_or_else(|| {
                        format!(
                            "ran out of time (mismatches at {:?}, {} snapshots loaded, {} stall ticks, {} packets in, {} rejected)",
                            p.stats.desync_ticks,
                            p.stats.resyncs,
                            p.stats.stall_ticks,
                            p.stats.packets_received,
                            p.stats.packets_rejected
                        )
                    }),
                });
            }
            hashes.push(p.final_hash.clone());
            desyncs += p.stats.desyncs_detected;
            resyncs += p.stats.resyncs;
            if i == 0 {
                continue; // the host is the reference: it finds nothing
            }
            // A desync shows at the first hash tick at or after its injection: injected into this
            // peer, or into the host (every peer then differs from it).
            let h = race.hash_every as u32;
            let expected: Vec<(u32, u32)> = race
                .desyncs
                .iter()
                .filter(|(p, t)| (*p == i || *p == 0) && fired(*p, *t))
                .map(|(_, t)| (*t, t.div_ceil(h) * h))
                .collect();
            let found = &p.stats.desync_ticks;
            for &(injected, at) in &expected {
                if !found.contains(&at) {
                    return Err(ScenarioFailure::Undetected {
                        peer: i,
                        injected,
                        expected: at,
                        found: found.clone(),
                    });
                }
            }
            if expected.is_empty() && !found.is_empty() {
                return Err(ScenarioFailure::Spurious {
                    peer: i,
                    found: found.clone(),
                });
            }
            if !found.is_empty() && p.stats.resyncs == 0 {
                return Err(ScenarioFailure::Unrepaired { peer: i });
            }
        }
        if hashes.iter().any(|h| *h != hashes[0]) {
            return Err(ScenarioFailure::Diverged { hashes });
        }
        Ok(ScenarioReport {
            desyncs,
            resyncs,
            ticks: end,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn any_bytes_make_a_valid_scenario() {
        for bytes in [&[][..], &[0xff; 64][..], &[7, 1, 2, 3][..]] {
            let s = Scenario::from_bytes(bytes);
            let r = &s.race;
            assert!((2..=5).contains(&r.peers), "{s}");
            assert!(HASH_INTERVALS.contains(&r.hash_every));
            assert!(r.faults.loss <= 0.2 && r.faults.duplicate <= 0.1);
            assert!(r.desyncs.iter().all(|(p, t)| *p < r.peers && *t < r.end_tick.unwrap()));
        }
        assert_eq!(Scenario::from_seed(3), Scenario::from_seed(3));
        assert_ne!(Scenario::from_seed(3), Scenario::from_seed(4));
    }
}
