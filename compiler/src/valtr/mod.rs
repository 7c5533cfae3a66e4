//! valtr: decomposes a normalised formula into a DVG by the paper's Value
//! Decomposition Rules (OR, right-U, weak-AND, NEXT), Thm. "n-ra",
//! Thm. "n-ra-loop" and Thm. "master".
//!
//! A node is a canonical conjunction of temporal obligations
//! `Φ = ∧ (q_i U r_i) ∧ ∧ G(q'_j U r'_j) ∧ G q` (hash-consed by its
//! normalised formula, so equal obligation sets are one node):
//!
//! - some untils: one Reach-Avoid node, avoid `∧ q_i ∧ q ∧ ∧ (q'_j | r'_j)`,
//!   reach `max_i V[r_i ∧ Φ_{-i}]`;
//! - only `G (q' U r')`: a loop group, member i with avoid
//!   `∧ (q'_j | r'_j) ∧ q` and reach `min(r'_i ∧ q, X V[member i+1])`
//!   (HJR form, `p U q = (p | q) U_hjr q`; targets must be propositional);
//! - only `G q`: an Avoid node;
//! - `X` obligations: everything is unfolded one step into
//!   `∨ (π_k ∧ X Ψ_k)` and the Value is `max_k min(π_k, max_a V[Ψ_k])`.
//!
//! The Value of any formula is `max_k min(π_k, V[T_k])` over its
//! disjunctive normal form `∨ (π_k ∧ T_k)` (OR + weak-AND), with `T_k` the
//! temporal conjuncts: that is how targets with temporal parts and
//! top-level disjunctions are handled.
//!
//! Obligations outside these shapes (a temporal left side of `U`, `G` of
//! a temporal disjunction, a temporal target under `G`) become tableau
//! groups ([`tableau`]); the rule they break is kept in
//! [`Dvg::rules_gaps`] for the error of whatever needs the rules' nodes.

mod tableau;

use rustc_hash::{FxHashMap, FxHashSet};

use crate::dvg::{Dvg, DvgNode, NodeId, NodeKind, RulesGap, VExpr};
use crate::logic::{Arena, Fid, Node};
use crate::spec::{ErrorKind, Span, Spec, SpecError};

/// Most nodes a DVG may have (node ids are 16-bit in the blob).
pub const MAX_NODES: usize = 65_535;
/// Most disjuncts one expansion may produce.
pub const MAX_TERMS: usize = 4096;

/// Decomposes a checked spec into its DVG.
pub fn decompose(spec: &Spec) -> Result<Dvg, SpecError> {
    let names = spec.ap_names();
    let mut arena = Arena::new(&names);
    let root_formula = arena.normalize(&spec.formula);
    build(arena, root_formula).map_err(|e| {
        let span = e.span.unwrap_or(spec.formula.span);
        spec.error(e.kind, span, e.message, e.label, Some(e.help))
    })
}

impl From<DecomposeError> for RulesGap {
    fn from(e: DecomposeError) -> Self {
        RulesGap {
            span: e.span,
            message: e.message,
            label: e.label,
            help: e.help,
        }
    }
}

/// Why a formula could not be decomposed.
#[derive(Clone, Debug)]
pub struct DecomposeError {
    pub kind: ErrorKind,
    pub span: Option<Span>,
    pub message: String,
    pub label: String,
    pub help: String,
}

/// Decomposes a normalised formula held in `arena`.
///
/// The rules' nodes are tried first, tableau groups where an obligation is
/// outside their shapes. The two decompose an obligation into different
/// sub-obligations, so a mixed decomposition can, rarely, come back to an
/// obligation still being decomposed; then the whole formula is decomposed
/// by tableau groups alone, which cannot (every group's exits lie strictly
/// downstream in the one-step unfolding).
pub fn build(arena: Arena, root_formula: Fid) -> Result<Dvg, DecomposeError> {
    let mut b = Builder::new(arena.clone(), false);
    match b.root(root_formula) {
        Err(_) if b.recursed => {
            let mut b = Builder::new(arena, true);
            b.root(root_formula)?;
            Ok(b.finish(root_formula))
        }
        Err(e) => Err(e),
        Ok(()) => Ok(b.finish(root_formula)),
    }
}

