//! Bad blobs: every single flipped byte is caught; with the CRC recomputed,
//! random mutations decode to an error or to a valid blob, never a panic.

use dvg_runtime::blob::{crc32, BlobError, HEADER_BYTES};
use dvg_runtime::Runtime;
use dvgc::blob::grid_blob;
use dvgc::solve::{solve, GridProblem};
use dvgc::Source;
use proptest::prelude::*;

fn compiled(name: &str) -> Vec<u8> {
    let text =
        std::fs::read_to_string(format!("{}/../specs/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&Source::new(name, text)).unwrap();
    let problem = GridProblem::from_spec(&spec).unwrap();
    let sol = solve(&dvg, &problem, 1.0).unwrap();
    grid_blob(&spec, &dvg, &problem, &sol).unwrap()
}

/// Two goals with a safety filter on its wall-avoiding node.
fn filtered() -> Vec<u8> {
    let name = "two_goals.tl";
    let text =
        std::fs::read_to_string(format!("{}/../specs/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let (_, dvg) = dvgc::spec_to_dvg(&Source::new(name, text)).unwrap();
    dvgc::blob::with_safety_filter(&compiled(name), &dvg, None, 0.5, 0.6).unwrap()
}

fn network(seed: u64) -> Vec<u8> {
    let text = std::fs::read_to_string(format!(
        "{}/../specs/herding.tl",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&Source::new("herding.tl", text)).unwrap();
    let policy = dvgc::blob::networks::random_policy(&spec, &dvg, seed).unwrap();
    dvgc::blob::networks::network_blob(&spec, &dvg, &policy).unwrap()
}

/// Three agents with a random shared actor (the networks section carries
/// the agents' views).
fn shared(seed: u64) -> Vec<u8> {
    let text = dvgc::gen::spec_text(dvgc::gen::Family::Agents, 3).unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&Source::new("agents3.tl", text)).unwrap();
    let policy = dvgc::blob::networks::random_networks(&spec, &dvg, seed, true).unwrap();
    dvgc::blob::networks::network_blob(&spec, &dvg, &policy).unwrap()
}

/// Depth 64 with random networks on node views (the whole state is too
/// wide for the runtime; the networks section carries the views).
fn deep(seed: u64) -> Vec<u8> {
    let text = dvgc::gen::spec_text(dvgc::gen::Family::Depth, 64).unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&Source::new("depth64.tl", text)).unwrap();
    let policy = dvgc::blob::networks::random_policy(&spec, &dvg, seed).unwrap();
    dvgc::blob::networks::network_blob(&spec, &dvg, &policy).unwrap()
}

fn recrc(blob: &mut [u8]) {
    let n = (blob.len() - HEADER_BYTES) as u32;
    blob[8..12].copy_from_slice(&n.to_le_bytes());
    let crc = crc32(&blob[HEADER_BYTES..]);
    blob[12..16].copy_from_slice(&crc.to_le_bytes());
}

/// Exercises a blob that parsed: every cell of its map (or grid-like
/// states of its length), a few steps each.
fn drive(blob: &[u8]) {
    if let Ok(mut rt) = Runtime::new(blob) {
        let dim = usize::from(rt.blob().payload.state_dim);
        if dim != 2 {
            for k in 0..40 {
                let state: Vec<f32> = (0..dim).map(|i| ((i * 7 + k) % 11) as f32 - 5.0).collect();
                let _ = rt.step(&state);
            }
            return;
        }
        for r in 0..8 {
            for c in 0..12 {
                for _ in 0..3 {
                    let _ = rt.step(&[r as f32, c as f32]);
                }
            }
        }
    }
}

#[test]
fn every_flipped_byte_is_caught() {
    for blob in [
        compiled("two_goals.tl"),
        compiled("grid_patrol.tl"),
        filtered(),
        network(3),
    ] {
        assert!(Runtime::new(&blob).is_ok());
        for i in 0..blob.len() {
            for mask in [0x01u8, 0x80, 0xFF] {
                let mut bad = blob.clone();
                bad[i] ^= mask;
                let e = Runtime::new(&bad).unwrap_err();
                if i >= HEADER_BYTES || (12..16).contains(&i) {
                    assert!(
                        matches!(e, BlobError::CrcMismatch { .. }),
                        "byte {i}: {e:?}"
                    );
                }
            }
        }
    }
}

#[test]
fn truncated_and_extended_blobs_are_rejected() {
    let blob = compiled("two_goals.tl");
    for n in 0..blob.len() {
        assert!(Runtime::new(&blob[..n]).is_err(), "prefix of {n} bytes");
    }
    let mut longer = blob.clone();
    longer.push(0);
    assert!(matches!(
        Runtime::new(&longer).unwrap_err(),
        BlobError::LengthMismatch { .. }
    ));
    recrc(&mut longer);
    assert_eq!(Runtime::new(&longer).unwrap_err(), BlobError::TrailingBytes);
}

/// A filter on a node that is not an Avoid node, or with a band that is
/// not one, is refused by the runtime (a hostile or stale blob), and by
/// the writer with the nodes it could take.
#[test]
fn a_bad_safety_filter_is_refused() {
    let blob = compiled("two_goals.tl");
    let rewrite = |f: dvg_runtime::blob::SafetyFilter| {
        let parsed = dvg_runtime::blob::Blob::parse(&blob).unwrap();
        let mut payload = parsed.payload;
        payload.safety = Some(f);
        let body = postcard::to_allocvec(&payload).unwrap();
        let mut out = vec![0u8; HEADER_BYTES + body.len()];
        dvg_runtime::blob::frame(&body, &mut out).unwrap();
        out
    };
    let f = |node, engage_below, release_at| dvg_runtime::blob::SafetyFilter {
        node,
        engage_below,
        release_at,
    };
    // two_goals: n0 is the Avoid node `G !w`, n3 the root.
    assert!(Runtime::new(&rewrite(f(0, 0.5, 0.6))).is_ok());
    for bad in [
        f(3, 0.5, 0.6),
        f(9, 0.5, 0.6),
        f(0, 0.6, 0.5),
        f(0, f32::NAN, 0.6),
    ] {
        assert_eq!(
            Runtime::new(&rewrite(bad)).unwrap_err(),
            BlobError::Field("safety"),
            "{bad:?}"
        );
    }
    let text = std::fs::read_to_string(format!(
        "{}/../specs/two_goals.tl",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let (_, dvg) = dvgc::spec_to_dvg(&Source::new("two_goals.tl", text)).unwrap();
    let e = dvgc::blob::with_safety_filter(&blob, &dvg, Some(3), 0.5, 0.6).unwrap_err();
    assert!(e.to_string().contains("n0 `G !w`"), "{e}");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 3000, ..ProptestConfig::default() })]

    #[test]
    fn mutations_with_a_fixed_crc_never_panic(
        which in 0usize..6,
        edits in prop::collection::vec((any::<prop::sample::Index>(), 0u8..4, any::<u8>()), 1..8),
    ) {
        static BLOBS: std::sync::OnceLock<[Vec<u8>; 6]> = std::sync::OnceLock::new();
        let blobs = BLOBS.get_or_init(|| {
            [
                compiled("two_goals.tl"),
                compiled("grid_reach_until.tl"),
                filtered(),
                network(1),
                shared(2),
                deep(3),
            ]
        });
        let mut blob = blobs[which].clone();
        for (at, op, byte) in edits {
            let i = HEADER_BYTES + at.index(blob.len() - HEADER_BYTES);
            match op {
                0 => blob[i] = byte,
                1 => blob[i] ^= 1 << (byte % 8),
                2 => { blob.remove(i); }
                _ => blob.insert(i, byte),
            }
            if blob.len() <= HEADER_BYTES { break; }
        }
        recrc(&mut blob);
        drive(&blob);
    }
}

/// The networks section of a blob that parses.
fn net_tables(blob: &[u8]) -> dvg_runtime::networks::NetTables<'_> {
    match dvg_runtime::blob::Blob::parse(blob).unwrap().payload.oracle {
        dvg_runtime::blob::OracleSection::Networks(t) => t,
        dvg_runtime::blob::OracleSection::Grid(_) => panic!("not a networks blob"),
    }
}

/// A networks blob with its networks section's tables changed by `edit`,
/// framed again.
fn rewritten<'a>(
    blob: &'a [u8],
    edit: impl FnOnce(&mut dvg_runtime::networks::NetTables<'a>),
) -> Vec<u8> {
    use dvg_runtime::blob::OracleSection;
    let mut payload = dvg_runtime::blob::Blob::parse(blob).unwrap().payload;
    let OracleSection::Networks(t) = &mut payload.oracle else {
        panic!("not a networks blob");
    };
    edit(t);
    let body = postcard::to_allocvec(&payload).unwrap();
    let mut out = vec![0u8; HEADER_BYTES + body.len()];
    dvg_runtime::blob::frame(&body, &mut out).unwrap();
    out
}

/// A networks blob with its agent and node views replaced (`None`: kept).
fn with_views<'a>(
    blob: &'a [u8],
    agent_views: Option<&'a [u8]>,
    node_views: Option<&'a [u8]>,
) -> Vec<u8> {
    rewritten(blob, |t| {
        if let Some(v) = agent_views {
            t.agent_views = v;
        }
        if let Some(v) = node_views {
            t.node_views = v;
        }
    })
}

