//! `host-link`: the team's state to its drones (`run`), the whole team in
//! closed loop on this machine (`sim`), one simulated drone on UDP for
//! cflib (`drone`), and team keys (`keygen`). docs/host-link.md.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use clap::{Parser, Subcommand};
use miette::{IntoDiagnostic, WrapErr};

use host_link::config::Team;
use host_link::stream::{new_key_text, read_key};
use host_link::team_sim::{Settings, TeamSim};
use host_link::transport::sim::Faults;

#[derive(Parser)]
#[command(
    name = "host-link",
    version,
    about = "Streams the team's state to radio-connected Crazyflies, and flies the whole team in simulation"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Write a fresh team key file (`ID:HEX`) for the team config and
    /// `dvgc firmware --key-file`.
    Keygen {
        #[arg(long)]
        out: PathBuf,
        /// Key id, 0-15 (on air in every packet, for rotating keys).
        #[arg(long, default_value_t = 0)]
        id: u8,
        /// Replace an existing file.
        #[arg(long)]
        force: bool,
    },
    /// Fly the team: reports in, team state out, over the team's radios.
    Run {
        #[arg(long)]
        team: PathBuf,
        /// The blob (default: the team config's `blob`).
        #[arg(long)]
        blob: Option<PathBuf>,
        /// Stop after this many seconds (the drones then land).
        #[arg(long)]
        seconds: Option<f64>,
    },
    /// The whole team in closed loop here: simulator, simulated radio,
    /// and every drone's own app code.
    Sim {
        #[arg(long)]
        team: PathBuf,
        #[arg(long)]
        blob: Option<PathBuf>,
        /// Initial states (the evaluation's, as `dvgc eval`).
        #[arg(long, default_value_t = 64)]
        episodes: usize,
        /// The initial states' seed (default: `dvgc eval`'s, so the two
        /// commands fly the same starts).
        #[arg(long, default_value_t = dvg_train::eval::EVAL_SEED)]
        seed: u64,
        /// Chance a packet is lost, per packet and drone.
        #[arg(long, default_value_t = 0.0)]
        loss: f64,
        #[arg(long, default_value_t = 0)]
        latency_ms: u64,
        #[arg(long, default_value_t = 0)]
        jitter_ms: u64,
        /// Chance a packet arrives twice.
        #[arg(long, default_value_t = 0.0)]
        duplicate: f64,
        /// Outages, `START_MS:END_MS` from the start of each episode.
        #[arg(long, value_parser = parse_outage)]
        outage: Vec<(u64, u64)>,
        /// The radio's packets per second (0: unlimited).
        #[arg(long, default_value_t = 0)]
        packets_per_s: u32,
        /// The radio's fault seed.
        #[arg(long, default_value_t = 1)]
        radio_seed: u64,
        #[arg(long, default_value_t = 2)]
        threads: usize,
        /// Write the report here (JSON).
        #[arg(long)]
        json: Option<PathBuf>,
        /// Draw the first paths, coloured by node, to this PNG.
        #[arg(long)]
        png: Option<PathBuf>,
    },
    /// Serve one simulated drone (the app's code) on a UDP socket, as
    /// cflib's udp driver expects (`udp://HOST:PORT`).
    Drone {
        #[arg(long)]
        blob: PathBuf,
        #[arg(long)]
        key_file: PathBuf,
        #[arg(long, default_value = "127.0.0.1:19850")]
        udp: std::net::SocketAddr,
        #[arg(long, default_value_t = 0)]
        agent: u8,
        #[arg(long, default_value_t = 0.3)]
        speed: f32,
        /// Serve this many seconds.
        #[arg(long, default_value_t = 10.0)]
        seconds: f64,
    },
}

fn parse_outage(s: &str) -> Result<(u64, u64), String> {
    let (a, b) = s
        .split_once(':')
        .ok_or("expected START_MS:END_MS, e.g. 3000:3200")?;
    let a: u64 = a
        .parse()
        .map_err(|_| format!("`{a}` is not a number of ms"))?;
    let b: u64 = b
        .parse()
        .map_err(|_| format!("`{b}` is not a number of ms"))?;
    if b <= a {
        return Err(format!("the outage ends ({b}) before it starts ({a})"));
    }
    Ok((a, b))
}

fn read(path: &Path, what: &str) -> miette::Result<Vec<u8>> {
    std::fs::read(path)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot read {what} `{}`", path.display()))
}

/// The team config, its spec's task and DVG, and the blob.
fn load(
    team: &Path,
    blob: Option<PathBuf>,
) -> miette::Result<(Team, dvgc::dvg::Dvg, dvg_train::task::Task, Vec<u8>)> {
    let team = Team::load(team).map_err(|e| miette::miette!("{e}"))?;
    let text = std::fs::read_to_string(&team.spec)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot read the team's spec `{}`", team.spec.display()))?;
    let source = dvgc::Source::new(team.spec.display().to_string(), text);
    let (spec, dvg) = dvgc::spec_to_dvg(&source).map_err(|e| miette::miette!("{}", e.render()))?;
    let task = dvg_train::task::Task::new(&spec, &dvg).map_err(|e| miette::miette!("{e}"))?;
    let blob_path = blob.or_else(|| team.blob.clone()).ok_or_else(|| {
        miette::miette!(
            help = "pass --blob FILE or set `blob` in [team]",
            "no blob to fly"
        )
    })?;
    let bytes = read(&blob_path, "the blob")?;
    Ok((team, dvg, task, bytes))
}

