//! The authors' double-integrator environment (docs/design.md, "Environments": common
//! agent dynamics" and "DoubleInt"): N agents with velocity-tracking
//! double-integrator dynamics in `[-5, 5]²`, ten targets, five box
//! obstacles, sparse ±1 predicates and dense target predicates.
//!
//! A batch is a struct of arrays (`px`, `py`, `vx`, `vy`, indexed
//! `env · agents + agent`), stepped on several threads; every environment
//! has its own random stream, so results do not depend on the split.

use dvg_runtime::actions::ActionSet;

use crate::rng::SplitMix64;

/// Half the side of the arena.
pub const ARENA: f32 = 5.0;
/// Bumped whenever a change here changes what a policy trained on this
/// simulator learns (signals, dynamics, resets), so that benchmarks can
/// tell results of different versions apart. 2: `obstacle_distance` is the
/// metric clearance (was the normalised margin).
pub const VERSION: u32 = 2;
/// Integration step (seconds).
pub const DT: f32 = 0.2;
/// Agent radius (the out-of-bounds margin and the obstacle inflation).
pub const RADIUS: f32 = 0.2;
/// `acc_max`, `vel_max` of DoubleInt agents.
pub const ACC_MAX: f32 = 2.0;
pub const VEL_MAX: f32 = 1.0;
/// A target holds within this distance of its centre.
pub const TARGET_REACH: f32 = 0.3;
/// Two agents closer than this collide.
pub const COLLIDE: f32 = 0.4;
/// Steps per training episode.
pub const TRAIN_HORIZON: usize = 100;
/// Fewest steps per evaluation episode. The authors give none for
/// DoubleInt; a chain of 8 targets is ≈ 40 units of path (200 steps at
/// full speed), so we use Herding's 512 — and longer for arenas of more
/// targets ([`DoubleInt::eval_horizon`]).
pub const EVAL_HORIZON: usize = 512;
/// What an agent's action commands: the 3 × 3 lattice `(ax, ay) ∈
/// {-1, 0, 1}²`, index `(ay + 1) · 3 + (ax + 1)`; index 4 is `(0, 0)`.
pub const ACTION_SET: ActionSet = ActionSet::Lattice;
/// Discrete commands per agent.
pub const ACTIONS_PER_AGENT: usize = ACTION_SET.count() as usize;
/// Most agents of a team: what the runtime drives.
pub const MAX_AGENTS: usize = dvg_runtime::MAX_AGENTS;
/// Most targets of an arena (the authors' ten, then a spiral of more).
pub const MAX_TARGETS: usize = 256;

/// The authors' ten target centres, in order.
pub const TARGETS: [[f32; 2]; 10] = [
    [-2.0, 0.0],
    [3.0, 1.0],
    [1.5, -2.0],
    [-4.0, -4.0],
    [0.0, 3.0],
    [-2.6, 4.0],
    [-4.0, 2.0],
    [0.2, -4.2],
    [3.5, -0.5],
    [3.1, 4.0],
];

/// An obstacle: a box in the L∞ sense around `centre`, size `r`,
/// x-stretch `lw`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Obstacle {
    pub centre: [f32; 2],
    pub r: f32,
    pub lw: f32,
}

impl Obstacle {
    /// `max(|dx|/(r·lw), |dy|/r) − (r − 0.2)`: negative inside.
    pub fn margin(&self, x: f32, y: f32) -> f32 {
        let dx = (x - self.centre[0]).abs() / (self.r * self.lw);
        let dy = (y - self.centre[1]).abs() / self.r;
        dx.max(dy) - (self.r - RADIUS)
    }

    /// The metric clearance `max(|dx| − h·r·lw, |dy| − h·r)`, h = r − 0.2:
    /// the L∞ distance to the box's edge along the nearer axis, negative
    /// exactly where [`Obstacle::margin`] is. The margin divides `dx` by
    /// `r·lw` (3.15 for the wide lower box), so beside a wide box 0.1 m of
    /// clearance is 0.03 of margin and a predicate built on it barely
    /// changes there; the clearance is in metres on both axes.
    pub fn clearance(&self, x: f32, y: f32) -> f32 {
        let h = self.r - RADIUS;
        let dx = (x - self.centre[0]).abs() - h * self.r * self.lw;
        let dy = (y - self.centre[1]).abs() - h * self.r;
        dx.max(dy)
    }
}

