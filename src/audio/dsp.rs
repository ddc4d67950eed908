//! The small signal blocks the voices are built from: a seeded noise source, one-pole filters,
//! a state-variable band-pass, a wavetable oscillator and a fast sine. Audio-rate code: no
//! allocation once built, no branches on the sample path that depend on anything but state.
//! May import: nothing of the crate.

use std::f32::consts::TAU;

/// White noise in -1..1 from a xorshift32: seeded, so an offline mix renders the same twice.
#[derive(Clone, Debug)]
pub struct Noise(u32);

impl Noise {
    /// A source seeded by `seed` (any value; 0 is remapped).
    pub fn new(seed: u32) -> Noise {
        Noise(seed.wrapping_mul(0x9E37_79B9) | 1)
    }

    /// The next sample.
    #[inline]
    pub fn sample(&mut self) -> f32 {
        let mut x = self.0;
        x ^= x << 13;
        x ^= x >> 17;
        x ^= x << 5;
        self.0 = x;
        (x as i32) as f32 * (1.0 / 2_147_483_648.0)
    }
}

/// A one-pole low-pass filter (6 dB an octave).
#[derive(Clone, Debug, Default)]
pub struct OnePole {
    state: f32,
}

impl OnePole {
    /// The coefficient for a cutoff of `hz` at `rate` samples a second.
    #[inline]
    pub fn coefficient(hz: f32, rate: f32) -> f32 {
        1.0 - (-TAU * hz / rate).exp()
    }

    /// Filters one sample with coefficient `k` (from [`OnePole::coefficient`]).
    #[inline]
    pub fn low(&mut self, x: f32, k: f32) -> f32 {
        self.state += k * (x - self.state);
        self.state
    }
}

/// A state-variable filter's band-pass output (Chamberlin form), for resonant noise.
#[derive(Clone, Debug, Default)]
pub struct BandPass {
    low: f32,
    band: f32,
}

impl BandPass {
    /// The frequency coefficient for `hz` at `rate` (stable below a sixth of the rate).
    #[inline]
    pub fn coefficient(hz: f32, rate: f32) -> f32 {
        2.0 * (std::f32::consts::PI * hz.min(rate / 6.0) / rate).sin()
    }

    /// Filters one sample: `f` from [`BandPass::coefficient`], `damping` 0.05 (ringing) to 2.
    #[inline]
    pub fn band(&mut self, x: f32, f: f32, damping: f32) -> f32 {
        self.low += f * self.band;
        let high = x - self.low - damping * self.band;
        self.band += f * high;
        self.band
    }
}

/// One period of a waveform, sampled, read with linear interpolation at any frequency.
#[derive(Clone, Debug)]
pub struct Wavetable {
    samples: Vec<f32>,
}

/// Samples in one period of a [`Wavetable`] (a power of two).
pub const TABLE_LEN: usize = 2048;

impl Wavetable {
    /// The sum of harmonics `amplitudes[n - 1] * sin(n x + phase_n)`, with the phases drawn from
    /// `seed` so that the peaks do not all line up, normalized to a peak of 1.
    pub fn harmonics(amplitudes: &[f32], seed: u32) -> Wavetable {
        let mut noise = Noise::new(seed);
        let phases: Vec<f32> = amplitudes
            .iter()
            .map(|_| noise.sample() * std::f32::consts::PI)
            .collect();
        let mut samples: Vec<f32> = (0..TABLE_LEN)
            .map(|i| {
                let x = TAU * i as f32 / TABLE_LEN as f32;
                amplitudes
                    .iter()
                    .zip(&phases)
                    .enumerate()
                    .map(|(n, (a, p))| a * ((n + 1) as f32 * x + p).sin())
                    .sum()
            })
            .collect();
        let peak = samples.iter().fold(0.0f32, |m, s| m.max(s.abs())).max(1e-6);
        samples.iter_mut().for_each(|s| *s /= peak);
        Wavetable { samples }
    }

    /// The value at `phase` (0..1, one period).
    #[inline]
    pub fn at(&self, phase: f32) -> f32 {
        let x = phase * TABLE_LEN as f32;
        let i = x as usize;
        let frac = x - i as f32;
        let a = self.samples[i & (TABLE_LEN - 1)];
        let b = self.samples[(i + 1) & (TABLE_LEN - 1)];
        a + (b - a) * frac
    }
}

/// A phase accumulator in 0..1.
#[derive(Clone, Copy, Debug, Default)]
pub struct Phase(pub f32);

impl Phase {
    /// Advances by `hz` at `rate`; returns the phase before the step.
    #[inline]
    pub fn advance(&mut self, hz: f32, rate: f32) -> f32 {
        let now = self.0;
        self.0 += hz / rate;
        self.0 -= self.0.floor();
        now
    }
}

/// A sine of `phase` (0..1) from a parabola: within 0.1 % of `sin`, a fraction of its cost.
#[inline]
pub fn fast_sine(phase: f32) -> f32 {
    let x = phase - phase.floor();
    // sin(2 pi x) for x in 0..1 as two parabolas, then one refinement step.
    let y = if x < 0.5 {
        16.0 * x * (0.5 - x)
    } else {
        -16.0 * (x - 0.5) * (1.0 - x)
    };
    0.225 * (y * y.abs() - y) + y
}

/// Interpolates linearly from `a` to `b` at `t` (0..1).
#[inline]
pub fn lerp(a: f32, b: f32, t: f32) -> f32 {
    a + (b - a) * t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_fast_sine_follows_sin() {
        for i in 0..1000 {
            let p = i as f32 / 1000.0;
            assert!((fast_sine(p) - (TAU * p).sin()).abs() < 2e-3, "at {p}");
        }
    }

    #[test]
    fn noise_is_bounded_centred_and_seeded() {
        let mut a = Noise::new(7);
        let samples: Vec<f32> = (0..48_000).map(|_| a.sample()).collect();
        assert!(samples.iter().all(|s| s.abs() <= 1.0));
        let mean = samples.iter().sum::<f32>() / samples.len() as f32;
        assert!(mean.abs() < 0.02, "mean {mean}");
        let mut b = Noise::new(7);
        assert!(samples.iter().take(100).all(|s| *s == b.sample()));
    }

    #[test]
    fn a_wavetable_of_one_harmonic_is_a_sine_of_peak_one() {
        let table = Wavetable::harmonics(&[1.0], 1);
        let peak = (0..TABLE_LEN)
            .map(|i| table.at(i as f32 / TABLE_LEN as f32).abs())
            .fold(0.0, f32::max);
        assert!((peak - 1.0).abs() < 1e-3);
        // A quarter period apart, sin and cos: their squares sum to one.
        for i in 0..64 {
            let p = i as f32 / 64.0;
            let (a, b) = (table.at(p), table.at((p + 0.25) % 1.0));
            assert!((a * a + b * b - 1.0).abs() < 1e-2);
        }
    }

    #[test]
    fn the_band_pass_passes_its_band_and_damps_far_ones() {
        let rate = 48_000.0;
        let gain = |hz: f32| {
            let mut f = BandPass::default();
            let k = BandPass::coefficient(1000.0, rate);
            let mut phase = Phase::default();
            let mut peak = 0.0f32;
            for i in 0..9600 {
                let y = f.band(fast_sine(phase.advance(hz, rate)), k, 0.5);
                if i > 4800 {
                    peak = peak.max(y.abs());
                }
            }
            peak
        };
        assert!(gain(1000.0) > 5.0 * gain(50.0));
        assert!(gain(1000.0) > 3.0 * gain(8000.0));
    }
}
