//! Unit tests of the session: datagrams passed between sessions by hand.
//! May import: net::{messages, session}, sim::{input, hash, time}.

use super::*;

mod admission;

fn addr(n: u8) -> SocketAddr {
    SocketAddr::from(([127, 0, 0, n], 7000))
}

/// One lap of the arena, `cars` player slots of coupes, no countdown.
fn arena_desc(cars: usize) -> SetupDesc {
    SetupDesc {
        track: "arena".into(),
        laps: 1,
        cars: vec![("coupe".into(), false); cars],
        start: crate::net::messages::StartRules::NONE,
    }
}

#[test]
fn another_protocol_version_gets_a_refusal_it_can_read() {
    let setup = arena_desc(2);
    let mut host = Session::host(SessionConfig::default(), setup, Some(0));
    let mut future_join = join_with_cookie("neo", None, [0; crate::net::messages::COOKIE]);
    future_join[2] = PROTOCOL_VERSION + 1;
    future_join[3..HEADER_LEN].copy_from_slice(&0x1234_5678u32.to_le_bytes());
    let out = host.poll(0, &[(addr(2), future_join.clone())]);
    assert_eq!(out.send.len(), 1);
    let reply = &out.send[0].1;
    assert!(
        reply[HEADER_LEN..].starts_with(b"REFUSE:protocol "),
        "{:?}",
        String::from_utf8_lossy(reply)
    );
    assert!(
        reply.len() <= future_join.len(),
        "the refusal is larger than what it answers"
    );
    assert_eq!(
        reply[3..HEADER_LEN],
        0x1234_5678u32.to_le_bytes(),
        "it echoes the joiner's id"
    );
    // Rate limited per address, whatever the port: a burst of two, then one per 500 ms.
    assert_eq!(host.poll(10, &[(addr(2), future_join.clone())]).send.len(), 1);
    let other_port = SocketAddr::from(([127, 0, 0, 2], 7001));
    assert!(host.poll(20, &[(other_port, future_join.clone())]).send.is_empty());
    assert_eq!(host.poll(520, &[(other_port, future_join.clone())]).send.len(), 1);
    // A datagram too short to answer in kind gets nothing at all.
    assert!(host
        .poll(2000, &[(addr(3), future_join[..12].to_vec())])
        .send
        .is_empty());
    // A peer whose host speaks another version shows the host's refusal, if it answers its Join.
    let mut peer = Session::join(SessionConfig::default(), addr(1), "neo", "coupe", false);
    let mut refusal = reply.clone();
    refusal[2] = PROTOCOL_VERSION + 1;
    let out = peer.poll(0, &[(addr(1), refusal.clone())]);
    assert!(out.events.is_empty(), "a refusal of someone else's Join was believed");
    refusal[3..HEADER_LEN].copy_from_slice(&incarnation_of(&peer).to_le_bytes());
    let out = peer.poll(0, &[(addr(1), refusal)]);
    assert!(
        matches!(&out.events[..], [Event::Refused(RefuseReason::Host(reason))] if reason.contains("protocol")),
        "{:?}",
        out.events
    );
}

/// A Join to `host` from `from` at `now` that echoes the host's cookie (what a real joiner sends
/// after its first try).
fn join_packet(host: &Session, now: u64, from: SocketAddr, nick: &str, rejoin: Option<(u8, u64)>) -> Vec<u8> {
    join_with_cookie(nick, rejoin, cookie_of(host, now, from))
}

fn cookie_of(host: &Session, now: u64, from: SocketAddr) -> [u8; crate::net::messages::COOKIE] {
    match &host.role {
        Role::Host(h) => h.cookies.issue(now, &from),
        Role::Joiner(_) => panic!("not a host"),
    }
}

fn join_with_cookie(nick: &str, rejoin: Option<(u8, u64)>, cookie: [u8; crate::net::messages::COOKIE]) -> Vec<u8> {
    Packet {
        session: 7,
        message: Message::Join(Join {
            program: SessionConfig::default().program,
            assets: 0,
            nick: nick.into(),
            car: "coupe".into(),
            spectate: false,
            rejoin,
            incarnation: 7,
            cookie,
        }),
    }
    .encode()
    .unwrap()
}

