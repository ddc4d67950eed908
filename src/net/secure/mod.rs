//! Sealed channels for a session that needs a join code, sans-I/O. A joiner and the host run
//! SPAKE2 (the `spake2` crate, Ed25519 group) on the code, so the code never crosses the wire
//! and each handshake lets an attacker test one guess online; the host rate-limits them and
//! counts every reply that is never confirmed (a wrong guess). Before any SPAKE2 work the host
//! answers a hello only with a stateless address cookie (`net::admission`), and the hello is
//! padded so that no answer to it is larger: a spoofed source gets less than it sent, and
//! spoofed hellos cannot use up the handshake budget. HKDF-SHA256 derives, per handshake, a key
//! per direction and confirmation keys (each side proves its key with an HMAC). Every datagram
//! after that is `LS 4 | seq u32 | ChaCha20-Poly1305(payload) | tag 16` (23 bytes of overhead),
//! the sequence number the nonce under a key per direction, the header the associated data;
//! a 64-packet sliding window rejects replays. Each member's channel with the host comes from
//! its own SPAKE2 run; the keys between two members (an election, a new host) are issued by the
//! host inside each member's channel ([`Secure::pair_keys_for`]), so no member can read or
//! forge what two others exchange. Datagrams that fail are dropped and counted, never answered.
//! The handshake's steps live in `handshake`; this module owns the channels and datagrams.
//! May import: spake2, hkdf, hmac, sha2, chacha20poly1305, fastrand (seeded tests only), net::{admission, messages}, std::net (addresses only).

use std::collections::{BTreeMap, VecDeque};
use std::net::SocketAddr;

use chacha20poly1305::aead::rand_core::{CryptoRng, RngCore};
use chacha20poly1305::aead::{Aead, KeyInit, OsRng, Payload};
use chacha20poly1305::{ChaCha20Poly1305, Nonce};
use hkdf::Hkdf;
use hmac::{Hmac, Mac};
use sha2::Sha256;
use spake2::{Ed25519Group, Identity, Password, Spake2};

use crate::net::admission::{addr_bytes, CookieJar, PrefixBuckets, RateTable};
use crate::net::messages::COOKIE;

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
const KIND_COOKIE: u8 = 5;
/// SPAKE2 message length (Ed25519 group: a side byte and a point).
const PAKE_MSG: usize = 33;
/// Bytes of a data datagram around its payload: magic, kind, sequence, tag.
pub const DATA_OVERHEAD: usize = 3 + SEQ + TAG;
/// Sequence number bytes: 2^32 datagrams per direction is over 2 years at 60 a second.
const SEQ: usize = 4;
/// The AEAD's tag.
const TAG: usize = 16;
/// A key confirmation (HMAC-SHA256).
const CONFIRM: usize = 32;
/// Bytes of the digest of the hello a reply or cookie answers (so a joiner drops answers to
/// other hellos without spending its handshake on them).
const BIND: usize = 8;
/// A reply: magic, kind, binding, the host's SPAKE2 message, its key confirmation.
const REPLY_LEN: usize = 3 + BIND + PAKE_MSG + CONFIRM;
/// A hello: magic, kind, cookie, the joiner's SPAKE2 message, zeros up to this length, which is
/// at least every answer's (so no answer amplifies a spoofed hello).
const HELLO_LEN: usize = 80;
/// A cookie answer: magic, kind, binding, cookie.
const COOKIE_LEN: usize = 3 + BIND + COOKIE;
/// Interval of handshake resends (ms).
const HANDSHAKE_RESEND_MS: u64 = 250;
/// A half-done handshake is forgotten after this long (ms); unconfirmed, it counts as a guess.
const PENDING_MS: u64 = 5000;
/// Most half-done handshakes the host keeps (the oldest is dropped).
const MAX_PENDING: usize = 32;
/// Most half-done handshakes per address: a forged hello adds one beside the real joiner's
/// instead of replacing it.
const MAX_PENDING_PER_ADDR: usize = 4;
/// Handshakes a joiner tries whose reply fails to verify before it says "wrong code" (one
/// forged reply must not end a join).
const MAX_HANDSHAKE_TRIES: u8 = 3;
/// Confirmation resends without an answer after which a joiner starts over (the host lost
/// its half of the handshake).
const CONFIRM_RESENDS: u32 = 12;
/// Handshakes one IP address (IPv6: /64) may start: a burst, then one per this many ms.
const HELLO_BURST: f64 = 4.0;
const HELLO_EVERY_MS: f64 = 500.0;
/// Handshakes all addresses together may start per second.
const HELLO_GLOBAL_PER_S: u32 = 20;
/// Cookie answers per address prefix: a burst, then one per this many ms (no cap in total).
const COOKIE_BURST: f64 = 4.0;
const COOKIE_EVERY_MS: f64 = 250.0;
/// Most address prefixes a rate table remembers.
const MAX_LIMITED: usize = 1024;
/// Pairwise keys a member remembers having used: one is never taken again for a new channel
/// (its sequence numbers would start over under the same key).
const MAX_RETIRED_KEYS: usize = 256;
/// Join code alphabet: no 0/O, 1/I/L.
pub const CODE_ALPHABET: &[u8] = b"ABCDEFGHJKMNPQRSTUVWXYZ23456789";
/// Length of generated join codes: 31^6, about 2^29.7.
pub const CODE_LEN: usize = 6;
/// Shortest accepted join code (as [`normalize_code`] counts): shorter ones are guessed too fast.
pub const MIN_CODE: usize = 6;
/// Longest accepted join code.
pub const MAX_CODE: usize = 64;

