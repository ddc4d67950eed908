//! The host's role: its state ([`HostRole`], one [`Member`] per peer), admission of joiners
//! (before any slot is given, a few new addresses per second), one handler per message of its
//! peers, and its tick in named phases: expire the silent, roster and lobby out (`lobby`), the
//! quorum (`migration`), frames assembled on its own clock (held inputs for late or away
//! players, retirements), the local input asked for, and what each peer is owed sent (Start,
//! a new host's announcement, snapshot chunks (`resync`), frames with hashes).
//! May import: tracing, net::{messages, secure, admission}, sim::{input, hash, race, time}, std::net (addresses only).

use super::*;

/// A peer as the host tracks it: a player (with a slot) or a spectator.
pub(super) struct Member {
    pub(super) addr: SocketAddr,
    pub(super) slot: Option<u8>,
    pub(super) last_heard: u64,
    pub(super) frames_below: u32,
    pub(super) inputs: BTreeMap<u32, WireInput>,
    pub(super) inputs_below: u32,
    pub(super) held: WireInput,
    pub(super) gone: bool,
    pub(super) retired: bool,
    pub(super) started: bool,
    pub(super) snapshot: Option<OutgoingSnapshot>,
    pub(super) last_frames_sent: u64,
    /// First tick of the frames it holds as received: batches past it code against the last.
    pub(super) holds_frames_from: u32,
    /// The newest deep hash it was sent and in how many packets.
    pub(super) newest_hash_sends: (u32, u8),
    /// Per-tick hashes before this tick went out to it already.
    pub(super) tick_hashes_sent_below: u32,
    /// When the tick hashes past its first missing frame last went out again.
    pub(super) tick_hashes_rewound: u64,
    pub(super) nick: String,
    pub(super) ready: bool,
    pub(super) late: bool,
    /// Proves the slot is this player's when it comes back from elsewhere (0: unknown here,
    /// after a migration).
    pub(super) token: u64,
    /// [`token_digest`] of the token: what a rejoin is checked against.
    pub(super) token_digest: u64,
    /// The `incarnation` of its Join: another one from this address is a restarted process.
    pub(super) incarnation: u32,
    /// Silent since (ms), while the grace period runs.
    pub(super) away_since: Option<u64>,
    /// Its own id with this host (random, from the Welcome), in the header of every packet
    /// between the two (0 after a migration: the session id then).
    pub(super) conn: u32,
    /// A new host tells this peer to follow it (until its first answer).
    pub(super) announce_new_host: bool,
}

impl Member {
    /// A peer just admitted at `addr` (see [`HostRole::admit`]).
    pub(super) fn admitted(addr: SocketAddr, now: u64, slot: Option<u8>, nick: &str, ids: (u32, u64, u32)) -> Member {
        let (conn, token, incarnation) = ids;
        Member {
            conn,
            incarnation,
            token,
            token_digest: if token == 0 { 0 } else { token_digest(token) },
            away_since: None,
            announce_new_host: false,
            addr,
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
        }
    }
}

