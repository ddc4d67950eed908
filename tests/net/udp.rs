//! Lockstep over real UDP sockets on 127.0.0.1 (port 0), and a host that keeps racing while a
//! rogue endpoint floods it with random, truncated and mutated packets.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use lockrace::assets::Assets;
use lockrace::internals::net::messages::{
    CodedFrames, CodedInputs, Frames, Inputs, Message, Packet, ResyncRequest, SetupDesc, WireFrame,
};
use lockrace::internals::transport::memory::{Faults, MemoryNet};
use lockrace::net::session::{RefuseReason, Session, SessionConfig};
use lockrace::peer::node::{InputSource, Node, NodeError};
use lockrace::sim::time::Tick;
use lockrace::transport::udp::UdpTransport;
use lockrace::transport::Transport;

fn desc(players: u8) -> SetupDesc {
    SetupDesc {
        track: "arena".into(),
        laps: 1,
        cars: (0..players)
            .map(|i| (["coupe", "hatch"][i as usize % 2].into(), false))
            .collect(),
        start: lockrace::internals::net::messages::StartRules::NONE,
    }
}

fn config(assets: &Assets) -> SessionConfig {
    SessionConfig {
        assets: assets.fingerprint(),
        session_id: 0x5eed,
        ..SessionConfig::default()
    }
}

