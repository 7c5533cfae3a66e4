//! dvg-sim: the environments specs run in. The same code serves exact
//! dynamic programming, rollouts and tests.

pub mod grid;
