//! Evaluation of a trained policy (docs/design.md, "Environments",
//! evaluation): initial conditions from a fixed seed, safe at
//! t = 0; VDPPO policies run through the runtime's executive (node
//! switching) on the float networks, PPO policies act directly, LCRL
//! policies act on the state and their automaton state (moved by the
//! critic's choice, `lcrl`); each trace
//! stops at its first terminating event or the evaluation horizon and is
//! scored by the finite-trace robustness of the spec — computed from the
//! normalised formula, not from the DVG — and of each top-level conjunct.

use std::cell::RefCell;
use std::collections::BTreeMap;

use dvg_runtime::executive::{Executive, Oracle};
use dvg_sim::double_int::ACTIONS_PER_AGENT;
use dvg_sim::env::EnvBatch;
use serde::Serialize;

use super::lcrl::{self, Product};
use super::mlp::Mlp;
use super::task::Task;
use super::{Algo, Checkpoint, TrainError};
use dvgc::blob::node_views::NodeViews;
use dvgc::blob::props::{formula_program, StateLayout};
use dvgc::blob::views::AgentViews;
use dvgc::dvg::Dvg;
use dvgc::logic::robustness::on_episode;
use dvgc::logic::Node;
use dvgc::spec::Spec;

/// Seed of the evaluation's initial conditions.
pub const EVAL_SEED: u64 = 0xE7A1_5EED;

/// Seed of the initial conditions of training's periodic evaluations
/// (model selection with `keep_best`), distinct from [`EVAL_SEED`] so the
/// reported success is not the one selected on.
pub const VALIDATION_SEED: u64 = 0x7A11_DA7E;

/// Satisfaction of one top-level conjunct.
#[derive(Clone, Debug, Serialize)]
pub struct Conjunct {
    pub formula: String,
    pub satisfaction_rate: f64,
}

/// The episodes that crashed (ended in a terminating event) while one DVG
/// node was acting; for [`Violations`], the episodes that first broke a
/// safety conjunct while it was (the crash then being that state).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Crashes {
    /// The node that chose the last action before the crash (`None`: no
    /// node — a baseline's policy, or the executive had none).
    pub node: Option<u16>,
    /// That node's formula.
    pub formula: Option<String>,
    pub count: usize,
    /// The median step at which those episodes crashed.
    pub median_step: usize,
    /// Per declared proposition true in some crash state (above 0 there):
    /// its name and in how many of these crashes it held — what the
    /// agents ran into.
    pub true_at_crash: Vec<(String, usize)>,
    /// Per agent whose own state ended some of these episodes (in a box,
    /// out of bounds…): the agent and in how many — who crashed (empty
    /// for violations).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub agents_out: Vec<(usize, usize)>,
}

/// The episodes that break one safety conjunct, grouped as crashes are
/// by the node acting before the first state that breaks it.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Violations {
    /// The conjunct (`G !ac`).
    pub conjunct: String,
    pub episodes: usize,
    pub by_node: Vec<Crashes>,
}

/// One bin of the robustness histogram, `[lo, hi)`.
#[derive(Clone, Debug, Serialize)]
pub struct Bin {
    pub lo: f64,
    pub hi: f64,
    pub count: usize,
}

/// One evaluation episode's path: per step, each agent's position, what
/// else moves (Herding's sheep, Delivery's target centres) and the node
/// acted in (`None` once done or on a fault).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Path {
    pub positions: Vec<Vec<[f32; 2]>>,
    pub others: Vec<Vec<[f32; 2]>>,
    /// With the int8 blob flying a VDPPO policy: steps on which the float
    /// executive, run beside it on the same signals, chose the same node,
    /// and the same joint action, out of `compared`.
    pub same_node: usize,
    pub same_action: usize,
    pub compared: usize,
    /// Steps on which the blob's safety filter (or a float [`Guard`])
    /// acted, out of `compared` (or `guarded`).
    pub filtered: usize,
    /// Float evaluations under a [`Guard`]: the steps it was consulted on.
    pub guarded: usize,
    pub nodes: Vec<Option<u16>>,
    /// The agents whose own state ended the episode (empty if it did not
    /// end).
    pub crashed: Vec<usize>,
    pub robustness: f64,
}

/// The evaluation of a checkpoint.
#[derive(Clone, Debug, Serialize)]
pub struct EvalReport {
    pub algo: Algo,
    pub trained_env_steps: u64,
    pub episodes: usize,
    pub horizon: usize,
    pub seed: u64,
    pub success_rate: f64,
    pub mean_robustness: f64,
    /// Episodes that ended in a terminating event.
    pub terminated: usize,
    pub mean_length: f64,
    pub conjuncts: Vec<Conjunct>,
    pub histogram: Vec<Bin>,
    /// Crashed episodes by the node acting before the crash, most first.
    pub crashes: Vec<Crashes>,
    /// Per safety conjunct of the spec (`G p`, `p` propositional), the
    /// episodes that break it, by the node acting before the first state
    /// where `p` fails (what held there in `true_at_crash`), crash or not:
    /// for a predicate that does not end an episode (Delivery's drones
    /// meeting) the only place its failures show.
    pub violations: Vec<Violations>,
    /// Double integrator: the starts no command sequence brings through
    /// without a crash, a bound on success that no policy beats; `None`
    /// for other simulators, and until [`doomed_starts`] fills it in (the
    /// evaluators leave it to their callers).
    pub doomed_starts: Option<usize>,
    /// Per episode, the spec's robustness.
    pub robustness: Vec<f64>,
    /// Per episode, the path (not in the JSON: `dvgc eval --paths` draws
    /// them).
    #[serde(skip)]
    pub paths: Vec<Path>,
    /// With the int8 blob flying a VDPPO policy: the share of steps on
    /// which the float networks, shown the same signals, would have acted
    /// in the same DVG node (and with the same joint action). States are
    /// the int8 flight's, so a single differing action does not make every
    /// later step count as a difference.
    pub node_agreement: Option<f64>,
    pub action_agreement: Option<f64>,
    /// With the int8 blob flying a VDPPO policy: the share of steps on
    /// which the blob's safety filter acted (0 without a filter).
    pub filter_share: Option<f64>,
}

