//! The properties the fuzz targets check (`fuzz/`, nightly), as plain functions so that stable
//! `cargo test` replays the committed corpus (`tests/core/fuzz_corpus.rs`) through the very same
//! checks. Each takes arbitrary bytes and panics only when a property is broken.
//! May import: net::{messages, frame_code, discovery, secure}, baseline::wire, sim, record::replay, assets, render::model, arbitrary, postcard.

use std::net::SocketAddr;
use std::sync::OnceLock;

use crate::assets::Assets;
use crate::baseline::wire::Datagram;
use crate::net::discovery::DiscoveryPacket;
use crate::net::messages::{CodedFrames, CodedInputs, Frames, Inputs, Message, Packet, WireFrame, MAX_PACKET};
use crate::net::secure::{Inbound, Reject, Secure};
use crate::record::replay::{info, verify};
use crate::sim::hash::hash_bytes;
use crate::sim::input::{FrameInputs, BUTTONS_ALL};
use crate::sim::{Driver, RaceSetup, Sim};

fn assets() -> &'static Assets {
    static ASSETS: OnceLock<Assets> = OnceLock::new();
    ASSETS.get_or_init(|| Assets::embedded().expect("embedded assets"))
}

fn setup() -> &'static RaceSetup {
    static SETUP: OnceLock<RaceSetup> = OnceLock::new();
    SETUP.get_or_init(|| {
        assets()
            .setup("arena", &[("coupe", Driver::Bot), ("hatch", Driver::Human)], 1)
            .expect("setup")
    })
}

/// Equal, except that orientations are quantized to 16 bits and may move by a rounding step.
fn equivalent(a: &Datagram, b: &Datagram) -> bool {
    let close = |p: glam::Quat, q: glam::Quat| p.dot(q).abs() > 1.0 - 1e-6;
    match (a, b) {
        (Datagram::State(x), Datagram::State(y)) => {
            x.tick == y.tick
                && x.cars.len() == y.cars.len()
                && x.props.len() == y.props.len()
                && x.cars.iter().zip(&y.cars).all(|(c, d)| {
                    c.position == d.position
                        && (c.input, c.ack, c.progress) == (d.input, d.ack, d.progress)
                        && close(c.rotation, d.rotation)
                })
                && x.props.iter().zip(&y.props).all(|(c, d)| c.0 == d.0 && close(c.1, d.1))
        }
        _ => a == b,
    }
}

/// A decoded packet's coded inputs decode in full (the frames against a reference made of the
/// datagram's first bytes, as a receiver's may be anything), and re-encode to the same bits.
fn check_coded_inputs(message: &Message, data: &[u8]) {
    match message {
        Message::Frames(Frames { frames, .. }) => {
            let header = frames.check().expect("a decoded packet's frames are well-formed");
            let slots = header.slots as usize;
            let reference = WireFrame {
                inputs: (0..slots)
                    .map(|s| {
                        let b = |k: usize| data.get(4 * s + k).copied().unwrap_or(0);
                        [b(0), b(1), b(2), b(3) & BUTTONS_ALL]
                    })
                    .collect(),
                retire: 0,
            };
            if let Ok(decoded) = frames.decode(Some(&reference), 0) {
                assert_eq!(decoded.len(), header.count as usize);
                assert!(decoded
                    .iter()
                    .all(|f| f.inputs.len() == slots && f.retire >> slots == 0));
                let again = CodedFrames::encode(header.after_previous.then_some(&reference), &decoded)
                    .expect("decoded frames re-encode");
                assert_eq!(&again, frames, "the frames' code is not the one the encoder writes");
            }
        }
        Message::Inputs(Inputs { inputs, .. }) => {
            let decoded = inputs.decode().expect("a decoded packet's inputs decode");
            assert_eq!(
                &CodedInputs::encode(&decoded).expect("decoded inputs re-encode"),
                inputs
            );
        }
        _ => {}
    }
}

