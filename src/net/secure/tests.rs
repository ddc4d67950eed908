//! Unit tests of the authenticated channels: handshakes right and wrong, forged, replayed,
//! reflected and foreign datagrams, the replay window, rate limits, group channels, codes.
//! May import: spake2, net::messages (cookie size), std::net (addresses only).

use super::handshake::bind;
use super::*;

fn a(n: u8) -> SocketAddr {
    SocketAddr::from(([127, 0, 0, n], 9000))
}

/// Runs the handshake between a host and a joiner until both are quiet.
fn handshake(host: &mut Secure, joiner: &mut Secure, host_addr: SocketAddr, joiner_addr: SocketAddr) {
    for step in 0..10u64 {
        let now = step * 300;
        for (to, d) in joiner.drive(now) {
            assert_eq!(to, host_addr);
            host.open(now, joiner_addr, &d);
        }
        for (to, d) in host.take_outbox() {
            assert_eq!(to, joiner_addr);
            joiner.open(now, host_addr, &d);
        }
        for (to, d) in joiner.take_outbox() {
            assert_eq!(to, host_addr);
            host.open(now, joiner_addr, &d);
        }
    }
}

#[test]
fn the_right_code_opens_a_channel_both_ways() {
    let mut host = Secure::host("K7QM3P", random_key());
    let mut joiner = Secure::joiner("K7QM3P", a(1));
    handshake(&mut host, &mut joiner, a(1), a(2));
    assert!(host.has_channel(&a(2)) && joiner.has_channel(&a(1)));
    let sealed = joiner.seal(&a(1), b"inputs").unwrap();
    assert_eq!(host.open(0, a(2), &sealed), Inbound::Data(b"inputs".to_vec()));
    let back = host.seal(&a(2), b"frames").unwrap();
    assert_eq!(joiner.open(0, a(1), &back), Inbound::Data(b"frames".to_vec()));
    // A host datagram reflected back to the host does not verify (keys per direction).
    assert_eq!(host.open(0, a(2), &back), Inbound::Dropped(Reject::BadMac));
    // The payload is encrypted: it does not appear in the datagram.
    let secret = joiner.seal(&a(1), b"token 0123456789abcdef").unwrap();
    assert!(!secret.windows(5).any(|w| w == b"token" || w == b"01234"));
    assert_eq!(secret.len(), 22 + DATA_OVERHEAD);
    assert_eq!(DATA_OVERHEAD, 23, "at most 24 bytes a datagram");
}

#[test]
fn a_wrong_code_fails_on_both_sides_and_reveals_nothing() {
    let mut host = Secure::host("K7QM3P", random_key());
    let mut joiner = Secure::joiner("WRONG1", a(1));
    handshake(&mut host, &mut joiner, a(1), a(2));
    assert!(joiner.failed());
    assert!(!host.has_channel(&a(2)) && !joiner.has_channel(&a(1)));
    assert!(host.seal(&a(2), b"x").is_none());
}

#[test]
fn forged_replayed_and_foreign_datagrams_are_dropped_and_counted() {
    let mut host = Secure::host("CODE42", random_key());
    let mut joiner = Secure::joiner("CODE42", a(1));
    handshake(&mut host, &mut joiner, a(1), a(2));
    let good = joiner.seal(&a(1), b"hello").unwrap();
    let mut forged = good.clone();
    forged[8] ^= 1;
    assert_eq!(host.open(0, a(2), &forged), Inbound::Dropped(Reject::BadMac));
    assert_eq!(host.open(0, a(2), &good), Inbound::Data(b"hello".to_vec()));
    assert_eq!(host.open(0, a(2), &good), Inbound::Dropped(Reject::Replayed));
    assert_eq!(host.open(0, a(3), &good), Inbound::Dropped(Reject::UnknownSender));
    assert_eq!(
        host.open(0, a(2), b"LR\x03plain"),
        Inbound::Dropped(Reject::Unauthenticated)
    );
    let s = host.stats();
    assert_eq!(
        (s.bad_mac, s.replayed, s.unknown_sender, s.unauthenticated),
        (1, 1, 1, 1)
    );
}

