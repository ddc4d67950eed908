//! The road's geometry as track objects: one seamless road surface, striped kerbs in the
//! bends, white edge lines and the finish line (drawn only), run-off strips, embankments
//! down to the ground, and walls. Each is a triangle mesh with world coordinates, wound
//! counter-clockwise seen from the side that faces out (the renderer culls back faces).
//! May import: glam, sim::track, assets::road::{spec, centre}.

use glam::Vec3;

use super::centre::Sample;
use super::spec::RoadSpec;
use crate::sim::track::{MeshPart, Shape, TerrainObject};

/// Height of the road's surface above a control point's height (m): clear of a ground plane
/// at 0 so the two never fight for the same pixels.
pub const LIFT: f32 = 0.02;
/// Edge lines and the finish line sit this much above the road (m), drawn only.
const PAINT_LIFT: f32 = 0.012;
/// Width of an edge line and its distance in from the road's edge (m).
const LINE_WIDTH: f32 = 0.25;
const LINE_INSET: f32 = 0.3;
/// How far a kerb's outer edge rises above the road plane (m): a gentle ramp, not a step.
const KERB_RISE: f32 = 0.04;
/// Thickness of a wall (m), and how far it reaches into the ground.
const WALL_THICKNESS: f32 = 0.6;
const WALL_FOOT: f32 = 0.3;
/// An embankment falls one metre per this many metres outward.
pub(super) const EMBANKMENT_SLOPE: f32 = 2.5;

const KERB_RED: [f32; 3] = [0.75, 0.08, 0.06];
const KERB_WHITE: [f32; 3] = [0.92, 0.92, 0.9];
const PAINT: [f32; 3] = [0.95, 0.95, 0.95];
const WALL: [f32; 3] = [0.72, 0.72, 0.74];

/// Triangles collected for one object.
#[derive(Default)]
struct Builder {
    vertices: Vec<[f32; 3]>,
    triangles: Vec<[u32; 3]>,
}

impl Builder {
    /// A quad `a0 b0 b1 a1` (a rail to b rail, sample k to k + 1) facing `facing`.
    fn quad(&mut self, a0: Vec3, b0: Vec3, a1: Vec3, b1: Vec3, facing: Vec3) {
        let base = self.vertices.len() as u32;
        for v in [a0, b0, a1, b1] {
            self.vertices.push(v.to_array());
        }
        let normal = (b0 - a0).cross(a1 - a0);
        if normal.dot(facing) >= 0.0 {
            self.triangles.push([base, base + 1, base + 2]);
            self.triangles.push([base + 1, base + 3, base + 2]);
        } else {
            self.triangles.push([base, base + 2, base + 1]);
            self.triangles.push([base + 1, base + 2, base + 3]);
        }
    }

    fn object(self, surface: Option<&str>, colour: [f32; 3]) -> Option<TerrainObject> {
        if self.triangles.is_empty() {
            return None;
        }
        Some(TerrainObject {
            shape: Shape::Mesh {
                scale: 1.0,
                vertices: self.vertices,
                parts: vec![MeshPart {
                    surface: surface.map(str::to_string),
                    triangles: self.triangles,
                    colour: Some(colour),
                }],
            },
            position: [0.0; 3],
            rotation: [0.0; 3],
            surface: None,
            mass: None,
            skip: false,
            colour,
        })
    }
}

/// What the mesh generator needs per sample beyond the centre line.
pub struct Layout<'a> {
    /// The road.
    pub road: &'a RoadSpec,
    /// The centre line.
    pub samples: &'a [Sample],
    /// Whether sample k's stretch (k to k + 1) has kerbs.
    pub kerb: &'a [bool],
    /// The finish line's sample.
    pub finish: usize,
}

impl Layout<'_> {
    /// Pairs of consecutive samples the road spans (a loop closes on the first).
    fn intervals(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        let m = self.samples.len();
        let count = if self.road.closed { m } else { m - 1 };
        (0..count).map(move |k| (k, (k + 1) % m))
    }

    /// A point `d` metres out from the centre on side `left`, lifted by `lift`.
    fn at(&self, k: usize, d: f32, left: bool, lift: f32) -> Vec3 {
        let sample = &self.samples[k];
        sample.across(if left { d } else { -d }) + Vec3::Y * (LIFT + lift)
    }

    /// Width of the run-off at sample k on one side (the widest covering it).
    fn runoff(&self, k: usize, left: bool) -> Option<(f32, usize)> {
        let t = self.samples[k].t;
        let mut best: Option<(f32, usize)> = None;
        for (i, r) in self.road.runoff.iter().enumerate() {
            if r.side.covers(left) && r.span.contains(t) && best.is_none_or(|(w, _)| r.width > w) {
                best = Some((r.width, i));
            }
        }
        best
    }

    /// How far out the road's own bands reach at sample k (road and kerb band).
    fn band(&self, k: usize) -> f32 {
        self.samples[k].half_width + self.road.kerbs.width
    }

    /// How far out the outermost generated strip reaches at sample k on one side.
    pub(super) fn outer(&self, k: usize, left: bool) -> f32 {
        self.band(k) + self.runoff(k, left).map_or(0.0, |(w, _)| w)
    }

    pub(super) fn on_bridge(&self, k: usize) -> bool {
        let t = self.samples[k].t;
        self.road.bridges.iter().any(|b| b.contains(t))
    }
}

