//! The DVG as the runtime reads it: node records, expression operations
//! and argument lists as little-endian byte tables (borrowed, so they can
//! be read in place from a blob in flash), every index checked once by
//! [`Graph::new`].
//!
//! Records: a node is 5 bytes (`kind u8, reach u16, avoid u16`); an
//! operation 5 bytes (`tag u8` then `f32` for `Const`, `u16` for
//! `Prop`/`Value`/`Next`, `first u16, len u16` for `Min`/`Max`); an
//! argument a `u16`.

use crate::le;

/// The Bellman equation of a node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Avoid,
    ReachAvoid,
    ReachAvoidLoop,
    /// A member of a tableau group (the compiler's `valtr::tableau`): a
    /// Reach-Avoid node whose Values carry a progress rank among equal
    /// Values, so its trigger fires only on a reach ranked strictly above
    /// its own Value rather than on one reaching the least Value of that
    /// level (see [`crate::executive`]).
    RankedReachAvoid,
}

/// One expression operation; children are operations with smaller indices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Op {
    Const(f32),
    /// A purely propositional formula, evaluated by the oracle.
    Prop(u16),
    /// A node's Value at the current state.
    Value(u16),
    /// The best over actions of the operand at the next state.
    Next(u16),
    /// Minimum of `args[first .. first + len]`.
    Min {
        first: u16,
        len: u16,
    },
    /// Maximum of `args[first .. first + len]`.
    Max {
        first: u16,
        len: u16,
    },
}

/// A node: its kind and the operations of its reach and avoid expressions.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NodeRec {
    pub kind: Kind,
    /// [`NO_EXPR`] for Avoid nodes.
    pub reach: u16,
    pub avoid: u16,
}

/// The absent expression.
pub const NO_EXPR: u16 = u16::MAX;

/// Why a graph was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GraphError {
    NoNodes,
    RootOutOfRange,
    /// Node `.0` names an operation that does not exist.
    NodeExprOutOfRange(u16),
    /// A Reach-Avoid or loop node without a reach expression.
    MissingReach(u16),
    /// Operation `.0` refers to an operation that is not before it.
    NotTopological(u16),
    /// Operation `.0` refers to a node or proposition that does not exist.
    RefOutOfRange(u16),
    /// Operation `.0`'s argument list runs past the argument table.
    ArgsOutOfRange(u16),
    /// More entries than 16-bit indices can address.
    TooLarge,
    /// A table's length is not a whole number of records.
    Truncated,
    /// Record `.0` has an unknown tag or a non-finite constant.
    BadRecord(u16),
}

/// Bytes of one node record.
pub const NODE_BYTES: usize = 5;
/// Bytes of one operation record.
pub const OP_BYTES: usize = 5;

impl Kind {
    fn code(self) -> u8 {
        match self {
            Kind::Avoid => 0,
            Kind::ReachAvoid => 1,
            Kind::ReachAvoidLoop => 2,
            Kind::RankedReachAvoid => 3,
        }
    }

    fn from_code(c: u8) -> Option<Self> {
        match c {
            0 => Some(Kind::Avoid),
            1 => Some(Kind::ReachAvoid),
            2 => Some(Kind::ReachAvoidLoop),
            3 => Some(Kind::RankedReachAvoid),
            _ => None,
        }
    }
}

impl NodeRec {
    /// The 5-byte record.
    pub fn encode(&self) -> [u8; NODE_BYTES] {
        let [r0, r1] = self.reach.to_le_bytes();
        let [a0, a1] = self.avoid.to_le_bytes();
        [self.kind.code(), r0, r1, a0, a1]
    }

    fn decode(b: &[u8]) -> Option<Self> {
        Some(NodeRec {
            kind: Kind::from_code(*b.first()?)?,
            reach: le::u16_le(b, 1)?,
            avoid: le::u16_le(b, 3)?,
        })
    }
}

impl Op {
    /// The 5-byte record.
    pub fn encode(&self) -> [u8; OP_BYTES] {
        let two = |tag: u8, a: u16, b: u16| {
            let [a0, a1] = a.to_le_bytes();
            let [b0, b1] = b.to_le_bytes();
            [tag, a0, a1, b0, b1]
        };
        match *self {
            Op::Const(c) => {
                let [c0, c1, c2, c3] = c.to_le_bytes();
                [0, c0, c1, c2, c3]
            }
            Op::Prop(p) => two(1, p, 0),
            Op::Value(n) => two(2, n, 0),
            Op::Next(e) => two(3, e, 0),
            Op::Min { first, len } => two(4, first, len),
            Op::Max { first, len } => two(5, first, len),
        }
    }

