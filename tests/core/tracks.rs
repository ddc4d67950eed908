//! The shipped tracks and cars, and tracks built from a centre line: every track generates and
//! validates, bots finish every track in every car, the road has no seam, the figure-eight's
//! bridge carries cars on both levels, and each kind of malformed track file is a clear error.

use std::path::Path;

use lockrace::assets::{read_track, AssetError, Assets};
use lockrace::sim::input::FrameInputs;
use lockrace::sim::{Driver, Sim};

const TRACKS: [&str; 6] = ["arena", "circuit", "eight", "hillside", "oval", "rally"];
const CARS: [&str; 5] = ["coupe", "gt", "hatch", "kart", "rally"];

fn laps_of(assets: &Assets, track: &str) -> u8 {
    if assets.tracks[track].point_to_point {
        1
    } else {
        3
    }
}

#[test]
fn six_tracks_and_five_cars_ship_and_every_track_has_a_grid_of_16() {
    let assets = Assets::embedded().unwrap();
    assert_eq!(assets.tracks.keys().map(String::as_str).collect::<Vec<_>>(), TRACKS);
    assert_eq!(assets.cars.keys().map(String::as_str).collect::<Vec<_>>(), CARS);
    for (name, track) in &assets.tracks {
        assert!(track.grid.len() >= 16, "{name}: {} grid slots", track.grid.len());
        assert!(track.default_laps >= 1, "{name}");
    }
    assert!(assets.tracks["rally"].point_to_point);
    assert_eq!(assets.tracks["rally"].default_laps, 1);
}

#[test]
fn bots_finish_every_track_in_every_car() {
    let assets = Assets::embedded().unwrap();
    for track in TRACKS {
        let laps = laps_of(&assets, track);
        let slots: Vec<(&str, Driver)> = CARS.iter().map(|c| (*c, Driver::Bot)).collect();
        let setup = assets.setup(track, &slots, laps).unwrap();
        let mut sim = Sim::new(&setup).unwrap();
        let frame = FrameInputs::neutral(CARS.len() as u8);
        // Three laps of the longest track take bots under 3 minutes.
        while !sim.is_over() && sim.tick().0 < 60 * 240 {
            sim.step(&frame);
        }
        let unfinished: Vec<&str> = sim
            .race()
            .cars
            .iter()
            .zip(CARS)
            .filter(|(c, _)| !c.finished)
            .map(|(_, name)| name)
            .collect();
        assert!(
            unfinished.is_empty(),
            "{track}: {unfinished:?} did not finish {laps} laps in 4 minutes"
        );
    }
}

/// The largest change of a car's vertical velocity from one tick to the next while a bot
/// drives `ticks` ticks of `track`, counted only while it is on the road: within 4 m of the
/// racing line over the ground and 1.5 m of its height (m/s).
fn largest_vertical_jolt(assets: &Assets, track: &str, ticks: u32) -> f32 {
    let line: Vec<glam::Vec3> = assets.tracks[track]
        .racing_line
        .iter()
        .map(|p| glam::Vec3::from(*p))
        .collect();
    let on_road = |p: glam::Vec3| {
        line.windows(2).any(|w| {
            let (a, b) = (w[0], w[1]);
            let ab = (b - a).with_y(0.0);
            let t = ((p - a).with_y(0.0).dot(ab) / ab.length_squared().max(1e-6)).clamp(0.0, 1.0);
            let q = a + (b - a) * t;
            (p - q).with_y(0.0).length() < 4.0 && (p.y - q.y).abs() < 1.5
        })
    };
    let setup = assets.setup(track, &[("coupe", Driver::Bot)], 1).unwrap();
    let mut sim = Sim::new(&setup).unwrap();
    let frame = FrameInputs::neutral(1);
    // Let the car settle on its springs after the drop onto the grid.
    for _ in 0..120 {
        sim.step(&frame);
    }
    let mut last = sim.car_view(0).unwrap().velocity.y;
    let mut worst = 0.0f32;
    for _ in 0..ticks {
        sim.step(&frame);
        let car = sim.car_view(0).unwrap();
        let vy = car.velocity.y;
        if on_road(car.position) {
            worst = worst.max((vy - last).abs());
        }
        last = vy;
    }
    worst
}

