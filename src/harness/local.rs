//! Whole LAN races in one process: peers ([`Node`]s) on the in-memory transport with a virtual
//! clock and seeded faults and drivers, so every run is reproducible from its seed; and the
//! attacker that replays, flips and forges datagrams on that network. Tests, benchmarks and the
//! scenario fuzzer run races through it.
//! May import: peer::{node, driver, plan}, net, transport, sim, assets.

use std::net::SocketAddr;
use std::path::PathBuf;

use crate::assets::Assets;
use crate::net::session::{Session, SessionConfig};
use crate::peer::driver::{Driver, RaceOverRule};
use crate::peer::node::{InputSource, Node, PeerResult};
use crate::peer::plan::HostPlan;
use crate::sim::race::RaceType;
use crate::sim::race_control::StartRules;
use crate::sim::setup::SetupDesc;
use crate::transport::memory::{Faults, MemoryEndpoint, MemoryNet};
use crate::transport::Transport;

/// The cars the harness's players drive, in turn.
const CAR_NAMES: [&str; 2] = ["coupe", "hatch"];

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
        Session::host(salted(config, 0), desc, Some(0)),
        host_endpoint,
        source(0),
    )];
    for i in 1..peers {
        let session = Session::join(
            salted(config, u64::from(i)),
            host_addr,
            &format!("p{i}"),
            names[i as usize % 2],
            false,
        );
        nodes.push(Node::new(session, net.endpoint(i + 1), source(i)));
    }
    nodes
}

