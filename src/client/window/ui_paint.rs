//! Draws egui's tessellated meshes with a shader of our own: the vertex colour times the
//! texture, nothing else. Why: egui-wgpu's fragment shader chooses at run time, per draw,
//! between hardware and hand-made bilinear filtering and whether to dither. A GPU branches on
//! such a uniform for free; llvmpipe shades every branch for every pixel, so the hand-made
//! filter's four texel loads and integer wrap arithmetic ran for each HUD pixel. Drawing the
//! race HUD (about 250,000 blended pixels at 1280x720) took 20 ms on two cores that way and
//! about 4 ms this way. egui-wgpu still owns the textures (the font atlas and its updates);
//! this painter only reads them.
//! May import: wgpu, egui, egui-wgpu, render::flat.

use std::collections::BTreeMap;

use crate::render::flat::{self, write_growing};

/// Bytes of one vertex: position and texture coordinate (2 x f32 each, in points), colour
/// (4 x u8, premultiplied sRGB), as egui lays out `epaint::Vertex`.
const VERTEX_BYTES: u64 = 20;

const SHADER: &str = r#"
struct Screen { size_in_points: vec2<f32>, pad: vec2<f32> };
@group(0) @binding(0) var<uniform> screen: Screen;
@group(1) @binding(0) var atlas: texture_2d<f32>;
@group(1) @binding(1) var atlas_sampler: sampler;

struct Out {
    @builtin(position) position: vec4<f32>,
    @location(0) uv: vec2<f32>,
    @location(1) color: vec4<f32>,
};

@vertex
fn vs(@location(0) pos: vec2<f32>, @location(1) uv: vec2<f32>, @location(2) color: vec4<f32>) -> Out {
    var out: Out;
    out.position = vec4<f32>(
        2.0 * pos.x / screen.size_in_points.x - 1.0,
        1.0 - 2.0 * pos.y / screen.size_in_points.y,
        0.0,
        1.0,
    );
    out.uv = uv;
    out.color = color;
    return out;
}

// Into a plain 8-bit target: egui's colours and textures are in gamma space already.
@fragment
fn fs_gamma(in: Out) -> @location(0) vec4<f32> {
    return in.color * textureSample(atlas, atlas_sampler, in.uv);
}

// Into an sRGB target, which encodes on write: the colour goes in linear.
@fragment
fn fs_linear(in: Out) -> @location(0) vec4<f32> {
    let c = in.color * textureSample(atlas, atlas_sampler, in.uv);
    let low = c.rgb / 12.92;
    let high = pow((c.rgb + vec3<f32>(0.055)) / 1.055, vec3<f32>(2.4));
    return vec4<f32>(select(high, low, c.rgb < vec3<f32>(0.04045)), c.a);
}
"#;

/// A pipeline for egui's meshes into targets of one format, and the buffers it fills.
pub struct UiPainter {
    pipeline: wgpu::RenderPipeline,
    texture_layout: wgpu::BindGroupLayout,
    sampler: wgpu::Sampler,
    screen: wgpu::Buffer,
    screen_group: wgpu::BindGroup,
    vertices: Option<(wgpu::Buffer, u64)>,
    indices: Option<(wgpu::Buffer, u64)>,
    /// The draws of the meshes last prepared: index range, texture, scissor rectangle.
    draws: Vec<MeshDraw>,
    /// A bind group per texture the prepared meshes use.
    groups: BTreeMap<TextureKey, wgpu::BindGroup>,
}

/// egui's texture ids, ordered (a `BTreeMap` key).
type TextureKey = (bool, u64);

fn texture_key(id: egui::TextureId) -> TextureKey {
    match id {
        egui::TextureId::Managed(k) => (false, k),
        egui::TextureId::User(k) => (true, k),
    }
}

#[derive(Clone, Copy, Debug)]
struct MeshDraw {
    indices: (u32, u32),
    base_vertex: i32,
    texture: TextureKey,
    scissor: [u32; 4],
}

