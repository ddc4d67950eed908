//! What to draw, computed on the CPU from a sim (read only; rendering never touches it): the
//! meshes (a unit cube, a sphere, the track's triangle meshes) and one instance per thing
//! (model matrix and colour). Track objects in their colour (mesh parts by surface), dynamic
//! props, cars (their glTF models from `render::model`, paint in the player's colour, or their
//! chassis boxes when a car has no model; wheels), the checkpoint gates the followed car may
//! see (seed rule: sequential shows only the next gate, random all remaining, then the finish),
//! start grid posts for the first 5 s, the trackside scenery (`render::scenery`), and a ground
//! plane.
//! May import: sim, assets, render::{mesh, model, scenery}, glam.

use glam::{Mat4, Quat, Vec3};

use std::collections::BTreeMap;
use std::sync::Arc;

use crate::render::mesh::{cube, cylinder, sphere};
pub use crate::render::mesh::{Instance, Material, Mesh, Vertex, CUBE, CYLINDER, SPHERE};
use crate::render::model::{Model, Models, PartRole};
use crate::render::scenery;

use crate::sim::race::RaceState;
use crate::sim::track::{rotation_from_degrees, CheckpointOrder, Gate, Shape, TrackSpec};
use crate::sim::view::{CarFrame, RaceView};
use crate::sim::{RaceSetup, Sim};

/// Everything to draw in one frame.
#[derive(Clone, Debug, Default)]
pub struct Scene {
    /// Meshes: 0 the unit cube, 1 the unit sphere, 2 the unit cylinder, then the track's
    /// meshes; shared by every frame of a race (renderers upload them once per `Arc`).
    pub meshes: Arc<Vec<Mesh>>,
    /// Instances.
    pub instances: Vec<Instance>,
    /// Instances drawn see-through (a time trial's ghost): every other pixel, so what is
    /// behind shows and no sorting is needed.
    pub ghosts: Vec<Instance>,
    /// Car positions by slot (for cameras and image checks).
    pub cars: Vec<(Vec3, Quat)>,
}

/// Colour of checkpoint gates.
#[doc(hidden)]
pub const GATE_COLOR: [f32; 3] = [1.0, 0.85, 0.0];
/// Player colours by slot (repeating): saturated, far from the sky, the ground and the gates.
#[doc(hidden)]
pub const CAR_COLORS: [[f32; 3]; 8] = [
    [0.9, 0.05, 0.05],
    [0.05, 0.2, 0.95],
    [0.95, 0.45, 0.0],
    [0.6, 0.05, 0.85],
    [0.0, 0.8, 0.8],
    [0.95, 0.2, 0.6],
    [0.5, 0.9, 0.05],
    [0.95, 0.95, 0.95],
];
/// Grid posts disappear this many ticks after the start (seed: 5 s).
const GRID_POSTS_TICKS: u32 = 5 * 60;

/// The player colour of `slot`.
#[doc(hidden)]
pub fn car_color(slot: u8) -> [f32; 3] {
    CAR_COLORS[slot as usize % CAR_COLORS.len()]
}

fn surface_color(name: Option<&str>) -> [f32; 3] {
    match name {
        Some("asphalt") => [0.22, 0.22, 0.24],
        Some("concrete") => [0.55, 0.55, 0.52],
        Some("grass") => [0.18, 0.45, 0.15],
        Some("sand") => [0.76, 0.67, 0.45],
        Some("wood") => [0.5, 0.33, 0.17],
        Some("metal") => [0.6, 0.62, 0.66],
        Some("rubber") | Some("tyre") => [0.08, 0.08, 0.08],
        _ => [0.4, 0.4, 0.4],
    }
}

/// Flat-shaded triangles of one mesh part.
fn part_mesh(vertices: &[[f32; 3]], scale: f32, triangles: &[[u32; 3]]) -> Mesh {
    let mut m = Mesh::default();
    for t in triangles {
        let p: Vec<Vec3> = t
            .iter()
            .filter_map(|i| vertices.get(*i as usize))
            .map(|v| Vec3::from(*v) * scale)
            .collect();
        if p.len() != 3 {
            continue;
        }
        let n = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
        let base = m.vertices.len() as u32;
        for q in &p {
            m.vertices.push(Vertex {
                position: (*q).into(),
                normal: n.into(),
            });
        }
        // Both windings: track meshes are open surfaces seen from either side.
        m.indices.extend([base, base + 1, base + 2, base, base + 2, base + 1]);
    }
    m
}

