//! The baseline's compact binary wire format: a client's `Control` each tick, the host's `State`
//! each tick (the seed's PLAYER, OBJECTS and SIMSTATUS messages folded into one datagram).
//! Fixed-width little-endian fields, no padding, every length checked, so the comparison with
//! lockstep is fair to the client/server model: it pays no self-describing overhead.
//! May import: sim (input type), transport (datagram size), glam, thiserror.

use glam::{Quat, Vec3};
use thiserror::Error;

use crate::sim::input::PlayerInput;

/// First two bytes of every baseline datagram.
pub const MAGIC: [u8; 2] = *b"CS";
const KIND_CONTROL: u8 = 1;
const KIND_STATE: u8 = 2;
/// Bytes of a `Control` datagram.
pub const CONTROL_LEN: usize = 3 + 4 + PlayerInput::ENCODED_LEN;
const STATE_HEADER: usize = 3 + 4 + 1 + 1;
/// Bytes per car in a `State` datagram: position, orientation, controls, acknowledged control,
/// race progress.
pub const CAR_LEN: usize = 12 + 8 + PlayerInput::ENCODED_LEN + 2 + 2;
/// Bytes per movable prop in a `State` datagram: position and orientation.
pub const PROP_LEN: usize = 12 + 8;
/// Largest datagram (the transports' limit).
pub const MAX_LEN: usize = crate::transport::MAX_DATAGRAM;

/// One car as the host streams it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CarPose {
    /// Chassis position (m).
    pub position: Vec3,
    /// Chassis orientation.
    pub rotation: Quat,
    /// The controls the host applied this tick (clients draw wheels and brake lights from them).
    pub input: PlayerInput,
    /// Low 16 bits of (sequence number + 1) of the owner's control the host applied this tick;
    /// 0 while none has arrived.
    pub ack: u16,
    /// Checkpoints passed so far (laps and positions for the HUD).
    pub progress: u16,
}

/// One tick of the host's world.
#[derive(Clone, Debug, PartialEq)]
pub struct State {
    /// The host's tick (its sim time is `tick / 60` s).
    pub tick: u32,
    /// Cars in slot order.
    pub cars: Vec<CarPose>,
    /// Movable props (position, orientation) in the sim's fixed order.
    pub props: Vec<(Vec3, Quat)>,
}

/// A baseline datagram.
#[derive(Clone, Debug, PartialEq)]
pub enum Datagram {
    /// Client to host: its controls for its own tick `seq`.
    Control {
        /// The client's running control number (one per client tick).
        seq: u32,
        /// The controls.
        input: PlayerInput,
    },
    /// Host to clients: the world after a tick.
    State(State),
}

