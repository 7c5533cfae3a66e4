//! Phases 4 and 5 of an iteration: advantages from the targets, and the
//! clipped-PPO epochs that update actor and critic.

use dvg_runtime::MAX_AGENTS;
use dvg_sim::double_int::ACTIONS_PER_AGENT;
use dvg_sim::rng::SplitMix64;

use super::rollout::{Rollout, Row};
use super::{log_softmax, Learner, Targets};
use crate::mlp::par_grad;
use crate::task::Task;
use crate::{Algo, Config};

impl Learner {
    /// Phase 4: returns minus the critic, normalised over the batch, or
    /// with `node_advantages` per node with the node's spread floored at
    /// a share of the batch's: a node with nothing left to learn (a
    /// safety node far from danger) has near-zero advantages, and scaling
    /// those to unit variance would train its policy on critic noise.
    pub(super) fn advantages(
        &self,
        task: &Task,
        batch: &Rollout,
        targets: &Targets,
        cfg: &Config,
    ) -> Vec<f32> {
        let mut adv: Vec<f32> = targets
            .returns
            .iter()
            .zip(&targets.baseline)
            .map(|(g, v)| g - v)
            .collect();
        let per_node = cfg.algo == Algo::Vdppo && cfg.node_advantages;
        let groups = if per_node { task.nodes.len() } else { 1 };
        let group_of = |i: usize| {
            if groups > 1 {
                self.shares.env_node[batch.sample(i).0]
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
        if let (Some(weight), Some(safety)) = (cfg.safety_advantage, &targets.safety) {
            add_safety(&mut adv, safety, weight);
        }
        adv
    }

    /// Phase 5: `cfg.epochs` passes over the batch in shuffled minibatches,
    /// each a clipped-PPO step of the actor (with the entropy bonus) and a
    /// squared-error step of the critic. Returns the mean entropy per agent.
    pub(super) fn update(
        &mut self,
        task: &Task,
        batch: &Rollout,
        targets: &Targets,
        adv: &[f32],
        cfg: &Config,
    ) -> f64 {
        let samples = batch.samples();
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
                let (ga, h) = par_grad(chunk.len(), cfg.threads, |a, b| {
                    self.actor_gradient(task, batch, adv, cfg, &chunk[a..b], chunk.len())
                });
                entropy += h;
                entropy_n += chunk.len();
                self.actor_opt.step(&mut self.actor.params, &ga);
                let (gc, _) = par_grad(chunk.len(), cfg.threads, |a, b| {
                    self.critic_gradient(task, batch, targets, cfg, &chunk[a..b], chunk.len())
                });
                self.critic_opt.step(&mut self.critic.params, &gc);
            }
        }
        entropy / entropy_n.max(1) as f64 / batch.agents as f64
    }

    /// The network inputs of a minibatch's samples.
    fn inputs_of(&self, task: &Task, batch: &Rollout, cfg: &Config, samples: &[usize]) -> Vec<f32> {
        let inputs = self.inputs(task);
        let mut x = vec![0.0f32; samples.len() * inputs];
        for (xi, &i) in x.chunks_exact_mut(inputs).zip(samples) {
            let (env, t) = batch.sample(i);
            let row = Row::State { env, t };
            let node = self.node_of(cfg, env).unwrap_or(0);
            self.write_row(task, cfg, batch, row, node, xi);
        }
        x
    }

    /// The clipped-PPO loss's gradient (plus the entropy bonus's) over
    /// `samples`, part of a minibatch of `minibatch` samples; and the sum
    /// of the agents' entropies.
    fn actor_gradient(
        &self,
        task: &Task,
        batch: &Rollout,
        adv: &[f32],
        cfg: &Config,
        samples: &[usize],
        minibatch: usize,
    ) -> (Vec<f32>, f64) {
        let n = minibatch as f32;
        let out = task.actor_outputs();
        let x = self.inputs_of(task, batch, cfg, samples);
        let tape = self.actor_tape(&x, samples.len());
        let mut dz = vec![0.0f32; samples.len() * out];
        let mut ent = 0.0f64;
        for ((z, dz), &i) in tape
            .output()
            .chunks_exact(out)
            .zip(dz.chunks_exact_mut(out))
            .zip(samples)
        {
            let (env, t) = batch.sample(i);
            let taken = Taken {
                actions: batch.actions(env, t),
                logp: &batch.transition(env, t).logp[..batch.agents],
                advantage: adv[i],
            };
            ent += clipped_policy_gradient(z, &taken, cfg, n, dz);
        }
        (self.actor.backward(&tape, &dz), ent)
    }

    /// The critic's squared-error gradient over `samples` of a minibatch
    /// of `minibatch`.
    fn critic_gradient(
        &self,
        task: &Task,
        batch: &Rollout,
        targets: &Targets,
        cfg: &Config,
        samples: &[usize],
        minibatch: usize,
    ) -> (Vec<f32>, f64) {
        let n = minibatch as f32;
        let x = self.inputs_of(task, batch, cfg, samples);
        let tape = self.critic.forward(&x, samples.len());
        let dv: Vec<f32> = samples
            .iter()
            .zip(tape.output())
            .map(|(&i, &v)| (v - targets.returns[i]) / n)
            .collect();
        (self.critic.backward(&tape, &dv), 0.0)
    }
}

