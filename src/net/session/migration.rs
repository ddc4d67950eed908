//! Host migration: when the host is silent for the timeout, peers exchange candidacies and all
//! pick the same one (in-sync peers first, then lowest slot, then lowest address); the chosen
//! joiner becomes the host from its own state. Only a majority elects: a peer that hears fewer
//! than half of the last roster (the old host counted) pauses and says so instead of racing on
//! as a second session, follows whoever the majority elects once it hears them, and gives up
//! after [`CUT_OFF_TIMEOUTS`] timeouts.
//! May import: tracing, net::{messages, secure, admission}, sim::{input, hash}, std::net (addresses only).

use super::*;

impl Migration {
    /// An election starting at `now`, nobody heard yet.
    fn new(now: u64) -> Migration {
        Migration {
            since: now,
            last_sent: 0,
            heard: BTreeMap::new(),
            waiting_for: None,
            dead: Vec::new(),
            cut_off_since: None,
        }
    }
}

impl Session {
    /// A peer's rank as a candidate for host: in-sync peers first, then by slot (spectators
    /// last); equal ranks are ordered by address. Every peer computes the same order.
    pub(super) fn rank(in_sync: bool, slot: Option<u8>) -> (u8, u8) {
        (u8::from(!in_sync), slot.unwrap_or(u8::MAX))
    }

    pub(super) fn peer_in_sync(p: &Peer) -> bool {
        p.resync_asked.is_none() && p.incoming.is_none()
    }

    /// The election after the host went silent: every peer sends its candidacy to the others,
    /// and after [`MIGRATE_SETTLE_MS`] the best candidate heard (ours included) takes over; the
    /// others wait for its `NewHost`, and drop it from the candidates if it never comes.
    pub(super) fn peer_migration(&mut self, now: u64) {
        let timeout = self.config.timeout_ms;
        let Role::Peer(p) = &mut self.role else { return };
        let Some(me) = p.me else { return };
        if !self.config.migrate || !p.started || p.refused || p.race.is_none() {
            return;
        }
        // The host is back (the outage was ours, or short): no election.
        if p.migration.is_some() && now.saturating_sub(p.last_host_heard) <= timeout / 2 {
            p.migration = None;
        }
        if p.migration.is_none() {
            self.stats.cut_off = None;
        }
        if p.migration.is_none() && now.saturating_sub(p.last_host_heard) > timeout {
            p.migration = Some(Migration::new(now));
        }
        let in_sync = Self::peer_in_sync(p);
        // The electorate: the last roster (us included) and the old host.
        let members = p.roster.len() + usize::from(!p.roster.iter().any(|(a, _, _)| *a == p.host));
        let mine = Self::rank(in_sync, p.slot);
        let (race, slot, tick) = (p.race.unwrap_or(0), p.slot, p.next_sim);
        let Some(m) = p.migration.as_mut() else { return };
        let mut sends = Vec::new();
        if now.saturating_sub(m.last_sent) >= RESEND_MS {
            m.last_sent = now;
            for (addr, _, _) in p.roster.iter().filter(|(a, _, _)| *a != me && !m.dead.contains(a)) {
                sends.push(*addr);
            }
        }
        let mut take_over = false;
        let voters = 1 + m
            .heard
            .iter()
            .filter(|(a, (_, at))| now.saturating_sub(*at) <= 1000 && !m.dead.contains(a))
            .count();
        if now.saturating_sub(m.since) >= MIGRATE_SETTLE_MS && 2 * voters <= members {
            // A minority (alone behind a partition, or unknown to the others) elects nobody:
            // two hosts would race two different races.
            self.stats.cut_off = Some((voters as u8, members as u8));
            let since = *m.cut_off_since.get_or_insert_with(|| {
                self.out.events.push(Event::CutOff {
                    heard: voters as u8,
                    members: members as u8,
                });
                now
            });
            if now.saturating_sub(since) > CUT_OFF_TIMEOUTS * timeout {
                p.host_lost = true;
                self.out.events.push(Event::HostLost {
                    silent_ms: now.saturating_sub(p.last_host_heard),
                });
            }
        } else if now.saturating_sub(m.since) >= MIGRATE_SETTLE_MS {
            m.cut_off_since = None;
            self.stats.cut_off = None;
            let best = m
                .heard
                .iter()
                .filter(|(a, (_, at))| now.saturating_sub(*at) <= 1000 && !m.dead.contains(a))
                .map(|(a, (r, _))| (*r, *a))
                .chain([(mine, me)])
                .min()
                .map(|(_, a)| a)
                .unwrap_or(me);
            if best == me {
                take_over = true;
            } else {
                match m.waiting_for {
                    Some((w, _)) if w != best => m.waiting_for = Some((best, now)),
                    Some((w, since)) if now.saturating_sub(since) > timeout => {
                        m.dead.push(w);
                        m.waiting_for = None;
                    }
                    None => m.waiting_for = Some((best, now)),
                    Some(_) => {}
                }
            }
        }
        for to in sends {
            self.push(
                to,
                Message::Migrate {
                    race,
                    slot,
                    in_sync,
                    tick,
                },
            );
        }
        if take_over {
            self.become_host(now);
        }
    }

