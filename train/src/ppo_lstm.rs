//! The PPO-LSTM baseline: PPO with a recurrent trunk on the PPO
//! baseline's reward (the change of the episode's robustness), which is
//! not Markov in the state, so a policy that remembers the episode can
//! learn what a feed-forward one cannot. As CleanRL's `ppo_atari_lstm`:
//! one LSTM layer ([`Lstm`], `hidden[0]` wide) reads the scaled state;
//! an actor head and a critic head (MLPs on the rest of `hidden`) read
//! its output; the loss is the clipped policy loss, the entropy bonus and
//! half the value loss, back-propagated through time over each
//! environment's rollout from the state it carried in (truncated BPTT),
//! episode starts zeroing the state.
//!
//! One iteration, as named phases over a typed [`Batch`]:
//!
//! 1. [`Recurrent::collect`]: `rollout` steps of every environment,
//!    carrying each one's LSTM state, sampling the actor;
//! 2. [`Recurrent::targets`]: λ-returns of the reward, bootstrapped from
//!    the critic at the rollout's end and at truncated episodes' ends;
//! 3. [`Recurrent::update`]: epochs over minibatches of whole
//!    environments' sequences.

use dvg_sim::double_int::ACTIONS_PER_AGENT;
use dvg_sim::env::EnvBatch;
use dvg_sim::rng::SplitMix64;
use dvgc::logic::{Arena, Fid};

use super::lstm::Lstm;
use super::mlp::{par_grad, AdamW, Mlp};
use super::ppo::{
    clipped_policy_gradient, log_softmax, lr_scale, optimiser, reward_targets, sample,
    train_horizon, End, IterStats, RobustnessReward, Taken,
};
use super::task::Task;
use super::Config;

/// The networks: the trunk and the two heads.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Networks {
    pub lstm: Lstm,
    pub actor: Mlp,
    pub critic: Mlp,
}

impl Networks {
    fn new(task: &Task, cfg: &Config) -> Self {
        let h = cfg.hidden[0];
        let mut head = vec![h];
        head.extend(&cfg.hidden[1..]);
        let mut actor = head.clone();
        actor.push(task.actor_outputs());
        head.push(1);
        Networks {
            lstm: Lstm::new(task.dim, h, cfg.seed ^ 0x157A),
            actor: Mlp::new(&actor, 0.01, cfg.seed ^ 0xAC70),
            critic: Mlp::new(&head, 1.0, cfg.seed ^ 0xC217),
        }
    }
}

/// One iteration's experience, `T` steps of `E` environments, laid out
/// step-major (`t·E + e`) as the LSTM reads it.
struct Batch {
    envs: usize,
    steps: usize,
    /// Scaled states `x_t`, `T × E × dim`.
    x: Vec<f32>,
    /// Whether environment `e` starts an episode at step `t`.
    starts: Vec<bool>,
    /// Each agent's action, `T × E × agents`.
    actions: Vec<u8>,
    /// The behaviour policy's log-probability of each agent's action,
    /// `T × E × agents`.
    logp: Vec<f32>,
    rewards: Vec<f32>,
    ends: Vec<End>,
    /// The critic at `x_t` (`(T + 1) × E`, the state after the last step
    /// included) and at the final state of truncated episodes (`T × E`).
    values: Vec<f32>,
    last: Vec<f32>,
    /// Each environment's LSTM state before step 0, `E × H` each.
    h0: Vec<f32>,
    c0: Vec<f32>,
}

/// The learner's state between iterations (what a [`crate::Snapshot`]
/// keeps).
#[derive(serde::Serialize, serde::Deserialize)]
pub struct Recurrent {
    pub nets: Networks,
    lstm_opt: AdamW,
    actor_opt: AdamW,
    critic_opt: AdamW,
    batch: EnvBatch,
    age: Vec<usize>,
    /// Whether each environment's next step starts an episode.
    fresh: Vec<bool>,
    rngs: Vec<SplitMix64>,
    robustness: RobustnessReward,
    /// Each environment's LSTM state, `E × H` each.
    h: Vec<f32>,
    c: Vec<f32>,
    pub env_steps: u64,
}

