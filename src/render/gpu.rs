//! The wgpu side: an offscreen renderer (any adapter wgpu finds, software Vulkan included)
//! that draws a [`Scene`] from a [`Camera`] into an RGBA image with a depth buffer and one
//! directional light (Lambert plus ambient).
//! May import: wgpu, pollster, render::{scene, camera}.

use glam::Mat4;
use thiserror::Error;

use crate::render::camera::Camera;
use crate::render::scene::{Scene, SKY_COLOR};

const SHADER: &str = r#"
struct Globals { view_proj: mat4x4<f32>, light: vec4<f32>, eye: vec4<f32>, sky: vec4<f32> };
@group(0) @binding(0) var<uniform> g: Globals;
struct VIn {
    @location(0) pos: vec3<f32>, @location(1) normal: vec3<f32>,
    @location(2) m0: vec4<f32>, @location(3) m1: vec4<f32>, @location(4) m2: vec4<f32>,
    @location(5) m3: vec4<f32>, @location(6) color: vec4<f32>,
};
struct VOut {
    @builtin(position) clip: vec4<f32>, @location(0) n: vec3<f32>, @location(1) color: vec3<f32>,
    @location(2) @interpolate(flat) alpha: f32, @location(3) world: vec3<f32>,
};
@vertex fn vs(v: VIn) -> VOut {
    let m = mat4x4<f32>(v.m0, v.m1, v.m2, v.m3);
    var o: VOut;
    let world = m * vec4<f32>(v.pos, 1.0);
    o.clip = g.view_proj * world;
    o.world = world.xyz;
    o.n = (m * vec4<f32>(v.normal, 0.0)).xyz;
    o.color = v.color.rgb;
    o.alpha = v.color.a;
    return o;
}
@fragment fn fs(i: VOut) -> @location(0) vec4<f32> {
    // See-through (a ghost, alpha 0.5; solid is 1): every other pixel, a checkerboard that
    // needs no blending or sorting. Alpha is flat, never interpolated, and compared with a
    // margin: an interpolated 1.0 comes out a hair below it and punched holes in everything.
    if (i.alpha < 0.75 && ((u32(i.clip.x) + u32(i.clip.y)) & 1u) == 0u) {
        discard;
    }
    let n = normalize(i.n);
    let lit = max(dot(n, -g.light.xyz), 0.0);
    // Distance fog toward the sky from 200 m on, so the far ground meets the sky at a horizon
    // instead of an edge (and near things keep their true colours).
    let fog = clamp((distance(i.world, g.eye.xyz) - 200.0) / 1800.0, 0.0, 1.0) * 0.85;
    return vec4<f32>(mix(i.color * (0.4 + 0.6 * lit), g.sky.rgb, fog), 1.0);
}
"#;

const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Bytes of one instance: a 4x4 matrix and a colour.
const INSTANCE_BYTES: u64 = 80;
/// Bytes of one vertex: position and normal.
const VERTEX_BYTES: u64 = 24;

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
    /// Writing the PNG failed.
    #[error("{0}")]
    Png(String),
    /// A window's surface could not be drawn into.
    #[error("window: {0}")]
    Surface(String),
}

/// An RGBA8 image, rows top to bottom.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image {
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Pixels, 4 bytes each.
    pub rgba: Vec<u8>,
}

impl Image {
    /// The pixel at (x, y).
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = ((y * self.width + x) * 4) as usize;
        [self.rgba[i], self.rgba[i + 1], self.rgba[i + 2], self.rgba[i + 3]]
    }

    /// Writes the image as a PNG file.
    pub fn write_png(&self, path: &std::path::Path) -> Result<(), RenderError> {
        let file = std::fs::File::create(path).map_err(|e| RenderError::Png(format!("{}: {e}", path.display())))?;
        let mut encoder = png::Encoder::new(std::io::BufWriter::new(file), self.width, self.height);
        encoder.set_color(png::ColorType::Rgba);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder
            .write_header()
            .map_err(|e| RenderError::Png(format!("{}: {e}", path.display())))?;
        writer
            .write_image_data(&self.rgba)
            .map_err(|e| RenderError::Png(format!("{}: {e}", path.display())))
    }
}

