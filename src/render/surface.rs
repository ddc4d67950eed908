//! Drawing into a window (feature `render`): the wgpu surface of a winit window, its device and
//! queue, its depth (and multisampled colour) [`Targets`] and a [`ScenePipeline`], set up the one way the game's window and a
//! game of one's own both need ([`WindowSurface::new`]), resized, and a frame of a [`Scene`]
//! drawn and presented ([`WindowSurface::draw`]). The game's window adds its egui passes to
//! the same frame itself.
//! May import: render::{gpu, scene, camera, look, upscale}, wgpu, winit, pollster.

use std::sync::Arc;

use winit::window::Window;

use crate::render::camera::Camera;
use crate::render::gpu::{self, RenderError, ScenePipeline, Targets};
use crate::render::look::LookChoice;
use crate::render::scene::Scene;
use crate::render::upscale::{Upscaler, MAX_SCALE_PERCENT, MIN_SCALE_PERCENT};

/// A window's surface and everything that draws into it.
pub struct WindowSurface {
    /// The window.
    pub window: Arc<Window>,
    /// Its wgpu surface.
    pub surface: wgpu::Surface<'static>,
    /// The device.
    pub device: wgpu::Device,
    /// Its queue.
    pub queue: wgpu::Queue,
    /// The surface's configuration (size, format, present mode).
    pub config: wgpu::SurfaceConfiguration,
    /// The depth buffer and multisampled colour, the surface's size.
    pub(crate) targets: Targets,
    /// The scene pipeline (meshes uploaded once per race).
    pub(crate) scene: ScenePipeline,
    /// Whether frames can be copied out (screenshots).
    pub can_capture: bool,
    /// The adapter's name.
    pub adapter: String,
    /// The scene's smaller image and its upscaling, below a render scale of 100 %
    /// ([`WindowSurface::set_render_scale`]).
    pub(crate) upscaler: Option<Upscaler>,
}

impl WindowSurface {
    /// Sets up drawing into `window` on any adapter wgpu finds (software Vulkan included),
    /// waiting for the display's refresh when `vsync`.
    pub fn new(window: Arc<Window>, vsync: bool) -> Result<WindowSurface, RenderError> {
        WindowSurface::with_look(window, vsync, &LookChoice::default())
    }

