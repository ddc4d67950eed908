//! The engine's voice: a wavetable of the exhaust note's harmonics read at half the firing
//! frequency (cylinders x rpm / 120), so the firing frequency is its strongest component and the
//! half orders under it are the burble of uneven firing; a dark and a bright table crossfaded
//! by load; combustion noise pulsed at each firing; the rev limiter's fuel cut; a dip on an
//! upshift and a blip on a downshift.
//! May import: audio::dsp, sim::vehicle::spec.

use crate::audio::dsp::{lerp, Noise, OnePole, Phase, Wavetable};
use crate::sim::vehicle::spec::Timbre;

/// Harmonics in a table (of half the firing frequency: 12 firing orders).
const HARMONICS: usize = 24;

/// How the engine runs at one control update.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EngineTarget {
    /// Firing frequency (Hz): cylinders x rpm / 120.
    pub firing_hz: f32,
    /// Load 0..=1 (the throttle).
    pub load: f32,
    /// Engine speed within its working range, 0 (idle) ..= 1 (redline).
    pub rpm_share: f32,
    /// At the rev limiter with the throttle open: the fuel is cut in bursts.
    pub limiter: bool,
}

/// The wavetables of every timbre, built once and shared by every voice.
#[derive(Debug)]
pub struct EngineTables {
    /// (dark, bright) per timbre, in [`timbre_index`] order.
    tables: Vec<(Wavetable, Wavetable)>,
}

/// The index of a timbre in [`EngineTables`].
fn timbre_index(timbre: Timbre) -> usize {
    match timbre {
        Timbre::Inline => 0,
        Timbre::V => 1,
        Timbre::Boxer => 2,
        Timbre::Single => 3,
    }
}

/// The amplitude of harmonic `n` (1-based, of half the firing frequency) of a timbre.
fn amplitude(timbre: Timbre, n: usize, bright: bool) -> f32 {
    let order = n as f32 / 2.0;
    let tilt: f32 = if bright { 0.9 } else { 1.6 };
    if n.is_multiple_of(2) {
        // A firing order: the firing frequency itself (order 1) is always the strongest.
        match timbre {
            Timbre::Inline => 1.0 / order.powf(tilt),
            Timbre::V => 1.0 / order.powf(tilt + 0.15),
            Timbre::Boxer => {
                let odd = (n / 2) % 2 == 1;
                (if odd { 1.0 } else { 0.45 }) / order.powf(tilt)
            }
            Timbre::Single => 1.0 / order.powf(tilt * 0.6),
        }
    } else {
        // A half order: uneven firing.
        let step = ((n - 1) / 2) as i32;
        match timbre {
            Timbre::Inline => 0.03 / order,
            Timbre::V => 0.38 * 0.72f32.powi(step),
            Timbre::Boxer => 0.12 * 0.7f32.powi(step),
            Timbre::Single => 0.05 / order,
        }
    }
}

impl EngineTables {
    /// Builds every timbre's tables (about 64 KiB; a few milliseconds).
    pub fn new() -> EngineTables {
        let tables = [Timbre::Inline, Timbre::V, Timbre::Boxer, Timbre::Single]
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let table = |bright| {
                    let a: Vec<f32> = (1..=HARMONICS).map(|n| amplitude(*t, n, bright)).collect();
                    Wavetable::harmonics(&a, 0x5eed + i as u32)
                };
                (table(false), table(true))
            })
            .collect();
        EngineTables { tables }
    }
}

impl Default for EngineTables {
    fn default() -> EngineTables {
        EngineTables::new()
    }
}

/// One car's engine.
#[derive(Clone, Debug)]
pub struct EngineVoice {
    timbre: usize,
    phase: Phase,
    noise: Noise,
    noise_filter: OnePole,
    /// The parameters reached so far (they glide toward each update's target).
    now: EngineTarget,
    limiter_phase: Phase,
    gate: f32,
    /// 1 at a gear change, decaying; the sign says up (dip) or down (blip).
    shift: f32,
    shift_up: bool,
}

/// How fast the voice's parameters glide to a new target (time constant, s).
const GLIDE_S: f32 = 0.03;
/// The rev limiter's cut rate (Hz).
const LIMITER_HZ: f32 = 14.0;
/// How long a gear change is heard (time constant, s).
const SHIFT_S: f32 = 0.07;

