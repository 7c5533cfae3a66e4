//! The blob: a 16-byte header (magic `DVGB`, format version, payload
//! length, CRC-32 of the payload) and a `postcard` payload whose tables are
//! byte slices borrowed from the blob itself (no copy, no allocation).
//! [`Blob::parse`] validates every length, index and code before anything
//! reads them. Byte layout: docs/blob-format.md.

use serde::{Deserialize, Serialize};

use crate::actions::ActionSet;
use crate::graph::{Graph, GraphError};
use crate::le;
use crate::networks::{NetTables, NetworkError, Networks};
use crate::tables::{GridTables, TableError};

pub const MAGIC: [u8; 4] = *b"DVGB";
/// Format version. 6: a networks section may carry node views; 5: a
/// networks section may carry a shared actor's
/// agent views; 4: the payload may carry a safety filter; 3: the
/// payload names its action set (2 gave only a count of actions per
/// agent); 2: networks with int16 activations and no zero points (1 had
/// int8 activations with zero points).
pub const VERSION: u16 = 7;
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
    /// Act an Avoid node's policy while its Value is low (`None`: never).
    pub safety: Option<SafetyFilter>,
    #[serde(borrow)]
    pub dvg: DvgSection<'a>,
    #[serde(borrow)]
    pub oracle: OracleSection<'a>,
}

/// The runtime safety filter: when the Value of the Avoid node `node`
/// at the current state falls below `engage_below`, the runtime acts that
/// node's policy instead of the executive's until the Value is back at
/// `release_at` or above (a band, so that it does not chatter at one
/// threshold). The executive's node is held meanwhile. Values are
/// robustness units: for a grid, the exact safety margin still
/// achievable; for networks, the critic's.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SafetyFilter {
    pub node: u16,
    pub engage_below: f32,
    pub release_at: f32,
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
    /// A field of the payload is out of range (`agents`, `safe_action`,
    /// `safety`: an Avoid node and a finite band, release ≥ engage).
    Field(&'static str),
    /// The grid section is malformed.
    Grid(TableError),
    /// The networks section is malformed.
    Networks(NetworkError),
}

/// A validated oracle section, decoded once.
// The networks' decoded layers make that variant large; without an
// allocator there is no box to put it in, and a blob holds one oracle.
#[allow(clippy::large_enum_variant)]
#[derive(Clone, Debug)]
pub enum Oracle<'a> {
    Grid(GridTables<'a>),
    Networks(Networks<'a>),
}

/// A parsed, validated blob.
#[derive(Clone, Debug)]
pub struct Blob<'a> {
    pub payload: Payload<'a>,
    pub graph: Graph<'a>,
    pub oracle: Oracle<'a>,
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
            return Err(BlobError::Field("agents"));
        }
        if p.safe_action >= p.actions.count() {
            return Err(BlobError::Field("safe_action"));
        }
        if let Some(f) = p.safety {
            let avoid = graph
                .node(f.node)
                .is_some_and(|n| n.kind == crate::graph::Kind::Avoid);
            if !avoid
                || !f.engage_below.is_finite()
                || !f.release_at.is_finite()
                || f.release_at < f.engage_below
            {
                return Err(BlobError::Field("safety"));
            }
        }
        let oracle = match p.oracle {
            OracleSection::Grid(t) => {
                if p.agents != 1 || p.actions != ActionSet::Grid || p.state_dim != 2 {
                    return Err(BlobError::Grid(TableError("grid shape")));
                }
                t.validate(&graph).map_err(BlobError::Grid)?;
                Oracle::Grid(t)
            }
            OracleSection::Networks(t) => Oracle::Networks(
                Networks::parse(
                    t,
                    p.state_dim,
                    graph.num_nodes(),
                    graph.num_props(),
                    p.agents,
                    p.actions,
                )
                .map_err(BlobError::Networks)?,
            ),
        };
        Ok(Blob {
            payload: p,
            graph,
            oracle,
        })
    }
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
