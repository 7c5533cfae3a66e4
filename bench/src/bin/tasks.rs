//! The team tasks and the agents ablation: VDPPO against the learning
//! baselines (PPO, PPO-LSTM, LCRL) on Herding, Delivery (and their
//! hardware layouts) and `dvgc gen agents N`, each with a stated budget of
//! environment steps; and the simulators' own speed. The baselines train
//! on episodes as long as the task's evaluation episodes (200 steps on
//! Delivery, 512 on Herding and the double integrator), as in
//! bench/baselines. Records append to bench/results/tasks.json, and the figure
//! bench/results/tasks.png is redrawn from the current setup's runs (a
//! settings file other than the budget one draws tasks_<its stem>.png).
//!
//! `cargo run --release -p dvg-bench --bin tasks -- --task T --algo A
//!  --seed S [--steps N] [--config FILE.toml]` trains one run,
//! `--algo mppi` runs TL-MPPI (bench/configs/mppi.toml) on the first 64
//! evaluation starts instead of training;
//! `-- --plan` every task with every learner and TL-MPPI on seeds 0, 1, 2 (skipping
//! runs already recorded with the same budget and setup), each task with
//! its own settings and budget from bench/configs/tasks_plan.toml (the
//! best found for it so far; `--plan-file` names another), and redraws
//! bench/results/tasks_plan.png from those setups' runs; `--plan --jobs`
//! prints the plan's runs as one command per line instead (a job list
//! for GNU parallel or a Slurm array, as breadth_depth's; records merge
//! as docs/train.md says), `-- --speed`
//! measures the simulators, `-- --reeval --task T` evaluates every
//! recorded run of T again from its kept checkpoint and appends the
//! results as records of their own (the training records stay; `--spec
//! F` only the runs on development spec F, `--eval-episodes N --eval-seed
//! S` on another set of starts);
//! `--again` trains a recorded run anew after a change to the code, the
//! new record naming the one it takes the place of (`retrain_of`).
//!
//! A training run is evaluated on 256 evaluation initial states (the
//! evaluator's seed, never trained or validated on) with the float
//! networks and, for VDPPO, with the int8 blob through
//! `dvg_runtime::Runtime`; the record has both successes, every top-level
//! conjunct's rate, and how often the int8 policy acted in the same DVG
//! node as the float one. The paths of the int8 evaluation are drawn to
//! bench/results/tasks/<task>-<algo>-s<seed>.png (`…-s<seed>_<settings
//! stem>.png` under another settings file).
//!
//! Tuning: a single run's settings default to bench/configs/budget_20m.toml,
//! tuned on double-integrator breadth and depth runs. The plan's per-task
//! settings were chosen on these tasks' development runs (seeds 0–2, the
//! evaluation starts reported here): they are development numbers, as
//! the README says.

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Parser;

use dvg_bench::learning::{mppi_config, MPPI_EPISODES};
use dvg_bench::records::{
    algo_name, latest, load, picture_suffix, settings_name, setup_key, standing_id, RunArgs,
};
use dvg_bench::team_tasks::{self, spec_text, TaskSettings};
use dvg_train::eval::{doomed_starts, evaluate, evaluate_int8, EvalReport, EVAL_SEED};
use dvg_train::{self as train, Algo, Config};
use serde_json::{json, Value};

/// The tasks, by the name records carry.
const TASKS: [&str; 8] = [
    "agents1",
    "agents2",
    "agents3",
    "agents4",
    "delivery",
    "herding",
    "delivery_hardware",
    "herding_hardware",
];

/// Evaluation initial states per run.
const EPISODES: usize = 256;

/// Steps where the int8 flight and the float flight from the same start
/// are in the same node at the same step, over all steps either took (a
/// step one of them did not take counts as a difference). Once one action
/// differs the two flights part, so this measures how far they stay
/// together rather than quantisation alone ([`EvalReport::node_agreement`]
/// compares on the same states).
fn node_agreement(float: &EvalReport, int8: &EvalReport) -> f64 {
    let (mut same, mut all) = (0usize, 0usize);
    for (a, b) in float.paths.iter().zip(&int8.paths) {
        same += a.nodes.iter().zip(&b.nodes).filter(|(x, y)| x == y).count();
        all += a.nodes.len().max(b.nodes.len());
    }
    same as f64 / all.max(1) as f64
}

/// The float and the int8 flights from the same starts, paired: how
/// many starts only the float policy satisfies, how many only the int8
/// one, and the exact two-sided sign test's p-value of that split (how
/// likely a split at least this uneven is when neither policy is the
/// better, each discordant start a fair coin). Two flights part at the
/// first differing action and a barely trained policy's outcomes are
/// chaotic in it, so a success gap of a few points can be rounding's
/// noise rather than its bias; the p-value tells which.
fn paired(float: &[f64], int8: &[f64]) -> Value {
    let mut only = (0u64, 0u64);
    for (f, q) in float.iter().zip(int8) {
        match (*f > 0.0, *q > 0.0) {
            (true, false) => only.0 += 1,
            (false, true) => only.1 += 1,
            _ => {}
        }
    }
    json!({
        "float_only": only.0,
        "int8_only": only.1,
        "sign_test_p": sign_test_p(only.0, only.1),
    })
}

