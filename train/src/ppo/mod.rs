//! One iteration of VDPPO or of the PPO baseline (docs/design.md,
//! "Training"), as five named phases over a typed [`Rollout`] batch:
//!
//! 1. [`Learner::collect`]: `rollout` steps of every environment on the
//!    batched simulator, sampling the actor;
//! 2. [`Learner::query_values`]: the critic at every state and node the
//!    targets read;
//! 3. [`Learner::targets`]: λ-returns of each node's Bellman operator with
//!    child Values bootstrapped from the critic (VDPPO), of the robustness
//!    reward (PPO), or of the automaton's acceptance reward (LCRL, on the
//!    product with the spec's Büchi automaton, `lcrl`);
//! 4. [`Learner::advantages`] (in `update.rs`): returns minus the critic,
//!    normalised over the batch or per node (with `safety_advantage`, plus
//!    the weighted, normalised advantage of the node's Avoid node);
//! 5. [`Learner::update`] (in `update.rs`): clipped-PPO epochs over shuffled minibatches,
//!    actor then critic;
//!
//! and, with `difficulty_shares`, `Learner::reshare`: environments move
//! towards the nodes whose critics erred most (`shares`).

mod entry;
mod rollout;
mod shares;
mod targets;
mod update;

pub use rollout::End;
pub use targets::{bellman_targets, reward_targets, LoopOperator, Sequence};
pub(crate) use update::{clipped_policy_gradient, Taken};

use dvg_sim::double_int::ACTIONS_PER_AGENT;
use dvg_sim::env::EnvBatch;
use dvg_sim::rng::SplitMix64;
use dvgc::blob::node_views::NodeViews;
use dvgc::blob::views::AgentViews;
use dvgc::logic::robustness::on_episode;
use dvgc::logic::{Arena, Fid};

use super::lcrl::{self, Product};
use super::mlp::{AdamW, AdamWConfig, Mlp};
use super::task::{Floored, Reader as _, Task};
use super::{Algo, Config};
use rollout::{Rollout, Row};
use targets::{Along, CriticValues, PropValues};

/// The learner's state between iterations (what a [`crate::Snapshot`]
/// keeps, but for the automaton: fixed by the spec, it is rebuilt).
#[derive(serde::Serialize, serde::Deserialize)]
pub struct Learner {
    pub actor: Mlp,
    pub critic: Mlp,
    actor_opt: AdamW,
    critic_opt: AdamW,
    batch: EnvBatch,
    /// Node each environment trains (VDPPO).
    shares: shares::NodeShares,
    age: Vec<usize>,
    rngs: Vec<SplitMix64>,
    /// PPO's reward: the robustness of each environment's episode so far.
    robustness: RobustnessReward,
    /// LCRL: the automaton, and each environment's state in it.
    #[serde(skip)]
    product: Option<Product>,
    automaton: Vec<usize>,
    /// VDPPO with `entry_starts`: the states where nodes were entered.
    entries: Option<entry::EntryStarts>,
    /// Width of the one-hot beside the state: DVG nodes (VDPPO),
    /// automaton states (LCRL), none (PPO).
    hot_width: usize,
    /// With `shared_actor`: each agent's view of the state, which the one
    /// actor network reads once per agent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) views: Option<AgentViews>,
    /// With `node_views`: each node's view of the state, which both
    /// networks read in place of the whole state.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) node_views: Option<NodeViews>,
    pub env_steps: u64,
}

/// What an iteration measured.
#[derive(Clone, Debug, Default)]
pub struct IterStats {
    /// Mean squared value error per node (VDPPO) or of the one critic.
    pub value_loss: Vec<f64>,
    pub entropy: f64,
    /// Episodes that ended in a terminating event.
    pub crashes: usize,
    pub episodes: usize,
    /// With `difficulty_shares`: environments per node after the
    /// iteration's re-apportionment (empty otherwise).
    pub envs_per_node: Vec<usize>,
}

/// Episodes that ended during a collection.
#[derive(Clone, Copy, Debug, Default)]
struct Episodes {
    ended: usize,
    crashed: usize,
}

/// The targets phase's result, per sample (`e·T + t`).
struct Targets {
    /// The λ-return `G_t`.
    returns: Vec<f32>,
    /// The critic at `x_t` (the advantage's baseline).
    baseline: Vec<f32>,
    /// Mean squared error of the critic against the returns, per node
    /// (VDPPO) or of the one critic.
    value_loss: Vec<f64>,
    /// With `safety_advantage`: per sample, the λ-return of the node's
    /// Avoid node along the sample's trajectory minus that node's critic
    /// (none where the node has no Avoid node).
    safety: Option<Vec<Option<f32>>>,
}

