//! Everything but the engines: tyre squeal (a wavering tone over band-passed noise), surface
//! rumble (low noise beating with the wheels), wind (noise that opens up with speed), and the
//! one-shots: impacts (a thud for walls, a metallic crunch between cars, a knock for props),
//! the countdown's beeps, the finish chime and menu clicks.
//! May import: audio::{dsp, space}.

use crate::audio::dsp::{fast_sine, lerp, BandPass, Noise, OnePole, Phase};
use crate::audio::space::Spatial;

/// Tyre squeal of one car.
#[derive(Clone, Debug)]
pub struct Squeal {
    tone: Phase,
    overtone: Phase,
    wobble: Phase,
    noise: Noise,
    band: BandPass,
    level: f32,
    pitch: f32,
}

impl Squeal {
    /// A silent squeal; `seed` keeps voices' noise apart.
    pub fn new(seed: u32) -> Squeal {
        Squeal {
            tone: Phase::default(),
            overtone: Phase::default(),
            wobble: Phase::default(),
            noise: Noise::new(seed),
            band: BandPass::default(),
            level: 0.0,
            pitch: 800.0,
        }
    }

    /// Adds the squeal at `level` (0..=1) and `pitch` (Hz) to `out`.
    pub fn render(&mut self, level: f32, pitch: f32, out: &mut [f32], rate: f32) {
        if level <= 0.0 && self.level < 1e-4 {
            self.level = 0.0;
            return;
        }
        let n = out.len().max(1) as f32;
        let (from, to) = (self.level, lerp(self.level, level, 0.3));
        let (pitch_from, pitch_to) = (self.pitch, lerp(self.pitch, pitch, 0.2));
        self.level = to;
        self.pitch = pitch_to;
        let k = BandPass::coefficient(pitch_to * 1.3, rate);
        for (i, s) in out.iter_mut().enumerate() {
            let t = (i as f32 + 1.0) / n;
            let hz = lerp(pitch_from, pitch_to, t) * (1.0 + 0.03 * fast_sine(self.wobble.advance(7.0, rate)));
            let tone = fast_sine(self.tone.advance(hz, rate)) + 0.4 * fast_sine(self.overtone.advance(hz * 1.51, rate));
            let hiss = self.band.band(self.noise.sample(), k, 0.6);
            *s += (0.35 * tone + 0.5 * hiss) * lerp(from, to, t);
        }
    }
}

/// Rumble of wheels on a rough surface (grass, sand, gravel).
#[derive(Clone, Debug)]
pub struct Rumble {
    noise: Noise,
    low: OnePole,
    lower: OnePole,
    beat: Phase,
    level: f32,
}

impl Rumble {
    /// A silent rumble.
    pub fn new(seed: u32) -> Rumble {
        Rumble {
            noise: Noise::new(seed),
            low: OnePole::default(),
            lower: OnePole::default(),
            beat: Phase::default(),
            level: 0.0,
        }
    }

    /// Adds the rumble at `level` (0..=1), beating at `beat_hz`, to `out`.
    pub fn render(&mut self, level: f32, beat_hz: f32, out: &mut [f32], rate: f32) {
        if level <= 0.0 && self.level < 1e-4 {
            self.level = 0.0;
            return;
        }
        let n = out.len().max(1) as f32;
        let (from, to) = (self.level, lerp(self.level, level, 0.2));
        self.level = to;
        let k = OnePole::coefficient(180.0, rate);
        for (i, s) in out.iter_mut().enumerate() {
            let t = (i as f32 + 1.0) / n;
            let x = self.lower.low(self.low.low(self.noise.sample(), k), k);
            let beat = 0.6 + 0.4 * fast_sine(self.beat.advance(beat_hz, rate));
            *s += 4.0 * x * beat * lerp(from, to, t);
        }
    }
}

/// Wind past the listener's car, in both ears (decorrelated).
#[derive(Clone, Debug)]
pub struct Wind {
    noise: [Noise; 2],
    band: [BandPass; 2],
    level: f32,
}

impl Default for Wind {
    fn default() -> Wind {
        Wind {
            noise: [Noise::new(0xa11), Noise::new(0xb22)],
            band: [BandPass::default(), BandPass::default()],
            level: 0.0,
        }
    }
}

impl Wind {
    /// Adds wind at `level` (0..=1; it also opens the band) to interleaved stereo `out`.
    pub fn render(&mut self, level: f32, out: &mut [f32], rate: f32) {
        if level <= 0.0 && self.level < 1e-4 {
            self.level = 0.0;
            return;
        }
        let frames = (out.len() / 2).max(1) as f32;
        let (from, to) = (self.level, lerp(self.level, level, 0.1));
        self.level = to;
        let k = BandPass::coefficient(250.0 + 1500.0 * to, rate);
        for (i, frame) in out.chunks_exact_mut(2).enumerate() {
            let gain = lerp(from, to, (i as f32 + 1.0) / frames) * 0.5;
            for (ear, s) in frame.iter_mut().enumerate() {
                *s += self.band[ear].band(self.noise[ear].sample(), k, 1.2) * gain;
            }
        }
    }
}

/// What an impact hit.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ImpactKind {
    /// Another car: metal on metal.
    Car,
    /// A wall, barrier or the ground: a heavy thud.
    Wall,
    /// A movable prop: a lighter knock.
    Prop,
}

/// A sound played once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum OneShotKind {
    /// A collision, `strength` 0..=1.
    Impact {
        /// What was hit.
        kind: ImpactKind,
        /// How hard, 0..=1.
        strength: f32,
    },
    /// A countdown beep; `go` is the higher, longer one at the green light.
    Beep {
        /// The start itself.
        go: bool,
    },
    /// The followed car crossed the finish line for the last time.
    Finish,
    /// A menu click.
    Click,
}

