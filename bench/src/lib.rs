//! Shared helpers of the benchmark binaries: timing and result files.

pub mod learning;
pub mod protocol;
pub mod qemu;
pub mod records;
pub mod team_tasks;

use std::path::PathBuf;
use std::time::Instant;

/// The allocator `dvgc` trains with (cli/src/main.rs says why), so the
/// learning benchmarks run as `dvgc train` does.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// A Herding-sized task: 2 agents and 4 targets on the double integrator
/// (a 30-number state), 3 goals and a `G` (an 8-node DVG).
pub const HERDING_SIZED_SPEC: &str = "env double_int { agents = 2, targets = 4 }
ap obstacles = obstacles
ap t0 = target0
ap t1 = target1
ap t2 = target2
spec G !obstacles & F t0 & F t1 & F t2
";

/// Median and minimum wall time in seconds of `reps` runs of `f`.
pub fn time<T>(reps: usize, mut f: impl FnMut() -> T) -> (f64, f64) {
    let mut times: Vec<f64> = (0..reps.max(1))
        .map(|_| {
            let t = Instant::now();
            std::hint::black_box(f());
            t.elapsed().as_secs_f64()
        })
        .collect();
    times.sort_by(|a, b| a.total_cmp(b));
    (times[times.len() / 2], times[0])
}

/// The code revision the benchmark binaries were built from (`git
/// describe --always --dirty` at build time, `unknown` outside a git
/// checkout; see build.rs).
pub fn revision() -> &'static str {
    env!("DVG_BENCH_REVISION")
}

/// bench/configs/ in the source tree: the benchmarks' settings files.
pub fn configs_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs")
}

/// `bench/results/<name>.json` in the source tree.
pub fn results_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("results")
        .join(format!("{name}.json"))
}

/// Writes a benchmark's JSON to `bench/results/<name>.json` and says so.
pub fn write_results(name: &str, doc: &serde_json::Value) {
    write_results_to(&results_path(name), doc);
}

/// Writes results JSON to `path` and says so.
pub fn write_results_to(path: &std::path::Path, doc: &serde_json::Value) {
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).expect("create bench/results");
    }
    // Written aside and renamed, so a reader never sees half a file.
    let tmp = path.with_extension("json.tmp");
    std::fs::write(
        &tmp,
        serde_json::to_string_pretty(doc).expect("json") + "\n",
    )
    .expect("write results");
    std::fs::rename(&tmp, path).expect("write results");
    eprintln!("wrote {}", path.display());
}

/// States a Herding-sized policy meets in flight: the signal vectors of
/// [`HERDING_SIZED_SPEC`]'s double integrator (2 agents, 4 targets) along
/// one trajectory of random commands, restarted when it terminates. Unlike
/// uniform random numbers per signal, positions, distances and predicates
/// agree with each other, so node switches happen as often as in flight.
pub fn trajectory_states(n: usize, seed: u64) -> Vec<Vec<f32>> {
    use dvgc::quant::SplitMix64;
    let env = dvg_sim::double_int::DoubleInt::new(2, 4);
    let mut b = env.initial(1, seed);
    let mut rng = SplitMix64(seed ^ 0x57A7E5);
    let mut out = Vec::with_capacity(n);
    let mut action = [4u8; 2];
    for _ in 0..n {
        let mut sig = vec![0.0f32; env.signal_dim()];
        env.signals(&b, 0, &mut sig);
        out.push(sig);
        // Hold a command for a few steps, as a pilot would.
        if rng.below(4) == 0 {
            action = [rng.below(9) as u8, rng.below(9) as u8];
        }
        env.step(&mut b, &action, 1);
        if env.terminated(&b, 0) {
            b = env.initial(1, rng.next_u64());
        }
    }
    out
}

/// Env-steps/s of whole training iterations (rollout, targets, PPO
/// epochs) of `cfg` on a generated spec: three iterations, the first
/// warming the caches, timed from the training curve; as JSON with the
/// settings that decide the cost.
pub fn iterations(
    family: dvgc::gen::Family,
    n: usize,
    cfg: &dvg_train::Config,
) -> serde_json::Value {
    let text = dvgc::gen::spec_text(family, n).expect("spec");
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("bench", text)).expect("compiles");
    let per_iter = (cfg.envs * cfg.rollout) as u64;
    let cfg = dvg_train::Config {
        steps: 3 * per_iter,
        // Iterations only: no validations, so nothing to keep the best of.
        eval_every: 0,
        keep_best: false,
        ..cfg.clone()
    };
    let t = dvg_train::train(&spec, &dvg, &cfg, &mut ()).expect("training");
    let last: Vec<f64> = t
        .curve
        .windows(2)
        .map(|w| w[1].wall_s - w[0].wall_s)
        .collect();
    let secs = last.iter().sum::<f64>() / last.len().max(1) as f64;
    let r = serde_json::json!({
        "spec": format!("{} {n}", learning::family_name(family)),
        "nodes": dvg.nodes.len(),
        "shared_actor": cfg.shared_actor,
        "node_views": cfg.node_views,
        "network_inputs": t.checkpoint.critic.sizes[0],
        "envs": cfg.envs,
        "rollout": cfg.rollout,
        "epochs": cfg.epochs,
        "minibatches": cfg.minibatches,
        "threads": cfg.threads,
        "seconds_per_iteration": secs,
        "env_steps_per_s": per_iter as f64 / secs,
    });
    eprintln!("{r}");
    r
}
