//! Where a sound is heard from: the listener (on the camera, as the seed put it), distance
//! attenuation, equal-power stereo panning and Doppler. Control-rate code, run once per update
//! for each source.
//! May import: render::camera, glam.

use glam::Vec3;

use crate::render::camera::Camera;

/// The speed of sound (m/s).
pub const SPEED_OF_SOUND: f32 = 343.0;
/// Up to this distance (m) a source plays at full level; beyond it, level falls as 1/distance.
pub const REFERENCE_DISTANCE: f32 = 6.0;
/// Beyond this distance (m) a source is silent.
pub const MAX_DISTANCE: f32 = 400.0;
/// Doppler's pitch factor is kept within 1/DOPPLER_LIMIT..DOPPLER_LIMIT.
pub const DOPPLER_LIMIT: f32 = 2.0;

/// The ears: where they are, where they face, how fast they move.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Listener {
    /// Position (m).
    pub position: Vec3,
    /// Unit vector the listener faces.
    pub forward: Vec3,
    /// Unit vector up.
    pub up: Vec3,
    /// Velocity (m/s), for Doppler.
    pub velocity: Vec3,
}

impl Listener {
    /// A still listener at `position` facing `forward`, +y up.
    pub fn at(position: Vec3, forward: Vec3) -> Listener {
        Listener {
            position,
            forward: forward.normalize_or(Vec3::Z),
            up: Vec3::Y,
            velocity: Vec3::ZERO,
        }
    }

    /// The listener on `camera`; its velocity from where the last listener was `dt` seconds ago.
    pub fn on_camera(camera: &Camera, last: Option<&Listener>, dt: f32) -> Listener {
        let mut listener = Listener::at(camera.eye, camera.target - camera.eye);
        if let Some(last) = last.filter(|_| dt > 1e-4) {
            let velocity = (camera.eye - last.position) / dt;
            // A camera cut (TV posts, a new race) is not a supersonic flight.
            if velocity.length() < SPEED_OF_SOUND * 0.5 {
                listener.velocity = velocity;
            }
        }
        listener
    }

    /// The unit vector to the listener's right.
    pub fn right(&self) -> Vec3 {
        self.forward.cross(self.up).normalize_or(Vec3::NEG_X)
    }
}

/// How one source is heard: the gain of each ear, and the pitch factor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spatial {
    /// Left ear gain.
    pub left: f32,
    /// Right ear gain.
    pub right: f32,
    /// Doppler's frequency factor (1: no shift).
    pub doppler: f32,
}

impl Spatial {
    /// Heard in the middle of the head at `gain` (UI sounds, wind), no Doppler.
    pub fn centred(gain: f32) -> Spatial {
        let side = gain * std::f32::consts::FRAC_1_SQRT_2;
        Spatial {
            left: side,
            right: side,
            doppler: 1.0,
        }
    }

