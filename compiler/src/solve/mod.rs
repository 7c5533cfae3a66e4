//! Exact dynamic programming of a DVG on a grid world: every node in
//! topological order by its fixed point (least for Reach-Avoid, greatest for
//! Avoid, greatest-of-least for loop groups, appendix "G(...) Fixed Point
//! Iteration"), or with γ < 1 the discounted operators to 1e-9.
//!
//! γ = 1 fixed points run on the vectorised stencil ([`Kernel::Stencil`],
//! the default) or on per-state Gauss-Seidel sweeps ([`Kernel::Reference`]);
//! both give the same Values. For least fixed points each state keeps a
//! stamp of its last change: among successors of maximal Value, one with a
//! smaller stamp makes progress towards the trigger, which is how the
//! executive breaks ties (docs/design.md, "Bellman equations").

#[cfg(feature = "plot")]
pub mod plot;
pub mod policy;
pub mod report;
mod stencil;

use rustc_hash::FxHashMap;

use dvg_sim::grid::{GridWorld, State};

use crate::dvg::{Dvg, NodeKind, VExpr};
use crate::logic::{Fid, Node};
use crate::spec::eval::{predicate, Signals, Val};
use crate::spec::{EnvKind, Spec};

/// Largest discounted-iteration sweep count before giving up.
const MAX_DISCOUNTED_SWEEPS: usize = 10_000_000;
/// Tolerance of the discounted iteration (sup norm of one sweep's change).
pub const TOLERANCE: f64 = 1e-9;

/// Why a spec cannot be solved by DP.
#[derive(Debug, thiserror::Error)]
pub enum SolveError {
    #[error("exact DP needs a grid world, but this spec's environment is `{0}`; continuous environments are solved by training (VDPPO), not by `dvgc solve`")]
    NotGrid(String),
    #[error("gamma must be in (0, 1], got {0}")]
    BadGamma(f64),
    #[error("discounted Values (gamma < 1) are defined for the Value Decomposition Rules' nodes, not for tableau groups (a scoped pattern such as `G (q -> (p W r))`); solve this spec with gamma = 1")]
    DiscountedTableau,
    #[error("the discounted iteration did not reach {TOLERANCE:e} within {MAX_DISCOUNTED_SWEEPS} sweeps")]
    NoConvergence,
}

/// A grid world with every proposition's value at every state.
#[derive(Clone, Debug)]
pub struct GridProblem {
    pub world: GridWorld,
    /// `ap_values[ap][state]`, in `[-1, 1]`.
    pub ap_values: Vec<Vec<f64>>,
}

struct GridSignals<'a> {
    world: &'a GridWorld,
    state: State,
}

impl Signals for GridSignals<'_> {
    fn signal(&self, name: &str) -> Option<Val> {
        let (r, c) = self.world.position(self.state);
        (name == "cell").then(|| Val::Vector(vec![r as f64, c as f64]))
    }

    fn call(&self, name: &str, arg: &str) -> Option<f64> {
        if name != "region" {
            return None;
        }
        let here = self.world.region(self.state).map(|l| l.to_string());
        Some(if here.as_deref() == Some(arg) {
            1.0
        } else {
            -1.0
        })
    }
}

impl GridProblem {
    /// Builds the grid world of a spec and evaluates its propositions.
    pub fn from_spec(spec: &Spec) -> Result<Self, SolveError> {
        let EnvKind::Grid(map) = &spec.env.kind else {
            return Err(SolveError::NotGrid(spec.env.name.clone()));
        };
        let world = GridWorld::new(map.clone());
        let ap_values = spec
            .aps
            .iter()
            .map(|ap| {
                (0..world.num_states() as State)
                    .map(|state| {
                        predicate(
                            &ap.expr,
                            &GridSignals {
                                world: &world,
                                state,
                            },
                        )
                    })
                    .collect()
            })
            .collect();
        Ok(GridProblem { world, ap_values })
    }

    pub fn num_states(&self) -> usize {
        self.world.num_states()
    }
}

