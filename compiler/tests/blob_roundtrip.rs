//! compile → blob → `Runtime`: rollouts through the no_std runtime equal the
//! DP rollouts (same actions, same nodes, same robustness) from every start
//! of every shipped grid spec and of random grids.

mod common;

use common::formulas::{any_formula, decomposable, scoped_pattern};
use common::grids::{grid, spec_text};
use common::lasso::APS;
use dvg_runtime::{FaultKind, Runtime};
use dvgc::blob::grid_blob;
use dvgc::logic::robustness::{on_lasso, Lasso};
use dvgc::solve::policy::rollout;
use dvgc::solve::{solve, GridProblem};
use dvgc::Source;
use proptest::prelude::*;

fn round_trip(name: &str, text: &str) -> Result<(), String> {
    let (spec, dvg) = dvgc::spec_to_dvg(&Source::new(name, text)).map_err(|e| e.render())?;
    let problem = GridProblem::from_spec(&spec).unwrap();
    let sol = solve(&dvg, &problem, 1.0).unwrap();
    let blob = grid_blob(&spec, &dvg, &problem, &sol).unwrap();
    let flat = dvg.lower().unwrap();
    let mut rt = Runtime::new(&blob).map_err(|e| format!("{e:?}"))?;
    for start in 0..problem.num_states() as u32 {
        let dp = rollout(&dvg, &flat, &problem, &sol, start, 100_000).unwrap();
        rt.reset();
        let mut x = start;
        let mut states = Vec::new();
        for t in 0..dp.states.len() {
            let (r, c) = problem.world.position(x);
            let step = rt
                .step(&[r as f32, c as f32])
                .map_err(|f| format!("{f:?}"))?;
            if step.agent_actions() != [dp.actions[t] as u8] || step.node != dp.nodes[t] {
                return Err(format!(
                    "{name} from {:?}, step {t}: runtime {:?} node {:?}, DP {} node {:?}",
                    problem.world.position(start),
                    step.agent_actions(),
                    step.node,
                    dp.actions[t],
                    dp.nodes[t]
                ));
            }
            states.push(x);
            x = problem
                .world
                .step(x, dvg_sim::grid::ACTIONS[usize::from(step.actions[0])]);
        }
        let ap = |t: usize, ap: u32| problem.ap_values[ap as usize][states[t] as usize];
        let lasso = Lasso {
            len: states.len(),
            loop_start: dp.loop_start.unwrap(),
            ap: &ap,
        };
        let rho = on_lasso(&dvg.arena, dvg.formula, &lasso)[0];
        if Some(rho) != dp.robustness {
            return Err(format!("{name}: robustness {rho} vs {:?}", dp.robustness));
        }
    }
    Ok(())
}

#[test]
fn shipped_grid_specs_round_trip() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../specs");
    for name in [
        "two_goals.tl",
        "grid_reach_until.tl",
        "grid_patrol.tl",
        "grid_scoped.tl",
    ] {
        let text = std::fs::read_to_string(format!("{dir}/{name}")).unwrap();
        round_trip(name, &text).unwrap();
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 150, ..ProptestConfig::default() })]

    #[test]
    fn random_grids_round_trip(g in grid(), f in decomposable()) {
        round_trip("random.tl", &spec_text(&g, &f)).map_err(TestCaseError::fail)?;
    }

    /// Tableau groups: the runtime's ranked members on the blob's level
    /// codes switch exactly as the DP's ranked Values do.
    #[test]
    fn scoped_patterns_round_trip(g in grid(), f in scoped_pattern()) {
        round_trip("random.tl", &spec_text(&g, &f)).map_err(TestCaseError::fail)?;
    }

    #[test]
    fn any_formula_round_trips(g in grid(), f in any_formula(&APS, 4, 10)) {
        round_trip("random.tl", &spec_text(&g, &f)).map_err(TestCaseError::fail)?;
    }
}

#[test]
fn bad_states_fault_with_the_safe_action() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../specs/two_goals.tl"
    ))
    .unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&Source::new("t.tl", text)).unwrap();
    let problem = GridProblem::from_spec(&spec).unwrap();
    let sol = solve(&dvg, &problem, 1.0).unwrap();
    let blob = grid_blob(&spec, &dvg, &problem, &sol).unwrap();
    let mut rt = Runtime::new(&blob).unwrap();
    let cases: [(&[f32], FaultKind); 5] = [
        (
            &[1.0],
            FaultKind::WrongLength {
                expected: 2,
                got: 1,
            },
        ),
        (
            &[1.0, 2.0, 3.0],
            FaultKind::WrongLength {
                expected: 2,
                got: 3,
            },
        ),
        (&[f32::NAN, 1.0], FaultKind::NotFinite),
        (&[1.0, f32::INFINITY], FaultKind::NotFinite),
        (&[0.0, 0.0], FaultKind::OutsideTask),
    ];
    for (state, kind) in cases {
        let f = rt.step(state).unwrap_err();
        assert_eq!(f.kind, kind, "{state:?}");
        assert_eq!(f.safe.agent_actions(), [0], "the safe action is stay");
    }
    assert_eq!(
        rt.step(&[-3.0, 1.0]).unwrap_err().kind,
        FaultKind::OutsideTask
    );
    assert_eq!(
        rt.step(&[1e9, 1.0]).unwrap_err().kind,
        FaultKind::OutsideTask
    );
    assert!(
        rt.step(&[1.0, 1.0]).is_ok(),
        "a good state after faults still works"
    );
}
