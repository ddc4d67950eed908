//! The lockstep protocol's packets and their codec: a 7-byte header (magic "LR", protocol
//! version, session id) and a postcard-encoded message; the inputs of the lockstep messages are
//! bit-packed (`frame_code`) and their ticks are offsets from the packet's first tick. Decoding
//! checks the length first, never panics, and validates every field against its cap, so a
//! decoded packet is always in range.
//! May import: serde, postcard, thiserror, net::frame_code, sim::{capped, input, race, race_control, setup, time}, transport (datagram size).

use serde::{Deserialize, Serialize};
use thiserror::Error;

pub use crate::net::frame_code::{CodedFrames, CodedInputs, WireFrame, WireInput, MAX_FRAMES, MAX_INPUTS, MAX_SLOTS};
use crate::sim::capped::at_most;
use crate::sim::race::RaceType;
pub use crate::sim::race_control::StartRules;
/// The race a Start or a Lobby describes (the sim's own description of a race).
pub use crate::sim::setup::SetupDesc;

/// Protocol version; peers with another refuse each other.
pub const PROTOCOL_VERSION: u8 = 12;
/// Packet magic.
pub const MAGIC: [u8; 2] = *b"LR";
/// Header length (magic, version, session id).
pub const HEADER_LEN: usize = 7;
/// Largest packet (the transport's datagram limit).
pub const MAX_PACKET: usize = crate::transport::MAX_DATAGRAM;
/// The last tick a packet may name: two hours of race. A tick from the wire sizes the frame
/// buffers a peer keeps, so it is bounded before any of them is touched (and `tick + 1` never
/// overflows).
pub const MAX_TICK: u32 = 2 * 60 * 60 * crate::sim::time::TICK_HZ;
/// Most state hashes in one `Frames` packet.
pub const MAX_HASHES: usize = 8;
/// Most per-tick hashes in one `Frames` packet.
pub const MAX_TICK_HASHES: usize = 16;
/// Snapshot chunk payload size.
pub const CHUNK: usize = 1000;
/// Most chunks of one snapshot (so at most ~4 MB compressed).
pub const MAX_CHUNKS: u16 = 4096;
/// Longest name (nick, car, track) in bytes.
pub const MAX_NAME: usize = 32;
/// Longest chat line in bytes.
pub const MAX_CHAT: usize = 200;
/// Most peers in a `Roster` (players first; spectators past this cannot become host).
pub const MAX_ROSTER: usize = 32;
/// Most entries of a `Lobby` message.
pub const MAX_LOBBY: usize = 64;
/// Most races of a tournament.
pub const MAX_RACES: u8 = 20;
/// Bytes of an address cookie (see [`Message::Cookie`]).
pub const COOKIE: usize = 16;
/// Most pairwise keys in one [`Message::PairKeys`] (so it fits a datagram with IPv6 addresses).
pub const MAX_PAIR_KEYS: usize = 16;

/// The host's per-tick hashes of consecutive ticks (32 bits of `Sim::tick_hash` each).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct TickHashes {
    /// Tick of the first, less the packet's `first_tick`.
    pub first: i32,
    /// One per tick from `first` on.
    #[serde(deserialize_with = "at_most::<_, _, MAX_TICK_HASHES>")]
    pub hashes: Vec<[u8; 4]>,
}

