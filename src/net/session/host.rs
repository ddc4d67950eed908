//! The host's side: admission of joiners (before any slot is given, a few new addresses per
//! second), the messages of its peers, and each tick's frame assembly on its own clock (held
//! inputs for late or away players, retirements), frames and hashes out, lobby and roster.
//! May import: tracing, net::{messages, secure, admission}, sim::{input, hash}, std::net (addresses only).

use super::*;

/// What a Join asks for (the fields of [`Message::Join`]).
struct JoinAsk<'a> {
    program: &'a str,
    assets: u64,
    spectate: bool,
    car: &'a str,
    nick: &'a str,
    rejoin: Option<(u8, u64)>,
    incarnation: u32,
    cookie: &'a [u8; crate::net::messages::COOKIE],
    /// The id the Join's header carried: the host's answers echo it.
    echo: u32,
}

impl Session {
    /// One datagram from `from`, decoded: a join from anyone, the rest only from a known peer of
    /// this session, one handler per message kind.
    pub(super) fn host_handle(&mut self, now: u64, from: SocketAddr, packet: Packet) -> bool {
        if let Message::Join {
            program,
            assets,
            spectate,
            car,
            nick,
            rejoin,
            incarnation,
            cookie,
        } = &packet.message
        {
            let join = JoinAsk {
                program,
                assets: *assets,
                spectate: *spectate,
                car,
                nick,
                rejoin: *rejoin,
                incarnation: *incarnation,
                cookie,
                echo: packet.session,
            };
            return self.host_on_join(now, from, join);
        }
        // Only a present peer, with its own id: no one else passes for it.
        if packet.session != self.expected_header(from) {
            return false;
        }
        let Role::Host(h) = &mut self.role else { return false };
        let Some(i) = h.peers.iter().position(|p| p.addr == from && !p.gone) else {
            return false;
        };
        let peer = &mut h.peers[i];
        peer.last_heard = now;
        if peer.away_since.take().is_some() {
            self.stats.rejoins += 1;
        }
        match packet.message {
            Message::Inputs {
                race,
                first_tick,
                inputs,
                frames_below,
            } => match (inputs.decode(), offset_tick(first_tick, frames_below as i64)) {
                (Ok(inputs), Some(frames_below)) => {
                    self.host_on_inputs(now, i, race, first_tick, &inputs, frames_below)
                }
                _ => false, // validated on decoding: never here
            },
            Message::Chat { text } => self.host_on_chat(i, text),
            Message::Ready { ready } => self.host_on_ready(i, ready),
            Message::Car { car } => self.host_on_car(i, car),
            Message::Nick { nick } => self.host_on_nick(i, nick),
            Message::ResyncRequest { tick } => self.host_on_resync_request(now, i, tick),
            Message::SnapshotAck { tick } => self.host_on_snapshot_ack(i, tick),
            Message::Leave => self.host_on_leave(i),
            Message::Pong { .. } => true,
            _ => false,
        }
    }

