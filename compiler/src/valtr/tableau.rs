//! Tableau groups: obligations outside the Value Decomposition Rules'
//! shapes, decomposed through their one-step unfolding.
//!
//! The rules need `G` over propositions or `q U r` with propositional
//! `q`, `r`, and a propositional left side of `U`. Formulas people write
//! break that: the scoped patterns `G (q & !r -> (p W r))`, `G (a -> (b U
//! c))`, `(a -> F b) U c`. Their obligations still unfold exactly:
//! `q U r = r | (q & X (q U r))`, `G p = p & X G p`, `X p` reads the next
//! state, so an obligation set Φ is `∨_k (π_k & X Ψ_k)` with π_k
//! propositional (the tableau). Unfolding from Φ until no new set appears
//! gives a finite graph (every Ψ is a conjunction of subformulas). The
//! sets that can come back to Φ — its strongly connected component — make
//! one group of Reach-Avoid nodes that read each other's Values one step
//! ahead; a transition that leaves the group reads the Value of its
//! target, decomposed on its own.
//!
//! **Acceptance.** A run of the tableau satisfies the formula exactly when
//! no until is postponed forever (the standard tableau argument): for each
//! until u of the group, infinitely many transitions do not take u's
//! `q & X (q U r)` branch. That is a generalised Büchi condition; a level
//! counter makes it a Büchi one (the textbook degeneralisation): a member
//! is a set s at level j, waiting for a transition that does not postpone
//! the j-th until; such a transition is *accepting* and moves to level
//! j + 1 (mod the number of untils), any other stays at level j. With no
//! until every transition is accepting. Member (s, j)'s Value is
//!
//! `V = max(R, min(Q, V⁺))`, `R = max_k min(π_k, V⁺[target_k])`
//!
//! with Q the `|` of the propositions of the transitions back to (s, j)
//! itself that are not accepting, and R over every other transition. The
//! exact DP solves the group as a Büchi game of one player: an outer
//! greatest fixed point (from +∞) over the Values read through accepting
//! transitions, inside it a least fixed point (from -1) of all members at
//! once over the Values read through the others (`DvgNode::tableau_reach`).
//! Robustness, not only truth: the graph does not depend on the
//! propositions' values, and min/max commute with every threshold, so the
//! Values are the formula's robustness; the DP is checked against the
//! model checker at every cell in `tests/dp_ground_truth.rs`. VDPPO does
//! not train tableau groups yet.

use rustc_hash::FxHashMap;

use super::{max, min, BResult, Builder, DecomposeError};
use crate::dvg::{NodeId, NodeKind, TableauReach, VExpr};
use crate::logic::{Fid, Node};
use crate::spec::ErrorKind;

/// Most obligation sets one tableau may reach.
pub const MAX_TABLEAU_SETS: usize = 512;

/// One transition of the unfolding: `π & X (then & next)`, with the untils
/// it postpones (sorted, no repeats). After [`Builder::split`], `then` is
/// the propositional part and `next` the temporal obligations, as the
/// Values read them; while unfolding, `then` is `true`.
#[derive(Clone, Debug)]
struct Step {
    pi: Fid,
    then: Fid,
    next: Fid,
    postponed: Vec<Fid>,
}

/// Where a transition of a group member goes.
#[derive(Clone, Copy, Debug)]
enum To {
    /// An obligation set outside the group.
    Exit(Fid),
    /// A member of the group (an index into its members).
    Member { target: usize, accepting: bool },
}

/// One transition of a group member: `π & X (then & to)`.
#[derive(Clone, Copy, Debug)]
struct Move {
    pi: Fid,
    then: Fid,
    to: To,
}

