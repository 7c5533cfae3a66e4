//! Policy composition (the paper's Algorithm "Policy Composition"): keep the
//! current node; each step, while the node's reach expression attains the
//! node's Value (the trigger), switch to what attains it — the best
//! alternative of a max (OR), the temporal part of a min (weak-AND), a
//! child node (right-U), or one greedy step with the switch after it (NEXT)
//! — and then act with the node's own policy. Written once, for the host
//! and the MCU: no allocation, every loop bounded, errors instead of panics.
//!
//! A one-node safety task: an Avoid node never switches, so every step
//! acts with its policy.
//!
//! ```
//! use dvg_runtime::executive::{Executive, Oracle};
//! use dvg_runtime::graph::{Graph, Kind, NodeRec, Op, NO_EXPR};
//!
//! struct Hover;
//! impl Oracle for Hover {
//!     type State = ();
//!     type Value = f32;
//!     fn constant(&self, c: f32) -> f32 { c }
//!     fn prop(&self, _: u16, _: &()) -> f32 { 1.0 }
//!     fn value(&self, _: u16, _: &()) -> f32 { 1.0 }
//!     fn actions(&self) -> u16 { 9 }
//!     fn successor(&self, _: &(), _: u16) -> Option<()> { None }
//!     fn policy(&self, _: u16, _: &()) -> u16 { 4 }
//! }
//!
//! let node = NodeRec { kind: Kind::Avoid, reach: NO_EXPR, avoid: 0 }.encode();
//! let op = Op::Const(1.0).encode();
//! let graph = Graph::new(&node, &op, &[], 0, 0).unwrap();
//! let mut exec = Executive::new(&graph);
//! let d = exec.step(&graph, &Hover, &()).unwrap();
//! assert_eq!((d.action, d.node), (4, Some(0)));
//! ```

use crate::graph::{Graph, Kind, Op, NO_EXPR};

/// Deepest expression nesting evaluated (expressions are validated acyclic;
/// this bounds the recursion).
pub const MAX_EXPR_DEPTH: u8 = 32;

/// Most operations evaluated in one step: nested `X` multiplies work by the
/// number of actions, so a hostile graph could otherwise stall the MCU.
pub const STEP_BUDGET: u32 = 100_000;

/// What the executive needs to know about Values, propositions and actions.
pub trait Oracle {
    /// A state of the system.
    type State;
    /// A Value (f64 for exact DP, f32 or fixed point on the MCU).
    type Value: Copy + PartialOrd;

    fn constant(&self, c: f32) -> Self::Value;
    /// A propositional formula's robustness at `x`.
    fn prop(&self, prop: u16, x: &Self::State) -> Self::Value;
    /// A node's Value at `x`.
    fn value(&self, node: u16, x: &Self::State) -> Self::Value;
    /// Number of (joint) actions.
    fn actions(&self) -> u16;
    /// The successor of `x` under an action, for `X`; `None` where the
    /// oracle has no model of the dynamics.
    fn successor(&self, x: &Self::State, action: u16) -> Option<Self::State>;
    /// The node's own optimal action at `x`.
    fn policy(&self, node: u16, x: &Self::State) -> u16;
    /// Whether a node switches when the propositions of its reach
    /// expression are satisfied (the paper's "switches upon predicate
    /// satisfaction": some alternative's propositions all `> 0`, Values
    /// not consulted) rather than when the expression attains the node's
    /// Value (`reach ≥ V[n]`). Exact oracles keep the default: there the
    /// Value test is exact. Learned Values need the first: a critic a
    /// little above `min(target, V[child])` at a reached target never
    /// switches, one a little below it beside a dense predicate switches
    /// before the target; and discounted Values of long remaining tasks
    /// are negative, so no threshold on them marks satisfaction.
    fn trigger_on_satisfaction(&self) -> bool {
        false
    }
    /// The least value equal to `v` once progress ranks are dropped. Exact
    /// oracles of tableau groups order equal Values by a progress rank
    /// (the least fixed point's settling time); every node's trigger but a
    /// [`Kind::RankedReachAvoid`] member's compares its reach against the
    /// floor of its own Value, so ranks never change when it fires.
    /// Without ranks (every other oracle) the floor is the value itself.
    fn floor(&self, v: Self::Value) -> Self::Value {
        v
    }
    /// The least value ranked strictly above `v`. A
    /// [`Kind::RankedReachAvoid`] member's trigger compares its reach
    /// against this: an alternative that ties on Value fires only if it
    /// leads somewhere settled strictly earlier, so a member never takes a
    /// transition back to where it is (or to a state no closer to
    /// discharging its until) and cannot postpone the until forever.
    /// Without ranks (every other oracle) it is the value itself: the
    /// test is `reach ≥ V[n]`.
    fn above(&self, v: Self::Value) -> Self::Value {
        v
    }
}

