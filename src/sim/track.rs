//! Tracks (seed section 3): terrain objects (boxes, spheres, static triangle meshes with
//! per-part surfaces, dynamic props with mass, visual-only objects), per-track gravity,
//! checkpoint gates, the finish, the start grid and the bots' racing line. Pure data,
//! validation, and the conversion of terrain into rapier colliders.
//! May import: serde, glam, rapier3d, sim::{validate, surface, physics, scenery}.

use glam::{EulerRot, Quat, Vec3};
use rapier3d::prelude::{ColliderBuilder, RigidBodyBuilder};
use serde::{Deserialize, Serialize};

use crate::sim::physics::{collider_tag, Physics, ACTIVE_HOOKS};
use crate::sim::scenery::{self, Barrier, SceneryItem, BARRIER_FOOT};
use crate::sim::surface::SurfaceTable;
use crate::sim::validate::{finite_vec, in_range, len_between, name, SpecError};

/// Most terrain objects a track may have.
pub const MAX_OBJECTS: usize = 4096;
/// Most checkpoints a track may have (they are tracked in a 64-bit mask).
pub const MAX_CHECKPOINTS: usize = 64;
/// Most vertices of one mesh.
pub const MAX_MESH_VERTICES: usize = 65_536;
/// Most start-grid slots.
pub const MAX_GRID: usize = 64;
/// Most racing-line points.
pub const MAX_RACING_LINE: usize = 4096;
/// Largest coordinate magnitude anywhere on a track (m); in `validate`, which the scenery
/// checks with too (so `scenery` need not import `track`, which imports it).
pub use crate::sim::validate::WORLD_LIMIT;

/// In which order checkpoints count (seed section 6).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum CheckpointOrder {
    /// A checkpoint counts only after all lower-numbered ones.
    Sequential,
    /// Any order.
    Random,
}

/// A whole track.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackSpec {
    /// Short name, also the file stem.
    pub name: String,
    /// Name shown to players.
    #[serde(default)]
    pub display_name: String,
    /// Gravity (m/s^2), normally (0, -9.81, 0).
    #[serde(default = "default_gravity")]
    pub gravity: [f32; 3],
    /// Checkpoint order.
    pub checkpoint_order: CheckpointOrder,
    /// Laps when the host sets none.
    #[serde(default = "default_laps")]
    pub default_laps: u8,
    /// Terrain.
    pub objects: Vec<TerrainObject>,
    /// Checkpoint gates, numbered by their order here.
    pub checkpoints: Vec<Gate>,
    /// The finish gate.
    pub finish: Gate,
    /// Start grid, pole first.
    pub grid: Vec<GridSlot>,
    /// Points the bots follow in a loop (sequential tracks). Empty: the gate centres.
    #[serde(default)]
    pub racing_line: Vec<[f32; 3]>,
    /// A stage from a start to a finish elsewhere, raced once (one lap), not a loop.
    #[serde(default)]
    pub point_to_point: bool,
    /// Trackside scenery as drawn: never serialized, so in no hash or fingerprint
    /// (`sim::scenery`).
    #[serde(default, skip_serializing)]
    pub scenery: Vec<SceneryItem>,
    /// The colliders of the solid scenery (guard rails, tyre stacks): part of the race.
    #[serde(default)]
    pub barriers: Vec<Barrier>,
}

fn default_gravity() -> [f32; 3] {
    [0.0, -9.81, 0.0]
}
fn default_laps() -> u8 {
    3
}

/// One terrain object.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TerrainObject {
    /// Its shape.
    pub shape: Shape,
    /// Position (m).
    #[serde(default)]
    pub position: [f32; 3],
    /// Yaw, pitch, roll in degrees.
    #[serde(default)]
    pub rotation: [f32; 3],
    /// Surface; an object without one is only drawn (meshes name theirs per part).
    #[serde(default)]
    pub surface: Option<String>,
    /// Mass (kg): a box or sphere with a mass is dynamic.
    #[serde(default)]
    pub mass: Option<f32>,
    /// Dropped entirely when set (seed `skip=yes`).
    #[serde(default)]
    pub skip: bool,
    /// Colour for drawing (linear RGB 0..1).
    #[serde(default = "default_colour")]
    pub colour: [f32; 3],
}

