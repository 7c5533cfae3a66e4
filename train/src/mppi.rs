//! The TL-MPPI baseline: sample-based trajectory optimisation of the
//! spec's finite-trace robustness, the plan then tracked by the agent —
//! no learning, a planner that reads the simulator as its model.
//!
//! **As the authors run it**: 1000 samples, horizon 100, 20 iterations,
//! noise shrunk ×0.6 per iteration, the best sample by finite-trace
//! robustness kept (their cost-weighted update is disabled). The
//! simulators act on the runtime's action lattice (9 actions an agent:
//! each axis −1, 0 or +1 of the speed limit), so the noise is over that
//! lattice: each sampled action is the plan's with probability `1 − ε_k`
//! and a uniform one with probability `ε_k = initial_noise · shrink^k`
//! (the authors' standard deviation of 10–50 on commands clipped to ±1
//! saturates almost every sample: `initial_noise = 1`, a uniform first
//! iteration, is its lattice analogue). Sample 0 is always the plan
//! itself, so the kept plan's robustness never falls.
//!
//! **Tracking**: the authors plan once at t = 0; a 100-step plan cannot
//! finish a task that needs 200 steps (depth 8), so here the agent
//! replans every `replan_every` steps (default: the horizon, i.e. one
//! plan after the other), warm-started from what is left of the last
//! plan. A sample's score is the robustness of the episode so far
//! followed by its planned steps, stopping at the first terminating
//! event, as evaluation scores a finished episode.
//!
//! **Budget**: a plan costs `samples · horizon · iterations` simulator
//! steps (2 · 10⁶ at the authors' settings); an evaluation episode of 512
//! steps makes ⌈512 / replan_every⌉ plans (6 at the defaults: 1.2 · 10⁷
//! simulator steps an episode), counted in [`EpisodeCost`].

use serde::{Deserialize, Serialize};

use dvg_sim::double_int::ACTIONS_PER_AGENT;
use dvg_sim::env::EnvBatch;
use dvg_sim::rng::SplitMix64;
use dvgc::dvg::Dvg;
use dvgc::logic::robustness::on_episode;
use dvgc::logic::{Arena, Fid};
use dvgc::spec::Spec;

use super::eval::{par_episodes, summarise, EvalReport, Path, Summary};
use super::task::Task;
use super::{Algo, TrainError};

/// The lattice's "no motion" action.
const HOVER: u8 = 4;

/// TL-MPPI's settings (the authors' by default).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MppiConfig {
    pub samples: usize,
    /// Steps a plan looks ahead.
    pub horizon: usize,
    pub iterations: usize,
    /// The share of a sample's actions drawn uniformly at the first
    /// iteration.
    pub initial_noise: f32,
    /// The factor the share shrinks by each iteration.
    pub shrink: f32,
    /// Steps of a plan the agent acts before planning again.
    pub replan_every: usize,
    pub seed: u64,
}

impl Default for MppiConfig {
    fn default() -> Self {
        MppiConfig {
            samples: 1000,
            horizon: 100,
            iterations: 20,
            initial_noise: 1.0,
            shrink: 0.6,
            replan_every: 100,
            seed: 0,
        }
    }
}

impl MppiConfig {
    pub fn check(&self) -> Result<(), TrainError> {
        let bad = |m: &str| Err(TrainError::Config(format!("mppi: {m}")));
        if self.samples == 0 || self.horizon == 0 || self.iterations == 0 {
            return bad("samples, horizon and iterations must be at least 1");
        }
        if self.replan_every == 0 || self.replan_every > self.horizon {
            return bad("replan_every must be 1 to horizon steps");
        }
        if !(0.0..=1.0).contains(&self.initial_noise) || !(0.0..=1.0).contains(&self.shrink) {
            return bad("initial_noise and shrink are shares: they must be in [0, 1]");
        }
        Ok(())
    }
}

/// A plan: `horizon × agents` actions, its score, and the simulator steps
/// it cost.
#[derive(Clone, Debug)]
pub struct Plan {
    pub actions: Vec<u8>,
    pub robustness: f64,
    pub sim_steps: u64,
}

/// What the planner needs to know of the task.
pub struct Problem<'a> {
    pub task: &'a Task,
    pub arena: &'a Arena,
    pub formula: Fid,
}

