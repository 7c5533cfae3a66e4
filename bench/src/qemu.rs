//! The STM32F405 image under QEMU for the benchmarks: built with the
//! `bench` feature (SysTick around each timed section, run with `-icount
//! shift=0` so a tick is an instruction count after calibration), run in
//! a folder whose files it reads and writes through semihosting.

use std::path::{Path, PathBuf};
use std::process::Command;

pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

pub fn build(blob: &Path, dsp: bool) -> PathBuf {
    let target = root().join(if dsp {
        "target/firmware-bench-dsp"
    } else {
        "target/firmware-bench"
    });
    let features = if dsp { "bench,dsp" } else { "bench" };
    let status = Command::new("cargo")
        .current_dir(root().join("firmware/qemu"))
        .args([
            "build",
            "--release",
            "--target",
            "thumbv7em-none-eabihf",
            "--features",
            features,
        ])
        .arg("--target-dir")
        .arg(&target)
        .env("DVG_BLOB", blob)
        .status()
        .expect("cargo");
    assert!(status.success(), "firmware build failed");
    target.join("thumbv7em-none-eabihf/release/dvg-firmware-qemu")
}

pub fn run(image: &Path, dir: &Path) -> Vec<u32> {
    let status = Command::new("qemu-system-arm")
        .current_dir(dir)
        .args([
            "-machine",
            "netduinoplus2",
            "-nographic",
            "-monitor",
            "none",
            "-serial",
            "none",
        ])
        .args([
            "-icount",
            "shift=0",
            "-semihosting-config",
            "enable=on,target=native",
            "-kernel",
        ])
        .arg(image)
        .status()
        .expect("qemu-system-arm");
    assert!(status.success(), "the image failed under QEMU");
    let bytes = std::fs::read(dir.join("ticks.bin")).expect("ticks.bin");
    bytes
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

/// The `u32`s of a file the image wrote.
pub fn words(path: &Path) -> Vec<u32> {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    bytes
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}
