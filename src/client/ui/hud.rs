//! The in-race HUD, drawn with egui's painter over the 3D scene: speedometer and tachometer
//! dials (redline from 85 % of the engine's top speed), gear, lap x/y, position, gap to the
//! car ahead, race time, and a network line (ping, input delay, stalls, desyncs, resyncs) with
//! recent notices; the start lights, jump-start and respawn holds, a "wrong way" warning and an
//! arrow to the next gate when the car is lost.
//! May import: egui, glam, libm, client::view, sim::{view, race, race_control, time, track}.

use std::time::{Duration, Instant};

use egui::{Align2, Color32, FontId, Pos2, Stroke, Vec2};

use glam::Vec3;

use crate::client::view::NetLine;
use crate::sim::race_control::{HoldReason, RESPAWN_HOLD_TICKS};
use crate::sim::time::{Tick, TICK_HZ};
use crate::sim::track::CheckpointOrder;
use crate::sim::view::RaceView;

/// Faster than this (m/s) against the track's direction is driving the wrong way ...
const WRONG_WAY_SPEED: f32 = 3.0;
/// ... once it has lasted this long (ticks).
pub const WRONG_WAY_TICKS: u32 = TICK_HZ;
/// How long a car must be stuck (see [`HudData::stuck`]) before the HUD says how to reset it.
pub const STUCK_HINT_TICKS: u32 = 3 * TICK_HZ;
/// Slower than this (m/s) a car off the track is going nowhere.
const CRAWLING: f32 = 2.0;
/// "GO" stays up this long after the lights (ticks).
const GO_SHOWN_TICKS: u32 = TICK_HZ;

/// Why the followed car is held still, and for how long more (s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Hold {
    /// On the grid, waiting for GO.
    Grid,
    /// Held back after GO for a jump start.
    JumpStart(f32),
    /// Held where a respawn put it.
    Respawn(f32),
}

/// Counts how long a condition has held, in ticks, so a warning shows only once it has lasted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Lasting {
    since: Option<u32>,
}

impl Lasting {
    /// Feeds the condition at `tick`; true once it has held for `ticks` ticks.
    pub fn update(&mut self, tick: u32, on: bool, ticks: u32) -> bool {
        if !on {
            self.since = None;
            return false;
        }
        let since = *self.since.get_or_insert(tick);
        tick.saturating_sub(since) >= ticks
    }
}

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
    /// Race time (s).
    pub time_s: f32,
    /// The followed car's slot, and whether it is our own.
    pub follow: (u8, bool),
    /// Finished.
    pub finished: bool,
    /// The start lights: `Some(3..=1)` lit before GO, `Some(0)` for "GO" just after.
    pub lights: Option<u8>,
    /// Why the car is held, if it is.
    pub hold: Option<Hold>,
    /// Whether the car jump-started.
    pub jump_start: bool,
    /// How far the respawn button's hold has come (0..1; 0 when up).
    pub respawn_press: f32,
    /// Driving against the track's direction now (see [`Lasting`] for the warning).
    pub against_track: bool,
    /// Going nowhere now: on its side or roof, or crawling off the track (anywhere on a
    /// random-order track); see [`Lasting`] for the hint.
    pub stuck: bool,
    /// The hint to reset the car, once it has been stuck a while (set by the window, which
    /// knows the key).
    pub reset_hint: Option<String>,
    /// Where the next gate is, relative to the car's heading (rad, positive to the right), when
    /// the car needs a pointer: off the track, or on a random-order track.
    pub arrow: Option<f32>,
    /// The standings tower, leader first (names and colours filled in by the window).
    pub tower: Vec<TowerLine>,
    /// Last and best lap (s).
    pub last_lap_s: Option<f32>,
    /// Best lap (s).
    pub best_lap_s: Option<f32>,
    /// A time trial's ghost lap (s; set by the window).
    pub ghost_lap_s: Option<f32>,
    /// This lap against the best at the last gate (s, negative faster), shown for a few seconds
    /// after the gate.
    pub split_s: Option<f32>,
    /// The speedometer's full scale (km/h): the car's top speed, rounded up.
    pub speedo_max_kmh: f32,
    /// Every car in the world: slot and (x, z) over the ground, for the minimap.
    pub cars_xz: Vec<(u8, [f32; 2])>,
    /// The track's outline for the minimap: its racing line, or its gates (filled in by the
    /// window from the race setup; empty: no minimap).
    pub outline: Vec<[f32; 2]>,
    /// Whether `outline` is a closed line (sequential tracks) or gates to mark (random order).
    pub outline_is_line: bool,
}

