//! Result records shared by the learning benchmarks (`breadth_depth`,
//! `tasks`): runs append to `bench/results/<name>.json` under a lock, so
//! that runs in parallel, on one machine or several, never lose each
//! other's records, and a progress line every few million steps.

use std::path::{Path, PathBuf};

use dvg_train::{self as train, Algo, Config};
use serde_json::Value;

/// Prints a line every 2 M environment steps and at every validation.
pub struct Every(pub u64);

impl train::Progress for Every {
    fn iteration(&mut self, p: &train::CurvePoint, _: &[f64]) {
        if p.env_steps >= self.0 || p.success_rate.is_some() {
            while self.0 <= p.env_steps {
                self.0 += 2_000_000;
            }
            let validation = p.success_rate.map_or(String::new(), |s| {
                format!(", validation {:.1} %", 100.0 * s)
            });
            eprintln!(
                "  {:>9} steps, {:.0} s, {:.0} steps/s, value loss {:.4}, crash rate {:.3}{validation}",
                p.env_steps,
                p.wall_s,
                p.env_steps as f64 / p.wall_s.max(1e-9),
                p.value_loss,
                p.crash_rate
            );
        }
    }
}

/// [`Every`]'s lines, and the run so far kept in `.0` after every
/// validation, so that a stopped run goes on from there when started
/// again ([`crate::learning::train_run`]).
struct Resumable(PathBuf, Every);

impl train::Progress for Resumable {
    fn iteration(&mut self, p: &train::CurvePoint, per_node: &[f64]) {
        self.1.iteration(p, per_node);
    }

    fn snapshot(&mut self, s: &train::Snapshot) {
        if let Err(e) = s.save(&self.0) {
            eprintln!("{e} (training goes on)");
        }
    }
}

/// Trains `cfg` on the spec with [`Every`]'s lines, going on from the
/// snapshot a stopped run of this binary's revision left in `ck_dir`
/// (`snapshot-<rev>.json`, kept after every validation: the result is
/// the uninterrupted run's), and keeps the kept checkpoint there as
/// `checkpoint.json` (out/ is ignored by git; the checkpoint is for
/// re-evaluation). Returns the result and the snapshot's path, to be
/// removed once the run is recorded. A binary of another revision trains
/// afresh: its training would not be the same.
pub fn train_resumable(
    spec: &dvgc::spec::Spec,
    dvg: &dvgc::dvg::Dvg,
    cfg: &Config,
    ck_dir: &Path,
) -> Result<(train::Trained, PathBuf), String> {
    std::fs::create_dir_all(ck_dir)
        .map_err(|e| format!("cannot create `{}`: {e}", ck_dir.display()))?;
    let snapshot = ck_dir.join(format!("snapshot-{}.json", crate::revision()));
    let resume = if snapshot.exists() {
        match train::Snapshot::load(&snapshot) {
            Ok(s) => {
                eprintln!(
                    "  resuming from `{}` at {} env steps",
                    snapshot.display(),
                    s.env_steps()
                );
                Some(s)
            }
            Err(e) => {
                eprintln!("  {e}: training afresh");
                None
            }
        }
    } else {
        None
    };
    let mut progress = Resumable(snapshot.clone(), Every(2_000_000));
    let trained =
        train::train_from(spec, dvg, cfg, resume, &mut progress).map_err(|e| e.to_string())?;
    let kept = trained
        .checkpoint
        .to_json()
        .map_err(|e| e.to_string())
        .and_then(|text| {
            std::fs::write(ck_dir.join("checkpoint.json"), text).map_err(|e| e.to_string())
        });
    if let Err(e) = kept {
        eprintln!("cannot keep the checkpoint in `{}`: {e}", ck_dir.display());
    }
    Ok((trained, snapshot))
}

/// Removes a recorded run's snapshot ([`train_resumable`]), which would
/// only make a retraining resume at the end.
pub fn forget_snapshot(snapshot: &Path) {
    if let Err(e) = std::fs::remove_file(snapshot) {
        eprintln!("cannot remove `{}`: {e}", snapshot.display());
    }
}

/// A lock file next to the results (`…json.lock`) held while a run loads,
/// appends and saves, so runs in parallel never lose each other's records.
/// A lock still there after a minute is taken to be left by a killed run.
pub struct Lock(PathBuf);

