//! The sync packet, host → drones: the frame counter's full 32 bits.
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 0 | 1 | `0x20 \| key_id` |
//! | 1 | 4 | counter, `u32` LE (this packet's own) |
//! | 5 | 4 | tag over `counter ‖ byte 0` |
//!
//! host-link sends one before the first frame and then every half second,
//! so a drone whose reader fell more than 65 535 counters behind (it
//! booted after the host started, or the link was out for minutes) is
//! back in step within half a second. A replayed sync carries an old
//! counter and is refused like any other.

use crate::auth::{CounterSource, CounterWindow, Key, TAG_LEN};
use crate::{Kind, Reject};

/// Bytes of a sync packet.
pub const LEN: usize = 5 + TAG_LEN;

/// Writes a sync packet with the next counter of `counter`; `None` when
/// the counter is spent.
pub fn encode(key: &Key, counter: &mut CounterSource) -> Option<[u8; LEN]> {
    let c = counter.take()?;
    let mut p = [0u8; LEN];
    let first = Kind::Sync.byte(key.id());
    let tag = key.tag(c, &[&[first]]);
    let (head, rest) = p.split_at_mut(1);
    let (ctr, tail) = rest.split_at_mut(4);
    head.copy_from_slice(&[first]);
    ctr.copy_from_slice(&c.to_le_bytes());
    tail.copy_from_slice(&tag);
    Some(p)
}

/// Checks a sync packet and moves `window` to its counter; returns it.
pub fn accept(key: &Key, window: &mut CounterWindow, packet: &[u8]) -> Result<u32, Reject> {
    if packet.len() < LEN {
        return Err(Reject::TooShort);
    }
    let &[first, c0, c1, c2, c3, ref tag @ ..] = packet else {
        return Err(Reject::TooShort);
    };
    if tag.len() != TAG_LEN {
        return Err(Reject::TooLong);
    }
    match Kind::of(first) {
        Some((Kind::Sync, id)) if id == key.id() => {}
        Some((Kind::Sync, _)) => return Err(Reject::KeyId),
        _ => return Err(Reject::Kind),
    }
    let c = u32::from_le_bytes([c0, c1, c2, c3]);
    if !window.fresh(c) {
        return Err(Reject::Replay);
    }
    if !key.verify(c, &[&[first]], tag) {
        return Err(Reject::Tag);
    }
    window.accept(c);
    Ok(c)
}
