//! Node-relative views of the state vector: each DVG node's networks read
//! the signals of its own goal and of the goals just after it, not the
//! whole state.
//!
//! A network input of the whole state grows with the task: a depth-128
//! chain of the double integrator has 128 targets of 4 numbers each, so
//! the state and the node one-hot make 649 inputs — past the runtime's
//! 256-wide layers (`dvg_runtime::networks::MAX_WIDTH`, the int16
//! activations live on the drone's stack). A node of a chain only needs
//! its own target and the next one (the successor's Value carries the
//! rest), so its view is
//!
//! - the *context*: every signal that is not a goal's, in the schema's
//!   order (the agents' own state, the obstacles' distance, the safety
//!   predicates);
//! - then *slots*, one per goal the node reads: first the goals of its
//!   own reach, then those of the nodes its reach reads (its children,
//!   in order of use), each slot a goal's signals in the schema's order,
//!   padded to the widest goal with [`PAD`] (read as 0).
//!
//! Signals are grouped into goals by their name's first token (up to the
//! first `.` or `_`: `target3.center`, `target3` and `target3_dense` are
//! the goal `target3`). A token is a goal when a reach proposition reads
//! one of its numbers (by the propositions' programs, `vm::for_each_load`)
//! and no safety (avoid) proposition does, and it does not name a team
//! member (`agent<k>`, `herder<k>`: the agents' state is context). So at
//! depth 128 every node reads 8 context numbers and 2 slots of 4, 16 in
//! all, and the input is 16 + 129 wide; and slot 0 is "my target" at every
//! node, so what one node learns about flying to its target is in the
//! inputs every node reads. The node one-hot stays beside the view.
//!
//! After the view comes a *landmark code*: each agent's distance to the
//! 16 points of a 4 × 4 grid over the arena (centres at ±0.25 and ±0.75
//! of the half-width the position's input scale implies), less half that
//! half-width, so the inputs are about centred (−0.5 to 2 once scaled;
//! left uncentred, 0 to 2.5, the depth-4 chain did not learn in 5 M
//! steps where the centred code learns in 2 M). The whole
//! state carries every target's distance-shaped dense predicate, so a
//! network reading it sees where the agent is through 16–128 smooth
//! functions of position; a view keeps two, and a network then learns
//! Values that bend around the boxes from raw coordinates alone. On the
//! development runs of docs/train.md ("Node views") the code brings the
//! depth-4 chain's first success from 5.5 M steps back to the whole
//! state's 2.0 M, and learns the depth-16 seed the view alone does not
//! learn in 10 M steps. The grid needs the positions' scales: views built
//! without scales (random networks) have no code.
//!
//! A view is a `nodes × width` table of state indices and a list of
//! landmarks; the compiler writes both into the blob, the runtime
//! (`dvg_runtime::networks`) gathers and computes the inputs from them,
//! the trainer through [`NodeViews::write`].

use super::props::{ap_program, StateLayout};
use super::views::MEMBER_PREFIXES;
use crate::dvg::{Dvg, VExpr};
use crate::logic::{Arena, Fid, Node};
use crate::spec::Spec;

/// The index of a padding slot: the input reads 0 (the runtime's).
pub use dvg_runtime::networks::PAD;

/// Why a spec's nodes have no views.
#[derive(Clone, Debug, thiserror::Error, PartialEq, Eq)]
pub enum NodeViewError {
    #[error("no reach proposition reads a goal's signals (a signal group that no safety proposition reads and that is not an agent's), so every node would read the same view; leave `node_views` off")]
    NoGoals,
    #[error("the state's {0} numbers outgrow the views' 16-bit indices")]
    TooWide(usize),
    #[error("goals `{0}` and `{1}` share a slot but their signals are scaled differently (a position where a predicate is); node views need goals of one shape")]
    Scales(String, String),
    #[error("proposition `{0}`: {1}")]
    Proposition(String, String),
}

