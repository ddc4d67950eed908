//! The engine sound through the offline mix, the game's own scene and mixer: the followed car is
//! heard and its pitch follows its rpm; a car passing from left to right moves the stereo
//! balance; a crash is a transient at its tick; every volume at 0 is silence; and
//! `lockrace render-audio` writes the WAV and the JSON it promises.
#![cfg(feature = "audio")]
// clippy.toml's list is the sim's rules; this crate is not the sim.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)]

use glam::Vec3;
use lockrace::assets::Assets;
use lockrace::internals::audio::mixer::{Mixer, Volumes, SAMPLE_RATE};
use lockrace::internals::audio::offline::{
    bot_race, bots_only, render_to_memory, OfflineMix, OfflineOptions, RaceViews, FRAMES_PER_TICK,
};
use lockrace::internals::audio::scene::{SoundScene, IMPACT_THRESHOLD};
use lockrace::internals::audio::space::Listener;
use lockrace::sim::input::{FrameInputs, PlayerInput, BUTTON_AUTO};
use lockrace::sim::view::RaceView;
use lockrace::sim::{Driver, Sim};
use rustfft::{num_complex::Complex, FftPlanner};

fn options(seconds: f32, volumes: Volumes) -> OfflineOptions {
    OfflineOptions {
        seconds,
        follow: 0,
        volumes,
    }
}

/// The offline mix of `sim`'s race from `from_tick`.
fn mix_of(sim: Sim, inputs: fn(&Sim) -> FrameInputs, from_tick: u32, options: &OfflineOptions) -> OfflineMix {
    let surfaces = sim.setup().surfaces.surfaces.clone();
    render_to_memory(RaceViews::new(sim, inputs, from_tick), &surfaces, options).unwrap()
}

fn rms(samples: &[f32]) -> f32 {
    (samples.iter().map(|s| s * s).sum::<f32>() / samples.len().max(1) as f32).sqrt()
}

/// The strongest frequency of `mono` between `lo` and `hi` Hz (zero-padded FFT, Hann window).
fn dominant_hz(mono: &[f32], lo: f32, hi: f32) -> f32 {
    const N: usize = 1 << 15;
    let mut buffer: Vec<Complex<f32>> = (0..N)
        .map(|i| {
            let x = mono.get(i).copied().unwrap_or(0.0);
            let w = 0.5 - 0.5 * (std::f32::consts::TAU * i as f32 / mono.len() as f32).cos();
            Complex::new(if i < mono.len() { x * w } else { 0.0 }, 0.0)
        })
        .collect();
    FftPlanner::new().plan_fft_forward(N).process(&mut buffer);
    let bin_hz = SAMPLE_RATE as f32 / N as f32;
    let (lo_bin, hi_bin) = ((lo / bin_hz) as usize, (hi / bin_hz) as usize);
    let best = (lo_bin..=hi_bin)
        .max_by(|a, b| buffer[*a].norm().total_cmp(&buffer[*b].norm()))
        .unwrap();
    best as f32 * bin_hz
}

fn correlation(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len() as f32;
    let (ma, mb) = (a.iter().sum::<f32>() / n, b.iter().sum::<f32>() / n);
    let cov: f32 = a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum();
    let va: f32 = a.iter().map(|x| (x - ma).powi(2)).sum();
    let vb: f32 = b.iter().map(|y| (y - mb).powi(2)).sum();
    cov / (va * vb).sqrt()
}

#[test]
fn the_followed_engine_is_heard_and_its_pitch_follows_its_rpm() {
    let assets = Assets::embedded().unwrap();
    // Two bots on the oval, heard from 10 s in (a start's packed grid is engines at one spot,
    // where the mix's loudest pitch is whichever is nearest the camera, as in the game). On the
    // spline circuit the bots take its racing line hard enough that the tyres' squeal, a tone
    // near 420 Hz, is the loudest pitch in a tenth of the windows (r = 0.71): a test of squeal,
    // not of the engine.
    let sim = bot_race(&assets, "oval", 2).unwrap();
    let mix = mix_of(sim, bots_only, 600, &options(20.0, Volumes::default()));
    assert_eq!(mix.windows[0].tick, 600);
    assert_eq!(mix.samples.len(), 20 * SAMPLE_RATE as usize * 2);
    let level = rms(&mix.samples);
    assert!(level > 0.03, "the mix is nearly silent: RMS {level}");
    let window = (SAMPLE_RATE / 10) as usize;
    let (lo, hi) = mix.windows.iter().fold((f32::MAX, 0.0f32), |(lo, hi), w| {
        (lo.min(w.firing_hz), hi.max(w.firing_hz))
    });
    let (mut detected, mut expected) = (Vec::new(), Vec::new());
    for (i, w) in mix.windows.iter().enumerate() {
        let frames = &mix.samples[i * window * 2..((i + 1) * window * 2).min(mix.samples.len())];
        let mono: Vec<f32> = frames.chunks_exact(2).map(|lr| lr[0] + lr[1]).collect();
        detected.push(dominant_hz(&mono, 0.7 * lo, 1.3 * hi));
        expected.push(w.firing_hz);
    }
    let r = correlation(&detected, &expected);
    let off: Vec<_> = detected
        .iter()
        .zip(&expected)
        .enumerate()
        .filter(|(_, (d, e))| (*d / *e - 1.0).abs() > 0.1)
        .map(|(i, (d, e))| format!("{i}: {d:.0} for {e:.0}"))
        .collect();
    assert!(
        r >= 0.9,
        "the detected pitch follows cylinders x rpm / 120 with r = {r:.3}; windows more than 10 % off: {off:?}"
    );
    assert!(
        hi > 1.5 * lo,
        "the race should sweep the rev range: {lo:.0}..{hi:.0} Hz"
    );
}

