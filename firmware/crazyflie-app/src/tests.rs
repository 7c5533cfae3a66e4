//! Host tests of the app: frame reassembly under loss, duplication and
//! reordering; random packets; the watchdog; the app end to end on grid and
//! network blobs.

use crate::app::{velocity, App, DVG_HOVER, DVG_KEEP, DVG_STOP, DVG_VELOCITY};
use crate::frame::{encode, packet_len, Drop, Reassembly, MTU, PER_FRAGMENT};
use crate::watchdog::{Link, Watchdog};
use dvgc::quant::SplitMix64;

fn packets(seq: u16, hint: u8, state: &[f32]) -> Vec<Vec<u8>> {
    let mut out = [[0u8; MTU]; 15];
    let n = encode(seq, hint, state, &mut out);
    (0..n)
        .map(|k| out[k][..packet_len(state.len(), k)].to_vec())
        .collect()
}

#[test]
fn frames_reassemble_in_any_order_and_drop_duplicates_and_stale() {
    let mut rng = SplitMix64(1);
    for dim in [1usize, 2, 13, 14, 30, 195] {
        let mut r = Reassembly::new(dim);
        for seq in 0..40u16 {
            let state: Vec<f32> = (0..dim)
                .map(|_| (rng.symmetric() * 30.0 * 1000.0).round() / 1000.0)
                .collect();
            let mut ps = packets(seq.wrapping_mul(977), 0xFF, &state);
            // Shuffle, and send one fragment twice.
            for i in (1..ps.len()).rev() {
                ps.swap(i, (rng.next_u64() as usize) % (i + 1));
            }
            let dup = ps[0].clone();
            let mut done = None;
            for (k, p) in ps.iter().enumerate() {
                if let Some(f) = r.push(p).unwrap() {
                    done = Some((f.seq, f.state.to_vec()));
                }
                if k == 0 && ps.len() > 1 {
                    assert_eq!(r.push(&dup), Err(Drop::Duplicate));
                }
            }
            let (s, got) = done.expect("the frame completes");
            assert_eq!(s, seq.wrapping_mul(977));
            for (a, b) in got.iter().zip(&state) {
                assert!((a - b).abs() < 6e-4, "{a} vs {b}");
            }
            assert_eq!(
                r.push(&ps[0]).unwrap_err(),
                Drop::Stale,
                "a late copy of a finished frame"
            );
        }
    }
}

#[test]
fn a_newer_frame_replaces_an_incomplete_one() {
    let state: Vec<f32> = (0..30).map(|i| i as f32 / 10.0).collect();
    let mut r = Reassembly::new(30);
    let old = packets(5, 0xFF, &state);
    let new = packets(6, 0xFF, &state);
    assert_eq!(r.push(&old[0]), Ok(None));
    assert_eq!(r.push(&new[0]), Ok(None));
    assert_eq!(r.push(&old[1]), Err(Drop::Stale));
    assert_eq!(r.push(&new[1]), Ok(None));
    let f = r.push(&new[2]).unwrap().unwrap();
    assert_eq!(f.seq, 6);
    assert_eq!(f.state.len(), 30);
    assert!(r.push(&[1, 2, 3]).is_err());
    assert_eq!(r.push(&[0; 31]), Err(Drop::TooLong));
    assert_eq!(
        r.push(&[7, 0, 0x10, 0xFF]),
        Err(Drop::BadFragment),
        "index 1 of 0"
    );
    assert_eq!(
        r.push(&[7, 0, 0x03, 0xFF, 1]),
        Err(Drop::BadFragment),
        "odd value bytes"
    );
    assert_eq!(
        r.push(&[7, 0, 0x01, 0xFF, 1, 2]),
        Err(Drop::Shape),
        "one value for a 30-number state"
    );
    assert_eq!(PER_FRAGMENT, 13);
}

#[test]
fn random_packets_never_panic() {
    let mut rng = SplitMix64(2);
    let mut r = Reassembly::new(18);
    for _ in 0..200_000 {
        let len = (rng.next_u64() % 34) as usize;
        let p: Vec<u8> = (0..len).map(|_| rng.next_u64() as u8).collect();
        if let Ok(Some(f)) = r.push(&p) {
            assert_eq!(f.state.len(), 18);
        }
    }
}