pub const OBSTACLES: [Obstacle; 5] = [
    Obstacle {
        centre: [-2.5, 2.2],
        r: 1.0,
        lw: 1.0,
    },
    Obstacle {
        centre: [-1.0, -3.0],
        r: 0.9,
        lw: 3.5,
    },
    Obstacle {
        centre: [0.8, -0.8],
        r: 0.9,
        lw: 3.0,
    },
    Obstacle {
        centre: [0.3, 0.1],
        r: 0.8,
        lw: 0.9,
    },
    Obstacle {
        centre: [2.75, 2.5],
        r: 1.0,
        lw: 0.7,
    },
];

/// The obstacle margin of a point (the authors' normalised one, used for
/// termination and for the 0.5 margin of initial states and targets): the
/// smallest over obstacles.
pub fn obstacle_margin(x: f32, y: f32) -> f32 {
    OBSTACLES
        .iter()
        .map(|o| o.margin(x, y))
        .fold(f32::INFINITY, f32::min)
}

/// The obstacle clearance of a point in metres (the `obstacle_distance`
/// signal), the smallest over obstacles. Its sign is forced to the
/// margin's, so that the two can never disagree by rounding at an edge:
/// a predicate on the signal's sign means exactly "not in an obstacle".
pub fn obstacle_clearance(x: f32, y: f32) -> f32 {
    let (m, c) = OBSTACLES
        .iter()
        .fold((f32::INFINITY, f32::INFINITY), |(m, c), o| {
            (m.min(o.margin(x, y)), c.min(o.clearance(x, y)))
        });
    match (m < 0.0, c < 0.0) {
        (true, false) => -f32::MIN_POSITIVE,
        (false, true) => 0.0,
        _ => c,
    }
}

/// Target centres: the authors' ten, then further ones drawn from a fixed
/// stream, outside obstacles (margin 0.5) and inside ±4.5.
pub fn target_centres(n: usize) -> Vec<[f32; 2]> {
    let mut out: Vec<[f32; 2]> = TARGETS.iter().copied().take(n).collect();
    let mut rng = SplitMix64(0x7A26_E75C);
    while out.len() < n {
        let (x, y) = (rng.symmetric() * 4.5, rng.symmetric() * 4.5);
        if obstacle_margin(x, y) >= 0.5 {
            out.push([x, y]);
        }
    }
    out
}

/// The dense target predicate at distance `d` from the centre.
pub fn dense_target(d: f32) -> f32 {
    if d < TARGET_REACH {
        1.0
    } else {
        (-0.1 - 0.9 * (d - TARGET_REACH) / 9.5).clamp(-1.0, 1.0)
    }
}

/// A dense safety predicate from a clearance in metres (negative where
/// the sparse predicate holds), in the shape of the authors' dense ones and
/// of `dvgc gen`'s dense obstacles: +1 where the clearance is negative,
/// else from −0.1 at contact to −1 at half a metre of clearance.
pub fn dense_safety(clearance: f32) -> f32 {
    if clearance < 0.0 {
        1.0
    } else {
        -0.1 - 0.9 * (clearance / 0.5).min(1.0)
    }
}

/// A sparse predicate: +1 where it holds, −1 elsewhere.
pub(crate) fn sparse(holds: bool) -> f32 {
    if holds {
        1.0
    } else {
        -1.0
    }
}

/// The unit velocity command of a per-agent action index, decoded through
/// the runtime's [`ActionSet::Lattice`] (the table the blob names and the
/// Crazyflie app flies); an index out of range commands no motion.
pub fn command(action: u8) -> [f32; 2] {
    let [x, y] = ActionSet::Lattice.direction(action).unwrap_or([0, 0]);
    [f32::from(x), f32::from(y)]
}

/// What a signal measures, which sets its scale for the networks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SignalKind {
    /// A position in the arena, m.
    Position,
    /// A velocity, m/s.
    Velocity,
    /// A distance or a margin to a box, m.
    Distance,
    /// A predicate's robustness, already about ±1.
    Predicate,
    /// A unit vector's component, already in [−1, 1].
    Direction,
}

