//! A joiner's side: the host's messages in (welcome, lobby, frames, hashes, snapshot chunks,
//! roster), its clock estimate and input delay, its inputs out, and its hash comparison.
//! May import: tracing, net::{messages, secure}, sim::{input, hash}, std::net (addresses only).

use super::*;

impl Session {
    pub(super) fn peer_handle(&mut self, now: u64, from: SocketAddr, packet: Packet) -> bool {
        let expected = self.expected_header(from);
        let Role::Peer(p) = &mut self.role else { return false };
        if from != p.host {
            return self.peer_handle_other(now, from, packet);
        }
        // Before the Welcome, only answers to our own Join (they echo its incarnation); after
        // it, only packets with our id from the host: a spoofed Welcome, Refuse or Cookie from
        // anyone who did not see our Join, or a Roster or Kicked from another member, is dropped.
        let answer = matches!(
            packet.message,
            Message::Cookie { .. } | Message::Welcome { .. } | Message::Refuse { .. }
        );
        if answer {
            // In the lobby too: after an outage the host may have let us go and admit us again.
            if p.started || packet.session != p.incarnation {
                return false;
            }
        } else if !p.welcomed || packet.session != expected {
            return false;
        }
        p.last_host_heard = now;
        match packet.message {
            Message::Cookie { cookie } => {
                // Echo it at once.
                p.cookie = cookie;
                p.last_join_sent = None;
                true
            }
            Message::Welcome { .. } => self.peer_on_welcome(packet.message),
            Message::Refuse { .. } => self.peer_on_refuse(packet.message),
            Message::Roster { .. } => self.peer_on_roster(packet.message),
            Message::Kicked => self.peer_on_kicked(),
            Message::PairKeys { you, keys } => self.peer_on_pair_keys(you, &keys),
            Message::Start { .. } => self.peer_on_start(packet.message),
            Message::ChatRelay { .. } => self.peer_on_chat_relay(packet.message),
            Message::Lobby { .. } => self.peer_on_lobby(packet.message),
            Message::Pong { .. } => self.peer_on_pong(now, packet.message),
            Message::Frames { .. } => self.peer_on_frames(now, packet.message),
            Message::SnapshotChunk { .. } => self.peer_on_snapshot_chunk(now, packet.message),
            _ => false,
        }
    }

    /// The host's welcome: our slot (none for a spectator), rejoin token and session id.
    fn peer_on_welcome(&mut self, message: Message) -> bool {
        let Message::Welcome {
            slot,
            token,
            session,
            conn,
        } = message
        else {
            return false;
        };
        let Role::Peer(p) = &mut self.role else { return false };
        // The first Welcome, or one of a host that admitted us again in the lobby (its new slot
        // and id count from now on).
        if !p.started {
            p.welcomed = true;
            p.slot = if p.spectate { None } else { slot };
            p.token = token;
            p.conn = conn;
            self.config.session_id = session;
        }
        true
    }

    /// The keys of our channels to other members, issued by the host (join code only): needed
    /// to elect a new host and to follow it.
    fn peer_on_pair_keys(&mut self, me: SocketAddr, keys: &[(SocketAddr, [u8; 32])]) -> bool {
        let Role::Peer(p) = &mut self.role else { return false };
        let Some(sec) = self.secure.as_mut() else {
            return false;
        };
        for (other, key) in keys {
            if *other != p.host {
                sec.add_pair_channel(me, *other, *key);
            }
        }
        true
    }

    /// The host removed us: said once, and nothing more is sent.
    fn peer_on_kicked(&mut self) -> bool {
        let Role::Peer(p) = &mut self.role else { return false };
        if !p.refused {
            p.refused = true;
            self.out.events.push(Event::Refused(RefuseReason::Removed));
        }
        true
    }

