//! VDPPO against the PPO baseline on the paper's ablation specs: breadth
//! N (N goals in any order) and depth N (a chain of N goals) on the
//! double integrator, each run with the same budget of environment steps.
//! Runs append to bench/results/breadth_depth.json (so a sweep can be
//! spread over sessions) and the plot bench/results/breadth_depth.png is
//! redrawn from all recorded runs.
//!
//! `cargo run --release -p dvg-bench --bin breadth_depth -- [--plan] |
//!  [--family breadth|depth --n N --algo vdppo|ppo --seed S] [--steps S]
//!  [--config FILE.toml]`
//!
//! `--reeval` evaluates the saved checkpoint of every recorded run again
//! with the current evaluator (after a change to the executive) and
//! updates its success in place.
//!
//! `--plan` runs the plan (breadth 1..5, depth 2, 4, 8, both
//! algorithms, 3 seeds at breadth 4 and depth 8; depth 1 is breadth 1),
//! skipping runs already recorded with the same budget and setup (spec
//! text and settings, see [`case_key`]); stop it any time. The plot shows
//! the current setup's runs only.

use std::path::PathBuf;

use clap::{Parser, ValueEnum};

use dvg_bench::records::{algo_name, load, setup_key, Every, RunArgs};
use dvg_train::{self as train, Algo, Config};
use dvgc::gen::{self, Family};
use serde_json::{json, Value};

struct Run {
    family: Family,
    n: usize,
    algo: Algo,
    seed: u64,
}

fn name(f: Family) -> &'static str {
    match f {
        Family::Breadth => "breadth",
        Family::Depth => "depth",
        Family::Agents => "agents",
    }
}

fn plan() -> Vec<Run> {
    let mut runs = Vec::new();
    let cases: Vec<(Family, usize)> = (1..=5)
        .map(|n| (Family::Breadth, n))
        // Depth 1 is breadth 1's formula (`dvgc gen` differs in the comment
        // line only), so breadth 1's runs stand for it.
        .chain([2, 4, 8].map(|n| (Family::Depth, n)))
        .collect();
    // One seed everywhere first (both algorithms), then the extra seeds.
    for seed in 0..3 {
        for &(family, n) in &cases {
            let extra =
                (family == Family::Breadth && n == 4) || (family == Family::Depth && n == 8);
            if seed > 0 && !extra {
                continue;
            }
            for algo in [Algo::Vdppo, Algo::Ppo] {
                runs.push(Run {
                    family,
                    n,
                    algo,
                    seed,
                });
            }
        }
    }
    runs
}

/// The setup key of a case: [`dvg_bench::records::setup_key`] with the
/// double integrator's version.
fn case_key(spec_text: &str, cfg: &Config, algo: Algo) -> String {
    let sim = format!("double_int v{}", dvg_sim::double_int::VERSION);
    setup_key(spec_text, &sim, cfg, algo)
}

/// The setup key of a recorded run's case under the current settings.
fn current_key(v: &Value, base: &Config) -> Option<String> {
    let family = match v["family"].as_str()? {
        "depth" => Family::Depth,
        "agents" => Family::Agents,
        _ => Family::Breadth,
    };
    let text = gen::spec_text(family, v["n"].as_u64()? as usize).ok()?;
    let algo = match v["algo"].as_str()? {
        "ppo" => Algo::Ppo,
        _ => Algo::Vdppo,
    };
    Some(case_key(&text, base, algo))
}

fn recorded(runs: &[Value], r: &Run, budget: u64, key: &str) -> bool {
    runs.iter().any(|v| {
        v["family"] == name(r.family)
            && v["n"] == r.n
            && v["algo"] == algo_name(r.algo)
            && v["seed"] == r.seed
            && v["budget_env_steps"] == budget
            && v["setup"] == key
    })
}

/// The recorded runs of the current setup.
fn current(runs: &[Value], base: &Config) -> Vec<Value> {
    runs.iter()
        .filter(|v| current_key(v, base).is_some_and(|k| v["setup"] == k.as_str()))
        .cloned()
        .collect()
}