/// Every node's view: `nodes × width` state indices ([`PAD`]: 0), then
/// the landmark code every node reads.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct NodeViews {
    nodes: usize,
    /// The view's numbers per node ([`Self::width`] adds the code's).
    width: usize,
    index: Vec<u16>,
    #[serde(default)]
    landmarks: Vec<Landmark>,
}

/// One input of the landmark code: the distance from the position whose
/// x is state number `at` (y at `at + 1`) to `centre`, less `radius`, in
/// the state's units.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Landmark {
    pub at: u16,
    pub centre: [f32; 2],
    pub radius: f32,
}

/// The landmark grid on each axis, in units of the arena's half-width
/// (the inverse of a position's input scale).
const LANDMARK_GRID: [f32; 4] = [-0.75, -0.25, 0.25, 0.75];

impl Landmark {
    /// The input at the state `sig` (0 where the position is missing).
    fn distance(&self, sig: &[f32]) -> f32 {
        let at = usize::from(self.at);
        let (x, y) = (sig.get(at), sig.get(at + 1));
        let (dx, dy) = (
            x.map_or(0.0, |x| x - self.centre[0]),
            y.map_or(0.0, |y| y - self.centre[1]),
        );
        (dx * dx + dy * dy).sqrt() - self.radius
    }
}

/// The landmark code of the team members' positions (`<member>.pos`, two
/// numbers scaled alike): the grid's 16 points for each; none without
/// scales.
fn landmarks_of(layout: &StateLayout, scales: &[f32]) -> Vec<Landmark> {
    let mut out = Vec::new();
    for (name, start, width) in &layout.signals {
        let member_position =
            *width == 2 && is_member(token(name)) && name.strip_suffix(".pos") == Some(token(name));
        let (Some(&sx), Some(&sy)) = (scales.get(*start), scales.get(start + 1)) else {
            continue;
        };
        if !member_position || sx != sy || !(sx.is_finite() && sx > 0.0) {
            continue;
        }
        for &gy in &LANDMARK_GRID {
            for &gx in &LANDMARK_GRID {
                out.push(Landmark {
                    at: *start as u16,
                    centre: [gx / sx, gy / sx],
                    radius: 0.5 / sx,
                });
            }
        }
    }
    out
}

/// The first token of a signal name: up to the first `.` or `_`.
fn token(name: &str) -> &str {
    name.split(['.', '_']).next().unwrap_or(name)
}

/// Whether a token names a team member (`agent3`, `herder0`).
fn is_member(token: &str) -> bool {
    MEMBER_PREFIXES.iter().any(|p| {
        token
            .strip_prefix(p)
            .is_some_and(|rest| !rest.is_empty() && rest.bytes().all(|b| b.is_ascii_digit()))
    })
}

/// The propositions (indices into the spec's) a formula's literals name.
fn literals(arena: &Arena, f: Fid, out: &mut Vec<u32>) {
    match arena.node(f) {
        Node::Lit { ap, .. } => {
            if !out.contains(ap) {
                out.push(*ap);
            }
        }
        Node::And(cs) | Node::Or(cs) => cs.iter().for_each(|&c| literals(arena, c, out)),
        Node::Next(a) | Node::Always(a) => literals(arena, *a, out),
        Node::Until(a, b) => {
            literals(arena, *a, out);
            literals(arena, *b, out);
        }
        Node::True | Node::False => {}
    }
}

/// The propositions an expression's propositional parts read (not the
/// Values it reads), in order of first use.
fn expr_literals(arena: &Arena, e: &VExpr, out: &mut Vec<u32>) {
    match e {
        VExpr::Prop(f) => literals(arena, *f, out),
        VExpr::Next(e) => expr_literals(arena, e, out),
        VExpr::Min(es) | VExpr::Max(es) => es.iter().for_each(|e| expr_literals(arena, e, out)),
        VExpr::Const(_) | VExpr::Value(_) => {}
    }
}

