//! A joiner's role: its state ([`JoinerRole`]), one handler per message of its host (welcome,
//! lobby, frames, hashes, roster; snapshot chunks in `resync`), and its tick in phases: give
//! up on a host that is gone, the Join until welcomed, keep-alives and lobby choices, then in a
//! race the frames simulated in order, the clock estimate and input delay, its inputs out, the
//! hash comparison, and the election when the host is silent (`migration`).
//! May import: tracing, net::{messages, secure}, sim::{input, hash, race, time}, std::net (addresses only).

use super::*;

/// A joiner's state: its host, its slot, the frames and hashes of the race, its clock estimate,
/// its unacknowledged inputs, and what an election needs (the roster, the race as started).
pub(super) struct JoinerRole {
    pub(super) host: SocketAddr,
    pub(super) nick: String,
    pub(super) car: String,
    pub(super) spectate: bool,
    pub(super) welcomed: bool,
    pub(super) refused: bool,
    /// The host went silent and no election can replace it (said once, as `Event::HostLost`).
    pub(super) host_lost: bool,
    /// The host said `Leave`: it is out of the electorate, and an election starts at once
    /// (a host that quits is no partition; its survivors need not wait for a timeout).
    pub(super) host_left: bool,
    pub(super) slot: Option<u8>,
    pub(super) started: bool,
    pub(super) frames: Vec<Option<WireFrame>>,
    pub(super) next_sim: u32,
    pub(super) est_start: Option<f64>,
    pub(super) sampled_below: u32,
    pub(super) unacked: BTreeMap<u32, WireInput>,
    pub(super) own_hashes: BTreeMap<u32, u64>,
    pub(super) host_hashes: BTreeMap<u32, u64>,
    /// Per-tick hashes, ours and the host's not yet compared (folded to 32 bits).
    pub(super) own_tick_hashes: BTreeMap<u32, u32>,
    pub(super) host_tick_hashes: BTreeMap<u32, u32>,
    /// A per-tick mismatch found at this tick and not yet repaired: it was counted, and the
    /// repair waits for the interval's deep hash (the host keeps snapshots of those ticks, and
    /// forensics compares states there).
    pub(super) tick_desync: Option<u32>,
    /// The hash tick of the last resync request sent.
    pub(super) repair_tick: Option<u32>,
    pub(super) checked_below: u32,
    pub(super) resync_asked: Option<u64>,
    pub(super) incoming: Option<Incoming>,
    pub(super) last_join_sent: Option<u64>,
    pub(super) last_ping: u64,
    pub(super) last_clock_frame: u32,
    pub(super) last_inputs_sent: u64,
    pub(super) loaded_once: bool,
    /// Frames below this tick may be stand-ins (no inputs) for frames a loaded snapshot made
    /// unneeded: a later snapshot of an earlier tick (a new host's) needs the real ones.
    pub(super) stand_ins_below: u32,
    /// The last snapshot loaded, and when it was last acknowledged: the host resends chunks
    /// until an acknowledgement reaches it, so a lost one is repeated.
    pub(super) last_loaded: Option<(u32, u64)>,
    pub(super) delay: u8,
    pub(super) race: Option<u16>,
    pub(super) ready: bool,
    pub(super) last_ready_sent: u64,
    /// Slot and token to take back (a restarted player).
    pub(super) rejoin: Option<(u8, u64)>,
    /// Random per process, sent in every Join (see [`Message::Join`]).
    pub(super) incarnation: u32,
    /// The host's cookie for our address, echoed in the Join.
    pub(super) cookie: [u8; crate::net::messages::COOKIE],
    /// Our id with the host, from the Welcome (0: use the session id).
    pub(super) conn: u32,
    /// When we started joining (the first poll).
    pub(super) joining_since: Option<u64>,
    /// Our slot's token, from the Welcome.
    pub(super) token: u64,
    /// The other peers, as the host sees them, and which one we are.
    pub(super) roster: Vec<RosterMember>,
    pub(super) me: Option<SocketAddr>,
    pub(super) host_slot: Option<u8>,
    pub(super) last_host_heard: u64,
    pub(super) migration: Option<Migration>,
    /// The race as started (a peer becoming host needs it).
    pub(super) setup: Option<SetupDesc>,
    /// The car the host's last lobby shows in our slot (we ask again while it differs).
    pub(super) lobby_car: Option<String>,
    pub(super) race_type: RaceType,
    /// The race as started restarts the one before it (a peer becoming host passes it on).
    pub(super) restart: bool,
    /// The nick we asked for with `set_nick`, until the host's lobby shows it.
    pub(super) nick_wanted: Option<String>,
}