/// The scene pipeline for one colour format: what the offscreen renderer and the window share.
/// Meshes are uploaded once per [`Scene::meshes`] (`Arc`), instances into a buffer that grows
/// when needed; nothing else is allocated per frame.
pub struct ScenePipeline {
    pipeline: wgpu::RenderPipeline,
    globals: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    meshes: Option<UploadedMeshes>,
    instances: Option<(wgpu::Buffer, u64)>,
    /// (index range, instance range) per draw call of the prepared frame.
    draws: Vec<((u32, u32), (u32, u32))>,
    instance_bytes: Vec<u8>,
    /// The target encodes sRGB: colours are given in linear light.
    srgb: bool,
}

struct UploadedMeshes {
    source: std::sync::Arc<Vec<crate::render::scene::Mesh>>,
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    ranges: Vec<(u32, u32)>,
}

/// The depth format of every scene pass.
pub const DEPTH_FORMAT: wgpu::TextureFormat = DEPTH;

fn buffer_with(
    device: &wgpu::Device,
    queue: &wgpu::Queue,
    label: &str,
    bytes: &[u8],
    usage: wgpu::BufferUsages,
) -> wgpu::Buffer {
    let b = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(label),
        size: (bytes.len() as u64).max(16).next_multiple_of(4),
        usage: usage | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    if !bytes.is_empty() {
        queue.write_buffer(&b, 0, bytes);
    }
    b
}

/// A 2D texture of a size, format and usage.
fn target_texture(
    device: &wgpu::Device,
    label: &str,
    (width, height): (u32, u32),
    format: wgpu::TextureFormat,
    usage: wgpu::TextureUsages,
) -> wgpu::Texture {
    device.create_texture(&wgpu::TextureDescriptor {
        label: Some(label),
        size: wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage,
        view_formats: &[],
    })
}

/// A depth texture view of a size.
pub fn depth_view(device: &wgpu::Device, width: u32, height: u32) -> wgpu::TextureView {
    target_texture(
        device,
        "depth",
        (width, height),
        DEPTH,
        wgpu::TextureUsages::RENDER_ATTACHMENT,
    )
    .create_view(&wgpu::TextureViewDescriptor::default())
}

/// An sRGB-encoded channel in linear light (for sRGB targets, which encode on write).
fn linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

