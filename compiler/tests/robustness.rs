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

/// An episode (a finite trace) is scored as the lasso that stays at its
/// last position, but for recurrences, which count once they happened:
/// on random episodes, `G F a & G !b & F G c` is the smallest of the best
/// `a`, the worst `−b` and the best over suffixes of the worst `c` —
/// written here from those words, not from the evaluator — and the
/// response `G (a -> F b)` keeps the last-position lasso's value. The
/// recurrence's exception is seen: `a` held once, early, meets `G F a`
/// on the episode and fails it on the lasso.
#[test]
fn episodes_count_recurrences_once() {
    use dvgc::logic::robustness::{on_episode, on_lasso, Lasso as Trace};
    let p = |s: &str| dvgc::spec::parse_formula(s, &APS).unwrap();
    let (arena, f) = dvgc::logic::normalize(&p("G F a & G !b & F G c"), &APS);
    let (rarena, response) = dvgc::logic::normalize(&p("G (a -> F b)"), &APS);
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    let values = prop::collection::vec(prop::array::uniform3(-1.0f64..1.0), 1..30);
    for _ in 0..500 {
        let v = values.new_tree(&mut runner).unwrap().current();
        let n = v.len();
        let ap = |t: usize, a: u32| v[t][a as usize];
        let best_a = v.iter().map(|x| x[0]).fold(-1.0, f64::max);
        let worst_not_b = v.iter().map(|x| -x[1]).fold(1.0, f64::min);
        let fg_c = (0..n)
            .map(|t| v[t..].iter().map(|x| x[2]).fold(1.0, f64::min))
            .fold(-1.0, f64::max);
        let want = best_a.min(worst_not_b).min(fg_c);
        assert_eq!(on_episode(&arena, f, n, &ap), want, "{v:?}");
        // Response: every `a` answered by a `b` then or later, the last
        // position's `a` by the last position's `b`.
        let want_response = (0..n)
            .map(|t| (-v[t][0]).max(v[t..].iter().map(|x| x[1]).fold(-1.0, f64::max)))
            .fold(1.0, f64::min);
        let lasso = Trace {
            len: n,
            loop_start: n - 1,
            ap: &ap,
        };
        assert_eq!(on_episode(&rarena, response, n, &ap), want_response);
        assert_eq!(on_lasso(&rarena, response, &lasso)[0], want_response);
    }
    // A recurrence nested in a response keeps the lasso's meaning: `a`
    // at the end unanswered fails `G (a -> F b) | G c` although `b` held.
    let (narena, nested) = dvgc::logic::normalize(&p("G (a -> F b) | G c"), &APS);
    let late = [[-1.0, 0.5, -1.0], [0.5, -1.0, -1.0]];
    let ap = |t: usize, a: u32| late[t][a as usize];
    assert_eq!(on_episode(&narena, nested, 2, &ap), -0.5);
    let (garena, ga) = dvgc::logic::normalize(&p("G F a"), &APS);
    let once = [[0.5, 0.0, 0.0], [-1.0, 0.0, 0.0], [-0.5, 0.0, 0.0]];
    let ap = |t: usize, a: u32| once[t][a as usize];
    assert_eq!(on_episode(&garena, ga, 3, &ap), 0.5);
    let lasso = Trace {
        len: 3,
        loop_start: 2,
        ap: &ap,
    };
    assert_eq!(on_lasso(&garena, ga, &lasso)[0], -0.5);
    assert_eq!(on_episode(&garena, ga, 0, &ap), -1.0);
}