/// The share of the configured learning rates an iteration starting at
/// `env_steps` uses: 1 without `anneal_lr`, else falling linearly to 0 at
/// `cfg.steps`.
pub(crate) fn lr_scale(cfg: &Config, env_steps: u64) -> f32 {
    if !cfg.anneal_lr || cfg.steps == 0 {
        return 1.0;
    }
    (1.0 - env_steps as f64 / cfg.steps as f64).clamp(0.0, 1.0) as f32
}

/// AdamW for `params` parameters at learning rate `lr`, the settings'
/// gradient clipping, the rest AdamW's defaults.
pub(crate) fn optimiser(params: usize, lr: f32, cfg: &Config) -> AdamW {
    AdamW::new(
        params,
        AdamWConfig {
            lr,
            max_grad_norm: cfg.max_grad_norm,
            ..AdamWConfig::default()
        },
    )
}

/// Steps a training episode lasts before it is truncated: the
/// simulator's training horizon unless the settings give one.
pub(crate) fn train_horizon(task: &Task, cfg: &Config) -> usize {
    cfg.train_horizon.unwrap_or(task.env.train_horizon()).max(1)
}

/// Writes the network input of a state row for a node: the state (with
/// node `views`, the node's view of it) scaled by [`Task::scales`], then
/// the node's one-hot.
pub(crate) fn write_input(
    out: &mut [f32],
    sig: &[f32],
    scales: &[f32],
    node: Option<(usize, f32)>,
    views: Option<&NodeViews>,
) {
    let (s, hot) = out.split_at_mut(views.map_or(sig.len(), NodeViews::width));
    match views {
        Some(v) => v.write(node.map_or(0, |(n, _)| n), sig, scales, s),
        None => {
            for ((o, x), k) in s.iter_mut().zip(sig).zip(scales) {
                *o = x * k;
            }
        }
    }
    hot.fill(0.0);
    if let Some((n, v)) = node {
        hot[n] = v;
    }
}

/// Log-softmax of one agent's logits into `out`; returns the entropy.
pub(crate) fn log_softmax(z: &[f32], out: &mut [f32]) -> f32 {
    let m = z.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let lse = m + z.iter().map(|v| (v - m).exp()).sum::<f32>().ln();
    let mut h = 0.0;
    for (o, v) in out.iter_mut().zip(z) {
        *o = v - lse;
        h -= o.exp() * *o;
    }
    h
}

impl Learner {
    /// A fresh learner; `product` is the LCRL baseline's automaton (and
    /// only LCRL's).
    pub fn new(task: &Task, cfg: &Config, product: Option<Product>) -> Self {
        let hot_width = match (cfg.algo, &product) {
            (Algo::Vdppo, _) => task.nodes.len(),
            (Algo::Lcrl, Some(p)) => p.states(),
            _ => 0,
        };
        // `train_from` has checked the views exist when they are asked for.
        let views = task.shared_views(cfg.shared_actor).ok().flatten().cloned();
        let node_views = task.node_views(cfg.node_views).ok().flatten().cloned();
        let inputs = task.state_inputs(node_views.as_ref()) + hot_width;
        let mut sizes = vec![inputs];
        sizes.extend(&cfg.hidden);
        let mut actor_sizes = sizes.clone();
        match &views {
            Some(v) => {
                actor_sizes[0] = v.inputs(hot_width);
                actor_sizes.push(ACTIONS_PER_AGENT);
            }
            None => actor_sizes.push(task.actor_outputs()),
        }
        sizes.push(1);
        let mut actor = Mlp::new(&actor_sizes, 0.01, cfg.seed ^ 0xAC70);
        if let Some(prior) = cfg.stay_prior {
            let stay = usize::from(dvg_runtime::actions::ActionSet::Lattice.stay());
            for j in (stay..actor.outputs()).step_by(ACTIONS_PER_AGENT) {
                if let Some(b) = actor.output_bias_mut(j) {
                    *b += prior;
                }
            }
        }
        let critic = Mlp::new(&sizes, 1.0, cfg.seed ^ 0xC217);
        let batch = task.env.training_initial(cfg.envs, cfg.seed);
        let nodes = match cfg.algo {
            Algo::Vdppo => task.nodes.len(),
            Algo::Ppo | Algo::Lcrl | Algo::Mppi | Algo::PpoLstm => 1,
        };
        let rngs: Vec<SplitMix64> = (0..cfg.envs)
            .map(|e| SplitMix64::stream(cfg.seed ^ 0x5A3B, e as u64))
            .collect();
        // Stagger episode ages so resets spread over iterations.
        let horizon = train_horizon(task, cfg);
        let age = (0..cfg.envs).map(|e| e * 7 % horizon).collect();
        let optimiser = |params: usize, lr: f32| optimiser(params, lr, cfg);
        let mut learner = Learner {
            actor_opt: optimiser(actor.params.len(), cfg.actor_lr),
            critic_opt: optimiser(critic.params.len(), cfg.critic_lr),
            actor,
            critic,
            batch,
            shares: shares::NodeShares::new(task, cfg, nodes),
            age,
            rngs,
            robustness: RobustnessReward::new(cfg.envs),
            product: product.filter(|_| cfg.algo == Algo::Lcrl),
            automaton: vec![Product::START; cfg.envs],
            entries: cfg
                .entry_starts
                .filter(|_| cfg.algo == Algo::Vdppo)
                .map(|share| entry::EntryStarts::new(task, cfg.envs, share)),
            hot_width,
            views,
            node_views,
            env_steps: 0,
        };
        let every: Vec<usize> = (0..cfg.envs).collect();
        learner.start_automata(task, cfg, &every);
        learner
    }

