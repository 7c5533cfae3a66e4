//! What a training step costs: env-steps/s of whole VDPPO iterations
//! (rollout, targets, PPO epochs) at the authors' settings and at the
//! 20 M-budget settings, for breadth 1 and breadth 4, and for agents 3
//! with the joint and with the shared actor (`shared_actor`: the actor
//! runs on three times the rows); one forward +
//! backward + AdamW step of a 2 × 128 tanh MLP on 4096 rows on one and on
//! all threads; and the tanh that dominates it (`f32::tanh` against the
//! rational approximation); and one layer's three products (forward,
//! weight and input gradient) by sgemm and row by row, at the output
//! widths of critics and actors (`dvg_train::dense`). Writes
//! bench/results/train_step.json.
//!
//! `cargo run --release -p dvg-bench --bin train_step [--layers]`
//! (`--layers`: the layer kernels only, printed, nothing written)

use dvg_train::dense::{self, Kernel};
use dvg_train::mlp::{par_grad, tanh, AdamW, AdamWConfig, Mlp};
use dvg_train::Config;
use dvgc::gen::Family;
use serde_json::json;

fn mlp_step(threads: usize) -> f64 {
    let rows = 4096;
    let mut net = Mlp::new(&[64, 128, 128, 9], 1.0, 1);
    let mut opt = AdamW::new(net.params.len(), AdamWConfig::default());
    let x: Vec<f32> = (0..rows * 64)
        .map(|k| ((k * 7919) % 200) as f32 / 100.0 - 1.0)
        .collect();
    let (median, _) = dvg_bench::time(7, || {
        let (g, _) = par_grad(rows, threads, |a, b| {
            let t = net.forward(&x[a * 64..b * 64], b - a);
            let dy = t.output().to_vec();
            (net.backward(&t, &dy), 0.0)
        });
        opt.step(&mut net.params, &g);
    });
    median
}

/// Seconds of one layer's forward pass and both gradients with `kernel`
/// (a 128-input layer of `o` outputs on `rows` rows: a minibatch of 960
/// rows, or a collection step of 256 environments).
fn layer_products(kernel: Kernel, rows: usize, o: usize) -> f64 {
    let i = 128;
    let data = |n: usize, seed: usize| -> Vec<f32> {
        (0..n)
            .map(|k| ((k * 7919 + seed) % 2000) as f32 / 1000.0 - 1.0)
            .collect()
    };
    let (x, w, delta) = (data(rows * i, 1), data(o * i, 2), data(rows * o, 3));
    let (mut y, mut gw, mut prev) = (vec![0.0; rows * o], vec![0.0; o * i], vec![0.0; rows * i]);
    let reps = 200 * (256 / rows).clamp(1, 64);
    let (median, _) = dvg_bench::time(9, || {
        for _ in 0..reps {
            dense::forward(kernel, &x, rows, i, &w, o, &mut y);
            dense::weight_grad(kernel, &delta, &x, rows, i, o, &mut gw);
            dense::input_grad(kernel, &delta, &w, rows, i, o, &mut prev);
        }
        y[0] + gw[0] + prev[0]
    });
    median / reps as f64
}

fn narrow_layers() -> serde_json::Value {
    let mut out = Vec::new();
    for rows in [960, 256, 16, 4, 2, 1] {
        for o in [1, 9, 18, 36, 128, 512] {
            let sgemm = layer_products(Kernel::Sgemm, rows, o);
            let row_wise = layer_products(Kernel::RowWise, rows, o);
            let r = json!({
                "rows": rows,
                "inputs": 128,
                "outputs": o,
                "sgemm_s": sgemm,
                "row_wise_s": row_wise,
                "sgemm_over_row_wise": sgemm / row_wise,
                "taken": format!("{:?}", Kernel::for_outputs(o)),
            });
            eprintln!("{r}");
            out.push(r);
        }
    }
    json!(out)
}

fn tanh_ns(f: fn(f32) -> f32) -> f64 {
    let xs: Vec<f32> = (0..1 << 20)
        .map(|k| (k as f32 / (1 << 19) as f32 - 1.0) * 4.0)
        .collect();
    let mut out = vec![0.0f32; xs.len()];
    let (median, _) = dvg_bench::time(9, || {
        for (o, &x) in out.iter_mut().zip(&xs) {
            *o = f(x);
        }
        out[17]
    });
    median * 1e9 / xs.len() as f64
}

fn main() {
    let all = std::thread::available_parallelism().map_or(2, |n| n.get());
    let layers = narrow_layers();
    if std::env::args().any(|a| a == "--layers") {
        return;
    }
    let authors = Config::default();
    let budget_text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/budget_20m.toml"),
    )
    .expect("budget config");
    let budget = Config::from_toml(&budget_text).expect("valid config");
    let its = vec![
        dvg_bench::iterations(Family::Breadth, 1, &authors),
        dvg_bench::iterations(Family::Breadth, 4, &authors),
        dvg_bench::iterations(Family::Breadth, 1, &budget),
        dvg_bench::iterations(Family::Breadth, 4, &budget),
    ];
    let joint = dvg_bench::iterations(Family::Agents, 3, &budget);
    let shared = dvg_bench::iterations(
        Family::Agents,
        3,
        &Config {
            shared_actor: true,
            ..budget.clone()
        },
    );
    let ratio = joint["env_steps_per_s"].as_f64().unwrap_or(f64::NAN)
        / shared["env_steps_per_s"].as_f64().unwrap_or(f64::NAN);
    let one = mlp_step(1);
    let many = mlp_step(all);
    let std_tanh = tanh_ns(f32::tanh);
    let our_tanh = tanh_ns(tanh);
    let doc = json!({
        "benchmark": "train_step",
        "command": "cargo run --release -p dvg-bench --bin train_step",
        "revision": dvg_bench::revision(),
        "iterations": its,
        "agents3_shared_actor": {
            "joint": joint,
            "shared": shared,
            "joint_over_shared_env_steps_per_s": ratio,
        },
        "mlp_step_4096x64_128_128_9": {
            "seconds_1_thread": one,
            "seconds_all_threads": many,
            "threads": all,
            "speedup": one / many,
        },
        "narrow_layers": layers,
        "tanh_ns_per_element": {
            "f32_tanh": std_tanh,
            "rational": our_tanh,
            "ratio": std_tanh / our_tanh,
        },
    });
    dvg_bench::write_results("train_step", &doc);
}
