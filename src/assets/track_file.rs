//! A track file as written: the sim's `TrackSpec` fields, each optional where a `road:`
//! section generates it, plus that section. Turning a file into a `TrackSpec` generates the
//! road (see `road`), appends its objects after the file's own (so an error's
//! `objects[i]` still counts the file's), and checks what the file adds to a road: a gate
//! that does not cross it, a grid slot off it.
//! May import: serde, glam, sim::{track, validate, scenery}, assets::road.

use glam::Vec3;
use serde::Deserialize;

use super::road::{self, RoadInfo};
use crate::sim::scenery::SceneryItem;
use crate::sim::track::{CheckpointOrder, Gate, GridSlot, TerrainObject, TrackSpec};
use crate::sim::validate::SpecError;

/// A track file.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackFile {
    /// Short name, also the file stem.
    pub name: String,
    /// Name shown to players.
    #[serde(default)]
    pub display_name: String,
    /// Gravity (m/s^2).
    #[serde(default = "default_gravity")]
    pub gravity: [f32; 3],
    /// Checkpoint order.
    #[serde(default = "sequential")]
    pub checkpoint_order: CheckpointOrder,
    /// Laps when the host sets none: 3 on a loop, 1 on a stage when not given.
    #[serde(default)]
    pub default_laps: Option<u8>,
    /// Terrain (a road's generated objects come after these).
    #[serde(default)]
    pub objects: Vec<TerrainObject>,
    /// Checkpoint gates; with a road, give them here or as `road.gates`.
    #[serde(default)]
    pub checkpoints: Vec<Gate>,
    /// The finish gate; a road generates it.
    #[serde(default)]
    pub finish: Option<Gate>,
    /// Start grid; a road generates one unless it is given.
    #[serde(default)]
    pub grid: Vec<GridSlot>,
    /// The bots' line; a road generates one unless it is given.
    #[serde(default)]
    pub racing_line: Vec<[f32; 3]>,
    /// A stage rather than a loop (a road that is not `closed` is one).
    #[serde(default)]
    pub point_to_point: bool,
    /// A road built from its centre line.
    #[serde(default)]
    pub road: Option<road::spec::RoadSpec>,
    /// Scenery placed one by one (a road's rows of it come after these); its rails and tyre
    /// stacks are solid.
    #[serde(default)]
    pub scenery: Vec<SceneryItem>,
}

fn default_gravity() -> [f32; 3] {
    [0.0, -9.81, 0.0]
}
fn sequential() -> CheckpointOrder {
    CheckpointOrder::Sequential
}

/// Whether a point lies on a road's surface or kerbs (within 1.5 m of a centre sample's
/// height, and inside its half width and kerb over the ground).
fn on_road(samples: &[road::centre::Sample], kerb: f32, p: Vec3) -> bool {
    samples.iter().any(|s| {
        let d = p - s.centre;
        let ahead = d.dot(s.forward).abs();
        let across = d.dot(s.left).abs();
        ahead <= road::centre::STEP && across <= s.half_width + kerb && d.y.abs() <= 1.5
    })
}

/// What the file gives, or else what the road made.
fn pick<T>(given: Vec<T>, made: Vec<T>) -> Vec<T> {
    if given.is_empty() {
        made
    } else {
        given
    }
}

impl TrackFile {
    /// The track the sim receives, and facts about its road when it has one. `known` says
    /// whether a surface exists. The result still has to pass `TrackSpec::validate`.
    pub fn into_track(self, known: &dyn Fn(&str) -> bool) -> Result<(TrackSpec, Option<RoadInfo>), SpecError> {
        let mut objects = self.objects;
        let mut barriers = crate::sim::scenery::barriers_of_items(&self.scenery);
        let mut scenery = self.scenery;
        let (checkpoints, finish, grid, racing_line, point_to_point, info) = match &self.road {
            None => {
                let finish = self
                    .finish
                    .ok_or_else(|| SpecError::new("finish", "a track without a road needs a finish gate"))?;
                (
                    self.checkpoints,
                    finish,
                    self.grid,
                    self.racing_line,
                    self.point_to_point,
                    None,
                )
            }
            Some(spec) => {
                if self.finish.is_some() {
                    return Err(SpecError::new("finish", "a road puts its finish at road.finish"));
                }
                let (generated, info) = road::generate(spec, known)?;
                match (spec.gates.is_empty(), self.checkpoints.is_empty()) {
                    (true, true) => {
                        return Err(SpecError::new(
                            "road.gates",
                            "a road needs gates (here or as checkpoints)",
                        ))
                    }
                    (false, false) => {
                        return Err(SpecError::new(
                            "checkpoints",
                            "give the gates as road.gates or as checkpoints, not both",
                        ))
                    }
                    _ => {}
                }
                let samples = road::centre::sample(spec);
                for (i, g) in self.checkpoints.iter().enumerate() {
                    let crosses = samples.iter().any(|s| g.contains(s.centre + Vec3::Y));
                    if !crosses {
                        return Err(SpecError::new(
                            format!("checkpoints[{i}]"),
                            "does not cross the road (no point of its centre line is inside the gate)",
                        ));
                    }
                }
                for (i, slot) in self.grid.iter().enumerate() {
                    if !on_road(&samples, spec.kerbs.width, Vec3::from(slot.position)) {
                        return Err(SpecError::new(format!("grid[{i}]"), "is off the road"));
                    }
                }
                objects.extend(generated.objects);
                scenery.extend(generated.scenery);
                barriers.extend(generated.barriers);
                (
                    pick(self.checkpoints, generated.checkpoints),
                    generated.finish,
                    pick(self.grid, generated.grid),
                    pick(self.racing_line, generated.racing_line),
                    self.point_to_point || !spec.closed,
                    Some(info),
                )
            }
        };
        let default_laps = self.default_laps.unwrap_or(if point_to_point { 1 } else { 3 });
        let track = TrackSpec {
            name: self.name,
            display_name: self.display_name,
            gravity: self.gravity,
            checkpoint_order: self.checkpoint_order,
            default_laps,
            objects,
            checkpoints,
            finish,
            grid,
            racing_line,
            point_to_point,
            barriers,
            scenery,
        };
        Ok((track, info))
    }
}