fn welcome_conn(out: &Output, to: SocketAddr) -> Option<u32> {
    out.send
        .iter()
        .filter(|(a, _)| *a == to)
        .find_map(|(_, b)| match Packet::decode(b).ok()?.message {
            Message::Welcome(Welcome { conn, .. }) => Some(conn),
            _ => None,
        })
}

fn incarnation_of(joiner: &Session) -> u32 {
    match &joiner.role {
        Role::Joiner(p) => p.incarnation,
        Role::Host(_) => panic!("not a joiner"),
    }
}

fn welcome_of(out: &Output, to: SocketAddr) -> Option<(Option<u8>, u64)> {
    out.send
        .iter()
        .filter(|(a, _)| *a == to)
        .find_map(|(_, b)| match Packet::decode(b).ok()?.message {
            Message::Welcome(Welcome { slot, token, .. }) => Some((slot, token)),
            _ => None,
        })
}

#[test]
fn only_the_token_takes_a_slot_back() {
    let setup = arena_desc(3);
    let mut host = Session::host(SessionConfig::default(), setup, Some(0));
    let out = host.poll(0, &[(addr(2), join_packet(&host, 0, addr(2), "ann", None))]);
    let (slot, token) = welcome_of(&out, addr(2)).unwrap();
    assert_eq!(slot, Some(1));
    assert_ne!(token, 0);
    host.as_host().expect("a host").start(10);
    host.poll(20, &[]);
    // Someone else asking for slot 1, with a guessed token, is refused.
    let out = host.poll(
        30,
        &[(addr(9), join_packet(&host, 30, addr(9), "eve", Some((1, token ^ 1))))],
    );
    assert!(welcome_of(&out, addr(9)).is_none());
    assert!(out
        .send
        .iter()
        .any(|(a, b)| *a == addr(9) && matches!(Packet::decode(b).unwrap().message, Message::Refuse(Refuse { .. }))));
    // The player, restarted on a new port, gets it back with its token.
    let out = host.poll(
        40,
        &[(addr(3), join_packet(&host, 40, addr(3), "ann", Some((1, token))))],
    );
    assert_eq!(welcome_of(&out, addr(3)), Some((Some(1), token)));
    assert_eq!(host.stats().rejoins, 1);
    assert_eq!(host.joined_players(), 1, "the slot moved, it was not duplicated");
}

#[test]
fn a_flood_of_joins_is_capped_per_second() {
    let setup = arena_desc(2);
    let mut host = Session::host(SessionConfig::default(), setup, Some(0));
    let flood: Vec<(SocketAddr, Vec<u8>)> = (0..200u16)
        .map(|i| {
            let from = SocketAddr::from(([10, 9, (i >> 8) as u8, i as u8], 5000));
            (from, join_packet(&host, 0, from, "bot", None))
        })
        .collect();
    let out = host.poll(0, &flood);
    let welcomed = out
        .send
        .iter()
        .filter(|(_, b)| matches!(Packet::decode(b).unwrap().message, Message::Welcome(Welcome { .. })))
        .count();
    assert_eq!(welcomed, JOINS_PER_S as usize);
    assert_eq!(host.stats().packets_rejected, 200 - JOINS_PER_S as u64);
}

