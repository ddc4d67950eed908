//! LAN discovery packets and the responder's rate limit, sans-I/O. `lockrace lan` (and the
//! join menu) broadcasts a query, `LRD?` with a version and a nonce, zero-padded to [`QUERY_LEN`], to the
//! discovery port; a
//! host answers the asker with `LRD!`, the version and a postcard-encoded [`GameInfo`] carrying
//! the nonce, and announces the same (nonce 0) by broadcast every few seconds. Discovery carries
//! no secrets: a join code is never in it, only whether one is needed. Decoding checks the
//! length and every field and never panics.
//! May import: serde, postcard, thiserror, std::net (addresses only).

use std::collections::BTreeMap;
use std::net::{IpAddr, SocketAddr};

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The UDP port hosts answer discovery on.
pub const DISCOVERY_PORT: u16 = 7778;
/// Discovery format version (2: queries padded to [`QUERY_LEN`]).
pub const DISCOVERY_VERSION: u8 = 2;
/// A query's length: zeros pad it to at least the largest answer (115 bytes, every name at
/// its 32-byte cap), so that no answer is larger than the query it answers and a forged
/// source cannot make a host send more than it sent (the pattern of QUIC's padded Initial).
pub const QUERY_LEN: usize = 128;
/// Largest discovery datagram.
pub const MAX_DISCOVERY: usize = 512;
/// Interval of a host's announcements (ms).
pub const ANNOUNCE_MS: u64 = 2000;
const QUERY_MAGIC: [u8; 4] = *b"LRD?";
const GAME_MAGIC: [u8; 4] = *b"LRD!";
/// Answers one address gets per second.
const PER_ADDRESS_PER_S: u32 = 4;
/// Answers all addresses together get per second.
const TOTAL_PER_S: u32 = 64;
/// Addresses the limiter tracks per second.
const MAX_TRACKED: usize = 1024;

/// Where a hosted race stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum RaceState {
    /// Waiting in the lobby: joiners get a slot.
    Lobby,
    /// Racing: joiners watch (or take their slot back).
    Racing,
    /// Over.
    Finished,
}

impl RaceState {
    /// The state of a host that has `started` and whose race is `over`.
    pub fn of(started: bool, over: bool) -> RaceState {
        match (started, over) {
            (false, _) => RaceState::Lobby,
            (true, true) => RaceState::Finished,
            (true, false) => RaceState::Racing,
        }
    }
}

/// What a host tells about its game.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct GameInfo {
    /// The host's nick.
    pub nick: String,
    /// Track.
    pub track: String,
    /// Players in (the host included).
    pub players: u8,
    /// Player slots.
    pub slots: u8,
    /// Lobby, racing or finished.
    pub state: RaceState,
    /// The game's UDP port (on the address the answer came from).
    pub port: u16,
    /// Whether joining needs a join code.
    pub code_required: bool,
    /// Program version.
    pub program: String,
}

/// A game found on the LAN: where it answered from, and what it said.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct FoundGame {
    /// Where to join it.
    pub addr: SocketAddr,
    /// What it is.
    #[serde(flatten)]
    pub info: GameInfo,
}

/// A discovery datagram.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DiscoveryPacket {
    /// Who hosts here?
    Query {
        /// Echoed in answers, so an asker keeps only its own.
        nonce: u32,
    },
    /// A game: an answer (the query's nonce) or an announcement (nonce 0).
    Game {
        /// The query's nonce, 0 for announcements.
        nonce: u32,
        /// The game.
        info: GameInfo,
    },
}

/// Why bytes are not a discovery packet.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum DiscoveryError {
    /// Too short or too long.
    #[error("discovery datagram of {0} bytes is outside 9..={MAX_DISCOVERY}")]
    Length(usize),
    /// Not a discovery datagram.
    #[error("not a lockrace discovery datagram")]
    Magic,
    /// Another format version.
    #[error("discovery version {0}, expected {DISCOVERY_VERSION}")]
    Version(u8),
    /// The body does not decode or a field is out of range.
    #[error("malformed game description")]
    Body,
}

fn text_ok(s: &str) -> bool {
    !s.is_empty() && s.len() <= 32 && s.chars().all(|c| c.is_ascii_graphic() || c == ' ')
}

impl DiscoveryPacket {
    /// Encodes the packet; `None` if a field is too long to send.
    pub fn encode(&self) -> Option<Vec<u8>> {
        let mut out = Vec::with_capacity(64);
        match self {
            DiscoveryPacket::Query { nonce } => {
                out.extend_from_slice(&QUERY_MAGIC);
                out.push(DISCOVERY_VERSION);
                out.extend_from_slice(&nonce.to_le_bytes());
                out.resize(QUERY_LEN, 0);
            }
            DiscoveryPacket::Game { nonce, info } => {
                out.extend_from_slice(&GAME_MAGIC);
                out.push(DISCOVERY_VERSION);
                out.extend_from_slice(&nonce.to_le_bytes());
                out.extend_from_slice(&postcard::to_allocvec(info).ok()?);
            }
        }
        (out.len() <= MAX_DISCOVERY).then_some(out)
    }

