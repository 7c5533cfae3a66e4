//! Node views through the pipeline: a depth chain trained on node views
//! (`Config::node_views`), its checkpoint read back, exported to an int8
//! blob whose runtime gathers each node's inputs by its own code, and
//! flown beside the float networks; and the settings and files that must
//! be refused.

use dvg_train::eval::{evaluate, evaluate_int8, EVAL_SEED};
use dvg_train::{train, Algo, Checkpoint, Config};

fn depth(n: usize) -> (dvgc::Spec, dvgc::dvg::Dvg) {
    let text = dvgc::gen::spec_text(dvgc::gen::Family::Depth, n).unwrap();
    dvgc::spec_to_dvg(&dvgc::Source::new("depth.tl", text)).unwrap()
}

fn short(node_views: bool) -> Config {
    Config {
        steps: 150_000,
        envs: 256,
        rollout: 30,
        hidden: vec![32, 32],
        threads: 2,
        eval_every: 0,
        node_views,
        ..Config::default()
    }
}

/// Depth 4 on node views: both networks read 8 context numbers, two
/// targets' 4, the agent's 16 landmark distances and the 5-node one-hot
/// (37 inputs; the whole state is 4 + 1 + 16 + 3 = 24, with the one-hot
/// 29). The int8 blob carries the views (5 nodes × 16 indices) and the
/// landmarks (16 of 14 bytes), and the runtime, gathering the views and
/// computing the distances by its own code, switches nodes as the float
/// executive does on the same signals.
#[test]
fn a_chain_on_node_views_trains_compiles_and_flies_through_the_runtime() {
    let (spec, dvg) = depth(4);
    let trained = train(&spec, &dvg, &short(true), &mut ()).unwrap();
    let ck = &trained.checkpoint;
    assert_eq!(ck.actor.sizes[0], 37);
    assert_eq!(ck.critic.sizes[0], 37);
    let views = ck.node_views.as_ref().expect("node views");
    assert_eq!((views.nodes(), views.width()), (5, 32));
    let back = Checkpoint::from_json(&ck.to_json().unwrap(), &spec, &dvg).unwrap();
    assert_eq!(back.node_views, ck.node_views);
    let policy = dvg_train::export(&spec, &dvg, &back).unwrap();
    let blob = dvgc::blob::networks::network_blob(&spec, &dvg, &policy).unwrap();
    let rt = dvg_runtime::Runtime::new(&blob).unwrap();
    let dvg_runtime::blob::OracleSection::Networks(t) = rt.blob().payload.oracle else {
        panic!("not a networks blob");
    };
    assert_eq!(t.node_views.len(), 5 * 16 * 2);
    assert_eq!(t.landmarks.len(), 16 * 14);
    let float = evaluate(&spec, &dvg, &back, 64, EVAL_SEED, 2).unwrap();
    let int8 = evaluate_int8(&spec, &dvg, &back, 64, EVAL_SEED, 2).unwrap();
    let first_same = float
        .paths
        .iter()
        .zip(&int8.paths)
        .filter(|(a, b)| a.positions.len() > 1 && a.positions.get(1) == b.positions.get(1))
        .count();
    let nodes = int8.node_agreement.unwrap();
    let actions = int8.action_agreement.unwrap();
    println!(
        "depth 4 on node views after {} steps: float {:.1} %, int8 {:.1} %, same node on {:.1} % of steps, same joint action on {:.1} %, first step alike on {first_same}/64",
        back.env_steps,
        100.0 * float.success_rate,
        100.0 * int8.success_rate,
        100.0 * nodes,
        100.0 * actions
    );
    assert!(nodes >= 0.9, "same node on {:.1} % of steps", 100.0 * nodes);
    // A node reading another node's view (a table read with the wrong
    // row length) still switches nodes by the propositions but acts
    // otherwise: 34 % of actions alike on a trained depth-4 blob.
    assert!(
        actions >= 0.9,
        "same action on {:.1} % of steps",
        100.0 * actions
    );
    assert!(
        first_same >= 60,
        "first steps differ on {}",
        64 - first_same
    );
}

