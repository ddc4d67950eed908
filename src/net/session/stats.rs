//! The session's counters, reported at the end of a race and in the JSON summaries.
//! May import: net::secure (AuthStats), serde.

use super::*;
use crate::net::secure::AuthStats;

/// Counters reported at the end of a race.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct SessionStats {
    /// Hash mismatches found (peer).
    pub desyncs_detected: u32,
    /// Snapshots loaded to repair them (peer) or sent (host).
    pub resyncs: u32,
    /// Bytes sent.
    pub bytes_sent: u64,
    /// Bytes received.
    pub bytes_received: u64,
    /// Packets sent.
    pub packets_sent: u64,
    /// Messages that did not fit one datagram (with the join code's channel overhead) and so
    /// were not sent: counted, never silent; the frame batches are sized so that this stays 0.
    pub oversized: u64,
    /// Frame batches that did not decode against the frame before them (an old packet that
    /// crossed a snapshot): dropped, and the host's next ones code against what we hold.
    pub frames_undecodable: u64,
    /// Packets received and accepted.
    pub packets_received: u64,
    /// Packets dropped as malformed, foreign or unexpected.
    pub packets_rejected: u64,
    /// Smoothed round trip to the host (ms).
    pub rtt_ms: f64,
    /// Smoothed mean deviation of the round trip (ms): the jitter the input delay allows for.
    pub rtt_deviation_ms: f64,
    /// Input delay in use (ticks).
    pub input_delay_ticks: u8,
    /// Ticks this peer's clock wanted to advance but lacked the host's frame.
    pub stall_ticks: u32,
    /// The tick of the latest mismatch found (peer): the tick it happened when the per-tick
    /// hash found it, else the hash interval's tick.
    pub last_desync_tick: Option<u32>,
    /// Inputs of peers that had not arrived when the host assembled their frame, so the
    /// previous input was held in their place (host).
    pub inputs_late: u32,
    /// Ticks of the mismatches found, as `last_desync_tick`, in order (peer; the first
    /// [`MAX_DESYNC_TICKS`]).
    pub desync_ticks: Vec<u32>,
    /// Host hashes compared with our own (peer).
    pub hashes_checked: u32,
    /// Host per-tick hashes compared with our own (peer).
    pub tick_hashes_checked: u32,
    /// Of `desyncs_detected`, those the per-tick hash found (at their own tick) before the
    /// interval's deep hash did (peer).
    pub tick_hash_desyncs: u32,
    /// Bytes sent only to keep peers correct: the hash fields riding on frame packets (host)
    /// and resync requests and snapshot acks (peer).
    pub check_bytes: u64,
    /// Bytes of snapshot chunks sent (host).
    pub resync_bytes: u64,
    /// Datagrams dropped by the authenticated channels, by reason (with a join code).
    #[doc(hidden)]
    pub auth: AuthStats,
    /// Players who dropped out and came back, or took their slot back from a new address (host).
    pub rejoins: u32,
    /// Players who dropped out (host; each counted once per drop).
    pub drops: u32,
    /// The tick the race continued from after the host disappeared (peers and the new host).
    pub migrated_at: Option<u32>,
    /// The slot of the peer that took the host's place (with `migrated_at`).
    pub new_host_slot: Option<u8>,
    /// While this peer is cut off from the majority and pauses (`Event::CutOff`): peers it
    /// hears, itself included, and of how many.
    pub cut_off: Option<(u8, u8)>,
    /// Address cookies sent to unproven joiners (host, without a join code).
    pub cookies_sent: u64,
    /// Peers removed by the host (host).
    pub kicked: u32,
}

impl SessionStats {
    /// A desync found at `tick`: counted, and its tick remembered (the first few).
    pub(super) fn count_desync(&mut self, tick: u32) {
        self.desyncs_detected += 1;
        self.last_desync_tick = Some(tick);
        if self.desync_ticks.len() < MAX_DESYNC_TICKS {
            self.desync_ticks.push(tick);
        }
    }
}
