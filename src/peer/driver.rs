//! THE peer loop: what a peer does around its [`Node`] between pumps, written once for every
//! way of running one (the `host` and `join` commands, the window's game thread, the in-process
//! harness). A [`Driver`] answers LAN discovery, starts the race once the players are in and
//! ready, restarts the first race when asked to, and at a race's end serves the others until
//! they hold the last frame (or [`RaceOverRule::wait_ms`]), then starts the event's next race
//! after a pause or ends; a joiner lingers a moment at the end so the host hears it has
//! everything, and takes over those duties if it is elected host. What it did comes back as
//! [`Happening`]s, for the caller to show in its own words. [`drive`] is the wall-clock loop
//! around one node (the commands); the window and the harness call [`Driver::step`] themselves.
//! May import: peer::{node, plan, discovery, error}, net::discovery, sim, transport, assets, std::{net, thread, time}.

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use crate::assets::Assets;
use crate::net::discovery::{GameInfo, RaceState};
use crate::peer::discovery::Responder;
use crate::peer::error::LanError;
use crate::peer::node::{Node, PeerResult};
use crate::peer::plan::HostPlan;
use crate::sim::race::RaceType;
use crate::sim::time::Tick;
use crate::transport::Transport;

/// When a host moves on from a race that is over.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RaceOverRule {
    /// Stop waiting for every peer to hold the last frame after this long (ms; none: wait
    /// for all of them, as the harness does).
    pub wait_ms: Option<u64>,
    /// How long the results show before the next race of the event starts (ms).
    pub pause_ms: u64,
    /// Whether the next race starts by itself (the window's host presses Continue instead).
    pub auto_next: bool,
}

impl RaceOverRule {
    /// The apps': wait up to 5 s for the peers, show the results 2 s, go on.
    pub const APPS: RaceOverRule = RaceOverRule {
        wait_ms: Some(5000),
        pause_ms: 2000,
        auto_next: true,
    };
}

/// How long a joiner stays at the end of the event so the host hears it holds the last frame.
const LINGER_MS: u64 = 500;

/// Something the driver did or saw, for the caller to report.
#[derive(Clone, Debug, PartialEq)]
pub enum Happening {
    /// The host started the race: every player is in and ready.
    Started,
    /// The host restarted the first race at this tick of it.
    Restarted {
        /// The tick it had reached.
        tick: u32,
    },
    /// A race of the event is over and the next one starts now; the result of the one over.
    NextRace {
        /// The result of the race that ended (its number, points and knock-outs).
        result: Box<PeerResult>,
        /// The number of the race starting (0 first).
        race: u16,
    },
    /// The host went silent and this peer took its place at this tick.
    TookOver {
        /// The tick the race continues from.
        tick: u32,
    },
    /// The host went silent and this peer follows the one that took its place.
    Following {
        /// The new host, when known.
        host: Option<SocketAddr>,
        /// The tick the race continues from.
        tick: u32,
    },
    /// The event is over for this peer and its duties done: the loop may end.
    Finished,
    /// Joiner: the host let this peer in, with this slot (None: watching).
    Welcomed {
        /// The slot it was given.
        slot: Option<u8>,
    },
    /// Joiner: the race this peer joined is running (it has the race's setup).
    RaceRunning,
}

/// LAN discovery's answers for a host: its socket and what it says of the game.
struct Announcer {
    responder: Responder,
    nick: String,
    track: String,
    slots: u8,
    code_required: bool,
}

/// A peer's duties around its node (see the module's docs).
pub struct Driver {
    /// Start once this many players (the host included) are in and ready; none: only when
    /// told ([`Driver::start_now`]). Joiners never start.
    start_when: Option<u8>,
    /// Not before this time (ms): the harness plays lobby faults out first.
    not_before_ms: u64,
    /// The race type set at the start (none: the session's, as the lobby configured it).
    race_type: Option<RaceType>,
    restart_at: Option<u32>,
    rule: RaceOverRule,
    announcer: Option<Announcer>,
    started: bool,
    restarted_at: Option<u32>,
    race_over_since: Option<u64>,
    event_over_since: Option<u64>,
    took_over: bool,
    following: bool,
    finished: bool,
    /// Joiner: said `Welcomed`, and `RaceRunning`.
    said_welcomed: bool,
    said_running: bool,
}

impl Driver {
    /// A host's duties for `plan`: autostart (when the plan asks for it) with its players and
    /// race type, its restart, the apps' race-over rule; no discovery yet (see
    /// [`Driver::with_discovery`]).
    pub fn host(plan: &HostPlan) -> Driver {
        Driver {
            start_when: plan.autostart.then_some(plan.players),
            race_type: Some(plan.race_type),
            restart_at: plan.restart_at,
            ..Driver::joiner()
        }
    }

