//! A lockstep peer as the app runs it: owns a `Sim`, a `Session` and a `Transport`, pumps
//! datagrams through the session and carries out its requests in order. Also the in-process
//! harness that runs a whole LAN race on the in-memory transport with a virtual clock (tests,
//! benchmarks), so every run is reproducible from its seed.
//! May import: sim, net, transport, assets.

use std::net::SocketAddr;

use serde::Serialize;

use crate::assets::Assets;
use crate::net::messages::SetupDesc;
use crate::net::session::{Request, Session, SessionConfig, SessionStats};
use std::collections::VecDeque;
use std::path::PathBuf;

use crate::app::forensics::compare;
use crate::app::replay::Recorder;
use crate::sim::bot::BotState;
use crate::sim::hash::hex;
use crate::sim::input::PlayerInput;
use crate::sim::race::{Championship, RaceType, Standing};
use crate::sim::{Driver, RaceSetup, Sim};
use crate::transport::memory::{Faults, MemoryEndpoint, MemoryNet};
use crate::transport::{Transport, MAX_DATAGRAM};

/// Where a peer's own controls come from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum InputSource {
    /// No controls.
    Neutral,
    /// A deterministic driving pattern (throttle, weaving steer, some braking) from a seed.
    Pattern(u64),
    /// The sim's bot drives this peer's car; its inputs are sent like a human's (`--bot`).
    Bot,
    /// Controls recorded beforehand, per tick then per slot (neutral past the end); used to give
    /// two network models the same drivers.
    Recorded(std::sync::Arc<Vec<Vec<PlayerInput>>>),
    /// A person's controls as they are now (the window sets them; sampled when a tick asks).
    Live(LiveInput),
}

/// The controls a window hands to a peer on another thread: the latest [`PlayerInput`],
/// packed into one atomic word.
#[derive(Clone, Debug, Default)]
pub struct LiveInput(std::sync::Arc<std::sync::atomic::AtomicU32>);

impl LiveInput {
    /// Sets the controls.
    pub fn set(&self, input: PlayerInput) {
        let word = u32::from_le_bytes([input.steer as u8, input.throttle, input.brake, input.buttons]);
        self.0.store(word, std::sync::atomic::Ordering::Relaxed);
    }

    /// The controls now.
    pub fn get(&self) -> PlayerInput {
        let [steer, throttle, brake, buttons] = self.0.load(std::sync::atomic::Ordering::Relaxed).to_le_bytes();
        PlayerInput {
            steer: steer as i8,
            throttle,
            brake,
            buttons,
        }
    }
}

impl PartialEq for LiveInput {
    fn eq(&self, other: &Self) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
    }
}

impl Eq for LiveInput {}

impl InputSource {
    /// The input for `tick`.
    pub fn input(&self, slot: u8, tick: u32) -> PlayerInput {
        match *self {
            InputSource::Neutral | InputSource::Bot => PlayerInput::default(),
            InputSource::Live(ref live) => live.get(),
            InputSource::Recorded(ref ticks) => ticks
                .get(tick as usize)
                .and_then(|t| t.get(slot as usize))
                .copied()
                .unwrap_or_default(),
            InputSource::Pattern(seed) => {
                let phase = (tick / 40) as u64 ^ seed.rotate_left(slot as u32 * 7);
                let mixed = phase.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 56;
                PlayerInput {
                    steer: (mixed as i32 - 128).clamp(-127, 127) as i8 / 2,
                    throttle: if mixed.is_multiple_of(5) { 0 } else { 230 },
                    brake: if mixed.is_multiple_of(5) { 180 } else { 0 },
                    buttons: if tick % 240 == 100 {
                        crate::sim::input::BUTTON_SHIFT_UP
                    } else {
                        0
                    },
                }
            }
        }
    }
}