/// Exact two-sided sign test: `2 · P(K ≤ min(a, b))` for K ~ Binomial(a +
/// b, ½), at most 1. The binomial terms are built by their ratio from
/// `2^-n` (n ≤ a few thousand starts stays inside f64).
fn sign_test_p(a: u64, b: u64) -> f64 {
    let n = a + b;
    let mut term = 0.5f64.powi(n as i32);
    let mut tail = 0.0;
    for k in 0..=a.min(b) {
        tail += term;
        term *= (n - k) as f64 / (k + 1) as f64;
    }
    (2.0 * tail).min(1.0)
}

/// A checkpoint on the tasks' evaluation starts: the float networks and,
/// for VDPPO, the int8 blob through the runtime, each report with the
/// starts' doomed count.
fn evaluations(
    spec: &dvgc::spec::Spec,
    dvg: &dvgc::dvg::Dvg,
    ck: &train::Checkpoint,
    starts: Starts,
    threads: usize,
) -> (EvalReport, Option<EvalReport>) {
    let Starts { episodes, seed } = starts;
    let doomed = doomed_starts(spec, dvg, episodes, seed).unwrap_or_else(|e| fail(&e.to_string()));
    let float = EvalReport {
        doomed_starts: doomed,
        ..evaluate(spec, dvg, ck, episodes, seed, threads).unwrap_or_else(|e| fail(&e.to_string()))
    };
    let int8 = (ck.algo == Algo::Vdppo).then(|| EvalReport {
        doomed_starts: doomed,
        ..evaluate_int8(spec, dvg, ck, episodes, seed, threads)
            .unwrap_or_else(|e| fail(&e.to_string()))
    });
    (float, int8)
}

/// The evaluation's initial states: how many, and the seed they are
/// drawn from.
#[derive(Clone, Copy)]
struct Starts {
    episodes: usize,
    seed: u64,
}

/// The starts every training record is scored on.
const REPORT_STARTS: Starts = Starts {
    episodes: EPISODES,
    seed: EVAL_SEED,
};

/// Adds the evaluation's fields to a training or re-evaluation record
/// (one list for both kinds, so they carry the same measures).
fn with_evaluation(record: &mut Value, seed: u64, float: &EvalReport, int8: Option<&EvalReport>) {
    let fields = json!({
        "eval_episodes": float.episodes,
        "eval_horizon": float.horizon,
        "eval_seed": seed,
        "success_rate": float.success_rate,
        "float": summary(float),
        "int8": int8.map(summary),
        "int8_vs_float": int8.map(|q| paired(&float.robustness, &q.robustness)),
    });
    if let (Some(r), Value::Object(f)) = (record.as_object_mut(), fields) {
        r.extend(f);
    }
}

fn summary(r: &EvalReport) -> Value {
    json!({
        "success_rate": r.success_rate,
        "mean_robustness": r.mean_robustness,
        "terminated": r.terminated,
        "mean_length": r.mean_length,
        "conjuncts": r.conjuncts,
        "crashes": r.crashes,
        "violations": r.violations,
        "doomed_starts": r.doomed_starts,
    })
}

fn header() -> Value {
    json!({
        "benchmark": "tasks",
        "what": "team tasks and the agents ablation: VDPPO (float and int8 through the runtime) vs PPO at the same env-step budget, success over 256 evaluation initial states (finite-trace robustness > 0); simulator speed records have kind \"simulator\"",
        "command": "cargo run --release -p dvg-bench --bin tasks -- --plan [--jobs] | --task T --algo A --seed S [--config FILE --steps N] | --speed",
        "tuning": "a single run's settings default to bench/configs/budget_20m.toml, tuned on double-integrator breadth/depth runs; the plan's per-task settings (bench/configs/tasks_plan.toml) and the settings files runs name were chosen on these tasks' development runs (seeds 0-2, these evaluation starts): development numbers",
    })
}

struct Run {
    task: &'static str,
    algo: Algo,
    seed: u64,
    /// The settings file it trains with.
    settings: PathBuf,
    /// Environment steps.
    steps: u64,
    /// A development spec for the task's simulator instead of the shipped
    /// one (bench/specs/), recorded by path and text.
    spec: Option<PathBuf>,
    /// Train it even when it is recorded (`--again`).
    again: bool,
}

/// The learners a plan trains on every task: VDPPO and the baselines
/// that learn (TL-MPPI plans instead: bench/baselines).
const LEARNERS: [Algo; 4] = [Algo::Vdppo, Algo::Ppo, Algo::PpoLstm, Algo::Lcrl];

