//! VDPPO against the baselines, fairly, in one harness: PPO on the
//! change of the spec's robustness and LCRL on the product with the
//! spec's Büchi automaton, each with the same environment-step budget per
//! case (20 M up to 16 DVG nodes, 100 M beyond), on breadth 1–5, depth
//! 2–8 and agents 2–4, three seeds each. Runs append to
//! bench/results/baselines.json; bench/results/baselines_<purpose>.png
//! (success against N, a line per method, the seeds' band, runs at the
//! plan's budgets) and the table (`--table`, Markdown, a row per case and
//! budget) are drawn from the recorded runs.
//!
//! `cargo run --release -p dvg-bench --bin baselines -- [--plan [--jobs]]
//!  [--report] [--again] | [--family F --n N
//!  --algo vdppo|ppo|ppo-lstm|lcrl|mppi --seed S] | --table | --merge FILE...`
//! (`--again`: train recorded runs anew after a change to the code, the
//! new record naming the one it takes the place of, `retrain_of`)
//!
//! Settings: VDPPO trains with the report plan's settings
//! ([`REPORT_PLAN_CONFIG`]: the budget settings with entry starts and
//! difficulty shares), the
//! baselines with bench/configs/baselines_20m.toml (the same budget
//! settings without VDPPO's own, and training episodes as long as the
//! evaluation's). VDPPO runs already in bench/results/
//! breadth_depth.json with the same setup, seed, budget and purpose count
//! here and are not run again. The reporting protocol is
//! breadth_depth's ([`dvg_bench::protocol`]): development seeds 0–999 for
//! tuning, `--report` seeds 1000–1002 on report initial conditions.

use std::io::Write as _;
use std::path::PathBuf;

use clap::{Parser, ValueEnum};

use dvg_bench::learning::{
    self, case_key, family_name, mppi_config, mppi_key, recorded, FamilyArg, PlanArgs, Run,
    MPPI_EPISODES,
};
use dvg_bench::protocol::Purpose;
use dvg_bench::records::{algo_name, algo_of, family_of, latest, load, REPORT_PLAN_CONFIG};
use dvg_train::{Algo, Config};
use dvgc::gen::{self, Family};
use serde_json::{json, Value};

/// The learners compared, in the table's order.
const METHODS: [Algo; 5] = [
    Algo::Vdppo,
    Algo::Ppo,
    Algo::PpoLstm,
    Algo::Lcrl,
    Algo::Mppi,
];

/// The cases of the comparison.
fn cases() -> Vec<(Family, usize)> {
    let breadth = (1..=5).map(|n| (Family::Breadth, n));
    let depth = [2, 4, 6, 8].map(|n| (Family::Depth, n));
    let agents = (2..=4).map(|n| (Family::Agents, n));
    breadth.chain(depth).chain(agents).collect()
}

/// Every run of a purpose: each case, method and seed, one seed over
/// everything first, small cases first.
fn plan(purpose: Purpose) -> Vec<Run> {
    let mut runs = Vec::new();
    for seed in purpose.plan_seeds() {
        for (family, n) in cases() {
            let steps = learning::budget(family, n);
            for algo in METHODS {
                runs.push(Run {
                    family,
                    n,
                    algo,
                    seed,
                    steps,
                    purpose,
                });
            }
        }
    }
    runs
}

/// The settings a method trains with (module doc).
fn config_file(algo: Algo) -> PathBuf {
    let name = match algo {
        Algo::Vdppo => REPORT_PLAN_CONFIG,
        Algo::Ppo | Algo::PpoLstm | Algo::Lcrl => "baselines_20m.toml",
        // Read by `learning::mppi_config`.
        Algo::Mppi => "mppi.toml",
    };
    dvg_bench::configs_dir().join(name)
}

/// A learner's training settings.
fn config(algo: Algo) -> Config {
    let path = config_file(algo);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        eprintln!("error: cannot read {}: {e}", path.display());
        std::process::exit(2)
    });
    Config::from_toml(&text).unwrap_or_else(|e| {
        eprintln!("error: {}: {e}", path.display());
        std::process::exit(2)
    })
}

