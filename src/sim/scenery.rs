//! Trackside scenery: trees, cones, tyre stacks, barriers and advertising boards beside the
//! road. What is drawn of it is drawn only: trees, cones and boards have no collider, are never
//! serialized, and dressing a track with them keeps its replays and golden hashes. Guard rails
//! and tyre stacks are also solid: each gives a [`Barrier`], a static box on its line that the
//! track carries (and its fingerprint covers) beside the drawn item. A track file places items
//! one by one (`scenery`) or in rows along its road (`road.scenery`, laid out in
//! `assets::road::scenery`); the sim carries them to the renderer.
//! May import: serde, glam, libm, sim::validate.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::sim::validate::{finite_vec, in_range, SpecError, WORLD_LIMIT};

/// Most scenery items a track may have, placed and generated together.
pub const MAX_SCENERY: usize = 4096;

/// What a scenery item is.
#[derive(Copy, Clone, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub enum SceneryKind {
    /// A broadleaf tree, about 6.5 m tall.
    Tree,
    /// A pine, about 8 m tall.
    Pine,
    /// A traffic cone, 0.7 m.
    Cone,
    /// A stack of three tyres, 0.75 m.
    Tyres,
    /// A steel guard rail on posts, `length` long.
    Barrier,
    /// An advertising board on two legs, `length` wide.
    Banner,
}

/// One scenery item.
#[derive(Copy, Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneryItem {
    /// What it is.
    pub kind: SceneryKind,
    /// The point of the ground it stands on (m).
    pub position: [f32; 3],
    /// Heading in degrees (0 faces +z, as a grid slot's); a barrier or board runs along it.
    #[serde(default)]
    pub yaw: f32,
    /// Size against the kind's own (0.25 to 4).
    #[serde(default = "one")]
    pub scale: f32,
    /// A barrier's or board's length (m, 0.5 to 50); other kinds ignore it.
    #[serde(default = "default_length")]
    pub length: f32,
}

impl SceneryKind {
    /// Whether a car hits it: guard rails and tyre stacks stop cars; trees, cones and boards
    /// stand beyond the run-off, drawn only (hundreds of colliders a car never reaches, and a
    /// tree that stops a car dead at the edge of a wood is no fun).
    pub fn solid(self) -> bool {
        matches!(self, SceneryKind::Barrier | SceneryKind::Tyres)
    }
}

/// How far a barrier's box reaches below the ground it stands on (m): a raised road's
/// embankment slopes away under it, so its foot must not float.
pub const BARRIER_FOOT: f32 = 0.5;
/// How high a solid item's box reaches (m, at scale 1) above its ground, or above the road
/// beside it where that is higher: twice the drawn rail (0.75 m), since a car whose chassis
/// met a box only a little higher than its floor climbed it (the contact pushed up, not back),
/// and a rail down a raised road's embankment is lower than the road.
const REACH: f32 = 1.5;
/// A guard rail's box across its line (m).
const RAIL_THICKNESS: f32 = 0.5;
/// A tyre stack's box edge (m, at scale 1; the drawn stack is 0.6 m across).
const TYRES_EDGE: f32 = 0.7;
/// Most barriers a track may have (each solid scenery item gives one).
pub const MAX_BARRIERS: usize = MAX_SCENERY;

/// A solid line cars cannot cross: the collider of a guard rail or a tyre stack (static).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Barrier {
    /// The ground point at its middle (m).
    pub position: [f32; 3],
    /// Heading of its line in degrees (0 runs along +z).
    pub yaw: f32,
    /// Across its line, above the ground (its foot reaches [`BARRIER_FOOT`] lower) and along
    /// it (m).
    pub size: [f32; 3],
    /// The surface a car hits.
    pub surface: String,
}

impl Barrier {
    /// Checks the fields; errors name them.
    pub fn validate(&self) -> Result<(), SpecError> {
        finite_vec("position", self.position, WORLD_LIMIT)?;
        in_range("yaw", self.yaw, -720.0, 720.0)?;
        for (i, s) in self.size.iter().enumerate() {
            in_range(&format!("size[{i}]"), *s, 0.1, 200.0)?;
        }
        Ok(())
    }
}

/// How far an item of a run may stand off its barrier's line (m): a bend's run becomes boxes
/// short enough to follow it this closely.
pub const LINE_TOLERANCE: f32 = 0.3;
/// Longest barrier box (m).
pub const MAX_SEGMENT: f32 = 50.0;

