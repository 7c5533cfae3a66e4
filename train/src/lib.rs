//! dvg-train: training on the continuous simulators — VDPPO and the PPO
//! and LCRL baselines (docs/design.md, "Training"; [`lcrl`]), their
//! configuration, checkpoints and training curves. [`ppo`] is one iteration as named
//! phases; [`eval`] runs a checkpoint through the runtime's executive;
//! [`export`] quantises a checkpoint's networks for the blob.

pub mod ceiling;
pub mod dense;
pub mod eval;
pub mod lcrl;
pub mod lstm;
pub mod mlp;
pub mod mppi;
#[cfg(feature = "plot")]
pub mod plot;
pub mod ppo;
pub mod ppo_lstm;
pub mod task;

use serde::{Deserialize, Serialize};

use dvgc::blob::node_views::NodeViews;
use dvgc::blob::views::AgentViews;
use dvgc::dvg::Dvg;
use dvgc::spec::Spec;
use mlp::Mlp;
use task::Task;

/// Why training could not start or go on.
#[derive(Debug, thiserror::Error)]
pub enum TrainError {
    #[error(
        "environment `{0}` is a grid world, which has no simulator to train on: `dvgc solve` computes its Values exactly"
    )]
    NoSimulator(String),
    #[error("the spec's state layout has {0} numbers but the simulator writes {1}")]
    Layout(usize, usize),
    #[error("{0}")]
    Proposition(String),
    #[error("config: {0}")]
    Config(String),
    #[error("checkpoint: {0}")]
    Checkpoint(String),
    #[error("snapshot: {0}")]
    Snapshot(String),
    #[error("the DVG has tableau groups (a scoped pattern outside the Value Decomposition Rules' shapes), which VDPPO does not train; exact DP solves such a spec on a grid")]
    TableauGroups,
}

/// Which learner.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algo {
    /// One actor and critic over all DVG nodes, Bellman targets per node.
    Vdppo,
    /// One policy without decomposition, the spec's robustness as reward.
    Ppo,
    /// The LCRL baseline: one policy on the product with the spec's
    /// Büchi automaton, paid on accepting transitions ([`lcrl`]).
    Lcrl,
    /// The TL-MPPI baseline: a planner, not trained ([`mppi`]); settings
    /// naming it are refused by training.
    Mppi,
    /// The PPO-LSTM baseline: PPO's reward, a recurrent trunk
    /// ([`ppo_lstm`]).
    #[serde(rename = "ppo-lstm")]
    PpoLstm,
}

impl Algo {
    /// The name settings, records and output folders use.
    pub fn name(self) -> &'static str {
        match self {
            Algo::Vdppo => "vdppo",
            Algo::Ppo => "ppo",
            Algo::Lcrl => "lcrl",
            Algo::Mppi => "mppi",
            Algo::PpoLstm => "ppo-lstm",
        }
    }
}

/// LCRL's share of automaton moves chosen uniformly during training
/// (`automaton_epsilon` unset).
pub const DEFAULT_AUTOMATON_EPSILON: f32 = 0.05;

