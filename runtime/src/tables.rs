//! The value-table oracle of grid tasks: exact DP Values and proposition
//! values as order-preserving codes, the transition table, and each node's
//! optimal action (with the progress tie-breaking already applied).

use crate::actions::ActionSet;
use crate::blob::GridTables;
use crate::executive::Oracle;
use crate::le;

/// A grid task's tables as an [`Oracle`] over state indices.
#[derive(Clone, Copy, Debug)]
pub struct TableOracle<'a> {
    t: GridTables<'a>,
}

impl<'a> TableOracle<'a> {
    /// Tables already validated by [`crate::blob::Blob::parse`].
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
