//! Authenticated channels for a session that needs a join code, sans-I/O. A joiner and the host
//! run SPAKE2 (the `spake2` crate, Ed25519 group) on the code, so the code never crosses the
//! wire and each handshake lets an attacker test one guess online (the host rate-limits them).
//! HKDF-SHA256 derives per-direction keys from the shared secret; the host sends the session's
//! group key (used only after a host migration) sealed with ChaCha20-Poly1305; the joiner proves
//! its key with an HMAC. The host keeps a few half-done handshakes per address and a reply names
//! the hello it answers, so forged handshake datagrams from a spoofed address cost a joiner at most
//! a retry; a joiner says "wrong code" only after [`MAX_HANDSHAKE_TRIES`] replies fail. From then on every datagram is `LS 4 | seq u32 | payload | tag`, the tag
//! a truncated HMAC-SHA256 under the sender-to-receiver key, and a 64-packet sliding window
//! rejects replays. Packets that fail are dropped and counted, never answered.
//! The handshake's steps live in `handshake`; this module owns the channels and datagrams.
//! May import: spake2, hkdf, hmac, sha2, chacha20poly1305, std::net (addresses only).

use std::collections::BTreeMap;
use std::net::SocketAddr;

use chacha20poly1305::aead::rand_core::RngCore;
use chacha20poly1305::aead::{Aead, KeyInit, OsRng, Payload};
use chacha20poly1305::{ChaCha20Poly1305, Nonce};
use hkdf::Hkdf;
use hmac::{Hmac, Mac};
use sha2::Sha256;
use spake2::{Ed25519Group, Identity, Password, Spake2};

mod handshake;
#[cfg(test)]
mod tests;

use handshake::{fresh_hello, Keys};

type HmacSha256 = Hmac<Sha256>;

/// Magic of secure datagrams ("LS"; plain session packets start "LR").
pub const SECURE_MAGIC: [u8; 2] = *b"LS";
const KIND_HELLO: u8 = 1;
const KIND_REPLY: u8 = 2;
const KIND_CONFIRM: u8 = 3;
const KIND_DATA: u8 = 4;
/// SPAKE2 message length (Ed25519 group: a side byte and a point).
const PAKE_MSG: usize = 33;
/// Bytes of a data datagram around its payload: magic, kind, sequence, tag.
pub const DATA_OVERHEAD: usize = 3 + SEQ + TAG;
/// Sequence number bytes: 2^32 datagrams per direction is over 2 years at 60 a second.
const SEQ: usize = 4;
const TAG: usize = 16;
const SEALED_GROUP: usize = 32 + 16;
/// Interval of handshake resends (ms).
const HANDSHAKE_RESEND_MS: u64 = 250;
/// A half-done handshake is forgotten after this long (ms).
const PENDING_MS: u64 = 5000;
/// Most half-done handshakes the host keeps (the oldest is dropped).
const MAX_PENDING: usize = 32;
/// Most half-done handshakes per address: a forged hello from a spoofed address adds one beside
/// the real joiner's instead of replacing it.
const MAX_PENDING_PER_ADDR: usize = 4;
/// Bytes of the digest of the hello a reply answers (so a joiner drops replies to other hellos
/// without spending its handshake on them).
const BIND: usize = 8;
/// Handshakes a joiner tries whose reply fails to verify before it says "wrong code" (one
/// forged reply must not end a join).
const MAX_HANDSHAKE_TRIES: u8 = 3;
/// Confirmation resends without an answer after which a joiner starts over (the host lost
/// its half of the handshake).
const CONFIRM_RESENDS: u32 = 12;
/// Handshakes one IP address may start: a burst, then one per this many ms.
const HELLO_BURST: f64 = 4.0;
const HELLO_EVERY_MS: f64 = 500.0;
/// Handshakes all addresses together may start per second.
const HELLO_GLOBAL_PER_S: u32 = 20;
/// Most addresses the rate limiter remembers.
const MAX_LIMITED: usize = 1024;
/// Join code alphabet: no 0/O, 1/I/L.
pub const CODE_ALPHABET: &[u8] = b"ABCDEFGHJKMNPQRSTUVWXYZ23456789";
/// Length of generated join codes (about 30 bits).
pub const CODE_LEN: usize = 6;
/// Longest accepted join code.
pub const MAX_CODE: usize = 64;

