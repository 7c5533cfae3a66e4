//! dvg-sim: the environments specs run in — grid worlds, the double
//! integrator, Delivery and Herding (docs/design.md, "Environments"). The same
//! code serves exact dynamic programming, training, rollouts and tests.

pub mod delivery;
pub mod double_int;
pub mod env;
pub mod grid;
pub mod herding;
mod parts;
pub mod rng;
pub mod variant;
