//! The lockstep session, sans-I/O. A `Session` is fed the current time and the packets received
//! and returns packets to send plus ordered requests for the app (`Request`): start the race,
//! sample the local input for a tick, advance the sim with a confirmed frame, load a snapshot.
//! The app reports back what only it can compute (its input, state hashes, snapshots).
//!
//! Topology: a star through the host. Peers send their inputs (every unacknowledged one rides
//! along) to the host; the host assembles the canonical frame of each tick on its own clock,
//! holding a late player's previous input, and sends every peer all frames it lacks. Every
//! peer, the host included, simulates exactly those frames. Every `hash_every` ticks the host's
//! hash rides on its frame packets; a peer whose own hash differs asks for a resync and gets an
//! lz4-compressed snapshot in checksummed chunks, retransmitted until acknowledged.
//! May import: net::messages, sim::{input, time, hash}, lz4_flex, std::net (addresses only).

use std::collections::{BTreeMap, VecDeque};
use std::net::SocketAddr;

use crate::net::messages::{
    DecodeError, LobbyEntry, Message, Packet, SetupDesc, WireFrame, WireInput, CHUNK, HEADER_LEN, MAGIC, MAX_CHUNKS,
    MAX_FRAMES, MAX_HASHES, MAX_INPUTS, MAX_SLOTS, PROTOCOL_VERSION,
};
use crate::net::secure::{AuthStats, Inbound, Secure};
use crate::sim::hash::hash_bytes;
use crate::sim::input::{FrameInputs, PlayerInput};
use crate::sim::race::RaceType;

/// Milliseconds per tick (60 Hz).
pub const TICK_MS: f64 = 1000.0 / 60.0;
/// Largest decompressed snapshot accepted (bytes).
pub const MAX_SNAPSHOT: usize = 64 * 1024 * 1024;
/// How far ahead of the confirmed frames inputs and frames are accepted (ticks).
const WINDOW: u32 = 1024;
/// Snapshots the host keeps for resyncs.
const KEPT_SNAPSHOTS: usize = 6;
/// Own hashes a peer keeps for comparison.
const KEPT_HASHES: usize = 64;
/// Interval of resends (ms): frames when idle, Join, Start, snapshot chunks.
const RESEND_MS: u64 = 100;
/// Mismatching hash ticks a peer remembers in its stats.
pub const MAX_DESYNC_TICKS: usize = 32;
/// A host hash rides on frame packets to a peer until the peer acknowledges frames this many
/// ticks past the hash tick (ticks).
const HASH_WINDOW: u32 = 10;
/// Interval of round-trip probes (ms).
const PING_MS: u64 = 250;
/// Interval of roster updates (ms).
const ROSTER_MS: u64 = 1000;
/// Joins from new addresses the host handles per second.
const JOINS_PER_S: u32 = 16;
/// How long peers exchange candidacies before the best one takes the host's place (ms).
const MIGRATE_SETTLE_MS: u64 = 500;

/// What the host does with the car of a player who dropped out, until it is back or its
/// grace period ends (then the car retires).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum AwayPolicy {
    /// Keep applying the player's last input.
    Hold,
    /// Neutral steering, full brake and handbrake.
    #[default]
    Park,
}

impl AwayPolicy {
    fn input(self, held: WireInput) -> WireInput {
        match self {
            AwayPolicy::Hold => held,
            AwayPolicy::Park => PlayerInput {
                steer: 0,
                throttle: 0,
                brake: 255,
                buttons: crate::sim::input::BUTTON_HANDBRAKE,
            }
            .encode(),
        }
    }
}

/// Settings shared by host and peers.
#[derive(Clone, Debug)]
pub struct SessionConfig {
    /// Program version, compared at join.
    pub program: String,
    /// Asset fingerprint, compared at join.
    pub assets: u64,
    /// Host: hash interval in ticks.
    pub hash_every: u16,
    /// Host: fixed input delay in ticks; `None` adapts it to the measured round trip.
    pub input_delay: Option<u8>,
    /// A peer silent this long is gone (ms).
    pub timeout_ms: u64,
    /// Session id (host: chosen at random by the app).
    pub session_id: u32,
    /// Host: car names a joiner may choose (empty: any).
    pub known_cars: Vec<String>,
    /// A join code: every packet goes through a SPAKE2-keyed authenticated channel
    /// (`net::secure`); the host admits only joiners that know it.
    pub join_code: Option<String>,
    /// Host: the car of a player who dropped out, while it may come back.
    pub away: AwayPolicy,
    /// Host: how long a dropped player may come back and take its slot again (ms).
    pub grace_ms: u64,
    /// Peers: elect a new host among themselves when the host is silent for `timeout_ms`.
    pub migrate: bool,
}

impl Default for SessionConfig {
    fn default() -> Self {
        SessionConfig {
            program: env!("CARGO_PKG_VERSION").into(),
            assets: 0,
            hash_every: 30,
            input_delay: None,
            timeout_ms: 3000,
            session_id: 1,
            known_cars: Vec::new(),
            join_code: None,
            away: AwayPolicy::Park,
            grace_ms: 60_000,
            migrate: true,
        }
    }
}

/// What the app must do, in order.
#[derive(Clone, Debug, PartialEq)]
pub enum Request {
    /// Build the race from this setup; the sim starts at tick 0. `slot` is this peer's car.
    StartRace {
        /// Race number in the event (0 first).
        race: u16,
        /// Single race, tournament or knock-out.
        race_type: RaceType,
        /// The race.
        setup: SetupDesc,
        /// This peer's slot (none: spectator).
        slot: Option<u8>,
    },
    /// Call [`Session::set_local_input`] with the local player's input for `tick`.
    SampleInput {
        /// The frame the input is for.
        tick: u32,
    },
    /// Step the sim with frame `frame` (the sim goes from tick `frame` to `frame + 1`); then
    /// report the hash of tick `frame + 1` if asked, and a snapshot of it if asked.
    AdvanceTick {
        /// Frame index.
        frame: u32,
        /// The confirmed inputs.
        inputs: FrameInputs,
        /// Call [`Session::report_hash`] after the step.
        report_hash: bool,
        /// Call [`Session::store_snapshot`] after the step (host).
        snapshot: bool,
    },
    /// Replace the sim's state by this snapshot (the sim is then at `tick`).
    LoadSnapshot {
        /// Its tick.
        tick: u32,
        /// `Sim::snapshot` bytes.
        bytes: Vec<u8>,
    },
    /// Call [`Session::store_snapshot`] with a snapshot of the sim, which is at `tick` (a peer
    /// that just became the host needs one for the others).
    StoreSnapshot {
        /// The sim's tick.
        tick: u32,
    },
    /// A chat line (relayed by the host).
    Chat {
        /// Speaker.
        from: String,
        /// Text.
        text: String,
    },
    /// The lobby changed (peers).
    Lobby {
        /// Players and spectators.
        players: Vec<LobbyEntry>,
        /// The race the host will start.
        setup: SetupDesc,
        /// Race type.
        race_type: RaceType,
    },
    /// The host refused us.
    Refused {
        /// Its reason.
        reason: String,
    },
}

/// Counters reported at the end of a race.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct SessionStats {
    /// Hash mismatches found (peer).
    pub desyncs_detected: u32,
    /// Snapshots loaded to repair them (peer) or sent (host).
    pub resyncs: u32,
    /// Bytes sent.
    pub bytes_sent: u64,
    /// Bytes received.
    pub bytes_received: u64,
    /// Packets sent.
    pub packets_sent: u64,
    /// Packets received and accepted.
    pub packets_received: u64,
    /// Packets dropped as malformed, foreign or unexpected.
    pub packets_rejected: u64,
    /// Smoothed round trip to the host (ms).
    pub rtt_ms: f64,
    /// Smoothed mean deviation of the round trip (ms): the jitter the input delay allows for.
    pub rtt_deviation_ms: f64,
    /// Input delay in use (ticks).
    pub input_delay_ticks: u8,
    /// Ticks this peer's clock wanted to advance but lacked the host's frame.
    pub stall_ticks: u32,
    /// The hash tick of the latest mismatch found (peer).
    pub last_desync_tick: Option<u32>,
    /// Inputs of peers that had not arrived when the host assembled their frame, so the
    /// previous input was held in their place (host).
    pub inputs_late: u32,
    /// Hash ticks of the mismatches found, in order (peer; the first [`MAX_DESYNC_TICKS`]).
    pub desync_ticks: Vec<u32>,
    /// Host hashes compared with our own (peer).
    pub hashes_checked: u32,
    /// Bytes sent only to keep peers correct: the hash fields riding on frame packets (host)
    /// and resync requests and snapshot acks (peer).
    pub check_bytes: u64,
    /// Bytes of snapshot chunks sent (host).
    pub resync_bytes: u64,
    /// Datagrams dropped by the authenticated channels, by reason (with a join code).
    pub auth: AuthStats,
    /// Players who dropped out and came back, or took their slot back from a new address (host).
    pub rejoins: u32,
    /// Players who dropped out (host; each counted once per drop).
    pub drops: u32,
    /// The tick the race continued from after the host disappeared (peers and the new host).
    pub migrated_at: Option<u32>,
    /// The slot of the peer that took the host's place (with `migrated_at`).
    pub new_host_slot: Option<u8>,
}

/// What a session hands back from one poll.
#[derive(Debug, Default)]
pub struct Output {
    /// Datagrams to send.
    pub send: Vec<(SocketAddr, Vec<u8>)>,
    /// Requests for the app, in order.
    pub requests: Vec<Request>,
}

