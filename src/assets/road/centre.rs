//! The road's centre line: a centripetal Catmull-Rom spline through the control points in
//! plan (no cusps or loops between unevenly spaced points) and a monotone cubic through their
//! heights (never below the lower or above the higher of two points), sampled about every [`STEP`] metres,
//! with each sample's frame (forward, left), width, banking and curvature. Everything the road
//! generates is measured across these samples. Arithmetic only through IEEE-exact operations
//! and `libm`, so every machine builds the same road to the bit.
//! May import: glam, libm, assets::road::spec.

use glam::Vec3;

use super::spec::RoadSpec;

/// Longest step between two samples (m).
pub const STEP: f32 = 2.0;

/// One sample of the centre line.
#[derive(Copy, Clone, Debug, PartialEq)]
pub struct Sample {
    /// Position in control-point units (4.5: halfway from point 4 to 5).
    pub t: f32,
    /// Metres from the first point along the centre line.
    pub s: f32,
    /// Centre of the road's surface.
    pub centre: Vec3,
    /// Driving direction over the ground (unit, horizontal).
    pub forward: Vec3,
    /// Left of `forward` (unit, horizontal).
    pub left: Vec3,
    /// Half the road's width (m).
    pub half_width: f32,
    /// Roll of the road's surface (rad): positive raises the right edge (banked for a left bend).
    pub roll: f32,
    /// Signed curvature over the ground (1/m): positive bends left.
    pub curvature: f32,
}

impl Sample {
    /// The point `d` metres to the left of the centre (negative: right) on the road's banked
    /// plane.
    pub fn across(&self, d: f32) -> Vec3 {
        let lateral = self.left * libm::cosf(self.roll) - Vec3::Y * libm::sinf(self.roll);
        self.centre + lateral * d
    }
}

/// `|v|^0.5`, the centripetal parameter step (square roots are exact everywhere).
fn knot(a: Vec3, b: Vec3) -> f32 {
    a.distance(b).sqrt().max(1e-3)
}

/// The centripetal Catmull-Rom point at `u` in 0..=1 between `p1` and `p2` (Barry-Goldman).
fn catmull_rom(p0: Vec3, p1: Vec3, p2: Vec3, p3: Vec3, u: f32) -> Vec3 {
    let t0 = 0.0;
    let t1 = t0 + knot(p0, p1);
    let t2 = t1 + knot(p1, p2);
    let t3 = t2 + knot(p2, p3);
    let t = t1 + (t2 - t1) * u;
    let lerp = |a: Vec3, b: Vec3, ta: f32, tb: f32| a * ((tb - t) / (tb - ta)) + b * ((t - ta) / (tb - ta));
    let a1 = lerp(p0, p1, t0, t1);
    let a2 = lerp(p1, p2, t1, t2);
    let a3 = lerp(p2, p3, t2, t3);
    let b1 = lerp(a1, a2, t0, t2);
    let b2 = lerp(a2, a3, t1, t3);
    lerp(b1, b2, t1, t2)
}

/// A monotone slope at a point from the heights' rises before and after it (harmonic mean,
/// zero at a crest or a dip): heights between points never overshoot theirs, so a road never
/// dips below the ground or above a crest.
fn monotone_slope(before: f32, after: f32) -> f32 {
    if before * after <= 0.0 {
        0.0
    } else {
        2.0 * before * after / (before + after)
    }
}

/// The cubic Hermite height at `u` from `y0` (slope `m0`) to `y1` (slope `m1`).
fn hermite(y0: f32, m0: f32, y1: f32, m1: f32, u: f32) -> f32 {
    let (u2, u3) = (u * u, u * u * u);
    y0 * (2.0 * u3 - 3.0 * u2 + 1.0) + m0 * (u3 - 2.0 * u2 + u) + y1 * (-2.0 * u3 + 3.0 * u2) + m1 * (u3 - u2)
}

fn smoothstep(u: f32) -> f32 {
    u * u * (3.0 - 2.0 * u)
}

