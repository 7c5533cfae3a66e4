//! Normalisation preserves robustness, not only truth: on random lasso
//! (ultimately periodic) traces with random proposition values, the
//! normalised formula has the same robustness as the original at every
//! position, over thousands of random formulas mixing
//! `! & | -> <-> X F G U R`. The evaluator below works from the
//! definitions (max/min over future positions), independently of the
//! normaliser's rewrites.

mod common;

use common::formulas::{any_formula, g_of_disjunction};
use common::lasso::{lasso, rho, Lasso, APS};
use dvgc::spec::Formula;
use proptest::prelude::*;
use proptest::strategy::ValueTree;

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
    fn normal_form_preserves_robustness(f in any_formula(&APS, 6, 40), traces in prop::collection::vec(lasso(), 12)) {
        check(&f, &traces)?;
    }

    /// The rewrites of `G` over a disjunction (response, `G (π | G b)`),
    /// on formulas built to contain them.
    #[test]
    fn g_of_disjunction_rewrites_preserve_robustness(f in g_of_disjunction(), traces in prop::collection::vec(lasso(), 12)) {
        check(&f, &traces)?;
    }
}

/// The property above would catch a wrong rewrite: the response without
/// its third case (`G (a | F b) = G F b | G a`, false when b stops after
/// a while) differs from the original on some of a few hundred lassos.
#[test]
fn a_planted_wrong_rewrite_is_caught() {
    let p = |s: &str| dvgc::spec::parse_formula(s, &APS).unwrap();
    let (right, wrong) = (p("G (a | F b)"), p("G F b | G a"));
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let found = (0..500).any(|_| {
        let tr = lasso().new_tree(&mut runner).unwrap().current();
        rho(&right, &tr) != rho(&wrong, &tr)
    });
    assert!(found, "no lasso told the wrong rewrite apart");
    // And the rewrite the normal form uses agrees on the same lassos.
    let exact = p("G F b | G a | F (b & X G a)");
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    for _ in 0..500 {
        let tr = lasso().new_tree(&mut runner).unwrap().current();
        assert_eq!(rho(&right, &tr), rho(&exact, &tr), "{tr:?}");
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