    /// Decodes and validates a datagram.
    pub fn decode(bytes: &[u8]) -> Result<DiscoveryPacket, DiscoveryError> {
        if bytes.len() < 9 || bytes.len() > MAX_DISCOVERY {
            return Err(DiscoveryError::Length(bytes.len()));
        }
        let magic: [u8; 4] = bytes[..4].try_into().expect("length checked");
        if magic != QUERY_MAGIC && magic != GAME_MAGIC {
            return Err(DiscoveryError::Magic);
        }
        if bytes[4] != DISCOVERY_VERSION {
            return Err(DiscoveryError::Version(bytes[4]));
        }
        let nonce = u32::from_le_bytes([bytes[5], bytes[6], bytes[7], bytes[8]]);
        if magic == QUERY_MAGIC {
            return if bytes.len() == QUERY_LEN && bytes[9..].iter().all(|b| *b == 0) {
                Ok(DiscoveryPacket::Query { nonce })
            } else {
                Err(DiscoveryError::Length(bytes.len()))
            };
        }
        let (info, rest): (GameInfo, &[u8]) =
            postcard::take_from_bytes(&bytes[9..]).map_err(|_| DiscoveryError::Body)?;
        let ok = rest.is_empty()
            && text_ok(&info.nick)
            && text_ok(&info.track)
            && info.program.len() <= 32
            && info.slots as usize <= crate::net::messages::MAX_SLOTS
            && info.players <= 64
            && info.port != 0;
        if !ok {
            return Err(DiscoveryError::Body);
        }
        Ok(DiscoveryPacket::Game { nonce, info })
    }
}

/// Caps the answers a host sends, per address and in total, per second, so a flood of
/// (possibly forged) queries cannot turn it into an amplifier.
#[derive(Debug, Default)]
pub struct AnswerLimiter {
    second: u64,
    total: u32,
    per_address: BTreeMap<IpAddr, u32>,
}

impl AnswerLimiter {
    /// Whether an answer to `to` may go out at `now` (ms); counts it if so.
    pub fn allow(&mut self, now: u64, to: IpAddr) -> bool {
        if now / 1000 != self.second {
            self.second = now / 1000;
            self.total = 0;
            self.per_address.clear();
        }
        if self.total >= TOTAL_PER_S || (self.per_address.len() >= MAX_TRACKED && !self.per_address.contains_key(&to)) {
            return false;
        }
        let n = self.per_address.entry(to).or_insert(0);
        if *n >= PER_ADDRESS_PER_S {
            return false;
        }
        *n += 1;
        self.total += 1;
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn info() -> GameInfo {
        GameInfo {
            nick: "ann".into(),
            track: "circuit".into(),
            players: 2,
            slots: 4,
            state: RaceState::Lobby,
            port: 7777,
            code_required: true,
            program: "0.1.0".into(),
        }
    }

    #[test]
    fn packets_round_trip_and_damage_is_an_error() {
        for p in [
            DiscoveryPacket::Query { nonce: 7 },
            DiscoveryPacket::Game { nonce: 9, info: info() },
        ] {
            let bytes = p.encode().unwrap();
            assert_eq!(DiscoveryPacket::decode(&bytes), Ok(p.clone()));
            for cut in 0..bytes.len() {
                let _ = DiscoveryPacket::decode(&bytes[..cut]);
            }
            for i in 0..bytes.len() {
                let mut b = bytes.clone();
                b[i] ^= 0x5a;
                let _ = DiscoveryPacket::decode(&b);
            }
        }
        assert_eq!(
            DiscoveryPacket::decode(b"LRD?\x09abcd"),
            Err(DiscoveryError::Version(9))
        );
        // Version 1's unpadded query, and a padded one with something in its padding.
        assert_eq!(DiscoveryPacket::decode(b"LRD?\x02abcd"), Err(DiscoveryError::Length(9)));
        let mut stuffed = DiscoveryPacket::Query { nonce: 3 }.encode().unwrap();
        stuffed[QUERY_LEN - 1] = 1;
        assert_eq!(
            DiscoveryPacket::decode(&stuffed),
            Err(DiscoveryError::Length(QUERY_LEN))
        );
        assert_eq!(DiscoveryPacket::decode(b"LR\x03......"), Err(DiscoveryError::Magic));
        let mut bad = info();
        bad.nick = "\u{7}bell".into();
        let bytes = DiscoveryPacket::Game { nonce: 1, info: bad }.encode().unwrap();
        assert_eq!(DiscoveryPacket::decode(&bytes), Err(DiscoveryError::Body));
    }

    #[test]
    fn the_largest_answer_fits_in_a_query() {
        let largest = GameInfo {
            nick: "n".repeat(32),
            track: "t".repeat(32),
            players: 64,
            slots: crate::net::messages::MAX_SLOTS as u8,
            state: RaceState::Finished,
            port: u16::MAX,
            code_required: true,
            program: "p".repeat(32),
        };
        let answer = DiscoveryPacket::Game {
            nonce: u32::MAX,
            info: largest,
        }
        .encode()
        .unwrap();
        assert!(DiscoveryPacket::decode(&answer).is_ok(), "it is a valid answer");
        assert!(answer.len() <= QUERY_LEN, "{} bytes", answer.len());
    }

    #[test]
    fn answers_are_capped_per_address_and_in_total() {
        let mut l = AnswerLimiter::default();
        let a: IpAddr = "10.0.0.1".parse().unwrap();
        assert_eq!((0..10).filter(|_| l.allow(5, a)).count(), PER_ADDRESS_PER_S as usize);
        let many = (0..200u32)
            .filter(|i| l.allow(10, IpAddr::from([10, 1, (*i >> 8) as u8, *i as u8])))
            .count();
        assert_eq!(many, (TOTAL_PER_S - PER_ADDRESS_PER_S) as usize);
        assert!(l.allow(1000, a), "a new second, new allowance");
    }
}
