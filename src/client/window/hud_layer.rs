//! The in-race HUD as a layer: egui draws it into a texture of the window's size at most
//! [`HUD_HZ`] times a second, and every frame lays that texture over the scene with one
//! full-screen triangle. On a software rasterizer, blending egui's tessellated shapes every
//! frame cost more than the whole scene (the window ran at 16 fps on llvmpipe with the fast
//! look, offscreen 49); one textured triangle costs a fraction of that. Menus and screens other
//! than the race still draw egui every frame.
//! May import: wgpu, render::gpu (target textures).

use std::time::{Duration, Instant};

use crate::render::gpu::target_texture;

/// How often the HUD is redrawn in a race (times a second).
pub const HUD_HZ: f32 = 15.0;

const SHADER: &str = r#"
@group(0) @binding(0) var hud: texture_2d<f32>;

@vertex fn vs(@builtin(vertex_index) k: u32) -> @builtin(position) vec4<f32> {
    let xy = vec2<f32>(f32((k << 1u) & 2u), f32(k & 2u)) * 2.0 - 1.0;
    return vec4<f32>(xy, 0.0, 1.0);
}

// One texel a pixel, premultiplied: the texture is what egui would have blended over nothing.
@fragment fn fs(@builtin(position) p: vec4<f32>) -> @location(0) vec4<f32> {
    return textureLoad(hud, vec2<i32>(p.xy), 0);
}
"#;

/// The HUD's texture and the pipeline that lays it over a frame.
pub struct HudLayer {
    format: wgpu::TextureFormat,
    size: (u32, u32),
    view: wgpu::TextureView,
    layout: wgpu::BindGroupLayout,
    bind_group: wgpu::BindGroup,
    pipeline: wgpu::RenderPipeline,
    drawn_at: Option<Instant>,
}

impl HudLayer {
    /// A layer for a window of `format` and `size` (pixels).
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat, size: (u32, u32)) -> HudLayer {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("hud layer"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::FRAGMENT,
                ty: wgpu::BindingType::Texture {
                    sample_type: wgpu::TextureSampleType::Float { filterable: false },
                    view_dimension: wgpu::TextureViewDimension::D2,
                    multisampled: false,
                },
                count: None,
            }],
        });
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("hud layer"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("hud layer"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        // Premultiplied "over", as egui blends.
        let over = wgpu::BlendComponent {
            src_factor: wgpu::BlendFactor::One,
            dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
            operation: wgpu::BlendOperation::Add,
        };
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("hud layer"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format,
                    blend: Some(wgpu::BlendState { color: over, alpha: over }),
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: None,
            multisample: wgpu::MultisampleState::default(),
            multiview_mask: None,
            cache: None,
        });
        let (view, bind_group) = texture(device, &layout, format, size);
        HudLayer {
            format,
            size,
            view,
            layout,
            bind_group,
            pipeline,
            drawn_at: None,
        }
    }

    /// Whether the HUD must be drawn again now: never drawn, older than 1/[`HUD_HZ`] s, or the
    /// window's size changed (the texture is remade then).
    pub fn due(&mut self, device: &wgpu::Device, now: Instant, size: (u32, u32)) -> bool {
        if size != self.size {
            (self.view, self.bind_group) = texture(device, &self.layout, self.format, size);
            self.size = size;
            self.drawn_at = None;
        }
        let period = Duration::from_secs_f32(1.0 / HUD_HZ);
        self.drawn_at.is_none_or(|at| now.duration_since(at) >= period)
    }

    /// Where egui draws the HUD (cleared to transparent first); `now` is when.
    pub fn target(&mut self, now: Instant) -> &wgpu::TextureView {
        self.drawn_at = Some(now);
        &self.view
    }

    /// Forgets the drawn HUD (out of a race), so the next race draws it before laying it.
    pub fn invalidate(&mut self) {
        self.drawn_at = None;
    }

    /// Lays the HUD over what `target` holds.
    pub fn composite(&self, encoder: &mut wgpu::CommandEncoder, target: &wgpu::TextureView) {
        let mut pass = encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("hud layer"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view: target,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Load,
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

fn texture(
    device: &wgpu::Device,
    layout: &wgpu::BindGroupLayout,
    format: wgpu::TextureFormat,
    size: (u32, u32),
) -> (wgpu::TextureView, wgpu::BindGroup) {
    let texture = target_texture(
        device,
        "hud layer",
        (size.0.max(1), size.1.max(1)),
        format,
        wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING,
        1,
    );
    let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("hud layer"),
        layout,
        entries: &[wgpu::BindGroupEntry {
            binding: 0,
            resource: wgpu::BindingResource::TextureView(&view),
        }],
    });
    (view, bind_group)
}