/// The host's state: the race, its peers, the frames assembled so far, what it keeps for
/// resyncs and hash packets, and admission's tables.
pub(super) struct HostRole {
    pub(super) setup: SetupDesc,
    pub(super) local_slot: Option<u8>,
    pub(super) peers: Vec<Member>,
    pub(super) frames: Vec<WireFrame>,
    pub(super) start_ms: Option<u64>,
    pub(super) local_inputs: BTreeMap<u32, WireInput>,
    pub(super) local_held: WireInput,
    pub(super) sampled_below: u32,
    pub(super) snapshots: VecDeque<(u32, Vec<u8>)>,
    /// The host's recent hashes (tick, hash), oldest first.
    pub(super) recent_hashes: VecDeque<(u32, u64)>,
    /// The host's recent per-tick hashes (tick, folded to 32 bits), oldest first.
    pub(super) tick_hashes: VecDeque<(u32, u32)>,
    pub(super) last_start_sent: u64,
    pub(super) race: u16,
    pub(super) race_type: RaceType,
    pub(super) eliminated: u64,
    /// The race now running restarts the one before it (see `HostControl::restart`).
    pub(super) restart: bool,
    /// The host player's nick in the lobby and in chat ("host" until set).
    pub(super) nick: String,
    pub(super) lobby_changed: bool,
    pub(super) last_lobby_sent: u64,
    /// Refusals to unproven senders (another protocol version, a plain Join to a coded host):
    /// per IP prefix, never larger than what they answer, no cap in total (one that forged
    /// sources could use up: issue 41, item 4).
    pub(super) refusals: PrefixBuckets,
    /// Cookies for Joins without a join code (see `net::admission`), and their answers per IP
    /// prefix: each is smaller than the Join it answers, and no budget for all senders
    /// together exists that a flood could use up (issue 41, item 4).
    pub(super) cookies: CookieJar,
    pub(super) cookie_limit: PrefixBuckets,
    /// Joins from proven addresses per IP prefix, before the few a second in total: one
    /// address that can echo its cookie cannot use up everyone's admission.
    pub(super) join_limit: PrefixBuckets,
    /// Addresses (IP prefixes) removed by the host: their Joins are refused.
    pub(super) kicked: Vec<std::net::IpAddr>,
    /// Who may not join at all (from the host's command line), checked at every Join.
    pub(super) deny: Vec<KickTarget>,
    pub(super) roster_changed: bool,
    pub(super) last_roster_sent: u64,
    /// Roster rounds since the member set last changed (pairwise keys go out on the first few).
    pub(super) pair_rounds: u32,
    /// Until then the roster goes out five times as often (after a change).
    pub(super) roster_burst_until: u64,
    /// After a migration: the tick the race continued from.
    pub(super) took_over_at: Option<u32>,
    /// Whether this host hears enough of its peers to race on (see [`HostRole::quorum`]).
    pub(super) quorum: Quorum,
    /// It stayed cut off too long and stopped (said once, as `Event::HostLost`).
    pub(super) gave_up: bool,
    /// Slots that retire at the next frame assembled (the old host's, after a migration).
    pub(super) retire_next: u64,
    /// Joins from new addresses in the current second: (second, count).
    pub(super) join_second: (u64, u32),
    /// Keys the ids of member pairs in the roster (see `lobby::pair_id`).
    pub(super) pair_key: [u8; 32],
    /// Members removed lately: a packet from one with its old id is answered with another
    /// `Kicked` for a while (the first may have been lost), its channel kept until then.
    pub(super) kicked_echo: Vec<KickedEcho>,
}

/// A removed member still told so (see [`HostRole::kicked_echo`]).
pub(super) struct KickedEcho {
    pub(super) addr: SocketAddr,
    pub(super) conn: u32,
    /// When it was removed (set at the first poll after the kick).
    pub(super) since: Option<u64>,
    pub(super) last_sent: u64,
}

/// How long a removed member's packets are answered with `Kicked` (ms).
const KICK_ECHO_MS: u64 = 10_000;
/// Least time between two such answers to one member (ms).
const KICK_ECHO_EVERY_MS: u64 = 250;

impl HostRole {
    /// A host in the lobby of `setup`, driving `local_slot`, its cookies keyed with `cookie_key`.
    /// (A joiner that takes the host's place starts from this too: `JoinerRole::into_host`.)
    pub(super) fn new(setup: SetupDesc, local_slot: Option<u8>, cookie_key: [u8; 32]) -> HostRole {
        HostRole {
            setup,
            local_slot,
            peers: Vec::new(),
            frames: Vec::new(),
            start_ms: None,
            local_inputs: BTreeMap::new(),
            local_held: [0; 4],
            sampled_below: 0,
            snapshots: VecDeque::new(),
            recent_hashes: VecDeque::new(),
            tick_hashes: VecDeque::new(),
            last_start_sent: 0,
            race: 0,
            race_type: RaceType::Single,
            eliminated: 0,
            restart: false,
            nick: "host".into(),
            lobby_changed: true,
            last_lobby_sent: 0,
            refusals: PrefixBuckets::new(&cookie_key, 2.0, 500.0),
            cookies: CookieJar::new(cookie_key, b"lockrace join cookie"),
            // A joiner needs one or two; a victim of forged sources gets no more than this.
            cookie_limit: PrefixBuckets::new(&cookie_key, 4.0, 250.0),
            join_limit: PrefixBuckets::new(&cookie_key, 2.0, 500.0),
            kicked: Vec::new(),
            deny: Vec::new(),
            roster_changed: true,
            last_roster_sent: 0,
            pair_rounds: 0,
            roster_burst_until: 0,
            took_over_at: None,
            quorum: Quorum::default(),
            gave_up: false,
            retire_next: 0,
            join_second: (0, 0),

            pair_key: cookie_key,
            kicked_echo: Vec::new(),
        }
    }

    /// The peers still there.
    pub(super) fn present(&self) -> impl Iterator<Item = &Member> {
        self.peers.iter().filter(|p| !p.gone)
    }

    /// Whether the slot's player is away (dropped, within its grace period).
    pub(super) fn is_away(&self, slot: u8) -> bool {
        self.present().any(|p| p.slot == Some(slot) && p.away_since.is_some())
    }

