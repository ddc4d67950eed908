//! The lobby, on the host: players and spectators, each slot's car, the race and race type,
//! chat and ready flags, the start and the next race of an event; and a joiner's own choices
//! (its car, ready, chat, leaving).
//! May import: net::{messages, secure, admission}, sim::{input, hash}, std::net (addresses only).

use super::*;

impl Session {
    /// Host: starts the race now (tick 0 at `now`).
    pub(super) fn host_start(&mut self, now: u64) {
        if let Role::Host(h) = &mut self.role {
            if h.start_ms.is_none() {
                h.start_ms = Some(now);
                self.out.requests.push(Request::StartRace {
                    race: h.race,
                    race_type: h.race_type,
                    setup: h.setup.clone(),
                    slot: h.local_slot,
                    restart: h.restart,
                });
                h.last_start_sent = 0;
            }
        }
    }

    pub(super) fn lobby_of(h: &Host) -> Vec<LobbyEntry> {
        let mut players = vec![LobbyEntry {
            nick: h.nick.clone(),
            slot: h.local_slot,
            ready: true,
        }];
        players.extend(h.peers.iter().filter(|p| !p.gone).map(|p| LobbyEntry {
            nick: p.nick.clone(),
            slot: p.slot,
            ready: p.ready,
        }));
        players
    }

    /// Host: the lobby as it stands (host first).
    pub fn lobby(&self) -> Vec<LobbyEntry> {
        match &self.role {
            Role::Host(h) => Self::lobby_of(h),
            Role::Peer(_) => Vec::new(),
        }
    }

    /// Host: whether every present joiner is ready.
    pub fn all_ready(&self) -> bool {
        match &self.role {
            Role::Host(h) => h.peers.iter().all(|p| p.gone || p.ready),
            Role::Peer(_) => false,
        }
    }

    /// Host, before the first start: changes the race (track, laps, cars). Returns false once
    /// the event has started or if the new setup drops a joined player's slot.
    pub(super) fn host_set_setup(&mut self, setup: SetupDesc) -> bool {
        let Role::Host(h) = &mut self.role else { return false };
        let needed = h.peers.iter().filter_map(|p| p.slot).chain(h.local_slot).max();
        if h.start_ms.is_some() || h.race > 0 || needed.is_some_and(|s| s as usize >= setup.cars.len()) {
            return false;
        }
        h.setup = setup;
        h.lobby_changed = true;
        true
    }

    /// Host: the race setup as it stands.
    pub fn setup(&self) -> Option<&SetupDesc> {
        match &self.role {
            Role::Host(h) => Some(&h.setup),
            Role::Peer(_) => None,
        }
    }

    /// Host, before the first start: single race, tournament or knock-out.
    pub(super) fn host_set_race_type(&mut self, race_type: RaceType) {
        if let Role::Host(h) = &mut self.role {
            if h.start_ms.is_none() && h.race == 0 {
                h.race_type = race_type;
                h.lobby_changed = true;
            }
        }
    }

    /// Host: the race type of the event.
    pub fn race_type(&self) -> RaceType {
        match &self.role {
            Role::Host(h) => h.race_type,
            Role::Peer(p) => p.race_type,
        }
    }

    /// Host: starts the next race of the event now, or (`restart`) the one running again from
    /// tick 0; `eliminated` slots (knock-out) watch it. Every peer drops what it has of the race
    /// before when the Start of the new race number reaches it, so all begin the new one from
    /// the same tick 0, whatever tick of the old one each had reached. Returns false before the
    /// first start.
    pub(super) fn host_new_race(&mut self, now: u64, eliminated: u64, restart: bool) -> bool {
        let Role::Host(h) = &mut self.role else { return false };
        if h.start_ms.is_none() {
            return false;
        }
        h.race += 1;
        h.restart = restart;
        h.eliminated = eliminated;
        h.frames.clear();
        h.local_inputs.clear();
        h.local_held = [0; 4];
        h.sampled_below = 0;
        h.snapshots.clear();
        h.recent_hashes.clear();
        h.tick_hashes.clear();
        for p in h.peers.iter_mut() {
            p.frames_below = 0;
            p.tick_hashes_sent_below = 0;
            p.inputs.clear();
            p.inputs_below = 0;
            p.held = [0; 4];
            p.started = false;
            p.snapshot = None;
            p.retired = false;
        }
        h.start_ms = None;
        self.host_start(now);
        true
    }

    /// Host: the race number of the event now running (0 first).
    pub fn race(&self) -> u16 {
        match &self.role {
            Role::Host(h) => h.race,
            Role::Peer(p) => p.race.unwrap_or(0),
        }
    }

    /// Sends a chat line (a peer to the host, which relays it; the host to everyone).
    pub fn chat(&mut self, text: &str) {
        let text: String = text.chars().filter(|c| !c.is_control()).collect();
        let mut text = text;
        while text.len() > crate::net::messages::MAX_CHAT {
            text.pop();
        }
        match &self.role {
            Role::Host(h) => {
                let targets: Vec<SocketAddr> = h.peers.iter().filter(|p| !p.gone).map(|p| p.addr).collect();
                let from = h.nick.clone();
                for to in targets {
                    self.push(
                        to,
                        Message::ChatRelay {
                            from: from.clone(),
                            text: text.clone(),
                        },
                    );
                }
            }
            Role::Peer(p) => {
                let host = p.host;
                self.push(host, Message::Chat { text });
            }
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
            Role::Peer(p) => {
                if p.started {
                    return false;
                }
                p.nick_wanted = Some(nick.into());
                p.last_ready_sent = 0;
                true
            }
            Role::Host(h) => {
                if h.start_ms.is_some() || h.race > 0 {
                    return false;
                }
                h.nick = nick.into();
                h.lobby_changed = true;
                true
            }
        }
    }

