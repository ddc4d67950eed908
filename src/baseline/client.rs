//! The baseline's client: it simulates nothing. It sends its controls every tick, buffers the
//! host's pose stream with the host's tick stamps, and draws the world [`INTERP_DELAY_MS`] in
//! the host's past, interpolating linearly between the two samples around that time (the
//! seed's client, `../shared/seed/DIGEST.md` section 7).
//! May import: sim (input type), transport, glam, baseline::wire.

use std::collections::VecDeque;
use std::net::SocketAddr;

use glam::{Quat, Vec3};

use crate::sim::input::PlayerInput;
use crate::sim::time::TICK_HZ;
use crate::transport::{Transport, MAX_DATAGRAM};

use super::wire::{Datagram, State};
use super::{tick_ms, TrafficStats};

/// How far in the host's past the client draws (ms; the seed's value).
pub const INTERP_DELAY_MS: f64 = 80.0;
/// Samples kept (1 s): enough to bridge any delay the client would still draw.
const KEPT_SAMPLES: usize = TICK_HZ as usize;
/// Clock-offset observations the minimum is taken over (2 s of updates).
const OFFSET_WINDOW: usize = 2 * TICK_HZ as usize;

/// What the client draws in one display frame.
#[derive(Clone, Debug, PartialEq)]
pub struct DrawnFrame {
    /// The host time drawn (ms since the race start).
    pub host_time_ms: f64,
    /// Car poses, slot order.
    pub cars: Vec<(Vec3, Quat)>,
    /// Prop poses.
    pub props: Vec<(Vec3, Quat)>,
    /// The drawn time lies past the newest sample: the picture froze on it.
    pub starved: bool,
}

/// Client counters beyond traffic.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ClientStats {
    /// Datagrams, bytes.
    pub traffic: TrafficStats,
    /// Display frames drawn.
    pub frames: u64,
    /// Frames drawn frozen on the newest sample (the stream ran dry).
    pub starved_frames: u64,
    /// States ignored as older than ones already held (reordering).
    pub states_out_of_order: u64,
    /// Input-to-screen latency of each control (ms): from sending it to the first frame whose
    /// drawn pose depends on a host state that applied it (or a newer control).
    pub input_latency_ms: Vec<u32>,
}

/// The client/server client.
pub struct CsClient<T: Transport> {
    /// The byte mover.
    pub transport: T,
    host: SocketAddr,
    slot: u8,
    seq: u32,
    started_ms: Option<u64>,
    samples: VecDeque<State>,
    offsets: VecDeque<f64>,
    /// Controls sent and not yet seen on screen: (seq, sent at).
    pending: VecDeque<(u32, u64)>,
    stats: ClientStats,
}