impl EngineVoice {
    /// A silent engine of `timbre`; `seed` keeps voices' noise apart.
    pub fn new(timbre: Timbre, seed: u32) -> EngineVoice {
        EngineVoice {
            timbre: timbre_index(timbre),
            phase: Phase::default(),
            noise: Noise::new(seed),
            noise_filter: OnePole::default(),
            now: EngineTarget::default(),
            limiter_phase: Phase::default(),
            gate: 1.0,
            shift: 0.0,
            shift_up: true,
        }
    }

    /// A gear change: a dip in the note on the way up, a blip on the way down.
    pub fn shift(&mut self, up: bool) {
        self.shift = 1.0;
        self.shift_up = up;
    }

    /// Adds `out.len()` samples of the engine running toward `target` (its pitch scaled by
    /// `doppler`) to `out`, at `rate` samples a second.
    pub fn render(&mut self, tables: &EngineTables, target: &EngineTarget, doppler: f32, out: &mut [f32], rate: f32) {
        let n = out.len().max(1) as f32;
        let glide = 1.0 - (-n / (rate * GLIDE_S)).exp();
        let from = self.now;
        let to = EngineTarget {
            firing_hz: lerp(from.firing_hz, target.firing_hz * doppler, glide),
            load: lerp(from.load, target.load, glide),
            rpm_share: lerp(from.rpm_share, target.rpm_share, glide),
            limiter: target.limiter,
        };
        self.now = to;
        let (dark, bright) = &tables.tables[self.timbre];
        let noise_k = OnePole::coefficient(900.0 + 2500.0 * to.load, rate);
        let shift_decay = (-1.0 / (rate * SHIFT_S)).exp();
        for (i, sample) in out.iter_mut().enumerate() {
            let t = (i as f32 + 1.0) / n;
            let hz = lerp(from.firing_hz, to.firing_hz, t);
            let load = lerp(from.load, to.load, t);
            let share = lerp(from.rpm_share, to.rpm_share, t);
            // The table holds two firings (half orders included).
            let p = self.phase.advance(0.5 * hz, rate);
            let mut brightness = (0.65 * load + 0.35 * share).clamp(0.0, 1.0);
            let mut level = (0.45 + 0.55 * load) * (0.75 + 0.25 * share);
            if self.shift > 1e-4 {
                if self.shift_up {
                    level *= 1.0 - 0.55 * self.shift;
                } else {
                    level *= 1.0 + 0.25 * self.shift;
                    brightness = (brightness + 0.5 * self.shift).min(1.0);
                }
                self.shift *= shift_decay;
            }
            let cut = to.limiter && self.limiter_phase.advance(LIMITER_HZ, rate) < 0.5;
            self.gate += ((if cut { 0.2 } else { 1.0 }) - self.gate) * 0.004;
            let tone = lerp(dark.at(p), bright.at(p), brightness);
            // Combustion noise: a burst at each firing, fading over the firing period.
            let firing = (2.0 * p).fract();
            let pulse = (1.0 - firing) * (1.0 - firing);
            let hiss = self.noise_filter.low(self.noise.sample(), noise_k) * pulse * (0.25 + 0.6 * load);
            *sample += (tone + hiss) * level * self.gate;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_firing_order_is_the_strongest_harmonic_of_every_timbre() {
        for timbre in [Timbre::Inline, Timbre::V, Timbre::Boxer, Timbre::Single] {
            for bright in [false, true] {
                let fundamental = amplitude(timbre, 2, bright);
                for n in (1..=HARMONICS).filter(|n| *n != 2) {
                    assert!(amplitude(timbre, n, bright) < fundamental, "{timbre:?} {n} {bright}");
                }
            }
        }
    }

    #[test]
    fn load_makes_the_engine_louder() {
        let tables = EngineTables::new();
        let rms = |load: f32| {
            let mut voice = EngineVoice::new(Timbre::Inline, 1);
            let target = EngineTarget {
                firing_hz: 150.0,
                load,
                rpm_share: 0.5,
                limiter: false,
            };
            let mut out = vec![0.0; 4800];
            for block in out.chunks_mut(64) {
                voice.render(&tables, &target, 1.0, block, 48_000.0);
            }
            let tail = &out[2400..];
            (tail.iter().map(|s| s * s).sum::<f32>() / tail.len() as f32).sqrt()
        };
        let (idle, full) = (rms(0.0), rms(1.0));
        assert!(idle > 0.05, "idle {idle}");
        assert!(full > 1.6 * idle, "full {full} idle {idle}");
    }
}
