//! `dvgc inspect`: a blob's header (with the CRC checked), its sections
//! and sizes, and its DVG, readable even when the blob is damaged.

use std::fmt::Write as _;

use dvg_runtime::blob::{crc32, Blob, OracleSection, HEADER_BYTES, MAGIC};
use dvg_runtime::graph::{Graph, Kind, Op, NO_EXPR};

fn op_text(g: &Graph, e: u16, depth: usize) -> String {
    if depth > 12 {
        return "...".into();
    }
    match g.op(e) {
        None => format!("<bad op {e}>"),
        Some(Op::Const(c)) => format!("{c}"),
        Some(Op::Prop(p)) => format!("p{p}"),
        Some(Op::Value(n)) => format!("V[n{n}]"),
        Some(Op::Next(i)) => format!("X ({})", op_text(g, i, depth + 1)),
        Some(Op::Min { first, len }) | Some(Op::Max { first, len }) => {
            let sep = if matches!(g.op(e), Some(Op::Min { .. })) {
                " & "
            } else {
                " | "
            };
            let parts: Vec<String> = (0..len)
                .map(|k| {
                    g.arg(first, k)
                        .map_or("<bad arg>".into(), |c| op_text(g, c, depth + 1))
                })
                .collect();
            format!("({})", parts.join(sep))
        }
    }
}

/// A human-readable account of the blob.
pub fn describe(bytes: &[u8]) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "size: {} bytes", bytes.len());
    if bytes.len() < HEADER_BYTES {
        let _ = writeln!(
            out,
            "header: truncated (a blob starts with {HEADER_BYTES} header bytes)"
        );
        return out;
    }
    let u32_at =
        |i: usize| u32::from_le_bytes([bytes[i], bytes[i + 1], bytes[i + 2], bytes[i + 3]]);
    let magic_ok = bytes[..4] == MAGIC;
    let _ = writeln!(
        out,
        "magic: {:?} ({})",
        String::from_utf8_lossy(&bytes[..4]),
        if magic_ok { "ok" } else { "expected \"DVGB\"" }
    );
    let _ = writeln!(
        out,
        "format version: {}",
        u16::from_le_bytes([bytes[4], bytes[5]])
    );
    let declared = u32_at(8);
    let payload = &bytes[HEADER_BYTES..];
    let _ = writeln!(
        out,
        "payload: {declared} bytes declared, {} present",
        payload.len()
    );
    let (crc, actual) = (u32_at(12), crc32(payload));
    let _ = writeln!(
        out,
        "crc-32: {crc:08x} in header, {actual:08x} computed ({})",
        if crc == actual { "ok" } else { "MISMATCH" }
    );
    let blob = match Blob::parse(bytes) {
        Ok(b) => b,
        Err(e) => {
            let _ = writeln!(out, "invalid: {e:?}");
            return out;
        }
    };
    let p = blob.payload;
    let _ = writeln!(out, "spec hash: {:016x}", p.spec_hash);
    let _ = writeln!(
        out,
        "env: {}, state {} numbers, {} agent(s) x {} actions ({:?}), safe action {}",
        p.env,
        p.state_dim,
        p.agents,
        p.actions.count(),
        p.actions,
        p.safe_action
    );
    match p.safety {
        Some(f) => {
            let _ = writeln!(
                out,
                "safety filter: acts n{}'s policy while its Value is below {}, until it is back at {}",
                f.node, f.engage_below, f.release_at
            );
        }
        None => {
            let _ = writeln!(out, "safety filter: none");
        }
    }
    let _ = writeln!(
        out,
        "dvg: {} nodes ({} B), {} ops ({} B), {} args ({} B), {} propositions, root n{}",
        blob.graph.num_nodes(),
        p.dvg.nodes.len(),
        blob.graph.num_ops(),
        p.dvg.ops.len(),
        p.dvg.args.len() / 2,
        p.dvg.args.len(),
        p.dvg.props,
        p.dvg.root
    );
    match p.oracle {
        OracleSection::Networks(_) => {}
        OracleSection::Grid(t) => {
            let _ = writeln!(
                out,
                "oracle: grid tables, {}x{} map, {} states: cells {} B, next {} B, levels {} ({} B), values {} B, props {} B, policy {} B",
                t.rows,
                t.cols,
                t.states,
                t.cells.len(),
                t.next.len(),
                t.levels.len() / 4,
                t.levels.len(),
                t.values.len(),
                t.props.len(),
                t.policy.len()
            );
        }
    }
    if let OracleSection::Networks(t) = p.oracle {
        let actor = if t.agent_views.is_empty() {
            "joint actor".to_string()
        } else {
            format!(
                "shared actor ({} agent views, {} B)",
                p.agents,
                t.agent_views.len()
            )
        };
        let nodes = blob.graph.num_nodes().max(1);
        let input = if t.node_views.is_empty() {
            "inputs: the whole state".to_string()
        } else {
            format!(
                "inputs: node views, {} numbers a node ({} B), then {} landmark distances",
                t.node_views.len() / 2 / nodes,
                t.node_views.len(),
                t.landmarks.len() / dvg_runtime::networks::LANDMARK_BYTES
            )
        };
        let _ = writeln!(out, "{input}");
        let _ = writeln!(
            out,
            "oracle: networks, {} proposition programs ({} B), {actor} {} B, critic {} B",
            t.program_ends.len() / 4,
            t.programs.len(),
            t.actor.layers.len(),
            t.critic.layers.len()
        );
    }
    let g = blob.graph;
    for n in 0..g.num_nodes() as u16 {
        let Some(rec) = g.node(n) else { continue };
        let kind = match rec.kind {
            Kind::Avoid => "avoid",
            Kind::ReachAvoid => "reach_avoid",
            Kind::ReachAvoidLoop => "reach_avoid_loop",
            Kind::RankedReachAvoid => "ranked_reach_avoid",
        };
        let reach = if rec.reach == NO_EXPR {
            "-".to_string()
        } else {
            op_text(&g, rec.reach, 0)
        };
        let _ = writeln!(
            out,
            "n{n}{} {kind} | reach: {reach} | avoid: {}",
            if n == g.root() { "*" } else { "" },
            op_text(&g, rec.avoid, 0)
        );
    }
    out
}
