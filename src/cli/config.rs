//! Command-line flags turned into validated configurations: every check of a value that clap's
//! parsers cannot express (nicks, join codes, ranges across flags), with a typed error that
//! names the flag. The commands (`src/commands/`) run what these return.
//! May import: cli, peer::{headless, lan, plan}, net::{session, secure}, sim::{race, race_control}, tools::{tradeoff, synctest}.

use std::net::SocketAddr;
use std::time::Duration;

use thiserror::Error;

use super::{
    AwayArg, BenchNetArgs, BenchTradeoffArgs, HostArgs, JoinArgs, LanArgs, RaceTypeArg, SimArgs, SyncTestArgs,
};
use crate::net::session::{AwayPolicy, KickTarget};
use crate::peer::headless::SimConfig;
use crate::peer::lan::{HostConfig, JoinConfig, Link, SHM_HOST_ENDPOINT};
use crate::peer::plan::HostPlan;
use crate::sim::race::RaceType;
use crate::sim::race_control::StartRules;
use crate::tools::synctest::SyncTestConfig;
use crate::tools::tradeoff::{Condition, TradeoffConfig};

/// A flag's value that is out of its allowed range or form.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum ConfigError {
    /// `--nick` is empty, longer than 16 characters, or holds spaces or non-ASCII characters.
    #[error("--nick must be 1 to 16 printable ASCII characters without spaces")]
    Nick,
    /// `--code` is not 6 to 64 letters or digits once dashes and spaces are removed.
    #[error("join code {0:?}: use 6 to 64 letters or digits (dashes and spaces are ignored); shorter codes are guessed too fast")]
    Code(String),
    /// Too many `--kick` flags, or an empty or overlong one.
    #[error("--kick takes a nick, an IP address or slot:N (at most 64 of them, each at most 64 characters)")]
    Kick,
    /// `join` got neither the host's address nor a shared-memory run id with an endpoint.
    #[error("give the host's ADDR:PORT, or --shm RUN_ID with --shm-endpoint N")]
    NoHost,
    /// `lan --timeout` is not between 0.1 and 60 seconds.
    #[error("--timeout must be between 0.1 and 60 seconds")]
    ScanTimeout,
    /// A `--players` value is outside what the benchmark supports.
    #[error("--players values must be between {min} and 16, got {got}")]
    Players {
        /// The smallest value allowed.
        min: u8,
        /// The value given.
        got: u8,
    },
}

impl AwayArg {
    /// The session's policy.
    pub fn policy(self) -> AwayPolicy {
        match self {
            AwayArg::Park => AwayPolicy::Park,
            AwayArg::Hold => AwayPolicy::Hold,
        }
    }
}

/// A `--nick` of 1 to 16 printable ASCII characters without spaces.
pub fn check_nick(nick: &str) -> Result<(), ConfigError> {
    if nick.is_empty() || nick.len() > 16 || !nick.chars().all(|c| c.is_ascii_graphic()) {
        return Err(ConfigError::Nick);
    }
    Ok(())
}

/// A join code from the command line, normalized (upper case, no dashes or spaces).
pub fn check_code(code: &str) -> Result<String, ConfigError> {
    crate::net::secure::normalize_code(code)
        .filter(|c| c.chars().all(|ch| ch.is_ascii_alphanumeric()))
        .ok_or_else(|| ConfigError::Code(code.to_string()))
}

impl SimArgs {
    /// The run configuration these flags describe.
    pub fn to_config(&self) -> SimConfig {
        SimConfig {
            track: self.track.clone(),
            cars: self.cars,
            car_names: self.car_names.clone(),
            all_bots: self.bots,
            laps: self.laps,
            ticks: self.ticks,
            inputs: self.inputs.clone(),
            print_every: self.print_every,
            snapshot_at: self.snapshot_at.clone(),
            assets_dir: None,
            record: self.record.clone(),
            start: StartRules::countdown_seconds(self.countdown),
        }
    }
}

