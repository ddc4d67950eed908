//! The window's sound: opens the sound card once (none, or one that fails: one notice on
//! stderr and in the report, then the game plays on silently), and each frame turns the race on
//! screen (the picture's interpolated poses, the camera it is drawn from) into a mix frame for
//! the audio thread, never waiting for it. Menus click. Built without the `audio` feature it
//! is silent and says so.
//! May import: audio, client::settings, render::camera, sim::view, glam, tracing.

use glam::{Quat, Vec3};

use crate::client::settings::SoundSettings;
use crate::render::camera::Camera;
use crate::sim::view::RaceView;

#[cfg(feature = "audio")]
use crate::audio::{
    device::{AudioOutput, Command},
    effects::OneShotKind,
    scene::Cue,
    space::Spatial,
    Listener, MixFrame, SoundScene, Volumes,
};

/// The mixer's volumes of the player's settings.
#[cfg(feature = "audio")]
fn volumes(settings: &SoundSettings) -> Volumes {
    let [master, engine, effects] = settings.levels();
    Volumes {
        master,
        engine,
        effects,
        muted: settings.muted,
    }
}

/// The sound of the window.
pub(super) struct WindowSound {
    #[cfg(feature = "audio")]
    output: Option<AudioOutput>,
    #[cfg(feature = "audio")]
    scene: SoundScene,
    #[cfg(feature = "audio")]
    listener: Option<Listener>,
    /// Whether a race was heard since the last silence.
    racing: bool,
    /// "on DEVICE" or "off: why".
    status: String,
    /// Mix frames sent.
    pub(super) frames: u32,
}

impl WindowSound {
    /// Opens the default device at the player's volumes; without one, says so once.
    pub(super) fn open(settings: &SoundSettings) -> WindowSound {
        #[cfg(feature = "audio")]
        {
            let (output, status) = match AudioOutput::open(volumes(settings)) {
                Ok(o) => {
                    let status = format!("on {} at {} Hz", o.device, o.sample_rate);
                    (Some(o), status)
                }
                Err(e) => {
                    eprintln!("lockrace: no sound ({e}); the game plays on silently");
                    tracing::info!(error = %e, "no sound");
                    (None, format!("off: {e}"))
                }
            };
            WindowSound {
                output,
                scene: SoundScene::default(),
                listener: None,
                racing: false,
                status,
                frames: 0,
            }
        }
        #[cfg(not(feature = "audio"))]
        {
            let _ = settings;
            WindowSound {
                racing: false,
                status: "off: built without the `audio` feature".into(),
                frames: 0,
            }
        }
    }

    /// Whether sound plays, and on what (or why not).
    pub(super) fn status(&self) -> &str {
        &self.status
    }

    /// Seconds of sound the device took.
    pub(super) fn played_s(&self) -> f64 {
        #[cfg(feature = "audio")]
        return self.output.as_ref().map_or(0.0, AudioOutput::played_s);
        #[cfg(not(feature = "audio"))]
        0.0
    }

    /// A new race: its surfaces (by id) decide what rumbles.
    pub(super) fn new_race(&mut self, surfaces: &[String]) {
        #[cfg(feature = "audio")]
        {
            self.scene = SoundScene::new(surfaces);
            self.listener = None;
        }
        #[cfg(not(feature = "audio"))]
        let _ = surfaces;
    }

    /// This frame of the race: `view` as the picture shows it (cars at `poses`), heard from
    /// `camera`, `dt` seconds after the last frame, following `follow`.
    pub(super) fn frame(&mut self, view: &RaceView, poses: &[(Vec3, Quat)], camera: &Camera, follow: u8, dt: f32) {
        self.racing = true;
        #[cfg(feature = "audio")]
        if let Some(output) = self.output.as_mut() {
            let heard = Listener::on_camera(camera, self.listener.as_ref(), dt);
            self.listener = Some(heard);
            let frame = self.scene.update(view, Some(poses), &heard, follow);
            output.send(Command::Frame(frame));
            self.frames += 1;
        }
        #[cfg(not(feature = "audio"))]
        let _ = (view, poses, camera, follow, dt);
    }

    /// No race on screen: the engines fade out (once).
    pub(super) fn quiet(&mut self) {
        if !std::mem::take(&mut self.racing) {
            return;
        }
        #[cfg(feature = "audio")]
        if let Some(output) = self.output.as_mut() {
            output.send(Command::Frame(MixFrame::default()));
        }
    }

    /// A menu click.
    pub(super) fn click(&mut self) {
        #[cfg(feature = "audio")]
        if let Some(output) = self.output.as_mut() {
            output.send(Command::Cue(Cue::Play {
                kind: OneShotKind::Click,
                spatial: Spatial::centred(1.0),
            }));
        }
    }

    /// The player changed the volumes.
    pub(super) fn set_volumes(&mut self, settings: &SoundSettings) {
        #[cfg(feature = "audio")]
        if let Some(output) = self.output.as_mut() {
            output.send(Command::Volumes(volumes(settings)));
        }
        #[cfg(not(feature = "audio"))]
        let _ = settings;
    }
}
