//! The authors' Herding environment (docs/design.md, "Environments"): two
//! herders of different speeds drive three sheep through the gap of a wall,
//! through two gates in order, and into a pen.
//!
//! - Herders move as every continuous agent does ([`crate::double_int::track`],
//!   each with its own limits); radius 0.41 for herders and sheep.
//! - A wall at x = 0 (thickness 0.05, 0.95 in the hardware variant) with a
//!   gap of half-height 1.23 centred at y = 2.5.
//! - Each sheep, every step, scores 16 headings at speed 0.4 by a weighted
//!   soft minimum of its distances to the other sheep, to the herders it
//!   can see (a herder behind the wall does not count), to the arena's
//!   edges and to the wall, and takes the best; it slows down as the
//!   nearest herder gets further away, and moves at 0.05 when the nearest
//!   thing is another sheep. All sheep decide from the positions at the
//!   start of the step, before the herders move (the authors' order).
//! - An episode ends when a herder comes within a radius of the arena's
//!   edge or the wall (the authors' `herder_oob`).
//!
//! Nothing in a step is random, so a batch gives the same episodes whatever
//! the thread split. The spec schema of `env herding` is
//! [`Herding::signal_layout`]; the trainer reaches the simulator through
//! [`crate::env::Env`].

use crate::double_int::{dense_safety, sparse, track, Limits, Signal, SignalKind, ARENA, DT};
use crate::rng::SplitMix64;
pub use crate::variant::Variant;

/// Sheep per environment.
pub const SHEEP: usize = 3;
/// Herders per environment (the agents the policy commands).
pub const HERDERS: usize = 2;
/// Radius of every sheep and herder.
pub const RADIUS: f32 = 0.41;
/// Centres of the two gates, in the order the spec visits them.
pub const GATES: [[f32; 2]; 2] = [[-1.5, 2.5], [1.5, 2.5]];
/// Centre of the pen.
pub const PEN: [f32; 2] = [2.8, -2.8];
/// Radius of the gates and of the pen: a sheep is inside when its whole
/// body is (`‖p − c‖ + RADIUS ≤ CIRCLE`).
pub const CIRCLE: f32 = 1.8;
/// Centre line of the wall's gap.
pub const GAP_Y: f32 = 2.5;
/// Half the height of the gap (three radii).
pub const GAP_HALF: f32 = 3.0 * RADIUS;
/// A sheep's trial speed.
pub const SHEEP_SPEED: f32 = 0.4;
/// A sheep's speed when the nearest thing is another sheep.
pub const SHEEP_SELF_SPEED: f32 = 0.05;
/// Headings a sheep tries each step.
pub const HEADINGS: usize = 16;
/// Bumped whenever a change here changes what a policy trained on this
/// simulator learns (signals, dynamics, resets), so that benchmarks can
/// tell results of different versions apart. 2: dense gate predicates.
/// 3: a dense `unsafe_dense`.
pub const VERSION: u32 = 3;
/// Steps per training episode.
pub const TRAIN_HORIZON: usize = 150;
/// Steps per evaluation episode.
pub const EVAL_HORIZON: usize = 512;

/// Weights of the sheep's four distance terms: other sheep, herders, the
/// arena's edges, the wall. A distance is divided by its weight, so a
/// large weight makes its term the minimum more often.
const WEIGHTS: [f32; 4] = [0.1, 2.0, 1.5, 0.05];

/// The Herding environment.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Herding {
    pub variant: Variant,
    /// Each herder's limits. Herder 0 is the slow one (the Go2 quadruped
    /// on hardware), herder 1 twice as fast (the Crazyflie).
    pub limits: [Limits; HERDERS],
    /// Whether the signals end with each herder's vector to each sheep
    /// (`herder<i>.to_sheep<k>`; a spec asks with `env herding { relative
    /// = true }`), as the authors' observation adds pairwise vectors to
    /// the 14 positions and velocities.
    pub relative: bool,
}

impl Default for Herding {
    fn default() -> Self {
        Self::new(Variant::Sim)
    }
}

/// A batch of environments, struct of arrays: sheep `[env · SHEEP + k]`,
/// herders `[env · HERDERS + i]`.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Batch {
    pub envs: usize,
    pub sx: Vec<f32>,
    pub sy: Vec<f32>,
    pub px: Vec<f32>,
    pub py: Vec<f32>,
    pub vx: Vec<f32>,
    pub vy: Vec<f32>,
}

/// One environment's positions, for the sheep policy and the predicates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scene {
    pub sheep: [[f32; 2]; SHEEP],
    pub herders: [[f32; 2]; HERDERS],
}

/// An axis-aligned box, `lo` to `hi`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rect {
    pub lo: [f32; 2],
    pub hi: [f32; 2],
}

impl Rect {
    /// Euclidean distance from `p` to the box, 0 inside.
    pub fn distance(&self, p: [f32; 2]) -> f32 {
        let dx = (self.lo[0] - p[0]).max(p[0] - self.hi[0]).max(0.0);
        let dy = (self.lo[1] - p[1]).max(p[1] - self.hi[1]).max(0.0);
        dx.hypot(dy)
    }

    /// Whether the segment `a`–`b` touches the box (the slab test).
    pub fn hit_by(&self, a: [f32; 2], b: [f32; 2]) -> bool {
        let (mut enter, mut exit) = (f32::NEG_INFINITY, f32::INFINITY);
        for axis in 0..2 {
            let d = b[axis] - a[axis];
            if d.abs() < 1e-12 {
                if a[axis] < self.lo[axis] || a[axis] > self.hi[axis] {
                    return false;
                }
                continue;
            }
            let t0 = (self.lo[axis] - a[axis]) / d;
            let t1 = (self.hi[axis] - a[axis]) / d;
            enter = enter.max(t0.min(t1));
            exit = exit.min(t0.max(t1));
        }
        exit >= enter && exit >= 0.0 && enter <= 1.0
    }
}