/// Every message of the protocol.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Message {
    /// Joiner -> host: the first packet.
    Join(Join),
    /// Host -> an unproven joiner: echo this in the Join. Stateless on the host and smaller
    /// than any Join, so a Join from a spoofed address makes the host send less than it got.
    Cookie(Cookie),
    /// Host -> joiner: accepted, with its slot (none: spectator).
    Welcome(Welcome),
    /// Host -> joiner: refused, and why.
    Refuse(Refuse),
    /// Host -> all: race number `race` starts at tick 0 with this setup.
    Start(Start),
    /// Peer -> host: its inputs from `first_tick` on, and the frames it has.
    Inputs(Inputs),
    /// Host -> peer: confirmed frames from `first_tick` on, and the latest state hash.
    Frames(Frames),
    /// Peer -> host: my state differs at this tick: send a snapshot.
    ResyncRequest(ResyncRequest),
    /// Host -> peer: one chunk of an lz4-compressed snapshot.
    SnapshotChunk(SnapshotChunk),
    /// Peer -> host: snapshot received and loaded.
    SnapshotAck(SnapshotAck),
    /// Round-trip probe.
    Ping(Ping),
    /// Answer to a probe.
    Pong(Pong),
    /// Leaving.
    Leave,
    /// Peer -> host: a chat line.
    Chat(Chat),
    /// Host -> all: a chat line and who said it.
    ChatRelay(ChatRelay),
    /// Peer -> host: ready (or not) to start.
    Ready(Ready),
    /// Host -> each peer: every peer of the session as the host sees it (address and slot),
    /// which one the receiver is, and the host's own slot; peers need it to elect a new host.
    Roster(Roster),
    /// Peer -> peers, when the host is silent: my candidacy for the host's place.
    Migrate(Migrate),
    /// The elected peer -> peers: I host from my state at `tick` (a snapshot follows).
    NewHost(NewHost),
    /// Host -> all: the lobby as it stands.
    Lobby(Lobby),
    /// Peer -> host, in the lobby: the car I want (repeated with `Ready` while the host's
    /// lobby shows another).
    Car(Car),
    /// Host -> one member, inside its sealed channel (join code only): the keys of its
    /// channels to other members, one per pair, issued by the host; so the traffic between
    /// two members (an election, the new host's) is sealed with a key only they share.
    PairKeys(PairKeys),
    /// Host -> a peer: you were removed by the host and may not come back to this session.
    Kicked,
    /// Peer -> host, in the lobby: call me this from now on (repeated with `Ready` until the
    /// host's lobby shows it; a nick another member has is not taken).
    Nick(Nick),
}

/// Joiner -> host: the first packet.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Join {
    /// Program version.
    pub program: String,
    /// Asset fingerprint.
    pub assets: u64,
    /// Nick.
    pub nick: String,
    /// Car wanted.
    pub car: String,
    /// Watch only.
    pub spectate: bool,
    /// Coming back to a race in progress: the slot held before and its token (from
    /// `Welcome`).
    pub rejoin: Option<(u8, u64)>,
    /// Random per joining process: a Join from a known address with another one comes from
    /// a restarted process there, not a repeat of the first Join. The Join's header carries
    /// it too (in place of a session id) and the host's answers echo it there, so a
    /// joiner believes only answers to its own Join.
    pub incarnation: u32,
    /// The host's [`Message::Cookie`] for this address (zeros at first): a Join is listed
    /// only once it echoes one, which proves its sender receives at its address.
    pub cookie: [u8; COOKIE],
}

/// Host -> an unproven joiner: echo this in the Join. Stateless on the host and smaller
/// than any Join, so a Join from a spoofed address makes the host send less than it got.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Cookie {
    /// Keyed digest of the address and a time bucket.
    pub cookie: [u8; COOKIE],
}

/// Host -> joiner: accepted, with its slot (none: spectator).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Welcome {
    /// Player slot.
    pub slot: Option<u8>,
    /// Secret that lets this player take its slot back after a drop (0: spectator).
    pub token: u64,
    /// The session id: what packets between peers carry.
    pub session: u32,
    /// This peer's own id with the host: what packets between the two carry from now on,
    /// so no other member can pass for it (or for the host towards it) without a code.
    pub conn: u32,
}

/// Host -> joiner: refused, and why.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Refuse {
    /// What differs or is wrong.
    pub reason: String,
}

/// Host -> all: race number `race` starts at tick 0 with this setup.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Start {
    /// Race number in the event (0 first).
    pub race: u16,
    /// Single race, tournament or knock-out.
    pub race_type: RaceType,
    /// The race.
    pub setup: SetupDesc,
    /// Hash interval (ticks).
    pub deep_hash_every: u16,
    /// The host restarted the race before this one (race number `race - 1`): the same race
    /// of the event run again from tick 0, so its result replaces that one's.
    pub restart: bool,
}

