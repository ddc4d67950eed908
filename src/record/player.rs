//! Watching a replay: [`Player`] holds a snapshot every [`KEYFRAME_TICKS`] and the recorded
//! frames, so a viewer seeks to any tick by restoring the keyframe at or before it and
//! stepping the rest (at most 10 s of race). The keyframes come from the file (format 3: each
//! is restored once on opening, so a damaged one is refused then, not mid-seek), or, for a
//! version 1 or 2 file, from one re-simulation when it opens. They are kept compressed, as the
//! file has them, and unpacked one at a time when a seek needs one, so what a player holds is
//! about the file's size, not the race's states (issue 41, item 6: it kept every keyframe
//! unpacked); opening unpacks at most [`MAX_UNPACKED`] bytes of them in all.
//!
//! A file's keyframes are what the file says: a viewer shows them as they are, while `replay
//! verify` re-simulates and compares every one of them byte for byte with the true state, and
//! `replay hash --tick` never uses them.
//! May import: record::replay, sim, assets.

use crate::assets::Assets;
use crate::record::replay::{pack_keyframe, parse, race_of, unpack_keyframe, Frames, ReplayError, ReplayHeader};
use crate::sim::input::FrameInputs;
use crate::sim::Sim;

pub use crate::record::replay::KEYFRAME_TICKS;

/// The most bytes a replay's keyframes may unpack to in all (each is checked once on opening,
/// one at a time): a file of many small keyframes that each unpack to the 16 MiB cap is
/// refused, not worked through for minutes.
pub const MAX_UNPACKED: usize = 512 * 1024 * 1024;

/// A replay opened for watching.
pub struct Player {
    header: ReplayHeader,
    setup: crate::sim::RaceSetup,
    frames: Vec<FrameInputs>,
    /// `keyframes[k]` is the snapshot at tick `k * KEYFRAME_TICKS`, packed (`pack_keyframe`).
    keyframes: Vec<Vec<u8>>,
    /// The race at tick 0: what a seek restores keyframes like (`Sim::restore_like`), so the
    /// setup is built and checked once, not on every seek.
    start: Sim,
}

impl Player {
    /// Parses the file, builds its race from `assets`, and takes its keyframes (or, from an
    /// older file, re-simulates it once for them).
    pub fn open(bytes: &[u8], assets: &Assets) -> Result<Player, ReplayError> {
        let body = parse(bytes)?;
        let (setup, mut sim) = race_of(&body, assets)?;
        let frames: Vec<FrameInputs> = Frames::of(&body).collect();
        let first = sim.snapshot();
        let start = sim.restore_like(&first).map_err(|e| ReplayError::Body(e.to_string()))?;
        let mut keyframes = vec![pack_keyframe(&first)];
        if body.keyframes.is_empty() {
            for frame in &frames {
                sim.step(frame);
                if sim.tick().0.is_multiple_of(KEYFRAME_TICKS) {
                    keyframes.push(pack_keyframe(&sim.snapshot()));
                }
            }
        }
        let mut unpacked = 0usize;
        for (k, packed) in body.keyframes.iter().enumerate() {
            let tick = (k as u32 + 1) * KEYFRAME_TICKS;
            let damaged = |why: String| ReplayError::Body(format!("keyframe of tick {tick}: {why}"));
            let snapshot = unpack_keyframe(packed).ok_or_else(|| damaged("does not decompress".into()))?;
            unpacked += snapshot.len();
            if unpacked > MAX_UNPACKED {
                return Err(damaged(format!(
                    "the keyframes unpack to more than {} MiB in all",
                    MAX_UNPACKED >> 20
                )));
            }
            match start.restore_like(&snapshot) {
                Ok(s) if s.tick().0 == tick => keyframes.push(packed.clone()),
                Ok(s) => return Err(damaged(format!("it holds tick {}", s.tick().0))),
                Err(e) => return Err(damaged(e.to_string())),
            }
        }
        Ok(Player {
            header: body.header,
            setup,
            frames,
            keyframes,
            start,
        })
    }

