//! The game's screens with egui (feature `render`): main menu, settings, host game, join game
//! (address or a game found on the LAN, join code, play or spectate), lobby, the loading card
//! (`loading`), the in-race HUD (`hud`), pause, results, connection lost. Screens read the game's published view
//! (`client::game::GameView`) and answer with [`UiAction`]s that the window carries out; they own
//! no game state and never touch the sim.
//! May import: egui, client::{view, settings, controls, replay_library}, net::{messages, discovery, secure}, sim::{race, race_control, time}, assets.

pub mod hud;
pub mod loading;
mod replays;
mod results;

use std::time::Duration;

use egui::{Align2, Color32, RichText, Vec2};

use crate::client::controls::Action;
use crate::client::settings::{Settings, RESOLUTIONS};
use crate::client::view::{self, Command, GameSpec, GameView, HostPlan, HostSpec, JoinSpec, Phase};
use crate::net::discovery::FoundGame;
use crate::sim::race::RaceType;
use crate::sim::race_control::StartRules;

/// Which menu is open when no game runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Screen {
    /// The main menu.
    Main,
    /// Settings.
    Settings,
    /// Host a game.
    Host,
    /// Join a game.
    Join,
    /// The replays kept.
    Replays,
}

/// What the window should do after a frame of the UI.
#[derive(Clone, Debug, PartialEq)]
pub enum UiAction {
    /// Start this game.
    Start(GameSpec),
    /// Send a command to the running game.
    Game(Command),
    /// Leave the running game (back to the main menu).
    Leave,
    /// Settings changed: save them and apply the window size and vsync.
    SettingsChanged,
    /// Search the LAN for games; the window answers with [`Ui::scan_finished`].
    ScanLan,
    /// Watch this replay file.
    WatchReplay(std::path::PathBuf),
    /// A time trial: against the best lap of this replay file (its track), or one's own best
    /// on the host form's track.
    TimeTrial(Option<std::path::PathBuf>),
    /// Save the replay of the race just run where the player typed (see
    /// `client::replay_library::save_as`).
    SaveReplayAs(String),
    /// Close the program.
    Quit,
}

/// The host form.
#[derive(Clone, Debug, PartialEq)]
pub struct HostForm {
    /// UDP port.
    pub port: u16,
    /// Track.
    pub track: String,
    /// Laps.
    pub laps: u8,
    /// Bot cars.
    pub bots: u8,
    /// Player slots (the host's included).
    pub players: u8,
    /// 0 single race, 1 tournament, 2 knock-out.
    pub race_type: usize,
    /// Races of a tournament.
    pub races: u8,
    /// Require a join code (made up when hosting).
    pub code: bool,
    /// Start-light countdown (s, 0: none).
    pub countdown: u8,
}

/// The join form.
#[derive(Debug, Default)]
pub struct JoinForm {
    /// Host address.
    pub address: String,
    /// Join code.
    pub code: String,
    /// Watch only.
    pub spectate: bool,
    /// Games found on the LAN.
    pub found: Vec<FoundGame>,
    /// A scan asked for ([`UiAction::ScanLan`]) and not yet answered ([`Ui::scan_finished`]).
    pub scanning: bool,
    /// Why the last scan failed.
    pub scan_error: Option<String>,
}

/// The screens' own state (forms, text being typed).
pub struct Ui {
    /// The menu open when no game runs.
    pub screen: Screen,
    /// The player's settings (the window saves them on [`UiAction::SettingsChanged`]).
    pub settings: Settings,
    /// Host form.
    pub host: HostForm,
    /// Join form.
    pub join: JoinForm,
    /// Chat line being typed.
    pub chat_line: String,
    /// The pause menu is open (the race goes on: it is a network game).
    pub paused: bool,
    /// Waiting for a key to bind to this action.
    pub rebinding: Option<Action>,
    /// An error to show (a game that could not start, settings that could not be saved).
    pub error: Option<String>,
    /// Tracks and cars of the embedded assets.
    pub tracks: Vec<String>,
    /// Cars.
    pub cars: Vec<String>,
    /// Ready (peer, lobby).
    pub ready: bool,
    /// Where the replays of one's races are kept (none: not saved).
    pub replays_dir: Option<std::path::PathBuf>,
    /// The replays listed on the Replays screen, newest first.
    pub replays: Vec<std::path::PathBuf>,
    /// The replay of the race just run, once saved.
    pub saved_replay: Option<std::path::PathBuf>,
    /// The lobby's nick field.
    pub lobby_nick: String,
    /// What the last time trial did with its best lap (results screen).
    pub trial_note: Option<String>,
    /// The "save replay as" field, and where it last saved one.
    pub save_as: (String, Option<std::path::PathBuf>),
}

