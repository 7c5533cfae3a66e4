//! The network oracle of continuous tasks and the format of its blob
//! section: propositions by the stack VM on the state vector, node Values
//! by the quantised critic and node policies by the quantised actor (int8
//! weights, int16 activations: [`crate::mlp`]), both fed the state and a
//! one-hot of the node. A team's actor is either joint (every agent's
//! logits from one run) or shared: one agent's network, run once per agent
//! on that agent's view of the state (the state's numbers re-indexed by
//! the section's `agent_views`, so the agent reads itself as agent 0),
//! the node's one-hot and the agent's one-hot. With node views (the
//! section's `node_views`, written by `dvgc::blob::node_views`) a joint
//! actor and the critic read, in place of the whole state, the node's own
//! selection of it — the signals of its goal and the next, so the input
//! does not grow with a chain's length; after the view come the section's
//! `landmarks`, each an agent's distance to a fixed point of the arena (a
//! code of where the agent is, which a view that keeps only two targets'
//! distances otherwise lacks: docs/design.md, "Node views for long
//! chains"). [`Networks::parse`] validates the section once; layers are
//! read by [`QLayer::decode`].

use heapless::Vec;
use serde::{Deserialize, Serialize};

use crate::actions::ActionSet;
use crate::executive::Oracle;
use crate::le;
use crate::mlp::{forward_logits, Activation, QLayer, CODE_MAX};
use crate::vm;

/// Most layers per network.
pub const MAX_LAYERS: usize = 4;
/// Widest layer (and widest network input).
pub const MAX_WIDTH: usize = 256;

/// Proposition programs and the two networks of a continuous task, as the
/// blob stores them. Both networks read the state followed by a one-hot
/// of the node.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NetTables<'a> {
    /// Programs (see [`crate::vm`]) back to back.
    pub programs: &'a [u8],
    /// `u32` end offset of each proposition's program in `programs`.
    pub program_ends: &'a [u8],
    #[serde(borrow)]
    pub actor: NetBytes<'a>,
    #[serde(borrow)]
    pub critic: NetBytes<'a>,
    /// A shared actor's views: `agents × state_dim` `u16` state indices,
    /// agent `i`'s number `j` read from the state's number
    /// `agent_views[i·state_dim + j]`. Empty: a joint actor.
    pub agent_views: &'a [u8],
    /// Node views: `nodes × width` `u16` state indices, node `n`'s input
    /// number `j` read from the state's number `node_views[n·width + j]`
    /// ([`PAD`]: 0). Empty: every node reads the whole state. Not with
    /// agent views.
    pub node_views: &'a [u8],
    /// With node views, the landmark code read after each node's view:
    /// entries of [`LANDMARK_BYTES`], a `u16` state index `i` and three
    /// `f32` (`cx`, `cy`, `r`); the input is the distance from the point
    /// (state `i`, state `i + 1`) to (`cx`, `cy`) less `r` (negative
    /// inside that circle). Empty: no code.
    pub landmarks: &'a [u8],
}

/// Bytes of one landmark entry: `u16` index, `f32` x, y and radius.
pub const LANDMARK_BYTES: usize = 14;

/// A node view's padding index: the input reads 0.
pub const PAD: u16 = u16::MAX;

/// One quantised network as the blob stores it: input quantisation
/// (symmetric int16 codes `round(x / input_scale)`), output scale, and its
/// layers back to back in [`QLayer::encode`]'s encoding.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NetBytes<'a> {
    pub input_scale: f32,
    /// Real value of one step of the last layer's int32 output.
    pub output_scale: f32,
    pub layers: &'a [u8],
}

/// Why a networks section was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NetworkError {
    /// An input or output scale is not a finite positive number.
    Scales,
    /// The layers do not decode, do not chain from the inputs to the
    /// outputs, are too many or too wide, or the last is not linear.
    Layers,
    /// `actions^agents` does not fit the executive's 16-bit action index.
    JointActions,
    /// The program offsets do not match the propositions.
    ProgramEnds,
    /// The agent views are not `agents × state_dim` indices into the
    /// state.
    AgentViews,
    /// The node views are not `nodes × width` indices into the state (or
    /// padding), or come with agent views.
    NodeViews,
    /// The landmarks are not whole entries, come without node views, read
    /// a position past the state or have a centre or radius that is not
    /// finite.
    Landmarks,
    /// A proposition program does not check.
    Programs,
}

