//! The loop members' Bellman operators (`ppo::LoopOperator`) on a
//! corridor whose recurrence Value is known in closed form: `G F a & G F
//! b` holds from a cell exactly when both targets can be reached from it
//! and from each other — everywhere without the wall between them,
//! nowhere with it. Each operator's fixed point is found by value
//! iteration through `bellman_targets` itself (one-step sequences, the
//! best of the three moves), then read two ways: its sign against the
//! closed form, and the greedy policy's behaviour under the executive's
//! rule (at the member's target, move on to the next member).

use dvg_train::ppo::{bellman_targets, End, LoopOperator, Sequence};
use dvgc::dvg::NodeKind;

/// Cells `0..LEN`; `a` at cell 1, `b` at cell `LEN − 2`.
const LEN: usize = 13;
const TARGETS: [usize; 2] = [1, LEN - 2];

struct Corridor {
    /// An impassable cell between the targets.
    wall: Option<usize>,
    /// The dense target predicate (+1 inside, else −0.1 − 0.9·d/9.5, as
    /// the double integrator's), else sparse ±1.
    dense: bool,
}

impl Corridor {
    fn step(&self, c: usize, mv: usize) -> usize {
        let to = match mv {
            0 => c.saturating_sub(1),
            1 => c,
            _ => (c + 1).min(LEN - 1),
        };
        if Some(to) == self.wall {
            c
        } else {
            to
        }
    }

    fn r(&self, member: usize, c: usize) -> f32 {
        let d = c.abs_diff(TARGETS[member]) as f32;
        match (d == 0.0, self.dense) {
            (true, _) => 1.0,
            (false, true) => (-0.1 - 0.9 * d / 9.5).max(-1.0),
            (false, false) => -1.0,
        }
    }

    /// Member `m`'s one-step target at cell `c` moving `mv`, given the
    /// Values `v` (safety `q` holds everywhere).
    fn backup(&self, v: &[Vec<f32>; 2], m: usize, c: usize, mv: usize, op: LoopOperator) -> f32 {
        let to = self.step(c, mv);
        bellman_targets(
            &Sequence {
                kind: NodeKind::ReachAvoidLoop,
                r: &[self.r(m, c)],
                q: &[1.0],
                v: &[v[m][c], v[m][to]],
                vnext: &[v[1 - m][to]],
                end: &[End::No],
                last: &[0.0],
            },
            GAMMA,
            1.0,
            op,
        )[0]
    }

    /// Both members' Values: value iteration to the fixed point (both
    /// operators are `max(γ, γ_B)`-contractions: 20 000 sweeps at
    /// γ = 0.998 leave less than e⁻⁴⁰ of the start).
    fn values(&self, op: LoopOperator) -> [Vec<f32>; 2] {
        let mut v = [vec![0.0f32; LEN], vec![0.0f32; LEN]];
        for _ in 0..20_000 {
            let next: [Vec<f32>; 2] = [0, 1].map(|m| {
                (0..LEN)
                    .map(|c| {
                        (0..3)
                            .map(|mv| self.backup(&v, m, c, mv, op))
                            .fold(f32::MIN, f32::max)
                    })
                    .collect()
            });
            v = next;
        }
        v
    }

    /// How many times the greedy policy enters each target in `steps`
    /// steps from cell `start`, pursuing `a` first.
    fn greedy_visits(&self, op: LoopOperator, start: usize, steps: usize) -> [usize; 2] {
        let v = self.values(op);
        let (mut c, mut m) = (start, 0);
        let mut visits = [0, 0];
        for _ in 0..steps {
            if self.r(m, c) > 0.0 {
                visits[m] += 1;
                m = 1 - m;
            }
            // The first of equal moves: staying is move 1, so ties
            // between staying and moving count against cycling.
            let best = (0..3)
                .map(|mv| (mv, self.backup(&v, m, c, mv, op)))
                .fold((1, f32::MIN), |b, x| if x.1 > b.1 { x } else { b });
            c = self.step(c, best.0);
        }
        visits
    }
}

const GAMMA: f32 = 0.998;
const TRANSITION: LoopOperator = LoopOperator::Transition {
    gamma: 0.8,
    wait: 1.0,
};
/// Waiting safely worth −0.5, a crash −1.
const TRANSITION_HALF_WAIT: LoopOperator = LoopOperator::Transition {
    gamma: 0.8,
    wait: 0.5,
};

fn free_cells(corridor: &Corridor) -> impl Iterator<Item = usize> + '_ {
    (0..LEN).filter(move |&c| Some(c) != corridor.wall)
}

/// The transition-paid operator's Values have the recurrence Value's
/// sign at every cell and member, sparse or dense, wall or not; the
/// paper's does not with the wall (dwelling in `a` is worth 1).
#[test]
fn the_transition_operator_has_the_recurrence_values_sign() {
    for dense in [false, true] {
        for wall in [None, Some(6)] {
            let corridor = Corridor { wall, dense };
            for op in [TRANSITION, TRANSITION_HALF_WAIT] {
                let v = corridor.values(op);
                let satisfiable = wall.is_none();
                for (m, member) in v.iter().enumerate() {
                    for c in free_cells(&corridor) {
                        assert_eq!(
                            member[c] > 0.0,
                            satisfiable,
                            "{op:?}, dense {dense}, wall {wall:?}, member {m}, cell {c}: {}",
                            member[c]
                        );
                    }
                }
            }
        }
    }
    let walled = Corridor {
        wall: Some(6),
        dense: false,
    };
    let paper = walled.values(LoopOperator::Paper);
    assert!(
        paper[0][TARGETS[0]] > 0.9,
        "the paper's operator scores dwelling in `a` as satisfied: {}",
        paper[0][TARGETS[0]]
    );
}

/// Without the wall the transition-paid operator's greedy policy patrols:
/// each target entered again and again in 200 steps (legs of 10 cells,
/// so at most 10 entries each), though waiting earns nothing. (So does
/// the paper's here, where the executive moves on at each target; its
/// dwelling shows where a target cannot be dwelt in, Delivery's jumping
/// ones, docs/design.md.)
#[test]
fn the_transition_operators_greedy_policy_patrols() {
    for dense in [false, true] {
        let corridor = Corridor { wall: None, dense };
        for op in [TRANSITION, TRANSITION_HALF_WAIT] {
            let visits = corridor.greedy_visits(op, 5, 200);
            assert!(
                visits[0] >= 9 && visits[1] >= 9,
                "{op:?}, dense {dense}: visits {visits:?}"
            );
        }
    }
}