/// VDPPO against PPO on breadth N / depth N, one run or the whole plan.
#[derive(Parser)]
struct Args {
    /// Run the whole plan, skipping runs already recorded.
    #[arg(long, conflicts_with_all = ["family", "n", "algo", "seed"])]
    plan: bool,
    /// Evaluate every recorded run's saved checkpoint again, in place.
    #[arg(long)]
    reeval: bool,
    /// The spec family of a single run.
    #[arg(long, value_enum, default_value = "breadth")]
    family: FamilyArg,
    /// The number of goals of a single run.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=64))]
    n: u64,
    #[command(flatten)]
    run: RunArgs,
}

#[derive(Clone, Copy, ValueEnum)]
enum FamilyArg {
    Breadth,
    Depth,
    Agents,
}

fn main() {
    let args = Args::parse();
    let budget = args.run.steps;
    let base = args.run.base_config();
    let runs = if args.plan {
        plan()
    } else {
        vec![Run {
            family: match args.family {
                FamilyArg::Breadth => Family::Breadth,
                FamilyArg::Depth => Family::Depth,
                FamilyArg::Agents => Family::Agents,
            },
            n: args.n as usize,
            algo: args.run.algo(),
            seed: args.run.seed,
        }]
    };
    let path = dvg_bench::results_path("breadth_depth");
    if args.reeval {
        reeval(&path, &base);
        return;
    }
    for r in runs {
        let text = gen::spec_text(r.family, r.n).expect("spec");
        let key = case_key(&text, &base, r.algo);
        if recorded(&load(&path), &r, budget, &key) {
            eprintln!(
                "skip {} {} {} seed {} (recorded)",
                name(r.family),
                r.n,
                algo_name(r.algo),
                r.seed
            );
            continue;
        }
        let source = dvgc::Source::new(format!("{} {}", name(r.family), r.n), text);
        let (spec, dvg) = dvgc::spec_to_dvg(&source).expect("spec compiles");
        let cfg = Config {
            algo: r.algo,
            seed: r.seed,
            steps: budget,
            ..base.clone()
        };
        eprintln!(
            "{} {} ({} nodes) {} seed {}: {} env steps",
            name(r.family),
            r.n,
            dvg.nodes.len(),
            algo_name(r.algo),
            r.seed,
            budget
        );
        let trained = train::train(&spec, &dvg, &cfg, &mut Every(2_000_000)).expect("training");
        // Checkpoints stay out of git (out/ is ignored), for re-evaluation.
        let ck_dir = checkpoint_dir(&key, name(r.family), r.n, algo_name(r.algo), r.seed);
        let kept = std::fs::create_dir_all(&ck_dir)
            .map_err(|e| e.to_string())
            .and_then(|()| trained.checkpoint.to_json().map_err(|e| e.to_string()))
            .and_then(|text| {
                std::fs::write(ck_dir.join("checkpoint.json"), text).map_err(|e| e.to_string())
            });
        if let Err(e) = kept {
            eprintln!("cannot keep the checkpoint in `{}`: {e}", ck_dir.display());
        }
        let report = train::eval::evaluate(
            &spec,
            &dvg,
            &trained.checkpoint,
            256,
            train::eval::EVAL_SEED,
            cfg.threads,
        )
        .expect("evaluation");
        eprintln!(
            "  success {:.1} %, {:.0} s, {:.0} env steps/s",
            100.0 * report.success_rate,
            trained.wall_s,
            trained.env_steps_per_s
        );
        // Load again under the lock: another run may have appended while
        // this one trained, and two runs can finish in the same second.
        dvg_bench::records::append(
            "breadth_depth",
            header(),
            json!({
            "family": name(r.family),
            "n": r.n,
            "algo": algo_name(r.algo),
            "seed": r.seed,
            "nodes": dvg.nodes.len(),
            "budget_env_steps": budget,
            "env_steps": trained.checkpoint.env_steps,
            "wall_s": trained.wall_s,
            "env_steps_per_s": trained.env_steps_per_s,
            "threads": cfg.threads,
            "success_rate": report.success_rate,
            "mean_robustness": report.mean_robustness,
            "conjuncts": report.conjuncts,
            "eval_episodes": report.episodes,
            "eval_horizon": report.horizon,
            "validation": dvg_bench::records::validation(&trained),
            "config": cfg,
            "revision": dvg_bench::revision(),
            "setup": key,
            }),
        );
        plot(&current(&load(&path), &base));
    }
    plot(&current(&load(&path), &base));
}

