//! A game as the window plays it: one lockstep peer (host or joiner) on a thread of its own
//! that pumps the session every millisecond (so ticks keep their pace whatever the frame
//! rate), takes commands from the menus (ready, chat, race settings, start, continue, leave),
//! and publishes a [`GameView`]: the phase, the lobby, the chat, the last two ticks' views of
//! the race (for interpolation), the network line and results. The renderer and the menus read
//! the view; they never touch the sim.
//! May import: client::{view, replay_viewer}, peer::{node, lan, driver, plan, error}, net, sim, transport, assets.

use std::net::SocketAddr;
use std::sync::mpsc::{self, Receiver, Sender};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

pub use super::view::{Command, GameSpec, GameView, HostSpec, JoinSpec, NetLine, Phase, ReplayLine, TimedView};
use crate::assets::Assets;
use crate::net::session::{Session, SessionConfig, SessionStats};
use crate::peer::driver::{Driver, RaceOverRule};
use crate::peer::error::LanError;
use crate::peer::lan::Link;
use crate::peer::node::{InputSource, LiveInput, Node};
use crate::peer::plan::HostPlan;
use crate::sim::setup::SetupDesc;
use crate::sim::view::RaceView;
use crate::transport::Transport;

/// A running game: its thread, its commands and its view.
pub struct Game {
    view: Arc<Mutex<GameView>>,
    commands: Sender<Command>,
    input: LiveInput,
    thread: Option<JoinHandle<()>>,
}

impl Game {
    /// Starts playing `spec` with `assets`. Fails at once if the socket cannot be opened or
    /// the race cannot be built from the assets.
    pub fn start(spec: GameSpec, assets: Arc<Assets>) -> Result<Game, LanError> {
        let input = LiveInput::default();
        let view = Arc::new(Mutex::new(GameView::new()));
        let (commands, rx) = mpsc::channel();
        let (ready_tx, ready_rx) = mpsc::channel();
        let shared = view.clone();
        if let GameSpec::Replay(bytes) = spec {
            let thread = std::thread::Builder::new()
                .name("lockrace-replay".into())
                .spawn(move || super::replay_viewer::run(bytes, assets, rx, shared))
                .map_err(|e| LanError::GameThread(e.to_string()))?;
            return Ok(Game {
                view,
                commands,
                input,
                thread: Some(thread),
            });
        }
        let live = input.clone();
        // The transport is opened on the game thread (transports stay on the thread that
        // uses them); the outcome comes back before `start` returns.
        let thread = std::thread::Builder::new()
            .name("lockrace-peer".into())
            .spawn(move || {
                let opened = Ok::<Arc<Assets>, LanError>(assets).and_then(|assets| {
                    let (node, host) = match &spec {
                        GameSpec::Host(h) => (host_node(&assets, h, live)?, Some(h.clone())),
                        GameSpec::Join(j) => (join_node(&assets, j, live)?, None),
                        // Returned above: a replay has no network node.
                        GameSpec::Replay(_) => {
                            return Err(LanError::GameThread("a replay is not a network game".into()))
                        }
                    };
                    Ok((assets, node, host))
                });
                match opened {
                    Ok((assets, node, host)) => {
                        {
                            let mut v = lock(&shared);
                            v.hosting = host.is_some();
                            v.address = Some(node.transport.local_addr());
                            v.code = host.as_ref().and_then(|h| h.plan.code.clone());
                            if host.is_some() {
                                v.phase = Phase::Lobby;
                            }
                        }
                        let _ = ready_tx.send(Ok(()));
                        run(node, assets, host, rx, shared);
                    }
                    Err(e) => {
                        let _ = ready_tx.send(Err(e));
                    }
                }
            })
            .map_err(|e| LanError::GameThread(e.to_string()))?;
        match ready_rx.recv() {
            Ok(Ok(())) => Ok(Game {
                view,
                commands,
                input,
                thread: Some(thread),
            }),
            Ok(Err(e)) => {
                let _ = thread.join();
                Err(e)
            }
            Err(_) => {
                let _ = thread.join();
                Err(LanError::GameThread("it ended before starting".into()))
            }
        }
    }