/// A fresh random join code, `CODE_LEN` symbols of [`CODE_ALPHABET`].
pub fn generate_code() -> String {
    (0..CODE_LEN)
        .map(|_| {
            // Rejection sampling: 31 does not divide 256, and a plain modulo favours some symbols.
            loop {
                let mut b = [0u8; 1];
                OsRng.fill_bytes(&mut b);
                if (b[0] as usize) < 256 - 256 % CODE_ALPHABET.len() {
                    break CODE_ALPHABET[b[0] as usize % CODE_ALPHABET.len()] as char;
                }
            }
        })
        .collect()
}

/// A join code as typed: upper case, without spaces and dashes. Shorter than [`MIN_CODE`] or
/// longer than [`MAX_CODE`]: `None`.
pub fn normalize_code(code: &str) -> Option<String> {
    let c: String = code
        .chars()
        .filter(|c| !c.is_whitespace() && *c != '-')
        .map(|c| c.to_ascii_uppercase())
        .collect();
    (c.len() >= MIN_CODE && c.len() <= MAX_CODE).then_some(c)
}

/// A random 32-byte key.
pub fn random_key() -> [u8; 32] {
    let mut k = [0u8; 32];
    OsRng.fill_bytes(&mut k);
    k
}

/// Where an endpoint's randomness (SPAKE2 scalars, pairwise keys) comes from: the OS, or in
/// tests a seeded generator, so that a harness run repeats exactly ([`Secure::seeded`]).
#[derive(Clone)]
enum Entropy {
    Os,
    Seeded(fastrand::Rng),
}

/// [`Entropy`] as the RNG the `spake2` crate takes. Only the OS side is a CSPRNG; the seeded
/// side exists only for tests (`SessionConfig::test_seed`), which the apps never set.
struct Draw<'a>(&'a mut Entropy);

