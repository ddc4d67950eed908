//! The bit-packed wire code of lockstep inputs (protocol 10): the host's confirmed frames
//! ([`CodedFrames`]) and a peer's own inputs ([`CodedInputs`]).
//!
//! Inputs change little from one tick to the next (a bot's steer moves by a few steps, a
//! keyboard's not at all), so each slot's input is coded against the same slot's input one tick
//! before: unchanged costs one bit; a field that moved by -4..=3 steps costs five bits, any
//! other value ten; the buttons eight. A batch's first frame is coded against a reference the
//! receiver holds: the frame just before the batch, which the host names only once the peer
//! has acknowledged it and holds it as a received frame, or else the neutral input. A peer's
//! first unacknowledged input is coded against the neutral one.
//!
//! Decoding never panics, allocates no more than its caps, checks every field, and refuses
//! trailing bits; what decodes re-encodes to the same bytes.
//! The wire types it codes ([`WireInput`], [`WireFrame`]) and their caps live here; `messages`
//! re-exports them with the packets that carry them.
//! May import: bitstream-io, serde, thiserror, sim::{capped, input, setup}.

use bitstream_io::{BigEndian, BitRead, BitReader, BitWrite, BitWriter};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::sim::capped::at_most;
use crate::sim::input::BUTTONS_ALL;

/// Most inputs a peer sends in one packet.
pub const MAX_INPUTS: usize = 64;
/// Most frames in one packet.
pub const MAX_FRAMES: usize = 24;
/// Most player slots (the sim's own limit of a race).
pub use crate::sim::setup::MAX_SLOTS;

/// An encoded input: steer, throttle, brake, buttons (see `PlayerInput::encode`).
pub type WireInput = [u8; 4];

/// One confirmed tick's inputs.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct WireFrame {
    /// Input per slot.
    #[serde(deserialize_with = "at_most::<_, _, MAX_SLOTS>")]
    pub inputs: Vec<WireInput>,
    /// Slots retiring at this tick (bit mask).
    pub retire: u64,
}

/// Most bytes of one coded batch: 24 frames of 16 slots, every field raw, are 1,979 bytes.
pub const MAX_CODED: usize = 2048;

/// Bits of the batch header's frame count (at most [`MAX_FRAMES`]) and slot count.
const COUNT_BITS: u32 = 5;
/// Bits of a peer packet's input count (at most [`MAX_INPUTS`]).
const INPUT_COUNT_BITS: u32 = 7;
/// Bits of the buttons field: up to the highest button.
const BUTTON_BITS: u32 = u8::BITS - BUTTONS_ALL.leading_zeros();
/// A field's step from the tick before that costs 3 bits: -4..=3.
const SMALL_STEP: std::ops::RangeInclusive<i8> = -4..=3;

/// Why coded inputs do not decode (or could not be coded).
#[derive(Clone, Copy, Debug, Error, PartialEq, Eq)]
pub enum FrameCodeError {
    /// The bits end inside a frame.
    #[error("coded inputs end early")]
    Truncated,
    /// More frames, slots or inputs than a packet may carry.
    #[error("{count} frames of {slots} slots (or inputs) is past the protocol's caps")]
    Caps {
        /// Frames (or inputs).
        count: usize,
        /// Slots per frame.
        slots: usize,
    },
    /// A button bit that no input has (the field's width covers the highest button; a gap
    /// below it would be refused here).
    #[error("an input presses a button that does not exist")]
    Buttons,
    /// A longer code than the one the encoder writes for the same inputs.
    #[error("coded inputs not in their shortest form")]
    NonCanonical,
    /// Bits or bytes after the last frame.
    #[error("bits after the last coded frame")]
    Trailing,
    /// Coded against the frame before the batch, which the receiver does not hold.
    #[error("coded against the frame before tick {0}, which this peer does not hold")]
    NoReference(u32),
    /// Frames of different slot counts in one batch (an encoder's caller's mistake).
    #[error("frames of different slot counts in one batch")]
    Uneven,
    /// A retired slot past the frame's slots (an encoder's caller's mistake).
    #[error("a slot retires that the frame does not have")]
    RetireRange,
}

/// The header of a coded batch of frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FramesHeader {
    /// The first frame is coded against the frame before it (else against neutral inputs).
    pub after_previous: bool,
    /// Frames in the batch.
    pub count: u8,
    /// Input slots per frame.
    pub slots: u8,
}

/// Consecutive confirmed frames, bit-packed (see the module).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct CodedFrames {
    #[serde(deserialize_with = "at_most::<_, _, MAX_CODED>")]
    bytes: Vec<u8>,
}