/// `−T · ln Σ exp(−x / T)`, computed about the minimum so that it neither
/// overflows nor loses the small terms; `+∞` entries count for nothing,
/// and all `+∞` gives `+∞`.
pub fn softmin(xs: &[f32], t: f32) -> f32 {
    let m = xs.iter().copied().fold(f32::INFINITY, f32::min);
    if !m.is_finite() {
        return m;
    }
    let sum: f32 = xs.iter().map(|&x| (-(x - m) / t).exp()).sum();
    m - t * sum.ln()
}

/// `T · ln Σ exp(x / T)`.
pub fn softmax(xs: &[f32], t: f32) -> f32 {
    let m = xs.iter().copied().fold(f32::NEG_INFINITY, f32::max);
    if !m.is_finite() {
        return m;
    }
    let sum: f32 = xs.iter().map(|&x| ((x - m) / t).exp()).sum();
    m + t * sum.ln()
}

/// What a sheep sees from one position.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SheepView {
    /// The weighted soft minimum the sheep maximises.
    pub score: f32,
    /// Which weighted term is smallest: 0 other sheep, 1 herders, 2 the
    /// arena's edges, 3 the wall.
    pub closest: usize,
    /// Distance to the nearest visible herder's body (`+∞` if none).
    pub herder_gap: f32,
}

impl Herding {
    pub fn new(variant: Variant) -> Self {
        Herding {
            variant,
            limits: [
                Limits {
                    acc_max: 2.0,
                    vel_max: 1.0,
                },
                Limits {
                    acc_max: 4.0,
                    vel_max: 2.0,
                },
            ],
            relative: false,
        }
    }

    /// The same layout with (or without) the relative vectors.
    pub fn with_relative(self, relative: bool) -> Self {
        Herding { relative, ..self }
    }

    /// The wall's thickness.
    pub fn wall_thickness(&self) -> f32 {
        match self.variant {
            Variant::Sim => 0.05,
            Variant::Hardware => 0.95,
        }
    }

    /// The wall below the gap and above it.
    pub fn walls(&self) -> [Rect; 2] {
        let w = 0.5 * self.wall_thickness();
        [
            Rect {
                lo: [-w, -ARENA],
                hi: [w, GAP_Y - GAP_HALF],
            },
            Rect {
                lo: [-w, GAP_Y + GAP_HALF],
                hi: [w, ARENA],
            },
        ]
    }

    /// The signals, in the order [`Herding::signals`] writes them (the
    /// spec schema's order).
    pub fn signal_layout(&self) -> Vec<Signal> {
        use SignalKind::{Position, Predicate, Velocity};
        let mut s = Vec::new();
        let mut push = |name: String, width: usize, kind: SignalKind| {
            s.push(Signal { name, width, kind });
        };
        for k in 0..SHEEP {
            push(format!("sheep{k}.pos"), 2, Position);
        }
        for i in 0..HERDERS {
            push(format!("herder{i}.pos"), 2, Position);
            push(format!("herder{i}.vel"), 2, Velocity);
        }
        for p in [
            "gate0",
            "gate1",
            "gate0_dense",
            "gate1_dense",
            "herded",
            "unsafe",
            "unsafe_dense",
        ] {
            push(p.to_string(), 1, Predicate);
        }
        if self.relative {
            for i in 0..HERDERS {
                for k in 0..SHEEP {
                    push(format!("herder{i}.to_sheep{k}"), 2, Position);
                }
            }
        }
        s
    }

    /// Width of the signal vector.
    pub fn signal_dim(&self) -> usize {
        self.signal_layout().iter().map(|s| s.width).sum()
    }

    /// A scale per signal number that brings it to about ±1: positions
    /// over the arena's half-width, each herder's velocity over its own
    /// `vel_max`, predicates as they are.
    pub fn signal_scales(&self) -> Vec<f32> {
        let mut scales = vec![1.0 / ARENA; 2 * SHEEP];
        for l in self.limits {
            scales.extend([1.0 / ARENA, 1.0 / ARENA, 1.0 / l.vel_max, 1.0 / l.vel_max]);
        }
        scales.extend([1.0; 7]);
        if self.relative {
            scales.extend([1.0 / ARENA; 2 * HERDERS * SHEEP]);
        }
        scales
    }

    /// Environment `e`'s positions.
    pub fn scene(b: &Batch, e: usize) -> Scene {
        Scene {
            sheep: std::array::from_fn(|k| [b.sx[e * SHEEP + k], b.sy[e * SHEEP + k]]),
            herders: std::array::from_fn(|i| [b.px[e * HERDERS + i], b.py[e * HERDERS + i]]),
        }
    }

    /// Writes every signal of environment `e` into `out` (length
    /// [`Herding::signal_dim`]).
    pub fn signals(&self, b: &Batch, e: usize, out: &mut [f32]) {
        let s = Self::scene(b, e);
        let mut w = 0;
        let mut push = |v: f32| {
            out[w] = v;
            w += 1;
        };
        for p in s.sheep {
            push(p[0]);
            push(p[1]);
        }
        for i in 0..HERDERS {
            let k = e * HERDERS + i;
            push(b.px[k]);
            push(b.py[k]);
            push(b.vx[k]);
            push(b.vy[k]);
        }
        push(sparse(in_circle(&s, GATES[0])));
        push(sparse(in_circle(&s, GATES[1])));
        push(circle_dense(&s, GATES[0]));
        push(circle_dense(&s, GATES[1]));
        push(herded(&s));
        push(self.unsafe_(&s));
        push(self.unsafe_dense(&s));
        if self.relative {
            for h in s.herders {
                for p in s.sheep {
                    push(p[0] - h[0]);
                    push(p[1] - h[1]);
                }
            }
        }
    }

