//! The canonical ticks and their compact snapshots: small, exact (a restore continues bit for
//! bit: `determinism.rs` compares every later hash), refused clearly when damaged or edited,
//! and a rebuild that keeps every moving body as it was (sleep included).

use crate::common;

use lockrace::internals::sim::canonical::{self, BlankWorld, CANONICAL_TICKS};
use lockrace::internals::sim::snapshot::{SnapshotError, COMPACT_VERSION, FORMAT_VERSION, HEADER_LEN};
use lockrace::sim::input::FrameInputs;
use lockrace::sim::Sim;

fn version(bytes: &[u8]) -> u16 {
    u16::from_le_bytes([bytes[8], bytes[9]])
}

fn race_at(track: &str, cars: u8, tick: u32) -> Sim {
    let setup = common::bot_setup(track, cars, 3);
    let mut sim = Sim::new(&setup).unwrap();
    let frame = FrameInputs::neutral(cars);
    while sim.tick().0 < tick {
        sim.step(&frame);
    }
    sim
}

#[test]
fn a_canonical_ticks_snapshot_is_compact_and_under_4_kib() {
    // The goal: an 8-car snapshot under 4 KiB compressed (the whole state of the
    // circuit is some 186 kB raw, 93 kB lz4, most of it the track's static colliders).
    for track in common::TRACKS {
        let mut sim = race_at(track, 8, 1200 - 1);
        let whole = sim.snapshot();
        assert_eq!(version(&whole), FORMAT_VERSION, "{track}: tick 1199 is not canonical");
        sim.step(&FrameInputs::neutral(8));
        let compact = sim.snapshot();
        assert_eq!(version(&compact), COMPACT_VERSION, "{track}: tick 1200");
        let lz4 = lz4_flex::compress_prepend_size(&compact).len();
        assert!(
            compact.len() <= 4096 && lz4 <= 4096,
            "{track}: {} raw, {lz4} lz4",
            compact.len()
        );
        assert!(
            compact.len() * 4 < whole.len(),
            "{track}: {} against {}",
            compact.len(),
            whole.len()
        );
        // A restored race snapshots the same tick to the same bytes.
        let restored = sim.restore_like(&compact).unwrap();
        assert_eq!(restored.snapshot(), compact, "{track}");
        assert_eq!(restored.state_hash(), sim.state_hash(), "{track}");
        assert_eq!(restored.tick_hash(), sim.tick_hash(), "{track}");
    }
}

#[test]
fn sixteen_cars_restore_from_a_compact_snapshot_and_race_on_bit_for_bit() {
    let mut sim = race_at("circuit", 16, 21 * CANONICAL_TICKS);
    let bytes = sim.snapshot();
    assert_eq!(version(&bytes), COMPACT_VERSION);
    assert!(bytes.len() < 6 * 1024, "{} bytes", bytes.len());
    let mut restored = Sim::restore(sim.setup(), &bytes).unwrap();
    let frame = FrameInputs::neutral(16);
    for _ in 0..2 * CANONICAL_TICKS {
        sim.step(&frame);
        restored.step(&frame);
        assert_eq!(restored.tick_hash(), sim.tick_hash(), "tick {}", sim.tick().0);
    }
    assert_eq!(restored.state_hash(), sim.state_hash());
}

