//! The real C glue (`glue/app_main.c`, compiled by build.rs against
//! `glue/host-stubs`) run against a recording commander, app channel and
//! clock: nothing is commanded before the first frame, setpoints go at the
//! CRTP priority with the modes velocity mode needs, a lost link ends in a
//! bounded descent, one motors-off setpoint and one priority release, and
//! the panic path lands and then parks the task on a delay; every frame
//! is answered by a report signed with the built-in key and carrying the
//! estimator's variables.
//!
//! One test drives the whole timeline: the glue and the app are one
//! instance each (statics), as on the drone.

use std::collections::VecDeque;
use std::sync::{Condvar, Mutex};
use std::time::Duration;

use dvg_frame::auth::CounterSource;
use dvg_frame::report::ReportReader;
use dvg_frame::{state, Key};

use crate::{App, DVG_FLY};

/// The estimate the stub log table holds: `stateEstimate.{x, y, (z), vx,
/// vy, vz}` (z is the world's `z_estimate`) and `lighthouse.bsActive`.
const ESTIMATE: [f32; 6] = [1.25, -0.5, f32::NAN, 0.125, -0.25, 0.0];
const BS_ACTIVE: u32 = 0b101;
const VARS: [&str; 7] = ["x", "y", "z", "vx", "vy", "vz", "bsActive"];

/// crazyflie-firmware's `COMMANDER_PRIORITY_CRTP` (commander.h).
const PRIORITY_CRTP: i32 = 2;
/// `stab_mode_t` (stabilizer_types.h).
const MODE_DISABLE: u32 = 0;
const MODE_ABS: u32 = 1;
const MODE_VELOCITY: u32 = 2;

/// `point_t` of the stub header.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
struct Point {
    timestamp: u32,
    x: f32,
    y: f32,
    z: f32,
}

/// `setpoint_t` of the stub header (glue/host-stubs/commander.h).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
struct Setpoint {
    timestamp: u32,
    thrust: f32,
    position: Point,
    velocity: Point,
    velocity_body: bool,
    mode: [u32; 7],
}

#[derive(Debug)]
enum Event {
    Setpoint {
        at: u32,
        sp: Setpoint,
        priority: i32,
    },
    Relax {
        at: u32,
    },
    Reply(Vec<u8>),
    Delay,
}

#[derive(Default)]
struct World {
    now: u32,
    inbox: VecDeque<Vec<u8>>,
    overflow: bool,
    z_estimate: f32,
    events: Vec<Event>,
    /// Delays after which `vTaskDelay` blocks for good (the panic path's
    /// parking loop, once the test has seen enough).
    park_after_delays: Option<usize>,
}

static WORLD: Mutex<Option<World>> = Mutex::new(None);
static CHANGED: Condvar = Condvar::new();

fn with<R>(f: impl FnOnce(&mut World) -> R) -> R {
    let mut w = WORLD.lock().unwrap();
    let r = f(w.get_or_insert_with(World::default));
    CHANGED.notify_all();
    r
}

#[no_mangle]
extern "C" fn xTaskGetTickCount() -> u32 {
    with(|w| w.now)
}

#[no_mangle]
extern "C" fn vTaskDelay(ticks: u32) {
    let park = with(|w| {
        w.now = w.now.wrapping_add(ticks);
        w.events.push(Event::Delay);
        let delays = w
            .events
            .iter()
            .filter(|e| matches!(e, Event::Delay))
            .count();
        w.park_after_delays.is_some_and(|n| delays >= n)
    });
    if park {
        loop {
            std::thread::park();
        }
    }
}

#[no_mangle]
extern "C" fn uxTaskGetStackHighWaterMark(_: *mut core::ffi::c_void) -> u32 {
    100
}

/// # Safety
/// `name` is a C string.
#[no_mangle]
unsafe extern "C" fn logGetVarId(_: *const i8, name: *const i8) -> u16 {
    // SAFETY: the glue passes string literals.
    let name = unsafe { std::ffi::CStr::from_ptr(name) }.to_str().unwrap();
    VARS.iter()
        .position(|v| *v == name)
        .map_or(0xffff, |i| i as u16)
}

#[no_mangle]
extern "C" fn logGetFloat(id: u16) -> f32 {
    match id {
        2 => with(|w| w.z_estimate),
        i => ESTIMATE[usize::from(i)],
    }
}

#[no_mangle]
extern "C" fn logGetUint(id: u16) -> u32 {
    assert_eq!(id, 6, "only lighthouse.bsActive is read as an integer");
    BS_ACTIVE
}

#[no_mangle]
extern "C" fn appchannelHasOverflowOccurred() -> bool {
    with(|w| std::mem::take(&mut w.overflow))
}

/// # Safety
/// As the firmware's: `buffer` holds `max` bytes.
#[no_mangle]
unsafe extern "C" fn appchannelReceiveDataPacket(
    buffer: *mut u8,
    max: usize,
    timeout_ms: i32,
) -> usize {
    with(|w| match w.inbox.pop_front() {
        Some(p) => {
            let n = p.len().min(max);
            // SAFETY: the caller's buffer holds `max` bytes.
            unsafe { std::ptr::copy_nonoverlapping(p.as_ptr(), buffer, n) };
            n
        }
        None => {
            w.now = w.now.wrapping_add(timeout_ms as u32);
            0
        }
    })
}

