//! Replays: a race's setup, its confirmed inputs (run-length coded per slot) and its state-hash
//! breakdown every K ticks, in one checksummed file. `replay verify` re-simulates and checks
//! every hash, naming the first divergent tick and subsystem; `replay info` prints the header.
//!
//! File format (little endian):
//! ```text
//! offset size field
//!      0    8 magic "LRREPLAY"
//!      8    2 format version (u16) = 4 (1 to 3 are still read)
//!     10    4 body length N (u32), at most 64 MiB
//!     14    N body: postcard(ReplayBody)
//!   14+N    8 xxh3-64 of bytes 0..14+N
//! ```
//! `ReplayBody` = header (format, program version, asset fingerprint, track, laps, cars with
//! their bot flags, hash interval, tick count), per slot a list of runs `(length, input)` where
//! `input` is the 4-byte wire input, the retire events `(tick, mask)`, the hash breakdowns, and
//! a keyframe every [`KEYFRAME_TICKS`] (10 s): the sim's snapshot of that tick, lz4-compressed
//! with its size first, so a viewer seeks without re-simulating the race and `verify` checks
//! each against the re-simulated state byte for byte.
//! Version 2 added the start rules to the setup; a version 1 file is a race without a
//! countdown (`StartRules::NONE`) and verifies as it always did. Version 3 added the
//! keyframes; a version 2 or 1 file has none (a viewer builds them by re-simulating).
//! Version 4 changed what the header's asset fingerprint covers: the race's own assets
//! ([`Assets::race_fingerprint`]: the surfaces, its track, its cars), not the whole set, so a
//! track or car added to the set leaves every replay and ghost playable. A version 1 to 3 file
//! names a whole set that may no longer exist; its fingerprint is not checked, and its hashes
//! and keyframes alone decide whether it verifies.
//! May import: sim, assets, serde, postcard, lz4_flex, thiserror, indicatif.

use std::io::IsTerminal;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::assets::Assets;
use crate::sim::race_control::StartRules;
use crate::sim::setup::SetupDesc;

use crate::sim::hash::{hash_bytes, hex, HashBreakdown};
use crate::sim::input::{FrameInputs, PlayerInput};
use crate::sim::Sim;

/// The hash interval of the replays peers and `lockrace sim` record (ticks): every this many
/// ticks a replay keeps the state hash that `replay verify` checks. (A replay file carries its
/// own, so files of any interval verify.)
pub const REPLAY_HASH_EVERY: u32 = 60;

/// File magic.
#[doc(hidden)]
pub const MAGIC: [u8; 8] = *b"LRREPLAY";
/// Format version (5: the last tick's hash; 4: the race's own asset fingerprint; 3: keyframes;
/// 2: start rules).
pub const FORMAT_VERSION: u16 = 5;
/// The longest hash interval a replay may have (ticks): one every 10 s at least, so that a file
/// cannot pass `verify` by checking next to nothing (an interval of 2^32-1 once checked none).
#[doc(hidden)]
pub const MAX_HASH_EVERY: u32 = 600;
/// A keyframe every this many ticks (10 s).
#[doc(hidden)]
pub const KEYFRAME_TICKS: u32 = 600;
/// Largest keyframe snapshot, uncompressed (bytes): a file claiming more is refused before
/// anything is allocated for it.
#[doc(hidden)]
pub const MAX_KEYFRAME: usize = 16 * 1024 * 1024;
/// The oldest format version still read.
#[doc(hidden)]
pub const OLDEST_FORMAT_VERSION: u16 = 1;
/// Largest body (bytes).
#[doc(hidden)]
pub const MAX_BODY: usize = 64 * 1024 * 1024;
/// Most ticks a replay may claim.
#[doc(hidden)]
pub const MAX_TICKS: u32 = 60 * 60 * 60 * 4;

/// Why a replay could not be read or verified.
#[derive(Debug, Error)]
pub enum ReplayError {
    /// Reading or writing the file.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// Too short for what its header says.
    #[error("replay is truncated: {have} bytes, {need} needed")]
    Truncated {
        /// Bytes present.
        have: usize,
        /// Bytes needed.
        need: usize,
    },
    /// Not a replay.
    #[error("not a lockrace replay (bad magic)")]
    Magic,
    /// Another format version.
    #[error(
        "replay format version {0} is not supported (this build reads {OLDEST_FORMAT_VERSION} to {FORMAT_VERSION})"
    )]
    Version(u16),
    /// Damaged.
    #[error("replay checksum mismatch: the file is damaged")]
    Checksum,
    /// The body does not decode or is inconsistent.
    #[error("replay body is malformed: {0}")]
    Body(String),
    /// A tick past the replay's end was asked for.
    #[error("tick {tick} is past the end of the replay, which has {ticks} ticks")]
    PastEnd {
        /// The tick asked for.
        tick: u32,
        /// The replay's ticks.
        ticks: u32,
    },
    /// The replay was recorded with other assets.
    #[error("replay was recorded with assets {recorded}, these are {local}")]
    Assets {
        /// Fingerprint in the replay.
        recorded: String,
        /// Local fingerprint.
        local: String,
    },
}