#[test]
fn a_car_driving_the_generated_road_feels_no_seam() {
    let assets = Assets::embedded().unwrap();
    // The hillside climbs and banks; the oval banks at 20 degrees.
    for track in ["hillside", "oval"] {
        let jolt = largest_vertical_jolt(&assets, track, 60 * 25);
        assert!(jolt < 0.25, "{track}: a jolt of {jolt:.3} m/s in one tick");
    }
    // The check can fail: a 4 cm ridge across the hillside's main straight (what a seam
    // between two boxes of slightly different heights is) jolts the same car more.
    let mut ridged = assets.clone();
    let hillside = ridged.tracks.get_mut("hillside").unwrap();
    let mut ridge = hillside.objects[0].clone();
    ridge.shape = lockrace::internals::sim::track::Shape::Box { size: [30.0, 0.1, 0.4] };
    ridge.position = [0.0, 0.01, 30.0];
    ridge.surface = Some("asphalt".into());
    hillside.objects.push(ridge);
    let jolt = largest_vertical_jolt(&ridged, "hillside", 60 * 5);
    assert!(jolt >= 0.25, "the ridge gave only {jolt:.3} m/s");
}

#[test]
fn the_bridge_carries_cars_on_both_levels() {
    let assets = Assets::embedded().unwrap();
    let slots: Vec<(&str, Driver)> = (0..4).map(|_| ("coupe", Driver::Bot)).collect();
    let setup = assets.setup("eight", &slots, 2).unwrap();
    let mut sim = Sim::new(&setup).unwrap();
    let frame = FrameInputs::neutral(4);
    let (mut low, mut high, mut between) = (0u32, 0u32, 0u32);
    while !sim.is_over() && sim.tick().0 < 60 * 150 {
        sim.step(&frame);
        for slot in 0..4 {
            let p = sim.car_view(slot).unwrap().position;
            // Over the crossing, the middle of the eight.
            if p.x.abs() < 4.0 && p.z.abs() < 4.0 {
                match p.y {
                    y if y < 2.0 => low += 1,
                    y if y > 6.0 => high += 1,
                    _ => between += 1,
                }
            }
        }
    }
    assert!(sim.is_over(), "the race on the eight ended");
    assert!(
        low > 10 && high > 10,
        "ticks over the crossing below {low}, on the bridge {high}"
    );
    assert_eq!(between, 0, "no car fell through the bridge");
}

#[test]
fn a_stage_is_raced_once() {
    let assets = Assets::embedded().unwrap();
    match assets.setup("rally", &[("rally", Driver::Bot)], 3) {
        Err(AssetError::StageLaps { laps: 3, .. }) => {}
        other => panic!("expected a stage-laps error, got {other:?}"),
    }
}

/// A small loop as a track file, with `road_extra` added inside its `road:` and `extra` at
/// the top level.
fn loop_file(road_extra: &str, extra: &str) -> String {
    format!(
        r#"(
    name: "mine",
    objects: [(shape: Box(size: (600.0, 1.0, 600.0)), position: (0.0, -0.5, 0.0), surface: "grass")],
    road: (
        points: [
            (position: (0.0, 0.0, 0.0)),
            (position: (0.0, 0.0, 120.0)),
            (position: (80.0, 0.0, 160.0)),
            (position: (160.0, 0.0, 120.0)),
            (position: (160.0, 0.0, 0.0)),
            (position: (80.0, 0.0, -40.0)),
        ],
        {road_extra}
    ),
    {extra}
)"#
    )
}

