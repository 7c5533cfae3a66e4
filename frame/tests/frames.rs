//! The frame codec against the golden packets (bytes from an independent
//! implementation) and against the attacks the tags and counters exist
//! for: a wrong key, replays, stale counters, tampering.
#![allow(
    clippy::unwrap_used,
    clippy::indexing_slicing,
    clippy::arithmetic_side_effects,
    clippy::panic
)]
use dvg_frame::auth::CounterSource;
use dvg_frame::report::{Report, ReportReader};
use dvg_frame::state::{encode, Received, Receiver, MAX_STATE, PER_FRAGMENT};
use dvg_frame::{golden, sync, Key, Reject};
use proptest::prelude::*;

fn key() -> Key {
    Key::new(golden::KEY_ID, &golden::KEY)
}

#[test]
fn encoder_writes_the_golden_packets() {
    let mut c = CounterSource::starting_at(golden::FIRST_COUNTER);
    let e = encode(&key(), &mut c, golden::HINT, &golden::STATE).unwrap();
    let packets: Vec<&[u8]> = e.packets().collect();
    assert_eq!(packets, [&golden::STATE_0[..], &golden::STATE_1[..]]);
    assert_eq!(e.seq, golden::FIRST_COUNTER);
    assert_eq!(sync::encode(&key(), &mut c).unwrap(), golden::SYNC);
    assert_eq!(
        golden::report().encode(&key(), golden::REPORT_COUNTER),
        golden::REPORT
    );
}