    /// The host's roster: every member's address and slot (group keys with a code, the election's electorate).
    fn peer_on_roster(&mut self, message: Message) -> bool {
        let Message::Roster {
            race,
            members,
            you,
            host_slot,
        } = message
        else {
            return false;
        };
        let Role::Peer(p) = &mut self.role else { return false };
        if p.race.is_some_and(|r| race < r) {
            return false;
        }
        let me = members[you as usize].0;
        p.me = Some(me);
        p.roster = members;
        p.host_slot = host_slot;
        true
    }

    /// The host refused us.
    fn peer_on_refuse(&mut self, message: Message) -> bool {
        let Message::Refuse { reason } = message else {
            return false;
        };
        let Role::Peer(p) = &mut self.role else { return false };
        if !p.refused && !p.started {
            p.refused = true;
            self.out.events.push(Event::Refused(RefuseReason::Host(reason)));
        }
        true
    }

    /// A race of the event starts: everything of the previous one is dropped.
    fn peer_on_start(&mut self, message: Message) -> bool {
        let Message::Start {
            race,
            race_type,
            setup,
            hash_every,
            restart,
        } = message
        else {
            return false;
        };
        let Role::Peer(p) = &mut self.role else { return false };
        if setup.cars.len() > MAX_SLOTS || p.slot.is_some_and(|s| s as usize >= setup.cars.len()) {
            return false;
        }
        if p.race.is_none_or(|r| race > r) {
            // A new race of the event: everything of the previous one is dropped.
            p.setup = Some(setup.clone());
            p.race_type = race_type;
            p.restart = restart;
            self.config.hash_every = hash_every;
            p.race = Some(race);
            p.started = true;
            p.frames.clear();
            p.next_sim = 0;
            p.est_start = None;
            p.sampled_below = 0;
            p.unacked.clear();
            p.own_hashes.clear();
            p.host_hashes.clear();
            p.own_tick_hashes.clear();
            p.host_tick_hashes.clear();
            p.tick_desync = None;
            p.repair_tick = None;
            p.checked_below = 0;
            p.resync_asked = None;
            p.incoming = None;
            p.last_clock_frame = 0;
            p.loaded_once = false;
            p.last_loaded = None;
            self.out.requests.push(Request::StartRace {
                race,
                race_type,
                setup,
                slot: p.slot,
                restart,
            });
        }
        true
    }

    /// A chat line the host relayed.
    fn peer_on_chat_relay(&mut self, message: Message) -> bool {
        let Message::ChatRelay { from, text } = message else {
            return false;
        };
        self.out.events.push(Event::Chat { from, text });
        true
    }

    /// The lobby as the host has it (our car as the host has it, too).
    fn peer_on_lobby(&mut self, message: Message) -> bool {
        let Message::Lobby {
            players,
            setup,
            race_type,
        } = message
        else {
            return false;
        };
        let Role::Peer(p) = &mut self.role else { return false };
        p.lobby_car = p.slot.and_then(|s| setup.cars.get(s as usize)).map(|c| c.0.clone());
        // Our new nick is in: stop asking. (A spectator cannot tell its own entry; it asks
        // until the start, which costs a few bytes a second.)
        let ours = players.iter().find(|e| e.slot.is_some() && e.slot == p.slot);
        if ours.is_some_and(|e| p.nick_wanted.as_ref() == Some(&e.nick)) {
            if let Some(nick) = p.nick_wanted.take() {
                p.nick = nick;
            }
        }
        self.out.events.push(Event::Lobby {
            players,
            setup,
            race_type,
        });
        true
    }

    /// A round trip measured: smoothed mean and deviation (RFC 6298), for the input delay.
    fn peer_on_pong(&mut self, now: u64, message: Message) -> bool {
        let Message::Pong { stamp } = message else { return false };
        let rtt = now.saturating_sub(stamp) as f64;
        if self.stats.rtt_ms == 0.0 {
            self.stats.rtt_ms = rtt;
            self.stats.rtt_deviation_ms = rtt / 2.0;
        } else {
            // As TCP does (RFC 6298): a smoothed mean and a smoothed mean deviation.
            let deviation = (rtt - self.stats.rtt_ms).abs();
            self.stats.rtt_deviation_ms = self.stats.rtt_deviation_ms * 0.75 + deviation * 0.25;
            self.stats.rtt_ms = self.stats.rtt_ms * 0.8 + rtt * 0.2;
        }
        true
    }