    /// LCRL's automaton after a [`crate::Snapshot`] is read (a snapshot
    /// does not keep it: the spec fixes it).
    pub(crate) fn restore_product(&mut self, product: Option<Product>) {
        self.product = product;
    }

    /// The actor's logits at `rows` joint input rows (`x`, each
    /// [`Learner::inputs`] wide), every agent's back to back per row: with
    /// a shared actor, the network run on each agent's view.
    fn actor_logits(&self, x: &[f32], rows: usize, threads: usize) -> Vec<f32> {
        match &self.views {
            Some(v) => self
                .actor
                .forward_par(&v.expand(x, rows), rows * v.agents(), threads),
            None => self.actor.forward_par(x, rows, threads),
        }
    }

    /// [`Learner::actor_logits`] on one thread, kept for the backward
    /// pass; its output lies as `actor_logits`' does.
    fn actor_tape(&self, x: &[f32], rows: usize) -> super::mlp::Tape {
        match &self.views {
            Some(v) => self.actor.forward(&v.expand(x, rows), rows * v.agents()),
            None => self.actor.forward(x, rows),
        }
    }

    /// Network inputs: the state (or a node's view of it) and the
    /// one-hot.
    pub(crate) fn inputs(&self, task: &Task) -> usize {
        task.state_inputs(self.node_views.as_ref()) + self.hot_width
    }

    /// The one-hot beside a row's state: VDPPO's `node`, LCRL's automaton
    /// state at the row, none for PPO.
    pub(crate) fn hot(
        &self,
        cfg: &Config,
        batch: &Rollout,
        row: Row,
        node: usize,
    ) -> Option<(usize, f32)> {
        match cfg.algo {
            Algo::Vdppo => Some((node, cfg.node_input)),
            Algo::Lcrl => Some((batch.automaton(row), 1.0)),
            Algo::Ppo | Algo::Mppi | Algo::PpoLstm => None,
        }
    }

    /// Writes the network input of `batch`'s `row` for `node` into `out`
    /// ([`write_input`] with the row's one-hot and the node views).
    pub(crate) fn write_row(
        &self,
        task: &Task,
        cfg: &Config,
        batch: &Rollout,
        row: Row,
        node: usize,
        out: &mut [f32],
    ) {
        let hot = self.hot(cfg, batch, row, node);
        let views = self.node_views.as_ref();
        write_input(out, batch.signals(row), &task.scales, hot, views);
    }

    /// LCRL: the automaton move of each `(env, state)` of `from` at the
    /// simulator state whose signals are `signals`' `k`-th row — the
    /// critic's choice among the enabled moves, a uniform one with
    /// probability ε (`lcrl` module doc); `None` where none is enabled.
    fn automaton_moves(
        &mut self,
        task: &Task,
        cfg: &Config,
        from: &[(usize, usize)],
        signals: &[f32],
    ) -> Vec<Option<lcrl::Move>> {
        let Some(product) = &self.product else {
            return vec![None; from.len()];
        };
        let dim = task.dim;
        let mut aps = vec![0.0f32; task.aps.len()];
        let mut moves = Vec::with_capacity(from.len());
        let mut asks: Vec<(usize, usize)> = Vec::new();
        for (k, &(_, q)) in from.iter().enumerate() {
            let sig = &signals[k * dim..][..dim];
            for (a, code) in aps.iter_mut().zip(&task.aps) {
                *a = dvg_runtime::vm::run(code, sig);
            }
            let m = product.moves(q, &aps);
            if m.len() > 1 {
                asks.extend(m.iter().map(|mv| (k, mv.to)));
            }
            moves.push(m);
        }
        let inputs = task.dim + self.hot_width;
        let mut x = vec![0.0f32; asks.len() * inputs];
        for (xi, &(k, to)) in x.chunks_exact_mut(inputs).zip(&asks) {
            write_input(
                xi,
                &signals[k * dim..][..dim],
                &task.scales,
                Some((to, 1.0)),
                None,
            );
        }
        let values = if asks.is_empty() {
            Vec::new()
        } else {
            self.critic.forward_par(&x, asks.len(), cfg.threads)
        };
        let epsilon = cfg
            .automaton_epsilon
            .unwrap_or(crate::DEFAULT_AUTOMATON_EPSILON);
        let mut at = 0;
        let mut out = Vec::with_capacity(from.len());
        for (m, &(e, _)) in moves.iter().zip(from) {
            let pick = match m.len() {
                0 => None,
                1 => Some(0),
                n => {
                    let v: Vec<f32> = values[at..at + n]
                        .iter()
                        .map(|v| v.clamp(-1.0, 1.0))
                        .collect();
                    at += n;
                    if self.rngs[e].unit() < epsilon {
                        Some(self.rngs[e].below(n))
                    } else {
                        lcrl::best(m, &v, cfg.gamma)
                    }
                }
            };
            out.push(pick.map(|k| m[k]));
        }
        out
    }