fn boxed(position: Vec3, rotation: Quat, size: Vec3) -> Mat4 {
    Mat4::from_scale_rotation_translation(size, rotation, position)
}

/// The gates the car in `slot` sees (seed rule).
#[doc(hidden)]
pub fn visible_gates<'a>(track: &'a TrackSpec, race: &RaceState, slot: u8) -> Vec<&'a Gate> {
    let Some(car) = race.cars.get(slot as usize) else {
        return Vec::new();
    };
    if car.finished || car.retired {
        return Vec::new();
    }
    let remaining: Vec<&Gate> = track
        .checkpoints
        .iter()
        .enumerate()
        .filter(|(i, _)| car.passed & (1u64 << i) == 0)
        .map(|(_, g)| g)
        .collect();
    match (remaining.is_empty(), track.checkpoint_order) {
        (true, _) => vec![&track.finish],
        (false, CheckpointOrder::Sequential) => vec![remaining[0]],
        (false, _) => remaining,
    }
}

/// Posts, a bar and a sill around a gate's box.
fn gate_instances(gate: &Gate, out: &mut Vec<Instance>) {
    let rot = rotation_from_degrees(gate.rotation);
    let c = Vec3::from(gate.position);
    let s = Vec3::from(gate.size);
    let post = Vec3::new(0.3, s.y, 0.3);
    for side in [-0.5f32, 0.5] {
        out.push(Instance {
            mesh: CUBE,
            model: boxed(c + rot * Vec3::new(side * s.x, 0.0, 0.0), rot, post),
            color: GATE_COLOR,
            material: Material::Plain,
        });
    }
    out.push(Instance {
        mesh: CUBE,
        model: boxed(c + rot * Vec3::new(0.0, 0.5 * s.y, 0.0), rot, Vec3::new(s.x, 0.3, 0.3)),
        color: GATE_COLOR,
        material: Material::Plain,
    });
}

/// A grid slot's box painted on the road (drawn only: the track and its fingerprint are
/// untouched): a line across in front of the car and a short one down each side.
fn grid_box(slot: &crate::sim::track::GridSlot, out: &mut Vec<Instance>) {
    let rot = Quat::from_rotation_y(slot.yaw_deg.to_radians());
    // Just above the road, so the paint neither fights it for depth nor floats.
    let at = Vec3::from(slot.position) + Vec3::Y * 0.025;
    for (centre, size) in [
        (Vec3::new(0.0, 0.0, 2.6), Vec3::new(2.6, 0.01, 0.18)),
        (Vec3::new(-1.21, 0.0, 1.85), Vec3::new(0.18, 0.01, 1.5)),
        (Vec3::new(1.21, 0.0, 1.85), Vec3::new(0.18, 0.01, 1.5)),
    ] {
        out.push(Instance {
            mesh: CUBE,
            model: boxed(at + rot * centre, rot, size),
            color: GRID_PAINT,
            material: Material::Plain,
        });
    }
}

/// Colour of brake lights while braking, and unlit.
#[doc(hidden)]
pub const BRAKE_LIT: [f32; 3] = [1.0, 0.05, 0.02];
const BRAKE_UNLIT: [f32; 3] = [0.3, 0.02, 0.02];
/// Colour of headlights (always on).
#[doc(hidden)]
pub const HEADLIGHT: [f32; 3] = [1.0, 0.95, 0.78];
/// Colour of the painted grid boxes.
#[doc(hidden)]
pub const GRID_PAINT: [f32; 3] = [0.93, 0.93, 0.91];
const TYRE: [f32; 3] = [0.05, 0.05, 0.05];
const HUB: [f32; 3] = [0.55, 0.55, 0.58];

