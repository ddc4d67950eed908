//! A time trial's ghost is drawn see-through, in its own pipeline (the only one that discards
//! pixels): every other pixel in a checkerboard shows what is behind it, while the same
//! instance drawn solid covers every pixel.

use glam::{Mat4, Quat, Vec3};
use lockrace::assets::Assets;
use lockrace::internals::render::look::{Look, LookChoice};
use lockrace::internals::render::offscreen::{stage, Shot};
use lockrace::render::camera::CameraMode;
use lockrace::render::renderer::Renderer;
use lockrace::render::scene::{Instance, Material, CUBE};

use super::adapter_or_skip;

#[test]
fn a_ghost_shows_every_other_pixel_in_a_checkerboard_and_a_solid_one_every_pixel() {
    if !adapter_or_skip() {
        return;
    }
    let assets = Assets::embedded().unwrap();
    let shot = Shot {
        track: "circuit".into(),
        cars: 2,
        tick: 100,
        camera: CameraMode::Chase,
        width: 320,
        height: 180,
        look: LookChoice::exactly(Look::FAST),
        models: None,
    };
    let (_, scene, camera) = stage(&assets, &shot).unwrap();
    // A magenta block between the camera and what it looks at.
    let at = camera.eye + (camera.target - camera.eye).normalize() * 4.0;
    let block = Instance {
        mesh: CUBE,
        model: Mat4::from_scale_rotation_translation(Vec3::splat(1.0), Quat::IDENTITY, at),
        color: [1.0, 0.0, 1.0],
        material: Material::Emissive,
    };
    let (px, py) = camera
        .project(at, shot.width, shot.height)
        .expect("the block is in view");
    let mut renderer = Renderer::with_look(shot.width, shot.height, &shot.look).unwrap();
    let magenta = |p: [u8; 4]| p[0] > 200 && p[2] > 200 && p[1] < 80;
    let window: Vec<(u32, u32)> = (py - 8..py + 8)
        .flat_map(|y| (px - 8..px + 8).map(move |x| (x, y)))
        .collect();

    let mut ghosted = scene.clone();
    ghosted.ghosts.push(block);
    let image = renderer.render(&ghosted, &camera).unwrap();
    let shown: Vec<(u32, u32)> = window
        .iter()
        .copied()
        .filter(|&(x, y)| magenta(image.pixel(x, y)))
        .collect();
    assert_eq!(
        shown.len(),
        window.len() / 2,
        "{} of {} ghost pixels drawn",
        shown.len(),
        window.len()
    );
    let parity = (shown[0].0 + shown[0].1) % 2;
    assert!(shown.iter().all(|(x, y)| (x + y) % 2 == parity), "not a checkerboard");

    let mut solid = scene.clone();
    solid.instances.push(block);
    let image = renderer.render(&solid, &camera).unwrap();
    let covered = window.iter().filter(|&&(x, y)| magenta(image.pixel(x, y))).count();
    assert_eq!(covered, window.len(), "a solid instance covers every pixel");
}