impl HostArgs {
    /// The race type these flags ask for.
    pub fn race_type(&self) -> RaceType {
        match self.race_type {
            RaceTypeArg::Single => RaceType::Single,
            RaceTypeArg::Tournament => RaceType::Tournament { races: self.races },
            RaceTypeArg::Knockout => RaceType::KnockOut,
        }
    }

    /// The host these flags describe; `--code` without a value makes up a code.
    pub fn to_config(&self) -> Result<HostConfig, ConfigError> {
        check_nick(&self.nick)?;
        let link = match &self.shm {
            Some(run) => Link::Shm {
                run: run.clone(),
                endpoint: SHM_HOST_ENDPOINT,
            },
            None => Link::Udp(SocketAddr::new(self.bind, self.port)),
        };
        let code = match self.code.as_deref() {
            None => None,
            Some("") => Some(crate::net::secure::generate_code()),
            Some(c) => Some(check_code(c)?),
        };
        if self.kick.len() > 64 || self.kick.iter().any(|k| k.is_empty() || k.len() > 64) {
            return Err(ConfigError::Kick);
        }
        let plan = HostPlan {
            kick: self.kick.iter().map(|k| KickTarget::parse(k)).collect(),
            restart_at: self.restart_at,
            code,
            away: self.away.policy(),
            grace_ms: self.grace.saturating_mul(1000),
            timeout_ms: self.timeout_ms,
            discovery_port: (!self.no_discovery && self.shm.is_none()).then_some(self.discovery_port),
            nick: self.nick.clone(),
            track: self.track.clone(),
            laps: self.laps,
            start: StartRules::countdown_seconds(self.countdown),
            bots: self.bots,
            players: self.expect_players,
            deep_hash_every: self.deep_hash_every,
            input_delay: self.input_delay,
            car: self.car.clone(),
            autopilot: self.bot,
            race_type: self.race_type(),
            // The command waits for --expect-players.
            autostart: true,
        };
        Ok(HostConfig {
            link,
            // The global --assets DIR, filled in by the binary.
            assets: None,
            plan,
            inject_desync: self.inject_desync,
            max_seconds: self.max_seconds,
            record: self.record.clone(),
        })
    }
}

impl JoinArgs {
    /// The joiner these flags describe.
    pub fn to_config(&self) -> Result<JoinConfig, ConfigError> {
        check_nick(&self.nick)?;
        let (host, link) = match (&self.shm, self.shm_endpoint, self.host) {
            (Some(run), Some(endpoint), _) => (
                Link::shm_host(),
                Some(Link::Shm {
                    run: run.clone(),
                    endpoint,
                }),
            ),
            (None, _, Some(host)) => (host, None),
            _ => return Err(ConfigError::NoHost),
        };
        Ok(JoinConfig {
            host,
            assets: None,
            link,
            nick: self.nick.clone(),
            car: self.car.clone(),
            spectate: self.spectate,
            bot: self.bot,
            inject_desync: self.inject_desync,
            max_seconds: self.max_seconds,
            record: self.record.clone(),
            forensics_dir: self.forensics_dir.clone(),
            code: self.code.as_deref().map(check_code).transpose()?,
            ticket: self.ticket.clone(),
            migrate: !self.no_migrate,
            timeout_ms: self.timeout_ms,
        })
    }
}

impl LanArgs {
    /// Where to ask (the broadcast address and port) and for how long.
    pub fn to_scan(&self) -> Result<(SocketAddr, Duration), ConfigError> {
        if !(self.timeout.is_finite() && (0.1..=60.0).contains(&self.timeout)) {
            return Err(ConfigError::ScanTimeout);
        }
        Ok((
            SocketAddr::new(self.broadcast, self.port),
            Duration::from_secs_f64(self.timeout),
        ))
    }
}

impl SyncTestArgs {
    /// The sync test these flags describe (the grid's size is checked against the track).
    pub fn to_config(&self) -> SyncTestConfig {
        SyncTestConfig {
            track: self.track.clone(),
            cars: self.cars,
            ticks: self.ticks,
            rollback: self.rollback,
        }
    }
}

