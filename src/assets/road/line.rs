//! The bots' racing line: a minimum-curvature line inside the road. Each station (a centre
//! sample about every [`SPACING`] m) may move across the road (never nearer an edge than
//! [`MARGIN`]); a fixed number of Gauss-Seidel sweeps
//! pulls every point toward where its four neighbours put a curve of least bending (the
//! fixed point of `-p[k-2] + 4 p[k-1] - 6 p[k] + 4 p[k+1] - p[k+2] = 0`), which cuts the
//! inside of each bend and runs wide at its entry and exit. Fixed sweeps, fixed order: the
//! same line on every machine.
//! May import: glam, assets::road::centre.

use glam::Vec3;

use super::centre::Sample;

/// Nearest the line comes to an edge of the road (m): half a car and a metre.
pub const MARGIN: f32 = 2.0;
/// Gauss-Seidel sweeps of the smoothing.
const SWEEPS: usize = 3000;
/// Spacing of the line's points (m): the bots' speed planning reads bends over
/// `sim::bot`'s look-ahead of 8 points, and at this spacing the smoothing
/// converges in its fixed number of sweeps.
pub const SPACING: f32 = 10.0;

/// The samples the line has a point at: about every [`SPACING`] metres.
pub fn stations(samples: &[Sample]) -> Vec<usize> {
    let mut out = Vec::new();
    let mut next_s = 0.0;
    for (k, s) in samples.iter().enumerate() {
        if s.s + 1e-3 >= next_s {
            out.push(k);
            next_s = s.s + SPACING;
        }
    }
    out
}

/// Lateral offset of the line at each of `stations` (m, positive left).
pub fn offsets(samples: &[Sample], stations: &[usize], closed: bool) -> Vec<f32> {
    let m = stations.len();
    let mut offset = vec![0.0f32; m];
    let limit: Vec<f32> = stations
        .iter()
        .map(|&k| (samples[k].half_width - MARGIN).max(0.0))
        .collect();
    let flat = |v: Vec3| Vec3::new(v.x, 0.0, v.z);
    let point = |offset: &[f32], i: isize| -> Vec3 {
        let i = if closed {
            i.rem_euclid(m as isize) as usize
        } else {
            i.clamp(0, m as isize - 1) as usize
        };
        let s = &samples[stations[i]];
        flat(s.centre + s.left * offset[i])
    };
    for _ in 0..SWEEPS {
        for i in 0..m {
            if !closed && (i < 2 || i + 2 >= m) {
                continue;
            }
            let ii = i as isize;
            // Where this point's neighbours put a curve of least bending.
            let target = (point(&offset, ii - 1) * 4.0 + point(&offset, ii + 1) * 4.0
                - point(&offset, ii - 2)
                - point(&offset, ii + 2))
                / 6.0;
            let s = &samples[stations[i]];
            let across = (target - flat(s.centre)).dot(s.left);
            offset[i] = across.clamp(-limit[i], limit[i]);
        }
    }
    offset
}

/// The racing line: a point at each station.
pub fn racing_line(samples: &[Sample], closed: bool) -> Vec<[f32; 3]> {
    let stations = stations(samples);
    let offset = offsets(samples, &stations, closed);
    stations
        .iter()
        .zip(&offset)
        .map(|(&k, o)| (samples[k].centre + samples[k].left * *o).to_array())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::assets::road::centre::{index_at, sample, tests::square};

    #[test]
    fn the_line_cuts_the_inside_of_a_bend_and_stays_on_the_road() {
        // A stadium: long straights, a tight bend at each end (left-hand bends).
        let mut road = square(true);
        let at = [
            (0.0, 0.0),
            (0.0, 150.0),
            (10.0, 165.0),
            (40.0, 165.0),
            (50.0, 150.0),
            (50.0, 0.0),
            (40.0, -15.0),
            (10.0, -15.0),
        ];
        road.points = at
            .iter()
            .map(|(x, z)| crate::assets::road::spec::RoadPoint {
                position: [*x, 0.0, *z],
                width: 14.0,
                bank_deg: 0.0,
            })
            .collect();
        let samples = sample(&road);
        let stations = stations(&samples);
        let offset = offsets(&samples, &stations, true);
        for (i, o) in offset.iter().enumerate() {
            assert!(o.abs() <= samples[stations[i]].half_width - MARGIN + 1e-4);
        }
        let at = |t: f32| {
            let k = index_at(&samples, t);
            let i = (0..stations.len())
                .min_by_key(|&i| (samples[stations[i]].s - samples[k].s).abs() as i64)
                .unwrap();
            offset[i]
        };
        // At each bend's apex the line is on the inside (left); out of the bend it has
        // drifted to the outside.
        for apex in [2.5, 6.5] {
            assert!(at(apex) > 2.0, "apex {apex}: {}", at(apex));
        }
        for exit in [4.4, 0.4] {
            assert!(at(exit) < -1.0, "exit {exit}: {}", at(exit));
        }
        let line = racing_line(&samples, true);
        assert!(line.len() > 25, "{}", line.len());
    }
}
