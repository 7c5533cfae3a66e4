//! The team config (TOML): which robot flies which agent of the blob,
//! how to reach it, the team key, and the stream's rates. Every path is
//! relative to the config file. Wrong or missing fields are errors that
//! name the field and say what to write.
//!
//! ```toml
//! [team]
//! spec = "agents2.tl"          # the task: its environment gives the state layout
//! blob = "agents2.dvgb"        # the policy every drone carries (or --blob)
//! key_file = "team.key"        # `host-link keygen --out team.key`
//! rate_hz = 5.0                # frames per second (default: the simulator's control rate)
//! repeats = 3                  # each packet is sent this many times
//!
//! [[agent]]
//! name = "cf1"
//! kind = "crazyflie"
//! uri = "radio://0/80/2M/E7E7E7E701"
//! index = 0                    # the agent of the blob it flies
//! speed = 0.3                  # m/s of a unit command (as built into its firmware)
//!
//! [[agent]]
//! name = "go2"
//! kind = "host"                # stepped on the host
//! velocity_sink = "127.0.0.1:9100"
//! index = 1
//! speed = 0.5
//! ```

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};

use serde::Deserialize;

/// Why a team config cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read `{path}`: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("`{path}`: {message}")]
    Syntax { path: PathBuf, message: String },
    #[error("`{path}`: {field}: {message}")]
    Field {
        path: PathBuf,
        field: String,
        message: String,
    },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    team: TeamFile,
    #[serde(default)]
    agent: Vec<AgentFile>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TeamFile {
    spec: PathBuf,
    blob: Option<PathBuf>,
    key_file: PathBuf,
    counter_file: Option<PathBuf>,
    rate_hz: Option<f64>,
    #[serde(default = "default_repeats")]
    repeats: u32,
    #[serde(default = "default_sync")]
    sync_every_ms: u64,
}

fn default_repeats() -> u32 {
    3
}

fn default_sync() -> u64 {
    500
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, tag = "kind", rename_all = "lowercase")]
enum AgentFile {
    Crazyflie {
        name: String,
        uri: String,
        index: u8,
        speed: f32,
    },
    Host {
        name: String,
        velocity_sink: String,
        index: u8,
        speed: f32,
    },
}

/// How an agent is reached.
#[derive(Clone, Debug, PartialEq)]
pub enum Robot {
    /// A Crazyflie running the app, on this radio URI (or a simulated one
    /// on `udp://HOST:PORT`, cflib's udp driver's URI).
    Crazyflie { uri: DroneUri },
    /// Stepped on the host; its velocity commands go to a UDP socket.
    Host { velocity_sink: SocketAddr },
}

/// One agent of the team.
#[derive(Clone, Debug, PartialEq)]
pub struct Agent {
    pub name: String,
    /// Which agent of the blob's team it is.
    pub index: u8,
    /// m/s of a unit command.
    pub speed: f32,
    pub robot: Robot,
}

/// Where a drone is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum DroneUri {
    Radio(RadioUri),
    Udp(SocketAddr),
}

impl DroneUri {
    pub fn parse(text: &str) -> Result<DroneUri, String> {
        match text.strip_prefix("udp://") {
            Some(addr) => addr
                .parse()
                .map(DroneUri::Udp)
                .map_err(|_| format!("`{addr}` is not HOST:PORT, e.g. `udp://127.0.0.1:19850`")),
            None => RadioUri::parse(text).map(DroneUri::Radio),
        }
    }
}

/// A Crazyradio URI, `radio://DONGLE/CHANNEL/RATE/ADDRESS`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RadioUri {
    pub text: String,
    pub dongle: usize,
    pub channel: u8,
    pub address: [u8; 5],
}