    /// Frames, hashes and the host's input acknowledgement; the clock estimate follows them.
    fn peer_on_frames(&mut self, now: u64, message: Message) -> bool {
        let Message::Frames {
            race,
            first_tick,
            frames,
            hashes,
            tick_hashes,
            inputs_below,
            input_delay,
        } = message
        else {
            return false;
        };
        let Role::Peer(p) = &mut self.role else { return false };
        if !p.started || p.race != Some(race) {
            return false;
        }
        if first_tick > p.next_sim + WINDOW {
            return false;
        }
        // A batch coded against the frame before it, which we hold unless it came with a
        // snapshot (then the host codes against neutral inputs; an old packet in flight may
        // still not decode, and is dropped).
        let previous = (first_tick as usize)
            .checked_sub(1)
            .and_then(|t| p.frames.get(t))
            .and_then(Option::as_ref);
        let frames = match frames.decode(previous, first_tick) {
            Ok(frames) => frames,
            Err(_) => {
                self.stats.frames_undecodable += 1;
                return false;
            }
        };
        for (k, f) in frames.into_iter().enumerate() {
            let t = (first_tick + k as u32) as usize;
            if t >= p.frames.len() {
                p.frames.resize(t + 1, None);
            }
            if p.frames[t].is_none() {
                p.frames[t] = Some(f);
            }
        }
        let inputs_below = first_tick + inputs_below; // validated: no overflow
        while p.unacked.first_key_value().is_some_and(|(t, _)| *t < inputs_below) {
            p.unacked.pop_first();
        }
        for (offset, h) in hashes {
            if let Some(t) = offset_tick(first_tick, offset as i64) {
                p.host_hashes.insert(t, h);
            }
        }
        while p.host_hashes.len() > KEPT_HASHES {
            p.host_hashes.pop_first();
        }
        // Below `checked_below` the states are known to agree (or a snapshot settled them).
        let tick_hashes = tick_hashes.and_then(|h| Some((offset_tick(first_tick, h.first as i64)?, h.hashes)));
        if let Some((first, hashes)) = tick_hashes {
            for (k, h) in hashes.into_iter().enumerate() {
                let t = first + k as u32; // validated: no overflow
                if t >= p.checked_below {
                    p.host_tick_hashes.insert(t, u32::from_le_bytes(h));
                }
            }
            while p.host_tick_hashes.len() > KEPT_TICK_HASHES {
                p.host_tick_hashes.pop_first();
            }
        }
        p.delay = if input_delay == 0 {
            delay_for_rtt(self.stats.rtt_ms, self.stats.rtt_deviation_ms)
        } else {
            input_delay.clamp(1, 30)
        };
        self.stats.input_delay_ticks = p.delay;
        // Clock lock: the host assembled frame `have - 1` one tick before `have`, a
        // one-way trip ago. Correct our estimate of its start gently, never jump.
        let have = p.frames.iter().take_while(|f| f.is_some()).count() as f64;
        let implied = now as f64 - have * TICK_MS - self.stats.rtt_ms / 2.0;
        p.est_start = Some(match p.est_start {
            None => implied,
            Some(e) => e + (implied - e) * 0.05,
        });
        true
    }

