//! Snapshot format: a fixed-width little-endian header followed by the postcard bytes of the
//! simulation state. Version 1 is the whole state (rapier's world with it; its pipelines are
//! scratch, and its serde skips them), valid at any tick. Version 2 is the compact form of a
//! canonical tick (`sim::canonical`): the sim's state in the middle of the step to that tick,
//! with only what evolves of each moving body; a restore rebuilds the world and finishes the
//! step.
//!
//! ```text
//! offset size field
//!      0    8 magic "LRSNAP\0\0"
//!      8    2 format version (u16): 1 whole, 2 compact
//!     10    2 reserved, zero
//!     12    4 tick (u32)
//!     16    8 setup fingerprint (u64): the race setup the state belongs to
//!     24    4 payload length (u32)
//!     28    8 payload xxh3 (u64)
//!     36    . payload: postcard(SimState)
//! ```
//! May import: postcard, serde, thiserror, sim::hash.

use thiserror::Error;

use crate::sim::hash::hash_bytes;

/// The snapshot magic.
pub const MAGIC: [u8; 8] = *b"LRSNAP\0\0";
/// The format version of a whole state.
pub const FORMAT_VERSION: u16 = 1;
/// The format version of a canonical tick's compact state.
pub const COMPACT_VERSION: u16 = 2;
/// Header length in bytes.
pub const HEADER_LEN: usize = 36;
/// Largest payload a snapshot may carry (bytes); a bigger claim is refused before reading.
pub const MAX_PAYLOAD: usize = 64 * 1024 * 1024;

/// Why a snapshot could not be restored.
#[derive(Debug, Error, PartialEq)]
pub enum SnapshotError {
    /// Fewer bytes than a header.
    #[error("snapshot is truncated: {len} bytes, the header alone is {HEADER_LEN}")]
    Truncated {
        /// Bytes given.
        len: usize,
    },
    /// Not a snapshot.
    #[error("not a lockrace snapshot (bad magic)")]
    BadMagic,
    /// A version this build does not read.
    #[error(
        "snapshot format version {found} is not supported (this build reads {FORMAT_VERSION} and {COMPACT_VERSION})"
    )]
    Version {
        /// Version found.
        found: u16,
    },
    /// Payload length disagrees with the bytes given, or exceeds the cap.
    #[error(
        "snapshot payload length {claimed} does not match the {available} bytes after the header (cap {MAX_PAYLOAD})"
    )]
    Length {
        /// Length in the header.
        claimed: usize,
        /// Bytes after the header.
        available: usize,
    },
    /// Checksum mismatch: the payload was damaged.
    #[error("snapshot payload checksum mismatch (damaged data)")]
    Checksum,
    /// Taken from a different race setup.
    #[error("snapshot belongs to race setup {found:016x}, not {expected:016x}")]
    Setup {
        /// Fingerprint in the snapshot.
        found: u64,
        /// Fingerprint of the setup restoring it.
        expected: u64,
    },
    /// The payload did not decode.
    #[error("snapshot payload does not decode: {0}")]
    Decode(String),
    /// Bytes after the encoded state (a padded snapshot or keyframe is not the state it was).
    #[error("snapshot payload has {0} bytes after its state")]
    Trailing(usize),
    /// The payload decoded but does not fit the setup.
    #[error("snapshot state does not fit the race setup: {0}")]
    Inconsistent(String),
}

/// The header fields.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    /// Tick of the state.
    pub tick: u32,
    /// Setup fingerprint.
    pub setup: u64,
    /// The compact form (version 2) rather than the whole state (version 1).
    pub compact: bool,
}

/// The value a payload encodes, which must be the whole payload: bytes after it are refused.
pub(crate) fn decode_whole<T: serde::de::DeserializeOwned>(payload: &[u8]) -> Result<T, SnapshotError> {
    let (value, rest) = postcard::take_from_bytes(payload).map_err(|e| SnapshotError::Decode(e.to_string()))?;
    if !rest.is_empty() {
        return Err(SnapshotError::Trailing(rest.len()));
    }
    Ok(value)
}

