//! The handshake of a join code: the host's answers to Hello (a cookie first, then rate limits
//! and a few half-done handshakes per address) and Confirm, the joiner's handling of the cookie
//! and the Reply (retries after a reply that does not verify), and the SPAKE2 and HKDF steps
//! they share.
//! May import: spake2, hkdf, hmac, sha2, net::{admission, messages} (cookie size), std::net (addresses only).

use super::*;

pub(super) struct Keys {
    pub(super) confirm_joiner: [u8; 32],
    pub(super) confirm_host: [u8; 32],
    pub(super) host_to_joiner: [u8; 32],
    pub(super) joiner_to_host: [u8; 32],
}

pub(super) fn derive(secret: &[u8], msg_a: &[u8], msg_b: &[u8]) -> Keys {
    let mut salt = Vec::with_capacity(2 * PAKE_MSG);
    salt.extend_from_slice(msg_a);
    salt.extend_from_slice(msg_b);
    let hk = Hkdf::<Sha256>::new(Some(&salt), secret);
    let key = |label: &[u8]| {
        let mut k = [0u8; 32];
        hk.expand(label, &mut k)
            .expect("32 bytes is a valid HKDF-SHA256 length");
        k
    };
    Keys {
        confirm_joiner: key(b"lockrace v2 confirm joiner"),
        confirm_host: key(b"lockrace v2 confirm host"),
        host_to_joiner: key(b"lockrace v2 host to joiner"),
        joiner_to_host: key(b"lockrace v2 joiner to host"),
    }
}

/// A hello carrying `cookie` and `msg_a`, padded with zeros to [`HELLO_LEN`].
pub(super) fn hello_bytes(cookie: &[u8; COOKIE], msg_a: &[u8]) -> Vec<u8> {
    let mut hello = [SECURE_MAGIC.as_slice(), &[KIND_HELLO], cookie, msg_a].concat();
    hello.resize(HELLO_LEN, 0);
    hello
}

/// A joiner's first handshake step: a fresh SPAKE2 state and its hello.
pub(super) fn fresh_hello(
    password: &Password,
    cookie: &[u8; COOKIE],
    failures: u8,
    entropy: &mut Entropy,
) -> JoinerState {
    let (pake, msg_a) = Spake2::<Ed25519Group>::start_a_with_rng(
        password,
        &Identity::new(b"lockrace joiner"),
        &Identity::new(b"lockrace host"),
        Draw(entropy),
    );
    JoinerState::Hello {
        pake: Some(pake),
        hello: hello_bytes(cookie, &msg_a),
        msg_a,
        last_sent: None,
        failures,
    }
}

/// The digest of a hello's SPAKE2 message that the answers to it carry.
pub(super) fn bind(msg_a: &[u8]) -> [u8; BIND] {
    use sha2::Digest;
    let d = Sha256::digest([b"lockrace v2 bind".as_slice(), msg_a].concat());
    d[..BIND].try_into().expect("SHA-256 is longer than BIND")
}

pub(super) fn transcript(msg_a: &[u8], msg_b: &[u8]) -> Vec<u8> {
    [b"lockrace v2 transcript".as_slice(), msg_a, msg_b].concat()
}

