//! The in-race HUD, drawn with egui's painter over the 3D scene: speedometer and tachometer
//! dials (redline from 85 % of the engine's top speed), gear, lap x/y, position, gap to the
//! car ahead, race time, and a network line (ping, input delay, stalls, desyncs, resyncs) with
//! recent notices.
//! May import: egui, client::view, sim::{view, race, time}.

use std::time::{Duration, Instant};

use egui::{Align2, Color32, FontId, Pos2, Stroke, Vec2};

use crate::client::view::NetLine;
use crate::sim::time::Tick;
use crate::sim::view::RaceView;

/// What the HUD shows about the followed car.
#[derive(Clone, Debug, PartialEq)]
pub struct HudData {
    /// Speed (km/h).
    pub speed_kmh: f32,
    /// Engine speed and its top (rpm).
    pub rpm: (f32, f32),
    /// Gear: -1 reverse, 0 neutral.
    pub gear: i8,
    /// Lap being driven (1-based, capped at the race's laps) and laps.
    pub lap: (u8, u8),
    /// Position and cars.
    pub position: (u8, u8),
    /// Seconds behind the car ahead at the last checkpoint both passed.
    pub gap_s: Option<f32>,
    /// Race time (s).
    pub time_s: f32,
    /// The followed car's slot, and whether it is our own.
    pub follow: (u8, bool),
    /// Finished.
    pub finished: bool,
}

impl HudData {
    /// The HUD of car `follow` in `view`; `own` marks our own car.
    pub fn of(view: &RaceView, follow: u8, own: bool) -> Option<HudData> {
        let car = view.cars.get(follow as usize)?;
        let race = view.race.cars.get(follow as usize)?;
        let standing = view.standings.iter().find(|s| s.slot == follow);
        Some(HudData {
            speed_kmh: car.speed.abs() * 3.6,
            rpm: (car.rpm, car.max_rpm),
            gear: car.gear,
            lap: ((race.laps + 1).min(view.race.laps), view.race.laps),
            position: (standing.map_or(0, |s| s.position), view.cars.len() as u8),
            gap_s: standing.and_then(|s| s.gap_ticks).map(|t| Tick(t).seconds()),
            time_s: if race.finished {
                Tick(race.finish_tick).seconds()
            } else {
                Tick(view.tick).seconds()
            },
            follow: (follow, own),
            finished: race.finished,
        })
    }
}

/// "m:ss.cc".
pub fn race_time(seconds: f32) -> String {
    let s = seconds.max(0.0);
    let minutes = (s / 60.0).floor();
    format!("{}:{:05.2}", minutes as u32, s - minutes * 60.0)
}

fn gear_label(gear: i8) -> String {
    match gear {
        -1 => "R".into(),
        0 => "N".into(),
        g => g.to_string(),
    }
}

/// A dial at `centre`: ticks, a red arc from `red` (fraction), the needle at `value` (fraction).
fn dial(painter: &egui::Painter, centre: Pos2, radius: f32, value: f32, red: Option<f32>, label: &str, reading: &str) {
    painter.circle_filled(centre, radius, Color32::from_black_alpha(170));
    painter.circle_stroke(centre, radius, Stroke::new(2.0, Color32::from_gray(200)));
    // The dial sweeps 270 degrees, from lower left (0) clockwise to lower right (1).
    let angle = |f: f32| std::f32::consts::PI * (0.75 + 1.5 * f.clamp(0.0, 1.05));
    let at = |f: f32, r: f32| centre + Vec2::angled(angle(f)) * r;
    for k in 0..=10 {
        let f = k as f32 / 10.0;
        let color = if red.is_some_and(|r| f >= r) {
            Color32::from_rgb(230, 40, 30)
        } else {
            Color32::from_gray(220)
        };
        painter.line_segment([at(f, radius * 0.78), at(f, radius * 0.92)], Stroke::new(2.0, color));
    }
    if let Some(r) = red {
        let steps = 12;
        let points: Vec<Pos2> = (0..=steps)
            .map(|k| at(r + (1.0 - r) * k as f32 / steps as f32, radius * 0.95))
            .collect();
        painter.add(egui::Shape::line(
            points,
            Stroke::new(4.0, Color32::from_rgb(230, 40, 30)),
        ));
    }
    painter.line_segment(
        [centre, at(value, radius * 0.85)],
        Stroke::new(3.0, Color32::from_rgb(255, 170, 0)),
    );
    painter.circle_filled(centre, radius * 0.08, Color32::from_gray(230));
    painter.text(
        centre + Vec2::new(0.0, radius * 0.45),
        Align2::CENTER_CENTER,
        reading,
        FontId::proportional(radius * 0.28),
        Color32::WHITE,
    );
    painter.text(
        centre + Vec2::new(0.0, radius * 0.72),
        Align2::CENTER_CENTER,
        label,
        FontId::proportional(radius * 0.14),
        Color32::from_gray(190),
    );
}

/// Top speed the speedometer shows (km/h).
const SPEEDO_MAX_KMH: f32 = 240.0;

