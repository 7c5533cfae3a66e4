//! The DP tables as the executive's value oracle, and rollouts of the
//! composed policy on the grid.

use rustc_hash::FxHashMap;

use dvg_runtime::executive::{Executive, Fault, Mode, Oracle};
use dvg_sim::grid::{State, ACTIONS};

use super::{Evaluator, GridProblem, Solution};
use crate::dvg::lower::FlatDvg;
use crate::dvg::Dvg;
use crate::logic::robustness::{on_lasso, Lasso};

/// Values, propositions and dynamics of a solved grid problem.
pub struct DpOracle<'a> {
    problem: &'a GridProblem,
    sol: &'a Solution,
    /// `props[prop][state]` for the flat graph's proposition indices.
    props: Vec<Vec<f64>>,
}

impl<'a> DpOracle<'a> {
    pub fn new(dvg: &'a Dvg, flat: &FlatDvg, problem: &'a GridProblem, sol: &'a Solution) -> Self {
        let mut ev = Evaluator::new(dvg, problem);
        let props = flat.props.iter().map(|&f| ev.prop(f)).collect();
        DpOracle {
            problem,
            sol,
            props,
        }
    }
}

/// A Value with its progress rank, ordered by Value, then rank. Equal
/// Values of a tableau group member rank by how early the last least fixed
/// point settled them (earlier: higher); constants, propositions and every
/// other node's Values rank highest. With a member's trigger firing only
/// on a reach ranked strictly above its own Value
/// (`Kind::RankedReachAvoid`), a transition that ties on Value is taken
/// only if it leads to a state settled strictly earlier,
/// so the executive cannot postpone an until forever; everywhere else the
/// order on Values is what it was.
#[derive(Clone, Copy, Debug, PartialEq, PartialOrd)]
pub struct Ranked {
    pub value: f64,
    pub rank: u64,
}

impl Ranked {
    /// The rank of constants, propositions and nodes without progress ranks.
    pub const TOP: u64 = u64::MAX;

    /// `node`'s Value at `state` in the solution, ranked.
    pub fn of(sol: &Solution, node: usize, state: usize) -> Ranked {
        let settled = sol.settled.get(node).and_then(|s| s.get(state));
        Ranked {
            value: sol.values[node][state],
            rank: settled.map_or(Self::TOP, |&t| Self::TOP - 1 - t),
        }
    }
}

impl Oracle for DpOracle<'_> {
    type State = State;
    type Value = Ranked;

    fn constant(&self, c: f32) -> Ranked {
        Ranked {
            value: f64::from(c),
            rank: Ranked::TOP,
        }
    }

    fn prop(&self, prop: u16, x: &State) -> Ranked {
        Ranked {
            value: self.props[usize::from(prop)][*x as usize],
            rank: Ranked::TOP,
        }
    }

    fn value(&self, node: u16, x: &State) -> Ranked {
        Ranked::of(self.sol, usize::from(node), *x as usize)
    }

    fn floor(&self, v: Ranked) -> Ranked {
        Ranked { rank: 0, ..v }
    }

    fn above(&self, v: Ranked) -> Ranked {
        Ranked {
            rank: v.rank.saturating_add(1),
            ..v
        }
    }

    fn actions(&self) -> u16 {
        ACTIONS.len() as u16
    }

    fn successor(&self, x: &State, action: u16) -> Option<State> {
        ACTIONS
            .get(usize::from(action))
            .map(|&a| self.problem.world.step(*x, a))
    }

    /// Greedy on the node's Value; ties go to the successor whose value was
    /// settled earliest by the least fixed point (progress), then to the
    /// first action.
    fn policy(&self, node: u16, x: &State) -> u16 {
        let values = &self.sol.values[usize::from(node)];
        let stamps = &self.sol.stamps[usize::from(node)];
        let key = |s: State| {
            let stamp = stamps.get(s as usize).copied().unwrap_or(0);
            (values[s as usize], std::cmp::Reverse(stamp))
        };
        let mut best = 0u16;
        let mut best_key = key(self.problem.world.step(*x, ACTIONS[0]));
        for (i, &a) in ACTIONS.iter().enumerate().skip(1) {
            let k = key(self.problem.world.step(*x, a));
            if k.0 > best_key.0 || (k.0 == best_key.0 && k.1 > best_key.1) {
                best = i as u16;
                best_key = k;
            }
        }
        best
    }
}

/// A closed rollout of the composed policy.
#[derive(Clone, Debug)]
pub struct Rollout {
    /// States visited, `states[0]` the start.
    pub states: Vec<State>,
    /// The node acted in at each state (`None` once done).
    pub nodes: Vec<Option<u16>>,
    /// The action taken at each state.
    pub actions: Vec<u16>,
    /// Where the trajectory's loop starts: the state and mode after the last
    /// step equal those at this index. `None` if `max_steps` ran out first.
    pub loop_start: Option<usize>,
    /// Robustness of the spec on the lasso (`None` if it did not close).
    pub robustness: Option<f64>,
}

/// Runs the executive from `start` until (state, mode) repeats.
pub fn rollout(
    dvg: &Dvg,
    flat: &FlatDvg,
    problem: &GridProblem,
    sol: &Solution,
    start: State,
    max_steps: usize,
) -> Result<Rollout, Fault> {
    let bytes = flat.bytes();
    let graph = bytes
        .graph(flat.root, flat.props.len() as u16)
        .map_err(|_| Fault::BadGraph)?;
    let oracle = DpOracle::new(dvg, flat, problem, sol);
    let mut exec = Executive::new(&graph);
    let mut seen: FxHashMap<(State, Mode), usize> = FxHashMap::default();
    let mut r = Rollout {
        states: Vec::new(),
        nodes: Vec::new(),
        actions: Vec::new(),
        loop_start: None,
        robustness: None,
    };
    let mut x = start;
    for t in 0..max_steps {
        if let Some(&t0) = seen.get(&(x, exec.mode())) {
            r.loop_start = Some(t0);
            break;
        }
        seen.insert((x, exec.mode()), t);
        let d = exec.step(&graph, &oracle, &x)?;
        r.states.push(x);
        r.nodes.push(d.node);
        r.actions.push(d.action);
        x = oracle.successor(&x, d.action).ok_or(Fault::NoModel)?;
    }
    if let Some(loop_start) = r.loop_start {
        let ap = |t: usize, ap: u32| problem.ap_values[ap as usize][r.states[t] as usize];
        let lasso = Lasso {
            len: r.states.len(),
            loop_start,
            ap: &ap,
        };
        r.robustness = Some(on_lasso(&dvg.arena, dvg.formula, &lasso)[0]);
    }
    Ok(r)
}
