//! The runtime safety filter on trained policies: every VDPPO run of
//! `bench/breadth_depth` (its latest record) whose kept checkpoint is on
//! disk, its int8 blob flown through `dvg_runtime::Runtime` on the run's
//! own final-evaluation initial conditions (the report set for report
//! runs, docs/train.md "Reporting protocol"), without the filter and with
//! it. With `--tasks`, every VDPPO run of `bench/tasks` instead (the
//! latest record of each checkpoint kept on disk), on the tasks'
//! evaluation starts. Appends one record per run and margin to
//! bench/results/safety_filter.json; the margin is a deployment setting,
//! chosen on development runs (the team tasks have no report runs: their
//! records are development numbers). With `--tasks --guard-spec FILE`,
//! the guard is not the run's own Avoid node but a run of bench/tasks
//! trained on FILE alone (a task's safety obligations), each such kept
//! checkpoint over every other run of the same task, in float
//! (`eval::evaluate_guarded`; the blob carries one set of networks).
//!
//! `cargo run --release -p dvg-bench --bin safety_filter -- [--margin M]
//!  [--release R] [--purpose report|development | --tasks [--guard-spec FILE]]`

use clap::{Parser, ValueEnum};
use serde_json::{json, Value};

use dvg_bench::protocol::Purpose;
use dvg_bench::records::{checkpoint_dir, family_of, latest, load, record_id};
use dvg_bench::team_tasks;
use dvg_train as train;
use dvgc::gen;

#[derive(Parser)]
struct Args {
    /// The filter engages while the Avoid node's critic is below this.
    #[arg(long, default_value_t = 0.2, allow_negative_numbers = true)]
    margin: f32,
    /// ... and lets go once it is back at this (default: margin + 0.05).
    #[arg(long, allow_negative_numbers = true)]
    release: Option<f32>,
    /// Which runs.
    #[arg(long, value_enum, default_value = "report")]
    purpose: PurposeArg,
    /// bench/tasks' VDPPO runs instead of bench/breadth_depth's.
    #[arg(long, conflicts_with = "purpose")]
    tasks: bool,
    /// With --tasks: guard each run by the runs trained on this spec
    /// alone (e.g. bench/specs/delivery_safety.tl), in float.
    #[arg(long, requires = "tasks")]
    guard_spec: Option<std::path::PathBuf>,
}

#[derive(Clone, Copy, ValueEnum)]
enum PurposeArg {
    Report,
    Development,
}

fn main() {
    let args = Args::parse();
    let purpose = match args.purpose {
        PurposeArg::Report => Purpose::Report,
        PurposeArg::Development => Purpose::Development,
    };
    let release = args.release.unwrap_or(args.margin + 0.05);
    let threads = std::thread::available_parallelism().map_or(2, |t| t.get());
    if args.tasks {
        let kept = team_tasks_kept();
        match &args.guard_spec {
            Some(g) => team_tasks_guarded(&kept, g, (args.margin, release), threads),
            None => team_tasks_filtered(&kept, args.margin, release, threads),
        }
        return;
    }
    let runs = latest(&load(&dvg_bench::results_path("breadth_depth")));
    let mut measured = 0;
    for v in runs
        .iter()
        .filter(|v| v["algo"] == "vdppo" && Purpose::of_record(v) == purpose)
    {
        let (Some(family), Some(n), Some(seed), Some(setup)) = (
            v["family"].as_str(),
            v["n"].as_u64(),
            v["seed"].as_u64(),
            v["setup"].as_str(),
        ) else {
            continue;
        };
        let Some(fam) = family_of(v) else {
            continue;
        };
        let ck_path =
            checkpoint_dir(setup, family, n as usize, "vdppo", seed).join("checkpoint.json");
        let Ok(ck_text) = std::fs::read_to_string(&ck_path) else {
            continue;
        };
        let text = gen::spec_text(fam, n as usize).expect("spec");
        let source = dvgc::Source::new(format!("{family} {n}"), text);
        let (spec, dvg) = dvgc::spec_to_dvg(&source).expect("spec compiles");
        let ck = train::Checkpoint::from_json(&ck_text, &spec, &dvg).expect("checkpoint fits");
        let eval_seed = purpose.eval_seed();
        let filter = (args.margin, release);
        let (without, with) = match without_and_with(&spec, &dvg, &ck, filter, eval_seed, threads) {
            Ok(pair) => pair,
            Err(e) => {
                eprintln!("{family} {n} seed {seed}: {e}");
                continue;
            }
        };
        let case = json!({
            "family": family,
            "n": n,
            "seed": seed,
            "purpose": purpose.name(),
        });
        let name = format!("{family} {n} seed {seed}");
        record(
            &name,
            case,
            v,
            (args.margin, release),
            eval_seed,
            &without,
            &with,
        );
        measured += 1;
    }
    eprintln!("{measured} runs measured");
}