#[test]
fn four_peers_over_udp_loopback_finish_with_equal_hashes() {
    let assets = Assets::embedded().unwrap();
    let end = 240;
    let localhost: SocketAddr = "127.0.0.1:0".parse().unwrap();
    let host_transport = UdpTransport::bind(localhost).unwrap();
    let host_addr = host_transport.local_addr();
    let mut nodes = vec![Node::new(
        Session::host(config(&assets), desc(4), Some(0)),
        host_transport,
        InputSource::Pattern(1),
    )
    .with_end_tick(Some(end))];
    for i in 1..4u8 {
        let session = Session::join(config(&assets), host_addr, &format!("p{i}"), "coupe", false);
        nodes.push(
            Node::new(
                session,
                UdpTransport::bind(localhost).unwrap(),
                InputSource::Pattern(i as u64),
            )
            .with_end_tick(Some(end)),
        );
    }
    let start = Instant::now();
    let mut started = false;
    // Bounded: 30 s of wall time at most (the race itself is 4 s).
    while start.elapsed() < Duration::from_secs(30) {
        let now = start.elapsed().as_millis() as u64;
        for node in nodes.iter_mut() {
            node.pump(now, &assets);
        }
        if !started && nodes[0].session.connected_peers() == 3 {
            if let Some(mut host) = nodes[0].session.as_host() {
                host.start(now);
            }
            started = true;
        }
        if started && nodes.iter().all(|n| n.done()) && nodes[0].session.all_peers_have(Tick(end)) {
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let results: Vec<_> = nodes.iter().map(|n| n.result()).collect();
    for (i, r) in results.iter().enumerate() {
        assert!(r.error.is_none(), "peer {i}: {:?}", r.error);
        assert_eq!(r.final_tick, end, "peer {i} did not reach the end: {r:?}");
        assert_eq!(r.final_hash, results[0].final_hash, "peer {i} differs");
        assert!(r.stats.bytes_sent > 0 && r.stats.packets_received > 0);
    }
}

#[test]
fn a_flooded_host_races_on_and_counts_the_rejections() {
    let assets = Assets::embedded().unwrap();
    let end = 300;
    let net = MemoryNet::new(
        5,
        Faults {
            latency_ms: 5,
            ..Faults::default()
        },
    );
    let host_end = net.endpoint(1);
    let host_addr = host_end.local_addr();
    let mut host = Node::new(
        Session::host(config(&assets), desc(2), Some(0)),
        host_end,
        InputSource::Pattern(3),
    )
    .with_end_tick(Some(end));
    let mut peer = Node::new(
        Session::join(config(&assets), host_addr, "p1", "hatch", false),
        net.endpoint(2),
        InputSource::Pattern(4),
    )
    .with_end_tick(Some(end));
    let mut rogue = net.endpoint(9);
    let mut rng = fastrand::Rng::with_seed(77);
    let valid = [
        Packet {
            session: 0x5eed,
            message: Message::Inputs(Inputs {
                race: 0,
                first_tick: 10,
                inputs: CodedInputs::encode(&[[1, 2, 3, 0]; 20]).unwrap(),
                frames_below: -5,
            }),
        },
        Packet {
            session: 0x5eed,
            message: Message::Frames(Frames {
                race: 0,
                first_tick: 0,
                frames: CodedFrames::encode(
                    None,
                    &vec![
                        WireFrame {
                            inputs: vec![[0; 4]; 2],
                            retire: 0
                        };
                        4
                    ],
                )
                .unwrap(),
                hashes: vec![],
                tick_hashes: Some(lockrace::internals::net::messages::TickHashes {
                    first: 3,
                    hashes: vec![[1, 2, 3, 4]; 2],
                }),
                inputs_below: 0,
                input_delay: 0,
            }),
        },
        Packet {
            session: 0x5eed,
            message: Message::ResyncRequest(ResyncRequest { tick: 3 }),
        },
    ];
    let mut sent = 0u32;
    let mut started = false;
    for now in 0..60_000u64 {
        net.set_time(now);
        host.pump(now, &assets);
        peer.pump(now, &assets);
        if !started && host.session.connected_peers() == 1 {
            if let Some(mut host) = host.session.as_host() {
                host.start(now);
            }
            started = true;
        }
        if started && now % 2 == 0 {
            for _ in 0..3 {
                let bytes: Vec<u8> = match rng.u8(0..3) {
                    0 => (0..rng.usize(0..1300)).map(|_| rng.u8(..)).collect(),
                    1 => {
                        let b = valid[rng.usize(..valid.len())].encode().unwrap();
                        b[..rng.usize(..b.len())].to_vec()
                    }
                    _ => {
                        let mut b = valid[rng.usize(..valid.len())].encode().unwrap();
                        let i = rng.usize(..b.len());
                        b[i] ^= rng.u8(1..);
                        b
                    }
                };
                let _ = rogue.send_to(host_addr, &bytes);
                sent += 1;
            }
        }
        if started && host.done() && peer.done() && host.session.all_peers_have(Tick(end)) {
            break;
        }
    }
    let (h, p) = (host.result(), peer.result());
    assert!(sent > 1000, "the flood was {sent} packets");
    assert_eq!(
        (h.final_tick, &h.final_hash),
        (p.final_tick, &p.final_hash),
        "host {h:?}\npeer {p:?}"
    );
    assert_eq!(h.final_tick, end);
    assert!(
        h.stats.packets_rejected > sent as u64 / 2,
        "rejected {} of {sent}",
        h.stats.packets_rejected
    );
    assert_eq!(p.stats.desyncs_detected, 0);
}

#[test]
fn the_lobby_relays_chat_tracks_readiness_and_refuses_with_reasons() {
    let assets = Assets::embedded().unwrap();
    let net = MemoryNet::new(9, Faults::default());
    let host_end = net.endpoint(1);
    let host_addr = host_end.local_addr();
    let mut host_config = config(&assets);
    host_config.known_cars = vec!["coupe".into(), "hatch".into()];
    let mut host = Node::new(
        Session::host(host_config, desc(3), Some(0)),
        host_end,
        InputSource::Neutral,
    );
    let mut ann = Node::new(
        Session::join(config(&assets), host_addr, "ann", "hatch", false),
        net.endpoint(2),
        InputSource::Neutral,
    );
    let mut tank = Node::new(
        Session::join(config(&assets), host_addr, "bob", "tank", false),
        net.endpoint(3),
        InputSource::Neutral,
    );
    let mut other = config(&assets);
    other.assets ^= 1;
    let mut stranger = Node::new(
        Session::join(other, host_addr, "eve", "coupe", false),
        net.endpoint(4),
        InputSource::Neutral,
    );
    let pump_all =
        |now: &mut u64, nodes: &mut [&mut Node<lockrace::internals::transport::memory::MemoryEndpoint>], ms: u64| {
            for _ in 0..ms {
                net.set_time(*now);
                for n in nodes.iter_mut() {
                    n.pump(*now, &assets);
                }
                *now += 1;
            }
        };
    let mut now = 0;
    ann.session.set_ready(false);
    pump_all(&mut now, &mut [&mut host, &mut ann, &mut tank, &mut stranger], 800);
    assert!(
        matches!(&tank.error, Some(NodeError::Refused(RefuseReason::Host(r))) if r.contains("unknown car \"tank\"")),
        "{:?}",
        tank.error
    );
    assert!(
        matches!(&stranger.error, Some(NodeError::Refused(RefuseReason::Host(r))) if r.contains("assets differ")),
        "{:?}",
        stranger.error
    );
    assert_eq!(host.session.joined_players(), 1);
    assert!(!host.session.all_ready());
    assert!(
        ann.lobby
            .iter()
            .any(|e| e.nick == "ann" && e.slot == Some(1) && !e.ready),
        "{:?}",
        ann.lobby
    );
    ann.session.set_ready(true);
    ann.session.chat("hello\u{7}world");
    pump_all(&mut now, &mut [&mut host, &mut ann], 800);
    assert!(host.session.all_ready());
    assert_eq!(
        host.chat,
        vec![("ann".to_string(), "helloworld".to_string())],
        "control characters are dropped"
    );
    assert_eq!(
        ann.chat,
        vec![("ann".to_string(), "helloworld".to_string())],
        "the host relays to everyone"
    );
    assert!(ann.lobby.iter().any(|e| e.nick == "ann" && e.ready));
    // The joiner's car choice is in the race the host will start.
    assert_eq!(host.session.setup().unwrap().cars[1].0, "hatch");
}

#[test]
fn a_spectator_joins_a_running_race_from_a_snapshot_and_ends_in_sync() {
    let assets = Assets::embedded().unwrap();
    let end = 900;
    let net = MemoryNet::new(
        21,
        Faults {
            latency_ms: 10,
            jitter_ms: 5,
            loss: 0.05,
            ..Faults::default()
        },
    );
    let host_end = net.endpoint(1);
    let host_addr = host_end.local_addr();
    let mut host = Node::new(
        Session::host(config(&assets), desc(2), Some(0)),
        host_end,
        InputSource::Pattern(1),
    )
    .with_end_tick(Some(end));
    let mut player = Node::new(
        Session::join(config(&assets), host_addr, "pat", "coupe", false),
        net.endpoint(2),
        InputSource::Pattern(2),
    )
    .with_end_tick(Some(end));
    let mut watcher = Node::new(
        Session::join(config(&assets), host_addr, "sam", "coupe", true),
        net.endpoint(3),
        InputSource::Neutral,
    )
    .with_end_tick(Some(end))
    .with_recording(true);
    let mut started = false;
    for now in 0..60_000u64 {
        net.set_time(now);
        host.pump(now, &assets);
        player.pump(now, &assets);
        // The spectator arrives 6 s into the race.
        if started && now > 6_500 {
            watcher.pump(now, &assets);
        }
        if !started && host.session.joined_players() == 1 && host.session.all_ready() {
            if let Some(mut host) = host.session.as_host() {
                host.start(now);
            }
            started = true;
        }
        if started
            && now > 6_500
            && host.done()
            && player.done()
            && watcher.done()
            && host.session.all_peers_have(Tick(end))
        {
            break;
        }
    }
    let (h, p, w) = (host.result(), player.result(), watcher.result());
    assert_eq!(w.final_tick, end, "{w:?}");
    assert_eq!(w.final_hash, h.final_hash);
    assert_eq!(p.final_hash, h.final_hash);
    assert!(w.stats.resyncs >= 1, "the spectator started from a snapshot: {w:?}");
    assert_eq!(w.stats.desyncs_detected, 0);
    // Its recording would lack the race before it joined: none is offered (it was a 0-tick
    // replay), and the tick it joined at says why.
    assert!(watcher.recording().is_none());
    assert!(
        watcher.recording_gap().is_some_and(|t| t > 300),
        "{:?}",
        watcher.recording_gap()
    );
}