impl RadioUri {
    /// Parses `radio://0/80/2M/E7E7E7E7E7` (rate 250K, 1M or 2M; the
    /// address 10 hex digits, default E7E7E7E7E7).
    pub fn parse(text: &str) -> Result<RadioUri, String> {
        let rest = text.strip_prefix("radio://").ok_or(
            "expected `radio://DONGLE/CHANNEL/RATE/ADDRESS`, e.g. `radio://0/80/2M/E7E7E7E7E7`",
        )?;
        let parts: Vec<&str> = rest.split('/').collect();
        let (dongle, channel, rate, address) = match parts.as_slice() {
            [d, c, r] => (*d, *c, *r, "E7E7E7E7E7"),
            [d, c, r, a] => (*d, *c, *r, *a),
            _ => return Err("expected `radio://DONGLE/CHANNEL/RATE/ADDRESS`".into()),
        };
        let dongle = dongle
            .parse()
            .map_err(|_| format!("dongle `{dongle}` is not a number"))?;
        let channel: u8 = channel
            .parse()
            .ok()
            .filter(|c| *c <= 125)
            .ok_or(format!("channel `{channel}` is not 0-125"))?;
        if !["250K", "1M", "2M"].contains(&rate) {
            return Err(format!("rate `{rate}` is not 250K, 1M or 2M"));
        }
        if address.len() != 10 || !address.bytes().all(|b| b.is_ascii_hexdigit()) {
            return Err(format!("address `{address}` is not 10 hex digits"));
        }
        let mut a = [0u8; 5];
        for (k, byte) in a.iter_mut().enumerate() {
            *byte =
                u8::from_str_radix(&address[2 * k..2 * k + 2], 16).map_err(|e| e.to_string())?;
        }
        Ok(RadioUri {
            text: text.to_string(),
            dongle,
            channel,
            address: a,
        })
    }
}

/// A checked team config.
#[derive(Clone, Debug)]
pub struct Team {
    pub path: PathBuf,
    pub spec: PathBuf,
    pub blob: Option<PathBuf>,
    pub key_file: PathBuf,
    pub counter_file: PathBuf,
    /// `None`: the simulator's control rate.
    pub rate_hz: Option<f64>,
    pub repeats: u32,
    pub sync_every_ms: u64,
    pub agents: Vec<Agent>,
}

