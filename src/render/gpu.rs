//! The wgpu side: the scene pipeline (a sun with a shadow map, sky and ground light, detail
//! per material, fog, a sky gradient; multisampled edges) that the window and the offscreen
//! renderer (`render::renderer`) share, drawing a [`Scene`] from a [`Camera`]; its targets,
//! and the device request. The shader is `scene.wgsl` beside this file.
//! May import: wgpu, pollster, render::{scene, camera, shadow, look, readback, flat, error, image, texture}.

use glam::Mat4;

use crate::render::camera::{Camera, Frustum};
pub use crate::render::error::RenderError;
use crate::render::flat::write_growing;
pub use crate::render::image::Image;
use crate::render::look::Look;
pub use crate::render::readback::{copy_to_buffer, read_image, readback_buffer};
use crate::render::scene::Scene;
use crate::render::shadow::{self, ShadowMap};
use crate::render::texture::target_texture;

pub(crate) const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
const DEPTH: wgpu::TextureFormat = wgpu::TextureFormat::Depth32Float;
/// Bytes of one instance: a 4x4 matrix, a colour and a material.
const INSTANCE_BYTES: u64 = 84;
/// Bytes of one vertex: position and normal.
const VERTEX_BYTES: u64 = 24;

/// The scene pipeline for one colour format and sample count: what the offscreen renderer and
/// the window share. Each frame is a shadow pass (the casters, depth only, from the sun) and a
/// scene pass (everything, then the sky where nothing was drawn). Meshes are uploaded once per
/// [`Scene::meshes`] (`Arc`), instances into a buffer that grows when needed; nothing else is
/// allocated per frame.
pub struct ScenePipeline {
    pipeline: wgpu::RenderPipeline,
    /// The same for ghosts: see-through pixels discarded.
    ghost_pipeline: wgpu::RenderPipeline,
    sky_pipeline: wgpu::RenderPipeline,
    shadow_pipeline: wgpu::RenderPipeline,
    globals: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    shadow_bind_group: wgpu::BindGroup,
    shadow: ShadowMap,
    look: Look,
    meshes: Option<UploadedMeshes>,
    instances: Option<(wgpu::Buffer, u64)>,
    /// The draw calls of the prepared frame.
    draws: Vec<Draw>,
    instance_bytes: Vec<u8>,
    /// The target encodes sRGB: colours are given in linear light.
    srgb: bool,
    /// Instances wholly outside the camera's view are left out (see `prepare`).
    culling: bool,
    /// Instances the last `prepare` left out.
    culled: u32,
}

/// One draw call: a mesh's index range for a run of instances.
#[derive(Clone, Copy, Debug)]
struct Draw {
    indices: (u32, u32),
    instances: (u32, u32),
    /// Drawn into the shadow map too (not the ground, not a ghost).
    casts: bool,
    /// A ghost's: drawn see-through.
    ghost: bool,
    /// In the camera's view (else drawn into the shadow map only).
    seen: bool,
}

struct UploadedMeshes {
    source: std::sync::Arc<Vec<crate::render::scene::Mesh>>,
    vertices: wgpu::Buffer,
    indices: wgpu::Buffer,
    ranges: Vec<(u32, u32)>,
    /// Each mesh's bounding sphere (centre, radius), for culling.
    bounds: Vec<(glam::Vec3, f32)>,
}

/// The depth format of every scene pass.
pub const DEPTH_FORMAT: wgpu::TextureFormat = DEPTH;
/// Bytes of the shader's `Globals`: three matrices and five vectors.
const GLOBALS_BYTES: u64 = 3 * 64 + 5 * 16;
/// The sky overhead and at the horizon (sRGB-encoded, as every colour here); the fog fades
/// toward the horizon's.
pub const SKY_ZENITH: [f32; 3] = [0.22, 0.42, 0.80];
/// See [`SKY_ZENITH`].
pub const SKY_HORIZON: [f32; 3] = [0.70, 0.80, 0.90];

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

