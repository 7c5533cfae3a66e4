//! The targets phase's pieces: the λ-returns of a node's Bellman operator
//! (VDPPO) and of a reward (the PPO baseline) over one environment's
//! sequence of transitions, the critic's Values at the rows the targets
//! read, the propositions' values at every row, and the reader that
//! walks a node's expressions along a trajectory (docs/design.md,
//! "Bellman targets").

use dvgc::dvg::NodeKind;

use super::rollout::{End, Rollout, Row};
use crate::task::{Reader, Task};

/// The λ-return of one node's Bellman operator over a sequence of
/// transitions, computed backwards (docs/design.md, "Training"). `r[t]`, `q[t]` are the
/// node's reach and avoid values at `x_t`, `v[t]` the critic at `x_t`
/// (`v[T]` at the last state), `vnext[t]` the next loop member's Value at
/// `x_{t+1}` (loops only), `end[t]` how transition `t` ended with, for
/// ends, `last[t]` the Value to continue from (terminal Value after `Done`,
/// the critic at the final state after `Truncated`).
pub struct Sequence<'a> {
    pub kind: NodeKind,
    pub r: &'a [f32],
    pub q: &'a [f32],
    pub v: &'a [f32],
    pub vnext: &'a [f32],
    pub end: &'a [End],
    pub last: &'a [f32],
}

/// How a loop member's Value is backed up (docs/design.md, "The
/// discounted loop operator rewards dwelling in a target").
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum LoopOperator {
    /// The paper's: `(1−γ)·min(r, q) + γ·min(q, max(min(r, V_next⁺),
    /// V⁺))`. Its running term pays `min(r, q)` while the member stays
    /// the member, so dwelling in the target is worth 1 for every γ < 1
    /// whether the other targets can be reached or not.
    Paper,
    /// Paid on moving on, as Büchi acceptance with two discounts: `min(q,
    /// max(min(r, (1−γ_B)·r + γ_B·V_next⁺), −(1−γ)·c + γ·V⁺))` — moving
    /// on to the next member at the target earns `(1−γ_B)·r` and
    /// discounts the next member by `γ_B`; waiting (staying the member)
    /// costs `(1−γ)·c` a step (`wait`, `c ≤ 1`). Dwelling is worth only
    /// what moving on is, and a member whose target cannot be reached is
    /// worth `−c`: below 1, waiting safely for ever is worth more than a
    /// crash (−1), so safety is learned before any target is (at `c = 1`
    /// both are −1 and a crash costs nothing until a transition is
    /// learned); above `(1−γ_B)/γ_B`, one transition then none is still
    /// worth less than 0. No Value in
    /// a running term: a `max(γ, γ_B)`-contraction. A cycle of legs of
    /// `L` steps is worth more than 0 when `γ^L·(1−γ_B) > 1−γ^L`, so
    /// `γ_B` must leave the legs' waiting cost below the transition's
    /// pay; the smaller `γ_B`, the fewer members ahead a Value looks.
    Transition { gamma: f32, wait: f32 },
}

/// Bellman λ-returns `G_t` for `t < T`.
pub fn bellman_targets(s: &Sequence, gamma: f32, lambda: f32, loops: LoopOperator) -> Vec<f32> {
    let n = s.end.len();
    let mut g = vec![0.0f32; n];
    let mut next_g = s.v[n];
    for t in (0..n).rev() {
        let y = match s.end[t] {
            End::Done | End::Truncated => s.last[t],
            End::No if t + 1 == n => s.v[n],
            End::No => (1.0 - lambda) * s.v[t + 1] + lambda * next_g,
        };
        let (r, q) = (s.r[t], s.q[t]);
        g[t] = match s.kind {
            NodeKind::Avoid => (1.0 - gamma) * q + gamma * q.min(y),
            NodeKind::ReachAvoid => (1.0 - gamma) * r + gamma * r.max(q.min(y)),
            NodeKind::ReachAvoidLoop => match loops {
                LoopOperator::Paper => {
                    (1.0 - gamma) * r.min(q) + gamma * q.min(r.min(s.vnext[t]).max(y))
                }
                LoopOperator::Transition {
                    gamma: gamma_b,
                    wait,
                } => {
                    let move_on = r.min((1.0 - gamma_b) * r + gamma_b * s.vnext[t]);
                    let wait = -(1.0 - gamma) * wait + gamma * y;
                    q.min(move_on.max(wait))
                }
            },
        };
        next_g = g[t];
    }
    g
}

/// GAE-style λ-returns of a reward (the PPO baseline): `Done` stops the
/// return, `Truncated` bootstraps from `last[t]`.
pub fn reward_targets(
    reward: &[f32],
    v: &[f32],
    end: &[End],
    last: &[f32],
    gamma: f32,
    lambda: f32,
) -> Vec<f32> {
    let n = end.len();
    let mut g = vec![0.0f32; n];
    let mut next_g = v[n];
    for t in (0..n).rev() {
        let y = match end[t] {
            End::Done => 0.0,
            End::Truncated => last[t],
            End::No if t + 1 == n => v[n],
            End::No => (1.0 - lambda) * v[t + 1] + lambda * next_g,
        };
        g[t] = reward[t] + gamma * y;
        next_g = g[t];
    }
    g
}