impl SignalKind {
    /// Positions and distances over the arena's half-width, velocities
    /// over the speed limit, predicates and directions as they are.
    pub fn scale(self) -> f32 {
        match self {
            SignalKind::Position | SignalKind::Distance => 1.0 / ARENA,
            SignalKind::Velocity => 1.0 / VEL_MAX,
            SignalKind::Predicate | SignalKind::Direction => 1.0,
        }
    }
}

/// One named signal of the state vector.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Signal {
    pub name: String,
    /// Numbers it takes in the state vector.
    pub width: usize,
    pub kind: SignalKind,
}

/// One environment family: its agents and targets.
#[derive(Clone, Debug, PartialEq)]
pub struct DoubleInt {
    pub agents: usize,
    pub centres: Vec<[f32; 2]>,
}

/// A batch of environments, struct of arrays.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Batch {
    pub envs: usize,
    pub px: Vec<f32>,
    pub py: Vec<f32>,
    pub vx: Vec<f32>,
    pub vy: Vec<f32>,
}

impl Batch {
    /// The state of environment `e` as the runtime's raw layout
    /// (`[px, py, vx, vy]` per agent).
    pub fn state(&self, e: usize, agents: usize) -> Vec<f32> {
        (0..agents)
            .flat_map(|i| {
                let k = e * agents + i;
                [self.px[k], self.py[k], self.vx[k], self.vy[k]]
            })
            .collect()
    }
}

impl DoubleInt {
    pub fn new(agents: usize, targets: usize) -> Self {
        DoubleInt {
            agents,
            centres: target_centres(targets),
        }
    }

    /// Steps per evaluation episode: [`EVAL_HORIZON`], or, where the
    /// arena's targets are too many for it, twice the steps a full-speed
    /// flight takes from the arena's farthest corner to target 0 and then
    /// through every target in order (the depth chain; a breadth run's best
    /// order is shorter) — twice for the detours round the boxes, turning
    /// and braking. A fixed 512 would fail a chain of 32 targets (≈ 800
    /// steps of flight) whatever the policy.
    pub fn eval_horizon(&self) -> usize {
        let corner = 2.0 * ARENA * std::f32::consts::SQRT_2;
        let legs: f32 = self
            .centres
            .windows(2)
            .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
            .sum();
        let flight = (corner + legs) / (VEL_MAX * DT);
        EVAL_HORIZON.max((2.0 * flight).ceil() as usize)
    }

    /// The signals, in the order [`DoubleInt::signals`] writes them (the
    /// spec schema's order).
    pub fn signal_layout(agents: usize, targets: usize) -> Vec<Signal> {
        use SignalKind::{Distance, Position, Predicate, Velocity};
        let mut s = Vec::new();
        let mut push = |name: String, width: usize, kind: SignalKind| {
            s.push(Signal { name, width, kind });
        };
        for i in 0..agents {
            push(format!("agent{i}.pos"), 2, Position);
            push(format!("agent{i}.vel"), 2, Velocity);
            push(format!("agent{i}.obstacle_distance"), 1, Distance);
            for k in i + 1..agents {
                push(format!("agent{i}.distance_to_agent{k}"), 1, Distance);
            }
        }
        for j in 0..targets {
            push(format!("target{j}.center"), 2, Position);
            push(format!("target{j}"), 1, Predicate);
            push(format!("target{j}_dense"), 1, Predicate);
        }
        for p in ["obstacles", "oob", "collide"] {
            push(p.to_string(), 1, Predicate);
        }
        s
    }

    /// A scale per signal number that brings it to about ±1, for the
    /// networks' inputs ([`SignalKind::scale`]).
    pub fn signal_scales(&self) -> Vec<f32> {
        Self::signal_layout(self.agents, self.centres.len())
            .iter()
            .flat_map(|s| std::iter::repeat_n(s.kind.scale(), s.width))
            .collect()
    }

    /// Width of the signal vector.
    pub fn signal_dim(&self) -> usize {
        Self::signal_layout(self.agents, self.centres.len())
            .iter()
            .map(|s| s.width)
            .sum()
    }