/// An sRGB-encoded channel in linear light (for sRGB targets, which encode on write).
fn linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn uniform_entry(binding: u32, visibility: wgpu::ShaderStages) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Uniform,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

/// The scene's bind groups and their layouts: the globals, the shadow map and its
/// comparison sampler for the scene; the globals alone for the shadow pass.
struct Bindings {
    scene_layout: wgpu::BindGroupLayout,
    scene: wgpu::BindGroup,
    shadow_layout: wgpu::BindGroupLayout,
    shadow: wgpu::BindGroup,
}

impl Bindings {
    fn new(device: &wgpu::Device, globals: &wgpu::Buffer, shadow: &ShadowMap) -> Bindings {
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("scene"),
            entries: &[
                uniform_entry(0, wgpu::ShaderStages::VERTEX_FRAGMENT),
                wgpu::BindGroupLayoutEntry {
                    binding: 1,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Texture {
                        sample_type: wgpu::TextureSampleType::Depth,
                        view_dimension: wgpu::TextureViewDimension::D2,
                        multisampled: false,
                    },
                    count: None,
                },
                wgpu::BindGroupLayoutEntry {
                    binding: 2,
                    visibility: wgpu::ShaderStages::FRAGMENT,
                    ty: wgpu::BindingType::Sampler(wgpu::SamplerBindingType::Comparison),
                    count: None,
                },
            ],
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("scene"),
            layout: &layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: globals.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: wgpu::BindingResource::TextureView(&shadow.view),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: wgpu::BindingResource::Sampler(&shadow.sampler),
                },
            ],
        });
        // The shadow pass binds the globals alone: its target is the texture the scene reads.
        let shadow_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("shadow"),
            entries: &[uniform_entry(0, wgpu::ShaderStages::VERTEX)],
        });
        let shadow_bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("shadow"),
            layout: &shadow_layout,
            entries: &[wgpu::BindGroupEntry {
                binding: 0,
                resource: globals.as_entire_binding(),
            }],
        });
        Bindings {
            scene_layout: layout,
            scene: bind_group,
            shadow_layout,
            shadow: shadow_bind_group,
        }
    }
}

/// The render pipelines of the scene: solid things, ghosts, the sky, and the shadow pass.
struct Pipelines {
    pipeline: wgpu::RenderPipeline,
    ghost_pipeline: wgpu::RenderPipeline,
    sky_pipeline: wgpu::RenderPipeline,
    shadow_pipeline: wgpu::RenderPipeline,
}