impl NodeViews {
    /// The views of `dvg`'s nodes over the state `layout` of `spec`;
    /// `scales` (one per state number, or empty: all alike) must agree
    /// within each slot, since the networks' input scales are folded into
    /// the first layer per input.
    pub fn of(
        spec: &Spec,
        dvg: &Dvg,
        layout: &StateLayout,
        scales: &[f32],
    ) -> Result<Self, NodeViewError> {
        if layout.dim >= usize::from(PAD) {
            return Err(NodeViewError::TooWide(layout.dim));
        }
        // The token of every state number.
        let mut token_at: Vec<&str> = vec![""; layout.dim];
        for (name, start, width) in &layout.signals {
            for t in token_at.iter_mut().skip(*start).take(*width) {
                *t = token(name);
            }
        }
        let mut reads: Vec<Vec<&str>> = Vec::with_capacity(spec.aps.len());
        for ap in &spec.aps {
            let code = ap_program(ap, layout)
                .map_err(|e| NodeViewError::Proposition(ap.name.clone(), e.to_string()))?;
            let mut tokens: Vec<&str> = Vec::new();
            dvg_runtime::vm::for_each_load(&code, |k| {
                if let Some(&t) = token_at.get(usize::from(k)) {
                    if !tokens.contains(&t) {
                        tokens.push(t);
                    }
                }
            });
            reads.push(tokens);
        }
        let reach_aps = |n: usize| {
            let mut aps = Vec::new();
            let node = &dvg.nodes[n];
            for e in node.reach.iter().chain(&node.loop_target) {
                expr_literals(&dvg.arena, e, &mut aps);
            }
            aps
        };
        let mut avoided: Vec<&str> = Vec::new();
        for node in &dvg.nodes {
            let mut aps = Vec::new();
            expr_literals(&dvg.arena, &node.avoid, &mut aps);
            avoided.extend(aps.iter().flat_map(|&a| reads[a as usize].iter().copied()));
        }
        let is_goal = |t: &str| !is_member(t) && !avoided.contains(&t);
        // Each node's own goals, in order of first use.
        let own: Vec<Vec<&str>> = (0..dvg.nodes.len())
            .map(|n| {
                let mut goals: Vec<&str> = Vec::new();
                for a in reach_aps(n) {
                    for &t in &reads[a as usize] {
                        if is_goal(t) && !goals.contains(&t) {
                            goals.push(t);
                        }
                    }
                }
                goals
            })
            .collect();
        if own.iter().all(Vec::is_empty) {
            return Err(NodeViewError::NoGoals);
        }
        let goal_numbers = |t: &str| -> Vec<u16> {
            (0..layout.dim)
                .filter(|&k| token_at[k] == t)
                .map(|k| k as u16)
                .collect()
        };
        let context: Vec<u16> = (0..layout.dim)
            .filter(|&k| !own.iter().any(|g| g.contains(&token_at[k])))
            .map(|k| k as u16)
            .collect();
        // Own goals, then those of the nodes the reach reads.
        let slots: Vec<Vec<&str>> = (0..dvg.nodes.len())
            .map(|n| {
                let mut goals = own[n].clone();
                let mut children = Vec::new();
                for e in dvg.nodes[n].reach.iter().chain(&dvg.nodes[n].loop_target) {
                    e.values(&mut children);
                }
                for c in children.into_iter().filter(|c| c.index() != n) {
                    for &t in &own[c.index()] {
                        if !goals.contains(&t) {
                            goals.push(t);
                        }
                    }
                }
                goals
            })
            .collect();
        let slot_count = slots.iter().map(Vec::len).max().unwrap_or(0);
        let slot_width = own
            .iter()
            .flatten()
            .map(|t| goal_numbers(t).len())
            .max()
            .unwrap_or(0);
        let width = context.len() + slot_count * slot_width;
        let mut index = Vec::with_capacity(dvg.nodes.len() * width);
        // Per slot position, the first goal seen there and its scale.
        let mut seen: Vec<Option<(&str, f32)>> = vec![None; slot_count * slot_width];
        for goals in &slots {
            index.extend(&context);
            for s in 0..slot_count {
                let numbers = goals.get(s).map(|t| goal_numbers(t)).unwrap_or_default();
                for j in 0..slot_width {
                    let k = numbers.get(j).copied().unwrap_or(PAD);
                    if let (Some(&scale), Some(t)) = (scales.get(usize::from(k)), goals.get(s)) {
                        match seen[s * slot_width + j] {
                            None => seen[s * slot_width + j] = Some((t, scale)),
                            Some((first, other)) if other != scale => {
                                return Err(NodeViewError::Scales(first.into(), (*t).into()))
                            }
                            Some(_) => {}
                        }
                    }
                    index.push(k);
                }
            }
        }
        Ok(NodeViews {
            nodes: dvg.nodes.len(),
            width,
            index,
            landmarks: landmarks_of(layout, scales),
        })
    }

