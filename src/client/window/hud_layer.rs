//! The UI over a race, through a [`render::overlay::Overlay`](crate::render::overlay::Overlay):
//! egui's shapes are drawn into the overlay at most [`HUD_HZ`] times a second, and at once
//! when input arrived or the window changed size (so a menu over the race answers a click in
//! its frame); every other frame only lays the last drawing over the scene. Without a race on
//! screen (the menus, the lobby) egui's shapes are drawn straight into each frame. Either way
//! they are drawn by [`UiPainter`], not egui-wgpu's pipeline (see `ui_paint` for why).
//! May import: std::time, wgpu, egui, egui-wgpu, render::overlay, client::window::ui_paint.

use std::time::Instant;

use crate::client::window::ui_paint::UiPainter;
use crate::render::overlay::{CoverGrid, Overlay};

/// How often the HUD is drawn anew at most, a second (the dials' needles and the race clock
/// move at this rate; the scene under them at the frame rate).
pub const HUD_HZ: f64 = 15.0;

/// When the overlay is drawn anew.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Cadence {
    last: Option<(Instant, (u32, u32))>,
}

impl Cadence {
    /// Whether the overlay must be drawn anew for a frame of `size` at `now`: never drawn,
    /// another size, `input` this frame, or a [`HUD_HZ`] period gone since the last drawing.
    pub fn due(&self, now: Instant, size: (u32, u32), input: bool) -> bool {
        match self.last {
            None => true,
            Some((at, drawn)) => {
                input || drawn != size || now.saturating_duration_since(at).as_secs_f64() >= 1.0 / HUD_HZ
            }
        }
    }

    /// The overlay was drawn at `now` for a frame of `size`.
    pub fn drawn(&mut self, now: Instant, size: (u32, u32)) {
        self.last = Some((now, size));
    }

    /// What was drawn is stale (the race left the screen): the next frame draws anew.
    pub fn forget(&mut self) {
        self.last = None;
    }
}

/// Whether this frame's input `events` may change what the UI shows, so the overlay is drawn
/// anew at once: a click, the wheel, a key's first press (not its repeats: a driver holds the
/// throttle, and the window system repeats it some 30 times a second), typing while a text
/// field has the keyboard (`typing`), focus, the clipboard. Pointer moves alone wait for the
/// next [`HUD_HZ`] drawing. `held` is the keys pressed so far (egui marks repeats only later,
/// when it reads the events itself).
pub fn input_asks_redraw(held: &mut Vec<egui::Key>, events: &[egui::Event], typing: bool) -> bool {
    let mut asks = false;
    for event in events {
        asks |= match event {
            egui::Event::Key { key, pressed: true, .. } => {
                let first = !held.contains(key);
                if first {
                    held.push(*key);
                }
                first
            }
            egui::Event::Key {
                key, pressed: false, ..
            } => {
                held.retain(|k| k != key);
                false
            }
            egui::Event::Text(_) | egui::Event::Ime(_) => typing,
            egui::Event::PointerButton { .. }
            | egui::Event::MouseWheel { .. }
            | egui::Event::WindowFocused(_)
            | egui::Event::Copy
            | egui::Event::Cut
            | egui::Event::Paste(_) => true,
            _ => false,
        };
    }
    asks
}

/// The tiles egui's `primitives` may touch in a `width` x `height` frame at
/// `pixels_per_point`: each triangle's bounding box within its clip rectangle, a pixel wider
/// on each side for rounding. egui gives the whole HUD as one mesh (one painter, one clip
/// rectangle), whose own bounding box is most of the screen: the triangles tell its parts apart.
pub fn cover_of(primitives: &[egui::ClippedPrimitive], pixels_per_point: f32, width: u32, height: u32) -> CoverGrid {
    let mut grid = CoverGrid::new(width, height);
    for p in primitives {
        let egui::epaint::Primitive::Mesh(mesh) = &p.primitive else {
            continue;
        };
        let clip = p.clip_rect;
        for triangle in mesh.indices.chunks_exact(3) {
            let corner = |k: usize| mesh.vertices.get(triangle[k] as usize).map(|v| v.pos);
            let (Some(a), Some(b), Some(c)) = (corner(0), corner(1), corner(2)) else {
                continue;
            };
            let (min, max) = (a.min(b).min(c).max(clip.min), a.max(b).max(c).min(clip.max));
            grid.mark(
                min.x * pixels_per_point - 1.0,
                min.y * pixels_per_point - 1.0,
                max.x * pixels_per_point + 1.0,
                max.y * pixels_per_point + 1.0,
            );
        }
    }
    grid
}

