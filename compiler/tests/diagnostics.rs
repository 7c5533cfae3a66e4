//! Every diagnostic names the file, line and column, underlines the span
//! and says what to do.

use dvgc::spec::ErrorKind;
use dvgc::{Source, SpecError};

const MAP: &str = "env grid {\n  map = \"\"\"\n    #####\n    #a.b#\n    #####\n  \"\"\"\n}\n";

fn err(text: &str) -> SpecError {
    match dvgc::spec_to_dvg(&Source::new("task.tl", text)) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e,
    }
}

/// Checks kind, location and the underlined text, and that the rendered
/// report shows `file:line:col`, the label and the help.
fn expect(
    text: &str,
    kind: ErrorKind,
    line: usize,
    col: usize,
    underlined: &str,
    help_has: &str,
) -> SpecError {
    let e = err(text);
    let rendered = e.render();
    assert_eq!(e.kind, kind, "{rendered}");
    assert_eq!((e.line, e.column), (line, col), "{rendered}");
    assert_eq!(&text[e.span.start..e.span.end], underlined, "{rendered}");
    let help = e.help.clone().unwrap_or_default();
    assert!(help.contains(help_has), "help `{help}` lacks `{help_has}`");
    assert!(
        rendered.contains(&format!("task.tl:{line}:{col}")),
        "{rendered}"
    );
    assert!(rendered.contains(&e.label), "{rendered}");
    assert!(rendered.contains('─'), "underlined: {rendered}");
    e
}

fn spec_with(aps: &str, spec: &str) -> String {
    format!("{MAP}{aps}spec {spec}\n")
}

const AB: &str = "ap a = region(\"a\")\nap b = region(\"b\")\n";

#[test]
fn unknown_character() {
    expect(
        &spec_with(AB, "F a $ F b"),
        ErrorKind::UnknownCharacter,
        10,
        10,
        "$",
        "formulas use",
    );
}

#[test]
fn unbalanced_parentheses() {
    expect(
        &spec_with(AB, "F (a & F b"),
        ErrorKind::Unbalanced,
        10,
        8,
        "(",
        "closing",
    );
    expect(
        &spec_with(AB, "F a) & F b"),
        ErrorKind::Unbalanced,
        10,
        9,
        ")",
        "remove",
    );
    expect(
        &spec_with("ap a = min(region(\"a\"), 1]\n", "F a"),
        ErrorKind::Unbalanced,
        8,
        26,
        "]",
        "`)`",
    );
}

#[test]
fn undeclared_proposition_suggests_the_nearest_name() {
    let text =
        format!("{MAP}ap goal = region(\"a\")\nap wall = region(\"b\")\nspec F gaol & G !wall\n");
    let e = expect(
        &text,
        ErrorKind::UndeclaredProposition,
        10,
        8,
        "gaol",
        "did you mean `goal`?",
    );
    assert!(e.message.contains("gaol"));
}

#[test]
fn glued_operators_read_as_spot_reads_them_and_glued_binaries_suggest_the_split() {
    // Spot: `Fa` is `F a`, `GFa` is `G F a`; `aUb` is one name.
    let formula = |f: &str| {
        let (spec, _) = dvgc::spec_to_dvg(&Source::new("task.tl", spec_with(AB, f))).unwrap();
        dvgc::spec::print_formula(&spec.formula)
    };
    assert_eq!(formula("Fa & F b"), formula("F a & F b"));
    assert_eq!(formula("GFa"), formula("G F a"));
    expect(
        &spec_with(AB, "aUb"),
        ErrorKind::UndeclaredProposition,
        10,
        6,
        "aUb",
        "did you mean `a U b`?",
    );
    // A name Spot would split cannot be declared.
    expect(
        &spec_with("ap Fa = region(\"a\")\n", "Fa"),
        ErrorKind::ReservedName,
        8,
        4,
        "Fa",
        "does not start with",
    );
}

#[test]
fn unknown_environment() {
    expect(
        "env gird { }\nspec true\n",
        ErrorKind::UnknownEnv,
        1,
        5,
        "gird",
        "did you mean `grid`?",
    );
}