impl Pipelines {
    fn new(
        device: &wgpu::Device,
        shader: &wgpu::ShaderModule,
        bindings: &Bindings,
        format: wgpu::TextureFormat,
        look: Look,
    ) -> Pipelines {
        let (layout, shadow_layout) = (&bindings.scene_layout, &bindings.shadow_layout);
        let layout_of = |group: &wgpu::BindGroupLayout| {
            device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some("scene"),
                bind_group_layouts: &[Some(group)],
                immediate_size: 0,
            })
        };
        let (scene_layout, shadow_pipeline_layout) = (layout_of(layout), layout_of(shadow_layout));
        let vertex_attributes = wgpu::vertex_attr_array![0 => Float32x3, 1 => Float32x3];
        let instance_attributes = wgpu::vertex_attr_array![
            2 => Float32x4, 3 => Float32x4, 4 => Float32x4, 5 => Float32x4, 6 => Float32x4, 7 => Uint32
        ];
        let buffers = [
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
        ];
        // Closed meshes are wound counter-clockwise from outside and track meshes carry
        // both windings, so back faces can go: on software rasterizers fill is the cost.
        let primitive = wgpu::PrimitiveState {
            cull_mode: Some(wgpu::Face::Back),
            ..wgpu::PrimitiveState::default()
        };
        let multisample = wgpu::MultisampleState {
            count: look.samples,
            ..wgpu::MultisampleState::default()
        };
        let target = [Some(wgpu::ColorTargetState {
            format,
            blend: None,
            write_mask: wgpu::ColorWrites::ALL,
        })];
        let depth = |write: bool, compare: wgpu::CompareFunction, bias: wgpu::DepthBiasState| wgpu::DepthStencilState {
            format: DEPTH,
            depth_write_enabled: Some(write),
            depth_compare: Some(compare),
            stencil: wgpu::StencilState::default(),
            bias,
        };
        // What the look leaves out is compiled out of the fragment shader.
        // A ghost's see-through pixels are discarded in a pipeline of its own: a shader that
        // may discard is shaded before the depth test on a software rasterizer, for every
        // pixel drawn over (the fast frame took about 6 % longer with one shader for all).
        let scene_pipeline = |ghost: bool| {
            let constants = [
                ("SHADOWS", f64::from(u8::from(look.shadows))),
                ("DETAIL", f64::from(u8::from(look.detail))),
                ("GHOST", f64::from(u8::from(ghost))),
            ];
            device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
                label: Some(if ghost { "ghosts" } else { "scene" }),
                layout: Some(&scene_layout),
                vertex: wgpu::VertexState {
                    module: shader,
                    entry_point: Some("vs"),
                    compilation_options: Default::default(),
                    buffers: &buffers,
                },
                primitive,
                // Reversed depth (see `Camera::view_proj`): nearer is greater.
                depth_stencil: Some(depth(true, wgpu::CompareFunction::Greater, Default::default())),
                multisample,
                fragment: Some(wgpu::FragmentState {
                    module: shader,
                    entry_point: Some("fs"),
                    compilation_options: wgpu::PipelineCompilationOptions {
                        constants: &constants,
                        ..Default::default()
                    },
                    targets: &target,
                }),
                multiview_mask: None,
                cache: None,
            })
        };
        let (pipeline, ghost_pipeline) = (scene_pipeline(false), scene_pipeline(true));
        // The sky lies on the far plane (depth 0) and is shaded only where the depth is still
        // the clear value: nothing else was drawn there.
        let sky_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("sky"),
            layout: Some(&scene_layout),
            vertex: wgpu::VertexState {
                module: shader,
                entry_point: Some("vs_sky"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: Some(depth(false, wgpu::CompareFunction::Equal, Default::default())),
            multisample,
            fragment: Some(wgpu::FragmentState {
                module: shader,
                entry_point: Some("fs_sky"),
                compilation_options: Default::default(),
                targets: &target,
            }),
            multiview_mask: None,
            cache: None,
        });
        // Depth from the sun (nearer is smaller), pushed back a little by slope so that lit
        // surfaces do not shadow themselves in stripes.
        let shadow_pipeline = device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("shadow"),
            layout: Some(&shadow_pipeline_layout),
            vertex: wgpu::VertexState {
                module: shader,
                entry_point: Some("vs_shadow"),
                compilation_options: Default::default(),
                buffers: &buffers,
            },
            primitive,
            depth_stencil: Some(depth(
                true,
                wgpu::CompareFunction::Less,
                wgpu::DepthBiasState {
                    constant: 2,
                    slope_scale: 2.0,
                    clamp: 0.0,
                },
            )),
            multisample: wgpu::MultisampleState::default(),
            fragment: None,
            multiview_mask: None,
            cache: None,
        });
        Pipelines {
            pipeline,
            ghost_pipeline,
            sky_pipeline,
            shadow_pipeline,
        }
    }
}

