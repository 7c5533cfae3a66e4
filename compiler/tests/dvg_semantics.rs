//! The DVG's Bellman equations give the spec's robustness on systems with
//! one action: on a lasso graph the trajectory from each position is
//! unique, so `V*[φ](t) = ρ[φ](ξ, t)`. Solving every node by its fixed
//! point (least for Reach-Avoid, greatest for Avoid, greatest-of-least for
//! loop groups) must give, at every position, the robustness computed from
//! the definitions. This checks valtr's rules and node equations against an
//! independent evaluator; optimality over many actions is the exact-DP
//! issue's ground-truth test.

mod common;

use std::collections::HashMap;

use common::formulas::decomposable;
use common::lasso::{lasso, rho, Lasso, APS};
use dvgc::dvg::VExpr;
use dvgc::logic::Fid;
use dvgc::spec::{print_formula, Formula};
use dvgc::{Dvg, NodeKind};
use proptest::prelude::*;
use proptest::strategy::ValueTree;

struct Solver<'a> {
    dvg: &'a Dvg,
    tr: &'a Lasso,
    props: HashMap<Fid, Vec<f64>>,
    values: Vec<Vec<f64>>,
}

impl Solver<'_> {
    fn eval(&mut self, e: &VExpr, t: usize) -> f64 {
        match e {
            VExpr::Const(c) => *c,
            VExpr::Prop(f) => {
                if !self.props.contains_key(f) {
                    let v = rho(&self.dvg.arena.to_formula(*f), self.tr);
                    self.props.insert(*f, v);
                }
                self.props[f][t]
            }
            VExpr::Value(n) => self.values[n.index()][t],
            VExpr::Next(inner) => self.eval(inner, self.tr.succ(t)),
            VExpr::Min(es) => es
                .iter()
                .map(|c| self.eval(c, t))
                .fold(f64::INFINITY, f64::min),
            VExpr::Max(es) => es
                .iter()
                .map(|c| self.eval(c, t))
                .fold(f64::NEG_INFINITY, f64::max),
        }
    }

    fn eval_all(&mut self, e: &VExpr) -> Vec<f64> {
        (0..self.tr.n()).map(|t| self.eval(e, t)).collect()
    }

    /// Iterates `step` from `init` to its fixed point.
    fn fixed_point(&self, init: Vec<f64>, step: impl Fn(&[f64], usize) -> f64) -> Vec<f64> {
        let mut v = init;
        for _ in 0..=4 * self.tr.n() + 4 {
            let next: Vec<f64> = (0..v.len()).map(|t| step(&v, t)).collect();
            if next == v {
                return v;
            }
            v = next;
        }
        panic!("no fixed point within the sweep bound");
    }

    fn solve(&mut self) -> Vec<f64> {
        let n = self.tr.n();
        self.values = vec![vec![f64::NAN; n]; self.dvg.nodes.len()];
        let mut i = 0;
        while i < self.dvg.nodes.len() {
            let node = &self.dvg.nodes[i];
            if let Some(g) = node.loop_group {
                let members = self.dvg.loops[g].clone();
                self.solve_loop(&members);
                i += members.len();
                continue;
            }
            let q = self.eval_all(&node.avoid);
            let succ = |t| self.tr.succ(t);
            let v = match node.kind {
                NodeKind::Avoid => self.fixed_point(q.clone(), |v, t| q[t].min(v[succ(t)])),
                NodeKind::ReachAvoid => {
                    let r = self.eval_all(node.reach.as_ref().unwrap());
                    self.fixed_point(r.clone(), |v, t| r[t].max(q[t].min(v[succ(t)])))
                }
                NodeKind::ReachAvoidLoop => unreachable!(),
            };
            self.values[i] = v;
            i += 1;
        }
        self.values[self.dvg.root.index()].clone()
    }

    /// Outer greatest fixed point from +∞, inner HJR least fixed point.
    fn solve_loop(&mut self, members: &[dvgc::NodeId]) {
        let n = self.tr.n();
        for m in members {
            self.values[m.index()] = vec![f64::INFINITY; n];
        }
        for _ in 0..=4 * n + 4 {
            let mut next = Vec::new();
            for m in members {
                let node = &self.dvg.nodes[m.index()];
                let r = self.eval_all(node.reach.as_ref().unwrap());
                let q = self.eval_all(&node.avoid);
                let init: Vec<f64> = (0..n).map(|t| r[t].min(q[t])).collect();
                let succ = |t| self.tr.succ(t);
                next.push(self.fixed_point(init, |v, t| r[t].max(v[succ(t)]).min(q[t])));
            }
            let changed = members
                .iter()
                .zip(&next)
                .any(|(m, v)| self.values[m.index()] != *v);
            for (m, v) in members.iter().zip(next) {
                self.values[m.index()] = v;
            }
            if !changed {
                return;
            }
        }
        panic!("loop group did not converge");
    }
}

fn check(f: &Formula, traces: &[Lasso]) -> Result<(), TestCaseError> {
    let (arena, id) = dvgc::logic::normalize(f, &APS);
    let dvg = dvgc::valtr::build(arena, id).map_err(|e| {
        TestCaseError::fail(format!("{} rejected: {}", print_formula(f), e.message))
    })?;
    for tr in traces {
        let mut s = Solver {
            dvg: &dvg,
            tr,
            props: HashMap::new(),
            values: Vec::new(),
        };
        let got = s.solve();
        let want = rho(f, tr);
        prop_assert_eq!(
            &got,
            &want,
            "{} on {:?}\n{}",
            print_formula(f),
            tr,
            dvg.to_text()
        );
        // The guard (added or not) is the Value of its own formula, the
        // spec's safety obligations, read back from its printed form.
        if let Some(g) = dvg.guard {
            let text = dvg.arena.print(dvg.node(g).formula);
            let gf = dvgc::spec::parse_formula(&text, &APS).map_err(|e| {
                TestCaseError::fail(format!("guard `{text}` does not parse: {e:?}"))
            })?;
            prop_assert_eq!(
                &s.values[g.index()],
                &rho(&gf, tr),
                "guard `{}` of {} on {:?}",
                text,
                print_formula(f),
                tr
            );
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1500, ..ProptestConfig::default() })]

    #[test]
    fn dvg_value_equals_robustness_on_single_action_systems(f in decomposable(), traces in prop::collection::vec(lasso(), 8)) {
        check(&f, &traces)?;
    }
}

#[test]
fn the_papers_specs_agree_on_random_lassos() {
    let specs = [
        "F a & F b & G !c",
        "F(a & F b) & F G c & G !b",
        "G F a & G F b & G !c",
        "G (a U b) & G F c",
        "F (a & X b)",
        "a R b",
        "F c & G F a & G F b & G !c",
        "(F a & G !c) | F b",
        "!c U (a & (!c U b))",
        "F (a & F G ((b U (a & b)) & (b U (c & b))))",
    ];
    let mut runner = proptest::test_runner::TestRunner::deterministic();
    for s in specs {
        let f = dvgc::spec::parse_formula(s, &APS).unwrap();
        for _ in 0..200 {
            let tr = lasso().new_tree(&mut runner).unwrap().current();
            check(&f, std::slice::from_ref(&tr)).unwrap_or_else(|e| panic!("{s}: {e}"));
        }
    }
}
