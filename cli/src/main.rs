//! The `dvgc` command line.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use miette::{IntoDiagnostic, Report, WrapErr};

use dvgc::gen::{self, Family};

mod firmware;
use dvgc::{spec_to_dvg, Source};

#[derive(Parser)]
#[command(
    name = "dvgc",
    version,
    about = "Compile temporal-logic tasks into decomposed Value graphs"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Compile a spec into a blob for the runtime (grid specs: exact DP tables).
    Compile {
        /// The `.tl` file.
        file: PathBuf,
        /// Where to write the blob (default: out/<spec name>.dvgb).
        #[arg(short, long)]
        output: Option<PathBuf>,
        /// Discount factor of the Values (grid specs).
        #[arg(long, default_value_t = 1.0)]
        gamma: f64,
        /// A trained VDPPO checkpoint for a continuous spec (`dvgc train`).
        #[arg(long, conflicts_with = "init")]
        policy: Option<PathBuf>,
        /// Seeded random networks for a continuous spec (`random`), to
        /// exercise the pipeline without training.
        #[arg(long, value_parser = ["random"])]
        init: Option<String>,
        /// Seed of `--init random`.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Train a policy for a continuous spec (VDPPO, or the PPO baseline):
    /// checkpoint, training curve and a final evaluation in DIR.
    Train {
        /// The `.tl` file.
        file: PathBuf,
        /// Environment steps (default: the config's, 20 M).
        #[arg(long)]
        steps: Option<u64>,
        /// Seed of networks, initial states and sampling.
        #[arg(long)]
        seed: Option<u64>,
        /// Output folder (default: out/<spec name>-<algo>-s<seed>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// A TOML file overriding the training settings (see docs/train.md).
        #[arg(long)]
        config: Option<PathBuf>,
        /// `vdppo` (default) or `ppo` (the baseline).
        #[arg(long, value_parser = ["vdppo", "ppo"])]
        algo: Option<String>,
    },
    /// Evaluate a trained checkpoint: success rate, per-conjunct
    /// satisfaction and the robustness histogram.
    Eval {
        /// The `.tl` file the checkpoint was trained on.
        file: PathBuf,
        /// The checkpoint (`checkpoint.json` from `dvgc train`).
        #[arg(long)]
        policy: PathBuf,
        /// Initial conditions.
        #[arg(long, default_value_t = 256)]
        episodes: usize,
        /// Seed of the initial conditions.
        #[arg(long, default_value_t = dvg_train::eval::EVAL_SEED)]
        seed: u64,
        /// Print JSON instead of the table.
        #[arg(long)]
        json: bool,
        /// Also draw the robustness histogram to this PNG.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Run the quantised int8 blob through the runtime (as it flies)
        /// instead of the float networks.
        #[arg(long)]
        int8: bool,
        /// Draw the first 16 paths (coloured by node) to this PNG.
        #[arg(long)]
        paths: Option<PathBuf>,
        /// Draw every node's critic Value over the arena at rest to this
        /// PNG (VDPPO checkpoints).
        #[arg(long)]
        values: Option<PathBuf>,
    },
    /// Build the deployable firmware for a blob: the Crazyflie app (staticlib,
    /// header, glue, Kbuild) and the QEMU image, into DIR; with
    /// --crazyflie-firmware also cf2.bin, checked.
    Firmware {
        /// The `.dvgb` file.
        blob: PathBuf,
        /// Where to put the artifacts.
        #[arg(long)]
        out: PathBuf,
        /// Use the portable int8 kernel instead of the Cortex-M4 DSP kernel.
        #[arg(long)]
        portable: bool,
        /// The repository's `firmware/` folder (default: the one dvgc was built from).
        #[arg(long)]
        source: Option<PathBuf>,
        /// A crazyflie-firmware tree: also build `cf2.bin` with the app and
        /// check the image (app enabled and linked, flash and RAM).
        #[arg(long, value_name = "DIR")]
        crazyflie_firmware: Option<PathBuf>,
        /// Which agent of the team this drone flies.
        #[arg(long, default_value_t = 0)]
        agent: u8,
        /// Speed of a unit command, m/s.
        #[arg(long, default_value_t = 0.3)]
        speed: f32,
        /// Height to fly at, m.
        #[arg(long, default_value_t = 0.5)]
        height: f32,
        /// Parallel jobs of the firmware build.
        #[arg(long, default_value_t = 2)]
        jobs: usize,
    },
    /// Print a blob's header, sections and DVG, and check its CRC.
    Inspect {
        /// The `.dvgb` file.
        blob: PathBuf,
    },
    /// Check a spec and print its normalised formula.
    Check {
        /// The `.tl` file.
        file: PathBuf,
    },
    /// Decompose a spec into its DVG and print it.
    Dvg {
        /// The `.tl` file.
        file: PathBuf,
        /// Output format.
        #[arg(long, value_enum, default_value_t = Format::Text)]
        format: Format,
        /// Write to this file instead of stdout.
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Solve a grid spec exactly by dynamic programming.
    Solve {
        /// The `.tl` file (a grid world).
        file: PathBuf,
        /// Discount factor; 1 (default) gives the exact undiscounted Values.
        #[arg(long, default_value_t = 1.0)]
        gamma: f64,
        /// Print the Values as JSON to stdout.
        #[arg(long)]
        json: bool,
        /// Write heat maps (PNG) per node, the optimal path and the DVG here.
        #[arg(long)]
        plot: Option<PathBuf>,
        /// Start of the optimal path drawn by --plot, as ROW,COL.
        #[arg(long, value_parser = parse_cell, requires = "plot")]
        from: Option<(usize, usize)>,
    },
    /// Roll out the composed policy on a grid spec's exact DP Values.
    Rollout {
        /// The `.tl` file (a grid world).
        file: PathBuf,
        /// Start cell, as ROW,COL (counting from 0).
        #[arg(long, value_parser = parse_cell)]
        from: (usize, usize),
        /// Most steps; the rollout stops earlier when it closes a loop.
        #[arg(long, default_value_t = 10_000)]
        steps: usize,
        /// Discount factor of the Values the policy acts on.
        #[arg(long, default_value_t = 1.0)]
        gamma: f64,
    },
    /// Write a benchmark spec: N goals in any order (breadth) or a chain (depth).
    Gen {
        #[arg(value_enum)]
        family: GenFamily,
        /// Number of goals (1 to 256).
        n: usize,
        /// Write to this file instead of stdout.
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum Format {
    Text,
    Json,
    Dot,
}

#[derive(Clone, Copy, ValueEnum)]
enum GenFamily {
    Breadth,
    Depth,
}

fn main() -> ExitCode {
    // Output piped into `head` and the like: end quietly when the reader
    // goes, as Unix tools do, instead of panicking on a closed stdout.
    #[cfg(unix)]
    // SAFETY: restoring the default disposition of SIGPIPE before any
    // thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(report) => {
            eprintln!("{report:?}");
            ExitCode::FAILURE
        }
    }
}

fn parse_cell(s: &str) -> Result<(usize, usize), String> {
    let (r, c) = s
        .split_once(',')
        .ok_or_else(|| format!("expected ROW,COL (e.g. 1,2), got `{s}`"))?;
    let num = |x: &str| {
        x.trim()
            .parse::<usize>()
            .map_err(|_| format!("`{x}` is not a row or column number (counting from 0)"))
    };
    Ok((num(r)?, num(c)?))
}

fn read_source(path: &Path) -> miette::Result<Source> {
    let text = std::fs::read_to_string(path)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot read spec file `{}`", path.display()))?;
    Ok(Source::new(path.display().to_string(), text))
}

fn emit(text: &str, output: Option<&Path>) -> miette::Result<()> {
    match output {
        Some(path) => std::fs::write(path, text)
            .into_diagnostic()
            .wrap_err_with(|| format!("cannot write `{}`", path.display())),
        None => {
            print!("{text}");
            Ok(())
        }
    }
}

fn run(cli: Cli) -> miette::Result<()> {
    match cli.command {
        Command::Compile {
            file,
            output,
            gamma,
            policy,
            init,
            seed,
        } => compile(&file, output, gamma, policy, init.is_some().then_some(seed)),
        Command::Inspect { blob } => inspect(&blob),
        Command::Train {
            file,
            steps,
            seed,
            out,
            config,
            algo,
        } => train(&file, steps, seed, out, config, algo),
        Command::Eval {
            file,
            policy,
            episodes,
            seed,
            json,
            plot,
            int8,
            paths,
            values,
        } => eval(
            &file,
            &policy,
            episodes,
            seed,
            json,
            [plot, paths, values],
            int8,
        ),
        Command::Firmware {
            blob,
            out,
            portable,
            source,
            crazyflie_firmware,
            agent,
            speed,
            height,
            jobs,
        } => firmware::firmware(&firmware::Request {
            blob,
            out,
            dsp: !portable,
            source: source.unwrap_or_else(|| {
                PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../firmware"))
            }),
            crazyflie_firmware,
            agent,
            speed,
            height,
            jobs,
        }),
        Command::Check { file } => {
            let source = read_source(&file)?;
            let spec = dvgc::parse_spec(&source).map_err(Report::new)?;
            let names = spec.ap_names();
            let (arena, f) = dvgc::logic::normalize(&spec.formula, &names);
            println!("{}", arena.print(f));
            Ok(())
        }
        Command::Dvg {
            file,
            format,
            output,
        } => {
            let source = read_source(&file)?;
            let (_, dvg) = spec_to_dvg(&source).map_err(Report::new)?;
            let text = match format {
                Format::Text => dvg.to_text(),
                Format::Json => {
                    let mut s = serde_json::to_string_pretty(&dvg.to_json()).into_diagnostic()?;
                    s.push('\n');
                    s
                }
                Format::Dot => dvg.to_dot(),
            };
            emit(&text, output.as_deref())
        }
        Command::Solve {
            file,
            gamma,
            json,
            plot,
            from,
        } => solve(&file, gamma, json, plot.as_deref(), from),
        Command::Rollout {
            file,
            from,
            steps,
            gamma,
        } => rollout(&file, from, steps, gamma),
        Command::Gen { family, n, output } => {
            let family = match family {
                GenFamily::Breadth => Family::Breadth,
                GenFamily::Depth => Family::Depth,
            };
            let text = gen::spec_text(family, n).map_err(|e| miette::miette!("{e}"))?;
            emit(&text, output.as_deref())
        }
    }
}

/// Parses, decomposes and solves a grid spec.
fn solved(
    file: &Path,
    gamma: f64,
) -> miette::Result<(dvgc::Dvg, dvgc::solve::GridProblem, dvgc::solve::Solution)> {
    let source = read_source(file)?;
    let (spec, dvg) = spec_to_dvg(&source).map_err(Report::new)?;
    let problem = dvgc::solve::GridProblem::from_spec(&spec)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot solve `{}`", file.display()))?;
    let sol = dvgc::solve::solve(&dvg, &problem, gamma).into_diagnostic()?;
    Ok((dvg, problem, sol))
}

fn start_state(problem: &dvgc::solve::GridProblem, (r, c): (usize, usize)) -> miette::Result<u32> {
    problem.world.state_at(r, c).ok_or_else(|| {
        miette::miette!(
            "{r},{c} is not a free cell of the map ({} rows, {} columns, counting from 0)",
            problem.world.map.rows,
            problem.world.map.cols
        )
    })
}

fn rollout(file: &Path, from: (usize, usize), steps: usize, gamma: f64) -> miette::Result<()> {
    let (dvg, problem, sol) = solved(file, gamma)?;
    let start = start_state(&problem, from)?;
    let flat = dvg
        .lower()
        .ok_or_else(|| miette::miette!("the DVG is too large for the runtime's 16-bit tables"))?;
    let r = dvgc::solve::policy::rollout(&dvg, &flat, &problem, &sol, start, steps)
        .map_err(|f| miette::miette!("the executive faulted: {f:?}"))?;
    println!(
        "{:>5}  {:>9}  {:<6}  {:<6}  node formula",
        "step", "cell", "node", "action"
    );
    for (t, &s) in r.states.iter().enumerate() {
        let (row, col) = problem.world.position(s);
        let node = r.nodes[t].map_or("done".to_string(), |n| format!("n{n}"));
        let formula = r.nodes[t].map_or(String::new(), |n| {
            dvg.arena.print(dvg.nodes[usize::from(n)].formula)
        });
        let action = dvg_sim::grid::ACTIONS[usize::from(r.actions[t])].name();
        let mark = if r.loop_start == Some(t) {
            "  <- loop starts"
        } else {
            ""
        };
        println!(
            "{t:>5}  {:>9}  {node:<6}  {action:<6}  {formula}{mark}",
            format!("{row},{col}")
        );
    }
    let v = sol.root_values(&dvg)[start as usize];
    match (r.loop_start, r.robustness) {
        (Some(l), Some(rho)) => println!(
            "the trajectory repeats from step {l} (period {}); robustness {rho} (V* = {v})",
            r.states.len() - l
        ),
        _ => println!("no loop within {steps} steps; V* = {v}"),
    }
    Ok(())
}

fn solve(
    file: &Path,
    gamma: f64,
    json: bool,
    plot: Option<&Path>,
    from: Option<(usize, usize)>,
) -> miette::Result<()> {
    let (dvg, problem, sol) = solved(file, gamma)?;
    for n in &dvg.nodes {
        eprintln!(
            "{:>5} {:<16} {:>6} sweeps  {}",
            n.id.to_string(),
            n.kind.name(),
            sol.sweeps[n.id.index()],
            dvg.arena.print(n.formula)
        );
    }
    for (g, outer) in sol.outer_iterations.iter().enumerate() {
        eprintln!("loop group {g}: {outer} outer iterations");
    }
    if json {
        let doc = dvgc::solve::report::solution_json(&dvg, &problem, &sol);
        println!("{}", serde_json::to_string_pretty(&doc).into_diagnostic()?);
    } else {
        print!("{}", dvgc::solve::report::value_table(&dvg, &problem, &sol));
    }
    if let Some(dir) = plot {
        let start = match from {
            Some(cell) => Some(start_state(&problem, cell)?),
            None => None,
        };
        let written = dvgc::solve::plot::write_all(dir, &dvg, &problem, &sol, start)
            .into_diagnostic()
            .wrap_err_with(|| format!("cannot write plots to `{}`", dir.display()))?;
        for p in written {
            eprintln!("wrote {}", p.display());
        }
    }
    Ok(())
}

fn compile(
    file: &Path,
    output: Option<PathBuf>,
    gamma: f64,
    checkpoint: Option<PathBuf>,
    random_seed: Option<u64>,
) -> miette::Result<()> {
    let source = read_source(file)?;
    let (spec, dvg) = spec_to_dvg(&source).map_err(Report::new)?;
    let continuous = !matches!(spec.env.kind, dvgc::spec::EnvKind::Grid(_));
    if let (true, Some(path)) = (continuous, &checkpoint) {
        let ck = read_checkpoint(path, &spec, &dvg)?;
        let policy = dvg_train::export(&spec, &dvg, &ck)
            .into_diagnostic()
            .wrap_err_with(|| format!("`{}`", path.display()))?;
        let blob = dvgc::blob::networks::network_blob(&spec, &dvg, &policy).into_diagnostic()?;
        let out = output.unwrap_or_else(|| default_blob_path(file));
        write_blob(&out, &blob)?;
        println!(
            "wrote {} ({} bytes): {} nodes, networks from `{}` ({} env steps of training), {} parameters",
            out.display(),
            blob.len(),
            dvg.nodes.len(),
            path.display(),
            ck.env_steps,
            policy.actor.parameters() + policy.critic.parameters()
        );
        return Ok(());
    }
    if !continuous && checkpoint.is_some() {
        return Err(miette::miette!(
            help = "grid specs are solved exactly by dynamic programming; drop `--policy`",
            "`{}` is a grid spec: it takes no trained policy",
            file.display()
        ));
    }
    if continuous {
        let Some(seed) = random_seed else {
            return Err(miette::miette!(
                help = "train one with `dvgc train FILE` and pass `--policy DIR/checkpoint.json`, or `--init random --seed S` to exercise the pipeline with seeded networks",
                "`{}` uses `env {}`: compiling it needs networks",
                file.display(),
                spec.env.name
            ));
        };
        let policy = dvgc::blob::networks::random_policy(&spec, &dvg, seed).into_diagnostic()?;
        let blob = dvgc::blob::networks::network_blob(&spec, &dvg, &policy).into_diagnostic()?;
        let out = output.unwrap_or_else(|| default_blob_path(file));
        write_blob(&out, &blob)?;
        println!(
            "wrote {} ({} bytes): {} nodes, random networks (seed {seed}), {} parameters",
            out.display(),
            blob.len(),
            dvg.nodes.len(),
            policy.actor.parameters() + policy.critic.parameters()
        );
        return Ok(());
    }
    let problem = dvgc::solve::GridProblem::from_spec(&spec).into_diagnostic()?;
    let sol = dvgc::solve::solve(&dvg, &problem, gamma).into_diagnostic()?;
    let blob = dvgc::blob::grid_blob(&spec, &dvg, &problem, &sol).into_diagnostic()?;
    let out = output.unwrap_or_else(|| {
        let stem = file
            .file_stem()
            .map_or("spec".into(), |s| s.to_string_lossy().into_owned());
        PathBuf::from("out").join(format!("{stem}.dvgb"))
    });
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .into_diagnostic()
            .wrap_err_with(|| format!("cannot create `{}`", dir.display()))?;
    }
    std::fs::write(&out, &blob)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot write `{}`", out.display()))?;
    println!(
        "wrote {} ({} bytes): {} nodes, {} states, gamma {gamma}; V*[spec] from {} to {}",
        out.display(),
        blob.len(),
        dvg.nodes.len(),
        problem.num_states(),
        sol.root_values(&dvg)
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min),
        sol.root_values(&dvg)
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max),
    );
    Ok(())
}

