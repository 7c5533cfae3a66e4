//! A spec made trainable: its simulator, the state vector the runtime
//! reads (the simulator's signals in the schema's order), the proposition
//! programs of the runtime's VM, and each DVG node's Bellman ingredients
//! with node references resolved to indices.

use dvg_sim::delivery::Delivery;
use dvg_sim::double_int::DoubleInt;
use dvg_sim::env::Env;
use dvg_sim::herding::Herding;

use dvgc::blob::node_views::{NodeViewError, NodeViews};
use dvgc::blob::props::{ap_program, formula_program, StateLayout};
use dvgc::blob::views::{owned_tokens, AgentViews, ViewError};
use dvgc::dvg::{Dvg, NodeKind, VExpr};
use dvgc::logic::{Fid, Node};
use dvgc::spec::{EnvKind, Spec};

use super::TrainError;

/// A node expression with propositions and nodes as indices.
#[derive(Clone, Debug, PartialEq)]
pub enum TExpr {
    Const(f32),
    /// Index into [`Task::props`].
    Prop(usize),
    /// A node's Value.
    Value(usize),
    /// The expression one step later along the trajectory.
    Next(Box<TExpr>),
    Min(Vec<TExpr>),
    Max(Vec<TExpr>),
}

/// What an expression reads at a point of a trajectory: `shift` steps
/// after the point (0 = now).
pub trait Reader {
    fn prop(&self, p: usize, shift: usize) -> f32;
    fn value(&self, node: usize, shift: usize) -> f32;
}

/// Reads through another reader with every reach node's Value at least
/// `floor` (a node's reach part under `Config::successor_warmup`). An
/// Avoid node's Value is read as it is: flooring it would score a reach
/// target `t ∧ V[guard]` as `t` and teach the node that crashing is free
/// (agents 4 fell from 43.8 % to 0 % when the guard was floored too).
pub struct Floored<'a> {
    pub inner: &'a dyn Reader,
    pub nodes: &'a [TaskNode],
    pub floor: f32,
}

impl Reader for Floored<'_> {
    fn prop(&self, p: usize, shift: usize) -> f32 {
        self.inner.prop(p, shift)
    }

    fn value(&self, node: usize, shift: usize) -> f32 {
        let v = self.inner.value(node, shift);
        match self.nodes.get(node).map(|n| n.kind) {
            Some(NodeKind::Avoid) => v,
            _ => v.max(self.floor),
        }
    }
}

impl TExpr {
    pub fn eval(&self, r: &dyn Reader, shift: usize) -> f32 {
        match self {
            TExpr::Const(c) => *c,
            TExpr::Prop(p) => r.prop(*p, shift),
            TExpr::Value(n) => r.value(*n, shift),
            TExpr::Next(e) => e.eval(r, shift + 1),
            TExpr::Min(es) => es
                .iter()
                .map(|e| e.eval(r, shift))
                .fold(f32::INFINITY, f32::min),
            TExpr::Max(es) => es
                .iter()
                .map(|e| e.eval(r, shift))
                .fold(f32::NEG_INFINITY, f32::max),
        }
    }

    /// Whether a node whose target is this expression hands over at a
    /// state with proposition values `props`, as the executive's trigger
    /// decides it (every proposition the target needs positive, node
    /// Values and `X` taken as met): `None` when it does not, else the
    /// node it hands over to (`Some(None)`: none, the target is only
    /// propositions). Of a disjunction's met branches the first one
    /// counts (the executive picks by Value, which needs the critic).
    pub fn entry(&self, props: &[f32]) -> Option<Option<usize>> {
        match self {
            TExpr::Const(c) => (*c > 0.0).then_some(None),
            TExpr::Prop(p) => (props.get(*p).copied().unwrap_or(-1.0) > 0.0).then_some(None),
            TExpr::Value(n) => Some(Some(*n)),
            TExpr::Next(_) => Some(None),
            TExpr::Min(es) => {
                let mut node = None;
                for e in es {
                    node = node.or(e.entry(props)?);
                }
                Some(node)
            }
            TExpr::Max(es) => {
                let mut first = None;
                for met in es.iter().filter_map(|e| e.entry(props)) {
                    if met.is_some() {
                        return Some(met);
                    }
                    first = first.or(Some(met));
                }
                first
            }
        }
    }