    /// A source at `position` moving at `velocity`, heard by `listener`.
    pub fn of(listener: &Listener, position: Vec3, velocity: Vec3) -> Spatial {
        let offset = position - listener.position;
        let distance = offset.length();
        if distance >= MAX_DISTANCE || !distance.is_finite() {
            return Spatial {
                left: 0.0,
                right: 0.0,
                doppler: 1.0,
            };
        }
        let gain = REFERENCE_DISTANCE / distance.max(REFERENCE_DISTANCE);
        // Fade the last fifth to the cut so that a car does not click off at the limit.
        let gain = gain * ((MAX_DISTANCE - distance) / (0.2 * MAX_DISTANCE)).min(1.0);
        // Close in, the direction is ill-defined: blend toward the middle.
        let pan = if distance > 1e-3 {
            offset.dot(listener.right()) / distance * (distance / 2.0).min(1.0)
        } else {
            0.0
        };
        let angle = (pan.clamp(-1.0, 1.0) + 1.0) * std::f32::consts::FRAC_PI_4;
        let toward = if distance > 1e-3 {
            -offset / distance
        } else {
            Vec3::ZERO
        };
        // Source speed toward the listener raises the pitch; the listener's speed away from
        // the source (along the same line) lowers it.
        let source = velocity.dot(toward).min(SPEED_OF_SOUND * 0.9);
        let ears = listener.velocity.dot(toward);
        let doppler = ((SPEED_OF_SOUND - ears) / (SPEED_OF_SOUND - source)).clamp(1.0 / DOPPLER_LIMIT, DOPPLER_LIMIT);
        Spatial {
            left: gain * angle.cos(),
            right: gain * angle.sin(),
            doppler,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn facing_z() -> Listener {
        Listener::at(Vec3::ZERO, Vec3::Z)
    }

    #[test]
    fn a_source_on_the_left_is_louder_in_the_left_ear() {
        // Facing +z with +y up, +x is on the left (the car frame's convention).
        let left = Spatial::of(&facing_z(), Vec3::new(10.0, 0.0, 0.0), Vec3::ZERO);
        let right = Spatial::of(&facing_z(), Vec3::new(-10.0, 0.0, 0.0), Vec3::ZERO);
        assert!(left.left > 5.0 * left.right, "{left:?}");
        assert!(right.right > 5.0 * right.left, "{right:?}");
        let ahead = Spatial::of(&facing_z(), Vec3::new(0.0, 0.0, 10.0), Vec3::ZERO);
        assert!((ahead.left - ahead.right).abs() < 1e-4);
    }

    #[test]
    fn level_falls_with_distance_and_ends_at_the_limit() {
        let near = Spatial::of(&facing_z(), Vec3::new(0.0, 0.0, 3.0), Vec3::ZERO);
        let mid = Spatial::of(&facing_z(), Vec3::new(0.0, 0.0, 60.0), Vec3::ZERO);
        let far = Spatial::of(&facing_z(), Vec3::new(0.0, 0.0, MAX_DISTANCE + 1.0), Vec3::ZERO);
        assert!((near.left - std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-4);
        assert!((mid.left / near.left - 0.1).abs() < 1e-3);
        assert_eq!((far.left, far.right), (0.0, 0.0));
    }

    #[test]
    fn an_approaching_source_sounds_higher_and_a_receding_one_lower() {
        let at = Vec3::new(0.0, 0.0, 50.0);
        let coming = Spatial::of(&facing_z(), at, Vec3::new(0.0, 0.0, -30.0));
        let going = Spatial::of(&facing_z(), at, Vec3::new(0.0, 0.0, 30.0));
        assert!((coming.doppler - 343.0 / 313.0).abs() < 1e-3, "{coming:?}");
        assert!((going.doppler - 343.0 / 373.0).abs() < 1e-3, "{going:?}");
        // Moving together, no shift: the chase camera behind its car.
        let mut chasing = facing_z();
        chasing.velocity = Vec3::new(0.0, 0.0, 30.0);
        let ahead = Spatial::of(&chasing, at, Vec3::new(0.0, 0.0, 30.0));
        assert!((ahead.doppler - 1.0).abs() < 1e-5);
    }

    #[test]
    fn a_camera_cut_gives_the_listener_no_velocity() {
        let camera = |z: f32| Camera {
            eye: Vec3::new(0.0, 2.0, z),
            target: Vec3::new(0.0, 0.0, z + 10.0),
            fov_y: 1.0,
        };
        let first = Listener::on_camera(&camera(0.0), None, 1.0 / 60.0);
        let moving = Listener::on_camera(&camera(0.5), Some(&first), 1.0 / 60.0);
        assert!((moving.velocity.z - 30.0).abs() < 1e-2);
        let cut = Listener::on_camera(&camera(300.0), Some(&moving), 1.0 / 60.0);
        assert_eq!(cut.velocity, Vec3::ZERO);
    }
}