impl JoinerRole {
    /// A joiner about to ask `host` for a place (with `ticket`, for its slot back).
    pub(super) fn new(
        host: SocketAddr,
        nick: &str,
        car: &str,
        spectate: bool,
        ticket: Option<(u8, u64)>,
        incarnation: u32,
    ) -> JoinerRole {
        JoinerRole {
            host,
            nick: nick.into(),
            car: car.into(),
            spectate,
            welcomed: false,
            refused: false,
            host_lost: false,
            host_left: false,
            slot: None,
            started: false,
            frames: Vec::new(),
            next_sim: 0,
            est_start: None,
            sampled_below: 0,
            unacked: BTreeMap::new(),
            own_hashes: BTreeMap::new(),
            host_hashes: BTreeMap::new(),
            own_tick_hashes: BTreeMap::new(),
            host_tick_hashes: BTreeMap::new(),
            tick_desync: None,
            repair_tick: None,
            checked_below: 0,
            resync_asked: None,
            incoming: None,
            last_join_sent: None,
            last_ping: 0,
            last_clock_frame: 0,
            last_inputs_sent: 0,
            loaded_once: false,
            stand_ins_below: 0,
            last_loaded: None,
            delay: INITIAL_INPUT_DELAY,
            race: None,
            ready: true,
            last_ready_sent: 0,
            rejoin: ticket,
            incarnation,
            cookie: [0; crate::net::messages::COOKIE],
            conn: 0,
            joining_since: None,
            token: 0,
            roster: Vec::new(),
            me: None,
            host_slot: None,
            last_host_heard: 0,
            migration: None,
            setup: None,
            lobby_car: None,
            race_type: RaceType::Single,
            restart: false,
            nick_wanted: None,
        }
    }

    /// The id in the header of packets to and from `addr`: our incarnation towards the host
    /// until welcomed, then our own id with it; with another member, our pair's id from the
    /// roster; (0) the session id with anyone else.
    pub(super) fn id_with(&self, addr: SocketAddr) -> u32 {
        match addr == self.host {
            true if !self.welcomed => self.incarnation,
            true => self.conn,
            false => self.roster.iter().find(|m| m.addr == addr).map_or(0, |m| m.pair_id),
        }
    }

    /// Sends `message` to our host.
    pub(super) fn send(&self, sh: &mut Shared, message: Message) {
        self.send_to(sh, self.host, message);
    }

    /// Sends `message` to `to` (our host, or another peer in an election).
    pub(super) fn send_to(&self, sh: &mut Shared, to: SocketAddr, message: Message) {
        let header = sh.header(self.id_with(to));
        sh.push_with_header(to, header, message);
    }

    /// We are turned away: said once, and nothing more is sent.
    pub(super) fn refuse(&mut self, sh: &mut Shared, reason: RefuseReason) {
        if !self.refused {
            self.refused = true;
            sh.out.events.push(Event::Refused(reason));
        }
    }