fn default_blob_path(file: &Path) -> PathBuf {
    let stem = file
        .file_stem()
        .map_or("spec".into(), |s| s.to_string_lossy().into_owned());
    PathBuf::from("out").join(format!("{stem}.dvgb"))
}

fn write_blob(out: &Path, blob: &[u8]) -> miette::Result<()> {
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .into_diagnostic()
            .wrap_err_with(|| format!("cannot create `{}`", dir.display()))?;
    }
    std::fs::write(out, blob)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot write `{}`", out.display()))
}

fn inspect(path: &Path) -> miette::Result<()> {
    let bytes = std::fs::read(path)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot read blob `{}`", path.display()))?;
    print!("{}", dvgc::blob::inspect::describe(&bytes));
    dvg_runtime::blob::Blob::parse(&bytes)
        .map(|_| ())
        .map_err(|e| miette::miette!("`{}` is not a valid blob: {e:?}", path.display()))
}

struct Bar(indicatif::ProgressBar, PathBuf);

impl dvg_train::Progress for Bar {
    fn checkpoint(&mut self, ck: &dvg_train::Checkpoint) {
        let p = self.1.join(format!("checkpoint_{:010}.json", ck.env_steps));
        let written = ck
            .to_json()
            .map_err(|e| e.to_string())
            .and_then(|text| std::fs::write(&p, text).map_err(|e| e.to_string()));
        if let Err(e) = written {
            self.0
                .println(format!("cannot write `{}`: {e}", p.display()));
        }
    }