#[test]
fn a_car_passing_from_left_to_right_moves_the_balance_from_left_to_right() {
    let assets = Assets::embedded().unwrap();
    let setup = assets.setup("arena", &[("coupe", Driver::Human)], 1).unwrap();
    let sim = Sim::new(&setup).unwrap();
    let mut view = RaceView::of(&sim);
    // The ears face +z at the origin; with +y up, +x is on their left.
    let listener = Listener::at(Vec3::ZERO, Vec3::Z);
    let mut scene = SoundScene::new(&setup.surfaces.surfaces);
    let mut mixer = Mixer::new(SAMPLE_RATE, Volumes::default());
    let ticks = 240u32;
    let mut balance = Vec::new();
    let mut block = vec![0.0; FRAMES_PER_TICK * 2];
    for tick in 0..ticks {
        let car = &mut view.cars[0];
        // 20 m ahead, from 40 m left to 40 m right at 20 m/s, revving.
        car.position = Vec3::new(40.0 - 80.0 * tick as f32 / ticks as f32, 0.5, 20.0);
        car.velocity = Vec3::new(-20.0, 0.0, 0.0);
        car.rpm = 4000.0;
        car.throttle = 0.6;
        view.tick = tick;
        mixer.apply(&scene.update(&view, None, &listener, 0));
        mixer.render(&mut block);
        let left: Vec<f32> = block.iter().step_by(2).copied().collect();
        let right: Vec<f32> = block.iter().skip(1).step_by(2).copied().collect();
        balance.push(rms(&left) / rms(&right).max(1e-9));
    }
    let mean = |s: &[f32]| s.iter().sum::<f32>() / s.len() as f32;
    let (start, middle, end) = (
        mean(&balance[10..50]),
        mean(&balance[115..125]),
        mean(&balance[190..230]),
    );
    assert!(start > 2.0, "on the left, left/right = {start}");
    assert!(end < 0.5, "on the right, left/right = {end}");
    assert!((0.7..1.4).contains(&middle), "ahead, left/right = {middle}");
    // And it moves one way only (allowing the noise of a short window).
    let early: f32 = mean(&balance[..120]);
    let late: f32 = mean(&balance[120..]);
    assert!(early > late);
}

/// Slot 3 of the arena drives straight north at full throttle into the wall at z = 85.
fn crash_inputs(sim: &Sim) -> FrameInputs {
    let mut inputs = FrameInputs::neutral(sim.cars().len() as u8);
    inputs.inputs[3] = PlayerInput {
        steer: 0,
        throttle: 255,
        brake: 0,
        buttons: BUTTON_AUTO,
    };
    inputs
}

fn crash_race(assets: &Assets) -> Sim {
    let cars = [("coupe", Driver::Human); 4];
    Sim::new(&assets.setup("arena", &cars, 1).unwrap()).unwrap()
}

