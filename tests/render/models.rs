//! Car models (glTF, render::model): the renderer draws a car's model, not its physics boxes;
//! a model dropped into an asset folder replaces the shipped one; a malformed one is a clear
//! error that names the file.

use glam::Vec3;

use lockrace::assets::Assets;
use lockrace::internals::render::gpu::Image;
use lockrace::internals::render::look::{Look, LookChoice};
use lockrace::internals::render::model::{Models, PartRole};
use lockrace::internals::render::offscreen::{render_shot, Shot};
use lockrace::render::camera::CameraMode;

use super::adapter_or_skip;

fn close_up(models: Option<Models>) -> Shot {
    Shot {
        track: "circuit".into(),
        cars: 1,
        tick: 60,
        camera: CameraMode::CloseUp,
        width: 640,
        height: 360,
        look: LookChoice::exactly(Look::FAST),
        models: models.map(std::sync::Arc::new),
    }
}

fn luma(p: [u8; 4]) -> f32 {
    0.3 * p[0] as f32 + 0.59 * p[1] as f32 + 0.11 * p[2] as f32
}

/// The mean colour of the 5x5 pixels around `at`.
fn mean_around(image: &Image, (x, y): (u32, u32)) -> [u8; 4] {
    let mut sum = [0u32; 4];
    let mut n = 0;
    for yy in y.saturating_sub(2)..=(y + 2).min(image.height - 1) {
        for xx in x.saturating_sub(2)..=(x + 2).min(image.width - 1) {
            let p = image.pixel(xx, yy);
            for c in 0..4 {
                sum[c] += p[c] as u32;
            }
            n += 1;
        }
    }
    sum.map(|s| (s / n) as u8)
}

#[test]
fn the_car_is_drawn_from_its_model_with_a_glass_windscreen_where_its_boxes_are_paint() {
    if !adapter_or_skip() {
        return;
    }
    let assets = Assets::embedded().unwrap();
    let (model_image, scene, camera, adapter) = render_shot(&assets, &close_up(None)).unwrap();
    let (boxes_image, ..) = render_shot(&assets, &close_up(Some(Models::none()))).unwrap();
    // The windscreen: the middle of the glass's front half, in the car's frame, then the world.
    let car = assets.cars.keys().next().unwrap();
    let model = Models::shipped().car(car).expect("the first car has a model");
    let glass: Vec<Vec3> = model
        .parts
        .iter()
        .filter(|p| p.role == PartRole::Glass)
        .flat_map(|p| p.mesh.vertices.iter().map(|v| Vec3::from(v.position)))
        .filter(|p| p.z > 0.0 && p.y > 0.5)
        .collect();
    assert!(!glass.is_empty(), "{car}'s model has a windscreen");
    let local = glass.iter().sum::<Vec3>() / glass.len() as f32;
    let (pos, rot) = scene.cars[0];
    let at = camera
        .project(pos + rot * local, model_image.width, model_image.height)
        .expect("the windscreen is in view");
    let (with_model, with_boxes) = (mean_around(&model_image, at), mean_around(&boxes_image, at));
    eprintln!("{adapter}: {car}'s windscreen at {at:?}: model {with_model:?}, boxes {with_boxes:?}");
    // Paint is a saturated player colour; the glass is dark and grey.
    let saturation = |p: [u8; 4]| p[0].max(p[1]).max(p[2]) as i32 - p[0].min(p[1]).min(p[2]) as i32;
    assert!(
        luma(with_model) < 90.0 && saturation(with_model) < 60,
        "{adapter}: the model's windscreen is not dark glass: {with_model:?}"
    );
    assert!(
        saturation(with_boxes) >= 60,
        "{adapter}: the control (boxes) shows no paint there: {with_boxes:?}"
    );
    // The car's colour still shows where the car is, as every render check expects.
    let check = lockrace::internals::render::offscreen::check_image(&model_image, &scene, &camera);
    assert_eq!(check.cars_seen, vec![Some(true)], "{adapter}");
}

