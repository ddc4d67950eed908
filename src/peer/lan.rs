//! `lockrace host`, `join`, `demo` and `local`: lockstep races with the wall clock, over UDP or
//! shared memory. The host waits for the expected players, starts, and keeps serving until every
//! peer has the last frame; a joiner races until the end and reports. `demo` (loopback UDP) and
//! `local` (shared memory) run a host and joiners as separate processes of this binary and check
//! that they agree.
//! May import: peer::{node, driver, plan, error}, net, transport, assets, sim, std::{net, process, time}.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use serde::Serialize;

use crate::assets::Assets;
use crate::net::session::{Session, SessionConfig};
use crate::peer::driver::{drive, Driver, Happening};
use crate::peer::error::LanError;
use crate::peer::node::{InputSource, Node, PeerResult};
use crate::peer::plan::HostPlan;
use crate::sim::time::Tick;
use crate::transport::udp::UdpTransport;
use crate::transport::Transport;

/// Default UDP port of a host.
pub const DEFAULT_PORT: u16 = 7777;

/// Which transport a peer uses, and where.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Link {
    /// UDP, bound to this address.
    Udp(SocketAddr),
    /// Shared memory: this endpoint of this run (the host is endpoint 1).
    Shm {
        /// Run id (names the iceoryx2 services).
        run: String,
        /// Endpoint number.
        endpoint: u16,
    },
}

/// The shared-memory endpoint a host uses.
pub const SHM_HOST_ENDPOINT: u16 = 1;

impl Link {
    /// Opens the transport.
    pub fn open(&self) -> Result<Box<dyn Transport>, LanError> {
        match self {
            Link::Udp(bind) => Ok(Box::new(UdpTransport::bind(*bind)?)),
            #[cfg(feature = "shm")]
            Link::Shm { run, endpoint } => Ok(Box::new(crate::transport::shm::ShmTransport::open(run, *endpoint)?)),
            #[cfg(not(feature = "shm"))]
            Link::Shm { .. } => Err(LanError::NoShm),
        }
    }

    /// The address of the host of a shared-memory run.
    pub fn shm_host() -> SocketAddr {
        crate::transport::shm_endpoint_addr(SHM_HOST_ENDPOINT)
    }
}

/// How `demo`/`local` connect their processes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[doc(hidden)]
pub enum DemoTransport {
    /// Loopback UDP.
    Udp,
    /// Shared memory (iceoryx2), one run id per call.
    Shm,
}

/// `lockrace host` settings: the plan of the race, and what only a command-line host has.
#[derive(Clone, Debug)]
pub struct HostConfig {
    /// Transport and address.
    pub link: Link,
    /// A folder of one's own cars and tracks next to the embedded set.
    pub assets: Option<PathBuf>,
    /// The race and how it is hosted.
    pub plan: HostPlan,
    /// Test aid: perturb the host's own state once at this tick.
    pub inject_desync: Option<u32>,
    /// Give up after this long (s).
    pub max_seconds: u64,
    /// Write a replay of each race here (see [`numbered`]).
    pub record: Option<PathBuf>,
}

/// `lockrace join` settings.
#[derive(Clone, Debug)]
pub struct JoinConfig {
    /// The host.
    pub host: SocketAddr,
    /// A folder of one's own cars and tracks next to the embedded set (the host's set).
    pub assets: Option<PathBuf>,
    /// Our transport (None: UDP on any local port).
    pub link: Option<Link>,
    /// Nick.
    pub nick: String,
    /// Car wanted.
    pub car: String,
    /// Watch only.
    pub spectate: bool,
    /// The peer's own car is driven by the bot.
    pub bot: bool,
    /// Test aid: perturb this peer's state once at this tick.
    pub inject_desync: Option<u32>,
    /// Give up after this long (s).
    pub max_seconds: u64,
    /// Write a replay of each race here (see [`numbered`]).
    pub record: Option<PathBuf>,
    /// Write desync reports here (default: the temporary directory).
    pub forensics_dir: Option<PathBuf>,
    /// The host's join code.
    pub code: Option<String>,
    /// Rejoin ticket: read at the start (to take the slot back after a restart), written once
    /// welcomed, removed at the end.
    pub ticket: Option<PathBuf>,
    /// Take part in electing a new host if the host disappears.
    pub migrate: bool,
    /// The host (or a peer) silent this long is gone (ms).
    pub timeout_ms: u64,
}

impl HostConfig {
    /// A host on `link` with `lockrace host`'s defaults (see [`HostPlan`]'s), giving up after
    /// 30 minutes.
    pub fn new(link: Link) -> HostConfig {
        HostConfig {
            link,
            assets: None,
            plan: HostPlan::default(),
            inject_desync: None,
            max_seconds: 1800,
            record: None,
        }
    }
}

