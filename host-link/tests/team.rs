//! The whole team in closed loop through host-link's streamer, the
//! simulated radio and each drone's own app code, against references
//! that share none of that path: a plain loop of simulator and runtime
//! (the same fixed-point state, no radio, no app), and `dvg_train`'s own
//! int8 evaluation. Then the faults: loss, reordering, duplicates and an
//! outage must neither crash the team nor split it across nodes for
//! longer than the watchdog allows, nor cost more than 5 points.
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use dvg_frame::Key;
use dvg_runtime::Runtime;
use dvg_train::task::Task;
use dvgc::gen::{spec_text, Family};
use host_link::config::Team;
use host_link::team_sim::{on_air, Settings, TeamSim};
use host_link::transport::sim::Faults;

const KEY: [u8; 16] = [0x42; 16];

/// A temporary folder with a two-drone team config for `spec`.
fn team_dir(name: &str, spec: &str) -> (PathBuf, Team) {
    let dir = std::env::temp_dir().join(format!("hostlink-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("task.tl"), spec).unwrap();
    std::fs::write(dir.join("team.key"), format!("2:{}\n", "42".repeat(16))).unwrap();
    let toml = r#"
[team]
spec = "task.tl"
key_file = "team.key"
repeats = 3

[[agent]]
name = "cf1"
kind = "crazyflie"
uri = "radio://0/80/2M/E7E7E7E701"
index = 0
speed = 0.3

[[agent]]
name = "cf2"
kind = "crazyflie"
uri = "radio://0/80/2M/E7E7E7E702"
index = 1
speed = 0.3
"#;
    std::fs::write(dir.join("team.toml"), toml).unwrap();
    let team = Team::load(&dir.join("team.toml")).unwrap();
    (dir, team)
}

fn agents2() -> (dvgc::spec::Spec, dvgc::dvg::Dvg, String) {
    let text = spec_text(Family::Agents, 2).unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("agents 2", text.clone())).unwrap();
    (spec, dvg, text)
}

/// An episode's positions (per step, per agent) and nodes.
type Flight = (Vec<Vec<[f32; 2]>>, Vec<Option<u16>>);

/// The reference: simulator and runtime in a plain loop on the state as
/// it travels; per episode, the positions and nodes.
fn reference(task: &Task, blob: &[u8], episodes: usize, seed: u64) -> Vec<Flight> {
    let start = task.env.initial(episodes, seed);
    let mut sig = vec![0.0f32; task.dim];
    (0..episodes)
        .map(|e| {
            let mut b = start.single(e);
            let mut rt = Runtime::new(blob).unwrap();
            let (mut pos, mut nodes) = (Vec::new(), Vec::new());
            for t in 0..=task.env.eval_horizon() {
                task.env.signals(&b, 0, &mut sig);
                pos.push(b.positions(0));
                if task.env.terminated(&b, 0) || t == task.env.eval_horizon() {
                    break;
                }
                let step = rt.step(&on_air(&sig)).unwrap_or_else(|f| f.safe);
                nodes.push(step.node);
                let actions: Vec<u8> = match step.node {
                    Some(_) => step.agent_actions().to_vec(),
                    None => vec![4; task.agents],
                };
                task.env.step(&mut b, &actions, 1);
            }
            (pos, nodes)
        })
        .collect()
}

fn key() -> Key {
    Key::new(2, &KEY)
}

/// One agent, one target, trained as dvg-train's own test trains it
/// (bench/configs/budget_20m.toml's settings on a smaller network, 2 M
/// steps, seed 0: 97.7 % there), once for the tests that share it.
fn trained_breadth1() -> &'static (
    dvgc::spec::Spec,
    dvgc::dvg::Dvg,
    String,
    dvg_train::Checkpoint,
) {
    static TRAINED: std::sync::OnceLock<(
        dvgc::spec::Spec,
        dvgc::dvg::Dvg,
        String,
        dvg_train::Checkpoint,
    )> = std::sync::OnceLock::new();
    TRAINED.get_or_init(|| {
        let text = spec_text(Family::Breadth, 1).unwrap();
        let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("breadth 1", text.clone())).unwrap();
        let cfg = dvg_train::Config {
            seed: 0,
            steps: 2_000_000,
            envs: 256,
            epochs: 8,
            minibatches: 8,
            entropy: 0.003,
            gamma: 0.998,
            hidden: vec![64, 64],
            threads: 2,
            eval_every: 0,
            ..dvg_train::Config::default()
        };
        let trained = dvg_train::train(&spec, &dvg, &cfg, &mut ()).unwrap();
        (spec, dvg, text, trained.checkpoint)
    })
}

