//! What a session hands the app: [`Request`]s it must carry out, in order (they drive the
//! sim), apart from [`Event`]s that only tell it something (chat, lobby, a refusal) and can be
//! shown or ignored; and [`RefuseReason`], why a joiner was turned away.
//! May import: net::{messages, admission}, sim::{input, race, time}, thiserror.

use super::*;

/// What the app must do, in order: the sim advances only through these.
#[derive(Clone, Debug, PartialEq)]
pub enum Request {
    /// Build the race from this setup; the sim starts at tick 0. `slot` is this peer's car.
    StartRace {
        /// Race number in the event (0 first).
        race: u16,
        /// Single race, tournament or knock-out.
        race_type: RaceType,
        /// The race.
        setup: SetupDesc,
        /// This peer's slot (none: spectator).
        slot: Option<u8>,
        /// The race before (number `race - 1`) was restarted: this is the same race of the
        /// event again, and its result replaces that one's.
        restart: bool,
    },
    /// Call [`Session::set_local_input`] with the local player's input for `tick`.
    SampleInput {
        /// The tick the input is for (it is applied by the step from that tick).
        tick: Tick,
    },
    /// Step the sim, which is at `tick`, with the confirmed inputs of that tick (the sim is then
    /// at `tick.next()`); then report the hash of the new tick if asked, and a snapshot of it.
    AdvanceTick {
        /// The sim's tick before the step (the lockstep frame's index).
        tick: Tick,
        /// The confirmed inputs.
        inputs: FrameInputs,
        /// Call [`Session::report_hash`] after the step.
        report_hash: bool,
        /// Call [`Session::store_snapshot`] after the step (host).
        snapshot: bool,
    },
    /// Replace the sim's state by this snapshot (the sim is then at `tick`).
    LoadSnapshot {
        /// Its tick.
        tick: Tick,
        /// `Sim::snapshot` bytes.
        bytes: Vec<u8>,
    },
    /// Call [`Session::store_snapshot`] with a snapshot of the sim, which is at `tick` (a peer
    /// that just became the host needs one for the others).
    StoreSnapshot {
        /// The sim's tick.
        tick: Tick,
    },
}

/// A notice for the app: nothing it must do, nothing the sim depends on.
#[derive(Clone, Debug, PartialEq)]
pub enum Event {
    /// A chat line (relayed by the host).
    Chat {
        /// Speaker.
        from: String,
        /// Text.
        text: String,
    },
    /// The lobby changed (peers).
    Lobby {
        /// Players and spectators.
        players: Vec<LobbyEntry>,
        /// The race the host will start.
        setup: SetupDesc,
        /// Race type.
        race_type: RaceType,
    },
    /// The host refused us (or its handshake did not verify with our join code).
    Refused(RefuseReason),
    /// The host said it leaves and no election will replace it (migration is off, or the race
    /// has not started): this peer's game is over.
    HostLeft,
    /// The host has been silent for the timeout and no election will replace it (migration is
    /// off, or the race has not started): this peer's game is over.
    HostLost {
        /// How long the host has been silent (ms).
        silent_ms: u64,
    },
    /// This peer hears too few of the session (a joiner: to elect a new host once its host is
    /// silent; the host: to race on): it pauses (said once per outage) until it hears the
    /// majority (a joiner: its new host or the old one), or gives up with [`Event::HostLost`].
    CutOff {
        /// Peers heard, this one included.
        heard: u8,
        /// Of the last roster and the old host.
        members: u8,
    },
}

/// Why a joiner is turned away. The host sends the text (`Display`) in its `Refuse` message
/// (the wire carries text, so any version can show it); a joiner reports what it received as
/// [`RefuseReason::Host`].
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum RefuseReason {
    /// The joiner runs another program version (the host checks the full version string).
    #[error("program version differs: host {host}, joiner {joiner}")]
    ProgramDiffers {
        /// The host's program.
        host: String,
        /// The joiner's program.
        joiner: String,
    },
    /// The joiner's asset set has another fingerprint: its race would differ.
    #[error("assets differ: host {host:016x}, joiner {joiner:016x}")]
    AssetsDiffer {
        /// The host's fingerprint.
        host: u64,
        /// The joiner's fingerprint.
        joiner: u64,
    },
    /// The joiner asked for a car the host's assets do not have.
    #[error("unknown car {car:?}; available: {available}")]
    UnknownCar {
        /// The car asked for.
        car: String,
        /// The host's cars, comma-separated.
        available: String,
    },
    /// The host already tracks as many peers as it will.
    #[error("the session is full")]
    Full,
    /// A rejoin whose token does not match the slot, or whose grace period is over.
    #[error("slot {slot} cannot be taken back: not this player's, or its grace period is over")]
    SlotNotYours {
        /// The slot asked for.
        slot: u8,
    },
    /// The host removed this joiner (or its address or nick) from the session.
    #[error("removed by the host")]
    Removed,
    /// The host's join-code handshake does not verify with this joiner's code.
    #[error("wrong join code: the host's handshake does not verify with it")]
    WrongCode,
    /// A refusal received from the host, in its words.
    #[error("{0}")]
    Host(String),
}

/// Whom the host removes from its session ([`crate::net::session::HostControl::kick`]) or
/// refuses at the door (`lockrace host --kick`).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum KickTarget {
    /// Every peer with this nick.
    Nick(String),
    /// Every peer at this IP address (an IPv6 address: its /64).
    Ip(std::net::IpAddr),
    /// The peer driving this slot.
    Slot(u8),
}

impl KickTarget {
    /// Reads `NICK`, an IP address, or `slot:N`.
    pub fn parse(text: &str) -> KickTarget {
        if let Some(n) = text.strip_prefix("slot:").and_then(|n| n.parse().ok()) {
            return KickTarget::Slot(n);
        }
        match text.parse() {
            Ok(ip) => KickTarget::Ip(ip),
            Err(_) => KickTarget::Nick(text.to_string()),
        }
    }

    /// Whether a peer with `nick` at `addr` is meant (a slot matches nobody at the door).
    #[doc(hidden)]
    pub fn matches(&self, nick: &str, addr: std::net::SocketAddr) -> bool {
        use crate::net::admission::prefix_of;
        match self {
            KickTarget::Nick(n) => n == nick,
            KickTarget::Ip(ip) => prefix_of(*ip) == prefix_of(addr.ip()),
            KickTarget::Slot(_) => false,
        }
    }
}