/// A dynamic track object: which prop pose moves it, and how it is drawn.
#[derive(Clone, Debug)]
struct PropDraw {
    mesh: u32,
    size: Vec3,
    color: [f32; 3],
    material: Material,
}

/// A model's parts as drawn: (mesh index, role, the file's colour).
type PartDraws = Vec<(u32, PartRole, [f32; 3])>;

/// A car's drawn shape: its model's parts, or (a car without a model) its chassis boxes
/// (local model matrices) with rear lights and headlights placed on them; the wheels come with
/// each frame, drawn with the wheel model when there is one.
#[derive(Clone, Debug, PartialEq)]
#[doc(hidden)]
pub struct CarShape {
    boxes: Vec<Mat4>,
    lights: [Vec3; 2],
    heads: [Vec3; 2],
    /// The model's parts: (mesh index, role, the file's colour).
    model: Option<PartDraws>,
    wheel: Option<PartDraws>,
}

impl CarShape {
    /// The shape of a car spec.
    pub fn of(car: &crate::sim::vehicle::spec::CarSpec) -> CarShape {
        let boxes: Vec<Mat4> = car
            .chassis
            .iter()
            .map(|b| {
                boxed(
                    Vec3::from(b.position),
                    rotation_from_degrees(b.rotation),
                    Vec3::from(b.size),
                )
            })
            .collect();
        // Rear lights on the back face of the lowest-backed chassis box (+z is forward).
        let rear = car
            .chassis
            .iter()
            .min_by(|a, b| (a.position[2] - a.size[2] / 2.0).total_cmp(&(b.position[2] - b.size[2] / 2.0)));
        let lights = rear.map_or([Vec3::ZERO; 2], |b| {
            let z = b.position[2] - b.size[2] / 2.0;
            let y = b.position[1] + b.size[1] * 0.2;
            let x = b.size[0] * 0.35;
            [Vec3::new(b.position[0] - x, y, z), Vec3::new(b.position[0] + x, y, z)]
        });
        // Headlights on the front face of the box reaching farthest forward.
        let front = car
            .chassis
            .iter()
            .max_by(|a, b| (a.position[2] + a.size[2] / 2.0).total_cmp(&(b.position[2] + b.size[2] / 2.0)));
        let heads = front.map_or([Vec3::ZERO; 2], |b| {
            let z = b.position[2] + b.size[2] / 2.0;
            let y = b.position[1] + b.size[1] * 0.1;
            let x = b.size[0] * 0.32;
            [Vec3::new(b.position[0] - x, y, z), Vec3::new(b.position[0] + x, y, z)]
        });
        CarShape {
            boxes,
            lights,
            heads,
            model: None,
            wheel: None,
        }
    }

    /// Pushes the car of `frame` at the pose `(pos, rot)` in `color` into `out`.
    pub fn draw(&self, frame: &CarFrame, (pos, rot): (Vec3, Quat), color: [f32; 3], out: &mut Vec<Instance>) {
        let body = Mat4::from_rotation_translation(rot, pos);
        let braking = frame.brake > 0.05;
        if let Some(parts) = &self.model {
            for (mesh, role, own) in parts {
                out.push(part_instance(*mesh, body, *role, *own, color, braking));
            }
        } else {
            self.draw_boxes(body, color, braking, out);
        }
        for w in &frame.wheels {
            // Steer about the car's up axis, then spin about the axle (x).
            let turn = Mat4::from_rotation_translation(Quat::from_rotation_y(w.steer_angle), w.center)
                * Mat4::from_quat(Quat::from_rotation_x(w.spin_angle));
            let size = Mat4::from_scale(Vec3::new(w.width, w.radius, w.radius));
            if let Some(parts) = &self.wheel {
                for (mesh, role, own) in parts {
                    out.push(part_instance(*mesh, body * turn * size, *role, *own, color, braking));
                }
                continue;
            }
            out.push(Instance {
                mesh: CYLINDER,
                model: body * turn * size,
                color: TYRE,
                material: Material::Rubber,
            });
            // A spoke across the hub shows the spin.
            out.push(Instance {
                mesh: CUBE,
                model: body * turn * Mat4::from_scale(Vec3::new(w.width * 1.05, w.radius * 1.5, w.radius * 0.3)),
                color: HUB,
                material: Material::Concrete,
            });
        }
    }