impl Builder {
    fn new(arena: Arena, tableau_only: bool) -> Self {
        Builder {
            arena,
            nodes: Vec::new(),
            node_of: FxHashMap::default(),
            value_memo: FxHashMap::default(),
            in_progress: FxHashSet::default(),
            loops: Vec::new(),
            tableau_only,
            tableau_depth: 0,
            recursed: false,
            root: None,
            guard: None,
            gaps: Vec::new(),
        }
    }

    fn root(&mut self, root_formula: Fid) -> BResult<()> {
        let root_value = self.value(root_formula)?;
        let root = match root_value {
            VExpr::Value(id) => id,
            // A top-level `|`, a propositional spec or an `X` at the root: the
            // root is a Reach-Avoid node whose reach is that expression and
            // whose avoid is `false`, so its Value is exactly the expression.
            other => self.push(
                NodeKind::ReachAvoid,
                root_formula,
                Some(other),
                VExpr::Const(-1.0),
                None,
            )?,
        };
        self.root = Some(root);
        self.guard = self.guard(root_formula)?;
        Ok(())
    }

    /// The spec's safety obligations — its top-level `G p` conjuncts, `p`
    /// propositional — as one Avoid node: the Value the runtime's safety
    /// filter watches and training's `safety_bound` reads. Most specs
    /// have it already (the node left once every target is reached); a
    /// loop group's members (Delivery) or a spec whose last node keeps a
    /// `G` of its own (Herding's `F G rh`) do not, and then it is added
    /// last, so every other node keeps its index. No node reads it, so
    /// the executive never enters it.
    fn guard(&mut self, root_formula: Fid) -> BResult<Option<NodeId>> {
        // Each safety conjunct `G p` with its `p`.
        let (safety, props): (Vec<Fid>, Vec<Fid>) = self
            .arena
            .conjuncts(root_formula)
            .into_iter()
            .filter_map(|c| match self.arena.node(c) {
                Node::Always(p) if self.arena.is_pp(*p) => Some((c, *p)),
                _ => None,
            })
            .unzip();
        if safety.is_empty() {
            return Ok(None);
        }
        let t = self.arena.and(safety);
        if let Some(n) = self
            .nodes
            .iter()
            .find(|n| n.kind == NodeKind::Avoid && n.formula == t)
        {
            return Ok(Some(n.id));
        }
        let q = self.arena.and(props);
        let avoid = self.prop(q);
        let id = self.push(NodeKind::Avoid, t, None, avoid, None)?;
        self.node_of.insert(t, id);
        Ok(Some(id))
    }

    fn finish(self, root_formula: Fid) -> Dvg {
        Dvg {
            arena: self.arena,
            formula: root_formula,
            nodes: self.nodes,
            root: self.root.unwrap_or(NodeId(0)),
            guard: self.guard,
            loops: self.loops,
            rules_gaps: self.gaps,
        }
    }
}

struct Builder {
    arena: Arena,
    nodes: Vec<DvgNode>,
    /// Node formula → node (a loop group's formula → its first member).
    node_of: FxHashMap<Fid, NodeId>,
    value_memo: FxHashMap<Fid, VExpr>,
    in_progress: FxHashSet<Fid>,
    loops: Vec<Vec<NodeId>>,
    /// Every obligation through tableau groups (the fallback of [`build`]).
    tableau_only: bool,
    /// Inside the exits of a tableau group: tableau groups there too.
    tableau_depth: u32,
    /// Whether an obligation came back to itself.
    recursed: bool,
    /// Subformulas outside the rules' shapes, decomposed by tableau groups.
    gaps: Vec<RulesGap>,
    root: Option<NodeId>,
    /// The Avoid node of the spec's safety obligations ([`Builder::guard`]).
    guard: Option<NodeId>,
}

type BResult<T> = Result<T, DecomposeError>;

/// Obligations sorted by the rule that decomposes them.
#[derive(Default)]
struct Shape {
    /// `q U r`: the until, `q`, `r`.
    untils: Vec<(Fid, Fid, Fid)>,
    /// `G (q U r)`: `q`, `r`.
    loops: Vec<(Fid, Fid)>,
    /// `G q`: `q`.
    safety: Vec<Fid>,
}

impl Builder {
    fn prop(&self, f: Fid) -> VExpr {
        match self.arena.node(f) {
            Node::True => VExpr::Const(1.0),
            Node::False => VExpr::Const(-1.0),
            _ => VExpr::Prop(f),
        }
    }