    /// A joiner's duties: follow the host, linger at the end, and the host's duties (with the
    /// apps' race-over rule) if elected in its place.
    pub fn joiner() -> Driver {
        Driver {
            start_when: None,
            not_before_ms: 0,
            race_type: None,
            restart_at: None,
            rule: RaceOverRule::APPS,
            announcer: None,
            started: false,
            restarted_at: None,
            race_over_since: None,
            event_over_since: None,
            took_over: false,
            following: false,
            said_welcomed: false,
            said_running: false,
            finished: false,
        }
    }

    /// Another race-over rule.
    pub fn with_rule(mut self, rule: RaceOverRule) -> Driver {
        self.rule = rule;
        self
    }

    /// Not starting before `ms` (the harness's lobby time).
    pub fn not_before(mut self, ms: u64) -> Driver {
        self.not_before_ms = ms;
        self
    }

    /// Leaves the race type to the session (the window's lobby configures it).
    pub fn keep_race_type(mut self) -> Driver {
        self.race_type = None;
        self
    }

    /// Answers LAN discovery for `plan` on the IP of `bind`, when the plan names a port: the
    /// socket's outcome, for the caller to report (an error leaves the host undiscoverable).
    pub fn with_discovery(&mut self, plan: &HostPlan, bind: SocketAddr) -> Option<std::io::Result<u16>> {
        let port = plan.discovery_port?;
        let responder = match Responder::bind(bind.ip(), port) {
            Ok(r) => r,
            Err(e) => return Some(Err(e)),
        };
        self.announcer = Some(Announcer {
            responder,
            nick: plan.nick.clone(),
            track: plan.track.clone(),
            slots: plan.players,
            code_required: plan.code.is_some(),
        });
        Some(Ok(port))
    }

    /// When this driver moves on from a race that is over.
    pub fn rule(&self) -> RaceOverRule {
        self.rule
    }

    /// Whether the race has been started by this driver.
    pub fn started(&self) -> bool {
        self.started
    }

    /// The tick of the first race at which this driver restarted it, if it did.
    pub fn restarted_at(&self) -> Option<u32> {
        self.restarted_at
    }

    /// Whether the event is over and this peer's duties are done.
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// Starts the race now (a host told so: the window's Start); false on a joiner or once
    /// started.
    pub fn start_now<T: Transport>(&mut self, node: &mut Node<T>, now: u64) -> bool {
        if self.started {
            return false;
        }
        let race_type = self.race_type;
        let Some(mut host) = node.session.as_host() else {
            return false;
        };
        if let Some(race_type) = race_type {
            host.set_race_type(race_type);
        }
        host.start(now);
        self.started = true;
        true
    }

    /// Starts the event's next race now (a host told so: the window's Continue); false on a
    /// joiner, before the race is over or once the event is.
    pub fn next_race_now<T: Transport>(&mut self, node: &mut Node<T>, now: u64) -> bool {
        if !node.done() || node.event_over() {
            return false;
        }
        let eliminated = node.eliminated_mask();
        let Some(mut host) = node.session.as_host() else {
            return false;
        };
        host.next_race(now, eliminated);
        self.race_over_since = None;
        true
    }

    /// The host restarted the race (the window's RESTART): the race-over wait begins anew.
    pub fn restarted(&mut self) {
        self.race_over_since = None;
    }

    /// The duties after a pump at `now` (ms, the clock the node is pumped with), what was done
    /// added to `out`.
    pub fn step<T: Transport>(&mut self, node: &mut Node<T>, now: u64, out: &mut Vec<Happening>) {
        self.step_gated(node, now, true, out);
    }

    /// [`Driver::step`], with the race-over duty held back until `others_settled` (the harness:
    /// every peer of the run has ended its race, and all are on the host's race).
    pub fn step_gated<T: Transport>(
        &mut self,
        node: &mut Node<T>,
        now: u64,
        others_settled: bool,
        out: &mut Vec<Happening>,
    ) {
        // Discovery answers to the end: a finished game is shown as such.
        self.announce(node, now);
        if self.finished {
            return;
        }
        self.restart_when_due(node, now, out);
        self.start_when_ready(node, now, out);
        self.notice_migration(node, out);
        self.notice_joining(node, out);
        if node.session.is_host() {
            self.race_over_as_host(node, now, others_settled, out);
        } else {
            self.race_over_as_joiner(node, now, out);
        }
    }

    /// LAN discovery's answers, with the race as it stands.
    fn announce<T: Transport>(&mut self, node: &Node<T>, now: u64) {
        let Some(a) = self.announcer.as_mut() else { return };
        let info = GameInfo {
            nick: a.nick.clone(),
            track: node
                .session
                .setup()
                .map_or_else(|| a.track.clone(), |s| s.track.clone()),
            players: node.session.joined_players() as u8 + 1,
            slots: a.slots,
            state: RaceState::of(self.started, node.event_over()),
            port: node.transport.local_addr().port(),
            code_required: a.code_required,
            program: env!("CARGO_PKG_VERSION").into(),
        };
        a.responder.serve(now, &info);
    }