    /// A join: a known address is welcomed again (a repeated Join), or, from a restarted
    /// process there (another incarnation), is taken as that peer leaving and someone joining;
    /// a new one, within the admission rate, is checked (program, assets, car, room) and given a
    /// free slot or a spectator's place.
    fn host_on_join(&mut self, now: u64, from: SocketAddr, join: JoinAsk<'_>) -> bool {
        let JoinAsk {
            program,
            assets,
            spectate,
            car,
            nick,
            rejoin,
            incarnation,
            cookie,
            echo,
        } = join;
        let plain = self.secure.is_none();
        let session = self.config.session_id;
        let Role::Host(h) = &mut self.role else { return false };
        let known = h.peers.iter().position(|p| p.addr == from && !p.gone);
        if let Some(i) = known {
            if h.peers[i].incarnation == incarnation {
                // A repeated Join (or one after an outage in the lobby): the same Welcome.
                h.peers[i].last_heard = now;
                let p = &h.peers[i];
                let welcome = Message::Welcome {
                    slot: p.slot,
                    token: p.token,
                    session,
                    conn: p.conn,
                };
                self.push_with_header(from, echo, welcome);
                return true;
            }
        }
        // Without a join code, nothing but a cookie goes to an address before it proved it
        // receives there by echoing one (a join code's handshake proves it in its own way).
        if plain && !h.cookies.check(now, &from, cookie) {
            if h.cookie_limit.allow(now, from.ip()) {
                let cookie = h.cookies.issue(now, &from);
                self.stats.cookies_sent += 1;
                self.push_with_header(from, echo, Message::Cookie { cookie });
            }
            return true;
        }
        if let Some(i) = known {
            // Its ticket, if it has one, gives the slot back below; without one its old self
            // is gone as if it had left. Its channel stays: with a code this Join came through
            // the new process's own handshake, which replaced the old one's keys (forgetting
            // them stranded the new process, found by scenario seed 154).
            if rejoin.is_none() {
                self.host_mark_gone(i);
            }
        }
        let Role::Host(h) = &mut self.role else { return false };
        // New addresses: a few per second in total, before any work (a flood of forged
        // joins cannot fill the lobby at once).
        if now / 1000 != h.join_second.0 {
            h.join_second = (now / 1000, 0);
        }
        if h.join_second.1 >= JOINS_PER_S {
            return false;
        }
        h.join_second.1 += 1;
        if let Some((slot, token)) = rejoin {
            return self.host_rejoin(now, from, (slot, token), nick, incarnation, echo);
        }
        let denied = h.kicked.contains(&crate::net::admission::prefix_of(from.ip()))
            || h.deny.iter().any(|d| d.matches(nick, from));
        let refuse = if denied {
            Some(RefuseReason::Removed)
        } else if program != self.config.program {
            Some(RefuseReason::ProgramDiffers {
                host: self.config.program.clone(),
                joiner: program.to_string(),
            })
        } else if assets != self.config.assets {
            Some(RefuseReason::AssetsDiffer {
                host: self.config.assets,
                joiner: assets,
            })
        } else if !self.config.known_cars.is_empty() && !self.config.known_cars.iter().any(|c| c == car) {
            Some(RefuseReason::UnknownCar {
                car: car.to_string(),
                available: self.config.known_cars.join(", "),
            })
        } else if h.peers.iter().filter(|p| !p.gone).count() >= MAX_PEERS {
            Some(RefuseReason::Full)
        } else {
            None
        };
        if let Some(reason) = refuse {
            tracing::info!(peer = %from, %reason, "refused a join");
            self.push_with_header(
                from,
                echo,
                Message::Refuse {
                    reason: reason.to_string(),
                },
            );
            return true;
        }
        let taken: Vec<u8> = h.peers.iter().filter_map(|p| p.slot).chain(h.local_slot).collect();
        let slot = if spectate || h.start_ms.is_some() {
            None
        } else {
            (0..h.setup.cars.len() as u8).find(|s| !h.setup.cars[*s as usize].1 && !taken.contains(s))
        };
        let late = h.start_ms.is_some();
        if let Some(s) = slot {
            h.setup.cars[s as usize].0 = car.to_string();
        }
        let token = if slot.is_some() { random_token(&mut self.ids) } else { 0 };
        // Spectators that left are forgotten (players that left keep their place: their car,
        // their frames); so peers coming and going cannot fill the table.
        if h.peers.len() >= MAX_PEERS {
            h.peers.retain(|p| !p.gone || p.slot.is_some());
        }
        let conn = random_token(&mut self.ids) as u32;
        h.peers.push(RemotePeer {
            conn,
            incarnation,
            token,
            token_digest: if token == 0 { 0 } else { token_digest(token) },
            away_since: None,
            announce_new_host: false,
            addr: from,
            slot,
            last_heard: now,
            frames_below: 0,
            inputs: BTreeMap::new(),
            inputs_below: 0,
            held: [0; 4],
            gone: false,
            retired: false,
            started: false,
            snapshot: None,
            last_frames_sent: 0,
            holds_frames_from: 0,
            newest_hash_sends: (0, 0),
            tick_hashes_sent_below: 0,
            tick_hashes_rewound: 0,
            nick: nick.to_string(),
            ready: false,
            late: false,
        });
        h.lobby_changed = true;
        // A spectator joining a running race starts from a snapshot, but only once it has
        // answered with the session id this Welcome carries: a forged sender address never
        // gets a snapshot (no amplification).
        h.peers.last_mut().expect("just pushed").late = late;
        h.roster_changed = true;
        tracing::info!(peer = %from, nick, slot = ?slot, late, "joined");
        self.push_with_header(
            from,
            echo,
            Message::Welcome {
                slot,
                token,
                session,
                conn,
            },
        );
        true
    }

