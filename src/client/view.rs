//! The contract between the game and what shows it: what to play ([`GameSpec`]), what the
//! menus ask ([`Command`]), and what the game publishes ([`GameView`]: phase, lobby, chat, the
//! last two ticks' views, the network line, results); and the join form's address parsing. The
//! UI reads these and nothing else of the game.
//! May import: net::messages, peer::plan (HostPlan, the menus' word for a hosted race), sim::{race, view, setup}, sim (RaceSetup), std::net (addresses).

pub use crate::peer::plan::HostPlan;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::Instant;

use crate::net::messages::LobbyEntry;
use crate::sim::race::{Championship, RaceType, Standing};
use crate::sim::setup::SetupDesc;
use crate::sim::view::RaceView;
use crate::sim::RaceSetup;

/// What to play.
#[derive(Clone, Debug, PartialEq)]
pub enum GameSpec {
    /// Host a game (the host is a player). A local race against bots is a host on loopback
    /// with no other player slots.
    Host(HostSpec),
    /// Join a host.
    Join(JoinSpec),
    /// Watch a replay file's bytes (no network).
    Replay(Vec<u8>),
}

/// A hosted game: where it listens and its plan.
#[derive(Clone, Debug, PartialEq)]
pub struct HostSpec {
    /// Where to listen (`127.0.0.1:0` for a local race).
    pub bind: SocketAddr,
    /// The race and how it is hosted (laps on a point-to-point track are raced once).
    pub plan: HostPlan,
}

/// A joined game.
#[derive(Clone, Debug, PartialEq)]
pub struct JoinSpec {
    /// The host.
    pub host: SocketAddr,
    /// Nick.
    pub nick: String,
    /// Car wanted.
    pub car: String,
    /// Watch only.
    pub spectate: bool,
    /// The host's join code.
    pub code: Option<String>,
}

/// What the menus ask of the game.
#[derive(Clone, Debug, PartialEq)]
pub enum Command {
    /// Peer: ready or not.
    Ready(bool),
    /// In the lobby: the car to drive.
    Car(String),
    /// In the lobby: the nick to go by.
    Nick(String),
    /// A chat line.
    Chat(String),
    /// Host, in the lobby: the race to run.
    Configure {
        /// Track.
        track: String,
        /// Laps.
        laps: u8,
        /// Bot cars.
        bots: u8,
        /// Race type.
        race_type: RaceType,
    },
    /// Host: start the race (empty player slots are driven by bots).
    Start,
    /// Host, after a race of a tournament or knock-out: the next race.
    Continue,
    /// Host, during a race or after it: run it again from tick 0 on every peer (its result
    /// void).
    Restart,
    /// Host: remove this lobby entry's peer (by its slot, or a spectator by its nick) for the
    /// rest of the session.
    Kick {
        /// Its nick.
        nick: String,
        /// Its slot (none: a spectator).
        slot: Option<u8>,
    },
    /// Replay: play (true) or pause.
    ReplayPlay(bool),
    /// Replay: playback speed (clamped to 0.25..=8).
    ReplaySpeed(f32),
    /// Replay: go to this tick.
    ReplaySeek(u32),
    /// Replay, paused: one tick on.
    ReplayStep,
    /// Leave the game.
    Leave,
}

/// Where a replay being watched stands.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReplayLine {
    /// The tick shown.
    pub tick: u32,
    /// The last tick.
    pub ticks: u32,
    /// Playing (not paused).
    pub playing: bool,
    /// Playback speed (1 = real time).
    pub speed: f32,
}

/// Where the game stands.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Phase {
    /// Joining: no answer from the host yet.
    Connecting,
    /// In the lobby.
    Lobby,
    /// Racing.
    Racing,
    /// A race is over; the event may go on (host: continue).
    RaceOver,
    /// The event is over.
    EventOver,
    /// The connection is lost (or the host refused us), with the reason.
    Lost(String),
}

/// The network line of the HUD.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NetLine {
    /// Smoothed round trip to the host (ms).
    pub ping_ms: f64,
    /// Input delay (ticks).
    pub input_delay: u8,
    /// Ticks spent waiting for inputs.
    pub stalls: u32,
    /// Desyncs detected.
    pub desyncs: u32,
    /// Resyncs done.
    pub resyncs: u32,
    /// Cut off from the majority (the race stands still): peers heard, of how many.
    pub cut_off: Option<(u8, u8)>,
}