impl UiPainter {
    /// A painter drawing into targets of `format`, with egui's premultiplied blending.
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> UiPainter {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("ui paint"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let screen_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("ui paint screen"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let texture_layout = flat::texture_layout(device, "ui paint texture");
        let attributes = wgpu::vertex_attr_array![0 => Float32x2, 1 => Float32x2, 2 => Unorm8x4];
        // egui-wgpu's blending: premultiplied colour; alpha as "over".
        let blend = wgpu::BlendState {
            color: wgpu::BlendComponent {
                src_factor: wgpu::BlendFactor::One,
                dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
                operation: wgpu::BlendOperation::Add,
            },
            alpha: wgpu::BlendComponent {
                src_factor: wgpu::BlendFactor::OneMinusDstAlpha,
                dst_factor: wgpu::BlendFactor::One,
                operation: wgpu::BlendOperation::Add,
            },
        };
        let vertices = wgpu::VertexBufferLayout {
            array_stride: VERTEX_BYTES,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &attributes,
        };
        // The fragment entry is chosen once, here: no branch in the shader.
        let fragment = if format.is_srgb() { "fs_linear" } else { "fs_gamma" };
        let pipeline = flat::flat_pipeline(
            device,
            "ui paint",
            &shader,
            &[&screen_layout, &texture_layout],
            &[Some(vertices)],
            (format, Some(blend)),
            fragment,
        );
        let sampler = flat::linear_sampler(device, "ui paint");
        let screen = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("ui paint screen"),
            size: 16,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let screen_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("ui paint screen"),
            layout: &screen_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: screen.as_entire_binding(),
            }],
        });
        UiPainter {
            pipeline,
            texture_layout,
            sampler,
            screen,
            screen_group,
            vertices: None,
            indices: None,
            draws: Vec::new(),
            groups: BTreeMap::new(),
        }
    }

    /// Uploads `primitives` for a `size_in_pixels` target at `pixels_per_point`, with the
    /// textures `renderer` holds (a mesh whose texture it does not hold is left out). Call once
    /// before each [`UiPainter::paint`] of new primitives.
    pub fn prepare(
        &mut self,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        renderer: &egui_wgpu::Renderer,
        primitives: &[egui::ClippedPrimitive],
        size_in_pixels: [u32; 2],
        pixels_per_point: f32,
    ) {
        self.draws.clear();
        self.groups.clear();
        let ppp = if pixels_per_point.is_finite() && pixels_per_point > 0.0 {
            pixels_per_point
        } else {
            1.0
        };
        let [w, h] = size_in_pixels;
        let mut screen = Vec::with_capacity(16);
        for v in [w as f32 / ppp, h as f32 / ppp, 0.0, 0.0] {
            screen.extend_from_slice(&v.to_le_bytes());
        }
        queue.write_buffer(&self.screen, 0, &screen);
        let (mut vertex_bytes, mut index_bytes) = (Vec::new(), Vec::new());
        let (mut vertex_count, mut index_count) = (0u32, 0u32);
        for p in primitives {
            let egui::epaint::Primitive::Mesh(mesh) = &p.primitive else {
                continue; // paint callbacks: the game registers none
            };
            let Some(scissor) = scissor_of(p.clip_rect, ppp, w, h) else {
                continue;
            };
            if mesh.indices.is_empty() || mesh.vertices.len() > u32::MAX as usize / 2 {
                continue;
            }
            let key = texture_key(mesh.texture_id);
            if !self.groups.contains_key(&key) {
                let Some(texture) = renderer.texture(&mesh.texture_id).and_then(|t| t.texture.as_ref()) else {
                    continue;
                };
                let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
                let group = flat::texture_group(device, "ui paint texture", &self.texture_layout, &view, &self.sampler);
                self.groups.insert(key, group);
            }
            for v in &mesh.vertices {
                for f in [v.pos.x, v.pos.y, v.uv.x, v.uv.y] {
                    vertex_bytes.extend_from_slice(&f.to_le_bytes());
                }
                vertex_bytes.extend_from_slice(&v.color.to_array());
            }
            // An index past the mesh's vertices would read another mesh's: clamp it to its own.
            let last = mesh.vertices.len().saturating_sub(1) as u32;
            for i in &mesh.indices {
                index_bytes.extend_from_slice(&(*i).min(last).to_le_bytes());
            }
            let first = index_count;
            index_count += mesh.indices.len() as u32;
            self.draws.push(MeshDraw {
                indices: (first, index_count),
                base_vertex: vertex_count as i32,
                texture: key,
                scissor,
            });
            vertex_count += mesh.vertices.len() as u32;
        }
        // Vertices (20 bytes) and indices (4) keep `write_buffer`'s 4-byte alignment.
        let (vertices, indices) = (wgpu::BufferUsages::VERTEX, wgpu::BufferUsages::INDEX);
        write_growing(
            device,
            queue,
            &mut self.vertices,
            "ui vertices",
            &vertex_bytes,
            vertices,
        );
        write_growing(device, queue, &mut self.indices, "ui indices", &index_bytes, indices);
    }

    /// Draws what was last prepared into `pass` (a pass over a target of the prepared size).
    pub fn paint(&self, pass: &mut wgpu::RenderPass<'_>) {
        let (Some((vertices, _)), Some((indices, _))) = (&self.vertices, &self.indices) else {
            return;
        };
        if self.draws.is_empty() {
            return;
        }
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.screen_group, &[]);
        pass.set_vertex_buffer(0, vertices.slice(..));
        pass.set_index_buffer(indices.slice(..), wgpu::IndexFormat::Uint32);
        for d in &self.draws {
            let Some(group) = self.groups.get(&d.texture) else {
                continue;
            };
            pass.set_bind_group(1, group, &[]);
            let [x, y, sw, sh] = d.scissor;
            pass.set_scissor_rect(x, y, sw, sh);
            pass.draw_indexed(d.indices.0..d.indices.1, d.base_vertex, 0..1);
        }
    }
}

