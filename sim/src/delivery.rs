//! The authors' Delivery environment (docs/design.md, "Environments"):
//! two drones recurrently deliver to their own targets and resupply at a
//! slow truck, in the double integrator's arena with its five boxes.
//!
//! - Agents 0 and 1 are drones (`acc_max 2`, `vel_max 1`), agent 2 the
//!   truck (`acc_max 1`, `vel_max 0.1`); radius 0.2; the same velocity
//!   tracking as [`crate::double_int`] with each agent's own limits.
//! - Target `i` belongs to drone `i` (radius 0.5): when the drone is within
//!   0.3 of its centre at the start of a step, the target jumps to a new
//!   centre uniform in ±4.8 outside the boxes. Each environment draws its
//!   jumps from its own stream (the authors draw one jump per step number
//!   for the whole batch), so a run is the same whatever the thread split.
//! - An episode ends when an agent enters a box or leaves the arena
//!   (collisions are a predicate, not an end, as in the authors' code).
//! - The hardware variant ([`Variant::Hardware`]) replaces the five boxes
//!   by four ground boxes (half-size 1 at (±2.75, ±2.75)) that no agent
//!   may touch, and adds a no-fly zone for the drones (half-size 2.2 at the
//!   origin; the truck drives through it): the `no_fly` predicate, which
//!   also ends an episode. Touching is the authors' test for these boxes:
//!   the Euclidean distance from the agent's centre to the box below its
//!   radius.
//! - Initial states: agents uniform in ±4.7 at box margin ≥ 0.5, the
//!   drones at least [`AERIAL_COLLIDE`] apart (no safety predicate holds
//!   at a start), velocities uniform in ±their `vel_max`; targets as
//!   after a jump.
//!
//! The spec schema of `env delivery` is [`Delivery::signal_layout`]; the
//! trainer reaches the simulator through [`crate::env::Env`].

use crate::double_int::{
    dense_safety, obstacle_clearance, obstacle_margin, sparse, track, Limits, Signal, SignalKind,
    ARENA,
};
use crate::rng::SplitMix64;
pub use crate::variant::Variant;

/// Drones, then the truck.
pub const AGENTS: usize = 3;
/// The agents with a target of their own.
pub const DRONES: usize = 2;
/// Radius of every agent.
pub const RADIUS: f32 = 0.2;
/// A drone is at its target within this distance of the centre
/// (target radius 0.5 minus the agent radius).
pub const TARGET_REACH: f32 = 0.3;
/// A drone is at the truck within this distance.
pub const BASE_REACH: f32 = RADIUS;
/// Two drones closer than this collide.
pub const AERIAL_COLLIDE: f32 = 2.0 * RADIUS;
/// New target centres are uniform in ±this.
pub const TARGET_SPAWN: f32 = ARENA - RADIUS;
/// Bumped whenever a change here changes what a policy trained on this
/// simulator learns (signals, dynamics, resets), so that benchmarks can
/// tell results of different versions apart. 2: dense target and base
/// predicates. 3: dense obstacle, no-fly and collision predicates. 4:
/// each drone's own signals named as its own ([`OWNED_TOKENS`]), so that
/// a shared actor's views relabel them (dynamics and signals unchanged).
/// 5: the drones never start closer than [`AERIAL_COLLIDE`] (1.2 % of
/// the evaluation starts did).
pub const VERSION: u32 = 5;
/// The tokens besides `agent<k>` that number drone `k`'s own signals:
/// its target (`target<k>.pos`) and its predicates (`ag<k>_target<k>`,
/// `ag<k>_base`, their dense twins). A shared actor's view relabels them
/// with the drone (`dvgc::blob::views`), so each drone reads its own
/// target where the first drone's is.
pub const OWNED_TOKENS: [&str; 2] = ["target", "ag"];
/// Steps per training episode.
pub const TRAIN_HORIZON: usize = 100;
/// Steps per evaluation episode.
pub const EVAL_HORIZON: usize = 200;

/// The drones' and the truck's limits, in agent order.
pub const LIMITS: [Limits; AGENTS] = [
    Limits {
        acc_max: 2.0,
        vel_max: 1.0,
    },
    Limits {
        acc_max: 2.0,
        vel_max: 1.0,
    },
    Limits {
        acc_max: 1.0,
        vel_max: 0.1,
    },
];

/// A batch of environments, struct of arrays (`[env · AGENTS + agent]`,
/// targets `[env · DRONES + drone]`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Batch {
    pub envs: usize,
    pub px: Vec<f32>,
    pub py: Vec<f32>,
    pub vx: Vec<f32>,
    pub vy: Vec<f32>,
    pub tx: Vec<f32>,
    pub ty: Vec<f32>,
    /// Per environment, the stream its targets' jumps come from.
    pub jumps: Vec<SplitMix64>,
}

/// The Delivery environment in one of its layouts.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Delivery {
    pub variant: Variant,
    /// Whether the signals end with each drone's vectors to its target
    /// and to the truck (`agent<i>.to_target`, `agent<i>.to_truck`; a
    /// spec asks with `env delivery { relative = true }`). The authors'
    /// state has only the absolute positions, from which a network must
    /// learn the differences itself; these give them directly.
    pub relative: bool,
    /// Whether the signals end with each agent's own view of the boxes
    /// (`agent<i>.box_dense`: the dense obstacle predicate of that agent
    /// alone, the no-fly zone included for a drone; `agent<i>.box_dir`:
    /// the unit vector away from the nearest box; a spec asks with `env
    /// delivery { clearance = true }`). The team's `obstacles_dense` is
    /// the most endangered agent's, so it does not say which agent is in
    /// danger nor which way is out; the double integrator gives every
    /// agent its own `obstacle_distance`.
    pub clearance: bool,
    /// Whether the signals end with what keeps the agents apart and in
    /// the arena (a spec asks with `env delivery { separation = true }`):
    /// each drone's vector to the other drone (`agent<i>.to_drone`), each
    /// agent's own dense edge predicate (`agent<i>.edge_dense`) and the
    /// team's (`oob_dense`, the most endangered agent's, for specs). The
    /// team's `aerial_collide_dense` says how close the drones are but
    /// not where the other one is relative to each, and `oob` is sparse:
    /// with both legs learned, the drones' meetings and the arena's edge
    /// are most of what is left of the crashes.
    pub separation: bool,
}

/// Step of the central differences that give `agent<i>.box_dir`, m.
const DIR_STEP: f32 = 1e-3;

