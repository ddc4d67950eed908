//! The predicted sim of rollback (issue 42): what a peer shows, ahead of what the host has
//! confirmed. It is the confirmed sim forked ([`Sim::fork`]) and stepped on with this peer's own
//! real inputs and, for every other slot, its last confirmed input. Each confirmed frame is
//! compared with the one predicted for its tick; while they agree the prediction stands (it is
//! bit for bit what the confirmed sim will compute), and at the first that differs the next
//! view forks the confirmed sim again and re-steps the ticks ahead of it (a rollback). The
//! predicted sim never sends, hashes, records or decides anything: the confirmed sim alone does.
//! May import: sim.

use std::collections::BTreeMap;

use crate::sim::input::{FrameInputs, PlayerInput};
use crate::sim::time::Tick;
use crate::sim::Sim;

/// How far ahead of the confirmed tick a peer may predict by default: 12 ticks, 200 ms (past it
/// the view waits, as lockstep's does).
pub const DEFAULT_MAX_AHEAD: u32 = 12;

/// What prediction cost so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PredictStats {
    /// Predictions thrown away because a confirmed frame differed from the predicted one.
    pub rollbacks: u64,
    /// Ticks stepped in the predicted sim (first predictions and re-steps after rollbacks).
    pub predicted_ticks: u64,
    /// Of `predicted_ticks`, those stepped again after a rollback.
    pub resimulated_ticks: u64,
    /// Confirmed frames that matched their prediction.
    pub confirmed_as_predicted: u64,
}

/// The predicted sim and the frames it was stepped with.
pub struct Predictor {
    predicted: Option<Sim>,
    /// The frame each predicted tick was stepped with (tick -> frame), past the confirmed one.
    frames: BTreeMap<u32, FrameInputs>,
    /// The last confirmed frame: the others' inputs are predicted to stay as they were.
    last_confirmed: Option<FrameInputs>,
    /// A confirmed frame differed from its prediction: the next view re-steps from the truth.
    wrong: bool,
    /// The furthest tick predicted so far: a step below it is a re-step.
    furthest: u32,
    /// The tick of the confirmed frame expected next: any other (a resync's jump, a new race
    /// from tick 0) means the confirmed state was replaced, and every prediction is void.
    next_confirmed: Option<u32>,
    max_ahead: u32,
    stats: PredictStats,
}

impl Predictor {
    /// A predictor that runs at most `max_ahead` ticks past the confirmed sim.
    pub fn new(max_ahead: u32) -> Predictor {
        Predictor {
            predicted: None,
            frames: BTreeMap::new(),
            last_confirmed: None,
            wrong: false,
            furthest: 0,
            next_confirmed: None,
            max_ahead,
            stats: PredictStats::default(),
        }
    }

    /// The confirmed sim stepped `frame` at `tick`: checked against what was predicted there.
    pub fn confirmed(&mut self, tick: Tick, frame: &FrameInputs) {
        if self.next_confirmed.is_some_and(|next| next != tick.0) {
            // Not the next frame: the confirmed state jumped (a resync) or began again.
            self.wrong = true;
            self.frames.clear();
        }
        self.next_confirmed = Some(tick.0 + 1);
        match self.frames.remove(&tick.0) {
            Some(predicted) if predicted == *frame && !self.wrong => self.stats.confirmed_as_predicted += 1,
            Some(_) => self.wrong = true,
            // Not predicted (the view had not run that far): nothing to throw away.
            None => {}
        }
        self.frames.retain(|t, _| *t > tick.0);
        self.last_confirmed = Some(frame.clone());
    }

    /// The confirmed state was replaced (a resync, a new race): every prediction is void.
    pub fn reset(&mut self) {
        self.predicted = None;
        self.frames.clear();
        self.last_confirmed = None;
        self.wrong = false;
        self.furthest = 0;
        self.next_confirmed = None;
    }

    /// The predicted sim at `target` (or at the confirmed tick plus the bound, if that is
    /// nearer): forked from `confirmed` again after a wrong prediction, or when it fell behind
    /// the confirmed sim, then stepped on with `local` for `slot` (this peer's own inputs, by
    /// tick) and the others' last confirmed inputs.
    pub fn view(
        &mut self,
        confirmed: &Sim,
        slot: Option<u8>,
        local: &dyn Fn(Tick) -> Option<PlayerInput>,
        target: Tick,
    ) -> &Sim {
        // Behind the confirmed sim, or of another race: forked again.
        let behind = self
            .predicted
            .as_ref()
            .is_none_or(|p| p.tick() < confirmed.tick() || p.fingerprint() != confirmed.fingerprint());
        if self.wrong || behind {
            if self.wrong {
                self.stats.rollbacks += 1;
            }
            self.wrong = false;
            self.frames.clear();
            self.predicted = None;
        }
        let end = target.0.min(confirmed.tick().0 + self.max_ahead);
        let slots = confirmed.setup().cars.len() as u8;
        let sim = self.predicted.get_or_insert_with(|| confirmed.fork());
        while sim.tick().0 < end {
            let tick = sim.tick();
            let mut frame = match &self.last_confirmed {
                Some(f) => FrameInputs {
                    inputs: f.inputs.clone(),
                    retire: 0,
                },
                None => FrameInputs::neutral(slots),
            };
            if let (Some(s), Some(input)) = (slot, local(tick)) {
                if let Some(own) = frame.inputs.get_mut(s as usize) {
                    *own = input;
                }
            }
            sim.step(&frame);
            self.frames.insert(tick.0, frame);
            self.stats.predicted_ticks += 1;
            if tick.0 < self.furthest {
                self.stats.resimulated_ticks += 1;
            }
        }
        self.furthest = self.furthest.max(sim.tick().0);
        sim
    }

    /// What prediction cost so far.
    pub fn stats(&self) -> PredictStats {
        self.stats
    }
}
