//! Trackside scenery as drawn things: each `sim::scenery` kind built from a few low-poly
//! meshes (a tree's trunk and crown, a pine's three cones, a cone with its stripe and base, a
//! stack of tyres, a guard rail on posts, a board on legs). The meshes are added once per race
//! and only for the kinds a track uses; every item is a handful of static instances.
//! May import: glam, sim::scenery, render::mesh.

use glam::{Mat4, Quat, Vec3};

use crate::render::mesh::{cylinder, sphere, Instance, Material, Mesh, Vertex, CUBE};
use crate::sim::scenery::{SceneryItem, SceneryKind};

/// The meshes scenery is drawn with, by index into the race's mesh list.
#[derive(Clone, Copy, Debug)]
struct Meshes {
    crown: u32,
    cone: u32,
    tyre: u32,
    post: u32,
}

const BARK: [f32; 3] = [0.28, 0.18, 0.1];
const LEAVES: [[f32; 3]; 3] = [[0.12, 0.32, 0.08], [0.16, 0.36, 0.1], [0.1, 0.27, 0.09]];
const NEEDLES: [f32; 3] = [0.05, 0.2, 0.09];
const CONE_ORANGE: [f32; 3] = [1.0, 0.32, 0.02];
const WHITE: [f32; 3] = [0.92, 0.92, 0.9];
const TYRE_BLACK: [f32; 3] = [0.03, 0.03, 0.03];
const TYRE_PAINT: [[f32; 3]; 2] = [[0.85, 0.85, 0.85], [0.8, 0.08, 0.06]];
const STEEL: [f32; 3] = [0.72, 0.73, 0.76];
const POST_GREY: [f32; 3] = [0.42, 0.42, 0.45];
/// Boards' colours, by where they stand (a sponsor's red, blue, yellow, green, white).
const BOARDS: [[f32; 3]; 5] = [
    [0.8, 0.06, 0.06],
    [0.06, 0.22, 0.8],
    [0.95, 0.75, 0.05],
    [0.05, 0.5, 0.18],
    [0.9, 0.9, 0.9],
];

/// A cone of radius 1 at y = 0 rising to its point at y = 1, with its base, `segments` round.
pub fn cone(segments: u32) -> Mesh {
    let mut m = Mesh::default();
    let ring = |k: u32| {
        let a = std::f32::consts::TAU * k as f32 / segments as f32;
        (a.cos(), a.sin())
    };
    // The side's normal leans up by the slope (radius 1 over height 1: 45 degrees).
    let lean = std::f32::consts::FRAC_1_SQRT_2;
    for k in 0..segments {
        let ((x0, z0), (x1, z1)) = (ring(k), ring(k + 1));
        let base = m.vertices.len() as u32;
        let mid = {
            let a = std::f32::consts::TAU * (k as f32 + 0.5) / segments as f32;
            (a.cos(), a.sin())
        };
        for (position, (nx, nz)) in [
            ([x0, 0.0, z0], (x0, z0)),
            ([x1, 0.0, z1], (x1, z1)),
            ([0.0, 1.0, 0.0], mid),
        ] {
            m.vertices.push(Vertex {
                position,
                normal: [nx * lean, lean, nz * lean],
            });
        }
        // Counter-clockwise seen from outside.
        m.indices.extend([base, base + 2, base + 1]);
        let c = m.vertices.len() as u32;
        for position in [[0.0, 0.0, 0.0], [x0, 0.0, z0], [x1, 0.0, z1]] {
            m.vertices.push(Vertex {
                position,
                normal: [0.0, -1.0, 0.0],
            });
        }
        m.indices.extend([c, c + 1, c + 2]);
    }
    m
}

/// Appends the meshes `items` need to `meshes`, and their instances to `out`.
pub fn add(items: &[SceneryItem], meshes: &mut Vec<Mesh>, out: &mut Vec<Instance>) {
    if items.is_empty() {
        return;
    }
    let mut push = |mesh: Mesh| {
        meshes.push(mesh);
        meshes.len() as u32 - 1
    };
    // A vertical cylinder is the unit cylinder (along x) turned up.
    let mut upright = cylinder(10);
    for v in &mut upright.vertices {
        v.position = [v.position[1], v.position[0], v.position[2]];
        v.normal = [v.normal[1], v.normal[0], v.normal[2]];
    }
    // Swapping two axes mirrors the mesh: turn every triangle back outwards.
    for t in upright.indices.chunks_exact_mut(3) {
        t.swap(1, 2);
    }
    let ids = Meshes {
        crown: push(sphere(5, 8)),
        cone: push(cone(10)),
        tyre: push(upright),
        post: CUBE,
    };
    for item in items {
        draw(item, ids, out);
    }
}

