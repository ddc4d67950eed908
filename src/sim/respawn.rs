//! Where a respawned car goes: a free spot on the ground across its last gate, facing along
//! the track. Pure geometry over the physics world's static terrain and the other cars'
//! positions; `Sim` decides when (race control) and `vehicle` moves the body.
//! May import: glam, rapier3d, libm, sim::physics.

use glam::{Quat, Vec3};
use rapier3d::prelude::{QueryFilter, Ray, RigidBodyHandle};

use crate::sim::physics::Physics;

/// No other car's centre may be nearer than this (m, over the ground) to a respawn spot: more
/// than a car's length, so the respawned chassis never overlaps one.
pub const CLEARANCE: f32 = 5.0;
/// Offsets across the track tried in turn (m, to the left of the heading): the gate's centre,
/// then 3 m and 5.5 m each side, all on a 14 m road.
pub const OFFSETS: [f32; 5] = [0.0, 3.0, -3.0, 5.5, -5.5];
/// Farther than this from the racing line (m, over the ground) a car is off the track (roads
/// here are 14 m wide: the line may run 2 m off centre).
pub const OFF_TRACK: f32 = 9.0;
/// The ground is looked for from this high above the gate's centre, this far down (m).
const PROBE_ABOVE: f32 = 20.0;
const PROBE_DEPTH: f32 = 60.0;

/// How far below the lowest terrain (m) a car is out of the world.
pub const BELOW_WORLD: f32 = 2.0;
/// How far past the terrain's edge (m, over the ground) a car is out of the world.
pub const PAST_EDGE: f32 = 2.0;

/// The box of the static terrain: a car outside it (by [`PAST_EDGE`] over the ground or
/// [`BELOW_WORLD`] under it) has left the world and is put back by the sim. Built from the
/// colliders' boxes, whose min and max do not depend on the order they are read in.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct WorldBounds {
    min: Vec3,
    max: Vec3,
}

impl WorldBounds {
    /// The box around every static collider of `physics` (a world without one has none, and
    /// holds everything).
    pub fn of(physics: &Physics) -> WorldBounds {
        let mut bounds = WorldBounds {
            min: Vec3::splat(f32::INFINITY),
            max: Vec3::splat(f32::NEG_INFINITY),
        };
        for (_, c) in physics.world.colliders.iter().filter(|(_, c)| c.parent().is_none()) {
            let aabb = c.compute_aabb();
            bounds.min = bounds.min.min(aabb.mins);
            bounds.max = bounds.max.max(aabb.maxs);
        }
        if bounds.min.x > bounds.max.x {
            bounds.min = Vec3::splat(f32::NEG_INFINITY);
            bounds.max = Vec3::splat(f32::INFINITY);
        }
        bounds
    }

    /// Whether `at` is in the world: over the terrain's box (or within [`PAST_EDGE`] of it) and
    /// no more than [`BELOW_WORLD`] under it. Above it is the sky, which a jump may reach.
    pub fn contains(&self, at: Vec3) -> bool {
        let over = |v: f32, lo: f32, hi: f32| v >= lo - PAST_EDGE && v <= hi + PAST_EDGE;
        over(at.x, self.min.x, self.max.x) && over(at.z, self.min.z, self.max.z) && at.y >= self.min.y - BELOW_WORLD
    }
}

/// A respawn spot: the ground point under the car's centre and its orientation.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Pose {
    /// Where the ground is (the car is put just above it).
    pub ground: Vec3,
    /// Facing along the track, upright.
    pub rotation: Quat,
}

/// The first free spot across `anchor` (in [`OFFSETS`] order) with static ground under it and
/// no car of `others` within [`CLEARANCE`], facing `heading` (horizontal, unit). `None` when
/// all are taken or off the world.
pub fn find_spot(
    physics: &Physics,
    anchor: Vec3,
    heading: Vec3,
    others: &[Vec3],
    own: RigidBodyHandle,
) -> Option<Pose> {
    let left = Vec3::Y.cross(heading).normalize_or_zero();
    let yaw = libm::atan2f(heading.x, heading.z);
    let rotation = Quat::from_rotation_y(yaw);
    let filter = QueryFilter::exclude_dynamic().exclude_sensors().exclude_rigid_body(own);
    for offset in OFFSETS {
        let at = anchor + left * offset;
        let free = others.iter().all(|o| {
            let d = Vec3::new(o.x - at.x, 0.0, o.z - at.z);
            d.length_squared() >= CLEARANCE * CLEARANCE
        });
        if !free {
            continue;
        }
        let ray = Ray::new(at + Vec3::Y * PROBE_ABOVE, -Vec3::Y);
        if let Some((_, toi)) = physics.world.cast_ray(&ray, PROBE_DEPTH, true, filter) {
            return Some(Pose {
                ground: ray.origin + ray.dir * toi,
                rotation,
            });
        }
    }
    None
}

/// Where a car should go, for HUD hints (view-only).
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Guide {
    /// The centre of the next gate it must pass.
    pub next_gate: Vec3,
    /// The track's direction where the car is (horizontal, unit).
    pub direction: Vec3,
    /// Whether it is more than [`OFF_TRACK`] from the racing line (sequential tracks).
    pub off_track: bool,
}

/// Distance over the ground from `at` to the closed polyline `line` (infinite when empty).
pub fn distance_to_line(line: &[Vec3], at: Vec3) -> f32 {
    let flat = |v: Vec3| glam::Vec2::new(v.x, v.z);
    let p = flat(at);
    let mut best = f32::INFINITY;
    for (i, a) in line.iter().enumerate() {
        let (a, b) = (flat(*a), flat(line[(i + 1) % line.len()]));
        let ab = b - a;
        let t = if ab.length_squared() > 0.0 {
            ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        best = best.min(p.distance(a + ab * t));
    }
    best
}

/// The racing line's direction near `at`: from the line point nearest to `at` toward the
/// point after it (the line is closed, so the last point leads to the first).
pub fn along_line(line: &[Vec3], at: Vec3) -> Vec3 {
    let mut best: Option<(f32, usize)> = None;
    for (i, p) in line.iter().enumerate() {
        let d = (*p - at).length_squared();
        if best.is_none_or(|(bd, _)| d < bd) {
            best = Some((d, i));
        }
    }
    match best {
        Some((_, i)) if line.len() > 1 => line[(i + 1) % line.len()] - line[i],
        _ => Vec3::Z,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_leads_from_the_nearest_point_to_the_next_and_wraps() {
        let line = [Vec3::ZERO, Vec3::new(0.0, 0.0, 10.0), Vec3::new(10.0, 0.0, 10.0)];
        assert_eq!(along_line(&line, Vec3::new(1.0, 0.0, 1.0)), Vec3::new(0.0, 0.0, 10.0));
        assert_eq!(
            along_line(&line, Vec3::new(11.0, 0.0, 9.0)),
            Vec3::new(-10.0, 0.0, -10.0)
        );
        assert_eq!(along_line(&[], Vec3::ZERO), Vec3::Z);
    }

    #[test]
    fn the_distance_to_the_line_is_to_its_nearest_segment_over_the_ground() {
        let line = [Vec3::ZERO, Vec3::new(0.0, 0.0, 10.0), Vec3::new(10.0, 0.0, 10.0)];
        assert_eq!(distance_to_line(&line, Vec3::new(2.0, 5.0, 5.0)), 2.0);
        assert_eq!(distance_to_line(&line, Vec3::new(5.0, 0.0, 12.0)), 2.0);
        assert_eq!(distance_to_line(&[], Vec3::ZERO), f32::INFINITY);
    }
}
