//! Drives a human slot with the bot's input applied `delay` ticks late (as over a network),
//! printing its progress: a check that network-delayed bots can race.
//! Run: cargo run --release --example delayed_bot -- [delay]
// clippy.toml's list is the sim's rules; this crate is not the sim.
#![allow(clippy::disallowed_methods, clippy::disallowed_types)]
use lockrace::assets::Assets;
use lockrace::sim::bot::BotState;
use lockrace::sim::input::FrameInputs;
use lockrace::sim::{Driver, Sim};

fn main() -> anyhow::Result<()> {
    let delay: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(3);
    let assets = Assets::embedded()?;
    let setup = assets.setup("arena", &[("coupe", Driver::Human)], 1)?;
    let mut sim = Sim::new(&setup)?;
    let mut bot = BotState::default();
    let mut queue = std::collections::VecDeque::new();
    for _ in 0..delay {
        queue.push_back(lockrace::sim::input::PlayerInput::default());
    }
    for t in 0..6000u32 {
        queue.push_back(sim.drive_bot(0, &mut bot));
        let input = queue.pop_front().unwrap();
        sim.step(&FrameInputs {
            inputs: vec![input],
            retire: 0,
        });
        if t % 300 == 0 {
            let v = sim.car_view(0).unwrap();
            println!(
                "t {t} pos {:.1?} speed {:.1} gear {} input {:?} progress {}",
                v.position,
                v.speed,
                v.gear,
                input,
                sim.race().cars[0].progress(6)
            );
        }
        if sim.is_over() {
            println!("finished at {t}");
            break;
        }
    }
    Ok(())
}