/// The hardware layout's ground boxes: centre and half-size.
pub const GROUND_BOXES: [([f32; 2], f32); 4] = [
    ([-2.75, -2.75], 1.0),
    ([-2.75, 2.75], 1.0),
    ([2.75, -2.75], 1.0),
    ([2.75, 2.75], 1.0),
];
/// The hardware layout's no-fly zone for the drones: centre and half-size.
pub const NO_FLY: ([f32; 2], f32) = ([0.0, 0.0], 2.2);

/// Euclidean distance from `(x, y)` to the square of half-size `h` about
/// `c`, negative inside (the box's signed distance).
fn box_distance(c: [f32; 2], h: f32, x: f32, y: f32) -> f32 {
    let qx = (x - c[0]).abs() - h;
    let qy = (y - c[1]).abs() - h;
    qx.max(0.0).hypot(qy.max(0.0)) + qx.max(qy).min(0.0)
}

impl Delivery {
    pub fn new(variant: Variant) -> Self {
        Delivery {
            variant,
            relative: false,
            clearance: false,
            separation: false,
        }
    }

    /// The same layout with (or without) the relative vectors.
    pub fn with_relative(self, relative: bool) -> Self {
        Delivery { relative, ..self }
    }

    /// The same layout with (or without) each agent's view of the boxes.
    pub fn with_clearance(self, clearance: bool) -> Self {
        Delivery { clearance, ..self }
    }

    /// The same layout with (or without) the separation signals.
    pub fn with_separation(self, separation: bool) -> Self {
        Delivery { separation, ..self }
    }

    /// An agent's clearance to the arena's edge in metres, negative
    /// exactly where it is out of bounds (`oob`).
    pub fn edge_clearance(x: f32, y: f32) -> f32 {
        (ARENA - RADIUS) - x.abs().max(y.abs())
    }

    /// Agent `i`'s clearance in metres to everything it may not touch:
    /// the boxes, and for a drone the no-fly zone; negative exactly where
    /// it touches one.
    pub fn agent_clearance(&self, i: usize, x: f32, y: f32) -> f32 {
        let boxes = self.box_clearance(x, y);
        if i < DRONES {
            boxes.min(self.no_fly_clearance(x, y))
        } else {
            boxes
        }
    }

    /// The unit vector along which agent `i`'s clearance grows fastest at
    /// `(x, y)` (central differences of [`Delivery::agent_clearance`]);
    /// `(0, 0)` where it is flat.
    pub fn away_from_boxes(&self, i: usize, x: f32, y: f32) -> [f32; 2] {
        let c = |x: f32, y: f32| self.agent_clearance(i, x, y);
        let gx = c(x + DIR_STEP, y) - c(x - DIR_STEP, y);
        let gy = c(x, y + DIR_STEP) - c(x, y - DIR_STEP);
        let norm = gx.hypot(gy);
        if norm.is_finite() && norm > 1e-9 {
            [gx / norm, gy / norm]
        } else {
            [0.0, 0.0]
        }
    }

    /// A target centre uniform in ±[`TARGET_SPAWN`] outside every box
    /// (simulated layout, the authors' test: normalised margin ≥ the agent
    /// radius) or a radius clear of the ground boxes and the no-fly zone
    /// (hardware).
    pub fn spawn_target(&self, rng: &mut SplitMix64) -> [f32; 2] {
        loop {
            let (x, y) = (
                rng.symmetric() * TARGET_SPAWN,
                rng.symmetric() * TARGET_SPAWN,
            );
            if self.clear(x, y, true, RADIUS) {
                return [x, y];
            }
        }
    }

    /// Whether an agent at `(x, y)` (a drone or the truck) is at least
    /// `margin` clear of what it must avoid: the boxes' normalised margin
    /// in the simulated layout, the Euclidean distance to the ground boxes
    /// and (drones) the no-fly zone in the hardware one.
    pub fn clear(&self, x: f32, y: f32, drone: bool, margin: f32) -> bool {
        match self.variant {
            Variant::Sim => obstacle_margin(x, y) >= margin,
            Variant::Hardware => {
                GROUND_BOXES
                    .iter()
                    .all(|&(c, h)| box_distance(c, h, x, y) >= margin)
                    && (!drone || box_distance(NO_FLY.0, NO_FLY.1, x, y) >= margin)
            }
        }
    }

    /// Whether an agent at `(x, y)` is in a box (hardware: touches a
    /// ground box).
    pub fn in_box(&self, x: f32, y: f32) -> bool {
        match self.variant {
            Variant::Sim => obstacle_margin(x, y) < 0.0,
            Variant::Hardware => GROUND_BOXES
                .iter()
                .any(|&(c, h)| box_distance(c, h, x, y) < RADIUS),
        }
    }

    /// An agent's clearance to the boxes in metres, negative exactly where
    /// [`Delivery::in_box`] holds: the metric L∞ clearance of the double
    /// integrator's boxes (simulated layout), the distance to the nearest
    /// ground box less a radius (hardware).
    pub fn box_clearance(&self, x: f32, y: f32) -> f32 {
        match self.variant {
            Variant::Sim => obstacle_clearance(x, y),
            Variant::Hardware => GROUND_BOXES
                .iter()
                .map(|&(c, h)| box_distance(c, h, x, y) - RADIUS)
                .fold(f32::INFINITY, f32::min),
        }
    }

    /// A drone's clearance to the no-fly zone, negative exactly where
    /// [`Delivery::in_no_fly`] holds (infinite in the simulated layout).
    pub fn no_fly_clearance(&self, x: f32, y: f32) -> f32 {
        match self.variant {
            Variant::Sim => f32::INFINITY,
            Variant::Hardware => box_distance(NO_FLY.0, NO_FLY.1, x, y) - RADIUS,
        }
    }

    /// Whether a drone at `(x, y)` touches the no-fly zone (never in the
    /// simulated layout).
    pub fn in_no_fly(&self, x: f32, y: f32) -> bool {
        self.variant == Variant::Hardware && box_distance(NO_FLY.0, NO_FLY.1, x, y) < RADIUS
    }