/// A one-shot sound playing.
#[derive(Clone, Debug)]
pub struct OneShot {
    kind: OneShotKind,
    spatial: Spatial,
    age: u32,
    length: u32,
    noise: Noise,
    band: BandPass,
    low: OnePole,
    tones: [Phase; 3],
}

impl OneShot {
    /// A one-shot of `kind` heard as `spatial`, at `rate` samples a second.
    pub fn new(kind: OneShotKind, spatial: Spatial, seed: u32, rate: f32) -> OneShot {
        let seconds = match kind {
            OneShotKind::Impact { .. } => 0.6,
            OneShotKind::Beep { go: false } => 0.22,
            OneShotKind::Beep { go: true } => 0.6,
            OneShotKind::Finish => 1.6,
            OneShotKind::Click => 0.04,
        };
        OneShot {
            kind,
            spatial,
            age: 0,
            length: (seconds * rate) as u32,
            noise: Noise::new(seed),
            band: BandPass::default(),
            low: OnePole::default(),
            tones: [Phase::default(); 3],
        }
    }

    /// Whether it has played out.
    pub fn done(&self) -> bool {
        self.age >= self.length
    }

    /// Adds the next `out.len() / 2` frames to interleaved stereo `out`, times `gain`.
    pub fn render(&mut self, out: &mut [f32], gain: f32, rate: f32) {
        for frame in out.chunks_exact_mut(2) {
            if self.done() {
                return;
            }
            let t = self.age as f32 / rate;
            let x = self.sample(t, rate) * gain;
            frame[0] += x * self.spatial.left;
            frame[1] += x * self.spatial.right;
            self.age += 1;
        }
    }

    fn sample(&mut self, t: f32, rate: f32) -> f32 {
        let doppler = self.spatial.doppler;
        let mut tone = |i: usize, hz: f32| fast_sine(self.tones[i].advance(hz * doppler, rate));
        match self.kind {
            OneShotKind::Impact { kind, strength } => {
                let level = 0.3 + 1.2 * strength;
                match kind {
                    ImpactKind::Wall => {
                        let thud = tone(0, 70.0 - 30.0 * t) * (-t / 0.09).exp();
                        let k = OnePole::coefficient(1400.0, rate);
                        let crunch = self.low.low(self.noise.sample(), k) * (-t / 0.05).exp() * 2.0;
                        (thud + crunch) * level
                    }
                    ImpactKind::Car => {
                        let ring = 0.5 * tone(0, 420.0) + 0.35 * tone(1, 1130.0) + 0.25 * tone(2, 2650.0);
                        let k = BandPass::coefficient(1800.0, rate);
                        let crunch = self.band.band(self.noise.sample(), k, 0.8) * (-t / 0.04).exp() * 1.5;
                        (ring * (-t / 0.12).exp() + crunch) * level
                    }
                    ImpactKind::Prop => {
                        let knock = tone(0, 240.0) * (-t / 0.05).exp();
                        let k = BandPass::coefficient(2500.0, rate);
                        let tick = self.band.band(self.noise.sample(), k, 1.0) * (-t / 0.02).exp();
                        (knock + tick) * level * 0.7
                    }
                }
            }
            OneShotKind::Beep { go } => {
                let (hz, len) = if go { (880.0, 0.6) } else { (440.0, 0.22) };
                let envelope = (t / 0.005).min(1.0) * ((len - t) / 0.02).clamp(0.0, 1.0);
                0.35 * tone(0, hz) * envelope
            }
            OneShotKind::Finish => {
                // Three notes of a major chord, one after another, ringing on.
                let note = |start: f32| if t >= start { (-(t - start) / 0.45).exp() } else { 0.0 };
                0.25 * (tone(0, 523.25) * note(0.0) + tone(1, 659.25) * note(0.18) + tone(2, 783.99) * note(0.36))
            }
            OneShotKind::Click => {
                let envelope = (-t / 0.006).exp();
                0.3 * (tone(0, 1800.0) + 0.5 * self.noise.sample()) * envelope
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn energy(shot: &mut OneShot, frames: usize) -> f32 {
        let mut out = vec![0.0; frames * 2];
        shot.render(&mut out, 1.0, 48_000.0);
        out.iter().map(|s| s * s).sum()
    }

    #[test]
    fn an_impact_decays_and_ends() {
        let mut shot = OneShot::new(
            OneShotKind::Impact {
                kind: ImpactKind::Wall,
                strength: 1.0,
            },
            Spatial::centred(1.0),
            3,
            48_000.0,
        );
        let first = energy(&mut shot, 2400);
        energy(&mut shot, 9600);
        let later = energy(&mut shot, 2400);
        assert!(first > 10.0 * later, "the first 50 ms {first}, 250 ms on {later}");
        energy(&mut shot, 48_000);
        assert!(shot.done());
        assert_eq!(energy(&mut shot, 100), 0.0);
    }

    #[test]
    fn squeal_and_rumble_are_silent_at_level_zero() {
        let mut out = vec![0.0; 256];
        Squeal::new(1).render(0.0, 900.0, &mut out, 48_000.0);
        Rumble::new(1).render(0.0, 20.0, &mut out, 48_000.0);
        Wind::default().render(0.0, &mut out, 48_000.0);
        assert!(out.iter().all(|s| *s == 0.0));
        let mut squeal = Squeal::new(1);
        for _ in 0..20 {
            squeal.render(1.0, 900.0, &mut out, 48_000.0);
        }
        assert!(out.iter().any(|s| s.abs() > 0.05));
    }
}