/// Frames a payload with the header.
pub fn frame(header: Header, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(HEADER_LEN + payload.len());
    out.extend_from_slice(&MAGIC);
    let version = if header.compact {
        COMPACT_VERSION
    } else {
        FORMAT_VERSION
    };
    out.extend_from_slice(&version.to_le_bytes());
    out.extend_from_slice(&0u16.to_le_bytes());
    out.extend_from_slice(&header.tick.to_le_bytes());
    out.extend_from_slice(&header.setup.to_le_bytes());
    out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
    out.extend_from_slice(&hash_bytes(payload).to_le_bytes());
    out.extend_from_slice(payload);
    out
}

/// Whether `bytes` are framed as a compact snapshot (version 2); nothing else is checked.
pub fn is_compact(bytes: &[u8]) -> bool {
    bytes.len() >= HEADER_LEN && bytes[..8] == MAGIC && u16_at(bytes, 8) == COMPACT_VERSION
}

fn u16_at(b: &[u8], at: usize) -> u16 {
    u16::from_le_bytes([b[at], b[at + 1]])
}
fn u32_at(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}
fn u64_at(b: &[u8], at: usize) -> u64 {
    let mut a = [0u8; 8];
    a.copy_from_slice(&b[at..at + 8]);
    u64::from_le_bytes(a)
}

/// Checks the header and checksum; returns the header and the payload.
pub fn unframe(bytes: &[u8], expected_setup: u64) -> Result<(Header, &[u8]), SnapshotError> {
    if bytes.len() < HEADER_LEN {
        return Err(SnapshotError::Truncated { len: bytes.len() });
    }
    if bytes[..8] != MAGIC {
        return Err(SnapshotError::BadMagic);
    }
    let version = u16_at(bytes, 8);
    if version != FORMAT_VERSION && version != COMPACT_VERSION {
        return Err(SnapshotError::Version { found: version });
    }
    let header = Header {
        tick: u32_at(bytes, 12),
        setup: u64_at(bytes, 16),
        compact: version == COMPACT_VERSION,
    };
    let claimed = u32_at(bytes, 24) as usize;
    let payload = &bytes[HEADER_LEN..];
    if claimed != payload.len() || claimed > MAX_PAYLOAD {
        return Err(SnapshotError::Length {
            claimed,
            available: payload.len(),
        });
    }
    if hash_bytes(payload) != u64_at(bytes, 28) {
        return Err(SnapshotError::Checksum);
    }
    if header.setup != expected_setup {
        return Err(SnapshotError::Setup {
            found: header.setup,
            expected: expected_setup,
        });
    }
    Ok((header, payload))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_round_trips_and_damage_is_caught() {
        let h = Header {
            tick: 77,
            setup: 0xabcdef,
            compact: false,
        };
        let framed = frame(h, b"payload");
        let (back, payload) = unframe(&framed, 0xabcdef).unwrap();
        assert_eq!(back, h);
        assert_eq!(payload, b"payload");
        let mut damaged = framed.clone();
        *damaged.last_mut().unwrap() ^= 1;
        assert_eq!(unframe(&damaged, 0xabcdef), Err(SnapshotError::Checksum));
        assert!(matches!(
            unframe(&framed[..20], 0xabcdef),
            Err(SnapshotError::Truncated { .. })
        ));
        assert!(matches!(
            unframe(&framed[..framed.len() - 1], 0xabcdef),
            Err(SnapshotError::Length { .. })
        ));
        assert!(matches!(unframe(&framed, 1), Err(SnapshotError::Setup { .. })));
        let mut bad = framed.clone();
        bad[0] = b'X';
        assert_eq!(unframe(&bad, 0xabcdef), Err(SnapshotError::BadMagic));
    }
}