    /// The signals, in the order [`Delivery::signals`] writes them (the
    /// spec schema's order).
    pub fn signal_layout(&self) -> Vec<Signal> {
        use SignalKind::{Direction, Position, Predicate, Velocity};
        let mut s = Vec::new();
        let mut push = |name: String, width: usize, kind: SignalKind| {
            s.push(Signal { name, width, kind });
        };
        for i in 0..AGENTS {
            push(format!("agent{i}.pos"), 2, Position);
            push(format!("agent{i}.vel"), 2, Velocity);
        }
        for i in 0..DRONES {
            push(format!("target{i}.pos"), 2, Position);
        }
        for p in [
            "ag0_target0",
            "ag1_target1",
            "ag0_base",
            "ag1_base",
            "ag0_target0_dense",
            "ag1_target1_dense",
            "ag0_base_dense",
            "ag1_base_dense",
            "obstacles",
        ] {
            push(p.to_string(), 1, Predicate);
        }
        if self.variant == Variant::Hardware {
            push("no_fly".to_string(), 1, Predicate);
        }
        for p in ["oob", "aerial_collide", "obstacles_dense"] {
            push(p.to_string(), 1, Predicate);
        }
        if self.variant == Variant::Hardware {
            push("no_fly_dense".to_string(), 1, Predicate);
        }
        push("aerial_collide_dense".to_string(), 1, Predicate);
        if self.relative {
            for i in 0..DRONES {
                push(format!("agent{i}.to_target"), 2, Position);
                push(format!("agent{i}.to_truck"), 2, Position);
            }
        }
        if self.clearance {
            for i in 0..AGENTS {
                push(format!("agent{i}.box_dense"), 1, Predicate);
                push(format!("agent{i}.box_dir"), 2, Direction);
            }
        }
        if self.separation {
            for i in 0..DRONES {
                push(format!("agent{i}.to_drone"), 2, Position);
            }
            for i in 0..AGENTS {
                push(format!("agent{i}.edge_dense"), 1, Predicate);
            }
            push("oob_dense".to_string(), 1, Predicate);
        }
        s
    }

    /// A scale per signal number that brings it to about ±1, for the
    /// networks' inputs: positions over the arena's half-width, each
    /// agent's velocity over its own `vel_max`, predicates as they are.
    pub fn signal_scales(&self) -> Vec<f32> {
        let mut scales = Vec::with_capacity(self.signal_dim());
        for l in LIMITS {
            scales.extend([1.0 / ARENA, 1.0 / ARENA, 1.0 / l.vel_max, 1.0 / l.vel_max]);
        }
        for s in self.signal_layout().iter().skip(2 * AGENTS) {
            scales.extend(std::iter::repeat_n(s.kind.scale(), s.width));
        }
        scales
    }

    /// Width of the signal vector.
    pub fn signal_dim(&self) -> usize {
        self.signal_layout().iter().map(|s| s.width).sum()
    }

    /// Writes every signal of environment `e` into `out` (length
    /// [`Delivery::signal_dim`]).
    pub fn signals(&self, b: &Batch, e: usize, out: &mut [f32]) {
        let a = |i: usize| e * AGENTS + i;
        let t = |i: usize| e * DRONES + i;
        let mut w = 0;
        let mut push = |v: f32| {
            out[w] = v;
            w += 1;
        };
        for i in 0..AGENTS {
            push(b.px[a(i)]);
            push(b.py[a(i)]);
            push(b.vx[a(i)]);
            push(b.vy[a(i)]);
        }
        for i in 0..DRONES {
            push(b.tx[t(i)]);
            push(b.ty[t(i)]);
        }
        for i in 0..DRONES {
            push(sparse(at_target(b, e, i)));
        }
        let truck = (b.px[a(AGENTS - 1)], b.py[a(AGENTS - 1)]);
        let to_truck = |i: usize| (b.px[a(i)] - truck.0).hypot(b.py[a(i)] - truck.1);
        for i in 0..DRONES {
            push(sparse(to_truck(i) < BASE_REACH));
        }
        for i in 0..DRONES {
            let d = (b.px[a(i)] - b.tx[t(i)]).hypot(b.py[a(i)] - b.ty[t(i)]);
            push(dense(d, TARGET_REACH));
        }
        for i in 0..DRONES {
            push(dense(to_truck(i), BASE_REACH));
        }
        push(sparse(
            (0..AGENTS).any(|i| self.in_box(b.px[a(i)], b.py[a(i)])),
        ));
        if self.variant == Variant::Hardware {
            push(sparse(
                (0..DRONES).any(|i| self.in_no_fly(b.px[a(i)], b.py[a(i)])),
            ));
        }
        push(sparse(
            (0..AGENTS).any(|i| out_of_bounds(b.px[a(i)], b.py[a(i)])),
        ));
        let drones = (b.px[a(0)] - b.px[a(1)]).hypot(b.py[a(0)] - b.py[a(1)]);
        push(sparse(drones < AERIAL_COLLIDE));
        // The dense ones: the most endangered agent's.
        let worst = |f: &dyn Fn(f32, f32) -> f32, n: usize| {
            (0..n)
                .map(|i| dense_safety(f(b.px[a(i)], b.py[a(i)])))
                .fold(-1.0f32, f32::max)
        };
        push(worst(&|x, y| self.box_clearance(x, y), AGENTS));
        if self.variant == Variant::Hardware {
            push(worst(&|x, y| self.no_fly_clearance(x, y), DRONES));
        }
        push(dense_safety(drones - AERIAL_COLLIDE));
        if self.relative {
            for i in 0..DRONES {
                push(b.tx[t(i)] - b.px[a(i)]);
                push(b.ty[t(i)] - b.py[a(i)]);
                push(truck.0 - b.px[a(i)]);
                push(truck.1 - b.py[a(i)]);
            }
        }
        if self.clearance {
            for i in 0..AGENTS {
                let (x, y) = (b.px[a(i)], b.py[a(i)]);
                push(dense_safety(self.agent_clearance(i, x, y)));
                let [dx, dy] = self.away_from_boxes(i, x, y);
                push(dx);
                push(dy);
            }
        }
        if self.separation {
            for i in 0..DRONES {
                let other = DRONES - 1 - i;
                push(b.px[a(other)] - b.px[a(i)]);
                push(b.py[a(other)] - b.py[a(i)]);
            }
            for i in 0..AGENTS {
                push(dense_safety(Self::edge_clearance(b.px[a(i)], b.py[a(i)])));
            }
            push(worst(&Self::edge_clearance, AGENTS));
        }
    }

    /// Whether environment `e` has ended: an agent in a box or out of
    /// bounds, or a drone in the no-fly zone.
    pub fn terminated(&self, b: &Batch, e: usize) -> bool {
        (0..AGENTS).any(|i| self.agent_out(b, e, i))
    }