#[test]
fn a_forged_late_join_gets_no_snapshot() {
    let setup = arena_desc(2);
    let mut host = Session::host(SessionConfig::default(), setup, Some(0));
    host.as_host().expect("a host").start(0);
    host.poll(1000, &[]);
    host.store_snapshot(Tick(30), &[7u8; 20_000]);
    let join = Packet {
        session: 7,
        message: Message::Join(Join {
            program: SessionConfig::default().program,
            assets: 0,
            nick: "spoof".into(),
            car: "coupe".into(),
            spectate: true,
            rejoin: None,
            incarnation: 7,
            cookie: cookie_of(&host, 1001, addr(9)),
        }),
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
                    !matches!(
                        p.message,
                        Message::SnapshotChunk(SnapshotChunk { .. }) | Message::Frames(Frames { .. })
                    ),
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
                session.report_tick_hash(Tick(sim.tick), sim.state.rotate_left(sim.tick % 64));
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

/// A host (slot 0) and one joiner (slot 1) of a race by hand, and where it got to.
struct HandRace {
    host: Session,
    joiner: Session,
    host_sim: FakeSim,
    joiner_sim: FakeSim,
    /// The host's state at every tick it reached.
    host_states: std::collections::BTreeMap<u32, u64>,
    started: bool,
    /// The joiner's corruption, still pending (`Some`) if it never reached that tick.
    corrupt_at: Option<u32>,
}

/// Races a host and one joiner of `cars` cars (the rest bots) on a virtual millisecond clock,
/// passing datagrams by hand, until both are past tick `until` on the same state (at most
/// 20 s). Datagrams to the joiner are lost while `now` is in `blackout`; the joiner's state is
/// corrupted once at tick `corrupt_at`.
fn race_by_hand(
    cars: usize,
    code: Option<&str>,
    until: u32,
    blackout: std::ops::Range<u64>,
    corrupt_at: Option<u32>,
) -> HandRace {
    let config = SessionConfig {
        deep_hash_every: 10,
        join_code: code.map(str::to_string),
        ..SessionConfig::default()
    };
    race_by_hand_with(config, cars, until, blackout, corrupt_at, true)
}

/// [`race_by_hand`] with a session config of one's own; `start` false keeps the race in the
/// lobby (the loop then ends at its time limit).
fn race_by_hand_with(
    config: SessionConfig,
    cars: usize,
    until: u32,
    blackout: std::ops::Range<u64>,
    corrupt_at: Option<u32>,
    start: bool,
) -> HandRace {
    let mut cars = vec![("coupe".to_string(), true); cars];
    cars[0].1 = false;
    cars[1].1 = false;
    let setup = SetupDesc {
        track: "arena".into(),
        laps: 1,
        cars,
        start: crate::net::messages::StartRules::NONE,
    };
    let (host_addr, joiner_addr) = (addr(1), addr(2));
    let mut r = HandRace {
        host: Session::host(config.clone(), setup, Some(0)),
        joiner: Session::join(config, host_addr, "neo", "coupe", false),
        host_sim: FakeSim::default(),
        joiner_sim: FakeSim::default(),
        host_states: std::collections::BTreeMap::new(),
        started: false,
        corrupt_at,
    };
    let mut to_host: Vec<(SocketAddr, Vec<u8>)> = Vec::new();
    let mut to_joiner: Vec<(SocketAddr, Vec<u8>)> = Vec::new();
    for now in 0..20_000u64 {
        let out = r.host.poll(now, &std::mem::take(&mut to_host));
        carry_out(&mut r.host, &mut r.host_sim, &out, 0, &mut None);
        r.host_states.insert(r.host_sim.tick, r.host_sim.state);
        if !blackout.contains(&now) {
            to_joiner.extend(
                out.send
                    .into_iter()
                    .filter(|(to, _)| *to == joiner_addr)
                    .map(|(_, b)| (host_addr, b)),
            );
        }
        let out = r.joiner.poll(now, &std::mem::take(&mut to_joiner));
        carry_out(&mut r.joiner, &mut r.joiner_sim, &out, 1, &mut r.corrupt_at);
        to_host.extend(
            out.send
                .into_iter()
                .filter(|(to, _)| *to == host_addr)
                .map(|(_, b)| (joiner_addr, b)),
        );
        if start && !r.started && r.host.joined_players() == 1 {
            r.host.as_host().expect("the host's session").start(now);
            r.started = true;
        }
        let agree = r.host_states.get(&r.joiner_sim.tick) == Some(&r.joiner_sim.state);
        if r.host_sim.tick >= until && r.joiner_sim.tick >= until && agree {
            break;
        }
    }
    r
}

impl HandRace {
    /// Both past `until`, on the host's state at the joiner's tick, the joiner close behind.
    fn assert_caught_up(&self, until: u32) {
        assert!(self.started, "the joiner was admitted");
        let (host, joiner) = (self.host_sim.tick, self.joiner_sim.tick);
        assert!(
            host >= until && joiner >= until,
            "both raced on: host {host}, joiner {joiner}"
        );
        assert_eq!(
            self.host_states.get(&joiner),
            Some(&self.joiner_sim.state),
            "same state at tick {joiner}"
        );
        assert!(
            host.abs_diff(joiner) <= 30,
            "the joiner keeps up: host {host}, joiner {joiner}"
        );
    }
}

#[test]
fn a_host_and_a_joiner_race_on_datagrams_passed_by_hand() {
    // The joiner's state goes wrong at tick 305; only the host's snapshot can repair it.
    let mut r = race_by_hand(2, None, 600, 0..0, Some(305));
    r.assert_caught_up(600);
    assert!(r.corrupt_at.is_none(), "the joiner reached the corrupted tick");
    assert!(r.joiner.stats().desyncs_detected >= 1, "{:?}", r.joiner.stats());
    assert!(r.host.stats().resyncs >= 1, "{:?}", r.host.stats());
    // A joiner's session has no host operations.
    assert!(r.joiner.as_host().is_none());
}

#[test]
fn regression_a_lagging_joiner_of_sixteen_slots_catches_up() {
    // 0.5 s without a datagram from the host: 30 frames to catch up, of 16 slots each (about
    // 66 bytes a frame), more than one datagram holds. The host must batch them to fit, with
    // and without a join code's channel overhead.
    for code in [None, Some("K7QM3P")] {
        let r = race_by_hand(16, code, 900, 3_000..3_500, None);
        r.assert_caught_up(900);
        assert_eq!(r.host.stats().oversized, 0, "code {code:?}: {:?}", r.host.stats());
    }
}

#[test]
fn regression_a_snapshot_in_the_lobby_is_not_loaded() {
    // A welcomed joiner whose race has not started takes no state from a snapshot chunk, even
    // a well-formed one from the host's address (spoofable on a LAN without a join code).
    let host = addr(1);
    let mut joiner = Session::join(SessionConfig::default(), host, "neo", "coupe", false);
    let welcome = Packet {
        session: incarnation_of(&joiner),
        message: Message::Welcome(Welcome {
            slot: Some(1),
            token: 5,
            session: 77,
            conn: 77,
        }),
    };
    joiner.poll(0, &[(host, welcome.encode().unwrap())]);
    let data = lz4_flex::compress_prepend_size(&[9u8; 64]);
    let chunk = Packet {
        session: 77,
        message: Message::SnapshotChunk(SnapshotChunk {
            tick: crate::net::messages::MAX_TICK,
            index: 0,
            count: 1,
            checksum: hash_bytes(&data),
            data,
        }),
    };
    let out = joiner.poll(10, &[(host, chunk.encode().unwrap())]);
    assert!(out.requests.is_empty(), "{:?}", out.requests);
    let Role::Joiner(p) = &joiner.role else {
        panic!("a joiner")
    };
    assert!(p.frames.is_empty() && !p.loaded_once);
}

#[test]
fn regression_a_silent_host_that_nobody_replaces_ends_the_game() {
    // Without migration (`join --no-migrate`) the joiner hung until its run's time limit; in
    // the lobby (no election there) too. Now it says so once, after the timeout.
    for (migrate, start) in [(false, true), (true, false)] {
        let config = SessionConfig {
            migrate,
            ..SessionConfig::default()
        };
        let mut r = race_by_hand_with(config, 2, 200, 0..0, None, start);
        let timeout = SessionConfig::default().timeout_ms;
        let mut lost = Vec::new();
        for now in 30_000..30_000 + timeout + 100 {
            lost.extend(r.joiner.poll(now, &[]).events);
        }
        assert!(
            matches!(&lost[..], [Event::HostLost { silent_ms }] if *silent_ms > timeout),
            "migrate {migrate}, started {start}: {lost:?}"
        );
    }
}

#[test]
fn regression_in_the_lobby_a_leaver_or_a_silent_joiner_frees_its_slot() {
    let setup = arena_desc(2);
    let mut host = Session::host(SessionConfig::default(), setup, Some(0));
    let out = host.poll(0, &[(addr(2), join_packet(&host, 0, addr(2), "ann", None))]);
    assert_eq!(welcome_of(&out, addr(2)).map(|w| w.0), Some(Some(1)));
    let leave = |session| Packet {
        session,
        message: Message::Leave,
    };
    // A Leave with the session id but not Ann's own id (another member forging it) is dropped.
    host.poll(
        5,
        &[(addr(2), leave(SessionConfig::default().session_id).encode().unwrap())],
    );
    assert_eq!(host.joined_players(), 1, "a forged Leave removed a player");
    host.poll(
        10,
        &[(addr(2), leave(welcome_conn(&out, addr(2)).unwrap()).encode().unwrap())],
    );
    // Ann's slot is free again: Bob gets it (it stayed taken, and a bot filled it at the start).
    let out = host.poll(20, &[(addr(3), join_packet(&host, 20, addr(3), "bob", None))]);
    assert_eq!(welcome_of(&out, addr(3)).map(|w| w.0), Some(Some(1)));
    // Bob never speaks again (a copy of someone's Join datagram would not): after the timeout he
    // is out of the lobby and his slot free; nobody waits for him to be ready.
    let timeout = SessionConfig::default().lobby_timeout_ms;
    assert!(!host.all_ready());
    host.poll(20 + SessionConfig::default().timeout_ms + 1, &[]);
    assert!(
        !host.all_ready(),
        "dropped after the race's timeout: a Wi-Fi hiccup would lose him"
    );
    host.poll(20 + timeout + 1, &[]);
    assert!(host.all_ready());
    assert_eq!(host.joined_players(), 0);
    assert!(host.lobby().iter().all(|e| e.nick != "bob"), "{:?}", host.lobby());
    let out = host.poll(
        20 + timeout + 2,
        &[(addr(4), join_packet(&host, 20 + timeout + 2, addr(4), "cy", None))],
    );
    assert_eq!(welcome_of(&out, addr(4)).map(|w| w.0), Some(Some(1)));
}

#[test]
fn regression_a_crowded_lobby_is_still_sent_players_first() {
    // 63 spectators with 16-letter nicks: the whole list is ~1,500 bytes and was never sent.
    let setup = arena_desc(2);
    let mut host = Session::host(SessionConfig::default(), setup, Some(0));
    let join = |n: u8, spectate: bool, cookie| {
        Packet {
            session: 7,
            message: Message::Join(Join {
                program: SessionConfig::default().program,
                assets: 0,
                nick: format!("watcher{n:09}"),
                car: "coupe".into(),
                spectate,
                rejoin: None,
                incarnation: 7,
                cookie,
            }),
        }
        .encode()
        .unwrap()
    };
    let ping = |conn: u32| {
        Packet {
            session: conn,
            message: Message::Ping(Ping { stamp: 0 }),
        }
        .encode()
        .unwrap()
    };
    let addr_of = |n: u8| SocketAddr::from(([127, 0, 1, n], 7000));
    // 16 new addresses a second are admitted; everyone admitted pings so as not to time out.
    let mut joined = 0u8;
    let mut conns = BTreeMap::new();
    let mut lobby = None;
    for second in 0..5u64 {
        let mut inbound: Vec<(SocketAddr, Vec<u8>)> = (0..joined).map(|n| (addr_of(n), ping(conns[&n]))).collect();
        let new = 16.min(63 - joined);
        inbound.extend(
            (joined..joined + new).map(|n| (addr_of(n), join(n, n != 0, cookie_of(&host, second * 1000, addr_of(n))))),
        );
        let out = host.poll(second * 1000, &inbound);
        for n in joined..joined + new {
            conns.insert(n, welcome_conn(&out, addr_of(n)).expect("welcomed"));
        }
        joined += new;
        let sent = out.send.iter().filter(|(to, _)| *to == addr_of(0)).find_map(|(_, b)| {
            match Packet::decode(b).ok()?.message {
                Message::Lobby(Lobby { players, .. }) => Some(players),
                _ => None,
            }
        });
        lobby = sent.or(lobby);
    }
    assert_eq!(joined, 63);
    let players = lobby.expect("a lobby message was sent");
    assert!(players.len() > 20 && players.len() < 64, "{} entries", players.len());
    assert_eq!(players[0].nick, "host");
    assert_eq!(
        players[1].slot,
        Some(1),
        "the player before the spectators: {:?}",
        &players[..3]
    );
    assert_eq!(host.stats().oversized, 0, "{:?}", host.stats());
}

/// Issue 15: pings were answered before any check, so a spoofed source got a Pong from the
/// host (a reflector) and so did a stranger to a joiner. Now only a member of the session is
/// answered; everything else is dropped and counted.
#[test]
fn regression_only_a_member_of_the_session_gets_a_pong() {
    let setup = arena_desc(2);
    let config = SessionConfig {
        session_id: 41,
        ..SessionConfig::default()
    };
    let mut host = Session::host(config.clone(), setup, Some(0));
    let ping = |session: u32| {
        Packet {
            session,
            message: Message::Ping(Ping { stamp: 5 }),
        }
        .encode()
        .unwrap()
    };
    let pongs = |out: &Output, to: SocketAddr| {
        out.send
            .iter()
            .filter(|(a, b)| *a == to && matches!(Packet::decode(b).map(|p| p.message), Ok(Message::Pong(Pong { .. }))))
            .count()
    };
    let out = host.poll(0, &[(addr(9), ping(41))]);
    assert_eq!(pongs(&out, addr(9)), 0, "a stranger got a pong");
    assert_eq!(host.stats().packets_rejected, 1);
    let conn = welcome_conn(
        &host.poll(10, &[(addr(2), join_packet(&host, 10, addr(2), "ann", None))]),
        addr(2),
    )
    .unwrap();
    assert_eq!(
        pongs(&host.poll(20, &[(addr(2), ping(conn))]), addr(2)),
        1,
        "a member got no pong"
    );
    assert_eq!(
        pongs(&host.poll(30, &[(addr(2), ping(41))]), addr(2)),
        0,
        "a ping with the session id but not the member's own id was answered"
    );
    // A joiner is never pinged: it answers nobody.
    let mut joiner = Session::join(config, addr(1), "bob", "coupe", false);
    assert_eq!(pongs(&joiner.poll(0, &[(addr(1), ping(41))]), addr(1)), 0);
}

#[test]
fn a_nick_changes_in_the_lobby_unless_another_member_has_it() {
    let setup = arena_desc(3);
    let mut host = Session::host(SessionConfig::default(), setup, Some(0));
    assert!(host.set_nick("Ada"));
    host.as_host().unwrap().deny(KickTarget::Nick("mallory".into()));
    let mut ann = Session::join(SessionConfig::default(), addr(1), "ann", "coupe", false);
    let mut bob = Session::join(SessionConfig::default(), addr(1), "bob", "coupe", false);
    // Datagrams passed by hand for `ms` milliseconds; returns the host's lobby nicks.
    let run = |host: &mut Session, ann: &mut Session, bob: &mut Session, from: u64, ms: u64| {
        let (mut to_host, mut to_ann, mut to_bob) = (Vec::new(), Vec::new(), Vec::new());
        for now in from..from + ms {
            let out = host.poll(now, &std::mem::take(&mut to_host));
            for (to, bytes) in out.send {
                match to {
                    t if t == addr(2) => to_ann.push((addr(1), bytes)),
                    t if t == addr(3) => to_bob.push((addr(1), bytes)),
                    _ => {}
                }
            }
            for (who, inbox, at) in [(&mut *ann, &mut to_ann, addr(2)), (&mut *bob, &mut to_bob, addr(3))] {
                let out = who.poll(now, &std::mem::take(inbox));
                to_host.extend(
                    out.send
                        .into_iter()
                        .filter(|(to, _)| *to == addr(1))
                        .map(|(_, b)| (at, b)),
                );
            }
        }
        host.lobby().into_iter().map(|e| e.nick).collect::<Vec<_>>()
    };
    assert_eq!(run(&mut host, &mut ann, &mut bob, 0, 1500), ["Ada", "ann", "bob"]);
    assert!(ann.set_nick("  Annie "));
    // Bob asks for the host's nick (case aside): refused, he stays bob.
    assert!(bob.set_nick("ADA"));
    assert_eq!(run(&mut host, &mut ann, &mut bob, 1500, 1500), ["Ada", "Annie", "bob"]);
    // Nor does a rename get past the door: a nick the host refuses stays refused.
    assert!(bob.set_nick("Mallory"));
    assert_eq!(run(&mut host, &mut ann, &mut bob, 3000, 1000), ["Ada", "Annie", "bob"]);
    assert!(!ann.set_nick(""), "an empty nick");
    assert!(!ann.set_nick("Zoë"), "a nick the wire cannot carry");
    // Once the race has started, nicks stay.
    host.as_host().unwrap().start(4000);
    assert!(!host.set_nick("Eve"));
    assert_eq!(run(&mut host, &mut ann, &mut bob, 4000, 500)[0], "Ada");
}

/// The id [`joiner_in_a_race`]'s roster gives its pair with `addr`.
fn test_pair_id(addr: SocketAddr) -> u32 {
    let std::net::IpAddr::V4(ip) = addr.ip() else {
        panic!("the tests' addresses are IPv4")
    };
    1000 + u32::from(ip.octets()[3])
}

/// A joiner in the middle of a race whose host went silent: welcomed in `slot`, with a roster of
/// `members` (address, slot), and nothing heard from the host since `since`.
fn joiner_in_a_race(slot: u8, members: &[(SocketAddr, Option<u8>)], since: u64) -> Session {
    let me_slot = slot;
    let mut joiner = Session::join(SessionConfig::default(), addr(1), "me", "coupe", false);
    let Role::Joiner(p) = &mut joiner.role else {
        panic!("a joiner")
    };
    p.welcomed = true;
    p.started = true;
    p.race = Some(0);
    p.slot = Some(slot);
    p.setup = Some(arena_desc(4));
    p.roster = members
        .iter()
        .map(|&(addr, slot)| RosterMember {
            addr,
            slot,
            token_digest: 0,
            // As a host's roster has it: no pair with oneself.
            pair_id: if slot == Some(me_slot) { 0 } else { test_pair_id(addr) },
        })
        .collect();
    p.me = members.iter().find(|(_, s)| *s == Some(slot)).map(|(a, _)| *a);
    p.last_host_heard = since;
    joiner
}

#[test]
fn regression_a_candidacy_is_ranked_by_the_rosters_slot_not_the_one_it_claims() {
    // Issue 41: the member in slot 3 claimed slot 0 in its Migrate and won every election,
    // then ordered everyone's inputs. Ranked by the roster's record of it, it loses to slot 1.
    let (me, liar) = (addr(5), addr(6));
    let members = [(me, Some(1)), (liar, Some(3))];
    let mut joiner = joiner_in_a_race(1, &members, 0);
    let claim = Packet {
        session: test_pair_id(liar),
        message: Message::Migrate(Migrate {
            race: 0,
            slot: Some(0),
            in_sync: true,
            tick: 0,
        }),
    }
    .encode()
    .unwrap();
    let timeout = SessionConfig::default().timeout_ms;
    // The host falls silent; the liar's candidacy arrives all through the election.
    for now in (timeout + 1..timeout + 2 * MIGRATE_SETTLE_MS).step_by(50) {
        joiner.poll(now, &[(liar, claim.clone())]);
    }
    assert!(
        joiner.is_host(),
        "slot 1 must win against the member the roster has in slot 3"
    );
}

/// Drives `joiner_in_a_race`'s joiner through an election it wins alone against `members`'
/// silence (they are all in its roster, none sends a candidacy): it becomes the host.
fn elected_alone(slot: u8, members: &[(SocketAddr, Option<u8>)]) -> (Session, u64) {
    let mut joiner = joiner_in_a_race(slot, members, 0);
    let timeout = SessionConfig::default().timeout_ms;
    let mut now = timeout + 1;
    while !joiner.is_host() && now < timeout + 4 * MIGRATE_SETTLE_MS {
        // A majority hears each other: the others' candidacies, ranked below ours.
        let others: Vec<(SocketAddr, Vec<u8>)> = members
            .iter()
            .filter(|(_, s)| *s != Some(slot))
            .map(|(a, s)| {
                let claim = Packet {
                    session: test_pair_id(*a),
                    message: Message::Migrate(Migrate {
                        race: 0,
                        slot: *s,
                        in_sync: false,
                        tick: 0,
                    }),
                };
                (*a, claim.encode().unwrap())
            })
            .collect();
        joiner.poll(now, &others);
        now += 50;
    }
    assert!(joiner.is_host(), "slot {slot} took over");
    (joiner, now)
}

#[test]
fn regression_a_packet_from_our_own_address_speaks_for_no_member() {
    // Issue 41 review: our own roster entry has no pair id (0), which read as "the session
    // id": a NewHost forged with our own address as its source made us follow ourselves, and a
    // candidacy from it voted for us a second time.
    let (me, other) = (addr(5), addr(6));
    let mut joiner = joiner_in_a_race(1, &[(me, Some(1)), (other, Some(2))], 0);
    let session = SessionConfig::default().session_id;
    let forged = |message| Packet { session, message }.encode().unwrap();
    let timeout = SessionConfig::default().timeout_ms;
    let new_host = forged(Message::NewHost(NewHost { race: 0, tick: 0 }));
    let vote = forged(Message::Migrate(Migrate {
        race: 0,
        slot: Some(1),
        in_sync: true,
        tick: 0,
    }));
    joiner.poll(timeout + 1, &[(me, new_host), (me, vote)]);
    let Role::Joiner(p) = &joiner.role else {
        panic!("a joiner")
    };
    assert_eq!(p.host, addr(1), "followed a NewHost from its own address");
    assert!(
        p.migration.as_ref().is_none_or(|m| m.heard.is_empty()),
        "counted a candidacy from its own address"
    );
}

#[test]
fn regression_a_taken_over_member_is_not_kept_alive_by_a_join_of_incarnation_zero() {
    // Issue 41 review: a new host knew no incarnation of the members it took over and
    // recorded 0, so a Join "from" one of them with incarnation 0 (any insider can send it,
    // spoofing the address) counted as hearing from it: a silent member was never parked and
    // kept the cut-off host's quorum.
    let (me, gone) = (addr(5), addr(6));
    let (mut host, mut now) = elected_alone(1, &[(me, Some(1)), (gone, Some(2)), (addr(7), Some(3))]);
    let heard = |host: &Session| match &host.role {
        Role::Host(h) => h.peers.iter().find(|p| p.addr == gone).map(|p| p.last_heard),
        Role::Joiner(_) => None,
    };
    let before = heard(&host).expect("the silent member is one of the new host's peers");
    let mut join = Join {
        program: SessionConfig::default().program,
        assets: 0,
        nick: "me".into(),
        car: "coupe".into(),
        spectate: false,
        rejoin: None,
        incarnation: 0,
        cookie: [0; crate::net::messages::COOKIE],
    };
    for _ in 0..20 {
        now += 100;
        join.cookie = [0; crate::net::messages::COOKIE];
        let bytes = Packet {
            session: 0,
            message: Message::Join(join.clone()),
        }
        .encode()
        .unwrap();
        host.poll(now, &[(gone, bytes)]);
    }
    assert_eq!(
        heard(&host),
        Some(before),
        "a forged Join counted as hearing from the member"
    );
}

#[test]
fn regression_past_the_roster_a_host_counts_the_same_electorate_as_its_joiners() {
    // Issue 41, item 7: the roster lists 32 peers (players first) and the joiners' electorate
    // is that roster and the host, while the host counted all 63 present peers: here the host
    // hears the 31 spectators the roster leaves out and 2 of the roster's 32, a "majority" of
    // 34 in 64, while the other 30 of the roster, a majority of their 33, elect a new host.
    let setup = arena_desc(16);
    let mut host = Session::host(SessionConfig::default(), setup, Some(0));
    let Role::Host(h) = &mut host.role else {
        panic!("a host")
    };
    let timeout = SessionConfig::default().timeout_ms;
    let now = 10 * timeout;
    for k in 0..63u8 {
        let slot = (k < 15).then_some(k + 1);
        let mut m = Member::admitted(SocketAddr::from(([10, 0, 0, k], 7000)), 0, slot, "p", (1, 1, 1));
        m.started = true;
        // Heard now: the two first of the roster, and everyone past it.
        let in_roster = k < 32;
        m.last_heard = if !in_roster || k < 2 { now } else { 0 };
        h.peers.push(m);
    }
    h.start_ms = Some(0);
    let racing_on = h.quorum(&mut host.shared, now);
    assert!(racing_on, "a cut-off host holds its clock and still races on");
    assert_eq!(
        host.shared.stats.cut_off,
        Some((3, 33)),
        "the host must count itself and its roster of 32: 3 heard of 33"
    );
}