    /// One chunk of a snapshot: while a resync is asked for, reassembled, checked and loaded.
    fn peer_on_snapshot_chunk(&mut self, now: u64, message: Message) -> bool {
        let Message::SnapshotChunk {
            tick,
            index,
            count,
            checksum,
            data,
        } = message
        else {
            return false;
        };
        let Role::Peer(p) = &mut self.role else { return false };
        // Wanted only in a race (its Start came: the lobby takes no state), while a resync is
        // asked for or by a late joiner that has nothing yet; anything else is a finished
        // transfer's retransmission. Its tick is at most MAX_TICK (checked when decoded).
        let wanted = p.started && (p.resync_asked.is_some() || (!p.loaded_once && p.next_sim == 0));
        if !wanted {
            // The host still sends a snapshot we loaded: our acknowledgement was lost.
            if let Some((t, acked)) = p.last_loaded.filter(|(t, _)| *t == tick) {
                if now.saturating_sub(acked) >= RESEND_MS / 2 {
                    p.last_loaded = Some((t, now));
                    let host = p.host;
                    self.push(host, Message::SnapshotAck { tick });
                }
            }
            return true;
        }
        let restart = p
            .incoming
            .as_ref()
            .is_none_or(|i| i.tick != tick || i.checksum != checksum);
        if restart {
            p.incoming = Some(Incoming {
                tick,
                checksum,
                chunks: vec![None; count as usize],
            });
        }
        let Some(inc) = p.incoming.as_mut() else { return false };
        if inc.chunks.len() != count as usize {
            return false;
        }
        inc.chunks[index as usize] = Some(data);
        if inc.chunks.iter().all(Option::is_some) {
            let joined: Vec<u8> = inc.chunks.iter().flatten().flatten().copied().collect();
            let tick = inc.tick;
            let ok = hash_bytes(&joined) == inc.checksum;
            p.incoming = None;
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
            self.out.requests.push(Request::LoadSnapshot {
                tick: Tick(tick),
                bytes,
            });
            // The snapshot is the host's state at `tick`: hashes up to it are settled, and
            // ours after it came from the diverged state and are recomputed by the replay.
            p.next_sim = tick;
            p.checked_below = tick + 1;
            p.own_hashes.retain(|t, _| *t < tick);
            // Per-tick hashes past `tick` are recomputed by the replay; the rest are settled.
            p.own_tick_hashes.retain(|t, _| *t <= tick);
            p.host_tick_hashes.retain(|t, _| *t > tick);
            p.tick_desync = None;
            p.resync_asked = None;
            p.loaded_once = true;
            p.last_loaded = Some((tick, now));
            if p.frames.len() < tick as usize {
                p.frames.resize(tick as usize, None);
            }
            // Frames below the snapshot are no longer needed: mark them as held.
            for f in p.frames.iter_mut().take(tick as usize) {
                if f.is_none() {
                    *f = Some(WireFrame {
                        inputs: Vec::new(),
                        retire: 0,
                    });
                }
            }
            self.stats.resyncs += 1;
            tracing::info!(tick, "resync: loaded the host's snapshot");
            let host = p.host;
            self.push(host, Message::SnapshotAck { tick });
        }
        true
    }

