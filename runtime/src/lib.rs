//! dvg-runtime: what runs on the drone. `#![no_std]`, no allocation, no
//! panics on any input (unwrap, expect, panic and panicking indexing are
//! denied in this crate), bounded loops.
//!
//! - [`graph`]: the DVG in flat, index-based form, validated on creation;
//! - [`executive`]: the paper's Algorithm "Policy Composition", generic over
//!   a value oracle (DP tables, later quantised networks).
#![no_std]

pub mod executive;
pub mod graph;
