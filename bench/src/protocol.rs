//! The reporting protocol of the learning benchmarks (docs/train.md,
//! "Reporting protocol"): settings are tuned on development runs —
//! development seeds, evaluated on the development initial conditions —
//! and the numbers quoted in README and docs come from report runs only:
//! three report seeds, evaluated on report initial conditions that no
//! development run ever sees. Each record says which it is.

use serde_json::Value;

/// Seeds of development runs (tuning: look at them as often as needed).
/// Every run before the protocol used seeds 0–4, so those are here.
pub const DEVELOPMENT_SEEDS: std::ops::Range<u64> = 0..1000;

/// Seeds of report runs: never used for tuning.
pub const REPORT_SEEDS: [u64; 3] = [1000, 1001, 1002];

/// Seed of the report runs' initial conditions. Distinct from the
/// development set (`dvg_train::eval::EVAL_SEED`, which every run before
/// the protocol was evaluated and tuned on) and from training's
/// validation set (`VALIDATION_SEED`, model selection within a run).
pub const REPORT_EVAL_SEED: u64 = 0x5E90_A7E5_1213;

/// What a learning run is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Purpose {
    /// Tuning: development seeds, development initial conditions.
    Development,
    /// The numbers that are quoted: report seeds, report initial
    /// conditions, settings frozen beforehand.
    Report,
}

impl Purpose {
    /// The purpose a `--report` flag names.
    pub fn of_flag(report: bool) -> Purpose {
        if report {
            Purpose::Report
        } else {
            Purpose::Development
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Purpose::Development => "development",
            Purpose::Report => "report",
        }
    }

    /// The seed of the initial conditions the final evaluation uses.
    pub fn eval_seed(self) -> u64 {
        match self {
            Purpose::Development => dvg_train::eval::EVAL_SEED,
            Purpose::Report => REPORT_EVAL_SEED,
        }
    }

    /// The seeds of a plan of this purpose: three each.
    pub fn plan_seeds(self) -> [u64; 3] {
        match self {
            Purpose::Development => [0, 1, 2],
            Purpose::Report => REPORT_SEEDS,
        }
    }

    /// Refuses a seed of the other purpose, naming the fix.
    pub fn check_seed(self, seed: u64) -> Result<(), String> {
        match self {
            Purpose::Development if REPORT_SEEDS.contains(&seed) => Err(format!(
                "seed {seed} is a report seed ({REPORT_SEEDS:?}): report runs are made once \
                 the settings are frozen; pass --report, or tune on a development seed (0–999)"
            )),
            Purpose::Development if !DEVELOPMENT_SEEDS.contains(&seed) => Err(format!(
                "seed {seed} is neither a development seed (0–999) nor a report seed ({REPORT_SEEDS:?})"
            )),
            Purpose::Report if !REPORT_SEEDS.contains(&seed) => Err(format!(
                "seed {seed} is not a report seed: a report run uses one of {REPORT_SEEDS:?}"
            )),
            _ => Ok(()),
        }
    }

    /// The purpose of a recorded run: records before the protocol have
    /// none and were all development (tuned on, seeds 0–4).
    pub fn of_record(v: &Value) -> Purpose {
        match v["purpose"].as_str() {
            Some("report") => Purpose::Report,
            _ => Purpose::Development,
        }
    }
}

/// A run's stability figures from its validations and final checkpoint:
/// the median of the last five validations (fewer if the run had fewer)
/// and whether it is within `STABLE_POINTS` of the kept checkpoint's
/// success. `None` without validations.
pub fn stability(validations: &[f64], kept_success: f64) -> Option<(f64, bool)> {
    let last: Vec<f64> = validations.iter().rev().take(5).copied().collect();
    let median = median(&last)?;
    Some((
        median,
        (median - kept_success).abs() <= STABLE_POINTS / 100.0,
    ))
}

/// How far, in percentage points, the median of the last five
/// validations may lie from the kept checkpoint's success for a result to
/// count as stable.
pub const STABLE_POINTS: f64 = 5.0;

fn median(xs: &[f64]) -> Option<f64> {
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(v[n / 2]),
        _ => Some((v[n / 2 - 1] + v[n / 2]) / 2.0),
    }
}

/// The budget rule of the scaling goal: 20 M environment steps up to 16
/// DVG nodes, 100 M beyond.
pub fn budget_for(nodes: usize) -> u64 {
    if nodes <= 16 {
        20_000_000
    } else {
        100_000_000
    }
}

/// Validations a run makes at most: the settings' cadence (every 0.5 M
/// steps, 40 in a 20 M run) stretched so that a longer budget validates
/// as often, not more — a 100 M depth-128 run validating every 0.5 M
/// steps would spend more environment steps on its 6 480-step
/// validation episodes than on training.
pub const VALIDATIONS: u64 = 40;

/// The validation cadence of a run of `budget` steps whose settings
/// validate every `every` steps (0: only at the end, kept).
pub fn validation_every(every: u64, budget: u64) -> u64 {
    if every == 0 {
        0
    } else {
        every.max(budget / VALIDATIONS)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_budgets_validate_as_often_as_short_ones() {
        assert_eq!(validation_every(500_000, 20_000_000), 500_000);
        assert_eq!(validation_every(500_000, 100_000_000), 2_500_000);
        assert_eq!(validation_every(500_000, 1_000_000), 500_000);
        assert_eq!(validation_every(0, 100_000_000), 0);
    }

    #[test]
    fn seeds_of_the_other_purpose_are_refused() {
        assert!(Purpose::Development.check_seed(0).is_ok());
        assert!(Purpose::Development.check_seed(1000).is_err());
        assert!(Purpose::Development.check_seed(5000).is_err());
        assert!(Purpose::Report.check_seed(1001).is_ok());
        assert!(Purpose::Report.check_seed(2).is_err());
        for s in Purpose::Development.plan_seeds() {
            assert!(DEVELOPMENT_SEEDS.contains(&s) && !REPORT_SEEDS.contains(&s));
        }
    }

    #[test]
    fn the_report_set_is_its_own() {
        let sets = [
            Purpose::Report.eval_seed(),
            Purpose::Development.eval_seed(),
            dvg_train::eval::VALIDATION_SEED,
        ];
        assert!(sets[0] != sets[1] && sets[0] != sets[2]);
    }

    #[test]
    fn stability_by_hand() {
        // Last five of seven: 0.2, 0.9, 0.92, 0.94, 0.0 → median 0.9.
        let v = [0.5, 0.6, 0.2, 0.9, 0.92, 0.94, 0.0];
        assert_eq!(stability(&v, 0.94), Some((0.9, true)));
        assert_eq!(stability(&v, 0.96), Some((0.9, false)));
        // Depth 8 seed 2's shape: one spike among zeros is not stable.
        assert_eq!(
            stability(&[0.0, 0.9, 0.0, 0.0, 0.0], 0.906),
            Some((0.0, false))
        );
        assert_eq!(stability(&[0.25, 0.75], 0.5), Some((0.5, true)));
        assert_eq!(stability(&[], 0.6), None);
    }

    #[test]
    fn budgets_follow_the_node_count() {
        assert_eq!(budget_for(16), 20_000_000);
        assert_eq!(budget_for(17), 100_000_000);
    }
}
