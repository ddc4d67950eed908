//! The lockstep session, sans-I/O. A `Session` is fed the current time and the packets received
//! and returns packets to send, ordered requests the app must carry out (`Request`: start the
//! race, sample the local input for a tick, advance the sim with a confirmed frame, load a
//! snapshot) and notices (`Event`: chat, lobby, a refusal with its `RefuseReason`). The app
//! reports back what only it can compute (its input, state hashes, snapshots).
//!
//! A session is what both roles share (`Shared`: settings, counters, the join code's channels,
//! the output being built) and its role, a type of its own: `HostRole` (`host`: admission, the
//! peers' messages, the tick in phases) or `JoinerRole` (`joiner`: the host's messages, clock,
//! inputs out, hash check). This file holds the dispatch: constructors, `poll` (open, decode,
//! hand to the role), and the public methods that ask the role. Beside them: `config` (the
//! settings and their defaults), `lobby` (players, cars, chat, roster, `HostControl`), `resync`
//! (snapshots out and in), `reconnect` (rejoin tokens), `migration` (the quorum, the election,
//! joiner -> host), `hashes` (what the app reports after a step), `events` and `stats` (the
//! types handed to the app).
//!
//! Topology: a star through the host. Peers send their inputs (every unacknowledged one rides
//! along) to the host; the host assembles the canonical frame of each tick on its own clock,
//! holding a late player's previous input, and sends every peer all frames it lacks. Every
//! peer, the host included, simulates exactly those frames. Every `deep_hash_every` ticks the host's
//! hash rides on its frame packets; a peer whose own hash differs asks for a resync and gets an
//! lz4-compressed snapshot in checksummed chunks, retransmitted until acknowledged.
//! May import: net::{messages, secure, admission}, sim::{input, time, hash, race}, lz4_flex, fastrand (seeded tests only), std::net (addresses only).

use std::collections::{BTreeMap, VecDeque};
use std::net::SocketAddr;

use crate::net::admission::{CookieJar, PrefixBuckets};
use crate::net::messages::{
    offset_tick, tick_offset, CodedFrames, CodedInputs, DecodeError, Message, Packet, SetupDesc, TickHashes, WireFrame,
    WireInput, CHUNK, HEADER_LEN, MAGIC, MAX_CHUNKS, MAX_FRAMES, MAX_HASHES, MAX_INPUTS, MAX_PACKET, MAX_SLOTS,
    MAX_TICK_HASHES, PROTOCOL_VERSION,
};
use crate::net::messages::{
    Car, Chat, ChatRelay, Cookie, Frames, Inputs, Join, Lobby, Migrate, NewHost, Nick, PairKeys, Ping, Pong, Ready,
    Refuse, ResyncRequest, Roster, RosterMember, SnapshotAck, SnapshotChunk, Start, Welcome,
};
use crate::net::secure::{Inbound, Reject, Secure, DATA_OVERHEAD};
use crate::sim::hash::hash_bytes;
use crate::sim::input::{FrameInputs, PlayerInput};
use crate::sim::race::RaceType;
use crate::sim::time::Tick;

mod config;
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

pub use config::{
    AwayPolicy, SessionConfig, DEFAULT_DEEP_HASH_EVERY, DEFAULT_GRACE_MS, DEFAULT_LOBBY_TIMEOUT_MS, DEFAULT_TIMEOUT_MS,
    MAX_DEEP_HASH_EVERY,
};
pub use events::{Event, KickTarget, RefuseReason, Request};
pub use lobby::HostControl;
pub use stats::SessionStats;

pub use crate::net::messages::LobbyEntry;

use config::INITIAL_INPUT_DELAY;
use host::{HostRole, KickedEcho, Member};
use joiner::JoinerRole;
use migration::{Migration, Quorum, QuorumVerdict};
use resync::{Incoming, OutgoingSnapshot};