fn race_type_of(index: usize, races: u8) -> RaceType {
    match index {
        1 => RaceType::Tournament { races: races.max(2) },
        2 => RaceType::KnockOut,
        _ => RaceType::Single,
    }
}

fn race_type_name(t: RaceType) -> String {
    match t {
        RaceType::Single => "single race".into(),
        RaceType::Tournament { races } => format!("tournament of {races} races"),
        RaceType::KnockOut => "knock-out".into(),
    }
}

fn big_button(ui: &mut egui::Ui, text: &str) -> bool {
    ui.add_sized([260.0, 40.0], egui::Button::new(RichText::new(text).size(20.0)))
        .clicked()
}

/// A centred menu window.
fn menu<R>(ctx: &egui::Context, title: &str, add: impl FnOnce(&mut egui::Ui) -> R) -> Option<R> {
    egui::Window::new(RichText::new(title).size(22.0))
        .anchor(Align2::CENTER_CENTER, Vec2::ZERO)
        .collapsible(false)
        .resizable(false)
        .show(ctx, add)
        .and_then(|r| r.inner)
}

impl Ui {
    /// The answer to a [`UiAction::ScanLan`]: the games found, or why the search failed.
    pub fn scan_finished(&mut self, result: Result<Vec<FoundGame>, String>) {
        match result {
            Ok(found) => {
                self.join.scan_error = None;
                self.join.found = found;
            }
            Err(e) => self.join.scan_error = Some(e),
        }
        self.join.scanning = false;
    }

    /// Screens over `tracks` and `cars` with these settings.
    pub fn new(settings: Settings, tracks: Vec<String>, cars: Vec<String>) -> Ui {
        let track = tracks
            .iter()
            .find(|t| *t == "circuit")
            .or(tracks.first())
            .cloned()
            .unwrap_or_default();
        Ui {
            screen: Screen::Main,
            host: HostForm {
                port: settings.host_port,
                track,
                laps: 2,
                bots: 3,
                players: 2,
                race_type: 0,
                races: 3,
                code: false,
                countdown: 3,
            },
            join: JoinForm {
                address: settings.last_host.clone(),
                ..JoinForm::default()
            },
            settings,
            chat_line: String::new(),
            paused: false,
            rebinding: None,
            error: None,
            tracks,
            cars,
            ready: true,
            replays_dir: None,
            replays: Vec::new(),
            saved_replay: None,
            save_as: (String::new(), None),
            lobby_nick: String::new(),
            trial_note: None,
        }
    }

    /// The spec of a local race against bots with the host form's track.
    pub fn local_race(&self, bots: u8) -> GameSpec {
        GameSpec::Host(HostSpec {
            bind: view::loopback_bind(),
            plan: HostPlan {
                track: self.host.track.clone(),
                laps: Some(self.host.laps),
                start: StartRules::countdown_seconds(self.host.countdown),
                bots,
                players: 1,
                race_type: RaceType::Single,
                car: self.settings.car.clone(),
                nick: self.settings.nick.clone(),
                code: None,
                discovery_port: None,
                autostart: true,
                autopilot: false,
                ..HostPlan::default()
            },
        })
    }