/// A network's layers, decoded once from the blob (borrowing its tables).
#[derive(Clone, Debug)]
pub struct Net<'a> {
    pub bytes: NetBytes<'a>,
    layers: Vec<QLayer<'a>, MAX_LAYERS>,
}

impl<'a> Net<'a> {
    /// Decodes and checks the layers: widths chain from `inputs` to
    /// `outputs`, every table has its size, the last layer is linear.
    pub fn parse(bytes: NetBytes<'a>, inputs: usize, outputs: usize) -> Result<Self, NetworkError> {
        if !(bytes.input_scale.is_finite()
            && bytes.input_scale > 0.0
            && bytes.output_scale.is_finite())
        {
            return Err(NetworkError::Scales);
        }
        let bad = NetworkError::Layers;
        let mut layers = Vec::new();
        let mut rest = bytes.layers;
        let mut width = inputs;
        while !rest.is_empty() {
            let layer = QLayer::decode(&mut rest, layers.len()).map_err(|_| bad)?;
            let (ni, no) = (usize::from(layer.inputs), usize::from(layer.outputs));
            if ni != width || ni > MAX_WIDTH || no > MAX_WIDTH {
                return Err(bad);
            }
            layers.push(layer).map_err(|_| bad)?;
            width = no;
        }
        match layers.last() {
            Some(last) if width == outputs && last.activation == Activation::Linear => {}
            _ => return Err(bad),
        }
        Ok(Net { bytes, layers })
    }

    pub fn layers(&self) -> &[QLayer<'a>] {
        &self.layers
    }

    /// Runs the network on `n` inputs, input `k` being `input(k)`.
    fn run_on(
        &self,
        n: usize,
        out: &mut [i32; MAX_WIDTH],
        input_at: impl Fn(usize) -> f32,
    ) -> Option<usize> {
        let mut input = [0i16; MAX_WIDTH];
        let slots = input.get_mut(..n)?;
        let s = self.bytes.input_scale;
        let max = CODE_MAX as f32;
        for (k, q) in slots.iter_mut().enumerate() {
            let x = input_at(k);
            // NaN never reaches here (the runtime faults on it first); a
            // NaN would cast to 0.
            *q = libm::roundf(x / s).clamp(-max, max) as i16;
        }
        let mut scratch = [[0i16; MAX_WIDTH]; 2];
        let got = forward_logits(&self.layers, input.get(..n)?, &mut scratch, out).ok()?;
        Some(got.len())
    }
}

/// A validated networks section: the tables, and actor and critic decoded.
#[derive(Clone, Debug)]
pub struct Networks<'a> {
    pub tables: NetTables<'a>,
    pub actor: Net<'a>,
    pub critic: Net<'a>,
    /// Numbers of a node's view (0: no node views, the whole state).
    pub view_width: usize,
    /// Landmark distances after the view (0 without node views).
    pub landmarks: usize,
}

impl<'a> Networks<'a> {
    /// Checks the section against the task's shape: the actor maps
    /// `state_dim + nodes` inputs to `agents × actions` logits, the critic
    /// to one Value, and every proposition has a program that checks.
    pub fn parse(
        tables: NetTables<'a>,
        state_dim: u16,
        nodes: usize,
        props: u16,
        agents: u8,
        actions: ActionSet,
    ) -> Result<Self, NetworkError> {
        let joint = u32::from(actions.count()).checked_pow(u32::from(agents));
        if joint.is_none_or(|j| j > u32::from(u16::MAX)) {
            return Err(NetworkError::JointActions);
        }
        let dim = usize::from(state_dim);
        let view_width = node_view_width(&tables, dim, nodes)?;
        let landmarks = landmark_count(&tables, dim, view_width)?;
        let inputs = state_inputs(view_width, landmarks, dim).saturating_add(nodes);
        let actor = if tables.agent_views.is_empty() {
            let per_agent = usize::from(agents).saturating_mul(usize::from(actions.count()));
            Net::parse(tables.actor, inputs, per_agent)?
        } else {
            let entries = usize::from(agents).saturating_mul(dim);
            let well_formed = agents >= 2
                && tables.agent_views.len() == entries.saturating_mul(2)
                && (0..entries).all(|k| {
                    le::u16_le(tables.agent_views, k.saturating_mul(2))
                        .is_some_and(|i| usize::from(i) < dim)
                });
            if !well_formed {
                return Err(NetworkError::AgentViews);
            }
            let shared_inputs = inputs.saturating_add(usize::from(agents));
            Net::parse(tables.actor, shared_inputs, usize::from(actions.count()))?
        };
        let critic = Net::parse(tables.critic, inputs, 1)?;
        let props = usize::from(props);
        if tables.program_ends.len() != props.saturating_mul(4) {
            return Err(NetworkError::ProgramEnds);
        }
        let mut start = 0usize;
        for k in 0..props {
            let end = le::u32_le(tables.program_ends, k.saturating_mul(4))
                .ok_or(NetworkError::ProgramEnds)? as usize;
            let program = tables
                .programs
                .get(start..end)
                .ok_or(NetworkError::Programs)?;
            vm::check(program, usize::from(state_dim)).map_err(|_| NetworkError::Programs)?;
            start = end;
        }
        if start != tables.programs.len() {
            return Err(NetworkError::Programs);
        }
        Ok(Networks {
            tables,
            actor,
            critic,
            view_width,
            landmarks,
        })
    }
}

