//! A deterministic simulated radio between the host and the team's
//! drones: every fault a real Crazyradio link has, from a seed, so a test
//! that fails once fails every time.
//!
//! Downlink (host → drones, broadcast, no acks): each packet takes
//! `1000 / packets_per_s` ms of the radio's air time (packets queue on
//! the host behind it), then, per drone and independently: lost with
//! probability `loss`, or arrives `latency_ms + U(0, jitter_ms)` later
//! (so jitter reorders), and with probability `duplicate` a second copy
//! arrives up to `jitter_ms + 1` ms after the first. During an outage
//! nothing passes either way. On the drone a packet first enters the
//! radio queue (5 slots; full → dropped, as the nRF's), which syslink
//! drains at 3 packets a millisecond into the app-channel queue (10
//! slots; full → dropped and the overflow flag raised, as
//! `appchannelHasOverflowOccurred` reports).
//!
//! Uplink (drone → host, the reports): the same loss, latency and
//! outages; the real link acknowledges and retries these, which is not
//! modelled (a lost report is only a missing health record).

use std::collections::VecDeque;

use dvg_sim::rng::SplitMix64;

use super::{LinkError, Transport};

/// The nRF51's receive queue on the drone.
pub const RADIO_QUEUE: usize = 5;
/// The firmware's app-channel receive queue (`appchannelInit`).
pub const APP_QUEUE: usize = 10;
/// Packets syslink moves from the radio to the app queue per ms.
pub const SYSLINK_PER_MS: usize = 3;

/// The packet budget this simulation gives one Crazyradio: one no-ack
/// packet per millisecond. An assumption, not a measurement (no dongle
/// here): each packet is one USB transfer to the dongle, and Bitcraze
/// quotes about a thousand packets a second for the Crazyradio PA.
pub const CRAZYRADIO_PACKETS_PER_S: u32 = 1000;

/// What goes wrong on the radio.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Faults {
    /// Chance a packet is lost, per packet and drone.
    pub loss: f64,
    pub latency_ms: u64,
    /// Extra latency drawn uniformly from 0 ..= this, per packet.
    pub jitter_ms: u64,
    /// Chance a packet arrives twice.
    pub duplicate: f64,
    /// `[start, end)` ms during which nothing passes.
    pub outages: Vec<(u64, u64)>,
    /// The radio's packet budget per second (0: unlimited, no air time).
    pub packets_per_s: u32,
    pub seed: u64,
}

impl Faults {
    /// A perfect radio: no loss, no latency, one packet per millisecond
    /// of air time ([`CRAZYRADIO_PACKETS_PER_S`]; a real radio cannot put
    /// a whole frame in the air at once, and the drone's 5-slot radio
    /// queue would not take it).
    pub fn none(seed: u64) -> Faults {
        Faults {
            loss: 0.0,
            latency_ms: 0,
            jitter_ms: 0,
            duplicate: 0.0,
            outages: Vec::new(),
            packets_per_s: CRAZYRADIO_PACKETS_PER_S,
            seed,
        }
    }

    fn out(&self, t: u64) -> bool {
        self.outages.iter().any(|&(a, b)| (a..b).contains(&t))
    }
}

/// What the radio did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct RadioStats {
    /// Packets the host broadcast.
    pub sent: u64,
    /// Copies lost in the air (loss or outage), over all drones.
    pub lost: u64,
    pub duplicated: u64,
    /// Dropped because the drone's radio queue was full.
    pub radio_queue_drops: u64,
    /// Dropped because the app-channel queue was full.
    pub app_queue_drops: u64,
    pub reports_sent: u64,
    pub reports_lost: u64,
}

impl RadioStats {
    /// Adds another run's counts.
    pub fn add(&mut self, o: &RadioStats) {
        self.sent += o.sent;
        self.lost += o.lost;
        self.duplicated += o.duplicated;
        self.radio_queue_drops += o.radio_queue_drops;
        self.app_queue_drops += o.app_queue_drops;
        self.reports_sent += o.reports_sent;
        self.reports_lost += o.reports_lost;
    }
}

