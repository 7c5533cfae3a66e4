//! The blob: a 16-byte header (magic `DVGB`, format version, payload
//! length, CRC-32 of the payload) and a `postcard` payload whose tables are
//! byte slices borrowed from the blob itself (no copy, no allocation).
//! [`Blob::parse`] validates every length, index and code before anything
//! reads them. Byte layout: docs/blob-format.md.

use serde::{Deserialize, Serialize};

use crate::actions::ActionSet;
use crate::graph::{Graph, GraphError};
use crate::le;

pub const MAGIC: [u8; 4] = *b"DVGB";
/// Format version. 3: the payload names its action set (2 gave only a
/// count of actions per agent); 2: networks with int16 activations and no
/// zero points (1 had int8 activations with zero points).
pub const VERSION: u16 = 3;
pub const HEADER_BYTES: usize = 16;

/// CRC-32 (IEEE 802.3, as zlib's `crc32`) of the payload.
pub fn crc32(bytes: &[u8]) -> u32 {
    crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC).checksum(bytes)
}

/// The payload, borrowing its tables from the blob.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Payload<'a> {
    /// FNV-1a of the spec's source text.
    pub spec_hash: u64,
    pub env: &'a str,
    /// Length of the state vector `Runtime::step` takes.
    pub state_dim: u16,
    pub agents: u8,
    /// What each agent's action index commands ([`crate::actions`]).
    pub actions: ActionSet,
    /// The action taken when a step faults.
    pub safe_action: u8,
    #[serde(borrow)]
    pub dvg: DvgSection<'a>,
    #[serde(borrow)]
    pub oracle: OracleSection<'a>,
}

/// The DVG's tables (see [`crate::graph`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DvgSection<'a> {
    pub root: u16,
    pub props: u16,
    pub nodes: &'a [u8],
    pub ops: &'a [u8],
    pub args: &'a [u8],
}

/// Where Values, propositions and actions come from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum OracleSection<'a> {
    /// Exact DP tables of a grid task.
    #[serde(borrow)]
    Grid(GridTables<'a>),
    /// Proposition programs and int8 actor and critic networks.
    #[serde(borrow)]
    Networks(NetTables<'a>),
}

/// Proposition programs and the two networks of a continuous task. Both
/// networks read the state followed by a one-hot of the node.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NetTables<'a> {
    /// Programs (see [`crate::vm`]) back to back.
    pub programs: &'a [u8],
    /// `u32` end offset of each proposition's program in `programs`.
    pub program_ends: &'a [u8],
    #[serde(borrow)]
    pub actor: NetBytes<'a>,
    #[serde(borrow)]
    pub critic: NetBytes<'a>,
}

/// One quantised network (int8 weights, int16 activations, see
/// [`crate::mlp`]): input quantisation (symmetric int16 codes
/// `round(x / input_scale)`), output scale, and its layers, each
/// `inputs u16, outputs u16, activation u8 (0 linear, 1 relu, 2 tanh)`,
/// then weights `i8[outputs·inputs]`, bias `i32[outputs]`, multiplier
/// `i32[outputs]`, shift `i8[outputs]` and, for tanh, the table
/// `i16[257]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NetBytes<'a> {
    pub input_scale: f32,
    /// Real value of one step of the last layer's int32 output.
    pub output_scale: f32,
    pub layers: &'a [u8],
}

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

/// Why a blob was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BlobError {
    /// Shorter than the header.
    TooShort,
    BadMagic,
    /// Written by another format version.
    UnsupportedVersion(u16),
    /// The header's reserved bytes are not zero.
    ReservedNotZero,
    /// The header's payload length disagrees with the blob's size.
    LengthMismatch {
        header: u32,
        actual: u32,
    },
    /// The payload's CRC-32 is not the header's.
    CrcMismatch {
        header: u32,
        actual: u32,
    },
    /// The payload is not a valid postcard encoding of the format.
    Decode,
    /// Bytes left after the payload.
    TrailingBytes,
    Graph(GraphError),
    /// A table of the named section has the wrong size or a bad entry.
    Table(&'static str),
}

