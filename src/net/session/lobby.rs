//! The lobby, on the host: players and spectators, each slot's car, the race and race type,
//! chat and ready flags, kicks, the start and the next race of an event, and what goes out to
//! every member (the lobby, the roster with the join code's pairwise keys); a joiner's own
//! choices (its car, nick, ready, chat, leaving); and [`HostControl`], the host's operations.
//! May import: net::{messages, secure, admission}, sha2, sim::{input, hash, race}, std::net (addresses only).

use super::*;

impl HostRole {
    /// Starts the race now (tick 0 at `now`), unless it runs already.
    pub(super) fn start(&mut self, sh: &mut Shared, now: u64) {
        if self.start_ms.is_some() {
            return;
        }
        self.start_ms = Some(now);
        sh.out.requests.push(Request::StartRace {
            race: self.race,
            race_type: self.race_type,
            setup: self.setup.clone(),
            slot: self.local_slot,
            restart: self.restart,
        });
        self.last_start_sent = 0;
    }

    /// The lobby as it stands (host first).
    pub(super) fn lobby_entries(&self) -> Vec<LobbyEntry> {
        let host = LobbyEntry {
            nick: self.nick.clone(),
            slot: self.local_slot,
            ready: true,
        };
        let peers = self.present().map(|p| LobbyEntry {
            nick: p.nick.clone(),
            slot: p.slot,
            ready: p.ready,
        });
        std::iter::once(host).chain(peers).collect()
    }

    /// Before the first start: changes the race (track, laps, cars). False once the event has
    /// started or if the new setup drops a joined player's slot.
    fn set_setup(&mut self, setup: SetupDesc) -> bool {
        let needed = self.peers.iter().filter_map(|p| p.slot).chain(self.local_slot).max();
        if !self.in_lobby() || needed.is_some_and(|s| s as usize >= setup.cars.len()) {
            return false;
        }
        self.setup = setup;
        self.lobby_changed = true;
        true
    }

    /// Before the first start: single race, tournament or knock-out.
    fn set_race_type(&mut self, race_type: RaceType) {
        if self.in_lobby() {
            self.race_type = race_type;
            self.lobby_changed = true;
        }
    }

    /// Starts the next race of the event now, or (`restart`) the one running again from tick 0;
    /// `eliminated` slots (knock-out) watch it. Every peer drops what it has of the race before
    /// when the Start of the new race number reaches it, so all begin the new one from the same
    /// tick 0, whatever tick of the old one each had reached. False before the first start.
    fn new_race(&mut self, sh: &mut Shared, now: u64, eliminated: u64, restart: bool) -> bool {
        if self.start_ms.is_none() {
            return false;
        }
        self.race += 1;
        self.restart = restart;
        self.eliminated = eliminated;
        self.frames.clear();
        self.local_inputs.clear();
        self.local_held = [0; 4];
        self.sampled_below = 0;
        self.snapshots.clear();
        self.recent_hashes.clear();
        self.tick_hashes.clear();
        for p in self.peers.iter_mut() {
            p.frames_below = 0;
            p.tick_hashes_sent_below = 0;
            p.inputs.clear();
            p.inputs_below = 0;
            p.held = [0; 4];
            p.started = false;
            p.snapshot = None;
            p.retired = false;
        }
        self.start_ms = None;
        self.start(sh, now);
        true
    }

