//! The offscreen renderer through whatever adapter wgpu finds (CI: software Vulkan, mesa's
//! lavapipe): images are not blank, every car's colour shows near its projected position, the
//! gates the followed car may see are drawn; `lockrace render` writes a PNG. Without an adapter
//! the tests say so and pass, except in CI (`LOCKRACE_CI=1`), where that is a failure. The
//! window runs without a sound card (an empty ALSA configuration) and must say so once.
#![cfg(feature = "render")]
// clippy.toml's list is the sim's rules; this crate is not the sim.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)]

#[path = "common/keyboard_driver.rs"]
mod keyboard_driver;
use keyboard_driver::{KeyboardDriver, Reading};
use lockrace::assets::Assets;
use lockrace::internals::render::gpu::RenderError;
use lockrace::internals::render::gpu::SKY_HORIZON;
use lockrace::internals::render::offscreen::{check_image, render_shot, Shot};
use lockrace::render::camera::CameraMode;
use lockrace::render::renderer::Renderer;

#[path = "render/ghosts.rs"]
mod ghosts;
#[path = "render/looks.rs"]
mod looks;
#[path = "render/models.rs"]
mod models;
#[path = "render/overlay.rs"]
mod overlay;
#[path = "render/scenery.rs"]
mod scenery;
#[path = "common/skip.rs"]
mod skip;
#[path = "render/upscale.rs"]
mod upscale;

/// Whether an adapter exists; in CI its absence fails.
fn adapter_or_skip() -> bool {
    match Renderer::new(64, 64) {
        Ok(_) => true,
        Err(e @ RenderError::NoAdapter(_)) => {
            assert!(
                std::env::var_os("LOCKRACE_CI").is_none(),
                "CI must render through software Vulkan (mesa-vulkan-drivers): {e}"
            );
            skip::skipped(&e.to_string());
            false
        }
        Err(e) => panic!("{e}"),
    }
}

#[test]
fn a_chase_view_shows_the_followed_car_the_others_in_view_and_the_next_gate() {
    if !adapter_or_skip() {
        return;
    }
    let assets = Assets::embedded().unwrap();
    let shot = Shot {
        track: "circuit".into(),
        cars: 8,
        // Into the first bend, its gate ahead.
        tick: 480,
        camera: CameraMode::Chase,
        width: 640,
        height: 360,
        ..Shot::default()
    };
    let (image, scene, camera, adapter) = render_shot(&assets, &shot).unwrap();
    let check = check_image(&image, &scene, &camera);
    assert!(check.distinct_colors >= 8, "{adapter}: a near-uniform image: {check:?}");
    assert_eq!(check.cars_seen[0], Some(true), "the followed car is drawn: {check:?}");
    for (slot, seen) in check.cars_seen.iter().enumerate() {
        assert_ne!(*seen, Some(false), "car {slot} is in view but not drawn: {check:?}");
    }
    assert!(check.gate_pixels > 100, "the next gate is drawn: {check:?}");
    // The sky is at the top, the ground at the bottom.
    assert_ne!(image.pixel(320, 5), image.pixel(320, 354));
    // The sky is a gradient: deeper blue overhead than at the horizon.
    let (top, horizon) = (image.pixel(320, 5), SKY_HORIZON.map(|c| (c * 255.0).round() as i32));
    assert!(
        (top[2] as i32 - top[0] as i32) > (horizon[2] - horizon[0]) + 20,
        "{adapter}: the sky overhead {top:?} is no bluer than at the horizon {horizon:?}"
    );
    // Regression: nothing solid is see-through. The ghost's checkerboard once punched holes
    // (sky-coloured pixels in stripes) in the track and the cars, where an interpolated alpha of
    // 1.0 came out a hair below it. Below the horizon the sky shows the horizon's colour.
    let holes = (image.height / 2..image.height)
        .flat_map(|y| (0..image.width).map(move |x| (x, y)))
        .filter(|&(x, y)| {
            let p = image.pixel(x, y);
            (0..3).all(|c| (p[c] as i32 - horizon[c]).abs() <= 2)
        })
        .count();
    assert_eq!(holes, 0, "{adapter}: {holes} pixels of sky show through the ground");
}