    /// The Value of any normalised formula, as an expression.
    fn value(&mut self, f: Fid) -> BResult<VExpr> {
        if self.arena.is_pp(f) {
            return Ok(self.prop(f));
        }
        let terms = self.dnf(f)?;
        let mut alternatives = Vec::with_capacity(terms.len());
        for (props, temporal) in terms {
            let pi = self.arena.and(props);
            let t = self.arena.and(temporal);
            let tv = if t == self.arena.tt() {
                VExpr::Const(1.0)
            } else {
                self.obligations_value(t)?
            };
            alternatives.push(min(vec![self.prop(pi), tv]));
        }
        Ok(max(alternatives))
    }

    /// Disjunctive normal form over propositional parts and temporal
    /// conjuncts: `f = ∨_k (∧ props_k ∧ ∧ temporal_k)`.
    fn dnf(&self, f: Fid) -> BResult<Vec<(Vec<Fid>, Vec<Fid>)>> {
        if self.arena.is_pp(f) {
            return Ok(vec![(vec![f], vec![])]);
        }
        match self.arena.node(f) {
            Node::Or(cs) => {
                let mut out = Vec::new();
                for &c in cs.iter() {
                    out.extend(self.dnf(c)?);
                    self.check_terms(out.len(), f)?;
                }
                Ok(out)
            }
            Node::And(cs) if !cs.iter().any(|&c| self.is_temporal_or(c)) => {
                // No disjunction to distribute: one term.
                let (props, temporal) = cs.iter().partition(|&&c| self.arena.is_pp(c));
                Ok(vec![(props, temporal)])
            }
            Node::And(cs) => {
                let mut acc: Vec<(Vec<Fid>, Vec<Fid>)> = vec![(vec![], vec![])];
                for &c in cs.iter() {
                    let part = self.dnf(c)?;
                    self.check_terms(acc.len() * part.len(), f)?;
                    let mut next = Vec::with_capacity(acc.len() * part.len());
                    for (ap, at) in &acc {
                        for (bp, bt) in &part {
                            let mut p = ap.clone();
                            p.extend_from_slice(bp);
                            let mut t = at.clone();
                            t.extend_from_slice(bt);
                            next.push((p, t));
                        }
                    }
                    acc = next;
                }
                Ok(acc)
            }
            _ => Ok(vec![(vec![], vec![f])]),
        }
    }

    fn is_temporal_or(&self, f: Fid) -> bool {
        matches!(self.arena.node(f), Node::Or(_)) && !self.arena.is_pp(f)
    }

    fn check_terms(&self, n: usize, f: Fid) -> BResult<()> {
        if n > MAX_TERMS {
            return Err(self.reject(
                ErrorKind::TooLarge,
                f,
                format!("this formula expands into more than {MAX_TERMS} alternatives"),
                "too many alternatives",
                "factor the disjunctions out of the conjunction, or split the task".into(),
            ));
        }
        Ok(())
    }

    fn reject(
        &self,
        kind: ErrorKind,
        f: Fid,
        message: String,
        label: &str,
        help: String,
    ) -> DecomposeError {
        DecomposeError {
            kind,
            span: self.arena.origin(f),
            message,
            label: label.to_string(),
            help,
        }
    }

    /// The Value of a conjunction of temporal obligations (no top-level
    /// `|`, no propositional conjunct).
    fn obligations_value(&mut self, t: Fid) -> BResult<VExpr> {
        if let Some(&id) = self.node_of.get(&t) {
            return Ok(VExpr::Value(id));
        }
        if let Some(e) = self.value_memo.get(&t) {
            return Ok(e.clone());
        }
        if !self.in_progress.insert(t) {
            self.recursed = true;
            return Err(self.reject(
                ErrorKind::OutsideClass,
                t,
                format!(
                    "`{}` depends on itself outside a loop group",
                    self.arena.print(t)
                ),
                "recursive obligation",
                "this is a bug in valtr's decomposition; please report the spec".into(),
            ));
        }
        let result = self.obligations_value_inner(t);
        self.in_progress.remove(&t);
        let e = result?;
        self.value_memo.insert(t, e.clone());
        Ok(e)
    }

