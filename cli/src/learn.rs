//! `dvgc train` and `dvgc eval`: training a continuous spec's policy with
//! a progress bar, its checkpoint, curve and pictures, and evaluating a
//! checkpoint (float networks or the int8 blob through the runtime).

use std::path::{Path, PathBuf};

use miette::{IntoDiagnostic, Report, WrapErr};

use crate::{read_source, stem};
use dvg_train::Algo;
use dvgc::spec_to_dvg;

struct Bar(indicatif::ProgressBar, PathBuf);

/// Where `dvgc train` keeps the run so far, in its output folder.
const SNAPSHOT: &str = "snapshot.json";

impl dvg_train::Progress for Bar {
    fn snapshot(&mut self, s: &dvg_train::Snapshot) {
        if let Err(e) = s.save(&self.1.join(SNAPSHOT)) {
            self.0.println(format!("{e} (training goes on)"));
        }
    }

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
            let shares = if p.envs_per_node.is_empty() {
                String::new()
            } else {
                let counts: Vec<String> = p.envs_per_node.iter().map(|c| c.to_string()).collect();
                format!(", environments per node {}", counts.join(" "))
            };
            self.0.println(format!(
                "{:>12} steps: success {:.1} %, crash rate {:.3}, value loss {:.4}{shares}",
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

/// The command line's overrides of the budget and seed.
pub(crate) struct Budget {
    pub steps: Option<u64>,
    pub seed: Option<u64>,
}

pub(crate) fn train(
    file: &Path,
    Budget { steps, seed }: Budget,
    out: Option<PathBuf>,
    config: Option<PathBuf>,
    algo: Option<Algo>,
    resume: bool,
) -> miette::Result<()> {
    use dvg_train::Config;
    let source = read_source(file)?;
    let (spec, dvg) = spec_to_dvg(&source).map_err(Report::new)?;
    dvgc::require_rules_nodes(&spec, &dvg).map_err(Report::new)?;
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
    let overridden = |cfg: &mut Config| {
        if let Some(s) = steps {
            cfg.steps = s;
        }
        if let Some(s) = seed {
            cfg.seed = s;
        }
        if let Some(a) = algo {
            cfg.algo = a;
        }
    };
    overridden(&mut cfg);
    cfg.check().into_diagnostic()?;
    let algo_name = cfg.algo.name();
    let stem = stem(file);
    let dir = out
        .unwrap_or_else(|| PathBuf::from("out").join(format!("{stem}-{algo_name}-s{}", cfg.seed)));
    std::fs::create_dir_all(&dir)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot create `{}`", dir.display()))?;
    let snapshot_path = dir.join(SNAPSHOT);
    let snapshot = if resume {
        let s = dvg_train::Snapshot::load(&snapshot_path).into_diagnostic().wrap_err(
            "nothing to resume: `--resume` goes on from the snapshot a run with the same `--out` wrote",
        )?;
        eprintln!(
            "resuming from `{}` at {} env steps",
            snapshot_path.display(),
            s.env_steps()
        );
        // Without `--config`, the settings are the run's own.
        if config.is_none() {
            cfg = s.config().clone();
            overridden(&mut cfg);
        }
        Some(s)
    } else {
        if snapshot_path.exists() {
            eprintln!(
                "note: training afresh replaces `{}` of an earlier run (`--resume` goes on from it)",
                snapshot_path.display()
            );
        }
        None
    };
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
    if let Some(s) = &snapshot {
        pb.set_position(s.env_steps());
    }
    let mut bar = Bar(pb, dir.clone());
    let trained = dvg_train::train_from(&spec, &dvg, &cfg, snapshot, &mut bar).into_diagnostic()?;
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
    let shares_drawn = dvg_train::plot::shares(&dir.join("shares.png"), &stem, &trained.curve)
        .into_diagnostic()?;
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
        "wrote {} (and curve.json, curve.png, eval.json, robustness.png{})",
        ck.display(),
        if shares_drawn { ", shares.png" } else { "" }
    );
    Ok(())
}

pub(crate) fn read_checkpoint(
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

/// The Avoid node a guard's DVG flies: its guard (the `G` of the spec's
/// safety obligations), or its only Avoid node.
fn guard_avoid_node(dvg: &dvgc::dvg::Dvg) -> miette::Result<usize> {
    let avoid: Vec<usize> = (0..dvg.nodes.len())
        .filter(|&i| dvg.nodes[i].kind == dvgc::NodeKind::Avoid)
        .collect();
    match (dvg.guard, avoid.as_slice()) {
        (Some(g), _) => Ok(g.index()),
        (None, [one]) => Ok(*one),
        (None, []) => Err(miette::miette!(
            help = "a guard's spec is a `G` of propositions, such as `G !(ob | oob)`",
            "the guard's spec has no Avoid node"
        )),
        (None, _) => Err(miette::miette!(
            help = "give the guard a spec with one `G` of propositions",
            "the guard's spec has several Avoid nodes and no guard"
        )),
    }
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn eval(
    file: &Path,
    policy: &Path,
    episodes: usize,
    seed: u64,
    json: bool,
    [plot, paths, values]: [Option<PathBuf>; 3],
    failures: bool,
    int8: bool,
    safety: Option<(f32, f32)>,
    guard: Option<(PathBuf, PathBuf)>,
) -> miette::Result<()> {
    if episodes == 0 {
        return Err(miette::miette!(
            help = "pass e.g. `--episodes 256`",
            "`--episodes` must be at least 1"
        ));
    }
    if safety.is_some() && !int8 && guard.is_none() {
        return Err(miette::miette!(
            help = "add `--int8` (the blob's filter on the policy's own Avoid node) or `--guard CK --guard-spec FILE` (a guard trained on its own)",
            "`--safety-margin` sets a filter's margin, and there is no filter"
        ));
    }
    let source = read_source(file)?;
    let (spec, dvg) = spec_to_dvg(&source).map_err(Report::new)?;
    dvgc::require_rules_nodes(&spec, &dvg).map_err(Report::new)?;
    let ck = read_checkpoint(policy, &spec, &dvg)?;
    let threads = std::thread::available_parallelism().map_or(2, |n| n.get());
    let mut r = if let (Some((guard_file, guard_ck)), Some((engage, release))) = (&guard, safety) {
        let guard_source = read_source(guard_file)?;
        let (guard_spec, guard_dvg) = spec_to_dvg(&guard_source).map_err(Report::new)?;
        let node =
            guard_avoid_node(&guard_dvg).wrap_err_with(|| format!("`{}`", guard_file.display()))?;
        let guard_ck = read_checkpoint(guard_ck, &guard_spec, &guard_dvg)?;
        let g = dvg_train::eval::Guard {
            ck: &guard_ck,
            node,
            engage_below: engage,
            release_at: release,
        };
        dvg_train::eval::evaluate_guarded(&spec, &dvg, &ck, &g, episodes, seed, threads)
    } else if let Some((engage, release)) = safety {
        let blob = dvg_train::eval::int8_blob(&spec, &dvg, &ck).into_diagnostic()?;
        let blob =
            dvgc::blob::with_safety_filter(&blob, &dvg, None, engage, release).into_diagnostic()?;
        dvg_train::eval::evaluate_blob(&spec, &dvg, &ck, &blob, episodes, seed, threads)
    } else if int8 {
        dvg_train::eval::evaluate_int8(&spec, &dvg, &ck, episodes, seed, threads)
    } else {
        dvg_train::eval::evaluate(&spec, &dvg, &ck, episodes, seed, threads)
    }
    .into_diagnostic()?;
    r.doomed_starts =
        dvg_train::eval::doomed_starts(&spec, &dvg, episodes, seed).into_diagnostic()?;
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
        let task = dvg_train::task::Task::new(&spec, &dvg).into_diagnostic()?;
        let title = file.display().to_string();
        if failures {
            let mut failed = r.clone();
            failed.paths.retain(|p| p.robustness <= 0.0);
            let title = format!("{title}, failed episodes only");
            dvg_train::plot::paths(p, &title, &failed, &task.env, 16).into_diagnostic()?;
        } else {
            dvg_train::plot::paths(p, &title, &r, &task.env, 16).into_diagnostic()?;
        }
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
    if let Some(d) = r.doomed_starts {
        println!(
            "{d} of the {} starts are doomed (no command sequence avoids the crash): success ≤ {:.1} %",
            r.episodes,
            100.0 * (1.0 - d as f64 / r.episodes.max(1) as f64)
        );
    }
    if let (Some(n), Some(a)) = (r.node_agreement, r.action_agreement) {
        println!(
            "the float networks on the same states: same node on {:.2} %, same joint action on {:.2} % of steps",
            100.0 * n,
            100.0 * a
        );
    }
    if let (Some((engage, release)), Some(f)) = (safety, r.filter_share) {
        println!(
            "{} (below {engage}, until {release}): acted on {:.2} % of steps",
            match &guard {
                Some((_, ck)) => format!("guard `{}`", ck.display()),
                None => "safety filter".to_string(),
            },
            100.0 * f
        );
    }
    println!("satisfaction per conjunct:");
    for c in &r.conjuncts {
        println!("  {:>6.1} %  {}", 100.0 * c.satisfaction_rate, c.formula);
    }
    if !r.crashes.is_empty() {
        println!("crashes by the node acting (what held at the crash; median step):");
        print_by_node(&r.crashes, true);
    }
    for v in r.violations.iter().filter(|v| v.episodes > 0) {
        println!(
            "`{}` broken on {} episodes, first by the node acting (what held; median step):",
            v.conjunct, v.episodes
        );
        print_by_node(&v.by_node, false);
    }
    println!("robustness histogram:");
    let top = r.tallest_bin();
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

/// Episodes grouped by the node acting before an event, a line each (with
/// the node's formula for crashes; a violation's conjunct heads its list).
fn print_by_node(groups: &[dvg_train::eval::Crashes], formula: bool) {
    for c in groups {
        let node = c.node.map_or("no node".to_owned(), |n| format!("n{n}"));
        let held: Vec<String> = c
            .true_at_crash
            .iter()
            .map(|(name, k)| format!("{name} {k}"))
            .collect();
        let text = if formula {
            c.formula.as_deref().unwrap_or("")
        } else {
            ""
        };
        let out: Vec<String> = c
            .agents_out
            .iter()
            .map(|(i, k)| format!("agent{i} {k}"))
            .collect();
        let who = if out.is_empty() {
            String::new()
        } else {
            format!("; out: {}", out.join(", "))
        };
        println!(
            "  {:>4}  {node} {text}  ({}; step {}{who})",
            c.count,
            held.join(", "),
            c.median_step
        );
    }
}