/// The settings a run of `algo` trains with: `base`, and for a baseline
/// training episodes as long as the task's evaluation episodes unless
/// `base` sets a length (bench/baselines' rule: a baseline trains on
/// episodes as long as those it is scored on; VDPPO's nodes each learn a
/// sub-task, on the simulator's training horizon).
fn run_config(base: &Config, algo: Algo, env: &dvg_sim::env::Env) -> Config {
    let train_horizon = match algo {
        Algo::Vdppo => base.train_horizon,
        _ => base.train_horizon.or(Some(env.eval_horizon())),
    };
    Config {
        algo,
        train_horizon,
        ..base.clone()
    }
}

/// The plan's default per-task settings.
fn default_plan_file() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs/tasks_plan.toml")
}

/// Each task's settings in a plan file, its settings files resolved
/// against bench/configs/ and checked to exist.
fn plan_settings(file: &std::path::Path) -> std::collections::BTreeMap<String, TaskSettings> {
    let text = std::fs::read_to_string(file)
        .unwrap_or_else(|e| fail(&format!("cannot read {}: {e}", file.display())));
    let mut plan = team_tasks::plan_settings(&text, &TASKS)
        .unwrap_or_else(|e| fail(&format!("{}: {e}", file.display())));
    for (task, s) in plan.iter_mut() {
        for name in [&mut s.vdppo, &mut s.baselines] {
            let path = dvg_bench::configs_dir().join(&*name);
            if !path.is_file() {
                fail(&format!(
                    "{}: [{task}] names {name}, which is not in bench/configs/",
                    file.display()
                ));
            }
            *name = path.display().to_string();
        }
    }
    plan
}

/// The settings file a run of `algo` takes from its task's plan entry.
fn plan_file_of(s: &TaskSettings, algo: Algo) -> &str {
    match algo {
        Algo::Vdppo => &s.vdppo,
        _ => &s.baselines,
    }
}

fn plan(file: &std::path::Path) -> Vec<Run> {
    let settings = plan_settings(file);
    let mut runs = Vec::new();
    for seed in 0..3 {
        for task in TASKS {
            let s = &settings[task];
            for algo in LEARNERS.into_iter().chain([Algo::Mppi]) {
                runs.push(Run {
                    task,
                    algo,
                    seed,
                    settings: PathBuf::from(plan_file_of(s, algo)),
                    steps: s.steps,
                    spec: None,
                    again: false,
                });
            }
        }
    }
    runs
}

/// The command that makes one run of a plan by itself.
fn job(r: &Run) -> String {
    let mut line = format!(
        "cargo run --release -p dvg-bench --bin tasks -- --task {} --algo {} --seed {}",
        r.task,
        algo_name(r.algo),
        r.seed
    );
    if r.algo != Algo::Mppi {
        let rel = r
            .settings
            .strip_prefix(dvg_bench::configs_dir())
            .map_or(r.settings.clone(), |p| {
                PathBuf::from("bench/configs").join(p)
            });
        line.push_str(&format!(" --steps {} --config {}", r.steps, rel.display()));
    }
    line
}

