//! `lockrace track check` and `lockrace car check` (issue 23): a shipped file reports what it
//! makes and a bot's laps; a broken one exits 2 naming the file, the field and the problem;
//! `--json` gives the same facts as one object.

use crate::support::lockrace;

fn asset(path: &str) -> String {
    format!("{}/assets/{path}", env!("CARGO_MANIFEST_DIR"))
}

#[test]
fn a_shipped_track_and_car_check_out_and_report_a_bots_lap() {
    let out = lockrace()
        .args(["track", "check", &asset("tracks/eight.ron"), "--laps", "1"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("eight: ok, a loop"), "{text}");
    assert!(text.contains("1/1 laps, best lap"), "{text}");

    let out = lockrace()
        .args(["track", "check", &asset("tracks/rally.ron"), "--car", "rally", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["point_to_point"], true);
    assert_eq!(report["bot"]["completed"], 1);
    assert!(report["length_m"].as_f64().unwrap() > 400.0);

    let out = lockrace()
        .args([
            "car",
            "check",
            &asset("cars/kart.ron"),
            "--track",
            "circuit",
            "--laps",
            "1",
        ])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(text.contains("kart: ok, 170 kg, 2 driven wheels"), "{text}");
}

#[test]
fn a_broken_track_or_car_exits_2_naming_the_field() {
    let dir = std::env::temp_dir().join(format!("lockrace-check-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let track = dir.join("narrow.ron");
    let text = std::fs::read_to_string(asset("tracks/hillside.ron")).unwrap().replace(
        "(position: (0.0, 0.0, 60.0), width: 12.0)",
        "(position: (0.0, 0.0, 60.0), width: 2.0)",
    );
    std::fs::write(&track, text).unwrap();
    let out = lockrace()
        .args(["track", "check", track.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("narrow.ron: road.points[1].width: must be between 6 and 40"),
        "{err}"
    );

    let car = dir.join("heavy.ron");
    let text = std::fs::read_to_string(asset("cars/gt.ron"))
        .unwrap()
        .replace("radius: 0.35", "radius: -1.0");
    std::fs::write(&car, text).unwrap();
    let out = lockrace()
        .args(["car", "check", car.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("heavy.ron: wheel_defaults.radius"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn assets_dir_puts_a_track_of_ones_own_next_to_the_embedded_set_for_every_command() {
    let dir = std::env::temp_dir().join(format!("lockrace-own-cli-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("tracks")).unwrap();
    let text = std::fs::read_to_string(asset("tracks/hillside.ron"))
        .unwrap()
        .replace("name: \"hillside\"", "name: \"mine\"");
    std::fs::write(dir.join("tracks/mine.ron"), text).unwrap();
    let folder = dir.to_str().unwrap();
    // Without the folder the track is unknown; with it, sim races it and the embedded
    // tracks are still there.
    let out = lockrace()
        .args(["sim", "--track", "mine", "--ticks", "60"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown track \"mine\""));
    for track in ["mine", "circuit"] {
        let out = lockrace()
            .args([
                "--assets", folder, "sim", "--track", track, "--cars", "2", "--ticks", "60", "--json",
            ])
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{track}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    // A name the embedded set already has is refused, naming the file.
    std::fs::copy(asset("tracks/oval.ron"), dir.join("tracks/oval.ron")).unwrap();
    let out = lockrace()
        .args(["sim", "--assets", folder, "--ticks", "60"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("a second track named \"oval\""));
    std::fs::remove_dir_all(&dir).ok();
}