// The session's clock runs on the sim's tick.
use crate::sim::time::TICK_MS;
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
/// Interval of a joiner's Ready (and of the host's lobby) in the lobby (ms).
const LOBBY_MS: u64 = 500;
/// Interval of roster updates (ms).
const ROSTER_MS: u64 = 1000;
/// How long after a change of members the roster goes out every `ROSTER_MS / 5` (ms).
const ROSTER_BURST_MS: u64 = 2000;
/// Joins from new addresses the host handles per second.
const JOINS_PER_S: u32 = 16;
/// What a host with a join code answers a plain Join (see `HostRole::plain_join`).
const NEEDS_A_CODE: &str = "this race needs a join code (--code)";
/// Most peers (players and spectators) a host keeps at once.
const MAX_PEERS: usize = 64;
/// Addresses the host remembers having removed (their Joins are refused).
const MAX_KICKED: usize = 64;
/// How long a peer cut off from the majority waits to hear them again before it gives up,
/// in units of the timeout.
const CUT_OFF_TIMEOUTS: u64 = 10;
/// How long peers exchange candidacies before the best one takes the host's place (ms).
const MIGRATE_SETTLE_MS: u64 = 500;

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

/// What both roles share: the settings, the counters, the join code's channels, the seeded ids
/// of tests, and the output of the poll in progress. A role's methods take it beside `self`.
struct Shared {
    /// The seeded generator of ids and tokens, in tests (see [`SessionConfig::test_seed`]).
    ids: Option<fastrand::Rng>,
    config: SessionConfig,
    stats: SessionStats,
    out: Output,
    secure: Option<Secure>,
}

/// The role a session plays now (a joiner elected by migration becomes a host).
enum Role {
    Host(Box<HostRole>),
    Joiner(Box<JoinerRole>),
}

/// A lockstep session: the host's or a joining peer's.
pub struct Session {
    shared: Shared,
    role: Role,
}

/// The first 8 bytes of the token's SHA-256: peers learn it from the roster, so a new host can
/// check a returning player's token without ever having seen it.
fn token_digest(token: u64) -> u64 {
    use sha2::Digest;
    let d = sha2::Sha256::digest(token.to_le_bytes());
    u64::from_le_bytes([d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7]])
}

/// A 32-byte secret: from the OS, or from the session's seeded generator in tests.
fn random_key_from(seeded: &mut Option<fastrand::Rng>) -> [u8; 32] {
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

impl Shared {
    fn new(config: SessionConfig, secure: Option<Secure>, ids: Option<fastrand::Rng>, delay: u8) -> Shared {
        Shared {
            ids,
            stats: SessionStats {
                input_delay_ticks: delay,
                ..SessionStats::default()
            },
            secure,
            config,
            out: Output::default(),
        }
    }

    /// A random nonzero id or token: from the OS, or from the session's seeded generator in
    /// tests (see [`SessionConfig::test_seed`]).
    fn random_token(&mut self) -> u64 {
        match &mut self.ids {
            Some(rng) => rng.u64(..) | 1,
            None => {
                let k = crate::net::secure::random_key();
                u64::from_le_bytes([k[0], k[1], k[2], k[3], k[4], k[5], k[6], k[7]]) | 1
            }
        }
    }

    /// The id a packet's header carries: a role's own id with that address, or (0) the
    /// session id.
    fn header(&self, id: u32) -> u32 {
        if id == 0 {
            self.config.session_id
        } else {
            id
        }
    }

    /// The bytes a packet may take: a join code's channel adds its own.
    fn packet_limit(&self) -> usize {
        MAX_PACKET - if self.secure.is_some() { DATA_OVERHEAD } else { 0 }
    }

    /// Sends `message` to `to` with `header` (see [`Shared::header`]; the host's answers to a
    /// Join echo the joiner's incarnation).
    fn push_with_header(&mut self, to: SocketAddr, header: u32, message: Message) {
        let packet = Packet {
            session: header,
            message,
        };
        // What the channel adds must fit too: a sealed datagram over the transport's limit is
        // refused by it.
        let limit = self.packet_limit();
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
                self.send_raw(to, bytes);
            }
            _ => self.stats.oversized += 1,
        }
    }

    /// A datagram as it goes on the wire, counted.
    fn send_raw(&mut self, to: SocketAddr, bytes: Vec<u8>) {
        self.stats.bytes_sent += bytes.len() as u64;
        self.stats.packets_sent += 1;
        self.out.send.push((to, bytes));
    }

    /// Bytes of `message` (encoded as `len` bytes) that serve only correctness: see
    /// [`SessionStats::check_bytes`] and [`SessionStats::resync_bytes`].
    fn count_correctness_bytes(&mut self, message: &Message, len: usize) {
        match message {
            // Varint tick + 8-byte hash each, and the per-tick hashes (varint tick, length, 4
            // bytes each); an empty list costs its length byte, absent tick hashes their tag,
            // as `None` would.
            Message::Frames(Frames {
                hashes, tick_hashes, ..
            }) => {
                let size = |bytes: postcard::Result<Vec<u8>>| bytes.map_or(0, |b| b.len().saturating_sub(1) as u64);
                self.stats.check_bytes +=
                    size(postcard::to_allocvec(hashes)) + size(postcard::to_allocvec(tick_hashes));
            }
            Message::ResyncRequest(ResyncRequest { .. }) | Message::SnapshotAck(SnapshotAck { .. }) => {
                self.stats.check_bytes += len as u64
            }
            Message::SnapshotChunk(SnapshotChunk { .. }) => self.stats.resync_bytes += len as u64,
            _ => {}
        }
    }

    /// Forgets the join code's keys of `addr` (a peer that left or was dropped).
    fn forget_keys(&mut self, addr: &SocketAddr) {
        if let Some(sec) = self.secure.as_mut() {
            sec.forget(addr);
        }
    }

    /// The join code's handshakes of this poll go out; a handshake that failed is a refusal.
    fn drive_channels(&mut self, now: u64) -> bool {
        let Some(sec) = self.secure.as_mut() else { return false };
        let mut handshake = sec.take_outbox();
        handshake.extend(sec.drive(now));
        self.stats.auth = sec.stats().clone();
        let failed = sec.failed();
        for (to, bytes) in handshake {
            self.send_raw(to, bytes);
        }
        failed
    }
}

