//! host-link's costs, in one run:
//!
//! 1. host latency from state in to packets out, per control step, for
//!    1–16 agents (each agent's position and velocity, 4 numbers, the
//!    team-state part of a frame): `Streamer::step` (fixed point,
//!    fragments, AES-CMAC tags, 3 copies each, syncs), against the same
//!    packing without tags as the baseline in the same run; and the whole
//!    host step for the shipped double-integrator teams of 1–4 agents
//!    (signals, the host's runtime step, the streamer);
//! 2. the radio budget: packets per second each team needs at the 5 Hz
//!    policy rate and at 100 Hz, against one Crazyradio's (assumed) 1000;
//! 3. the drone's side under QEMU (STM32F405 image, `-icount shift=0`):
//!    instructions for the key schedule, one tag check, and a whole frame
//!    received (every fragment's tag, counter and reassembly).
//!
//! Writes bench/results/hostlink.json.
//! Run: `cargo run --release -p dvg-bench --bin hostlink`
//! (part 3 needs qemu-system-arm and the thumbv7em-none-eabihf target).

use dvg_frame::{state, to_fixed, Key};
use dvg_runtime::Runtime;
use dvgc::gen::{spec_text, Family};
use host_link::stream::{Counter, Streamer};
use host_link::team_sim::on_air;
use host_link::transport::sim::CRAZYRADIO_PACKETS_PER_S;
use serde_json::json;

const REPEATS: u32 = 3;
const SYNC_EVERY_MS: u64 = 500;
const CALIBRATION_INSTRUCTIONS: f64 = 400_000.0;

/// The baseline: the same fragments' bytes without a tag (what an
/// unauthenticated protocol would send).
fn untagged(state: &[f32]) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    for (i, chunk) in state.chunks(state::PER_FRAGMENT).enumerate() {
        let mut p = vec![0x10, i as u8, 0, i as u8, 0xFF];
        for &v in chunk {
            p.extend_from_slice(&to_fixed(v).to_le_bytes());
        }
        for _ in 0..REPEATS {
            out.push(p.clone());
        }
    }
    out
}

fn median_us(reps: usize, mut f: impl FnMut()) -> f64 {
    let mut t: Vec<f64> = (0..reps)
        .map(|_| {
            let s = std::time::Instant::now();
            f();
            s.elapsed().as_secs_f64() * 1e6
        })
        .collect();
    t.sort_by(f64::total_cmp);
    t[t.len() / 2]
}

/// Packets per second for a state of `dim` numbers at `hz` frames/s.
fn packets_per_s(dim: usize, hz: f64) -> f64 {
    let fragments = dim.div_ceil(state::PER_FRAGMENT).max(1) as f64;
    let syncs = 1000.0 / SYNC_EVERY_MS as f64;
    f64::from(REPEATS) * (fragments * hz + syncs)
}

