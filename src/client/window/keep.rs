//! What the window keeps of the races it shows: each race's replay saved into the replays
//! directory, "save replay as", time trials (their ghost, and a new best lap kept as the next
//! ghost), and the TV camera posts of the track.
//! May import: client::{game, view, replay_library, time_trial, ui}, record::replay, render::camera, assets.

use std::sync::Arc;

use super::{read_replay, App};
use crate::client::view::GameView;

impl App {
    /// A time trial on the host form's track with the player's car, against the best lap of
    /// `ghost` (a replay file: its track is raced) or one's own best.
    pub(super) fn start_time_trial(&mut self, ghost: Option<std::path::PathBuf>) {
        let assets = self.assets.clone();
        let replay = match ghost.as_deref().map(read_replay) {
            Some(Ok(bytes)) => Some(bytes),
            Some(Err(e)) => return self.ui.error = Some(e.to_string()),
            None => None,
        };
        if let Some(Ok((header, _))) = replay.as_deref().map(crate::record::replay::info) {
            if assets.tracks.contains_key(&header.setup.track) {
                self.ui.host.track = header.setup.track;
            }
        }
        let dir = self.ui.replays_dir.as_ref().map(|d| d.with_file_name("ghosts"));
        let (track, car) = (self.ui.host.track.clone(), self.ui.settings.car.clone());
        match crate::client::time_trial::TimeTrial::new(&assets, &track, &car, dir, replay.as_deref()) {
            Ok(trial) => {
                let mut spec = self.ui.local_race(0);
                if let crate::client::game::GameSpec::Host(h) = &mut spec {
                    h.plan.autopilot = self.options.autopilot;
                }
                self.start_game(spec);
                self.trial = Some(trial);
            }
            Err(e) => self.ui.error = Some(e),
        }
    }

    /// Saves the replay of a race just run into the replays directory (once per game).
    pub(super) fn keep_recording(&mut self, view: Option<&GameView>) {
        let (Some(v), Some(dir)) = (view, self.ui.replays_dir.clone()) else {
            return;
        };
        let Some(bytes) = v.recording.as_ref() else {
            return;
        };
        if self.saved_recording.as_ref().is_some_and(|s| Arc::ptr_eq(s, bytes)) || self.ui.settings.keep_replays == 0 {
            return;
        }
        self.saved_recording = Some(bytes.clone());
        self.ui.save_as = (String::new(), None);
        if let (Some(trial), Some(slot), Some(latest)) = (self.trial.as_mut(), v.slot, v.frames.1.as_ref()) {
            let go = latest.view.start.go_tick();
            let best = latest.view.race.lap_times(slot, go).best;
            self.ui.trial_note = trial.finish(best, bytes);
        }
        let track = v.race_setup.as_ref().map_or("race", |s| s.track.name.as_str());
        let now = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        match crate::client::replay_library::save(&dir, bytes, track, now, usize::from(self.ui.settings.keep_replays)) {
            Ok(path) => self.ui.saved_replay = Some(path),
            Err(e) => self.ui.error = Some(format!("cannot keep the replay in {}: {e}", dir.display())),
        }
    }

    /// TV camera posts along the racing line of the race on screen (none before one).
    pub(super) fn tv_cameras(&self) -> crate::render::camera::TvCameras {
        let line = self
            .builder
            .as_ref()
            .map(|(s, _)| s.track.bot_line())
            .unwrap_or_default();
        crate::render::camera::TvCameras::along(&line, 70.0)
    }

    /// "Save replay as": the replay of the race on screen, where the player typed.
    pub(super) fn save_replay_as(&mut self, typed: &str, view: Option<&GameView>) {
        let bytes = view.and_then(|v| v.recording.clone());
        let saved = bytes.map_or_else(
            || Err("this race has no replay to save".to_string()),
            |b| crate::client::replay_library::save_as(typed, &b),
        );
        match saved {
            Ok(path) => self.ui.save_as.1 = Some(path),
            Err(e) => self.ui.error = Some(e),
        }
    }
}