    fn obligations_value_inner(&mut self, t: Fid) -> BResult<VExpr> {
        if self.tableau_only || self.tableau_depth > 0 {
            return self.tableau_value(t);
        }
        let conjuncts = self.arena.conjuncts(t);
        if conjuncts
            .iter()
            .any(|&c| matches!(self.arena.node(c), Node::Next(_)))
        {
            // The NEXT rule's expansion needs propositional left sides of
            // `U`; anything else unfolds through the tableau.
            return match self.temporal_left_until(t) {
                None => self.next_value(t),
                Some((u, q)) => {
                    if let Err(e) = self.require_pp_left(u, q) {
                        self.gaps.push(e.into());
                    }
                    self.tableau_value(t)
                }
            };
        }
        match self.classify(&conjuncts) {
            Ok(shape) => self.classic_value(t, &conjuncts, shape),
            // Outside the rules' shapes: the tableau group.
            Err(e) => {
                self.gaps.push(e.into());
                self.tableau_value(t)
            }
        }
    }

    /// An until with a temporal left side that the NEXT rule's expansion
    /// of `f` would meet, with that left side.
    fn temporal_left_until(&self, f: Fid) -> Option<(Fid, Fid)> {
        if self.arena.is_pp(f) {
            return None;
        }
        match self.arena.node(f) {
            Node::Or(cs) | Node::And(cs) => cs.iter().find_map(|&c| self.temporal_left_until(c)),
            Node::Until(q, _) if !self.arena.is_pp(*q) => Some((f, *q)),
            Node::Until(_, r) => self.temporal_left_until(*r),
            Node::Always(p) => self.temporal_left_until(*p),
            _ => None,
        }
    }

    /// The shapes of the Value Decomposition Rules: untils with
    /// propositional left sides, recurrences `G (q U r)` with propositional
    /// `q` and `r`, safety `G q`.
    fn classify(&self, conjuncts: &[Fid]) -> BResult<Shape> {
        let mut shape = Shape::default();
        for &c in conjuncts {
            match self.arena.node(c).clone() {
                Node::Until(q, r) => {
                    self.require_pp_left(c, q)?;
                    shape.untils.push((c, q, r));
                }
                Node::Always(inner) => match self.arena.node(inner).clone() {
                    _ if self.arena.is_pp(inner) => shape.safety.push(inner),
                    Node::Until(q, r) => {
                        self.require_pp_left(inner, q)?;
                        if !self.arena.is_pp(r) {
                            return Err(self.reject(
                                ErrorKind::OutsideClass,
                                inner,
                                format!(
                                    "inside `G`, the target of `{}` has temporal operators",
                                    self.arena.print(inner)
                                ),
                                "temporal target under G",
                                "a recurrence `G (q U r)` / `G F r` needs a purely propositional `r` \
                                 (Reach-Avoid-Loop groups, Thm. \"n-ra-loop\"); \
                                 e.g. `G F (a & F b)` can be written `G F a & G F b`"
                                    .into(),
                            ));
                        }
                        shape.loops.push((q, r));
                    }
                    _ => {
                        return Err(self.reject(
                            ErrorKind::OutsideClass,
                            c,
                            format!(
                                "`{}` is outside the decomposable class",
                                self.arena.print(c)
                            ),
                            "G of a temporal disjunction",
                            "`G` may hold propositions, `q U r` / `F r` with propositional \
                             `q` and `r`, or conjunctions of those; of a disjunction under `G` \
                             only one temporal part is rewritten exactly, the response \
                             `G (a -> F b)` with propositional `b` or `G (a | G b)`"
                                .into(),
                        ));
                    }
                },
                _ => {
                    return Err(self.reject(
                        ErrorKind::OutsideClass,
                        c,
                        format!(
                            "`{}` is outside the decomposable class",
                            self.arena.print(c)
                        ),
                        "not decomposable",
                        "see docs/spec-language.md for the decomposable class".into(),
                    ))
                }
            }
        }
        Ok(shape)
    }

    /// Thm. "master" on obligations of the rules' shapes.
    fn classic_value(&mut self, t: Fid, conjuncts: &[Fid], shape: Shape) -> BResult<VExpr> {
        let Shape {
            untils,
            loops,
            safety,
        } = shape;
        let q = self.arena.and(safety);
        if !untils.is_empty() {
            self.reach_avoid(t, conjuncts, &untils, &loops, q)
        } else if !loops.is_empty() {
            self.loop_group(t, &loops, q)
        } else {
            let avoid = self.prop(q);
            let id = self.push(NodeKind::Avoid, t, None, avoid, None)?;
            self.node_of.insert(t, id);
            Ok(VExpr::Value(id))
        }
    }

