//! VDPPO against the PPO baseline on the paper's ablation specs: breadth
//! N (N goals in any order) and depth N (a chain of N goals) on the
//! double integrator, each run with a stated budget of environment steps.
//! Runs append to bench/results/breadth_depth.json (so a sweep can be
//! spread over sessions and hosts) and the plot
//! bench/results/breadth_depth.png is redrawn from the recorded runs.
//!
//! `cargo run --release -p dvg-bench --bin breadth_depth -- [--plan [--jobs]]
//!  [--report] | [--family breadth|depth --n N --algo vdppo|ppo --seed S]
//!  [--steps S] [--config FILE.toml] [--again] | --reeval | --merge FILE...`
//!
//! The reporting protocol ([`dvg_bench::protocol`], docs/train.md):
//! development runs (seeds 0–999, the development initial conditions) are
//! for tuning; `--report` runs (seeds 1000–1002, report initial
//! conditions no development run sees) give the quoted numbers. Every
//! record carries its purpose, code revision and setup, and its stability
//! figures (the final checkpoint's success, the median of the last five
//! validations). `--report` without `--config` trains with the report
//! plan's frozen settings ([`REPORT_PLAN_CONFIG`]), so a report run
//! cannot be made with other settings by leaving the flag out; the
//! budget config's own report runs need `--config
//! bench/configs/budget_20m.toml`.
//!
//! `--plan` runs the scaling plan (breadth 3–6, depth 4–128, VDPPO, the
//! purpose's three seeds, 20 M steps up to 16 nodes and 100 M beyond),
//! skipping runs already recorded with the same budget and setup (spec
//! text and settings, see [`case_key`]); stop it any time. `--plan --jobs`
//! prints those runs as one command line each instead, for GNU parallel or
//! a Slurm array; `--merge` adds the records other hosts wrote. The
//! setup key does not see the training code, so after a change to it
//! `--again` trains recorded runs anew: the new record names the one it
//! takes the place of (`retrain_of`) and both stay in the file.
//!
//! `--reeval` evaluates the saved checkpoint of every current run again
//! with the current code (after a change to the executive) and appends
//! the result as a new record naming the run (`reeval_of`); the run's
//! own record stays as it was.

use std::path::PathBuf;

use clap::Parser;

use dvg_bench::learning::{
    self, case_key, family_name as name, recorded, FamilyArg, PlanArgs, Run,
};
use dvg_bench::protocol::Purpose;
use dvg_bench::records::{
    algo_name, algo_of, checkpoint_dir, family_of, latest, load, picture_suffix, standing_id,
    RunArgs, REPORT_PLAN_CONFIG,
};
use dvg_train::{self as train, Algo, Config};
use dvgc::gen::{self, Family};
use serde_json::{json, Value};

/// The scaling plan of a purpose: breadth 3–6 and depth 4–128, VDPPO,
/// three seeds each, the budget by node count
/// ([`protocol::budget_for`]). One seed everywhere first, smallest cases
/// first, so a plan stopped early has the broadest picture.
fn plan(purpose: Purpose) -> Vec<Run> {
    let cases: Vec<(Family, usize)> = [3, 4, 5, 6]
        .map(|n| (Family::Breadth, n))
        .into_iter()
        .chain([4, 8, 16, 32, 64, 128].map(|n| (Family::Depth, n)))
        .collect();
    let mut runs = Vec::new();
    for seed in purpose.plan_seeds() {
        for &(family, n) in &cases {
            runs.push(Run {
                family,
                n,
                algo: Algo::Vdppo,
                seed,
                steps: learning::budget(family, n),
                purpose,
            });
        }
    }
    runs
}

/// The command line that makes one run, for a job list.
fn job(r: &Run, config: Option<&std::path::Path>) -> String {
    let mut line = format!(
        "cargo run --release -p dvg-bench --bin breadth_depth -- --family {} --n {} --algo {} --seed {} --steps {}",
        name(r.family),
        r.n,
        algo_name(r.algo),
        r.seed,
        r.steps
    );
    if r.purpose == Purpose::Report {
        line.push_str(" --report");
    }
    if let Some(c) = config {
        line.push_str(&format!(" --config {}", c.display()));
    }
    line
}

