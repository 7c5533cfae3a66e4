//! Random formulas of the decomposable class over the propositions
//! `a`, `b`, `c`.

use super::lasso::APS;
use dvgc::spec::{FKind, Formula};
use proptest::prelude::*;

pub fn pp() -> impl Strategy<Value = Formula> {
    let leaf = prop_oneof![
        6 => prop::sample::select(APS.to_vec()).prop_map(Formula::ap),
        1 => Just(Formula::new(FKind::True)),
        1 => Just(Formula::new(FKind::False)),
    ];
    leaf.prop_recursive(2, 6, 2, |inner| {
        prop_oneof![
            inner.clone().prop_map(Formula::negate),
            (inner.clone(), inner.clone()).prop_map(|(a, b)| bin(FKind::And, a, b)),
            (inner.clone(), inner).prop_map(|(a, b)| bin(FKind::Or, a, b)),
        ]
    })
}

pub fn bin(k: fn(Box<Formula>, Box<Formula>) -> FKind, a: Formula, b: Formula) -> Formula {
    Formula::new(k(Box::new(a), Box::new(b)))
}

pub fn un(k: fn(Box<Formula>) -> FKind, a: Formula) -> Formula {
    Formula::new(k(Box::new(a)))
}

/// Formulas of the decomposable class: until chains with temporal targets,
/// any-order goals, safety, reach-stay, recurrences, `X`, `R` and `|`.
pub fn decomposable() -> impl Strategy<Value = Formula> {
    let atoms = prop_oneof![
        pp().prop_map(|p| un(FKind::Eventually, p)),
        pp().prop_map(|p| un(FKind::Always, p)),
        pp().prop_map(|p| un(FKind::Always, un(FKind::Eventually, p))),
        (pp(), pp()).prop_map(|(q, r)| un(FKind::Always, bin(FKind::Until, q, r))),
        pp().prop_map(|p| un(FKind::Eventually, un(FKind::Always, p))),
        (pp(), pp()).prop_map(|(q, r)| bin(FKind::Until, q, r)),
        (pp(), pp()).prop_map(|(q, r)| bin(FKind::Release, q, r)),
        pp(),
    ];
    atoms.prop_recursive(3, 12, 2, |inner| {
        prop_oneof![
            3 => (inner.clone(), inner.clone()).prop_map(|(a, b)| bin(FKind::And, a, b)),
            1 => (inner.clone(), inner.clone()).prop_map(|(a, b)| bin(FKind::Or, a, b)),
            2 => (pp(), inner.clone()).prop_map(|(p, t)| un(FKind::Eventually, bin(FKind::And, p, t))),
            1 => (pp(), pp(), inner.clone()).prop_map(|(q, p, t)| bin(FKind::Until, q, bin(FKind::And, p, t))),
            1 => inner.prop_map(|t| un(FKind::Next, t)),
        ]
    })
}

/// `G` of a disjunction with one temporal part that the normal form
/// rewrites into the class: the response `G (π | F b)` (written `G (a ->
/// F b)` half the time) and `G (π | G b)`, alone or beside a formula of
/// the class.
pub fn g_of_disjunction() -> impl Strategy<Value = Formula> {
    let shape = prop_oneof![
        (pp(), pp())
            .prop_map(|(a, b)| un(FKind::Always, bin(FKind::Or, a, un(FKind::Eventually, b)))),
        (pp(), pp()).prop_map(|(a, b)| un(
            FKind::Always,
            bin(FKind::Implies, a, un(FKind::Eventually, b))
        )),
        (pp(), pp()).prop_map(|(a, b)| un(FKind::Always, bin(FKind::Or, a, un(FKind::Always, b)))),
        (pp(), pp())
            .prop_map(|(a, b)| un(FKind::Always, bin(FKind::Implies, a, un(FKind::Always, b)))),
    ];
    prop_oneof![
        2 => shape.clone(),
        1 => (shape.clone(), decomposable()).prop_map(|(s, f)| bin(FKind::And, s, f)),
        1 => (shape.clone(), shape).prop_map(|(s, t)| bin(FKind::And, s, t)),
    ]
}

