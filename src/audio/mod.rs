//! Engine sound (feature `audio`): every car's engine synthesized from its rpm and load, tyre
//! squeal, surface rumble, wind, impacts, the countdown and the finish, each car heard where it
//! is from the camera (the seed's listener), with distance, panning and Doppler. It reads race
//! views and never touches a sim. A [`SoundScene`] turns views into [`MixFrame`]s heard by a
//! [`Listener`]; the [`Mixer`] renders them into samples for any sound output (the crate's own
//! window plays them on the sound card through `cpal`, and `lockrace render-audio` renders a bot
//! race into a WAV through the same mixer).
//! May import: audio::*, sim::{view, vehicle, surface, input, time}, render::camera, assets, glam, cpal, hound, serde, thiserror.

pub(crate) mod device;
pub(crate) mod dsp;
pub(crate) mod effects;
pub(crate) mod engine;
pub(crate) mod mixer;
pub(crate) mod offline;
pub(crate) mod scene;
pub(crate) mod space;

pub use mixer::{Mixer, Volumes, SAMPLE_RATE};
pub use scene::{MixFrame, SoundScene};
pub use space::Listener;