impl ScenePipeline {
    /// The pipeline drawing into `format` targets (with a [`DEPTH_FORMAT`] depth buffer).
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> ScenePipeline {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("scene"),
            source: wgpu::ShaderSource::Wgsl(SHADER.into()),
        });
        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("globals"),
            size: 112,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("globals"),
            entries: &[wgpu::BindGroupLayoutEntry {
                binding: 0,
                visibility: wgpu::ShaderStages::VERTEX_FRAGMENT,
                ty: wgpu::BindingType::Buffer {
                    ty: wgpu::BufferBindingType::Uniform,
                    has_dynamic_offset: false,
                    min_binding_size: None,
                },
                count: None,
            }],
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("globals"),
            layout: &layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: globals.as_entire_binding(),
            }],
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("scene"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let vertex_attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
        let instance_attributes =
            wgpu::vertex_attr_array![2 => Float32x4, 3 => Float32x4, 4 => Float32x4, 5 => Float32x4, 6 => Float32x4];
        let pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("scene"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &shader,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[
                    Some(wgpu::VertexBufferLayout {
                        array_stride: VERTEX_BYTES,
                        step_mode: wgpu::VertexStepMode::Vertex,
                        attributes: &vertex_attributes,
                    }),
                    Some(wgpu::VertexBufferLayout {
                        array_stride: INSTANCE_BYTES,
                        step_mode: wgpu::VertexStepMode::Instance,
                        attributes: &instance_attributes,
                    }),
                ],
            },
            // Closed meshes are wound counter-clockwise from outside and track meshes carry
            // both windings, so back faces can go: on software rasterizers fill is the cost.
            primitive: wgpu::PrimitiveState {
                cull_mode: Some(wgpu::Face::Back),
                ..wgpu::PrimitiveState::default()
            },
            depth_stencil: Some(wgpu::DepthStencilState {
                format: DEPTH,
                depth_write_enabled: Some(true),
                // Reversed depth (see `Camera::view_proj`): nearer is greater.
                depth_compare: Some(wgpu::CompareFunction::Greater),
                stencil: wgpu::StencilState::default(),
                bias: wgpu::DepthBiasState::default(),
            }),
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &shader,
                entry_point: Some("fs"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        ScenePipeline {
            pipeline,
            globals,
            bind_group,
            meshes: None,
            instances: None,
            draws: Vec::new(),
            instance_bytes: Vec::new(),
            srgb: format.is_srgb(),
        }
    }

    /// The sky, as this target's clear colour.
    pub fn sky(&self) -> wgpu::Color {
        let c = SKY_COLOR.map(|c| if self.srgb { linear(c) } else { c } as f64);
        wgpu::Color {
            r: c[0],
            g: c[1],
            b: c[2],
            a: 1.0,
        }
    }

    /// Uploads what `scene` seen from `camera` needs (meshes only when they changed).
    pub fn prepare(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, scene: &Scene, camera: &Camera, aspect: f32) {
        let view_proj: Mat4 = camera.view_proj(aspect);
        let mut g = Vec::with_capacity(112);
        floats(&mut g, &view_proj.to_cols_array());
        let light = glam::Vec3::new(-0.4, -1.0, -0.3).normalize();
        floats(&mut g, &[light.x, light.y, light.z, 0.0]);
        floats(&mut g, &[camera.eye.x, camera.eye.y, camera.eye.z, 1.0]);
        let sky = self.sky();
        floats(&mut g, &[sky.r as f32, sky.g as f32, sky.b as f32, 1.0]);
        queue.write_buffer(&self.globals, 0, &g);
        if !self
            .meshes
            .as_ref()
            .is_some_and(|m| std::sync::Arc::ptr_eq(&m.source, &scene.meshes))
        {
            // One vertex and index buffer for all meshes.
            let mut vertices = Vec::new();
            let mut indices: Vec<u8> = Vec::new();
            let mut ranges = Vec::with_capacity(scene.meshes.len());
            let (mut vbase, mut ibase) = (0u32, 0u32);
            for m in scene.meshes.iter() {
                for v in &m.vertices {
                    floats(&mut vertices, &v.position);
                    floats(&mut vertices, &v.normal);
                }
                for i in &m.indices {
                    indices.extend_from_slice(&(i + vbase).to_le_bytes());
                }
                ranges.push((ibase, ibase + m.indices.len() as u32));
                vbase += m.vertices.len() as u32;
                ibase += m.indices.len() as u32;
            }
            self.meshes = Some(UploadedMeshes {
                source: scene.meshes.clone(),
                vertices: buffer_with(device, queue, "vertices", &vertices, wgpu::BufferUsages::VERTEX),
                indices: buffer_with(device, queue, "indices", &indices, wgpu::BufferUsages::INDEX),
                ranges,
            });
        }
        // Instances grouped by mesh, one draw per group; the track's meshes first and the
        // ground last, so the depth test spares the ground's pixels under the track. Ghosts
        // carry alpha 0.5 (the shader's checkerboard), after the solid ones of their mesh.
        let all: Vec<(&crate::render::scene::Instance, f32)> = scene
            .instances
            .iter()
            .map(|i| (i, 1.0))
            .chain(scene.ghosts.iter().map(|i| (i, 0.5)))
            .collect();
        let mut order: Vec<usize> = (0..all.len()).collect();
        order.sort_by_key(|i| std::cmp::Reverse(all[*i].0.mesh));
        self.instance_bytes.clear();
        for i in &order {
            let (inst, alpha) = all[*i];
            floats(&mut self.instance_bytes, &inst.model.to_cols_array());
            floats(
                &mut self.instance_bytes,
                &[inst.color[0], inst.color[1], inst.color[2], alpha],
            );
        }
        let needed = (self.instance_bytes.len() as u64).max(16);
        if self.instances.as_ref().is_none_or(|(_, cap)| *cap < needed) {
            let cap = needed.next_power_of_two();
            let b = device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("instances"),
                size: cap,
                usage: wgpu::BufferUsages::VERTEX | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            self.instances = Some((b, cap));
        }
        if let Some((b, _)) = &self.instances {
            if !self.instance_bytes.is_empty() {
                queue.write_buffer(b, 0, &self.instance_bytes);
            }
        }
        self.draws.clear();
        let ranges = self.meshes.as_ref().map_or(&[][..], |m| &m.ranges[..]);
        let mut k = 0usize;
        while k < order.len() {
            let mesh = all[order[k]].0.mesh as usize;
            let start = k;
            while k < order.len() && all[order[k]].0.mesh as usize == mesh {
                k += 1;
            }
            if let Some(range) = ranges.get(mesh).copied().filter(|(a, b)| b > a) {
                self.draws.push((range, (start as u32, k as u32)));
            }
        }
    }

    /// Draws the prepared frame into `pass`.
    pub fn draw(&self, pass: &mut wgpu::RenderPass<'_>) {
        let (Some(meshes), Some((instances, _))) = (&self.meshes, &self.instances) else {
            return;
        };
        pass.set_pipeline(&self.pipeline);
        pass.set_bind_group(0, &self.bind_group, &[]);
        pass.set_vertex_buffer(0, meshes.vertices.slice(..));
        pass.set_vertex_buffer(1, instances.slice(..));
        pass.set_index_buffer(meshes.indices.slice(..), wgpu::IndexFormat::Uint32);
        for ((a, b), (i0, i1)) in &self.draws {
            pass.draw_indexed(*a..*b, 0, *i0..*i1);
        }
    }
}