impl Lock {
    pub fn take(results: &Path) -> Lock {
        let lock = results.with_extension("json.lock");
        for _ in 0..600 {
            if std::fs::File::create_new(&lock).is_ok() {
                return Lock(lock);
            }
            std::thread::sleep(std::time::Duration::from_millis(100));
        }
        eprintln!("taking the stale lock {}", lock.display());
        Lock(lock)
    }
}

impl Drop for Lock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// The runs recorded in a results file; none if it does not exist yet.
/// A file that exists but cannot be read as results stops the benchmark
/// with its name: writing over it would lose every record in it.
pub fn load(path: &Path) -> Vec<Value> {
    try_load(path).unwrap_or_else(|e| {
        eprintln!("error: {e}; fix or move it, nothing was written");
        std::process::exit(2)
    })
}

fn try_load(path: &Path) -> Result<Vec<Value>, String> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(format!("cannot read `{}`: {e}", path.display())),
    };
    let doc: Value = serde_json::from_str(&text)
        .map_err(|e| format!("`{}` is not JSON: {e}", path.display()))?;
    doc["runs"]
        .as_array()
        .cloned()
        .ok_or_else(|| format!("`{}` has no `runs` array", path.display()))
}

/// Appends `record` to the `runs` of `bench/results/<name>.json` (made
/// with `header`'s fields if new), under the lock. Older records are read
/// and written back unchanged: serde_json's `float_roundtrip` parses every
/// float to the same `f64` that wrote it.
pub fn append(name: &str, header: Value, record: Value) {
    let path = crate::results_path(name);
    let lock = Lock::take(&path);
    let mut runs = match try_load(&path) {
        Ok(runs) => runs,
        Err(e) => {
            drop(lock);
            eprintln!("error: {e}; fix or move it, nothing was written");
            std::process::exit(2)
        }
    };
    runs.push(record);
    let mut doc = header;
    doc["runs"] = Value::Array(runs);
    crate::write_results(name, &doc);
    drop(lock);
}

/// A record's identity: FNV-1a of its JSON text, in hex (serde_json keeps
/// the keys' order, so a record read back from a file has the text it was
/// written with). A re-evaluation names the
/// run it evaluates by this id.
pub fn record_id(v: &Value) -> String {
    let text = serde_json::to_string(v).expect("records serialise");
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// The records as they stand now: a re-evaluation (a record with
/// `reeval_of`) or a retraining (`retrain_of`, `--again`) takes the place
/// of the run it names, the latest one winning; every other record is
/// kept as it is, in order.
pub fn latest(runs: &[Value]) -> Vec<Value> {
    let mut out: Vec<Value> = Vec::new();
    let mut at: std::collections::HashMap<String, usize> = std::collections::HashMap::new();
    for v in runs {
        let reeval = v["reeval_of"].as_str();
        match reeval.or(v["retrain_of"].as_str()) {
            Some(of) => match at.get(of) {
                Some(&i) => {
                    out[i] = v.clone();
                    // A retraining is a run of its own: later
                    // re-evaluations name it.
                    if reeval.is_none() {
                        at.insert(record_id(v), i);
                    }
                }
                None => eprintln!("a record in place of {of}, a run not in the records: skipped"),
            },
            None => {
                at.insert(record_id(v), out.len());
                out.push(v.clone());
            }
        }
    }
    out
}

/// The id of the run a standing record (from [`latest`]) stands for: its
/// own, or the run's it re-evaluates.
pub fn standing_id(v: &Value) -> String {
    v["reeval_of"]
        .as_str()
        .map_or_else(|| record_id(v), str::to_owned)
}

/// Merges the runs of result files written elsewhere (other hosts of a
/// sweep) into `into`, under its lock: every record of `from` that `into`
/// lacks is appended, in order; records already there (equal JSON) are
/// not repeated. Returns (appended, already there). A file that cannot be
/// read or has no `runs` is an error naming it, and nothing is written.
pub fn merge(into: &Path, header: Value, from: &[PathBuf]) -> Result<(usize, usize), String> {
    let mut incoming = Vec::new();
    for f in from {
        if !f.exists() {
            return Err(format!("no results file `{}`", f.display()));
        }
        incoming.extend(try_load(f)?);
    }
    let lock = Lock::take(into);
    let mut runs = try_load(into)?;
    let mut seen: std::collections::HashSet<String> = runs.iter().map(record_id).collect();
    let (mut added, mut already) = (0, 0);
    for v in incoming {
        if seen.insert(record_id(&v)) {
            runs.push(v);
            added += 1;
        } else {
            already += 1;
        }
    }
    if added > 0 {
        let mut doc = header;
        doc["runs"] = Value::Array(runs);
        crate::write_results_to(into, &doc);
    }
    drop(lock);
    Ok((added, already))
}

/// The spec family a record names (`"breadth"`, `"depth"`, `"agents"`,
/// as `Family` serialises).
pub fn family_of(v: &Value) -> Option<dvgc::gen::Family> {
    serde_json::from_value(v["family"].clone()).ok()
}

/// Where a run of `bench/breadth_depth` keeps its checkpoint (out/ is
/// not in git): one folder per setup, so runs of other settings do not
/// overwrite it.
pub fn checkpoint_dir(setup: &str, family: &str, n: usize, algo: &str, seed: u64) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../out/bench")
        .join(setup)
        .join(format!("{family}{n}-{algo}-s{seed}"))
}