#[test]
fn an_edited_or_damaged_compact_snapshot_is_refused_with_a_clear_error() {
    let setup = common::bot_setup("circuit", 4, 3);
    let sim = race_at("circuit", 4, 2 * CANONICAL_TICKS);
    let bytes = sim.snapshot();
    assert_eq!(version(&bytes), COMPACT_VERSION);
    let with_header_tick = |tick: u32| {
        // The header is not under the payload's checksum: an edited tick reaches the decoder.
        let mut b = bytes.clone();
        b[12..16].copy_from_slice(&tick.to_le_bytes());
        b
    };
    for tick in [2 * CANONICAL_TICKS + 1, 3 * CANONICAL_TICKS, 0, u32::MAX] {
        let err = Sim::restore(&setup, &with_header_tick(tick)).err();
        assert!(
            matches!(&err, Some(SnapshotError::Inconsistent(m)) if m.contains("canonical")),
            "header tick {tick}: {err:?}"
        );
    }
    // Read as a whole state, the compact payload does not decode.
    let mut as_whole = bytes.clone();
    as_whole[8..10].copy_from_slice(&FORMAT_VERSION.to_le_bytes());
    assert!(matches!(sim.restore_like(&as_whole), Err(SnapshotError::Decode(_))));
    // And a whole state read as compact does not either.
    let mut later = race_at("circuit", 4, 2 * CANONICAL_TICKS + 1).snapshot();
    later[8..10].copy_from_slice(&COMPACT_VERSION.to_le_bytes());
    assert!(sim.restore_like(&later).is_err());
    let mut damaged = bytes.clone();
    damaged[HEADER_LEN + 10] ^= 0x40;
    assert_eq!(sim.restore_like(&damaged).err(), Some(SnapshotError::Checksum));
    for cut in [0, 10, HEADER_LEN, bytes.len() - 1] {
        assert!(sim.restore_like(&bytes[..cut]).is_err(), "cut at {cut}");
    }
    let other = common::bot_setup("circuit", 5, 3);
    assert!(matches!(Sim::restore(&other, &bytes), Err(SnapshotError::Setup { .. })));
}

#[test]
fn a_rebuild_keeps_every_moving_body_as_it_was_and_refuses_unsound_records() {
    let sim = race_at("circuit", 8, 1000);
    let physics = sim.physics();
    let records = canonical::records(physics);
    // The blank is the race as built; rebuilt with this tick's records, the bodies are this
    // tick's, their sleep timers included, except that a body asleep goes in awake and
    // eligible for sleep (rapier puts it back to sleep in the step: the test below).
    let blank = BlankWorld::of(Sim::new(sim.setup()).unwrap().physics());
    assert_eq!(blank.moving() as usize, records.len());
    assert!(
        records.iter().any(|r| r.activation.sleeping),
        "none asleep at tick 1000"
    );
    let mut expected = records.clone();
    for r in expected.iter_mut().filter(|r| r.activation.sleeping) {
        r.activation.sleeping = false;
        r.activation.time_since_can_sleep = r.activation.time_since_can_sleep.max(r.activation.time_until_sleep);
    }
    let rebuilt = blank.rebuild(&records).unwrap();
    assert_eq!(canonical::records(&rebuilt), expected);

    let refusal = |records: &[canonical::BodyRecord]| blank.rebuild(records).err().unwrap_or_default();
    let mut short = records.clone();
    short.pop();
    assert!(refusal(&short).contains("moving bodies"), "{}", refusal(&short));
    let mut nan = records.clone();
    nan[3].linvel[1] = f32::NAN;
    assert!(refusal(&nan).contains("moving body 3"), "{}", refusal(&nan));
    let mut far = records.clone();
    far[1].pose[0] = 1.0e9;
    assert!(refusal(&far).contains("out-of-range"), "{}", refusal(&far));
    let mut fast = records.clone();
    fast[2].angvel[2] = -3.0e5;
    assert!(refusal(&fast).contains("moving body 2"), "{}", refusal(&fast));
    let mut skewed = records.clone();
    skewed[0].pose[6] *= 2.0;
    assert!(refusal(&skewed).contains("unit"), "{}", refusal(&skewed));
}

#[test]
fn resting_bodies_sleep_through_the_canonical_ticks_where_they_lie() {
    // Props come to rest and fall asleep. A rebuilt world wakes them (rapier wakes a body at a
    // contact's start, and in a fresh world every contact starts); the sim puts them back to
    // sleep where they lay, so they neither drift nor stay awake.
    let mut sim = race_at("circuit", 8, 20 * CANONICAL_TICKS - 1);
    let sleepers = |sim: &Sim| -> Vec<(usize, [f32; 7])> {
        canonical::records(sim.physics())
            .iter()
            .enumerate()
            .filter(|(_, r)| r.activation.sleeping)
            .map(|(i, r)| (i, r.pose))
            .collect()
    };
    let before = sleepers(&sim);
    assert!(
        before.len() >= 5,
        "{} bodies asleep at tick {}",
        before.len(),
        sim.tick().0
    );
    while sim.tick().0 < 24 * CANONICAL_TICKS + 1 {
        sim.step(&FrameInputs::neutral(8));
        assert_eq!(sleepers(&sim), before, "at tick {}", sim.tick().0);
    }
}