    /// As [`WindowSurface::new`], drawing in the look `choice` makes (default: the adapter's,
    /// [`crate::render::look::Look::for_adapter`]).
    #[doc(hidden)]
    pub fn with_look(window: Arc<Window>, vsync: bool, choice: &LookChoice) -> Result<WindowSurface, RenderError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let surface = instance
            .create_surface(window.clone())
            .map_err(|e| RenderError::Surface(format!("cannot draw into the window: {e}")))?;
        let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
            power_preference: wgpu::PowerPreference::HighPerformance,
            compatible_surface: Some(&surface),
            ..wgpu::RequestAdapterOptions::default()
        }))
        .map_err(|e| RenderError::NoAdapter(e.to_string()))?;
        let (device, queue) = gpu::request_device(&adapter)?;
        let caps = surface.get_capabilities(&adapter);
        // Colours are authored in sRGB: a plain (non-sRGB) 8-bit format shows them as they are;
        // on an sRGB-only surface the scene converts them to linear light first.
        let format = caps
            .formats
            .iter()
            .copied()
            .find(|f| !f.is_srgb() && matches!(f, wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Rgba8Unorm))
            .or(caps.formats.first().copied())
            .ok_or_else(|| RenderError::Surface("the window offers no surface format".into()))?;
        let can_capture = caps.usages.contains(wgpu::TextureUsages::COPY_SRC);
        let inner = window.inner_size();
        let config = wgpu::SurfaceConfiguration {
            usage: wgpu::TextureUsages::RENDER_ATTACHMENT
                | if can_capture {
                    wgpu::TextureUsages::COPY_SRC
                } else {
                    wgpu::TextureUsages::empty()
                },
            format,
            width: inner.width.max(1),
            height: inner.height.max(1),
            present_mode: if vsync {
                wgpu::PresentMode::AutoVsync
            } else {
                wgpu::PresentMode::AutoNoVsync
            },
            desired_maximum_frame_latency: 2,
            alpha_mode: caps
                .alpha_modes
                .first()
                .copied()
                .unwrap_or(wgpu::CompositeAlphaMode::Auto),
            view_formats: vec![],
            color_space: wgpu::SurfaceColorSpace::Auto,
        };
        surface.configure(&device, &config);
        let look = choice.resolve(&adapter.get_info())?;
        let targets = Targets::new(&device, format, (config.width, config.height), look.samples);
        let scene = ScenePipeline::new(&device, format, look);
        Ok(WindowSurface {
            adapter: gpu::adapter_name(&adapter.get_info()),
            window,
            surface,
            device,
            queue,
            config,
            targets,
            scene,
            can_capture,
            upscaler: None,
        })
    }

    /// Follows the window to a new size (a zero side is kept at 1).
    pub fn resize(&mut self, width: u32, height: u32) {
        self.config.width = width.max(1);
        self.config.height = height.max(1);
        self.surface.configure(&self.device, &self.config);
        self.targets = Targets::new(
            &self.device,
            self.config.format,
            (self.config.width, self.config.height),
            self.scene.look().samples,
        );
        if let Some(percent) = self.upscaler.as_ref().map(Upscaler::percent) {
            self.upscaler = None;
            self.set_render_scale(percent);
        }
    }

    /// Draws the scene at `percent` of the window's width and height from now on, stretched
    /// over the frame (clamped to 50..=100; 100: straight into the frame).
    pub fn set_render_scale(&mut self, percent: u8) {
        let percent = percent.clamp(MIN_SCALE_PERCENT, MAX_SCALE_PERCENT);
        if self.render_scale() != percent {
            self.upscaler = Upscaler::new(
                &self.device,
                self.config.format,
                (self.config.width, self.config.height),
                percent,
                self.scene.look().samples,
            );
        }
    }

    /// The render scale in percent (100: none).
    pub fn render_scale(&self) -> u8 {
        self.upscaler.as_ref().map_or(MAX_SCALE_PERCENT, Upscaler::percent)
    }

    /// Records the scene pipeline's prepared frame into `target` (`draw_scene` false: only the
    /// sky's clear), through the render scale's smaller image when there is one.
    pub fn encode_scene(&self, encoder: &mut wgpu::CommandEncoder, target: &wgpu::TextureView, draw_scene: bool) {
        match &self.upscaler {
            Some(up) => up.encode(&self.scene, encoder, target, draw_scene),
            None => self.scene.encode(encoder, target, &self.targets, draw_scene),
        }
    }

    /// Width over height.
    pub fn aspect(&self) -> f32 {
        self.config.width as f32 / self.config.height.max(1) as f32
    }

    /// The next frame to draw into, or `None` when there is none this time (the surface was
    /// outdated and is configured again, or the window is hidden).
    pub fn next_frame(&mut self) -> Option<wgpu::SurfaceTexture> {
        match self.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(f) | wgpu::CurrentSurfaceTexture::Suboptimal(f) => Some(f),
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                self.surface.configure(&self.device, &self.config);
                None
            }
            _ => None,
        }
    }

    /// Draws `scene` from `camera` into the window and presents it; `false` when no frame was
    /// to be had this time.
    pub fn draw(&mut self, scene: &Scene, camera: &Camera) -> bool {
        let Some(frame) = self.next_frame() else { return false };
        let target = frame.texture.create_view(&wgpu::TextureViewDescriptor::default());
        let mut encoder = self
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("frame") });
        let aspect = self.aspect();
        self.scene.prepare(&self.device, &self.queue, scene, camera, aspect);
        self.encode_scene(&mut encoder, &target, true);
        self.queue.submit([encoder.finish()]);
        self.window.pre_present_notify();
        self.queue.present(frame);
        true
    }
}