/// A scene pass into `target` (cleared to `sky`) with `depth`.
pub fn scene_pass<'e>(
    encoder: &'e mut wgpu::CommandEncoder,
    target: &wgpu::TextureView,
    depth: &wgpu::TextureView,
    sky: wgpu::Color,
) -> wgpu::RenderPass<'e> {
    encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some("scene"),
        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
            view: target,
            depth_slice: None,
            resolve_target: None,
            ops: wgpu::Operations {
                load: wgpu::LoadOp::Clear(sky),
                store: wgpu::StoreOp::Store,
            },
        })],
        depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
            view: depth,
            depth_ops: Some(wgpu::Operations {
                load: wgpu::LoadOp::Clear(0.0),
                store: wgpu::StoreOp::Store,
            }),
            stencil_ops: None,
        }),
        timestamp_writes: None,
        occlusion_query_set: None,
        multiview_mask: None,
    })
}

/// Copies `texture` (4 bytes a pixel, `width` x `height`) into `buffer` with rows padded to
/// wgpu's alignment; returns the padded row length.
pub fn copy_to_buffer(
    encoder: &mut wgpu::CommandEncoder,
    texture: &wgpu::Texture,
    buffer: &wgpu::Buffer,
    width: u32,
    height: u32,
) -> u32 {
    let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    let padded_row = (width * 4).div_ceil(align) * align;
    encoder.copy_texture_to_buffer(
        wgpu::TexelCopyTextureInfo {
            texture,
            mip_level: 0,
            origin: wgpu::Origin3d::ZERO,
            aspect: wgpu::TextureAspect::All,
        },
        wgpu::TexelCopyBufferInfo {
            buffer,
            layout: wgpu::TexelCopyBufferLayout {
                offset: 0,
                bytes_per_row: Some(padded_row),
                rows_per_image: Some(height),
            },
        },
        wgpu::Extent3d {
            width,
            height,
            depth_or_array_layers: 1,
        },
    );
    padded_row
}

/// A buffer `copy_to_buffer` can fill for a `width` x `height` image.
pub fn readback_buffer(device: &wgpu::Device, width: u32, height: u32) -> wgpu::Buffer {
    let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    let padded_row = (width * 4).div_ceil(align) * align;
    device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("readback"),
        size: padded_row as u64 * height as u64,
        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    })
}