    /// LCRL: the automaton state of each of `envs` after reading its
    /// (new) episode's first state.
    fn start_automata(&mut self, task: &Task, cfg: &Config, envs: &[usize]) {
        if self.product.is_none() || envs.is_empty() {
            return;
        }
        let mut signals = vec![0.0f32; envs.len() * task.dim];
        for (k, &e) in envs.iter().enumerate() {
            task.env
                .signals(&self.batch, e, &mut signals[k * task.dim..][..task.dim]);
        }
        let from: Vec<(usize, usize)> = envs.iter().map(|&e| (e, Product::START)).collect();
        let moves = self.automaton_moves(task, cfg, &from, &signals);
        for (&e, m) in envs.iter().zip(moves) {
            // An unsafe first state leaves no move: the first step ends
            // the episode.
            self.automaton[e] = m.map_or(Product::START, |m| m.to);
        }
    }

    /// One iteration: collect, query the critic, compute the targets and
    /// advantages, update.
    pub fn iterate(&mut self, task: &Task, arena: &Arena, formula: Fid, cfg: &Config) -> IterStats {
        let rate = lr_scale(cfg, self.env_steps);
        self.actor_opt.config.lr = cfg.actor_lr * rate;
        self.critic_opt.config.lr = cfg.critic_lr * rate;

        let (batch, episodes) = self.collect(task, arena, formula, cfg);
        let values = self.query_values(task, &batch, cfg);
        let warming_up = cfg.safety_warmup.is_some_and(|w| self.env_steps < w);
        let props = PropValues::new(task, &batch, cfg.algo == Algo::Vdppo, warming_up);
        let targets = self.targets(task, &batch, &values, &props, cfg);
        let adv = self.advantages(task, &batch, &targets, cfg);
        let entropy = self.update(task, &batch, &targets, &adv, cfg);
        self.reshare(task, &targets.value_loss);

        IterStats {
            value_loss: targets.value_loss,
            entropy,
            crashes: episodes.crashed,
            episodes: episodes.ended,
            envs_per_node: self.shares.counts(),
        }
    }

    /// With `difficulty_shares`: moves environments towards the nodes
    /// whose critics err most (`shares`); a moved environment starts a
    /// fresh episode for its new node (a reset, or one of the node's entry
    /// states), so no episode mixes two nodes' samples.
    fn reshare(&mut self, task: &Task, value_loss: &[f64]) {
        for e in self.shares.reshare(value_loss, &self.age) {
            self.restart(task, e);
        }
    }

    /// Environment `e` starts a new episode for its node: a reset (or, with
    /// entry starts, one of the node's entry states), age 0, no history.
    fn restart(&mut self, task: &Task, e: usize) {
        task.env.reset(&mut self.batch, e, &mut self.rngs[e]);
        if let Some(entries) = self.entries.as_mut() {
            entries.restart(
                &mut self.batch,
                e,
                self.shares.env_node[e],
                &mut self.rngs[e],
            );
        }
        self.age[e] = 0;
        self.robustness.restart(e);
    }

    /// The node environment `env` trains, `None` for the baselines.
    fn node_of(&self, cfg: &Config, env: usize) -> Option<usize> {
        (cfg.algo == Algo::Vdppo).then(|| self.shares.env_node[env])
    }

