//! Host tests of the app: frame reassembly under loss, duplication and
//! reordering; random packets; the action convention against the
//! simulator's motion; the flight supervisor's timeline against numbers
//! worked out by hand; the app end to end on grid and network blobs.

use crate::app::{velocity, App, DvgCommand, DVG_FLY, DVG_IDLE, DVG_RELEASE};
use crate::flight::{emergency_descent, Phase};
use crate::frame::{encode, packet_len, Drop, Reassembly, MAX_FRAGMENTS, MTU, PER_FRAGMENT};
use dvgc::quant::SplitMix64;

pub(crate) fn packets(seq: u16, hint: u8, state: &[f32]) -> Vec<Vec<u8>> {
    let mut out = [[0u8; MTU]; MAX_FRAGMENTS];
    let n = encode(seq, hint, state, &mut out);
    (0..n)
        .map(|k| out[k][..packet_len(state.len(), k)].to_vec())
        .collect()
}

#[test]
fn frames_reassemble_in_any_order_and_drop_duplicates_and_stale() {
    let mut rng = SplitMix64(1);
    for dim in [1usize, 2, 13, 14, 30, 130] {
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
fn a_frame_fits_the_firmwares_ten_packet_queue() {
    // crazyflie-firmware's appchannelInit: xQueueCreate(10, ...).
    assert_eq!(MAX_FRAGMENTS, 10);
    let mut r = Reassembly::new(130);
    assert_eq!(
        r.push(&[1, 0, 0x0B, 0xFF, 0, 0]),
        Err(Drop::BadFragment),
        "11 fragments"
    );
    let state = vec![0.5f32; 131];
    assert_eq!(packets(1, 0xFF, &state).len(), 10, "cut to 130 values");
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

fn grid_blob() -> Vec<u8> {
    std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../qemu/blobs/two_goals.dvgb"
    ))
    .unwrap()
}

fn network_blob(spec: &str) -> Vec<u8> {
    let text =
        std::fs::read_to_string(format!("{}/../../specs/{spec}", env!("CARGO_MANIFEST_DIR")))
            .unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("spec.tl", text)).unwrap();
    let policy = dvgc::blob::networks::random_policy(&spec, &dvg, 3).unwrap();
    dvgc::blob::networks::network_blob(&spec, &dvg, &policy).unwrap()
}

/// Where one simulator step from rest takes an agent under `action`.
fn sim_displacement(action: u8) -> [f32; 2] {
    let (mut px, mut py, mut vx, mut vy) = ([0.0f32], [0.0f32], [0.0f32], [0.0f32]);
    dvg_sim::double_int::step_agents(&mut px, &mut py, &mut vx, &mut vy, &[action]);
    [px[0], py[0]]
}

/// The axis convention, against the simulator's motion: every action of
/// a network blob commands the drone in the direction the trained agent
/// moved under it. (The app once decoded `(a / 3, a % 3)` where the
/// simulator moves `(a % 3, a / 3)`; this test fails on that.)
#[test]
fn every_action_flies_the_way_the_simulator_moves() {
    let blob = network_blob("herding.tl");
    let rt = dvg_runtime::Runtime::new(&blob).unwrap();
    let mut seen = 0;
    for a in 0..9u8 {
        let (vx, vy) = velocity(&rt, a, 0.4);
        let d = sim_displacement(a);
        assert_eq!(
            (
                vx.signum() as i8 * (vx != 0.0) as i8,
                vy.signum() as i8 * (vy != 0.0) as i8
            ),
            (
                d[0].signum() as i8 * (d[0].abs() > 1e-6) as i8,
                d[1].signum() as i8 * (d[1].abs() > 1e-6) as i8
            ),
            "action {a}: app ({vx}, {vy}), simulator moved {d:?}"
        );
        let c = dvg_sim::double_int::command(a);
        assert_eq!((vx, vy), (c[0] * 0.4, c[1] * 0.4), "action {a}");
        seen += (d[0].abs() > 1e-6 && d[1].abs() < 1e-6) as i32;
    }
    assert_eq!(seen, 2, "two actions move along x only");
    assert_eq!(velocity(&rt, 9, 0.4), (0.0, 0.0), "outside the set");
}

/// Grid actions, written out by hand: the map is printed north up, so
/// "up" (the row above) is +y and "right" (the next column) is +x.
#[test]
fn grid_actions_fly_north_up() {
    let blob = grid_blob();
    let rt = dvg_runtime::Runtime::new(&blob).unwrap();
    let by_hand = [
        (0, (0.0, 0.0)),
        (1, (0.0, 0.5)),
        (2, (0.0, -0.5)),
        (3, (-0.5, 0.0)),
        (4, (0.5, 0.0)),
    ];
    for (a, v) in by_hand {
        assert_eq!(velocity(&rt, a, 0.5), v, "action {a}");
    }
}

