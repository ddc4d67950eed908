//! Cameras: the seed's chase camera (position and target follow a speed-weighted average of
//! the car's recent positions over a time span; a lagging heading, farther and wider with
//! speed), an orbit offset, an overview of the whole track, and TV
//! cameras (trackside posts that film the car as it passes and cut to the next); and the
//! projection of world points to pixels (used by image checks and the HUD).
//! May import: glam.

use glam::{Mat4, Quat, Vec3, Vec4};

/// How the camera looks at the race.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CameraMode {
    /// Behind and above the followed car.
    Chase,
    /// High above the track's centre.
    Overview,
    /// Close to the followed car, from its front quarter (a look at the car itself).
    CloseUp,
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

    /// On the bonnet of the car at `pos` heading `rot`, looking down the road ahead.
    pub fn bumper(pos: Vec3, rot: Quat) -> Camera {
        let eye = pos + rot * Vec3::new(0.0, 0.85, 0.4);
        Camera {
            eye,
            target: eye + rot * Vec3::new(0.0, -0.6, 20.0),
            fov_y: 70f32.to_radians(),
        }
    }

    /// Near the car at `pos` heading `rot`, from ahead and to its left, low: the car fills
    /// the picture.
    pub fn close_up(pos: Vec3, rot: Quat) -> Camera {
        Camera {
            eye: pos + rot * Vec3::new(3.4, 1.3, 4.4),
            target: pos + rot * Vec3::new(0.0, 0.45, -0.2),
            fov_y: 42f32.to_radians(),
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
        // Depth 0..1 and y up, as wgpu's clip space, reversed (near 1, far 0): with a float
        // depth buffer that keeps its precision at distance, where the track's surface and the
        // ground just under it fought in stripes (a whole circuit seen from 200 m was mostly
        // ground).
        let proj = glam::camera::rh::proj::directx::perspective(self.fov_y, aspect, 5000.0, 0.1);
        proj * view
    }

    /// What the camera sees at `aspect`, as planes to test bounds against.
    #[doc(hidden)]
    pub fn frustum(&self, aspect: f32) -> Frustum {
        Frustum::of(self.view_proj(aspect))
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

/// TV cameras: posts beside a track's racing line, one every `spacing` metres, alternately
/// left and right, raised; the post nearest the followed car films it, zoomed so the car keeps
/// its size, and the picture cuts to another post only once that one is clearly nearer, so a
/// car passing by is filmed from ahead, alongside and behind before the cut.
#[derive(Clone, Debug, PartialEq)]
#[doc(hidden)]
pub struct TvCameras {
    posts: Vec<Vec3>,
    current: Option<usize>,
    cuts: u32,
}

/// How much nearer another post must be before the picture cuts to it.
const TV_CUT_RATIO: f32 = 0.7;

impl TvCameras {
    /// Posts along the closed `line` (at least two points; none otherwise).
    pub fn along(line: &[Vec3], spacing: f32) -> TvCameras {
        let spacing = spacing.max(5.0);
        let mut posts = Vec::new();
        let mut carried = 0.0f32;
        let n = line.len();
        for i in 0..if n >= 2 { n } else { 0 } {
            let (a, b) = (line[i], line[(i + 1) % n]);
            let step = b - a;
            let len = Vec3::new(step.x, 0.0, step.z).length();
            if len < 1e-3 {
                continue;
            }
            let side = Vec3::new(-step.z, 0.0, step.x) / len;
            let mut at = spacing - carried;
            while at <= len {
                let sign = if posts.len() % 2 == 0 { 1.0 } else { -1.0 };
                posts.push(a + step * (at / len) + side * (14.0 * sign) + Vec3::Y * 6.0);
                at += spacing;
            }
            carried = (carried + len) % spacing;
        }
        TvCameras {
            posts,
            current: None,
            cuts: 0,
        }
    }

    /// The posts.
    pub fn posts(&self) -> &[Vec3] {
        &self.posts
    }

    /// Cuts so far (the first picture is not one).
    pub fn cuts(&self) -> u32 {
        self.cuts
    }

    /// The camera on the car at `car` (a chase-like view from above it without posts).
    pub fn film(&mut self, car: Vec3) -> Camera {
        let distance = |i: usize| self.posts[i].distance(car);
        let nearest = (0..self.posts.len()).min_by(|a, b| distance(*a).total_cmp(&distance(*b)));
        let Some(nearest) = nearest else {
            return Camera::chase(car, Quat::IDENTITY, 0.0);
        };
        let keep = self
            .current
            .filter(|c| distance(nearest) >= distance(*c) * TV_CUT_RATIO);
        if keep.is_none() {
            if self.current.is_some_and(|c| c != nearest) {
                self.cuts += 1;
            }
            self.current = Some(nearest);
        }
        let eye = self.posts[self.current.unwrap_or(nearest)];
        let target = car + Vec3::Y * 0.8;
        // A car about 10 m across the picture's height, near or far.
        let fov_y = (2.0 * (5.0 / eye.distance(target).max(1.0)).atan()).clamp(6f32.to_radians(), 60f32.to_radians());
        Camera { eye, target, fov_y }
    }
}

/// The seed's chase smoothing, measured in time instead of frames: the camera follows a
/// speed-weighted average of where the car was over the last [`CHASE_SPAN_S`], each sample
/// weighted by the time it stood for too, so it lags the same at 30 and at 144 frames a second
/// (the seed averaged its last 12 frames, whose span was the frame rate's to decide). Its
/// heading follows the car's with a lag ([`CHASE_HEADING_S`]) instead of rigidly, and it pulls
/// back and widens the view with speed.
#[derive(Clone, Debug, Default)]
pub struct ChaseSmoother {
    /// (time, position, weight) of recent frames, oldest first.
    recent: std::collections::VecDeque<(f32, Vec3, f32)>,
    /// Seconds since the first frame.
    clock: f32,
    /// The smoothed heading (radians about +y; `None` before the first frame).
    heading: Option<f32>,
}

/// The span the chase camera averages over (s): 12 frames at 60 fps, the seed's.
#[doc(hidden)]
pub const CHASE_SPAN_S: f32 = 0.2;
/// The chase camera's heading lag (time constant, s).
#[doc(hidden)]
pub const CHASE_HEADING_S: f32 = 0.25;

impl ChaseSmoother {
    /// Adds the car's position and speed of a frame `dt` seconds after the last one; returns
    /// the smoothed position.
    pub fn push(&mut self, pos: Vec3, speed: f32, dt: f32) -> Vec3 {
        let dt = dt.clamp(0.0, 0.25);
        self.clock += dt;
        // A sample weighs by the car's speed (the seed's) and by the time it stands for.
        self.recent
            .push_back((self.clock, pos, (speed.abs() + 1.0) * dt.max(1e-4)));
        while self
            .recent
            .front()
            .is_some_and(|(t, _, _)| self.clock - *t > CHASE_SPAN_S)
            && self.recent.len() > 1
        {
            self.recent.pop_front();
        }
        let total: f32 = self.recent.iter().map(|(_, _, w)| w).sum();
        self.recent.iter().map(|(_, p, w)| *p * *w).sum::<Vec3>() / total
    }

    /// The chase camera of this frame: behind the smoothed position `pos` along the lagging
    /// heading toward the car's `rot`, `dt` seconds on, farther and wider at `speed` (m/s),
    /// orbited by `orbit` radians.
    pub fn camera(&mut self, pos: Vec3, rot: Quat, speed: f32, dt: f32, orbit: f32) -> Camera {
        let forward = rot * Vec3::Z;
        let target = forward.x.atan2(forward.z);
        let heading = match self.heading {
            None => target,
            Some(h) => {
                // The shorter way round, approached exponentially.
                let delta =
                    (target - h + std::f32::consts::PI).rem_euclid(std::f32::consts::TAU) - std::f32::consts::PI;
                h + delta * (1.0 - (-dt.clamp(0.0, 0.25) / CHASE_HEADING_S).exp())
            }
        };
        self.heading = Some(heading);
        let fast = (speed.abs() / 50.0).min(1.0);
        let back = Quat::from_rotation_y(orbit) * -Vec3::new(heading.sin(), 0.0, heading.cos());
        Camera {
            eye: pos + back * (9.0 + 3.0 * fast) + Vec3::Y * (3.5 + 0.5 * fast),
            target: pos + Vec3::Y * 0.8,
            fov_y: (60.0 + 12.0 * fast).to_radians(),
        }
    }
}

/// The six planes bounding what a view-projection matrix sees, each as (normal, distance)
/// facing inwards, normalized: a point `p` is inside a plane when `normal . p + distance >= 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[doc(hidden)]
pub struct Frustum {
    planes: [Vec4; 6],
}

impl Frustum {
    /// The planes of `view_proj` (clip space as wgpu's: x and y in -w..w, depth in 0..w), read
    /// off its rows (Gribb and Hartmann).
    pub fn of(view_proj: Mat4) -> Frustum {
        let (r0, r1, r2, r3) = (view_proj.row(0), view_proj.row(1), view_proj.row(2), view_proj.row(3));
        let planes = [r3 + r0, r3 - r0, r3 + r1, r3 - r1, r2, r3 - r2].map(|p| {
            let length = p.truncate().length();
            if length > 1e-12 {
                p / length
            } else {
                // A degenerate plane bounds nothing.
                Vec4::new(0.0, 0.0, 0.0, 1.0)
            }
        });
        Frustum { planes }
    }

    /// Whether a sphere at `centre` of `radius` may be seen: false only when it lies wholly
    /// outside one plane (a sphere near a corner may be kept though unseen; never the reverse).
    pub fn sees_sphere(&self, centre: Vec3, radius: f32) -> bool {
        self.planes.iter().all(|p| p.truncate().dot(centre) + p.w >= -radius)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_frustum_sees_what_is_ahead_and_not_what_is_behind_beside_or_beyond() {
        let camera = Camera {
            eye: Vec3::ZERO,
            target: Vec3::new(0.0, 0.0, -10.0),
            fov_y: 60f32.to_radians(),
        };
        let f = camera.frustum(16.0 / 9.0);
        assert!(f.sees_sphere(Vec3::new(0.0, 0.0, -20.0), 1.0), "ahead");
        assert!(!f.sees_sphere(Vec3::new(0.0, 0.0, 20.0), 1.0), "behind");
        assert!(!f.sees_sphere(Vec3::new(100.0, 0.0, -20.0), 1.0), "far to the right");
        assert!(!f.sees_sphere(Vec3::new(0.0, 100.0, -20.0), 1.0), "far above");
        assert!(
            !f.sees_sphere(Vec3::new(0.0, 0.0, -6000.0), 1.0),
            "beyond the far plane"
        );
        // Straddling the left edge: partly seen, so kept.
        let edge = 20.0 * (30f32.to_radians()).tan() * 16.0 / 9.0;
        assert!(f.sees_sphere(Vec3::new(-edge - 0.5, 0.0, -20.0), 1.0), "on the edge");
        // Behind the camera but big enough to reach in front.
        assert!(f.sees_sphere(Vec3::new(0.0, 0.0, 5.0), 10.0), "around the camera");
        // Every pixel a point projects to is inside.
        for p in [Vec3::new(3.0, 2.0, -15.0), Vec3::new(-8.0, -4.0, -30.0)] {
            assert!(camera.project(p, 1600, 900).is_some() && f.sees_sphere(p, 0.0), "{p}");
        }
    }

    #[test]
    fn the_bumper_camera_sits_over_the_bonnet_and_looks_ahead() {
        let yaw = Quat::from_rotation_y(0.5);
        let cam = Camera::bumper(Vec3::new(3.0, 0.5, -2.0), yaw);
        let forward = yaw * Vec3::Z;
        // In front of the car's centre and above it, looking the way the car faces.
        assert!((cam.eye - Vec3::new(3.0, 0.5, -2.0)).dot(forward) > 0.2);
        assert!(cam.eye.y > 1.0);
        assert!((cam.target - cam.eye).normalize().dot(forward) > 0.99);
        // What is 30 m ahead on the road shows below the image's centre, as a driver sees it.
        let (_, y) = cam
            .project(Vec3::new(3.0, 0.0, -2.0) + forward * 30.0, 1280, 720)
            .unwrap();
        assert!(y > 360, "{y}");
    }

    #[test]
    fn the_target_projects_to_the_image_centre() {
        let cam = Camera::chase(Vec3::new(5.0, 0.0, 5.0), Quat::IDENTITY, 0.0);
        let (x, y) = cam.project(cam.target, 1280, 720).unwrap();
        assert!((x as i32 - 640).abs() <= 1 && (y as i32 - 360).abs() <= 1, "{x} {y}");
        assert!(cam.eye.z < 5.0, "behind a car facing +z");
        assert_eq!(cam.project(cam.eye - (cam.target - cam.eye), 1280, 720), None);
    }

    #[test]
    fn tv_cameras_film_a_car_round_a_lap_from_beside_the_track_and_cut_as_it_passes() {
        // A 200 x 100 m rectangle.
        let line = [
            Vec3::new(0.0, 0.0, 0.0),
            Vec3::new(200.0, 0.0, 0.0),
            Vec3::new(200.0, 0.0, 100.0),
            Vec3::new(0.0, 0.0, 100.0),
        ];
        let mut tv = TvCameras::along(&line, 60.0);
        assert_eq!(tv.posts().len(), 10, "600 m of line, a post every 60 m");
        for p in tv.posts() {
            assert!(p.y > 5.0, "posts are raised");
        }
        // Drive the lap a metre at a time: the car is always in the picture, never far.
        let mut seen = 0;
        for k in 0..600 {
            let d = k as f32;
            let car = match d {
                d if d < 200.0 => Vec3::new(d, 0.0, 0.0),
                d if d < 300.0 => Vec3::new(200.0, 0.0, d - 200.0),
                d if d < 500.0 => Vec3::new(500.0 - d, 0.0, 100.0),
                d => Vec3::new(0.0, 0.0, 600.0 - d),
            };
            let cam = tv.film(car);
            assert!(cam.eye.distance(car) < 80.0, "filmed from {} m", cam.eye.distance(car));
            seen += usize::from(cam.project(car, 1280, 720).is_some());
        }
        assert_eq!(seen, 600, "the car left the picture");
        // It cuts from post to post, about once per post, not back and forth.
        assert!((8..=12).contains(&tv.cuts()), "{} cuts", tv.cuts());
        assert_eq!(TvCameras::along(&line[..1], 60.0).posts().len(), 0);
    }

    #[test]
    fn chase_smoothing_stays_within_the_recent_positions() {
        let mut s = ChaseSmoother::default();
        s.push(Vec3::ZERO, 0.0, 1.0 / 60.0);
        let p = s.push(Vec3::new(10.0, 0.0, 0.0), 30.0, 1.0 / 60.0);
        assert!(p.x > 5.0 && p.x < 10.0, "the faster sample weighs more: {p}");
    }

    /// The camera of a car driving a 40 m circle at 20 m/s, shown at `fps` for 3 s.
    fn circling(fps: f32) -> Camera {
        let mut s = ChaseSmoother::default();
        let dt = 1.0 / fps;
        let mut cam = Camera::chase(Vec3::ZERO, Quat::IDENTITY, 0.0);
        for k in 1..=(3.0 * fps) as u32 {
            let a = k as f32 * dt * 20.0 / 40.0;
            let pos = Vec3::new(40.0 * a.cos(), 0.0, 40.0 * a.sin());
            let rot = Quat::from_rotation_y(-a);
            let smoothed = s.push(pos, 20.0, dt);
            cam = s.camera(smoothed, rot, 20.0, dt, 0.0);
        }
        cam
    }

    #[test]
    fn the_chase_camera_lags_the_same_at_any_frame_rate() {
        let (slow, fast) = (circling(30.0), circling(144.0));
        assert!(slow.eye.distance(fast.eye) < 0.6, "{} vs {}", slow.eye, fast.eye);
        assert!(
            slow.target.distance(fast.target) < 0.3,
            "{} vs {}",
            slow.target,
            fast.target
        );
        // Speed pulls it back and widens the view.
        assert!(slow.fov_y > 60f32.to_radians());
    }

    #[test]
    fn the_heading_lags_a_turn_and_then_settles_behind_the_car() {
        let mut s = ChaseSmoother::default();
        let dt = 1.0 / 60.0;
        s.camera(Vec3::ZERO, Quat::IDENTITY, 0.0, dt, 0.0);
        // The car turns 90 degrees at once: a frame later the camera has swung only a little.
        let turned = Quat::from_rotation_y(std::f32::consts::FRAC_PI_2);
        let first = s.camera(Vec3::ZERO, turned, 0.0, dt, 0.0);
        assert!(first.eye.z < -7.0 && first.eye.x > -3.0, "swung at once: {}", first.eye);
        let mut cam = first;
        for _ in 0..120 {
            cam = s.camera(Vec3::ZERO, turned, 0.0, dt, 0.0);
        }
        // Two seconds on it is behind the car (which faces +x): at -x.
        assert!(cam.eye.x < -8.9 && cam.eye.z.abs() < 0.1, "{}", cam.eye);
    }
}