/// The blob of checkpoint `ck` flown without and with the filter on 256
/// starts of `eval_seed`: (without, with).
fn without_and_with(
    spec: &dvgc::spec::Spec,
    dvg: &dvgc::dvg::Dvg,
    ck: &train::Checkpoint,
    filter: (f32, f32),
    eval_seed: u64,
    threads: usize,
) -> Result<(train::eval::EvalReport, train::eval::EvalReport), String> {
    let plain = train::eval::int8_blob(spec, dvg, ck).map_err(|e| e.to_string())?;
    let filtered = dvgc::blob::with_safety_filter(&plain, dvg, None, filter.0, filter.1)
        .map_err(|e| e.to_string())?;
    let fly = |blob: &[u8]| {
        train::eval::evaluate_blob(spec, dvg, ck, blob, 256, eval_seed, threads)
            .map_err(|e| e.to_string())
    };
    Ok((fly(&plain)?, fly(&filtered)?))
}

/// A bench/tasks VDPPO run whose checkpoint is on disk: its record, run
/// name, spec and checkpoint.
struct Kept {
    record: Value,
    name: String,
    spec: dvgc::spec::Spec,
    dvg: dvgc::dvg::Dvg,
    ck: train::Checkpoint,
}

/// bench/tasks' VDPPO runs with a kept checkpoint, each checkpoint by the
/// last record that wrote it (a later run of the same setup and name
/// overwrites it).
fn team_tasks_kept() -> Vec<Kept> {
    let records = load(&dvg_bench::results_path("tasks"));
    let training: Vec<&Value> = records
        .iter()
        .filter(|v| v["kind"] == "training" && v["algo"] == "vdppo")
        .collect();
    // Where a record's checkpoint is kept: its setup and run name.
    let place = |v: &Value| {
        let task = v["task"].as_str()?;
        let spec_file = v["spec_file"].as_str().map(std::path::Path::new);
        let name = team_tasks::run_name(task, spec_file, "vdppo", v["seed"].as_u64()?);
        Some((v["setup"].as_str()?.to_owned(), name))
    };
    let mut kept = Vec::new();
    for (k, v) in training.iter().enumerate() {
        let (Some((setup, name)), Some(task)) = (place(v), v["task"].as_str()) else {
            continue;
        };
        let overwritten = training[k + 1..].iter().any(|w| {
            place(w)
                .as_ref()
                .is_some_and(|(s, n)| *s == setup && *n == name)
        });
        if overwritten {
            continue;
        }
        let ck_path = team_tasks::checkpoint_dir(&setup, &name).join("checkpoint.json");
        let Ok(ck_text) = std::fs::read_to_string(&ck_path) else {
            continue;
        };
        let text = match v["spec_text"].as_str() {
            Some(t) => t.to_owned(),
            None => match team_tasks::spec_text(task) {
                Ok(t) => t,
                Err(e) => {
                    eprintln!("{name}: {e}");
                    continue;
                }
            },
        };
        // A record without its spec's text names the shipped spec, which
        // may have changed since: such a checkpoint no longer fits.
        let loaded = dvgc::spec_to_dvg(&dvgc::Source::new(format!("{task}.tl"), text))
            .map_err(|e| e.render())
            .and_then(|(spec, dvg)| {
                let ck = train::Checkpoint::from_json(&ck_text, &spec, &dvg)
                    .map_err(|e| e.to_string())?;
                Ok((spec, dvg, ck))
            });
        let (spec, dvg, ck) = match loaded {
            Ok(l) => l,
            Err(e) => {
                eprintln!("{name} (`{}`): skipped: {e}", ck_path.display());
                continue;
            }
        };
        kept.push(Kept {
            record: (*v).clone(),
            name,
            spec,
            dvg,
            ck,
        });
    }
    kept
}

/// `--tasks`: each kept run's blob without and with its own Avoid node's
/// filter.
fn team_tasks_filtered(kept: &[Kept], margin: f32, release: f32, threads: usize) {
    let mut measured = 0;
    for r in kept {
        let eval_seed = train::eval::EVAL_SEED;
        let (without, with) = match without_and_with(
            &r.spec,
            &r.dvg,
            &r.ck,
            (margin, release),
            eval_seed,
            threads,
        ) {
            Ok(pair) => pair,
            Err(e) => {
                eprintln!("{}: {e}", r.name);
                continue;
            }
        };
        let case = json!({
            "task": r.record["task"],
            "seed": r.record["seed"],
            "purpose": "development",
        });
        record(
            &r.name,
            case,
            &r.record,
            (margin, release),
            eval_seed,
            &without,
            &with,
        );
        measured += 1;
    }
    eprintln!("{measured} runs measured");
}

