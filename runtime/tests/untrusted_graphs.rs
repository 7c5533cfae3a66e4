//! Arbitrary graphs (as a corrupted blob would give) are rejected or run
//! without panicking; every executive step returns a decision or a fault.
#![allow(
    clippy::unwrap_used,
    clippy::indexing_slicing,
    clippy::arithmetic_side_effects,
    clippy::panic
)]

use dvg_runtime::executive::{Executive, Fault, Oracle};
use dvg_runtime::graph::{Graph, GraphError, Kind, NodeRec, Op, NO_EXPR};
use proptest::prelude::*;

/// A ring of 6 states with 3 actions (back, stay, forward) and arbitrary
/// values.
struct Ring {
    values: Vec<f32>,
}

impl Oracle for Ring {
    type State = u8;
    type Value = f32;
    fn constant(&self, c: f32) -> f32 {
        c
    }
    fn prop(&self, prop: u16, x: &u8) -> f32 {
        self.values[(usize::from(prop) * 7 + usize::from(*x)) % self.values.len()]
    }
    fn value(&self, node: u16, x: &u8) -> f32 {
        self.values[(usize::from(node) * 13 + usize::from(*x) + 3) % self.values.len()]
    }
    fn actions(&self) -> u16 {
        3
    }
    fn successor(&self, x: &u8, a: u16) -> Option<u8> {
        Some(((u16::from(*x) + 5 + a) % 6) as u8)
    }
    fn policy(&self, node: u16, x: &u8) -> u16 {
        u16::from(((node as u8) ^ x) % 3)
    }
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![
        (-2.0f32..2.0).prop_map(Op::Const),
        (0u16..6).prop_map(Op::Prop),
        (0u16..8).prop_map(Op::Value),
        (0u16..24).prop_map(Op::Next),
        (0u16..24, 0u16..5).prop_map(|(first, len)| Op::Min { first, len }),
        (0u16..24, 0u16..5).prop_map(|(first, len)| Op::Max { first, len }),
    ]
}

fn node() -> impl Strategy<Value = NodeRec> {
    (
        prop::sample::select(vec![
            Kind::Avoid,
            Kind::ReachAvoid,
            Kind::ReachAvoidLoop,
            Kind::RankedReachAvoid,
        ]),
        prop_oneof![Just(NO_EXPR), 0u16..24],
        0u16..24,
    )
        .prop_map(|(kind, reach, avoid)| NodeRec { kind, reach, avoid })
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 5000, ..ProptestConfig::default() })]

    #[test]
    fn arbitrary_graphs_never_panic(
        nodes in prop::collection::vec(node(), 0..8),
        ops in prop::collection::vec(op(), 0..24),
        args in prop::collection::vec(0u16..24, 0..24),
        root in 0u16..9,
        props in 0u16..7,
        values in prop::collection::vec(-1.0f32..1.0, 1..16),
        start in 0u8..6,
    ) {
        let nb: Vec<u8> = nodes.iter().flat_map(|n| n.encode()).collect();
        let ob: Vec<u8> = ops.iter().flat_map(|o| o.encode()).collect();
        let ab: Vec<u8> = args.iter().flat_map(|a| a.to_le_bytes()).collect();
        let Ok(g) = Graph::new(&nb, &ob, &ab, root, props) else { return Ok(()) };
        let oracle = Ring { values };
        let mut exec = Executive::new(&g);
        let mut x = start;
        for _ in 0..30 {
            match exec.step(&g, &oracle, &x) {
                Ok(d) => {
                    prop_assert!(d.action < 3);
                    x = oracle.successor(&x, d.action).unwrap();
                }
                Err(Fault::BadGraph) => prop_assert!(false, "validated graphs have no bad indices"),
                Err(_) => break,
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 5000, ..ProptestConfig::default() })]

    /// Raw bytes as tables: rejected, or run without panicking.
    #[test]
    fn random_bytes_never_panic(
        nb in prop::collection::vec(any::<u8>(), 0..40),
        ob in prop::collection::vec(any::<u8>(), 0..80),
        ab in prop::collection::vec(any::<u8>(), 0..40),
        root in 0u16..9,
        props in 0u16..7,
    ) {
        let Ok(g) = Graph::new(&nb, &ob, &ab, root, props) else { return Ok(()) };
        let oracle = Ring { values: vec![0.5, -0.25, 1.0, -1.0, 0.0] };
        let mut exec = Executive::new(&g);
        let mut x = 0u8;
        for _ in 0..20 {
            match exec.step(&g, &oracle, &x) {
                Ok(d) => x = oracle.successor(&x, d.action).unwrap(),
                Err(Fault::BadGraph) => prop_assert!(false, "validated graphs have no bad indices"),
                Err(_) => break,
            }
        }
    }
}

