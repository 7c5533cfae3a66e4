//! `host-link run`: the team for real. Every control period: the drones'
//! reports (their own Lighthouse estimates) are read and checked, the
//! team state is assembled from them — host-run agents' positions are
//! integrated from the velocities sent to them — the host's runtime steps
//! on it for the node hint and the host-run agents' actions, the frame
//! goes out, and each host-run agent gets its velocity on its UDP socket
//! as one JSON datagram, `{"agent":1,"seq":17,"vx":0.3,"vy":0.0}`
//! (m/s, world frame; docs/host-link.md has a ROS 2 bridge). Stopping
//! host-link stops the stream: the drones hover after 200 ms and land
//! after 1 s.
//!
//! Only double-integrator teams fly for real: Herding's sheep and
//! Delivery's targets are simulated objects with no robot behind them
//! (`host-link sim` flies those tasks).

use std::net::{SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use dvg_frame::report::ReportReader;
use dvg_runtime::Runtime;
use dvg_sim::env::{Env, EnvBatch};
use dvg_train::task::Task;

use crate::config::{DroneUri, Robot, Team};
use crate::stream::{Counter, Streamer};
use crate::team_sim::on_air;
use crate::transport::crazyradio::Crazyradio;
use crate::transport::udp::UdpCrtp;
use crate::transport::{LinkError, Transport};

#[derive(Debug, thiserror::Error)]
pub enum FlyError {
    #[error("{0}")]
    Link(#[from] LinkError),
    #[error("{0}")]
    Stream(#[from] crate::stream::StreamError),
    #[error("{0}")]
    Config(#[from] crate::config::ConfigError),
    #[error("the blob: {0:?}")]
    Blob(dvg_runtime::blob::BlobError),
    #[error("`host-link run` flies double-integrator teams; this task's other objects (sheep, targets) have no robot behind them: fly it with `host-link sim`")]
    NotDoubleInt,
    #[error("the team mixes radio:// and udp:// drones: use one kind")]
    MixedUris,
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

/// What a run did.
#[derive(Debug, Default, serde::Serialize)]
pub struct FlyReport {
    pub frames: u64,
    pub packets: u64,
    pub reports: u64,
    pub refused_reports: u64,
}

/// Opens the transport the team's URIs name.
fn transport(team: &Team) -> Result<Box<dyn Transport>, FlyError> {
    let mut radio = Vec::new();
    let mut udp = Vec::new();
    for a in &team.agents {
        match &a.robot {
            Robot::Crazyflie {
                uri: DroneUri::Radio(u),
            } => radio.push((a.index, u.clone())),
            Robot::Crazyflie {
                uri: DroneUri::Udp(s),
            } => udp.push((a.index, *s)),
            Robot::Host { .. } => {}
        }
    }
    match (radio.is_empty(), udp.is_empty()) {
        (false, true) => Ok(Box::new(Crazyradio::open(&radio)?)),
        (true, _) => Ok(Box::new(UdpCrtp::open(&udp)?)),
        (false, false) => Err(FlyError::MixedUris),
    }
}

/// Streams to the team for `seconds` (forever with `None`).
pub fn run(
    team: &Team,
    task: &Task,
    blob: &[u8],
    seconds: Option<f64>,
) -> Result<FlyReport, FlyError> {
    let Env::DoubleInt(_) = &task.env else {
        return Err(FlyError::NotDoubleInt);
    };
    let mut host = Runtime::new(blob).map_err(FlyError::Blob)?;
    team.check_agents(host.blob().payload.agents)?;
    let key = crate::stream::read_key(&team.key_file)?;
    let mut link = transport(team)?;
    let counter = Counter::leased(&team.counter_file)?;
    let mut streamer = Streamer::new(key.clone(), counter, team.repeats, team.sync_every_ms);
    let mut readers: Vec<ReportReader> = team
        .agents
        .iter()
        .map(|_| ReportReader::new(key.clone()))
        .collect();
    let sinks = UdpSocket::bind("0.0.0.0:0")?;
    let dt = dvg_sim::double_int::DT;
    let period = Duration::from_secs_f64(team.rate_hz.map_or(f64::from(dt), |r| 1.0 / r));
    let mut batch = task.env.initial(1, 0);
    let EnvBatch::DoubleInt(b) = &mut batch else {
        return Err(FlyError::NotDoubleInt);
    };
    b.px.iter_mut()
        .chain(&mut b.py)
        .chain(&mut b.vx)
        .chain(&mut b.vy)
        .for_each(|v| *v = 0.0);
    let mut sig = vec![0.0f32; task.dim];
    let mut report = FlyReport::default();
    let t0 = Instant::now();
    let mut next = t0;
    let mut seq: u64 = 0;
    while seconds.is_none_or(|s| t0.elapsed().as_secs_f64() < s) {
        let now_ms = t0.elapsed().as_millis() as u64;
        for (agent, p) in link.receive(now_ms)? {
            let Some(k) = team.agents.iter().position(|a| a.index == agent) else {
                continue;
            };
            match readers[k].read(&p, streamer.last_sent()) {
                Ok((r, _)) => {
                    report.reports += 1;
                    if let EnvBatch::DoubleInt(b) = &mut batch {
                        let i = usize::from(agent);
                        if r.position[..2].iter().all(|v| v.is_finite()) {
                            (b.px[i], b.py[i]) = (r.position[0], r.position[1]);
                            (b.vx[i], b.vy[i]) = (r.velocity[0], r.velocity[1]);
                        }
                    }
                }
                Err(_) => report.refused_reports += 1,
            }
        }
        task.env.signals(&batch, 0, &mut sig);
        let state = on_air(&sig);
        let hint = host
            .node()
            .and_then(|n| u8::try_from(n).ok())
            .unwrap_or(dvg_frame::state::NO_HINT);
        let step = host.step(&state).unwrap_or_else(|f| f.safe);
        let (packets, _) = streamer.step(now_ms, hint, &state)?;
        for p in &packets {
            link.broadcast(now_ms, p)?;
        }
        report.frames += 1;
        report.packets += packets.len() as u64;
        for a in &team.agents {
            if let Robot::Host { velocity_sink } = &a.robot {
                let action = if step.node.is_some() {
                    step.agent_actions().get(usize::from(a.index)).copied()
                } else {
                    None
                };
                let [ux, uy] = action.map_or([0.0, 0.0], dvg_sim::double_int::command);
                let (vx, vy) = (ux * a.speed, uy * a.speed);
                send_velocity(&sinks, velocity_sink, a.index, seq, vx, vy)?;
                if let EnvBatch::DoubleInt(b) = &mut batch {
                    let i = usize::from(a.index);
                    b.px[i] += vx * period.as_secs_f32();
                    b.py[i] += vy * period.as_secs_f32();
                    (b.vx[i], b.vy[i]) = (vx, vy);
                }
            }
        }
        seq += 1;
        next += period;
        if let Some(wait) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
    Ok(report)
}

/// One velocity datagram to a host-run agent.
pub fn send_velocity(
    socket: &UdpSocket,
    to: &SocketAddr,
    agent: u8,
    seq: u64,
    vx: f32,
    vy: f32,
) -> std::io::Result<()> {
    let msg = serde_json::json!({ "agent": agent, "seq": seq, "vx": vx, "vy": vy });
    socket.send_to(msg.to_string().as_bytes(), to).map(|_| ())
}