/// Draws the HUD over the whole screen.
pub fn draw(ctx: &egui::Context, hud: &HudData, net: &NetLine, notices: &[(Instant, String)], fps: f32) {
    let painter = ctx.layer_painter(egui::LayerId::new(egui::Order::Background, egui::Id::unique("hud")));
    let screen = ctx.content_rect();
    let radius = (screen.height() * 0.14).clamp(50.0, 140.0);
    let base = Pos2::new(screen.right() - radius * 1.15, screen.bottom() - radius * 1.1);
    dial(
        &painter,
        base,
        radius,
        hud.speed_kmh / SPEEDO_MAX_KMH,
        None,
        "km/h",
        &format!("{:.0}", hud.speed_kmh),
    );
    let tacho = base - Vec2::new(radius * 2.25, 0.0);
    let (rpm, max_rpm) = hud.rpm;
    dial(
        &painter,
        tacho,
        radius,
        rpm / max_rpm.max(1.0),
        Some(0.85),
        "rpm x1000",
        &format!("{:.1}", rpm / 1000.0),
    );
    // Gear between the dials.
    let gear_at = Pos2::new((base.x + tacho.x) / 2.0, base.y + radius * 0.55);
    painter.rect_filled(
        egui::Rect::from_center_size(gear_at, Vec2::splat(radius * 0.55)),
        6.0,
        Color32::from_black_alpha(190),
    );
    painter.text(
        gear_at,
        Align2::CENTER_CENTER,
        gear_label(hud.gear),
        FontId::monospace(radius * 0.42),
        Color32::from_rgb(255, 210, 0),
    );
    // Race panel, top left.
    let panel = egui::Rect::from_min_size(screen.min + Vec2::new(12.0, 12.0), Vec2::new(250.0, 128.0));
    painter.rect_filled(panel, 8.0, Color32::from_black_alpha(170));
    let line = |row: f32, text: String, size: f32, color: Color32| {
        painter.text(
            panel.min + Vec2::new(12.0, 10.0 + row),
            Align2::LEFT_TOP,
            text,
            FontId::proportional(size),
            color,
        );
    };
    let (pos, cars) = hud.position;
    line(0.0, format!("POS {pos}/{cars}"), 28.0, Color32::WHITE);
    let lap = if hud.finished {
        "FINISHED".to_string()
    } else {
        format!("LAP {}/{}", hud.lap.0, hud.lap.1)
    };
    line(34.0, lap, 22.0, Color32::from_rgb(255, 210, 0));
    line(62.0, format!("TIME {}", race_time(hud.time_s)), 20.0, Color32::WHITE);
    let gap = hud
        .gap_s
        .map_or_else(|| "GAP  -".to_string(), |g| format!("GAP +{g:.2} s"));
    line(88.0, gap, 18.0, Color32::from_gray(210));
    if !hud.follow.1 {
        painter.text(
            Pos2::new(screen.center().x, screen.top() + 16.0),
            Align2::CENTER_TOP,
            format!("watching car {} (Tab: next car)", hud.follow.0 + 1),
            FontId::proportional(18.0),
            Color32::WHITE,
        );
    }
    // Cut off from the majority: the race stands still until the others are heard again.
    if let Some((heard, members)) = net.cut_off {
        painter.text(
            Pos2::new(screen.center().x, screen.top() + 60.0),
            Align2::CENTER_TOP,
            format!("Connection lost: hearing {heard} of {members} players. The race waits for them."),
            FontId::proportional(22.0),
            Color32::from_rgb(255, 200, 80),
        );
    }
    // Network line, bottom left, and notices above it.
    let net_text = format!(
        "ping {:.0} ms | delay {} ticks | stalls {} | desyncs {} | resyncs {} | {:.0} fps",
        net.ping_ms, net.input_delay, net.stalls, net.desyncs, net.resyncs, fps
    );
    let net_at = Pos2::new(screen.left() + 12.0, screen.bottom() - 12.0);
    let galley = painter.layout_no_wrap(net_text, FontId::monospace(14.0), Color32::WHITE);
    let rect = egui::Rect::from_min_size(net_at - Vec2::new(0.0, galley.size().y), galley.size()).expand(4.0);
    painter.rect_filled(rect, 4.0, Color32::from_black_alpha(170));
    painter.galley(rect.min + Vec2::splat(4.0), galley, Color32::WHITE);
    let recent: Vec<&(Instant, String)> = notices
        .iter()
        .filter(|(at, _)| at.elapsed() < Duration::from_secs(5))
        .collect();
    for (k, (_, text)) in recent.iter().rev().take(3).enumerate() {
        painter.text(
            Pos2::new(screen.left() + 12.0, rect.top() - 8.0 - 22.0 * k as f32),
            Align2::LEFT_BOTTOM,
            text,
            FontId::proportional(17.0),
            Color32::from_rgb(255, 120, 80),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn times_and_gears_read_like_a_race_display() {
        assert_eq!(race_time(0.0), "0:00.00");
        assert_eq!(race_time(83.456), "1:23.46");
        assert_eq!(gear_label(-1), "R");
        assert_eq!(gear_label(0), "N");
        assert_eq!(gear_label(4), "4");
    }
}