/// The setup key a run of `algo` on a case has under the current
/// settings.
fn key_for(family: Family, n: usize, algo: Algo) -> Option<String> {
    let text = gen::spec_text(family, n).ok()?;
    Some(match algo {
        Algo::Mppi => mppi_key(&text, &mppi_config()),
        _ => case_key(&text, &config(algo), algo),
    })
}

fn key_of(r: &Run) -> String {
    key_for(r.family, r.n, r.algo).expect("generated specs exist for the plan's cases")
}

/// Both results files this harness reads: its own and breadth_depth's
/// (for VDPPO runs made there).
fn recorded_runs() -> Vec<Value> {
    let mut all = load(&dvg_bench::results_path("breadth_depth"));
    all.extend(load(&dvg_bench::results_path("baselines")));
    all
}

/// The recorded runs of the current settings, each with its latest
/// evaluation; a run recorded in both files counts once.
fn current(all: &[Value]) -> Vec<Value> {
    let mut out: Vec<Value> = Vec::new();
    for v in latest(all) {
        let (Some(family), Some(n), Some(algo)) = (
            family_of(&v),
            v["n"].as_u64(),
            v["algo"].as_str().and_then(algo_of),
        ) else {
            continue;
        };
        let Some(key) = key_for(family, n as usize, algo) else {
            continue;
        };
        if v["setup"] != key.as_str() {
            continue;
        }
        let same = |w: &Value| {
            ["family", "n", "algo", "seed", "purpose", "budget_env_steps"]
                .iter()
                .all(|k| w[k] == v[k])
        };
        if !out.iter().any(same) {
            out.push(v);
        }
    }
    out
}

/// VDPPO against PPO, PPO-LSTM, LCRL and TL-MPPI, the same budget per
/// case: one run, the plan, or the table.
#[derive(Parser)]
struct Args {
    #[command(flatten)]
    sweep: PlanArgs,
    /// Print the results table (Markdown) and redraw the picture; run
    /// nothing.
    #[arg(long, conflicts_with_all = ["plan", "merge"])]
    table: bool,
    #[arg(long, value_enum, default_value = "breadth")]
    family: FamilyArg,
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=8))]
    n: u64,
    #[arg(long, value_enum, default_value = "ppo")]
    algo: AlgoArg,
    /// Threads (default: every core).
    #[arg(long)]
    threads: Option<usize>,
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Environment steps (default: the case's budget by node count).
    #[arg(long)]
    steps: Option<u64>,
}

#[derive(Clone, Copy, ValueEnum)]
enum AlgoArg {
    Vdppo,
    Ppo,
    PpoLstm,
    Lcrl,
    Mppi,
}

fn single(args: &Args, purpose: Purpose) -> Run {
    let family = args.family.family();
    let n = args.n as usize;
    Run {
        family,
        n,
        algo: match args.algo {
            AlgoArg::Vdppo => Algo::Vdppo,
            AlgoArg::Ppo => Algo::Ppo,
            AlgoArg::Lcrl => Algo::Lcrl,
            AlgoArg::Mppi => Algo::Mppi,
            AlgoArg::PpoLstm => Algo::PpoLstm,
        },
        seed: args.seed,
        steps: args.steps.unwrap_or_else(|| learning::budget(family, n)),
        purpose,
    }
}

/// The command line that makes one run.
fn job(r: &Run) -> String {
    let mut line = format!(
        "cargo run --release -p dvg-bench --bin baselines -- --family {} --n {} --algo {} --seed {} --steps {}",
        family_name(r.family),
        r.n,
        algo_name(r.algo),
        r.seed,
        r.steps
    );
    if r.purpose == Purpose::Report {
        line.push_str(" --report");
    }
    line
}

fn header() -> Value {
    json!({
        "benchmark": "baselines",
        "what": "VDPPO vs PPO (robustness reward) vs LCRL (product with the spec's Büchi automaton), same env-step budget, success over 256 initial conditions (finite-trace robustness > 0)",
        "command": "cargo run --release -p dvg-bench --bin baselines -- --plan [--report]",
    })
}

