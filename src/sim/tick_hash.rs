//! The cheap per-tick hash's reading of the sim's own state: every field that evolves, fed as
//! raw bits into a [`StreamHasher`] by hand rather than through serde (serde's per-field calls
//! cost more than the whole rest of the hash). Each struct is destructured without `..`, so a
//! field added to it does not compile until it is hashed here or named as left out.
//! May import: sim::{hash, vehicle, bot, race, race_control, track}.

use crate::sim::bot::BotState;
use crate::sim::hash::StreamHasher;
use crate::sim::race::{CarRace, RaceState};
use crate::sim::race_control::{Anchor, CarControl, HoldReason};
use crate::sim::track::CheckpointOrder;
use crate::sim::vehicle::{CarState, WheelState};

/// A car's drivetrain, controls and wheels, and its bot.
pub fn feed_car(h: &mut StreamHasher, car: &CarState, bot: &BotState) {
    let CarState {
        body: _, // a handle into the body set, fixed for the race; the body is hashed itself
        steer,
        throttle,
        brake,
        handbrake,
        gear,
        clutch,
        engine_rpm,
        prev_buttons,
        wheels,
    } = car;
    h.floats(&[*steer, *throttle, *brake, *handbrake, *clutch, *engine_rpm]);
    h.array(&[*gear as u8, *prev_buttons, wheels.len() as u8]);
    for wheel in wheels {
        let WheelState {
            omega,
            spin_angle,
            steer_angle,
            compression,
            load,
            contact,
            surface,
        } = wheel;
        h.floats(&[*omega, *spin_angle, *steer_angle, *compression, *load]);
        h.array(&[u8::from(*contact)]);
        h.array(&surface.to_le_bytes());
    }
    let BotState {
        waypoint,
        stuck_ticks,
        recover_ticks,
        shift_cooldown,
        upside_ticks,
        backouts,
    } = bot;
    for v in [waypoint, stuck_ticks, recover_ticks, shift_cooldown, upside_ticks] {
        h.array(&v.to_le_bytes());
    }
    h.array(&[*backouts]);
}

/// Race progress of every car and the finish order.
pub fn feed_race(h: &mut StreamHasher, race: &RaceState) {
    let RaceState {
        laps,
        checkpoints,
        order,
        cars,
        finish_order,
        over,
    } = race;
    let order = match order {
        CheckpointOrder::Sequential => 0,
        CheckpointOrder::Random => 1,
    };
    h.array(&[*laps, *checkpoints, order, u8::from(*over), cars.len() as u8]);
    for car in cars {
        let CarRace {
            laps,
            passed,
            finished,
            finish_tick,
            retired,
            progress_ticks,
        } = car;
        h.array(&[*laps, u8::from(*finished), u8::from(*retired)]);
        h.array(&passed.to_le_bytes());
        h.array(&finish_tick.to_le_bytes());
        h.array(&(progress_ticks.len() as u32).to_le_bytes());
        h.u32s(progress_ticks);
    }
    h.array(&(finish_order.len() as u32).to_le_bytes());
    h.bytes(finish_order);
}

/// One car's race-control record.
pub fn feed_control(h: &mut StreamHasher, control: &CarControl) {
    let CarControl {
        held_until,
        jump_start,
        respawn_held,
        respawns,
        penalty_ticks,
        anchor,
        reason,
    } = control;
    h.array(&held_until.to_le_bytes());
    h.array(&penalty_ticks.to_le_bytes());
    h.array(&respawn_held.to_le_bytes());
    h.array(&respawns.to_le_bytes());
    let anchor = match anchor {
        Anchor::Grid => [0, 0],
        Anchor::Checkpoint(i) => [1, *i],
        Anchor::Finish => [2, 0],
    };
    let reason = match reason {
        HoldReason::Start => 0,
        HoldReason::JumpStart => 1,
        HoldReason::Respawn => 2,
    };
    h.array(&[u8::from(*jump_start), anchor[0], anchor[1], reason]);
}
