//! Deterministic drivers computed from simulation state only. A bot follows the track's
//! racing line (sequential tracks) or heads for the nearest remaining gate (random tracks),
//! picks a speed for the corner ahead, shifts by rpm, reverses out when stuck (and respawns when
//! that keeps failing) and asks for the
//! righting force when on its roof. Its memory is `BotState`, part of the hashed sim state.
//! May import: glam, libm, serde, sim::{input}.

use glam::Vec3;
use serde::{Deserialize, Serialize};

use crate::sim::input::{PlayerInput, BUTTON_RESPAWN, BUTTON_RIGHTING, BUTTON_SHIFT_DOWN, BUTTON_SHIFT_UP};

/// Ticks below walking speed with the throttle open before a bot backs out.
const STUCK_TICKS: u16 = 100;
/// Ticks a bot reverses when backing out.
const RECOVER_TICKS: u16 = 80;
/// Back-outs without reaching its next waypoint (or getting up to speed) after which a bot
/// gives up and holds the respawn button: pinned against a rail on the outside of a hairpin,
/// it backed out and drove into the rail again for good.
const GIVE_UP_BACKOUTS: u8 = 3;
/// Speed (m/s) at which a bot is going somewhere again: its back-outs are forgotten.
const FREE_SPEED: f32 = 8.0;
/// Ticks between two gear changes.
const SHIFT_COOLDOWN: u16 = 18;
/// Ticks on its side or roof before a bot asks for the righting force.
const UPSIDE_TICKS: u16 = 30;
/// Deceleration a bot plans with when braking for a corner (m/s^2).
const PLANNED_DECELERATION: f32 = 6.0;
/// Speed of a bot that has finished (m/s).
const COOL_DOWN_SPEED: f32 = 10.0;
/// Lateral acceleration a bot plans corners with (m/s^2).
const LATERAL_GRIP: f32 = 7.0;
/// A bot slower than this (m/s) this far below its racing line (m), or this far from it over
/// the ground, has fallen off the road (a raised bend, a bridge): it holds the respawn button.
const LOST_SPEED: f32 = 4.0;
const LOST_BELOW: f32 = 2.5;
const LOST_AWAY: f32 = 30.0;
/// Top speed a bot aims for (m/s).
const MAX_SPEED: f32 = 60.0;
/// Racing-line points a bot looks ahead when planning its speed.
const LOOKAHEAD_POINTS: u16 = 8;
/// Steering angle times speed beyond which more lock only drags (rad m/s).
const MAX_USEFUL_STEER: f32 = 4.0;

/// Angle between two directions (rad, 0..pi).
fn angle_between(a: Vec3, b: Vec3) -> f32 {
    libm::atan2f(a.cross(b).length(), a.dot(b))
}

/// Speed allowed now so that braking at the planned rate reaches `speed` within `distance`.
fn brake_to(speed: f32, distance: f32) -> f32 {
    (speed * speed + 2.0 * PLANNED_DECELERATION * distance).sqrt()
}

/// Speed through a gate followed by a turn of `turn` radians.
fn corner_speed(turn: f32, slow: f32) -> f32 {
    let straightness = libm::cosf(turn.min(core::f32::consts::FRAC_PI_2));
    slow + (MAX_SPEED * 0.6 - slow) * straightness * straightness
}

/// A bot's memory.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BotState {
    /// Index of the racing-line point it heads for.
    pub waypoint: u16,
    /// Ticks it has been stuck.
    pub stuck_ticks: u16,
    /// Ticks of reversing left.
    pub recover_ticks: u16,
    /// Ticks until it may shift again.
    pub shift_cooldown: u16,
    /// Ticks it has been on its side or roof.
    pub upside_ticks: u16,
    /// Back-outs since it last reached a waypoint or got up to speed.
    pub backouts: u8,
}

/// Where a bot is going this tick.
pub enum Route<'a> {
    /// Follow a closed racing line.
    Line(&'a [Vec3]),
    /// Go to `target`, then on toward `after`.
    Goal {
        /// The next gate's centre.
        target: Vec3,
        /// Where it goes after that.
        after: Vec3,
    },
}

