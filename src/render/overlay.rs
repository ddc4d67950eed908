//! An overlay: a texture the size of the frame, drawn into now and then (the window's HUD, by
//! egui, at most 15 times a second) and laid over every frame with premultiplied alpha, only
//! where it covers. Why: on a software rasterizer drawing the HUD's feathered dials and panels
//! anew costs about 4 ms of a 1280x720 frame (llvmpipe, 2 cores; 20 ms through egui-wgpu's
//! pipeline); laying the finished texture over costs what its rectangles cover, about 2.5 ms.
//! May import: wgpu, render::{flat, texture}.

/// A rectangle of pixels, `x0..x1` by `y0..y1` (the ends excluded).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PixelRect {
    /// Left edge (included).
    pub x0: u32,
    /// Top edge (included).
    pub y0: u32,
    /// Right edge (excluded).
    pub x1: u32,
    /// Bottom edge (excluded).
    pub y1: u32,
}

impl PixelRect {
    /// Pixels covered.
    pub fn area(&self) -> u64 {
        u64::from(self.x1.saturating_sub(self.x0)) * u64::from(self.y1.saturating_sub(self.y0))
    }

    /// Whether the two share a pixel.
    pub fn overlaps(&self, other: &PixelRect) -> bool {
        self.x0 < other.x1 && other.x0 < self.x1 && self.y0 < other.y1 && other.y0 < self.y1
    }
}

/// Side of the grid's tiles (pixels): what a cover may take in beyond what was drawn.
pub const COVER_TILE: u32 = 16;

/// What an overlay covers, as tiles of [`COVER_TILE`] pixels: mark what is drawn, then take
/// the marked tiles as rectangles that never overlap (the overlay is laid over each pixel
/// once; twice would apply its alpha twice).
#[derive(Clone, Debug)]
pub struct CoverGrid {
    width: u32,
    height: u32,
    columns: u32,
    marked: Vec<bool>,
}

impl CoverGrid {
    /// An empty grid over a `width` x `height` frame.
    pub fn new(width: u32, height: u32) -> CoverGrid {
        let (columns, rows) = (width.div_ceil(COVER_TILE), height.div_ceil(COVER_TILE));
        CoverGrid {
            width,
            height,
            columns,
            marked: vec![false; (columns * rows) as usize],
        }
    }

    /// Marks the tiles that the pixels `x0..x1` by `y0..y1` touch (clipped to the frame; an
    /// empty or non-finite box marks nothing).
    pub fn mark(&mut self, x0: f32, y0: f32, x1: f32, y1: f32) {
        if !(x0.is_finite() && y0.is_finite() && x1.is_finite() && y1.is_finite()) || x1 <= x0 || y1 <= y0 {
            return;
        }
        let clamp = |v: f32, end: u32| v.clamp(0.0, end as f32);
        let (x0, x1) = (clamp(x0, self.width), clamp(x1, self.width));
        let (y0, y1) = (clamp(y0, self.height), clamp(y1, self.height));
        if x1 <= x0 || y1 <= y0 {
            return;
        }
        let tile = COVER_TILE as f32;
        let (c0, c1) = ((x0 / tile) as u32, (x1 / tile).ceil() as u32);
        let (r0, r1) = ((y0 / tile) as u32, (y1 / tile).ceil() as u32);
        for row in r0..r1 {
            let at = (row * self.columns) as usize;
            self.marked[at + c0 as usize..at + c1 as usize].fill(true);
        }
    }

    /// The marked tiles as rectangles that do not overlap: each row's runs of marked tiles,
    /// a run that continues one of the row above with the same ends growing that rectangle.
    pub fn rects(&self) -> Vec<PixelRect> {
        let mut done: Vec<PixelRect> = Vec::new();
        // Rectangles still growing downwards, by their columns.
        let mut open: Vec<(u32, u32, PixelRect)> = Vec::new();
        let rows = self.marked.len() as u32 / self.columns.max(1);
        for row in 0..rows {
            let line = &self.marked[(row * self.columns) as usize..((row + 1) * self.columns) as usize];
            let mut runs = Vec::new();
            let mut c = 0;
            while c < self.columns {
                if line[c as usize] {
                    let start = c;
                    while c < self.columns && line[c as usize] {
                        c += 1;
                    }
                    runs.push((start, c));
                } else {
                    c += 1;
                }
            }
            let (y0, y1) = (row * COVER_TILE, ((row + 1) * COVER_TILE).min(self.height));
            let mut next = Vec::with_capacity(runs.len());
            for (c0, c1) in runs {
                let rect = match open.iter().position(|(a, b, _)| (*a, *b) == (c0, c1)) {
                    Some(k) => {
                        let (_, _, mut r) = open.swap_remove(k);
                        r.y1 = y1;
                        r
                    }
                    None => PixelRect {
                        x0: c0 * COVER_TILE,
                        y0,
                        x1: (c1 * COVER_TILE).min(self.width),
                        y1,
                    },
                };
                next.push((c0, c1, rect));
            }
            done.extend(open.drain(..).map(|(_, _, r)| r));
            open = next;
        }
        done.extend(open.into_iter().map(|(_, _, r)| r));
        done
    }
}

