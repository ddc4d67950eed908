//! The trackside scenery in the picture, against the same frame of the bare track: the shipped
//! circuit's trees and pines stand against the sky above the horizon, and the circuit with its
//! scenery taken out shows no foliage there (and races the same: its cars are where they were).
//! Culling what the camera cannot see leaves every pixel as it was.

use lockrace::assets::Assets;
use lockrace::internals::render::gpu::Image;
use lockrace::internals::render::look::{Look, LookChoice};
use lockrace::internals::render::offscreen::{render_shot, stage, Shot};
use lockrace::render::camera::{Camera, CameraMode};
use lockrace::render::renderer::Renderer;

use super::adapter_or_skip;

fn shot() -> Shot {
    Shot {
        track: "circuit".into(),
        cars: 8,
        tick: 600,
        camera: CameraMode::Chase,
        width: 640,
        height: 360,
        look: LookChoice::exactly(Look {
            samples: 1,
            shadows: false,
            detail: false,
        }),
        models: None,
    }
}

/// Pixels above the horizon (the row where the ground 1.5 km ahead is drawn, less a margin)
/// that are foliage: dark, and green well above red and blue.
fn foliage_above_the_horizon(image: &Image, camera: &Camera) -> usize {
    let ahead = (camera.target - camera.eye).with_y(0.0).normalize();
    let far = (camera.eye + ahead * 1500.0).with_y(0.0);
    let (_, horizon) = camera
        .project(far, image.width, image.height)
        .expect("the far ground is in view");
    let mut count = 0;
    for y in 0..horizon.saturating_sub(4) {
        for x in 0..image.width {
            let [r, g, b, _] = image.pixel(x, y);
            let (r, g, b) = (r as u32, g as u32, b as u32);
            count += usize::from(g < 140 && g * 10 > r * 13 && g * 10 > b * 13);
        }
    }
    count
}

#[test]
fn the_circuits_trees_stand_against_the_sky_and_the_bare_circuit_has_none() {
    if !adapter_or_skip() {
        return;
    }
    let dressed = Assets::embedded().unwrap();
    assert!(dressed.tracks["circuit"].scenery.len() > 100);
    let mut bare = dressed.clone();
    bare.tracks.get_mut("circuit").unwrap().scenery.clear();
    let (with, scene, camera, adapter) = render_shot(&dressed, &shot()).unwrap();
    let (without, bare_scene, bare_camera, _) = render_shot(&bare, &shot()).unwrap();
    // The scenery is drawn only: the race, and so the camera, are the same.
    assert_eq!(scene.cars, bare_scene.cars);
    assert_eq!((camera.eye, camera.target), (bare_camera.eye, bare_camera.target));
    let (trees, none) = (
        foliage_above_the_horizon(&with, &camera),
        foliage_above_the_horizon(&without, &camera),
    );
    eprintln!("{adapter}: {trees} foliage pixels above the horizon, {none} on the bare circuit");
    assert!(trees >= 300, "{adapter}: only {trees} foliage pixels above the horizon");
    assert!(
        none <= 10,
        "{adapter}: {none} foliage pixels above the bare circuit's horizon"
    );
    // More instances for the scenery, the same for everything else.
    assert!(scene.instances.len() > bare_scene.instances.len() + 500);
}

#[test]
fn culling_what_the_camera_cannot_see_changes_no_pixel_in_either_look() {
    if !adapter_or_skip() {
        return;
    }
    let assets = Assets::embedded().unwrap();
    // The fast look, and the full one: shadows (casters outside the view but inside the sun's
    // box still cast) and four samples a pixel.
    for look in [shot().look, LookChoice::exactly(Look::FULL)] {
        let shot = Shot { look, ..shot() };
        let (_, scene, camera) = stage(&assets, &shot).unwrap();
        let mut renderer = Renderer::with_look(shot.width, shot.height, &shot.look).unwrap();
        let culled_image = renderer.render(&scene, &camera).unwrap();
        let culled = renderer.scene_pipeline().culled();
        renderer.scene_pipeline().set_culling(false);
        let whole_image = renderer.render(&scene, &camera).unwrap();
        assert_eq!(renderer.scene_pipeline().culled(), 0);
        // Most of the dressed circuit is behind or beside a chase camera, and outside the
        // sun's box around what it looks at ...
        assert!(
            culled as usize > scene.instances.len() / 3,
            "{look:?}: {culled} of {} instances culled",
            scene.instances.len()
        );
        // ... and leaving it out changes nothing drawn.
        let differ = culled_image
            .rgba
            .chunks_exact(4)
            .zip(whole_image.rgba.chunks_exact(4))
            .filter(|(a, b)| a != b)
            .count();
        assert_eq!(differ, 0, "{look:?}: {differ} pixels differ with culling");
    }
}