/// A small whole number from where an item stands, to vary colours without a counter.
fn pick(item: &SceneryItem, n: usize) -> usize {
    let [x, _, z] = item.position;
    ((x * 0.37 + z * 0.61).abs() as usize) % n
}

fn draw(item: &SceneryItem, m: Meshes, out: &mut Vec<Instance>) {
    let at = Vec3::from(item.position);
    let turn = Quat::from_rotation_y(item.yaw.to_radians());
    let s = item.scale;
    let mut put = |mesh: u32, offset: Vec3, size: Vec3, color: [f32; 3], material: Material| {
        out.push(Instance {
            mesh,
            model: Mat4::from_scale_rotation_translation(size, turn, at + turn * (offset * s)),
            color,
            material,
        });
    };
    match item.kind {
        SceneryKind::Tree => {
            let leaves = LEAVES[pick(item, LEAVES.len())];
            put(
                m.tyre,
                Vec3::new(0.0, 1.3, 0.0),
                Vec3::new(0.2, 2.6, 0.2) * s,
                BARK,
                Material::Plain,
            );
            put(
                m.crown,
                Vec3::new(0.0, 3.9, 0.0),
                Vec3::new(2.0, 1.8, 2.0) * s,
                leaves,
                Material::Plain,
            );
            put(
                m.crown,
                Vec3::new(0.8, 5.0, 0.3),
                Vec3::new(1.4, 1.3, 1.4) * s,
                leaves,
                Material::Plain,
            );
            put(
                m.crown,
                Vec3::new(-0.6, 5.2, -0.5),
                Vec3::new(1.2, 1.1, 1.2) * s,
                leaves,
                Material::Plain,
            );
        }
        SceneryKind::Pine => {
            put(
                m.tyre,
                Vec3::new(0.0, 1.0, 0.0),
                Vec3::new(0.16, 2.0, 0.16) * s,
                BARK,
                Material::Plain,
            );
            for (y, r, h) in [(1.4, 2.0, 3.4), (3.4, 1.55, 3.0), (5.3, 1.05, 2.8)] {
                put(
                    m.cone,
                    Vec3::new(0.0, y, 0.0),
                    Vec3::new(r, h, r) * s,
                    NEEDLES,
                    Material::Plain,
                );
            }
        }
        SceneryKind::Cone => {
            put(
                m.post,
                Vec3::new(0.0, 0.015, 0.0),
                Vec3::new(0.36, 0.03, 0.36) * s,
                TYRE_BLACK,
                Material::Rubber,
            );
            put(
                m.cone,
                Vec3::new(0.0, 0.03, 0.0),
                Vec3::new(0.16, 0.68, 0.16) * s,
                CONE_ORANGE,
                Material::Plain,
            );
            put(
                m.tyre,
                Vec3::new(0.0, 0.4, 0.0),
                Vec3::new(0.075, 0.09, 0.075) * s,
                WHITE,
                Material::Plain,
            );
        }
        SceneryKind::Tyres => {
            let paint = TYRE_PAINT[pick(item, TYRE_PAINT.len())];
            for (k, y) in [0.13f32, 0.38, 0.63].into_iter().enumerate() {
                let color = if k == 2 { paint } else { TYRE_BLACK };
                put(
                    m.tyre,
                    Vec3::new(0.0, y, 0.0),
                    Vec3::new(0.33, 0.24, 0.33) * s,
                    color,
                    Material::Rubber,
                );
            }
        }
        SceneryKind::Barrier => {
            let length = item.length;
            let posts = (length / 2.0).round().max(1.0) as u32;
            for i in 0..posts {
                let z = -length * 0.5 + length * i as f32 / posts as f32;
                put(
                    m.post,
                    Vec3::new(0.0, 0.38, z / s),
                    Vec3::new(0.12, 0.76, 0.12) * s,
                    POST_GREY,
                    Material::Concrete,
                );
            }
            let rail = Vec3::new(0.1 * s, 0.32 * s, length);
            put(m.post, Vec3::new(0.0, 0.56, 0.0), rail, STEEL, Material::Concrete);
        }
        SceneryKind::Banner => {
            let length = item.length;
            for side in [-0.5f32, 0.5] {
                let z = side * (length - 0.3);
                put(
                    m.post,
                    Vec3::new(0.0, 0.5, z / s),
                    Vec3::new(0.08, 1.0, 0.08) * s,
                    POST_GREY,
                    Material::Concrete,
                );
            }
            let board = BOARDS[pick(item, BOARDS.len())];
            put(
                m.post,
                Vec3::new(0.0, 1.1, 0.0),
                Vec3::new(0.06 * s, 0.8 * s, length),
                board,
                Material::Plain,
            );
            // A white stripe across both faces (a touch thicker than the board).
            let stripe = Vec3::new(0.07 * s, 0.16 * s, length * 0.7);
            put(m.post, Vec3::new(0.0, 1.12, 0.0), stripe, WHITE, Material::Plain);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn item(kind: SceneryKind) -> SceneryItem {
        SceneryItem {
            kind,
            position: [10.0, 0.0, -5.0],
            yaw: 90.0,
            scale: 1.0,
            length: 6.0,
        }
    }

    /// The highest point and the extent along x (the heading, yaw 90) of what `out` draws.
    fn extent(meshes: &[Mesh], out: &[Instance]) -> (f32, f32, f32) {
        let (mut top, mut lo, mut hi) = (f32::MIN, f32::MAX, f32::MIN);
        for i in out {
            for v in &meshes[i.mesh as usize].vertices {
                let p = i.model.transform_point3(Vec3::from(v.position));
                top = top.max(p.y);
                lo = lo.min(p.x);
                hi = hi.max(p.x);
            }
        }
        (top, lo, hi)
    }

    #[test]
    fn each_kind_stands_on_its_point_at_its_size() {
        let kinds = [
            (SceneryKind::Tree, 5.5..8.0),
            (SceneryKind::Pine, 7.0..10.0),
            (SceneryKind::Cone, 0.6..0.8),
            (SceneryKind::Tyres, 0.7..0.8),
            (SceneryKind::Barrier, 0.7..0.8),
            (SceneryKind::Banner, 1.4..1.6),
        ];
        for (kind, height) in kinds {
            let mut meshes = vec![unit_cube()];
            let mut out = Vec::new();
            add(&[item(kind)], &mut meshes, &mut out);
            assert!(!out.is_empty(), "{kind:?} draws nothing");
            assert!(out.iter().all(|i| i.model.is_finite()), "{kind:?}");
            let (top, lo, hi) = extent(&meshes, &out);
            assert!(height.contains(&top), "{kind:?} is {top} m tall");
            if matches!(kind, SceneryKind::Barrier | SceneryKind::Banner) {
                // Runs along its heading (yaw 90: +x), about its length.
                assert!((hi - lo - 6.0).abs() < 0.3, "{kind:?} spans {lo}..{hi}");
            }
        }
    }

    #[test]
    fn no_scenery_adds_no_mesh() {
        let mut meshes = vec![unit_cube()];
        let mut out = Vec::new();
        add(&[], &mut meshes, &mut out);
        assert_eq!((meshes.len(), out.len()), (1, 0));
    }

    #[test]
    fn every_scenery_mesh_faces_outwards() {
        // Renderers cull back faces: a triangle wound against its normal would vanish.
        let mut meshes = vec![unit_cube()];
        add(&[item(SceneryKind::Tree)], &mut meshes, &mut Vec::new());
        for (k, m) in meshes.iter().enumerate().skip(1) {
            for t in m.indices.chunks_exact(3) {
                let [a, b, c] = [0, 1, 2].map(|i| Vec3::from(m.vertices[t[i] as usize].position));
                let n: Vec3 = t.iter().map(|i| Vec3::from(m.vertices[*i as usize].normal)).sum();
                let face = (b - a).cross(c - a);
                // A sphere's pole triangles have no area (sin(pi) is not quite 0 in f32).
                if face.length() > 1e-6 {
                    assert!(face.dot(n) > 0.0, "mesh {k}: a triangle faces in");
                }
            }
        }
    }

    fn unit_cube() -> Mesh {
        let mut m = Mesh::default();
        for x in [-0.5f32, 0.5] {
            for y in [-0.5f32, 0.5] {
                for z in [-0.5f32, 0.5] {
                    m.vertices.push(Vertex {
                        position: [x, y, z],
                        normal: [0.0, 1.0, 0.0],
                    });
                }
            }
        }
        m
    }
}