fn flat(v: Vec3) -> Vec3 {
    Vec3::new(v.x, 0.0, v.z)
}

/// Which way the control polygon turns at point `i`: +1 left, -1 right, 0 straight.
fn turn_sign(prev: Vec3, here: Vec3, next: Vec3) -> f32 {
    let c = flat(here - prev).cross(flat(next - here)).y;
    if c > 1e-3 {
        1.0
    } else if c < -1e-3 {
        -1.0
    } else {
        0.0
    }
}

/// Samples the centre line of a validated road.
pub fn sample(road: &RoadSpec) -> Vec<Sample> {
    let pts: Vec<Vec3> = road.points.iter().map(|p| Vec3::from(p.position)).collect();
    let n = pts.len();
    let closed = road.closed;
    let point = |i: isize| -> Vec3 {
        if closed {
            pts[i.rem_euclid(n as isize) as usize]
        } else if i < 0 {
            pts[0] * 2.0 - pts[1]
        } else if i as usize >= n {
            pts[n - 1] * 2.0 - pts[n - 2]
        } else {
            pts[i as usize]
        }
    };
    let rolls: Vec<f32> = (0..n as isize)
        .map(|i| {
            let sign = turn_sign(point(i - 1), point(i), point(i + 1));
            road.points[i as usize].bank_deg.to_radians() * sign
        })
        .collect();
    // Heights follow their own monotone curve; the plan view follows the spline.
    let height = |i: isize| point(i).y;
    let slopes: Vec<f32> = (0..n as isize)
        .map(|i| {
            if !closed && (i == 0 || i as usize == n - 1) {
                0.0
            } else {
                monotone_slope(height(i) - height(i - 1), height(i + 1) - height(i))
            }
        })
        .collect();
    let segments = if closed { n } else { n - 1 };
    let mut raw: Vec<(f32, Vec3, f32, f32)> = Vec::new();
    for i in 0..segments {
        let (p0, p1, p2, p3) = (
            point(i as isize - 1),
            point(i as isize),
            point(i as isize + 1),
            point(i as isize + 2),
        );
        let j = (i + 1) % n;
        let steps = (p1.distance(p2) / STEP).ceil().max(1.0) as usize;
        let (w0, w1) = (road.points[i].width, road.points[j].width);
        let (r0, r1) = (rolls[i], rolls[j]);
        let last = if !closed && i == segments - 1 { steps + 1 } else { steps };
        for k in 0..last {
            let u = k as f32 / steps as f32;
            let e = smoothstep(u);
            let plan = catmull_rom(p0, p1, p2, p3, u);
            let y = hermite(p1.y, slopes[i], p2.y, slopes[j], u);
            raw.push((
                i as f32 + u,
                Vec3::new(plan.x, y, plan.z),
                (w0 + (w1 - w0) * e) * 0.5,
                r0 + (r1 - r0) * e,
            ));
        }
    }
    let m = raw.len();
    let at = |k: isize| -> Vec3 {
        if closed {
            raw[k.rem_euclid(m as isize) as usize].1
        } else {
            raw[k.clamp(0, m as isize - 1) as usize].1
        }
    };
    let mut s = 0.0;
    let mut out = Vec::with_capacity(m);
    for (k, (t, centre, half_width, roll)) in raw.iter().enumerate() {
        let ki = k as isize;
        if k > 0 {
            s += centre.distance(raw[k - 1].1);
        }
        let forward = flat(at(ki + 1) - at(ki - 1)).normalize_or(Vec3::Z);
        let left = Vec3::Y.cross(forward).normalize_or(Vec3::X);
        let (d1, d2) = (flat(at(ki) - at(ki - 1)), flat(at(ki + 1) - at(ki)));
        let span = (d1.length() + d2.length()) * 0.5;
        let angle = libm::atan2f(d1.cross(d2).y, d1.dot(d2));
        let curvature = if span > 1e-3 { angle / span } else { 0.0 };
        out.push(Sample {
            t: *t,
            s,
            centre: *centre,
            forward,
            left,
            half_width: *half_width,
            roll: *roll,
            curvature,
        });
    }
    out
}

