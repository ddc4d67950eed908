//! Join codes, authenticated packets and host migration, in one process on the in-memory
//! network (virtual clock, so every run is the same): an attacker's replays, forgeries, foreign
//! and plain packets are dropped and counted and change nothing; a wrong code is refused; when
//! the host vanishes the others elect a new one and finish alike.

use lockrace::assets::Assets;
use lockrace::harness::local::LocalRace;
use lockrace::internals::net::messages::SetupDesc;
use lockrace::internals::transport::memory::{Faults, MemoryNet};
use lockrace::net::session::{RefuseReason, Session, SessionConfig};
use lockrace::peer::node::{InputSource, Node, NodeError, PeerResult};
use lockrace::transport::Transport;

fn coded_race(attack: Option<u64>) -> Vec<PeerResult> {
    let assets = Assets::embedded().unwrap();
    let race = LocalRace {
        peers: 3,
        end_tick: Some(900),
        seed: 11,
        join_code: Some("K7QM3P".into()),
        attack_every_ms: attack,
        ..LocalRace::default()
    };
    race.run(&assets).peers.into_iter().map(Option::unwrap).collect()
}

#[test]
fn an_attacker_changes_nothing_and_every_forgery_is_counted() {
    let clean = coded_race(None);
    let attacked = coded_race(Some(40));
    for (c, a) in clean.iter().zip(&attacked) {
        assert_eq!(c.error, None);
        assert_eq!(a.error, None);
        assert_eq!(a.final_tick, 900);
        assert_eq!(a.final_hash, c.final_hash, "the attack changed the race");
        assert_eq!(a.standings, c.standings);
        assert_eq!(
            c.stats.auth.total_rejected(),
            0,
            "a clean race drops nothing: {:?}",
            c.stats.auth
        );
    }
    assert!(attacked.iter().all(|a| a.final_hash == attacked[0].final_hash));
    let sum = |f: fn(&PeerResult) -> u64| attacked.iter().map(f).sum::<u64>();
    assert!(
        sum(|p| p.stats.auth.replayed) > 50,
        "replays: {:?}",
        attacked[0].stats.auth
    );
    assert!(
        sum(|p| p.stats.auth.bad_mac) > 50,
        "forgeries: {:?}",
        attacked[0].stats.auth
    );
    assert!(sum(|p| p.stats.auth.unknown_sender) > 50);
    assert!(sum(|p| p.stats.auth.unauthenticated) > 50);
    assert!(attacked.iter().all(|p| p.stats.auth.handshakes_completed >= 1));
}

#[test]
fn a_joiner_with_a_wrong_code_is_refused_and_learns_why() {
    let assets = Assets::embedded().unwrap();
    let net = MemoryNet::new(3, Faults::default());
    let config = |code: &str| SessionConfig {
        assets: assets.fingerprint(),
        join_code: Some(code.into()),
        ..SessionConfig::default()
    };
    let setup = SetupDesc {
        track: "arena".into(),
        laps: 1,
        cars: vec![("coupe".into(), false); 3],
        start: lockrace::internals::net::messages::StartRules::NONE,
    };
    let host_end = net.endpoint(1);
    let host_addr = host_end.local_addr();
    let mut host = Node::new(
        Session::host(config("RIGHT7"), setup, Some(0)),
        host_end,
        InputSource::Neutral,
    );
    let mut wrong = Node::new(
        Session::join(config("WRONG7"), host_addr, "eve", "hatch", false),
        net.endpoint(2),
        InputSource::Neutral,
    );
    let mut right = Node::new(
        Session::join(config("right-7"), host_addr, "ann", "hatch", false),
        net.endpoint(3),
        InputSource::Neutral,
    );
    for now in 0..3000 {
        net.set_time(now);
        host.pump(now, &assets);
        wrong.pump(now, &assets);
        right.pump(now, &assets);
    }
    let why = wrong.error.as_ref().expect("the wrong code is refused");
    assert!(matches!(why, NodeError::Refused(RefuseReason::WrongCode)), "{why}");
    assert!(
        right.error.is_none(),
        "a code typed in lower case with a dash is the same code: {:?}",
        right.error
    );
    assert_eq!(
        host.session.joined_players(),
        1,
        "only the joiner with the right code is in"
    );
    assert_eq!(host.session.stats().auth.handshakes_completed, 1);
}

/// Four players racing 1500 ticks, the host gone 8 s in (with `code` as their join code).
fn host_vanishes_at_8_s(code: Option<String>) -> LocalRace {
    LocalRace {
        peers: 4,
        end_tick: Some(1500),
        seed: 5,
        vanish: vec![(0, 8000)],
        join_code: code,
        ..LocalRace::default()
    }
}

