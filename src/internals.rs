//! The crate's insides, for its own binary, tests, fuzz targets and benchmarks: not API.
//!
//! A game embeds lockrace through the documented modules (`sim`'s `Sim` and views, `assets`,
//! `net::session`, `peer`, `transport`, `record::replay`, `render`, `audio`). What they are
//! built from (the physics and vehicle model, bots, hashing and snapshots, the wire codecs and
//! channel security, the road builder, the renderer's pipelines, the window and its screens,
//! the sound's synthesis) is crate-private, and reachable from outside only here, at the same
//! path under `internals` (`lockrace::internals::sim::vehicle` is the crate's
//! `sim::vehicle`). Nothing here is stable; it is hidden from the docs and from
//! `docs/public-api.txt`.
//! May import: everything in the crate (it only re-exports).

/// The application: the game thread, the window and its screens, settings and controls.
pub mod client {
    pub use crate::client::*;
}

/// The asset loader's insides.
pub mod assets {
    /// The road builder: centre line, cross-section, mesh and roadside scenery.
    pub mod road {
        pub use crate::assets::road::*;
    }
    /// The track file's format.
    pub mod track_file {
        pub use crate::assets::track_file::*;
    }
}

/// The sound's insides (feature `audio`).
#[cfg(feature = "audio")]
pub mod audio {
    /// The sound card.
    pub mod device {
        pub use crate::audio::device::*;
    }
    /// Filters and oscillators.
    pub mod dsp {
        pub use crate::audio::dsp::*;
    }
    /// One-shot effects.
    pub mod effects {
        pub use crate::audio::effects::*;
    }
    /// The engine synthesizer.
    pub mod engine {
        pub use crate::audio::engine::*;
    }
    /// The mixer.
    pub mod mixer {
        pub use crate::audio::mixer::*;
    }
    /// A bot race rendered into a WAV.
    pub mod offline {
        pub use crate::audio::offline::*;
    }
    /// Views into mix frames.
    pub mod scene {
        pub use crate::audio::scene::*;
    }
    /// Distance, panning and Doppler.
    pub mod space {
        pub use crate::audio::space::*;
    }
}

/// The protocol's insides.
pub mod net {
    /// The admission budgets and cookies.
    pub mod admission {
        pub use crate::net::admission::*;
    }
    /// LAN discovery's messages.
    pub mod discovery {
        pub use crate::net::discovery::*;
    }
    /// The frames' and inputs' compact codes.
    pub mod frame_code {
        pub use crate::net::frame_code::*;
    }
    /// The wire messages.
    pub mod messages {
        pub use crate::net::messages::*;
    }
    /// The sealed pairwise channels.
    pub mod secure {
        pub use crate::net::secure::*;
    }
}

/// The running peer's insides.
pub mod peer {
    /// Answering LAN discovery.
    pub mod discovery {
        pub use crate::peer::discovery::*;
    }
    /// The headless `sim` command's race.
    pub mod headless {
        pub use crate::peer::headless::*;
    }
    /// Scripted inputs.
    pub mod input_script {
        pub use crate::peer::input_script::*;
    }
    /// The predicted sim of rollback.
    pub mod predict {
        pub use crate::peer::predict::*;
    }
}

/// The recorder's insides.
pub mod record {
    /// Desync forensics.
    pub mod forensics {
        pub use crate::record::forensics::*;
    }
    /// Ghost laps.
    pub mod ghost {
        pub use crate::record::ghost::*;
    }
    /// The replay player.
    pub mod player {
        pub use crate::record::player::*;
    }
}

/// The renderer's insides.
pub mod render {
    /// The wgpu device and pipelines (feature `render`).
    #[cfg(feature = "render")]
    pub mod gpu {
        pub use crate::render::gpu::*;
    }
    /// The looks: quality and effects (feature `render`).
    #[cfg(feature = "render")]
    pub mod look {
        pub use crate::render::look::*;
    }
    /// Skid marks and smoke.
    pub mod marks {
        pub use crate::render::marks::*;
    }
    /// Meshes and instances.
    pub mod mesh {
        pub use crate::render::mesh::*;
    }
    /// Car models.
    pub mod model {
        pub use crate::render::model::*;
    }
    /// Offscreen shots, image checks and the render bench (feature `render`).
    #[cfg(feature = "render")]
    pub mod offscreen {
        pub use crate::render::offscreen::*;
    }
    /// The HUD's layer (feature `render`).
    #[cfg(feature = "render")]
    pub mod overlay {
        pub use crate::render::overlay::*;
    }
    /// Reading images back (feature `render`).
    #[cfg(feature = "render")]
    pub mod readback {
        pub use crate::render::readback::*;
    }
    /// Trackside scenery.
    pub mod scenery {
        pub use crate::render::scenery::*;
    }
    /// Shadows (feature `render`).
    #[cfg(feature = "render")]
    pub mod shadow {
        pub use crate::render::shadow::*;
    }
    /// The render scale (feature `render`).
    #[cfg(feature = "render")]
    pub mod upscale {
        pub use crate::render::upscale::*;
    }
}

/// The byte movers' test double.
pub mod transport {
    /// The in-memory network with seeded faults (loss, delay, duplication, partitions).
    pub mod memory {
        pub use crate::transport::memory::*;
    }
}

/// The simulation's insides.
pub mod sim {
    /// The bots.
    pub mod bot {
        pub use crate::sim::bot::*;
    }
    /// The canonical (compact) snapshot.
    pub mod canonical {
        pub use crate::sim::canonical::*;
    }
    /// Capped containers.
    pub mod capped {
        pub use crate::sim::capped::*;
    }
    /// State hashing.
    pub mod hash {
        pub use crate::sim::hash::*;
    }
    /// The rapier world.
    pub mod physics {
        pub use crate::sim::physics::*;
    }
    /// Laps, standings and race types.
    pub mod race {
        pub use crate::sim::race::*;
    }
    /// The start, the grid, respawns and retirements.
    pub mod race_control {
        pub use crate::sim::race_control::*;
    }
    /// Putting a car back on the road.
    pub mod respawn {
        pub use crate::sim::respawn::*;
    }
    /// Solid scenery and its barriers.
    pub mod scenery {
        pub use crate::sim::scenery::*;
    }
    /// A race's description.
    pub mod setup {
        pub use crate::sim::setup::*;
    }
    /// Whole-state snapshots.
    pub mod snapshot {
        pub use crate::sim::snapshot::*;
    }
    /// Surfaces.
    pub mod surface {
        pub use crate::sim::surface::*;
    }
    /// Tracks.
    pub mod track {
        pub use crate::sim::track::*;
    }
    /// Spec validation.
    pub mod validate {
        pub use crate::sim::validate::*;
    }
    /// The vehicle model.
    pub mod vehicle {
        pub use crate::sim::vehicle::*;
    }
}
