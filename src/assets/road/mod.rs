//! Roads from a centre line (a track file's `road:` section): the spline and its samples
//! (`centre`), the surface, kerbs, run-off, embankments and walls as meshes (`mesh`), the bots'
//! racing line (`line`), rows of scenery beside it (`scenery`), and here the checkpoint
//! gates, the finish, the start grid and the checks of the whole (the road must not run into
//! itself except over a bridge; a stage needs room behind its start). Generation runs in
//! `assets` before the sim sees the track: the sim receives plain shapes, and the fingerprint
//! covers what was generated (the drawn-only scenery excepted).
//! May import: glam, libm, serde, sim::{track, validate, scenery}.

pub mod centre;
pub mod line;
pub mod mesh;
pub mod scenery;
pub mod spec;

use glam::Vec3;

use crate::sim::scenery::{Barrier, SceneryItem};
use crate::sim::track::{Gate, GridSlot, TerrainObject};
use crate::sim::validate::SpecError;
use centre::Sample;
use spec::RoadSpec;

/// Height between two levels of road where they cross (m).
pub const CLEARANCE: f32 = 5.0;
/// The pole's distance behind the start line and each further slot's (m).
const GRID_FIRST: f32 = 8.0;
const GRID_STEP: f32 = 3.5;
/// Gates' height and depth (m), and their margin beyond what the road generates.
const GATE_HEIGHT: f32 = 10.0;
const GATE_DEPTH: f32 = 8.0;
const GATE_MARGIN: f32 = 6.0;

/// What a road generates for the track.
#[derive(Clone, Debug, PartialEq)]
pub struct Generated {
    /// Road, kerbs, run-off, embankments, walls, paint.
    pub objects: Vec<TerrainObject>,
    /// Checkpoint gates in order.
    pub checkpoints: Vec<Gate>,
    /// The finish gate.
    pub finish: Gate,
    /// The start grid, pole first.
    pub grid: Vec<GridSlot>,
    /// The bots' racing line.
    pub racing_line: Vec<[f32; 3]>,
    /// The scenery rows' items as drawn.
    pub scenery: Vec<SceneryItem>,
    /// The colliders of the rows' solid items (rails, tyre walls), merged along each side.
    pub barriers: Vec<Barrier>,
}

/// Facts about a generated road, for `lockrace track check`.
#[derive(Clone, Debug, PartialEq)]
pub struct RoadInfo {
    /// Length of the centre line (m).
    pub length: f32,
    /// Bends with kerbs (tighter than the kerb radius).
    pub corners: u32,
    /// Each control point's distance from the first along the centre line (m).
    pub point_distances: Vec<f32>,
    /// Tightest bend's radius (m).
    pub tightest_radius: f32,
    /// Highest point of the road above the ground (m).
    pub highest: f32,
}

fn yaw_deg(forward: Vec3) -> f32 {
    libm::atan2f(forward.x, forward.z).to_degrees()
}