/// `safety_advantage`: adds `weight` times the safety advantages, scaled
/// to unit spread over the samples that have one (a node without an Avoid
/// node has none), to the normalised node advantages.
fn add_safety(adv: &mut [f32], safety: &[Option<f32>], weight: f32) {
    let with: Vec<f64> = safety.iter().flatten().map(|&s| f64::from(s)).collect();
    if with.is_empty() {
        return;
    }
    let n = with.len() as f64;
    let mean = with.iter().sum::<f64>() / n;
    let sd = (with.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / n).sqrt() as f32 + 1e-8;
    for (a, s) in adv.iter_mut().zip(safety) {
        if let Some(s) = s {
            *a += weight * (s - mean as f32) / sd;
        }
    }
}

/// What the behaviour policy did at a sample: each agent's action, its
/// log-probability then, and the sample's advantage.
pub(crate) struct Taken<'a> {
    pub actions: &'a [u8],
    pub logp: &'a [f32],
    pub advantage: f32,
}

/// The gradient, with respect to one sample's logits `z` (per agent
/// [`ACTIONS_PER_AGENT`] of them), of the clipped-PPO loss plus the
/// entropy bonus, each divided by the minibatch size `n`, written into
/// `dz`; returns the sum of the agents' entropies.
///
/// The ratio is the joint action's, `Π_i π(a_i)/π_old(a_i)`, clipped as
/// one; with `agent_ratios` each agent's own, clipped apart, and the loss
/// the sum of the agents' clipped terms (MAPPO's): with a joint ratio the
/// clip range is shared by the team, so each of N agents may move its
/// policy about 1/N as far per iteration as a lone agent before the
/// sample's gradient is cut.
pub(crate) fn clipped_policy_gradient(
    z: &[f32],
    taken: &Taken,
    cfg: &Config,
    n: f32,
    dz: &mut [f32],
) -> f64 {
    const A: usize = ACTIONS_PER_AGENT;
    let mut lp = vec![0.0f32; A];
    let mut probs = vec![0.0f32; z.len()];
    let mut new_logp = [0.0f32; MAX_AGENTS];
    let mut hs = [0.0f32; MAX_AGENTS];
    for (ag, zz) in z.chunks_exact(A).enumerate() {
        hs[ag] = log_softmax(zz, &mut lp);
        new_logp[ag] = lp[usize::from(taken.actions[ag])];
        for (p, l) in probs[ag * A..][..A].iter_mut().zip(&lp) {
            *p = l.exp();
        }
    }
    let agents = taken.actions.len();
    let a_i = taken.advantage;
    // The surrogate's derivative by the log-ratio, 0 where it is clipped.
    let coef_of = |log_ratio: f32| {
        let ratio = log_ratio.exp();
        let clipped =
            (a_i >= 0.0 && ratio > 1.0 + cfg.clip) || (a_i < 0.0 && ratio < 1.0 - cfg.clip);
        if clipped {
            0.0
        } else {
            -ratio * a_i / n
        }
    };
    let mut coefs = [0.0f32; MAX_AGENTS];
    if cfg.agent_ratios {
        for ag in 0..agents {
            coefs[ag] = coef_of(new_logp[ag] - taken.logp[ag]);
        }
    } else {
        // Summed in agent order from 0, as the joint log-probability
        // always was.
        let joint = |lps: &[f32]| lps.iter().fold(0.0f32, |s, l| s + l);
        let coef = coef_of(joint(&new_logp[..agents]) - joint(taken.logp));
        coefs[..agents].fill(coef);
    }
    let mut ent = 0.0f64;
    for (ag, &act) in taken.actions.iter().enumerate() {
        let (h, coef) = (hs[ag], coefs[ag]);
        ent += f64::from(h);
        for c in 0..A {
            let p = probs[ag * A + c];
            let ind = if c == usize::from(act) { 1.0 } else { 0.0 };
            // dH/dz_c = −p_c (log p_c + H).
            let dh = -p * (p.max(1e-30).ln() + h);
            dz[ag * A + c] = coef * (ind - p) - cfg.entropy * dh / n;
        }
    }
    ent
}

#[cfg(test)]
mod tests {
    use super::{add_safety, clipped_policy_gradient, Taken};
    use crate::Config;
    use dvg_sim::double_int::ACTIONS_PER_AGENT as A;

