//! Exact DP on the DVG equals the true optimal Value, computed without the
//! DVG (thresholding + LTL model checking on the product with a tableau),
//! at every cell of random small grids for random formulas of the
//! decomposable class, with sparse (region) and dense (distance)
//! propositions.

mod common;

use common::formulas::decomposable;
use common::ground_truth::optimal_values;
use common::lasso::APS;
use dvgc::solve::{solve, GridProblem};
use dvgc::spec::{print_formula, Formula};
use dvgc::Source;
use proptest::prelude::*;

#[derive(Clone, Debug)]
struct Grid {
    rows: Vec<String>,
    aps: Vec<String>,
}

/// Maps up to 6×7 (≤ 40 cells, border walls), walls and the three
/// propositions as regions or dense distance predicates.
fn grid() -> impl Strategy<Value = Grid> {
    (2usize..6, 2usize..7)
        .prop_flat_map(|(h, w)| {
            (
                Just((h, w)),
                prop::collection::vec(prop::sample::select(vec!['.', '.', '.', '.', '#', 'a', 'b', 'c']), h * w),
                prop::collection::vec((0u8..3, 0..h, 0..w), 3),
            )
        })
        .prop_map(|((h, w), mut cells, ap_kinds)| {
            let mut aps = Vec::new();
            for (i, &(kind, r, c)) in ap_kinds.iter().enumerate() {
                let name = APS[i];
                let letter = name.chars().next().unwrap();
                aps.push(match kind {
                    0 => {
                        if !cells.contains(&letter) {
                            // Overwrite a cell that holds no region letter.
                            let start = r * w + c;
                            if let Some(k) = (0..h * w)
                                .map(|k| (start + k) % (h * w))
                                .find(|&k| !cells[k].is_ascii_alphabetic())
                            {
                                cells[k] = letter;
                            }
                        }
                        format!("ap {name} = region(\"{letter}\")")
                    }
                    1 => format!("ap {name} = 0.4 * dist(cell, [{}, {}]) - 0.6", r + 1, c + 1),
                    _ => format!("ap {name} = 0.6 - 0.4 * dist(cell, [{}, {}])", r + 1, c + 1),
                });
            }
            if !cells.iter().any(|&c| c != '#') {
                cells[0] = '.';
            }
            let mut rows = vec!["#".repeat(w + 2)];
            for r in 0..h {
                rows.push(format!("#{}#", cells[r * w..(r + 1) * w].iter().collect::<String>()));
            }
            rows.push("#".repeat(w + 2));
            Grid { rows, aps }
        })
}

fn spec_text(g: &Grid, f: &Formula) -> String {
    let map: String = g.rows.iter().map(|r| format!("    {r}\n")).collect();
    format!(
        "env grid {{\n  map = \"\"\"\n{map}  \"\"\"\n}}\n{}\nspec {}\n",
        g.aps.join("\n"),
        print_formula(f)
    )
}

fn check(g: &Grid, f: &Formula) -> Result<(), TestCaseError> {
    let text = spec_text(g, f);
    let (spec, dvg) = dvgc::spec_to_dvg(&Source::new("random.tl", text.clone()))
        .map_err(|e| TestCaseError::fail(format!("{}\n{text}", e.render())))?;
    let problem = GridProblem::from_spec(&spec).unwrap();
    let sol = solve(&dvg, &problem, 1.0).unwrap();
    let truth = optimal_values(&spec.formula, &APS, problem.world.transitions(), &problem.ap_values);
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

#[test]
fn shipped_grid_specs_equal_ground_truth() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../specs");
    for name in ["two_goals.tl", "grid_reach_until.tl", "grid_patrol.tl"] {
        let text = std::fs::read_to_string(format!("{dir}/{name}")).unwrap();
        let (spec, dvg) = dvgc::spec_to_dvg(&Source::new(name, text)).unwrap();
        let problem = GridProblem::from_spec(&spec).unwrap();
        let sol = solve(&dvg, &problem, 1.0).unwrap();
        let names = spec.ap_names();
        let truth = optimal_values(&spec.formula, &names, problem.world.transitions(), &problem.ap_values);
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
