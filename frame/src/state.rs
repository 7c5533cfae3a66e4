//! Team-state frames, host → drones: the blob's state vector (each agent's
//! position and velocity first, in mm and mm/s, then the signals the host
//! derived from the team's state) split into up to [`MAX_FRAGMENTS`]
//! fragments of at most [`PER_FRAGMENT`] values.
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 0 | 1 | `0x10 \| key_id` |
//! | 1 | 2 | counter, low 16 bits, LE ([`crate::auth`]) |
//! | 3 | 1 | `index << 4 \| count` (count 1–10) |
//! | 4 | 1 | node hint: the DVG node the team is in, `0xFF` for none |
//! | 5 | 2·k | `k ≤ 10` values, `i16` LE, fixed point ([`crate::SCALE`]) |
//! | 5 + 2k | 4 | tag over `counter ‖ byte 0 ‖ bytes 3 .. 5 + 2k` |
//!
//! The fragments of one frame are signed with consecutive counters, index
//! `i` with the frame's first counter plus `i`, so the frame's sequence
//! number is `counter − index`: a fragment can be told to belong to its
//! frame without another field, and the sequence is as unforgeable as the
//! counter. Fragment `i` carries values `10·i … 10·i + 9`; every fragment
//! but the last is full.
//!
//! A drone's [`Receiver`] takes state fragments and sync packets under
//! one counter window ([`crate::auth::CounterWindow`]): each counter once,
//! so a fragment overtaken by a later one of its frame still completes it,
//! and a copy of an accepted packet is refused as a replay. Ten fragments
//! is the depth of the firmware's app-channel receive queue, so a frame
//! sent in one burst fits it.

use crate::auth::{CounterSource, CounterWindow, Key, TAG_LEN};
use crate::{from_fixed, sync, to_fixed, Kind, Reject, MTU};

/// Header bytes before the values.
pub const HEADER: usize = 5;
/// Values per fragment.
pub const PER_FRAGMENT: usize = (MTU - HEADER - TAG_LEN) / 2;
/// Most fragments in a frame: the firmware's app-channel receive queue
/// holds 10 packets (`appchannelInit` in crazyflie-firmware).
pub const MAX_FRAGMENTS: usize = 10;
/// Largest state vector a frame carries.
pub const MAX_STATE: usize = MAX_FRAGMENTS * PER_FRAGMENT;
/// "No node hint".
pub const NO_HINT: u8 = 0xFF;

/// A frame's packets, ready to send in order.
#[derive(Clone, Debug)]
pub struct Encoded {
    packets: [[u8; MTU]; MAX_FRAGMENTS],
    lens: [usize; MAX_FRAGMENTS],
    count: usize,
    /// The frame's sequence number (its first counter).
    pub seq: u32,
}

impl Encoded {
    /// The packets, each its exact length.
    pub fn packets(&self) -> impl Iterator<Item = &[u8]> {
        self.packets
            .iter()
            .zip(self.lens)
            .take(self.count)
            .map(|(p, n)| p.get(..n).unwrap_or(&[]))
    }

    pub fn count(&self) -> usize {
        self.count
    }
}

/// Why a frame could not be written.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EncodeError {
    /// More values than [`MAX_STATE`].
    TooLong,
    /// The counter is spent: change the key.
    CounterSpent,
}

/// Signs `state` with `node_hint` as one frame, taking one counter per
/// fragment from `counter`. Values saturate at ±32.767.
pub fn encode(
    key: &Key,
    counter: &mut CounterSource,
    node_hint: u8,
    state: &[f32],
) -> Result<Encoded, EncodeError> {
    if state.len() > MAX_STATE {
        return Err(EncodeError::TooLong);
    }
    let count = state.len().div_ceil(PER_FRAGMENT).max(1);
    let mut out = Encoded {
        packets: [[0u8; MTU]; MAX_FRAGMENTS],
        lens: [0; MAX_FRAGMENTS],
        count,
        seq: counter.peek(),
    };
    let first = Kind::State.byte(key.id());
    let chunks = state.chunks(PER_FRAGMENT).chain(core::iter::once(&[][..]));
    let slots = out.packets.iter_mut().zip(out.lens.iter_mut());
    for (index, ((packet, len), chunk)) in slots.zip(chunks).take(count).enumerate() {
        let c = counter.take().ok_or(EncodeError::CounterSpent)?;
        // index < count ≤ 10: both fit a nibble.
        let frag = ((index as u8) << 4) | count as u8;
        // chunk.len() ≤ PER_FRAGMENT, so n + TAG_LEN ≤ MTU.
        let n = HEADER.saturating_add(chunk.len().saturating_mul(2));
        let end = n.saturating_add(TAG_LEN);
        let (head, rest) = packet.split_at_mut(HEADER);
        let [c0, c1, ..] = c.to_le_bytes();
        head.copy_from_slice(&[first, c0, c1, frag, node_hint]);
        for (slot, &v) in rest.chunks_exact_mut(2).zip(chunk) {
            slot.copy_from_slice(&to_fixed(v).to_le_bytes());
        }
        let signed = packet.get(3..n).unwrap_or(&[]);
        let tag = key.tag(c, &[&[first], signed]);
        if let Some(t) = packet.get_mut(n..end) {
            t.copy_from_slice(&tag);
        }
        *len = end;
    }
    Ok(out)
}