impl JoinConfig {
    /// A joiner of the host at `host` with `lockrace join`'s defaults: UDP on any local port,
    /// nick "player", the hatch, driving (not spectating), taking part in host migration.
    pub fn new(host: SocketAddr) -> JoinConfig {
        JoinConfig {
            host,
            assets: None,
            link: None,
            nick: "player".into(),
            car: "hatch".into(),
            spectate: false,
            bot: false,
            inject_desync: None,
            max_seconds: 1800,
            record: None,
            forensics_dir: None,
            code: None,
            ticket: None,
            migrate: true,
            timeout_ms: 3000,
        }
    }
}

/// What a rejoin ticket file holds.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
#[doc(hidden)]
pub struct Ticket {
    /// The host address the player was told to join (what `join ADDR` must name to use it).
    pub joined: SocketAddr,
    /// The host now: `joined`, or the peer that took its place after a migration.
    pub host: SocketAddr,
    /// The slot.
    pub slot: u8,
    /// Its token.
    pub token: u64,
}

/// Largest ticket file read.
const MAX_TICKET: u64 = 4096;

/// Reads a ticket for the race joined at `host` from `path`: none if the file is missing or for
/// another race; an error if it exists but cannot be read or parsed.
#[doc(hidden)]
pub fn read_ticket(path: &std::path::Path, host: SocketAddr) -> Result<Option<Ticket>, LanError> {
    let meta = match std::fs::metadata(path) {
        Ok(m) => m,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => {
            return Err(LanError::Ticket {
                path: path.to_path_buf(),
                problem: e.to_string(),
            })
        }
    };
    if meta.len() > MAX_TICKET {
        return Err(LanError::Ticket {
            path: path.to_path_buf(),
            problem: format!("{} bytes is not a rejoin ticket (at most {MAX_TICKET})", meta.len()),
        });
    }
    let problem = |problem: String| LanError::Ticket {
        path: path.to_path_buf(),
        problem,
    };
    let text = std::fs::read_to_string(path).map_err(|e| problem(e.to_string()))?;
    let ticket: Ticket = serde_json::from_str(&text).map_err(|e| problem(format!("not a rejoin ticket: {e}")))?;
    Ok((ticket.joined == host).then_some(ticket))
}

/// The end of a host's or joiner's run: an error if the event did not end in time, else the
/// replay (if asked for) is written and the summary returned.
fn finish<T: Transport>(
    node: &Node<T>,
    role: &'static str,
    max_seconds: u64,
    record: &Option<PathBuf>,
    progress: &mut dyn FnMut(&str),
) -> Result<LanSummary, LanError> {
    if !node.event_over() {
        return Err(LanError::Unfinished { seconds: max_seconds });
    }
    write_recording(node, record, progress)?;
    Ok(LanSummary {
        role,
        result: node.result(),
    })
}

fn write_recording<T: Transport>(
    node: &Node<T>,
    path: &Option<PathBuf>,
    progress: &mut dyn FnMut(&str),
) -> Result<(), LanError> {
    if let (Some(path), Some(tick)) = (path, node.recording_gap()) {
        progress(&format!(
            "replay not written to {}: this peer joined the race at tick {tick}, and a replay needs every input from tick 0",
            path.display()
        ));
    }
    if let Some(path) = path {
        // Every race of the event that ended, then the one cut short (an end tick), if any.
        let finished = node.finished_recordings();
        let mut files: Vec<&[u8]> = finished.iter().map(|(_, b)| b.as_slice()).collect();
        let current = node.recording();
        if finished.last().is_none_or(|(r, _)| *r != node.race()) {
            files.extend(current.as_deref());
        }
        for (k, bytes) in files.iter().enumerate() {
            let target = numbered(path, k + 1);
            std::fs::write(&target, bytes).map_err(|source| LanError::Write {
                path: target.clone(),
                what: "replay",
                error: source,
            })?;
            progress(&format!("replay written to {}", target.display()));
        }
    }
    for report in &node.reports {
        progress(&format!("desync report written to {}", report.display()));
    }
    Ok(())
}

/// Where the `n`th race's replay of `--record FILE` goes: FILE itself for the first, then
/// `FILE-2.lrr` (the stem numbered, the extension kept) and so on.
#[doc(hidden)]
pub fn numbered(path: &Path, n: usize) -> PathBuf {
    if n <= 1 {
        return path.to_path_buf();
    }
    let stem = path
        .file_stem()
        .map_or_else(|| "replay".into(), |s| s.to_string_lossy().into_owned());
    let name = match path.extension() {
        Some(ext) => format!("{stem}-{n}.{}", ext.to_string_lossy()),
        None => format!("{stem}-{n}"),
    };
    path.with_file_name(name)
}

