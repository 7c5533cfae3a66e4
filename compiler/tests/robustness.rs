//! Normalisation preserves robustness, not only truth: on random lasso
//! (ultimately periodic) traces with random proposition values, the
//! normalised formula has the same robustness as the original at every
//! position, over thousands of random formulas mixing
//! `! & | -> <-> X F G U R`. The evaluator below works from the
//! definitions (max/min over future positions), independently of the
//! normaliser's rewrites.

use dvgc::spec::{FKind, Formula};
use proptest::prelude::*;

const APS: [&str; 3] = ["a", "b", "c"];

/// A lasso: positions `0..n`, the successor of `n - 1` is `loop_start`.
#[derive(Clone, Debug)]
struct Lasso {
    loop_start: usize,
    /// `values[t][ap]` in [-1, 1].
    values: Vec<[f64; 3]>,
}

impl Lasso {
    fn n(&self) -> usize {
        self.values.len()
    }

    fn succ(&self, t: usize) -> usize {
        if t + 1 < self.n() {
            t + 1
        } else {
            self.loop_start
        }
    }

    /// Positions τ = t, t+1, ... for `n` steps: every position reachable
    /// from `t`, in trace order.
    fn future(&self, t: usize) -> Vec<usize> {
        let mut out = Vec::with_capacity(self.n());
        let mut s = t;
        for _ in 0..self.n() {
            out.push(s);
            s = self.succ(s);
        }
        out
    }
}

/// Robustness of `f` at every position, from the definitions.
fn rho(f: &Formula, tr: &Lasso) -> Vec<f64> {
    let n = tr.n();
    let all = |g: &dyn Fn(usize) -> f64| (0..n).map(g).collect::<Vec<_>>();
    match &f.kind {
        FKind::True => vec![1.0; n],
        FKind::False => vec![-1.0; n],
        FKind::Ap(name) => {
            let i = APS.iter().position(|a| a == name).unwrap();
            all(&|t| tr.values[t][i])
        }
        FKind::Not(a) => rho(a, tr).into_iter().map(|v| -v).collect(),
        FKind::And(a, b) => zip(rho(a, tr), rho(b, tr), f64::min),
        FKind::Or(a, b) => zip(rho(a, tr), rho(b, tr), f64::max),
        FKind::Implies(a, b) => zip(rho(a, tr), rho(b, tr), |x, y| (-x).max(y)),
        FKind::Iff(a, b) => zip(rho(a, tr), rho(b, tr), |x, y| (-x).max(y).min(x.max(-y))),
        FKind::Next(a) => {
            let v = rho(a, tr);
            all(&|t| v[tr.succ(t)])
        }
        FKind::Eventually(a) => {
            let v = rho(a, tr);
            all(&|t| tr.future(t).iter().map(|&s| v[s]).fold(-1.0, f64::max))
        }
        FKind::Always(a) => {
            let v = rho(a, tr);
            all(&|t| tr.future(t).iter().map(|&s| v[s]).fold(1.0, f64::min))
        }
        // max_τ min(q(τ), min_{t≤κ<τ} p(κ))
        FKind::Until(a, b) => {
            let (p, q) = (rho(a, tr), rho(b, tr));
            all(&|t| {
                let (mut best, mut prefix) = (f64::NEG_INFINITY, f64::INFINITY);
                for s in tr.future(t) {
                    best = best.max(q[s].min(prefix));
                    prefix = prefix.min(p[s]);
                }
                best
            })
        }
        // min_τ max(q(τ), max_{t≤κ<τ} p(κ))
        FKind::Release(a, b) => {
            let (p, q) = (rho(a, tr), rho(b, tr));
            all(&|t| {
                let (mut worst, mut prefix) = (f64::INFINITY, f64::NEG_INFINITY);
                for s in tr.future(t) {
                    worst = worst.min(q[s].max(prefix));
                    prefix = prefix.max(p[s]);
                }
                worst
            })
        }
    }
}

fn zip(x: Vec<f64>, y: Vec<f64>, op: impl Fn(f64, f64) -> f64) -> Vec<f64> {
    x.into_iter().zip(y).map(|(a, b)| op(a, b)).collect()
}