impl EvalReport {
    /// The count of the fullest histogram bin (at least 1, so it scales
    /// bars and axes).
    pub fn tallest_bin(&self) -> usize {
        self.histogram
            .iter()
            .map(|b| b.count)
            .max()
            .unwrap_or(1)
            .max(1)
    }
}

/// A float network as the executive's oracle runs it on one input.
pub trait Forward {
    fn run(&self, x: &[f32]) -> Vec<f32>;
}

impl Forward for Mlp {
    fn run(&self, x: &[f32]) -> Vec<f32> {
        self.forward_row(x)
    }
}

impl Forward for dvgc::quant::FloatMlp {
    fn run(&self, x: &[f32]) -> Vec<f32> {
        self.forward(x)
    }
}

/// The executive's view of float networks at one state: propositions by
/// the runtime's VM, Values by the critic (remembered within the step),
/// policies by the actor's per-agent argmax — the float twin of
/// `dvg_runtime::networks::NetOracle`.
pub struct FloatOracle<'a, N: Forward> {
    actor: &'a N,
    /// A shared actor's agent views (none: a joint actor).
    views: Option<&'a AgentViews>,
    /// Node views (none: the networks read the whole state).
    node_views: Option<&'a NodeViews>,
    critic: &'a N,
    programs: &'a [Vec<u8>],
    state: &'a [f32],
    nodes: usize,
    agents: usize,
    memo: RefCell<Vec<Option<f32>>>,
}

impl<'a, N: Forward> FloatOracle<'a, N> {
    pub fn new(
        actor: &'a N,
        critic: &'a N,
        programs: &'a [Vec<u8>],
        state: &'a [f32],
        nodes: usize,
        agents: usize,
    ) -> Self {
        FloatOracle {
            actor,
            views: None,
            node_views: None,
            critic,
            programs,
            state,
            nodes,
            agents,
            memo: RefCell::new(vec![None; nodes]),
        }
    }

    /// The oracle of a shared actor, run on each agent's view (`None`: a
    /// joint actor).
    pub fn with_views(mut self, views: Option<&'a AgentViews>) -> Self {
        self.views = views;
        self
    }

    /// The oracle of networks on node views (`None`: the whole state).
    pub fn with_node_views(mut self, views: Option<&'a NodeViews>) -> Self {
        self.node_views = views;
        self
    }

    fn input(&self, node: u16) -> Vec<f32> {
        NodeViews::input_row(self.node_views, self.state, usize::from(node), self.nodes)
    }
}

impl<N: Forward> Oracle for FloatOracle<'_, N> {
    type State = ();
    type Value = f32;

    fn constant(&self, c: f32) -> f32 {
        c
    }

    fn prop(&self, prop: u16, _: &()) -> f32 {
        self.programs
            .get(usize::from(prop))
            .map_or(-1.0, |p| dvg_runtime::vm::run(p, self.state))
    }

    fn value(&self, node: u16, _: &()) -> f32 {
        let k = usize::from(node);
        if let Some(Some(v)) = self.memo.borrow().get(k) {
            return *v;
        }
        let v = self
            .critic
            .run(&self.input(node))
            .first()
            .map_or(-1.0, |v| v.clamp(-1.0, 1.0));
        if let Some(slot) = self.memo.borrow_mut().get_mut(k) {
            *slot = Some(v);
        }
        v
    }

    fn actions(&self) -> u16 {
        (ACTIONS_PER_AGENT as u16).pow(self.agents as u32)
    }

    fn successor(&self, _: &(), _: u16) -> Option<()> {
        None
    }

    /// Learned Values: switch upon satisfaction (see
    /// [`Oracle::trigger_on_satisfaction`]).
    fn trigger_on_satisfaction(&self) -> bool {
        true
    }

    fn policy(&self, node: u16, _: &()) -> u16 {
        joint_argmax(
            &actor_logits(self.actor, self.views, &self.input(node)),
            self.agents,
        ) as u16
    }
}

/// The actor's logits at one joint input row `x` (the state, then any
/// one-hot), every agent's back to back: a shared actor (`views`) is run
/// once per agent on that agent's view.
fn actor_logits<N: Forward>(actor: &N, views: Option<&AgentViews>, x: &[f32]) -> Vec<f32> {
    let Some(v) = views else {
        return actor.run(x);
    };
    let mut row = vec![0.0f32; v.inputs(x.len().saturating_sub(v.dim()))];
    (0..v.agents())
        .flat_map(|i| {
            v.write(x, i, &mut row);
            actor.run(&row)
        })
        .collect()
}