/// The replay header.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ReplayHeader {
    /// Program version that recorded it.
    pub program: String,
    /// Fingerprint of the assets the race uses ([`Assets::race_fingerprint`]); in version 1
    /// to 3 files, of the whole asset set.
    pub assets: u64,
    /// The race.
    pub setup: SetupDesc,
    /// Hash interval (ticks).
    pub hash_every: u32,
    /// Ticks recorded.
    pub ticks: u32,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub(crate) struct ReplayBody {
    pub(crate) header: ReplayHeader,
    runs: Vec<Vec<(u32, [u8; 4])>>,
    retire: Vec<(u32, u64)>,
    hashes: Vec<HashBreakdown>,
    /// `keyframes[k]`: the lz4-compressed (size first) snapshot of tick `(k + 1) *
    /// KEYFRAME_TICKS`; empty in version 1 and 2 files.
    pub(crate) keyframes: Vec<Vec<u8>>,
    /// The per-tick hash ([`Sim::tick_hash`]) of the last tick recorded, so the end of a race
    /// (its finish) is checked however it falls between hash ticks; none in version 1 to 4
    /// files, or before the first tick.
    final_tick_hash: Option<u64>,
    /// The file's format version (not in the body: it is the file's own field).
    #[serde(skip)]
    pub(crate) format: u16,
}

/// The body of a version 3 or 4 file: no final tick hash.
#[derive(Serialize, Deserialize)]
struct ReplayBodyV4 {
    header: ReplayHeader,
    runs: Vec<Vec<(u32, [u8; 4])>>,
    retire: Vec<(u32, u64)>,
    hashes: Vec<HashBreakdown>,
    keyframes: Vec<Vec<u8>>,
}

impl ReplayBodyV4 {
    fn upgrade(self) -> ReplayBody {
        ReplayBody {
            header: self.header,
            runs: self.runs,
            retire: self.retire,
            hashes: self.hashes,
            keyframes: self.keyframes,
            final_tick_hash: None,
            format: 0,
        }
    }
}

/// The body of a version 2 file: no keyframes.
#[derive(Serialize, Deserialize)]
struct ReplayBodyV2 {
    header: ReplayHeader,
    runs: Vec<Vec<(u32, [u8; 4])>>,
    retire: Vec<(u32, u64)>,
    hashes: Vec<HashBreakdown>,
}

impl ReplayBodyV2 {
    fn upgrade(self) -> ReplayBody {
        ReplayBody {
            header: self.header,
            runs: self.runs,
            retire: self.retire,
            hashes: self.hashes,
            keyframes: Vec::new(),
            final_tick_hash: None,
            format: 0,
        }
    }
}

/// A snapshot as a keyframe holds it (lz4, its length first).
pub(crate) fn pack_keyframe(snapshot: &[u8]) -> Vec<u8> {
    lz4_flex::compress_prepend_size(snapshot)
}

/// A keyframe's snapshot, decompressed; `None` when it claims more than [`MAX_KEYFRAME`]
/// bytes or does not decompress.
pub(crate) fn unpack_keyframe(packed: &[u8]) -> Option<Vec<u8>> {
    let claimed = packed
        .get(..4)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)?;
    if claimed > MAX_KEYFRAME {
        return None;
    }
    lz4_flex::decompress_size_prepended(packed).ok()
}

/// The body of a version 1 file: the setup had no start rules.
#[derive(Serialize, Deserialize)]
struct ReplayBodyV1 {
    program: String,
    assets: u64,
    track: String,
    laps: u8,
    cars: Vec<(String, bool)>,
    hash_every: u32,
    ticks: u32,
    runs: Vec<Vec<(u32, [u8; 4])>>,
    retire: Vec<(u32, u64)>,
    hashes: Vec<HashBreakdown>,
}

impl ReplayBodyV1 {
    fn upgrade(self) -> ReplayBody {
        ReplayBody {
            header: ReplayHeader {
                program: self.program,
                assets: self.assets,
                setup: SetupDesc {
                    track: self.track,
                    laps: self.laps,
                    cars: self.cars,
                    start: StartRules::NONE,
                },
                hash_every: self.hash_every,
                ticks: self.ticks,
            },
            runs: self.runs,
            retire: self.retire,
            hashes: self.hashes,
            keyframes: Vec::new(),
            final_tick_hash: None,
            format: 0,
        }
    }
}

/// Records a race tick by tick.
pub struct Recorder {
    body: ReplayBody,
}

impl Recorder {
    /// A recorder for a race.
    pub fn new(assets: u64, setup: SetupDesc, hash_every: u32) -> Recorder {
        let slots = setup.cars.len();
        Recorder {
            body: ReplayBody {
                header: ReplayHeader {
                    program: env!("CARGO_PKG_VERSION").into(),
                    assets,
                    setup,
                    hash_every: hash_every.max(1),
                    ticks: 0,
                },
                runs: vec![Vec::new(); slots],
                retire: Vec::new(),
                hashes: Vec::new(),
                keyframes: Vec::new(),
                final_tick_hash: None,
                format: FORMAT_VERSION,
            },
        }
    }