#[test]
fn watchdog_hovers_after_200_ms_and_stops_after_1_s() {
    let mut w = Watchdog::default();
    assert_eq!(w.check(0), Link::Stop, "no frame yet");
    w.frame(u32::MAX - 50);
    assert_eq!(w.check((u32::MAX - 50).wrapping_add(199)), Link::Fresh);
    assert_eq!(
        w.check((u32::MAX - 50).wrapping_add(200)),
        Link::Hover,
        "across the clock's wrap"
    );
    assert_eq!(w.check((u32::MAX - 50).wrapping_add(999)), Link::Hover);
    assert_eq!(w.check((u32::MAX - 50).wrapping_add(1000)), Link::Stop);
}

fn grid_blob() -> Vec<u8> {
    std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../qemu/blobs/two_goals.dvgb"
    ))
    .unwrap()
}

#[test]
fn the_app_follows_the_runtime_and_the_watchdog() {
    let blob = grid_blob();
    let mut app = App::new(&blob, 0, 0.5).unwrap();
    let mut rt = dvg_runtime::Runtime::new(&blob).unwrap();
    assert_eq!(app.tick(0).kind, DVG_STOP, "no frame yet");
    let mut t = 0;
    for (seq, cell) in [(1u16, [1.0f32, 1.0]), (2, [1.0, 2.0]), (3, [1.0, 3.0])] {
        t += 50;
        let ps = packets(seq, 0xFF, &cell);
        let c = app.on_packet(&ps[0], t);
        let want = rt.step(&cell).unwrap();
        assert_eq!(c.kind, DVG_VELOCITY);
        assert_eq!(c.seq, seq);
        assert_eq!(c.node, want.node.unwrap());
        assert_eq!((c.vx, c.vy), velocity(want.actions[0], 5, 0.5));
        assert_eq!(app.tick(t + 100).kind, DVG_KEEP);
    }
    assert_eq!(app.tick(t + 200).kind, DVG_HOVER);
    assert_eq!(app.tick(t + 1000).kind, DVG_STOP);
    let ps = packets(4, 0xFF, &[2.0, 3.0]);
    assert_eq!(
        app.on_packet(&ps[0], t + 1100).kind,
        DVG_VELOCITY,
        "a new frame resumes control"
    );
    assert_eq!(app.stats.frames, 4);
    assert_eq!(app.stats.hovers, 1);
    assert!(app.stats.stops >= 1);
    // A frame outside the map faults: the safe action (stay) is commanded.
    let ps = packets(5, 0xFF, &[0.0, 0.0]);
    let c = app.on_packet(&ps[0], t + 1150);
    assert_eq!((c.kind, c.vx, c.vy), (DVG_VELOCITY, 0.0, 0.0));
    assert_eq!(app.stats.faults, 1);
    // The node hint moves the runtime to the team's node.
    let ps = packets(6, 0, &[1.0, 1.0]);
    let c = app.on_packet(&ps[0], t + 1200);
    assert_eq!(c.node, 0, "hinted to the Avoid leaf n0");
}

#[test]
fn a_network_policy_commands_the_agents_own_velocity() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../specs/herding.tl"
    ))
    .unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("herding.tl", text)).unwrap();
    let policy = dvgc::blob::networks::random_policy(&spec, &dvg, 3).unwrap();
    let blob = dvgc::blob::networks::network_blob(&spec, &dvg, &policy).unwrap();
    let mut rng = SplitMix64(4);
    for agent in 0..2u8 {
        let mut app = App::new(&blob, agent, 0.4).unwrap();
        let mut rt = dvg_runtime::Runtime::new(&blob).unwrap();
        for seq in 0..50u16 {
            let state: Vec<f32> = (0..policy.layout.dim)
                .map(|_| (rng.symmetric() * 4000.0).round() / 1000.0)
                .collect();
            let mut last = None;
            for p in packets(seq, 0xFF, &state) {
                last = Some(app.on_packet(&p, u32::from(seq) * 20));
            }
            let c = last.unwrap();
            let want = rt.step(&state).unwrap();
            assert_eq!(
                (c.vx, c.vy),
                velocity(want.actions[usize::from(agent)], 9, 0.4)
            );
        }
    }
    assert!(App::new(&blob, 2, 0.4).is_none(), "herding has 2 agents");
}
