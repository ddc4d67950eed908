//! Race control: everything that holds a car still by the rules rather than by physics. The
//! start procedure (a countdown agreed in the setup, cars held on the grid with the engine free
//! to rev, a jump start held back for a penalty), and respawns (a held button puts a car back
//! at the last gate it passed, then holds it for the stated time cost).
//!
//! All of it is decided from ticks and confirmed inputs, so every peer holds, penalises and
//! respawns the same cars at the same ticks. The record of it (`CarControl`) is sim state:
//! snapshotted, and hashed once any car has one (races that never use race control hash as
//! they always did).
//! May import: serde, sim::{input, time, validate}.

use serde::{Deserialize, Serialize};

use crate::sim::input::{PlayerInput, BUTTON_RESPAWN};
use crate::sim::time::TICK_HZ;
use crate::sim::validate::SpecError;

/// Longest countdown or penalty a setup may ask for (ticks): 10 s.
pub const MAX_RULE_TICKS: u16 = 10 * TICK_HZ as u16;
/// How long the respawn button must be held before the car is moved (ticks): 0.5 s, so a
/// brushed key does nothing.
pub const RESPAWN_HOLD_TICKS: u16 = TICK_HZ as u16 / 2;
/// How long a respawned car is held where it was put (ticks): 1.5 s, the time a respawn costs
/// on top of the hold.
pub const RESPAWN_COST_TICKS: u16 = TICK_HZ as u16 * 3 / 2;
/// Throttle above this with the brake below it before GO is a jump start: a driver may rev the
/// engine on the grid only with the brake held (`throttle + brake`), as a two-foot launch.
pub const JUMP_START_PEDAL: u8 = 128;

/// How a race starts: part of the setup, the same on every peer.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct StartRules {
    /// Ticks from tick 0 to GO; 0 starts the race at once (no countdown).
    pub countdown_ticks: u16,
    /// Extra ticks a car that jump-started is held after GO.
    pub jump_start_penalty_ticks: u16,
}

impl StartRules {
    /// No countdown: cars drive from tick 0 (tests, benchmarks and races recorded before the
    /// start procedure existed).
    pub const NONE: StartRules = StartRules {
        countdown_ticks: 0,
        jump_start_penalty_ticks: 0,
    };

    /// The standing start every played race uses: three red lights a second apart, then GO;
    /// a jump start is held back 3 s.
    pub const STANDING: StartRules = StartRules {
        countdown_ticks: 3 * TICK_HZ as u16,
        jump_start_penalty_ticks: 3 * TICK_HZ as u16,
    };

    /// A standing start with a countdown of `seconds` (0: none); the jump-start penalty is the
    /// standard one whenever there is a countdown.
    pub fn countdown_seconds(seconds: u8) -> StartRules {
        if seconds == 0 {
            return StartRules::NONE;
        }
        StartRules {
            countdown_ticks: u16::from(seconds).saturating_mul(TICK_HZ as u16),
            ..StartRules::STANDING
        }
    }

    /// Checks the rules' bounds.
    #[doc(hidden)]
    pub fn validate(&self) -> Result<(), SpecError> {
        if self.countdown_ticks > MAX_RULE_TICKS {
            return Err(SpecError::new(
                "start.countdown_ticks",
                format!("must be at most {MAX_RULE_TICKS} (10 s)"),
            ));
        }
        if self.jump_start_penalty_ticks > MAX_RULE_TICKS {
            return Err(SpecError::new(
                "start.jump_start_penalty_ticks",
                format!("must be at most {MAX_RULE_TICKS} (10 s)"),
            ));
        }
        Ok(())
    }

    /// The tick of GO.
    pub fn go_tick(&self) -> u32 {
        u32::from(self.countdown_ticks)
    }

    /// The start lights at `tick`: how many of the three red lights are lit (3, 2, 1 counting
    /// down to GO), or 0 from GO on. A countdown of N ticks lights all three at tick 0 and puts
    /// one out every N/3 ticks.
    pub fn lights_at(&self, tick: u32) -> u8 {
        let n = u32::from(self.countdown_ticks);
        if tick >= n {
            return 0;
        }
        // ceil(3 * remaining / n), in 1..=3.
        (((n - tick) * 3).div_ceil(n)).clamp(1, 3) as u8
    }

    /// Whether an input given before GO is a jump start.
    #[doc(hidden)]
    pub fn is_jump_start(input: &PlayerInput) -> bool {
        input.throttle > JUMP_START_PEDAL && input.brake < JUMP_START_PEDAL
    }
}

/// Where a respawn puts a car back: the last gate it passed.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Anchor {
    /// Nothing passed yet: its own grid slot.
    #[default]
    Grid,
    /// Checkpoint `i`.
    Checkpoint(u8),
    /// The finish line (a lap was just completed).
    Finish,
}

/// Why a car was last held.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum HoldReason {
    /// The start countdown.
    #[default]
    Start,
    /// A jump start's penalty.
    JumpStart,
    /// A respawn's cost.
    Respawn,
}