/// `packet_decode`: the lockstep, baseline and discovery decoders never panic, and what they
/// decode re-encodes (within the size limit) to an equivalent packet; the authenticated
/// channels never accept a stranger's bytes as data.
pub fn check_packet(data: &[u8]) {
    if let Ok(packet) = Packet::decode(data) {
        let bytes = packet.encode().expect("a decoded packet re-encodes");
        assert!(bytes.len() <= MAX_PACKET, "re-encoded to {} bytes", bytes.len());
        let again = Packet::decode(&bytes).expect("a re-encoded packet decodes");
        assert_eq!(again, packet, "re-encoding changed the packet");
        check_coded_inputs(&packet.message, data);
    }
    if let Ok(datagram) = Datagram::decode(data) {
        let bytes = datagram.encode().expect("a decoded datagram re-encodes");
        let again = Datagram::decode(&bytes).expect("a re-encoded datagram decodes");
        assert!(equivalent(&datagram, &again), "{datagram:?} became {again:?}");
    }
    if let Ok(found) = DiscoveryPacket::decode(data) {
        let bytes = found.encode().expect("a decoded discovery packet re-encodes");
        assert_eq!(DiscoveryPacket::decode(&bytes).as_ref(), Ok(&found));
    }
    // The authenticated channels drop anything from strangers without panicking or answering
    // anything but a well-formed handshake.
    let from = SocketAddr::from(([127, 0, 0, 9], 9));
    let mut host = Secure::host("FUZZ", [7; 32]);
    match host.open(0, from, data) {
        Inbound::Data(_) => panic!("a stranger's datagram was accepted as data"),
        Inbound::Handshake => assert!(host.take_outbox().len() <= 1),
        Inbound::Dropped(_) => assert!(host.take_outbox().is_empty(), "a dropped datagram was answered"),
    }
    let mut joiner = Secure::joiner("FUZZ", from);
    assert!(!matches!(joiner.open(0, from, data), Inbound::Data(_)));
}

/// Wraps `payload` in a snapshot header with the right magic, version, fingerprint, length and
/// checksum, so that fuzzing reaches the state decoder.
fn seal_snapshot(tick: u32, payload: &[u8]) -> Vec<u8> {
    use crate::sim::snapshot::{FORMAT_VERSION, MAGIC};
    let mut out = Vec::with_capacity(36 + payload.len());
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&[0, 0]);
    out.extend_from_slice(&tick.to_le_bytes());
    out.extend_from_slice(&setup().fingerprint().to_le_bytes());
    out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(&hash_bytes(payload).to_le_bytes());
    out.extend_from_slice(payload);
    out
}

/// A race of the fuzzing setup 40 ticks in: the valid state the structure-aware mutations edit.
fn running_sim() -> &'static Vec<u8> {
    static SNAPSHOT: OnceLock<Vec<u8>> = OnceLock::new();
    SNAPSHOT.get_or_init(|| {
        let mut sim = Sim::new(setup()).expect("the fuzzing setup builds");
        for _ in 0..40 {
            sim.step(&FrameInputs::neutral(2));
        }
        sim.snapshot()
    })
}

/// A valid snapshot whose state the bytes edit field by field: the race (laps, checkpoints,
/// each car's progress, the finish order), each car's controls, gear and engine, its wheels,
/// the bots' timers, and the moving bodies' poses and velocities (any bits): well-formed
/// states the decoder accepts, which only [`Sim::restore`]'s checks stand between and the
/// next step.
fn mutated_snapshot(data: &[u8]) -> Vec<u8> {
    let sim = Sim::restore(setup(), running_sim()).expect("a fresh snapshot restores");
    let mut u = arbitrary::Unstructured::new(data);
    sim.snapshot_edited(|parts| {
        for _ in 0..8 {
            match u.int_in_range(0..=11u8).unwrap_or(11) {
                n @ 0..=7 => edit_race(&mut u, parts.race, n),
                8 => {
                    let Some(car) = pick_mut(&mut u, parts.cars) else {
                        continue;
                    };
                    car.gear = u.arbitrary().unwrap_or(0);
                    car.engine_rpm = f32::from_bits(u.arbitrary().unwrap_or(0));
                    car.clutch = f32::from_bits(u.arbitrary().unwrap_or(0));
                }
                9 => {
                    let Some(car) = pick_mut(&mut u, parts.cars) else {
                        continue;
                    };
                    let Some(wheel) = pick_mut(&mut u, &mut car.wheels) else {
                        continue;
                    };
                    wheel.omega = f32::from_bits(u.arbitrary().unwrap_or(0));
                    wheel.compression = f32::from_bits(u.arbitrary().unwrap_or(0));
                    wheel.load = f32::from_bits(u.arbitrary().unwrap_or(0));
                    wheel.surface = u.arbitrary().unwrap_or(0);
                }
                10 => {
                    let Some(bot) = pick_mut(&mut u, parts.bots) else {
                        continue;
                    };
                    bot.recover_ticks = u.arbitrary().unwrap_or(0);
                    bot.shift_cooldown = u.arbitrary().unwrap_or(0);
                    bot.waypoint = u.arbitrary().unwrap_or(0);
                }
                _ => {
                    let Some(car) = pick_mut(&mut u, parts.cars) else {
                        continue;
                    };
                    let Some(body) = parts.physics.world.bodies.get_mut(car.body) else {
                        continue;
                    };
                    let mut f = || f32::from_bits(u.arbitrary().unwrap_or(0));
                    body.set_translation(glam::Vec3::new(f(), f(), f()), true);
                    body.set_linvel(glam::Vec3::new(f(), f(), f()), true);
                }
            }
        }
    })
}