/// Found by the scenario fuzzer (an attacker replaying and bit-flipping datagrams it saw):
/// a flipped copy of a joiner's hello, sent from the joiner's address, replaced the host's
/// half of the handshake; the joiner got the answer to the forgery, failed to verify it and
/// gave up with "wrong join code". A flipped confirmation likewise erased the real one.
#[test]
fn regression_forged_handshake_datagrams_from_the_joiners_address_do_not_stop_its_join() {
    let mut host = Secure::host("CODE42", random_key());
    let mut joiner = Secure::joiner("CODE42", a(1));
    let flip = |d: &[u8]| {
        let mut f = d.to_vec();
        let last = f.len() - 1;
        f[last] ^= 0x40;
        f
    };
    for step in 0..40u64 {
        let now = step * 100;
        let mut to_host = joiner.drive(now);
        to_host.extend(joiner.take_outbox());
        for (_, d) in to_host {
            // The forgery lands first, then the real datagram, then the forgery again.
            host.open(now, a(2), &flip(&d));
            host.open(now, a(2), &d);
            host.open(now, a(2), &flip(&d));
        }
        let mut to_joiner = host.drive(now);
        to_joiner.extend(host.take_outbox());
        for (_, d) in to_joiner {
            joiner.open(now, a(1), &d);
        }
        if let Some(data) = host.seal(&a(2), b"welcome") {
            joiner.open(now, a(1), &data);
        }
    }
    assert!(!joiner.failed(), "the joiner gave up");
    assert!(host.has_channel(&a(2)) && joiner.has_channel(&a(1)));
    let sealed = joiner.seal(&a(1), b"inputs").unwrap();
    assert_eq!(host.open(0, a(2), &sealed), Inbound::Data(b"inputs".to_vec()));
    assert!(host.stats().handshakes_failed > 0, "{:?}", host.stats());
    // A reply forged from scratch (right binding, wrong key) costs one try, not the join.
    let mut joiner = Secure::joiner("CODE42", a(1));
    let hello = joiner.drive(0).remove(0).1;
    let msg_a = &hello[3 + COOKIE..3 + COOKIE + PAKE_MSG];
    let forged = [
        SECURE_MAGIC.as_slice(),
        &[KIND_REPLY],
        &bind(msg_a),
        &[9; PAKE_MSG],
        &[0; CONFIRM],
    ]
    .concat();
    assert_eq!(joiner.open(0, a(1), &forged), Inbound::Dropped(Reject::HandshakeFailed));
    assert!(!joiner.failed());
    let mut host = Secure::host("CODE42", random_key());
    handshake(&mut host, &mut joiner, a(1), a(2));
    assert!(host.has_channel(&a(2)) && joiner.has_channel(&a(1)));
}

#[test]
fn the_replay_window_accepts_reordering_and_rejects_repeats() {
    let mut w = ReplayWindow::default();
    assert!(w.accept(5) && w.accept(3) && w.accept(4) && w.accept(70));
    assert!(!w.accept(5) && !w.accept(70) && !w.accept(6) && !w.accept(0));
    assert!(w.accept(69) && w.accept(200) && !w.accept(136) && w.accept(137));
}

/// A hello that echoes a valid cookie for `from` (what a joiner sends after its first try).
fn proven_hello(host: &Secure, now: u64, from: SocketAddr) -> Vec<u8> {
    let j = Secure::joiner("CODE42", a(1));
    let Side::Joiner(side) = &j.side else { unreachable!() };
    let JoinerState::Hello { msg_a, .. } = &side.state else {
        unreachable!()
    };
    let Side::Host(h) = &host.side else { unreachable!() };
    handshake::hello_bytes(&h.cookies.issue(now, &from), msg_a)
}

#[test]
fn hellos_are_rate_limited_per_address_whatever_the_port() {
    let mut host = Secure::host("CODE42", random_key());
    let mut answered = 0;
    for k in 0..20u64 {
        // Another port each time (IPv6: another address in the /64): one budget.
        for from in [
            SocketAddr::from(([127, 0, 0, 7], 9000 + k as u16)),
            format!("[2001:db8::{k}]:9000").parse().unwrap(),
        ] {
            let hello = proven_hello(&host, k, from);
            if host.open(k, from, &hello) == Inbound::Handshake && host.take_outbox()[0].1[2] == KIND_REPLY {
                answered += 1;
            }
        }
    }
    assert_eq!(answered, 2 * HELLO_BURST as u32);
    assert_eq!(host.stats().rate_limited, 40 - 2 * HELLO_BURST as u64);
}

