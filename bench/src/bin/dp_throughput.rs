//! Cell-node updates per second of exact DP on a 256×256 grid, for a
//! two-goals-and-a-wall spec and breadth 4; the stencil kernel on all
//! cores, on one core, and the per-state reference kernel in the same run.
//! Writes bench/results/dp_throughput.json.
//!
//! Run: `cargo run --release -p dvg-bench --bin dp_throughput`

use dvgc::solve::{solve_with, GridProblem, Kernel};
use dvgc::Source;
use serde_json::json;

const SIZE: usize = 256;

/// A 256×256 map: border walls, a wall band `w` down the middle with a gap,
/// goals in the corners.
fn spec(goals: usize) -> String {
    let letters = ['a', 'b', 'c', 'd'];
    let spots = [(3, 3), (SIZE - 4, SIZE - 4), (3, SIZE - 4), (SIZE - 4, 3)];
    let mut map = String::new();
    for r in 0..SIZE {
        map.push_str("    ");
        for c in 0..SIZE {
            let ch = if r == 0 || c == 0 || r == SIZE - 1 || c == SIZE - 1 {
                '#'
            } else if let Some(k) = spots[..goals].iter().position(|&p| p == (r, c)) {
                letters[k]
            } else if c == SIZE / 2 && r > SIZE / 8 {
                'w'
            } else {
                '.'
            };
            map.push(ch);
        }
        map.push('\n');
    }
    let mut text =
        format!("env grid {{\n  map = \"\"\"\n{map}  \"\"\"\n}}\nap w = region(\"w\")\n");
    let mut f = Vec::new();
    for l in &letters[..goals] {
        text.push_str(&format!("ap {l} = region(\"{l}\")\n"));
        f.push(format!("F {l}"));
    }
    text.push_str(&format!("spec {} & G !w\n", f.join(" & ")));
    text
}

fn run(name: &str, goals: usize, kernels: &[(&str, Kernel)]) -> serde_json::Value {
    let (spec, dvg) = dvgc::spec_to_dvg(&Source::new(name, spec(goals))).expect("bench spec");
    let problem = GridProblem::from_spec(&spec).expect("grid");
    let mut rows = Vec::new();
    let mut reference_values = None;
    for &(kname, kernel) in kernels {
        let mut sweeps_total = 0usize;
        let (median, min) = dvg_bench::time(3, || {
            let sol = solve_with(&dvg, &problem, 1.0, kernel).expect("solve");
            sweeps_total = sol.sweeps.iter().sum();
            sol
        });
        let sol = solve_with(&dvg, &problem, 1.0, kernel).expect("solve");
        match &reference_values {
            None => reference_values = Some(sol.values.clone()),
            Some(v) => assert_eq!(v, &sol.values, "kernels must agree"),
        }
        let updates = sweeps_total as f64 * problem.num_states() as f64;
        eprintln!(
            "{name:<12} {kname:<18} {:>4} nodes {:>6} sweeps  {:>8.1} ms  {:>7.1} M updates/s",
            dvg.nodes.len(),
            sweeps_total,
            median * 1e3,
            updates / median / 1e6
        );
        rows.push(json!({
            "kernel": kname,
            "nodes": dvg.nodes.len(),
            "states": problem.num_states(),
            "sweeps": sweeps_total,
            "updates": updates,
            "median_s": median,
            "min_s": min,
            "updates_per_s": updates / median,
        }));
    }
    json!({ "spec": name, "grid": [SIZE, SIZE], "runs": rows })
}

fn main() {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let kernels = [
        ("stencil_all_cores", Kernel::Stencil { threads: cores }),
        ("stencil_one_core", Kernel::Stencil { threads: 1 }),
        ("reference", Kernel::Reference),
    ];
    let results = vec![run("two_goals", 2, &kernels), run("breadth_4", 4, &kernels)];
    let best = |spec: usize| {
        results[spec]["runs"][0]["updates_per_s"]
            .as_f64()
            .unwrap_or(0.0)
    };
    let wall = |spec: usize, run: usize| {
        results[spec]["runs"][run]["median_s"]
            .as_f64()
            .unwrap_or(f64::NAN)
    };
    let out = json!({
        "benchmark": "dp_throughput",
        "what": "exact (gamma = 1) DP of every DVG node on a 256x256 grid; updates = sweeps x free cells, summed over nodes",
        "command": "cargo run --release -p dvg-bench --bin dp_throughput",
        "cores": cores,
        "results": results,
        "goal_updates_per_s": 2.0e8,
        "goal_met": best(0) >= 2.0e8 && best(1) >= 2.0e8,
        "wall_time_speedup_vs_reference": { "two_goals": wall(0, 2) / wall(0, 0), "breadth_4": wall(1, 2) / wall(1, 0) },
        "wall_time_speedup_all_cores_vs_one": { "two_goals": wall(0, 1) / wall(0, 0), "breadth_4": wall(1, 1) / wall(1, 0) },
    });
    dvg_bench::write_results("dp_throughput", &out);
}