/// The arguments of one learning run, shared by the learning benchmarks.
#[derive(clap::Args)]
pub struct RunArgs {
    /// The algorithm of a single run.
    #[arg(long, value_enum, default_value = "vdppo")]
    pub algo: AlgoArg,
    /// The seed of a single run.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Environment steps per run.
    #[arg(long, default_value_t = 20_000_000)]
    pub steps: u64,
    /// Training settings (default bench/configs/budget_20m.toml).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum AlgoArg {
    Vdppo,
    Ppo,
    Lcrl,
    PpoLstm,
    /// TL-MPPI, a planner (bench/tasks; bench/breadth_depth trains only
    /// and refuses it).
    Mppi,
}

/// The settings file the learning benchmarks use unless `--config` names
/// another (in bench/configs/).
pub const BUDGET_CONFIG: &str = "budget_20m.toml";

/// The settings frozen for the report plan (docs/train.md, "Reporting
/// protocol"): the budget settings with entry starts at 0.2 and
/// difficulty shares at 0.5, chosen on development runs only (no report
/// run had been made with entry starts alone). `breadth_depth --plan
/// --report` is run with them, and
/// bench/baselines trains VDPPO with them, so the comparison is against
/// the VDPPO that is reported, not an older setup.
pub const REPORT_PLAN_CONFIG: &str = "difficulty_20m.toml";

/// What the pictures of a setup add to their names: nothing for the
/// budget settings, `_<file stem>` for any other settings file, so that
/// runs of other settings do not draw over the budget setup's pictures.
pub fn picture_suffix(settings: &str) -> String {
    if settings == BUDGET_CONFIG {
        String::new()
    } else {
        format!("_{}", settings.strip_suffix(".toml").unwrap_or(settings))
    }
}

impl RunArgs {
    pub fn algo(&self) -> Algo {
        match self.algo {
            AlgoArg::Vdppo => Algo::Vdppo,
            AlgoArg::Ppo => Algo::Ppo,
            AlgoArg::Lcrl => Algo::Lcrl,
            AlgoArg::PpoLstm => Algo::PpoLstm,
            AlgoArg::Mppi => Algo::Mppi,
        }
    }

    /// The settings file's path (default bench/configs/[`BUDGET_CONFIG`]).
    pub fn config_path(&self) -> PathBuf {
        self.config
            .clone()
            .unwrap_or_else(|| crate::configs_dir().join(BUDGET_CONFIG))
    }

    /// The settings file's name, for pictures that show one setup.
    pub fn config_name(&self) -> String {
        settings_name(&self.config_path())
    }

    /// The training settings `--config` names (or the budget config),
    /// exiting with the reason when they cannot be read.
    pub fn base_config(&self) -> Config {
        read_config(&self.config_path())
    }
}

/// The training settings in a settings file, exiting with the reason
/// when they cannot be read.
pub fn read_config(path: &Path) -> Config {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| {
        eprintln!("error: cannot read {}: {e}", path.display());
        std::process::exit(2)
    });
    Config::from_toml(&text).unwrap_or_else(|e| {
        eprintln!("error: {}: {e}", path.display());
        std::process::exit(2)
    })
}

