//! Command-line definitions (clap) only: the flags, their defaults and the ranges clap checks.
//! `config` turns them into validated configurations with typed errors.
//! May import: clap, cli::config, peer::lan (defaults), net::{discovery, session} (defaults).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use crate::net::session::{DEFAULT_DEEP_HASH_EVERY, MAX_DEEP_HASH_EVERY};

pub mod config;
pub use config::ConfigError;

/// lockrace: a deterministic lockstep peer-to-peer racing engine.
#[derive(Debug, Parser)]
#[command(name = "lockrace", version, about, long_about = None)]
pub struct Cli {
    /// What to do (none: open the game window, as `play`).
    #[command(subcommand)]
    pub command: Option<Command>,
    /// Write the log (stderr; `RUST_LOG` filters it, warnings by default) as JSON lines.
    #[arg(long, global = true)]
    pub log_json: bool,
    /// A folder of one's own cars and tracks (DIR/cars/*.ron, DIR/tracks/*.ron) next to the
    /// embedded set, for every command (peers must have the same files to race together).
    #[arg(long, global = true, value_name = "DIR")]
    pub assets: Option<PathBuf>,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Open the game window: menus, host or join a LAN game, race against bots (needs the
    /// `render` feature, a display and any graphics adapter, software Vulkan included).
    Play(PlayArgs),
    /// Run a headless race and print hashes and standings.
    Sim(SimArgs),
    /// Host a lockstep race over UDP (this peer also plays).
    Host(HostArgs),
    /// Join a hosted race.
    Join(JoinArgs),
    /// List the games hosted on the LAN (UDP broadcast discovery).
    Lan(LanArgs),
    /// Render a bot race at a tick offscreen into a PNG (needs the `render` feature and any
    /// graphics adapter, software Vulkan included).
    Render(RenderArgs),
    /// Render a bot race's sound offline into a 48 kHz stereo WAV, as the game would play it
    /// with the ears on the chase camera (needs the `audio` feature).
    RenderAudio(RenderAudioArgs),
    /// A complete LAN race on this machine: a host and joiners as processes over loopback UDP.
    Demo(DemoArgs),
    /// Many instances on one machine: a host and joiners as processes racing over shared memory
    /// (iceoryx2); exits 1 if any final hash differs.
    Local(LocalArgs),
    /// Replays: verify one by re-simulating it, or print its header.
    #[command(subcommand)]
    Replay(ReplayCommand),
    /// Determinism self-check: roll back and re-simulate every tick, and compare with a second simulation.
    Synctest(SyncTestArgs),
    /// Benchmarks.
    #[command(subcommand)]
    Bench(BenchCommand),
    /// Tracks of one's own: check a track file as the game reads it.
    #[command(subcommand)]
    Track(TrackCommand),
    /// Cars of one's own: check a car file as the game reads it.
    #[command(subcommand)]
    Car(CarCommand),
}

/// `lockrace track ...`.
#[derive(Debug, Subcommand)]
pub enum TrackCommand {
    /// Read, generate and validate a track file (errors name the field and the problem), then
    /// print its length, bends, gates and grid and a bot's best lap; exit 2 on an error.
    Check {
        /// The track file (RON).
        file: PathBuf,
        /// The car the bot drives.
        #[arg(long, default_value = "coupe")]
        car: String,
        /// Laps the bot drives (a stage is driven once).
        #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(1..=10))]
        laps: u8,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

/// `lockrace car ...`.
#[derive(Debug, Subcommand)]
pub enum CarCommand {
    /// Read and validate a car file (errors name the field and the problem), then print its
    /// mass, driven wheels and a bot's best lap; exit 2 on an error.
    Check {
        /// The car file (RON).
        file: PathBuf,
        /// The track the bot laps.
        #[arg(long, default_value = "circuit")]
        track: String,
        /// Laps the bot drives.
        #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(1..=10))]
        laps: u8,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Read and validate a car model (glTF 2.0: `.glb`, or `.gltf` with embedded buffers) as
    /// the renderer would, then print its parts, triangles and size; exit 2 on an error. A model
    /// named after a car (`coupe.glb`) in `DIR/cars/` replaces that car's with `--assets DIR`.
    Model {
        /// The model file.
        file: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

/// `lockrace replay ...`.
#[derive(Debug, Subcommand)]
pub enum ReplayCommand {
    /// Re-simulate a replay and check every recorded hash; exit 1 on a divergence.
    Verify {
        /// The replay file.
        file: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Print a replay's header.
    Info {
        /// The replay file.
        file: PathBuf,
    },
    /// Re-simulate a replay to a tick and print the state hash there (the same as `lockrace
    /// sim` prints for that race at that tick).
    Hash {
        /// The replay file.
        file: PathBuf,
        /// The tick (0 up to the replay's last).
        #[arg(long)]
        tick: u32,
        /// Print JSON: {"tick":T,"hash":"<16 hex>"} as `sim --json` does.
        #[arg(long)]
        json: bool,
    },
}

/// `lockrace synctest` flags.
#[derive(Debug, Args)]
pub struct SyncTestArgs {
    /// Track.
    #[arg(long, default_value = "circuit")]
    pub track: String,
    /// Cars (slot 0 scripted, the rest bots).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u8).range(1..=16))]
    pub cars: u8,
    /// Ticks to run.
    #[arg(long, default_value_t = 1200, value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub ticks: u32,
    /// Roll back this many ticks at every tick.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=600))]
    pub rollback: u32,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// `lockrace host` flags.
#[derive(Debug, Args)]
pub struct HostArgs {
    /// UDP port.
    #[arg(long, default_value_t = crate::peer::lan::DEFAULT_PORT)]
    pub port: u16,
    /// Address to listen on.
    #[arg(long, default_value = "0.0.0.0")]
    pub bind: std::net::IpAddr,
    /// Host over shared memory instead of UDP, in the run with this id (letters, digits, '-',
    /// '_'); joiners use `join --shm ID --shm-endpoint N`.
    #[arg(long, value_name = "RUN_ID", conflicts_with_all = ["port", "bind"])]
    pub shm: Option<String>,
    /// Track.
    #[arg(long, default_value = "circuit")]
    pub track: String,
    /// Laps (default: the track's).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=100))]
    pub laps: Option<u8>,
    /// Start-light countdown before GO, in seconds (0: start at once). Going before GO without
    /// the brake held is a jump start, held back 3 s.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(0..=10))]
    pub countdown: u8,
    /// Bot cars besides the players.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u8).range(0..=15))]
    pub bots: u8,
    /// Players to wait for, the host included; the race starts when they are in.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u8).range(1..=16))]
    pub expect_players: u8,
    /// Single race, tournament (points over `--races` races) or knock-out (last car out each race).
    #[arg(long, value_enum, default_value_t = RaceTypeArg::Single)]
    pub race_type: RaceTypeArg,
    /// Races of a tournament.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(1..=20))]
    pub races: u8,
    /// The host's deep-hash interval (ticks): the full state hash every this many ticks.
    #[arg(long = "hash-every", default_value_t = DEFAULT_DEEP_HASH_EVERY,
          value_parser = clap::value_parser!(u16).range(1..=MAX_DEEP_HASH_EVERY as i64))]
    pub deep_hash_every: u16,
    /// Fixed input delay in ticks (default: each peer adapts to its round trip).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=30))]
    pub input_delay: Option<u8>,
    /// The host's car.
    #[arg(long, default_value = "coupe")]
    pub car: String,
    /// Run without a window (the command always does; `lockrace play` races in one): no note.
    #[arg(long)]
    pub headless: bool,
    /// The host's own car is driven by the bot, its input sent like a human's.
    #[arg(long)]
    pub bot: bool,
    /// Test aid: at this tick perturb this peer's own state once (exercises desync repair).
    #[arg(long)]
    pub inject_desync: Option<u32>,
    /// Give up after this many seconds (at most two hours: the protocol's last tick).
    #[arg(long, default_value_t = 1800, value_parser = clap::value_parser!(u64).range(1..=7200))]
    pub max_seconds: u64,
    /// Record a replay of each race: the first into this file, later ones (a tournament, a
    /// knock-out) beside it as FILE-2.lrr, FILE-3.lrr, ...
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Restart the first race once it reaches this tick (the admin's RESTART, for scripted
    /// hosts): every peer drops it and starts it again from tick 0, its result void.
    #[arg(long, value_name = "TICK", value_parser = clap::value_parser!(u32).range(1..=432_000))]
    pub restart_at: Option<u32>,
    /// Refuse this joiner for the whole session, and remove it if it is already in: a nick, an
    /// IP address (IPv6: its /64) or `slot:N`. Repeat for more (at most 64).
    #[arg(long, value_name = "NICK|IP|slot:N")]
    pub kick: Vec<String>,
    /// Require a join code: `--code` alone makes one up and prints it, `--code WORD` uses WORD
    /// (6-64 letters or digits; case, spaces and dashes do not matter). Every packet is then
    /// encrypted and authenticated.
    #[arg(long, num_args = 0..=1, default_missing_value = "", value_name = "CODE")]
    pub code: Option<String>,
    /// A dropped player's car while it may come back: parked (brakes on) or held (last input).
    #[arg(long, value_enum, default_value_t = AwayArg::Park)]
    pub away: AwayArg,
    /// How long a dropped player may come back and take its car again (seconds).
    #[arg(long, default_value_t = 60, value_parser = clap::value_parser!(u64).range(1..=3600))]
    pub grace: u64,
    /// A joiner silent this long is dropped (milliseconds).
    #[arg(long, default_value_t = 3000, value_parser = clap::value_parser!(u64).range(500..=60_000))]
    pub timeout_ms: u64,
    /// Answer LAN discovery on this UDP port.
    #[arg(long, default_value_t = crate::net::discovery::DISCOVERY_PORT)]
    pub discovery_port: u16,
    /// Do not answer LAN discovery (nor announce).
    #[arg(long)]
    pub no_discovery: bool,
    /// The host's nick, shown in discovery (1-16 printable characters).
    #[arg(long, default_value = "host")]
    pub nick: String,
    /// Print one JSON summary at the end.
    #[arg(long)]
    pub json: bool,
}

/// A dropped player's car on the command line.
#[derive(Copy, Clone, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum AwayArg {
    /// Brakes and handbrake on, no steering.
    Park,
    /// The player's last input.
    Hold,
}

/// `lockrace render` flags.
#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Track.
    #[arg(long, default_value = "circuit")]
    pub track: String,
    /// Bot cars.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u8).range(1..=16))]
    pub cars: u8,
    /// Tick to render.
    #[arg(long, default_value_t = 600, value_parser = clap::value_parser!(u32).range(0..=1_000_000))]
    pub tick: u32,
    /// Camera: behind car 0, or over the whole track.
    #[arg(long, value_enum, default_value_t = CameraArg::Chase)]
    pub camera: CameraArg,
    /// Image size, WIDTHxHEIGHT (16..=8192 each).
    #[arg(long, default_value = "1280x720", value_parser = parse_size)]
    pub size: (u32, u32),
    /// The PNG to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Also print the image check (colours, cars seen, gate pixels) as JSON.
    #[arg(long)]
    pub json: bool,
    /// How the picture is drawn.
    #[command(flatten)]
    pub look: LookArgs,
}

/// How the renderer draws (`render::gpu::Look`): a whole look, and any part of it changed.
#[derive(Clone, Copy, Debug, Default, Args)]
pub struct LookArgs {
    /// full: 4 samples a pixel, the sun's shadows and the materials' detail; fast: none of
    /// them [default: full on a GPU, fast on a software adapter such as llvmpipe].
    #[arg(long, value_enum)]
    pub look: Option<LookArg>,
    /// Samples a pixel instead of the look's: 4 smooths edges (multisampling), 1 does not.
    #[arg(long, value_parser = parse_samples)]
    pub msaa: Option<u32>,
    /// The sun's shadows on or off instead of the look's.
    #[arg(long, value_name = "BOOL")]
    pub shadows: Option<bool>,
    /// The materials' detail (grain, stripes, gloss, sky light) on or off instead of the look's.
    #[arg(long, value_name = "BOOL")]
    pub detail: Option<bool>,
    /// Draw the scene at this percent of the image's width and height, stretched over it
    /// (50..=100; a window's HUD stays sharp): fewer pixels, softer, faster where pixels are
    /// the cost [default: 100; the window: its settings'].
    #[arg(long, value_name = "PERCENT", value_parser = clap::value_parser!(u8).range(50..=100))]
    pub render_scale: Option<u8>,
}

/// A whole look.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum LookArg {
    /// Everything (what a GPU gets).
    Full,
    /// The fastest (what a software adapter gets).
    Fast,
}

fn parse_samples(s: &str) -> Result<u32, String> {
    match s {
        "1" => Ok(1),
        "4" => Ok(4),
        _ => Err(format!("{s:?}: 1 (no multisampling) or 4")),
    }
}

/// `lockrace render-audio` flags.
#[derive(Debug, Args)]
pub struct RenderAudioArgs {
    /// Track.
    #[arg(long, default_value = "circuit")]
    pub track: String,
    /// Bot cars.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u8).range(1..=16))]
    pub cars: u8,
    /// Seconds of sound (up to 600).
    #[arg(long, default_value_t = 20.0, value_parser = parse_audio_seconds)]
    pub seconds: f32,
    /// Run the race silently to this tick first.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u32).range(0..=1_000_000))]
    pub from_tick: u32,
    /// The car whose chase camera carries the ears.
    #[arg(long, default_value_t = 0, value_parser = clap::value_parser!(u8).range(0..=15))]
    pub follow: u8,
    /// The WAV to write.
    #[arg(long)]
    pub out: PathBuf,
    /// Print per 100 ms the followed car's rpm, throttle and speed and the mix's RMS per ear, as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Seconds of offline sound: above 0, at most 600.
pub fn parse_audio_seconds(s: &str) -> Result<f32, String> {
    s.trim()
        .parse::<f32>()
        .ok()
        .filter(|v| *v > 0.0 && *v <= 600.0)
        .ok_or_else(|| format!("{s:?}: expected seconds above 0 and at most 600"))
}

/// `lockrace play`.
#[derive(Debug, Args, Default)]
pub struct PlayArgs {
    /// The command line's global `--assets DIR`, filled in by the binary.
    #[arg(skip)]
    pub assets: Option<PathBuf>,
    /// Skip the menus: race against this many bots at once (0: alone, against the clock).
    #[arg(long, value_parser = clap::value_parser!(u8).range(0..=15))]
    pub local: Option<u8>,
    /// With --local: a tournament of this many races (points after each, a championship table)
    /// instead of a single race.
    #[arg(long, requires = "local", value_parser = clap::value_parser!(u8).range(2..=20))]
    pub races: Option<u8>,
    /// Skip the menus: host on loopback and wait in the lobby.
    #[arg(long, conflicts_with = "local")]
    pub lobby: bool,
    /// Skip the menus: watch this replay (pause, seek, speed, follow any car).
    #[arg(long, conflicts_with_all = ["local", "lobby"])]
    pub replay: Option<PathBuf>,
    /// Skip the menus: a time trial, alone against the ghost of one's best lap on this track
    /// with this car (kept beside the replays), or of `--ghost`.
    #[arg(long, conflicts_with_all = ["local", "lobby", "replay"])]
    pub time_trial: bool,
    /// The time trial's ghost: the best lap in this replay file (one's own or a friend's); its
    /// track is raced.
    #[arg(long, requires = "time_trial", value_name = "REPLAY")]
    pub ghost: Option<PathBuf>,
    /// Track of the race.
    #[arg(long)]
    pub track: Option<String>,
    /// Laps of the race.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=50))]
    pub laps: Option<u8>,
    /// Start-light countdown before GO, in seconds (0: start at once). Going before GO without
    /// the brake held is a jump start, held back 3 s.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(0..=10))]
    pub countdown: u8,
    /// The bot drives our car too (demos, screenshots).
    #[arg(long)]
    pub autopilot: bool,
    /// Window size, WIDTHxHEIGHT (default: the settings').
    #[arg(long, value_parser = parse_size)]
    pub size: Option<(u32, u32)>,
    /// Settings file (default: settings.ron in the user's config directory).
    #[arg(long)]
    pub settings: Option<PathBuf>,
    /// Write a screenshot of the window into this PNG (then close, unless --exit-after says
    /// when).
    #[arg(long)]
    pub screenshot: Option<PathBuf>,
    /// The screen to take it on.
    #[arg(long, value_enum, default_value_t = ShotArg::Menu, requires = "screenshot")]
    pub screenshot_on: ShotArg,
    /// Once that screen has been shown this long (seconds).
    #[arg(long, default_value_t = 1.0, value_parser = parse_seconds, requires = "screenshot")]
    pub screenshot_after: f32,
    /// Close after this long (seconds; not before the screenshot).
    #[arg(long, value_parser = parse_seconds)]
    pub exit_after: Option<f32>,
    /// Write one JSON line per race frame into this file: the followed car's tick, position,
    /// heading, speed and laps (keyboard-driving tests, tools).
    #[arg(long)]
    pub telemetry: Option<PathBuf>,
    /// Print what was measured (frames, frame times, adapter) as JSON at the end.
    #[arg(long)]
    pub json: bool,
    /// How the scene is drawn.
    #[command(flatten)]
    pub look: LookArgs,
}

/// Screens a screenshot can be taken on.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum ShotArg {
    /// The main menu.
    #[default]
    Menu,
    /// The lobby.
    Lobby,
    /// Racing, with the HUD.
    Race,
    /// The results.
    Results,
}

/// Seconds, 0..=3600.
pub fn parse_seconds(s: &str) -> Result<f32, String> {
    let v: f32 = s
        .trim()
        .parse()
        .map_err(|_| format!("{s:?}: expected seconds, e.g. 2.5"))?;
    if !(0.0..=3600.0).contains(&v) {
        return Err(format!("{s}: seconds must be within 0..=3600"));
    }
    Ok(v)
}

/// Cameras on the command line.
#[derive(Copy, Clone, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum CameraArg {
    /// Behind car 0.
    Chase,
    /// Over the whole track.
    Overview,
    /// Close to car 0, from its front quarter.
    Closeup,
}

/// Parses `WIDTHxHEIGHT`.
pub fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let (w, h) = s
        .split_once(['x', 'X'])
        .ok_or_else(|| format!("{s:?}: expected WIDTHxHEIGHT, e.g. 1280x720"))?;
    let parse = |v: &str| {
        v.trim()
            .parse::<u32>()
            .ok()
            .filter(|n| (16..=8192).contains(n))
            .ok_or_else(|| format!("{s:?}: each side must be 16..=8192"))
    };
    Ok((parse(w)?, parse(h)?))
}

/// `lockrace lan` flags.
#[derive(Debug, Args)]
pub struct LanArgs {
    /// How long to listen for answers (seconds).
    #[arg(long, default_value_t = 2.0)]
    pub timeout: f64,
    /// Where to send the query: the limited broadcast address by default; a host's address
    /// to ask it alone (also on loopback).
    #[arg(long, default_value = "255.255.255.255")]
    pub broadcast: std::net::IpAddr,
    /// The discovery port hosts listen on.
    #[arg(long, default_value_t = crate::net::discovery::DISCOVERY_PORT)]
    pub port: u16,
    /// Print the games as one JSON array.
    #[arg(long)]
    pub json: bool,
}

/// Race types on the command line.
#[derive(Copy, Clone, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum RaceTypeArg {
    /// One race.
    Single,
    /// Points summed over several races.
    Tournament,
    /// The last car is knocked out after each race.
    Knockout,
}

/// `lockrace join` flags.
#[derive(Debug, Args)]
pub struct JoinArgs {
    /// The host, ADDR:PORT (not with --shm).
    #[arg(required_unless_present = "shm", conflicts_with = "shm")]
    pub host: Option<std::net::SocketAddr>,
    /// Join the host of this shared-memory run instead of a UDP address.
    #[arg(long, value_name = "RUN_ID", requires = "shm_endpoint")]
    pub shm: Option<String>,
    /// This peer's endpoint in the shared-memory run (2-64, unique per peer; the host is 1).
    #[arg(long, value_parser = clap::value_parser!(u16).range(2..=64))]
    pub shm_endpoint: Option<u16>,
    /// Nick (1-16 printable characters).
    #[arg(long, default_value = "player")]
    pub nick: String,
    /// Car.
    #[arg(long, default_value = "hatch")]
    pub car: String,
    /// Watch instead of playing.
    #[arg(long)]
    pub spectate: bool,
    /// Run without a window (the command always does; `lockrace play` races in one): no note.
    #[arg(long)]
    pub headless: bool,
    /// This peer's own car is driven by the bot, its input sent like a human's.
    #[arg(long)]
    pub bot: bool,
    /// Test aid: at this tick perturb this peer's own state once (exercises desync repair).
    #[arg(long)]
    pub inject_desync: Option<u32>,
    /// Give up after this many seconds (at most two hours: the protocol's last tick).
    #[arg(long, default_value_t = 1800, value_parser = clap::value_parser!(u64).range(1..=7200))]
    pub max_seconds: u64,
    /// Record a replay of each race: the first into this file, later ones beside it as
    /// FILE-2.lrr, FILE-3.lrr, ...
    #[arg(long)]
    pub record: Option<PathBuf>,
    /// Directory for desync reports (default: the system's temporary directory).
    #[arg(long)]
    pub forensics_dir: Option<PathBuf>,
    /// The host's join code, if it requires one.
    #[arg(long)]
    pub code: Option<String>,
    /// Rejoin ticket file: written once the host gives us a slot, read at start to take that
    /// slot back after a crash or restart (within the host's grace period), removed at the end.
    #[arg(long)]
    pub ticket: Option<PathBuf>,
    /// Do not take part in electing a new host if the host disappears (this peer then stops).
    #[arg(long)]
    pub no_migrate: bool,
    /// The host silent this long is gone (milliseconds).
    #[arg(long, default_value_t = 3000, value_parser = clap::value_parser!(u64).range(500..=60_000))]
    pub timeout_ms: u64,
    /// Print one JSON summary at the end.
    #[arg(long)]
    pub json: bool,
}

/// `lockrace demo` flags.
#[derive(Debug, Args)]
pub struct DemoArgs {
    /// Peers, the host included (each a process, each car driven by its bot).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u8).range(1..=8))]
    pub peers: u8,
    /// Track.
    #[arg(long, default_value = "arena")]
    pub track: String,
    /// Laps.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=100))]
    pub laps: u8,
    /// Record the host's replay of the race into this file.
    #[arg(long)]
    pub record: Option<PathBuf>,
}

/// `lockrace local` flags.
#[derive(Debug, Args)]
pub struct LocalArgs {
    /// Processes, the host included (each car driven by its bot).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u8).range(1..=16))]
    pub peers: u8,
    /// Track.
    #[arg(long, default_value = "arena")]
    pub track: String,
    /// Laps.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=100))]
    pub laps: u8,
    /// Print every process's summary and the verdict as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// `lockrace sim` flags.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// Track name (see assets/tracks).
    #[arg(long, default_value = "circuit")]
    pub track: String,
    /// Number of cars (1 up to the track's grid size).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u8).range(1..=64))]
    pub cars: u8,
    /// Car names, comma separated, cycled over the slots.
    #[arg(long = "car", value_delimiter = ',', default_value = "coupe,hatch")]
    pub car_names: Vec<String>,
    /// Drive every car with a bot, even those the input script names.
    #[arg(long)]
    pub bots: bool,
    /// Laps (default: the track's).
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=100))]
    pub laps: Option<u8>,
    /// Start-light countdown before GO, in seconds (0: start at once). Going before GO without
    /// the brake held is a jump start, held back 3 s.
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u8).range(0..=10))]
    pub countdown: u8,
    /// Run exactly this many ticks (default: until every car finishes, at most 15 minutes).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=10_000_000))]
    pub ticks: Option<u32>,
    /// JSON Lines input script: {"tick":..,"player":..,"steer":..,"throttle":..,...}.
    #[arg(long)]
    pub inputs: Option<PathBuf>,
    /// Print the state hash every K ticks (0: never; `--hash-every` is its old name).
    #[arg(long, alias = "hash-every", default_value_t = 60)]
    pub print_every: u32,
    /// At this tick take a snapshot (compact at a canonical tick, every 30), drop the sim and restore it (repeatable).
    #[arg(long)]
    pub snapshot_at: Vec<u32>,
    /// Print JSON Lines instead of a readable progress and table.
    #[arg(long)]
    pub json: bool,
    /// Record a replay of the race into this file.
    #[arg(long)]
    pub record: Option<PathBuf>,
}