/// One tick's view and when it was simulated here.
#[derive(Clone, Debug)]
pub struct TimedView {
    /// When the tick was simulated.
    pub at: Instant,
    /// The view.
    pub view: Arc<RaceView>,
}

/// What the window shows of the game.
#[derive(Clone, Debug)]
pub struct GameView {
    /// The phase.
    pub phase: Phase,
    /// Whether this peer hosts (also after taking over from a lost host).
    pub hosting: bool,
    /// The address others join (host).
    pub address: Option<SocketAddr>,
    /// The join code (host).
    pub code: Option<String>,
    /// Our slot in the race (None: watching).
    pub slot: Option<u8>,
    /// Players and spectators.
    pub lobby: Vec<LobbyEntry>,
    /// The race the host will run, and its type.
    pub setup: Option<(SetupDesc, RaceType)>,
    /// Chat lines (speaker, text), the last 100.
    pub chat: Vec<(String, String)>,
    /// The race's setup (the renderer builds the track from it); changes per race.
    pub race_setup: Option<Arc<RaceSetup>>,
    /// The race of the event (0 first).
    pub race: u16,
    /// The tick before the latest, and the latest.
    pub frames: (Option<TimedView>, Option<TimedView>),
    /// Network figures.
    pub net: NetLine,
    /// Notices for the HUD (desyncs, resyncs, a host lost), newest last, with their time.
    pub notices: Vec<(Instant, String)>,
    /// Final standings of the last race.
    pub standings: Vec<Standing>,
    /// Points and knock-outs over the event.
    pub championship: Option<Championship>,
    /// Watching a replay: where it stands.
    pub replay: Option<ReplayLine>,
    /// The replay of the event's first race, once it is over (the window saves it).
    pub recording: Option<Arc<Vec<u8>>>,
}

impl GameView {
    pub(super) fn new() -> GameView {
        GameView {
            phase: Phase::Connecting,
            hosting: false,
            address: None,
            code: None,
            slot: None,
            lobby: Vec::new(),
            setup: None,
            chat: Vec::new(),
            race_setup: None,
            race: 0,
            frames: (None, None),
            net: NetLine::default(),
            notices: Vec::new(),
            standings: Vec::new(),
            championship: None,
            replay: None,
            recording: None,
        }
    }

    pub(super) fn notice(&mut self, text: String) {
        self.notices.push((Instant::now(), text));
        if self.notices.len() > 20 {
            self.notices.remove(0);
        }
    }
}

/// Where a local race's host listens: loopback, a port the system picks (nobody else joins).
pub fn loopback_bind() -> SocketAddr {
    SocketAddr::from(([127, 0, 0, 1], 0))
}

/// Where a LAN game's host listens: every interface, on `port`.
pub fn lan_bind(port: u16) -> SocketAddr {
    SocketAddr::from(([0, 0, 0, 0], port))
}

/// "host:port" or "host" (port 7777), by name or address.
pub fn parse_address(text: &str) -> Result<SocketAddr, String> {
    use std::net::ToSocketAddrs;
    let text = text.trim();
    if text.is_empty() || text.len() > 253 {
        return Err("type the host's address, e.g. 192.168.1.20:7777".into());
    }
    let with_port = if text.parse::<SocketAddr>().is_ok()
        || text
            .rsplit_once(':')
            .is_some_and(|(h, p)| !h.contains(':') && p.parse::<u16>().is_ok())
    {
        text.to_string()
    } else {
        format!("{text}:7777")
    };
    with_port
        .to_socket_addrs()
        .map_err(|e| format!("'{text}' is not an address: {e}"))?
        .next()
        .ok_or_else(|| format!("'{text}' has no address"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn addresses_take_a_default_port_and_reject_junk() {
        assert_eq!(parse_address("127.0.0.1:9000").unwrap().port(), 9000);
        assert_eq!(parse_address(" 127.0.0.1 ").unwrap().port(), 7777);
        assert!(parse_address("").is_err());
        assert!(parse_address("not an address at all").is_err());
    }
}