fn train_one(r: &Run) {
    let base = dvg_bench::records::read_config(&r.settings);
    let budget = r.steps;
    let settings_name = settings_name(&r.settings);
    let text = match &r.spec {
        Some(p) => {
            std::fs::read_to_string(p).unwrap_or_else(|e| fail(&format!("{}: {e}", p.display())))
        }
        None => spec_text(r.task).unwrap_or_else(|e| fail(&e)),
    };
    let source = dvgc::Source::new(format!("{}.tl", r.task), text.clone());
    let (spec, dvg) = dvgc::spec_to_dvg(&source).unwrap_or_else(|e| fail(&e.render()));
    let task = train::task::Task::new(&spec, &dvg).unwrap_or_else(|e| fail(&e.to_string()));
    let settings = run_config(&base, r.algo, &task.env);
    let key = setup_key(&text, &task.env.version(), &settings, r.algo);
    let path = dvg_bench::results_path("tasks");
    let standing = latest(&load(&path))
        .iter()
        .rev()
        .find(|v| {
            v["kind"] == "training"
                && v["task"] == r.task
                && v["algo"] == algo_name(r.algo)
                && v["seed"] == r.seed
                && v["budget_env_steps"] == budget
                && v["setup"] == key.as_str()
        })
        .map(standing_id);
    if standing.is_some() && !r.again {
        eprintln!(
            "skip {} {} seed {} (recorded)",
            r.task,
            algo_name(r.algo),
            r.seed
        );
        return;
    }
    let cfg = Config {
        seed: r.seed,
        steps: budget,
        ..settings
    };
    eprintln!(
        "{} ({} nodes, {}) {} seed {}: {budget} env steps",
        r.task,
        dvg.nodes.len(),
        task.env.version(),
        algo_name(r.algo),
        r.seed
    );
    let run_name = team_tasks::run_name(r.task, r.spec.as_deref(), algo_name(r.algo), r.seed);
    let ck_dir = team_tasks::checkpoint_dir(&key, &run_name);
    let (trained, snapshot) = dvg_bench::records::train_resumable(&spec, &dvg, &cfg, &ck_dir)
        .unwrap_or_else(|e| fail(&e));
    let ck = &trained.checkpoint;
    let (float, int8) = evaluations(&spec, &dvg, ck, REPORT_STARTS, cfg.threads);
    let trajectory_agreement = int8.as_ref().map(|q| node_agreement(&float, q));
    let agreement = int8.as_ref().and_then(|q| q.node_agreement);
    eprintln!(
        "  success {:.1} % float{}, {:.0} s, {:.0} env steps/s",
        100.0 * float.success_rate,
        int8.as_ref().map_or(String::new(), |q| format!(
            ", {:.1} % int8, same node as float on {:.2} % of steps",
            100.0 * q.success_rate,
            100.0 * agreement.unwrap_or(0.0)
        )),
        trained.wall_s,
        trained.env_steps_per_s
    );
    let pictures = dvg_bench::results_path("tasks").with_extension("");
    let picture = pictures.join(format!("{run_name}{}.png", picture_suffix(&settings_name)));
    let drawn = std::fs::create_dir_all(&pictures)
        .map_err(|e| e.to_string())
        .and_then(|()| {
            train::plot::paths(
                &picture,
                &format!("{run_name}, {} steps", ck.env_steps),
                int8.as_ref().unwrap_or(&float),
                &task.env,
                16,
            )
            .map_err(|e| e.to_string())
        });
    if let Err(e) = drawn {
        eprintln!("cannot draw {}: {e}", picture.display());
    }
    let mut record = json!({
        "kind": "training",
        "task": r.task,
        "spec_file": r.spec.as_ref().map(|p| p.display().to_string()),
        "spec_text": r.spec.as_ref().map(|_| text.clone()),
        "algo": algo_name(r.algo),
        "seed": r.seed,
        "nodes": dvg.nodes.len(),
        "simulator": task.env.version(),
        "budget_env_steps": budget,
        "env_steps": ck.env_steps,
        "wall_s": trained.wall_s,
        "env_steps_per_s": trained.env_steps_per_s,
        "threads": cfg.threads,
        // Same node at the same step of the int8 and the float flight
        // (the first records' only measure, hence the plain name).
        "node_agreement": trajectory_agreement,
        // Same node, and same joint action, as the float executive on
        // the int8 flight's own signals.
        "same_state_node_agreement": agreement,
        "same_state_action_agreement": int8.as_ref().and_then(|q| q.action_agreement),
        "validation": dvg_bench::records::validation(&trained),
        "config": cfg,
        "revision": dvg_bench::revision(),
        "resumed_at": trained.resumed_at,
        "setup": key,
    });
    with_evaluation(&mut record, REPORT_STARTS.seed, &float, int8.as_ref());
    if let Some(of) = standing {
        record["retrain_of"] = json!(of);
    }
    dvg_bench::records::append("tasks", header(), record);
    dvg_bench::records::forget_snapshot(&snapshot);
}

/// Evaluates the kept checkpoint of every training record of `task_name`
/// again, with this revision's evaluator, on the records' evaluation
/// starts, and appends each result as a record (`kind: "reevaluation"`,
/// `reeval_of` naming the training record by its run, setup and
/// revision). Runs whose checkpoint is gone are named and skipped.
/// With `only_spec`, only the runs trained on that development spec;
/// `starts` other than [`REPORT_STARTS`] score them on another set (to
/// tell, say, an int8 gap from the luck of 256 starts).
fn reeval(task_name: &str, only_spec: Option<&Path>, starts: Starts) {
    let all = load(&dvg_bench::results_path("tasks"));
    for v in all.iter().filter(|v| {
        v["kind"] == "training"
            && v["task"] == task_name
            && only_spec.is_none_or(|f| v["spec_file"].as_str() == f.to_str())
    }) {
        let (Some(algo_text), Some(seed), Some(setup)) =
            (v["algo"].as_str(), v["seed"].as_u64(), v["setup"].as_str())
        else {
            continue;
        };
        let spec_file = v["spec_file"].as_str().map(PathBuf::from);
        let run_name = team_tasks::run_name(task_name, spec_file.as_deref(), algo_text, seed);
        let ck_path = team_tasks::checkpoint_dir(setup, &run_name).join("checkpoint.json");
        let Ok(ck_text) = std::fs::read_to_string(&ck_path) else {
            eprintln!(
                "skip {run_name} ({setup}): no checkpoint at {}",
                ck_path.display()
            );
            continue;
        };
        let text = match v["spec_text"].as_str() {
            Some(t) => t.to_string(),
            None => spec_text(task_name).unwrap_or_else(|e| fail(&e)),
        };
        let source = dvgc::Source::new(format!("{task_name}.tl"), text);
        let (spec, dvg) = dvgc::spec_to_dvg(&source).unwrap_or_else(|e| fail(&e.render()));
        let ck = match train::Checkpoint::from_json(&ck_text, &spec, &dvg) {
            Ok(ck) => ck,
            Err(e) => {
                eprintln!("skip {run_name} ({setup}): {e}");
                continue;
            }
        };
        let threads = std::thread::available_parallelism().map_or(2, |t| t.get());
        let (float, int8) = evaluations(&spec, &dvg, &ck, starts, threads);
        eprintln!(
            "{run_name} ({setup}, {}): success {:.1} % float{} (recorded {:.1} %)",
            v["revision"].as_str().unwrap_or("?"),
            100.0 * float.success_rate,
            int8.as_ref().map_or(String::new(), |q| format!(
                ", {:.1} % int8",
                100.0 * q.success_rate
            )),
            100.0 * v["success_rate"].as_f64().unwrap_or(f64::NAN)
        );
        let mut record = json!({
            "kind": "reevaluation",
            "reeval_of": {
                "run": run_name,
                "setup": setup,
                "revision": v["revision"],
            },
            "task": task_name,
            "algo": algo_text,
            "seed": seed,
            "env_steps": ck.env_steps,
            "revision": dvg_bench::revision(),
        });
        with_evaluation(&mut record, starts.seed, &float, int8.as_ref());
        dvg_bench::records::append("tasks", header(), record);
    }
}