/// A clip rectangle in points as a scissor rectangle `[x, y, width, height]` in pixels within
/// a `w` x `h` target (rounded outward as egui-wgpu does); `None` when nothing of it is left.
fn scissor_of(clip: egui::Rect, ppp: f32, w: u32, h: u32) -> Option<[u32; 4]> {
    let px = |v: f32, max: u32| {
        if v.is_nan() {
            0
        } else {
            (v * ppp).round().clamp(0.0, max as f32) as u32
        }
    };
    let (x0, y0) = (px(clip.min.x, w), px(clip.min.y, h));
    let (x1, y1) = (px(clip.max.x, w), px(clip.max.y, h));
    (x1 > x0 && y1 > y0).then(|| [x0, y0, x1 - x0, y1 - y0])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_clip_rectangle_becomes_pixels_within_the_target_or_nothing() {
        let r = |x0: f32, y0: f32, x1: f32, y1: f32| egui::Rect::from_min_max(egui::pos2(x0, y0), egui::pos2(x1, y1));
        assert_eq!(
            scissor_of(r(10.0, 20.0, 110.0, 70.0), 2.0, 800, 600),
            Some([20, 40, 200, 100])
        );
        assert_eq!(
            scissor_of(r(-50.0, -50.0, 1e9, 1e9), 1.0, 800, 600),
            Some([0, 0, 800, 600])
        );
        assert_eq!(scissor_of(r(900.0, 0.0, 950.0, 10.0), 1.0, 800, 600), None);
        assert_eq!(scissor_of(r(5.0, 5.0, 5.0, 50.0), 1.0, 800, 600), None);
        assert_eq!(
            scissor_of(r(f32::NAN, 0.0, 10.0, 10.0), 1.0, 800, 600),
            Some([0, 0, 10, 10])
        );
        assert_eq!(scissor_of(egui::Rect::NOTHING, 1.0, 800, 600), None);
    }
}
