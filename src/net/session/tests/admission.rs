//! Unit tests of admission and sealing (issue 15): address cookies, the ids a joiner and the
//! host check, kick, a code's sealed channels against an insider, the roster after a change, a
//! process restarted on its address; datagrams passed between sessions by hand.
//! May import: net::{messages, session, secure}, sim::race.

use super::*;

fn two_slot_host() -> Session {
    let setup = SetupDesc {
        track: "arena".into(),
        laps: 1,
        cars: vec![("coupe".into(), false); 3],
        start: crate::net::messages::StartRules::NONE,
    };
    Session::host(SessionConfig::default(), setup, Some(0))
}

fn decoded(out: &Output, to: SocketAddr) -> Vec<Packet> {
    out.send
        .iter()
        .filter(|(a, _)| *a == to)
        .filter_map(|(_, b)| Packet::decode(b).ok())
        .collect()
}

/// Issue 15, item 1: a copy of a real joiner's Join, sent from another address, took a player's
/// place, and the race waited for that phantom forever. Now an address gets nothing but a
/// cookie, smaller than its Join, until it echoes one; the copy's cookie is not its address's.
#[test]
fn regression_an_address_gets_only_a_cookie_until_it_proves_it_receives() {
    let mut host = two_slot_host();
    let first = join_with_cookie("ann", None, [0; crate::net::messages::COOKIE]);
    let out = host.poll(0, &[(addr(2), first.clone())]);
    assert_eq!(out.send.len(), 1, "only a cookie goes out");
    let (to, bytes) = &out.send[0];
    assert_eq!(*to, addr(2));
    assert!(
        bytes.len() < first.len(),
        "cookie {} bytes for a {}-byte Join",
        bytes.len(),
        first.len()
    );
    let reply = Packet::decode(bytes).unwrap();
    assert_eq!(reply.session, 7, "the cookie echoes the Join's id");
    let Message::Cookie(Cookie { cookie }) = reply.message else {
        panic!("{reply:?}")
    };
    assert!(
        host.lobby().len() == 1 && host.joined_players() == 0,
        "no state before the proof"
    );
    // The smallest Join there can be is still larger than a cookie.
    let tiny = Packet {
        session: 0,
        message: Message::Join(Join {
            program: String::new(),
            assets: 0,
            nick: "a".into(),
            car: "b".into(),
            spectate: false,
            rejoin: None,
            incarnation: 0,
            cookie: [0; crate::net::messages::COOKIE],
        }),
    };
    assert!(tiny.encode().unwrap().len() > bytes.len());
    // The real joiner echoes it and is welcomed with a slot.
    let real = join_with_cookie("ann", None, cookie);
    let out = host.poll(10, &[(addr(2), real.clone())]);
    assert_eq!(welcome_of(&out, addr(2)).map(|w| w.0), Some(Some(1)));
    // A copy of that Join from another address (a spoofed port or host) gets a cookie of its
    // own, no slot; the race does not wait for it.
    for phantom in [SocketAddr::from(([127, 0, 0, 2], 7001)), addr(9)] {
        let out = host.poll(20, &[(phantom, real.clone())]);
        let answers = decoded(&out, phantom);
        assert!(
            matches!(
                &answers[..],
                [Packet {
                    message: Message::Cookie(Cookie { .. }),
                    ..
                }]
            ),
            "{answers:?}"
        );
    }
    assert_eq!(host.joined_players(), 1);
    assert_eq!(host.stats().cookies_sent, 3);
    // A cookie is good for a while only: ten seconds or two later, it is refreshed.
    let out = host.poll(
        25_000,
        &[(addr(3), join_with_cookie("bob", None, cookie_of(&host, 0, addr(3))))],
    );
    assert!(matches!(
        &decoded(&out, addr(3))[..],
        [Packet {
            message: Message::Cookie(Cookie { .. }),
            ..
        }]
    ));
}

