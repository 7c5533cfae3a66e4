//! The LCRL baseline's product of the simulator with a Büchi automaton of
//! the spec (`dvgc::logic::buchi`, built from the formula by the tableau,
//! so every spec the compiler accepts has one): the learner sees the
//! automaton state as a one-hot beside the state, and is paid on
//! accepting transitions.
//!
//! **Labels.** A transition's guard reads the declared propositions at
//! the state the simulator has just reached, binarised at 0 (a literal
//! `a` holds when the proposition's value is `> 0`, `!a` when `< 0`), as
//! the authors binarise their predicates. The automaton state shown with
//! `x_t` has read `x_0 … x_t`, so the transition an action pays for is
//! the one its own next state enables.
//!
//! **Nondeterminism.** The tableau automaton is nondeterministic (a
//! disjunction gives several transitions under overlapping guards; `F a`
//! may always postpone). LCRL resolves it by letting the learner choose
//! (its ε-actions); here the choice among the enabled moves is the
//! critic's: the move with the largest `(1 − γ)·accepting + γ·V(x', q')`,
//! the Bellman-optimal choice, with a uniform one with probability ε
//! during training so every branch is tried. No enabled move means the
//! automaton rejected the run: the episode ends there (a non-accepting
//! sink is worth 0).
//!
//! **Reward.** `1 − γ` on every accepting transition (LCRL's +1, scaled so
//! a return lies in [0, 1], where the critic's clamp holds it).

use dvgc::dvg::Dvg;
use dvgc::logic::buchi::Buchi;

use super::TrainError;

/// One enabled move of the automaton.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Move {
    pub to: usize,
    pub accepting: bool,
}

/// The automaton the product runs.
#[derive(Clone, Debug)]
pub struct Product {
    buchi: Buchi,
}

impl Product {
    /// The automaton of the spec's normal-form formula.
    pub fn of(dvg: &Dvg) -> Result<Self, TrainError> {
        let buchi = Buchi::of(&dvg.arena, dvg.formula).map_err(|e| {
            TrainError::Config(format!(
                "algo = \"lcrl\" needs a Büchi automaton of the spec, and {e}; use a smaller spec or another learner"
            ))
        })?;
        Ok(Product { buchi })
    }

    /// Automaton states (the width of the one-hot).
    pub fn states(&self) -> usize {
        self.buchi.num_states()
    }

    /// The initial state, before the first position is read.
    pub const START: usize = 0;

    /// The moves from state `q` enabled where the declared propositions
    /// take values `aps`, each distinct `(to, accepting)` once, in the
    /// automaton's transition order.
    pub fn moves(&self, q: usize, aps: &[f32]) -> Vec<Move> {
        let holds = |ap: u32, neg: bool| {
            let v = aps.get(ap as usize).copied().unwrap_or(f32::NAN);
            if neg {
                v < 0.0
            } else {
                v > 0.0
            }
        };
        let mut out: Vec<Move> = Vec::new();
        for t in self.buchi.transitions.get(q).into_iter().flatten() {
            if Buchi::guard_holds(&t.guard, holds) {
                let m = Move {
                    to: t.to,
                    accepting: t.accepting,
                };
                if !out.contains(&m) {
                    out.push(m);
                }
            }
        }
        out
    }
}

/// The reward of a move.
pub fn reward(m: Move, gamma: f32) -> f32 {
    if m.accepting {
        1.0 - gamma
    } else {
        0.0
    }
}

