//! dvg-app: the Crazyflie app's logic, independent of the firmware. A
//! packet from the app channel goes in ([`App::on_packet`]; its tag and
//! counter are checked and its fragments reassembled by `dvg-frame`), the
//! runtime steps on each complete frame, the flight supervisor
//! ([`flight`]) decides whether to fly the result, and a commander order
//! ([`DvgCommand`]) and a signed report ([`App::report`]) come out.
//!
//! The same code runs in two places: linked into the firmware by
//! `firmware/crazyflie-app` (whose C glue talks to the firmware), and on
//! the host inside each simulated drone of `host-link sim`. Protocol:
//! docs/protocol.md; deploying: docs/deploy.md.
#![cfg_attr(not(test), no_std)]

pub mod app;
pub mod flight;

#[cfg(test)]
mod tests;

pub use app::{App, AppError, DvgCommand, DvgEstimate, DvgStats, DVG_FLY, DVG_IDLE, DVG_RELEASE};