/// Each task's simulator alone: env steps per second over a batch of 4096
/// environments under random lattice commands, on one thread and on two,
/// and for Herding the share of a step the sheep's policy takes.
fn speed() {
    const ENVS: usize = 4096;
    const STEPS: usize = 40;
    for task_name in ["agents2", "agents4", "delivery", "herding"] {
        let text = spec_text(task_name).unwrap_or_else(|e| fail(&e));
        let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new(task_name, text))
            .unwrap_or_else(|e| fail(&e.render()));
        let task = train::task::Task::new(&spec, &dvg).unwrap_or_else(|e| fail(&e.to_string()));
        let env = &task.env;
        let mut rng = dvg_sim::rng::SplitMix64(7);
        let actions: Vec<Vec<u8>> = (0..STEPS)
            .map(|_| {
                (0..ENVS * task.agents)
                    .map(|_| rng.below(9) as u8)
                    .collect()
            })
            .collect();
        // The best of three passes, resets left out of the timing.
        let rate = |threads: usize| {
            let mut best = f64::INFINITY;
            for _ in 0..3 {
                let mut b = env.training_initial(ENVS, 1);
                let t = Instant::now();
                for a in &actions {
                    env.step(&mut b, a, threads);
                }
                best = best.min(t.elapsed().as_secs_f64());
            }
            (ENVS * STEPS) as f64 / best
        };
        let (one, two) = (rate(1), rate(2));
        let sheep_share = match env {
            dvg_sim::env::Env::Herding(h) => {
                // Interleaved on the same states: before each one-thread
                // step, the sheep's policy alone over the batch as it
                // stands, so both timings see the same scenes (timed
                // apart, on the starts only, the share came out above
                // 100 %).
                let (mut policy, mut whole) = (0.0f64, 0.0f64);
                for _ in 0..3 {
                    let mut b = h.training_initial(ENVS, 1);
                    for a in &actions {
                        let t = Instant::now();
                        for e in 0..ENVS {
                            let s = dvg_sim::herding::Herding::scene(&b, e);
                            for k in 0..dvg_sim::herding::SHEEP {
                                std::hint::black_box(h.sheep_velocity(&s, k));
                            }
                        }
                        policy += t.elapsed().as_secs_f64();
                        let t = Instant::now();
                        h.step(&mut b, a, 1);
                        whole += t.elapsed().as_secs_f64();
                    }
                }
                Some(policy / whole)
            }
            _ => None,
        };
        eprintln!(
            "{task_name}: {one:.0} env steps/s on 1 thread, {two:.0} on 2{}",
            sheep_share.map_or(String::new(), |s| format!(
                ", sheep policy {:.0} % of a step",
                100.0 * s
            ))
        );
        dvg_bench::records::append(
            "tasks",
            header(),
            json!({
                "kind": "simulator",
                "task": task_name,
                "simulator": env.version(),
                "envs": ENVS,
                "steps": STEPS,
                "env_steps_per_s_1_thread": one,
                "env_steps_per_s_2_threads": two,
                "sheep_policy_share": sheep_share,
                "machine_cores": std::thread::available_parallelism().map_or(0, |n| n.get()),
                "revision": dvg_bench::revision(),
            }),
        );
    }
}

/// The setup key of TL-MPPI on a task: the spec text, the simulator and
/// the planner's settings.
fn mppi_task_key(text: &str, env: &dvg_sim::env::Env) -> String {
    let settings = serde_json::to_string(&mppi_config()).expect("settings serialise");
    dvg_bench::records::key_of_parts(text, &env.version(), &settings)
}