    /// Records the frame that stepped the sim to `sim`'s tick, and its hashes when due.
    pub fn record(&mut self, frame: &FrameInputs, sim: &Sim) {
        let tick = self.body.header.ticks;
        for (slot, runs) in self.body.runs.iter_mut().enumerate() {
            let input = frame.inputs.get(slot).copied().unwrap_or_default().encode();
            match runs.last_mut() {
                Some((n, last)) if *last == input => *n += 1,
                _ => runs.push((1, input)),
            }
        }
        if frame.retire != 0 {
            self.body.retire.push((tick, frame.retire));
        }
        self.body.header.ticks += 1;
        self.body.final_tick_hash = Some(sim.tick_hash());
        if sim.tick().0.is_multiple_of(self.body.header.hash_every) {
            self.body.hashes.push(sim.hash_breakdown());
        }
        if sim.tick().0.is_multiple_of(KEYFRAME_TICKS) {
            self.body.keyframes.push(pack_keyframe(&sim.snapshot()));
        }
    }

    /// Ticks recorded so far.
    pub fn ticks(&self) -> u32 {
        self.body.header.ticks
    }

    /// Forgets everything after the tick `sim` is at (a resync rewound the sim to there, with
    /// the host's state: its hash is the last tick's from now on).
    pub fn truncate(&mut self, sim: &Sim) {
        let ticks = sim.tick().0;
        if ticks >= self.body.header.ticks {
            return;
        }
        for runs in self.body.runs.iter_mut() {
            let mut left = ticks;
            let mut keep = 0;
            for (n, _) in runs.iter_mut() {
                if left == 0 {
                    break;
                }
                keep += 1;
                if *n > left {
                    *n = left;
                }
                left -= *n;
            }
            runs.truncate(keep);
        }
        self.body.retire.retain(|(t, _)| *t < ticks);
        self.body.hashes.retain(|b| b.tick <= ticks);
        self.body.keyframes.truncate((ticks / KEYFRAME_TICKS) as usize);
        self.body.header.ticks = ticks;
        self.body.final_tick_hash = (ticks > 0).then(|| sim.tick_hash());
    }

    /// The file bytes.
    pub fn finish(&self) -> Vec<u8> {
        seal(FORMAT_VERSION, &postcard::to_allocvec(&self.body).unwrap_or_default())
    }
}

/// A file of format `version` around the postcard bytes of its body (magic, version, length,
/// checksum).
pub(crate) fn seal(version: u16, body: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(body.len() + 22);
    out.extend_from_slice(&MAGIC);
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&(body.len() as u32).to_le_bytes());
    out.extend_from_slice(body);
    let sum = hash_bytes(&out);
    out.extend_from_slice(&sum.to_le_bytes());
    out
}

/// Test aid: the replay `bytes` written as an older format would have written it (1: no start
/// rules in the setup, so only a race without a countdown; 2: no keyframes), for the golden
/// files that show old files still verify when the simulation changes under them. Never
/// called by the program.
#[doc(hidden)]
pub fn downgrade(bytes: &[u8], version: u16) -> Result<Vec<u8>, ReplayError> {
    let body = parse(bytes)?;
    let encoded = match version {
        1 if body.header.setup.start == StartRules::NONE => postcard::to_allocvec(&ReplayBodyV1 {
            program: body.header.program,
            assets: body.header.assets,
            track: body.header.setup.track,
            laps: body.header.setup.laps,
            cars: body.header.setup.cars,
            hash_every: body.header.hash_every,
            ticks: body.header.ticks,
            runs: body.runs,
            retire: body.retire,
            hashes: body.hashes,
        }),
        2 => postcard::to_allocvec(&ReplayBodyV2 {
            header: body.header,
            runs: body.runs,
            retire: body.retire,
            hashes: body.hashes,
        }),
        _ => return Err(ReplayError::Version(version)),
    };
    Ok(seal(version, &encoded.map_err(|e| ReplayError::Body(e.to_string()))?))
}

/// A replay's checks must cover its race: from version 5 on the last tick's hash is there for
/// any race of a tick or more; an older file must have at least one hash or keyframe (verify
/// then says how many ticks at its end no hash covers).
fn check_coverage(body: &ReplayBody, version: u16) -> Result<(), ReplayError> {
    let ticks = body.header.ticks;
    if version >= 5 && ticks > 0 && body.final_tick_hash.is_none() {
        return Err(ReplayError::Body(format!("no hash of its last tick ({ticks})")));
    }
    if version < 5 && ticks > 0 && body.hashes.is_empty() && body.keyframes.is_empty() {
        return Err(ReplayError::Body(format!(
            "{ticks} ticks and not one hash or keyframe to check them against (one hash every {} ticks)",
            body.header.hash_every
        )));
    }
    Ok(())
}

