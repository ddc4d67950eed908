//! The window's HUD layer on a real adapter: egui's shapes drawn by the game's own painter give
//! the frame egui-wgpu's renderer draws, straight into the frame or through the overlay laid
//! over it (to 8-bit rounding), and nothing outside the cover changes.

use lockrace::internals::client::window::hud_layer::{cover_of, HudLayer};
use lockrace::internals::render::gpu::{copy_to_buffer, read_image, readback_buffer, request_device, Image};

const W: u32 = 320;
const H: u32 = 200;
/// The window's usual format (a plain one: colours as authored) ...
const FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;
/// ... and an sRGB one, which some surfaces offer first (the painter converts for it).
const SRGB: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8UnormSrgb;
/// The frame under the HUD: a colour of its own, so blending errors show.
const BACKGROUND: wgpu::Color = wgpu::Color {
    r: 0.2,
    g: 0.5,
    b: 0.3,
    a: 1.0,
};

/// egui's shapes of a small HUD: a translucent panel with text, a stroked dial, a needle.
fn hud_primitives(ctx: &egui::Context) -> (Vec<egui::ClippedPrimitive>, egui::TexturesDelta) {
    let input = egui::RawInput {
        screen_rect: Some(egui::Rect::from_min_size(
            egui::Pos2::ZERO,
            egui::vec2(W as f32, H as f32),
        )),
        ..Default::default()
    };
    let output = ctx.run_ui(input, |root| {
        let painter = root.ctx().layer_painter(egui::LayerId::background());
        let panel = egui::Rect::from_min_size(egui::pos2(10.0, 10.0), egui::vec2(120.0, 50.0));
        painter.rect_filled(panel, 6.0, egui::Color32::from_black_alpha(170));
        painter.text(
            panel.min + egui::vec2(8.0, 8.0),
            egui::Align2::LEFT_TOP,
            "LAP 1/3",
            egui::FontId::proportional(20.0),
            egui::Color32::WHITE,
        );
        let centre = egui::pos2(240.0, 130.0);
        painter.circle(
            centre,
            50.0,
            egui::Color32::from_black_alpha(120),
            egui::Stroke::new(3.0, egui::Color32::WHITE),
        );
        painter.line_segment(
            [centre, centre + egui::vec2(35.0, -30.0)],
            egui::Stroke::new(3.0, egui::Color32::from_rgb(255, 160, 0)),
        );
    });
    (ctx.tessellate(output.shapes, 1.0), output.textures_delta)
}

fn frame(device: &wgpu::Device, format: wgpu::TextureFormat) -> wgpu::Texture {
    device.create_texture(&wgpu::TextureDescriptor {
        label: Some("frame"),
        size: wgpu::Extent3d {
            width: W,
            height: H,
            depth_or_array_layers: 1,
        },
        mip_level_count: 1,
        sample_count: 1,
        dimension: wgpu::TextureDimension::D2,
        format,
        usage: wgpu::TextureUsages::RENDER_ATTACHMENT | wgpu::TextureUsages::COPY_SRC,
        view_formats: &[],
    })
}

fn clear(encoder: &mut wgpu::CommandEncoder, view: &wgpu::TextureView) {
    encoder.begin_render_pass(&wgpu::RenderPassDescriptor {
        label: Some("background"),
        color_attachments: &[Some(wgpu::RenderPassColorAttachment {
            view,
            depth_slice: None,
            resolve_target: None,
            ops: wgpu::Operations {
                load: wgpu::LoadOp::Clear(BACKGROUND),
                store: wgpu::StoreOp::Store,
            },
        })],
        depth_stencil_attachment: None,
        timestamp_writes: None,
        occlusion_query_set: None,
        multiview_mask: None,
    });
}

/// How the HUD reaches the frame.
#[derive(Clone, Copy, Debug, PartialEq)]
enum How {
    /// egui-wgpu's own renderer, straight into the frame: the reference.
    EguiWgpu,
    /// The HUD layer's painter, straight into the frame (the menus' path).
    Straight,
    /// The HUD layer's painter into its overlay, laid over the frame (the race's path).
    Layered,
}

