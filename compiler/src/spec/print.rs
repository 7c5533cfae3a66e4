//! Prints formulas in the spec language with the fewest parentheses that
//! keep the tree: parsing the printed text gives the same formula back.

use super::ast::{FKind, Formula};

const IMPLIES: u8 = 1;
const OR: u8 = 2;
const AND: u8 = 3;
const UNTIL: u8 = 4;
const PREFIX: u8 = 5;
const ATOM: u8 = 6;

fn precedence(f: &FKind) -> u8 {
    match f {
        FKind::Implies(..) | FKind::Iff(..) => IMPLIES,
        FKind::Or(..) => OR,
        FKind::And(..) => AND,
        FKind::Until(..) | FKind::Release(..) => UNTIL,
        FKind::Not(_) | FKind::Next(_) | FKind::Eventually(_) | FKind::Always(_) => PREFIX,
        FKind::True | FKind::False | FKind::Ap(_) => ATOM,
    }
}

/// The formula in Spot syntax.
pub fn print_formula(f: &Formula) -> String {
    let mut out = String::new();
    write_formula(f, 0, &mut out);
    out
}

fn write_formula(f: &Formula, min_prec: u8, out: &mut String) {
    let prec = precedence(&f.kind);
    let paren = prec < min_prec;
    if paren {
        out.push('(');
    }
    match &f.kind {
        FKind::True => out.push_str("true"),
        FKind::False => out.push_str("false"),
        FKind::Ap(name) => out.push_str(name),
        FKind::Not(a) => {
            out.push('!');
            write_formula(a, PREFIX, out);
        }
        FKind::Next(a) => prefix("X", a, out),
        FKind::Eventually(a) => prefix("F", a, out),
        FKind::Always(a) => prefix("G", a, out),
        // Left-associative: the right operand binds tighter.
        FKind::And(a, b) => infix(a, " & ", b, AND, AND + 1, out),
        FKind::Or(a, b) => infix(a, " | ", b, OR, OR + 1, out),
        // Right-associative: the left operand binds tighter.
        FKind::Implies(a, b) => infix(a, " -> ", b, IMPLIES + 1, IMPLIES, out),
        FKind::Iff(a, b) => infix(a, " <-> ", b, IMPLIES + 1, IMPLIES, out),
        FKind::Until(a, b) => infix(a, " U ", b, UNTIL + 1, UNTIL, out),
        FKind::Release(a, b) => infix(a, " R ", b, UNTIL + 1, UNTIL, out),
    }
    if paren {
        out.push(')');
    }
}

fn prefix(op: &str, a: &Formula, out: &mut String) {
    out.push_str(op);
    out.push(' ');
    write_formula(a, PREFIX, out);
}

fn infix(a: &Formula, op: &str, b: &Formula, left: u8, right: u8, out: &mut String) {
    write_formula(a, left, out);
    out.push_str(op);
    write_formula(b, right, out);
}
