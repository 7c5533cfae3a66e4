//! Grid worlds: a map of walls, free cells and lettered regions; states are
//! the free cells in row-major order; five deterministic actions, and a move
//! into a wall or off the map stays put.

use dvg_runtime::actions::ActionSet;

/// One cell of a grid map.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Cell {
    Wall,
    /// A free cell, in the region of that letter if any.
    Free(Option<char>),
}

/// A grid world's map: `#` walls, `.` free cells, letters regions.
#[derive(Clone, Debug, PartialEq)]
pub struct GridMap {
    pub rows: usize,
    pub cols: usize,
    /// Row-major, `rows * cols` cells.
    pub cells: Vec<Cell>,
}

impl GridMap {
    /// The cell at `(row, col)`; outside the map is a wall.
    pub fn cell(&self, row: usize, col: usize) -> Cell {
        if row < self.rows && col < self.cols {
            self.cells[row * self.cols + col]
        } else {
            Cell::Wall
        }
    }

    /// Region letters present on the map, sorted.
    pub fn regions(&self) -> Vec<char> {
        let mut letters: Vec<char> = self
            .cells
            .iter()
            .filter_map(|c| match c {
                Cell::Free(Some(l)) => Some(*l),
                _ => None,
            })
            .collect();
        letters.sort_unstable();
        letters.dedup();
        letters
    }
}

/// The five actions, in this order everywhere (tables, blobs, rollouts).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Action {
    Stay,
    Up,
    Down,
    Left,
    Right,
}

pub const ACTIONS: [Action; 5] = [
    Action::Stay,
    Action::Up,
    Action::Down,
    Action::Left,
    Action::Right,
];

impl Action {
    pub fn name(self) -> &'static str {
        match self {
            Action::Stay => "stay",
            Action::Up => "up",
            Action::Down => "down",
            Action::Left => "left",
            Action::Right => "right",
        }
    }

    /// The move `(Δrow, Δcol)`, as the runtime's [`ActionSet::Grid`] table
    /// has it (the table the blob names and the Crazyflie app flies).
    fn delta(self) -> (isize, isize) {
        let (dr, dc) = ActionSet::Grid.grid_delta(self as u8).unwrap_or((0, 0));
        (isize::from(dr), isize::from(dc))
    }
}

/// Index of a state (a free cell) of a [`GridWorld`].
pub type State = u32;

/// A grid world with its transition table.
#[derive(Clone, Debug)]
pub struct GridWorld {
    pub map: GridMap,
    /// `(row, col)` of each state, row-major.
    positions: Vec<(u32, u32)>,
    /// State of each cell, `u32::MAX` for walls.
    state_of: Vec<u32>,
    /// Successor of each state under each action of [`ACTIONS`].
    next: Vec<[State; 5]>,
}

impl GridWorld {
    pub fn new(map: GridMap) -> Self {
        let mut positions = Vec::new();
        let mut state_of = vec![u32::MAX; map.rows * map.cols];
        for r in 0..map.rows {
            for c in 0..map.cols {
                if map.cell(r, c) != Cell::Wall {
                    state_of[r * map.cols + c] = positions.len() as u32;
                    positions.push((r as u32, c as u32));
                }
            }
        }
        let mut world = GridWorld {
            map,
            positions,
            state_of,
            next: Vec::new(),
        };
        world.next = (0..world.positions.len() as State)
            .map(|s| ACTIONS.map(|a| world.move_from(s, a)))
            .collect();
        world
    }

    fn move_from(&self, s: State, a: Action) -> State {
        let (r, c) = self.positions[s as usize];
        let (dr, dc) = a.delta();
        let (nr, nc) = (r as isize + dr, c as isize + dc);
        if nr < 0 || nc < 0 {
            return s;
        }
        self.state_at(nr as usize, nc as usize).unwrap_or(s)
    }

    pub fn num_states(&self) -> usize {
        self.positions.len()
    }

    /// `(row, col)` of a state.
    pub fn position(&self, s: State) -> (usize, usize) {
        let (r, c) = self.positions[s as usize];
        (r as usize, c as usize)
    }

    /// The state at a free cell, `None` on walls and off the map.
    pub fn state_at(&self, row: usize, col: usize) -> Option<State> {
        if row >= self.map.rows || col >= self.map.cols {
            return None;
        }
        let s = self.state_of[row * self.map.cols + col];
        (s != u32::MAX).then_some(s)
    }

    /// The deterministic successor.
    pub fn step(&self, s: State, a: Action) -> State {
        self.next[s as usize][a as usize]
    }

    /// Successors of every state, indexed `[state][action]`.
    pub fn transitions(&self) -> &[[State; 5]] {
        &self.next
    }

    /// The region letter of a state's cell, if any.
    pub fn region(&self, s: State) -> Option<char> {
        let (r, c) = self.position(s);
        match self.map.cell(r, c) {
            Cell::Free(l) => l,
            Cell::Wall => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn world(rows: &[&str]) -> GridWorld {
        let cols = rows[0].len();
        let cells = rows
            .iter()
            .flat_map(|r| {
                r.chars().map(|c| match c {
                    '#' => Cell::Wall,
                    '.' => Cell::Free(None),
                    l => Cell::Free(Some(l)),
                })
            })
            .collect();
        GridWorld::new(GridMap {
            rows: rows.len(),
            cols,
            cells,
        })
    }

    #[test]
    fn states_are_free_cells_row_major() {
        let w = world(&["#a.", ".#b"]);
        assert_eq!(w.num_states(), 4);
        assert_eq!(w.position(0), (0, 1));
        assert_eq!(w.position(2), (1, 0));
        assert_eq!(w.region(3), Some('b'));
        assert_eq!(w.state_at(0, 0), None);
    }

    #[test]
    fn walls_and_edges_stay_put() {
        let w = world(&["#a.", ".#b"]);
        let a = w.state_at(0, 1).unwrap();
        assert_eq!(w.step(a, Action::Left), a, "wall to the left");
        assert_eq!(w.step(a, Action::Up), a, "edge above");
        assert_eq!(w.step(a, Action::Down), a, "wall below");
        assert_eq!(w.step(a, Action::Right), w.state_at(0, 2).unwrap());
        let b = w.state_at(1, 2).unwrap();
        assert_eq!(w.step(b, Action::Up), w.state_at(0, 2).unwrap());
        assert_eq!(w.step(b, Action::Stay), b);
    }
}
