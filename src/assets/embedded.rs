//! The asset files compiled into the binary, so the program runs anywhere without a data
//! folder: one list per kind, made by `build.rs` from `assets/cars` and `assets/tracks` (a new
//! car is its `.ron` and `.glb` there, and nothing else), plus the surfaces.
//! May import: nothing of the crate.

/// `assets/surfaces.ron`.
pub(crate) const SURFACES: &str = include_str!("../../assets/surfaces.ron");

include!(concat!(env!("OUT_DIR"), "/embedded_assets.rs"));
