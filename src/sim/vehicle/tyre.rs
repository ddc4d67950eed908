//! Tyre force curves: normalised force against slip, piecewise linear, rising to a peak and
//! settling to a slide value (see `docs/vehicle.md`).
//! May import: sim::vehicle::spec, libm.

use crate::sim::vehicle::spec::TyreSpec;

/// Force factor (times mu * load) for a slip magnitude `s` whose peak is at `peak_slip`.
/// Rises linearly to `peak` at `peak_slip`, falls linearly to `slide` at
/// `falloff * peak_slip`, then stays there. Odd in `s`.
pub fn curve(tyre: &TyreSpec, peak_slip: f32, s: f32) -> f32 {
    let a = libm::fabsf(s);
    let v = if a <= peak_slip {
        tyre.peak * a / peak_slip
    } else {
        let end = tyre.falloff * peak_slip;
        if a >= end {
            tyre.slide
        } else {
            let f = (a - peak_slip) / (end - peak_slip);
            tyre.peak + (tyre.slide - tyre.peak) * f
        }
    };
    if s < 0.0 {
        -v
    } else {
        v
    }
}

/// Slope of the curve's linear part (force factor per unit slip).
pub fn stiffness(tyre: &TyreSpec, peak_slip: f32) -> f32 {
    tyre.peak / peak_slip
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn curve_peaks_then_settles() {
        let t = TyreSpec::default();
        let p = t.peak_slip_ratio;
        assert_eq!(curve(&t, p, 0.0), 0.0);
        assert!((curve(&t, p, p) - t.peak).abs() < 1e-6);
        assert!((curve(&t, p, 10.0) - t.slide).abs() < 1e-6);
        assert!((curve(&t, p, -p) + t.peak).abs() < 1e-6);
        assert!(curve(&t, p, 2.0 * p) < t.peak && curve(&t, p, 2.0 * p) > t.slide);
    }
}