pub(crate) fn parse(bytes: &[u8]) -> Result<ReplayBody, ReplayError> {
    if bytes.len() < 14 {
        return Err(ReplayError::Truncated {
            have: bytes.len(),
            need: 14,
        });
    }
    if bytes[..8] != MAGIC {
        return Err(ReplayError::Magic);
    }
    let version = u16::from_le_bytes([bytes[8], bytes[9]]);
    if !(OLDEST_FORMAT_VERSION..=FORMAT_VERSION).contains(&version) {
        return Err(ReplayError::Version(version));
    }
    let len = u32::from_le_bytes([bytes[10], bytes[11], bytes[12], bytes[13]]) as usize;
    if len > MAX_BODY {
        return Err(ReplayError::Body(format!("body of {len} bytes exceeds {MAX_BODY}")));
    }
    let need = 14 + len + 8;
    if bytes.len() < need {
        return Err(ReplayError::Truncated {
            have: bytes.len(),
            need,
        });
    }
    if bytes.len() > need {
        return Err(ReplayError::Body(format!("{} bytes after the end", bytes.len() - need)));
    }
    let sum = u64::from_le_bytes(bytes[14 + len..need].try_into().map_err(|_| ReplayError::Checksum)?);
    if hash_bytes(&bytes[..14 + len]) != sum {
        return Err(ReplayError::Checksum);
    }
    let raw = &bytes[14..14 + len];
    let decoded = match version {
        1 => postcard::from_bytes::<ReplayBodyV1>(raw).map(ReplayBodyV1::upgrade),
        2 => postcard::from_bytes::<ReplayBodyV2>(raw).map(ReplayBodyV2::upgrade),
        3 | 4 => postcard::from_bytes::<ReplayBodyV4>(raw).map(ReplayBodyV4::upgrade),
        _ => postcard::from_bytes::<ReplayBody>(raw),
    };
    let mut body = decoded.map_err(|e| ReplayError::Body(e.to_string()))?;
    body.format = version;
    let h = &body.header;
    if h.ticks > MAX_TICKS || body.runs.len() != h.setup.cars.len() {
        return Err(ReplayError::Body("header does not fit the body".into()));
    }
    if !(1..=MAX_HASH_EVERY).contains(&h.hash_every) {
        return Err(ReplayError::Body(format!(
            "a hash every {} ticks is outside 1..={MAX_HASH_EVERY}: the file would check next to nothing",
            h.hash_every
        )));
    }
    check_coverage(&body, version)?;
    // One hash every `hash_every` ticks, in order, none missing, each consistent: a file whose
    // hashes were shifted, dropped or edited must not verify by checking fewer of them.
    for (k, b) in body.hashes.iter().enumerate() {
        let want = (k as u64 + 1) * u64::from(h.hash_every);
        if u64::from(b.tick) != want {
            return Err(ReplayError::Body(format!(
                "hash {k} is of tick {}, expected tick {want} (one every {} ticks)",
                b.tick, h.hash_every
            )));
        }
        if b.cars.len() != body.runs.len()
            || HashBreakdown::combine(b.tick, b.physics, b.cars.clone(), b.race).total != b.total
        {
            return Err(ReplayError::Body(format!(
                "the hash of tick {}: its total does not match its parts",
                b.tick
            )));
        }
    }
    let expected = h.ticks / h.hash_every;
    if body.hashes.len() as u64 != u64::from(expected) {
        return Err(ReplayError::Body(format!(
            "{} hashes recorded, {expected} expected for {} ticks (one every {})",
            body.hashes.len(),
            h.ticks,
            h.hash_every
        )));
    }
    // One keyframe every 10 s from version 3 on, none missing (a file must not get past
    // `verify` by dropping the keyframes it would fail on), each within the size cap.
    let keyframes = if version >= 3 { h.ticks / KEYFRAME_TICKS } else { 0 };
    if body.keyframes.len() as u64 != u64::from(keyframes) {
        return Err(ReplayError::Body(format!(
            "{} keyframes recorded, {keyframes} expected for {} ticks (one every {KEYFRAME_TICKS})",
            body.keyframes.len(),
            h.ticks
        )));
    }
    if let Some(k) = body.keyframes.iter().position(|k| {
        k.get(..4)
            .is_none_or(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize > MAX_KEYFRAME)
    }) {
        return Err(ReplayError::Body(format!(
            "keyframe {k} claims more than {MAX_KEYFRAME} bytes"
        )));
    }
    for (slot, runs) in body.runs.iter().enumerate() {
        let total: u64 = runs.iter().map(|(n, _)| *n as u64).sum();
        if total != h.ticks as u64 || runs.iter().any(|(_, i)| PlayerInput::decode(*i).is_none()) {
            return Err(ReplayError::Body(format!(
                "slot {slot}'s inputs do not cover {} ticks",
                h.ticks
            )));
        }
    }
    Ok(body)
}

