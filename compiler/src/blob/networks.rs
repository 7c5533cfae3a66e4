//! Writes blobs of continuous tasks: proposition programs, and quantised actor
//! and critic networks (state ⊕ one-hot of the node → per-agent logits /
//! Value): trained ones (`dvg-train` exports them), or seeded random
//! ones (`--init random --seed S`) that exercise the pipeline without
//! training.

use dvg_runtime::actions::ActionSet;
use dvg_runtime::blob::{OracleSection, Payload};
use dvg_runtime::mlp::Activation;
use dvg_runtime::networks::{NetBytes, NetTables};

use super::node_views::NodeViews;
use super::props::{formula_program, StateLayout};
use super::views::{owned_tokens, AgentViews};
use super::{spec_hash, BlobWriteError};
use crate::dvg::Dvg;
use crate::quant::{quantize, FloatMlp, QuantMlp, SplitMix64};
use crate::spec::{EnvKind, Spec};

/// What a continuous task's actions command (the 3 × 3 lattice of
/// velocity commands, as the simulators).
const ACTIONS: ActionSet = dvg_sim::double_int::ACTION_SET;
/// Hidden layers of the authors' networks.
pub const HIDDEN: [usize; 2] = [128, 128];

/// Agents of a continuous environment (`None` for grids).
pub fn agents(env: &EnvKind) -> Option<u8> {
    match env {
        EnvKind::Grid(_) => None,
        EnvKind::DoubleInt { agents, .. } => Some(*agents as u8),
        EnvKind::Herding { .. } => Some(dvg_sim::herding::HERDERS as u8),
        EnvKind::Delivery { .. } => Some(dvg_sim::delivery::AGENTS as u8),
    }
}

/// A network's layers in the blob's encoding (`dvg_runtime::mlp::QLayer::encode`).
pub fn layer_bytes(q: &QuantMlp) -> Vec<u8> {
    let mut out = Vec::new();
    for l in q.layers() {
        l.encode(|b| out.extend_from_slice(b));
    }
    out
}

/// The actor, critic and their quantisation for a task.
pub struct NetPolicy {
    pub actor: FloatMlp,
    pub critic: FloatMlp,
    pub actor_q: QuantMlp,
    pub critic_q: QuantMlp,
    pub layout: StateLayout,
    /// A shared actor's agent views (the actor is then one agent's
    /// network; `super::views`); none: a joint actor.
    pub views: Option<AgentViews>,
    /// Node views (each node's networks read its own selection of the
    /// state, `super::node_views`); none: the whole state.
    pub node_views: Option<NodeViews>,
}

/// Random networks for a spec (2 × 128 tanh), calibrated on random states
/// in ±5 (the arena) with random node one-hots. Where the whole state and
/// the one-hot are too wide for the runtime, the networks read node views
/// and their landmark code over that arena (`super::node_views`) if the
/// spec has them.
pub fn random_policy(spec: &Spec, dvg: &Dvg, seed: u64) -> Result<NetPolicy, BlobWriteError> {
    random_networks(spec, dvg, seed, false)
}

