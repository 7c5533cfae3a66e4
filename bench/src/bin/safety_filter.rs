//! The runtime safety filter on trained policies: every VDPPO run of
//! `bench/breadth_depth` (its latest record) whose kept checkpoint is on
//! disk, its int8 blob flown through `dvg_runtime::Runtime` on the run's
//! own final-evaluation initial conditions (the report set for report
//! runs, docs/train.md "Reporting protocol"), without the filter and with
//! it. Appends one record per run and margin to
//! bench/results/safety_filter.json; the margin is a deployment setting,
//! chosen on development runs.
//!
//! `cargo run --release -p dvg-bench --bin safety_filter -- [--margin M]
//!  [--release R] [--purpose report|development]`

use clap::{Parser, ValueEnum};
use serde_json::{json, Value};

use dvg_bench::protocol::Purpose;
use dvg_bench::records::{checkpoint_dir, family_of, latest, load, record_id};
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
    let runs = latest(&load(&dvg_bench::results_path("breadth_depth")));
    let threads = std::thread::available_parallelism().map_or(2, |t| t.get());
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
        let plain = train::eval::int8_blob(&spec, &dvg, &ck).expect("int8 blob");
        let filtered =
            match dvgc::blob::with_safety_filter(&plain, &dvg, None, args.margin, release) {
                Ok(b) => b,
                Err(e) => {
                    eprintln!("{family} {n} seed {seed}: {e}");
                    continue;
                }
            };
        let fly = |blob: &[u8]| {
            train::eval::evaluate_blob(&spec, &dvg, &ck, blob, 256, eval_seed, threads)
                .expect("evaluation")
        };
        let (without, with) = (fly(&plain), fly(&filtered));
        eprintln!(
            "{family} {n} seed {seed}: {:.1} % success, {} crashes without; {:.1} %, {} with (acted on {:.2} % of steps)",
            100.0 * without.success_rate,
            without.terminated,
            100.0 * with.success_rate,
            with.terminated,
            100.0 * with.filter_share.unwrap_or(0.0)
        );
        dvg_bench::records::append(
            "safety_filter",
            header(),
            json!({
                "family": family,
                "n": n,
                "seed": seed,
                "purpose": purpose.name(),
                "run": record_id(v),
                "margin": args.margin,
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
            }),
        );
        measured += 1;
    }
    eprintln!("{measured} runs measured");
}

fn header() -> Value {
    json!({
        "benchmark": "safety_filter",
        "what": "int8 blobs of bench/breadth_depth's kept VDPPO checkpoints through the runtime, without and with the runtime safety filter, on each run's final-evaluation initial conditions (256 starts)",
        "command": "cargo run --release -p dvg-bench --bin safety_filter -- --margin 0.2",
    })
}
