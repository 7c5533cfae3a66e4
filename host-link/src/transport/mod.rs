//! How packets reach the drones and come back. One trait, three radios:
//!
//! - [`sim::SimRadio`]: a deterministic simulated radio with the faults a
//!   real one has (loss, latency and jitter, duplicates, reordering,
//!   outages, a per-radio packet budget, no acks on broadcast) and the
//!   drone's queues (5-slot radio queue, 10-slot app-channel queue);
//! - [`udp::UdpCrtp`]: CRTP over UDP in the format of cflib's udp driver,
//!   so the Python `cflib` package can talk to simulated drones;
//! - [`crazyradio::Crazyradio`]: the real thing, through `crazyflie-link`
//!   (one connection per drone) and `crazyradio`'s no-ack broadcast.
//!
//! Times are the host's milliseconds since the stream started.

pub mod crazyradio;
pub mod sim;
pub mod udp;

/// Why a transport failed.
#[derive(Debug, thiserror::Error)]
pub enum LinkError {
    #[error("no Crazyradio found: plug one in (`lsusb` lists it as 1915:7777) or run `host-link sim` to fly the team in simulation")]
    NoDongle,
    #[error("cannot use USB ({0}): no Crazyradio can be reached from here; run `host-link sim` to fly the team in simulation")]
    NoUsb(String),
    #[error("radio: {0}")]
    Radio(String),
    #[error("udp: {0}")]
    Udp(#[from] std::io::Error),
}

/// The host's end of a radio.
pub trait Transport {
    /// Sends `packet` (an app-channel payload, ≤ 30 bytes) to every drone,
    /// without acknowledgement.
    fn broadcast(&mut self, now_ms: u64, packet: &[u8]) -> Result<(), LinkError>;
    /// The drones' packets that arrived by `now_ms`: (agent index, payload).
    fn receive(&mut self, now_ms: u64) -> Result<Vec<(u8, Vec<u8>)>, LinkError>;
}