    /// One datagram, decoded: from our host, or from another member (an election). Before the
    /// Welcome, only answers to our own Join (they echo its incarnation); after it, only
    /// packets with our id from the host: a spoofed Welcome, Refuse or Cookie from anyone who
    /// did not see our Join, or a Roster or Kicked from another member, is dropped.
    pub(super) fn handle(&mut self, sh: &mut Shared, now: u64, from: SocketAddr, packet: Packet) -> bool {
        if matches!(packet.message, Message::Ping(_)) {
            return false; // only hosts are pinged
        }
        if from != self.host {
            return self.on_other(sh, now, from, packet);
        }
        // A host that left says nothing more that counts (a late datagram of its own is stale).
        if self.host_left {
            return false;
        }
        let answer = matches!(
            packet.message,
            Message::Cookie(_) | Message::Welcome(_) | Message::Refuse(_)
        );
        if answer {
            // In the lobby too: after an outage the host may have let us go and admit us again.
            if self.started || packet.session != self.incarnation {
                return false;
            }
        } else if !self.welcomed || packet.session != sh.header(self.id_with(from)) {
            return false;
        }
        self.last_host_heard = now;
        match packet.message {
            Message::Cookie(Cookie { cookie }) => {
                // Echo it at once.
                self.cookie = cookie;
                self.last_join_sent = None;
                true
            }
            Message::Welcome(welcome) => self.on_welcome(sh, welcome),
            Message::Refuse(Refuse { reason }) => {
                if !self.started {
                    self.refuse(sh, RefuseReason::Host(reason));
                }
                true
            }
            Message::Roster(roster) => self.on_roster(roster),
            Message::Kicked => {
                self.refuse(sh, RefuseReason::Removed);
                true
            }
            Message::PairKeys(keys) => self.on_pair_keys(sh, keys),
            Message::Start(start) => self.on_start(sh, start),
            Message::ChatRelay(ChatRelay { from, text }) => {
                sh.out.events.push(Event::Chat { from, text });
                true
            }
            Message::Lobby(lobby) => self.on_lobby(sh, lobby),
            Message::Pong(Pong { stamp }) => on_pong(&mut sh.stats, now, stamp),
            Message::Frames(frames) => self.on_frames(sh, now, frames),
            Message::SnapshotChunk(chunk) => self.on_snapshot_chunk(sh, now, chunk),
            Message::Leave => self.on_host_leave(sh),
            _ => false,
        }
    }

    /// The host quit and said so. In a race with migration on, the others elect a new host at
    /// once, the old one out of the electorate (so two players' survivor races on alone, where
    /// a silent host leaves it a minority that must not); otherwise the game is over.
    fn on_host_leave(&mut self, sh: &mut Shared) -> bool {
        self.host_left = true;
        let election = sh.config.migrate && self.started && self.me.is_some() && !self.refused;
        if !election && !self.host_lost {
            self.host_lost = true;
            sh.out.events.push(Event::HostLeft);
        }
        true
    }

    /// A packet of another protocol version: shown as the host's refusal when it is the host's
    /// answer to our own Join (it echoes its incarnation).
    pub(super) fn other_version(&mut self, sh: &mut Shared, from: SocketAddr, bytes: &[u8]) {
        if from != self.host || self.refused || self.welcomed || echoed_header(bytes) != self.incarnation {
            return;
        }
        let body = bytes.get(HEADER_LEN..).unwrap_or_default();
        if let Some(reason) = body.strip_prefix(b"REFUSE:") {
            let reason = String::from_utf8_lossy(&reason[..reason.len().min(300)]).into_owned();
            self.refuse(sh, RefuseReason::Host(reason));
        }
    }

    /// The host's welcome: our slot (none for a spectator), rejoin token and session id. The
    /// first one, or one of a host that admitted us again in the lobby (its new slot and id
    /// count from now on).
    fn on_welcome(&mut self, sh: &mut Shared, welcome: Welcome) -> bool {
        let Welcome {
            slot,
            token,
            session,
            conn,
        } = welcome;
        if !self.started {
            self.welcomed = true;
            self.slot = if self.spectate { None } else { slot };
            self.token = token;
            self.conn = conn;
            sh.config.session_id = session;
        }
        true
    }

    /// The keys of our channels to other members, issued by the host (join code only): needed
    /// to elect a new host and to follow it.
    fn on_pair_keys(&mut self, sh: &mut Shared, PairKeys { you: me, keys }: PairKeys) -> bool {
        let Some(sec) = sh.secure.as_mut() else {
            return false;
        };
        for (other, key) in keys.into_iter().filter(|(other, _)| *other != self.host) {
            sec.add_pair_channel(me, other, key);
        }
        true
    }

