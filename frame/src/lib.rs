//! dvg-frame: every packet that crosses the radio between host-link and
//! the drones, written and read by this one `no_std` crate (no allocation,
//! no panics on any input: the crate denies unwrap, indexing and unchecked
//! arithmetic), so the host and the Crazyflie app cannot disagree on a
//! byte. The layout is docs/protocol.md.
//!
//! - [`auth`]: the team key, the 4-byte AES-128-CMAC tag and the LoRaWAN
//!   style frame counter (32 bits, its low 16 on air, the rest
//!   reconstructed; a counter not above the last accepted is refused);
//! - [`state`]: the team state, host → drones, as fragments of one frame,
//!   and the drone's reassembly;
//! - [`sync`]: the counter's full value, host → drones, so a drone that
//!   booted late (or missed more than 65 535 packets) catches up;
//! - [`report`]: the drone's own estimate and health, drone → host;
//! - [`golden`]: fixed packets, checked by this crate's tests and by the
//!   app's, whose tags an independent CMAC implementation computed.
//!
//! Every packet starts with one byte `kind << 4 | key_id` and ends with
//! the tag; [`Kind`] tells the three apart.
#![no_std]

pub mod auth;
pub mod golden;
pub mod report;
pub mod state;
pub mod sync;

pub use auth::{CounterWindow, Key, KEY_LEN, TAG_LEN};

/// Largest CRTP payload the firmware carries (`APPCHANNEL_MTU`, 30 bytes;
/// crazyflie-lib-rs allows 31, the firmware's app channel 30).
pub const MTU: usize = 30;

/// CRTP port and channel of every dvg packet: the app channel.
pub const CRTP_PORT: u8 = 13;
pub const CRTP_CHANNEL: u8 = 2;

/// What a packet is (the high nibble of its first byte).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    /// A fragment of a team-state frame, host → drones.
    State = 1,
    /// The full frame counter, host → drones.
    Sync = 2,
    /// A drone's report, drone → host.
    Report = 3,
}

impl Kind {
    /// The kind and key id of a packet's first byte.
    pub fn of(first: u8) -> Option<(Kind, u8)> {
        let kind = match first >> 4 {
            1 => Kind::State,
            2 => Kind::Sync,
            3 => Kind::Report,
            _ => return None,
        };
        Some((kind, first & 0x0F))
    }

    /// The first byte of a packet of this kind under key `key_id` (its low
    /// four bits).
    pub fn byte(self, key_id: u8) -> u8 {
        ((self as u8) << 4) | (key_id & 0x0F)
    }
}

/// Why a packet was refused. Every refusal is counted by its reader;
/// nothing panics.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reject {
    /// Shorter than its kind's header and tag.
    TooShort,
    /// Longer than [`MTU`].
    TooLong,
    /// An unknown kind, or a kind this reader does not take.
    Kind,
    /// Signed with another key id than the reader's.
    KeyId,
    /// The tag does not verify: a wrong key, a forged or corrupted packet,
    /// or a replay (a replayed counter reconstructs to another value).
    Tag,
    /// The counter is not above the last accepted one.
    Replay,
    /// Fragment count 0 or above the most, index ≥ count, or an odd value
    /// byte.
    BadFragment,
    /// A fragment of an older frame than the one being assembled.
    Stale,
    /// The fragment's values do not fit the state vector.
    Shape,
}

/// Fixed point on air: a value `v` (metres, m/s, robustness in metres)
/// travels as `round(v · 1000)` in an `i16` (mm, mm/s), saturating at
/// ±32.767.
pub const SCALE: f32 = 1000.0;

/// `v` in fixed point ([`SCALE`]), saturating; NaN goes as 0.
pub fn to_fixed(v: f32) -> i16 {
    if v.is_nan() {
        return 0;
    }
    // The clamp makes the cast exact.
    libm::roundf(v * SCALE).clamp(-32768.0, 32767.0) as i16
}

/// A fixed-point value back in units.
pub fn from_fixed(q: i16) -> f32 {
    f32::from(q) / SCALE
}
