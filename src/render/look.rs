//! How the scene is drawn ([`Look`]: samples a pixel, shadows, detail), the look each
//! adapter gets by default, and a look asked for on the command line ([`LookChoice`]).
//! May import: wgpu, serde, render::error.

use crate::render::error::RenderError;

/// How the scene is drawn. What a GPU does in well under a millisecond costs a software
/// rasterizer a lot: llvmpipe on 2 cores, 1280x720, `lockrace bench render` (p50): 20 ms with
/// nothing, 29 with the detail, 38 with the shadows, 49 with both and 138 with 4 samples a pixel
/// as well.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct Look {
    /// Samples a pixel: 4 multisamples the edges, 1 does not.
    pub samples: u32,
    /// The sun's shadows (a shadow map).
    pub shadows: bool,
    /// The shading: sky and ground light, gloss, and each material's grain, patches and
    /// stripes; without it, plain sunlight on flat colours.
    pub detail: bool,
}

impl Look {
    /// Everything: what a GPU gets.
    pub const FULL: Look = Look {
        samples: 4,
        shadows: true,
        detail: true,
    };
    /// The fastest: what a software rasterizer gets by default.
    pub const FAST: Look = Look {
        samples: 1,
        shadows: false,
        detail: false,
    };

    /// The look for `adapter`: [`Look::FULL`] on a GPU, [`Look::FAST`] on a CPU (software)
    /// adapter.
    pub fn for_adapter(adapter: &wgpu::AdapterInfo) -> Look {
        if adapter.device_type == wgpu::DeviceType::Cpu {
            Look::FAST
        } else {
            Look::FULL
        }
    }

    /// Checks the sample count (1 or 4: what every adapter offers for the formats used).
    pub fn validated(self) -> Result<Look, RenderError> {
        if [1, 4].contains(&self.samples) {
            Ok(self)
        } else {
            Err(RenderError::Samples(self.samples))
        }
    }
}

/// A look asked for: a whole look, or the adapter's ([`Look::for_adapter`]), with any of its
/// parts overridden (`lockrace render --look fast --shadows true`, say).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LookChoice {
    /// The look to start from; `None`: the adapter's.
    pub look: Option<Look>,
    /// Samples a pixel instead of the look's.
    pub samples: Option<u32>,
    /// Shadows on or off instead of the look's.
    pub shadows: Option<bool>,
    /// Detail on or off instead of the look's.
    pub detail: Option<bool>,
    /// The scene drawn at this percent of the image's sides and stretched over it, 50..=100
    /// (`render::upscale`); `None`: 100 (a window: its settings').
    pub render_scale: Option<u8>,
}

impl LookChoice {
    /// Exactly `look`, whatever the adapter.
    pub fn exactly(look: Look) -> LookChoice {
        LookChoice {
            look: Some(look),
            ..LookChoice::default()
        }
    }

    /// The look this choice makes on `adapter` (the sample count checked).
    pub fn resolve(&self, adapter: &wgpu::AdapterInfo) -> Result<Look, RenderError> {
        let base = self.look.unwrap_or_else(|| Look::for_adapter(adapter));
        Look {
            samples: self.samples.unwrap_or(base.samples),
            shadows: self.shadows.unwrap_or(base.shadows),
            detail: self.detail.unwrap_or(base.detail),
        }
        .validated()
    }
}