/// `--tasks --guard-spec FILE`: every kept run trained on FILE guarding
/// every other kept run of the same task, in float.
fn team_tasks_guarded(
    kept: &[Kept],
    guard_spec: &std::path::Path,
    filter: (f32, f32),
    threads: usize,
) {
    let is_guard = |r: &Kept| {
        r.record["spec_file"]
            .as_str()
            .is_some_and(|f| std::path::Path::new(f) == guard_spec)
    };
    let guards: Vec<&Kept> = kept.iter().filter(|r| is_guard(r)).collect();
    if guards.is_empty() {
        eprintln!(
            "no kept bench/tasks run was trained on `{}`: train one first (`tasks --task T --spec {}`)",
            guard_spec.display(),
            guard_spec.display()
        );
        return;
    }
    let eval_seed = train::eval::EVAL_SEED;
    let mut measured = 0;
    for r in kept.iter().filter(|r| !is_guard(r)) {
        for g in &guards {
            // The same simulator (any version: each flies on this
            // revision's), so the guard reads the policy's state.
            if g.record["task"] != r.record["task"] {
                continue;
            }
            let Some(node) = g.dvg.guard.map(|n| n.index()) else {
                eprintln!("{}: its spec has no guard node", g.name);
                continue;
            };
            let guard = train::eval::Guard {
                ck: &g.ck,
                node,
                engage_below: filter.0,
                release_at: filter.1,
            };
            let flights = train::eval::evaluate(&r.spec, &r.dvg, &r.ck, 256, eval_seed, threads)
                .and_then(|without| {
                    let with = train::eval::evaluate_guarded(
                        &r.spec, &r.dvg, &r.ck, &guard, 256, eval_seed, threads,
                    )?;
                    Ok((without, with))
                });
            let (without, with) = match flights {
                Ok(pair) => pair,
                Err(e) => {
                    eprintln!("{} guarded by {}: {e}", r.name, g.name);
                    continue;
                }
            };
            let case = json!({
                "task": r.record["task"],
                "seed": r.record["seed"],
                "purpose": "development",
                "float": true,
                "guard_run": record_id(&g.record),
                "guard_spec": guard_spec.display().to_string(),
                "guard_seed": g.record["seed"],
                "guard_success_rate": g.record["success_rate"],
            });
            let name = format!("{} guarded by {}", r.name, g.name);
            record(&name, case, &r.record, filter, eval_seed, &without, &with);
            measured += 1;
        }
    }
    eprintln!("{measured} guarded flights measured");
}

/// Says what the filter did to run `v` (a results record) and appends
/// the measurement: `case` (which run, by its family and size or its
/// task) with the settings and both flights' outcomes.
fn record(
    name: &str,
    case: Value,
    v: &Value,
    (margin, release): (f32, f32),
    eval_seed: u64,
    without: &train::eval::EvalReport,
    with: &train::eval::EvalReport,
) {
    eprintln!(
        "{name}: {:.1} % success, {} crashes without; {:.1} %, {} with (acted on {:.2} % of steps)",
        100.0 * without.success_rate,
        without.terminated,
        100.0 * with.success_rate,
        with.terminated,
        100.0 * with.filter_share.unwrap_or(0.0)
    );
    let mut entry = case;
    let common = json!({
        "run": record_id(v),
        "margin": margin,
        "release": release,
        "episodes": 256,
        "eval_seed": eval_seed,
        "without": { "success_rate": without.success_rate, "crashes": without.terminated },
        "with": {
            "success_rate": with.success_rate,
            "crashes": with.terminated,
            "filter_share": with.filter_share,
        },
        "revision": dvg_bench::revision(),
    });
    if let (Some(e), Value::Object(c)) = (entry.as_object_mut(), common) {
        e.extend(c);
    }
    dvg_bench::records::append("safety_filter", header(), entry);
}

fn header() -> Value {
    json!({
        "benchmark": "safety_filter",
        "what": "int8 blobs of bench/breadth_depth's (or, with `task`, bench/tasks') kept VDPPO checkpoints through the runtime, without and with the runtime safety filter, on each run's final-evaluation initial conditions (256 starts); records with `guard_run` fly the float networks under a guard trained on `guard_spec` alone instead",
        "command": "cargo run --release -p dvg-bench --bin safety_filter -- --margin 0.2",
    })
}
