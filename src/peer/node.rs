//! A lockstep peer as the app runs it: owns a `Sim`, a `Session` and a `Transport`, pumps
//! datagrams through the session and carries out its requests in order. The in-process harness
//! that runs whole races of such nodes on the in-memory transport is `harness::local`.
//! May import: sim, net, transport, record, assets, tracing.

use std::net::SocketAddr;

use serde::Serialize;

use crate::assets::Assets;
use crate::net::session::{Event, RefuseReason, Request, Session, SessionStats};
use crate::sim::race_control::StartRules;
use crate::sim::setup::SetupDesc;
use std::collections::VecDeque;
use std::path::PathBuf;

use crate::assets::AssetError;
use crate::record::forensics::compare;
use crate::record::replay::{Recorder, REPLAY_HASH_EVERY};
use crate::sim::bot::BotState;
use crate::sim::hash::hex;
use crate::sim::input::{FrameInputs, PlayerInput};
use crate::sim::race::{Championship, RaceType, Standing};
use crate::sim::snapshot;
use crate::sim::time::Tick;
use crate::sim::{RaceSetup, Sim};
use crate::sim::{SetupError, SnapshotError};
use crate::transport::{Transport, TransportError, MAX_DATAGRAM};

/// Why a lockstep peer stopped. Each ends the node's race; the text is what its summary's
/// `error` field says. Each variant that wraps another error says it in its text (`{0}`) and
/// is not its `source()` too, so a printed chain names each cause once.
#[derive(Debug, thiserror::Error)]
pub enum NodeError {
    /// Receiving from the transport failed (not a lost datagram: the socket itself).
    #[error("network: {0}")]
    Transport(TransportError),
    /// The host turned this peer away.
    #[error("the host refused: {0}")]
    Refused(RefuseReason),
    /// The host left (said so) and nobody replaces it (migration off, or in the lobby).
    #[error("the host left the game")]
    HostLeft,
    /// The host went silent and nobody replaces it (migration off, or in the lobby).
    #[error("host lost: silent for {silent_ms} ms")]
    HostLost {
        /// How long it had been silent.
        silent_ms: u64,
    },
    /// This peer heard too few of the session for too long: as a joiner, to elect a new host
    /// after its host went silent; as the host, to race on. A minority must not race on alone.
    #[error("cut off from the majority: it hears {heard} of {members} peers (itself included), too few to race on without a second race starting elsewhere; nothing from the others for {silent_ms} ms")]
    CutOff {
        /// Peers heard, this one included.
        heard: u8,
        /// The session's size at the last roster.
        members: u8,
        /// How long the host had been silent.
        silent_ms: u64,
    },
    /// The race the host described cannot be built from the local assets.
    #[error("cannot build the race: {0}")]
    Setup(AssetError),
    /// The race the host described was built but is not a race a sim can run.
    #[error("cannot build the race: {0}")]
    Sim(SetupError),
    /// The session offered a frame for another tick than the sim's (a protocol bug).
    #[error("frame {frame} offered at tick {tick}")]
    FrameOutOfStep {
        /// The frame offered.
        frame: u32,
        /// The sim's tick.
        tick: u32,
    },
    /// A snapshot from the host holds another tick than it was sent for.
    #[error("snapshot for tick {tick} holds tick {holds}")]
    SnapshotTick {
        /// The tick it was sent for.
        tick: u32,
        /// The tick it holds.
        holds: u32,
    },
    /// A snapshot from the host does not restore.
    #[error("snapshot from the host does not restore: {0}")]
    Snapshot(SnapshotError),
    /// A desync report could not be written.
    #[error("cannot write the desync report {}: {error}", path.display())]
    Report {
        /// The report's path.
        path: PathBuf,
        /// What the file system said.
        error: std::io::Error,
    },
}