/// The numbers a joint network reads before the one-hot: a node view's
/// `view_width` and its `landmarks`, or (0: no node views) the whole
/// state's `dim`.
fn state_inputs(view_width: usize, landmarks: usize, dim: usize) -> usize {
    match view_width {
        0 => dim,
        w => w.saturating_add(landmarks),
    }
}

/// The number of the section's landmark entries, checked: whole entries,
/// only with node views, each position's two numbers inside the state and
/// a finite centre.
fn landmark_count(
    tables: &NetTables,
    dim: usize,
    view_width: usize,
) -> Result<usize, NetworkError> {
    let bytes = tables.landmarks;
    if bytes.is_empty() {
        return Ok(0);
    }
    let count = bytes.len() / LANDMARK_BYTES;
    let well_formed = view_width > 0
        && count.saturating_mul(LANDMARK_BYTES) == bytes.len()
        && count <= MAX_WIDTH
        && (0..count).all(|k| {
            landmark(bytes, k).is_some_and(|(i, c)| {
                usize::from(i) < dim.saturating_sub(1) && c.iter().all(|v| v.is_finite())
            })
        });
    if well_formed {
        Ok(count)
    } else {
        Err(NetworkError::Landmarks)
    }
}

/// One landmark entry as the blob stores it (what [`landmark`] reads):
/// the state index of its position's x, then its centre's x, y and
/// radius, little-endian.
pub fn landmark_entry(at: u16, centre_radius: [f32; 3]) -> [u8; LANDMARK_BYTES] {
    let mut out = [0u8; LANDMARK_BYTES];
    let bytes = at
        .to_le_bytes()
        .into_iter()
        .chain(centre_radius.into_iter().flat_map(f32::to_le_bytes));
    for (o, b) in out.iter_mut().zip(bytes) {
        *o = b;
    }
    out
}

/// Landmark entry `k`: the state index of its position's x, and its
/// centre's x, y and radius.
fn landmark(bytes: &[u8], k: usize) -> Option<(u16, [f32; 3])> {
    let at = k.checked_mul(LANDMARK_BYTES)?;
    let i = le::u16_le(bytes, at)?;
    let f = |d: usize| {
        at.checked_add(d)
            .and_then(|o| le::u32_le(bytes, o))
            .map(f32::from_bits)
    };
    Some((i, [f(2)?, f(6)?, f(10)?]))
}

/// The width of the section's node views, checked (0: none).
fn node_view_width(tables: &NetTables, dim: usize, nodes: usize) -> Result<usize, NetworkError> {
    let bytes = tables.node_views.len();
    if bytes == 0 {
        return Ok(0);
    }
    let row = nodes.saturating_mul(2);
    let width = bytes.checked_div(row).unwrap_or(0);
    let well_formed = tables.agent_views.is_empty()
        && width > 0
        && width.saturating_mul(row) == bytes
        && (0..bytes / 2).all(|k| {
            le::u16_le(tables.node_views, k.saturating_mul(2))
                .is_some_and(|i| i == PAD || usize::from(i) < dim)
        });
    if well_formed {
        Ok(width)
    } else {
        Err(NetworkError::NodeViews)
    }
}

