//! [`RenderError`]: why rendering failed, for every part of the renderer (a leaf: the
//! pipeline, the looks and the read-back all report with it).
//! May import: thiserror.

use thiserror::Error;

/// Why rendering failed.
#[derive(Debug, Error)]
pub enum RenderError {
    /// No adapter at all (no GPU and no software Vulkan).
    #[error("no graphics adapter found ({0}); install a Vulkan driver (software: mesa-vulkan-drivers) or use the headless commands (sim, demo)")]
    NoAdapter(String),
    /// The adapter refused a device.
    #[error("the graphics adapter refused a device: {0}")]
    Device(String),
    /// Reading the image back failed.
    #[error("reading the frame back failed: {0}")]
    Readback(String),
    /// Size out of range.
    #[error("image size {0}x{1} is outside 16..=8192")]
    Size(u32, u32),
    /// A sample count other than 1 or 4.
    #[error("{0} samples a pixel: 1 (no multisampling) or 4")]
    Samples(u32),
    /// Writing the PNG failed.
    #[error("{0}")]
    Png(String),
    /// A window's surface could not be drawn into.
    #[error("window: {0}")]
    Surface(String),
}
