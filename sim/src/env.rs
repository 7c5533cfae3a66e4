//! The continuous simulators behind one interface, for the trainer and
//! the evaluation: an [`Env`] and its batch of environments ([`EnvBatch`]).
//! An enum rather than a trait object: each simulator keeps its own
//! struct-of-arrays batch, and a match per call costs nothing next to a
//! step of thousands of environments.

use crate::delivery::{self, Delivery};
use crate::double_int::{self, DoubleInt};
use crate::rng::SplitMix64;

/// A continuous simulator.
#[derive(Clone, Debug, PartialEq)]
pub enum Env {
    DoubleInt(DoubleInt),
    Delivery(Delivery),
}

/// A batch of environments of one [`Env`].
#[derive(Clone, Debug, PartialEq)]
pub enum EnvBatch {
    DoubleInt(double_int::Batch),
    Delivery(delivery::Batch),
}

impl Env {
    pub fn agents(&self) -> usize {
        match self {
            Env::DoubleInt(d) => d.agents,
            Env::Delivery(_) => delivery::AGENTS,
        }
    }

    /// Width of the signal vector.
    pub fn signal_dim(&self) -> usize {
        match self {
            Env::DoubleInt(d) => d.signal_dim(),
            Env::Delivery(_) => Delivery::signal_dim(),
        }
    }

    /// A scale per signal number that brings it to about ±1.
    pub fn signal_scales(&self) -> Vec<f32> {
        match self {
            Env::DoubleInt(d) => d.signal_scales(),
            Env::Delivery(d) => d.signal_scales(),
        }
    }

    /// Steps per training episode.
    pub fn train_horizon(&self) -> usize {
        match self {
            Env::DoubleInt(_) => double_int::TRAIN_HORIZON,
            Env::Delivery(_) => delivery::TRAIN_HORIZON,
        }
    }

    /// Steps per evaluation episode.
    pub fn eval_horizon(&self) -> usize {
        match self {
            Env::DoubleInt(_) => double_int::EVAL_HORIZON,
            Env::Delivery(_) => delivery::EVAL_HORIZON,
        }
    }

    pub fn initial(&self, envs: usize, seed: u64) -> EnvBatch {
        match self {
            Env::DoubleInt(d) => EnvBatch::DoubleInt(d.initial(envs, seed)),
            Env::Delivery(d) => EnvBatch::Delivery(d.initial(envs, seed)),
        }
    }

    pub fn reset(&self, b: &mut EnvBatch, e: usize, rng: &mut SplitMix64) {
        match (self, b) {
            (Env::DoubleInt(d), EnvBatch::DoubleInt(b)) => d.reset(b, e, rng),
            (Env::Delivery(d), EnvBatch::Delivery(b)) => d.reset(b, e, rng),
            _ => mismatch(),
        }
    }

    /// One step of every environment (`actions[env · agents + agent]`).
    pub fn step(&self, b: &mut EnvBatch, actions: &[u8], threads: usize) {
        match (self, b) {
            (Env::DoubleInt(d), EnvBatch::DoubleInt(b)) => d.step(b, actions, threads),
            (Env::Delivery(d), EnvBatch::Delivery(b)) => d.step(b, actions, threads),
            _ => mismatch(),
        }
    }

    pub fn signals(&self, b: &EnvBatch, e: usize, out: &mut [f32]) {
        match (self, b) {
            (Env::DoubleInt(d), EnvBatch::DoubleInt(b)) => d.signals(b, e, out),
            (Env::Delivery(d), EnvBatch::Delivery(b)) => d.signals(b, e, out),
            _ => mismatch(),
        }
    }

    pub fn terminated(&self, b: &EnvBatch, e: usize) -> bool {
        match (self, b) {
            (Env::DoubleInt(d), EnvBatch::DoubleInt(b)) => d.terminated(b, e),
            (Env::Delivery(d), EnvBatch::Delivery(b)) => d.terminated(b, e),
            _ => mismatch(),
        }
    }
}

impl EnvBatch {
    /// Environment `e` alone, as a batch of one.
    pub fn single(&self, e: usize) -> EnvBatch {
        fn rows<T: Clone>(v: &[T], e: usize, n: usize) -> Vec<T> {
            v[e * n..][..n].to_vec()
        }
        match self {
            EnvBatch::DoubleInt(b) => {
                let n = b.px.len() / b.envs.max(1);
                EnvBatch::DoubleInt(double_int::Batch {
                    envs: 1,
                    px: rows(&b.px, e, n),
                    py: rows(&b.py, e, n),
                    vx: rows(&b.vx, e, n),
                    vy: rows(&b.vy, e, n),
                })
            }
            EnvBatch::Delivery(b) => {
                let (n, t) = (delivery::AGENTS, delivery::DRONES);
                EnvBatch::Delivery(delivery::Batch {
                    envs: 1,
                    px: rows(&b.px, e, n),
                    py: rows(&b.py, e, n),
                    vx: rows(&b.vx, e, n),
                    vy: rows(&b.vy, e, n),
                    tx: rows(&b.tx, e, t),
                    ty: rows(&b.ty, e, t),
                    jumps: rows(&b.jumps, e, 1),
                })
            }
        }
    }

    /// Each agent's position in environment `e`.
    pub fn positions(&self, e: usize) -> Vec<[f32; 2]> {
        let (px, py, n) = match self {
            EnvBatch::DoubleInt(b) => (&b.px, &b.py, b.px.len() / b.envs.max(1)),
            EnvBatch::Delivery(b) => (&b.px, &b.py, delivery::AGENTS),
        };
        (0..n).map(|i| [px[e * n + i], py[e * n + i]]).collect()
    }
}

/// A batch given to another simulator than the one that made it: a bug of
/// the caller (every batch comes from its own `Env::initial`).
fn mismatch() -> ! {
    panic!("a batch of one simulator was given to another")
}
