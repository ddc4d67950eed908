//! Prints one car's position, speed, gear, rpm and wheel state once per simulated second of a
//! bot race: a tool for tuning cars, tracks and bots.
//! Run: cargo run --release --example trace -- [track] [cars] [slot] [seconds]
// clippy.toml's list is the sim's rules; this crate is not the sim.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)]

use lockrace::assets::Assets;
use lockrace::sim::input::FrameInputs;
use lockrace::sim::{Driver, Sim};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let track = args.get(1).map(String::as_str).unwrap_or("circuit");
    let cars: u8 = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(1);
    let slot: u8 = args.get(3).and_then(|s| s.parse().ok()).unwrap_or(0);
    let seconds: u32 = args.get(4).and_then(|s| s.parse().ok()).unwrap_or(60);
    let assets = Assets::embedded()?;
    let names = ["coupe", "hatch"];
    let slots: Vec<(&str, Driver)> = (0..cars).map(|i| (names[i as usize % 2], Driver::Bot)).collect();
    let setup = assets.setup(track, &slots, 3)?;
    let mut sim = Sim::new(&setup)?;
    let frame = FrameInputs::neutral(cars);
    for t in 1..=seconds * 60 {
        let ev = sim.step(&frame);
        for e in &ev.events {
            println!("  t={:.2} {:?}", t as f32 / 60.0, e);
        }
        if t % 60 == 0 {
            let v = sim.car_view(slot).unwrap();
            let c = &sim.cars()[slot as usize];
            let w: Vec<String> = c
                .wheels
                .iter()
                .map(|w| format!("{:.0}/{:.0}{}", w.omega, w.load, if w.contact { "" } else { "*" }))
                .collect();
            println!(
                "{:>4}s pos ({:>7.1} {:>5.2} {:>7.1}) speed {:>5.1} gear {} rpm {:>5.0} steer {:>5.2} thr {:.2} brk {:.2} up {:.2} wheels {}",
                t / 60, v.position.x, v.position.y, v.position.z, v.speed, v.gear, v.rpm, c.steer, c.throttle, c.brake,
                (v.rotation * glam::Vec3::Y).y, w.join(" ")
            );
        }
        if sim.is_over() {
            println!("race over at {t}");
            break;
        }
    }
    Ok(())
}