impl Secure {
    pub(super) fn on_hello(&mut self, now: u64, from: SocketAddr, bytes: &[u8]) -> Inbound {
        let Side::Host(h) = &mut self.side else {
            return Inbound::Dropped(Reject::Unauthenticated);
        };
        // Exactly the padded length, the padding zeros: what an answer may not exceed.
        if bytes.len() != HELLO_LEN || bytes[3 + COOKIE + PAKE_MSG..].iter().any(|b| *b != 0) {
            return Inbound::Dropped(Reject::Unauthenticated);
        }
        let cookie = &bytes[3..3 + COOKIE];
        let msg_a = &bytes[3 + COOKIE..3 + COOKIE + PAKE_MSG];
        // A repeated hello gets the same reply, with no new work, at most once per resend.
        if let Some(p) = h
            .pending
            .get_mut(&from)
            .and_then(|l| l.iter_mut().find(|p| p.msg_a == msg_a))
        {
            if now.saturating_sub(p.answered) >= HANDSHAKE_RESEND_MS / 2 {
                p.answered = now;
                self.outbox.push((from, p.reply.clone()));
            }
            return Inbound::Handshake;
        }
        // No work and no state for an address before it proves it receives there; the cookie
        // (smaller than the hello) is limited per IP prefix only, so a flood of forged ones
        // uses up nothing a real joiner needs.
        if !h.cookies.check(now, &from, cookie) {
            if !h.cookie_limit.allow(now, from.ip()) {
                return Inbound::Dropped(Reject::RateLimited);
            }
            let answer = [
                SECURE_MAGIC.as_slice(),
                &[KIND_COOKIE],
                &bind(msg_a),
                &h.cookies.issue(now, &from),
            ]
            .concat();
            debug_assert!(answer.len() == COOKIE_LEN && COOKIE_LEN <= HELLO_LEN);
            self.stats.cookies_sent += 1;
            self.outbox.push((from, answer));
            return Inbound::Handshake;
        }
        // Limits before any expensive work: per address (IPv6: /64), then in total.
        if !h.hellos.allow(now, from.ip()) {
            return Inbound::Dropped(Reject::RateLimited);
        }
        let (pake, msg_b) = Spake2::<Ed25519Group>::start_b_with_rng(
            &self.password,
            &Identity::new(b"lockrace joiner"),
            &Identity::new(b"lockrace host"),
            Draw(&mut self.entropy),
        );
        let Ok(secret) = pake.finish(msg_a) else {
            return Inbound::Dropped(Reject::HandshakeFailed);
        };
        let keys = derive(&secret, msg_a, &msg_b);
        let proof = mac(&keys.confirm_host, &[&transcript(msg_a, &msg_b)])
            .finalize()
            .into_bytes();
        let reply = [SECURE_MAGIC.as_slice(), &[KIND_REPLY], &bind(msg_a), &msg_b, &proof].concat();
        debug_assert!(reply.len() == REPLY_LEN && REPLY_LEN <= HELLO_LEN);
        // Room: the oldest of this address, then the oldest of all, make way (each an
        // unconfirmed reply: counted as a guess).
        let mut evicted = 0;
        let list = h.pending.entry(from).or_default();
        if list.len() >= MAX_PENDING_PER_ADDR {
            list.remove(0);
            evicted += 1;
        }
        if h.pending.values().map(Vec::len).sum::<usize>() >= MAX_PENDING {
            let oldest = h
                .pending
                .iter()
                .filter_map(|(a, l)| l.first().map(|p| (p.since, *a)))
                .min()
                .map(|(_, a)| a);
            if let Some(list) = oldest.and_then(|a| h.pending.get_mut(&a)) {
                list.remove(0);
                evicted += 1;
            }
        }
        h.pending.entry(from).or_default().push(Pending {
            msg_a: msg_a.to_vec(),
            reply: reply.clone(),
            keys,
            msg_b,
            since: now,
            answered: now,
        });
        self.stats.guesses_unconfirmed += evicted;
        self.outbox.push((from, reply));
        Inbound::Handshake
    }

    /// Joiner: the host's cookie for our address: the hello goes out again at once with it.
    pub(super) fn on_cookie(&mut self, from: SocketAddr, bytes: &[u8]) -> Inbound {
        let Side::Joiner(j) = &mut self.side else {
            return Inbound::Dropped(Reject::Unauthenticated);
        };
        if from != j.host {
            return Inbound::Dropped(Reject::UnknownSender);
        }
        let JoinerState::Hello {
            hello,
            msg_a,
            last_sent,
            ..
        } = &mut j.state
        else {
            return Inbound::Handshake; // late: our handshake went on already
        };
        if bytes.len() != COOKIE_LEN || bytes[3..3 + BIND] != bind(msg_a) {
            return Inbound::Dropped(Reject::Unauthenticated);
        }
        let cookie: [u8; COOKIE] = bytes[3 + BIND..].try_into().expect("length checked above");
        j.cookie = cookie;
        *hello = hello_bytes(&cookie, msg_a);
        *last_sent = None;
        Inbound::Handshake
    }