impl ScenePipeline {
    /// The pipeline drawing into `format` targets of `look.samples` samples a pixel (see
    /// [`Targets`]), with a [`DEPTH_FORMAT`] depth buffer.
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat, look: Look) -> ScenePipeline {
        let shader = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("scene"),
            source: wgpu::ShaderSource::Wgsl(include_str!("scene.wgsl").into()),
        });
        let globals = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("globals"),
            size: GLOBALS_BYTES,
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let shadow = ShadowMap::new(device);
        let bindings = Bindings::new(device, &globals, &shadow);
        let Pipelines {
            pipeline,
            ghost_pipeline,
            sky_pipeline,
            shadow_pipeline,
        } = Pipelines::new(device, &shader, &bindings, format, look);
        let (bind_group, shadow_bind_group) = (bindings.scene, bindings.shadow);
        ScenePipeline {
            pipeline,
            ghost_pipeline,
            sky_pipeline,
            shadow_pipeline,
            globals,
            bind_group,
            shadow_bind_group,
            shadow,
            look,
            meshes: None,
            instances: None,
            draws: Vec::new(),
            instance_bytes: Vec::new(),
            srgb: format.is_srgb(),
            culling: true,
            culled: 0,
        }
    }

    /// How this pipeline draws.
    pub fn look(&self) -> Look {
        self.look
    }

    /// Culling on (the default) or off: instances wholly outside the camera's view are left
    /// out of the frame; that must never change a pixel (the render tests compare both).
    pub fn set_culling(&mut self, on: bool) {
        self.culling = on;
    }

    /// Instances the last [`ScenePipeline::prepare`] left out as outside the view.
    pub fn culled(&self) -> u32 {
        self.culled
    }

    /// An sRGB-encoded colour as this target wants it.
    fn encoded(&self, c: [f32; 3]) -> [f32; 3] {
        c.map(|c| if self.srgb { linear(c) } else { c })
    }

    /// The clear colour: the horizon's (the sky pass paints over it).
    pub fn sky(&self) -> wgpu::Color {
        let c = self.encoded(SKY_HORIZON);
        wgpu::Color {
            r: c[0] as f64,
            g: c[1] as f64,
            b: c[2] as f64,
            a: 1.0,
        }
    }

    /// Uploads what `scene` seen from `camera` needs (meshes only when they changed).
    pub fn prepare(&mut self, device: &wgpu::Device, queue: &wgpu::Queue, scene: &Scene, camera: &Camera, aspect: f32) {
        let view_proj: Mat4 = camera.view_proj(aspect);
        let mut g = Vec::with_capacity(GLOBALS_BYTES as usize);
        floats(&mut g, &view_proj.to_cols_array());
        floats(&mut g, &shadow::sun_view_proj(camera).to_cols_array());
        floats(&mut g, &view_proj.inverse().to_cols_array());
        let sun = shadow::sun_direction();
        floats(&mut g, &[sun.x, sun.y, sun.z, 0.0]);
        floats(&mut g, &[camera.eye.x, camera.eye.y, camera.eye.z, 1.0]);
        for c in [SKY_ZENITH, SKY_HORIZON] {
            let c = self.encoded(c);
            floats(&mut g, &[c[0], c[1], c[2], 1.0]);
        }
        let texel = 1.0 / shadow::SIZE as f32;
        floats(&mut g, &[texel, 200.0, 1800.0, 0.0]);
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
                bounds: scene.meshes.iter().map(|m| m.bounding_sphere()).collect(),
            });
        }
        // Instances grouped by mesh, one draw per group; the track's meshes first and the
        // ground last, so the depth test spares the ground's pixels under the track. Ghosts
        // carry alpha 0.5 (the shader's checkerboard), after the solid ones of their mesh;
        // within those, what casts no shadow comes last, so casters are runs of their own.
        let casts =
            |(inst, alpha): (&crate::render::scene::Instance, f32)| alpha == 1.0 && inst.material.casts_shadow();
        // What lies wholly outside the camera's view is left out of the scene pass: a software
        // rasterizer shades every vertex drawn (the dressed circuit's chase frame has about
        // 1,500 instances, 1,185 of them behind or beside the camera). A caster inside the sun's box stays
        // for the shadow pass alone, as its shadow may fall in view.
        let (culling, frustum) = (self.culling, camera.frustum(aspect));
        let sun = self.look.shadows.then(|| Frustum::of(shadow::sun_view_proj(camera)));
        let bounds = self.meshes.as_ref().map_or(&[][..], |m| &m.bounds[..]);
        // (seen by the camera, drawn into the shadow map)
        let place = |item: (&crate::render::scene::Instance, f32)| {
            let shadowed = sun.is_some() && casts(item);
            match bounds.get(item.0.mesh as usize) {
                Some(bound) if culling => {
                    let (centre, radius) = item.0.world_sphere(*bound);
                    let in_sun = sun.as_ref().is_some_and(|s| s.sees_sphere(centre, radius));
                    (frustum.sees_sphere(centre, radius), shadowed && in_sun)
                }
                _ => (true, shadowed),
            }
        };
        let mut every = 0;
        let all: Vec<(&crate::render::scene::Instance, f32, bool)> = scene
            .instances
            .iter()
            .map(|i| (i, 1.0))
            .chain(scene.ghosts.iter().map(|i| (i, 0.5)))
            .filter_map(|item| {
                every += 1;
                let (seen, shadowed) = place(item);
                (seen || shadowed).then_some((item.0, item.1, seen))
            })
            .collect();
        self.culled = (every - all.len()) as u32;
        let casts = |(inst, alpha, _): (&crate::render::scene::Instance, f32, bool)| casts((inst, alpha));
        // Within a mesh's run, what only the shadow pass draws comes last.
        let key = |k: usize| {
            (
                std::cmp::Reverse(all[k].0.mesh),
                all[k].1 != 1.0,
                !casts(all[k]),
                !all[k].2,
            )
        };
        let mut order: Vec<usize> = (0..all.len()).collect();
        order.sort_by_key(|k| key(*k));
        self.instance_bytes.clear();
        for i in &order {
            let (inst, alpha, _) = all[*i];
            floats(&mut self.instance_bytes, &inst.model.to_cols_array());
            floats(
                &mut self.instance_bytes,
                &[inst.color[0], inst.color[1], inst.color[2], alpha],
            );
            self.instance_bytes
                .extend_from_slice(&(inst.material as u32).to_le_bytes());
        }
        write_growing(
            device,
            queue,
            &mut self.instances,
            "instances",
            &self.instance_bytes,
            wgpu::BufferUsages::VERTEX,
        );
        self.draws.clear();
        let ranges = self.meshes.as_ref().map_or(&[][..], |m| &m.ranges[..]);
        let mut k = 0usize;
        while k < order.len() {
            let start = k;
            let group = key(order[k]);
            while k < order.len() && key(order[k]) == group {
                k += 1;
            }
            let mesh = all[order[start]].0.mesh as usize;
            if let Some(range) = ranges.get(mesh).copied().filter(|(a, b)| b > a) {
                self.draws.push(Draw {
                    indices: range,
                    instances: (start as u32, k as u32),
                    casts: casts(all[order[start]]),
                    ghost: all[order[start]].1 != 1.0,
                    seen: all[order[start]].2,
                });
            }
        }
    }

    fn bind_buffers(&self, pass: &mut wgpu::RenderPass<'_>) -> bool {
        let (Some(meshes), Some((instances, _))) = (&self.meshes, &self.instances) else {
            return false;
        };
        pass.set_vertex_buffer(0, meshes.vertices.slice(..));
        pass.set_vertex_buffer(1, instances.slice(..));
        pass.set_index_buffer(meshes.indices.slice(..), wgpu::IndexFormat::Uint32);
        true
    }

    /// Records the prepared frame into `encoder`: the shadow pass, then the scene pass into
    /// `target` through `targets` (cleared to the sky). With `scene` false (a menu over no
    /// race) only the clear.
    pub fn encode(
        &self,
        encoder: &mut wgpu::CommandEncoder,
        target: &wgpu::TextureView,
        targets: &Targets,
        scene: bool,
    ) {
        if scene && self.look.shadows {
            let mut pass = self.shadow.pass(encoder);
            pass.set_pipeline(&self.shadow_pipeline);
            pass.set_bind_group(0, &self.shadow_bind_group, &[]);
            if self.bind_buffers(&mut pass) {
                for d in self.draws.iter().filter(|d| d.casts) {
                    pass.draw_indexed(d.indices.0..d.indices.1, 0, d.instances.0..d.instances.1);
                }
            }
        }
        let mut pass = scene_pass(encoder, target, targets, self.sky());
        if scene && self.bind_buffers(&mut pass) {
            pass.set_bind_group(0, &self.bind_group, &[]);
            let mut ghost = None;
            for d in self.draws.iter().filter(|d| d.seen) {
                if ghost != Some(d.ghost) {
                    pass.set_pipeline(if d.ghost { &self.ghost_pipeline } else { &self.pipeline });
                    ghost = Some(d.ghost);
                }
                pass.draw_indexed(d.indices.0..d.indices.1, 0, d.instances.0..d.instances.1);
            }
            pass.set_pipeline(&self.sky_pipeline);
            pass.draw(0..3, 0..1);
        }
    }
}