    /// Draws the menus (no game running). Returns what to do.
    pub fn menus(&mut self, ctx: &egui::Context) -> Vec<UiAction> {
        let mut actions = Vec::new();
        egui::Area::new(egui::Id::unique("title"))
            .anchor(Align2::CENTER_TOP, Vec2::new(0.0, 40.0))
            .show(ctx, |ui| {
                ui.label(RichText::new("LOCKRACE").size(56.0).strong().color(Color32::WHITE));
                ui.label(
                    RichText::new("deterministic lockstep LAN racing")
                        .size(18.0)
                        .color(Color32::from_gray(230)),
                );
            });
        if let Some(e) = self.error.clone() {
            egui::Area::new(egui::Id::unique("error"))
                .anchor(Align2::CENTER_BOTTOM, Vec2::new(0.0, -30.0))
                .show(ctx, |ui| {
                    egui::Frame::popup(ui.style()).show(ui, |ui| {
                        ui.label(RichText::new(e).color(Color32::from_rgb(255, 90, 60)).size(16.0));
                        if ui.button("OK").clicked() {
                            self.error = None;
                        }
                    });
                });
        }
        match self.screen {
            Screen::Main => self.main_menu(ctx, &mut actions),
            Screen::Settings => self.settings_menu(ctx, &mut actions),
            Screen::Host => self.host_menu(ctx, &mut actions),
            Screen::Join => self.join_menu(ctx, &mut actions),
            Screen::Replays => self.replays_menu(ctx, &mut actions),
        }
        actions
    }

    fn main_menu(&mut self, ctx: &egui::Context, actions: &mut Vec<UiAction>) {
        menu(ctx, "Main menu", |ui| {
            ui.vertical_centered(|ui| {
                ui.label(format!("Driving as {}", self.settings.nick));
                ui.add_space(8.0);
                if big_button(ui, "Race against bots") {
                    actions.push(UiAction::Start(self.local_race(self.host.bots.max(1))));
                }
                if big_button(ui, "Time trial") {
                    actions.push(UiAction::TimeTrial(None));
                }
                if big_button(ui, "Host a LAN game") {
                    self.screen = Screen::Host;
                }
                if big_button(ui, "Join a LAN game") {
                    self.screen = Screen::Join;
                }
                if big_button(ui, "Replays") {
                    self.replays = self
                        .replays_dir
                        .as_deref()
                        .map(crate::client::replay_library::list)
                        .unwrap_or_default();
                    self.screen = Screen::Replays;
                }
                if big_button(ui, "Settings") {
                    self.screen = Screen::Settings;
                }
                if big_button(ui, "Quit") {
                    actions.push(UiAction::Quit);
                }
            });
        });
    }

    fn settings_menu(&mut self, ctx: &egui::Context, actions: &mut Vec<UiAction>) {
        menu(ctx, "Settings", |ui| {
            egui::Grid::new("settings")
                .num_columns(2)
                .spacing([16.0, 8.0])
                .show(ui, |ui| {
                    ui.label("Nick");
                    if ui
                        .add(egui::TextEdit::singleline(&mut self.settings.nick).char_limit(16))
                        .changed()
                    {
                        // Only what the protocol carries (the host would refuse the rest).
                        self.settings.nick.retain(|c| c.is_ascii_graphic() || c == ' ');
                    }
                    ui.end_row();
                    ui.label("Car");
                    egui::ComboBox::from_id_salt("car")
                        .selected_text(self.settings.car.clone())
                        .show_ui(ui, |ui| {
                            for c in &self.cars {
                                ui.selectable_value(&mut self.settings.car, c.clone(), c);
                            }
                        });
                    ui.end_row();
                    ui.label("Resolution");
                    egui::ComboBox::from_id_salt("resolution")
                        .selected_text(format!("{} x {}", self.settings.width, self.settings.height))
                        .show_ui(ui, |ui| {
                            for (w, h) in RESOLUTIONS {
                                if ui
                                    .selectable_label(
                                        (self.settings.width, self.settings.height) == (w, h),
                                        format!("{w} x {h}"),
                                    )
                                    .clicked()
                                {
                                    self.settings.width = w;
                                    self.settings.height = h;
                                }
                            }
                        });
                    ui.end_row();
                    ui.label("Vsync");
                    ui.checkbox(&mut self.settings.vsync, "wait for the display");
                    ui.end_row();
                    ui.label("Render scale");
                    ui.add(
                        egui::Slider::new(&mut self.settings.render_scale, 50..=100)
                            .suffix(" %")
                            .text("of the window's pixels a side (fewer: faster, softer)"),
                    );
                    ui.end_row();
                    ui.label("Gearbox");
                    ui.checkbox(&mut self.settings.automatic, "automatic (the shift keys do nothing)");
                    ui.checkbox(
                        &mut self.settings.assist,
                        "stability assist (steering eased at speed, traction control, ABS)",
                    );
                    ui.add(egui::Slider::new(&mut self.settings.keep_replays, 0..=50).text("replays kept"));
                    ui.end_row();
                    let sound = &mut self.settings.sound;
                    ui.label("Sound");
                    ui.horizontal(|ui| {
                        ui.add(egui::Slider::new(&mut sound.master, 0..=100).text("master"));
                        ui.add(egui::Slider::new(&mut sound.engine, 0..=100).text("engines"));
                        ui.add(egui::Slider::new(&mut sound.effects, 0..=100).text("effects"));
                        ui.checkbox(&mut sound.muted, "mute");
                    });
                    ui.end_row();
                });
            ui.separator();
            ui.label(RichText::new("Controls (click, then press a key)").strong());
            egui::Grid::new("keys")
                .num_columns(2)
                .spacing([16.0, 4.0])
                .show(ui, |ui| {
                    for action in Action::ALL {
                        ui.label(action.label());
                        let text = if self.rebinding == Some(action) {
                            "press a key...".to_string()
                        } else {
                            self.settings.bindings.keys_of(action).join(", ")
                        };
                        if ui.button(text).clicked() {
                            self.rebinding = Some(action);
                        }
                        ui.end_row();
                    }
                });
            ui.label(
                "Gamepad: left stick steers, triggers drive and brake, A handbrake, bumpers shift, Y rights the car.",
            );
            ui.separator();
            ui.horizontal(|ui| {
                if ui.button("Save").clicked() {
                    self.settings = self.settings.clone().sanitized();
                    actions.push(UiAction::SettingsChanged);
                    self.screen = Screen::Main;
                }
                if ui.button("Back").clicked() {
                    self.screen = Screen::Main;
                }
            });
        });
    }