    /// A player's inputs for ticks the host has not assembled yet (a late spectator's first one
    /// also starts its snapshot).
    fn host_on_inputs(
        &mut self,
        now: u64,
        i: usize,
        race: u16,
        first_tick: u32,
        inputs: &[WireInput],
        frames_below: u32,
    ) -> bool {
        let Role::Host(h) = &mut self.role else { return false };
        let peer = &mut h.peers[i];
        if race != h.race || h.start_ms.is_none() {
            return false; // a previous race's, late
        }
        // Inputs go to the host a peer follows: this one follows us.
        peer.announce_new_host = false;
        if peer.late {
            peer.late = false;
            if h.frames.len() > 1 {
                Self::begin_snapshot(h, i, now, None);
            }
        }
        let peer = &mut h.peers[i];
        peer.started = true;
        peer.frames_below = peer.frames_below.max(frames_below.min(h.frames.len() as u32));
        let next = h.frames.len() as u32;
        if peer.slot.is_some() {
            for (k, input) in inputs.iter().enumerate() {
                let t = first_tick.saturating_add(k as u32);
                if t >= next && t < next + WINDOW {
                    peer.inputs.insert(t, *input);
                }
            }
            let mut below = peer.inputs_below.max(next);
            while peer.inputs.contains_key(&below) {
                below += 1;
            }
            peer.inputs_below = below;
        }
        true
    }

    /// A chat line: relayed to everyone, and shown here.
    fn host_on_chat(&mut self, i: usize, text: String) -> bool {
        let Role::Host(h) = &mut self.role else { return false };
        let peer = &mut h.peers[i];
        let from = peer.nick.clone();
        let relay = Message::ChatRelay {
            from: from.clone(),
            text: text.clone(),
        };
        let targets: Vec<SocketAddr> = h.peers.iter().filter(|p| !p.gone).map(|p| p.addr).collect();
        self.out.events.push(Event::Chat { from, text });
        for to in targets {
            self.push(to, relay.clone());
        }
        true
    }

    /// A joiner's ready flag.
    fn host_on_ready(&mut self, i: usize, ready: bool) -> bool {
        let Role::Host(h) = &mut self.role else { return false };
        let peer = &mut h.peers[i];
        if peer.ready != ready {
            peer.ready = ready;
            h.lobby_changed = true;
        }
        true
    }

    /// A joiner's car for its own slot, before the event starts.
    fn host_on_car(&mut self, i: usize, car: String) -> bool {
        let Role::Host(h) = &mut self.role else { return false };
        let peer = &mut h.peers[i];
        // Only before the event starts, for a player's own slot, and a known car.
        let known_car = self.config.known_cars.is_empty() || self.config.known_cars.contains(&car);
        if let (Some(slot), true, true) = (peer.slot, h.start_ms.is_none() && h.race == 0, known_car) {
            if let Some(entry) = h.setup.cars.get_mut(slot as usize) {
                if entry.0 != car {
                    entry.0 = car;
                    h.lobby_changed = true;
                }
            }
        }
        true
    }

