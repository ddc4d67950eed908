//! Unit tests of the authenticated channels: handshakes right and wrong, forged, replayed,
//! reflected and foreign datagrams, the replay window, rate limits, group channels, codes.
//! May import: spake2, std::net (addresses only).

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
    assert_eq!(joiner.group, host.group);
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
    let mut host = Secure::host("CODE", random_key());
    let mut joiner = Secure::joiner("CODE", a(1));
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
    let mut host = Secure::host("CODE", random_key());
    let mut joiner = Secure::joiner("CODE", a(1));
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
    let mut joiner = Secure::joiner("CODE", a(1));
    let hello = joiner.drive(0).remove(0).1;
    let forged = [
        SECURE_MAGIC.as_slice(),
        &[KIND_REPLY],
        &bind(&hello),
        &[9; PAKE_MSG],
        &[0; SEALED_GROUP],
    ]
    .concat();
    assert_eq!(joiner.open(0, a(1), &forged), Inbound::Dropped(Reject::HandshakeFailed));
    assert!(!joiner.failed());
    let mut host = Secure::host("CODE", random_key());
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

#[test]
fn hellos_are_rate_limited_per_address() {
    let mut host = Secure::host("CODE", random_key());
    let mut answered = 0;
    for k in 0..20u64 {
        let j = Secure::joiner("CODE", a(1));
        let Side::Joiner(side) = &j.side else { unreachable!() };
        let JoinerState::Hello { hello, .. } = &side.state else {
            unreachable!()
        };
        if host.open(k, a(7), hello) == Inbound::Handshake {
            answered += 1;
        }
    }
    assert_eq!(answered, HELLO_BURST as u32);
    assert_eq!(host.stats().rate_limited, 20 - HELLO_BURST as u64);
}

#[test]
fn group_channels_agree_after_a_migration() {
    let group = random_key();
    let mut x = Secure::joiner("C", a(9));
    let mut y = Secure::joiner("C", a(9));
    let members = [a(1), a(2), a(3)];
    // What a joiner learns in its handshake: the host's group key.
    x.group = group;
    y.group = group;
    x.add_group_channels(a(1), &members);
    y.add_group_channels(a(2), &members);
    let d = x.seal(&a(2), b"frames").unwrap();
    assert_eq!(y.open(0, a(1), &d), Inbound::Data(b"frames".to_vec()));
    assert!(x.seal(&a(1), b"self").is_none());
}

#[test]
fn codes_are_generated_and_normalized() {
    let c = generate_code();
    assert_eq!(c.len(), CODE_LEN);
    assert!(c.bytes().all(|b| CODE_ALPHABET.contains(&b)));
    assert_eq!(normalize_code(" k7q-m3p ").as_deref(), Some("K7QM3P"));
    assert_eq!(normalize_code(" - "), None);
    assert_eq!(normalize_code(&"A".repeat(65)), None);
}