/// A peer's inputs for consecutive ticks, bit-packed (see the module).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct CodedInputs {
    #[serde(deserialize_with = "at_most::<_, _, MAX_CODED>")]
    bytes: Vec<u8>,
}

type Writer = BitWriter<Vec<u8>, BigEndian>;
type Reader<'a> = BitReader<&'a [u8], BigEndian>;

/// A bit writer's error: only a value wider than its field, which this module never writes.
fn wrote(r: std::io::Result<()>) -> Result<(), FrameCodeError> {
    r.map_err(|_| FrameCodeError::Caps { count: 0, slots: 0 })
}

/// Any read error is the bits running out (a slice reader has no other).
fn read<T>(r: std::io::Result<T>) -> Result<T, FrameCodeError> {
    r.map_err(|_| FrameCodeError::Truncated)
}

fn write_input(w: &mut Writer, before: WireInput, now: WireInput) -> Result<(), FrameCodeError> {
    if now[3] & !BUTTONS_ALL != 0 {
        return Err(FrameCodeError::Buttons);
    }
    wrote(w.write_bit(before != now))?;
    if before == now {
        return Ok(());
    }
    for k in 0..3 {
        wrote(w.write_bit(before[k] != now[k]))?;
        if before[k] != now[k] {
            let step = now[k].wrapping_sub(before[k]) as i8;
            let small = SMALL_STEP.contains(&step);
            wrote(w.write_bit(small))?;
            if small {
                wrote(w.write::<3, u8>((step - SMALL_STEP.start()) as u8))?;
            } else {
                wrote(w.write::<8, u8>(now[k]))?;
            }
        }
    }
    wrote(w.write_bit(before[3] != now[3]))?;
    if before[3] != now[3] {
        wrote(w.write_var(BUTTON_BITS, now[3]))?;
    }
    Ok(())
}

/// Reads one input coded against `before`. `strict` refuses any code but the one
/// `write_input` gives (a flagged change that changes nothing, a raw value a small step
/// reaches), so what decodes re-encodes to the same bits; that depends on `before`, so a
/// check of the structure alone (against a stand-in reference) is not strict.
fn read_input(r: &mut Reader<'_>, before: WireInput, strict: bool) -> Result<WireInput, FrameCodeError> {
    let mut now = before;
    if !read(r.read_bit())? {
        return Ok(now);
    }
    for k in 0..3 {
        if read(r.read_bit())? {
            now[k] = if read(r.read_bit())? {
                let step = read(r.read::<3, u8>())? as i8 + SMALL_STEP.start();
                before[k].wrapping_add(step as u8)
            } else {
                let raw = read(r.read::<8, u8>())?;
                if strict && SMALL_STEP.contains(&(raw.wrapping_sub(before[k]) as i8)) {
                    return Err(FrameCodeError::NonCanonical);
                }
                raw
            };
            if strict && now[k] == before[k] {
                return Err(FrameCodeError::NonCanonical);
            }
        }
    }
    if read(r.read_bit())? {
        now[3] = read(r.read_var(BUTTON_BITS))?;
        if strict && now[3] == before[3] {
            return Err(FrameCodeError::NonCanonical);
        }
    }
    if strict && now == before {
        return Err(FrameCodeError::NonCanonical);
    }
    Ok(now)
}

/// Pads to a byte with zeros and returns the bytes.
fn finish(mut w: Writer) -> Result<Vec<u8>, FrameCodeError> {
    wrote(w.byte_align())?;
    Ok(w.into_writer())
}

/// Checks that only zero padding is left.
fn expect_end(mut r: Reader<'_>) -> Result<(), FrameCodeError> {
    while !r.byte_aligned() {
        if read(r.read_bit())? {
            return Err(FrameCodeError::Trailing);
        }
    }
    if r.into_reader().is_empty() {
        Ok(())
    } else {
        Err(FrameCodeError::Trailing)
    }
}