    /// Still in the lobby of the event's first race.
    pub(super) fn in_lobby(&self) -> bool {
        self.start_ms.is_none() && self.race == 0
    }

    /// The id in the header of packets to and from `addr`: its own, or (0) the session id.
    pub(super) fn conn_of(&self, addr: SocketAddr) -> u32 {
        self.present().find(|p| p.addr == addr).map_or(0, |p| p.conn)
    }

    /// Sends `message` to the peer at `to`, with its id.
    pub(super) fn send(&self, sh: &mut Shared, to: SocketAddr, message: Message) {
        let header = sh.header(self.conn_of(to));
        sh.push_with_header(to, header, message);
    }

    /// Sends each message to its peer.
    pub(super) fn send_all(&self, sh: &mut Shared, sends: Vec<(SocketAddr, Message)>) {
        for (to, message) in sends {
            self.send(sh, to, message);
        }
    }

    /// A snapshot of `tick` for resyncs (the newest few are kept).
    pub(super) fn store_snapshot(&mut self, tick: u32, bytes: &[u8]) {
        self.snapshots.push_back((tick, lz4_flex::compress_prepend_size(bytes)));
        while self.snapshots.len() > KEPT_SNAPSHOTS {
            self.snapshots.pop_front();
        }
    }

    /// One datagram from `from`, decoded: a join from anyone, the rest only from a present
    /// peer of this session with its own id, one handler per message kind.
    pub(super) fn handle(&mut self, sh: &mut Shared, now: u64, from: SocketAddr, packet: Packet) -> bool {
        let Packet { session, message } = packet;
        if let Message::Join(join) = message {
            // The host's answers echo the id the Join's header carried.
            return self.on_join(sh, now, from, &join, session);
        }
        if self.echo_kicked(sh, now, from, session) {
            return false;
        }
        // Only a present peer, with its own id: no one else passes for it.
        if session != sh.header(self.conn_of(from)) {
            return false;
        }
        let Some(i) = self.peers.iter().position(|p| p.addr == from && !p.gone) else {
            return false;
        };
        let peer = &mut self.peers[i];
        peer.last_heard = now;
        if let Message::Ping(Ping { stamp }) = message {
            // A member's ping proves it is there like any other packet (in the lobby its Ready
            // comes only every 500 ms, and a few lost in a row must not make it "silent"), but
            // does not end its absence. Anyone else's is dropped above, so the host reflects
            // nothing at addresses that never joined (issue 15).
            self.send(sh, from, Message::Pong(Pong { stamp }));
            return true;
        }
        if peer.away_since.take().is_some() {
            sh.stats.rejoins += 1;
        }
        match message {
            Message::Inputs(inputs) => self.on_inputs(now, i, inputs),
            Message::Chat(Chat { text }) => self.on_chat(sh, i, text),
            Message::Ready(Ready { ready }) => self.on_ready(i, ready),
            Message::Car(Car { car }) => self.on_car(sh, i, car),
            Message::Nick(Nick { nick }) => self.on_nick(i, nick),
            Message::ResyncRequest(ResyncRequest { tick }) => self.on_resync_request(sh, now, i, tick),
            Message::SnapshotAck(SnapshotAck { tick }) => self.on_snapshot_ack(i, tick),
            Message::Leave => self.on_leave(sh, i),
            Message::Pong(Pong { .. }) => true,
            _ => false,
        }
    }