/// Runs TL-MPPI (a planner: nothing is trained) on the first
/// [`MPPI_EPISODES`] evaluation starts of a task and appends the record
/// (`kind: "planning"`), with the simulator steps it spent an episode.
fn plan_one(r: &Run) {
    let text = spec_text(r.task).unwrap_or_else(|e| fail(&e));
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new(format!("{}.tl", r.task), text.clone()))
        .unwrap_or_else(|e| fail(&e.render()));
    let task = train::task::Task::new(&spec, &dvg).unwrap_or_else(|e| fail(&e.to_string()));
    let key = mppi_task_key(&text, &task.env);
    let path = dvg_bench::results_path("tasks");
    if load(&path).iter().any(|v| {
        v["kind"] == "planning"
            && v["task"] == r.task
            && v["seed"] == r.seed
            && v["setup"] == key.as_str()
    }) {
        eprintln!("skip {} mppi seed {} (recorded)", r.task, r.seed);
        return;
    }
    let cfg = dvg_train::mppi::MppiConfig {
        seed: r.seed,
        ..mppi_config()
    };
    let threads = std::thread::available_parallelism().map_or(2, |t| t.get());
    let p = dvg_bench::learning::plan_measured(
        r.task,
        &spec,
        &dvg,
        &cfg,
        MPPI_EPISODES,
        EVAL_SEED,
        threads,
    );
    dvg_bench::records::append(
        "tasks",
        header(),
        json!({
            "kind": "planning",
            "task": r.task,
            "algo": algo_name(Algo::Mppi),
            "seed": r.seed,
            "nodes": dvg.nodes.len(),
            "simulator": task.env.version(),
            "sim_steps_per_episode": p.sim_steps_per_episode,
            "plans_per_episode": p.plans_per_episode,
            "wall_s": p.wall_s,
            "threads": threads,
            "eval_episodes": p.report.episodes,
            "eval_horizon": p.report.horizon,
            "eval_seed": EVAL_SEED,
            "success_rate": p.report.success_rate,
            "float": summary(&p.report),
            "config": cfg,
            "revision": dvg_bench::revision(),
            "setup": key,
        }),
    );
}

/// The settings and budget a picture draws a task's runs of a learner
/// with (`None`: leave them out).
type SetupOf<'a> = &'a dyn Fn(&str, Algo) -> Option<(Config, u64)>;

/// Redraws bench/results/<name>.png from the training runs of the setups
/// `setup` gives (each task's key under its settings) and TL-MPPI's.
fn figure(name: &str, title: &str, setup: SetupOf) {
    let mut bars = Vec::new();
    // A retraining (`--again`) is drawn in place of the run it names.
    let runs = latest(&load(&dvg_bench::results_path("tasks")));
    for task_name in TASKS {
        let Ok(text) = spec_text(task_name) else {
            continue;
        };
        let Ok((spec, dvg)) = dvgc::spec_to_dvg(&dvgc::Source::new(task_name, text.clone())) else {
            continue;
        };
        let Ok(task) = train::task::Task::new(&spec, &dvg) else {
            continue;
        };
        for algo in LEARNERS {
            let Some((base, budget)) = setup(task_name, algo) else {
                continue;
            };
            let key = setup_key(
                &text,
                &task.env.version(),
                &run_config(&base, algo, &task.env),
                algo,
            );
            for v in runs.iter().filter(|v| {
                v["kind"] == "training"
                    && v["task"] == task_name
                    && v["algo"] == algo_name(algo)
                    && v["setup"] == key.as_str()
                    && v["budget_env_steps"] == budget
                    && v["spec_file"].is_null()
            }) {
                let mut push = |label: &str, s: Option<f64>| {
                    if let Some(s) = s {
                        bars.push(train::plot::TaskRun {
                            task: task_name.to_string(),
                            label: label.to_string(),
                            success_rate: s,
                        });
                    }
                };
                match algo {
                    Algo::Vdppo => {
                        push("VDPPO", v["success_rate"].as_f64());
                        push("VDPPO int8", v["int8"]["success_rate"].as_f64());
                    }
                    Algo::Ppo => push("PPO", v["success_rate"].as_f64()),
                    Algo::Lcrl => push("LCRL", v["success_rate"].as_f64()),
                    Algo::PpoLstm => push("PPO-LSTM", v["success_rate"].as_f64()),
                    // Not a learner: its planning records are read below.
                    Algo::Mppi => {}
                }
            }
        }
        let key = mppi_task_key(&text, &task.env);
        for v in runs.iter().filter(|v| {
            v["kind"] == "planning" && v["task"] == task_name && v["setup"] == key.as_str()
        }) {
            if let Some(s) = v["success_rate"].as_f64() {
                bars.push(train::plot::TaskRun {
                    task: task_name.to_string(),
                    label: format!("TL-MPPI ({MPPI_EPISODES} starts)"),
                    success_rate: s,
                });
            }
        }
    }
    if bars.is_empty() {
        return;
    }
    let out = dvg_bench::results_path(name).with_extension("png");
    match train::plot::tasks(&out, title, &bars) {
        Ok(()) => eprintln!("wrote {}", out.display()),
        Err(e) => eprintln!("cannot draw {}: {e}", out.display()),
    }
}

fn fail(msg: &str) -> ! {
    eprintln!("error: {msg}");
    std::process::exit(2)
}