/// Training settings; defaults are the authors' (docs/design.md), a TOML file
/// may override any of them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    pub algo: Algo,
    pub seed: u64,
    /// Environment steps to train for.
    pub steps: u64,
    pub envs: usize,
    /// Steps per environment per iteration.
    pub rollout: usize,
    pub epochs: usize,
    pub minibatches: usize,
    pub actor_lr: f32,
    pub critic_lr: f32,
    pub gamma: f32,
    pub lambda: f32,
    pub clip: f32,
    pub entropy: f32,
    pub max_grad_norm: f32,
    pub hidden: Vec<usize>,
    pub threads: usize,
    /// Evaluate every this many environment steps (0: only at the end).
    pub eval_every: u64,
    /// Initial conditions of the periodic evaluations.
    pub eval_episodes: usize,
    /// VDPPO: normalise advantages per node instead of over the batch, so
    /// that nodes with small advantages (hard, far-from-done subtasks)
    /// weigh as much as the others.
    pub node_advantages: bool,
    /// With `node_advantages`: a node's advantage spread is taken as at
    /// least this share of the batch's.
    pub node_advantage_floor: f32,
    /// VDPPO: environments per node in proportion to 1 + the nodes that
    /// read its Value, instead of evenly.
    pub dependency_shares: bool,
    /// VDPPO: bound each node's avoid value by the Value of an Avoid node
    /// whose obligations are a subset of the node's (`V[n] ≤ V[G s]`,
    /// exact at γ = 1), so every node's targets see the safety critic's
    /// knowledge of danger, not only the node's own crashes.
    pub safety_bound: bool,
    /// With `safety_bound`: the bound never lowers a node's avoid value
    /// below this (e.g. 0.1, the dense obstacle predicate's value at a
    /// box edge), so a safety critic that is still pessimistic where its
    /// own policy is poor can mark states risky but not doomed. Left out
    /// of the written settings while unset.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub safety_bound_floor: Option<f32>,
    /// VDPPO: the value of the node one-hot's hot entry during training
    /// (folded into the exported first layer, which reads 1).
    pub node_input: f32,
    /// Return the checkpoint with the best success at the periodic
    /// evaluations (on initial conditions of their own seed, not the
    /// final evaluation's), the last one included, instead of the last.
    /// Needs `eval_every > 0`.
    pub keep_best: bool,
    /// Scale both learning rates linearly from their settings down to 0
    /// over `steps` (PPO's usual annealing), so the last iterations fine-
    /// tune instead of moving the policy as far as the first ones.
    /// Left out of the written settings while off, so settings written
    /// before it existed (and the benchmark's setup keys) stay the same.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub anneal_lr: bool,
    /// Steps a training episode lasts before it is truncated (unset: the
    /// simulator's training horizon, 100 steps on double_int). The
    /// baselines train on the evaluation horizon, so an episode is long
    /// enough for the task it is scored on.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub train_horizon: Option<usize>,
    /// LCRL: the share of automaton moves chosen uniformly among the
    /// enabled ones, not by the critic (unset:
    /// [`DEFAULT_AUTOMATON_EPSILON`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub automaton_epsilon: Option<f32>,
    /// VDPPO: the share of a node's training episodes that start where
    /// the executive entered the node on another node's rollout (its
    /// predecessor's target, at the arrival velocity) instead of at a
    /// reset; unset: none (`ppo::entry`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub entry_starts: Option<f32>,
    /// VDPPO: the share of environments re-apportioned as training goes
    /// in proportion to each node's recent critic error (the rest by the
    /// standing shares, even or `dependency_shares`), so the node at the
    /// frontier of a chain — its successors learned, itself not — trains
    /// on the most data (`ppo::shares`); unset: fixed shares.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub difficulty_shares: Option<f32>,
    /// VDPPO: the least share of environments the DVG's root node trains
    /// (with `difficulty_shares`, after the re-apportioning), the others
    /// scaled down alike. The dependency prior gives the root the least,
    /// yet it acts from every start (`ppo::shares`). Unset: no floor.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub root_share: Option<f32>,
    /// VDPPO: for the first this many environment steps an episode that
    /// ends (a crash) is scored as though the spec's safety obligations
    /// held at its last state — every node's avoid part taken as met
    /// there ([`task::Task::terminal_values`]) — so a crash costs a node
    /// only its reach value where it happens; after that they count as
    /// written. Why: while most episodes of a team crash within a few
    /// steps every crash scores −1 and the reach Values are flat under
    /// that noise (Delivery's first leg: 6 % with the obligation, 46 %
    /// without it, docs/train.md); reach first, then safety. Unset: the
    /// obligations count from the start. A node's own obligations are
    /// lifted from its reach expression too (a loop member's target
    /// `r_i ∧ q` scores as `r_i`: `TaskNode::reach_held`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub safety_warmup: Option<u64>,
    /// VDPPO: for the first this many environment steps every reach
    /// node's Value a node's reach part reads (its successors'; never an
    /// Avoid node's, so a guard `t ∧ V[G !c]` keeps its cost) is floored
    /// at a level that falls linearly from +1 to −1 over them
    /// ([`Config::successor_floor`]), so a node's reach target is at first
    /// its own predicate alone (`a ∧ V[next]` scores as `a`) and becomes
    /// the written one as the floor sinks below the learned Values. Why: a
    /// chain learns from its end — until a successor is learned its Value
    /// is −1 everywhere, `min(a, −1)` is flat, and the node cannot start
    /// towards its own target (a depth chain's first nodes wait for the
    /// last; docs/train.md, "Successor warm-up", for where it helps and
    /// where it costs). Unset: the Values count as learned from the start.
    /// Loop members' `V_next` is left as it is.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub successor_warmup: Option<u64>,
    /// The feedforward learners (VDPPO, PPO, LCRL): the actor's initial
    /// logit of every agent's stay action (no motion commanded) is this
    /// much above the others' (the last layer's bias), so an untrained
    /// policy mostly holds still, and keeps doing so wherever its
    /// advantages stay near zero. Why: on Delivery's safety alone
    /// (`G !(ac | ob | oob)`, seed 0) a near-uniform initial policy learns
    /// to keep 69 % of the starts safe in 5 M steps and its paths wander
    /// for metres, where braking and hovering keeps 96 % safe
    /// (sim/tests/delivery_braking.rs): where every action is as safe as
    /// the next the Avoid node's advantages are zero and its policy stays
    /// as random as it started. With the prior that run keeps 91 %, but
    /// training erodes the early safe policy, and on seed 1 the run
    /// without it ends higher (83 against 76 %; docs/train.md, "Stay
    /// prior"): no plan setting uses it. Unset: every action starts alike.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stay_prior: Option<f32>,
    /// VDPPO: every node's actor also climbs the Value of its Avoid node
    /// (the one `safety_bound` reads) along its own trajectories, with
    /// this weight on the normalised safety advantage. Why: a reach-avoid
    /// node's target never falls below its reach value, so where that
    /// value is flat (the next node still unlearned) a crash costs the
    /// node nothing and its policy has no reason to keep off an obstacle;
    /// the safety advantage is that reason. Unset: none.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub safety_advantage: Option<f32>,
    /// Teams: clip each agent's probability ratio apart, the loss the sum
    /// of the agents' clipped terms (MAPPO's), instead of the joint
    /// action's ratio clipped as one, under which each of N agents moves
    /// about 1/N as far per iteration as a lone agent
    /// (`ppo::update::clipped_policy_gradient`). The same as the joint
    /// ratio for one agent. Left out of the written settings while off.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub agent_ratios: bool,
    /// Teams: one actor network shared by every agent, each running it on
    /// its own view of the state (itself as agent 0, the others relabelled
    /// in turn; `dvgc::blob::views`), beside the node's and the agent's
    /// one-hots: what one agent learns (keeping off a box) then holds for
    /// all, where the joint actor learns it once per agent from other
    /// inputs. The critic stays joint. Left out of the written settings
    /// while off.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub shared_actor: bool,
    /// VDPPO: back loop members up by the transition-paid operator with
    /// this discount `γ_B` on moving on (`ppo::LoopOperator::Transition`),
    /// instead of the paper's, which rewards dwelling in a target. Unset:
    /// the paper's.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub loop_transition_gamma: Option<f32>,
    /// With `loop_transition_gamma`: the cost `c` of waiting, per
    /// `(1−γ)` of a step, so a member that never moves on is worth `−c`
    /// (unset: 1). Below 1, waiting safely is worth more than a crash.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub loop_wait_cost: Option<f32>,
    /// VDPPO: each node's networks read its own view of the state — the
    /// agents' state, the safety signals, and the signals of the node's
    /// goal and of the goals just after it (`dvgc::blob::node_views`) —
    /// beside the node one-hot, instead of the whole state, so a chain's
    /// input does not grow with its length and slot 0 is "my target" at
    /// every node. Not with `shared_actor`. Left out of the written
    /// settings while off.
    #[serde(skip_serializing_if = "std::ops::Not::not")]
    pub node_views: bool,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            algo: Algo::Vdppo,
            seed: 0,
            steps: 20_000_000,
            envs: 4096,
            rollout: 30,
            epochs: 2,
            minibatches: 4,
            actor_lr: 8e-4,
            critic_lr: 1e-3,
            gamma: 0.99,
            lambda: 0.95,
            clip: 0.1,
            entropy: 1.5e-2,
            max_grad_norm: 0.5,
            hidden: vec![128, 128],
            threads: std::thread::available_parallelism().map_or(2, |n| n.get()),
            eval_every: 2_000_000,
            eval_episodes: 64,
            node_advantages: false,
            node_advantage_floor: 0.25,
            dependency_shares: false,
            safety_bound: false,
            safety_bound_floor: None,
            node_input: 1.0,
            keep_best: false,
            anneal_lr: false,
            train_horizon: None,
            automaton_epsilon: None,
            entry_starts: None,
            difficulty_shares: None,
            root_share: None,
            safety_warmup: None,
            successor_warmup: None,
            stay_prior: None,
            safety_advantage: None,
            agent_ratios: false,
            shared_actor: false,
            loop_transition_gamma: None,
            loop_wait_cost: None,
            node_views: false,
        }
    }
}