/// Per-agent argmax of logits, as a joint index `Σ a_k · 9^k`.
fn joint_argmax(z: &[f32], agents: usize) -> usize {
    let mut joint = 0;
    for i in (0..agents).rev() {
        let chunk = &z[i * ACTIONS_PER_AGENT..][..ACTIONS_PER_AGENT];
        let best = (0..ACTIONS_PER_AGENT).fold(0, |b, k| if chunk[k] > chunk[b] { k } else { b });
        joint = joint * ACTIONS_PER_AGENT + best;
    }
    joint
}

/// The LCRL baseline in evaluation: its automaton, and the discount its
/// critic's choice of move weighs rewards by.
struct Automaton<'a> {
    product: &'a Product,
    gamma: f32,
}

impl Automaton<'_> {
    /// The state after reading the simulator state `sig` from `q`, the
    /// critic's choice among the enabled moves (no exploration); `None`
    /// when none is enabled (the automaton rejected the run).
    fn step(&self, task: &Task, critic: &Mlp, sig: &[f32], q: usize) -> Option<usize> {
        let aps: Vec<f32> = task
            .aps
            .iter()
            .map(|p| dvg_runtime::vm::run(p, sig))
            .collect();
        let moves = self.product.moves(q, &aps);
        let values: Vec<f32> = if moves.len() > 1 {
            moves
                .iter()
                .map(|m| {
                    let x = automaton_input(sig, self.product.states(), m.to);
                    critic.run(&x).first().map_or(-1.0, |v| v.clamp(-1.0, 1.0))
                })
                .collect()
        } else {
            vec![0.0; moves.len()]
        };
        lcrl::best(&moves, &values, self.gamma).map(|k| moves[k].to)
    }
}

/// An LCRL network's input: the state, then the automaton state's one-hot.
fn automaton_input(sig: &[f32], states: usize, q: usize) -> Vec<f32> {
    let mut x = sig.to_vec();
    x.extend((0..states).map(|k| f32::from(u8::from(k == q))));
    x
}

/// One evaluation episode: the propositions' values along the trace.
#[allow(clippy::too_many_arguments)]
fn episode(
    task: &Task,
    ck: &Checkpoint,
    blob: Option<&[u8]>,
    automaton: Option<&Automaton>,
    graph: &dvg_runtime::graph::Graph,
    programs: &[Vec<u8>],
    guard: Option<&Guard>,
    start: &EnvBatch,
    e: usize,
) -> (Vec<f32>, usize, bool, Path) {
    let n = task.agents;
    // The guard acts (until its Value is back up).
    let mut guarding = false;
    let horizon = task.env.eval_horizon();
    let mut path = Path::default();
    let mut b = start.single(e);
    let mut exec = Executive::new(graph);
    let mut runtime = blob.and_then(|b| dvg_runtime::Runtime::new(b).ok());
    // The float executive beside the blob, on the same signals.
    let mut shadow = Executive::new(graph);
    let mut sig = vec![0.0f32; task.dim];
    let mut trace = Vec::new();
    let mut actions = vec![4u8; n];
    // LCRL: the automaton state after reading the trace so far.
    let mut q = Some(Product::START);
    // PPO-LSTM: the trunk's state, `(h, c)`.
    let mut memory = ck
        .lstm
        .as_ref()
        .map(|l| (vec![0.0f32; l.hidden], vec![0.0f32; l.hidden]));
    for t in 0..=horizon {
        task.env.signals(&b, 0, &mut sig);
        trace.extend(task.aps.iter().map(|p| dvg_runtime::vm::run(p, &sig)));
        if let Some(a) = automaton {
            q = q.and_then(|q| a.step(task, &ck.critic, &sig, q));
        }
        path.positions.push(b.positions(0));
        path.others.push(b.others(0));
        if task.env.terminated(&b, 0) {
            path.nodes.push(None);
            path.crashed = task.env.crashed_agents(&b, 0);
            return (trace, t + 1, true, path);
        }
        if t == horizon {
            break;
        }
        let joint = match (ck.algo, runtime.as_mut()) {
            (_, Some(rt)) => {
                // The blob sees the state as a drone receives it: each
                // number in the radio's fixed point (mm, mm/s).
                let on_air: Vec<f32> = sig
                    .iter()
                    .map(|&v| dvg_frame::from_fixed(dvg_frame::to_fixed(v)))
                    .collect();
                let step = match rt.step(&on_air) {
                    Ok(s) => s,
                    Err(f) => f.safe,
                };
                let acts = step.agent_actions();
                path.nodes.push(step.node);
                let joint = step.node.map(|_| {
                    acts.iter()
                        .rev()
                        .fold(0usize, |j, &a| j * ACTIONS_PER_AGENT + usize::from(a))
                });
                if ck.algo == Algo::Vdppo {
                    let oracle =
                        FloatOracle::new(&ck.actor, &ck.critic, programs, &sig, ck.nodes, n)
                            .with_views(ck.actor_views.as_ref())
                            .with_node_views(ck.node_views.as_ref());
                    let d = shadow.step(graph, &oracle, &()).ok();
                    let float_node = d.and_then(|d| d.node);
                    let float_joint = d
                        .filter(|d| d.node.is_some())
                        .map(|d| usize::from(d.action));
                    path.compared += 1;
                    path.filtered += usize::from(step.filtered);
                    path.same_node += usize::from(float_node == step.node);
                    path.same_action += usize::from(float_joint == joint);
                }
                joint
            }
            (Algo::Vdppo, None) if guard.is_some_and(|g| g.acts(&sig, &mut guarding)) => {
                path.guarded += 1;
                path.filtered += 1;
                // The executive's node is held while the guard acts, as the
                // runtime's filter holds it.
                path.nodes.push(path.nodes.last().copied().flatten());
                guard.map(|g| g.action(&sig, n))
            }
            (Algo::Vdppo, None) => {
                path.guarded += usize::from(guard.is_some());
                let oracle = FloatOracle::new(&ck.actor, &ck.critic, programs, &sig, ck.nodes, n)
                    .with_views(ck.actor_views.as_ref())
                    .with_node_views(ck.node_views.as_ref());
                let d = exec.step(graph, &oracle, &()).ok();
                path.nodes.push(d.and_then(|d| d.node));
                match d {
                    Some(d) if d.node.is_some() => Some(usize::from(d.action)),
                    _ => None,
                }
            }
            (Algo::Ppo, None) => {
                path.nodes.push(None);
                let views = ck.actor_views.as_ref();
                Some(joint_argmax(&actor_logits(&ck.actor, views, &sig), n))
            }
            // Not a policy: `mppi::evaluate` runs the planner.
            (Algo::Mppi, None) => {
                path.nodes.push(None);
                None
            }
            (Algo::PpoLstm, None) => {
                path.nodes.push(None);
                match (&ck.lstm, memory.as_mut()) {
                    (Some(lstm), Some((h, c))) => {
                        let tape = lstm.forward(&sig, h, c, &[false], 1, 1);
                        (*h, *c) = tape.last_state();
                        Some(joint_argmax(&ck.actor.forward_row(&tape.h), n))
                    }
                    _ => None,
                }
            }
            (Algo::Lcrl, None) => {
                path.nodes.push(None);
                // A rejected run has nothing left to pursue: hover.
                q.zip(automaton).map(|(q, a)| {
                    let x = automaton_input(&sig, a.product.states(), q);
                    let views = ck.actor_views.as_ref();
                    joint_argmax(&actor_logits(&ck.actor, views, &x), n)
                })
            }
        };
        let mut j = joint.unwrap_or(0);
        for a in actions.iter_mut() {
            // Done (or a fault): hover.
            *a = if joint.is_some() {
                (j % ACTIONS_PER_AGENT) as u8
            } else {
                4
            };
            j /= ACTIONS_PER_AGENT;
        }
        task.env.step(&mut b, &actions, 1);
    }
    path.nodes.push(None);
    (trace, horizon + 1, false, path)
}