/// Issue 15, items 1 and 2: forged Joins from a thousand spoofed addresses cost the host less
/// than they bring (a cookie each at most, within its limits) and leave the room for the real
/// joiners: nothing is listed for them.
#[test]
fn forged_joins_from_a_thousand_addresses_are_not_amplified_and_list_nobody() {
    let mut host = two_slot_host();
    let mut received = 0usize;
    let mut sent_to_spoofed = 0usize;
    for k in 0..1000u32 {
        let from = SocketAddr::from(([10, 1, (k >> 8) as u8, k as u8], 4000 + (k % 7) as u16));
        let join = join_with_cookie("eve", None, [k as u8; crate::net::messages::COOKIE]);
        received += join.len();
        let out = host.poll(u64::from(k), &[(from, join)]);
        sent_to_spoofed += out.send.iter().map(|(_, b)| b.len()).sum::<usize>();
    }
    assert!(
        sent_to_spoofed <= received,
        "sent {sent_to_spoofed} bytes for {received}"
    );
    assert_eq!(host.lobby().len(), 1, "a spoofed address was listed");
    // The real joiners still get in.
    for (n, nick) in [(2u8, "ann"), (3, "bob")] {
        let out = host.poll(1500, &[(addr(n), join_packet(&host, 1500, addr(n), nick, None))]);
        assert!(
            welcome_of(&out, addr(n)).is_some_and(|w| w.0.is_some()),
            "{nick} was not let in"
        );
    }
    assert_eq!(host.joined_players(), 2);
}

/// Issue 15, item 5: without a join code a joiner believed a Welcome, Refuse or Roster from
/// anyone sending from the host's address. Now an answer to its Join must echo its own id, and
/// after the Welcome only packets with the id the host gave it count.
#[test]
fn regression_a_joiner_believes_only_answers_to_its_own_join_and_then_its_own_id() {
    let host = addr(1);
    let mut joiner = Session::join(SessionConfig::default(), host, "ann", "coupe", false);
    let mine = incarnation_of(&joiner);
    let forged = |session: u32, message: Message| Packet { session, message }.encode().unwrap();
    let welcome = |conn| {
        Message::Welcome(Welcome {
            slot: Some(1),
            token: 9,
            session: 50,
            conn,
        })
    };
    let out = joiner.poll(
        0,
        &[
            (
                host,
                forged(
                    mine ^ 1,
                    Message::Refuse(Refuse {
                        reason: "go away".into(),
                    }),
                ),
            ),
            (host, forged(0, Message::Cookie(Cookie { cookie: [1; 16] }))),
            (host, forged(mine.wrapping_add(1), welcome(66))),
        ],
    );
    assert!(out.events.is_empty(), "{:?}", out.events);
    assert!(joiner.ticket().is_none(), "a forged Welcome was taken");
    // Its own Join's answer counts.
    joiner.poll(10, &[(host, forged(mine, welcome(66)))]);
    assert_eq!(joiner.ticket(), Some((1, 9)));
    // A Roster or Kicked with the session id (any member knows it) is not the host's word to
    // us; with our own id it is.
    let roster = Message::Roster(Roster {
        race: 0,
        members: vec![RosterMember {
            addr: addr(2),
            slot: Some(1),
            token_digest: 0,
            pair_id: 0,
        }],
        you: 0,
        host_slot: Some(0),
    });
    let out = joiner.poll(20, &[(host, forged(50, roster)), (host, forged(50, Message::Kicked))]);
    assert!(out.events.is_empty());
    assert_eq!(joiner.stats().packets_rejected, 5);
    let out = joiner.poll(30, &[(host, forged(66, Message::Kicked))]);
    assert!(
        matches!(&out.events[..], [Event::Refused(RefuseReason::Removed)]),
        "{:?}",
        out.events
    );
    assert!(joiner.poll(40, &[]).send.is_empty(), "a removed joiner still sends");
}