impl CodedFrames {
    /// Codes `frames` (every one with the same slot count) against `previous`, the frame just
    /// before them, when the receiver holds it (and it has as many slots); else against
    /// neutral inputs.
    pub fn encode(previous: Option<&WireFrame>, frames: &[WireFrame]) -> Result<CodedFrames, FrameCodeError> {
        let slots = frames.first().map_or(0, |f| f.inputs.len());
        if frames.len() > MAX_FRAMES || slots > MAX_SLOTS {
            return Err(FrameCodeError::Caps {
                count: frames.len(),
                slots,
            });
        }
        if frames.iter().any(|f| f.inputs.len() != slots) {
            return Err(FrameCodeError::Uneven);
        }
        let previous = previous.filter(|p| p.inputs.len() == slots && slots > 0);
        let mut w = Writer::endian(Vec::with_capacity(16), BigEndian);
        wrote(w.write_bit(previous.is_some()))?;
        wrote(w.write_var(COUNT_BITS, frames.len() as u8))?;
        wrote(w.write_var(COUNT_BITS, slots as u8))?;
        let mut before: Vec<WireInput> = previous.map_or_else(|| vec![[0; 4]; slots], |p| p.inputs.clone());
        for f in frames {
            if slots < 64 && f.retire >> slots != 0 {
                return Err(FrameCodeError::RetireRange);
            }
            wrote(w.write_bit(f.retire != 0))?;
            if f.retire != 0 {
                for s in 0..slots {
                    wrote(w.write_bit(f.retire >> s & 1 == 1))?;
                }
            }
            for (b, now) in before.iter_mut().zip(&f.inputs) {
                write_input(&mut w, *b, *now)?;
                *b = *now;
            }
        }
        Ok(CodedFrames { bytes: finish(w)? })
    }

    /// The batch's header.
    pub fn header(&self) -> Result<FramesHeader, FrameCodeError> {
        let mut r = Reader::endian(&self.bytes, BigEndian);
        Self::read_header(&mut r)
    }

    fn read_header(r: &mut Reader<'_>) -> Result<FramesHeader, FrameCodeError> {
        let after_previous = read(r.read_bit())?;
        let count: u8 = read(r.read_var(COUNT_BITS))?;
        let slots: u8 = read(r.read_var(COUNT_BITS))?;
        if count as usize > MAX_FRAMES || slots as usize > MAX_SLOTS || (after_previous && slots == 0) {
            return Err(FrameCodeError::Caps {
                count: count as usize,
                slots: slots as usize,
            });
        }
        if count == 0 && (slots != 0 || after_previous) {
            return Err(FrameCodeError::NonCanonical); // an empty batch has one code
        }
        Ok(FramesHeader {
            after_previous,
            count,
            slots,
        })
    }

    /// The frames, given the frame before the batch if the receiver holds it (`first_tick`
    /// only names it in the error).
    pub fn decode(&self, previous: Option<&WireFrame>, first_tick: u32) -> Result<Vec<WireFrame>, FrameCodeError> {
        self.decode_with(previous, first_tick, true)
    }

    fn decode_with(
        &self,
        previous: Option<&WireFrame>,
        first_tick: u32,
        strict: bool,
    ) -> Result<Vec<WireFrame>, FrameCodeError> {
        let mut r = Reader::endian(&self.bytes, BigEndian);
        let header = Self::read_header(&mut r)?;
        let slots = header.slots as usize;
        let mut before = if header.after_previous {
            match previous {
                Some(p) if p.inputs.len() == slots => p.inputs.clone(),
                _ => return Err(FrameCodeError::NoReference(first_tick)),
            }
        } else {
            vec![[0; 4]; slots]
        };
        let mut frames = Vec::with_capacity(header.count as usize);
        for _ in 0..header.count {
            let mut retire = 0u64;
            if read(r.read_bit())? {
                for s in 0..slots {
                    retire |= (read(r.read_bit())? as u64) << s;
                }
                if retire == 0 {
                    return Err(FrameCodeError::NonCanonical);
                }
            }
            for b in before.iter_mut() {
                *b = read_input(&mut r, *b, strict)?;
                if b[3] & !BUTTONS_ALL != 0 {
                    return Err(FrameCodeError::Buttons);
                }
            }
            frames.push(WireFrame {
                inputs: before.clone(),
                retire,
            });
        }
        expect_end(r)?;
        Ok(frames)
    }

    /// Whether the bits are a well-formed batch, whatever the reference holds (a batch coded
    /// against neutral inputs is checked in full).
    pub fn check(&self) -> Result<FramesHeader, FrameCodeError> {
        let header = self.header()?;
        let stand_in = WireFrame {
            inputs: vec![[0; 4]; header.slots as usize],
            retire: 0,
        };
        self.decode_with(Some(&stand_in), 0, !header.after_previous)?;
        Ok(header)
    }

    /// Bytes on the wire (without the length prefix).
    pub fn len(&self) -> usize {
        self.bytes.len()
    }

    /// Whether it has no bytes at all (not even a header: never decodes).
    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }

    /// Raw bytes, for tests and fuzzing that forge batches.
    pub fn from_bytes(bytes: Vec<u8>) -> CodedFrames {
        CodedFrames { bytes }
    }
}

