//! Golden packets of docs/protocol.md: inputs here, bytes laid out and
//! signed by `frame/golden/make_golden.py` with Python's `cryptography`
//! (an AES-CMAC independent of the `aes`/`cmac` crates). This crate's
//! tests encode the inputs and must produce these bytes; the Crazyflie
//! app's tests feed these bytes to the app and must fly the state they
//! carry, so host and drone are checked against the same outside answer.

include!("golden_vectors.rs");

/// The team key of the vectors (bytes 0, 1, …, 15) and its id.
pub const KEY: [u8; 16] = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15];
pub const KEY_ID: u8 = 3;
/// The state of [`STATE_0`] and [`STATE_1`], node hint 7, signed from
/// counter `0x1_FFFE` (so the second fragment's counter has low bits
/// `0xFFFF` and the sync's, `0x2_0000`, wraps them).
pub const STATE: [f32; 12] = [
    1.5, -0.25, 0.0, 2.0, 0.001, -32.768, 40.0, 0.0005, -0.0005, 1.23456, 0.1, -7.0,
];
/// What the drone reads back: the state in fixed point (40.0 saturates,
/// ±0.0005 rounds away from zero).
pub const STATE_READ: [f32; 12] = [
    1.5, -0.25, 0.0, 2.0, 0.001, -32.768, 32.767, 0.001, -0.001, 1.235, 0.1, -7.0,
];
pub const HINT: u8 = 7;
pub const FIRST_COUNTER: u32 = 0x0001_FFFE;
/// [`SYNC_START`]'s counter, just before the state's: a fresh drone
/// (counter 0, more than 65 535 behind) takes the state after it.
pub const SYNC_START_COUNTER: u32 = FIRST_COUNTER - 1;
/// [`SYNC`]'s counter.
pub const SYNC_COUNTER: u32 = 0x0002_0000;
/// [`REPORT`]: agent 1 at (1.234, −0.5, 0.45) m moving (0.3, −0.3, 0)
/// m/s, base stations 0 and 1 seen, flying, no faults, node 2, answering
/// the frame of sequence `0x1_FFFE` with counter `0x1_FFFF`.
pub fn report() -> crate::report::Report {
    crate::report::Report {
        agent: 1,
        position: [1.234, -0.5, 0.45],
        velocity: [0.3, -0.3, 0.0],
        lighthouse: 0b11,
        phase: 1,
        flags: 0,
        node: 2,
        frame_seq: 0xFFFE,
    }
}
pub const REPORT_COUNTER: u32 = 0x0001_FFFF;
