//! The success ceiling of the DoubleInt tasks: of the 256 evaluation
//! starts of teams of 1–4 agents (the development set and the report set),
//! how many no policy can bring through without a crash
//! (`dvg_train::ceiling`). Breadth and depth runs share the one-agent
//! starts (the starts do not depend on the targets). Writes
//! bench/results/ceiling.json and a picture of every doomed start,
//! bench/results/ceiling.png.
//!
//! `cargo run --release -p dvg-bench --bin ceiling -- [--depth K] [--budget N]`

use clap::Parser;
use serde_json::json;

use dvg_bench::protocol::Purpose;
use dvg_sim::double_int::DoubleInt;
use dvg_train::ceiling::{self, judge, Search, Verdict};
use dvg_train::plot::{self, StartAgent, StartsPanel};

#[derive(Parser)]
struct Args {
    /// Steps of commands searched before the agents must hold.
    #[arg(long, default_value_t = ceiling::SEARCH.depth)]
    depth: usize,
    /// Most states visited per group of agents and start.
    #[arg(long, default_value_t = ceiling::SEARCH.budget)]
    budget: usize,
    /// Evaluation starts per set.
    #[arg(long, default_value_t = 256)]
    starts: usize,
}

fn main() {
    let args = Args::parse();
    let search = Search {
        depth: args.depth,
        budget: args.budget,
    };
    let threads = std::thread::available_parallelism().map_or(2, |t| t.get());
    let mut sets = Vec::new();
    let mut panels = Vec::new();
    for purpose in [Purpose::Development, Purpose::Report] {
        for agents in 1..=4 {
            let seed = purpose.eval_seed();
            let start = DoubleInt::new(agents, 0).initial(args.starts, seed);
            let verdicts = verdicts(&start, agents, search, threads);
            let of = |f: &dyn Fn(&Verdict) -> bool| -> Vec<usize> {
                (0..verdicts.len()).filter(|&e| f(&verdicts[e])).collect()
            };
            let doomed = of(&|v| matches!(v, Verdict::Doomed { .. }));
            let by = |n: u32| of(&|v| v.culprits() == n).len();
            let undecided = of(&|v| *v == Verdict::Undecided);
            let ceiling = 1.0 - doomed.len() as f64 / args.starts as f64;
            eprintln!(
                "{} set, {agents} agent(s): {} of {} starts doomed ({} by one agent, {} by a pair), {} undecided: ceiling {:.1} %",
                purpose.name(),
                doomed.len(),
                args.starts,
                by(1),
                by(2),
                undecided.len(),
                100.0 * ceiling
            );
            sets.push(json!({
                "set": purpose.name(),
                "eval_seed": seed,
                "agents": agents,
                "starts": args.starts,
                "doomed": doomed.len(),
                "doomed_by_one_agent": by(1),
                "doomed_by_a_pair": by(2),
                "avoidable": of(&|v| *v == Verdict::Avoidable).len(),
                "undecided": undecided.len(),
                "ceiling": ceiling,
                "doomed_starts": doomed,
                "undecided_starts": undecided,
            }));
            panels.push(StartsPanel {
                caption: format!(
                    "{} set, {agents} agent{}: {} doomed",
                    purpose.name(),
                    if agents == 1 { "" } else { "s" },
                    doomed.len()
                ),
                starts: doomed
                    .iter()
                    .map(|&e| {
                        let members = match verdicts[e] {
                            Verdict::Doomed { members } => members,
                            _ => 0,
                        };
                        (0..agents)
                            .map(|i| StartAgent {
                                position: [start.px[e * agents + i], start.py[e * agents + i]],
                                velocity: [start.vx[e * agents + i], start.vy[e * agents + i]],
                                culprit: members & (1 << i) != 0,
                            })
                            .collect()
                    })
                    .collect(),
            });
        }
    }
    let picture = dvg_bench::results_path("ceiling").with_extension("png");
    match plot::starts(
        &picture,
        "Doomed evaluation starts (red: the agent or pair no command saves; lines: 1 s of velocity)",
        &panels,
        4,
    ) {
        Ok(()) => eprintln!("wrote {}", picture.display()),
        Err(e) => {
            eprintln!("{e}");
            std::process::exit(1);
        }
    }
    dvg_bench::write_results(
        "ceiling",
        &json!({
            "benchmark": "ceiling",
            "what": "evaluation starts of the DoubleInt tasks from which no command sequence avoids a crash (search over the simulator's dynamics: one agent alone, each pair alone, then the team; doomed = every sequence crashes within the depth; avoidable = a sequence after which holding provably never crashes)",
            "command": "cargo run --release -p dvg-bench --bin ceiling",
            "revision": dvg_bench::revision(),
            "search": { "depth": search.depth, "budget": search.budget },
            "sets": sets,
        }),
    );
}

/// Each start's verdict, the starts split over `threads` threads.
fn verdicts(
    start: &dvg_sim::double_int::Batch,
    agents: usize,
    search: Search,
    threads: usize,
) -> Vec<Verdict> {
    let envs = start.envs;
    let chunk = envs.div_ceil(threads.max(1)).max(1);
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..envs)
            .step_by(chunk)
            .map(|lo| {
                s.spawn(move || {
                    (lo..(lo + chunk).min(envs))
                        .map(|e| judge(start, e, agents, search))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("a search thread panicked"))
            .collect()
    })
}
