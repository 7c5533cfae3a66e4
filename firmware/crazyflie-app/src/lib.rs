//! dvgapp: the Crazyflie out-of-tree app, a thin C interface over
//! `dvg-app` (the logic, shared with host-link's simulated drones). The C
//! glue (`glue/app_main.c`) runs the app task: every loop it reads at most
//! one packet from the app channel (CRTP port 13, channel 2), hands it to
//! `dvg_app_on_packet` (or calls `dvg_app_tick` when none arrived), does
//! what the returned command says — send a setpoint at
//! `COMMANDER_PRIORITY_CRTP`, send nothing, or cut the motors and relax
//! the commander's priority — and, when the command answers a frame, sends
//! the signed report `dvg_app_report` writes. Protocol: docs/protocol.md;
//! deploying: docs/deploy.md. The blob (`DVG_BLOB`) and the team key
//! (`DVG_KEY_FILE`) are built in.
#![cfg_attr(not(test), no_std)]

#[cfg(test)]
mod glue_tests;

pub use dvg_app::{App, AppError, DvgCommand, DvgEstimate, DvgStats};

// The command kinds, written out for cbindgen (it emits the root crate's
// constants only); the asserts keep them dvg-app's.
/// Send nothing to the commander.
pub const DVG_IDLE: u8 = 0;
/// Send a setpoint: world-frame velocity `vx`, `vy`, absolute height `z`.
pub const DVG_FLY: u8 = 1;
/// Send an empty setpoint (motors off) and relax the commander's priority.
pub const DVG_RELEASE: u8 = 2;
const _: () = assert!(
    DVG_IDLE == dvg_app::DVG_IDLE
        && DVG_FLY == dvg_app::DVG_FLY
        && DVG_RELEASE == dvg_app::DVG_RELEASE
);
use dvg_app::flight;
use dvg_frame::{report, Key, MTU};

static BLOB: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/policy.dvgb"));
// `KEY_ID: u8` and `KEY: [u8; 16]`, from `DVG_KEY_FILE` (build.rs).
include!(concat!(env!("OUT_DIR"), "/team_key.rs"));

/// The app's single instance. Only the app task touches it (the C glue
/// calls the functions below from that task alone).
static mut APP: Option<App<'static>> = None;

#[allow(static_mut_refs)]
fn app() -> Option<&'static mut App<'static>> {
    // SAFETY: one FreeRTOS task calls into the app; see the module doc.
    unsafe { (*core::ptr::addr_of_mut!(APP)).as_mut() }
}

/// Validates the embedded blob and sets the app up for agent `agent` of the
/// team, with unit commands of `speed` m/s, flying at `height` m. Returns
/// 0; -1 for a bad blob, -2 for an agent outside the team, -3 for a state
/// longer than a frame carries, -4 for a bad speed or height.
#[no_mangle]
pub extern "C" fn dvg_app_init(agent: u8, speed: f32, height: f32) -> i32 {
    match App::new(BLOB, agent, speed, height, Key::new(KEY_ID, &KEY)) {
        Ok(a) => {
            // SAFETY: as in `app`.
            unsafe { *core::ptr::addr_of_mut!(APP) = Some(a) };
            0
        }
        Err(AppError::Blob(_)) => -1,
        Err(AppError::Agent) => -2,
        Err(AppError::StateTooLong) => -3,
        Err(AppError::Setting) => -4,
    }
}

/// One app-channel packet (`len` ≤ 30 bytes) received at `now_ms`, with the
/// estimator's height `z_m` (NaN when unknown).
///
/// # Safety
/// `data` points to `len` readable bytes (or is null).
#[no_mangle]
pub unsafe extern "C" fn dvg_app_on_packet(
    data: *const u8,
    len: usize,
    now_ms: u32,
    z_m: f32,
) -> DvgCommand {
    let Some(app) = app() else {
        return idle();
    };
    if data.is_null() || len > MTU {
        app.stats.dropped = app.stats.dropped.wrapping_add(1);
        return app.tick(now_ms);
    }
    // SAFETY: the caller passes `len` readable bytes.
    let packet = unsafe { core::slice::from_raw_parts(data, len) };
    app.on_packet(packet, now_ms, z_m)
}

/// Writes the signed report of the frame the last command answered, with
/// the drone's estimate `estimate`, into `out` (`cap` bytes); returns its
/// length, or 0 when `out` is too small or null or the app is not running.
///
/// # Safety
/// `estimate` points to an estimate (or is null); `out` to `cap` writable
/// bytes (or is null).
#[no_mangle]
pub unsafe extern "C" fn dvg_app_report(
    estimate: *const DvgEstimate,
    out: *mut u8,
    cap: usize,
) -> usize {
    let Some(app) = app() else {
        return 0;
    };
    if estimate.is_null() || out.is_null() || cap < report::LEN {
        return 0;
    }
    // SAFETY: the caller passes a readable estimate and `cap` writable bytes.
    let (estimate, out) = unsafe { (&*estimate, core::slice::from_raw_parts_mut(out, cap)) };
    let bytes = app.report(estimate);
    for (o, b) in out.iter_mut().zip(bytes) {
        *o = b;
    }
    report::LEN
}

/// No packet arrived by `now_ms`.
#[no_mangle]
pub extern "C" fn dvg_app_tick(now_ms: u32) -> DvgCommand {
    app().map_or_else(idle, |a| a.tick(now_ms))
}

/// The operator lets a landed app fly again.
#[no_mangle]
pub extern "C" fn dvg_app_resume() {
    if let Some(a) = app() {
        a.resume();
    }
}

/// The firmware reported an app-channel receive-queue overflow.
#[no_mangle]
pub extern "C" fn dvg_app_note_overflow() {
    if let Some(a) = app() {
        a.note_overflow();
    }
}

/// Counters (see [`DvgStats`]).
#[no_mangle]
pub extern "C" fn dvg_app_stats() -> DvgStats {
    app().map_or(DvgStats::default(), |a| a.stats)
}

/// The height setpoint of the panic path's landing, started at `z0_m`
/// metres `elapsed_ms` ago; a negative value once the motors may be cut.
/// Pure (reads no app state), so the glue may call it after a panic.
#[no_mangle]
pub extern "C" fn dvg_emergency_descent(z0_m: f32, elapsed_ms: u32) -> f32 {
    flight::emergency_descent(z0_m, elapsed_ms).unwrap_or(-1.0)
}

fn idle() -> DvgCommand {
    DvgCommand::IDLE
}

#[cfg(all(not(test), target_os = "none"))]
extern "C" {
    /// The glue's panic path: lands if the app was flying, then parks the
    /// app task on a delay (the idle task keeps feeding the hardware
    /// watchdog, so the drone does not reboot in the air).
    fn dvgGluePanic() -> !;
}

#[cfg(all(not(test), target_os = "none"))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    // SAFETY: the glue's panic path never returns and reads no Rust state
    // but the pure `dvg_emergency_descent`.
    unsafe { dvgGluePanic() }
}