#[derive(Debug, Default)]
struct Drone {
    /// (arrival ms, order, packet), kept sorted.
    air: Vec<(u64, u64, Vec<u8>)>,
    radio: VecDeque<Vec<u8>>,
    app: VecDeque<Vec<u8>>,
    overflow: bool,
}

/// The radio and every drone's receive queues.
#[derive(Debug)]
pub struct SimRadio {
    faults: Faults,
    rng: SplitMix64,
    drones: Vec<Drone>,
    /// (arrival ms, agent, report), in sending order.
    uplink: Vec<(u64, u8, Vec<u8>)>,
    /// When the radio's air is next free, ms.
    free_at: f64,
    order: u64,
    pub stats: RadioStats,
}

impl SimRadio {
    pub fn new(faults: Faults, drones: usize) -> SimRadio {
        SimRadio {
            rng: SplitMix64(faults.seed ^ 0x5157_5241_4449_4f21),
            faults,
            drones: (0..drones).map(|_| Drone::default()).collect(),
            uplink: Vec::new(),
            free_at: 0.0,
            order: 0,
            stats: RadioStats::default(),
        }
    }

    fn chance(&mut self) -> f64 {
        (self.rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn jitter(&mut self) -> u64 {
        match self.faults.jitter_ms {
            0 => 0,
            j => self.rng.next_u64() % (j + 1),
        }
    }

    /// Moves what has arrived at drone `d` by `now_ms` into its queues.
    pub fn advance(&mut self, d: usize, now_ms: u64) {
        let Some(drone) = self.drones.get_mut(d) else {
            return;
        };
        let arrived = drone.air.iter().take_while(|p| p.0 <= now_ms).count();
        for (_, _, p) in drone.air.drain(..arrived) {
            if drone.radio.len() < RADIO_QUEUE {
                drone.radio.push_back(p);
            } else {
                self.stats.radio_queue_drops += 1;
            }
        }
        for _ in 0..SYSLINK_PER_MS {
            let Some(p) = drone.radio.pop_front() else {
                break;
            };
            if drone.app.len() < APP_QUEUE {
                drone.app.push_back(p);
            } else {
                drone.overflow = true;
                self.stats.app_queue_drops += 1;
            }
        }
    }

    /// The next packet in drone `d`'s app-channel queue.
    pub fn pop(&mut self, d: usize) -> Option<Vec<u8>> {
        self.drones.get_mut(d)?.app.pop_front()
    }

    /// Whether drone `d`'s app queue overflowed since the last call.
    pub fn take_overflow(&mut self, d: usize) -> bool {
        self.drones
            .get_mut(d)
            .is_some_and(|x| std::mem::take(&mut x.overflow))
    }

    /// Drone `agent` sends `packet` to the host at `now_ms`.
    pub fn uplink(&mut self, agent: u8, now_ms: u64, packet: &[u8]) {
        self.stats.reports_sent += 1;
        if self.faults.out(now_ms) || self.chance() < self.faults.loss {
            self.stats.reports_lost += 1;
            return;
        }
        let at = now_ms + self.faults.latency_ms + self.jitter();
        self.uplink.push((at, agent, packet.to_vec()));
    }
}

impl Transport for SimRadio {
    fn broadcast(&mut self, now_ms: u64, packet: &[u8]) -> Result<(), LinkError> {
        self.stats.sent += 1;
        let send = self.free_at.max(now_ms as f64);
        if self.faults.packets_per_s > 0 {
            self.free_at = send + 1000.0 / f64::from(self.faults.packets_per_s);
        }
        let t = send.floor() as u64;
        for d in 0..self.drones.len() {
            if self.faults.out(t) || self.chance() < self.faults.loss {
                self.stats.lost += 1;
                continue;
            }
            let mut arrivals = vec![t + self.faults.latency_ms + self.jitter()];
            if self.chance() < self.faults.duplicate {
                self.stats.duplicated += 1;
                let later = arrivals[0] + 1 + self.jitter();
                arrivals.push(later);
            }
            for at in arrivals {
                self.order += 1;
                let air = &mut self.drones[d].air;
                let i = air.partition_point(|p| (p.0, p.1) <= (at, self.order));
                air.insert(i, (at, self.order, packet.to_vec()));
            }
        }
        Ok(())
    }

    fn receive(&mut self, now_ms: u64) -> Result<Vec<(u8, Vec<u8>)>, LinkError> {
        let (now, later): (Vec<_>, Vec<_>) = std::mem::take(&mut self.uplink)
            .into_iter()
            .partition(|p| p.0 <= now_ms);
        self.uplink = later;
        Ok(now.into_iter().map(|(_, a, p)| (a, p)).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn deliveries(faults: Faults, packets: u64) -> (Vec<Vec<u8>>, RadioStats) {
        let mut r = SimRadio::new(faults, 1);
        let mut got = Vec::new();
        for t in 0..packets + 200 {
            if t < packets {
                r.broadcast(t, &[t as u8, (t >> 8) as u8]).unwrap();
            }
            r.advance(0, t);
            while let Some(p) = r.pop(0) {
                got.push(p);
            }
        }
        (got, r.stats)
    }

    #[test]
    fn a_perfect_radio_delivers_everything_in_order() {
        let (got, s) = deliveries(
            Faults {
                packets_per_s: 0,
                ..Faults::none(1)
            },
            1000,
        );
        let sent: Vec<Vec<u8>> = (0..1000u64)
            .map(|t| vec![t as u8, (t >> 8) as u8])
            .collect();
        assert_eq!(got, sent);
        assert_eq!(
            (s.lost, s.duplicated, s.radio_queue_drops, s.app_queue_drops),
            (0, 0, 0, 0)
        );
    }

    #[test]
    fn loss_duplicates_jitter_and_outages_happen_at_their_rates() {
        let f = Faults {
            loss: 0.3,
            latency_ms: 5,
            jitter_ms: 4,
            duplicate: 0.1,
            outages: vec![(2000, 2200)],
            packets_per_s: 0,
            seed: 7,
        };
        let (got, s) = deliveries(f.clone(), 10_000);
        // 200 in the outage, 30 % of the rest.
        let lost = s.lost as f64;
        assert!((lost - (200.0 + 0.3 * 9800.0)).abs() < 150.0, "{lost}");
        let dup = s.duplicated as f64 / (10_000.0 - lost);
        assert!((dup - 0.1).abs() < 0.02, "{dup}");
        let reordered = got
            .windows(2)
            .filter(|w| (w[0][1], w[0][0]) > (w[1][1], w[1][0]))
            .count();
        assert!(reordered > 100, "jitter reorders: {reordered}");
        assert!(got.iter().all(|p| {
            let t = u64::from(p[0]) | u64::from(p[1]) << 8;
            !(2000..2200).contains(&t)
        }));
        // Deterministic from the seed.
        assert_eq!(deliveries(f, 10_000).0, got);
    }

    #[test]
    fn a_burst_overflows_the_drones_queues_and_a_budget_spaces_it() {
        // 40 packets at once: 5 enter the radio queue.
        let mut r = SimRadio::new(
            Faults {
                packets_per_s: 0,
                ..Faults::none(1)
            },
            1,
        );
        for _ in 0..40 {
            r.broadcast(0, &[1]).unwrap();
        }
        r.advance(0, 0);
        assert_eq!(r.stats.radio_queue_drops, 35);
        // 1000 packets/s: one per ms, nothing dropped.
        let mut f = Faults::none(1);
        f.packets_per_s = 1000;
        let (got, s) = deliveries(f, 0);
        assert!(got.is_empty());
        let mut r = SimRadio::new(
            Faults {
                packets_per_s: 1000,
                ..Faults::none(1)
            },
            1,
        );
        for _ in 0..40 {
            r.broadcast(0, &[1]).unwrap();
        }
        let mut n = 0;
        for t in 0..60 {
            r.advance(0, t);
            while r.pop(0).is_some() {
                n += 1;
            }
        }
        assert_eq!((n, r.stats.radio_queue_drops, s.sent), (40, 0, 0));
    }
}