    fn decode(b: &[u8]) -> Option<Self> {
        let a = le::u16_le(b, 1)?;
        let second = le::u16_le(b, 3)?;
        Some(match *b.first()? {
            0 => {
                let c = f32::from_le_bytes([*b.get(1)?, *b.get(2)?, *b.get(3)?, *b.get(4)?]);
                if !c.is_finite() {
                    return None;
                }
                Op::Const(c)
            }
            1 => Op::Prop(a),
            2 => Op::Value(a),
            3 => Op::Next(a),
            4 => Op::Min {
                first: a,
                len: second,
            },
            5 => Op::Max {
                first: a,
                len: second,
            },
            _ => return None,
        })
    }
}

/// A validated DVG over byte tables.
#[derive(Clone, Copy, Debug)]
pub struct Graph<'a> {
    nodes: &'a [u8],
    ops: &'a [u8],
    args: &'a [u8],
    root: u16,
    props: u16,
}

impl<'a> Graph<'a> {
    /// Checks every record and index: node expressions exist, operations
    /// only refer to earlier operations (so expressions are acyclic), to
    /// existing nodes and to propositions below `props`.
    pub fn new(
        nodes: &'a [u8],
        ops: &'a [u8],
        args: &'a [u8],
        root: u16,
        props: u16,
    ) -> Result<Self, GraphError> {
        if nodes.len() % NODE_BYTES != 0 || ops.len() % OP_BYTES != 0 || args.len() % 2 != 0 {
            return Err(GraphError::Truncated);
        }
        let (n_nodes, n_ops, n_args) = (
            nodes.len() / NODE_BYTES,
            ops.len() / OP_BYTES,
            args.len() / 2,
        );
        let limit = usize::from(u16::MAX);
        if n_nodes >= limit || n_ops >= limit || n_args >= limit {
            return Err(GraphError::TooLarge);
        }
        if n_nodes == 0 {
            return Err(GraphError::NoNodes);
        }
        if usize::from(root) >= n_nodes {
            return Err(GraphError::RootOutOfRange);
        }
        let g = Graph {
            nodes,
            ops,
            args,
            root,
            props,
        };
        for i in 0..n_nodes {
            let id = i as u16;
            let node = g.node(id).ok_or(GraphError::BadRecord(id))?;
            if usize::from(node.avoid) >= n_ops {
                return Err(GraphError::NodeExprOutOfRange(id));
            }
            match (node.kind, node.reach) {
                (Kind::Avoid, NO_EXPR) => {}
                (_, NO_EXPR) => return Err(GraphError::MissingReach(id)),
                (_, r) if usize::from(r) >= n_ops => {
                    return Err(GraphError::NodeExprOutOfRange(id))
                }
                _ => {}
            }
        }
        for i in 0..n_ops {
            let id = i as u16;
            match g.op(id).ok_or(GraphError::BadRecord(id))? {
                Op::Const(_) => {}
                Op::Prop(p) if p >= props => return Err(GraphError::RefOutOfRange(id)),
                Op::Value(n) if usize::from(n) >= n_nodes => {
                    return Err(GraphError::RefOutOfRange(id))
                }
                Op::Prop(_) | Op::Value(_) => {}
                Op::Next(child) if child >= id => return Err(GraphError::NotTopological(id)),
                Op::Next(_) => {}
                Op::Min { first, len } | Op::Max { first, len } => {
                    let end = usize::from(first).checked_add(usize::from(len));
                    if len == 0 || end.is_none_or(|e| e > n_args) {
                        return Err(GraphError::ArgsOutOfRange(id));
                    }
                    for k in 0..len {
                        let c = g.arg(first, k).ok_or(GraphError::ArgsOutOfRange(id))?;
                        if c >= id {
                            return Err(GraphError::NotTopological(id));
                        }
                    }
                }
            }
        }
        Ok(g)
    }

    pub fn root(&self) -> u16 {
        self.root
    }

    pub fn num_nodes(&self) -> usize {
        self.nodes.len() / NODE_BYTES
    }

    pub fn num_ops(&self) -> usize {
        self.ops.len() / OP_BYTES
    }

    pub fn num_props(&self) -> u16 {
        self.props
    }

    pub fn node(&self, id: u16) -> Option<NodeRec> {
        let at = usize::from(id).checked_mul(NODE_BYTES)?;
        NodeRec::decode(self.nodes.get(at..at.checked_add(NODE_BYTES)?)?)
    }

    pub fn op(&self, id: u16) -> Option<Op> {
        let at = usize::from(id).checked_mul(OP_BYTES)?;
        Op::decode(self.ops.get(at..at.checked_add(OP_BYTES)?)?)
    }

    /// The `k`-th argument of a Min/Max operation.
    pub fn arg(&self, first: u16, k: u16) -> Option<u16> {
        let idx = usize::from(first).checked_add(usize::from(k))?;
        le::u16_item(self.args, idx)
    }
}