/// A fresh random join code, `CODE_LEN` symbols of [`CODE_ALPHABET`].
pub fn generate_code() -> String {
    let mut bytes = [0u8; CODE_LEN];
    OsRng.fill_bytes(&mut bytes);
    bytes
        .iter()
        .map(|b| CODE_ALPHABET[*b as usize % CODE_ALPHABET.len()] as char)
        .collect()
}

/// A join code as typed: upper case, without spaces and dashes. Empty or too long: `None`.
pub fn normalize_code(code: &str) -> Option<String> {
    let c: String = code
        .chars()
        .filter(|c| !c.is_whitespace() && *c != '-')
        .map(|c| c.to_ascii_uppercase())
        .collect();
    (!c.is_empty() && c.len() <= MAX_CODE).then_some(c)
}

/// A random 32-byte key (the group key).
pub fn random_key() -> [u8; 32] {
    let mut k = [0u8; 32];
    OsRng.fill_bytes(&mut k);
    k
}

/// Why an inbound datagram was dropped (each is counted).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reject {
    /// Not a secure datagram (a plain packet where a code is required, or garbage).
    Unauthenticated,
    /// A data packet from an address without a channel.
    UnknownSender,
    /// The tag does not verify.
    BadMac,
    /// A sequence number already seen or too old.
    Replayed,
    /// Too many handshakes from this address or in total.
    RateLimited,
    /// A handshake that does not verify (wrong code, or forged).
    HandshakeFailed,
}

/// Counters of dropped datagrams.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct AuthStats {
    /// Plain or malformed datagrams.
    pub unauthenticated: u64,
    /// Data from addresses without a channel.
    pub unknown_sender: u64,
    /// Tags that did not verify.
    pub bad_mac: u64,
    /// Replayed or too old sequence numbers.
    pub replayed: u64,
    /// Handshakes refused by the rate limits.
    pub rate_limited: u64,
    /// Handshakes that failed to verify.
    pub handshakes_failed: u64,
    /// Handshakes completed.
    pub handshakes_completed: u64,
}

impl AuthStats {
    fn count(&mut self, r: Reject) {
        match r {
            Reject::Unauthenticated => self.unauthenticated += 1,
            Reject::UnknownSender => self.unknown_sender += 1,
            Reject::BadMac => self.bad_mac += 1,
            Reject::Replayed => self.replayed += 1,
            Reject::RateLimited => self.rate_limited += 1,
            Reject::HandshakeFailed => self.handshakes_failed += 1,
        }
    }

    /// Every datagram dropped.
    pub fn total_rejected(&self) -> u64 {
        self.unauthenticated
            + self.unknown_sender
            + self.bad_mac
            + self.replayed
            + self.rate_limited
            + self.handshakes_failed
    }
}

/// What an inbound datagram turned out to be.
#[derive(Debug, PartialEq)]
pub enum Inbound {
    /// An authenticated payload.
    Data(Vec<u8>),
    /// A handshake step, handled (its answers are in the outbox).
    Handshake,
    /// Dropped.
    Dropped(Reject),
}

/// A 64-packet sliding replay window (as IPsec and WireGuard keep).
#[derive(Clone, Debug, Default)]
struct ReplayWindow {
    highest: u64,
    seen: u64,
}

impl ReplayWindow {
    /// Whether `seq` is new; if so it is marked seen.
    fn accept(&mut self, seq: u64) -> bool {
        if seq == 0 {
            return false;
        }
        if seq > self.highest {
            let shift = seq - self.highest;
            self.seen = if shift >= 64 { 0 } else { self.seen << shift };
            self.seen |= 1;
            self.highest = seq;
            return true;
        }
        let back = self.highest - seq;
        if back >= 64 || self.seen & (1 << back) != 0 {
            return false;
        }
        self.seen |= 1 << back;
        true
    }
}