/// Length of the centre line (m), a loop's closing stretch included.
pub fn length(samples: &[Sample], closed: bool) -> f32 {
    let last = samples.last().map_or(0.0, |s| s.s);
    if closed && samples.len() > 1 {
        last + samples[samples.len() - 1].centre.distance(samples[0].centre)
    } else {
        last
    }
}

/// The index of the sample nearest control-point position `t`.
pub fn index_at(samples: &[Sample], t: f32) -> usize {
    let mut best = (f32::INFINITY, 0);
    for (i, s) in samples.iter().enumerate() {
        let d = (s.t - t).abs();
        if d < best.0 {
            best = (d, i);
        }
    }
    best.1
}

/// The curvature averaged over `radius` samples each side (a loop wraps), so a kerb starts
/// and ends where the bend does, not on one sample's noise.
pub fn smoothed_curvature(samples: &[Sample], closed: bool, radius: usize) -> Vec<f32> {
    let m = samples.len() as isize;
    (0..m)
        .map(|k| {
            let mut sum = 0.0;
            let mut count = 0.0;
            for j in (k - radius as isize)..=(k + radius as isize) {
                let idx = if closed {
                    j.rem_euclid(m)
                } else if j < 0 || j >= m {
                    continue;
                } else {
                    j
                };
                sum += samples[idx as usize].curvature;
                count += 1.0;
            }
            sum / count
        })
        .collect()
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::assets::road::spec::RoadPoint;

    pub(crate) fn square(closed: bool) -> RoadSpec {
        let p = |x: f32, z: f32| RoadPoint {
            position: [x, 0.0, z],
            width: 12.0,
            bank_deg: 0.0,
        };
        RoadSpec {
            closed,
            points: vec![p(0.0, 0.0), p(0.0, 100.0), p(100.0, 100.0), p(100.0, 0.0)],
            surface: "asphalt".into(),
            colour: [0.2, 0.2, 0.2],
            sections: vec![],
            kerbs: Default::default(),
            runoff: vec![],
            walls: vec![],
            bridges: vec![],
            embankment: Default::default(),
            gates: vec![1.0, 2.0],
            finish: None,
            start: None,
            grid: 4,
            scenery: vec![],
        }
    }

    #[test]
    fn the_line_passes_through_every_point_in_steps_of_at_most_step() {
        let road = square(true);
        let samples = sample(&road);
        for (i, p) in road.points.iter().enumerate() {
            let at = samples[index_at(&samples, i as f32)];
            assert!(at.centre.distance(Vec3::from(p.position)) < 1e-3, "point {i}");
        }
        for w in samples.windows(2) {
            assert!(w[1].centre.distance(w[0].centre) <= STEP * 1.6);
        }
        // Heading +z, then +x (the left, +x, of a car facing +z): the loop bends left.
        let total: f32 = samples.iter().map(|s| s.curvature * STEP).sum();
        assert!(total > 0.0);
        let len = length(&samples, true);
        assert!(len > 400.0 && len < 450.0, "{len}");
    }

    #[test]
    fn a_stage_ends_at_its_last_point() {
        let road = square(false);
        let samples = sample(&road);
        let last = samples.last().unwrap();
        assert_eq!(last.t, 3.0);
        assert!(last.centre.distance(Vec3::new(100.0, 0.0, 0.0)) < 1e-3);
    }

    #[test]
    fn banking_raises_the_outside_of_the_bend() {
        let mut road = square(true);
        for p in &mut road.points {
            p.bank_deg = 20.0;
        }
        let samples = sample(&road);
        let corner = samples[index_at(&samples, 1.0)];
        // A left bend: the right edge (negative d) is the outside, so it is higher.
        assert!(corner.across(-6.0).y > corner.across(6.0).y + 3.0);
    }
}
