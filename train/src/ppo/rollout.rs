//! The rollout batch: what one iteration's `envs × steps` transitions
//! recorded, laid out so every later phase reads it by `(env, step)`
//! instead of by index arithmetic.
//!
//! States are numbered as *rows*: row `e·(T+1) + t` is environment `e`'s
//! state `x_t` (`t ≤ T`, the state after the last step included), and
//! after those, row `E·(T+1) + e·T + t` is the final state of transition
//! `t` when that transition ended an episode (the simulator resets the
//! environment at once, so `x_{t+1}` is already the next episode's start).
//! Critic queries and proposition values are taken per row.

use dvg_runtime::MAX_AGENTS;

/// How a transition ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum End {
    /// The episode goes on.
    No,
    /// A terminating event (obstacle, out of bounds, collision).
    Done,
    /// The training horizon.
    Truncated,
}

/// A state the targets read: `x_t` of an environment, or the final state
/// of its transition `t` when that transition ended the episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Row {
    State { env: usize, t: usize },
    Final { env: usize, t: usize },
}

/// What one transition recorded besides its states and actions.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Transition {
    /// The behaviour policy's log-probability of each agent's action
    /// (the joint action's is their sum; agents past the team's are 0).
    pub logp: [f32; MAX_AGENTS],
    pub end: End,
    /// The PPO and LCRL baselines' reward (unused by VDPPO).
    pub reward: f32,
}

/// One iteration's experience.
pub(crate) struct Rollout {
    pub envs: usize,
    /// Transitions per environment (`T`).
    pub steps: usize,
    /// Numbers in a state's signal vector.
    pub dim: usize,
    pub agents: usize,
    /// Signals of every row.
    signals: Vec<f32>,
    /// The LCRL baseline's automaton state at every row (0 otherwise).
    automaton: Vec<u32>,
    /// Per transition, each agent's action.
    actions: Vec<u8>,
    transitions: Vec<Transition>,
}

impl Rollout {
    pub fn new(envs: usize, steps: usize, dim: usize, agents: usize) -> Self {
        let rows = envs * (steps + 1) + envs * steps;
        Rollout {
            envs,
            steps,
            dim,
            agents,
            signals: vec![0.0; rows * dim],
            automaton: vec![0; rows],
            actions: vec![0; envs * steps * agents],
            transitions: vec![
                Transition {
                    logp: [0.0; MAX_AGENTS],
                    end: End::No,
                    reward: 0.0,
                };
                envs * steps
            ],
        }
    }

    /// Transitions in the batch (`E·T`): a sample index `i` is `e·T + t`.
    pub fn samples(&self) -> usize {
        self.envs * self.steps
    }

    /// `(env, step)` of sample `i`.
    pub fn sample(&self, i: usize) -> (usize, usize) {
        (i / self.steps, i % self.steps)
    }

    /// The sample index `e·T + t` of a transition.
    fn sample_index(&self, env: usize, t: usize) -> usize {
        env * self.steps + t
    }

    /// Rows in the batch: every state, then every transition's final state.
    pub fn rows(&self) -> usize {
        self.envs * (self.steps + 1) + self.envs * self.steps
    }

    /// The row's number (see the module doc).
    pub fn row_index(&self, row: Row) -> usize {
        match row {
            Row::State { env, t } => env * (self.steps + 1) + t,
            Row::Final { env, t } => self.envs * (self.steps + 1) + self.sample_index(env, t),
        }
    }

    /// The row with number `index`.
    pub fn row_at(&self, index: usize) -> Row {
        let states = self.envs * (self.steps + 1);
        if index < states {
            Row::State {
                env: index / (self.steps + 1),
                t: index % (self.steps + 1),
            }
        } else {
            let (env, t) = self.sample(index - states);
            Row::Final { env, t }
        }
    }

    pub fn signals(&self, row: Row) -> &[f32] {
        &self.signals[self.row_index(row) * self.dim..][..self.dim]
    }

    pub fn signals_mut(&mut self, row: Row) -> &mut [f32] {
        let at = self.row_index(row) * self.dim;
        &mut self.signals[at..][..self.dim]
    }

    /// The automaton state at the row (the LCRL baseline).
    pub fn automaton(&self, row: Row) -> usize {
        self.automaton[self.row_index(row)] as usize
    }

    pub fn set_automaton(&mut self, row: Row, q: usize) {
        let at = self.row_index(row);
        self.automaton[at] = q as u32;
    }

    pub fn actions(&self, env: usize, t: usize) -> &[u8] {
        &self.actions[self.sample_index(env, t) * self.agents..][..self.agents]
    }

    pub fn actions_mut(&mut self, env: usize, t: usize) -> &mut [u8] {
        let at = self.sample_index(env, t) * self.agents;
        &mut self.actions[at..][..self.agents]
    }

    /// Step `t`'s actions of every environment, in environment order (what
    /// the simulator's `step` takes).
    pub fn step_actions(&self, t: usize) -> Vec<u8> {
        (0..self.envs)
            .flat_map(|e| self.actions(e, t).iter().copied())
            .collect()
    }

    pub fn transition(&self, env: usize, t: usize) -> &Transition {
        &self.transitions[self.sample_index(env, t)]
    }

    pub fn transition_mut(&mut self, env: usize, t: usize) -> &mut Transition {
        let k = self.sample_index(env, t);
        &mut self.transitions[k]
    }

    pub fn end(&self, env: usize, t: usize) -> End {
        self.transition(env, t).end
    }

    /// How every transition of environment `env` ended, in order.
    pub fn ends(&self, env: usize) -> Vec<End> {
        (0..self.steps).map(|t| self.end(env, t)).collect()
    }

    /// The rewards of environment `env`'s transitions, in order.
    pub fn rewards(&self, env: usize) -> Vec<f32> {
        (0..self.steps)
            .map(|t| self.transition(env, t).reward)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rows number states first, then final states, each once.
    #[test]
    fn rows_are_numbered_once_each_and_round_trip() {
        let b = Rollout::new(3, 4, 2, 1);
        let mut seen = vec![false; b.rows()];
        for env in 0..3 {
            for t in 0..=4 {
                let row = Row::State { env, t };
                let i = b.row_index(row);
                assert!(!seen[i]);
                seen[i] = true;
                assert_eq!(b.row_at(i), row);
            }
            for t in 0..4 {
                let row = Row::Final { env, t };
                let i = b.row_index(row);
                assert!(i >= 15, "final rows come after the 3 × 5 states");
                assert!(!seen[i]);
                seen[i] = true;
                assert_eq!(b.row_at(i), row);
            }
        }
        assert!(seen.iter().all(|&s| s));
    }
}
