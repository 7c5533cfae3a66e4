//! One learning run of a generated ablation spec, as the learning
//! benchmarks (`breadth_depth`, `baselines`) make it: train with a stated
//! budget, keep the checkpoint, evaluate the kept and the final
//! checkpoints on the purpose's initial conditions, and return the record
//! (purpose, stability figures, settings, code revision, setup key).

use dvg_train::mppi::MppiConfig;
use dvg_train::{self as train, Algo, Config};
use dvgc::gen::{self, Family};
use serde_json::{json, Value};

use crate::protocol::{self, Purpose};
use crate::records::{
    algo_name, checkpoint_dir, forget_snapshot, latest, setup_key, standing_id, train_resumable,
};

/// One training run of a generated spec.
#[derive(Clone, Debug, PartialEq)]
pub struct Run {
    pub family: Family,
    pub n: usize,
    pub algo: Algo,
    pub seed: u64,
    pub steps: u64,
    pub purpose: Purpose,
}

/// The plan, protocol and merge flags the learning benchmarks share.
#[derive(Debug, clap::Args)]
pub struct PlanArgs {
    /// Run the whole plan, skipping runs already recorded.
    #[arg(long, conflicts_with_all = ["family", "n", "algo", "seed"])]
    pub plan: bool,
    /// With --plan: print the runs not yet recorded as command lines, one
    /// per line (for GNU parallel or a Slurm array), and run nothing.
    #[arg(long, requires = "plan")]
    pub jobs: bool,
    /// Report runs (report seeds 1000–1002, report initial conditions);
    /// without it, development runs.
    #[arg(long)]
    pub report: bool,
    /// Train runs even when they are recorded (the code changed since):
    /// each new record names the one it takes the place of
    /// (`retrain_of`); both stay in the file, tables and pictures read
    /// the new one.
    #[arg(long, conflicts_with = "jobs")]
    pub again: bool,
    /// Add the records of results files written on other hosts.
    #[arg(long, num_args = 1.., value_name = "FILE", conflicts_with = "plan")]
    pub merge: Vec<std::path::PathBuf>,
}

impl PlanArgs {
    pub fn purpose(&self) -> Purpose {
        Purpose::of_flag(self.report)
    }
}

/// A spec family on a benchmark's command line.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum FamilyArg {
    Breadth,
    Depth,
    Agents,
}

impl FamilyArg {
    pub fn family(self) -> Family {
        match self {
            FamilyArg::Breadth => Family::Breadth,
            FamilyArg::Depth => Family::Depth,
            FamilyArg::Agents => Family::Agents,
        }
    }
}

/// Exits with the reason when a run's seed is not one of its purpose's.
pub fn check_seeds(runs: &[Run]) {
    for r in runs {
        if let Err(e) = r.purpose.check_seed(r.seed) {
            eprintln!("error: {e}");
            std::process::exit(2)
        }
    }
}

/// The fields that name a run in its record.
fn run_fields(r: &Run, nodes: usize) -> serde_json::Map<String, Value> {
    let v = json!({
        "family": family_name(r.family),
        "n": r.n,
        "algo": algo_name(r.algo),
        "seed": r.seed,
        "purpose": r.purpose.name(),
        "nodes": nodes,
        "budget_env_steps": r.steps,
    });
    match v {
        Value::Object(m) => m,
        _ => serde_json::Map::new(),
    }
}

/// A record: the run's naming fields, then `rest`'s.
fn record(r: &Run, nodes: usize, rest: Value) -> Value {
    let mut m = run_fields(r, nodes);
    if let Value::Object(more) = rest {
        m.extend(more);
    }
    Value::Object(m)
}

/// A family's name in records and on command lines.
pub fn family_name(f: Family) -> &'static str {
    match f {
        Family::Breadth => "breadth",
        Family::Depth => "depth",
        Family::Agents => "agents",
    }
}

/// The generated spec of a case and its DVG.
pub fn case(family: Family, n: usize) -> (String, dvgc::spec::Spec, dvgc::dvg::Dvg) {
    let text = gen::spec_text(family, n).expect("generated specs exist for every N the plans use");
    let source = dvgc::Source::new(format!("{} {n}", family_name(family)), text.clone());
    let (spec, dvg) = dvgc::spec_to_dvg(&source).expect("generated specs compile");
    (text, spec, dvg)
}

/// The budget of a case by its DVG's node count ([`protocol::budget_for`]).
pub fn budget(family: Family, n: usize) -> u64 {
    protocol::budget_for(case(family, n).2.nodes.len())
}

