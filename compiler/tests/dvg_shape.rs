//! The shape of DVGs: node counts and kinds for the paper's families,
//! hash-consing, loop groups, and topological order.

mod common;

use common::{counts, dvg_of, grid_spec, many_ap_spec};
use dvgc::dvg::VExpr;
use dvgc::{Dvg, NodeKind};

/// The group a node belongs to: its loop or tableau group, or for a
/// tableau group's entry node (a plain Reach-Avoid node whose reach is a
/// member's Value) the group of that member.
fn group_of(d: &Dvg, id: dvgc::dvg::NodeId) -> Option<usize> {
    let n = d.node(id);
    n.loop_group.or(match (&n.reach, n.kind) {
        (Some(VExpr::Value(m)), NodeKind::ReachAvoid) if d.node(*m).tableau_reach.is_some() => {
            d.node(*m).loop_group
        }
        _ => None,
    })
}

fn children_precede_parents(d: &Dvg) {
    let order = d.order();
    let pos = |id| order.iter().position(|&o| o == id).unwrap();
    for n in &d.nodes {
        for &c in &n.children {
            let same_loop = group_of(d, n.id).is_some() && group_of(d, c) == group_of(d, n.id);
            if !same_loop {
                assert!(pos(c) < pos(n.id), "{} reads {} but comes first", n.id, c);
            }
        }
    }
    // The root (or its group) is last, but for a guard added after it.
    let added_guard = d
        .guard
        .filter(|&g| g != d.root && !d.nodes.iter().any(|n| n.children.contains(&g)));
    let mut last = *order.last().unwrap();
    if Some(last) == added_guard {
        last = order[order.len() - 2];
    }
    let root_group = group_of(d, d.root);
    assert!(
        last == d.root || (root_group.is_some() && group_of(d, last) == root_group),
        "the root (or its group) is last"
    );
}

/// The guard's avoid expression, and whether it was added (read by no
/// node).
fn guard_of(d: &Dvg) -> Option<(String, bool)> {
    let g = d.guard?;
    let node = d.node(g);
    assert_eq!(node.kind, NodeKind::Avoid, "the guard is an Avoid node");
    let read = d.nodes.iter().any(|n| n.children.contains(&g));
    Some((d.expr_string(&node.avoid), !read && g != d.root))
}

#[test]
fn the_guard_is_the_spec_safety_obligations() {
    // Where the decomposition has the node (the one left once every goal
    // is reached, or a pure safety spec) it is that node: nothing added.
    let d = dvg_of(&grid_spec("F a & F b & G !c")).unwrap();
    assert_eq!(d.nodes.len(), 4);
    assert_eq!(guard_of(&d), Some(("!c".into(), false)));
    let d = dvg_of(&grid_spec("G !c")).unwrap();
    assert_eq!(d.nodes.len(), 1);
    assert_eq!(d.guard, Some(d.root));
    // A loop group has no such node (each member's avoid is the safety,
    // but their Values are the loop's): one Avoid node is added, last,
    // and nothing reads it.
    let d = dvg_of(&grid_spec("G F a & G F b & G !c & G !d")).unwrap();
    assert_eq!(counts(&d), (1, 0, 2));
    assert_eq!(d.guard.map(|g| g.index()), Some(2));
    assert_eq!(guard_of(&d), Some(("!c & !d".into(), true)));
    // `F G a & G !b` ends in `G (a & !b)`, not the spec's `G !b`.
    let d = dvg_of(&grid_spec("F G a & G !b")).unwrap();
    assert_eq!(counts(&d), (2, 1, 0));
    assert_eq!(guard_of(&d), Some(("!b".into(), true)));
    // No top-level `G` of a proposition: no guard. A `G` of a temporal
    // formula is not a safety obligation; a disjunction at the top is
    // not a conjunction of obligations.
    for f in ["F a & F b", "F G a", "G (a | F b)", "G !c | F b", "G F a"] {
        let d = dvg_of(&grid_spec(f)).unwrap();
        assert_eq!(d.guard, None, "{f}");
    }
}