    /// The host's roster: every member's address and slot (group keys with a code, the
    /// election's electorate).
    fn on_roster(&mut self, message: Roster) -> bool {
        let Roster {
            race,
            members,
            you,
            host_slot,
        } = message;
        if self.race.is_some_and(|r| race < r) {
            return false;
        }
        self.me = Some(members[you as usize].addr);
        self.roster = members;
        self.host_slot = host_slot;
        true
    }

    /// A race of the event starts: everything of the previous one is dropped.
    fn on_start(&mut self, sh: &mut Shared, message: Start) -> bool {
        let Start {
            race,
            race_type,
            setup,
            deep_hash_every,
            restart,
        } = message;
        if setup.cars.len() > MAX_SLOTS || self.slot.is_some_and(|s| s as usize >= setup.cars.len()) {
            return false;
        }
        if self.race.is_some_and(|r| race <= r) {
            return true; // a resend of a Start we have
        }
        self.setup = Some(setup.clone());
        self.race_type = race_type;
        self.restart = restart;
        sh.config.deep_hash_every = deep_hash_every;
        self.race = Some(race);
        self.started = true;
        self.forget_race();
        sh.out.requests.push(Request::StartRace {
            race,
            race_type,
            setup,
            slot: self.slot,
            restart,
        });
        true
    }

    /// Everything of the race before: frames, clock, inputs, hashes, repairs.
    fn forget_race(&mut self) {
        self.frames.clear();
        self.next_sim = 0;
        self.est_start = None;
        self.sampled_below = 0;
        self.unacked.clear();
        self.own_hashes.clear();
        self.host_hashes.clear();
        self.own_tick_hashes.clear();
        self.host_tick_hashes.clear();
        self.tick_desync = None;
        self.repair_tick = None;
        self.checked_below = 0;
        self.resync_asked = None;
        self.incoming = None;
        self.last_clock_frame = 0;
        self.loaded_once = false;
        self.stand_ins_below = 0;
        self.last_loaded = None;
    }

    /// The lobby as the host has it (our car as the host has it, too).
    fn on_lobby(&mut self, sh: &mut Shared, message: Lobby) -> bool {
        let Lobby {
            players,
            setup,
            race_type,
        } = message;
        self.lobby_car = self.slot.and_then(|s| setup.cars.get(s as usize)).map(|c| c.0.clone());
        // Our new nick is in: stop asking. (A spectator cannot tell its own entry; it asks
        // until the start, which costs a few bytes a second.)
        let ours = players.iter().find(|e| e.slot.is_some() && e.slot == self.slot);
        if ours.is_some_and(|e| self.nick_wanted.as_ref() == Some(&e.nick)) {
            if let Some(nick) = self.nick_wanted.take() {
                self.nick = nick;
            }
        }
        sh.out.events.push(Event::Lobby {
            players,
            setup,
            race_type,
        });
        true
    }

    /// Frames, hashes and the host's input acknowledgement; the clock estimate follows them.
    fn on_frames(&mut self, sh: &mut Shared, now: u64, message: Frames) -> bool {
        let Frames {
            race,
            first_tick,
            frames,
            hashes,
            tick_hashes,
            inputs_below,
            input_delay,
        } = message;
        if !self.started || self.race != Some(race) || first_tick > self.next_sim + WINDOW {
            return false;
        }
        // A batch coded against the frame before it, which we hold unless it came with a
        // snapshot (then the host codes against neutral inputs; an old packet in flight may
        // still not decode, and is dropped).
        let previous = (first_tick as usize)
            .checked_sub(1)
            .and_then(|t| self.frames.get(t))
            .and_then(Option::as_ref);
        let frames = match frames.decode(previous, first_tick) {
            Ok(frames) => frames,
            Err(_) => {
                sh.stats.frames_undecodable += 1;
                return false;
            }
        };
        for (k, f) in frames.into_iter().enumerate() {
            let t = (first_tick + k as u32) as usize;
            if t >= self.frames.len() {
                self.frames.resize(t + 1, None);
            }
            if self.frames[t].is_none() {
                self.frames[t] = Some(f);
            }
        }
        let inputs_below = first_tick + inputs_below; // validated: no overflow
        while self.unacked.first_key_value().is_some_and(|(t, _)| *t < inputs_below) {
            self.unacked.pop_first();
        }
        self.keep_host_hashes(first_tick, hashes, tick_hashes);
        self.delay = if input_delay == 0 {
            delay_for_rtt(sh.stats.rtt_ms, sh.stats.rtt_deviation_ms)
        } else {
            input_delay.clamp(1, 30)
        };
        sh.stats.input_delay_ticks = self.delay;
        // Clock lock: the host assembled frame `have - 1` one tick before `have`, a
        // one-way trip ago. Correct our estimate of its start gently, never jump.
        let have = self.frames_held() as f64;
        let implied = now as f64 - have * TICK_MS - sh.stats.rtt_ms / 2.0;
        self.est_start = Some(match self.est_start {
            None => implied,
            Some(e) => e + (implied - e) * 0.05,
        });
        true
    }