fn default_colour() -> [f32; 3] {
    [0.6, 0.6, 0.6]
}

/// Terrain shapes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Shape {
    /// A box with full extents `size`.
    Box {
        /// Full extents (m).
        size: [f32; 3],
    },
    /// A sphere.
    Sphere {
        /// Radius (m).
        radius: f32,
    },
    /// A static triangle mesh made of parts, each with its own surface.
    Mesh {
        /// Uniform scale applied to the vertices.
        #[serde(default = "default_scale")]
        scale: f32,
        /// Vertex positions.
        vertices: Vec<[f32; 3]>,
        /// Parts: each a surface and its triangles (vertex indices).
        parts: Vec<MeshPart>,
    },
}

fn default_scale() -> f32 {
    1.0
}

/// One part of a mesh.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeshPart {
    /// Surface name; `None` makes the part visual-only.
    #[serde(default)]
    pub surface: Option<String>,
    /// Triangles as vertex indices.
    pub triangles: Vec<[u32; 3]>,
    /// Colour for drawing (linear RGB 0..1); none: the surface's colour.
    #[serde(default)]
    pub colour: Option<[f32; 3]>,
}

/// A checkpoint or finish gate: an oriented box cars pass through without physical response.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gate {
    /// Centre (m).
    pub position: [f32; 3],
    /// Yaw, pitch, roll in degrees.
    #[serde(default)]
    pub rotation: [f32; 3],
    /// Full extents (m).
    pub size: [f32; 3],
}

/// One start-grid slot.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridSlot {
    /// Where the car's origin starts (m); the car is dropped from just above.
    pub position: [f32; 3],
    /// Heading in degrees (0 faces +z).
    pub yaw_deg: f32,
}

/// Yaw, pitch, roll in degrees to a quaternion (libm-backed glam, deterministic).
pub fn rotation_from_degrees(r: [f32; 3]) -> Quat {
    let k = core::f32::consts::PI / 180.0;
    Quat::from_euler(EulerRot::YXZ, r[0] * k, r[1] * k, r[2] * k)
}

impl Gate {
    /// Whether a world point lies inside the gate's box.
    pub fn contains(&self, point: Vec3) -> bool {
        let rot = rotation_from_degrees(self.rotation);
        let local = rot.inverse() * (point - Vec3::from(self.position));
        let half = Vec3::from(self.size) * 0.5;
        local.x.abs() <= half.x && local.y.abs() <= half.y && local.z.abs() <= half.z
    }

    fn validate(&self) -> Result<(), SpecError> {
        finite_vec("position", self.position, WORLD_LIMIT)?;
        finite_vec("rotation", self.rotation, 360.0)?;
        finite_vec("size", self.size, 1000.0)?;
        for (i, s) in self.size.iter().enumerate() {
            if *s < 0.5 {
                return Err(SpecError::new(
                    format!("size[{i}]"),
                    format!("must be at least 0.5 m, got {s}"),
                ));
            }
        }
        Ok(())
    }
}

impl TrackSpec {
    /// The points bots follow: the racing line, or the gate centres then the finish.
    pub fn bot_line(&self) -> Vec<Vec3> {
        if self.racing_line.is_empty() {
            self.checkpoints
                .iter()
                .chain(std::iter::once(&self.finish))
                .map(|g| Vec3::from(g.position))
                .collect()
        } else {
            self.racing_line.iter().map(|p| Vec3::from(*p)).collect()
        }
    }