/// What a bot sees of its car.
pub struct BotView {
    /// Chassis position.
    pub position: Vec3,
    /// Forward axis.
    pub forward: Vec3,
    /// Left axis.
    pub left: Vec3,
    /// Up axis.
    pub up: Vec3,
    /// Forward speed (m/s).
    pub speed: f32,
    /// Current gear.
    pub gear: i8,
    /// Highest gear.
    pub top_gear: i8,
    /// Engine rpm, and its working range.
    pub rpm: f32,
    /// Lowest working rpm.
    pub min_rpm: f32,
    /// Highest rpm.
    pub max_rpm: f32,
    /// Largest wheel steering angle (rad).
    pub max_steer: f32,
    /// Whether the car has finished the race.
    pub finished: bool,
}

fn flat(v: Vec3) -> Vec3 {
    Vec3::new(v.x, 0.0, v.z)
}

impl BotState {
    /// A bot's memory once its car was put back on the track: it looks for its nearest
    /// waypoint again.
    pub fn after_respawn() -> BotState {
        BotState {
            waypoint: u16::MAX,
            ..BotState::default()
        }
    }

    /// Whether a state from outside (a snapshot) holds timers a bot itself could have set: a
    /// back-out or a gear change's wait no longer than their own (a hostile snapshot could
    /// otherwise make a bot reverse for eighteen minutes).
    pub fn is_sound(&self) -> bool {
        self.recover_ticks <= RECOVER_TICKS && self.shift_cooldown <= SHIFT_COOLDOWN
    }

    /// Picks the waypoint nearest to `position`.
    fn nearest(line: &[Vec3], position: Vec3) -> u16 {
        let mut best = (f32::INFINITY, 0u16);
        for (i, p) in line.iter().enumerate() {
            let d = flat(*p - position).length_squared();
            if d < best.0 {
                best = (d, i as u16);
            }
        }
        best.1
    }