    /// Whether environment `e` has ended: a herder at the arena's edge or
    /// at the wall.
    pub fn terminated(&self, b: &Batch, e: usize) -> bool {
        self.herder_out(&Self::scene(b, e))
    }

    /// Whether a herder is within a radius of the arena's edge or the wall.
    pub fn herder_out(&self, s: &Scene) -> bool {
        s.herders.iter().any(|&p| self.out_at(p))
    }

    /// Whether herder `i` of environment `e` is where it ends the episode.
    pub fn agent_out(&self, b: &Batch, e: usize, i: usize) -> bool {
        self.out_at(Self::scene(b, e).herders[i])
    }

    /// Whether a herder at `p` is within a radius of the edge or the wall.
    fn out_at(&self, p: [f32; 2]) -> bool {
        let edge = (ARENA - p[0].abs()).min(ARENA - p[1].abs());
        let wall = self.walls().map(|r| r.distance(p));
        edge.min(wall[0]).min(wall[1]) < RADIUS
    }

    /// The dense `unsafe` predicate: +1 when a herder is out (see
    /// [`Herding::herder_out`]), the herders overlap, or a herder touches a
    /// sheep; otherwise from −0.1 at touching to −1 at a radius of
    /// clearance, by a soft minimum over the herder–sheep pairs.
    pub fn unsafe_(&self, s: &Scene) -> f32 {
        let [a, b] = s.herders;
        if self.herder_out(s) || dist(a, b) < 2.0 * RADIUS {
            return 1.0;
        }
        self.sheep_contact(s)
    }

    /// `unsafe` with every part dense (ours; the same sign): the largest
    /// of the herder–sheep part of [`Herding::unsafe_`] and the dense
    /// safety shape ([`crate::double_int::dense_safety`]) of each herder's
    /// clearance to the edge and the wall and of the herders' clearance to
    /// each other, so that a herder learns to keep off the wall before it
    /// first hits it.
    pub fn unsafe_dense(&self, s: &Scene) -> f32 {
        let [a, b] = s.herders;
        let walls = self.walls();
        let out = s
            .herders
            .iter()
            .map(|&p| {
                let edge = (ARENA - p[0].abs()).min(ARENA - p[1].abs());
                let wall = walls[0].distance(p).min(walls[1].distance(p));
                dense_safety(edge.min(wall) - RADIUS)
            })
            .fold(-1.0f32, f32::max);
        out.max(dense_safety(dist(a, b) - 2.0 * RADIUS))
            .max(self.sheep_contact(s))
    }

    /// +1 when a herder touches a sheep, else the soft minimum of the
    /// herder–sheep gaps from −0.1 at touching to −1 at a radius.
    fn sheep_contact(&self, s: &Scene) -> f32 {
        let mut gaps = [0.0f32; SHEEP * HERDERS];
        for (k, sheep) in s.sheep.iter().enumerate() {
            for (i, herder) in s.herders.iter().enumerate() {
                gaps[k * HERDERS + i] = dist(*sheep, *herder) - 2.0 * RADIUS;
            }
        }
        if gaps.iter().any(|&g| g <= 0.0) {
            return 1.0;
        }
        let t = 0.05 * ARENA / (SHEEP as f32).ln();
        let near = (softmin(&gaps, t) / RADIUS).clamp(0.0, 1.0);
        -(0.1 + 0.9 * near)
    }

    /// What sheep `k` sees from position `q`, the others where `s` has them.
    pub fn sheep_view(&self, s: &Scene, k: usize, q: [f32; 2]) -> SheepView {
        let t = sheep_temperature();
        let mut others = [f32::INFINITY; SHEEP];
        for (j, p) in s.sheep.iter().enumerate() {
            if j != k {
                others[j] = dist(*p, q) - 2.0 * RADIUS;
            }
        }
        let walls = self.walls();
        let mut herders = [f32::INFINITY; HERDERS];
        for (i, h) in s.herders.iter().enumerate() {
            if !walls.iter().any(|w| w.hit_by(q, *h)) {
                herders[i] = dist(*h, q) - 2.0 * RADIUS;
            }
        }
        let edges = [
            q[0] + ARENA - RADIUS,
            ARENA - q[0] - RADIUS,
            q[1] + ARENA - RADIUS,
            ARENA - q[1] - RADIUS,
        ];
        let nearest_edge = edges.iter().copied().fold(f32::INFINITY, f32::min);
        // Far from the edges their term grows up to three times, so that
        // open space does not pull the sheep towards the middle.
        let edge_gain = 1.0 + 2.0 * (2.0 * nearest_edge / (10.0 * RADIUS)).tanh();
        let wall = walls.map(|w| w.distance(q) - RADIUS);
        let terms = [
            softmin(&others, t),
            softmin(&herders, t),
            edge_gain * softmin(&edges, t),
            softmin(&wall, t),
        ];
        let weighted: [f32; 4] = std::array::from_fn(|j| terms[j] / WEIGHTS[j]);
        let mut closest = 0;
        for j in 1..4 {
            if weighted[j] < weighted[closest] {
                closest = j;
            }
        }
        SheepView {
            score: softmin(&weighted, t),
            closest,
            herder_gap: herders.iter().copied().fold(f32::INFINITY, f32::min),
        }
    }

    /// Sheep `k`'s velocity: the best of [`HEADINGS`] headings at
    /// [`SHEEP_SPEED`] (the first best on ties), times the speed factor of
    /// where it stands now.
    pub fn sheep_velocity(&self, s: &Scene, k: usize) -> [f32; 2] {
        let p = s.sheep[k];
        let mut best = (f32::NEG_INFINITY, [0.0f32; 2]);
        for h in 0..HEADINGS {
            let angle = std::f32::consts::TAU * h as f32 / HEADINGS as f32;
            let v = [SHEEP_SPEED * angle.cos(), SHEEP_SPEED * angle.sin()];
            let q = [p[0] + v[0] * DT, p[1] + v[1] * DT];
            let score = self.sheep_view(s, k, q).score;
            if score > best.0 {
                best = (score, v);
            }
        }
        let here = self.sheep_view(s, k, p);
        let factor = if here.closest == 0 {
            SHEEP_SELF_SPEED / SHEEP_SPEED
        } else {
            // Full speed within four radii of a herder, then a Gaussian
            // fall-off of width 2 (no visible herder: no motion).
            let beyond = (here.herder_gap - 4.0 * RADIUS).max(0.0) / 2.0;
            (-0.5 * beyond * beyond).exp()
        };
        [factor * best.1[0], factor * best.1[1]]
    }