/// Builds the race a `SetupDesc` describes from the local assets.
pub fn setup_from_desc(assets: &Assets, desc: &SetupDesc) -> Result<RaceSetup, String> {
    let cars: Vec<(&str, Driver)> = desc
        .cars
        .iter()
        .map(|(c, bot)| (c.as_str(), if *bot { Driver::Bot } else { Driver::Human }))
        .collect();
    assets.setup(&desc.track, &cars, desc.laps).map_err(|e| e.to_string())
}

/// One peer (host or joiner) of a lockstep race.
pub struct Node<T: Transport> {
    /// The protocol state.
    pub session: Session,
    /// The byte mover.
    pub transport: T,
    /// The race, once started.
    pub sim: Option<Sim>,
    setup: Option<RaceSetup>,
    slot: Option<u8>,
    input: InputSource,
    inject_desync_at: Option<u32>,
    end_tick: Option<u32>,
    bot: BotState,
    championship: Option<Championship>,
    recorded: Option<u16>,
    race: u16,
    /// Chat lines received (speaker, text), the last 100.
    pub chat: Vec<(String, String)>,
    /// The lobby as the host last described it (peers).
    pub lobby: Vec<crate::net::messages::LobbyEntry>,
    lobby_setup: Option<(SetupDesc, RaceType)>,
    recorder: Option<Recorder>,
    own_snapshots: VecDeque<(u32, Vec<u8>)>,
    forensics_dir: Option<PathBuf>,
    /// Desync reports written (JSON and a readable `.txt` beside each).
    pub reports: Vec<PathBuf>,
    /// Why this peer stopped, if it failed.
    pub error: Option<String>,
    latency_probe: Option<LatencyProbe>,
    desync_injected_at: Option<u32>,
}

/// Input-to-state latency of a peer's own controls (see [`Node::with_latency_probe`]).
#[derive(Clone, Debug, Default)]
struct LatencyProbe {
    /// Own controls sampled and not yet seen applied: (tick, sampled at, control).
    sampled: VecDeque<(u32, u64, PlayerInput)>,
    latency_ms: Vec<u32>,
}

impl<T: Transport> Node<T> {
    /// A node around a session and a transport.
    pub fn new(session: Session, transport: T, input: InputSource) -> Node<T> {
        Node {
            session,
            transport,
            sim: None,
            setup: None,
            slot: None,
            input,
            inject_desync_at: None,
            end_tick: None,
            bot: BotState::default(),
            championship: None,
            recorded: None,
            race: 0,
            chat: Vec::new(),
            lobby: Vec::new(),
            lobby_setup: None,
            recorder: None,
            own_snapshots: VecDeque::new(),
            forensics_dir: None,
            reports: Vec::new(),
            error: None,
            latency_probe: None,
            desync_injected_at: None,
        }
    }

    /// Measure, for each own control, the time from sampling it to simulating the first frame
    /// that applies it or a newer control of ours: the moment a renderer could first show it.
    pub fn with_latency_probe(mut self, on: bool) -> Self {
        self.latency_probe = on.then(LatencyProbe::default);
        self
    }

    /// The latencies measured so far (ms), in tick order; empty without the probe.
    pub fn input_latencies_ms(&self) -> &[u32] {
        self.latency_probe.as_ref().map_or(&[], |p| &p.latency_ms)
    }

    /// Stop simulating at this tick instead of at the end of the race.
    pub fn with_end_tick(mut self, tick: Option<u32>) -> Self {
        self.end_tick = tick;
        self
    }

    /// Record the event's first race (see [`Node::recording`]).
    pub fn with_recording(mut self, on: bool) -> Self {
        self.recorder = on.then(|| {
            Recorder::new(
                0,
                SetupDesc {
                    track: String::new(),
                    laps: 1,
                    cars: Vec::new(),
                },
                60,
            )
        });
        self
    }

    /// Write desync reports into this directory (default: the system's temporary directory).
    pub fn with_forensics_dir(mut self, dir: Option<PathBuf>) -> Self {
        self.forensics_dir = dir;
        self
    }

