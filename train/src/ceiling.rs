//! Which evaluation starts of a DoubleInt task can avoid a crash at all:
//! the ceiling of every policy's success rate, decided by search over the
//! simulator's own dynamics (nothing learned takes part).
//!
//! The authors' initial states — agents uniform in ±4.7, velocities
//! uniform in ±vel_max, rejected only where a safety predicate fails *at*
//! t = 0 — include starts where an agent already flies too fast at the
//! arena's edge, or two agents start too close and closing, for any
//! command to stop the crash a few steps later. Those starts count in the
//! 256 an evaluation scores, so they cap its success whatever a policy
//! learned. Each start gets one verdict:
//!
//! - **doomed**: every command sequence of one agent on its own (9^k), of
//!   one pair on its own (81^k) or of the whole team ends in a crash
//!   within the search depth. More agents only add ways to crash, so an
//!   agent or a pair doomed on its own dooms the team.
//! - **avoidable**: a command sequence was found after which every agent
//!   commanding zero velocity provably never crashes ([`holds_forever`]).
//! - **undecided**: neither, within the search depth and node budget.
//!
//! The ceiling of a set of starts is `1 − doomed / starts`; it is exact
//! when no start is undecided. `dvgc eval` reports the doomed starts of
//! its evaluation set ([`doomed`]); `bench/ceiling` those of every team
//! size and both evaluation sets, with a picture.

use dvg_sim::double_int::{
    obstacle_clearance, step_agents, Batch, DoubleInt, ACC_MAX, ACTIONS_PER_AGENT, ARENA, COLLIDE,
    DT, RADIUS, VEL_MAX,
};

/// Slack (metres) every bound of [`holds_forever`] keeps, against f32
/// rounding between the closed form and the simulator's steps.
const SLACK: f32 = 1e-3;

/// The search `dvgc eval` and `bench/ceiling` run: depth 6 (from full
/// speed an agent stops within 3 steps), at most 200 000 states visited
/// per group (about 0.1 s).
pub const SEARCH: Search = Search {
    depth: 6,
    budget: 200_000,
};

/// Of a batch of DoubleInt starts, how many are doomed ([`judge`] with
/// [`SEARCH`] on each; an undecided start counts as not doomed, so the
/// ceiling stays a bound).
pub fn doomed(start: &Batch, agents: usize) -> usize {
    (0..start.envs)
        .filter(|&e| matches!(judge(start, e, agents, SEARCH), Verdict::Doomed { .. }))
        .count()
}

/// What the search says of one start.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// No command sequence avoids a crash; `members` (a bit per agent) is
    /// the first group shown to be doomed on its own: one agent, a pair,
    /// or the whole team.
    Doomed { members: u8 },
    /// A command sequence that never crashes exists.
    Avoidable,
    /// Neither within the search's depth and budget.
    Undecided,
}

/// How far and how wide the search looks.
#[derive(Clone, Copy, Debug)]
pub struct Search {
    /// Steps of commands searched before the agents must hold.
    pub depth: usize,
    /// Most states visited per group (one agent, a pair, the team).
    pub budget: usize,
}

/// The outcome of searching one group from one state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Outcome {
    /// Some sequence reaches a state from which holding never crashes.
    Safe,
    /// Every sequence crashes within the depth.
    Crashes,
    /// Neither shown.
    Unknown,
}