    pub(super) fn peer_tick(&mut self, now: u64) {
        let hash_every = self.config.hash_every.max(1) as u32;
        let Role::Peer(p) = &mut self.role else { return };
        let mut sends: Vec<Message> = Vec::new();
        if p.refused || p.host_lost {
            return;
        }
        // A silent host that no election replaces (migration off, still in the lobby, where
        // peers do not elect, or no roster yet, so no electorate to take part in): say so once
        // instead of waiting for it forever.
        let silent = now.saturating_sub(p.last_host_heard);
        let no_election = !self.config.migrate || !p.started || p.me.is_none();
        // In the lobby a longer silence is allowed (see `SessionConfig::lobby_timeout_ms`).
        let lobby = p.welcomed && !p.started;
        let give_up_after = if lobby {
            self.config.lobby_timeout_ms.max(self.config.timeout_ms)
        } else {
            self.config.timeout_ms
        };
        if p.welcomed && silent > give_up_after && no_election {
            p.host_lost = true;
            self.out.events.push(Event::HostLost { silent_ms: silent });
            return;
        }
        // Never welcomed: no host there (or it vanished before our handshake ended). Apps say
        // so sooner in their own words; a session alone gives up after twice the lobby timeout.
        let since = *p.joining_since.get_or_insert(now);
        let never_answered = now
            .saturating_sub(since)
            .saturating_sub(give_up_after.max(self.config.lobby_timeout_ms));
        if !p.welcomed && never_answered > self.config.lobby_timeout_ms {
            p.host_lost = true;
            self.out.events.push(Event::HostLost {
                silent_ms: now.saturating_sub(since),
            });
            return;
        }
        // A lobby member that has not heard its host for a while asks again, as at first.
        let ask_again = lobby && silent > self.config.timeout_ms;
        let join_due = p.last_join_sent.is_none_or(|t| now.saturating_sub(t) >= RESEND_MS * 2);
        let join = ((!p.welcomed || ask_again) && join_due).then(|| {
            p.last_join_sent = Some(now);
            Message::Join {
                program: self.config.program.clone(),
                assets: self.config.assets,
                nick: p.nick.clone(),
                car: p.car.clone(),
                spectate: p.spectate,
                rejoin: p.rejoin,
                incarnation: p.incarnation,
                cookie: p.cookie,
            }
        });
        if p.welcomed {
            if now.saturating_sub(p.last_ping) >= PING_MS {
                p.last_ping = now;
                sends.push(Message::Ping { stamp: now });
            }
            if !p.started && now.saturating_sub(p.last_ready_sent) >= 500 {
                p.last_ready_sent = now;
                sends.push(Message::Ready { ready: p.ready });
                // Only while the host's lobby shows another car than the one we asked for.
                if p.lobby_car.as_ref().is_some_and(|c| *c != p.car) {
                    sends.push(Message::Car { car: p.car.clone() });
                }
                if let Some(nick) = &p.nick_wanted {
                    sends.push(Message::Nick { nick: nick.clone() });
                }
            }
            if p.started {
                // Simulate every confirmed frame we have, in order.
                let mut advanced = 0u32;
                while advanced < 240 {
                    let Some(Some(frame)) = p.frames.get(p.next_sim as usize) else {
                        break;
                    };
                    let slots = frame.inputs.len();
                    let tick_after = p.next_sim + 1;
                    self.out.requests.push(Request::AdvanceTick {
                        tick: Tick(p.next_sim),
                        inputs: decode_frame(frame, slots),
                        report_hash: tick_after % hash_every == 0,
                        snapshot: false,
                    });
                    p.next_sim += 1;
                    advanced += 1;
                }
                // Our estimate of the host's clock, and the inputs due for it.
                let clock = p.est_start.map_or(0, |s| ((now as f64 - s) / TICK_MS).max(0.0) as u32);
                // Frames should have arrived up to the host's clock less a one-way trip; ticks
                // beyond that (and a tick of jitter) that we could not simulate are stalls.
                let in_flight = (self.stats.rtt_ms / 2.0 / TICK_MS).ceil() as u32 + 1;
                if clock > p.last_clock_frame {
                    if clock > p.next_sim + in_flight {
                        tracing::debug!(
                            tick = p.next_sim,
                            behind = clock - p.next_sim,
                            "stalled: waiting for frames"
                        );
                        self.stats.stall_ticks += clock - p.last_clock_frame;
                    }
                    p.last_clock_frame = clock;
                }
                let mut sampled = 0u32;
                if p.slot.is_some() && p.est_start.is_some() {
                    let due = clock.max(p.next_sim) + p.delay as u32;
                    p.sampled_below = p.sampled_below.max(p.next_sim);
                    while p.sampled_below <= due && sampled < MAX_INPUTS as u32 {
                        self.out.requests.push(Request::SampleInput {
                            tick: Tick(p.sampled_below),
                        });
                        p.sampled_below += 1;
                        sampled += 1;
                    }
                }
                // Inputs (with every unacknowledged one) when there are new ones or new frames to
                // acknowledge, and at least every resend interval.
                if sampled > 0 || advanced > 0 || now.saturating_sub(p.last_inputs_sent) >= RESEND_MS {
                    p.last_inputs_sent = now;
                    let first = p.unacked.first_key_value().map_or(p.next_sim, |(t, _)| *t);
                    let inputs: Vec<WireInput> = p
                        .unacked
                        .range(first..)
                        .take(MAX_INPUTS)
                        .scan(first, |expect, (t, i)| {
                            (*t == *expect).then(|| {
                                *expect += 1;
                                *i
                            })
                        })
                        .collect();
                    let frames_below = p.frames.iter().take_while(|f| f.is_some()).count() as u32;
                    if let Ok(inputs) = CodedInputs::encode(&inputs) {
                        sends.push(Message::Inputs {
                            race: p.race.unwrap_or(0),
                            first_tick: first,
                            inputs,
                            frames_below: tick_offset(first, frames_below),
                        });
                    }
                }
                compare_tick_hashes(p, &mut self.stats);
                // Compare hashes both sides have.
                let mut mismatch = None;
                for (t, theirs) in p.host_hashes.range(p.checked_below..) {
                    match p.own_hashes.get(t) {
                        Some(ours) if ours != theirs => {
                            mismatch = Some(*t);
                            break;
                        }
                        Some(_) => {
                            p.checked_below = t + 1;
                            self.stats.hashes_checked += 1;
                            // Agreeing there, the states agree: a per-tick mismatch before it
                            // was not a desync (only a fold collision could make one).
                            if p.tick_desync.is_some_and(|d| d <= *t) {
                                p.tick_desync = None;
                            }
                        }
                        None => {}
                    }
                }
                if let Some(t) = mismatch {
                    let asked_recently = p.resync_asked.is_some_and(|a| now.saturating_sub(a) < RESEND_MS * 5);
                    if !asked_recently {
                        // Counted once: here unless the per-tick hash found it first.
                        if p.resync_asked.is_none() && p.tick_desync.is_none() {
                            self.stats.desyncs_detected += 1;
                            self.stats.last_desync_tick = Some(t);
                            if self.stats.desync_ticks.len() < MAX_DESYNC_TICKS {
                                self.stats.desync_ticks.push(t);
                            }
                        }
                        tracing::warn!(
                            tick = t,
                            "desync: the host's state hash differs; asking for its snapshot"
                        );
                        p.resync_asked = Some(now);
                        p.repair_tick = Some(t);
                        sends.push(Message::ResyncRequest { tick: t });
                    }
                }
            }
        }
        let (host, incarnation) = (p.host, p.incarnation);
        // A Join's header is always our incarnation: the host's answer echoes it.
        if let Some(join) = join {
            self.push_with_header(host, incarnation, join);
        }
        for m in sends {
            self.push(host, m);
        }
        self.peer_migration(now);
    }
}

