//! The continuous simulators behind one interface, for the trainer and
//! the evaluation: an [`Env`] and its batch of environments ([`EnvBatch`]).
//! An enum rather than a trait object: each simulator keeps its own
//! struct-of-arrays batch, and a match per call costs nothing next to a
//! step of thousands of environments.

use crate::delivery::{self, Delivery};
use crate::double_int::{self, DoubleInt};
use crate::herding::{self, Herding};
use crate::rng::SplitMix64;

/// A continuous simulator.
#[derive(Clone, Debug, PartialEq)]
pub enum Env {
    DoubleInt(DoubleInt),
    Delivery(Delivery),
    Herding(Herding),
}

/// A batch of environments of one [`Env`].
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum EnvBatch {
    DoubleInt(double_int::Batch),
    Delivery(delivery::Batch),
    Herding(herding::Batch),
}

impl Env {
    pub fn agents(&self) -> usize {
        match self {
            Env::DoubleInt(d) => d.agents,
            Env::Delivery(_) => delivery::AGENTS,
            Env::Herding(_) => herding::HERDERS,
        }
    }

    /// The simulator and its version (its `VERSION`), for benchmark
    /// records: results of different versions are not comparable.
    pub fn version(&self) -> String {
        match self {
            Env::DoubleInt(_) => format!("double_int v{}", double_int::VERSION),
            Env::Delivery(d) => format!(
                "delivery {}{}{}{} v{}",
                d.variant.name(),
                if d.relative { " relative" } else { "" },
                if d.clearance { " clearance" } else { "" },
                if d.separation { " separation" } else { "" },
                delivery::VERSION
            ),
            Env::Herding(h) => format!(
                "herding {}{} v{}",
                h.variant.name(),
                if h.relative { " relative" } else { "" },
                herding::VERSION
            ),
        }
    }

    /// Width of the signal vector.
    pub fn signal_dim(&self) -> usize {
        match self {
            Env::DoubleInt(d) => d.signal_dim(),
            Env::Delivery(d) => d.signal_dim(),
            Env::Herding(h) => h.signal_dim(),
        }
    }

    /// A scale per signal number that brings it to about ±1.
    pub fn signal_scales(&self) -> Vec<f32> {
        match self {
            Env::DoubleInt(d) => d.signal_scales(),
            Env::Delivery(d) => d.signal_scales(),
            Env::Herding(h) => h.signal_scales(),
        }
    }

    /// Steps per training episode.
    pub fn train_horizon(&self) -> usize {
        match self {
            Env::DoubleInt(_) => double_int::TRAIN_HORIZON,
            Env::Delivery(_) => delivery::TRAIN_HORIZON,
            Env::Herding(_) => herding::TRAIN_HORIZON,
        }
    }

    /// Steps per evaluation episode.
    pub fn eval_horizon(&self) -> usize {
        match self {
            Env::DoubleInt(d) => d.eval_horizon(),
            Env::Delivery(_) => delivery::EVAL_HORIZON,
            Env::Herding(_) => herding::EVAL_HORIZON,
        }
    }

    /// Evaluation initial states: the task as posed, environment `e` from
    /// its own stream of `seed`.
    pub fn initial(&self, envs: usize, seed: u64) -> EnvBatch {
        match self {
            Env::DoubleInt(d) => EnvBatch::DoubleInt(d.initial(envs, seed)),
            Env::Delivery(d) => EnvBatch::Delivery(d.initial(envs, seed)),
            Env::Herding(h) => EnvBatch::Herding(h.initial(envs, seed)),
        }
    }

    /// Training initial states, drawn as [`Env::reset`] draws them: the
    /// same as [`Env::initial`] except for Herding, which trains from a
    /// mixture of starts at every stage of its task.
    pub fn training_initial(&self, envs: usize, seed: u64) -> EnvBatch {
        match self {
            Env::Herding(h) => EnvBatch::Herding(h.training_initial(envs, seed)),
            _ => self.initial(envs, seed),
        }
    }

    pub fn reset(&self, b: &mut EnvBatch, e: usize, rng: &mut SplitMix64) {
        match (self, b) {
            (Env::DoubleInt(d), EnvBatch::DoubleInt(b)) => d.reset(b, e, rng),
            (Env::Delivery(d), EnvBatch::Delivery(b)) => d.reset(b, e, rng),
            (Env::Herding(h), EnvBatch::Herding(b)) => h.reset(b, e, rng),
            _ => mismatch(),
        }
    }

