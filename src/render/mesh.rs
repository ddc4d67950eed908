//! The drawn geometry's types, shared by what builds a scene (`scene`, `scenery`, `model`) and
//! what draws it (`gpu`): a [`Mesh`] of [`Vertex`]es, an [`Instance`] of one with its
//! [`Material`], and the unit meshes every scene starts with (cube, sphere, cylinder). A leaf,
//! so the builders need not import each other.
//! May import: glam.

use glam::{Mat4, Vec3};

/// A mesh vertex.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vertex {
    /// Position.
    pub position: [f32; 3],
    /// Normal.
    pub normal: [f32; 3],
}

/// Triangles.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Mesh {
    /// Vertices.
    pub vertices: Vec<Vertex>,
    /// Triangle indices.
    pub indices: Vec<u32>,
}

impl Mesh {
    /// A sphere holding every vertex: the centre of their box and the farthest vertex from it
    /// (culling tests instances against the camera with it). An empty mesh: a point at 0.
    pub fn bounding_sphere(&self) -> (Vec3, f32) {
        let Some(first) = self.vertices.first() else {
            return (Vec3::ZERO, 0.0);
        };
        let (lo, hi) = self.vertices.iter().fold(
            (Vec3::from(first.position), Vec3::from(first.position)),
            |(lo, hi), v| (lo.min(v.position.into()), hi.max(v.position.into())),
        );
        let centre = (lo + hi) * 0.5;
        let radius = self
            .vertices
            .iter()
            .map(|v| Vec3::from(v.position).distance(centre))
            .fold(0.0, f32::max);
        (centre, radius)
    }
}

/// How a surface is shaded: the renderer's shader adds the detail (grain, stripes, gloss)
/// procedurally in world space, so no textures are loaded and flat fills never show.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
#[repr(u8)]
pub enum Material {
    /// Matte, no detail (gates, posts, paint lines, kerbs).
    #[default]
    Plain = 0,
    /// Car paint: a glossy highlight.
    Paint = 1,
    /// Asphalt: fine grain and patches.
    Asphalt = 2,
    /// Grass: mowing stripes and patches.
    Grass = 3,
    /// Sand and gravel: coarse grain.
    Gravel = 4,
    /// Concrete and metal: soft patches.
    Concrete = 5,
    /// Lights: their own colour, unlit by the sun.
    Emissive = 6,
    /// Tyres: dark with a faint sheen.
    Rubber = 7,
    /// The ground around the track: grass that casts no shadow (it is under everything).
    Ground = 8,
    /// Glass: dark, mirroring the sky.
    Glass = 9,
}

impl Material {
    /// The material of a surface named in the track file.
    pub fn of_surface(name: Option<&str>) -> Material {
        match name {
            Some("asphalt") => Material::Asphalt,
            Some("grass") => Material::Grass,
            Some("sand") | Some("gravel") => Material::Gravel,
            Some("concrete") | Some("metal") => Material::Concrete,
            Some("rubber") | Some("tyre") => Material::Rubber,
            _ => Material::Plain,
        }
    }

    /// Whether things of this material cast a shadow (the ground is under everything).
    pub fn casts_shadow(self) -> bool {
        self != Material::Ground
    }
}

/// One drawn thing.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Instance {
    /// Index into the scene's meshes ([`Scene::meshes`](crate::render::scene::Scene::meshes)).
    pub mesh: u32,
    /// Model matrix.
    pub model: Mat4,
    /// Linear RGB.
    pub color: [f32; 3],
    /// How it is shaded.
    pub material: Material,
}

impl Instance {
    /// Its mesh's bounding sphere `bound` ([`Mesh::bounding_sphere`]) where the instance puts
    /// it: the centre moved, the radius grown by the largest of its scales.
    pub fn world_sphere(&self, bound: (Vec3, f32)) -> (Vec3, f32) {
        let m = self.model;
        let scale = m
            .x_axis
            .truncate()
            .length()
            .max(m.y_axis.truncate().length())
            .max(m.z_axis.truncate().length());
        (m.transform_point3(bound.0), bound.1 * scale)
    }
}

