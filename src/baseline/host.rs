//! The baseline's host: the only station that simulates. It applies the newest control each
//! client sent, steps the sim on its own clock, and streams every car's and prop's pose each
//! tick. Pose updates wait in a per-client send queue drained at the link's rate; an update that
//! waited longer than [`STALE_MS`] is dropped, as the seed's server did (smoothness over
//! completeness).
//! May import: sim, transport, baseline::wire.

use std::collections::VecDeque;
use std::net::SocketAddr;

use crate::sim::input::{FrameInputs, PlayerInput};
use crate::sim::time::TICK_HZ;
use crate::sim::{SetupError, Sim};
use crate::transport::{Transport, MAX_DATAGRAM};

use super::wire::{CarPose, Datagram, State};
use super::{tick_ms, TrafficStats};

/// Pose updates older than this in the send queue are dropped (ms; the seed's rule).
pub const STALE_MS: u64 = 200;
/// Most updates queued per client (2 s of ticks): a dead link cannot grow the queue.
const MAX_QUEUED: usize = 2 * TICK_HZ as usize;

/// One connected client.
struct Client {
    addr: SocketAddr,
    slot: u8,
    /// Newest control received and its sequence number.
    control: Option<(u32, PlayerInput)>,
    queue: VecDeque<(u64, Vec<u8>)>,
    /// Send budget of the link (bytes), refilled at the link rate.
    budget: f64,
}

/// Host counters beyond traffic.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HostStats {
    /// Datagrams, bytes.
    pub traffic: TrafficStats,
    /// Pose updates dropped because they waited over [`STALE_MS`].
    pub stale_dropped: u64,
    /// Controls ignored because a newer one had already arrived (reordering).
    pub controls_out_of_order: u64,
}

/// The client/server host.
pub struct CsHost<T: Transport> {
    /// The byte mover.
    pub transport: T,
    /// The one simulation of the race.
    pub sim: Sim,
    clients: Vec<Client>,
    local_slot: u8,
    local_input: PlayerInput,
    /// Bytes per millisecond of each client's link (None: unlimited).
    link_bytes_per_ms: Option<f64>,
    last_pump: u64,
    end_tick: Option<u32>,
    stats: HostStats,
}

impl<T: Transport> CsHost<T> {
    /// A host for `setup`; its own player drives `local_slot`; `clients` are (address, slot)
    /// pairs agreed in the lobby (the lobby itself is not part of the measurement).
    pub fn new(
        transport: T,
        setup: &crate::sim::RaceSetup,
        local_slot: u8,
        clients: &[(SocketAddr, u8)],
    ) -> Result<CsHost<T>, SetupError> {
        Ok(CsHost {
            transport,
            sim: Sim::new(setup)?,
            clients: clients
                .iter()
                .map(|&(addr, slot)| Client {
                    addr,
                    slot,
                    control: None,
                    queue: VecDeque::new(),
                    budget: 0.0,
                })
                .collect(),
            local_slot,
            local_input: PlayerInput::default(),
            link_bytes_per_ms: None,
            last_pump: 0,
            end_tick: None,
            stats: HostStats::default(),
        })
    }

    /// Limits each client's downlink to this many kilobits per second (models a congested link,
    /// where the seed's stale-update rule matters).
    pub fn with_link_kbps(mut self, kbps: Option<u32>) -> Self {
        self.link_bytes_per_ms = kbps.map(|k| k as f64 / 8.0);
        self
    }

    /// Stop simulating at this tick.
    pub fn with_end_tick(mut self, tick: Option<u32>) -> Self {
        self.end_tick = tick;
        self
    }

    /// The host player's own controls (no network between them and the sim).
    pub fn set_local_input(&mut self, input: PlayerInput) {
        self.local_input = input;
    }

    /// Counters so far.
    pub fn stats(&self) -> &HostStats {
        &self.stats
    }

    /// Whether the race is over (or the end tick reached).
    pub fn done(&self) -> bool {
        self.sim.is_over() || self.end_tick.is_some_and(|e| self.sim.tick().0 >= e)
    }