/// Tool and test aid: the same replay with the input of `slot` at `tick` changed by `edit`
/// (the file is re-encoded with a valid checksum, so only the simulation can notice).
#[doc(hidden)]
pub fn edit_input(
    bytes: &[u8],
    slot: u8,
    tick: u32,
    edit: impl FnOnce(&mut PlayerInput),
) -> Result<Vec<u8>, ReplayError> {
    let mut body = parse(bytes)?;
    if tick >= body.header.ticks {
        return Err(ReplayError::PastEnd {
            tick,
            ticks: body.header.ticks,
        });
    }
    let runs = body
        .runs
        .get_mut(slot as usize)
        .ok_or_else(|| ReplayError::Body(format!("no slot {slot}")))?;
    // Expand, edit, re-encode this slot's runs.
    let mut inputs: Vec<[u8; 4]> = runs
        .iter()
        .flat_map(|(n, i)| std::iter::repeat_n(*i, *n as usize))
        .collect();
    let mut input = PlayerInput::decode(inputs[tick as usize]).unwrap_or_default();
    edit(&mut input);
    inputs[tick as usize] = input.encode();
    runs.clear();
    for i in inputs {
        match runs.last_mut() {
            Some((n, last)) if *last == i => *n += 1,
            _ => runs.push((1, i)),
        }
    }
    Ok(Recorder { body }.finish())
}

/// The header of a replay file.
pub fn info(bytes: &[u8]) -> Result<(ReplayHeader, usize), ReplayError> {
    let body = parse(bytes)?;
    Ok((body.header, body.hashes.len()))
}

/// The recorded frames of a parsed replay, tick by tick (`parse` checked that every slot's
/// runs cover every tick and decode).
pub(crate) struct Frames<'a> {
    body: &'a ReplayBody,
    cursors: Vec<(usize, u32)>,
    tick: u32,
    retire: usize,
}

impl<'a> Frames<'a> {
    pub(crate) fn of(body: &'a ReplayBody) -> Frames<'a> {
        Frames {
            body,
            cursors: vec![(0, 0); body.runs.len()],
            tick: 0,
            retire: 0,
        }
    }
}

impl Iterator for Frames<'_> {
    type Item = FrameInputs;

    fn next(&mut self) -> Option<FrameInputs> {
        if self.tick >= self.body.header.ticks {
            return None;
        }
        let mut frame = FrameInputs::neutral(self.body.runs.len() as u8);
        for (slot, runs) in self.body.runs.iter().enumerate() {
            let (run, used) = &mut self.cursors[slot];
            if *used >= runs.get(*run).map_or(0, |r| r.0) {
                *run += 1;
                *used = 0;
            }
            frame.inputs[slot] = runs
                .get(*run)
                .and_then(|r| PlayerInput::decode(r.1))
                .unwrap_or_default();
            *used += 1;
        }
        if let Some((_, mask)) = self.body.retire.get(self.retire).filter(|(t, _)| *t == self.tick) {
            frame.retire = *mask;
            self.retire += 1;
        }
        self.tick += 1;
        Some(frame)
    }
}

/// The race a parsed replay records, at tick 0, built from `assets` (which must be the ones it
/// was recorded with).
pub(crate) fn race_of(body: &ReplayBody, assets: &Assets) -> Result<(crate::sim::RaceSetup, Sim), ReplayError> {
    let h = &body.header;
    let local = assets.race_fingerprint(&h.setup);
    if body.format >= 4 && h.assets != local {
        return Err(ReplayError::Assets {
            recorded: hex(h.assets),
            local: hex(local),
        });
    }
    let setup = assets
        .setup_of(&h.setup)
        .map_err(|e| ReplayError::Body(e.to_string()))?;
    let sim = Sim::new(&setup).map_err(|e| ReplayError::Body(e.to_string()))?;
    Ok((setup, sim))
}

/// The race a replay recorded, re-simulated up to `tick` (at most the replay's last tick): what
/// `replay hash --tick` prints the hash of, and where a viewer seeks to.
pub fn sim_at(bytes: &[u8], assets: &Assets, tick: u32) -> Result<Sim, ReplayError> {
    let body = parse(bytes)?;
    let h = &body.header;
    if tick > h.ticks {
        return Err(ReplayError::PastEnd { tick, ticks: h.ticks });
    }
    let (_, mut sim) = race_of(&body, assets)?;
    for frame in Frames::of(&body).take(tick as usize) {
        sim.step(&frame);
    }
    Ok(sim)
}

/// The outcome of a verification.
#[derive(Clone, Debug, Serialize)]
pub struct VerifyReport {
    /// Ticks re-simulated.
    pub ticks: u32,
    /// Hash checks passed.
    pub hashes_checked: u32,
    /// Keyframes found equal, byte for byte, to the re-simulated state's snapshot.
    pub keyframes_checked: u32,
    /// Final hash of the re-simulation.
    pub final_hash: String,
    /// First divergence: tick and subsystem.
    pub divergence: Option<Divergence>,
    /// Whether the last tick's hash was checked (format 5 on).
    pub final_tick_checked: bool,
    /// Ticks at the end that no check covered (0 from format 5 on; an older file's ticks after
    /// its last hash or keyframe).
    pub unchecked_ticks: u32,
}

impl VerifyReport {
    /// The report of a re-simulation that stopped at `divergence`, with `sim` where it stopped
    /// and the hashes and keyframes it had found equal before.
    fn diverged(sim: &Sim, (hashes_checked, keyframes_checked): (u32, u32), divergence: Divergence) -> VerifyReport {
        VerifyReport {
            ticks: sim.tick().0,
            hashes_checked,
            keyframes_checked,
            final_hash: hex(sim.state_hash()),
            divergence: Some(divergence),
            final_tick_checked: false,
            unchecked_ticks: 0,
        }
    }
}