    fn iteration(&mut self, p: &dvg_train::CurvePoint, per_node: &[f64]) {
        self.0.set_position(p.env_steps);
        let losses: Vec<String> = per_node.iter().map(|l| format!("{l:.3}")).collect();
        let shown = if losses.len() > 8 {
            format!("{} … ({} nodes)", losses[..8].join(" "), losses.len())
        } else {
            losses.join(" ")
        };
        let succ = p
            .success_rate
            .map(|s| format!(" | success {:.0} %", 100.0 * s))
            .unwrap_or_default();
        if p.success_rate.is_some() {
            self.0.println(format!(
                "{:>12} steps: success {:.1} %, crash rate {:.3}, value loss {:.4}",
                p.env_steps,
                100.0 * p.success_rate.unwrap_or(0.0),
                p.crash_rate,
                p.value_loss
            ));
        }
        self.0.set_message(format!(
            "{:.0} steps/s{succ} | loss/node {shown}",
            p.env_steps as f64 / p.wall_s.max(1e-9)
        ));
    }
}

fn train(
    file: &Path,
    steps: Option<u64>,
    seed: Option<u64>,
    out: Option<PathBuf>,
    config: Option<PathBuf>,
    algo: Option<String>,
) -> miette::Result<()> {
    use dvg_train::{Algo, Config};
    let source = read_source(file)?;
    let (spec, dvg) = spec_to_dvg(&source).map_err(Report::new)?;
    let mut cfg = match &config {
        Some(p) => {
            let text = std::fs::read_to_string(p)
                .into_diagnostic()
                .wrap_err_with(|| format!("cannot read config `{}`", p.display()))?;
            Config::from_toml(&text)
                .into_diagnostic()
                .wrap_err_with(|| format!("in `{}`", p.display()))?
        }
        None => Config::default(),
    };
    if let Some(s) = steps {
        cfg.steps = s;
    }
    if let Some(s) = seed {
        cfg.seed = s;
    }
    if let Some(a) = algo {
        cfg.algo = if a == "ppo" { Algo::Ppo } else { Algo::Vdppo };
    }
    cfg.check().into_diagnostic()?;
    let algo_name = match cfg.algo {
        Algo::Vdppo => "vdppo",
        Algo::Ppo => "ppo",
    };
    let stem = file
        .file_stem()
        .map_or("spec".into(), |s| s.to_string_lossy().into_owned());
    let dir = out
        .unwrap_or_else(|| PathBuf::from("out").join(format!("{stem}-{algo_name}-s{}", cfg.seed)));
    std::fs::create_dir_all(&dir)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot create `{}`", dir.display()))?;
    eprintln!(
        "training {algo_name} on `{}`: {} nodes, {} env steps, {} envs × {} steps per iteration, {} threads",
        file.display(),
        dvg.nodes.len(),
        cfg.steps,
        cfg.envs,
        cfg.rollout,
        cfg.threads
    );
    let pb = indicatif::ProgressBar::new(cfg.steps);
    pb.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:30}] {human_pos}/{human_len} {msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
        .progress_chars("=> "),
    );
    let mut bar = Bar(pb, dir.clone());
    let trained = dvg_train::train(&spec, &dvg, &cfg, &mut bar).into_diagnostic()?;
    bar.0.finish_and_clear();
    let write = |name: &str, text: &str| -> miette::Result<PathBuf> {
        let p = dir.join(name);
        std::fs::write(&p, text)
            .into_diagnostic()
            .wrap_err_with(|| format!("cannot write `{}`", p.display()))?;
        Ok(p)
    };
    let ck = write(
        "checkpoint.json",
        &trained.checkpoint.to_json().into_diagnostic()?,
    )?;
    write(
        "curve.json",
        &serde_json::to_string_pretty(&trained.curve).into_diagnostic()?,
    )?;
    dvg_train::plot::curve(&dir.join("curve.png"), &stem, &trained.curve).into_diagnostic()?;
    let report = dvg_train::eval::evaluate(
        &spec,
        &dvg,
        &trained.checkpoint,
        256,
        dvg_train::eval::EVAL_SEED,
        cfg.threads,
    )
    .into_diagnostic()?;
    write(
        "eval.json",
        &serde_json::to_string_pretty(&report).into_diagnostic()?,
    )?;
    dvg_train::plot::histogram(&dir.join("robustness.png"), &stem, &report).into_diagnostic()?;
    println!(
        "trained {} env steps in {:.1} s ({:.0} steps/s); success {:.1} % on 256 initial conditions",
        trained.checkpoint.env_steps,
        trained.wall_s,
        trained.env_steps_per_s,
        100.0 * report.success_rate
    );
    println!(
        "wrote {} (and curve.json, curve.png, eval.json, robustness.png)",
        ck.display()
    );
    Ok(())
}