    /// A member's new nick: taken only in the lobby, trimmed, when no other member (nor the
    /// host) goes by it (case aside), so a kick by nick still names one person, and when the
    /// host does not refuse that nick.
    fn host_on_nick(&mut self, i: usize, nick: String) -> bool {
        let Role::Host(h) = &mut self.role else { return false };
        let nick = nick.trim().to_string();
        let lobby = h.start_ms.is_none() && h.race == 0;
        let taken = h.nick.eq_ignore_ascii_case(&nick)
            || h.peers
                .iter()
                .enumerate()
                .any(|(k, p)| k != i && !p.gone && p.nick.eq_ignore_ascii_case(&nick));
        // A nick the host refuses at the door (`--kick NICK`) cannot be taken by a rename.
        let denied = h
            .deny
            .iter()
            .any(|d| matches!(d, KickTarget::Nick(n) if n.eq_ignore_ascii_case(&nick)));
        if lobby && !taken && !denied && crate::net::messages::name_ok(&nick) && h.peers[i].nick != nick {
            h.peers[i].nick = nick;
            h.lobby_changed = true;
        }
        true
    }

    /// A joiner whose hash differs asks for the state of `tick` (or the latest kept).
    fn host_on_resync_request(&mut self, now: u64, i: usize, tick: u32) -> bool {
        let Role::Host(h) = &mut self.role else { return false };
        let peer = &mut h.peers[i];
        self.stats.resyncs += 1;
        tracing::info!(peer = %peer.addr, tick, "resync asked: sending the snapshot");
        if peer.snapshot.is_none() {
            Self::begin_snapshot(h, i, now, Some(tick));
        }
        true
    }

    /// A joiner holds the snapshot of `tick`.
    fn host_on_snapshot_ack(&mut self, i: usize, tick: u32) -> bool {
        let Role::Host(h) = &mut self.role else { return false };
        let peer = &mut h.peers[i];
        if peer.snapshot.as_ref().is_some_and(|s| s.tick == tick) {
            peer.snapshot = None;
            peer.frames_below = peer.frames_below.max(tick);
            peer.holds_frames_from = tick;
        }
        true
    }

    /// A joiner leaves; its keys are forgotten, and in the lobby its slot is free again.
    fn host_on_leave(&mut self, i: usize) -> bool {
        let addr = self.host_mark_gone(i);
        tracing::info!(peer = ?addr, "left");
        if let (Some(sec), Some(addr)) = (self.secure.as_mut(), addr) {
            sec.forget(&addr);
        }
        true
    }

    /// Peer `i` is gone (in the lobby its slot is free again); its address, to forget its keys
    /// unless they are already another's.
    fn host_mark_gone(&mut self, i: usize) -> Option<SocketAddr> {
        let Role::Host(h) = &mut self.role else { return None };
        let lobby = h.start_ms.is_none() && h.race == 0;
        let peer = &mut h.peers[i];
        peer.gone = true;
        if lobby {
            peer.slot = None;
            h.lobby_changed = true;
        }
        h.roster_changed = true;
        Some(peer.addr)
    }