/// `config` for one process of a run: with a [`SessionConfig::test_seed`], a seed of its own
/// (so that, say, a restarted process has another incarnation than the one it replaces).
pub fn salted(config: &SessionConfig, salt: u64) -> SessionConfig {
    SessionConfig {
        test_seed: config
            .test_seed
            .map(|s| s ^ salt.wrapping_add(1).wrapping_mul(0x9e37_79b9_7f4a_7c15)),
        ..config.clone()
    }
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

/// One round of [`LocalRace::insider_every_ms`]: the last player, a member that knows the
/// session id from its own Welcome, forges from every other player's address to every other
/// player what would end or steal the race: a `Kicked`, a `Leave`, a candidacy claiming slot
/// 0 and in sync, and a `NewHost` at tick 0 (all with the session id).
fn insider_forgeries(net: &MemoryNet, players: &[SocketAddr], session: u32) {
    use crate::net::messages::{Message, Migrate, NewHost, Packet};
    let Some((_insider, others)) = players.split_last() else {
        return;
    };
    let forged = [
        Message::Kicked,
        Message::Leave,
        Message::Migrate(Migrate {
            race: 0,
            slot: Some(0),
            in_sync: true,
            tick: 0,
        }),
        Message::NewHost(NewHost { race: 0, tick: 0 }),
    ];
    for (from, to) in others.iter().flat_map(|f| others.iter().map(move |t| (f, t))) {
        for message in forged.iter().filter(|_| from != to) {
            let packet = Packet {
                session,
                message: message.clone(),
            };
            if let Some(bytes) = packet.encode() {
                net.inject(*from, *to, &bytes);
            }
        }
    }
}

/// At `now` (ms, in the first second): this millisecond's share of `total` forged Joins, each
/// from its own spoofed address (10.66.x.y, which no endpoint has), plain or as a join code's
/// hello; returns the bytes injected.
fn spoof_joins(net: &MemoryNet, host: SocketAddr, now: u64, total: u32) -> u64 {
    use crate::net::messages::{Join, Message, Packet};
    let (first, last) = (now * total as u64 / 1000, (now + 1) * total as u64 / 1000);
    let mut bytes = 0;
    for k in first..last {
        let from = SocketAddr::from(([10, 66, (k >> 8) as u8, k as u8], 4000 + (k % 5) as u16));
        let join = Packet {
            session: k as u32,
            message: Message::Join(Join {
                program: env!("CARGO_PKG_VERSION").into(),
                assets: 0,
                nick: "phantom".into(),
                car: "coupe".into(),
                spectate: false,
                rejoin: None,
                incarnation: k as u32,
                cookie: [k as u8; crate::net::messages::COOKIE],
            }),
        }
        .encode()
        .expect("a Join fits");
        // A code's hello of the right length, with a made-up cookie.
        let mut hello = vec![0u8; 80];
        hello[..3].copy_from_slice(b"LS\x01");
        hello[3..19].fill(k as u8);
        for d in [join, hello] {
            net.inject(from, host, &d);
            bytes += d.len() as u64;
        }
    }
    bytes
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
    pub deep_hash_every: u16,
    /// Fixed input delay (None: adaptive).
    pub input_delay: Option<u8>,
    /// (peer index, tick): perturb that peer's state once at that tick.
    pub desyncs: Vec<(u8, u32)>,
    /// (peer index, ms): that peer vanishes at that time.
    pub vanish: Vec<(u8, u64)>,
    /// (peer index, ms): that peer says it leaves (`Session::leave`) at that time, and is gone.
    pub leave: Vec<(u8, u64)>,
    /// (peer index, ms down, ms back): that peer's process dies, and a fresh one comes back and
    /// asks for its slot with the ticket the old one held (a joiner; the host at endpoint 1).
    pub restarts: Vec<(u8, u64, u64)>,
    /// When each spectator joins (ms): endpoints after the players', nick `s<k>`; one that joins
    /// a running race starts from a snapshot.
    pub spectators: Vec<u64>,
    /// Give up after this much virtual time (ms).
    pub time_limit_ms: u64,
    /// How the players drive.
    pub drivers: Drivers,
    /// Single race, tournament or knock-out.
    pub race_type: RaceType,
    /// Where peers write desync reports (default: the temporary directory).
    pub forensics_dir: Option<PathBuf>,
    /// Every peer records a replay of each race.
    pub record: bool,
    /// A join code: every packet goes through the authenticated channels.
    pub join_code: Option<String>,
    /// How long a vanished player's slot waits for it (its car parked) before it retires (ms).
    pub grace_ms: u64,
    /// Every this many ms an attacker on the network replays a datagram it saw, sends a copy
    /// with one bit flipped and one from an address of its own, and a plain packet.
    pub attack_every_ms: Option<u64>,
    /// Every this many ms the last player, an insider, forges packets between the others (see
    /// `insider_forgeries`).
    pub insider_every_ms: Option<u64>,
    /// Every player's pattern drives with the automatic gearbox on.
    pub automatic: bool,
    /// In the first second, this many Joins (copies of a well-formed one, with made-up
    /// cookies) from as many spoofed addresses that no endpoint has; the outcome counts what
    /// the peers sent to such addresses.
    pub spoofed_joins: u32,
    /// The host stays in the lobby at least this long (ms) before it starts (once every
    /// player is in and ready), so lobby faults (an outage in `faults.partitions`) play out.
    pub lobby_ms: u64,
    /// How the race starts (no countdown by default: most tests look at driving).
    pub start: StartRules,
    /// The host restarts the event's first race once its sim has reached this tick, or once
    /// that race is over if it ends before (`u32::MAX`: restart it at its end).
    pub restart_at: Option<u32>,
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
            deep_hash_every: SessionConfig::default().deep_hash_every,
            input_delay: None,
            desyncs: Vec::new(),
            vanish: Vec::new(),
            leave: Vec::new(),
            restarts: Vec::new(),
            spectators: Vec::new(),
            time_limit_ms: 120_000,
            drivers: Drivers::Pattern,
            race_type: RaceType::Single,
            forensics_dir: None,
            record: false,
            join_code: None,
            attack_every_ms: None,
            insider_every_ms: None,
            grace_ms: SessionConfig::default().grace_ms,
            lobby_ms: 0,
            spoofed_joins: 0,
            automatic: false,
            start: StartRules::NONE,
            restart_at: None,
        }
    }
}

/// The outcome of a [`LocalRace`].
#[derive(Clone, Debug)]
pub struct LocalOutcome {
    /// Per peer (host first); `None` for a peer that vanished (or was down at the end).
    pub peers: Vec<Option<PeerResult>>,
    /// Per spectator of [`LocalRace::spectators`]; `None` for one that never joined.
    pub spectators: Vec<Option<PeerResult>>,
    /// Virtual time used (ms).
    pub elapsed_ms: u64,
    /// Per peer, its replay of the last race (when recording).
    pub recordings: Vec<Option<Vec<u8>>>,
    /// Per peer, the replays of the races that ended (race number, file), oldest first.
    pub finished_recordings: Vec<Vec<(u16, Vec<u8>)>>,
    /// The host's tick in the first race when it restarted it (see [`LocalRace::restart_at`]).
    pub restarted_at: Option<u32>,
    /// Bytes of the spoofed Joins injected, and bytes the peers sent to addresses no endpoint
    /// has (answers to forged sources).
    pub spoofed: (u64, u64),
}

