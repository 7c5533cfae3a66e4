//! The whole team in closed loop on the host (`host-link sim`): the
//! simulator's dynamics, host-link's streamer, the simulated radio, and
//! one simulated drone per Crazyflie agent running the app's own code
//! (`dvg_app::App`: tag check, reassembly, watchdog, runtime step,
//! supervisor, report); host-run agents are stepped by the host's own
//! runtime, as on a real team.
//!
//! Each control step (the simulator's `DT`, 200 ms for the double
//! integrator) the host reads the team's state — here from the simulator,
//! standing in for the Lighthouse estimates the drones report — steps its
//! runtime on the state as the drones will see it (fixed point, mm),
//! sends the frame with its node before the step as the hint, and then
//! the step's milliseconds run: packets arrive through the radio, every
//! drone's app takes them as its task loop would (ticking every 10 ms when
//! none came), and the drones' reports come back. At the end of the step
//! each drone's standing command is what its agent does: a velocity of
//! the action lattice flies that action, anything else (waiting, hovering,
//! landing, landed) holds still. The spec's robustness on the trace is
//! scored as `dvgc eval` scores it.

use dvg_app::{App, DvgCommand, DvgEstimate, DVG_FLY};
use dvg_frame::report::ReportReader;
use dvg_frame::{from_fixed, to_fixed, Key};
use dvg_runtime::Runtime;
use dvg_train::eval::{summarise, EvalReport, Path, Summary};
use dvg_train::task::Task;
use dvg_train::Algo;
use dvgc::dvg::Dvg;
use serde::Serialize;

use crate::config::{Robot, Team};
use crate::stream::{Counter, Streamer};
use crate::transport::sim::{Faults, RadioStats, SimRadio};
use crate::transport::Transport;