    /// Phase 1: `cfg.rollout` steps of every environment. Episodes that
    /// end (a terminating event or the training horizon) record their
    /// final state and restart at once.
    fn collect(
        &mut self,
        task: &Task,
        arena: &Arena,
        formula: Fid,
        cfg: &Config,
    ) -> (Rollout, Episodes) {
        let (envs, steps, dim, agents) = (cfg.envs, cfg.rollout, task.dim, task.agents);
        let inputs = self.inputs(task);
        let outputs = task.actor_outputs();
        let horizon = train_horizon(task, cfg);
        let mut batch = Rollout::new(envs, steps, dim, agents);
        let mut episodes = Episodes::default();
        let mut obs = vec![0.0f32; envs * inputs];
        let mut lp = vec![0.0f32; ACTIONS_PER_AGENT];
        for t in 0..=steps {
            for e in 0..envs {
                let row = batch.signals_mut(Row::State { env: e, t });
                task.env.signals(&self.batch, e, row);
                batch.set_automaton(Row::State { env: e, t }, self.automaton[e]);
            }
            if t == steps {
                break;
            }
            for (e, x) in obs.chunks_exact_mut(inputs).enumerate() {
                let row = Row::State { env: e, t };
                let node = self.node_of(cfg, e).unwrap_or(0);
                self.write_row(task, cfg, &batch, row, node, x);
            }
            let logits = self.actor_logits(&obs, envs, cfg.threads);
            for (e, z) in logits.chunks_exact(outputs).enumerate() {
                for (i, zi) in z.chunks_exact(ACTIONS_PER_AGENT).enumerate() {
                    log_softmax(zi, &mut lp);
                    let pick = sample(&lp, self.rngs[e].unit());
                    batch.actions_mut(e, t)[i] = pick as u8;
                    batch.transition_mut(e, t).logp[i] = lp[pick];
                }
            }
            task.env
                .step(&mut self.batch, &batch.step_actions(t), cfg.threads);
            self.env_steps += envs as u64;
            let moves = self.automaton_step(task, cfg);
            let mut restarted = Vec::new();
            if let Some(entries) = self.entries.as_mut() {
                for (e, &node) in self.shares.env_node.iter().enumerate() {
                    entries.observe(task, &self.batch, e, node);
                }
            }
            for e in 0..envs {
                self.age[e] += 1;
                let crashed = task.env.terminated(&self.batch, e);
                let mut done = crashed;
                match cfg.algo {
                    Algo::Ppo => {
                        let reward = self.robustness_reward(task, arena, formula, &batch, e, t);
                        batch.transition_mut(e, t).reward = reward;
                    }
                    Algo::Lcrl => match moves.get(e).copied().flatten() {
                        Some(m) => {
                            batch.transition_mut(e, t).reward = lcrl::reward(m, cfg.gamma);
                            self.automaton[e] = m.to;
                        }
                        // The automaton rejected the run.
                        None => done = true,
                    },
                    // PPO-LSTM has its own learner (`ppo_lstm`).
                    Algo::Vdppo | Algo::Mppi | Algo::PpoLstm => {}
                }
                if done || self.age[e] >= horizon {
                    batch.transition_mut(e, t).end = if done { End::Done } else { End::Truncated };
                    episodes.ended += 1;
                    episodes.crashed += usize::from(crashed);
                    let last = batch.signals_mut(Row::Final { env: e, t });
                    task.env.signals(&self.batch, e, last);
                    batch.set_automaton(Row::Final { env: e, t }, self.automaton[e]);
                    self.restart(task, e);
                    restarted.push(e);
                }
            }
            self.start_automata(task, cfg, &restarted);
        }
        (batch, episodes)
    }

    /// LCRL: every environment's automaton move at the state the
    /// simulator has just reached (empty for the other learners).
    fn automaton_step(&mut self, task: &Task, cfg: &Config) -> Vec<Option<lcrl::Move>> {
        if self.product.is_none() {
            return Vec::new();
        }
        let envs = self.automaton.len();
        let mut signals = vec![0.0f32; envs * task.dim];
        for (e, out) in signals.chunks_exact_mut(task.dim).enumerate() {
            task.env.signals(&self.batch, e, out);
        }
        let from: Vec<(usize, usize)> = self.automaton.iter().copied().enumerate().collect();
        self.automaton_moves(task, cfg, &from, &signals)
    }

    /// The PPO baseline's reward for environment `env`'s transition `t`:
    /// the change of the spec's robustness on the episode so far.
    fn robustness_reward(
        &mut self,
        task: &Task,
        arena: &Arena,
        formula: Fid,
        batch: &Rollout,
        env: usize,
        t: usize,
    ) -> f32 {
        let mut now = vec![0.0; task.dim];
        task.env.signals(&self.batch, env, &mut now);
        let before = batch.signals(Row::State { env, t });
        self.robustness
            .step(task, arena, formula, env, before, &now)
    }