    /// The view as it stands (held briefly: the game thread waits while it is held).
    pub fn view(&self) -> MutexGuard<'_, GameView> {
        lock(&self.view)
    }

    /// Sends a command (ignored once the game has ended).
    pub fn send(&self, command: Command) {
        let _ = self.commands.send(command);
    }

    /// Our controls now.
    pub fn set_input(&self, input: crate::sim::input::PlayerInput) {
        self.input.set(input);
    }
}

impl Drop for Game {
    fn drop(&mut self) {
        let _ = self.commands.send(Command::Leave);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn lock(view: &Mutex<GameView>) -> MutexGuard<'_, GameView> {
    // A panicked game thread leaves a usable view behind; show it rather than panic again.
    view.lock().unwrap_or_else(|e| e.into_inner())
}

/// The host's race: the plan's (see [`HostPlan::setup`]), but a stage is raced once, whatever
/// the laps chosen for loops.
fn host_setup(assets: &Assets, plan: &HostPlan) -> Result<SetupDesc, LanError> {
    let plan = HostPlan {
        laps: plan.laps.map(|laps| assets.laps_on(&plan.track, laps.max(1))),
        ..plan.clone()
    };
    plan.setup(assets)
}

fn host_node(assets: &Assets, spec: &HostSpec, input: LiveInput) -> Result<Node<Box<dyn Transport>>, LanError> {
    let plan = &spec.plan;
    let desc = host_setup(assets, plan)?;
    let transport = Link::Udp(spec.bind).open()?;
    let mut session = plan.session(plan.session_config(assets, fastrand::u32(1..)), desc);
    if let Some(mut host) = session.as_host() {
        host.set_race_type(plan.race_type);
    }
    let source = if plan.autopilot {
        InputSource::Bot
    } else {
        InputSource::Live(input)
    };
    Ok(Node::new(session, transport, source).with_recording(true))
}

fn join_node(assets: &Assets, spec: &JoinSpec, input: LiveInput) -> Result<Node<Box<dyn Transport>>, LanError> {
    let config = SessionConfig {
        assets: assets.fingerprint(),
        join_code: spec.code.clone(),
        migrate: true,
        known_cars: assets.cars.keys().cloned().collect(),
        ..SessionConfig::default()
    };
    let bind: SocketAddr = if spec.host.is_ipv4() {
        SocketAddr::from(([0, 0, 0, 0], 0))
    } else {
        SocketAddr::from(([0u16; 8], 0))
    };
    let transport = Link::Udp(bind).open()?;
    let session = Session::join(config, spec.host, &spec.nick, &spec.car, spec.spectate);
    Ok(Node::new(session, transport, InputSource::Live(input)).with_recording(true))
}

/// Host, at the start: player slots nobody took are driven by bots.
fn fill_empty_slots(node: &mut Node<Box<dyn Transport>>) {
    let Some(mut desc) = node.session.setup().cloned() else {
        return;
    };
    let taken: Vec<u8> = node.session.lobby().iter().filter_map(|e| e.slot).collect();
    let mut changed = false;
    for (slot, (_, bot)) in desc.cars.iter_mut().enumerate() {
        if !*bot && !taken.contains(&(slot as u8)) {
            *bot = true;
            changed = true;
        }
    }
    if changed {
        if let Some(mut host) = node.session.as_host() {
            host.set_setup(desc);
        }
    }
}

/// The game thread's duties around its node: a host's (discovery on a LAN address, the local
/// race's start by itself, no next race before the host presses Continue) or a joiner's.
fn game_driver(host: Option<&HostSpec>) -> Driver {
    // In the window the host presses Continue for the next race: a joiner elected host too.
    let rule = RaceOverRule {
        auto_next: false,
        ..RaceOverRule::APPS
    };
    let Some(spec) = host else {
        return Driver::joiner().with_rule(rule);
    };
    // The lobby sets the race type; the start keeps it.
    let mut driver = Driver::host(&spec.plan).with_rule(rule).keep_race_type();
    if !spec.bind.ip().is_loopback() {
        // A host that cannot answer discovery is still joined by address.
        let _ = driver.with_discovery(&spec.plan, spec.bind);
    }
    driver
}

/// The game thread: pump, carry out commands, publish.
fn run(
    node: Node<Box<dyn Transport>>,
    assets: Arc<Assets>,
    host: Option<HostSpec>,
    commands: Receiver<Command>,
    shared: Arc<Mutex<GameView>>,
) {
    let mut game = GameThread {
        driver: game_driver(host.as_ref()),
        node,
        assets,
        host,
        shared,
        started: Instant::now(),
        seen: Seen::default(),
    };
    let mut happened = Vec::new();
    loop {
        let now = game.started.elapsed().as_millis() as u64;
        // Every waiting command is carried out, a Leave among them too.
        let obeyed: Vec<bool> = commands.try_iter().map(|c| game.obey(c, now)).collect();
        let leave = obeyed.contains(&true);
        if leave {
            // Tell the others at once rather than let them time out.
            game.node.session.leave();
            game.node.pump(now, &game.assets);
            return;
        }
        game.node.pump(now, &game.assets);
        // Discovery, the local race's start, the host's serving at a race's end.
        happened.clear();
        game.driver.step(&mut game.node, now, &mut happened);
        if !game.publish() {
            // Lost: nothing more to do but wait to be told to leave.
            std::thread::sleep(Duration::from_millis(5));
            if commands.try_iter().any(|c| c == Command::Leave) {
                return;
            }
            continue;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// The game thread's state: its node and duties, the host's spec, the view it publishes and
/// what it has said there already.
struct GameThread {
    node: Node<Box<dyn Transport>>,
    driver: Driver,
    assets: Arc<Assets>,
    host: Option<HostSpec>,
    shared: Arc<Mutex<GameView>>,
    started: Instant,
    seen: Seen,
}

/// What the published view already shows (so each notice is said once, each tick published
/// once).
#[derive(Default)]
struct Seen {
    last_tick: Option<(u16, u32)>,
    /// Packets received, and when that count last grew.
    last_heard: Option<(u64, Instant)>,
    desyncs: u32,
    resyncs: u32,
    setup_race: Option<u16>,
    migrated: bool,
}

impl GameThread {
    /// Carries out one command from the menus; true for Leave.
    fn obey(&mut self, command: Command, now: u64) -> bool {
        let node = &mut self.node;
        match command {
            Command::Leave => return true,
            Command::Ready(r) => node.session.set_ready(r),
            Command::Nick(nick) if !node.session.set_nick(&nick) => self.notice(format!("cannot go by {nick:?} now")),
            Command::Car(car) if !node.session.set_car(&car) => self.notice(format!("cannot change to the {car} now")),
            Command::Chat(text) => {
                node.session.chat(&text);
                if node.session.is_host() {
                    // The host hears itself (peers get the relay back).
                    node.chat.push(("host".into(), text));
                }
            }
            Command::Configure {
                track,
                laps,
                bots,
                race_type,
            } => self.configure(track, laps, bots, race_type),
            Command::Start if node.session.is_host() && !self.driver.started() => {
                if node.session.all_ready() {
                    fill_empty_slots(node);
                    self.driver.start_now(node, now);
                } else {
                    self.notice("not every player is ready yet".into());
                }
            }
            Command::Kick { nick, slot } => {
                use crate::net::session::KickTarget;
                let target = slot.map_or(KickTarget::Nick(nick.clone()), KickTarget::Slot);
                if let Some(removed) = node.session.as_host().map(|mut host| host.kick(&target)) {
                    self.notice(match removed {
                        0 => format!("{nick} is not here any more"),
                        _ => format!("{nick} was removed from the game"),
                    });
                }
            }
            // A joiner's node refuses (returns false): only the host restarts.
            Command::Restart if node.restart(now) => {
                self.driver.restarted();
                self.notice("the host restarted the race".into());
            }
            Command::Continue => {
                self.driver.next_race_now(node, now);
            }
            _ => {}
        }
        false
    }

    /// The host's lobby changes the race (track, laps, bots, race type).
    fn configure(&mut self, track: String, laps: u8, bots: u8, race_type: crate::sim::race::RaceType) {
        let Some(h) = self.host.as_ref() else { return };
        let plan = HostPlan {
            track,
            laps: Some(laps),
            bots,
            race_type,
            ..h.plan.clone()
        };
        match host_setup(&self.assets, &plan) {
            Ok(desc) => {
                let applied = self.node.session.as_host().is_some_and(|mut host| {
                    let applied = host.set_setup(desc);
                    if applied {
                        host.set_race_type(race_type);
                    }
                    applied
                });
                if !applied {
                    self.notice("that race has fewer player slots than players joined".into());
                }
            }
            Err(e) => self.notice(e.to_string()),
        }
    }

    fn notice(&self, text: String) {
        lock(&self.shared).notice(text);
    }

    /// Publishes the game as it stands; false once it is lost.
    fn publish(&mut self) -> bool {
        let node = &self.node;
        let stats = node.session.stats().clone();
        let heard = self.seen.last_heard.get_or_insert((0, Instant::now()));
        if stats.packets_received != heard.0 {
            *heard = (stats.packets_received, Instant::now());
        }
        let silent_since = heard.1;
        let mut v = lock(&self.shared);
        if let Some(e) = node.error.as_ref() {
            v.phase = Phase::Lost(e.to_string());
        }
        if matches!(v.phase, Phase::Lost(_)) {
            return false;
        }
        publish_lobby(node, &mut v);
        publish_net(node, &stats, &mut self.seen, &mut v);
        if node.sim.is_some() {
            publish_race(node, &mut self.seen, &mut v);
        } else if node.session.is_host() || !node.lobby.is_empty() {
            v.phase = Phase::Lobby;
        } else if stats.packets_received == 0 && self.started.elapsed() > Duration::from_secs(10) {
            v.phase = Phase::Lost("no answer from the host within 10 s".into());
        }
        // A peer that hears nothing for 8 s (a host migration takes about 4) has lost the game.
        let silent = silent_since.elapsed() > Duration::from_secs(8);
        let waiting = !node.session.is_host() && !node.event_over() && stats.packets_received > 0;
        if silent && waiting {
            v.phase = Phase::Lost("the host stopped answering (no packets for 8 s)".into());
        }
        true
    }
}

/// Who hosts, our slot, the lobby, the race it will start, the chat.
fn publish_lobby(node: &Node<Box<dyn Transport>>, v: &mut GameView) {
    v.hosting = node.session.is_host();
    // Before the race: the slot the host gave us (the host drives slot 0).
    v.slot = match (&node.sim, node.session.is_host()) {
        // A car out of the world (knocked out of the event): its player watches.
        (Some(_), _) => node.slot().filter(|_| !node.spectating()),
        (None, true) => Some(0),
        (None, false) => node.session.ticket().map(|(slot, _)| slot),
    };
    v.lobby = if node.session.is_host() {
        node.session.lobby()
    } else {
        node.lobby.clone()
    };
    v.setup = match (node.session.setup(), node.lobby_setup()) {
        (Some(desc), _) => Some((desc.clone(), node.session.race_type())),
        (None, Some(pair)) => Some(pair.clone()),
        (None, None) => None,
    };
    if v.chat.len() != node.chat.len() || v.chat.last() != node.chat.last() {
        v.chat = node.chat.clone();
    }
}

/// The network line, and a notice for each desync, resync and migration.
fn publish_net(node: &Node<Box<dyn Transport>>, stats: &SessionStats, seen: &mut Seen, v: &mut GameView) {
    v.net = NetLine {
        ping_ms: stats.rtt_ms,
        input_delay: stats.input_delay_ticks,
        stalls: stats.stall_ticks,
        desyncs: stats.desyncs_detected,
        resyncs: stats.resyncs,
        cut_off: stats.cut_off,
    };
    if stats.desyncs_detected > seen.desyncs {
        seen.desyncs = stats.desyncs_detected;
        v.notice(format!(
            "desync detected at tick {}: repairing from the host",
            stats.last_desync_tick.unwrap_or(0)
        ));
    }
    if stats.resyncs > seen.resyncs {
        seen.resyncs = stats.resyncs;
        v.notice("resynced: state repaired from the host".into());
    }
    if let (Some(tick), false) = (stats.migrated_at, seen.migrated) {
        seen.migrated = true;
        let who = if node.session.is_host() {
            "this peer"
        } else {
            "another peer"
        };
        v.notice(format!("the host left: {who} hosts from tick {tick}"));
    }
}

/// The race: its setup once per race, each new tick's view (the last two kept, for
/// interpolation), the phase, and at its end the standings, points and replay.
fn publish_race(node: &Node<Box<dyn Transport>>, seen: &mut Seen, v: &mut GameView) {
    let Some(sim) = node.sim.as_ref() else { return };
    let race = node.race();
    if seen.setup_race != Some(race) {
        seen.setup_race = Some(race);
        v.race_setup = node.setup().cloned().map(Arc::new);
        v.frames = (None, None);
        v.race = race;
        // Each race (a restart too) publishes its own replay once it is over.
        v.recording = None;
    }
    let tick = sim.tick().0;
    if seen.last_tick != Some((race, tick)) {
        seen.last_tick = Some((race, tick));
        let latest = TimedView {
            at: Instant::now(),
            view: Arc::new(RaceView::of(sim)),
        };
        v.frames = (v.frames.1.take(), Some(latest));
    }
    v.phase = if node.event_over() {
        Phase::EventOver
    } else if node.done() {
        Phase::RaceOver
    } else {
        Phase::Racing
    };
    if node.done() {
        v.standings = sim.standings();
        v.championship = node.result().championship;
        if v.recording.is_none() {
            v.recording = node.recording().map(Arc::new);
        }
    }
}

#[cfg(test)]
impl Game {
    fn start_embedded(spec: GameSpec) -> Result<Game, LanError> {
        Game::start(spec, Arc::new(Assets::embedded()?))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::race::RaceType;

    fn host_spec(players: u8, bots: u8, autostart: bool) -> HostSpec {
        HostSpec {
            bind: SocketAddr::from(([127, 0, 0, 1], 0)),
            plan: HostPlan {
                track: "arena".into(),
                laps: Some(1),
                start: crate::net::messages::StartRules::NONE,
                bots,
                players,
                race_type: RaceType::Single,
                car: "coupe".into(),
                nick: "tester".into(),
                code: None,
                discovery_port: None,
                autostart,
                autopilot: true,
                ..HostPlan::default()
            },
        }
    }

    /// Waits (bounded) until `game`'s view satisfies `done`.
    fn wait_for(game: &Game, what: &str, done: impl Fn(&GameView) -> bool) {
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(20) {
            if done(&game.view()) {
                return;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        panic!("{what}: not reached in 20 s; phase {:?}", game.view().phase);
    }

    #[test]
    fn a_local_race_starts_by_itself_and_publishes_every_tick() {
        let game = Game::start_embedded(GameSpec::Host(host_spec(1, 2, true))).unwrap();
        wait_for(&game, "racing past tick 60", |v| {
            v.phase == Phase::Racing && v.frames.1.as_ref().is_some_and(|f| f.view.tick > 60)
        });
        let v = game.view().clone();
        assert!(v.hosting);
        assert_eq!(v.slot, Some(0));
        let (previous, latest) = (v.frames.0.unwrap(), v.frames.1.unwrap());
        assert_eq!(previous.view.tick + 1, latest.view.tick, "the last two ticks, in order");
        assert!(previous.at <= latest.at);
        assert_eq!(latest.view.cars.len(), 3);
        assert_eq!(v.race_setup.unwrap().cars.len(), 3);
    }

    #[test]
    fn a_joiner_sees_the_lobby_and_chat_and_races_when_the_host_starts() {
        let host = Game::start_embedded(GameSpec::Host(host_spec(3, 1, false))).unwrap();
        let addr = host.view().address.unwrap();
        let joiner = Game::start_embedded(GameSpec::Join(JoinSpec {
            host: addr,
            nick: "ada".into(),
            car: "hatch".into(),
            spectate: false,
            code: None,
        }))
        .unwrap();
        wait_for(&host, "the joiner in the host's lobby", |v| v.lobby.len() == 2);
        wait_for(&joiner, "the joiner in the lobby", |v| {
            v.phase == Phase::Lobby && v.setup.as_ref().is_some_and(|(d, _)| d.track == "arena")
        });
        joiner.send(Command::Chat("hello".into()));
        wait_for(&host, "the chat line at the host", |v| {
            v.chat.iter().any(|(_, t)| t == "hello")
        });
        joiner.send(Command::Car("coupe".into()));
        wait_for(&host, "the joiner's new car in the host's race", |v| {
            v.setup.as_ref().is_some_and(|(d, _)| d.cars[1].0 == "coupe")
        });
        host.send(Command::Car("hatch".into()));
        wait_for(&joiner, "the host's new car in the joiner's lobby", |v| {
            v.setup.as_ref().is_some_and(|(d, _)| d.cars[0].0 == "hatch")
        });
        host.send(Command::Start);
        wait_for(&joiner, "the joiner racing", |v| {
            v.phase == Phase::Racing && v.frames.1.as_ref().is_some_and(|f| f.view.tick > 30)
        });
        // The third player place nobody took is driven by a bot: the race has 4 cars.
        let cars = joiner.view().race_setup.as_ref().map(|s| s.cars.len());
        assert_eq!(cars, Some(4));
        assert_eq!(joiner.view().slot, Some(1));
        drop(joiner);
        drop(host);
    }

    #[test]
    fn the_host_kicks_a_joiner_from_the_lobby_and_it_is_told_why() {
        let host = Game::start_embedded(GameSpec::Host(host_spec(3, 1, false))).unwrap();
        let addr = host.view().address.unwrap();
        let joiner = Game::start_embedded(GameSpec::Join(JoinSpec {
            host: addr,
            nick: "eve".into(),
            car: "hatch".into(),
            spectate: false,
            code: None,
        }))
        .unwrap();
        wait_for(&host, "the joiner in the host's lobby", |v| v.lobby.len() == 2);
        let entry = host.view().lobby[1].clone();
        host.send(Command::Kick {
            nick: entry.nick,
            slot: entry.slot,
        });
        wait_for(
            &joiner,
            "the joiner told it was removed",
            |v| matches!(&v.phase, Phase::Lost(why) if why.contains("removed")),
        );
        wait_for(&host, "the lobby without it", |v| v.lobby.len() == 1);
    }

    #[test]
    fn in_the_window_the_next_race_waits_for_continue_on_any_host() {
        // A joiner elected host after a migration too: the results stay until Continue.
        assert!(!game_driver(None).rule().auto_next);
        assert!(!game_driver(Some(&host_spec(2, 0, false))).rule().auto_next);
    }

    #[test]
    fn a_game_that_cannot_start_says_why() {
        let mut spec = host_spec(1, 0, true);
        spec.plan.track = "nowhere".into();
        let e = Game::start_embedded(GameSpec::Host(spec))
            .err()
            .expect("an unknown track fails");
        assert!(e.to_string().contains("nowhere"), "{e}");
    }
}