/// The setup key of a recorded run's case under the current settings.
fn current_key(v: &Value, base: &Config) -> Option<String> {
    let family = family_of(v)?;
    let text = gen::spec_text(family, v["n"].as_u64()? as usize).ok()?;
    let algo = algo_of(v["algo"].as_str()?)?;
    Some(case_key(&text, base, algo))
}

/// The recorded runs of the current setup, each with its latest
/// evaluation.
fn current(runs: &[Value], base: &Config) -> Vec<Value> {
    latest(runs)
        .into_iter()
        .filter(|v| current_key(v, base).is_some_and(|k| v["setup"] == k.as_str()))
        .collect()
}

/// VDPPO against PPO on breadth N / depth N, one run or the whole plan.
#[derive(Parser)]
struct Args {
    #[command(flatten)]
    sweep: PlanArgs,
    /// Evaluate every current run's saved checkpoint again; the results
    /// are appended as new records.
    #[arg(long, conflicts_with_all = ["plan", "merge"])]
    reeval: bool,
    /// Redraw the pictures from the recorded runs, and run nothing.
    #[arg(long, conflicts_with_all = ["plan", "reeval"])]
    plot: bool,
    /// The spec family of a single run.
    #[arg(long, value_enum, default_value = "breadth")]
    family: FamilyArg,
    /// The number of goals of a single run.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=128))]
    n: u64,
    #[command(flatten)]
    run: RunArgs,
}

fn main() {
    let mut args = Args::parse();
    // What job lines carry: the settings file as the command line named
    // it, or the report plan's by the path it has from the repository
    // root (where the job lines run), not this checkout's absolute path.
    let job_config = report_default_config(&mut args);
    let base = args.run.base_config();
    let settings = args.run.config_name();
    let path = dvg_bench::results_path("breadth_depth");
    if !args.sweep.merge.is_empty() {
        dvg_bench::records::merge_or_exit(&path, header(), &args.sweep.merge);
        plot(&current(&load(&path), &base), &settings);
        return;
    }
    if args.reeval {
        reeval(&path, &base, &settings);
        return;
    }
    if args.plot {
        plot(&current(&load(&path), &base), &settings);
        return;
    }
    let purpose = args.sweep.purpose();
    let runs = if args.sweep.plan {
        plan(purpose)
    } else {
        vec![single(&args, purpose)]
    };
    learning::check_seeds(&runs);
    if args.sweep.jobs {
        let recorded_now = load(&path);
        for r in &runs {
            let text = gen::spec_text(r.family, r.n).expect("spec");
            if recorded(&recorded_now, r, &case_key(&text, &base, r.algo)).is_none() {
                println!("{}", job(r, job_config.as_deref()));
            }
        }
        return;
    }
    for r in runs {
        train_and_record(&r, &base, &settings, &path, args.sweep.again);
    }
    plot(&current(&load(&path), &base), &settings);
}

/// With `--report` and no `--config`, points the run's settings at the
/// report plan's ([`REPORT_PLAN_CONFIG`]) and says so; returns the
/// settings path job lines name.
fn report_default_config(args: &mut Args) -> Option<PathBuf> {
    if !(args.sweep.report && args.run.config.is_none()) {
        return args.run.config.clone();
    }
    let configs = dvg_bench::configs_dir();
    args.run.config = Some(configs.join(REPORT_PLAN_CONFIG));
    eprintln!("--report: the report plan's settings, bench/configs/{REPORT_PLAN_CONFIG} (--config names others)");
    Some(PathBuf::from("bench/configs").join(REPORT_PLAN_CONFIG))
}

/// The single run the command line names.
fn single(args: &Args, purpose: Purpose) -> Run {
    Run {
        family: args.family.family(),
        n: args.n as usize,
        algo: args.run.algo(),
        seed: args.run.seed,
        steps: args.run.steps,
        purpose,
    }
}