    /// Rebuilds views from a blob's or a checkpoint's table and landmarks,
    /// checking them against a state of `dim` numbers.
    pub fn from_index(
        nodes: usize,
        width: usize,
        dim: usize,
        index: Vec<u16>,
        landmarks: Vec<Landmark>,
    ) -> Option<Self> {
        let fits = nodes > 0
            && index.len() == nodes.checked_mul(width)?
            && index.iter().all(|&k| k == PAD || usize::from(k) < dim)
            && landmarks.iter().all(|l| {
                usize::from(l.at) + 1 < dim
                    && l.centre.iter().chain([&l.radius]).all(|c| c.is_finite())
            });
        fits.then_some(NodeViews {
            nodes,
            width,
            index,
            landmarks,
        })
    }

    pub fn nodes(&self) -> usize {
        self.nodes
    }

    /// Inputs before the one-hot: the view's numbers and the landmark
    /// code's.
    pub fn width(&self) -> usize {
        self.width + self.landmarks.len()
    }

    /// The landmark code, read after every node's view.
    pub fn landmarks(&self) -> &[Landmark] {
        &self.landmarks
    }

    /// Node `n`'s view: the state index of each of its numbers.
    pub fn view(&self, node: usize) -> &[u16] {
        self.index
            .get(node * self.width..(node + 1) * self.width)
            .unwrap_or(&[])
    }

    /// The flat table, `nodes ×` the view's numbers (what the blob
    /// stores; the landmarks are stored apart).
    pub fn index(&self) -> &[u16] {
        &self.index
    }

    /// Writes node `node`'s view of the state `sig`, then the landmark
    /// code, into `out` ([`Self::width`] long), each number times its
    /// `scales` entry (empty: 1; a landmark's: its position's); padding
    /// reads 0.
    pub fn write(&self, node: usize, sig: &[f32], scales: &[f32], out: &mut [f32]) {
        let scale = |k: usize| scales.get(k).copied().unwrap_or(1.0);
        let (view, code) = out.split_at_mut(self.width.min(out.len()));
        for (o, &k) in view.iter_mut().zip(self.view(node)) {
            let k = usize::from(k);
            *o = sig.get(k).copied().unwrap_or(0.0) * scale(k);
        }
        for (o, l) in code.iter_mut().zip(&self.landmarks) {
            *o = l.distance(sig) * scale(usize::from(l.at));
        }
    }

    /// A network's input row at the state `sig` for `node`: the state
    /// (with `views`, the node's view of it, unscaled), then the node's
    /// one-hot of `nodes` — what exported networks read.
    pub fn input_row(views: Option<&Self>, sig: &[f32], node: usize, nodes: usize) -> Vec<f32> {
        let mut x = Vec::with_capacity(sig.len() + nodes);
        match views {
            Some(v) => {
                x.resize(v.width(), 0.0);
                v.write(node, sig, &[], &mut x);
            }
            None => x.extend_from_slice(sig),
        }
        x.extend((0..nodes).map(|k| f32::from(u8::from(k == node))));
        x
    }