    /// The chassis boxes in the player's colour, with their lights.
    fn draw_boxes(&self, body: Mat4, color: [f32; 3], braking: bool, out: &mut Vec<Instance>) {
        for local in &self.boxes {
            out.push(Instance {
                mesh: CUBE,
                model: body * *local,
                color,
                material: Material::Paint,
            });
        }
        let (light, glow) = if braking {
            (BRAKE_LIT, Material::Emissive)
        } else {
            (BRAKE_UNLIT, Material::Plain)
        };
        for at in &self.lights {
            out.push(Instance {
                mesh: CUBE,
                model: body * boxed(*at, Quat::IDENTITY, Vec3::new(0.35, 0.15, 0.06)),
                color: light,
                material: glow,
            });
        }
        for at in &self.heads {
            out.push(Instance {
                mesh: CUBE,
                model: body * boxed(*at, Quat::IDENTITY, Vec3::new(0.4, 0.14, 0.06)),
                color: HEADLIGHT,
                material: Material::Emissive,
            });
        }
    }
}

/// One model part as drawn: paint in the player's colour, lights lit (the rear ones while
/// braking), the rest in the file's colour with the role's shading.
fn part_instance(mesh: u32, model: Mat4, role: PartRole, own: [f32; 3], paint: [f32; 3], braking: bool) -> Instance {
    let (color, material) = match role {
        PartRole::Paint => (paint, Material::Paint),
        PartRole::Glass => (own, Material::Glass),
        PartRole::Rubber => (own, Material::Rubber),
        PartRole::Metal => (own, Material::Concrete),
        PartRole::HeadLight => (HEADLIGHT, Material::Emissive),
        PartRole::BrakeLight if braking => (BRAKE_LIT, Material::Emissive),
        PartRole::BrakeLight => (BRAKE_UNLIT, Material::Plain),
        PartRole::Trim => (own, Material::Plain),
    };
    Instance {
        mesh,
        model,
        color,
        material,
    }
}

/// Adds a model's part meshes to `meshes`; returns what a [`CarShape`] draws of them.
fn add_model(model: &Model, meshes: &mut Vec<Mesh>) -> PartDraws {
    model
        .parts
        .iter()
        .map(|part| {
            meshes.push(part.mesh.clone());
            (meshes.len() as u32 - 1, part.role, part.color)
        })
        .collect()
}

/// The colour of a time trial's ghost: pale, so it reads as no one's car.
#[doc(hidden)]
pub const GHOST_COLOR: [f32; 3] = [0.75, 0.85, 1.0];

/// Builds frames of one race: the meshes and the static track are made once (per race), each
/// frame adds the moving parts from a [`RaceView`].
#[derive(Clone, Debug)]
pub struct SceneBuilder {
    meshes: Arc<Vec<Mesh>>,
    statics: Vec<Instance>,
    props: Vec<PropDraw>,
    track: TrackSpec,
    /// Per car: its shape.
    cars: Vec<CarShape>,
    /// Per car: its name.
    names: Vec<String>,
}

impl SceneBuilder {
    /// The builder of `setup`'s race, with the shipped car models ([`Models::shipped`]).
    pub fn new(setup: &RaceSetup) -> SceneBuilder {
        SceneBuilder::with_models(setup, Models::shipped())
    }