const SHADER: &str = r"
@group(0) @binding(0) var layer: texture_2d<f32>;

@vertex
fn vs(@location(0) p: vec2<f32>) -> @builtin(position) vec4<f32> {
    return vec4<f32>(p, 0.0, 1.0);
}

// The layer is the frame's size: each pixel reads its own texel, no sampling.
@fragment
fn fs(@builtin(position) pos: vec4<f32>) -> @location(0) vec4<f32> {
    return textureLoad(layer, vec2<i32>(pos.xy), 0);
}
";

/// Bytes of one corner of a rectangle (two floats, clip space).
const CORNER_BYTES: u64 = 8;

struct Layer {
    size: (u32, u32),
    view: wgpu::TextureView,
    bind_group: wgpu::BindGroup,
}

/// The overlay's texture, its cover and the pipeline that lays it over a frame.
pub struct Overlay {
    format: wgpu::TextureFormat,
    layout: wgpu::BindGroupLayout,
    pipeline: wgpu::RenderPipeline,
    layer: Option<Layer>,
    corners: Option<(wgpu::Buffer, u64)>,
    corner_count: u32,
    cover: Vec<PixelRect>,
}

impl Overlay {
    /// An overlay for frames of `format` (its texture is of the same format, so whatever draws
    /// into frames draws into it alike).
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> Overlay {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("overlay"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("overlay"),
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
        let attributes = wgpu::vertex_attr_array![0 => Float32x2];
        // Premultiplied "over": what egui's own pipeline does, so a layer drawn by it and laid
        // over matches drawing it straight into the frame.
        let over = wgpu::BlendComponent {
            src_factor: wgpu::BlendFactor::One,
            dst_factor: wgpu::BlendFactor::OneMinusSrcAlpha,
            operation: wgpu::BlendOperation::Add,
        };
        let corners = wgpu::VertexBufferLayout {
            array_stride: CORNER_BYTES,
            step_mode: wgpu::VertexStepMode::Vertex,
            attributes: &attributes,
        };
        let blend = wgpu::BlendState {
            color: over,
            alpha: over,
        };
        let pipeline = crate::render::flat::flat_pipeline(
            device,
            "overlay",
            &shader,
            &[&layout],
            &[Some(corners)],
            (format, Some(blend)),
            "fs",
        );
        Overlay {
            format,
            layout,
            pipeline,
            layer: None,
            corners: None,
            corner_count: 0,
            cover: Vec::new(),
        }
    }

    /// Begins drawing the overlay anew for a `width` x `height` frame: a pass into its texture
    /// (made or remade at that size), cleared to transparent. Draw into it with premultiplied
    /// alpha, then say what it covers ([`Overlay::set_cover`]).
    pub fn begin<'e>(
        &mut self,
        device: &wgpu::Device,
        encoder: &'e mut wgpu::CommandEncoder,
        width: u32,
        height: u32,
    ) -> wgpu::RenderPass<'e> {
        let size = (width.max(1), height.max(1));
        if self.layer.as_ref().is_none_or(|l| l.size != size) {
            let usage = wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::TEXTURE_BINDING;
            let texture = crate::render::texture::target_texture(device, "overlay", size, self.format, usage, 1);
            let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
            let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("overlay"),
                layout: &self.layout,
                entries: &[wgpu::BindGroupEntry {
                    binding: 0,
                    resource: wgpu::BindingResource::TextureView(&view),
                }],
            });
            self.layer = Some(Layer { size, view, bind_group });
            self.cover.clear();
            self.corner_count = 0;
        }
        let view = &self.layer.as_ref().expect("made above").view;
        encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
            label: Some("overlay"),
            color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                view,
                depth_slice: None,
                resolve_target: None,
                ops: wgpu::Operations {
                    load: wgpu::LoadOp::Clear(wgpu::Color::TRANSPARENT),
                    store: wgpu::StoreOp::Store,
                },
            })],
            depth_stencil_attachment: None,
            timestamp_writes: None,
            occlusion_query_set: None,
            multiview_mask: None,
        })
    }

    /// What the overlay covers ([`CoverGrid::rects`] of its texture's size): only these
    /// pixels are laid over frames. Nothing before the first [`Overlay::begin`].
    pub fn set_cover(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, cover: &CoverGrid) {
        let Some(layer) = &self.layer else { return };
        let (w, h) = layer.size;
        if (cover.width, cover.height) != (w, h) {
            return;
        }
        self.cover = cover.rects();
        let mut bytes = Vec::with_capacity(self.cover.len() * 6 * CORNER_BYTES as usize);
        let clip = |x: u32, y: u32| [x as f32 / w as f32 * 2.0 - 1.0, 1.0 - y as f32 / h as f32 * 2.0];
        for r in &self.cover {
            let (a, b, c, d) = (clip(r.x0, r.y0), clip(r.x1, r.y0), clip(r.x1, r.y1), clip(r.x0, r.y1));
            for p in [a, b, c, a, c, d] {
                bytes.extend_from_slice(&p[0].to_le_bytes());
                bytes.extend_from_slice(&p[1].to_le_bytes());
            }
        }
        self.corner_count = (self.cover.len() * 6) as u32;
        if bytes.is_empty() {
            return;
        }
        crate::render::flat::write_growing(
            device,
            queue,
            &mut self.corners,
            "overlay cover",
            &bytes,
            wgpu::BufferUsages::VERTEX,
        );
    }

    /// The rectangles laid over frames now.
    pub fn cover(&self) -> &[PixelRect] {
        &self.cover
    }

    /// Lays the overlay over `target` (a frame of the overlay's size), where it covers.
    pub fn composite(&self, encoder: &mut wgpu::CommandEncoder, target: &wgpu::TextureView) {
        let (Some(layer), Some((corners, _))) = (&self.layer, &self.corners) else {
            return;
        };
        if self.corner_count == 0 {
            return;
        }
        let mut pass = pass_over(encoder, target, "overlay over the frame");
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &layer.bind_group, &[]);
        pass.set_vertex_buffer(0, corners.slice(..u64::from(self.corner_count) * CORNER_BYTES));
        pass.draw(0..self.corner_count, 0..1);
    }
}