/// A shared actor's views that are not `agents × state_dim` indices into
/// the state are refused: too short, too long, an index past the state.
/// Unchanged, the blob flies every agent.
#[test]
fn bad_agent_views_are_refused() {
    use dvg_runtime::networks::NetworkError;
    let blob = shared(3);
    let mut rt = Runtime::new(&blob).unwrap();
    let dim = usize::from(rt.blob().payload.state_dim);
    let step = rt.step(&vec![0.5; dim]).unwrap();
    assert_eq!(step.agent_actions().len(), 3);
    let rewrite = |views: &[u8]| with_views(&blob, Some(views), None);
    let t = net_tables(&blob);
    let good = t.agent_views.to_vec();
    assert_eq!(good.len(), 3 * dim * 2);
    assert!(Runtime::new(&rewrite(&good)).is_ok());
    let mut past = good.clone();
    past[2 * dim + 4..2 * dim + 6].copy_from_slice(&(dim as u16).to_le_bytes());
    let mut longer = good.clone();
    longer.extend([0, 0]);
    for bad in [&good[..good.len() - 2], &longer[..], &past[..]] {
        assert_eq!(
            Runtime::new(&rewrite(bad)).unwrap_err(),
            BlobError::Networks(NetworkError::AgentViews),
            "{} bytes",
            bad.len()
        );
    }
    // Without views the shared actor (9 outputs, the agents' one-hot in
    // its input) does not fit a joint actor's shape.
    assert_eq!(
        Runtime::new(&rewrite(&[])).unwrap_err(),
        BlobError::Networks(NetworkError::Layers)
    );
}