/// A solid item's footprint along its line (m): a rail's length, a stack's edge.
fn footprint(item: &SceneryItem) -> f32 {
    match item.kind {
        SceneryKind::Barrier => item.length,
        _ => TYRES_EDGE * item.scale,
    }
}

/// The barriers of a run of solid items standing in a line, in order (one side of a road's
/// row, or one item placed by hand), each with the height of the road beside it (its own
/// ground's where there is none): boxes along the run, each as long as the items it covers
/// stay within [`LINE_TOLERANCE`] of its line and at most [`MAX_SEGMENT`], so a straight run
/// is a few long boxes and a bend a chain of short ones, each sharing an item with the next.
pub fn barriers_along(run: &[(SceneryItem, f32)]) -> Vec<Barrier> {
    let flat = |k: usize| glam::Vec2::new(run[k].0.position[0], run[k].0.position[2]);
    let fits = |i: usize, j: usize| {
        let (a, b) = (flat(i), flat(j));
        let dir = (b - a).normalize_or_zero();
        (b - a).length() <= MAX_SEGMENT && (i..=j).all(|k| (flat(k) - a).perp_dot(dir).abs() <= LINE_TOLERANCE)
    };
    let mut out = Vec::new();
    let mut i = 0;
    while i < run.len() {
        let mut j = i;
        while j + 1 < run.len() && run[j + 1].0.kind == run[i].0.kind && fits(i, j + 1) {
            j += 1;
        }
        out.push(segment(&run[i..=j]));
        if j + 1 == run.len() {
            break;
        }
        i = if j > i { j } else { j + 1 };
    }
    out
}

/// One box over the items of `run` (in a line): from the first to the last, reaching half a
/// footprint past each, from the lowest ground to the highest reach.
fn segment(run: &[(SceneryItem, f32)]) -> Barrier {
    let (first, last) = (&run[0].0, &run[run.len() - 1].0);
    let (a, b) = (Vec3::from(first.position), Vec3::from(last.position));
    let span = glam::Vec2::new(b.x - a.x, b.z - a.z);
    let yaw = if span.length() > 1e-3 {
        libm::atan2f(span.x, span.y) * 180.0 / core::f32::consts::PI
    } else {
        first.yaw
    };
    let ground = run.iter().map(|(i, _)| i.position[1]).fold(f32::INFINITY, f32::min);
    let top = run
        .iter()
        .map(|(i, road)| i.position[1].max(*road) + REACH * i.scale)
        .fold(f32::NEG_INFINITY, f32::max);
    let across = match first.kind {
        SceneryKind::Barrier => RAIL_THICKNESS,
        _ => TYRES_EDGE * first.scale,
    };
    let length = span.length() + 0.5 * (footprint(first) + footprint(last));
    let mid = (a + b) * 0.5;
    Barrier {
        position: [mid.x, ground, mid.z],
        yaw,
        size: [across, top - ground, length],
        surface: match first.kind {
            SceneryKind::Barrier => "metal",
            _ => "rubber",
        }
        .into(),
    }
}

/// The barriers of solid items placed one by one (each its own run, on its own ground).
pub fn barriers_of_items(items: &[SceneryItem]) -> Vec<Barrier> {
    items
        .iter()
        .filter(|i| i.kind.solid())
        .flat_map(|i| barriers_along(&[(*i, i.position[1])]))
        .collect()
}

/// Checks a track's barriers: at most [`MAX_BARRIERS`], each valid (`barriers[i]`).
pub fn validate_barriers(barriers: &[Barrier]) -> Result<(), SpecError> {
    if barriers.len() > MAX_BARRIERS {
        return Err(SpecError::new(
            "barriers",
            format!("has {}, at most {MAX_BARRIERS}", barriers.len()),
        ));
    }
    for (i, b) in barriers.iter().enumerate() {
        b.validate().map_err(|e| e.within(&format!("barriers[{i}]")))?;
    }
    Ok(())
}

fn one() -> f32 {
    1.0
}
fn default_length() -> f32 {
    4.0
}

impl SceneryItem {
    /// Checks the fields; errors name them.
    pub fn validate(&self) -> Result<(), SpecError> {
        finite_vec("position", self.position, WORLD_LIMIT)?;
        in_range("yaw", self.yaw, -720.0, 720.0)?;
        in_range("scale", self.scale, 0.25, 4.0)?;
        in_range("length", self.length, 0.5, 50.0)
    }
}