    /// A key pressed while rebinding: returns true when it was taken.
    pub fn key_for_rebinding(&mut self, key: &str) -> bool {
        match self.rebinding.take() {
            Some(action) => {
                self.settings.bindings.rebind(action, key);
                true
            }
            None => false,
        }
    }

    fn host_menu(&mut self, ctx: &egui::Context, actions: &mut Vec<UiAction>) {
        menu(ctx, "Host a LAN game", |ui| {
            race_form(ui, &mut self.host, &self.tracks, true);
            ui.checkbox(&mut self.host.code, "require a join code (shown in the lobby)");
            ui.horizontal(|ui| {
                if ui.button(RichText::new("Host").size(18.0)).clicked() {
                    let code = self.host.code.then(crate::net::secure::generate_code);
                    self.settings.host_port = self.host.port;
                    let plan = HostPlan {
                        track: self.host.track.clone(),
                        laps: Some(self.host.laps),
                        start: StartRules::countdown_seconds(self.host.countdown),
                        bots: self.host.bots,
                        players: self.host.players,
                        race_type: race_type_of(self.host.race_type, self.host.races),
                        car: self.settings.car.clone(),
                        nick: self.settings.nick.clone(),
                        code,
                        discovery_port: Some(crate::net::discovery::DISCOVERY_PORT),
                        // The host presses Start.
                        autostart: false,
                        autopilot: false,
                        ..HostPlan::default()
                    };
                    let bind = view::lan_bind(self.host.port);
                    actions.push(UiAction::Start(GameSpec::Host(HostSpec { bind, plan })));
                }
                if ui.button("Back").clicked() {
                    self.screen = Screen::Main;
                }
            });
        });
    }

