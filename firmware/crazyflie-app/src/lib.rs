//! dvgapp: the Crazyflie out-of-tree app. The C glue (`app_main.c`) runs
//! the app task: it reads team-state packets from the app channel (CRTP
//! port 13), hands them to `dvg_app_on_packet`, calls `dvg_app_tick` when
//! none arrives, and turns the returned command into commander setpoints.
//! Frames: docs/protocol.md. The blob is embedded at build time
//! (`DVG_BLOB`).
#![cfg_attr(not(test), no_std)]

pub mod app;
pub mod frame;
pub mod watchdog;

#[cfg(test)]
mod tests;

pub use app::{App, DvgCommand, DvgStats, DVG_HOVER, DVG_KEEP, DVG_STOP, DVG_VELOCITY};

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
/// team, with unit commands of `speed` m/s. Returns 0, or -1 for a bad blob
/// or agent.
#[no_mangle]
pub extern "C" fn dvg_app_init(agent: u8, speed: f32) -> i32 {
    match App::new(BLOB, agent, speed) {
        Some(a) => {
            // SAFETY: as in `app`.
            unsafe { *core::ptr::addr_of_mut!(APP) = Some(a) };
            0
        }
        None => -1,
    }
}

/// One app-channel packet (`len` ≤ 30 bytes) received at `now_ms`.
///
/// # Safety
/// `data` points to `len` readable bytes (or is null).
#[no_mangle]
pub unsafe extern "C" fn dvg_app_on_packet(data: *const u8, len: usize, now_ms: u32) -> DvgCommand {
    let Some(app) = app() else {
        return stop();
    };
    if data.is_null() || len > frame::MTU {
        return app.tick(now_ms);
    }
    // SAFETY: the caller passes `len` readable bytes.
    let packet = unsafe { core::slice::from_raw_parts(data, len) };
    app.on_packet(packet, now_ms)
}

/// No packet arrived by `now_ms`.
#[no_mangle]
pub extern "C" fn dvg_app_tick(now_ms: u32) -> DvgCommand {
    app().map_or_else(stop, |a| a.tick(now_ms))
}

/// Counters (frames, drops, faults, hovers, stops).
#[no_mangle]
pub extern "C" fn dvg_app_stats() -> DvgStats {
    app().map_or(DvgStats::default(), |a| a.stats)
}

fn stop() -> DvgCommand {
    DvgCommand {
        kind: DVG_STOP,
        vx: 0.0,
        vy: 0.0,
        node: u16::MAX,
        seq: 0,
    }
}

#[cfg(all(not(test), target_os = "none"))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo) -> ! {
    loop {
        core::hint::spin_loop();
    }
}
