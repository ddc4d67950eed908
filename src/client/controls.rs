//! Controls: which keys do what (rebindable, saved with the settings) and how held keys and
//! gamepad axes become the quantized [`PlayerInput`] the lockstep session sends. The input is
//! a *target* (full lock, full throttle); the sim's own smoothing moves the car's steering and
//! pedals toward it, the same on every peer.
//! May import: sim::input, serde.

use serde::{Deserialize, Serialize};

use crate::sim::input::{
    PlayerInput, BUTTON_HANDBRAKE, BUTTON_RESPAWN, BUTTON_RIGHTING, BUTTON_SHIFT_DOWN, BUTTON_SHIFT_UP,
};

/// Something a key can do.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Action {
    /// Steer left.
    SteerLeft,
    /// Steer right.
    SteerRight,
    /// Accelerate.
    Throttle,
    /// Brake (and reverse, in reverse gear).
    Brake,
    /// Handbrake.
    Handbrake,
    /// One gear up.
    ShiftUp,
    /// One gear down.
    ShiftDown,
    /// Put the car back on its wheels.
    Righting,
    /// Hold to go back to the last gate passed.
    Respawn,
    /// Orbit the camera left.
    OrbitLeft,
    /// Orbit the camera right.
    OrbitRight,
    /// Follow the next car.
    NextCar,
    /// Switch between the chase camera and the TV cameras.
    Camera,
}

impl Action {
    /// Every action, in the order the settings list them.
    pub const ALL: [Action; 13] = [
        Action::SteerLeft,
        Action::SteerRight,
        Action::Throttle,
        Action::Brake,
        Action::Handbrake,
        Action::ShiftUp,
        Action::ShiftDown,
        Action::Righting,
        Action::Respawn,
        Action::OrbitLeft,
        Action::OrbitRight,
        Action::NextCar,
        Action::Camera,
    ];

    /// What the settings screen calls it.
    pub fn label(self) -> &'static str {
        match self {
            Action::SteerLeft => "Steer left",
            Action::SteerRight => "Steer right",
            Action::Throttle => "Throttle",
            Action::Brake => "Brake / reverse",
            Action::Handbrake => "Handbrake",
            Action::ShiftUp => "Gear up",
            Action::ShiftDown => "Gear down",
            Action::Righting => "Right the car",
            Action::Respawn => "Respawn (hold)",
            Action::OrbitLeft => "Camera left",
            Action::OrbitRight => "Camera right",
            Action::NextCar => "Follow next car",
            Action::Camera => "Chase / bumper / TV camera",
        }
    }
}

/// Keys per action, by the window library's key names (`KeyW`, `ArrowLeft`, `Space`, ...).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Bindings {
    /// (action, keys) pairs; an action may have several keys.
    pub keys: Vec<(Action, Vec<String>)>,
}

/// Most keys one action may have (bounds what a settings file can ask for).
pub const MAX_KEYS_PER_ACTION: usize = 4;

impl Default for Bindings {
    fn default() -> Self {
        let k = |names: &[&str]| names.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        Bindings {
            keys: vec![
                (Action::SteerLeft, k(&["ArrowLeft", "KeyA"])),
                (Action::SteerRight, k(&["ArrowRight", "KeyD"])),
                (Action::Throttle, k(&["ArrowUp", "KeyW"])),
                (Action::Brake, k(&["ArrowDown", "KeyS"])),
                (Action::Handbrake, k(&["Space"])),
                (Action::ShiftUp, k(&["ShiftLeft", "KeyE"])),
                (Action::ShiftDown, k(&["ControlLeft", "KeyQ"])),
                (Action::Righting, k(&["KeyR"])),
                (Action::Respawn, k(&["Backspace", "Enter"])),
                (Action::OrbitLeft, k(&["KeyZ"])),
                (Action::OrbitRight, k(&["KeyX"])),
                (Action::NextCar, k(&["Tab"])),
                (Action::Camera, k(&["KeyC"])),
            ],
        }
    }
}