/// Where a peer's own controls come from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum InputSource {
    /// No controls.
    Neutral,
    /// A deterministic driving pattern (throttle, weaving steer, some braking) from a seed.
    Pattern(u64),
    /// The same pattern with the automatic gearbox on (its shift presses ignored).
    AutoPattern(u64),
    /// The sim's bot drives this peer's car; its inputs are sent like a human's (`--bot`).
    Bot,
    /// Controls recorded beforehand, per tick then per slot (neutral past the end); used to give
    /// two network models the same drivers.
    Recorded(std::sync::Arc<Vec<Vec<PlayerInput>>>),
    /// A person's controls as they are now (the window sets them; sampled when a tick asks).
    Live(LiveInput),
}

/// The controls a window hands to a peer on another thread: the latest [`PlayerInput`],
/// packed into one atomic word in its wire code ([`PlayerInput::encode`]).
#[derive(Clone, Debug, Default)]
pub struct LiveInput(std::sync::Arc<std::sync::atomic::AtomicU32>);

impl LiveInput {
    /// Sets the controls.
    pub fn set(&self, input: PlayerInput) {
        let word = u32::from_le_bytes(input.encode());
        self.0.store(word, std::sync::atomic::Ordering::Relaxed);
    }

    /// The controls now, as the wire would carry them ([`PlayerInput::decode`]: steering
    /// clamped to -127, and reserved button bits refused, which leaves the controls neutral).
    pub fn get(&self) -> PlayerInput {
        let word = self.0.load(std::sync::atomic::Ordering::Relaxed);
        PlayerInput::decode(word.to_le_bytes()).unwrap_or_default()
    }
}

impl PartialEq for LiveInput {
    fn eq(&self, other: &Self) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
    }
}

impl Eq for LiveInput {}

impl InputSource {
    /// The input for `tick`.
    pub fn input(&self, slot: u8, tick: u32) -> PlayerInput {
        match *self {
            InputSource::Neutral | InputSource::Bot => PlayerInput::default(),
            InputSource::Live(ref live) => live.get(),
            InputSource::Recorded(ref ticks) => ticks
                .get(tick as usize)
                .and_then(|t| t.get(slot as usize))
                .copied()
                .unwrap_or_default(),
            InputSource::Pattern(seed) => PlayerInput::pattern(seed, slot, tick),
            InputSource::AutoPattern(seed) => {
                let mut input = PlayerInput::pattern(seed, slot, tick);
                input.set(crate::sim::input::BUTTON_AUTO, true);
                input
            }
        }
    }
}

/// One peer (host or joiner) of a lockstep race.
pub struct Node<T: Transport> {
    /// The protocol state.
    pub session: Session,
    /// The byte mover.
    pub transport: T,
    /// The race, once started.
    pub sim: Option<Sim>,
    setup: Option<RaceSetup>,
    slot: Option<u8>,
    input: InputSource,
    inject_desync_at: Option<u32>,
    end_tick: Option<u32>,
    bot: BotState,
    championship: Option<Championship>,
    /// The event as it stood when the race now running started: a restart goes back to it.
    championship_before: Option<Championship>,
    recorded: Option<u16>,
    /// Replays of the races of this event that ended (race number, file), oldest first.
    finished_recordings: Vec<(u16, Vec<u8>)>,
    race: u16,
    /// Chat lines received (speaker, text), the last 100.
    pub chat: Vec<(String, String)>,
    /// The lobby as the host last described it (peers).
    pub lobby: Vec<crate::net::messages::LobbyEntry>,
    lobby_setup: Option<(SetupDesc, RaceType)>,
    recorder: Option<Recorder>,
    /// The tick a snapshot jumped this peer to past what it had recorded (a late joiner): its
    /// replay would lack the inputs before it, so none is written.
    recording_gap: Option<u32>,
    own_snapshots: VecDeque<(u32, Vec<u8>)>,
    forensics_dir: Option<PathBuf>,
    /// Desync reports written (JSON and a readable `.txt` beside each).
    pub reports: Vec<PathBuf>,
    /// Why this peer stopped, if it failed.
    pub error: Option<NodeError>,
    latency_probe: Option<LatencyProbe>,
    desync_injected_at: Option<u32>,
}

/// Input-to-state latency of a peer's own controls (see [`Node::with_latency_probe`]).
#[derive(Clone, Debug, Default)]
struct LatencyProbe {
    /// Own controls sampled and not yet seen applied: (tick, sampled at, control).
    sampled: VecDeque<(u32, u64, PlayerInput)>,
    /// (sampled at, applied to the sim at) of each control, ms.
    stamps: Vec<(u64, u64)>,
}

