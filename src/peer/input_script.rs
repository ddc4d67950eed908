//! The `--inputs FILE` script: JSON Lines of control changes, each saying that from a tick on a
//! player's controls are these (missing fields keep their previous value). Parsed with bounded
//! sizes; every problem names its line.
//! May import: sim (input types), serde, serde_json, thiserror, std::io.

use std::io::BufRead;

use serde::Deserialize;
use thiserror::Error;

use crate::sim::input::{
    FrameInputs, PlayerInput, BUTTON_ASSIST, BUTTON_AUTO, BUTTON_HANDBRAKE, BUTTON_RESPAWN, BUTTON_RIGHTING,
    BUTTON_SHIFT_DOWN, BUTTON_SHIFT_UP,
};

/// Longest line accepted (bytes).
pub const MAX_LINE: usize = 4096;
/// Most lines accepted.
pub const MAX_LINES: usize = 1_000_000;

/// A problem in an input script.
#[derive(Debug, Error)]
pub enum ScriptError {
    /// Reading failed.
    #[error("cannot read the input script: {0}")]
    Io(std::io::Error),
    /// A line is malformed.
    #[error("input script line {line}: {problem}")]
    Line {
        /// 1-based line number.
        line: usize,
        /// What is wrong.
        problem: String,
    },
    /// Too many lines.
    #[error("input script has more than {MAX_LINES} lines")]
    TooLong,
}

// By hand rather than `#[from]`: the message above names the cause, so `source()` must not
// return it too (printed as a chain, it would be said twice).
impl From<std::io::Error> for ScriptError {
    fn from(e: std::io::Error) -> Self {
        ScriptError::Io(e)
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Change {
    tick: u32,
    player: u8,
    steer: Option<i16>,
    throttle: Option<u16>,
    brake: Option<u16>,
    handbrake: Option<bool>,
    shift_up: Option<bool>,
    shift_down: Option<bool>,
    righting: Option<bool>,
    automatic: Option<bool>,
    respawn: Option<bool>,
    assist: Option<bool>,
}

/// One control change.
#[derive(Clone, Debug, PartialEq)]
struct Entry {
    tick: u32,
    player: u8,
    change: [Option<i16>; 3],
    buttons: [Option<bool>; 7],
}

/// A parsed script: control changes sorted by tick (file order within a tick).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct InputScript {
    entries: Vec<Entry>,
    next: usize,
    current: Vec<PlayerInput>,
}

impl InputScript {
    /// Parses a script for a race of `players` slots.
    pub fn parse(mut reader: impl BufRead, players: u8) -> Result<InputScript, ScriptError> {
        let mut entries = Vec::new();
        let mut bytes = Vec::with_capacity(256);
        for index in 0.. {
            // At most MAX_LINE bytes and the newline are read: a line without an end (a huge
            // file of one line) is refused before it is held in memory.
            bytes.clear();
            let read = std::io::Read::take(&mut reader, MAX_LINE as u64 + 1).read_until(b'\n', &mut bytes)?;
            if read == 0 {
                break;
            }
            let line_no = index + 1;
            if line_no > MAX_LINES {
                return Err(ScriptError::TooLong);
            }
            let bad = |problem: String| ScriptError::Line { line: line_no, problem };
            if bytes.last() == Some(&b'\n') {
                bytes.pop();
            } else if bytes.len() > MAX_LINE {
                return Err(bad(format!("longer than {MAX_LINE} bytes")));
            }
            let text = std::str::from_utf8(&bytes).map_err(|_| bad("not UTF-8".into()))?.trim();
            if text.is_empty() {
                continue;
            }
            let c: Change = serde_json::from_str(text).map_err(|e| bad(e.to_string()))?;
            if c.player >= players {
                return Err(bad(format!(
                    "player {} does not exist (the race has {players})",
                    c.player
                )));
            }
            let range = |name: &str, v: Option<i16>, lo: i16, hi: i16| match v {
                Some(x) if x < lo || x > hi => Err(bad(format!("{name} must be between {lo} and {hi}, got {x}"))),
                _ => Ok(()),
            };
            range("steer", c.steer, -127, 127)?;
            let as_i16 = |v: Option<u16>| v.map(|x| x.min(i16::MAX as u16) as i16);
            range("throttle", as_i16(c.throttle), 0, 255)?;
            range("brake", as_i16(c.brake), 0, 255)?;
            entries.push(Entry {
                tick: c.tick,
                player: c.player,
                change: [c.steer, as_i16(c.throttle), as_i16(c.brake)],
                buttons: [
                    c.handbrake,
                    c.shift_up,
                    c.shift_down,
                    c.righting,
                    c.automatic,
                    c.respawn,
                    c.assist,
                ],
            });
        }
        entries.sort_by_key(|e| e.tick);
        Ok(InputScript {
            entries,
            next: 0,
            current: vec![PlayerInput::default(); players as usize],
        })
    }