    /// One step of every environment (`actions[env · agents + agent]`).
    pub fn step(&self, b: &mut EnvBatch, actions: &[u8], threads: usize) {
        match (self, b) {
            (Env::DoubleInt(d), EnvBatch::DoubleInt(b)) => d.step(b, actions, threads),
            (Env::Delivery(d), EnvBatch::Delivery(b)) => d.step(b, actions, threads),
            (Env::Herding(h), EnvBatch::Herding(b)) => h.step(b, actions, threads),
            _ => mismatch(),
        }
    }

    pub fn signals(&self, b: &EnvBatch, e: usize, out: &mut [f32]) {
        match (self, b) {
            (Env::DoubleInt(d), EnvBatch::DoubleInt(b)) => d.signals(b, e, out),
            (Env::Delivery(d), EnvBatch::Delivery(b)) => d.signals(b, e, out),
            (Env::Herding(h), EnvBatch::Herding(b)) => h.signals(b, e, out),
            _ => mismatch(),
        }
    }

    pub fn terminated(&self, b: &EnvBatch, e: usize) -> bool {
        match (self, b) {
            (Env::DoubleInt(d), EnvBatch::DoubleInt(b)) => d.terminated(b, e),
            (Env::Delivery(d), EnvBatch::Delivery(b)) => d.terminated(b, e),
            (Env::Herding(h), EnvBatch::Herding(b)) => h.terminated(b, e),
            _ => mismatch(),
        }
    }

    /// The agents of environment `e` whose own state ends the episode (in
    /// a box, out of bounds, in the no-fly zone, colliding where that
    /// ends it): who crashed, empty exactly when it goes on.
    pub fn crashed_agents(&self, b: &EnvBatch, e: usize) -> Vec<usize> {
        (0..self.agents())
            .filter(|&i| match (self, b) {
                (Env::DoubleInt(d), EnvBatch::DoubleInt(b)) => d.agent_out(b, e, i),
                (Env::Delivery(d), EnvBatch::Delivery(b)) => d.agent_out(b, e, i),
                (Env::Herding(h), EnvBatch::Herding(b)) => h.agent_out(b, e, i),
                _ => mismatch(),
            })
            .collect()
    }
}

impl EnvBatch {
    /// Environment `e` alone, as a batch of one.
    pub fn single(&self, e: usize) -> EnvBatch {
        self.repeat(e, 1)
    }

    /// Environment `e`, `copies` times (a sample-based planner's rollouts
    /// from one state).
    pub fn repeat(&self, e: usize, copies: usize) -> EnvBatch {
        fn tile<T: Clone>(v: &[T], e: usize, n: usize, copies: usize) -> Vec<T> {
            (0..copies)
                .flat_map(|_| v[e * n..][..n].iter().cloned())
                .collect()
        }
        match self {
            EnvBatch::DoubleInt(b) => {
                let n = b.px.len() / b.envs.max(1);
                EnvBatch::DoubleInt(double_int::Batch {
                    envs: copies,
                    px: tile(&b.px, e, n, copies),
                    py: tile(&b.py, e, n, copies),
                    vx: tile(&b.vx, e, n, copies),
                    vy: tile(&b.vy, e, n, copies),
                })
            }
            EnvBatch::Delivery(b) => {
                let (n, t) = (delivery::AGENTS, delivery::DRONES);
                EnvBatch::Delivery(delivery::Batch {
                    envs: copies,
                    px: tile(&b.px, e, n, copies),
                    py: tile(&b.py, e, n, copies),
                    vx: tile(&b.vx, e, n, copies),
                    vy: tile(&b.vy, e, n, copies),
                    tx: tile(&b.tx, e, t, copies),
                    ty: tile(&b.ty, e, t, copies),
                    jumps: tile(&b.jumps, e, 1, copies),
                })
            }
            EnvBatch::Herding(b) => {
                let (n, k) = (herding::HERDERS, herding::SHEEP);
                EnvBatch::Herding(herding::Batch {
                    envs: copies,
                    sx: tile(&b.sx, e, k, copies),
                    sy: tile(&b.sy, e, k, copies),
                    px: tile(&b.px, e, n, copies),
                    py: tile(&b.py, e, n, copies),
                    vx: tile(&b.vx, e, n, copies),
                    vy: tile(&b.vy, e, n, copies),
                })
            }
        }
    }