/// Trains one run unless it is recorded (or `again`) and appends its
/// record.
fn train_and_record(r: &Run, base: &Config, settings: &str, path: &std::path::Path, again: bool) {
    let text = gen::spec_text(r.family, r.n).expect("spec");
    let key = case_key(&text, base, r.algo);
    let standing = recorded(&load(path), r, &key);
    if standing.is_some() && !again {
        eprintln!(
            "skip {} {} {} seed {} (recorded)",
            name(r.family),
            r.n,
            algo_name(r.algo),
            r.seed
        );
        return;
    }
    learning::train_run(r, base, |mut record| {
        if let Some(of) = standing {
            record["retrain_of"] = json!(of);
        }
        dvg_bench::records::append("breadth_depth", header(), record);
    });
    plot(&current(&load(path), base), settings);
}

/// Evaluates every current run's kept checkpoint again and appends each
/// result as a record of its own (`reeval_of` names the run's record).
fn reeval(path: &std::path::Path, base: &Config, settings: &str) {
    let all = load(path);
    for v in current(&all, base) {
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
        let Some(fam) = family_of(&v) else {
            continue;
        };
        let spec_text = gen::spec_text(fam, n as usize).expect("spec");
        let source = dvgc::Source::new(format!("{family} {n}"), spec_text);
        let (spec, dvg) = dvgc::spec_to_dvg(&source).expect("spec compiles");
        let ck = train::Checkpoint::from_json(&text, &spec, &dvg).expect("checkpoint fits");
        let threads = std::thread::available_parallelism().map_or(2, |t| t.get());
        let eval_seed = Purpose::of_record(&v).eval_seed();
        let report =
            train::eval::evaluate(&spec, &dvg, &ck, 256, eval_seed, threads).expect("evaluation");
        eprintln!(
            "{family} {n} {algo} seed {seed}: success {:.1} % (was {:.1} %)",
            100.0 * report.success_rate,
            100.0 * v["success_rate"].as_f64().unwrap_or(f64::NAN)
        );
        // The run this evaluates: the original training record, also when
        // `v` is itself an earlier re-evaluation.
        let of = standing_id(&v);
        let mut again = v.clone();
        again["reeval_of"] = json!(of);
        again["success_rate"] = json!(report.success_rate);
        again["mean_robustness"] = json!(report.mean_robustness);
        again["conjuncts"] = json!(report.conjuncts);
        again["eval_seed"] = json!(eval_seed);
        again["revision"] = json!(dvg_bench::revision());
        // The stability figures came from training and the final
        // checkpoint, which a re-evaluation does not see again.
        if let Some(m) = again.as_object_mut() {
            m.remove("final_success_rate");
            m.remove("stable");
        }
        dvg_bench::records::append("breadth_depth", header(), again);
    }
    plot(&current(&load(path), base), settings);
}

/// The results file's header.
fn header() -> Value {
    json!({
        "benchmark": "breadth_depth",
        "what": "VDPPO vs PPO (robustness reward), same env-step budget, success over 256 initial conditions (finite-trace robustness > 0)",
        "command": "cargo run --release -p dvg-bench --bin breadth_depth -- --plan [--report]",
    })
}

/// The learning curves of the current setup's VDPPO runs (trained with
/// the settings file `settings`): one picture per family and purpose,
/// `bench/results/breadth_depth_<purpose>_<family>.png`.
fn plot_curves(runs: &[Value], settings: &str) {
    for purpose in [Purpose::Development, Purpose::Report] {
        for family in ["breadth", "depth"] {
            let curves: Vec<dvg_train::plot::CurveRun> = runs
                .iter()
                .filter(|v| {
                    v["family"] == family
                        && v["algo"] == "vdppo"
                        && Purpose::of_record(v) == purpose
                })
                .filter_map(|v| {
                    let validation = v["validation"]
                        .as_array()?
                        .iter()
                        .filter_map(|p| Some((p[0].as_u64()?, p[1].as_f64()?)))
                        .collect();
                    Some(dvg_train::plot::CurveRun {
                        n: v["n"].as_u64()? as usize,
                        seed: v["seed"].as_u64()?,
                        validation,
                        kept: v["success_rate"].as_f64()?,
                    })
                })
                .collect();
            if curves.is_empty() {
                continue;
            }
            let out = dvg_bench::results_path(&format!(
                "breadth_depth_{}_{family}{}",
                purpose.name(),
                picture_suffix(settings)
            ))
            .with_extension("png");
            let title = format!(
                "VDPPO, {family} N, {} runs, {settings}: validated success while training (dot: kept checkpoint's evaluation)",
                purpose.name()
            );
            match dvg_train::plot::learning_curves(&out, &title, &curves) {
                Ok(()) => eprintln!("wrote {}", out.display()),
                Err(e) => eprintln!("plot: {e}"),
            }
        }
    }
}

