//! Host migration and the quorum: when the host is silent for the timeout, peers exchange
//! candidacies and all pick the same one (in-sync peers first, then lowest slot, then lowest
//! address); the chosen joiner becomes the host from its own state. Only a majority elects or
//! races: one rule, [`Quorum`], used by an election and by a host. A peer that hears fewer than
//! half of the last roster (the old host counted) pauses and says so instead of racing on as a
//! second session, follows whoever the majority elects once it hears them, and gives up after
//! [`CUT_OFF_TIMEOUTS`] timeouts; a host that hears too few holds its clock the same way.
//! May import: tracing, net::{messages, secure, admission}, sim::{input, hash, time}, std::net (addresses only).

use super::*;

/// Whether a peer hears enough of the session to decide anything (elect, or race on as host),
/// and since when it does not.
#[derive(Default)]
pub(super) struct Quorum {
    cut_off_since: Option<u64>,
}

/// What [`Quorum::check`] finds.
#[derive(Debug, PartialEq, Eq)]
pub(super) enum QuorumVerdict {
    /// More than half of the members are heard.
    Majority,
    /// Too few are heard: wait (said once per outage, as `Event::CutOff`).
    CutOff,
    /// Too few for too long, since `since`: give up.
    GiveUp {
        /// When the outage began (ms).
        since: u64,
    },
}

impl Quorum {
    /// `heard` of `members` (this peer counted in both) are heard at `now`. Only a strict
    /// majority decides: two halves of a split cannot both race on. The verdict is also the
    /// session's `cut_off` counter, and the first poll of an outage says so.
    pub(super) fn check(&mut self, sh: &mut Shared, now: u64, heard: usize, members: usize) -> QuorumVerdict {
        if 2 * heard > members {
            self.cut_off_since = None;
            sh.stats.cut_off = None;
            return QuorumVerdict::Majority;
        }
        let (heard, members) = (heard as u8, members as u8);
        sh.stats.cut_off = Some((heard, members));
        let since = *self.cut_off_since.get_or_insert_with(|| {
            sh.out.events.push(Event::CutOff { heard, members });
            now
        });
        if now.saturating_sub(since) > CUT_OFF_TIMEOUTS * sh.config.timeout_ms {
            QuorumVerdict::GiveUp { since }
        } else {
            QuorumVerdict::CutOff
        }
    }
}

/// A peer's view of an election after the host went silent.
pub(super) struct Migration {
    since: u64,
    last_sent: u64,
    /// Candidates heard: address -> (rank, when).
    pub(super) heard: BTreeMap<SocketAddr, ((u8, u8), u64)>,
    /// The candidate we wait for, and since when.
    waiting_for: Option<(SocketAddr, u64)>,
    /// Candidates that were elected but never announced themselves.
    dead: Vec<SocketAddr>,
    /// Whether this peer hears enough of the session to elect anyone.
    quorum: Quorum,
}

impl Migration {
    /// An election starting at `now`, nobody heard yet.
    fn new(now: u64) -> Migration {
        Migration {
            since: now,
            last_sent: 0,
            heard: BTreeMap::new(),
            waiting_for: None,
            dead: Vec::new(),
            quorum: Quorum::default(),
        }
    }

    /// The candidates heard within the last second that did not fail us.
    fn live_candidates(&self, now: u64) -> impl Iterator<Item = (&SocketAddr, &(u8, u8))> {
        self.heard
            .iter()
            .filter(move |(a, (_, at))| now.saturating_sub(*at) <= 1000 && !self.dead.contains(a))
            .map(|(a, (rank, _))| (a, rank))
    }

    /// The settled election's winner is not us: wait for `best` to announce itself; one that
    /// stays silent for the timeout is dead to us, and the next best is waited for.
    fn wait_for(&mut self, best: SocketAddr, now: u64, timeout: u64) {
        match self.waiting_for {
            Some((w, _)) if w != best => self.waiting_for = Some((best, now)),
            Some((w, since)) if now.saturating_sub(since) > timeout => {
                self.dead.push(w);
                self.waiting_for = None;
            }
            None => self.waiting_for = Some((best, now)),
            Some(_) => {}
        }
    }
}

/// A peer's rank as a candidate for host: in-sync peers first, then by slot (spectators last);
/// equal ranks are ordered by address. Every peer computes the same order.
fn rank(in_sync: bool, slot: Option<u8>) -> (u8, u8) {
    (u8::from(!in_sync), slot.unwrap_or(u8::MAX))
}

