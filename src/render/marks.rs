//! What sliding tyres leave: skid marks on the ground (strips along each sliding wheel's path,
//! in a ring of at most [`MAX_MARKS`], the oldest dropped first) and tyre smoke (puffs that
//! rise, grow and go, at most [`MAX_PUFFS`]), each as the ground under the wheel makes them:
//! black marks and white smoke on tarmac, ruts and dust on gravel, sand and dirt (sooner: loose
//! ground flies at a gentler slide), torn turf on grass, and white spray on snow. Fed one
//! [`RaceView`] per tick and drawn into a [`Scene`]: render state only, never read by the
//! sim, so it changes no hash.
//! May import: render::scene, sim (views; its tests run races), assets (tests), glam.

use std::collections::VecDeque;

use glam::{Mat4, Vec3};

use crate::render::scene::{Instance, Material, Scene, CUBE, SPHERE};
use crate::sim::view::RaceView;

/// Most skid-mark strips kept (the decal ring).
pub const MAX_MARKS: usize = 2048;
/// Most smoke puffs alive.
pub const MAX_PUFFS: usize = 192;
/// A tyre sliding faster than this (m/s) marks the ground.
pub const MARK_SLIP: f32 = 2.5;
/// A tyre sliding faster than this (m/s) smokes on tarmac.
pub const SMOKE_SLIP: f32 = 7.0;
/// Ticks a puff lives (1.5 s at 60 Hz).
const PUFF_TICKS: u32 = 90;
/// Shortest strip (m): a crawling slide adds no strip per tick.
const MIN_STRIP: f32 = 0.2;
/// A wheel that moved farther than this in a tick (a respawn, a seek) starts a new mark.
const MAX_STRIP: f32 = 3.0;

/// What a sliding tyre leaves on one kind of ground.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ground {
    /// The marks' colour.
    pub mark: [f32; 3],
    /// The smoke's (or dust's) colour.
    pub smoke: [f32; 3],
    /// A tyre sliding faster than this (m/s) smokes here.
    pub smoke_slip: f32,
}

/// Tarmac, concrete, kerbs: black marks, white smoke.
pub const PAVED: Ground = Ground {
    mark: [0.06, 0.06, 0.065],
    smoke: [0.86, 0.86, 0.84],
    smoke_slip: SMOKE_SLIP,
};
/// Gravel, sand, dirt, mud: dark ruts and a cloud of dust at half the slide.
pub const LOOSE: Ground = Ground {
    mark: [0.24, 0.19, 0.13],
    smoke: [0.66, 0.56, 0.41],
    smoke_slip: 3.5,
};
/// Grass: torn turf and thrown earth.
pub const GRASS: Ground = Ground {
    mark: [0.1, 0.15, 0.06],
    smoke: [0.36, 0.31, 0.19],
    smoke_slip: 5.0,
};
/// Snow and ice: pale grooves and white spray.
pub const SNOW: Ground = Ground {
    mark: [0.62, 0.66, 0.7],
    smoke: [0.96, 0.97, 1.0],
    smoke_slip: 3.0,
};

