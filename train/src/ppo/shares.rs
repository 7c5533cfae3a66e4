//! Which DVG node each environment trains (VDPPO): evenly (the
//! authors'), in proportion to the nodes that read a node's Value
//! (`Config::dependency_shares`), and, with `Config::difficulty_shares`,
//! re-apportioned as training goes by each node's recent critic error.
//!
//! Why the critic error: in a chain of reach nodes a node can only learn
//! once the nodes after it have, because its targets read their Values.
//! A node whose successors are still unlearned sees targets that are a
//! smooth function of the state (its reach predicate under a flat
//! successor Value) and fits them at once; a learned node sees returns
//! that are consistently high; the node in between — its successor just
//! learned, its own policy not — sees returns split between the
//! successor's Value and failure, and its critic error is the largest.
//! Giving that node the environments is a backward curriculum that follows
//! training instead of a schedule written per spec.
//!
//! `Config::root_share` puts a floor under the root's share. Why: the
//! dependency prior gives the root the least (nothing reads its Value:
//! 1/27 of the environments on agents 3, 1/81 on agents 4), yet the root is
//! the node that acts from every start — every evaluated episode begins
//! there, with the spread of start velocities — and on agents 3 with the
//! shared actor, 41 of 44 crashes (23 collisions, 10 boxes, 8 edges, 7 of
//! them unavoidable) happened while the root acted, at a median step of 7.

use std::collections::BTreeSet;

use crate::task::Task;
use crate::{Algo, Config};

/// Share of the error average kept at each iteration (an exponential
/// moving average over about ten iterations, 77 k steps at 256
/// environments × 30).
const ERROR_MEMORY: f64 = 0.9;

/// At most one environment in this many changes node an iteration, so the
/// apportionment drifts over tens of iterations instead of jumping with a
/// noisy error.
const MOVES_PER_ENVS: usize = 64;

/// The node each environment trains, and (with `difficulty_shares`) the
/// state that re-apportions them.
#[derive(serde::Serialize, serde::Deserialize)]
pub(crate) struct NodeShares {
    /// Node each environment trains.
    pub env_node: Vec<usize>,
    /// The standing weights: even, or by dependency, summing to 1.
    prior: Vec<f64>,
    /// Share of environments apportioned by critic error (0: fixed).
    mix: f64,
    /// Per node, the moving average of the critic's squared error.
    error: Vec<Option<f64>>,
    /// With `root_share`: the root node and the least share it trains.
    #[serde(default)]
    root: Option<(usize, f64)>,
}

impl NodeShares {
    pub fn new(task: &Task, cfg: &Config, nodes: usize) -> Self {
        let vdppo = cfg.algo == Algo::Vdppo;
        let prior = if vdppo && cfg.dependency_shares {
            dependency_weights(task, cfg.safety_bound || cfg.safety_advantage.is_some())
        } else {
            vec![1.0 / nodes as f64; nodes]
        };
        let root = cfg
            .root_share
            .filter(|_| vdppo)
            .map(|share| (task.root, f64::from(share)));
        let prior = match root {
            Some((node, share)) => with_floor(&prior, node, share),
            None => prior,
        };
        let env_node = if vdppo && (cfg.dependency_shares || root.is_some()) {
            interleave(&apportion(&prior, cfg.envs))
        } else {
            // The authors' round robin (and the baselines' one "node").
            (0..cfg.envs).map(|e| e % nodes).collect()
        };
        NodeShares {
            env_node,
            mix: cfg
                .difficulty_shares
                .filter(|_| vdppo)
                .map_or(0.0, f64::from),
            error: vec![None; nodes],
            prior,
            root,
        }
    }

