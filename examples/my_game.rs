//! A racing game of one's own on the public API (feature `render`): a window, the arrow keys
//! (or WASD) driving car 0, a bot in car 1, the race stepped at the fixed tick and drawn from a
//! camera of this game's own (high and far behind, looking ahead of the car).
//!
//!     cargo run --release --features render --example my_game
//!
//! `MY_GAME_SECONDS=10` closes it after ten seconds and prints what happened (the tests do).
// clippy.toml's list is the sim's rules; a game around the sim may read the clock.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)]

use std::sync::Arc;
use std::time::{Duration, Instant};

use glam::Vec3;
use lockrace::assets::Assets;
use lockrace::render::camera::Camera;
use lockrace::render::scene::SceneBuilder;
use lockrace::render::surface::WindowSurface;
use lockrace::sim::input::BUTTON_AUTO;
use lockrace::sim::input::{FrameInputs, PlayerInput};
use lockrace::sim::time::DT;
use lockrace::sim::view::RaceView;
use lockrace::sim::{Driver, Sim};
use winit::application::ApplicationHandler;
use winit::event::{ElementState, WindowEvent};
use winit::event_loop::{ActiveEventLoop, EventLoop};
use winit::keyboard::{KeyCode, PhysicalKey};
use winit::window::WindowId;

struct Game {
    sim: Sim,
    scene: SceneBuilder,
    target: Option<WindowSurface>,
    keys: [bool; 4], // up, down, left, right
    started: Instant,
    behind: Duration,
    frames: u32,
    quit_after: Option<Duration>,
}

impl Game {
    /// Our own input mapping: keys to the sim's integer controls.
    fn input(&self) -> PlayerInput {
        let [up, down, left, right] = self.keys;
        PlayerInput {
            steer: (i8::from(right) - i8::from(left)) * 127,
            throttle: if up { 255 } else { 0 },
            brake: if down { 255 } else { 0 },
            buttons: BUTTON_AUTO,
        }
    }

    /// Our own camera: 18 m behind and 9 m above car 0, looking 6 m ahead of it.
    fn camera(view: &RaceView) -> Camera {
        let car = &view.cars[0];
        let ahead = (car.rotation * Vec3::Z).with_y(0.0).normalize_or(Vec3::Z);
        Camera {
            eye: car.position - ahead * 18.0 + Vec3::Y * 9.0,
            target: car.position + ahead * 6.0,
            fov_y: 50f32.to_radians(),
        }
    }
}

impl ApplicationHandler for Game {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        let attributes = winit::window::Window::default_attributes().with_title("my game");
        let window = Arc::new(event_loop.create_window(attributes).expect("a window"));
        self.target = Some(WindowSurface::new(window, true).expect("something to draw with"));
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _: WindowId, event: WindowEvent) {
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) => self.target.as_mut().map_or((), |t| t.resize(size.width, size.height)),
            WindowEvent::KeyboardInput { event, .. } => {
                let down = event.state == ElementState::Pressed;
                let index = match event.physical_key {
                    PhysicalKey::Code(KeyCode::ArrowUp | KeyCode::KeyW) => 0,
                    PhysicalKey::Code(KeyCode::ArrowDown | KeyCode::KeyS) => 1,
                    PhysicalKey::Code(KeyCode::ArrowLeft | KeyCode::KeyA) => 2,
                    PhysicalKey::Code(KeyCode::ArrowRight | KeyCode::KeyD) => 3,
                    _ => return,
                };
                self.keys[index] = down;
            }
            WindowEvent::RedrawRequested => {
                // Fixed ticks, however fast the frames come; the bot in slot 1 drives itself.
                let inputs = FrameInputs {
                    inputs: vec![self.input(), PlayerInput::default()],
                    retire: 0,
                };
                while self.behind + Duration::from_secs_f32(DT) <= self.started.elapsed() {
                    self.sim.step(&inputs);
                    self.behind += Duration::from_secs_f32(DT);
                }
                let view = RaceView::of(&self.sim);
                let scene = self.scene.frame(&view, 0, None);
                if let Some(target) = self.target.as_mut() {
                    self.frames += u32::from(target.draw(&scene, &Game::camera(&view)));
                    target.window.request_redraw();
                }
                if self.quit_after.is_some_and(|t| self.started.elapsed() >= t) {
                    event_loop.exit();
                }
            }
            _ => {}
        }
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let assets = Assets::embedded()?;
    let setup = assets.setup("circuit", &[("coupe", Driver::Human), ("hatch", Driver::Bot)], 3)?;
    let mut game = Game {
        sim: Sim::new(&setup)?,
        scene: SceneBuilder::new(&setup),
        target: None,
        keys: [false; 4],
        started: Instant::now(),
        behind: Duration::ZERO,
        frames: 0,
        quit_after: std::env::var("MY_GAME_SECONDS")
            .ok()
            .and_then(|s| s.parse().ok())
            .map(Duration::from_secs_f32),
    };
    let start = RaceView::of(&game.sim).cars[1].position;
    EventLoop::new()?.run_app(&mut game)?;
    let bot = RaceView::of(&game.sim).cars[1].position;
    println!(
        "frames {} ticks {} bot drove {:.0} m hash {:016x}",
        game.frames,
        game.sim.tick().0,
        bot.distance(start),
        game.sim.state_hash()
    );
    Ok(())
}
