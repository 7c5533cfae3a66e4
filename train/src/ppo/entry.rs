//! VDPPO's entry starts (`Config::entry_starts`): a share of a node's
//! training episodes begin at a state where the executive entered that
//! node on another node's rollout, instead of at a fresh reset.
//!
//! Why: a node's environments reset to the simulator's spread of states,
//! but the executive hands a node over at its predecessor's target with
//! the predecessor's arrival velocity. On depth 4 (seed 0) the last node's
//! policy, fine from reset states, flew every episode into the box beside
//! the third target from the states where it took over, and validation
//! success fell from 91 % to 0 % between two checkpoints. Training there
//! puts the node's samples where the executive will use it.
//!
//! The pool per node is a ring of snapshots (one environment each, from
//! [`EnvBatch::single`]); an environment records at most one entry an
//! episode, the first (where the executive would switch).

use dvg_sim::env::EnvBatch;
use dvg_sim::rng::SplitMix64;

use crate::task::Task;

/// Snapshots kept per node; the oldest is overwritten.
pub(crate) const POOL: usize = 512;

/// The entry states seen so far, per node.
#[derive(serde::Serialize, serde::Deserialize)]
pub(crate) struct EntryStarts {
    /// Share of a node's resets that start from its pool (when it has one).
    share: f32,
    pools: Vec<Vec<EnvBatch>>,
    /// Per node, where the next snapshot goes once its pool is full.
    next: Vec<usize>,
    /// Per environment: it has recorded its entry this episode.
    entered: Vec<bool>,
    sig: Vec<f32>,
    props: Vec<f32>,
}

impl EntryStarts {
    pub fn new(task: &Task, envs: usize, share: f32) -> Self {
        EntryStarts {
            share,
            pools: vec![Vec::new(); task.nodes.len()],
            next: vec![0; task.nodes.len()],
            entered: vec![false; envs],
            sig: vec![0.0; task.dim],
            props: Vec::with_capacity(task.props.len()),
        }
    }

    /// After a step: keeps environment `e`'s state if the executive
    /// would leave node `node` there for another node (first time this
    /// episode, not at a crash).
    pub fn observe(&mut self, task: &Task, batch: &EnvBatch, e: usize, node: usize) {
        if self.entered[e] || task.env.terminated(batch, e) {
            return;
        }
        task.env.signals(batch, e, &mut self.sig);
        let Some(c) = task.entered(node, &self.sig, &mut self.props) else {
            return;
        };
        self.entered[e] = true;
        let pool = &mut self.pools[c];
        if pool.len() < POOL {
            pool.push(batch.single(e));
        } else {
            pool[self.next[c]] = batch.single(e);
            self.next[c] = (self.next[c] + 1) % POOL;
        }
    }

    /// Environment `e` has just been reset for node `node`: with
    /// probability `share`, it starts from one of the node's entry states.
    pub fn restart(&mut self, batch: &mut EnvBatch, e: usize, node: usize, rng: &mut SplitMix64) {
        self.entered[e] = false;
        let pool = &self.pools[node];
        if pool.is_empty() || rng.unit() >= self.share {
            return;
        }
        let pick = rng.below(pool.len());
        batch.set_env(e, &pool[pick], 0);
    }

