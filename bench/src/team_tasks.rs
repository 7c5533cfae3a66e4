//! What bench/tasks and the benchmarks that read its runs share: a task's
//! shipped spec text and where a run keeps its checkpoint.

use std::path::{Path, PathBuf};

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

#[cfg(test)]
mod tests {
    #[test]
    fn run_names_by_hand() {
        assert_eq!(
            super::run_name("agents3", None, "vdppo", 1),
            "agents3-vdppo-s1"
        );
        assert_eq!(
            super::run_name(
                "delivery",
                Some(std::path::Path::new("bench/specs/delivery_sparse_reach.tl")),
                "vdppo",
                0
            ),
            "delivery-delivery_sparse_reach-vdppo-s0"
        );
    }
}