/// One line of the standings tower.
#[derive(Clone, Debug, PartialEq)]
pub struct TowerLine {
    /// Position.
    pub position: u8,
    /// Slot.
    pub slot: u8,
    /// Driver's name (the window puts the nick; "car N" until then).
    pub name: String,
    /// Car colour (sRGB 0..=255).
    pub color: [u8; 3],
    /// What the right column says: interval, laps or gates down, FIN, OUT.
    pub gap: String,
    /// Whether this is the followed car.
    pub followed: bool,
}

/// How long a checkpoint split stays up (ticks).
const SPLIT_SHOWN_TICKS: u32 = 3 * TICK_HZ;
/// Most rows the tower draws (the followed car is always among them).
const TOWER_ROWS: usize = 10;

/// The tower's right column for one row.
fn tower_gap(row: &crate::sim::race::TowerRow, order: CheckpointOrder) -> String {
    let lap_word = |n: u8| if n == 1 { "lap" } else { "laps" };
    if row.retired {
        "OUT".into()
    } else if row.position == 1 {
        if row.finished { "FIN" } else { "LEADER" }.into()
    } else if row.laps_down > 0 {
        format!("+{} {}", row.laps_down, lap_word(row.laps_down))
    } else if order == CheckpointOrder::Random {
        if row.gates_behind == 0 {
            "level".into()
        } else {
            format!(
                "+{} gate{}",
                row.gates_behind,
                if row.gates_behind == 1 { "" } else { "s" }
            )
        }
    } else {
        match row.interval_ticks {
            Some(t) => format!("+{:.2}", Tick(t).seconds()),
            None => "-".into(),
        }
    }
}

impl HudData {
    /// The HUD of car `follow` in `view`; `own` marks our own car.
    pub fn of(view: &RaceView, follow: u8, own: bool) -> Option<HudData> {
        let car = view.cars.get(follow as usize)?;
        let race = view.race.cars.get(follow as usize)?;
        let standing = view.standings.iter().find(|s| s.slot == follow);
        let go = view.start.go_tick();
        let since_go = |tick: u32| Tick(tick.saturating_sub(go)).seconds();
        let control = view.control.get(follow as usize).copied().unwrap_or_default();
        let lights = if view.tick < go {
            Some(view.start.lights_at(view.tick))
        } else if go > 0 && view.tick < go + GO_SHOWN_TICKS {
            Some(0)
        } else {
            None
        };
        let left = Tick(control.held_until.saturating_sub(view.tick)).seconds();
        let hold = match control.reason {
            _ if !control.held(view.tick) || race.finished => None,
            _ if view.tick < go => Some(Hold::Grid),
            HoldReason::JumpStart => Some(Hold::JumpStart(left)),
            HoldReason::Respawn => Some(Hold::Respawn(left)),
            HoldReason::Start => None,
        };
        let guide = view.guides.get(follow as usize);
        let forward = car.rotation * Vec3::Z;
        let right = -(car.rotation * Vec3::X);
        let flat_velocity = Vec3::new(car.velocity.x, 0.0, car.velocity.z);
        let against_track = guide.is_some_and(|g| {
            view.race.order == CheckpointOrder::Sequential
                && !race.finished
                && flat_velocity.dot(g.direction) < -WRONG_WAY_SPEED
        });
        let stuck = is_stuck(
            (car.rotation * Vec3::Y).y,
            car.speed,
            guide.is_some_and(|g| g.off_track) || view.race.order == CheckpointOrder::Random,
        ) && !race.finished
            && hold.is_none();
        let arrow = guide.and_then(|g| {
            let lost = g.off_track || against_track || view.race.order == CheckpointOrder::Random;
            let to = g.next_gate - car.position;
            (lost && !race.finished).then(|| libm::atan2f(to.dot(right), to.dot(forward)))
        });
        let tower = view
            .race
            .tower()
            .iter()
            .map(|row| TowerLine {
                position: row.position,
                slot: row.slot,
                name: format!("car {}", row.slot + 1),
                color: [200, 200, 200],
                gap: tower_gap(row, view.race.order),
                followed: row.slot == follow,
            })
            .collect();
        let times = view.race.lap_times(follow, go);
        let split_s = times
            .split
            .filter(|(at, _)| view.tick.saturating_sub(*at) < SPLIT_SHOWN_TICKS)
            .map(|(_, d)| d as f32 / TICK_HZ as f32);
        let top_kmh = car.top_speed * 3.6;
        Some(HudData {
            cars_xz: view
                .cars
                .iter()
                .enumerate()
                .filter(|(_, c)| c.present)
                .map(|(slot, c)| (slot as u8, [c.position.x, c.position.z]))
                .collect(),
            outline: Vec::new(),
            outline_is_line: view.race.order == CheckpointOrder::Sequential,
            tower,
            last_lap_s: times.laps.last().map(|t| Tick(*t).seconds()),
            best_lap_s: times.best.map(|t| Tick(t).seconds()),
            ghost_lap_s: None,
            split_s,
            speedo_max_kmh: ((top_kmh * 1.1 / 20.0).ceil() * 20.0).clamp(100.0, 400.0),
            speed_kmh: car.speed.abs() * 3.6,
            rpm: (car.rpm, car.max_rpm),
            gear: car.gear,
            lap: ((race.laps + 1).min(view.race.laps), view.race.laps),
            position: (standing.map_or(0, |s| s.position), view.cars.len() as u8),
            // Race time runs from GO.
            time_s: if race.finished {
                since_go(race.finish_tick)
            } else {
                since_go(view.tick)
            },
            follow: (follow, own),
            finished: race.finished,
            lights,
            hold,
            jump_start: control.jump_start,
            respawn_press: f32::from(control.respawn_held.min(RESPAWN_HOLD_TICKS)) / f32::from(RESPAWN_HOLD_TICKS),
            against_track,
            stuck,
            reset_hint: None,
            arrow,
        })
    }
}