impl Config {
    /// The floor under the Values a node's reach part reads after
    /// `env_steps` steps of training (`successor_warmup`): `1 − 2·s/W`
    /// while `s < W`, none after (nor when unset).
    pub fn successor_floor(&self, env_steps: u64) -> Option<f32> {
        let w = self.successor_warmup?;
        (env_steps < w).then(|| 1.0 - 2.0 * (env_steps as f64 / w as f64) as f32)
    }

    pub fn from_toml(text: &str) -> Result<Self, TrainError> {
        let c: Config = toml::from_str(text).map_err(|e| TrainError::Config(e.to_string()))?;
        c.check()?;
        Ok(c)
    }

    pub fn check(&self) -> Result<(), TrainError> {
        let bad = |m: &str| Err(TrainError::Config(m.into()));
        if self.envs == 0 || self.rollout == 0 || self.epochs == 0 || self.minibatches == 0 {
            return bad("envs, rollout, epochs and minibatches must be at least 1");
        }
        use dvg_runtime::networks::{MAX_LAYERS, MAX_WIDTH};
        if self.hidden.is_empty() || self.hidden.iter().any(|&h| h == 0 || h > MAX_WIDTH) {
            return Err(TrainError::Config(format!(
                "hidden layers must be 1 to {MAX_WIDTH} wide (the runtime's limit), at least one"
            )));
        }
        if self.hidden.len() + 1 > MAX_LAYERS {
            return Err(TrainError::Config(format!(
                "at most {} hidden layers (the runtime runs {MAX_LAYERS} layers)",
                MAX_LAYERS - 1
            )));
        }
        if !(0.0..=1.0).contains(&self.gamma) || !(0.0..=1.0).contains(&self.lambda) {
            return bad("gamma and lambda must be in [0, 1]");
        }
        if self.threads == 0 {
            return bad("threads must be at least 1");
        }
        if self.keep_best && self.eval_every == 0 {
            return bad("keep_best needs periodic evaluations: set eval_every > 0");
        }
        if self.algo == Algo::Mppi {
            return bad("algo = \"mppi\" is TL-MPPI, a planner that does not train: `dvg_train::mppi::evaluate` (bench/baselines --algo mppi) runs it");
        }
        if self.train_horizon == Some(0) {
            return bad("train_horizon must be at least 1 step");
        }
        if self.node_views && self.algo != Algo::Vdppo {
            return bad("node_views selects each DVG node's inputs; only VDPPO has nodes (leave it off for the baselines)");
        }
        if self.node_views && self.shared_actor {
            return bad("node_views and shared_actor each re-index the state, and the runtime runs one or the other: choose one");
        }
        if self.shared_actor && self.algo == Algo::PpoLstm {
            return bad("shared_actor shares a feedforward actor between agents; PPO-LSTM's heads read a joint recurrent trunk (leave it off for PPO-LSTM)");
        }
        if self
            .automaton_epsilon
            .is_some_and(|e| !(0.0..=1.0).contains(&e))
        {
            return bad("automaton_epsilon is a share: it must be in [0, 1]");
        }
        if let Some(share) = self.entry_starts {
            if !(0.0..=1.0).contains(&share) {
                return bad("entry_starts is a share of episodes: it must be in [0, 1]");
            }
            if self.algo != Algo::Vdppo {
                return bad("entry_starts starts a DVG node's episodes where the node is entered: only VDPPO has nodes (leave it out for the baselines)");
            }
        }
        if let Some(share) = self.difficulty_shares {
            if !(0.0..=1.0).contains(&share) {
                return bad("difficulty_shares is a share of environments: it must be in [0, 1]");
            }
            if self.algo != Algo::Vdppo {
                return bad("difficulty_shares apportions environments among DVG nodes: only VDPPO has nodes (leave it out for the baselines)");
            }
        }
        if self.safety_warmup.is_some() && self.algo != Algo::Vdppo {
            return bad("safety_warmup scores the DVG's terminal Values: only VDPPO has them (leave it out for the baselines)");
        }
        if let Some(w) = self.successor_warmup {
            if w == 0 {
                return bad("successor_warmup is a number of environment steps: it must be at least 1 (leave it out for none)");
            }
            if self.algo != Algo::Vdppo {
                return bad("successor_warmup floors the Values a DVG node's reach part reads: only VDPPO has nodes (leave it out for the baselines)");
            }
        }
        if let Some(p) = self.stay_prior {
            if !(p.is_finite() && p >= 0.0) {
                return bad("stay_prior is a logit added to the stay action's: it must be a finite number ≥ 0 (leave it out for none)");
            }
            if matches!(self.algo, Algo::PpoLstm | Algo::Mppi) {
                return bad("stay_prior sets a feedforward actor's initial bias: PPO-LSTM and TL-MPPI have none (leave it out for them)");
            }
        }
        if let Some(share) = self.root_share {
            if !(0.0..1.0).contains(&share) {
                return bad("root_share is a share of environments: it must be in [0, 1)");
            }
            if self.algo != Algo::Vdppo {
                return bad("root_share apportions environments among DVG nodes: only VDPPO has nodes (leave it out for the baselines)");
            }
        }
        if let Some(w) = self.safety_advantage {
            if !(w.is_finite() && w >= 0.0) {
                return bad("safety_advantage is a weight: it must be a number ≥ 0");
            }
            if self.algo != Algo::Vdppo {
                return bad("safety_advantage weighs a DVG node's Avoid node: only VDPPO has nodes (leave it out for the baselines)");
            }
        }
        if let Some(g) = self.loop_transition_gamma {
            if !(0.0..1.0).contains(&g) {
                return bad("loop_transition_gamma is a discount: it must be in [0, 1)");
            }
            if self.algo != Algo::Vdppo {
                return bad("loop_transition_gamma backs up DVG loop members: only VDPPO has nodes (leave it out for the baselines)");
            }
        }
        if let Some(c) = self.loop_wait_cost {
            if self.loop_transition_gamma.is_none() {
                return bad("loop_wait_cost is the transition-paid loop operator's: set loop_transition_gamma too");
            }
            if !(c > 0.0 && c <= 1.0) {
                return bad("loop_wait_cost must be in (0, 1]: a member that never moves on is worth −loop_wait_cost");
            }
        }
        if !(self.node_input.is_finite() && self.node_input > 0.0) {
            return bad("node_input must be a positive number (1 is the authors' one-hot)");
        }
        Ok(())
    }
}

