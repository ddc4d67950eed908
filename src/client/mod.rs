//! What a player runs: the game thread that drives a local or LAN race and publishes what the
//! window shows, the settings and controls, and (feature `render`) the window and its egui
//! screens (`ui`).
//! May import: peer, net, sim, transport, assets, render, record (the replay player).

pub mod controls;
pub mod game;
#[cfg(feature = "render")]
pub mod replay_library;
pub mod replay_viewer;
pub mod settings;
#[cfg(feature = "render")]
pub mod telemetry;
#[cfg(feature = "render")]
pub mod time_trial;
#[cfg(feature = "render")]
pub mod ui;
pub mod view;
#[cfg(feature = "render")]
#[cfg_attr(docsrs, doc(cfg(feature = "render")))]
pub mod window;
