//! `lockrace bench snapshot`: what a snapshot of a running race costs: its size raw and
//! lz4-compressed (as the resync and late-join chunks and the replays' keyframes carry it), and
//! the medians and 95th percentiles of taking it, compressing, decompressing and restoring it
//! (from the setup, and like a sim of the race one already has). Reads the wall clock
//! (benchmarks only).
//! May import: sim, assets, tools::bench (the reference track), serde, postcard, lz4_flex, std::time.

use std::time::Instant;

use serde::Serialize;

use crate::assets::Assets;
use crate::sim::input::FrameInputs;
use crate::sim::{Driver, Sim};
use crate::tools::bench::{BenchError, REFERENCE_TRACK};

/// Median and 95th percentile of one operation (microseconds).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Spread {
    /// Median.
    pub median_us: f64,
    /// 95th percentile.
    pub p95_us: f64,
}

impl Spread {
    pub(crate) fn of(mut samples: Vec<f64>) -> Spread {
        samples.sort_by(f64::total_cmp);
        let at = |q: f64| samples[((samples.len() - 1) as f64 * q).round() as usize];
        Spread {
            median_us: at(0.5),
            p95_us: at(0.95),
        }
    }
}

/// One row: a race of `cars` bots at `tick`.
#[derive(Clone, Debug, Serialize)]
pub struct SnapshotRow {
    /// Cars in the race.
    pub cars: u8,
    /// The tick the snapshot is of.
    pub tick: u32,
    /// Samples per operation (all runs together).
    pub samples: u32,
    /// Bytes of the snapshot.
    pub raw_bytes: usize,
    /// Bytes lz4-compressed (size prepended, as sent and stored).
    pub lz4_bytes: usize,
    /// `Sim::snapshot`.
    pub save: Spread,
    /// lz4 compression of it.
    pub compress: Spread,
    /// lz4 decompression.
    pub decompress: Spread,
    /// `Sim::restore` (builds the setup's surfaces and car models again).
    pub restore: Spread,
    /// `Sim::restore_like` (reuses a sim of the race: what a resyncing peer and a seeking
    /// viewer do).
    pub restore_like: Spread,
    /// Where the bytes are: each part of rapier's world serialized alone (name, raw bytes,
    /// lz4 bytes), and the rest of the state (cars, bots, race, header) as "other".
    pub parts: Vec<(&'static str, usize, usize)>,
}

/// The snapshot's bytes by part of the state (see [`SnapshotRow::parts`]).
fn parts(sim: &Sim, raw_total: usize) -> Vec<(&'static str, usize, usize)> {
    let world = &sim.physics().world;
    let sized = |bytes: postcard::Result<Vec<u8>>| {
        let bytes = bytes.unwrap_or_default();
        (bytes.len(), lz4_flex::compress_prepend_size(&bytes).len())
    };
    let mut parts: Vec<(&'static str, usize, usize)> = [
        ("bodies", sized(postcard::to_allocvec(&world.bodies))),
        ("colliders", sized(postcard::to_allocvec(&world.colliders))),
        ("broad phase", sized(postcard::to_allocvec(&world.broad_phase))),
        ("narrow phase", sized(postcard::to_allocvec(&world.narrow_phase))),
        ("islands", sized(postcard::to_allocvec(&world.islands))),
    ]
    .into_iter()
    .map(|(name, (raw, lz4))| (name, raw, lz4))
    .collect();
    let counted: usize = parts.iter().map(|p| p.1).sum();
    parts.push(("other", raw_total.saturating_sub(counted), 0));
    parts
}

/// Times every operation `samples` times on a race of each car count, `ticks` ticks in.
pub fn bench_snapshot(cars: &[u8], ticks: u32, samples: u32) -> Result<Vec<SnapshotRow>, BenchError> {
    let assets = Assets::embedded()?;
    let mut rows = Vec::new();
    for &n in cars {
        if n == 0 || n > 16 {
            return Err(BenchError::Sanity(format!("{n} cars: 1..=16 only")));
        }
        let names = ["coupe", "hatch"];
        let slots: Vec<(&str, Driver)> = (0..n as usize).map(|i| (names[i % 2], Driver::Bot)).collect();
        let setup = assets.setup(REFERENCE_TRACK, &slots, 3)?;
        let mut sim = Sim::new(&setup)?;
        let frame = FrameInputs::neutral(n);
        while sim.tick().0 < ticks {
            sim.step(&frame);
        }
        let bytes = sim.snapshot();
        let packed = lz4_flex::compress_prepend_size(&bytes);
        let time = |f: &mut dyn FnMut()| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e6
        };
        let mut spreads: [Vec<f64>; 5] = Default::default();
        let mut check = Ok(());
        for _ in 0..samples {
            spreads[0].push(time(&mut || drop(std::hint::black_box(sim.snapshot()))));
            spreads[1].push(time(&mut || {
                drop(std::hint::black_box(lz4_flex::compress_prepend_size(&bytes)))
            }));
            spreads[2].push(time(&mut || {
                drop(std::hint::black_box(lz4_flex::decompress_size_prepended(&packed)))
            }));
            spreads[3].push(time(&mut || {
                if let Err(e) = Sim::restore(&setup, &bytes) {
                    check = Err(e);
                }
            }));
            spreads[4].push(time(&mut || match sim.restore_like(&bytes) {
                Ok(s) => drop(std::hint::black_box(s)),
                Err(e) => check = Err(e),
            }));
        }
        check.map_err(|e| BenchError::Snapshot(e.to_string()))?;
        let [save, compress, decompress, restore, restore_like] = spreads.map(Spread::of);
        rows.push(SnapshotRow {
            cars: n,
            tick: sim.tick().0,
            samples,
            raw_bytes: bytes.len(),
            lz4_bytes: packed.len(),
            save,
            compress,
            decompress,
            restore,
            restore_like,
            parts: parts(&sim, bytes.len()),
        });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_small_run_measures_what_it_says() {
        let rows = bench_snapshot(&[1, 2], 20, 3).unwrap();
        assert_eq!(rows.len(), 2);
        for r in &rows {
            assert_eq!((r.tick, r.samples), (20, 3));
            assert!(r.lz4_bytes > 0 && r.lz4_bytes < r.raw_bytes, "{r:?}");
            // Something was timed (p95 >= median holds by construction: it proved nothing).
            assert!(r.save.median_us > 0.0 && r.save.p95_us.is_finite(), "{r:?}");
        }
        assert!(rows[1].raw_bytes > rows[0].raw_bytes, "a second car adds state");
        assert!(bench_snapshot(&[0], 20, 1).is_err());
    }
}