fn main() {
    let args = Args::parse();
    let path = dvg_bench::results_path("baselines");
    if !args.sweep.merge.is_empty() {
        dvg_bench::records::merge_or_exit(&path, header(), &args.sweep.merge);
    }
    if args.table || !args.sweep.merge.is_empty() {
        let runs = current(&recorded_runs());
        print!("{}", table(&runs));
        plot(&runs);
        return;
    }
    let purpose = args.sweep.purpose();
    let runs = if args.sweep.plan {
        plan(purpose)
    } else {
        vec![single(&args, purpose)]
    };
    learning::check_seeds(&runs);
    for r in &runs {
        let key = key_of(r);
        let standing = recorded(&recorded_runs(), r, &key);
        if standing.is_some() && !args.sweep.again {
            if !args.sweep.jobs {
                eprintln!(
                    "skip {} {} {} seed {} (recorded)",
                    family_name(r.family),
                    r.n,
                    algo_name(r.algo),
                    r.seed
                );
            }
            continue;
        }
        if args.sweep.jobs {
            // A reader that went away (`| head`) ends the list quietly.
            if writeln!(std::io::stdout(), "{}", job(r)).is_err() {
                return;
            }
            continue;
        }
        let threads = args
            .threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(2, |t| t.get()));
        let keep = |mut record: serde_json::Value| {
            if let Some(of) = standing {
                record["retrain_of"] = json!(of);
            }
            dvg_bench::records::append("baselines", header(), record);
        };
        match r.algo {
            Algo::Mppi => keep(learning::plan_run(
                r,
                &mppi_config(),
                MPPI_EPISODES,
                threads,
            )),
            _ => learning::train_run(
                r,
                &Config {
                    threads,
                    ..config(r.algo)
                },
                keep,
            ),
        }
        plot(&current(&recorded_runs()));
    }
}

/// The results table: per case, each method's success (mean over the
/// seeds, lowest–highest, seeds), one table per purpose.
fn table(runs: &[Value]) -> String {
    let mut out = String::new();
    for purpose in [Purpose::Development, Purpose::Report] {
        let of_purpose: Vec<&Value> = runs
            .iter()
            .filter(|v| Purpose::of_record(v) == purpose)
            .collect();
        if of_purpose.is_empty() {
            continue;
        }
        out.push_str(&format!(
            "\n{} runs: success over 256 initial conditions (TL-MPPI: the first {MPPI_EPISODES} of them), mean over seeds (lowest–highest, seeds)\n\n",
            purpose.name()
        ));
        out.push_str("| spec | nodes | budget |");
        for a in METHODS {
            out.push_str(&format!(" {} |", label(a)));
        }
        out.push_str("\n| --- | --- | --- |");
        out.push_str(&" --- |".repeat(METHODS.len()));
        out.push('\n');
        // A row per case and budget: only runs of one budget compare.
        let mut rows: Vec<(Family, usize, u64)> = Vec::new();
        for (family, n) in cases() {
            let mut budgets: Vec<u64> = of_purpose
                .iter()
                .filter(|v| v["family"] == family_name(family) && v["n"] == n)
                .filter_map(|v| v["budget_env_steps"].as_u64())
                .collect();
            budgets.sort_unstable();
            budgets.dedup();
            rows.extend(budgets.into_iter().map(|b| (family, n, b)));
        }
        for (family, n, budget) in rows {
            let name = family_name(family);
            let here: Vec<&&Value> = of_purpose
                .iter()
                .filter(|v| v["family"] == name && v["n"] == n && v["budget_env_steps"] == budget)
                .collect();
            let nodes = here.first().map_or(Value::Null, |v| v["nodes"].clone());
            out.push_str(&format!(
                "| {name} {n} | {nodes} | {} M |",
                budget / 1_000_000
            ));
            for a in METHODS {
                let s: Vec<f64> = here
                    .iter()
                    .filter(|v| v["algo"] == algo_name(a))
                    .filter_map(|v| v["success_rate"].as_f64())
                    .collect();
                out.push_str(&format!(" {} |", cell(&s)));
            }
            out.push('\n');
        }
    }
    out
}

