//! Firmware in the loop under QEMU: reads state frames (`f32` little-endian,
//! `state_dim` per frame) from the host file `states.bin`, runs the
//! embedded blob's `Runtime::step` on each, and writes one action frame per
//! state to `actions.bin`: `agents` action bytes, the node (`u16`, 0xFFFF
//! when done or faulted) and a fault byte (0 ok, 1 fault). It also writes
//! `stack.bin`: the most stack (`u32` bytes) the steps used below the
//! loop's frame, measured by painting the free stack before the first step
//! and finding the deepest overwritten word after the last. Host files are
//! reached through semihosting; the program ends with a semihosting exit.
#![no_std]
#![no_main]

use core::panic::PanicInfo;

use cortex_m_rt::entry;
use cortex_m_semihosting::{debug, syscall};
use dvg_runtime::Runtime;

static BLOB: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/policy.dvgb"));

const SYS_OPEN: usize = 0x01;
const SYS_CLOSE: usize = 0x02;
const SYS_WRITE: usize = 0x05;
const SYS_READ: usize = 0x06;
/// Semihosting open modes: "rb" and "wb".
const MODE_RB: usize = 1;
const MODE_WB: usize = 5;

fn open(name: &[u8], mode: usize) -> Option<usize> {
    // The name must be NUL-terminated; its length excludes the NUL.
    let fd = unsafe { syscall!(OPEN, name.as_ptr(), mode, name.len() - 1) };
    (fd != usize::MAX).then_some(fd)
}

/// Reads exactly `buf.len()` bytes; false at end of file.
fn read_exact(fd: usize, buf: &mut [u8]) -> bool {
    // SYS_READ returns the number of bytes *not* read.
    let left = unsafe { syscall!(READ, fd, buf.as_mut_ptr(), buf.len()) };
    left == 0
}

fn write_all(fd: usize, buf: &[u8]) {
    unsafe {
        syscall!(WRITE, fd, buf.as_ptr(), buf.len());
    }
}

