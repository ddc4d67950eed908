//! The offscreen renderer: a device of its own on the first adapter wgpu finds (software
//! Vulkan included), the scene pipeline, its targets, the render scale's smaller image and the
//! read-back, drawing a [`Scene`] from a [`Camera`] into an RGBA [`Image`].
//! May import: wgpu, pollster, render::{gpu, camera, scene, look, upscale, readback, image, error, texture}.

use crate::render::camera::Camera;
use crate::render::error::RenderError;
use crate::render::gpu::{adapter_name, request_device, ScenePipeline, Targets, FORMAT};
use crate::render::image::Image;
use crate::render::look::{Look, LookChoice};
use crate::render::readback::{copy_to_buffer, read_image, readback_buffer};
use crate::render::scene::Scene;
use crate::render::texture::target_texture;
use crate::render::upscale::{Upscaler, MAX_SCALE_PERCENT};

/// An offscreen renderer of a fixed size.
pub struct Renderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    scene: ScenePipeline,
    color: wgpu::Texture,
    targets: Targets,
    readback: wgpu::Buffer,
    /// The scene's smaller image below a render scale of 100 % (`LookChoice::render_scale`).
    upscaler: Option<Upscaler>,
    width: u32,
    height: u32,
    /// The adapter's name and backend.
    pub adapter: String,
}

impl Renderer {
    /// A renderer drawing `width` x `height` images on the first adapter wgpu finds, in the
    /// adapter's look ([`Look::for_adapter`]).
    pub fn new(width: u32, height: u32) -> Result<Renderer, RenderError> {
        Renderer::with_look(width, height, &LookChoice::default())
    }

    /// As [`Renderer::new`], in the look `choice` makes.
    #[doc(hidden)]
    pub fn with_look(width: u32, height: u32, choice: &LookChoice) -> Result<Renderer, RenderError> {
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
        let look = choice.resolve(&info)?;
        let scene = ScenePipeline::new(&device, FORMAT, look);
        let color = target_texture(
            &device,
            "frame",
            (width, height),
            FORMAT,
            wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
            1,
        );
        let targets = Targets::new(&device, FORMAT, (width, height), look.samples);
        let readback = readback_buffer(&device, width, height);
        let percent = choice.render_scale.unwrap_or(MAX_SCALE_PERCENT);
        let upscaler = Upscaler::new(&device, FORMAT, (width, height), percent, look.samples);
        Ok(Renderer {
            device,
            queue,
            scene,
            color,
            targets,
            readback,
            upscaler,
            width,
            height,
            adapter: adapter_name(&info),
        })
    }

    /// Image width and height.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// How it draws.
    #[doc(hidden)]
    pub fn look(&self) -> Look {
        self.scene.look()
    }

    /// The render scale in percent (100: the scene drawn at the image's size).
    pub fn render_scale(&self) -> u8 {
        self.upscaler.as_ref().map_or(MAX_SCALE_PERCENT, Upscaler::percent)
    }

    /// The scene pipeline (culling on or off, what it culled).
    #[doc(hidden)]
    pub fn scene_pipeline(&mut self) -> &mut ScenePipeline {
        &mut self.scene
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
        match &self.upscaler {
            Some(up) => up.encode(&self.scene, &mut encoder, &view, true),
            None => self.scene.encode(&mut encoder, &view, &self.targets, true),
        }
        copy_to_buffer(&mut encoder, &self.color, &self.readback, self.width, self.height);
        self.queue.submit([encoder.finish()]);
        read_image(&self.device, &self.readback, self.width, self.height, false)
    }
}
