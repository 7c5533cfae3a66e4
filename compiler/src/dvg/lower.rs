//! Lowers a DVG to the runtime's flat form: node records, expression
//! operations (children before parents) and argument lists, with the
//! propositions numbered densely.

use rustc_hash::FxHashMap;

use dvg_runtime::graph::{Graph, GraphError, Kind, NodeRec, Op, NO_EXPR};

use super::{Dvg, NodeKind, VExpr};
use crate::logic::Fid;

/// A DVG in the runtime's representation, owned.
#[derive(Clone, Debug, PartialEq)]
pub struct FlatDvg {
    pub nodes: Vec<NodeRec>,
    pub ops: Vec<Op>,
    pub args: Vec<u16>,
    pub root: u16,
    /// The formula of each proposition index.
    pub props: Vec<Fid>,
}

/// A DVG's byte tables, as the blob stores them.
#[derive(Clone, Debug, PartialEq)]
pub struct GraphBytes {
    pub nodes: Vec<u8>,
    pub ops: Vec<u8>,
    pub args: Vec<u8>,
}

impl FlatDvg {
    /// The little-endian tables of docs/blob-format.md.
    pub fn bytes(&self) -> GraphBytes {
        GraphBytes {
            nodes: self.nodes.iter().flat_map(|n| n.encode()).collect(),
            ops: self.ops.iter().flat_map(|o| o.encode()).collect(),
            args: self.args.iter().flat_map(|a| a.to_le_bytes()).collect(),
        }
    }
}

impl GraphBytes {
    /// The runtime's validated view.
    pub fn graph(&self, root: u16, props: u16) -> Result<Graph<'_>, GraphError> {
        Graph::new(&self.nodes, &self.ops, &self.args, root, props)
    }
}

struct Lowering {
    flat: FlatDvg,
    op_index: FxHashMap<(u8, u32, u16), u16>,
    /// Set when a table outgrew 16-bit indices (the casts then wrapped).
    overflow: bool,
    prop_index: FxHashMap<Fid, u16>,
}

/// A hashable identity of an operation (f32 constants by their bits).
fn op_key(op: &Op) -> (u8, u32, u16) {
    match *op {
        Op::Const(c) => (0, c.to_bits(), 0),
        Op::Prop(p) => (1, p.into(), 0),
        Op::Value(n) => (2, n.into(), 0),
        Op::Next(e) => (3, e.into(), 0),
        Op::Min { first, len } => (4, first.into(), len),
        Op::Max { first, len } => (5, first.into(), len),
    }
}

impl Lowering {
    fn prop(&mut self, f: Fid) -> u16 {
        if let Some(&i) = self.prop_index.get(&f) {
            return i;
        }
        self.flat.props.push(f);
        let i = (self.flat.props.len() - 1) as u16;
        self.prop_index.insert(f, i);
        i
    }

    fn push(&mut self, op: Op) -> u16 {
        if let Some(&i) = self.op_index.get(&op_key(&op)) {
            return i;
        }
        self.flat.ops.push(op);
        self.overflow |= self.flat.ops.len() >= usize::from(u16::MAX)
            || self.flat.args.len() >= usize::from(u16::MAX);
        let i = (self.flat.ops.len() - 1) as u16;
        self.op_index.insert(op_key(&op), i);
        i
    }

    fn expr(&mut self, e: &VExpr) -> u16 {
        match e {
            VExpr::Const(c) => self.push(Op::Const(*c as f32)),
            VExpr::Prop(f) => {
                let p = self.prop(*f);
                self.push(Op::Prop(p))
            }
            VExpr::Value(n) => self.push(Op::Value(n.0 as u16)),
            VExpr::Next(inner) => {
                let i = self.expr(inner);
                self.push(Op::Next(i))
            }
            VExpr::Min(es) | VExpr::Max(es) => {
                let children: Vec<u16> = es.iter().map(|c| self.expr(c)).collect();
                let first = self.flat.args.len() as u16;
                let len = children.len() as u16;
                self.flat.args.extend(children);
                self.push(if matches!(e, VExpr::Min(_)) {
                    Op::Min { first, len }
                } else {
                    Op::Max { first, len }
                })
            }
        }
    }
}

impl Dvg {
    /// The runtime's form of this DVG; `None` when its expression tables
    /// outgrow the runtime's 16-bit indices.
    pub fn lower(&self) -> Option<FlatDvg> {
        let mut l = Lowering {
            flat: FlatDvg {
                nodes: Vec::with_capacity(self.nodes.len()),
                ops: Vec::new(),
                args: Vec::new(),
                root: self.root.0 as u16,
                props: Vec::new(),
            },
            op_index: FxHashMap::default(),
            overflow: false,
            prop_index: FxHashMap::default(),
        };
        for n in &self.nodes {
            let reach = n.reach.as_ref().map_or(NO_EXPR, |r| l.expr(r));
            let avoid = l.expr(&n.avoid);
            let kind = match n.kind {
                NodeKind::Avoid => Kind::Avoid,
                _ if n.tableau_reach.is_some() => Kind::RankedReachAvoid,
                NodeKind::ReachAvoid => Kind::ReachAvoid,
                NodeKind::ReachAvoidLoop => Kind::ReachAvoidLoop,
            };
            l.flat.nodes.push(NodeRec { kind, reach, avoid });
        }
        (!l.overflow).then_some(l.flat)
    }
}
