//! Formulas as Spot writes them: the 55 specification patterns of Dwyer,
//! Avrunin and Corbett exactly as Spot's `genltl --dac-patterns` prints
//! them (`tests/corpus/dac-patterns.ltl`, copied unchanged) parse as
//! written, and the ones that compile have exact Values (the model checker
//! at every cell); Spot's other spellings mean what their plain forms mean; and
//! the sugar expanded at parse time (`W M V xor X[n] F[n..m] G[n..m]`)
//! has the truth value its definition gives, checked on random lassos by a
//! brute-force evaluator written from the definitions in this file — not
//! from the expansion.

mod common;

use common::grids::{grid, spec_text};
use common::ground_truth::optimal_values;
use common::lasso::{lasso, rho, Lasso, APS};
use dvgc::solve::{solve, GridProblem};
use dvgc::Source;
use proptest::prelude::*;

const DAC: &str = include_str!("corpus/dac-patterns.ltl");
const PS: [&str; 6] = ["p0", "p1", "p2", "p3", "p4", "p5"];

fn parse(f: &str) -> dvgc::spec::Formula {
    dvgc::spec::parse_formula(f, &APS).unwrap_or_else(|e| panic!("`{f}`: {e:?}"))
}

fn printed(f: &str) -> String {
    dvgc::spec::print_formula(&parse(f))
}

/// A grid spec with regions p0..p5 and `formula`.
fn dac_spec(formula: &str) -> String {
    let mut s = String::from(
        "env grid {\n  map = \"\"\"\n    ########\n    #a.b.c.#\n    #.d.e.f#\n    ########\n  \"\"\"\n}\n",
    );
    for (p, region) in ["a", "b", "c", "d", "e", "f"].iter().enumerate() {
        s.push_str(&format!("ap p{p} = region(\"{region}\")\n"));
    }
    s.push_str(&format!("spec {formula}\n"));
    s
}

/// Every pattern parses as written; those that compile (all but the ones
/// whose unfolding outgrows the caps) have exact Values: DP equals the
/// model checker at every cell of the grid, with the original formula.
#[test]
fn every_dac_pattern_parses_and_compiled_ones_are_exact() {
    let lines: Vec<&str> = DAC.lines().filter(|l| !l.trim().is_empty()).collect();
    assert_eq!(lines.len(), 55);
    let mut exact = 0;
    let mut by_rules = 0;
    for (k, line) in lines.iter().enumerate() {
        if let Err(e) = dvgc::spec::parse_formula(line, &PS) {
            panic!("pattern {}: `{line}` does not parse: {e:?}", k + 1);
        }
        let (spec, dvg) = match dvgc::spec_to_dvg(&Source::new("dac.tl", dac_spec(line))) {
            Ok(x) => x,
            Err(e) => {
                assert_eq!(
                    e.kind,
                    dvgc::spec::ErrorKind::TooLarge,
                    "pattern {}: {e:?}",
                    k + 1
                );
                println!("pattern {:>2} too large: {}", k + 1, e.message);
                continue;
            }
        };
        let problem = GridProblem::from_spec(&spec).unwrap();
        let sol = solve(&dvg, &problem, 1.0).unwrap();
        let truth = optimal_values(
            &spec.formula,
            &PS,
            problem.world.transitions(),
            &problem.ap_values,
        );
        assert_eq!(sol.root_values(&dvg), truth, "pattern {}: `{line}`", k + 1);
        exact += 1;
        by_rules += usize::from(!dvg.has_tableau_groups());
    }
    println!("{exact} of 55 DAC patterns compile with exact Values, {by_rules} by the rules' nodes alone");
    // 16 before Spot's syntax (and they parsed only after hand edits); 19
    // with the response and `G (π | G b)` rewrites; the goal 45.
    assert!(exact >= 45, "{exact}");
    assert!(by_rules >= 19, "{by_rules}");
}

/// A pattern over `a`, `b`, `c` (p_i read as the (i mod 3)-th).
fn dac_over_abc(k: usize) -> dvgc::spec::Formula {
    let line = DAC.lines().filter(|l| !l.trim().is_empty()).nth(k).unwrap();
    let mut text = line.to_string();
    for i in 0..6 {
        text = text.replace(&format!("p{i}"), APS[i % 3]);
    }
    parse(&text)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 120, ..ProptestConfig::default() })]

    /// The patterns on random grids with sparse and dense propositions
    /// (more distinct robustness values than the fixed grid): exact at
    /// every cell against the model checker.
    #[test]
    fn dac_patterns_are_exact_on_random_grids(g in grid(), k in 0..55usize) {
        let f = dac_over_abc(k);
        let text = spec_text(&g, &f);
        let (spec, dvg) = match dvgc::spec_to_dvg(&Source::new("dac.tl", text.clone())) {
            Ok(x) => x,
            Err(e) if e.kind == dvgc::spec::ErrorKind::TooLarge => return Ok(()),
            Err(e) => return Err(TestCaseError::fail(format!("pattern {}: {}", k + 1, e.render()))),
        };
        let problem = GridProblem::from_spec(&spec).unwrap();
        let sol = solve(&dvg, &problem, 1.0).unwrap();
        let truth = optimal_values(&spec.formula, &APS, problem.world.transitions(), &problem.ap_values);
        prop_assert_eq!(sol.root_values(&dvg), truth, "pattern {}\n{}", k + 1, text);
    }
}