    /// Removes every present peer `target` names: it is told so, its address is refused from
    /// then on, in the lobby its slot is free again. How many.
    fn kick(&mut self, sh: &mut Shared, target: &KickTarget) -> u32 {
        let lobby = self.in_lobby();
        let removed: Vec<SocketAddr> = self
            .present()
            .filter(|p| match target {
                KickTarget::Slot(s) => p.slot == Some(*s),
                other => other.matches(&p.nick, p.addr),
            })
            .map(|p| p.addr)
            .collect();
        for addr in &removed {
            // Told before it is forgotten (the Kicked needs its id and, with a code, its channel),
            // and told again while its packets still come (`HostRole::echo_kicked`).
            self.send(sh, *addr, Message::Kicked);
            if self.kicked_echo.len() >= MAX_KICKED {
                let oldest = self.kicked_echo.remove(0);
                sh.forget_keys(&oldest.addr);
            }
            self.kicked_echo.push(KickedEcho {
                addr: *addr,
                conn: self.conn_of(*addr),
                since: None,
                last_sent: 0,
            });
            let prefix = crate::net::admission::prefix_of(addr.ip());
            if !self.kicked.contains(&prefix) {
                if self.kicked.len() >= MAX_KICKED {
                    self.kicked.remove(0);
                }
                self.kicked.push(prefix);
            }
            if let Some(p) = self.peers.iter_mut().find(|p| p.addr == *addr && !p.gone) {
                p.gone = true;
                if lobby {
                    p.slot = None;
                }
            }
            self.lobby_changed = true;
            self.roster_changed = true;
        }
        sh.stats.kicked += removed.len() as u32;
        removed.len() as u32
    }

    /// A chat line from this host, or relayed from peer `from`: to every present peer.
    fn relay_chat(&self, sh: &mut Shared, from: String, text: String) {
        let relay = Message::ChatRelay(ChatRelay { from, text });
        let targets: Vec<SocketAddr> = self.present().map(|p| p.addr).collect();
        for to in targets {
            self.send(sh, to, relay.clone());
        }
    }

    /// A chat line from peer `i`: relayed to everyone, and shown here.
    pub(super) fn on_chat(&mut self, sh: &mut Shared, i: usize, text: String) -> bool {
        let from = self.peers[i].nick.clone();
        sh.out.events.push(Event::Chat {
            from: from.clone(),
            text: text.clone(),
        });
        self.relay_chat(sh, from, text);
        true
    }

    /// A joiner's ready flag.
    pub(super) fn on_ready(&mut self, i: usize, ready: bool) -> bool {
        let peer = &mut self.peers[i];
        if peer.ready != ready {
            peer.ready = ready;
            self.lobby_changed = true;
        }
        true
    }

    /// A joiner's car for its own slot: only before the event starts, and a known car.
    pub(super) fn on_car(&mut self, sh: &Shared, i: usize, car: String) -> bool {
        let known_car = sh.config.known_cars.is_empty() || sh.config.known_cars.contains(&car);
        let slot = self.peers[i].slot.filter(|_| self.in_lobby() && known_car);
        if let Some(entry) = slot.and_then(|s| self.setup.cars.get_mut(s as usize)) {
            if entry.0 != car {
                entry.0 = car;
                self.lobby_changed = true;
            }
        }
        true
    }

    /// A member's new nick: taken only in the lobby, trimmed, when no other member (nor the
    /// host) goes by it (case aside), so a kick by nick still names one person, and when the
    /// host does not refuse that nick.
    pub(super) fn on_nick(&mut self, i: usize, nick: String) -> bool {
        let nick = nick.trim().to_string();
        let taken = self.nick.eq_ignore_ascii_case(&nick)
            || self
                .peers
                .iter()
                .enumerate()
                .any(|(k, p)| k != i && !p.gone && p.nick.eq_ignore_ascii_case(&nick));
        // A nick the host refuses at the door (`--kick NICK`) cannot be taken by a rename.
        let denied = self
            .deny
            .iter()
            .any(|d| matches!(d, KickTarget::Nick(n) if n.eq_ignore_ascii_case(&nick)));
        let fine = !taken && !denied && crate::net::messages::name_ok(&nick);
        if self.in_lobby() && fine && self.peers[i].nick != nick {
            self.peers[i].nick = nick;
            self.lobby_changed = true;
        }
        true
    }