impl<T: Transport> Node<T> {
    /// A node around a session and a transport.
    pub fn new(session: Session, transport: T, input: InputSource) -> Node<T> {
        Node {
            session,
            transport,
            sim: None,
            setup: None,
            slot: None,
            input,
            inject_desync_at: None,
            end_tick: None,
            bot: BotState::default(),
            championship: None,
            championship_before: None,
            recorded: None,
            finished_recordings: Vec::new(),
            race: 0,
            chat: Vec::new(),
            lobby: Vec::new(),
            lobby_setup: None,
            recorder: None,
            recording_gap: None,
            own_snapshots: VecDeque::new(),
            forensics_dir: None,
            reports: Vec::new(),
            error: None,
            latency_probe: None,
            desync_injected_at: None,
        }
    }

    /// Measure, for each own control, the time from sampling it to simulating the first frame
    /// that applies it or a newer control of ours: the moment a renderer could first show it.
    #[doc(hidden)]
    pub fn with_latency_probe(mut self, on: bool) -> Self {
        self.latency_probe = on.then(LatencyProbe::default);
        self
    }

    /// For each own control so far, in tick order: when it was sampled and when the sim first
    /// applied it (ms); empty without the probe. The moment it reaches the screen is the first
    /// display frame from then on, which only the caller's display clock knows.
    #[doc(hidden)]
    pub fn input_latency_stamps(&self) -> &[(u64, u64)] {
        self.latency_probe.as_ref().map_or(&[], |p| &p.stamps)
    }

    /// Stop simulating at this tick instead of at the end of the race.
    #[doc(hidden)]
    pub fn with_end_tick(mut self, tick: Option<u32>) -> Self {
        self.end_tick = tick;
        self
    }

    /// Record every race of the event (see [`Node::recording`], [`Node::finished_recordings`]).
    pub fn with_recording(mut self, on: bool) -> Self {
        self.recorder = on.then(|| {
            Recorder::new(
                0,
                SetupDesc {
                    track: String::new(),
                    laps: 1,
                    cars: Vec::new(),
                    start: StartRules::NONE,
                },
                REPLAY_HASH_EVERY,
            )
        });
        self
    }

    /// Write desync reports into this directory (none, the default: write no reports; the
    /// in-process harness runs thousands of desyncs and must not litter the disk).
    pub fn with_forensics_dir(mut self, dir: Option<PathBuf>) -> Self {
        self.forensics_dir = dir;
        self
    }

    /// The replay file of the race now running (or just over), if recording.
    pub fn recording(&self) -> Option<Vec<u8>> {
        if self.recording_gap.is_some() {
            return None;
        }
        self.recorder.as_ref().map(Recorder::finish)
    }

    /// The replays of the event's races that ended, oldest first (race number, file; the last
    /// 64); a restarted race's abandoned run is not among them.
    #[doc(hidden)]
    pub fn finished_recordings(&self) -> &[(u16, Vec<u8>)] {
        &self.finished_recordings
    }

    /// Whether this peer only watches the race now running: it has no car (a spectator), or
    /// its car is out of the world (knocked out of the event before this race, or retired).
    pub fn spectating(&self) -> bool {
        match (self.slot, self.sim.as_ref()) {
            (None, _) => true,
            (Some(slot), Some(sim)) => sim.car_view(slot).is_none_or(|c| !c.present),
            (Some(_), None) => false,
        }
    }

    /// The host's RESTART (pause menu, `lockrace host --restart-at`): the race now running, or
    /// just over, starts again from tick 0 on every peer, its result void. Returns false on a
    /// joiner or before the first start.
    pub fn restart(&mut self, now: u64) -> bool {
        let out = self.championship_before.as_ref().map_or(0, eliminated_mask_of);
        self.session.as_host().is_some_and(|mut h| h.restart(now, out))
    }

