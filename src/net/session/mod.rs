//! The lockstep session, sans-I/O. A `Session` is fed the current time and the packets received
//! and returns packets to send, ordered requests the app must carry out (`Request`: start the
//! race, sample the local input for a tick, advance the sim with a confirmed frame, load a
//! snapshot) and notices (`Event`: chat, lobby, a refusal with its `RefuseReason`). The app
//! reports back what only it can compute (its input, state hashes, snapshots).
//!
//! One type, its `impl` spread over files by concern: this file holds the state, the
//! constructors and `poll` (decode, dispatch by role); `host` (admission, the peers' messages,
//! frame assembly), `lobby`, `joiner` (the host's messages, clock, inputs out, hash check),
//! `resync` (snapshots out), `reconnect` (rejoin tokens), `migration` (election, joiner ->
//! host), `events` and `stats` the types handed to the app.
//!
//! Topology: a star through the host. Peers send their inputs (every unacknowledged one rides
//! along) to the host; the host assembles the canonical frame of each tick on its own clock,
//! holding a late player's previous input, and sends every peer all frames it lacks. Every
//! peer, the host included, simulates exactly those frames. Every `hash_every` ticks the host's
//! hash rides on its frame packets; a peer whose own hash differs asks for a resync and gets an
//! lz4-compressed snapshot in checksummed chunks, retransmitted until acknowledged.
//! May import: net::{messages, secure, admission}, sim::{input, time, hash, race}, lz4_flex, fastrand (seeded tests only), std::net (addresses only).

use std::collections::{BTreeMap, VecDeque};
use std::net::SocketAddr;

use crate::net::admission::{CookieJar, RateTable};
use crate::net::messages::{
    offset_tick, tick_offset, CodedFrames, CodedInputs, DecodeError, LobbyEntry, Message, Packet, SetupDesc,
    TickHashes, WireFrame, WireInput, CHUNK, HEADER_LEN, MAGIC, MAX_CHUNKS, MAX_FRAMES, MAX_HASHES, MAX_INPUTS,
    MAX_PACKET, MAX_SLOTS, MAX_TICK_HASHES, PROTOCOL_VERSION,
};
use crate::net::secure::{AuthStats, Inbound, Secure, DATA_OVERHEAD};
use crate::sim::hash::hash_bytes;
use crate::sim::input::{FrameInputs, PlayerInput};
use crate::sim::race::RaceType;
use crate::sim::time::Tick;

mod events;
mod hashes;
mod host;
mod joiner;
mod lobby;
mod migration;
mod reconnect;
mod resync;
mod stats;
#[cfg(test)]
mod tests;

pub use events::{Event, KickTarget, RefuseReason, Request};
pub use lobby::HostControl;
pub use stats::SessionStats;