/// The harness's race-over rule: the next race once every peer holds the last frame, however
/// long that takes (its clock is virtual), with no pause for results.
const HARNESS_RULE: RaceOverRule = RaceOverRule {
    wait_ms: None,
    pause_ms: 0,
    auto_next: true,
};

impl LocalRace {
    /// The host's plan of this race, as far as the driver uses it (the players to wait for,
    /// the race type, the restart). The race's cars and the session's settings are the
    /// harness's own (coupe and hatch in turn, seeded ids), so a run repeats from its seed.
    pub fn plan(&self) -> HostPlan {
        HostPlan {
            track: self.track.clone(),
            laps: Some(self.laps),
            start: self.start,
            players: self.peers,
            bots: self.bots,
            race_type: self.race_type,
            code: self.join_code.clone(),
            autostart: true,
            restart_at: self.restart_at,
            deep_hash_every: self.deep_hash_every,
            input_delay: self.input_delay,
            grace_ms: self.grace_ms,
            ..HostPlan::default()
        }
    }

    /// The race: the players' cars (coupe and hatch in turn), then the bots'.
    fn desc(&self) -> SetupDesc {
        let mut cars: Vec<(String, bool)> = (0..self.peers)
            .map(|i| (CAR_NAMES[i as usize % 2].to_string(), false))
            .collect();
        cars.extend((0..self.bots).map(|i| (CAR_NAMES[i as usize % 2].to_string(), true)));
        SetupDesc {
            track: self.track.clone(),
            laps: self.laps,
            cars,
            start: self.start,
        }
    }

    /// The sessions' settings (each process salts the test seed: see [`salted`]).
    fn session_config(&self, assets: &Assets) -> SessionConfig {
        SessionConfig {
            assets: assets.fingerprint(),
            deep_hash_every: self.deep_hash_every,
            input_delay: self.input_delay,
            session_id: (self.seed as u32) | 1,
            join_code: self.join_code.clone(),
            grace_ms: self.grace_ms,
            // Ids and tokens from the seed: a run repeats exactly, datagram sizes included.
            test_seed: Some(self.seed),
            ..SessionConfig::default()
        }
    }

    /// Spectator `k` joining the host at `host_addr` (nick `s<k>`, on the endpoint after the
    /// players').
    fn spectator(
        &self,
        k: usize,
        net: &MemoryNet,
        config: &SessionConfig,
        host_addr: SocketAddr,
    ) -> Node<MemoryEndpoint> {
        let session = Session::join(
            salted(config, 3000 + k as u64),
            host_addr,
            &format!("s{k}"),
            CAR_NAMES[0],
            true,
        );
        let endpoint = net.endpoint(self.peers.saturating_add(1).saturating_add(k as u8));
        Node::new(session, endpoint, InputSource::Neutral)
            .with_end_tick(self.end_tick)
            .with_forensics_dir(self.forensics_dir.clone())
    }

