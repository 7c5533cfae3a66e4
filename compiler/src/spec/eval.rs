//! Evaluates checked proposition expressions against an environment's
//! signals: the predicate value is `clip(EXPR, -1, 1)`; a NaN (e.g.
//! `sqrt` of a negative number) counts as `-1`, "does not hold".

use super::ast::{ArithOp, EKind, Expr};

/// A signal or expression value.
#[derive(Clone, Debug, PartialEq)]
pub enum Val {
    Scalar(f64),
    Vector(Vec<f64>),
}

/// What an environment answers about one state.
pub trait Signals {
    /// The value of a signal, `None` if unknown.
    fn signal(&self, name: &str) -> Option<Val>;
    /// An environment function of a string argument (e.g. `region("a")`).
    fn call(&self, name: &str, arg: &str) -> Option<f64>;
}

/// The predicate value of a proposition at one state, in `[-1, 1]`.
pub fn predicate(e: &Expr, signals: &dyn Signals) -> f64 {
    match eval(e, signals) {
        Val::Scalar(x) if x.is_nan() => -1.0,
        Val::Scalar(x) => x.clamp(-1.0, 1.0),
        Val::Vector(_) => -1.0,
    }
}

fn scalar(v: Val) -> f64 {
    match v {
        Val::Scalar(x) => x,
        Val::Vector(_) => f64::NAN,
    }
}

fn map(v: Val, f: impl Fn(f64) -> f64) -> Val {
    match v {
        Val::Scalar(x) => Val::Scalar(f(x)),
        Val::Vector(xs) => Val::Vector(xs.into_iter().map(f).collect()),
    }
}

fn zip(a: Val, b: Val, f: impl Fn(f64, f64) -> f64) -> Val {
    match (a, b) {
        (Val::Scalar(x), Val::Scalar(y)) => Val::Scalar(f(x, y)),
        (Val::Scalar(x), Val::Vector(ys)) => Val::Vector(ys.into_iter().map(|y| f(x, y)).collect()),
        (Val::Vector(xs), Val::Scalar(y)) => Val::Vector(xs.into_iter().map(|x| f(x, y)).collect()),
        (Val::Vector(xs), Val::Vector(ys)) if xs.len() == ys.len() => {
            Val::Vector(xs.into_iter().zip(ys).map(|(x, y)| f(x, y)).collect())
        }
        _ => Val::Scalar(f64::NAN),
    }
}

fn elements(v: Val) -> Vec<f64> {
    match v {
        Val::Scalar(x) => vec![x],
        Val::Vector(xs) => xs,
    }
}

/// Evaluates an expression; shape mismatches (impossible after checking)
/// give NaN.
pub fn eval(e: &Expr, signals: &dyn Signals) -> Val {
    match &e.kind {
        EKind::Num(n) => Val::Scalar(*n),
        EKind::Str(_) => Val::Scalar(f64::NAN),
        EKind::Signal(name) => signals.signal(name).unwrap_or(Val::Scalar(f64::NAN)),
        EKind::Neg(a) => map(eval(a, signals), |x| -x),
        EKind::Bin(op, a, b) => {
            let f = match op {
                ArithOp::Add => |x: f64, y: f64| x + y,
                ArithOp::Sub => |x: f64, y: f64| x - y,
                ArithOp::Mul => |x: f64, y: f64| x * y,
                ArithOp::Div => |x: f64, y: f64| x / y,
            };
            zip(eval(a, signals), eval(b, signals), f)
        }
        EKind::Vector(items) => {
            Val::Vector(items.iter().map(|i| scalar(eval(i, signals))).collect())
        }
        EKind::Index(v, i, _) => match eval(v, signals) {
            Val::Vector(xs) => Val::Scalar(xs.get(*i).copied().unwrap_or(f64::NAN)),
            Val::Scalar(_) => Val::Scalar(f64::NAN),
        },
        EKind::Call(name, _, args) => {
            if let [Expr {
                kind: EKind::Str(s),
                ..
            }] = args.as_slice()
            {
                if let Some(v) = signals.call(name, s) {
                    return Val::Scalar(v);
                }
            }
            let vals: Vec<Val> = args.iter().map(|a| eval(a, signals)).collect();
            call_builtin(name, vals)
        }
    }
}

fn call_builtin(name: &str, mut args: Vec<Val>) -> Val {
    let nan = Val::Scalar(f64::NAN);
    match (name, args.len()) {
        ("min" | "max", n) => {
            // One argument: reduce a vector; several: reduce the scalars.
            let xs: Vec<f64> = if n == 1 {
                elements(args.remove(0))
            } else {
                args.into_iter().map(scalar).collect()
            };
            let reduced = if name == "min" {
                xs.into_iter().fold(f64::INFINITY, f64::min)
            } else {
                xs.into_iter().fold(f64::NEG_INFINITY, f64::max)
            };
            Val::Scalar(reduced)
        }
        ("abs", 1) => map(args.remove(0), f64::abs),
        ("sqrt", 1) => map(args.remove(0), f64::sqrt),
        ("sparse", 1) => Val::Scalar(if scalar(args.remove(0)) >= 0.0 {
            1.0
        } else {
            -1.0
        }),
        ("clip", 3) => {
            let hi = scalar(args.remove(2));
            let lo = scalar(args.remove(1));
            Val::Scalar(scalar(args.remove(0)).max(lo).min(hi))
        }
        ("norm", 1) => Val::Scalar(
            elements(args.remove(0))
                .iter()
                .map(|x| x * x)
                .sum::<f64>()
                .sqrt(),
        ),
        ("dist", 2) => {
            let b = elements(args.remove(1));
            let a = elements(args.remove(0));
            if a.len() != b.len() {
                return nan;
            }
            Val::Scalar(
                a.iter()
                    .zip(&b)
                    .map(|(x, y)| (x - y) * (x - y))
                    .sum::<f64>()
                    .sqrt(),
            )
        }
        _ => nan,
    }
}