fn read_checkpoint(
    path: &Path,
    spec: &dvgc::Spec,
    dvg: &dvgc::Dvg,
) -> miette::Result<dvg_train::Checkpoint> {
    let text = std::fs::read_to_string(path)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot read checkpoint `{}`", path.display()))?;
    dvg_train::Checkpoint::from_json(&text, spec, dvg)
        .into_diagnostic()
        .wrap_err_with(|| format!("`{}`", path.display()))
}

#[allow(clippy::too_many_arguments)]
fn eval(
    file: &Path,
    policy: &Path,
    episodes: usize,
    seed: u64,
    json: bool,
    [plot, paths, values]: [Option<PathBuf>; 3],
    int8: bool,
) -> miette::Result<()> {
    if episodes == 0 {
        return Err(miette::miette!(
            help = "pass e.g. `--episodes 256`",
            "`--episodes` must be at least 1"
        ));
    }
    let source = read_source(file)?;
    let (spec, dvg) = spec_to_dvg(&source).map_err(Report::new)?;
    let ck = read_checkpoint(policy, &spec, &dvg)?;
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    let r = if int8 {
        dvg_train::eval::evaluate_int8(&spec, &dvg, &ck, episodes, seed, threads)
    } else {
        dvg_train::eval::evaluate(&spec, &dvg, &ck, episodes, seed, threads)
    }
    .into_diagnostic()?;
    if let Some(p) = &plot {
        dvg_train::plot::histogram(p, &file.display().to_string(), &r).into_diagnostic()?;
    }
    let centres = match spec.env.kind {
        dvgc::spec::EnvKind::DoubleInt { targets, .. } => {
            dvg_sim::double_int::target_centres(targets)
        }
        _ => Vec::new(),
    };
    if let Some(p) = &paths {
        dvg_train::plot::paths(p, &file.display().to_string(), &r, &centres, 16)
            .into_diagnostic()?;
    }
    if let Some(p) = &values {
        let maps = dvg_train::eval::value_maps(&spec, &dvg, &ck, 60).into_diagnostic()?;
        dvg_train::plot::values(p, &file.display().to_string(), &maps, &centres)
            .into_diagnostic()?;
    }
    if json {
        println!("{}", serde_json::to_string_pretty(&r).into_diagnostic()?);
        return Ok(());
    }
    println!(
        "{:?} policy trained for {} env steps ({}); {} initial conditions (seed {seed}), horizon {}",
        r.algo,
        r.trained_env_steps,
        if int8 { "int8 blob through the runtime" } else { "float networks through the executive" },
        r.episodes,
        r.horizon
    );
    println!(
        "success rate {:.1} %   mean robustness {:.3}   terminated {}   mean length {:.1}",
        100.0 * r.success_rate,
        r.mean_robustness,
        r.terminated,
        r.mean_length
    );
    println!("satisfaction per conjunct:");
    for c in &r.conjuncts {
        println!("  {:>6.1} %  {}", 100.0 * c.satisfaction_rate, c.formula);
    }
    println!("robustness histogram:");
    let top = r
        .histogram
        .iter()
        .map(|b| b.count)
        .max()
        .unwrap_or(1)
        .max(1);
    for b in &r.histogram {
        println!(
            "  [{:+.1}, {:+.1})  {:>4}  {}",
            b.lo,
            b.hi,
            b.count,
            "#".repeat(b.count * 40 / top)
        );
    }
    Ok(())
}