    /// A join: a known address is welcomed again (a repeated Join), or, from a restarted
    /// process there (another incarnation), is taken as that peer leaving and someone joining;
    /// a new one, within the admission rate, is checked (program, assets, car, room) and given a
    /// free slot or a spectator's place.
    fn on_join(&mut self, sh: &mut Shared, now: u64, from: SocketAddr, join: &Join, echo: u32) -> bool {
        let known = self.peers.iter().position(|p| p.addr == from && !p.gone);
        if let Some(i) = known.filter(|i| self.peers[*i].incarnation == join.incarnation) {
            // A repeated Join (or one after an outage in the lobby): the same Welcome.
            let p = &mut self.peers[i];
            p.last_heard = now;
            let welcome = Message::Welcome(Welcome {
                slot: p.slot,
                token: p.token,
                session: sh.config.session_id,
                conn: p.conn,
            });
            sh.push_with_header(from, echo, welcome);
            return true;
        }
        // Without a join code, nothing but a cookie goes to an address before it proved it
        // receives there by echoing one (a join code's handshake proves it in its own way).
        // The answer is stateless and smaller than any Join (wire caps test); it is limited
        // per IP prefix only, so forged sources use up no allowance a real joiner needs.
        if sh.secure.is_none() && !self.cookies.check(now, &from, &join.cookie) {
            if self.cookie_limit.allow(now, from.ip()) {
                let cookie = self.cookies.issue(now, &from);
                sh.stats.cookies_sent += 1;
                sh.push_with_header(from, echo, Message::Cookie(Cookie { cookie }));
            }
            return true;
        }
        if let Some(i) = known {
            // Its ticket, if it has one, gives the slot back below; without one its old self
            // is gone as if it had left. Its channel stays: with a code this Join came through
            // the new process's own handshake, which replaced the old one's keys (forgetting
            // them stranded the new process, found by scenario seed 154).
            if join.rejoin.is_none() {
                self.mark_gone(i);
            }
        }
        // New addresses: a few per second per IP prefix and in total, before any work (a
        // flood of joins cannot fill the lobby at once, and one address cannot use up the
        // total: it gets its burst, then one every 500 ms).
        if !self.join_limit.allow(now, from.ip()) {
            return false;
        }
        if now / 1000 != self.join_second.0 {
            self.join_second = (now / 1000, 0);
        }
        if self.join_second.1 >= JOINS_PER_S {
            return false;
        }
        self.join_second.1 += 1;
        if join.rejoin.is_some() {
            return self.rejoin(sh, now, from, join, echo);
        }
        if let Some(reason) = self.refusal(sh, from, join) {
            tracing::info!(peer = %from, %reason, "refused a join");
            let refuse = Message::Refuse(Refuse {
                reason: reason.to_string(),
            });
            sh.push_with_header(from, echo, refuse);
            return true;
        }
        self.admit(sh, now, from, join, echo);
        true
    }

    /// Why a new joiner cannot come in, if it cannot: removed or refused by the host, another
    /// program or asset set, an unknown car, or no room.
    fn refusal(&self, sh: &Shared, from: SocketAddr, join: &Join) -> Option<RefuseReason> {
        let config = &sh.config;
        let denied = self.kicked.contains(&crate::net::admission::prefix_of(from.ip()))
            || self.deny.iter().any(|d| d.matches(&join.nick, from));
        if denied {
            Some(RefuseReason::Removed)
        } else if join.program != config.program {
            Some(RefuseReason::ProgramDiffers {
                host: config.program.clone(),
                joiner: join.program.to_string(),
            })
        } else if join.assets != config.assets {
            Some(RefuseReason::AssetsDiffer {
                host: config.assets,
                joiner: join.assets,
            })
        } else if !config.known_cars.is_empty() && !config.known_cars.contains(&join.car) {
            Some(RefuseReason::UnknownCar {
                car: join.car.to_string(),
                available: config.known_cars.join(", "),
            })
        } else if self.present().count() >= MAX_PEERS {
            Some(RefuseReason::Full)
        } else {
            None
        }
    }

    /// A new joiner comes in: a free slot in the lobby (a spectator's place otherwise, or when
    /// it asks for one), a token for the slot, its own id, and the Welcome.
    fn admit(&mut self, sh: &mut Shared, now: u64, from: SocketAddr, join: &Join, echo: u32) {
        let taken: Vec<u8> = self
            .peers
            .iter()
            .filter_map(|p| p.slot)
            .chain(self.local_slot)
            .collect();
        let late = self.start_ms.is_some();
        let slot = if join.spectate || late {
            None
        } else {
            (0..self.setup.cars.len() as u8).find(|s| !self.setup.cars[*s as usize].1 && !taken.contains(s))
        };
        if let Some(s) = slot {
            self.setup.cars[s as usize].0 = join.car.to_string();
        }
        let token = if slot.is_some() { sh.random_token() } else { 0 };
        // Spectators that left are forgotten (players that left keep their place: their car,
        // their frames); so peers coming and going cannot fill the table.
        if self.peers.len() >= MAX_PEERS {
            self.peers.retain(|p| !p.gone || p.slot.is_some());
        }
        let conn = sh.random_token() as u32;
        let mut member = Member::admitted(from, now, slot, &join.nick, (conn, token, join.incarnation));
        // A spectator joining a running race starts from a snapshot, but only once it has
        // answered with the session id this Welcome carries: a forged sender address never
        // gets a snapshot (no amplification).
        member.late = late;
        self.peers.push(member);
        self.lobby_changed = true;
        self.roster_changed = true;
        tracing::info!(peer = %from, nick = %join.nick, slot = ?slot, late, "joined");
        let welcome = Message::Welcome(Welcome {
            slot,
            token,
            session: sh.config.session_id,
            conn,
        });
        sh.push_with_header(from, echo, welcome);
    }