impl Session {
    /// A host for the race `setup`, itself driving `local_slot` (none: a dedicated watcher).
    /// Human slots are those of `setup.cars` without a bot; joiners take the free ones in order.
    pub fn host(config: SessionConfig, setup: SetupDesc, local_slot: Option<u8>) -> Session {
        let delay = config.input_delay.unwrap_or(INITIAL_INPUT_DELAY);
        let mut ids = config.test_seed.map(fastrand::Rng::with_seed);
        let (cookie_key, secret) = (random_key_from(&mut ids), random_key_from(&mut ids));
        let secure = config
            .join_code
            .as_deref()
            .map(|c| seeded_secure(Secure::host(c, secret), config.test_seed));
        Session {
            role: Role::Host(Box::new(HostRole::new(setup, local_slot, cookie_key))),
            shared: Shared::new(config, secure, ids, delay),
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
        let secure = config
            .join_code
            .as_deref()
            .map(|c| seeded_secure(Secure::joiner(c, host), config.test_seed));
        let ids = config.test_seed.map(fastrand::Rng::with_seed);
        let mut shared = Shared::new(config, secure, ids, INITIAL_INPUT_DELAY);
        let incarnation = shared.random_token() as u32;
        let joiner = JoinerRole::new(host, nick, car, spectate, ticket, incarnation);
        Session {
            role: Role::Joiner(Box::new(joiner)),
            shared,
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> &SessionStats {
        &self.shared.stats
    }

    /// Peer: the slot and token that let this player take its slot back after a restart
    /// (once welcomed with a slot).
    pub fn ticket(&self) -> Option<(u8, u64)> {
        match &self.role {
            Role::Joiner(p) if p.welcomed && p.token != 0 => p.slot.map(|s| (s, p.token)),
            _ => None,
        }
    }

    /// Peer: once its host welcomed it, the slot it was given (None inside: a spectator).
    pub fn welcomed(&self) -> Option<Option<u8>> {
        match &self.role {
            Role::Joiner(p) if p.welcomed => Some(p.slot),
            _ => None,
        }
    }

    /// Host: whether the slot's player is away (dropped, within its grace period).
    pub fn is_away(&self, slot: u8) -> bool {
        match &self.role {
            Role::Host(h) => h.is_away(slot),
            Role::Joiner(_) => false,
        }
    }

    /// Peer: the address of the host we follow.
    pub fn host_addr(&self) -> Option<SocketAddr> {
        match &self.role {
            Role::Joiner(p) => Some(p.host),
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
            Role::Host(h) => h.present().count(),
            Role::Joiner(_) => 0,
        }
    }

    /// Host: number of joined, present peers that drive a car.
    pub fn joined_players(&self) -> usize {
        match &self.role {
            Role::Host(h) => h.present().filter(|p| p.slot.is_some()).count(),
            Role::Joiner(_) => 0,
        }
    }

    /// Host: whether every joined, present peer holds all frames below `tick`.
    pub fn all_peers_have(&self, tick: Tick) -> bool {
        match &self.role {
            Role::Host(h) => h.present().all(|p| p.frames_below >= tick.0),
            Role::Joiner(_) => true,
        }
    }

    /// The local player's input for a tick asked for by [`Request::SampleInput`].
    pub fn set_local_input(&mut self, tick: Tick, input: PlayerInput) {
        let (tick, wire) = (tick.0, input.encode());
        match &mut self.role {
            Role::Host(h) => {
                h.local_inputs.insert(tick, wire);
            }
            Role::Joiner(p) => {
                if p.slot.is_some() && tick >= p.next_sim {
                    p.unacked.insert(tick, wire);
                }
            }
        }
    }

    /// Host: a snapshot of `tick`, asked for by [`Request::AdvanceTick`].
    pub fn store_snapshot(&mut self, tick: Tick, bytes: &[u8]) {
        if let Role::Host(h) = &mut self.role {
            h.store_snapshot(tick.0, bytes);
        }
    }

    /// Feeds the time and the datagrams received since the last poll; returns what to send and
    /// what to do.
    pub fn poll(&mut self, now: u64, inbound: &[(SocketAddr, Vec<u8>)]) -> Output {
        for (from, bytes) in inbound {
            self.receive(now, *from, bytes);
        }
        let sh = &mut self.shared;
        let take_over = match &mut self.role {
            Role::Host(h) => {
                h.tick(sh, now);
                false
            }
            Role::Joiner(p) => p.tick(sh, now),
        };
        if take_over {
            self.become_host(now);
        }
        if self.shared.drive_channels(now) {
            if let Role::Joiner(p) = &mut self.role {
                p.refuse(&mut self.shared, RefuseReason::WrongCode);
            }
        }
        std::mem::take(&mut self.shared.out)
    }

    /// One datagram: opened (with a join code), decoded and handed to the role, counted.
    fn receive(&mut self, now: u64, from: SocketAddr, bytes: &[u8]) {
        let sh = &mut self.shared;
        sh.stats.bytes_received += bytes.len() as u64;
        let opened;
        let bytes = match sh.secure.as_mut() {
            Some(sec) => match sec.open(now, from, bytes) {
                Inbound::Data(payload) => {
                    opened = payload;
                    &opened
                }
                Inbound::Handshake => return,
                Inbound::Dropped(reason) => {
                    sh.stats.packets_rejected += 1;
                    if let (Reject::Unauthenticated, Role::Host(h)) = (reason, &mut self.role) {
                        h.plain_join(sh, now, from, bytes);
                    }
                    return;
                }
            },
            None => bytes,
        };
        match Packet::decode(bytes) {
            Ok(packet) => {
                let accepted = match &mut self.role {
                    Role::Host(h) => h.handle(sh, now, from, packet),
                    Role::Joiner(p) => p.handle(sh, now, from, packet),
                };
                if accepted {
                    sh.stats.packets_received += 1;
                } else {
                    sh.stats.packets_rejected += 1;
                }
            }
            Err(DecodeError::Version(theirs)) => {
                sh.stats.packets_rejected += 1;
                match &mut self.role {
                    Role::Host(h) => h.other_version(sh, now, from, theirs, bytes),
                    Role::Joiner(p) => p.other_version(sh, from, bytes),
                }
            }
            Err(_) => sh.stats.packets_rejected += 1,
        }
    }

    /// This peer takes the host's place (see [`JoinerRole::host_from_here`]).
    fn become_host(&mut self, now: u64) {
        let Role::Joiner(p) = &self.role else { return };
        let Some(host) = p.host_from_here(&mut self.shared, now) else {
            return;
        };
        self.role = Role::Host(Box::new(host));
        if let Some(sec) = self.shared.secure.as_mut() {
            sec.become_host();
        }
    }
}

/// The id the header of a packet of another protocol version echoes (bytes 3..7).
fn echoed_header(bytes: &[u8]) -> u32 {
    bytes
        .get(3..HEADER_LEN)
        .map_or(0, |b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
}