/// A complete frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame<'a> {
    /// Its sequence number (its first fragment's counter).
    pub seq: u32,
    pub node_hint: Option<u8>,
    pub state: &'a [f32],
}

/// What a packet did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Received<'a> {
    /// A fragment was taken; its frame is not complete.
    Partial,
    /// A sync moved the counter to this value.
    Synced(u32),
    /// A fragment completed this frame.
    Frame(Frame<'a>),
}

/// The drone's side: checks every packet's tag and counter and collects
/// the fragments of the newest frame.
#[derive(Clone, Debug)]
pub struct Receiver {
    key: Key,
    window: CounterWindow,
    state_dim: usize,
    seq: Option<u32>,
    count: u8,
    received: u16,
    hint: u8,
    values: [f32; MAX_STATE],
    /// The last completed frame's sequence number: its late fragments and
    /// older frames' are stale.
    done: Option<u32>,
}

impl Receiver {
    /// A receiver of `state_dim` values (at most [`MAX_STATE`]) under
    /// `key`, which has accepted nothing yet.
    pub fn new(key: Key, state_dim: usize) -> Self {
        Receiver {
            key,
            window: CounterWindow::new(),
            state_dim: state_dim.min(MAX_STATE),
            seq: None,
            count: 0,
            received: 0,
            hint: NO_HINT,
            values: [0.0; MAX_STATE],
            done: None,
        }
    }

    /// The last counter accepted (0 before any).
    pub fn last_counter(&self) -> u32 {
        self.window.last()
    }

    /// Takes one packet; refuses anything malformed, unauthentic or not
    /// newer than what was accepted, and changes nothing then.
    pub fn push(&mut self, packet: &[u8]) -> Result<Received<'_>, Reject> {
        if packet.len() > MTU {
            return Err(Reject::TooLong);
        }
        let Some(&first) = packet.first() else {
            return Err(Reject::TooShort);
        };
        match Kind::of(first) {
            Some((_, id)) if id != self.key.id() => Err(Reject::KeyId),
            Some((Kind::Sync, _)) => {
                sync::accept(&self.key, &mut self.window, packet).map(Received::Synced)
            }
            Some((Kind::State, _)) => self.fragment(packet),
            _ => Err(Reject::Kind),
        }
    }

    fn fragment(&mut self, packet: &[u8]) -> Result<Received<'_>, Reject> {
        if packet.len() < HEADER + TAG_LEN {
            return Err(Reject::TooShort);
        }
        let (signed, tag) = packet.split_at(packet.len().saturating_sub(TAG_LEN));
        let &[first, c0, c1, frag, hint, ref body @ ..] = signed else {
            return Err(Reject::TooShort);
        };
        if body.len() % 2 != 0 {
            return Err(Reject::BadFragment);
        }
        let (index, count) = (frag >> 4, frag & 0x0F);
        if count == 0 || index >= count || usize::from(count) > MAX_FRAGMENTS {
            return Err(Reject::BadFragment);
        }
        let start = usize::from(index) * PER_FRAGMENT;
        let n = body.len() / 2;
        let expected = if index.saturating_add(1) == count {
            self.state_dim.checked_sub(start)
        } else {
            Some(PER_FRAGMENT)
        };
        if expected != Some(n) {
            return Err(Reject::Shape);
        }
        let c = self
            .window
            .reconstruct(u16::from_le_bytes([c0, c1]))
            .ok_or(Reject::Replay)?;
        let seq = c.checked_sub(u32::from(index)).ok_or(Reject::Tag)?;
        if !self
            .key
            .verify(c, &[&[first], signed.get(3..).unwrap_or(&[])], tag)
        {
            return Err(Reject::Tag);
        }
        if !self.window.fresh(c) {
            return Err(Reject::Replay);
        }
        if self.done.is_some_and(|d| seq <= d) {
            return Err(Reject::Stale);
        }
        match self.seq {
            Some(cur) if cur == seq && count != self.count => return Err(Reject::BadFragment),
            Some(cur) if cur > seq => return Err(Reject::Stale),
            Some(cur) if cur == seq => {}
            _ => {
                self.seq = Some(seq);
                self.count = count;
                self.received = 0;
                self.hint = NO_HINT;
            }
        }
        self.window.accept(c);
        let values = self
            .values
            .get_mut(start..start.saturating_add(n))
            .ok_or(Reject::Shape)?;
        for (slot, v) in values.iter_mut().zip(body.chunks_exact(2)) {
            if let &[lo, hi] = v {
                *slot = from_fixed(i16::from_le_bytes([lo, hi]));
            }
        }
        if hint != NO_HINT {
            self.hint = hint;
        }
        self.received |= 1u16 << index;
        if self.received.count_ones() < u32::from(count) {
            return Ok(Received::Partial);
        }
        self.seq = None;
        self.done = Some(seq);
        Ok(Received::Frame(Frame {
            seq,
            node_hint: (self.hint != NO_HINT).then_some(self.hint),
            state: self.values.get(..self.state_dim).unwrap_or(&[]),
        }))
    }
}