#[entry]
fn main() -> ! {
    let _ = (SYS_OPEN, SYS_CLOSE, SYS_WRITE, SYS_READ);
    let code = run();
    debug::exit(if code {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    loop {
        cortex_m::asm::nop();
    }
}

/// SysTick as a free-running 24-bit down-counter at the core clock.
#[cfg(feature = "bench")]
struct Ticks(cortex_m::peripheral::SYST);

#[cfg(feature = "bench")]
impl Ticks {
    fn start() -> Option<Self> {
        let mut p = cortex_m::Peripherals::take()?;
        p.SYST
            .set_clock_source(cortex_m::peripheral::syst::SystClkSource::Core);
        p.SYST.set_reload(0x00FF_FFFF);
        p.SYST.clear_current();
        p.SYST.enable_counter();
        Some(Ticks(p.SYST))
    }

    fn now(&self) -> u32 {
        cortex_m::peripheral::SYST::get_current()
    }

    /// Ticks from `from` to now (the counter counts down and wraps at 2^24).
    fn since(&self, from: u32) -> u32 {
        from.wrapping_sub(self.now()) & 0x00FF_FFFF
    }
}

/// A loop of exactly `4 * n` instructions (nop, nop, subs, bne per round).
#[cfg(feature = "bench")]
fn calibration_loop(n: u32) {
    unsafe {
        core::arch::asm!(
            "2:",
            "nop",
            "nop",
            "subs {n}, {n}, #1",
            "bne 2b",
            n = inout(reg) n => _,
            options(nomem, nostack),
        );
    }
}

/// The radio's cost on the drone, into `frame_ticks.bin` (`u32` ticks
/// each): the key schedule once; then 64 times a tag check of one full
/// fragment (29 bytes); then 64 times a whole frame of the blob's state
/// (every fragment's tag, counter and reassembly, as the app takes it).
#[cfg(feature = "bench")]
fn frame_bench(ticks: &Ticks, dim: usize) -> bool {
    use dvg_frame::auth::CounterSource;
    use dvg_frame::state::{encode, Receiver};
    use dvg_frame::Key;
    let Some(out) = open(b"frame_ticks.bin\0", MODE_WB) else {
        return false;
    };
    let bytes = [0x5Au8; 16];
    let t0 = ticks.now();
    let key = Key::new(1, &bytes);
    write_all(out, &ticks.since(t0).to_le_bytes());
    let body = [0x33u8; 24];
    for c in 0..64u32 {
        let tag = key.tag(c, &[&body]);
        let t0 = ticks.now();
        let ok = key.verify(c, &[&body], &tag);
        write_all(out, &ticks.since(t0).to_le_bytes());
        if !ok {
            return false;
        }
    }
    let mut state = [0f32; dvg_frame::state::MAX_STATE];
    for (i, x) in state.iter_mut().enumerate() {
        *x = i as f32 * 0.01;
    }
    let Some(state) = state.get(..dim.min(dvg_frame::state::MAX_STATE)) else {
        return false;
    };
    let mut rx = Receiver::new(key.clone(), state.len());
    let mut counter = CounterSource::starting_at(1);
    for _ in 0..64 {
        let Ok(frame) = encode(&key, &mut counter, 0xFF, state) else {
            return false;
        };
        let t0 = ticks.now();
        let mut done = false;
        for p in frame.packets() {
            done |= matches!(rx.push(p), Ok(dvg_frame::state::Received::Frame(_)));
        }
        write_all(out, &ticks.since(t0).to_le_bytes());
        if !done {
            return false;
        }
    }
    unsafe {
        syscall!(CLOSE, out);
    }
    true
}

fn run() -> bool {
    let Ok(mut rt) = Runtime::new(BLOB) else {
        return false;
    };
    #[cfg(feature = "bench")]
    let Some(ticks) = Ticks::start() else {
        return false;
    };
    #[cfg(feature = "bench")]
    let Some(tick_file) = open(b"ticks.bin\0", MODE_WB) else {
        return false;
    };
    #[cfg(feature = "bench")]
    {
        // Ticks of 400 000 instructions, for converting ticks to instructions.
        let t0 = ticks.now();
        calibration_loop(100_000);
        write_all(tick_file, &ticks.since(t0).to_le_bytes());
        if !frame_bench(&ticks, usize::from(rt.blob().payload.state_dim)) {
            return false;
        }
    }
    let dim = usize::from(rt.blob().payload.state_dim);
    let agents = usize::from(rt.blob().payload.agents);
    if dim > 256 {
        return false;
    }
    let (Some(input), Some(output)) = (
        open(b"states.bin\0", MODE_RB),
        open(b"actions.bin\0", MODE_WB),
    ) else {
        return false;
    };
    let mut raw = [0u8; 4 * 256];
    let mut state = [0f32; 256];
    let painted = Painted::paint();
    loop {
        let Some(frame) = raw.get_mut(..4 * dim) else {
            return false;
        };
        if !read_exact(input, frame) {
            break;
        }
        for (x, b) in state.iter_mut().zip(frame.chunks_exact(4)) {
            *x = f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
        }
        let mut out = [0u8; 8];
        #[cfg(feature = "bench")]
        let t0 = ticks.now();
        let result = rt.step(&state[..dim]);
        #[cfg(feature = "bench")]
        write_all(tick_file, &ticks.since(t0).to_le_bytes());
        let (step, fault) = match result {
            Ok(s) => (s, 0u8),
            Err(f) => (f.safe, 1u8),
        };
        out[..agents].copy_from_slice(&step.actions[..agents]);
        let node = step.node.unwrap_or(u16::MAX).to_le_bytes();
        out[agents] = node[0];
        out[agents + 1] = node[1];
        out[agents + 2] = fault;
        write_all(output, &out[..agents + 3]);
    }
    let used = painted.used();
    if let Some(f) = open(b"stack.bin\0", MODE_WB) {
        write_all(f, &used.to_le_bytes());
        unsafe {
            syscall!(CLOSE, f);
        }
    }
    unsafe {
        syscall!(CLOSE, input);
        syscall!(CLOSE, output);
    }
    true
}

/// The free stack, painted with a pattern, to measure how deep the steps
/// go (the stack grows down from the top of RAM towards the end of the
/// statics, `__sheap` in cortex-m-rt's link script).
struct Painted {
    bottom: usize,
    top: usize,
}

const PAINT: u32 = 0xC0DE_5AC5;

impl Painted {
    fn paint() -> Self {
        extern "C" {
            static mut __sheap: u32;
        }
        let bottom = core::ptr::addr_of_mut!(__sheap) as usize;
        // Leave the words just under the current frame alone: this
        // function's own frame lives there while it paints.
        let top = (cortex_m::register::msp::read() as usize).saturating_sub(128) & !3;
        let mut p = bottom;
        while p < top {
            unsafe { core::ptr::write_volatile(p as *mut u32, PAINT) };
            p += 4;
        }
        Painted { bottom, top }
    }

    /// Bytes of stack used below the painting frame.
    fn used(&self) -> u32 {
        let mut p = self.bottom;
        while p < self.top && unsafe { core::ptr::read_volatile(p as *const u32) } == PAINT {
            p += 4;
        }
        (self.top + 128 - p) as u32
    }
}

#[panic_handler]
fn panic(_: &PanicInfo) -> ! {
    debug::exit(debug::EXIT_FAILURE);
    loop {
        cortex_m::asm::nop();
    }
}
