//! The picture's looks, each against a negative control drawn in the same test: the sun's
//! shadow darkens the road beside a car (the same frame without shadows), and multisampling
//! blends a car's silhouette into what is behind it (the same frame with one sample a pixel).

use glam::Vec3;

use lockrace::assets::Assets;
use lockrace::internals::render::gpu::Image;
use lockrace::internals::render::look::{Look, LookChoice};
use lockrace::internals::render::offscreen::{render_shot, Shot};
use lockrace::internals::render::shadow::sun_direction;
use lockrace::render::camera::{Camera, CameraMode};
use lockrace::render::scene::car_color;

use super::adapter_or_skip;

/// Eight cars on the circuit into its first bend, drawn `samples` a pixel with or without
/// shadows.
fn shot(samples: u32, shadows: bool) -> Shot {
    Shot {
        track: "circuit".into(),
        cars: 8,
        tick: 480,
        camera: CameraMode::Chase,
        width: 640,
        height: 360,
        look: LookChoice::exactly(Look {
            samples,
            shadows,
            detail: true,
        }),
        models: None,
    }
}

fn luma(p: [u8; 4]) -> f32 {
    0.3 * p[0] as f32 + 0.59 * p[1] as f32 + 0.11 * p[2] as f32
}

/// Whether a pixel is the asphalt's dark, unsaturated grey.
fn grey(p: [u8; 4]) -> bool {
    let (lo, hi) = (p[0].min(p[1]).min(p[2]) as i32, p[0].max(p[1]).max(p[2]) as i32);
    hi - lo < 24 && hi < 150
}

/// The pixels of a `radius` square around `centre`, inside the image.
fn around(image: &Image, (cx, cy): (u32, u32), radius: i64) -> Vec<(u32, u32)> {
    let mut out = Vec::new();
    for dy in -radius..=radius {
        for dx in -radius..=radius {
            let (x, y) = (cx as i64 + dx, cy as i64 + dy);
            if x >= 0 && y >= 0 && (x as u32) < image.width && (y as u32) < image.height {
                out.push((x as u32, y as u32));
            }
        }
    }
    out
}

#[test]
fn the_suns_shadow_darkens_the_road_beside_a_car() {
    if !adapter_or_skip() {
        return;
    }
    let assets = Assets::embedded().unwrap();
    let (lit, scene, camera, adapter) = render_shot(&assets, &shot(1, false)).unwrap();
    let (shaded, ..) = render_shot(&assets, &shot(1, true)).unwrap();
    // Where the followed car's shadow falls: from its centre along the sunlight to the road.
    let (pos, _) = scene.cars[0];
    let sun = sun_direction();
    let ground = pos + sun * (pos.y / -sun.y);
    let at = camera
        .project(ground, lit.width, lit.height)
        .expect("the shadow is in view");
    let darkened: Vec<(u32, u32)> = around(&lit, at, 30)
        .into_iter()
        .filter(|&(x, y)| grey(lit.pixel(x, y)) && luma(shaded.pixel(x, y)) < 0.8 * luma(lit.pixel(x, y)))
        .collect();
    eprintln!(
        "{adapter}: {} road pixels darkened around the car's shadow",
        darkened.len()
    );
    assert!(
        darkened.len() >= 80,
        "{adapter}: only {} road pixels darkened around the car's shadow at {at:?}",
        darkened.len()
    );
    // The sky and what is far from every caster are untouched: the shadow is the car's.
    let far = camera
        .project(pos + Vec3::new(0.0, 30.0, 0.0), lit.width, lit.height)
        .unwrap_or((320, 5));
    for (x, y) in around(&lit, far, 5) {
        assert_eq!(
            lit.pixel(x, y),
            shaded.pixel(x, y),
            "{adapter}: ({x}, {y}) far above the car changed"
        );
    }
}

/// Pixels along the silhouette of the car at `slot` whose colour lies between the car's and
/// what is beside it (scanning rows): an aliased edge jumps from one to the other.
fn blended_edge_pixels(image: &Image, camera: &Camera, pos: Vec3, slot: u8) -> usize {
    let Some(centre) = camera.project(pos, image.width, image.height) else {
        return 0;
    };
    let paint = car_color(slot);
    let is_car = |p: [u8; 4]| {
        let v = Vec3::new(p[0] as f32, p[1] as f32, p[2] as f32) / 255.0;
        v.length() > 0.12 && v.normalize().dot(Vec3::from(paint).normalize()) > 0.985
    };
    around(image, centre, 40)
        .into_iter()
        .filter(|&(x, y)| x >= 1 && x + 1 < image.width && y < image.height)
        .filter(|&(x, y)| {
            let (a, b, c) = (image.pixel(x - 1, y), image.pixel(x, y), image.pixel(x + 1, y));
            if is_car(a) == is_car(c) || is_car(b) {
                return false;
            }
            // The channel that differs most across the edge: b strictly between, by a margin.
            let k = (0..3).max_by_key(|&k| (a[k] as i32 - c[k] as i32).abs()).unwrap();
            let (lo, hi) = (a[k].min(c[k]) as i32, a[k].max(c[k]) as i32);
            let margin = (hi - lo) / 6;
            hi - lo > 40 && (lo + margin..=hi - margin).contains(&(b[k] as i32))
        })
        .count()
}

#[test]
fn multisampling_blends_a_cars_silhouette_into_the_road() {
    if !adapter_or_skip() {
        return;
    }
    let assets = Assets::embedded().unwrap();
    let (aliased, scene, camera, adapter) = render_shot(&assets, &shot(1, true)).unwrap();
    let (smooth, ..) = render_shot(&assets, &shot(4, true)).unwrap();
    let (pos, _) = scene.cars[0];
    let (hard, soft) = (
        blended_edge_pixels(&aliased, &camera, pos, 0),
        blended_edge_pixels(&smooth, &camera, pos, 0),
    );
    eprintln!("{adapter}: {soft} blended edge pixels with 4 samples, {hard} with 1");
    assert!(
        soft >= 12 && soft >= 3 * hard.max(1),
        "{adapter}: {soft} blended edge pixels with 4 samples, {hard} with 1"
    );
}
