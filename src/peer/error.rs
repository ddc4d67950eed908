//! [`LanError`]: why a LAN run (a host, a joiner, the demo's processes, the window's game)
//! failed, shared by the peer's loop, its plan and its commands.
//! May import: peer::node (NodeError), assets (AssetError), transport (TransportError), thiserror, std::net (addresses).

use std::net::SocketAddr;
use std::path::PathBuf;

use thiserror::Error;

use crate::assets::AssetError;
use crate::peer::node::NodeError;
use crate::transport::TransportError;

/// Why a LAN run (a host, a joiner, the demo's processes, the window's game) failed.
#[derive(Debug, Error)]
pub enum LanError {
    /// The asset set does not load, or lacks the track or a car asked for.
    #[error(transparent)]
    Assets(#[from] AssetError),
    /// The socket or shared-memory endpoint could not be opened.
    #[error("network: {0}")]
    Transport(TransportError),
    /// A shared-memory link was asked of a build without the `shm` feature.
    #[error("this build has no shared-memory transport (built without the `shm` feature)")]
    NoShm,
    /// More cars than the track's grid holds, or no player at all.
    #[error("{players} players and {bots} bots do not fit: the track's grid has {grid} slots (at least 1 player)")]
    GridFull {
        /// Players asked for.
        players: u8,
        /// Bots asked for.
        bots: u8,
        /// The track's grid.
        grid: usize,
    },
    /// The demo's peer count is out of range for its transport.
    #[error("--peers must be between 1 and {most}, got {got}")]
    Peers {
        /// The most this transport runs.
        most: u8,
        /// The count asked for.
        got: u8,
    },
    /// A rejoin ticket cannot be read, is too large, or is not a ticket.
    #[error("{}: {problem}", path.display())]
    Ticket {
        /// The ticket file.
        path: PathBuf,
        /// What is wrong with it.
        problem: String,
    },
    /// A file this run writes (a replay, a rejoin ticket) could not be written.
    #[error("{}: cannot write the {what}: {error}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// What it is.
        what: &'static str,
        /// What the file system said.
        error: std::io::Error,
    },
    /// The race did not end within the run's time limit.
    #[error("the race did not end within {seconds} s")]
    Unfinished {
        /// The limit.
        seconds: u64,
    },
    /// The host never welcomed this joiner.
    #[error("no answer from {host} within 10 s")]
    NoAnswer {
        /// The host's address.
        host: SocketAddr,
    },
    /// This peer stopped (refused, its socket failed, a snapshot did not restore, ...).
    #[error(transparent)]
    Peer(#[from] NodeError),
    /// The demo could not start or read one of its processes.
    #[error("demo: {what}: {error}")]
    Process {
        /// What it was doing.
        what: String,
        /// What the system said.
        error: std::io::Error,
    },
    /// A demo process ended without printing its JSON summary.
    #[error("demo: process {index} exited with {status} and no summary")]
    NoSummary {
        /// Which process (0 is the host).
        index: usize,
        /// How it exited.
        status: String,
    },
    /// The window's game thread could not be started, or ended before it was ready.
    #[error("the game thread: {0}")]
    GameThread(String),
}

// By hand rather than `#[from]`: the message above names the cause, so `source()` must not
// return it too (printed as a chain, it would be said twice).
impl From<TransportError> for LanError {
    fn from(e: TransportError) -> Self {
        LanError::Transport(e)
    }
}