    /// Writes every signal of environment `e` into `out` (length
    /// [`DoubleInt::signal_dim`]).
    pub fn signals(&self, b: &Batch, e: usize, out: &mut [f32]) {
        let n = self.agents;
        let at = |i: usize| e * n + i;
        let mut w = 0;
        let mut push = |v: f32| {
            out[w] = v;
            w += 1;
        };
        let mut any_obstacle = false;
        let mut any_oob = false;
        let mut any_collide = false;
        for i in 0..n {
            let (x, y) = (b.px[at(i)], b.py[at(i)]);
            push(x);
            push(y);
            push(b.vx[at(i)]);
            push(b.vy[at(i)]);
            let m = obstacle_clearance(x, y);
            any_obstacle |= m < 0.0;
            any_oob |= x.abs() > ARENA - RADIUS || y.abs() > ARENA - RADIUS;
            push(m);
            for k in i + 1..n {
                let d = (x - b.px[at(k)]).hypot(y - b.py[at(k)]);
                any_collide |= d < COLLIDE;
                push(d);
            }
        }
        for c in &self.centres {
            let d = (0..n)
                .map(|i| (b.px[at(i)] - c[0]).hypot(b.py[at(i)] - c[1]))
                .fold(f32::INFINITY, f32::min);
            push(c[0]);
            push(c[1]);
            push(sparse(d < TARGET_REACH));
            push(dense_target(d));
        }
        push(sparse(any_obstacle));
        push(sparse(any_oob));
        push(sparse(any_collide));
    }

    /// Whether environment `e` has ended: an agent in an obstacle, out of
    /// bounds, or (with several agents) two agents colliding.
    pub fn terminated(&self, b: &Batch, e: usize) -> bool {
        // Each pair once: this runs on every training step.
        let n = self.agents;
        (0..n).any(|i| self.out_alone(b, e, i) || (i + 1..n).any(|k| self.collide(b, e, i, k)))
    }

    /// Whether agent `i` of environment `e` is where it ends the episode:
    /// in an obstacle, out of bounds, or colliding with another agent.
    pub fn agent_out(&self, b: &Batch, e: usize, i: usize) -> bool {
        self.out_alone(b, e, i) || (0..self.agents).any(|k| k != i && self.collide(b, e, i, k))
    }

    /// Agent `i` in an obstacle or out of bounds.
    fn out_alone(&self, b: &Batch, e: usize, i: usize) -> bool {
        let k = e * self.agents + i;
        let (x, y) = (b.px[k], b.py[k]);
        obstacle_margin(x, y) < 0.0 || x.abs() > ARENA - RADIUS || y.abs() > ARENA - RADIUS
    }

    /// Agents `i` and `k` closer than [`COLLIDE`].
    fn collide(&self, b: &Batch, e: usize, i: usize, k: usize) -> bool {
        let (i, k) = (e * self.agents + i, e * self.agents + k);
        (b.px[i] - b.px[k]).hypot(b.py[i] - b.py[k]) < COLLIDE
    }

    /// A batch of `envs` initial states, environment `e` from its own
    /// stream of `seed`.
    pub fn initial(&self, envs: usize, seed: u64) -> Batch {
        let n = self.agents * envs;
        let mut b = Batch {
            envs,
            px: vec![0.0; n],
            py: vec![0.0; n],
            vx: vec![0.0; n],
            vy: vec![0.0; n],
        };
        for e in 0..envs {
            let mut rng = SplitMix64::stream(seed, e as u64);
            self.reset(&mut b, e, &mut rng);
        }
        b
    }

    /// Draws environment `e` anew: agents uniform in ±4.7 at obstacle
    /// margin ≥ 0.5 and not colliding, velocities uniform in ±vel_max.
    pub fn reset(&self, b: &mut Batch, e: usize, rng: &mut SplitMix64) {
        let n = self.agents;
        for i in 0..n {
            loop {
                let (x, y) = (rng.symmetric() * 4.7, rng.symmetric() * 4.7);
                let clear = obstacle_margin(x, y) >= 0.5
                    && (0..i).all(|k| (x - b.px[e * n + k]).hypot(y - b.py[e * n + k]) >= COLLIDE);
                if clear {
                    b.px[e * n + i] = x;
                    b.py[e * n + i] = y;
                    break;
                }
            }
            b.vx[e * n + i] = rng.symmetric() * VEL_MAX;
            b.vy[e * n + i] = rng.symmetric() * VEL_MAX;
        }
    }

