//! Authentication, as LoRaWAN does it for short radio frames: CRTP has
//! none, so anyone with a Crazyradio could steer the team.
//!
//! - **Tag**: the first 4 bytes of AES-128-CMAC (RFC 4493, the `aes` and
//!   `cmac` crates) over `counter (u32 LE) ‖ packet without its on-air
//!   counter and without its tag`. The first byte (kind and key id) is in
//!   it, so a state fragment cannot pass as a report, nor one key's packet
//!   as another's.
//! - **Counter**: every packet a sender signs has its own 32-bit counter,
//!   one above the last. Only the low 16 bits go on air; the reader
//!   reconstructs the rest: one of the 32 values just below its last
//!   accepted counter, or else the one value above it with those low bits.
//!   A reader accepts each counter once: above the last accepted, or among
//!   the 32 below it not accepted yet (the anti-replay window of IPsec and
//!   DTLS: a fragment overtaken on the air by a later one still counts).
//!   A replay of a recent packet is seen in the window; an older one
//!   reconstructs to a counter it was not signed with, and its tag fails.
//!   A sender that got more than 65 503 packets ahead
//!   (a drone that booted late, a long outage) is caught up by a
//!   [`crate::sync`] packet, which carries all 32 bits.
//!
//! A 4-byte tag gives a forger one chance in 2³² per packet; at the
//! radio's few thousand packets a second that is months of trying per
//! expected success, and every failure is counted on the drone.

use aes::Aes128;
use cmac::{Cmac, Mac};

/// Bytes of a team key.
pub const KEY_LEN: usize = 16;
/// Bytes of a tag on air.
pub const TAG_LEN: usize = 4;

/// The team key and its id (0–15, on air in every packet so keys can be
/// rotated): with the AES key schedule done once, not per packet.
#[derive(Clone)]
pub struct Key {
    id: u8,
    mac: Cmac<Aes128>,
}

impl core::fmt::Debug for Key {
    // The key itself is never printed.
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "Key {{ id: {} }}", self.id)
    }
}

impl Key {
    /// A key with id `id & 0x0F`.
    pub fn new(id: u8, bytes: &[u8; KEY_LEN]) -> Key {
        let mac = <Cmac<Aes128> as cmac::digest::KeyInit>::new(&(*bytes).into());
        Key { id: id & 0x0F, mac }
    }

    pub fn id(&self) -> u8 {
        self.id
    }

    /// The full 16-byte CMAC of `counter ‖ parts…` (for the known-answer
    /// tests; packets carry [`Key::tag`]).
    pub fn cmac(&self, counter: u32, parts: &[&[u8]]) -> [u8; 16] {
        let mut mac = self.mac.clone();
        mac.update(&counter.to_le_bytes());
        for p in parts {
            mac.update(p);
        }
        mac.finalize().into_bytes().into()
    }

    /// The tag of `counter ‖ parts…`.
    pub fn tag(&self, counter: u32, parts: &[&[u8]]) -> [u8; TAG_LEN] {
        let full = self.cmac(counter, parts);
        let mut tag = [0u8; TAG_LEN];
        for (t, f) in tag.iter_mut().zip(full) {
            *t = f;
        }
        tag
    }

    /// Whether `tag` is the tag of `counter ‖ parts…`, compared in
    /// constant time.
    pub fn verify(&self, counter: u32, parts: &[&[u8]], tag: &[u8]) -> bool {
        let mut mac = self.mac.clone();
        mac.update(&counter.to_le_bytes());
        for p in parts {
            mac.update(p);
        }
        tag.len() == TAG_LEN && mac.verify_truncated_left(tag).is_ok()
    }
}

/// Why a key file's text is not a key.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum KeyTextError {
    /// No `:` between the id and the key.
    NoColon,
    /// The id is not a number from 0 to 15.
    Id,
    /// The key is not 32 hex digits.
    Hex,
}

impl core::fmt::Display for KeyTextError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            KeyTextError::NoColon => "expected `ID:HEX`, a key id 0-15, a colon and 32 hex digits",
            KeyTextError::Id => "the key id (before the colon) must be a number from 0 to 15",
            KeyTextError::Hex => "the key (after the colon) must be exactly 32 hex digits",
        })
    }
}

/// A team key file's text: one line `ID:HEX`, a key id 0–15 and the 16
/// key bytes as 32 hex digits (`host-link keygen` writes one). Surrounding
/// white space is ignored.
pub fn parse_key_text(text: &str) -> Result<(u8, [u8; KEY_LEN]), KeyTextError> {
    let (id, hex) = text.trim().split_once(':').ok_or(KeyTextError::NoColon)?;
    let id: u8 = id.trim().parse().map_err(|_| KeyTextError::Id)?;
    if id > 15 {
        return Err(KeyTextError::Id);
    }
    let hex = hex.trim().as_bytes();
    if hex.len() != 2 * KEY_LEN {
        return Err(KeyTextError::Hex);
    }
    let digit = |b: u8| (b as char).to_digit(16).ok_or(KeyTextError::Hex);
    let mut key = [0u8; KEY_LEN];
    for (k, pair) in key.iter_mut().zip(hex.chunks_exact(2)) {
        if let &[hi, lo] = pair {
            // Two hex digits: at most 0xFF.
            *k = ((digit(hi)? << 4) | digit(lo)?) as u8;
        }
    }
    Ok((id, key))
}