impl JoinerRole {
    /// Whether our state is the host's as far as we know (no repair under way).
    fn in_sync(&self) -> bool {
        self.resync_asked.is_none() && self.incoming.is_none()
    }

    /// The election after the host went silent: every peer sends its candidacy to the others,
    /// and after [`MIGRATE_SETTLE_MS`] the best candidate heard (ours included) takes over; the
    /// others wait for its `NewHost`, and drop it from the candidates if it never comes. True
    /// when we won and must take over.
    pub(super) fn election(&mut self, sh: &mut Shared, now: u64) -> bool {
        let timeout = sh.config.timeout_ms;
        let Some(me) = self.me else { return false };
        if !sh.config.migrate || !self.started || self.refused || self.race.is_none() {
            return false;
        }
        let silent = now.saturating_sub(self.last_host_heard);
        // The host is back (the outage was ours, or short): no election. One that left is not.
        if self.migration.is_some() && silent <= timeout / 2 && !self.host_left {
            self.migration = None;
        }
        if self.migration.is_none() {
            sh.stats.cut_off = None;
        }
        if self.migration.is_none() && (silent > timeout || self.host_left) {
            self.migration = Some(Migration::new(now));
        }
        let candidacy = Message::Migrate(Migrate {
            race: self.race.unwrap_or(0),
            slot: self.slot,
            in_sync: self.in_sync(),
            tick: self.next_sim,
        });
        let mine = (rank(self.in_sync(), self.slot), me);
        // The electorate: the last roster (us included) and the old host, unless it left.
        let host_listed = self.roster.iter().any(|m| m.addr == self.host);
        let members = match (self.host_left, host_listed) {
            (false, false) => self.roster.len() + 1,
            (true, true) => self.roster.len() - 1,
            _ => self.roster.len(),
        };
        let Some(m) = self.migration.as_mut() else { return false };
        let mut sends = Vec::new();
        if now.saturating_sub(m.last_sent) >= RESEND_MS {
            m.last_sent = now;
            let others = self.roster.iter().map(|m| m.addr);
            sends.extend(others.filter(|a| *a != me && !m.dead.contains(a)));
        }
        let mut take_over = false;
        if now.saturating_sub(m.since) >= MIGRATE_SETTLE_MS {
            let voters = 1 + m.live_candidates(now).count();
            match m.quorum.check(sh, now, voters, members) {
                // A minority (alone behind a partition, or unknown to the others) elects
                // nobody: two hosts would race two different races.
                QuorumVerdict::CutOff => {}
                QuorumVerdict::GiveUp { .. } => {
                    self.host_lost = true;
                    sh.out.events.push(Event::HostLost {
                        silent_ms: now.saturating_sub(self.last_host_heard),
                    });
                }
                QuorumVerdict::Majority => {
                    let best = m.live_candidates(now).map(|(a, r)| (*r, *a)).chain([mine]).min();
                    match best.map_or(me, |(_, a)| a) {
                        best if best == me => take_over = true,
                        best => m.wait_for(best, now, timeout),
                    }
                }
            }
        }
        for to in sends {
            self.send_to(sh, to, candidacy.clone());
        }
        take_over
    }

    /// Packets to a peer from another member: candidacies and a new host's announcement.
    pub(super) fn on_other(&mut self, sh: &mut Shared, now: u64, from: SocketAddr, packet: Packet) -> bool {
        let timeout = sh.config.timeout_ms;
        // Another member (never ourselves: a packet "from" our own address is a forgery), with
        // the id only this pair knows, so no third member passes for the sender.
        let member = self.me != Some(from) && self.roster.iter().any(|m| m.addr == from && m.pair_id != 0);
        let ours = packet.session == self.id_with(from);
        if !sh.config.migrate || !self.welcomed || !ours || !member {
            return false;
        }
        // Only while our host is quiet too: a peer that lost the host alone cannot take it over.
        let host_quiet = self.host_left || now.saturating_sub(self.last_host_heard) > timeout / 2;
        match packet.message {
            Message::Migrate(Migrate { race, in_sync, .. }) => {
                if self.race != Some(race) || !self.started {
                    return false;
                }
                // Ranked by the slot the roster has for the sender, never the one it claims: a
                // member claiming slot 0 would otherwise win every election. (Whether it is in
                // sync only it can say.)
                let slot = self.roster.iter().find(|m| m.addr == from).and_then(|m| m.slot);
                if host_quiet {
                    let m = self.migration.get_or_insert_with(|| Migration::new(now));
                    m.heard.insert(from, (rank(in_sync, slot), now));
                }
                true
            }
            Message::NewHost(NewHost { race, tick }) => {
                if self.race != Some(race) || !self.started || !(host_quiet || self.migration.is_some()) {
                    return false;
                }
                self.follow_new_host(sh, now, from, tick);
                true
            }
            _ => false,
        }
    }

