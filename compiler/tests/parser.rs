//! Parser robustness: print → parse is the identity on random formulas,
//! and random or mutated input never panics (it parses, or it gives an
//! error whose span lies inside the input).

mod common;

use common::formulas::any_formula;

use dvgc::spec::{parse_formula, print_formula, FKind};
use dvgc::Source;
use proptest::prelude::*;

// `F1`: a digit after the letter keeps a name whole (Spot's rule).
const APS: [&str; 5] = ["a", "b", "goal_1", "F1", "x2"];

fn shipped_specs() -> Vec<String> {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../specs");
    let mut out: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "tl"))
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect();
    out.sort();
    out
}

/// Parsing and decomposing must not panic; an error must point inside the text.
fn never_panics(text: &str) {
    match dvgc::spec_to_dvg(&Source::new("fuzz.tl", text)) {
        Ok((_, dvg)) => {
            let _ = dvg.to_text();
            let _ = dvg.to_dot();
        }
        Err(e) => {
            assert!(e.span.start <= e.span.end && e.span.end <= text.len());
            assert!(e.line >= 1 && e.column >= 1);
            assert!(!e.render().is_empty());
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    #[test]
    fn print_then_parse_is_identity(f in any_formula(&APS, 7, 60)) {
        let text = print_formula(&f);
        let back = parse_formula(&text, &APS).map_err(|e| TestCaseError::fail(e.render()))?;
        prop_assert_eq!(&back, &f, "printed as {}", text);
        // Spot's alternative spellings parse to the same tree.
        let alt = text.replace('&', "&&").replace('|', "||").replace('!', "~");
        let back = parse_formula(&alt, &APS).map_err(|e| TestCaseError::fail(e.render()))?;
        prop_assert_eq!(&back, &f, "alternative spelling {}", alt);
    }

    #[test]
    fn random_text_never_panics(text in "[ -~\\n]{0,200}") {
        never_panics(&text);
    }

    #[test]
    fn random_tokens_never_panic(toks in prop::collection::vec(prop::sample::select(vec![
        "env", "grid", "double_int", "herding", "{", "}", "map", "=", "\"\"\"\n#a.\n\"\"\"", "\"a\"",
        "ap", "a", "b", "region", "(", ")", "[", "]", ",", "spec", "F", "G", "X", "U", "R", "!",
        "&", "|", "->", "<->", "1", "-2.5", "cell", "dist", "targets", "agents", ".", "pos", "agent0",
        "true", "false", "<>", "[]", "#", "\n", "//", "*", "+", "/", "-",
    ]), 0..40)) {
        never_panics(&toks.join(" "));
    }

    #[test]
    fn mutated_specs_never_panic(which in 0usize..5, edits in prop::collection::vec((any::<prop::sample::Index>(), 0u8..3, 32u8..127), 1..6)) {
        let specs = shipped_specs();
        let mut bytes = specs[which % specs.len()].clone().into_bytes();
        for (at, op, ch) in edits {
            if bytes.is_empty() { break; }
            let i = at.index(bytes.len());
            match op {
                0 => bytes[i] = ch,
                1 => { bytes.remove(i); }
                _ => bytes.insert(i, ch),
            }
        }
        never_panics(&String::from_utf8_lossy(&bytes));
    }
}

#[test]
fn precedence_follows_spot() {
    let p = |s: &str| print_formula(&parse_formula(s, &APS).unwrap());
    // U binds tighter than &, & tighter than |, | tighter than ->.
    assert_eq!(p("a & b U x2 | goal_1"), "a & b U x2 | goal_1");
    let f = parse_formula("a & b U x2 | goal_1", &APS).unwrap();
    assert!(matches!(f.kind, FKind::Or(..)));
    let f = parse_formula("a -> b -> x2", &APS).unwrap();
    match f.kind {
        FKind::Implies(_, r) => assert!(matches!(r.kind, FKind::Implies(..)), "right assoc"),
        _ => panic!("implies at the top"),
    }
    let f = parse_formula("a U b U x2", &APS).unwrap();
    match f.kind {
        FKind::Until(_, r) => assert!(matches!(r.kind, FKind::Until(..)), "right assoc"),
        _ => panic!("until at the top"),
    }
    // Prefix operators bind tightest: F a U b is (F a) U b.
    let f = parse_formula("F a U b", &APS).unwrap();
    assert!(matches!(f.kind, FKind::Until(..)));
    // As in Spot, `Fa` is `F a` and `F1` a name; `<>` and `[]` are F and G.
    assert_eq!(p("Fa"), "F a");
    assert!(matches!(
        parse_formula("F1", &APS).unwrap().kind,
        FKind::Ap(_)
    ));
    assert_eq!(p("<> [] a"), "F G a");
}

#[test]
fn deep_nesting_is_an_error_not_a_crash() {
    let text = common::grid_spec(&format!("{}a{}", "(".repeat(5000), ")".repeat(5000)));
    let e = dvgc::spec_to_dvg(&Source::new("deep.tl", text)).unwrap_err();
    assert_eq!(e.kind, dvgc::spec::ErrorKind::NestingTooDeep);
    let text = common::grid_spec(&format!("{}a", "F X ".repeat(1500)));
    let e = dvgc::spec_to_dvg(&Source::new("deep.tl", text)).unwrap_err();
    assert_eq!(e.kind, dvgc::spec::ErrorKind::NestingTooDeep);
}

#[test]
fn deepest_accepted_chain_builds() {
    let text = dvgc::gen::spec_text(dvgc::gen::Family::Depth, dvgc::gen::MAX_GOALS).unwrap();
    let (_, d) = dvgc::spec_to_dvg(&Source::new("depth.tl", text)).unwrap();
    assert_eq!(d.nodes.len(), dvgc::gen::MAX_GOALS + 1);
}