    /// Where a recording asked for could not start from tick 0: this peer joined the race
    /// late, from a snapshot of this tick (a replay needs every input from tick 0).
    #[doc(hidden)]
    pub fn recording_gap(&self) -> Option<u32> {
        self.recording_gap
    }

    /// Test aid: perturb this peer's own state once at `tick`, to exercise desync repair.
    #[doc(hidden)]
    pub fn with_injected_desync(mut self, tick: Option<u32>) -> Self {
        self.inject_desync_at = tick;
        self
    }

    /// Whether the race is over for this peer (every car finished, or the end tick reached).
    pub fn done(&self) -> bool {
        self.sim
            .as_ref()
            .is_some_and(|s| s.is_over() || self.end_tick.is_some_and(|e| s.tick().0 >= e))
    }

    /// Receives what is waiting, polls the session, sends, and carries out the requests.
    pub fn pump(&mut self, now: u64, assets: &Assets) {
        // Every event of this peer's session and sim carries who it is.
        let span =
            tracing::info_span!("peer", addr = %self.transport.local_addr(), slot = ?self.slot, race = self.race);
        let _entered = span.enter();
        let mut inbound: Vec<(SocketAddr, Vec<u8>)> = Vec::new();
        let mut buf = [0u8; MAX_DATAGRAM];
        // Bounded per pump, so a flood cannot stall the loop.
        while inbound.len() < 4096 {
            match self.transport.recv_from(&mut buf) {
                Ok(Some((n, from))) => inbound.push((from, buf[..n].to_vec())),
                Ok(None) => break,
                Err(e) => {
                    self.error = Some(NodeError::Transport(e));
                    break;
                }
            }
        }
        let out = self.session.poll(now, &inbound);
        for (to, bytes) in &out.send {
            // Send failures are loss, which the protocol repairs.
            let _ = self.transport.send_to(*to, bytes);
        }
        for request in out.requests {
            self.carry_out(request, now, assets);
        }
        for event in out.events {
            self.note(event);
        }
    }

    /// Keeps what a notice tells (chat, the lobby, a refusal) for whoever reads this node.
    fn note(&mut self, event: Event) {
        match event {
            Event::Refused(reason) => {
                tracing::warn!(%reason, "refused by the host");
                self.error = Some(NodeError::Refused(reason))
            }
            Event::HostLeft => {
                tracing::warn!("the host left");
                self.error = Some(NodeError::HostLeft)
            }
            Event::HostLost { silent_ms } => {
                tracing::error!(silent_ms, "the host is lost");
                self.error = Some(match self.session.stats().cut_off {
                    Some((heard, members)) => NodeError::CutOff {
                        heard,
                        members,
                        silent_ms,
                    },
                    None => NodeError::HostLost { silent_ms },
                })
            }
            // The session's stats say it while it lasts (`SessionStats::cut_off`).
            Event::CutOff { .. } => {}
            Event::Chat { from, text } => {
                if self.chat.len() >= 100 {
                    self.chat.remove(0);
                }
                self.chat.push((from, text));
            }
            Event::Lobby {
                players,
                setup,
                race_type,
            } => {
                self.lobby = players;
                self.lobby_setup = Some((setup, race_type));
            }
        }
    }

    /// Carries out one of the session's requests, in order: one handler each.
    fn carry_out(&mut self, request: Request, now: u64, assets: &Assets) {
        match request {
            Request::StartRace {
                setup,
                slot,
                race,
                race_type,
                restart,
            } => {
                let built = assets
                    .setup_of(&setup)
                    .map_err(NodeError::Setup)
                    .and_then(|s| Ok((s.clone(), Sim::new(&s).map_err(NodeError::Sim)?)));
                match built {
                    Ok((s, sim)) => self.start_race(assets, (setup, s, sim), slot, (race, race_type, restart)),
                    Err(e) => self.error = Some(e),
                }
            }
            Request::SampleInput { tick } => self.sample_input(tick, now),
            Request::AdvanceTick {
                tick,
                inputs,
                report_hash,
                snapshot,
            } => self.advance(tick, &inputs, (report_hash, snapshot), now),
            Request::LoadSnapshot { tick, bytes } => self.load_snapshot(tick, &bytes),
            Request::StoreSnapshot { tick } => self.store_snapshot(tick),
        }
    }