impl RngCore for Draw<'_> {
    fn next_u32(&mut self) -> u32 {
        let mut b = [0u8; 4];
        self.fill_bytes(&mut b);
        u32::from_le_bytes(b)
    }

    fn next_u64(&mut self) -> u64 {
        let mut b = [0u8; 8];
        self.fill_bytes(&mut b);
        u64::from_le_bytes(b)
    }

    fn fill_bytes(&mut self, dest: &mut [u8]) {
        match self.0 {
            Entropy::Os => OsRng.fill_bytes(dest),
            Entropy::Seeded(rng) => dest.iter_mut().for_each(|b| *b = rng.u8(..)),
        }
    }

    fn try_fill_bytes(&mut self, dest: &mut [u8]) -> Result<(), chacha20poly1305::aead::rand_core::Error> {
        self.fill_bytes(dest);
        Ok(())
    }
}

impl CryptoRng for Draw<'_> {}

impl Entropy {
    fn key(&mut self) -> [u8; 32] {
        let mut k = [0u8; 32];
        Draw(self).fill_bytes(&mut k);
        k
    }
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

/// Counters of dropped datagrams and of the handshakes.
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
    /// Host: address cookies sent (to hellos that did not echo a valid one).
    pub cookies_sent: u64,
    /// Host: replies never confirmed before they timed out or made way: wrong guesses of the
    /// code (or joiners that went away mid-handshake).
    pub guesses_unconfirmed: u64,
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
    /// The host-issued key it was derived from (a channel between two members); `None` for a
    /// channel of our own handshake, which a pairwise key never replaces.
    pair: Option<[u8; 32]>,
}

impl Channel {
    fn new(send_key: [u8; 32], recv_key: [u8; 32], pair: Option<[u8; 32]>) -> Channel {
        Channel {
            send_key,
            recv_key,
            send_seq: 0,
            window: ReplayWindow::default(),
            pair,
        }
    }
}

