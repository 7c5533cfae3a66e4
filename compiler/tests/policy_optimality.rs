//! The composed policy is optimal: from every start, the executive's
//! rollout on the exact DP Values closes a lasso whose robustness
//! (evaluated from the definitions, on the original formula) equals
//! V*(start).

mod common;

use common::formulas::{any_formula, decomposable, scoped_pattern};
use common::grids::{grid, spec_text, Grid};
use common::lasso::APS;
use common::lasso::{rho, Lasso};
use dvgc::solve::policy::rollout;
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
    let flat = dvg.lower().unwrap();
    for start in 0..problem.num_states() as u32 {
        let r = rollout(&dvg, &flat, &problem, &sol, start, 100_000)
            .map_err(|e| TestCaseError::fail(format!("fault {e:?}\n{text}")))?;
        let loop_start = r.loop_start.expect("grid rollouts close a lasso");
        let values = r
            .states
            .iter()
            .map(|&s| [0, 1, 2].map(|ap| problem.ap_values[ap][s as usize]))
            .collect();
        let achieved = rho(f, &Lasso { loop_start, values })[0];
        let v = sol.root_values(&dvg)[start as usize];
        prop_assert_eq!(
            achieved,
            v,
            "from {:?}: path {:?} nodes {:?}\n{}\n{}",
            problem.world.position(start),
            r.states
                .iter()
                .map(|&s| problem.world.position(s))
                .collect::<Vec<_>>(),
            r.nodes,
            text,
            dvg.to_text()
        );
        prop_assert_eq!(
            r.robustness,
            Some(v),
            "the rollout reports what it achieved"
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn composed_policy_achieves_the_optimal_value_from_every_start(g in grid(), f in decomposable()) {
        check(&g, &f)?;
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    /// Through tableau groups too: the executive follows the members'
    /// transitions by their progress ranks and never postpones an until
    /// forever.
    #[test]
    fn composed_policy_is_optimal_on_scoped_patterns(g in grid(), f in scoped_pattern()) {
        check(&g, &f)?;
    }

    /// Any formula that compiles.
    #[test]
    fn composed_policy_is_optimal_on_any_formula(g in grid(), f in any_formula(&APS, 4, 10)) {
        let text = spec_text(&g, &f);
        match dvgc::spec_to_dvg(&Source::new("random.tl", text)) {
            Err(e) if e.kind == dvgc::spec::ErrorKind::TooLarge => {}
            _ => check(&g, &f)?,
        }
    }
}