fn enc_nodes(ns: &[NodeRec]) -> Vec<u8> {
    ns.iter().flat_map(|n| n.encode()).collect()
}

fn enc_ops(os: &[Op]) -> Vec<u8> {
    os.iter().flat_map(|o| o.encode()).collect()
}

fn enc_args(a: &[u16]) -> Vec<u8> {
    a.iter().flat_map(|x| x.to_le_bytes()).collect()
}

#[test]
fn validation_names_the_problem() {
    let n = |kind, reach, avoid| NodeRec { kind, reach, avoid };
    let ops = enc_ops(&[Op::Const(1.0), Op::Prop(0), Op::Min { first: 0, len: 2 }]);
    let args = enc_args(&[0u16, 1]);
    let g = |ns: &[NodeRec], ops: &[u8], args: &[u8], root, props| {
        Graph::new(&enc_nodes(ns), ops, args, root, props).map(|_| ())
    };
    assert!(g(&[n(Kind::ReachAvoid, 2, 0)], &ops, &args, 0, 1).is_ok());
    assert_eq!(g(&[], &ops, &args, 0, 1).unwrap_err(), GraphError::NoNodes);
    assert_eq!(
        g(&[n(Kind::ReachAvoid, 2, 0)], &ops, &args, 1, 1).unwrap_err(),
        GraphError::RootOutOfRange
    );
    assert_eq!(
        g(&[n(Kind::ReachAvoid, NO_EXPR, 0)], &ops, &args, 0, 1).unwrap_err(),
        GraphError::MissingReach(0)
    );
    assert_eq!(
        g(&[n(Kind::Avoid, NO_EXPR, 9)], &ops, &args, 0, 1).unwrap_err(),
        GraphError::NodeExprOutOfRange(0)
    );
    assert_eq!(
        g(&[n(Kind::Avoid, NO_EXPR, 0)], &ops, &args, 0, 0).unwrap_err(),
        GraphError::RefOutOfRange(1)
    );
    let cyclic = enc_ops(&[Op::Next(0)]);
    assert_eq!(
        g(&[n(Kind::Avoid, NO_EXPR, 0)], &cyclic, &[], 0, 0).unwrap_err(),
        GraphError::NotTopological(0)
    );
    let long = enc_ops(&[Op::Const(1.0), Op::Max { first: 1, len: 5 }]);
    assert_eq!(
        g(
            &[n(Kind::Avoid, NO_EXPR, 0)],
            &long,
            &enc_args(&[0, 0]),
            0,
            0
        )
        .unwrap_err(),
        GraphError::ArgsOutOfRange(1)
    );
    assert_eq!(
        g(&[n(Kind::Avoid, NO_EXPR, 0)], &ops[..7], &args, 0, 1).unwrap_err(),
        GraphError::Truncated
    );
    let mut bad = ops.clone();
    bad[5] = 9;
    assert_eq!(
        g(&[n(Kind::Avoid, NO_EXPR, 0)], &bad, &args, 0, 1).unwrap_err(),
        GraphError::BadRecord(1)
    );
}

#[test]
fn nested_next_is_bounded_by_the_step_budget() {
    // X X X ... (30 deep) of a proposition: 3^30 evaluations unbounded.
    let mut ops = vec![Op::Prop(0)];
    for i in 0..30u16 {
        ops.push(Op::Next(i));
    }
    let nodes = [NodeRec {
        kind: Kind::ReachAvoid,
        reach: 30,
        avoid: 0,
    }];
    let (nb, ob) = (enc_nodes(&nodes), enc_ops(&ops));
    let g = Graph::new(&nb, &ob, &[], 0, 1).unwrap();
    let oracle = Ring {
        values: vec![0.5, -0.5, 0.25],
    };
    let mut exec = Executive::new(&g);
    assert_eq!(exec.step(&g, &oracle, &0), Err(Fault::OverBudget));
}

/// NaN among the values (a NaN proposition or Value must not change the
/// trigger decision's exactness).
fn value_or_nan() -> impl Strategy<Value = f32> {
    prop_oneof![8 => -1.0f32..1.0, 1 => Just(f32::NAN), 1 => Just(0.25f32)]
}