/// Peer -> host: its inputs from `first_tick` on, and the frames it has.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Inputs {
    /// Race number they belong to.
    pub race: u16,
    /// Tick of the first input.
    pub first_tick: u32,
    /// Inputs for consecutive ticks (at most [`MAX_INPUTS`]).
    pub inputs: CodedInputs,
    /// The peer holds every frame below `first_tick + frames_below` (an offset: usually a
    /// few ticks below, so one byte).
    pub frames_below: i32,
}

/// Host -> peer: confirmed frames from `first_tick` on, and the latest state hash.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Frames {
    /// Race number they belong to.
    pub race: u16,
    /// Tick of the first frame.
    pub first_tick: u32,
    /// Consecutive frames (at most [`MAX_FRAMES`] of at most [`MAX_SLOTS`] inputs),
    /// coded against the frame before `first_tick` or neutral inputs.
    pub frames: CodedFrames,
    /// The host's state hashes (tick less `first_tick`, hash) this peer may still lack,
    /// oldest first, at most [`MAX_HASHES`]: each rides until the peer acknowledges frames
    /// 10 ticks past it.
    #[serde(deserialize_with = "at_most::<_, _, MAX_HASHES>")]
    pub hashes: Vec<(i32, u64)>,
    /// The host's per-tick hashes not yet sent to this peer (the newest
    /// [`MAX_TICK_HASHES`] at most): compared every tick, so a desync is found at the tick
    /// it happens. Sent once each; a lost one is never compared, the next one is.
    pub tick_hashes: Option<TickHashes>,
    /// Host inputs received from this peer up to `first_tick + inputs_below` (exclusive).
    pub inputs_below: u32,
    /// Input delay the host asks for (ticks); 0: each peer adapts its own to its round trip.
    pub input_delay: u8,
}

/// Peer -> host: my state differs at this tick: send a snapshot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResyncRequest {
    /// The mismatching tick.
    pub tick: u32,
}

/// Host -> peer: one chunk of an lz4-compressed snapshot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SnapshotChunk {
    /// Tick of the snapshot.
    pub tick: u32,
    /// Chunk index.
    pub index: u16,
    /// Number of chunks.
    pub count: u16,
    /// xxh3 of the whole compressed snapshot.
    pub checksum: u64,
    /// Chunk bytes.
    #[serde(deserialize_with = "at_most::<_, _, CHUNK>")]
    pub data: Vec<u8>,
}

/// Peer -> host: snapshot received and loaded.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SnapshotAck {
    /// Its tick.
    pub tick: u32,
}

/// Round-trip probe.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ping {
    /// Sender's clock (ms).
    pub stamp: u64,
}

/// Answer to a probe.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pong {
    /// The probe's stamp.
    pub stamp: u64,
}

/// Peer -> host: a chat line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Chat {
    /// The text (at most 200 bytes).
    pub text: String,
}

/// Host -> all: a chat line and who said it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChatRelay {
    /// Speaker's nick.
    pub from: String,
    /// The text.
    pub text: String,
}

/// Peer -> host: ready (or not) to start.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ready {
    /// Ready.
    pub ready: bool,
}

/// Host -> each peer: every peer of the session as the host sees it (address and slot),
/// which one the receiver is, and the host's own slot; peers need it to elect a new host.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Roster {
    /// Race number.
    pub race: u16,
    /// The peers (the host not among them), players first.
    #[serde(deserialize_with = "at_most::<_, _, MAX_ROSTER>")]
    pub members: Vec<RosterMember>,
    /// Index of the receiver in `members`.
    pub you: u8,
    /// The host's own slot.
    pub host_slot: Option<u8>,
}

/// One member of a [`Roster`], as the host sees it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RosterMember {
    /// Its address.
    pub addr: std::net::SocketAddr,
    /// Its slot (none: spectator).
    pub slot: Option<u8>,
    /// A digest of the slot's token (the first 8 bytes of its SHA-256; 0 for spectators), so
    /// that a new host after a migration can still check a returning player's token.
    #[serde(with = "fixed_u64")]
    pub token_digest: u64,
    /// The id that packets between the roster's receiver and this member carry (0 in the
    /// receiver's own entry): issued by the host to those two alone, so no third member can
    /// pass for either towards the other, in an election or after it (the new host keeps it
    /// as the member's own id).
    #[serde(with = "fixed_u32")]
    pub pair_id: u32,
}