/// A one-drone team config.
fn solo(name: &str, spec: &str) -> Team {
    let (dir, _) = team_dir(name, spec);
    let text = std::fs::read_to_string(dir.join("team.toml")).unwrap();
    let cut = text.find("[[agent]]\nname = \"cf2\"").unwrap();
    std::fs::write(dir.join("solo.toml"), &text[..cut]).unwrap();
    Team::load(&dir.join("solo.toml")).unwrap()
}

#[test]
fn without_faults_the_team_flies_exactly_as_the_runtime_alone() {
    let (spec, dvg, text) = agents2();
    let (_dir, team) = team_dir("exact", &text);
    let task = Task::new(&spec, &dvg).unwrap();
    let policy = dvgc::blob::networks::random_policy(&spec, &dvg, 11).unwrap();
    let blob = dvgc::blob::networks::network_blob(&spec, &dvg, &policy).unwrap();
    let sim = TeamSim::new(&team, &task, &dvg, &blob, key()).unwrap();
    let episodes = 8;
    let r = sim
        .run(
            &Settings {
                episodes,
                seed: 5,
                faults: Faults::none(1),
                threads: 2,
            },
            &|| {},
        )
        .unwrap();
    let want = reference(&task, &blob, episodes, 5);
    for (e, (path, (pos, nodes))) in r.eval.paths.iter().zip(&want).enumerate() {
        assert!(
            path.positions == *pos,
            "episode {e}: positions {:?} vs {:?}",
            &path.positions[..3.min(path.positions.len())],
            &pos[..3.min(pos.len())]
        );
        assert_eq!(&path.nodes[..nodes.len()], &nodes[..], "episode {e}: nodes");
    }
    assert_eq!(
        r.steps, r.steps_in_step,
        "every drone flew the host's action on every step"
    );
    assert_eq!(r.longest_disagreement_ms, 0);
    for d in &r.drones {
        assert_eq!(
            (d.hovers, d.landings, d.forged, d.dropped),
            (0, 0, 0, 0),
            "{d:?}"
        );
        assert_eq!(d.frames, r.steps, "one frame per step");
        assert_eq!(d.reports_read, r.steps, "every report read back");
    }
}

#[test]
fn a_trained_policy_flies_as_dvg_train_evaluates_its_int8_blob() {
    let (spec, dvg, text, ck) = trained_breadth1();
    let team = solo("trained", text);
    let task = Task::new(spec, dvg).unwrap();
    let policy = dvg_train::export(spec, dvg, ck).unwrap();
    let blob = dvgc::blob::networks::network_blob(spec, dvg, &policy).unwrap();
    let episodes = 64;
    let eval = dvg_train::eval::evaluate_int8(spec, dvg, ck, episodes, 9, 2).unwrap();
    let sim = TeamSim::new(&team, &task, dvg, &blob, key()).unwrap();
    let r = sim
        .run(
            &Settings {
                episodes,
                seed: 9,
                faults: Faults::none(1),
                threads: 2,
            },
            &|| {},
        )
        .unwrap();
    // Exactly as the runtime alone on the travelling state ...
    let want = reference(&task, &blob, episodes, 9);
    for (path, (pos, _)) in r.eval.paths.iter().zip(&want) {
        assert_eq!(&path.positions, pos);
    }
    assert_eq!(r.steps, r.steps_in_step);
    // ... and exactly as dvg_train's int8 evaluation (`dvgc eval --int8`),
    // which feeds the blob the same fixed-point state.
    for (e, (a, b)) in r.eval.paths.iter().zip(&eval.paths).enumerate() {
        assert_eq!(a.positions, b.positions, "episode {e}: positions");
        assert_eq!(a.nodes, b.nodes, "episode {e}: nodes");
    }
    assert!(
        eval.success_rate > 0.8,
        "the policy is trained: {}",
        eval.success_rate
    );
    assert_eq!(r.eval.success_rate, eval.success_rate);
    assert_eq!(r.eval.robustness, eval.robustness);
}

