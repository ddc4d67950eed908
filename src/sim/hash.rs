//! The state hashes: a stable 64-bit xxh3 over the canonical (postcard) bytes of each subsystem,
//! combined into one value, plus the per-subsystem breakdown used to say *where* two peers differ
//! (the deep hash); and [`StreamHasher`], which feeds those bytes to xxh3 as postcard writes them,
//! so neither hash builds a buffer. postcard writes integers as LEB128 varints and floats as
//! their IEEE bits, so the bytes, and the hashes, are the same on every platform.
//! May import: serde, postcard, xxhash-rust.

use postcard::ser_flavors::Flavor;
use serde::{Deserialize, Serialize};
use xxhash_rust::xxh3::{xxh3_64, Xxh3};

/// Hash of the canonical bytes of a value, streamed (no allocation): the same value as xxh3 of
/// `postcard::to_allocvec(value)`. A value that cannot be serialized (never the case for sim
/// state) hashes as `u64::MAX`, so the failure still shows as a mismatch.
pub fn hash_value<T: Serialize + ?Sized>(value: &T) -> u64 {
    let mut hasher = StreamHasher::new();
    if hasher.value(value) {
        hasher.finish()
    } else {
        u64::MAX
    }
}

/// Bytes gathered before they go to xxh3: postcard writes many one-byte varints, and xxh3's
/// streaming update has a fixed cost per call.
const STREAM_BUFFER: usize = 1024;

/// xxh3 of a byte stream written piecewise: raw bytes and postcard-encoded values. The digest
/// is the one-shot xxh3 of all the bytes in order.
pub struct StreamHasher {
    hasher: Xxh3,
    buffer: [u8; STREAM_BUFFER],
    len: usize,
    failed: bool,
}

impl Default for StreamHasher {
    fn default() -> Self {
        StreamHasher::new()
    }
}

impl StreamHasher {
    /// An empty stream.
    pub fn new() -> StreamHasher {
        StreamHasher {
            hasher: Xxh3::new(),
            buffer: [0; STREAM_BUFFER],
            len: 0,
            failed: false,
        }
    }

    /// Appends raw bytes.
    #[inline]
    pub fn bytes(&mut self, data: &[u8]) {
        // postcard hands over floats and small integers 4 or 8 bytes at a time: copies of a
        // known length compile to plain moves, a general copy to a memmove call.
        match data.len() {
            4 => self.fixed::<4>(data),
            8 => self.fixed::<8>(data),
            _ => self.any(data),
        }
    }

    #[inline]
    fn fixed<const N: usize>(&mut self, data: &[u8]) {
        if self.len + N > STREAM_BUFFER {
            self.flush();
        }
        self.buffer[self.len..self.len + N].copy_from_slice(&data[..N]);
        self.len += N;
    }

    /// Appends a fixed number of raw bytes (`x.to_le_bytes()`, a few flags): a copy of a
    /// length known at compile time, where [`StreamHasher::bytes`] must branch on the length.
    #[inline]
    pub fn array<const N: usize>(&mut self, data: &[u8; N]) {
        self.fixed::<N>(data);
    }

    fn any(&mut self, data: &[u8]) {
        if data.len() <= 5 && self.len + 5 <= STREAM_BUFFER {
            // A varint: a short loop beats a memmove call.
            for (slot, &b) in self.buffer[self.len..self.len + 5].iter_mut().zip(data) {
                *slot = b;
            }
            self.len += data.len();
            return;
        }
        if self.len + data.len() > STREAM_BUFFER {
            self.flush();
            if data.len() > STREAM_BUFFER {
                self.hasher.update(data);
                return;
            }
        }
        self.buffer[self.len..self.len + data.len()].copy_from_slice(data);
        self.len += data.len();
    }

    /// Appends the IEEE bits of floats, little-endian (what postcard writes for them).
    #[inline]
    pub fn floats<const N: usize>(&mut self, values: &[f32; N]) {
        // One room check for the lot, then plain stores.
        if self.len + 4 * N > STREAM_BUFFER {
            self.flush();
        }
        let room = &mut self.buffer[self.len..self.len + 4 * N];
        for (slot, v) in room.chunks_exact_mut(4).zip(values) {
            slot.copy_from_slice(&v.to_bits().to_le_bytes());
        }
        self.len += 4 * N;
    }

    /// Appends each integer's little-endian bytes, in order: the bytes of one `array` call per
    /// value, with one room check per buffer-full instead of one per value (a race's progress
    /// ticks grow with its length).
    pub fn u32s(&mut self, values: &[u32]) {
        let mut rest = values;
        while !rest.is_empty() {
            if self.len + 4 > STREAM_BUFFER {
                self.flush();
            }
            let fit = ((STREAM_BUFFER - self.len) / 4).min(rest.len());
            let (now, later) = rest.split_at(fit);
            let room = &mut self.buffer[self.len..self.len + 4 * fit];
            for (slot, v) in room.chunks_exact_mut(4).zip(now) {
                slot.copy_from_slice(&v.to_le_bytes());
            }
            self.len += 4 * fit;
            rest = later;
        }
    }

    /// Appends the postcard bytes of `value`; false (and the digest poisoned) if it could not be
    /// serialized.
    pub fn value<T: Serialize + ?Sized>(&mut self, value: &T) -> bool {
        // Written as a branch: `self.failed |= !result.is_ok()` left `failed` set after an
        // `Ok` in release builds (docs/determinism.md); the streaming test below catches it.
        if postcard::serialize_with_flavor(value, &mut *self).is_err() {
            self.failed = true;
        }
        !self.failed
    }

    /// The digest (`u64::MAX` if a value could not be serialized).
    pub fn finish(mut self) -> u64 {
        if self.failed {
            return u64::MAX;
        }
        self.flush();
        self.hasher.digest()
    }