/// A u64 as its 8 bytes (a random digest takes 10 as a varint).
mod fixed_u64 {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &u64, s: S) -> Result<S::Ok, S::Error> {
        serde::Serialize::serialize(&v.to_le_bytes(), s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u64, D::Error> {
        <[u8; 8]>::deserialize(d).map(u64::from_le_bytes)
    }
}

/// A u32 as its 4 bytes (a random id takes 5 as a varint).
mod fixed_u32 {
    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &u32, s: S) -> Result<S::Ok, S::Error> {
        serde::Serialize::serialize(&v.to_le_bytes(), s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<u32, D::Error> {
        <[u8; 4]>::deserialize(d).map(u32::from_le_bytes)
    }
}

/// Peer -> peers, when the host is silent: my candidacy for the host's place.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Migrate {
    /// Race number.
    pub race: u16,
    /// My slot.
    pub slot: Option<u8>,
    /// My last compared hash matched the host's and no resync is pending.
    pub in_sync: bool,
    /// The tick my sim is at.
    pub tick: u32,
}

/// The elected peer -> peers: I host from my state at `tick` (a snapshot follows).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NewHost {
    /// Race number.
    pub race: u16,
    /// The tick the race continues from.
    pub tick: u32,
}

/// Host -> all: the lobby as it stands.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Lobby {
    /// Players and spectators.
    #[serde(deserialize_with = "at_most::<_, _, MAX_LOBBY>")]
    pub players: Vec<LobbyEntry>,
    /// The race the host will start.
    pub setup: SetupDesc,
    /// Race type.
    pub race_type: RaceType,
}

/// Peer -> host, in the lobby: the car I want (repeated with `Ready` while the host's
/// lobby shows another).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Car {
    /// Car name.
    pub car: String,
}

/// Host -> one member, inside its sealed channel (join code only): the keys of its
/// channels to other members, one per pair, issued by the host; so the traffic between
/// two members (an election, the new host's) is sealed with a key only they share.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PairKeys {
    /// The receiver's own address as the host sees it (the keys are derived with it).
    pub you: std::net::SocketAddr,
    /// The other member's address (as the host sees it) and the pair's key.
    #[serde(deserialize_with = "at_most::<_, _, MAX_PAIR_KEYS>")]
    pub keys: Vec<(std::net::SocketAddr, [u8; 32])>,
}

/// Peer -> host, in the lobby: call me this from now on (repeated with `Ready` until the
/// host's lobby shows it; a nick another member has is not taken).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Nick {
    /// The new nick.
    pub nick: String,
}

/// One person in the lobby.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct LobbyEntry {
    /// Nick.
    pub nick: String,
    /// Car slot (none: spectator).
    pub slot: Option<u8>,
    /// Ready to start.
    pub ready: bool,
}

/// A packet: session id and message.
#[derive(Clone, Debug, PartialEq)]
pub struct Packet {
    /// Between the host and a welcomed peer: the peer's `conn` id; between two members: their
    /// pair's id from the roster (the session id before a roster named it); in a Join and the
    /// host's answers to it: the joiner's incarnation.
    pub session: u32,
    /// The message.
    pub message: Message,
}

