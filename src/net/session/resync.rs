//! Snapshots out: a desynced or late peer gets the state as checksummed chunks, resent until
//! acknowledged (the host's side; a joiner reassembles them in `joiner`).
//! May import: net::{messages, secure}, sim::{input, hash}, std::net (addresses only).

use super::*;

impl Session {
    /// Starts sending peer `i` a snapshot: of tick `wanted` if still kept (so the peer can diff
    /// the very tick its hash differed at), else the latest.
    pub(super) fn begin_snapshot(h: &mut Host, i: usize, now: u64, wanted: Option<u32>) {
        let exact = wanted.and_then(|w| h.snapshots.iter().find(|(t, _)| *t == w));
        let Some((tick, bytes)) = exact.or(h.snapshots.back()) else {
            return;
        };
        let chunks: Vec<Vec<u8>> = bytes.chunks(CHUNK).map(<[u8]>::to_vec).collect();
        if chunks.is_empty() || chunks.len() > MAX_CHUNKS as usize {
            return;
        }
        h.peers[i].snapshot = Some(OutgoingSnapshot {
            tick: *tick,
            checksum: hash_bytes(bytes),
            chunks,
            last_sent: now.saturating_sub(RESEND_MS),
        });
    }
}
