//! Unit tests of the session: datagrams passed between sessions by hand.
//! May import: net::{messages, session}, sim::input.

use super::*;

fn addr(n: u8) -> SocketAddr {
    SocketAddr::from(([127, 0, 0, n], 7000))
}

#[test]
fn another_protocol_version_gets_a_refusal_it_can_read() {
    let setup = SetupDesc {
        track: "arena".into(),
        laps: 1,
        cars: vec![("coupe".into(), false); 2],
    };
    let mut host = Session::host(SessionConfig::default(), setup, Some(0));
    let mut future_join = Packet {
        session: 0,
        message: Message::Join {
            program: "9.0".into(),
            assets: 0,
            nick: "neo".into(),
            car: "coupe".into(),
            spectate: false,
            rejoin: None,
        },
    }
    .encode()
    .unwrap();
    future_join[2] = PROTOCOL_VERSION + 1;
    let out = host.poll(0, &[(addr(2), future_join.clone())]);
    assert_eq!(out.send.len(), 1);
    let reply = &out.send[0].1;
    assert!(reply[HEADER_LEN..].starts_with(b"REFUSE:protocol version differs"));
    // Rate limited: a second try within a second gets nothing.
    assert!(host.poll(10, &[(addr(2), future_join)]).send.is_empty());
    // A peer whose host speaks another version shows the host's refusal.
    let mut peer = Session::join(SessionConfig::default(), addr(1), "neo", "coupe", false);
    let mut refusal = reply.clone();
    refusal[2] = PROTOCOL_VERSION + 1;
    let out = peer.poll(0, &[(addr(1), refusal)]);
    assert!(
        matches!(&out.events[..], [Event::Refused(RefuseReason::Host(reason))] if reason.contains("protocol version"))
    );
}

fn join_packet(nick: &str, rejoin: Option<(u8, u64)>) -> Vec<u8> {
    Packet {
        session: 0,
        message: Message::Join {
            program: SessionConfig::default().program,
            assets: 0,
            nick: nick.into(),
            car: "coupe".into(),
            spectate: false,
            rejoin,
        },
    }
    .encode()
    .unwrap()
}

fn welcome_of(out: &Output, to: SocketAddr) -> Option<(Option<u8>, u64)> {
    out.send
        .iter()
        .filter(|(a, _)| *a == to)
        .find_map(|(_, b)| match Packet::decode(b).ok()?.message {
            Message::Welcome { slot, token } => Some((slot, token)),
            _ => None,
        })
}

#[test]
fn only_the_token_takes_a_slot_back() {
    let setup = SetupDesc {
        track: "arena".into(),
        laps: 1,
        cars: vec![("coupe".into(), false); 3],
    };
    let mut host = Session::host(SessionConfig::default(), setup, Some(0));
    let out = host.poll(0, &[(addr(2), join_packet("ann", None))]);
    let (slot, token) = welcome_of(&out, addr(2)).unwrap();
    assert_eq!(slot, Some(1));
    assert_ne!(token, 0);
    host.start(10);
    host.poll(20, &[]);
    // Someone else asking for slot 1, with a guessed token, is refused.
    let out = host.poll(30, &[(addr(9), join_packet("eve", Some((1, token ^ 1))))]);
    assert!(welcome_of(&out, addr(9)).is_none());
    assert!(out
        .send
        .iter()
        .any(|(a, b)| *a == addr(9) && matches!(Packet::decode(b).unwrap().message, Message::Refuse { .. })));
    // The player, restarted on a new port, gets it back with its token.
    let out = host.poll(40, &[(addr(3), join_packet("ann", Some((1, token))))]);
    assert_eq!(welcome_of(&out, addr(3)), Some((Some(1), token)));
    assert_eq!(host.stats().rejoins, 1);
    assert_eq!(host.joined_players(), 1, "the slot moved, it was not duplicated");
}

#[test]
fn a_flood_of_joins_is_capped_per_second() {
    let setup = SetupDesc {
        track: "arena".into(),
        laps: 1,
        cars: vec![("coupe".into(), false); 2],
    };
    let mut host = Session::host(SessionConfig::default(), setup, Some(0));
    let flood: Vec<(SocketAddr, Vec<u8>)> = (0..200u16)
        .map(|i| {
            (
                SocketAddr::from(([10, 9, (i >> 8) as u8, i as u8], 5000)),
                join_packet("bot", None),
            )
        })
        .collect();
    let out = host.poll(0, &flood);
    let welcomed = out
        .send
        .iter()
        .filter(|(_, b)| matches!(Packet::decode(b).unwrap().message, Message::Welcome { .. }))
        .count();
    assert_eq!(welcomed, JOINS_PER_S as usize);
    assert_eq!(host.stats().packets_rejected, 200 - JOINS_PER_S as u64);
}

#[test]
fn a_forged_late_join_gets_no_snapshot() {
    let setup = SetupDesc {
        track: "arena".into(),
        laps: 1,
        cars: vec![("coupe".into(), false); 2],
    };
    let mut host = Session::host(SessionConfig::default(), setup, Some(0));
    host.start(0);
    host.poll(1000, &[]);
    host.store_snapshot(30, &[7u8; 20_000]);
    let join = Packet {
        session: 0,
        message: Message::Join {
            program: SessionConfig::default().program,
            assets: 0,
            nick: "spoof".into(),
            car: "coupe".into(),
            spectate: true,
            rejoin: None,
        },
    }
    .encode()
    .unwrap();
    let mut sent = 0usize;
    for (k, now) in (1001..3000u64).step_by(50).enumerate() {
        let inbound = if k == 0 {
            vec![(addr(9), join.clone())]
        } else {
            Vec::new()
        };
        let out = host.poll(now, &inbound);
        for (to, bytes) in out.send {
            if to == addr(9) {
                sent += bytes.len();
                let p = Packet::decode(&bytes).unwrap();
                assert!(
                    !matches!(p.message, Message::SnapshotChunk { .. } | Message::Frames { .. }),
                    "{:?}",
                    p.message
                );
            }
        }
    }
    // Only a Welcome and Start retries, far smaller than the 20 kB snapshot.
    assert!(sent < 4000, "{sent} bytes to an address that never answered");
}
