//! Checkpoints trained before the DVG had its guard (the Avoid node of the
//! spec's safety obligations, added last where no node had them): their
//! node one-hot is one narrower, and they must still load and give every
//! node they were trained on exactly the Values and actions they did.

use dvg_train::mlp::Mlp;
use dvg_train::{Algo, Checkpoint, CHECKPOINT_FORMAT};

fn delivery() -> (dvgc::spec::Spec, dvgc::Dvg) {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/delivery.tl");
    let text = std::fs::read_to_string(path).unwrap();
    dvgc::spec_to_dvg(&dvgc::Source::new("delivery.tl", text)).unwrap()
}

/// A seeded checkpoint of `nodes` one-hot entries for Delivery, as JSON.
fn checkpoint(spec: &dvgc::spec::Spec, dim: usize, nodes: usize, outputs: usize) -> Checkpoint {
    Checkpoint {
        format: CHECKPOINT_FORMAT.into(),
        algo: Algo::Vdppo,
        spec_hash: dvgc::blob::spec_hash(&spec.source.text),
        nodes,
        state_dim: dim,
        env_steps: 0,
        config: serde_json::json!({}),
        actor: Mlp::new(&[dim + nodes, 16, outputs], 1.0, 3),
        critic: Mlp::new(&[dim + nodes, 16, 1], 1.0, 4),
        lstm: None,
        actor_views: None,
        node_views: None,
    }
}

#[test]
fn a_checkpoint_from_before_the_guard_reads_the_dvg_with_it() {
    let (spec, dvg) = delivery();
    // Four loop members, then the guard (counted by hand: the spec's
    // `G !(ac | ob | oob)` is no member's Value).
    assert_eq!(dvg.nodes.len(), 5);
    assert_eq!(dvg.guard.map(|g| g.index()), Some(4));
    let task = dvg_train::task::Task::new(&spec, &dvg).unwrap();
    let (dim, outputs) = (task.dim, task.actor_outputs());
    let old = checkpoint(&spec, dim, 4, outputs);
    let read = Checkpoint::from_json(&old.to_json().unwrap(), &spec, &dvg).unwrap();
    assert_eq!(read.nodes, 5);
    // The old networks on their own inputs are the reference: the read
    // ones, on the same state with the wider one-hot, agree exactly.
    let states = task.env.initial(32, 5);
    let mut sig = vec![0.0f32; dim];
    for e in 0..32 {
        task.env.signals(&states, e, &mut sig);
        for node in 0..4 {
            let input = |width: usize| {
                let mut x: Vec<f32> = sig.clone();
                x.extend((0..width).map(|k| if k == node { 1.0 } else { 0.0 }));
                x
            };
            assert_eq!(
                read.critic.forward_row(&input(5)),
                old.critic.forward_row(&input(4)),
                "critic, start {e}, node {node}"
            );
            assert_eq!(
                read.actor.forward_row(&input(5)),
                old.actor.forward_row(&input(4)),
                "actor, start {e}, node {node}"
            );
        }
    }
}

#[test]
fn checkpoints_of_other_widths_are_still_refused() {
    let (spec, dvg) = delivery();
    let task = dvg_train::task::Task::new(&spec, &dvg).unwrap();
    let (dim, outputs) = (task.dim, task.actor_outputs());
    // The current width loads as it is; two fewer, or one more, do not.
    let current = checkpoint(&spec, dim, 5, outputs);
    let read = Checkpoint::from_json(&current.to_json().unwrap(), &spec, &dvg).unwrap();
    assert_eq!(read.critic, current.critic);
    for nodes in [3, 6] {
        let ck = checkpoint(&spec, dim, nodes, outputs);
        let err = Checkpoint::from_json(&ck.to_json().unwrap(), &spec, &dvg).unwrap_err();
        assert!(err.to_string().contains("do not fit"), "{nodes}: {err}");
    }
}