    /// A player's inputs for ticks the host has not assembled yet (a late spectator's first one
    /// also starts its snapshot).
    fn on_inputs(&mut self, now: u64, i: usize, message: Inputs) -> bool {
        let Inputs {
            race,
            first_tick,
            inputs,
            frames_below,
        } = message;
        // Both validated on decoding: never refused here.
        let (Ok(inputs), Some(frames_below)) = (inputs.decode(), offset_tick(first_tick, frames_below as i64)) else {
            return false;
        };
        if race != self.race || self.start_ms.is_none() {
            return false; // a previous race's, late
        }
        let next = self.frames.len() as u32;
        let peer = &mut self.peers[i];
        // Inputs go to the host a peer follows: this one follows us.
        peer.announce_new_host = false;
        if std::mem::take(&mut peer.late) && next > 1 {
            self.begin_snapshot(i, now, None);
        }
        let peer = &mut self.peers[i];
        peer.started = true;
        // Its latest word, even if lower than before: a peer that loaded a snapshot of an
        // earlier tick than its last (a new host's) holds fewer frames than it did. A report
        // reordered on the way costs one resend at most; the next one corrects it.
        peer.frames_below = frames_below.min(next);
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

    /// A joiner whose hash differs asks for the state of `tick` (or the latest kept).
    fn on_resync_request(&mut self, sh: &mut Shared, now: u64, i: usize, tick: u32) -> bool {
        sh.stats.resyncs += 1;
        tracing::info!(peer = %self.peers[i].addr, tick, "resync asked: sending the snapshot");
        if self.peers[i].snapshot.is_none() {
            self.begin_snapshot(i, now, Some(tick));
        }
        true
    }

    /// A joiner leaves; its keys are forgotten, and in the lobby its slot is free again.
    fn on_leave(&mut self, sh: &mut Shared, i: usize) -> bool {
        let addr = self.mark_gone(i);
        tracing::info!(peer = %addr, "left");
        sh.forget_keys(&addr);
        true
    }

    /// Peer `i` is gone (in the lobby its slot is free again); its address, to forget its keys
    /// unless they are already another's.
    pub(super) fn mark_gone(&mut self, i: usize) -> SocketAddr {
        let lobby = self.in_lobby();
        let peer = &mut self.peers[i];
        peer.gone = true;
        if lobby {
            peer.slot = None;
            self.lobby_changed = true;
        }
        self.roster_changed = true;
        peer.addr
    }

    /// One poll's work, phase by phase. In the lobby only the roster and the lobby go out; in
    /// a race the quorum decides whether the clock runs, then frames are assembled and sent.
    pub(super) fn tick(&mut self, sh: &mut Shared, now: u64) {
        self.expire(sh, now);
        let mut sends = Vec::new();
        self.roster_out(sh, now, &mut sends);
        self.lobby_out(sh, now, &mut sends);
        if self.start_ms.is_none() {
            return self.send_all(sh, sends);
        }
        if !self.quorum(sh, now) {
            return;
        }
        let assembled = self.assemble_frames(sh, now);
        self.ask_local_inputs(sh, now);
        self.owed_out(sh, now, assembled, &mut sends);
        self.send_all(sh, sends);
    }

    /// Peers silent too long: a player of a running race is away for its grace period (its
    /// car held or parked, see `AwayPolicy`), then gone; anyone else is gone at once. In the
    /// lobby a silent joiner (a crashed one, or a copied Join that never speaks again) is gone
    /// after the lobby's longer allowance: its slot is free again and nobody waits for it.
    /// A packet from a member removed lately, with its old id: it is told again that it was
    /// removed (a `Kicked` is smaller than any packet it sends, and goes out at most every
    /// [`KICK_ECHO_EVERY_MS`]), where a lost `Kicked` left it racing on alone for 30 s.
    fn echo_kicked(&mut self, sh: &mut Shared, now: u64, from: SocketAddr, session: u32) -> bool {
        let Some(e) = self
            .kicked_echo
            .iter_mut()
            .find(|e| e.addr == from && sh.header(e.conn) == session)
        else {
            return false;
        };
        if now.saturating_sub(e.last_sent) >= KICK_ECHO_EVERY_MS {
            e.last_sent = now;
            let header = sh.header(e.conn);
            sh.push_with_header(from, header, Message::Kicked);
        }
        true
    }

    /// Removed members are told for [`KICK_ECHO_MS`], then forgotten with their channels.
    fn forget_kicked(&mut self, sh: &mut Shared, now: u64) {
        for e in &mut self.kicked_echo {
            e.since.get_or_insert(now);
        }
        let (done, kept): (Vec<KickedEcho>, Vec<KickedEcho>) = std::mem::take(&mut self.kicked_echo)
            .into_iter()
            .partition(|e| e.since.is_some_and(|s| now.saturating_sub(s) > KICK_ECHO_MS));
        for e in done {
            sh.forget_keys(&e.addr);
        }
        self.kicked_echo = kept;
    }

    fn expire(&mut self, sh: &mut Shared, now: u64) {
        self.forget_kicked(sh, now);
        let (timeout, lobby_timeout, grace) = (sh.config.timeout_ms, sh.config.lobby_silence_ms(), sh.config.grace_ms);
        let (lobby, running) = (self.in_lobby(), self.start_ms.is_some());
        for p in self.peers.iter_mut().filter(|p| !p.gone) {
            let silence = now.saturating_sub(p.last_heard);
            if lobby {
                if silence > lobby_timeout {
                    p.gone = true;
                    p.slot = None;
                    self.lobby_changed = true;
                }
            } else if running {
                match p.away_since {
                    None if silence > timeout && p.slot.is_some() => {
                        p.away_since = Some(now);
                        sh.stats.drops += 1;
                        tracing::warn!(peer = %p.addr, slot = ?p.slot, "silent: its car is held until it comes back");
                    }
                    None if silence > timeout => p.gone = true,
                    Some(since) if now.saturating_sub(since) > grace => p.gone = true,
                    _ => {}
                }
            }
            if p.gone {
                self.roster_changed = true;
                if let Some(sec) = sh.secure.as_mut() {
                    sec.forget(&p.addr);
                }
            }
        }
    }

    /// The quorum: a host that hears too few of its peers may be the one cut off, while the
    /// others elect a new host; racing on would make a second race. It holds its clock (no
    /// frames) until it hears a majority again, and gives up after a while. Whether the race
    /// goes on now. The electorate is the joiners' own: the host and the roster's members
    /// (past [`MAX_ROSTER`](crate::net::messages::MAX_ROSTER) peers, the spectators the roster leaves out count on neither side,
    /// or a host with them and a third of the roster, and the rest of the roster, would both
    /// count a majority).
    pub(super) fn quorum(&mut self, sh: &mut Shared, now: u64) -> bool {
        if self.gave_up {
            return false;
        }
        let timeout = sh.config.timeout_ms;
        let electorate = self.roster_members();
        let heard = 1 + electorate
            .iter()
            .filter(|p| now.saturating_sub(p.last_heard) <= timeout)
            .count();
        let members = 1 + electorate.len();
        match self.quorum.check(sh, now, heard, members) {
            QuorumVerdict::Majority => true,
            QuorumVerdict::CutOff => {
                // The clock stands: the next frame is due only once the majority is back.
                self.start_ms = Some(now.saturating_sub((self.frames.len() as f64 * TICK_MS) as u64));
                true
            }
            QuorumVerdict::GiveUp { since } => {
                self.gave_up = true;
                sh.out.events.push(Event::HostLost {
                    silent_ms: now.saturating_sub(since) + timeout,
                });
                false
            }
        }
    }

    /// The tick the host's clock has reached.
    fn clock(&self, now: u64) -> u32 {
        let start = self.start_ms.unwrap_or(now);
        (now.saturating_sub(start) as f64 / TICK_MS) as u32
    }

    /// Assembles the frames the host's clock has reached (at most 8 a poll), each asked of the
    /// app as an `AdvanceTick`; how many.
    fn assemble_frames(&mut self, sh: &mut Shared, now: u64) -> u32 {
        let target = self.clock(now);
        let deep_hash_every = sh.config.hash_interval();
        let slots = self.setup.cars.len();
        let mut assembled = 0;
        while (self.frames.len() as u32) < target && assembled < 8 {
            let f = self.frames.len() as u32;
            let frame = self.frame_of(sh, f, slots);
            let tick_after = f + 1;
            sh.out.requests.push(Request::AdvanceTick {
                tick: Tick(f),
                inputs: decode_frame(&frame, slots),
                report_hash: tick_after.is_multiple_of(deep_hash_every),
                snapshot: tick_after.is_multiple_of(deep_hash_every),
            });
            self.frames.push(frame);
            assembled += 1;
        }
        assembled
    }

    /// The canonical frame of tick `f`: each player's input for it, or the one it held (a late
    /// input), the away policy's for an away player; a gone player's car retires.
    fn frame_of(&mut self, sh: &mut Shared, f: u32, slots: usize) -> WireFrame {
        let away = sh.config.away;
        let mut frame = WireFrame {
            inputs: vec![[0; 4]; slots],
            // Knocked-out players' cars leave at the first tick: they watch this race.
            retire: (if f == 0 { self.eliminated } else { 0 }) | std::mem::take(&mut self.retire_next),
        };
        if let Some(s) = self.local_slot {
            if let Some(i) = self.local_inputs.remove(&f) {
                self.local_held = i;
            }
            frame.inputs[s as usize] = self.local_held;
        }
        for p in self.peers.iter_mut() {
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
                None if f > 0 => sh.stats.inputs_late += 1,
                None => {}
            }
            frame.inputs[s as usize] = p.held;
        }
        frame
    }