fn error_of(text: &str) -> String {
    let assets = Assets::embedded().unwrap();
    let table = assets.surfaces.resolve().unwrap();
    match read_track(Path::new("mine.ron"), text, &table) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn a_track_of_ones_own_loads_and_each_malformed_one_names_its_problem() {
    let assets = Assets::embedded().unwrap();
    let table = assets.surfaces.resolve().unwrap();
    let good = loop_file("gates: [2.0, 4.0],", "");
    let (track, info) = read_track(Path::new("mine.ron"), &good, &table).unwrap();
    let info = info.unwrap();
    assert!(info.length > 450.0 && info.length < 650.0, "{}", info.length);
    assert_eq!((track.checkpoints.len(), track.grid.len()), (2, 16));

    let cases = [
        (
            loop_file("gates: [2.0], points_extra: 1,", ""),
            "Unexpected field named `points_extra`",
        ),
        (
            // Point 2 pulled across the loop: the centre line crosses itself at one level.
            good.replace("(80.0, 0.0, 160.0)", "(80.0, 0.0, -80.0)"),
            "road.points: the centre line runs into itself",
        ),
        (good.replace("(position: (0.0, 0.0, 120.0))", "(position: (0.0, 0.0, 120.0), width: 90.0)"), "road.points[1].width: must be between 6 and 40"),
        (good.replace("(position: (0.0, 0.0, 120.0))", "(position: (0.0, -3.0, 120.0))"), "road.points[1].position[1]"),
        (loop_file("gates: [4.0, 2.0],", ""), "road.gates[1]: gates must come in driving order"),
        (
            // Longer than any road may be: refused before anything is sampled.
            good.replace("(160.0, 0.0, 120.0)", "(4000.0, 0.0, 120.0)"),
            "road.points: the road is",
        ),
        (
            // Too short for gates, a grid and a racing line.
            loop_file("gates: [2.0],", "")
                .replace("120.0", "12.0")
                .replace("160.0", "16.0")
                .replace("80.0", "8.0")
                .replace("-40.0", "-4.0"),
            "at least 100 m",
        ),
        (loop_file("gates: [0.0],", ""), "road.gates[0]: is 0.0 m from the finish"),
        (
            loop_file(
                "",
                "checkpoints: [(position: (400.0, 3.0, 400.0), size: (20.0, 10.0, 8.0))],",
            ),
            "checkpoints[0]: does not cross the road",
        ),
        (
            loop_file("gates: [2.0],", "grid: [(position: (80.0, 0.0, 60.0), yaw_deg: 0.0)],"),
            "grid[0]: is off the road",
        ),
        (
            loop_file(
                "gates: [2.0], runoff: [(span: (from: 1.0, to: 2.0), side: Left, width: 5.0, strip: (surface: \"ice\", colour: (1.0, 1.0, 1.0)))],",
                "",
            ),
            "road.runoff[0].strip.surface: unknown surface \"ice\"",
        ),
        (
            loop_file("gates: [2.0],", "checkpoints: [(position: (0.0, 3.0, 60.0), size: (20.0, 10.0, 8.0))],"),
            "checkpoints: give the gates as road.gates or as checkpoints, not both",
        ),
        (
            loop_file("closed: false, gates: [2.0], start: 0.2,", ""),
            "road.grid: 16 slots need",
        ),
        (
            // The shipped figure-eight without its bridge span: the embankment would bury the
            // road below.
            include_str!("../../assets/tracks/eight.ron")
                .replace("bridges: [(from: 5.8, to: 7.2)],", "")
                .replace("\"eight\"", "\"mine\""),
            "road.bridges: the road crosses over itself",
        ),
    ];
    for (text, want) in cases {
        let got = error_of(&text);
        assert!(got.contains(want), "expected {want:?}, got {got:?}");
        assert!(got.starts_with("mine.ron"), "the error names the file: {got}");
    }
}

#[test]
fn a_folder_of_ones_own_joins_the_embedded_set() {
    let dir = std::env::temp_dir().join(format!("lockrace-own-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(dir.join("tracks")).unwrap();
    std::fs::write(dir.join("tracks/mine.ron"), loop_file("gates: [2.0, 4.0],", "")).unwrap();
    let assets = Assets::embedded_with(&dir).unwrap();
    assert!(assets.tracks.contains_key("mine") && assets.tracks.contains_key("circuit"));
    // A name the set already has is refused, naming both files.
    std::fs::write(
        dir.join("tracks/circuit.ron"),
        loop_file("gates: [2.0, 4.0],", "").replace("\"mine\"", "\"circuit\""),
    )
    .unwrap();
    let err = Assets::embedded_with(&dir).unwrap_err().to_string();
    assert!(err.contains("a second track named \"circuit\""), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}