    /// Evaluation initial states (the paper's task, after the authors'
    /// `reset_eval`): sheep uniform left of the wall (x in [−4.59, −0.91]),
    /// herders at rest right of it (x in [0.5, 4.59]), redrawn until no
    /// `unsafe` holds; environment `e` from its own stream of `seed`.
    pub fn initial(&self, envs: usize, seed: u64) -> Batch {
        let mut b = self.empty(envs);
        for e in 0..envs {
            let mut rng = SplitMix64::stream(seed, e as u64);
            loop {
                let edge = ARENA - RADIUS;
                for k in 0..SHEEP {
                    b.sx[e * SHEEP + k] = uniform(&mut rng, -edge, -0.5 - RADIUS);
                    b.sy[e * SHEEP + k] = uniform(&mut rng, -edge, edge);
                }
                for i in 0..HERDERS {
                    let k = e * HERDERS + i;
                    b.px[k] = uniform(&mut rng, 0.5, edge);
                    b.py[k] = uniform(&mut rng, -edge, edge);
                    (b.vx[k], b.vy[k]) = (0.0, 0.0);
                }
                if self.unsafe_(&Self::scene(&b, e)) < 0.0 {
                    break;
                }
            }
        }
        b
    }

    /// Training initial states: environment `e` drawn by [`Herding::reset`]
    /// from its own stream of `seed`.
    pub fn training_initial(&self, envs: usize, seed: u64) -> Batch {
        let mut b = self.empty(envs);
        for e in 0..envs {
            let mut rng = SplitMix64::stream(seed, e as u64);
            self.reset(&mut b, e, &mut rng);
        }
        b
    }

    fn empty(&self, envs: usize) -> Batch {
        Batch {
            envs,
            sx: vec![0.0; envs * SHEEP],
            sy: vec![0.0; envs * SHEEP],
            px: vec![0.0; envs * HERDERS],
            py: vec![0.0; envs * HERDERS],
            vx: vec![0.0; envs * HERDERS],
            vy: vec![0.0; envs * HERDERS],
        }
    }

    /// Draws environment `e` anew for training, from the authors' mixture
    /// of starts, so that every stage of the task is seen early: anywhere
    /// (24 %), the task's layout (20 %), the herd already in the pen
    /// (25 %), a herder in the gap (1 %), the herd gathered near the pen
    /// (10 %) or near a gate (20 %).
    pub fn reset(&self, b: &mut Batch, e: usize, rng: &mut SplitMix64) {
        let u = rng.unit();
        let (sheep, herders, vel) = if u < 0.24 {
            self.start_anywhere(rng)
        } else if u < 0.44 {
            self.start_task(rng)
        } else if u < 0.69 {
            self.start_penned(rng)
        } else if u < 0.70 {
            let (sheep, mut herders, vel) = self.start_task(rng);
            let w = self.wall_thickness();
            herders[rng.below(HERDERS)] = [
                uniform(rng, -w - RADIUS, w + RADIUS),
                uniform(rng, GAP_Y - GAP_HALF + RADIUS, GAP_Y + GAP_HALF - RADIUS),
            ];
            (sheep, herders, vel)
        } else if u < 0.80 {
            self.start_gathered(rng, PEN)
        } else {
            let gate = GATES[rng.below(GATES.len())];
            self.start_gathered(rng, gate)
        };
        for (k, p) in sheep.iter().enumerate() {
            (b.sx[e * SHEEP + k], b.sy[e * SHEEP + k]) = (p[0], p[1]);
        }
        for (i, (p, v)) in herders.iter().zip(&vel).enumerate() {
            let k = e * HERDERS + i;
            (b.px[k], b.py[k]) = (p[0], p[1]);
            (b.vx[k], b.vy[k]) = (v[0], v[1]);
        }
    }

    /// A herder's velocity uniform in ±`share` of its limit.
    fn velocity(&self, rng: &mut SplitMix64, i: usize, share: f32) -> [f32; 2] {
        let v = share * self.limits[i].vel_max;
        [rng.symmetric() * v, rng.symmetric() * v]
    }

    fn start_anywhere(&self, rng: &mut SplitMix64) -> Start {
        let edge = ARENA - RADIUS;
        let sheep = std::array::from_fn(|_| [rng.symmetric() * edge, rng.symmetric() * edge]);
        let herders = std::array::from_fn(|_| [rng.symmetric() * edge, rng.symmetric() * edge]);
        let vel = std::array::from_fn(|i| self.velocity(rng, i, 1.0));
        (sheep, herders, vel)
    }

    fn start_task(&self, rng: &mut SplitMix64) -> Start {
        let sheep = std::array::from_fn(|_| [uniform(rng, -4.5, -0.5), uniform(rng, -4.5, 4.5)]);
        let herders = std::array::from_fn(|_| [uniform(rng, 0.5, 4.5), uniform(rng, -4.5, 4.5)]);
        let vel = std::array::from_fn(|i| self.velocity(rng, i, 0.5));
        (sheep, herders, vel)
    }