/// The Values of every node at every state.
#[derive(Clone, Debug)]
pub struct Solution {
    pub gamma: f64,
    /// `values[node][state]`.
    pub values: Vec<Vec<f64>>,
    /// `stamps[node][state]`: when a least fixed point last changed the
    /// state (0 if never); empty for Avoid nodes and discounted solves.
    pub stamps: Vec<Vec<u64>>,
    /// Sweeps each node took (for a loop group: inner sweeps, all outer steps).
    pub sweeps: Vec<usize>,
    /// Outer iterations of each loop group.
    pub outer_iterations: Vec<usize>,
    /// `settled[node][state]` for tableau group members: when the last
    /// outer step's least fixed point set the state's final Value (member
    /// solves counted across the group, then the member's own stamp;
    /// 0 if it kept its starting -1). Every transition that justifies a
    /// Value leads to a state settled earlier: the executive's progress
    /// order (`policy::Ranked`). Empty for every other node.
    pub settled: Vec<Vec<u64>>,
}

impl Solution {
    /// V*[spec] at every state.
    pub fn root_values<'a>(&'a self, dvg: &Dvg) -> &'a [f64] {
        &self.values[dvg.root.index()]
    }
}

/// Evaluates DVG expressions over all states.
pub struct Evaluator<'a> {
    dvg: &'a Dvg,
    problem: &'a GridProblem,
    props: FxHashMap<Fid, Vec<f64>>,
}

impl<'a> Evaluator<'a> {
    pub fn new(dvg: &'a Dvg, problem: &'a GridProblem) -> Self {
        Evaluator {
            dvg,
            problem,
            props: FxHashMap::default(),
        }
    }

    /// A propositional formula's robustness at every state.
    pub fn prop(&mut self, f: Fid) -> Vec<f64> {
        if let Some(v) = self.props.get(&f) {
            return v.clone();
        }
        let n = self.problem.num_states();
        let v = match self.dvg.arena.node(f).clone() {
            Node::True => vec![1.0; n],
            Node::False => vec![-1.0; n],
            Node::Lit { ap, neg } => {
                let vals = &self.problem.ap_values[ap as usize];
                if neg {
                    vals.iter().map(|x| -x).collect()
                } else {
                    vals.clone()
                }
            }
            Node::And(cs) | Node::Or(cs) => {
                let is_and = matches!(self.dvg.arena.node(f), Node::And(_));
                let mut acc = self.prop(cs[0]);
                for &c in &cs[1..] {
                    let other = self.prop(c);
                    for (a, b) in acc.iter_mut().zip(other) {
                        *a = if is_and { a.min(b) } else { a.max(b) };
                    }
                }
                acc
            }
            Node::Next(_) | Node::Until(..) | Node::Always(_) => vec![f64::NAN; n],
        };
        self.props.insert(f, v.clone());
        v
    }

    /// An expression at every state, reading node Values from `values`.
    pub fn eval(&mut self, e: &VExpr, values: &[Vec<f64>]) -> Vec<f64> {
        let n = self.problem.num_states();
        match e {
            VExpr::Const(c) => vec![*c; n],
            VExpr::Prop(f) => self.prop(*f),
            VExpr::Value(id) => values[id.index()].clone(),
            VExpr::Next(inner) => {
                let v = self.eval(inner, values);
                self.problem
                    .world
                    .transitions()
                    .iter()
                    .map(|succ| {
                        succ.iter()
                            .map(|&s| v[s as usize])
                            .fold(f64::NEG_INFINITY, f64::max)
                    })
                    .collect()
            }
            VExpr::Min(es) | VExpr::Max(es) => {
                let is_min = matches!(e, VExpr::Min(_));
                let mut acc = self.eval(&es[0], values);
                for c in &es[1..] {
                    let other = self.eval(c, values);
                    for (a, b) in acc.iter_mut().zip(other) {
                        *a = if is_min { a.min(b) } else { a.max(b) };
                    }
                }
                acc
            }
        }
    }
}