fn plot(runs: &[Value], settings: &str) {
    plot_curves(runs, settings);
    let out = dvg_bench::results_path(&format!("breadth_depth{}", picture_suffix(settings)))
        .with_extension("png");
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

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(argv: &[&str]) -> Args {
        Args::try_parse_from(std::iter::once("breadth_depth").chain(argv.iter().copied())).unwrap()
    }

    /// `--report` alone trains with the report plan's settings file, by
    /// its name as bench/configs holds it, and its job lines carry it; a
    /// named `--config` stands, and development runs keep the budget
    /// config.
    #[test]
    fn report_runs_default_to_the_report_plans_settings() {
        let mut report = parse(&["--plan", "--report"]);
        let jobs = report_default_config(&mut report);
        assert_eq!(
            jobs,
            Some(PathBuf::from("bench/configs/difficulty_20m.toml"))
        );
        assert_eq!(report.run.config_name(), "difficulty_20m.toml");
        assert_eq!(report.run.base_config().difficulty_shares, Some(0.5));
        let line = job(&plan(Purpose::Report)[0], jobs.as_deref());
        assert!(
            line.ends_with(" --report --config bench/configs/difficulty_20m.toml"),
            "{line}"
        );

        let mut named = parse(&["--report", "--config", "bench/configs/budget_20m.toml"]);
        let jobs = report_default_config(&mut named);
        assert_eq!(jobs, Some(PathBuf::from("bench/configs/budget_20m.toml")));
        assert_eq!(named.run.config, jobs);

        let mut development = parse(&["--plan"]);
        assert_eq!(report_default_config(&mut development), None);
        assert_eq!(development.run.config_name(), "budget_20m.toml");
    }

    /// Every job line is a command this binary parses back into the run
    /// it stands for.
    #[test]
    fn job_lines_parse_back_into_their_runs() {
        for purpose in [Purpose::Development, Purpose::Report] {
            let runs = plan(purpose);
            assert_eq!(runs.len(), 30);
            for r in runs {
                let line = job(
                    &r,
                    Some(std::path::Path::new("bench/configs/budget_20m.toml")),
                );
                let argv = line.split_once(" -- ").unwrap().1;
                let args =
                    Args::try_parse_from(std::iter::once("breadth_depth").chain(argv.split(' ')))
                        .unwrap();
                let purpose = args.sweep.purpose();
                assert_eq!(single(&args, purpose), r, "{line}");
                assert!(r.purpose.check_seed(r.seed).is_ok());
            }
        }
    }

    #[test]
    fn plans_state_their_budgets_by_node_count() {
        let runs = plan(Purpose::Report);
        let budget = |f: Family, n: usize| {
            runs.iter()
                .find(|r| r.family == f && r.n == n)
                .unwrap()
                .steps
        };
        // Breadth 4 has 16 nodes, breadth 5 32; depth 8 has 9, depth 16 17.
        assert_eq!(budget(Family::Breadth, 4), 20_000_000);
        assert_eq!(budget(Family::Breadth, 5), 100_000_000);
        assert_eq!(budget(Family::Depth, 8), 20_000_000);
        assert_eq!(budget(Family::Depth, 16), 100_000_000);
    }
}