    /// The herd evenly spaced on a circle inside the pen, herders just
    /// outside it.
    fn start_penned(&self, rng: &mut SplitMix64) -> Start {
        use std::f32::consts::{PI, TAU};
        let turn = rng.unit() * TAU;
        let tightest = RADIUS / (PI / SHEEP as f32).sin();
        let ring = uniform(rng, 1.01 * tightest, 1.01 * (CIRCLE - RADIUS));
        let sheep = std::array::from_fn(|k| {
            let a = turn + TAU * k as f32 / SHEEP as f32;
            [PEN[0] + ring * a.cos(), PEN[1] + ring * a.sin()]
        });
        let herders = std::array::from_fn(|_| {
            let a = rng.unit() * TAU;
            let r = uniform(rng, ring + 2.1 * RADIUS, ring + 5.0 * RADIUS);
            [PEN[0] + r * a.cos(), PEN[1] + r * a.sin()]
        });
        let vel = std::array::from_fn(|i| self.velocity(rng, i, 0.5));
        (sheep, herders, vel)
    }

    /// The herd gathered in a circle near `centre` (two sheep on opposite
    /// sides of it, the third inside), the herders beyond the herd as seen
    /// from `centre`, ready to push it there.
    fn start_gathered(&self, rng: &mut SplitMix64, centre: [f32; 2]) -> Start {
        use std::f32::consts::{PI, TAU};
        let edge = ARENA - RADIUS;
        let smallest = RADIUS / (PI / SHEEP as f32).sin() + RADIUS;
        let radius = uniform(rng, smallest, CIRCLE);
        let offset = [rng.symmetric() * 2.5, rng.symmetric() * 2.5];
        let first = rng.unit() * TAU;
        let sheep = std::array::from_fn(|k| {
            let (a, frac) = match k {
                0 => (first, 1.0),
                1 => (first + PI, 1.0),
                _ => (rng.unit() * TAU, rng.unit()),
            };
            [
                (centre[0] + offset[0] + radius * frac * a.cos()).clamp(-edge, edge),
                (centre[1] + offset[1] + radius * frac * a.sin()).clamp(-edge, edge),
            ]
        });
        let bearing = offset[1].atan2(offset[0]);
        let reach = offset[0].hypot(offset[1]) + radius;
        let spread = (radius / reach).clamp(-0.999, 0.999).asin();
        let herders = std::array::from_fn(|_| {
            let a = bearing + rng.symmetric() * spread;
            let r = uniform(rng, reach + RADIUS, reach + 7.0 * RADIUS);
            [
                (centre[0] + r * a.cos()).clamp(-edge, edge),
                (centre[1] + r * a.sin()).clamp(-edge, edge),
            ]
        });
        let vel = std::array::from_fn(|i| self.velocity(rng, i, 0.5));
        (sheep, herders, vel)
    }

    /// One step of every environment under per-herder actions
    /// (`actions[env · HERDERS + herder]`, lattice indices), on `threads`
    /// threads: the sheep choose their velocities from where everyone is,
    /// then herders and sheep move.
    pub fn step(&self, b: &mut Batch, actions: &[u8], threads: usize) {
        let per = b.envs.div_ceil(threads.max(1)).max(1);
        let parts =
            b.sx.chunks_mut(per * SHEEP)
                .zip(b.sy.chunks_mut(per * SHEEP))
                .zip(b.px.chunks_mut(per * HERDERS))
                .zip(b.py.chunks_mut(per * HERDERS))
                .zip(b.vx.chunks_mut(per * HERDERS))
                .zip(b.vy.chunks_mut(per * HERDERS))
                .zip(actions.chunks(per * HERDERS))
                .map(|((((((sx, sy), px), py), vx), vy), actions)| Part {
                    env: self,
                    sx,
                    sy,
                    px,
                    py,
                    vx,
                    vy,
                    actions,
                });
        crate::parts::step_parts(parts, threads, Part::step);
    }
}

/// Sheep, herders and herders' velocities of a start.
type Start = ([[f32; 2]; SHEEP], [[f32; 2]; HERDERS], [[f32; 2]; HERDERS]);

/// Consecutive environments of a batch, stepped by one thread.
struct Part<'a> {
    env: &'a Herding,
    sx: &'a mut [f32],
    sy: &'a mut [f32],
    px: &'a mut [f32],
    py: &'a mut [f32],
    vx: &'a mut [f32],
    vy: &'a mut [f32],
    actions: &'a [u8],
}

impl Part<'_> {
    fn step(self) {
        for e in 0..self.sx.len() / SHEEP {
            let scene = Scene {
                sheep: std::array::from_fn(|k| [self.sx[e * SHEEP + k], self.sy[e * SHEEP + k]]),
                herders: std::array::from_fn(|i| {
                    [self.px[e * HERDERS + i], self.py[e * HERDERS + i]]
                }),
            };
            let v: [[f32; 2]; SHEEP] = std::array::from_fn(|k| self.env.sheep_velocity(&scene, k));
            for (i, l) in self.env.limits.iter().enumerate() {
                let k = e * HERDERS + i;
                let c = crate::double_int::command(self.actions.get(k).copied().unwrap_or(4));
                track(&mut self.px[k], &mut self.vx[k], c[0], l.acc_max, l.vel_max);
                track(&mut self.py[k], &mut self.vy[k], c[1], l.acc_max, l.vel_max);
            }
            for (k, v) in v.iter().enumerate() {
                self.sx[e * SHEEP + k] += v[0] * DT;
                self.sy[e * SHEEP + k] += v[1] * DT;
            }
        }
    }
}

/// The sheep's soft-minimum temperature: its error at most 5 % of the
/// arena's half-width over four terms (`T · ln 4`).
fn sheep_temperature() -> f32 {
    0.05 * ARENA / (SHEEP.max(HERDERS).max(4) as f32).ln()
}

/// Whether every sheep is wholly inside the circle of radius [`CIRCLE`]
/// about `c`.
fn in_circle(s: &Scene, c: [f32; 2]) -> bool {
    s.sheep.iter().all(|&p| dist(p, c) + RADIUS <= CIRCLE)
}