#[test]
fn spots_spellings_mean_their_plain_forms() {
    let same = [
        ("a => b", "a -> b"),
        ("a --> b", "a -> b"),
        ("a <=> b", "a <-> b"),
        ("a <--> b", "a <-> b"),
        ("a /\\ b", "a & b"),
        ("a \\/ b", "a | b"),
        ("a && b || c", "(a & b) | c"),
        ("~a", "!a"),
        ("[]<>a", "G F a"),
        ("1 U a", "true U a"),
        ("0 | a", "false | a"),
        ("\"a\" U b", "a U b"),
        ("Fa", "F a"),
        ("GFa", "G F a"),
        ("XXb", "X X b"),
        ("G!a", "G !a"),
        ("a V b", "a R b"),
        ("Xa U b", "(X a) U b"),
        ("a U b W c", "a U (b W c)"),
    ];
    for (spot, plain) in same {
        assert_eq!(printed(spot), printed(plain), "`{spot}` vs `{plain}`");
    }
    // A digit after the letter makes a name (Spot: `F1`, `X0`).
    assert!(dvgc::spec::parse_formula("F1", &["F1"]).is_ok());
    assert!(dvgc::spec::parse_formula("G X0", &["X0"]).is_ok());
    // Precedence: xor between `<->` and `|`.
    assert_eq!(printed("a xor b | c"), printed("a ^ (b | c)"));
}

#[test]
fn bad_sugar_is_a_clear_error() {
    for (text, says) in [
        ("F[3..1] a", "below the lower bound"),
        ("X[x] a", "whole number"),
        ("G[2] a", "`..`"),
        ("F[1..100] a", "from 0 to 64"),
        ("W b", "needs a formula on its left"),
        ("a xor", "formula"),
        ("F[0..64] F[0..64] F[0..64] a", "expands to more than"),
        (
            &format!("{}a{}", "(".repeat(40), " W b)".repeat(40)),
            "expands to more than",
        ),
        (
            &format!("{}a{}", "(".repeat(40), " xor b)".repeat(40)),
            "expands to more than",
        ),
        (
            "X[64] X[64] X[64] X[64] X[64] X[64] X[64] X[64] X[64] a",
            "nesting deeper",
        ),
    ] {
        let e = dvgc::spec::parse_formula(text, &APS).expect_err(text);
        let shown = format!("{e:?}");
        assert!(shown.contains(says), "`{text}`: {shown}");
    }
}

/// Truth at every position, from the definitions, for `op` over the
/// propositions a (0) and b (1).
fn truth(op: &str, tr: &Lasso) -> Vec<bool> {
    let n = tr.n();
    let holds = |t: usize, p: usize| tr.values[t][p] > 0.0;
    // τ = t, t+1, … (n steps cover every position reachable from t).
    let future = |t: usize| {
        let mut v = Vec::with_capacity(n + 1);
        let mut s = t;
        for _ in 0..=n {
            v.push(s);
            s = tr.succ(s);
        }
        v
    };
    let ahead = |t: usize, k: usize| (0..k).fold(t, |s, _| tr.succ(s));
    (0..n)
        .map(|t| {
            let f = future(t);
            match op {
                // a W b: b at some k with a before it, or a forever.
                "a W b" => {
                    f.iter().all(|&j| holds(j, 0))
                        || f.iter()
                            .enumerate()
                            .any(|(k, &j)| holds(j, 1) && f[..k].iter().all(|&i| holds(i, 0)))
                }
                // a M b: a and b together at some k, b until then.
                "a M b" => f.iter().enumerate().any(|(k, &j)| {
                    holds(j, 0) && holds(j, 1) && f[..k].iter().all(|&i| holds(i, 1))
                }),
                "a xor b" => holds(t, 0) != holds(t, 1),
                "X[3] a" => holds(ahead(t, 3), 0),
                "F[1..3] a" => (1..=3).any(|k| holds(ahead(t, k), 0)),
                "G[2..4] a" => (2..=4).all(|k| holds(ahead(t, k), 0)),
                "F[0..0] a" => holds(t, 0),
                _ => unreachable!(),
            }
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn the_sugar_means_its_definition(tr in lasso()) {
        // Values of 0 have no truth value: read them as false on both sides.
        let tr = Lasso {
            loop_start: tr.loop_start,
            values: tr.values.iter().map(|v| v.map(|x| if x == 0.0 { -0.25 } else { x })).collect(),
        };
        for op in ["a W b", "a M b", "a xor b", "X[3] a", "F[1..3] a", "G[2..4] a", "F[0..0] a"] {
            let got: Vec<bool> = rho(&parse(op), &tr).iter().map(|&r| r > 0.0).collect();
            prop_assert_eq!(&got, &truth(op, &tr), "`{}` on {:?}", op, tr);
        }
    }
}