/// Waits for `buffer` (filled by [`copy_to_buffer`]) and reads the image out of it; `bgra`
/// swaps red and blue (surfaces in BGRA order).
pub fn read_image(
    device: &wgpu::Device,
    buffer: &wgpu::Buffer,
    width: u32,
    height: u32,
    bgra: bool,
) -> Result<Image, RenderError> {
    let align = wgpu::COPY_BYTES_PER_ROW_ALIGNMENT;
    let padded_row = (width * 4).div_ceil(align) * align;
    let slice = buffer.slice(..);
    let (tx, rx) = std::sync::mpsc::channel();
    slice.map_async(wgpu::MapMode::Read, move |r| {
        let _ = tx.send(r);
    });
    device
        .poll(wgpu::PollType::Wait {
            submission_index: None,
            timeout: Some(std::time::Duration::from_secs(30)),
        })
        .map_err(|e| RenderError::Readback(e.to_string()))?;
    rx.recv()
        .map_err(|e| RenderError::Readback(e.to_string()))?
        .map_err(|e| RenderError::Readback(e.to_string()))?;
    let mut rgba = Vec::with_capacity((width * height * 4) as usize);
    {
        let data = slice
            .get_mapped_range()
            .map_err(|e| RenderError::Readback(e.to_string()))?;
        for row in data.chunks(padded_row as usize).take(height as usize) {
            rgba.extend_from_slice(&row[..(width * 4) as usize]);
        }
    }
    buffer.unmap();
    if bgra {
        for px in rgba.chunks_exact_mut(4) {
            px.swap(0, 2);
        }
    }
    Ok(Image { width, height, rgba })
}

/// An offscreen renderer of a fixed size.
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    scene: ScenePipeline,
    color: wgpu::Texture,
    depth: wgpu::TextureView,
    readback: wgpu::Buffer,
    width: u32,
    height: u32,
    /// The adapter's name and backend.
    pub adapter: String,
}

fn floats(out: &mut Vec<u8>, values: &[f32]) {
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
}

impl Renderer {
    /// A renderer drawing `width` x `height` images on the first adapter wgpu finds.
    pub fn new(width: u32, height: u32) -> Result<Renderer, RenderError> {
        if !(16..=8192).contains(&width) || !(16..=8192).contains(&height) {
            return Err(RenderError::Size(width, height));
        }
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            ..wgpu::RequestAdapterOptions::default()
        }))
        .map_err(|e| RenderError::NoAdapter(e.to_string()))?;
        let info = adapter.get_info();
        let (device, queue) = request_device(&adapter)?;
        let scene = ScenePipeline::new(&device, FORMAT);
        let color = target_texture(
            &device,
            "frame",
            (width, height),
            FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        );
        let depth = depth_view(&device, width, height);
        let readback = readback_buffer(&device, width, height);
        Ok(Renderer {
            device,
            queue,
            scene,
            color,
            depth,
            readback,
            width,
            height,
            adapter: adapter_name(&info),
        })
    }

    /// Image width and height.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Draws `scene` from `camera` and reads the image back.
    pub fn render(&mut self, scene: &Scene, camera: &Camera) -> Result<Image, RenderError> {
        self.scene.prepare(
            &self.device,
            &self.queue,
            scene,
            camera,
            self.width as f32 / self.height as f32,
        );
        let view = self.color.create_view(&wgpu::TextureViewDescriptor::default());
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("frame") });
        {
            let mut pass = scene_pass(&mut encoder, &view, &self.depth, self.scene.sky());
            self.scene.draw(&mut pass);
        }
        copy_to_buffer(&mut encoder, &self.color, &self.readback, self.width, self.height);
        self.queue.submit([encoder.finish()]);
        read_image(&self.device, &self.readback, self.width, self.height, false)
    }
}

/// "name (backend, type)" of an adapter.
pub fn adapter_name(info: &wgpu::AdapterInfo) -> String {
    format!("{} ({:?}, {:?})", info.name, info.backend, info.device_type)
}

/// A device and queue on `adapter` with limits any adapter (software included) offers.
pub fn request_device(adapter: &wgpu::Adapter) -> Result<(wgpu::Device, wgpu::Queue), RenderError> {
    pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("lockrace"),
        required_limits: wgpu::Limits::downlevel_defaults().using_resolution(adapter.limits()),
        ..wgpu::DeviceDescriptor::default()
    }))
    .map_err(|e| RenderError::Device(e.to_string()))
}