/// Builds everything a validated-on-read road generates, or the first problem, naming the
/// field (`road.points[3].width`, `road.grid`...). `known` says whether a surface exists.
pub fn generate(road: &RoadSpec, known: &dyn Fn(&str) -> bool) -> Result<(Generated, RoadInfo), SpecError> {
    let within = |e: SpecError| e.within("road");
    road.validate(known).map_err(within)?;
    if road.kerbs.radius > 0.0 && !known("kerb") {
        return Err(within(SpecError::new(
            "kerbs",
            "the surface table has no \"kerb\" surface",
        )));
    }
    if !road.walls.is_empty() && !known("concrete") {
        return Err(within(SpecError::new(
            "walls",
            "the surface table has no \"concrete\" surface",
        )));
    }
    let samples = centre::sample(road);
    let m = samples.len();
    let length = centre::length(&samples, road.closed);
    let normalise = |t: f32| {
        if road.closed && t >= road.end() {
            t - road.end()
        } else {
            t
        }
    };

    let kerb = kerb_flags(road, &samples);
    let finish_t = road.finish.unwrap_or(if road.closed { 0.0 } else { road.end() });
    let finish = centre::index_at(&samples, normalise(finish_t));
    let layout = mesh::Layout {
        road,
        samples: &samples,
        kerb: &kerb,
        finish,
    };
    check_clear(road, &layout, length).map_err(within)?;

    let gate = |k: usize| {
        let s = &samples[k];
        let (l, r) = mesh::reach(&layout, k);
        // From just below the ground to the gate's height above the road: a car that slid
        // off a raised road down its embankment still passes through.
        let bottom = -1.0f32;
        let top = s.centre.y + GATE_HEIGHT * 0.8;
        Gate {
            position: [s.centre.x, (bottom + top) * 0.5, s.centre.z],
            // Rolled with the road, so a banked bend's low inside edge is inside it too.
            rotation: [yaw_deg(s.forward), 0.0, -s.roll.to_degrees()],
            size: [2.0 * l.max(r) + 2.0 * GATE_MARGIN, top - bottom, GATE_DEPTH],
        }
    };
    let mut checkpoints = Vec::new();
    for (i, t) in road.gates.iter().enumerate() {
        let k = centre::index_at(&samples, normalise(*t));
        let apart = (samples[k].s - samples[finish].s).abs();
        if apart < GATE_DEPTH * 2.0 || (road.closed && length - apart < GATE_DEPTH * 2.0) {
            return Err(within(SpecError::new(
                format!("gates[{i}]"),
                format!(
                    "is {apart:.1} m from the finish; a gate must be at least {} m from it",
                    GATE_DEPTH * 2.0
                ),
            )));
        }
        if !road.closed && k > finish {
            return Err(within(SpecError::new(
                format!("gates[{i}]"),
                "is after the stage's finish",
            )));
        }
        checkpoints.push(gate(k));
    }

    let grid = grid(road, &samples, finish, length).map_err(within)?;
    if !road.closed {
        let start_s = grid_start(road, &samples, length)?;
        if let Some(i) = road
            .gates
            .iter()
            .position(|t| samples[centre::index_at(&samples, *t)].s <= start_s)
        {
            return Err(within(SpecError::new(
                format!("gates[{i}]"),
                "is behind the stage's start",
            )));
        }
    }

    let mut tightest = f32::INFINITY;
    for c in centre::smoothed_curvature(&samples, road.closed, 2) {
        if c.abs() > 1e-6 {
            tightest = tightest.min(1.0 / c.abs());
        }
    }
    let corners = (0..m)
        .filter(|&k| kerb[k] && !kerb[(k + m - 1) % m] && (road.closed || k > 0))
        .count() as u32
        + u32::from(!road.closed && kerb[0]);
    let info = RoadInfo {
        length,
        corners,
        point_distances: (0..road.points.len())
            .map(|i| samples[centre::index_at(&samples, i as f32)].s)
            .collect(),
        tightest_radius: tightest,
        highest: samples.iter().map(|s| s.centre.y).fold(0.0, f32::max),
    };
    let (scenery, barriers) = scenery::lay_out(&layout, &road.scenery).map_err(within)?;
    let generated = Generated {
        objects: mesh::objects(&layout),
        checkpoints,
        finish: gate(finish),
        grid,
        racing_line: line::racing_line(&samples, road.closed),
        scenery,
        barriers,
    };
    Ok((generated, info))
}

/// Whether each sample's stretch is in a bend tight enough for kerbs (a little past each end).
fn kerb_flags(road: &RoadSpec, samples: &[Sample]) -> Vec<bool> {
    let m = samples.len();
    if road.kerbs.radius <= 0.0 {
        return vec![false; m];
    }
    let curvature = centre::smoothed_curvature(samples, road.closed, 3);
    let tight: Vec<bool> = curvature.iter().map(|c| c.abs() * road.kerbs.radius > 1.0).collect();
    (0..m as isize)
        .map(|k| {
            (-2..=2).any(|d| {
                let j = k + d;
                if road.closed {
                    tight[j.rem_euclid(m as isize) as usize]
                } else {
                    (0..m as isize).contains(&j) && tight[j as usize]
                }
            })
        })
        .collect()
}

