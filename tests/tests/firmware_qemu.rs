//! Firmware in the loop: the runtime built for the STM32F405 (Cortex-M4F)
//! and run under `qemu-system-arm -machine netduinoplus2` gives, on a
//! recorded 500-step state sequence, action frames bit-identical to the
//! host runtime's — for a grid spec's value tables and for a randomly
//! initialised double-integrator policy, with both the portable and the
//! DSP (SXTB16/SMLAD) kernels (int8 weights, int16 activations) — and that
//! the steps' stack, measured on the MCU build, fits the Crazyflie app
//! task's stack (firmware/crazyflie-app/app-config) with room for the glue.

use std::path::{Path, PathBuf};
use std::process::Command;

use dvg_runtime::Runtime;
use dvgc::quant::SplitMix64;
use dvgc::Source;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("dvg-fil-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Builds the QEMU image with `blob` embedded; returns the ELF.
fn build_image(blob: &Path, dsp: bool) -> PathBuf {
    let fw = root().join("firmware/qemu");
    let target_dir = root().join(if dsp {
        "target/firmware-dsp"
    } else {
        "target/firmware"
    });
    let mut cmd = Command::new(env!("CARGO"));
    cmd.current_dir(&fw)
        .args(["build", "--release", "--target", "thumbv7em-none-eabihf"])
        .arg("--target-dir")
        .arg(&target_dir)
        .env("DVG_BLOB", blob)
        .env_remove("RUSTFLAGS");
    if dsp {
        cmd.args(["--features", "dsp"]);
    }
    let out = cmd.output().expect("run cargo for the firmware");
    assert!(
        out.status.success(),
        "firmware build failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    target_dir.join("thumbv7em-none-eabihf/release/dvg-firmware-qemu")
}

/// Runs the image on `states` (f32 frames) in `dir`; returns actions.bin
/// and the stack the steps used (stack.bin).
fn run_qemu(image: &Path, dir: &Path, states: &[u8]) -> (Vec<u8>, u32) {
    std::fs::write(dir.join("states.bin"), states).unwrap();
    let _ = std::fs::remove_file(dir.join("actions.bin"));
    let out = Command::new("qemu-system-arm")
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
        .args(["-semihosting-config", "enable=on,target=native", "-kernel"])
        .arg(image)
        .output()
        .expect("qemu-system-arm is installed (scripts/test.sh installs it)");
    assert!(
        out.status.success(),
        "the image failed under QEMU: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let actions = std::fs::read(dir.join("actions.bin")).expect("the image wrote actions.bin");
    let stack = std::fs::read(dir.join("stack.bin")).expect("the image wrote stack.bin");
    (actions, u32::from_le_bytes(stack[..4].try_into().unwrap()))
}

/// Bytes of the Crazyflie app task's stack (`CONFIG_APP_STACKSIZE` words of
/// 4 bytes in app-config).
fn app_task_stack() -> u32 {
    let config = std::fs::read_to_string(root().join("firmware/crazyflie-app/app-config")).unwrap();
    let words: u32 = config
        .lines()
        .find_map(|l| l.strip_prefix("CONFIG_APP_STACKSIZE="))
        .expect("app-config sets CONFIG_APP_STACKSIZE")
        .trim()
        .parse()
        .unwrap();
    4 * words
}

/// Stack the glue, the app's own frame (a 130-number state copy) and a
/// FreeRTOS context switch need beside the runtime's step.
const GLUE_STACK: u32 = 2048;

/// The host runtime's action frames for the same states.
fn host_frames(blob: &[u8], states: &[Vec<f32>]) -> Vec<u8> {
    let mut rt = Runtime::new(blob).unwrap();
    let agents = usize::from(rt.blob().payload.agents);
    let mut out = Vec::new();
    for s in states {
        let (step, fault) = match rt.step(s) {
            Ok(st) => (st, 0u8),
            Err(f) => (f.safe, 1u8),
        };
        out.extend_from_slice(&step.actions[..agents]);
        out.extend_from_slice(&step.node.unwrap_or(u16::MAX).to_le_bytes());
        out.push(fault);
    }
    out
}

fn frames(states: &[Vec<f32>]) -> Vec<u8> {
    states
        .iter()
        .flatten()
        .flat_map(|x| x.to_le_bytes())
        .collect()
}

fn check(name: &str, blob: Vec<u8>, states: Vec<Vec<f32>>) {
    let dir = scratch(name);
    let blob_path = dir.join("policy.dvgb");
    std::fs::write(&blob_path, &blob).unwrap();
    let want = host_frames(&blob, &states);
    for dsp in [false, true] {
        let image = build_image(&blob_path, dsp);
        let (got, stack) = run_qemu(&image, &dir, &frames(&states));
        println!("{name} (dsp {dsp}): the steps used {stack} B of stack on the MCU");
        assert!(
            stack > 64,
            "{name}: the stack measurement saw the steps ({stack} B)"
        );
        assert!(
            stack + GLUE_STACK <= app_task_stack(),
            "{name} (dsp {dsp}): the steps use {stack} B of stack; with the glue's {GLUE_STACK} B that exceeds the app task's {} B",
            app_task_stack()
        );
        assert_eq!(got.len(), want.len(), "{name} (dsp {dsp}): frame count");
        let first = got.iter().zip(&want).position(|(a, b)| a != b);
        assert!(
            first.is_none(),
            "{name} (dsp {dsp}): first differing byte {first:?}"
        );
    }
}

/// A 500-step walk on the two-goals grid (the walk is recorded; the
/// runtime's decisions do not steer it, so host and MCU see the same frames).
#[test]
fn grid_spec_is_bit_identical_on_the_mcu() {
    let text = std::fs::read_to_string(root().join("specs/two_goals.tl")).unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&Source::new("two_goals.tl", text)).unwrap();
    let problem = dvgc::solve::GridProblem::from_spec(&spec).unwrap();
    let sol = dvgc::solve::solve(&dvg, &problem, 1.0).unwrap();
    let blob = dvgc::blob::grid_blob(&spec, &dvg, &problem, &sol).unwrap();
    let mut rng = SplitMix64(1);
    let mut s = problem.world.state_at(1, 1).unwrap();
    let mut states = Vec::new();
    for t in 0..500 {
        let (r, c) = problem.world.position(s);
        states.push(if t % 97 == 13 {
            vec![0.0, 0.0]
        } else {
            vec![r as f32, c as f32]
        });
        let a = dvg_sim::grid::ACTIONS[(rng.next_u64() % 5) as usize];
        s = problem.world.step(s, a);
    }
    check("grid", blob, states);
}

/// A randomly initialised double-integrator policy (2 agents, int8 actor
/// and critic) on 500 random states.
#[test]
fn random_double_integrator_policy_is_bit_identical_on_the_mcu() {
    let text = "env double_int { agents = 2, targets = 3 }\nap obstacles = obstacles\nap t0 = target0\nap t1 = target1\nap near = 1 - dist(agent0.pos, target2.center)\nspec G !obstacles & F (t0 & F near) & F t1\n";
    let (spec, dvg) = dvgc::spec_to_dvg(&Source::new("di.tl", text)).unwrap();
    let policy = dvgc::blob::networks::random_policy(&spec, &dvg, 5).unwrap();
    let blob = dvgc::blob::networks::network_blob(&spec, &dvg, &policy).unwrap();
    let mut rng = SplitMix64(2);
    let states: Vec<Vec<f32>> = (0..500)
        .map(|t| {
            let mut x: Vec<f32> = (0..policy.layout.dim)
                .map(|_| rng.symmetric() * 5.0)
                .collect();
            if t % 101 == 50 {
                x[3] = f32::NAN;
            }
            x
        })
        .collect();
    check("double_int", blob, states);
}