    fn join_menu(&mut self, ctx: &egui::Context, actions: &mut Vec<UiAction>) {
        menu(ctx, "Join a LAN game", |ui| {
            egui::Grid::new("join")
                .num_columns(2)
                .spacing([16.0, 8.0])
                .show(ui, |ui| {
                    ui.label("Host address");
                    ui.add(egui::TextEdit::singleline(&mut self.join.address).char_limit(64));
                    ui.end_row();
                    ui.label("Join code");
                    ui.add(
                        egui::TextEdit::singleline(&mut self.join.code)
                            .char_limit(16)
                            .hint_text("if the host set one"),
                    );
                    ui.end_row();
                    ui.label("Mode");
                    ui.horizontal(|ui| {
                        ui.radio_value(&mut self.join.spectate, false, "play");
                        ui.radio_value(&mut self.join.spectate, true, "spectate");
                    });
                    ui.end_row();
                });
            ui.separator();
            ui.horizontal(|ui| {
                ui.label(RichText::new("Games on this network").strong());
                let label = if self.join.scanning { "searching..." } else { "Search" };
                if ui.add_enabled(!self.join.scanning, egui::Button::new(label)).clicked() {
                    self.join.scanning = true;
                    actions.push(UiAction::ScanLan);
                }
            });
            if let Some(e) = &self.join.scan_error {
                ui.colored_label(Color32::from_rgb(255, 90, 60), e);
            }
            if self.join.found.is_empty() && !self.join.scanning {
                ui.label("none found yet");
            }
            for game in &self.join.found {
                let info = &game.info;
                let text = format!(
                    "{}  {}  {}/{} players  {:?}{}",
                    info.nick,
                    info.track,
                    info.players,
                    info.slots,
                    info.state,
                    if info.code_required { "  (code)" } else { "" }
                );
                if ui
                    .selectable_label(self.join.address == game.addr.to_string(), text)
                    .clicked()
                {
                    self.join.address = game.addr.to_string();
                }
            }
            ui.separator();
            ui.horizontal(|ui| {
                if ui.button(RichText::new("Join").size(18.0)).clicked() {
                    match view::parse_address(&self.join.address) {
                        Ok(host) => {
                            let code = self.join.code.trim();
                            let code = if code.is_empty() {
                                None
                            } else {
                                crate::net::secure::normalize_code(code)
                            };
                            if !self.join.code.trim().is_empty() && code.is_none() {
                                self.error = Some(format!("'{}' is not a join code", self.join.code.trim()));
                            } else {
                                self.settings.last_host = self.join.address.clone();
                                actions.push(UiAction::Start(GameSpec::Join(JoinSpec {
                                    host,
                                    nick: self.settings.nick.clone(),
                                    car: self.settings.car.clone(),
                                    spectate: self.join.spectate,
                                    code,
                                })));
                            }
                        }
                        Err(e) => self.error = Some(e),
                    }
                }
                if ui.button("Back").clicked() {
                    self.screen = Screen::Main;
                }
            });
        });
    }

    /// Draws the screens of a running game: lobby, connecting, pause, results, connection
    /// lost (the HUD is drawn by the window with [`hud::draw`]).
    pub fn game(&mut self, ctx: &egui::Context, view: &GameView) -> Vec<UiAction> {
        let mut actions = Vec::new();
        match &view.phase {
            Phase::Connecting => {
                menu(ctx, "Connecting", |ui| {
                    ui.label(format!("Asking {} for a place...", self.join.address));
                    ui.spinner();
                    if ui.button("Cancel").clicked() {
                        actions.push(UiAction::Leave);
                    }
                });
            }
            Phase::Lobby => self.lobby(ctx, view, &mut actions),
            Phase::Racing if view.replay.is_some() && !self.paused => {
                if let Some(line) = &view.replay {
                    replays::replay_bar(ctx, line, &mut actions);
                }
            }
            Phase::Racing => {
                if self.paused {
                    menu(ctx, "Paused", |ui| {
                        ui.label("The race goes on for everyone else.");
                        ui.vertical_centered(|ui| {
                            if big_button(ui, "Resume") {
                                self.paused = false;
                            }
                            if view.hosting && big_button(ui, "Restart race") {
                                self.paused = false;
                                actions.push(UiAction::Game(Command::Restart));
                            }
                            if big_button(ui, "Leave race") {
                                self.paused = false;
                                actions.push(UiAction::Leave);
                            }
                        });
                    });
                }
            }
            Phase::RaceOver | Phase::EventOver => self.results(ctx, view, &mut actions),
            Phase::Lost(reason) => {
                menu(ctx, "Connection lost", |ui| {
                    ui.label(RichText::new(reason).size(16.0));
                    if big_button(ui, "Back to the main menu") {
                        actions.push(UiAction::Leave);
                    }
                });
            }
        }
        actions
    }