impl Builder {
    /// The Value of obligations `t` through its tableau group.
    pub(super) fn tableau_value(&mut self, t: Fid) -> BResult<VExpr> {
        // Unfold every set reachable from t.
        let mut sets = vec![t];
        let mut index: FxHashMap<Fid, usize> = FxHashMap::default();
        index.insert(t, 0);
        let mut steps: Vec<Vec<Step>> = Vec::new();
        let mut i = 0;
        while i < sets.len() {
            let s = sets[i];
            let unfolded = self.unfold(s)?;
            let mut out = self.split(unfolded, t)?;
            merge_steps(self, &mut out);
            for st in &out {
                if let std::collections::hash_map::Entry::Vacant(slot) = index.entry(st.next) {
                    if sets.len() >= MAX_TABLEAU_SETS {
                        return Err(self.too_many_sets(t));
                    }
                    slot.insert(sets.len());
                    sets.push(st.next);
                }
            }
            steps.push(out);
            i += 1;
        }
        // The group: the sets that can come back to t.
        let n = sets.len();
        let mut back = vec![false; n];
        back[0] = true;
        let mut changed = true;
        while changed {
            changed = false;
            for (a, out) in steps.iter().enumerate() {
                if !back[a] && out.iter().any(|st| back[index[&st.next]]) {
                    back[a] = true;
                    changed = true;
                }
            }
        }
        // The untils the group's transitions postpone: the levels.
        let mut untils: Vec<Fid> = Vec::new();
        for (_, out) in steps.iter().enumerate().filter(|(a, _)| back[*a]) {
            for st in out.iter().filter(|st| back[index[&st.next]]) {
                for &u in &st.postponed {
                    if !untils.contains(&u) {
                        untils.push(u);
                    }
                }
            }
        }
        let levels = untils.len().max(1);
        // Members (set, level) reachable from (t, 0), and their transitions.
        let mut members: Vec<(usize, usize)> = vec![(0, 0)];
        let mut member_index: FxHashMap<(usize, usize), usize> = FxHashMap::default();
        member_index.insert((0, 0), 0);
        let mut moves: Vec<Vec<Move>> = Vec::new();
        let mut k = 0;
        while k < members.len() {
            let (a, j) = members[k];
            let mut out = Vec::new();
            for st in &steps[a] {
                let b = index[&st.next];
                if !back[b] {
                    out.push(Move {
                        pi: st.pi,
                        then: st.then,
                        to: To::Exit(st.next),
                    });
                    continue;
                }
                let accepting = untils.get(j).is_none_or(|u| !st.postponed.contains(u));
                let level = if accepting { (j + 1) % levels } else { j };
                let target = match member_index.get(&(b, level)) {
                    Some(&m) => m,
                    None => {
                        if members.len() >= MAX_TABLEAU_SETS {
                            return Err(self.too_many_sets(t));
                        }
                        member_index.insert((b, level), members.len());
                        members.push((b, level));
                        members.len() - 1
                    }
                };
                out.push(Move {
                    pi: st.pi,
                    then: st.then,
                    to: To::Member { target, accepting },
                });
            }
            moves.push(out);
            k += 1;
        }
        // Values of the transitions that leave the group, decomposed first
        // (children before the members), by tableau groups too: their
        // one-step unfoldings cannot come back here, where the rules'
        // sub-obligations could.
        self.tableau_depth += 1;
        let exits = self.exit_values(&moves);
        self.tableau_depth -= 1;
        let exits = exits?;
        // Entry nodes: who reads a member through an accepting transition,
        // or from outside the group, reads its entry (see the module doc).
        let mut entry_of: Vec<Option<usize>> = vec![None; members.len()];
        let mut entries: Vec<usize> = Vec::new();
        let mut need_entry = |k: usize, entry_of: &mut Vec<Option<usize>>| {
            if entry_of[k].is_none() {
                entry_of[k] = Some(entries.len());
                entries.push(k);
            }
        };
        need_entry(0, &mut entry_of);
        for mv in moves.iter().flatten() {
            if let To::Member {
                target,
                accepting: true,
            } = mv.to
            {
                need_entry(target, &mut entry_of);
            }
        }
        let base = self.nodes.len();
        if base + members.len() + entries.len() > super::MAX_NODES {
            return Err(self.too_many(t));
        }
        let group = self.loops.len();
        let ids: Vec<NodeId> = (0..members.len())
            .map(|k| NodeId((base + k) as u32))
            .collect();
        let entry_id = |k: usize| entry_of[k].map(|e| NodeId((base + members.len() + e) as u32));
        for (k, &(a, _)) in members.iter().enumerate() {
            let mut stays = Vec::new();
            // Exits and accepting transitions first: the executive takes the
            // first of equal alternatives. The runtime's reach reads
            // entries where the solver's reads the members themselves.
            let (mut firm, mut firm_solver, mut pending) = (Vec::new(), Vec::new(), Vec::new());
            for mv in &moves[k] {
                let pi = self.prop(mv.pi);
                let then = self.prop(mv.then);
                let ahead = |e: VExpr| match min(vec![then.clone(), e]) {
                    c @ VExpr::Const(_) => c,
                    e => VExpr::Next(Box::new(e)),
                };
                match mv.to {
                    To::Exit(f) => {
                        let e = min(vec![pi, ahead(exits[&f].clone())]);
                        firm.push(e.clone());
                        firm_solver.push(e);
                    }
                    To::Member {
                        target,
                        accepting: false,
                    } if target == k && mv.then == self.arena.tt() => stays.push(mv.pi),
                    To::Member {
                        target,
                        accepting: false,
                    } => pending.push(min(vec![pi, ahead(VExpr::Value(ids[target]))])),
                    To::Member {
                        target,
                        accepting: true,
                    } => {
                        let entry = entry_id(target).unwrap_or(ids[target]);
                        firm.push(min(vec![pi.clone(), ahead(VExpr::Value(entry))]));
                        firm_solver.push(min(vec![pi, ahead(VExpr::Value(ids[target]))]));
                    }
                }
            }
            let split = TableauReach {
                accepting: max(firm_solver),
                pending: max(pending.clone()),
            };
            firm.extend(pending);
            let stay = self.arena.or(stays);
            let avoid = self.prop(stay);
            let id = self.push(
                NodeKind::ReachAvoid,
                sets[a],
                Some(max(firm)),
                avoid,
                Some(group),
            )?;
            self.nodes[id.index()].tableau_reach = Some(split);
        }
        self.loops.push(ids.clone());
        for &k in &entries {
            let (a, level) = members[k];
            let id = self.push(
                NodeKind::ReachAvoid,
                sets[a],
                Some(VExpr::Value(ids[k])),
                VExpr::Const(-1.0),
                None,
            )?;
            if level == 0 {
                self.node_of.entry(sets[a]).or_insert(id);
            }
        }
        let root = entry_id(0).unwrap_or(ids[0]);
        Ok(VExpr::Value(root))
    }

