//! One runtime step of a Herding-sized policy (30-number state, 2 × 128
//! tanh hidden layers, 2 agents × 9 actions, an 8-node DVG): host
//! nanoseconds and instruction counts (callgrind) of the int8 runtime and
//! of the float reference (same executive, float networks) in one run,
//! the blob's size against its parameter count, and the runtime's RAM.
//! Writes bench/results/runtime_step.json.
//!
//! Run: `cargo run --release -p dvg-bench --bin runtime_step`
//! (instruction counts need valgrind; without it they are left out).

use std::process::Command;

use dvg_runtime::executive::Executive;
use dvg_runtime::Runtime;
use dvgc::blob::networks::{network_blob, random_policy, NetPolicy};
use dvgc::quant::SplitMix64;
use dvgc::Source;
use serde_json::json;

const SPEC: &str = dvg_bench::HERDING_SIZED_SPEC;

fn setup() -> (dvgc::Spec, dvgc::Dvg, NetPolicy, Vec<u8>) {
    let (spec, dvg) = dvgc::spec_to_dvg(&Source::new("bench.tl", SPEC)).expect("bench spec");
    let policy = random_policy(&spec, &dvg, 42).expect("policy");
    let blob = network_blob(&spec, &dvg, &policy).expect("blob");
    (spec, dvg, policy, blob)
}

/// `trajectory`: consistent signals along a simulated flight
/// ([`dvg_bench::trajectory_states`]); `random`: every number uniform in ±4.
fn states(kind: &str, dim: usize, n: usize) -> Vec<Vec<f32>> {
    if kind == "trajectory" {
        return dvg_bench::trajectory_states(n, 9);
    }
    let mut rng = SplitMix64(9);
    (0..n)
        .map(|_| (0..dim).map(|_| rng.symmetric() * 4.0).collect())
        .collect()
}

/// Runs `steps` steps of one path; used directly and under callgrind.
/// Returns a checksum of the decisions and the seconds the steps took
/// (setup excluded).
fn run_steps(mode: &str, steps: usize) -> (u64, f64) {
    let (spec, dvg, policy, blob) = setup();
    let (mode, kind) = mode.split_once(':').unwrap_or((mode, "trajectory"));
    // The same states whatever `steps` is, so that subtracting a 0-step
    // run leaves only the steps.
    let xs = states(kind, policy.layout.dim, steps.max(2000));
    let mut checksum = 0u64;
    let seconds = match mode {
        "int8" => {
            let mut rt = Runtime::new(&blob).expect("valid blob");
            let start = std::time::Instant::now();
            for x in xs.iter().take(steps) {
                rt.reset();
                if let Ok(s) = rt.step(x) {
                    checksum += u64::from(s.actions[0]) + u64::from(s.node.unwrap_or(99));
                }
            }
            start.elapsed().as_secs_f64()
        }
        _ => {
            let flat = dvg.lower().expect("lowered");
            let bytes = flat.bytes();
            let graph = bytes
                .graph(flat.root, flat.props.len() as u16)
                .expect("graph");
            let layout = &policy.layout;
            let props: Vec<Vec<u8>> = flat
                .props
                .iter()
                .map(|&f| {
                    dvgc::blob::props::formula_program(&dvg.arena, f, &spec.aps, layout)
                        .expect("program")
                })
                .collect();
            let start = std::time::Instant::now();
            for x in xs.iter().take(steps) {
                let oracle = dvg_train::eval::FloatOracle::new(
                    &policy.actor,
                    &policy.critic,
                    &props,
                    x,
                    dvg.nodes.len(),
                    2,
                );
                let mut exec = Executive::new(&graph);
                if let Ok(d) = exec.step(&graph, &oracle, &()) {
                    checksum += u64::from(d.action) + u64::from(d.node.unwrap_or(99));
                }
            }
            start.elapsed().as_secs_f64()
        }
    };
    (std::hint::black_box(checksum), seconds)
}