/// Where a replay diverged.
#[derive(Clone, Debug, Serialize)]
pub struct Divergence {
    /// The hash tick.
    pub tick: u32,
    /// Recorded total hash.
    pub expected: String,
    /// Re-simulated total hash.
    pub actual: String,
    /// First differing subsystem.
    pub subsystem: String,
}

/// Re-simulates a replay and checks every recorded hash.
pub fn verify(bytes: &[u8], assets: &Assets) -> Result<VerifyReport, ReplayError> {
    let body = parse(bytes)?;
    let h = &body.header;
    let (_, mut sim) = race_of(&body, assets)?;
    let bar = (std::io::stderr().is_terminal() && h.ticks > 6000).then(|| indicatif::ProgressBar::new(h.ticks as u64));
    let mut hashes = body.hashes.iter().peekable();
    let mut checked = 0;
    let mut keyframes = body.keyframes.iter();
    let mut keyframes_checked = 0;
    for (tick, frame) in Frames::of(&body).enumerate() {
        sim.step(&frame);
        if let Some(expected) = hashes.next_if(|b| b.tick == sim.tick().0) {
            let actual = sim.hash_breakdown();
            if actual != *expected {
                if let Some(b) = bar {
                    b.finish_and_clear();
                }
                let divergence = Divergence {
                    tick: expected.tick,
                    expected: hex(expected.total),
                    actual: hex(actual.total),
                    subsystem: expected.first_difference(&actual).unwrap_or_else(|| "unknown".into()),
                };
                return Ok(VerifyReport::diverged(&sim, (checked, keyframes_checked), divergence));
            }
            checked += 1;
        }
        // After the hash, which names the subsystem when the state itself differs.
        if sim.tick().0.is_multiple_of(KEYFRAME_TICKS) {
            if let Some(packed) = keyframes.next() {
                let actual = sim.snapshot();
                let stored = unpack_keyframe(packed);
                if stored.as_deref() != Some(actual.as_slice()) {
                    if let Some(b) = bar {
                        b.finish_and_clear();
                    }
                    let subsystem = match &stored {
                        None => "keyframe (does not decompress)".to_string(),
                        Some(stored) => {
                            let at = stored.iter().zip(&actual).position(|(a, b)| a != b);
                            let at = at.unwrap_or(stored.len().min(actual.len()));
                            format!("keyframe (snapshot differs from byte {at})")
                        }
                    };
                    let divergence = Divergence {
                        tick: sim.tick().0,
                        expected: hex(hash_bytes(stored.as_deref().unwrap_or_default())),
                        actual: hex(hash_bytes(&actual)),
                        subsystem,
                    };
                    return Ok(VerifyReport::diverged(&sim, (checked, keyframes_checked), divergence));
                }
                keyframes_checked += 1;
            }
        }
        if let Some(b) = &bar {
            if tick % 600 == 0 {
                b.set_position(tick as u64);
            }
        }
    }
    if let Some(b) = bar {
        b.finish_and_clear();
    }
    // `parse` guarantees one hash per interval, so every one was compared; say so if not.
    if checked as usize != body.hashes.len() {
        return Err(ReplayError::Body(format!(
            "only {checked} of {} recorded hashes were compared",
            body.hashes.len()
        )));
    }
    if keyframes_checked as usize != body.keyframes.len() {
        return Err(ReplayError::Body(format!(
            "only {keyframes_checked} of {} keyframes were compared",
            body.keyframes.len()
        )));
    }
    // The end of the race, however it falls between hash ticks.
    let final_tick_checked = body.final_tick_hash.is_some();
    if let Some(expected) = body.final_tick_hash.filter(|h| *h != sim.tick_hash()) {
        let divergence = Divergence {
            tick: sim.tick().0,
            expected: hex(expected),
            actual: hex(sim.tick_hash()),
            subsystem: "the last tick's hash".into(),
        };
        return Ok(VerifyReport::diverged(&sim, (checked, keyframes_checked), divergence));
    }
    let last_check = body
        .hashes
        .last()
        .map(|b| b.tick)
        .max(Some(keyframes_checked * KEYFRAME_TICKS))
        .unwrap_or(0);
    Ok(VerifyReport {
        ticks: sim.tick().0,
        hashes_checked: checked,
        keyframes_checked,
        final_hash: hex(sim.state_hash()),
        divergence: None,
        final_tick_checked,
        unchecked_ticks: if final_tick_checked {
            0
        } else {
            h.ticks - last_check.min(h.ticks)
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Driver;

    fn recorded(ticks: u32) -> (Vec<u8>, Assets) {
        let assets = Assets::embedded().unwrap();
        let desc = SetupDesc {
            track: "arena".into(),
            laps: 1,
            cars: vec![("coupe".into(), false), ("hatch".into(), true)],
            start: StartRules::NONE,
        };
        let setup = assets.setup_of(&desc).unwrap();
        assert_eq!(setup.cars[1].driver, Driver::Bot);
        let mut sim = Sim::new(&setup).unwrap();
        let mut rec = Recorder::new(assets.race_fingerprint(&desc), desc, 30);
        for t in 0..ticks {
            let mut frame = FrameInputs::neutral(2);
            frame.inputs[0] = PlayerInput::pattern(3, 0, t);
            sim.step(&frame);
            rec.record(&frame, &sim);
        }
        (rec.finish(), assets)
    }

    #[test]
    fn a_recorded_race_verifies_and_inputs_are_run_length_coded() {
        let (bytes, assets) = recorded(600);
        let report = verify(&bytes, &assets).unwrap();
        assert!(report.divergence.is_none());
        assert_eq!(
            (report.ticks, report.hashes_checked, report.keyframes_checked),
            (600, 20, 1)
        );
        // 600 ticks x 2 slots x 4 bytes raw; runs make it far smaller (keyframe aside).
        let keyframes: usize = parse(&bytes).unwrap().keyframes.iter().map(|k| k.len() + 3).sum();
        assert!(
            bytes.len() - keyframes < 600 * 8 / 2,
            "{} bytes",
            bytes.len() - keyframes
        );
        let (header, hashes) = info(&bytes).unwrap();
        assert_eq!((header.ticks, hashes), (600, 20));
    }

    #[test]
    fn a_replay_checks_its_own_races_assets_not_the_whole_set() {
        let (bytes, assets) = recorded(120);
        // A track added to the set: the arena race still verifies.
        let mut more = assets.clone();
        let mut extra = more.tracks["circuit"].clone();
        extra.name = "circuit2".into();
        more.tracks.insert(extra.name.clone(), extra);
        assert_ne!(more.fingerprint(), assets.fingerprint());
        assert!(verify(&bytes, &more).unwrap().divergence.is_none());
        // One of its cars changed: refused, naming both fingerprints.
        let mut other = assets.clone();
        other.cars.get_mut("hatch").unwrap().drag += 0.01;
        match verify(&bytes, &other) {
            Err(ReplayError::Assets { recorded, local }) => assert_ne!(recorded, local),
            other => panic!("expected an assets error, got {other:?}"),
        }
    }

    #[test]
    fn every_keyframe_is_checked_and_a_forged_one_is_named() {
        let (bytes, assets) = recorded(1300);
        let body = parse(&bytes).unwrap();
        assert_eq!(body.keyframes.len(), 2, "ticks 600 and 1200");
        let report = verify(&bytes, &assets).unwrap();
        assert_eq!((report.keyframes_checked, report.divergence.map(|d| d.tick)), (2, None));
        // The second keyframe from another state (a consistent file otherwise): verify names it.
        let mut forged = body.clone();
        let mut other = Sim::new(&assets.setup_of(&body.header.setup).unwrap()).unwrap();
        for _ in 0..1200 {
            other.step(&FrameInputs::neutral(2));
        }
        forged.keyframes[1] = lz4_flex::compress_prepend_size(&other.snapshot());
        let report = verify(&Recorder { body: forged }.finish(), &assets).unwrap();
        let d = report.divergence.expect("a forged keyframe passed");
        assert_eq!((d.tick, report.keyframes_checked), (1200, 1));
        assert!(d.subsystem.starts_with("keyframe (snapshot differs"), "{}", d.subsystem);
        // Dropped, or claiming more than the cap: refused on reading, before any allocation.
        let mut dropped = body.clone();
        dropped.keyframes.pop();
        let e = info(&Recorder { body: dropped }.finish()).unwrap_err().to_string();
        assert!(e.contains("1 keyframes recorded, 2 expected"), "{e}");
        let mut huge = body.clone();
        huge.keyframes[0] = [u32::MAX.to_le_bytes().as_slice(), &[0; 8]].concat();
        let e = info(&Recorder { body: huge }.finish()).unwrap_err().to_string();
        assert!(e.contains("claims more than"), "{e}");
        // Garbage that fits the cap: verify says it does not decompress.
        let mut garbage = body;
        garbage.keyframes[0] = [64u32.to_le_bytes().as_slice(), &[0xff; 8]].concat();
        let report = verify(&Recorder { body: garbage }.finish(), &assets).unwrap();
        assert_eq!(report.divergence.unwrap().subsystem, "keyframe (does not decompress)");
    }

    #[test]
    fn truncating_a_recording_keeps_a_valid_prefix() {
        let (bytes, assets) = recorded(300);
        let mut rec = Recorder {
            body: parse(&bytes).unwrap(),
        };
        rec.truncate(&sim_at(&bytes, &assets, 170).unwrap());
        let report = verify(&rec.finish(), &assets).unwrap();
        assert!(report.divergence.is_none());
        assert_eq!((report.ticks, report.hashes_checked), (170, 5));
    }

    #[test]
    fn damaged_or_truncated_replays_give_clear_errors() {
        let (bytes, _) = recorded(120);
        for len in [0, 5, 13, 20, bytes.len() - 1] {
            let e = info(&bytes[..len]).unwrap_err();
            assert!(matches!(e, ReplayError::Truncated { .. }), "{len}: {e}");
        }
        let mut bad = bytes.clone();
        bad[30] ^= 0x10;
        assert!(matches!(info(&bad), Err(ReplayError::Checksum)));
        let mut magic = bytes.clone();
        magic[0] = b'X';
        assert!(matches!(info(&magic), Err(ReplayError::Magic)));
        let mut rng = fastrand::Rng::with_seed(1);
        for _ in 0..300 {
            let mut b = bytes.clone();
            let i = rng.usize(..b.len());
            b[i] = rng.u8(..);
            let _ = info(&b);
        }
    }

    #[test]
    fn a_tampered_hash_is_reported_with_its_tick_and_subsystem() {
        let (bytes, assets) = recorded(300);
        let mut body = parse(&bytes).unwrap();
        // A consistent forgery (the total recomputed from the edited parts) gets as far as
        // the re-simulation, which names the tick and the subsystem.
        let b = &mut body.hashes[4];
        b.cars[1] ^= 1;
        *b = HashBreakdown::combine(b.tick, b.physics, b.cars.clone(), b.race);
        let tampered = Recorder { body }.finish();
        let report = verify(&tampered, &assets).unwrap();
        let d = report.divergence.unwrap();
        assert_eq!((d.tick, d.subsystem.as_str()), (150, "car 1"));
    }

    #[test]
    fn resealed_replays_with_shifted_dropped_or_inconsistent_hashes_fail() {
        let (bytes, assets) = recorded(300);
        assert_eq!(verify(&bytes, &assets).unwrap().hashes_checked, 10);
        let resealed = |change: &dyn Fn(&mut ReplayBody)| {
            let mut body = parse(&bytes).unwrap();
            change(&mut body);
            verify(&Recorder { body }.finish(), &assets)
        };
        let shifted = resealed(&|b| b.hashes[0].tick = 0).unwrap_err().to_string();
        assert!(shifted.contains("hash 0 is of tick 0, expected tick 30"), "{shifted}");
        let dropped = resealed(&|b| {
            b.hashes.remove(3);
        })
        .unwrap_err()
        .to_string();
        assert!(dropped.contains("expected tick 120"), "{dropped}");
        let last_dropped = resealed(&|b| {
            b.hashes.pop();
        })
        .unwrap_err()
        .to_string();
        assert!(
            last_dropped.contains("9 hashes recorded, 10 expected"),
            "{last_dropped}"
        );
        let inconsistent = resealed(&|b| b.hashes[2].total ^= 1).unwrap_err().to_string();
        assert!(
            inconsistent.contains("tick 90: its total does not match its parts"),
            "{inconsistent}"
        );
    }

    #[test]
    fn regression_a_file_resealed_with_no_hashes_and_a_huge_interval_is_refused() {
        // Issue 41: inputs altered after tick 250, the hash interval set to 2^32-1 and the
        // hashes emptied once gave "replay verified: 300 ticks, 0 hashes match".
        let (bytes, assets) = recorded(300);
        let altered = edit_input(&bytes, 0, 250, |i| i.steer = i.steer.saturating_neg()).unwrap();
        let mut body = parse(&altered).unwrap();
        body.header.hash_every = u32::MAX;
        body.hashes.clear();
        let refused = verify(&Recorder { body }.finish(), &assets).unwrap_err().to_string();
        assert!(refused.contains("outside 1..=600"), "{refused}");
    }

    #[test]
    fn regression_an_old_format_file_that_checks_nothing_is_refused() {
        // 300 ticks, one hash every 600: before the last tick's hash (format 5), nothing at all.
        let (bytes, assets) = recorded(300);
        let mut body = parse(&bytes).unwrap();
        body.header.hash_every = 600;
        body.hashes.clear();
        let v5 = Recorder { body }.finish();
        assert!(
            verify(&v5, &assets).unwrap().final_tick_checked,
            "format 5 checks its last tick"
        );
        let v2 = downgrade(&v5, 2).unwrap();
        let refused = verify(&v2, &assets).unwrap_err().to_string();
        assert!(refused.contains("not one hash or keyframe"), "{refused}");
    }

    #[test]
    fn regression_the_end_of_a_race_between_hash_ticks_is_checked() {
        // Hashes at 30, 60 .. 270: before format 5 the last 20 ticks (where a race finishes)
        // were checked by nothing, and an input changed there verified.
        let (bytes, assets) = recorded(290);
        let clean = verify(&bytes, &assets).unwrap();
        assert!(clean.divergence.is_none() && clean.final_tick_checked, "{clean:?}");
        assert_eq!((clean.hashes_checked, clean.unchecked_ticks), (9, 0));
        let altered = edit_input(&bytes, 0, 280, |i| {
            i.steer = i.steer.saturating_neg().saturating_sub(64)
        })
        .unwrap();
        let report = verify(&altered, &assets).unwrap();
        let d = report
            .divergence
            .expect("an input after the last hash tick changes the last tick");
        assert_eq!(d.tick, 290);
        assert!(d.subsystem.contains("last tick"), "{d:?}");
        // An older file says how much of its end no hash covers.
        let old = verify(&downgrade(&bytes, 2).unwrap(), &assets).unwrap();
        assert_eq!((old.final_tick_checked, old.unchecked_ticks), (false, 20));
    }
}