    fn lobby(&mut self, ctx: &egui::Context, view: &GameView, actions: &mut Vec<UiAction>) {
        menu(ctx, "Lobby", |ui| {
            ui.set_min_width(560.0);
            if view.hosting {
                let addr = view.address.map_or_else(|| "?".into(), |a| a.to_string());
                ui.label(format!(
                    "Hosting on {addr}: others join this address (port {}).",
                    addr.rsplit(':').next().unwrap_or("")
                ));
                if let Some(code) = &view.code {
                    ui.label(RichText::new(format!("Join code: {code}")).size(20.0).strong());
                }
            }
            ui.columns(2, |cols| {
                cols[0].label(RichText::new("Players").strong());
                for (i, entry) in view.lobby.iter().enumerate() {
                    let what = match entry.slot {
                        Some(s) => {
                            let car = view
                                .setup
                                .as_ref()
                                .and_then(|(d, _)| d.cars.get(s as usize))
                                .map_or("?", |c| c.0.as_str());
                            format!("car {} ({car})", s + 1)
                        }
                        None => "spectating".into(),
                    };
                    let ready = if entry.ready { "ready" } else { "not ready" };
                    cols[0].horizontal(|ui| {
                        ui.label(format!("{}  {what}  {ready}", entry.nick));
                        // The host (first entry) may remove anyone else.
                        if view.hosting
                            && i > 0
                            && ui.small_button("Kick").on_hover_text("remove from this game").clicked()
                        {
                            actions.push(UiAction::Game(Command::Kick {
                                nick: entry.nick.clone(),
                                slot: entry.slot,
                            }));
                        }
                    });
                }
                cols[1].label(RichText::new("Race").strong());
                match &view.setup {
                    Some((desc, race_type)) => {
                        let bots = desc.cars.iter().filter(|c| c.1).count();
                        cols[1].label(format!("track {}", desc.track));
                        cols[1].label(format!("{} laps, {bots} bots", desc.laps));
                        cols[1].label(race_type_name(*race_type));
                    }
                    None => {
                        cols[1].label("waiting for the host");
                    }
                }
            });
            if let (Some(slot), Some((desc, _))) = (view.slot.or(view.hosting.then_some(0)), &view.setup) {
                let current = desc.cars.get(slot as usize).map_or_else(String::new, |c| c.0.clone());
                ui.horizontal(|ui| {
                    ui.label("Your car");
                    egui::ComboBox::from_id_salt("lobby-car")
                        .selected_text(current.clone())
                        .show_ui(ui, |ui| {
                            for car in &self.cars {
                                if ui.selectable_label(*car == current, car).clicked() && *car != current {
                                    self.settings.car = car.clone();
                                    actions.push(UiAction::Game(Command::Car(car.clone())));
                                }
                            }
                        });
                    // The gearbox rides in every input: switching it here is enough.
                    if ui.checkbox(&mut self.settings.assist, "stability assist").changed() {
                        actions.push(UiAction::SettingsChanged);
                    }
                    if ui.checkbox(&mut self.settings.automatic, "automatic gearbox").changed() {
                        actions.push(UiAction::SettingsChanged);
                    }
                });
            }
            self.nick_row(ui, view, actions);
            if view.hosting {
                ui.separator();
                ui.collapsing("Change the race", |ui| {
                    race_form(ui, &mut self.host, &self.tracks, false);
                    if ui.button("Apply").clicked() {
                        actions.push(UiAction::Game(Command::Configure {
                            track: self.host.track.clone(),
                            laps: self.host.laps,
                            bots: self.host.bots,
                            race_type: race_type_of(self.host.race_type, self.host.races),
                        }));
                    }
                });
            }
            ui.separator();
            ui.label(RichText::new("Chat").strong());
            egui::ScrollArea::vertical()
                .max_height(120.0)
                .stick_to_bottom(true)
                .show(ui, |ui| {
                    for (from, text) in view.chat.iter().rev().take(50).rev() {
                        ui.label(format!("{from}: {text}"));
                    }
                });
            ui.horizontal(|ui| {
                let edit = ui.add(
                    egui::TextEdit::singleline(&mut self.chat_line)
                        .char_limit(200)
                        .desired_width(420.0),
                );
                let enter = edit.lost_focus() && ui.input(|i| i.key_pressed(egui::Key::Enter));
                if (ui.button("Send").clicked() || enter) && !self.chat_line.trim().is_empty() {
                    actions.push(UiAction::Game(Command::Chat(std::mem::take(&mut self.chat_line))));
                }
            });
            for (_, text) in view
                .notices
                .iter()
                .filter(|(at, _)| at.elapsed() < Duration::from_secs(5))
            {
                ui.colored_label(Color32::from_rgb(255, 140, 60), text);
            }
            ui.separator();
            ui.horizontal(|ui| {
                if view.hosting {
                    if ui.button(RichText::new("Start the race").size(18.0)).clicked() {
                        actions.push(UiAction::Game(Command::Start));
                    }
                    ui.label("empty player places are driven by bots");
                } else if ui.checkbox(&mut self.ready, "ready").changed() {
                    actions.push(UiAction::Game(Command::Ready(self.ready)));
                }
                if ui.button("Leave").clicked() {
                    actions.push(UiAction::Leave);
                }
            });
        });
    }
}

