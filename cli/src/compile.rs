//! `dvgc compile` and `dvgc inspect`: a spec to a blob (exact DP tables
//! for grids; trained or seeded networks for continuous specs), and a
//! blob's description.

use std::path::{Path, PathBuf};

use miette::{IntoDiagnostic, Report, WrapErr};

use crate::{read_source, stem};
use dvgc::spec_to_dvg;

/// Where the networks of a continuous spec come from.
pub(crate) enum Networks {
    /// A trained checkpoint.
    Trained(PathBuf),
    /// Seeded random networks (exercising the pipeline without training).
    Random(u64),
}

/// A runtime safety filter to put in the blob.
pub(crate) struct Safety {
    pub node: Option<usize>,
    pub engage_below: f32,
    pub release_at: f32,
}

pub(crate) fn compile(
    file: &Path,
    output: Option<PathBuf>,
    gamma: f64,
    networks: Option<Networks>,
    safety: Option<Safety>,
) -> miette::Result<()> {
    let source = read_source(file)?;
    let (spec, dvg) = spec_to_dvg(&source).map_err(Report::new)?;
    let out = output.unwrap_or_else(|| PathBuf::from("out").join(format!("{}.dvgb", stem(file))));
    let continuous = !matches!(spec.env.kind, dvgc::spec::EnvKind::Grid(_));
    if continuous {
        // Networks exist for the rules' nodes only; a grid's tableau
        // groups run on the exact tables.
        dvgc::require_rules_nodes(&spec, &dvg).map_err(Report::new)?;
    }
    let (blob, what) = match (continuous, networks) {
        (false, None) => {
            let problem = dvgc::solve::GridProblem::from_spec(&spec).into_diagnostic()?;
            let sol = dvgc::solve::solve(&dvg, &problem, gamma).into_diagnostic()?;
            let blob = dvgc::blob::grid_blob(&spec, &dvg, &problem, &sol).into_diagnostic()?;
            let roots = sol.root_values(&dvg);
            let lo = roots.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = roots.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let what = format!(
                "{} states, gamma {gamma}; V*[spec] from {lo} to {hi}",
                problem.num_states()
            );
            (blob, what)
        }
        (false, Some(_)) => {
            return Err(miette::miette!(
                help = "grid specs are solved exactly by dynamic programming; drop `--policy` and `--init`",
                "`{}` is a grid spec: it takes no networks",
                file.display()
            ))
        }
        (true, None) => {
            return Err(miette::miette!(
                help = "train one with `dvgc train FILE` and pass `--policy DIR/checkpoint.json`, or `--init random --seed S` to exercise the pipeline with seeded networks",
                "`{}` uses `env {}`: compiling it needs networks",
                file.display(),
                spec.env.name
            ))
        }
        (true, Some(Networks::Trained(path))) => {
            let ck = crate::learn::read_checkpoint(&path, &spec, &dvg)?;
            let policy = dvg_train::export(&spec, &dvg, &ck)
                .into_diagnostic()
                .wrap_err_with(|| format!("`{}`", path.display()))?;
            let blob =
                dvgc::blob::networks::network_blob(&spec, &dvg, &policy).into_diagnostic()?;
            let what = format!(
                "networks from `{}` ({} env steps of training), {} parameters",
                path.display(),
                ck.env_steps,
                policy.actor.parameters() + policy.critic.parameters()
            );
            (blob, what)
        }
        (true, Some(Networks::Random(seed))) => {
            let policy =
                dvgc::blob::networks::random_policy(&spec, &dvg, seed).into_diagnostic()?;
            let blob =
                dvgc::blob::networks::network_blob(&spec, &dvg, &policy).into_diagnostic()?;
            let what = format!(
                "random networks (seed {seed}), {} parameters",
                policy.actor.parameters() + policy.critic.parameters()
            );
            (blob, what)
        }
    };
    let (blob, what) = match safety {
        None => (blob, what),
        Some(f) => {
            let blob =
                dvgc::blob::with_safety_filter(&blob, &dvg, f.node, f.engage_below, f.release_at)
                    .into_diagnostic()?;
            let what = format!(
                "{what}; safety filter below {} until {}",
                f.engage_below, f.release_at
            );
            (blob, what)
        }
    };
    write_blob(&out, &blob)?;
    println!(
        "wrote {} ({} bytes): {} nodes, {what}",
        out.display(),
        blob.len(),
        dvg.nodes.len()
    );
    Ok(())
}

/// Writes a blob, creating its folder.
fn write_blob(out: &Path, blob: &[u8]) -> miette::Result<()> {
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .into_diagnostic()
            .wrap_err_with(|| format!("cannot create `{}`", dir.display()))?;
    }
    std::fs::write(out, blob)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot write `{}`", out.display()))
}

pub(crate) fn inspect(path: &Path) -> miette::Result<()> {
    let bytes = std::fs::read(path)
        .into_diagnostic()
        .wrap_err_with(|| format!("cannot read blob `{}`", path.display()))?;
    print!("{}", dvgc::blob::inspect::describe(&bytes));
    dvg_runtime::blob::Blob::parse(&bytes)
        .map(|_| ())
        .map_err(|e| miette::miette!("`{}` is not a valid blob: {e:?}", path.display()))
}