    /// The nodes environment `env`'s targets read: its own, its Bellman
    /// equation's, and with `safety_bound` its bounding Avoid node.
    fn nodes_read(&self, task: &Task, cfg: &Config, env: usize) -> Vec<usize> {
        let Some(n) = self.node_of(cfg, env) else {
            return vec![0];
        };
        let mut read = vec![n];
        read.extend(&task.nodes[n].deps);
        for a in [
            safety_bound_of(task, cfg, n),
            safety_advantage_of(task, cfg, n),
        ]
        .into_iter()
        .flatten()
        {
            if !read.contains(&a) {
                read.push(a);
            }
        }
        read
    }

    /// Phase 2: the critic at every `(row, node)` the targets read,
    /// clamped to [-1, 1].
    fn query_values(&self, task: &Task, batch: &Rollout, cfg: &Config) -> CriticValues {
        let reads: Vec<Vec<usize>> = (0..batch.envs)
            .map(|e| self.nodes_read(task, cfg, e))
            .collect();
        let queries = CriticValues::queries(batch, &reads);
        let inputs = self.inputs(task);
        let mut values = Vec::with_capacity(queries.len());
        for chunk in queries.chunks(16384) {
            let mut x = vec![0.0f32; chunk.len() * inputs];
            for (xi, &(row, node)) in x.chunks_exact_mut(inputs).zip(chunk) {
                self.write_row(task, cfg, batch, row, node, xi);
            }
            let v = self.critic.forward_par(&x, chunk.len(), cfg.threads);
            values.extend(v.iter().map(|v| v.clamp(-1.0, 1.0)));
        }
        CriticValues::new(batch, reads, values)
    }

    /// Phase 3: every sample's λ-return.
    fn targets(
        &self,
        task: &Task,
        batch: &Rollout,
        values: &CriticValues,
        props: &PropValues,
        cfg: &Config,
    ) -> Targets {
        let steps = batch.steps;
        let losses = match cfg.algo {
            Algo::Vdppo => task.nodes.len(),
            Algo::Ppo | Algo::Lcrl | Algo::Mppi | Algo::PpoLstm => 1,
        };
        let mut returns = Vec::with_capacity(batch.samples());
        let mut baseline = Vec::with_capacity(batch.samples());
        let mut loss_sum = vec![0.0f64; losses];
        let mut loss_n = vec![0usize; losses];
        let mut safety = cfg
            .safety_advantage
            .map(|_| Vec::with_capacity(batch.samples()));
        let floor = cfg.successor_floor(self.env_steps);
        for e in 0..batch.envs {
            if let Some(out) = safety.as_mut() {
                match self.safety_advantages(task, batch, values, props, cfg, e) {
                    Some(a) => out.extend(a.into_iter().map(Some)),
                    None => out.extend(std::iter::repeat_n(None, steps)),
                }
            }
            let v: Vec<f32> = (0..=steps).map(|t| values.at_state(e, t, 0)).collect();
            let ends = batch.ends(e);
            let g = match self.node_of(cfg, e) {
                Some(n) => node_returns(task, batch, values, props, cfg, floor, e, n, &v),
                None => {
                    let last: Vec<f32> = (0..steps)
                        .map(|t| match ends[t] {
                            End::Truncated => values.at_final(e, t, 0).unwrap_or(0.0),
                            _ => 0.0,
                        })
                        .collect();
                    reward_targets(&batch.rewards(e), &v, &ends, &last, cfg.gamma, cfg.lambda)
                }
            };
            let ln = self.node_of(cfg, e).unwrap_or(0);
            for t in 0..steps {
                returns.push(g[t]);
                baseline.push(v[t]);
                loss_sum[ln] += f64::from((g[t] - v[t]).powi(2));
                loss_n[ln] += 1;
            }
        }
        let value_loss = loss_sum
            .iter()
            .zip(&loss_n)
            .map(|(s, n)| if *n > 0 { s / *n as f64 } else { 0.0 })
            .collect();
        Targets {
            returns,
            baseline,
            value_loss,
            safety,
        }
    }

    /// With `safety_advantage`: along environment `env`'s trajectory, the
    /// λ-returns of its node's Avoid node's Bellman operator minus that
    /// node's critic — how much safer each step left the agent than the
    /// safety critic expected (none where the node has no Avoid node).
    fn safety_advantages(
        &self,
        task: &Task,
        batch: &Rollout,
        values: &CriticValues,
        props: &PropValues,
        cfg: &Config,
        env: usize,
    ) -> Option<Vec<f32>> {
        let a = safety_advantage_of(task, cfg, self.node_of(cfg, env)?)?;
        let j = values.reads[env].iter().position(|&k| k == a)?;
        let v: Vec<f32> = (0..=batch.steps)
            .map(|t| values.at_state(env, t, j))
            .collect();
        // An Avoid node has no reach part: no floor to apply.
        let g = node_returns(task, batch, values, props, cfg, None, env, a, &v);
        Some(g.iter().zip(&v).map(|(g, v)| g - v).collect())
    }
}