/// A trained policy: the networks and what they were trained on.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Checkpoint {
    pub format: String,
    pub algo: Algo,
    /// `dvgc::blob::spec_hash` of the spec text.
    pub spec_hash: u64,
    /// Width of the one-hot beside the state: DVG nodes (VDPPO), automaton
    /// states (LCRL); a PPO checkpoint reads none and records the DVG's
    /// node count.
    pub nodes: usize,
    pub state_dim: usize,
    pub env_steps: u64,
    /// The settings it was trained with (as written then: newer or older
    /// dvgc versions may name other keys, so this is kept as data).
    pub config: serde_json::Value,
    /// Networks on the unscaled state vector (input scales folded in);
    /// PPO-LSTM's heads, which read its LSTM's output.
    pub actor: Mlp,
    pub critic: Mlp,
    /// PPO-LSTM's recurrent trunk (input scales folded in).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lstm: Option<lstm::Lstm>,
    /// A shared actor's agent views: the actor is then one agent's network,
    /// run on each agent's view of the state, the node's one-hot and the
    /// agent's one-hot ([`Config::shared_actor`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actor_views: Option<AgentViews>,
    /// Node views: both networks read each node's view of the state in
    /// place of the whole state ([`Config::node_views`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub node_views: Option<NodeViews>,
}

pub const CHECKPOINT_FORMAT: &str = "dvg-checkpoint-1";

impl Checkpoint {
    /// The exported networks' input at a state `sig` for `node`: the
    /// state (with node views, the node's view of it), then the node's
    /// one-hot (a shared actor then takes each agent's view of this row).
    pub fn input(&self, sig: &[f32], node: usize) -> Vec<f32> {
        NodeViews::input_row(self.node_views.as_ref(), sig, node, self.nodes)
    }

    /// The checkpoint as JSON (what [`Checkpoint::from_json`] reads).
    pub fn to_json(&self) -> Result<String, TrainError> {
        serde_json::to_string(self).map_err(|e| TrainError::Checkpoint(e.to_string()))
    }

    /// A VDPPO checkpoint trained before the DVG had its guard (the Avoid
    /// node of the spec's safety obligations, added last where no node had
    /// them, read by none: `dvgc::dvg::Dvg::guard`) has a node one-hot one
    /// narrower than the DVG's; with a zero weight for the guard's entry
    /// both networks give every other node exactly the Values and actions
    /// they were trained to. Anything else is left as it is (and then
    /// fits or not).
    fn with_guard_input(mut self, dvg: &Dvg, nodes: usize) -> Self {
        let Some(guard) = dvg.guard else { return self };
        let added =
            guard.index() + 1 == nodes && !dvg.nodes.iter().any(|n| n.children.contains(&guard));
        if self.algo != Algo::Vdppo
            || !added
            || self.nodes + 1 != nodes
            || self.node_views.is_some()
        {
            return self;
        }
        let at = self.state_dim + self.nodes;
        if let (Some(actor), Some(critic)) = (
            self.actor.with_zero_input(at),
            self.critic.with_zero_input(at),
        ) {
            self.actor = actor;
            self.critic = critic;
            self.nodes = nodes;
        }
        self
    }