    /// After an iteration: folds the per-node critic errors in and, with
    /// `difficulty_shares`, returns the environments to move (to their new
    /// node, already set in `env_node`), the longest-running episode of an
    /// over-served node first. The caller restarts them.
    pub fn reshare(&mut self, value_loss: &[f64], age: &[usize]) -> Vec<usize> {
        if self.mix == 0.0 {
            return Vec::new();
        }
        for (avg, &l) in self.error.iter_mut().zip(value_loss) {
            *avg = Some(match *avg {
                Some(a) => ERROR_MEMORY * a + (1.0 - ERROR_MEMORY) * l,
                None => l,
            });
        }
        let envs = self.env_node.len();
        let target = apportion(&self.weights(), envs);
        let mut count = self.tally();
        let mut moved = Vec::new();
        for _ in 0..(envs / MOVES_PER_ENVS).max(1) {
            let surplus = |k: usize| count[k] as isize - target[k] as isize;
            let (Some(from), Some(to)) = (
                (0..count.len())
                    .filter(|&k| surplus(k) > 0)
                    .max_by_key(|&k| (surplus(k), std::cmp::Reverse(k))),
                (0..count.len())
                    .filter(|&k| surplus(k) < 0)
                    .min_by_key(|&k| (surplus(k), k)),
            ) else {
                break;
            };
            // A moved environment is never taken again: its new node only
            // fills up to its target, so it is never over-served.
            let Some(e) = (0..envs)
                .filter(|&e| self.env_node[e] == from)
                .max_by_key(|&e| (age[e], std::cmp::Reverse(e)))
            else {
                break;
            };
            self.env_node[e] = to;
            count[from] -= 1;
            count[to] += 1;
            moved.push(e);
        }
        moved
    }

    /// Environments per node while shares move (empty when fixed: the
    /// standing apportionment is in the settings).
    pub fn counts(&self) -> Vec<usize> {
        if self.mix == 0.0 {
            return Vec::new();
        }
        self.tally()
    }

    /// Environments per node now.
    fn tally(&self) -> Vec<usize> {
        let mut count = vec![0usize; self.prior.len()];
        for &n in &self.env_node {
            count[n] += 1;
        }
        count
    }

    /// The weights the apportionment aims at: `1 − mix` of the prior, `mix`
    /// in proportion to the nodes' error averages (the prior alone until
    /// every node has one, or where all are zero).
    fn weights(&self) -> Vec<f64> {
        let errors: Option<Vec<f64>> = self.error.iter().copied().collect();
        let total: f64 = errors.iter().flatten().sum();
        let mixed = match errors {
            Some(err) if total > 0.0 => self
                .prior
                .iter()
                .zip(&err)
                .map(|(p, e)| (1.0 - self.mix) * p + self.mix * e / total)
                .collect(),
            _ => self.prior.clone(),
        };
        match self.root {
            Some((node, share)) => with_floor(&mixed, node, share),
            None => mixed,
        }
    }
}

/// Weights summing to 1 with node `node`'s at least `share`: raised to it
/// where below, every other node's scaled down alike.
fn with_floor(weights: &[f64], node: usize, share: f64) -> Vec<f64> {
    let own = weights.get(node).copied().unwrap_or(0.0);
    if own >= share {
        return weights.to_vec();
    }
    let scale = (1.0 - share) / (1.0 - own);
    weights
        .iter()
        .enumerate()
        .map(|(k, &w)| if k == node { share } else { w * scale })
        .collect()
}

/// Weights in proportion to 1 + the number of nodes that read a node's
/// Value, directly or not — every parent's targets bootstrap from its
/// children's critics, so the leaves (above all the safety node every
/// other node reads) get the most data. They sum to 1. With
/// `reads_safety` (`safety_bound`, `safety_advantage`) a node also reads
/// its safety node: that changes nothing where the safety node is a leaf
/// every node reaches anyway, but a DVG's added guard (read by no node's
/// expressions) would otherwise train on the fewest environments of all
/// while every node's targets lean on it.
fn dependency_weights(task: &Task, reads_safety: bool) -> Vec<f64> {
    let n = task.nodes.len();
    // readers[k]: nodes that read k, transitively (children come first).
    let mut readers = vec![BTreeSet::new(); n];
    for p in (0..n).rev() {
        let above: Vec<usize> = readers[p].iter().copied().collect();
        let safety = task.nodes[p].safety.filter(|_| reads_safety);
        for &c in task.nodes[p].deps.iter().chain(safety.iter()) {
            if c < n && c != p {
                readers[c].insert(p);
                readers[c].extend(above.iter().copied());
            }
        }
    }
    let weights: Vec<f64> = readers.iter().map(|r| 1.0 + r.len() as f64).collect();
    let total: f64 = weights.iter().sum();
    weights.iter().map(|w| w / total).collect()
}

