//! The keyboard-driving window test's driver: from what the window's `--telemetry` log says
//! about the followed car, the arrow keys a driver looking at the screen would hold. Shared so
//! the same driver is checked headless (tests/core/keyboard_driver.rs, with a reaction lag and
//! from a stuck start) and used on the real window (tests/render.rs).
#![allow(dead_code)]

use glam::Vec2;

/// The followed car as one line of the window's `--telemetry` log tells it.
#[derive(Debug, Clone, serde::Deserialize)]
pub struct Reading {
    pub tick: u32,
    pub x: f32,
    pub z: f32,
    pub fx: f32,
    pub fz: f32,
    /// The car's up axis, vertical part: below 0.5 it lies on its side or roof.
    pub uy: f32,
    pub kmh: f32,
    pub laps: u8,
    pub finished: bool,
    pub respawns: u16,
    pub jump_start: bool,
}

/// Ticks (60 a second) below 3 km/h after the start before the driver calls itself stuck.
const STUCK_TICKS: u32 = 60;
/// Ticks it then backs up, steering the nose toward the line.
const BACK_UP_TICKS: u32 = 120;
/// Seconds ahead the driver reckons where the car will be.
const ANTICIPATE_S: f32 = 0.45;
/// How far along the line it aims: this many metres plus this many seconds at its speed.
const LOOK_M: f32 = 8.0;
const LOOK_S: f32 = 0.5;

/// Speeds it holds.
const STRAIGHT_KMH: f32 = 70.0;
const BEND_KMH: f32 = 45.0;

/// Ticks after GO before a standstill counts (the car is still pulling away).
const LAUNCH_TICKS: u32 = 180;

/// Steers toward the racing line 14 m ahead, holds about 70 km/h on the straights and 45 in
/// the bends, revs on the brake before GO, and backs out when it has run into something (a
/// driver at a low frame rate can miss a turn-in: CI once left it nose against the ramp's side).
pub struct KeyboardDriver {
    line: Vec<Vec2>,
    go_tick: u32,
    /// Tick since which the car has stood still, after the launch.
    still_since: Option<u32>,
    /// Backing up until this tick.
    backing_until: Option<u32>,
    /// The reading before the newest one (for the yaw rate).
    previous: Option<Reading>,
}

impl KeyboardDriver {
    pub fn new(line: Vec<Vec2>, go_tick: u32) -> KeyboardDriver {
        KeyboardDriver {
            line,
            go_tick,
            still_since: None,
            backing_until: None,
            previous: None,
        }
    }

    /// The X key names to hold after `car`.
    pub fn keys(&mut self, car: &Reading) -> Vec<&'static str> {
        if car.tick < self.go_tick {
            return vec!["Up", "Down"];
        }
        let mut at = Vec2::new(car.x, car.z);
        let mut forward = Vec2::new(car.fx, car.fz).normalize_or_zero();
        // What the driver sees is some frames old and the keys take a while to act: steer from
        // where the car will be in a moment, on its present speed and turn.
        let yaw_rate = match &self.previous {
            Some(p) if car.tick > p.tick => {
                let before = Vec2::new(p.fx, p.fz).normalize_or_zero();
                before.angle_to(forward) / ((car.tick - p.tick) as f32 / 60.0)
            }
            _ => 0.0,
        };
        self.previous = Some(car.clone());
        let speed = car.kmh / 3.6;
        at += forward * speed * ANTICIPATE_S;
        forward = Vec2::from_angle(yaw_rate * ANTICIPATE_S).rotate(forward);
        // Car frame: +x is left, so right is (-fz, fx) over the ground.
        let right = Vec2::new(-forward.y, forward.x);
        let to = (self.ahead(at, LOOK_M + speed.abs() * LOOK_S) - at).normalize_or_zero();
        let side = to.dot(right);

        if car.uy < 0.5 {
            // On its side or roof (a car that leaves the ramp's side fast can roll): the
            // righting key, as a player would.
            self.still_since = None;
            self.backing_until = None;
            return vec!["r"];
        }
        if let Some(until) = self.backing_until {
            if car.tick < until {
                // Backing up swings the nose the other way from the steering.
                let steer = if side > 0.0 { "Left" } else { "Right" };
                return vec!["Down", steer];
            }
            self.backing_until = None;
            self.still_since = None;
        }
        if car.tick >= self.go_tick + LAUNCH_TICKS && car.kmh.abs() < 3.0 {
            let since = *self.still_since.get_or_insert(car.tick);
            if car.tick >= since + STUCK_TICKS {
                self.backing_until = Some(car.tick + BACK_UP_TICKS);
                return vec!["Down"];
            }
        } else {
            self.still_since = None;
        }

        let bend = (self.ahead(at, 10.0) - at)
            .normalize_or_zero()
            .angle_to((self.ahead(at, 40.0) - self.ahead(at, 10.0)).normalize_or_zero());
        let target_kmh = if bend.abs() > 0.35 { BEND_KMH } else { STRAIGHT_KMH };
        let mut keys = Vec::new();
        if side > 0.06 {
            keys.push("Right");
        } else if side < -0.06 {
            keys.push("Left");
        }
        if car.kmh < target_kmh - 2.0 {
            keys.push("Up");
        } else if car.kmh > target_kmh + 8.0 {
            keys.push("Down");
        }
        keys
    }

    /// The point of the racing line `metres` along it from the point nearest `at`.
    fn ahead(&self, at: Vec2, metres: f32) -> Vec2 {
        let line = &self.line;
        let nearest = (0..line.len())
            .min_by(|&a, &b| line[a].distance(at).total_cmp(&line[b].distance(at)))
            .unwrap();
        let (mut i, mut left) = (nearest, metres);
        while left > 0.0 {
            let j = (i + 1) % line.len();
            left -= line[i].distance(line[j]);
            i = j;
        }
        line[i]
    }
}