/// Issue 15: the host can remove a peer; it is told so, its lobby slot is free, and it cannot
/// come back from that address. A host's `deny` list refuses at the door.
#[test]
fn the_host_kicks_a_peer_and_it_stays_out() {
    let mut host = two_slot_host();
    let out = host.poll(0, &[(addr(2), join_packet(&host, 0, addr(2), "ann", None))]);
    let conn = welcome_conn(&out, addr(2)).unwrap();
    host.poll(5, &[(addr(3), join_packet(&host, 5, addr(3), "bob", None))]);
    assert_eq!(host.joined_players(), 2);
    assert_eq!(host.as_host().unwrap().kick(&KickTarget::Nick("ann".into())), 1);
    let out = host.poll(10, &[]);
    assert!(decoded(&out, addr(2))
        .iter()
        .any(|p| p.message == Message::Kicked && p.session == conn));
    assert_eq!(host.joined_players(), 1);
    assert!(host.lobby().iter().all(|e| e.nick != "ann"));
    // Back from the same address (another port) with a new process: refused.
    let back = SocketAddr::from(([127, 0, 0, 2], 7002));
    let out = host.poll(20, &[(back, join_packet(&host, 20, back, "ann2", None))]);
    assert!(decoded(&out, back)
        .iter()
        .any(|p| matches!(&p.message, Message::Refuse(Refuse { reason }) if reason.contains("removed"))));
    // Her slot went to the next joiner.
    let out = host.poll(30, &[(addr(4), join_packet(&host, 30, addr(4), "cy", None))]);
    assert_eq!(welcome_of(&out, addr(4)).map(|w| w.0), Some(Some(1)));
    // Denied by nick before arriving.
    host.as_host().unwrap().deny(KickTarget::parse("mallory"));
    let out = host.poll(40, &[(addr(5), join_packet(&host, 40, addr(5), "mallory", None))]);
    assert!(welcome_of(&out, addr(5)).is_none());
    assert_eq!(
        host.as_host().unwrap().kick(&KickTarget::parse("slot:2")),
        1,
        "bob by slot"
    );
    assert_eq!(host.stats().kicked, 2);
    assert_eq!(
        KickTarget::parse("10.0.0.1"),
        KickTarget::Ip("10.0.0.1".parse().unwrap())
    );
}

/// Sessions passing datagrams by hand, every 10 ms, with a look at each datagram on the wire.
fn pump(
    ends: &mut [(SocketAddr, Session)],
    from_ms: u64,
    to_ms: u64,
    mut tap: impl FnMut(SocketAddr, SocketAddr, &[u8]),
) {
    let mut inboxes: Vec<Vec<(SocketAddr, Vec<u8>)>> = vec![Vec::new(); ends.len()];
    for now in (from_ms..to_ms).step_by(10) {
        let mut next: Vec<Vec<(SocketAddr, Vec<u8>)>> = vec![Vec::new(); ends.len()];
        for (i, (me, s)) in ends.iter_mut().enumerate() {
            let out = s.poll(now, &std::mem::take(&mut inboxes[i]));
            for (to, bytes) in out.send {
                tap(*me, to, &bytes);
                if let Some(j) = ends_index(to) {
                    next[j].push((*me, bytes));
                }
            }
        }
        inboxes = next;
    }
}

/// Index of an address in the coded tests' endpoints (127.0.0.1..=4).
fn ends_index(a: SocketAddr) -> Option<usize> {
    match a.ip() {
        std::net::IpAddr::V4(v4) if v4.octets()[..3] == [127, 0, 0] && (1..=4).contains(&v4.octets()[3]) => {
            Some(v4.octets()[3] as usize - 1)
        }
        _ => None,
    }
}