    /// The member at `from` took the host's place at `tick`: the race goes on from its state,
    /// so its snapshot replaces ours, and frames and hashes of the old host past `tick` may not
    /// be the new host's.
    fn follow_new_host(&mut self, sh: &mut Shared, now: u64, from: SocketAddr, tick: u32) {
        let new_slot = self.roster.iter().find(|m| m.addr == from).and_then(|m| m.slot);
        // With the new host, our pair's id: it keeps it as our own.
        self.conn = self.id_with(from);
        // An old host that said it left is in no later electorate either.
        let old = self.host;
        if self.host_left {
            self.roster.retain(|m| m.addr != old);
        }
        self.host_left = false;
        self.host = from;
        self.migration = None;
        self.last_host_heard = now;
        self.roster.retain(|m| m.addr != from);
        self.frames.truncate(tick as usize);
        self.host_hashes.retain(|t, _| *t <= tick);
        self.host_tick_hashes.retain(|t, _| *t <= tick);
        self.resync_asked = Some(now);
        self.incoming = None;
        self.est_start = None;
        self.last_clock_frame = tick;
        sh.stats.migrated_at = Some(tick);
        sh.stats.new_host_slot = new_slot;
    }

    /// This peer as the host of the race from its own state at the tick its sim is at, with
    /// the other members of the roster as its peers; each gets a snapshot, which the app is
    /// asked to store. None before the race's start or the roster are known.
    pub(super) fn host_from_here(&self, sh: &mut Shared, now: u64) -> Option<HostRole> {
        let (Some(me), Some(setup)) = (self.me, self.setup.clone()) else {
            return None;
        };
        let tick = self.next_sim;
        tracing::warn!(tick, "the host is silent: this peer takes its place");
        let frames: Vec<WireFrame> = self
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
        let peers: Vec<Member> = self
            .roster
            .iter()
            .filter(|m| m.addr != me)
            .map(|m| Member::taken_over(m, held_of(m.slot), now, tick))
            .collect();
        let cookie_key = random_key_from(&mut sh.ids);
        let host = HostRole {
            local_held: held_of(self.slot),
            peers,
            frames,
            start_ms: Some(now.saturating_sub((tick as f64 * TICK_MS) as u64)),
            local_inputs: self.unacked.range(tick..).map(|(t, i)| (*t, *i)).collect(),
            sampled_below: self.sampled_below.max(tick),
            recent_hashes: self.own_hashes.range(..=tick).map(|(t, h)| (*t, *h)).collect(),
            tick_hashes: self
                .own_tick_hashes
                .range(tick.saturating_sub(KEPT_TICK_HASHES as u32 - 1)..=tick)
                .map(|(t, h)| (*t, *h))
                .collect(),
            race: self.race.unwrap_or(0),
            race_type: self.race_type,
            restart: self.restart,
            nick: self.nick.clone(),
            lobby_changed: false,
            last_lobby_sent: now,
            took_over_at: Some(tick),
            // The old host's car leaves the race at the first new frame.
            retire_next: self.host_slot.map_or(0, |s| 1u64 << s),
            ..HostRole::new(setup, self.slot, cookie_key)
        };
        sh.stats.migrated_at = Some(tick);
        sh.stats.new_host_slot = self.slot;
        sh.out.requests.push(Request::StoreSnapshot { tick: Tick(tick) });
        Some(host)
    }
}

impl Member {
    /// A member of the roster as a new host takes it over at `tick`: still racing, owed a
    /// snapshot and the announcement of its new host, its last input held.
    fn taken_over(member: &RosterMember, held: WireInput, now: u64, tick: u32) -> Member {
        let RosterMember {
            addr,
            slot,
            token_digest,
            pair_id,
        } = *member;
        Member {
            // Unknown here: a Join from there is a restarted process. Not 0, which anyone could
            // send to pass for this member (a Join of a known incarnation counts as hearing
            // from it): the pair's id, which only the member knows and never sends as one.
            incarnation: pair_id,
            addr,
            slot,
            last_heard: now,
            frames_below: 0,
            inputs: BTreeMap::new(),
            inputs_below: tick,
            held,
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
            token_digest,
            away_since: None,
            announce_new_host: true,
            // The old host's ids are unknown here: our pair's id is the member's own from now on.
            conn: pair_id,
        }
    }
}
