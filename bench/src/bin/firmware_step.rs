//! Instructions per `Runtime::step` on the STM32F405 image under QEMU
//! (`-icount shift=0`: the virtual clock advances one nanosecond per
//! instruction; SysTick, at the 168 MHz core clock, is read around each step
//! and converted by a calibration loop of known length), for a
//! Herding-sized policy (30-number state, 2 × 128 tanh, 2 agents × 9
//! actions, 8-node DVG): the DSP kernel against the portable kernel, in one
//! run. Writes bench/results/firmware_step.json.
//!
//! Run: `cargo run --release -p dvg-bench --bin firmware_step`
//! (needs qemu-system-arm and the thumbv7em-none-eabihf target).

use dvgc::quant::SplitMix64;
use dvgc::Source;
use serde_json::json;

const SPEC: &str = dvg_bench::HERDING_SIZED_SPEC;
const CALIBRATION_INSTRUCTIONS: f64 = 400_000.0;
const STEPS: usize = 200;

fn main() {
    let (spec, dvg) = dvgc::spec_to_dvg(&Source::new("bench.tl", SPEC)).expect("spec");
    let policy = dvgc::blob::networks::random_policy(&spec, &dvg, 42).expect("policy");
    let blob = dvgc::blob::networks::network_blob(&spec, &dvg, &policy).expect("blob");
    let dir = std::env::temp_dir().join(format!("dvg-firmware-step-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let blob_path = dir.join("policy.dvgb");
    std::fs::write(&blob_path, &blob).expect("blob");
    let mut rows = Vec::new();
    for kind in ["trajectory", "random"] {
        let states: Vec<u8> = if kind == "trajectory" {
            dvg_bench::trajectory_states(STEPS, 9)
                .into_iter()
                .flatten()
                .flat_map(f32::to_le_bytes)
                .collect()
        } else {
            let mut rng = SplitMix64(9);
            (0..STEPS * policy.layout.dim)
                .flat_map(|_| (rng.symmetric() * 4.0).to_le_bytes())
                .collect()
        };
        std::fs::write(dir.join("states.bin"), &states).expect("states");
        for dsp in [false, true] {
            let image = dvg_bench::qemu::build(&blob_path, dsp);
            let ticks = dvg_bench::qemu::run(&image, &dir);
            let per_instruction = f64::from(ticks[0]) / CALIBRATION_INSTRUCTIONS;
            let mut steps: Vec<f64> = ticks[1..]
                .iter()
                .map(|&t| f64::from(t) / per_instruction)
                .collect();
            steps.sort_by(f64::total_cmp);
            let median = steps[steps.len() / 2];
            let mean = steps.iter().sum::<f64>() / steps.len() as f64;
            let max = steps.last().copied().unwrap_or(0.0);
            let kernel = if dsp { "dsp" } else { "portable" };
            eprintln!("{kernel:>8} {kind:>10}: median {median:>9.0}  mean {mean:>9.0}  max {max:>9.0} instructions/step ({} steps)", steps.len());
            rows.push(json!({ "kernel": kernel, "states": kind, "steps": steps.len(), "median_instructions": median, "mean_instructions": mean, "max_instructions": max, "ticks_per_instruction": per_instruction }));
        }
    }
    let med = |k: usize| rows[k]["median_instructions"].as_f64().unwrap_or(f64::NAN);
    let out = json!({
        "benchmark": "firmware_step",
        "what": "instructions per Runtime::step on the STM32F405 image (qemu-system-arm -machine netduinoplus2 -icount shift=0), 30-dim state, 2x128 tanh, 2x9 actions, 8-node DVG, the executive's mode carried across steps; states along a simulated trajectory (consistent signals; the goal's measure) and uniform random numbers per signal (rows 2-3)",
        "command": "cargo run --release -p dvg-bench --bin firmware_step",
        "dvg_nodes": dvg.nodes.len(),
        "results": rows,
        "portable_over_dsp": med(0) / med(1),
        "goal_instructions": 150_000,
        "goal_met": med(1) <= 150_000.0,
        "at_168_mhz_ms": med(1) / 168e6 * 1e3,
    });
    dvg_bench::write_results("firmware_step", &out);
}