    /// The host's hashes of a frames packet (ticks as offsets from `first_tick`), kept for the
    /// comparison; below `checked_below` the states are known to agree (or a snapshot settled
    /// them), so per-tick hashes there are not kept.
    fn keep_host_hashes(&mut self, first_tick: u32, hashes: Vec<(i32, u64)>, tick_hashes: Option<TickHashes>) {
        for (offset, h) in hashes {
            if let Some(t) = offset_tick(first_tick, offset as i64) {
                self.host_hashes.insert(t, h);
            }
        }
        while self.host_hashes.len() > KEPT_HASHES {
            self.host_hashes.pop_first();
        }
        let tick_hashes = tick_hashes.and_then(|h| Some((offset_tick(first_tick, h.first as i64)?, h.hashes)));
        let Some((first, hashes)) = tick_hashes else { return };
        for (k, h) in hashes.into_iter().enumerate() {
            let t = first + k as u32; // validated: no overflow
            if t >= self.checked_below {
                self.host_tick_hashes.insert(t, u32::from_le_bytes(h));
            }
        }
        while self.host_tick_hashes.len() > KEPT_TICK_HASHES {
            self.host_tick_hashes.pop_first();
        }
    }

    /// How many frames from tick 0 on we hold without a gap.
    fn frames_held(&self) -> u32 {
        self.frames.iter().take_while(|f| f.is_some()).count() as u32
    }

    /// One poll's work, phase by phase; true when this peer won an election and must take
    /// the host's place.
    pub(super) fn tick(&mut self, sh: &mut Shared, now: u64) -> bool {
        if self.refused || self.host_lost || self.host_is_gone(sh, now) {
            return false;
        }
        let join = self.join_due(sh, now);
        let mut sends = Vec::new();
        if self.welcomed {
            self.keep_alive(now, &mut sends);
            if self.started {
                let advanced = self.advance(sh);
                let sampled = self.ask_inputs(sh, now);
                if sampled > 0 || advanced > 0 || now.saturating_sub(self.last_inputs_sent) >= RESEND_MS {
                    self.last_inputs_sent = now;
                    sends.extend(self.inputs_message());
                }
                compare_tick_hashes(self, &mut sh.stats);
                sends.extend(self.compare_hashes(sh, now));
            }
        }
        // A Join's header is always our incarnation: the host's answer echoes it.
        if let Some(join) = join {
            sh.push_with_header(self.host, self.incarnation, join);
        }
        for message in sends {
            self.send(sh, message);
        }
        self.election(sh, now)
    }

    /// Whether our host is gone for good, said once as `Event::HostLost`: a silent host that
    /// no election replaces (migration off, still in the lobby, where peers do not elect, or no
    /// roster yet, so no electorate to take part in), or one that never welcomed us (no host
    /// there, or it vanished before our handshake ended: apps say so sooner in their own words;
    /// a session alone gives up after twice the lobby timeout).
    fn host_is_gone(&mut self, sh: &mut Shared, now: u64) -> bool {
        let silent = now.saturating_sub(self.last_host_heard);
        let no_election = !sh.config.migrate || !self.started || self.me.is_none();
        // In the lobby a longer silence is allowed (see `SessionConfig::lobby_timeout_ms`).
        let lobby = self.welcomed && !self.started;
        let give_up_after = if lobby {
            sh.config.lobby_silence_ms()
        } else {
            sh.config.timeout_ms
        };
        if self.welcomed && silent > give_up_after && no_election {
            self.host_lost = true;
            sh.out.events.push(Event::HostLost { silent_ms: silent });
            return true;
        }
        let since = *self.joining_since.get_or_insert(now);
        let never_answered = now
            .saturating_sub(since)
            .saturating_sub(give_up_after.max(sh.config.lobby_timeout_ms));
        if !self.welcomed && never_answered > sh.config.lobby_timeout_ms {
            self.host_lost = true;
            sh.out.events.push(Event::HostLost {
                silent_ms: now.saturating_sub(since),
            });
            return true;
        }
        false
    }

