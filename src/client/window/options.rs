//! What `lockrace play` is told (how it starts: menus, a local race, a replay, a time trial,
//! screenshots) and what it reports when it closes (adapter, frames and frame times).
//! May import: serde, std::path, render::look.

use std::path::PathBuf;

use serde::Serialize;

/// When to take the screenshot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ShotWhen {
    /// In the main menu.
    Menu,
    /// In the lobby.
    Lobby,
    /// Racing.
    Race,
    /// On the results screen.
    Results,
}

/// How `lockrace play` starts.
#[derive(Clone, Debug, Default)]
pub struct PlayOptions {
    /// Start a local race against this many bots at once (no menus).
    pub local_bots: Option<u8>,
    /// A `local_bots` race is a tournament of this many races.
    pub races: Option<u8>,
    /// Host on loopback and wait in the lobby (docs screenshots).
    pub lobby: bool,
    /// Track of a `local_bots` race.
    pub track: Option<String>,
    /// Laps of a `local_bots` race.
    pub laps: Option<u8>,
    /// Start-light countdown of the races this window hosts (s; `None`: the standard 3 s).
    pub countdown: Option<u8>,
    /// The bot drives our car too.
    pub autopilot: bool,
    /// Window size (default: the settings').
    pub size: Option<(u32, u32)>,
    /// The settings file (default: in the user's config directory).
    pub settings_path: Option<PathBuf>,
    /// A folder of one's own cars and tracks next to the embedded set.
    pub assets: Option<PathBuf>,
    /// Take a screenshot of the window into this PNG ...
    pub screenshot: Option<PathBuf>,
    /// ... once this screen has been shown this long (s) ...
    pub screenshot_after_s: f32,
    /// ... on this screen.
    pub screenshot_on: Option<ShotWhen>,
    /// Close after this long (s), or right after the screenshot when that comes later.
    pub exit_after_s: Option<f32>,
    /// Watch this replay file instead of racing (no menus).
    pub replay: Option<PathBuf>,
    /// Start a time trial at once (no menus), against `ghost`'s best lap when given.
    pub time_trial: Option<Option<PathBuf>>,
    /// Write one JSON line per drawn race frame here: the followed car's tick, position,
    /// heading, speed, laps and finish (for keyboard-driving tests and tools).
    pub telemetry: Option<PathBuf>,
    /// How the scene is drawn (default: the adapter's look; the render scale: the settings').
    pub look: crate::render::look::LookChoice,
}

/// What a `play` session measured.
#[derive(Clone, Debug, Default, Serialize)]
pub struct PlayReport {
    /// The adapter.
    pub adapter: String,
    /// The surface format.
    pub format: String,
    /// How the scene was drawn.
    pub look: Option<crate::render::look::Look>,
    /// The render scale the window ended with, in percent (100: none).
    pub render_scale: u8,
    /// Window size.
    pub width: u32,
    /// Window size.
    pub height: u32,
    /// Frames drawn.
    pub frames: u32,
    /// Frames drawn while racing.
    pub race_frames: u32,
    /// Mean time between race frames (ms).
    pub race_frame_mean_ms: f64,
    /// Median (ms).
    pub race_frame_p50_ms: f64,
    /// 95th percentile (ms).
    pub race_frame_p95_ms: f64,
    /// 99th percentile (ms).
    pub race_frame_p99_ms: f64,
    /// Race frames per second at the mean.
    pub race_fps: f64,
    /// Cars in the race.
    pub cars: usize,
    /// Frames that drew a time trial's ghost.
    pub ghost_frames: u32,
    /// Frames that showed the loading card (one a race).
    pub loading_frames: u32,
    /// Times the UI over a race was drawn anew (at most `hud_layer::HUD_HZ` a second, and on
    /// input); the other race frames lay the last drawing over the scene.
    pub hud_redraws: u32,
    /// The screenshot written.
    pub screenshot: Option<String>,
    /// The last phase of the game, if one ran.
    pub phase: Option<String>,
    /// The sound: "on DEVICE at RATE Hz", or "off: why".
    pub sound: String,
    /// Race frames sent to the sound.
    pub sound_frames: u32,
    /// Seconds of sound the device took (about the run's length on a real card).
    pub sound_played_s: f64,
}
