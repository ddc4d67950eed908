//! A render scale: the scene drawn into a smaller image of its own, then stretched over the
//! frame with bilinear filtering (the HUD is drawn afterwards, at the frame's own size). Why:
//! a frame's cost on a software rasterizer (llvmpipe, 2 cores) is mostly per pixel, 13 ms at
//! 1280x720 against 8 ms at 960x540 for the fast look, and a slow GPU at a high resolution
//! with the full look is bound the same way; the players choose sharpness or frame rate.
//! May import: wgpu, render::{gpu, flat, texture}.

use crate::render::flat;
use crate::render::gpu::{ScenePipeline, Targets};
use crate::render::texture::target_texture;

/// Smallest render scale, in percent of the frame's width and height.
pub const MIN_SCALE_PERCENT: u8 = 50;
/// Largest: the frame's own size (no upscaling).
pub const MAX_SCALE_PERCENT: u8 = 100;

const SHADER: &str = r#"
@group(0) @binding(0) var scene: texture_2d<f32>;
@group(0) @binding(1) var scene_sampler: sampler;

struct Out { @builtin(position) position: vec4<f32>, @location(0) uv: vec2<f32> };

// One triangle over the whole frame.
@vertex
fn vs(@builtin(vertex_index) k: u32) -> Out {
    let uv = vec2<f32>(f32((k << 1u) & 2u), f32(k & 2u));
    var out: Out;
    out.position = vec4<f32>(uv.x * 2.0 - 1.0, 1.0 - uv.y * 2.0, 0.0, 1.0);
    out.uv = uv;
    return out;
}

@fragment
fn fs(in: Out) -> @location(0) vec4<f32> {
    return textureSample(scene, scene_sampler, in.uv);
}
"#;

/// The size of the scene's image for a `full` frame at `percent` of its sides (clamped to
/// [`MIN_SCALE_PERCENT`]..=[`MAX_SCALE_PERCENT`]), at least a pixel a side.
pub fn scaled_size(full: (u32, u32), percent: u8) -> (u32, u32) {
    let p = u64::from(percent.clamp(MIN_SCALE_PERCENT, MAX_SCALE_PERCENT));
    let side = |v: u32| ((u64::from(v) * p).div_ceil(100) as u32).max(1);
    (side(full.0), side(full.1))
}

/// The scene's smaller image, its depth (and multisampled colour), and the pass that
/// stretches it over a frame.
pub struct Upscaler {
    percent: u8,
    size: (u32, u32),
    view: wgpu::TextureView,
    targets: Targets,
    pipeline: wgpu::RenderPipeline,
    bind_group: wgpu::BindGroup,
}

impl Upscaler {
    /// For frames of `full` size in `format`, the scene at `percent` of their sides (clamped
    /// to 50..=100) with `samples` a pixel; `None` at 100 % (the scene goes straight into the
    /// frame).
    pub fn new(
        device: &wgpu::Device,
        format: wgpu::TextureFormat,
        full: (u32, u32),
        percent: u8,
        samples: u32,
    ) -> Option<Upscaler> {
        let percent = percent.clamp(MIN_SCALE_PERCENT, MAX_SCALE_PERCENT);
        if percent == MAX_SCALE_PERCENT {
            return None;
        }
        let size = scaled_size(full, percent);
        let usage = wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING;
        let texture = target_texture(device, "scaled scene", size, format, usage, 1);
        let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("upscale"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let layout = flat::texture_layout(device, "upscale");
        let sampler = flat::linear_sampler(device, "upscale");
        let bind_group = flat::texture_group(device, "upscale", &layout, &view, &sampler);
        // The scaled image and the frame share a format: sampled and written back, an sRGB
        // format decodes and encodes alike. Every pixel is written over, nothing blended.
        let pipeline = flat::flat_pipeline(device, "upscale", &shader, &[&layout], &[], (format, None), "fs");
        Some(Upscaler {
            percent,
            size,
            view,
            targets: Targets::new(device, format, size, samples),
            pipeline,
            bind_group,
        })
    }

    /// The render scale, in percent.
    pub fn percent(&self) -> u8 {
        self.percent
    }

    /// The scene's image size.
    pub fn size(&self) -> (u32, u32) {
        self.size
    }

    /// Records `scene`'s prepared frame into the smaller image (`draw_scene` false: only the
    /// sky's clear), then stretches it over `target`, every pixel of it.
    pub fn encode(
        &self,
        scene: &ScenePipeline,
        encoder: &mut wgpu::CommandEncoder,
        target: &wgpu::TextureView,
        draw_scene: bool,
    ) {
        scene.encode(encoder, &self.view, &self.targets, draw_scene);
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("upscale"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: target,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    // Every pixel is written: nothing to load.
                    load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: None,
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        });
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.draw(0..3, 0..1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scaled_size_rounds_up_and_stays_within_half_and_whole() {
        assert_eq!(scaled_size((1280, 720), 75), (960, 540));
        assert_eq!(scaled_size((1280, 720), 50), (640, 360));
        assert_eq!(scaled_size((1281, 721), 50), (641, 361));
        assert_eq!(scaled_size((1280, 720), 10), (640, 360), "below the least: half");
        assert_eq!(scaled_size((1280, 720), 255), (1280, 720), "above the most: whole");
        assert_eq!(scaled_size((1, 1), 50), (1, 1));
        assert_eq!(scaled_size((u32::MAX, 3), 99), (4_252_017_623, 3));
    }
}
