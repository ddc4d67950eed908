//! The player's settings (nick, controls, window size, vsync, last host address, volumes), kept as a RON
//! file in the user's config directory (`$XDG_CONFIG_HOME/lockrace/settings.ron` on Linux; the
//! window finds the directory). Reading is bounded and validated: a damaged file is reported
//! and replaced by defaults, never trusted.
//! May import: client::controls, serde, ron.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::client::controls::Bindings;

/// Largest settings file read.
pub const MAX_SETTINGS_BYTES: u64 = 64 * 1024;

/// Window sizes the settings offer.
pub const RESOLUTIONS: [(u32, u32); 5] = [(1024, 576), (1280, 720), (1600, 900), (1920, 1080), (2560, 1440)];

/// What the player set.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct Settings {
    /// Shown to other players (1..=16 characters).
    pub nick: String,
    /// Window width.
    pub width: u32,
    /// Window height.
    pub height: u32,
    /// Wait for the display's refresh (no tearing, frame rate capped at the refresh rate).
    pub vsync: bool,
    /// Keys.
    pub bindings: Bindings,
    /// Car the player drives.
    pub car: String,
    /// Last address joined.
    pub last_host: String,
    /// Port to host on.
    pub host_port: u16,
    /// The automatic gearbox (the sim shifts; the shift keys do nothing). On by default: a
    /// newcomer on a keyboard never leaves first gear otherwise.
    pub automatic: bool,
    /// The stability assist (speed-sensitive steering, traction control, anti-lock brakes).
    /// On by default: full-lock keys at speed otherwise slide the front tyres off the road.
    pub assist: bool,
    /// Replays of one's races kept in the data directory (0: none saved).
    pub keep_replays: u8,
    /// Sound volumes (a settings file from before sound has the defaults).
    pub sound: SoundSettings,
    /// The scene drawn at this percent of the window's width and height, stretched over it
    /// (50..=100; 100: every pixel drawn). A settings file from before it has 100.
    pub render_scale: u8,
}

/// Volumes in percent, and mute.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default)]
pub struct SoundSettings {
    /// Everything, 0..=100.
    pub master: u8,
    /// The engines, 0..=100.
    pub engine: u8,
    /// Tyres, impacts, wind, beeps and clicks, 0..=100.
    pub effects: u8,
    /// Silence, keeping the levels.
    pub muted: bool,
}

impl Default for SoundSettings {
    fn default() -> SoundSettings {
        SoundSettings {
            master: 80,
            engine: 80,
            effects: 80,
            muted: false,
        }
    }
}

impl SoundSettings {
    /// Master, engine and effects as 0..=1.
    pub fn levels(&self) -> [f32; 3] {
        [self.master, self.engine, self.effects].map(|v| f32::from(v.min(100)) / 100.0)
    }
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            nick: "player".into(),
            width: 1280,
            height: 720,
            vsync: true,
            bindings: Bindings::default(),
            car: "coupe".into(),
            last_host: "127.0.0.1:7777".into(),
            host_port: 7777,
            automatic: true,
            assist: true,
            keep_replays: 20,
            sound: SoundSettings::default(),
            render_scale: 100,
        }
    }
}

/// Why settings could not be read or written.
#[derive(Debug, Error)]
pub enum SettingsError {
    /// Reading or writing the file.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What failed.
        error: std::io::Error,
    },
    /// Larger than [`MAX_SETTINGS_BYTES`].
    #[error("{path}: {size} bytes is larger than the {MAX_SETTINGS_BYTES}-byte limit for a settings file")]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its size.
        size: u64,
    },
    /// Not RON of the settings' shape.
    #[error("{path}: not a settings file: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message.
        message: String,
    },
}

/// `text` as a nick the protocol carries: printable ASCII and spaces, trimmed, at most 16
/// characters (a nick with other characters was refused by the host without a word).
pub fn wire_nick(text: &str) -> String {
    let kept: String = text
        .chars()
        .filter(|c| c.is_ascii_graphic() || *c == ' ')
        .take(16)
        .collect();
    kept.trim().to_string()
}

impl Settings {
    /// Values brought into range: nick 1..=16 printable ASCII characters (what the protocol
    /// carries; others are dropped), window 320..=7680 x 240..=4320, render scale 50..=100 %,
    /// bindings complete.
    pub fn sanitized(mut self) -> Settings {
        let defaults = Settings::default();
        let nick = wire_nick(&self.nick);
        self.nick = if nick.is_empty() { defaults.nick } else { nick };
        self.width = self.width.clamp(320, 7680);
        self.height = self.height.clamp(240, 4320);
        self.bindings = self.bindings.sanitized();
        self.car = self.car.chars().take(32).collect();
        self.last_host = self.last_host.chars().take(128).collect();
        self.keep_replays = self.keep_replays.min(200);
        self.render_scale = self.render_scale.clamp(50, 100);
        for level in [&mut self.sound.master, &mut self.sound.engine, &mut self.sound.effects] {
            *level = (*level).min(100);
        }
        self
    }

