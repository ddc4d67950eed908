//! The hashes a game reports after each step (the interval's deep hash and the per-tick hash),
//! kept for the host's frame packets or for a peer's comparison, and the tick a peer's repair
//! compares. The comparison itself is the joiner's (`joiner.rs`).
//! May import: net::messages (limits), sim::time.

use super::*;

impl Session {
    /// The state hash of `tick`, asked for by [`Request::AdvanceTick`].
    pub fn report_hash(&mut self, tick: Tick, hash: u64) {
        let tick = tick.0;
        match &mut self.role {
            Role::Host(h) => {
                h.recent_hashes.push_back((tick, hash));
                while h.recent_hashes.len() > KEPT_HASHES {
                    h.recent_hashes.pop_front();
                }
            }
            Role::Joiner(p) => {
                p.own_hashes.insert(tick, hash);
                while p.own_hashes.len() > KEPT_HASHES {
                    p.own_hashes.pop_first();
                }
            }
        }
    }

    /// The per-tick hash of `tick` ([`crate::sim::Sim::tick_hash`]), after every
    /// [`Request::AdvanceTick`]. The host sends each once on its frame packets; a peer
    /// compares each with its own, so a desync is found at the tick it happens (the repair
    /// still comes with the hash interval's deep hash). Reporting none turns it off.
    pub fn report_tick_hash(&mut self, tick: Tick, hash: u64) {
        let (tick, folded) = (tick.0, (hash ^ (hash >> 32)) as u32);
        match &mut self.role {
            Role::Host(h) => {
                h.tick_hashes.push_back((tick, folded));
                while h.tick_hashes.len() > KEPT_TICK_HASHES {
                    h.tick_hashes.pop_front();
                }
            }
            Role::Joiner(p) => {
                p.own_tick_hashes.insert(tick, folded);
                while p.own_tick_hashes.len() > KEPT_TICK_HASHES {
                    p.own_tick_hashes.pop_first();
                }
            }
        }
    }

    /// Peer: the hash tick of the last mismatch this peer asked a snapshot for (the state a
    /// desync report compares; the per-tick hash may have found the desync earlier).
    pub fn repair_tick(&self) -> Option<u32> {
        match &self.role {
            Role::Joiner(p) => p.repair_tick,
            Role::Host(_) => None,
        }
    }
}
