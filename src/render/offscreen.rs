//! Offscreen rendering of a bot race: `lockrace render` (a PNG of tick T), the image checks the
//! tests use (not blank, each car's colour near its projected position, the gate colour
//! present), and `lockrace bench render` (frame times).
//! May import: render::{scene, camera, gpu, look, model, marks, renderer, image, error}, sim, assets, serde.

use std::sync::Arc;
use std::time::Instant;

use glam::Vec3;
use serde::Serialize;

use crate::assets::Assets;
use crate::render::camera::{Camera, CameraMode};
use crate::render::error::RenderError;
use crate::render::image::Image;
use crate::render::look::{Look, LookChoice};
use crate::render::marks::TyreMarks;
use crate::render::model::Models;
use crate::render::renderer::Renderer;
use crate::render::scene::{self, car_color, Scene, GATE_COLOR};
use crate::sim::view::RaceView;
use crate::sim::{Driver, Sim};

/// What to render.
#[derive(Clone, Debug)]
pub struct Shot {
    /// Track.
    pub track: String,
    /// Cars (bots).
    pub cars: u8,
    /// Tick to render.
    pub tick: u32,
    /// Camera.
    pub camera: CameraMode,
    /// Image size.
    pub width: u32,
    /// Image size.
    pub height: u32,
    /// How it is drawn (default: the adapter's look, [`Look::for_adapter`]).
    pub look: LookChoice,
    /// The car models (default, `None`: the shipped ones, [`Models::shipped`]).
    pub models: Option<Arc<Models>>,
}

impl Default for Shot {
    /// Eight bots on the circuit at tick 600, from the chase camera, 1280x720, in the
    /// adapter's look.
    fn default() -> Shot {
        Shot {
            track: "circuit".into(),
            cars: 8,
            tick: 600,
            camera: CameraMode::Chase,
            width: 1280,
            height: 720,
            look: LookChoice::default(),
            models: None,
        }
    }
}

/// Runs the bot race of `shot` to its tick and builds the scene and camera (car 0 followed).
pub fn stage(assets: &Assets, shot: &Shot) -> Result<(Sim, Scene, Camera), String> {
    let names: Vec<&str> = assets.cars.keys().map(String::as_str).collect();
    let cars: Vec<(&str, Driver)> = (0..shot.cars as usize)
        .map(|i| (names[i % names.len()], Driver::Bot))
        .collect();
    let laps = assets.laps_on(&shot.track, 3);
    let setup = assets.setup(&shot.track, &cars, laps).map_err(|e| e.to_string())?;
    let mut sim = Sim::new(&setup).map_err(|e| e.to_string())?;
    let inputs = crate::sim::input::FrameInputs {
        inputs: vec![Default::default(); cars.len()],
        retire: 0,
    };
    let mut marks = TyreMarks::for_surfaces(&setup.surfaces.surfaces);
    while sim.tick().0 < shot.tick && !sim.is_over() {
        sim.step(&inputs);
        marks.update(&RaceView::of(&sim));
    }
    let models = shot.models.as_deref().unwrap_or(Models::shipped());
    let mut scene = scene::SceneBuilder::with_models(sim.setup(), models).frame(&RaceView::of(&sim), 0, None);
    marks.draw(sim.tick().0, &mut scene);
    let camera = match shot.camera {
        CameraMode::Chase => {
            let (p, r) = scene.cars.first().copied().unwrap_or_default();
            Camera::chase(p, r, 0.0)
        }
        CameraMode::CloseUp => {
            let (p, r) = scene.cars.first().copied().unwrap_or_default();
            Camera::close_up(p, r)
        }
        CameraMode::Overview => {
            let mut points: Vec<Vec3> = scene.cars.iter().map(|c| c.0).collect();
            let track = &sim.setup().track;
            points.extend(track.checkpoints.iter().map(|g| Vec3::from(g.position)));
            points.push(Vec3::from(track.finish.position));
            Camera::overview(&points)
        }
    };
    Ok((sim, scene, camera))
}

/// Renders `shot` into an image.
pub fn render_shot(assets: &Assets, shot: &Shot) -> Result<(Image, Scene, Camera, String), RenderError> {
    let (_, scene, camera) = stage(assets, shot).map_err(RenderError::Png)?;
    let mut renderer = Renderer::with_look(shot.width, shot.height, &shot.look)?;
    let image = renderer.render(&scene, &camera)?;
    Ok((image, scene, camera, renderer.adapter.clone()))
}

/// Whether a pixel shows `color` under some lighting: the same direction in RGB, not dark.
fn shows(px: [u8; 4], color: [f32; 3]) -> bool {
    let p = Vec3::new(px[0] as f32, px[1] as f32, px[2] as f32) / 255.0;
    let c = Vec3::from(color);
    p.length() > 0.12 && p.normalize().dot(c.normalize()) > 0.985
}

/// What an image check found.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct ImageCheck {
    /// Distinct colours (quantized to 4 bits a channel).
    pub distinct_colors: usize,
    /// Per car: whether its colour shows within 24 px of its projected position (`None`: off
    /// screen).
    pub cars_seen: Vec<Option<bool>>,
    /// Pixels showing the gate colour.
    pub gate_pixels: usize,
}