/// The weight of the value loss in the shared trunk's loss (CleanRL's).
const VALUE_COEF: f32 = 0.5;

impl Recurrent {
    pub fn new(task: &Task, cfg: &Config) -> Self {
        let nets = Networks::new(task, cfg);
        let optimiser = |params: usize, lr: f32| optimiser(params, lr, cfg);
        let hidden = nets.lstm.hidden;
        let horizon = train_horizon(task, cfg);
        Recurrent {
            lstm_opt: optimiser(nets.lstm.params.len(), cfg.actor_lr),
            actor_opt: optimiser(nets.actor.params.len(), cfg.actor_lr),
            critic_opt: optimiser(nets.critic.params.len(), cfg.critic_lr),
            nets,
            batch: task.env.training_initial(cfg.envs, cfg.seed),
            // Stagger episode ages so resets spread over iterations.
            age: (0..cfg.envs).map(|e| e * 7 % horizon).collect(),
            fresh: vec![true; cfg.envs],
            rngs: (0..cfg.envs)
                .map(|e| SplitMix64::stream(cfg.seed ^ 0x5A3B, e as u64))
                .collect(),
            robustness: RobustnessReward::new(cfg.envs),
            h: vec![0.0; cfg.envs * hidden],
            c: vec![0.0; cfg.envs * hidden],
            env_steps: 0,
        }
    }

    /// One iteration: collect, targets and advantages, update.
    pub fn iterate(&mut self, task: &Task, arena: &Arena, formula: Fid, cfg: &Config) -> IterStats {
        let rate = lr_scale(cfg, self.env_steps);
        self.lstm_opt.config.lr = cfg.actor_lr * rate;
        self.actor_opt.config.lr = cfg.actor_lr * rate;
        self.critic_opt.config.lr = cfg.critic_lr * rate;
        let (batch, ended, crashed) = self.collect(task, arena, formula, cfg);
        let (returns, value_loss) = self.targets(&batch, cfg);
        let adv = advantages(&batch, &returns);
        let entropy = self.update(task, &batch, &returns, &adv, cfg);
        IterStats {
            value_loss: vec![value_loss],
            entropy,
            crashes: crashed,
            episodes: ended,
            envs_per_node: Vec::new(),
        }
    }

    /// The scaled states of every environment now, `E × dim`.
    fn observe(&self, task: &Task) -> Vec<f32> {
        let mut x = vec![0.0f32; self.age.len() * task.dim];
        for (e, row) in x.chunks_exact_mut(task.dim).enumerate() {
            task.env.signals(&self.batch, e, row);
            for (v, k) in row.iter_mut().zip(&task.scales) {
                *v *= k;
            }
        }
        x
    }

