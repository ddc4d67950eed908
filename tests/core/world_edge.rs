//! Issue 45, "nobody leaves the world": a car that drives off the world's edge or falls
//! through it is put back on the road by the sim itself, and guard rails stop cars. Before
//! this, rails and tyre walls were drawn only: a car at 73 km/h passed through the circuit's
//! rail, reached the edge of the ground and fell for good.

use glam::Vec3;
use lockrace::assets::Assets;
use lockrace::internals::sim::respawn::distance_to_line;
use lockrace::internals::sim::track::{Shape, TrackSpec};
use lockrace::sim::input::{FrameInputs, PlayerInput, BUTTON_AUTO};
use lockrace::sim::{Driver, Sim};

const TICK_HZ: u32 = 60;

/// Throttle held, no steering, the automatic gearbox.
const FLAT_OUT: PlayerInput = PlayerInput {
    steer: 0,
    throttle: 255,
    brake: 0,
    buttons: BUTTON_AUTO,
};

fn alone_on(assets: &Assets, track: &str) -> Sim {
    let laps = assets.laps_on(track, 3);
    let mut sim = Sim::new(&assets.setup(track, &[("coupe", Driver::Human)], laps).unwrap()).unwrap();
    // One tick, so the world's queries see its colliders.
    sim.step(&FrameInputs::neutral(1));
    sim
}

/// The track's ground: its widest static box, as (centre, full size). Independent of how the
/// sim draws its own bounds (those cover every collider).
fn ground(track: &TrackSpec) -> (Vec3, Vec3) {
    track
        .objects
        .iter()
        .filter(|o| o.mass.is_none() && o.surface.is_some())
        .filter_map(|o| match o.shape {
            Shape::Box { size } => Some((Vec3::from(o.position), Vec3::from(size))),
            _ => None,
        })
        .max_by(|a, b| (a.1.x * a.1.z).total_cmp(&(b.1.x * b.1.z)))
        .expect("every shipped track has a ground box")
}

/// Past the ground's edge, or more than a metre under its top.
fn out_of_world(ground: (Vec3, Vec3), at: Vec3) -> bool {
    let (centre, size) = ground;
    let top = centre.y + size.y * 0.5;
    (at.x - centre.x).abs() > size.x * 0.5 || (at.z - centre.z).abs() > size.z * 0.5 || at.y < top - 1.0
}

#[test]
fn a_car_flat_out_from_the_grid_never_stays_out_of_the_world() {
    let assets = Assets::embedded().unwrap();
    let mut left_the_world = 0;
    for (name, track) in &assets.tracks {
        let mut sim = alone_on(&assets, name);
        let ground = ground(track);
        let line = track.bot_line();
        let frame = FrameInputs {
            inputs: vec![FLAT_OUT],
            retire: 0,
        };
        // (ticks out in a row, the longest such run, the tick it last left the world)
        let (mut out_for, mut longest, mut left_at) = (0u32, 0u32, None::<u32>);
        for _ in 0..45 * TICK_HZ {
            sim.step(&frame);
            let at = sim.car_view(0).unwrap().position;
            let tick = sim.tick().0;
            if out_of_world(ground, at) {
                out_for += 1;
                left_at.get_or_insert(tick);
            } else {
                out_for = 0;
            }
            longest = longest.max(out_for);
            if let Some(left) = left_at {
                let on_road = !out_of_world(ground, at) && distance_to_line(&line, at) < 9.0;
                if on_road {
                    left_at = None;
                    left_the_world += 1;
                } else {
                    assert!(
                        tick - left < 5 * TICK_HZ,
                        "{name}: not back on the road 5 s after leaving the world (at {at})"
                    );
                }
            }
        }
        assert!(
            longest <= 2 * TICK_HZ,
            "{name}: out of the world for {longest} ticks in a row"
        );
    }
    // The test must see the rule work, not only cars that stayed in.
    assert!(left_the_world > 0, "no car ever left the world: the test saw nothing");
}

/// The sides of a barrier's line, the road's first: its normal toward the racing line.
fn road_side(line: &[Vec3], at: Vec3, yaw_deg: f32) -> Vec3 {
    let yaw = yaw_deg.to_radians();
    let along = Vec3::new(yaw.sin(), 0.0, yaw.cos());
    let across = Vec3::Y.cross(along);
    if distance_to_line(line, at + across * 10.0) < distance_to_line(line, at - across * 10.0) {
        across
    } else {
        -across
    }
}

#[test]
fn a_car_driven_at_a_guard_rail_at_100_kmh_stops_at_it() {
    let assets = Assets::embedded().unwrap();
    let mut tried = 0;
    for (name, track) in &assets.tracks {
        let rails: Vec<_> = track.barriers.iter().filter(|b| b.surface == "metal").collect();
        let line = track.bot_line();
        // Eight rails spread along the track, the first included.
        for rail in rails.iter().step_by(rails.len().div_ceil(8).max(1)) {
            let at = Vec3::from(rail.position);
            let toward_road = road_side(&line, at, rail.yaw);
            let mut sim = alone_on(&assets, name);
            sim.launch_car(0, at + toward_road * 15.0, -toward_road, 100.0 / 3.6)
                .expect("the road in front of the rail has ground");
            let frame = FrameInputs {
                inputs: vec![FLAT_OUT],
                retire: 0,
            };
            let mut deepest = f32::NEG_INFINITY;
            for _ in 0..3 * TICK_HZ {
                sim.step(&frame);
                let p = sim.car_view(0).unwrap().position;
                deepest = deepest.max((p - at).dot(-toward_road));
            }
            // The car's centre, half a car behind its nose, must stay on the road's side.
            assert!(
                deepest < 0.0,
                "{name}: the car's centre went {deepest:.2} m past the rail at {at}"
            );
            tried += 1;
        }
    }
    assert!(tried >= 8, "only {tried} rails tried");
}
