//! What bench/tasks and the benchmarks that read its runs share: a task's
//! shipped spec text, where a run keeps its checkpoint, and the settings
//! each task's plan trains with.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use dvgc::gen::{self, Family};

/// The shipped spec of a task: `agentsN` generated (`dvgc gen agents N`),
/// the others from specs/<task>.tl.
pub fn spec_text(task: &str) -> Result<String, String> {
    if let Some(n) = task.strip_prefix("agents") {
        let n: usize = n.parse().map_err(|_| format!("bad task `{task}`"))?;
        return gen::spec_text(Family::Agents, n).map_err(|e| e.to_string());
    }
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../specs/{task}.tl"));
    std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))
}

/// A run's name: the task, the development spec's file stem if any, the
/// learner and the seed (`agents3-vdppo-s1`, `delivery-delivery_sparse_reach-vdppo-s0`).
pub fn run_name(task: &str, spec_file: Option<&Path>, algo: &str, seed: u64) -> String {
    let variant = spec_file
        .and_then(|p| p.file_stem())
        .map_or(String::new(), |s| format!("-{}", s.to_string_lossy()));
    format!("{task}{variant}-{algo}-s{seed}")
}

/// Where a run of setup `key` keeps its checkpoint.
pub fn checkpoint_dir(key: &str, run_name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../out/bench/tasks")
        .join(key)
        .join(run_name)
}

/// The settings one task of `bench/tasks --plan` trains with
/// (bench/configs/tasks_plan.toml): settings files in bench/configs/, one
/// for VDPPO and one for the learning baselines, and the budget.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSettings {
    /// VDPPO's settings file.
    pub vdppo: String,
    /// The settings file of PPO, PPO-LSTM and LCRL.
    pub baselines: String,
    /// Environment steps per run.
    pub steps: u64,
}

/// Reads a plan's per-task settings, one table per task: every task in
/// `tasks` must have one and no other may appear (a typo would otherwise
/// train a task with settings nobody chose).
pub fn plan_settings(text: &str, tasks: &[&str]) -> Result<BTreeMap<String, TaskSettings>, String> {
    let plan: BTreeMap<String, TaskSettings> = toml::from_str(text).map_err(|e| e.to_string())?;
    if let Some(unknown) = plan.keys().find(|t| !tasks.contains(&t.as_str())) {
        return Err(format!(
            "[{unknown}]: no such task (the tasks: {})",
            tasks.join(", ")
        ));
    }
    if let Some(missing) = tasks.iter().find(|t| !plan.contains_key(**t)) {
        return Err(format!(
            "no settings for task `{missing}`: add a [{missing}] table with `vdppo`, `baselines` and `steps`"
        ));
    }
    if let Some((t, _)) = plan.iter().find(|(_, s)| s.steps == 0) {
        return Err(format!(
            "[{t}] steps = 0: give the budget in environment steps, e.g. 20000000"
        ));
    }
    Ok(plan)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWO: &str = "[agents1]\nvdppo = \"a.toml\"\nbaselines = \"b.toml\"\nsteps = 5\n\n[herding]\nvdppo = \"c.toml\"\nbaselines = \"d.toml\"\nsteps = 7\n";

    #[test]
    fn plan_settings_read_by_hand() {
        let plan = plan_settings(TWO, &["agents1", "herding"]).unwrap();
        assert_eq!(
            plan["herding"],
            TaskSettings {
                vdppo: "c.toml".into(),
                baselines: "d.toml".into(),
                steps: 7
            }
        );
        assert_eq!(plan["agents1"].baselines, "b.toml");
    }

    #[test]
    fn plan_settings_name_what_is_wrong() {
        let missing = plan_settings(TWO, &["agents1", "herding", "delivery"]).unwrap_err();
        assert!(
            missing.contains("`delivery`") && missing.contains("[delivery]"),
            "{missing}"
        );
        let unknown = plan_settings(TWO, &["agents1"]).unwrap_err();
        assert!(unknown.contains("[herding]: no such task"), "{unknown}");
        let typo = plan_settings(
            &TWO.replace("baselines = \"b", "baseline = \"b"),
            &["agents1", "herding"],
        )
        .unwrap_err();
        assert!(typo.contains("baseline"), "{typo}");
        let zero = plan_settings(
            &TWO.replace("steps = 5", "steps = 0"),
            &["agents1", "herding"],
        )
        .unwrap_err();
        assert!(zero.contains("[agents1] steps = 0"), "{zero}");
    }

    #[test]
    fn run_names_by_hand() {
        assert_eq!(run_name("agents3", None, "vdppo", 1), "agents3-vdppo-s1");
        assert_eq!(
            run_name(
                "delivery",
                Some(std::path::Path::new("bench/specs/delivery_sparse_reach.tl")),
                "vdppo",
                0
            ),
            "delivery-delivery_sparse_reach-vdppo-s0"
        );
    }
}