/// A render pass that draws over what `target` holds (loaded, then stored), with no depth.
pub fn pass_over<'e>(
    encoder: &'e mut wgpu::CommandEncoder,
    target: &wgpu::TextureView,
    label: &str,
) -> wgpu::RenderPass<'e> {
    encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some(label),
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
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn r(x0: u32, y0: u32, x1: u32, y1: u32) -> PixelRect {
        PixelRect { x0, y0, x1, y1 }
    }

    #[test]
    fn one_box_is_one_rectangle_of_the_tiles_it_touches() {
        let mut grid = CoverGrid::new(320, 200);
        grid.mark(20.0, 10.0, 70.5, 40.0);
        assert_eq!(grid.rects(), vec![r(16, 0, 80, 48)]);
    }

    #[test]
    fn boxes_apart_stay_apart_and_an_l_shape_is_two_rectangles() {
        let mut grid = CoverGrid::new(320, 200);
        grid.mark(0.0, 0.0, 10.0, 10.0);
        grid.mark(200.0, 150.0, 210.0, 160.0);
        let mut rects = grid.rects();
        rects.sort_by_key(|r| (r.y0, r.x0));
        assert_eq!(rects, vec![r(0, 0, 16, 16), r(192, 144, 224, 160)]);
        let mut grid = CoverGrid::new(320, 200);
        grid.mark(0.0, 0.0, 64.0, 16.0);
        grid.mark(0.0, 16.0, 16.0, 64.0);
        let mut rects = grid.rects();
        rects.sort_by_key(|r| (r.y0, r.x0));
        assert_eq!(rects, vec![r(0, 0, 64, 16), r(0, 16, 16, 64)]);
    }

    #[test]
    fn no_two_rectangles_overlap_and_every_marked_pixel_is_covered() {
        // A scatter of boxes from a fixed seed, some past the frame's edges.
        let mut seed = 0x9e37_79b9_u32;
        let mut next = |m: u32| {
            seed ^= seed << 13;
            seed ^= seed >> 17;
            seed ^= seed << 5;
            seed % m
        };
        let (w, h) = (330, 245);
        let mut grid = CoverGrid::new(w, h);
        let boxes: Vec<[u32; 4]> = (0..60)
            .map(|_| {
                let (x, y) = (next(340), next(250));
                [x, y, x + 1 + next(60), y + 1 + next(40)]
            })
            .collect();
        for b in &boxes {
            grid.mark(b[0] as f32, b[1] as f32, b[2] as f32, b[3] as f32);
        }
        let rects = grid.rects();
        for (i, a) in rects.iter().enumerate() {
            assert!(a.x1 <= w && a.y1 <= h, "{a:?} leaves the frame");
            for b in &rects[i + 1..] {
                assert!(!a.overlaps(b), "{a:?} overlaps {b:?}");
            }
        }
        for b in &boxes {
            for y in b[1]..b[3].min(h) {
                for x in b[0]..b[2].min(w) {
                    assert!(
                        rects
                            .iter()
                            .any(|r| (r.x0..r.x1).contains(&x) && (r.y0..r.y1).contains(&y)),
                        "({x}, {y}) of {b:?} is not covered"
                    );
                }
            }
        }
    }

    #[test]
    fn empty_outside_and_non_finite_boxes_mark_nothing() {
        let mut grid = CoverGrid::new(100, 100);
        grid.mark(5.0, 5.0, 5.0, 9.0);
        grid.mark(300.0, 0.0, 400.0, 10.0);
        grid.mark(-50.0, -50.0, -1.0, -1.0);
        grid.mark(f32::NAN, 0.0, 10.0, 10.0);
        grid.mark(0.0, 0.0, f32::INFINITY, 10.0);
        assert!(grid.rects().is_empty());
        grid.mark(90.0, 90.0, 150.0, 150.0);
        assert_eq!(grid.rects(), vec![r(80, 80, 100, 100)]);
    }
}