/// What `host`/`join --json` print at the end.
#[derive(Clone, Debug, Serialize)]
pub struct LanSummary {
    /// "host" or "peer".
    pub role: &'static str,
    /// The peer's result.
    #[serde(flatten)]
    pub result: PeerResult,
}

fn session_id() -> u32 {
    // Random per session so stray packets of an earlier session on the same port are dropped.
    fastrand::u32(1..)
}

/// Hosts a race and returns the host's summary once every peer has the last frame.
pub fn run_host(config: &HostConfig, progress: &mut dyn FnMut(&str)) -> Result<LanSummary, LanError> {
    let plan = &config.plan;
    let assets = Assets::with_folder(config.assets.as_deref())?;
    let setup = plan.setup(&assets)?;
    let session = plan.session(plan.session_config(&assets, session_id()), setup);
    let transport = config.link.open()?;
    progress(&format!(
        "hosting on {} ({} players expected)",
        transport.local_addr(),
        plan.players
    ));
    if let Some(code) = &plan.code {
        progress(&format!("join code: {code}"));
    }
    let mut driver = Driver::host(plan);
    if let Link::Udp(bind) = &config.link {
        match driver.with_discovery(plan, *bind) {
            Some(Ok(port)) => progress(&format!("discoverable on UDP port {port}")),
            Some(Err(e)) => progress(&format!("not discoverable: {e}")),
            None => {}
        }
    }
    let source = if plan.autopilot {
        InputSource::Bot
    } else {
        InputSource::Neutral
    };
    let mut node = Node::new(session, transport, source)
        .with_injected_desync(config.inject_desync)
        .with_recording(config.record.is_some());
    let mut last_report = 0u32;
    drive(
        &mut node,
        &assets,
        &mut driver,
        config.max_seconds,
        |node, _, happened| {
            // The tick first: a next race's sim starts only at the next pump.
            if let Some(t) = node
                .sim
                .as_ref()
                .map(|s| s.tick().0)
                .filter(|t| *t >= last_report + 600)
            {
                last_report = t;
                let (seconds, peers) = (Tick(t).seconds(), node.session.connected_peers());
                progress(&format!("tick {t} ({seconds:.0} s), {peers} peers connected"));
            }
            for h in happened {
                if matches!(h, Happening::NextRace { .. } | Happening::Restarted { .. }) {
                    last_report = 0;
                }
                for line in progress_lines(h) {
                    progress(&line);
                }
            }
            Ok(())
        },
    )?;
    finish(&node, "host", config.max_seconds, &config.record, progress)
}

/// What a host or joiner says of a [`Happening`], a line each.
fn progress_lines(happening: &Happening) -> Vec<String> {
    match happening {
        Happening::Started => vec!["all players in: race started".into()],
        Happening::Restarted { tick } => vec![format!("race restarted at tick {tick}")],
        Happening::NextRace { result, race } => {
            let over = result.championship.as_ref().map(|c| {
                let race = result.race + 1;
                format!(
                    "race {race} over; points {:?}, knocked out {:?}",
                    c.points, c.eliminated
                )
            });
            over.into_iter().chain([format!("race {} started", race + 1)]).collect()
        }
        Happening::TookOver { tick } => vec![format!("the host is gone: this peer hosts the race from tick {tick}")],
        Happening::Following { host, tick } => {
            let host = host.map_or_else(|| "?".into(), |a| a.to_string());
            vec![format!("the host is gone: following {host} from tick {tick}")]
        }
        Happening::Finished => Vec::new(),
        Happening::Welcomed { slot: Some(slot) } => vec![format!("in the lobby: slot {slot}")],
        Happening::Welcomed { slot: None } => vec!["in the lobby: watching".into()],
        Happening::RaceRunning => vec!["the race is running".into()],
    }
}