    /// The builder of `setup`'s race, drawing each car with its model in `models` (by car
    /// name; a car without one is drawn as its chassis boxes).
    #[doc(hidden)]
    pub fn with_models(setup: &RaceSetup, models: &Models) -> SceneBuilder {
        let mut meshes = vec![cube(), sphere(10, 16), cylinder(16)];
        // Ground far around, just below the track's own floor.
        let mut statics = vec![Instance {
            mesh: CUBE,
            model: boxed(
                Vec3::new(0.0, -0.6, 0.0),
                Quat::IDENTITY,
                Vec3::new(4000.0, 1.0, 4000.0),
            ),
            color: [0.16, 0.36, 0.14],
            material: Material::Ground,
        }];
        let mut props = Vec::new();
        for object in setup.track.objects.iter().filter(|o| !o.skip) {
            let (pos, rot) = (Vec3::from(object.position), rotation_from_degrees(object.rotation));
            let dynamic = object.mass.is_some() && !matches!(object.shape, Shape::Mesh { .. });
            // Boxes and spheres in the track author's colour; mesh parts in theirs, or by their surface.
            let color = object.colour;
            let material = Material::of_surface(object.surface.as_deref());
            let (mesh, size) = match &object.shape {
                Shape::Box { size } => (CUBE, Vec3::from(*size)),
                Shape::Sphere { radius } => (SPHERE, Vec3::splat(*radius)),
                Shape::Mesh { scale, vertices, parts } => {
                    for part in parts {
                        statics.push(Instance {
                            mesh: meshes.len() as u32,
                            model: Mat4::from_rotation_translation(rot, pos),
                            color: part.colour.unwrap_or_else(|| surface_color(part.surface.as_deref())),
                            material: Material::of_surface(part.surface.as_deref()),
                        });
                        meshes.push(part_mesh(vertices, *scale, &part.triangles));
                    }
                    continue;
                }
            };
            if dynamic {
                props.push(PropDraw {
                    mesh,
                    size,
                    color,
                    material,
                });
            } else {
                statics.push(Instance {
                    mesh,
                    model: boxed(pos, rot, size),
                    color,
                    material,
                });
            }
        }
        for slot in &setup.track.grid {
            grid_box(slot, &mut statics);
        }
        scenery::add(&setup.track.scenery, &mut meshes, &mut statics);
        // Each model's meshes once per race, however many cars use it.
        let wheel = models.wheel().map(|w| add_model(w, &mut meshes));
        let mut added: BTreeMap<&str, PartDraws> = BTreeMap::new();
        let mut cars = Vec::with_capacity(setup.cars.len());
        for entry in &setup.cars {
            let mut shape = CarShape::of(&entry.car);
            let name = entry.car.name.as_str();
            if let Some(model) = models.car(name) {
                let parts = added.entry(name).or_insert_with(|| add_model(model, &mut meshes));
                shape.model = Some(parts.clone());
                shape.wheel = wheel.clone();
            }
            cars.push(shape);
        }
        let names = setup.cars.iter().map(|entry| entry.car.name.clone()).collect();
        SceneBuilder {
            meshes: Arc::new(meshes),
            statics,
            props,
            track: setup.track.clone(),
            cars,
            names,
        }
    }

    /// The shape this race draws a car named `car` with (its model, when it has one), if a
    /// car of that name races: what a time trial's ghost of the same car is drawn with.
    #[doc(hidden)]
    pub fn shape_of(&self, car: &str) -> Option<&CarShape> {
        self.names.iter().position(|n| n == car).map(|i| &self.cars[i])
    }

    /// The frame of `view`, gates as `follow` sees them. `poses` overrides car poses
    /// (interpolated between ticks); `None` uses the view's.
    pub fn frame(&self, view: &RaceView, follow: u8, poses: Option<&[(Vec3, Quat)]>) -> Scene {
        let mut scene = Scene {
            meshes: self.meshes.clone(),
            instances: self.statics.clone(),
            ghosts: Vec::new(),
            cars: Vec::with_capacity(view.cars.len()),
        };
        for (draw, (pos, rot)) in self.props.iter().zip(&view.props) {
            scene.instances.push(Instance {
                mesh: draw.mesh,
                model: boxed(*pos, *rot, draw.size),
                color: draw.color,
                material: draw.material,
            });
        }
        for (slot, (car, shape)) in view.cars.iter().zip(&self.cars).enumerate() {
            let pose = poses
                .and_then(|p| p.get(slot).copied())
                .unwrap_or((car.position, car.rotation));
            scene.cars.push(pose);
            if car.present {
                shape.draw(car, pose, car_color(slot as u8), &mut scene.instances);
            }
        }
        for gate in visible_gates(&self.track, &view.race, follow) {
            gate_instances(gate, &mut scene.instances);
        }
        // Counted from GO: the posts stand through the start lights.
        if view.tick < view.start.go_tick() + GRID_POSTS_TICKS {
            for slot in &self.track.grid {
                let p = Vec3::from(slot.position);
                scene.instances.push(Instance {
                    mesh: CUBE,
                    model: boxed(
                        p + Vec3::new(-2.0, 0.75, 0.0),
                        Quat::IDENTITY,
                        Vec3::new(0.15, 1.5, 0.15),
                    ),
                    color: [0.9, 0.9, 0.9],
                    material: Material::Plain,
                });
            }
        }
        scene
    }
}