#[test]
fn regression_a_snapshot_padded_after_its_state_is_refused() {
    // Issue 41: bytes after the encoded state were ignored, so a padded keyframe (resealed with
    // its checksum) still restored. Both formats: the compact one of a canonical tick, the
    // whole state of any other.
    for tick in [CANONICAL_TICKS * 4, CANONICAL_TICKS * 4 + 7] {
        let sim = race_at("arena", 2, tick);
        let bytes = sim.snapshot();
        let setup = common::bot_setup("arena", 2, 3);
        assert!(
            Sim::restore(&setup, &bytes).is_ok(),
            "tick {tick}: the snapshot as made restores"
        );
        let (header, payload) = lockrace::internals::sim::snapshot::unframe(&bytes, sim.fingerprint()).unwrap();
        let mut padded = payload.to_vec();
        padded.extend_from_slice(&[0; 16]);
        let resealed = lockrace::internals::sim::snapshot::frame(header, &padded);
        let refused = Sim::restore(&setup, &resealed).map(|_| ()).unwrap_err().to_string();
        assert!(refused.contains("after"), "tick {tick}: {refused}");
    }
}

/// Issue 41, item 5: a whole-state snapshot (any tick but a canonical one; a host's resync, a
/// new host's, a keyframe) was trusted for its physics world entirely, and neither format
/// checked wheels, gears or bots. Each edit below, sealed like a real snapshot, is refused.
#[test]
fn regression_a_whole_state_snapshot_is_checked_like_a_compact_one() {
    use lockrace::sim::StateParts;
    use rapier3d::prelude::ColliderBuilder;
    let setup = common::bot_setup("circuit", 4, 3);
    let sim = race_at("circuit", 4, CANONICAL_TICKS * 10 + 7);
    assert!(
        Sim::restore(&setup, &sim.snapshot_edited(|_| {})).is_ok(),
        "untouched, it restores"
    );
    type Edit = Box<dyn Fn(StateParts<'_>)>;
    let edits: Vec<(&str, Edit)> = vec![
        (
            "a wall across the road",
            Box::new(|p: StateParts<'_>| {
                p.physics
                    .world
                    .insert_collider(ColliderBuilder::cuboid(50.0, 5.0, 0.5), None);
            }),
        ),
        (
            "the ground moved",
            Box::new(|p: StateParts<'_>| {
                let (h, _) = p
                    .physics
                    .world
                    .colliders
                    .iter()
                    .find(|(_, c)| c.parent().is_none())
                    .unwrap();
                let c = p.physics.world.colliders.get_mut(h).unwrap();
                c.set_translation(c.translation() + glam::Vec3::Y * 3.0);
            }),
        ),
        (
            "a car 1e9 m away",
            Box::new(|p: StateParts<'_>| {
                let body = p.physics.world.bodies.get_mut(p.cars[1].body).unwrap();
                body.set_translation(glam::Vec3::splat(1e9), true);
            }),
        ),
        (
            "a wheel spinning NaN",
            Box::new(|p: StateParts<'_>| p.cars[0].wheels[2].omega = f32::NAN),
        ),
        (
            "a wheel on no surface",
            Box::new(|p: StateParts<'_>| p.cars[2].wheels[0].surface = 999),
        ),
        (
            "a tyre load of 1e20 N",
            Box::new(|p: StateParts<'_>| p.cars[3].wheels[1].load = 1e20),
        ),
        ("ninth gear", Box::new(|p: StateParts<'_>| p.cars[1].gear = 9)),
        (
            "an engine at 1e9 rpm",
            Box::new(|p: StateParts<'_>| p.cars[0].engine_rpm = 1e9),
        ),
        (
            "a bot reversing for 18 minutes",
            Box::new(|p: StateParts<'_>| p.bots[0].recover_ticks = 65_000),
        ),
    ];
    for (what, edit) in &edits {
        let bytes = sim.snapshot_edited(edit);
        let refused = Sim::restore(&setup, &bytes).map(|_| ());
        assert!(refused.is_err(), "{what}: restored");
    }
}