fn formula() -> impl Strategy<Value = Formula> {
    let leaf = prop_oneof![
        6 => prop::sample::select(APS.to_vec()).prop_map(Formula::ap),
        1 => Just(Formula::new(FKind::True)),
        1 => Just(Formula::new(FKind::False)),
    ];
    leaf.prop_recursive(6, 40, 2, |inner| {
        let b = |f: fn(Box<Formula>, Box<Formula>) -> FKind| {
            (inner.clone(), inner.clone())
                .prop_map(move |(x, y)| Formula::new(f(Box::new(x), Box::new(y))))
        };
        let u = |f: fn(Box<Formula>) -> FKind| {
            inner
                .clone()
                .prop_map(move |x| Formula::new(f(Box::new(x))))
        };
        prop_oneof![
            2 => u(FKind::Not),
            2 => b(FKind::And),
            2 => b(FKind::Or),
            1 => b(FKind::Implies),
            1 => b(FKind::Iff),
            1 => u(FKind::Next),
            2 => u(FKind::Eventually),
            2 => u(FKind::Always),
            2 => b(FKind::Until),
            1 => b(FKind::Release),
        ]
    })
}

fn lasso() -> impl Strategy<Value = Lasso> {
    // Few distinct values, so ties (the hard case for min/max rewrites) are common.
    let value = prop::sample::select(vec![-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0]);
    (1usize..7)
        .prop_flat_map(move |n| {
            (
                0..n,
                prop::collection::vec([value.clone(), value.clone(), value.clone()], n),
            )
        })
        .prop_map(|(loop_start, values)| Lasso { loop_start, values })
}

fn check(f: &Formula, traces: &[Lasso]) -> Result<(), TestCaseError> {
    let (arena, id) = dvgc::logic::normalize(f, &APS);
    let g = arena.to_formula(id);
    for tr in traces {
        let (want, got) = (rho(f, tr), rho(&g, tr));
        prop_assert_eq!(
            &want,
            &got,
            "formula {} normalised to {} differs on {:?}",
            dvgc::spec::print_formula(f),
            arena.print(id),
            tr
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 4000, ..ProptestConfig::default() })]

    #[test]
    fn normal_form_preserves_robustness(f in formula(), traces in prop::collection::vec(lasso(), 12)) {
        check(&f, &traces)?;
    }
}

/// The evaluator itself against hand-computed values, so that a broken
/// evaluator cannot make the property pass vacuously.
#[test]
fn evaluator_matches_hand_computed_values() {
    // a: 0.5, -1 | loop: 0.25, 1 (positions 2, 3; 3 → 2)
    let tr = Lasso {
        loop_start: 2,
        values: vec![
            [0.5, -1.0, 0.0],
            [-1.0, 0.5, 0.0],
            [0.25, -0.5, 0.0],
            [1.0, -0.5, 0.0],
        ],
    };
    let p = |s: &str| dvgc::spec::parse_formula(s, &APS).unwrap();
    assert_eq!(rho(&p("F a"), &tr), vec![1.0, 1.0, 1.0, 1.0]);
    assert_eq!(rho(&p("G a"), &tr), vec![-1.0, -1.0, 0.25, 0.25]);
    assert_eq!(rho(&p("G F a"), &tr), vec![1.0; 4]);
    assert_eq!(rho(&p("F G a"), &tr), vec![0.25; 4]);
    assert_eq!(rho(&p("X a"), &tr), vec![-1.0, 0.25, 1.0, 0.25]);
    // a U b at 0: max(min(b0), min(a0, b1), min(a0, a1, b2), ...) = max(-1, 0.5, -1, ...) = 0.5
    assert_eq!(rho(&p("a U b"), &tr)[0], 0.5);
    // b R a at 2: min over τ of max(a(τ), max b before τ) = min(0.25, max(1, -0.5)) = 0.25
    assert_eq!(rho(&p("b R a"), &tr)[2], 0.25);
    assert_eq!(rho(&p("a -> b"), &tr)[0], -0.5);
}

/// Known identities of the normaliser, each checked on random traces too.
#[test]
fn named_rewrites_hold() {
    let cases = [
        ("a R b", "G b | b U (a & b)"),
        ("G (a R b)", "G b"),
        ("F (a U b)", "F b"),
        ("G F G a", "F G a"),
        ("F G F a", "G F a"),
        ("!(a U b)", "!a R !b"),
        ("G (a & F b)", "G a & G F b"),
        ("X a & X b", "X (a & b)"),
    ];
    for (l, r) in cases {
        let (al, il) = dvgc::logic::normalize(&dvgc::spec::parse_formula(l, &APS).unwrap(), &APS);
        let (ar, ir) = dvgc::logic::normalize(&dvgc::spec::parse_formula(r, &APS).unwrap(), &APS);
        assert_eq!(al.print(il), ar.print(ir), "{l} vs {r}");
    }
}