/// The move with the largest `reward + γ·V(x', to)`, `values[k]` the
/// critic at the next state in move `k`'s automaton state; ties go to the
/// first. `None` when there is no move.
pub fn best(moves: &[Move], values: &[f32], gamma: f32) -> Option<usize> {
    let score = |k: usize| reward(moves[k], gamma) + gamma * values.get(k).copied().unwrap_or(0.0);
    (0..moves.len()).reduce(|b, k| if score(k) > score(b) { k } else { b })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Breadth 2: `G !oob & G !obstacles & F target0 & F target1`, the
    /// declared propositions in that order.
    fn breadth2() -> Product {
        let text = dvgc::gen::spec_text(dvgc::gen::Family::Breadth, 2).unwrap();
        let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("b2", text)).unwrap();
        assert_eq!(spec.aps.len(), 4);
        Product::of(&dvg).unwrap()
    }

    /// Values of `[oob, obstacles, target0, target1]`: safe, targets as given.
    fn safe(t0: f32, t1: f32) -> [f32; 4] {
        [-1.0, -1.0, t0, t1]
    }

    /// Read by hand: safe with no target postpones both (one move, not
    /// accepting, a self-loop once the obligations are split); `target0` alone allows fulfilling
    /// `F target0` or postponing it; both at once can leave no until, a
    /// state from which every move is accepting; a value of
    /// exactly 0 makes neither literal hold, as with both false.
    #[test]
    fn moves_follow_the_binarised_labels() {
        let p = breadth2();
        let none = p.moves(Product::START, &safe(-1.0, -1.0));
        assert_eq!(none.len(), 1, "only postponing both: {none:?}");
        assert!(!none[0].accepting);
        // The start state is the formula itself; postponing leads to its
        // obligations, where postponing again stays.
        let waiting = none[0].to;
        let again = p.moves(waiting, &safe(-1.0, -1.0));
        assert_eq!(
            again,
            vec![Move {
                to: waiting,
                accepting: false
            }]
        );
        let a = p.moves(Product::START, &safe(1.0, -1.0));
        assert!(a.len() >= 2, "fulfil F target0 or postpone it: {a:?}");
        let both = p.moves(Product::START, &safe(1.0, 1.0));
        // Nothing left to do: with no target in sight, every move from
        // there and from where it leads is accepting (the levels cycle).
        let accepts_all = |q: usize| {
            let out = p.moves(q, &safe(-1.0, -1.0));
            !out.is_empty() && out.iter().all(|n| n.accepting)
        };
        let finished: Vec<Move> = both
            .iter()
            .copied()
            .filter(|m| {
                accepts_all(m.to)
                    && p.moves(m.to, &safe(-1.0, -1.0))
                        .iter()
                        .all(|n| accepts_all(n.to))
            })
            .collect();
        assert_eq!(finished.len(), 1, "{both:?}");
        assert_eq!(p.moves(Product::START, &safe(0.0, 0.0)), none);
    }

    /// Leaving the arena (`oob` > 0) or touching an obstacle leaves no
    /// move: the automaton rejects.
    #[test]
    fn a_violated_safety_leaves_no_move() {
        let p = breadth2();
        assert!(p.moves(Product::START, &[1.0, -1.0, 1.0, 1.0]).is_empty());
        assert!(p.moves(Product::START, &[-1.0, 1.0, 1.0, 1.0]).is_empty());
        assert!(p.moves(Product::START, &[-1.0, 0.0, -1.0, -1.0]).is_empty());
    }

    #[test]
    fn best_pays_now_and_later() {
        let m = |to, accepting| Move { to, accepting };
        let moves = [m(0, false), m(1, true), m(2, false)];
        // γ = 0.9: 0.9·0.5 = 0.45; 0.1 + 0.9·0.3 = 0.37; 0.9·0.6 = 0.54.
        assert_eq!(best(&moves, &[0.5, 0.3, 0.6], 0.9), Some(2));
        assert_eq!(best(&moves, &[0.5, 0.5, 0.5], 0.9), Some(1));
        // Ties go to the first.
        assert_eq!(best(&moves[..1], &[0.2], 0.9), Some(0));
        assert_eq!(best(&[m(3, false), m(4, false)], &[0.2, 0.2], 0.9), Some(0));
        assert_eq!(best(&[], &[], 0.9), None);
    }
}