    /// A race of the event starts (its description, setup and sim at tick 0): the
    /// championship goes on (or back, for a restart), a new recording, our slot.
    fn start_race(
        &mut self,
        assets: &Assets,
        (setup, s, sim): (SetupDesc, RaceSetup, Sim),
        slot: Option<u8>,
        (race, race_type, restart): (u16, RaceType, bool),
    ) {
        let before = self.championship_before.take().filter(|_| restart);
        if let Some(before) = before {
            // A restart: the abandoned race (even one that had ended) never counts.
            self.championship = Some(before);
        } else if race == 0 || self.championship.is_none() {
            self.championship = Some(Championship::new(race_type, s.cars.len() as u8));
        }
        self.championship_before = self.championship.clone();
        if restart {
            self.finished_recordings.retain(|(r, _)| r.wrapping_add(1) != race);
        }
        if self.recorder.is_some() {
            self.recorder = Some(Recorder::new(
                assets.race_fingerprint(&setup),
                setup.clone(),
                REPLAY_HASH_EVERY,
            ));
            self.recording_gap = None;
        }
        self.own_snapshots.clear();
        self.setup = Some(s);
        self.sim = Some(sim);
        self.slot = slot;
        self.race = race;
        self.bot = BotState::default();
    }

    /// Our own input for `tick`, sampled from the input source.
    fn sample_input(&mut self, Tick(tick): Tick, now: u64) {
        let input = match (self.slot, &self.input, self.sim.as_ref()) {
            (Some(slot), InputSource::Bot, Some(sim)) => sim.drive_bot(slot, &mut self.bot),
            (Some(slot), source, _) => source.input(slot, tick),
            (None, _, _) => PlayerInput::default(),
        };
        if let Some(probe) = self.latency_probe.as_mut() {
            probe.sampled.push_back((tick, now, input));
            while probe.sampled.len() > 600 {
                probe.sampled.pop_front();
            }
        }
        self.session.set_local_input(Tick(tick), input);
    }

    /// One confirmed frame stepped: latency probe, recording, the injected desync, the hashes
    /// and snapshots the session asked for, and at the race's end its replay and points.
    fn advance(&mut self, Tick(frame): Tick, inputs: &FrameInputs, (report_hash, snapshot): (bool, bool), now: u64) {
        if self.done() {
            return;
        }
        let Some(sim) = self.sim.as_mut() else { return };
        if sim.tick().0 != frame {
            self.error = Some(NodeError::FrameOutOfStep {
                frame,
                tick: sim.tick().0,
            });
            return;
        }
        let tick = sim.step(inputs).tick.0;
        if let (Some(probe), Some(slot)) = (self.latency_probe.as_mut(), self.slot) {
            // A frame that applies our own control of its tick puts it, and every earlier
            // control still waiting, on screen; one where the host held an older control
            // (ours came late) shows nothing new of ours.
            let own = probe.sampled.iter().find(|(t, _, _)| *t == frame).map(|e| e.2);
            if own.is_some_and(|i| i == inputs.get(slot)) {
                while let Some((_, at, _)) = probe.sampled.front().copied().filter(|e| e.0 <= frame) {
                    probe.stamps.push((at, now));
                    probe.sampled.pop_front();
                }
            }
        }
        if let Some(r) = self.recorder.as_mut().filter(|r| r.ticks() == frame) {
            r.record(inputs, sim);
        }
        if self.inject_desync_at == Some(tick) {
            self.inject_desync_at = None;
            self.desync_injected_at = Some(tick);
            sim.inject_desync();
        }
        self.session.report_tick_hash(Tick(tick), sim.tick_hash());
        if report_hash {
            self.session.report_hash(Tick(tick), sim.state_hash());
            // Keep our own state of recent hash ticks for forensics if the host's differs.
            if !self.session.is_host() {
                self.own_snapshots.push_back((tick, sim.snapshot()));
                while self.own_snapshots.len() > 8 {
                    self.own_snapshots.pop_front();
                }
            }
        }
        if snapshot {
            self.session.store_snapshot(Tick(tick), &sim.snapshot());
        }
        if sim.is_over() && self.recorded != Some(self.race) {
            self.recorded = Some(self.race);
            if let (Some(r), None) = (self.recorder.as_ref(), self.recording_gap) {
                if self.finished_recordings.len() >= MAX_KEPT_RECORDINGS {
                    self.finished_recordings.remove(0);
                }
                self.finished_recordings.push((self.race, r.finish()));
            }
            if let Some(c) = self.championship.as_mut() {
                let active = c.active();
                let order: Vec<u8> = sim
                    .standings()
                    .iter()
                    .map(|s| s.slot)
                    .filter(|s| active.contains(s))
                    .collect();
                c.record(&order);
            }
        }
    }

