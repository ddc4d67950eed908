//! The window's `--telemetry FILE` log: one JSON line per drawn race frame about the followed
//! car (tick, position, heading, how upright it is, speed, laps, finish, respawns, jump start), flushed line by
//! line so a test or tool can read it as it comes (the keyboard-driving window test does).
//! May import: sim::view, glam, std::fs, std::io.

use std::io::Write;
use std::path::Path;

use glam::Vec3;

use crate::sim::view::RaceView;

/// An open telemetry log.
pub struct Telemetry {
    out: std::io::BufWriter<std::fs::File>,
}

impl Telemetry {
    /// Creates (truncates) the log; the error names the file.
    pub fn create(path: &Path) -> Result<Telemetry, String> {
        let file = std::fs::File::create(path).map_err(|e| format!("telemetry file {}: {e}", path.display()))?;
        Ok(Telemetry {
            out: std::io::BufWriter::new(file),
        })
    }

    /// Logs car `follow` of `view`; false when the write failed (the log is then done).
    pub fn log(&mut self, view: &RaceView, follow: u8) -> bool {
        let (Some(car), Some(race)) = (view.cars.get(follow as usize), view.race.cars.get(follow as usize)) else {
            return true;
        };
        let control = view.control.get(follow as usize).copied().unwrap_or_default();
        let forward = car.rotation * Vec3::Z;
        let up = car.rotation * Vec3::Y;
        let line = format!(
            "{{\"tick\":{},\"x\":{:.3},\"z\":{:.3},\"fx\":{:.4},\"fz\":{:.4},\"uy\":{:.3},\"kmh\":{:.2},\"laps\":{},\"finished\":{},\"respawns\":{},\"jump_start\":{}}}",
            view.tick,
            car.position.x,
            car.position.z,
            forward.x,
            forward.z,
            up.y,
            car.speed * 3.6,
            race.laps,
            race.finished,
            control.respawns,
            control.jump_start,
        );
        writeln!(self.out, "{line}").and_then(|_| self.out.flush()).is_ok()
    }
}
