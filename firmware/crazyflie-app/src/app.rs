//! The app's logic, independent of the Crazyflie firmware: frames in,
//! commands out, with the runtime deciding and the watchdog guarding.

use dvg_runtime::Runtime;

use crate::frame::{Drop, Reassembly};
use crate::watchdog::{Link, Watchdog};

/// What the C glue should send to the commander.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DvgCommand {
    /// `DVG_KEEP` (nothing new), `DVG_VELOCITY`, `DVG_HOVER` or `DVG_STOP`.
    pub kind: u8,
    /// Velocity setpoint in m/s (world frame), for `DVG_VELOCITY`.
    pub vx: f32,
    pub vy: f32,
    /// The node the runtime acts in (0xFFFF when done or faulted).
    pub node: u16,
    /// Sequence number of the frame this answers.
    pub seq: u16,
}

pub const DVG_KEEP: u8 = 0;
pub const DVG_VELOCITY: u8 = 1;
pub const DVG_HOVER: u8 = 2;
pub const DVG_STOP: u8 = 3;

impl DvgCommand {
    fn of(kind: u8) -> Self {
        DvgCommand {
            kind,
            vx: 0.0,
            vy: 0.0,
            node: u16::MAX,
            seq: 0,
        }
    }
}

/// Counters for the host to read (dropped packets by cause, faults).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(C)]
pub struct DvgStats {
    pub frames: u32,
    pub dropped: u32,
    pub faults: u32,
    pub hovers: u32,
    pub stops: u32,
}

/// One drone's app.
pub struct App<'a> {
    rt: Runtime<'a>,
    frames: Reassembly,
    watchdog: Watchdog,
    agent: u8,
    speed: f32,
    link: Link,
    pub stats: DvgStats,
}

/// The velocity of a discrete command: 3 × 3 commands `(ax + 1)·3 + (ay + 1)`
/// for continuous tasks; stay/up/down/left/right for grid tasks.
pub fn velocity(action: u8, actions_per_agent: u8, speed: f32) -> (f32, f32) {
    let (ax, ay) = if actions_per_agent == 9 {
        (f32::from(action / 3) - 1.0, f32::from(action % 3) - 1.0)
    } else {
        match action {
            1 => (0.0, 1.0),
            2 => (0.0, -1.0),
            3 => (-1.0, 0.0),
            4 => (1.0, 0.0),
            _ => (0.0, 0.0),
        }
    };
    (ax * speed, ay * speed)
}

impl<'a> App<'a> {
    /// `agent`: which agent of the team this drone is; `speed`: m/s of a
    /// unit command.
    pub fn new(blob: &'a [u8], agent: u8, speed: f32) -> Option<Self> {
        let rt = Runtime::new(blob).ok()?;
        let p = rt.blob().payload;
        if agent >= p.agents || !speed.is_finite() {
            return None;
        }
        Some(App {
            frames: Reassembly::new(usize::from(p.state_dim)),
            rt,
            watchdog: Watchdog::default(),
            agent,
            speed,
            link: Link::Stop,
            stats: DvgStats::default(),
        })
    }

    /// A packet from the app channel at `now_ms`.
    pub fn on_packet(&mut self, packet: &[u8], now_ms: u32) -> DvgCommand {
        let frame = match self.frames.push(packet) {
            Ok(Some(f)) => f,
            Ok(None) => return self.tick(now_ms),
            Err(Drop::Duplicate | Drop::Stale) | Err(_) => {
                self.stats.dropped = self.stats.dropped.wrapping_add(1);
                return self.tick(now_ms);
            }
        };
        let (seq, hint) = (frame.seq, frame.node_hint);
        let mut state = [0f32; crate::frame::MAX_STATE];
        let n = frame.state.len();
        state[..n].copy_from_slice(frame.state);
        self.watchdog.frame(now_ms);
        self.link = Link::Fresh;
        self.stats.frames = self.stats.frames.wrapping_add(1);
        if let Some(h) = hint {
            if self.rt.node() != Some(u16::from(h)) {
                self.rt.enter_node(u16::from(h));
            }
        }
        let p = self.rt.blob().payload;
        let (step, faulted) = match self.rt.step(&state[..n]) {
            Ok(s) => (s, false),
            Err(f) => (f.safe, true),
        };
        if faulted {
            self.stats.faults = self.stats.faults.wrapping_add(1);
        }
        let action = step
            .actions
            .get(usize::from(self.agent))
            .copied()
            .unwrap_or(p.safe_action);
        let (vx, vy) = velocity(action, p.actions_per_agent, self.speed);
        DvgCommand {
            kind: DVG_VELOCITY,
            vx,
            vy,
            node: step.node.unwrap_or(u16::MAX),
            seq,
        }
    }

    /// No packet by `now_ms`: hover or stop when the link is stale.
    pub fn tick(&mut self, now_ms: u32) -> DvgCommand {
        let link = self.watchdog.check(now_ms);
        let changed = link != self.link;
        self.link = link;
        match link {
            Link::Fresh => DvgCommand::of(DVG_KEEP),
            Link::Hover => {
                if changed {
                    self.stats.hovers = self.stats.hovers.wrapping_add(1);
                }
                DvgCommand::of(DVG_HOVER)
            }
            Link::Stop => {
                if changed {
                    self.stats.stops = self.stats.stops.wrapping_add(1);
                }
                DvgCommand::of(DVG_STOP)
            }
        }
    }
}
