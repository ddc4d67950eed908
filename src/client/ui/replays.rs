//! The replays screens: the list of kept replays (Watch one, or race its best lap's ghost) and the viewer's control bar
//! (play/pause, step, speed, timeline, keys).
//! May import: egui, client::{view, replay_library}, sim::time, and the screens' own `ui` items.

use egui::{Align2, RichText, Vec2};

use super::{hud, menu, Command, Screen, Ui, UiAction};

impl Ui {
    pub(super) fn replays_menu(&mut self, ctx: &egui::Context, actions: &mut Vec<UiAction>) {
        menu(ctx, "Replays", |ui| {
            match &self.replays_dir {
                Some(dir) => ui.label(format!(
                    "The last {} races you drove or watched, from {}",
                    self.settings.keep_replays,
                    dir.display()
                )),
                None => ui.label("No data directory: replays are not kept."),
            };
            if self.replays.is_empty() {
                ui.label("None yet: finish a race.");
            }
            egui::ScrollArea::vertical().max_height(360.0).show(ui, |ui| {
                for path in &self.replays {
                    ui.horizontal(|ui| {
                        if ui.button("Watch").clicked() {
                            actions.push(UiAction::WatchReplay(path.clone()));
                        }
                        if ui
                            .button("Race its ghost")
                            .on_hover_text("a time trial against the best lap in it")
                            .clicked()
                        {
                            actions.push(UiAction::TimeTrial(Some(path.clone())));
                        }
                        ui.label(
                            path.file_name()
                                .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
                        );
                    });
                }
            });
            if ui.button("Back").clicked() {
                self.screen = Screen::Main;
            }
        });
    }
}

/// The race fields of the host form.
/// The replay viewer's controls along the bottom: play/pause, one tick on, speeds, the
/// timeline; keys Space (play/pause), Left/Right (5 s back/on), '.' (one tick).
pub(super) fn replay_bar(ctx: &egui::Context, line: &crate::client::view::ReplayLine, actions: &mut Vec<UiAction>) {
    let tick_s = |t: u32| crate::sim::time::Tick(t).seconds();
    let seek = |t: i64| Command::ReplaySeek(t.clamp(0, i64::from(line.ticks)) as u32);
    let (space, left, right, dot) = ctx.input(|i| {
        (
            i.key_pressed(egui::Key::Space),
            i.key_pressed(egui::Key::ArrowLeft),
            i.key_pressed(egui::Key::ArrowRight),
            i.key_pressed(egui::Key::Period),
        )
    });
    let five_s = i64::from(crate::sim::time::TICK_HZ) * 5;
    if space {
        actions.push(UiAction::Game(Command::ReplayPlay(!line.playing)));
    }
    if left {
        actions.push(UiAction::Game(seek(i64::from(line.tick) - five_s)));
    }
    if right {
        actions.push(UiAction::Game(seek(i64::from(line.tick) + five_s)));
    }
    if dot {
        actions.push(UiAction::Game(Command::ReplayStep));
    }
    egui::Area::new(egui::Id::unique("replay-bar"))
        // Beside the minimap, clear of the dials.
        .anchor(Align2::LEFT_BOTTOM, Vec2::new(216.0, -44.0))
        .show(ctx, |ui| {
            egui::Frame::popup(ui.style()).show(ui, |ui| {
                ui.horizontal(|ui| {
                    let label = if line.playing { "Pause" } else { "Play" };
                    if ui.button(label).clicked() {
                        actions.push(UiAction::Game(Command::ReplayPlay(!line.playing)));
                    }
                    if ui.add_enabled(!line.playing, egui::Button::new("Step")).clicked() {
                        actions.push(UiAction::Game(Command::ReplayStep));
                    }
                    for speed in [0.25f32, 0.5, 1.0, 2.0, 4.0, 8.0] {
                        let text = RichText::new(format!("{speed}x"));
                        let text = if (speed - line.speed).abs() < 1e-3 {
                            text.strong().underline()
                        } else {
                            text
                        };
                        if ui.button(text).clicked() {
                            actions.push(UiAction::Game(Command::ReplaySpeed(speed)));
                        }
                    }
                    let mut at = line.tick;
                    let slider = egui::Slider::new(&mut at, 0..=line.ticks.max(1))
                        .show_value(false)
                        .trailing_fill(true);
                    if ui.add_sized([280.0, 18.0], slider).changed() {
                        actions.push(UiAction::Game(Command::ReplaySeek(at)));
                    }
                    ui.label(format!(
                        "{} / {}",
                        hud::race_time(tick_s(line.tick)),
                        hud::race_time(tick_s(line.ticks))
                    ));
                });
            });
        });
}
