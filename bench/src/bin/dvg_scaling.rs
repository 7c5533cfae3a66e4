//! spec → DVG time and node count for the breadth (N any-order goals) and
//! depth (chain of N goals) families, and for conjunctions of N responses
//! `G (g0 -> F g1) & G (g2 -> F g3) & …` (each rewritten into three cases,
//! so the top-level alternatives grow as 3^N); writes
//! bench/results/dvg_scaling.json.
//!
//! Run: `cargo run --release -p dvg-bench --bin dvg_scaling`

use dvgc::gen::{spec_text, Family};
use dvgc::Source;
use serde_json::json;

/// The authors' Python valtr on the same specs, measured on this machine
/// type by an earlier session (issue "spec → DVG"); it cannot be run here.
const PYTHON_VALTR_S: [(&str, usize, f64); 4] = [
    ("breadth", 8, 5.8),
    ("breadth", 9, 51.5),
    ("breadth", 10, 120.0),
    ("depth", 128, 0.038),
];

fn measure(family: Family, n: usize) -> serde_json::Value {
    let text = spec_text(family, n).expect("valid N");
    let source = Source::new("bench.tl", text);
    let build = || dvgc::spec_to_dvg(&source).expect("benchmark specs decompose");
    let (_, dvg) = build();
    // Enough repetitions for about 0.3 s per point, at least 5.
    let (one, _) = dvg_bench::time(1, build);
    let reps = ((0.3 / one.max(1e-6)) as usize).clamp(5, 2000);
    let (median, min) = dvg_bench::time(reps, build);
    json!({
        "n": n,
        "nodes": dvg.nodes.len(),
        "median_s": median,
        "min_s": min,
        "reps": reps,
    })
}

/// N responses over 2N targets of the double integrator.
fn responses_text(n: usize) -> String {
    let mut s = format!("env double_int {{ targets = {} }}\n", 2 * n);
    for j in 0..2 * n {
        s.push_str(&format!("ap g{j} = target{j}\n"));
    }
    let parts: Vec<String> = (0..n)
        .map(|k| format!("G (g{} -> F g{})", 2 * k, 2 * k + 1))
        .collect();
    s.push_str(&format!("spec {}\n", parts.join(" & ")));
    s
}

fn measure_responses(n: usize) -> serde_json::Value {
    let source = Source::new("responses.tl", responses_text(n));
    let build = || dvgc::spec_to_dvg(&source);
    match build() {
        Ok((_, dvg)) => {
            let (one, _) = dvg_bench::time(1, build);
            let reps = ((0.3 / one.max(1e-6)) as usize).clamp(5, 2000);
            let (median, min) = dvg_bench::time(reps, build);
            json!({ "n": n, "nodes": dvg.nodes.len(), "median_s": median, "min_s": min, "reps": reps })
        }
        Err(e) => json!({ "n": n, "error": e.message }),
    }
}

fn main() {
    let mut responses = Vec::new();
    for n in 1..=8 {
        let r = measure_responses(n);
        eprintln!("responses {n}: {r}");
        responses.push(r);
    }
    let mut breadth = Vec::new();
    for n in 1..=12 {
        let r = measure(Family::Breadth, n);
        eprintln!(
            "breadth {n:>3}: {:>5} nodes  {:.3} ms",
            r["nodes"],
            r["median_s"].as_f64().unwrap_or(0.0) * 1e3
        );
        breadth.push(r);
    }
    let mut depth = Vec::new();
    for n in 1..=128 {
        let r = measure(Family::Depth, n);
        if n.is_power_of_two() || n == 128 {
            eprintln!(
                "depth   {n:>3}: {:>5} nodes  {:.3} ms",
                r["nodes"],
                r["median_s"].as_f64().unwrap_or(0.0) * 1e3
            );
        }
        depth.push(r);
    }
    let at =
        |rows: &[serde_json::Value], n: usize| rows[n - 1]["median_s"].as_f64().unwrap_or(f64::NAN);
    let goals = json!([
        { "what": "breadth 9", "goal_s": 0.050, "measured_s": at(&breadth, 9), "met": at(&breadth, 9) <= 0.050 },
        { "what": "breadth 12", "goal_s": 0.100, "measured_s": at(&breadth, 12), "met": at(&breadth, 12) <= 0.100 },
        { "what": "depth 128", "goal_s": 0.001, "measured_s": at(&depth, 128), "met": at(&depth, 128) <= 0.001 },
    ]);
    let reference: Vec<_> = PYTHON_VALTR_S
        .iter()
        .map(|&(family, n, s)| {
            let ours = if family == "breadth" { at(&breadth, n) } else { at(&depth, n) };
            json!({ "family": family, "n": n, "python_valtr_s": s, "dvgc_s": ours, "speedup": s / ours })
        })
        .collect();
    let out = json!({
        "benchmark": "dvg_scaling",
        "what": "wall time of spec text -> checked spec -> normal form -> DVG (dvgc::spec_to_dvg), median over reps",
        "command": "cargo run --release -p dvg-bench --bin dvg_scaling",
        "machine": { "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(0) },
        "breadth": breadth,
        "depth": depth,
        "responses": responses,
        "goals": goals,
        "python_valtr_reference": {
            "note": "not run here: figures from the issue, measured earlier on this machine type; breadth 10 was 'over 120 s'",
            "rows": reference,
        },
    });
    dvg_bench::write_results("dvg_scaling", &out);
    for g in out["goals"].as_array().into_iter().flatten() {
        eprintln!(
            "goal {}: {:.3} ms (goal {:.3} ms) {}",
            g["what"],
            g["measured_s"].as_f64().unwrap_or(0.0) * 1e3,
            g["goal_s"].as_f64().unwrap_or(0.0) * 1e3,
            if g["met"] == true { "met" } else { "MISSED" }
        );
    }
}