/// Evaluates a checkpoint on `episodes` initial conditions.
pub fn evaluate(
    spec: &Spec,
    dvg: &Dvg,
    ck: &Checkpoint,
    episodes: usize,
    seed: u64,
    threads: usize,
) -> Result<EvalReport, TrainError> {
    evaluate_with(spec, dvg, ck, None, None, episodes, seed, threads)
}

/// A guard trained on a spec of its own (the task's safety obligations
/// alone, say) flown as a safety filter over a float VDPPO policy: while
/// its Avoid node's Value is below `engage_below` the guard's policy acts,
/// until the Value is back at `release_at` (the runtime's
/// `SafetyFilter`'s band; the executive's node is held meanwhile). Why a
/// guard of its own: a task's policy trains its Avoid node among the
/// reach nodes, and on Delivery that Value came out below every margin on
/// nearly every step, while the safety obligations trained alone keep
/// most starts safe.
pub struct Guard<'a> {
    pub ck: &'a Checkpoint,
    /// The guard's Avoid node, in its own DVG.
    pub node: usize,
    pub engage_below: f32,
    pub release_at: f32,
}

impl Guard<'_> {
    /// Checks the guard against the policy it guards: a VDPPO checkpoint
    /// on the same state (dimension and agents' views), with the node in
    /// its one-hot and a band that releases at or above where it engages.
    pub fn check(&self, ck: &Checkpoint) -> Result<(), TrainError> {
        let bad = |m: String| Err(TrainError::Checkpoint(format!("the guard: {m}")));
        if self.ck.algo != Algo::Vdppo {
            return bad(format!(
                "it is a {} checkpoint; a guard is a VDPPO one (a Value and a policy per node)",
                self.ck.algo.name()
            ));
        }
        if self.ck.state_dim != ck.state_dim || self.ck.actor_views != ck.actor_views {
            return bad(format!(
                "it reads a state of {} numbers{}, the policy {}{}; train it on the same simulator and settings (`env` line, shared actor)",
                self.ck.state_dim,
                if self.ck.actor_views.is_some() { " with a shared actor" } else { "" },
                ck.state_dim,
                if ck.actor_views.is_some() { " with a shared actor" } else { "" },
            ));
        }
        if self.node >= self.ck.nodes {
            return bad(format!(
                "it has {} nodes, no node {}",
                self.ck.nodes, self.node
            ));
        }
        if !(self.engage_below.is_finite() && self.release_at.is_finite())
            || self.release_at < self.engage_below
        {
            return bad(format!(
                "its band engages below {} and releases at {}: both finite, release at or above engage",
                self.engage_below, self.release_at
            ));
        }
        Ok(())
    }

    /// The guard's input at `sig`: the state (or its node's view of it)
    /// and its node's one-hot.
    fn input(&self, sig: &[f32]) -> Vec<f32> {
        self.ck.input(sig, self.node)
    }

    /// Whether the guard acts at `sig`, given whether it acted the step
    /// before (`guarding`, updated): a Value that is not a number engages.
    fn acts(&self, sig: &[f32], guarding: &mut bool) -> bool {
        let v = self
            .ck
            .critic
            .run(&self.input(sig))
            .first()
            .map_or(-1.0, |v| v.clamp(-1.0, 1.0));
        let threshold = if *guarding {
            self.release_at
        } else {
            self.engage_below
        };
        *guarding = v.partial_cmp(&threshold).is_none_or(|o| o.is_lt());
        *guarding
    }

    /// The guard policy's joint action at `sig`.
    fn action(&self, sig: &[f32], agents: usize) -> usize {
        let logits = actor_logits(
            &self.ck.actor,
            self.ck.actor_views.as_ref(),
            &self.input(sig),
        );
        joint_argmax(&logits, agents)
    }
}

