//! Writes blobs (the format is owned by `dvg_runtime::blob`): for grid
//! specs, the lowered DVG, the transition table, exact DP Values and
//! proposition values as order-preserving codes, and each node's optimal
//! action.

pub mod inspect;
pub mod networks;
pub mod node_views;
pub mod props;
pub mod views;

use dvg_runtime::actions::ActionSet;
use dvg_runtime::blob::{frame, DvgSection, OracleSection, Payload, HEADER_BYTES};
use dvg_runtime::executive::Oracle;
use dvg_runtime::tables::GridTables;

use crate::dvg::Dvg;
use crate::solve::policy::{DpOracle, Ranked};
use crate::solve::{Evaluator, GridProblem, Solution};
use crate::spec::Spec;

/// Why a blob could not be written.
#[derive(Debug, thiserror::Error)]
pub enum BlobWriteError {
    #[error("the DVG's expression tables outgrow the runtime's 16-bit indices; split the task")]
    DvgTooLarge,
    #[error("the grid has {0} free cells; the runtime addresses at most 65 534")]
    TooManyStates(usize),
    #[error("the task has {0} distinct values; the value tables code at most 65 535")]
    TooManyLevels(usize),
    #[error("cannot encode the payload: {0}")]
    Encode(String),
    #[error("this environment is a grid: compile it from exact DP, not from networks")]
    NotContinuous,
    #[error("a network layer (or its input: the state plus a one-hot of the node) would be {0} wide; the runtime takes at most {max}", max = dvg_runtime::networks::MAX_WIDTH)]
    TooWide(usize),
    #[error("the networks' input would be {} wide (the state's {state} numbers and a one-hot of the DVG's {nodes} nodes); the runtime takes at most {max}: train with `node_views = true` (each node reads its own goals' signals, docs/train.md), declare fewer agents or targets in the env, or split the task into specs of fewer goals", state + nodes, max = dvg_runtime::networks::MAX_WIDTH)]
    InputTooWide { state: usize, nodes: usize },
    #[error("a network has {0} layers; the runtime runs at most {max}", max = dvg_runtime::networks::MAX_LAYERS)]
    TooManyLayers(usize),
    #[error("{0} agents; the runtime drives at most {max}", max = dvg_runtime::MAX_AGENTS)]
    TooManyAgents(u8),
    #[error("{0} joint actions; the executive encodes at most 65 535")]
    TooManyActions(u32),
    #[error("{0}")]
    Proposition(String),
    #[error("safety filter: {0}")]
    Safety(String),
}