/// `lockrace bench ...`.
#[derive(Debug, Subcommand)]
pub enum BenchCommand {
    /// Microseconds per tick and real-time factor for 1, 4, 8 and 16 cars (build with --release).
    Sim(BenchSimArgs),
    /// Lockstep bytes per second per peer and for the host at 2, 4, 8 and 16 players.
    Net(BenchNetArgs),
    /// The thesis's client/server model beside lockstep: traffic, latency, CPU, stalls and
    /// visual error on the same race and the same seeded network conditions.
    Tradeoff(BenchTradeoffArgs),
    /// Frame times of the offscreen renderer (feature `render`): a race drawn from the chase
    /// camera, scene building and readback included.
    Render {
        /// Image size, WIDTHxHEIGHT.
        #[arg(long, default_value = "1280x720", value_parser = parse_size)]
        size: (u32, u32),
        /// Cars.
        #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u8).range(1..=16))]
        cars: u8,
        /// Frames timed (after 5 of warm-up).
        #[arg(long, default_value_t = 120, value_parser = clap::value_parser!(u32).range(1..=100_000))]
        frames: u32,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// How the frames are drawn.
        #[command(flatten)]
        look: LookArgs,
    },
    /// The sound mix's cost (feature `audio`): milliseconds of mixing per second of sound for 1,
    /// 8 and 16 cars, median and p95 over several runs.
    Audio {
        /// Seconds of sound per run.
        #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=600))]
        seconds: u32,
        /// Runs per car count.
        #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=100))]
        runs: u32,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Round trip of a session-sized datagram over UDP loopback and shared memory (busy-polling
    /// ping-pong between two threads).
    Transport {
        /// Round trips measured (after 1000 of warm-up).
        #[arg(long, default_value_t = 20_000, value_parser = clap::value_parser!(u32).range(10..=10_000_000))]
        round_trips: u32,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// How many times faster than real time an 8-car, 3-lap replay verifies.
    Replay {
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// A running race's snapshot: bytes raw and lz4-compressed, and the median and p95 of
    /// taking, compressing, decompressing and restoring it.
    Snapshot {
        /// Car counts, comma separated.
        #[arg(long, value_delimiter = ',', default_value = "8,16", value_parser = clap::value_parser!(u8).range(1..=16))]
        cars: Vec<u8>,
        /// Ticks of bot race before the snapshot.
        #[arg(long, default_value_t = 1200, value_parser = clap::value_parser!(u32).range(1..=216_000))]
        ticks: u32,
        /// Samples of each operation.
        #[arg(long, default_value_t = 300, value_parser = clap::value_parser!(u32).range(1..=100_000))]
        samples: u32,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// What one rollback of the predicted sim costs: the confirmed sim forked and re-stepped
    /// (8 ticks by default) for 1, 4, 8 and 16 cars, beside one plain step (build with --release).
    Rollback {
        /// Car counts to measure, comma separated.
        #[arg(long, value_delimiter = ',', default_value = "1,4,8,16")]
        cars: Vec<u8>,
        /// Ticks re-stepped per rollback.
        #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=600))]
        resteps: u32,
        /// Runs per car count (each a fresh race).
        #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=100))]
        runs: u32,
        /// Rollbacks timed per run.
        #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u32).range(1..=100_000))]
        samples: u32,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Opening a five-minute 8-car replay for watching, and seeking in its last minute.
    Seek {
        /// Runs (each opens the replay and seeks 20 times).
        #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=100))]
        runs: u32,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
}

/// `lockrace bench net` flags.
#[derive(Debug, Args)]
pub struct BenchNetArgs {
    /// Player counts, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "2,4,8,16")]
    pub players: Vec<u8>,
    /// Race seconds per count.
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u32).range(1..=600))]
    pub seconds: u32,
    /// One-way link latencies to measure at (ms, comma separated; 1 is a LAN).
    #[arg(long, value_delimiter = ',', default_value = "0,1", value_parser = clap::value_parser!(u32).range(0..=1000))]
    pub latency_ms: Vec<u32>,
    /// Authenticate every datagram with this join code (measures the overhead).
    #[arg(long)]
    pub code: Option<String>,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// `lockrace bench tradeoff` flags.
#[derive(Debug, Args)]
pub struct BenchTradeoffArgs {
    /// Player counts to compare, comma separated (2..=16).
    #[arg(long, value_delimiter = ',', default_value = "2,4,8,16")]
    pub players: Vec<u8>,
    /// One-way latency (ms). With --jitter or --loss, replaces the standard sweep of network
    /// conditions (lan, wifi, lossy, internet) by this one condition.
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=2000))]
    pub latency: Option<u32>,
    /// Extra random delay 0..=jitter (ms).
    #[arg(long, value_parser = clap::value_parser!(u32).range(0..=2000))]
    pub jitter: Option<u32>,
    /// Loss in percent (0..=50).
    #[arg(long, value_parser = parse_loss)]
    pub loss: Option<f64>,
    /// Players for the sweep over network conditions.
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u8).range(2..=16))]
    pub condition_players: u8,
    /// Race seconds per measured run.
    #[arg(long, default_value_t = 30, value_parser = clap::value_parser!(u32).range(2..=600))]
    pub seconds: u32,
    /// Seed of the network faults.
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Client/server only: limit each client's downlink (kbit/s), where the seed's rule of
    /// dropping updates older than 200 ms comes into play.
    #[arg(long, value_parser = clap::value_parser!(u32).range(8..=10_000_000))]
    pub link_kbps: Option<u32>,
    /// Write the Markdown tables (`tradeoff-tables.md`) and SVG plots into this directory.
    #[arg(long)]
    pub report: Option<PathBuf>,
    /// Print JSON instead of tables.
    #[arg(long)]
    pub json: bool,
}

fn parse_loss(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("`{s}` is not a number"))?;
    if (0.0..=50.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("loss must be between 0 and 50 percent, got {v}"))
    }
}

/// `lockrace bench sim` flags.
#[derive(Debug, Args)]
pub struct BenchSimArgs {
    /// Car counts to measure, comma separated.
    #[arg(long, value_delimiter = ',', default_value = "1,4,8,16")]
    pub cars: Vec<u8>,
    /// Ticks measured per car count and run.
    #[arg(long, default_value_t = 1800, value_parser = clap::value_parser!(u32).range(60..=1_000_000))]
    pub ticks: u32,
    /// Runs per car count (each a fresh race); figures are medians over the runs.
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub runs: u32,
    /// Print JSON instead of a table.
    #[arg(long)]
    pub json: bool,
}