/// # Safety
/// `data` holds `len` bytes.
#[no_mangle]
unsafe extern "C" fn appchannelSendDataPacket(data: *const u8, len: usize) -> i32 {
    // SAFETY: the caller passes `len` readable bytes.
    let bytes = unsafe { std::slice::from_raw_parts(data, len) }.to_vec();
    with(|w| w.events.push(Event::Reply(bytes)));
    1
}

/// # Safety
/// `sp` points to a setpoint.
#[no_mangle]
unsafe extern "C" fn commanderSetSetpoint(sp: *mut Setpoint, priority: i32) {
    // SAFETY: the glue passes its static setpoint.
    let sp = unsafe { *sp };
    with(|w| {
        let at = w.now;
        w.events.push(Event::Setpoint { at, sp, priority })
    });
}

#[no_mangle]
extern "C" fn commanderRelaxPriority() {
    with(|w| {
        let at = w.now;
        w.events.push(Event::Relax { at })
    });
}

extern "C" {
    fn dvgGlueInit() -> i32;
    fn dvgGlueStep();
    fn dvgGluePanic();
}

fn step() {
    // SAFETY: the glue's loop body; one thread runs it.
    unsafe { dvgGlueStep() }
}

fn take_events() -> Vec<Event> {
    with(|w| std::mem::take(&mut w.events))
}

/// The built-in key (the development key unless `DVG_KEY_FILE` is set).
fn key() -> Key {
    Key::new(crate::KEY_ID, &crate::KEY)
}

/// Frame `seq`'s first counter: frames 16 counters apart.
fn counter_of(seq: u16) -> u32 {
    u32::from(seq) * 16 + 1
}

/// The first (for a grid state, the only) packet of a frame.
fn frame(seq: u16, state: &[f32]) -> Vec<u8> {
    let mut c = CounterSource::starting_at(counter_of(seq));
    let e = state::encode(&key(), &mut c, 0xFF, state).unwrap();
    let first = e.packets().next().unwrap().to_vec();
    first
}

fn setpoints(events: &[Event]) -> Vec<(u32, Setpoint, i32)> {
    events
        .iter()
        .filter_map(|e| match e {
            Event::Setpoint { at, sp, priority } => Some((*at, *sp, *priority)),
            _ => None,
        })
        .collect()
}