/// Compares the host's per-tick hashes with ours, oldest first, as far as we have simulated:
/// the first mismatch of a desync is counted at its own tick (then the interval's deep hash
/// asks for the repair); one we can no longer compare (our own is gone or was never made, as
/// after a snapshot) is dropped.
fn compare_tick_hashes(p: &mut Peer, stats: &mut SessionStats) {
    while let Some((&t, &theirs)) = p.host_tick_hashes.first_key_value() {
        let newest_own = p.own_tick_hashes.last_key_value().map(|(t, _)| *t);
        if newest_own.is_none_or(|newest| newest < t) {
            break; // not simulated that far yet
        }
        p.host_tick_hashes.pop_first();
        let Some(&ours) = p.own_tick_hashes.get(&t) else {
            continue;
        };
        stats.tick_hashes_checked += 1;
        if ours != theirs && p.tick_desync.is_none() && p.resync_asked.is_none() && t >= p.checked_below {
            tracing::warn!(tick = t, "desync: the host's per-tick hash differs from ours");
            p.tick_desync = Some(t);
            stats.desyncs_detected += 1;
            stats.tick_hash_desyncs += 1;
            stats.last_desync_tick = Some(t);
            if stats.desync_ticks.len() < MAX_DESYNC_TICKS {
                stats.desync_ticks.push(t);
            }
        }
    }
}