fn fly(c: &DvgCommand) -> (f32, f32, f32) {
    assert_eq!(c.kind, DVG_FLY, "{c:?}");
    (c.vx, c.vy, c.z)
}

fn close(a: f32, b: f32) -> bool {
    (a - b).abs() < 1e-4
}

/// The supervisor's timeline on the grid blob, every number worked out by
/// hand from the stated rates: climb 0.3 m/s, descent 0.2 m/s, hover after
/// 200 ms, land after 1 s, cut 500 ms after touchdown at 0.05 m.
#[test]
fn nothing_before_the_first_frame_then_climb_fly_hover_land_release() {
    let blob = grid_blob();
    let mut app = App::new(&blob, 0, 0.5, 0.5).unwrap();
    let mut rt = dvg_runtime::Runtime::new(&blob).unwrap();
    for t in (0..2000).step_by(10) {
        assert_eq!(app.tick(t).kind, DVG_IDLE, "no frame yet: nothing sent");
    }
    assert_eq!(
        app.on_packet(&[1, 2, 3], 2000, 0.0).kind,
        DVG_IDLE,
        "a bad packet flies nothing"
    );
    assert_eq!(app.stats.dropped, 1);
    // Frames at 50 ms from t = 2000 (cell (1, 1), then (1, 2)); ticks in between.
    let mut t = 2000;
    let mut z = 0.0f32;
    for seq in 1..=40u16 {
        let cell = if seq % 2 == 1 {
            [1.0f32, 1.0]
        } else {
            [1.0, 2.0]
        };
        let c = app.on_packet(&packets(seq, 0xFF, &cell)[0], t, 0.02);
        let want = rt.step(&cell).unwrap();
        let (vx, vy, zc) = fly(&c);
        assert_eq!((vx, vy), velocity(&rt, want.actions[0], 0.5));
        assert_eq!((c.node, c.seq, c.answered), (want.node.unwrap(), seq, 1));
        if seq == 1 {
            assert!(
                close(zc, 0.02),
                "take-off starts at the estimated height, {zc}"
            );
            z = 0.02;
        } else {
            // 50 ms at 0.3 m/s: 0.015 m per frame until 0.5 m.
            z = (z + 0.015).min(0.5);
            assert!(close(zc, z), "frame {seq}: z {zc}, want {z}");
        }
        for dt in [10, 20, 30, 40] {
            let c = app.tick(t + dt);
            assert_eq!(c.answered, 0);
            assert_eq!((c.vx, c.vy), (vx, vy), "the policy's velocity stands");
        }
        t += 50;
    }
    assert!(close(z, 0.5), "at cruise height after 2 s");
    let last = t - 50;
    // Hover 200 ms after the last frame, land after 1 s.
    assert_eq!(
        app.tick(last + 190).phase,
        Phase::Flying as u8,
        "190 ms: still flying"
    );
    let c = app.tick(last + 200);
    assert_eq!((c.vx, c.vy, c.phase), (0.0, 0.0, Phase::Hovering as u8));
    assert!(close(c.z, 0.5));
    for k in 21..100 {
        let c = app.tick(last + 10 * k);
        assert_eq!((c.vx, c.vy), (0.0, 0.0));
        assert!(close(c.z, 0.5));
    }
    let mut released = None;
    let mut prev = 0.5f32;
    for k in 100..500 {
        let now = last + 10 * k;
        let c = app.tick(now);
        match c.kind {
            DVG_FLY => {
                assert!(prev - c.z <= 0.2 * 0.01 + 1e-5, "descends at most 0.2 m/s");
                assert!(c.z >= 0.05 - 1e-6);
                prev = c.z;
            }
            DVG_RELEASE => {
                assert!(released.is_none(), "released once");
                released = Some(now - last);
            }
            _ => assert!(released.is_some(), "idle only after the release"),
        }
    }
    // Land from 1000 ms: 0.45 m at 0.2 m/s is 2250 ms, then 500 ms at 0.05 m.
    let r = released.expect("the landing ends in a release");
    assert!(
        (3740..=3760).contains(&r),
        "released {r} ms after the last frame"
    );
    assert_eq!(app.stats.hovers, 1);
    assert_eq!(app.stats.landings, 1);
    // Landed: frames are counted, not flown; a resume flies again.
    let c = app.on_packet(&packets(100, 0xFF, &[1.0, 1.0])[0], last + 6000, 0.0);
    assert_eq!(c.kind, DVG_IDLE);
    assert_eq!(app.stats.ignored, 1);
    app.resume();
    let c = app.on_packet(&packets(101, 0xFF, &[1.0, 1.0])[0], last + 6010, 0.01);
    assert_eq!(c.kind, DVG_FLY);
    assert!(close(c.z, 0.01));
}