    /// Whether agent `i` of environment `e` is where it ends the episode:
    /// in a box, out of bounds, or (a drone) in the no-fly zone.
    pub fn agent_out(&self, b: &Batch, e: usize, i: usize) -> bool {
        let (x, y) = (b.px[e * AGENTS + i], b.py[e * AGENTS + i]);
        self.in_box(x, y) || out_of_bounds(x, y) || (i < DRONES && self.in_no_fly(x, y))
    }

    /// A batch of `envs` initial states, environment `e` from its own
    /// stream of `seed`.
    pub fn initial(&self, envs: usize, seed: u64) -> Batch {
        let mut b = Batch {
            envs,
            px: vec![0.0; envs * AGENTS],
            py: vec![0.0; envs * AGENTS],
            vx: vec![0.0; envs * AGENTS],
            vy: vec![0.0; envs * AGENTS],
            tx: vec![0.0; envs * DRONES],
            ty: vec![0.0; envs * DRONES],
            jumps: vec![SplitMix64(0); envs],
        };
        for e in 0..envs {
            let mut rng = SplitMix64::stream(seed, e as u64);
            self.reset(&mut b, e, &mut rng);
        }
        b
    }

    /// Draws environment `e` anew.
    pub fn reset(&self, b: &mut Batch, e: usize, rng: &mut SplitMix64) {
        for (i, l) in LIMITS.iter().enumerate() {
            let k = e * AGENTS + i;
            loop {
                let (x, y) = (rng.symmetric() * 4.7, rng.symmetric() * 4.7);
                // The drones do not start in collision either: no safety
                // predicate holds at a start, as the authors sample them.
                let apart = i >= DRONES
                    || (0..i).all(|j| {
                        let o = e * AGENTS + j;
                        (x - b.px[o]).hypot(y - b.py[o]) >= AERIAL_COLLIDE
                    });
                if self.clear(x, y, i < DRONES, 0.5) && apart {
                    (b.px[k], b.py[k]) = (x, y);
                    break;
                }
            }
            b.vx[k] = rng.symmetric() * l.vel_max;
            b.vy[k] = rng.symmetric() * l.vel_max;
        }
        b.jumps[e] = SplitMix64(rng.next_u64());
        for i in 0..DRONES {
            let [x, y] = self.spawn_target(&mut b.jumps[e]);
            (b.tx[e * DRONES + i], b.ty[e * DRONES + i]) = (x, y);
        }
    }

    /// One step of every environment under per-agent actions
    /// (`actions[env · AGENTS + agent]`, lattice indices), on `threads`
    /// threads: the targets whose drone is at them at the start of the
    /// step jump, then the agents move.
    pub fn step(&self, b: &mut Batch, actions: &[u8], threads: usize) {
        let per = b.envs.div_ceil(threads.max(1)).max(1);
        let parts =
            b.px.chunks_mut(per * AGENTS)
                .zip(b.py.chunks_mut(per * AGENTS))
                .zip(b.vx.chunks_mut(per * AGENTS))
                .zip(b.vy.chunks_mut(per * AGENTS))
                .zip(b.tx.chunks_mut(per * DRONES))
                .zip(b.ty.chunks_mut(per * DRONES))
                .zip(b.jumps.chunks_mut(per))
                .zip(actions.chunks(per * AGENTS))
                .map(
                    |(((((((px, py), vx), vy), tx), ty), jumps), actions)| Part {
                        env: self,
                        px,
                        py,
                        vx,
                        vy,
                        tx,
                        ty,
                        jumps,
                        actions,
                    },
                );
        crate::parts::step_parts(parts, threads, Part::step);
    }
}

/// Consecutive environments of a batch, stepped by one thread.
struct Part<'a> {
    env: &'a Delivery,
    px: &'a mut [f32],
    py: &'a mut [f32],
    vx: &'a mut [f32],
    vy: &'a mut [f32],
    tx: &'a mut [f32],
    ty: &'a mut [f32],
    jumps: &'a mut [SplitMix64],
    actions: &'a [u8],
}

impl Part<'_> {
    /// One step of every environment of the part: the targets whose drone
    /// is at them jump, then the agents move.
    fn step(self) {
        for e in 0..self.jumps.len() {
            for i in 0..DRONES {
                let (k, t) = (e * AGENTS + i, e * DRONES + i);
                if reached([self.px[k], self.py[k]], [self.tx[t], self.ty[t]]) {
                    [self.tx[t], self.ty[t]] = self.env.spawn_target(&mut self.jumps[e]);
                }
            }
            for (i, l) in LIMITS.iter().enumerate() {
                let k = e * AGENTS + i;
                let c = crate::double_int::command(self.actions.get(k).copied().unwrap_or(4));
                track(&mut self.px[k], &mut self.vx[k], c[0], l.acc_max, l.vel_max);
                track(&mut self.py[k], &mut self.vy[k], c[1], l.acc_max, l.vel_max);
            }
        }
    }
}

/// A dense predicate with a sparse one's sign (the authors' dense target
/// shape): +1 within `reach`, else from −0.1 down by 0.9 per 9.5 m
/// further, clipped at −1.
fn dense(d: f32, reach: f32) -> f32 {
    if d < reach {
        1.0
    } else {
        (-0.1 - 0.9 * (d - reach) / 9.5).max(-1.0)
    }
}

/// Whether drone `i` of environment `e` is at its target.
fn at_target(b: &Batch, e: usize, i: usize) -> bool {
    let (k, t) = (e * AGENTS + i, e * DRONES + i);
    reached([b.px[k], b.py[k]], [b.tx[t], b.ty[t]])
}

/// Whether a drone at `p` is at the target centred at `c`.
fn reached(p: [f32; 2], c: [f32; 2]) -> bool {
    (p[0] - c[0]).hypot(p[1] - c[1]) < TARGET_REACH
}