/// The dense `herded` predicate: +1 with every sheep wholly in the pen,
/// otherwise from −0.1 to −1 as the soft maximum of how far the sheep
/// stick out grows to the arena's half-width.
pub fn herded(s: &Scene) -> f32 {
    circle_dense(s, PEN)
}

/// The authors' dense "every sheep inside the circle about `c`" (their
/// `herded`; `gate<i>_dense` is the same about a gate, with the sparse
/// `gate<i>`'s sign): +1 inside, else from −0.1 to −1 as the soft maximum
/// of how far the sheep stick out grows to the arena's half-width.
pub fn circle_dense(s: &Scene, c: [f32; 2]) -> f32 {
    let out: [f32; SHEEP] = std::array::from_fn(|k| dist(s.sheep[k], c) + RADIUS - CIRCLE);
    if out.iter().all(|&d| d <= 0.0) {
        return 1.0;
    }
    let t = 0.1 * ARENA / (SHEEP as f32).ln();
    let far = (softmax(&out, t) / ARENA).clamp(0.0, 1.0);
    -(0.1 + 0.9 * far)
}

/// The sparse `gate_i` predicate's condition, for pictures and tests.
pub fn in_gate(s: &Scene, i: usize) -> bool {
    GATES.get(i).is_some_and(|&g| in_circle(s, g))
}

fn dist(a: [f32; 2], b: [f32; 2]) -> f32 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

fn uniform(rng: &mut SplitMix64, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * rng.unit()
}

#[cfg(test)]
mod tests {
    use super::*;

    const FAR: [[f32; 2]; 2] = [[-4.5, 4.5], [-4.5, -4.5]];

    fn scene(sheep: [[f32; 2]; SHEEP], herders: [[f32; 2]; HERDERS]) -> Scene {
        Scene { sheep, herders }
    }

    fn close(a: [f32; 2], b: [f32; 2], tol: f32) -> bool {
        (a[0] - b[0]).abs() < tol && (a[1] - b[1]).abs() < tol
    }

    /// A sheep 1 m east of a herder, every other thing far: the herder's
    /// term (1 − 0.82)/2 = 0.09 is the smallest by more than 3, so the
    /// score is the herder distance and the best heading is straight away
    /// from it (heading 0, east); the herder is within four radii, so the
    /// speed factor is 1: v = (0.4, 0).
    #[test]
    fn sheep_flees_a_near_herder_at_full_speed() {
        let env = Herding::default();
        let s = scene([[-2.5, 0.0], FAR[0], FAR[1]], [[-3.5, 0.0], [3.0, -3.0]]);
        let here = env.sheep_view(&s, 0, s.sheep[0]);
        assert_eq!(here.closest, 1);
        assert!((here.herder_gap - 0.18).abs() < 1e-5);
        let v = env.sheep_velocity(&s, 0);
        assert!(close(v, [0.4, 0.0], 1e-6), "{v:?}");
    }

    /// The herder 3 m away: gap 3 − 0.82 = 2.18, beyond the free range of
    /// 4 · 0.41 = 1.64 by 0.54, so the factor is exp(−½ (0.54/2)²) =
    /// exp(−0.03645) = 0.964206.
    #[test]
    fn sheep_slow_down_as_the_herder_gets_further() {
        let env = Herding::default();
        let s = scene([[-1.5, 0.0], FAR[0], FAR[1]], [[-4.5, 0.0], [3.0, -3.0]]);
        let v = env.sheep_velocity(&s, 0);
        assert!(close(v, [0.4 * 0.964_206, 0.0], 1e-5), "{v:?}");
        // A step moves the sheep by v · dt; the herders' actions do not
        // change what the sheep chose (they decide first).
        let mut b = Herding::default().empty(1);
        for (k, p) in s.sheep.iter().enumerate() {
            (b.sx[k], b.sy[k]) = (p[0], p[1]);
        }
        for (i, p) in s.herders.iter().enumerate() {
            (b.px[i], b.py[i]) = (p[0], p[1]);
        }
        // Herder 0 pushes east (towards the sheep) at once: ignored this step.
        env.step(&mut b, &[5, 4], 1);
        assert!((b.sx[0] - (-1.5 + 0.08 * 0.964_206)).abs() < 1e-5);
        assert!(b.sy[0].abs() < 1e-6);
    }

    /// Another sheep 0.9 m north (gap 0.08, weighted 0.8) is the nearest
    /// thing, the herders are behind the wall: the sheep heads due south
    /// (heading 12 of 16) at 0.05.
    #[test]
    fn sheep_crowded_by_sheep_move_slowly_apart() {
        let env = Herding::default();
        let s = scene(
            [[-2.5, 0.0], [-2.5, 0.9], [-4.5, -4.5]],
            [[3.0, 0.0], [3.0, -3.0]],
        );
        let here = env.sheep_view(&s, 0, s.sheep[0]);
        assert_eq!(here.closest, 0);
        assert_eq!(
            here.herder_gap,
            f32::INFINITY,
            "both herders behind the wall"
        );
        let v = env.sheep_velocity(&s, 0);
        assert!(close(v, [0.0, -0.05], 1e-6), "{v:?}");
    }

