//! Lasso (ultimately periodic) traces and robustness from the definitions
//! (max/min over future positions), independent of the compiler's rewrites.

use dvgc::spec::{FKind, Formula};
use proptest::prelude::*;

pub const APS: [&str; 3] = ["a", "b", "c"];

/// A lasso: positions `0..n`, the successor of `n - 1` is `loop_start`.
#[derive(Clone, Debug)]
pub struct Lasso {
    pub loop_start: usize,
    /// `values[t][ap]` in [-1, 1].
    pub values: Vec<[f64; 3]>,
}

impl Lasso {
    pub fn n(&self) -> usize {
        self.values.len()
    }

    pub fn succ(&self, t: usize) -> usize {
        if t + 1 < self.n() {
            t + 1
        } else {
            self.loop_start
        }
    }

    /// Positions τ = t, t+1, ... for `n` steps: every position reachable
    /// from `t`, in trace order.
    fn future(&self, t: usize) -> Vec<usize> {
        let mut out = Vec::with_capacity(self.n());
        let mut s = t;
        for _ in 0..self.n() {
            out.push(s);
            s = self.succ(s);
        }
        out
    }
}

/// Robustness of `f` at every position, from the definitions.
pub fn rho(f: &Formula, tr: &Lasso) -> Vec<f64> {
    let n = tr.n();
    let all = |g: &dyn Fn(usize) -> f64| (0..n).map(g).collect::<Vec<_>>();
    match &f.kind {
        FKind::True => vec![1.0; n],
        FKind::False => vec![-1.0; n],
        FKind::Ap(name) => {
            let i = APS.iter().position(|a| a == name).unwrap();
            all(&|t| tr.values[t][i])
        }
        FKind::Not(a) => rho(a, tr).into_iter().map(|v| -v).collect(),
        FKind::And(a, b) => zip(rho(a, tr), rho(b, tr), f64::min),
        FKind::Or(a, b) => zip(rho(a, tr), rho(b, tr), f64::max),
        FKind::Implies(a, b) => zip(rho(a, tr), rho(b, tr), |x, y| (-x).max(y)),
        FKind::Iff(a, b) => zip(rho(a, tr), rho(b, tr), |x, y| (-x).max(y).min(x.max(-y))),
        FKind::Next(a) => {
            let v = rho(a, tr);
            all(&|t| v[tr.succ(t)])
        }
        FKind::Eventually(a) => {
            let v = rho(a, tr);
            all(&|t| tr.future(t).iter().map(|&s| v[s]).fold(-1.0, f64::max))
        }
        FKind::Always(a) => {
            let v = rho(a, tr);
            all(&|t| tr.future(t).iter().map(|&s| v[s]).fold(1.0, f64::min))
        }
        // max_τ min(q(τ), min_{t≤κ<τ} p(κ))
        FKind::Until(a, b) => {
            let (p, q) = (rho(a, tr), rho(b, tr));
            all(&|t| {
                let (mut best, mut prefix) = (f64::NEG_INFINITY, f64::INFINITY);
                for s in tr.future(t) {
                    best = best.max(q[s].min(prefix));
                    prefix = prefix.min(p[s]);
                }
                best
            })
        }
        // min_τ max(q(τ), max_{t≤κ<τ} p(κ))
        FKind::Release(a, b) => {
            let (p, q) = (rho(a, tr), rho(b, tr));
            all(&|t| {
                let (mut worst, mut prefix) = (f64::INFINITY, f64::NEG_INFINITY);
                for s in tr.future(t) {
                    worst = worst.min(q[s].max(prefix));
                    prefix = prefix.max(p[s]);
                }
                worst
            })
        }
    }
}

fn zip(x: Vec<f64>, y: Vec<f64>, op: impl Fn(f64, f64) -> f64) -> Vec<f64> {
    x.into_iter().zip(y).map(|(a, b)| op(a, b)).collect()
}

pub fn lasso() -> impl Strategy<Value = Lasso> {
    // Few distinct values, so ties (the hard case for min/max rewrites) are common.
    let value = prop::sample::select(vec![-1.0, -0.5, -0.25, 0.0, 0.25, 0.5, 1.0]);
    (1usize..7)
        .prop_flat_map(move |n| {
            (
                0..n,
                prop::collection::vec([value.clone(), value.clone(), value.clone()], n),
            )
        })
        .prop_map(|(loop_start, values)| Lasso { loop_start, values })
}