/// Nodes whose critic Values are remembered within one step.
pub const VALUE_MEMO: usize = 64;

/// Values, propositions and policies of a continuous task at one state.
/// Built per step: within a step the executive asks for the same node
/// Values several times (trigger test, resolution, the child's own test),
/// so the critic's answers are remembered.
pub struct NetOracle<'n, 's> {
    pub nets: &'n Networks<'n>,
    pub state: &'s [f32],
    pub nodes: usize,
    pub agents: u8,
    pub actions_per_agent: u8,
    memo: [core::cell::Cell<Option<f32>>; VALUE_MEMO],
}

impl<'n, 's> NetOracle<'n, 's> {
    pub fn new(
        nets: &'n Networks<'n>,
        state: &'s [f32],
        nodes: usize,
        agents: u8,
        actions_per_agent: u8,
    ) -> Self {
        NetOracle {
            nets,
            state,
            nodes,
            agents,
            actions_per_agent,
            memo: [const { core::cell::Cell::new(None) }; VALUE_MEMO],
        }
    }

    /// Input `k` of a joint network for `node`: the node's view of the
    /// state and the landmark code (the whole state without node views),
    /// then its one-hot.
    fn input(&self, node: u16, k: usize) -> f32 {
        let nets = self.nets;
        let width = state_inputs(nets.view_width, nets.landmarks, self.state.len());
        if let Some(hot) = k.checked_sub(width) {
            return f32::from(u8::from(hot == usize::from(node)));
        }
        if nets.view_width == 0 {
            return self.state.get(k).copied().unwrap_or(0.0);
        }
        if let Some(j) = k.checked_sub(nets.view_width) {
            let Some((i, [cx, cy, r])) = landmark(nets.tables.landmarks, j) else {
                return 0.0;
            };
            let at = |d: usize| {
                usize::from(i)
                    .checked_add(d)
                    .and_then(|m| self.state.get(m).copied())
                    .unwrap_or(0.0)
            };
            let (dx, dy) = (at(0) - cx, at(1) - cy);
            return libm::sqrtf(dx * dx + dy * dy) - r;
        }
        // The table's rows are the views alone (the code is not in it).
        let at = usize::from(node)
            .saturating_mul(nets.view_width)
            .saturating_add(k)
            .saturating_mul(2);
        le::u16_le(self.nets.tables.node_views, at)
            .and_then(|i| self.state.get(usize::from(i)).copied())
            .unwrap_or(0.0)
    }

    /// Inputs of a joint network.
    fn inputs(&self) -> usize {
        state_inputs(self.nets.view_width, self.nets.landmarks, self.state.len())
            .saturating_add(self.nodes)
    }

    fn critic_value(&self, node: u16) -> f32 {
        let mut out = [0i32; MAX_WIDTH];
        let n = self.inputs();
        match self
            .nets
            .critic
            .run_on(n, &mut out, |k| self.input(node, k))
        {
            Some(1) => (out.first().copied().unwrap_or(0) as f32
                * self.nets.critic.bytes.output_scale)
                .clamp(-1.0, 1.0),
            _ => -1.0,
        }
    }
}

impl NetOracle<'_, '_> {
    fn program(&self, prop: u16) -> &[u8] {
        let end = |k: usize| {
            le::u32_le(self.nets.tables.program_ends, k.saturating_mul(4)).map_or(0, |e| e as usize)
        };
        let k = usize::from(prop);
        let start = k.checked_sub(1).map_or(0, end);
        self.nets.tables.programs.get(start..end(k)).unwrap_or(&[])
    }
}

impl Oracle for NetOracle<'_, '_> {
    /// The state lives in the oracle; the executive's state is a token.
    type State = ();
    type Value = f32;

    fn constant(&self, c: f32) -> f32 {
        c
    }

    fn prop(&self, prop: u16, _: &()) -> f32 {
        vm::run(self.program(prop), self.state)
    }

    fn value(&self, node: u16, _: &()) -> f32 {
        let Some(slot) = self.memo.get(usize::from(node)) else {
            return self.critic_value(node);
        };
        if let Some(v) = slot.get() {
            return v;
        }
        let v = self.critic_value(node);
        slot.set(Some(v));
        v
    }

