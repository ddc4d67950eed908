//! Allocation counting for `lockrace bench sim`: how many allocations a tick makes. The
//! `lockrace` binary installs a global allocator that calls [`count_one`] (the unsafe part
//! lives there: this library has no `unsafe`); a library user who installs none reads no
//! count ([`installed`] is false), never a false zero. One relaxed atomic add per allocation.
//! May import: std::sync::atomic.

use std::sync::atomic::{AtomicU64, Ordering};

static ALLOCATIONS: AtomicU64 = AtomicU64::new(0);

/// Counts one allocation or reallocation (called by the binary's global allocator).
#[inline]
pub fn count_one() {
    ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
}

/// Allocations and reallocations counted so far in this process.
pub fn allocations() -> u64 {
    ALLOCATIONS.load(Ordering::Relaxed)
}

/// Whether this process counts its allocations (an allocation moves the count).
pub fn installed() -> bool {
    let before = allocations();
    let probe = std::hint::black_box(Box::new(0u64));
    drop(probe);
    allocations() != before
}