    /// Reads a checkpoint and checks it fits the spec.
    pub fn from_json(text: &str, spec: &Spec, dvg: &Dvg) -> Result<Self, TrainError> {
        let c: Checkpoint =
            serde_json::from_str(text).map_err(|e| TrainError::Checkpoint(e.to_string()))?;
        if c.format != CHECKPOINT_FORMAT {
            return Err(TrainError::Checkpoint(format!(
                "format `{}`, this dvgc reads `{CHECKPOINT_FORMAT}`",
                c.format
            )));
        }
        if c.spec_hash != dvgc::blob::spec_hash(&spec.source.text) {
            return Err(TrainError::Checkpoint(
                "it was trained on a different spec (the spec's hash differs); train again or pass the spec it was trained on".into(),
            ));
        }
        let nodes = match c.algo {
            Algo::Vdppo => dvg.nodes.len(),
            Algo::Ppo | Algo::PpoLstm => 0,
            Algo::Lcrl => lcrl::Product::of(dvg)?.states(),
            Algo::Mppi => {
                return Err(TrainError::Checkpoint(
                    "it names TL-MPPI, a planner that has no networks".into(),
                ))
            }
        };
        let task = Task::new(spec, dvg)?;
        let c = c.with_guard_input(dvg, nodes);
        // The one-hot's width is recorded (a PPO checkpoint has none and
        // records the DVG's node count).
        let recorded_fits = matches!(c.algo, Algo::Ppo | Algo::PpoLstm) || c.nodes == nodes;
        // PPO-LSTM's heads read the trunk, which reads the state.
        let head_inputs = match (&c.lstm, c.algo) {
            (Some(l), Algo::PpoLstm)
                if l.inputs == c.state_dim && l.params.len() == l.expected_params() =>
            {
                Some(l.hidden)
            }
            (None, Algo::PpoLstm) | (Some(_), _) => None,
            (None, _) => Some(task.state_inputs(c.node_views.as_ref()) + nodes),
        };
        let node_views_fit = match &c.node_views {
            None => true,
            Some(v) => task.node_views.as_ref() == Ok(v),
        };
        let views_fit = match &c.actor_views {
            None => true,
            Some(v) => task.accepts_views(v),
        };
        let (actor_inputs, actor_outputs) = match &c.actor_views {
            Some(v) => (
                head_inputs.map(|_| v.inputs(nodes)),
                dvg_sim::double_int::ACTIONS_PER_AGENT,
            ),
            None => (head_inputs, task.actor_outputs()),
        };
        let fits = |m: &Mlp, inputs: Option<usize>, outs: usize| {
            m.sizes.len() >= 2
                && Some(m.sizes[0]) == inputs
                && m.outputs() == outs
                && m.params.len()
                    == m.sizes
                        .windows(2)
                        .map(|w| w[0] * w[1] + w[1])
                        .sum::<usize>()
        };
        if !recorded_fits
            || c.state_dim != task.dim
            || !views_fit
            || !node_views_fit
            || !fits(&c.actor, actor_inputs, actor_outputs)
            || !fits(&c.critic, head_inputs, 1)
        {
            return Err(TrainError::Checkpoint(
                "its networks do not fit this spec's state, nodes or actions".into(),
            ));
        }
        Ok(c)
    }
}

/// One point of the training curve.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct CurvePoint {
    pub env_steps: u64,
    pub wall_s: f64,
    pub value_loss: f64,
    pub entropy: f64,
    pub crash_rate: f64,
    /// Success rate of the periodic evaluation, when one ran.
    pub success_rate: Option<f64>,
    /// With `difficulty_shares`: environments per node (empty otherwise).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub envs_per_node: Vec<usize>,
}

/// The result of a training run.
pub struct Trained {
    /// The checkpoint kept: the best validated one with `keep_best`, else
    /// the last.
    pub checkpoint: Checkpoint,
    /// The policy at the end of training (the kept one's stability
    /// yardstick: a kept checkpoint far above it was a lucky validation).
    pub last_checkpoint: Checkpoint,
    pub curve: Vec<CurvePoint>,
    /// Seconds of training, every part of a resumed run included.
    pub wall_s: f64,
    /// Of this part (since the run started or was last resumed).
    pub env_steps_per_s: f64,
    /// The environment steps at which the run was resumed (none: it ran
    /// uninterrupted).
    pub resumed_at: Vec<u64>,
}

/// What the trainer reports as it goes.
pub trait Progress {
    fn iteration(&mut self, point: &CurvePoint, per_node_loss: &[f64]);
    /// A checkpoint taken at a periodic evaluation.
    fn checkpoint(&mut self, _: &Checkpoint) {}
    /// The run so far, after each periodic evaluation: keep it
    /// ([`Snapshot::to_json`]) and [`train_from`] goes on from here.
    fn snapshot(&mut self, _: &Snapshot) {}
}

impl Progress for () {
    fn iteration(&mut self, _: &CurvePoint, _: &[f64]) {}
}

/// Trains a policy for the spec.
pub fn train(
    spec: &Spec,
    dvg: &Dvg,
    cfg: &Config,
    progress: &mut dyn Progress,
) -> Result<Trained, TrainError> {
    train_from(spec, dvg, cfg, None, progress)
}