/// Where a run's checkpoint is kept (out/ is not in git): one folder per
/// setup, so runs of other settings do not overwrite it.
fn checkpoint_dir(setup: &str, family: &str, n: usize, algo: &str, seed: u64) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../out/bench")
        .join(setup)
        .join(format!("{family}{n}-{algo}-s{seed}"))
}

fn reeval(path: &std::path::Path, base: &Config) {
    let mut all = load(path);
    for v in all.iter_mut() {
        if current_key(v, base).is_none_or(|k| v["setup"] != k.as_str()) {
            continue;
        }
        let (Some(family), Some(n), Some(algo), Some(seed)) = (
            v["family"].as_str().map(str::to_owned),
            v["n"].as_u64(),
            v["algo"].as_str().map(str::to_owned),
            v["seed"].as_u64(),
        ) else {
            continue;
        };
        let setup = v["setup"].as_str().unwrap_or_default();
        let ck_path =
            checkpoint_dir(setup, &family, n as usize, &algo, seed).join("checkpoint.json");
        let Ok(text) = std::fs::read_to_string(&ck_path) else {
            eprintln!("no checkpoint at {}", ck_path.display());
            continue;
        };
        let fam = if family == "depth" {
            Family::Depth
        } else {
            Family::Breadth
        };
        let spec_text = gen::spec_text(fam, n as usize).expect("spec");
        let source = dvgc::Source::new(format!("{family} {n}"), spec_text);
        let (spec, dvg) = dvgc::spec_to_dvg(&source).expect("spec compiles");
        let ck = train::Checkpoint::from_json(&text, &spec, &dvg).expect("checkpoint fits");
        let threads = std::thread::available_parallelism().map_or(2, |t| t.get());
        let report = train::eval::evaluate(&spec, &dvg, &ck, 256, train::eval::EVAL_SEED, threads)
            .expect("evaluation");
        eprintln!(
            "{family} {n} {algo} seed {seed}: success {:.1} % (was {:.1} %)",
            100.0 * report.success_rate,
            100.0 * v["success_rate"].as_f64().unwrap_or(f64::NAN)
        );
        v["success_rate"] = json!(report.success_rate);
        v["mean_robustness"] = json!(report.mean_robustness);
        v["conjuncts"] = json!(report.conjuncts);
    }
    save(&all);
    plot(&current(&all, base));
}

/// Writes every recorded run to bench/results/breadth_depth.json.
fn header() -> Value {
    json!({
        "benchmark": "breadth_depth",
        "what": "VDPPO vs PPO (robustness reward), same env-step budget, success over 256 initial conditions (finite-trace robustness > 0)",
        "command": "cargo run --release -p dvg-bench --bin breadth_depth -- --plan",
    })
}

fn save(runs: &[Value]) {
    let mut doc = header();
    doc["runs"] = Value::Array(runs.to_vec());
    dvg_bench::write_results("breadth_depth", &doc);
}

fn plot(runs: &[Value]) {
    let out = dvg_bench::results_path("breadth_depth").with_extension("png");
    let typed: Result<Vec<dvg_train::plot::AblationRun>, _> = runs
        .iter()
        .map(|r| serde_json::from_value(r.clone()))
        .collect();
    let runs = match typed {
        Ok(r) => r,
        Err(e) => {
            eprintln!("plot: a recorded run lacks a field of the figure: {e}");
            return;
        }
    };
    if let Err(e) = dvg_train::plot::ablation(&out, &runs) {
        eprintln!("plot: {e}");
    } else {
        eprintln!("wrote {}", out.display());
    }
}