fn main() {
    let key = Key::new(0, &[7; 16]);
    // 1. Streamer, 1-16 agents of position and velocity.
    let mut stream_rows = Vec::new();
    for n in 1..=16usize {
        let st: Vec<f32> = (0..4 * n).map(|i| (i as f32 * 0.37).sin() * 4.0).collect();
        let mut s = Streamer::new(key.clone(), Counter::in_memory(1), REPEATS, SYNC_EVERY_MS);
        let mut now = 0u64;
        let signed = median_us(2001, || {
            now += 10;
            std::hint::black_box(s.step(now, 0xFF, &st).expect("step"));
        });
        let plain = median_us(2001, || {
            std::hint::black_box(untagged(&st));
        });
        eprintln!("{n:>2} agents: {signed:>7.2} µs signed, {plain:>6.2} µs untagged");
        stream_rows.push(json!({
            "agents": n, "numbers": 4 * n, "fragments": (4 * n).div_ceil(state::PER_FRAGMENT),
            "median_us": signed, "untagged_median_us": plain, "signed_over_untagged": signed / plain,
            "packets_per_s_at_5_hz": packets_per_s(4 * n, 5.0), "packets_per_s_at_100_hz": packets_per_s(4 * n, 100.0),
        }));
    }
    // The whole host step on the double-integrator teams.
    let mut team_rows = Vec::new();
    for n in 1..=4usize {
        let text = spec_text(Family::Agents, n).expect("spec");
        let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("agents", text)).expect("dvg");
        let task = dvg_train::task::Task::new(&spec, &dvg).expect("task");
        let policy = dvgc::blob::networks::random_policy(&spec, &dvg, 1).expect("policy");
        let blob = dvgc::blob::networks::network_blob(&spec, &dvg, &policy).expect("blob");
        let mut rt = Runtime::new(&blob).expect("runtime");
        let b = task.env.initial(1, 3);
        let mut sig = vec![0.0f32; task.dim];
        let mut s = Streamer::new(key.clone(), Counter::in_memory(1), REPEATS, SYNC_EVERY_MS);
        let mut now = 0u64;
        let full = median_us(501, || {
            now += 10;
            task.env.signals(&b, 0, &mut sig);
            let st = on_air(&sig);
            let _ = std::hint::black_box(rt.step(&st));
            std::hint::black_box(s.step(now, 0, &st).expect("step"));
        });
        let stream_only = median_us(501, || {
            now += 10;
            std::hint::black_box(s.step(now, 0, &sig).expect("step"));
        });
        eprintln!(
            "agents {n}: {} numbers, host step {full:.1} µs (streamer {stream_only:.1} µs)",
            task.dim
        );
        team_rows.push(json!({
            "task": format!("dvgc gen agents {n}"), "state_numbers": task.dim,
            "fragments": task.dim.div_ceil(state::PER_FRAGMENT),
            "host_step_median_us": full, "streamer_median_us": stream_only,
            "packets_per_s_at_5_hz": packets_per_s(task.dim, 5.0), "packets_per_s_at_100_hz": packets_per_s(task.dim, 100.0),
            "share_of_one_radio_at_5_hz": packets_per_s(task.dim, 5.0) / f64::from(CRAZYRADIO_PACKETS_PER_S),
            "share_of_one_radio_at_100_hz": packets_per_s(task.dim, 100.0) / f64::from(CRAZYRADIO_PACKETS_PER_S),
        }));
    }
    // 3. The drone under QEMU, on the two-agent team's blob.
    let text = spec_text(Family::Agents, 2).expect("spec");
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("agents", text)).expect("dvg");
    let policy = dvgc::blob::networks::random_policy(&spec, &dvg, 1).expect("policy");
    let blob = dvgc::blob::networks::network_blob(&spec, &dvg, &policy).expect("blob");
    let dim = usize::from(
        Runtime::new(&blob)
            .expect("runtime")
            .blob()
            .payload
            .state_dim,
    );
    let dir = std::env::temp_dir().join(format!("dvg-hostlink-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    std::fs::write(dir.join("policy.dvgb"), &blob).expect("blob");
    // One state so the image's step loop runs once and exits.
    std::fs::write(dir.join("states.bin"), vec![0u8; 4 * dim]).expect("states");
    let image = dvg_bench::qemu::build(&dir.join("policy.dvgb"), false);
    let ticks = dvg_bench::qemu::run(&image, &dir);
    let per_instruction = f64::from(ticks[0]) / CALIBRATION_INSTRUCTIONS;
    let frame = dvg_bench::qemu::words(&dir.join("frame_ticks.bin"));
    let instr = |t: &[u32]| {
        let mut v: Vec<f64> = t.iter().map(|&x| f64::from(x) / per_instruction).collect();
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let key_schedule = f64::from(frame[0]) / per_instruction;
    let tag = instr(&frame[1..65]);
    let whole = instr(&frame[65..129]);
    eprintln!("drone: key schedule {key_schedule:.0}, tag check {tag:.0}, whole frame ({dim} numbers) {whole:.0} instructions");
    let out = json!({
        "benchmark": "hostlink",
        "revision": dvg_bench::revision(),
        "command": "cargo run --release -p dvg-bench --bin hostlink",
        "what": "host: median µs per control step, state in to packets out (3 copies of each fragment, syncs every 500 ms), against the same packing without tags in the same run; radio: packets/s needed against one Crazyradio's assumed 1000/s; drone: instructions on the STM32F405 image under QEMU (-icount shift=0)",
        "host_streamer": stream_rows,
        "host_team_step": team_rows,
        "goal_us_at_10_agents": 1000.0,
        "crazyradio_packets_per_s_assumed": CRAZYRADIO_PACKETS_PER_S,
        "drone": {
            "state_numbers": dim,
            "fragments": dim.div_ceil(state::PER_FRAGMENT),
            "key_schedule_instructions": key_schedule,
            "tag_check_instructions": tag,
            "whole_frame_instructions": whole,
            "whole_frame_us_at_168_mhz": whole / 168.0,
        },
    });
    dvg_bench::write_results("hostlink", &out);
}
