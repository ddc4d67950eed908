//! [`HostPlan`]: what a host races and how, the one description every way of hosting uses (the
//! `host` command, the window's host and local-race screens, the in-process harness): the track
//! and laps, the cars (player slots, then bots), the start, the event, the join code, discovery,
//! when to start, and the session's settings; and the race and session it makes.
//! May import: peer::error, net::session, sim::{race, race_control, setup}, assets.

use crate::assets::Assets;
use crate::net::session::{AwayPolicy, KickTarget, Session, SessionConfig};
use crate::peer::error::LanError;
use crate::sim::race::RaceType;
use crate::sim::race_control::StartRules;
use crate::sim::setup::SetupDesc;
use crate::sim::setup::MAX_SLOTS;

/// What a host races and how.
#[derive(Clone, Debug, PartialEq)]
pub struct HostPlan {
    /// Track.
    pub track: String,
    /// Laps (the track's default when `None`).
    pub laps: Option<u8>,
    /// How the race starts.
    pub start: StartRules,
    /// Player slots, the host's included: with [`HostPlan::autostart`], how many players the
    /// host waits for.
    pub players: u8,
    /// Bot cars after the players' slots.
    pub bots: u8,
    /// The host's car.
    pub car: String,
    /// The host's nick (in the lobby, in chat, and shown by discovery).
    pub nick: String,
    /// Single race, tournament or knock-out.
    pub race_type: RaceType,
    /// Admit only joiners that know this code (every packet authenticated).
    pub code: Option<String>,
    /// The bot drives the host's car, its inputs sent like a person's.
    pub autopilot: bool,
    /// Answer LAN discovery on this UDP port (none: not discoverable).
    pub discovery_port: Option<u16>,
    /// Start as soon as every player slot is taken and ready (otherwise only when told).
    pub autostart: bool,
    /// Restart the first race once the host's sim reaches this tick, or once it is over if it
    /// ends before (the admin's RESTART; `u32::MAX`: at its end).
    pub restart_at: Option<u32>,
    /// Joiners refused for the whole session (`--kick`).
    pub kick: Vec<KickTarget>,
    /// Deep-hash interval (ticks).
    pub deep_hash_every: u16,
    /// Fixed input delay (none: adapted to the round trip).
    pub input_delay: Option<u8>,
    /// A dropped player's car while it may come back.
    pub away: AwayPolicy,
    /// How long a dropped player may come back (ms).
    pub grace_ms: u64,
    /// A joiner silent this long is away (ms).
    pub timeout_ms: u64,
}

impl Default for HostPlan {
    /// `lockrace host`'s defaults: the circuit for its default laps, a 3 s countdown, two
    /// players, no bots, the coupe, a single race, no code, not discoverable, starting once both
    /// players are in, and the session's defaults.
    fn default() -> Self {
        let session = SessionConfig::default();
        HostPlan {
            track: "circuit".into(),
            laps: None,
            start: StartRules::countdown_seconds(3),
            players: 2,
            bots: 0,
            car: "coupe".into(),
            nick: "host".into(),
            race_type: RaceType::Single,
            code: None,
            autopilot: false,
            discovery_port: None,
            autostart: true,
            restart_at: None,
            kick: Vec::new(),
            deep_hash_every: session.deep_hash_every,
            input_delay: session.input_delay,
            away: session.away,
            grace_ms: session.grace_ms,
            timeout_ms: session.timeout_ms,
        }
    }
}

impl HostPlan {
    /// The race: the player slots (the host's car in each until joiners choose theirs), then
    /// the bots (the asset set's cars in turn), checked against the assets and the grid.
    pub fn setup(&self, assets: &Assets) -> Result<SetupDesc, LanError> {
        let laps = match self.laps {
            Some(laps) => laps,
            None => assets.track(&self.track)?.default_laps,
        };
        assets.car(&self.car)?;
        check_grid(assets, &self.track, self.players, self.bots)?;
        let names: Vec<String> = assets.cars.keys().cloned().collect();
        let mut cars: Vec<(String, bool)> = vec![(self.car.clone(), false); self.players as usize];
        cars.extend((0..self.bots).map(|i| (names[i as usize % names.len()].clone(), true)));
        let desc = SetupDesc {
            track: self.track.clone(),
            laps,
            cars,
            start: self.start,
        };
        assets.setup_of(&desc)?;
        Ok(desc)
    }

    /// The session's settings for this plan with these assets (`session_id`: random per
    /// session in the apps, so stray packets of an earlier session on the same port are dropped).
    pub fn session_config(&self, assets: &Assets, session_id: u32) -> SessionConfig {
        SessionConfig {
            assets: assets.fingerprint(),
            deep_hash_every: self.deep_hash_every,
            input_delay: self.input_delay,
            session_id,
            known_cars: assets.cars.keys().cloned().collect(),
            join_code: self.code.clone(),
            away: self.away,
            grace_ms: self.grace_ms,
            timeout_ms: self.timeout_ms,
            ..SessionConfig::default()
        }
    }

    /// The host's session for `desc` (from [`HostPlan::setup`], or changed since), driving slot
    /// 0, with this plan's nick and refusals. (The race type is set when the race starts: see
    /// `peer::driver::Driver::host`.)
    pub fn session(&self, config: SessionConfig, desc: SetupDesc) -> Session {
        let mut session = Session::host(config, desc, Some(0));
        session.set_nick(&self.nick);
        if let Some(mut host) = session.as_host() {
            for target in &self.kick {
                host.deny(target.clone());
            }
        }
        session
    }
}

/// At least one player, and `players + bots` cars on the track's grid (at most `MAX_SLOTS`, what
/// a frame carries): the host's check, the CLI's and the window's alike.
#[doc(hidden)]
pub fn check_grid(assets: &Assets, track: &str, players: u8, bots: u8) -> Result<(), LanError> {
    let grid = assets.track(track)?.grid.len().min(MAX_SLOTS);
    if players == 0 || players as usize + bots as usize > grid {
        return Err(LanError::GridFull { players, bots, grid });
    }
    Ok(())
}