/// The Avoid node whose safety advantage joins node `n`'s
/// (`safety_advantage`): the same Avoid node `safety_bound` reads, never
/// `n` itself.
fn safety_advantage_of(task: &Task, cfg: &Config, n: usize) -> Option<usize> {
    cfg.safety_advantage?;
    task.nodes[n].safety.filter(|&a| a != n)
}

/// The Avoid node bounding node `n`'s avoid value (`safety_bound`).
fn safety_bound_of(task: &Task, cfg: &Config, n: usize) -> Option<usize> {
    if cfg.safety_bound {
        task.nodes[n].safety
    } else {
        None
    }
}

/// Node `n`'s Bellman λ-returns along environment `env`'s trajectory,
/// given the critic's Values `v` at its states; `successor_floor` floors
/// the Values its reach part reads (`Config::successor_floor`).
#[allow(clippy::too_many_arguments)]
fn node_returns(
    task: &Task,
    batch: &Rollout,
    values: &CriticValues,
    props: &PropValues,
    cfg: &Config,
    successor_floor: Option<f32>,
    env: usize,
    n: usize,
    v: &[f32],
) -> Vec<f32> {
    let steps = batch.steps;
    let node = &task.nodes[n];
    let ends = batch.ends(env);
    let bound_floor = cfg.safety_bound_floor.unwrap_or(f32::NEG_INFINITY);
    let mut last = vec![0.0f32; steps];
    let mut r = vec![0.0f32; steps];
    let mut q = vec![0.0f32; steps];
    let mut vnext = vec![0.0f32; steps];
    for t in 0..steps {
        let term = (ends[t] == End::Done)
            .then(|| props.terminal_values(task, batch, Row::Final { env, t }));
        let reader = Along {
            task,
            batch,
            values,
            props,
            env,
            t,
            terminal: term.as_deref(),
        };
        q[t] = node.avoid.eval(&reader, 0);
        if let Some(a) = safety_bound_of(task, cfg, n) {
            q[t] = q[t].min(reader.value(a, 0).max(bound_floor));
        }
        r[t] = node.reach.as_ref().map_or(-1.0, |x| match successor_floor {
            Some(floor) => x.eval(
                &Floored {
                    inner: &reader,
                    nodes: &task.nodes,
                    floor,
                },
                0,
            ),
            None => x.eval(&reader, 0),
        });
        if let Some(m) = node.loop_next {
            vnext[t] = reader.value(m, 1);
        }
        last[t] = match ends[t] {
            End::Done => term.as_ref().map_or(-1.0, |tv| tv[n]),
            End::Truncated => values.at_final(env, t, 0).unwrap_or(0.0),
            End::No => 0.0,
        };
    }
    bellman_targets(
        &Sequence {
            kind: node.kind,
            r: &r,
            q: &q,
            v,
            vnext: &vnext,
            end: &ends,
            last: &last,
        },
        cfg.gamma,
        cfg.lambda,
        match cfg.loop_transition_gamma {
            Some(gamma) => LoopOperator::Transition {
                gamma,
                wait: cfg.loop_wait_cost.unwrap_or(1.0),
            },
            None => LoopOperator::Paper,
        },
    )
}

/// Samples an action from log-probabilities `lp` with a uniform `u`
/// (inverse CDF; the last action takes what rounding leaves).
pub(crate) fn sample(lp: &[f32], u: f32) -> usize {
    let mut acc = 0.0;
    for (k, l) in lp.iter().enumerate() {
        acc += l.exp();
        if u < acc {
            return k;
        }
    }
    lp.len().saturating_sub(1)
}

/// The PPO baselines' reward: per environment, the change of the spec's
/// finite-trace robustness of the episode so far, so an episode's return
/// telescopes to its robustness (minus the first state's).
#[derive(serde::Serialize, serde::Deserialize)]
pub(crate) struct RobustnessReward {
    /// Per environment, the propositions' values along the episode.
    history: Vec<Vec<f32>>,
    /// Per environment, the robustness of the episode so far.
    prefix_rho: Vec<f32>,
}

impl RobustnessReward {
    pub fn new(envs: usize) -> Self {
        RobustnessReward {
            history: vec![Vec::new(); envs],
            prefix_rho: vec![0.0; envs],
        }
    }

    /// The reward of environment `env`'s step from the state whose signals
    /// are `before` (read only at an episode's first step) to `after`.
    pub fn step(
        &mut self,
        task: &Task,
        arena: &Arena,
        formula: Fid,
        env: usize,
        before: &[f32],
        after: &[f32],
    ) -> f32 {
        let history = &mut self.history[env];
        if history.is_empty() {
            self.prefix_rho[env] = prefix_robustness(task, arena, formula, history, before);
        }
        let rho = prefix_robustness(task, arena, formula, history, after);
        let reward = rho - self.prefix_rho[env];
        self.prefix_rho[env] = rho;
        reward
    }