/// [`evaluate`] with `guard` flown as a safety filter over the float
/// policy (a VDPPO checkpoint).
pub fn evaluate_guarded(
    spec: &Spec,
    dvg: &Dvg,
    ck: &Checkpoint,
    guard: &Guard,
    episodes: usize,
    seed: u64,
    threads: usize,
) -> Result<EvalReport, TrainError> {
    if ck.algo != Algo::Vdppo {
        return Err(TrainError::Checkpoint(format!(
            "a guard filters a VDPPO policy, and this is {}",
            ck.algo.name()
        )));
    }
    guard.check(ck)?;
    evaluate_with(spec, dvg, ck, None, Some(guard), episodes, seed, threads)
}

/// Evaluates a checkpoint's int8 blob (quantised as `dvgc compile
/// --policy` does) through `dvg_runtime::Runtime`, as it flies: the
/// runtime reads the state in the radio's fixed point (`dvg_frame`'s mm
/// and mm/s), as a drone receives it from host-link; the float networks
/// beside it read the float state.
pub fn evaluate_int8(
    spec: &Spec,
    dvg: &Dvg,
    ck: &Checkpoint,
    episodes: usize,
    seed: u64,
    threads: usize,
) -> Result<EvalReport, TrainError> {
    let blob = int8_blob(spec, dvg, ck)?;
    evaluate_with(spec, dvg, ck, Some(&blob), None, episodes, seed, threads)
}

/// The checkpoint's int8 blob, as `dvgc compile --policy` writes it.
pub fn int8_blob(spec: &Spec, dvg: &Dvg, ck: &Checkpoint) -> Result<Vec<u8>, TrainError> {
    let policy = super::export(spec, dvg, ck)?;
    dvgc::blob::networks::network_blob(spec, dvg, &policy)
        .map_err(|e| TrainError::Checkpoint(e.to_string()))
}

/// Evaluates the checkpoint flying `blob` (its int8 blob, perhaps with a
/// safety filter added) through `dvg_runtime::Runtime`, as
/// [`evaluate_int8`] does.
pub fn evaluate_blob(
    spec: &Spec,
    dvg: &Dvg,
    ck: &Checkpoint,
    blob: &[u8],
    episodes: usize,
    seed: u64,
    threads: usize,
) -> Result<EvalReport, TrainError> {
    dvg_runtime::Runtime::new(blob)
        .map_err(|e| TrainError::Checkpoint(format!("the blob does not parse: {e:?}")))?;
    evaluate_with(spec, dvg, ck, Some(blob), None, episodes, seed, threads)
}

#[allow(clippy::too_many_arguments)]
fn evaluate_with(
    spec: &Spec,
    dvg: &Dvg,
    ck: &Checkpoint,
    blob: Option<&[u8]>,
    guard: Option<&Guard>,
    episodes: usize,
    seed: u64,
    threads: usize,
) -> Result<EvalReport, TrainError> {
    let task = Task::new(spec, dvg)?;
    let flat = dvg
        .lower()
        .ok_or_else(|| TrainError::Checkpoint("the DVG is too large for the runtime".into()))?;
    let layout = StateLayout::of(&spec.env.schema);
    let programs: Vec<Vec<u8>> = flat
        .props
        .iter()
        .map(|&f| formula_program(&dvg.arena, f, &spec.aps, &layout))
        .collect::<Result<_, _>>()
        .map_err(|e| TrainError::Proposition(e.to_string()))?;
    let bytes = flat.bytes();
    let graph = bytes
        .graph(flat.root, flat.props.len() as u16)
        .map_err(|e| TrainError::Checkpoint(format!("graph: {e:?}")))?;
    let product = match ck.algo {
        Algo::Lcrl => Some(Product::of(dvg)?),
        _ => None,
    };
    let gamma = ck
        .config
        .get("gamma")
        .and_then(serde_json::Value::as_f64)
        .ok_or_else(|| TrainError::Checkpoint("its settings name no `gamma`".into()))?
        as f32;
    let automaton = product.as_ref().map(|product| Automaton { product, gamma });
    let start = task.env.initial(episodes, seed);
    let results = par_episodes(episodes, threads, |e| {
        episode(
            &task,
            ck,
            blob,
            automaton.as_ref(),
            &graph,
            &programs,
            guard,
            &start,
            e,
        )
    });
    Ok(summarise(
        task_summary(&task, dvg, ck.algo, ck.env_steps, seed),
        results,
    ))
}