    fn exit_values(&mut self, moves: &[Vec<Move>]) -> BResult<FxHashMap<Fid, VExpr>> {
        let mut exits: FxHashMap<Fid, VExpr> = FxHashMap::default();
        for mv in moves.iter().flatten() {
            if let To::Exit(f) = mv.to {
                if exits.contains_key(&f) {
                    continue;
                }
                let v = if f == self.arena.tt() {
                    VExpr::Const(1.0)
                } else {
                    self.obligations_value(f)?
                };
                exits.insert(f, v);
            }
        }
        Ok(exits)
    }

    fn too_many_sets(&self, t: Fid) -> DecomposeError {
        self.reject(
            ErrorKind::TooLarge,
            t,
            format!(
                "the one-step unfolding of `{}` reaches more than {MAX_TABLEAU_SETS} \
                 obligation sets",
                self.arena.print(t)
            ),
            "too many obligation sets",
            "split the task, or write the scoped pattern with fewer nested untils".into(),
        )
    }

    /// Each transition's next obligations as the Values read them: their
    /// disjunctive normal form, one transition per alternative `then &
    /// next` (propositions, temporal conjuncts).
    fn split(&mut self, steps: Vec<Step>, t: Fid) -> BResult<Vec<Step>> {
        let mut out = Vec::with_capacity(steps.len());
        for st in steps {
            for (props, temporal) in self.dnf(st.next)? {
                let then = self.arena.and(props);
                if then == self.arena.ff() {
                    continue;
                }
                let next = self.arena.and(temporal);
                out.push(Step {
                    pi: st.pi,
                    then,
                    next,
                    postponed: st.postponed.clone(),
                });
                self.check_terms(out.len(), t)?;
            }
        }
        Ok(out)
    }