    /// A herder across the wall is not seen: with nothing else near, the
    /// nearest thing is the arena's edge and the sheep stays exactly where
    /// it is. The same herder on the sheep's side, 2 m west, drives it
    /// east at full speed (gap 1.18 < 1.64).
    #[test]
    fn herders_behind_the_wall_do_not_count() {
        let env = Herding::default();
        let behind = scene([[-1.0, -2.0], FAR[0], FAR[1]], [[1.0, -2.0], [4.0, 4.0]]);
        let here = env.sheep_view(&behind, 0, behind.sheep[0]);
        assert_eq!(here.herder_gap, f32::INFINITY);
        assert_eq!(here.closest, 2);
        assert_eq!(env.sheep_velocity(&behind, 0), [0.0, 0.0]);
        let beside = scene([[-1.0, -2.0], FAR[0], FAR[1]], [[-3.0, -2.0], [4.0, 4.0]]);
        let v = env.sheep_velocity(&beside, 0);
        assert!(close(v, [0.4, 0.0], 1e-6), "{v:?}");
        // Through the gap the herder is seen: the segment at y = 2.5 passes
        // between the wall's halves.
        let gap = scene([[-1.0, 2.5], FAR[0], FAR[1]], [[1.0, 2.5], [4.0, -4.0]]);
        let here = env.sheep_view(&gap, 0, gap.sheep[0]);
        assert!((here.herder_gap - (2.0 - 0.82)).abs() < 1e-5);
    }

    /// The slab test against hand-drawn segments.
    #[test]
    fn segments_against_the_wall() {
        let [lower, upper] = Herding::default().walls();
        assert_eq!(lower.hi, [0.025, 2.5 - 1.23]);
        assert_eq!(upper.lo, [-0.025, 2.5 + 1.23]);
        assert!(lower.hit_by([-1.0, 0.0], [1.0, 0.0]));
        assert!(!lower.hit_by([-1.0, 2.0], [1.0, 2.0]), "through the gap");
        assert!(
            lower.hit_by([-1.0, 2.0], [1.0, 0.0]),
            "diagonal, crosses x = 0 at y = 1"
        );
        assert!(!lower.hit_by([-1.0, 0.0], [-0.5, 0.0]), "stops short");
        assert!(lower.hit_by([0.0, -6.0], [0.0, -4.0]), "along the wall");
        assert!(!upper.hit_by([-1.0, 0.0], [1.0, 0.0]));
        assert!((lower.distance([0.5, 0.0]) - 0.475).abs() < 1e-6);
        assert!((lower.distance([0.0, 2.5]) - 1.23).abs() < 1e-6);
        assert_eq!(lower.distance([0.0, 0.0]), 0.0);
    }

    /// Gates and pen at chosen states, and the dense `herded` value by
    /// hand: one sheep sticking out by 1.0, two at the centre (−1.39):
    /// T = 0.5 / ln 3 = 0.455120, soft max = 1 + T ln(1 + 2 e^{−2.39/T})
    /// = 1.004740, value −(0.1 + 0.9 · 1.004740 / 5) = −0.280853.
    /// With `relative` the signals end with each herder's vector to each
    /// sheep, by hand at a chosen state; the numbers before are the
    /// authors' state and predicates, unchanged.
    #[test]
    fn relative_vectors_by_hand() {
        let plain = Herding::default();
        let env = plain.with_relative(true);
        let mut b = env.empty(1);
        for (k, p) in [[-3.0, 0.0], [-4.0, 4.0], [-1.0, -2.0]].iter().enumerate() {
            (b.sx[k], b.sy[k]) = (p[0], p[1]);
        }
        for (i, p) in [[2.0, 1.0], [-2.0, 3.0]].iter().enumerate() {
            (b.px[i], b.py[i]) = (p[0], p[1]);
        }
        assert_eq!(env.signal_dim(), plain.signal_dim() + 12);
        let names: Vec<String> = env.signal_layout().into_iter().map(|s| s.name).collect();
        assert_eq!(names[names.len() - 6], "herder0.to_sheep0");
        assert_eq!(names[names.len() - 1], "herder1.to_sheep2");
        let mut sig = vec![f32::NAN; env.signal_dim()];
        env.signals(&b, 0, &mut sig);
        let mut authors = vec![f32::NAN; plain.signal_dim()];
        plain.signals(&b, 0, &mut authors);
        let n = authors.len();
        assert_eq!(sig[..n], authors[..]);
        // Herder 0 at (2, 1): sheep (−3, 0), (−4, 4), (−1, −2) are (−5, −1),
        // (−6, 3), (−3, −3) away; herder 1 at (−2, 3): (−1, −3), (−2, 1),
        // (1, −5).
        assert_eq!(
            sig[n..],
            [-5.0, -1.0, -6.0, 3.0, -3.0, -3.0, -1.0, -3.0, -2.0, 1.0, 1.0, -5.0]
        );
        let scales = env.signal_scales();
        assert_eq!(scales.len(), env.signal_dim());
        assert_eq!(scales[n..], [1.0 / ARENA; 12]);
    }

    #[test]
    fn gates_and_pen_by_hand() {
        let g = GATES[0];
        let inside = scene(
            [g, [g[0] + 1.38, g[1]], [g[0], g[1] - 1.38]],
            [[3.0, 0.0], [3.0, 1.0]],
        );
        assert!(in_gate(&inside, 0) && !in_gate(&inside, 1));
        let out = scene([g, [g[0] + 1.4, g[1]], g], [[3.0, 0.0], [3.0, 1.0]]);
        assert!(!in_gate(&out, 0));
        let penned = scene(
            [PEN, [PEN[0] + 1.38, PEN[1]], PEN],
            [[0.5, 0.0], [0.5, 1.0]],
        );
        assert_eq!(herded(&penned), 1.0);
        let sticking = scene(
            [[PEN[0] + 2.39, PEN[1]], PEN, PEN],
            [[0.5, 0.0], [0.5, 1.0]],
        );
        assert!(
            (herded(&sticking) - (-0.280_853)).abs() < 1e-5,
            "{}",
            herded(&sticking)
        );
        // The dense gate has the sparse gate's sign.
        assert_eq!(circle_dense(&inside, GATES[0]), 1.0);
        assert!(circle_dense(&out, GATES[0]) < 0.0 && circle_dense(&inside, GATES[1]) < 0.0);
        let far = scene([[-4.5, 4.5]; 3], [[0.5, 0.0], [0.5, 1.0]]);
        // ‖(−7.3, 7.3)‖ + 0.41 − 1.8 = 8.934 > 5: clipped to −1.
        assert!((herded(&far) + 1.0).abs() < 1e-6);
    }