/// A settings file's name, for pictures that show one setup.
pub fn settings_name(path: &Path) -> String {
    path.file_name().map_or_else(
        || path.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    )
}

/// Merges other hosts' results files into `into` ([`merge`]), saying
/// what it added; exits with the reason when it cannot, merging nothing.
pub fn merge_or_exit(into: &Path, header: Value, from: &[PathBuf]) {
    match merge(into, header, from) {
        Ok((added, already)) => eprintln!("merged: {added} records added, {already} already there"),
        Err(e) => {
            eprintln!("error: {e}; nothing was merged");
            std::process::exit(2)
        }
    }
}

/// An algorithm's name in records.
pub fn algo_name(a: Algo) -> &'static str {
    a.name()
}

/// The algorithm a record names.
pub fn algo_of(name: &str) -> Option<Algo> {
    [
        Algo::Vdppo,
        Algo::Ppo,
        Algo::PpoLstm,
        Algo::Lcrl,
        Algo::Mppi,
    ]
    .into_iter()
    .find(|a| a.name() == name)
}

/// What makes two runs of a case comparable: the simulator and its
/// version (`sim`), the spec text and every training setting but the
/// algorithm, seed, budget and thread count (FNV-1a of them, in hex).
/// Runs of an older setup stay in a results file as history but are
/// neither skipped by a plan nor plotted. `safety_bound` (and its floor)
/// does not enter a PPO run's key: PPO has no DVG nodes and never reads it
/// (the test `ppo_ignores_vdppo_only_settings` checks the checkpoints are
/// identical), so PPO runs stay current when only it changes.
pub fn setup_key(spec_text: &str, sim: &str, cfg: &Config, algo: Algo) -> String {
    let norm = Config {
        algo: Algo::Vdppo,
        seed: 0,
        steps: 0,
        threads: 1,
        safety_bound: cfg.safety_bound && algo == Algo::Vdppo,
        safety_bound_floor: cfg.safety_bound_floor.filter(|_| algo == Algo::Vdppo),
        ..cfg.clone()
    };
    let settings = serde_json::to_string(&norm).expect("settings serialise");
    key_of_parts(spec_text, sim, &settings)
}