/// Counters below the last accepted one that may still be accepted once
/// each (a packet overtaken by a later one on the air).
pub const WINDOW: u32 = 32;

/// A reader's view of one sender's counter: the last accepted value and
/// which of the [`WINDOW`] counters below it were accepted, as the
/// anti-replay window of IPsec and DTLS (RFC 6347 §4.1.2.6). Every
/// counter is accepted at most once; one more than `WINDOW` below the
/// last is refused.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct CounterWindow {
    last: u32,
    /// Bit `k`: counter `last − 1 − k` was accepted.
    seen: u32,
}

impl CounterWindow {
    /// A reader that has accepted nothing yet (a fresh boot): any counter
    /// from 1 is above it.
    pub fn new() -> Self {
        CounterWindow { last: 0, seen: 0 }
    }

    pub fn last(&self) -> u32 {
        self.last
    }

    /// The counter that `low` (the on-air 16 bits) stands for: one of the
    /// [`WINDOW`] values just below the last accepted, or else the one
    /// value in `last + 1 ..= last + 65 535 − WINDOW` with those low
    /// bits. `None` when `low` is the last counter's own low bits (that
    /// packet again), or the counter would pass `u32::MAX` or go below 1.
    pub fn reconstruct(&self, low: u16) -> Option<u32> {
        let ahead = low.wrapping_sub(self.last as u16);
        if ahead == 0 {
            return None;
        }
        let behind = 0u16.wrapping_sub(ahead);
        if u32::from(behind) <= WINDOW {
            return self.last.checked_sub(u32::from(behind)).filter(|c| *c >= 1);
        }
        self.last.checked_add(u32::from(ahead))
    }

    /// Whether `counter` would be accepted: above the last, or in the
    /// window below it and not accepted yet.
    pub fn fresh(&self, counter: u32) -> bool {
        if counter > self.last {
            return true;
        }
        let back = self.last.wrapping_sub(counter);
        (1..=WINDOW).contains(&back) && self.seen & (1u32 << (back.wrapping_sub(1))) == 0
    }

    /// Accepts `counter` if it is [`CounterWindow::fresh`].
    pub fn accept(&mut self, counter: u32) -> bool {
        if !self.fresh(counter) {
            return false;
        }
        if counter > self.last {
            let shift = counter.wrapping_sub(self.last);
            // The old last becomes bit shift − 1.
            self.seen = if shift > WINDOW {
                0
            } else {
                self.seen.checked_shl(shift).unwrap_or(0) | (1u32 << shift.wrapping_sub(1))
            };
            self.last = counter;
        } else {
            let back = self.last.wrapping_sub(counter);
            self.seen |= 1u32 << back.wrapping_sub(1);
        }
        true
    }
}

/// A sender's counter: the next value to sign with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct CounterSource {
    next: u32,
}

impl CounterSource {
    /// Starts at `next` (host-link persists its counter across runs and
    /// starts above the last it used; a drone starts at 1 on boot and its
    /// reader learns from the first report).
    pub fn starting_at(next: u32) -> Self {
        CounterSource { next: next.max(1) }
    }

    /// The next counter, or `None` once all 2³² − 1 are used (the key must
    /// then be changed).
    pub fn take(&mut self) -> Option<u32> {
        let c = self.next;
        self.next = self.next.checked_add(1)?;
        Some(c)
    }