/// Milliseconds per tick: the session's clock runs on the sim's tick.
pub use crate::sim::time::TICK_MS;
/// Largest decompressed snapshot accepted (bytes).
pub const MAX_SNAPSHOT: usize = 64 * 1024 * 1024;
/// How far ahead of the confirmed frames inputs and frames are accepted (ticks).
const WINDOW: u32 = 1024;
/// Snapshots the host keeps for resyncs.
const KEPT_SNAPSHOTS: usize = 6;
/// Own hashes a peer keeps for comparison.
const KEPT_HASHES: usize = 64;
/// Per-tick hashes kept on each side of a peer's comparison (about 8 s at 60 Hz): more than a
/// peer runs behind or ahead of the host while it still races.
const KEPT_TICK_HASHES: usize = 512;
/// Interval of resends (ms): frames when idle, Join, Start, snapshot chunks.
const RESEND_MS: u64 = 100;
/// Mismatching hash ticks a peer remembers in its stats.
pub const MAX_DESYNC_TICKS: usize = 32;
/// A host hash goes again with each resend interval's rewind until the peer acknowledges frames
/// this many ticks past the hash tick (ticks).
const HASH_WINDOW: u32 = 10;
/// Packets in a row that carry a new deep hash to a peer (then only the rewinds resend it).
const DEEP_HASH_SENDS: u8 = 2;
/// Interval of round-trip probes (ms).
const PING_MS: u64 = 250;
/// Interval of roster updates (ms).
const ROSTER_MS: u64 = 1000;
/// How long after a change of members the roster goes out every `ROSTER_MS / 5` (ms).
const ROSTER_BURST_MS: u64 = 2000;
/// Joins from new addresses the host handles per second.
const JOINS_PER_S: u32 = 16;
/// Most peers (players and spectators) a host keeps at once.
const MAX_PEERS: usize = 64;
/// Addresses the host remembers having removed (their Joins are refused).
const MAX_KICKED: usize = 64;
/// How long a peer cut off from the majority waits to hear them again before it gives up,
/// in units of the timeout.
const CUT_OFF_TIMEOUTS: u64 = 10;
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
    /// In the lobby: a joiner silent this long is dropped (its slot free again), and a joiner
    /// that hears nothing from its host this long gives up (ms). Longer than `timeout_ms`, so
    /// that a Wi-Fi hiccup of a few seconds loses nobody; a joiner that stops hearing the host
    /// for `timeout_ms` sends its Join again beside its keep-alives, and is admitted again if
    /// the host has let it go.
    pub lobby_timeout_ms: u64,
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
    /// Test aid: draw this session's ids and tokens from a generator seeded with this instead of
    /// the OS, so a harness run (and its datagram sizes) repeats exactly. `None` in the apps:
    /// tokens must not be predictable.
    #[doc(hidden)]
    pub test_seed: Option<u64>,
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
            lobby_timeout_ms: 10_000,
            test_seed: None,
            session_id: 1,
            known_cars: Vec::new(),
            join_code: None,
            away: AwayPolicy::Park,
            grace_ms: 60_000,
            migrate: true,
        }
    }
}

/// What a session hands back from one poll.
#[derive(Debug, Default)]
pub struct Output {
    /// Datagrams to send.
    pub send: Vec<(SocketAddr, Vec<u8>)>,
    /// Requests for the app, to carry out in order.
    pub requests: Vec<Request>,
    /// Notices for the app (chat, lobby, refusals).
    pub events: Vec<Event>,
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
    /// First tick of the frames it holds as received: batches past it code against the last.
    holds_frames_from: u32,
    /// The newest deep hash it was sent and in how many packets.
    newest_hash_sends: (u32, u8),
    /// Per-tick hashes before this tick went out to it already.
    tick_hashes_sent_below: u32,
    /// When the tick hashes past its first missing frame last went out again.
    tick_hashes_rewound: u64,
    nick: String,
    ready: bool,
    late: bool,
    /// Proves the slot is this player's when it comes back from elsewhere (0: unknown here,
    /// after a migration).
    token: u64,
    /// [`token_digest`] of the token: what a rejoin is checked against.
    token_digest: u64,
    /// The `incarnation` of its Join: another one from this address is a restarted process.
    incarnation: u32,
    /// Silent since (ms), while the grace period runs.
    away_since: Option<u64>,
    /// Its own id with this host (random, from the Welcome), in the header of every packet
    /// between the two (0 after a migration: the session id then).
    conn: u32,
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
    /// The host's recent per-tick hashes (tick, folded to 32 bits), oldest first.
    tick_hashes: VecDeque<(u32, u32)>,
    last_start_sent: u64,
    race: u16,
    race_type: RaceType,
    eliminated: u64,
    /// The race now running restarts the one before it (see `HostControl::restart`).
    restart: bool,
    /// The host player's nick in the lobby and in chat ("host" until set).
    nick: String,
    lobby_changed: bool,
    last_lobby_sent: u64,
    /// Refusals of other protocol versions (unauthenticated senders): per IP prefix and in total.
    refusals: RateTable,
    /// Cookies for Joins without a join code (see `net::admission`), and how many go out.
    cookies: CookieJar,
    cookie_limit: RateTable,
    /// Addresses (IP prefixes) removed by the host: their Joins are refused.
    kicked: Vec<std::net::IpAddr>,
    /// Who may not join at all (from the host's command line), checked at every Join.
    deny: Vec<KickTarget>,
    roster_changed: bool,
    last_roster_sent: u64,
    /// Roster rounds since the member set last changed (pairwise keys go out on the first few).
    pair_rounds: u32,
    /// Until then the roster goes out five times as often (after a change).
    roster_burst_until: u64,
    /// After a migration: the tick the race continued from.
    took_over_at: Option<u32>,
    /// Since when this host hears too few of its peers to race on (see `host_quorum`).
    cut_off_since: Option<u64>,
    /// It stayed cut off too long and stopped (said once, as `Event::HostLost`).
    gave_up: bool,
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
    /// The host went silent and no election can replace it (said once, as `Event::HostLost`).
    host_lost: bool,
    slot: Option<u8>,
    started: bool,
    frames: Vec<Option<WireFrame>>,
    next_sim: u32,
    est_start: Option<f64>,
    sampled_below: u32,
    unacked: BTreeMap<u32, WireInput>,
    own_hashes: BTreeMap<u32, u64>,
    host_hashes: BTreeMap<u32, u64>,
    /// Per-tick hashes, ours and the host's not yet compared (folded to 32 bits).
    own_tick_hashes: BTreeMap<u32, u32>,
    host_tick_hashes: BTreeMap<u32, u32>,
    /// A per-tick mismatch found at this tick and not yet repaired: it was counted, and the
    /// repair waits for the interval's deep hash (the host keeps snapshots of those ticks, and
    /// forensics compares states there).
    tick_desync: Option<u32>,
    /// The hash tick of the last resync request sent.
    repair_tick: Option<u32>,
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
    /// Random per process, sent in every Join (see [`Message::Join`]).
    incarnation: u32,
    /// The host's cookie for our address, echoed in the Join.
    cookie: [u8; crate::net::messages::COOKIE],
    /// Our id with the host, from the Welcome (0: use the session id).
    conn: u32,
    /// When we started joining (the first poll).
    joining_since: Option<u64>,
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
    /// The race as started restarts the one before it (a peer becoming host passes it on).
    restart: bool,
    /// The nick we asked for with `set_nick`, until the host's lobby shows it.
    nick_wanted: Option<String>,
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
    /// Since when this peer hears too few of the session to elect anyone (see
    /// [`Session::peer_migration`]).
    cut_off_since: Option<u64>,
}

