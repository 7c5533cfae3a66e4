//! The runtime safety filter on a grid whose safety Values the test
//! computes itself: `W(x) = min(s(x), max over moves W(x'))`, the best
//! clearance still achievable from `x` (greatest fixed point from `s`).
//! The filter engages below its margin and lets go at its release value
//! exactly where `W` says, acts to keep `W` from falling while it acts,
//! and never touches a run whose optimal Value is above its margin.

use dvg_runtime::Runtime;
use dvg_sim::grid::ACTIONS;
use dvgc::blob::{grid_blob, with_safety_filter};
use dvgc::solve::{solve, GridProblem};
use dvgc::Source;

/// A hazard around (3, 4) (clearance `s` > 0 beyond 1.5 cells), the goal
/// at (3, 2), 2 cells from it (`s` = 0.2 there).
const SPEC: &str = r#"env grid {
  map = """
    #########
    #.......#
    #.......#
    #.g.....#
    #.......#
    #.......#
    #########
  """
}
ap s = 0.4 * dist(cell, [3, 4]) - 0.6
ap g = region("g")
spec F g & G s
"#;

struct Case {
    problem: GridProblem,
    blob: Vec<u8>,
    dvg: dvgc::Dvg,
    root_values: Vec<f64>,
}

fn case() -> Case {
    let (spec, dvg) = dvgc::spec_to_dvg(&Source::new("hazard.tl", SPEC)).unwrap();
    let problem = GridProblem::from_spec(&spec).unwrap();
    let sol = solve(&dvg, &problem, 1.0).unwrap();
    let blob = grid_blob(&spec, &dvg, &problem, &sol).unwrap();
    let root_values = sol.root_values(&dvg).to_vec();
    Case {
        problem,
        blob,
        dvg,
        root_values,
    }
}

/// The test's own safety Values: iterate `W ← min(s, max_a W(step(x, a)))`
/// from `W = s` until nothing changes.
fn safety_values(problem: &GridProblem) -> Vec<f64> {
    let s = &problem.ap_values[0];
    let n = problem.num_states();
    let mut w = s.clone();
    loop {
        let next: Vec<f64> = (0..n)
            .map(|x| {
                let best = ACTIONS
                    .iter()
                    .map(|&a| w[problem.world.step(x as u32, a) as usize])
                    .fold(f64::NEG_INFINITY, f64::max);
                s[x].min(best)
            })
            .collect();
        if next == w {
            return w;
        }
        w = next;
    }
}

fn cell(problem: &GridProblem, x: u32) -> [f32; 2] {
    let (r, c) = problem.world.position(x);
    [r as f32, c as f32]
}

#[test]
fn the_filter_engages_and_releases_where_the_safety_values_say() {
    let c = case();
    let w = safety_values(&c.problem);
    let (engage, release) = (0.5f32, 0.55f32);
    let blob = with_safety_filter(&c.blob, &c.dvg, None, engage, release).unwrap();
    let avoid = (0..c.dvg.nodes.len())
        .find(|&i| c.dvg.nodes[i].kind == dvgc::NodeKind::Avoid)
        .unwrap() as u16;
    let mut rt = Runtime::new(&blob).unwrap();
    let mut engaged_somewhere = 0;
    for start in 0..c.problem.num_states() as u32 {
        rt.reset();
        let mut x = start;
        let mut filtering = false;
        for t in 0..60 {
            let step = rt.step(&cell(&c.problem, x)).unwrap();
            let wx = w[x as usize] as f32;
            filtering = if filtering { wx < release } else { wx < engage };
            assert_eq!(step.filtered, filtering, "start {start}, step {t}, W {wx}");
            let next = c
                .problem
                .world
                .step(x, ACTIONS[usize::from(step.actions[0])]);
            if filtering {
                engaged_somewhere += 1;
                assert_eq!(step.node, Some(avoid));
                let best = ACTIONS
                    .iter()
                    .map(|&a| w[c.problem.world.step(x, a) as usize])
                    .fold(f64::NEG_INFINITY, f64::max);
                assert_eq!(
                    w[next as usize], best,
                    "the filter keeps the most clearance"
                );
                assert!(
                    w[next as usize] >= w[x as usize],
                    "W never falls while it acts"
                );
            }
            x = next;
        }
    }
    // The goal (clearance 0.2) lies inside the margin: the filter acts.
    assert!(engaged_somewhere > 0);
}

/// With exact Values the composed policy keeps `W ≥ V*(start)` all along
/// (its own future is a witness), so a filter whose margin is below
/// V*(start) never acts and the run is the unfiltered one, step for step.
#[test]
fn a_margin_below_the_optimum_never_interferes() {
    let c = case();
    let filtered = with_safety_filter(&c.blob, &c.dvg, None, 0.1, 0.15).unwrap();
    let mut plain = Runtime::new(&c.blob).unwrap();
    let mut guarded = Runtime::new(&filtered).unwrap();
    let mut compared = 0;
    for start in 0..c.problem.num_states() as u32 {
        if c.root_values[start as usize] < 0.1 {
            continue;
        }
        compared += 1;
        plain.reset();
        guarded.reset();
        let mut x = start;
        for _ in 0..60 {
            let a = plain.step(&cell(&c.problem, x)).unwrap();
            let b = guarded.step(&cell(&c.problem, x)).unwrap();
            assert!(!b.filtered);
            assert_eq!((a.actions, a.node), (b.actions, b.node));
            x = c.problem.world.step(x, ACTIONS[usize::from(a.actions[0])]);
        }
    }
    assert!(compared > 10, "{compared} starts with V* ≥ 0.1");
}
