//! A Büchi automaton of a normal-form formula, built from the formula by
//! the textbook tableau (never written by hand per spec): the automaton
//! that the LCRL baseline takes the product of the environment with, the
//! automaton state appended to the observation and +1 on accepting
//! transitions.
//!
//! **Construction.** A state is a set of obligations (normal-form
//! formulas to hold from now on) and a level. Expanding a set rewrites
//! each obligation by its one-step unfolding — `φ U ψ = ψ ∨ (φ ∧ X(φ U
//! ψ))`, `G φ = φ ∧ X G φ`, `X φ` moves φ to the next set — and splits on
//! every `∨`, so a set becomes a list of branches, each a conjunction of
//! literals (the transition's guard), the next set, and the untils it
//! postponed. A run satisfies the formula exactly when no until is
//! postponed forever (for each until, infinitely many transitions do not
//! postpone it: a generalised Büchi condition); a level counter makes it
//! a Büchi one: at level j a transition that does not postpone the j-th
//! until moves to level j + 1 (mod the number of untils) and is
//! *accepting*; infinitely many accepting transitions visit every level
//! infinitely often, so every until is fulfilled infinitely often. With
//! no until every transition is accepting.
//!
//! **Literals** are atoms, as in the normal form: a guard holds at a
//! position when each of its literals' robustness is `> 0` (`a` when the
//! proposition is positive, `!a` when it is negative; at 0 neither). That
//! is the binarisation of the predicates, and since min and max commute
//! with `> 0`, the automaton accepts a lasso exactly when the formula's
//! robustness there is positive (checked against the lasso evaluator on
//! random formulas, `tests/buchi.rs`).
//!
//! The automaton is nondeterministic (a `∨` gives several transitions
//! under overlapping guards); in the product the agent picks the
//! transition, which is exact in the deterministic simulators (every
//! future is the agent's choice).

use std::collections::{BTreeSet, HashMap};

use super::{Arena, Fid, Node};

/// Most states one automaton may have.
pub const MAX_STATES: usize = 1 << 14;
/// Most transitions one set's expansion may branch into.
pub const MAX_BRANCHES: usize = 1 << 12;

/// A literal: proposition `ap`, negated or not.
pub type Literal = (u32, bool);

/// One transition of a state: when every literal of `guard` holds, go to
/// state `to`; `accepting` counts towards acceptance.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Transition {
    pub guard: Vec<Literal>,
    pub to: usize,
    pub accepting: bool,
}

/// A Büchi automaton (state 0 is the initial one).
#[derive(Clone, Debug)]
pub struct Buchi {
    /// Per state, its transitions (none: a dead end).
    pub transitions: Vec<Vec<Transition>>,
    /// Per state, its obligations and level (for display).
    pub states: Vec<(Vec<Fid>, usize)>,
    /// The untils of the acceptance condition, one level each.
    pub untils: Vec<Fid>,
}

/// Why no automaton was built.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
pub enum BuchiError {
    #[error("the automaton outgrows {MAX_STATES} states")]
    TooManyStates,
    #[error("one state's expansion outgrows {MAX_BRANCHES} transitions")]
    TooManyBranches,
}

/// One branch of a set's expansion.
#[derive(Clone, Debug, Default)]
struct Branch {
    lits: BTreeSet<Literal>,
    next: BTreeSet<Fid>,
    postponed: BTreeSet<Fid>,
    done: BTreeSet<Fid>,
}

impl Buchi {
    /// The automaton of formula `f` of `arena`.
    pub fn of(arena: &Arena, f: Fid) -> Result<Buchi, BuchiError> {
        let mut untils = Vec::new();
        collect_untils(arena, f, &mut untils, &mut BTreeSet::new());
        let levels = untils.len().max(1);
        let start: Vec<Fid> = vec![f];
        let mut index: HashMap<(Vec<Fid>, usize), usize> = HashMap::new();
        index.insert((start.clone(), 0), 0);
        let mut states = vec![(start, 0usize)];
        let mut transitions = Vec::new();
        let mut expansions: HashMap<Vec<Fid>, Vec<Branch>> = HashMap::new();
        let mut i = 0;
        while i < states.len() {
            let (set, level) = states[i].clone();
            if !expansions.contains_key(&set) {
                let b = expand(arena, &set)?;
                expansions.insert(set.clone(), b);
            }
            let mut out = Vec::new();
            for b in &expansions[&set] {
                let advances = untils.get(level).is_none_or(|u| !b.postponed.contains(u));
                let next_level = if advances {
                    (level + 1) % levels
                } else {
                    level
                };
                let next: Vec<Fid> = b.next.iter().copied().collect();
                let key = (next, next_level);
                let to = match index.get(&key) {
                    Some(&t) => t,
                    None => {
                        if states.len() >= MAX_STATES {
                            return Err(BuchiError::TooManyStates);
                        }
                        index.insert(key.clone(), states.len());
                        states.push(key);
                        states.len() - 1
                    }
                };
                out.push(Transition {
                    guard: b.lits.iter().copied().collect(),
                    to,
                    accepting: advances,
                });
            }
            transitions.push(out);
            i += 1;
        }
        Ok(Buchi {
            transitions,
            states,
            untils,
        })
    }