#[test]
fn two_goals_and_a_wall() {
    let d = dvg_of(&grid_spec("F a & F b & G !w".replace('w', "c").as_str())).unwrap();
    assert_eq!(counts(&d), (1, 3, 0));
    assert_eq!(d.nodes.len(), 4);
    let root = d.node(d.root);
    assert_eq!(root.kind, NodeKind::ReachAvoid);
    assert_eq!(root.children.len(), 2);
    children_precede_parents(&d);
}

#[test]
fn any_order_goals_give_two_to_the_n_minus_one_reach_avoid_nodes() {
    for n in 1..=10 {
        let goals: Vec<String> = (0..n).map(|j| format!("F g{j}")).collect();
        let f = format!("{} & G !w", goals.join(" & "));
        let d = dvg_of(&many_ap_spec(n, &f)).unwrap();
        assert_eq!(counts(&d), (1, (1 << n) - 1, 0), "breadth {n}");
        children_precede_parents(&d);
    }
}

#[test]
fn goal_order_does_not_matter() {
    let a = dvg_of(&many_ap_spec(3, "F g0 & F g1 & F g2 & G !w")).unwrap();
    let b = dvg_of(&many_ap_spec(3, "G !w & F g2 & (F g0 & F g1)")).unwrap();
    assert_eq!(a.to_text(), b.to_text());
}

#[test]
fn chains_give_one_node_per_goal() {
    for n in [1, 2, 3, 8, 32, 128] {
        let text = dvgc::gen::spec_text(dvgc::gen::Family::Depth, n).unwrap();
        let d = dvg_of(&text).unwrap();
        assert_eq!(counts(&d), (1, n, 0), "depth {n}");
        children_precede_parents(&d);
    }
}

#[test]
fn generated_breadth_specs_have_the_expected_size() {
    for n in 1..=6 {
        let text = dvgc::gen::spec_text(dvgc::gen::Family::Breadth, n).unwrap();
        let d = dvg_of(&text).unwrap();
        assert_eq!(counts(&d), (1, (1 << n) - 1, 0), "breadth {n}");
    }
}

#[test]
fn recurrence_of_three_goals_is_one_loop_group_of_three() {
    let d = dvg_of(&grid_spec("G F a & G F b & G F c & G !d")).unwrap();
    // Three members and the guard `G !d`.
    assert_eq!(counts(&d), (1, 0, 3));
    assert_eq!(d.loops.len(), 1);
    assert_eq!(d.loops[0].len(), 3);
    // Each member reads the next one at the next state, in a cycle.
    for (i, &m) in d.loops[0].iter().enumerate() {
        let next = d.loops[0][(i + 1) % 3];
        let node = d.node(m);
        assert_eq!(node.children, vec![next]);
        let mut reads = Vec::new();
        node.reach.as_ref().unwrap().values(&mut reads);
        assert_eq!(reads, vec![next]);
        assert_eq!(d.expr_string(&node.avoid), "!d");
    }
}

#[test]
fn single_recurrence_reads_itself() {
    let d = dvg_of(&grid_spec("G F a")).unwrap();
    assert_eq!(counts(&d), (0, 0, 1));
    let n = d.node(d.root);
    assert_eq!(
        n.reach,
        Some(VExpr::Min(vec![
            match &n.reach {
                Some(VExpr::Min(v)) => v[0].clone(),
                _ => panic!("reach is a min"),
            },
            VExpr::Next(Box::new(VExpr::Value(n.id)))
        ]))
    );
}

#[test]
fn loop_group_with_until_uses_hjr_avoid() {
    // G (a U b): member avoid is a | b (standard until as HJR).
    let d = dvg_of(&grid_spec("G (a U b)")).unwrap();
    assert_eq!(counts(&d), (0, 0, 1));
    assert_eq!(d.expr_string(&d.node(d.root).avoid), "a | b");
}

#[test]
fn reach_stay_is_reach_then_avoid() {
    let d = dvg_of(&grid_spec("F G a")).unwrap();
    assert_eq!(counts(&d), (1, 1, 0));
    let d = dvg_of(&grid_spec("F G a & G !b")).unwrap();
    // The stay `G (a & !b)` and the guard `G !b`.
    assert_eq!(counts(&d), (2, 1, 0));
    let leaf = d.nodes.iter().find(|n| n.kind == NodeKind::Avoid).unwrap();
    assert_eq!(d.expr_string(&leaf.avoid), "a & !b");
}