/// A checkpoint whose node views are not the spec's (a tampered or stale
/// file) is refused; one trained without them does not grow them.
#[test]
fn checkpoints_keep_their_node_views_and_refuse_other_ones() {
    let (spec, dvg) = depth(3);
    let cfg = Config {
        steps: 2_000,
        envs: 16,
        rollout: 10,
        hidden: vec![16],
        threads: 1,
        ..short(true)
    };
    let ck = train(&spec, &dvg, &cfg, &mut ()).unwrap().checkpoint;
    let json = ck.to_json().unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let index = &mut v["node_views"]["index"];
    // Node 3 (the root) reads target 0's centre first (index 5): swap it
    // with the x of target 1 (9).
    let at = 3 * 16 + 8;
    assert_eq!(index[at], 5);
    index[at] = 9.into();
    let err = Checkpoint::from_json(&v.to_string(), &spec, &dvg).unwrap_err();
    assert!(err.to_string().contains("do not fit"), "{err}");
    // So is a landmark moved off the spec's grid (the first at
    // (-3.75, -3.75), the arena's half-width 5 over its scale).
    let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let centre = &mut v["node_views"]["landmarks"][0]["centre"];
    assert_eq!(centre[0].as_f64(), Some(-3.75));
    centre[0] = (-3.5).into();
    let err = Checkpoint::from_json(&v.to_string(), &spec, &dvg).unwrap_err();
    assert!(err.to_string().contains("do not fit"), "{err}");
    let plain = train(
        &spec,
        &dvg,
        &Config {
            node_views: false,
            ..cfg
        },
        &mut (),
    )
    .unwrap()
    .checkpoint;
    assert!(plain.node_views.is_none());
    assert_eq!(plain.actor.sizes[0], 4 + 1 + 12 + 3 + 4);
}

/// Node views are VDPPO's (the baselines have no nodes) and not a shared
/// actor's (both re-index the state); a spec with no goal to select is
/// refused with the reason.
#[test]
fn node_views_are_refused_where_they_mean_nothing() {
    let (spec, dvg) = depth(2);
    let refused = |cfg: Config| {
        train(&spec, &dvg, &cfg, &mut ())
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default()
    };
    let ppo = refused(Config {
        algo: Algo::Ppo,
        ..short(true)
    });
    assert!(ppo.contains("only VDPPO"), "{ppo}");
    let shared = refused(Config {
        shared_actor: true,
        ..short(true)
    });
    assert!(shared.contains("choose one"), "{shared}");
    let text = "env double_int { agents = 1, targets = 1 }\nap oob = oob\nspec G !oob\n";
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("safe.tl", text.to_string())).unwrap();
    let err = train(&spec, &dvg, &short(true), &mut ()).err().unwrap();
    assert!(err.to_string().contains("no reach proposition"), "{err}");
}

/// Depth 64 trained on the whole state cannot be compiled (329 inputs;
/// the runtime takes 256) and the error says to train on node views; on
/// node views (16 view numbers and 16 landmark distances, + 65) it
/// compiles and the runtime steps it.
#[test]
fn a_deep_chain_compiles_only_on_node_views() {
    let (spec, dvg) = depth(64);
    let cfg = |node_views| Config {
        steps: 0,
        envs: 8,
        hidden: vec![16],
        threads: 1,
        ..short(node_views)
    };
    let whole = train(&spec, &dvg, &cfg(false), &mut ()).unwrap().checkpoint;
    let err = dvg_train::export(&spec, &dvg, &whole)
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("node_views = true"), "{err}");
    let viewed = train(&spec, &dvg, &cfg(true), &mut ()).unwrap().checkpoint;
    assert_eq!(viewed.actor.sizes[0], 32 + 65);
    let policy = dvg_train::export(&spec, &dvg, &viewed).unwrap();
    let blob = dvgc::blob::networks::network_blob(&spec, &dvg, &policy).unwrap();
    let mut rt = dvg_runtime::Runtime::new(&blob).unwrap();
    let task = dvg_train::task::Task::new(&spec, &dvg).unwrap();
    let states = task.env.initial(4, 1);
    let mut sig = vec![0.0f32; task.dim];
    task.env.signals(&states, 0, &mut sig);
    let step = rt.step(&sig).unwrap();
    assert_eq!(step.agent_actions().len(), 1);
}
