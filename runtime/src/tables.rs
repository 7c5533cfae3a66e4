//! The value-table oracle of grid tasks: exact DP Values and proposition
//! values as order-preserving codes, the transition table, and each node's
//! optimal action (with the progress tie-breaking already applied).

use serde::{Deserialize, Serialize};

use crate::actions::ActionSet;
use crate::executive::Oracle;
use crate::graph::Graph;
use crate::le;

/// A grid task's tables. Values and proposition values are stored as
/// order-preserving codes (the rank of the value among all distinct values
/// of the task), so every comparison the executive makes is exact; `levels`
/// maps codes back to values for display.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridTables<'a> {
    pub rows: u16,
    pub cols: u16,
    pub states: u16,
    /// `u16` per map cell (row-major): its state, or `0xFFFF` for a wall.
    pub cells: &'a [u8],
    /// `u16` per state and action: the successor.
    pub next: &'a [u8],
    /// `f32` per code, non-decreasing.
    pub levels: &'a [u8],
    /// `u16` code per node and state (`[node][state]`).
    pub values: &'a [u8],
    /// `u16` code per proposition and state.
    pub props: &'a [u8],
    /// `u8` action per node and state: the node's own optimal action.
    pub policy: &'a [u8],
}

/// A grid table (named) has the wrong size or a bad entry.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TableError(pub &'static str);

impl GridTables<'_> {
    /// Checks every table against the graph: sizes, state indices below
    /// `states`, levels finite and non-decreasing, codes below the number
    /// of levels, actions in the grid's set.
    pub fn validate(&self, g: &Graph) -> Result<(), TableError> {
        let t = self;
        let bad = TableError;
        let states = usize::from(t.states);
        let cells = usize::from(t.rows)
            .checked_mul(usize::from(t.cols))
            .ok_or(bad("cells"))?;
        if states == 0 || states >= usize::from(u16::MAX) {
            return Err(bad("states"));
        }
        if t.cells.len() != cells.checked_mul(2).ok_or(bad("cells"))? {
            return Err(bad("cells"));
        }
        for i in 0..cells {
            let s = le::u16_item(t.cells, i).ok_or(bad("cells"))?;
            if s != u16::MAX && usize::from(s) >= states {
                return Err(bad("cells"));
            }
        }
        // states < 2^16, so these products cannot overflow a usize.
        let transitions = states.saturating_mul(usize::from(ActionSet::Grid.count()));
        if t.next.len() != transitions.saturating_mul(2) {
            return Err(bad("next"));
        }
        for i in 0..transitions {
            if usize::from(le::u16_item(t.next, i).ok_or(bad("next"))?) >= states {
                return Err(bad("next"));
            }
        }
        if t.levels.is_empty()
            || t.levels.len() % 4 != 0
            || t.levels.len() / 4 > usize::from(u16::MAX)
        {
            return Err(bad("levels"));
        }
        let n_levels = t.levels.len() / 4;
        let mut last = f32::NEG_INFINITY;
        for i in 0..n_levels {
            let v = le::f32_item(t.levels, i).ok_or(bad("levels"))?;
            if !v.is_finite() || v < last {
                return Err(bad("levels"));
            }
            last = v;
        }
        let codes = |table: &[u8], rows: usize, name: &'static str| -> Result<(), TableError> {
            if table.len()
                != rows
                    .checked_mul(states.saturating_mul(2))
                    .ok_or(bad(name))?
            {
                return Err(bad(name));
            }
            for i in 0..rows.saturating_mul(states) {
                if usize::from(le::u16_item(table, i).ok_or(bad(name))?) >= n_levels {
                    return Err(bad(name));
                }
            }
            Ok(())
        };
        codes(t.values, g.num_nodes(), "values")?;
        codes(t.props, usize::from(g.num_props()), "props")?;
        if t.policy.len() != g.num_nodes().saturating_mul(states)
            || t.policy.iter().any(|&a| a >= ActionSet::Grid.count())
        {
            return Err(bad("policy"));
        }
        Ok(())
    }
}

