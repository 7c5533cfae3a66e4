//! Continuous tasks through the blob: `dvgc compile --init random` networks
//! run in the runtime exactly as the compiler's int8 reference computes
//! them (same per-agent argmax, same Values), propositions as the
//! evaluator computes them, and arbitrary states never panic.

use dvg_runtime::blob::{Blob, OracleSection};
use dvg_runtime::executive::Oracle;
use dvg_runtime::networks::{Net, NetOracle, Networks};
use dvg_runtime::Runtime;
use dvgc::blob::networks::{network_blob, random_policy};
use dvgc::quant::SplitMix64;
use dvgc::Source;

fn herding() -> (dvgc::Spec, dvgc::Dvg) {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/herding.tl"))
        .unwrap();
    dvgc::spec_to_dvg(&Source::new("herding.tl", text)).unwrap()
}

/// The networks section of a blob, each network decoded against the shape
/// the test expects (`inputs` in; `logits` actor outputs, one critic output).
fn decode_networks<'a>(parsed: &Blob<'a>, inputs: usize, logits: usize) -> Networks<'a> {
    let OracleSection::Networks(t) = parsed.payload.oracle else {
        panic!("networks blob")
    };
    Networks {
        tables: t,
        actor: Net::parse(t.actor, inputs, logits).unwrap(),
        critic: Net::parse(t.critic, inputs, 1).unwrap(),
        view_width: 0,
        landmarks: 0,
    }
}

#[test]
fn runtime_networks_equal_the_int8_reference() {
    let (spec, dvg) = herding();
    let policy = random_policy(&spec, &dvg, 7).unwrap();
    let blob = network_blob(&spec, &dvg, &policy).unwrap();
    // ≤ 1.1 × parameters + 4 KB.
    let params = policy.actor.parameters() + policy.critic.parameters();
    assert!(
        blob.len() as f64 <= 1.1 * params as f64 + 4096.0,
        "{} bytes for {params} parameters",
        blob.len()
    );
    let parsed = Blob::parse(&blob).unwrap();
    let nodes = parsed.graph.num_nodes();
    let dim = policy.layout.dim;
    let nets = decode_networks(&parsed, dim + nodes, 18);
    let mut rng = SplitMix64(3);
    for _ in 0..300 {
        let state: Vec<f32> = (0..dim).map(|_| rng.symmetric() * 5.0).collect();
        let oracle = NetOracle::new(&nets, &state, nodes, 2, 9);
        for node in 0..nodes as u16 {
            let mut input = state.clone();
            input.extend((0..nodes).map(|k| f32::from(u8::from(k == usize::from(node)))));
            let logits = policy.actor_q.forward(&input);
            let argmax = |c: &[f32]| {
                c.iter()
                    .enumerate()
                    .fold(0, |b, (i, &v)| if v > c[b] { i } else { b })
            };
            let want = argmax(&logits[..9]) + 9 * argmax(&logits[9..]);
            assert_eq!(usize::from(oracle.policy(node, &())), want);
            let v = policy.critic_q.forward(&input)[0].clamp(-1.0, 1.0);
            assert_eq!(oracle.value(node, &()), v);
        }
    }
}

#[test]
fn runtime_steps_on_arbitrary_states_never_panic() {
    let (spec, dvg) = herding();
    let policy = random_policy(&spec, &dvg, 1).unwrap();
    let blob = network_blob(&spec, &dvg, &policy).unwrap();
    let mut rt = Runtime::new(&blob).unwrap();
    let mut rng = SplitMix64(5);
    let mut ok = 0;
    for k in 0..2000 {
        let mut state: Vec<f32> = (0..policy.layout.dim)
            .map(|_| rng.symmetric() * 6.0)
            .collect();
        if k % 7 == 0 {
            state[k % policy.layout.dim] = f32::NAN;
        }
        match rt.step(&state) {
            Ok(s) => {
                ok += 1;
                assert_eq!(s.agents, 2);
                assert!(s.agent_actions().iter().all(|&a| a < 9));
            }
            Err(f) => assert_eq!(f.safe.agent_actions(), [4, 4], "zero-velocity command"),
        }
    }
    assert!(ok > 1000);
    assert!(rt.step(&[0.0; 3]).is_err(), "wrong length");
}

#[test]
fn three_agents_decode_into_per_agent_actions() {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/delivery.tl"))
            .unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&Source::new("delivery.tl", text)).unwrap();
    let policy = random_policy(&spec, &dvg, 4).unwrap();
    let blob = network_blob(&spec, &dvg, &policy).unwrap();
    let parsed = Blob::parse(&blob).unwrap();
    let nodes = parsed.graph.num_nodes();
    let dim = policy.layout.dim;
    let nets = decode_networks(&parsed, dim + nodes, 27);
    let mut rt = Runtime::new(&blob).unwrap();
    let mut rng = SplitMix64(8);
    let mut seen = std::collections::HashSet::new();
    for _ in 0..300 {
        let state: Vec<f32> = (0..dim).map(|_| rng.symmetric() * 4.0).collect();
        rt.reset();
        let step = rt.step(&state).unwrap();
        assert_eq!(step.agents, 3);
        // The same step by the executive on the same oracle gives the
        // joint action the runtime decoded (its node's policy, or the
        // policy of the node an `X` leads to).
        let oracle = NetOracle::new(&nets, &state, nodes, 3, 9);
        let decision = dvg_runtime::executive::Executive::new(&parsed.graph)
            .step(&parsed.graph, &oracle, &())
            .unwrap();
        assert_eq!(decision.node, step.node);
        let joint = decision.action;
        let a = step.agent_actions();
        assert_eq!(
            u16::from(a[0]) + 9 * u16::from(a[1]) + 81 * u16::from(a[2]),
            joint,
            "joint index decodes agent by agent"
        );
        seen.insert(joint);
    }
    assert!(
        seen.len() > 5,
        "the random actor picks varied joint actions"
    );
}