/// Checks an image against the scene it shows.
pub fn check_image(image: &Image, scene: &Scene, camera: &Camera) -> ImageCheck {
    let mut colors = std::collections::BTreeSet::new();
    let mut gate_pixels = 0;
    for px in image.rgba.chunks(4) {
        colors.insert((px[0] >> 4, px[1] >> 4, px[2] >> 4));
        if shows([px[0], px[1], px[2], 255], GATE_COLOR) {
            gate_pixels += 1;
        }
    }
    let cars_seen = scene
        .cars
        .iter()
        .enumerate()
        .map(|(slot, (pos, _))| {
            let (x, y) = camera.project(*pos, image.width, image.height)?;
            let r = 24i64;
            let found = (-r..=r).any(|dy| {
                (-r..=r).any(|dx| {
                    let (px, py) = (x as i64 + dx, y as i64 + dy);
                    px >= 0
                        && py >= 0
                        && (px as u32) < image.width
                        && (py as u32) < image.height
                        && shows(image.pixel(px as u32, py as u32), car_color(slot as u8))
                })
            });
            Some(found)
        })
        .collect();
    ImageCheck {
        distinct_colors: colors.len(),
        cars_seen,
        gate_pixels,
    }
}

/// `bench render`: frame times drawing a race offscreen.
#[derive(Clone, Debug, Serialize)]
pub struct RenderBench {
    /// The adapter.
    pub adapter: String,
    /// Image size.
    pub width: u32,
    /// Image size.
    pub height: u32,
    /// Cars.
    pub cars: u8,
    /// Frames timed.
    pub frames: u32,
    /// How the frames were drawn.
    pub look: Look,
    /// The scene drawn at this percent of the image's sides, stretched over it (100: none).
    pub render_scale: u8,
    /// Mean frame time, scene building and readback included (ms).
    pub mean_ms: f64,
    /// Median (ms).
    pub p50_ms: f64,
    /// 95th percentile (ms).
    pub p95_ms: f64,
    /// 99th percentile (ms).
    pub p99_ms: f64,
    /// Frames per second at the mean.
    pub fps: f64,
    /// Instances in a frame's scene (mean).
    pub instances: f64,
    /// Of those, left out as outside the camera's view (mean).
    pub culled: f64,
}

/// Renders `frames` frames of a race (advancing one tick between frames) and times them.
pub fn bench_render(assets: &Assets, shot: &Shot, frames: u32) -> Result<RenderBench, RenderError> {
    let (mut sim, _, _) = stage(assets, shot).map_err(RenderError::Png)?;
    let mut renderer = Renderer::with_look(shot.width, shot.height, &shot.look)?;
    let builder = scene::SceneBuilder::new(sim.setup());
    let inputs = crate::sim::input::FrameInputs {
        inputs: vec![Default::default(); shot.cars as usize],
        retire: 0,
    };
    let mut times = Vec::with_capacity(frames as usize);
    let (mut instances, mut culled) = (0u64, 0u64);
    for k in 0..frames + 5 {
        sim.step(&inputs);
        let start = Instant::now();
        let scene = builder.frame(&crate::sim::view::RaceView::of(&sim), 0, None);
        let (p, r) = scene.cars.first().copied().unwrap_or_default();
        renderer.render(&scene, &Camera::chase(p, r, 0.0))?;
        // The first frames compile pipelines and warm caches.
        if k >= 5 {
            times.push(start.elapsed().as_secs_f64() * 1000.0);
            instances += scene.instances.len() as u64;
            culled += u64::from(renderer.scene_pipeline().culled());
        }
    }
    let mean = times.iter().sum::<f64>() / times.len().max(1) as f64;
    let mut sorted = times.clone();
    sorted.sort_by(f64::total_cmp);
    let at = |percent: usize| sorted.get(sorted.len() * percent / 100).copied().unwrap_or(mean);
    Ok(RenderBench {
        adapter: renderer.adapter.clone(),
        width: shot.width,
        height: shot.height,
        cars: shot.cars,
        frames,
        look: renderer.look(),
        render_scale: renderer.render_scale(),
        mean_ms: mean,
        p50_ms: at(50),
        p95_ms: at(95),
        p99_ms: at(99),
        fps: 1000.0 / mean,
        instances: instances as f64 / frames.max(1) as f64,
        culled: culled as f64 / frames.max(1) as f64,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::gpu::SKY_HORIZON;

    #[test]
    fn the_image_check_fails_a_blank_image() {
        let assets = Assets::embedded().unwrap();
        let shot = Shot {
            track: "arena".into(),
            cars: 2,
            tick: 0,
            camera: CameraMode::Overview,
            width: 64,
            height: 36,
            ..Shot::default()
        };
        let (_, scene, camera) = stage(&assets, &shot).unwrap();
        let sky = SKY_HORIZON.map(|c| (c * 255.0) as u8);
        let blank = Image {
            width: 64,
            height: 36,
            rgba: [sky[0], sky[1], sky[2], 255].repeat(64 * 36),
        };
        let check = check_image(&blank, &scene, &camera);
        assert_eq!(check.distinct_colors, 1);
        assert_eq!(check.gate_pixels, 0);
        assert!(check.cars_seen.iter().all(|s| *s != Some(true)), "{check:?}");
    }
}