impl CodedInputs {
    /// Codes inputs for consecutive ticks, the first against the neutral input.
    pub fn encode(inputs: &[WireInput]) -> Result<CodedInputs, FrameCodeError> {
        if inputs.len() > MAX_INPUTS {
            return Err(FrameCodeError::Caps {
                count: inputs.len(),
                slots: 1,
            });
        }
        let mut w = Writer::endian(Vec::with_capacity(8), BigEndian);
        wrote(w.write_var(INPUT_COUNT_BITS, inputs.len() as u8))?;
        let mut before = [0; 4];
        for now in inputs {
            write_input(&mut w, before, *now)?;
            before = *now;
        }
        Ok(CodedInputs { bytes: finish(w)? })
    }

    /// The inputs.
    pub fn decode(&self) -> Result<Vec<WireInput>, FrameCodeError> {
        let mut r = Reader::endian(&self.bytes, BigEndian);
        let count: u8 = read(r.read_var(INPUT_COUNT_BITS))?;
        if count as usize > MAX_INPUTS {
            return Err(FrameCodeError::Caps {
                count: count as usize,
                slots: 1,
            });
        }
        let mut inputs = Vec::with_capacity(count as usize);
        let mut before = [0; 4];
        for _ in 0..count {
            before = read_input(&mut r, before, true)?;
            if before[3] & !BUTTONS_ALL != 0 {
                return Err(FrameCodeError::Buttons);
            }
            inputs.push(before);
        }
        expect_end(r)?;
        Ok(inputs)
    }

    /// Raw bytes, for tests and fuzzing that forge packets.
    pub fn from_bytes(bytes: Vec<u8>) -> CodedInputs {
        CodedInputs { bytes }
    }

    /// Bytes on the wire (without the length prefix).
    pub fn len(&self) -> usize {
        self.bytes.len()
    }

    /// Whether it has no bytes at all (not even a count: never decodes).
    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn random_input(rng: &mut fastrand::Rng, before: WireInput) -> WireInput {
        let mut i = before;
        match rng.u8(..6) {
            0 => {}
            1 => i[0] = i[0].wrapping_add(rng.i8(-4..=3) as u8),
            2 => i[0] = rng.u8(..),
            3 => i[1] = i[1].wrapping_add(rng.i8(-10..=10) as u8),
            4 => i[2] = rng.u8(..),
            _ => i[3] = rng.u8(..) & BUTTONS_ALL,
        }
        i
    }

    fn random_frames(rng: &mut fastrand::Rng, count: usize, slots: usize) -> (WireFrame, Vec<WireFrame>) {
        let mut f = WireFrame {
            inputs: (0..slots).map(|_| random_input(rng, [0; 4])).collect(),
            retire: 0,
        };
        let previous = f.clone();
        let mut frames = Vec::new();
        for _ in 0..count {
            f.inputs = f.inputs.iter().map(|i| random_input(rng, *i)).collect();
            f.retire = if rng.u8(..10) == 0 { rng.u64(..1 << slots) } else { 0 };
            frames.push(f.clone());
        }
        (previous, frames)
    }

    #[test]
    fn frames_round_trip_against_either_reference_at_every_size() {
        let mut rng = fastrand::Rng::with_seed(7);
        for slots in [1, 2, 8, 16] {
            for count in [0, 1, 2, 5, MAX_FRAMES] {
                for _ in 0..20 {
                    let (previous, frames) = random_frames(&mut rng, count, slots);
                    for reference in [Some(&previous), None] {
                        let coded = CodedFrames::encode(reference, &frames).unwrap();
                        assert!(coded.len() <= MAX_CODED);
                        assert_eq!(coded.check().unwrap().count as usize, count);
                        assert_eq!(coded.decode(reference, 9).unwrap(), frames);
                    }
                }
            }
        }
    }

    #[test]
    fn the_worst_batch_fits_the_cap() {
        // Every field of every slot jumps far, the buttons change, and every frame retires.
        let input = |k: usize| {
            let b = if k.is_multiple_of(2) { 0x80 } else { 0x10 };
            [b, b, b, k as u8 & BUTTONS_ALL]
        };
        let frames: Vec<WireFrame> = (0..MAX_FRAMES)
            .map(|k| WireFrame {
                inputs: vec![input(k); MAX_SLOTS],
                retire: 0xffff,
            })
            .collect();
        let coded = CodedFrames::encode(None, &frames).unwrap();
        assert!(coded.len() <= MAX_CODED, "{} bytes", coded.len());
        assert_eq!(coded.decode(None, 0).unwrap(), frames);
    }