/// Where the executive is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Mode {
    /// Acting in a node.
    Node(u16),
    /// A NEXT step was taken from `node`; `expr` resolves at the new state.
    Pending { node: u16, expr: u16 },
    /// Every obligation is met: nothing is left to do.
    Done,
}

/// One step's decision.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Decision {
    /// The (joint) action index.
    pub action: u16,
    /// The node acted in (`None` once done).
    pub node: Option<u16>,
}

/// Why a step could not be decided.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// An index the graph validation should have excluded.
    BadGraph,
    /// An expression nested deeper than [`MAX_EXPR_DEPTH`].
    TooDeep,
    /// The oracle's model gave no successor for an action it offers.
    NoModel,
    /// More switches in one step than the graph has nodes.
    SwitchLimit,
    /// The oracle has no actions.
    NoActions,
    /// More than [`STEP_BUDGET`] operations in one step.
    OverBudget,
}

/// What resolving a satisfied reach expression leads to.
enum Target {
    Node(u16),
    Next { expr: u16, action: u16 },
    Done,
}

/// The node-switching state machine.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Executive {
    mode: Mode,
}

impl Executive {
    /// Starts at the graph's root.
    pub fn new(graph: &Graph) -> Self {
        Executive {
            mode: Mode::Node(graph.root()),
        }
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Starts in a given node (the caller checks it exists).
    pub fn at(node: u16) -> Self {
        Executive {
            mode: Mode::Node(node),
        }
    }

    /// Decides the action at state `x` and updates the mode.
    pub fn step<O: Oracle>(&mut self, g: &Graph, o: &O, x: &O::State) -> Result<Decision, Fault> {
        if o.actions() == 0 {
            return Err(Fault::NoActions);
        }
        let budget = &mut { STEP_BUDGET };
        if let Mode::Pending { node, expr } = self.mode {
            match resolve(g, o, expr, x, 0, budget)? {
                Target::Node(c) => self.mode = Mode::Node(c),
                Target::Next { expr, action } => {
                    self.mode = Mode::Pending { node, expr };
                    return Ok(Decision {
                        action,
                        node: Some(node),
                    });
                }
                Target::Done => self.mode = Mode::Done,
            }
        }
        for _ in 0..=g.num_nodes() {
            let n = match self.mode {
                Mode::Done => {
                    return Ok(Decision {
                        action: 0,
                        node: None,
                    })
                }
                Mode::Pending { node, .. } => node,
                Mode::Node(n) => n,
            };
            let rec = g.node(n).ok_or(Fault::BadGraph)?;
            if rec.kind != Kind::Avoid && rec.reach != NO_EXPR {
                let fire = if o.trigger_on_satisfaction() {
                    satisfied(g, o, rec.reach, x, 0, budget)?
                } else {
                    let own = o.value(n, x);
                    let threshold = if rec.kind == Kind::RankedReachAvoid {
                        o.above(own)
                    } else {
                        o.floor(own)
                    };
                    at_least(g, o, rec.reach, x, threshold, 0, budget)?
                };
                if fire {
                    match resolve(g, o, rec.reach, x, 0, budget)? {
                        Target::Node(c) if c != n => {
                            self.mode = Mode::Node(c);
                            continue;
                        }
                        Target::Node(_) => {}
                        Target::Next { expr, action } => {
                            self.mode = Mode::Pending { node: n, expr };
                            return Ok(Decision {
                                action,
                                node: Some(n),
                            });
                        }
                        Target::Done => {
                            self.mode = Mode::Done;
                            return Ok(Decision {
                                action: 0,
                                node: None,
                            });
                        }
                    }
                }
            }
            return Ok(Decision {
                action: o.policy(n, x),
                node: Some(n),
            });
        }
        Err(Fault::SwitchLimit)
    }
}

fn deeper(depth: u8, budget: &mut u32) -> Result<u8, Fault> {
    *budget = budget.checked_sub(1).ok_or(Fault::OverBudget)?;
    if depth >= MAX_EXPR_DEPTH {
        return Err(Fault::TooDeep);
    }
    depth.checked_add(1).ok_or(Fault::TooDeep)
}

/// An expression's value at `x`.
pub fn eval<O: Oracle>(
    g: &Graph,
    o: &O,
    e: u16,
    x: &O::State,
    depth: u8,
    budget: &mut u32,
) -> Result<O::Value, Fault> {
    let d = deeper(depth, budget)?;
    match g.op(e).ok_or(Fault::BadGraph)? {
        Op::Const(c) => Ok(o.constant(c)),
        Op::Prop(p) => Ok(o.prop(p, x)),
        Op::Value(n) => Ok(o.value(n, x)),
        Op::Next(inner) => Ok(best_action(g, o, inner, x, d, budget)?.1),
        Op::Min { first, len } | Op::Max { first, len } => {
            let is_min = matches!(g.op(e), Some(Op::Min { .. }));
            let mut acc: Option<O::Value> = None;
            for k in 0..len {
                let c = g.arg(first, k).ok_or(Fault::BadGraph)?;
                let v = eval(g, o, c, x, d, budget)?;
                acc = Some(match acc {
                    None => v,
                    Some(a) if (is_min && v < a) || (!is_min && v > a) => v,
                    Some(a) => a,
                });
            }
            acc.ok_or(Fault::BadGraph)
        }
    }
}

/// Whether `eval(e) >= threshold`, exactly, without evaluating what
/// cannot change the answer: a minimum with a propositional argument below
/// the threshold is below it whatever its Values (so the trigger test
/// usually costs no critic pass), and a maximum none of whose arguments
/// reaches the threshold does not reach it. Anything else is evaluated in
/// full, so the decision is the one [`eval`] gives, NaN included: a
/// minimum's fold keeps a value below the threshold once seen (or a
/// leading NaN), and a maximum's fold is one of its arguments.
pub fn at_least<O: Oracle>(
    g: &Graph,
    o: &O,
    e: u16,
    x: &O::State,
    threshold: O::Value,
    depth: u8,
    budget: &mut u32,
) -> Result<bool, Fault> {
    let d = deeper(depth, budget)?;
    match g.op(e).ok_or(Fault::BadGraph)? {
        Op::Min { first, len } => {
            for k in 0..len {
                let c = g.arg(first, k).ok_or(Fault::BadGraph)?;
                if matches!(g.op(c), Some(Op::Const(_) | Op::Prop(_))) {
                    let v = eval(g, o, c, x, d, budget)?;
                    if v < threshold {
                        return Ok(false);
                    }
                }
            }
            Ok(eval(g, o, e, x, depth, budget)? >= threshold)
        }
        Op::Max { first, len } => {
            for k in 0..len {
                let c = g.arg(first, k).ok_or(Fault::BadGraph)?;
                if at_least(g, o, c, x, threshold, d, budget)? {
                    return Ok(eval(g, o, e, x, depth, budget)? >= threshold);
                }
            }
            Ok(false)
        }
        _ => Ok(eval(g, o, e, x, depth, budget)? >= threshold),
    }
}

/// Whether the propositions of `e` are satisfied: constants and
/// propositions `> 0`, every argument of a minimum, some argument of a
/// maximum; Values and `X` do not gate (reads no Value).
pub fn satisfied<O: Oracle>(
    g: &Graph,
    o: &O,
    e: u16,
    x: &O::State,
    depth: u8,
    budget: &mut u32,
) -> Result<bool, Fault> {
    let d = deeper(depth, budget)?;
    let zero = o.constant(0.0);
    match g.op(e).ok_or(Fault::BadGraph)? {
        Op::Const(c) => Ok(o.constant(c) > zero),
        Op::Prop(p) => Ok(o.prop(p, x) > zero),
        Op::Value(_) | Op::Next(_) => Ok(true),
        Op::Min { first, len } | Op::Max { first, len } => {
            let all = matches!(g.op(e), Some(Op::Min { .. }));
            for k in 0..len {
                let c = g.arg(first, k).ok_or(Fault::BadGraph)?;
                if satisfied(g, o, c, x, d, budget)? != all {
                    return Ok(!all);
                }
            }
            Ok(all)
        }
    }
}

/// The action maximising `e` at the successor, and that maximum. Without a
/// model of the dynamics (networks on board) the next Value is read at the
/// current state and the action is the policy of the node `e` leads to —
/// the learned policy of that node is what maximises its Value.
fn best_action<O: Oracle>(
    g: &Graph,
    o: &O,
    e: u16,
    x: &O::State,
    depth: u8,
    budget: &mut u32,
) -> Result<(u16, O::Value), Fault> {
    if o.successor(x, 0).is_none() {
        let v = eval(g, o, e, x, depth, budget)?;
        let action = match resolve(g, o, e, x, depth, budget)? {
            Target::Node(c) => o.policy(c, x),
            Target::Next { action, .. } => action,
            Target::Done => 0,
        };
        return Ok((action, v));
    }
    let scored = (0..o.actions()).map(|a| {
        let next = o.successor(x, a).ok_or(Fault::NoModel)?;
        Ok((a, eval(g, o, e, &next, depth, budget)?))
    });
    first_max(scored)?.ok_or(Fault::NoActions)
}

/// The first item of greatest value (ties go to the earliest), or the
/// first error.
fn first_max<K, V: PartialOrd>(
    items: impl Iterator<Item = Result<(K, V), Fault>>,
) -> Result<Option<(K, V)>, Fault> {
    let mut best: Option<(K, V)> = None;
    for item in items {
        let (k, v) = item?;
        if best.as_ref().is_none_or(|(_, b)| v > *b) {
            best = Some((k, v));
        }
    }
    Ok(best)
}

/// Follows a satisfied expression to what attains it.
fn resolve<O: Oracle>(
    g: &Graph,
    o: &O,
    e: u16,
    x: &O::State,
    depth: u8,
    budget: &mut u32,
) -> Result<Target, Fault> {
    let d = deeper(depth, budget)?;
    match g.op(e).ok_or(Fault::BadGraph)? {
        Op::Const(_) | Op::Prop(_) => Ok(Target::Done),
        Op::Value(n) => Ok(Target::Node(n)),
        Op::Next(inner) => {
            let (action, _) = best_action(g, o, inner, x, d, budget)?;
            Ok(Target::Next {
                expr: inner,
                action,
            })
        }
        Op::Max { first, len } => {
            // Switching upon satisfaction: the best of the satisfied
            // alternatives (all of them if none is).
            let mut any = false;
            if o.trigger_on_satisfaction() {
                for k in 0..len {
                    let c = g.arg(first, k).ok_or(Fault::BadGraph)?;
                    any |= satisfied(g, o, c, x, d, budget)?;
                }
            }
            let mut best: Option<(u16, O::Value)> = None;
            for k in 0..len {
                let c = g.arg(first, k).ok_or(Fault::BadGraph)?;
                if any && !satisfied(g, o, c, x, d, budget)? {
                    continue;
                }
                let v = eval(g, o, c, x, d, budget)?;
                if best.as_ref().is_none_or(|(_, b)| v > *b) {
                    best = Some((c, v));
                }
            }
            let (c, _) = best.ok_or(Fault::BadGraph)?;
            resolve(g, o, c, x, d, budget)
        }
        // weak-AND: the propositional parts are already met; follow the
        // temporal part.
        Op::Min { first, len } => {
            for k in 0..len {
                let c = g.arg(first, k).ok_or(Fault::BadGraph)?;
                if !matches!(g.op(c), Some(Op::Const(_) | Op::Prop(_))) {
                    return resolve(g, o, c, x, d, budget);
                }
            }
            Ok(Target::Done)
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(
        clippy::unwrap_used,
        clippy::indexing_slicing,
        clippy::arithmetic_side_effects
    )]
    use core::cell::Cell;

    use super::*;
    use crate::graph::{NodeRec, NODE_BYTES, OP_BYTES};

    /// Node 0 (reach-avoid): reach `min(p0, V[1])`, avoid `1`; node 1
    /// (avoid): avoid `1`. Ops: 0 `p0`, 1 `V[1]`, 2 `min(op0, op1)`, 3 `1`.
    struct Bytes {
        nodes: [u8; 2 * NODE_BYTES],
        ops: [u8; 4 * OP_BYTES],
        args: [u8; 4],
    }

    fn two_nodes() -> Bytes {
        let mut b = Bytes {
            nodes: [0; 2 * NODE_BYTES],
            ops: [0; 4 * OP_BYTES],
            args: [0, 0, 1, 0],
        };
        let recs = [
            NodeRec {
                kind: Kind::ReachAvoid,
                reach: 2,
                avoid: 3,
            },
            NodeRec {
                kind: Kind::Avoid,
                reach: NO_EXPR,
                avoid: 3,
            },
        ];
        for (dst, r) in b.nodes.chunks_exact_mut(NODE_BYTES).zip(&recs) {
            dst.copy_from_slice(&r.encode());
        }
        let ops = [
            Op::Prop(0),
            Op::Value(1),
            Op::Min { first: 0, len: 2 },
            Op::Const(1.0),
        ];
        for (dst, op) in b.ops.chunks_exact_mut(OP_BYTES).zip(&ops) {
            dst.copy_from_slice(&op.encode());
        }
        b
    }

    /// Fixed Values and one proposition; node `n`'s policy is `10 n + 1`;
    /// counts the Value reads.
    struct Fixed {
        p0: f32,
        values: [f32; 2],
        on_satisfaction: bool,
        value_reads: Cell<u32>,
    }

    impl Oracle for Fixed {
        type State = ();
        type Value = f32;
        fn constant(&self, c: f32) -> f32 {
            c
        }
        fn prop(&self, _: u16, _: &()) -> f32 {
            self.p0
        }
        fn value(&self, n: u16, _: &()) -> f32 {
            self.value_reads.set(self.value_reads.get() + 1);
            self.values[usize::from(n)]
        }
        fn actions(&self) -> u16 {
            9
        }
        fn successor(&self, _: &(), _: u16) -> Option<()> {
            None
        }
        fn policy(&self, n: u16, _: &()) -> u16 {
            10 * n + 1
        }
        fn trigger_on_satisfaction(&self) -> bool {
            self.on_satisfaction
        }
    }

    fn oracle(p0: f32, values: [f32; 2], on_satisfaction: bool) -> Fixed {
        Fixed {
            p0,
            values,
            on_satisfaction,
            value_reads: Cell::new(0),
        }
    }

    #[test]
    fn eval_takes_the_minimum_by_hand() {
        let b = two_nodes();
        let g = Graph::new(&b.nodes, &b.ops, &b.args, 0, 1).unwrap();
        let o = oracle(0.6, [0.5, 0.8], false);
        // min(0.6, 0.8) = 0.6.
        assert_eq!(eval(&g, &o, 2, &(), 0, &mut 100).unwrap(), 0.6);
        let o = oracle(0.9, [0.5, 0.8], false);
        assert_eq!(eval(&g, &o, 2, &(), 0, &mut 100).unwrap(), 0.8);
    }

    /// `min(p0, V[1]) ≥ V[0]`: 0.6 ≥ 0.5 fires, and the min's temporal
    /// part is `V[1]`, so the executive switches to node 1 and acts with
    /// its policy (11); 0.4 < 0.5 stays in node 0 (policy 1).
    #[test]
    fn step_switches_when_the_reach_attains_the_value() {
        let b = two_nodes();
        let g = Graph::new(&b.nodes, &b.ops, &b.args, 0, 1).unwrap();
        let mut exec = Executive::new(&g);
        let mut step = |p0: f32, on_satisfaction: bool| {
            let d = exec.step(&g, &oracle(p0, [0.5, 0.8], on_satisfaction), &());
            d.map(|d| (d.action, d.node)).unwrap()
        };
        assert_eq!(step(0.4, false), (1, Some(0)));
        assert_eq!(step(0.6, false), (11, Some(1)));
        // An Avoid node never switches.
        assert_eq!(step(0.6, false), (11, Some(1)));
        assert_eq!(exec.mode(), Mode::Node(1));
    }

    /// Switching upon satisfaction: `p0 > 0` fires even though
    /// `min(p0, V[1]) = 0.1` is below `V[0] = 0.5`; `p0 ≤ 0` does not.
    #[test]
    fn learned_values_switch_upon_satisfaction() {
        let b = two_nodes();
        let g = Graph::new(&b.nodes, &b.ops, &b.args, 0, 1).unwrap();
        let mut exec = Executive::new(&g);
        let d = exec.step(&g, &oracle(-0.1, [0.5, 0.8], true), &()).unwrap();
        assert_eq!(d.node, Some(0));
        assert_eq!(exec.mode(), Mode::Node(0));
        let d = exec.step(&g, &oracle(0.1, [0.5, 0.8], true), &()).unwrap();
        assert_eq!((d.action, d.node), (11, Some(1)));
    }

    /// A minimum whose proposition is below the threshold is below it
    /// whatever its Values: the test reads no Value.
    #[test]
    fn at_least_skips_values_a_proposition_rules_out() {
        let b = two_nodes();
        let g = Graph::new(&b.nodes, &b.ops, &b.args, 0, 1).unwrap();
        let o = oracle(0.2, [0.5, 0.8], false);
        assert!(!at_least(&g, &o, 2, &(), 0.5, 0, &mut 100).unwrap());
        assert_eq!(o.value_reads.get(), 0);
        let o = oracle(0.7, [0.5, 0.8], false);
        assert!(at_least(&g, &o, 2, &(), 0.5, 0, &mut 100).unwrap());
        assert_eq!(o.value_reads.get(), 1);
    }

    #[test]
    fn a_step_over_budget_faults() {
        let b = two_nodes();
        let g = Graph::new(&b.nodes, &b.ops, &b.args, 0, 1).unwrap();
        let o = oracle(0.6, [0.5, 0.8], false);
        // `min` and its two arguments are three operations.
        assert_eq!(eval(&g, &o, 2, &(), 0, &mut 2), Err(Fault::OverBudget));
        assert_eq!(eval(&g, &o, 2, &(), 0, &mut 3), Ok(0.6));
        assert_eq!(
            eval(&g, &o, 2, &(), MAX_EXPR_DEPTH, &mut 3),
            Err(Fault::TooDeep)
        );
    }
}
