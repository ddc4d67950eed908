//! The game window (feature `render`): winit + wgpu + egui. Opens a window on any adapter wgpu
//! finds (software Vulkan included), runs the menus (`ui`), starts games (`client::game`, on a
//! thread of their own), draws the race interpolated between the last two ticks from a chase
//! camera with the HUD on top, maps keyboard and gamepad to the player's controls, and can take
//! a screenshot of what the window shows (tests, docs). Without a display or an adapter it
//! says so and points at the headless commands.
//! May import: everything in the crate; winit, wgpu, egui, egui-winit, egui-wgpu, gilrs.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use glam::{Quat, Vec3};
use thiserror::Error;
use winit::application::ApplicationHandler;
use winit::event::{ElementState, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::PhysicalKey;
use winit::window::{Window, WindowId};

use crate::client::controls::{self, Action, Held};
use crate::client::game::{Command, Game, GameView, Phase};
use crate::client::settings::Settings;
use crate::client::ui::{hud, Screen, Ui, UiAction};
use crate::net::discovery::{FoundGame, DISCOVERY_PORT};
use crate::render::camera::{Camera, ChaseSmoother};
use crate::render::gpu::{self, RenderError};
use crate::render::scene::{interpolate, SceneBuilder};
use crate::render::surface::WindowSurface;

/// Why the window could not run.
#[derive(Debug, Error)]
pub enum WindowError {
    /// No display to open a window on.
    #[error("no display to open a window on ({0}); the headless commands need none: `lockrace demo` (a LAN race), `lockrace sim`, `lockrace render --out race.png`")]
    NoDisplay(String),
    /// The renderer failed.
    #[error(transparent)]
    Render(#[from] RenderError),
    /// The window system failed.
    #[error("window: {0}")]
    Window(String),
    /// Writing the screenshot failed, or it never happened.
    #[error("screenshot: {0}")]
    Screenshot(String),
}

pub mod hud_layer;
mod options;
mod sound;
pub mod ui_paint;
pub use options::{PlayOptions, PlayReport, ShotWhen};

/// Where the settings live unless told otherwise.
pub fn default_settings_path() -> Option<PathBuf> {
    directories::ProjectDirs::from("", "", "lockrace").map(|d| d.config_dir().join("settings.ron"))
}

/// Opens the window and runs until it is closed (or `exit_after_s`).
pub fn play(options: PlayOptions) -> Result<PlayReport, WindowError> {
    #[cfg(target_os = "linux")]
    if std::env::var_os("DISPLAY").is_none() && std::env::var_os("WAYLAND_DISPLAY").is_none() {
        return Err(WindowError::NoDisplay(
            "neither DISPLAY nor WAYLAND_DISPLAY is set".into(),
        ));
    }
    let settings_path = options.settings_path.clone().or_else(default_settings_path);
    let (settings, settings_error) = match settings_path.as_deref().map(Settings::load) {
        Some(Ok(s)) => (s, None),
        Some(Err(e)) => (
            Settings::default(),
            Some(format!("settings not loaded, defaults used: {e}")),
        ),
        None => (Settings::default(), None),
    };
    let assets = Arc::new(
        crate::assets::Assets::with_folder(options.assets.as_deref())
            .map_err(|e| WindowError::Window(e.to_string()))?,
    );
    // The car models: the shipped ones, and any that the asset folder adds or replaces; a
    // broken model stops here with its file and problem, not mid-race.
    let models = match options.assets.as_deref() {
        Some(dir) => crate::render::model::load::with_dir(dir).map_err(|e| WindowError::Window(e.to_string()))?,
        None => crate::render::model::Models::shipped().clone(),
    };
    let mut ui = Ui::new(
        settings,
        assets.tracks.keys().cloned().collect(),
        assets.cars.keys().cloned().collect(),
    );
    ui.error = settings_error;
    // Replays are kept beside a settings file named on the command line (tests, portable
    // setups), else in the user's data directory.
    ui.replays_dir = match &options.settings_path {
        Some(path) => Some(path.parent().unwrap_or(std::path::Path::new(".")).join("replays")),
        None => crate::client::replay_library::default_dir(),
    };
    if let Some(t) = &options.track {
        if !assets.tracks.contains_key(t) {
            return Err(WindowError::Window(format!(
                "no track '{t}' (tracks: {})",
                assets.tracks.keys().cloned().collect::<Vec<_>>().join(", ")
            )));
        }
        ui.host.track = t.clone();
    }
    if let Some(l) = options.laps {
        ui.host.laps = l.max(1);
    }
    if let Some(c) = options.countdown {
        ui.host.countdown = c.min(10);
    }
    let event_loop = EventLoop::new().map_err(|e| WindowError::NoDisplay(e.to_string()))?;
    event_loop.set_control_flow(ControlFlow::Poll);
    let telemetry = match &options.telemetry {
        Some(path) => Some(crate::client::telemetry::Telemetry::create(path).map_err(WindowError::Window)?),
        None => None,
    };
    let sound = sound::WindowSound::open(&ui.settings.sound);
    let mut app = App {
        assets,
        models,
        marks: Default::default(),
        sound,
        options,
        settings_path,
        ui,
        gpu: None,
        game: None,
        held: Held::default(),
        follow: None,
        orbit: 0.0,
        tv: None,
        bumper: false,
        smoother: ChaseSmoother::default(),
        last_camera: None,
        builder: None,
        loading: None,
        started: Instant::now(),
        screen_since: (ShotWhen::Menu, Instant::now()),
        wrong_way: hud::Lasting::default(),
        wrong_way_shown: false,
        stuck: hud::Lasting::default(),
        telemetry,
        saved_recording: None,
        trial: None,
        last_frame: None,
        race_intervals: Vec::new(),
        report: PlayReport::default(),
        error: None,
        shot_taken: false,
        scan: None,
        #[cfg(feature = "gamepad")]
        gilrs: gilrs::Gilrs::new().ok(),
    };
    event_loop
        .run_app(&mut app)
        .map_err(|e| WindowError::Window(e.to_string()))?;
    if let Some(e) = app.error.take() {
        return Err(e);
    }
    if app.options.screenshot.is_some() && !app.shot_taken {
        return Err(WindowError::Screenshot(
            "the window closed before the screenshot was due".into(),
        ));
    }
    let mut report = app.report.clone();
    report.sound = app.sound.status().to_string();
    report.sound_frames = app.sound.frames;
    report.sound_played_s = app.sound.played_s();
    report.race_frames = app.race_intervals.len() as u32;
    if !app.race_intervals.is_empty() {
        let mean = app.race_intervals.iter().sum::<f64>() / app.race_intervals.len() as f64;
        let mut sorted = app.race_intervals.clone();
        sorted.sort_by(f64::total_cmp);
        report.race_frame_mean_ms = mean;
        report.race_frame_p50_ms = sorted[sorted.len() / 2];
        report.race_frame_p95_ms = sorted[sorted.len() * 95 / 100];
        report.race_frame_p99_ms = sorted[sorted.len() * 99 / 100];
        report.race_fps = 1000.0 / mean;
    }
    Ok(report)
}

struct Gpu {
    /// The window's surface, device and scene pipeline.
    target: WindowSurface,
    egui_ctx: egui::Context,
    egui_state: egui_winit::State,
    /// egui's textures (the font atlas and its updates); the shapes are drawn by `hud`.
    egui_renderer: egui_wgpu::Renderer,
    /// The UI over a race, drawn at most `hud_layer::HUD_HZ` times a second.
    hud: hud_layer::HudLayer,
}

struct App {
    /// The asset set every game of the window uses (`PlayOptions::assets`).
    assets: Arc<crate::assets::Assets>,
    /// The car models every race of the window draws.
    models: crate::render::model::Models,
    /// The current race's skid marks and tyre smoke.
    marks: crate::render::marks::TyreMarks,
    sound: sound::WindowSound,
    options: PlayOptions,
    settings_path: Option<PathBuf>,
    ui: Ui,
    gpu: Option<Gpu>,
    game: Option<Game>,
    held: Held,
    follow: Option<u8>,
    orbit: f32,
    /// The TV cameras, while they film instead of the chase camera.
    tv: Option<crate::render::camera::TvCameras>,
    /// The bumper camera instead of the chase camera (when no TV camera films).
    bumper: bool,
    smoother: ChaseSmoother,
    /// When the chase camera last moved (its smoothing runs on display time).
    last_camera: Option<Instant>,
    builder: Option<(Arc<crate::sim::RaceSetup>, SceneBuilder)>,
    /// The race whose loading card was shown last frame (its scene is built next).
    loading: Option<Arc<crate::sim::RaceSetup>>,
    started: Instant,
    screen_since: (ShotWhen, Instant),
    /// How long the followed car has driven against the track, and whether to warn.
    wrong_way: hud::Lasting,
    wrong_way_shown: bool,
    /// How long our own car has been stuck (the reset hint comes after a while).
    stuck: hud::Lasting,
    /// The recording last saved (each game publishes one).
    saved_recording: Option<Arc<Vec<u8>>>,
    /// The time trial under way (its ghost), if the game is one.
    trial: Option<crate::client::time_trial::TimeTrial>,
    /// Where race frames are logged (`PlayOptions::telemetry`).
    telemetry: Option<crate::client::telemetry::Telemetry>,
    last_frame: Option<Instant>,
    race_intervals: Vec<f64>,
    report: PlayReport,
    error: Option<WindowError>,
    shot_taken: bool,
    /// A LAN search the join menu asked for, running on a thread of its own (the menus stay
    /// responsive): the UI never touches sockets or threads itself.
    scan: Option<std::sync::mpsc::Receiver<Result<Vec<FoundGame>, String>>>,
    #[cfg(feature = "gamepad")]
    gilrs: Option<gilrs::Gilrs>,
}

fn init_gpu(
    event_loop: &ActiveEventLoop,
    size: (u32, u32),
    vsync: bool,
    look: &crate::render::look::LookChoice,
) -> Result<Gpu, WindowError> {
    let attributes = Window::default_attributes()
        .with_title("lockrace")
        .with_inner_size(winit::dpi::PhysicalSize::new(size.0, size.1));
    let window = Arc::new(
        event_loop
            .create_window(attributes)
            .map_err(|e| WindowError::Window(e.to_string()))?,
    );
    let target = WindowSurface::with_look(window.clone(), vsync, look)?;
    let (device, format) = (&target.device, target.config.format);
    let egui_ctx = egui::Context::default();
    let egui_state = egui_winit::State::new(
        egui_ctx.clone(),
        egui::ViewportId::ROOT,
        &window,
        Some(window.scale_factor() as f32),
        None,
        Some(device.limits().max_texture_dimension_2d as usize),
    );
    let egui_renderer = egui_wgpu::Renderer::new(device, format, egui_wgpu::RendererOptions::default());
    let hud = hud_layer::HudLayer::new(device, format);
    Ok(Gpu {
        target,
        egui_ctx,
        egui_state,
        egui_renderer,
        hud,
    })
}

mod keep;

impl App {
    fn start_game(&mut self, spec: crate::client::game::GameSpec) {
        self.trial = None;
        self.ui.trial_note = None;
        match Game::start(spec, self.assets.clone()) {
            Ok(game) => {
                self.game = Some(game);
                self.follow = None;
                self.builder = None;
                self.ui.paused = false;
                self.ui.ready = true;
            }
            Err(e) => self.ui.error = Some(format!("cannot start the game: {e}")),
        }
    }

    fn save_settings(&mut self) {
        if let (Some(path), Some(gpu)) = (&self.settings_path, self.gpu.as_mut()) {
            if let Err(e) = self.ui.settings.save(path) {
                self.ui.error = Some(format!("settings not saved: {e}"));
            }
            let size = winit::dpi::PhysicalSize::new(self.ui.settings.width, self.ui.settings.height);
            let _ = gpu.target.window.request_inner_size(size);
            gpu.target.config.present_mode = if self.ui.settings.vsync {
                wgpu::PresentMode::AutoVsync
            } else {
                wgpu::PresentMode::AutoNoVsync
            };
            gpu.target.surface.configure(&gpu.target.device, &gpu.target.config);
            gpu.target.set_render_scale(self.ui.settings.render_scale);
            self.report.render_scale = gpu.target.render_scale();
        }
    }

    fn on_key(&mut self, event_loop: &ActiveEventLoop, code: winit::keyboard::KeyCode, down: bool, repeat: bool) {
        let name = format!("{code:?}");
        if down && !repeat && self.ui.rebinding.is_some() && code != winit::keyboard::KeyCode::Escape {
            self.ui.key_for_rebinding(&name);
            return;
        }
        // F11: fullscreen (borderless, on the window's monitor) and back.
        if code == winit::keyboard::KeyCode::F11 && down && !repeat {
            if let Some(gpu) = &self.gpu {
                let full = gpu.target.window.fullscreen().is_none();
                gpu.target
                    .window
                    .set_fullscreen(full.then_some(winit::window::Fullscreen::Borderless(None)));
            }
            return;
        }
        if code == winit::keyboard::KeyCode::Escape && down && !repeat {
            self.ui.rebinding = None;
            match (&self.game, self.ui.screen) {
                (Some(_), _) => {
                    self.ui.paused = !self.ui.paused;
                    self.held.clear();
                }
                (None, Screen::Main) => event_loop.exit(),
                (None, _) => self.ui.screen = Screen::Main,
            }
            return;
        }
        for action in self.ui.settings.bindings.actions_of(&name) {
            // Chase, then the bumper, then the TV cameras, then chase again.
            if action == Action::Camera && down && !repeat {
                (self.bumper, self.tv) = match (self.bumper, self.tv.take()) {
                    (false, None) => (true, None),
                    (true, _) => (false, Some(self.tv_cameras())),
                    (false, Some(_)) => (false, None),
                };
            }
            if action == Action::NextCar && down && !repeat {
                let cars = self.builder.as_ref().map_or(0, |(s, _)| s.cars.len()) as u8;
                if cars > 0 {
                    self.follow = Some((self.follow.unwrap_or(0) + 1) % cars);
                    self.smoother = ChaseSmoother::default();
                }
            }
            self.held.set(action, down);
        }
    }

    /// The first gamepad's controls (neutral without one).
    #[cfg(feature = "gamepad")]
    fn pad_input(&mut self) -> crate::sim::input::PlayerInput {
        let Some(g) = self.gilrs.as_mut() else {
            return Default::default();
        };
        while g.next_event().is_some() {}
        let Some((_, pad)) = g.gamepads().next() else {
            return Default::default();
        };
        let trigger = |b| pad.button_data(b).map_or(0.0, |d| d.value());
        controls::pad_input(&controls::Pad {
            steer: pad.value(gilrs::Axis::LeftStickX),
            throttle: trigger(gilrs::Button::RightTrigger2),
            brake: trigger(gilrs::Button::LeftTrigger2),
            handbrake: pad.is_pressed(gilrs::Button::South),
            shift_up: pad.is_pressed(gilrs::Button::RightTrigger),
            shift_down: pad.is_pressed(gilrs::Button::LeftTrigger),
            righting: pad.is_pressed(gilrs::Button::North),
        })
    }

    /// Built without gamepads (feature `gamepad`).
    #[cfg(not(feature = "gamepad"))]
    fn pad_input(&mut self) -> crate::sim::input::PlayerInput {
        Default::default()
    }

    /// The screen the screenshot rule compares with.
    fn current_screen(&self, view: Option<&GameView>) -> ShotWhen {
        match view.map(|v| &v.phase) {
            None => ShotWhen::Menu,
            Some(Phase::Lobby) | Some(Phase::Connecting) => ShotWhen::Lobby,
            Some(Phase::Racing) => ShotWhen::Race,
            Some(_) => ShotWhen::Results,
        }
    }

    fn frame(&mut self, event_loop: &ActiveEventLoop) {
        let now = Instant::now();
        let view: Option<GameView> = self.game.as_ref().map(|g| g.view().clone());
        let screen = self.current_screen(view.as_ref());
        if screen != self.screen_since.0 {
            self.screen_since = (screen, now);
        }
        let racing = view.as_ref().is_some_and(|v| v.phase == Phase::Racing);
        self.keep_recording(view.as_ref());
        self.pace_and_drive(now, racing);
        let race = view.as_ref().map(|v| self.race_frame(now, v)).unwrap_or_default();
        let Some(mut gpu) = self.gpu.take() else { return };
        if let Some(result) = self.scan.as_ref().and_then(|rx| rx.try_recv().ok()) {
            self.ui.scan_finished(result);
            self.scan = None;
        }
        let actions = self.draw(&mut gpu, event_loop, now, (view.as_ref(), screen), &race);
        self.gpu = Some(gpu);
        self.report.frames += 1;
        self.report.phase = view.as_ref().map(|v| format!("{:?}", v.phase));
        if race.scene.is_none() {
            self.sound.quiet();
        }
        for action in actions {
            self.carry_out(action, event_loop, view.as_ref());
        }
        self.exit_when_done(event_loop);
    }

    /// Frame pacing while racing (after the first second of the race), and the controls:
    /// keyboard and gamepad, only while racing and not paused, sent to the game.
    fn pace_and_drive(&mut self, now: Instant, racing: bool) {
        if let Some(last) = self.last_frame.replace(now) {
            if racing && now.duration_since(self.screen_since.1) > Duration::from_secs(1) {
                self.race_intervals
                    .push(now.duration_since(last).as_secs_f64() * 1000.0);
            }
        }
        let driving = racing && !self.ui.paused;
        let pad = self.pad_input();
        let mut input = if driving {
            controls::merge(controls::keyboard_input(&self.held), pad)
        } else {
            Default::default()
        };
        // The gearbox choice rides in every input, so every peer and the replay shift alike.
        input.set(crate::sim::input::BUTTON_AUTO, self.ui.settings.automatic);
        input.set(crate::sim::input::BUTTON_ASSIST, self.ui.settings.assist);
        if let Some(g) = &self.game {
            g.set_input(input);
        }
        let dt = crate::sim::time::DT;
        if self.held.is(Action::OrbitLeft) {
            self.orbit += 1.5 * dt;
        }
        if self.held.is(Action::OrbitRight) {
            self.orbit -= 1.5 * dt;
        }
    }

    /// The race of this frame: the loading card for a new race's first frame, then its scene
    /// interpolated between the last two ticks, the camera, the sound and the HUD's data.
    fn race_frame(&mut self, now: Instant, v: &GameView) -> RaceFrame {
        let mut race = RaceFrame {
            loading: self.prepare_race(v),
            ..RaceFrame::default()
        };
        if let (Some((_, builder)), (previous, Some(latest))) = (&self.builder, &v.frames) {
            let follow = followable(&latest.view, self.follow.or(v.slot).unwrap_or(0));
            let (poses, alpha) = match previous {
                Some(p) => {
                    let span = latest.at.duration_since(p.at).as_secs_f32().max(1e-3);
                    let alpha = (now.duration_since(latest.at).as_secs_f32() / span).clamp(0.0, 1.0);
                    (interpolate(&p.view.poses(), &latest.view.poses(), alpha), alpha)
                }
                None => (latest.view.poses(), 0.0),
            };
            let mut s = builder.frame(&latest.view, follow, Some(&poses));
            self.marks.update(&latest.view);
            self.marks.draw(latest.view.tick, &mut s);
            // The ghost is a tick behind like the cars: from the previous view on.
            if let (Some(t), Some(slot)) = (&self.trial, v.slot) {
                let base = previous.as_ref().map_or(&latest.view, |p| &p.view);
                t.draw(base, slot, alpha, builder, &mut s);
                self.report.ghost_frames += u32::from(!s.ghosts.is_empty());
            }
            let (pos, rot) = s
                .cars
                .get(follow as usize)
                .copied()
                .unwrap_or((Vec3::ZERO, Quat::IDENTITY));
            let speed = latest.view.cars.get(follow as usize).map_or(0.0, |c| c.speed);
            // Measured in display time, so the camera lags alike at any frame rate.
            let dt = self
                .last_camera
                .map_or(1.0 / 60.0, |t| now.duration_since(t).as_secs_f32());
            self.last_camera = Some(now);
            let smoothed = self.smoother.push(pos, speed, dt);
            let chase = self.smoother.camera(smoothed, rot, speed, dt, self.orbit);
            let camera = match self.tv.as_mut() {
                Some(tv) => tv.film(pos),
                None if self.bumper => Camera::bumper(pos, rot),
                None => chase,
            };
            self.sound.frame(&latest.view, &poses, &camera, follow, dt);
            race.hud = hud::HudData::of(&latest.view, follow, v.slot == Some(follow));
            if let (Some(h), Some(t)) = (race.hud.as_mut(), &self.trial) {
                h.ghost_lap_s = t.ghost_lap().map(|g| crate::sim::time::Tick(g).seconds());
            }
            if let (Some(h), Some(setup)) = (race.hud.as_mut(), v.race_setup.as_ref()) {
                let track = &setup.track;
                h.outline = if h.outline_is_line {
                    track.bot_line().iter().map(|p| [p.x, p.z]).collect()
                } else {
                    track
                        .checkpoints
                        .iter()
                        .map(|g| [g.position[0], g.position[2]])
                        .collect()
                };
            }
            if let Some(h) = race.hud.as_mut() {
                // Names from the lobby, colours as the cars are drawn.
                for line in &mut h.tower {
                    if let Some(e) = v.lobby.iter().find(|e| e.slot == Some(line.slot)) {
                        line.name = e.nick.clone();
                    } else {
                        line.name = format!("bot {}", line.slot + 1);
                    }
                    line.color = crate::render::scene::car_color(line.slot).map(|c| (c.clamp(0.0, 1.0) * 255.0) as u8);
                }
            }
            if let Some(log) = self.telemetry.as_mut() {
                if !log.log(&latest.view, follow) {
                    self.telemetry = None;
                }
            }
            let against = race.hud.as_ref().is_some_and(|h| h.against_track);
            self.wrong_way_shown = self.wrong_way.update(latest.view.tick, against, hud::WRONG_WAY_TICKS);
            let stuck = race.hud.as_ref().is_some_and(|h| h.stuck && h.follow.1);
            if self.stuck.update(latest.view.tick, stuck, hud::STUCK_HINT_TICKS) {
                let keys = self
                    .ui
                    .settings
                    .bindings
                    .keys_of(crate::client::controls::Action::Respawn);
                if let Some(h) = race.hud.as_mut() {
                    h.reset_hint = Some(hud::reset_hint(keys));
                }
            }
            self.report.cars = s.cars.len();
            race.scene = Some((s, camera));
        }
        race
    }

    /// A new race first shows the loading card for a frame (returned: its track and car
    /// count), then builds its scene builder, marks, sound and cameras.
    fn prepare_race(&mut self, v: &GameView) -> Option<(String, usize)> {
        let setup = v.race_setup.as_ref()?;
        let built = self.builder.as_ref().is_some_and(|(s, _)| Arc::ptr_eq(s, setup));
        if !built && !self.loading.as_ref().is_some_and(|s| Arc::ptr_eq(s, setup)) {
            self.builder = None;
            self.loading = Some(setup.clone());
            self.report.loading_frames += 1;
            return Some((setup.track.display_name.clone(), setup.cars.len()));
        }
        if !built {
            self.loading = None;
            self.builder = Some((setup.clone(), SceneBuilder::with_models(setup, &self.models)));
            self.marks = crate::render::marks::TyreMarks::for_surfaces(&setup.surfaces.surfaces);
            self.sound.new_race(&setup.surfaces.surfaces);
            self.smoother = ChaseSmoother::default();
            if self.tv.is_some() {
                self.tv = Some(self.tv_cameras());
            }
        }
        None
    }

    /// The UI (menus, or the HUD and the game's screens over a race), then the frame drawn,
    /// the screenshot taken if one is due, and presented. Returns what the UI asked for.
    fn draw(
        &mut self,
        gpu: &mut Gpu,
        event_loop: &ActiveEventLoop,
        now: Instant,
        (view, screen): (Option<&GameView>, ShotWhen),
        race: &RaceFrame,
    ) -> Vec<UiAction> {
        // The UI.
        let raw = gpu.egui_state.take_egui_input(&gpu.target.window);
        // Over a race the UI is an overlay drawn anew at most HUD_HZ times a second.
        let layered = race.scene.is_some();
        let size = (gpu.target.config.width, gpu.target.config.height);
        let typing = gpu.egui_ctx.egui_wants_keyboard_input();
        let redraw = gpu.hud.due(layered, now, size, &raw.events, typing);
        let fps = self
            .race_intervals
            .iter()
            .rev()
            .take(30)
            .copied()
            .sum::<f64>()
            .max(1e-3);
        let fps = self.race_intervals.len().min(30) as f64 * 1000.0 / fps;
        let mut actions = Vec::new();
        let ui = &mut self.ui;
        let loading = &race.loading;
        let wrong_way = self.wrong_way_shown;
        let output = gpu.egui_ctx.run_ui(raw, |root| {
            let ctx = root.ctx().clone();
            match view {
                None => actions = ui.menus(&ctx),
                Some(v) => {
                    if let (Phase::Racing | Phase::RaceOver, Some(h)) = (&v.phase, race.hud.as_ref()) {
                        hud::draw(&ctx, h, &v.net, &v.notices, fps as f32, wrong_way);
                    }
                    if let Some((track, cars)) = &loading {
                        crate::client::ui::loading::draw(&ctx, track, *cars);
                    }
                    actions = ui.game(&ctx, v);
                }
            }
        });
        gpu.egui_state
            .handle_platform_output(&gpu.target.window, output.platform_output);
        let primitives = if !layered || redraw {
            gpu.egui_ctx.tessellate(output.shapes, output.pixels_per_point)
        } else {
            Vec::new()
        };
        // Texture changes are applied (and the frees remembered) before anything can return.
        let mut textures = output.textures_delta;
        for (id, deltas) in textures.set.drain() {
            for delta in &deltas {
                gpu.egui_renderer
                    .update_texture(&gpu.target.device, &gpu.target.queue, id, delta);
            }
        }
        let freed: Vec<egui::TextureId> = textures.free.drain().collect();
        // Draw.
        let Some(frame) = gpu.target.next_frame() else {
            return actions;
        };
        let target = frame.texture.create_view(&wgpu::TextureViewDescriptor::default());
        let mut encoder = gpu
            .target
            .device
            .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("frame") });
        let aspect = gpu.target.config.width as f32 / gpu.target.config.height.max(1) as f32;
        if let Some((s, camera)) = &race.scene {
            gpu.target
                .scene
                .prepare(&gpu.target.device, &gpu.target.queue, s, camera, aspect);
        }
        gpu.target.encode_scene(&mut encoder, &target, race.scene.is_some());
        let screen_desc = egui_wgpu::ScreenDescriptor {
            size_in_pixels: [gpu.target.config.width, gpu.target.config.height],
            pixels_per_point: output.pixels_per_point,
        };
        gpu.hud.draw(
            layered,
            redraw,
            now,
            &gpu.target.device,
            &gpu.target.queue,
            &mut encoder,
            &gpu.egui_renderer,
            &primitives,
            &screen_desc,
            &target,
        );
        self.report.hud_redraws = gpu.hud.redraws;
        // The screenshot: what this frame puts in the window, read back before presenting.
        let shot_due = self.options.screenshot.is_some()
            && !self.shot_taken
            && self.options.screenshot_on.unwrap_or(ShotWhen::Menu) == screen
            && now.duration_since(self.screen_since.1).as_secs_f32() >= self.options.screenshot_after_s;
        let readback = (shot_due && gpu.target.can_capture).then(|| {
            let buffer = gpu::readback_buffer(&gpu.target.device, gpu.target.config.width, gpu.target.config.height);
            gpu::copy_to_buffer(
                &mut encoder,
                &frame.texture,
                &buffer,
                gpu.target.config.width,
                gpu.target.config.height,
            );
            buffer
        });
        gpu.target.queue.submit([encoder.finish()]);
        if let Some(buffer) = readback {
            self.write_screenshot(gpu, &buffer, event_loop);
        } else if shot_due {
            self.error = Some(WindowError::Screenshot(
                "this surface cannot be read back (no COPY_SRC usage)".into(),
            ));
            event_loop.exit();
        }
        gpu.target.window.pre_present_notify();
        gpu.target.queue.present(frame);
        for id in &freed {
            gpu.egui_renderer.free_texture(id);
        }
        actions
    }

    /// The screenshot read back into `buffer`, written as a PNG (opaque).
    fn write_screenshot(&mut self, gpu: &Gpu, buffer: &wgpu::Buffer, event_loop: &ActiveEventLoop) {
        let Some(path) = self.options.screenshot.clone() else {
            return;
        };
        let bgra = matches!(
            gpu.target.config.format,
            wgpu::TextureFormat::Bgra8Unorm | wgpu::TextureFormat::Bgra8UnormSrgb
        );
        let written = gpu::read_image(
            &gpu.target.device,
            buffer,
            gpu.target.config.width,
            gpu.target.config.height,
            bgra,
        )
        .and_then(|mut image| {
            for px in image.rgba.chunks_exact_mut(4) {
                px[3] = 255;
            }
            image.write_png(&path)
        });
        match written {
            Ok(()) => {
                self.shot_taken = true;
                self.report.screenshot = Some(path.display().to_string());
            }
            Err(e) => {
                self.error = Some(WindowError::Screenshot(e.to_string()));
                event_loop.exit();
            }
        }
    }

    /// Carries out what the UI asked for.
    fn carry_out(&mut self, action: UiAction, event_loop: &ActiveEventLoop, view: Option<&GameView>) {
        self.sound.click();
        match action {
            UiAction::Start(spec) => self.start_game(spec),
            UiAction::Game(c) => {
                if let Some(g) = &self.game {
                    g.send(c);
                }
            }
            UiAction::TimeTrial(ghost) => self.start_time_trial(ghost),
            UiAction::Leave => {
                self.game = None;
                self.trial = None;
                self.builder = None;
                self.held.clear();
            }
            UiAction::SettingsChanged => {
                self.sound.set_volumes(&self.ui.settings.sound);
                self.save_settings();
            }
            UiAction::ScanLan => self.scan = Some(start_scan()),
            UiAction::WatchReplay(path) => match read_replay(&path) {
                Ok(bytes) => self.start_game(crate::client::game::GameSpec::Replay(bytes)),
                Err(e) => self.ui.error = Some(e.to_string()),
            },
            UiAction::SaveReplayAs(typed) => self.save_replay_as(&typed, view),
            UiAction::Quit => event_loop.exit(),
        }
    }

    /// The window closes at `--exit-after`, or once its screenshot is taken, or gives up on a
    /// screenshot that never comes (a screen never reached).
    fn exit_when_done(&mut self, event_loop: &ActiveEventLoop) {
        let elapsed = self.started.elapsed().as_secs_f32();
        let pending = self.options.screenshot.is_some() && !self.shot_taken;
        match self.options.exit_after_s {
            Some(t) if elapsed >= t && !pending => event_loop.exit(),
            // A screenshot without an exit time closes the window once taken.
            None if self.options.screenshot.is_some() && self.shot_taken => event_loop.exit(),
            _ => {}
        }
        if pending && elapsed >= self.options.exit_after_s.unwrap_or(0.0) + SCREENSHOT_PATIENCE_S {
            self.error = Some(WindowError::Screenshot(format!(
                "the {:?} screen was not reached within {elapsed:.0} s",
                self.options.screenshot_on.unwrap_or(ShotWhen::Menu),
            )));
            event_loop.exit();
        }
    }
}