/// [`random_policy`], with `shared_actor` a team's shared actor (one
/// agent's network on each agent's view, `super::views`).
pub fn random_networks(
    spec: &Spec,
    dvg: &Dvg,
    seed: u64,
    shared_actor: bool,
) -> Result<NetPolicy, BlobWriteError> {
    let agents = agents(&spec.env.kind).ok_or(BlobWriteError::NotContinuous)?;
    let layout = StateLayout::of(&spec.env.schema);
    let nodes = dvg.nodes.len();
    let mut inputs = layout.dim + nodes;
    let mut node_views = None;
    if inputs > dvg_runtime::networks::MAX_WIDTH {
        let too_wide = BlobWriteError::InputTooWide {
            state: layout.dim,
            nodes,
        };
        let views = match shared_actor {
            true => return Err(too_wide),
            // Every number scaled as a position in the calibration's ±5
            // arena: one scale for all keeps every slot's scales alike and
            // places the landmark grid over that arena.
            false => NodeViews::of(spec, dvg, &layout, &vec![1.0 / 5.0; layout.dim])
                .map_err(|_| too_wide)?,
        };
        inputs = views.width() + nodes;
        if inputs > dvg_runtime::networks::MAX_WIDTH {
            return Err(BlobWriteError::TooWide(inputs));
        }
        node_views = Some(views);
    }
    let views = match shared_actor {
        true => Some(
            AgentViews::of(
                &layout,
                usize::from(agents),
                &[],
                owned_tokens(&spec.env.kind),
            )
            .map_err(|e| BlobWriteError::Encode(e.to_string()))?,
        ),
        false => None,
    };
    let (actor_inputs, outputs) = match &views {
        Some(v) => (v.inputs(nodes), usize::from(ACTIONS.count())),
        None => (inputs, usize::from(agents) * usize::from(ACTIONS.count())),
    };
    let actor = FloatMlp::random(
        &[actor_inputs, HIDDEN[0], HIDDEN[1], outputs],
        Activation::Tanh,
        1.0,
        seed,
    );
    let critic = FloatMlp::random(
        &[inputs, HIDDEN[0], HIDDEN[1], 1],
        Activation::Tanh,
        1.0,
        seed ^ 0x5EED,
    );
    let mut rng = SplitMix64(seed ^ 0xCA11);
    let state_inputs = inputs - nodes;
    let calibration: Vec<Vec<f32>> = (0..512)
        .map(|_| {
            let node = (rng.next_u64() % nodes as u64) as usize;
            (0..inputs)
                .map(|k| {
                    if k < state_inputs {
                        rng.symmetric() * 5.0
                    } else {
                        f32::from(u8::from(k - state_inputs == node))
                    }
                })
                .collect()
        })
        .collect();
    let policy = trained_policy(spec, actor, critic, views, &calibration)?;
    match node_views {
        Some(v) => policy.with_node_views(v),
        None => Ok(policy),
    }
}

/// Trained float networks (inputs: the state vector, then the node's
/// one-hot; a shared actor's, each agent's view of them and the agent's
/// one-hot, `views`) quantised with calibration inputs (joint rows: the
/// shared actor is calibrated on every agent's view of them). Networks
/// on node views: [`NetPolicy::with_node_views`].
pub fn trained_policy(
    spec: &Spec,
    actor: FloatMlp,
    critic: FloatMlp,
    views: Option<AgentViews>,
    calibration: &[Vec<f32>],
) -> Result<NetPolicy, BlobWriteError> {
    let layout = StateLayout::of(&spec.env.schema);
    let inputs = actor.layers.first().map_or(0, |l| l.inputs);
    if inputs > dvg_runtime::networks::MAX_WIDTH {
        return Err(BlobWriteError::InputTooWide {
            state: layout.dim,
            nodes: inputs.saturating_sub(layout.dim),
        });
    }
    let actor_q = match &views {
        Some(v) => {
            let viewed: Vec<Vec<f32>> = calibration
                .iter()
                .flat_map(|x| {
                    v.expand(x, 1)
                        .chunks_exact(inputs.max(1))
                        .map(<[f32]>::to_vec)
                        .collect::<Vec<_>>()
                })
                .collect();
            quantize(&actor, &viewed)
        }
        None => quantize(&actor, calibration),
    };
    let critic_q = quantize(&critic, calibration);
    Ok(NetPolicy {
        actor,
        critic,
        actor_q,
        critic_q,
        layout,
        views,
        node_views: None,
    })
}

impl NetPolicy {
    /// The policy's networks read `views` (their calibration rows were
    /// already each node's view, then its one-hot).
    pub fn with_node_views(mut self, views: NodeViews) -> Result<Self, BlobWriteError> {
        if self.views.is_some() {
            return Err(BlobWriteError::Encode(
                "node views with a shared actor: the runtime runs one or the other".into(),
            ));
        }
        let want = views.width() + views.nodes();
        let got = [&self.actor, &self.critic].map(|n| n.layers.first().map_or(0, |l| l.inputs));
        if got != [want, want] {
            return Err(BlobWriteError::Encode(format!(
                "the networks read {} and {} inputs, the node views {want} (view and one-hot)",
                got[0], got[1]
            )));
        }
        self.node_views = Some(views);
        Ok(self)
    }
}