    /// The host's state replaces ours (a resync, a late join, a migration).
    fn load_snapshot(&mut self, Tick(tick): Tick, bytes: &[u8]) {
        let Some(setup) = self.setup.as_ref() else { return };
        // Our own sim of this race, if we have one, has the setup built already.
        let restored = match &self.sim {
            Some(sim) if sim.fingerprint() == setup.fingerprint() => sim.restore_like(bytes),
            _ => Sim::restore(setup, bytes),
        };
        match restored {
            Ok(sim) if sim.tick().0 == tick => {
                self.write_forensics(&sim, tick);
                // Ours may hold the diverged state (a resync) or another host's
                // (a migration): none may be served if this peer takes over.
                self.own_snapshots.clear();
                if let Some(r) = self.recorder.as_mut() {
                    if tick > r.ticks() {
                        self.recording_gap.get_or_insert(tick);
                    } else {
                        r.truncate(&sim);
                    }
                }
                self.sim = Some(sim);
            }
            Ok(sim) => {
                self.error = Some(NodeError::SnapshotTick {
                    tick,
                    holds: sim.tick().0,
                })
            }
            Err(e) => self.error = Some(NodeError::Snapshot(e)),
        }
    }

    /// A snapshot for the session to serve, of the tick the sim is at.
    fn store_snapshot(&mut self, tick: Tick) {
        if let Some(sim) = self.sim.as_ref().filter(|s| s.tick() == tick) {
            // A peer taking the host's place (the only request for a tick of our own
            // choosing) serves its compact snapshot of the latest canonical tick it
            // kept, a few kilobytes, rather than the whole state of this tick (about
            // 93 kB lz4 on the circuit): the frames since are the same confirmed ones
            // on every peer, and it sends them after the snapshot like any resync.
            let kept = self
                .own_snapshots
                .iter()
                .rev()
                .find(|(t, bytes)| *t <= tick.0 && snapshot::is_compact(bytes));
            match kept {
                Some((t, bytes)) => self.session.store_snapshot(Tick(*t), bytes),
                None => self.session.store_snapshot(tick, &sim.snapshot()),
            }
        }
    }

    /// The setup of the race being run.
    pub fn setup(&self) -> Option<&RaceSetup> {
        self.setup.as_ref()
    }

    /// The race the host described in its last lobby message (peers), with its race type.
    pub fn lobby_setup(&self) -> Option<&(SetupDesc, RaceType)> {
        self.lobby_setup.as_ref()
    }

    /// This peer's slot in the race being run (None: watching).
    pub fn slot(&self) -> Option<u8> {
        self.slot
    }

    /// The race of the event this peer's sim is running (0 first).
    pub fn race(&self) -> u16 {
        self.race
    }

