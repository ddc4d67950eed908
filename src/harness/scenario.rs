//! Desync-fuzzing scenarios. Any byte string (from cargo-fuzz, or from a seeded generator on
//! stable) chooses a whole lockstep race: peer count, race length, hash interval, input delay,
//! network faults (loss, duplication, latency and jitter, so reordering), one peer partitioned
//! for a while, and desyncs injected into peers. [`Scenario::check`] runs it on the in-memory
//! transport (virtual clock, so it is exact and repeatable) and checks what lockstep promises:
//! the race completes, every injected desync is found at the first hash tick it can affect and
//! repaired, and every peer ends on the host's hash.
//! May import: peer::node, net::session, transport::memory, sim, assets, arbitrary, thiserror.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::net::SocketAddr;

use arbitrary::Unstructured;
use thiserror::Error;

use crate::assets::Assets;
use crate::harness::local::{Drivers, LocalRace};
use crate::peer::node::PeerResult;
use crate::transport::memory::{Faults, Partition, Split};

/// Most peers (players) a scenario races: every slot of a session.
const MAX_PEERS: u8 = 16;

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
    /// An injected desync was not found between its tick and the hash tick that first covers
    /// it (the per-tick hash finds it at its tick; a lost packet may delay that a little).
    #[error("peer {peer}: desync injected at tick {injected} not found by hash tick {expected} (found at {found:?})")]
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
    /// A peer found mismatches other than the injected ones it could see (or one twice).
    #[error("peer {peer} found desyncs at {found:?}, not exactly the injected ones it could see")]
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
    /// Of them, those the per-tick hash found (the rest the interval's deep hash found first).
    pub by_tick_hash: u32,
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
            "{} peers, {} ticks, fault seed {}, hash every {}, delay {:?}, latency {} ms, jitter {} ms, loss {:.1}%, dup {:.1}%, partitions {:?}, splits {:?}, desyncs {:?}, spectators at {:?} ms, vanish {:?}, leave {:?}, restarts {:?}, attack every {:?} ms, insider every {:?} ms, code {}",
            r.peers,
            r.end_tick.unwrap_or(0),
            r.seed,
            r.deep_hash_every,
            r.input_delay,
            r.faults.latency_ms,
            r.faults.jitter_ms,
            r.faults.loss * 100.0,
            r.faults.duplicate * 100.0,
            r.faults.partitions.iter().map(|p| (p.addr, p.from_ms, p.until_ms)).collect::<Vec<_>>(),
            r.faults.splits.iter().map(|s| (s.side.len(), s.from_ms, s.until_ms)).collect::<Vec<_>>(),
            r.desyncs,
            r.spectators,
            r.vanish,
            r.leave,
            r.restarts,
            r.attack_every_ms,
            r.insider_every_ms,
            r.join_code.is_some()
        )
    }
}

/// The in-memory address of peer `i` in a [`LocalRace`] (endpoint `i + 1`).
fn peer_addr(i: u8) -> SocketAddr {
    SocketAddr::from(([127, 77, 0, i + 1], 7000))
}

/// In one race in six of three or more, the network splits in two halves for less than the 3 s
/// timeout (the host's half and the rest, at a random cut): the half without a majority holds,
/// and every peer resumes and finishes alike when it heals (drawn last in
/// [`Scenario::from_bytes`]), spectators arriving on either side and the host vanishing or
/// leaving included (seed 231 so drawn found a late spectator's stand-in frames simulated after
/// a new host's older snapshot: `regression_a_spectator_arriving_across_a_split_...`). Not a
/// split that begins around the election: seed 739 so drawn (the split a few hundred ms after
/// the host's Leave) had each half elect a host from candidacies heard just before it, and the
/// half that holds is never reunited with the other when it heals (docs/protocol.md, "A split
/// during an election"), an open finding. The draws are made whether or not the split is kept.
fn draw_split(
    int: &mut impl FnMut(u32, u32) -> u32,
    peers: u8,
    vanish: &[(u8, u64)],
    leave: &[(u8, u64)],
) -> Option<Split> {
    if peers < 3 || int(0, 5) != 5 {
        return None;
    }
    let cut = int(1, peers as u32 - 1) as u8;
    let from_ms = int(300, 4000) as u64;
    let until_ms = from_ms + int(100, 2500) as u64;
    // From 0.5 s before the host is lost to 2.5 s after its election begins: a vanished host's
    // after the timeout (or from half of it, for a peer already cut off by a partition then),
    // a leaving host's at once.
    let timeout = crate::net::session::DEFAULT_TIMEOUT_MS;
    let mut elections = vanish
        .iter()
        .map(|(_, at)| (*at, at + timeout))
        .chain(leave.iter().map(|(_, at)| (*at, *at)));
    let mid_election = elections.any(|(lost, e)| from_ms + 500 >= lost && from_ms <= e + 2500);
    (!mid_election).then(|| Split {
        side: (0..cut).map(peer_addr).collect(),
        from_ms,
        until_ms,
    })
}

