//! What node views (`Config::node_views`) change in cost, on the depth
//! chains: the networks' input width, env-steps/s of whole VDPPO
//! iterations at the report plan's settings (bench/configs/
//! difficulty_20m.toml) with the whole state and with node views, and the
//! host's `Runtime::step` on the int8 blob of each (untrained networks of
//! the same shape, on states of one random-command trajectory), where the
//! whole state fits the runtime at all. The two sides of each ratio run
//! interleaved in the same run. Writes bench/results/node_views.json.
//!
//! `cargo run --release -p dvg-bench --bin node_views`

use dvg_train::Config;
use dvgc::gen::{spec_text, Family};
use serde_json::json;

/// Median seconds of one `Runtime::step` of depth `n`'s blob from an
/// untrained checkpoint (`node_views` or the whole state), over the states
/// of a trajectory; `None` where the blob does not compile.
fn runtime_step(n: usize, node_views: bool) -> Option<(f64, usize)> {
    let text = spec_text(Family::Depth, n).expect("spec");
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("bench", text)).expect("compiles");
    let cfg = Config {
        steps: 0,
        envs: 8,
        threads: 1,
        node_views,
        ..Config::default()
    };
    let ck = dvg_train::train(&spec, &dvg, &cfg, &mut ())
        .expect("networks")
        .checkpoint;
    let policy = dvg_train::export(&spec, &dvg, &ck).ok()?;
    let blob = dvgc::blob::networks::network_blob(&spec, &dvg, &policy).ok()?;
    let mut rt = dvg_runtime::Runtime::new(&blob).expect("blob");
    let task = dvg_train::task::Task::new(&spec, &dvg).expect("task");
    let env = &task.env;
    let mut b = env.initial(1, 7);
    let mut states = Vec::new();
    let mut rng = dvgc::quant::SplitMix64(7);
    for _ in 0..400 {
        let mut sig = vec![0.0f32; task.dim];
        env.signals(&b, 0, &mut sig);
        states.push(sig);
        env.step(&mut b, &[rng.below(9) as u8], 1);
        if env.terminated(&b, 0) {
            b = env.initial(1, rng.next_u64());
        }
    }
    let (median, _) = dvg_bench::time(9, || {
        let mut acts = 0u32;
        for s in &states {
            rt.reset();
            if let Ok(step) = rt.step(s) {
                acts += u32::from(step.agent_actions()[0]);
            }
        }
        acts
    });
    Some((median / states.len() as f64, blob.len()))
}

fn main() {
    let text = std::fs::read_to_string(dvg_bench::configs_dir().join("difficulty_20m.toml"))
        .expect("report plan config");
    let report = Config::from_toml(&text).expect("valid config");
    let mut cases = Vec::new();
    for n in [16, 32, 64, 128] {
        let whole = dvg_bench::iterations(Family::Depth, n, &report);
        let viewed = dvg_bench::iterations(
            Family::Depth,
            n,
            &Config {
                node_views: true,
                ..report.clone()
            },
        );
        let speed = |r: &serde_json::Value| r["env_steps_per_s"].as_f64().unwrap_or(f64::NAN);
        let (rt_whole, rt_viewed) = (runtime_step(n, false), runtime_step(n, true));
        let r = json!({
            "spec": format!("depth {n}"),
            "training_whole_state": whole,
            "training_node_views": viewed,
            "training_node_views_over_whole": speed(&viewed) / speed(&whole),
            "runtime_step_s_whole_state": rt_whole.map(|r| r.0),
            "blob_bytes_whole_state": rt_whole.map(|r| r.1),
            "runtime_step_s_node_views": rt_viewed.map(|r| r.0),
            "blob_bytes_node_views": rt_viewed.map(|r| r.1),
            "runtime_whole_over_node_views": match (rt_whole, rt_viewed) {
                (Some(a), Some(b)) => json!(a.0 / b.0),
                _ => json!(null),
            },
        });
        eprintln!("{r}");
        cases.push(r);
    }
    let doc = json!({
        "benchmark": "node_views",
        "command": "cargo run --release -p dvg-bench --bin node_views",
        "revision": dvg_bench::revision(),
        "settings": "bench/configs/difficulty_20m.toml (training); untrained 2 × 128 networks (runtime)",
        "threads": std::thread::available_parallelism().map_or(2, |n| n.get()),
        "cases": cases,
    });
    dvg_bench::write_results("node_views", &doc);
}