    fn values(&self, out: &mut Vec<usize>) {
        match self {
            TExpr::Const(_) | TExpr::Prop(_) => {}
            TExpr::Value(n) => {
                if !out.contains(n) {
                    out.push(*n)
                }
            }
            TExpr::Next(e) => e.values(out),
            TExpr::Min(es) | TExpr::Max(es) => es.iter().for_each(|e| e.values(out)),
        }
    }
}

/// One node's Bellman equation.
#[derive(Clone, Debug)]
pub struct TaskNode {
    pub kind: NodeKind,
    /// `r` (loop members: their propositional target `r_i ∧ q`).
    pub reach: Option<TExpr>,
    /// `reach` with the node's own safety obligations (the conjuncts of
    /// its avoid part) taken as met: what `safety_warmup` scores an ended
    /// episode by, so a loop member's `r_i ∧ q` counts as `r_i`.
    pub reach_held: Option<TExpr>,
    pub avoid: TExpr,
    /// Loop members: the next member, whose Value the loop target reads.
    pub loop_next: Option<usize>,
    /// Nodes whose Values the targets read (children, the next member).
    pub deps: Vec<usize>,
    /// An Avoid node whose obligations are a subset of this node's, so
    /// whose Value bounds this node's (see [`super::Config::safety_bound`]).
    pub safety: Option<usize>,
}

/// A trainable task.
#[derive(Clone, Debug)]
pub struct Task {
    pub env: Env,
    /// Width of the state vector.
    pub dim: usize,
    /// Per state number, the factor the networks' inputs are scaled by
    /// (folded into the first layer of exported networks).
    pub scales: Vec<f32>,
    pub agents: usize,
    pub nodes: Vec<TaskNode>,
    pub root: usize,
    /// VM programs of the propositional formulas the nodes read.
    pub props: Vec<Vec<u8>>,
    /// VM programs of the declared propositions (for robustness).
    pub aps: Vec<Vec<u8>>,
    /// Each agent's view of the state, for a shared actor
    /// ([`super::Config::shared_actor`]); why there are none (one agent, or
    /// signals the relabelling cannot pair up).
    pub views: Result<AgentViews, ViewError>,
    /// The views the rule gave before it relabelled a member's owned
    /// signals (`dvgc::blob::views::owned_tokens`; Delivery before
    /// simulator version 4), where they differ from `views`: a checkpoint
    /// trained with them still loads and flies as trained.
    views_before_owned: Option<AgentViews>,
    /// Each node's view of the state ([`super::Config::node_views`]), or
    /// why there are none.
    pub node_views: Result<NodeViews, NodeViewError>,
}

impl Task {
    /// Whether a checkpoint's shared-actor views are this spec's: the
    /// views it gives now, or the ones it gave before a member's owned
    /// signals were relabelled (anything else is a stale or tampered
    /// file).
    pub fn accepts_views(&self, v: &AgentViews) -> bool {
        self.views.as_ref().is_ok_and(|t| t == v) || self.views_before_owned.as_ref() == Some(v)
    }

    /// The node the executive enters from node `n` at a state with
    /// signals `sig` (see [`TExpr::entry`]), if it leaves `n` there;
    /// `props` is scratch for the proposition values (no allocation in
    /// the rollout loop).
    pub fn entered(&self, n: usize, sig: &[f32], props: &mut Vec<f32>) -> Option<usize> {
        let reach = self.nodes.get(n)?.reach.as_ref()?;
        props.clear();
        props.extend(
            self.props
                .iter()
                .map(|code| dvg_runtime::vm::run(code, sig)),
        );
        reach.entry(props).flatten().filter(|&c| c != n)
    }