#[derive(Clone)]
struct Channel {
    send_key: [u8; 32],
    recv_key: [u8; 32],
    send_seq: u64,
    window: ReplayWindow,
}

impl Channel {
    fn new(send_key: [u8; 32], recv_key: [u8; 32]) -> Channel {
        Channel {
            send_key,
            recv_key,
            send_seq: 0,
            window: ReplayWindow::default(),
        }
    }
}

fn addr_bytes(a: &SocketAddr) -> Vec<u8> {
    let mut v = match a.ip() {
        std::net::IpAddr::V4(ip) => ip.octets().to_vec(),
        std::net::IpAddr::V6(ip) => ip.octets().to_vec(),
    };
    v.extend_from_slice(&a.port().to_le_bytes());
    v
}

/// The key for datagrams from `from` to `to`, derived from the group key.
fn pair_key(group: &[u8; 32], from: &SocketAddr, to: &SocketAddr) -> [u8; 32] {
    let hk = Hkdf::<Sha256>::new(Some(b"lockrace v1 pair"), group);
    let mut info = addr_bytes(from);
    info.push(b'>');
    info.extend_from_slice(&addr_bytes(to));
    let mut k = [0u8; 32];
    hk.expand(&info, &mut k)
        .expect("32 bytes is a valid HKDF-SHA256 length");
    k
}

fn mac(key: &[u8; 32], parts: &[&[u8]]) -> HmacSha256 {
    let mut m = <HmacSha256 as Mac>::new_from_slice(key).expect("HMAC takes any key length");
    for p in parts {
        m.update(p);
    }
    m
}

struct Pending {
    hello: Vec<u8>,
    reply: Vec<u8>,
    keys: Keys,
    msg_a: Vec<u8>,
    msg_b: Vec<u8>,
    since: u64,
}

struct Bucket {
    tokens: f64,
    at: u64,
}

struct HostSide {
    pending: BTreeMap<SocketAddr, Vec<Pending>>,
    buckets: BTreeMap<std::net::IpAddr, Bucket>,
    second: u64,
    hellos_this_second: u32,
}

enum JoinerState {
    /// Hello sent; waiting for the host's reply.
    Hello {
        pake: Option<Spake2<Ed25519Group>>,
        hello: Vec<u8>,
        msg_a: Vec<u8>,
        last_sent: Option<u64>,
        /// Earlier tries whose reply failed to verify.
        failures: u8,
    },
    /// Reply verified; our confirmation is repeated until the host's first data arrives.
    Confirming {
        confirm: Vec<u8>,
        last_sent: u64,
        resends: u32,
        failures: u8,
    },
    /// The host answered.
    Done,
    /// The host's reply did not verify: wrong code (or not the host we meant).
    Failed,
}

struct JoinerSide {
    host: SocketAddr,
    state: JoinerState,
}

enum Side {
    Host(HostSide),
    Joiner(Box<JoinerSide>),
}

/// One endpoint's authenticated channels. Codes are compared as [`normalize_code`] gives them.
pub struct Secure {
    password: Password,
    side: Side,
    group: [u8; 32],
    channels: BTreeMap<SocketAddr, Channel>,
    outbox: Vec<(SocketAddr, Vec<u8>)>,
    stats: AuthStats,
}

impl Secure {
    /// The host's side: accepts joiners that know `code`; `group` is the session's group key.
    pub fn host(code: &str, group: [u8; 32]) -> Secure {
        let code = normalize_code(code).unwrap_or_else(|| code.to_string());
        Secure {
            password: Password::new(code.as_bytes()),
            side: Side::Host(HostSide {
                pending: BTreeMap::new(),
                buckets: BTreeMap::new(),
                second: 0,
                hellos_this_second: 0,
            }),
            group,
            channels: BTreeMap::new(),
            outbox: Vec::new(),
            stats: AuthStats::default(),
        }
    }

