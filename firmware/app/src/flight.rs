//! The flight supervisor: when the app may command the drone, and how it
//! gives control back. It fails safe on everything that can go wrong with
//! the link or the policy:
//!
//! - before the first good step the app commands nothing, so cfclient,
//!   cflib and the high-level commander keep the drone;
//! - a good step (a complete frame the runtime stepped without a fault)
//!   feeds the watchdog; 300 ms without one → hover in place (one and a
//!   half periods of a 5 Hz policy: a frame late by up to 100 ms still
//!   flies, a lost one hovers); 1 s → land:
//!   the height setpoint descends at [`DESCENT_RATE`] to [`TOUCHDOWN_Z`],
//!   holds there for [`SETTLE_MS`], and only then are the motors cut and
//!   the commander's priority relaxed, so any other source of setpoints
//!   takes over at once;
//! - after a landing the app stays down (frames are counted, not flown)
//!   until the operator resumes it (`dvg.resume` parameter);
//! - the height setpoint always moves at a bounded rate: take-off climbs
//!   from the estimated height at [`CLIMB_RATE`], a frame during a landing
//!   climbs back.
//!
//! Times are a wrapping millisecond clock.

/// Milliseconds without a good step before hovering.
pub const HOVER_AFTER_MS: u32 = 300;
/// Milliseconds without a good step before landing.
pub const LAND_AFTER_MS: u32 = 1000;
/// Largest climb rate of the height setpoint, m/s.
pub const CLIMB_RATE: f32 = 0.3;
/// Largest descent rate of the height setpoint, m/s.
pub const DESCENT_RATE: f32 = 0.2;
/// Height setpoint at which a landing stops descending, m.
pub const TOUCHDOWN_Z: f32 = 0.05;
/// How long the setpoint holds at [`TOUCHDOWN_Z`] before the motors are
/// cut, ms.
pub const SETTLE_MS: u32 = 500;
/// Longest time step the height slew integrates at once, ms (a late call
/// must not jump the setpoint).
const MAX_DT_MS: u32 = 100;

/// Where the flight is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum Phase {
    /// No good step yet: nothing is commanded.
    Waiting = 0,
    /// Steps are fresh: the policy's velocity is flown.
    Flying = 1,
    /// Steps are late: zero velocity at the current height.
    Hovering = 2,
    /// Steps stopped: descending to touchdown.
    Landing = 3,
    /// Down, motors cut, priority relaxed: nothing is commanded until a
    /// resume.
    Landed = 4,
}

/// What the supervisor wants sent to the commander now.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Order {
    /// Send nothing.
    Idle,
    /// A world-frame velocity in x, y and an absolute height setpoint.
    Fly { vx: f32, vy: f32, z: f32 },
    /// Cut the motors (an empty setpoint) and relax the commander's
    /// priority. Given once, at the end of a landing.
    Release,
}

/// The flight supervisor's state.
#[derive(Clone, Copy, Debug)]
pub struct Flight {
    phase: Phase,
    /// Height to fly at, m.
    cruise_z: f32,
    /// The height setpoint, m.
    z: f32,
    /// The policy's last velocity.
    velocity: (f32, f32),
    last_good_ms: u32,
    last_call_ms: u32,
    /// When the setpoint reached touchdown.
    touchdown_ms: Option<u32>,
}

impl Flight {
    /// A supervisor that flies at `cruise_z` metres.
    pub fn new(cruise_z: f32) -> Self {
        Flight {
            phase: Phase::Waiting,
            cruise_z,
            z: 0.0,
            velocity: (0.0, 0.0),
            last_good_ms: 0,
            last_call_ms: 0,
            touchdown_ms: None,
        }
    }

    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// A good step at `now_ms` commands `velocity`; `z_estimate` is the
    /// estimator's height (used once, as the take-off's start; NaN when
    /// unknown). Returns false when the app is landed and must not fly.
    pub fn good_step(&mut self, now_ms: u32, velocity: (f32, f32), z_estimate: f32) -> bool {
        match self.phase {
            Phase::Landed => return false,
            Phase::Waiting => {
                self.z = if z_estimate.is_finite() {
                    z_estimate.clamp(0.0, self.cruise_z)
                } else {
                    0.0
                };
                self.last_call_ms = now_ms;
            }
            _ => {}
        }
        self.phase = Phase::Flying;
        self.velocity = velocity;
        self.last_good_ms = now_ms;
        self.touchdown_ms = None;
        true
    }

    /// A step faulted: zero velocity from now on; the watchdog is not fed,
    /// so without a good step the drone hovers, then lands.
    pub fn fault(&mut self) {
        self.velocity = (0.0, 0.0);
    }

    /// The order at `now_ms` (call on every loop of the app task, after
    /// [`Flight::good_step`] when there was one).
    pub fn order(&mut self, now_ms: u32) -> Order {
        let dt_ms = now_ms.wrapping_sub(self.last_call_ms).min(MAX_DT_MS);
        self.last_call_ms = now_ms;
        if matches!(self.phase, Phase::Waiting | Phase::Landed) {
            return Order::Idle;
        }
        let age = now_ms.wrapping_sub(self.last_good_ms);
        if self.phase != Phase::Landing {
            self.phase = match age {
                a if a >= LAND_AFTER_MS => Phase::Landing,
                a if a >= HOVER_AFTER_MS => Phase::Hovering,
                _ => Phase::Flying,
            };
        }
        let dt = dt_ms as f32 / 1000.0;
        match self.phase {
            Phase::Landing => {
                self.z = (self.z - DESCENT_RATE * dt).max(TOUCHDOWN_Z.min(self.z));
                if self.z <= TOUCHDOWN_Z {
                    let since = *self.touchdown_ms.get_or_insert(now_ms);
                    if now_ms.wrapping_sub(since) >= SETTLE_MS {
                        self.phase = Phase::Landed;
                        return Order::Release;
                    }
                }
                Order::Fly {
                    vx: 0.0,
                    vy: 0.0,
                    z: self.z,
                }
            }
            phase => {
                self.z = if self.z < self.cruise_z {
                    (self.z + CLIMB_RATE * dt).min(self.cruise_z)
                } else {
                    (self.z - DESCENT_RATE * dt).max(self.cruise_z)
                };
                let (vx, vy) = if phase == Phase::Flying {
                    self.velocity
                } else {
                    (0.0, 0.0)
                };
                Order::Fly { vx, vy, z: self.z }
            }
        }
    }

    /// The operator lets a landed app fly again (from the next good step).
    pub fn resume(&mut self) {
        if self.phase == Phase::Landed {
            self.phase = Phase::Waiting;
        }
    }
}

/// The height setpoint of an emergency landing (the panic path) started
/// at `z0` metres `elapsed_ms` ago, the same descent as [`Flight`]'s;
/// `None` once it has settled and the motors may be cut.
pub fn emergency_descent(z0: f32, elapsed_ms: u32) -> Option<f32> {
    let z0 = if z0.is_finite() { z0.max(0.0) } else { 0.0 };
    let drop = (z0 - TOUCHDOWN_Z).max(0.0);
    let descend_ms = drop / DESCENT_RATE * 1000.0;
    let t = elapsed_ms as f32;
    if t >= descend_ms + SETTLE_MS as f32 {
        return None;
    }
    Some((z0 - DESCENT_RATE * t / 1000.0).max(TOUCHDOWN_Z.min(z0)))
}
