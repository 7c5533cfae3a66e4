//! Host tests of the app: the golden packets (bytes from an independent
//! implementation) flown as the runtime steps them; forged, replayed and
//! stale packets refused and counted; the action convention against the
//! simulator's motion; the flight supervisor's timeline against numbers
//! worked out by hand; the app end to end on grid and network blobs. The
//! frame codec itself is tested in `dvg-frame`.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use crate::app::{velocity, App, DvgCommand, DvgEstimate, DVG_FLY, DVG_IDLE, DVG_RELEASE};
use crate::flight::{emergency_descent, Phase};
use dvg_frame::auth::CounterSource;
use dvg_frame::report::ReportReader;
use dvg_frame::{golden, state, sync, Key};
use dvgc::quant::SplitMix64;

/// The key of these tests.
pub(crate) fn key() -> Key {
    Key::new(1, &[0x5a; 16])
}

/// The counter of frame `seq`'s first fragment (frames of these tests are
/// numbered 0, 1, …; 16 counters apart, so every frame is newer).
pub(crate) fn counter_of(seq: u16) -> u32 {
    u32::from(seq) * 16 + 1
}

/// Frame `seq`'s packets, signed with [`key`].
pub(crate) fn packets(seq: u16, hint: u8, state: &[f32]) -> Vec<Vec<u8>> {
    let mut c = CounterSource::starting_at(counter_of(seq));
    let e = state::encode(&key(), &mut c, hint, state).unwrap();
    e.packets().map(<[u8]>::to_vec).collect()
}

/// One agent, one target: a 12-number state, as the golden frame's.
const ONE_TARGET: &str =
    "env double_int { agents = 1, targets = 1 }\nap t = target0_dense\nspec F t\n";

#[test]
fn the_golden_packets_fly_the_state_they_carry() {
    let blob = network_blob_text(ONE_TARGET);
    let key = Key::new(golden::KEY_ID, &golden::KEY);
    let mut app = App::new(&blob, 0, 0.4, 0.5, key.clone()).unwrap();
    let mut rt = dvg_runtime::Runtime::new(&blob).unwrap();
    assert_eq!(rt.blob().payload.state_dim, 12);
    assert_eq!(app.on_packet(&golden::SYNC_START, 0, 0.0).kind, DVG_IDLE);
    assert_eq!(app.stats.syncs, 1);
    assert_eq!(app.on_packet(&golden::STATE_0, 5, 0.0).answered, 0);
    let c = app.on_packet(&golden::STATE_1, 6, 0.0);
    assert_eq!((c.answered, c.seq), (1, golden::FIRST_COUNTER));
    // The hint (node 7) is outside this 2-node graph: the runtime keeps
    // its own node; the twin steps the state the vectors say.
    let want = rt.step(&golden::STATE_READ).unwrap();
    assert_eq!(c.node, want.node.unwrap());
    assert_eq!((c.vx, c.vy), velocity(&rt, want.actions[0], 0.4));
    assert_eq!(app.stats.frames, 1);
    // The report answers with the frame's last counter.
    let est = DvgEstimate {
        x: 1.0,
        y: -2.0,
        z: 0.5,
        vx: 0.1,
        vy: 0.0,
        vz: 0.0,
        lighthouse: 0b11,
    };
    let mut reader = ReportReader::new(key);
    let (r, counter) = reader
        .read(&app.report(&est), golden::FIRST_COUNTER + 1)
        .unwrap();
    assert_eq!(counter, golden::FIRST_COUNTER + 1);
    assert_eq!((r.agent, r.node, r.frame_seq), (0, c.node, 0xFFFE));
    assert_eq!(
        (r.position, r.lighthouse, r.flags, r.phase),
        ([1.0, -2.0, 0.5], 0b11, 0, 1)
    );
}