/// FNV-1a, 64-bit: identifies the spec a blob was compiled from.
pub fn spec_hash(text: &str) -> u64 {
    text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

fn le16(xs: impl IntoIterator<Item = u16>) -> Vec<u8> {
    xs.into_iter().flat_map(u16::to_le_bytes).collect()
}

/// The blob of a solved grid spec.
pub fn grid_blob(
    spec: &Spec,
    dvg: &Dvg,
    problem: &GridProblem,
    sol: &Solution,
) -> Result<Vec<u8>, BlobWriteError> {
    let flat = dvg.lower().ok_or(BlobWriteError::DvgTooLarge)?;
    let graph_bytes = flat.bytes();
    let states = problem.num_states();
    let map = &problem.world.map;
    if states >= usize::from(u16::MAX)
        || map.rows > usize::from(u16::MAX)
        || map.cols > usize::from(u16::MAX)
    {
        return Err(BlobWriteError::TooManyStates(states));
    }
    let mut ev = Evaluator::new(dvg, problem);
    let prop_values: Vec<Vec<f64>> = flat.props.iter().map(|&f| ev.prop(f)).collect();

    // Every value the executive compares, with its progress rank (only
    // tableau group members' equal Values differ in rank), in order: codes
    // preserve the order exactly.
    let ranked = |v: f64| Ranked {
        value: v,
        rank: Ranked::TOP,
    };
    let node_values: Vec<Vec<Ranked>> = (0..sol.values.len())
        .map(|n| (0..states).map(|s| Ranked::of(sol, n, s)).collect())
        .collect();
    let mut levels: Vec<Ranked> = node_values
        .iter()
        .flatten()
        .copied()
        .chain(prop_values.iter().flatten().map(|&v| ranked(v)))
        .chain([ranked(-1.0), ranked(1.0)])
        .collect();
    let order = |a: &Ranked, b: &Ranked| a.value.total_cmp(&b.value).then(a.rank.cmp(&b.rank));
    levels.sort_by(order);
    levels.dedup_by(|a, b| order(a, b).is_eq());
    if levels.len() > usize::from(u16::MAX) {
        return Err(BlobWriteError::TooManyLevels(levels.len()));
    }
    let code = |v: Ranked| levels.binary_search_by(|l| order(l, &v)).unwrap_or(0) as u16;
    let values = le16(node_values.iter().flatten().map(|&v| code(v)));
    let props = le16(prop_values.iter().flatten().map(|&v| code(ranked(v))));

    let oracle = DpOracle::new(dvg, &flat, problem, sol);
    let policy: Vec<u8> = (0..dvg.nodes.len() as u16)
        .flat_map(|n| (0..states as u32).map(move |s| (n, s)))
        .map(|(n, s)| oracle.policy(n, &s) as u8)
        .collect();

    let world = &problem.world;
    let cells = le16(
        (0..map.rows)
            .flat_map(|r| (0..map.cols).map(move |c| (r, c)))
            .map(|(r, c)| world.state_at(r, c).map_or(u16::MAX, |s| s as u16)),
    );
    let next = le16(
        world
            .transitions()
            .iter()
            .flat_map(|succ| succ.iter().map(|&s| s as u16)),
    );
    // Levels are for display, except that the executive's floor (drop the
    // rank) finds a Value's first code by its level: distinct Values get
    // distinct levels, one ulp apart where f32 would merge them.
    let mut level_f32: Vec<f32> = Vec::with_capacity(levels.len());
    for (i, l) in levels.iter().enumerate() {
        let f = match (i.checked_sub(1).map(|j| levels[j]), level_f32.last()) {
            (Some(prev), Some(&pf)) if prev.value == l.value => pf,
            (_, Some(&pf)) if (l.value as f32) <= pf => next_up(pf),
            _ => l.value as f32,
        };
        level_f32.push(f);
    }
    let level_bytes: Vec<u8> = level_f32.iter().flat_map(|f| f.to_le_bytes()).collect();

    let payload = Payload {
        spec_hash: spec_hash(&spec.source.text),
        env: "grid",
        state_dim: 2,
        agents: 1,
        actions: ActionSet::Grid,
        safe_action: ActionSet::Grid.stay(),
        safety: None,
        dvg: dvg_section(&flat, &graph_bytes),
        oracle: OracleSection::Grid(GridTables {
            rows: map.rows as u16,
            cols: map.cols as u16,
            states: states as u16,
            cells: &cells,
            next: &next,
            levels: &level_bytes,
            values: &values,
            props: &props,
            policy: &policy,
        }),
    };
    encode(&payload)
}

/// The blob with a runtime safety filter
/// ([`dvg_runtime::blob::SafetyFilter`]): while the Value of the Avoid
/// node `node` (default: the DVG's guard, the Avoid node of the spec's
/// safety obligations; without one, its only Avoid node) is below
/// `engage_below`, the runtime acts that node's policy, until the Value
/// is back at `release_at`.
pub fn with_safety_filter(
    blob: &[u8],
    dvg: &Dvg,
    node: Option<usize>,
    engage_below: f32,
    release_at: f32,
) -> Result<Vec<u8>, BlobWriteError> {
    let avoid: Vec<usize> = (0..dvg.nodes.len())
        .filter(|&i| dvg.nodes[i].kind == crate::NodeKind::Avoid)
        .collect();
    let describe = |ids: &[usize]| {
        ids.iter()
            .map(|&i| format!("n{i} `{}`", dvg.arena.print(dvg.nodes[i].formula)))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let node = match (node, avoid.as_slice()) {
        (Some(n), _) if avoid.contains(&n) => n,
        (Some(n), []) => {
            return Err(BlobWriteError::Safety(format!(
                "n{n} is not an Avoid node, and the DVG has none: the filter needs a `G` of a proposition"
            )))
        }
        (Some(n), _) => {
            return Err(BlobWriteError::Safety(format!(
                "n{n} is not an Avoid node; the Avoid nodes are {}",
                describe(&avoid)
            )))
        }
        (None, _) if dvg.guard.is_some() => dvg.guard.map_or(0, |g| g.index()),
        (None, [one]) => *one,
        (None, []) => {
            return Err(BlobWriteError::Safety(
                "the DVG has no Avoid node (a `G` of a proposition) for the filter to watch".into(),
            ))
        }
        (None, many) => {
            return Err(BlobWriteError::Safety(format!(
                "the DVG has several Avoid nodes ({}); name one with --safety-node",
                describe(many)
            )))
        }
    };
    if !engage_below.is_finite() || !release_at.is_finite() || release_at < engage_below {
        return Err(BlobWriteError::Safety(format!(
            "the band must be finite with release ≥ engage (got engage below {engage_below}, release at {release_at})"
        )));
    }
    let parsed = dvg_runtime::blob::Blob::parse(blob)
        .map_err(|e| BlobWriteError::Encode(format!("the blob does not parse: {e:?}")))?;
    let mut payload = parsed.payload;
    payload.safety = Some(dvg_runtime::blob::SafetyFilter {
        node: node as u16,
        engage_below,
        release_at,
    });
    encode(&payload)
}

/// Header + postcard payload.
pub(crate) fn encode(payload: &Payload) -> Result<Vec<u8>, BlobWriteError> {
    let body = postcard::to_allocvec(payload).map_err(|e| BlobWriteError::Encode(e.to_string()))?;
    let mut out = vec![0u8; HEADER_BYTES + body.len()];
    frame(&body, &mut out).ok_or_else(|| BlobWriteError::Encode("payload over 4 GiB".into()))?;
    Ok(out)
}

/// The DVG section of a payload, borrowing the lowered tables.
pub(crate) fn dvg_section<'a>(
    flat: &crate::dvg::lower::FlatDvg,
    bytes: &'a crate::dvg::lower::GraphBytes,
) -> DvgSection<'a> {
    DvgSection {
        root: flat.root,
        props: flat.props.len() as u16,
        nodes: &bytes.nodes,
        ops: &bytes.ops,
        args: &bytes.args,
    }
}

/// The least `f32` above a finite `f` (`f32::next_up` is newer than the
/// workspace's minimum Rust, 1.85).
fn next_up(f: f32) -> f32 {
    if f == 0.0 {
        f32::from_bits(1)
    } else if f > 0.0 {
        f32::from_bits(f.to_bits() + 1)
    } else {
        f32::from_bits(f.to_bits() - 1)
    }
}

#[cfg(test)]
mod tests {
    use super::next_up;

    #[test]
    fn next_up_is_one_ulp_above() {
        assert_eq!(next_up(1.0), 1.0 + f32::EPSILON);
        assert_eq!(next_up(-1.0), -1.0 + f32::EPSILON / 2.0);
        assert_eq!(next_up(0.0), f32::from_bits(1));
        assert_eq!(next_up(-f32::from_bits(1)), -0.0);
    }
}