/// Checks a track's scenery: at most [`MAX_SCENERY`] items, each valid. The field is
/// `scenery[i]` (generated rows come after the file's own items).
pub fn validate(items: &[SceneryItem]) -> Result<(), SpecError> {
    if items.len() > MAX_SCENERY {
        return Err(SpecError::new(
            "scenery",
            format!(
                "has {} items placed and generated, at most {MAX_SCENERY}: space the rows wider",
                items.len()
            ),
        ));
    }
    for (i, item) in items.iter().enumerate() {
        item.validate().map_err(|e| e.within(&format!("scenery[{i}]")))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cone() -> SceneryItem {
        SceneryItem {
            kind: SceneryKind::Cone,
            position: [1.0, 0.0, 2.0],
            yaw: 0.0,
            scale: 1.0,
            length: 4.0,
        }
    }

    #[test]
    fn each_bad_field_is_named() {
        assert!(validate(&[cone()]).is_ok());
        let cases = [
            (
                SceneryItem {
                    position: [f32::NAN, 0.0, 0.0],
                    ..cone()
                },
                "scenery[1].position[0]",
            ),
            (
                SceneryItem {
                    position: [0.0, 0.0, 2e4],
                    ..cone()
                },
                "scenery[1].position[2]",
            ),
            (
                SceneryItem {
                    yaw: f32::INFINITY,
                    ..cone()
                },
                "scenery[1].yaw",
            ),
            (SceneryItem { scale: 0.0, ..cone() }, "scenery[1].scale"),
            (SceneryItem { length: 80.0, ..cone() }, "scenery[1].length"),
        ];
        for (bad, field) in cases {
            let e = validate(&[cone(), bad]).unwrap_err();
            assert_eq!(e.field, field, "{e}");
        }
    }

    /// Items in a line become a few boxes that cover each of them: a straight rail a box
    /// every 50 m, a bend's tyre wall short boxes that follow it.
    #[test]
    fn a_run_of_solid_items_is_merged_into_boxes_along_its_line() {
        let at = |x: f32, z: f32, kind| SceneryItem {
            kind,
            position: [x, 0.0, z],
            ..cone()
        };
        let straight: Vec<_> = (0..25)
            .map(|k| (at(0.0, 4.0 * k as f32, SceneryKind::Barrier), 0.0))
            .collect();
        let boxes = barriers_along(&straight);
        assert_eq!(boxes.len(), 2, "{boxes:?}");
        let total: f32 = boxes.iter().map(|b| b.size[2]).sum();
        assert!(total >= 96.0 + 4.0, "the boxes cover the run end to end: {total}");
        assert!(boxes.iter().all(|b| b.yaw.abs() < 1e-3 && b.surface == "metal"));
        let bend: Vec<_> = (0..60)
            .map(|k| {
                let a = k as f32 * 1.3 / 30.0;
                (at(30.0 * libm::cosf(a), 30.0 * libm::sinf(a), SceneryKind::Tyres), 1.0)
            })
            .collect();
        let boxes = barriers_along(&bend);
        assert!(
            boxes.len() * 4 < bend.len(),
            "{} boxes for {} stacks",
            boxes.len(),
            bend.len()
        );
        for (item, _) in &bend {
            let p = Vec3::from(item.position);
            let covered = boxes.iter().any(|b| {
                let yaw = b.yaw * core::f32::consts::PI / 180.0;
                let along = Vec3::new(libm::sinf(yaw), 0.0, libm::cosf(yaw));
                let d = p - Vec3::from(b.position);
                d.dot(along).abs() <= b.size[2] * 0.5 && d.cross(along).y.abs() <= LINE_TOLERANCE
            });
            assert!(covered, "the stack at {p} stands outside every box");
        }
        // The road beside a stack is a metre above its ground: its box reaches above the road.
        assert!(
            boxes.iter().all(|b| (b.size[1] - (1.0 + REACH)).abs() < 1e-4),
            "{boxes:?}"
        );
    }

    #[test]
    fn too_many_items_are_refused_with_a_hint() {
        let e = validate(&vec![cone(); MAX_SCENERY + 1]).unwrap_err();
        assert_eq!(e.field, "scenery");
        assert!(e.problem.contains("space the rows wider"), "{e}");
        assert!(validate(&vec![cone(); MAX_SCENERY]).is_ok());
    }
}
