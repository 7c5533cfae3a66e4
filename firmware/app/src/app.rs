//! The app's logic, independent of the Crazyflie firmware: packets in,
//! commander orders out, with the runtime deciding the action and the
//! flight supervisor ([`crate::flight`]) deciding whether to fly it.

use dvg_frame::report::{self, flags, Report};
use dvg_frame::state::{Received, Receiver, MAX_STATE};
use dvg_frame::{Key, Reject};
use dvg_runtime::blob::BlobError;
use dvg_runtime::Runtime;

use crate::flight::{Flight, Order, Phase};

/// Send nothing to the commander.
pub const DVG_IDLE: u8 = 0;
/// Send a setpoint: world-frame velocity `vx`, `vy`, absolute height `z`,
/// at `COMMANDER_PRIORITY_CRTP`.
pub const DVG_FLY: u8 = 1;
/// Send an empty setpoint (motors off) and relax the commander's priority.
pub const DVG_RELEASE: u8 = 2;

/// What the C glue should do now.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DvgCommand {
    /// `DVG_IDLE`, `DVG_FLY` or `DVG_RELEASE`.
    pub kind: u8,
    /// The flight phase (0 waiting, 1 flying, 2 hovering, 3 landing,
    /// 4 landed), for the log.
    pub phase: u8,
    /// 1 when this call completed a frame: the glue sends the report
    /// (`dvg_app_report`).
    pub answered: u8,
    /// Velocity setpoint in m/s (world frame) and height setpoint in m,
    /// for `DVG_FLY`.
    pub vx: f32,
    pub vy: f32,
    pub z: f32,
    /// The node the runtime acts in (0xFFFF when done or faulted).
    pub node: u16,
    /// Sequence number of the last completed frame.
    pub seq: u32,
}

impl DvgCommand {
    /// Nothing to send, before any frame (or with no app running).
    pub const IDLE: DvgCommand = DvgCommand {
        kind: DVG_IDLE,
        phase: Phase::Waiting as u8,
        answered: 0,
        vx: 0.0,
        vy: 0.0,
        z: 0.0,
        node: u16::MAX,
        seq: 0,
    };
}

/// The drone's own state estimate, for its report: position (m) and
/// velocity (m/s) in the world frame, and the Lighthouse deck's
/// `lighthouse.bsActive` (bit `b`: base station `b + 1` gives the
/// estimator useful data; 0 without a deck).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DvgEstimate {
    pub x: f32,
    pub y: f32,
    pub z: f32,
    pub vx: f32,
    pub vy: f32,
    pub vz: f32,
    pub lighthouse: u16,
}

/// Counters for the host to read (published in the `dvg` log group).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(C)]
pub struct DvgStats {
    /// Complete frames.
    pub frames: u32,
    /// Packets dropped as malformed or stale.
    pub dropped: u32,
    /// Packets whose tag did not verify or whose key id is not the
    /// drone's: forged, corrupted, or another team's.
    pub forged: u32,
    /// Packets whose counter was not above the last accepted one.
    pub replays: u32,
    /// Sync packets taken.
    pub syncs: u32,
    /// Steps the runtime faulted on (the safe action was commanded).
    pub faults: u32,
    /// Times the supervisor started hovering for lack of good steps.
    pub hovers: u32,
    /// Landings started.
    pub landings: u32,
    /// Times the firmware's app-channel receive queue overflowed.
    pub overflows: u32,
    /// Frames received while landed (not flown).
    pub ignored: u32,
    /// Frames the blob's safety filter flew (its Avoid node's policy).
    pub filtered: u32,
}

/// Why the app refused to start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum AppError {
    Blob(BlobError),
    /// The agent index is not in the blob's team.
    Agent,
    /// The blob's state is longer than a frame carries.
    StateTooLong,
    /// Speed or height is not a finite positive number.
    Setting,
}

/// One drone's app.
pub struct App<'a> {
    rt: Runtime<'a>,
    frames: Receiver,
    key: Key,
    flight: Flight,
    agent: u8,
    speed: f32,
    node: u16,
    seq: u32,
    /// The last frame's step faulted.
    faulted: bool,
    /// Counters as the last report saw them, for its flags.
    reported: DvgStats,
    pub stats: DvgStats,
}

/// The world-frame velocity that `action` of the blob's action set
/// commands at `speed` m/s per unit (zero for an action outside the set).
pub fn velocity(rt: &Runtime, action: u8, speed: f32) -> (f32, f32) {
    let [x, y] = rt
        .blob()
        .payload
        .actions
        .direction(action)
        .unwrap_or([0, 0]);
    (f32::from(x) * speed, f32::from(y) * speed)
}

impl<'a> App<'a> {
    /// `agent`: which agent of the team this drone is; `speed`: m/s of a
    /// unit command; `height`: metres to fly at; `key`: the team key.
    pub fn new(
        blob: &'a [u8],
        agent: u8,
        speed: f32,
        height: f32,
        key: Key,
    ) -> Result<Self, AppError> {
        let rt = Runtime::new(blob).map_err(AppError::Blob)?;
        let p = rt.blob().payload;
        if agent >= p.agents {
            return Err(AppError::Agent);
        }
        if usize::from(p.state_dim) > MAX_STATE {
            return Err(AppError::StateTooLong);
        }
        if !(speed.is_finite() && speed > 0.0 && height.is_finite() && height > 0.0) {
            return Err(AppError::Setting);
        }
        Ok(App {
            frames: Receiver::new(key.clone(), usize::from(p.state_dim)),
            key,
            rt,
            flight: Flight::new(height),
            agent,
            speed,
            node: u16::MAX,
            seq: 0,
            faulted: false,
            reported: DvgStats::default(),
            stats: DvgStats::default(),
        })
    }