    /// The roster to every member, on a change and every `ROSTER_MS` (after a change every
    /// 200 ms for 2 s: a member that missed it, lost or overtaken by it before its Welcome, must
    /// have it before the host may vanish). Players first (they may take over), then
    /// spectators, as many as fit. With a code, each member's keys to the others ride in its
    /// own channel: on every round for ten after a change (a lossy link must not leave a member
    /// without the channels an election needs), then every fifth.
    pub(super) fn roster_out(&mut self, sh: &mut Shared, now: u64, sends: &mut Vec<(SocketAddr, Message)>) {
        if self.roster_changed {
            self.roster_burst_until = now + ROSTER_BURST_MS;
        }
        let every = if now < self.roster_burst_until {
            ROSTER_MS / 5
        } else {
            ROSTER_MS
        };
        if !self.roster_changed && now.saturating_sub(self.last_roster_sent) < every {
            return;
        }
        let changed = std::mem::take(&mut self.roster_changed);
        self.last_roster_sent = now;
        let members: Vec<RosterMember> = self
            .roster_members()
            .iter()
            .map(|p| RosterMember {
                addr: p.addr,
                slot: p.slot,
                token_digest: p.token_digest,
                pair_id: 0,
            })
            .collect();
        let addrs: Vec<SocketAddr> = members.iter().map(|m| m.addr).collect();
        self.pair_rounds = if changed { 0 } else { self.pair_rounds.saturating_add(1) };
        let send_keys = self.pair_rounds < 12 || self.pair_rounds.is_multiple_of(5);
        for (you, addr) in addrs.iter().enumerate() {
            let roster = Message::Roster(Roster {
                race: self.race,
                members: self.pair_ids_for(*addr, &members),
                you: you as u8,
                host_slot: self.local_slot,
            });
            sends.push((*addr, roster));
            if let (Some(sec), true) = (sh.secure.as_mut(), send_keys) {
                let keys = sec.pair_keys_for(*addr, &addrs);
                for page in keys.chunks(crate::net::messages::MAX_PAIR_KEYS) {
                    let keys = Message::PairKeys(PairKeys {
                        you: *addr,
                        keys: page.to_vec(),
                    });
                    sends.push((*addr, keys));
                }
            }
        }
    }

    /// Who the roster lists: the present peers, players first, at most
    /// [`MAX_ROSTER`](crate::net::messages::MAX_ROSTER) (the
    /// electorate of an election, and of the host's own quorum).
    pub(super) fn roster_members(&self) -> Vec<&Member> {
        let mut members: Vec<&Member> = self.present().collect();
        members.sort_by_key(|m| m.slot.is_none());
        members.truncate(crate::net::messages::MAX_ROSTER);
        members
    }

    /// The roster as `to` gets it: with the id of its pair with each other member.
    fn pair_ids_for(&self, to: SocketAddr, members: &[RosterMember]) -> Vec<RosterMember> {
        let id = |other: SocketAddr| {
            if other == to {
                0
            } else {
                pair_id(&self.pair_key, to, other)
            }
        };
        members
            .iter()
            .map(|m| RosterMember {
                pair_id: id(m.addr),
                ..*m
            })
            .collect()
    }

    /// Before a race, the lobby to every member, on a change and every `LOBBY_MS`: players
    /// first, then spectators, as many as fit one datagram (at ~30 entries the whole list did
    /// not, and the lobby was never sent).
    pub(super) fn lobby_out(&mut self, sh: &Shared, now: u64, sends: &mut Vec<(SocketAddr, Message)>) {
        let due = self.lobby_changed || now.saturating_sub(self.last_lobby_sent) >= LOBBY_MS;
        if self.start_ms.is_some() || !due {
            return;
        }
        self.lobby_changed = false;
        self.last_lobby_sent = now;
        let mut players = self.lobby_entries();
        players.sort_by_key(|e| e.slot.is_none());
        let lobby_message = |players: Vec<LobbyEntry>| {
            Message::Lobby(Lobby {
                players,
                setup: self.setup.clone(),
                race_type: self.race_type,
            })
        };
        let (session, limit) = (sh.config.session_id, sh.packet_limit());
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
        for p in self.present() {
            sends.push((p.addr, lobby.clone()));
        }
    }
}