/// Why bytes are not a valid packet.
#[derive(Debug, Error, PartialEq)]
pub enum DecodeError {
    /// Wrong length.
    #[error("packet of {0} bytes is outside 8..={MAX_PACKET}")]
    Length(usize),
    /// Not ours.
    #[error("bad magic")]
    Magic,
    /// Other protocol version.
    #[error("protocol version {0}, expected {PROTOCOL_VERSION}")]
    Version(u8),
    /// Body does not decode.
    #[error("malformed body")]
    Body,
    /// A field is out of range.
    #[error("field out of range: {0}")]
    Range(&'static str),
}

/// Whether a nick (or a car or track name) is one the protocol carries: 1 to [`MAX_NAME`] bytes
/// of printable ASCII and spaces.
pub fn name_ok(s: &str) -> bool {
    !s.is_empty() && s.len() <= MAX_NAME && s.chars().all(|c| c.is_ascii_graphic() || c == ' ')
}

fn setup_ok(setup: &SetupDesc) -> bool {
    name_ok(&setup.track)
        && setup.laps > 0
        && setup.laps <= 100
        && !setup.cars.is_empty()
        && setup.cars.len() <= MAX_SLOTS
        && setup.cars.iter().all(|(c, _)| name_ok(c))
}

fn race_type_ok(t: &RaceType) -> bool {
    match t {
        RaceType::Tournament { races } => (1..=MAX_RACES).contains(races),
        _ => true,
    }
}

/// A tick a packet may name (see [`MAX_TICK`]).
fn tick_ok(tick: u32) -> bool {
    tick <= MAX_TICK
}

/// `first + offset`, when that is a tick a packet may name.
pub fn offset_tick(first: u32, offset: i64) -> Option<u32> {
    u32::try_from(first as i64 + offset).ok().filter(|t| tick_ok(*t))
}

/// The offset of `tick` from `first` as a packet carries it (both at most [`MAX_TICK`], so it
/// always fits).
pub fn tick_offset(first: u32, tick: u32) -> i32 {
    (tick as i64 - first as i64) as i32
}

impl Message {
    fn validate(&self) -> Result<(), DecodeError> {
        let (ok, field) = match self {
            Message::Join(Join {
                program,
                nick,
                car,
                rejoin,
                ..
            }) => (
                program.len() <= MAX_NAME
                    && name_ok(nick)
                    && name_ok(car)
                    && rejoin.is_none_or(|(s, _)| (s as usize) < MAX_SLOTS),
                "join names",
            ),
            Message::Refuse(Refuse { reason }) => (reason.len() <= 400, "reason"),
            Message::Start(Start {
                setup,
                deep_hash_every,
                race_type,
                ..
            }) => (
                setup_ok(setup) && *deep_hash_every > 0 && race_type_ok(race_type),
                "setup",
            ),
            Message::Chat(Chat { text }) => (text.len() <= MAX_CHAT, "chat"),
            Message::Car(Car { car }) => (name_ok(car), "car"),
            Message::Nick(Nick { nick }) => (name_ok(nick), "nick"),
            Message::ChatRelay(ChatRelay { from, text }) => (name_ok(from) && text.len() <= MAX_CHAT, "chat"),
            Message::Lobby(Lobby {
                players,
                setup,
                race_type,
            }) => (
                players.len() <= MAX_LOBBY
                    && players
                        .iter()
                        .all(|p| name_ok(&p.nick) && p.slot.is_none_or(|s| (s as usize) < MAX_SLOTS))
                    && setup_ok(setup)
                    && race_type_ok(race_type),
                "lobby",
            ),
            Message::Welcome(Welcome { slot, .. }) => (slot.is_none_or(|s| (s as usize) < MAX_SLOTS), "slot"),
            Message::PairKeys(PairKeys { keys, .. }) => (keys.len() <= MAX_PAIR_KEYS, "pair keys"),
            Message::Roster(Roster {
                members,
                you,
                host_slot,
                ..
            }) => (
                members.len() <= MAX_ROSTER
                    && (*you as usize) < members.len()
                    && members.iter().all(|m| m.slot.is_none_or(|s| (s as usize) < MAX_SLOTS))
                    && host_slot.is_none_or(|s| (s as usize) < MAX_SLOTS),
                "roster",
            ),
            Message::Migrate(Migrate { slot, tick, .. }) => (
                slot.is_none_or(|s| (s as usize) < MAX_SLOTS) && tick_ok(*tick),
                "migrate",
            ),
            // A new host's tick past every race (u32::MAX once skipped truncating the old
            // host's frames) is refused like any other tick.
            Message::NewHost(NewHost { tick, .. }) => (tick_ok(*tick), "tick"),
            Message::Inputs(Inputs {
                inputs,
                first_tick,
                frames_below,
                ..
            }) => (
                inputs
                    .decode()
                    .is_ok_and(|i| offset_tick(*first_tick, i.len() as i64).is_some())
                    && offset_tick(*first_tick, *frames_below as i64).is_some(),
                "inputs",
            ),
            Message::Frames(Frames {
                frames,
                hashes,
                tick_hashes,
                first_tick,
                inputs_below,
                ..
            }) => (
                frames
                    .check()
                    .is_ok_and(|h| offset_tick(*first_tick, h.count as i64).is_some())
                    && hashes.len() <= MAX_HASHES
                    && tick_hashes.as_ref().is_none_or(|h| {
                        h.hashes.len() <= MAX_TICK_HASHES
                            && offset_tick(*first_tick, h.first as i64).is_some()
                            && offset_tick(*first_tick, h.first as i64 + h.hashes.len() as i64).is_some()
                    })
                    && offset_tick(*first_tick, *inputs_below as i64).is_some()
                    && hashes
                        .iter()
                        .all(|(t, _)| offset_tick(*first_tick, *t as i64).is_some()),
                "frames",
            ),
            Message::SnapshotChunk(SnapshotChunk {
                tick,
                index,
                count,
                data,
                ..
            }) => (
                *count > 0 && *count <= MAX_CHUNKS && index < count && data.len() <= CHUNK && tick_ok(*tick),
                "chunk",
            ),
            Message::ResyncRequest(ResyncRequest { tick }) | Message::SnapshotAck(SnapshotAck { tick }) => {
                (tick_ok(*tick), "tick")
            }
            _ => (true, ""),
        };
        if ok {
            Ok(())
        } else {
            Err(DecodeError::Range(field))
        }
    }
}

impl Packet {
    /// Encodes the packet. Messages built by this crate always fit; `None` if one would not.
    pub fn encode(&self) -> Option<Vec<u8>> {
        let mut out = Vec::with_capacity(64);
        out.extend_from_slice(&MAGIC);
        out.push(PROTOCOL_VERSION);
        out.extend_from_slice(&self.session.to_le_bytes());
        let body = postcard::to_allocvec(&self.message).ok()?;
        out.extend_from_slice(&body);
        (out.len() <= MAX_PACKET).then_some(out)
    }

