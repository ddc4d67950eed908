//! Snapshots out and in: a desynced or late peer gets the host's state as checksummed chunks,
//! resent until acknowledged; the joiner reassembles them, checks them and loads the state.
//! May import: net::{messages, secure}, sim::{input, hash, time}, lz4_flex, std::net (addresses only).

use super::*;

/// A snapshot on its way to one peer.
pub(super) struct OutgoingSnapshot {
    pub(super) tick: u32,
    pub(super) chunks: Vec<Vec<u8>>,
    pub(super) checksum: u64,
    pub(super) last_sent: u64,
}

/// A snapshot a joiner is reassembling.
pub(super) struct Incoming {
    pub(super) tick: u32,
    pub(super) checksum: u64,
    pub(super) chunks: Vec<Option<Vec<u8>>>,
}

impl HostRole {
    /// Starts sending peer `i` a snapshot: of tick `wanted` if still kept (so the peer can diff
    /// the very tick its hash differed at), else the latest.
    pub(super) fn begin_snapshot(&mut self, i: usize, now: u64, wanted: Option<u32>) {
        let exact = wanted.and_then(|w| self.snapshots.iter().find(|(t, _)| *t == w));
        let Some((tick, bytes)) = exact.or(self.snapshots.back()) else {
            return;
        };
        let chunks: Vec<Vec<u8>> = bytes.chunks(CHUNK).map(<[u8]>::to_vec).collect();
        if chunks.is_empty() || chunks.len() > MAX_CHUNKS as usize {
            return;
        }
        self.peers[i].snapshot = Some(OutgoingSnapshot {
            tick: *tick,
            checksum: hash_bytes(bytes),
            chunks,
            last_sent: now.saturating_sub(RESEND_MS),
        });
    }

    /// Every chunk of peer `i`'s snapshot, each resend interval until it is acknowledged.
    pub(super) fn snapshot_out(&mut self, i: usize, now: u64, sends: &mut Vec<(SocketAddr, Message)>) {
        let addr = self.peers[i].addr;
        let Some(snap) = self.peers[i].snapshot.as_mut() else {
            return;
        };
        if now.saturating_sub(snap.last_sent) < RESEND_MS {
            return;
        }
        snap.last_sent = now;
        let count = snap.chunks.len() as u16;
        for (index, data) in snap.chunks.iter().enumerate() {
            let chunk = Message::SnapshotChunk(SnapshotChunk {
                tick: snap.tick,
                index: index as u16,
                count,
                checksum: snap.checksum,
                data: data.clone(),
            });
            sends.push((addr, chunk));
        }
    }

    /// A joiner holds the snapshot of `tick`.
    pub(super) fn on_snapshot_ack(&mut self, i: usize, tick: u32) -> bool {
        let peer = &mut self.peers[i];
        if peer.snapshot.as_ref().is_some_and(|s| s.tick == tick) {
            peer.snapshot = None;
            // It holds frames from the snapshot's tick on (it may have marked its stand-ins
            // past it missing, for an older snapshot than its last): its next report says more.
            peer.frames_below = tick;
            peer.holds_frames_from = tick;
        }
        true
    }
}

impl JoinerRole {
    /// One chunk of a snapshot: while a resync is asked for (or by a late joiner that has
    /// nothing yet), reassembled, checked and loaded; anything else is a finished transfer's
    /// retransmission, acknowledged again if it is the one we loaded. Its tick is at most
    /// MAX_TICK (checked when decoded).
    pub(super) fn on_snapshot_chunk(&mut self, sh: &mut Shared, now: u64, message: SnapshotChunk) -> bool {
        let SnapshotChunk {
            tick,
            index,
            count,
            checksum,
            data,
        } = message;
        // Wanted only in a race (its Start came: the lobby takes no state).
        let wanted = self.started && (self.resync_asked.is_some() || (!self.loaded_once && self.next_sim == 0));
        if !wanted {
            // The host still sends a snapshot we loaded: our acknowledgement was lost.
            if let Some((t, acked)) = self.last_loaded.filter(|(t, _)| *t == tick) {
                if now.saturating_sub(acked) >= RESEND_MS / 2 {
                    self.last_loaded = Some((t, now));
                    self.send(sh, Message::SnapshotAck(SnapshotAck { tick }));
                }
            }
            return true;
        }
        let restart = self
            .incoming
            .as_ref()
            .is_none_or(|i| i.tick != tick || i.checksum != checksum);
        if restart {
            self.incoming = Some(Incoming {
                tick,
                checksum,
                chunks: vec![None; count as usize],
            });
        }
        let Some(inc) = self.incoming.as_mut() else {
            return false;
        };
        if inc.chunks.len() != count as usize {
            return false;
        }
        inc.chunks[index as usize] = Some(data);
        if inc.chunks.iter().all(Option::is_some) {
            let Some(inc) = self.incoming.take() else { return false };
            return self.load_snapshot(sh, now, inc);
        }
        true
    }

    /// A snapshot complete: checked (checksum, size) and handed to the app to load; hashes and
    /// frames below its tick are settled, and the host hears that we hold it.
    fn load_snapshot(&mut self, sh: &mut Shared, now: u64, inc: Incoming) -> bool {
        let joined: Vec<u8> = inc.chunks.into_iter().flatten().flatten().collect();
        let tick = inc.tick;
        let ok = hash_bytes(&joined) == inc.checksum;
        let claimed = joined
            .get(..4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
            .unwrap_or(usize::MAX);
        let bytes = if ok && claimed <= MAX_SNAPSHOT {
            lz4_flex::decompress_size_prepended(&joined).ok()
        } else {
            None
        };
        let Some(bytes) = bytes else { return false };
        sh.out.requests.push(Request::LoadSnapshot {
            tick: Tick(tick),
            bytes,
        });
        // The snapshot is the host's state at `tick`: hashes up to it are settled, and ours
        // after it came from the diverged state and are recomputed by the replay.
        self.next_sim = tick;
        self.checked_below = tick + 1;
        self.own_hashes.retain(|t, _| *t < tick);
        // Per-tick hashes past `tick` are recomputed by the replay; the rest are settled.
        self.own_tick_hashes.retain(|t, _| *t <= tick);
        self.host_tick_hashes.retain(|t, _| *t > tick);
        self.tick_desync = None;
        self.resync_asked = None;
        self.loaded_once = true;
        self.last_loaded = Some((tick, now));
        if self.frames.len() < tick as usize {
            self.frames.resize(tick as usize, None);
        }
        // A snapshot of an earlier tick than the last one loaded (a new host serves the
        // latest it kept, which may predate a late joiner's first snapshot from the old
        // host): the stand-ins from there on are frames to simulate now, so they are missing
        // again, and the frames we report held say so to the host.
        let stand_ins_end = self.stand_ins_below as usize;
        for f in self.frames.iter_mut().take(stand_ins_end).skip(tick as usize) {
            *f = None;
        }
        self.stand_ins_below = tick;
        // Frames below the snapshot are no longer needed: mark them as held.
        for f in self.frames.iter_mut().take(tick as usize) {
            if f.is_none() {
                *f = Some(WireFrame {
                    inputs: Vec::new(),
                    retire: 0,
                });
            }
        }
        sh.stats.resyncs += 1;
        tracing::info!(tick, "resync: loaded the host's snapshot");
        self.send(sh, Message::SnapshotAck(SnapshotAck { tick }));
        true
    }
}