/// The app task's loop period without packets (glue/app_main.c).
const APP_LOOP_MS: u64 = 10;
/// Packets the app takes per millisecond when its queue holds several.
const APP_PACKETS_PER_MS: usize = 4;
/// The height the simulated drones fly at, m.
const HEIGHT: f32 = 0.5;

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("the blob: {0:?}")]
    Blob(dvg_runtime::blob::BlobError),
    #[error("agent {0}: the app refused to start: {1:?}")]
    App(u8, dvg_app::AppError),
    #[error("{0}")]
    Task(#[from] dvg_train::TrainError),
    #[error("{0}")]
    Stream(#[from] crate::stream::StreamError),
    #[error("{0}")]
    Config(#[from] crate::config::ConfigError),
    #[error("{0}")]
    Link(#[from] crate::transport::LinkError),
    #[error("the blob's state has {blob} numbers but the spec's simulator writes {spec}: compile the blob from this spec")]
    Layout { blob: usize, spec: usize },
    #[error("agent {agent}: the drone commanded ({vx}, {vy}) m/s, which is not a point of the action lattice at {speed} m/s")]
    OffLattice {
        agent: u8,
        vx: f32,
        vy: f32,
        speed: f32,
    },
}

/// How to run the simulation.
#[derive(Clone, Debug)]
pub struct Settings {
    pub episodes: usize,
    /// The initial states' seed (the same as `dvgc eval --seed`).
    pub seed: u64,
    pub faults: Faults,
    pub threads: usize,
}

/// One drone's record over a run.
#[derive(Clone, Debug, Default, Serialize)]
pub struct DroneRecord {
    pub agent: u8,
    pub frames: u64,
    pub dropped: u64,
    pub forged: u64,
    pub replays: u64,
    pub syncs: u64,
    pub hovers: u64,
    pub landings: u64,
    pub overflows: u64,
    pub reports_read: u64,
    /// Longest time it flew a node other than the team's, ms.
    pub longest_disagreement_ms: u64,
    /// Steps on which it held still while the team flew.
    pub steps_not_flying: u64,
}

impl DroneRecord {
    /// Adds another episode's record of the same drone.
    fn add(&mut self, r: &DroneRecord) {
        self.frames += r.frames;
        self.dropped += r.dropped;
        self.forged += r.forged;
        self.replays += r.replays;
        self.syncs += r.syncs;
        self.hovers += r.hovers;
        self.landings += r.landings;
        self.overflows += r.overflows;
        self.reports_read += r.reports_read;
        self.steps_not_flying += r.steps_not_flying;
        self.longest_disagreement_ms = self.longest_disagreement_ms.max(r.longest_disagreement_ms);
    }
}

/// What a run gave.
#[derive(Clone, Debug, Serialize)]
pub struct SimReport {
    pub eval: EvalReport,
    pub faults: Faults,
    pub radio: RadioStats,
    pub drones: Vec<DroneRecord>,
    /// Over all episodes and drones, the longest time a flying drone
    /// acted in a node other than the team's, ms.
    pub longest_disagreement_ms: u64,
    /// Steps of all episodes, and those on which every drone flew the
    /// host runtime's own action (the team in step).
    pub steps: u64,
    pub steps_in_step: u64,
    pub period_ms: u64,
}

/// One episode's outcome.
struct Episode {
    /// The declared propositions' values per step.
    trace: Vec<f32>,
    len: usize,
    terminated: bool,
    path: Path,
    drones: Vec<DroneRecord>,
    radio: RadioStats,
    /// Steps, and those on which every drone flew the host's action.
    steps: u64,
    in_step: u64,
}

/// The team, the task and the blob, ready to simulate.
pub struct TeamSim<'a> {
    pub team: &'a Team,
    pub task: &'a Task,
    pub dvg: &'a Dvg,
    pub blob: &'a [u8],
    pub key: Key,
    pub period_ms: u64,
}

/// The action of `actions` whose command at `speed` is the velocity
/// `(vx, vy)` the drone flies, decoded through the one action table
/// (`dvg_runtime::actions`) the app itself used.
fn action_of(actions: dvg_runtime::actions::ActionSet, vx: f32, vy: f32, speed: f32) -> Option<u8> {
    (0..actions.count()).find(|&a| {
        actions.direction(a).is_some_and(|[x, y]| {
            (f32::from(x) * speed - vx).abs() < 1e-6 && (f32::from(y) * speed - vy).abs() < 1e-6
        })
    })
}

/// The state as it travels: each number in fixed point.
pub fn on_air(state: &[f32]) -> Vec<f32> {
    state.iter().map(|&v| from_fixed(to_fixed(v))).collect()
}

struct Drone<'a> {
    agent: u8,
    speed: f32,
    app: App<'a>,
    command: DvgCommand,
    reader: ReportReader,
    record: DroneRecord,
    disagree_since: Option<u64>,
}

impl<'a> TeamSim<'a> {
    pub fn new(
        team: &'a Team,
        task: &'a Task,
        dvg: &'a Dvg,
        blob: &'a [u8],
        key: Key,
    ) -> Result<Self, SimError> {
        let rt = Runtime::new(blob).map_err(SimError::Blob)?;
        let p = rt.blob().payload;
        team.check_agents(p.agents)?;
        if usize::from(p.state_dim) != task.dim {
            return Err(SimError::Layout {
                blob: usize::from(p.state_dim),
                spec: task.dim,
            });
        }
        let dt_ms = (dvg_sim::double_int::DT * 1000.0).round() as u64;
        let period_ms = team
            .rate_hz
            .map_or(dt_ms, |r| (1000.0 / r).round().max(1.0) as u64);
        Ok(TeamSim {
            team,
            task,
            dvg,
            blob,
            key,
            period_ms,
        })
    }

    /// Runs `settings.episodes` episodes from the evaluation's initial
    /// states; `progress` is called after each.
    pub fn run(
        &self,
        settings: &Settings,
        progress: &(dyn Fn() + Sync),
    ) -> Result<SimReport, SimError> {
        let start = self.task.env.initial(settings.episodes, settings.seed);
        let results = dvg_train::eval::par_episodes(settings.episodes, settings.threads, |e| {
            let r = self.episode(&start, e, settings);
            progress();
            r
        });
        let mut episodes = Vec::new();
        let mut drones: Vec<DroneRecord> = Vec::new();
        let mut radio = RadioStats::default();
        let (mut steps, mut in_step) = (0, 0);
        for r in results {
            let Episode {
                trace,
                len,
                terminated,
                path,
                drones: recs,
                radio: stats,
                steps: s,
                in_step: k,
            } = r?;
            episodes.push((trace, len, terminated, path));
            if drones.is_empty() {
                drones = recs
                    .iter()
                    .map(|r| DroneRecord {
                        agent: r.agent,
                        ..Default::default()
                    })
                    .collect();
            }
            for (d, r) in drones.iter_mut().zip(&recs) {
                d.add(r);
            }
            radio.add(&stats);
            steps += s;
            in_step += k;
        }
        let eval = summarise(
            Summary {
                dvg: self.dvg,
                aps: self.task.aps.len(),
                algo: Algo::Vdppo,
                env_steps: 0,
                horizon: self.task.env.eval_horizon(),
                seed: settings.seed,
            },
            episodes,
        );
        Ok(SimReport {
            eval,
            faults: settings.faults.clone(),
            radio,
            longest_disagreement_ms: drones
                .iter()
                .map(|d| d.longest_disagreement_ms)
                .max()
                .unwrap_or(0),
            drones,
            steps,
            steps_in_step: in_step,
            period_ms: self.period_ms,
        })
    }

    fn episode(
        &self,
        start: &dvg_sim::env::EnvBatch,
        e: usize,
        settings: &Settings,
    ) -> Result<Episode, SimError> {
        let task = self.task;
        let env = &task.env;
        let horizon = env.eval_horizon();
        let mut b = start.single(e);
        let mut host = Runtime::new(self.blob).map_err(SimError::Blob)?;
        let safe = host.blob().payload.safe_action;
        let action_set = host.blob().payload.actions;
        let mut drones = Vec::new();
        for a in &self.team.agents {
            if let Robot::Crazyflie { .. } = a.robot {
                let app = App::new(self.blob, a.index, a.speed, HEIGHT, self.key.clone())
                    .map_err(|err| SimError::App(a.index, err))?;
                drones.push(Drone {
                    agent: a.index,
                    speed: a.speed,
                    app,
                    command: DvgCommand::IDLE,
                    reader: ReportReader::new(self.key.clone()),
                    record: DroneRecord {
                        agent: a.index,
                        ..Default::default()
                    },
                    disagree_since: None,
                });
            }
        }
        let mut faults = settings.faults.clone();
        faults.seed = settings
            .faults
            .seed
            .wrapping_mul(0x9E37_79B9)
            .wrapping_add(e as u64);
        let mut radio = SimRadio::new(faults, drones.len());
        let mut streamer = Streamer::new(
            self.key.clone(),
            Counter::in_memory(1),
            self.team.repeats,
            self.team.sync_every_ms,
        );
        let agents = task.agents;
        let mut sig = vec![0.0f32; task.dim];
        let mut trace = Vec::new();
        let mut path = Path::default();
        let (mut steps, mut in_step) = (0u64, 0u64);
        let mut now: u64 = 0;
        let mut terminated = false;
        let mut len = horizon + 1;
        for t in 0..=horizon {
            env.signals(&b, 0, &mut sig);
            trace.extend(task.aps.iter().map(|p| dvg_runtime::vm::run(p, &sig)));
            path.positions.push(b.positions(0));
            path.others.push(b.others(0));
            if env.terminated(&b, 0) {
                path.nodes.push(None);
                terminated = true;
                len = t + 1;
                break;
            }
            if t == horizon {
                break;
            }
            // The host: its node before the step is the hint.
            let state = on_air(&sig);
            let hint = host
                .node()
                .and_then(|n| u8::try_from(n).ok())
                .unwrap_or(dvg_frame::state::NO_HINT);
            let step = match host.step(&state) {
                Ok(s) => s,
                Err(f) => f.safe,
            };
            path.nodes.push(step.node);
            let (packets, _) = streamer.step(now, hint, &state)?;
            for p in &packets {
                radio.broadcast(now, p)?;
            }
            // The step's milliseconds on every drone.
            for tau in now..now + self.period_ms {
                for (d, drone) in drones.iter_mut().enumerate() {
                    radio.advance(d, tau);
                    if radio.take_overflow(d) {
                        drone.app.note_overflow();
                    }
                    let mut took = 0;
                    while took < APP_PACKETS_PER_MS {
                        let Some(p) = radio.pop(d) else { break };
                        took += 1;
                        let c = drone.app.on_packet(&p, tau as u32, drone.command.z);
                        drone.command = c;
                        if c.answered == 1 {
                            let est = DvgEstimate {
                                z: c.z,
                                ..Default::default()
                            };
                            let report = drone.app.report(&est);
                            radio.uplink(drone.agent, tau, &report);
                        }
                    }
                    if took == 0 && tau % APP_LOOP_MS == 0 {
                        drone.command = drone.app.tick(tau as u32);
                    }
                    // Acting in a node other than the team's while flying.
                    let flying = drone.command.kind == DVG_FLY && drone.command.phase == 1;
                    let off = flying
                        && step.node.is_some()
                        && drone.command.node != step.node.unwrap_or(u16::MAX);
                    if off {
                        let since = *drone.disagree_since.get_or_insert(tau);
                        drone.record.longest_disagreement_ms =
                            drone.record.longest_disagreement_ms.max(tau - since + 1);
                    } else {
                        drone.disagree_since = None;
                    }
                }
            }
            now += self.period_ms;
            for (agent, p) in radio.receive(now)? {
                if let Some(d) = drones.iter_mut().find(|d| d.agent == agent) {
                    if d.reader.read(&p, streamer.last_sent()).is_ok() {
                        d.record.reports_read += 1;
                    }
                }
            }
            // What every agent does this step.
            let mut actions = vec![safe; agents];
            let want = step.agent_actions();
            for a in &self.team.agents {
                let i = usize::from(a.index);
                actions[i] = match step.node {
                    Some(_) => want.get(i).copied().unwrap_or(safe),
                    None => safe,
                };
            }
            let mut all_in_step = true;
            for drone in &mut drones {
                let c = drone.command;
                let i = usize::from(drone.agent);
                let act = if c.kind == DVG_FLY && c.phase == 1 {
                    action_of(action_set, c.vx, c.vy, drone.speed).ok_or(SimError::OffLattice {
                        agent: drone.agent,
                        vx: c.vx,
                        vy: c.vy,
                        speed: drone.speed,
                    })?
                } else {
                    drone.record.steps_not_flying += 1;
                    safe
                };
                all_in_step &= act == actions[i];
                actions[i] = act;
            }
            steps += 1;
            in_step += u64::from(all_in_step);
            env.step(&mut b, &actions, 1);
        }
        if !terminated {
            path.nodes.push(None);
        }
        let records = drones
            .into_iter()
            .map(|d| {
                let s = d.app.stats;
                DroneRecord {
                    frames: u64::from(s.frames),
                    dropped: u64::from(s.dropped),
                    forged: u64::from(s.forged),
                    replays: u64::from(s.replays),
                    syncs: u64::from(s.syncs),
                    hovers: u64::from(s.hovers),
                    landings: u64::from(s.landings),
                    overflows: u64::from(s.overflows),
                    ..d.record
                }
            })
            .collect();
        Ok(Episode {
            trace,
            len,
            terminated,
            path,
            drones: records,
            radio: radio.stats,
            steps,
            in_step,
        })
    }
}