#[test]
fn master_form_mixes_goals_and_recurrence() {
    // F c & G F a & G F b & G !d: one Reach-Avoid above a loop group of 2.
    let d = dvg_of(&grid_spec("F c & G F a & G F b & G !d")).unwrap();
    // And the guard `G !d`, read by no node.
    assert_eq!(counts(&d), (1, 1, 2));
    let root = d.node(d.root);
    assert_eq!(root.kind, NodeKind::ReachAvoid);
    assert_eq!(root.children, vec![d.loops[0][0]]);
    children_precede_parents(&d);
}

#[test]
fn herding_builds_with_six_nodes_and_a_guard() {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/herding.tl"))
        .unwrap();
    let d = dvg_of(&text).unwrap();
    // Root and 5 further nodes, one Avoid leaf `G (rh & !c)`; and the
    // guard `G !c`, which no node has (the leaf keeps `G rh` too).
    assert_eq!(counts(&d), (2, 5, 0));
    children_precede_parents(&d);
    let leaf = d.nodes.iter().find(|n| n.kind == NodeKind::Avoid).unwrap();
    assert_eq!(d.expr_string(&leaf.avoid), "rh & !c");
    assert_eq!(d.guard.map(|g| g.index()), Some(6));
    assert_eq!(guard_of(&d), Some(("!c".into(), true)));
}

#[test]
fn delivery_builds_one_loop_group_of_four() {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../specs/delivery.tl"))
            .unwrap();
    let d = dvg_of(&text).unwrap();
    // The loop's four members and the guard `G !(ob | oob | ac)`.
    assert_eq!(counts(&d), (1, 0, 4));
    assert_eq!(d.loops.len(), 1);
    assert_eq!(d.guard.map(|g| g.index()), Some(4));
    assert_eq!(guard_of(&d), Some(("!ob & !oob & !ac".into(), true)));
    children_precede_parents(&d);
}

#[test]
fn every_shipped_spec_builds_and_renders() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../specs");
    let mut seen = 0;
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "tl") {
            let text = std::fs::read_to_string(&path).unwrap();
            let d = dvg_of(&text).unwrap_or_else(|e| panic!("{}: {}", path.display(), e.render()));
            children_precede_parents(&d);
            let json = d.to_json();
            assert_eq!(json["nodes"].as_array().unwrap().len(), d.nodes.len());
            assert!(d.to_dot().starts_with("digraph dvg {"));
            seen += 1;
        }
    }
    assert!(seen >= 5, "specs/ holds the shipped specs");
}

#[test]
fn next_is_folded_into_the_parent_expression() {
    // F (a & X b): one Reach-Avoid node whose reach reads b at the next state.
    let d = dvg_of(&grid_spec("F (a & X b)")).unwrap();
    assert_eq!(counts(&d), (0, 1, 0));
    assert_eq!(
        d.expr_string(d.node(d.root).reach.as_ref().unwrap()),
        "a & X (b)"
    );
}

#[test]
fn release_is_accepted() {
    // a R b = G b | (b U (a & b)): a max over an Avoid and a Reach-Avoid node.
    let d = dvg_of(&grid_spec("a R b")).unwrap();
    assert_eq!(counts(&d), (1, 2, 0));
    let root = d.node(d.root);
    assert_eq!(
        d.expr_string(&root.avoid),
        "false",
        "the wrapper root has avoid false"
    );
    assert_eq!(root.children.len(), 2);
}

#[test]
fn top_level_disjunction_is_a_max_of_children() {
    let d = dvg_of(&grid_spec("(F a & G !c) | F b")).unwrap();
    let root = d.node(d.root);
    let reach = root.reach.as_ref().unwrap();
    assert!(matches!(reach, VExpr::Max(v) if v.len() == 2), "{reach:?}");
    assert_eq!(root.children.len(), 2);
    children_precede_parents(&d);
}

#[test]
fn propositional_spec_is_a_single_wrapper_node() {
    let d = dvg_of(&grid_spec("a & !b")).unwrap();
    assert_eq!(d.nodes.len(), 1);
    assert_eq!(
        d.expr_string(d.node(d.root).reach.as_ref().unwrap()),
        "a & !b"
    );
}