    /// After a desync, when the host's state of the mismatching tick arrives: diffs it against
    /// ours of that tick and writes the report.
    fn write_forensics(&mut self, host: &Sim, tick: u32) {
        let Some(dir) = self.forensics_dir.clone() else { return };
        if self.session.repair_tick() != Some(tick) {
            return;
        }
        let Some((_, ours)) = self.own_snapshots.iter().find(|(t, _)| *t == tick) else {
            return;
        };
        let (Some(setup), true) = (
            self.setup.as_ref(),
            !self
                .reports
                .iter()
                .any(|p| p.to_string_lossy().contains(&format!("-t{tick}-"))),
        ) else {
            return;
        };
        let Ok(mine) = Sim::restore(setup, ours) else { return };
        let report = compare(host, &mine);
        let stem = format!("lockrace-desync-r{}-t{tick}-{}", self.race, std::process::id());
        let json = dir.join(format!("{stem}.json"));
        let text = dir.join(format!("{stem}.txt"));
        let written = serde_json::to_vec_pretty(&report)
            .map_err(std::io::Error::other)
            .and_then(|b| std::fs::write(&json, b))
            .and_then(|_| std::fs::write(&text, report.summary()));
        match written {
            Ok(()) => {
                tracing::warn!(tick, report = %json.display(), "desync report written");
                self.reports.push(json)
            }
            Err(e) => self.error = Some(NodeError::Report { path: json, error: e }),
        }
    }

    /// Whether the event (all its races) is over for this peer.
    pub fn event_over(&self) -> bool {
        let cut_short = self
            .end_tick
            .is_some_and(|e| self.sim.as_ref().is_some_and(|s| s.tick().0 >= e));
        self.done() && (cut_short || self.championship.as_ref().is_none_or(|c| !c.next_race_allowed()))
    }

    /// Slots knocked out so far, as a mask.
    #[doc(hidden)]
    pub fn eliminated_mask(&self) -> u64 {
        self.championship.as_ref().map_or(0, eliminated_mask_of)
    }

    /// This peer's result.
    pub fn result(&self) -> PeerResult {
        let sim = self.sim.as_ref();
        PeerResult {
            final_tick: sim.map_or(0, |s| s.tick().0),
            final_hash: sim.map_or_else(|| "-".into(), |s| hex(s.state_hash())),
            finished: sim.is_some_and(|s| s.is_over()),
            standings: sim.map(|s| s.standings()).unwrap_or_default(),
            race: self.race,
            spectating: self.spectating(),
            championship: self.championship.clone(),
            desync_reports: self.reports.iter().map(|p| p.display().to_string()).collect(),
            desync_injected_at: self.desync_injected_at,
            stats: self.session.stats().clone(),
            error: self.error.as_ref().map(ToString::to_string),
        }
    }
}

/// The slots a championship has knocked out, as a mask.
fn eliminated_mask_of(c: &Championship) -> u64 {
    c.eliminated
        .iter()
        .enumerate()
        .filter(|(_, e)| **e)
        .fold(0, |m, (i, _)| m | 1 << i)
}

/// How many ended races' replays a node keeps.
const MAX_KEPT_RECORDINGS: usize = 64;

/// A peer's end-of-race summary.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PeerResult {
    /// Tick its sim ended at.
    pub final_tick: u32,
    /// Hash of that tick.
    pub final_hash: String,
    /// Whether every car finished.
    pub finished: bool,
    /// Final standings (of the last race).
    pub standings: Vec<Standing>,
    /// Number of the last race of the event (0 first).
    pub race: u16,
    /// This peer watched that race without a car of its own (see [`Node::spectating`]).
    pub spectating: bool,
    /// Points and eliminations over the event's races.
    pub championship: Option<Championship>,
    /// Desync reports this peer wrote.
    pub desync_reports: Vec<String>,
    /// Test aid: the tick at which this peer perturbed its own state (`--inject-desync`), if it
    /// simulated that tick (a peer that jumps past it by a snapshot never does).
    pub desync_injected_at: Option<u32>,
    /// Protocol counters.
    #[serde(flatten)]
    pub stats: SessionStats,
    /// Failure, if any.
    pub error: Option<String>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn live_input_is_what_the_wire_would_carry() {
        let live = LiveInput::default();
        let input = PlayerInput {
            steer: -90,
            throttle: 200,
            brake: 3,
            buttons: crate::sim::input::BUTTON_HANDBRAKE,
        };
        live.set(input);
        assert_eq!(live.get(), input);
        live.set(PlayerInput { steer: -128, ..input });
        assert_eq!(live.get().steer, -127, "clamped as the codec clamps");
        live.set(PlayerInput { buttons: 0xff, ..input });
        assert_eq!(live.get(), PlayerInput::default(), "reserved buttons are refused");
    }
}