    /// Phase 1: `cfg.rollout` steps of every environment.
    fn collect(
        &mut self,
        task: &Task,
        arena: &Arena,
        formula: Fid,
        cfg: &Config,
    ) -> (Batch, usize, usize) {
        let (envs, steps, dim, agents) = (cfg.envs, cfg.rollout, task.dim, task.agents);
        let outputs = task.actor_outputs();
        let horizon = train_horizon(task, cfg);
        let mut b = Batch {
            envs,
            steps,
            x: Vec::with_capacity(steps * envs * dim),
            starts: Vec::with_capacity(steps * envs),
            actions: vec![0; steps * envs * agents],
            logp: vec![0.0; steps * envs * agents],
            rewards: vec![0.0; steps * envs],
            ends: vec![End::No; steps * envs],
            values: vec![0.0; (steps + 1) * envs],
            last: vec![0.0; steps * envs],
            h0: self.h.clone(),
            c0: self.c.clone(),
        };
        let (mut ended, mut crashed) = (0, 0);
        let mut lp = vec![0.0f32; ACTIONS_PER_AGENT];
        let mut before = vec![0.0f32; dim];
        let mut after = vec![0.0f32; dim];
        for t in 0..=steps {
            let x = self.observe(task);
            let tape = self
                .nets
                .lstm
                .forward(&x, &self.h, &self.c, &self.fresh, 1, envs);
            let v = self.nets.critic.forward(&tape.h, envs);
            for (e, v) in v.output().iter().enumerate() {
                b.values[t * envs + e] = v.clamp(-1.0, 1.0);
            }
            if t == steps {
                // x_T's value only: the next rollout steps from here.
                break;
            }
            (self.h, self.c) = tape.last_state();
            b.x.extend(&x);
            b.starts.extend(&self.fresh);
            self.fresh.fill(false);
            let logits = self.nets.actor.forward(&tape.h, envs);
            for (e, z) in logits.output().chunks_exact(outputs).enumerate() {
                for (i, zi) in z.chunks_exact(ACTIONS_PER_AGENT).enumerate() {
                    log_softmax(zi, &mut lp);
                    let pick = sample(&lp, self.rngs[e].unit());
                    b.actions[(t * envs + e) * agents + i] = pick as u8;
                    b.logp[(t * envs + e) * agents + i] = lp[pick];
                }
            }
            let mut befores = Vec::with_capacity(envs * dim);
            for e in 0..envs {
                task.env.signals(&self.batch, e, &mut before);
                befores.extend_from_slice(&before);
            }
            task.env.step(
                &mut self.batch,
                &b.actions[t * envs * agents..][..envs * agents],
                cfg.threads,
            );
            self.env_steps += envs as u64;
            let mut truncated = Vec::new();
            for e in 0..envs {
                self.age[e] += 1;
                task.env.signals(&self.batch, e, &mut after);
                let prev = &befores[e * dim..][..dim];
                b.rewards[t * envs + e] =
                    self.robustness.step(task, arena, formula, e, prev, &after);
                let done = task.env.terminated(&self.batch, e);
                if done || self.age[e] >= horizon {
                    b.ends[t * envs + e] = if done { End::Done } else { End::Truncated };
                    ended += 1;
                    crashed += usize::from(done);
                    if !done {
                        truncated.push(e);
                    }
                }
            }
            self.bootstrap_truncated(task, &truncated, &mut b.last[t * envs..][..envs]);
            for e in 0..envs {
                if b.ends[t * envs + e] != End::No {
                    task.env.reset(&mut self.batch, e, &mut self.rngs[e]);
                    self.age[e] = 0;
                    self.fresh[e] = true;
                    self.robustness.restart(e);
                }
            }
        }
        (b, ended, crashed)
    }

    /// The critic at the final state of each truncated environment, read
    /// with the state it carried (before the reset), into `last[e]`.
    fn bootstrap_truncated(&self, task: &Task, envs: &[usize], last: &mut [f32]) {
        if envs.is_empty() {
            return;
        }
        let (dim, hidden) = (task.dim, self.nets.lstm.hidden);
        let all = self.observe(task);
        let mut x = Vec::with_capacity(envs.len() * dim);
        let (mut h, mut c) = (Vec::new(), Vec::new());
        for &e in envs {
            x.extend_from_slice(&all[e * dim..][..dim]);
            h.extend_from_slice(&self.h[e * hidden..][..hidden]);
            c.extend_from_slice(&self.c[e * hidden..][..hidden]);
        }
        let tape = self
            .nets
            .lstm
            .forward(&x, &h, &c, &vec![false; envs.len()], 1, envs.len());
        let v = self.nets.critic.forward(&tape.h, envs.len());
        for (&e, v) in envs.iter().zip(v.output()) {
            last[e] = v.clamp(-1.0, 1.0);
        }
    }