/// The overlay, when it is due, and how many times it was drawn.
pub struct HudLayer {
    overlay: Overlay,
    painter: UiPainter,
    cadence: Cadence,
    held: Vec<egui::Key>,
    /// Times the overlay was drawn anew.
    pub redraws: u32,
}

impl HudLayer {
    /// A layer for frames of `format` (the surface's).
    pub fn new(device: &wgpu::Device, format: wgpu::TextureFormat) -> HudLayer {
        HudLayer {
            overlay: Overlay::new(device, format),
            painter: UiPainter::new(device, format),
            cadence: Cadence::default(),
            held: Vec::new(),
            redraws: 0,
        }
    }

    /// Whether this frame draws the overlay anew ([`Cadence::due`], with the input that asks
    /// for it by [`input_asks_redraw`]); `layered` false (no race on screen) forgets the last
    /// drawing, and egui draws straight into the frame.
    pub fn due(&mut self, layered: bool, now: Instant, size: (u32, u32), events: &[egui::Event], typing: bool) -> bool {
        let input = input_asks_redraw(&mut self.held, events, typing);
        if !layered {
            self.cadence.forget();
            return false;
        }
        self.cadence.due(now, size, input)
    }

    /// Draws `primitives` into the overlay (when `redraw`) or straight into `target` (when not
    /// `layered`), with the textures `renderer` holds, then lays the overlay over `target`
    /// (when `layered`).
    #[allow(clippy::too_many_arguments)]
    pub fn draw(
        &mut self,
        layered: bool,
        redraw: bool,
        now: Instant,
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        encoder: &mut wgpu::CommandEncoder,
        renderer: &egui_wgpu::Renderer,
        primitives: &[egui::ClippedPrimitive],
        screen: &egui_wgpu::ScreenDescriptor,
        target: &wgpu::TextureView,
    ) {
        let [width, height] = screen.size_in_pixels;
        if !layered || redraw {
            self.painter.prepare(
                device,
                queue,
                renderer,
                primitives,
                screen.size_in_pixels,
                screen.pixels_per_point,
            );
        }
        if !layered {
            let mut pass = crate::render::overlay::pass_over(encoder, target, "ui");
            self.painter.paint(&mut pass);
            return;
        }
        if redraw {
            {
                let mut pass = self.overlay.begin(device, encoder, width, height);
                self.painter.paint(&mut pass);
            }
            let cover = cover_of(primitives, screen.pixels_per_point, width, height);
            self.overlay.set_cover(device, queue, &cover);
            self.cadence.drawn(now, (width, height));
            self.redraws += 1;
        }
        self.overlay.composite(encoder, target);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::overlay::PixelRect;
    use std::time::Duration;

    #[test]
    fn the_overlay_is_drawn_at_most_hud_hz_times_a_second_unless_input_or_size_asks() {
        let t0 = Instant::now();
        let mut c = Cadence::default();
        assert!(c.due(t0, (1280, 720), false), "never drawn");
        c.drawn(t0, (1280, 720));
        let period = Duration::from_secs_f64(1.0 / HUD_HZ);
        assert!(!c.due(t0 + period / 2, (1280, 720), false));
        assert!(c.due(t0 + period / 2, (1280, 720), true), "input redraws at once");
        assert!(
            c.due(t0 + period / 2, (1920, 1080), false),
            "a new size redraws at once"
        );
        assert!(c.due(t0 + period, (1280, 720), false));
        // Frames every 10 ms for a second draw the overlay 15 times, not 100.
        let mut c = Cadence::default();
        let drawn = (0..100)
            .filter(|k| {
                let now = t0 + Duration::from_millis(10 * k);
                let due = c.due(now, (1280, 720), false);
                if due {
                    c.drawn(now, (1280, 720));
                }
                due
            })
            .count();
        assert!((14..=15).contains(&drawn), "{drawn} drawings in a second");
        c.forget();
        assert!(c.due(t0, (1280, 720), false), "forgotten: drawn anew");
    }

    fn key(key: egui::Key, pressed: bool) -> egui::Event {
        egui::Event::Key {
            key,
            physical_key: None,
            pressed,
            repeat: false,
            modifiers: egui::Modifiers::NONE,
        }
    }

    #[test]
    fn a_first_press_or_a_click_redraws_at_once_but_a_held_keys_repeats_and_pointer_moves_do_not() {
        let mut held = Vec::new();
        let w = egui::Key::W;
        assert!(input_asks_redraw(&mut held, &[key(w, true)], false), "the first press");
        // The window system's repeats of the held throttle, with the text they type.
        let repeats = [key(w, true), egui::Event::Text("w".into()), key(w, true)];
        assert!(!input_asks_redraw(&mut held, &repeats, false));
        assert!(
            input_asks_redraw(&mut held, &[egui::Event::Text("w".into())], true),
            "typing into a field"
        );
        assert!(!input_asks_redraw(&mut held, &[key(w, false)], false), "a release");
        assert!(
            input_asks_redraw(&mut held, &[key(w, true)], false),
            "pressed again after the release"
        );
        assert!(!input_asks_redraw(
            &mut held,
            &[egui::Event::PointerMoved(egui::pos2(3.0, 4.0))],
            false
        ));
        let click = egui::Event::PointerButton {
            pos: egui::pos2(3.0, 4.0),
            button: egui::PointerButton::Primary,
            pressed: true,
            modifiers: egui::Modifiers::NONE,
        };
        assert!(input_asks_redraw(
            &mut held,
            &[egui::Event::PointerMoved(egui::pos2(3.0, 4.0)), click],
            false
        ));
        assert!(!input_asks_redraw(&mut held, &[], false));
    }

    #[test]
    fn the_cover_holds_every_mesh_within_its_clip_rectangle_in_pixels() {
        let ctx = egui::Context::default();
        let input = egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(egui::Pos2::ZERO, egui::vec2(400.0, 300.0))),
            ..Default::default()
        };
        let output = ctx.run_ui(input, |root| {
            let painter = root.ctx().layer_painter(egui::LayerId::background());
            painter.circle_filled(egui::pos2(50.0, 60.0), 20.0, egui::Color32::RED);
            // Half outside the screen: clipped to it.
            painter.rect_filled(
                egui::Rect::from_min_max(egui::pos2(380.0, 250.0), egui::pos2(450.0, 350.0)),
                0.0,
                egui::Color32::BLUE,
            );
        });
        let primitives = ctx.tessellate(output.shapes, 2.0);
        // The font atlas is not drawn here (egui asserts, in debug builds, that it was handled).
        let mut textures = output.textures_delta;
        textures.clear();
        let cover = cover_of(&primitives, 2.0, 800, 600).rects();
        let covers = |x: u32, y: u32| {
            cover
                .iter()
                .any(|r| (r.x0..r.x1).contains(&x) && (r.y0..r.y1).contains(&y))
        };
        // The circle (30..70 by 40..80 points, 60..140 by 80..160 pixels) ...
        for (x, y) in [(100, 82), (100, 158), (62, 120), (138, 120), (100, 120)] {
            assert!(covers(x, y), "({x}, {y}) of the circle is not covered: {cover:?}");
        }
        // ... and the rectangle up to the screen's edge, not what lies between them.
        assert!(covers(799, 599) && covers(770, 510), "{cover:?}");
        assert!(!covers(400, 300) && !covers(700, 100), "{cover:?}");
        let area: u64 = cover.iter().map(PixelRect::area).sum();
        assert!(area < 800 * 600 / 10, "{area} pixels: {cover:?}");
    }
}