    pub fn phase(&self) -> Phase {
        self.flight.phase()
    }

    /// A packet from the app channel at `now_ms`; `z_estimate` is the
    /// estimator's height in metres (NaN when unknown).
    pub fn on_packet(&mut self, packet: &[u8], now_ms: u32, z_estimate: f32) -> DvgCommand {
        let frame = match self.frames.push(packet) {
            Ok(Received::Frame(f)) => f,
            Ok(Received::Partial) => return self.tick(now_ms),
            Ok(Received::Synced(_)) => {
                self.stats.syncs = self.stats.syncs.wrapping_add(1);
                return self.tick(now_ms);
            }
            Err(why) => {
                let counter = match why {
                    Reject::Tag | Reject::KeyId => &mut self.stats.forged,
                    Reject::Replay => &mut self.stats.replays,
                    _ => &mut self.stats.dropped,
                };
                *counter = counter.wrapping_add(1);
                return self.tick(now_ms);
            }
        };
        let (seq, hint) = (frame.seq, frame.node_hint);
        let mut state = [0f32; MAX_STATE];
        let n = frame.state.len().min(MAX_STATE);
        for (to, from) in state.iter_mut().zip(frame.state) {
            *to = *from;
        }
        self.stats.frames = self.stats.frames.wrapping_add(1);
        self.seq = seq;
        if self.flight.phase() == Phase::Landed {
            self.stats.ignored = self.stats.ignored.wrapping_add(1);
            self.node = u16::MAX;
            return self.order(now_ms, true);
        }
        if let Some(h) = hint {
            if self.rt.node() != Some(u16::from(h)) {
                self.rt.enter_node(u16::from(h));
            }
        }
        self.faulted = false;
        match self.rt.step(state.get(..n).unwrap_or(&[])) {
            Ok(step) => {
                let action = step
                    .actions
                    .get(usize::from(self.agent))
                    .copied()
                    .unwrap_or(self.rt.blob().payload.safe_action);
                let v = velocity(&self.rt, action, self.speed);
                self.node = step.node.unwrap_or(u16::MAX);
                if step.filtered {
                    self.stats.filtered = self.stats.filtered.wrapping_add(1);
                }
                self.flight.good_step(now_ms, v, z_estimate);
            }
            Err(_) => {
                // A fault does not feed the watchdog: zero velocity now,
                // then hover and land if no good step follows.
                self.stats.faults = self.stats.faults.wrapping_add(1);
                self.node = u16::MAX;
                self.faulted = true;
                self.flight.fault();
            }
        }
        self.order(now_ms, true)
    }

    /// The signed report of the frame just completed (call when the last
    /// command had `answered` set), with the drone's own estimate. Its
    /// counter is the last downlink counter accepted (docs/protocol.md).
    pub fn report(&mut self, estimate: &DvgEstimate) -> [u8; report::LEN] {
        let (s, r) = (self.stats, self.reported);
        let refused = s.dropped != r.dropped || s.forged != r.forged || s.replays != r.replays;
        let finite = [estimate.x, estimate.y, estimate.z]
            .iter()
            .all(|v| v.is_finite());
        let mut f = 0;
        if self.faulted {
            f |= flags::RUNTIME_FAULT;
        }
        if s.overflows != r.overflows {
            f |= flags::QUEUE_OVERFLOW;
        }
        if refused {
            f |= flags::REFUSED;
        }
        if !finite {
            f |= flags::NO_POSITION;
        }
        if s.filtered != r.filtered {
            f |= flags::SAFETY_FILTER;
        }
        self.reported = s;
        Report {
            agent: self.agent,
            position: [estimate.x, estimate.y, estimate.z],
            velocity: [estimate.vx, estimate.vy, estimate.vz],
            lighthouse: estimate.lighthouse as u8,
            phase: self.flight.phase() as u8,
            flags: f,
            node: self.node,
            frame_seq: self.seq as u16,
        }
        .encode(&self.key, self.frames.last_counter())
    }

    /// The order at `now_ms` when no packet arrived.
    pub fn tick(&mut self, now_ms: u32) -> DvgCommand {
        self.order(now_ms, false)
    }

    /// Lets a landed app fly again from the next good step.
    pub fn resume(&mut self) {
        self.flight.resume();
    }

    /// The firmware's app-channel queue overflowed (packets were lost).
    pub fn note_overflow(&mut self) {
        self.stats.overflows = self.stats.overflows.wrapping_add(1);
    }

    /// The supervisor's order at `now_ms`; `answered` when this call
    /// completed a frame.
    fn order(&mut self, now_ms: u32, answered: bool) -> DvgCommand {
        let before = self.flight.phase();
        let order = self.flight.order(now_ms);
        let after = self.flight.phase();
        if after != before {
            match after {
                Phase::Hovering => self.stats.hovers = self.stats.hovers.wrapping_add(1),
                Phase::Landing => self.stats.landings = self.stats.landings.wrapping_add(1),
                _ => {}
            }
        }
        let (kind, vx, vy, z) = match order {
            Order::Idle => (DVG_IDLE, 0.0, 0.0, 0.0),
            Order::Fly { vx, vy, z } => (DVG_FLY, vx, vy, z),
            Order::Release => (DVG_RELEASE, 0.0, 0.0, 0.0),
        };
        DvgCommand {
            kind,
            phase: after as u8,
            answered: u8::from(answered),
            vx,
            vy,
            z,
            node: self.node,
            seq: self.seq,
        }
    }
}