    /// The host's own input for the frame `delay` ahead of its clock.
    fn ask_local_inputs(&mut self, sh: &mut Shared, now: u64) {
        if self.local_slot.is_none() {
            return;
        }
        let delay = sh.config.input_delay.unwrap_or(sh.stats.input_delay_ticks);
        let due = self.clock(now) + delay as u32;
        while self.sampled_below <= due {
            sh.out.requests.push(Request::SampleInput {
                tick: Tick(self.sampled_below),
            });
            self.sampled_below += 1;
        }
    }

    /// What each present peer is owed: the Start until it answers, a new host's announcement,
    /// its snapshot (then nothing else), or the frames it lacks with the hashes.
    fn owed_out(&mut self, sh: &mut Shared, now: u64, assembled: u32, sends: &mut Vec<(SocketAddr, Message)>) {
        let start_due = now.saturating_sub(self.last_start_sent) >= RESEND_MS;
        for i in 0..self.peers.len() {
            let p = &self.peers[i];
            if p.gone {
                continue;
            }
            if !p.started && start_due {
                sends.push((p.addr, self.start_message(sh)));
            }
            if p.announce_new_host && start_due {
                let new_host = Message::NewHost(NewHost {
                    race: self.race,
                    tick: self.took_over_at.unwrap_or(0),
                });
                sends.push((p.addr, new_host));
            }
            if p.late || p.away_since.is_some() {
                continue; // no frames before its snapshot, which waits for its first answer
            }
            if p.snapshot.is_some() {
                self.snapshot_out(i, now, sends);
                continue;
            }
            if let Some(frames) = self.frames_for(sh, i, now, assembled > 0) {
                sends.push((self.peers[i].addr, frames));
            }
        }
        if start_due && self.present().any(|p| !p.started || p.announce_new_host) {
            self.last_start_sent = now;
        }
    }