/// A method's name in the table.
fn label(a: Algo) -> &'static str {
    match a {
        Algo::Vdppo => "VDPPO",
        Algo::Ppo => "PPO",
        Algo::PpoLstm => "PPO-LSTM",
        Algo::Lcrl => "LCRL",
        Algo::Mppi => "TL-MPPI",
    }
}

/// A table cell: mean %, range and count of the seeds' success rates.
fn cell(s: &[f64]) -> String {
    match s {
        [] => "—".into(),
        [one] => format!("{:.1} % (1 seed)", 100.0 * one),
        _ => {
            let lo = s.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = s.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            format!(
                "{:.1} % ({:.1}–{:.1}, {} seeds)",
                100.0 * s.iter().sum::<f64>() / s.len() as f64,
                100.0 * lo,
                100.0 * hi,
                s.len()
            )
        }
    }
}

/// bench/results/baselines_<purpose>.png from the current runs at the
/// plan's budgets.
fn plot(runs: &[Value]) {
    for purpose in [Purpose::Development, Purpose::Report] {
        let typed: Result<Vec<dvg_train::plot::AblationRun>, _> = runs
            .iter()
            .filter(|v| Purpose::of_record(v) == purpose && at_plan_budget(v))
            .map(|r| serde_json::from_value(r.clone()))
            .collect();
        let out: PathBuf =
            dvg_bench::results_path(&format!("baselines_{}", purpose.name())).with_extension("png");
        match typed {
            Ok(typed) if !typed.is_empty() => match dvg_train::plot::ablation(&out, &typed) {
                Ok(()) => eprintln!("wrote {}", out.display()),
                Err(e) => eprintln!("plot: {e}"),
            },
            Ok(_) => {}
            Err(e) => eprintln!("plot: a recorded run lacks a field of the figure: {e}"),
        }
    }
}

/// Whether a record ran the plan's budget for its case.
fn at_plan_budget(v: &Value) -> bool {
    let (Some(family), Some(n)) = (family_of(v), v["n"].as_u64()) else {
        return false;
    };
    v["budget_env_steps"].as_u64() == Some(learning::budget(family, n as usize))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every job line parses back into its run; every method of a case
    /// has the same budget; the baselines' settings differ from VDPPO's
    /// only where the module doc says.
    #[test]
    fn jobs_parse_back_and_budgets_are_shared() {
        for purpose in [Purpose::Development, Purpose::Report] {
            let runs = plan(purpose);
            assert_eq!(runs.len(), cases().len() * METHODS.len() * 3);
            for r in &runs {
                let line = job(r);
                let argv = line.split_once(" -- ").unwrap().1;
                let args =
                    Args::try_parse_from(std::iter::once("baselines").chain(argv.split(' ')))
                        .unwrap();
                let p = args.sweep.purpose();
                assert_eq!(&single(&args, p), r, "{line}");
            }
            for c in runs.chunks(METHODS.len()) {
                assert!(c.iter().all(|r| r.steps == c[0].steps && r.n == c[0].n));
            }
        }
        let (v, b) = (config(Algo::Vdppo), config(Algo::Ppo));
        let eval_horizon = dvg_sim::double_int::EVAL_HORIZON;
        assert_eq!(b.train_horizon, Some(eval_horizon));
        assert_eq!(v.train_horizon, None);
        assert_eq!(v.entry_starts, Some(0.2));
        assert_eq!(v.difficulty_shares, Some(0.5));
        let same = Config {
            node_input: v.node_input,
            dependency_shares: v.dependency_shares,
            entry_starts: v.entry_starts,
            difficulty_shares: v.difficulty_shares,
            train_horizon: None,
            ..b
        };
        assert_eq!(same, v);
    }

    /// The table's cells: mean, range and seed count, from hand values.
    #[test]
    fn table_cells_state_mean_range_and_seeds() {
        assert_eq!(cell(&[]), "—");
        assert_eq!(cell(&[0.5]), "50.0 % (1 seed)");
        assert_eq!(cell(&[0.9, 0.6, 0.75]), "75.0 % (60.0–90.0, 3 seeds)");
    }
}