/// A task whose whole-state input is wider than the runtime's layers gets
/// node views: depth 64 has a state of 264 numbers (an agent's position
/// and velocity, 4; its obstacle clearance, 1; each target's centre,
/// sparse and dense predicate, 4 × 64; obstacles, oob and collide, 3) and
/// 65 nodes, 329 in all; its node views are the 8 numbers that are no
/// target's and two targets' 4 (16), then the agent's 16 landmark
/// distances, so its random networks read 32 + 65 inputs, and depth
/// 128's 32 + 129. Depth 32 (136 + 33) fits whole. A
/// shared actor, which has no node views, is refused with the widths and
/// what to change.
#[test]
fn networks_wider_than_the_runtime_read_node_views() {
    let policy = |family, n, shared| {
        let text = dvgc::gen::spec_text(family, n).unwrap();
        let (spec, dvg) = dvgc::spec_to_dvg(&Source::new("gen.tl", text)).unwrap();
        dvgc::blob::networks::random_networks(&spec, &dvg, 0, shared).map(|p| {
            let blob = dvgc::blob::networks::network_blob(&spec, &dvg, &p).unwrap();
            let mut rt = Runtime::new(&blob).unwrap();
            let dim = usize::from(rt.blob().payload.state_dim);
            rt.step(&vec![0.5; dim]).unwrap();
            let t = net_tables(&blob);
            (
                p.actor.layers[0].inputs,
                t.node_views.len(),
                t.landmarks.len(),
            )
        })
    };
    use dvgc::gen::Family::{Agents, Depth};
    assert_eq!(policy(Depth, 32, false).unwrap(), (136 + 33, 0, 0));
    let code = 16 * 14;
    assert_eq!(
        policy(Depth, 64, false).unwrap(),
        (32 + 65, 65 * 16 * 2, code)
    );
    assert_eq!(
        policy(Depth, 128, false).unwrap(),
        (32 + 129, 129 * 16 * 2, code)
    );
    // Agents 4 with a shared actor: 4 × 5 agent numbers, 6 pair distances,
    // 4 × 4 target numbers, 3 predicates (45); 16 nodes.
    assert!(policy(Agents, 4, true).is_ok());
    let text = dvgc::gen::spec_text(Depth, 64).unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&Source::new("depth.tl", text)).unwrap();
    let err = dvgc::blob::networks::random_networks(&spec, &dvg, 0, true)
        .map(|_| ())
        .unwrap_err();
    let text = err.to_string();
    assert!(
        matches!(
            err,
            dvgc::blob::BlobWriteError::InputTooWide {
                state: 264,
                nodes: 65
            }
        ),
        "{err:?}"
    );
    assert!(
        text.contains("329 wide") && text.contains("at most 256"),
        "{text}"
    );
    assert!(text.contains("node_views = true"), "{text}");
}

