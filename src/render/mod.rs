//! Rendering: what to draw from a sim (`scene`, CPU only), the car models (`model`), the
//! trackside scenery (`scenery`), skid marks and tyre smoke (`marks`) and cameras (`camera`), always built (the offline sound mix
//! hears the race from the chase camera); the wgpu renderer
//! (`gpu`), `offscreen`, a window's `surface`, its `overlay` (the HUD's layer) and its render
//! scale (`upscale`) need the feature `render`. Rendering reads the sim and never
//! changes it. `offscreen` renders a bot race at a tick into a PNG (`lockrace render`) and
//! checks images.
//! May import: sim, assets, glam, wgpu, winit, png, pollster.

pub mod camera;
#[cfg(feature = "render")]
#[cfg_attr(docsrs, doc(cfg(feature = "render")))]
pub mod error;
#[cfg(feature = "render")]
pub(crate) mod flat;
#[cfg(feature = "render")]
pub(crate) mod gpu;
#[cfg(feature = "render")]
#[cfg_attr(docsrs, doc(cfg(feature = "render")))]
pub mod image;
#[cfg(feature = "render")]
pub(crate) mod look;
pub(crate) mod marks;
pub(crate) mod mesh;
pub(crate) mod model;
#[cfg(feature = "render")]
pub(crate) mod offscreen;
#[cfg(feature = "render")]
pub(crate) mod overlay;
#[cfg(feature = "render")]
pub(crate) mod readback;
#[cfg(feature = "render")]
#[cfg_attr(docsrs, doc(cfg(feature = "render")))]
pub mod renderer;
pub mod scene;
pub(crate) mod scenery;
#[cfg(feature = "render")]
pub(crate) mod shadow;
#[cfg(feature = "render")]
#[cfg_attr(docsrs, doc(cfg(feature = "render")))]
pub mod surface;
#[cfg(feature = "render")]
pub(crate) mod texture;
#[cfg(feature = "render")]
pub(crate) mod upscale;
