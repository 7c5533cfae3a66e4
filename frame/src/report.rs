//! The drone's report, drone → host, one per frame it completed: its own
//! estimate (from the Lighthouse deck), how well it is positioned, what it
//! did with the frame, and what went wrong.
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 0 | 1 | `0x30 \| key_id` |
//! | 1 | 2 | counter, low 16 bits, LE |
//! | 3 | 1 | agent index |
//! | 4 | 6 | position x, y, z, `i16` LE, mm |
//! | 10 | 6 | velocity x, y, z, `i16` LE, mm/s |
//! | 16 | 1 | Lighthouse health: bit `b` set when base station `b` was received in the last second |
//! | 17 | 1 | flight phase (0 waiting, 1 flying, 2 hovering, 3 landing, 4 landed) |
//! | 18 | 1 | fault flags ([`flags`]) |
//! | 19 | 2 | node acted in, `u16` LE (`0xFFFF`: done, faulted or landed) |
//! | 21 | 2 | low 16 bits of the sequence number of the frame acted on |
//! | 23 | 4 | tag over `counter ‖ byte 0 ‖ bytes 3 .. 23` |
//!
//! **The report's counter is the last downlink counter the drone
//! accepted** (the last fragment of the frame it answers). That is above
//! every counter the drone reported before — it answers each frame once
//! — even across a reboot (a rebooted drone accepts only newer downlink
//! counters), so the drone needs no memory that survives a reboot. The
//! host reconstructs the full counter as the latest value not above its
//! own last sent counter with those low bits, and takes a report only
//! above the last it took from that agent.

use crate::auth::{CounterWindow, Key, TAG_LEN};
use crate::{from_fixed, to_fixed, Kind, Reject};

/// Bytes of a report.
pub const LEN: usize = 23 + TAG_LEN;

/// Fault flags of byte 18.
pub mod flags {
    /// The runtime faulted on the frame (the safe action was commanded).
    pub const RUNTIME_FAULT: u8 = 1 << 0;
    /// The app-channel receive queue overflowed since the last report.
    pub const QUEUE_OVERFLOW: u8 = 1 << 1;
    /// Packets were refused (bad tag, replay, malformed) since the last
    /// report.
    pub const REFUSED: u8 = 1 << 2;
    /// No base station was received in the last second.
    pub const NO_POSITION: u8 = 1 << 3;
    /// The blob's safety filter chose the actions on some frame since the
    /// last report (the Avoid node's policy flew, the task's node held).
    pub const SAFETY_FILTER: u8 = 1 << 4;
}

/// What a drone reports.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Report {
    pub agent: u8,
    /// Metres, the drone's estimate.
    pub position: [f32; 3],
    /// m/s.
    pub velocity: [f32; 3],
    pub lighthouse: u8,
    pub phase: u8,
    pub flags: u8,
    pub node: u16,
    /// Low 16 bits of the frame's sequence number.
    pub frame_seq: u16,
}

impl Report {
    /// Signs the report with `counter` (the drone's last accepted downlink
    /// counter).
    pub fn encode(&self, key: &Key, counter: u32) -> [u8; LEN] {
        let mut p = [0u8; LEN];
        let first = Kind::Report.byte(key.id());
        let [c0, c1, ..] = counter.to_le_bytes();
        let mut body = [0u8; 20];
        let mut fields = body.iter_mut();
        let mut put = |bytes: &[u8]| {
            for (&b, slot) in bytes.iter().zip(fields.by_ref()) {
                *slot = b;
            }
        };
        put(&[self.agent]);
        for v in self.position.iter().chain(&self.velocity) {
            put(&to_fixed(*v).to_le_bytes());
        }
        put(&[self.lighthouse, self.phase, self.flags]);
        put(&self.node.to_le_bytes());
        put(&self.frame_seq.to_le_bytes());
        let tag = key.tag(counter, &[&[first], &body]);
        let parts: [&[u8]; 4] = [&[first, c0, c1], &body, &tag, &[]];
        for (slot, &b) in p.iter_mut().zip(parts.iter().flat_map(|s| s.iter())) {
            *slot = b;
        }
        p
    }
}

/// The host's reader of one agent's reports.
#[derive(Clone, Debug)]
pub struct ReportReader {
    key: Key,
    window: CounterWindow,
}

impl ReportReader {
    pub fn new(key: Key) -> Self {
        ReportReader {
            key,
            window: CounterWindow::new(),
        }
    }

    /// Checks a report; `sent` is the host's last sent downlink counter
    /// (the report's counter is at most that). Returns the report and its
    /// full counter.
    pub fn read(&mut self, packet: &[u8], sent: u32) -> Result<(Report, u32), Reject> {
        if packet.len() < LEN {
            return Err(Reject::TooShort);
        }
        if packet.len() > LEN {
            return Err(Reject::TooLong);
        }
        let (signed, tag) = packet.split_at(LEN - TAG_LEN);
        let &[first, c0, c1, ref body @ ..] = signed else {
            return Err(Reject::TooShort);
        };
        match Kind::of(first) {
            Some((Kind::Report, id)) if id == self.key.id() => {}
            Some((Kind::Report, _)) => return Err(Reject::KeyId),
            _ => return Err(Reject::Kind),
        }
        // The latest counter ≤ `sent` with these low bits.
        let back = (sent as u16).wrapping_sub(u16::from_le_bytes([c0, c1]));
        let counter = sent.checked_sub(u32::from(back)).ok_or(Reject::Replay)?;
        if counter <= self.window.last() {
            return Err(Reject::Replay);
        }
        if !self.key.verify(counter, &[&[first], body], tag) {
            return Err(Reject::Tag);
        }
        self.window.accept(counter);
        let mut b = body.iter().copied();
        let mut byte = || b.next().unwrap_or(0);
        let agent = byte();
        let mut fixed = [0f32; 6];
        for v in &mut fixed {
            *v = from_fixed(i16::from_le_bytes([byte(), byte()]));
        }
        let [px, py, pz, vx, vy, vz] = fixed;
        let (lighthouse, phase, flags) = (byte(), byte(), byte());
        let node = u16::from_le_bytes([byte(), byte()]);
        let frame_seq = u16::from_le_bytes([byte(), byte()]);
        Ok((
            Report {
                agent,
                position: [px, py, pz],
                velocity: [vx, vy, vz],
                lighthouse,
                phase,
                flags,
                node,
                frame_seq,
            },
            counter,
        ))
    }
}