    pub fn new(spec: &Spec, dvg: &Dvg) -> Result<Self, TrainError> {
        if dvg.has_tableau_groups() {
            return Err(TrainError::TableauGroups);
        }
        let env = match &spec.env.kind {
            EnvKind::DoubleInt { agents, targets } => {
                Env::DoubleInt(DoubleInt::new(*agents, *targets))
            }
            EnvKind::Delivery {
                variant,
                relative,
                clearance,
                separation,
            } => Env::Delivery(
                Delivery::new(*variant)
                    .with_relative(*relative)
                    .with_clearance(*clearance)
                    .with_separation(*separation),
            ),
            EnvKind::Herding { variant, relative } => {
                Env::Herding(Herding::new(*variant).with_relative(*relative))
            }
            EnvKind::Grid(_) => return Err(TrainError::NoSimulator(spec.env.name.clone())),
        };
        let layout = StateLayout::of(&spec.env.schema);
        if layout.dim != env.signal_dim() {
            return Err(TrainError::Layout(layout.dim, env.signal_dim()));
        }
        let aps = spec
            .aps
            .iter()
            .map(|a| ap_program(a, &layout).map_err(|e| TrainError::Proposition(e.to_string())))
            .collect::<Result<_, _>>()?;
        let mut b = Builder {
            dvg,
            spec,
            layout: &layout,
            fids: Vec::new(),
            props: Vec::new(),
        };
        let mut nodes = Vec::with_capacity(dvg.nodes.len());
        for n in &dvg.nodes {
            let avoid = b.expr(&n.avoid)?;
            let reach_source = match (n.kind, &n.loop_target, &n.reach) {
                (NodeKind::ReachAvoidLoop, Some(t), _) => Some(t),
                (_, _, Some(r)) => Some(r),
                _ => None,
            };
            let reach = reach_source.map(|r| b.expr(r)).transpose()?;
            let mut obligations = Vec::new();
            obligation_conjuncts(dvg, &n.avoid, &mut obligations);
            let reach_held = reach_source.map(|r| b.held(r, &obligations)).transpose()?;
            let loop_next = n.loop_group.and_then(|g| {
                let members = &dvg.loops[g];
                let k = members.iter().position(|m| *m == n.id)?;
                Some(members[(k + 1) % members.len()].index())
            });
            let mut deps = Vec::new();
            avoid.values(&mut deps);
            if let Some(r) = &reach {
                r.values(&mut deps);
            }
            if let Some(m) = loop_next {
                if !deps.contains(&m) {
                    deps.push(m);
                }
            }
            nodes.push(TaskNode {
                kind: n.kind,
                reach,
                reach_held,
                avoid,
                loop_next,
                deps,
                safety: safety_node(dvg, n.id.index()),
            });
        }
        let scales = env.signal_scales();
        let views_by = |owned: &[&str]| {
            AgentViews::of(&layout, env.agents(), &scales, owned).and_then(|v| {
                // The networks' input scales are folded into the first
                // layer per input slot, so a view may only move a number
                // to a slot of the same scale (`AgentViews::of` relabels
                // only members scaled alike; checked here all the same).
                let moves_scale = (0..v.agents()).any(|i| {
                    v.view(i)
                        .iter()
                        .zip(&scales)
                        .any(|(&k, s)| scales.get(usize::from(k)) != Some(s))
                });
                if moves_scale {
                    Err(ViewError::Scales)
                } else {
                    Ok(v)
                }
            })
        };
        let views = views_by(owned_tokens(&spec.env.kind));
        let views_before_owned = views_by(&[]).ok().filter(|v| views.as_ref() != Ok(v));
        let node_views = NodeViews::of(spec, dvg, &layout, &scales);
        Ok(Task {
            node_views,
            dim: layout.dim,
            scales,
            views,
            views_before_owned,
            agents: env.agents(),
            env,
            nodes,
            root: dvg.root.index(),
            props: b.props,
            aps,
        })
    }