/// The scene of `sim`'s current state, gates as `follow` sees them. `poses` overrides car
/// poses (interpolated between ticks); `None` uses the sim's.
pub fn build(sim: &Sim, follow: u8, poses: Option<&[(Vec3, Quat)]>) -> Scene {
    SceneBuilder::new(sim.setup()).frame(&RaceView::of(sim), follow, poses)
}

/// Car poses between two ticks (`alpha` 0 = `a`, 1 = `b`), for smooth motion at any display
/// rate.
pub fn interpolate(a: &[(Vec3, Quat)], b: &[(Vec3, Quat)], alpha: f32) -> Vec<(Vec3, Quat)> {
    a.iter()
        .zip(b)
        .map(|((pa, ra), (pb, rb))| (pa.lerp(*pb, alpha), ra.slerp(*rb, alpha)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    #[cfg(feature = "models")]
    use crate::assets::Assets;
    #[cfg(feature = "models")]
    use crate::sim::Driver;

    #[test]
    fn a_bounding_sphere_holds_every_vertex_where_the_instance_puts_it() {
        let cube = cube();
        let (centre, radius) = cube.bounding_sphere();
        assert!(centre.length() < 1e-6);
        assert!((radius - 3f32.sqrt() / 2.0).abs() < 1e-5, "{radius}");
        let instance = Instance {
            mesh: CUBE,
            model: boxed(
                Vec3::new(10.0, 2.0, -4.0),
                Quat::from_rotation_y(0.7),
                Vec3::new(4.0, 1.0, 2.0),
            ),
            color: [1.0; 3],
            material: Material::Plain,
        };
        let (c, r) = instance.world_sphere((centre, radius));
        for v in &cube.vertices {
            let p = instance.model.transform_point3(v.position.into());
            assert!(p.distance(c) <= r + 1e-4, "{p} is outside ({c}, {r})");
        }
        assert_eq!(
            Mesh {
                vertices: vec![],
                indices: vec![]
            }
            .bounding_sphere(),
            (Vec3::ZERO, 0.0)
        );
    }

    // The shipped cars' glTF models (feature `models`; without it a car is its boxes).
    #[cfg(feature = "models")]
    #[test]
    fn a_scene_holds_every_car_its_gates_and_the_track() {
        let assets = Assets::embedded().unwrap();
        let setup = assets
            .setup("circuit", &[("coupe", Driver::Bot), ("hatch", Driver::Bot)], 1)
            .unwrap();
        let sim = Sim::new(&setup).unwrap();
        let scene = build(&sim, 0, None);
        assert_eq!(scene.cars.len(), 2);
        let gate_parts = scene.instances.iter().filter(|i| i.color == GATE_COLOR).count();
        assert_eq!(gate_parts, 3, "sequential: only the next gate, three parts");
        assert!(scene.instances.iter().any(|i| i.color == car_color(1)));
        // Every grid slot's painted box (three strips), and two headlights a car that shine.
        let paint = scene.instances.iter().filter(|i| i.color == GRID_PAINT).count();
        assert_eq!(paint, 3 * setup.track.grid.len());
        // The models' headlights: one part a car.
        let heads: Vec<_> = scene.instances.iter().filter(|i| i.color == HEADLIGHT).collect();
        assert_eq!(heads.len(), 2);
        assert!(heads.iter().all(|i| i.material == Material::Emissive));
        for i in &scene.instances {
            assert!((i.mesh as usize) < scene.meshes.len());
        }
        for m in scene.meshes.iter() {
            assert!(m.indices.iter().all(|i| (*i as usize) < m.vertices.len()));
        }
    }

    // The shipped cars' glTF models (feature `models`; without it a car is its boxes).
    #[cfg(feature = "models")]
    #[test]
    fn brake_lights_light_and_front_wheels_turn_with_the_controls() {
        use crate::sim::input::{FrameInputs, PlayerInput};
        let assets = Assets::embedded().unwrap();
        let setup = assets.setup("arena", &[("coupe", Driver::Human)], 1).unwrap();
        let mut sim = Sim::new(&setup).unwrap();
        let builder = SceneBuilder::new(sim.setup());
        let lit = |scene: &Scene| scene.instances.iter().filter(|i| i.color == BRAKE_LIT).count();
        let idle = builder.frame(&RaceView::of(&sim), 0, None);
        assert_eq!(lit(&idle), 0, "no brake, no lights");
        let brake_left = PlayerInput {
            steer: -127,
            brake: 255,
            ..PlayerInput::default()
        };
        for _ in 0..30 {
            sim.step(&FrameInputs {
                inputs: vec![brake_left],
                retire: 0,
            });
        }
        let view = RaceView::of(&sim);
        let braking = builder.frame(&view, 0, None);
        assert_eq!(
            lit(&braking),
            1,
            "the model's rear lights (one part) light while braking"
        );
        assert!(view.cars[0].wheels.iter().any(|w| w.steer_angle.abs() > 0.05));
        // Wheel instances (the wheel model's tyres) carry the steering: some are turned about y.
        let turned = braking
            .instances
            .iter()
            .filter(|i| i.material == Material::Rubber)
            .filter(|i| {
                let body = Mat4::from_quat(view.cars[0].rotation).inverse();
                let axle = (body * i.model).transform_vector3(Vec3::X).normalize();
                axle.z.abs() > 0.05
            })
            .count();
        assert!(turned >= 2, "the steering wheels are drawn turned ({turned})");
        assert!(
            Arc::ptr_eq(&idle.meshes, &braking.meshes),
            "meshes are shared by every frame"
        );
    }

    // The shipped cars' glTF models (feature `models`; without it a car is its boxes).
    #[cfg(feature = "models")]
    #[test]
    fn a_ghost_of_a_racing_car_gets_that_cars_model() {
        let assets = Assets::embedded().unwrap();
        let setup = assets.setup("arena", &[("hatch", Driver::Bot)], 1).unwrap();
        let builder = SceneBuilder::new(&setup);
        let shape = builder.shape_of("hatch").expect("the hatch races");
        assert!(shape.model.is_some() && shape.wheel.is_some(), "drawn from its model");
        assert!(
            builder.shape_of("gt").is_none(),
            "no gt races: the ghost falls back to boxes"
        );
    }

    #[test]
    fn closed_meshes_face_outward_so_back_faces_can_be_culled() {
        for (name, mesh) in [("cube", cube()), ("sphere", sphere(10, 16)), ("cylinder", cylinder(16))] {
            for t in mesh.indices.chunks(3) {
                let p: Vec<Vec3> = t
                    .iter()
                    .map(|i| Vec3::from(mesh.vertices[*i as usize].position))
                    .collect();
                let normal = (p[1] - p[0]).cross(p[2] - p[0]);
                if normal.length() < 1e-6 {
                    continue; // the sphere's poles
                }
                let centroid = (p[0] + p[1] + p[2]) / 3.0;
                assert!(normal.dot(centroid) > 0.0, "{name}: a triangle faces inward: {p:?}");
            }
        }
    }

    #[test]
    fn interpolation_lies_between_the_ticks() {
        let a = [(Vec3::ZERO, Quat::IDENTITY)];
        let b = [(Vec3::new(2.0, 0.0, 0.0), Quat::from_rotation_y(1.0))];
        let mid = interpolate(&a, &b, 0.5);
        assert_eq!(mid[0].0, Vec3::new(1.0, 0.0, 0.0));
        assert!((mid[0].1.angle_between(Quat::from_rotation_y(0.5))).abs() < 1e-5);
    }
}