/// Mesh index of the unit cube (extents 1).
pub const CUBE: u32 = 0;
/// Mesh index of the unit sphere (radius 1).
pub const SPHERE: u32 = 1;
/// Mesh index of the unit cylinder (axis x, length 1, radius 1).
pub const CYLINDER: u32 = 2;

/// The unit cube (extents 1), each face flat-shaded.
pub(crate) fn cube() -> Mesh {
    let mut m = Mesh::default();
    let faces: [(Vec3, Vec3, Vec3); 6] = [
        (Vec3::X, Vec3::Y, Vec3::Z),
        (Vec3::NEG_X, Vec3::Y, Vec3::NEG_Z),
        (Vec3::Y, Vec3::Z, Vec3::X),
        (Vec3::NEG_Y, Vec3::NEG_Z, Vec3::X),
        (Vec3::Z, Vec3::Y, Vec3::NEG_X),
        (Vec3::NEG_Z, Vec3::Y, Vec3::X),
    ];
    for (n, u, v) in faces {
        let base = m.vertices.len() as u32;
        for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            let p = (n + u * a + v * b) * 0.5;
            m.vertices.push(Vertex {
                position: p.into(),
                normal: n.into(),
            });
        }
        // Counter-clockwise seen from outside.
        let (i0, i1, i2, i3) = (base, base + 1, base + 2, base + 3);
        if u.cross(v).dot(n) > 0.0 {
            m.indices.extend([i0, i1, i2, i0, i2, i3]);
        } else {
            m.indices.extend([i0, i2, i1, i0, i3, i2]);
        }
    }
    m
}

/// The unit sphere (radius 1), smooth.
pub(crate) fn sphere(rings: u32, segments: u32) -> Mesh {
    let mut m = Mesh::default();
    for r in 0..=rings {
        let theta = std::f32::consts::PI * r as f32 / rings as f32;
        for s in 0..=segments {
            let phi = std::f32::consts::TAU * s as f32 / segments as f32;
            let n = Vec3::new(theta.sin() * phi.cos(), theta.cos(), theta.sin() * phi.sin());
            m.vertices.push(Vertex {
                position: n.into(),
                normal: n.into(),
            });
        }
    }
    let row = segments + 1;
    for r in 0..rings {
        for s in 0..segments {
            let a = r * row + s;
            let b = a + row;
            m.indices.extend([a, a + 1, b, a + 1, b + 1, b]);
        }
    }
    m
}

/// A closed cylinder along x, length 1 (x in -0.5..0.5), radius 1.
pub(crate) fn cylinder(segments: u32) -> Mesh {
    let mut m = Mesh::default();
    let ring = |k: u32| {
        let a = std::f32::consts::TAU * k as f32 / segments as f32;
        (a.cos(), a.sin())
    };
    for k in 0..segments {
        let ((y0, z0), (y1, z1)) = (ring(k), ring(k + 1));
        let base = m.vertices.len() as u32;
        for (x, y, z) in [(-0.5, y0, z0), (0.5, y0, z0), (0.5, y1, z1), (-0.5, y1, z1)] {
            m.vertices.push(Vertex {
                position: [x, y, z],
                normal: [0.0, y, z],
            });
        }
        // Counter-clockwise seen from outside (renderers cull back faces).
        m.indices.extend([base, base + 2, base + 1, base, base + 3, base + 2]);
        for (x, nx) in [(-0.5f32, -1.0f32), (0.5, 1.0)] {
            let c = m.vertices.len() as u32;
            for (y, z) in [(0.0, 0.0), (y0, z0), (y1, z1)] {
                m.vertices.push(Vertex {
                    position: [x, y, z],
                    normal: [nx, 0.0, 0.0],
                });
            }
            if nx > 0.0 {
                m.indices.extend([c, c + 1, c + 2]);
            } else {
                m.indices.extend([c, c + 2, c + 1]);
            }
        }
    }
    m
}
