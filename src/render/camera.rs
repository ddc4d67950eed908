//! Cameras: the seed's chase camera (position and target follow a speed-weighted average of
//! the car's recent positions), an orbit offset, and an overview of the whole track; and the
//! projection of world points to pixels (used by image checks and the HUD).
//! May import: glam.

use glam::{Mat4, Quat, Vec3};

/// How the camera looks at the race.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CameraMode {
    /// Behind and above the followed car.
    Chase,
    /// High above the track's centre.
    Overview,
}

/// A perspective camera.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    /// Eye position.
    pub eye: Vec3,
    /// Point looked at.
    pub target: Vec3,
    /// Vertical field of view (radians).
    pub fov_y: f32,
}

impl Camera {
    /// Behind the car at `pos` heading `rot` (its +z is forward), orbited by `orbit` radians.
    pub fn chase(pos: Vec3, rot: Quat, orbit: f32) -> Camera {
        let forward = rot * Vec3::Z;
        let flat = Vec3::new(forward.x, 0.0, forward.z).normalize_or(Vec3::Z);
        let back = Quat::from_rotation_y(orbit) * -flat;
        Camera {
            eye: pos + back * 9.0 + Vec3::Y * 3.5,
            target: pos + Vec3::Y * 0.8,
            fov_y: 60f32.to_radians(),
        }
    }

    /// Above the centre of `points` (the cars, the gates), far enough to see them all.
    pub fn overview(points: &[Vec3]) -> Camera {
        let (lo, hi) = points
            .iter()
            .fold((Vec3::splat(f32::MAX), Vec3::splat(f32::MIN)), |(lo, hi), p| {
                (lo.min(*p), hi.max(*p))
            });
        let (lo, hi) = if points.is_empty() {
            (Vec3::ZERO, Vec3::ZERO)
        } else {
            (lo, hi)
        };
        let centre = (lo + hi) * 0.5;
        let span = (hi - lo).length().max(20.0);
        Camera {
            eye: centre + Vec3::new(0.0, span * 0.9, -span * 0.6),
            target: centre,
            fov_y: 55f32.to_radians(),
        }
    }

    /// View-projection matrix for an aspect ratio (right-handed, depth 0..1).
    pub fn view_proj(&self, aspect: f32) -> Mat4 {
        let view = glam::camera::rh::view::look_at_mat4(self.eye, self.target, Vec3::Y);
        // Depth 0..1 and y up, as wgpu's clip space.
        let proj = glam::camera::rh::proj::directx::perspective(self.fov_y, aspect, 0.1, 5000.0);
        proj * view
    }

    /// The pixel a world point lands on in a `width` x `height` image, if in front and inside.
    pub fn project(&self, p: Vec3, width: u32, height: u32) -> Option<(u32, u32)> {
        let clip = self.view_proj(width as f32 / height as f32) * p.extend(1.0);
        if clip.w <= 0.0 {
            return None;
        }
        let ndc = clip.truncate() / clip.w;
        if ndc.x.abs() > 1.0 || ndc.y.abs() > 1.0 {
            return None;
        }
        let x = ((ndc.x + 1.0) * 0.5 * width as f32) as u32;
        let y = ((1.0 - ndc.y) * 0.5 * height as f32) as u32;
        Some((x.min(width - 1), y.min(height - 1)))
    }
}

/// The seed's chase smoothing: the camera follows a speed-weighted average of the car's recent
/// positions, so it lags more (and swings less) at speed.
#[derive(Clone, Debug, Default)]
pub struct ChaseSmoother {
    recent: std::collections::VecDeque<(Vec3, f32)>,
}

impl ChaseSmoother {
    /// Adds the car's position and speed of this frame; returns the smoothed position.
    pub fn push(&mut self, pos: Vec3, speed: f32) -> Vec3 {
        self.recent.push_back((pos, speed.abs() + 1.0));
        while self.recent.len() > 12 {
            self.recent.pop_front();
        }
        let total: f32 = self.recent.iter().map(|(_, w)| w).sum();
        self.recent.iter().map(|(p, w)| *p * *w).sum::<Vec3>() / total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_target_projects_to_the_image_centre() {
        let cam = Camera::chase(Vec3::new(5.0, 0.0, 5.0), Quat::IDENTITY, 0.0);
        let (x, y) = cam.project(cam.target, 1280, 720).unwrap();
        assert!((x as i32 - 640).abs() <= 1 && (y as i32 - 360).abs() <= 1, "{x} {y}");
        assert!(cam.eye.z < 5.0, "behind a car facing +z");
        assert_eq!(cam.project(cam.eye - (cam.target - cam.eye), 1280, 720), None);
    }

    #[test]
    fn chase_smoothing_stays_within_the_recent_positions() {
        let mut s = ChaseSmoother::default();
        s.push(Vec3::ZERO, 0.0);
        let p = s.push(Vec3::new(10.0, 0.0, 0.0), 30.0);
        assert!(p.x > 5.0 && p.x < 10.0, "the faster sample weighs more: {p}");
    }
}