enum Role {
    Host(Box<Host>),
    Peer(Box<Peer>),
}

/// A lockstep session: the host's or a joining peer's.
pub struct Session {
    /// The seeded generator of ids and tokens, in tests (see [`SessionConfig::test_seed`]).
    ids: Option<fastrand::Rng>,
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

/// A random nonzero id or token: from the OS, or from the session's seeded generator in tests
/// (see [`SessionConfig::test_seed`]).
fn random_token(seeded: &mut Option<fastrand::Rng>) -> u64 {
    match seeded {
        Some(rng) => rng.u64(..) | 1,
        None => {
            let k = crate::net::secure::random_key();
            u64::from_le_bytes([k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7]]) | 1
        }
    }
}

/// A 32-byte secret: from the OS, or from the session's seeded generator in tests.
pub(super) fn random_key_from(seeded: &mut Option<fastrand::Rng>) -> [u8; 32] {
    match seeded {
        Some(rng) => std::array::from_fn(|_| rng.u8(..)),
        None => crate::net::secure::random_key(),
    }
}

/// A join code's channels, with the session's test seed if it has one (see
/// [`SessionConfig::test_seed`]).
fn seeded_secure(secure: Secure, test_seed: Option<u64>) -> Secure {
    match test_seed {
        Some(seed) => secure.seeded(seed ^ 0x5ec0_4e5e_ed00_0001),
        None => secure,
    }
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
        let mut ids = config.test_seed.map(fastrand::Rng::with_seed);
        let (cookie_key, secret) = (random_key_from(&mut ids), random_key_from(&mut ids));
        Session {
            ids,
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
                tick_hashes: VecDeque::new(),
                last_start_sent: 0,
                race: 0,
                race_type: RaceType::Single,
                eliminated: 0,
                restart: false,
                nick: "host".into(),
                lobby_changed: true,
                last_lobby_sent: 0,
                refusals: Self::refusal_table(),
                cookies: CookieJar::new(cookie_key, b"lockrace join cookie"),
                cookie_limit: Self::cookie_table(),
                kicked: Vec::new(),
                deny: Vec::new(),
                roster_changed: true,
                last_roster_sent: 0,
                pair_rounds: 0,
                roster_burst_until: 0,
                took_over_at: None,
                cut_off_since: None,
                gave_up: false,
                retire_next: 0,
                join_second: (0, 0),
            })),
            secure: config
                .join_code
                .as_deref()
                .map(|c| seeded_secure(Secure::host(c, secret), config.test_seed)),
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
        let mut ids = config.test_seed.map(fastrand::Rng::with_seed);
        let incarnation = random_token(&mut ids) as u32;
        Session {
            ids,
            secure: config
                .join_code
                .as_deref()
                .map(|c| seeded_secure(Secure::joiner(c, host), config.test_seed)),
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
                host_lost: false,
                slot: None,
                started: false,
                frames: Vec::new(),
                next_sim: 0,
                est_start: None,
                sampled_below: 0,
                unacked: BTreeMap::new(),
                own_hashes: BTreeMap::new(),
                host_hashes: BTreeMap::new(),
                own_tick_hashes: BTreeMap::new(),
                host_tick_hashes: BTreeMap::new(),
                tick_desync: None,
                repair_tick: None,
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
                incarnation,
                cookie: [0; crate::net::messages::COOKIE],
                conn: 0,
                joining_since: None,
                token: 0,
                roster: Vec::new(),
                me: None,
                host_slot: None,
                last_host_heard: 0,
                migration: None,
                setup: None,
                lobby_car: None,
                race_type: RaceType::Single,
                restart: false,
                nick_wanted: None,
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
    pub fn all_peers_have(&self, tick: Tick) -> bool {
        let tick = tick.0;
        match &self.role {
            Role::Host(h) => h.peers.iter().all(|p| p.gone || p.frames_below >= tick),
            Role::Peer(_) => true,
        }
    }

    /// The local player's input for a tick asked for by [`Request::SampleInput`].
    pub fn set_local_input(&mut self, tick: Tick, input: PlayerInput) {
        let (tick, wire) = (tick.0, input.encode());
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

    /// Host: a snapshot of `tick`, asked for by [`Request::AdvanceTick`].
    pub fn store_snapshot(&mut self, tick: Tick, bytes: &[u8]) {
        if let Role::Host(h) = &mut self.role {
            h.snapshots.push_back((tick.0, lz4_flex::compress_prepend_size(bytes)));
            while h.snapshots.len() > KEPT_SNAPSHOTS {
                h.snapshots.pop_front();
            }
        }
    }

    /// The id a packet to `to` carries in its header: a welcomed peer's own `conn` id between
    /// it and the host, the joiner's incarnation in a Join, the session id between peers.
    fn header_for(&self, to: SocketAddr) -> u32 {
        let id = match &self.role {
            Role::Host(h) => h.peers.iter().find(|p| p.addr == to && !p.gone).map_or(0, |p| p.conn),
            Role::Peer(p) if to == p.host && !p.welcomed => p.incarnation,
            Role::Peer(p) if to == p.host => p.conn,
            Role::Peer(_) => 0,
        };
        if id == 0 {
            self.config.session_id
        } else {
            id
        }
    }

    /// The id packets from `from` must carry (see [`Session::header_for`]).
    pub(super) fn expected_header(&self, from: SocketAddr) -> u32 {
        self.header_for(from)
    }

    pub(super) fn push(&mut self, to: SocketAddr, message: Message) {
        let header = self.header_for(to);
        self.push_with_header(to, header, message);
    }

    /// Sends `message` with `header` in place of the usual id: the host's answers to a Join echo
    /// the joiner's incarnation.
    pub(super) fn push_with_header(&mut self, to: SocketAddr, header: u32, message: Message) {
        let packet = Packet {
            session: header,
            message,
        };
        // What the channel adds must fit too: a sealed datagram over the transport's limit is
        // refused by it.
        let limit = MAX_PACKET - if self.secure.is_some() { DATA_OVERHEAD } else { 0 };
        match packet.encode() {
            Some(bytes) if bytes.len() <= limit => {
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
            _ => self.stats.oversized += 1,
        }
    }

    /// Bytes of `message` (encoded as `len` bytes) that serve only correctness: see
    /// [`SessionStats::check_bytes`] and [`SessionStats::resync_bytes`].
    pub(super) fn count_correctness_bytes(&mut self, message: &Message, len: usize) {
        match message {
            // Varint tick + 8-byte hash each, and the per-tick hashes (varint tick, length, 4
            // bytes each); an empty list costs its length byte, absent tick hashes their tag,
            // as `None` would.
            Message::Frames {
                hashes, tick_hashes, ..
            } => {
                let size = |bytes: postcard::Result<Vec<u8>>| bytes.map_or(0, |b| b.len().saturating_sub(1) as u64);
                self.stats.check_bytes +=
                    size(postcard::to_allocvec(hashes)) + size(postcard::to_allocvec(tick_hashes));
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
                        self.out.events.push(Event::Refused(RefuseReason::WrongCode));
                    }
                }
            }
        }
        std::mem::take(&mut self.out)
    }

    /// A packet of another protocol version. The host answers an unknown sender with a refusal
    /// in a frozen form every version can read: the header (echoing the id the datagram's
    /// header carried), then `REFUSE:` and a text, cut to fit: the answer is never larger than
    /// the datagram (a spoofed one cannot be amplified), and goes out at most once a second per
    /// IP prefix and 20 times a second in all. A peer shows such a refusal from its host when it
    /// echoes its own Join.
    pub(super) fn other_version(&mut self, now: u64, from: SocketAddr, theirs: u8, bytes: &[u8]) {
        let echoed = bytes
            .get(3..HEADER_LEN)
            .map_or(0, |b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]));
        match &mut self.role {
            Role::Host(h) => {
                if h.peers.iter().any(|p| p.addr == from) {
                    return;
                }
                let text = format!(
                    "REFUSE:protocol {PROTOCOL_VERSION}, yours {theirs} (host runs lockrace {})",
                    self.config.program
                );
                let room = bytes.len().saturating_sub(HEADER_LEN);
                // Too short to say anything useful: no answer at all.
                if room < "REFUSE:protocol 255".len() || !h.refusals.allow(now, from.ip()) {
                    return;
                }
                let mut out = Vec::with_capacity(HEADER_LEN + room);
                out.extend_from_slice(&MAGIC);
                out.push(PROTOCOL_VERSION);
                out.extend_from_slice(&echoed.to_le_bytes());
                out.extend_from_slice(&text.as_bytes()[..text.len().min(room)]);
                self.stats.bytes_sent += out.len() as u64;
                self.stats.packets_sent += 1;
                self.out.send.push((from, out));
            }
            Role::Peer(p) => {
                let body = bytes.get(HEADER_LEN..).unwrap_or_default();
                if from == p.host && !p.refused && !p.welcomed && echoed == p.incarnation {
                    if let Some(reason) = body.strip_prefix(b"REFUSE:") {
                        p.refused = true;
                        let reason = String::from_utf8_lossy(&reason[..reason.len().min(300)]).into_owned();
                        self.out.events.push(Event::Refused(RefuseReason::Host(reason)));
                    }
                }
            }
        }
    }

    /// Host: the version refusals' limits.
    pub(super) fn refusal_table() -> RateTable {
        RateTable::new(1.0, 1000.0, 20, 1024)
    }

    /// Host: the cookie answers' limits (a joiner needs one or two).
    pub(super) fn cookie_table() -> RateTable {
        RateTable::new(4.0, 250.0, 64, 1024)
    }

    /// Handles one decoded packet; false when it was not acceptable here.
    pub(super) fn handle(&mut self, now: u64, from: SocketAddr, packet: Packet) -> bool {
        if let Message::Ping { stamp } = packet.message {
            // Answered only for a member of this session: a ping from anyone else (a spoofed
            // source, a stranger) is dropped, so the host reflects nothing at addresses that
            // never joined (issue 15). A member's ping proves it is there like any other
            // packet: in the lobby its Ready comes only every 500 ms, and a few lost in a row
            // must not make it "silent". Only hosts are pinged.
            if !self.is_host() || packet.session != self.expected_header(from) {
                return false;
            }
            let Role::Host(h) = &mut self.role else { return false };
            let Some(p) = h.peers.iter_mut().find(|p| p.addr == from && !p.gone) else {
                return false;
            };
            p.last_heard = now;
            self.push(from, Message::Pong { stamp });
            return true;
        }
        if self.is_host() {
            self.host_handle(now, from, packet)
        } else {
            self.peer_handle(now, from, packet)
        }
    }
}
