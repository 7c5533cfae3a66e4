//! `eval::evaluate_guarded`: a guard checkpoint trained on its own spec
//! (Delivery's safety obligations alone) flown as the safety filter over a
//! Delivery policy. The expectations come from the plain evaluator run on
//! each checkpoint alone: a guard that never engages changes nothing, one
//! that always engages flies exactly the guard's own paths.

use dvg_train::eval::{evaluate, evaluate_guarded, Guard};
use dvg_train::mlp::Mlp;
use dvg_train::{Algo, Checkpoint, CHECKPOINT_FORMAT};

fn load(file: &str) -> (dvgc::spec::Spec, dvgc::Dvg) {
    let path = format!("{}/../{file}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).unwrap();
    dvgc::spec_to_dvg(&dvgc::Source::new(file, text)).unwrap()
}

/// Delivery's safety obligations alone on the shipped spec's signals: its
/// text with the formula cut to `G !(ac | ob | oob)` (a guard must read
/// the policy's state, so it follows the shipped spec's `env` line).
fn load_guard_spec() -> (dvgc::spec::Spec, dvgc::Dvg) {
    let path = format!("{}/../specs/delivery.tl", env!("CARGO_MANIFEST_DIR"));
    let text: String = std::fs::read_to_string(&path)
        .unwrap()
        .lines()
        .map(|l| {
            if l.starts_with("spec ") {
                "spec G !(ac | ob | oob)\n".to_string()
            } else {
                format!("{l}\n")
            }
        })
        .collect();
    assert!(text.contains("spec G !(ac | ob | oob)"));
    dvgc::spec_to_dvg(&dvgc::Source::new("delivery_safety.tl", text)).unwrap()
}

/// A seeded untrained VDPPO checkpoint for the spec: random actor (so the
/// agents move), and a critic whose Value is the constant `value` when
/// given (zero last-layer weights, that bias), else random.
fn checkpoint(
    spec: &dvgc::spec::Spec,
    dvg: &dvgc::Dvg,
    seed: u64,
    value: Option<f32>,
) -> Checkpoint {
    let task = dvg_train::task::Task::new(spec, dvg).unwrap();
    let (dim, nodes) = (task.dim, dvg.nodes.len());
    let mut critic = Mlp::new(&[dim + nodes, 16, 1], value.map_or(1.0, |_| 0.0), seed + 1);
    if let Some(v) = value {
        *critic.output_bias_mut(0).unwrap() = v;
    }
    Checkpoint {
        format: CHECKPOINT_FORMAT.into(),
        algo: Algo::Vdppo,
        spec_hash: dvgc::blob::spec_hash(&spec.source.text),
        nodes,
        state_dim: dim,
        env_steps: 0,
        config: serde_json::json!({ "gamma": 0.998 }),
        actor: Mlp::new(&[dim + nodes, 16, task.actor_outputs()], 1.0, seed),
        critic,
        lstm: None,
        actor_views: None,
        node_views: None,
    }
}

const EPISODES: usize = 24;
const SEED: u64 = 7;

#[test]
fn a_guard_that_never_engages_changes_nothing_and_one_that_always_does_flies_its_own_paths() {
    let (spec, dvg) = load("specs/delivery.tl");
    let (gspec, gdvg) = load_guard_spec();
    let policy = checkpoint(&spec, &dvg, 11, None);
    let guard_ck = checkpoint(&gspec, &gdvg, 23, None);
    let alone = evaluate(&spec, &dvg, &policy, EPISODES, SEED, 2).unwrap();
    let guard_alone = evaluate(&gspec, &gdvg, &guard_ck, EPISODES, SEED, 2).unwrap();
    // The two policies fly apart, or the second check would prove nothing.
    assert_ne!(
        alone.paths.iter().map(|p| &p.positions).collect::<Vec<_>>(),
        guard_alone
            .paths
            .iter()
            .map(|p| &p.positions)
            .collect::<Vec<_>>()
    );
    let guarded = |engage: f32| {
        let g = Guard {
            ck: &guard_ck,
            node: 0,
            engage_below: engage,
            release_at: engage,
        };
        evaluate_guarded(&spec, &dvg, &policy, &g, EPISODES, SEED, 2).unwrap()
    };
    // Values are clamped to [−1, 1]: below −2 never, below 2 always.
    let never = guarded(-2.0);
    assert_eq!(never.robustness, alone.robustness);
    assert_eq!(never.filter_share, Some(0.0));
    for (a, b) in never.paths.iter().zip(&alone.paths) {
        assert_eq!(a.positions, b.positions);
        assert_eq!(a.nodes, b.nodes);
    }
    let always = guarded(2.0);
    assert_eq!(always.filter_share, Some(1.0));
    assert_eq!(always.terminated, guard_alone.terminated);
    for (a, b) in always.paths.iter().zip(&guard_alone.paths) {
        assert_eq!(a.positions, b.positions);
    }
}

/// The band: with the guard's Value a constant 0.3, a filter engaging
/// below 0.29 never acts; one engaging below 0.31 acts from the first
/// step, and releasing only at 0.35 it never lets go.
#[test]
fn the_guard_engages_below_its_margin_and_holds_until_its_release() {
    let (spec, dvg) = load("specs/delivery.tl");
    let (gspec, gdvg) = load_guard_spec();
    let policy = checkpoint(&spec, &dvg, 11, None);
    let guard_ck = checkpoint(&gspec, &gdvg, 23, Some(0.3));
    let share = |engage_below: f32| {
        let g = Guard {
            ck: &guard_ck,
            node: 0,
            engage_below,
            release_at: 0.35,
        };
        evaluate_guarded(&spec, &dvg, &policy, &g, EPISODES, SEED, 2)
            .unwrap()
            .filter_share
    };
    assert_eq!(share(0.29), Some(0.0));
    assert_eq!(share(0.31), Some(1.0));
}

/// A guard must read the policy's state, name a node it has, and have a
/// band that releases at or above where it engages.
#[test]
fn a_guard_on_another_state_or_node_or_band_is_refused() {
    let (spec, dvg) = load("specs/delivery.tl");
    let policy = checkpoint(&spec, &dvg, 11, None);
    let text = dvgc::gen::spec_text(dvgc::gen::Family::Agents, 2).unwrap();
    let (aspec, advg) = dvgc::spec_to_dvg(&dvgc::Source::new("agents2.tl", text)).unwrap();
    let other = checkpoint(&aspec, &advg, 5, None);
    let (gspec, gdvg) = load_guard_spec();
    let guard_ck = checkpoint(&gspec, &gdvg, 23, None);
    let refusal = |ck: &Checkpoint, node: usize, engage: f32, release: f32| {
        let g = Guard {
            ck,
            node,
            engage_below: engage,
            release_at: release,
        };
        evaluate_guarded(&spec, &dvg, &policy, &g, 2, SEED, 1)
            .unwrap_err()
            .to_string()
    };
    assert!(refusal(&other, 0, 0.1, 0.2).contains("state of"));
    assert!(refusal(&guard_ck, 1, 0.1, 0.2).contains("no node 1"));
    assert!(refusal(&guard_ck, 0, 0.3, 0.2).contains("release at or above"));
    assert!(refusal(&guard_ck, 0, f32::NAN, 0.2).contains("finite"));
}
