//! The network oracle of continuous tasks: propositions by the stack VM on
//! the state vector, node Values by the quantised critic and node policies
//! by the quantised actor (int8 weights, int16 activations: [`crate::mlp`]),
//! both fed the state and a one-hot of the node.

use crate::blob::{BlobError, NetBytes, NetTables, Payload};
use crate::executive::Oracle;
use crate::graph::Graph;
use crate::le;
use crate::mlp::{forward_logits, Activation, QLayer, CODE_MAX, LAYER_HEADER, TANH_ENTRIES};
use crate::vm;

/// Most layers per network.
pub const MAX_LAYERS: usize = 4;
/// Widest layer (and widest network input).
pub const MAX_WIDTH: usize = 256;

/// A network's layers, parsed from the blob (borrowing its tables).
#[derive(Clone, Copy, Debug)]
pub struct Net<'a> {
    pub bytes: NetBytes<'a>,
    layers: [Option<QLayer<'a>>; MAX_LAYERS],
    count: usize,
}

fn take<'a>(b: &mut &'a [u8], n: usize) -> Result<&'a [u8], BlobError> {
    if b.len() < n {
        return Err(BlobError::Table("network layers"));
    }
    let (head, tail) = b.split_at(n);
    *b = tail;
    Ok(head)
}

impl<'a> Net<'a> {
    /// Parses and checks the layers: widths chain from `inputs` to
    /// `outputs`, every table has its size, the last layer is linear.
    pub fn parse(bytes: NetBytes<'a>, inputs: usize, outputs: usize) -> Result<Self, BlobError> {
        let bad = BlobError::Table("network layers");
        if !(bytes.input_scale.is_finite()
            && bytes.input_scale > 0.0
            && bytes.output_scale.is_finite())
        {
            return Err(BlobError::Table("network scales"));
        }
        let mut layers = [None; MAX_LAYERS];
        let mut rest = bytes.layers;
        let mut width = inputs;
        let mut count = 0;
        while !rest.is_empty() {
            if count >= MAX_LAYERS {
                return Err(bad);
            }
            let h = take(&mut rest, LAYER_HEADER)?;
            let (i, o) = (
                u16::from_le_bytes([*h.first().ok_or(bad)?, *h.get(1).ok_or(bad)?]),
                u16::from_le_bytes([*h.get(2).ok_or(bad)?, *h.get(3).ok_or(bad)?]),
            );
            let activation = match h.get(4) {
                Some(0) => Activation::Linear,
                Some(1) => Activation::Relu,
                Some(2) => Activation::Tanh,
                _ => return Err(bad),
            };
            let (ni, no) = (usize::from(i), usize::from(o));
            if ni != width || no == 0 || no > MAX_WIDTH || ni > MAX_WIDTH {
                return Err(bad);
            }
            let weights = take(&mut rest, ni.saturating_mul(no))?;
            let bias = take(&mut rest, no.saturating_mul(4))?;
            let multiplier = take(&mut rest, no.saturating_mul(4))?;
            let shift = take(&mut rest, no)?;
            let table = if activation == Activation::Tanh {
                take(&mut rest, 2 * TANH_ENTRIES)?
            } else {
                &[][..]
            };
            let layer = QLayer {
                inputs: i,
                outputs: o,
                activation,
                weights,
                bias,
                multiplier,
                shift,
                table,
            };
            layer.check(count).map_err(|_| bad)?;
            *layers.get_mut(count).ok_or(bad)? = Some(layer);
            count = count.saturating_add(1);
            width = no;
        }
        let last = count
            .checked_sub(1)
            .and_then(|k| layers.get(k).copied().flatten())
            .ok_or(bad)?;
        if width != outputs || last.activation != Activation::Linear {
            return Err(bad);
        }
        Ok(Net {
            bytes,
            layers,
            count,
        })
    }

    /// Runs the network on `state ⊕ one-hot(node)`; the last layer's int32
    /// outputs go to `out`, which gets the outputs' count.
    fn run(
        &self,
        state: &[f32],
        node: u16,
        nodes: usize,
        out: &mut [i32; MAX_WIDTH],
    ) -> Option<usize> {
        let mut input = [0i16; MAX_WIDTH];
        let n = state.len().checked_add(nodes)?;
        let slots = input.get_mut(..n)?;
        let s = self.bytes.input_scale;
        let max = CODE_MAX as f32;
        for (k, q) in slots.iter_mut().enumerate() {
            let x = match state.get(k) {
                Some(&v) => v,
                None => f32::from(u8::from(
                    k.checked_sub(state.len()) == Some(usize::from(node)),
                )),
            };
            // NaN never reaches here (the runtime faults on it first); a
            // NaN would cast to 0.
            *q = libm::roundf(x / s).clamp(-max, max) as i16;
        }
        let mut layers: [QLayer; MAX_LAYERS] =
            [self.layers.first().copied().flatten()?; MAX_LAYERS];
        for (dst, src) in layers.iter_mut().zip(self.layers.iter()) {
            if let Some(l) = src {
                *dst = *l;
            }
        }
        let mut scratch = [[0i16; MAX_WIDTH]; 2];
        let got = forward_logits(
            layers.get(..self.count)?,
            input.get(..n)?,
            &mut scratch,
            out,
        )
        .ok()?;
        Some(got.len())
    }
}

