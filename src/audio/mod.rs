//! Engine sound (feature `audio`): every car's engine synthesized from its rpm and load, tyre
//! squeal, surface rumble, wind, impacts, the countdown and the finish, each car heard where it
//! is from the camera (the seed's listener), with distance, panning and Doppler. It reads race
//! views and never touches a sim. [`scene`] turns views into [`scene::MixFrame`]s; the
//! [`mixer::Mixer`] renders them; [`device`] plays the mixer on the sound card on a thread of
//! its own, [`offline`] renders a bot race into a WAV through the same mixer.
//! May import: audio::*, sim::{view, vehicle, surface, input, time}, render::camera, assets, glam, cpal, hound, serde, thiserror.

pub mod device;
pub mod dsp;
pub mod effects;
pub mod engine;
pub mod mixer;
pub mod offline;
pub mod scene;
pub mod space;

pub use mixer::{Mixer, Volumes, SAMPLE_RATE};
pub use scene::{MixFrame, SoundScene};
pub use space::{Listener, Spatial};