/// What a frame shows of the race: the loading card of a new race (its track and car count),
/// or the scene with its camera and the HUD's data.
#[derive(Default)]
struct RaceFrame {
    loading: Option<(String, usize)>,
    scene: Option<(crate::render::scene::Scene, Camera)>,
    hud: Option<hud::HudData>,
}

/// A replay file's bytes (see [`crate::client::replay_library::read`]).
fn read_replay(path: &std::path::Path) -> Result<Vec<u8>, WindowError> {
    crate::client::replay_library::read(path).map_err(WindowError::Window)
}

/// How long past `exit_after_s` the window waits for a screenshot's screen.
const SCREENSHOT_PATIENCE_S: f32 = 300.0;

impl ApplicationHandler for App {
    fn resumed(&mut self, event_loop: &ActiveEventLoop) {
        if self.gpu.is_some() {
            return;
        }
        let size = self
            .options
            .size
            .unwrap_or((self.ui.settings.width, self.ui.settings.height));
        match init_gpu(event_loop, size, self.ui.settings.vsync, &self.options.look) {
            Ok(mut gpu) => {
                self.report.adapter = gpu.target.adapter.clone();
                self.report.format = format!("{:?}", gpu.target.config.format);
                self.report.look = Some(gpu.target.scene.look());
                gpu.target
                    .set_render_scale(self.options.look.render_scale.unwrap_or(self.ui.settings.render_scale));
                self.report.render_scale = gpu.target.render_scale();
                self.report.width = gpu.target.config.width;
                self.report.height = gpu.target.config.height;
                self.gpu = Some(gpu);
            }
            Err(e) => {
                self.error = Some(e);
                event_loop.exit();
                return;
            }
        }
        if let Some(path) = self.options.replay.clone() {
            match read_replay(&path) {
                Ok(bytes) => self.start_game(crate::client::game::GameSpec::Replay(bytes)),
                Err(e) => {
                    self.error = Some(e);
                    event_loop.exit();
                }
            }
        } else if let Some(ghost) = self.options.time_trial.clone() {
            self.start_time_trial(ghost);
            if let Some(e) = self.ui.error.clone().filter(|_| self.game.is_none()) {
                self.error = Some(WindowError::Window(e));
                event_loop.exit();
            }
        } else if let Some(bots) = self.options.local_bots {
            let mut spec = self.ui.local_race(bots);
            if let crate::client::game::GameSpec::Host(h) = &mut spec {
                h.plan.autopilot = self.options.autopilot;
                if let Some(races) = self.options.races {
                    h.plan.race_type = crate::sim::race::RaceType::Tournament { races };
                }
            }
            self.start_game(spec);
        } else if self.options.lobby {
            let mut spec = self.ui.local_race(self.ui.host.bots);
            if let crate::client::game::GameSpec::Host(h) = &mut spec {
                h.plan.players = 2;
                h.plan.autostart = false;
            }
            self.start_game(spec);
            if let Some(g) = &self.game {
                g.send(Command::Chat("glhf!".into()));
            }
        }
        self.started = Instant::now();
    }