/// Team tasks: one run, the plan, or the simulators' speed.
#[derive(Parser)]
struct Args {
    /// Every task, VDPPO and the learning baselines, seeds 0..3, each task
    /// with its plan settings (bench/configs/tasks_plan.toml), skipping
    /// recorded runs.
    #[arg(long, conflicts_with_all = ["task", "algo", "seed", "speed", "config", "steps"])]
    plan: bool,
    /// With `--plan`: print its runs as one command per line (a job list
    /// for GNU parallel or a Slurm array) instead of running them.
    #[arg(long, requires = "plan")]
    jobs: bool,
    /// With `--plan`: the per-task settings file (default
    /// bench/configs/tasks_plan.toml).
    #[arg(long, requires = "plan")]
    plan_file: Option<PathBuf>,
    /// Measure the simulators alone.
    #[arg(long)]
    speed: bool,
    /// Evaluate the kept checkpoint of every recorded training run of
    /// `--task` again (float, and int8 for VDPPO) and append each result
    /// as a record of its own, naming the run (`reeval_of`).
    #[arg(long, requires = "task", conflicts_with_all = ["plan", "speed"])]
    reeval: bool,
    /// With `--reeval`: this many initial states instead of the records'
    /// 256 (with `--eval-seed`, a set the records were not scored on).
    #[arg(long, requires = "reeval", value_parser = clap::value_parser!(u32).range(1..=65536))]
    eval_episodes: Option<u32>,
    /// With `--reeval`: draw the initial states from this seed instead of
    /// the records' evaluation seed.
    #[arg(long, requires = "reeval")]
    eval_seed: Option<u64>,
    /// The task of a single run.
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(TASKS))]
    task: Option<String>,
    #[command(flatten)]
    run: RunArgs,
    /// Train the run even when it is recorded (the code changed since):
    /// the new record names the one it takes the place of (`retrain_of`);
    /// both stay in the file.
    #[arg(long, conflicts_with = "plan")]
    again: bool,
    /// A development spec for the task's simulator (e.g. bench/specs/*.tl)
    /// instead of the shipped one; its runs are recorded with it and left
    /// out of the figure.
    #[arg(long, conflicts_with = "plan")]
    spec: Option<PathBuf>,
}