    /// Our Join, when one is due: until welcomed, and again in the lobby after a silence of
    /// the host's (it may have let us go), every two resend intervals.
    fn join_due(&mut self, sh: &Shared, now: u64) -> Option<Message> {
        let silent = now.saturating_sub(self.last_host_heard);
        let ask_again = self.welcomed && !self.started && silent > sh.config.timeout_ms;
        let due = self
            .last_join_sent
            .is_none_or(|t| now.saturating_sub(t) >= RESEND_MS * 2);
        let wanted = !self.welcomed || ask_again;
        if !wanted || !due {
            return None;
        }
        self.last_join_sent = Some(now);
        Some(Message::Join(Join {
            program: sh.config.program.clone(),
            assets: sh.config.assets,
            nick: self.nick.clone(),
            car: self.car.clone(),
            spectate: self.spectate,
            rejoin: self.rejoin,
            incarnation: self.incarnation,
            cookie: self.cookie,
        }))
    }

    /// Pings (the round trip, and proof we are there), and in the lobby our Ready with the car
    /// and nick we still ask for.
    fn keep_alive(&mut self, now: u64, sends: &mut Vec<Message>) {
        if now.saturating_sub(self.last_ping) >= PING_MS {
            self.last_ping = now;
            sends.push(Message::Ping(Ping { stamp: now }));
        }
        if self.started || now.saturating_sub(self.last_ready_sent) < LOBBY_MS {
            return;
        }
        self.last_ready_sent = now;
        sends.push(Message::Ready(Ready { ready: self.ready }));
        // Only while the host's lobby shows another car than the one we asked for.
        if self.lobby_car.as_ref().is_some_and(|c| *c != self.car) {
            sends.push(Message::Car(Car { car: self.car.clone() }));
        }
        if let Some(nick) = &self.nick_wanted {
            sends.push(Message::Nick(Nick { nick: nick.clone() }));
        }
    }

    /// Every confirmed frame we have, in order (at most 240 a poll), asked of the app as an
    /// `AdvanceTick`; how many.
    fn advance(&mut self, sh: &mut Shared) -> u32 {
        let deep_hash_every = sh.config.hash_interval();
        let mut advanced = 0u32;
        while advanced < 240 {
            let Some(Some(frame)) = self.frames.get(self.next_sim as usize) else {
                break;
            };
            let tick_after = self.next_sim + 1;
            sh.out.requests.push(Request::AdvanceTick {
                tick: Tick(self.next_sim),
                inputs: decode_frame(frame, frame.inputs.len()),
                report_hash: tick_after.is_multiple_of(deep_hash_every),
                snapshot: false,
            });
            self.next_sim += 1;
            advanced += 1;
        }
        advanced
    }