    pub(super) fn host_tick(&mut self, now: u64) {
        let config_delay = self.config.input_delay;
        // The bytes a packet may take: a join code's channel adds its own (see `push`).
        let limit = MAX_PACKET - if self.secure.is_some() { DATA_OVERHEAD } else { 0 };
        let session = self.config.session_id;
        let timeout = self.config.timeout_ms;
        let lobby_timeout = self.config.lobby_timeout_ms.max(timeout);
        let grace = self.config.grace_ms;
        let away = self.config.away;
        let hash_every = self.config.hash_every.max(1) as u32;
        let Role::Host(h) = &mut self.role else { return };
        let mut sends: Vec<(SocketAddr, Message)> = Vec::new();
        // Peers silent too long: a player of a running race is away for its grace period (its
        // car held or parked, see `AwayPolicy`), then gone; anyone else is gone at once.
        let mut forget = Vec::new();
        // In the lobby a silent joiner (a crashed one, or a copied Join that never speaks again)
        // is gone at once: its slot is free again and nobody waits for it to be ready.
        let lobby = h.start_ms.is_none() && h.race == 0;
        for p in h.peers.iter_mut().filter(|p| !p.gone) {
            let silent = now.saturating_sub(p.last_heard) > timeout;
            if lobby {
                if now.saturating_sub(p.last_heard) > lobby_timeout {
                    p.gone = true;
                    p.slot = None;
                    h.lobby_changed = true;
                }
            } else if h.start_ms.is_some() {
                match p.away_since {
                    None if silent && h.start_ms.is_some() && p.slot.is_some() => {
                        p.away_since = Some(now);
                        self.stats.drops += 1;
                        tracing::warn!(peer = %p.addr, slot = ?p.slot, "silent: its car is held until it comes back");
                    }
                    None if silent => p.gone = true,
                    Some(since) if now.saturating_sub(since) > grace => p.gone = true,
                    _ => {}
                }
            }
            if p.gone {
                h.roster_changed = true;
                forget.push(p.addr);
            }
        }
        if let Some(sec) = self.secure.as_mut() {
            for a in forget {
                sec.forget(&a);
            }
        }
        // After a change the roster goes out every 200 ms for 2 s: a member that missed it (lost,
        // or overtaken by it before its Welcome) must have it before the host may vanish.
        if h.roster_changed {
            h.roster_burst_until = now + ROSTER_BURST_MS;
        }
        let every = if now < h.roster_burst_until {
            ROSTER_MS / 5
        } else {
            ROSTER_MS
        };
        if h.roster_changed || now.saturating_sub(h.last_roster_sent) >= every {
            let changed = std::mem::take(&mut h.roster_changed);
            h.last_roster_sent = now;
            // Players first (they may take over), then spectators, as many as fit.
            let mut members: Vec<(SocketAddr, Option<u8>, u64)> = h
                .peers
                .iter()
                .filter(|p| !p.gone)
                .map(|p| (p.addr, p.slot, p.token_digest))
                .collect();
            members.sort_by_key(|(_, slot, _)| slot.is_none());
            members.truncate(crate::net::messages::MAX_ROSTER);
            let addrs: Vec<SocketAddr> = members.iter().map(|m| m.0).collect();
            // With a code, each member's keys to the others ride in its own channel: on every
            // round for ten after a change (a lossy link must not leave a member without the
            // channels an election needs), then every fifth.
            h.pair_rounds = if changed { 0 } else { h.pair_rounds.saturating_add(1) };
            let send_keys = h.pair_rounds < 12 || h.pair_rounds % 5 == 0;
            for (you, (addr, _, _)) in members.iter().enumerate() {
                sends.push((
                    *addr,
                    Message::Roster {
                        race: h.race,
                        members: members.clone(),
                        you: you as u8,
                        host_slot: h.local_slot,
                    },
                ));
                if let (Some(sec), true) = (self.secure.as_mut(), send_keys) {
                    let keys = sec.pair_keys_for(*addr, &addrs);
                    for page in keys.chunks(crate::net::messages::MAX_PAIR_KEYS) {
                        sends.push((
                            *addr,
                            Message::PairKeys {
                                you: *addr,
                                keys: page.to_vec(),
                            },
                        ));
                    }
                }
            }
        }
        if h.start_ms.is_none() && (h.lobby_changed || now.saturating_sub(h.last_lobby_sent) >= 500) {
            h.lobby_changed = false;
            h.last_lobby_sent = now;
            // Players first, then spectators, as many as fit one datagram (at ~30 entries the
            // whole list did not, and the lobby was never sent).
            let mut players = Self::lobby_of(h);
            players.sort_by_key(|e| e.slot.is_none());
            let lobby_message = |players: Vec<LobbyEntry>| Message::Lobby {
                players,
                setup: h.setup.clone(),
                race_type: h.race_type,
            };
            let fits = |players: &[LobbyEntry]| {
                Packet {
                    session,
                    message: lobby_message(players.to_vec()),
                }
                .encode()
                .is_some_and(|b| b.len() <= limit)
            };
            while players.len() > 1 && !fits(&players) {
                players.pop();
            }
            let lobby = lobby_message(players);
            for p in h.peers.iter().filter(|p| !p.gone) {
                sends.push((p.addr, lobby.clone()));
            }
        }
        let Some(mut start) = h.start_ms else {
            for (to, m) in sends {
                self.push(to, m);
            }
            return;
        };
        // Quorum: a host that hears too few of its peers may be the one cut off, while the
        // others elect a new host; racing on would make a second race. It holds its clock
        // (no frames) until it hears a majority again, and gives up after a while.
        let heard = 1 + h
            .peers
            .iter()
            .filter(|p| !p.gone && now.saturating_sub(p.last_heard) <= timeout)
            .count();
        let members = 1 + h.peers.iter().filter(|p| !p.gone).count();
        if h.gave_up {
            return;
        }
        if 2 * heard <= members {
            self.stats.cut_off = Some((heard as u8, members as u8));
            let since = *h.cut_off_since.get_or_insert_with(|| {
                self.out.events.push(Event::CutOff {
                    heard: heard as u8,
                    members: members as u8,
                });
                now
            });
            if now.saturating_sub(since) > CUT_OFF_TIMEOUTS * timeout {
                h.gave_up = true;
                self.out.events.push(Event::HostLost {
                    silent_ms: now.saturating_sub(since) + timeout,
                });
                return;
            }
            // The clock stands: the next frame is due only once the majority is back.
            start = now.saturating_sub((h.frames.len() as f64 * TICK_MS) as u64);
            h.start_ms = Some(start);
        } else {
            h.cut_off_since = None;
            self.stats.cut_off = None;
        }
        let delay = config_delay.unwrap_or(self.stats.input_delay_ticks);
        // Assemble the frames the host clock has reached.
        let target = ((now - start) as f64 / TICK_MS) as u32;
        let slots = h.setup.cars.len();
        let mut assembled = 0;
        while (h.frames.len() as u32) < target && assembled < 8 {
            let f = h.frames.len() as u32;
            let mut frame = WireFrame {
                inputs: vec![[0; 4]; slots],
                // Knocked-out players' cars leave at the first tick: they watch this race.
                retire: (if f == 0 { h.eliminated } else { 0 }) | std::mem::take(&mut h.retire_next),
            };
            if let Some(s) = h.local_slot {
                if let Some(i) = h.local_inputs.remove(&f) {
                    h.local_held = i;
                }
                frame.inputs[s as usize] = h.local_held;
            }
            for p in h.peers.iter_mut() {
                let Some(s) = p.slot else { continue };
                if p.gone {
                    if !p.retired {
                        p.retired = true;
                        frame.retire |= 1 << s;
                    }
                    continue;
                }
                if p.away_since.is_some() {
                    frame.inputs[s as usize] = away.input(p.held);
                    continue;
                }
                match p.inputs.remove(&f) {
                    Some(i) => p.held = i,
                    None if f > 0 => self.stats.inputs_late += 1,
                    None => {}
                }
                frame.inputs[s as usize] = p.held;
            }
            let tick_after = f + 1;
            self.out.requests.push(Request::AdvanceTick {
                tick: Tick(f),
                inputs: decode_frame(&frame, slots),
                report_hash: tick_after.is_multiple_of(hash_every),
                snapshot: tick_after.is_multiple_of(hash_every),
            });
            h.frames.push(frame);
            assembled += 1;
        }
        // The host's own input for the frame `delay` ahead of its clock.
        if h.local_slot.is_some() {
            while h.sampled_below <= target + delay as u32 {
                self.out.requests.push(Request::SampleInput {
                    tick: Tick(h.sampled_below),
                });
                h.sampled_below += 1;
            }
        }
        let next = h.frames.len() as u32;
        for p in h.peers.iter_mut().filter(|p| !p.gone) {
            if !p.started && now.saturating_sub(h.last_start_sent) >= RESEND_MS {
                sends.push((
                    p.addr,
                    Message::Start {
                        race: h.race,
                        race_type: h.race_type,
                        setup: h.setup.clone(),
                        hash_every: hash_every as u16,
                        restart: h.restart,
                    },
                ));
            }
            if p.announce_new_host && now.saturating_sub(h.last_start_sent) >= RESEND_MS {
                sends.push((
                    p.addr,
                    Message::NewHost {
                        race: h.race,
                        tick: h.took_over_at.unwrap_or(0),
                    },
                ));
            }
            if p.late || p.away_since.is_some() {
                continue; // no frames before its snapshot, which waits for its first answer
            }
            if let Some(snap) = &mut p.snapshot {
                if now.saturating_sub(snap.last_sent) >= RESEND_MS {
                    snap.last_sent = now;
                    let count = snap.chunks.len() as u16;
                    for (index, data) in snap.chunks.iter().enumerate() {
                        sends.push((
                            p.addr,
                            Message::SnapshotChunk {
                                tick: snap.tick,
                                index: index as u16,
                                count,
                                checksum: snap.checksum,
                                data: data.clone(),
                            },
                        ));
                    }
                }
                continue;
            }
            let fresh = assembled > 0 && p.frames_below < next;
            if fresh || now.saturating_sub(p.last_frames_sent) >= RESEND_MS {
                p.last_frames_sent = now;
                let first = p.frames_below.min(next);
                let rewind = now.saturating_sub(p.tick_hashes_rewound) >= RESEND_MS;
                if rewind {
                    // Tick hashes go out once each, but what went out since the peer's first
                    // missing frame may be lost (a burst of loss, a partition): now and then
                    // those go again, so a desync in the gap is still found at its tick.
                    p.tick_hashes_rewound = now;
                    p.tick_hashes_sent_below = p.tick_hashes_sent_below.min(first);
                }
                // The newest deep hash rides the next DEEP_HASH_SENDS packets; every one the
                // peer may still lack (it has not acknowledged frames `HASH_WINDOW` past it)
                // goes again with each rewind.
                let newest = h.recent_hashes.back().map(|(t, _)| *t);
                let hashes: Vec<(i32, u64)> = h
                    .recent_hashes
                    .iter()
                    .filter(|(t, _)| first <= t + HASH_WINDOW)
                    .filter(|(t, _)| {
                        rewind
                            || (Some(*t) == newest
                                && (p.newest_hash_sends.0 != *t || p.newest_hash_sends.1 < DEEP_HASH_SENDS))
                    })
                    .take(MAX_HASHES)
                    .map(|(t, v)| (tick_offset(first, *t), *v))
                    .collect();
                if let Some(t) = newest.filter(|t| hashes.iter().any(|(o, _)| first as i64 + *o as i64 == *t as i64)) {
                    let sends = if p.newest_hash_sends.0 == t {
                        p.newest_hash_sends.1
                    } else {
                        0
                    };
                    p.newest_hash_sends = (t, sends.saturating_add(1));
                }
                let tick_hashes = unsent_tick_hashes(&h.tick_hashes, p.tick_hashes_sent_below, first);
                if let Some(sent) = &tick_hashes {
                    p.tick_hashes_sent_below = (first as i64 + sent.first as i64) as u32 + sent.hashes.len() as u32;
                }
                // Coded against the frame before the batch when the peer holds it as received;
                // a resend while nothing new comes (a peer that could not decode, say) is coded
                // against neutral inputs, so it always can.
                let previous = (first > p.holds_frames_from && fresh)
                    .then(|| h.frames.get(first as usize - 1))
                    .flatten();
                // A batch has one slot count (a migrated host's placeholders below its takeover
                // have none).
                let slots = h.frames.get(first as usize).map_or(0, |f| f.inputs.len());
                let even_end = h.frames[first as usize..next as usize]
                    .iter()
                    .position(|f| f.inputs.len() != slots)
                    .map_or(next, |k| first + k as u32);
                let frames_message = |end: u32| {
                    let frames = CodedFrames::encode(previous, &h.frames[first as usize..end as usize]);
                    Some(Message::Frames {
                        race: h.race,
                        first_tick: first,
                        frames: frames.ok()?,
                        hashes: hashes.clone(),
                        tick_hashes: tick_hashes.clone(),
                        inputs_below: p.inputs_below.max(next) - first,
                        // 0: each peer adapts its delay to its own round trip.
                        input_delay: config_delay.unwrap_or(0),
                    })
                };
                let end = batch_end(first, even_end.min(first + MAX_FRAMES as u32), limit, |end| {
                    Packet {
                        session,
                        message: frames_message(end)?,
                    }
                    .encode()
                    .map(|b| b.len())
                });
                let Some(message) = frames_message(end) else {
                    self.stats.oversized += 1; // a frame the code refuses: never built here
                    continue;
                };
                sends.push((p.addr, message));
            }
        }
        if h.peers.iter().any(|p| (!p.started || p.announce_new_host) && !p.gone)
            && now.saturating_sub(h.last_start_sent) >= RESEND_MS
        {
            h.last_start_sent = now;
        }
        for (to, m) in sends {
            self.push(to, m);
        }
    }
}