/// One car's race-control record.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CarControl {
    /// The car is held (brakes on, drive open) while the tick is below this.
    pub held_until: u32,
    /// Whether the car jump-started.
    pub jump_start: bool,
    /// Consecutive ticks the respawn button has been held.
    pub respawn_held: u16,
    /// Respawns so far.
    pub respawns: u16,
    /// Ticks of holding the rules imposed beyond the countdown (jump start, respawns).
    pub penalty_ticks: u32,
    /// Where a respawn would put the car.
    pub anchor: Anchor,
    /// Why the car was last held.
    pub reason: HoldReason,
}

impl CarControl {
    /// The record every car starts a race with.
    #[doc(hidden)]
    pub fn at_start(rules: &StartRules) -> CarControl {
        CarControl {
            held_until: rules.go_tick(),
            ..CarControl::default()
        }
    }

    /// Whether nothing but the anchor differs from a race without race control (no countdown,
    /// no penalty, no respawn, the button up).
    pub fn is_idle(&self) -> bool {
        CarControl {
            anchor: Anchor::Grid,
            ..*self
        } == CarControl::default()
    }

    /// Whether the car is held at `tick`.
    pub fn held(&self, tick: u32) -> bool {
        tick < self.held_until
    }

    /// Counts the respawn button; true on the tick the hold is complete (once per press).
    #[doc(hidden)]
    pub fn count_respawn(&mut self, input: &PlayerInput) -> bool {
        if input.pressed(BUTTON_RESPAWN) {
            self.respawn_held = self.respawn_held.saturating_add(1);
        } else {
            self.respawn_held = 0;
        }
        self.respawn_held == RESPAWN_HOLD_TICKS
    }

    /// Holds the car `ticks` more from `tick` (or past its current hold) and books the time.
    #[doc(hidden)]
    pub fn penalise(&mut self, tick: u32, ticks: u16, reason: HoldReason) {
        self.reason = reason;
        let from = self.held_until.max(tick);
        self.held_until = from.saturating_add(u32::from(ticks));
        self.penalty_ticks = self.penalty_ticks.saturating_add(u32::from(ticks));
    }
}

/// What a held car's controls become: the driver's throttle and steering (the engine revs,
/// the wheels turn) with both brakes on; the drive is opened by the car itself.
pub fn held_input(input: PlayerInput) -> PlayerInput {
    PlayerInput {
        brake: 255,
        buttons: input.buttons | crate::sim::input::BUTTON_HANDBRAKE,
        ..input
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_lights_count_down_three_two_one_then_go() {
        let r = StartRules::STANDING;
        assert_eq!(r.lights_at(0), 3);
        assert_eq!(r.lights_at(59), 3);
        assert_eq!(r.lights_at(60), 2);
        assert_eq!(r.lights_at(120), 1);
        assert_eq!(r.lights_at(179), 1);
        assert_eq!(r.lights_at(180), 0);
        assert_eq!(StartRules::NONE.lights_at(0), 0);
    }

    #[test]
    fn revving_on_the_brake_is_allowed_throttle_alone_is_a_jump_start() {
        let rev = PlayerInput {
            throttle: 255,
            brake: 255,
            ..PlayerInput::default()
        };
        let go = PlayerInput { brake: 0, ..rev };
        assert!(!StartRules::is_jump_start(&rev));
        assert!(StartRules::is_jump_start(&go));
        assert!(!StartRules::is_jump_start(&PlayerInput::default()));
    }

    #[test]
    fn a_respawn_needs_the_button_held_and_fires_once() {
        let mut c = CarControl::default();
        let down = PlayerInput {
            buttons: BUTTON_RESPAWN,
            ..PlayerInput::default()
        };
        let fired: Vec<bool> = (0..RESPAWN_HOLD_TICKS * 2).map(|_| c.count_respawn(&down)).collect();
        assert_eq!(fired.iter().filter(|f| **f).count(), 1);
        assert!(fired[RESPAWN_HOLD_TICKS as usize - 1]);
        assert!(!c.count_respawn(&PlayerInput::default()));
        assert_eq!(c.respawn_held, 0);
    }

    #[test]
    fn rules_out_of_bounds_are_refused() {
        let long = StartRules {
            countdown_ticks: MAX_RULE_TICKS + 1,
            ..StartRules::NONE
        };
        assert!(long.validate().is_err());
        assert!(StartRules::STANDING.validate().is_ok());
    }

    #[test]
    fn penalties_add_to_the_hold_and_the_books() {
        let mut c = CarControl::at_start(&StartRules::STANDING);
        c.penalise(10, 180, HoldReason::JumpStart);
        assert_eq!(c.held_until, 360);
        c.penalise(1000, 90, HoldReason::Respawn);
        assert_eq!(c.held_until, 1090);
        assert_eq!(c.penalty_ticks, 270);
    }
}