/// Checks a network against what the runtime runs: at most
/// `MAX_LAYERS` layers, each at most `MAX_WIDTH` wide.
fn check_shape(q: &QuantMlp) -> Result<(), BlobWriteError> {
    use dvg_runtime::networks::{MAX_LAYERS, MAX_WIDTH};
    if q.layers.len() > MAX_LAYERS {
        return Err(BlobWriteError::TooManyLayers(q.layers.len()));
    }
    match q
        .layers
        .iter()
        .map(|l| usize::from(l.inputs.max(l.outputs)))
        .find(|&w| w > MAX_WIDTH)
    {
        Some(w) => Err(BlobWriteError::TooWide(w)),
        None => Ok(()),
    }
}

/// The blob of a continuous task with the given networks.
pub fn network_blob(spec: &Spec, dvg: &Dvg, policy: &NetPolicy) -> Result<Vec<u8>, BlobWriteError> {
    let agents = agents(&spec.env.kind).ok_or(BlobWriteError::NotContinuous)?;
    if usize::from(agents) > dvg_runtime::MAX_AGENTS {
        return Err(BlobWriteError::TooManyAgents(agents));
    }
    let joint = u32::from(ACTIONS.count()).pow(u32::from(agents));
    if joint > u32::from(u16::MAX) {
        return Err(BlobWriteError::TooManyActions(joint));
    }
    for q in [&policy.actor_q, &policy.critic_q] {
        check_shape(q)?;
    }
    let flat = dvg.lower().ok_or(BlobWriteError::DvgTooLarge)?;
    let graph_bytes = flat.bytes();
    let mut programs = Vec::new();
    let mut ends = Vec::new();
    for &f in &flat.props {
        let code = formula_program(&dvg.arena, f, &spec.aps, &policy.layout)
            .map_err(|e| BlobWriteError::Proposition(e.to_string()))?;
        programs.extend_from_slice(&code);
        ends.extend_from_slice(&(programs.len() as u32).to_le_bytes());
    }
    fn net<'b>(q: &QuantMlp, bytes: &'b [u8]) -> NetBytes<'b> {
        NetBytes {
            input_scale: q.input_scale,
            output_scale: q.layers.last().map_or(1.0, |l| l.out_scale),
            layers: bytes,
        }
    }
    let (actor_bytes, critic_bytes) = (layer_bytes(&policy.actor_q), layer_bytes(&policy.critic_q));
    let views = policy
        .views
        .as_ref()
        .map_or_else(Vec::new, |v| super::le16(v.index().iter().copied()));
    let node_views = policy
        .node_views
        .as_ref()
        .map_or_else(Vec::new, |v| super::le16(v.index().iter().copied()));
    let landmarks: Vec<u8> = policy.node_views.as_ref().map_or_else(Vec::new, |v| {
        v.landmarks()
            .iter()
            .flat_map(|l| {
                let [x, y] = l.centre;
                dvg_runtime::networks::landmark_entry(l.at, [x, y, l.radius])
            })
            .collect()
    });
    let payload = Payload {
        spec_hash: spec_hash(&spec.source.text),
        env: &spec.env.name,
        state_dim: policy.layout.dim as u16,
        agents,
        actions: ACTIONS,
        safe_action: ACTIONS.stay(),
        safety: None,
        dvg: super::dvg_section(&flat, &graph_bytes),
        oracle: OracleSection::Networks(NetTables {
            programs: &programs,
            program_ends: &ends,
            actor: net(&policy.actor_q, &actor_bytes),
            critic: net(&policy.critic_q, &critic_bytes),
            agent_views: &views,
            node_views: &node_views,
            landmarks: &landmarks,
        }),
    };
    super::encode(&payload)
}