impl Session {
    /// Host: the lobby as it stands (host first).
    pub fn lobby(&self) -> Vec<LobbyEntry> {
        match &self.role {
            Role::Host(h) => h.lobby_entries(),
            Role::Joiner(_) => Vec::new(),
        }
    }

    /// Host: whether every present joiner is ready.
    pub fn all_ready(&self) -> bool {
        match &self.role {
            Role::Host(h) => h.present().all(|p| p.ready),
            Role::Joiner(_) => false,
        }
    }

    /// Host: the race setup as it stands.
    pub fn setup(&self) -> Option<&SetupDesc> {
        match &self.role {
            Role::Host(h) => Some(&h.setup),
            Role::Joiner(_) => None,
        }
    }

    /// Host: the race type of the event.
    pub fn race_type(&self) -> RaceType {
        match &self.role {
            Role::Host(h) => h.race_type,
            Role::Joiner(p) => p.race_type,
        }
    }

    /// Host: the race number of the event now running (0 first).
    pub fn race(&self) -> u16 {
        match &self.role {
            Role::Host(h) => h.race,
            Role::Joiner(p) => p.race.unwrap_or(0),
        }
    }

    /// Sends a chat line (a peer to the host, which relays it; the host to everyone).
    pub fn chat(&mut self, text: &str) {
        let mut text: String = text.chars().filter(|c| !c.is_control()).collect();
        while text.len() > crate::net::messages::MAX_CHAT {
            text.pop();
        }
        match &self.role {
            Role::Host(h) => h.relay_chat(&mut self.shared, h.nick.clone(), text),
            Role::Joiner(p) => p.send(&mut self.shared, Message::Chat(Chat { text })),
        }
    }

    /// In the lobby: the nick this player goes by (trimmed; 1-16 printable ASCII characters
    /// and spaces). The host takes its own at once; a peer asks the host, which takes it unless
    /// another member goes by it (the lobby then keeps showing the old one). Returns false for
    /// a nick the protocol cannot carry, or once the event has started.
    pub fn set_nick(&mut self, nick: &str) -> bool {
        let nick = nick.trim();
        if !crate::net::messages::name_ok(nick) {
            return false;
        }
        match &mut self.role {
            Role::Joiner(p) if !p.started => {
                p.nick_wanted = Some(nick.into());
                p.last_ready_sent = 0;
                true
            }
            Role::Host(h) if h.in_lobby() => {
                h.nick = nick.into();
                h.lobby_changed = true;
                true
            }
            _ => false,
        }
    }

    /// Peer: ready (or not) to start.
    pub fn set_ready(&mut self, ready: bool) {
        if let Role::Joiner(p) = &mut self.role {
            p.ready = ready;
            p.last_ready_sent = 0;
        }
    }

    /// Before the start: the car this player wants. A peer asks the host (which checks it);
    /// the host changes its own slot's car. Returns false when the event has started, the
    /// host has no slot of its own, or the car is not one the session knows.
    pub fn set_car(&mut self, car: &str) -> bool {
        let known = &self.shared.config.known_cars;
        if !known.is_empty() && !known.iter().any(|c| c == car) {
            return false;
        }
        match &mut self.role {
            Role::Joiner(p) if !p.started && !p.spectate => {
                p.car = car.into();
                p.last_ready_sent = 0;
                true
            }
            Role::Joiner(_) => false,
            Role::Host(h) => {
                let slot = h.local_slot.filter(|_| h.in_lobby());
                match slot.and_then(|s| h.setup.cars.get_mut(s as usize)) {
                    Some(entry) => {
                        entry.0 = car.into();
                        h.lobby_changed = true;
                        true
                    }
                    None => false,
                }
            }
        }
    }