/// Checks a networks section against the payload and the graph.
pub(crate) fn validate(p: &Payload, t: &NetTables, g: &Graph) -> Result<(), BlobError> {
    let joint = u32::from(p.actions.count()).checked_pow(u32::from(p.agents));
    if joint.is_none_or(|j| j > u32::from(u16::MAX)) {
        return Err(BlobError::Table("joint actions"));
    }
    let inputs = usize::from(p.state_dim).saturating_add(g.num_nodes());
    let per_agent = usize::from(p.agents).saturating_mul(usize::from(p.actions.count()));
    Net::parse(t.actor, inputs, per_agent)?;
    Net::parse(t.critic, inputs, 1)?;
    let props = usize::from(g.num_props());
    if t.program_ends.len() != props.saturating_mul(4) {
        return Err(BlobError::Table("program_ends"));
    }
    let mut start = 0usize;
    for k in 0..props {
        let end = le::u32_le(t.program_ends, k.saturating_mul(4))
            .ok_or(BlobError::Table("program_ends"))? as usize;
        let program = t
            .programs
            .get(start..end)
            .ok_or(BlobError::Table("programs"))?;
        vm::check(program, usize::from(p.state_dim)).map_err(|_| BlobError::Table("programs"))?;
        start = end;
    }
    if start != t.programs.len() {
        return Err(BlobError::Table("programs"));
    }
    Ok(())
}

/// Nodes whose critic Values are remembered within one step.
pub const VALUE_MEMO: usize = 64;

/// Values, propositions and policies of a continuous task at one state.
/// Built per step: within a step the executive asks for the same node
/// Values several times (trigger test, resolution, the child's own test),
/// so the critic's answers are remembered.
pub struct NetOracle<'a, 's> {
    pub tables: NetTables<'a>,
    pub actor: Net<'a>,
    pub critic: Net<'a>,
    pub state: &'s [f32],
    pub nodes: usize,
    pub agents: u8,
    pub actions_per_agent: u8,
    memo: [core::cell::Cell<Option<f32>>; VALUE_MEMO],
}

impl<'a, 's> NetOracle<'a, 's> {
    pub fn new(
        tables: NetTables<'a>,
        actor: Net<'a>,
        critic: Net<'a>,
        state: &'s [f32],
        nodes: usize,
        agents: u8,
        actions_per_agent: u8,
    ) -> Self {
        NetOracle {
            tables,
            actor,
            critic,
            state,
            nodes,
            agents,
            actions_per_agent,
            memo: [const { core::cell::Cell::new(None) }; VALUE_MEMO],
        }
    }

    fn critic_value(&self, node: u16) -> f32 {
        let mut out = [0i32; MAX_WIDTH];
        match self.critic.run(self.state, node, self.nodes, &mut out) {
            Some(1) => (out.first().copied().unwrap_or(0) as f32 * self.critic.bytes.output_scale)
                .clamp(-1.0, 1.0),
            _ => -1.0,
        }
    }
}

impl NetOracle<'_, '_> {
    fn program(&self, prop: u16) -> &[u8] {
        let end = |k: usize| {
            le::u32_le(self.tables.program_ends, k.saturating_mul(4)).map_or(0, |e| e as usize)
        };
        let k = usize::from(prop);
        let start = k.checked_sub(1).map_or(0, end);
        self.tables.programs.get(start..end(k)).unwrap_or(&[])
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
        let mut out = [0i32; MAX_WIDTH];
        let a = usize::from(self.actions_per_agent);
        let Some(n) = self.actor.run(self.state, node, self.nodes, &mut out) else {
            return 0;
        };
        let mut joint = 0usize;
        let mut place = 1usize;
        for chunk in out.get(..n).unwrap_or(&[]).chunks(a.max(1)) {
            let best = chunk.iter().enumerate().fold(0, |b, (i, &v)| {
                if chunk.get(b).is_some_and(|&w| v > w) {
                    i
                } else {
                    b
                }
            });
            joint = joint.saturating_add(best.saturating_mul(place));
            place = place.saturating_mul(a);
        }
        u16::try_from(joint).unwrap_or(0)
    }
}
