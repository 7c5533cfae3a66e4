//! Exact DP on the DVG equals the true optimal Value, computed without the
//! DVG (thresholding + LTL model checking on the product with a tableau),
//! at every cell of random small grids for random formulas of the
//! decomposable class, with sparse (region) and dense (distance)
//! propositions.

mod common;

use common::formulas::{any_formula, decomposable, g_of_disjunction, scoped_pattern};
use common::grids::{grid, spec_text, Grid};
use common::ground_truth::optimal_values;
use common::lasso::APS;
use dvgc::solve::{solve, GridProblem};
use dvgc::spec::Formula;
use dvgc::Source;
use proptest::prelude::*;

fn check(g: &Grid, f: &Formula) -> Result<(), TestCaseError> {
    let text = spec_text(g, f);
    let (spec, dvg) = dvgc::spec_to_dvg(&Source::new("random.tl", text.clone()))
        .map_err(|e| TestCaseError::fail(format!("{}\n{text}", e.render())))?;
    let problem = GridProblem::from_spec(&spec).unwrap();
    let sol = solve(&dvg, &problem, 1.0).unwrap();
    let truth = optimal_values(
        &spec.formula,
        &APS,
        problem.world.transitions(),
        &problem.ap_values,
    );
    let got = sol.root_values(&dvg);
    for s in 0..problem.num_states() {
        prop_assert_eq!(
            got[s],
            truth[s],
            "cell {:?} of\n{}\nDVG:\n{}",
            problem.world.position(s as u32),
            text,
            dvg.to_text()
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 400, ..ProptestConfig::default() })]

    #[test]
    fn dp_value_equals_ground_truth(g in grid(), f in decomposable()) {
        check(&g, &f)?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 150, ..ProptestConfig::default() })]

    /// The response and `G (π | G b)` through their rewrites: exact at
    /// every cell against the model checker, which sees the original.
    #[test]
    fn g_of_disjunction_equals_ground_truth(g in grid(), f in g_of_disjunction()) {
        check(&g, &f)?;
    }
}

/// Like [`check`] for a formula that may be refused as too large (the
/// tableau's caps); anything that compiles must be exact.
fn check_if_compiles(g: &Grid, f: &Formula) -> Result<(), TestCaseError> {
    let text = spec_text(g, f);
    match dvgc::spec_to_dvg(&Source::new("random.tl", text.clone())) {
        Err(e) if e.kind == dvgc::spec::ErrorKind::TooLarge => Ok(()),
        _ => check(g, f),
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    /// The scoped patterns through tableau groups (`valtr::tableau`):
    /// exact at every cell against the model checker.
    #[test]
    fn scoped_patterns_equal_ground_truth(g in grid(), f in scoped_pattern()) {
        check(&g, &f)?;
    }

    /// Any formula at all: whatever compiles is exact.
    #[test]
    fn any_formula_that_compiles_equals_ground_truth(g in grid(), f in any_formula(&APS, 4, 10)) {
        check_if_compiles(&g, &f)?;
    }
}

#[test]
fn shipped_grid_specs_equal_ground_truth() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../specs");
    for name in [
        "two_goals.tl",
        "grid_reach_until.tl",
        "grid_patrol.tl",
        "grid_scoped.tl",
    ] {
        let text = std::fs::read_to_string(format!("{dir}/{name}")).unwrap();
        let (spec, dvg) = dvgc::spec_to_dvg(&Source::new(name, text)).unwrap();
        let problem = GridProblem::from_spec(&spec).unwrap();
        let sol = solve(&dvg, &problem, 1.0).unwrap();
        let names = spec.ap_names();
        let truth = optimal_values(
            &spec.formula,
            &names,
            problem.world.transitions(),
            &problem.ap_values,
        );
        assert_eq!(sol.root_values(&dvg), truth.as_slice(), "{name}");
    }
}

/// The ground truth itself on hand-made cases, so a broken checker cannot
/// make the property pass.
#[test]
fn ground_truth_matches_hand_computed_values() {
    // Corridor a . w . b: from a, `F b & G !w` is impossible (-1);
    // from the cell right of w it is +1; `F a & F b` is +1 everywhere.
    let text = "env grid { map = \"a.w.b\" }\nap a = region(\"a\")\nap b = region(\"b\")\nap c = region(\"w\")\nspec true\n";
    let (spec, _) = dvgc::spec_to_dvg(&Source::new("h.tl", text)).unwrap();
    let problem = GridProblem::from_spec(&spec).unwrap();
    let p = |s: &str| dvgc::spec::parse_formula(s, &APS).unwrap();
    let gt = |s: &str| optimal_values(&p(s), &APS, problem.world.transitions(), &problem.ap_values);
    assert_eq!(gt("F b & G !c"), vec![-1.0, -1.0, -1.0, 1.0, 1.0]);
    assert_eq!(gt("F a & F b"), vec![1.0; 5]);
    assert_eq!(gt("G F a & G F b & G !c"), vec![-1.0; 5]);
    assert_eq!(gt("G F a & G F b"), vec![1.0; 5]);
    assert_eq!(gt("X X b"), vec![-1.0, -1.0, 1.0, 1.0, 1.0]);
    assert_eq!(gt("F G c"), vec![1.0; 5]);
    // c holds on the w cell: `!c U b` fails there at once.
    assert_eq!(gt("!c U b"), vec![-1.0, -1.0, -1.0, 1.0, 1.0]);
}

fn kernels_agree(text: &str, threads: usize) {
    use dvgc::solve::{solve_with, Kernel};
    let (spec, dvg) = dvgc::spec_to_dvg(&Source::new("k.tl", text)).unwrap();
    let problem = GridProblem::from_spec(&spec).unwrap();
    let fast = solve_with(&dvg, &problem, 1.0, Kernel::Stencil { threads }).unwrap();
    let slow = solve_with(&dvg, &problem, 1.0, Kernel::Reference).unwrap();
    assert_eq!(fast.values, slow.values, "{text}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    /// The stencil kernel (Jacobi, padded layout) and the reference kernel
    /// (Gauss-Seidel over the transition table) compute the same Values.
    #[test]
    fn stencil_and_reference_kernels_agree(g in grid(), f in decomposable()) {
        kernels_agree(&spec_text(&g, &f), 1);
    }
}

/// A grid large enough for the multi-threaded stencil (≥ 16 384 cells),
/// with walls and a loop, against the reference kernel.
#[test]
fn multithreaded_stencil_agrees_on_a_large_grid() {
    let (h, w) = (130, 140);
    let mut rows = Vec::new();
    for r in 0..h {
        let row: String = (0..w)
            .map(|c| match (r, c) {
                (0, _) | (_, 0) => '#',
                _ if r == h - 1 || c == w - 1 => '#',
                _ if c % 17 == 8 && r % 29 != 3 => '#',
                (5, 5) => 'a',
                (120, 130) => 'b',
                (64, 70) => 'c',
                _ if (r * 7 + c * 13) % 31 == 0 => 'w',
                _ => '.',
            })
            .collect();
        rows.push(format!("    {row}\n"));
    }
    let map: String = rows.concat();
    let text = format!(
        "env grid {{\n  map = \"\"\"\n{map}  \"\"\"\n}}\nap a = region(\"a\")\nap b = region(\"b\")\nap c = region(\"c\")\nap w = region(\"w\")\n\
         ap near = 0.6 - 0.02 * dist(cell, [64, 70])\nspec F a & F (b & F c) & G !w & G F near\n"
    );
    kernels_agree(&text, 2);
    kernels_agree(&text, 3);
}