    /// A joiner's side, talking to `host` with `code`.
    pub fn joiner(code: &str, host: SocketAddr) -> Secure {
        let code = normalize_code(code).unwrap_or_else(|| code.to_string());
        let password = Password::new(code.as_bytes());
        let state = fresh_hello(&password, 0);
        Secure {
            password,
            side: Side::Joiner(Box::new(JoinerSide { host, state })),
            group: [0; 32],
            channels: BTreeMap::new(),
            outbox: Vec::new(),
            stats: AuthStats::default(),
        }
    }

    /// A copy of an endpoint whose handshakes are all finished (`None` while one is under
    /// way: a SPAKE2 state cannot be copied). Test and fuzzing aid: one handshake, then many
    /// runs from the same established channels.
    #[doc(hidden)]
    pub fn try_clone(&self) -> Option<Secure> {
        let side = match &self.side {
            Side::Host(h) if h.pending.is_empty() => Side::Host(HostSide {
                pending: BTreeMap::new(),
                buckets: BTreeMap::new(),
                second: h.second,
                hellos_this_second: h.hellos_this_second,
            }),
            Side::Joiner(j) => Side::Joiner(Box::new(JoinerSide {
                host: j.host,
                state: match &j.state {
                    JoinerState::Done => JoinerState::Done,
                    JoinerState::Failed => JoinerState::Failed,
                    _ => return None,
                },
            })),
            Side::Host(_) => return None,
        };
        Some(Secure {
            password: self.password.clone(),
            side,
            group: self.group,
            channels: self.channels.clone(),
            outbox: self.outbox.clone(),
            stats: self.stats.clone(),
        })
    }

    /// Counters of dropped datagrams and handshakes.
    pub fn stats(&self) -> &AuthStats {
        &self.stats
    }

    /// Whether a channel to `addr` is established.
    pub fn has_channel(&self, addr: &SocketAddr) -> bool {
        self.channels.contains_key(addr)
    }

    /// Joiner: the host's reply did not verify (wrong code).
    pub fn failed(&self) -> bool {
        matches!(&self.side, Side::Joiner(j) if matches!(j.state, JoinerState::Failed))
    }

    /// Handshake datagrams due now (resends included); call once per poll.
    pub fn drive(&mut self, now: u64) -> Vec<(SocketAddr, Vec<u8>)> {
        match &mut self.side {
            Side::Joiner(j) => match &mut j.state {
                JoinerState::Hello { hello, last_sent, .. } => {
                    if last_sent.is_none_or(|t| now.saturating_sub(t) >= HANDSHAKE_RESEND_MS) {
                        *last_sent = Some(now);
                        self.outbox.push((j.host, hello.clone()));
                    }
                }
                JoinerState::Confirming {
                    confirm,
                    last_sent,
                    resends,
                    failures,
                } => {
                    if now.saturating_sub(*last_sent) >= HANDSHAKE_RESEND_MS {
                        if *resends >= CONFIRM_RESENDS {
                            // The host never answered: it lost our handshake (a forged
                            // datagram in between, or its own restart). Start over.
                            j.state = fresh_hello(&self.password, *failures);
                            return self.drive(now);
                        }
                        *last_sent = now;
                        *resends += 1;
                        self.outbox.push((j.host, confirm.clone()));
                    }
                }
                JoinerState::Done | JoinerState::Failed => {}
            },
            Side::Host(h) => {
                for list in h.pending.values_mut() {
                    list.retain(|p| now.saturating_sub(p.since) < PENDING_MS);
                }
                h.pending.retain(|_, list| !list.is_empty());
            }
        }
        std::mem::take(&mut self.outbox)
    }

    /// Seals `payload` for `to`; `None` when there is no channel to it yet.
    pub fn seal(&mut self, to: &SocketAddr, payload: &[u8]) -> Option<Vec<u8>> {
        let ch = self.channels.get_mut(to)?;
        // Never wrap: a reused sequence number would be rejected as a replay anyway.
        let seq = u32::try_from(ch.send_seq + 1).ok()?;
        ch.send_seq += 1;
        let head = [SECURE_MAGIC[0], SECURE_MAGIC[1], KIND_DATA];
        let seq = seq.to_le_bytes();
        let tag = mac(&ch.send_key, &[&head, &seq, payload]).finalize().into_bytes();
        let mut out = Vec::with_capacity(payload.len() + DATA_OVERHEAD);
        out.extend_from_slice(&head);
        out.extend_from_slice(&seq);
        out.extend_from_slice(payload);
        out.extend_from_slice(&tag[..TAG]);
        Some(out)
    }

