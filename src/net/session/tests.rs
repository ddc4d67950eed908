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
    host.as_host().expect("a host").start(10);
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
    host.as_host().expect("a host").start(0);
    host.poll(1000, &[]);
    host.store_snapshot(Tick(30), &[7u8; 20_000]);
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

/// A stand-in for the sim that only the frames drive: both sides of a correct lockstep reach
/// the same value at every tick.
#[derive(Default)]
struct FakeSim {
    tick: u32,
    state: u64,
}

impl FakeSim {
    fn step(&mut self, inputs: &FrameInputs) {
        let bytes: Vec<u8> = inputs.inputs.iter().flat_map(|i| i.encode()).collect();
        self.state = hash_bytes(&[self.state.to_le_bytes().as_slice(), &bytes].concat());
        self.tick += 1;
    }
}

/// Carries out one peer's requests on its fake sim; `corrupt_at` flips a bit of its state once,
/// when it reaches that tick (a desync only a snapshot repairs).
fn carry_out(session: &mut Session, sim: &mut FakeSim, out: &Output, slot: u8, corrupt_at: &mut Option<u32>) {
    for r in &out.requests {
        match r {
            Request::StartRace { .. } => *sim = FakeSim::default(),
            Request::SampleInput { tick } => {
                let input = PlayerInput {
                    steer: ((tick.0 % 50) as i8) - 25,
                    throttle: 200 + slot,
                    brake: 0,
                    buttons: 0,
                };
                session.set_local_input(*tick, input);
            }
            Request::AdvanceTick {
                inputs,
                report_hash,
                snapshot,
                ..
            } => {
                sim.step(inputs);
                if corrupt_at.is_some_and(|t| t == sim.tick) {
                    sim.state ^= 1;
                    *corrupt_at = None;
                }
                if *report_hash {
                    session.report_hash(Tick(sim.tick), sim.state);
                }
                if *snapshot {
                    let mut bytes = sim.tick.to_le_bytes().to_vec();
                    bytes.extend_from_slice(&sim.state.to_le_bytes());
                    session.store_snapshot(Tick(sim.tick), &bytes);
                }
            }
            Request::LoadSnapshot { tick, bytes } => {
                assert_eq!(bytes.len(), 12, "the snapshot the host stored");
                sim.tick = tick.0;
                sim.state = u64::from_le_bytes(bytes[4..12].try_into().unwrap());
            }
            Request::StoreSnapshot { .. } => {}
        }
    }
}

#[test]
fn a_host_and_a_joiner_race_on_datagrams_passed_by_hand() {
    let setup = SetupDesc {
        track: "arena".into(),
        laps: 1,
        cars: vec![("coupe".into(), false); 2],
    };
    let config = SessionConfig {
        hash_every: 10,
        ..SessionConfig::default()
    };
    let (host_addr, joiner_addr) = (addr(1), addr(2));
    let mut host = Session::host(config.clone(), setup, Some(0));
    let mut joiner = Session::join(config, host_addr, "neo", "coupe", false);
    let (mut host_sim, mut joiner_sim) = (FakeSim::default(), FakeSim::default());
    let mut to_host: Vec<(SocketAddr, Vec<u8>)> = Vec::new();
    let mut to_joiner: Vec<(SocketAddr, Vec<u8>)> = Vec::new();
    let mut started = false;
    let mut host_states = std::collections::BTreeMap::new();
    // The joiner's state goes wrong at tick 305; only the host's snapshot can repair it.
    let mut corrupt_at = Some(305);
    for now in 0..12_000u64 {
        let out = host.poll(now, &std::mem::take(&mut to_host));
        carry_out(&mut host, &mut host_sim, &out, 0, &mut None);
        host_states.insert(host_sim.tick, host_sim.state);
        to_joiner.extend(
            out.send
                .into_iter()
                .filter(|(to, _)| *to == joiner_addr)
                .map(|(_, b)| (host_addr, b)),
        );
        let out = joiner.poll(now, &std::mem::take(&mut to_joiner));
        carry_out(&mut joiner, &mut joiner_sim, &out, 1, &mut corrupt_at);
        to_host.extend(
            out.send
                .into_iter()
                .filter(|(to, _)| *to == host_addr)
                .map(|(_, b)| (joiner_addr, b)),
        );
        if !started && host.joined_players() == 1 {
            host.as_host().expect("the host's session").start(now);
            started = true;
        }
        if host_sim.tick >= 600
            && joiner_sim.tick >= 600
            && host_states.get(&joiner_sim.tick) == Some(&joiner_sim.state)
        {
            break;
        }
    }
    assert!(started, "the joiner was admitted");
    assert!(
        joiner_sim.tick >= 600 && host_sim.tick >= 600,
        "both raced on: {} {}",
        host_sim.tick,
        joiner_sim.tick
    );
    // The desync was found and repaired by a snapshot: both agree at the same tick again.
    assert!(corrupt_at.is_none(), "the joiner reached the corrupted tick");
    assert!(joiner.stats().desyncs_detected >= 1, "{:?}", joiner.stats());
    assert!(host.stats().resyncs >= 1, "{:?}", host.stats());
    // After the repair the joiner's state is the host's at the same tick, and it keeps up.
    assert_eq!(host_states.get(&joiner_sim.tick), Some(&joiner_sim.state));
    assert!(
        host_sim.tick.abs_diff(joiner_sim.tick) <= 30,
        "{} vs {}",
        host_sim.tick,
        joiner_sim.tick
    );
    // A joiner's session has no host operations.
    assert!(joiner.as_host().is_none());
}