    /// Phase 2: every sample's λ-return (`T × E`), and the critic's mean
    /// squared error against them.
    fn targets(&self, b: &Batch, cfg: &Config) -> (Vec<f32>, f64) {
        let (envs, steps) = (b.envs, b.steps);
        let mut returns = vec![0.0f32; steps * envs];
        let mut loss = 0.0f64;
        for e in 0..envs {
            let column =
                |v: &[f32], n: usize| -> Vec<f32> { (0..n).map(|t| v[t * envs + e]).collect() };
            let v = column(&b.values, steps + 1);
            let ends: Vec<End> = (0..steps).map(|t| b.ends[t * envs + e]).collect();
            let g = reward_targets(
                &column(&b.rewards, steps),
                &v,
                &ends,
                &column(&b.last, steps),
                cfg.gamma,
                cfg.lambda,
            );
            for t in 0..steps {
                returns[t * envs + e] = g[t];
                loss += f64::from((g[t] - v[t]).powi(2));
            }
        }
        (returns, loss / (steps * envs).max(1) as f64)
    }

    /// Phase 3: `cfg.epochs` passes over the environments in shuffled
    /// minibatches of whole sequences, each minibatch's gradient summed
    /// over `cfg.threads` threads (each a share of its sequences); returns
    /// the mean entropy per agent.
    fn update(
        &mut self,
        task: &Task,
        b: &Batch,
        returns: &[f32],
        adv: &[f32],
        cfg: &Config,
    ) -> f64 {
        let envs = b.envs;
        let (na, nc) = (self.nets.actor.params.len(), self.nets.critic.params.len());
        let mut order: Vec<usize> = (0..envs).collect();
        let mut rng = SplitMix64(cfg.seed ^ self.env_steps);
        let per = envs.div_ceil(cfg.minibatches.max(1));
        let (mut entropy, mut entropy_n) = (0.0f64, 0usize);
        for _ in 0..cfg.epochs {
            for k in (1..envs).rev() {
                order.swap(k, rng.below(k + 1));
            }
            for group in order.chunks(per) {
                let n = (group.len() * b.steps) as f32;
                let (g, h) = par_grad(group.len(), cfg.threads, |from, to| {
                    self.sequences_gradient(task, b, returns, adv, cfg, &group[from..to], n)
                });
                entropy += h;
                entropy_n += group.len() * b.steps;
                let (ga, rest) = g.split_at(na);
                let (gc, gl) = rest.split_at(nc);
                self.actor_opt.step(&mut self.nets.actor.params, ga);
                self.critic_opt.step(&mut self.nets.critic.params, gc);
                self.lstm_opt.step(&mut self.nets.lstm.params, gl);
            }
        }
        entropy / entropy_n.max(1) as f64 / task.agents as f64
    }

    /// The loss's gradient over the sequences of environments `group`
    /// (part of a minibatch of `n` samples), as one vector: the actor
    /// head's, the critic head's, the trunk's; and the sum of the agents'
    /// entropies.
    #[allow(clippy::too_many_arguments)]
    fn sequences_gradient(
        &self,
        task: &Task,
        b: &Batch,
        returns: &[f32],
        adv: &[f32],
        cfg: &Config,
        group: &[usize],
        n: f32,
    ) -> (Vec<f32>, f64) {
        let (envs, steps, dim, agents) = (b.envs, b.steps, task.dim, task.agents);
        let hidden = self.nets.lstm.hidden;
        let outputs = task.actor_outputs();
        let rows = group.len();
        // The group's sequences, step-major as the LSTM reads them.
        let at = |t: usize, j: usize| t * envs + group[j];
        let mut x = Vec::with_capacity(steps * rows * dim);
        let mut starts = Vec::with_capacity(steps * rows);
        for t in 0..steps {
            for j in 0..rows {
                x.extend_from_slice(&b.x[at(t, j) * dim..][..dim]);
                starts.push(b.starts[at(t, j)]);
            }
        }
        let (mut h0, mut c0) = (Vec::new(), Vec::new());
        for &e in group {
            h0.extend_from_slice(&b.h0[e * hidden..][..hidden]);
            c0.extend_from_slice(&b.c0[e * hidden..][..hidden]);
        }
        let trunk = self.nets.lstm.forward(&x, &h0, &c0, &starts, steps, rows);
        let actor = self.nets.actor.forward(&trunk.h, steps * rows);
        let critic = self.nets.critic.forward(&trunk.h, steps * rows);
        let mut dz = vec![0.0f32; steps * rows * outputs];
        let mut dv = vec![0.0f32; steps * rows];
        let mut entropy = 0.0f64;
        for t in 0..steps {
            for j in 0..rows {
                let (i, s) = (at(t, j), t * rows + j);
                let taken = Taken {
                    actions: &b.actions[i * agents..][..agents],
                    logp: &b.logp[i * agents..][..agents],
                    advantage: adv[i],
                };
                let z = &actor.output()[s * outputs..][..outputs];
                let dzs = &mut dz[s * outputs..][..outputs];
                entropy += clipped_policy_gradient(z, &taken, cfg, n, dzs);
                dv[s] = VALUE_COEF * (critic.output()[s] - returns[i]) / n;
            }
        }
        let (mut g, dh_actor) = self.nets.actor.backward_with_input(&actor, &dz);
        let (gc, dh_critic) = self.nets.critic.backward_with_input(&critic, &dv);
        let dh: Vec<f32> = dh_actor
            .iter()
            .zip(&dh_critic)
            .map(|(a, c)| a + c)
            .collect();
        let (gl, _) = self.nets.lstm.backward(&trunk, &dh);
        g.extend(gc);
        g.extend(gl);
        (g, entropy)
    }
}