/// The verdict on environment `e` of `start`, a batch of `agents`-agent
/// DoubleInt starts (at most 8 agents: one bit each).
pub fn judge(start: &Batch, e: usize, agents: usize, search: Search) -> Verdict {
    let group = |members: &[usize]| -> Outcome {
        let m = members.len();
        let env = DoubleInt::new(m, 0);
        let b = Batch {
            envs: 1,
            px: members.iter().map(|&i| start.px[e * agents + i]).collect(),
            py: members.iter().map(|&i| start.py[e * agents + i]).collect(),
            vx: members.iter().map(|&i| start.vx[e * agents + i]).collect(),
            vy: members.iter().map(|&i| start.vy[e * agents + i]).collect(),
        };
        let mut budget = search.budget;
        explore(&env, &b, search.depth, &mut budget)
    };
    for i in 0..agents {
        if group(&[i]) == Outcome::Crashes {
            return Verdict::Doomed { members: 1 << i };
        }
    }
    for i in 0..agents {
        for k in i + 1..agents {
            if group(&[i, k]) == Outcome::Crashes {
                return Verdict::Doomed {
                    members: (1 << i) | (1 << k),
                };
            }
        }
    }
    let all: Vec<usize> = (0..agents).collect();
    match group(&all) {
        Outcome::Safe => Verdict::Avoidable,
        Outcome::Crashes => Verdict::Doomed {
            members: ((1u16 << agents) - 1) as u8,
        },
        Outcome::Unknown => Verdict::Undecided,
    }
}

impl Verdict {
    /// Agents of the group a doomed start is doomed by (0 otherwise).
    pub fn culprits(self) -> u32 {
        match self {
            Verdict::Doomed { members } => members.count_ones(),
            _ => 0,
        }
    }
}

/// Depth-first search over joint commands, most promising first (each
/// agent's commands ranked by how safe holding would be after them).
fn explore(env: &DoubleInt, b: &Batch, depth: usize, budget: &mut usize) -> Outcome {
    // Every state visited costs one, so a search is bounded in time
    // whatever the start (a team of four has 6 561 joint commands a step).
    if *budget == 0 {
        return Outcome::Unknown;
    }
    *budget -= 1;
    if env.terminated(b, 0) {
        return Outcome::Crashes;
    }
    if holds_forever(b) {
        return Outcome::Safe;
    }
    if depth == 0 {
        return Outcome::Unknown;
    }
    let m = b.px.len();
    let ranked: Vec<Vec<u8>> = (0..m).map(|i| ranked_commands(b, i)).collect();
    let joint = ACTIONS_PER_AGENT.pow(m as u32);
    let mut all_crash = true;
    let mut actions = vec![0u8; m];
    for j in 0..joint {
        let mut rest = j;
        for (i, a) in actions.iter_mut().enumerate() {
            *a = ranked[i][rest % ACTIONS_PER_AGENT];
            rest /= ACTIONS_PER_AGENT;
        }
        let mut next = b.clone();
        step_agents(
            &mut next.px,
            &mut next.py,
            &mut next.vx,
            &mut next.vy,
            &actions,
        );
        match explore(env, &next, depth - 1, budget) {
            Outcome::Safe => return Outcome::Safe,
            Outcome::Crashes => {}
            Outcome::Unknown => all_crash = false,
        }
        if *budget == 0 {
            return Outcome::Unknown;
        }
    }
    if all_crash {
        Outcome::Crashes
    } else {
        Outcome::Unknown
    }
}

/// Agent `i`'s commands, best first: by the slack [`holds_forever`] would
/// have for that agent alone after one step of it (the others where they
/// are).
fn ranked_commands(b: &Batch, i: usize) -> Vec<u8> {
    let mut scored: Vec<(f32, u8)> = (0..ACTIONS_PER_AGENT as u8)
        .map(|a| {
            let mut one = b.clone();
            let (mut px, mut py, mut vx, mut vy) = ([b.px[i]], [b.py[i]], [b.vx[i]], [b.vy[i]]);
            step_agents(&mut px, &mut py, &mut vx, &mut vy, &[a]);
            (one.px[i], one.py[i], one.vx[i], one.vy[i]) = (px[0], py[0], vx[0], vy[0]);
            (agent_slack(&one, i), a)
        })
        .collect();
    scored.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)));
    scored.into_iter().map(|(_, a)| a).collect()
}