    /// One step of every environment under per-agent actions
    /// (`actions[env · agents + agent]`), on `threads` threads.
    pub fn step(&self, b: &mut Batch, actions: &[u8], threads: usize) {
        if threads <= 1 {
            return step_agents(&mut b.px, &mut b.py, &mut b.vx, &mut b.vy, actions);
        }
        let chunk = b.px.len().div_ceil(threads.max(1)).max(1);
        std::thread::scope(|s| {
            for ((((px, py), vx), vy), a) in
                b.px.chunks_mut(chunk)
                    .zip(b.py.chunks_mut(chunk))
                    .zip(b.vx.chunks_mut(chunk))
                    .zip(b.vy.chunks_mut(chunk))
                    .zip(actions.chunks(chunk))
            {
                s.spawn(move || step_agents(px, py, vx, vy, a));
            }
        });
    }
}

/// The velocity-tracking double integrator of docs/design.md, per axis:
/// `acc = clip(kp (cmd − v), ±acc_max)`, `p' = p + v dt + ½ acc dt²`,
/// `v' = clip(v + acc dt, ±vel_max)`, `cmd = a · acc_max`.
pub fn step_agents(px: &mut [f32], py: &mut [f32], vx: &mut [f32], vy: &mut [f32], a: &[u8]) {
    for k in 0..px.len().min(a.len()) {
        let c = command(a[k]);
        track(&mut px[k], &mut vx[k], c[0], ACC_MAX, VEL_MAX);
        track(&mut py[k], &mut vy[k], c[1], ACC_MAX, VEL_MAX);
    }
}

/// An agent's limits, for the velocity tracking of [`track`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Limits {
    pub acc_max: f32,
    pub vel_max: f32,
}

