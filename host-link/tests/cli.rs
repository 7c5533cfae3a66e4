//! The `host-link` binary as a user runs it: keys, the real-radio path
//! without a dongle (a clear error, no panic), a simulation with its
//! JSON and picture, and cflib — Bitcraze's Python client — talking to a
//! simulated drone over its own UDP driver.
#![allow(clippy::unwrap_used)]

use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_host-link"))
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("hostlink-cli-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A two-agent task, a random-network blob, a key and a team config (one
/// Crazyflie, one host-run agent) in `d`.
fn team(d: &Path, uri: &str) -> PathBuf {
    let text = dvgc::gen::spec_text(dvgc::gen::Family::Agents, 2).unwrap();
    std::fs::write(d.join("task.tl"), &text).unwrap();
    let (spec, dvg) = dvgc::spec_to_dvg(&dvgc::Source::new("task.tl", text)).unwrap();
    let policy = dvgc::blob::networks::random_policy(&spec, &dvg, 3).unwrap();
    std::fs::write(
        d.join("task.dvgb"),
        dvgc::blob::networks::network_blob(&spec, &dvg, &policy).unwrap(),
    )
    .unwrap();
    let out = bin()
        .args(["keygen", "--out"])
        .arg(d.join("team.key"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let toml = format!(
        "[team]\nspec = \"task.tl\"\nblob = \"task.dvgb\"\nkey_file = \"team.key\"\n\n[[agent]]\nname = \"cf1\"\nkind = \"crazyflie\"\nuri = \"{uri}\"\nindex = 0\nspeed = 0.3\n\n[[agent]]\nname = \"go2\"\nkind = \"host\"\nvelocity_sink = \"127.0.0.1:9\"\nindex = 1\nspeed = 0.5\n"
    );
    std::fs::write(d.join("team.toml"), toml).unwrap();
    d.join("team.toml")
}

#[test]
fn keygen_refuses_to_overwrite_a_key() {
    let d = dir("keygen");
    let k = d.join("team.key");
    assert!(bin()
        .args(["keygen", "--out"])
        .arg(&k)
        .status()
        .unwrap()
        .success());
    let text = std::fs::read_to_string(&k).unwrap();
    assert!(dvg_frame::auth::parse_key_text(&text).is_ok());
    let again = bin().args(["keygen", "--out"]).arg(&k).output().unwrap();
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("exists"));
    assert_eq!(
        std::fs::read_to_string(&k).unwrap(),
        text,
        "the old key is kept"
    );
}

#[test]
fn run_without_a_dongle_is_a_clear_error_not_a_panic() {
    let d = dir("run");
    let t = team(&d, "radio://0/80/2M/E7E7E7E701");
    let out = bin()
        .args(["run", "--seconds", "1", "--team"])
        .arg(&t)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        err.contains("Crazyradio") && err.contains("host-link sim"),
        "{err}"
    );
}

#[test]
fn a_bad_team_config_names_the_field() {
    let d = dir("bad");
    let t = team(&d, "radio://0/80/2M/E7E7E7E701");
    let text = std::fs::read_to_string(&t)
        .unwrap()
        .replace("index = 1", "index = 5");
    std::fs::write(&t, text).unwrap();
    let out = bin()
        .args(["sim", "--episodes", "1", "--team"])
        .arg(&t)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("agent[1].index"), "{err}");
}

#[test]
fn sim_writes_its_report_and_picture() {
    let d = dir("sim");
    let t = team(&d, "radio://0/80/2M/E7E7E7E701");
    let out = bin()
        .args([
            "sim",
            "--episodes",
            "2",
            "--loss",
            "0.2",
            "--outage",
            "1000:1200",
            "--team",
        ])
        .arg(&t)
        .arg("--json")
        .arg(d.join("sim.json"))
        .arg("--png")
        .arg(d.join("sim.png"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("sim.json")).unwrap()).unwrap();
    assert_eq!(r["eval"]["episodes"], 2);
    assert!(r["radio"]["lost"].as_u64().unwrap() > 0);
    assert_eq!(
        r["drones"].as_array().unwrap().len(),
        1,
        "one Crazyflie, one host-run agent"
    );
    let png = std::fs::read(d.join("sim.png")).unwrap();
    assert_eq!(&png[..4], b"\x89PNG");
}

#[test]
fn cflib_talks_to_a_simulated_drone_over_its_udp_driver() {
    let d = dir("cflib");
    let t = team(&d, "udp://127.0.0.1:0");
    let _ = t;
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let addr = format!("127.0.0.1:{port}");
    let mut drone = bin()
        .args(["drone", "--seconds", "20", "--udp", &addr, "--blob"])
        .arg(d.join("task.dvgb"))
        .arg("--key-file")
        .arg(d.join("team.key"))
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(300));
    let dim = dvg_runtime::Runtime::new(&std::fs::read(d.join("task.dvgb")).unwrap())
        .unwrap()
        .blob()
        .payload
        .state_dim;
    let out = Command::new("python3")
        .arg(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/cflib_client.py"
        ))
        .arg(format!("udp://{addr}"))
        .arg(d.join("team.key"))
        .arg(dim.to_string())
        .output()
        .unwrap();
    let _ = drone.kill();
    let _ = drone.wait();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "the cflib client failed (the test command installs cflib and cryptography): {}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(
        text.trim(),
        "answered 20 forged_answered 0 replay_answered 0",
        "{text}"
    );
}