/// The setup key of a case: [`setup_key`] with the double integrator's
/// version.
pub fn case_key(spec_text: &str, cfg: &Config, algo: Algo) -> String {
    let sim = format!("double_int v{}", dvg_sim::double_int::VERSION);
    setup_key(spec_text, &sim, cfg, algo)
}

/// The record standing for run `r` of setup `key` in `runs`, if any, by
/// the id a retraining names (`retrain_of`).
pub fn recorded(runs: &[Value], r: &Run, key: &str) -> Option<String> {
    latest(runs)
        .iter()
        .rev()
        .find(|v| {
            v["family"] == family_name(r.family)
                && v["n"] == r.n
                && v["algo"] == algo_name(r.algo)
                && v["seed"] == r.seed
                && v["budget_env_steps"] == r.steps
                && v["setup"] == key
        })
        .map(standing_id)
}

/// Trains run `r` with settings `base` (its algorithm, seed and budget
/// put in), keeps its checkpoint under `out/bench/<setup>/`, evaluates
/// the kept and final checkpoints on 256 of the purpose's initial
/// conditions, and hands the record to `keep` (which saves it); then the
/// run's snapshot goes, as a recorded run has nothing to resume.
pub fn train_run(r: &Run, base: &Config, keep: impl FnOnce(Value)) {
    let (text, spec, dvg) = case(r.family, r.n);
    let key = case_key(&text, base, r.algo);
    let cfg = Config {
        algo: r.algo,
        seed: r.seed,
        steps: r.steps,
        eval_every: protocol::validation_every(base.eval_every, r.steps),
        ..base.clone()
    };
    let name = family_name(r.family);
    eprintln!(
        "{name} {} ({} nodes) {} seed {} ({}): {} env steps",
        r.n,
        dvg.nodes.len(),
        algo_name(r.algo),
        r.seed,
        r.purpose.name(),
        r.steps
    );
    let ck_dir = checkpoint_dir(&key, name, r.n, algo_name(r.algo), r.seed);
    let (trained, snapshot) = train_resumable(&spec, &dvg, &cfg, &ck_dir).unwrap_or_else(|e| {
        eprintln!("error: training {name} {}: {e}", r.n);
        std::process::exit(1)
    });
    let eval_seed = r.purpose.eval_seed();
    let evaluate = |ck: &train::Checkpoint| {
        train::eval::evaluate(&spec, &dvg, ck, 256, eval_seed, cfg.threads).unwrap_or_else(|e| {
            eprintln!("error: evaluating {name} {}: {e}", r.n);
            std::process::exit(1)
        })
    };
    let report = evaluate(&trained.checkpoint);
    let final_success = evaluate(&trained.last_checkpoint).success_rate;
    let validations: Vec<f64> = trained
        .curve
        .iter()
        .filter_map(|p| p.success_rate)
        .collect();
    let stability = protocol::stability(&validations, report.success_rate);
    eprintln!(
        "  success {:.1} % (final checkpoint {:.1} %, median of the last 5 validations {}), {:.0} s, {:.0} env steps/s",
        100.0 * report.success_rate,
        100.0 * final_success,
        stability.map_or("—".to_string(), |(m, stable)| format!(
            "{:.1} %: {}",
            100.0 * m,
            if stable { "stable" } else { "not stable" }
        )),
        trained.wall_s,
        trained.env_steps_per_s
    );
    keep(record(
        r,
        dvg.nodes.len(),
        json!({
            "env_steps": trained.checkpoint.env_steps,
            "wall_s": trained.wall_s,
            "env_steps_per_s": trained.env_steps_per_s,
            "threads": cfg.threads,
            "success_rate": report.success_rate,
            "final_success_rate": final_success,
            "median_last5_validation": stability.map(|s| s.0),
            "stable": stability.map(|s| s.1),
            "mean_robustness": report.mean_robustness,
            "conjuncts": report.conjuncts,
            "eval_episodes": report.episodes,
            "eval_horizon": report.horizon,
            "eval_seed": eval_seed,
            "validation": crate::records::validation(&trained),
            "config": cfg,
            "revision": crate::revision(),
            "resumed_at": trained.resumed_at,
            "setup": key,
        }),
    ));
    forget_snapshot(&snapshot);
}

/// Initial conditions TL-MPPI is evaluated on: the first 64 of the
/// learners' 256, as each of its episodes costs about 10⁷ simulator steps
/// (a training run's budget is 2·10⁷); the tables say how many.
pub const MPPI_EPISODES: usize = 64;