/// The shapes of the specification patterns that the rules' shapes do not
/// cover and tableau groups do (`valtr::tableau`): scoped untils and
/// weak untils under `G` (`G (q & !r -> (p W r))`), `G (a | X G b)`,
/// temporal responses `G (a -> F (b & X F c))`, temporal left sides of
/// `U`, alone or beside a formula of the class.
pub fn scoped_pattern() -> impl Strategy<Value = Formula> {
    let weak = |p: Formula, r: Formula| {
        bin(
            FKind::Or,
            bin(FKind::Until, p.clone(), r),
            un(FKind::Always, p),
        )
    };
    let shape = prop_oneof![
        (pp(), pp(), pp(), pp()).prop_map(move |(q, r, p, s)| un(
            FKind::Always,
            bin(
                FKind::Implies,
                bin(FKind::And, q, Formula::negate(r.clone())),
                bin(FKind::Or, weak(p, r), s)
            )
        )),
        (pp(), pp(), pp()).prop_map(|(a, b, c)| un(
            FKind::Always,
            bin(FKind::Implies, a, bin(FKind::Until, b, c))
        )),
        (pp(), pp()).prop_map(|(a, b)| un(
            FKind::Always,
            bin(FKind::Or, a, un(FKind::Next, un(FKind::Always, b)))
        )),
        (pp(), pp(), pp()).prop_map(|(a, b, c)| un(
            FKind::Always,
            bin(
                FKind::Implies,
                a,
                un(
                    FKind::Eventually,
                    bin(FKind::And, b, un(FKind::Next, un(FKind::Eventually, c)))
                )
            )
        )),
        (pp(), pp(), pp()).prop_map(|(a, b, c)| bin(
            FKind::Until,
            bin(FKind::Implies, a, un(FKind::Eventually, b)),
            c
        )),
        (pp(), pp(), pp()).prop_map(|(a, b, c)| un(
            FKind::Always,
            bin(FKind::Or, a, bin(FKind::Until, un(FKind::Next, b), c))
        )),
    ];
    prop_oneof![
        2 => shape.clone(),
        1 => (shape.clone(), decomposable()).prop_map(|(s, f)| bin(FKind::And, s, f)),
        1 => (shape.clone(), shape).prop_map(|(s, t)| bin(FKind::And, s, t)),
    ]
}

/// Any formula over `aps` mixing `! & | -> <-> X F G U R`, as deep as
/// `depth` with about `size` nodes.
pub fn any_formula(aps: &[&'static str], depth: u32, size: u32) -> impl Strategy<Value = Formula> {
    let leaf = prop_oneof![
        6 => prop::sample::select(aps.to_vec()).prop_map(Formula::ap),
        1 => Just(Formula::new(FKind::True)),
        1 => Just(Formula::new(FKind::False)),
    ];
    leaf.prop_recursive(depth, size, 2, |inner| {
        let b = |f: fn(Box<Formula>, Box<Formula>) -> FKind| {
            (inner.clone(), inner.clone())
                .prop_map(move |(x, y)| Formula::new(f(Box::new(x), Box::new(y))))
        };
        let u = |f: fn(Box<Formula>) -> FKind| {
            inner
                .clone()
                .prop_map(move |x| Formula::new(f(Box::new(x))))
        };
        prop_oneof![
            2 => u(FKind::Not),
            2 => b(FKind::And),
            2 => b(FKind::Or),
            1 => b(FKind::Implies),
            1 => b(FKind::Iff),
            1 => u(FKind::Next),
            2 => u(FKind::Eventually),
            2 => u(FKind::Always),
            2 => b(FKind::Until),
            1 => b(FKind::Release),
        ]
    })
}