    /// Our estimate of the host's clock, the stalls it shows, and the inputs due for it (our
    /// delay ahead): asked of the app as `SampleInput`s; how many.
    fn ask_inputs(&mut self, sh: &mut Shared, now: u64) -> u32 {
        let clock = self
            .est_start
            .map_or(0, |s| ((now as f64 - s) / TICK_MS).max(0.0) as u32);
        // Frames should have arrived up to the host's clock less a one-way trip; ticks beyond
        // that (and a tick of jitter) that we could not simulate are stalls.
        let in_flight = (sh.stats.rtt_ms / 2.0 / TICK_MS).ceil() as u32 + 1;
        if clock > self.last_clock_frame {
            if clock > self.next_sim + in_flight {
                tracing::debug!(
                    tick = self.next_sim,
                    behind = clock - self.next_sim,
                    "stalled: waiting for frames"
                );
                sh.stats.stall_ticks += clock - self.last_clock_frame;
            }
            self.last_clock_frame = clock;
        }
        if self.slot.is_none() || self.est_start.is_none() {
            return 0;
        }
        let due = clock.max(self.next_sim) + self.delay as u32;
        self.sampled_below = self.sampled_below.max(self.next_sim);
        let mut sampled = 0u32;
        while self.sampled_below <= due && sampled < MAX_INPUTS as u32 {
            sh.out.requests.push(Request::SampleInput {
                tick: Tick(self.sampled_below),
            });
            self.sampled_below += 1;
            sampled += 1;
        }
        sampled
    }

    /// Our inputs with every unacknowledged one (consecutive from the oldest), and how many
    /// frames we hold.
    fn inputs_message(&self) -> Option<Message> {
        let first = self.unacked.first_key_value().map_or(self.next_sim, |(t, _)| *t);
        let inputs: Vec<WireInput> = self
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
        let inputs = CodedInputs::encode(&inputs).ok()?;
        Some(Message::Inputs(Inputs {
            race: self.race.unwrap_or(0),
            first_tick: first,
            inputs,
            frames_below: tick_offset(first, self.frames_held()),
        }))
    }

    /// Compares the deep hashes both sides have; at the first mismatch asks for the host's
    /// snapshot (again after five resend intervals without one), counting the desync once.
    fn compare_hashes(&mut self, sh: &mut Shared, now: u64) -> Option<Message> {
        let mut mismatch = None;
        for (t, theirs) in self.host_hashes.range(self.checked_below..) {
            match self.own_hashes.get(t) {
                Some(ours) if ours != theirs => {
                    mismatch = Some(*t);
                    break;
                }
                Some(_) => {
                    self.checked_below = t + 1;
                    sh.stats.hashes_checked += 1;
                    // Agreeing there, the states agree: a per-tick mismatch before it was not
                    // a desync (only a fold collision could make one).
                    if self.tick_desync.is_some_and(|d| d <= *t) {
                        self.tick_desync = None;
                    }
                }
                None => {}
            }
        }
        let t = mismatch?;
        if self.resync_asked.is_some_and(|a| now.saturating_sub(a) < RESEND_MS * 5) {
            return None;
        }
        // Counted once: here unless the per-tick hash found it first.
        if self.resync_asked.is_none() && self.tick_desync.is_none() {
            sh.stats.count_desync(t);
        }
        tracing::warn!(
            tick = t,
            "desync: the host's state hash differs; asking for its snapshot"
        );
        self.resync_asked = Some(now);
        self.repair_tick = Some(t);
        Some(Message::ResyncRequest(ResyncRequest { tick: t }))
    }
}

/// A round trip measured: smoothed mean and deviation (RFC 6298), for the input delay.
fn on_pong(stats: &mut SessionStats, now: u64, stamp: u64) -> bool {
    let rtt = now.saturating_sub(stamp) as f64;
    if stats.rtt_ms == 0.0 {
        stats.rtt_ms = rtt;
        stats.rtt_deviation_ms = rtt / 2.0;
    } else {
        // As TCP does (RFC 6298): a smoothed mean and a smoothed mean deviation.
        let deviation = (rtt - stats.rtt_ms).abs();
        stats.rtt_deviation_ms = stats.rtt_deviation_ms * 0.75 + deviation * 0.25;
        stats.rtt_ms = stats.rtt_ms * 0.8 + rtt * 0.2;
    }
    true
}

/// Compares the host's per-tick hashes with ours, oldest first, as far as we have simulated:
/// the first mismatch of a desync is counted at its own tick (then the interval's deep hash
/// asks for the repair); one we can no longer compare (our own is gone or was never made, as
/// after a snapshot) is dropped.
fn compare_tick_hashes(p: &mut JoinerRole, stats: &mut SessionStats) {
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
            stats.count_desync(t);
            stats.tick_hash_desyncs += 1;
        }
    }
}