    fn require_pp_left(&self, until: Fid, left: Fid) -> BResult<()> {
        if self.arena.is_pp(left) {
            return Ok(());
        }
        Err(self.reject(
            ErrorKind::OutsideClass,
            until,
            format!(
                "the left side of `U` is temporal: `{}`",
                self.arena.print(left)
            ),
            "temporal left side of U",
            "the Value Decomposition Rules need a purely propositional left side in `p U q` \
             (and right side in `p R q`); move the temporal part out, e.g. \
             `(G a) U b` is outside the class but `G a & F b` is not"
                .into(),
        ))
    }

    /// Thm. "master" with some untils: one Reach-Avoid node.
    fn reach_avoid(
        &mut self,
        t: Fid,
        conjuncts: &[Fid],
        untils: &[(Fid, Fid, Fid)],
        loops: &[(Fid, Fid)],
        q: Fid,
    ) -> BResult<VExpr> {
        let mut avoid_parts: Vec<Fid> = untils.iter().map(|&(_, qi, _)| qi).collect();
        avoid_parts.push(q);
        for &(ql, rl) in loops {
            let either = self.arena.or([ql, rl]);
            avoid_parts.push(either);
        }
        let avoid_f = self.arena.and(avoid_parts);
        let avoid = self.prop(avoid_f);
        let mut reaches = Vec::with_capacity(untils.len());
        for &(u, _, r) in untils {
            let rest: Vec<Fid> = conjuncts.iter().copied().filter(|&c| c != u).collect();
            let reached = if self.arena.is_pp(r) {
                // weak-AND: V[r ∧ Φ_{-i}] = min(r, V[Φ_{-i}]).
                let rest = self.arena.and(rest);
                let rest_value = if rest == self.arena.tt() {
                    VExpr::Const(1.0)
                } else {
                    self.obligations_value(rest)?
                };
                min(vec![self.prop(r), rest_value])
            } else {
                let mut parts = rest;
                parts.push(r);
                let target = self.arena.and(parts);
                self.value(target)?
            };
            reaches.push(reached);
        }
        let reach = max(reaches);
        let id = self.push(NodeKind::ReachAvoid, t, Some(reach), avoid, None)?;
        self.node_of.insert(t, id);
        Ok(VExpr::Value(id))
    }

    /// Thm. "n-ra-loop": one Reach-Avoid-Loop member per recurrence.
    fn loop_group(&mut self, t: Fid, loops: &[(Fid, Fid)], q: Fid) -> BResult<VExpr> {
        let mut avoid_parts = vec![q];
        for &(ql, rl) in loops {
            let either = self.arena.or([ql, rl]);
            avoid_parts.push(either);
        }
        let avoid_f = self.arena.and(avoid_parts);
        let n = loops.len();
        let base = self.nodes.len();
        if base + n > MAX_NODES {
            return Err(self.too_many(t));
        }
        let group = self.loops.len();
        let members: Vec<NodeId> = (0..n).map(|i| NodeId((base + i) as u32)).collect();
        for (i, &(_, r)) in loops.iter().enumerate() {
            let target = self.arena.and([r, q]);
            let next_member = members[(i + 1) % n];
            let reach = min(vec![
                self.prop(target),
                VExpr::Next(Box::new(VExpr::Value(next_member))),
            ]);
            let avoid = self.prop(avoid_f);
            let id = self.push(NodeKind::ReachAvoidLoop, t, Some(reach), avoid, Some(group))?;
            self.nodes[id.index()].loop_target = Some(self.prop(target));
        }
        self.loops.push(members.clone());
        self.node_of.insert(t, members[0]);
        Ok(VExpr::Value(members[0]))
    }

    /// NEXT rule: unfold every obligation one step,
    /// `t = ∨_k (π_k ∧ X Ψ_k)`, Value `max_k min(π_k, max_a V[Ψ_k])`.
    fn next_value(&mut self, t: Fid) -> BResult<VExpr> {
        let terms = self.expand(t)?;
        // Alternatives with the same next obligations share one Value.
        let mut by_next: Vec<(Fid, Vec<Fid>)> = Vec::new();
        for (pi, next) in terms {
            match by_next.iter_mut().find(|(n, _)| *n == next) {
                Some((_, pis)) => pis.push(pi),
                None => by_next.push((next, vec![pi])),
            }
        }
        let mut alternatives = Vec::with_capacity(by_next.len());
        for (next, pis) in by_next {
            let pi = self.arena.or(pis);
            let nv = match self.value(next)? {
                c @ VExpr::Const(_) => c,
                e => VExpr::Next(Box::new(e)),
            };
            alternatives.push(min(vec![self.prop(pi), nv]));
        }
        Ok(max(alternatives))
    }