/// Why bytes are not a baseline datagram, or a state does not fit one.
#[derive(Debug, Error, PartialEq, Eq)]
pub enum WireError {
    /// Wrong magic or unknown kind.
    #[error("not a baseline datagram")]
    Foreign,
    /// Length does not match the content.
    #[error("datagram of {got} bytes, expected {expected}")]
    Length {
        /// Bytes received.
        got: usize,
        /// Bytes the header implies.
        expected: usize,
    },
    /// A field holds a value no encoder writes.
    #[error("invalid field: {0}")]
    Invalid(&'static str),
    /// Too many cars or props for one datagram.
    #[error("a state of {cars} cars and {props} props exceeds {MAX_LEN} bytes")]
    TooLarge {
        /// Cars.
        cars: usize,
        /// Props.
        props: usize,
    },
}

fn quantize(q: Quat) -> [i16; 4] {
    // Canonical sign (w >= 0) so the same rotation always encodes the same way.
    let q = if q.w < 0.0 { -q } else { q };
    q.to_array()
        .map(|c| (c.clamp(-1.0, 1.0) * i16::MAX as f32).round() as i16)
}

fn dequantize(c: [i16; 4]) -> Option<Quat> {
    let q = Quat::from_array(c.map(|v| v as f32 / i16::MAX as f32));
    let len = q.length();
    (len > 0.5).then(|| q / len)
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        // Callers check the total length first, so this never runs past the end.
        let mut out = [0u8; N];
        out.copy_from_slice(&self.bytes[self.at..self.at + N]);
        self.at += N;
        out
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn f32(&mut self) -> Result<f32, WireError> {
        let v = f32::from_le_bytes(self.take());
        v.is_finite()
            .then_some(v)
            .ok_or(WireError::Invalid("non-finite coordinate"))
    }
    fn vec3(&mut self) -> Result<Vec3, WireError> {
        Ok(Vec3::new(self.f32()?, self.f32()?, self.f32()?))
    }
    fn quat(&mut self) -> Result<Quat, WireError> {
        let c = [0; 4].map(|_: i32| i16::from_le_bytes(self.take()));
        dequantize(c).ok_or(WireError::Invalid("degenerate orientation"))
    }
    fn input(&mut self) -> Result<PlayerInput, WireError> {
        PlayerInput::decode(self.take()).ok_or(WireError::Invalid("controls"))
    }
}

fn put_pose(out: &mut Vec<u8>, position: Vec3, rotation: Quat) {
    for c in position.to_array() {
        out.extend_from_slice(&c.to_le_bytes());
    }
    for c in quantize(rotation) {
        out.extend_from_slice(&c.to_le_bytes());
    }
}

impl Datagram {
    /// The encoded bytes; a state too large for one datagram is an error.
    pub fn encode(&self) -> Result<Vec<u8>, WireError> {
        let mut out = Vec::with_capacity(CONTROL_LEN);
        out.extend_from_slice(&MAGIC);
        match self {
            Datagram::Control { seq, input } => {
                out.push(KIND_CONTROL);
                out.extend_from_slice(&seq.to_le_bytes());
                out.extend_from_slice(&input.encode());
            }
            Datagram::State(state) => {
                let len = STATE_HEADER + state.cars.len() * CAR_LEN + state.props.len() * PROP_LEN;
                if len > MAX_LEN || state.cars.len() > u8::MAX as usize || state.props.len() > u8::MAX as usize {
                    return Err(WireError::TooLarge {
                        cars: state.cars.len(),
                        props: state.props.len(),
                    });
                }
                out.reserve(len);
                out.push(KIND_STATE);
                out.extend_from_slice(&state.tick.to_le_bytes());
                out.push(state.cars.len() as u8);
                out.push(state.props.len() as u8);
                for car in &state.cars {
                    put_pose(&mut out, car.position, car.rotation);
                    out.extend_from_slice(&car.input.encode());
                    out.extend_from_slice(&car.ack.to_le_bytes());
                    out.extend_from_slice(&car.progress.to_le_bytes());
                }
                for (position, rotation) in &state.props {
                    put_pose(&mut out, *position, *rotation);
                }
            }
        }
        Ok(out)
    }