#[test]
fn an_overview_shows_every_car_and_the_remaining_gates() {
    if !adapter_or_skip() {
        return;
    }
    let assets = Assets::embedded().unwrap();
    let shot = Shot {
        track: "arena".into(),
        cars: 4,
        tick: 200,
        camera: CameraMode::Overview,
        width: 640,
        height: 360,
        ..Shot::default()
    };
    let (image, scene, camera, _) = render_shot(&assets, &shot).unwrap();
    let check = check_image(&image, &scene, &camera);
    assert_eq!(check.cars_seen, vec![Some(true); 4], "{check:?}");
    assert!(check.gate_pixels > 50, "{check:?}");
}

#[test]
fn the_render_command_writes_a_png_and_rejects_bad_sizes() {
    let out = std::env::temp_dir().join(format!("lockrace-render-{}.png", std::process::id()));
    let bad = std::process::Command::new(env!("CARGO_BIN_EXE_lockrace"))
        .args(["render", "--size", "10x10000", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("16..=8192"));
    // Only 1 or 4 samples a pixel: anything else is refused before a renderer starts.
    let bad_samples = std::process::Command::new(env!("CARGO_BIN_EXE_lockrace"))
        .args(["render", "--msaa", "3", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_eq!(bad_samples.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad_samples.stderr).contains("1 (no multisampling) or 4"));
    // The render scale is 50..=100 percent.
    for scale in ["49", "101", "0", "x"] {
        let bad_scale = std::process::Command::new(env!("CARGO_BIN_EXE_lockrace"))
            .args(["render", "--render-scale", scale, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(bad_scale.status.code(), Some(2), "--render-scale {scale}");
        assert!(
            String::from_utf8_lossy(&bad_scale.stderr).contains("--render-scale"),
            "{}",
            String::from_utf8_lossy(&bad_scale.stderr)
        );
    }
    if !adapter_or_skip() {
        return;
    }
    let ok = std::process::Command::new(env!("CARGO_BIN_EXE_lockrace"))
        .args([
            "render", "--track", "arena", "--cars", "2", "--tick", "60", "--size", "320x180", "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    std::fs::remove_file(&out).ok();
}

/// An X server of the test's own (Xvfb) on a free display number; killed when dropped.
struct Xvfb {
    child: std::process::Child,
    display: String,
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        // SIGTERM first: an X server killed outright leaves its lock file and socket behind.
        let _ = std::process::Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status();
        for _ in 0..100 {
            if self.child.try_wait().ok().flatten().is_some() {
                return;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Whether display `n` is free: no lock file, or one left by a process that is gone (the X
/// server removes such a stale lock itself).
fn display_free(n: u32) -> bool {
    match std::fs::read_to_string(format!("/tmp/.X{n}-lock")) {
        Err(e) => e.kind() == std::io::ErrorKind::NotFound,
        Ok(pid) => pid
            .trim()
            .parse::<u32>()
            .is_ok_and(|pid| !std::path::Path::new(&format!("/proc/{pid}")).exists()),
    }
}

/// Starts Xvfb, or says why not (in CI, where `xvfb` is installed, that is a failure).
fn xvfb() -> Option<Xvfb> {
    // Display numbers this test process has handed out: tests run in parallel, and two
    // windows on one display would take each other's key presses.
    static CLAIMED: std::sync::Mutex<Vec<u32>> = std::sync::Mutex::new(Vec::new());
    for _attempt in 0..5 {
        let free = {
            let mut claimed = CLAIMED.lock().unwrap_or_else(|e| e.into_inner());
            let free = (100..400).find(|n| !claimed.contains(n) && display_free(*n));
            claimed.extend(free);
            free
        };
        let Some(free) = free else {
            assert!(
                std::env::var_os("LOCKRACE_CI").is_none(),
                "no free X display number in :100..:400 for Xvfb"
            );
            skip::skipped("no free X display number in :100..:400");
            return None;
        };
        let display = format!(":{free}");
        let child = std::process::Command::new("Xvfb")
            .args([display.as_str(), "-screen", "0", "1280x720x24", "-nolisten", "tcp"])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn();
        let child = match child {
            Ok(c) => c,
            Err(e) => {
                assert!(
                    std::env::var_os("LOCKRACE_CI").is_none(),
                    "CI must run the window under Xvfb (apt-get install xvfb): {e}"
                );
                skip::skipped(&format!("no Xvfb ({e})"));
                return None;
            }
        };
        let mut server = Xvfb { child, display };
        // Bounded wait until the server takes connections (a stale socket file refuses them).
        let socket = format!("/tmp/.X11-unix/X{free}");
        for _ in 0..200 {
            if std::os::unix::net::UnixStream::connect(&socket).is_ok() {
                return Some(server);
            }
            if server.child.try_wait().ok().flatten().is_some() {
                break; // another process took the number first: try the next one
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
        if server.child.try_wait().ok().flatten().is_none() {
            panic!("Xvfb {} did not come up within 10 s", server.display);
        }
    }
    panic!("Xvfb exited at once on five display numbers in a row");
}

/// Runs `lockrace` with `args` under `display`, killed after `limit`.
/// An ALSA configuration with no devices at all: the window's tests play on a machine without
/// a sound card, wherever they run (CI has none; a developer's would otherwise blare).
fn no_sound_card() -> std::path::PathBuf {
    let path = std::env::temp_dir().join(format!("lockrace-no-alsa-{}.conf", std::process::id()));
    std::fs::write(&path, "# no devices\n").unwrap();
    path
}

fn lockrace_on(display: &str, args: &[&str], limit: std::time::Duration) -> std::process::Output {
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_lockrace"))
        .args(args)
        .env("DISPLAY", display)
        .env("ALSA_CONFIG_PATH", no_sound_card())
        .env_remove("WAYLAND_DISPLAY")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            let _ = child.kill();
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    child.wait_with_output().unwrap()
}

fn read_png(path: &std::path::Path) -> (u32, u32, Vec<[u8; 3]>) {
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    let channels = info.color_type.samples();
    let pixels = buf[..info.buffer_size()]
        .chunks_exact(channels)
        .map(|p| [p[0], p[1], p[2]])
        .collect();
    (info.width, info.height, pixels)
}

#[test]
fn the_window_races_against_bots_under_xvfb_with_the_hud_drawn() {
    if !adapter_or_skip() {
        return;
    }
    let Some(x) = xvfb() else { return };
    let dir = std::env::temp_dir().join(format!("lockrace-window-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let shot = dir.join("race.png");
    let settings = dir.join("settings.ron");
    let out = lockrace_on(
        &x.display,
        &[
            "play",
            "--local",
            "3",
            "--track",
            "circuit",
            "--autopilot",
            "--size",
            "1280x720",
            "--settings",
            settings.to_str().unwrap(),
            "--screenshot",
            shot.to_str().unwrap(),
            "--screenshot-on",
            "race",
            "--screenshot-after",
            "3",
            "--exit-after",
            "4",
            "--json",
        ],
        std::time::Duration::from_secs(180),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "play failed: {stderr}");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(report["race_frames"].as_u64().unwrap() > 5, "{report}");
    assert_eq!(report["cars"], 4, "{report}");
    // The loading card, once, before the race's scene was built.
    assert_eq!(report["loading_frames"], 1, "{report}");
    // Over the race (countdown included) the HUD is drawn anew at most 15 times a second, and
    // at once on input (a few window events at the start), not every frame: the run lasts 4 s.
    // The screenshot below shows it laid over.
    let redraws = report["hud_redraws"].as_u64().unwrap();
    assert!(
        redraws >= 1 && redraws <= report["frames"].as_u64().unwrap(),
        "{report}"
    );
    assert!(redraws <= 4 * 15 + 10, "{report}");
    // No sound card: one notice, and the race runs on silently.
    assert!(report["sound"].as_str().unwrap().starts_with("off: "), "{report}");
    assert_eq!(stderr.matches("no sound").count(), 1, "{stderr}");
    let (w, h, px) = read_png(&shot);
    assert_eq!((w, h), (1280, 720));
    let at = |x: u32, y: u32| px[(y * w + x) as usize];
    // Not uniform: many colours.
    let mut colours: Vec<[u8; 3]> = px.iter().step_by(97).copied().collect();
    colours.sort();
    colours.dedup();
    assert!(colours.len() > 100, "{} colours: a near-uniform image", colours.len());
    // The HUD's race panel (top left): dark panel and bright text, unlike the sky above the track.
    let sky = at(640, 2);
    let panel: Vec<[u8; 3]> = (16..250)
        .flat_map(|x| (16..130).map(move |y| (x, y)))
        .map(|(x, y)| at(x, y))
        .collect();
    let far_from_sky = panel
        .iter()
        .filter(|p| (0..3).map(|c| (p[c] as i32 - sky[c] as i32).abs()).sum::<i32>() > 60)
        .count();
    assert!(
        far_from_sky > panel.len() / 2,
        "HUD panel not drawn: {far_from_sky} of {} pixels differ from the sky {sky:?}",
        panel.len()
    );
    assert!(
        panel.iter().filter(|p| p.iter().all(|c| *c > 200)).count() > 50,
        "no HUD text"
    );
    // The scene: the followed car (red, slot 0) in the middle of the view.
    let red = (400..880)
        .flat_map(|x| (250..620).map(move |y| (x, y)))
        .filter(|(x, y)| {
            let p = at(*x, *y);
            p[0] > 120 && (p[1] as u32) < p[0] as u32 / 3 && (p[2] as u32) < p[0] as u32 / 3
        })
        .count();
    assert!(red > 200, "the followed car is not drawn ({red} red pixels)");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_window_without_a_display_points_at_the_headless_commands() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_lockrace"))
        .arg("play")
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("no display") && stderr.contains("lockrace demo"),
        "{stderr}"
    );
}

/// A keyboard on the test's X server: `xdotool` presses and releases keys through XTEST, so
/// the window gets the same key events a player's keyboard gives it. Releases all on drop.
struct Keyboard {
    display: String,
    down: Vec<&'static str>,
}

impl Keyboard {
    /// The keyboard, or why not (in CI, where `xdotool` is installed, that is a failure).
    fn new(display: &str) -> Option<Keyboard> {
        let probe = std::process::Command::new("xdotool")
            .args(["mousemove", "640", "360"])
            .env("DISPLAY", display)
            .status();
        match probe {
            Ok(s) if s.success() => Some(Keyboard {
                display: display.into(),
                down: Vec::new(),
            }),
            other => {
                assert!(
                    std::env::var_os("LOCKRACE_CI").is_none(),
                    "CI must drive the window with xdotool (apt-get install xdotool): {other:?}"
                );
                skip::skipped(&format!("no xdotool ({other:?})"));
                None
            }
        }
    }

    /// Gives the keyboard focus to the window named `name` (Xvfb has no window manager to do
    /// it, and key events go to the focused window).
    fn focus(&self, name: &str) {
        let ok = std::process::Command::new("xdotool")
            .args(["search", "--sync", "--name", name, "windowfocus", "--sync"])
            .env("DISPLAY", &self.display)
            .status()
            .is_ok_and(|s| s.success());
        assert!(ok, "xdotool could not focus the window {name:?}");
    }

    /// Holds exactly `keys` (X key names): releases the others, presses the new ones.
    fn hold(&mut self, keys: &[&'static str]) {
        let up: Vec<&str> = self.down.iter().copied().filter(|k| !keys.contains(k)).collect();
        let press: Vec<&str> = keys.iter().copied().filter(|k| !self.down.contains(k)).collect();
        for (verb, list) in [("keyup", up), ("keydown", press)] {
            if !list.is_empty() {
                let ok = std::process::Command::new("xdotool")
                    .arg(verb)
                    .args(&list)
                    .env("DISPLAY", &self.display)
                    .status()
                    .is_ok_and(|s| s.success());
                assert!(ok, "xdotool {verb} {list:?} failed");
            }
        }
        self.down = keys.to_vec();
    }
}

impl Drop for Keyboard {
    fn drop(&mut self) {
        self.hold(&[]);
    }
}

/// Issue 21's newcomer check: a lap of the circuit in the window, driven with key presses only
/// (no autopilot), on the default settings (automatic gearbox and stability assist on), after
/// the start lights, without a jump start or a respawn.
#[test]
fn the_window_completes_a_lap_of_the_circuit_driven_by_keyboard_events_only() {
    if !adapter_or_skip() {
        return;
    }
    let Some(x) = xvfb() else { return };
    let Some(mut keyboard) = Keyboard::new(&x.display) else {
        return;
    };
    let dir = std::env::temp_dir().join(format!("lockrace-keys-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("telemetry.jsonl");
    let settings = dir.join("settings.ron");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_lockrace"))
        .args([
            "play", "--local", "0", "--track", "circuit", "--laps", "1", "--size", "960x540",
        ])
        .args([
            "--settings",
            settings.to_str().unwrap(),
            "--telemetry",
            log.to_str().unwrap(),
        ])
        .env("DISPLAY", &x.display)
        .env_remove("WAYLAND_DISPLAY")
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let assets = Assets::embedded().unwrap();
    let line: Vec<glam::Vec2> = assets.tracks["circuit"]
        .racing_line
        .iter()
        .map(|p| glam::Vec2::new(p[0], p[2]))
        .collect();
    let go = u32::from(lockrace::internals::sim::race_control::StartRules::STANDING.countdown_ticks);
    let mut driver = KeyboardDriver::new(line, go);
    let start = std::time::Instant::now();
    let mut last: Option<Reading> = None;
    let mut read = 0usize;
    let mut focused = false;
    while start.elapsed() < std::time::Duration::from_secs(240) {
        if let Some(status) = child.try_wait().unwrap() {
            panic!("the window closed before the lap: {status}");
        }
        // What was appended since the last look; only whole lines, the newest decides.
        let mut fresh = Vec::new();
        if let Ok(mut file) = std::fs::File::open(&log) {
            use std::io::{Read, Seek};
            if file.seek(std::io::SeekFrom::Start(read as u64)).is_ok() {
                let _ = file.read_to_end(&mut fresh);
            }
        }
        if let Some(end) = fresh.iter().rposition(|&b| b == b'\n') {
            let text = String::from_utf8_lossy(&fresh[..end]);
            if let Some(newest) = text.lines().last() {
                last = serde_json::from_str(newest).ok().or(last);
            }
            read += end + 1;
        }
        if let Some(car) = &last {
            if car.finished {
                break;
            }
            if !focused {
                keyboard.focus("lockrace");
                focused = true;
            }
            keyboard.hold(&driver.keys(car));
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    drop(keyboard);
    // The finished race's replay is kept beside the settings file; it verifies.
    let replays = dir.join("replays");
    let mut kept = Vec::new();
    for _ in 0..100 {
        kept = std::fs::read_dir(&replays)
            .map(|d| d.flatten().map(|e| e.path()).collect())
            .unwrap_or_default();
        if !kept.is_empty() {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(100));
    }
    let _ = child.kill();
    let out = child.wait_with_output().unwrap();
    let car = last.expect("the window wrote no telemetry");
    assert!(
        car.finished && car.laps == 1,
        "no lap after {:.0} s: {car:?}; window: {}",
        start.elapsed().as_secs_f32(),
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(car.respawns, 0, "the lap needed a respawn");
    assert!(!car.jump_start, "revving on the brake counted as a jump start");
    assert_eq!(kept.len(), 1, "the race's replay was not kept in {}", replays.display());
    let verified = lockrace::record::replay::verify(&std::fs::read(&kept[0]).unwrap(), &assets).unwrap();
    assert!(
        verified.divergence.is_none(),
        "the kept replay diverges: {:?}",
        verified.divergence
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// `lockrace play --replay FILE` (issue 18): the window plays the recorded race, and what it
/// shows at a tick is the recorded state at that tick (the followed car where `replay::sim_at`
/// puts it).
#[test]
fn the_window_plays_a_replay_as_it_was_recorded() {
    if !adapter_or_skip() {
        return;
    }
    let Some(x) = xvfb() else { return };
    let dir = std::env::temp_dir().join(format!("lockrace-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("telemetry.jsonl");
    let replay = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/golden/replays/circuit.lrr");
    let out = lockrace_on(
        &x.display,
        &[
            "play",
            "--replay",
            replay,
            "--size",
            "1280x720",
            "--settings",
            dir.join("settings.ron").to_str().unwrap(),
            "--telemetry",
            log.to_str().unwrap(),
            "--exit-after",
            "6",
        ],
        std::time::Duration::from_secs(120),
    );
    assert!(
        out.status.success(),
        "play --replay failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<Reading> = std::fs::read_to_string(&log)
        .unwrap()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    let (first, last) = (lines.first().expect("no frames shown"), lines.last().unwrap());
    assert!(
        last.tick > first.tick + 60,
        "the replay did not play: ticks {} to {}",
        first.tick,
        last.tick
    );
    let assets = Assets::embedded().unwrap();
    let bytes = std::fs::read(replay).unwrap();
    let sim = lockrace::record::replay::sim_at(&bytes, &assets, last.tick).unwrap();
    let car = sim.car_view(0).unwrap();
    assert!(
        (car.position.x - last.x).abs() < 0.01 && (car.position.z - last.z).abs() < 0.01,
        "tick {}: shown at ({}, {}), recorded at ({}, {})",
        last.tick,
        last.x,
        last.z,
        car.position.x,
        car.position.z
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_time_trial_shows_the_ghost_of_a_replays_best_lap_and_refuses_a_file_without_one() {
    if !adapter_or_skip() {
        return;
    }
    let Some(x) = xvfb() else { return };
    let dir = std::env::temp_dir().join(format!("lockrace-trial-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    // A friend's replay: one bot, two laps of the arena.
    let ghost = dir.join("friend.lrr");
    let lockrace = || std::process::Command::new(env!("CARGO_BIN_EXE_lockrace"));
    let sim = lockrace()
        .args(["sim", "--track", "arena", "--cars", "1", "--laps", "2", "--record"])
        .arg(&ghost)
        .output()
        .unwrap();
    assert!(sim.status.success(), "{}", String::from_utf8_lossy(&sim.stderr));
    let settings = dir.join("settings.ron");
    let trial = |ghost: &std::path::Path| {
        lockrace_on(
            &x.display,
            &[
                "play",
                "--time-trial",
                "--ghost",
                ghost.to_str().unwrap(),
                "--track",
                "circuit",
                "--countdown",
                "0",
                "--size",
                "640x360",
                "--settings",
                settings.to_str().unwrap(),
                "--exit-after",
                "6",
                "--json",
            ],
            std::time::Duration::from_secs(120),
        )
    };
    let out = trial(&ghost);
    assert!(
        out.status.success(),
        "the time trial failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // Alone on the ghost's track, the ghost drawn in every frame
    // but those where it sits on the player's car at the line.
    assert_eq!(report["cars"], 1, "{report}");
    let (ghost_frames, race_frames) = (
        report["ghost_frames"].as_u64().unwrap(),
        report["race_frames"].as_u64().unwrap(),
    );
    assert!(ghost_frames > 20 && ghost_frames + 5 >= race_frames, "{report}");
    // A replay in which nobody completes a lap has no ghost: said, not raced.
    let short = dir.join("short.lrr");
    let sim = lockrace()
        .args(["sim", "--track", "arena", "--cars", "1", "--ticks", "200", "--record"])
        .arg(&short)
        .output()
        .unwrap();
    assert!(sim.status.success(), "{}", String::from_utf8_lossy(&sim.stderr));
    let out = trial(&short);
    assert!(!out.status.success());
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(said.contains("no car completes a lap"), "{said}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn my_game_a_game_of_ones_own_on_the_public_api_runs_ten_seconds_under_xvfb() {
    if !adapter_or_skip() {
        return;
    }
    let Some(x) = xvfb() else { return };
    // The example's binary, built by `cargo build --examples` (scripts/test.sh).
    let exe = std::env::current_exe().unwrap();
    let path = exe.parent().unwrap().parent().unwrap().join("examples/my_game");
    assert!(
        path.exists(),
        "{} is not built (cargo build --examples --features render)",
        path.display()
    );
    let out = std::process::Command::new(path)
        .env("DISPLAY", &x.display)
        .env_remove("WAYLAND_DISPLAY")
        .env("MY_GAME_SECONDS", "10")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout} {}",
        String::from_utf8_lossy(&out.stderr)
    );
    // "frames F ticks T bot drove D m hash H"
    let words: Vec<&str> = stdout.split_whitespace().collect();
    let number = |name: &str| -> f64 {
        let at = words
            .iter()
            .position(|w| *w == name)
            .unwrap_or_else(|| panic!("{stdout}"));
        words[at + 1].parse().unwrap()
    };
    assert!(number("frames") >= 30.0, "{stdout}");
    let ticks = number("ticks");
    assert!(
        (540.0..=660.0).contains(&ticks),
        "10 s at the fixed 60 Hz tick: {stdout}"
    );
    assert!(number("drove") > 30.0, "the bot car should be racing: {stdout}");
}