    /// The replay file of the first race, if recording.
    pub fn recording(&self) -> Option<Vec<u8>> {
        self.recorder.as_ref().map(Recorder::finish)
    }

    /// Test aid: perturb this peer's own state once at `tick`, to exercise desync repair.
    pub fn with_injected_desync(mut self, tick: Option<u32>) -> Self {
        self.inject_desync_at = tick;
        self
    }

    /// Whether the race is over for this peer (every car finished, or the end tick reached).
    pub fn done(&self) -> bool {
        self.sim
            .as_ref()
            .is_some_and(|s| s.is_over() || self.end_tick.is_some_and(|e| s.tick().0 >= e))
    }

    /// Receives what is waiting, polls the session, sends, and carries out the requests.
    pub fn pump(&mut self, now: u64, assets: &Assets) {
        let mut inbound: Vec<(SocketAddr, Vec<u8>)> = Vec::new();
        let mut buf = [0u8; MAX_DATAGRAM];
        // Bounded per pump, so a flood cannot stall the loop.
        while inbound.len() < 4096 {
            match self.transport.recv_from(&mut buf) {
                Ok(Some((n, from))) => inbound.push((from, buf[..n].to_vec())),
                Ok(None) => break,
                Err(e) => {
                    self.error = Some(e.to_string());
                    break;
                }
            }
        }
        let out = self.session.poll(now, &inbound);
        for (to, bytes) in &out.send {
            // Send failures are loss, which the protocol repairs.
            let _ = self.transport.send_to(*to, bytes);
        }
        for request in out.requests {
            self.carry_out(request, now, assets);
        }
    }