/// Every `--players` value between `min` and 16.
fn check_players(players: &[u8], min: u8) -> Result<(), ConfigError> {
    match players.iter().find(|p| !(min..=16).contains(*p)) {
        Some(&got) => Err(ConfigError::Players { min, got }),
        None => Ok(()),
    }
}

impl BenchNetArgs {
    /// The player counts to measure, checked.
    pub fn players(&self) -> Result<&[u8], ConfigError> {
        check_players(&self.players, 1)?;
        Ok(&self.players)
    }
}

impl BenchTradeoffArgs {
    /// The trade-off measurement these flags describe: `--latency`, `--jitter` or `--loss`
    /// replace the standard conditions with one custom one.
    pub fn to_config(&self) -> Result<TradeoffConfig, ConfigError> {
        check_players(&self.players, 2)?;
        let mut config = TradeoffConfig {
            players: self.players.clone(),
            condition_players: self.condition_players,
            seconds: self.seconds,
            seed: self.seed,
            link_kbps: self.link_kbps,
            ..TradeoffConfig::default()
        };
        if self.latency.is_some() || self.jitter.is_some() || self.loss.is_some() {
            config.conditions = vec![Condition {
                name: "custom".into(),
                latency_ms: self.latency.unwrap_or(0),
                jitter_ms: self.jitter.unwrap_or(0),
                loss_pct: self.loss.unwrap_or(0.0),
            }];
        }
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    fn host(args: &[&str]) -> HostArgs {
        let mut all = vec!["lockrace", "host"];
        all.extend_from_slice(args);
        match super::super::Cli::try_parse_from(all).unwrap().command {
            Some(super::super::Command::Host(h)) => h,
            other => panic!("not a host command: {other:?}"),
        }
    }

    #[test]
    fn nicks_and_codes_are_checked_with_errors_that_name_the_flag() {
        assert_eq!(
            host(&["--nick", "has space"]).to_config().unwrap_err(),
            ConfigError::Nick
        );
        assert_eq!(host(&["--nick", "é"]).to_config().unwrap_err(), ConfigError::Nick);
        assert!(matches!(host(&["--code", "ab"]).to_config(), Err(ConfigError::Code(_))));
        assert!(
            matches!(host(&["--code", "K7QM3"]).to_config(), Err(ConfigError::Code(_))),
            "5 symbols"
        );
        let made_up = host(&["--code"]).to_config().unwrap();
        assert!(made_up.plan.code.is_some_and(|c| c.len() >= 6));
        assert_eq!(
            host(&["--code", "k7-qm3p"]).to_config().unwrap().plan.code.as_deref(),
            Some("K7QM3P")
        );
    }

    #[test]
    fn bench_players_out_of_range_are_refused() {
        assert_eq!(
            check_players(&[2, 17], 2),
            Err(ConfigError::Players { min: 2, got: 17 })
        );
        assert_eq!(check_players(&[1], 2), Err(ConfigError::Players { min: 2, got: 1 }));
        assert_eq!(check_players(&[1, 16], 1), Ok(()));
    }

    #[test]
    fn the_librarys_peer_defaults_are_the_command_lines() {
        let mut from_flags = host(&[]).to_config().unwrap();
        // The one difference: a library host answers LAN discovery only when asked to.
        assert!(from_flags.plan.discovery_port.is_some());
        from_flags.plan.discovery_port = None;
        let library = HostConfig::new(from_flags.link.clone());
        assert_eq!(format!("{library:?}"), format!("{from_flags:?}"));
        let join = match super::super::Cli::try_parse_from(["lockrace", "join", "127.0.0.1:7777"])
            .unwrap()
            .command
        {
            Some(super::super::Command::Join(j)) => j.to_config().unwrap(),
            other => panic!("not a join command: {other:?}"),
        };
        assert_eq!(format!("{:?}", JoinConfig::new(join.host)), format!("{join:?}"));
    }
}
