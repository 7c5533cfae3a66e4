//! The syntax tree of a `.tl` file: environment block, proposition
//! definitions and the temporal formula, each node with its source span.

use super::diag::Span;

/// A temporal-logic formula as written (binary `&`/`|` keep their nesting,
/// so printing and re-parsing gives the same tree).
#[derive(Clone, Debug)]
pub struct Formula {
    pub kind: FKind,
    pub span: Span,
}

/// Equality ignores spans: two formulas are equal when they say the same.
impl PartialEq for Formula {
    fn eq(&self, other: &Self) -> bool {
        self.kind == other.kind
    }
}

#[derive(Clone, Debug, PartialEq)]
pub enum FKind {
    True,
    False,
    Ap(String),
    Not(Box<Formula>),
    And(Box<Formula>, Box<Formula>),
    Or(Box<Formula>, Box<Formula>),
    Implies(Box<Formula>, Box<Formula>),
    Iff(Box<Formula>, Box<Formula>),
    Next(Box<Formula>),
    Eventually(Box<Formula>),
    Always(Box<Formula>),
    Until(Box<Formula>, Box<Formula>),
    Release(Box<Formula>, Box<Formula>),
}

impl Formula {
    pub fn new(kind: FKind) -> Self {
        Formula {
            kind,
            span: Span::default(),
        }
    }

    pub fn ap(name: &str) -> Self {
        Formula::new(FKind::Ap(name.to_string()))
    }

    pub fn negate(f: Formula) -> Self {
        Formula::new(FKind::Not(Box::new(f)))
    }

    pub fn binary(op: BinOp, a: Formula, b: Formula) -> Self {
        let (a, b) = (Box::new(a), Box::new(b));
        Formula::new(match op {
            BinOp::And => FKind::And(a, b),
            BinOp::Or => FKind::Or(a, b),
            BinOp::Implies => FKind::Implies(a, b),
            BinOp::Iff => FKind::Iff(a, b),
            BinOp::Until => FKind::Until(a, b),
            BinOp::Release => FKind::Release(a, b),
        })
    }

    /// The operands, left first (none for constants and propositions).
    pub fn children(&self) -> [Option<&Formula>; 2] {
        match &self.kind {
            FKind::True | FKind::False | FKind::Ap(_) => [None, None],
            FKind::Not(a) | FKind::Next(a) | FKind::Eventually(a) | FKind::Always(a) => {
                [Some(a), None]
            }
            FKind::And(a, b)
            | FKind::Or(a, b)
            | FKind::Implies(a, b)
            | FKind::Iff(a, b)
            | FKind::Until(a, b)
            | FKind::Release(a, b) => [Some(a), Some(b)],
        }
    }

    pub fn unary(op: UnOp, a: Formula) -> Self {
        let a = Box::new(a);
        Formula::new(match op {
            UnOp::Not => FKind::Not(a),
            UnOp::Next => FKind::Next(a),
            UnOp::Eventually => FKind::Eventually(a),
            UnOp::Always => FKind::Always(a),
        })
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinOp {
    And,
    Or,
    Implies,
    Iff,
    Until,
    Release,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum UnOp {
    Not,
    Next,
    Eventually,
    Always,
}

/// A real-valued expression defining an atomic proposition.
#[derive(Clone, Debug, PartialEq)]
pub struct Expr {
    pub kind: EKind,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub enum EKind {
    Num(f64),
    Str(String),
    /// A signal of the environment, possibly dotted (`agent0.pos`).
    Signal(String),
    Call(String, Span, Vec<Expr>),
    Neg(Box<Expr>),
    Bin(ArithOp, Box<Expr>, Box<Expr>),
    Vector(Vec<Expr>),
    Index(Box<Expr>, usize, Span),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ArithOp {
    Add,
    Sub,
    Mul,
    Div,
}

/// A value of an `env` parameter.
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    Num(f64),
    Str(String),
    Word(String),
    List(Vec<(Value, Span)>),
}

impl Value {
    pub fn describe(&self) -> &'static str {
        match self {
            Value::Num(_) => "a number",
            Value::Str(_) => "a string",
            Value::Word(_) => "a name",
            Value::List(_) => "a list",
        }
    }
}

#[derive(Clone, Debug)]
pub struct EnvBlock {
    pub name: String,
    pub name_span: Span,
    pub span: Span,
    pub params: Vec<Param>,
}

#[derive(Clone, Debug)]
pub struct Param {
    pub key: String,
    pub key_span: Span,
    pub value: Value,
    pub value_span: Span,
}

#[derive(Clone, Debug)]
pub struct ApDef {
    pub name: String,
    pub name_span: Span,
    pub expr: Expr,
}

/// A parsed (not yet checked) `.tl` file.
#[derive(Clone, Debug)]
pub struct File {
    pub env: Option<EnvBlock>,
    pub aps: Vec<ApDef>,
    pub spec: Option<(Formula, Span)>,
}