fn best_next(v: &[f64], succ: &[State; 5]) -> f64 {
    succ.iter()
        .map(|&s| v[s as usize])
        .fold(f64::NEG_INFINITY, f64::max)
}

/// The least fixed point of the standard (`hjr = false`,
/// `V = max(r, min(q, V⁺))` from `r`) or HJR (`V = min(max(r, V⁺), q)` from
/// `min(r, q)`) Reach-Avoid operator.
fn hjr_or_standard_lfp(
    world: &GridWorld,
    r: &[f64],
    q: &[f64],
    clock: &mut u64,
    hjr: bool,
) -> (Vec<f64>, Vec<u64>, usize) {
    let n = world.num_states();
    let mut v: Vec<f64> = if hjr {
        (0..n).map(|s| r[s].min(q[s])).collect()
    } else {
        r.to_vec()
    };
    let mut stamps = vec![0u64; n];
    let next = world.transitions();
    let mut sweeps = 0;
    loop {
        sweeps += 1;
        let mut changed = false;
        for s in 0..n {
            let best = best_next(&v, &next[s]);
            let new = if hjr {
                r[s].max(best).min(q[s])
            } else {
                r[s].max(q[s].min(best))
            };
            if new > v[s] {
                v[s] = new;
                *clock += 1;
                stamps[s] = *clock;
                changed = true;
            }
        }
        if !changed {
            return (v, stamps, sweeps);
        }
    }
}

/// Greatest fixed point of `V = min(q, V⁺)` from `q`.
fn avoid_gfp(world: &GridWorld, q: &[f64]) -> (Vec<f64>, usize) {
    let mut v = q.to_vec();
    let next = world.transitions();
    let mut sweeps = 0;
    loop {
        sweeps += 1;
        let mut changed = false;
        for s in 0..v.len() {
            let new = q[s].min(best_next(&v, &next[s]));
            if new < v[s] {
                v[s] = new;
                changed = true;
            }
        }
        if !changed {
            return (v, sweeps);
        }
    }
}

/// Iterates a contraction `V(s) ← step(V, s)` in place to [`TOLERANCE`].
fn discounted(
    init: Vec<f64>,
    step: impl Fn(&[f64], usize) -> f64,
) -> Result<(Vec<f64>, usize), SolveError> {
    let mut v = init;
    for sweeps in 1..=MAX_DISCOUNTED_SWEEPS {
        let mut delta: f64 = 0.0;
        for s in 0..v.len() {
            let new = step(&v, s);
            delta = delta.max((new - v[s]).abs());
            v[s] = new;
        }
        if delta < TOLERANCE {
            return Ok((v, sweeps));
        }
    }
    Err(SolveError::NoConvergence)
}

/// A γ = 1 fixed point from `(r, q)`: values, stamps, sweeps.
type FixedPoint = (Vec<f64>, Vec<u64>, usize);
type FixedPointFn<'a> = dyn Fn(&[f64], &[f64], &mut u64) -> FixedPoint + 'a;

/// How γ = 1 fixed points are computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kernel {
    /// The padded five-point stencil, Jacobi sweeps on this many threads.
    Stencil { threads: usize },
    /// Per-state Gauss-Seidel over the transition table (the reference).
    Reference,
}

impl Kernel {
    /// The stencil on every core.
    pub fn default_for_machine() -> Self {
        Kernel::Stencil {
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
        }
    }
}

/// Solves every node of the DVG on the grid (the stencil kernel on every core).
pub fn solve(dvg: &Dvg, problem: &GridProblem, gamma: f64) -> Result<Solution, SolveError> {
    solve_with(dvg, problem, gamma, Kernel::default_for_machine())
}

