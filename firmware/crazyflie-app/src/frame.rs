//! Team-state frames on the app channel (CRTP port 13, channel 2), as in
//! docs/protocol.md: a state vector of up to 130 numbers split into
//! fragments of at most 13 values (30-byte CRTP payloads), reassembled
//! here. A frame has at most 10 fragments, the depth of the firmware's
//! app-channel receive queue, so a whole frame sent in one burst fits it. Packets are untrusted: anything malformed, stale or duplicated is
//! dropped, nothing panics.

/// Largest CRTP payload.
pub const MTU: usize = 30;
/// Header bytes: seq u16, fragment (index << 4 | count), node hint.
pub const HEADER: usize = 4;
/// Values per fragment.
pub const PER_FRAGMENT: usize = (MTU - HEADER) / 2;
/// Most fragments in a frame: the firmware's app-channel receive queue
/// holds 10 packets (`appchannelInit` in crazyflie-firmware).
pub const MAX_FRAGMENTS: usize = 10;
/// Largest state vector a frame can carry.
pub const MAX_STATE: usize = MAX_FRAGMENTS * PER_FRAGMENT;
/// Fixed point: a value `v` travels as `round(v · 1000)` in an `i16`.
pub const SCALE: f32 = 1000.0;
/// "No node hint".
pub const NO_HINT: u8 = 0xFF;

/// Why a packet was dropped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Drop {
    TooShort,
    TooLong,
    /// Fragment count 0 or above [`MAX_FRAGMENTS`], index ≥ count, or an
    /// odd value byte.
    BadFragment,
    /// A fragment of an older frame than the one being assembled.
    Stale,
    Duplicate,
    /// The fragment's values do not fit the state vector.
    Shape,
}

/// A complete frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame<'a> {
    pub seq: u16,
    pub node_hint: Option<u8>,
    pub state: &'a [f32],
}

/// Collects the fragments of the newest frame.
#[derive(Clone, Debug)]
pub struct Reassembly {
    state_dim: usize,
    seq: Option<u16>,
    count: u8,
    received: u16,
    hint: u8,
    values: [f32; MAX_STATE],
    /// The last completed frame's seq, to drop its late duplicates.
    done: Option<u16>,
}

/// `a` is newer than `b` in 16-bit wrapping order.
fn newer(a: u16, b: u16) -> bool {
    let d = a.wrapping_sub(b);
    d != 0 && d < 0x8000
}

impl Reassembly {
    pub fn new(state_dim: usize) -> Self {
        Reassembly {
            state_dim: state_dim.min(MAX_STATE),
            seq: None,
            count: 0,
            received: 0,
            hint: NO_HINT,
            values: [0.0; MAX_STATE],
            done: None,
        }
    }

    /// Adds a packet; returns the frame when it completes one.
    pub fn push(&mut self, packet: &[u8]) -> Result<Option<Frame<'_>>, Drop> {
        if packet.len() < HEADER {
            return Err(Drop::TooShort);
        }
        if packet.len() > MTU {
            return Err(Drop::TooLong);
        }
        let (head, body) = packet.split_at(HEADER);
        let [s0, s1, frag, hint] = [head[0], head[1], head[2], head[3]];
        if body.len() % 2 != 0 {
            return Err(Drop::BadFragment);
        }
        let seq = u16::from_le_bytes([s0, s1]);
        let (index, count) = (frag >> 4, frag & 0x0F);
        if count == 0 || index >= count || usize::from(count) > MAX_FRAGMENTS {
            return Err(Drop::BadFragment);
        }
        if self.done.is_some_and(|d| !newer(seq, d)) {
            return Err(Drop::Stale);
        }
        match self.seq {
            Some(cur) if cur == seq => {
                if count != self.count {
                    return Err(Drop::BadFragment);
                }
            }
            Some(cur) if !newer(seq, cur) => return Err(Drop::Stale),
            _ => {
                self.seq = Some(seq);
                self.count = count;
                self.received = 0;
                self.hint = NO_HINT;
            }
        }
        let bit = 1u16 << index;
        if self.received & bit != 0 {
            return Err(Drop::Duplicate);
        }
        let start = usize::from(index) * PER_FRAGMENT;
        let n = body.len() / 2;
        let last = usize::from(count) - 1;
        let expected = if usize::from(index) == last {
            self.state_dim.checked_sub(start)
        } else {
            Some(PER_FRAGMENT)
        };
        if expected != Some(n) || start + n > self.state_dim {
            return Err(Drop::Shape);
        }
        for (slot, v) in self.values[start..start + n]
            .iter_mut()
            .zip(body.chunks_exact(2))
        {
            *slot = f32::from(i16::from_le_bytes([v[0], v[1]])) / SCALE;
        }
        if hint != NO_HINT {
            self.hint = hint;
        }
        self.received |= bit;
        if self.received.count_ones() == u32::from(count) {
            self.done = Some(seq);
            self.seq = None;
            return Ok(Some(Frame {
                seq,
                node_hint: (self.hint != NO_HINT).then_some(self.hint),
                state: &self.values[..self.state_dim],
            }));
        }
        Ok(None)
    }
}

/// Encodes a state vector into packets (the host side of the protocol;
/// here for tests and simulations). Values saturate at ±32.767; a state
/// longer than [`MAX_STATE`] is cut to it.
pub fn encode(
    seq: u16,
    node_hint: u8,
    state: &[f32],
    out: &mut [[u8; MTU]; MAX_FRAGMENTS],
) -> usize {
    let count = state.len().div_ceil(PER_FRAGMENT).clamp(1, MAX_FRAGMENTS);
    for (k, packet) in out.iter_mut().enumerate().take(count) {
        packet.fill(0);
        packet[..2].copy_from_slice(&seq.to_le_bytes());
        packet[2] = ((k as u8) << 4) | count as u8;
        packet[3] = node_hint;
        let chunk = state.iter().skip(k * PER_FRAGMENT).take(PER_FRAGMENT);
        for (i, &v) in chunk.enumerate() {
            let q = libm::roundf(v * SCALE).clamp(-32768.0, 32767.0) as i16;
            packet[HEADER + 2 * i..HEADER + 2 * i + 2].copy_from_slice(&q.to_le_bytes());
        }
    }
    count
}

/// The length of packet `k` of an encoded state of `dim` values.
pub fn packet_len(dim: usize, k: usize) -> usize {
    HEADER + 2 * dim.saturating_sub(k * PER_FRAGMENT).min(PER_FRAGMENT)
}