    fn actions(&self) -> u16 {
        u32::from(self.actions_per_agent)
            .checked_pow(u32::from(self.agents))
            .and_then(|j| u16::try_from(j).ok())
            .unwrap_or(0)
    }

    /// No model of the dynamics on board (the executive then reads `X` at
    /// the current state and acts with the target node's policy).
    fn successor(&self, _: &(), _: u16) -> Option<()> {
        None
    }

    /// Learned Values: switch upon satisfaction (see
    /// [`Oracle::trigger_on_satisfaction`]).
    fn trigger_on_satisfaction(&self) -> bool {
        true
    }

    /// Per-agent argmax of the actor's logits, as one joint index
    /// (`Σ a_k · A^k`).
    fn policy(&self, node: u16, _: &()) -> u16 {
        if !self.nets.tables.agent_views.is_empty() {
            return self.shared_policy(node);
        }
        let mut out = [0i32; MAX_WIDTH];
        let a = usize::from(self.actions_per_agent);
        let inputs = self.inputs();
        let Some(n) = self
            .nets
            .actor
            .run_on(inputs, &mut out, |k| self.input(node, k))
        else {
            return 0;
        };
        let mut joint = 0usize;
        let mut place = 1usize;
        for chunk in out.get(..n).unwrap_or(&[]).chunks(a.max(1)) {
            joint = joint.saturating_add(argmax(chunk).saturating_mul(place));
            place = place.saturating_mul(a);
        }
        u16::try_from(joint).unwrap_or(0)
    }
}

impl NetOracle<'_, '_> {
    /// A shared actor's joint action: the network run once per agent on
    /// its view of the state, the node's one-hot and its own one-hot
    /// (bounded: at most `agents` runs of a parsed network).
    fn shared_policy(&self, node: u16) -> u16 {
        let views = self.nets.tables.agent_views;
        let dim = self.state.len();
        let agents = usize::from(self.agents);
        let a = usize::from(self.actions_per_agent);
        let n = dim.saturating_add(self.nodes).saturating_add(agents);
        let mut joint = 0usize;
        let mut place = 1usize;
        for agent in 0..agents {
            let mut out = [0i32; MAX_WIDTH];
            let input = |k: usize| {
                if k < dim {
                    let at = agent
                        .saturating_mul(dim)
                        .saturating_add(k)
                        .saturating_mul(2);
                    le::u16_le(views, at)
                        .and_then(|i| self.state.get(usize::from(i)).copied())
                        .unwrap_or(0.0)
                } else {
                    // The node's one-hot, then the agent's.
                    let hot = k.saturating_sub(dim);
                    let hit = match hot.checked_sub(self.nodes) {
                        None => hot == usize::from(node),
                        Some(member) => member == agent,
                    };
                    f32::from(u8::from(hit))
                }
            };
            let Some(got) = self.nets.actor.run_on(n, &mut out, input) else {
                return 0;
            };
            let best = argmax(out.get(..got.min(a)).unwrap_or(&[]));
            joint = joint.saturating_add(best.saturating_mul(place));
            place = place.saturating_mul(a);
        }
        u16::try_from(joint).unwrap_or(0)
    }
}

/// The index of the largest logit, the first of equals (0 for none).
fn argmax(chunk: &[i32]) -> usize {
    chunk.iter().enumerate().fold(0, |b, (i, &v)| {
        if chunk.get(b).is_some_and(|&w| v > w) {
            i
        } else {
            b
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An entry written by [`landmark_entry`] reads back by [`landmark`],
    /// field by field, at its place in a table; the bytes by hand: the
    /// index 0x0102 little-endian, then 1.0 (0x3F800000), −2.5
    /// (0xC0200000) and 0.5 (0x3F000000).
    #[test]
    fn a_landmark_entry_reads_back() {
        let e = landmark_entry(0x0102, [1.0, -2.5, 0.5]);
        assert_eq!(
            e,
            [0x02, 0x01, 0, 0, 0x80, 0x3F, 0, 0, 0x20, 0xC0, 0, 0, 0, 0x3F]
        );
        let mut table = [0u8; 2 * LANDMARK_BYTES];
        table[LANDMARK_BYTES..].copy_from_slice(&e);
        assert_eq!(landmark(&table, 1), Some((0x0102, [1.0, -2.5, 0.5])));
        assert_eq!(landmark(&table, 2), None);
    }
}