    /// Snapshots kept for node `n`.
    #[cfg(test)]
    pub fn kept(&self, n: usize) -> usize {
        self.pools[n].len()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::TExpr;
    use dvg_sim::env::EnvBatch;

    /// The trigger by hand: a conjunction needs every proposition, a
    /// disjunction one met branch, the branch with a node first.
    #[test]
    fn a_target_hands_over_where_its_propositions_hold() {
        let p = TExpr::Prop;
        let v = TExpr::Value;
        let both = TExpr::Min(vec![p(0), v(3)]);
        assert_eq!(both.entry(&[0.5, -1.0]), Some(Some(3)));
        assert_eq!(both.entry(&[-0.5, 1.0]), None);
        assert_eq!(both.entry(&[0.0, 1.0]), None, "0 is not satisfied");
        let either = TExpr::Max(vec![p(1), TExpr::Min(vec![p(0), v(2)])]);
        assert_eq!(either.entry(&[1.0, 1.0]), Some(Some(2)));
        assert_eq!(either.entry(&[-1.0, 1.0]), Some(None));
        assert_eq!(either.entry(&[-1.0, -1.0]), None);
        assert_eq!(p(7).entry(&[1.0]), None, "a missing proposition is not met");
    }

    /// Places environment `e` of a double-integrator batch at a state.
    fn place(b: &mut EnvBatch, e: usize, s: [f32; 4]) {
        let EnvBatch::DoubleInt(b) = b else {
            panic!("a double-integrator batch")
        };
        (b.px[e], b.py[e], b.vx[e], b.vy[e]) = (s[0], s[1], s[2], s[3]);
    }

    fn state(b: &EnvBatch, e: usize) -> [f32; 4] {
        let EnvBatch::DoubleInt(b) = b else {
            panic!("a double-integrator batch")
        };
        [b.px[e], b.py[e], b.vx[e], b.vy[e]]
    }

    /// Depth 2 (`F(target0 & F target1)`, target 0 centred at (−2, 0),
    /// target 1 at (3, 1)): the root hands over to `F target1` inside
    /// target 0 only, that node to the safety node (`G`) inside target 1
    /// only, and the safety node never. The pool
    /// keeps the first entry of an episode, and a restart with share 1
    /// puts the environment exactly there.
    #[test]
    fn entries_are_kept_where_the_root_hands_over_and_replayed() {
        let text = dvgc::gen::spec_text(dvgc::gen::Family::Depth, 2).unwrap();
        let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("d2", text)).unwrap();
        let task = Task::new(&spec, &dvg).unwrap();
        let root = task.root;
        let next = *task.nodes[root]
            .deps
            .iter()
            .find(|&&c| task.nodes[c].reach.is_some())
            .expect("the root reads the second target's node");
        let mut b = task.env.initial(3, 1);
        let mut sig = vec![0.0; task.dim];
        let mut at = |b: &mut EnvBatch, s: [f32; 4], n: usize| {
            place(b, 0, s);
            task.env.signals(b, 0, &mut sig);
            task.entered(n, &sig, &mut Vec::new())
        };
        assert_eq!(at(&mut b, [-2.0, 0.05, 0.3, -0.2], root), Some(next));
        assert_eq!(at(&mut b, [4.0, 4.0, 0.0, 0.0], root), None);
        assert_eq!(at(&mut b, [3.0, 1.0, 0.0, 0.0], root), None);
        let safety = *task.nodes[next]
            .deps
            .iter()
            .find(|&&c| task.nodes[c].reach.is_none())
            .expect("the second target's node reads the safety node");
        assert_eq!(at(&mut b, [3.0, 1.0, 0.0, 0.0], next), Some(safety));
        assert_eq!(at(&mut b, [-2.0, 0.0, 0.0, 0.0], next), None);
        assert_eq!(
            at(&mut b, [3.0, 1.0, 0.0, 0.0], safety),
            None,
            "G has no target"
        );

        let mut entries = EntryStarts::new(&task, 3, 1.0);
        let arrival = [-2.0, 0.05, 0.3, -0.2];
        place(&mut b, 0, [4.0, 4.0, 0.0, 0.0]);
        entries.observe(&task, &b, 0, root);
        assert_eq!(entries.kept(next), 0);
        place(&mut b, 0, arrival);
        entries.observe(&task, &b, 0, root);
        place(&mut b, 0, [-2.05, 0.0, 0.0, 0.0]);
        entries.observe(&task, &b, 0, root);
        assert_eq!(entries.kept(next), 1, "one entry an episode");
        let mut rng = SplitMix64(3);
        let before = state(&b, 1);
        entries.restart(&mut b, 1, root, &mut rng);
        assert_eq!(state(&b, 1), before, "the root has no entry states");
        entries.restart(&mut b, 1, next, &mut rng);
        assert_eq!(state(&b, 1), arrival);
        // Restarted, environment 0 may record again.
        entries.restart(&mut b, 0, root, &mut rng);
        place(&mut b, 0, [-2.0, -0.05, 0.0, 0.0]);
        entries.observe(&task, &b, 0, root);
        assert_eq!(entries.kept(next), 2);
    }
}