    fn window_event(&mut self, event_loop: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        let Some(gpu) = self.gpu.as_mut() else { return };
        let response = gpu.egui_state.on_window_event(&gpu.target.window, &event);
        match event {
            WindowEvent::CloseRequested => event_loop.exit(),
            WindowEvent::Resized(size) if size.width > 0 && size.height > 0 => {
                gpu.target.resize(size.width, size.height);
            }
            WindowEvent::Focused(false) => self.held.clear(),
            WindowEvent::KeyboardInput { event, .. } => {
                // Keys typed into a text field are egui's; driving keys are the game's.
                let typing = response.consumed && gpu.egui_ctx.egui_wants_keyboard_input();
                if let (PhysicalKey::Code(code), false) = (event.physical_key, typing) {
                    self.on_key(event_loop, code, event.state == ElementState::Pressed, event.repeat);
                }
            }
            WindowEvent::RedrawRequested => {
                self.frame(event_loop);
                if let Some(gpu) = self.gpu.as_ref() {
                    gpu.target.window.request_redraw();
                }
            }
            _ => {}
        }
    }

    fn about_to_wait(&mut self, _event_loop: &ActiveEventLoop) {
        if let Some(gpu) = self.gpu.as_ref() {
            gpu.target.window.request_redraw();
        }
    }
}

/// Starts a LAN scan (a broadcast query on the discovery port) on a thread of its own.
fn start_scan() -> std::sync::mpsc::Receiver<Result<Vec<FoundGame>, String>> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let target = std::net::SocketAddr::from(([255, 255, 255, 255], DISCOVERY_PORT));
        let result = crate::peer::discovery::scan(target, Duration::from_millis(1200))
            .map_err(|e| format!("search failed: {e}"));
        let _ = tx.send(result);
    });
    rx
}

/// The car the camera, the HUD and the listener follow: `wanted`, or, when that car has left
/// the world (retired, knocked out), the next one in slot order that has not (the old host's
/// car after a migration was slot 0, every spectator's default).
fn followable(view: &crate::sim::view::RaceView, wanted: u8) -> u8 {
    let n = view.cars.len();
    (0..n)
        .map(|k| (wanted as usize + k) % n)
        .find(|&i| view.cars[i].present)
        .map_or(wanted, |i| i as u8)
}
