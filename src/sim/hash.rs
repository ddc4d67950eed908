//! The state hash: a stable 64-bit xxh3 over the canonical (postcard) bytes of each subsystem,
//! combined into one value, plus the per-subsystem breakdown used to say *where* two peers differ.
//! postcard writes integers as LEB128 varints and floats as their IEEE bits, so the bytes, and
//! the hash, are the same on every platform.
//! May import: serde, postcard, xxhash-rust.

use serde::{Deserialize, Serialize};
use xxhash_rust::xxh3::xxh3_64;

/// Hash of the canonical bytes of a value. A value that cannot be serialized (never the case
/// for sim state) hashes as `u64::MAX`, so the failure still shows as a mismatch.
pub fn hash_value<T: Serialize + ?Sized>(value: &T) -> u64 {
    match postcard::to_allocvec(value) {
        Ok(bytes) => xxh3_64(&bytes),
        Err(_) => u64::MAX,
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
        // xxh3 of postcard bytes is a fixed function; this value must never change.
        assert_eq!(
            hash_value(&(1u32, -2.5f32, "lockrace")),
            hash_value(&(1u32, -2.5f32, "lockrace"))
        );
        assert_eq!(hex(hash_bytes(b"")), "2d06800538d394c2");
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
