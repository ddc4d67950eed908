//! The session's settings: [`SessionConfig`], with the one default of each setting, and what the
//! host does with an absent player's car ([`AwayPolicy`]).
//! May import: net::messages (WireInput), sim::{input, canonical}.

use crate::net::messages::WireInput;
use crate::sim::canonical::CANONICAL_TICKS;
use crate::sim::input::{PlayerInput, BUTTON_HANDBRAKE};

/// The deep-hash interval a host uses unless told otherwise (ticks).
pub const DEFAULT_DEEP_HASH_EVERY: u16 = 30;
/// The longest deep-hash interval (ticks): one canonical interval
/// ([`CANONICAL_TICKS`]), so the state is deep-hashed at least as often as the physics is put
/// into canonical form.
pub const MAX_DEEP_HASH_EVERY: u16 = CANONICAL_TICKS as u16;
/// A peer silent this long is gone, unless told otherwise (ms).
pub const DEFAULT_TIMEOUT_MS: u64 = 3000;
/// The lobby's longer silence allowance, unless told otherwise (ms).
pub const DEFAULT_LOBBY_TIMEOUT_MS: u64 = 10_000;
/// How long a dropped player may come back, unless told otherwise (ms).
pub const DEFAULT_GRACE_MS: u64 = 60_000;
/// The input delay a session starts with before it has measured a round trip (ticks).
pub const INITIAL_INPUT_DELAY: u8 = 2;

/// What the host does with the car of a player who dropped out, until it is back or its
/// grace period ends (then the car retires).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum AwayPolicy {
    /// Keep applying the player's last input.
    Hold,
    /// Neutral steering, full brake and handbrake.
    #[default]
    Park,
}

impl AwayPolicy {
    /// The input the host applies for an away player whose last input was `held`.
    pub(super) fn input(self, held: WireInput) -> WireInput {
        match self {
            AwayPolicy::Hold => held,
            AwayPolicy::Park => PlayerInput {
                steer: 0,
                throttle: 0,
                brake: 255,
                buttons: BUTTON_HANDBRAKE,
            }
            .encode(),
        }
    }
}

/// Settings shared by host and peers.
#[derive(Clone, Debug)]
pub struct SessionConfig {
    /// Program version, compared at join.
    pub program: String,
    /// Asset fingerprint, compared at join.
    pub assets: u64,
    /// Host: the deep-hash interval in ticks (1 to [`MAX_DEEP_HASH_EVERY`]): the full state
    /// hash every this many ticks, which a peer compares and repairs from (the per-tick hash
    /// finds a desync at its tick).
    pub deep_hash_every: u16,
    /// Host: fixed input delay in ticks; `None` adapts it to the measured round trip.
    pub input_delay: Option<u8>,
    /// A peer silent this long is gone (ms).
    pub timeout_ms: u64,
    /// In the lobby: a joiner silent this long is dropped (its slot free again), and a joiner
    /// that hears nothing from its host this long gives up (ms). Longer than `timeout_ms`, so
    /// that a Wi-Fi hiccup of a few seconds loses nobody; a joiner that stops hearing the host
    /// for `timeout_ms` sends its Join again beside its keep-alives, and is admitted again if
    /// the host has let it go.
    pub lobby_timeout_ms: u64,
    /// Session id (host: chosen at random by the app).
    pub session_id: u32,
    /// Host: car names a joiner may choose (empty: any).
    pub known_cars: Vec<String>,
    /// A join code: every packet goes through a SPAKE2-keyed authenticated channel
    /// (`net::secure`); the host admits only joiners that know it.
    pub join_code: Option<String>,
    /// Host: the car of a player who dropped out, while it may come back.
    pub away: AwayPolicy,
    /// Host: how long a dropped player may come back and take its slot again (ms).
    pub grace_ms: u64,
    /// Test aid: draw this session's ids and tokens from a generator seeded with this instead of
    /// the OS, so a harness run (and its datagram sizes) repeats exactly. `None` in the apps:
    /// tokens must not be predictable.
    #[doc(hidden)]
    pub test_seed: Option<u64>,
    /// Peers: elect a new host among themselves when the host is silent for `timeout_ms`.
    pub migrate: bool,
}

impl Default for SessionConfig {
    fn default() -> Self {
        SessionConfig {
            program: env!("CARGO_PKG_VERSION").into(),
            assets: 0,
            deep_hash_every: DEFAULT_DEEP_HASH_EVERY,
            input_delay: None,
            timeout_ms: DEFAULT_TIMEOUT_MS,
            lobby_timeout_ms: DEFAULT_LOBBY_TIMEOUT_MS,
            test_seed: None,
            session_id: 1,
            known_cars: Vec::new(),
            join_code: None,
            away: AwayPolicy::Park,
            grace_ms: DEFAULT_GRACE_MS,
            migrate: true,
        }
    }
}

impl SessionConfig {
    /// The deep-hash interval, never 0 (a 0 from outside would divide by zero).
    pub(super) fn hash_interval(&self) -> u32 {
        self.deep_hash_every.max(1) as u32
    }

    /// How long a joiner may stay silent in the lobby: never shorter than in a race.
    pub(super) fn lobby_silence_ms(&self) -> u64 {
        self.lobby_timeout_ms.max(self.timeout_ms)
    }
}