/// One of `items`, by the bytes.
fn pick_mut<'a, T>(u: &mut arbitrary::Unstructured<'_>, items: &'a mut [T]) -> Option<&'a mut T> {
    let i = u.int_in_range(0..=items.len().saturating_sub(1)).unwrap_or(0);
    items.get_mut(i)
}

/// Edit `n` (0..=7) of a race state, by the bytes.
fn edit_race(u: &mut arbitrary::Unstructured<'_>, race: &mut crate::sim::race::RaceState, n: u8) {
    match n {
        0 => race.laps = u.arbitrary().unwrap_or(0),
        1 => race.checkpoints = u.arbitrary().unwrap_or(0),
        2 => race.finish_order.push(u.arbitrary().unwrap_or(0)),
        3 => race.over = !race.over,
        n => {
            let Some(car) = pick_mut(u, &mut race.cars) else { return };
            match n {
                4 => car.passed = u.arbitrary().unwrap_or(0),
                5 => car.laps = u.arbitrary().unwrap_or(0),
                6 => {
                    car.finished = !car.finished;
                    car.finish_tick = u.arbitrary().unwrap_or(0);
                }
                _ => car.progress_ticks.push(u.arbitrary().unwrap_or(0)),
            }
        }
    }
}

/// A race of the fuzzing setup at its second canonical tick: the compact snapshot whose moving
/// bodies `mutated_compact` edits.
fn canonical_sim() -> &'static Vec<u8> {
    static SNAPSHOT: OnceLock<Vec<u8>> = OnceLock::new();
    SNAPSHOT.get_or_init(|| {
        let mut sim = Sim::new(setup()).expect("the fuzzing setup builds");
        while sim.tick().0 < 2 * crate::sim::canonical::CANONICAL_TICKS {
            sim.step(&FrameInputs::neutral(2));
        }
        sim.snapshot()
    })
}

/// A valid compact snapshot whose records of the moving bodies the bytes edit (any bits into a
/// pose, a velocity or a sleep timer, enabled or asleep flipped, a record dropped or repeated,
/// another tick): well-formed payloads that only the rebuild's checks stand between and the
/// next step.
fn mutated_compact(data: &[u8]) -> Vec<u8> {
    use crate::sim::canonical::{Compact, CompactRef};
    use crate::sim::snapshot;
    let valid = canonical_sim();
    let Ok((header, payload)) = snapshot::unframe(valid, setup().fingerprint()) else {
        return valid.clone();
    };
    let Ok(mut c) = postcard::from_bytes::<Compact>(payload) else {
        return valid.clone();
    };
    let mut u = arbitrary::Unstructured::new(data);
    for _ in 0..8 {
        let i = u.int_in_range(0..=c.bodies.len().saturating_sub(1)).unwrap_or(0);
        let k = u.int_in_range(0..=6usize).unwrap_or(0);
        let v = f32::from_bits(u.arbitrary().unwrap_or(0));
        let op = u.int_in_range(0..=8u8).unwrap_or(8);
        let Some(body) = c.bodies.get_mut(i) else { continue };
        match op {
            0 => body.pose[k] = v,
            1 => body.linvel[k % 3] = v,
            2 => body.angvel[k % 3] = v,
            3 => body.enabled = !body.enabled,
            4 => body.activation.sleeping = !body.activation.sleeping,
            5 => body.activation.time_since_can_sleep = v,
            6 => {
                c.bodies.remove(i);
            }
            7 => {
                let again = body.clone();
                c.bodies.push(again);
            }
            _ => c.tick.0 = u.arbitrary().unwrap_or(0),
        }
    }
    let edited = CompactRef {
        tick: c.tick,
        cars: &c.cars,
        bots: &c.bots,
        race: &c.race,
        control: &c.control,
        bodies: &c.bodies,
    };
    snapshot::frame(header, &postcard::to_allocvec(&edited).unwrap_or_default())
}