/// Whether a car is going nowhere: on its side or roof (`up_y`, its up axis's height), or
/// crawling (`speed`, m/s) where it may not be (`astray`: off the track).
fn is_stuck(up_y: f32, speed: f32, astray: bool) -> bool {
    up_y < 0.3 || (astray && speed.abs() < CRAWLING)
}

/// The hint a stuck car's player sees, naming the first key bound to the respawn (winit's
/// names read as a keycap: `KeyR` as R, `Digit1` as 1).
pub fn reset_hint(keys: &[String]) -> String {
    match keys.first() {
        Some(key) => {
            let cap = key
                .strip_prefix("Key")
                .or_else(|| key.strip_prefix("Digit"))
                .unwrap_or(key);
            format!("Stuck? Hold {cap} to reset the car")
        }
        None => "Stuck? Bind a key to \"respawn\" in the settings to reset the car".into(),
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

/// Text with a dark backing box, centred at `at`.
fn banner(painter: &egui::Painter, at: Pos2, text: &str, size: f32, color: Color32) {
    let galley = painter.layout_no_wrap(text.to_string(), FontId::proportional(size), color);
    let rect = egui::Rect::from_center_size(at, galley.size()).expand2(Vec2::new(14.0, 6.0));
    painter.rect_filled(rect, 8.0, Color32::from_black_alpha(180));
    painter.galley(rect.min + Vec2::new(14.0, 6.0), galley, color);
}

/// The start lights: three lamps, red while lit, all green at GO.
fn start_lights(painter: &egui::Painter, screen: egui::Rect, lit: u8) {
    let r = (screen.height() * 0.045).clamp(16.0, 40.0);
    let centre = Pos2::new(screen.center().x, screen.top() + screen.height() * 0.16);
    let housing = egui::Rect::from_center_size(centre, Vec2::new(r * 8.0, r * 2.8));
    painter.rect_filled(housing, r * 0.5, Color32::from_rgb(20, 20, 22));
    painter.rect_stroke(
        housing,
        r * 0.5,
        Stroke::new(2.0, Color32::from_gray(90)),
        egui::StrokeKind::Outside,
    );
    for k in 0..3u8 {
        let at = centre + Vec2::new((f32::from(k) - 1.0) * r * 2.5, 0.0);
        let color = match lit {
            0 => Color32::from_rgb(40, 230, 60),
            n if k < n => Color32::from_rgb(235, 30, 25),
            _ => Color32::from_rgb(60, 20, 20),
        };
        painter.circle_filled(at, r, color);
        painter.circle_stroke(at, r, Stroke::new(2.0, Color32::from_gray(40)));
    }
    if lit == 0 {
        banner(
            painter,
            centre + Vec2::new(0.0, r * 3.2),
            "GO!",
            r * 1.6,
            Color32::from_rgb(60, 240, 80),
        );
    } else {
        banner(
            painter,
            centre + Vec2::new(0.0, r * 2.4),
            "rev: hold throttle AND brake",
            r * 0.55,
            Color32::from_gray(230),
        );
    }
}

/// An arrow at the top of the screen pointing toward `angle` (rad from straight ahead,
/// positive to the right).
fn pointer(painter: &egui::Painter, screen: egui::Rect, angle: f32) {
    let centre = Pos2::new(screen.center().x, screen.top() + screen.height() * 0.36);
    let r = (screen.height() * 0.05).clamp(18.0, 48.0);
    let (s, c) = (libm::sinf(angle), libm::cosf(angle));
    // Screen y grows downward: "ahead" is up.
    let rot = |x: f32, y: f32| centre + Vec2::new(x * c - y * s, x * s + y * c);
    let tip = rot(0.0, -r);
    let left = rot(-r * 0.6, r * 0.6);
    let notch = rot(0.0, r * 0.25);
    let right = rot(r * 0.6, r * 0.6);
    let color = Color32::from_rgb(255, 200, 0);
    painter.add(egui::Shape::convex_polygon(
        vec![tip, right, notch],
        color,
        Stroke::NONE,
    ));
    painter.add(egui::Shape::convex_polygon(vec![tip, notch, left], color, Stroke::NONE));
    painter.add(egui::Shape::closed_line(
        vec![tip, right, notch, left],
        Stroke::new(2.0, Color32::BLACK),
    ));
    painter.text(
        centre + Vec2::new(0.0, r * 1.1),
        Align2::CENTER_TOP,
        "next gate",
        FontId::proportional(16.0),
        Color32::WHITE,
    );
}

/// The start, holds, wrong-way warning and the pointer to the next gate.
fn race_control(painter: &egui::Painter, screen: egui::Rect, hud: &HudData, wrong_way: bool) {
    if let Some(lit) = hud.lights {
        start_lights(painter, screen, lit);
    }
    let mid = Pos2::new(screen.center().x, screen.top() + screen.height() * 0.52);
    let red = Color32::from_rgb(255, 70, 50);
    match hud.hold {
        Some(Hold::JumpStart(left)) => {
            banner(painter, mid, &format!("JUMP START: held {left:.1} s"), 30.0, red);
        }
        Some(Hold::Respawn(left)) => {
            banner(
                painter,
                mid,
                &format!("Back on track in {left:.1} s"),
                26.0,
                Color32::WHITE,
            );
        }
        Some(Hold::Grid) if hud.jump_start => {
            banner(painter, mid, "JUMP START: you will be held 3 s after GO", 26.0, red);
        }
        _ => {}
    }
    if hud.respawn_press > 0.0 && hud.hold.is_none() {
        let bar = egui::Rect::from_center_size(mid + Vec2::new(0.0, 40.0), Vec2::new(220.0, 14.0));
        painter.rect_filled(bar, 4.0, Color32::from_black_alpha(180));
        let mut fill = bar.shrink(2.0);
        fill.set_width(fill.width() * hud.respawn_press.clamp(0.0, 1.0));
        painter.rect_filled(fill, 3.0, Color32::from_rgb(255, 200, 0));
        painter.text(
            bar.center_top(),
            Align2::CENTER_BOTTOM,
            "respawning...",
            FontId::proportional(16.0),
            Color32::WHITE,
        );
    }
    if let (Some(hint), None, true) = (&hud.reset_hint, hud.hold, hud.respawn_press == 0.0) {
        banner(
            painter,
            Pos2::new(screen.center().x, screen.top() + screen.height() * 0.62),
            hint,
            24.0,
            Color32::from_rgb(255, 200, 0),
        );
    }
    if wrong_way {
        banner(
            painter,
            Pos2::new(screen.center().x, screen.top() + screen.height() * 0.24),
            "WRONG WAY",
            44.0,
            red,
        );
    }
    if let Some(angle) = hud.arrow {
        pointer(painter, screen, angle);
    }
}

/// The minimap in `rect`: the track's line (or gates), every car as a dot in its colour, the
/// followed car larger. North (+z) is up, +x to the left as seen from above.
fn minimap(painter: &egui::Painter, rect: egui::Rect, hud: &HudData) {
    if hud.outline.is_empty() {
        return;
    }
    let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
    for p in hud.outline.iter().chain(hud.cars_xz.iter().map(|(_, p)| p)) {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    let span = (hi[0] - lo[0]).max(hi[1] - lo[1]).max(1.0);
    let inner = rect.shrink(10.0);
    let scale = inner.width().min(inner.height()) / span;
    let centre = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
    // Seen from above with +z up the screen, +x (the cars' left) is to the screen's left.
    let at = |p: &[f32; 2]| inner.center() + Vec2::new(-(p[0] - centre[0]) * scale, -(p[1] - centre[1]) * scale);
    painter.rect_filled(rect, 8.0, Color32::from_black_alpha(150));
    if hud.outline_is_line {
        let mut points: Vec<Pos2> = hud.outline.iter().map(at).collect();
        points.push(at(&hud.outline[0]));
        painter.add(egui::Shape::line(points, Stroke::new(5.0, Color32::from_gray(200))));
    } else {
        for g in &hud.outline {
            painter.circle_stroke(at(g), 5.0, Stroke::new(2.0, Color32::from_rgb(255, 210, 0)));
        }
    }
    for &(slot, ref p) in &hud.cars_xz {
        let color = hud.tower.iter().find(|l| l.slot == slot).map_or(Color32::WHITE, |l| {
            Color32::from_rgb(l.color[0], l.color[1], l.color[2])
        });
        let followed = slot == hud.follow.0;
        let r = if followed { 6.0 } else { 4.0 };
        painter.circle_filled(at(p), r, color);
        if followed {
            painter.circle_stroke(at(p), r + 1.5, Stroke::new(2.0, Color32::WHITE));
        }
    }
}

/// The standings tower from `top_left` down: position, colour, name, interval; at most
/// [`TOWER_ROWS`] rows, the followed car always among them.
fn tower(painter: &egui::Painter, top_left: Pos2, lines: &[TowerLine]) {
    let mut shown: Vec<&TowerLine> = lines.iter().take(TOWER_ROWS).collect();
    if let Some(own) = lines.iter().skip(TOWER_ROWS).find(|l| l.followed) {
        shown.pop();
        shown.push(own);
    }
    let row_h = 21.0;
    let width = 250.0;
    for (k, line) in shown.iter().enumerate() {
        let rect = egui::Rect::from_min_size(
            top_left + Vec2::new(0.0, k as f32 * row_h),
            Vec2::new(width, row_h - 1.0),
        );
        let backing = if line.followed {
            Color32::from_rgba_unmultiplied(255, 210, 0, 90)
        } else {
            Color32::from_black_alpha(160)
        };
        painter.rect_filled(rect, 3.0, backing);
        let y = rect.center().y;
        let font = FontId::proportional(14.0);
        painter.text(
            Pos2::new(rect.left() + 24.0, y),
            Align2::RIGHT_CENTER,
            line.position.to_string(),
            font.clone(),
            Color32::WHITE,
        );
        let [r, g, b] = line.color;
        painter.rect_filled(
            egui::Rect::from_center_size(Pos2::new(rect.left() + 36.0, y), Vec2::new(8.0, 14.0)),
            1.0,
            Color32::from_rgb(r, g, b),
        );
        let name: String = line.name.chars().take(14).collect();
        painter.text(
            Pos2::new(rect.left() + 46.0, y),
            Align2::LEFT_CENTER,
            name,
            font.clone(),
            Color32::WHITE,
        );
        painter.text(
            Pos2::new(rect.right() - 8.0, y),
            Align2::RIGHT_CENTER,
            &line.gap,
            FontId::monospace(13.0),
            Color32::from_gray(220),
        );
    }
}

/// The speedometer and the rev counter, bottom right, the gear between them.
fn instruments(painter: &egui::Painter, screen: egui::Rect, hud: &HudData) {
    let radius = (screen.height() * 0.14).clamp(50.0, 140.0);
    let base = Pos2::new(screen.right() - radius * 1.15, screen.bottom() - radius * 1.1);
    dial(
        painter,
        base,
        radius,
        hud.speed_kmh / hud.speedo_max_kmh,
        None,
        "km/h",
        &format!("{:.0}", hud.speed_kmh),
    );
    let tacho = base - Vec2::new(radius * 2.25, 0.0);
    let (rpm, max_rpm) = hud.rpm;
    dial(
        painter,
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
}

/// The race panel, top left: position, lap, time, last and best laps (and the ghost's);
/// where it is, for what goes under it.
fn race_panel(painter: &egui::Painter, screen: egui::Rect, hud: &HudData) -> egui::Rect {
    // Race panel, top left.
    let panel = egui::Rect::from_min_size(screen.min + Vec2::new(12.0, 12.0), Vec2::new(250.0, 118.0));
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
    let lap_time = |t: Option<f32>| t.map_or_else(|| "-".to_string(), race_time);
    let ghost = hud
        .ghost_lap_s
        .map_or_else(String::new, |g| format!("   GHOST {}", race_time(g)));
    line(
        88.0,
        format!(
            "LAST {}   BEST {}{ghost}",
            lap_time(hud.last_lap_s),
            lap_time(hud.best_lap_s)
        ),
        15.0,
        Color32::from_gray(210),
    );
    panel
}

/// Draws the HUD over the whole screen; `wrong_way` once the car has driven against the track
/// for a moment (see [`Lasting`]).
pub fn draw(
    ctx: &egui::Context,
    hud: &HudData,
    net: &NetLine,
    notices: &[(Instant, String)],
    fps: f32,
    wrong_way: bool,
) {
    let painter = ctx.layer_painter(egui::LayerId::new(egui::Order::Background, egui::Id::unique("hud")));
    let screen = ctx.content_rect();
    instruments(&painter, screen, hud);
    let panel = race_panel(&painter, screen, hud);
    tower(
        &painter,
        egui::Pos2::new(panel.left(), panel.bottom() + 8.0),
        &hud.tower,
    );
    if let Some(d) = hud.split_s {
        let (text, color) = if d <= 0.0 {
            (format!("-{:.2}", -d), Color32::from_rgb(80, 230, 90))
        } else {
            (format!("+{d:.2}"), Color32::from_rgb(255, 80, 60))
        };
        banner(
            &painter,
            Pos2::new(screen.center().x, screen.top() + screen.height() * 0.1),
            &text,
            26.0,
            color,
        );
    }
    if !hud.follow.1 {
        painter.text(
            Pos2::new(screen.center().x, screen.top() + 16.0),
            Align2::CENTER_TOP,
            format!("watching car {} (Tab: next car)", hud.follow.0 + 1),
            FontId::proportional(18.0),
            Color32::WHITE,
        );
    }
    let map = 190.0f32.min(screen.height() * 0.3);
    minimap(
        &painter,
        egui::Rect::from_min_size(
            Pos2::new(screen.left() + 12.0, screen.bottom() - 44.0 - map),
            Vec2::splat(map),
        ),
        hud,
    );
    race_control(&painter, screen, hud, wrong_way);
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
            Pos2::new(screen.left() + 24.0 + map, rect.top() - 8.0 - 22.0 * k as f32),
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

    #[test]
    fn a_car_on_its_roof_or_crawling_off_the_track_is_stuck_and_told_its_key() {
        assert!(is_stuck(-0.9, 0.0, false), "on its roof");
        assert!(is_stuck(0.1, 12.0, false), "on its side, sliding");
        assert!(is_stuck(1.0, 0.5, true), "crawling off the track");
        assert!(!is_stuck(1.0, 0.5, false), "waiting on the track");
        assert!(!is_stuck(1.0, 15.0, true), "driving back across the grass");
        let keys = |k: &[&str]| k.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(
            reset_hint(&keys(&["Backspace", "Enter"])),
            "Stuck? Hold Backspace to reset the car"
        );
        assert_eq!(reset_hint(&keys(&["KeyR"])), "Stuck? Hold R to reset the car");
        assert!(reset_hint(&[]).contains("settings"));
    }
}