    /// Environment `env` starts a new episode.
    pub fn restart(&mut self, env: usize) {
        self.history[env].clear();
    }
}

/// The robustness of the spec on the episode so far after appending the
/// propositions' values at `sig`.
fn prefix_robustness(task: &Task, arena: &Arena, f: Fid, hist: &mut Vec<f32>, sig: &[f32]) -> f32 {
    let m = task.aps.len();
    hist.extend(task.aps.iter().map(|code| dvg_runtime::vm::run(code, sig)));
    let len = hist.len() / m.max(1);
    let h: &[f32] = hist;
    let ap = move |t: usize, a: u32| f64::from(h[t * m + a as usize]);
    on_episode(arena, f, len, &ap) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn annealing_falls_linearly_to_zero_and_is_off_by_default() {
        let off = Config {
            steps: 1000,
            ..Config::default()
        };
        assert_eq!(lr_scale(&off, 0), 1.0);
        assert_eq!(lr_scale(&off, 999), 1.0);
        let on = Config {
            anneal_lr: true,
            ..off
        };
        assert_eq!(lr_scale(&on, 0), 1.0);
        assert!((lr_scale(&on, 250) - 0.75).abs() < 1e-6);
        assert!((lr_scale(&on, 900) - 0.1).abs() < 1e-6);
        // The last iteration may overshoot the budget; the rate never goes negative.
        assert_eq!(lr_scale(&on, 1000), 0.0);
        assert_eq!(lr_scale(&on, 1200), 0.0);
    }
}

#[cfg(test)]
mod lcrl_tests {
    use super::*;
    use crate::lcrl::Product;

    /// The product's rewards and rejections against the propositions
    /// themselves, on breadth 1 (`G !oob & G !obstacles & F target0`) with
    /// untrained networks: a transition pays only once `target0` has been
    /// positive at a safe state of the episode (the state it reaches
    /// included), and an episode ends `Done` only where a safety
    /// proposition is not negative (a violation, or exactly 0, which
    /// satisfies neither literal) or the simulator terminated.
    #[test]
    fn lcrl_pays_only_after_the_target_and_rejects_only_on_a_violation() {
        let text = dvgc::gen::spec_text(dvgc::gen::Family::Breadth, 1).unwrap();
        let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("b1", text)).unwrap();
        let task = Task::new(&spec, &dvg).unwrap();
        let ap = |name: &str| spec.aps.iter().position(|a| a.name == name).unwrap();
        let (oob, obstacles, target) = (ap("oob"), ap("obstacles"), ap("target0"));
        let cfg = Config {
            algo: Algo::Lcrl,
            envs: 64,
            rollout: 300,
            threads: 1,
            hidden: vec![16],
            train_horizon: Some(250),
            ..Config::default()
        };
        let mut l = Learner::new(&task, &cfg, Some(Product::of(&dvg).unwrap()));
        let (batch, _) = l.collect(&task, &dvg.arena, dvg.formula, &cfg);
        let value = |row: Row, a: usize| dvg_runtime::vm::run(&task.aps[a], batch.signals(row));
        let safe = |row: Row| value(row, oob) < 0.0 && value(row, obstacles) < 0.0;
        let (mut paid, mut rejected, mut truncated) = (0, 0, 0);
        for env in 0..cfg.envs {
            let start = Row::State { env, t: 0 };
            let mut reached = safe(start) && value(start, target) > 0.0;
            for t in 0..cfg.rollout {
                let tr = batch.transition(env, t);
                let next = match tr.end {
                    End::No => Row::State { env, t: t + 1 },
                    _ => Row::Final { env, t },
                };
                reached |= safe(next) && value(next, target) > 0.0;
                if tr.reward > 0.0 {
                    paid += 1;
                    assert!(reached, "env {env} step {t} paid before the target");
                    assert!((tr.reward - (1.0 - cfg.gamma)).abs() < 1e-7);
                }
                match tr.end {
                    End::Done => {
                        rejected += 1;
                        assert!(!safe(next), "env {env} step {t} rejected at a safe state");
                    }
                    End::No => assert!(safe(next), "env {env} step {t} goes on after a violation"),
                    End::Truncated => truncated += 1,
                }
                if tr.end != End::No {
                    let first = Row::State { env, t: t + 1 };
                    reached = safe(first) && value(first, target) > 0.0;
                }
            }
        }
        println!("{paid} paid transitions, {rejected} rejections, {truncated} truncations");
        assert!(
            paid > 0 && rejected > 0 && truncated > 0,
            "the check saw every case"
        );
    }
}