/// Trains a policy for the spec, going on from `resume` (a [`Snapshot`]
/// of a run of the same spec and settings, `steps` aside) where given: the
/// result is the one the run would have had uninterrupted, to the bit.
pub fn train_from(
    spec: &Spec,
    dvg: &Dvg,
    cfg: &Config,
    resume: Option<Snapshot>,
    progress: &mut dyn Progress,
) -> Result<Trained, TrainError> {
    cfg.check()?;
    let task = Task::new(spec, dvg)?;
    task.shared_views(cfg.shared_actor)?;
    task.node_views(cfg.node_views)?;
    let product = match cfg.algo {
        Algo::Lcrl => Some(lcrl::Product::of(dvg)?),
        _ => None,
    };
    let mut run = match resume {
        Some(snapshot) => snapshot.resumed(spec, cfg, product)?,
        None => Snapshot::fresh(spec, &task, dvg, cfg, product),
    };
    let start = std::time::Instant::now();
    let wall_before = run.wall_s;
    let steps_before = run.learner.env_steps();
    while run.learner.env_steps() < cfg.steps {
        let s = run.learner.iterate(&task, &dvg.arena, dvg.formula, cfg);
        let mut point = CurvePoint {
            env_steps: run.learner.env_steps(),
            wall_s: wall_before + start.elapsed().as_secs_f64(),
            value_loss: s.value_loss.iter().sum::<f64>() / s.value_loss.len().max(1) as f64,
            entropy: s.entropy,
            crash_rate: s.crashes as f64 / s.episodes.max(1) as f64,
            success_rate: None,
            envs_per_node: s.envs_per_node,
        };
        let last = run.learner.env_steps() >= cfg.steps;
        let validate = run.learner.env_steps() >= run.next_eval || (last && cfg.eval_every > 0);
        if validate {
            run.next_eval += cfg.eval_every;
            let ck = run.learner.checkpoint(spec, cfg, &task)?;
            let r = eval::evaluate(
                spec,
                dvg,
                &ck,
                cfg.eval_episodes,
                eval::VALIDATION_SEED,
                cfg.threads,
            )?;
            point.success_rate = Some(r.success_rate);
            progress.checkpoint(&ck);
            if cfg.keep_best && run.best.as_ref().is_none_or(|(b, _)| r.success_rate >= *b) {
                run.best = Some((r.success_rate, ck));
            }
        }
        progress.iteration(&point, &s.value_loss);
        run.curve.push(point);
        if validate {
            run.wall_s = wall_before + start.elapsed().as_secs_f64();
            progress.snapshot(&run);
        }
    }
    let part_s = start.elapsed().as_secs_f64();
    let last_checkpoint = run.learner.checkpoint(spec, cfg, &task)?;
    let kept = match run.best {
        Some((_, ck)) => ck,
        None => last_checkpoint.clone(),
    };
    Ok(Trained {
        checkpoint: kept,
        last_checkpoint,
        curve: run.curve,
        wall_s: wall_before + part_s,
        env_steps_per_s: (run.learner.env_steps() - steps_before) as f64 / part_s.max(1e-9),
        resumed_at: run.resumed_at,
    })
}

/// A training run part-way, as [`train_from`] goes on from it: the
/// learner (networks, optimiser moments, every environment's state and
/// random stream, node shares, entry pools), the curve, the best
/// validated checkpoint and when the next validation falls. Written
/// after every periodic evaluation, so a run stopped (a session's end, a
/// preempted job) loses at most one validation interval.
#[derive(Serialize, Deserialize)]
pub struct Snapshot {
    format: String,
    spec_hash: u64,
    config: Config,
    learner: Learner,
    curve: Vec<CurvePoint>,
    /// `keep_best`'s checkpoint so far and its validation success.
    best: Option<(f64, Checkpoint)>,
    next_eval: u64,
    /// Seconds trained until the snapshot, every earlier part included.
    wall_s: f64,
    /// The environment steps at which the run was resumed, in order.
    resumed_at: Vec<u64>,
}

pub const SNAPSHOT_FORMAT: &str = "dvg-snapshot-1";

impl Snapshot {
    /// The state of a run that has not started.
    fn fresh(
        spec: &Spec,
        task: &Task,
        dvg: &Dvg,
        cfg: &Config,
        product: Option<lcrl::Product>,
    ) -> Self {
        let hot = product.as_ref().map_or(dvg.nodes.len(), |p| p.states());
        let learner = match cfg.algo {
            Algo::PpoLstm => Learner::Recurrent(Box::new(ppo_lstm::Recurrent::new(task, cfg))),
            _ => Learner::Feedforward(Box::new(ppo::Learner::new(task, cfg, product)), hot),
        };
        Snapshot {
            format: SNAPSHOT_FORMAT.into(),
            spec_hash: dvgc::blob::spec_hash(&spec.source.text),
            config: cfg.clone(),
            learner,
            curve: Vec::new(),
            // PPO's last policy is not always its best (breadth 4, seed 1:
            // 96 % after 10 M steps, 18 % after 20 M at a constant
            // learning rate), hence `keep_best`.
            best: None,
            next_eval: if cfg.eval_every == 0 {
                u64::MAX
            } else {
                cfg.eval_every
            },
            wall_s: 0.0,
            resumed_at: Vec::new(),
        }
    }

    /// Environment steps trained until the snapshot.
    pub fn env_steps(&self) -> u64 {
        self.learner.env_steps()
    }

    /// The settings the run trains with (`steps` as it was then).
    pub fn config(&self) -> &Config {
        &self.config
    }

    pub fn to_json(&self) -> Result<String, TrainError> {
        serde_json::to_string(self).map_err(|e| TrainError::Snapshot(e.to_string()))
    }

    /// Writes the snapshot to `path` whole or not at all (through a
    /// temporary file renamed over it), so a run killed while writing
    /// leaves the previous snapshot intact.
    pub fn save(&self, path: &std::path::Path) -> Result<(), TrainError> {
        let fail = |e: std::io::Error| {
            TrainError::Snapshot(format!("cannot write `{}`: {e}", path.display()))
        };
        let partial = path.with_extension("json.partial");
        std::fs::write(&partial, self.to_json()?).map_err(fail)?;
        std::fs::rename(&partial, path).map_err(fail)
    }