    /// Peer: ready (or not) to start.
    pub fn set_ready(&mut self, ready: bool) {
        if let Role::Peer(p) = &mut self.role {
            p.ready = ready;
            p.last_ready_sent = 0;
        }
    }

    /// Before the start: the car this player wants. A peer asks the host (which checks it);
    /// the host changes its own slot's car. Returns false when the event has started, the
    /// host has no slot of its own, or the car is not one the session knows.
    pub fn set_car(&mut self, car: &str) -> bool {
        if !self.config.known_cars.is_empty() && !self.config.known_cars.iter().any(|c| c == car) {
            return false;
        }
        match &mut self.role {
            Role::Peer(p) => {
                if p.started || p.spectate {
                    return false;
                }
                p.car = car.into();
                p.last_ready_sent = 0;
                true
            }
            Role::Host(h) => {
                let Some(slot) = h.local_slot.filter(|_| h.start_ms.is_none() && h.race == 0) else {
                    return false;
                };
                match h.setup.cars.get_mut(slot as usize) {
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

    /// Peer: tells the host we are leaving, so it frees the slot at once instead of waiting
    /// for the timeout. (A host that leaves is replaced by the others after the timeout.)
    pub fn leave(&mut self) {
        if let Role::Peer(p) = &self.role {
            let host = p.host;
            self.push(host, Message::Leave);
        }
    }
}

/// The host's operations on its session, handed out only by a session that is the host
/// ([`Session::as_host`]): a joiner cannot start a race or change its setup, and code that tries
/// must first ask and handle `None`. A joiner elected host by migration hands them out from then on.
pub struct HostControl<'a> {
    session: &'a mut Session,
}

impl Session {
    /// The host's operations, or `None` on a joiner.
    pub fn as_host(&mut self) -> Option<HostControl<'_>> {
        self.is_host().then_some(HostControl { session: self })
    }
}

impl HostControl<'_> {
    /// Starts the race now (tick 0 at `now`); nothing once it has started.
    pub fn start(&mut self, now: u64) {
        self.session.host_start(now);
    }

    /// Before the first start: changes the race (track, laps, cars). Returns false once the
    /// event has started or if the new setup drops a joined player's slot.
    pub fn set_setup(&mut self, setup: SetupDesc) -> bool {
        self.session.host_set_setup(setup)
    }

    /// Before the first start: single race, tournament or knock-out.
    pub fn set_race_type(&mut self, race_type: RaceType) {
        self.session.host_set_race_type(race_type);
    }

    /// After a race of a tournament or knock-out: the next race, with `eliminated` (a slot mask)
    /// out of it; it starts now.
    pub fn next_race(&mut self, now: u64, eliminated: u64) {
        self.session.host_new_race(now, eliminated, false);
    }

    /// The admin's RESTART: the race now running (or just over) starts again now from tick 0
    /// on every peer, as the next race number with the Start marked `restart`, so its result
    /// replaces the abandoned one's; `eliminated` (a slot mask: those knocked out before this
    /// race) stay out. Returns false before the first start.
    pub fn restart(&mut self, now: u64, eliminated: u64) -> bool {
        self.session.host_new_race(now, eliminated, true)
    }

    /// Removes every present peer `target` names: it is told so, its slot is free again in the
    /// lobby (in a race its car retires), and Joins from its address are refused for the rest
    /// of the session. Returns how many were removed.
    pub fn kick(&mut self, target: &KickTarget) -> u32 {
        self.session.host_kick(target)
    }

    /// Refuses at the door, for the whole session, every joiner `target` names (a nick or an
    /// address; `lockrace host --kick`), and removes those already here.
    pub fn deny(&mut self, target: KickTarget) -> u32 {
        let removed = self.session.host_kick(&target);
        if let Role::Host(h) = &mut self.session.role {
            if h.deny.len() < MAX_KICKED && !h.deny.contains(&target) {
                h.deny.push(target);
            }
        }
        removed
    }
}

impl Session {
    fn host_kick(&mut self, target: &KickTarget) -> u32 {
        let Role::Host(h) = &mut self.role else { return 0 };
        let lobby = h.start_ms.is_none() && h.race == 0;
        let mut removed = Vec::new();
        for p in h.peers.iter_mut().filter(|p| !p.gone) {
            let hit = match target {
                KickTarget::Slot(s) => p.slot == Some(*s),
                other => other.matches(&p.nick, p.addr),
            };
            if !hit {
                continue;
            }
            // Told before it is forgotten (the Kicked needs its id and, with a code, its channel).
            removed.push(p.addr);
        }
        for addr in &removed {
            self.push(*addr, Message::Kicked);
            let Role::Host(h) = &mut self.role else { return 0 };
            let prefix = crate::net::admission::prefix_of(addr.ip());
            if !h.kicked.contains(&prefix) {
                if h.kicked.len() >= MAX_KICKED {
                    h.kicked.remove(0);
                }
                h.kicked.push(prefix);
            }
            if let Some(p) = h.peers.iter_mut().find(|p| p.addr == *addr && !p.gone) {
                p.gone = true;
                if lobby {
                    p.slot = None;
                }
            }
            h.lobby_changed = true;
            h.roster_changed = true;
            if let Some(sec) = self.secure.as_mut() {
                sec.forget(addr);
            }
        }
        self.stats.kicked += removed.len() as u32;
        removed.len() as u32
    }
}