    fn carry_out(&mut self, request: Request, now: u64, assets: &Assets) {
        match request {
            Request::StartRace {
                setup,
                slot,
                race,
                race_type,
            } => match setup_from_desc(assets, &setup).and_then(|s| {
                let sim = Sim::new(&s).map_err(|e| e.to_string())?;
                Ok((s, sim))
            }) {
                Ok((s, sim)) => {
                    if race == 0 || self.championship.is_none() {
                        self.championship = Some(Championship::new(race_type, s.cars.len() as u8));
                    }
                    if race == 0 && self.recorder.is_some() {
                        self.recorder = Some(Recorder::new(assets.fingerprint(), setup.clone(), 60));
                    }
                    self.own_snapshots.clear();
                    self.setup = Some(s);
                    self.sim = Some(sim);
                    self.slot = slot;
                    self.race = race;
                    self.bot = BotState::default();
                }
                Err(e) => self.error = Some(format!("cannot build the race: {e}")),
            },
            Request::SampleInput { tick } => {
                let input = match (self.slot, &self.input, self.sim.as_ref()) {
                    (Some(slot), InputSource::Bot, Some(sim)) => sim.drive_bot(slot, &mut self.bot),
                    (Some(slot), source, _) => source.input(slot, tick),
                    (None, _, _) => PlayerInput::default(),
                };
                if let Some(probe) = self.latency_probe.as_mut() {
                    probe.sampled.push_back((tick, now, input));
                    while probe.sampled.len() > 600 {
                        probe.sampled.pop_front();
                    }
                }
                self.session.set_local_input(tick, input);
            }
            Request::AdvanceTick {
                frame,
                inputs,
                report_hash,
                snapshot,
            } => {
                if self.done() {
                    return;
                }
                let Some(sim) = self.sim.as_mut() else { return };
                if sim.tick().0 != frame {
                    self.error = Some(format!("frame {frame} offered at tick {}", sim.tick()));
                    return;
                }
                let tick = sim.step(&inputs).tick.0;
                if let (Some(probe), Some(slot)) = (self.latency_probe.as_mut(), self.slot) {
                    // A frame that applies our own control of its tick puts it, and every earlier
                    // control still waiting, on screen; one where the host held an older control
                    // (ours came late) shows nothing new of ours.
                    let own = probe.sampled.iter().find(|(t, _, _)| *t == frame).map(|e| e.2);
                    if own.is_some_and(|i| i == inputs.get(slot)) {
                        while let Some((_, at, _)) = probe.sampled.front().copied().filter(|e| e.0 <= frame) {
                            probe.latency_ms.push(now.saturating_sub(at) as u32);
                            probe.sampled.pop_front();
                        }
                    }
                }
                if self.race == 0 {
                    if let Some(r) = self.recorder.as_mut().filter(|r| r.ticks() == frame) {
                        r.record(&inputs, sim);
                    }
                }
                if self.inject_desync_at == Some(tick) {
                    self.inject_desync_at = None;
                    self.desync_injected_at = Some(tick);
                    sim.inject_desync();
                }
                if report_hash {
                    self.session.report_hash(tick, sim.state_hash());
                    // Keep our own state of recent hash ticks for forensics if the host's differs.
                    if !self.session.is_host() {
                        self.own_snapshots.push_back((tick, sim.snapshot()));
                        while self.own_snapshots.len() > 8 {
                            self.own_snapshots.pop_front();
                        }
                    }
                }
                if snapshot {
                    self.session.store_snapshot(tick, &sim.snapshot());
                }
                if sim.is_over() && self.recorded != Some(self.race) {
                    self.recorded = Some(self.race);
                    if let Some(c) = self.championship.as_mut() {
                        let active = c.active();
                        let order: Vec<u8> = sim
                            .standings()
                            .iter()
                            .map(|s| s.slot)
                            .filter(|s| active.contains(s))
                            .collect();
                        c.record(&order);
                    }
                }
            }
            Request::LoadSnapshot { tick, bytes } => {
                let Some(setup) = self.setup.as_ref() else { return };
                match Sim::restore(setup, &bytes) {
                    Ok(sim) if sim.tick().0 == tick => {
                        self.write_forensics(&sim, tick);
                        if self.race == 0 {
                            if let Some(r) = self.recorder.as_mut() {
                                r.truncate(tick);
                            }
                        }
                        self.sim = Some(sim);
                    }
                    Ok(sim) => self.error = Some(format!("snapshot for tick {tick} holds tick {}", sim.tick())),
                    Err(e) => self.error = Some(format!("snapshot from the host does not restore: {e}")),
                }
            }
            Request::StoreSnapshot { tick } => {
                if let Some(sim) = self.sim.as_ref().filter(|s| s.tick().0 == tick) {
                    self.session.store_snapshot(tick, &sim.snapshot());
                }
            }
            Request::Refused { reason } => self.error = Some(format!("the host refused: {reason}")),
            Request::Chat { from, text } => {
                if self.chat.len() >= 100 {
                    self.chat.remove(0);
                }
                self.chat.push((from, text));
            }
            Request::Lobby {
                players,
                setup,
                race_type,
            } => {
                self.lobby = players;
                self.lobby_setup = Some((setup, race_type));
            }
        }
    }

    /// The setup of the race being run.
    pub fn setup(&self) -> Option<&RaceSetup> {
        self.setup.as_ref()
    }

    /// The race the host described in its last lobby message (peers), with its race type.
    pub fn lobby_setup(&self) -> Option<&(SetupDesc, RaceType)> {
        self.lobby_setup.as_ref()
    }

    /// This peer's slot in the race being run (None: watching).
    pub fn slot(&self) -> Option<u8> {
        self.slot
    }

    /// The race of the event this peer's sim is running (0 first).
    pub fn race(&self) -> u16 {
        self.race
    }