    /// Reads the snapshot [`Snapshot::save`] wrote to `path`.
    pub fn load(path: &std::path::Path) -> Result<Self, TrainError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| TrainError::Snapshot(format!("cannot read `{}`: {e}", path.display())))?;
        Snapshot::from_json(&text).map_err(|e| match e {
            TrainError::Snapshot(m) => TrainError::Snapshot(format!("`{}`: {m}", path.display())),
            e => e,
        })
    }

    /// Reads a snapshot ([`train_from`] checks it fits the run).
    pub fn from_json(text: &str) -> Result<Self, TrainError> {
        // The format first, so an older or foreign file says what it is
        // rather than which field it lacks.
        #[derive(Deserialize)]
        struct Format {
            format: String,
        }
        let f: Format = serde_json::from_str(text)
            .map_err(|e| TrainError::Snapshot(format!("not a training snapshot: {e}")))?;
        if f.format != SNAPSHOT_FORMAT {
            return Err(TrainError::Snapshot(format!(
                "format `{}`, this dvgc reads `{SNAPSHOT_FORMAT}`",
                f.format
            )));
        }
        serde_json::from_str(text).map_err(|e| TrainError::Snapshot(e.to_string()))
    }

    /// The snapshot as the state of a run of `spec` with settings `cfg`:
    /// the same spec and settings but for a budget (`steps`) at least what
    /// was trained, which may differ only without `anneal_lr` (annealing
    /// follows the budget).
    fn resumed(
        mut self,
        spec: &Spec,
        cfg: &Config,
        product: Option<lcrl::Product>,
    ) -> Result<Self, TrainError> {
        let bad = |m: String| Err(TrainError::Snapshot(m));
        if self.spec_hash != dvgc::blob::spec_hash(&spec.source.text) {
            return bad("it was taken on a different spec (the spec's hash differs); pass the spec it was trained on, or start afresh".into());
        }
        let same_but_budget = Config {
            steps: cfg.steps,
            ..self.config.clone()
        };
        if same_but_budget != *cfg {
            let (was, now) = (
                serde_json::to_value(&same_but_budget),
                serde_json::to_value(cfg),
            );
            // Keys either side: settings left out while off (`agent_ratios`)
            // are written on one side only.
            let differ: Vec<String> = match (was, now) {
                (Ok(serde_json::Value::Object(was)), Ok(serde_json::Value::Object(now))) => {
                    let mut keys: Vec<&String> = was.keys().chain(now.keys()).collect();
                    keys.sort();
                    keys.dedup();
                    keys.into_iter()
                        .filter(|k| was.get(k.as_str()) != now.get(k.as_str()))
                        .cloned()
                        .collect()
                }
                _ => Vec::new(),
            };
            return bad(format!(
                "it was trained with other settings ({}); resume with the settings it was trained with, or start afresh",
                if differ.is_empty() {
                    "they differ".to_string()
                } else {
                    format!("differing: {}", differ.join(", "))
                }
            ));
        }
        if cfg.steps < self.env_steps() {
            return bad(format!(
                "it has trained {} environment steps already, more than the budget of {}",
                self.env_steps(),
                cfg.steps
            ));
        }
        if cfg.anneal_lr && cfg.steps != self.config.steps {
            return bad(format!(
                "with anneal_lr the learning rates fall to 0 at the budget, so the budget must stay {} steps",
                self.config.steps
            ));
        }
        self.config.steps = cfg.steps;
        self.resumed_at.push(self.env_steps());
        if let Learner::Feedforward(l, _) = &mut self.learner {
            l.restore_product(product);
        }
        Ok(self)
    }
}

/// The learner [`train`] drives: the feed-forward one (VDPPO, PPO, LCRL;
/// with the width of its one-hot) or PPO-LSTM's.
#[derive(Serialize, Deserialize)]
enum Learner {
    Feedforward(Box<ppo::Learner>, usize),
    Recurrent(Box<ppo_lstm::Recurrent>),
}

impl Learner {
    fn iterate(
        &mut self,
        task: &Task,
        arena: &dvgc::logic::Arena,
        formula: dvgc::logic::Fid,
        cfg: &Config,
    ) -> ppo::IterStats {
        match self {
            Learner::Feedforward(l, _) => l.iterate(task, arena, formula, cfg),
            Learner::Recurrent(l) => l.iterate(task, arena, formula, cfg),
        }
    }

    fn env_steps(&self) -> u64 {
        match self {
            Learner::Feedforward(l, _) => l.env_steps,
            Learner::Recurrent(l) => l.env_steps,
        }
    }

    fn checkpoint(&self, spec: &Spec, cfg: &Config, task: &Task) -> Result<Checkpoint, TrainError> {
        match self {
            Learner::Feedforward(l, hot) => checkpoint(spec, cfg, task, l, *hot),
            Learner::Recurrent(l) => Ok(Checkpoint {
                format: CHECKPOINT_FORMAT.into(),
                algo: cfg.algo,
                spec_hash: dvgc::blob::spec_hash(&spec.source.text),
                nodes: 0,
                state_dim: task.dim,
                env_steps: l.env_steps,
                config: serde_json::to_value(cfg)
                    .map_err(|e| TrainError::Config(format!("cannot record the settings: {e}")))?,
                actor: l.nets.actor.clone(),
                critic: l.nets.critic.clone(),
                lstm: Some(l.nets.lstm.fold_input_scales(&task.scales)),
                actor_views: None,
                node_views: None,
            }),
        }
    }
}

/// The learner's networks as a checkpoint; `hot` is the width of the
/// one-hot beside the state (DVG nodes, or LCRL's automaton states), whose
/// training value is folded in so the checkpoint reads 1.
fn checkpoint(
    spec: &Spec,
    cfg: &Config,
    task: &Task,
    l: &ppo::Learner,
    hot: usize,
) -> Result<Checkpoint, TrainError> {
    // A node view's slots hold numbers of one scale each
    // (`NodeViews::of` checked it), so they fold like the state's.
    let mut scales = match &l.node_views {
        Some(v) => v.slot_scales(&task.scales),
        None => task.scales.clone(),
    };
    let hot_value = match cfg.algo {
        Algo::Vdppo => cfg.node_input,
        Algo::Ppo | Algo::Lcrl | Algo::Mppi | Algo::PpoLstm => 1.0,
    };
    scales.resize(scales.len() + hot, hot_value);
    Ok(Checkpoint {
        format: CHECKPOINT_FORMAT.into(),
        algo: cfg.algo,
        spec_hash: dvgc::blob::spec_hash(&spec.source.text),
        nodes: hot,
        state_dim: task.dim,
        env_steps: l.env_steps,
        config: serde_json::to_value(cfg)
            .map_err(|e| TrainError::Config(format!("cannot record the settings: {e}")))?,
        // A shared actor's input slots have the state's scales (views move
        // numbers only between slots of one scale, `Task::new`), and its
        // agent one-hot keeps its weights.
        actor: l.actor.fold_input_scales(&scales),
        critic: l.critic.fold_input_scales(&scales),
        lstm: None,
        actor_views: l.views.clone(),
        node_views: l.node_views.clone(),
    })
}