impl<T: Transport> CsClient<T> {
    /// A client driving `slot`, talking to the host at `host`.
    pub fn new(transport: T, host: SocketAddr, slot: u8) -> CsClient<T> {
        CsClient {
            transport,
            host,
            slot,
            seq: 0,
            started_ms: None,
            samples: VecDeque::new(),
            offsets: VecDeque::new(),
            pending: VecDeque::new(),
            stats: ClientStats::default(),
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> &ClientStats {
        &self.stats
    }

    /// The car this client drives.
    pub fn slot(&self) -> u8 {
        self.slot
    }

    /// The number of the next control this client will send (its own tick count).
    pub fn next_seq(&self) -> u32 {
        self.seq
    }

    /// Receives states; when the client's own tick is due, sends `control(seq)`.
    pub fn pump(&mut self, now: u64, control: impl Fn(u32) -> PlayerInput) {
        let mut buf = [0u8; MAX_DATAGRAM];
        for _ in 0..4096 {
            let Ok(Some((n, from))) = self.transport.recv_from(&mut buf) else {
                break;
            };
            self.stats.traffic.bytes_received += n as u64;
            match (from == self.host, Datagram::decode(&buf[..n])) {
                (true, Ok(Datagram::State(state))) => {
                    self.stats.traffic.packets_received += 1;
                    self.offsets.push_back(now as f64 - tick_ms(state.tick) as f64);
                    if self.offsets.len() > OFFSET_WINDOW {
                        self.offsets.pop_front();
                    }
                    self.insert(state);
                }
                _ => self.stats.traffic.rejected += 1,
            }
        }
        let start = *self.started_ms.get_or_insert(now);
        while tick_ms(self.seq) + start <= now {
            let d = Datagram::Control {
                seq: self.seq,
                input: control(self.seq),
            };
            if let Ok(bytes) = d.encode() {
                if self.transport.send_to(self.host, &bytes).is_ok() {
                    self.stats.traffic.bytes_sent += bytes.len() as u64;
                    self.stats.traffic.packets_sent += 1;
                }
            }
            self.pending.push_back((self.seq, now));
            if self.pending.len() > 10 * TICK_HZ as usize {
                self.pending.pop_front(); // never seen for 10 s: the link is dead
            }
            self.seq += 1;
        }
    }

    fn insert(&mut self, state: State) {
        let at = self.samples.partition_point(|s| s.tick < state.tick);
        if self.samples.get(at).is_some_and(|s| s.tick == state.tick) {
            return;
        }
        if at == 0 && self.samples.len() >= KEPT_SAMPLES {
            self.stats.states_out_of_order += 1;
            return;
        }
        self.samples.insert(at, state);
        while self.samples.len() > KEPT_SAMPLES {
            self.samples.pop_front();
        }
    }

    /// Controls covered by a 16-bit acknowledgement (the applied sequence number + 1), taking
    /// the newest value it can stand for.
    fn unwrap_ack(&self, ack: u16) -> u32 {
        let behind = (self.seq as u16).wrapping_sub(ack) as u32;
        self.seq.saturating_sub(behind)
    }

    /// Draws one display frame at `now`: the world at host time now - clock offset - 80 ms;
    /// `None` until the buffer reaches back that far.
    pub fn draw(&mut self, now: u64) -> Option<DrawnFrame> {
        let offset = self.offsets.iter().copied().fold(f64::INFINITY, f64::min);
        let newest = self.samples.back()?;
        let t = now as f64 - offset - INTERP_DELAY_MS;
        let after = self.samples.partition_point(|s| (tick_ms(s.tick) as f64) < t);
        if after == 0 {
            return None; // still filling the buffer: the race is not drawn yet
        }
        self.stats.frames += 1;
        let (a, b, w, starved) = if after >= self.samples.len() {
            (newest, newest, 0.0, true)
        } else {
            let (a, b) = (&self.samples[after - 1], &self.samples[after]);
            let (ta, tb) = (tick_ms(a.tick) as f64, tick_ms(b.tick) as f64);
            (a, b, ((t - ta) / (tb - ta)).clamp(0.0, 1.0) as f32, false)
        };
        // The frame depends on `b` as soon as it has any weight.
        let shown = if w > 0.0 { b } else { a };
        let cars = a
            .cars
            .iter()
            .zip(&b.cars)
            .map(|(p, q)| (p.position.lerp(q.position, w), p.rotation.slerp(q.rotation, w)))
            .collect();
        let props = a
            .props
            .iter()
            .zip(&b.props)
            .map(|(p, q)| (p.0.lerp(q.0, w), p.1.slerp(q.1, w)))
            .collect();
        let ack = shown.cars.get(self.slot as usize).map(|c| c.ack);
        if let Some(ack) = ack.filter(|a| *a != 0) {
            let covered = self.unwrap_ack(ack);
            while self.pending.front().is_some_and(|(s, _)| *s < covered) {
                let (_, sent) = self.pending.pop_front().unwrap_or_default();
                self.stats.input_latency_ms.push(now.saturating_sub(sent) as u32);
            }
        }
        if starved {
            self.stats.starved_frames += 1;
        }
        Some(DrawnFrame {
            host_time_ms: t,
            cars,
            props,
            starved,
        })
    }
}