impl Problem<'_> {
    /// The score of each action sequence of `seqs` (`horizon × agents`
    /// each) from state `start` (a batch of one) after the trace `prefix`
    /// (the declared propositions' values per step, the current state's
    /// last): the finite-trace robustness of the prefix followed by the
    /// sequence's states up to its first terminating event.
    pub fn scores(
        &self,
        start: &EnvBatch,
        prefix: &[f32],
        seqs: &[u8],
        horizon: usize,
        threads: usize,
    ) -> Vec<f64> {
        let (task, n, m) = (self.task, self.task.agents, self.task.aps.len());
        let count = seqs.len() / (horizon * n).max(1);
        let mut batch = start.repeat(0, count);
        let mut traces = vec![0.0f32; count * horizon * m];
        let mut lens = vec![0usize; count];
        let mut alive = vec![true; count];
        let mut sig = vec![0.0f32; task.dim];
        let mut actions = vec![HOVER; count * n];
        for t in 0..horizon {
            for s in 0..count {
                actions[s * n..][..n].copy_from_slice(&seqs[(s * horizon + t) * n..][..n]);
            }
            task.env.step(&mut batch, &actions, 1);
            for s in 0..count {
                if !alive[s] {
                    continue;
                }
                task.env.signals(&batch, s, &mut sig);
                let out = &mut traces[(s * horizon + t) * m..][..m];
                for (o, code) in out.iter_mut().zip(&task.aps) {
                    *o = dvg_runtime::vm::run(code, &sig);
                }
                lens[s] += 1;
                alive[s] = !task.env.terminated(&batch, s);
            }
        }
        let p = prefix.len() / m.max(1);
        par_episodes(count, threads, |s| {
            let own = &traces[s * horizon * m..][..lens[s] * m];
            let ap = |t: usize, a: u32| {
                let a = a as usize;
                f64::from(if t < p {
                    prefix[t * m + a]
                } else {
                    own[(t - p) * m + a]
                })
            };
            on_episode(self.arena, self.formula, p + lens[s], &ap)
        })
    }

    /// The best plan the search finds from `start` after `prefix`,
    /// starting from `warm` (padded with hovering).
    pub fn plan(
        &self,
        start: &EnvBatch,
        prefix: &[f32],
        warm: &[u8],
        cfg: &MppiConfig,
        rng: &mut SplitMix64,
        threads: usize,
    ) -> Plan {
        let width = cfg.horizon * self.task.agents;
        let mut best: Vec<u8> = warm.iter().copied().take(width).collect();
        best.resize(width, HOVER);
        let mut best_score = f64::NEG_INFINITY;
        let mut sim_steps = 0u64;
        let mut seqs = vec![HOVER; cfg.samples * width];
        let mut noise = cfg.initial_noise;
        for _ in 0..cfg.iterations {
            for (s, seq) in seqs.chunks_exact_mut(width).enumerate() {
                for (a, &b) in seq.iter_mut().zip(&best) {
                    // Sample 0 is the plan itself.
                    *a = if s > 0 && rng.unit() < noise {
                        rng.below(ACTIONS_PER_AGENT) as u8
                    } else {
                        b
                    };
                }
            }
            let scores = self.scores(start, prefix, &seqs, cfg.horizon, threads);
            sim_steps += (cfg.samples * cfg.horizon) as u64;
            let top = (0..scores.len()).fold(0, |b, k| if scores[k] > scores[b] { k } else { b });
            if scores[top] > best_score {
                best_score = scores[top];
                best.copy_from_slice(&seqs[top * width..][..width]);
            }
            noise *= cfg.shrink;
        }
        Plan {
            actions: best,
            robustness: best_score,
            sim_steps,
        }
    }
}

/// What an evaluation episode cost the planner.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct EpisodeCost {
    pub plans: usize,
    pub sim_steps: u64,
}

/// Evaluates TL-MPPI on `episodes` initial conditions of `seed`, as
/// every policy is evaluated (`eval`): each episode plans and tracks
/// until its first terminating event or the evaluation horizon, and is
/// scored by the spec's finite-trace robustness. Episodes run in parallel
/// over `threads`; returns the report and each episode's cost.
pub fn evaluate(
    spec: &Spec,
    dvg: &Dvg,
    cfg: &MppiConfig,
    episodes: usize,
    seed: u64,
    threads: usize,
) -> Result<(EvalReport, Vec<EpisodeCost>), TrainError> {
    cfg.check()?;
    let task = Task::new(spec, dvg)?;
    let problem = Problem {
        task: &task,
        arena: &dvg.arena,
        formula: dvg.formula,
    };
    let start = task.env.initial(episodes, seed);
    let results = par_episodes(episodes, threads, |e| {
        episode(&problem, cfg, &start, e, seed)
    });
    let costs = results.iter().map(|r| r.1).collect();
    let about = Summary {
        dvg,
        aps: task.aps.len(),
        algo: Algo::Mppi,
        env_steps: 0,
        horizon: task.env.eval_horizon(),
        seed,
    };
    Ok((
        summarise(about, results.into_iter().map(|r| r.0).collect()),
        costs,
    ))
}