/// Node views that are not `nodes × width` indices into the state (or
/// padding) are refused: too short, one byte long, an index past the
/// state, with agent views beside them. Unchanged, the blob flies.
#[test]
fn bad_node_views_are_refused() {
    use dvg_runtime::networks::{NetworkError, PAD};
    let blob = deep(2);
    let rewrite = |node_views: &[u8], agent_views: &[u8]| {
        with_views(&blob, Some(agent_views), Some(node_views))
    };
    let t = net_tables(&blob);
    let good = t.node_views.to_vec();
    let dim = 264u16;
    assert_eq!(good.len(), 65 * 16 * 2);
    assert!(Runtime::new(&rewrite(&good, &[])).is_ok());
    // Padding is allowed anywhere; the state's last number too.
    let mut padded = good.clone();
    padded[..2].copy_from_slice(&PAD.to_le_bytes());
    padded[2..4].copy_from_slice(&(dim - 1).to_le_bytes());
    assert!(Runtime::new(&rewrite(&padded, &[])).is_ok());
    let mut past = good.clone();
    past[40..42].copy_from_slice(&dim.to_le_bytes());
    let agents = vec![0u8; 2 * usize::from(dim)];
    for (bad, agent_views) in [
        (&good[..good.len() - 2], &[][..]),
        (&good[..1], &[][..]),
        (&past[..], &[][..]),
        (&good[..], &agents[..]),
    ] {
        assert_eq!(
            Runtime::new(&rewrite(bad, agent_views)).unwrap_err(),
            BlobError::Networks(NetworkError::NodeViews),
            "{} bytes",
            bad.len()
        );
    }
    // Without views the networks (97 inputs) do not fit the whole state,
    // and the landmarks have no view to follow.
    assert_eq!(
        Runtime::new(&rewrite(&[], &[])).unwrap_err(),
        BlobError::Networks(NetworkError::Landmarks)
    );
    let no_code = with_landmarks(&blob, Some(&[]), &[]);
    assert_eq!(
        Runtime::new(&no_code).unwrap_err(),
        BlobError::Networks(NetworkError::Layers)
    );
}

/// A networks blob with its landmark code (and, given, its node views)
/// replaced.
fn with_landmarks<'a>(
    blob: &'a [u8],
    node_views: Option<&'a [u8]>,
    landmarks: &'a [u8],
) -> Vec<u8> {
    rewritten(blob, |t| {
        if let Some(v) = node_views {
            t.node_views = v;
        }
        t.landmarks = landmarks;
    })
}

/// Landmarks the runtime cannot compute are refused: a partial entry, a
/// position whose y would be past the state, a centre or radius that is
/// not a number, a code without node views. The grid by hand: 16 entries
/// for agent0.pos (state number 0) at ±1.25 and ±3.75 m, x fastest, each
/// less 2.5 m.
#[test]
fn bad_landmarks_are_refused() {
    use dvg_runtime::networks::{NetworkError, LANDMARK_BYTES};
    let blob = deep(2);
    let good = net_tables(&blob).landmarks.to_vec();
    assert_eq!(good.len(), 16 * LANDMARK_BYTES);
    let entry = |k: usize| {
        let e = &good[k * LANDMARK_BYTES..][..LANDMARK_BYTES];
        let f = |at: usize| f32::from_le_bytes(e[at..at + 4].try_into().unwrap());
        (u16::from_le_bytes([e[0], e[1]]), f(2), f(6), f(10))
    };
    assert_eq!(entry(0), (0, -3.75, -3.75, 2.5));
    assert_eq!(entry(1), (0, -1.25, -3.75, 2.5));
    assert_eq!(entry(6), (0, 1.25, -1.25, 2.5));
    assert_eq!(entry(15), (0, 3.75, 3.75, 2.5));
    assert!(Runtime::new(&with_landmarks(&blob, None, &good)).is_ok());
    let dim = 264u16;
    let mut past = good.clone();
    past[..2].copy_from_slice(&(dim - 1).to_le_bytes());
    let mut nan = good.clone();
    nan[2..6].copy_from_slice(&f32::NAN.to_le_bytes());
    let mut inf = good.clone();
    inf[20..24].copy_from_slice(&f32::INFINITY.to_le_bytes());
    let mut radius = good.clone();
    radius[10..14].copy_from_slice(&f32::NAN.to_le_bytes());
    for bad in [
        &good[..good.len() - 1],
        &past[..],
        &nan[..],
        &inf[..],
        &radius[..],
    ] {
        assert_eq!(
            Runtime::new(&with_landmarks(&blob, None, bad)).unwrap_err(),
            BlobError::Networks(NetworkError::Landmarks),
            "{} bytes",
            bad.len()
        );
    }
    // Without the code the networks (97 inputs) read 16 too many.
    assert_eq!(
        Runtime::new(&with_landmarks(&blob, None, &[])).unwrap_err(),
        BlobError::Networks(NetworkError::Layers)
    );
}