    /// The replay's header.
    pub fn header(&self) -> &ReplayHeader {
        &self.header
    }

    /// The race's setup.
    pub fn setup(&self) -> &crate::sim::RaceSetup {
        &self.setup
    }

    /// Bytes of keyframes held (packed, as in the file).
    #[doc(hidden)]
    pub fn keyframe_bytes(&self) -> usize {
        self.keyframes.iter().map(Vec::len).sum()
    }

    /// Ticks recorded (the last tick one can seek to).
    pub fn ticks(&self) -> u32 {
        self.frames.len() as u32
    }

    /// The race at `tick` (clamped to the last): the keyframe at or before it, stepped on.
    pub fn seek(&self, tick: u32) -> Result<Sim, ReplayError> {
        let tick = tick.min(self.ticks());
        let k = ((tick / KEYFRAME_TICKS) as usize).min(self.keyframes.len() - 1);
        let snapshot = unpack_keyframe(&self.keyframes[k])
            .ok_or_else(|| ReplayError::Body(format!("keyframe {k} does not decompress")))?;
        let mut sim = self
            .start
            .restore_like(&snapshot)
            .map_err(|e| ReplayError::Body(e.to_string()))?;
        while sim.tick().0 < tick {
            self.step(&mut sim);
        }
        Ok(sim)
    }

    /// Steps `sim` (a state of this replay) one recorded tick on; false at the end.
    pub fn step(&self, sim: &mut Sim) -> bool {
        match self.frames.get(sim.tick().0 as usize) {
            Some(frame) => {
                sim.step(frame);
                true
            }
            None => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::record::replay::{sim_at, Recorder};
    use crate::sim::input::PlayerInput;
    use crate::sim::race_control::StartRules;
    use crate::sim::setup::SetupDesc;

    #[test]
    fn seeking_anywhere_gives_the_state_a_straight_run_reaches() {
        let assets = Assets::embedded().unwrap();
        let desc = SetupDesc {
            track: "arena".into(),
            laps: 1,
            cars: vec![("coupe".into(), false), ("hatch".into(), true)],
            start: StartRules::STANDING,
        };
        let setup = assets.setup_of(&desc).unwrap();
        let mut sim = Sim::new(&setup).unwrap();
        let mut rec = Recorder::new(assets.race_fingerprint(&desc), desc, 60);
        let mut hashes = vec![sim.state_hash()];
        for t in 0..1500 {
            let frame = FrameInputs {
                inputs: vec![PlayerInput::pattern(3, 0, t), PlayerInput::default()],
                retire: 0,
            };
            sim.step(&frame);
            rec.record(&frame, &sim);
            hashes.push(sim.state_hash());
        }
        let bytes = rec.finish();
        let player = Player::open(&bytes, &assets).unwrap();
        assert_eq!(player.ticks(), 1500);
        // Backward and forward, on keyframes and between them, and past the end (clamped).
        for tick in [1499, 0, 600, 599, 601, 1200, 37, 1500, 9999] {
            let at = player.seek(tick).unwrap();
            let want = tick.min(1500);
            assert_eq!(at.tick().0, want);
            assert_eq!(at.state_hash(), hashes[want as usize], "tick {tick}");
        }
        assert_eq!(sim_at(&bytes, &assets, 777).unwrap().state_hash(), hashes[777]);
        let mut end = player.seek(1500).unwrap();
        assert!(!player.step(&mut end));
        // Issue 41, item 6: it held every keyframe unpacked (three snapshots here); now it
        // holds them as the file does, compressed, and unpacks one when a seek needs it.
        let unpacked: usize = [0, 600, 1200]
            .iter()
            .map(|t| player.seek(*t).unwrap().snapshot().len())
            .sum();
        assert!(
            player.keyframe_bytes() < unpacked / 2,
            "it holds {} bytes of keyframes for {unpacked} unpacked",
            player.keyframe_bytes(),
        );
    }
}