/// Metres along the line from sample `a` to sample `b`, the short way round a loop.
fn apart(samples: &[Sample], a: usize, b: usize, length: f32, closed: bool) -> f32 {
    let d = (samples[a].s - samples[b].s).abs();
    if closed {
        d.min(length - d)
    } else {
        d
    }
}

/// The road must not run into itself: two stretches whose strips overlap over the ground must
/// be [`CLEARANCE`] apart in height, and the upper one must be a bridge (no embankment to
/// bury the road below).
fn check_clear(road: &RoadSpec, layout: &mesh::Layout<'_>, length: f32) -> Result<(), SpecError> {
    let samples = layout.samples;
    let m = samples.len();
    let flat = |v: Vec3| glam::Vec2::new(v.x, v.z);
    let kerb = road.kerbs.width;
    for a in 0..m {
        for b in (a + 1)..m {
            let (sa, sb) = (&samples[a], &samples[b]);
            let near = sa.half_width + sb.half_width + 2.0 * kerb;
            let gap = flat(sa.centre).distance(flat(sb.centre));
            // Two samples close along the line are close over the ground too; only stretches
            // that meet again after going away count.
            if gap >= near || apart(samples, a, b, length, road.closed) <= near * 1.6 {
                continue;
            }
            let where_ = format!(
                "near ({:.0}, {:.0}), between points {:.1} and {:.1}",
                sa.centre.x, sa.centre.z, sa.t, sb.t
            );
            let height = (sa.centre.y - sb.centre.y).abs();
            if height < CLEARANCE {
                return Err(SpecError::new(
                    "points",
                    format!(
                        "the centre line runs into itself {where_} ({gap:.1} m apart, {height:.1} m between the levels); a crossing needs {CLEARANCE} m of height"
                    ),
                ));
            }
            let upper = if sa.centre.y > sb.centre.y { sa } else { sb };
            if !road.bridges.iter().any(|s| s.contains(upper.t)) {
                return Err(SpecError::new(
                    "bridges",
                    format!(
                        "the road crosses over itself {where_}: the upper level at point {:.1} needs a bridge span, or its embankment buries the road below",
                        upper.t
                    ),
                ));
            }
        }
    }
    Ok(())
}

/// Where a stage's start line is (m along the line): given, or the first place with room
/// for the grid behind it.
fn grid_start(road: &RoadSpec, samples: &[Sample], length: f32) -> Result<f32, SpecError> {
    let room = GRID_FIRST + GRID_STEP * f32::from(road.grid.saturating_sub(1)) + 2.0;
    let start = match road.start {
        Some(t) => samples[centre::index_at(samples, t)].s,
        None => room,
    };
    if start < room || start > length {
        return Err(SpecError::new(
            "grid",
            format!(
                "{} slots need {room:.1} m of road behind the start; the stage has {start:.1} m",
                road.grid
            ),
        ));
    }
    Ok(start)
}

/// The sample nearest `s` metres along the line (a loop wraps).
fn sample_at(samples: &[Sample], s: f32, length: f32, closed: bool) -> usize {
    let s = if closed { s.rem_euclid(length) } else { s };
    let mut best = (f32::INFINITY, 0);
    for (k, x) in samples.iter().enumerate() {
        let d = (x.s - s).abs();
        if d < best.0 {
            best = (d, k);
        }
    }
    best.1
}

/// Two abreast and staggered behind the start, facing along the road.
fn grid(road: &RoadSpec, samples: &[Sample], finish: usize, length: f32) -> Result<Vec<GridSlot>, SpecError> {
    let start = if road.closed {
        samples[finish].s
    } else {
        grid_start(road, samples, length)?
    };
    Ok((0..road.grid)
        .map(|i| {
            let back = GRID_FIRST + GRID_STEP * f32::from(i);
            let s = &samples[sample_at(samples, start - back, length, road.closed)];
            let side = if i % 2 == 0 { 1.0 } else { -1.0 };
            GridSlot {
                position: s.across(side * s.half_width * 0.45).to_array(),
                yaw_deg: yaw_deg(s.forward),
            }
        })
        .collect())
}