    pub(super) fn on_reply(&mut self, now: u64, from: SocketAddr, bytes: &[u8]) -> Inbound {
        let Side::Joiner(j) = &mut self.side else {
            return Inbound::Dropped(Reject::Unauthenticated);
        };
        if from != j.host {
            return Inbound::Dropped(Reject::UnknownSender);
        }
        let JoinerState::Hello {
            pake, msg_a, failures, ..
        } = &mut j.state
        else {
            return Inbound::Handshake; // a resent reply to a finished handshake
        };
        if bytes.len() != REPLY_LEN {
            return Inbound::Dropped(Reject::Unauthenticated);
        }
        // A reply to another hello (a forged one the host answered) is not ours to finish.
        if bytes[3..3 + BIND] != bind(msg_a) {
            return Inbound::Dropped(Reject::Unauthenticated);
        }
        let failures = *failures;
        let msg_b = &bytes[3 + BIND..3 + BIND + PAKE_MSG];
        let proof = &bytes[3 + BIND + PAKE_MSG..];
        let Some(state) = pake.take() else {
            return Inbound::Dropped(Reject::HandshakeFailed);
        };
        let msg_a = std::mem::take(msg_a);
        let keys = state
            .finish(msg_b)
            .ok()
            .map(|secret| derive(&secret, &msg_a, msg_b))
            .filter(|keys| {
                mac(&keys.confirm_host, &[&transcript(&msg_a, msg_b)])
                    .verify_slice(proof)
                    .is_ok()
            });
        let Some(keys) = keys else {
            // A wrong code fails every try; a forged reply fails one, so try again.
            j.state = if failures + 1 >= MAX_HANDSHAKE_TRIES {
                JoinerState::Failed
            } else {
                fresh_hello(&self.password, &j.cookie, failures + 1, &mut self.entropy)
            };
            return Inbound::Dropped(Reject::HandshakeFailed);
        };
        let tag = mac(&keys.confirm_joiner, &[&transcript(&msg_a, msg_b)])
            .finalize()
            .into_bytes();
        let confirm = [SECURE_MAGIC.as_slice(), &[KIND_CONFIRM], &tag].concat();
        self.channels
            .insert(from, Channel::new(keys.joiner_to_host, keys.host_to_joiner, None));
        self.outbox.push((from, confirm.clone()));
        j.state = JoinerState::Confirming {
            confirm,
            last_sent: now,
            resends: 0,
            failures,
        };
        self.stats.handshakes_completed += 1;
        Inbound::Handshake
    }

    pub(super) fn on_confirm(&mut self, from: SocketAddr, bytes: &[u8]) -> Inbound {
        let Side::Host(h) = &mut self.side else {
            return Inbound::Dropped(Reject::Unauthenticated);
        };
        if bytes.len() != 3 + CONFIRM {
            return Inbound::Dropped(Reject::Unauthenticated);
        }
        // The half-done handshake of this address that the confirmation proves; a forged or
        // stale confirmation proves none and removes nothing (the real one may follow).
        let proven = h.pending.get(&from).and_then(|list| {
            list.iter().position(|p| {
                mac(&p.keys.confirm_joiner, &[&transcript(&p.msg_a, &p.msg_b)])
                    .verify_slice(&bytes[3..])
                    .is_ok()
            })
        });
        let Some(i) = proven else {
            // A repeated confirmation of an established channel needs nothing.
            return if self.channels.contains_key(&from) {
                Inbound::Handshake
            } else if h.pending.contains_key(&from) {
                Inbound::Dropped(Reject::HandshakeFailed)
            } else {
                Inbound::Dropped(Reject::UnknownSender)
            };
        };
        // The others of this address were forged or superseded: not guesses of a joiner.
        let p = h.pending.remove(&from).expect("looked up above").swap_remove(i);
        // A new handshake from an address replaces its channel (a restarted joiner), and with
        // it the keys issued for its pairs: the old process's are retired.
        h.pair_keys.retain(|(a, b), _| *a != from && *b != from);
        self.channels
            .insert(from, Channel::new(p.keys.host_to_joiner, p.keys.joiner_to_host, None));
        self.stats.handshakes_completed += 1;
        Inbound::Handshake
    }
}