/// A grid task's tables as an [`Oracle`] over state indices.
#[derive(Clone, Copy, Debug)]
pub struct TableOracle<'a> {
    t: GridTables<'a>,
}

impl<'a> TableOracle<'a> {
    /// Tables already validated by [`GridTables::validate`].
    pub fn new(t: GridTables<'a>) -> Self {
        TableOracle { t }
    }

    fn states(&self) -> usize {
        usize::from(self.t.states)
    }

    /// The state of a map cell, `None` for walls and outside the map.
    pub fn state_at(&self, row: usize, col: usize) -> Option<u16> {
        if row >= usize::from(self.t.rows) || col >= usize::from(self.t.cols) {
            return None;
        }
        let s = le::u16_item(
            self.t.cells,
            row.checked_mul(usize::from(self.t.cols))?
                .checked_add(col)?,
        )?;
        (s != u16::MAX).then_some(s)
    }

    /// The value a code stands for.
    pub fn level(&self, code: u16) -> f32 {
        le::f32_item(self.t.levels, usize::from(code)).unwrap_or(f32::NAN)
    }

    fn code(table: &[u8], row: u16, states: usize, x: u16) -> u16 {
        usize::from(row)
            .checked_mul(states)
            .and_then(|i| i.checked_add(usize::from(x)))
            .and_then(|i| le::u16_item(table, i))
            .unwrap_or(0)
    }
}

impl Oracle for TableOracle<'_> {
    type State = u16;
    type Value = u16;

    /// The code of the largest level not above `c` (constants are ±1,
    /// which the compiler always puts among the levels).
    fn constant(&self, c: f32) -> u16 {
        let n = self.t.levels.len() / 4;
        let (mut lo, mut hi) = (0usize, n);
        while lo < hi {
            let mid = lo.saturating_add(hi.saturating_sub(lo) / 2);
            if le::f32_item(self.t.levels, mid).is_some_and(|v| v <= c) {
                lo = mid.saturating_add(1);
            } else {
                hi = mid;
            }
        }
        u16::try_from(lo.saturating_sub(1)).unwrap_or(0)
    }

    /// The code of the first level equal to `v`'s (levels repeat where
    /// tableau groups' ranks order equal Values).
    fn floor(&self, v: u16) -> u16 {
        let Some(level) = le::f32_item(self.t.levels, usize::from(v)) else {
            return v;
        };
        let (mut lo, mut hi) = (0usize, usize::from(v));
        while lo < hi {
            let mid = lo.saturating_add(hi.saturating_sub(lo) / 2);
            if le::f32_item(self.t.levels, mid).is_some_and(|l| l < level) {
                lo = mid.saturating_add(1);
            } else {
                hi = mid;
            }
        }
        u16::try_from(lo).unwrap_or(v)
    }

    /// The next code: levels are distinct and sorted by Value, then rank.
    /// Past the last code nothing reaches it, as nothing ranks above.
    fn above(&self, v: u16) -> u16 {
        v.saturating_add(1)
    }

    fn prop(&self, prop: u16, x: &u16) -> u16 {
        Self::code(self.t.props, prop, self.states(), *x)
    }

    fn value(&self, node: u16, x: &u16) -> u16 {
        Self::code(self.t.values, node, self.states(), *x)
    }

    fn actions(&self) -> u16 {
        u16::from(ActionSet::Grid.count())
    }

    fn successor(&self, x: &u16, action: u16) -> Option<u16> {
        if action >= u16::from(ActionSet::Grid.count()) {
            return None;
        }
        let i = usize::from(*x)
            .checked_mul(usize::from(ActionSet::Grid.count()))?
            .checked_add(usize::from(action))?;
        le::u16_item(self.t.next, i)
    }

    fn policy(&self, node: u16, x: &u16) -> u16 {
        usize::from(node)
            .checked_mul(self.states())
            .and_then(|i| i.checked_add(usize::from(*x)))
            .and_then(|i| self.t.policy.get(i).copied())
            .map_or(0, u16::from)
    }
}