    /// Runs the race to its end (or the time limit).
    pub fn run(&self, assets: &Assets) -> LocalOutcome {
        let net = MemoryNet::new(self.seed, self.faults.clone());
        let names = CAR_NAMES;
        let desc = self.desc();
        let config = self.session_config(assets);
        if self.attack_every_ms.is_some() {
            net.tap();
        }
        let attacker = SocketAddr::from(([127, 77, 0, 250], 7000));
        let desync_for = |i: u8| self.desyncs.iter().find(|(p, _)| *p == i).map(|(_, t)| *t);
        let source = |i: u8| match self.drivers {
            Drivers::Pattern if self.automatic => InputSource::AutoPattern(self.seed.wrapping_add(i as u64)),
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
        let host_addr = nodes[0].transport.local_addr();
        let mut watchers: Vec<Option<Node<MemoryEndpoint>>> = self.spectators.iter().map(|_| None).collect();
        let vanished = |i: usize, now: u64| {
            self.vanish
                .iter()
                .chain(&self.leave)
                .any(|(p, at)| *p as usize == i && now >= *at)
        };
        let down = |i: usize, now: u64| {
            vanished(i, now)
                || self
                    .restarts
                    .iter()
                    .any(|(p, from, to)| *p as usize == i && (*from..*to).contains(&now))
        };
        let mut tickets: Vec<Option<(u8, u64)>> = vec![None; nodes.len()];
        // The host's duties (start, restart, next race), on whichever node hosts.
        let mut driver = Driver::host(&self.plan())
            .with_rule(HARNESS_RULE)
            .not_before(self.lobby_ms);
        let mut happened = Vec::new();
        let mut spoofed_in = 0u64;
        let mut now = 0u64;
        while now < self.time_limit_ms {
            net.set_time(now);
            for &(p, from, to) in &self.restarts {
                let i = p as usize;
                if now == from && i > 0 && i < nodes.len() {
                    // The process dies: its socket closes (what is in flight to it is lost), and
                    // only its ticket file survives. A stand-in that is never pumped holds its
                    // place, on an address of its own.
                    tickets[i] = nodes[i].session.ticket();
                    let stand_in =
                        Session::join(salted(&config, 2000 + u64::from(p)), host_addr, "down", names[0], true);
                    nodes[i] = Node::new(stand_in, net.endpoint(200 + p), InputSource::Neutral);
                }
                if now == to && i > 0 && i < nodes.len() {
                    // A fresh process: nothing of the old one but its ticket.
                    let session = Session::rejoin(
                        salted(&config, 1000 + u64::from(p)),
                        host_addr,
                        &format!("p{i}"),
                        names[i % 2],
                        false,
                        tickets[i],
                    );
                    nodes[i] = Node::new(session, net.endpoint(p + 1), source(p))
                        .with_end_tick(self.end_tick)
                        .with_forensics_dir(self.forensics_dir.clone());
                }
            }
            for (k, at) in self.spectators.iter().enumerate() {
                if now == *at {
                    watchers[k] = Some(self.spectator(k, &net, &config, host_addr));
                }
            }
            for &(p, at) in &self.leave {
                if let Some(node) = nodes.get_mut(p as usize).filter(|_| now == at) {
                    // Its last words go out on its last pump.
                    node.session.leave();
                    node.pump(now, assets);
                }
            }
            for (i, node) in nodes.iter_mut().enumerate() {
                if !down(i, now) {
                    node.pump(now, assets);
                }
            }
            for node in watchers.iter_mut().flatten() {
                node.pump(now, assets);
            }
            if now < 1000 && self.spoofed_joins > 0 {
                spoofed_in += spoof_joins(&net, host_addr, now, self.spoofed_joins);
            }
            if let Some(every) = self
                .attack_every_ms
                .filter(|e| now > 0 && now.is_multiple_of(*e.max(&1)))
            {
                attack(&net, attacker, now / every, config.session_id);
            }
            if self
                .insider_every_ms
                .is_some_and(|e| now > 0 && now.is_multiple_of(e.max(1)))
            {
                let players: Vec<SocketAddr> = nodes.iter().map(|n| n.transport.local_addr()).collect();
                insider_forgeries(&net, &players, config.session_id);
            }
            let live: Vec<usize> = (0..nodes.len()).filter(|i| !down(*i, now)).collect();
            // The host: node 0, or the peer that took its place.
            let host = live.iter().copied().find(|&i| nodes[i].session.is_host()).unwrap_or(0);
            let pending = self.restarts.iter().any(|(_, _, to)| now < *to)
                || self.spectators.iter().any(|at| now <= *at)
                || self.restart_at.is_some() && driver.restarted_at().is_none();
            let settled = |n: &Node<MemoryEndpoint>| n.done() || n.error.is_some();
            let host_race = nodes[host].race();
            let others_settled = driver.started()
                && !pending
                && live.iter().all(|&i| settled(&nodes[i]) && nodes[i].race() == host_race)
                && watchers.iter().flatten().all(settled);
            happened.clear();
            driver.step_gated(&mut nodes[host], now, others_settled, &mut happened);
            if driver.finished() {
                break;
            }
            now += 1;
        }
        LocalOutcome {
            peers: nodes
                .iter()
                .enumerate()
                .map(|(i, n)| (!down(i, now)).then(|| n.result()))
                .collect(),
            spectators: watchers.iter().map(|w| w.as_ref().map(Node::result)).collect(),
            elapsed_ms: now,
            recordings: nodes.iter().map(|n| n.recording()).collect(),
            finished_recordings: nodes.iter().map(|n| n.finished_recordings().to_vec()).collect(),
            restarted_at: driver.restarted_at(),
            spoofed: (spoofed_in, net.bytes_to_nowhere()),
        }
    }
}