/// Double integrator: how many of the `episodes` evaluation starts drawn
/// from `seed` no command sequence brings through without a crash
/// ([`crate::ceiling::doomed`]), for [`EvalReport::doomed_starts`];
/// `None` for the other simulators. Kept out of the evaluation itself,
/// which training's validations run too.
pub fn doomed_starts(
    spec: &Spec,
    dvg: &Dvg,
    episodes: usize,
    seed: u64,
) -> Result<Option<usize>, TrainError> {
    let task = Task::new(spec, dvg)?;
    Ok(match task.env.initial(episodes, seed) {
        dvg_sim::env::EnvBatch::DoubleInt(b) => Some(crate::ceiling::doomed(&b, task.env.agents())),
        _ => None,
    })
}

/// `run(e)` for every episode `e` in `0..episodes`, in order, the
/// episodes split into contiguous runs over `threads` threads; a worker's
/// panic is raised again here.
pub fn par_episodes<T: Send>(
    episodes: usize,
    threads: usize,
    run: impl Fn(usize) -> T + Sync,
) -> Vec<T> {
    let per = episodes.div_ceil(threads.max(1)).max(1);
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..episodes)
            .step_by(per)
            .map(|a| {
                let run = &run;
                s.spawn(move || (a..(a + per).min(episodes)).map(run).collect::<Vec<_>>())
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| match h.join() {
                Ok(v) => v,
                Err(panic) => std::panic::resume_unwind(panic),
            })
            .collect()
    })
}

/// What [`summarise`] needs to know besides the episodes.
pub struct Summary<'a> {
    pub dvg: &'a Dvg,
    /// Declared propositions per trace step.
    pub aps: usize,
    pub algo: Algo,
    pub env_steps: u64,
    pub horizon: usize,
    pub seed: u64,
}

fn task_summary<'a>(
    task: &Task,
    dvg: &'a Dvg,
    algo: Algo,
    env_steps: u64,
    seed: u64,
) -> Summary<'a> {
    Summary {
        dvg,
        aps: task.aps.len(),
        algo,
        env_steps,
        horizon: task.env.eval_horizon(),
        seed,
    }
}

/// The report of finished episodes: each its trace (the declared
/// propositions' values, `aps` per step), its length, whether it
/// terminated, and its path. Robustness and satisfaction are the spec's
/// on the episode ([`on_episode`]: the trace as a lasso looping on its
/// last state, a recurrence met once it happened).
pub fn summarise(about: Summary, mut results: Vec<(Vec<f32>, usize, bool, Path)>) -> EvalReport {
    let dvg = about.dvg;
    let conjuncts = dvg.arena.conjuncts(dvg.formula);
    let m = about.aps;
    let mut robustness = Vec::with_capacity(results.len());
    let mut sat = vec![0usize; conjuncts.len()];
    for (trace, len, _, _) in &results {
        let ap = |t: usize, a: u32| f64::from(trace[t * m + a as usize]);
        robustness.push(on_episode(&dvg.arena, dvg.formula, *len, &ap));
        for (k, &c) in conjuncts.iter().enumerate() {
            if on_episode(&dvg.arena, c, *len, &ap) > 0.0 {
                sat[k] += 1;
            }
        }
    }
    let n = results.len().max(1) as f64;
    for (r, res) in robustness.iter().zip(results.iter_mut()) {
        res.3.robustness = *r;
    }
    let histogram = (0..20)
        .map(|k| {
            let lo = -1.0 + 0.1 * k as f64;
            let hi = lo + 0.1;
            let count = robustness
                .iter()
                .filter(|&&r| r >= lo && (r < hi || (k == 19 && r <= 1.0)))
                .count();
            Bin { lo, hi, count }
        })
        .collect();
    EvalReport {
        algo: about.algo,
        trained_env_steps: about.env_steps,
        episodes: results.len(),
        horizon: about.horizon,
        seed: about.seed,
        success_rate: robustness.iter().filter(|&&r| r > 0.0).count() as f64 / n,
        mean_robustness: robustness.iter().sum::<f64>() / n,
        terminated: results.iter().filter(|r| r.2).count(),
        mean_length: results.iter().map(|r| r.1 as f64).sum::<f64>() / n,
        conjuncts: conjuncts
            .iter()
            .zip(&sat)
            .map(|(&c, &s)| Conjunct {
                formula: dvg.arena.print(c),
                satisfaction_rate: s as f64 / n,
            })
            .collect(),
        histogram,
        crashes: crashes_by_node(dvg, &results),
        violations: violations_by_node(dvg, &results),
        doomed_starts: None,
        robustness,
        node_agreement: share(&results, |p| p.same_node),
        action_agreement: share(&results, |p| p.same_action),
        filter_share: share(&results, |p| p.filtered).or_else(|| guarded_share(&results)),
        paths: results.into_iter().map(|r| r.3).collect(),
    }
}

/// Crashed episodes grouped by the node that chose the last action before
/// the crash (the path's node entry of the step before the terminating
/// state; the terminating state's own entry is `None`).
fn crashes_by_node(dvg: &Dvg, results: &[(Vec<f32>, usize, bool, Path)]) -> Vec<Crashes> {
    let events = results
        .iter()
        .filter(|r| r.2)
        .map(|(trace, len, _, path)| (trace, path, len.saturating_sub(1)));
    group_by_node(dvg, events, true)
}