    /// Opens one inbound datagram. Handshake answers go to the outbox ([`Secure::drive`]
    /// returns them, and so does [`Secure::take_outbox`]).
    pub fn open(&mut self, now: u64, from: SocketAddr, bytes: &[u8]) -> Inbound {
        let result = self.open_inner(now, from, bytes);
        if let Inbound::Dropped(r) = result {
            self.stats.count(r);
        }
        result
    }

    /// Handshake answers produced by [`Secure::open`].
    pub fn take_outbox(&mut self) -> Vec<(SocketAddr, Vec<u8>)> {
        std::mem::take(&mut self.outbox)
    }

    fn open_inner(&mut self, now: u64, from: SocketAddr, bytes: &[u8]) -> Inbound {
        if bytes.len() < 3 || bytes[..2] != SECURE_MAGIC {
            return Inbound::Dropped(Reject::Unauthenticated);
        }
        match bytes[2] {
            KIND_DATA => self.open_data(from, bytes),
            KIND_HELLO => self.on_hello(now, from, bytes),
            KIND_REPLY => self.on_reply(now, from, bytes),
            KIND_CONFIRM => self.on_confirm(from, bytes),
            _ => Inbound::Dropped(Reject::Unauthenticated),
        }
    }

    fn open_data(&mut self, from: SocketAddr, bytes: &[u8]) -> Inbound {
        if bytes.len() < DATA_OVERHEAD {
            return Inbound::Dropped(Reject::Unauthenticated);
        }
        let Some(ch) = self.channels.get_mut(&from) else {
            return Inbound::Dropped(Reject::UnknownSender);
        };
        let (body, tag) = bytes.split_at(bytes.len() - TAG);
        let seq_bytes: [u8; SEQ] = body[3..3 + SEQ].try_into().expect("length checked above");
        let payload = &body[3 + SEQ..];
        if mac(&ch.recv_key, &[&body[..3], &seq_bytes, payload])
            .verify_truncated_left(tag)
            .is_err()
        {
            return Inbound::Dropped(Reject::BadMac);
        }
        if !ch.window.accept(u32::from_le_bytes(seq_bytes) as u64) {
            return Inbound::Dropped(Reject::Replayed);
        }
        if let Side::Joiner(j) = &mut self.side {
            if from == j.host && matches!(j.state, JoinerState::Confirming { .. }) {
                j.state = JoinerState::Done;
            }
        }
        Inbound::Data(payload.to_vec())
    }

    /// Forgets the channel to `addr` (it left or timed out).
    pub fn forget(&mut self, addr: &SocketAddr) {
        self.channels.remove(addr);
    }

    /// Channels to the other peers of the session (as the host sees their addresses; `me` is
    /// ours), keyed from the group key the host handed out: peers need them to elect a new host
    /// and to follow it. Existing channels are kept.
    pub fn add_group_channels(&mut self, me: SocketAddr, members: &[SocketAddr]) {
        if !self.has_group_key() {
            return;
        }
        for m in members.iter().filter(|m| **m != me) {
            self.channels
                .entry(*m)
                .or_insert_with(|| Channel::new(pair_key(&self.group, &me, m), pair_key(&self.group, m, &me)));
        }
    }

    /// A peer that took the host's place: it now answers handshakes of (re)joiners with the
    /// same code and hands out the same group key.
    pub fn become_host(&mut self) {
        self.side = Side::Host(HostSide {
            pending: BTreeMap::new(),
            buckets: BTreeMap::new(),
            second: 0,
            hellos_this_second: 0,
        });
    }

    /// Whether this side holds the group key (a host, or a joiner after its handshake).
    pub fn has_group_key(&self) -> bool {
        self.group != [0; 32]
    }
}