    #[test]
    fn an_unchanged_slot_costs_one_bit_and_a_small_step_five() {
        let held = WireFrame {
            inputs: vec![[3, 255, 0, 0]; 8],
            retire: 0,
        };
        // Header 11 bits, a retire bit, 8 unchanged slots: 20 bits.
        assert_eq!(
            CodedFrames::encode(Some(&held), std::slice::from_ref(&held))
                .unwrap()
                .len(),
            3
        );
        let mut turned = held.clone();
        // Steer two steps left: 20 bits, the slot's field flags (4) and the small step (1 + 3).
        turned.inputs[5][0] = 1;
        assert_eq!(CodedFrames::encode(Some(&held), &[turned]).unwrap().len(), 4);
    }

    #[test]
    fn a_frame_coded_after_one_the_receiver_lacks_is_refused_not_misread() {
        let (previous, frames) = random_frames(&mut fastrand::Rng::with_seed(1), 3, 8);
        let coded = CodedFrames::encode(Some(&previous), &frames).unwrap();
        assert!(coded.header().unwrap().after_previous);
        assert_eq!(coded.decode(None, 40), Err(FrameCodeError::NoReference(40)));
        let placeholder = WireFrame {
            inputs: Vec::new(),
            retire: 0,
        };
        assert_eq!(
            coded.decode(Some(&placeholder), 40),
            Err(FrameCodeError::NoReference(40))
        );
    }

    #[test]
    fn the_encoder_refuses_what_it_cannot_code() {
        let f = |inputs: Vec<WireInput>, retire| WireFrame { inputs, retire };
        assert_eq!(
            CodedFrames::encode(None, &[f(vec![[0; 4]; 2], 0), f(vec![[0; 4]; 3], 0)]),
            Err(FrameCodeError::Uneven)
        );
        assert_eq!(
            CodedFrames::encode(None, &[f(vec![[0, 0, 0, 0x80]], 0)]),
            Err(FrameCodeError::Buttons)
        );
        assert_eq!(
            CodedFrames::encode(None, &[f(vec![[0; 4]; 2], 0b100)]),
            Err(FrameCodeError::RetireRange)
        );
        assert!(CodedFrames::encode(None, &vec![f(vec![[0; 4]], 0); MAX_FRAMES + 1]).is_err());
        assert!(CodedInputs::encode(&[[0; 4]; MAX_INPUTS + 1]).is_err());
    }

    #[test]
    fn inputs_round_trip_and_forged_bits_never_panic() {
        let mut rng = fastrand::Rng::with_seed(5);
        for count in [0, 1, 3, MAX_INPUTS] {
            let mut i = [0; 4];
            let inputs: Vec<WireInput> = (0..count)
                .map(|_| {
                    i = random_input(&mut rng, i);
                    i
                })
                .collect();
            let coded = CodedInputs::encode(&inputs).unwrap();
            assert_eq!(coded.decode().unwrap(), inputs);
        }
        for _ in 0..5000 {
            let len = rng.usize(..64);
            let bytes: Vec<u8> = (0..len).map(|_| rng.u8(..)).collect();
            if let Ok(inputs) = CodedInputs::from_bytes(bytes.clone()).decode() {
                assert_eq!(
                    CodedInputs::encode(&inputs).unwrap().bytes,
                    bytes,
                    "one code per input list"
                );
            }
            let forged = CodedFrames::from_bytes(bytes.clone());
            if let Ok(h) = forged.check() {
                assert!(h.count as usize <= MAX_FRAMES && h.slots as usize <= MAX_SLOTS);
                let neutral = WireFrame {
                    inputs: vec![[0; 4]; h.slots as usize],
                    retire: 0,
                };
                if let Ok(frames) = forged.decode(Some(&neutral), 0) {
                    let again = CodedFrames::encode(h.after_previous.then_some(&neutral), &frames).unwrap();
                    assert_eq!(again.bytes, bytes, "one code per batch");
                }
            }
        }
    }

    #[test]
    fn trailing_bits_and_bytes_are_refused() {
        let coded = CodedInputs::encode(&[[1, 2, 3, 4]]).unwrap();
        let mut extra = coded.bytes.clone();
        extra.push(0);
        assert_eq!(CodedInputs::from_bytes(extra).decode(), Err(FrameCodeError::Trailing));
        let mut padded = coded.bytes.clone();
        *padded.last_mut().unwrap() |= 1;
        assert!(CodedInputs::from_bytes(padded).decode().is_err());
        assert_eq!(
            CodedInputs::from_bytes(Vec::new()).decode(),
            Err(FrameCodeError::Truncated)
        );
    }
}