/// Every object the road is made of.
pub fn objects(layout: &Layout<'_>) -> Vec<TerrainObject> {
    let road = layout.road;
    let mut surface = Builder::default();
    let mut sections: Vec<Builder> = road.sections.iter().map(|_| Builder::default()).collect();
    let mut red = Builder::default();
    let mut white = Builder::default();
    let mut paint = Builder::default();
    let mut runoff: Vec<Builder> = road.runoff.iter().map(|_| Builder::default()).collect();
    let mut embankment = Builder::default();
    let mut walls = Builder::default();
    for (n, (k, j)) in layout.intervals().enumerate() {
        let (sk, sj) = (&layout.samples[k], &layout.samples[j]);
        let up = Vec3::Y;
        // The road itself, edge to edge, in one strip: no seams (a section of another surface
        // shares its edge vertices).
        let section = road.sections.iter().position(|x| x.span.contains(sk.t));
        let road_strip = match section {
            Some(i) => &mut sections[i],
            None => &mut surface,
        };
        road_strip.quad(
            layout.at(k, sk.half_width, true, 0.0),
            layout.at(k, sk.half_width, false, 0.0),
            layout.at(j, sj.half_width, true, 0.0),
            layout.at(j, sj.half_width, false, 0.0),
            up,
        );
        for left in [true, false] {
            // The band beyond each edge: a striped kerb in a bend, road elsewhere.
            let (inner_k, inner_j) = (sk.half_width, sj.half_width);
            let (outer_k, outer_j) = (layout.band(k), layout.band(j));
            let rise = if layout.kerb[k] { KERB_RISE } else { 0.0 };
            let band = if !layout.kerb[k] {
                &mut *road_strip
            } else if n % 2 == 0 {
                &mut red
            } else {
                &mut white
            };
            band.quad(
                layout.at(k, inner_k, left, 0.0),
                layout.at(k, outer_k, left, rise),
                layout.at(j, inner_j, left, 0.0),
                layout.at(j, outer_j, left, rise),
                up,
            );
            // An edge line just inside each edge.
            paint.quad(
                layout.at(k, inner_k - LINE_INSET, left, PAINT_LIFT),
                layout.at(k, inner_k - LINE_INSET - LINE_WIDTH, left, PAINT_LIFT),
                layout.at(j, inner_j - LINE_INSET, left, PAINT_LIFT),
                layout.at(j, inner_j - LINE_INSET - LINE_WIDTH, left, PAINT_LIFT),
                up,
            );
            let mut edge = (outer_k, outer_j, rise);
            if let (Some((wk, ik)), Some((wj, _))) = (layout.runoff(k, left), layout.runoff(j, left)) {
                runoff[ik].quad(
                    layout.at(k, outer_k, left, rise),
                    layout.at(k, outer_k + wk, left, rise),
                    layout.at(j, outer_j, left, rise),
                    layout.at(j, outer_j + wj, left, rise),
                    up,
                );
                edge = (outer_k + wk, outer_j + wj, rise);
            }
            let (ek, ej, rise) = edge;
            let (top_k, top_j) = (layout.at(k, ek, left, rise), layout.at(j, ej, left, rise));
            if !layout.on_bridge(k) && !layout.on_bridge(j) && (top_k.y > 0.15 || top_j.y > 0.15) {
                // Down to the ground, outward.
                let out_k = (top_k - sk.centre).with_y(0.0).normalize_or(sk.left);
                let out_j = (top_j - sj.centre).with_y(0.0).normalize_or(sj.left);
                let foot = |top: Vec3, out: Vec3| (top + out * (top.y * EMBANKMENT_SLOPE + 0.3)).with_y(-0.05);
                embankment.quad(top_k, foot(top_k, out_k), top_j, foot(top_j, out_j), up);
            }
            let walled = road.walls.iter().find(|w| w.side.covers(left) && w.span.contains(sk.t));
            if let Some(w) = walled {
                let inward = |s: &Sample| if left { -s.left } else { s.left };
                let (ik, ij) = (top_k, top_j);
                let (ok, oj) = (ik - inward(sk) * WALL_THICKNESS, ij - inward(sj) * WALL_THICKNESS);
                let lift = Vec3::Y * w.height;
                let foot = Vec3::Y * -WALL_FOOT;
                walls.quad(ik + foot, ik + lift, ij + foot, ij + lift, inward(sk));
                walls.quad(ik + lift, ok + lift, ij + lift, oj + lift, up);
                walls.quad(ok + lift, ok + foot, oj + lift, oj + foot, -inward(sk));
            }
        }
    }
    // The finish line across the road.
    let f = &layout.samples[layout.finish];
    let half = f.forward * 0.6;
    let (a, b) = (
        f.across(f.half_width) + Vec3::Y * (LIFT + PAINT_LIFT),
        f.across(-f.half_width) + Vec3::Y * (LIFT + PAINT_LIFT),
    );
    paint.quad(a - half, b - half, a + half, b + half, Vec3::Y);

    let mut out = Vec::new();
    out.extend(surface.object(Some(&road.surface), road.colour));
    for (builder, spec) in sections.into_iter().zip(&road.sections) {
        out.extend(builder.object(Some(&spec.strip.surface), spec.strip.colour));
    }
    out.extend(red.object(Some("kerb"), KERB_RED));
    out.extend(white.object(Some("kerb"), KERB_WHITE));
    for (builder, spec) in runoff.into_iter().zip(&road.runoff) {
        out.extend(builder.object(Some(&spec.strip.surface), spec.strip.colour));
    }
    out.extend(embankment.object(Some(&road.embankment.surface), road.embankment.colour));
    out.extend(walls.object(Some("concrete"), WALL));
    out.extend(paint.object(None, PAINT));
    out
}

/// How far out from the centre the generated strips reach on each side at sample k (m): the
/// checks and the gates use it.
pub fn reach(layout: &Layout<'_>, k: usize) -> (f32, f32) {
    (layout.outer(k, true), layout.outer(k, false))
}