fn temp_dir(tag: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("lockrace-models-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(dir.join("cars")).unwrap();
    dir
}

#[test]
fn a_broken_model_in_the_asset_folder_is_refused_with_its_file_named() {
    let dir = temp_dir("broken");
    let shipped = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/cars/coupe.glb")).unwrap();
    // Cut short: the header names more bytes than the file has.
    let broken = dir.join("cars/coupe.glb");
    std::fs::write(&broken, &shipped[..shipped.len() / 2]).unwrap();
    let png = dir.join("out.png");
    let render = std::process::Command::new(env!("CARGO_BIN_EXE_lockrace"))
        .arg("--assets")
        .arg(&dir)
        .args(["render", "--cars", "1", "--tick", "1", "--size", "64x64", "--out"])
        .arg(&png)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&render.stderr);
    assert!(!render.status.success(), "a broken model rendered: {err}");
    assert!(err.contains("coupe.glb") && err.contains("header"), "{err}");
    assert!(!png.exists(), "no picture from a broken model");
    let check = std::process::Command::new(env!("CARGO_BIN_EXE_lockrace"))
        .args(["car", "model"])
        .arg(&broken)
        .output()
        .unwrap();
    assert_eq!(check.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&check.stderr).contains("coupe.glb"));
    // The shipped file itself reads, with its parts listed.
    let good = std::process::Command::new(env!("CARGO_BIN_EXE_lockrace"))
        .args([
            "car",
            "model",
            "--json",
            concat!(env!("CARGO_MANIFEST_DIR"), "/assets/cars/coupe.glb"),
        ])
        .output()
        .unwrap();
    assert!(good.status.success());
    let report: serde_json::Value = serde_json::from_slice(&good.stdout).unwrap();
    assert!(report["triangles"].as_u64().unwrap() > 1000, "{report}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_model_dropped_into_the_asset_folder_replaces_the_shipped_one() {
    let dir = temp_dir("replace");
    // The kart's model as the coupe's: every coupe is then drawn as a kart.
    std::fs::copy(
        concat!(env!("CARGO_MANIFEST_DIR"), "/assets/cars/kart.glb"),
        dir.join("cars/coupe.glb"),
    )
    .unwrap();
    let models = lockrace::internals::render::model::load::with_dir(&dir).unwrap();
    let shipped = Models::shipped();
    assert_eq!(
        models.car("coupe").unwrap().triangles(),
        shipped.car("kart").unwrap().triangles()
    );
    assert_eq!(
        models.car("gt").unwrap().triangles(),
        shipped.car("gt").unwrap().triangles(),
        "the others stay shipped"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_sixth_car_is_its_ron_and_glb_and_is_drawn_from_its_model() {
    if !adapter_or_skip() {
        return;
    }
    // A car of one's own: the coupe's file under another name, the GT's model beside it. The
    // two files are all it takes.
    let dir = temp_dir("sixth");
    let coupe = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/assets/cars/coupe.ron")).unwrap();
    std::fs::write(
        dir.join("cars/aardvark.ron"),
        coupe.replace("name: \"coupe\"", "name: \"aardvark\""),
    )
    .unwrap();
    std::fs::copy(
        concat!(env!("CARGO_MANIFEST_DIR"), "/assets/cars/gt.glb"),
        dir.join("cars/aardvark.glb"),
    )
    .unwrap();
    let assets = Assets::with_folder(Some(&dir)).unwrap();
    assert_eq!(assets.cars.len(), 6, "{:?}", assets.cars.keys().collect::<Vec<_>>());
    // The shot races the set's first car by name: the new one.
    assert_eq!(assets.cars.keys().next().map(String::as_str), Some("aardvark"));
    let models = lockrace::internals::render::model::load::with_dir(&dir).unwrap();
    let model = models.car("aardvark").expect("its model is read beside its file");
    assert_eq!(model.triangles(), Models::shipped().car("gt").unwrap().triangles());
    let (drawn, scene, camera, adapter) = render_shot(&assets, &close_up(Some(models))).unwrap();
    let (boxes, ..) = render_shot(&assets, &close_up(Some(Models::none()))).unwrap();
    let check = lockrace::internals::render::offscreen::check_image(&drawn, &scene, &camera);
    assert_eq!(check.cars_seen, vec![Some(true)], "{adapter}");
    // Drawn from its model: the picture of the car is not its boxes'.
    let (x, y) = camera.project(scene.cars[0].0, drawn.width, drawn.height).unwrap();
    let differing = (0..drawn.width * drawn.height)
        .filter(|i| {
            let (px, py) = (i % drawn.width, i / drawn.width);
            px.abs_diff(x) < 120 && py.abs_diff(y) < 120 && drawn.pixel(px, py) != boxes.pixel(px, py)
        })
        .count();
    assert!(
        differing > 2000,
        "only {differing} pixels differ from the boxes ({adapter})"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn every_shipped_car_file_is_embedded_with_its_model() {
    // The embedded lists are made from assets/cars itself (build.rs): a car there is in the
    // binary's set, and drawn from its model, with no other list to edit.
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/assets/cars");
    let stems = |ext: &str| -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .filter_map(|e| e.ok()?.file_name().into_string().ok())
            .filter_map(|n| n.strip_suffix(ext).map(str::to_string))
            .collect();
        names.sort();
        names
    };
    let assets = Assets::embedded().unwrap();
    let embedded: Vec<String> = assets.cars.keys().cloned().collect();
    assert_eq!(stems(".ron"), embedded, "every car file, and nothing else, is embedded");
    let shipped = Models::shipped();
    for car in &embedded {
        assert!(
            shipped.car(car).is_some(),
            "{car} has no shipped model: it would be drawn as boxes"
        );
    }
    let models = stems(".glb");
    assert!(models.contains(&"wheel".to_string()), "{models:?}");
}