/// A γ = 1 least or greatest fixed point with the chosen kernel.
fn exact_fixed_point(
    kernel: Kernel,
    layout: &stencil::Layout,
    world: &GridWorld,
    op: stencil::Operator,
    r: &[f64],
    q: &[f64],
    clock: &mut u64,
) -> (Vec<f64>, Vec<u64>, usize) {
    use stencil::Operator;
    match kernel {
        Kernel::Stencil { threads } => {
            let (v, stamps, sweeps) = stencil::fixed_point(layout, op, r, q, threads);
            let stamps = if op == Operator::Avoid {
                Vec::new()
            } else {
                stamps
            };
            (v, stamps, sweeps)
        }
        Kernel::Reference => match op {
            Operator::Avoid => {
                let (v, sweeps) = avoid_gfp(world, q);
                (v, Vec::new(), sweeps)
            }
            Operator::ReachAvoid => hjr_or_standard_lfp(world, r, q, clock, false),
            Operator::HjrReachAvoid => hjr_or_standard_lfp(world, r, q, clock, true),
        },
    }
}

/// Solves every node of the DVG on the grid with the chosen kernel.
pub fn solve_with(
    dvg: &Dvg,
    problem: &GridProblem,
    gamma: f64,
    kernel: Kernel,
) -> Result<Solution, SolveError> {
    if !(gamma > 0.0 && gamma <= 1.0) {
        return Err(SolveError::BadGamma(gamma));
    }
    let n_nodes = dvg.nodes.len();
    let n = problem.num_states();
    let world = &problem.world;
    let next = world.transitions();
    let mut sol = Solution {
        gamma,
        values: vec![Vec::new(); n_nodes],
        stamps: vec![Vec::new(); n_nodes],
        sweeps: vec![0; n_nodes],
        outer_iterations: vec![0; dvg.loops.len()],
        settled: vec![Vec::new(); n_nodes],
    };
    let mut ev = Evaluator::new(dvg, problem);
    let mut clock = 0u64;
    let layout = stencil::Layout::new(world);
    let mut i = 0;
    while i < n_nodes {
        let node = &dvg.nodes[i];
        if let Some(group) = node.loop_group {
            let members = dvg.loops[group].clone();
            if node.kind == NodeKind::ReachAvoid {
                if gamma != 1.0 {
                    return Err(SolveError::DiscountedTableau);
                }
                let fp = |r: &[f64], q: &[f64], clock: &mut u64| {
                    let op = stencil::Operator::ReachAvoid;
                    exact_fixed_point(kernel, &layout, world, op, r, q, clock)
                };
                solve_tableau(dvg, &members, group, &mut ev, &mut sol, &mut clock, &fp);
            } else {
                let fp = |r: &[f64], q: &[f64], clock: &mut u64| {
                    let op = stencil::Operator::HjrReachAvoid;
                    exact_fixed_point(kernel, &layout, world, op, r, q, clock)
                };
                solve_loop(
                    dvg, problem, gamma, &members, group, &mut ev, &mut sol, &mut clock, &fp,
                )?;
            }
            i += members.len();
            continue;
        }
        let q = ev.eval(&node.avoid, &sol.values);
        match node.kind {
            NodeKind::Avoid if gamma == 1.0 => {
                let (v, _, sweeps) = exact_fixed_point(
                    kernel,
                    &layout,
                    world,
                    stencil::Operator::Avoid,
                    &q,
                    &q,
                    &mut clock,
                );
                sol.values[i] = v;
                sol.sweeps[i] = sweeps;
            }
            NodeKind::Avoid => {
                let (v, sweeps) = discounted(q.clone(), |v, s| {
                    (1.0 - gamma) * q[s] + gamma * q[s].min(best_next(v, &next[s]))
                })?;
                sol.values[i] = v;
                sol.sweeps[i] = sweeps;
            }
            NodeKind::ReachAvoid => {
                let reach = node
                    .reach
                    .as_ref()
                    .map(|r| ev.eval(r, &sol.values))
                    .unwrap_or_else(|| vec![-1.0; n]);
                if gamma == 1.0 {
                    let (v, stamps, sweeps) = exact_fixed_point(
                        kernel,
                        &layout,
                        world,
                        stencil::Operator::ReachAvoid,
                        &reach,
                        &q,
                        &mut clock,
                    );
                    sol.values[i] = v;
                    sol.stamps[i] = stamps;
                    sol.sweeps[i] = sweeps;
                } else {
                    let (v, sweeps) = discounted(reach.clone(), |v, s| {
                        (1.0 - gamma) * reach[s]
                            + gamma * reach[s].max(q[s].min(best_next(v, &next[s])))
                    })?;
                    sol.values[i] = v;
                    sol.sweeps[i] = sweeps;
                }
            }
            NodeKind::ReachAvoidLoop => unreachable!("loop members are solved as a group"),
        }
        i += 1;
    }
    Ok(sol)
}

