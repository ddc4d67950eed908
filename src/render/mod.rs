//! Rendering (feature `render`): what to draw from a sim (`scene`, CPU only), cameras
//! (`camera`), and the wgpu offscreen renderer (`gpu`). Rendering reads the sim and never
//! changes it. `offscreen` renders a bot race at a tick into a PNG (`lockrace render`) and
//! checks images.
//! May import: sim, assets, glam, wgpu, png, pollster.

pub mod camera;
pub mod gpu;
pub mod offscreen;
pub mod scene;