/// Returns minus the critic, normalised over the batch.
fn advantages(b: &Batch, returns: &[f32]) -> Vec<f32> {
    let adv: Vec<f32> = returns.iter().zip(&b.values).map(|(g, v)| g - v).collect();
    let n = adv.len().max(1) as f64;
    let mean = adv.iter().map(|&a| f64::from(a)).sum::<f64>() / n;
    let var = adv
        .iter()
        .map(|&a| (f64::from(a) - mean).powi(2))
        .sum::<f64>()
        / n;
    let sd = var.sqrt() as f32 + 1e-8;
    adv.iter().map(|a| (a - mean as f32) / sd).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The update reads a rollout as whole sequences from the state each
    /// environment carried in; collection stepped it one step at a time,
    /// resetting at episode starts. Both must see the same policy: the
    /// log-probabilities recomputed over the sequences equal the recorded
    /// ones (every PPO ratio starts at 1), across several episode starts.
    #[test]
    fn sequences_replay_what_collection_sampled() {
        let text = dvgc::gen::spec_text(dvgc::gen::Family::Breadth, 2).unwrap();
        let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("b2", text)).unwrap();
        let task = Task::new(&spec, &dvg).unwrap();
        let cfg = Config {
            algo: crate::Algo::PpoLstm,
            envs: 8,
            rollout: 40,
            hidden: vec![16, 16],
            threads: 1,
            train_horizon: Some(15),
            ..Config::default()
        };
        let mut l = Recurrent::new(&task, &cfg);
        // A second rollout starts from carried, non-zero states.
        for _ in 0..2 {
            let (b, ended, _) = l.collect(&task, &dvg.arena, dvg.formula, &cfg);
            assert!(ended >= 8, "episodes start inside the rollout");
            let (envs, steps, dim) = (b.envs, b.steps, task.dim);
            let trunk = l
                .nets
                .lstm
                .forward(&b.x, &b.h0, &b.c0, &b.starts, steps, envs);
            let logits = l.nets.actor.forward(&trunk.h, steps * envs);
            let values = l.nets.critic.forward(&trunk.h, steps * envs);
            let outputs = task.actor_outputs();
            let mut lp = vec![0.0f32; ACTIONS_PER_AGENT];
            for i in 0..steps * envs {
                let z = &logits.output()[i * outputs..][..outputs];
                log_softmax(z, &mut lp);
                let a = usize::from(b.actions[i]);
                assert!(
                    (lp[a] - b.logp[i]).abs() < 1e-5,
                    "sample {i}: {} vs {}",
                    lp[a],
                    b.logp[i]
                );
                let v = values.output()[i].clamp(-1.0, 1.0);
                assert!((v - b.values[i]).abs() < 1e-5, "sample {i}");
            }
            assert_eq!(b.x.len(), steps * envs * dim);
        }
    }
}