impl Bindings {
    /// The actions a key does.
    pub fn actions_of(&self, key: &str) -> Vec<Action> {
        self.keys
            .iter()
            .filter(|(_, keys)| keys.iter().any(|k| k == key))
            .map(|(a, _)| *a)
            .collect()
    }

    /// The keys of an action.
    pub fn keys_of(&self, action: Action) -> &[String] {
        self.keys
            .iter()
            .find(|(a, _)| *a == action)
            .map_or(&[], |(_, k)| k.as_slice())
    }

    /// Makes `key` the only key of `action` (taking it from any other action).
    pub fn rebind(&mut self, action: Action, key: &str) {
        for (_, keys) in self.keys.iter_mut() {
            keys.retain(|k| k != key);
        }
        match self.keys.iter_mut().find(|(a, _)| *a == action) {
            Some((_, keys)) => *keys = vec![key.to_string()],
            None => self.keys.push((action, vec![key.to_string()])),
        }
    }

    /// Every action present, at most [`MAX_KEYS_PER_ACTION`] keys each, key names of sane
    /// length; actions missing from a file get their default keys.
    pub fn sanitized(mut self) -> Bindings {
        let defaults = Bindings::default();
        self.keys.retain(|(_, keys)| !keys.is_empty());
        for (_, keys) in self.keys.iter_mut() {
            keys.retain(|k| !k.is_empty() && k.len() <= 32 && k.chars().all(|c| c.is_ascii_alphanumeric()));
            keys.truncate(MAX_KEYS_PER_ACTION);
        }
        let mut out = Vec::new();
        for action in Action::ALL {
            let keys = self
                .keys
                .iter()
                .find(|(a, _)| *a == action)
                .map(|(_, k)| k.clone())
                .filter(|k| !k.is_empty())
                .unwrap_or_else(|| defaults.keys_of(action).to_vec());
            out.push((action, keys));
        }
        Bindings { keys: out }
    }
}

/// The driving actions held down now.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Held {
    /// Bit per [`Action`] (its index in [`Action::ALL`]).
    bits: u16,
}

impl Held {
    /// Presses or releases an action.
    pub fn set(&mut self, action: Action, down: bool) {
        let bit = 1u16 << (action as u16);
        if down {
            self.bits |= bit;
        } else {
            self.bits &= !bit;
        }
    }

    /// Whether an action is held.
    pub fn is(&self, action: Action) -> bool {
        self.bits & (1u16 << (action as u16)) != 0
    }

    /// Releases everything (focus lost, menu opened).
    pub fn clear(&mut self) {
        self.bits = 0;
    }
}

/// The input targets of held keys: full lock, full pedals, buttons while held.
pub fn keyboard_input(held: &Held) -> PlayerInput {
    let steer = match (held.is(Action::SteerLeft), held.is(Action::SteerRight)) {
        (true, false) => -127,
        (false, true) => 127,
        _ => 0,
    };
    let mut input = PlayerInput {
        steer,
        throttle: if held.is(Action::Throttle) { 255 } else { 0 },
        brake: if held.is(Action::Brake) { 255 } else { 0 },
        buttons: 0,
    };
    input.set(BUTTON_HANDBRAKE, held.is(Action::Handbrake));
    input.set(BUTTON_SHIFT_UP, held.is(Action::ShiftUp));
    input.set(BUTTON_SHIFT_DOWN, held.is(Action::ShiftDown));
    input.set(BUTTON_RESPAWN, held.is(Action::Respawn));
    input.set(BUTTON_RIGHTING, held.is(Action::Righting));
    input
}

/// A gamepad's state: analog steer and pedals, buttons.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Pad {
    /// Left stick x, -1 (left) ..= 1.
    pub steer: f32,
    /// Right trigger 0..=1.
    pub throttle: f32,
    /// Left trigger 0..=1.
    pub brake: f32,
    /// Handbrake button.
    pub handbrake: bool,
    /// Gear up button.
    pub shift_up: bool,
    /// Gear down button.
    pub shift_down: bool,
    /// Righting button.
    pub righting: bool,
}

