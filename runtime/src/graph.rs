//! The DVG as the runtime reads it: node records and expression operations
//! in flat arrays (borrowed, so they can live in flash), every index
//! checked once by [`Graph::new`].

/// The Bellman equation of a node.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Avoid,
    ReachAvoid,
    ReachAvoidLoop,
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
}

/// A validated DVG.
#[derive(Clone, Copy, Debug)]
pub struct Graph<'a> {
    nodes: &'a [NodeRec],
    ops: &'a [Op],
    args: &'a [u16],
    root: u16,
    props: u16,
}

impl<'a> Graph<'a> {
    /// Checks every index: node expressions exist, operations only refer to
    /// earlier operations (so expressions are acyclic), to existing nodes
    /// and to propositions below `props`.
    pub fn new(
        nodes: &'a [NodeRec],
        ops: &'a [Op],
        args: &'a [u16],
        root: u16,
        props: u16,
    ) -> Result<Self, GraphError> {
        let limit = usize::from(u16::MAX);
        if nodes.len() >= limit || ops.len() >= limit || args.len() >= limit {
            return Err(GraphError::TooLarge);
        }
        if nodes.is_empty() {
            return Err(GraphError::NoNodes);
        }
        if usize::from(root) >= nodes.len() {
            return Err(GraphError::RootOutOfRange);
        }
        let n_ops = ops.len();
        for (i, node) in nodes.iter().enumerate() {
            let id = i as u16;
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
        for (i, op) in ops.iter().enumerate() {
            let id = i as u16;
            match *op {
                Op::Const(_) => {}
                Op::Prop(p) if p >= props => return Err(GraphError::RefOutOfRange(id)),
                Op::Value(n) if usize::from(n) >= nodes.len() => {
                    return Err(GraphError::RefOutOfRange(id))
                }
                Op::Prop(_) | Op::Value(_) => {}
                Op::Next(child) if child >= id => return Err(GraphError::NotTopological(id)),
                Op::Next(_) => {}
                Op::Min { first, len } | Op::Max { first, len } => {
                    let end = usize::from(first).checked_add(usize::from(len));
                    let list = end.and_then(|end| args.get(usize::from(first)..end));
                    let Some(list) = list else {
                        return Err(GraphError::ArgsOutOfRange(id));
                    };
                    if list.is_empty() {
                        return Err(GraphError::ArgsOutOfRange(id));
                    }
                    if list.iter().any(|&c| c >= id) {
                        return Err(GraphError::NotTopological(id));
                    }
                }
            }
        }
        Ok(Graph {
            nodes,
            ops,
            args,
            root,
            props,
        })
    }

    pub fn root(&self) -> u16 {
        self.root
    }

    pub fn num_nodes(&self) -> usize {
        self.nodes.len()
    }

    pub fn num_props(&self) -> u16 {
        self.props
    }

    pub fn node(&self, id: u16) -> Option<NodeRec> {
        self.nodes.get(usize::from(id)).copied()
    }

    pub fn op(&self, id: u16) -> Option<Op> {
        self.ops.get(usize::from(id)).copied()
    }

    /// The `k`-th argument of a Min/Max operation.
    pub fn arg(&self, first: u16, k: u16) -> Option<u16> {
        self.args
            .get(usize::from(first).checked_add(usize::from(k))?)
            .copied()
    }
}
