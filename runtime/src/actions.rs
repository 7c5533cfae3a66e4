//! What a per-agent action index commands: the one table that the
//! simulators, the trainer's evaluator, the Crazyflie app and host-run
//! agents all decode through, so that a policy flies the way it was trained.
//!
//! The blob names its [`ActionSet`]; [`ActionSet::direction`] turns an
//! action into a unit command in the world frame: `x` east, `y` north, each
//! component −1, 0 or +1. A grid map is printed with north up, so a grid
//! cell `(row, col)` sits at world `(col, −row)`: "up" (row − 1) is +y.
//! The continuous simulators multiply the direction by an agent's command
//! speed; the Crazyflie app by the speed it was built with.

use serde::{Deserialize, Serialize};

/// How a blob's per-agent action indices map to motion.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ActionSet {
    /// Grid worlds: stay, up, down, left, right (five actions).
    Grid,
    /// Continuous tasks: the 3 × 3 lattice of commands with `x` and `y` in
    /// {−1, 0, +1}; action `a` is `x = a mod 3 − 1`, `y = a div 3 − 1`
    /// (so 4 is "stay", 5 is +x, 7 is +y).
    Lattice,
}

/// World-frame unit commands of [`ActionSet::Grid`], by action.
const GRID: [[i8; 2]; 5] = [[0, 0], [0, 1], [0, -1], [-1, 0], [1, 0]];

/// World-frame unit commands of [`ActionSet::Lattice`], by action.
const LATTICE: [[i8; 2]; 9] = [
    [-1, -1],
    [0, -1],
    [1, -1],
    [-1, 0],
    [0, 0],
    [1, 0],
    [-1, 1],
    [0, 1],
    [1, 1],
];

impl ActionSet {
    /// Actions per agent.
    pub const fn count(self) -> u8 {
        self.table().len() as u8
    }

    /// The action that commands no motion (the safe action of a fault).
    pub const fn stay(self) -> u8 {
        match self {
            ActionSet::Grid => 0,
            ActionSet::Lattice => 4,
        }
    }

    /// The world-frame unit command `[x, y]` of `action`, `None` when the
    /// set has no such action.
    pub fn direction(self, action: u8) -> Option<[i8; 2]> {
        self.table().get(usize::from(action)).copied()
    }

    /// The grid move `(Δrow, Δcol)` of a grid action (`None` for another
    /// set or an action out of range).
    pub fn grid_delta(self, action: u8) -> Option<(i8, i8)> {
        match self {
            ActionSet::Grid => self.direction(action).map(|[x, y]| (y.saturating_neg(), x)),
            ActionSet::Lattice => None,
        }
    }

    const fn table(self) -> &'static [[i8; 2]] {
        match self {
            ActionSet::Grid => &GRID,
            ActionSet::Lattice => &LATTICE,
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::indexing_slicing, clippy::unwrap_used)]
    use super::*;

    /// The lattice convention written out by hand from its definition
    /// (`x = a mod 3 − 1`, `y = a div 3 − 1`), not from the table.
    #[test]
    fn lattice_is_x_minor_y_major() {
        let by_hand = [
            (0, [-1, -1]),
            (1, [0, -1]),
            (2, [1, -1]),
            (3, [-1, 0]),
            (4, [0, 0]),
            (5, [1, 0]),
            (6, [-1, 1]),
            (7, [0, 1]),
            (8, [1, 1]),
        ];
        for (a, d) in by_hand {
            assert_eq!(ActionSet::Lattice.direction(a), Some(d), "action {a}");
        }
        assert_eq!(ActionSet::Lattice.direction(9), None);
        assert_eq!(ActionSet::Lattice.count(), 9);
        assert_eq!(
            ActionSet::Lattice.direction(ActionSet::Lattice.stay()),
            Some([0, 0])
        );
    }

    #[test]
    fn grid_up_is_north_and_one_row_less() {
        let g = ActionSet::Grid;
        assert_eq!(g.count(), 5);
        assert_eq!(g.direction(g.stay()), Some([0, 0]));
        assert_eq!(g.grid_delta(1), Some((-1, 0)), "up");
        assert_eq!(g.grid_delta(2), Some((1, 0)), "down");
        assert_eq!(g.grid_delta(3), Some((0, -1)), "left");
        assert_eq!(g.grid_delta(4), Some((0, 1)), "right");
        assert_eq!(g.direction(1), Some([0, 1]), "up is +y");
        assert_eq!(g.direction(5), None);
        assert_eq!(ActionSet::Lattice.grid_delta(0), None);
    }
}