/// A tableau group (`valtr::tableau`), a Büchi game of one player: outer
/// greatest fixed point from +∞ over the members read through accepting
/// transitions; inside each outer step, the least fixed point from -1 of
/// all members at once over the members read through the others (each
/// member a standard Reach-Avoid problem, repeated until no member
/// changes).
fn solve_tableau(
    dvg: &Dvg,
    members: &[crate::dvg::NodeId],
    group: usize,
    ev: &mut Evaluator,
    sol: &mut Solution,
    clock: &mut u64,
    fixed_point: &FixedPointFn,
) {
    let n_nodes = dvg.nodes.len();
    let local = |id: crate::dvg::NodeId| members.iter().position(|m| *m == id);
    // `values` holds the outer iterate at the members' own indices and
    // the inner one after the last node; reads through non-accepting
    // transitions are redirected there.
    let reaches: Vec<VExpr> = members
        .iter()
        .map(|m| {
            let node = dvg.node(*m);
            match &node.tableau_reach {
                Some(split) => {
                    let pending = redirect(&split.pending, &|id| {
                        local(id).map(|k| crate::dvg::NodeId((n_nodes + k) as u32))
                    });
                    VExpr::Max(vec![split.accepting.clone(), pending])
                }
                None => node.reach.clone().unwrap_or(VExpr::Const(-1.0)),
            }
        })
        .collect();
    let avoid: Vec<Vec<f64>> = members
        .iter()
        .map(|m| ev.eval(&dvg.node(*m).avoid, &sol.values))
        .collect();
    let n = ev.problem.num_states();
    let mut values = std::mem::take(&mut sol.values);
    for m in members {
        values[m.index()] = vec![f64::INFINITY; n];
    }
    values.extend(members.iter().map(|_| vec![-1.0; n]));
    let mut outer = 0;
    loop {
        outer += 1;
        for k in 0..members.len() {
            values[n_nodes + k] = vec![-1.0; n];
        }
        let mut settled = vec![vec![0u64; n]; members.len()];
        let mut solves = 0u64;
        loop {
            let mut changed = false;
            for (k, m) in members.iter().enumerate() {
                let r = ev.eval(&reaches[k], &values);
                let (v, stamps, sweeps) = fixed_point(&r, &avoid[k], clock);
                solves += 1;
                for s in 0..n {
                    if v[s] != values[n_nodes + k][s] {
                        let own = stamps.get(s).copied().unwrap_or(0).min(u64::from(u32::MAX));
                        settled[k][s] = (solves << 32) | own;
                    }
                }
                changed |= v != values[n_nodes + k];
                values[n_nodes + k] = v;
                sol.sweeps[m.index()] += sweeps;
            }
            if !changed {
                break;
            }
        }
        let mut changed = false;
        for (k, m) in members.iter().enumerate() {
            changed |= values[n_nodes + k] != values[m.index()];
            values[m.index()] = values[n_nodes + k].clone();
            // The policy's tie-break is the progress order itself.
            sol.stamps[m.index()] = settled[k].clone();
            sol.settled[m.index()] = std::mem::take(&mut settled[k]);
        }
        if !changed {
            break;
        }
    }
    values.truncate(n_nodes);
    sol.values = values;
    sol.outer_iterations[group] = outer;
}