/// For each safety conjunct `G p` of the spec (`p` propositional), the
/// episodes whose trace has a state where `p` fails (its robustness at
/// that state alone not above 0, the satisfaction test's sign), grouped
/// by the node acting before the first such state.
fn violations_by_node(dvg: &Dvg, results: &[(Vec<f32>, usize, bool, Path)]) -> Vec<Violations> {
    let arena = &dvg.arena;
    let m = arena.ap_names().len();
    arena
        .conjuncts(dvg.formula)
        .into_iter()
        .filter_map(|c| match arena.node(c) {
            Node::Always(p) if arena.is_pp(*p) => Some((c, *p)),
            _ => None,
        })
        .map(|(c, p)| {
            let events: Vec<_> = results
                .iter()
                .filter_map(|(trace, len, _, path)| {
                    let fails = |t: usize| {
                        let state = |_: usize, a: u32| f64::from(trace[t * m + a as usize]);
                        on_episode(arena, p, 1, &state) <= 0.0
                    };
                    (0..*len).find(|&t| fails(t)).map(|t| (trace, path, t))
                })
                .collect();
            Violations {
                conjunct: arena.print(c),
                episodes: events.len(),
                by_node: group_by_node(dvg, events.into_iter(), false),
            }
        })
        .collect()
}

/// Events (an episode's trace, its path and the step of the event)
/// grouped by the node that chose the action before the event's state,
/// most first, with the propositions true in those states and, when the
/// events are the episodes' ends (`crashes`), the agents that ended them.
fn group_by_node<'r>(
    dvg: &Dvg,
    events: impl Iterator<Item = (&'r Vec<f32>, &'r Path, usize)>,
    crashes: bool,
) -> Vec<Crashes> {
    let names = dvg.arena.ap_names();
    type Group = (Option<u16>, Vec<usize>, Vec<usize>, BTreeMap<usize, usize>);
    let mut by_node: Vec<Group> = Vec::new();
    for (trace, path, step) in events {
        let node = step
            .checked_sub(1)
            .and_then(|t| path.nodes.get(t).copied().flatten());
        let at = |a: usize| trace.get(step * names.len() + a).is_some_and(|&v| v > 0.0);
        let i = match by_node.iter().position(|g| g.0 == node) {
            Some(i) => i,
            None => {
                by_node.push((node, Vec::new(), vec![0; names.len()], BTreeMap::new()));
                by_node.len() - 1
            }
        };
        if crashes {
            for &agent in &path.crashed {
                *by_node[i].3.entry(agent).or_insert(0) += 1;
            }
        }
        by_node[i].1.push(step);
        for (a, held) in by_node[i].2.iter_mut().enumerate() {
            *held += usize::from(at(a));
        }
    }
    let mut out: Vec<Crashes> = by_node
        .into_iter()
        .map(|(node, mut steps, held, agents)| {
            steps.sort_unstable();
            Crashes {
                node,
                formula: node
                    .and_then(|n| dvg.nodes.get(usize::from(n)))
                    .map(|n| dvg.arena.print(n.formula)),
                count: steps.len(),
                median_step: steps[steps.len() / 2],
                true_at_crash: names
                    .iter()
                    .zip(held)
                    .filter(|(_, k)| *k > 0)
                    .map(|(name, k)| (name.clone(), k))
                    .collect(),
                agents_out: agents.into_iter().collect(),
            }
        })
        .collect();
    out.sort_by(|a, b| b.count.cmp(&a.count).then(a.node.cmp(&b.node)));
    out
}

/// Over all episodes, `count`'s steps out of the compared ones (`None`
/// when nothing was compared: float or PPO evaluations).
fn share(results: &[(Vec<f32>, usize, bool, Path)], count: impl Fn(&Path) -> usize) -> Option<f64> {
    let compared: usize = results.iter().map(|r| r.3.compared).sum();
    (compared > 0)
        .then(|| results.iter().map(|r| count(&r.3)).sum::<usize>() as f64 / compared as f64)
}

/// Over all episodes, the share of a float [`Guard`]'s steps it acted on
/// (`None` without a guard).
fn guarded_share(results: &[(Vec<f32>, usize, bool, Path)]) -> Option<f64> {
    let guarded: usize = results.iter().map(|r| r.3.guarded).sum();
    (guarded > 0)
        .then(|| results.iter().map(|r| r.3.filtered).sum::<usize>() as f64 / guarded as f64)
}

/// One node's critic over the arena at rest (every agent at the same
/// point, velocity 0), on a `res × res` grid of cell centres, row 0 at
/// the top (y = +5).
#[derive(Clone, Debug)]
pub struct ValueMap {
    pub node: usize,
    pub label: String,
    pub res: usize,
    pub values: Vec<f32>,
}