    /// Reads `path`: defaults when it does not exist yet.
    pub fn load(path: &Path) -> Result<Settings, SettingsError> {
        let io = |source| SettingsError::Io {
            path: path.to_path_buf(),
            error: source,
        };
        let meta = match std::fs::metadata(path) {
            Ok(m) => m,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Settings::default()),
            Err(e) => return Err(io(e)),
        };
        if meta.len() > MAX_SETTINGS_BYTES {
            return Err(SettingsError::TooLarge {
                path: path.to_path_buf(),
                size: meta.len(),
            });
        }
        let text = std::fs::read_to_string(path).map_err(io)?;
        let settings: Settings = ron::from_str(&text).map_err(|e| SettingsError::Parse {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        Ok(settings.sanitized())
    }

    /// Writes `path` (and its directory), replacing the file whole.
    pub fn save(&self, path: &Path) -> Result<(), SettingsError> {
        let io = |source| SettingsError::Io {
            path: path.to_path_buf(),
            error: source,
        };
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let text = ron::ser::to_string_pretty(self, ron::ser::PrettyConfig::default())
            .map_err(|e| io(std::io::Error::other(e)))?;
        let tmp = path.with_extension("ron.tmp");
        std::fs::write(&tmp, text).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn regression_nicks_keep_only_what_the_wire_carries() {
        assert_eq!(wire_nick("  Zoë 🚗 racer "), "Zo  racer");
        assert_eq!(wire_nick("Ada"), "Ada");
        assert_eq!(wire_nick("ÄÖÜ"), "");
        let s = Settings {
            nick: "日本".into(),
            ..Settings::default()
        }
        .sanitized();
        assert_eq!(s.nick, "player", "nothing carriable left: the default");
        let long = wire_nick(&"x".repeat(40));
        assert_eq!(long.len(), 16);
    }
    use crate::client::controls::Action;

    fn dir(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("lockrace-settings-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        d
    }

    #[test]
    fn settings_survive_a_save_and_load() {
        let d = dir("roundtrip");
        let path = d.join("lockrace/settings.ron");
        assert_eq!(
            Settings::load(&path).unwrap(),
            Settings::default(),
            "missing file: defaults"
        );
        let mut s = Settings {
            nick: "Ada".into(),
            width: 1600,
            height: 900,
            vsync: false,
            ..Settings::default()
        };
        s.bindings.rebind(Action::Handbrake, "KeyH");
        s.save(&path).unwrap();
        assert_eq!(Settings::load(&path).unwrap(), s);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn damaged_or_huge_files_are_refused_and_values_clamped() {
        let d = dir("bad");
        std::fs::create_dir_all(&d).unwrap();
        let path = d.join("settings.ron");
        std::fs::write(&path, "(nick: 5").unwrap();
        let e = Settings::load(&path).unwrap_err().to_string();
        assert!(e.contains("not a settings file"), "{e}");
        std::fs::write(&path, vec![b' '; MAX_SETTINGS_BYTES as usize + 1]).unwrap();
        assert!(matches!(Settings::load(&path), Err(SettingsError::TooLarge { .. })));
        std::fs::write(&path, "(nick: \"\", width: 99999, height: 1)").unwrap();
        let s = Settings::load(&path).unwrap();
        assert_eq!((s.nick.as_str(), s.width, s.height), ("player", 7680, 240));
        assert_eq!(s.bindings, Bindings::default(), "missing fields take their defaults");
        assert_eq!(
            s.sound,
            SoundSettings::default(),
            "a file from before sound: default volumes"
        );
        std::fs::write(&path, "(sound: (master: 250, engine: 0, muted: true))").unwrap();
        let s = Settings::load(&path).unwrap();
        assert_eq!((s.sound.master, s.sound.engine, s.sound.effects), (100, 0, 80));
        assert!(s.sound.muted);
        assert_eq!(s.sound.levels(), [1.0, 0.0, 0.8]);
        assert_eq!(s.render_scale, 100, "a file from before the render scale: all pixels");
        for (written, read) in [(0, 50), (49, 50), (75, 75), (101, 100), (255, 100)] {
            std::fs::write(&path, format!("(render_scale: {written})")).unwrap();
            assert_eq!(Settings::load(&path).unwrap().render_scale, read, "{written}");
        }
        std::fs::write(&path, "(render_scale: 300)").unwrap();
        let e = Settings::load(&path).unwrap_err().to_string();
        assert!(e.contains("not a settings file"), "{e}");
        std::fs::remove_dir_all(&d).unwrap();
    }
}