#[test]
fn the_c_glue_commands_only_after_a_frame_lands_on_link_loss_and_parks_on_panic() {
    let blob = std::fs::read(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../qemu/blobs/two_goals.dvgb"
    ))
    .unwrap();
    assert_eq!(
        crate::BLOB,
        &blob[..],
        "these tests expect the default DVG_BLOB (two_goals)"
    );
    with(|w| w.z_estimate = 0.0);
    // SAFETY: the glue's init, once.
    assert_eq!(unsafe { dvgGlueInit() }, 0);

    // 1 s without frames: nothing at all reaches the commander.
    for _ in 0..100 {
        step();
    }
    let e = take_events();
    assert!(
        e.iter()
            .all(|e| !matches!(e, Event::Setpoint { .. } | Event::Relax { .. })),
        "{e:?}"
    );
    with(|w| w.overflow = true);
    step();
    assert_eq!(
        crate::dvg_app_stats().overflows,
        1,
        "the queue overflow is counted"
    );

    // Frames every 50 ms for 2 s; a host-side App with the glue's build
    // settings (agent 0, 0.3 m/s, 0.5 m) says what each step should command.
    let mut twin = App::new(&blob, 0, 0.3, 0.5, key()).unwrap();
    let mut want = Vec::new();
    let mut last_frame_at = 0;
    for seq in 1..=40u16 {
        let cell = if seq % 2 == 1 {
            [1.0f32, 1.0]
        } else {
            [1.0, 2.0]
        };
        let p = frame(seq, &cell);
        with(|w| w.inbox.push_back(p.clone()));
        let t0 = with(|w| w.now);
        last_frame_at = t0;
        want.push((twin.on_packet(&p, t0, 0.0), true, seq));
        step();
        for k in 1..=5 {
            want.push((twin.tick(t0 + 10 * k), false, seq));
            step();
        }
    }
    let e = take_events();
    let sps = setpoints(&e);
    assert_eq!(sps.len(), want.len(), "one setpoint per loop once flying");
    for ((_, sp, priority), (c, _, _)) in sps.iter().zip(&want) {
        assert_eq!(c.kind, DVG_FLY);
        assert_eq!(*priority, PRIORITY_CRTP);
        assert_eq!(
            sp.mode[..3],
            [MODE_VELOCITY, MODE_VELOCITY, MODE_ABS],
            "x, y velocity; z absolute"
        );
        assert!(!sp.velocity_body, "world frame");
        assert_eq!(
            (sp.velocity.x, sp.velocity.y, sp.position.z),
            (c.vx, c.vy, c.z)
        );
    }
    assert!(sps
        .iter()
        .any(|(_, sp, _)| sp.velocity.x != 0.0 || sp.velocity.y != 0.0));
    let replies: Vec<&Vec<u8>> = e
        .iter()
        .filter_map(|e| match e {
            Event::Reply(r) => Some(r),
            _ => None,
        })
        .collect();
    assert_eq!(replies.len(), 40, "one report per frame");
    let mut reader = ReportReader::new(key());
    for (r, (c, _, seq)) in replies.iter().zip(want.iter().filter(|w| w.1)) {
        let (report, counter) = reader.read(r, counter_of(*seq)).unwrap();
        assert_eq!(counter, counter_of(*seq), "signed with the frame's counter");
        assert_eq!((report.agent, report.node), (0, c.node));
        assert_eq!(report.frame_seq, counter_of(*seq) as u16);
        assert_eq!(report.phase, 1, "flying");
        assert_eq!(report.lighthouse, BS_ACTIVE as u8);
        assert_eq!(report.position[..2], [1.25, -0.5]);
        assert_eq!(report.velocity, [0.125, -0.25, 0.0]);
    }

    // The link goes quiet: hover, a bounded descent, motors off, release.
    for _ in 0..600 {
        step();
    }
    let e = take_events();
    let relax: Vec<u32> = e
        .iter()
        .filter_map(|e| match e {
            Event::Relax { at } => Some(*at),
            _ => None,
        })
        .collect();
    assert_eq!(relax.len(), 1, "released once");
    let sps = setpoints(&e);
    let (last_at, last, _) = *sps.last().unwrap();
    assert_eq!(
        last.mode, [MODE_DISABLE; 7],
        "the last setpoint cuts the motors"
    );
    assert_eq!(last_at, relax[0], "cut, then relax at once");
    for w in sps[..sps.len() - 1].windows(2) {
        let (dz, dt) = (w[0].1.position.z - w[1].1.position.z, w[1].0 - w[0].0);
        assert!(dz <= 0.2 * dt as f32 / 1000.0 + 1e-5, "descent ≤ 0.2 m/s");
        if w[1].0 >= last_frame_at + 300 {
            let v = (w[1].1.velocity.x, w[1].1.velocity.y);
            assert_eq!(v, (0.0, 0.0), "hovering from 300 ms after the last frame");
        }
    }
    let floor = sps[sps.len() - 2].1.position.z;
    assert!(
        (floor - 0.05).abs() < 1e-4,
        "cut at touchdown height, not {floor}"
    );

    // Fly again (the operator's resume), then panic: the glue lands from
    // the last commanded height and parks the task on delays.
    crate::dvg_app_resume();
    for seq in 41..=50u16 {
        with(|w| w.inbox.push_back(frame(seq, &[1.0, 1.0])));
        step();
        step();
    }
    let z_before = setpoints(&take_events()).last().unwrap().1.position.z;
    assert!(z_before > 0.0);
    // SAFETY: the panic path never returns; its thread stays parked.
    std::thread::spawn(|| unsafe { dvgGluePanic() });
    let mut w = WORLD.lock().unwrap();
    loop {
        let world = w.as_mut().unwrap();
        if world
            .events
            .iter()
            .any(|e| matches!(e, Event::Relax { .. }))
        {
            let delays = world
                .events
                .iter()
                .filter(|e| matches!(e, Event::Delay))
                .count();
            world.park_after_delays = Some(delays + 3);
            break;
        }
        let (g, timeout) = CHANGED.wait_timeout(w, Duration::from_secs(20)).unwrap();
        assert!(!timeout.timed_out(), "the panic path never released");
        w = g;
    }
    drop(w);
    // Let it reach its parking delays.
    let deadline = std::time::Instant::now() + Duration::from_secs(20);
    loop {
        let parked = with(|w| {
            let after_relax = w
                .events
                .iter()
                .skip_while(|e| !matches!(e, Event::Relax { .. }))
                .filter(|e| matches!(e, Event::Delay))
                .count();
            after_relax >= 3
        });
        if parked {
            break;
        }
        assert!(
            std::time::Instant::now() < deadline,
            "the panic path did not park"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let e = take_events();
    let sps = setpoints(&e);
    assert!(
        (sps[0].1.position.z - z_before).abs() < 0.01,
        "starts at the last height"
    );
    for w in sps[..sps.len() - 1].windows(2) {
        assert!(w[0].1.position.z >= w[1].1.position.z, "only descends");
    }
    assert_eq!(sps.last().unwrap().1.mode, [MODE_DISABLE; 7]);
    let after: Vec<&Event> = e
        .iter()
        .skip_while(|e| !matches!(e, Event::Relax { .. }))
        .skip(1)
        .collect();
    assert!(
        after.iter().all(|e| matches!(e, Event::Delay)),
        "after the release only delays: {after:?}"
    );
}