/// The key for datagrams from `from` to `to`, derived from the pair's host-issued key.
fn pair_direction(pair: &[u8; 32], from: &SocketAddr, to: &SocketAddr) -> [u8; 32] {
    let hk = Hkdf::<Sha256>::new(Some(b"lockrace v2 pair"), pair);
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

/// The AEAD nonce of a sequence number (unique per key: one key per direction and channel).
fn nonce(seq: u32) -> Nonce {
    let mut n = [0u8; 12];
    n[..4].copy_from_slice(&seq.to_le_bytes());
    n.into()
}

struct Pending {
    msg_a: Vec<u8>,
    reply: Vec<u8>,
    keys: Keys,
    msg_b: Vec<u8>,
    since: u64,
    /// When the reply was last sent (a repeated hello is answered at most once per resend).
    answered: u64,
}

struct HostSide {
    pending: BTreeMap<SocketAddr, Vec<Pending>>,
    hellos: RateTable,
    /// Cookies for hellos, and their answers per IP prefix only (an answer is smaller than its
    /// hello, and a budget for all senders together was one a flood used up: issue 41, item 4).
    cookies: CookieJar,
    cookie_limit: PrefixBuckets,
    /// Keys issued for pairs of members, by (lower, higher) address.
    pair_keys: BTreeMap<(SocketAddr, SocketAddr), [u8; 32]>,
}

impl HostSide {
    fn new(secret: [u8; 32]) -> HostSide {
        HostSide {
            pending: BTreeMap::new(),
            hellos: RateTable::new(HELLO_BURST, HELLO_EVERY_MS, HELLO_GLOBAL_PER_S, MAX_LIMITED),
            cookies: CookieJar::new(secret, b"lockrace hello cookie"),
            cookie_limit: PrefixBuckets::new(&secret, COOKIE_BURST, COOKIE_EVERY_MS),
            pair_keys: BTreeMap::new(),
        }
    }
}

enum JoinerState {
    /// Hello sent; waiting for the host's cookie or reply.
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
    /// The host's cookie for our address (zeros until it sends one).
    cookie: [u8; COOKIE],
}

enum Side {
    Host(Box<HostSide>),
    Joiner(Box<JoinerSide>),
}

/// One endpoint's sealed channels. Codes are compared as [`normalize_code`] gives them.
pub struct Secure {
    password: Password,
    side: Side,
    /// The host's secret for its cookies (kept to become host again after a migration).
    secret: [u8; 32],
    channels: BTreeMap<SocketAddr, Channel>,
    /// Pairwise keys used before (see [`MAX_RETIRED_KEYS`]).
    retired: VecDeque<[u8; 32]>,
    entropy: Entropy,
    outbox: Vec<(SocketAddr, Vec<u8>)>,
    stats: AuthStats,
}

impl Secure {
    /// The host's side: accepts joiners that know `code`; `secret` keys its address cookies.
    pub fn host(code: &str, secret: [u8; 32]) -> Secure {
        let code = normalize_code(code).unwrap_or_else(|| code.to_string());
        Secure {
            password: Password::new(code.as_bytes()),
            side: Side::Host(Box::new(HostSide::new(secret))),
            secret,
            channels: BTreeMap::new(),
            retired: VecDeque::new(),
            entropy: Entropy::Os,
            outbox: Vec::new(),
            stats: AuthStats::default(),
        }
    }

    /// A joiner's side, talking to `host` with `code`.
    pub fn joiner(code: &str, host: SocketAddr) -> Secure {
        let code = normalize_code(code).unwrap_or_else(|| code.to_string());
        let password = Password::new(code.as_bytes());
        let cookie = [0; COOKIE];
        let mut entropy = Entropy::Os;
        let state = fresh_hello(&password, &cookie, 0, &mut entropy);
        Secure {
            password,
            side: Side::Joiner(Box::new(JoinerSide { host, state, cookie })),
            secret: random_key(),
            channels: BTreeMap::new(),
            retired: VecDeque::new(),
            entropy,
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
            Side::Host(h) if h.pending.is_empty() => {
                let mut side = HostSide::new(self.secret);
                side.pair_keys = h.pair_keys.clone();
                Side::Host(Box::new(side))
            }
            Side::Joiner(j) => Side::Joiner(Box::new(JoinerSide {
                host: j.host,
                cookie: j.cookie,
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
            secret: self.secret,
            channels: self.channels.clone(),
            retired: self.retired.clone(),
            entropy: self.entropy.clone(),
            outbox: self.outbox.clone(),
            stats: self.stats.clone(),
        })
    }

    /// Test aid: from now on draw SPAKE2 scalars and pairwise keys from a generator seeded with
    /// `seed` (a joiner's first hello is drawn again), so a harness run repeats exactly. Never
    /// for real use: the keys become predictable.
    #[doc(hidden)]
    pub fn seeded(mut self, seed: u64) -> Secure {
        self.entropy = Entropy::Seeded(fastrand::Rng::with_seed(seed));
        if let Side::Joiner(j) = &mut self.side {
            // Its cookie secret should it become host.
            self.secret = self.entropy.key();
            j.state = fresh_hello(&self.password, &j.cookie, 0, &mut self.entropy);
        }
        self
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
                            j.state = fresh_hello(&self.password, &j.cookie, *failures, &mut self.entropy);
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
                let mut expired = 0;
                for list in h.pending.values_mut() {
                    let before = list.len();
                    list.retain(|p| now.saturating_sub(p.since) < PENDING_MS);
                    expired += before - list.len();
                }
                h.pending.retain(|_, list| !list.is_empty());
                self.stats.guesses_unconfirmed += expired as u64;
            }
        }
        std::mem::take(&mut self.outbox)
    }

    /// Seals `payload` for `to`; `None` when there is no channel to it yet.
    pub fn seal(&mut self, to: &SocketAddr, payload: &[u8]) -> Option<Vec<u8>> {
        let ch = self.channels.get_mut(to)?;
        // Never wrap: a reused sequence number would reuse a nonce.
        let seq = u32::try_from(ch.send_seq + 1).ok()?;
        ch.send_seq += 1;
        let mut out = Vec::with_capacity(payload.len() + DATA_OVERHEAD);
        out.extend_from_slice(&[SECURE_MAGIC[0], SECURE_MAGIC[1], KIND_DATA]);
        out.extend_from_slice(&seq.to_le_bytes());
        let cipher = ChaCha20Poly1305::new((&ch.send_key).into());
        let sealed = cipher
            .encrypt(
                &nonce(seq),
                Payload {
                    msg: payload,
                    aad: &out,
                },
            )
            .ok()?;
        out.extend_from_slice(&sealed);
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
            KIND_COOKIE => self.on_cookie(from, bytes),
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
        let (head, sealed) = bytes.split_at(3 + SEQ);
        let seq = u32::from_le_bytes([head[3], head[4], head[5], head[6]]);
        // Authenticity first, so that only a genuine copy counts as a replay.
        let cipher = ChaCha20Poly1305::new((&ch.recv_key).into());
        let Ok(payload) = cipher.decrypt(&nonce(seq), Payload { msg: sealed, aad: head }) else {
            return Inbound::Dropped(Reject::BadMac);
        };
        if !ch.window.accept(seq as u64) {
            return Inbound::Dropped(Reject::Replayed);
        }
        if let Side::Joiner(j) = &mut self.side {
            if from == j.host && matches!(j.state, JoinerState::Confirming { .. }) {
                j.state = JoinerState::Done;
            }
        }
        Inbound::Data(payload)
    }

    /// Forgets the channel to `addr` (it left or timed out), and on the host the keys issued
    /// for its pairs.
    pub fn forget(&mut self, addr: &SocketAddr) {
        if let Some(ch) = self.channels.remove(addr) {
            self.retire(ch.pair);
        }
        if let Side::Host(h) = &mut self.side {
            h.pair_keys.retain(|(a, b), _| a != addr && b != addr);
        }
    }

    fn retire(&mut self, pair: Option<[u8; 32]>) {
        if let Some(k) = pair {
            if self.retired.len() >= MAX_RETIRED_KEYS {
                self.retired.pop_front();
            }
            self.retired.push_back(k);
        }
    }

    /// Host: the keys `member` needs for its channels to each of `others` (fresh random keys,
    /// issued once per pair and handed to both members until one of them is forgotten).
    pub fn pair_keys_for(&mut self, member: SocketAddr, others: &[SocketAddr]) -> Vec<(SocketAddr, [u8; 32])> {
        let Side::Host(h) = &mut self.side else {
            return Vec::new();
        };
        let entropy = &mut self.entropy;
        others
            .iter()
            .filter(|o| **o != member)
            .map(|o| {
                let pair = if member < *o { (member, *o) } else { (*o, member) };
                (*o, *h.pair_keys.entry(pair).or_insert_with(|| entropy.key()))
            })
            .collect()
    }

    /// Member: a channel to another member (`me` is our address as the host sees it) from the
    /// key the host issued for the pair. A channel of our own handshake is never replaced; one
    /// from an older pairwise key is (the host issued a new one: a rejoin, a new host); a key
    /// used before is never taken again. Returns whether a channel was made.
    pub fn add_pair_channel(&mut self, me: SocketAddr, other: SocketAddr, key: [u8; 32]) -> bool {
        if other == me || self.retired.contains(&key) {
            return false;
        }
        match self.channels.get(&other) {
            Some(ch) if ch.pair.is_none_or(|k| k == key) => return false,
            _ => {}
        }
        let old = self.channels.insert(
            other,
            Channel::new(
                pair_direction(&key, &me, &other),
                pair_direction(&key, &other, &me),
                Some(key),
            ),
        );
        self.retire(old.and_then(|c| c.pair));
        true
    }

    /// A peer that took the host's place: it now answers handshakes of (re)joiners with the
    /// same code, and issues the keys between members.
    pub fn become_host(&mut self) {
        self.side = Side::Host(Box::new(HostSide::new(self.secret)));
    }
}