    /// The Start of the race now running.
    pub(super) fn start_message(&self, sh: &Shared) -> Message {
        Message::Start(Start {
            race: self.race,
            race_type: self.race_type,
            setup: self.setup.clone(),
            deep_hash_every: sh.config.hash_interval() as u16,
            restart: self.restart,
        })
    }

    /// Peer `i`'s frames packet, when new frames are out (`fresh`) or a resend is due: the
    /// frames it lacks from its first missing one, as many as fit, with the deep hashes it may
    /// lack and the per-tick hashes not yet sent (see [`HostRole::hashes_for`]).
    fn frames_for(&mut self, sh: &mut Shared, i: usize, now: u64, fresh: bool) -> Option<Message> {
        let next = self.frames.len() as u32;
        let p = &self.peers[i];
        let fresh = fresh && p.frames_below < next;
        if !fresh && now.saturating_sub(p.last_frames_sent) < RESEND_MS {
            return None;
        }
        let first = p.frames_below.min(next);
        let (hashes, tick_hashes) = self.hashes_for(i, now, first);
        let p = &mut self.peers[i];
        p.last_frames_sent = now;
        // Coded against the frame before the batch when the peer holds it as received; a
        // resend while nothing new comes (a peer that could not decode, say) is coded against
        // neutral inputs, so it always can.
        let previous = (first > p.holds_frames_from && fresh)
            .then(|| self.frames.get(first as usize - 1))
            .flatten();
        // A batch has one slot count (a migrated host's placeholders below its takeover have
        // none).
        let slots = self.frames.get(first as usize).map_or(0, |f| f.inputs.len());
        let even_end = self.frames[first as usize..next as usize]
            .iter()
            .position(|f| f.inputs.len() != slots)
            .map_or(next, |k| first + k as u32);
        let input_delay = sh.config.input_delay.unwrap_or(0); // 0: each peer adapts its own
        let inputs_below = p.inputs_below.max(next) - first;
        let frames_message = |end: u32| {
            let frames = CodedFrames::encode(previous, &self.frames[first as usize..end as usize]);
            Some(Message::Frames(Frames {
                race: self.race,
                first_tick: first,
                frames: frames.ok()?,
                hashes: hashes.clone(),
                tick_hashes: tick_hashes.clone(),
                inputs_below,
                input_delay,
            }))
        };
        let session = sh.config.session_id;
        let end = batch_end(
            first,
            even_end.min(first + MAX_FRAMES as u32),
            sh.packet_limit(),
            |end| {
                Packet {
                    session,
                    message: frames_message(end)?,
                }
                .encode()
                .map(|b| b.len())
            },
        );
        let message = frames_message(end);
        if message.is_none() {
            sh.stats.oversized += 1; // a frame the code refuses: never built here
        }
        message
    }

