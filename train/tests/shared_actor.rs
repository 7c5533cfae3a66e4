//! A shared actor's agent views against the simulator: agent `i`'s view of
//! a state is the state the simulator writes once its agents are
//! relabelled (agent `(i + k) mod N` flown as agent `k`), on the agents
//! specs, whose task does not care which agent is which.

use dvg_sim::double_int::Batch;
use dvgc::blob::views::AgentViews;

fn task(n: usize) -> dvg_train::task::Task {
    let text = dvgc::gen::spec_text(dvgc::gen::Family::Agents, n).unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("agents", text)).unwrap();
    dvg_train::task::Task::new(&spec, &dvg).unwrap()
}

/// The batch with agent `(k + shift) mod n` of every environment moved
/// to place `k`.
fn relabelled(b: &Batch, n: usize, shift: usize) -> Batch {
    let take = |xs: &[f32]| -> Vec<f32> {
        (0..b.envs * n)
            .map(|at| {
                let (e, k) = (at / n, at % n);
                xs[e * n + (k + shift) % n]
            })
            .collect()
    };
    Batch {
        envs: b.envs,
        px: take(&b.px),
        py: take(&b.py),
        vx: take(&b.vx),
        vy: take(&b.vy),
    }
}

#[test]
fn views_are_the_simulator_with_its_agents_relabelled() {
    for n in [2, 3, 4] {
        let task = task(n);
        let dvg_sim::env::Env::DoubleInt(sim) = &task.env else {
            panic!("agents {n} is not a double integrator");
        };
        let views = task.views.as_ref().unwrap();
        assert_eq!((views.agents(), views.dim()), (n, task.dim));
        let b = sim.initial(64, 5);
        let (mut sig, mut want) = (vec![0.0f32; task.dim], vec![0.0f32; task.dim]);
        for shift in 0..n {
            let r = relabelled(&b, n, shift);
            for e in 0..64 {
                sim.signals(&b, e, &mut sig);
                sim.signals(&r, e, &mut want);
                let got: Vec<f32> = views
                    .view(shift)
                    .iter()
                    .map(|&k| sig[usize::from(k)])
                    .collect();
                assert_eq!(got, want, "agents {n}, view {shift}, env {e}");
            }
        }
        // Agent 0's view is the state itself; every other moves numbers.
        assert!(views
            .view(0)
            .iter()
            .enumerate()
            .all(|(j, &k)| usize::from(k) == j));
        for i in 1..n {
            assert!(views
                .view(i)
                .iter()
                .enumerate()
                .any(|(j, &k)| usize::from(k) != j));
        }
    }
}

#[test]
fn a_lone_agent_has_no_shared_actor() {
    let text = dvgc::gen::spec_text(dvgc::gen::Family::Breadth, 1).unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("breadth 1", text)).unwrap();
    let cfg = dvg_train::Config {
        shared_actor: true,
        steps: 1000,
        envs: 8,
        ..dvg_train::Config::default()
    };
    let err = dvg_train::train(&spec, &dvg, &cfg, &mut ()).err().unwrap();
    assert!(err.to_string().contains("shared_actor"), "{err}");
}

/// The training task of a spec's text.
fn task_of(text: &str) -> dvg_train::task::Task {
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("task.tl", text)).unwrap();
    dvg_train::task::Task::new(&spec, &dvg).unwrap()
}

/// Delivery's spec (specs/delivery.tl) without the relative vectors: the
/// layout of every Delivery run before they were shipped.
const DELIVERY_PLAIN: &str = "env delivery {}\nap r1 = ag0_target0_dense\nap r2 = ag1_target1_dense\nap rs1 = ag0_base_dense\nap rs2 = ag1_base_dense\nap ob = obstacles_dense\nap oob = oob\nap ac = aerial_collide_dense\nspec G(F r1 & F r2) & G F rs1 & G F rs2 & G !(ac | ob | oob)\n";