/// The quantised networks of a VDPPO checkpoint for the blob, calibrated
/// on the simulator's initial-state distribution with random node
/// one-hots.
pub fn export(
    spec: &Spec,
    dvg: &Dvg,
    ck: &Checkpoint,
) -> Result<dvgc::blob::networks::NetPolicy, TrainError> {
    if ck.algo != Algo::Vdppo {
        return Err(TrainError::Checkpoint(
            "a baseline policy (PPO, PPO-LSTM, LCRL) has no node inputs, so the runtime cannot compose it over the DVG; compile a VDPPO checkpoint".into(),
        ));
    }
    let task = Task::new(spec, dvg)?;
    let count = 1024;
    let batch = task.env.initial(count, 0xCA11_B8A7);
    let mut rng = dvg_sim::rng::SplitMix64(0xCA11);
    // Joint rows: a shared actor is calibrated on every agent's view of
    // them (`trained_policy`).
    let mut sig = vec![0.0f32; task.dim];
    let calibration: Vec<Vec<f32>> = (0..count)
        .map(|e| {
            task.env.signals(&batch, e, &mut sig);
            ck.input(&sig, rng.below(ck.nodes.max(1)))
        })
        .collect();
    let policy = dvgc::blob::networks::trained_policy(
        spec,
        ck.actor.to_float(),
        ck.critic.to_float(),
        ck.actor_views.clone(),
        &calibration,
    );
    match &ck.node_views {
        None => policy,
        Some(v) => policy.and_then(|p| p.with_node_views(v.clone())),
    }
    .map_err(|e| TrainError::Checkpoint(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The exported networks read the raw state and a one-hot of 1 and
    /// give what the training networks give on the scaled state and the
    /// `node_input` one-hot.
    #[test]
    fn checkpoint_folds_state_scales_and_node_input() {
        let text = dvgc::gen::spec_text(dvgc::gen::Family::Breadth, 2).unwrap();
        let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("b2", text)).unwrap();
        let cfg = Config {
            envs: 8,
            node_input: 4.0,
            threads: 1,
            ..Config::default()
        };
        let task = Task::new(&spec, &dvg).unwrap();
        let l = ppo::Learner::new(&task, &cfg, None);
        let ck = checkpoint(&spec, &cfg, &task, &l, dvg.nodes.len()).unwrap();
        let env = &task.env;
        let batch = env.initial(8, 3);
        let nodes = dvg.nodes.len();
        for e in 0..8 {
            let mut raw = vec![0.0f32; task.dim + nodes];
            env.signals(&batch, e, &mut raw[..task.dim]);
            let node = e % nodes;
            let mut scaled = raw.clone();
            for (x, s) in scaled.iter_mut().zip(&task.scales) {
                *x *= s;
            }
            raw[task.dim + node] = 1.0;
            scaled[task.dim + node] = 4.0;
            for (exported, trained) in [(&ck.actor, &l.actor), (&ck.critic, &l.critic)] {
                let (a, b) = (exported.forward(&raw, 1), trained.forward(&scaled, 1));
                for (x, y) in a.output().iter().zip(b.output()) {
                    assert!((x - y).abs() < 1e-5, "node {node}: {x} vs {y}");
                }
            }
        }
    }

    /// On node views the exported networks read each node's view of the
    /// raw state (`Checkpoint::input`) and give what the training networks
    /// give on the view of the scaled state — the views' slots folded with
    /// the scales of the numbers they hold. Depth 3's view of node 2 is
    /// written out by hand (context 0–4 and 17–19, then targets 1 and 2:
    /// 9–16; `dvgc::blob::node_views`), then the landmark code: the
    /// agent's distance to (±1.25 or ±3.75, ±1.25 or ±3.75), x fastest,
    /// less 2.5 m, scaled as its position (1/5).
    #[test]
    fn checkpoint_folds_node_view_scales() {
        let text = dvgc::gen::spec_text(dvgc::gen::Family::Depth, 3).unwrap();
        let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("d3", text)).unwrap();
        let cfg = Config {
            envs: 8,
            node_input: 4.0,
            threads: 1,
            node_views: true,
            ..Config::default()
        };
        let task = Task::new(&spec, &dvg).unwrap();
        let l = ppo::Learner::new(&task, &cfg, None);
        let ck = checkpoint(&spec, &cfg, &task, &l, dvg.nodes.len()).unwrap();
        let batch = task.env.initial(8, 3);
        let mut sig = vec![0.0f32; task.dim];
        let view2: Vec<usize> = [0, 1, 2, 3, 4, 17, 18, 19]
            .into_iter()
            .chain(9..17)
            .collect();
        for e in 0..8 {
            task.env.signals(&batch, e, &mut sig);
            let node = 2;
            let raw = ck.input(&sig, node);
            let mut scaled: Vec<f32> = view2.iter().map(|&k| sig[k] * task.scales[k]).collect();
            let mut by_hand: Vec<f32> = view2.iter().map(|&k| sig[k]).collect();
            let grid = [-3.75f32, -1.25, 1.25, 3.75];
            for j in 0..16 {
                let (dx, dy) = (sig[0] - grid[j % 4], sig[1] - grid[j / 4]);
                let d = (dx * dx + dy * dy).sqrt() - 2.5;
                by_hand.push(d);
                scaled.push(d * 0.2);
            }
            for k in 0..4 {
                scaled.push(if k == node { 4.0 } else { 0.0 });
                by_hand.push(f32::from(u8::from(k == node)));
            }
            assert_eq!(raw, by_hand);
            for (exported, trained) in [(&ck.actor, &l.actor), (&ck.critic, &l.critic)] {
                let (a, b) = (exported.forward(&raw, 1), trained.forward(&scaled, 1));
                for (x, y) in a.output().iter().zip(b.output()) {
                    assert!((x - y).abs() < 1e-5, "{x} vs {y}");
                }
            }
        }
    }
}