impl Ui {
    /// The lobby's "Your nick" row: a nick the wire cannot carry or another player already
    /// has is refused here, with a word; a good one goes to the host and into the settings.
    fn nick_row(&mut self, ui: &mut egui::Ui, view: &GameView, actions: &mut Vec<UiAction>) {
        if self.lobby_nick.is_empty() {
            self.lobby_nick = self.settings.nick.clone();
        }
        ui.horizontal(|ui| {
            ui.label("Your nick");
            ui.add(
                egui::TextEdit::singleline(&mut self.lobby_nick)
                    .char_limit(16)
                    .desired_width(160.0),
            );
            if ui.button("Change").clicked() {
                let nick = crate::client::settings::wire_nick(&self.lobby_nick);
                let own = view.slot.or(view.hosting.then_some(0));
                let taken = view
                    .lobby
                    .iter()
                    .any(|e| e.nick.eq_ignore_ascii_case(&nick) && (e.slot.is_none() || e.slot != own));
                if nick.is_empty() {
                    self.error = Some("a nick is 1-16 letters, digits, signs or spaces".into());
                } else if taken && nick != self.settings.nick {
                    self.error = Some(format!("another player goes by {nick}"));
                } else {
                    self.lobby_nick = nick.clone();
                    self.settings.nick = nick.clone();
                    actions.push(UiAction::Game(Command::Nick(nick)));
                    actions.push(UiAction::SettingsChanged);
                }
            }
        });
    }
}

fn race_form(ui: &mut egui::Ui, form: &mut HostForm, tracks: &[String], with_port: bool) {
    egui::Grid::new(("race", with_port))
        .num_columns(2)
        .spacing([16.0, 8.0])
        .show(ui, |ui| {
            if with_port {
                ui.label("UDP port");
                ui.add(egui::DragValue::new(&mut form.port).range(1024..=65535));
                ui.end_row();
                ui.label("Player places");
                ui.add(egui::Slider::new(&mut form.players, 1..=8));
                ui.end_row();
            }
            ui.label("Track");
            egui::ComboBox::from_id_salt(("track", with_port))
                .selected_text(form.track.clone())
                .show_ui(ui, |ui| {
                    for t in tracks {
                        ui.selectable_value(&mut form.track, t.clone(), t);
                    }
                });
            ui.end_row();
            ui.label("Race type");
            egui::ComboBox::from_id_salt(("type", with_port))
                .selected_text(["single race", "tournament", "knock-out"][form.race_type.min(2)])
                .show_ui(ui, |ui| {
                    for (i, name) in ["single race", "tournament", "knock-out"].iter().enumerate() {
                        ui.selectable_value(&mut form.race_type, i, *name);
                    }
                });
            ui.end_row();
            if form.race_type == 1 {
                ui.label("Races");
                ui.add(egui::Slider::new(&mut form.races, 2..=10));
                ui.end_row();
            }
            ui.label("Laps");
            ui.add(egui::Slider::new(&mut form.laps, 1..=10));
            ui.end_row();
            ui.label("Start lights (s)");
            ui.add(egui::Slider::new(&mut form.countdown, 0..=10));
            ui.end_row();
            ui.label("Bots");
            ui.add(egui::Slider::new(&mut form.bots, 0..=7));
            ui.end_row();
        });
}