    /// Players the script controls, ascending.
    pub fn players(&self) -> Vec<u8> {
        let mut p: Vec<u8> = self.entries.iter().map(|e| e.player).collect();
        p.sort_unstable();
        p.dedup();
        p
    }

    /// The inputs for the step taken at `tick` (changes with `tick <= tick` applied).
    pub fn frame_at(&mut self, tick: u32) -> FrameInputs {
        while let Some(e) = self.entries.get(self.next) {
            if e.tick > tick {
                break;
            }
            let input = &mut self.current[e.player as usize];
            if let Some(s) = e.change[0] {
                input.steer = s as i8;
            }
            if let Some(t) = e.change[1] {
                input.throttle = t as u8;
            }
            if let Some(b) = e.change[2] {
                input.brake = b as u8;
            }
            let flags = [
                BUTTON_HANDBRAKE,
                BUTTON_SHIFT_UP,
                BUTTON_SHIFT_DOWN,
                BUTTON_RIGHTING,
                BUTTON_AUTO,
                BUTTON_RESPAWN,
                BUTTON_ASSIST,
            ];
            for (value, flag) in e.buttons.iter().zip(flags) {
                if let Some(on) = value {
                    input.set(flag, *on);
                }
            }
            self.next += 1;
        }
        FrameInputs {
            inputs: self.current.clone(),
            retire: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn changes_apply_from_their_tick_and_keep_missing_fields() {
        let text = "{\"tick\":5,\"player\":1,\"throttle\":255,\"steer\":-40,\"automatic\":true}\n\n{\"tick\":10,\"player\":1,\"steer\":0,\"shift_up\":true}\n";
        let mut s = InputScript::parse(text.as_bytes(), 2).unwrap();
        assert_eq!(s.players(), vec![1]);
        assert_eq!(s.frame_at(4).get(1), PlayerInput::default());
        let f = s.frame_at(5).get(1);
        assert_eq!((f.steer, f.throttle), (-40, 255));
        let f = s.frame_at(10).get(1);
        assert_eq!((f.steer, f.throttle, f.pressed(BUTTON_SHIFT_UP)), (0, 255, true));
        assert!(f.pressed(BUTTON_AUTO), "the automatic gearbox stays chosen");
    }

    #[test]
    fn regression_a_line_without_end_is_refused_after_max_line_bytes() {
        // An endless line: the reader hands out at most MAX_LINE + 1 bytes of it.
        let endless = std::io::BufReader::new(std::io::repeat(b'x'));
        let Err(err) = InputScript::parse(endless, 2) else {
            panic!("an endless line was accepted")
        };
        assert!(err.to_string().contains("longer than"), "{err}");
        // A line of exactly MAX_LINE bytes is still read (and judged on its content).
        let exact = format!("{}\n", " ".repeat(MAX_LINE));
        assert!(InputScript::parse(exact.as_bytes(), 2).is_ok());
    }

    #[test]
    fn malformed_lines_name_their_number() {
        for (text, needle) in [
            ("{\"tick\":1,\"player\":0}\nnot json\n", "line 2"),
            ("{\"tick\":1,\"player\":7}\n", "player 7"),
            ("{\"tick\":1,\"player\":0,\"steer\":300}\n", "steer"),
            ("{\"tick\":1,\"player\":0,\"throttle\":256}\n", "throttle"),
            ("{\"tick\":1,\"player\":0,\"bogus\":1}\n", "line 1"),
        ] {
            let err = InputScript::parse(text.as_bytes(), 2).unwrap_err().to_string();
            assert!(err.contains(needle), "{err} should mention {needle}");
        }
    }
}
