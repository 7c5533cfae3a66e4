//! dvgapp: the Crazyflie out-of-tree app. The C glue (`glue/app_main.c`)
//! runs the app task: every loop it reads at most one packet from the app
//! channel (CRTP port 13, channel 2), hands it to `dvg_app_on_packet` (or
//! calls `dvg_app_tick` when none arrived) and does what the returned
//! command says: send a setpoint at `COMMANDER_PRIORITY_CRTP`, send
//! nothing, or cut the motors and relax the commander's priority. The
//! logic — frames ([`frame`]), the runtime's decision ([`app`]) and when to
//! fly at all ([`flight`]) — is here, tested on the host; the glue only
//! talks to the firmware. Protocol: docs/protocol.md; deploying:
//! docs/deploy.md. The blob is embedded at build time (`DVG_BLOB`).
#![cfg_attr(not(test), no_std)]

pub mod app;
pub mod flight;
pub mod frame;

#[cfg(test)]
mod glue_tests;
#[cfg(test)]
mod tests;

pub use app::{App, AppError, DvgCommand, DvgStats, DVG_FLY, DVG_IDLE, DVG_RELEASE};

static BLOB: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/policy.dvgb"));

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
    match App::new(BLOB, agent, speed, height) {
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
    if data.is_null() || len > frame::MTU {
        app.stats.dropped = app.stats.dropped.wrapping_add(1);
        return app.tick(now_ms);
    }
    // SAFETY: the caller passes `len` readable bytes.
    let packet = unsafe { core::slice::from_raw_parts(data, len) };
    app.on_packet(packet, now_ms, z_m)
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
    DvgCommand {
        kind: DVG_IDLE,
        phase: flight::Phase::Waiting as u8,
        answered: 0,
        vx: 0.0,
        vy: 0.0,
        z: 0.0,
        node: u16::MAX,
        seq: 0,
    }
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