/// One step of one axis of the velocity tracking, for an agent with the
/// given limits (every continuous environment's agents move this way).
pub fn track(p: &mut f32, v: &mut f32, cmd: f32, acc_max: f32, vel_max: f32) {
    let kp = 0.5 * acc_max / vel_max;
    let acc = (kp * (cmd * acc_max - *v)).clamp(-acc_max, acc_max);
    *p += *v * DT + 0.5 * acc * DT * DT;
    *v = (*v + acc * DT).clamp(-vel_max, vel_max);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dynamics_match_hand_computation() {
        // v = 0, command +1 on x: acc = clip(1 · (2 − 0), ±2) = 2;
        // p' = 0 + 0 + ½ · 2 · 0.04 = 0.04; v' = 0.4.
        let (mut px, mut py, mut vx, mut vy) = ([0.0f32], [0.0f32], [0.0f32], [0.5f32]);
        step_agents(&mut px, &mut py, &mut vx, &mut vy, &[5]);
        assert!((px[0] - 0.04).abs() < 1e-6 && (vx[0] - 0.4).abs() < 1e-6);
        // y: cmd 0, v = 0.5: acc = −0.5; p' = 0.1 − 0.01 = 0.09; v' = 0.4.
        assert!((py[0] - 0.09).abs() < 1e-6 && (vy[0] - 0.4).abs() < 1e-6);
        // Velocity saturates at vel_max.
        let (mut px, mut py, mut vx, mut vy) = ([0.0f32], [0.0f32], [0.9f32], [0.0f32]);
        step_agents(&mut px, &mut py, &mut vx, &mut vy, &[5]);
        assert_eq!(vx[0], 1.0);
    }

    /// Evaluation horizons against the tour measured by hand from the
    /// authors' ten centres (corner diagonal 14.14, legs 5.10, 3.35, 5.85,
    /// 8.06, 2.79, 2.44, 7.49, 4.96, 4.52): up to 8 targets the tour fits
    /// 512 steps twice over (8: 492.3 steps), 9 needs 541.8, 10 587.0;
    /// a chain of 128 targets needs far more than 512.
    #[test]
    fn eval_horizon_grows_with_the_chain() {
        let h = |n| DoubleInt::new(1, n).eval_horizon();
        assert_eq!(h(1), 512);
        assert_eq!(h(8), 512);
        assert_eq!(h(9), 542);
        assert_eq!(h(10), 588);
        assert!(h(128) > 128 * 20, "{}", h(128));
        assert_eq!(
            crate::env::Env::DoubleInt(DoubleInt::new(2, 10)).eval_horizon(),
            588
        );
    }

    #[test]
    fn obstacles_and_targets() {
        // The centre of every obstacle is inside it, far corners are not.
        for o in OBSTACLES {
            assert!(o.margin(o.centre[0], o.centre[1]) < 0.0);
        }
        assert!(obstacle_margin(4.5, -4.5) > 0.0);
        assert_eq!(target_centres(10), TARGETS.to_vec());
        let more = target_centres(20);
        assert!(more[10..]
            .iter()
            .all(|c| obstacle_margin(c[0], c[1]) >= 0.5));
        assert_eq!(dense_target(0.1), 1.0);
        assert!((dense_target(0.3 + 9.5) + 1.0).abs() < 1e-6);
        assert!((dense_target(0.3) + 0.1).abs() < 1e-6);
    }

    #[test]
    fn clearance_is_the_linf_distance_to_the_box_with_the_margins_sign() {
        let mut rng = SplitMix64(11);
        for o in OBSTACLES {
            let h = o.r - RADIUS;
            let (hx, hy) = (h * o.r * o.lw, h * o.r);
            // The box's boundary, finely sampled: the brute-force distance.
            let edge: Vec<[f32; 2]> = (0..=2000)
                .flat_map(|k| {
                    let t = k as f32 / 2000.0 * 2.0 - 1.0;
                    [[t * hx, hy], [t * hx, -hy], [hx, t * hy], [-hx, t * hy]]
                })
                .collect();
            for _ in 0..500 {
                let (dx, dy) = (rng.symmetric() * 3.0, rng.symmetric() * 3.0);
                let (x, y) = (o.centre[0] + dx, o.centre[1] + dy);
                let c = o.clearance(x, y);
                assert_eq!(c < 0.0, o.margin(x, y) < 0.0, "({x}, {y})");
                if c > 0.0 {
                    let brute = edge
                        .iter()
                        .map(|e| (dx - e[0]).abs().max((dy - e[1]).abs()))
                        .fold(f32::INFINITY, f32::min);
                    assert!((c - brute).abs() < 2.0 * hx.max(hy) / 2000.0 + 1e-5);
                }
            }
        }
        // The signal keeps the margin's sign even at an edge.
        for k in 0..20_000 {
            let (x, y) = (rng.symmetric() * 5.0, rng.symmetric() * 5.0);
            let scale = if k % 2 == 0 { 1.0 } else { 1e-6 };
            let o = OBSTACLES[k % 5];
            let (x, y) = if k % 4 < 2 {
                (x, y)
            } else {
                let h = o.r - RADIUS;
                (
                    o.centre[0] + h * o.r * o.lw + x * scale,
                    o.centre[1] + y * scale,
                )
            };
            assert_eq!(obstacle_clearance(x, y) < 0.0, obstacle_margin(x, y) < 0.0);
        }
    }

    #[test]
    fn initial_states_are_safe_and_steps_deterministic() {
        let env = DoubleInt::new(2, 4);
        let b0 = env.initial(300, 7);
        for e in 0..300 {
            assert!(!env.terminated(&b0, e));
        }
        let actions: Vec<u8> = (0..600).map(|k| (k * 7 % 9) as u8).collect();
        let (mut one, mut two) = (b0.clone(), b0.clone());
        env.step(&mut one, &actions, 1);
        env.step(&mut two, &actions, 3);
        assert_eq!(one, two);
        let mut sig = vec![0.0; env.signal_dim()];
        env.signals(&one, 0, &mut sig);
        assert_eq!(sig.len(), 2 * 5 + 1 + 4 * 4 + 3);
        assert_eq!(&sig[..4], &one.state(0, 2)[..4]);
    }
}