    /// Parses and validates a datagram. Never panics, never allocates more than the datagram's
    /// own size implies (which is at most [`MAX_LEN`]).
    pub fn decode(bytes: &[u8]) -> Result<Datagram, WireError> {
        if bytes.len() < 3 || bytes[..2] != MAGIC {
            return Err(WireError::Foreign);
        }
        let mut r = Reader { bytes, at: 3 };
        match bytes[2] {
            KIND_CONTROL => {
                if bytes.len() != CONTROL_LEN {
                    return Err(WireError::Length {
                        got: bytes.len(),
                        expected: CONTROL_LEN,
                    });
                }
                let seq = r.u32();
                Ok(Datagram::Control { seq, input: r.input()? })
            }
            KIND_STATE => {
                if bytes.len() < STATE_HEADER {
                    return Err(WireError::Length {
                        got: bytes.len(),
                        expected: STATE_HEADER,
                    });
                }
                let tick = r.u32();
                let [cars, props] = r.take::<2>().map(usize::from);
                let expected = STATE_HEADER + cars * CAR_LEN + props * PROP_LEN;
                if bytes.len() != expected {
                    return Err(WireError::Length {
                        got: bytes.len(),
                        expected,
                    });
                }
                let mut state = State {
                    tick,
                    cars: Vec::with_capacity(cars),
                    props: Vec::with_capacity(props),
                };
                for _ in 0..cars {
                    state.cars.push(CarPose {
                        position: r.vec3()?,
                        rotation: r.quat()?,
                        input: r.input()?,
                        ack: r.u16(),
                        progress: r.u16(),
                    });
                }
                for _ in 0..props {
                    state.props.push((r.vec3()?, r.quat()?));
                }
                Ok(Datagram::State(state))
            }
            _ => Err(WireError::Foreign),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_state(cars: usize, props: usize) -> State {
        State {
            tick: 1234,
            cars: (0..cars)
                .map(|i| CarPose {
                    position: Vec3::new(i as f32, 0.5, -3.25),
                    rotation: Quat::from_rotation_y(0.3 * i as f32),
                    input: PlayerInput {
                        steer: -20,
                        throttle: 200,
                        brake: 0,
                        buttons: 0,
                    },
                    ack: 65530u16.wrapping_add(i as u16),
                    progress: i as u16,
                })
                .collect(),
            props: (0..props).map(|i| (Vec3::splat(i as f32), Quat::IDENTITY)).collect(),
        }
    }

    #[test]
    fn a_state_round_trips_within_quantization() {
        let state = sample_state(8, 3);
        let bytes = Datagram::State(state.clone()).encode().unwrap();
        assert_eq!(bytes.len(), STATE_HEADER + 8 * CAR_LEN + 3 * PROP_LEN);
        let Datagram::State(back) = Datagram::decode(&bytes).unwrap() else {
            panic!("not a state")
        };
        assert_eq!(back.tick, state.tick);
        for (a, b) in back.cars.iter().zip(&state.cars) {
            assert_eq!(a.position, b.position);
            assert!(a.rotation.angle_between(b.rotation) < 1e-3);
            assert_eq!((a.input, a.ack, a.progress), (b.input, b.ack, b.progress));
        }
        assert_eq!(back.props.len(), 3);
    }

    #[test]
    fn a_control_round_trips() {
        let d = Datagram::Control {
            seq: 77,
            input: PlayerInput {
                steer: 5,
                throttle: 1,
                brake: 2,
                buttons: 1,
            },
        };
        let bytes = d.encode().unwrap();
        assert_eq!(bytes.len(), CONTROL_LEN);
        assert_eq!(Datagram::decode(&bytes).unwrap(), d);
    }

    #[test]
    fn bad_bytes_are_clean_errors() {
        let good = Datagram::State(sample_state(2, 1)).encode().unwrap();
        for cut in 0..good.len() {
            assert!(Datagram::decode(&good[..cut]).is_err(), "truncated at {cut}");
        }
        let mut nan = good.clone();
        nan[9..13].copy_from_slice(&f32::NAN.to_le_bytes());
        assert_eq!(Datagram::decode(&nan), Err(WireError::Invalid("non-finite coordinate")));
        assert_eq!(Datagram::decode(b"LR\x01xxxx"), Err(WireError::Foreign));
        let mut rng = fastrand::Rng::with_seed(5);
        for _ in 0..2000 {
            let len = rng.usize(0..64);
            let mut b: Vec<u8> = (0..len).map(|_| rng.u8(..)).collect();
            if len >= 3 {
                b[..2].copy_from_slice(&MAGIC);
            }
            let _ = Datagram::decode(&b);
        }
    }

    /// Found by the `packet_decode` fuzz target: a state whose orientation is not a unit
    /// quaternion decodes normalized, and re-encoding then rounds differently. Orientations are
    /// equivalent across a round trip, not bit-equal (the fuzz target compares them so).
    #[test]
    fn fuzz_requantized_orientation_moves_by_a_rounding_step_only() {
        let bytes = [
            0x43, 0x53, 0x02, 0x00, 0x00, 0x00, 0x00, 0x01, 0x00, 0x00, 0x00, 0x00, 0x00, 0x00, 0x08, 0x00, 0x01, 0x08,
            0x00, 0x7a, 0x08, 0x00, 0x7a, 0x00, 0x26, 0x00, 0x08, 0x00, 0x00, 0x00, 0x01, 0x08, 0x00, 0xcb, 0x7a, 0x08,
            0xfd,
        ];
        let Datagram::State(first) = Datagram::decode(&bytes).unwrap() else {
            panic!("not a state")
        };
        let again = Datagram::decode(&Datagram::State(first.clone()).encode().unwrap()).unwrap();
        let Datagram::State(second) = again else {
            panic!("not a state")
        };
        let (a, b) = (first.cars[0].rotation, second.cars[0].rotation);
        assert!(a.dot(b).abs() > 1.0 - 1e-6, "{a:?} vs {b:?}");
        assert_eq!(first.cars[0].position, second.cars[0].position);
    }

    #[test]
    fn a_state_too_large_for_a_datagram_is_refused() {
        let err = Datagram::State(sample_state(60, 0)).encode().unwrap_err();
        assert_eq!(err, WireError::TooLarge { cars: 60, props: 0 });
    }
}