    /// The tableau of `f`: `f = ∨ (π & X next)`, each transition with the
    /// untils it postpones. Unlike the NEXT rule's expansion, the left side
    /// of `U` may be temporal.
    fn unfold(&mut self, f: Fid) -> BResult<Vec<Step>> {
        let tt = self.arena.tt();
        let propositional = Step {
            pi: f,
            then: tt,
            next: tt,
            postponed: Vec::new(),
        };
        if self.arena.is_pp(f) {
            return Ok(vec![propositional]);
        }
        let out = match self.arena.node(f).clone() {
            Node::Next(p) => vec![Step {
                pi: tt,
                then: tt,
                next: p,
                postponed: Vec::new(),
            }],
            Node::Or(cs) => {
                let mut out = Vec::new();
                for &c in cs.iter() {
                    out.extend(self.unfold(c)?);
                    self.check_terms(out.len(), f)?;
                }
                out
            }
            Node::And(cs) => {
                let mut acc = vec![Step {
                    pi: tt,
                    then: tt,
                    next: tt,
                    postponed: Vec::new(),
                }];
                for &c in cs.iter() {
                    let part = self.unfold(c)?;
                    self.check_terms(acc.len() * part.len(), f)?;
                    let mut next = Vec::with_capacity(acc.len() * part.len());
                    for x in &acc {
                        for y in &part {
                            let pi = self.arena.and([x.pi, y.pi]);
                            if pi == self.arena.ff() {
                                continue;
                            }
                            let n = self.arena.and([x.next, y.next]);
                            let mut postponed = x.postponed.clone();
                            postponed.extend_from_slice(&y.postponed);
                            postponed.sort_unstable();
                            postponed.dedup();
                            next.push(Step {
                                pi,
                                then: tt,
                                next: n,
                                postponed,
                            });
                        }
                    }
                    merge_steps(self, &mut next);
                    acc = next;
                }
                acc
            }
            // q U r = r | (q & X (q U r)): the second branch postpones it.
            Node::Until(q, r) => {
                let mut out = self.unfold(r)?;
                for st in self.unfold(q)? {
                    let next = self.arena.and([st.next, f]);
                    let mut postponed = st.postponed;
                    postponed.push(f);
                    postponed.sort_unstable();
                    postponed.dedup();
                    out.push(Step {
                        pi: st.pi,
                        then: tt,
                        next,
                        postponed,
                    });
                }
                self.check_terms(out.len(), f)?;
                out
            }
            // G p = p & X G p
            Node::Always(p) => {
                let mut out = self.unfold(p)?;
                for st in &mut out {
                    st.next = self.arena.and([st.next, f]);
                }
                out
            }
            Node::True | Node::False | Node::Lit { .. } => vec![propositional],
        };
        Ok(out)
    }
}

/// Transitions with the same target and the same postponed untils are one
/// transition on the `|` of their propositions.
fn merge_steps(b: &mut Builder, steps: &mut Vec<Step>) {
    let mut merged: Vec<Step> = Vec::with_capacity(steps.len());
    for st in steps.drain(..) {
        match merged
            .iter_mut()
            .find(|m| m.next == st.next && m.then == st.then && m.postponed == st.postponed)
        {
            Some(m) => m.pi = b.arena.or([m.pi, st.pi]),
            None => merged.push(st),
        }
    }
    *steps = merged;
}