    /// The scale of each input slot: the first node's number there that
    /// is not padding ([`NodeViews::of`] checked they agree), 1 where
    /// every node pads; then each landmark's, its position's scale.
    pub fn slot_scales(&self, scales: &[f32]) -> Vec<f32> {
        let code = self
            .landmarks
            .iter()
            .map(|l| scales.get(usize::from(l.at)).copied().unwrap_or(1.0));
        (0..self.width)
            .map(|j| {
                (0..self.nodes)
                    .find_map(|n| {
                        let k = *self.view(n).get(j)?;
                        scales.get(usize::from(k)).copied()
                    })
                    .unwrap_or(1.0)
            })
            .chain(code)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::Source;

    fn views(text: &str) -> Result<NodeViews, NodeViewError> {
        let spec = crate::spec::parse_spec(&Source::new("t.tl", text)).expect("spec");
        let dvg = crate::valtr::decompose(&spec).expect("dvg");
        let layout = StateLayout::of(&spec.env.schema);
        NodeViews::of(&spec, &dvg, &layout, &[])
    }

    const DEPTH3: &str = "env double_int { agents = 1, targets = 3 }
ap oob = oob
ap obstacles = max(-sparse(agent0.obstacle_distance), -0.1 - 0.9 * clip(agent0.obstacle_distance / 0.5, 0, 1))
ap target0 = target0_dense
ap target1 = target1_dense
ap target2 = target2_dense
spec G !oob & G !obstacles & F(target0 & F(target1 & F target2))
";

    /// A depth-3 chain, the views written out by hand from the double
    /// integrator's schema: agent0.pos 0–1, .vel 2–3, .obstacle_distance
    /// 4; target k's centre, sparse and dense predicate at 5 + 4k … 8 +
    /// 4k; obstacles 17, oob 18, collide 19. The DVG (`dvgc dvg`): n0 the
    /// guard, n1 `F target2`, n2 `F(target1 & F target2)`, n3 the root.
    #[test]
    fn a_chain_node_reads_its_target_and_the_next() {
        let v = views(DEPTH3).expect("views");
        let context = [0, 1, 2, 3, 4, 17, 18, 19];
        let p = PAD;
        let expected: [&[u16]; 4] = [
            &[p, p, p, p, p, p, p, p],
            &[13, 14, 15, 16, p, p, p, p],
            &[9, 10, 11, 12, 13, 14, 15, 16],
            &[5, 6, 7, 8, 9, 10, 11, 12],
        ];
        assert_eq!((v.nodes(), v.width()), (4, 16));
        for (n, slots) in expected.iter().enumerate() {
            let want: Vec<u16> = context.iter().chain(slots.iter()).copied().collect();
            assert_eq!(v.view(n), &want[..], "node {n}");
        }
        // Gathered and scaled; padding reads 0.
        let sig: Vec<f32> = (0..20).map(|k| k as f32 + 0.5).collect();
        let mut scales = vec![1.0f32; 20];
        scales[13] = 0.25;
        let mut out = vec![9.0f32; 16];
        v.write(1, &sig, &scales, &mut out);
        assert_eq!(
            &out[8..],
            &[13.5 * 0.25, 14.5, 15.5, 16.5, 0.0, 0.0, 0.0, 0.0]
        );
        assert_eq!(&out[..8], &[0.5, 1.5, 2.5, 3.5, 4.5, 17.5, 18.5, 19.5]);
        assert_eq!(
            NodeViews::from_index(4, 16, 20, v.index().to_vec(), Vec::new()).as_ref(),
            Some(&v)
        );
        assert_eq!(
            NodeViews::from_index(4, 16, 19, v.index().to_vec(), Vec::new()),
            None
        );
        let past = Landmark {
            at: 19,
            centre: [0.0, 0.0],
            radius: 1.0,
        };
        assert_eq!(
            NodeViews::from_index(4, 16, 20, v.index().to_vec(), vec![past]),
            None
        );
    }

    /// The landmark code of the depth-3 chain with the double
    /// integrator's position scale (1/5): agent0.pos (numbers 0, 1)
    /// against a grid at ±1.25 and ±3.75 m, x fastest; each input is the
    /// distance in metres less 2.5 m, times that scale, after every node's
    /// view, and every node reads the same code. Without scales there is
    /// none.
    #[test]
    fn the_landmark_code_is_the_agents_distance_to_a_grid() {
        let spec = crate::spec::parse_spec(&Source::new("t.tl", DEPTH3)).expect("spec");
        let dvg = crate::valtr::decompose(&spec).expect("dvg");
        let layout = StateLayout::of(&spec.env.schema);
        let mut scales = vec![1.0f32; layout.dim];
        scales[0] = 0.2;
        scales[1] = 0.2;
        let v = NodeViews::of(&spec, &dvg, &layout, &scales).expect("views");
        assert_eq!(v.width(), 16 + 16);
        let grid = [-3.75, -1.25, 1.25, 3.75];
        for (k, l) in v.landmarks().iter().enumerate() {
            let want = (0, [grid[k % 4], grid[k / 4]], 2.5);
            assert_eq!((l.at, l.centre, l.radius), want, "landmark {k}");
        }
        // The agent at (1.25, -0.75): landmark 6, (1.25, -1.25), is 0.5 m
        // away; 5, (-1.25, -1.25), √(2.5² + 0.5²); 15, (3.75, 3.75),
        // √(2.5² + 4.5²).
        let mut sig = vec![0.0f32; layout.dim];
        sig[0] = 1.25;
        sig[1] = -0.75;
        let mut out = vec![9.0f32; v.width()];
        for node in 0..4 {
            v.write(node, &sig, &scales, &mut out);
            let code = &out[16..];
            assert!((code[6] - (0.5 - 2.5) * 0.2).abs() < 1e-6, "{code:?}");
            assert!((code[5] - ((2.5f32 * 2.5 + 0.25).sqrt() - 2.5) * 0.2).abs() < 1e-6);
            assert!((code[15] - ((2.5f32 * 2.5 + 4.5 * 4.5).sqrt() - 2.5) * 0.2).abs() < 1e-6);
            assert_eq!(out[0], 1.25 * 0.2);
        }
        // Unscaled (an exported network's row): metres.
        let row = NodeViews::input_row(Some(&v), &sig, 1, 4);
        assert_eq!(row.len(), 32 + 4);
        assert!((row[16 + 6] - (0.5 - 2.5)).abs() < 1e-6);
        assert_eq!(&row[32..], &[0.0, 1.0, 0.0, 0.0]);
        let folded = v.slot_scales(&scales);
        assert_eq!(folded.len(), 32);
        assert!(folded[16..].iter().all(|&s| s == 0.2));
        assert!(views(DEPTH3).expect("views").landmarks().is_empty());
    }

    #[test]
    fn safety_alone_has_no_goals() {
        let text = DEPTH3.replace(" & F(target0 & F(target1 & F target2))", "");
        assert_eq!(views(&text), Err(NodeViewError::NoGoals));
    }

    /// A goal's slot may only hold numbers of one scale, slot by slot.
    #[test]
    fn goals_of_other_scales_may_not_share_a_slot() {
        let spec = crate::spec::parse_spec(&Source::new("t.tl", DEPTH3)).expect("spec");
        let dvg = crate::valtr::decompose(&spec).expect("dvg");
        let layout = StateLayout::of(&spec.env.schema);
        let mut scales = vec![1.0f32; layout.dim];
        assert!(NodeViews::of(&spec, &dvg, &layout, &scales).is_ok());
        scales[9] = 0.5; // target1's centre x, slot 0 at n2 and slot 1 at n3
        assert!(matches!(
            NodeViews::of(&spec, &dvg, &layout, &scales),
            Err(NodeViewError::Scales(..))
        ));
    }
}