#[test]
fn when_the_host_vanishes_the_others_elect_a_new_one_and_finish_alike() {
    let assets = Assets::embedded().unwrap();
    for code in [None, Some("MIGRATE".to_string())] {
        let race = host_vanishes_at_8_s(code.clone());
        let out = race.run(&assets);
        assert!(out.peers[0].is_none());
        let rest: Vec<&PeerResult> = out.peers.iter().flatten().collect();
        assert_eq!(rest.len(), 3);
        for p in &rest {
            eprintln!(
                "{code:?}: tick {} hash {} migrated {:?} new host {:?} resyncs {} ({} bytes) desyncs {:?} err {:?}",
                p.final_tick,
                p.final_hash,
                p.stats.migrated_at,
                p.stats.new_host_slot,
                p.stats.resyncs,
                p.stats.resync_bytes,
                p.stats.desync_ticks,
                p.error
            );
        }
        for p in &rest {
            assert_eq!(p.error, None, "{code:?}");
            assert_eq!(p.final_tick, 1500, "{code:?}: {p:?}");
            assert_eq!(p.final_hash, rest[0].final_hash, "{code:?}");
            assert_eq!(p.standings, rest[0].standings);
            assert_eq!(p.stats.migrated_at, rest[0].stats.migrated_at);
            assert_eq!(p.stats.new_host_slot, Some(1), "the lowest in-sync slot takes over");
        }
        let at = rest[0].stats.migrated_at.expect("a migration happened");
        // The host vanished 8 s in: the race (started in the first second) was past ~6 s.
        assert!((300..900).contains(&at), "migrated at tick {at}");
        // The old host's car retired at the first new frame.
        let host_car = rest[0].standings.iter().find(|s| s.slot == 0).unwrap();
        assert!(host_car.retired, "{host_car:?}");
    }
}

/// Issue 41, item 2: each member's own id with the host was replaced by the session id when a
/// new host took over, and packets between members carried the session id, so a member that
/// knew it from its own Welcome could speak for any other: a forged `Kicked` from the new
/// host's address made a player quit, a forged `Leave` made the new host drop one. Here the
/// last player forges `Kicked`, `Leave`, a candidacy and a `NewHost` between every other pair,
/// before and after the host vanishes, with and without a code: nobody is removed and all
/// finish on one hash.
#[test]
fn regression_an_insider_cannot_speak_for_another_member_before_or_after_a_migration() {
    let assets = Assets::embedded().unwrap();
    for code in [None, Some("MIGRATE".to_string())] {
        let race = LocalRace {
            insider_every_ms: Some(100),
            ..host_vanishes_at_8_s(code.clone())
        };
        let out = race.run(&assets);
        let rest: Vec<&PeerResult> = out.peers.iter().flatten().collect();
        assert_eq!(rest.len(), 3, "{code:?}");
        for p in &rest {
            assert_eq!(p.error, None, "{code:?}: a forgery removed a member");
            assert_eq!(p.final_tick, 1500, "{code:?}: {p:?}");
            assert_eq!(p.final_hash, rest[0].final_hash, "{code:?}");
            assert_eq!(p.stats.new_host_slot, Some(1), "{code:?}: the forged candidacy won");
        }
        let retired: Vec<u8> = rest[0].standings.iter().filter(|s| s.retired).map(|s| s.slot).collect();
        assert_eq!(retired, [0], "{code:?}: only the old host's car leaves the race");
    }
}

/// The new host serves the compact snapshot of the latest canonical tick it kept, not the whole
/// state of the tick it took over at (11 kB lz4 on the arena at 4 cars, 93 kB on the circuit at
/// 8): here the host vanishes so that the take-over falls mid-interval.
#[test]
fn a_new_host_serves_its_compact_snapshot_and_the_frames_since() {
    let assets = Assets::embedded().unwrap();
    for vanish_ms in [8250, 8400] {
        let race = LocalRace {
            peers: 4,
            end_tick: Some(900),
            seed: 5,
            vanish: vec![(0, vanish_ms)],
            ..LocalRace::default()
        };
        let out = race.run(&assets);
        let rest: Vec<&PeerResult> = out.peers.iter().flatten().collect();
        let at = rest[0].stats.migrated_at.expect("a migration happened");
        let new_host = rest
            .iter()
            .find(|p| p.stats.resync_bytes > 0)
            .expect("the new host sent a snapshot");
        eprintln!(
            "vanished at {vanish_ms} ms: migrated at tick {at}, {} bytes of snapshot chunks",
            new_host.stats.resync_bytes
        );
        assert!(
            !at.is_multiple_of(30),
            "the take-over at {at} should fall between canonical ticks"
        );
        // Two peers, each one compact snapshot (plus its chunk headers).
        assert!(
            new_host.stats.resync_bytes < 2 * 4096,
            "{} bytes",
            new_host.stats.resync_bytes
        );
        for p in &rest {
            assert_eq!(p.error, None);
            assert_eq!(p.final_tick, 900);
            assert_eq!(p.final_hash, rest[0].final_hash);
        }
    }
}