/// FNV-1a of the spec text, the simulator and the settings (JSON), NUL
/// between them, in hex: the setup key of any method's run.
pub fn key_of_parts(spec_text: &str, sim: &str, settings: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let text = spec_text.bytes().chain([0]).chain(sim.bytes()).chain([0]);
    for b in text.chain(settings.bytes()) {
        h = (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// A run's periodic validations, `[env steps, success]` each: how it
/// learned, and which checkpoint `keep_best` kept.
pub fn validation(trained: &train::Trained) -> Value {
    trained
        .curve
        .iter()
        .filter_map(|p| p.success_rate.map(|s| serde_json::json!([p.env_steps, s])))
        .collect()
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    #[test]
    fn pictures_of_other_settings_keep_their_own_names() {
        assert_eq!(super::picture_suffix("budget_20m.toml"), "");
        assert_eq!(super::picture_suffix("entry02_20m.toml"), "_entry02_20m");
    }

    fn results_file(
        dir: &std::path::Path,
        name: &str,
        runs: &[serde_json::Value],
    ) -> std::path::PathBuf {
        let p = dir.join(name);
        let doc = json!({ "benchmark": "t", "runs": runs });
        std::fs::write(&p, serde_json::to_string_pretty(&doc).unwrap()).unwrap();
        p
    }

    /// Two hosts started from the same records and each added runs:
    /// merging both keeps every run once, in order, and merging again adds
    /// nothing.
    #[test]
    fn merging_hosts_loses_and_repeats_nothing() {
        let dir = std::env::temp_dir().join(format!("dvg-merge-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let run = |seed: u64, s: f64| json!({ "seed": seed, "success_rate": s });
        let shared = [run(0, 0.5)];
        let into = results_file(&dir, "main.json", &shared);
        let a = results_file(&dir, "a.json", &[run(0, 0.5), run(1000, 0.9)]);
        let b = results_file(
            &dir,
            "b.json",
            &[run(0, 0.5), run(1001, 0.8), run(1002, 0.7)],
        );
        let got =
            super::merge(&into, json!({ "benchmark": "t" }), &[a.clone(), b.clone()]).unwrap();
        assert_eq!(got, (3, 2));
        let runs = super::load(&into);
        let seeds: Vec<u64> = runs.iter().map(|v| v["seed"].as_u64().unwrap()).collect();
        assert_eq!(seeds, [0, 1000, 1001, 1002]);
        assert_eq!(super::merge(&into, json!({}), &[a, b]).unwrap(), (0, 5));
        // A broken file is named and nothing is written.
        let bad = dir.join("bad.json");
        std::fs::write(&bad, "{ not json").unwrap();
        let e = super::merge(&into, json!({}), &[bad]).unwrap_err();
        assert!(e.contains("bad.json"), "{e}");
        assert_eq!(super::load(&into).len(), 4);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A re-evaluation takes its run's place; the run itself stays in
    /// the records.
    #[test]
    fn the_latest_evaluation_stands_for_its_run() {
        let a = json!({ "seed": 0, "success_rate": 0.5 });
        let b = json!({ "seed": 1, "success_rate": 0.6 });
        let id = super::record_id(&a);
        let r1 = json!({ "seed": 0, "success_rate": 0.7, "reeval_of": id });
        let r2 = json!({ "seed": 0, "success_rate": 0.8, "reeval_of": id });
        let now = super::latest(&[a.clone(), b.clone(), r1, r2.clone()]);
        assert_eq!(now, vec![r2, b]);
        assert_ne!(super::record_id(&a), super::record_id(&now[1]));
    }

    /// A retraining takes its run's place, a re-evaluation of the
    /// retraining takes the retraining's, and a record in place of a run
    /// that is not there is left out.
    #[test]
    fn a_retraining_stands_for_its_run() {
        let a = json!({ "seed": 0, "success_rate": 0.5 });
        let b = json!({ "seed": 1, "success_rate": 0.6 });
        let again = json!({ "seed": 0, "success_rate": 0.9, "retrain_of": super::record_id(&a) });
        assert_eq!(
            super::latest(&[a.clone(), b.clone(), again.clone()]),
            vec![again.clone(), b.clone()]
        );
        let id = super::standing_id(&again);
        assert_eq!(id, super::record_id(&again));
        let mut reeval = again.clone();
        reeval["reeval_of"] = json!(id);
        reeval["success_rate"] = json!(0.8);
        assert_eq!(super::standing_id(&reeval), id);
        let stray = json!({ "seed": 2, "retrain_of": "0000000000000000" });
        assert_eq!(
            super::latest(&[a, b.clone(), again, reeval.clone(), stray]),
            vec![reeval, b]
        );
    }
    /// Reading the recorded results and writing them again changes no
    /// byte (it changed the last digit of some floats before
    /// `float_roundtrip`).
    #[test]
    fn records_survive_a_load_and_save() {
        let path = crate::results_path("breadth_depth");
        let text = std::fs::read_to_string(&path).unwrap();
        let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
        assert_eq!(serde_json::to_string_pretty(&doc).unwrap() + "\n", text);
    }

    /// The shared setup key is the one the records were written with: the
    /// last agents-2 record of breadth_depth (written before the key moved
    /// here) has the key of its case under the budget config.
    #[test]
    fn setup_keys_match_recorded_runs() {
        let path = crate::results_path("breadth_depth");
        let runs = super::load(&path);
        let last = runs
            .iter()
            .rev()
            .find(|v| v["family"] == "agents" && v["n"] == 2 && v["algo"] == "vdppo")
            .expect("an agents-2 record");
        let text = dvgc::gen::spec_text(dvgc::gen::Family::Agents, 2).unwrap();
        let cfg_path = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/budget_20m.toml");
        let cfg =
            dvg_train::Config::from_toml(&std::fs::read_to_string(cfg_path).unwrap()).unwrap();
        let sim = format!("double_int v{}", dvg_sim::double_int::VERSION);
        let key = super::setup_key(&text, &sim, &cfg, dvg_train::Algo::Vdppo);
        assert_eq!(last["setup"], key.as_str());
    }
}