/// `snapshot_restore`: a clean error or a state that hashes and steps. An odd first byte seals
/// the rest first (see `seal_snapshot`); a first byte of 2 mod 8 edits a valid state's race
/// instead (see `mutated_snapshot`), of 6 mod 8 a valid compact snapshot's moving bodies (see
/// `mutated_compact`).
pub fn check_snapshot(data: &[u8]) {
    let bytes = match data.split_first() {
        Some((flag, rest)) if flag & 1 == 1 => seal_snapshot(u32::from(*flag >> 1), rest),
        Some((flag, rest)) if flag & 7 == 2 => mutated_snapshot(rest),
        Some((flag, rest)) if flag & 7 == 6 => mutated_compact(rest),
        _ => data.to_vec(),
    };
    if let Ok(mut sim) = Sim::restore(setup(), &bytes) {
        let _ = sim.state_hash();
        // Steps enough to cross the finish gate logic and the standings with the state given.
        for _ in 0..3 {
            sim.step(&FrameInputs::neutral(2));
            let _ = sim.standings();
        }
        let _ = sim.state_hash();
    }
}

/// Wraps `body` as a replay file of the current format (magic, version, length, checksum).
fn seal_replay(body: &[u8]) -> Vec<u8> {
    crate::record::replay::seal(crate::record::replay::FORMAT_VERSION, body)
}

/// `replay_parse`: a clean error or a replay that verifies (agreeing or naming where it
/// diverges). An odd first byte seals the rest first; replays of more than 600 ticks are only
/// parsed, to keep each run short.
pub fn check_replay(data: &[u8]) {
    let sealed;
    let bytes = match data.split_first() {
        Some((flag, rest)) if flag & 1 == 1 => {
            sealed = seal_replay(rest);
            &sealed[..]
        }
        _ => data,
    };
    if let Ok((header, _)) = info(bytes) {
        if header.ticks <= 600 {
            // Verified means verified: a file that passes checked something, and left no more
            // of its end unchecked than one hash interval.
            if let Ok(report) = verify(bytes, assets()) {
                let checks = report.hashes_checked + report.keyframes_checked + u32::from(report.final_tick_checked);
                assert!(
                    report.divergence.is_some() || header.ticks == 0 || checks > 0,
                    "a replay of {} ticks verified with no check: {report:?}",
                    header.ticks
                );
                assert!(report.unchecked_ticks < header.hash_every.max(1), "{report:?}");
            }
        }
    }
}

/// A host and a joiner with their channel established (one SPAKE2 handshake per process), and
/// their addresses: each run of [`check_secure_channel`] starts from copies.
fn channel_pair() -> &'static (Secure, Secure, SocketAddr, SocketAddr) {
    static PAIR: OnceLock<(Secure, Secure, SocketAddr, SocketAddr)> = OnceLock::new();
    PAIR.get_or_init(|| {
        let (host_addr, joiner_addr) = (
            SocketAddr::from(([127, 0, 0, 1], 7000)),
            SocketAddr::from(([127, 0, 0, 2], 7001)),
        );
        let mut host = Secure::host("FUZZ", [7; 32]);
        let mut joiner = Secure::joiner("FUZZ", host_addr);
        for step in 0..20u64 {
            let now = step * 300;
            let mut to_host = joiner.drive(now);
            to_host.extend(joiner.take_outbox());
            for (_, d) in to_host {
                host.open(now, joiner_addr, &d);
            }
            let mut to_joiner = host.drive(now);
            to_joiner.extend(host.take_outbox());
            for (_, d) in to_joiner {
                joiner.open(now, host_addr, &d);
            }
            // The host's first data ends the joiner's handshake.
            if let Some(d) = host.seal(&joiner_addr, b"welcome") {
                joiner.open(now, host_addr, &d);
            }
        }
        assert!(
            host.has_channel(&joiner_addr) && joiner.has_channel(&host_addr),
            "handshake"
        );
        (host, joiner, host_addr, joiner_addr)
    })
}