/// The end of the longest batch of frames from `first` (at most to `end`) whose packet, as
/// `encoded(end)` measures it, fits in `limit` bytes. A frame grows with the slot count (about
/// 66 bytes with 16), so a catching-up peer's 24 frames do not always fit one datagram; a batch
/// that does not fit would never be sent, and the peer would wait for it forever.
fn batch_end(first: u32, end: u32, limit: usize, encoded: impl Fn(u32) -> Option<usize>) -> u32 {
    let mut end = end;
    while end > first + 1 {
        match encoded(end) {
            Some(len) if len <= limit => break,
            // Shrink in proportion to the overshoot (at least one frame), then measure again.
            Some(len) => {
                let fitting = (end - first) as usize * limit / len.max(1);
                end = first + (fitting as u32).clamp(1, end - first - 1);
            }
            None => end = first + (end - first) / 2,
        }
    }
    end
}

/// The oldest [`MAX_TICK_HASHES`] of the host's consecutive per-tick hashes from tick `from`
/// on (from the oldest kept when `from` is older), or none when it has none that new; their
/// first tick as an offset from `first_tick`, the packet's.
fn unsent_tick_hashes(kept: &VecDeque<(u32, u32)>, from: u32, first_tick: u32) -> Option<TickHashes> {
    let start = kept.partition_point(|(t, _)| *t < from);
    let (first, _) = *kept.get(start)?;
    let hashes = kept
        .range(start..)
        .enumerate()
        .take_while(|(k, (t, _))| *t == first + *k as u32)
        .take(MAX_TICK_HASHES)
        .map(|(_, (_, v))| v.to_le_bytes())
        .collect();
    Some(TickHashes {
        first: tick_offset(first_tick, first),
        hashes,
    })
}

