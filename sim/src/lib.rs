//! dvg-sim: the environments specs run in. The same code serves exact
//! dynamic programming, training, rollouts and tests.

pub mod double_int;
pub mod grid;
pub mod rng;