    /// Overwrites environment `to` with environment `e` of `from` (a
    /// snapshot taken with [`EnvBatch::single`]). Returns false, changing
    /// nothing, when the batches are of different simulators or an index
    /// is out of range.
    pub fn set_env(&mut self, to: usize, from: &EnvBatch, e: usize) -> bool {
        fn put<T: Clone>(dst: &mut [T], to: usize, src: &[T], e: usize, n: usize) -> bool {
            match (
                dst.get_mut(to * n..(to + 1) * n),
                src.get(e * n..(e + 1) * n),
            ) {
                (Some(d), Some(s)) => {
                    d.clone_from_slice(s);
                    true
                }
                _ => false,
            }
        }
        match (self, from) {
            (EnvBatch::DoubleInt(d), EnvBatch::DoubleInt(s)) => {
                let n = d.px.len() / d.envs.max(1);
                if n == 0 || s.px.len() / s.envs.max(1) != n || to >= d.envs || e >= s.envs {
                    return false;
                }
                put(&mut d.px, to, &s.px, e, n)
                    && put(&mut d.py, to, &s.py, e, n)
                    && put(&mut d.vx, to, &s.vx, e, n)
                    && put(&mut d.vy, to, &s.vy, e, n)
            }
            (EnvBatch::Delivery(d), EnvBatch::Delivery(s)) => {
                let (n, t) = (delivery::AGENTS, delivery::DRONES);
                if to >= d.envs || e >= s.envs {
                    return false;
                }
                put(&mut d.px, to, &s.px, e, n)
                    && put(&mut d.py, to, &s.py, e, n)
                    && put(&mut d.vx, to, &s.vx, e, n)
                    && put(&mut d.vy, to, &s.vy, e, n)
                    && put(&mut d.tx, to, &s.tx, e, t)
                    && put(&mut d.ty, to, &s.ty, e, t)
                    && put(&mut d.jumps, to, &s.jumps, e, 1)
            }
            (EnvBatch::Herding(d), EnvBatch::Herding(s)) => {
                let (n, k) = (herding::HERDERS, herding::SHEEP);
                if to >= d.envs || e >= s.envs {
                    return false;
                }
                put(&mut d.sx, to, &s.sx, e, k)
                    && put(&mut d.sy, to, &s.sy, e, k)
                    && put(&mut d.px, to, &s.px, e, n)
                    && put(&mut d.py, to, &s.py, e, n)
                    && put(&mut d.vx, to, &s.vx, e, n)
                    && put(&mut d.vy, to, &s.vy, e, n)
            }
            _ => false,
        }
    }

    /// Each agent's position in environment `e` (the agents the policy
    /// commands; Herding's sheep are in [`EnvBatch::others`]).
    pub fn positions(&self, e: usize) -> Vec<[f32; 2]> {
        let (px, py, n) = match self {
            EnvBatch::DoubleInt(b) => (&b.px, &b.py, b.px.len() / b.envs.max(1)),
            EnvBatch::Delivery(b) => (&b.px, &b.py, delivery::AGENTS),
            EnvBatch::Herding(b) => (&b.px, &b.py, herding::HERDERS),
        };
        (0..n).map(|i| [px[e * n + i], py[e * n + i]]).collect()
    }

    /// What else moves in environment `e`, for pictures: Herding's sheep,
    /// Delivery's target centres (they jump), nothing for the double
    /// integrator.
    pub fn others(&self, e: usize) -> Vec<[f32; 2]> {
        let (x, y, n) = match self {
            EnvBatch::DoubleInt(_) => return Vec::new(),
            EnvBatch::Delivery(b) => (&b.tx, &b.ty, delivery::DRONES),
            EnvBatch::Herding(b) => (&b.sx, &b.sy, herding::SHEEP),
        };
        (0..n).map(|k| [x[e * n + k], y[e * n + k]]).collect()
    }
}