impl Ground {
    /// The ground a surface named `name` (a surface table's name) is.
    pub fn of(name: &str) -> Ground {
        match name.to_ascii_lowercase().as_str() {
            "gravel" | "sand" | "dirt" | "mud" => LOOSE,
            "grass" => GRASS,
            "snow" | "ice" => SNOW,
            _ => PAVED,
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Puff {
    at: Vec3,
    born: u32,
    color: [f32; 3],
}

/// The marks and smoke of one race, as of the last tick fed.
#[derive(Clone, Debug, Default)]
pub struct TyreMarks {
    marks: VecDeque<(Mat4, [f32; 3])>,
    puffs: VecDeque<Puff>,
    /// Per car, per wheel: where its current mark's last strip ended.
    ends: Vec<Vec<Option<Vec3>>>,
    tick: Option<u32>,
    /// By surface id: its ground (an id beyond the list is paved).
    grounds: Vec<Ground>,
}

impl TyreMarks {
    /// Marks for a race whose surfaces (ids in order) are named `surfaces`; `default()` treats
    /// every surface as tarmac.
    pub fn for_surfaces(surfaces: &[String]) -> TyreMarks {
        TyreMarks {
            grounds: surfaces.iter().map(|n| Ground::of(n)).collect(),
            ..TyreMarks::default()
        }
    }

    /// Skid-mark strips kept.
    pub fn marks(&self) -> usize {
        self.marks.len()
    }

    /// Smoke puffs alive.
    pub fn puffs(&self) -> usize {
        self.puffs.len()
    }

    /// Adds what the sliding tyres of `view` leave. A view of the same tick again adds nothing
    /// (a window draws several frames a tick); an earlier tick (a replay seek, a restart)
    /// clears everything first.
    pub fn update(&mut self, view: &RaceView) {
        if self.tick.is_some_and(|t| view.tick <= t) {
            if self.tick == Some(view.tick) {
                return;
            }
            *self = TyreMarks {
                grounds: std::mem::take(&mut self.grounds),
                ..TyreMarks::default()
            };
        }
        self.tick = Some(view.tick);
        while self
            .puffs
            .front()
            .is_some_and(|p| view.tick.saturating_sub(p.born) >= PUFF_TICKS)
        {
            self.puffs.pop_front();
        }
        self.ends.resize(view.cars.len(), Vec::new());
        for (car, ends) in view.cars.iter().zip(&mut self.ends) {
            ends.resize(car.wheels.len(), None);
            let up = car.rotation * Vec3::Y;
            for (w, end) in car.wheels.iter().zip(ends.iter_mut()) {
                if !car.present || !w.contact || w.slip < MARK_SLIP {
                    *end = None;
                    continue;
                }
                let ground = self.grounds.get(usize::from(w.surface)).copied().unwrap_or(PAVED);
                // The contact patch, lifted off the ground so the strip never fights it.
                let patch = car.position + car.rotation * (w.center - Vec3::Y * w.radius) + up * 0.015;
                if w.slip >= ground.smoke_slip && view.tick.is_multiple_of(3) {
                    if self.puffs.len() == MAX_PUFFS {
                        self.puffs.pop_front();
                    }
                    self.puffs.push_back(Puff {
                        at: patch + up * 0.2,
                        born: view.tick,
                        color: ground.smoke,
                    });
                }
                let Some(from) = *end else {
                    *end = Some(patch);
                    continue;
                };
                let length = from.distance(patch);
                if length > MAX_STRIP {
                    *end = Some(patch);
                } else if length >= MIN_STRIP {
                    if self.marks.len() == MAX_MARKS {
                        self.marks.pop_front();
                    }
                    self.marks
                        .push_back((strip(from, patch, up, w.width * 0.9), ground.mark));
                    *end = Some(patch);
                }
            }
        }
    }

    /// Draws the marks into `scene` and the smoke as see-through puffs, as of `tick`.
    pub fn draw(&self, tick: u32, scene: &mut Scene) {
        scene.instances.extend(self.marks.iter().map(|(model, color)| Instance {
            mesh: CUBE,
            model: *model,
            color: *color,
            material: Material::Ground,
        }));
        scene.ghosts.extend(self.puffs.iter().map(|p| {
            let age = tick.saturating_sub(p.born).min(PUFF_TICKS) as f32 / PUFF_TICKS as f32;
            Instance {
                mesh: SPHERE,
                model: Mat4::from_scale_rotation_translation(
                    Vec3::splat(0.2 + 0.55 * age),
                    glam::Quat::IDENTITY,
                    p.at + Vec3::Y * (0.7 * age),
                ),
                color: p.color,
                material: Material::Plain,
            }
        }));
    }
}

/// A thin strip from `a` to `b`, `width` wide, lying in the plane whose normal is `up`.
fn strip(a: Vec3, b: Vec3, up: Vec3, width: f32) -> Mat4 {
    let along = (b - a).normalize_or(Vec3::Z);
    let across = up.cross(along).normalize_or(Vec3::X);
    let normal = along.cross(across);
    Mat4::from_cols(
        (across * width).extend(0.0),
        (normal * 0.01).extend(0.0),
        (along * a.distance(b)).extend(0.0),
        ((a + b) * 0.5).extend(1.0),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::assets::Assets;
    use crate::sim::input::{FrameInputs, PlayerInput};
    use crate::sim::{Driver, Sim};

    /// Steps `sim` `ticks` times with `input`, feeding every tick to `marks`.
    fn drive(mut sim: Sim, marks: &mut TyreMarks, input: PlayerInput, ticks: u32) -> Sim {
        for _ in 0..ticks {
            sim.step(&FrameInputs {
                inputs: vec![input],
                retire: 0,
            });
            marks.update(&RaceView::of(&sim));
        }
        sim
    }

    #[test]
    fn a_sliding_car_marks_the_ground_and_smokes_and_a_rolling_one_does_not() {
        let assets = Assets::embedded().unwrap();
        let setup = assets.setup("arena", &[("coupe", Driver::Human)], 1).unwrap();
        let mut sim = Sim::new(&setup).unwrap();
        let mut marks = TyreMarks::default();
        // Standing, then rolling gently: no slide, no marks.
        sim = drive(sim, &mut marks, PlayerInput::default(), 240);
        let gentle = PlayerInput {
            throttle: 60,
            ..PlayerInput::default()
        };
        sim = drive(sim, &mut marks, gentle, 120);
        assert_eq!((marks.marks(), marks.puffs()), (0, 0), "nothing slid");
        // Full throttle from low speed, then the handbrake in a full-lock turn: it slides.
        let launch = PlayerInput {
            throttle: 255,
            ..PlayerInput::default()
        };
        sim = drive(sim, &mut marks, launch, 150);
        let slide = PlayerInput {
            throttle: 255,
            steer: 127,
            buttons: crate::sim::input::BUTTON_HANDBRAKE,
            ..PlayerInput::default()
        };
        sim = drive(sim, &mut marks, slide, 90);
        assert!(marks.marks() > 20, "a slide leaves marks ({})", marks.marks());
        let mut scene = Scene::default();
        marks.draw(sim.tick().0, &mut scene);
        assert_eq!(scene.instances.len(), marks.marks());
        assert_eq!(scene.ghosts.len(), marks.puffs());
        // Every strip lies near the ground, under the car's wheels' height.
        for m in &scene.instances {
            let centre = m.model.w_axis.truncate();
            assert!(centre.y < 1.0 && centre.is_finite(), "{centre}");
        }
    }

    #[test]
    fn the_rings_are_bounded_and_an_earlier_tick_clears_them() {
        let assets = Assets::embedded().unwrap();
        let setup = assets.setup("arena", &[("coupe", Driver::Human)], 1).unwrap();
        let sim = Sim::new(&setup).unwrap();
        let mut view = RaceView::of(&sim);
        let mut marks = TyreMarks::default();
        // A car that teleports 1 m every tick with every wheel sliding hard.
        for tick in 0..(MAX_MARKS as u32 * 2) {
            view.tick = tick;
            view.cars[0].position = Vec3::new(tick as f32 * 0.5 % 500.0, 0.0, 0.0);
            view.cars[0].present = true;
            for w in &mut view.cars[0].wheels {
                w.contact = true;
                w.slip = 20.0;
            }
            marks.update(&view);
            assert!(marks.marks() <= MAX_MARKS && marks.puffs() <= MAX_PUFFS);
        }
        assert_eq!(marks.marks(), MAX_MARKS, "full, the oldest dropped");
        let again = marks.marks();
        marks.update(&view);
        assert_eq!(marks.marks(), again, "the same tick twice adds nothing");
        view.tick = 5;
        marks.update(&view);
        assert_eq!((marks.marks(), marks.puffs()), (0, 0), "a seek back clears the ground");
    }

    #[test]
    fn loose_ground_throws_dust_at_a_gentler_slide_than_tarmac_smokes() {
        let assets = Assets::embedded().unwrap();
        let setup = assets.setup("rally", &[("coupe", Driver::Human)], 1).unwrap();
        let names = &setup.surfaces.surfaces;
        let id = |name: &str| names.iter().position(|n| n == name).unwrap() as u16;
        let sim = Sim::new(&setup).unwrap();
        let slide = |surface: u16, slip: f32| {
            let mut view = RaceView::of(&sim);
            let mut marks = TyreMarks::for_surfaces(names);
            for tick in 0..60u32 {
                view.tick = tick;
                view.cars[0].present = true;
                view.cars[0].position = Vec3::new(tick as f32 * 0.3, 0.0, 0.0);
                for w in &mut view.cars[0].wheels {
                    (w.contact, w.slip, w.surface) = (true, slip, surface);
                }
                marks.update(&view);
            }
            let mut scene = Scene::default();
            marks.draw(60, &mut scene);
            scene
        };
        // A 4 m/s slide: dust on gravel, marks but no smoke on tarmac.
        let gravel = slide(id("gravel"), 4.0);
        assert!(!gravel.ghosts.is_empty(), "no dust on gravel");
        assert!(gravel.ghosts.iter().all(|g| g.color == LOOSE.smoke));
        assert!(gravel.instances.iter().all(|m| m.color == LOOSE.mark));
        let tarmac = slide(id("asphalt"), 4.0);
        assert!(tarmac.ghosts.is_empty() && !tarmac.instances.is_empty());
        assert!(tarmac.instances.iter().all(|m| m.color == PAVED.mark));
        // Hard enough, tarmac smokes white; grass throws earth.
        assert!(slide(id("asphalt"), 9.0).ghosts.iter().all(|g| g.color == PAVED.smoke));
        let grass = slide(id("grass"), 9.0);
        assert!(!grass.ghosts.is_empty() && grass.ghosts.iter().all(|g| g.color == GRASS.smoke));
        // A seek back keeps the race's grounds.
        let mut marks = TyreMarks::for_surfaces(names);
        let mut view = RaceView::of(&sim);
        view.tick = 10;
        marks.update(&view);
        view.tick = 2;
        marks.update(&view);
        assert_eq!(marks.grounds.len(), names.len());
    }
}
