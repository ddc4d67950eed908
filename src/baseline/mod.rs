//! The thesis's client/server model (AnoRaSi, `../shared/seed/DIGEST.md` sections 1, 2, 7 and
//! 8) on the same [`sim`](crate::sim) and [`transport`](crate::transport) as lockstep, kept only
//! to measure the trade-off (`lockrace bench tradeoff`, `docs/tradeoff.md`).
//!
//! The host simulates alone; clients send their controls each tick; the host streams every
//! car's and movable prop's pose each tick in a compact binary encoding ([`wire`]); clients
//! buffer the stream and draw 80 ms in the past with linear interpolation; the host drops pose
//! updates that waited over 200 ms. Two differences from the seed, both in its favour: datagrams
//! instead of TCP (a lost update is simply superseded, no head-of-line blocking), and no text
//! format. The lobby is not modelled: slots are agreed before the race.
//!
//! May import: sim, assets, transport, glam, thiserror. Never net (it is the other model), peer or client.

pub mod client;
pub mod host;
pub mod wire;

use crate::sim::time::TICK_HZ;

/// Milliseconds from the race start to the moment tick `tick` is due on a 60 Hz clock.
pub fn tick_ms(tick: u32) -> u64 {
    tick as u64 * 1000 / TICK_HZ as u64
}

/// Datagram and byte counters of one station.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct TrafficStats {
    /// Payload bytes sent (add 28 per datagram for IPv4 and UDP headers).
    pub bytes_sent: u64,
    /// Payload bytes received.
    pub bytes_received: u64,
    /// Datagrams sent.
    pub packets_sent: u64,
    /// Datagrams received and accepted.
    pub packets_received: u64,
    /// Datagrams dropped as malformed or from an unknown sender.
    pub rejected: u64,
}

#[cfg(test)]
mod tests {
    use super::client::{CsClient, INTERP_DELAY_MS};
    use super::host::CsHost;
    use crate::assets::Assets;
    use crate::sim::input::PlayerInput;
    use crate::sim::Driver;
    use crate::transport::memory::{Faults, MemoryNet};
    use crate::transport::Transport;

    fn race(faults: Faults, link_kbps: Option<u32>, ms: u64) -> (CsHost<impl Transport>, CsClient<impl Transport>) {
        let assets = Assets::embedded().unwrap();
        let setup = assets
            .setup("arena", &[("coupe", Driver::Human), ("hatch", Driver::Human)], 1)
            .unwrap();
        let net = MemoryNet::new(3, faults);
        let (h, c) = (net.endpoint(1), net.endpoint(2));
        let (host_addr, client_addr) = (h.local_addr(), c.local_addr());
        let mut host = CsHost::new(h, &setup, 0, &[(client_addr, 1)])
            .unwrap()
            .with_link_kbps(link_kbps);
        let mut client = CsClient::new(c, host_addr, 1);
        let throttle = PlayerInput {
            throttle: 255,
            ..PlayerInput::default()
        };
        for now in 0..ms {
            net.set_time(now);
            host.pump(now);
            client.pump(now, |_| throttle);
            if now % 17 == 0 {
                client.draw(now);
            }
        }
        (host, client)
    }

    #[test]
    fn the_client_drives_the_hosts_car_and_sees_it_late() {
        let (host, client) = race(
            Faults {
                latency_ms: 5,
                ..Faults::default()
            },
            None,
            3000,
        );
        let car = host.sim.car_view(1).unwrap();
        assert!(car.speed > 3.0, "the client's throttle reached the host: {car:?}");
        let s = client.stats();
        assert!(s.frames > 100 && s.starved_frames == 0, "{s:?}");
        // Two 5 ms trips and the 80 ms buffer, less the tick in which the newer sample already
        // has weight in the interpolation.
        let min = *s.input_latency_ms.iter().min().unwrap() as f64;
        assert!(min >= INTERP_DELAY_MS + 10.0 - crate::sim::time::TICK_MS, "{min}");
        let mean = s.input_latency_ms.iter().sum::<u32>() as f64 / s.input_latency_ms.len() as f64;
        assert!(mean >= INTERP_DELAY_MS + 5.0, "{mean}");
        assert_eq!(host.stats().stale_dropped, 0);
    }

    #[test]
    fn a_congested_link_drops_updates_older_than_200_ms() {
        // 2 cars + props need about 9 kB/s; 40 kbit/s (5 kB/s) cannot carry them.
        let (host, client) = race(Faults::default(), Some(40), 3000);
        assert!(host.stats().stale_dropped > 30, "{:?}", host.stats());
        assert!(client.stats().traffic.packets_received > 30, "{:?}", client.stats());
    }
}