/// Environments per node for weights summing to 1: largest remainder, at
/// least one a node, a tie to the later node.
fn apportion(weights: &[f64], envs: usize) -> Vec<usize> {
    let quota = |k: usize| weights[k] * envs as f64;
    let mut count: Vec<usize> = (0..weights.len())
        .map(|k| quota(k).floor().max(1.0) as usize)
        .collect();
    while count.iter().sum::<usize>() < envs {
        let k = (0..weights.len())
            .max_by(|&a, &b| (quota(a) - count[a] as f64).total_cmp(&(quota(b) - count[b] as f64)))
            .unwrap_or(0);
        count[k] += 1;
    }
    count
}

/// Environment → node, every node's environments spread over the batch.
fn interleave(count: &[usize]) -> Vec<usize> {
    let envs: usize = count.iter().sum();
    let mut left = count.to_vec();
    let mut out = Vec::with_capacity(envs);
    while out.len() < envs {
        for (k, l) in left.iter_mut().enumerate() {
            if *l > 0 {
                out.push(k);
                *l -= 1;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Largest remainder by hand: 12 environments at 0.625 / 0.25 / 0.125
    /// are quotas 7.5 / 3 / 1.5: floors 7 / 3 / 1, the two remainders 0.5
    /// tie and the later node wins (as `Iterator::max_by` has always
    /// picked here); a tiny weight still gets one environment.
    #[test]
    fn apportionment_by_hand() {
        assert_eq!(apportion(&[0.625, 0.25, 0.125], 12), vec![7, 3, 2]);
        assert_eq!(apportion(&[0.99, 0.01], 10), vec![9, 1]);
        assert_eq!(interleave(&[3, 1, 2]), vec![0, 1, 2, 0, 2, 0]);
    }

    fn task_of(name: &str, text: String) -> Task {
        let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new(name, text)).expect("dvg");
        Task::new(&spec, &dvg).expect("task")
    }

    fn agents3() -> Task {
        task_of(
            "agents3.tl",
            dvgc::gen::spec_text(dvgc::gen::Family::Agents, 3).expect("spec"),
        )
    }

    /// Agents 3's DVG by hand: the root (all three targets open) is read
    /// by no node (weight 1), each two-target node by the root (2), each
    /// one-target node by two two-target nodes and the root (4), the Avoid
    /// node by all seven (8): 27 in all, the root 1/27 (9 of 256
    /// environments). With `root_share = 0.25` the root gets 64 of them
    /// and the others keep their proportions (an Avoid node 8 / 26 of the
    /// rest).
    #[test]
    fn the_root_trains_its_floor_of_the_environments() {
        let task = agents3();
        let cfg = Config {
            envs: 256,
            dependency_shares: true,
            ..Config::default()
        };
        let count = |s: &NodeShares, n: usize| s.env_node.iter().filter(|&&k| k == n).count();
        let plain = NodeShares::new(&task, &cfg, task.nodes.len());
        let root = task.root;
        assert!(
            (plain.prior[root] - 1.0 / 27.0).abs() < 1e-12,
            "{:?}",
            plain.prior
        );
        assert_eq!(count(&plain, root), 9);
        let floored = NodeShares::new(
            &task,
            &Config {
                root_share: Some(0.25),
                ..cfg
            },
            task.nodes.len(),
        );
        assert_eq!(count(&floored, root), 64);
        assert_eq!(floored.env_node.len(), 256);
        let avoid = (0..task.nodes.len())
            .max_by(|&a, &b| plain.prior[a].total_cmp(&plain.prior[b]))
            .expect("nodes");
        assert!((floored.prior[avoid] - 0.75 * 8.0 / 26.0).abs() < 1e-12);
    }

    fn shares(mix: f64, env_node: Vec<usize>) -> NodeShares {
        let n = 1 + env_node.iter().copied().max().unwrap_or(0);
        NodeShares {
            env_node,
            prior: vec![1.0 / n as f64; n],
            mix,
            error: vec![None; n],
            root: None,
        }
    }

    /// 128 environments, two nodes evenly, mix 0.5: node 1's critic error
    /// three times node 0's aims at 0.5·0.5 + 0.5·0.75 = 0.625 of them
    /// (80 environments), so 16 must move; at most 128 / 64 = 2 move an
    /// iteration, the oldest episodes of node 0 first, and the moving
    /// average starts at the first error seen.
    #[test]
    fn environments_drift_towards_the_node_with_the_larger_error() {
        let mut s = shares(0.5, (0..128).map(|e| e % 2).collect());
        let mut age = vec![0usize; 128];
        age[10] = 50;
        age[4] = 40;
        age[3] = 99; // node 1's: not a candidate
        let moved = s.reshare(&[0.1, 0.3], &age);
        assert_eq!(moved, vec![10, 4]);
        assert_eq!((s.env_node[10], s.env_node[4]), (1, 1));
        let mut total = moved.len();
        for _ in 0..20 {
            total += s.reshare(&[0.1, 0.3], &age).len();
        }
        assert_eq!(total, 16, "stops at the apportionment");
        assert_eq!(s.env_node.iter().filter(|&&n| n == 1).count(), 80);
    }

    /// By hand: weights 0.8 / 0.1 / 0.1, node 2 raised to 0.3, the others
    /// scaled by 0.7 / 0.9 (0.6222…, 0.0777…); a node above its floor keeps
    /// the weights as they are. Apportioned over 256 environments the
    /// floor holds: ≥ 0.3 · 256 = 76.8, so 77.
    #[test]
    fn a_floor_raises_one_node_and_scales_the_rest() {
        let w = with_floor(&[0.8, 0.1, 0.1], 2, 0.3);
        let want = [0.8 * 7.0 / 9.0, 0.1 * 7.0 / 9.0, 0.3];
        for (a, b) in w.iter().zip(want) {
            assert!((a - b).abs() < 1e-12, "{w:?}");
        }
        assert_eq!(with_floor(&[0.8, 0.1, 0.1], 0, 0.3), vec![0.8, 0.1, 0.1]);
        assert_eq!(apportion(&w, 256)[2], 77);
    }

    /// Delivery's guard (n4, read by no node's expressions) by hand: with
    /// `safety_bound` each of the four loop members reads it, so its
    /// weight is 1 + 4 where it was 1, and the members' own weights stay
    /// as they were (the guard reads nothing). On agents 3 the safety
    /// node is the leaf all seven nodes read already: nothing changes.
    #[test]
    fn with_safety_bound_the_guard_counts_its_readers() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/delivery.tl");
        let task = task_of("delivery.tl", std::fs::read_to_string(path).expect("spec"));
        let cfg = Config {
            envs: 256,
            dependency_shares: true,
            ..Config::default()
        };
        let bound = Config {
            safety_bound: true,
            ..cfg.clone()
        };
        let plain = NodeShares::new(&task, &cfg, 5).prior;
        let read = NodeShares::new(&task, &bound, 5).prior;
        // Raw weights: each prior over its smallest member weight.
        let raw = |w: &[f64]| -> Vec<f64> {
            let unit = w[..4].iter().copied().fold(f64::INFINITY, f64::min);
            w.iter().map(|x| x / unit).collect()
        };
        let (plain, read) = (raw(&plain), raw(&read));
        for m in 0..4 {
            assert!((plain[m] - read[m]).abs() < 1e-12, "{plain:?} {read:?}");
        }
        // The smallest member weight is 2 (the loop's first member is read
        // by the last), so the guard's raw weight is 1/2 then 5/2.
        assert!((plain[4] - 0.5).abs() < 1e-12, "{plain:?}");
        assert!((read[4] - 2.5).abs() < 1e-12, "{read:?}");
        let task = agents3();
        let n = task.nodes.len();
        assert_eq!(
            NodeShares::new(&task, &cfg, n).prior,
            NodeShares::new(&task, &bound, n).prior
        );
    }

    /// Mix 0 (the setting unset) never moves an environment.
    #[test]
    fn without_difficulty_shares_nothing_moves() {
        let mut s = shares(0.0, (0..128).map(|e| e % 2).collect());
        assert!(s.reshare(&[0.0, 5.0], &[0; 128]).is_empty());
    }
}
