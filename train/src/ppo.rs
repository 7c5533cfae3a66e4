//! One iteration of VDPPO (DESIGN §6) or of the PPO baseline: rollouts on
//! the batched simulator, λ-returns of each node's Bellman operator with
//! child Values bootstrapped from the current critic (VDPPO) or of the
//! robustness reward (PPO), then clipped-PPO updates of actor and critic.

use dvg_sim::double_int::{Batch, ACTIONS_PER_AGENT, TRAIN_HORIZON};
use dvg_sim::rng::SplitMix64;

use super::mlp::{par_grad, AdamW, Mlp};
use super::task::{Reader, Task};
use super::{Algo, Config};
use dvgc::dvg::NodeKind;
use dvgc::logic::robustness::{on_lasso, Lasso};
use dvgc::logic::{Arena, Fid};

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

/// The λ-return of one node's Bellman operator over a sequence of
/// transitions, computed backwards (DESIGN §6). `r[t]`, `q[t]` are the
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

/// Bellman λ-returns `G_t` for `t < T`.
pub fn bellman_targets(s: &Sequence, gamma: f32, lambda: f32) -> Vec<f32> {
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
            NodeKind::ReachAvoidLoop => {
                (1.0 - gamma) * r.min(q) + gamma * q.min(r.min(s.vnext[t]).max(y))
            }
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

/// The learner's state between iterations.
pub struct Learner {
    pub actor: Mlp,
    pub critic: Mlp,
    actor_opt: AdamW,
    critic_opt: AdamW,
    batch: Batch,
    /// Node each environment trains (VDPPO), fixed.
    env_node: Vec<usize>,
    age: Vec<usize>,
    rngs: Vec<SplitMix64>,
    /// Per environment, the propositions' values along the episode (PPO).
    history: Vec<Vec<f32>>,
    prefix_rho: Vec<f32>,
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

fn one_hot_inputs(task: &Task, algo: Algo) -> usize {
    task.dim
        + match algo {
            Algo::Vdppo => task.nodes.len(),
            Algo::Ppo => 0,
        }
}

/// Writes the network input of a state row for a node: the state scaled
/// by [`Task::scales`], then the node's one-hot.
fn write_input(out: &mut [f32], sig: &[f32], scales: &[f32], node: Option<(usize, f32)>) {
    let (s, hot) = out.split_at_mut(sig.len());
    for ((o, x), k) in s.iter_mut().zip(sig).zip(scales) {
        *o = x * k;
    }
    hot.fill(0.0);
    if let Some((n, v)) = node {
        hot[n] = v;
    }
}

/// Log-softmax of one agent's logits into `out`; returns the entropy.
fn log_softmax(z: &[f32], out: &mut [f32]) -> f32 {
    let m = z.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    let lse = m + z.iter().map(|v| (v - m).exp()).sum::<f32>().ln();
    let mut h = 0.0;
    for (o, v) in out.iter_mut().zip(z) {
        *o = v - lse;
        h -= o.exp() * *o;
    }
    h
}

/// The node each environment trains: evenly (the authors'), or with
/// `dependency_shares`, in proportion to 1 + the number of nodes that
/// read the node's Value, directly or not — every parent's targets
/// bootstrap from its children's critics, so the leaves (above all the
/// safety node every other node reads) get the most data.
fn node_shares(task: &Task, cfg: &Config, nodes: usize) -> Vec<usize> {
    if cfg.algo != Algo::Vdppo || !cfg.dependency_shares {
        return (0..cfg.envs).map(|e| e % nodes).collect();
    }
    let n = task.nodes.len();
    // readers[k]: nodes that read k, transitively (children come first).
    let mut readers = vec![std::collections::BTreeSet::new(); n];
    for p in (0..n).rev() {
        let above: Vec<usize> = readers[p].iter().copied().collect();
        for &c in &task.nodes[p].deps {
            if c < n && c != p {
                readers[c].insert(p);
                readers[c].extend(above.iter().copied());
            }
        }
    }
    let weights: Vec<f64> = readers.iter().map(|r| 1.0 + r.len() as f64).collect();
    let total: f64 = weights.iter().sum();
    // Largest-remainder apportionment, at least one environment a node.
    let mut count: Vec<usize> = weights
        .iter()
        .map(|w| ((w / total) * cfg.envs as f64).floor().max(1.0) as usize)
        .collect();
    while count.iter().sum::<usize>() < cfg.envs {
        let k = (0..n)
            .max_by(|&a, &b| {
                let ra = weights[a] / total * cfg.envs as f64 - count[a] as f64;
                let rb = weights[b] / total * cfg.envs as f64 - count[b] as f64;
                ra.total_cmp(&rb)
            })
            .unwrap_or(0);
        count[k] += 1;
    }
    let mut out: Vec<usize> = Vec::with_capacity(cfg.envs);
    // Interleave so every node's environments spread over the batch.
    while out.len() < cfg.envs {
        for (k, left) in count.iter_mut().enumerate() {
            if *left > 0 && out.len() < cfg.envs {
                out.push(k);
                *left -= 1;
            }
        }
    }
    out
}

impl Learner {
    pub fn new(task: &Task, cfg: &Config) -> Self {
        let inputs = one_hot_inputs(task, cfg.algo);
        let mut sizes = vec![inputs];
        sizes.extend(&cfg.hidden);
        let mut actor_sizes = sizes.clone();
        actor_sizes.push(task.actor_outputs());
        sizes.push(1);
        let actor = Mlp::new(&actor_sizes, 0.01, cfg.seed ^ 0xAC70);
        let critic = Mlp::new(&sizes, 1.0, cfg.seed ^ 0xC217);
        let batch = task.env.initial(cfg.envs, cfg.seed);
        let nodes = match cfg.algo {
            Algo::Vdppo => task.nodes.len(),
            Algo::Ppo => 1,
        };
        let rngs: Vec<SplitMix64> = (0..cfg.envs)
            .map(|e| SplitMix64::stream(cfg.seed ^ 0x5A3B, e as u64))
            .collect();
        // Stagger episode ages so resets spread over iterations.
        let age = (0..cfg.envs).map(|e| e * 7 % TRAIN_HORIZON).collect();
        let mut l = Learner {
            actor_opt: AdamW::new(actor.params.len(), cfg.actor_lr, cfg.max_grad_norm),
            critic_opt: AdamW::new(critic.params.len(), cfg.critic_lr, cfg.max_grad_norm),
            actor,
            critic,
            batch,
            env_node: node_shares(task, cfg, nodes),
            age,
            rngs,
            history: vec![Vec::new(); cfg.envs],
            prefix_rho: vec![0.0; cfg.envs],
            env_steps: 0,
        };
        if cfg.algo == Algo::Ppo {
            for e in 0..cfg.envs {
                l.history[e].clear();
            }
        }
        l
    }

    /// One rollout of `cfg.rollout` steps of every environment, the
    /// targets, and the PPO epochs.
    pub fn iterate(&mut self, task: &Task, arena: &Arena, formula: Fid, cfg: &Config) -> IterStats {
        let rate = lr_scale(cfg, self.env_steps);
        self.actor_opt.lr = cfg.actor_lr * rate;
        self.critic_opt.lr = cfg.critic_lr * rate;
        let envs = cfg.envs;
        let steps = cfg.rollout;
        let dim = task.dim;
        let agents = task.agents;
        let inputs = one_hot_inputs(task, cfg.algo);
        let vdppo = cfg.algo == Algo::Vdppo;
        let node_of = |e: usize| if vdppo { Some(self.env_node[e]) } else { None };
        let bound_floor = cfg.safety_bound_floor.unwrap_or(f32::NEG_INFINITY);
        let bound_of = |n: usize| {
            if cfg.safety_bound {
                task.nodes[n].safety
            } else {
                None
            }
        };
        let mut stats = IterStats::default();

        // Rollout.
        let mut sig = vec![0.0f32; envs * (steps + 1) * dim];
        let mut actions = vec![0u8; envs * steps * agents];
        let mut logp = vec![0.0f32; envs * steps];
        let mut end = vec![End::No; envs * steps];
        let mut final_sig = vec![0.0f32; envs * steps * dim];
        let mut reward = vec![0.0f32; envs * steps];
        let mut obs = vec![0.0f32; envs * inputs];
        let mut lp = vec![0.0f32; ACTIONS_PER_AGENT];
        for t in 0..=steps {
            for e in 0..envs {
                let row = &mut sig[(e * (steps + 1) + t) * dim..][..dim];
                task.env.signals(&self.batch, e, row);
            }
            if t == steps {
                break;
            }
            for e in 0..envs {
                let row = &sig[(e * (steps + 1) + t) * dim..][..dim];
                write_input(
                    &mut obs[e * inputs..][..inputs],
                    row,
                    &task.scales,
                    node_of(e).map(|n| (n, cfg.node_input)),
                );
            }
            let logits = self.actor.forward_par(&obs, envs, cfg.threads);
            let out = task.actor_outputs();
            for e in 0..envs {
                let mut total = 0.0;
                for i in 0..agents {
                    let z = &logits[e * out + i * ACTIONS_PER_AGENT..][..ACTIONS_PER_AGENT];
                    log_softmax(z, &mut lp);
                    let u = self.rngs[e].unit();
                    let mut acc = 0.0;
                    let mut pick = ACTIONS_PER_AGENT - 1;
                    for (k, l) in lp.iter().enumerate() {
                        acc += l.exp();
                        if u < acc {
                            pick = k;
                            break;
                        }
                    }
                    actions[(e * steps + t) * agents + i] = pick as u8;
                    total += lp[pick];
                }
                logp[e * steps + t] = total;
            }
            let step_actions: Vec<u8> = (0..envs)
                .flat_map(|e| actions[(e * steps + t) * agents..][..agents].to_vec())
                .collect();
            task.env.step(&mut self.batch, &step_actions, cfg.threads);
            self.env_steps += envs as u64;
            for e in 0..envs {
                self.age[e] += 1;
                let done = task.env.terminated(&self.batch, e);
                let k = e * steps + t;
                if !vdppo {
                    let mut row = vec![0.0; dim];
                    task.env.signals(&self.batch, e, &mut row);
                    if self.history[e].is_empty() {
                        let first = &sig[(e * (steps + 1) + t) * dim..][..dim];
                        let rho =
                            prefix_robustness(task, arena, formula, &mut self.history[e], first);
                        self.prefix_rho[e] = rho;
                    }
                    let rho = prefix_robustness(task, arena, formula, &mut self.history[e], &row);
                    reward[k] = rho - self.prefix_rho[e];
                    self.prefix_rho[e] = rho;
                }
                if done || self.age[e] >= TRAIN_HORIZON {
                    end[k] = if done { End::Done } else { End::Truncated };
                    stats.episodes += 1;
                    stats.crashes += usize::from(done);
                    task.env
                        .signals(&self.batch, e, &mut final_sig[k * dim..][..dim]);
                    task.env.reset(&mut self.batch, e, &mut self.rngs[e]);
                    self.age[e] = 0;
                    self.history[e].clear();
                }
            }
        }

        // Critic queries: every (row, node) the targets read.
        let main_rows = envs * (steps + 1);
        let row_sig = |row: usize| -> &[f32] {
            if row < main_rows {
                &sig[row * dim..][..dim]
            } else {
                &final_sig[(row - main_rows) * dim..][..dim]
            }
        };
        let nodes_read = |e: usize| -> Vec<usize> {
            match node_of(e) {
                Some(n) => {
                    let mut v = vec![n];
                    v.extend(&task.nodes[n].deps);
                    if let Some(a) = bound_of(n) {
                        if !v.contains(&a) {
                            v.push(a);
                        }
                    }
                    v
                }
                None => vec![0],
            }
        };
        let mut queries: Vec<(usize, usize)> = Vec::new();
        let mut slot = vec![usize::MAX; envs]; // first query of env's main rows
        let mut final_slot = vec![usize::MAX; envs * steps];
        for e in 0..envs {
            let read = nodes_read(e);
            slot[e] = queries.len();
            for t in 0..=steps {
                for &n in &read {
                    queries.push((e * (steps + 1) + t, n));
                }
            }
            for t in 0..steps {
                if end[e * steps + t] == End::Truncated {
                    final_slot[e * steps + t] = queries.len();
                    for &n in &read {
                        queries.push((main_rows + e * steps + t, n));
                    }
                }
            }
        }
        let values = self.critic_values(
            &queries,
            &row_sig,
            &task.scales,
            inputs,
            vdppo.then_some(cfg.node_input),
            cfg.threads,
        );

        // Proposition values at every row.
        let nprops = task.props.len();
        let total_rows = main_rows + envs * steps;
        let mut props = vec![0.0f32; total_rows * nprops];
        if vdppo {
            for row in 0..total_rows {
                if row >= main_rows && end[row - main_rows] == End::No {
                    continue;
                }
                let s = row_sig(row);
                for (p, code) in task.props.iter().enumerate() {
                    props[row * nprops + p] = dvg_runtime::vm::run(code, s);
                }
            }
        }

        // Targets.
        let mut targets = vec![0.0f32; envs * steps];
        let mut baseline = vec![0.0f32; envs * steps];
        let mut loss_sum = vec![0.0f64; if vdppo { task.nodes.len() } else { 1 }];
        let mut loss_n = vec![0usize; loss_sum.len()];
        for e in 0..envs {
            let read = nodes_read(e);
            let k = read.len();
            let main_v = |t: usize, j: usize| values[slot[e] + t * k + j];
            let v: Vec<f32> = (0..=steps).map(|t| main_v(t, 0)).collect();
            let ends = &end[e * steps..][..steps];
            let g = if let Some(n) = node_of(e) {
                let node = &task.nodes[n];
                let terminal = |t: usize| {
                    let row = main_rows + e * steps + t;
                    task.terminal_values(&|p| props[row * nprops + p])
                };
                let mut last = vec![0.0f32; steps];
                let mut r = vec![0.0f32; steps];
                let mut q = vec![0.0f32; steps];
                let mut vnext = vec![0.0f32; steps];
                for t in 0..steps {
                    let term = (ends[t] == End::Done).then(|| terminal(t));
                    let reader = Along {
                        task,
                        read: &read,
                        e,
                        t,
                        steps,
                        main_rows,
                        nprops,
                        props: &props,
                        values: &values,
                        slot: &slot,
                        final_slot: &final_slot,
                        end: &end,
                        terminal: term.as_deref(),
                    };
                    q[t] = node.avoid.eval(&reader, 0);
                    if let Some(a) = bound_of(n) {
                        q[t] = q[t].min(reader.value(a, 0).max(bound_floor));
                    }
                    r[t] = node.reach.as_ref().map_or(-1.0, |x| x.eval(&reader, 0));
                    if let Some(m) = node.loop_next {
                        vnext[t] = reader.value(m, 1);
                    }
                    last[t] = match ends[t] {
                        End::Done => term.as_ref().map_or(-1.0, |tv| tv[n]),
                        End::Truncated => values[final_slot[e * steps + t]],
                        End::No => 0.0,
                    };
                }
                bellman_targets(
                    &Sequence {
                        kind: node.kind,
                        r: &r,
                        q: &q,
                        v: &v,
                        vnext: &vnext,
                        end: ends,
                        last: &last,
                    },
                    cfg.gamma,
                    cfg.lambda,
                )
            } else {
                let last: Vec<f32> = (0..steps)
                    .map(|t| match ends[t] {
                        End::Truncated => values[final_slot[e * steps + t]],
                        _ => 0.0,
                    })
                    .collect();
                reward_targets(
                    &reward[e * steps..][..steps],
                    &v,
                    ends,
                    &last,
                    cfg.gamma,
                    cfg.lambda,
                )
            };
            let ln = node_of(e).unwrap_or(0);
            for t in 0..steps {
                targets[e * steps + t] = g[t];
                baseline[e * steps + t] = v[t];
                loss_sum[ln] += f64::from((g[t] - v[t]).powi(2));
                loss_n[ln] += 1;
            }
        }
        stats.value_loss = loss_sum
            .iter()
            .zip(&loss_n)
            .map(|(s, n)| if *n > 0 { s / *n as f64 } else { 0.0 })
            .collect();

        // Advantages, normalised over the batch or per node.
        let mut adv: Vec<f32> = targets.iter().zip(&baseline).map(|(g, v)| g - v).collect();
        let groups = if vdppo && cfg.node_advantages {
            task.nodes.len()
        } else {
            1
        };
        let group_of = |i: usize| {
            if groups > 1 {
                self.env_node[i / steps]
            } else {
                0
            }
        };
        let mut sum = vec![0.0f64; groups];
        let mut sq = vec![0.0f64; groups];
        let mut count = vec![0usize; groups];
        for (i, &a) in adv.iter().enumerate() {
            let g = group_of(i);
            sum[g] += f64::from(a);
            sq[g] += f64::from(a) * f64::from(a);
            count[g] += 1;
        }
        // A node's spread is floored at a share of the batch's: a node
        // with nothing left to learn (a safety node far from danger) has
        // near-zero advantages, and scaling those to unit variance would
        // train its policy on critic noise.
        let total_n = count.iter().sum::<usize>().max(1) as f64;
        let total_mean = sum.iter().sum::<f64>() / total_n;
        let total_sd = (sq.iter().sum::<f64>() / total_n - total_mean * total_mean)
            .max(0.0)
            .sqrt();
        let floor = if groups > 1 {
            f64::from(cfg.node_advantage_floor) * total_sd
        } else {
            0.0
        };
        let norm: Vec<(f32, f32)> = (0..groups)
            .map(|g| {
                let n = count[g].max(1) as f64;
                let mean = sum[g] / n;
                let var = (sq[g] / n - mean * mean).max(0.0);
                (mean as f32, var.sqrt().max(floor) as f32 + 1e-8)
            })
            .collect();
        for (i, a) in adv.iter_mut().enumerate() {
            let (m, sd) = norm[group_of(i)];
            *a = (*a - m) / sd;
        }

        // PPO epochs over shuffled minibatches.
        let samples = envs * steps;
        let mut order: Vec<usize> = (0..samples).collect();
        let mut rng = SplitMix64(cfg.seed ^ self.env_steps);
        let mb = samples.div_ceil(cfg.minibatches.max(1));
        let mut entropy = 0.0f64;
        let mut entropy_n = 0usize;
        for _ in 0..cfg.epochs {
            for k in (1..samples).rev() {
                order.swap(k, rng.below(k + 1));
            }
            for chunk in order.chunks(mb) {
                let input_of = |i: usize, out: &mut [f32]| {
                    let (e, t) = (i / steps, i % steps);
                    write_input(
                        out,
                        &sig[(e * (steps + 1) + t) * dim..][..dim],
                        &task.scales,
                        node_of(e).map(|n| (n, cfg.node_input)),
                    );
                };
                let n = chunk.len() as f32;
                let out = task.actor_outputs();
                let (ga, h) = par_grad(chunk.len(), cfg.threads, |a, b| {
                    let rows = b - a;
                    let mut x = vec![0.0f32; rows * inputs];
                    for (j, &i) in chunk[a..b].iter().enumerate() {
                        input_of(i, &mut x[j * inputs..][..inputs]);
                    }
                    let tape = self.actor.forward(&x, rows);
                    let z = tape.output();
                    let mut dz = vec![0.0f32; rows * out];
                    let mut lp = vec![0.0f32; ACTIONS_PER_AGENT];
                    let mut ent = 0.0f64;
                    for (j, &i) in chunk[a..b].iter().enumerate() {
                        let mut new_logp = 0.0;
                        let mut hs = [0.0f32; 8];
                        let mut probs = vec![0.0f32; out];
                        for ag in 0..agents {
                            let zz = &z[j * out + ag * ACTIONS_PER_AGENT..][..ACTIONS_PER_AGENT];
                            hs[ag.min(7)] = log_softmax(zz, &mut lp);
                            let act = usize::from(actions[i * agents + ag]);
                            new_logp += lp[act];
                            for (c, l) in lp.iter().enumerate() {
                                probs[ag * ACTIONS_PER_AGENT + c] = l.exp();
                            }
                        }
                        let ratio = (new_logp - logp[i]).exp();
                        let a_i = adv[i];
                        let clipped = (a_i >= 0.0 && ratio > 1.0 + cfg.clip)
                            || (a_i < 0.0 && ratio < 1.0 - cfg.clip);
                        let coef = if clipped { 0.0 } else { -ratio * a_i / n };
                        for ag in 0..agents {
                            let act = usize::from(actions[i * agents + ag]);
                            let hh = hs[ag.min(7)];
                            ent += f64::from(hh);
                            for c in 0..ACTIONS_PER_AGENT {
                                let p = probs[ag * ACTIONS_PER_AGENT + c];
                                let ind = if c == act { 1.0 } else { 0.0 };
                                // dH/dz_c = −p_c (log p_c + H).
                                let dh = -p * (p.max(1e-30).ln() + hh);
                                dz[j * out + ag * ACTIONS_PER_AGENT + c] =
                                    coef * (ind - p) - cfg.entropy * dh / n;
                            }
                        }
                    }
                    (self.actor.backward(&tape, &dz), ent)
                });
                entropy += h;
                entropy_n += chunk.len();
                self.actor_opt.step(&mut self.actor.params, &ga);
                let (gc, _) = par_grad(chunk.len(), cfg.threads, |a, b| {
                    let rows = b - a;
                    let mut x = vec![0.0f32; rows * inputs];
                    for (j, &i) in chunk[a..b].iter().enumerate() {
                        input_of(i, &mut x[j * inputs..][..inputs]);
                    }
                    let tape = self.critic.forward(&x, rows);
                    let dv: Vec<f32> = chunk[a..b]
                        .iter()
                        .zip(tape.output())
                        .map(|(&i, &v)| (v - targets[i]) / n)
                        .collect();
                    (self.critic.backward(&tape, &dv), 0.0)
                });
                self.critic_opt.step(&mut self.critic.params, &gc);
            }
        }
        stats.entropy = entropy / entropy_n.max(1) as f64 / agents as f64;
        stats
    }

    /// The critic at each `(row, node)` query, clamped to [-1, 1].
    fn critic_values<'s>(
        &self,
        queries: &[(usize, usize)],
        row_sig: &dyn Fn(usize) -> &'s [f32],
        scales: &[f32],
        inputs: usize,
        node_input: Option<f32>,
        threads: usize,
    ) -> Vec<f32> {
        let mut out = Vec::with_capacity(queries.len());
        for chunk in queries.chunks(16384) {
            let mut x = vec![0.0f32; chunk.len() * inputs];
            for (j, &(row, node)) in chunk.iter().enumerate() {
                write_input(
                    &mut x[j * inputs..][..inputs],
                    row_sig(row),
                    scales,
                    node_input.map(|v| (node, v)),
                );
            }
            let v = self.critic.forward_par(&x, chunk.len(), threads);
            out.extend(v.iter().map(|v| v.clamp(-1.0, 1.0)));
        }
        out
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
    let lasso = Lasso {
        len,
        loop_start: len - 1,
        ap: &ap,
    };
    on_lasso(arena, f, &lasso)[0] as f32
}

/// A node's reads along environment `e`'s trajectory from step `t`.
struct Along<'a> {
    task: &'a Task,
    read: &'a [usize],
    e: usize,
    t: usize,
    steps: usize,
    main_rows: usize,
    nprops: usize,
    props: &'a [f32],
    values: &'a [f32],
    slot: &'a [usize],
    final_slot: &'a [usize],
    end: &'a [End],
    /// Terminal Values at the final state when transition `t` ended.
    terminal: Option<&'a [f32]>,
}

/// Where `shift` steps ahead lands: a main row `(t')`, or the final state
/// of transition `t'`.
enum At {
    Main(usize),
    Final(usize),
}

impl Along<'_> {
    fn at(&self, shift: usize) -> At {
        let mut t = self.t;
        for _ in 0..shift {
            if t >= self.steps {
                return At::Main(self.steps);
            }
            match self.end[self.e * self.steps + t] {
                End::No => t += 1,
                _ => return At::Final(t),
            }
        }
        At::Main(t)
    }
}

impl Reader for Along<'_> {
    fn prop(&self, p: usize, shift: usize) -> f32 {
        let row = match self.at(shift) {
            At::Main(t) => self.e * (self.steps + 1) + t,
            At::Final(t) => self.main_rows + self.e * self.steps + t,
        };
        self.props[row * self.nprops + p]
    }

    fn value(&self, node: usize, shift: usize) -> f32 {
        let Some(j) = self.read.iter().position(|&n| n == node) else {
            return -1.0;
        };
        let k = self.read.len();
        match self.at(shift) {
            At::Main(t) => self.values[self.slot[self.e] + t * k + j],
            At::Final(t) => match self.end[self.e * self.steps + t] {
                End::Truncated => self.values[self.final_slot[self.e * self.steps + t] + j],
                _ => {
                    if t == self.t {
                        if let Some(tv) = self.terminal {
                            return tv[node];
                        }
                    }
                    let row = self.main_rows + self.e * self.steps + t;
                    self.task
                        .terminal_values(&|p| self.props[row * self.nprops + p])[node]
                }
            },
        }
    }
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