    /// Packets to a peer from another peer: candidacies and a new host's announcement.
    pub(super) fn peer_handle_other(&mut self, now: u64, from: SocketAddr, packet: Packet) -> bool {
        let timeout = self.config.timeout_ms;
        let Role::Peer(p) = &mut self.role else { return false };
        if !self.config.migrate
            || !p.welcomed
            || packet.session != self.config.session_id
            || !p.roster.iter().any(|(a, _, _)| *a == from)
        {
            return false;
        }
        // Only while our host is quiet too: a peer that lost the host alone cannot take it over.
        let host_quiet = now.saturating_sub(p.last_host_heard) > timeout / 2;
        match packet.message {
            Message::Migrate {
                race, slot, in_sync, ..
            } => {
                if p.race != Some(race) || !p.started {
                    return false;
                }
                if !host_quiet {
                    return true;
                }
                let m = p.migration.get_or_insert_with(|| Migration::new(now));
                m.heard.insert(from, (Self::rank(in_sync, slot), now));
                true
            }
            Message::NewHost { race, tick } => {
                if p.race != Some(race) || !p.started || !(host_quiet || p.migration.is_some()) {
                    return false;
                }
                let new_slot = p.roster.iter().find(|(a, _, _)| *a == from).and_then(|(_, s, _)| *s);
                p.host = from;
                // With the new host, the session id (it never gave us an id of our own).
                p.conn = 0;
                p.migration = None;
                p.last_host_heard = now;
                p.roster.retain(|(a, _, _)| *a != from);
                // The race goes on from the new host's state: its snapshot replaces ours, and
                // frames and hashes of the old host past `tick` may not be the new host's.
                p.frames.truncate(tick as usize);
                p.host_hashes.retain(|t, _| *t <= tick);
                p.host_tick_hashes.retain(|t, _| *t <= tick);
                p.resync_asked = Some(now);
                p.incoming = None;
                p.est_start = None;
                p.last_clock_frame = tick;
                self.stats.migrated_at = Some(tick);
                self.stats.new_host_slot = new_slot;
                true
            }
            _ => false,
        }
    }

    /// This peer takes the host's place: it hosts the race from its own state at the tick its
    /// sim is at, with the other peers of the roster as its peers; each gets a snapshot.
    pub(super) fn become_host(&mut self, now: u64) {
        let Role::Peer(p) = &mut self.role else { return };
        let (Some(me), Some(setup)) = (p.me, p.setup.clone()) else {
            return;
        };
        let tick = p.next_sim;
        tracing::warn!(tick, "the host is silent: this peer takes its place");
        let frames: Vec<WireFrame> = p
            .frames
            .iter()
            .take(tick as usize)
            .map(|f| {
                f.clone().unwrap_or(WireFrame {
                    inputs: Vec::new(),
                    retire: 0,
                })
            })
            .collect();
        let last = frames.last().map(|f| f.inputs.clone()).unwrap_or_default();
        let held_of = |slot: Option<u8>| slot.and_then(|s| last.get(s as usize).copied()).unwrap_or([0; 4]);
        let peers: Vec<RemotePeer> = p
            .roster
            .iter()
            .filter(|(a, _, _)| *a != me)
            .map(|(addr, slot, digest)| RemotePeer {
                incarnation: 0, // unknown here: a Join from there is a restarted process
                addr: *addr,
                slot: *slot,
                last_heard: now,
                frames_below: 0,
                inputs: BTreeMap::new(),
                inputs_below: tick,
                held: held_of(*slot),
                gone: false,
                retired: false,
                started: true,
                snapshot: None,
                last_frames_sent: 0,
                holds_frames_from: tick, // its snapshot's tick, or later
                newest_hash_sends: (0, 0),
                tick_hashes_sent_below: 0,
                tick_hashes_rewound: 0,
                nick: slot.map_or_else(|| "spectator".into(), |s| format!("slot {s}")),
                ready: true,
                late: true,
                // The token itself is unknown here; its digest checks a rejoin.
                token: 0,
                token_digest: *digest,
                away_since: None,
                announce_new_host: true,
                // The old host's ids are unknown here: the session id from now on.
                conn: 0,
            })
            .collect();
        let local_inputs: BTreeMap<u32, WireInput> = p.unacked.range(tick..).map(|(t, i)| (*t, *i)).collect();
        let recent_hashes: VecDeque<(u32, u64)> = p.own_hashes.range(..=tick).map(|(t, h)| (*t, *h)).collect();
        // The old host's car leaves the race at the first new frame.
        let retire_next = p.host_slot.map_or(0, |s| 1u64 << s);
        let host = Host {
            local_slot: p.slot,
            local_held: held_of(p.slot),
            peers,
            frames,
            start_ms: Some(now.saturating_sub((tick as f64 * TICK_MS) as u64)),
            local_inputs,
            sampled_below: p.sampled_below.max(tick),
            snapshots: VecDeque::new(),
            recent_hashes,
            tick_hashes: p
                .own_tick_hashes
                .range(tick.saturating_sub(KEPT_TICK_HASHES as u32 - 1)..=tick)
                .map(|(t, h)| (*t, *h))
                .collect(),
            last_start_sent: 0,
            race: p.race.unwrap_or(0),
            race_type: p.race_type,
            eliminated: 0,
            restart: p.restart,
            nick: p.nick.clone(),
            lobby_changed: false,
            last_lobby_sent: now,
            refusals: Self::refusal_table(),
            cookies: CookieJar::new(random_key_from(&mut self.ids), b"lockrace join cookie"),
            cookie_limit: Self::cookie_table(),
            kicked: Vec::new(),
            deny: Vec::new(),
            roster_changed: true,
            last_roster_sent: 0,
            pair_rounds: 0,
            roster_burst_until: 0,
            took_over_at: Some(tick),
            cut_off_since: None,
            gave_up: false,
            retire_next,
            join_second: (0, 0),
            setup,
        };
        self.stats.migrated_at = Some(tick);
        self.stats.new_host_slot = p.slot;
        self.role = Role::Host(Box::new(host));
        if let Some(sec) = self.secure.as_mut() {
            sec.become_host();
        }
        self.out.requests.push(Request::StoreSnapshot { tick: Tick(tick) });
    }
}
