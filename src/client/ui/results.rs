//! The results screen after a race: the race's order and times, the championship table
//! (ranked by points, ties by best finish), knock-outs, the race's replay (watch it, save it
//! as a file of one's choice), and the host's next race or restart.
//! May import: egui, client::{view, replay_library}, sim::{race, time}, and the screens' own `ui` items.

use egui::RichText;

use super::{hud, menu, race_type_name, Command, Phase, RaceType, Ui, UiAction};
use crate::client::view::GameView;
use crate::sim::race::Championship;

impl Ui {
    pub(super) fn results(&mut self, ctx: &egui::Context, view: &GameView, actions: &mut Vec<UiAction>) {
        let over = view.phase == Phase::EventOver;
        let title = if over { "Results" } else { "Race results" };
        menu(ctx, title, |ui| {
            ui.set_min_width(420.0);
            // Points only mean something in a tournament.
            let points = view
                .championship
                .as_ref()
                .filter(|c| matches!(c.race_type, RaceType::Tournament { .. }))
                .map(|c| c.points.clone());
            let headings: &[&str] = if points.is_some() {
                &["Pos", "Car", "Driver", "Time", "Points"]
            } else {
                &["Pos", "Car", "Driver", "Time"]
            };
            let go = view.race_setup.as_ref().map_or(0, |s| s.start.go_tick());
            egui::Grid::new("results")
                .num_columns(headings.len())
                .striped(true)
                .spacing([18.0, 6.0])
                .show(ui, |ui| {
                    for &h in headings {
                        ui.label(RichText::new(h).strong());
                    }
                    ui.end_row();
                    for s in &view.standings {
                        let driver = view
                            .lobby
                            .iter()
                            .find(|e| e.slot == Some(s.slot))
                            .map_or_else(|| format!("bot {}", s.slot + 1), |e| e.nick.clone());
                        let time = match (s.finished, s.finish_tick) {
                            // Race time counts from GO.
                            (true, Some(t)) => hud::race_time(crate::sim::time::Tick(t.saturating_sub(go)).seconds()),
                            _ if s.retired => "retired".into(),
                            _ => "-".into(),
                        };
                        let own = view.slot == Some(s.slot);
                        let name = RichText::new(format!("{}", s.slot + 1));
                        ui.label(s.position.to_string());
                        ui.label(if own { name.strong() } else { name });
                        ui.label(driver);
                        ui.label(time);
                        if let Some(p) = &points {
                            ui.label(p.get(s.slot as usize).map_or_else(|| "-".into(), |p| p.to_string()));
                        }
                        ui.end_row();
                    }
                });
            if let Some(c) = view.championship.as_ref().filter(|c| c.race_type != RaceType::Single) {
                ui.separator();
                ui.label(RichText::new(if over { "Final championship" } else { "Championship" }).strong());
                championship_table(ui, c, view);
                ui.label(format!(
                    "{} after race {}",
                    race_type_name(c.race_type),
                    c.races_run.max(1)
                ));
            }
            if let Some(path) = &self.saved_replay {
                ui.horizontal(|ui| {
                    ui.label(format!(
                        "Replay saved: {}",
                        path.file_name()
                            .map_or_else(String::new, |n| n.to_string_lossy().into_owned())
                    ));
                    if ui.button("Watch replay").clicked() {
                        actions.push(UiAction::WatchReplay(path.clone()));
                    }
                });
            }
            if let Some(note) = &self.trial_note {
                ui.label(RichText::new(note).strong());
            }
            if view.recording.is_some() {
                if self.save_as.0.is_empty() {
                    let track = view.race_setup.as_ref().map_or("race", |s| s.track.name.as_str());
                    self.save_as.0 = crate::client::replay_library::suggested_path(track);
                }
                ui.horizontal(|ui| {
                    ui.label("Save replay as");
                    ui.add(egui::TextEdit::singleline(&mut self.save_as.0).desired_width(260.0));
                    if ui.button("Save").clicked() {
                        actions.push(UiAction::SaveReplayAs(self.save_as.0.clone()));
                    }
                });
                if let Some(path) = &self.save_as.1 {
                    ui.label(format!("saved as {}", path.display()));
                }
            }
            ui.separator();
            ui.horizontal(|ui| {
                if view.hosting && !over {
                    if ui.button(RichText::new("Continue: next race").size(18.0)).clicked() {
                        actions.push(UiAction::Game(Command::Continue));
                    }
                } else if !over {
                    ui.label("waiting for the host to start the next race");
                }
                if view.hosting && ui.button("Restart race").clicked() {
                    actions.push(UiAction::Game(Command::Restart));
                }
                if ui.button("Leave").clicked() {
                    actions.push(UiAction::Leave);
                }
            });
        });
    }
}

/// The event's table: rank, driver, points (tournament) or the race each was knocked out
/// after (knock-out), in `Championship::ranking` order.
fn championship_table(ui: &mut egui::Ui, c: &Championship, view: &GameView) {
    let knock_out = c.race_type == RaceType::KnockOut;
    egui::Grid::new("championship")
        .num_columns(4)
        .striped(true)
        .spacing([18.0, 6.0])
        .show(ui, |ui| {
            let last = if knock_out { "Out after" } else { "Points" };
            for h in ["Pos", "Driver", "Best", last] {
                ui.label(RichText::new(h).strong());
            }
            ui.end_row();
            for (rank, &entrant) in c.ranking().iter().enumerate() {
                let e = entrant as usize;
                let driver = view
                    .lobby
                    .iter()
                    .find(|l| l.slot == Some(entrant))
                    .map_or_else(|| format!("bot {}", entrant + 1), |l| l.nick.clone());
                let text = RichText::new(driver);
                ui.label((rank + 1).to_string());
                ui.label(if view.slot == Some(entrant) {
                    text.strong()
                } else {
                    text
                });
                let best = c.finishes.get(e).and_then(|f| f.iter().position(|n| *n > 0));
                ui.label(best.map_or_else(|| "-".into(), |p| ordinal(p + 1)));
                let value = if knock_out {
                    match c.knocked_out_in.get(e).copied().unwrap_or(0) {
                        0 => "in".to_string(),
                        race => format!("race {race}"),
                    }
                } else {
                    c.points.get(e).copied().unwrap_or(0).to_string()
                };
                ui.label(value);
                ui.end_row();
            }
        });
}

/// 1st, 2nd, 3rd, 4th, ... 11th, 12th, 13th, 21st.
fn ordinal(n: usize) -> String {
    let suffix = match (n % 10, n % 100) {
        (_, 11..=13) => "th",
        (1, _) => "st",
        (2, _) => "nd",
        (3, _) => "rd",
        _ => "th",
    };
    format!("{n}{suffix}")
}

#[cfg(test)]
mod tests {
    #[test]
    fn ordinals_read_as_english() {
        let got: Vec<String> = [1, 2, 3, 4, 11, 12, 13, 21, 22, 101].map(super::ordinal).to_vec();
        assert_eq!(
            got,
            ["1st", "2nd", "3rd", "4th", "11th", "12th", "13th", "21st", "22nd", "101st"]
        );
    }
}