struct OutgoingSnapshot {
    tick: u32,
    chunks: Vec<Vec<u8>>,
    checksum: u64,
    last_sent: u64,
}

struct RemotePeer {
    addr: SocketAddr,
    slot: Option<u8>,
    last_heard: u64,
    frames_below: u32,
    inputs: BTreeMap<u32, WireInput>,
    inputs_below: u32,
    held: WireInput,
    gone: bool,
    retired: bool,
    started: bool,
    snapshot: Option<OutgoingSnapshot>,
    last_frames_sent: u64,
    nick: String,
    ready: bool,
    late: bool,
    /// Proves the slot is this player's when it comes back from elsewhere (0: unknown here,
    /// after a migration).
    token: u64,
    /// [`token_digest`] of the token: what a rejoin is checked against.
    token_digest: u64,
    /// Silent since (ms), while the grace period runs.
    away_since: Option<u64>,
    /// A new host tells this peer to follow it (until its first answer).
    announce_new_host: bool,
}

struct Host {
    setup: SetupDesc,
    local_slot: Option<u8>,
    peers: Vec<RemotePeer>,
    frames: Vec<WireFrame>,
    start_ms: Option<u64>,
    local_inputs: BTreeMap<u32, WireInput>,
    local_held: WireInput,
    sampled_below: u32,
    snapshots: VecDeque<(u32, Vec<u8>)>,
    /// The host's recent hashes (tick, hash), oldest first.
    recent_hashes: VecDeque<(u32, u64)>,
    last_start_sent: u64,
    race: u16,
    race_type: RaceType,
    eliminated: u64,
    lobby_changed: bool,
    last_lobby_sent: u64,
    version_refusals: BTreeMap<SocketAddr, u64>,
    roster_changed: bool,
    last_roster_sent: u64,
    /// After a migration: the tick the race continued from.
    took_over_at: Option<u32>,
    /// Slots that retire at the next frame assembled (the old host's, after a migration).
    retire_next: u64,
    /// Joins from new addresses in the current second: (second, count).
    join_second: (u64, u32),
}

struct Incoming {
    tick: u32,
    checksum: u64,
    chunks: Vec<Option<Vec<u8>>>,
}

struct Peer {
    host: SocketAddr,
    nick: String,
    car: String,
    spectate: bool,
    welcomed: bool,
    refused: bool,
    slot: Option<u8>,
    started: bool,
    frames: Vec<Option<WireFrame>>,
    next_sim: u32,
    est_start: Option<f64>,
    sampled_below: u32,
    unacked: BTreeMap<u32, WireInput>,
    own_hashes: BTreeMap<u32, u64>,
    host_hashes: BTreeMap<u32, u64>,
    checked_below: u32,
    resync_asked: Option<u64>,
    incoming: Option<Incoming>,
    last_join_sent: Option<u64>,
    last_ping: u64,
    last_clock_frame: u32,
    last_inputs_sent: u64,
    loaded_once: bool,
    /// The last snapshot loaded, and when it was last acknowledged: the host resends chunks
    /// until an acknowledgement reaches it, so a lost one is repeated.
    last_loaded: Option<(u32, u64)>,
    delay: u8,
    race: Option<u16>,
    ready: bool,
    last_ready_sent: u64,
    /// Slot and token to take back (a restarted player).
    rejoin: Option<(u8, u64)>,
    /// Our slot's token, from the Welcome.
    token: u64,
    /// The other peers, as the host sees them, and which one we are.
    roster: Vec<(SocketAddr, Option<u8>, u64)>,
    me: Option<SocketAddr>,
    host_slot: Option<u8>,
    last_host_heard: u64,
    migration: Option<Migration>,
    /// The race as started (a peer becoming host needs it).
    setup: Option<SetupDesc>,
    /// The car the host's last lobby shows in our slot (we ask again while it differs).
    lobby_car: Option<String>,
    race_type: RaceType,
}

/// A peer's view of an election after the host went silent.
struct Migration {
    since: u64,
    last_sent: u64,
    /// Candidates heard: address -> (rank, when).
    heard: BTreeMap<SocketAddr, ((u8, u8), u64)>,
    /// The candidate we wait for, and since when.
    waiting_for: Option<(SocketAddr, u64)>,
    /// Candidates that were elected but never announced themselves.
    dead: Vec<SocketAddr>,
}

enum Role {
    Host(Box<Host>),
    Peer(Box<Peer>),
}

/// A lockstep session: the host's or a joining peer's.
pub struct Session {
    config: SessionConfig,
    role: Role,
    stats: SessionStats,
    out: Output,
    secure: Option<Secure>,
}

/// The first 8 bytes of the token's SHA-256: peers learn it from the roster, so a new host can
/// check a returning player's token without ever having seen it.
fn token_digest(token: u64) -> u64 {
    use sha2::Digest;
    let d = sha2::Sha256::digest(token.to_le_bytes());
    u64::from_le_bytes([d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7]])
}

fn random_token() -> u64 {
    let k = crate::net::secure::random_key();
    u64::from_le_bytes([k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7]]) | 1
}

/// Input delay (ticks) for a measured round trip and its mean deviation: an input sampled when
/// its tick is `delay` ahead of the host's clock must reach the host before the host assembles
/// that frame (one tick after the clock reaches it), after a one-way trip, twice the deviation
/// (jitter), and one lost datagram re-sent with the next tick's inputs.
fn delay_for_rtt(rtt_ms: f64, deviation_ms: f64) -> u8 {
    let need_ms = rtt_ms / 2.0 + 2.0 * deviation_ms + TICK_MS;
    ((need_ms / TICK_MS).ceil() as i64 - 1).clamp(1, 30) as u8
}

fn decode_frame(frame: &WireFrame, slots: usize) -> FrameInputs {
    FrameInputs {
        inputs: (0..slots)
            .map(|i| {
                frame
                    .inputs
                    .get(i)
                    .and_then(|b| PlayerInput::decode(*b))
                    .unwrap_or_default()
            })
            .collect(),
        retire: frame.retire,
    }
}

impl Session {
    /// A host for the race `setup`, itself driving `local_slot` (none: a dedicated watcher).
    /// Human slots are those of `setup.cars` without a bot; joiners take the free ones in order.
    pub fn host(config: SessionConfig, setup: SetupDesc, local_slot: Option<u8>) -> Session {
        let delay = config.input_delay.unwrap_or(2);
        Session {
            stats: SessionStats {
                input_delay_ticks: delay,
                ..SessionStats::default()
            },
            role: Role::Host(Box::new(Host {
                setup,
                local_slot,
                peers: Vec::new(),
                frames: Vec::new(),
                start_ms: None,
                local_inputs: BTreeMap::new(),
                local_held: [0; 4],
                sampled_below: 0,
                snapshots: VecDeque::new(),
                recent_hashes: VecDeque::new(),
                last_start_sent: 0,
                race: 0,
                race_type: RaceType::Single,
                eliminated: 0,
                lobby_changed: true,
                last_lobby_sent: 0,
                version_refusals: BTreeMap::new(),
                roster_changed: true,
                last_roster_sent: 0,
                took_over_at: None,
                retire_next: 0,
                join_second: (0, 0),
            })),
            secure: config
                .join_code
                .as_deref()
                .map(|c| Secure::host(c, crate::net::secure::random_key())),
            config,
            out: Output::default(),
        }
    }

    /// A peer joining the host at `host`.
    pub fn join(config: SessionConfig, host: SocketAddr, nick: &str, car: &str, spectate: bool) -> Session {
        Self::rejoin(config, host, nick, car, spectate, None)
    }