/// Delivery's truck is scaled apart from the drones (its speed limit is a
/// tenth of theirs): the drones swap places in drone 1's view, with each
/// drone's own target and predicates; the truck keeps its place in every
/// view, and the team's predicates stay.
#[test]
fn delivery_views_swap_the_drones_with_their_own_signals_and_keep_the_truck() {
    let task = task_of(DELIVERY_PLAIN);
    let views = task.views.as_ref().unwrap();
    // The simulated layout by hand (docs/spec-language.md, the schema):
    // 0–3 drone 0 pos, vel; 4–7 drone 1; 8–11 the truck; 12–13 target 0,
    // 14–15 target 1; then the predicates ag0_target0 16, ag1_target1 17,
    // ag0_base 18, ag1_base 19, their dense twins 20–23, obstacles 24, oob
    // 25, aerial_collide 26, obstacles_dense 27, aerial_collide_dense 28.
    assert_eq!(task.dim, 29);
    let mut swapped: Vec<u16> = (4..8).chain(0..4).chain(8..12).collect();
    swapped.extend([14, 15, 12, 13, 17, 16, 19, 18, 21, 20, 23, 22]);
    swapped.extend(24..29);
    let identity: Vec<u16> = (0..task.dim as u16).collect();
    assert_eq!(views.view(0), &identity[..]);
    assert_eq!(views.view(1), &swapped[..]);
    assert_eq!(views.view(2), &identity[..]);
}

/// With `relative = true` each drone's vectors to its target and to the
/// truck (numbers 29–32 drone 0's, 33–36 drone 1's, by hand) swap with
/// the drone in drone 1's view.
#[test]
fn delivery_relative_vectors_move_with_their_drone() {
    let task = task_of("env delivery { relative = true }\nap r = ag0_target0\nspec F r\n");
    assert_eq!(task.dim, 37);
    let views = task.views.as_ref().unwrap();
    assert_eq!(&views.view(1)[29..], &[33, 34, 35, 36, 29, 30, 31, 32]);
    assert_eq!(&views.view(0)[29..], &[29, 30, 31, 32, 33, 34, 35, 36]);
}

/// With `separation = true` each drone's vector to the other (29–30
/// drone 0's, 31–32 drone 1's) and its edge predicate (33, 34) swap with
/// the drone in drone 1's view; the truck's edge predicate (35) and the
/// team's `oob_dense` (36) keep their places.
#[test]
fn delivery_separation_signals_move_with_their_drone() {
    let task = task_of("env delivery { separation = true }\nap r = ag0_target0\nspec F r\n");
    assert_eq!(task.dim, 37);
    let views = task.views.as_ref().unwrap();
    assert_eq!(&views.view(1)[29..], &[31, 32, 29, 30, 34, 33, 35, 36]);
    assert_eq!(&views.view(0)[29..], &[29, 30, 31, 32, 33, 34, 35, 36]);
    assert_eq!(&views.view(2)[29..], &[29, 30, 31, 32, 33, 34, 35, 36]);
}

/// A Delivery checkpoint trained before the drones' own signals were
/// relabelled (simulator version 3: drone 1 read drone 0's target) still
/// loads, with the views it trained with; any other views are refused.
#[test]
fn delivery_checkpoints_of_the_views_before_owned_signals_load() {
    let task = task_of(DELIVERY_PLAIN);
    // The old rule by hand: only the agents' own numbers swap.
    let old_view1: Vec<u16> = (4..8).chain(0..4).chain(8..29).collect();
    let identity: Vec<u16> = (0..29).collect();
    let index = |view1: &[u16]| [&identity[..], view1, &identity[..]].concat();
    let old = AgentViews::from_index(3, 29, index(&old_view1)).unwrap();
    assert!(task.accepts_views(&old));
    assert!(task.accepts_views(task.views.as_ref().unwrap()));
    let mut other = old_view1.clone();
    other.swap(12, 13);
    assert!(!task.accepts_views(&AgentViews::from_index(3, 29, index(&other)).unwrap()));
}

/// A shared actor's checkpoint reads back with its views, and is refused
/// when its views are not the spec's (a tampered or stale file).
#[test]
fn checkpoints_keep_their_views_and_refuse_other_ones() {
    let text = dvgc::gen::spec_text(dvgc::gen::Family::Agents, 2).unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("agents 2", text)).unwrap();
    let cfg = dvg_train::Config {
        shared_actor: true,
        steps: 2_000,
        envs: 16,
        rollout: 10,
        hidden: vec![16],
        eval_every: 0,
        threads: 1,
        ..dvg_train::Config::default()
    };
    let ck = dvg_train::train(&spec, &dvg, &cfg, &mut ())
        .unwrap()
        .checkpoint;
    let json = ck.to_json().unwrap();
    let back = dvg_train::Checkpoint::from_json(&json, &spec, &dvg).unwrap();
    assert_eq!(back.actor_views, ck.actor_views);
    assert!(back.actor_views.is_some());
    let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let index = &mut v["actor_views"]["index"];
    let (a, b) = (index[0].clone(), index[1].clone());
    index[0] = b;
    index[1] = a;
    let err = dvg_train::Checkpoint::from_json(&v.to_string(), &spec, &dvg).unwrap_err();
    assert!(err.to_string().contains("do not fit"), "{err}");
}