/// Joins a race and returns this peer's summary at its end. If the host disappears and this
/// peer is elected in its place, it serves the others until they have the last frame.
pub fn run_join(config: &JoinConfig, progress: &mut dyn FnMut(&str)) -> Result<LanSummary, LanError> {
    let assets = Assets::with_folder(config.assets.as_deref())?;
    let session_config = SessionConfig {
        assets: assets.fingerprint(),
        join_code: config.code.clone(),
        migrate: config.migrate,
        timeout_ms: config.timeout_ms,
        ..SessionConfig::default()
    };
    let ticket = match &config.ticket {
        Some(path) => read_ticket(path, config.host)?,
        None => None,
    };
    let bind: SocketAddr = if config.host.is_ipv4() { "0.0.0.0:0" } else { "[::]:0" }
        .parse()
        .expect("literal address");
    let transport = config.link.clone().unwrap_or(Link::Udp(bind)).open()?;
    let source = if config.bot {
        InputSource::Bot
    } else {
        InputSource::Neutral
    };
    // After a migration the ticket names the new host.
    let host = ticket.as_ref().map_or(config.host, |t| t.host);
    let session = Session::rejoin(
        session_config,
        host,
        &config.nick,
        &config.car,
        config.spectate,
        ticket.as_ref().map(|t| (t.slot, t.token)),
    );
    let mut node = Node::new(session, transport, source)
        .with_injected_desync(config.inject_desync)
        .with_recording(config.record.is_some())
        // `join` writes its desync reports where asked, else into the temporary directory.
        .with_forensics_dir(Some(config.forensics_dir.clone().unwrap_or_else(std::env::temp_dir)));
    match &ticket {
        Some(t) => progress(&format!("rejoining {} for slot {}", t.host, t.slot)),
        None => progress(&format!("joining {}", config.host)),
    }
    let mut ticket_written: Option<SocketAddr> = None;
    let mut driver = Driver::joiner();
    let start = Instant::now();
    drive(
        &mut node,
        &assets,
        &mut driver,
        config.max_seconds,
        |node, _, happened| {
            let silent = node.session.stats().packets_received == 0;
            if node.sim.is_none() && silent && start.elapsed() > Duration::from_secs(10) {
                return Err(LanError::NoAnswer { host: config.host });
            }
            if let Some(path) = &config.ticket {
                write_ticket(node, path, config.host, &mut ticket_written)?;
            }
            for line in happened.iter().flat_map(progress_lines) {
                progress(&line);
            }
            Ok(())
        },
    )?;
    let summary = finish(&node, "peer", config.max_seconds, &config.record, progress)?;
    if let Some(path) = config.ticket.as_ref().filter(|_| ticket_written.is_some()) {
        let _ = std::fs::remove_file(path);
    }
    Ok(summary)
}

/// The rejoin ticket, written once welcomed and again when a migration moves the host
/// (`written`: the host it names on disk now).
fn write_ticket<T: Transport>(
    node: &Node<T>,
    path: &Path,
    joined: SocketAddr,
    written: &mut Option<SocketAddr>,
) -> Result<(), LanError> {
    let (Some((slot, token)), Some(host)) = (node.session.ticket(), node.session.host_addr()) else {
        return Ok(());
    };
    if *written == Some(host) {
        return Ok(());
    }
    let ticket = Ticket {
        joined,
        host,
        slot,
        token,
    };
    let bytes = serde_json::to_string(&ticket).unwrap_or_default();
    write_private(path, bytes.as_bytes()).map_err(|source| LanError::Write {
        path: path.to_path_buf(),
        what: "rejoin ticket",
        error: source,
    })?;
    *written = Some(host);
    Ok(())
}

/// One demo process's outcome.
#[derive(Clone, Debug)]
#[doc(hidden)]
pub struct DemoPeer {
    /// Its `--json` summary.
    pub summary: serde_json::Value,
}

/// A run id no other run on this machine uses at the same time (process id and clock).
pub fn fresh_run_id() -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos());
    format!("r{}-{:x}", std::process::id(), nanos & 0xffff_ffff_ffff)
}

/// A demo's files: the host's recording, and one's own cars and tracks for every process.
#[derive(Clone, Copy, Debug, Default)]
#[doc(hidden)]
pub struct DemoFiles<'a> {
    /// The host's replay file.
    pub record: Option<&'a PathBuf>,
    /// One's own cars and tracks.
    pub assets: Option<&'a Path>,
}

