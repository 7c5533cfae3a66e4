//! host-link: streams the team's state to radio-connected Crazyflies,
//! each running the policy onboard, and flies the whole team in closed
//! loop on the host.
//!
//! - [`config`]: the team config (TOML): agents, radios, key, rates;
//! - [`stream`]: the host's side of the protocol (`dvg-frame`): the key,
//!   a counter that never goes back, the packets of each control step;
//! - [`transport`]: one trait, three radios (simulated with faults, CRTP
//!   over UDP as cflib speaks it, the real Crazyradio);
//! - [`team_sim`]: the team in closed loop — simulator, streamer, radio,
//!   and each drone's own app code;
//! - [`fly`]: `host-link run`, the real path: reports in, team state
//!   assembled, frames out, host-run agents' velocities to their sockets.
//!
//! Protocol: docs/protocol.md; usage: docs/host-link.md.

pub mod config;
pub mod fly;
pub mod stream;
pub mod team_sim;
pub mod transport;