    /// `unsafe` at chosen states: a herder touching a sheep, the herders
    /// overlapping, a herder at the edge or against the wall (both also
    /// end the episode); and the dense value with one pair 0.2 apart and
    /// the rest far: −(0.1 + 0.9 · 0.2/0.41) = −0.539024.
    #[test]
    fn unsafe_by_hand() {
        let env = Herding::default();
        let sheep = [[-3.0, 0.0], [-4.0, 4.0], [-4.0, -4.0]];
        let at = |h: [[f32; 2]; 2]| {
            let mut b = env.empty(1);
            for (k, p) in sheep.iter().enumerate() {
                (b.sx[k], b.sy[k]) = (p[0], p[1]);
            }
            for (i, p) in h.iter().enumerate() {
                (b.px[i], b.py[i]) = (p[0], p[1]);
            }
            let mut sig = vec![0.0; env.signal_dim()];
            env.signals(&b, 0, &mut sig);
            let n = env.signal_dim();
            let (sparse_part, dense) = (sig[n - 2], sig[n - 1]);
            assert_eq!(
                sparse_part > 0.0,
                dense > 0.0,
                "unsafe_dense has unsafe's sign"
            );
            (sparse_part, env.terminated(&b, 0))
        };
        assert_eq!(
            at([[-2.2, 0.0], [3.0, 3.0]]),
            (1.0, false),
            "0.8 from a sheep"
        );
        assert_eq!(
            at([[2.0, 0.0], [2.8, 0.0]]),
            (1.0, false),
            "herders 0.8 apart"
        );
        assert_eq!(
            at([[4.7, 0.0], [2.0, 2.0]]),
            (1.0, true),
            "0.3 from the edge"
        );
        assert_eq!(
            at([[0.4, 0.0], [2.0, 2.0]]),
            (1.0, true),
            "0.375 from the wall"
        );
        let (v, ended) = at([[0.0, 2.5], [2.0, -2.0]]);
        assert!(!ended && v < 0.0, "in the middle of the gap");
        let mut b = env.empty(1);
        for (k, p) in sheep.iter().enumerate() {
            (b.sx[k], b.sy[k]) = (p[0], p[1]);
        }
        (b.px[0], b.py[0], b.px[1], b.py[1]) = (0.7, 0.0, 2.0, -2.0);
        // unsafe_dense: herder 0 0.675 from the wall, 0.265 clear:
        // −0.1 − 0.9 · 0.53 = −0.577; everything else over 0.5 m clear.
        assert!((env.unsafe_dense(&Herding::scene(&b, 0)) + 0.577).abs() < 1e-5);
        let (v, _) = at([[-3.0, 1.02], [3.0, 3.0]]);
        assert!((v - (-0.539_024)).abs() < 1e-4, "{v}");
        // The hardware wall is 0.95 thick: 0.9 from its centre line is
        // 0.425 from its face, just clear; 0.8 is not.
        let hw = Herding::new(Variant::Hardware);
        let s = |x: f32| scene(sheep, [[x, 0.0], [2.0, 2.0]]);
        assert!(!hw.herder_out(&s(0.9)) && hw.herder_out(&s(0.8)));
        assert!(!env.herder_out(&s(0.8)));
    }

    /// The herders move by the shared velocity tracking with their own
    /// limits: herder 1 (acc 4, vel 2), command +1 on x from rest:
    /// kp = 0.5 · 4 / 2 = 1, acc = clip(1 · 4, ±4) = 4, p' = ½ · 4 · 0.04
    /// = 0.08, v' = 0.8; herder 0 as the double integrator (0.04, 0.4).
    #[test]
    fn heterogeneous_herders_by_hand() {
        let env = Herding::default();
        let mut b = env.empty(1);
        let sheep = [[-3.0, 0.0], [-4.0, 4.0], [-4.0, -4.0]];
        for (k, p) in sheep.iter().enumerate() {
            (b.sx[k], b.sy[k]) = (p[0], p[1]);
        }
        (b.px[0], b.py[0], b.px[1], b.py[1]) = (2.0, 0.0, 3.0, 0.0);
        env.step(&mut b, &[5, 5], 1);
        assert!((b.px[0] - 2.04).abs() < 1e-6 && (b.vx[0] - 0.4).abs() < 1e-6);
        assert!((b.px[1] - 3.08).abs() < 1e-6 && (b.vx[1] - 0.8).abs() < 1e-6);
    }

    /// The same batch gives the same episodes whatever the thread split,
    /// and the sheep do move.
    #[test]
    fn deterministic_across_thread_counts() {
        let env = Herding::default();
        let mut rng = SplitMix64(3);
        let mut one = env.training_initial(29, 9);
        let mut two = one.clone();
        let start = one.clone();
        for _ in 0..60 {
            let a: Vec<u8> = (0..29 * HERDERS).map(|_| rng.below(9) as u8).collect();
            env.step(&mut one, &a, 1);
            env.step(&mut two, &a, 4);
        }
        assert_eq!(one, two);
        assert!(one.sx.iter().zip(&start.sx).any(|(a, b)| a != b));
    }

    /// Evaluation starts are the task's: sheep left of the wall, herders
    /// right of it at rest, nothing unsafe.
    #[test]
    fn evaluation_starts_are_the_task() {
        let env = Herding::default();
        let b = env.initial(200, 4);
        for e in 0..200 {
            let s = Herding::scene(&b, e);
            assert!(s
                .sheep
                .iter()
                .all(|p| p[0] <= -0.909 && p[1].abs() <= 4.5901));
            assert!(s.herders.iter().all(|p| p[0] >= 0.5));
            assert!(env.unsafe_(&s) < 0.0);
        }
        assert!(b.vx.iter().chain(&b.vy).all(|&v| v == 0.0));
    }
}
