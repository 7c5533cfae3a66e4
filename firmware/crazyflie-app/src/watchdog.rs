//! Link watchdog: without a complete frame for 200 ms the drone hovers in
//! place; after 1 s it stops. A new frame resumes control.

/// Milliseconds without a frame before hovering.
pub const HOVER_AFTER_MS: u32 = 200;
/// Milliseconds without a frame before stopping.
pub const STOP_AFTER_MS: u32 = 1000;

/// What the link's age allows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Link {
    /// Frames are fresh: follow the policy.
    Fresh,
    Hover,
    Stop,
}

#[derive(Clone, Copy, Debug, Default)]
pub struct Watchdog {
    last_frame_ms: Option<u32>,
}

impl Watchdog {
    pub fn frame(&mut self, now_ms: u32) {
        self.last_frame_ms = Some(now_ms);
    }

    /// The link state at `now_ms` (wrapping millisecond clock).
    pub fn check(&self, now_ms: u32) -> Link {
        match self.last_frame_ms {
            None => Link::Stop,
            Some(t) => match now_ms.wrapping_sub(t) {
                age if age >= STOP_AFTER_MS => Link::Stop,
                age if age >= HOVER_AFTER_MS => Link::Hover,
                _ => Link::Fresh,
            },
        }
    }
}