    /// After a desync, when the host's state of the mismatching tick arrives: diffs it against
    /// ours of that tick and writes the report.
    fn write_forensics(&mut self, host: &Sim, tick: u32) {
        if self.session.stats().last_desync_tick != Some(tick) {
            return;
        }
        let Some((_, ours)) = self.own_snapshots.iter().find(|(t, _)| *t == tick) else {
            return;
        };
        let (Some(setup), true) = (
            self.setup.as_ref(),
            !self
                .reports
                .iter()
                .any(|p| p.to_string_lossy().contains(&format!("-t{tick}-"))),
        ) else {
            return;
        };
        let Ok(mine) = Sim::restore(setup, ours) else { return };
        let report = compare(host, &mine);
        let dir = self.forensics_dir.clone().unwrap_or_else(std::env::temp_dir);
        let stem = format!("lockrace-desync-r{}-t{tick}-{}", self.race, std::process::id());
        let json = dir.join(format!("{stem}.json"));
        let text = dir.join(format!("{stem}.txt"));
        let written = serde_json::to_vec_pretty(&report)
            .map_err(std::io::Error::other)
            .and_then(|b| std::fs::write(&json, b))
            .and_then(|_| std::fs::write(&text, report.summary()));
        match written {
            Ok(()) => self.reports.push(json),
            Err(e) => self.error = Some(format!("cannot write the desync report {}: {e}", json.display())),
        }
    }

    /// Whether the event (all its races) is over for this peer.
    pub fn event_over(&self) -> bool {
        let cut_short = self
            .end_tick
            .is_some_and(|e| self.sim.as_ref().is_some_and(|s| s.tick().0 >= e));
        self.done() && (cut_short || self.championship.as_ref().is_none_or(|c| !c.next_race_allowed()))
    }

    /// Slots knocked out so far, as a mask.
    pub fn eliminated_mask(&self) -> u64 {
        self.championship.as_ref().map_or(0, |c| {
            c.eliminated
                .iter()
                .enumerate()
                .filter(|(_, e)| **e)
                .fold(0, |m, (i, _)| m | 1 << i)
        })
    }

    /// This peer's result.
    pub fn result(&self) -> PeerResult {
        let sim = self.sim.as_ref();
        PeerResult {
            final_tick: sim.map_or(0, |s| s.tick().0),
            final_hash: sim.map_or_else(|| "-".into(), |s| hex(s.state_hash())),
            finished: sim.is_some_and(|s| s.is_over()),
            standings: sim.map(|s| s.standings()).unwrap_or_default(),
            race: self.race,
            championship: self.championship.clone(),
            desync_reports: self.reports.iter().map(|p| p.display().to_string()).collect(),
            desync_injected_at: self.desync_injected_at,
            stats: self.session.stats().clone(),
            error: self.error.clone(),
        }
    }
}

/// A peer's end-of-race summary.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PeerResult {
    /// Tick its sim ended at.
    pub final_tick: u32,
    /// Hash of that tick.
    pub final_hash: String,
    /// Whether every car finished.
    pub finished: bool,
    /// Final standings (of the last race).
    pub standings: Vec<Standing>,
    /// Number of the last race of the event (0 first).
    pub race: u16,
    /// Points and eliminations over the event's races.
    pub championship: Option<Championship>,
    /// Desync reports this peer wrote.
    pub desync_reports: Vec<String>,
    /// Test aid: the tick at which this peer perturbed its own state (`--inject-desync`), if it
    /// simulated that tick (a peer that jumps past it by a snapshot never does).
    pub desync_injected_at: Option<u32>,
    /// Protocol counters.
    #[serde(flatten)]
    pub stats: SessionStats,
    /// Failure, if any.
    pub error: Option<String>,
}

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
                nodes[0].session.set_race_type(self.race_type);
                nodes[0].session.start(now);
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
                if nodes[host].session.all_peers_have(end) && same_race {
                    if nodes[host].event_over() {
                        break;
                    }
                    // The host's app has built the current race: start the next one.
                    if nodes[host].race() == nodes[host].session.race() {
                        let eliminated = nodes[host].eliminated_mask();
                        nodes[host].session.next_race(now, eliminated);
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