/// Issue 15, item 4: with a join code the packets were MACed but readable, so the slot token
/// in a Welcome could be sniffed and used to take another player's slot; and the keys between
/// members came from one group key, so any member could forge another's traffic. Now every
/// datagram is encrypted, each member's channel is its own, and pairs have their own keys.
#[test]
fn regression_with_a_code_no_member_can_read_or_forge_anothers_traffic() {
    let code = "K7QM3P";
    let config = SessionConfig {
        join_code: Some(code.into()),
        session_id: 99,
        ..SessionConfig::default()
    };
    let setup = SetupDesc {
        track: "arena".into(),
        laps: 1,
        cars: vec![("coupe".into(), false); 4],
        start: crate::net::messages::StartRules::NONE,
    };
    let mut ends = vec![(addr(1), Session::host(config.clone(), setup, Some(0)))];
    for (n, nick) in [(2u8, "ann"), (3, "bob"), (4, "cy")] {
        ends.push((addr(n), Session::join(config.clone(), addr(1), nick, "coupe", false)));
    }
    let mut wire: Vec<(SocketAddr, SocketAddr, Vec<u8>)> = Vec::new();
    pump(&mut ends, 0, 3000, |from, to, bytes| {
        wire.push((from, to, bytes.to_vec()))
    });
    let tickets: Vec<(u8, u64)> = ends[1..].iter().map(|(_, s)| s.ticket().expect("welcomed")).collect();
    assert_eq!(ends[0].1.joined_players(), 3);
    // Nothing on the wire shows a token, a nick or a plain packet.
    for (from, to, bytes) in &wire {
        assert_eq!(&bytes[..2], b"LS", "{from} -> {to}: a plain datagram");
        for (_, token) in &tickets {
            assert!(
                !bytes.windows(8).any(|w| w == token.to_le_bytes()),
                "a token on the wire"
            );
        }
        assert!(
            !bytes.windows(3).any(|w| w == b"ann" || w == b"bob"),
            "a nick on the wire"
        );
    }
    let stats = |ends: &[(SocketAddr, Session)], i: usize| ends[i].1.stats().auth.clone();
    // Bob (an insider) forges Ann's inputs to the host: sealed with his own channel, they do
    // not open as Ann's.
    let inputs = Packet {
        session: 99,
        message: Message::Inputs(Inputs {
            race: 0,
            first_tick: 0,
            inputs: CodedInputs::encode(&[[255, 255, 0, 0]]).unwrap(),
            frames_below: 0,
        }),
    }
    .encode()
    .unwrap();
    let bob = ends[2].1.shared.secure.as_mut().unwrap();
    let as_ann = bob.seal(&addr(1), &inputs).unwrap();
    // And a candidacy towards Ann, as if from Cy: his key with Ann is not Cy's.
    let migrate = Packet {
        session: 99,
        message: Message::Migrate(Migrate {
            race: 0,
            slot: Some(3),
            in_sync: true,
            tick: 10,
        }),
    }
    .encode()
    .unwrap();
    assert!(bob.has_channel(&addr(2)), "Bob has no pairwise channel to Ann");
    let as_cy = bob.seal(&addr(2), &migrate).unwrap();
    let (host_bad, ann_bad) = (stats(&ends, 0).bad_mac, stats(&ends, 1).bad_mac);
    ends[0].1.poll(3000, &[(addr(2), as_ann)]);
    ends[1].1.poll(3000, &[(addr(4), as_cy)]);
    assert_eq!(
        stats(&ends, 0).bad_mac,
        host_bad + 1,
        "the host opened Bob's forgery as Ann's"
    );
    assert_eq!(stats(&ends, 1).bad_mac, ann_bad + 1, "Ann opened Bob's forgery as Cy's");
    // Cy's real pairwise channel to Ann works.
    let cy = ends[3].1.shared.secure.as_mut().unwrap();
    let real = cy.seal(&addr(2), &migrate).unwrap();
    assert!(matches!(
        ends[1].1.shared.secure.as_mut().unwrap().open(3000, addr(4), &real),
        Inbound::Data(_)
    ));
    // Spoofed plain packets (a Leave, a version REFUSE) from Ann's or the host's address do nothing.
    let leave = Packet {
        session: 99,
        message: Message::Leave,
    }
    .encode()
    .unwrap();
    let mut refuse = b"LR\x05\0\0\0\0REFUSE:go away".to_vec();
    refuse[3..7].copy_from_slice(&incarnation_of(&ends[1].1).to_le_bytes());
    ends[0].1.poll(3010, &[(addr(2), leave)]);
    let out = ends[1].1.poll(3010, &[(addr(1), refuse)]);
    assert!(out.events.is_empty());
    assert_eq!(ends[0].1.joined_players(), 3);
}

