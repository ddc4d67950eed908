//! The render scale: the scene drawn at half the image's sides and stretched over it still
//! shows every car where it is, stays near the image drawn at full size, and is softer.

use lockrace::assets::Assets;
use lockrace::internals::render::gpu::Image;
use lockrace::internals::render::look::{Look, LookChoice};
use lockrace::internals::render::offscreen::{check_image, render_shot, Shot};
use lockrace::render::camera::CameraMode;

/// Horizontal neighbours that differ by more than 150 in the sum of their channels: sharp edges.
fn sharp_edges(image: &Image) -> usize {
    (0..image.height)
        .flat_map(|y| (1..image.width).map(move |x| (x, y)))
        .filter(|&(x, y)| {
            let (a, b) = (image.pixel(x - 1, y), image.pixel(x, y));
            (0..3).map(|c| a[c].abs_diff(b[c]) as u32).sum::<u32>() > 150
        })
        .count()
}

#[test]
fn the_scene_at_half_scale_shows_every_car_where_it_is_and_is_softer() {
    if !crate::adapter_or_skip() {
        return;
    }
    let assets = Assets::embedded().unwrap();
    let shot = |render_scale| Shot {
        track: "circuit".into(),
        cars: 8,
        tick: 480,
        camera: CameraMode::Chase,
        width: 640,
        height: 360,
        look: LookChoice {
            look: Some(Look::FAST),
            render_scale,
            ..LookChoice::default()
        },
        ..Shot::default()
    };
    let (full, ..) = render_shot(&assets, &shot(None)).unwrap();
    let (half, scene, camera, adapter) = render_shot(&assets, &shot(Some(50))).unwrap();
    assert_eq!((half.width, half.height), (640, 360), "stretched over the whole image");
    let check = check_image(&half, &scene, &camera);
    assert_eq!(check.cars_seen[0], Some(true), "{adapter}: the followed car: {check:?}");
    for (slot, seen) in check.cars_seen.iter().enumerate() {
        assert_ne!(*seen, Some(false), "car {slot} is in view but not drawn: {check:?}");
    }
    assert!(check.gate_pixels > 100, "the next gate: {check:?}");
    let mean_difference = full
        .rgba
        .chunks_exact(4)
        .zip(half.rgba.chunks_exact(4))
        .map(|(a, b)| (0..3).map(|c| f64::from(a[c].abs_diff(b[c]))).sum::<f64>() / 3.0)
        .sum::<f64>()
        / f64::from(640 * 360);
    assert!(
        mean_difference > 0.1 && mean_difference < 12.0,
        "{adapter}: half scale is {mean_difference:.2} levels a channel from full scale"
    );
    let (sharp_full, sharp_half) = (sharp_edges(&full), sharp_edges(&half));
    eprintln!("half scale: {mean_difference:.2} levels from full; sharp edges {sharp_half} against {sharp_full}");
    assert!(
        sharp_half * 10 < sharp_full * 8,
        "{adapter}: {sharp_half} sharp edges at half scale against {sharp_full} at full"
    );
}