    pub fn num_states(&self) -> usize {
        self.transitions.len()
    }

    pub fn num_transitions(&self) -> usize {
        self.transitions.iter().map(Vec::len).sum()
    }

    /// Whether the guard holds where `holds(ap, neg)` says which literals
    /// do.
    pub fn guard_holds(guard: &[Literal], holds: impl Fn(u32, bool) -> bool) -> bool {
        guard.iter().all(|&(ap, neg)| holds(ap, neg))
    }

    /// Whether the automaton accepts the lasso of `len` positions (after
    /// position `len - 1` comes `loop_start`) on which literal `(ap, neg)`
    /// holds at position `t` when `holds(t, ap, neg)`: some run from the
    /// initial state reaches a cycle of the product that takes an
    /// accepting transition.
    pub fn accepts_lasso(
        &self,
        len: usize,
        loop_start: usize,
        holds: impl Fn(usize, u32, bool) -> bool,
    ) -> bool {
        if len == 0 || loop_start >= len {
            return false;
        }
        let q = self.num_states();
        let succ = |t: usize| if t + 1 < len { t + 1 } else { loop_start };
        // Product edges: (t, state) -> (succ t, to), with acceptance.
        let node = |t: usize, s: usize| t * q + s;
        let mut edges: Vec<Vec<(usize, bool)>> = vec![Vec::new(); len * q];
        for t in 0..len {
            for (s, out) in self.transitions.iter().enumerate() {
                for tr in out {
                    if Self::guard_holds(&tr.guard, |ap, neg| holds(t, ap, neg)) {
                        edges[node(t, s)].push((node(succ(t), tr.to), tr.accepting));
                    }
                }
            }
        }
        let reach = |from: usize| {
            let mut seen = vec![false; len * q];
            let mut stack = vec![from];
            seen[from] = true;
            while let Some(v) = stack.pop() {
                for &(w, _) in &edges[v] {
                    if !seen[w] {
                        seen[w] = true;
                        stack.push(w);
                    }
                }
            }
            seen
        };
        let reachable = reach(node(0, 0));
        (0..len * q).filter(|&v| reachable[v]).any(|v| {
            edges[v]
                .iter()
                .any(|&(w, accepting)| accepting && reach(w)[v])
        })
    }
}

/// The untils of `f`, each once, in the order first met.
fn collect_untils(arena: &Arena, f: Fid, out: &mut Vec<Fid>, seen: &mut BTreeSet<Fid>) {
    if !seen.insert(f) {
        return;
    }
    match arena.node(f) {
        Node::True | Node::False | Node::Lit { .. } => {}
        Node::And(cs) | Node::Or(cs) => {
            for &c in cs.iter() {
                collect_untils(arena, c, out, seen);
            }
        }
        Node::Next(g) | Node::Always(g) => collect_untils(arena, *g, out, seen),
        Node::Until(a, b) => {
            out.push(f);
            collect_untils(arena, *a, out, seen);
            collect_untils(arena, *b, out, seen);
        }
    }
}

/// The branches of a set: every way to meet its obligations now.
fn expand(arena: &Arena, set: &[Fid]) -> Result<Vec<Branch>, BuchiError> {
    let mut out = Vec::new();
    let mut work = vec![(set.to_vec(), Branch::default())];
    while let Some((mut todo, mut b)) = work.pop() {
        let mut alive = true;
        while let Some(f) = todo.pop() {
            if !b.done.insert(f) {
                continue;
            }
            match arena.node(f) {
                Node::True => {}
                Node::False => {
                    alive = false;
                    break;
                }
                Node::Lit { ap, neg } => {
                    b.lits.insert((*ap, *neg));
                }
                Node::And(cs) => todo.extend(cs.iter().copied()),
                Node::Or(cs) => {
                    // One branch per disjunct; this one takes the first.
                    for &c in cs.iter().skip(1) {
                        let mut t = todo.clone();
                        t.push(c);
                        work.push((t, b.clone()));
                    }
                    todo.push(cs[0]);
                }
                Node::Next(g) => {
                    b.next.insert(*g);
                }
                Node::Always(g) => {
                    todo.push(*g);
                    b.next.insert(f);
                }
                Node::Until(l, r) => {
                    // Postpone: `l & X (l U r)`; or fulfil now: `r`.
                    let mut t = todo.clone();
                    t.push(*l);
                    let mut p = b.clone();
                    p.next.insert(f);
                    p.postponed.insert(f);
                    work.push((t, p));
                    todo.push(*r);
                }
            }
            if out.len() + work.len() > MAX_BRANCHES {
                return Err(BuchiError::TooManyBranches);
            }
        }
        if alive {
            out.push(b);
        }
    }
    Ok(out)
}