#[test]
fn forged_replayed_and_stale_packets_are_refused_and_counted() {
    let blob = grid_blob();
    let mut app = App::new(&blob, 0, 0.5, 0.5, key()).unwrap();
    let good = packets(3, 0xFF, &[1.0, 1.0]);
    // Another key, same id: forged.
    let mut c = CounterSource::starting_at(counter_of(3));
    let forged = state::encode(&Key::new(1, &[0x5b; 16]), &mut c, 0xFF, &[1.0, 1.0]).unwrap();
    for p in forged.packets() {
        assert_eq!(
            app.on_packet(p, 0, 0.0).kind,
            DVG_IDLE,
            "a forged frame flies nothing"
        );
    }
    assert_eq!(app.stats.forged, 1);
    assert_eq!(app.on_packet(&good[0], 10, 0.0).kind, DVG_FLY);
    // Replayed: the same packet, and an older frame signed properly.
    for _ in 0..5 {
        assert_eq!(app.on_packet(&good[0], 20, 0.0).answered, 0);
    }
    assert_eq!(
        app.on_packet(&packets(1, 0xFF, &[1.0, 2.0])[0], 30, 0.0)
            .answered,
        0
    );
    assert_eq!(
        app.stats.replays + app.stats.forged + app.stats.dropped,
        1 + 6
    );
    assert_eq!(app.stats.frames, 1, "only the genuine frame was stepped");
    // An old sync.
    let mut old = CounterSource::starting_at(2);
    app.on_packet(&sync::encode(&key(), &mut old).unwrap(), 40, 0.0);
    assert_eq!(app.stats.syncs, 0);
    // The report of the next frame says packets were refused.
    assert_eq!(
        app.on_packet(&packets(4, 0xFF, &[1.0, 1.0])[0], 50, 0.0)
            .answered,
        1
    );
    let r = ReportReader::new(key())
        .read(&app.report(&DvgEstimate::default()), counter_of(4))
        .unwrap()
        .0;
    assert_eq!(
        r.flags & dvg_frame::report::flags::REFUSED,
        dvg_frame::report::flags::REFUSED
    );
}

/// A blob with a safety filter: the report says when it flew, and the
/// counter counts the frames. On two_goals' wall cells (`w`, column 4)
/// the Avoid node `G !w` is at −1, below the margin; on `a` it is 1.
#[test]
fn the_report_says_when_the_safety_filter_flew() {
    let text = std::fs::read_to_string(format!(
        "{}/../../specs/two_goals.tl",
        env!("CARGO_MANIFEST_DIR")
    ))
    .unwrap();
    let (_, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("two_goals.tl", text)).unwrap();
    let blob = dvgc::blob::with_safety_filter(&grid_blob(), &dvg, None, 0.5, 0.6).unwrap();
    let mut app = App::new(&blob, 0, 0.5, 0.5, key()).unwrap();
    let flag = dvg_frame::report::flags::SAFETY_FILTER;
    let flags_after = |app: &mut App, seq: u16, cell: [f32; 2], at: u32| {
        assert_eq!(
            app.on_packet(&packets(seq, 0xFF, &cell)[0], at, 0.0)
                .answered,
            1
        );
        ReportReader::new(key())
            .read(&app.report(&DvgEstimate::default()), counter_of(seq))
            .unwrap()
            .0
            .flags
    };
    assert_eq!(
        flags_after(&mut app, 1, [1.0, 1.0], 0) & flag,
        0,
        "on `a`: not filtered"
    );
    assert_eq!(
        flags_after(&mut app, 2, [1.0, 4.0], 10) & flag,
        flag,
        "on `w`: filtered"
    );
    assert_eq!(app.stats.filtered, 1);
    assert_eq!(
        flags_after(&mut app, 3, [1.0, 1.0], 20) & flag,
        0,
        "released on `a`"
    );
}

fn network_blob_text(text: &str) -> Vec<u8> {
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("spec.tl", text.to_string())).unwrap();
    let policy = dvgc::blob::networks::random_policy(&spec, &dvg, 3).unwrap();
    dvgc::blob::networks::network_blob(&spec, &dvg, &policy).unwrap()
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
    network_blob_text(&text)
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
/// 300 ms, land after 1 s, cut 500 ms after touchdown at 0.05 m.
#[test]
fn nothing_before_the_first_frame_then_climb_fly_hover_land_release() {
    let blob = grid_blob();
    let mut app = App::new(&blob, 0, 0.5, 0.5, key()).unwrap();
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
        assert_eq!(
            (c.node, c.seq, c.answered),
            (want.node.unwrap(), counter_of(seq), 1)
        );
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
    // Hover 300 ms after the last frame, land after 1 s.
    assert_eq!(
        app.tick(last + 290).phase,
        Phase::Flying as u8,
        "290 ms: still flying"
    );
    let c = app.tick(last + 300);
    assert_eq!((c.vx, c.vy, c.phase), (0.0, 0.0, Phase::Hovering as u8));
    assert!(close(c.z, 0.5));
    for k in 31..100 {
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
    let mut app = App::new(&blob, 0, 0.5, 0.5, key()).unwrap();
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
        } else if t >= 300 {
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
    let mut app = App::new(&blob, 0, 0.5, 0.5, key()).unwrap();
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
        let mut app = App::new(&blob, agent, 0.4, 0.5, key()).unwrap();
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
        App::new(&blob, 2, 0.4, 0.5, key()).is_err(),
        "herding has 2 agents"
    );
    assert!(App::new(&blob, 0, f32::NAN, 0.5, key()).is_err());
    assert!(App::new(&blob, 0, 0.4, -1.0, key()).is_err());
}
