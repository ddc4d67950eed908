//! The loading card: shown for the frame before a race's scene is built (the track's meshes,
//! the car models, the scenery, and their upload on the first frame after), so the screen says
//! what is coming instead of standing still on the lobby or the last race.
//! May import: egui.

use egui::{Align2, Color32, RichText, Vec2};

/// Draws the card: the track's display name, how many cars race, and a spinner.
pub fn draw(ctx: &egui::Context, track: &str, cars: usize) {
    egui::Area::new(egui::Id::unique("loading"))
        .anchor(Align2::CENTER_CENTER, Vec2::ZERO)
        .show(ctx, |ui| {
            egui::Frame::popup(ui.style())
                .fill(Color32::from_rgba_unmultiplied(14, 18, 26, 235))
                .inner_margin(28.0)
                .show(ui, |ui| {
                    ui.vertical_centered(|ui| {
                        ui.label(RichText::new(track).size(40.0).strong().color(Color32::WHITE));
                        ui.add_space(6.0);
                        let field = if cars == 1 {
                            "1 car".to_string()
                        } else {
                            format!("{cars} cars")
                        };
                        ui.label(RichText::new(field).size(20.0).color(Color32::from_gray(200)));
                        ui.add_space(14.0);
                        ui.horizontal(|ui| {
                            ui.add(egui::Spinner::new().size(22.0));
                            ui.label(
                                RichText::new("Loading the track")
                                    .size(18.0)
                                    .color(Color32::from_gray(170)),
                            );
                        });
                    });
                });
        });
}
