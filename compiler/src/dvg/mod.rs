//! The decomposed Value graph: nodes solved by one of three atomic Bellman
//! equations, whose reach and avoid expressions combine propositions and
//! child Values. Built by [`crate::valtr`]; rendered by [`render`].

pub mod lower;
pub mod render;

use crate::logic::{Arena, Fid};

/// Index of a node; nodes are stored in topological order (children first;
/// a loop group's members are contiguous).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct NodeId(pub u32);

impl NodeId {
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

impl std::fmt::Display for NodeId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "n{}", self.0)
    }
}

/// The Bellman equation that solves a node.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum NodeKind {
    /// `V = min(q, V⁺)`: stay in `q` forever (greatest fixed point).
    Avoid,
    /// `V = max(r, min(q, V⁺))`: standard until (least fixed point).
    ReachAvoid,
    /// `V_i = min(max(r_i, V⁺_i), q)` with `r_i` reading the next member.
    ReachAvoidLoop,
}

impl NodeKind {
    pub fn name(self) -> &'static str {
        match self {
            NodeKind::Avoid => "avoid",
            NodeKind::ReachAvoid => "reach_avoid",
            NodeKind::ReachAvoidLoop => "reach_avoid_loop",
        }
    }
}

/// A real-valued expression over propositions and node Values, evaluated
/// at the current state (robustness algebra: `min`, `max`, constants).
#[derive(Clone, Debug, PartialEq)]
pub enum VExpr {
    Const(f64),
    /// A purely propositional formula's robustness.
    Prop(Fid),
    /// A node's Value at the current state.
    Value(NodeId),
    /// The best over actions of the expression at the next state.
    Next(Box<VExpr>),
    Min(Vec<VExpr>),
    Max(Vec<VExpr>),
}

impl VExpr {
    /// The nodes whose Values the expression reads, in order of first use.
    pub fn values(&self, out: &mut Vec<NodeId>) {
        match self {
            VExpr::Const(_) | VExpr::Prop(_) => {}
            VExpr::Value(n) => {
                if !out.contains(n) {
                    out.push(*n)
                }
            }
            VExpr::Next(e) => e.values(out),
            VExpr::Min(es) | VExpr::Max(es) => es.iter().for_each(|e| e.values(out)),
        }
    }
}

/// One Value function of the graph.
#[derive(Clone, Debug)]
pub struct DvgNode {
    pub id: NodeId,
    pub kind: NodeKind,
    /// The obligations this node's Value is the Value of.
    pub formula: Fid,
    /// Target expression (`None` for Avoid nodes).
    pub reach: Option<VExpr>,
    /// Constraint expression.
    pub avoid: VExpr,
    /// Nodes read by `reach` and `avoid` (other than the node itself).
    pub children: Vec<NodeId>,
    /// For loop members: the index of their group in [`Dvg::loops`].
    pub loop_group: Option<usize>,
    /// For loop members: the propositional target `r_i & q` alone (the
    /// discounted operator's `(1-γ) min(r_i, q)` term reads it).
    pub loop_target: Option<VExpr>,
    /// For tableau group members: the reach's alternatives split by how
    /// the exact DP reads the group's Values (see `valtr::tableau`).
    pub tableau_reach: Option<TableauReach>,
}

/// A tableau group member's reach, `max(accepting, pending)`.
#[derive(Clone, Debug)]
pub struct TableauReach {
    /// Transitions that count towards acceptance and exits: members read
    /// at the outer, greatest fixed point.
    pub accepting: VExpr,
    /// Transitions that postpone the member's until: members read at the
    /// inner, least fixed point.
    pub pending: VExpr,
}

/// A decomposed Value graph.
#[derive(Clone, Debug)]
pub struct Dvg {
    pub arena: Arena,
    /// The normalised spec formula.
    pub formula: Fid,
    pub nodes: Vec<DvgNode>,
    pub root: NodeId,
    /// The Avoid node of the spec's safety obligations (its top-level
    /// `G p` conjuncts, `p` propositional), if it has any: the node the
    /// runtime's safety filter watches unless told another. Where no node
    /// of the decomposition has exactly those obligations it is added
    /// last, read by no node (so never entered).
    pub guard: Option<NodeId>,
    /// Loop groups, each its members in loop order (tableau groups too:
    /// their members are Reach-Avoid nodes with a `tableau_reach`).
    pub loops: Vec<Vec<NodeId>>,
    /// Where the formula is outside the Value Decomposition Rules' shapes
    /// (and tableau groups decompose it instead), innermost first.
    pub rules_gaps: Vec<RulesGap>,
}

/// A subformula outside the Value Decomposition Rules' shapes: why, and
/// the known equivalent shape where there is one.
#[derive(Clone, Debug)]
pub struct RulesGap {
    pub span: Option<crate::spec::Span>,
    pub message: String,
    pub label: String,
    pub help: String,
}

impl Dvg {
    pub fn node(&self, id: NodeId) -> &DvgNode {
        &self.nodes[id.index()]
    }

    /// Node ids in topological order, children first.
    pub fn order(&self) -> Vec<NodeId> {
        self.nodes.iter().map(|n| n.id).collect()
    }

    /// Whether any node belongs to a tableau group (`valtr::tableau`).
    pub fn has_tableau_groups(&self) -> bool {
        self.nodes.iter().any(|n| n.tableau_reach.is_some())
    }

    pub fn count(&self, kind: NodeKind) -> usize {
        self.nodes.iter().filter(|n| n.kind == kind).count()
    }
}