    /// Decodes and validates a packet.
    pub fn decode(bytes: &[u8]) -> Result<Packet, DecodeError> {
        if bytes.len() <= HEADER_LEN || bytes.len() > MAX_PACKET {
            return Err(DecodeError::Length(bytes.len()));
        }
        if bytes[..2] != MAGIC {
            return Err(DecodeError::Magic);
        }
        if bytes[2] != PROTOCOL_VERSION {
            return Err(DecodeError::Version(bytes[2]));
        }
        let session = u32::from_le_bytes([bytes[3], bytes[4], bytes[5], bytes[6]]);
        let (message, rest): (Message, &[u8]) =
            postcard::take_from_bytes(&bytes[HEADER_LEN..]).map_err(|_| DecodeError::Body)?;
        if !rest.is_empty() {
            return Err(DecodeError::Body);
        }
        message.validate()?;
        Ok(Packet { session, message })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples() -> Vec<Message> {
        vec![
            Message::Join(Join {
                program: "0.1.0".into(),
                assets: 9,
                nick: "ann".into(),
                car: "coupe".into(),
                spectate: false,
                rejoin: Some((3, u64::MAX)),
                incarnation: u32::MAX,
                cookie: [0xff; COOKIE],
            }),
            Message::Cookie(Cookie { cookie: [7; COOKIE] }),
            Message::Welcome(Welcome {
                slot: Some(2),
                token: 0x1234_5678_9abc_def0,
                session: u32::MAX,
                conn: u32::MAX,
            }),
            Message::PairKeys(PairKeys {
                you: "[2001:db8::2]:65535".parse().unwrap(),
                keys: vec![("[2001:db8::1]:65535".parse().unwrap(), [0xff; 32]); MAX_PAIR_KEYS],
            }),
            Message::Kicked,
            Message::Nick(Nick {
                nick: "n".repeat(MAX_NAME),
            }),
            Message::Roster(Roster {
                race: 1,
                members: vec![
                    RosterMember {
                        addr: "[2001:db8::1]:7777".parse().unwrap(),
                        slot: Some(15),
                        token_digest: u64::MAX,
                        pair_id: u32::MAX,
                    };
                    MAX_ROSTER
                ],
                you: MAX_ROSTER as u8 - 1,
                host_slot: Some(0),
            }),
            Message::Migrate(Migrate {
                race: 0,
                slot: None,
                in_sync: true,
                tick: 1234,
            }),
            Message::NewHost(NewHost { race: 0, tick: 99 }),
            Message::Inputs(Inputs {
                race: 0,
                first_tick: 5,
                inputs: CodedInputs::encode(&[[1, 2, 3, 1]; 10]).unwrap(),
                frames_below: -1,
            }),
            Message::Frames(Frames {
                race: 1,
                first_tick: 3,
                frames: CodedFrames::encode(
                    None,
                    &vec![
                        WireFrame {
                            inputs: vec![[0, 255, 0, 0]; 8],
                            retire: 0
                        };
                        MAX_FRAMES
                    ],
                )
                .unwrap(),
                hashes: vec![(27, 77)],
                tick_hashes: Some(TickHashes {
                    first: 28,
                    hashes: vec![[1, 2, 3, 4]; MAX_TICK_HASHES],
                }),
                inputs_below: 6,
                input_delay: 3,
            }),
            Message::SnapshotChunk(SnapshotChunk {
                tick: 30,
                index: 1,
                count: 3,
                checksum: 5,
                data: vec![7; CHUNK],
            }),
            Message::Start(Start {
                race: 2,
                race_type: RaceType::Tournament { races: 3 },
                setup: SetupDesc {
                    track: "arena".into(),
                    laps: 1,
                    cars: vec![("coupe".into(), true)],
                    start: StartRules::NONE,
                },
                deep_hash_every: 30,
                restart: true,
            }),
            Message::Chat(Chat { text: "gl hf".into() }),
            Message::ChatRelay(ChatRelay {
                from: "ann".into(),
                text: "x".repeat(MAX_CHAT),
            }),
            Message::Ready(Ready { ready: true }),
            Message::Lobby(Lobby {
                players: vec![
                    LobbyEntry {
                        nick: "ann".into(),
                        slot: Some(1),
                        ready: true
                    };
                    16
                ],
                setup: SetupDesc {
                    track: "circuit".into(),
                    laps: 3,
                    cars: vec![("hatch".into(), false); 16],
                    start: StartRules::NONE,
                },
                race_type: RaceType::KnockOut,
            }),
        ]
    }

    #[test]
    fn every_message_round_trips_within_the_datagram_limit() {
        for m in samples() {
            let p = Packet {
                session: 42,
                message: m,
            };
            let bytes = p.encode().expect("fits");
            assert!(bytes.len() <= MAX_PACKET);
            assert_eq!(Packet::decode(&bytes).unwrap(), p);
        }
    }

    #[test]
    fn truncated_mutated_and_random_bytes_never_panic() {
        let mut rng = fastrand::Rng::with_seed(3);
        for m in samples() {
            let bytes = Packet { session: 1, message: m }.encode().unwrap();
            for len in 0..bytes.len() {
                let _ = Packet::decode(&bytes[..len]);
            }
            for _ in 0..500 {
                let mut b = bytes.clone();
                let i = rng.usize(..b.len());
                b[i] = rng.u8(..);
                if let Ok(p) = Packet::decode(&b) {
                    // Whatever decodes is in range and re-encodes to an equal packet.
                    assert_eq!(Packet::decode(&p.encode().unwrap()).unwrap(), p);
                }
            }
        }
        for _ in 0..2000 {
            let len = rng.usize(..MAX_PACKET + 10);
            let b: Vec<u8> = (0..len).map(|_| rng.u8(..)).collect();
            let _ = Packet::decode(&b);
        }
    }

    #[test]
    fn out_of_range_fields_are_rejected() {
        // 65 unchanged inputs (a count of 65 in 7 bits, then one bit each): past the cap.
        let mut forged = vec![0b1000_0010];
        forged.resize(9, 0);
        let forged = CodedInputs::from_bytes(forged);
        let bad = Packet {
            session: 1,
            message: Message::Inputs(Inputs {
                race: 0,
                first_tick: 0,
                inputs: forged,
                frames_below: 0,
            }),
        };
        assert_eq!(
            Packet::decode(&bad.encode().unwrap()),
            Err(DecodeError::Range("inputs"))
        );
        let mut bytes = Packet {
            session: 1,
            message: Message::Leave,
        }
        .encode()
        .unwrap();
        bytes[2] = PROTOCOL_VERSION + 1;
        assert_eq!(Packet::decode(&bytes), Err(DecodeError::Version(PROTOCOL_VERSION + 1)));
    }

    #[test]
    fn regression_absurd_ticks_from_the_wire_are_refused_before_any_buffer_grows() {
        let refused = |message: Message| {
            let bytes = Packet { session: 1, message }.encode().unwrap();
            Packet::decode(&bytes).err()
        };
        let chunk = |tick| {
            Message::SnapshotChunk(SnapshotChunk {
                tick,
                index: 0,
                count: 1,
                checksum: 0,
                data: vec![1],
            })
        };
        assert_eq!(refused(chunk(u32::MAX)), Some(DecodeError::Range("chunk")));
        assert_eq!(refused(chunk(MAX_TICK + 1)), Some(DecodeError::Range("chunk")));
        assert_eq!(
            refused(chunk(MAX_TICK)),
            None,
            "the last tick of a two-hour race is fine"
        );
        let frames = |first_tick, hash_tick: i32, tick_hash_tick: i32| {
            Message::Frames(Frames {
                race: 0,
                first_tick,
                frames: CodedFrames::encode(
                    None,
                    &vec![
                        WireFrame {
                            inputs: vec![[0, 0, 0, 0]],
                            retire: 0,
                        };
                        4
                    ],
                )
                .unwrap(),
                hashes: vec![(hash_tick, 7)],
                tick_hashes: Some(TickHashes {
                    first: tick_hash_tick,
                    hashes: vec![[9; 4]; 3],
                }),
                inputs_below: 0,
                input_delay: 0,
            })
        };
        assert_eq!(
            refused(frames(u32::MAX - 1, 30, 30)),
            Some(DecodeError::Range("frames"))
        );
        assert_eq!(refused(frames(MAX_TICK - 3, 0, 0)), Some(DecodeError::Range("frames")));
        assert_eq!(refused(frames(0, i32::MAX, 30)), Some(DecodeError::Range("frames")));
        assert_eq!(refused(frames(0, -1, 30)), Some(DecodeError::Range("frames")));
        assert_eq!(refused(frames(0, 30, i32::MAX - 1)), Some(DecodeError::Range("frames")));
        assert_eq!(refused(frames(600, 0, 3)), None);
        assert_eq!(refused(frames(600, -600, -30)), None, "hashes older than the frames");
        assert_eq!(
            refused(Message::ResyncRequest(ResyncRequest { tick: u32::MAX })),
            Some(DecodeError::Range("tick"))
        );
        assert_eq!(
            refused(Message::SnapshotAck(SnapshotAck { tick: u32::MAX })),
            Some(DecodeError::Range("tick"))
        );
        // Issue 41: a migration's ticks are range-checked too.
        assert_eq!(
            refused(Message::NewHost(NewHost {
                race: 0,
                tick: u32::MAX
            })),
            Some(DecodeError::Range("tick"))
        );
        let claim = Migrate {
            race: 0,
            slot: Some(1),
            in_sync: true,
            tick: MAX_TICK + 1,
        };
        assert_eq!(refused(Message::Migrate(claim)), Some(DecodeError::Range("migrate")));
        let inputs = Message::Inputs(Inputs {
            race: 0,
            first_tick: u32::MAX,
            inputs: CodedInputs::encode(&[[0, 0, 0, 0]]).unwrap(),
            frames_below: 0,
        });
        assert_eq!(refused(inputs), Some(DecodeError::Range("inputs")));
    }
}