    /// The clipped surrogate plus entropy bonus over the minibatch size,
    /// from its definition, in f64: `−(Σ_k min(r_k·Â, clip(r_k)·Â) + c·Σ_i
    /// H_i) / n`, the terms `k` the joint ratio or each agent's.
    fn loss(z: &[f64], actions: &[u8], old: &[f64], adv: f64, per_agent: bool) -> f64 {
        let (clip, entropy, n) = (0.1, 0.01, 4.0);
        let mut lps = Vec::new();
        let mut h = 0.0;
        for zz in z.chunks(A) {
            let m = zz.iter().cloned().fold(f64::MIN, f64::max);
            let lse = m + zz.iter().map(|v| (v - m).exp()).sum::<f64>().ln();
            let lp: Vec<f64> = zz.iter().map(|v| v - lse).collect();
            h -= lp.iter().map(|l| l.exp() * l).sum::<f64>();
            lps.push(lp);
        }
        let new: Vec<f64> = actions
            .iter()
            .zip(&lps)
            .map(|(&a, lp)| lp[usize::from(a)])
            .collect();
        let term = |log_ratio: f64| {
            let r = log_ratio.exp();
            (r * adv).min(r.clamp(1.0 - clip, 1.0 + clip) * adv)
        };
        let surrogate: f64 = if per_agent {
            new.iter().zip(old).map(|(a, b)| term(a - b)).sum()
        } else {
            term(new.iter().sum::<f64>() - old.iter().sum::<f64>())
        };
        -(surrogate + entropy * h) / n
    }

    /// `clipped_policy_gradient` against central differences of the loss
    /// written from its definition, for three agents with the joint ratio
    /// and with each agent's, at ratios inside and outside the clip range
    /// and both signs of the advantage; with one agent the two agree.
    #[test]
    fn policy_gradient_matches_finite_differences_of_the_clipped_loss() {
        let mut rng = dvg_sim::rng::SplitMix64(41);
        let z: Vec<f32> = (0..3 * A).map(|_| 2.0 * rng.unit() - 1.0).collect();
        let actions = [2u8, 7, 4];
        let z64: Vec<f64> = z.iter().map(|&v| f64::from(v)).collect();
        let new: Vec<f64> = (0..3)
            .map(|ag| {
                let zz = &z64[ag * A..][..A];
                let m = zz.iter().cloned().fold(f64::MIN, f64::max);
                let lse = m + zz.iter().map(|v| (v - m).exp()).sum::<f64>().ln();
                zz[usize::from(actions[ag])] - lse
            })
            .collect();
        let mut differed = false;
        // Each agent 6 % more likely (jointly 19 %, outside a clip of
        // 10 %); one agent 20 % (outside) and the others inside.
        for ratios in [[1.06, 1.06, 1.06], [1.2, 0.97, 1.03]] {
            let old: Vec<f64> = new
                .iter()
                .zip(ratios)
                .map(|(l, r)| l - f64::ln(r))
                .collect();
            let old32: Vec<f32> = old.iter().map(|&v| v as f32).collect();
            for adv in [0.8, -0.5] {
                let mut grads = Vec::new();
                for per_agent in [false, true] {
                    let cfg = Config {
                        clip: 0.1,
                        entropy: 0.01,
                        agent_ratios: per_agent,
                        ..Config::default()
                    };
                    let taken = Taken {
                        actions: &actions,
                        logp: &old32,
                        advantage: adv as f32,
                    };
                    let mut dz = vec![0.0f32; z.len()];
                    clipped_policy_gradient(&z, &taken, &cfg, 4.0, &mut dz);
                    for k in 0..z.len() {
                        let step = 1e-5;
                        let (mut up, mut down) = (z64.clone(), z64.clone());
                        up[k] += step;
                        down[k] -= step;
                        let fd = (loss(&up, &actions, &old, adv, per_agent)
                            - loss(&down, &actions, &old, adv, per_agent))
                            / (2.0 * step);
                        assert!(
                            (f64::from(dz[k]) - fd).abs() < 1e-4,
                            "ratios {ratios:?}, advantage {adv}, per agent {per_agent}, logit {k}: {} vs {fd}",
                            dz[k]
                        );
                    }
                    grads.push(dz);
                }
                differed |= grads[0] != grads[1];
            }
        }
        assert!(
            differed,
            "the two ratios give different gradients somewhere"
        );
        // One agent: the joint ratio is the agent's.
        let one = [actions[0]];
        let old = [new[0] as f32 - f32::ln(1.06)];
        let grad = |per_agent| {
            let cfg = Config {
                agent_ratios: per_agent,
                ..Config::default()
            };
            let taken = Taken {
                actions: &one,
                logp: &old,
                advantage: 0.8,
            };
            let mut dz = vec![0.0f32; A];
            clipped_policy_gradient(&z[..A], &taken, &cfg, 4.0, &mut dz);
            dz
        };
        assert_eq!(grad(false), grad(true));
    }

    /// By hand: safety advantages 1 and 3 (mean 2, spread 1) at weight 0.5
    /// add −0.5 and +0.5; a sample without one is left as it was.
    #[test]
    fn safety_advantages_are_normalised_over_the_samples_that_have_one() {
        let mut adv = [0.25, -1.0, 2.0];
        add_safety(&mut adv, &[Some(1.0), None, Some(3.0)], 0.5);
        assert!((adv[0] - (0.25 - 0.5)).abs() < 1e-6, "{adv:?}");
        assert_eq!(adv[1], -1.0);
        assert!((adv[2] - 2.5).abs() < 1e-6, "{adv:?}");
        let mut none = [1.0, 2.0];
        add_safety(&mut none, &[None, None], 0.5);
        assert_eq!(none, [1.0, 2.0]);
    }
}