    /// Says we are leaving. A joiner tells the host, so it frees the slot at once instead of
    /// waiting for the timeout; a host tells every member, so in a race they elect a new host
    /// at once with the old one out of the electorate (in the lobby, their game is over:
    /// [`Event::HostLeft`]).
    pub fn leave(&mut self) {
        match &self.role {
            Role::Joiner(p) => p.send(&mut self.shared, Message::Leave),
            // Every present member hears it: in a race they elect a new host at once, without
            // the old one in the electorate.
            Role::Host(h) => {
                let to: Vec<SocketAddr> = h.present().map(|p| p.addr).collect();
                for addr in to {
                    h.send(&mut self.shared, addr, Message::Leave);
                }
            }
        }
    }

    /// The host's operations, or `None` on a joiner.
    pub fn as_host(&mut self) -> Option<HostControl<'_>> {
        match &mut self.role {
            Role::Host(host) => Some(HostControl {
                host,
                shared: &mut self.shared,
            }),
            Role::Joiner(_) => None,
        }
    }
}

/// The host's operations on its session, handed out only by a session that is the host
/// ([`Session::as_host`]): a joiner cannot start a race or change its setup, and code that tries
/// must first ask and handle `None`. A joiner elected host by migration hands them out from then on.
pub struct HostControl<'a> {
    host: &'a mut HostRole,
    shared: &'a mut Shared,
}

impl HostControl<'_> {
    /// Starts the race now (tick 0 at `now`); nothing once it has started.
    pub fn start(&mut self, now: u64) {
        self.host.start(self.shared, now);
    }

    /// Before the first start: changes the race (track, laps, cars). Returns false once the
    /// event has started or if the new setup drops a joined player's slot.
    pub fn set_setup(&mut self, setup: SetupDesc) -> bool {
        self.host.set_setup(setup)
    }

    /// Before the first start: single race, tournament or knock-out.
    pub fn set_race_type(&mut self, race_type: RaceType) {
        self.host.set_race_type(race_type);
    }

    /// After a race of a tournament or knock-out: the next race, with `eliminated` (a slot mask)
    /// out of it; it starts now.
    pub fn next_race(&mut self, now: u64, eliminated: u64) {
        self.host.new_race(self.shared, now, eliminated, false);
    }

    /// The admin's RESTART: the race now running (or just over) starts again now from tick 0
    /// on every peer, as the next race number with the Start marked `restart`, so its result
    /// replaces the abandoned one's; `eliminated` (a slot mask: those knocked out before this
    /// race) stay out. Returns false before the first start.
    pub fn restart(&mut self, now: u64, eliminated: u64) -> bool {
        self.host.new_race(self.shared, now, eliminated, true)
    }

    /// Removes every present peer `target` names: it is told so, its slot is free again in the
    /// lobby (in a race its car retires), and Joins from its address are refused for the rest
    /// of the session. Returns how many were removed.
    pub fn kick(&mut self, target: &KickTarget) -> u32 {
        self.host.kick(self.shared, target)
    }

    /// Refuses at the door, for the whole session, every joiner `target` names (a nick or an
    /// address; `lockrace host --kick`), and removes those already here.
    pub fn deny(&mut self, target: KickTarget) -> u32 {
        let removed = self.host.kick(self.shared, &target);
        if self.host.deny.len() < MAX_KICKED && !self.host.deny.contains(&target) {
            self.host.deny.push(target);
        }
        removed
    }
}

/// The id of the pair `a`, `b` (either order): a keyed digest of the two addresses, never 0
/// (0 stands for the session id). Unguessable without the host's key, so only the two members
/// the host tells it to know it.
fn pair_id(key: &[u8; 32], a: SocketAddr, b: SocketAddr) -> u32 {
    use sha2::Digest;
    let (lo, hi) = if a.to_string() <= b.to_string() { (a, b) } else { (b, a) };
    let d = sha2::Sha256::new()
        .chain_update(b"lockrace pair id")
        .chain_update(key)
        .chain_update(lo.to_string())
        .chain_update(b"|")
        .chain_update(hi.to_string())
        .finalize();
    u32::from_le_bytes([d[0], d[1], d[2], d[3]]).max(1)
}