fn out_of_bounds(x: f32, y: f32) -> bool {
    x.abs() > ARENA - RADIUS || y.abs() > ARENA - RADIUS
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One environment with the given agents at rest and targets.
    fn at(agents: [[f32; 2]; AGENTS], targets: [[f32; 2]; DRONES]) -> Batch {
        Batch {
            envs: 1,
            px: agents.iter().map(|p| p[0]).collect(),
            py: agents.iter().map(|p| p[1]).collect(),
            vx: vec![0.0; AGENTS],
            vy: vec![0.0; AGENTS],
            tx: targets.iter().map(|t| t[0]).collect(),
            ty: targets.iter().map(|t| t[1]).collect(),
            jumps: vec![SplitMix64(1)],
        }
    }

    /// The signals `env` adds to `plain`'s at the state `b`: their names
    /// and numbers, once the numbers before them are checked to be
    /// `plain`'s own.
    fn added(plain: Delivery, env: Delivery, b: &Batch) -> (Vec<String>, Vec<f32>) {
        let names: Vec<String> = env.signal_layout().into_iter().map(|s| s.name).collect();
        let old = plain.signal_layout().len();
        let mut sig = vec![f32::NAN; env.signal_dim()];
        env.signals(b, 0, &mut sig);
        let mut before = vec![f32::NAN; plain.signal_dim()];
        plain.signals(b, 0, &mut before);
        assert_eq!(sig[..before.len()], before[..]);
        assert_eq!(env.signal_scales().len(), env.signal_dim());
        (names[old..].to_vec(), sig[before.len()..].to_vec())
    }

    /// Where signal `name` starts in `env`'s signal vector.
    fn offset_of(env: &Delivery, name: &str) -> usize {
        let mut k = 0;
        for s in env.signal_layout() {
            if s.name == name {
                return k;
            }
            k += s.width;
        }
        panic!("no signal {name}")
    }

    /// Every number within 1e-4 of the one worked out by hand.
    fn assert_close(numbers: &[f32], by_hand: &[f32]) {
        assert_eq!(numbers.len(), by_hand.len());
        for (k, (&got, &w)) in numbers.iter().zip(by_hand).enumerate() {
            assert!((got - w).abs() < 1e-4, "number {k}: {got}, by hand {w}");
        }
    }

    /// Each agent tracks its own limits. Drone, command +1 on x from rest:
    /// kp = 0.5 · 2 / 1 = 1, acc = clip(1 · (2 − 0), ±2) = 2, p' = ½ · 2 ·
    /// 0.04 = 0.04, v' = 0.4. Truck: kp = 0.5 · 1 / 0.1 = 5, acc =
    /// clip(5 · (1 − 0), ±1) = 1, p' = 0.02, v' = clip(0.2, ±0.1) = 0.1.
    #[test]
    fn heterogeneous_dynamics_by_hand() {
        let env = Delivery::default();
        let mut b = at(
            [[1.0, 4.0], [-1.0, 4.0], [4.0, -4.0]],
            [[0.0, 3.0], [3.0, 1.0]],
        );
        // Lattice index 5 is (+1, 0).
        env.step(&mut b, &[5, 4, 5], 1);
        assert!((b.px[0] - 1.04).abs() < 1e-6 && (b.vx[0] - 0.4).abs() < 1e-6);
        assert_eq!((b.px[1], b.vx[1]), (-1.0, 0.0));
        assert!((b.px[2] - 4.02).abs() < 1e-6 && (b.vx[2] - 0.1).abs() < 1e-6);
        // Moving at 0.1, no command: acc = clip(5 · (0 − 0.1), ±1) = −0.5,
        // p' = 4.02 + 0.02 − 0.01 = 4.03, v' = 0.
        env.step(&mut b, &[4, 4, 4], 1);
        assert!((b.px[2] - 4.03).abs() < 1e-6 && b.vx[2].abs() < 1e-6);
    }

    /// With `relative` the signals end with each drone's vectors to its
    /// target and to the truck, by hand at a chosen state; without it
    /// they are the authors' (the same numbers up to there).
    #[test]
    fn relative_vectors_by_hand() {
        let b = at(
            [[1.0, 2.0], [-3.0, 0.5], [2.0, -4.0]],
            [[-1.0, 3.0], [0.0, 0.0]],
        );
        let plain = Delivery::default();
        let env = plain.with_relative(true);
        let (names, numbers) = added(plain, env, &b);
        assert_eq!(
            names,
            [
                "agent0.to_target",
                "agent0.to_truck",
                "agent1.to_target",
                "agent1.to_truck"
            ]
        );
        // Drone 0 (1, 2): target (−1, 3) is (−2, 1) away, the truck (2, −4)
        // is (1, −6); drone 1 (−3, 0.5): target (0, 0) is (3, −0.5), the
        // truck (5, −4.5).
        assert_eq!(numbers, [-2.0, 1.0, 1.0, -6.0, 3.0, -0.5, 5.0, -4.5]);
        assert_eq!(env.signal_scales()[plain.signal_dim()..], [1.0 / ARENA; 8]);
    }

    /// With `clearance` the signals end with each agent's own dense box
    /// predicate and direction away from the boxes, by hand in the
    /// hardware layout (Euclidean boxes): drone 0 at (2.75, 4.05) is 0.30
    /// above the ground box about (2.75, 2.75) of half-size 1, clearance
    /// 0.30 − 0.2 = 0.10, dense −0.1 − 0.9 · 0.10 / 0.5 = −0.28, way out
    /// (0, 1); drone 1 at (2.5, 0.5) is 0.30 right of the no-fly zone
    /// (half-size 2.2): the same −0.28, way out (1, 0); the truck at the
    /// same point ignores the no-fly zone: 1.25 below the box about
    /// (2.75, 2.75), clearance 1.05 (dense −1), way out (0, −1).
    #[test]
    fn own_box_signals_by_hand() {
        let b = at(
            [[2.75, 4.05], [2.5, 0.5], [2.5, 0.5]],
            [[-4.0, 0.0], [0.0, -4.5]],
        );
        let plain = Delivery::new(Variant::Hardware);
        let env = plain.with_clearance(true);
        let (names, numbers) = added(plain, env, &b);
        assert_eq!(
            names,
            [
                "agent0.box_dense",
                "agent0.box_dir",
                "agent1.box_dense",
                "agent1.box_dir",
                "agent2.box_dense",
                "agent2.box_dir"
            ]
        );
        let want = [-0.28, 0.0, 1.0, -0.28, 1.0, 0.0, -1.0, 0.0, -1.0];
        assert_close(&numbers, &want);
        assert_eq!(env.signal_scales()[plain.signal_dim()..], [1.0; 9]);
        assert!(crate::env::Env::Delivery(env)
            .version()
            .contains(" clearance "));
    }

    /// On 20 000 random points of both layouts, each agent's own box
    /// predicate is positive exactly where it touches a box (or, a drone,
    /// the no-fly zone); and away from the ridges between two boxes (the
    /// nearest two, each box's clearance computed here on its own, more
    /// than 0.02 apart) a step of 0.01 along the direction away from the
    /// boxes gains at least 0.005 of clearance (0.01 along the L∞ boxes'
    /// axes or the Euclidean boxes' normals).
    #[test]
    fn own_box_signals_agree_with_contact_and_point_out() {
        let mut rng = SplitMix64(33);
        for env in [
            Delivery::default().with_clearance(true),
            Delivery::new(Variant::Hardware).with_clearance(true),
        ] {
            // Every box's clearance, one at a time, for agent `i`.
            let each = |i: usize, x: f32, y: f32| -> Vec<f32> {
                let mut c: Vec<f32> = match env.variant {
                    Variant::Sim => crate::double_int::OBSTACLES
                        .iter()
                        .map(|o| o.clearance(x, y))
                        .collect(),
                    Variant::Hardware => GROUND_BOXES
                        .iter()
                        .map(|&(c, h)| box_distance(c, h, x, y) - RADIUS)
                        .collect(),
                };
                if env.variant == Variant::Hardware && i < DRONES {
                    c.push(box_distance(NO_FLY.0, NO_FLY.1, x, y) - RADIUS);
                }
                c.sort_by(f32::total_cmp);
                c
            };
            let (mut inside, mut checked) = (0, 0);
            for _ in 0..20_000 {
                let (x, y) = (rng.symmetric() * 5.0, rng.symmetric() * 5.0);
                for i in 0..AGENTS {
                    let touches = env.in_box(x, y) || (i < DRONES && env.in_no_fly(x, y));
                    let c = env.agent_clearance(i, x, y);
                    assert_eq!(dense_safety(c) > 0.0, touches, "agent {i} at ({x}, {y})");
                    inside += usize::from(touches);
                    let near = each(i, x, y);
                    if touches || near[1] - near[0] <= 0.02 {
                        continue;
                    }
                    let [dx, dy] = env.away_from_boxes(i, x, y);
                    let later = env.agent_clearance(i, x + 0.01 * dx, y + 0.01 * dy);
                    assert!(later >= c + 0.005, "agent {i} at ({x}, {y}): {c} → {later}");
                    checked += 1;
                }
            }
            assert!(inside > 100, "the points must reach into the boxes");
            assert!(
                checked > 30_000,
                "most points are off the ridges: {checked}"
            );
        }
    }

    /// With `separation` the signals end with each drone's vector to the
    /// other, each agent's dense edge predicate and the team's, by hand:
    /// drone 0 at (4.7, 1) is 0.1 inside the edge at 4.8 (5 less the
    /// radius), dense −0.1 − 0.9 · 0.1 / 0.5 = −0.28; drone 1 at (−3,
    /// −4.9) is 0.1 beyond it (+1); the truck at (0.5, 0) has 4.3 of
    /// clearance (−1); the team's is the worst, +1. Drone 0 sees drone 1
    /// at (−7.7, −5.9), drone 1 sees drone 0 at (7.7, 5.9).
    #[test]
    fn separation_signals_by_hand() {
        let b = at(
            [[4.7, 1.0], [-3.0, -4.9], [0.5, 0.0]],
            [[-1.0, 3.0], [0.0, 0.0]],
        );
        let plain = Delivery::default().with_relative(true);
        let env = plain.with_separation(true);
        let (names, numbers) = added(plain, env, &b);
        assert_eq!(
            names,
            [
                "agent0.to_drone",
                "agent1.to_drone",
                "agent0.edge_dense",
                "agent1.edge_dense",
                "agent2.edge_dense",
                "oob_dense"
            ]
        );
        let want = [-7.7, -5.9, 7.7, 5.9, -0.28, 1.0, -1.0, 1.0];
        assert_close(&numbers, &want);
        assert_eq!(
            env.signal_scales()[plain.signal_dim()..],
            [
                1.0 / ARENA,
                1.0 / ARENA,
                1.0 / ARENA,
                1.0 / ARENA,
                1.0,
                1.0,
                1.0,
                1.0
            ]
        );
        assert!(crate::env::Env::Delivery(env)
            .version()
            .contains(" separation "));
    }

    /// On 20 000 random states (agents in ±5.2, past the edge on about one
    /// coordinate in thirteen), each agent's edge predicate is positive
    /// exactly where that agent is beyond 4.8 on an axis, and the team's
    /// exactly where the sparse `oob` holds; both rise towards the edge.
    #[test]
    fn edge_signals_agree_with_out_of_bounds() {
        let mut rng = SplitMix64(41);
        let env = Delivery::default().with_separation(true);
        let offset = |name: &str| offset_of(&env, name);
        let mut sig = vec![f32::NAN; env.signal_dim()];
        let mut outside = 0;
        for _ in 0..20_000 {
            let p = |rng: &mut SplitMix64| [rng.symmetric() * 5.2, rng.symmetric() * 5.2];
            let agents = [p(&mut rng), p(&mut rng), p(&mut rng)];
            let b = at(agents, [[0.0, 0.0], [1.0, 1.0]]);
            env.signals(&b, 0, &mut sig);
            let beyond: Vec<bool> = agents
                .iter()
                .map(|q| q[0].abs() > 4.8 || q[1].abs() > 4.8)
                .collect();
            for (i, &out) in beyond.iter().enumerate() {
                let e = sig[offset(&format!("agent{i}.edge_dense"))];
                assert_eq!(e > 0.0, out, "agent {i} at {:?}: {e}", agents[i]);
                let inward = Delivery::edge_clearance(agents[i][0] * 0.99, agents[i][1] * 0.99);
                let here = Delivery::edge_clearance(agents[i][0], agents[i][1]);
                assert!(inward >= here, "agent {i} at {:?}", agents[i]);
            }
            let team = beyond.iter().any(|&o| o);
            outside += usize::from(team);
            assert_eq!(sig[offset("oob_dense")] > 0.0, team);
            assert_eq!(sig[offset("oob")] > 0.0, team);
        }
        assert!(
            outside > 5_000,
            "the states must reach past the edge: {outside}"
        );
    }

    /// Who crashed, by hand: the truck at (−2.5, 2.25), 0.05 from the
    /// centre of the box about (−2.5, 2.2) (inside within 0.8 on both
    /// axes), with both drones clear names the truck alone; drone 1 past the edge as
    /// well names both; nobody out, nobody named, and the episode goes on.
    #[test]
    fn crashed_agents_name_who_ended_the_episode() {
        let env = crate::env::Env::Delivery(Delivery::default());
        let batch = |agents| crate::env::EnvBatch::Delivery(at(agents, [[0.0, 4.0], [1.0, 4.0]]));
        let truck_in = batch([[4.0, 4.0], [-4.0, -4.5], [-2.5, 2.25]]);
        assert_eq!(env.crashed_agents(&truck_in, 0), [2]);
        assert!(env.terminated(&truck_in, 0));
        let two = batch([[4.0, 4.0], [-4.0, -4.9], [-2.5, 2.25]]);
        assert_eq!(env.crashed_agents(&two, 0), [1, 2]);
        let none = batch([[4.0, 4.0], [-4.0, -4.5], [4.0, -4.0]]);
        assert!(env.crashed_agents(&none, 0).is_empty());
        assert!(!env.terminated(&none, 0));
    }

    /// A target jumps when its own drone is within 0.3 at the start of a
    /// step, not when the other drone or the truck is; the new centre is
    /// in ±4.8 and outside the boxes.
    #[test]
    fn targets_jump_when_their_drone_arrives() {
        let env = Delivery::default();
        // Drone 0 at 0.25 from target 0; drone 1 on target 0 too, but far
        // from its own target 1; the truck on target 1.
        let mut b = at(
            [[0.25, 3.0], [0.0, 3.0], [3.0, 1.0]],
            [[0.0, 3.0], [3.0, 1.1]],
        );
        let mut sig = vec![0.0; env.signal_dim()];
        env.signals(&b, 0, &mut sig);
        let offset = |name: &str| offset_of(&env, name);
        assert_eq!(sig[offset("ag0_target0")], 1.0);
        assert_eq!(sig[offset("ag1_target1")], -1.0);
        env.step(&mut b, &[4, 4, 4], 1);
        assert_ne!((b.tx[0], b.ty[0]), (0.0, 3.0), "target 0 jumped");
        assert_eq!((b.tx[1], b.ty[1]), (3.0, 1.1), "target 1 stays");
        assert!(b.tx[0].abs() <= TARGET_SPAWN && b.ty[0].abs() <= TARGET_SPAWN);
        assert!(obstacle_margin(b.tx[0], b.ty[0]) >= RADIUS);
        // Drone 0 just outside 0.3: no jump.
        let mut b = at(
            [[0.31, 3.0], [-3.0, 3.0], [3.0, 1.0]],
            [[0.0, 3.0], [3.0, -4.0]],
        );
        env.step(&mut b, &[4, 4, 4], 1);
        assert_eq!((b.tx[0], b.ty[0]), (0.0, 3.0));
    }

    /// Predicates at chosen states: base (drone within 0.2 of the truck),
    /// aerial collision (drones closer than 0.4, the truck excluded),
    /// boxes, bounds, and the end of an episode.
    #[test]
    fn predicates_at_chosen_states() {
        let env = Delivery::default();
        let layout = env.signal_layout();
        let value = |b: &Batch, name: &str| {
            let mut sig = vec![0.0; env.signal_dim()];
            env.signals(b, 0, &mut sig);
            let mut k = 0;
            for s in &layout {
                if s.name == name {
                    return sig[k];
                }
                k += s.width;
            }
            panic!("{name}");
        };
        let t = [[-4.0, 4.0], [4.0, 4.0]];
        let b = at([[3.0, -4.0], [3.3, -4.0], [3.15, -4.0]], t);
        assert_eq!(value(&b, "ag0_base"), 1.0, "0.15 from the truck");
        assert_eq!(value(&b, "ag1_base"), 1.0);
        assert_eq!(value(&b, "aerial_collide"), 1.0, "drones 0.3 apart");
        let b = at([[3.0, -4.0], [3.5, -4.0], [3.25, -4.0]], t);
        assert_eq!(value(&b, "ag0_base"), -1.0, "0.25 from the truck");
        // Dense: 0.05 past the reach: −0.1 − 0.9 · 0.05 / 9.5 = −0.104737.
        assert!((value(&b, "ag0_base_dense") + 0.104_737).abs() < 1e-5);
        assert!((value(&b, "ag1_base_dense") + 0.104_737).abs() < 1e-5);
        // Drone 1 at (3.5, −4) is √(0.5² + 8²) = 8.015610 from target 1 at
        // (4, 4): −0.1 − 0.9 · 7.715610 / 9.5 = −0.830953; drone 0 is
        // 10.63 from target 0, past the clip at −1.
        assert!((value(&b, "ag1_target1_dense") + 0.830_953).abs() < 1e-5);
        assert_eq!(value(&b, "ag0_target0_dense"), -1.0);
        assert_eq!(value(&b, "aerial_collide"), -1.0, "drones 0.5 apart");
        // The truck next to a drone is not an aerial collision.
        let b = at([[3.0, -4.0], [-3.0, -4.0], [3.1, -4.0]], t);
        assert_eq!(value(&b, "aerial_collide"), -1.0);
        assert!(!env.terminated(&b, 0));
        // In a box (the centre of the fourth), and out of bounds.
        let b = at([[0.3, 0.1], [-3.0, -4.0], [3.1, -4.0]], t);
        assert_eq!(value(&b, "obstacles"), 1.0);
        assert!(env.terminated(&b, 0));
        let b = at([[4.85, 0.0], [-3.0, -4.0], [3.1, -4.0]], t);
        assert_eq!(value(&b, "oob"), 1.0);
        assert!(env.terminated(&b, 0));
    }

    /// The hardware layout at chosen states: a drone 0.1 inside the no-fly
    /// zone's edge (x = 2.3 is 0.1 from the square of half-size 2.2, under
    /// a radius) is `no_fly` and ends the episode, the truck there is not;
    /// an agent 0.15 from a ground box's corner touches it; the simulated
    /// layout's boxes are gone; targets spawn clear of both.
    #[test]
    fn hardware_layout_at_chosen_states() {
        let env = Delivery::new(Variant::Hardware);
        let names: Vec<String> = env.signal_layout().into_iter().map(|s| s.name).collect();
        let tail = &names[names.len() - 7..];
        let want = [
            "obstacles",
            "no_fly",
            "oob",
            "aerial_collide",
            "obstacles_dense",
            "no_fly_dense",
            "aerial_collide_dense",
        ];
        assert_eq!(tail, want);
        assert!(!Delivery::default()
            .signal_layout()
            .iter()
            .any(|s| s.name == "no_fly"));
        let value = |b: &Batch, name: &str| {
            let mut sig = vec![0.0; env.signal_dim()];
            env.signals(b, 0, &mut sig);
            let mut k = 0;
            for s in env.signal_layout() {
                if s.name == name {
                    return sig[k];
                }
                k += s.width;
            }
            panic!("{name}");
        };
        let t = [[-4.0, 4.0], [4.0, 4.0]];
        let b = at([[2.3, 0.0], [-4.0, 0.0], [4.5, 0.0]], t);
        assert_eq!(value(&b, "no_fly"), 1.0);
        assert!(env.terminated(&b, 0));
        let b = at([[2.5, 0.0], [-4.0, 0.0], [0.0, 0.0]], t);
        assert_eq!(
            value(&b, "no_fly"),
            -1.0,
            "a drone 0.3 out; the truck inside"
        );
        assert_eq!(value(&b, "obstacles"), -1.0);
        assert!(!env.terminated(&b, 0));
        // Ground box at (2.75, 2.75), corner (1.75, 1.75): 0.15 · √2 = 0.212
        // from (1.6, 1.6) is over a radius; (1.65, 1.65) is 0.141.
        let b = at([[2.5, 0.0], [-4.0, 0.0], [1.6, 1.6]], t);
        assert_eq!(value(&b, "obstacles"), -1.0);
        // Dense: the truck 0.212 − 0.2 = 0.0121 clear of the box, both
        // drones over 1.5 m: −0.1 − 0.9 · 0.0121 / 0.5 = −0.12184.
        assert!((value(&b, "obstacles_dense") + 0.121_84).abs() < 1e-4);
        // Drone 0 0.1 m clear of the no-fly zone (x = 2.5 is 0.3 from its
        // edge, less a radius): −0.1 − 0.9 · 0.2 = −0.28.
        assert!((value(&b, "no_fly_dense") + 0.28).abs() < 1e-5);
        let b = at([[2.5, 0.0], [-4.0, 0.0], [1.65, 1.65]], t);
        assert_eq!(value(&b, "obstacles"), 1.0);
        assert_eq!(value(&b, "obstacles_dense"), 1.0);
        assert!(env.terminated(&b, 0));
        // The simulated layout's fourth box (centre (0.3, 0.1)) is free
        // ground for the truck here.
        let b = at([[2.5, 0.0], [-4.0, 0.0], [0.3, 0.1]], t);
        assert_eq!(value(&b, "obstacles"), -1.0);
        let mut rng = SplitMix64(8);
        for _ in 0..500 {
            let [x, y] = env.spawn_target(&mut rng);
            assert!(
                x.abs().max(y.abs()) >= 2.2 + RADIUS,
                "({x}, {y}) in the no-fly zone"
            );
            for (c, h) in GROUND_BOXES {
                let (dx, dy) = ((x - c[0]).abs() - h, (y - c[1]).abs() - h);
                assert!(dx.max(0.0).hypot(dy.max(0.0)) >= RADIUS);
            }
        }
        let b = env.initial(100, 2);
        for e in 0..100 {
            assert!(!env.terminated(&b, e));
        }
    }

    /// The dense safety predicates have the sparse ones' signs on 20 000
    /// random states of both layouts (box edges and corners included: the
    /// sparse test and the clearance are computed apart).
    #[test]
    fn dense_safety_predicates_have_the_sparse_signs() {
        let mut rng = SplitMix64(21);
        for env in [Delivery::default(), Delivery::new(Variant::Hardware)] {
            let layout = env.signal_layout();
            let at = |name: &str| {
                let mut k = 0;
                for s in &layout {
                    if s.name == name {
                        return Some(k);
                    }
                    k += s.width;
                }
                None
            };
            let mut sig = vec![0.0; env.signal_dim()];
            let mut inside = 0;
            for _ in 0..20_000 {
                let mut b = env.initial(1, 0);
                for k in 0..AGENTS {
                    b.px[k] = rng.symmetric() * 5.0;
                    b.py[k] = rng.symmetric() * 5.0;
                }
                env.signals(&b, 0, &mut sig);
                let mut pairs = vec![
                    ("obstacles", "obstacles_dense"),
                    ("aerial_collide", "aerial_collide_dense"),
                ];
                if env.variant == Variant::Hardware {
                    pairs.push(("no_fly", "no_fly_dense"));
                }
                for (sparse, dense) in pairs {
                    let (s, d) = (sig[at(sparse).unwrap()], sig[at(dense).unwrap()]);
                    assert_eq!(s > 0.0, d > 0.0, "{sparse} {s} vs {dense} {d}");
                    inside += usize::from(s > 0.0);
                }
            }
            assert!(inside > 1000, "{inside}");
        }
    }

    /// The same seed gives the same episodes whatever the thread split.
    #[test]
    fn deterministic_across_thread_counts() {
        let env = Delivery::default();
        let mut rng = SplitMix64(3);
        let mut one = env.initial(37, 9);
        let mut two = one.clone();
        for _ in 0..150 {
            let a: Vec<u8> = (0..37 * AGENTS).map(|_| rng.below(9) as u8).collect();
            env.step(&mut one, &a, 1);
            env.step(&mut two, &a, 3);
            for e in 0..37 {
                if env.terminated(&one, e) {
                    let mut r = SplitMix64::stream(5, e as u64);
                    env.reset(&mut one, e, &mut r.clone());
                    env.reset(&mut two, e, &mut r);
                }
            }
        }
        assert_eq!(one, two);
        let jumped = (0..37 * DRONES).filter(|&k| one.tx[k] != env.initial(37, 9).tx[k]);
        assert!(jumped.count() > 0, "some target jumped in 150 steps");
    }

    /// No start has the drones in collision, in either layout: over 4096
    /// starts the smallest drone gap, measured here, is at least 0.4 m,
    /// and no start is in a box or out of bounds.
    #[test]
    fn no_start_violates_a_safety_predicate() {
        for variant in [Variant::Sim, Variant::Hardware] {
            let env = Delivery::new(variant);
            let b = env.initial(4096, 0xE7A1_5EED);
            for e in 0..4096 {
                let k = e * AGENTS;
                let gap = (b.px[k] - b.px[k + 1]).hypot(b.py[k] - b.py[k + 1]);
                assert!(gap >= 0.4, "{variant:?} start {e}: drones {gap} m apart");
                assert!(!env.terminated(&b, e), "{variant:?} start {e} ends at once");
            }
        }
    }
}