    /// One-step unfolding: `f = ∨ (π ∧ X next)`.
    fn expand(&mut self, f: Fid) -> BResult<Vec<(Fid, Fid)>> {
        let tt = self.arena.tt();
        if self.arena.is_pp(f) {
            return Ok(vec![(f, tt)]);
        }
        let out = match self.arena.node(f).clone() {
            Node::Next(p) => vec![(tt, p)],
            Node::Or(cs) => {
                let mut out = Vec::new();
                for &c in cs.iter() {
                    out.extend(self.expand(c)?);
                    self.check_terms(out.len(), f)?;
                }
                out
            }
            Node::And(cs) => {
                let mut acc = vec![(tt, tt)];
                for &c in cs.iter() {
                    let part = self.expand(c)?;
                    self.check_terms(acc.len() * part.len(), f)?;
                    let mut next = Vec::with_capacity(acc.len() * part.len());
                    for &(p1, n1) in &acc {
                        for &(p2, n2) in &part {
                            let p = self.arena.and([p1, p2]);
                            if p != self.arena.ff() {
                                let n = self.arena.and([n1, n2]);
                                next.push((p, n));
                            }
                        }
                    }
                    acc = next;
                }
                acc
            }
            // q U r = r | (q & X (q U r))
            Node::Until(q, r) => {
                let mut out = self.expand(r)?;
                out.push((q, f));
                out
            }
            // G p = p & X G p
            Node::Always(p) => {
                let inner = self.expand(p)?;
                inner
                    .into_iter()
                    .map(|(pi, n)| (pi, self.arena.and([n, f])))
                    .collect()
            }
            Node::True | Node::False | Node::Lit { .. } => vec![(f, tt)],
        };
        Ok(out)
    }

    fn too_many(&self, t: Fid) -> DecomposeError {
        self.reject(
            ErrorKind::TooLarge,
            t,
            format!("the DVG would have more than {MAX_NODES} nodes"),
            "too many Value functions",
            "split the task; N any-order goals need 2^N - 1 nodes".into(),
        )
    }

    fn push(
        &mut self,
        kind: NodeKind,
        formula: Fid,
        reach: Option<VExpr>,
        avoid: VExpr,
        loop_group: Option<usize>,
    ) -> BResult<NodeId> {
        if self.nodes.len() >= MAX_NODES {
            return Err(self.too_many(formula));
        }
        let id = NodeId(self.nodes.len() as u32);
        let mut children = Vec::new();
        if let Some(r) = &reach {
            r.values(&mut children);
        }
        avoid.values(&mut children);
        children.retain(|&c| c != id);
        children.sort_unstable();
        self.nodes.push(DvgNode {
            id,
            kind,
            formula,
            reach,
            avoid,
            children,
            loop_group,
            loop_target: None,
            tableau_reach: None,
        });
        Ok(id)
    }
}

/// `min` with constants folded (`+1` is the unit, `-1` absorbs).
fn min(parts: Vec<VExpr>) -> VExpr {
    lattice(parts, true)
}

/// `max` with constants folded (`-1` is the unit, `+1` absorbs).
fn max(parts: Vec<VExpr>) -> VExpr {
    lattice(parts, false)
}

fn lattice(parts: Vec<VExpr>, is_min: bool) -> VExpr {
    let (unit, zero) = if is_min { (1.0, -1.0) } else { (-1.0, 1.0) };
    let mut flat = Vec::with_capacity(parts.len());
    for p in parts {
        match p {
            VExpr::Min(cs) if is_min => flat.extend(cs),
            VExpr::Max(cs) if !is_min => flat.extend(cs),
            VExpr::Const(c) if c == unit => {}
            VExpr::Const(c) if c == zero => return VExpr::Const(zero),
            other => {
                if !flat.contains(&other) {
                    flat.push(other)
                }
            }
        }
    }
    match flat.len() {
        0 => VExpr::Const(unit),
        1 => flat.pop().unwrap_or(VExpr::Const(unit)),
        _ if is_min => VExpr::Min(flat),
        _ => VExpr::Max(flat),
    }
}