/// A batch given to another simulator than the one that made it: a bug of
/// the caller (every batch comes from its own `Env::initial`).
fn mismatch() -> ! {
    panic!("a batch of one simulator was given to another")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variant::Variant;

    /// Who crashed on the double integrator and Herding, by hand: two of
    /// three agents 0.3 apart in the open (closer than 0.4) both end the
    /// episode, the third, clear, does not; herder 1 at (0.2, −2), 0.2
    /// from the wall at x = 0 (less than its radius 0.41), ends it alone.
    #[test]
    fn crashed_agents_by_hand_on_the_double_integrator_and_herding() {
        let env = Env::DoubleInt(double_int::DoubleInt::new(3, 1));
        let b = EnvBatch::DoubleInt(double_int::Batch {
            envs: 1,
            px: vec![4.0, 4.3, -4.0],
            py: vec![0.0, 0.0, -1.0],
            vx: vec![0.0; 3],
            vy: vec![0.0; 3],
        });
        assert_eq!(env.crashed_agents(&b, 0), [0, 1]);
        assert!(env.terminated(&b, 0));
        let env = Env::Herding(herding::Herding::new(Variant::Sim));
        let b = EnvBatch::Herding(herding::Batch {
            envs: 1,
            sx: vec![-3.0, -3.0, -2.0],
            sy: vec![-3.0, 0.0, 3.0],
            px: vec![3.0, 0.2],
            py: vec![0.0, -2.0],
            vx: vec![0.0; 2],
            vy: vec![0.0; 2],
        });
        assert_eq!(env.crashed_agents(&b, 0), [1]);
        assert!(env.terminated(&b, 0));
    }

    /// Every copy of a repeated environment is the environment: the same
    /// signals as environment 2 stepped inside its own four-environment
    /// batch (not through `repeat`), after the same steps (Delivery's
    /// target jumps included).
    #[test]
    fn repeated_environments_are_the_environment() {
        let envs = [
            Env::DoubleInt(double_int::DoubleInt::new(2, 3)),
            Env::Delivery(delivery::Delivery::new(Variant::Sim)),
            Env::Herding(herding::Herding::new(Variant::Sim)),
        ];
        for env in envs {
            let mut batch = env.initial(4, 9);
            let mut many = batch.repeat(2, 3);
            let (mut a, mut b) = (vec![0.0; env.signal_dim()], vec![0.0; env.signal_dim()]);
            let n = env.agents();
            for step in 0..40u8 {
                for k in 0..3 {
                    env.signals(&batch, 2, &mut a);
                    env.signals(&many, k, &mut b);
                    assert_eq!(a, b, "{} copy {k} step {step}", env.version());
                }
                let act: Vec<u8> = (0..n).map(|i| (step / 5 + i as u8) % 9).collect();
                env.step(&mut batch, &act.repeat(4), 1);
                env.step(&mut many, &act.repeat(3), 1);
            }
        }
    }

    /// An environment overwritten with another batch's environment steps
    /// as that environment does in its own batch, and the environments
    /// beside it step as if nothing had been written; a snapshot of
    /// another simulator or an index out of range changes nothing.
    #[test]
    fn a_written_environment_is_the_environment_it_copies() {
        let envs = [
            Env::DoubleInt(double_int::DoubleInt::new(2, 3)),
            Env::Delivery(delivery::Delivery::new(Variant::Sim)),
            Env::Herding(herding::Herding::new(Variant::Sim)),
        ];
        let other = Env::DoubleInt(double_int::DoubleInt::new(1, 1)).initial(1, 5);
        for env in envs {
            let source = env.initial(4, 77);
            let mut written = env.initial(4, 9);
            let mut untouched = env.initial(4, 9);
            let mut source_run = env.initial(4, 77);
            let dim = env.signal_dim();
            let mut before = vec![0.0; dim];
            env.signals(&written, 1, &mut before);
            assert!(
                !written.set_env(4, &source.single(3), 0),
                "{}",
                env.version()
            );
            assert!(
                !written.set_env(1, &source.single(3), 1),
                "{}",
                env.version()
            );
            if !matches!(env, Env::DoubleInt(_)) {
                assert!(!written.set_env(1, &other, 0), "{}", env.version());
            }
            let mut after = vec![0.0; dim];
            env.signals(&written, 1, &mut after);
            assert_eq!(
                before,
                after,
                "{}: a refused write changed the batch",
                env.version()
            );
            assert!(
                written.set_env(1, &source.single(3), 0),
                "{}",
                env.version()
            );
            let (mut a, mut b) = (vec![0.0; dim], vec![0.0; dim]);
            let n = env.agents();
            for step in 0..40u8 {
                env.signals(&written, 1, &mut a);
                env.signals(&source_run, 3, &mut b);
                assert_eq!(
                    a,
                    b,
                    "{} step {step}: the written environment",
                    env.version()
                );
                for k in [0, 2, 3] {
                    env.signals(&written, k, &mut a);
                    env.signals(&untouched, k, &mut b);
                    assert_eq!(
                        a,
                        b,
                        "{} step {step}: environment {k} beside it",
                        env.version()
                    );
                }
                let act: Vec<u8> = (0..n).map(|i| (step / 5 + i as u8) % 9).collect();
                for batch in [&mut written, &mut untouched, &mut source_run] {
                    env.step(batch, &act.repeat(4), 1);
                }
            }
        }
    }
}
