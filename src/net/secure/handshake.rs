//! The handshake of a join code: the host's answers to Hello and Confirm (rate limits, a few
//! half-done handshakes per address), the joiner's handling of the Reply (retries after a reply
//! that does not open), and the SPAKE2 and HKDF steps they share.
//! May import: spake2, hkdf, hmac, sha2, chacha20poly1305, std::net (addresses only).

use super::*;

pub(super) struct Keys {
    pub(super) confirm_joiner: [u8; 32],
    pub(super) wrap: [u8; 32],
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
        confirm_joiner: key(b"lockrace v1 confirm joiner"),
        wrap: key(b"lockrace v1 wrap group key"),
        host_to_joiner: key(b"lockrace v1 host to joiner"),
        joiner_to_host: key(b"lockrace v1 joiner to host"),
    }
}

/// A joiner's first handshake step: a fresh SPAKE2 state and its hello.
pub(super) fn fresh_hello(password: &Password, failures: u8) -> JoinerState {
    let (pake, msg_a) = Spake2::<Ed25519Group>::start_a(
        password,
        &Identity::new(b"lockrace joiner"),
        &Identity::new(b"lockrace host"),
    );
    let hello = [SECURE_MAGIC.as_slice(), &[KIND_HELLO], &msg_a].concat();
    JoinerState::Hello {
        pake: Some(pake),
        hello,
        msg_a,
        last_sent: None,
        failures,
    }
}

/// The digest of a hello that its reply carries.
pub(super) fn bind(hello: &[u8]) -> [u8; BIND] {
    use sha2::Digest;
    let d = Sha256::digest(hello);
    d[..BIND].try_into().expect("SHA-256 is longer than BIND")
}

pub(super) fn transcript(msg_a: &[u8], msg_b: &[u8]) -> Vec<u8> {
    [b"lockrace v1 transcript".as_slice(), msg_a, msg_b].concat()
}

impl Secure {
    pub(super) fn on_hello(&mut self, now: u64, from: SocketAddr, bytes: &[u8]) -> Inbound {
        let Side::Host(h) = &mut self.side else {
            return Inbound::Dropped(Reject::Unauthenticated);
        };
        if bytes.len() != 3 + PAKE_MSG {
            return Inbound::Dropped(Reject::Unauthenticated);
        }
        // A repeated hello gets the same reply, with no new work.
        if let Some(p) = h.pending.get(&from).and_then(|l| l.iter().find(|p| p.hello == bytes)) {
            self.outbox.push((from, p.reply.clone()));
            return Inbound::Handshake;
        }
        // Limits before any expensive work: per address, then in total.
        if h.buckets.len() >= MAX_LIMITED && !h.buckets.contains_key(&from.ip()) {
            h.buckets.retain(|_, b| now.saturating_sub(b.at) < 10_000);
            if h.buckets.len() >= MAX_LIMITED {
                return Inbound::Dropped(Reject::RateLimited);
            }
        }
        let b = h.buckets.entry(from.ip()).or_insert(Bucket {
            tokens: HELLO_BURST,
            at: now,
        });
        b.tokens = (b.tokens + now.saturating_sub(b.at) as f64 / HELLO_EVERY_MS).min(HELLO_BURST);
        b.at = now;
        if b.tokens < 1.0 {
            return Inbound::Dropped(Reject::RateLimited);
        }
        if now / 1000 != h.second {
            h.second = now / 1000;
            h.hellos_this_second = 0;
        }
        if h.hellos_this_second >= HELLO_GLOBAL_PER_S {
            return Inbound::Dropped(Reject::RateLimited);
        }
        b.tokens -= 1.0;
        h.hellos_this_second += 1;
        let msg_a = &bytes[3..];
        let (pake, msg_b) = Spake2::<Ed25519Group>::start_b(
            &self.password,
            &Identity::new(b"lockrace joiner"),
            &Identity::new(b"lockrace host"),
        );
        let Ok(secret) = pake.finish(msg_a) else {
            return Inbound::Dropped(Reject::HandshakeFailed);
        };
        let keys = derive(&secret, msg_a, &msg_b);
        let aad = transcript(msg_a, &msg_b);
        let cipher = ChaCha20Poly1305::new((&keys.wrap).into());
        // The wrap key is fresh per handshake, so a zero nonce is never reused.
        let Ok(sealed) = cipher.encrypt(
            &Nonce::default(),
            Payload {
                msg: &self.group,
                aad: &aad,
            },
        ) else {
            return Inbound::Dropped(Reject::HandshakeFailed);
        };
        let reply = [SECURE_MAGIC.as_slice(), &[KIND_REPLY], &bind(bytes), &msg_b, &sealed].concat();
        // Room: the oldest of this address, then the oldest of all, make way.
        let list = h.pending.entry(from).or_default();
        if list.len() >= MAX_PENDING_PER_ADDR {
            list.remove(0);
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
            }
        }
        h.pending.entry(from).or_default().push(Pending {
            hello: bytes.to_vec(),
            reply: reply.clone(),
            keys,
            msg_a: msg_a.to_vec(),
            msg_b,
            since: now,
        });
        self.outbox.push((from, reply));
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
            pake,
            msg_a,
            hello,
            failures,
            ..
        } = &mut j.state
        else {
            return Inbound::Handshake; // a resent reply to a finished handshake
        };
        if bytes.len() != 3 + BIND + PAKE_MSG + SEALED_GROUP {
            return Inbound::Dropped(Reject::Unauthenticated);
        }
        // A reply to another hello (a forged one the host answered) is not ours to finish.
        if bytes[3..3 + BIND] != bind(hello) {
            return Inbound::Dropped(Reject::Unauthenticated);
        }
        let failures = *failures;
        let msg_b = &bytes[3 + BIND..3 + BIND + PAKE_MSG];
        let sealed = &bytes[3 + BIND + PAKE_MSG..];
        let Some(state) = pake.take() else {
            return Inbound::Dropped(Reject::HandshakeFailed);
        };
        let msg_a = std::mem::take(msg_a);
        let group = state.finish(msg_b).ok().and_then(|secret| {
            let keys = derive(&secret, &msg_a, msg_b);
            let cipher = ChaCha20Poly1305::new((&keys.wrap).into());
            let aad = transcript(&msg_a, msg_b);
            let plain = cipher
                .decrypt(&Nonce::default(), Payload { msg: sealed, aad: &aad })
                .ok()?;
            let group: [u8; 32] = plain.try_into().ok()?;
            Some((keys, group))
        });
        let Some((keys, group)) = group else {
            // A wrong code fails every try; a forged reply fails one, so try again.
            j.state = if failures + 1 >= MAX_HANDSHAKE_TRIES {
                JoinerState::Failed
            } else {
                fresh_hello(&self.password, failures + 1)
            };
            return Inbound::Dropped(Reject::HandshakeFailed);
        };
        let tag = mac(&keys.confirm_joiner, &[&transcript(&msg_a, msg_b)])
            .finalize()
            .into_bytes();
        let confirm = [SECURE_MAGIC.as_slice(), &[KIND_CONFIRM], &tag].concat();
        self.group = group;
        self.channels
            .insert(from, Channel::new(keys.joiner_to_host, keys.host_to_joiner));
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
        if bytes.len() != 3 + 32 {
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
        let p = h.pending.remove(&from).expect("looked up above").swap_remove(i);
        self.channels
            .insert(from, Channel::new(p.keys.host_to_joiner, p.keys.joiner_to_host));
        self.stats.handshakes_completed += 1;
        Inbound::Handshake
    }
}
