//! The offscreen renderer through whatever adapter wgpu finds (CI: software Vulkan, mesa's
//! lavapipe): images are not blank, every car's colour shows near its projected position, the
//! gates the followed car may see are drawn; `lockrace render` writes a PNG. Without an adapter
//! the tests say so and pass, except in CI (`LOCKRACE_CI=1`), where that is a failure.
#![cfg(feature = "render")]

use lockrace::assets::Assets;
use lockrace::render::camera::CameraMode;
use lockrace::render::gpu::{RenderError, Renderer};
use lockrace::render::offscreen::{check_image, render_shot, Shot};

/// Whether an adapter exists; in CI its absence fails.
fn adapter_or_skip() -> bool {
    match Renderer::new(64, 64) {
        Ok(_) => true,
        Err(e @ RenderError::NoAdapter(_)) => {
            assert!(
                std::env::var_os("LOCKRACE_CI").is_none(),
                "CI must render through software Vulkan (mesa-vulkan-drivers): {e}"
            );
            eprintln!("skipped: {e}");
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
        tick: 600,
        camera: CameraMode::Chase,
        width: 640,
        height: 360,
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
