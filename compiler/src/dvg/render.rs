//! DVG output: one line per node (text), JSON for tools, and Graphviz dot
//! drawn like the paper's DVG figure.

use std::fmt::Write as _;

use serde_json::{json, Value};

use super::{Dvg, NodeKind, VExpr};

impl Dvg {
    /// An expression in formula-like syntax: `&` is min, `|` is max,
    /// `V[n3]` a node's Value, `X (...)` the best next-state value.
    pub fn expr_string(&self, e: &VExpr) -> String {
        let mut s = String::new();
        self.write_expr(e, false, &mut s);
        s
    }

    fn write_expr(&self, e: &VExpr, in_junction: bool, out: &mut String) {
        match e {
            VExpr::Const(c) if *c >= 1.0 => out.push_str("true"),
            VExpr::Const(c) if *c <= -1.0 => out.push_str("false"),
            VExpr::Const(c) => {
                let _ = write!(out, "{c}");
            }
            VExpr::Prop(f) => {
                let text = self.arena.print(*f);
                let compound = text.contains(' ');
                if compound && in_junction {
                    out.push('(');
                }
                out.push_str(&text);
                if compound && in_junction {
                    out.push(')');
                }
            }
            VExpr::Value(n) => {
                let _ = write!(out, "V[{n}]");
            }
            VExpr::Next(inner) => {
                out.push_str("X ");
                let simple = matches!(**inner, VExpr::Value(_) | VExpr::Const(_));
                if !simple {
                    out.push('(');
                }
                self.write_expr(inner, false, out);
                if !simple {
                    out.push(')');
                }
            }
            VExpr::Min(es) | VExpr::Max(es) => {
                let sep = if matches!(e, VExpr::Min(_)) {
                    " & "
                } else {
                    " | "
                };
                if in_junction {
                    out.push('(');
                }
                for (i, c) in es.iter().enumerate() {
                    if i > 0 {
                        out.push_str(sep);
                    }
                    self.write_expr(c, true, out);
                }
                if in_junction {
                    out.push(')');
                }
            }
        }
    }

    /// An expression as a JSON tree, for tools that evaluate it.
    pub fn expr_json(&self, e: &VExpr) -> Value {
        match e {
            VExpr::Const(c) => json!({ "const": c }),
            VExpr::Prop(f) => json!({ "prop": self.arena.print(*f) }),
            VExpr::Value(n) => json!({ "value": n.to_string() }),
            VExpr::Next(inner) => json!({ "next": self.expr_json(inner) }),
            VExpr::Min(es) => {
                json!({ "min": es.iter().map(|c| self.expr_json(c)).collect::<Vec<_>>() })
            }
            VExpr::Max(es) => {
                json!({ "max": es.iter().map(|c| self.expr_json(c)).collect::<Vec<_>>() })
            }
        }
    }

