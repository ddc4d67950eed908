//! Whole LAN races in one process: peers ([`Node`]s) on the in-memory transport with a virtual
//! clock and seeded faults and drivers, so every run is reproducible from its seed; and the
//! attacker that replays, flips and forges datagrams on that network. Tests, benchmarks and the
//! scenario fuzzer run races through it.
//! May import: peer::node, net, transport, sim, assets.

use std::net::SocketAddr;
use std::path::PathBuf;

use crate::assets::Assets;
use crate::net::messages::SetupDesc;
use crate::net::session::{Session, SessionConfig};
use crate::peer::node::{InputSource, Node, PeerResult};
use crate::sim::race::RaceType;
use crate::sim::time::Tick;
use crate::transport::memory::{Faults, MemoryEndpoint, MemoryNet};
use crate::transport::Transport;

/// The peers of a race on one in-memory network: the host on endpoint 1 driving slot 0, and
/// `peers - 1` joiners on endpoints 2.. (nick `p<i>`, coupe and hatch in turn), each with the
/// input source `source(i)`.
pub fn memory_nodes(
    net: &MemoryNet,
    config: &SessionConfig,
    desc: SetupDesc,
    peers: u8,
    source: impl Fn(u8) -> InputSource,
) -> Vec<Node<MemoryEndpoint>> {
    let names = ["coupe", "hatch"];
    let host_endpoint = net.endpoint(1);
    let host_addr = host_endpoint.local_addr();
    let mut nodes = vec![Node::new(
        Session::host(config.clone(), desc, Some(0)),
        host_endpoint,
        source(0),
    )];
    for i in 1..peers {
        let session = Session::join(
            config.clone(),
            host_addr,
            &format!("p{i}"),
            names[i as usize % 2],
            false,
        );
        nodes.push(Node::new(session, net.endpoint(i + 1), source(i)));
    }
    nodes
}

/// One round of [`LocalRace::attack_every_ms`]: picks a datagram the tap saw (round `k` picks
/// another) and sends it again as it was (a replay), with one bit flipped (a forged tag), from
/// the attacker's own address, and a plain packet with the session's id to its receiver.
fn attack(net: &MemoryNet, attacker: SocketAddr, k: u64, session: u32) {
    let seen = net.tapped();
    if seen.is_empty() {
        return;
    }
    let (from, to, bytes) = &seen[(k.wrapping_mul(0x9e37_79b9) % seen.len() as u64) as usize];
    net.inject(*from, *to, bytes);
    let mut flipped = bytes.clone();
    let at = (k as usize * 7) % flipped.len();
    flipped[at] ^= 1 << (k % 8);
    net.inject(*from, *to, &flipped);
    net.inject(attacker, *to, bytes);
    let plain = crate::net::messages::Packet {
        session,
        message: crate::net::messages::Message::Leave,
    };
    if let Some(p) = plain.encode() {
        net.inject(*from, *to, &p);
    }
}

/// A whole LAN race in one process on the in-memory transport.
#[derive(Clone, Debug, PartialEq)]
pub struct LocalRace {
    /// Players including the host (each drives one car).
    pub peers: u8,
    /// Extra bot cars.
    pub bots: u8,
    /// Track.
    pub track: String,
    /// Laps.
    pub laps: u8,
    /// Stop at this tick instead of at the end of the race.
    pub end_tick: Option<u32>,
    /// Seed of the faults and the drivers.
    pub seed: u64,
    /// Network faults.
    pub faults: Faults,
    /// Host hash interval.
    pub hash_every: u16,
    /// Fixed input delay (None: adaptive).
    pub input_delay: Option<u8>,
    /// (peer index, tick): perturb that peer's state once at that tick.
    pub desyncs: Vec<(u8, u32)>,
    /// (peer index, ms): that peer vanishes at that time.
    pub vanish: Vec<(u8, u64)>,
    /// Give up after this much virtual time (ms).
    pub time_limit_ms: u64,
    /// How the players drive.
    pub drivers: Drivers,
    /// Single race, tournament or knock-out.
    pub race_type: RaceType,
    /// Where peers write desync reports (default: the temporary directory).
    pub forensics_dir: Option<PathBuf>,
    /// Every peer records a replay of the first race.
    pub record: bool,
    /// A join code: every packet goes through the authenticated channels.
    pub join_code: Option<String>,
    /// How long a vanished player's slot waits for it (its car parked) before it retires (ms).
    pub grace_ms: u64,
    /// Every this many ms an attacker on the network replays a datagram it saw, sends a copy
    /// with one bit flipped and one from an address of its own, and a plain packet.
    pub attack_every_ms: Option<u64>,
}

/// How the players of a [`LocalRace`] drive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Drivers {
    /// A seeded input pattern per player.
    Pattern,
    /// Each peer's bot, its inputs sent over the network.
    Bots,
}

