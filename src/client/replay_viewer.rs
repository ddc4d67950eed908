//! Watching a replay in the window: a thread that opens a [`Player`] on the file's bytes and
//! publishes the same [`GameView`] a race does (two latest tick views, standings), stepping the
//! recorded frames at the chosen speed, pausing, stepping one tick, seeking (keyframe + at most
//! 10 s of re-simulation), until told to leave.
//! May import: client::view, record::player, sim, assets.

use std::sync::mpsc::Receiver;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use super::view::{Command, GameView, Phase, ReplayLine, TimedView};
use crate::assets::Assets;
use crate::record::player::Player;
use crate::sim::time::DT;
use crate::sim::view::RaceView;
use crate::sim::Sim;

/// Slowest and fastest playback.
pub const SPEEDS: (f32, f32) = (0.25, 8.0);
/// Most ticks stepped between two looks at the commands (a slow machine at 8x catches up
/// later instead of freezing the window's view).
const MOST_TICKS_PER_PASS: u32 = 240;

fn lock(view: &Mutex<GameView>) -> std::sync::MutexGuard<'_, GameView> {
    view.lock().unwrap_or_else(|e| e.into_inner())
}

fn publish(shared: &Mutex<GameView>, sim: &Sim, line: ReplayLine, fresh: bool) {
    let mut v = lock(shared);
    let latest = TimedView {
        at: Instant::now(),
        view: Arc::new(RaceView::of(sim)),
    };
    v.frames = if fresh {
        (None, Some(latest))
    } else {
        (v.frames.1.take(), Some(latest))
    };
    v.standings = sim.standings();
    v.replay = Some(line);
    v.phase = Phase::Racing;
}

/// The replay thread: runs until `Leave` (or the window drops the game).
pub fn run(bytes: Vec<u8>, assets: Arc<Assets>, commands: Receiver<Command>, shared: Arc<Mutex<GameView>>) {
    let opened = Player::open(&bytes, &assets).map_err(|e| e.to_string());
    let player = match opened {
        Ok(p) => p,
        Err(e) => {
            lock(&shared).phase = Phase::Lost(format!("cannot play the replay: {e}"));
            return;
        }
    };
    let Ok(mut sim) = player.seek(0) else {
        lock(&shared).phase = Phase::Lost("cannot play the replay: its start does not restore".into());
        return;
    };
    {
        let mut v = lock(&shared);
        v.race_setup = Some(Arc::new(player.setup().clone()));
        v.slot = None;
        v.hosting = false;
    }
    let mut line = ReplayLine {
        tick: 0,
        ticks: player.ticks(),
        playing: true,
        speed: 1.0,
    };
    publish(&shared, &sim, line, true);
    let mut owed = 0.0f64;
    let mut last = Instant::now();
    loop {
        let mut fresh = false;
        let mut changed = false;
        loop {
            let command = match commands.try_recv() {
                Ok(c) => c,
                Err(std::sync::mpsc::TryRecvError::Empty) => break,
                Err(std::sync::mpsc::TryRecvError::Disconnected) => return,
            };
            changed = true;
            match command {
                Command::Leave => return,
                Command::ReplayPlay(on) => line.playing = on && sim.tick().0 < line.ticks,
                Command::ReplaySpeed(s) if s.is_finite() => line.speed = s.clamp(SPEEDS.0, SPEEDS.1),
                Command::ReplaySeek(tick) => {
                    if let Ok(at) = player.seek(tick) {
                        sim = at;
                        fresh = true;
                        owed = 0.0;
                    }
                }
                Command::ReplayStep if !line.playing => {
                    player.step(&mut sim);
                }
                _ => {}
            }
        }
        let now = Instant::now();
        let elapsed = now.duration_since(last).as_secs_f64();
        last = now;
        let mut stepped = 0;
        if line.playing {
            owed += elapsed * f64::from(line.speed);
            while owed >= f64::from(DT) && stepped < MOST_TICKS_PER_PASS {
                owed -= f64::from(DT);
                if !player.step(&mut sim) {
                    line.playing = false;
                    owed = 0.0;
                    break;
                }
                stepped += 1;
            }
            if stepped == MOST_TICKS_PER_PASS {
                owed = 0.0;
            }
        }
        if stepped > 0 || changed {
            line.tick = sim.tick().0;
            publish(&shared, &sim, line, fresh);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}