fn main() -> miette::Result<()> {
    match Cli::parse().command {
        Command::Keygen { out, id, force } => {
            if id > 15 {
                return Err(miette::miette!("--id must be 0-15"));
            }
            if out.exists() && !force {
                return Err(miette::miette!(
                    help = "every drone built with the old key would stop listening; pass --force to replace it",
                    "`{}` exists",
                    out.display()
                ));
            }
            let text = new_key_text(id)
                .into_diagnostic()
                .wrap_err("cannot read /dev/urandom")?;
            std::fs::write(&out, text).into_diagnostic()?;
            println!("wrote team key id {id} to {}: name it in the team config (`key_file`) and build each drone with `dvgc firmware --key-file {}`", out.display(), out.display());
        }
        Command::Run {
            team,
            blob,
            seconds,
        } => {
            let (team, _, task, bytes) = load(&team, blob)?;
            let r = host_link::fly::run(&team, &task, &bytes, seconds)
                .map_err(|e| miette::miette!("{e}"))?;
            println!("{}", serde_json::to_string_pretty(&r).into_diagnostic()?);
        }
        Command::Sim {
            team,
            blob,
            episodes,
            seed,
            loss,
            latency_ms,
            jitter_ms,
            duplicate,
            outage,
            packets_per_s,
            radio_seed,
            threads,
            json,
            png,
        } => {
            let (team, dvg, task, bytes) = load(&team, blob)?;
            if !(0.0..=1.0).contains(&loss) || !(0.0..=1.0).contains(&duplicate) {
                return Err(miette::miette!(
                    "--loss and --duplicate are chances from 0 to 1"
                ));
            }
            let key = read_key(&team.key_file).map_err(|e| miette::miette!("{e}"))?;
            let sim = TeamSim::new(&team, &task, &dvg, &bytes, key)
                .map_err(|e| miette::miette!("{e}"))?;
            let faults = Faults {
                loss,
                latency_ms,
                jitter_ms,
                duplicate,
                outages: outage,
                packets_per_s,
                seed: radio_seed,
            };
            let bar = indicatif::ProgressBar::new(episodes as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} episodes {elapsed}")
                    .into_diagnostic()?,
            );
            let done = AtomicU64::new(0);
            let r = sim
                .run(
                    &Settings {
                        episodes,
                        seed,
                        faults,
                        threads,
                    },
                    &|| {
                        bar.set_position(done.fetch_add(1, Ordering::Relaxed) + 1);
                    },
                )
                .map_err(|e| miette::miette!("{e}"))?;
            bar.finish_and_clear();
            println!(
                "{} episodes, {} ms per step: success {:.1} %, team in step on {:.1} % of steps, longest time a drone flew another node than the team's {} ms",
                r.eval.episodes,
                r.period_ms,
                100.0 * r.eval.success_rate,
                100.0 * r.steps_in_step as f64 / r.steps.max(1) as f64,
                r.longest_disagreement_ms
            );
            println!(
                "radio: {} packets sent, {} copies lost, {} duplicated; drones: {}",
                r.radio.sent,
                r.radio.lost,
                r.radio.duplicated,
                r.drones
                    .iter()
                    .map(|d| format!(
                        "agent {} {} frames, {} hovers, {} landings",
                        d.agent, d.frames, d.hovers, d.landings
                    ))
                    .collect::<Vec<_>>()
                    .join("; ")
            );
            if let Some(p) = json {
                let text = serde_json::to_string_pretty(&r).into_diagnostic()?;
                std::fs::write(&p, text)
                    .into_diagnostic()
                    .wrap_err_with(|| format!("cannot write `{}`", p.display()))?;
                println!("wrote {}", p.display());
            }
            if let Some(p) = png {
                dvg_train::plot::paths(
                    &p,
                    &format!("host-link sim: {}", team.path.display()),
                    &r.eval,
                    &task.env,
                    16,
                )
                .map_err(|e| miette::miette!("{e}"))?;
                println!("wrote {}", p.display());
            }
        }
        Command::Drone {
            blob,
            key_file,
            udp,
            agent,
            speed,
            seconds,
        } => {
            let bytes = read(&blob, "the blob")?;
            let key = read_key(&key_file).map_err(|e| miette::miette!("{e}"))?;
            let app = dvg_app::App::new(&bytes, agent, speed, 0.5, key)
                .map_err(|e| miette::miette!("the app refused the blob: {e:?}"))?;
            let mut drone = host_link::transport::udp::UdpDrone::bind(udp, app)
                .map_err(|e| miette::miette!("{e}"))?;
            println!(
                "drone agent {agent} on udp://{}",
                drone.local_addr().map_err(|e| miette::miette!("{e}"))?
            );
            let t0 = std::time::Instant::now();
            let now = || t0.elapsed().as_millis() as u32;
            let frames = drone
                .serve(&now, (seconds * 1000.0) as u32)
                .map_err(|e| miette::miette!("{e}"))?;
            let s = drone.app.stats;
            println!(
                "{frames} frames; refused: {} forged, {} replays, {} malformed",
                s.forged, s.replays, s.dropped
            );
        }
    }
    Ok(())
}