/// Issue 15, items 2 and 3: a hello from a spoofed address got an 84-byte reply (2.3 times the
/// hello) and cost the host a SPAKE2 computation and a slot of its 20-a-second budget; a
/// repeated hello was answered again at any rate. Now a hello without the address's cookie
/// gets only a cookie, every answer is no larger than the hello, and repeats are answered at
/// most once per resend interval.
#[test]
fn regression_spoofed_hellos_get_only_a_small_cookie_and_use_up_no_budget() {
    let mut host = Secure::host("CODE42", random_key());
    let (mut received, mut sent) = (0usize, 0usize);
    for k in 0..1000u32 {
        let spoofed = SocketAddr::from(([10, 2, (k >> 8) as u8, k as u8], 5000));
        let mut j = Secure::joiner("CODE42", a(1));
        let hello = j.drive(u64::from(k)).remove(0).1;
        received += hello.len();
        host.open(u64::from(k), spoofed, &hello);
        for (_, d) in host.take_outbox() {
            assert_eq!(d[2], KIND_COOKIE, "a spoofed hello got more than a cookie");
            assert!(d.len() <= hello.len());
            sent += d.len();
        }
    }
    assert!(sent <= received / 2, "sent {sent} for {received}");
    let Side::Host(h) = &host.side else { unreachable!() };
    assert!(h.pending.is_empty(), "state kept for an unproven address");
    // A real joiner still gets through at once (the cookie costs it one round trip).
    let mut joiner = Secure::joiner("CODE42", a(1));
    handshake(&mut host, &mut joiner, a(1), a(2));
    assert!(host.has_channel(&a(2)) && joiner.has_channel(&a(1)));
    // Its repeated hello within the resend interval is not answered twice.
    let mut host = Secure::host("CODE42", random_key());
    let hello = proven_hello(&host, 0, a(3));
    host.open(0, a(3), &hello);
    assert_eq!(host.take_outbox().len(), 1);
    for t in 1..100 {
        host.open(t, a(3), &hello);
    }
    assert_eq!(host.take_outbox().len(), 0, "answered at any rate");
    host.open(200, a(3), &hello);
    let reply = host.take_outbox();
    assert_eq!(reply.len(), 1);
    assert!(reply[0].1.len() <= hello.len());
}

/// Issue 15, item 6: a wrong guess was never counted (the joiner sends no confirmation). Now
/// every reply that is never confirmed counts when it times out.
#[test]
fn wrong_guesses_are_counted_at_the_host() {
    let mut host = Secure::host("CODE42", random_key());
    for guess in ["AAAAAA", "BBBBBB"] {
        let mut joiner = Secure::joiner(guess, a(1));
        handshake(&mut host, &mut joiner, a(1), a(2));
        assert!(!host.has_channel(&a(2)));
    }
    host.drive(60_000);
    // Each wrong joiner tries MAX_HANDSHAKE_TRIES times before it gives up.
    assert!(host.stats().guesses_unconfirmed >= 2, "{:?}", host.stats());
    assert_eq!(host.stats().handshakes_completed, 0);
}

/// Issue 15, item 4: the keys between members came from the group key every member holds, so
/// any member could forge what two others send each other (a Migrate, a new host's frames).
/// Now the host issues a key per pair, each in its member's own channel.
#[test]
fn pairwise_channels_are_known_only_to_their_pair() {
    let mut host = Secure::host("CODE42", random_key());
    let (x, y, z) = (a(1), a(2), a(3));
    let members = [x, y, z];
    let mut ends: Vec<Secure> = members.iter().map(|_| Secure::joiner("CODE42", a(9))).collect();
    for (end, me) in ends.iter_mut().zip(members) {
        for (other, key) in host.pair_keys_for(me, &members) {
            assert!(end.add_pair_channel(me, other, key));
        }
    }
    // x to y opens at y.
    let d = ends[0].seal(&y, b"migrate").unwrap();
    assert_eq!(ends[1].open(0, x, &d), Inbound::Data(b"migrate".to_vec()));
    // z, a member too, cannot pass for x towards y: its keys are not the pair's.
    let forged = ends[2].seal(&y, b"migrate").unwrap();
    assert_eq!(ends[1].open(0, x, &forged), Inbound::Dropped(Reject::BadMac));
    // The same key again changes nothing; a key of a forgotten channel is never taken again
    // (its sequence numbers would start over); a new key replaces an old one.
    let (_, kxy) = host.pair_keys_for(x, &members)[0];
    assert!(!ends[0].add_pair_channel(x, y, kxy));
    ends[0].forget(&y);
    assert!(!ends[0].add_pair_channel(x, y, kxy), "a used key was taken again");
    host.forget(&y);
    let (_, fresh) = host.pair_keys_for(x, &members)[0];
    assert_ne!(fresh, kxy, "the host reissued a key of a forgotten member");
    assert!(ends[0].add_pair_channel(x, y, fresh));
    // Our own handshake's channel is never replaced by a pairwise key.
    let mut joiner = Secure::joiner("CODE42", a(1));
    let mut h2 = Secure::host("CODE42", random_key());
    handshake(&mut h2, &mut joiner, a(1), a(2));
    assert!(!joiner.add_pair_channel(a(2), a(1), random_key()));
}

#[test]
fn codes_are_generated_and_normalized() {
    let c = generate_code();
    assert_eq!(c.len(), CODE_LEN);
    assert!(c.bytes().all(|b| CODE_ALPHABET.contains(&b)));
    assert_eq!(normalize_code(" k7q-m3p ").as_deref(), Some("K7QM3P"));
    assert_eq!(normalize_code(" - "), None);
    assert_eq!(normalize_code("K7QM3"), None, "5 symbols are too few");
    assert_eq!(normalize_code("AB-CD-EF").as_deref(), Some("ABCDEF"));
    assert_eq!(normalize_code(&"A".repeat(65)), None);
}
