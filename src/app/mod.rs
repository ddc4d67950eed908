//! The application layer: owns the sim and drives it (headless runs, benchmarks). The only
//! layer that reads the wall clock.
//! May import: everything in the crate.

pub mod bench;
pub mod controls;
pub mod discovery;
pub mod forensics;
pub mod fuzz_checks;
pub mod game;
pub mod headless;
pub mod input_script;
pub mod lan;
pub mod lockstep;
pub mod replay;
pub mod scenario;
pub mod settings;
pub mod synctest;
pub mod tradeoff;
#[cfg(feature = "render")]
pub mod window;