    /// Logits of the actor at one state, every agent's back to back (a
    /// shared actor's network gives one agent's a row).
    pub fn actor_outputs(&self) -> usize {
        self.agents * dvg_sim::double_int::ACTIONS_PER_AGENT
    }

    /// The agents' views when the settings ask for a shared actor (none
    /// otherwise), or why this task has none.
    pub fn shared_views(&self, shared: bool) -> Result<Option<&AgentViews>, TrainError> {
        match (&self.views, shared) {
            (_, false) => Ok(None),
            (Ok(v), true) => Ok(Some(v)),
            (Err(e), true) => Err(TrainError::Config(format!(
                "shared_actor: {e}; leave it off for this spec"
            ))),
        }
    }

    /// The nodes' views when the settings ask for them (none otherwise),
    /// or why this task has none.
    pub fn node_views(&self, wanted: bool) -> Result<Option<&NodeViews>, TrainError> {
        match (&self.node_views, wanted) {
            (_, false) => Ok(None),
            (Ok(v), true) => Ok(Some(v)),
            (Err(e), true) => Err(TrainError::Config(format!(
                "node_views: {e}; leave it off for this spec"
            ))),
        }
    }

    /// The width of a network's state part: a node view's, or the whole
    /// state's.
    pub fn state_inputs(&self, views: Option<&NodeViews>) -> usize {
        views.map_or(self.dim, NodeViews::width)
    }

    /// A node's finite-trace Value at the last state of a trace (after a
    /// terminating event): Avoid `q`, Reach-Avoid `r`, loop `min(r, q)`,
    /// with the nodes read at that state by the same rule (children come
    /// first in `nodes`, loop partners are taken as their own last value).
    /// With `obligations_held` every node's avoid part is taken as met
    /// (+1) at that state (`Config::safety_warmup`), in its reach too
    /// ([`TaskNode::reach_held`]): an Avoid node is worth +1, a
    /// Reach-Avoid node its reach expression (whose child Values are read
    /// the same way), a loop member its own target `r_i`.
    pub fn terminal_values(&self, prop: &dyn Fn(usize) -> f32, obligations_held: bool) -> Vec<f32> {
        struct Last<'a> {
            prop: &'a dyn Fn(usize) -> f32,
            done: &'a [f32],
        }
        impl Reader for Last<'_> {
            fn prop(&self, p: usize, _: usize) -> f32 {
                (self.prop)(p)
            }
            fn value(&self, n: usize, _: usize) -> f32 {
                self.done.get(n).copied().unwrap_or(-1.0)
            }
        }
        let mut out: Vec<f32> = Vec::with_capacity(self.nodes.len());
        for n in &self.nodes {
            let r = Last { prop, done: &out };
            let q = if obligations_held {
                1.0
            } else {
                n.avoid.eval(&r, 0)
            };
            let reach = if obligations_held {
                &n.reach_held
            } else {
                &n.reach
            };
            let v = match (n.kind, reach) {
                (NodeKind::Avoid, _) | (_, None) => q,
                (NodeKind::ReachAvoid, Some(e)) => e.eval(&r, 0),
                (NodeKind::ReachAvoidLoop, Some(e)) => e.eval(&r, 0).min(q),
            };
            out.push(v);
        }
        out
    }
}

/// The conjuncts of a node's formula.
fn conjuncts(dvg: &Dvg, f: Fid) -> Vec<Fid> {
    match dvg.arena.node(f) {
        Node::And(cs) => cs.to_vec(),
        _ => vec![f],
    }
}