    /// A peer joining the host at `host`; with `ticket` (slot, token from an earlier
    /// [`Session::ticket`]) it asks for its slot in the race in progress back.
    pub fn rejoin(
        config: SessionConfig,
        host: SocketAddr,
        nick: &str,
        car: &str,
        spectate: bool,
        ticket: Option<(u8, u64)>,
    ) -> Session {
        Session {
            secure: config.join_code.as_deref().map(|c| Secure::joiner(c, host)),
            stats: SessionStats {
                input_delay_ticks: 2,
                ..SessionStats::default()
            },
            role: Role::Peer(Box::new(Peer {
                host,
                nick: nick.into(),
                car: car.into(),
                spectate,
                welcomed: false,
                refused: false,
                slot: None,
                started: false,
                frames: Vec::new(),
                next_sim: 0,
                est_start: None,
                sampled_below: 0,
                unacked: BTreeMap::new(),
                own_hashes: BTreeMap::new(),
                host_hashes: BTreeMap::new(),
                checked_below: 0,
                resync_asked: None,
                incoming: None,
                last_join_sent: None,
                last_ping: 0,
                last_clock_frame: 0,
                last_inputs_sent: 0,
                loaded_once: false,
                last_loaded: None,
                delay: 2,
                race: None,
                ready: true,
                last_ready_sent: 0,
                rejoin: ticket,
                token: 0,
                roster: Vec::new(),
                me: None,
                host_slot: None,
                last_host_heard: 0,
                migration: None,
                setup: None,
                lobby_car: None,
                race_type: RaceType::Single,
            })),
            config,
            out: Output::default(),
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> &SessionStats {
        &self.stats
    }

    /// Peer: the slot and token that let this player take its slot back after a restart
    /// (once welcomed with a slot).
    pub fn ticket(&self) -> Option<(u8, u64)> {
        match &self.role {
            Role::Peer(p) if p.welcomed && p.token != 0 => p.slot.map(|s| (s, p.token)),
            _ => None,
        }
    }

    /// Host: whether the slot's player is away (dropped, within its grace period).
    pub fn is_away(&self, slot: u8) -> bool {
        match &self.role {
            Role::Host(h) => h
                .peers
                .iter()
                .any(|p| p.slot == Some(slot) && !p.gone && p.away_since.is_some()),
            Role::Peer(_) => false,
        }
    }

    /// Peer: the address of the host we follow.
    pub fn host_addr(&self) -> Option<SocketAddr> {
        match &self.role {
            Role::Peer(p) => Some(p.host),
            Role::Host(_) => None,
        }
    }

    /// Whether this is the host.
    pub fn is_host(&self) -> bool {
        matches!(self.role, Role::Host(_))
    }

    /// Host: number of joined peers that are still there.
    pub fn connected_peers(&self) -> usize {
        match &self.role {
            Role::Host(h) => h.peers.iter().filter(|p| !p.gone).count(),
            Role::Peer(_) => 0,
        }
    }

    /// Host: number of joined, present peers that drive a car.
    pub fn joined_players(&self) -> usize {
        match &self.role {
            Role::Host(h) => h.peers.iter().filter(|p| !p.gone && p.slot.is_some()).count(),
            Role::Peer(_) => 0,
        }
    }

    /// Host: whether every joined, present peer holds all frames below `tick`.
    pub fn all_peers_have(&self, tick: u32) -> bool {
        match &self.role {
            Role::Host(h) => h.peers.iter().all(|p| p.gone || p.frames_below >= tick),
            Role::Peer(_) => true,
        }
    }

    /// Host: starts the race now (tick 0 at `now`).
    pub fn start(&mut self, now: u64) {
        if let Role::Host(h) = &mut self.role {
            if h.start_ms.is_none() {
                h.start_ms = Some(now);
                self.out.requests.push(Request::StartRace {
                    race: h.race,
                    race_type: h.race_type,
                    setup: h.setup.clone(),
                    slot: h.local_slot,
                });
                h.last_start_sent = 0;
            }
        }
    }

    fn lobby_of(h: &Host) -> Vec<LobbyEntry> {
        let mut players = vec![LobbyEntry {
            nick: "host".into(),
            slot: h.local_slot,
            ready: true,
        }];
        players.extend(h.peers.iter().filter(|p| !p.gone).map(|p| LobbyEntry {
            nick: p.nick.clone(),
            slot: p.slot,
            ready: p.ready,
        }));
        players
    }

    /// Host: the lobby as it stands (host first).
    pub fn lobby(&self) -> Vec<LobbyEntry> {
        match &self.role {
            Role::Host(h) => Self::lobby_of(h),
            Role::Peer(_) => Vec::new(),
        }
    }

    /// Host: whether every present joiner is ready.
    pub fn all_ready(&self) -> bool {
        match &self.role {
            Role::Host(h) => h.peers.iter().all(|p| p.gone || p.ready),
            Role::Peer(_) => false,
        }
    }

    /// Host, before the first start: changes the race (track, laps, cars). Returns false once
    /// the event has started or if the new setup drops a joined player's slot.
    pub fn set_setup(&mut self, setup: SetupDesc) -> bool {
        let Role::Host(h) = &mut self.role else { return false };
        let needed = h.peers.iter().filter_map(|p| p.slot).chain(h.local_slot).max();
        if h.start_ms.is_some() || h.race > 0 || needed.is_some_and(|s| s as usize >= setup.cars.len()) {
            return false;
        }
        h.setup = setup;
        h.lobby_changed = true;
        true
    }

    /// Host: the race setup as it stands.
    pub fn setup(&self) -> Option<&SetupDesc> {
        match &self.role {
            Role::Host(h) => Some(&h.setup),
            Role::Peer(_) => None,
        }
    }

    /// Host, before the first start: single race, tournament or knock-out.
    pub fn set_race_type(&mut self, race_type: RaceType) {
        if let Role::Host(h) = &mut self.role {
            if h.start_ms.is_none() && h.race == 0 {
                h.race_type = race_type;
                h.lobby_changed = true;
            }
        }
    }

    /// Host: the race type of the event.
    pub fn race_type(&self) -> RaceType {
        match &self.role {
            Role::Host(h) => h.race_type,
            Role::Peer(p) => p.race_type,
        }
    }

    /// Peer: tells the host we are leaving, so it frees the slot at once instead of waiting
    /// for the timeout. (A host that leaves is replaced by the others after the timeout.)
    pub fn leave(&mut self) {
        if let Role::Peer(p) = &self.role {
            let host = p.host;
            self.push(host, Message::Leave);
        }
    }

    /// Host: starts the next race of the event now; `eliminated` slots (knock-out) watch it.
    pub fn next_race(&mut self, now: u64, eliminated: u64) {
        let Role::Host(h) = &mut self.role else { return };
        if h.start_ms.is_none() {
            return;
        }
        h.race += 1;
        h.eliminated = eliminated;
        h.frames.clear();
        h.local_inputs.clear();
        h.local_held = [0; 4];
        h.sampled_below = 0;
        h.snapshots.clear();
        h.recent_hashes.clear();
        for p in h.peers.iter_mut() {
            p.frames_below = 0;
            p.inputs.clear();
            p.inputs_below = 0;
            p.held = [0; 4];
            p.started = false;
            p.snapshot = None;
            p.retired = false;
        }
        h.start_ms = None;
        self.start(now);
    }

    /// Host: the race number of the event now running (0 first).
    pub fn race(&self) -> u16 {
        match &self.role {
            Role::Host(h) => h.race,
            Role::Peer(p) => p.race.unwrap_or(0),
        }
    }

    /// Sends a chat line (a peer to the host, which relays it; the host to everyone).
    pub fn chat(&mut self, text: &str) {
        let text: String = text.chars().filter(|c| !c.is_control()).collect();
        let mut text = text;
        while text.len() > crate::net::messages::MAX_CHAT {
            text.pop();
        }
        match &self.role {
            Role::Host(h) => {
                let targets: Vec<SocketAddr> = h.peers.iter().filter(|p| !p.gone).map(|p| p.addr).collect();
                for to in targets {
                    self.push(
                        to,
                        Message::ChatRelay {
                            from: "host".into(),
                            text: text.clone(),
                        },
                    );
                }
            }
            Role::Peer(p) => {
                let host = p.host;
                self.push(host, Message::Chat { text });
            }
        }
    }

    /// Peer: ready (or not) to start.
    pub fn set_ready(&mut self, ready: bool) {
        if let Role::Peer(p) = &mut self.role {
            p.ready = ready;
            p.last_ready_sent = 0;
        }
    }

    /// Before the start: the car this player wants. A peer asks the host (which checks it);
    /// the host changes its own slot's car. Returns false when the event has started, the
    /// host has no slot of its own, or the car is not one the session knows.
    pub fn set_car(&mut self, car: &str) -> bool {
        if !self.config.known_cars.is_empty() && !self.config.known_cars.iter().any(|c| c == car) {
            return false;
        }
        match &mut self.role {
            Role::Peer(p) => {
                if p.started || p.spectate {
                    return false;
                }
                p.car = car.into();
                p.last_ready_sent = 0;
                true
            }
            Role::Host(h) => {
                let Some(slot) = h.local_slot.filter(|_| h.start_ms.is_none() && h.race == 0) else {
                    return false;
                };
                match h.setup.cars.get_mut(slot as usize) {
                    Some(entry) => {
                        entry.0 = car.into();
                        h.lobby_changed = true;
                        true
                    }
                    None => false,
                }
            }
        }
    }

    /// The local player's input for a tick asked for by [`Request::SampleInput`].
    pub fn set_local_input(&mut self, tick: u32, input: PlayerInput) {
        let wire = input.encode();
        match &mut self.role {
            Role::Host(h) => {
                h.local_inputs.insert(tick, wire);
            }
            Role::Peer(p) => {
                if p.slot.is_some() && tick >= p.next_sim {
                    p.unacked.insert(tick, wire);
                }
            }
        }
    }

    /// The state hash of `tick`, asked for by [`Request::AdvanceTick`].
    pub fn report_hash(&mut self, tick: u32, hash: u64) {
        match &mut self.role {
            Role::Host(h) => {
                h.recent_hashes.push_back((tick, hash));
                while h.recent_hashes.len() > KEPT_HASHES {
                    h.recent_hashes.pop_front();
                }
            }
            Role::Peer(p) => {
                p.own_hashes.insert(tick, hash);
                while p.own_hashes.len() > KEPT_HASHES {
                    p.own_hashes.pop_first();
                }
            }
        }
    }

    /// Host: a snapshot of `tick`, asked for by [`Request::AdvanceTick`].
    pub fn store_snapshot(&mut self, tick: u32, bytes: &[u8]) {
        if let Role::Host(h) = &mut self.role {
            h.snapshots.push_back((tick, lz4_flex::compress_prepend_size(bytes)));
            while h.snapshots.len() > KEPT_SNAPSHOTS {
                h.snapshots.pop_front();
            }
        }
    }

    fn push(&mut self, to: SocketAddr, message: Message) {
        let packet = Packet {
            session: self.config.session_id,
            message,
        };
        if let Some(bytes) = packet.encode() {
            self.count_correctness_bytes(&packet.message, bytes.len());
            let bytes = match self.secure.as_mut() {
                // No channel to it (yet): nothing may go there; the resends carry on later.
                Some(sec) => match sec.seal(&to, &bytes) {
                    Some(sealed) => sealed,
                    None => return,
                },
                None => bytes,
            };
            self.stats.bytes_sent += bytes.len() as u64;
            self.stats.packets_sent += 1;
            self.out.send.push((to, bytes));
        }
    }

    /// Bytes of `message` (encoded as `len` bytes) that serve only correctness: see
    /// [`SessionStats::check_bytes`] and [`SessionStats::resync_bytes`].
    fn count_correctness_bytes(&mut self, message: &Message, len: usize) {
        match message {
            // Varint tick + 8-byte hash each; an empty list costs its length byte, as `None` would.
            Message::Frames { hashes, .. } => {
                self.stats.check_bytes += postcard::to_allocvec(hashes).map_or(0, |b| b.len().saturating_sub(1) as u64);
            }
            Message::ResyncRequest { .. } | Message::SnapshotAck { .. } => self.stats.check_bytes += len as u64,
            Message::SnapshotChunk { .. } => self.stats.resync_bytes += len as u64,
            _ => {}
        }
    }

    /// Feeds the time and the datagrams received since the last poll; returns what to send and
    /// what to do.
    pub fn poll(&mut self, now: u64, inbound: &[(SocketAddr, Vec<u8>)]) -> Output {
        for (from, bytes) in inbound {
            self.stats.bytes_received += bytes.len() as u64;
            let opened;
            let bytes = match self.secure.as_mut() {
                Some(sec) => match sec.open(now, *from, bytes) {
                    Inbound::Data(payload) => {
                        opened = payload;
                        &opened
                    }
                    Inbound::Handshake => continue,
                    Inbound::Dropped(_) => {
                        self.stats.packets_rejected += 1;
                        continue;
                    }
                },
                None => bytes,
            };
            match Packet::decode(bytes) {
                Ok(packet) => {
                    if self.handle(now, *from, packet) {
                        self.stats.packets_received += 1;
                    } else {
                        self.stats.packets_rejected += 1;
                    }
                }
                Err(DecodeError::Version(theirs)) => {
                    self.stats.packets_rejected += 1;
                    self.other_version(now, *from, theirs, bytes);
                }
                Err(_) => self.stats.packets_rejected += 1,
            }
        }
        if self.is_host() {
            self.host_tick(now);
        } else {
            self.peer_tick(now);
        }
        if let Some(sec) = self.secure.as_mut() {
            let mut handshake = sec.take_outbox();
            handshake.extend(sec.drive(now));
            for (to, bytes) in handshake {
                self.stats.bytes_sent += bytes.len() as u64;
                self.stats.packets_sent += 1;
                self.out.send.push((to, bytes));
            }
            self.stats.auth = sec.stats().clone();
            if sec.failed() {
                if let Role::Peer(p) = &mut self.role {
                    if !p.refused {
                        p.refused = true;
                        self.out.requests.push(Request::Refused {
                            reason: "wrong join code: the host's handshake does not verify with it".into(),
                        });
                    }
                }
            }
        }
        std::mem::take(&mut self.out)
    }

    /// A packet of another protocol version. The host answers an unknown sender, at most once a
    /// second, with a refusal in a frozen form every version can read: the header, then
    /// `REFUSE:` and a text. A peer shows such a refusal from its host.
    fn other_version(&mut self, now: u64, from: SocketAddr, theirs: u8, bytes: &[u8]) {
        match &mut self.role {
            Role::Host(h) => {
                if h.peers.iter().any(|p| p.addr == from) {
                    return;
                }
                if h.version_refusals.len() > 256 {
                    h.version_refusals.clear();
                }
                let last = h.version_refusals.get(&from).copied();
                if last.is_some_and(|t| now.saturating_sub(t) < 1000) {
                    return;
                }
                h.version_refusals.insert(from, now);
                let text = format!(
                    "REFUSE:protocol version differs: host {PROTOCOL_VERSION}, joiner {theirs}; program {}",
                    self.config.program
                );
                let mut out = Vec::with_capacity(HEADER_LEN + text.len());
                out.extend_from_slice(&MAGIC);
                out.push(PROTOCOL_VERSION);
                out.extend_from_slice(&0u32.to_le_bytes());
                out.extend_from_slice(text.as_bytes());
                self.stats.bytes_sent += out.len() as u64;
                self.stats.packets_sent += 1;
                self.out.send.push((from, out));
            }
            Role::Peer(p) => {
                let body = bytes.get(HEADER_LEN..).unwrap_or_default();
                if from == p.host && !p.refused && !p.welcomed {
                    if let Some(reason) = body.strip_prefix(b"REFUSE:") {
                        p.refused = true;
                        let reason = String::from_utf8_lossy(&reason[..reason.len().min(300)]).into_owned();
                        self.out.requests.push(Request::Refused { reason });
                    }
                }
            }
        }
    }

    /// Handles one decoded packet; false when it was not acceptable here.
    fn handle(&mut self, now: u64, from: SocketAddr, packet: Packet) -> bool {
        if let Message::Ping { stamp } = packet.message {
            self.push(from, Message::Pong { stamp });
            return true;
        }
        if self.is_host() {
            self.host_handle(now, from, packet)
        } else {
            self.peer_handle(now, from, packet)
        }
    }

    fn host_handle(&mut self, now: u64, from: SocketAddr, packet: Packet) -> bool {
        let Role::Host(h) = &mut self.role else { return false };
        let known = h.peers.iter().position(|p| p.addr == from && !p.gone);
        if let Message::Join {
            program,
            assets,
            spectate,
            car,
            nick,
            rejoin,
        } = &packet.message
        {
            if let Some(i) = known {
                let (slot, token) = (h.peers[i].slot, h.peers[i].token);
                self.push(from, Message::Welcome { slot, token });
                return true;
            }
            // New addresses: a few per second in total, before any work (a flood of forged
            // joins cannot fill the lobby at once).
            if now / 1000 != h.join_second.0 {
                h.join_second = (now / 1000, 0);
            }
            if h.join_second.1 >= JOINS_PER_S {
                return false;
            }
            h.join_second.1 += 1;
            if let Some((slot, token)) = *rejoin {
                return self.host_rejoin(now, from, slot, token, nick);
            }
            let refuse = if *program != self.config.program {
                Some(format!(
                    "program version differs: host {}, joiner {program}",
                    self.config.program
                ))
            } else if *assets != self.config.assets {
                Some(format!(
                    "assets differ: host {:016x}, joiner {assets:016x}",
                    self.config.assets
                ))
            } else if !self.config.known_cars.is_empty() && !self.config.known_cars.contains(car) {
                Some(format!(
                    "unknown car {car:?}; available: {}",
                    self.config.known_cars.join(", ")
                ))
            } else if h.peers.len() >= 64 {
                Some("the session is full".into())
            } else {
                None
            };
            if let Some(reason) = refuse {
                self.push(from, Message::Refuse { reason });
                return true;
            }
            let taken: Vec<u8> = h.peers.iter().filter_map(|p| p.slot).chain(h.local_slot).collect();
            let slot = if *spectate || h.start_ms.is_some() {
                None
            } else {
                (0..h.setup.cars.len() as u8).find(|s| !h.setup.cars[*s as usize].1 && !taken.contains(s))
            };
            let late = h.start_ms.is_some();
            if let Some(s) = slot {
                h.setup.cars[s as usize].0 = car.clone();
            }
            let token = if slot.is_some() { random_token() } else { 0 };
            h.peers.push(RemotePeer {
                token,
                token_digest: if token == 0 { 0 } else { token_digest(token) },
                away_since: None,
                announce_new_host: false,
                addr: from,
                slot,
                last_heard: now,
                frames_below: 0,
                inputs: BTreeMap::new(),
                inputs_below: 0,
                held: [0; 4],
                gone: false,
                retired: false,
                started: false,
                snapshot: None,
                last_frames_sent: 0,
                nick: nick.clone(),
                ready: false,
                late: false,
            });
            h.lobby_changed = true;
            // A spectator joining a running race starts from a snapshot, but only once it has
            // answered with the session id this Welcome carries: a forged sender address never
            // gets a snapshot (no amplification).
            h.peers.last_mut().expect("just pushed").late = late;
            h.roster_changed = true;
            self.push(from, Message::Welcome { slot, token });
            return true;
        }
        if packet.session != self.config.session_id {
            return false;
        }
        let Some(i) = known else { return false };
        let peer = &mut h.peers[i];
        peer.last_heard = now;
        if peer.away_since.take().is_some() {
            self.stats.rejoins += 1;
        }
        match packet.message {
            Message::Inputs {
                race,
                first_tick,
                inputs,
                frames_below,
            } => {
                if race != h.race || h.start_ms.is_none() {
                    return false; // a previous race's, late
                }
                // Inputs go to the host a peer follows: this one follows us.
                peer.announce_new_host = false;
                if peer.late {
                    peer.late = false;
                    if h.frames.len() > 1 {
                        Self::begin_snapshot(h, i, now, None);
                    }
                }
                let peer = &mut h.peers[i];
                peer.started = true;
                peer.frames_below = peer.frames_below.max(frames_below.min(h.frames.len() as u32));
                let next = h.frames.len() as u32;
                if peer.slot.is_some() {
                    for (k, input) in inputs.iter().enumerate() {
                        let t = first_tick.saturating_add(k as u32);
                        if t >= next && t < next + WINDOW {
                            peer.inputs.insert(t, *input);
                        }
                    }
                    let mut below = peer.inputs_below.max(next);
                    while peer.inputs.contains_key(&below) {
                        below += 1;
                    }
                    peer.inputs_below = below;
                }
                true
            }
            Message::Chat { text } => {
                let from = peer.nick.clone();
                let relay = Message::ChatRelay {
                    from: from.clone(),
                    text: text.clone(),
                };
                let targets: Vec<SocketAddr> = h.peers.iter().filter(|p| !p.gone).map(|p| p.addr).collect();
                self.out.requests.push(Request::Chat { from, text });
                for to in targets {
                    self.push(to, relay.clone());
                }
                true
            }
            Message::Ready { ready } => {
                if peer.ready != ready {
                    peer.ready = ready;
                    h.lobby_changed = true;
                }
                true
            }
            Message::Car { car } => {
                // Only before the event starts, for a player's own slot, and a known car.
                let known_car = self.config.known_cars.is_empty() || self.config.known_cars.contains(&car);
                if let (Some(slot), true, true) = (peer.slot, h.start_ms.is_none() && h.race == 0, known_car) {
                    if let Some(entry) = h.setup.cars.get_mut(slot as usize) {
                        if entry.0 != car {
                            entry.0 = car;
                            h.lobby_changed = true;
                        }
                    }
                }
                true
            }
            Message::ResyncRequest { tick } => {
                self.stats.resyncs += 1;
                if peer.snapshot.is_none() {
                    Self::begin_snapshot(h, i, now, Some(tick));
                }
                true
            }
            Message::SnapshotAck { tick } => {
                if peer.snapshot.as_ref().is_some_and(|s| s.tick == tick) {
                    peer.snapshot = None;
                    peer.frames_below = peer.frames_below.max(tick);
                }
                true
            }
            Message::Leave => {
                peer.gone = true;
                h.roster_changed = true;
                let addr = peer.addr;
                if let Some(sec) = self.secure.as_mut() {
                    sec.forget(&addr);
                }
                true
            }
            Message::Pong { .. } => true,
            _ => false,
        }
    }

    /// A player coming back from `from` (a restarted process) with its slot's token: it gets the
    /// slot again and, once it answers, a snapshot and the frames since. A wrong token, a slot
    /// never held or one whose grace period ended is refused.
    fn host_rejoin(&mut self, now: u64, from: SocketAddr, slot: u8, token: u64, nick: &str) -> bool {
        let Role::Host(h) = &mut self.role else { return false };
        let found = h
            .peers
            .iter()
            .position(|p| p.slot == Some(slot) && !p.gone && token != 0 && p.token_digest == token_digest(token));
        let Some(i) = found else {
            self.push(
                from,
                Message::Refuse {
                    reason: format!("slot {slot} cannot be taken back: not this player's, or its grace period is over"),
                },
            );
            return true;
        };
        let next = h.frames.len() as u32;
        let running = h.start_ms.is_some();
        let p = &mut h.peers[i];
        p.token = token;
        let old = std::mem::replace(&mut p.addr, from);
        p.nick = nick.into();
        p.last_heard = now;
        p.away_since = None;
        p.announce_new_host = false;
        p.started = false;
        p.late = running;
        p.snapshot = None;
        p.frames_below = 0;
        p.inputs.clear();
        p.inputs_below = next;
        h.roster_changed = true;
        h.lobby_changed = true;
        self.stats.rejoins += 1;
        if old != from {
            if let Some(sec) = self.secure.as_mut() {
                sec.forget(&old);
            }
        }
        self.push(
            from,
            Message::Welcome {
                slot: Some(slot),
                token,
            },
        );
        true
    }

    /// Starts sending peer `i` a snapshot: of tick `wanted` if still kept (so the peer can diff
    /// the very tick its hash differed at), else the latest.
    fn begin_snapshot(h: &mut Host, i: usize, now: u64, wanted: Option<u32>) {
        let exact = wanted.and_then(|w| h.snapshots.iter().find(|(t, _)| *t == w));
        let Some((tick, bytes)) = exact.or(h.snapshots.back()) else {
            return;
        };
        let chunks: Vec<Vec<u8>> = bytes.chunks(CHUNK).map(<[u8]>::to_vec).collect();
        if chunks.is_empty() || chunks.len() > MAX_CHUNKS as usize {
            return;
        }
        h.peers[i].snapshot = Some(OutgoingSnapshot {
            tick: *tick,
            checksum: hash_bytes(bytes),
            chunks,
            last_sent: now.saturating_sub(RESEND_MS),
        });
    }

    fn host_tick(&mut self, now: u64) {
        let config_delay = self.config.input_delay;
        let timeout = self.config.timeout_ms;
        let grace = self.config.grace_ms;
        let away = self.config.away;
        let hash_every = self.config.hash_every.max(1) as u32;
        let Role::Host(h) = &mut self.role else { return };
        let mut sends: Vec<(SocketAddr, Message)> = Vec::new();
        // Peers silent too long: a player of a running race is away for its grace period (its
        // car held or parked, see `AwayPolicy`), then gone; anyone else is gone at once.
        let mut forget = Vec::new();
        // (In the lobby nobody times out: a joiner leaves by `Leave`.)
        for p in h.peers.iter_mut().filter(|p| !p.gone && h.start_ms.is_some()) {
            let silent = now.saturating_sub(p.last_heard) > timeout;
            match p.away_since {
                None if silent && h.start_ms.is_some() && p.slot.is_some() => {
                    p.away_since = Some(now);
                    self.stats.drops += 1;
                }
                None if silent => p.gone = true,
                Some(since) if now.saturating_sub(since) > grace => p.gone = true,
                _ => {}
            }
            if p.gone {
                h.roster_changed = true;
                forget.push(p.addr);
            }
        }
        if let Some(sec) = self.secure.as_mut() {
            for a in forget {
                sec.forget(&a);
            }
        }
        if h.roster_changed || now.saturating_sub(h.last_roster_sent) >= ROSTER_MS {
            h.roster_changed = false;
            h.last_roster_sent = now;
            // Players first (they may take over), then spectators, as many as fit.
            let mut members: Vec<(SocketAddr, Option<u8>, u64)> = h
                .peers
                .iter()
                .filter(|p| !p.gone)
                .map(|p| (p.addr, p.slot, p.token_digest))
                .collect();
            members.sort_by_key(|(_, slot, _)| slot.is_none());
            members.truncate(crate::net::messages::MAX_ROSTER);
            for (you, (addr, _, _)) in members.iter().enumerate() {
                sends.push((
                    *addr,
                    Message::Roster {
                        race: h.race,
                        members: members.clone(),
                        you: you as u8,
                        host_slot: h.local_slot,
                    },
                ));
            }
        }
        if h.start_ms.is_none() && (h.lobby_changed || now.saturating_sub(h.last_lobby_sent) >= 500) {
            h.lobby_changed = false;
            h.last_lobby_sent = now;
            let lobby = Message::Lobby {
                players: Self::lobby_of(h),
                setup: h.setup.clone(),
                race_type: h.race_type,
            };
            for p in h.peers.iter().filter(|p| !p.gone) {
                sends.push((p.addr, lobby.clone()));
            }
        }
        let Some(start) = h.start_ms else {
            for (to, m) in sends {
                self.push(to, m);
            }
            return;
        };
        let delay = config_delay.unwrap_or(self.stats.input_delay_ticks);
        // Assemble the frames the host clock has reached.
        let target = ((now - start) as f64 / TICK_MS) as u32;
        let slots = h.setup.cars.len();
        let mut assembled = 0;
        while (h.frames.len() as u32) < target && assembled < 8 {
            let f = h.frames.len() as u32;
            let mut frame = WireFrame {
                inputs: vec![[0; 4]; slots],
                // Knocked-out players' cars leave at the first tick: they watch this race.
                retire: (if f == 0 { h.eliminated } else { 0 }) | std::mem::take(&mut h.retire_next),
            };
            if let Some(s) = h.local_slot {
                if let Some(i) = h.local_inputs.remove(&f) {
                    h.local_held = i;
                }
                frame.inputs[s as usize] = h.local_held;
            }
            for p in h.peers.iter_mut() {
                let Some(s) = p.slot else { continue };
                if p.gone {
                    if !p.retired {
                        p.retired = true;
                        frame.retire |= 1 << s;
                    }
                    continue;
                }
                if p.away_since.is_some() {
                    frame.inputs[s as usize] = away.input(p.held);
                    continue;
                }
                match p.inputs.remove(&f) {
                    Some(i) => p.held = i,
                    None if f > 0 => self.stats.inputs_late += 1,
                    None => {}
                }
                frame.inputs[s as usize] = p.held;
            }
            let tick_after = f + 1;
            self.out.requests.push(Request::AdvanceTick {
                frame: f,
                inputs: decode_frame(&frame, slots),
                report_hash: tick_after.is_multiple_of(hash_every),
                snapshot: tick_after.is_multiple_of(hash_every),
            });
            h.frames.push(frame);
            assembled += 1;
        }
        // The host's own input for the frame `delay` ahead of its clock.
        if h.local_slot.is_some() {
            while h.sampled_below <= target + delay as u32 {
                self.out.requests.push(Request::SampleInput { tick: h.sampled_below });
                h.sampled_below += 1;
            }
        }
        let next = h.frames.len() as u32;
        for p in h.peers.iter_mut().filter(|p| !p.gone) {
            if !p.started && now.saturating_sub(h.last_start_sent) >= RESEND_MS {
                sends.push((
                    p.addr,
                    Message::Start {
                        race: h.race,
                        race_type: h.race_type,
                        setup: h.setup.clone(),
                        hash_every: hash_every as u16,
                    },
                ));
            }
            if p.announce_new_host && now.saturating_sub(h.last_start_sent) >= RESEND_MS {
                sends.push((
                    p.addr,
                    Message::NewHost {
                        race: h.race,
                        tick: h.took_over_at.unwrap_or(0),
                    },
                ));
            }
            if p.late || p.away_since.is_some() {
                continue; // no frames before its snapshot, which waits for its first answer
            }
            if let Some(snap) = &mut p.snapshot {
                if now.saturating_sub(snap.last_sent) >= RESEND_MS {
                    snap.last_sent = now;
                    let count = snap.chunks.len() as u16;
                    for (index, data) in snap.chunks.iter().enumerate() {
                        sends.push((
                            p.addr,
                            Message::SnapshotChunk {
                                tick: snap.tick,
                                index: index as u16,
                                count,
                                checksum: snap.checksum,
                                data: data.clone(),
                            },
                        ));
                    }
                }
                continue;
            }
            let fresh = assembled > 0 && p.frames_below < next;
            if fresh || now.saturating_sub(p.last_frames_sent) >= RESEND_MS {
                p.last_frames_sent = now;
                let first = p.frames_below.min(next);
                let end = next.min(first + MAX_FRAMES as u32);
                sends.push((
                    p.addr,
                    Message::Frames {
                        race: h.race,
                        first_tick: first,
                        frames: h.frames[first as usize..end as usize].to_vec(),
                        // Every hash the peer may still lack: one that acknowledges frames past
                        // `tick + HASH_WINDOW` received them in packets that carried it.
                        hashes: h
                            .recent_hashes
                            .iter()
                            .filter(|(t, _)| first <= t + HASH_WINDOW)
                            .take(MAX_HASHES)
                            .copied()
                            .collect(),
                        inputs_below: p.inputs_below.max(next),
                        // 0: each peer adapts its delay to its own round trip.
                        input_delay: config_delay.unwrap_or(0),
                    },
                ));
            }
        }
        if h.peers.iter().any(|p| (!p.started || p.announce_new_host) && !p.gone)
            && now.saturating_sub(h.last_start_sent) >= RESEND_MS
        {
            h.last_start_sent = now;
        }
        for (to, m) in sends {
            self.push(to, m);
        }
    }

    fn peer_handle(&mut self, now: u64, from: SocketAddr, packet: Packet) -> bool {
        let Role::Peer(p) = &mut self.role else { return false };
        if from != p.host {
            return self.peer_handle_other(now, from, packet);
        }
        p.last_host_heard = now;
        match packet.message {
            Message::Welcome { slot, token } => {
                if !p.welcomed {
                    p.welcomed = true;
                    p.slot = if p.spectate { None } else { slot };
                    p.token = token;
                    self.config.session_id = packet.session;
                }
                true
            }
            Message::Roster {
                race,
                members,
                you,
                host_slot,
            } => {
                if p.race.is_some_and(|r| race < r) {
                    return false;
                }
                let me = members[you as usize].0;
                if let Some(sec) = self.secure.as_mut() {
                    let addrs: Vec<SocketAddr> = members.iter().map(|m| m.0).collect();
                    sec.add_group_channels(me, &addrs);
                }
                p.me = Some(me);
                p.roster = members;
                p.host_slot = host_slot;
                true
            }
            Message::Refuse { reason } => {
                if !p.refused && !p.welcomed {
                    p.refused = true;
                    self.out.requests.push(Request::Refused { reason });
                }
                true
            }
            _ if packet.session != self.config.session_id || !p.welcomed => false,
            Message::Start {
                race,
                race_type,
                setup,
                hash_every,
            } => {
                if setup.cars.len() > MAX_SLOTS || p.slot.is_some_and(|s| s as usize >= setup.cars.len()) {
                    return false;
                }
                if p.race.is_none_or(|r| race > r) {
                    // A new race of the event: everything of the previous one is dropped.
                    p.setup = Some(setup.clone());
                    p.race_type = race_type;
                    self.config.hash_every = hash_every;
                    p.race = Some(race);
                    p.started = true;
                    p.frames.clear();
                    p.next_sim = 0;
                    p.est_start = None;
                    p.sampled_below = 0;
                    p.unacked.clear();
                    p.own_hashes.clear();
                    p.host_hashes.clear();
                    p.checked_below = 0;
                    p.resync_asked = None;
                    p.incoming = None;
                    p.last_clock_frame = 0;
                    p.loaded_once = false;
                    p.last_loaded = None;
                    self.out.requests.push(Request::StartRace {
                        race,
                        race_type,
                        setup,
                        slot: p.slot,
                    });
                }
                true
            }
            Message::ChatRelay { from, text } => {
                self.out.requests.push(Request::Chat { from, text });
                true
            }
            Message::Lobby {
                players,
                setup,
                race_type,
            } => {
                p.lobby_car = p.slot.and_then(|s| setup.cars.get(s as usize)).map(|c| c.0.clone());
                self.out.requests.push(Request::Lobby {
                    players,
                    setup,
                    race_type,
                });
                true
            }
            Message::Pong { stamp } => {
                let rtt = now.saturating_sub(stamp) as f64;
                if self.stats.rtt_ms == 0.0 {
                    self.stats.rtt_ms = rtt;
                    self.stats.rtt_deviation_ms = rtt / 2.0;
                } else {
                    // As TCP does (RFC 6298): a smoothed mean and a smoothed mean deviation.
                    let deviation = (rtt - self.stats.rtt_ms).abs();
                    self.stats.rtt_deviation_ms = self.stats.rtt_deviation_ms * 0.75 + deviation * 0.25;
                    self.stats.rtt_ms = self.stats.rtt_ms * 0.8 + rtt * 0.2;
                }
                true
            }
            Message::Frames {
                race,
                first_tick,
                frames,
                hashes,
                inputs_below,
                input_delay,
            } => {
                if !p.started || p.race != Some(race) {
                    return false;
                }
                if first_tick > p.next_sim + WINDOW {
                    return false;
                }
                for (k, f) in frames.into_iter().enumerate() {
                    let t = (first_tick + k as u32) as usize;
                    if t >= p.frames.len() {
                        p.frames.resize(t + 1, None);
                    }
                    if p.frames[t].is_none() {
                        p.frames[t] = Some(f);
                    }
                }
                while p.unacked.first_key_value().is_some_and(|(t, _)| *t < inputs_below) {
                    p.unacked.pop_first();
                }
                for (t, h) in hashes {
                    p.host_hashes.insert(t, h);
                }
                while p.host_hashes.len() > KEPT_HASHES {
                    p.host_hashes.pop_first();
                }
                p.delay = if input_delay == 0 {
                    delay_for_rtt(self.stats.rtt_ms, self.stats.rtt_deviation_ms)
                } else {
                    input_delay.clamp(1, 30)
                };
                self.stats.input_delay_ticks = p.delay;
                // Clock lock: the host assembled frame `have - 1` one tick before `have`, a
                // one-way trip ago. Correct our estimate of its start gently, never jump.
                let have = p.frames.iter().take_while(|f| f.is_some()).count() as f64;
                let implied = now as f64 - have * TICK_MS - self.stats.rtt_ms / 2.0;
                p.est_start = Some(match p.est_start {
                    None => implied,
                    Some(e) => e + (implied - e) * 0.05,
                });
                true
            }
            Message::SnapshotChunk {
                tick,
                index,
                count,
                checksum,
                data,
            } => {
                // Wanted only while a resync is asked for, or by a late joiner that has nothing yet;
                // anything else is a finished transfer's retransmission.
                let wanted = p.resync_asked.is_some() || (!p.loaded_once && p.next_sim == 0);
                if !wanted {
                    // The host still sends a snapshot we loaded: our acknowledgement was lost.
                    if let Some((t, acked)) = p.last_loaded.filter(|(t, _)| *t == tick) {
                        if now.saturating_sub(acked) >= RESEND_MS / 2 {
                            p.last_loaded = Some((t, now));
                            let host = p.host;
                            self.push(host, Message::SnapshotAck { tick });
                        }
                    }
                    return true;
                }
                let restart = p
                    .incoming
                    .as_ref()
                    .is_none_or(|i| i.tick != tick || i.checksum != checksum);
                if restart {
                    p.incoming = Some(Incoming {
                        tick,
                        checksum,
                        chunks: vec![None; count as usize],
                    });
                }
                let Some(inc) = p.incoming.as_mut() else { return false };
                if inc.chunks.len() != count as usize {
                    return false;
                }
                inc.chunks[index as usize] = Some(data);
                if inc.chunks.iter().all(Option::is_some) {
                    let joined: Vec<u8> = inc.chunks.iter().flatten().flatten().copied().collect();
                    let tick = inc.tick;
                    let ok = hash_bytes(&joined) == inc.checksum;
                    p.incoming = None;
                    let claimed = joined
                        .get(..4)
                        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
                        .unwrap_or(usize::MAX);
                    let bytes = if ok && claimed <= MAX_SNAPSHOT {
                        lz4_flex::decompress_size_prepended(&joined).ok()
                    } else {
                        None
                    };
                    let Some(bytes) = bytes else { return false };
                    self.out.requests.push(Request::LoadSnapshot { tick, bytes });
                    // The snapshot is the host's state at `tick`: hashes up to it are settled, and
                    // ours after it came from the diverged state and are recomputed by the replay.
                    p.next_sim = tick;
                    p.checked_below = tick + 1;
                    p.own_hashes.retain(|t, _| *t < tick);
                    p.resync_asked = None;
                    p.loaded_once = true;
                    p.last_loaded = Some((tick, now));
                    if p.frames.len() < tick as usize {
                        p.frames.resize(tick as usize, None);
                    }
                    // Frames below the snapshot are no longer needed: mark them as held.
                    for f in p.frames.iter_mut().take(tick as usize) {
                        if f.is_none() {
                            *f = Some(WireFrame {
                                inputs: Vec::new(),
                                retire: 0,
                            });
                        }
                    }
                    self.stats.resyncs += 1;
                    let host = p.host;
                    self.push(host, Message::SnapshotAck { tick });
                }
                true
            }
            _ => false,
        }
    }

    fn peer_tick(&mut self, now: u64) {
        let hash_every = self.config.hash_every.max(1) as u32;
        let Role::Peer(p) = &mut self.role else { return };
        let mut sends: Vec<Message> = Vec::new();
        if p.refused {
            return;
        }
        if !p.welcomed {
            if p.last_join_sent.is_none_or(|t| now.saturating_sub(t) >= RESEND_MS * 2) {
                p.last_join_sent = Some(now);
                sends.push(Message::Join {
                    program: self.config.program.clone(),
                    assets: self.config.assets,
                    nick: p.nick.clone(),
                    car: p.car.clone(),
                    spectate: p.spectate,
                    rejoin: p.rejoin,
                });
            }
        } else {
            if now.saturating_sub(p.last_ping) >= PING_MS {
                p.last_ping = now;
                sends.push(Message::Ping { stamp: now });
            }
            if !p.started && now.saturating_sub(p.last_ready_sent) >= 500 {
                p.last_ready_sent = now;
                sends.push(Message::Ready { ready: p.ready });
                // Only while the host's lobby shows another car than the one we asked for.
                if p.lobby_car.as_ref().is_some_and(|c| *c != p.car) {
                    sends.push(Message::Car { car: p.car.clone() });
                }
            }
            if p.started {
                // Simulate every confirmed frame we have, in order.
                let mut advanced = 0u32;
                while advanced < 240 {
                    let Some(Some(frame)) = p.frames.get(p.next_sim as usize) else {
                        break;
                    };
                    let slots = frame.inputs.len();
                    let tick_after = p.next_sim + 1;
                    self.out.requests.push(Request::AdvanceTick {
                        frame: p.next_sim,
                        inputs: decode_frame(frame, slots),
                        report_hash: tick_after % hash_every == 0,
                        snapshot: false,
                    });
                    p.next_sim += 1;
                    advanced += 1;
                }
                // Our estimate of the host's clock, and the inputs due for it.
                let clock = p.est_start.map_or(0, |s| ((now as f64 - s) / TICK_MS).max(0.0) as u32);
                // Frames should have arrived up to the host's clock less a one-way trip; ticks
                // beyond that (and a tick of jitter) that we could not simulate are stalls.
                let in_flight = (self.stats.rtt_ms / 2.0 / TICK_MS).ceil() as u32 + 1;
                if clock > p.last_clock_frame {
                    if clock > p.next_sim + in_flight {
                        self.stats.stall_ticks += clock - p.last_clock_frame;
                    }
                    p.last_clock_frame = clock;
                }
                let mut sampled = 0u32;
                if p.slot.is_some() && p.est_start.is_some() {
                    let due = clock.max(p.next_sim) + p.delay as u32;
                    p.sampled_below = p.sampled_below.max(p.next_sim);
                    while p.sampled_below <= due && sampled < MAX_INPUTS as u32 {
                        self.out.requests.push(Request::SampleInput { tick: p.sampled_below });
                        p.sampled_below += 1;
                        sampled += 1;
                    }
                }
                // Inputs (with every unacknowledged one) when there are new ones or new frames to
                // acknowledge, and at least every resend interval.
                if sampled > 0 || advanced > 0 || now.saturating_sub(p.last_inputs_sent) >= RESEND_MS {
                    p.last_inputs_sent = now;
                    let first = p.unacked.first_key_value().map_or(p.next_sim, |(t, _)| *t);
                    let inputs: Vec<WireInput> = p
                        .unacked
                        .range(first..)
                        .take(MAX_INPUTS)
                        .scan(first, |expect, (t, i)| {
                            (*t == *expect).then(|| {
                                *expect += 1;
                                *i
                            })
                        })
                        .collect();
                    let frames_below = p.frames.iter().take_while(|f| f.is_some()).count() as u32;
                    sends.push(Message::Inputs {
                        race: p.race.unwrap_or(0),
                        first_tick: first,
                        inputs,
                        frames_below,
                    });
                }
                // Compare hashes both sides have.
                let mut mismatch = None;
                for (t, theirs) in p.host_hashes.range(p.checked_below..) {
                    match p.own_hashes.get(t) {
                        Some(ours) if ours != theirs => {
                            mismatch = Some(*t);
                            break;
                        }
                        Some(_) => {
                            p.checked_below = t + 1;
                            self.stats.hashes_checked += 1;
                        }
                        None => {}
                    }
                }
                if let Some(t) = mismatch {
                    let asked_recently = p.resync_asked.is_some_and(|a| now.saturating_sub(a) < RESEND_MS * 5);
                    if !asked_recently {
                        if p.resync_asked.is_none() {
                            self.stats.desyncs_detected += 1;
                            self.stats.last_desync_tick = Some(t);
                            if self.stats.desync_ticks.len() < MAX_DESYNC_TICKS {
                                self.stats.desync_ticks.push(t);
                            }
                        }
                        p.resync_asked = Some(now);
                        sends.push(Message::ResyncRequest { tick: t });
                    }
                }
            }
        }
        let host = p.host;
        for m in sends {
            self.push(host, m);
        }
        self.peer_migration(now);
    }

    /// A peer's rank as a candidate for host: in-sync peers first, then by slot (spectators
    /// last); equal ranks are ordered by address. Every peer computes the same order.
    fn rank(in_sync: bool, slot: Option<u8>) -> (u8, u8) {
        (u8::from(!in_sync), slot.unwrap_or(u8::MAX))
    }

    fn peer_in_sync(p: &Peer) -> bool {
        p.resync_asked.is_none() && p.incoming.is_none()
    }

    /// The election after the host went silent: every peer sends its candidacy to the others,
    /// and after [`MIGRATE_SETTLE_MS`] the best candidate heard (ours included) takes over; the
    /// others wait for its `NewHost`, and drop it from the candidates if it never comes.
    fn peer_migration(&mut self, now: u64) {
        let timeout = self.config.timeout_ms;
        let Role::Peer(p) = &mut self.role else { return };
        let Some(me) = p.me else { return };
        if !self.config.migrate || !p.started || p.refused || p.race.is_none() {
            return;
        }
        if p.migration.is_none() && now.saturating_sub(p.last_host_heard) > timeout {
            p.migration = Some(Migration {
                since: now,
                last_sent: 0,
                heard: BTreeMap::new(),
                waiting_for: None,
                dead: Vec::new(),
            });
        }
        let in_sync = Self::peer_in_sync(p);
        let mine = Self::rank(in_sync, p.slot);
        let (race, slot, tick) = (p.race.unwrap_or(0), p.slot, p.next_sim);
        let Some(m) = p.migration.as_mut() else { return };
        let mut sends = Vec::new();
        if now.saturating_sub(m.last_sent) >= RESEND_MS {
            m.last_sent = now;
            for (addr, _, _) in p.roster.iter().filter(|(a, _, _)| *a != me && !m.dead.contains(a)) {
                sends.push(*addr);
            }
        }
        let mut take_over = false;
        if now.saturating_sub(m.since) >= MIGRATE_SETTLE_MS {
            let best = m
                .heard
                .iter()
                .filter(|(a, (_, at))| now.saturating_sub(*at) <= 1000 && !m.dead.contains(a))
                .map(|(a, (r, _))| (*r, *a))
                .chain([(mine, me)])
                .min()
                .map(|(_, a)| a)
                .unwrap_or(me);
            if best == me {
                take_over = true;
            } else {
                match m.waiting_for {
                    Some((w, _)) if w != best => m.waiting_for = Some((best, now)),
                    Some((w, since)) if now.saturating_sub(since) > timeout => {
                        m.dead.push(w);
                        m.waiting_for = None;
                    }
                    None => m.waiting_for = Some((best, now)),
                    Some(_) => {}
                }
            }
        }
        for to in sends {
            self.push(
                to,
                Message::Migrate {
                    race,
                    slot,
                    in_sync,
                    tick,
                },
            );
        }
        if take_over {
            self.become_host(now);
        }
    }

    /// Packets to a peer from another peer: candidacies and a new host's announcement.
    fn peer_handle_other(&mut self, now: u64, from: SocketAddr, packet: Packet) -> bool {
        let timeout = self.config.timeout_ms;
        let Role::Peer(p) = &mut self.role else { return false };
        if !self.config.migrate
            || !p.welcomed
            || packet.session != self.config.session_id
            || !p.roster.iter().any(|(a, _, _)| *a == from)
        {
            return false;
        }
        // Only while our host is quiet too: a peer that lost the host alone cannot take it over.
        let host_quiet = now.saturating_sub(p.last_host_heard) > timeout / 2;
        match packet.message {
            Message::Migrate {
                race, slot, in_sync, ..
            } => {
                if p.race != Some(race) || !p.started {
                    return false;
                }
                if !host_quiet {
                    return true;
                }
                let m = p.migration.get_or_insert_with(|| Migration {
                    since: now,
                    last_sent: 0,
                    heard: BTreeMap::new(),
                    waiting_for: None,
                    dead: Vec::new(),
                });
                m.heard.insert(from, (Self::rank(in_sync, slot), now));
                true
            }
            Message::NewHost { race, tick } => {
                if p.race != Some(race) || !p.started || !(host_quiet || p.migration.is_some()) {
                    return false;
                }
                let new_slot = p.roster.iter().find(|(a, _, _)| *a == from).and_then(|(_, s, _)| *s);
                p.host = from;
                p.migration = None;
                p.last_host_heard = now;
                p.roster.retain(|(a, _, _)| *a != from);
                // The race goes on from the new host's state: its snapshot replaces ours, and
                // frames and hashes of the old host past `tick` may not be the new host's.
                p.frames.truncate(tick as usize);
                p.host_hashes.retain(|t, _| *t <= tick);
                p.resync_asked = Some(now);
                p.incoming = None;
                p.est_start = None;
                p.last_clock_frame = tick;
                self.stats.migrated_at = Some(tick);
                self.stats.new_host_slot = new_slot;
                true
            }
            _ => false,
        }
    }

    /// This peer takes the host's place: it hosts the race from its own state at the tick its
    /// sim is at, with the other peers of the roster as its peers; each gets a snapshot.
    fn become_host(&mut self, now: u64) {
        let Role::Peer(p) = &mut self.role else { return };
        let (Some(me), Some(setup)) = (p.me, p.setup.clone()) else {
            return;
        };
        let tick = p.next_sim;
        let frames: Vec<WireFrame> = p
            .frames
            .iter()
            .take(tick as usize)
            .map(|f| {
                f.clone().unwrap_or(WireFrame {
                    inputs: Vec::new(),
                    retire: 0,
                })
            })
            .collect();
        let last = frames.last().map(|f| f.inputs.clone()).unwrap_or_default();
        let held_of = |slot: Option<u8>| slot.and_then(|s| last.get(s as usize).copied()).unwrap_or([0; 4]);
        let peers: Vec<RemotePeer> = p
            .roster
            .iter()
            .filter(|(a, _, _)| *a != me)
            .map(|(addr, slot, digest)| RemotePeer {
                addr: *addr,
                slot: *slot,
                last_heard: now,
                frames_below: 0,
                inputs: BTreeMap::new(),
                inputs_below: tick,
                held: held_of(*slot),
                gone: false,
                retired: false,
                started: true,
                snapshot: None,
                last_frames_sent: 0,
                nick: slot.map_or_else(|| "spectator".into(), |s| format!("slot {s}")),
                ready: true,
                late: true,
                // The token itself is unknown here; its digest checks a rejoin.
                token: 0,
                token_digest: *digest,
                away_since: None,
                announce_new_host: true,
            })
            .collect();
        let local_inputs: BTreeMap<u32, WireInput> = p.unacked.range(tick..).map(|(t, i)| (*t, *i)).collect();
        let recent_hashes: VecDeque<(u32, u64)> = p.own_hashes.range(..=tick).map(|(t, h)| (*t, *h)).collect();
        // The old host's car leaves the race at the first new frame.
        let retire_next = p.host_slot.map_or(0, |s| 1u64 << s);
        let host = Host {
            local_slot: p.slot,
            local_held: held_of(p.slot),
            peers,
            frames,
            start_ms: Some(now.saturating_sub((tick as f64 * TICK_MS) as u64)),
            local_inputs,
            sampled_below: p.sampled_below.max(tick),
            snapshots: VecDeque::new(),
            recent_hashes,
            last_start_sent: 0,
            race: p.race.unwrap_or(0),
            race_type: p.race_type,
            eliminated: 0,
            lobby_changed: false,
            last_lobby_sent: now,
            version_refusals: BTreeMap::new(),
            roster_changed: true,
            last_roster_sent: 0,
            took_over_at: Some(tick),
            retire_next,
            join_second: (0, 0),
            setup,
        };
        self.stats.migrated_at = Some(tick);
        self.stats.new_host_slot = p.slot;
        self.role = Role::Host(Box::new(host));
        if let Some(sec) = self.secure.as_mut() {
            sec.become_host();
        }
        self.out.requests.push(Request::StoreSnapshot { tick });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn addr(n: u8) -> SocketAddr {
        SocketAddr::from(([127, 0, 0, n], 7000))
    }

    #[test]
    fn another_protocol_version_gets_a_refusal_it_can_read() {
        let setup = SetupDesc {
            track: "arena".into(),
            laps: 1,
            cars: vec![("coupe".into(), false); 2],
        };
        let mut host = Session::host(SessionConfig::default(), setup, Some(0));
        let mut future_join = Packet {
            session: 0,
            message: Message::Join {
                program: "9.0".into(),
                assets: 0,
                nick: "neo".into(),
                car: "coupe".into(),
                spectate: false,
                rejoin: None,
            },
        }
        .encode()
        .unwrap();
        future_join[2] = PROTOCOL_VERSION + 1;
        let out = host.poll(0, &[(addr(2), future_join.clone())]);
        assert_eq!(out.send.len(), 1);
        let reply = &out.send[0].1;
        assert!(reply[HEADER_LEN..].starts_with(b"REFUSE:protocol version differs"));
        // Rate limited: a second try within a second gets nothing.
        assert!(host.poll(10, &[(addr(2), future_join)]).send.is_empty());
        // A peer whose host speaks another version shows the host's refusal.
        let mut peer = Session::join(SessionConfig::default(), addr(1), "neo", "coupe", false);
        let mut refusal = reply.clone();
        refusal[2] = PROTOCOL_VERSION + 1;
        let out = peer.poll(0, &[(addr(1), refusal)]);
        assert!(matches!(&out.requests[..], [Request::Refused { reason }] if reason.contains("protocol version")));
    }

    fn join_packet(nick: &str, rejoin: Option<(u8, u64)>) -> Vec<u8> {
        Packet {
            session: 0,
            message: Message::Join {
                program: SessionConfig::default().program,
                assets: 0,
                nick: nick.into(),
                car: "coupe".into(),
                spectate: false,
                rejoin,
            },
        }
        .encode()
        .unwrap()
    }

    fn welcome_of(out: &Output, to: SocketAddr) -> Option<(Option<u8>, u64)> {
        out.send
            .iter()
            .filter(|(a, _)| *a == to)
            .find_map(|(_, b)| match Packet::decode(b).ok()?.message {
                Message::Welcome { slot, token } => Some((slot, token)),
                _ => None,
            })
    }

    #[test]
    fn only_the_token_takes_a_slot_back() {
        let setup = SetupDesc {
            track: "arena".into(),
            laps: 1,
            cars: vec![("coupe".into(), false); 3],
        };
        let mut host = Session::host(SessionConfig::default(), setup, Some(0));
        let out = host.poll(0, &[(addr(2), join_packet("ann", None))]);
        let (slot, token) = welcome_of(&out, addr(2)).unwrap();
        assert_eq!(slot, Some(1));
        assert_ne!(token, 0);
        host.start(10);
        host.poll(20, &[]);
        // Someone else asking for slot 1, with a guessed token, is refused.
        let out = host.poll(30, &[(addr(9), join_packet("eve", Some((1, token ^ 1))))]);
        assert!(welcome_of(&out, addr(9)).is_none());
        assert!(out
            .send
            .iter()
            .any(|(a, b)| *a == addr(9) && matches!(Packet::decode(b).unwrap().message, Message::Refuse { .. })));
        // The player, restarted on a new port, gets it back with its token.
        let out = host.poll(40, &[(addr(3), join_packet("ann", Some((1, token))))]);
        assert_eq!(welcome_of(&out, addr(3)), Some((Some(1), token)));
        assert_eq!(host.stats().rejoins, 1);
        assert_eq!(host.joined_players(), 1, "the slot moved, it was not duplicated");
    }

    #[test]
    fn a_flood_of_joins_is_capped_per_second() {
        let setup = SetupDesc {
            track: "arena".into(),
            laps: 1,
            cars: vec![("coupe".into(), false); 2],
        };
        let mut host = Session::host(SessionConfig::default(), setup, Some(0));
        let flood: Vec<(SocketAddr, Vec<u8>)> = (0..200u16)
            .map(|i| {
                (
                    SocketAddr::from(([10, 9, (i >> 8) as u8, i as u8], 5000)),
                    join_packet("bot", None),
                )
            })
            .collect();
        let out = host.poll(0, &flood);
        let welcomed = out
            .send
            .iter()
            .filter(|(_, b)| matches!(Packet::decode(b).unwrap().message, Message::Welcome { .. }))
            .count();
        assert_eq!(welcomed, JOINS_PER_S as usize);
        assert_eq!(host.stats().packets_rejected, 200 - JOINS_PER_S as u64);
    }

    #[test]
    fn a_forged_late_join_gets_no_snapshot() {
        let setup = SetupDesc {
            track: "arena".into(),
            laps: 1,
            cars: vec![("coupe".into(), false); 2],
        };
        let mut host = Session::host(SessionConfig::default(), setup, Some(0));
        host.start(0);
        host.poll(1000, &[]);
        host.store_snapshot(30, &[7u8; 20_000]);
        let join = Packet {
            session: 0,
            message: Message::Join {
                program: SessionConfig::default().program,
                assets: 0,
                nick: "spoof".into(),
                car: "coupe".into(),
                spectate: true,
                rejoin: None,
            },
        }
        .encode()
        .unwrap();
        let mut sent = 0usize;
        for (k, now) in (1001..3000u64).step_by(50).enumerate() {
            let inbound = if k == 0 {
                vec![(addr(9), join.clone())]
            } else {
                Vec::new()
            };
            let out = host.poll(now, &inbound);
            for (to, bytes) in out.send {
                if to == addr(9) {
                    sent += bytes.len();
                    let p = Packet::decode(&bytes).unwrap();
                    assert!(
                        !matches!(p.message, Message::SnapshotChunk { .. } | Message::Frames { .. }),
                        "{:?}",
                        p.message
                    );
                }
            }
        }
        // Only a Welcome and Start retries, far smaller than the 20 kB snapshot.
        assert!(sent < 4000, "{sent} bytes to an address that never answered");
    }
}
