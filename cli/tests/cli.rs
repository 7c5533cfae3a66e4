//! The `dvgc` binary as a user runs it.

use std::process::Command;

fn dvgc(args: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_dvgc"))
        .args(args)
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .output()
        .expect("run dvgc");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn dvg_prints_one_line_per_node() {
    let (ok, out, err) = dvgc(&["dvg", "specs/two_goals.tl"]);
    assert!(ok, "{err}");
    let node_lines: Vec<&str> = out.lines().filter(|l| l.starts_with('n')).collect();
    assert_eq!(node_lines.len(), 4, "{out}");
    assert!(node_lines[3].starts_with("n3* reach_avoid"), "{out}");
}

#[test]
fn dvg_json_parses_and_names_the_root() {
    let (ok, out, err) = dvgc(&["dvg", "specs/herding.tl", "--format", "json"]);
    assert!(ok, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    // Six nodes and the guard `G !c` (no node has exactly the spec's
    // safety obligations), added after the root.
    assert_eq!(j["nodes"].as_array().unwrap().len(), 7);
    let root = j["root"].as_str().unwrap();
    let order = j["order"].as_array().unwrap();
    assert_eq!(order[order.len() - 2], root);
    assert_eq!(j["guard"], "n6");
    assert_eq!(j["nodes"][6]["formula"], "G !c");
    assert_eq!(j["nodes"][6]["kind"], "avoid");
}

#[test]
fn dvg_dot_writes_a_file() {
    let dir = std::env::temp_dir().join(format!("dvgc-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("delivery.dot");
    let (ok, _, err) = dvgc(&[
        "dvg",
        "specs/delivery.tl",
        "--format",
        "dot",
        "-o",
        path.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let dot = std::fs::read_to_string(&path).unwrap();
    assert!(dot.starts_with("digraph dvg {"));
    assert!(dot.contains("cluster_loop0"));
    assert_eq!(
        dot.matches("RA\u{2113}").count(),
        4,
        "four loop members drawn as RAℓ"
    );
    assert!(
        dot.contains("n4 [label=\"n4: A") && dot.contains("dashed"),
        "the guard drawn dashed"
    );
}

#[test]
fn check_prints_the_normal_form() {
    let (ok, out, err) = dvgc(&["check", "specs/grid_reach_until.tl"]);
    assert!(ok, "{err}");
    assert_eq!(out.trim(), "F A & F B & !D U K & G !w");
}

#[test]
fn gen_writes_specs_that_compile() {
    let (ok, out, _) = dvgc(&["gen", "breadth", "3"]);
    assert!(ok);
    assert!(out.contains("F target0 & F target1 & F target2"), "{out}");
    let (ok, out, _) = dvgc(&["gen", "depth", "2"]);
    assert!(ok);
    assert!(out.contains("F(target0 & F target1)"), "{out}");
    let (ok, _, err) = dvgc(&["gen", "depth", "0"]);
    assert!(!ok);
    assert!(err.contains("from 1 to 256"), "{err}");
}

#[test]
fn a_bad_spec_fails_with_a_located_diagnostic() {
    let dir = std::env::temp_dir().join(format!("dvgc-cli-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("bad.tl");
    std::fs::write(
        &path,
        "env grid { map = \"#a.#\" }\nap a = region(\"a\")\nspec F a & aUb\n",
    )
    .unwrap();
    let (ok, out, err) = dvgc(&["dvg", path.to_str().unwrap()]);
    assert!(!ok);
    assert!(out.is_empty());
    assert!(err.contains("bad.tl:3:12"), "{err}");
    assert!(err.contains("undeclared proposition `aUb`"), "{err}");
}

#[test]
fn a_missing_file_is_a_clear_error() {
    let (ok, _, err) = dvgc(&["dvg", "specs/nope.tl"]);
    assert!(!ok);
    assert!(
        err.contains("cannot read spec file `specs/nope.tl`"),
        "{err}"
    );
}

#[test]
fn solve_json_has_the_documented_shape() {
    let (ok, out, err) = dvgc(&["solve", "specs/two_goals.tl", "--json"]);
    assert!(ok, "{err}");
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    let keys: Vec<&str> = j.as_object().unwrap().keys().map(|k| k.as_str()).collect();
    assert_eq!(keys, ["gamma", "states", "root", "value", "nodes"]);
    assert_eq!(j["gamma"], 1.0);
    let states = j["states"].as_array().unwrap();
    assert_eq!(states.len(), 28, "7 x 4 free cells");
    assert_eq!(states[0], serde_json::json!([1, 1]));
    assert_eq!(j["root"], "n3");
    assert_eq!(j["value"].as_array().unwrap().len(), 28);
    // The wall cells' Value is -1, every other cell can do the task.
    let wall_cells = j["value"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|v| v.as_f64() == Some(-1.0))
        .count();
    assert_eq!(wall_cells, 3);
    for n in j["nodes"].as_array().unwrap() {
        let keys: Vec<&str> = n.as_object().unwrap().keys().map(|k| k.as_str()).collect();
        assert_eq!(keys, ["id", "kind", "formula", "children", "values"]);
        assert_eq!(n["values"].as_array().unwrap().len(), 28);
    }
    assert!(err.contains("sweeps"), "sweeps per node on stderr: {err}");
}

#[test]
fn solve_discounted_values_are_below_the_exact_ones() {
    let (ok, out, _) = dvgc(&["solve", "specs/two_goals.tl", "--json", "--gamma", "0.9"]);
    assert!(ok);
    let j: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(j["gamma"], 0.9);
    for v in j["value"].as_array().unwrap() {
        let v = v.as_f64().unwrap();
        assert!((-1.0..1.0).contains(&v), "{v}");
    }
}

#[test]
fn solve_rejects_a_non_grid_environment_by_name() {
    let (ok, _, err) = dvgc(&["solve", "specs/herding.tl"]);
    assert!(!ok);
    assert!(
        err.contains("grid world") && err.contains("`herding`"),
        "{err}"
    );
    let (ok, _, err) = dvgc(&["solve", "specs/two_goals.tl", "--gamma", "1.5"]);
    assert!(!ok);
    assert!(err.contains("gamma must be in (0, 1]"), "{err}");
}

#[test]
fn rollout_prints_the_path_and_its_robustness() {
    let (ok, out, err) = dvgc(&["rollout", "specs/two_goals.tl", "--from", "1,1"]);
    assert!(ok, "{err}");
    assert!(out.contains("robustness 1 (V* = 1)"), "{out}");
    assert!(out.lines().nth(1).unwrap().contains("1,1"), "{out}");
    let (ok, _, err) = dvgc(&["rollout", "specs/two_goals.tl", "--from", "0,0"]);
    assert!(!ok);
    assert!(err.contains("not a free cell"), "{err}");
    let (ok, _, err) = dvgc(&["rollout", "specs/two_goals.tl", "--from", "x"]);
    assert!(!ok);
    assert!(err.contains("ROW,COL"), "{err}");
}

/// A scoped pattern runs through tableau groups: the blob holds ranked
/// members and the rollout fulfils the spec (a path from S to L around
/// the hot cells exists, so robustness 1 is attainable on this ±1 map).
#[test]
fn a_scoped_pattern_compiles_and_rolls_out() {
    let (ok, out, err) = dvgc(&["rollout", "specs/grid_scoped.tl", "--from", "5,1"]);
    assert!(ok, "{err}");
    assert!(out.contains("robustness 1 (V* = 1)"), "{out}");
    let blob = std::env::temp_dir().join(format!("dvgc-scoped-{}.dvgb", std::process::id()));
    let (ok, _, err) = dvgc(&[
        "compile",
        "specs/grid_scoped.tl",
        "-o",
        blob.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let (ok, out, err) = dvgc(&["inspect", blob.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("ranked_reach_avoid"), "{out}");
}

#[test]
fn plot_writes_a_heat_map_per_node_and_the_dvg() {
    let dir = std::env::temp_dir().join(format!("dvgc-plot-{}", std::process::id()));
    let (ok, _, err) = dvgc(&[
        "solve",
        "specs/grid_patrol.tl",
        "--plot",
        dir.to_str().unwrap(),
        "--from",
        "4,5",
    ]);
    assert!(ok, "{err}");
    for f in [
        "n0.png", "n1.png", "n2.png", "n3.png", "path.png", "dvg.dot",
    ] {
        let bytes = std::fs::read(dir.join(f)).unwrap_or_else(|_| panic!("{f} written"));
        if f.ends_with(".png") {
            assert_eq!(&bytes[1..4], b"PNG", "{f} is a PNG");
            assert!(bytes.len() > 2000, "{f} has content");
        }
    }
}

#[test]
fn compile_writes_a_blob_that_inspect_reads() {
    let dir = std::env::temp_dir().join(format!("dvgc-blob-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("two.dvgb");
    let (ok, out, err) = dvgc(&[
        "compile",
        "specs/two_goals.tl",
        "-o",
        path.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(out.contains("4 nodes, 28 states"), "{out}");
    let (ok, out, err) = dvgc(&["inspect", path.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("computed (ok)"), "{out}");
    assert!(out.contains("n3* reach_avoid"), "{out}");
    let mut bytes = std::fs::read(&path).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 0x10;
    std::fs::write(&path, &bytes).unwrap();
    let (ok, out, err) = dvgc(&["inspect", path.to_str().unwrap()]);
    assert!(!ok);
    assert!(out.contains("MISMATCH"), "{out}");
    assert!(err.contains("CrcMismatch"), "{err}");
    let (ok, _, err) = dvgc(&["compile", "specs/herding.tl"]);
    assert!(!ok);
    assert!(
        err.contains("needs networks") && err.contains("--init random"),
        "{err}"
    );
    // Herding with seeded networks, `extra` flags after the seed.
    let compile_herding = |out: &std::path::Path, extra: &[&str]| {
        let mut args = vec![
            "compile",
            "specs/herding.tl",
            "--init",
            "random",
            "--seed",
            "2",
        ];
        args.extend_from_slice(extra);
        args.extend(["-o", out.to_str().unwrap()]);
        dvgc(&args)
    };
    let net = dir.join("herding.dvgb");
    let (ok, out, err) = compile_herding(&net, &[]);
    assert!(ok, "{err}");
    assert!(out.contains("random networks (seed 2)"), "{out}");
    let (ok, out, err) = dvgc(&["inspect", net.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(out.contains("oracle: networks"), "{out}");
    // Herding's safety obligations `G !c` are no node of its
    // decomposition (the leaf is `G (rh & !c)`): the filter watches the
    // guard, n6, without being told, where before it watched that leaf.
    let filtered = dir.join("herding-filtered.dvgb");
    let (ok, out, err) = compile_herding(&filtered, &["--safety-margin", "0.2"]);
    assert!(ok, "{err}");
    assert!(out.contains("7 nodes"), "{out}");
    let (ok, out, err) = dvgc(&["inspect", filtered.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(
        out.contains("safety filter: acts n6's policy while its Value is below 0.2"),
        "{out}"
    );
}

#[test]
fn firmware_builds_the_deployable_artifacts() {
    let dir = std::env::temp_dir().join(format!("dvgc-fw-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let blob = dir.join("g.dvgb");
    let (ok, _, err) = dvgc(&[
        "compile",
        "specs/two_goals.tl",
        "-o",
        blob.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let out = dir.join("fw");
    let (ok, stdout, err) = dvgc(&[
        "firmware",
        blob.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(stdout.contains("DSP kernel"), "{stdout}");
    let elf = std::fs::read(out.join("dvg-firmware-qemu.elf")).unwrap();
    assert_eq!(&elf[..4], b"\x7fELF");
    let lib = std::fs::read(out.join("crazyflie-app/libdvgapp.a")).unwrap();
    assert_eq!(&lib[..8], b"!<arch>\n");
    let header = std::fs::read_to_string(out.join("crazyflie-app/include/dvg_app.h")).unwrap();
    assert!(header.contains("dvg_app_on_packet"));
    assert!(std::fs::read_to_string(out.join("crazyflie-app/Kbuild"))
        .unwrap()
        .contains("libdvgapp.a"));
    let (ok, _, err) = dvgc(&[
        "firmware",
        "specs/two_goals.tl",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!ok, "a spec is not a blob");
    assert!(err.contains("not a valid blob"), "{err}");
    let (ok, _, err) = dvgc(&[
        "firmware",
        blob.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--agent",
        "1",
    ]);
    assert!(!ok, "two_goals has one agent");
    assert!(err.contains("not in the blob's team of 1"), "{err}");
    let (ok, _, err) = dvgc(&[
        "firmware",
        blob.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--crazyflie-firmware",
        "specs",
    ]);
    assert!(!ok, "specs/ is no firmware tree");
    assert!(err.contains("is not a crazyflie-firmware tree"), "{err}");
}

#[test]
fn train_eval_and_compile_a_policy_end_to_end() {
    let dir = std::env::temp_dir().join(format!("dvgc-train-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("b1.tl");
    let (ok, _, err) = dvgc(&["gen", "breadth", "1", "-o", spec.to_str().unwrap()]);
    assert!(ok, "{err}");
    let cfg = dir.join("tiny.toml");
    std::fs::write(
        &cfg,
        "envs = 64\nhidden = [16, 16]\neval_every = 0\nthreads = 2\n",
    )
    .unwrap();
    let out = dir.join("run");
    let (ok, stdout, err) = dvgc(&[
        "train",
        spec.to_str().unwrap(),
        "--steps",
        "6000",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    assert!(stdout.contains("success"), "{stdout}");
    for f in [
        "checkpoint.json",
        "curve.json",
        "curve.png",
        "eval.json",
        "robustness.png",
    ] {
        let meta = std::fs::metadata(out.join(f)).unwrap_or_else(|_| panic!("{f} missing"));
        assert!(meta.len() > 0, "{f} empty");
    }
    let ck = out.join("checkpoint.json");
    let (ok, stdout, err) = dvgc(&[
        "eval",
        spec.to_str().unwrap(),
        "--policy",
        ck.to_str().unwrap(),
        "--episodes",
        "8",
        "--json",
        "--paths",
        dir.join("paths.png").to_str().unwrap(),
        "--values",
        dir.join("values.png").to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    for f in ["paths.png", "values.png"] {
        let png = std::fs::read(dir.join(f)).unwrap_or_else(|_| panic!("{f} missing"));
        assert!(png.starts_with(b"\x89PNG") && png.len() > 10_000, "{f}");
    }
    let j: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let rate = j["success_rate"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&rate));
    assert_eq!(j["episodes"], 8);
    assert_eq!(j["robustness"].as_array().unwrap().len(), 8);
    // Crashes by node: as many as the simulator ended, each with the
    // breadth spec's `oob` or `obstacles` true where it ended (the VM's
    // propositions against the simulator's termination).
    let crashes = j["crashes"].as_array().unwrap();
    let count = |c: &serde_json::Value| c["count"].as_u64().unwrap();
    let total: u64 = crashes.iter().map(count).sum();
    assert_eq!(total, j["terminated"].as_u64().unwrap());
    // A doomed start crashes whatever the policy.
    assert!(j["doomed_starts"].as_u64().unwrap() <= total);
    for c in crashes {
        let hit: u64 = c["true_at_crash"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|h| h[0] == "oob" || h[0] == "obstacles")
            .map(|h| h[1].as_u64().unwrap())
            .sum();
        assert!(hit >= count(c), "{c}");
    }
    let (ok, _, err) = dvgc(&[
        "eval",
        spec.to_str().unwrap(),
        "--policy",
        ck.to_str().unwrap(),
        "--episodes",
        "8",
        "--paths",
        dir.join("failures.png").to_str().unwrap(),
        "--failures",
    ]);
    assert!(ok, "{err}");
    let png = std::fs::read(dir.join("failures.png")).expect("failures.png");
    assert!(png.starts_with(b"\x89PNG"));
    let blob = dir.join("b1.dvgb");
    let (ok, _, err) = dvgc(&[
        "compile",
        spec.to_str().unwrap(),
        "--policy",
        ck.to_str().unwrap(),
        "-o",
        blob.to_str().unwrap(),
    ]);
    assert!(ok, "{err}");
    let (ok, stdout, err) = dvgc(&["inspect", blob.to_str().unwrap()]);
    assert!(ok && stdout.contains("oracle: networks"), "{stdout}{err}");
    // The checkpoint does not fit another spec; a grid spec takes none.
    let (ok, _, err) = dvgc(&[
        "compile",
        "specs/herding.tl",
        "--policy",
        ck.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("different spec"), "{err}");
    let (ok, _, err) = dvgc(&[
        "compile",
        "specs/two_goals.tl",
        "--policy",
        ck.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("grid spec"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

/// A run stopped at half its budget and resumed (`--resume --steps`, the
/// settings taken from the snapshot) ends with the checkpoint the whole run
/// trained uninterrupted writes, byte for byte; resuming where no run left
/// a snapshot, or with another seed, is refused with the reason.
#[test]
fn a_resumed_run_ends_where_the_whole_run_does() {
    let dir = std::env::temp_dir().join(format!("dvgc-resume-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let spec = dir.join("d2.tl");
    let (ok, _, err) = dvgc(&["gen", "depth", "2", "-o", spec.to_str().unwrap()]);
    assert!(ok, "{err}");
    let cfg = dir.join("tiny.toml");
    std::fs::write(
        &cfg,
        "envs = 32\nhidden = [16, 16]\neval_every = 1920\neval_episodes = 8\nkeep_best = true\nthreads = 2\n",
    )
    .unwrap();
    let train = |out: &str, steps: &str, more: &[&str]| {
        let out = dir.join(out);
        let mut args = vec![
            "train",
            spec.to_str().unwrap(),
            "--steps",
            steps,
            "--out",
            out.to_str().unwrap(),
        ];
        args.extend(more);
        let (ok, _, err) = dvgc(&args);
        (ok, err, out)
    };
    let config = ["--config", cfg.to_str().unwrap()];
    let (ok, err, whole) = train("whole", "7680", &config);
    assert!(ok, "{err}");
    let (ok, err, part) = train("part", "3840", &config);
    assert!(ok, "{err}");
    let (ok, err, _) = train("part", "7680", &["--resume"]);
    assert!(ok && err.contains("resuming from"), "{err}");
    let read = |d: &std::path::Path| std::fs::read(d.join("checkpoint.json")).unwrap();
    assert!(
        read(&part) == read(&whole),
        "the resumed run's checkpoint differs"
    );
    let (ok, err, _) = train("part", "7680", &["--resume", "--seed", "5"]);
    assert!(!ok && err.contains("differing: seed"), "{err}");
    let (ok, err, _) = train("nothing", "7680", &["--resume"]);
    assert!(!ok && err.contains("nothing to resume"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn train_rejects_bad_settings_and_grid_worlds() {
    let dir = std::env::temp_dir().join(format!("dvgc-train-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("bad.toml");
    std::fs::write(&cfg, "envz = 4\n").unwrap();
    let (ok, _, err) = dvgc(&[
        "train",
        "specs/herding.tl",
        "--config",
        cfg.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("envz"), "{err}");
    std::fs::write(&cfg, "hidden = [512]\n").unwrap();
    let (ok, _, err) = dvgc(&[
        "train",
        "specs/herding.tl",
        "--config",
        cfg.to_str().unwrap(),
    ]);
    assert!(!ok && err.contains("256"), "{err}");
    let (ok, _, err) = dvgc(&["train", "specs/two_goals.tl", "--steps", "10"]);
    assert!(
        !ok && err.contains("no simulator") && err.contains("dvgc solve"),
        "{err}"
    );
    let (ok, _, err) = dvgc(&["eval", "specs/herding.tl", "--policy", "/nonexistent.json"]);
    assert!(!ok && err.contains("cannot read checkpoint"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_closed_pipe_ends_the_output_without_a_panic() {
    use std::io::Read;
    use std::process::Stdio;
    let mut child = Command::new(env!("CARGO_BIN_EXE_dvgc"))
        .args(["dvg", "/dev/stdin", "--format", "json"])
        .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run dvgc");
    {
        let spec = dvgc::gen::spec_text(dvgc::gen::Family::Breadth, 10).unwrap();
        let mut stdin = child.stdin.take().unwrap();
        std::io::Write::write_all(&mut stdin, spec.as_bytes()).unwrap();
    }
    let mut first = [0u8; 16];
    let mut stdout = child.stdout.take().unwrap();
    stdout.read_exact(&mut first).unwrap();
    drop(stdout);
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
}