/// The election under seeded loss, duplication, latency and jitter: the host vanishes at a
/// random moment of a faulty race; the others must still agree on one new host and finish on
/// one hash. `LOCKRACE_MIGRATION_SEEDS=N` runs more seeds (default 40).
#[test]
fn host_migration_holds_under_seeded_faults() {
    let assets = Assets::embedded().unwrap();
    let seeds: u64 = std::env::var("LOCKRACE_MIGRATION_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(40);
    for seed in 0..seeds {
        let mut rng = fastrand::Rng::with_seed(seed ^ 0x6d69_6772);
        let race = LocalRace {
            peers: rng.u8(3..=5),
            end_tick: Some(900),
            seed,
            faults: Faults {
                latency_ms: rng.u32(0..=60),
                jitter_ms: rng.u32(0..=20),
                loss: rng.f64() * 0.1,
                duplicate: rng.f64() * 0.05,
                partitions: Vec::new(),
                splits: Vec::new(),
            },
            vanish: vec![(0, rng.u64(2000..=9000))],
            join_code: (seed % 2 == 0).then(|| "FAULTS".to_string()),
            time_limit_ms: 120_000,
            ..LocalRace::default()
        };
        let out = race.run(&assets);
        let rest: Vec<&PeerResult> = out.peers.iter().flatten().collect();
        let label = format!("seed {seed}: {race:?}");
        for p in &rest {
            assert_eq!(p.error, None, "{label}");
            assert_eq!(p.final_tick, 900, "{label}: {p:?}");
            assert_eq!(p.final_hash, rest[0].final_hash, "{label}");
            assert_eq!(p.stats.new_host_slot, Some(1), "{label}");
            assert!(p.stats.migrated_at.is_some(), "{label}");
        }
    }
}

/// Issue 15: forged Joins (and, with a code, hellos) from a thousand spoofed addresses in the
/// first second, on the in-memory network: the real joiners still get in, the race has exactly
/// its players, and the peers send the spoofed addresses fewer bytes than they received from them.
#[test]
fn forged_joins_from_a_thousand_spoofed_addresses_change_nothing_and_are_not_amplified() {
    let assets = Assets::embedded().unwrap();
    for code in [None, Some("K7QM3P".to_string())] {
        let race = LocalRace {
            peers: 3,
            end_tick: Some(300),
            seed: 5,
            join_code: code.clone(),
            spoofed_joins: 1000,
            ..LocalRace::default()
        };
        let out = race.run(&assets);
        let peers: Vec<PeerResult> = out.peers.into_iter().map(Option::unwrap).collect();
        for p in &peers {
            assert_eq!(p.error, None, "code {code:?}");
            assert_eq!(p.final_tick, 300);
            assert_eq!(p.final_hash, peers[0].final_hash);
            assert_eq!(p.standings.len(), 3, "code {code:?}: a phantom got a car");
        }
        let (received, sent) = out.spoofed;
        assert!(received > 50_000, "{received}");
        assert!(
            sent <= received,
            "code {code:?}: sent {sent} bytes to spoofed addresses for {received}"
        );
        let cookies = peers[0].stats.cookies_sent + peers[0].stats.auth.cookies_sent;
        eprintln!("code {code:?}: {received} bytes of spoofed joins in, {sent} bytes out, {cookies} cookies");
        // One cookie for each forged first datagram of its kind (it is smaller: no budget caps
        // it, see the next test), and one or two for each real joiner.
        assert!((1002..=1008).contains(&cookies), "code {code:?}: {cookies} cookies");
    }
}

/// A harness run repeats exactly: with `SessionConfig::test_seed` (set by `LocalRace`) the ids,
/// tokens, cookies, SPAKE2 scalars and pairwise keys come from the seed, so datagram sizes and
/// what an attacker's bit flips hit are the same every time (scenario seed 154 failed one run
/// in two before, and `LOCKRACE_SCENARIO_SEED=N` did not replay what had failed).
#[test]
fn an_attacked_coded_race_repeats_byte_for_byte() {
    let assets = Assets::embedded().unwrap();
    let race = LocalRace {
        peers: 4,
        end_tick: Some(400),
        seed: 154,
        join_code: Some("K7QM3P".into()),
        attack_every_ms: Some(150),
        restarts: vec![(1, 1200, 2000)],
        ..LocalRace::default()
    };
    let fingerprint = |out: lockrace::harness::local::LocalOutcome| {
        out.peers
            .into_iter()
            .flatten()
            .map(|p| (p.final_hash, p.stats.bytes_sent, p.stats.bytes_received, p.stats.auth))
            .collect::<Vec<_>>()
    };
    let first = fingerprint(race.run(&assets));
    assert_eq!(first.len(), 4);
    for _ in 0..3 {
        assert_eq!(fingerprint(race.run(&assets)), first);
    }
}

/// A forged first datagram from a random source: a plain Join (no code) or a code's hello of
/// the right length, each with a made-up cookie.
fn forged_first_datagram(rng: &mut fastrand::Rng, coded: bool) -> Vec<u8> {
    use lockrace::internals::net::messages::{Join, Message, Packet, COOKIE};
    if coded {
        let mut hello = vec![0u8; 80];
        hello[..3].copy_from_slice(b"LS\x01");
        rng.fill(&mut hello[3..3 + COOKIE + 32]);
        return hello;
    }
    let mut cookie = [0u8; COOKIE];
    rng.fill(&mut cookie);
    Packet {
        session: rng.u32(..),
        message: Message::Join(Join {
            program: env!("CARGO_PKG_VERSION").into(),
            assets: rng.u64(..),
            nick: "phantom".into(),
            car: "coupe".into(),
            spectate: false,
            rejoin: None,
            incarnation: rng.u32(..),
            cookie,
        }),
    }
    .encode()
    .expect("a Join fits")
}

/// Issue 41, item 4: the cookie answers had one budget of 64 a second for every source
/// together, and a table of 1,024 prefixes that refused new ones when full, so forged Joins
/// from random addresses used both up: under 4,000 a second a real `lockrace join` got no
/// answer within 10 s. Now cookies (and refusals) are limited per IP prefix only, in a fixed
/// table keyed by the host's secret, and joins from proven addresses per prefix before the few
/// a second in total. Under 4,000 forged datagrams a second (started mid-second, a second and
/// a half before the real joiner), plus, without a code, one real address that echoes its
/// cookie and sends 4,000 wrong-version Joins a second, a real joiner is admitted within a
/// second; with a code, a joiner without it is told it needs one within a second too; and
/// the forged sources are sent fewer bytes than they sent.
#[test]
fn regression_a_real_joiner_is_admitted_within_a_second_under_4000_forged_joins_a_second() {
    use lockrace::internals::net::messages::{Message, Packet};
    use std::net::SocketAddr;
    let assets = Assets::embedded().unwrap();
    for code in [None, Some("K7QM3P")] {
        let net = MemoryNet::new(9, Faults::default());
        let config = |code: Option<&str>| SessionConfig {
            assets: assets.fingerprint(),
            join_code: code.map(Into::into),
            ..SessionConfig::default()
        };
        let setup = SetupDesc {
            track: "arena".into(),
            laps: 1,
            cars: vec![("coupe".into(), false); 2],
            start: lockrace::internals::net::messages::StartRules::NONE,
        };
        let host_end = net.endpoint(1);
        let host_addr = host_end.local_addr();
        let mut host = Node::new(
            Session::host(config(code), setup, Some(0)),
            host_end,
            InputSource::Neutral,
        );
        // Without a code: an attacker at an address it receives at, with the cookie it got.
        let mut attacker = net.endpoint(3);
        let mut attacker_cookie = None;
        let mut rng = fastrand::Rng::with_seed(41);
        let mut forged_in = 0u64;
        let (joiner_from, flood_until) = (1_500u64, 3_500u64);
        let mut joiner: Option<Node<_>> = None;
        let mut codeless: Option<Node<_>> = None;
        let (mut admitted_at, mut told_at) = (None, None);
        for now in 0..flood_until {
            net.set_time(now);
            // 4,000 a second: four each millisecond, each from a fresh random address (with a
            // code, hellos and plain Joins alike).
            for k in 0..4 {
                let from = SocketAddr::from(([10, rng.u8(..), rng.u8(..), rng.u8(1..)], rng.u16(1024..)));
                let datagram = forged_first_datagram(&mut rng, code.is_some() && k % 2 == 0);
                forged_in += datagram.len() as u64;
                net.inject(from, host_addr, &datagram);
            }
            if code.is_none() {
                let mut buf = [0u8; 2048];
                while let Ok(Some((n, _))) = attacker.recv_from(&mut buf) {
                    if let Ok(Packet {
                        message: Message::Cookie(c),
                        ..
                    }) = Packet::decode(&buf[..n])
                    {
                        attacker_cookie = Some(c.cookie);
                    }
                }
                for _ in 0..4 {
                    let mut join = forged_first_datagram(&mut rng, false);
                    if let Some(cookie) = attacker_cookie {
                        join = with_cookie(&join, cookie);
                    }
                    attacker.send_to(host_addr, &join).unwrap();
                }
            }
            if now == joiner_from {
                joiner = Some(Node::new(
                    Session::join(config(code), host_addr, "ann", "hatch", false),
                    net.endpoint(2),
                    InputSource::Neutral,
                ));
                codeless = code.map(|_| {
                    Node::new(
                        Session::join(config(None), host_addr, "bob", "hatch", false),
                        net.endpoint(4),
                        InputSource::Neutral,
                    )
                });
            }
            host.pump(now, &assets);
            if let Some(j) = joiner.as_mut() {
                j.pump(now, &assets);
                if admitted_at.is_none() && host.session.joined_players() == 1 {
                    admitted_at = Some(now);
                }
            }
            if let Some(c) = codeless.as_mut() {
                c.pump(now, &assets);
                let needs =
                    matches!(&c.error, Some(NodeError::Refused(RefuseReason::Host(r))) if r.contains("join code"));
                if told_at.is_none() && needs {
                    told_at = Some(now);
                }
            }
        }
        let waited = admitted_at.map(|t| t - joiner_from);
        let bytes_out = net.bytes_to_nowhere();
        eprintln!(
            "code {code:?}: 14,000 forged datagrams, {forged_in} bytes in, {bytes_out} bytes out to their sources; \
             the real joiner admitted after {waited:?} ms; attacker cookie {}",
            attacker_cookie.is_some()
        );
        assert!(
            waited.is_some_and(|ms| ms <= 1_000),
            "code {code:?}: the real joiner waited {waited:?} ms"
        );
        assert!(
            bytes_out <= forged_in,
            "code {code:?}: {bytes_out} bytes out for {forged_in} in"
        );
        if code.is_some() {
            let told = told_at.map(|t| t - joiner_from);
            assert!(
                told.is_some_and(|ms| ms <= 1_000),
                "told it needs a code after {told:?} ms"
            );
        } else {
            assert!(attacker_cookie.is_some(), "the attacker proved its address");
        }
    }
}

/// `join` (an encoded plain Join) with `cookie` in place of its cookie.
fn with_cookie(join: &[u8], cookie: [u8; lockrace::internals::net::messages::COOKIE]) -> Vec<u8> {
    use lockrace::internals::net::messages::{Message, Packet};
    let Ok(Packet {
        session,
        message: Message::Join(mut j),
    }) = Packet::decode(join)
    else {
        panic!("not a Join");
    };
    j.cookie = cookie;
    j.program = "0.0.0-other".into();
    Packet {
        session,
        message: Message::Join(j),
    }
    .encode()
    .unwrap()
}

/// Issue 41, item 7: a host never said it was leaving, so its joiners counted it in their
/// electorate: in a 2-player race the survivor was a minority (one of two) and stood still,
/// then stopped "cut off" 30 s later. Now a host that quits says `Leave` to every member, and
/// they elect a new host at once without it: two players' survivor races on alone, and four
/// players' three finish alike.
#[test]
fn regression_a_host_that_says_it_leaves_is_replaced_at_once_even_in_a_two_player_race() {
    let assets = Assets::embedded().unwrap();
    for (peers, code) in [(2u8, None), (4, None), (2, Some("K7QM3P".to_string()))] {
        let race = LocalRace {
            peers,
            end_tick: Some(900),
            seed: 8,
            leave: vec![(0, 6000)],
            join_code: code.clone(),
            ..LocalRace::default()
        };
        let out = race.run(&assets);
        assert!(out.peers[0].is_none(), "the host is gone");
        let rest: Vec<PeerResult> = out.peers.into_iter().skip(1).map(Option::unwrap).collect();
        for p in &rest {
            assert_eq!(p.error, None, "{peers} peers, code {code:?}");
            assert_eq!(p.final_tick, 900, "{peers} peers: {p:?}");
            assert_eq!(p.final_hash, rest[0].final_hash);
            let took_over = p.stats.migrated_at.expect("a new host took over");
            // The host left at 6 s, about tick 350: the next host is in well within the 3 s
            // timeout a silent host gets.
            assert!(took_over < 350 + 120, "{peers} peers: migrated at tick {took_over}");
        }
    }
}