/// One episode: plan, act `replan_every` steps of the plan, plan again
/// from where the agent is, warm-started from the rest of the plan.
#[allow(clippy::type_complexity)]
fn episode(
    problem: &Problem,
    cfg: &MppiConfig,
    start: &EnvBatch,
    e: usize,
    seed: u64,
) -> ((Vec<f32>, usize, bool, Path), EpisodeCost) {
    let task = problem.task;
    let (n, horizon) = (task.agents, task.env.eval_horizon());
    let mut rng = SplitMix64::stream(cfg.seed ^ seed ^ 0x4D50_5049, e as u64);
    let mut b = start.single(e);
    let mut sig = vec![0.0f32; task.dim];
    let mut trace = Vec::new();
    let mut path = Path::default();
    let mut cost = EpisodeCost::default();
    let mut plan: Vec<u8> = Vec::new();
    let mut at = 0usize;
    for t in 0..=horizon {
        task.env.signals(&b, 0, &mut sig);
        trace.extend(task.aps.iter().map(|p| dvg_runtime::vm::run(p, &sig)));
        path.positions.push(b.positions(0));
        path.others.push(b.others(0));
        path.nodes.push(None);
        if task.env.terminated(&b, 0) {
            path.crashed = task.env.crashed_agents(&b, 0);
            return ((trace, t + 1, true, path), cost);
        }
        if t == horizon {
            break;
        }
        if t % cfg.replan_every == 0 {
            let warm = plan.get(at * n..).unwrap_or(&[]).to_vec();
            plan = problem.plan(&b, &trace, &warm, cfg, &mut rng, 1).actions;
            cost.plans += 1;
            cost.sim_steps += (cfg.samples * cfg.horizon * cfg.iterations) as u64;
            at = 0;
        }
        let actions = plan.get(at * n..(at + 1) * n).unwrap_or(&[]).to_vec();
        let actions = if actions.len() == n {
            actions
        } else {
            vec![HOVER; n]
        };
        at += 1;
        task.env.step(&mut b, &actions, 1);
    }
    ((trace, horizon + 1, false, path), cost)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A one-step problem with a known optimum: two agents, horizon 1,
    /// every one of the 81 joint actions scored (brute force); the search
    /// at the authors' sample count finds the best score, from starts
    /// where the actions' scores differ.
    #[test]
    fn the_search_finds_the_optimum_of_a_one_step_problem() {
        let text = dvgc::gen::spec_text(dvgc::gen::Family::Agents, 2).unwrap();
        let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("a2", text)).unwrap();
        let task = Task::new(&spec, &dvg).unwrap();
        let problem = Problem {
            task: &task,
            arena: &dvg.arena,
            formula: dvg.formula,
        };
        for seed in 0..4 {
            let start = task.env.initial(1, seed);
            // No prefix: the score is the spec's robustness at the state
            // one step ahead alone, which every action changes.
            let prefix: Vec<f32> = Vec::new();
            let all: Vec<u8> = (0..81u8).flat_map(|j| [j % 9, j / 9]).collect();
            let scores = problem.scores(&start, &prefix, &all, 1, 1);
            let best = scores.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let worst = scores.iter().copied().fold(f64::INFINITY, f64::min);
            assert!(best > worst, "seed {seed}: every action scores {best}");
            let cfg = MppiConfig {
                horizon: 1,
                replan_every: 1,
                ..MppiConfig::default()
            };
            let plan = problem.plan(
                &start,
                &prefix,
                &[HOVER, HOVER],
                &cfg,
                &mut SplitMix64(seed),
                2,
            );
            assert_eq!(plan.robustness, best, "seed {seed}");
            let k = (0..81)
                .position(|j| all[2 * j..2 * j + 2] == plan.actions[..])
                .unwrap();
            assert_eq!(scores[k], best);
        }
    }

    /// The best plan scores what its actions score when the episode is
    /// scored afresh, and never falls below the warm start's — on the
    /// double integrator and on both team simulators (several agents,
    /// Herding's sheep, Delivery's jumping targets).
    #[test]
    fn a_plan_scores_what_its_actions_score() {
        let shipped = |name: &str| {
            let path = format!("{}/../specs/{name}.tl", env!("CARGO_MANIFEST_DIR"));
            std::fs::read_to_string(path).unwrap()
        };
        let texts = [
            dvgc::gen::spec_text(dvgc::gen::Family::Breadth, 2).unwrap(),
            shipped("herding"),
            shipped("delivery"),
        ];
        for text in texts {
            plan_scores_what_its_actions_score(text);
        }
    }

    fn plan_scores_what_its_actions_score(text: String) {
        let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("spec", text)).unwrap();
        let task = Task::new(&spec, &dvg).unwrap();
        let problem = Problem {
            task: &task,
            arena: &dvg.arena,
            formula: dvg.formula,
        };
        let start = task.env.initial(1, 5);
        let mut sig = vec![0.0f32; task.dim];
        task.env.signals(&start, 0, &mut sig);
        let prefix: Vec<f32> = task
            .aps
            .iter()
            .map(|p| dvg_runtime::vm::run(p, &sig))
            .collect();
        let cfg = MppiConfig {
            samples: 64,
            horizon: 30,
            iterations: 4,
            ..MppiConfig::default()
        };
        let warm = vec![HOVER; 30 * task.agents];
        let hover = problem.scores(&start, &prefix, &warm, 30, 1)[0];
        let plan = problem.plan(&start, &prefix, &warm, &cfg, &mut SplitMix64(1), 2);
        let again = problem.scores(&start, &prefix, &plan.actions, 30, 1)[0];
        assert_eq!(plan.robustness, again);
        assert!(plan.robustness >= hover, "{} < {hover}", plan.robustness);
        assert_eq!(plan.sim_steps, 64 * 30 * 4);
        assert_eq!(
            plan.actions.len(),
            30 * task.agents,
            "an action per agent and step"
        );
    }
}