#[cfg(test)]
mod batch_tests {
    use super::{batch_end, unsent_tick_hashes, VecDeque, MAX_TICK_HASHES};

    #[test]
    fn batches_shrink_until_their_packet_fits() {
        // 10 bytes of header, 66 a frame: 24 frames are 1594 bytes; 18 fit 1200.
        let size = |first: u32| move |end: u32| Some(10 + 66 * (end - first) as usize);
        assert_eq!(batch_end(0, 24, 1200, size(0)), 18);
        assert_eq!(batch_end(100, 124, 1177, size(100)), 117);
        assert_eq!(batch_end(0, 5, 1200, size(0)), 5, "a batch that fits stays whole");
        assert_eq!(batch_end(7, 8, 10, size(7)), 8, "one frame is always offered");
        // An encoder that refuses (over its own cap) halves the batch.
        let capped = |end: u32| (end <= 6).then_some(600);
        assert_eq!(batch_end(0, 24, 1200, capped), 6);
    }

    #[test]
    fn unsent_tick_hashes_are_the_oldest_consecutive_ones_from_the_tick_asked() {
        let kept: VecDeque<(u32, u32)> = (100..140).map(|t| (t, t * 3)).collect();
        let from = |t| unsent_tick_hashes(&kept, t, 110).map(|h| (h.first, h.hashes.len(), h.hashes[0]));
        assert_eq!(from(0), Some((-10, MAX_TICK_HASHES, 300u32.to_le_bytes())));
        assert_eq!(from(130), Some((20, 10, 390u32.to_le_bytes())));
        assert_eq!(from(140), None, "nothing that new");
        let gap: VecDeque<(u32, u32)> = [(5, 1), (6, 2), (9, 3)].into_iter().collect();
        let run = unsent_tick_hashes(&gap, 0, 0).unwrap();
        assert_eq!((run.first, run.hashes.len()), (5, 2), "stops at a gap");
    }
}