/// The conjuncts of the propositions an avoid part requires together
/// (through `Min`, not `Max`: a disjunction's branches are no obligation
/// each), collected into `out`.
fn obligation_conjuncts(dvg: &Dvg, e: &VExpr, out: &mut Vec<Fid>) {
    match e {
        VExpr::Prop(f) => out.extend(conjuncts(dvg, *f)),
        VExpr::Min(es) => es.iter().for_each(|x| obligation_conjuncts(dvg, x, out)),
        VExpr::Const(_) | VExpr::Value(_) | VExpr::Next(_) | VExpr::Max(_) => {}
    }
}

/// The Avoid node with the most obligations among those whose
/// obligations are all node `n`'s (not `n` itself).
fn safety_node(dvg: &Dvg, n: usize) -> Option<usize> {
    let mine = conjuncts(dvg, dvg.nodes[n].formula);
    dvg.nodes
        .iter()
        .enumerate()
        .filter(|(k, a)| *k != n && a.kind == NodeKind::Avoid)
        .map(|(k, a)| (k, conjuncts(dvg, a.formula)))
        .filter(|(_, cs)| cs.iter().all(|c| mine.contains(c)))
        .max_by_key(|(_, cs)| cs.len())
        .map(|(k, _)| k)
}

struct Builder<'a> {
    dvg: &'a Dvg,
    spec: &'a Spec,
    layout: &'a StateLayout,
    fids: Vec<Fid>,
    props: Vec<Vec<u8>>,
}

impl Builder<'_> {
    /// `e` with every proposition's conjuncts among `met` taken as true
    /// (a proposition left with none is the constant +1).
    fn held(&mut self, e: &VExpr, met: &[Fid]) -> Result<TExpr, TrainError> {
        Ok(match e {
            VExpr::Prop(f) => {
                let all = conjuncts(self.dvg, *f);
                let open: Vec<Fid> = all.iter().copied().filter(|c| !met.contains(c)).collect();
                match open.as_slice() {
                    _ if open.len() == all.len() => self.expr(e)?,
                    [] => TExpr::Const(1.0),
                    [one] => self.expr(&VExpr::Prop(*one))?,
                    many => TExpr::Min(
                        many.iter()
                            .map(|c| self.expr(&VExpr::Prop(*c)))
                            .collect::<Result<_, _>>()?,
                    ),
                }
            }
            VExpr::Const(_) | VExpr::Value(_) => self.expr(e)?,
            VExpr::Next(inner) => TExpr::Next(Box::new(self.held(inner, met)?)),
            VExpr::Min(es) => TExpr::Min(
                es.iter()
                    .map(|x| self.held(x, met))
                    .collect::<Result<_, _>>()?,
            ),
            VExpr::Max(es) => TExpr::Max(
                es.iter()
                    .map(|x| self.held(x, met))
                    .collect::<Result<_, _>>()?,
            ),
        })
    }

    fn expr(&mut self, e: &VExpr) -> Result<TExpr, TrainError> {
        Ok(match e {
            VExpr::Const(c) => TExpr::Const(*c as f32),
            VExpr::Prop(f) => {
                if matches!(self.dvg.arena.node(*f), Node::True) {
                    return Ok(TExpr::Const(1.0));
                }
                let k = match self.fids.iter().position(|g| g == f) {
                    Some(k) => k,
                    None => {
                        let code =
                            formula_program(&self.dvg.arena, *f, &self.spec.aps, self.layout)
                                .map_err(|e| TrainError::Proposition(e.to_string()))?;
                        self.fids.push(*f);
                        self.props.push(code);
                        self.props.len() - 1
                    }
                };
                TExpr::Prop(k)
            }
            VExpr::Value(n) => TExpr::Value(n.index()),
            VExpr::Next(inner) => TExpr::Next(Box::new(self.expr(inner)?)),
            VExpr::Min(es) => {
                TExpr::Min(es.iter().map(|x| self.expr(x)).collect::<Result<_, _>>()?)
            }
            VExpr::Max(es) => {
                TExpr::Max(es.iter().map(|x| self.expr(x)).collect::<Result<_, _>>()?)
            }
        })
    }
}