#[test]
fn a_crash_into_a_wall_is_a_transient_at_its_tick() {
    let assets = Assets::embedded().unwrap();
    // Where the crash is, from the views alone.
    let mut probe = crash_race(&assets);
    let crash = (0..1200u32)
        .find(|_| {
            let frame = crash_inputs(&probe);
            probe.step(&frame);
            RaceView::of(&probe).cars[3].impacts.wall > IMPACT_THRESHOLD
        })
        .map(|_| probe.tick().0)
        .expect("slot 3 reaches the wall within 20 s");
    assert!(
        crash > 120,
        "the crash is at tick {crash}, too early to tell from the run-up"
    );
    // The effects alone (no engines), following the crashing car.
    let volumes = Volumes {
        engine: 0.0,
        ..Volumes::default()
    };
    let seconds = (crash + 60) as f32 / 60.0;
    let follow_crash = OfflineOptions {
        follow: 3,
        ..options(seconds, volumes)
    };
    let mix = mix_of(crash_race(&assets), crash_inputs, 0, &follow_crash);
    // The view at tick T is heard in the block of tick T (the sound of the step that led to it).
    let at = |tick: u32, ticks: u32| {
        let start = tick as usize * FRAMES_PER_TICK * 2;
        rms(&mix.samples[start..start + ticks as usize * FRAMES_PER_TICK * 2])
    };
    let before = at(crash - 60, 55);
    let hit = at(crash, 4);
    assert!(
        hit > 4.0 * before,
        "the crash at tick {crash}: RMS {hit} against {before} in the second before"
    );
    assert!(hit > 0.05, "the crash is loud enough to hear: RMS {hit}");
}

#[test]
fn every_volume_at_zero_is_silence() {
    let assets = Assets::embedded().unwrap();
    let zero = [
        Volumes {
            master: 0.0,
            ..Volumes::default()
        },
        Volumes {
            muted: true,
            ..Volumes::default()
        },
        Volumes {
            engine: 0.0,
            effects: 0.0,
            ..Volumes::default()
        },
    ];
    for volumes in zero {
        let mix = mix_of(
            bot_race(&assets, "circuit", 4).unwrap(),
            bots_only,
            0,
            &options(3.0, volumes),
        );
        assert!(mix.samples.iter().all(|s| *s == 0.0), "{volumes:?} is not silent");
    }
    let loud = mix_of(
        bot_race(&assets, "circuit", 4).unwrap(),
        bots_only,
        0,
        &options(3.0, Volumes::default()),
    );
    assert!(rms(&loud.samples) > 0.01);
}

#[test]
fn render_audio_writes_a_wav_and_prints_its_windows() {
    let dir = std::env::temp_dir().join(format!("lockrace-audio-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let wav = dir.join("race.wav");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_lockrace"))
        .args(["render-audio", "--track", "circuit", "--cars", "2", "--seconds", "1.5"])
        .args(["--from-tick", "60", "--follow", "1", "--json", "--out"])
        .arg(&wav)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let windows = report["windows"].as_array().unwrap();
    assert_eq!(windows.len(), 15);
    assert_eq!(windows[0]["tick"], 60);
    assert!(windows.iter().all(|w| w["rpm"].as_f64().unwrap() > 500.0));
    let reader = hound::WavReader::open(&wav).unwrap();
    let spec = reader.spec();
    assert_eq!((spec.channels, spec.sample_rate, spec.bits_per_sample), (2, 48_000, 16));
    assert_eq!(reader.len(), 2 * 72_000);
    // Bad arguments are clear errors, not panics.
    for bad in [
        vec!["--seconds", "0"],
        vec!["--seconds", "100000"],
        vec!["--follow", "9"],
        vec!["--cars", "0"],
        vec!["--track", "nowhere"],
    ] {
        let mut args = vec!["render-audio", "--out"];
        let path = dir.join("bad.wav");
        args.push(path.to_str().unwrap());
        args.extend(bad.iter());
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_lockrace"))
            .args(&args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{bad:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{bad:?}: {stderr}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_view_of_garbage_mixes_to_finite_samples_within_full_scale() {
    let assets = Assets::embedded().unwrap();
    let setup = assets.setup("arena", &[("coupe", Driver::Human); 3], 1).unwrap();
    let mut view = RaceView::of(&Sim::new(&setup).unwrap());
    let listener = Listener::at(Vec3::ZERO, Vec3::Z);
    let mut scene = SoundScene::new(&setup.surfaces.surfaces);
    let mut mixer = Mixer::new(SAMPLE_RATE, Volumes::default());
    let mut block = vec![0.0; FRAMES_PER_TICK * 2];
    let garbage = [f32::NAN, f32::INFINITY, -f32::INFINITY, 1e30, -1e30];
    for tick in 0..60u32 {
        view.tick = tick;
        for (i, car) in view.cars.iter_mut().enumerate() {
            let g = garbage[(tick as usize + i) % garbage.len()];
            car.rpm = g;
            car.throttle = g;
            car.speed = g;
            car.position = Vec3::splat(if i == 0 { g } else { 1.0 });
            car.velocity = Vec3::splat(g);
            car.impacts.wall = g.abs();
            for wheel in &mut car.wheels {
                wheel.slip = g;
                wheel.contact = true;
                wheel.surface = u16::MAX;
            }
        }
        mixer.apply(&scene.update(&view, None, &listener, 1));
        mixer.render(&mut block);
        assert!(block.iter().all(|s| s.is_finite() && s.abs() <= 1.0), "tick {tick}");
    }
}