/// Found by the 1200-seed scenario sweep once the cookie moved the joins: the first Roster
/// overtook the Welcome (jitter), was dropped (not welcomed yet), and the next came a second
/// later; the host vanished in between and the joiner, without an electorate, stopped. Now the
/// roster goes out every 200 ms for 2 s after a change.
#[test]
fn regression_a_roster_that_overtakes_the_welcome_is_sent_again_soon() {
    let mut host = two_slot_host();
    let mut joiner = Session::join(SessionConfig::default(), addr(1), "ann", "coupe", false);
    let has_roster = |j: &Session| matches!(&j.role, Role::Joiner(p) if p.me.is_some());
    let mut to_host = joiner.poll(0, &[]).send;
    let mut first_roster_dropped = false;
    for now in (10..400u64).step_by(10) {
        let inbound: Vec<_> = to_host.drain(..).map(|(_, b)| (addr(2), b)).collect();
        let mut out = host.poll(now, &inbound).send;
        // Deliver the host's datagrams in reverse: a Roster before the Welcome it follows.
        out.reverse();
        let before = joiner.stats().packets_rejected;
        let answer = joiner.poll(now, &out.into_iter().map(|(_, b)| (addr(1), b)).collect::<Vec<_>>());
        first_roster_dropped |= joiner.stats().packets_rejected > before && joiner.ticket().is_some();
        to_host = answer.send;
        if has_roster(&joiner) {
            break;
        }
    }
    assert!(
        first_roster_dropped,
        "the test did not make a Roster overtake the Welcome"
    );
    assert!(has_roster(&joiner), "no roster within 400 ms of joining");
}

/// Found by scenario seed 154 (it failed one run in two: the outcome hung on which datagram
/// came first). A joiner process restarted on the same address makes a new handshake, which
/// replaces its channel at the host; host data sealed with the new keys ended the new
/// process's handshake; then its Join (another incarnation) made the host forget the old
/// peer, and with it the new channel: the new process could never be heard again.
#[test]
fn regression_a_process_restarted_on_the_same_address_keeps_its_new_channel() {
    let config = SessionConfig {
        join_code: Some("K7QM3P".into()),
        ..SessionConfig::default()
    };
    let setup = SetupDesc {
        track: "arena".into(),
        laps: 1,
        cars: vec![("coupe".into(), false); 3],
        start: crate::net::messages::StartRules::NONE,
    };
    let mut ends = vec![
        (addr(1), Session::host(config.clone(), setup, Some(0))),
        (addr(2), Session::join(config.clone(), addr(1), "ann", "coupe", false)),
    ];
    pump(&mut ends, 0, 2000, |_, _, _| {});
    assert!(ends[1].1.ticket().is_some());
    // The process dies and a new one starts on the same address.
    ends[1].1 = Session::join(config, addr(1), "ann", "coupe", false);
    let handshakes = ends[0].1.stats().auth.handshakes_completed;
    let mut poked = false;
    let mut inboxes: Vec<Vec<(SocketAddr, Vec<u8>)>> = vec![Vec::new(), Vec::new()];
    for now in (2000..8000u64).step_by(10) {
        let mut next = vec![Vec::new(), Vec::new()];
        for i in 0..2 {
            let me = ends[i].0;
            let out = ends[i].1.poll(now, &std::mem::take(&mut inboxes[i]));
            for (to, bytes) in out.send {
                next[ends_index(to).unwrap()].push((me, bytes));
            }
            // The moment the host holds the new keys, it has something to tell the old peer
            // entry at that address (a lobby change): sealed with the new keys.
            if i == 0 && !poked && ends[0].1.stats().auth.handshakes_completed > handshakes {
                poked = true;
                ends[0]
                    .1
                    .as_host()
                    .unwrap()
                    .set_race_type(RaceType::Tournament { races: 2 });
            }
        }
        inboxes = next;
    }
    assert!(poked);
    assert!(ends[1].1.ticket().is_some(), "the restarted process was never welcomed");
    assert_eq!(ends[0].1.joined_players(), 1);
}

