//! Random small grid worlds (≤ 40 cells) with propositions `a`, `b`, `c`
//! as regions or dense distance predicates.

use super::lasso::APS;
use dvgc::spec::{print_formula, Formula};
use proptest::prelude::*;

#[derive(Clone, Debug)]
pub struct Grid {
    pub rows: Vec<String>,
    pub aps: Vec<String>,
}

/// Maps up to 6×7 (≤ 40 cells, border walls), walls and the three
/// propositions as regions or dense distance predicates.
pub fn grid() -> impl Strategy<Value = Grid> {
    (2usize..6, 2usize..7)
        .prop_flat_map(|(h, w)| {
            (
                Just((h, w)),
                prop::collection::vec(
                    prop::sample::select(vec!['.', '.', '.', '.', '#', 'a', 'b', 'c']),
                    h * w,
                ),
                prop::collection::vec((0u8..3, 0..h, 0..w), 3),
            )
        })
        .prop_map(|((h, w), mut cells, ap_kinds)| {
            let required: Vec<char> = ap_kinds
                .iter()
                .enumerate()
                .filter(|(_, k)| k.0 == 0)
                .map(|(i, _)| APS[i].chars().next().unwrap())
                .collect();
            let mut aps = Vec::new();
            for (i, &(kind, r, c)) in ap_kinds.iter().enumerate() {
                let name = APS[i];
                let letter = name.chars().next().unwrap();
                aps.push(match kind {
                    0 => {
                        if !cells.contains(&letter) {
                            // Overwrite a cell whose letter is not required
                            // or is also elsewhere (with ≥ 4 cells and 3
                            // letters one exists), so every required letter
                            // stays on the map.
                            let start = r * w + c;
                            let spare = |k: usize, cells: &[char]| {
                                !required.contains(&cells[k])
                                    || cells.iter().filter(|&&x| x == cells[k]).count() > 1
                            };
                            if let Some(k) = (0..h * w)
                                .map(|k| (start + k) % (h * w))
                                .find(|&k| spare(k, &cells))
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
                rows.push(format!(
                    "#{}#",
                    cells[r * w..(r + 1) * w].iter().collect::<String>()
                ));
            }
            rows.push("#".repeat(w + 2));
            Grid { rows, aps }
        })
}

pub fn spec_text(g: &Grid, f: &Formula) -> String {
    let map: String = g.rows.iter().map(|r| format!("    {r}\n")).collect();
    format!(
        "env grid {{\n  map = \"\"\"\n{map}  \"\"\"\n}}\n{}\nspec {}\n",
        g.aps.join("\n"),
        print_formula(f)
    )
}