    /// The hashes peer `i`'s next frames packet (from `first`) carries. Tick hashes go out once
    /// each, but what went out since the peer's first missing frame may be lost (a burst of
    /// loss, a partition): each resend interval those go again (a rewind), so a desync in the
    /// gap is still found at its tick. The newest deep hash rides the next `DEEP_HASH_SENDS`
    /// packets; every one the peer may still lack (it has not acknowledged frames `HASH_WINDOW`
    /// past it) goes again with each rewind.
    fn hashes_for(&mut self, i: usize, now: u64, first: u32) -> (Vec<(i32, u64)>, Option<TickHashes>) {
        let p = &mut self.peers[i];
        let rewind = now.saturating_sub(p.tick_hashes_rewound) >= RESEND_MS;
        if rewind {
            p.tick_hashes_rewound = now;
            p.tick_hashes_sent_below = p.tick_hashes_sent_below.min(first);
        }
        let newest = self.recent_hashes.back().map(|(t, _)| *t);
        let hashes: Vec<(i32, u64)> = self
            .recent_hashes
            .iter()
            .filter(|(t, _)| first <= t + HASH_WINDOW)
            .filter(|(t, _)| {
                rewind
                    || (Some(*t) == newest && (p.newest_hash_sends.0 != *t || p.newest_hash_sends.1 < DEEP_HASH_SENDS))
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
        let tick_hashes = unsent_tick_hashes(&self.tick_hashes, p.tick_hashes_sent_below, first);
        if let Some(sent) = &tick_hashes {
            p.tick_hashes_sent_below = (first as i64 + sent.first as i64) as u32 + sent.hashes.len() as u32;
        }
        (hashes, tick_hashes)
    }

    /// A plain Join to a host with a join code (which takes only its channels' datagrams): an
    /// unknown sender is told it needs the code, in a plain `Refuse` echoing its Join's id,
    /// within the same limits as [`HostRole::other_version`]'s answers and never larger than
    /// the Join (so a spoofed one is not amplified). Without it a joiner that forgot the code
    /// only heard nothing for ten seconds.
    pub(super) fn plain_join(&mut self, sh: &mut Shared, now: u64, from: SocketAddr, bytes: &[u8]) {
        let Ok(Packet {
            session: echo,
            message: Message::Join(_),
        }) = Packet::decode(bytes)
        else {
            return;
        };
        if self.peers.iter().any(|p| p.addr == from && !p.gone) {
            return;
        }
        let refuse = Packet {
            session: echo,
            message: Message::Refuse(Refuse {
                reason: NEEDS_A_CODE.into(),
            }),
        };
        let Some(out) = refuse.encode() else { return };
        if out.len() <= bytes.len() && self.refusals.allow(now, from.ip()) {
            sh.send_raw(from, out);
        }
    }

    /// A packet of another protocol version. An unknown sender gets a refusal in a frozen form
    /// every version can read: the header (echoing the id the datagram's header carried), then
    /// `REFUSE:` and a text, cut to fit: the answer is never larger than the datagram (a spoofed
    /// one cannot be amplified), and goes out at most once a second per IP prefix and 20 times
    /// a second in all.
    pub(super) fn other_version(&mut self, sh: &mut Shared, now: u64, from: SocketAddr, theirs: u8, bytes: &[u8]) {
        if self.peers.iter().any(|p| p.addr == from) {
            return;
        }
        let text = format!(
            "REFUSE:protocol {PROTOCOL_VERSION}, yours {theirs} (host runs lockrace {})",
            sh.config.program
        );
        let room = bytes.len().saturating_sub(HEADER_LEN);
        // Too short to say anything useful: no answer at all.
        if room < "REFUSE:protocol 255".len() || !self.refusals.allow(now, from.ip()) {
            return;
        }
        let mut out = Vec::with_capacity(HEADER_LEN + room);
        out.extend_from_slice(&MAGIC);
        out.push(PROTOCOL_VERSION);
        out.extend_from_slice(&echoed_header(bytes).to_le_bytes());
        out.extend_from_slice(&text.as_bytes()[..text.len().min(room)]);
        sh.send_raw(from, out);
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