/// Draws the HUD into a fresh frame of `format`, `how`, and reads the frame back.
fn draw(device: &wgpu::Device, queue: &wgpu::Queue, how: How, format: wgpu::TextureFormat) -> Image {
    let ctx = egui::Context::default();
    let (primitives, textures) = hud_primitives(&ctx);
    let mut renderer = egui_wgpu::Renderer::new(device, format, egui_wgpu::RendererOptions::PREDICTABLE);
    let mut textures = textures;
    for (id, deltas) in &textures.set {
        for delta in deltas {
            renderer.update_texture(device, queue, *id, delta);
        }
    }
    // Handled (egui asserts so in debug builds when the delta is dropped).
    textures.clear();
    let texture = frame(device, format);
    let view = texture.create_view(&wgpu::TextureViewDescriptor::default());
    let mut encoder = device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
    clear(&mut encoder, &view);
    let screen = egui_wgpu::ScreenDescriptor {
        size_in_pixels: [W, H],
        pixels_per_point: 1.0,
    };
    let mut extra = Vec::new();
    if how == How::EguiWgpu {
        extra = renderer.update_buffers(device, queue, &mut encoder, &primitives, &screen);
        let mut pass = lockrace::internals::render::overlay::pass_over(&mut encoder, &view, "egui").forget_lifetime();
        renderer.render(&mut pass, &primitives, &screen);
    } else {
        let layered = how == How::Layered;
        let mut layer = HudLayer::new(device, format);
        let now = std::time::Instant::now();
        let redraw = layer.due(layered, now, (W, H), &[], false);
        assert_eq!(
            redraw, layered,
            "a layer never drawn is due; no layer, no drawing into it"
        );
        layer.draw(
            layered,
            redraw,
            now,
            device,
            queue,
            &mut encoder,
            &renderer,
            &primitives,
            &screen,
            &view,
        );
        assert_eq!(layer.redraws, u32::from(layered));
    }
    let buffer = readback_buffer(device, W, H);
    copy_to_buffer(&mut encoder, &texture, &buffer, W, H);
    queue.submit(extra.into_iter().chain([encoder.finish()]));
    read_image(device, &buffer, W, H, false).unwrap()
}

#[test]
fn the_hud_laid_over_from_its_layer_is_the_hud_drawn_straight_into_the_frame() {
    if !crate::adapter_or_skip() {
        return;
    }
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default())).unwrap();
    let (device, queue) = request_device(&adapter).unwrap();
    let reference = draw(&device, &queue, How::EguiWgpu, FORMAT);
    let background = [51u8, 128, 77];
    let near = |a: u8, b: u8, tolerance: u8| a.abs_diff(b) <= tolerance;
    let drawn = reference
        .rgba
        .chunks_exact(4)
        .filter(|a| (0..3).any(|c| !near(a[c], background[c], 2)))
        .count();
    // The HUD shows (panel, text, dial: thousands of pixels) ...
    assert!(drawn > 3_000, "only {drawn} pixels differ from the background");
    // ... and each way of drawing it gives each pixel within 8-bit rounding of egui-wgpu's.
    for (how, format) in [
        (How::Straight, FORMAT),
        (How::Layered, FORMAT),
        (How::Straight, SRGB),
        (How::Layered, SRGB),
    ] {
        let reference = match format {
            SRGB => draw(&device, &queue, How::EguiWgpu, SRGB),
            _ => reference.clone(),
        };
        let image = draw(&device, &queue, how, format);
        let mut worst = (0u8, 0, 0);
        for (k, (a, b)) in reference
            .rgba
            .chunks_exact(4)
            .zip(image.rgba.chunks_exact(4))
            .enumerate()
        {
            let d = (0..3).map(|c| a[c].abs_diff(b[c])).max().unwrap_or(0);
            if d > worst.0 {
                worst = (d, k as u32 % W, k as u32 / W);
            }
        }
        assert!(
            worst.0 <= 3,
            "{how:?} into {format:?}: the pixel ({}, {}) differs by {} from egui-wgpu's",
            worst.1,
            worst.2,
            worst.0
        );
    }
    let straight = reference;

    // The cover is where the shapes are, not the whole frame.
    let ctx = egui::Context::default();
    let (primitives, mut textures) = hud_primitives(&ctx);
    textures.clear();
    let cover = cover_of(&primitives, 1.0, W, H).rects();
    let covered: u64 = cover.iter().map(|r| r.area()).sum();
    assert!(
        covered < u64::from(W * H) / 2,
        "{cover:?} covers {covered} of {} pixels",
        W * H
    );
    for y in 0..H {
        for x in 0..W {
            let inside = cover
                .iter()
                .any(|r| (r.x0..r.x1).contains(&x) && (r.y0..r.y1).contains(&y));
            let p = straight.pixel(x, y);
            if !inside {
                assert!(
                    (0..3).all(|c| near(p[c], background[c], 2)),
                    "({x}, {y}) is drawn ({p:?}) outside the cover {cover:?}"
                );
            }
        }
    }
}
