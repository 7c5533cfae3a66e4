//! The Büchi automaton of a formula (`dvgc::logic::buchi`, the LCRL
//! baseline's automaton) accepts exactly the lassos on which the formula's
//! robustness is positive: checked against the robustness from the
//! definitions (`common::lasso::rho`, independent of the compiler) on
//! random formulas and random lassos, literals binarised at 0.

mod common;

use common::formulas::any_formula;
use common::lasso::{lasso, rho, Lasso, APS};
use dvgc::logic::buchi::{Buchi, BuchiError};
use dvgc::spec::Formula;
use proptest::prelude::*;

/// Literal `(ap, neg)` at position t: the proposition's robustness
/// (negated for `!`) is positive.
fn holds(tr: &Lasso) -> impl Fn(usize, u32, bool) -> bool + '_ {
    move |t, ap, neg| {
        let v = tr.values[t][ap as usize];
        if neg {
            v < 0.0
        } else {
            v > 0.0
        }
    }
}

fn automaton(f: &Formula) -> Result<Buchi, BuchiError> {
    let (arena, id) = dvgc::logic::normalize(f, &APS);
    Buchi::of(&arena, id)
}

fn check(f: &Formula, traces: &[Lasso]) -> Result<(), TestCaseError> {
    // At these sizes every formula's automaton fits.
    let b = automaton(f).map_err(|e| TestCaseError::fail(format!("{e}")))?;
    for tr in traces {
        let want = rho(f, tr)[0] > 0.0;
        let got = b.accepts_lasso(tr.n(), tr.loop_start, holds(tr));
        prop_assert_eq!(
            got,
            want,
            "{}: {} states, on {:?}",
            dvgc::spec::print_formula(f),
            b.num_states(),
            tr
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn the_automaton_accepts_exactly_the_satisfying_lassos(
        f in any_formula(&APS, 6, 24),
        traces in prop::collection::vec(lasso(), 12),
    ) {
        check(&f, &traces)?;
    }
}

fn lasso_of(loop_start: usize, a: &[f64]) -> Lasso {
    Lasso {
        loop_start,
        values: a.iter().map(|&v| [v, -1.0, -1.0]).collect(),
    }
}

/// By hand: `F a` needs an `a` somewhere, `G F a` one inside the loop,
/// `F G a` the whole loop. An automaton without the acceptance condition
/// (every transition accepting) accepts `F a` on a trace without `a` by
/// postponing forever: the first case fails then.
#[test]
fn eventualities_by_hand() {
    let p = |s: &str| dvgc::spec::parse_formula(s, &APS).unwrap();
    let never = lasso_of(0, &[-1.0, -1.0]);
    let once = lasso_of(1, &[1.0, -1.0]);
    let in_loop = lasso_of(1, &[-1.0, 1.0, -1.0]);
    let whole_loop = lasso_of(1, &[-1.0, 1.0, 1.0]);
    for (formula, cases) in [
        (
            "F a",
            [
                (&never, false),
                (&once, true),
                (&in_loop, true),
                (&whole_loop, true),
            ],
        ),
        (
            "G F a",
            [
                (&never, false),
                (&once, false),
                (&in_loop, true),
                (&whole_loop, true),
            ],
        ),
        (
            "F G a",
            [
                (&never, false),
                (&once, false),
                (&in_loop, false),
                (&whole_loop, true),
            ],
        ),
    ] {
        let b = automaton(&p(formula)).unwrap();
        for (tr, want) in cases {
            assert_eq!(
                b.accepts_lasso(tr.n(), tr.loop_start, holds(tr)),
                want,
                "{formula} on {tr:?}"
            );
        }
    }
}

/// The automaton's size on the ablation families (`dvgc gen`): breadth N
/// (N goals in any order) needs every subset of the goals still to visit,
/// at each of N levels; depth N (a chain) one set per goal reached.
/// Measured here and written in docs/train.md; a bound, not an exact
/// count, is asserted.
#[test]
fn sizes_on_the_ablation_families() {
    for n in 1..=5usize {
        for family in [dvgc::gen::Family::Breadth, dvgc::gen::Family::Depth] {
            let text = dvgc::gen::spec_text(family, n).unwrap();
            let (_, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("gen.tl", text)).unwrap();
            let b = Buchi::of(&dvg.arena, dvg.formula).unwrap();
            eprintln!(
                "{family:?} {n}: {} states, {} transitions",
                b.num_states(),
                b.num_transitions()
            );
            let bound = match family {
                dvgc::gen::Family::Breadth => (n.max(1)) * (1 << n) + 1,
                _ => (n + 1) * n.max(1) + 1,
            };
            assert!(
                b.num_states() <= bound,
                "{family:?} {n}: {} > {bound}",
                b.num_states()
            );
        }
    }
}