#[test]
fn receiver_reads_the_golden_packets() {
    let mut r = Receiver::new(key(), golden::STATE.len());
    // A fresh drone is 0x1_FFFE behind: only a sync brings it in step.
    assert!(r.push(&golden::STATE_0).is_err());
    let mut c = CounterSource::starting_at(golden::SYNC_START_COUNTER);
    assert_eq!(sync::encode(&key(), &mut c).unwrap(), golden::SYNC_START);
    assert_eq!(
        r.push(&golden::SYNC_START),
        Ok(Received::Synced(golden::SYNC_START_COUNTER))
    );
    assert_eq!(r.push(&golden::STATE_0), Ok(Received::Partial));
    match r.push(&golden::STATE_1) {
        Ok(Received::Frame(f)) => {
            assert_eq!(f.seq, golden::FIRST_COUNTER);
            assert_eq!(f.node_hint, Some(golden::HINT));
            assert_eq!(f.state, golden::STATE_READ);
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(
        r.push(&golden::SYNC),
        Ok(Received::Synced(golden::SYNC_COUNTER))
    );
    let mut reader = ReportReader::new(key());
    let (report, counter) = reader.read(&golden::REPORT, golden::SYNC_COUNTER).unwrap();
    assert_eq!(counter, golden::REPORT_COUNTER);
    let mut want = golden::report();
    want.position = [1.234, -0.5, 0.45];
    assert_eq!(report, want);
    assert_eq!(
        reader.read(&golden::REPORT, golden::SYNC_COUNTER),
        Err(Reject::Replay)
    );
}

/// A drone that has followed the host up to counter `at`.
fn in_step(at: u32, dim: usize) -> Receiver {
    let mut r = Receiver::new(key(), dim);
    let mut c = CounterSource::starting_at(at);
    r.push(&sync::encode(&key(), &mut c).unwrap()).unwrap();
    r
}

fn frame(at: u32, state: &[f32]) -> Vec<Vec<u8>> {
    let mut c = CounterSource::starting_at(at);
    let e = encode(&key(), &mut c, 0xFF, state).unwrap();
    e.packets().map(<[u8]>::to_vec).collect()
}

fn complete(r: &mut Receiver, packets: &[Vec<u8>]) -> Option<Vec<f32>> {
    let mut out = None;
    for p in packets {
        if let Ok(Received::Frame(f)) = r.push(p) {
            out = Some(f.state.to_vec());
        }
    }
    out
}

#[test]
fn wrong_key_replay_and_stale_counters_are_refused() {
    let state: Vec<f32> = (0..25).map(|i| i as f32 * 0.1).collect();
    let mut r = in_step(100, state.len());
    let good = frame(101, &state);
    assert_eq!(good.len(), 3);
    // Spoofed: the same packets signed with another key (same id).
    let mut spoofer = CounterSource::starting_at(101);
    let forged = encode(
        &Key::new(golden::KEY_ID, &[9; 16]),
        &mut spoofer,
        0xFF,
        &state,
    )
    .unwrap();
    for p in forged.packets() {
        assert_eq!(r.push(p), Err(Reject::Tag));
    }
    // Another key id.
    let mut other = CounterSource::starting_at(101);
    let other_id = encode(&Key::new(4, &golden::KEY), &mut other, 0xFF, &state).unwrap();
    for p in other_id.packets() {
        assert_eq!(r.push(p), Err(Reject::KeyId));
    }
    assert!(complete(&mut r, &good).is_some());
    // Replayed: every packet again, and the sync of counter 100.
    // (A recent replay is seen in the window.)
    for p in &good {
        assert_eq!(r.push(p), Err(Reject::Replay));
    }
    let mut old = CounterSource::starting_at(100);
    assert_eq!(
        r.push(&sync::encode(&key(), &mut old).unwrap()),
        Err(Reject::Replay)
    );
    // Stale: signed properly but with counters below the window.
    for p in frame(60, &state) {
        assert!(r.push(&p).is_err());
    }
    // An old replay (70 000 packets on) reconstructs to a counter it was
    // not signed with.
    let mut far = in_step(70_000, state.len());
    for p in &good {
        assert_eq!(far.push(p), Err(Reject::Tag));
    }
    // Still in step for the next real frame.
    assert_eq!(complete(&mut r, &frame(104, &state)).unwrap().len(), 25);
}

#[test]
fn tampering_with_any_byte_is_refused() {
    let state: Vec<f32> = (0..12).map(|i| i as f32).collect();
    let packets = frame(11, &state);
    for (k, p) in packets.iter().enumerate() {
        for i in 0..p.len() {
            for bit in 0..8 {
                let mut r = in_step(10, state.len());
                if k == 1 {
                    r.push(&packets[0]).unwrap();
                }
                let mut bad = p.clone();
                bad[i] ^= 1 << bit;
                assert!(r.push(&bad).is_err(), "packet {k} byte {i} bit {bit}");
            }
        }
    }
}

#[test]
fn reordered_fragments_still_complete_their_frame_once() {
    let state: Vec<f32> = (0..25).map(|i| i as f32).collect();
    let mut r = in_step(10, state.len());
    let p = frame(11, &state);
    assert_eq!(r.push(&p[2]), Ok(Received::Partial));
    assert_eq!(r.push(&p[0]), Ok(Received::Partial));
    assert!(matches!(r.push(&p[1]), Ok(Received::Frame(f)) if f.state == state));
    for q in &p {
        assert_eq!(r.push(q), Err(Reject::Replay), "each counter once");
    }
    // A fragment of an older frame, in the window but late: stale.
    let old = frame(20, &state);
    let new = frame(23, &state);
    assert_eq!(r.push(&new[0]), Ok(Received::Partial));
    assert_eq!(r.push(&old[0]), Err(Reject::Stale));
    assert_eq!(complete(&mut r, &new[1..]).unwrap(), state);
    // A whole older frame, every fragment fresh in the window: stale.
    let mut r = in_step(10, state.len());
    let (a, b) = (frame(11, &state), frame(14, &state));
    assert!(complete(&mut r, &b).is_some());
    for q in &a {
        assert_eq!(r.push(q), Err(Reject::Stale));
    }
}

#[test]
fn a_fresh_drone_follows_a_young_host_and_a_sync_catches_up_an_old_one() {
    let state = [0.5f32; 4];
    let mut r = Receiver::new(key(), 4);
    assert_eq!(complete(&mut r, &frame(1, &state)).unwrap(), state);
    // 70 000 packets later without a sync: lost; with one: in step.
    assert!(complete(&mut r, &frame(70_000, &state)).is_none());
    let mut c = CounterSource::starting_at(70_001);
    r.push(&sync::encode(&key(), &mut c).unwrap()).unwrap();
    assert_eq!(complete(&mut r, &frame(70_002, &state)).unwrap(), state);
}

#[test]
fn reports_survive_a_drone_reboot_and_refuse_replays() {
    let mut reader = ReportReader::new(key());
    let report = golden::report();
    // The drone answers frames ending at counters 40 and 55.
    assert!(reader.read(&report.encode(&key(), 40), 41).is_ok());
    let old = report.encode(&key(), 55);
    assert_eq!(reader.read(&old, 60).unwrap().1, 55);
    assert_eq!(reader.read(&old, 60), Err(Reject::Replay));
    // Rebooted, the drone answers a frame at counter 1000.
    assert_eq!(
        reader.read(&report.encode(&key(), 1000), 1000).unwrap().1,
        1000
    );
    // Signed with another key.
    let forged = report.encode(&Key::new(golden::KEY_ID, &[1; 16]), 1001);
    assert_eq!(reader.read(&forged, 1001), Err(Reject::Tag));
    let r = Report { agent: 9, ..report };
    let mut bad = r.encode(&key(), 1002);
    bad[3] = 0;
    assert_eq!(reader.read(&bad, 1002), Err(Reject::Tag));
}

#[test]
fn encoder_refuses_a_state_longer_than_a_frame() {
    let mut c = CounterSource::starting_at(1);
    assert!(encode(&key(), &mut c, 0, &[0.0; MAX_STATE]).is_ok());
    assert!(encode(&key(), &mut c, 0, &[0.0; MAX_STATE + 1]).is_err());
    assert_eq!(PER_FRAGMENT, 10);
}

proptest! {
    /// Any state of any length up to the most, from any counter: the drone
    /// reads back every value to within half a millimetre (or the
    /// saturation).
    #[test]
    fn any_state_round_trips(
        state in prop::collection::vec(-40.0f32..40.0, 1..=MAX_STATE),
        at in 2u32..4_000_000_000,
        hint in any::<u8>(),
    ) {
        let mut r = in_step(at - 1, state.len());
        let mut c = CounterSource::starting_at(at);
        let e = encode(&key(), &mut c, hint, &state).unwrap();
        let mut got = None;
        for p in e.packets() {
            if let Ok(Received::Frame(f)) = r.push(p) {
                prop_assert_eq!(f.seq, at);
                prop_assert_eq!(f.node_hint, (hint != 0xFF).then_some(hint));
                got = Some(f.state.to_vec());
            }
        }
        let got = got.unwrap();
        for (a, b) in state.iter().zip(&got) {
            let want = a.clamp(-32.768, 32.767);
            prop_assert!((want - b).abs() <= 0.000_51, "{} vs {}", a, b);
        }
    }

    /// Random bytes never panic and never complete a frame.
    #[test]
    fn random_packets_are_refused(bytes in prop::collection::vec(any::<u8>(), 0..40)) {
        let mut r = in_step(5, 12);
        prop_assert!(!matches!(r.push(&bytes), Ok(Received::Frame(_))));
    }
}