#[test]
fn unknown_signal() {
    let text =
        "env double_int { agents = 2 }\nap near = 1 - dist(agent0.pos, agent2.pos)\nspec F near\n";
    expect(
        text,
        ErrorKind::UnknownSignal,
        2,
        32,
        "agent2.pos",
        "signals:",
    );
    let text = "env double_int { agents = 2 }\nap near = 1 - norm(agent0.poss)\nspec F near\n";
    expect(
        text,
        ErrorKind::UnknownSignal,
        2,
        20,
        "agent0.poss",
        "did you mean `agent0.pos`?",
    );
}

#[test]
fn unknown_function() {
    expect(
        &spec_with("ap a = regoin(\"a\")\n", "F a"),
        ErrorKind::UnknownFunction,
        8,
        8,
        "regoin",
        "did you mean `region`?",
    );
}

#[test]
fn wrong_arity() {
    expect(
        &spec_with("ap a = clip(region(\"a\"), 0)\n", "F a"),
        ErrorKind::Arity,
        8,
        8,
        "clip",
        "",
    );
    expect(
        &spec_with("ap a = region(\"a\", \"b\")\n", "F a"),
        ErrorKind::Arity,
        8,
        8,
        "region",
        "",
    );
}

#[test]
fn wrong_shape() {
    // A proposition must be a scalar.
    let e = expect(
        &spec_with("ap a = cell\n", "F a"),
        ErrorKind::Shape,
        8,
        8,
        "cell",
        "norm",
    );
    assert!(e.message.contains("2-vector"));
    expect(
        &spec_with("ap a = dist(cell, [1, 2, 3])\n", "F a"),
        ErrorKind::Shape,
        8,
        8,
        "dist(cell, [1, 2, 3])",
        "same shape",
    );
    expect(
        &spec_with("ap a = cell[2]\n", "F a"),
        ErrorKind::Shape,
        8,
        13,
        "2",
        "0 to 1",
    );
}

#[test]
fn duplicate_proposition() {
    let text = spec_with("ap a = region(\"a\")\nap a = region(\"b\")\n", "F a");
    expect(
        &text,
        ErrorKind::DuplicateProposition,
        9,
        4,
        "a",
        "line 8, column 4",
    );
}

#[test]
fn missing_spec() {
    let text = format!("{MAP}{AB}");
    let e = err(&text);
    assert_eq!(e.kind, ErrorKind::MissingSpec);
    assert!(e.help.as_deref().unwrap().contains("spec"));
    assert_eq!(e.line, 10);
}

#[test]
fn second_spec() {
    let text = format!("{MAP}{AB}spec F a\nspec F b\n");
    expect(
        &text,
        ErrorKind::SecondSpec,
        11,
        1,
        "spec F b",
        "exactly one",
    );
}

#[test]
fn empty_grid_map() {
    let text = "env grid {\n  map = \"\"\"\n  \"\"\"\n}\nspec true\n";
    expect(text, ErrorKind::EmptyMap, 2, 9, "\"\"\"\n  \"\"\"", "walls");
    let text = "env grid { map = \"###\" }\nspec true\n";
    expect(text, ErrorKind::EmptyMap, 1, 18, "\"###\"", "free cells");
}

#[test]
fn region_letter_not_on_the_map() {
    expect(
        &spec_with("ap a = region(\"z\")\n", "F a"),
        ErrorKind::UnknownRegion,
        8,
        15,
        "\"z\"",
        "`a`, `b`",
    );
}

