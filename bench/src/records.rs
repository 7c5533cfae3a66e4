//! Result records shared by the learning benchmarks (`breadth_depth`,
//! `tasks`): runs append to `bench/results/<name>.json` under a lock, so
//! that runs in parallel, on one machine or several, never lose each
//! other's records, and a progress line every few million steps.

use std::path::{Path, PathBuf};

use dvg_train as train;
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

pub fn load(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .ok()
        .and_then(|t| serde_json::from_str::<Value>(&t).ok())
        .and_then(|v| v.get("runs").and_then(|r| r.as_array().cloned()))
        .unwrap_or_default()
}

/// Appends `record` to the `runs` of `bench/results/<name>.json` (made
/// with `header`'s fields if new), under the lock. Older records are read
/// and written back unchanged: serde_json's `float_roundtrip` parses every
/// float to the same `f64` that wrote it.
pub fn append(name: &str, header: Value, record: Value) {
    let path = crate::results_path(name);
    let lock = Lock::take(&path);
    let mut runs = load(&path);
    runs.push(record);
    let mut doc = header;
    doc["runs"] = Value::Array(runs);
    crate::write_results(name, &doc);
    drop(lock);
}

#[cfg(test)]
mod tests {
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
}