#[test]
fn a_fault_stops_at_once_then_hovers_and_lands() {
    let blob = grid_blob();
    let mut app = App::new(&blob, 0, 0.5, 0.5).unwrap();
    let mut t = 0;
    // (1, 2): the policy moves there.
    let c = app.on_packet(&packets(1, 0xFF, &[1.0, 2.0])[0], t, 0.5);
    assert_ne!((c.vx, c.vy), (0.0, 0.0), "the policy moves");
    // Frames outside the map fault: zero velocity from the first.
    for seq in 2..40u16 {
        t += 50;
        let c = app.on_packet(&packets(seq, 0xFF, &[0.0, 0.0])[0], t, 0.5);
        assert_eq!((c.kind, c.vx, c.vy, c.node), (DVG_FLY, 0.0, 0.0, u16::MAX));
        let phase = if t >= 1000 {
            Phase::Landing
        } else if t >= 200 {
            Phase::Hovering
        } else {
            Phase::Flying
        };
        assert_eq!(c.phase, phase as u8, "t = {t}");
    }
    assert_eq!(app.stats.faults, 38);
    // A good frame during the landing climbs back.
    let z_low = app.tick(t + 10).z;
    let c = app.on_packet(&packets(50, 0xFF, &[1.0, 1.0])[0], t + 60, 0.5);
    assert_eq!(c.phase, Phase::Flying as u8);
    assert!(c.z > z_low, "climbs back: {} > {z_low}", c.z);
}

#[test]
fn the_node_hint_moves_the_runtime_to_the_teams_node() {
    let blob = grid_blob();
    let mut app = App::new(&blob, 0, 0.5, 0.5).unwrap();
    let c = app.on_packet(&packets(6, 0, &[1.0, 1.0])[0], 0, 0.0);
    assert_eq!(c.node, 0, "hinted to the Avoid leaf n0");
}

#[test]
fn emergency_descent_by_hand() {
    assert_eq!(emergency_descent(0.5, 0), Some(0.5));
    assert!(close(emergency_descent(0.5, 1000).unwrap(), 0.3));
    assert!(close(emergency_descent(0.5, 2250).unwrap(), 0.05));
    assert!(close(emergency_descent(0.5, 2749).unwrap(), 0.05));
    assert_eq!(emergency_descent(0.5, 2750), None);
    assert_eq!(
        emergency_descent(f32::NAN, 499),
        Some(0.0),
        "unknown height: hold at 0"
    );
    assert_eq!(emergency_descent(f32::NAN, 500), None);
}

#[test]
fn a_network_policy_commands_the_agents_own_velocity() {
    let blob = network_blob("herding.tl");
    let dim = usize::from(
        dvg_runtime::Runtime::new(&blob)
            .unwrap()
            .blob()
            .payload
            .state_dim,
    );
    let mut rng = SplitMix64(4);
    for agent in 0..2u8 {
        let mut app = App::new(&blob, agent, 0.4, 0.5).unwrap();
        let mut rt = dvg_runtime::Runtime::new(&blob).unwrap();
        for seq in 0..50u16 {
            let state: Vec<f32> = (0..dim)
                .map(|_| (rng.symmetric() * 4000.0).round() / 1000.0)
                .collect();
            let mut last = None;
            for p in packets(seq, 0xFF, &state) {
                last = Some(app.on_packet(&p, u32::from(seq) * 20, 0.5));
            }
            let c = last.unwrap();
            let want = rt.step(&state).unwrap();
            let a = want.actions[usize::from(agent)];
            let sim = dvg_sim::double_int::command(a);
            assert_eq!((c.vx, c.vy), (sim[0] * 0.4, sim[1] * 0.4));
        }
    }
    assert!(
        App::new(&blob, 2, 0.4, 0.5).is_err(),
        "herding has 2 agents"
    );
    assert!(App::new(&blob, 0, f32::NAN, 0.5).is_err());
    assert!(App::new(&blob, 0, 0.4, -1.0).is_err());
}