/// Issue 41, item 7: a joiner without the code that a host asks for heard nothing and gave up
/// after ten seconds ("no answer"); now the host tells it, in a plain refusal no larger than
/// its Join, at most once a second per address.
#[test]
fn regression_a_joiner_without_the_code_is_told_it_needs_one() {
    let coded = SessionConfig {
        join_code: Some("K7QM3P".into()),
        ..SessionConfig::default()
    };
    let setup = SetupDesc {
        track: "arena".into(),
        laps: 1,
        cars: vec![("coupe".into(), false); 2],
        start: crate::net::messages::StartRules::NONE,
    };
    let mut host = Session::host(coded, setup, Some(0));
    let mut joiner = Session::join(SessionConfig::default(), addr(1), "ann", "coupe", false);
    let (mut to_host, mut to_joiner) = (Vec::new(), Vec::new());
    let (mut asked, mut answered, mut events) = (Vec::new(), Vec::new(), Vec::new());
    for now in (0..3000).step_by(10) {
        let out = joiner.poll(now, &std::mem::take(&mut to_joiner));
        events.extend(out.events);
        for (_, bytes) in out.send {
            asked.push(bytes.len());
            to_host.push((addr(2), bytes));
        }
        for (_, bytes) in host.poll(now, &std::mem::take(&mut to_host)).send {
            answered.push(bytes.len());
            to_joiner.push((addr(1), bytes));
        }
    }
    let told = events
        .iter()
        .any(|e| matches!(e, Event::Refused(RefuseReason::Host(r)) if r.contains("join code")));
    assert!(told, "the joiner was not told it needs a code: {events:?}");
    assert!(
        !answered.is_empty() && answered.len() <= 3,
        "{} answers in 3 s",
        answered.len()
    );
    let smallest_ask = asked.iter().min().unwrap();
    assert!(
        answered.iter().all(|a| a <= smallest_ask),
        "answers {answered:?} to Joins of {asked:?}"
    );
}

/// Issue 41, item 7: a kicked member whose one `Kicked` was lost raced on alone until its host
/// timeout (30 s in a race). Now its next packets are answered with another, a few a second.
#[test]
fn regression_a_kicked_member_whose_kicked_was_lost_is_told_again() {
    let mut host = two_slot_host();
    let mut ann = Session::join(SessionConfig::default(), addr(1), "ann", "coupe", false);
    let (mut to_host, mut to_ann) = (Vec::new(), Vec::new());
    let mut told_at = None;
    let mut kicked_at = None;
    for now in (0..4000).step_by(10) {
        let out = ann.poll(now, &std::mem::take(&mut to_ann));
        if out
            .events
            .iter()
            .any(|e| matches!(e, Event::Refused(RefuseReason::Removed)))
        {
            told_at = Some(now);
            break;
        }
        to_host.extend(out.send.into_iter().map(|(_, b)| (addr(2), b)));
        if now == 1500 {
            assert_eq!(host.as_host().unwrap().kick(&KickTarget::Nick("ann".into())), 1);
            kicked_at = Some(now);
        }
        let out = host.poll(now, &std::mem::take(&mut to_host));
        // The poll that sends the first Kicked loses everything it sends to ann.
        if kicked_at != Some(now) {
            to_ann.extend(
                out.send
                    .into_iter()
                    .filter(|(to, _)| *to == addr(2))
                    .map(|(_, b)| (addr(1), b)),
            );
        }
    }
    assert!(ann.ticket().is_some() || told_at.is_some(), "ann was welcomed");
    let told = told_at.expect("ann was never told it was removed");
    assert!(told - 1500 <= 1000, "told {} ms after the kick", told - 1500);
}