    /// The first race restarts once the host's sim reaches `restart_at` (or it is over).
    fn restart_when_due<T: Transport>(&mut self, node: &mut Node<T>, now: u64, out: &mut Vec<Happening>) {
        let (Some(at), None) = (self.restart_at, self.restarted_at) else {
            return;
        };
        let Some(tick) = node.sim.as_ref().map(|s| s.tick().0) else {
            return;
        };
        if node.race() == 0 && (tick >= at || node.done()) && node.restart(now) {
            self.restarted_at = Some(tick);
            self.race_over_since = None;
            out.push(Happening::Restarted { tick });
        }
    }

    /// A host that autostarts: once enough players are in and all are ready.
    fn start_when_ready<T: Transport>(&mut self, node: &mut Node<T>, now: u64, out: &mut Vec<Happening>) {
        let Some(players) = self.start_when.filter(|_| !self.started && now >= self.not_before_ms) else {
            return;
        };
        let full = node.session.joined_players() + 1 >= players as usize;
        if full && node.session.all_ready() && self.start_now(node, now) {
            out.push(Happening::Started);
        }
    }

    /// A joiner's way in, each step said once: welcomed (with its slot), then in a running
    /// race. What a script or test waits for instead of a fixed time.
    fn notice_joining<T: Transport>(&mut self, node: &Node<T>, out: &mut Vec<Happening>) {
        if let (Some(slot), false) = (node.session.welcomed(), self.said_welcomed) {
            self.said_welcomed = true;
            out.push(Happening::Welcomed { slot });
        }
        if self.said_welcomed && !self.said_running && node.sim.is_some() {
            self.said_running = true;
            out.push(Happening::RaceRunning);
        }
    }

    /// A migration, said once: this peer took the host's place, or follows the one that did.
    fn notice_migration<T: Transport>(&mut self, node: &Node<T>, out: &mut Vec<Happening>) {
        let Some(tick) = node.session.stats().migrated_at else {
            return;
        };
        if node.session.is_host() && !self.took_over {
            self.took_over = true;
            out.push(Happening::TookOver { tick });
        } else if !node.session.is_host() && !self.following && !self.took_over {
            self.following = true;
            out.push(Happening::Following {
                host: node.session.host_addr(),
                tick,
            });
        }
    }

    /// A host whose race is over serves until every peer holds the last frame (or
    /// `rule.wait_ms`), then ends the event or, after `rule.pause_ms`, starts its next race.
    fn race_over_as_host<T: Transport>(
        &mut self,
        node: &mut Node<T>,
        now: u64,
        others_settled: bool,
        out: &mut Vec<Happening>,
    ) {
        if !node.done() || node.race() != node.session.race() || !others_settled {
            return;
        }
        let since = *self.race_over_since.get_or_insert(now);
        let waited = now.saturating_sub(since);
        let end = node.sim.as_ref().map_or(0, |s| s.tick().0);
        let all_have = node.session.all_peers_have(Tick(end));
        if !all_have && self.rule.wait_ms.is_none_or(|w| waited <= w) {
            return;
        }
        if node.event_over() {
            self.finished = true;
            out.push(Happening::Finished);
            return;
        }
        if self.rule.auto_next && waited >= self.rule.pause_ms {
            let result = Box::new(node.result());
            if self.next_race_now(node, now) {
                out.push(Happening::NextRace {
                    result,
                    race: node.session.race(),
                });
            }
        }
    }

    /// A joiner at the end of the event lingers a moment, so the host hears that it holds the
    /// last frame, then is done.
    fn race_over_as_joiner<T: Transport>(&mut self, node: &Node<T>, now: u64, out: &mut Vec<Happening>) {
        if !node.event_over() {
            self.event_over_since = None;
            return;
        }
        let since = *self.event_over_since.get_or_insert(now);
        if now.saturating_sub(since) > LINGER_MS {
            self.finished = true;
            out.push(Happening::Finished);
        }
    }
}

/// The wall-clock loop around one node for the commands: pump every millisecond, stop at the
/// node's error (moved out of `node.error` into the returned [`LanError::Peer`]), let `driver` do its duties and `each` see what happened (and do what else the
/// caller does per pump), until the driver is finished or `max_seconds` pass.
pub fn drive<T: Transport>(
    node: &mut Node<T>,
    assets: &Assets,
    driver: &mut Driver,
    max_seconds: u64,
    mut each: impl FnMut(&mut Node<T>, u64, &[Happening]) -> Result<(), LanError>,
) -> Result<(), LanError> {
    let start = Instant::now();
    let mut happened = Vec::new();
    while start.elapsed() < Duration::from_secs(max_seconds) {
        let now = start.elapsed().as_millis() as u64;
        node.pump(now, assets);
        if let Some(e) = node.error.take() {
            return Err(LanError::Peer(e));
        }
        happened.clear();
        driver.step(node, now, &mut happened);
        each(node, now, &happened)?;
        if driver.finished() {
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    Ok(())
}