impl Default for LocalRace {
    fn default() -> Self {
        LocalRace {
            peers: 2,
            bots: 0,
            track: "arena".into(),
            laps: 1,
            end_tick: Some(600),
            seed: 1,
            faults: Faults::default(),
            hash_every: 30,
            input_delay: None,
            desyncs: Vec::new(),
            vanish: Vec::new(),
            time_limit_ms: 120_000,
            drivers: Drivers::Pattern,
            race_type: RaceType::Single,
            forensics_dir: None,
            record: false,
            join_code: None,
            attack_every_ms: None,
            grace_ms: SessionConfig::default().grace_ms,
        }
    }
}

/// The outcome of a [`LocalRace`].
#[derive(Clone, Debug)]
pub struct LocalOutcome {
    /// Per peer (host first); `None` for a peer that vanished.
    pub peers: Vec<Option<PeerResult>>,
    /// Virtual time used (ms).
    pub elapsed_ms: u64,
    /// Per peer, its replay of the first race (when recording).
    pub recordings: Vec<Option<Vec<u8>>>,
}

impl LocalRace {
    /// Runs the race to its end (or the time limit).
    pub fn run(&self, assets: &Assets) -> LocalOutcome {
        let net = MemoryNet::new(self.seed, self.faults.clone());
        let names = ["coupe", "hatch"];
        let mut cars: Vec<(String, bool)> = (0..self.peers)
            .map(|i| (names[i as usize % 2].to_string(), false))
            .collect();
        cars.extend((0..self.bots).map(|i| (names[i as usize % 2].to_string(), true)));
        let desc = SetupDesc {
            track: self.track.clone(),
            laps: self.laps,
            cars,
        };
        let config = SessionConfig {
            assets: assets.fingerprint(),
            hash_every: self.hash_every,
            input_delay: self.input_delay,
            session_id: (self.seed as u32) | 1,
            join_code: self.join_code.clone(),
            grace_ms: self.grace_ms,
            ..SessionConfig::default()
        };
        if self.attack_every_ms.is_some() {
            net.tap();
        }
        let attacker = SocketAddr::from(([127, 77, 0, 250], 7000));
        let desync_for = |i: u8| self.desyncs.iter().find(|(p, _)| *p == i).map(|(_, t)| *t);
        let source = |i: u8| match self.drivers {
            Drivers::Pattern => InputSource::Pattern(self.seed.wrapping_add(i as u64)),
            Drivers::Bots => InputSource::Bot,
        };
        let mut nodes: Vec<_> = memory_nodes(&net, &config, desc, self.peers, source)
            .into_iter()
            .zip(0u8..)
            .map(|(node, i)| {
                node.with_end_tick(self.end_tick)
                    .with_injected_desync(desync_for(i))
                    .with_forensics_dir(self.forensics_dir.clone())
                    .with_recording(self.record)
            })
            .collect();
        let vanished = |i: usize, now: u64| self.vanish.iter().any(|(p, at)| *p as usize == i && now >= *at);
        let mut started = false;
        let mut now = 0u64;
        while now < self.time_limit_ms {
            net.set_time(now);
            for (i, node) in nodes.iter_mut().enumerate() {
                if !vanished(i, now) {
                    node.pump(now, assets);
                }
            }
            if !started && nodes[0].session.connected_peers() + 1 == self.peers as usize && nodes[0].session.all_ready()
            {
                if let Some(mut host) = nodes[0].session.as_host() {
                    host.set_race_type(self.race_type);
                    host.start(now);
                }
                started = true;
            }
            if let Some(every) = self
                .attack_every_ms
                .filter(|e| now > 0 && now.is_multiple_of(*e.max(&1)))
            {
                attack(&net, attacker, now / every, config.session_id);
            }
            let live: Vec<usize> = (0..nodes.len()).filter(|i| !vanished(*i, now)).collect();
            // The host: node 0, or the peer that took its place.
            let host = live.iter().copied().find(|&i| nodes[i].session.is_host()).unwrap_or(0);
            let all_done = started && live.iter().all(|&i| nodes[i].done() || nodes[i].error.is_some());
            if all_done {
                let end = nodes[host].sim.as_ref().map_or(0, |s| s.tick().0);
                let same_race = live.iter().all(|&i| nodes[i].race() == nodes[host].race());
                if nodes[host].session.all_peers_have(Tick(end)) && same_race {
                    if nodes[host].event_over() {
                        break;
                    }
                    // The host's app has built the current race: start the next one.
                    if nodes[host].race() == nodes[host].session.race() {
                        let eliminated = nodes[host].eliminated_mask();
                        if let Some(mut host) = nodes[host].session.as_host() {
                            host.next_race(now, eliminated);
                        }
                    }
                }
            }
            now += 1;
        }
        LocalOutcome {
            peers: nodes
                .iter()
                .enumerate()
                .map(|(i, n)| (!vanished(i, now)).then(|| n.result()))
                .collect(),
            elapsed_ms: now,
            recordings: nodes.iter().map(|n| n.recording()).collect(),
        }
    }
}