#[test]
fn reserved_names_and_bad_parameters() {
    expect(
        &spec_with("ap F = region(\"a\")\n", "true"),
        ErrorKind::ReservedName,
        8,
        4,
        "F",
        "another name",
    );
    expect(
        "env double_int { agent = 2 }\nspec true\n",
        ErrorKind::BadParameter,
        1,
        18,
        "agent",
        "did you mean `agents`?",
    );
    expect(
        "env double_int { agents = 0 }\nspec true\n",
        ErrorKind::BadParameter,
        1,
        27,
        "0",
        "agents = 1",
    );
    // The runtime drives at most 4 agents (docs/blob-format.md); the spec
    // language accepts no more than it can fly.
    let four = "env double_int { agents = 4 }\nspec true\n";
    assert!(dvgc::spec_to_dvg(&Source::new("task.tl", four)).is_ok());
    let e = expect(
        "env double_int { agents = 5 }\nspec true\n",
        ErrorKind::BadParameter,
        1,
        27,
        "5",
        "agents = 1",
    );
    assert!(e.message.contains("from 1 to 4"), "{}", e.message);
    // Team tasks take a layout variant by name.
    expect(
        "env herding { variant = \"hardwar\" }\nspec true\n",
        ErrorKind::BadParameter,
        1,
        25,
        "\"hardwar\"",
        "did you mean `hardware`?",
    );
    expect(
        "env delivery { variant = 2 }\nspec true\n",
        ErrorKind::BadParameter,
        1,
        26,
        "2",
        "",
    );
    let hw = "env delivery { variant = \"hardware\" }\nap n = no_fly\nspec G !n\n";
    assert!(dvgc::spec_to_dvg(&Source::new("task.tl", hw)).is_ok());
    let sim = "env delivery {}\nap n = no_fly\nspec G !n\n";
    assert!(
        dvgc::spec_to_dvg(&Source::new("task.tl", sim)).is_err(),
        "no no-fly zone in the simulated layout"
    );
    // Delivery's relative vectors: asked for by `true`, absent without.
    expect(
        "env delivery { relative = yes }\nspec true\n",
        ErrorKind::BadParameter,
        1,
        27,
        "yes",
        "relative = true",
    );
    let to_target = |env: &str| {
        let text = format!("env delivery {{ {env} }}\nap d = agent1.to_target[0]\nspec F d\n");
        dvgc::spec_to_dvg(&Source::new("task.tl", text)).is_ok()
    };
    assert!(to_target("relative = true"));
    assert!(!to_target("relative = false"));
    assert!(!to_target(""));
    let to_sheep = |env: &str| {
        let text = format!("env herding {{ {env} }}\nap d = herder1.to_sheep2[0]\nspec F d\n");
        dvgc::spec_to_dvg(&Source::new("task.tl", text)).is_ok()
    };
    assert!(to_sheep("relative = true"));
    assert!(!to_sheep(""));
}

/// Outside the rules' shapes, a formula still compiles (tableau groups)
/// and its blob is written, but training refuses it and names the
/// subformula, and so does a discounted solve.
#[test]
fn outside_the_rules_training_names_the_subformula() {
    let text = spec_with(AB, "F b & (F a) U b");
    let (spec, dvg) = dvgc::spec_to_dvg(&Source::new("task.tl", text.clone())).unwrap();
    let e = dvgc::require_rules_nodes(&spec, &dvg).unwrap_err();
    let rendered = e.render();
    assert_eq!(e.kind, ErrorKind::OutsideClass, "{rendered}");
    assert_eq!((e.line, e.column), (10, 12), "{rendered}");
    assert_eq!(&text[e.span.start..e.span.end], "(F a) U b", "{rendered}");
    assert!(e.message.contains("`F a`"), "{rendered}");
    assert!(e.message.contains("VDPPO"), "{rendered}");
    let help = e.help.clone().unwrap_or_default();
    assert!(help.contains("propositional left side"), "{help}");
    assert!(help.contains("exact DP"), "{help}");
    let problem = dvgc::solve::GridProblem::from_spec(&spec).unwrap();
    let sol = dvgc::solve::solve(&dvg, &problem, 1.0).unwrap();
    assert!(dvgc::blob::grid_blob(&spec, &dvg, &problem, &sol).is_ok());
    assert!(matches!(
        dvgc::solve::solve(&dvg, &problem, 0.99),
        Err(dvgc::solve::SolveError::DiscountedTableau)
    ));
    // Inside the rules' shapes: nothing to refuse.
    let text = spec_with(AB, "F b & a U b");
    let (spec, dvg) = dvgc::spec_to_dvg(&Source::new("task.tl", text)).unwrap();
    assert!(dvgc::require_rules_nodes(&spec, &dvg).is_ok());
}

#[test]
fn a_good_file_has_no_error() {
    let text = spec_with(AB, "F a & F b");
    assert!(dvgc::spec_to_dvg(&Source::new("task.tl", text)).is_ok());
}
