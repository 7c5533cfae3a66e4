//! dvg-runtime: what runs on the drone. `#![no_std]`, no allocation, no
//! panics on any input (unwrap, expect, panic and panicking indexing are
//! denied in this crate), bounded loops.
//!
//! - [`graph`]: the DVG in flat, index-based form, validated on creation;
//! - [`executive`]: the paper's Algorithm "Policy Composition", generic over
//!   a value oracle (DP tables or quantised networks);
//! - [`actions`]: what an action index commands (one table for every side);
//! - [`blob`]: the versioned, checksummed blob (header + postcard payload),
//!   decoded in place; it hands each section to the module that owns its
//!   format: [`graph`] (node and operation records), [`tables`] (grid
//!   tables and their oracle), [`networks`] (programs, actor and critic,
//!   their oracle), [`mlp`] (layer records and the int8 kernels), [`vm`]
//!   (proposition programs);
//! - [`Runtime`]: blob in, one decision per state.
#![no_std]

pub mod actions;
pub mod blob;
pub mod executive;
pub mod graph;
mod le;
pub mod mlp;
pub mod networks;
mod runtime;
pub mod tables;
pub mod vm;

pub use runtime::{Fault, FaultKind, Runtime, Step, MAX_AGENTS};