impl Team {
    /// Reads and checks a team config.
    pub fn load(path: &Path) -> Result<Team, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Team::parse(path, &text)
    }

    /// Checks the text of a team config read from `path`.
    pub fn parse(path: &Path, text: &str) -> Result<Team, ConfigError> {
        let file: File = toml::from_str(text).map_err(|e| ConfigError::Syntax {
            path: path.to_path_buf(),
            message: e.to_string(),
        })?;
        let field = |field: String, message: String| ConfigError::Field {
            path: path.to_path_buf(),
            field,
            message,
        };
        let dir = path.parent().unwrap_or(Path::new("."));
        let t = &file.team;
        if let Some(r) = t.rate_hz {
            if !(r.is_finite() && r > 0.0 && r <= 1000.0) {
                return Err(field(
                    "team.rate_hz".into(),
                    format!("{r} is not a rate from 0 to 1000 frames per second"),
                ));
            }
        }
        if !(1..=10).contains(&t.repeats) {
            return Err(field(
                "team.repeats".into(),
                format!("{} is not 1-10", t.repeats),
            ));
        }
        if !(50..=10_000).contains(&t.sync_every_ms) {
            return Err(field(
                "team.sync_every_ms".into(),
                format!("{} is not 50-10000 ms", t.sync_every_ms),
            ));
        }
        if file.agent.is_empty() {
            return Err(field(
                "agent".into(),
                "no `[[agent]]` table: the team needs at least one agent".into(),
            ));
        }
        let mut agents = Vec::new();
        let mut seen = BTreeMap::new();
        for (k, a) in file.agent.iter().enumerate() {
            let at = |f: &str| format!("agent[{k}].{f}");
            let (name, index, speed, robot) = match a {
                AgentFile::Crazyflie {
                    name,
                    uri,
                    index,
                    speed,
                } => {
                    let uri = DroneUri::parse(uri).map_err(|m| field(at("uri"), m))?;
                    (name, *index, *speed, Robot::Crazyflie { uri })
                }
                AgentFile::Host {
                    name,
                    velocity_sink,
                    index,
                    speed,
                } => {
                    let sink = velocity_sink.parse().map_err(|_| {
                        field(
                            at("velocity_sink"),
                            format!("`{velocity_sink}` is not HOST:PORT, e.g. `127.0.0.1:9100`"),
                        )
                    })?;
                    (
                        name,
                        *index,
                        *speed,
                        Robot::Host {
                            velocity_sink: sink,
                        },
                    )
                }
            };
            if !(speed.is_finite() && speed > 0.0 && speed <= 5.0) {
                return Err(field(
                    at("speed"),
                    format!("{speed} is not a speed from 0 to 5 m/s"),
                ));
            }
            if let Some(other) = seen.insert(index, k) {
                return Err(field(
                    at("index"),
                    format!("agent {index} is flown by agent[{other}] already"),
                ));
            }
            agents.push(Agent {
                name: name.clone(),
                index,
                speed,
                robot,
            });
        }
        Ok(Team {
            path: path.to_path_buf(),
            spec: dir.join(&t.spec),
            blob: t.blob.as_ref().map(|b| dir.join(b)),
            key_file: dir.join(&t.key_file),
            counter_file: t
                .counter_file
                .as_ref()
                .map_or_else(|| path.with_extension("counter"), |c| dir.join(c)),
            rate_hz: t.rate_hz,
            repeats: t.repeats,
            sync_every_ms: t.sync_every_ms,
            agents,
        })
    }

    /// Checks the agents against a blob's team of `agents`: every index
    /// below it, every agent of the blob flown by someone.
    pub fn check_agents(&self, agents: u8) -> Result<(), ConfigError> {
        let field = |field: String, message: String| ConfigError::Field {
            path: self.path.clone(),
            field,
            message,
        };
        for (k, a) in self.agents.iter().enumerate() {
            if a.index >= agents {
                return Err(field(
                    format!("agent[{k}].index"),
                    format!(
                        "{} is not an agent of the blob's team of {agents} (0..{})",
                        a.index,
                        agents - 1
                    ),
                ));
            }
        }
        for i in 0..agents {
            if !self.agents.iter().any(|a| a.index == i) {
                return Err(field("agent".into(), format!("no agent flies index {i} of the blob's team of {agents}: add an `[[agent]]` with `index = {i}`")));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
[team]
spec = "a.tl"
key_file = "team.key"

[[agent]]
name = "cf1"
kind = "crazyflie"
uri = "radio://0/80/2M/E7E7E7E701"
index = 0
speed = 0.3

[[agent]]
name = "go2"
kind = "host"
velocity_sink = "127.0.0.1:9100"
index = 1
speed = 0.5
"#;

    fn error(text: &str) -> String {
        Team::parse(Path::new("/x/team.toml"), text)
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn a_good_config_reads_with_paths_beside_it() {
        let t = Team::parse(Path::new("/x/team.toml"), GOOD).unwrap();
        assert_eq!(t.spec, Path::new("/x/a.tl"));
        assert_eq!(t.counter_file, Path::new("/x/team.counter"));
        assert_eq!((t.repeats, t.sync_every_ms, t.rate_hz), (3, 500, None));
        match &t.agents[0].robot {
            Robot::Crazyflie {
                uri: DroneUri::Radio(uri),
            } => {
                assert_eq!((uri.dongle, uri.channel), (0, 80));
                assert_eq!(uri.address, [0xE7, 0xE7, 0xE7, 0xE7, 0x01]);
            }
            r => panic!("{r:?}"),
        }
        assert!(t.check_agents(2).is_ok());
        let e = t.check_agents(3).unwrap_err().to_string();
        assert!(e.contains("no agent flies index 2"), "{e}");
        assert!(t
            .check_agents(1)
            .unwrap_err()
            .to_string()
            .contains("agent[1].index"));
    }

    #[test]
    fn wrong_or_missing_fields_name_the_field() {
        assert!(error(&GOOD.replace("key_file = \"team.key\"\n", "")).contains("key_file"));
        assert!(
            error(&GOOD.replace("radio://0/80/2M/E7E7E7E701", "radio://0/200/2M"))
                .contains("agent[0].uri: channel `200`")
        );
        assert!(
            error(&GOOD.replace("127.0.0.1:9100", "localhost")).contains("agent[1].velocity_sink")
        );
        assert!(error(&GOOD.replace("speed = 0.5", "speed = -1")).contains("agent[1].speed"));
        assert!(error(&GOOD.replace("index = 1", "index = 0"))
            .contains("agent[1].index: agent 0 is flown by agent[0]"));
        assert!(error(&GOOD.replace("kind = \"host\"", "kind = \"rover\"")).contains("rover"));
        assert!(error(&GOOD.replace("[team]", "[team]\nrepeat = 2")).contains("repeat"));
        assert!(error(&GOOD.replace("[team]", "[team]\nrate_hz = 0")).contains("team.rate_hz"));
        assert!(error("[team]\nspec = \"a.tl\"\nkey_file = \"k\"\n").contains("no `[[agent]]`"));
    }
}