/// A parsed, validated blob.
#[derive(Clone, Copy, Debug)]
pub struct Blob<'a> {
    pub payload: Payload<'a>,
    pub graph: Graph<'a>,
}

impl<'a> Blob<'a> {
    /// Checks the header and CRC, decodes the payload in place and
    /// validates every table.
    pub fn parse(bytes: &'a [u8]) -> Result<Self, BlobError> {
        let header = bytes.get(..HEADER_BYTES).ok_or(BlobError::TooShort)?;
        if header.get(..4) != Some(&MAGIC[..]) {
            return Err(BlobError::BadMagic);
        }
        let version = le::u16_le(header, 4).ok_or(BlobError::TooShort)?;
        if version != VERSION {
            return Err(BlobError::UnsupportedVersion(version));
        }
        if header.get(6..8) != Some(&[0, 0][..]) {
            return Err(BlobError::ReservedNotZero);
        }
        let declared = le::u32_le(header, 8).ok_or(BlobError::TooShort)?;
        let payload = bytes.get(HEADER_BYTES..).ok_or(BlobError::TooShort)?;
        let actual_len = u32::try_from(payload.len()).unwrap_or(u32::MAX);
        if declared != actual_len {
            return Err(BlobError::LengthMismatch {
                header: declared,
                actual: actual_len,
            });
        }
        let crc = le::u32_le(header, 12).ok_or(BlobError::TooShort)?;
        let actual_crc = crc32(payload);
        if crc != actual_crc {
            return Err(BlobError::CrcMismatch {
                header: crc,
                actual: actual_crc,
            });
        }
        let (p, rest): (Payload<'a>, &[u8]) =
            postcard::take_from_bytes(payload).map_err(|_| BlobError::Decode)?;
        if !rest.is_empty() {
            return Err(BlobError::TrailingBytes);
        }
        let graph = Graph::new(p.dvg.nodes, p.dvg.ops, p.dvg.args, p.dvg.root, p.dvg.props)
            .map_err(BlobError::Graph)?;
        if p.agents == 0 || usize::from(p.agents) > crate::MAX_AGENTS {
            return Err(BlobError::Table("agents"));
        }
        if p.safe_action >= p.actions.count() {
            return Err(BlobError::Table("safe_action"));
        }
        match &p.oracle {
            OracleSection::Grid(t) => validate_grid(&p, t, &graph)?,
            OracleSection::Networks(t) => crate::networks::validate(&p, t, &graph)?,
        }
        Ok(Blob { payload: p, graph })
    }
}

fn validate_grid(p: &Payload, t: &GridTables, g: &Graph) -> Result<(), BlobError> {
    let bad = BlobError::Table;
    if p.agents != 1 || p.actions != ActionSet::Grid || p.state_dim != 2 {
        return Err(bad("grid shape"));
    }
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
    if t.levels.is_empty() || t.levels.len() % 4 != 0 || t.levels.len() / 4 > usize::from(u16::MAX)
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
    let codes = |table: &[u8], rows: usize, name: &'static str| -> Result<(), BlobError> {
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

/// Builds a blob: header + `payload` (already postcard-encoded).
pub fn frame(payload: &[u8], out: &mut [u8]) -> Option<usize> {
    let total = HEADER_BYTES.checked_add(payload.len())?;
    let dst = out.get_mut(..total)?;
    let len = u32::try_from(payload.len()).ok()?;
    let (head, body) = dst.split_at_mut(HEADER_BYTES);
    head.get_mut(..4)?.copy_from_slice(&MAGIC);
    head.get_mut(4..6)?.copy_from_slice(&VERSION.to_le_bytes());
    head.get_mut(6..8)?.copy_from_slice(&[0, 0]);
    head.get_mut(8..12)?.copy_from_slice(&len.to_le_bytes());
    head.get_mut(12..16)?
        .copy_from_slice(&crc32(payload).to_le_bytes());
    body.copy_from_slice(payload);
    Some(total)
}