    fn flush(&mut self) {
        self.hasher.update(&self.buffer[..self.len]);
        self.len = 0;
    }
}

impl Flavor for &mut StreamHasher {
    type Output = ();

    #[inline]
    fn try_extend(&mut self, data: &[u8]) -> postcard::Result<()> {
        self.bytes(data);
        Ok(())
    }

    #[inline]
    fn try_push(&mut self, data: u8) -> postcard::Result<()> {
        if self.len == STREAM_BUFFER {
            self.flush();
        }
        self.buffer[self.len] = data;
        self.len += 1;
        Ok(())
    }

    fn finalize(self) -> postcard::Result<()> {
        Ok(())
    }
}

/// Hash of raw bytes.
pub fn hash_bytes(bytes: &[u8]) -> u64 {
    xxh3_64(bytes)
}

/// The state hash of one tick, split by subsystem.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct HashBreakdown {
    /// The tick the hashes describe.
    pub tick: u32,
    /// The combined hash.
    pub total: u64,
    /// The rapier world: bodies, colliders, joints, islands, broad and narrow phase.
    pub physics: u64,
    /// Per car (slot order): drivetrain, wheels, controls, its bot, and its chassis pose and velocity.
    pub cars: Vec<u64>,
    /// Checkpoints, laps, finish order.
    pub race: u64,
}

impl HashBreakdown {
    /// Combines subsystem hashes into the total.
    pub fn combine(tick: u32, physics: u64, cars: Vec<u64>, race: u64) -> HashBreakdown {
        let mut bytes = Vec::with_capacity(8 * (cars.len() + 3));
        bytes.extend_from_slice(&tick.to_le_bytes());
        bytes.extend_from_slice(&physics.to_le_bytes());
        for c in &cars {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
        bytes.extend_from_slice(&race.to_le_bytes());
        HashBreakdown {
            tick,
            total: xxh3_64(&bytes),
            physics,
            cars,
            race,
        }
    }

    /// Names the first subsystem in which two breakdowns differ (`None` when equal).
    pub fn first_difference(&self, other: &HashBreakdown) -> Option<String> {
        if self.tick != other.tick {
            return Some(format!("tick ({} vs {})", self.tick, other.tick));
        }
        if self.cars.len() != other.cars.len() {
            return Some(format!("car count ({} vs {})", self.cars.len(), other.cars.len()));
        }
        for (slot, (a, b)) in self.cars.iter().zip(&other.cars).enumerate() {
            if a != b {
                return Some(format!("car {slot}"));
            }
        }
        if self.physics != other.physics {
            return Some("physics world".into());
        }
        if self.race != other.race {
            return Some("race state".into());
        }
        None
    }
}

/// Formats a hash as 16 lowercase hex digits.
pub fn hex(hash: u64) -> String {
    format!("{hash:016x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hash_is_stable_across_releases() {
        // xxh3 of postcard bytes is a fixed function; these values must never change (every
        // golden, replay and peer's hash rests on them).
        assert_eq!(hex(hash_value(&(1u32, -2.5f32, "lockrace"))), "a7f6bd6b7d5c030c");
        assert_eq!(hex(hash_bytes(b"")), "2d06800538d394c2");
    }

    #[test]
    fn streaming_gives_the_one_shot_hash_of_the_same_bytes() {
        // Sizes around the buffer and xxh3's own block sizes.
        for len in [0usize, 1, 16, 17, 128, 129, 240, 241, 255, 256, 257, 1024, 5000] {
            let data: Vec<u8> = (0..len).map(|i| (i * 31 % 251) as u8).collect();
            let mut stream = StreamHasher::new();
            // In uneven pieces, through both entry points.
            let mut rest = &data[..];
            let mut piece = 1;
            while !rest.is_empty() {
                let (a, b) = rest.split_at(piece.min(rest.len()));
                if piece % 2 == 0 {
                    stream.bytes(a);
                } else {
                    for &byte in a {
                        (&mut stream).try_push(byte).unwrap();
                    }
                }
                rest = b;
                piece = piece * 3 % 301 + 1;
            }
            assert_eq!(stream.finish(), xxh3_64(&data), "{len} bytes");
        }
        let value = (7u32, vec![1.5f32; 300], "lockrace", [u64::MAX; 32]);
        assert_eq!(hash_value(&value), xxh3_64(&postcard::to_allocvec(&value).unwrap()));
    }

    #[test]
    fn a_run_of_u32s_hashes_as_its_little_endian_bytes() {
        // Runs that start at every offset in a word and cross the buffer's end.
        for prefix in [0usize, 1, 3, 1021, 1023] {
            for count in [0usize, 1, 255, 256, 257, 700] {
                let values: Vec<u32> = (0..count as u32).map(|i| i.wrapping_mul(0x9E37_79B9)).collect();
                let mut bytes = vec![7u8; prefix];
                bytes.extend(values.iter().flat_map(|v| v.to_le_bytes()));
                let mut stream = StreamHasher::new();
                stream.bytes(&vec![7u8; prefix]);
                stream.u32s(&values);
                assert_eq!(stream.finish(), xxh3_64(&bytes), "{prefix} + {count} values");
            }
        }
    }

    #[test]
    fn first_difference_names_the_subsystem() {
        let a = HashBreakdown::combine(5, 1, vec![2, 3], 4);
        let mut b = a.clone();
        assert_eq!(a.first_difference(&b), None);
        b = HashBreakdown::combine(5, 1, vec![2, 9], 4);
        assert_eq!(a.first_difference(&b).as_deref(), Some("car 1"));
        assert_ne!(a.total, b.total);
    }
}