/// Stick travel ignored around the centre.
pub const DEADZONE: f32 = 0.12;

fn quantize(v: f32, max: f32) -> f32 {
    (v.clamp(-1.0, 1.0) * max).round()
}

/// The input targets of a gamepad, quantized (analog steer and pedals).
pub fn pad_input(pad: &Pad) -> PlayerInput {
    let steer = if pad.steer.is_finite() && pad.steer.abs() > DEADZONE {
        // Rescale past the deadzone so the first step off centre is small.
        pad.steer.signum() * (pad.steer.abs() - DEADZONE) / (1.0 - DEADZONE)
    } else {
        0.0
    };
    let pedal = |v: f32| {
        if v.is_finite() {
            quantize(v.max(0.0), 255.0) as u8
        } else {
            0
        }
    };
    let mut input = PlayerInput {
        steer: quantize(steer, 127.0) as i8,
        throttle: pedal(pad.throttle),
        brake: pedal(pad.brake),
        buttons: 0,
    };
    input.set(BUTTON_HANDBRAKE, pad.handbrake);
    input.set(BUTTON_SHIFT_UP, pad.shift_up);
    input.set(BUTTON_SHIFT_DOWN, pad.shift_down);
    input.set(BUTTON_RIGHTING, pad.righting);
    input
}

/// Keyboard and gamepad together: the stronger steer and pedals, either's buttons.
pub fn merge(a: PlayerInput, b: PlayerInput) -> PlayerInput {
    PlayerInput {
        steer: if (a.steer as i16).abs() >= (b.steer as i16).abs() {
            a.steer
        } else {
            b.steer
        },
        throttle: a.throttle.max(b.throttle),
        brake: a.brake.max(b.brake),
        buttons: a.buttons | b.buttons,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn held_keys_become_full_targets() {
        let mut held = Held::default();
        held.set(Action::SteerLeft, true);
        held.set(Action::Throttle, true);
        held.set(Action::Handbrake, true);
        let i = keyboard_input(&held);
        assert_eq!((i.steer, i.throttle, i.brake), (-127, 255, 0));
        assert!(i.pressed(BUTTON_HANDBRAKE) && !i.pressed(BUTTON_SHIFT_UP));
        held.set(Action::SteerRight, true);
        assert_eq!(keyboard_input(&held).steer, 0, "both directions cancel");
        held.clear();
        assert_eq!(keyboard_input(&held), PlayerInput::default());
    }

    #[test]
    fn pads_are_quantized_with_a_deadzone() {
        let centre = pad_input(&Pad {
            steer: 0.1,
            ..Pad::default()
        });
        assert_eq!(centre.steer, 0);
        let full = pad_input(&Pad {
            steer: -1.0,
            throttle: 0.5,
            brake: f32::NAN,
            shift_up: true,
            ..Pad::default()
        });
        assert_eq!((full.steer, full.throttle, full.brake), (-127, 128, 0));
        assert!(full.pressed(BUTTON_SHIFT_UP));
        let kb = PlayerInput {
            steer: 10,
            ..PlayerInput::default()
        };
        assert_eq!(merge(kb, full).steer, -127);
        assert_eq!(merge(kb, full).throttle, 128);
    }

    #[test]
    fn rebinding_moves_a_key_and_files_are_sanitized() {
        let mut b = Bindings::default();
        b.rebind(Action::Handbrake, "KeyW");
        assert_eq!(b.actions_of("KeyW"), vec![Action::Handbrake]);
        assert_eq!(b.keys_of(Action::Throttle), ["ArrowUp".to_string()]);
        let odd = Bindings {
            keys: vec![(Action::Throttle, vec!["x".repeat(100), "KeyT".into()])],
        }
        .sanitized();
        assert_eq!(odd.keys.len(), Action::ALL.len());
        assert_eq!(odd.keys_of(Action::Throttle), ["KeyT".to_string()]);
        assert_eq!(odd.keys_of(Action::Brake), Bindings::default().keys_of(Action::Brake));
    }
}