#[test]
fn faults_neither_crash_nor_split_the_team_and_cost_under_five_points() {
    let (spec, dvg, text, ck) = trained_breadth1();
    let team = solo("faults", text);
    let task = Task::new(spec, dvg).unwrap();
    let policy = dvg_train::export(spec, dvg, ck).unwrap();
    let blob = dvgc::blob::networks::network_blob(spec, dvg, &policy).unwrap();
    let sim = TeamSim::new(&team, &task, dvg, &blob, key()).unwrap();
    let episodes = 64;
    let clean = sim
        .run(
            &Settings {
                episodes,
                seed: 3,
                faults: Faults::none(1),
                threads: 2,
            },
            &|| {},
        )
        .unwrap();
    let faults = Faults {
        loss: 0.3,
        latency_ms: 4,
        jitter_ms: 6,
        duplicate: 0.1,
        outages: vec![(20_000, 20_200)],
        packets_per_s: 1000,
        seed: 7,
    };
    let r = sim
        .run(
            &Settings {
                episodes,
                seed: 3,
                faults,
                threads: 2,
            },
            &|| {},
        )
        .unwrap();
    println!(
        "clean {:.3}, faulty {:.3}; longest split {} ms; hovers {:?}, landings {:?}; lost {} of {}",
        clean.eval.success_rate,
        r.eval.success_rate,
        r.longest_disagreement_ms,
        r.drones.iter().map(|d| d.hovers).collect::<Vec<_>>(),
        r.drones.iter().map(|d| d.landings).collect::<Vec<_>>(),
        r.radio.lost,
        r.radio.sent
    );
    assert!(clean.eval.success_rate > 0.8, "{}", clean.eval.success_rate);
    assert!(r.radio.lost > 0 && r.radio.duplicated > 0);
    assert!(
        r.longest_disagreement_ms < u64::from(dvg_app::flight::HOVER_AFTER_MS),
        "a drone flew another node than the team's for {} ms",
        r.longest_disagreement_ms
    );
    assert!(
        r.drones.iter().all(|d| d.hovers > 0),
        "lost frames hover the drones"
    );
    assert!(
        (clean.eval.success_rate - r.eval.success_rate).abs() <= 0.05,
        "clean {} vs faulty {}",
        clean.eval.success_rate,
        r.eval.success_rate
    );
    // The outage alone: every episode still flying at 20.2 s hovers
    // through it, none lands, and afterwards the drone flies in step again.
    let outage = Faults {
        outages: vec![(20_000, 20_200)],
        ..Faults::none(2)
    };
    let o = sim
        .run(
            &Settings {
                episodes,
                seed: 3,
                faults: outage,
                threads: 2,
            },
            &|| {},
        )
        .unwrap();
    let alive = o
        .eval
        .paths
        .iter()
        .filter(|p| p.positions.len() as u64 * o.period_ms > 20_400)
        .count() as u64;
    println!(
        "outage only: {} hovers in {alive} episodes flying through it",
        o.drones[0].hovers
    );
    assert!(alive > 0);
    assert_eq!(
        o.drones[0].hovers, alive,
        "one hover per episode flying through the outage"
    );
    assert_eq!(o.drones[0].landings, 0);
    assert!((o.eval.success_rate - clean.eval.success_rate).abs() <= 0.05);
}

#[test]
fn two_drones_under_faults_stay_in_one_node() {
    let (spec, dvg, text) = agents2();
    let (_dir, team) = team_dir("faults2", &text);
    let task = Task::new(&spec, &dvg).unwrap();
    let policy = dvgc::blob::networks::random_policy(&spec, &dvg, 11).unwrap();
    let blob = dvgc::blob::networks::network_blob(&spec, &dvg, &policy).unwrap();
    let sim = TeamSim::new(&team, &task, &dvg, &blob, key()).unwrap();
    let faults = Faults {
        loss: 0.3,
        latency_ms: 4,
        jitter_ms: 6,
        duplicate: 0.1,
        outages: vec![(2_000, 2_200)],
        packets_per_s: 1000,
        seed: 9,
    };
    let r = sim
        .run(
            &Settings {
                episodes: 32,
                seed: 4,
                faults,
                threads: 2,
            },
            &|| {},
        )
        .unwrap();
    assert_eq!(r.drones.len(), 2);
    assert!(r.radio.lost > 0);
    assert!(
        r.longest_disagreement_ms < u64::from(dvg_app::flight::HOVER_AFTER_MS),
        "{}",
        r.longest_disagreement_ms
    );
    assert!(
        r.steps_in_step as f64 >= 0.8 * r.steps as f64,
        "{} of {}",
        r.steps_in_step,
        r.steps
    );
}