    /// Checks every field against the surface table; errors name the field and the problem.
    pub fn validate(&self, surfaces: &SurfaceTable) -> Result<(), SpecError> {
        name("name", &self.name)?;
        if self.display_name.chars().count() > 48 {
            return Err(SpecError::new("display_name", "must be at most 48 characters"));
        }
        finite_vec("gravity", self.gravity, 100.0)?;
        if self.default_laps == 0 || self.default_laps > 100 {
            return Err(SpecError::new("default_laps", "must be between 1 and 100"));
        }
        if self.point_to_point && self.default_laps != 1 {
            return Err(SpecError::new(
                "default_laps",
                "a point-to-point track is raced once: 1",
            ));
        }
        len_between("objects", self.objects.len(), 1, MAX_OBJECTS)?;
        scenery::validate(&self.scenery)?;
        scenery::validate_barriers(&self.barriers)?;
        let known = |field: String, s: &str| -> Result<(), SpecError> {
            if surfaces.id(s).is_none() {
                Err(SpecError::new(field, format!("unknown surface {s:?}")))
            } else {
                Ok(())
            }
        };
        for (i, b) in self.barriers.iter().enumerate() {
            known(format!("barriers[{i}].surface"), &b.surface)?;
        }
        for (i, o) in self.objects.iter().enumerate() {
            let f = format!("objects[{i}]");
            finite_vec(&format!("{f}.position"), o.position, WORLD_LIMIT)?;
            finite_vec(&format!("{f}.rotation"), o.rotation, 360.0)?;
            for (k, c) in o.colour.iter().enumerate() {
                in_range(&format!("{f}.colour[{k}]"), *c, 0.0, 1.0)?;
            }
            if let Some(s) = &o.surface {
                known(format!("{f}.surface"), s)?;
            }
            if let Some(m) = o.mass {
                in_range(&format!("{f}.mass"), m, 0.01, 100_000.0)?;
                if o.surface.is_none() {
                    return Err(SpecError::new(format!("{f}.mass"), "a dynamic object needs a surface"));
                }
            }
            match &o.shape {
                Shape::Box { size } => {
                    finite_vec(&format!("{f}.shape.size"), *size, 2.0 * WORLD_LIMIT)?;
                    for (k, s) in size.iter().enumerate() {
                        if *s < 0.01 {
                            return Err(SpecError::new(
                                format!("{f}.shape.size[{k}]"),
                                format!("must be at least 0.01 m, got {s}"),
                            ));
                        }
                    }
                }
                Shape::Sphere { radius } => in_range(&format!("{f}.shape.radius"), *radius, 0.01, WORLD_LIMIT)?,
                Shape::Mesh { scale, vertices, parts } => {
                    if o.mass.is_some() {
                        return Err(SpecError::new(format!("{f}.mass"), "a triangle mesh is always static"));
                    }
                    if o.surface.is_some() {
                        return Err(SpecError::new(
                            format!("{f}.surface"),
                            "a mesh names its surfaces per part (parts[n].surface)",
                        ));
                    }
                    in_range(&format!("{f}.shape.scale"), *scale, 0.001, 1000.0)?;
                    len_between(&format!("{f}.shape.vertices"), vertices.len(), 3, MAX_MESH_VERTICES)?;
                    for (k, v) in vertices.iter().enumerate() {
                        finite_vec(&format!("{f}.shape.vertices[{k}]"), *v, WORLD_LIMIT)?;
                    }
                    len_between(&format!("{f}.shape.parts"), parts.len(), 1, 256)?;
                    for (p, part) in parts.iter().enumerate() {
                        let pf = format!("{f}.shape.parts[{p}]");
                        if let Some(s) = &part.surface {
                            known(format!("{pf}.surface"), s)?;
                        }
                        for (k, c) in part.colour.iter().flatten().enumerate() {
                            in_range(&format!("{pf}.colour[{k}]"), *c, 0.0, 1.0)?;
                        }
                        len_between(
                            &format!("{pf}.triangles"),
                            part.triangles.len(),
                            1,
                            MAX_MESH_VERTICES * 2,
                        )?;
                        for (t, tri) in part.triangles.iter().enumerate() {
                            for idx in tri {
                                if *idx as usize >= vertices.len() {
                                    return Err(SpecError::new(
                                        format!("{pf}.triangles[{t}]"),
                                        format!(
                                            "vertex index {idx} is out of range (the mesh has {} vertices)",
                                            vertices.len()
                                        ),
                                    ));
                                }
                            }
                            if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
                                return Err(SpecError::new(format!("{pf}.triangles[{t}]"), "repeats a vertex"));
                            }
                        }
                    }
                }
            }
        }
        len_between("checkpoints", self.checkpoints.len(), 1, MAX_CHECKPOINTS)?;
        for (i, g) in self.checkpoints.iter().enumerate() {
            g.validate().map_err(|e| e.within(&format!("checkpoints[{i}]")))?;
        }
        self.finish.validate().map_err(|e| e.within("finish"))?;
        len_between("grid", self.grid.len(), 1, MAX_GRID)?;
        for (i, g) in self.grid.iter().enumerate() {
            finite_vec(&format!("grid[{i}].position"), g.position, WORLD_LIMIT)?;
            in_range(&format!("grid[{i}].yaw_deg"), g.yaw_deg, -360.0, 360.0)?;
        }
        len_between("racing_line", self.racing_line.len(), 0, MAX_RACING_LINE)?;
        if self.racing_line.len() == 1 || self.racing_line.len() == 2 {
            return Err(SpecError::new("racing_line", "needs at least 3 points, or none"));
        }
        for (i, p) in self.racing_line.iter().enumerate() {
            finite_vec(&format!("racing_line[{i}]"), *p, WORLD_LIMIT)?;
        }
        Ok(())
    }

    /// Adds the simulated terrain to the physics world. Objects without a surface and skipped
    /// objects add nothing. Returns an error only for a mesh rapier refuses.
    pub fn build_terrain(&self, physics: &mut Physics, surfaces: &SurfaceTable) -> Result<(), SpecError> {
        for (i, o) in self.objects.iter().enumerate() {
            if o.skip {
                continue;
            }
            let pose = rapier3d::math::Pose::from_parts(Vec3::from(o.position), rotation_from_degrees(o.rotation));
            match &o.shape {
                Shape::Mesh { scale, vertices, parts } => {
                    for (p, part) in parts.iter().enumerate() {
                        let Some(surface) = part.surface.as_deref().and_then(|s| surfaces.id(s)) else {
                            continue;
                        };
                        let verts: Vec<Vec3> = vertices.iter().map(|v| Vec3::from(*v) * *scale).collect();
                        let builder = ColliderBuilder::trimesh(verts, part.triangles.clone()).map_err(|e| {
                            SpecError::new(
                                format!("objects[{i}].shape.parts[{p}]"),
                                format!("rapier rejects the mesh: {e}"),
                            )
                        })?;
                        physics.world.insert_collider(
                            builder
                                .position(pose)
                                .user_data(collider_tag::terrain(surface))
                                .active_hooks(ACTIVE_HOOKS),
                            None,
                        );
                    }
                }
                shape => {
                    let Some(surface) = o.surface.as_deref().and_then(|s| surfaces.id(s)) else {
                        continue;
                    };
                    let builder = match shape {
                        Shape::Box { size } => ColliderBuilder::cuboid(size[0] * 0.5, size[1] * 0.5, size[2] * 0.5),
                        Shape::Sphere { radius } => ColliderBuilder::ball(*radius),
                        Shape::Mesh { .. } => unreachable!("meshes are handled above"),
                    }
                    .user_data(collider_tag::terrain(surface))
                    .active_hooks(ACTIVE_HOOKS);
                    match o.mass {
                        Some(mass) => {
                            let body = physics.world.insert_body(RigidBodyBuilder::dynamic().pose(pose));
                            physics.world.insert_collider(builder.mass(mass), Some(body));
                        }
                        None => {
                            physics.world.insert_collider(builder.position(pose), None);
                        }
                    }
                }
            }
        }
        for b in &self.barriers {
            let Some(surface) = surfaces.id(&b.surface) else {
                continue;
            };
            let [across, up, along] = b.size;
            let height = up + BARRIER_FOOT;
            let centre = Vec3::from(b.position) + Vec3::Y * (up - BARRIER_FOOT) * 0.5;
            let pose = rapier3d::math::Pose::from_parts(centre, rotation_from_degrees([b.yaw, 0.0, 0.0]));
            let builder = ColliderBuilder::cuboid(across * 0.5, height * 0.5, along * 0.5)
                .position(pose)
                .user_data(collider_tag::terrain(surface))
                .active_hooks(ACTIVE_HOOKS);
            physics.world.insert_collider(builder, None);
        }
        Ok(())
    }
}