/// `secure_channel`: on an established channel, the bytes choose payloads the joiner seals and
/// then what an attacker does with them (deliver, replay, reorder, flip a bit, truncate, send
/// from another address, reflect the host's own datagram back). The host accepts exactly the
/// genuine datagrams a reference replay window accepts, each once and with its payload, never
/// anything altered, and counts every datagram it drops.
pub fn check_secure_channel(data: &[u8]) {
    let (host0, joiner0, host_addr, joiner_addr) = channel_pair();
    let (Some(mut host), Some(mut joiner)) = (host0.try_clone(), joiner0.try_clone()) else {
        panic!("an established pair copies");
    };
    let mut u = arbitrary::Unstructured::new(data);
    let count = u.int_in_range(1..=24u8).unwrap_or(1);
    let mut sealed: Vec<(Vec<u8>, Vec<u8>)> = Vec::new();
    for _ in 0..count {
        let len = u.int_in_range(0..=80usize).unwrap_or(0);
        let payload = u.bytes(len).unwrap_or(&[]).to_vec();
        let d = joiner.seal(host_addr, &payload).expect("an established channel seals");
        sealed.push((payload, d));
    }
    let reflected = host.seal(joiner_addr, b"from the host").expect("seals");
    let stranger = SocketAddr::from(([127, 0, 0, 66], 7002));
    // The reference window: sequence k + 1 for the k-th sealed datagram (a fresh channel).
    let (mut highest, mut seen) = (0u64, std::collections::BTreeSet::new());
    for _ in 0..64 {
        let Ok(op) = u.int_in_range(0..=4u8) else { break };
        let k = u.int_in_range(0..=sealed.len() - 1).unwrap_or(0);
        let (payload, bytes) = &sealed[k];
        let before = host.stats().total_rejected();
        let got = match op {
            0 => {
                let seq = k as u64 + 1;
                let fresh = seq + 64 > highest && !seen.contains(&seq);
                let got = host.open(0, *joiner_addr, bytes);
                if fresh {
                    assert_eq!(got, Inbound::Data(payload.clone()), "a genuine datagram was refused");
                    seen.insert(seq);
                    highest = highest.max(seq);
                } else {
                    assert!(!matches!(got, Inbound::Data(_)), "a replay was accepted");
                }
                got
            }
            1 | 2 => {
                let mut bad = bytes.clone();
                if op == 1 {
                    let bit = u.int_in_range(0..=bad.len() * 8 - 1).unwrap_or(0);
                    bad[bit / 8] ^= 1 << (bit % 8);
                } else {
                    bad.truncate(u.int_in_range(0..=bad.len() - 1).unwrap_or(0));
                }
                let got = host.open(0, *joiner_addr, &bad);
                assert!(!matches!(got, Inbound::Data(_)), "an altered datagram was accepted");
                got
            }
            3 => {
                let got = host.open(0, stranger, bytes);
                assert_eq!(got, Inbound::Dropped(Reject::UnknownSender));
                got
            }
            _ => {
                let got = host.open(0, *joiner_addr, &reflected);
                assert_eq!(
                    got,
                    Inbound::Dropped(Reject::BadMac),
                    "a reflected datagram was accepted"
                );
                got
            }
        };
        let counted = host.stats().total_rejected() - before;
        match got {
            Inbound::Dropped(_) => assert_eq!(counted, 1, "a drop was not counted once"),
            _ => assert_eq!(counted, 0, "an accepted datagram was counted as dropped"),
        }
        // A handshake answer (a flipped kind byte can make a hello) stays an answer: no data.
        host.take_outbox();
    }
}

/// Arbitrary bytes as a car model (`car_model` target, feature `models`): a clean error that
/// names the file, or a model within every cap whose triangles index its own vertices, all
/// finite, read the same twice.
#[cfg(feature = "models")]
pub fn check_car_model(data: &[u8]) {
    use crate::render::model::load::{parse, MAX_EXTENT, MAX_TRIANGLES};
    match parse("fuzz.glb", data) {
        Err(e) => assert!(e.to_string().starts_with("fuzz.glb: "), "the error names the file: {e}"),
        Ok(model) => {
            assert!(!model.parts.is_empty() && model.triangles() <= MAX_TRIANGLES);
            for part in &model.parts {
                let m = &part.mesh;
                assert!(m.indices.len().is_multiple_of(3));
                assert!(m.indices.iter().all(|i| (*i as usize) < m.vertices.len()));
                assert!(m
                    .vertices
                    .iter()
                    .all(|v| v.position.iter().chain(&v.normal).all(|f| f.is_finite())));
            }
            let (lo, hi) = model.bounds;
            assert!((hi - lo).max_element() <= MAX_EXTENT);
            assert!(
                parse("fuzz.glb", data).expect("it read once") == model,
                "the same bytes, the same model"
            );
        }
    }
}

/// Arbitrary text as a track file (`track_file` target): a clean error, or a track that
/// validates and whose generation is the same twice (determinism of the road generator). The
/// text is read as UTF-8, invalid sequences replaced.
pub fn check_track_file(data: &[u8]) {
    let text = String::from_utf8_lossy(data);
    let Ok(table) = assets().surfaces.resolve() else {
        panic!("the embedded surfaces resolve");
    };
    let path = std::path::Path::new("fuzz.ron");
    match crate::assets::read_track(path, &text, &table) {
        Err(e) => assert!(!e.to_string().is_empty(), "an error says what is wrong"),
        Ok((track, _)) => {
            let (again, _) = crate::assets::read_track(path, &text, &table).expect("it read once");
            assert!(track == again, "the same file generates the same track");
            track.validate(&table).expect("a track that was read validates");
        }
    }
}