fn main() {
    let args = Args::parse();
    if args.speed {
        speed();
        return;
    }
    if args.reeval {
        let task = args.task.as_deref().unwrap_or_default();
        let starts = Starts {
            episodes: args
                .eval_episodes
                .map_or(REPORT_STARTS.episodes, |n| n as usize),
            seed: args.eval_seed.unwrap_or(REPORT_STARTS.seed),
        };
        reeval(task, args.spec.as_deref(), starts);
        return;
    }
    let plan_file = args.plan_file.clone().unwrap_or_else(default_plan_file);
    let runs = if args.plan {
        plan(&plan_file)
    } else {
        let Some(task) = args.task.as_deref() else {
            fail("name a --task (or --plan, or --speed)")
        };
        let task = TASKS
            .into_iter()
            .find(|t| *t == task)
            .unwrap_or_else(|| fail("unknown task"));
        vec![Run {
            task,
            algo: args.run.algo(),
            seed: args.run.seed,
            settings: args.run.config_path(),
            steps: args.run.steps,
            spec: args.spec.clone(),
            again: args.again,
        }]
    };
    if args.jobs {
        for r in &runs {
            println!("{}", job(r));
        }
        return;
    }
    for r in &runs {
        if r.algo == Algo::Mppi {
            if r.spec.is_some() {
                fail("--spec trains a development spec; TL-MPPI plans on the shipped ones")
            }
            plan_one(r);
        } else {
            train_one(r);
        }
        if args.plan {
            let settings = plan_settings(&plan_file);
            figure(
                "tasks_plan",
                "success on 256 evaluation starts, each task with its plan settings (bench/configs/tasks_plan.toml)",
                &|task, algo| {
                    let s = settings.get(task)?;
                    Some((
                        dvg_bench::records::read_config(std::path::Path::new(plan_file_of(s, algo))),
                        s.steps,
                    ))
                },
            );
        } else {
            let name = settings_name(&r.settings);
            let base = dvg_bench::records::read_config(&r.settings);
            figure(
                &format!("tasks{}", picture_suffix(&name)),
                &format!(
                    "success on 256 evaluation starts, {} M env steps per run, {name}",
                    r.steps / 1_000_000
                ),
                &|_, _| Some((base.clone(), r.steps)),
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env_of(task: &str) -> dvg_sim::env::Env {
        let text = spec_text(task).unwrap();
        let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new(task, text)).unwrap();
        train::task::Task::new(&spec, &dvg).unwrap().env
    }

    /// The baselines train on the evaluation's episode length (Delivery
    /// 200 steps, Herding 512: docs/design.md, the simulators),
    /// VDPPO on the simulator's; a length the settings give stands.
    #[test]
    fn baselines_train_on_episodes_as_long_as_the_evaluation() {
        let base = Config::default();
        let (delivery, herding) = (env_of("delivery"), env_of("herding"));
        for algo in [Algo::Ppo, Algo::PpoLstm, Algo::Lcrl] {
            assert_eq!(run_config(&base, algo, &delivery).train_horizon, Some(200));
            assert_eq!(run_config(&base, algo, &herding).train_horizon, Some(512));
            let set = Config {
                train_horizon: Some(300),
                ..base.clone()
            };
            assert_eq!(run_config(&set, algo, &herding).train_horizon, Some(300));
            assert_eq!(run_config(&base, algo, &herding).algo, algo);
        }
        assert_eq!(run_config(&base, Algo::Vdppo, &herding).train_horizon, None);
    }

    /// The sign test against binomial tails by hand: 0 against 5 is
    /// 2/32; 1 against 9 is 2 · 11/1024; an even split is 1; no
    /// discordant start is 1.
    #[test]
    fn sign_test_by_hand() {
        assert_eq!(sign_test_p(0, 5), 0.0625);
        assert_eq!(sign_test_p(9, 1), 22.0 / 1024.0);
        assert_eq!(sign_test_p(3, 3), 1.0);
        assert_eq!(sign_test_p(0, 0), 1.0);
        // 10 against 30 of 40: 2 · Σ_{k≤10} C(40, k) / 2^40, summed here
        // with exact integers.
        let c: Vec<u128> = (0..=10u128)
            .scan(1u128, |c, k| {
                let v = *c;
                *c = *c * (40 - k) / (k + 1);
                Some(v)
            })
            .collect();
        let exact = 2.0 * c.iter().sum::<u128>() as f64 / (1u128 << 40) as f64;
        assert!((sign_test_p(10, 30) - exact).abs() < 1e-15, "{exact}");
    }

    /// Pairing counts a start by both flights' outcomes (robustness > 0).
    #[test]
    fn pairing_counts_discordant_starts() {
        let f = [0.5, 0.5, -0.2, -0.1, 0.3, 0.0];
        let q = [0.4, -0.5, 0.2, -0.3, -0.1, 0.1];
        let v = paired(&f, &q);
        assert_eq!(v["float_only"], 2);
        assert_eq!(v["int8_only"], 2);
        assert_eq!(v["sign_test_p"], 1.0);
    }

    /// VDPPO's recorded runs keep their setup: the key of the last
    /// agents-3 VDPPO record of the budget settings (no setting of a later
    /// settings file, such as `entry_starts`, in its config) is the one
    /// those settings give now.
    #[test]
    fn vdppo_records_keep_their_setup() {
        let runs = load(&dvg_bench::results_path("tasks"));
        let last = runs
            .iter()
            .rev()
            .find(|v| {
                v["kind"] == "training"
                    && v["task"] == "agents3"
                    && v["algo"] == "vdppo"
                    && v["config"].get("entry_starts").is_none()
            })
            .expect("an agents-3 VDPPO record of the budget settings");
        let text = spec_text("agents3").unwrap();
        let env = env_of("agents3");
        let cfg_path = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/budget_20m.toml");
        let base = Config::from_toml(&std::fs::read_to_string(cfg_path).unwrap()).unwrap();
        let key = setup_key(
            &text,
            &env.version(),
            &run_config(&base, Algo::Vdppo, &env),
            Algo::Vdppo,
        );
        assert_eq!(last["setup"], key.as_str());
    }

    /// The shipped plan gives every task settings files that exist and
    /// read as training settings, VDPPO's different from the baselines'
    /// (a baseline cannot read VDPPO-only settings such as `node_input`).
    #[test]
    fn the_shipped_plan_gives_every_task_readable_settings() {
        let plan = plan_settings(&default_plan_file());
        assert_eq!(plan.len(), TASKS.len());
        for (task, s) in &plan {
            for file in [&s.vdppo, &s.baselines] {
                let text = std::fs::read_to_string(file).unwrap();
                Config::from_toml(&text).unwrap_or_else(|e| panic!("[{task}] {file}: {e}"));
            }
            assert_ne!(s.vdppo, s.baselines, "[{task}]");
            assert!(s.steps >= 1_000_000, "[{task}]");
        }
    }

    /// A job line names the run's settings relative to the repository
    /// (it runs from any checkout); TL-MPPI's has none (bench/configs/mppi.toml).
    #[test]
    fn job_lines_by_hand() {
        let run = |algo| Run {
            task: "agents3",
            algo,
            seed: 2,
            settings: dvg_bench::configs_dir().join("root_share_anneal_20m.toml"),
            steps: 20_000_000,
            spec: None,
            again: false,
        };
        assert_eq!(
            job(&run(Algo::Vdppo)),
            "cargo run --release -p dvg-bench --bin tasks -- --task agents3 --algo vdppo --seed 2 --steps 20000000 --config bench/configs/root_share_anneal_20m.toml"
        );
        assert_eq!(
            job(&run(Algo::Mppi)),
            "cargo run --release -p dvg-bench --bin tasks -- --task agents3 --algo mppi --seed 2"
        );
    }
}