impl Scenario {
    /// The scenario these bytes describe. Every byte string gives a valid scenario (missing
    /// bytes read as zeros), so a fuzzer explores races, not parse errors.
    pub fn from_bytes(bytes: &[u8]) -> Scenario {
        let mut u = Unstructured::new(bytes);
        // Unstructured yields the range's low end once the bytes run out.
        let mut int = |lo: u32, hi: u32| u.int_in_range(lo..=hi).unwrap_or(lo);
        // Mostly small races (cheap, so many per second), one in four crowded up to 16 slots.
        let peers = match int(0, 3) {
            3 => int(6, MAX_PEERS as u32),
            _ => int(2, 5),
        } as u8;
        let deep_hash_every = HASH_INTERVALS[int(0, 3) as usize];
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
            splits: Vec::new(),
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
        // Who else is on the network: spectators arriving (in the lobby or mid-race), the host
        // vanishing (the others elect a new one), a joiner killed and restarted with its ticket,
        // an attacker replaying, flipping and forging datagrams (only where a join code
        // authenticates them: plain datagrams carry no MAC, so a flipped input would be a
        // real input).
        let mut spectators: Vec<u64> = (0..int(0, 2)).map(|_| int(0, 3000) as u64).collect();
        // Three peers at least: two of them are a majority that may elect a new host (a lone
        // joiner is a minority, which pauses; see `net::session::migration`).
        let host_vanishes = int(0, 7) == 0 && peers >= 3;
        let vanish = if host_vanishes {
            let at = int(1500, 5000) as u64;
            // A spectator knocks on the first host's door: it must be in before that host goes.
            spectators.retain(|s| s + 1000 < at);
            vec![(0, at)]
        } else {
            Vec::new()
        };
        let restarts = if !host_vanishes && peers >= 3 && int(0, 5) == 0 {
            let down = int(800, 3000) as u64;
            vec![(int(1, peers as u32 - 1) as u8, down, down + int(200, 2000) as u64)]
        } else {
            Vec::new()
        };
        let attack_every_ms = (int(0, 5) == 0).then(|| int(50, 400) as u64);
        let join_code = (attack_every_ms.is_some() || int(0, 3) == 0).then(|| "FUZZ-SCENARIO".to_string());
        // Up to two injections on distinct peers that stay (the reference of a race whose host
        // vanishes changes mid-race, so those races check agreement and completion only), far
        // enough apart (and from the end) that each is found and repaired before the next lands.
        let spacing = 6 * deep_hash_every as u32;
        let mut desyncs: Vec<(u8, u32)> = Vec::new();
        for _ in 0..int(0, 2) {
            let peer = int(0, peers as u32 - 1) as u8;
            let tick = int(20, ticks.saturating_sub(4 * spacing).max(21));
            let stays = !host_vanishes && restarts.iter().all(|(p, _, _)| *p != peer);
            let clear = desyncs.iter().all(|(p, t)| *p != peer && t.abs_diff(tick) >= spacing);
            if stays && clear {
                desyncs.push((peer, tick));
            }
        }
        let seed = int(0, u32::MAX) as u64;
        // An insider forging between the other members, with or without a code (drawn last,
        // and never when the bytes run out, so older corpus entries describe the same races).
        let insider_every_ms = (peers >= 3 && int(0, 4) == 4).then(|| int(100, 600) as u64);
        // In one race of two whose host vanishes, it says Leave first (drawn last too).
        let (vanish, leave) = if host_vanishes && int(0, 1) == 1 {
            (Vec::new(), vanish)
        } else {
            (vanish, Vec::new())
        };
        if let Some(split) = draw_split(&mut int, peers, &vanish, &leave) {
            faults.splits.push(split);
        }
        // In one crowded race in eight, spectators crowd in until the session is past the 32 a
        // roster lists (33 to 40 members): they join in the lobby or mid-race and must end on
        // the players' hash; past the roster the quorum counts the same on every side (drawn
        // last; not with a split or a vanishing host, see above).
        if peers >= 10 && faults.splits.is_empty() && !host_vanishes && int(0, 7) == 7 {
            let crowd = int(33, 40) as usize - usize::from(peers);
            while spectators.len() < crowd {
                spectators.push(int(0, 3000) as u64);
            }
        }
        Scenario {
            race: LocalRace {
                peers,
                bots: 0,
                // Small races on the arena (random-order gates), large ones on the circuit.
                track: if peers > 8 { "circuit" } else { "arena" }.into(),
                laps: 1,
                end_tick: Some(ticks),
                seed,
                faults,
                deep_hash_every,
                input_delay,
                desyncs,
                vanish,
                leave,
                restarts,
                spectators,
                time_limit_ms: 120_000,
                drivers: Drivers::Pattern,
                race_type: crate::sim::race::RaceType::Single,
                forensics_dir: None,
                record: false,
                join_code,
                attack_every_ms,
                insider_every_ms,
                grace_ms: 60_000,
                lobby_ms: 0,
                spoofed_joins: 0,
                restart_at: None,
                automatic: false,
                start: crate::sim::race_control::StartRules::NONE,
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
        // A desync shows in the per-tick hash at its injection and in the deep hash at the
        // first hash tick at or after it, where it is repaired: injections covered by one hash
        // tick are one episode, found once, at or after the first of them and before the hash
        // tick after (a per-tick hash in a lost packet is found on the next one).
        let h = race.deep_hash_every as u32;
        let shows_at = |t: u32| t.div_ceil(h) * h;
        let episodes = |injections: &mut dyn Iterator<Item = u32>| {
            let mut first_of: BTreeMap<u32, u32> = BTreeMap::new();
            for t in injections {
                let first = first_of.entry(shows_at(t)).or_insert(t);
                *first = (*first).min(t);
            }
            first_of
        };
        let in_episode = |f: u32, (deep, first): (&u32, &u32)| f >= *first && f < deep + h;
        let from_host = episodes(
            &mut race
                .desyncs
                .iter()
                .filter(|(p, t)| *p == 0 && fired(0, *t))
                .map(|(_, t)| *t),
        );
        let gone = |i: u8| race.vanish.iter().chain(&race.leave).any(|(p, _)| *p == i);
        let restarted = |i: u8| race.restarts.iter().any(|(p, _, _)| *p == i);
        let watchers = out
            .spectators
            .iter()
            .enumerate()
            .map(|(k, s)| (race.peers + k as u8, s));
        let mut hashes = Vec::new();
        let (mut desyncs, mut resyncs, mut by_tick_hash) = (0, 0, 0);
        // When the host vanishes, a peer the others did not know yet (it joined after the last
        // roster reached them) cannot take part in the election: it must stop and say so, never
        // race on alone; the majority must finish.
        let mut stranded = 0usize;
        // Whether one of them had raced (else the host vanished from the lobby, where there is
        // no race to go on with: everyone stopping and saying so is the promise kept).
        let mut stranded_raced = false;
        for (i, peer) in out.peers.iter().enumerate().map(|(i, p)| (i as u8, p)).chain(watchers) {
            let spectator = i >= race.peers;
            let Some(p) = peer else {
                if gone(i) {
                    continue;
                }
                return Err(ScenarioFailure::Incomplete {
                    peer: i,
                    tick: 0,
                    end,
                    why: if spectator { "never joined" } else { "vanished" }.into(),
                });
            };
            let says_cut_off = p.error.as_deref().is_some_and(|e| {
                ["cut off from the majority", "host lost", "the host left"]
                    .iter()
                    .any(|w| e.starts_with(w))
            });
            if gone(0) && says_cut_off {
                stranded += 1;
                stranded_raced |= p.final_tick > 0;
                continue;
            }
            if p.final_tick < end || p.error.is_some() {
                return Err(unfinished(i, p, end));
            }
            hashes.push(p.final_hash.clone());
            desyncs += p.stats.desyncs_detected;
            by_tick_hash += p.stats.tick_hash_desyncs;
            resyncs += p.stats.resyncs;
            if i == 0 {
                continue; // the host is the reference: it finds nothing
            }
            let found: BTreeSet<u32> = p.stats.desync_ticks.iter().copied().collect();
            let duplicated = found.len() != p.stats.desync_ticks.len();
            if spectator || restarted(i) {
                // Joined from a snapshot: it may have seen the host's own injections (or
                // started after them), nothing else.
                if duplicated || !found.iter().all(|f| from_host.iter().any(|e| in_episode(*f, e))) {
                    return Err(ScenarioFailure::Spurious {
                        peer: i,
                        found: p.stats.desync_ticks.clone(),
                    });
                }
            } else {
                // Exactly the episodes it could see: its own injections and the host's.
                let expected = episodes(
                    &mut race
                        .desyncs
                        .iter()
                        .filter(|(p, t)| (*p == i || *p == 0) && fired(*p, *t))
                        .map(|(_, t)| *t),
                );
                let missed = expected
                    .iter()
                    .find(|e| found.iter().filter(|f| in_episode(**f, *e)).count() != 1);
                if let Some((&deep, &injected)) = missed {
                    return Err(ScenarioFailure::Undetected {
                        peer: i,
                        injected,
                        expected: deep,
                        found: p.stats.desync_ticks.clone(),
                    });
                }
                if duplicated || found.len() != expected.len() {
                    return Err(ScenarioFailure::Spurious {
                        peer: i,
                        found: p.stats.desync_ticks.clone(),
                    });
                }
            }
            if !found.is_empty() && p.stats.resyncs == 0 {
                return Err(ScenarioFailure::Unrepaired { peer: i });
            }
        }
        if hashes.iter().any(|h| *h != hashes[0]) {
            return Err(ScenarioFailure::Diverged { hashes });
        }
        check_majority_finished(hashes.len(), (stranded, stranded_raced), end)?;
        Ok(ScenarioReport {
            desyncs,
            by_tick_hash,
            resyncs,
            ticks: end,
        })
    }
}

/// Peer `i` did not reach tick `end`: its error, or what it saw while it ran out of time.
fn unfinished(i: u8, p: &PeerResult, end: u32) -> ScenarioFailure {
    ScenarioFailure::Incomplete {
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
    }
}

/// After the host vanished, the majority must have finished: `finished` peers did, `stranded`
/// stopped cut off (`raced`: one of those had raced; if none had, the host vanished from the
/// lobby, and everyone stopping and saying so is the promise kept).
fn check_majority_finished(finished: usize, (stranded, raced): (usize, bool), end: u32) -> Result<(), ScenarioFailure> {
    let lobby_loss = finished == 0 && !raced;
    if stranded > 0 && 2 * finished <= finished + stranded && !lobby_loss {
        return Err(ScenarioFailure::Incomplete {
            peer: 0,
            tick: 0,
            end,
            why: format!("{stranded} peers stranded after the host vanished, {finished} finished: no majority"),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn any_bytes_make_a_valid_scenario() {
        for bytes in [&[][..], &[0xff; 64][..], &[7, 1, 2, 3][..]] {
            let s = Scenario::from_bytes(bytes);
            let r = &s.race;
            assert!((2..=MAX_PEERS).contains(&r.peers), "{s}");
            assert!(HASH_INTERVALS.contains(&r.deep_hash_every));
            assert!(r.faults.loss <= 0.2 && r.faults.duplicate <= 0.1);
            assert!(r.desyncs.iter().all(|(p, t)| *p < r.peers && *t < r.end_tick.unwrap()));
        }
        assert_eq!(Scenario::from_seed(3), Scenario::from_seed(3));
        assert_ne!(Scenario::from_seed(3), Scenario::from_seed(4));
    }
}