    /// This tick's controls.
    pub fn drive(&mut self, view: &BotView, route: Route<'_>) -> PlayerInput {
        let mut input = PlayerInput::default();
        let mut lost = false;
        let (target, wanted) = match route {
            Route::Goal { target, after } => {
                let to = flat(target - view.position);
                let turn = angle_between(to, flat(after - target));
                // Through the gate and on: the sharper the turn after it, the slower.
                let corner = corner_speed(turn, 12.0);
                (target, brake_to(corner, to.length()))
            }
            Route::Line(line) => {
                let n = line.len() as u16;
                if self.waypoint >= n || flat(line[self.waypoint as usize] - view.position).length() > 80.0 {
                    self.waypoint = Self::nearest(line, view.position);
                }
                // Advance once the waypoint is close or its plane has been crossed.
                for _ in 0..n {
                    let here = line[self.waypoint as usize];
                    let next = line[((self.waypoint + 1) % n) as usize];
                    let to = flat(here - view.position);
                    if to.length() < 8.0 || to.dot(flat(next - here)) < 0.0 {
                        self.waypoint = (self.waypoint + 1) % n;
                        self.backouts = 0;
                    } else {
                        break;
                    }
                }
                let at = |k: u16| line[((self.waypoint + k) % n) as usize];
                let goal = at(0);
                lost = libm::fabsf(view.speed) < LOST_SPEED
                    && (goal.y - view.position.y > LOST_BELOW || flat(goal - view.position).length() > LOST_AWAY);
                // Aim a little ahead on the line so the car cuts smoothly toward it.
                let here = at(0);
                let aim = if flat(here - view.position).length() < 14.0 {
                    at(1)
                } else {
                    here
                };
                // Plan the speed over the next points: each bend allows a speed for its radius,
                // reachable by braking over the distance to it.
                let mut wanted = f32::INFINITY;
                let mut distance = flat(here - view.position).length();
                for k in 0..LOOKAHEAD_POINTS.min(n) {
                    let (a, b, c) = (at(k), at(k + 1), at(k + 2));
                    let leg = flat(b - a).length();
                    let turn = angle_between(flat(b - a), flat(c - b));
                    let radius = if turn > 1e-4 { leg / turn } else { 1.0e6 };
                    let bend = (LATERAL_GRIP * radius).sqrt().min(MAX_SPEED);
                    wanted = wanted.min(brake_to(bend, distance));
                    distance += leg;
                }
                (aim, wanted)
            }
        };

        let to = flat(target - view.position);
        let heading = libm::atan2f(to.dot(view.left), to.dot(view.forward));
        let mut wanted = wanted;
        if view.finished {
            // A cool-down lap instead of parking on the racing line in everyone's way.
            wanted = wanted.min(COOL_DOWN_SPEED);
        }
        let error = libm::fabsf(heading);
        if error > 0.5 {
            wanted = wanted.min(6.0 + 8.0 / error);
        }

        // Stuck: going nowhere with the throttle asked for.
        if self.recover_ticks == 0 && libm::fabsf(view.speed) < 0.8 {
            self.stuck_ticks = self.stuck_ticks.saturating_add(1);
        } else {
            self.stuck_ticks = 0;
        }
        if self.stuck_ticks > STUCK_TICKS {
            self.stuck_ticks = 0;
            self.recover_ticks = RECOVER_TICKS;
            self.backouts = self.backouts.saturating_add(1);
        }
        if libm::fabsf(view.speed) > FREE_SPEED {
            self.backouts = 0;
        }
        // Held until the respawn comes (once per press) and the car is going again.
        lost |= self.backouts >= GIVE_UP_BACKOUTS;
        let reversing = self.recover_ticks > 0;
        self.recover_ticks = self.recover_ticks.saturating_sub(1);

        // Past a few degrees of slip a tyre only drags: the faster, the less lock is useful.
        let useful = (MAX_USEFUL_STEER / libm::fabsf(view.speed).max(1.0)).clamp(0.12, view.max_steer);
        let limit = useful / view.max_steer;
        let steer = (-heading / view.max_steer * 1.6).clamp(-limit, limit);
        if reversing {
            input.steer = (-steer * 127.0) as i8;
            if view.gear < 0 {
                input.throttle = 200;
            } else if view.speed > 1.0 {
                input.brake = 255;
            }
        } else {
            input.steer = (steer * 127.0) as i8;
            if view.speed < wanted {
                input.throttle = (((wanted - view.speed) * 60.0).clamp(80.0, 255.0)) as u8;
            } else if view.speed > wanted + 1.5 {
                input.brake = (((view.speed - wanted) * 50.0).clamp(40.0, 255.0)) as u8;
            }
        }

        // Gears.
        self.shift_cooldown = self.shift_cooldown.saturating_sub(1);
        if self.shift_cooldown == 0 {
            let span = view.max_rpm - view.min_rpm;
            let shift = if reversing {
                (view.gear > -1 && view.speed < 1.0).then_some(BUTTON_SHIFT_DOWN)
            } else if view.gear < 1 || (view.rpm > view.min_rpm + 0.9 * span && view.gear < view.top_gear) {
                Some(BUTTON_SHIFT_UP)
            } else if view.rpm < view.min_rpm + 0.35 * span && view.gear > 1 {
                Some(BUTTON_SHIFT_DOWN)
            } else {
                None
            };
            if let Some(button) = shift {
                input.buttons |= button;
                self.shift_cooldown = SHIFT_COOLDOWN;
            }
        }

        // On its side or roof.
        if view.up.y < 0.3 {
            self.upside_ticks = self.upside_ticks.saturating_add(1);
        } else {
            self.upside_ticks = 0;
        }
        if self.upside_ticks > UPSIDE_TICKS {
            input.buttons |= BUTTON_RIGHTING;
        }
        if lost && !view.finished {
            input.buttons |= BUTTON_RESPAWN;
        }
        input
    }
}