/// What a scene pass draws into besides the image itself: a depth buffer and, when
/// multisampled, the multisampled colour resolved into the image at the end of the pass.
pub struct Targets {
    samples: u32,
    msaa: Option<wgpu::TextureView>,
    depth: wgpu::TextureView,
}

impl Targets {
    /// Targets for `format` images of `width` x `height`, `samples` a pixel (1 or 4).
    pub fn new(
        device: &wgpu::Device,
        format: wgpu::TextureFormat,
        (width, height): (u32, u32),
        samples: u32,
    ) -> Targets {
        let size = (width.max(1), height.max(1));
        let texture = |label: &str, format: wgpu::TextureFormat| {
            target_texture(
                device,
                label,
                size,
                format,
                wgpu::TextureUsages::RENDER_ATTACHMENT,
                samples,
            )
            .create_view(&wgpu::TextureViewDescriptor::default())
        };
        Targets {
            samples,
            msaa: (samples > 1).then(|| texture("multisampled colour", format)),
            depth: texture("depth", DEPTH),
        }
    }

    /// Samples a pixel.
    pub fn samples(&self) -> u32 {
        self.samples
    }
}

/// A scene pass into `target` (cleared to `sky`) through `targets`.
pub fn scene_pass<'e>(
    encoder: &'e mut wgpu::CommandEncoder,
    target: &wgpu::TextureView,
    targets: &Targets,
    sky: wgpu::Color,
) -> wgpu::RenderPass<'e> {
    let (view, resolve_target) = match &targets.msaa {
        Some(msaa) => (msaa, Some(target)),
        None => (target, None),
    };
    encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some("scene"),
        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
            view,
            depth_slice: None,
            resolve_target,
            ops: wgpu::Operations {
                load: wgpu::LoadOp::Clear(sky),
                // The multisampled colour is needed only until it is resolved.
                store: if resolve_target.is_some() {
                    wgpu::StoreOp::Discard
                } else {
                    wgpu::StoreOp::Store
                },
            },
        })],
        depth_stencil_attachment: Some(wgpu::RenderPassDepthStencilAttachment {
            view: &targets.depth,
            depth_ops: Some(wgpu::Operations {
                load: wgpu::LoadOp::Clear(0.0),
                store: wgpu::StoreOp::Discard,
            }),
            stencil_ops: None,
        }),
        timestamp_writes: None,
        occlusion_query_set: None,
        multiview_mask: None,
    })
}

fn floats(out: &mut Vec<u8>, values: &[f32]) {
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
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