/// `e` with the Values of some nodes read from other indices.
fn redirect(e: &VExpr, to: &dyn Fn(crate::dvg::NodeId) -> Option<crate::dvg::NodeId>) -> VExpr {
    match e {
        VExpr::Value(id) => VExpr::Value(to(*id).unwrap_or(*id)),
        VExpr::Next(inner) => VExpr::Next(Box::new(redirect(inner, to))),
        VExpr::Min(es) => VExpr::Min(es.iter().map(|c| redirect(c, to)).collect()),
        VExpr::Max(es) => VExpr::Max(es.iter().map(|c| redirect(c, to)).collect()),
        c @ (VExpr::Const(_) | VExpr::Prop(_)) => c.clone(),
    }
}

/// A loop group: with γ = 1, outer greatest fixed point from +∞, each
/// outer step solving every member's HJR Reach-Avoid problem with the
/// reach read from the previous outer step; with γ < 1 the joint
/// Reach-Avoid-Loop operator (Def. "raloopbe"), a contraction.
#[allow(clippy::too_many_arguments)]
fn solve_loop(
    dvg: &Dvg,
    problem: &GridProblem,
    gamma: f64,
    members: &[crate::dvg::NodeId],
    group: usize,
    ev: &mut Evaluator,
    sol: &mut Solution,
    clock: &mut u64,
    hjr_fixed_point: &FixedPointFn,
) -> Result<(), SolveError> {
    let n = problem.num_states();
    let world = &problem.world;
    let next = world.transitions();
    let avoid: Vec<Vec<f64>> = members
        .iter()
        .map(|m| ev.eval(&dvg.node(*m).avoid, &sol.values))
        .collect();
    if gamma == 1.0 {
        for m in members {
            sol.values[m.index()] = vec![f64::INFINITY; n];
        }
        let mut outer = 0;
        loop {
            outer += 1;
            let reaches: Vec<Vec<f64>> = members
                .iter()
                .map(|m| {
                    ev.eval(
                        dvg.node(*m)
                            .reach
                            .as_ref()
                            .expect("loop members have a reach"),
                        &sol.values,
                    )
                })
                .collect();
            let mut changed = false;
            for (k, m) in members.iter().enumerate() {
                let (v, stamps, sweeps) = hjr_fixed_point(&reaches[k], &avoid[k], clock);
                changed |= v != sol.values[m.index()];
                sol.values[m.index()] = v;
                sol.stamps[m.index()] = stamps;
                sol.sweeps[m.index()] += sweeps;
            }
            if !changed {
                sol.outer_iterations[group] = outer;
                return Ok(());
            }
        }
    }
    // Discounted: iterate all members jointly to the tolerance.
    let targets: Vec<Vec<f64>> = members
        .iter()
        .map(|m| {
            let node = dvg.node(*m);
            let t = node
                .loop_target
                .as_ref()
                .expect("loop members have a target");
            ev.eval(t, &sol.values)
        })
        .collect();
    let k = members.len();
    let mut vals: Vec<Vec<f64>> = (0..k)
        .map(|i| (0..n).map(|s| targets[i][s].min(avoid[i][s])).collect())
        .collect();
    let mut sweeps = 0;
    loop {
        sweeps += 1;
        if sweeps > MAX_DISCOUNTED_SWEEPS {
            return Err(SolveError::NoConvergence);
        }
        let mut delta: f64 = 0.0;
        for i in 0..k {
            let j = (i + 1) % k;
            for s in 0..n {
                let (r, q) = (targets[i][s], avoid[i][s]);
                let next_best = best_next(&vals[j], &next[s]);
                let own_best = best_next(&vals[i], &next[s]);
                let new = (1.0 - gamma) * r.min(q) + gamma * r.min(next_best).max(own_best).min(q);
                delta = delta.max((new - vals[i][s]).abs());
                vals[i][s] = new;
            }
        }
        if delta < TOLERANCE {
            break;
        }
    }
    for (i, m) in members.iter().enumerate() {
        sol.values[m.index()] = std::mem::take(&mut vals[i]);
        sol.sweeps[m.index()] = sweeps;
    }
    sol.outer_iterations[group] = 1;
    Ok(())
}