#[test]
fn json_has_the_documented_fields() {
    let d = dvg_of(&grid_spec("F a & F b & G !c")).unwrap();
    let j = d.to_json();
    assert_eq!(j["root"], "n3");
    assert_eq!(j["order"], serde_json::json!(["n0", "n1", "n2", "n3"]));
    assert_eq!(j["loops"], serde_json::json!([]));
    for n in j["nodes"].as_array().unwrap() {
        for key in ["id", "kind", "formula", "reach", "avoid", "children"] {
            assert!(n.get(key).is_some(), "node lacks {key}");
        }
        let kind = n["kind"].as_str().unwrap();
        assert!(["avoid", "reach_avoid", "reach_avoid_loop"].contains(&kind));
    }
    assert_eq!(j["nodes"][0]["kind"], "avoid");
    assert_eq!(j["nodes"][0]["reach"], serde_json::Value::Null);
    assert_eq!(j["nodes"][3]["formula"], "F a & F b & G !c");
}

/// The first subformula outside the rules' shapes, with its text.
fn first_gap(text: &str) -> (String, dvgc::dvg::RulesGap) {
    let d = dvg_of(text).unwrap();
    assert!(d.has_tableau_groups(), "{}", d.to_text());
    let gap = d.rules_gaps.first().cloned().expect("a gap is recorded");
    let span = gap.span.expect("the gap has a span");
    (text[span.start..span.end].to_string(), gap)
}

#[test]
fn temporal_left_side_of_until_is_a_tableau_group_with_its_span() {
    let (underlined, gap) = first_gap(&grid_spec("F a & (G b) U c"));
    assert_eq!(underlined, "(G b) U c");
    assert!(gap.message.contains("left side of `U`"), "{}", gap.message);
}

#[test]
fn the_response_decomposes_into_its_three_cases() {
    // G (!a | F b) = G F b | G !a | F (b & X G !a): a loop (b recurs), an
    // Avoid (a never), a Reach-Avoid (the last b, then a never), under a
    // root that takes the best of them.
    let d = dvg_of(&grid_spec("G (a -> F b)")).unwrap();
    assert_eq!(counts(&d), (1, 2, 1), "{}", d.to_text());
    assert!(!d.has_tableau_groups());
    // A temporal response goes to a tableau group, the reason recorded.
    let (underlined, gap) = first_gap(&grid_spec("G (a -> F (b & F c))"));
    assert!(gap.help.contains("response"), "{}", gap.help);
    assert_eq!(underlined, "G (a -> F (b & F c))");
}

#[test]
fn temporal_target_under_g_is_a_tableau_group() {
    let (_, gap) = first_gap(&grid_spec("G F (a & F b)"));
    assert!(gap.message.contains("target"), "{}", gap.message);
}

/// `G (a -> b U c)` by hand: the one-step unfolding has two obligation
/// sets, I = the formula and P = `b U c & I` (an `a` without `c` seen,
/// waiting for `c` through `b`); each reaches the other, so one group of
/// two Reach-Avoid members, I and P, and P's stay condition `b` (P
/// stays, postponing `b U c`, exactly while `b` holds). The root is I's
/// entry node (reach `V[I]`), which the accepting transitions back to I
/// read too.
#[test]
fn the_scoped_until_is_one_group_of_two() {
    let d = dvg_of(&grid_spec("G (a -> b U c)")).unwrap();
    assert_eq!(d.loops.len(), 1, "{}", d.to_text());
    assert_eq!(d.loops[0].len(), 2, "{}", d.to_text());
    assert_eq!(d.nodes.len(), 3, "{}", d.to_text());
    assert!(
        matches!(d.node(d.root).reach, Some(VExpr::Value(m)) if m == d.loops[0][0]),
        "{}",
        d.to_text()
    );
    assert_eq!(d.arena.print(d.node(d.root).formula), "G (!a | b U c)");
    let p = d.node(d.loops[0][1]);
    assert_eq!(p.kind, dvgc::NodeKind::ReachAvoid);
    assert_eq!(d.arena.print(p.formula), "b U c & G (!a | b U c)");
    let avoid = match &p.avoid {
        dvgc::dvg::VExpr::Prop(f) => d.arena.print(*f),
        other => panic!("{other:?}"),
    };
    assert_eq!(avoid, "b");
}
