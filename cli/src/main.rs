//! The `dvgc` command line: argument parsing and dispatch. Each command's
//! work is in its module: [`compile`] (compile, inspect), [`grid`] (solve,
//! rollout), [`learn`] (train, eval), [`firmware`].

mod compile;
mod firmware;
mod grid;
mod learn;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use miette::{IntoDiagnostic, Report, WrapErr};

use dvgc::gen::{self, Family};
use dvgc::{spec_to_dvg, Source};

/// mimalloc instead of the system allocator: training allocates and frees
/// megabyte buffers on every minibatch (an LSTM's tape, sgemm's packing
/// buffers), and glibc hands the memory of its threads' arenas back to
/// the kernel as they are freed, so the next minibatch faults it in again
/// (18 % of a PPO-LSTM run in page faults). Measured in
/// bench/results/training_kernels.json (`allocator`).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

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
        /// Seeded random networks for a continuous spec, to exercise the
        /// pipeline without training.
        #[arg(long, value_enum)]
        init: Option<Init>,
        /// Seed of `--init random`.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// A runtime safety filter: while the Avoid node's Value is below
        /// this margin, the drone acts the Avoid node's policy
        /// (docs/blob-format.md).
        #[arg(long, allow_negative_numbers = true)]
        safety_margin: Option<f32>,
        /// Where the filter lets go again (default: the margin + 0.05).
        #[arg(long, requires = "safety_margin", allow_negative_numbers = true)]
        safety_release: Option<f32>,
        /// The Avoid node the filter watches (default: the DVG's guard, the
        /// node of the spec's safety obligations; `dvgc dvg` names it).
        #[arg(long, requires = "safety_margin")]
        safety_node: Option<usize>,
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
        /// The learner (default: the config's, VDPPO).
        #[arg(long, value_enum)]
        algo: Option<AlgoArg>,
        /// Go on from DIR/snapshot.json (written after every validation)
        /// where a stopped run left off, with the settings it trained with;
        /// `--steps` may raise the budget. The result is the one the run
        /// would have had uninterrupted.
        #[arg(long)]
        resume: bool,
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
        /// With --int8: fly the blob with a runtime safety filter at this
        /// margin (as `dvgc compile --safety-margin`); with --guard: the
        /// guard's margin.
        #[arg(long, allow_negative_numbers = true)]
        safety_margin: Option<f32>,
        /// Fly this VDPPO checkpoint, trained on --guard-spec (the task's
        /// safety obligations alone, say), as the safety filter over the
        /// float policy: its Avoid node's policy acts while that node's
        /// Value is below --safety-margin.
        #[arg(long, requires_all = ["guard_spec", "safety_margin"], conflicts_with = "int8")]
        guard: Option<PathBuf>,
        /// The `.tl` file the --guard checkpoint was trained on.
        #[arg(long, requires = "guard")]
        guard_spec: Option<PathBuf>,
        /// Where the filter lets go again (default: the margin + 0.05).
        #[arg(long, requires = "safety_margin", allow_negative_numbers = true)]
        safety_release: Option<f32>,
        /// Draw the first 16 paths (coloured by node) to this PNG.
        #[arg(long)]
        paths: Option<PathBuf>,
        /// With --paths: draw the first 16 episodes that fail the spec
        /// instead (to see how they fail).
        #[arg(long, requires = "paths")]
        failures: bool,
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
        /// The team key file (`ID:HEX`, from `host-link keygen`; the team
        /// config names the same file). Without it the published
        /// development key is built in and anyone can command the drone.
        #[arg(long, value_name = "FILE")]
        key_file: Option<PathBuf>,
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
    /// Write a benchmark spec: N goals in any order (breadth), a chain (depth),
    /// or N agents and N goals without collisions (agents).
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
    /// N goals in any order.
    Breadth,
    /// N goals in a chain.
    Depth,
    /// N agents, N goals in any order, no collisions.
    Agents,
}

impl From<GenFamily> for Family {
    fn from(f: GenFamily) -> Self {
        match f {
            GenFamily::Breadth => Family::Breadth,
            GenFamily::Depth => Family::Depth,
            GenFamily::Agents => Family::Agents,
        }
    }
}

#[derive(Clone, Copy, ValueEnum)]
enum Init {
    /// Seeded random networks (`--seed`).
    Random,
}

#[derive(Clone, Copy, ValueEnum)]
enum AlgoArg {
    /// One actor and critic over all DVG nodes, Bellman targets per node.
    Vdppo,
    /// The baseline: one policy, the spec's robustness as reward.
    Ppo,
    /// The LCRL baseline: one policy on the product with the spec's Büchi
    /// automaton, paid on accepting transitions.
    Lcrl,
    /// The PPO-LSTM baseline: PPO's reward, a recurrent trunk.
    PpoLstm,
}

impl From<AlgoArg> for dvg_train::Algo {
    fn from(a: AlgoArg) -> Self {
        match a {
            AlgoArg::Vdppo => dvg_train::Algo::Vdppo,
            AlgoArg::Ppo => dvg_train::Algo::Ppo,
            AlgoArg::Lcrl => dvg_train::Algo::Lcrl,
            AlgoArg::PpoLstm => dvg_train::Algo::PpoLstm,
        }
    }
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

/// A file's name without its extension (`spec` when it has none).
fn stem(file: &Path) -> String {
    file.file_stem()
        .map_or("spec".into(), |s| s.to_string_lossy().into_owned())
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
            safety_margin,
            safety_release,
            safety_node,
        } => {
            let networks = match (policy, init) {
                (Some(path), _) => Some(compile::Networks::Trained(path)),
                (None, Some(Init::Random)) => Some(compile::Networks::Random(seed)),
                (None, None) => None,
            };
            let safety = safety_margin.map(|m| compile::Safety {
                node: safety_node,
                engage_below: m,
                release_at: safety_release.unwrap_or(m + 0.05),
            });
            compile::compile(&file, output, gamma, networks, safety)
        }
        Command::Inspect { blob } => compile::inspect(&blob),
        Command::Train {
            file,
            steps,
            seed,
            out,
            config,
            algo,
            resume,
        } => learn::train(
            &file,
            learn::Budget { steps, seed },
            out,
            config,
            algo.map(Into::into),
            resume,
        ),
        Command::Eval {
            file,
            policy,
            episodes,
            seed,
            json,
            plot,
            int8,
            safety_margin,
            safety_release,
            guard,
            guard_spec,
            paths,
            failures,
            values,
        } => learn::eval(
            &file,
            &policy,
            episodes,
            seed,
            json,
            [plot, paths, values],
            failures,
            int8,
            safety_margin.map(|m| (m, safety_release.unwrap_or(m + 0.05))),
            guard_spec.zip(guard),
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
            key_file,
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
            key_file,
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
        } => grid::solve(&file, gamma, json, plot.as_deref(), from),
        Command::Rollout {
            file,
            from,
            steps,
            gamma,
        } => grid::rollout(&file, from, steps, gamma),
        Command::Gen { family, n, output } => {
            let text = gen::spec_text(family.into(), n).into_diagnostic()?;
            emit(&text, output.as_deref())
        }
    }
}