    /// Receives controls, steps every tick that is due at `now` (ms since the race start),
    /// queues their states and sends what the links allow.
    pub fn pump(&mut self, now: u64) {
        let mut buf = [0u8; MAX_DATAGRAM];
        for _ in 0..4096 {
            let Ok(Some((n, from))) = self.transport.recv_from(&mut buf) else {
                break;
            };
            self.stats.traffic.bytes_received += n as u64;
            let Some(client) = self.clients.iter_mut().find(|c| c.addr == from) else {
                self.stats.traffic.rejected += 1;
                continue;
            };
            match Datagram::decode(&buf[..n]) {
                Ok(Datagram::Control { seq, input }) => {
                    self.stats.traffic.packets_received += 1;
                    if client.control.is_some_and(|(s, _)| s >= seq) {
                        self.stats.controls_out_of_order += 1;
                    } else {
                        client.control = Some((seq, input));
                    }
                }
                _ => self.stats.traffic.rejected += 1,
            }
        }
        while !self.done() && tick_ms(self.sim.tick().0 + 1) <= now {
            self.step(now);
        }
        self.flush(now);
    }

    fn step(&mut self, now: u64) {
        let slots = self.sim.setup().cars.len();
        let mut frame = FrameInputs::neutral(slots as u8);
        let mut acks = vec![0u16; slots];
        if let Some(i) = frame.inputs.get_mut(self.local_slot as usize) {
            *i = self.local_input;
        }
        for c in &self.clients {
            if let (Some((seq, input)), Some(slot)) = (c.control, frame.inputs.get_mut(c.slot as usize)) {
                *slot = input;
                acks[c.slot as usize] = seq.wrapping_add(1) as u16;
            }
        }
        self.sim.step(&frame);
        let checkpoints = self.sim.setup().track.checkpoints.len() as u32;
        let race = self.sim.race();
        let state = State {
            tick: self.sim.tick().0,
            cars: (0..slots)
                .filter_map(|s| {
                    let view = self.sim.car_view(s as u8)?;
                    Some(CarPose {
                        position: view.position,
                        rotation: view.rotation,
                        input: frame.inputs[s],
                        ack: acks[s],
                        progress: race.cars[s].progress(checkpoints).min(u16::MAX as u32) as u16,
                    })
                })
                .collect(),
            props: self.sim.prop_poses(),
        };
        // A setup too large for one datagram streams nothing; the bench limits players first.
        let Ok(bytes) = Datagram::State(state).encode() else {
            return;
        };
        for c in &mut self.clients {
            if c.queue.len() >= MAX_QUEUED {
                c.queue.pop_front();
                self.stats.stale_dropped += 1;
            }
            c.queue.push_back((now, bytes.clone()));
        }
    }

    fn flush(&mut self, now: u64) {
        let elapsed = now.saturating_sub(self.last_pump) as f64;
        self.last_pump = now;
        for c in &mut self.clients {
            while let Some((queued, _)) = c.queue.front() {
                if now.saturating_sub(*queued) > STALE_MS {
                    c.queue.pop_front();
                    self.stats.stale_dropped += 1;
                } else {
                    break;
                }
            }
            if let Some(rate) = self.link_bytes_per_ms {
                // At most one tick of unused capacity carries over.
                c.budget = (c.budget + rate * elapsed).min(rate * 17.0 + MAX_DATAGRAM as f64);
            }
            while let Some((_, bytes)) = c.queue.front() {
                if self.link_bytes_per_ms.is_some() && c.budget < bytes.len() as f64 {
                    break;
                }
                if self.link_bytes_per_ms.is_some() {
                    c.budget -= bytes.len() as f64;
                }
                if self.transport.send_to(c.addr, bytes).is_ok() {
                    self.stats.traffic.bytes_sent += bytes.len() as u64;
                    self.stats.traffic.packets_sent += 1;
                }
                c.queue.pop_front();
            }
        }
    }
}