    /// One line per node: id, kind, formula, reach, avoid, children.
    pub fn to_text(&self) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "spec {}  ({} nodes: {} avoid, {} reach_avoid, {} reach_avoid_loop; root {}{})",
            self.arena.print(self.formula),
            self.nodes.len(),
            self.count(NodeKind::Avoid),
            self.count(NodeKind::ReachAvoid),
            self.count(NodeKind::ReachAvoidLoop),
            self.root,
            self.guard.map_or(String::new(), |g| format!(", guard {g}"))
        );
        for n in &self.nodes {
            let reach = n
                .reach
                .as_ref()
                .map_or("-".to_string(), |r| self.expr_string(r));
            let children: Vec<String> = n.children.iter().map(|c| c.to_string()).collect();
            let _ = writeln!(
                out,
                "{}{} {} | {} | reach: {} | avoid: {} | children: [{}]",
                n.id,
                if n.id == self.root { "*" } else { "" },
                n.kind.name(),
                self.arena.print(n.formula),
                reach,
                self.expr_string(&n.avoid),
                children.join(", ")
            );
        }
        out
    }

    /// The JSON document of `dvgc dvg --format json`.
    pub fn to_json(&self) -> Value {
        let nodes: Vec<Value> = self
            .nodes
            .iter()
            .map(|n| {
                json!({
                    "id": n.id.to_string(),
                    "kind": n.kind.name(),
                    "formula": self.arena.print(n.formula),
                    "reach": n.reach.as_ref().map(|r| self.expr_string(r)),
                    "avoid": self.expr_string(&n.avoid),
                    "reach_expr": n.reach.as_ref().map(|r| self.expr_json(r)),
                    "avoid_expr": self.expr_json(&n.avoid),
                    "children": n.children.iter().map(|c| c.to_string()).collect::<Vec<_>>(),
                })
            })
            .collect();
        json!({
            "formula": self.arena.print(self.formula),
            "propositions": self.arena.ap_names(),
            "root": self.root.to_string(),
            "guard": self.guard.map(|g| g.to_string()),
            "nodes": nodes,
            "order": self.order().iter().map(|n| n.to_string()).collect::<Vec<_>>(),
            "loops": self.loops.iter().map(|g| g.iter().map(|n| n.to_string()).collect::<Vec<_>>()).collect::<Vec<_>>(),
        })
    }

    /// Graphviz dot: Values as boxes coloured by kind (the paper's
    /// colours: Avoid red, Reach-Avoid teal, Reach-Avoid-Loop orange),
    /// edges from a node to the Values it reads, loop groups as clusters.
    pub fn to_dot(&self) -> String {
        let mut out = String::new();
        out.push_str("digraph dvg {\n  rankdir=TB;\n  node [shape=box, style=\"rounded,filled\", fontname=\"Helvetica\"];\n");
        let _ = writeln!(
            out,
            "  label=\"{}\";\n  labelloc=t;",
            escape(&self.arena.print(self.formula))
        );
        for n in &self.nodes {
            if n.loop_group.is_some() {
                continue;
            }
            let _ = writeln!(out, "  {}", self.dot_node(n.id));
        }
        for (g, members) in self.loops.iter().enumerate() {
            let _ = writeln!(
                out,
                "  subgraph cluster_loop{g} {{\n    label=\"loop group {g}\";\n    style=dashed;\n    color=\"#e69138\";"
            );
            for &m in members {
                let _ = writeln!(out, "    {}", self.dot_node(m));
            }
            out.push_str("  }\n");
        }
        for n in &self.nodes {
            let group = n.loop_group;
            for &c in &n.children {
                let same_loop = group.is_some() && self.node(c).loop_group == group;
                let style = if same_loop {
                    " [style=dashed, color=\"#e69138\", label=\"X\"]"
                } else {
                    ""
                };
                let _ = writeln!(out, "  {} -> {}{};", n.id, c, style);
            }
            if group.is_some() && n.children.is_empty() {
                let _ = writeln!(
                    out,
                    "  {} -> {} [style=dashed, color=\"#e69138\", label=\"X\"];",
                    n.id, n.id
                );
            }
        }
        out.push_str("}\n");
        out
    }

    fn dot_node(&self, id: super::NodeId) -> String {
        let n = self.node(id);
        let (symbol, colour) = match n.kind {
            NodeKind::Avoid => ("A", "#f4cccc"),
            NodeKind::ReachAvoid => ("RA", "#d0ece7"),
            NodeKind::ReachAvoidLoop => ("RA\u{2113}", "#fce5cd"),
        };
        // The root drawn bold, the guard (the safety obligations' node,
        // which the safety filter watches) dashed.
        let root = if id == self.root {
            ", penwidth=2.5"
        } else if Some(id) == self.guard {
            ", style=\"rounded,filled,dashed\""
        } else {
            ""
        };
        let mut label = format!("{id}: {symbol}\\n{}", escape(&self.arena.print(n.formula)));
        if let Some(r) = &n.reach {
            let _ = write!(label, "\\nr: {}", escape(&self.expr_string(r)));
        }
        let _ = write!(label, "\\nq: {}", escape(&self.expr_string(&n.avoid)));
        format!("{id} [label=\"{label}\", fillcolor=\"{colour}\"{root}];")
    }
}

fn escape(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "\\\"")
}