/// Runs a host and `peers - 1` joiners as processes of `exe`, bots driving, over loopback UDP
/// or shared memory (a fresh run id, so parallel runs never cross).
#[doc(hidden)]
pub fn run_demo(
    exe: &PathBuf,
    peers: u8,
    track: &str,
    laps: u8,
    files: DemoFiles<'_>,
    transport: DemoTransport,
    progress: &mut dyn FnMut(&str),
) -> Result<Vec<DemoPeer>, LanError> {
    let most = if transport == DemoTransport::Shm { 16 } else { 8 };
    if !(1..=most).contains(&peers) {
        return Err(LanError::Peers { most, got: peers });
    }
    let run = fresh_run_id();
    let port = match transport {
        DemoTransport::Udp => {
            let probe_error = |source| LanError::Process {
                what: "cannot find a free loopback port".into(),
                error: source,
            };
            let probe = std::net::UdpSocket::bind("127.0.0.1:0").map_err(probe_error)?;
            probe.local_addr().map_err(probe_error)?.port()
        }
        DemoTransport::Shm => 0,
    };
    let own: Vec<&std::ffi::OsStr> = files
        .assets
        .map_or(vec![], |d| vec!["--assets".as_ref(), d.as_os_str()]);
    let spawn = |args: Vec<String>| {
        Command::new(exe)
            .args(&own)
            .args(&args)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .map_err(|source| LanError::Process {
                what: format!("cannot start {}", exe.display()),
                error: source,
            })
    };
    let host_link: Vec<String> = match transport {
        DemoTransport::Udp => vec!["--bind".into(), "127.0.0.1".into(), "--port".into(), port.to_string()],
        DemoTransport::Shm => vec!["--shm".into(), run.clone()],
    };
    let mut host_args: Vec<String> = vec!["host".into()];
    host_args.extend(host_link);
    host_args.extend::<Vec<String>>(vec![
        "--track".into(),
        track.into(),
        "--laps".into(),
        laps.to_string(),
        "--expect-players".into(),
        peers.to_string(),
        "--bot".into(),
        "--headless".into(),
        "--json".into(),
    ]);
    if let Some(path) = files.record {
        host_args.push("--record".into());
        host_args.push(path.display().to_string());
    }
    let mut children = vec![spawn(host_args)?];
    match transport {
        DemoTransport::Udp => progress(&format!("host started on 127.0.0.1:{port}")),
        DemoTransport::Shm => progress(&format!("host started on shared memory, run {run}")),
    }
    std::thread::sleep(Duration::from_millis(300));
    for i in 1..peers {
        let link: Vec<String> = match transport {
            DemoTransport::Udp => vec![format!("127.0.0.1:{port}")],
            DemoTransport::Shm => vec![
                "--shm".into(),
                run.clone(),
                "--shm-endpoint".into(),
                (SHM_HOST_ENDPOINT + i as u16).to_string(),
            ],
        };
        let mut args: Vec<String> = vec!["join".into()];
        args.extend(link);
        children.push(spawn(
            [
                args,
                vec![
                    "--nick".into(),
                    format!("bot{i}"),
                    "--car".into(),
                    ["coupe", "hatch"][i as usize % 2].into(),
                    "--bot".into(),
                    "--headless".into(),
                    "--json".into(),
                ],
            ]
            .concat(),
        )?);
    }
    progress(&format!("{} joiners started; racing", peers - 1));
    let mut out = Vec::new();
    for (i, child) in children.into_iter().enumerate() {
        let output = child.wait_with_output().map_err(|source| LanError::Process {
            what: format!("cannot read process {i}"),
            error: source,
        })?;
        let text = String::from_utf8_lossy(&output.stdout);
        let last = text.lines().last().unwrap_or_default();
        let summary: serde_json::Value = serde_json::from_str(last).map_err(|_| LanError::NoSummary {
            index: i,
            status: output.status.to_string(),
        })?;
        out.push(DemoPeer { summary });
    }
    Ok(out)
}

/// Writes a file only its owner can read (the rejoin ticket holds the slot's secret token):
/// created with mode 0600 on Unix, and narrowed to it if it already existed.
fn write_private(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let mut options = std::fs::OpenOptions::new();
    options.write(true).create(true).truncate(true);
    #[cfg(unix)]
    {
        use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
        options.mode(0o600);
        let mut file = options.open(path)?;
        file.set_permissions(std::fs::Permissions::from_mode(0o600))?;
        file.write_all(bytes)
    }
    #[cfg(not(unix))]
    {
        options.open(path)?.write_all(bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    #[cfg(unix)]
    fn regression_the_rejoin_ticket_is_readable_by_its_owner_only() {
        use std::os::unix::fs::PermissionsExt;
        let path = std::env::temp_dir().join(format!("lockrace-ticket-test-{}", std::process::id()));
        // An existing, world-readable file is narrowed too.
        std::fs::write(&path, b"old").unwrap();
        std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o644)).unwrap();
        write_private(&path, b"{\"slot\":1}").unwrap();
        let mode = std::fs::metadata(&path).unwrap().permissions().mode();
        assert_eq!(std::fs::read(&path).unwrap(), b"{\"slot\":1}");
        std::fs::remove_file(&path).unwrap();
        assert_eq!(mode & 0o077, 0, "mode {mode:o}");
    }
}
