//! Player controls as exchanged between peers: `PlayerInput` (fixed-width integers only) and
//! `FrameInputs` (one input per player slot for one tick).
//!
//! Inputs are the targets a player asks for; the smoothing toward them happens inside the
//! simulation (`vehicle`), so every peer computes the same smoothed values.
//! May import: serde.

use serde::{Deserialize, Serialize};

/// One player's controls for one tick. All fields are fixed-width integers or flags, so an
/// input is exactly representable on every peer.
#[derive(Copy, Clone, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct PlayerInput {
    /// Steering target, -127 (full left) ..= 127 (full right). -128 is read as -127.
    pub steer: i8,
    /// Throttle target, 0..=255.
    pub throttle: u8,
    /// Foot brake target, 0..=255.
    pub brake: u8,
    /// Button flags, see the `BUTTON_*` constants.
    pub buttons: u8,
}

/// Handbrake held.
pub const BUTTON_HANDBRAKE: u8 = 1 << 0;
/// Shift up (acts on the press, not while held).
pub const BUTTON_SHIFT_UP: u8 = 1 << 1;
/// Shift down (acts on the press, not while held).
pub const BUTTON_SHIFT_DOWN: u8 = 1 << 2;
/// Righting request: push the car back on its wheels when it lies on its side or roof.
pub const BUTTON_RIGHTING: u8 = 1 << 3;
/// Automatic gearbox: the sim picks the gear (shift buttons are ignored while it is set). A
/// player's standing choice, carried in every input, so the wire and replays carry it and every
/// peer shifts alike.
pub const BUTTON_AUTO: u8 = 1 << 4;
/// Respawn request: held for `race_control::RESPAWN_HOLD_TICKS`, it puts the car back at the
/// last gate it passed (and holds it there for the respawn's time cost).
pub const BUTTON_RESPAWN: u8 = 1 << 5;
/// Stability assist: traction control and speed-sensitive steering lock, a player's standing
/// choice carried in every input like [`BUTTON_AUTO`].
pub const BUTTON_ASSIST: u8 = 1 << 6;
/// Every defined button bit; other bits are rejected by decoders and ignored by the sim.
pub const BUTTONS_ALL: u8 = BUTTON_HANDBRAKE
    | BUTTON_SHIFT_UP
    | BUTTON_SHIFT_DOWN
    | BUTTON_RIGHTING
    | BUTTON_AUTO
    | BUTTON_RESPAWN
    | BUTTON_ASSIST;

impl PlayerInput {
    /// A deterministic driving pattern from a seed (throttle, weaving steer, some braking, an
    /// upshift now and then): scripted peers, tests and benchmarks drive with it.
    #[doc(hidden)]
    pub fn pattern(seed: u64, slot: u8, tick: u32) -> PlayerInput {
        let phase = (tick / 40) as u64 ^ seed.rotate_left(slot as u32 * 7);
        let mixed = phase.wrapping_mul(0x9e37_79b9_7f4a_7c15) >> 56;
        PlayerInput {
            steer: (mixed as i32 - 128).clamp(-127, 127) as i8 / 2,
            throttle: if mixed.is_multiple_of(5) { 0 } else { 230 },
            brake: if mixed.is_multiple_of(5) { 180 } else { 0 },
            buttons: if tick % 240 == 100 { BUTTON_SHIFT_UP } else { 0 },
        }
    }

    /// Size of the wire encoding in bytes.
    pub const ENCODED_LEN: usize = 4;

    /// Steering target in -1..=1.
    pub fn steer_target(&self) -> f32 {
        self.steer.max(-127) as f32 / 127.0
    }

    /// Throttle target in 0..=1.
    pub fn throttle_target(&self) -> f32 {
        self.throttle as f32 / 255.0
    }

    /// Brake target in 0..=1.
    pub fn brake_target(&self) -> f32 {
        self.brake as f32 / 255.0
    }

    /// Whether a button flag is set.
    pub fn pressed(&self, button: u8) -> bool {
        self.buttons & button != 0
    }

    /// Sets or clears a button flag.
    pub fn set(&mut self, button: u8, on: bool) {
        if on {
            self.buttons |= button;
        } else {
            self.buttons &= !button;
        }
    }

    /// The fixed 4-byte encoding: steer, throttle, brake, buttons.
    pub fn encode(&self) -> [u8; 4] {
        [self.steer as u8, self.throttle, self.brake, self.buttons]
    }

    /// Decodes the 4-byte encoding; `None` when a reserved button bit is set.
    pub fn decode(bytes: [u8; 4]) -> Option<PlayerInput> {
        if bytes[3] & !BUTTONS_ALL != 0 {
            return None;
        }
        Some(PlayerInput {
            steer: (bytes[0] as i8).max(-127),
            throttle: bytes[1],
            brake: bytes[2],
            buttons: bytes[3],
        })
    }
}

/// The confirmed inputs of every player slot for one tick. Slots driven by bots ignore theirs.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FrameInputs {
    /// One input per player slot, in slot order. Missing slots read as the neutral input.
    pub inputs: Vec<PlayerInput>,
    /// Slots whose cars leave the race at this tick (bit i = slot i): their players are gone.
    #[serde(default)]
    pub retire: u64,
}

impl FrameInputs {
    /// A frame of `slots` neutral inputs.
    pub fn neutral(slots: u8) -> FrameInputs {
        FrameInputs {
            inputs: vec![PlayerInput::default(); slots as usize],
            retire: 0,
        }
    }

    /// The input of a slot (neutral when the frame has none for it).
    pub fn get(&self, slot: u8) -> PlayerInput {
        self.inputs.get(slot as usize).copied().unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn encoding_round_trips_every_valid_input() {
        for steer in [-128i8, -127, -1, 0, 1, 127] {
            for buttons in 0..=BUTTONS_ALL {
                let input = PlayerInput {
                    steer,
                    throttle: 200,
                    brake: 3,
                    buttons,
                };
                let decoded = PlayerInput::decode(input.encode()).unwrap();
                assert_eq!(decoded.steer, steer.max(-127));
                assert_eq!(decoded.buttons, buttons);
                assert_eq!(decoded.throttle, 200);
            }
        }
    }

    #[test]
    fn reserved_button_bits_are_rejected() {
        assert!(PlayerInput::decode([0, 0, 0, 0x80]).is_none());
    }

    #[test]
    fn targets_are_normalised() {
        let input = PlayerInput {
            steer: -128,
            throttle: 255,
            brake: 0,
            buttons: 0,
        };
        assert_eq!(input.steer_target(), -1.0);
        assert_eq!(input.throttle_target(), 1.0);
        assert_eq!(input.brake_target(), 0.0);
    }
}
