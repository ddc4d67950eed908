//! lockrace: a deterministic lockstep peer-to-peer racing engine.
#![forbid(unsafe_code)]

pub mod app;
pub mod assets;
pub mod cli;
pub mod sim;