/// Total instructions of `runtime_step --child MODE STEPS` under callgrind.
fn instructions(mode: &str, steps: usize) -> Option<u64> {
    let exe = std::env::current_exe().ok()?;
    let out_file = std::env::temp_dir().join(format!(
        "dvg-callgrind-{mode}-{steps}-{}.out",
        std::process::id()
    ));
    let status = Command::new("valgrind")
        .arg("--tool=callgrind")
        .arg(format!("--callgrind-out-file={}", out_file.display()))
        .arg(&exe)
        .args(["--child", mode, &steps.to_string()])
        .output()
        .ok()?;
    if !status.status.success() {
        return None;
    }
    let text = std::fs::read_to_string(&out_file).ok()?;
    let _ = std::fs::remove_file(&out_file);
    text.lines()
        .find_map(|l| {
            l.strip_prefix("totals:")
                .or_else(|| l.strip_prefix("summary:"))
        })
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() == 4 && args[1] == "--child" {
        let steps = args[3].parse().unwrap_or(0);
        std::hint::black_box(run_steps(&args[2], steps));
        return;
    }
    let (_, dvg, policy, blob) = setup();
    let params = policy.actor.parameters() + policy.critic.parameters();
    let n = 2000;
    let mut rows = Vec::new();
    let mut ratios = serde_json::Map::new();
    for kind in ["trajectory", "random"] {
        let mut ir = Vec::new();
        for kernel in ["int8", "float"] {
            let mode = format!("{kernel}:{kind}");
            // The steps alone are timed (inside `run_steps`), median of 5.
            let mut loops: Vec<f64> = (0..5).map(|_| run_steps(&mode, n).1).collect();
            loops.sort_by(f64::total_cmp);
            let ns = loops[loops.len() / 2] / n as f64 * 1e9;
            let per_step_ir = match (instructions(&mode, 200), instructions(&mode, 0)) {
                (Some(a), Some(b)) => Some((a.saturating_sub(b)) as f64 / 200.0),
                _ => None,
            };
            eprintln!(
                "{kernel:>5} {kind:>10}: {ns:>9.0} ns/step  {:>12} instructions/step",
                per_step_ir.map_or("n/a".into(), |v| format!("{v:.0}"))
            );
            ir.push(per_step_ir);
            rows.push(json!({ "kernel": kernel, "states": kind, "ns_per_step": ns, "instructions_per_step": per_step_ir }));
        }
        ratios.insert(
            kind.into(),
            match (ir[0], ir[1]) {
                (Some(a), Some(b)) => json!(b / a),
                _ => json!(null),
            },
        );
    }
    let runtime_bytes = std::mem::size_of::<Runtime>();
    // Stack during a step: one network call's int16 input codes, two int16
    // scratch rows and int32 outputs, plus the step's oracle (with its
    // Value memo).
    let w = dvg_runtime::networks::MAX_WIDTH;
    let call_stack = 2 * w
        + 2 * 2 * w
        + 4 * w
        + std::mem::size_of::<dvg_runtime::networks::NetOracle<'static, 'static>>();
    let out = json!({
        "benchmark": "runtime_step",
        "what": "one Runtime::step from the root (executive + critic per node visited + actor) of a 30-dim, 2x128, 2x9-action, 8-node policy; float = same executive with f32 networks; states along a simulated trajectory (consistent signals) and uniform random numbers",
        "command": "cargo run --release -p dvg-bench --bin runtime_step",
        "dvg_nodes": dvg.nodes.len(),
        "state_dim": policy.layout.dim,
        "results": rows,
        "instruction_ratio_float_over_int8": ratios,
        "blob_bytes": blob.len(),
        "parameters": params,
        "blob_budget_bytes": 1.1 * params as f64 + 4096.0,
        "ram": { "runtime_struct_bytes": runtime_bytes, "network_call_stack_buffers_bytes": call_stack, "total_estimate_bytes": runtime_bytes + call_stack },
    });
    dvg_bench::write_results("runtime_step", &out);
}