/// How far an agent coasts per unit of velocity while commanding zero: the
/// velocity tracking `acc = clip(kp (0 − v), ±acc_max)` with `kp =
/// ½ acc_max / vel_max` never clips for `|v| ≤ vel_max`, so each step
/// moves `v (dt − ½ kp dt²)` and leaves `(1 − kp dt) v`; summed, `v (1/kp −
/// dt/2)`, along `v`.
fn coast() -> f32 {
    let kp = 0.5 * ACC_MAX / VEL_MAX;
    1.0 / kp - DT / 2.0
}

/// Whether every agent commanding zero velocity from here never crashes:
/// each coasts along the segment from its position to `p + coast · v`
/// (each axis monotone), which must stay in the arena and keep an L∞
/// clearance from every box larger than the segment's L∞ length (the
/// clearance moves at most as far as the point does); each pair's offset
/// moves along the segment to `Δp + coast · Δv` (both decay alike), which
/// must keep 0.4 from the origin.
pub fn holds_forever(b: &Batch) -> bool {
    (0..b.px.len()).all(|i| agent_slack(b, i) > SLACK)
}

/// The distance from the origin of the segment from `(x, y)` to `(x + sx,
/// y + sy)`.
fn segment_distance(x: f32, y: f32, sx: f32, sy: f32) -> f32 {
    let len2 = sx * sx + sy * sy;
    let t = if len2 > 0.0 {
        (-(x * sx + y * sy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (x + t * sx).hypot(y + t * sy)
}

/// Agent `i`'s slack in [`holds_forever`]'s terms: the least margin of
/// its coasting segment to the edge (both ends: each axis is monotone),
/// the boxes (the clearance beyond the segment's L∞ length) and the
/// other agents (their offset segments' distance beyond 0.4).
fn agent_slack(b: &Batch, i: usize) -> f32 {
    let c = coast();
    let edge = ARENA - RADIUS;
    let (ex, ey) = (b.px[i] + c * b.vx[i], b.py[i] + c * b.vy[i]);
    let mut slack = [b.px[i], b.py[i], ex, ey]
        .iter()
        .map(|p| edge - p.abs())
        .fold(f32::INFINITY, f32::min);
    let reach = c * b.vx[i].abs().max(b.vy[i].abs());
    slack = slack.min(obstacle_clearance(b.px[i], b.py[i]) - reach);
    for k in (0..b.px.len()).filter(|&k| k != i) {
        let (dx, dy) = (b.px[k] - b.px[i], b.py[k] - b.py[i]);
        let (sx, sy) = (c * (b.vx[k] - b.vx[i]), c * (b.vy[k] - b.vy[i]));
        slack = slack.min(segment_distance(dx, dy, sx, sy) - COLLIDE);
    }
    slack
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lattice action that commands zero velocity on both axes.
    const HOLD: u8 = 4;

    const SEARCH: Search = Search {
        depth: 5,
        budget: 200_000,
    };

    fn batch(agents: &[[f32; 4]]) -> Batch {
        Batch {
            envs: 1,
            px: agents.iter().map(|a| a[0]).collect(),
            py: agents.iter().map(|a| a[1]).collect(),
            vx: agents.iter().map(|a| a[2]).collect(),
            vy: agents.iter().map(|a| a[3]).collect(),
        }
    }

    /// From vx = 1 the least distance to stop is 0.24 (by hand: command −1
    /// gives acc = −2 while v > 0: 0.2 − 0.04 = 0.16, then 0.12 − 0.04 =
    /// 0.08, then 0.04 − 0.04 = 0), and no acceleration beats −2; the edge
    /// is at 4.8. (4.5, −1) is far from every box.
    #[test]
    fn an_agent_too_fast_at_the_edge_is_doomed_and_one_with_room_is_not() {
        let doomed = batch(&[[4.58, -1.0, 1.0, 0.0]]);
        assert_eq!(
            judge(&doomed, 0, 1, SEARCH),
            Verdict::Doomed { members: 0b1 },
            "4.58 + 0.24 = 4.82 > 4.8"
        );
        let room = batch(&[[4.54, -1.0, 1.0, 0.0]]);
        assert_eq!(
            judge(&room, 0, 1, SEARCH),
            Verdict::Avoidable,
            "4.54 + 0.24 = 4.78"
        );
    }

    /// Two agents 0.42 apart closing head-on at 1 m/s each: in one step
    /// each moves at least 0.16 towards the other and at most 0.04
    /// sideways, so their distance is at most √(0.10² + 0.08²) = 0.13 <
    /// 0.4. One metre apart, braking alone keeps 1 − 2 · 0.24 = 0.52. At
    /// (−3.5, −1) no box is near.
    #[test]
    fn a_pair_closing_too_near_is_doomed_and_one_far_enough_is_not() {
        let near = batch(&[[-3.71, -1.0, 1.0, 0.0], [-3.29, -1.0, -1.0, 0.0]]);
        assert_eq!(
            judge(&near, 0, 2, SEARCH),
            Verdict::Doomed { members: 0b11 }
        );
        let far = batch(&[[-4.0, -1.0, 1.0, 0.0], [-3.0, -1.0, -1.0, 0.0]]);
        assert_eq!(judge(&far, 0, 2, SEARCH), Verdict::Avoidable);
        // A doomed pair dooms a team of three with a harmless third agent.
        let team = batch(&[
            [-3.71, -1.0, 1.0, 0.0],
            [3.5, 4.5, 0.0, 0.0],
            [-3.29, -1.0, -1.0, 0.0],
        ]);
        assert_eq!(
            judge(&team, 0, 3, SEARCH),
            Verdict::Doomed { members: 0b101 },
            "agents 0 and 2"
        );
    }

    /// Every start of the development set judged doomed crashes under
    /// 3000 random command sequences (and under holding) in the simulator,
    /// and the set has some (the verdict is not vacuous).
    #[test]
    fn doomed_starts_survive_no_random_commands() {
        use dvg_sim::rng::SplitMix64;
        let env = DoubleInt::new(3, 0);
        let start = env.initial(256, crate::eval::EVAL_SEED);
        let doomed: Vec<usize> = (0..256)
            .filter(|&e| matches!(judge(&start, e, 3, SEARCH), Verdict::Doomed { .. }))
            .collect();
        assert!(!doomed.is_empty());
        let mut rng = SplitMix64(5);
        for &e in &doomed {
            for k in 0..3001 {
                let mut b = batch(&[0, 1, 2].map(|i| {
                    [
                        start.px[e * 3 + i],
                        start.py[e * 3 + i],
                        start.vx[e * 3 + i],
                        start.vy[e * 3 + i],
                    ]
                }));
                let crashed = (0..SEARCH.depth).any(|_| {
                    let a: [u8; 3] = if k == 0 {
                        [HOLD; 3]
                    } else {
                        [0; 3].map(|_| rng.below(ACTIONS_PER_AGENT) as u8)
                    };
                    step_agents(&mut b.px, &mut b.py, &mut b.vx, &mut b.vy, &a);
                    env.terminated(&b, 0)
                });
                assert!(crashed, "start {e} survived sequence {k}");
            }
        }
    }

    /// The closed form of [`holds_forever`] against the simulator: from
    /// random states it accepts, 600 steps of holding never crash.
    #[test]
    fn holding_where_the_bound_says_so_never_crashes_in_the_simulator() {
        let env = DoubleInt::new(3, 0);
        let start = env.initial(4000, 11);
        let mut accepted = 0;
        for e in 0..start.envs {
            let mut b = batch(&[0, 1, 2].map(|i| {
                [
                    start.px[e * 3 + i],
                    start.py[e * 3 + i],
                    start.vx[e * 3 + i],
                    start.vy[e * 3 + i],
                ]
            }));
            if !holds_forever(&b) {
                continue;
            }
            accepted += 1;
            for t in 0..600 {
                step_agents(&mut b.px, &mut b.py, &mut b.vx, &mut b.vy, &[HOLD; 3]);
                assert!(!env.terminated(&b, 0), "start {e} crashed at step {t}");
            }
        }
        assert!(accepted > 1000, "only {accepted} of 4000 accepted");
    }
}