/// The critic's Value (clamped to [-1, 1]) at every row and node the
/// targets read: for each environment, its states `x_0..x_T` and the
/// final states of its truncated transitions, at each node it reads.
pub(crate) struct CriticValues {
    /// Per environment, the nodes its targets read, its own node first
    /// (the PPO baseline: the one critic, as node 0).
    pub reads: Vec<Vec<usize>>,
    /// Per environment, where its states' Values start.
    state_start: Vec<usize>,
    /// Per transition, where its final state's Values start (truncated
    /// transitions only).
    final_start: Vec<Option<usize>>,
    steps: usize,
    values: Vec<f32>,
}

impl CriticValues {
    /// The `(row, node)` pairs to ask the critic, in the order
    /// [`CriticValues::new`] expects their answers.
    pub fn queries(batch: &Rollout, reads: &[Vec<usize>]) -> Vec<(Row, usize)> {
        let mut q = Vec::new();
        for (env, read) in reads.iter().enumerate() {
            for t in 0..=batch.steps {
                q.extend(read.iter().map(|&n| (Row::State { env, t }, n)));
            }
            for t in 0..batch.steps {
                if batch.end(env, t) == End::Truncated {
                    q.extend(read.iter().map(|&n| (Row::Final { env, t }, n)));
                }
            }
        }
        q
    }

    /// Takes the critic's answers to [`CriticValues::queries`].
    pub fn new(batch: &Rollout, reads: Vec<Vec<usize>>, values: Vec<f32>) -> Self {
        let mut state_start = Vec::with_capacity(batch.envs);
        let mut final_start = vec![None; batch.samples()];
        let mut at = 0;
        for (env, read) in reads.iter().enumerate() {
            state_start.push(at);
            at += (batch.steps + 1) * read.len();
            for t in 0..batch.steps {
                if batch.end(env, t) == End::Truncated {
                    final_start[env * batch.steps + t] = Some(at);
                    at += read.len();
                }
            }
        }
        CriticValues {
            reads,
            state_start,
            final_start,
            steps: batch.steps,
            values,
        }
    }

    /// The Value of the `j`-th node environment `env` reads at `x_t`.
    pub fn at_state(&self, env: usize, t: usize, j: usize) -> f32 {
        self.values[self.state_start[env] + t * self.reads[env].len() + j]
    }

    /// The Value of the `j`-th node `env` reads at the final state of its
    /// transition `t`, when that transition was truncated.
    pub fn at_final(&self, env: usize, t: usize, j: usize) -> Option<f32> {
        self.final_start[env * self.steps + t].map(|s| self.values[s + j])
    }
}

/// The propositions' values at every row (VDPPO; final rows only where the
/// transition ended).
pub(crate) struct PropValues {
    count: usize,
    values: Vec<f32>,
    /// Terminal rows score the spec's safety obligations as held
    /// (`Config::safety_warmup`, while it lasts).
    obligations_held: bool,
}

impl PropValues {
    pub fn new(task: &Task, batch: &Rollout, vdppo: bool, obligations_held: bool) -> Self {
        let count = task.props.len();
        let mut values = vec![0.0f32; batch.rows() * count];
        if vdppo {
            for (index, out) in values.chunks_exact_mut(count.max(1)).enumerate() {
                let row = batch.row_at(index);
                if let Row::Final { env, t } = row {
                    if batch.end(env, t) == End::No {
                        continue;
                    }
                }
                let s = batch.signals(row);
                for (o, code) in out.iter_mut().zip(&task.props) {
                    *o = dvg_runtime::vm::run(code, s);
                }
            }
        }
        PropValues {
            count,
            values,
            obligations_held,
        }
    }

    pub fn at(&self, batch: &Rollout, row: Row, p: usize) -> f32 {
        self.values[batch.row_index(row) * self.count + p]
    }

    /// The Values every node takes at a terminal row (ended episodes).
    pub fn terminal_values(&self, task: &Task, batch: &Rollout, row: Row) -> Vec<f32> {
        task.terminal_values(&|p| self.at(batch, row, p), self.obligations_held)
    }
}

/// A node's reads along environment `env`'s trajectory from step `t`.
pub(crate) struct Along<'a> {
    pub task: &'a Task,
    pub batch: &'a Rollout,
    pub values: &'a CriticValues,
    pub props: &'a PropValues,
    pub env: usize,
    pub t: usize,
    /// Terminal Values at the final state when transition `t` ended.
    pub terminal: Option<&'a [f32]>,
}

impl Along<'_> {
    /// Where `shift` steps ahead lands: a state, or the final state of the
    /// transition that ended the episode first.
    fn at(&self, shift: usize) -> Row {
        let (env, steps) = (self.env, self.batch.steps);
        let mut t = self.t;
        for _ in 0..shift {
            if t >= steps {
                return Row::State { env, t: steps };
            }
            match self.batch.end(env, t) {
                End::No => t += 1,
                _ => return Row::Final { env, t },
            }
        }
        Row::State { env, t }
    }
}

impl Reader for Along<'_> {
    fn prop(&self, p: usize, shift: usize) -> f32 {
        self.props.at(self.batch, self.at(shift), p)
    }

    fn value(&self, node: usize, shift: usize) -> f32 {
        let Some(j) = self.values.reads[self.env].iter().position(|&n| n == node) else {
            return -1.0;
        };
        match self.at(shift) {
            Row::State { env, t } => self.values.at_state(env, t, j),
            row @ Row::Final { env, t } => match self.values.at_final(env, t, j) {
                Some(v) => v,
                None => {
                    if t == self.t {
                        if let Some(tv) = self.terminal {
                            return tv[node];
                        }
                    }
                    self.props.terminal_values(self.task, self.batch, row)[node]
                }
            },
        }
    }
}