/// The critic's Value maps of every node of a VDPPO checkpoint.
pub fn value_maps(
    spec: &Spec,
    dvg: &Dvg,
    ck: &Checkpoint,
    res: usize,
) -> Result<Vec<ValueMap>, TrainError> {
    if ck.algo != Algo::Vdppo {
        return Err(TrainError::Checkpoint(
            "Value maps need a VDPPO checkpoint (one Value per node)".into(),
        ));
    }
    let task = Task::new(spec, dvg)?;
    let env = &task.env;
    if !matches!(env, dvg_sim::env::Env::DoubleInt(_)) {
        return Err(TrainError::Checkpoint(
            "Value maps are drawn for double_int tasks (every agent at one point of the arena)"
                .into(),
        ));
    }
    let a = dvg_sim::double_int::ARENA;
    let cell = 2.0 * a / res as f32;
    let mut states = vec![0.0f32; res * res * task.dim];
    for k in 0..res * res {
        let (x, y) = (
            -a + cell * ((k % res) as f32 + 0.5),
            a - cell * ((k / res) as f32 + 0.5),
        );
        let n = env.agents();
        let b = EnvBatch::DoubleInt(dvg_sim::double_int::Batch {
            envs: 1,
            px: vec![x; n],
            py: vec![y; n],
            vx: vec![0.0; n],
            vy: vec![0.0; n],
        });
        env.signals(&b, 0, &mut states[k * task.dim..][..task.dim]);
    }
    let mut out = Vec::with_capacity(dvg.nodes.len());
    for (node, n) in dvg.nodes.iter().enumerate() {
        let x: Vec<f32> = states
            .chunks_exact(task.dim)
            .flat_map(|sig| ck.input(sig, node))
            .collect();
        let values = ck
            .critic
            .forward(&x, res * res)
            .output()
            .iter()
            .map(|v| v.clamp(-1.0, 1.0))
            .collect();
        out.push(ValueMap {
            node,
            label: {
                let f = dvg.arena.print(n.formula);
                let short: String = f.chars().take(44).collect();
                let more = if short.len() < f.len() { "…" } else { "" };
                format!("n{node} {short}{more}")
            },
            res,
            values,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Three episodes by hand on `F b & G !o & G !oob`: the first touches
    /// `o` at step 2 without ending (node 0 acted before it), the second
    /// ends out of bounds at step 2 (node 1 acted, agent 0 out), the third
    /// is clean. The crash list has only the second, with its agent; the
    /// violations name each
    /// safety conjunct with its one episode, its node, its step and what
    /// held there; `F b` is no safety conjunct.
    #[test]
    fn violations_group_first_failures_by_the_node_acting() {
        let text = "env double_int { agents = 1, targets = 1 }\n\
                    ap o = obstacles\nap b = target0\nap oob = oob\n\
                    spec F b & G !o & G !oob\n";
        let (_, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("v.tl", text)).unwrap();
        let names = dvg.arena.ap_names().to_vec();
        let m = names.len();
        let idx = |n: &str| names.iter().position(|x| x == n).unwrap();
        // One trace: per step the propositions that hold (+1), the others −1.
        let trace = |steps: &[&[&str]]| -> Vec<f32> {
            let mut t = vec![-1.0; steps.len() * m];
            for (k, held) in steps.iter().enumerate() {
                for h in *held {
                    t[k * m + idx(h)] = 1.0;
                }
            }
            t
        };
        let path = |nodes: &[Option<u16>]| Path {
            nodes: nodes.to_vec(),
            ..Path::default()
        };
        let results = vec![
            (
                trace(&[&[], &[], &["o", "b"], &[]]),
                4,
                false,
                path(&[Some(0), Some(0), Some(1), None]),
            ),
            (
                trace(&[&[], &[], &["oob"]]),
                3,
                true,
                Path {
                    crashed: vec![0],
                    ..path(&[Some(1), Some(1), None])
                },
            ),
            (trace(&[&[] as &[&str]; 5]), 5, false, path(&[Some(0); 5])),
        ];
        let about = Summary {
            dvg: &dvg,
            aps: m,
            algo: Algo::Vdppo,
            env_steps: 0,
            horizon: 5,
            seed: 0,
        };
        let r = summarise(about, results);
        assert_eq!(r.crashes.len(), 1);
        assert_eq!(
            (
                r.crashes[0].node,
                r.crashes[0].count,
                r.crashes[0].median_step
            ),
            (Some(1), 1, 2)
        );
        assert_eq!(r.crashes[0].agents_out, [(0, 1)], "agent 0 ended it");
        let by_conjunct: Vec<(String, usize)> = r
            .violations
            .iter()
            .map(|v| (v.conjunct.clone(), v.episodes))
            .collect();
        let mut want = vec![("G !o".to_string(), 1), ("G !oob".to_string(), 1)];
        let mut got = by_conjunct.clone();
        got.sort();
        want.sort();
        assert_eq!(got, want, "{by_conjunct:?}");
        let of = |c: &str| r.violations.iter().find(|v| v.conjunct == c).unwrap();
        let o = &of("G !o").by_node;
        assert_eq!(o.len(), 1);
        assert_eq!((o[0].node, o[0].count, o[0].median_step), (Some(0), 1, 2));
        // What held there, in the propositions' declared order.
        let held: Vec<(String, usize)> = names
            .iter()
            .filter(|n| *n == "o" || *n == "b")
            .map(|n| (n.clone(), 1))
            .collect();
        assert_eq!(held.len(), 2);
        assert_eq!(o[0].true_at_crash, held);
        let oob = &of("G !oob").by_node;
        assert_eq!(
            (oob[0].node, oob[0].count, oob[0].median_step),
            (Some(1), 1, 2)
        );
        assert_eq!(oob[0].true_at_crash, [("oob".to_string(), 1)]);
        assert!(oob[0].agents_out.is_empty(), "violations name no agent");
    }
}