/// A valid graph built from raw draws: every operation refers only to
/// earlier ones (props < 4, Values < 3 nodes).
fn valid_graph(raw: &[(u8, u16, u16)]) -> (Vec<u8>, Vec<u8>, Vec<u8>) {
    let mut ops = Vec::new();
    let mut args: Vec<u16> = Vec::new();
    for (i, &(kind, a, b)) in raw.iter().enumerate() {
        let i = i as u16;
        let op = match (kind % 6, i) {
            (0, _) => Op::Const(f32::from(a % 9) * 0.25 - 1.0),
            (1, _) | (3..=5, 0) => Op::Prop(a % 4),
            (2, _) => Op::Value(a % 3),
            (3, _) => Op::Next(a % i),
            (k, _) => {
                let first = args.len() as u16;
                let len = 1 + b % 4;
                args.extend((0..len).map(|j| (a.wrapping_add(j * 7)) % i));
                if k == 4 {
                    Op::Min { first, len }
                } else {
                    Op::Max { first, len }
                }
            }
        };
        ops.push(op);
    }
    let n = ops.len() as u16;
    let nodes: Vec<NodeRec> = (0..3)
        .map(|k| NodeRec {
            kind: Kind::ReachAvoid,
            reach: (k * 5 + 1) % n,
            avoid: (k * 3) % n,
        })
        .collect();
    (
        nodes.iter().flat_map(|n| n.encode()).collect(),
        ops.iter().flat_map(|o| o.encode()).collect(),
        args.iter().flat_map(|a| a.to_le_bytes()).collect(),
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 5000, ..ProptestConfig::default() })]

    /// The trigger test's short-circuiting comparison is exactly
    /// `eval(e) >= threshold` on every expression of valid graphs, with
    /// NaN and ties among the values.
    #[test]
    fn at_least_equals_the_full_comparison(
        raw in prop::collection::vec((0u8..6, 0u16..64, 0u16..8), 1..20),
        values in prop::collection::vec(value_or_nan(), 1..16),
        start in 0u8..6,
        threshold in prop_oneof![-1.0f32..1.0, Just(0.25f32), Just(0.0f32), Just(f32::NAN)],
    ) {
        use dvg_runtime::executive::{at_least, eval};
        let (nb, ob, ab) = valid_graph(&raw);
        let g = Graph::new(&nb, &ob, &ab, 0, 4).unwrap();
        let oracle = Ring { values };
        for e in 0..raw.len() as u16 {
            let full = eval(&g, &oracle, e, &start, 0, &mut 100_000u32).unwrap();
            let short = at_least(&g, &oracle, e, &start, threshold, 0, &mut 100_000u32).unwrap();
            prop_assert_eq!(full >= threshold, short, "expr {}", e);
        }
    }
}

/// gemmlowp's `RoundingDivideByPOT` in 64-bit arithmetic, as first written.
fn rounding_divide_by_pot_i64(x: i32, exponent: u32) -> i32 {
    if exponent == 0 {
        return x;
    }
    let e = exponent.min(31);
    let mask = (1i64 << e) - 1;
    let x64 = i64::from(x);
    let remainder = x64 & mask;
    let threshold = (mask >> 1) + i64::from(x < 0);
    ((x64 >> e) + i64::from(remainder > threshold)) as i32
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 20000, ..ProptestConfig::default() })]

    /// The 32-bit rounding shift equals the 64-bit formulation everywhere,
    /// including the extremes.
    #[test]
    fn rounding_shift_in_32_bits_is_exact(
        x in prop_oneof![any::<i32>(), Just(i32::MIN), Just(i32::MAX), Just(-1i32), -64i32..64],
        e in 0u32..40,
    ) {
        prop_assert_eq!(
            dvg_runtime::mlp::rounding_divide_by_pot(x, e),
            rounding_divide_by_pot_i64(x, e)
        );
    }
}

/// Satisfaction by the definition: constants and propositions > 0, all
/// arguments of a minimum, some argument of a maximum, Values and `X`
/// satisfied.
fn satisfied_by_definition(g: &Graph, o: &Ring, e: u16, x: u8) -> bool {
    match g.op(e).unwrap() {
        Op::Const(c) => c > 0.0,
        Op::Prop(p) => o.prop(p, &x) > 0.0,
        Op::Value(_) | Op::Next(_) => true,
        Op::Min { first, len } => {
            (0..len).all(|k| satisfied_by_definition(g, o, g.arg(first, k).unwrap(), x))
        }
        Op::Max { first, len } => {
            (0..len).any(|k| satisfied_by_definition(g, o, g.arg(first, k).unwrap(), x))
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    /// The executive's satisfaction test (the switching rule of learned
    /// policies) is the definition, on every expression of valid graphs.
    #[test]
    fn satisfied_follows_the_definition(
        raw in prop::collection::vec((0u8..6, 0u16..64, 0u16..8), 1..20),
        values in prop::collection::vec(value_or_nan(), 1..16),
        start in 0u8..6,
    ) {
        use dvg_runtime::executive::satisfied;
        let (nb, ob, ab) = valid_graph(&raw);
        let g = Graph::new(&nb, &ob, &ab, 0, 4).unwrap();
        let oracle = Ring { values };
        for e in 0..raw.len() as u16 {
            let got = satisfied(&g, &oracle, e, &start, 0, &mut 100_000u32).unwrap();
            prop_assert_eq!(got, satisfied_by_definition(&g, &oracle, e, start), "expr {}", e);
        }
    }
}
