//! The outputs of `dvgc solve`: the JSON document of docs/solve.md and a
//! plain-text table of the root Value over the map.

use std::fmt::Write as _;

use serde_json::{json, Value};

use super::{GridProblem, Solution};
use crate::dvg::Dvg;

/// `{ gamma, states, root, value, nodes: [{ id, kind, formula, children, values }] }`.
pub fn solution_json(dvg: &Dvg, problem: &GridProblem, sol: &Solution) -> Value {
    let states: Vec<Value> = (0..problem.num_states() as u32)
        .map(|s| {
            let (r, c) = problem.world.position(s);
            json!([r, c])
        })
        .collect();
    let nodes: Vec<Value> = dvg
        .nodes
        .iter()
        .map(|n| {
            json!({
                "id": n.id.to_string(),
                "kind": n.kind.name(),
                "formula": dvg.arena.print(n.formula),
                "children": n.children.iter().map(|c| c.to_string()).collect::<Vec<_>>(),
                "values": sol.values[n.id.index()],
            })
        })
        .collect();
    json!({
        "gamma": sol.gamma,
        "states": states,
        "root": dvg.root.to_string(),
        "value": sol.root_values(dvg),
        "nodes": nodes,
    })
}

/// The root Value on the map, walls as `#`.
pub fn value_table(dvg: &Dvg, problem: &GridProblem, sol: &Solution) -> String {
    let map = &problem.world.map;
    let values = sol.root_values(dvg);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "V*[{}] (gamma {}), rows 0..{}, columns 0..{}:",
        dvg.arena.print(dvg.formula),
        sol.gamma,
        map.rows,
        map.cols
    );
    for r in 0..map.rows {
        for c in 0..map.cols {
            match problem.world.state_at(r, c) {
                Some(s) => {
                    let _ = write!(out, "{:>7.3}", values[s as usize]);
                }
                None => out.push_str("      #"),
            }
        }
        out.push('\n');
    }
    out
}