/// TL-MPPI's settings, bench/configs/mppi.toml (seed 0: a run's seed is
/// its own); a file that cannot be read or holds bad settings ends the
/// program with the reason.
pub fn mppi_config() -> MppiConfig {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs/mppi.toml");
    let fail = |e: String| -> ! {
        eprintln!("error: {}: {e}", path.display());
        std::process::exit(2)
    };
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| fail(e.to_string()));
    let cfg: MppiConfig = toml::from_str(&text).unwrap_or_else(|e| fail(e.to_string()));
    if let Err(e) = cfg.check() {
        fail(e.to_string())
    }
    MppiConfig { seed: 0, ..cfg }
}

/// The setup key of a TL-MPPI case: the spec text, the simulator and the
/// planner's settings (give them with seed 0: the seed is the run's).
pub fn mppi_key(spec_text: &str, cfg: &MppiConfig) -> String {
    let sim = format!("double_int v{}", dvg_sim::double_int::VERSION);
    let settings = serde_json::to_string(cfg).expect("settings serialise");
    crate::records::key_of_parts(spec_text, &sim, &settings)
}

/// What one TL-MPPI evaluation measured: the evaluator's report and the
/// planner's cost an episode.
pub struct Planned {
    pub report: dvg_train::eval::EvalReport,
    /// Simulator steps the planner spent an episode (its rollouts).
    pub sim_steps_per_episode: f64,
    pub plans_per_episode: f64,
    pub wall_s: f64,
}

/// Runs TL-MPPI with `cfg` (its seed the run's) on `episodes` initial
/// conditions drawn from `eval_seed` on `threads` threads, printing what
/// it does under `label`; an evaluation that fails ends the program with
/// the reason. Both planning benchmarks (bench/baselines, bench/tasks)
/// measure through it.
pub fn plan_measured(
    label: &str,
    spec: &dvgc::spec::Spec,
    dvg: &dvgc::dvg::Dvg,
    cfg: &MppiConfig,
    episodes: usize,
    eval_seed: u64,
    threads: usize,
) -> Planned {
    eprintln!(
        "{label} TL-MPPI seed {}: {episodes} episodes, {} samples × {} steps × {} iterations a plan, a plan every {} steps",
        cfg.seed, cfg.samples, cfg.horizon, cfg.iterations, cfg.replan_every
    );
    let start = std::time::Instant::now();
    let (report, costs) = dvg_train::mppi::evaluate(spec, dvg, cfg, episodes, eval_seed, threads)
        .unwrap_or_else(|e| {
            eprintln!("error: TL-MPPI on {label}: {e}");
            std::process::exit(1)
        });
    let wall_s = start.elapsed().as_secs_f64();
    let per = |total: f64| total / costs.len().max(1) as f64;
    let planned = Planned {
        sim_steps_per_episode: per(costs.iter().map(|c| c.sim_steps as f64).sum()),
        plans_per_episode: per(costs.iter().map(|c| c.plans as f64).sum()),
        wall_s,
        report,
    };
    eprintln!(
        "  success {:.1} %, {:.2e} simulator steps an episode, {wall_s:.0} s",
        100.0 * planned.report.success_rate,
        planned.sim_steps_per_episode,
    );
    planned
}

/// Runs TL-MPPI (no training) on `episodes` of the purpose's initial
/// conditions of run `r`'s case and returns the record: success as for
/// the learners, and the simulator steps the planner spent an episode.
pub fn plan_run(r: &Run, cfg: &MppiConfig, episodes: usize, threads: usize) -> Value {
    let (text, spec, dvg) = case(r.family, r.n);
    let cfg = MppiConfig {
        seed: r.seed,
        ..cfg.clone()
    };
    let label = format!("{} {} ({})", family_name(r.family), r.n, r.purpose.name());
    let eval_seed = r.purpose.eval_seed();
    let p = plan_measured(&label, &spec, &dvg, &cfg, episodes, eval_seed, threads);
    record(
        r,
        dvg.nodes.len(),
        json!({
            "sim_steps_per_episode": p.sim_steps_per_episode,
            "plans_per_episode": p.plans_per_episode,
            "wall_s": p.wall_s,
            "threads": threads,
            "success_rate": p.report.success_rate,
            "mean_robustness": p.report.mean_robustness,
            "conjuncts": p.report.conjuncts,
            "eval_episodes": p.report.episodes,
            "eval_horizon": p.report.horizon,
            "eval_seed": eval_seed,
            "config": cfg,
            "revision": crate::revision(),
            "setup": mppi_key(&text, &MppiConfig { seed: 0, ..cfg.clone() }),
        }),
    )
}
