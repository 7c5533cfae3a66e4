//! Helpers shared by the integration tests.
#![allow(dead_code)]

pub mod formulas;
pub mod grids;
pub mod ground_truth;
pub mod lasso;

use dvgc::{Dvg, NodeKind, Source, SpecError};

/// A grid spec whose map has regions `a`..`e`, with `ap x = region("x")`
/// for each, and the given formula.
pub fn grid_spec(formula: &str) -> String {
    format!(
        "env grid {{\n  map = \"\"\"\n    #######\n    #a.b.c#\n    #.d.e.#\n    #######\n  \"\"\"\n}}\n\
         ap a = region(\"a\")\nap b = region(\"b\")\nap c = region(\"c\")\n\
         ap d = region(\"d\")\nap e = region(\"e\")\nspec {formula}\n"
    )
}

/// A double-integrator spec declaring propositions `g0..g{n-1}` and `w`.
pub fn many_ap_spec(n: usize, formula: &str) -> String {
    let mut s = format!("env double_int {{ targets = {n} }}\nap w = obstacles\n");
    for j in 0..n {
        s.push_str(&format!("ap g{j} = target{j}\n"));
    }
    s.push_str(&format!("spec {formula}\n"));
    s
}

pub fn dvg_of(text: &str) -> Result<Dvg, SpecError> {
    dvgc::spec_to_dvg(&Source::new("test.tl", text)).map(|(_, d)| d)
}

pub fn counts(d: &Dvg) -> (usize, usize, usize) {
    (
        d.count(NodeKind::Avoid),
        d.count(NodeKind::ReachAvoid),
        d.count(NodeKind::ReachAvoidLoop),
    )
}