    /// The value [`CounterSource::take`] returns next.
    pub fn peek(&self) -> u32 {
        self.next
    }
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::indexing_slicing,
        clippy::arithmetic_side_effects,
        clippy::unwrap_used
    )]
    use super::*;

    /// RFC 4493 §4, AES-128 key `2b7e1516…`: the CMAC of the 16-byte and
    /// 40-byte examples (expected values copied from the RFC).
    #[test]
    fn cmac_matches_rfc_4493() {
        let key = Key::new(
            0,
            &[
                0x2b, 0x7e, 0x15, 0x16, 0x28, 0xae, 0xd2, 0xa6, 0xab, 0xf7, 0x15, 0x88, 0x09, 0xcf,
                0x4f, 0x3c,
            ],
        );
        // Example 2: M = 6bc1bee2 2e409f96 e93d7e11 7393172a; our input is
        // counter ‖ parts, so split the message: counter = first 4 bytes LE.
        let m: [u8; 16] = [
            0x6b, 0xc1, 0xbe, 0xe2, 0x2e, 0x40, 0x9f, 0x96, 0xe9, 0x3d, 0x7e, 0x11, 0x73, 0x93,
            0x17, 0x2a,
        ];
        let counter = u32::from_le_bytes([m[0], m[1], m[2], m[3]]);
        assert_eq!(
            key.cmac(counter, &[&m[4..]]),
            [
                0x07, 0x0a, 0x16, 0xb4, 0x6b, 0x4d, 0x41, 0x44, 0xf7, 0x9b, 0xdd, 0x9d, 0xd0, 0x4a,
                0x28, 0x7c
            ]
        );
        // Example 1: the empty message cannot be written as counter ‖ …;
        // example 3 (40 bytes): 6bc1…172a ae2d8a57 1e03ac9c 9eb76fac
        // 45af8e51 30c81c46 a35ce411.
        let m3: [u8; 40] = [
            0x6b, 0xc1, 0xbe, 0xe2, 0x2e, 0x40, 0x9f, 0x96, 0xe9, 0x3d, 0x7e, 0x11, 0x73, 0x93,
            0x17, 0x2a, 0xae, 0x2d, 0x8a, 0x57, 0x1e, 0x03, 0xac, 0x9c, 0x9e, 0xb7, 0x6f, 0xac,
            0x45, 0xaf, 0x8e, 0x51, 0x30, 0xc8, 0x1c, 0x46, 0xa3, 0x5c, 0xe4, 0x11,
        ];
        let c3 = u32::from_le_bytes([m3[0], m3[1], m3[2], m3[3]]);
        let full = key.cmac(c3, &[&m3[4..20], &m3[20..]]);
        assert_eq!(
            full,
            [
                0xdf, 0xa6, 0x67, 0x47, 0xde, 0x9a, 0xe6, 0x30, 0x30, 0xca, 0x32, 0x61, 0x14, 0x97,
                0xc8, 0x27
            ]
        );
        assert_eq!(key.tag(c3, &[&m3[4..]]), [0xdf, 0xa6, 0x67, 0x47]);
        assert!(key.verify(c3, &[&m3[4..]], &[0xdf, 0xa6, 0x67, 0x47]));
        assert!(!key.verify(c3, &[&m3[4..]], &[0xdf, 0xa6, 0x67, 0x46]));
        assert!(!key.verify(c3, &[&m3[4..]], &[0xdf, 0xa6, 0x67]));
    }

    #[test]
    fn counter_reconstruction() {
        let mut w = CounterWindow::new();
        assert_eq!(w.reconstruct(5), Some(5));
        assert_eq!(w.reconstruct(0), None);
        assert!(w.accept(0x0001_fff0));
        // The low bits wrap: 0x0005 after 0x1fff0 is 0x20005.
        assert_eq!(w.reconstruct(0x0005), Some(0x0002_0005));
        assert_eq!(w.reconstruct(0xfff1), Some(0x0001_fff1));
        // Up to 32 below: that counter itself.
        assert_eq!(w.reconstruct(0xffef), Some(0x0001_ffef));
        assert_eq!(w.reconstruct(0xffd0), Some(0x0001_ffd0));
        // Further below: the one 65 536 further on.
        assert_eq!(w.reconstruct(0xffcf), Some(0x0002_ffcf));
        assert_eq!(w.reconstruct(0xfff0), None);
        assert!(!w.accept(0x0001_fff0));
        assert!(!w.accept(7));
        let end = CounterWindow {
            last: u32::MAX - 1,
            seen: 0,
        };
        assert_eq!(end.reconstruct(0xffff), Some(u32::MAX));
        assert_eq!(end.reconstruct(0x0000), None);
        let start = CounterWindow { last: 3, seen: 0 };
        assert_eq!(start.reconstruct(0xffff), None, "below counter 1");
    }

    /// The window against a set of accepted counters kept by brute force.
    #[test]
    fn the_window_accepts_each_counter_once_and_nothing_too_old() {
        let mut w = CounterWindow::new();
        let mut taken = [false; 400];
        let mut max = 0u32;
        let mut x = 12345u32;
        for _ in 0..20_000 {
            x = x.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            let c = 1 + (x >> 8) % 399;
            let want = !taken[c as usize] && (c > max || max - c <= WINDOW);
            assert_eq!(w.accept(c), want, "counter {c}, last {max}");
            if want {
                taken[c as usize] = true;
                max = max.max(c);
            }
        }
    }

    #[test]
    fn key_text_by_hand() {
        let (id, key) = parse_key_text(" 3:000102030405060708090a0B0c0d0e0f\n").unwrap();
        assert_eq!(
            (id, key),
            (3, [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15])
        );
        let e = |t| parse_key_text(t).unwrap_err();
        assert_eq!(e("000102030405060708090a0b0c0d0e0f"), KeyTextError::NoColon);
        assert_eq!(e("16:000102030405060708090a0b0c0d0e0f"), KeyTextError::Id);
        assert_eq!(e("x:000102030405060708090a0b0c0d0e0f"), KeyTextError::Id);
        assert_eq!(e("1:000102030405060708090a0b0c0d0e"), KeyTextError::Hex);
        assert_eq!(e("1:000102030405060708090a0b0c0d0e0g"), KeyTextError::Hex);
    }

    #[test]
    fn counter_source_counts_up_and_stops() {
        let mut s = CounterSource::starting_at(0);
        assert_eq!(s.take(), Some(1));
        assert_eq!(s.take(), Some(2));
        let mut e = CounterSource::starting_at(u32::MAX - 1);
        assert_eq!(e.take(), Some(u32::MAX - 1));
        assert_eq!(e.take(), None);
    }
}
