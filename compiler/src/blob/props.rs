//! Compiles propositions to the runtime's stack bytecode
//! (`dvg_runtime::vm`): a proposition expression becomes straight-line code
//! over the state vector (vectors expanded element by element at compile
//! time), a propositional formula the min/max/negation of its
//! propositions' programs. The stack bound is proved by running the
//! runtime's own checker on every program before it is emitted.

use dvg_runtime::vm::{self, ProgramError};

use crate::logic::{Arena, Fid, Node};
use crate::spec::ast::{ArithOp, EKind, Expr};
use crate::spec::env::Schema;
use crate::spec::{ApDef, Shape};

/// Where each signal lives in the state vector: the schema's signals in
/// order, each taking its shape's numbers.
#[derive(Clone, Debug, PartialEq)]
pub struct StateLayout {
    pub signals: Vec<(String, usize, usize)>,
    pub dim: usize,
}

impl StateLayout {
    pub fn of(schema: &Schema) -> Self {
        let mut at = 0;
        let signals = schema
            .signals
            .iter()
            .map(|s| {
                let n = match s.shape {
                    Shape::Scalar => 1,
                    Shape::Vector(n) => n,
                };
                let entry = (s.name.clone(), at, n);
                at += n;
                entry
            })
            .collect();
        StateLayout { signals, dim: at }
    }

    pub(crate) fn find(&self, name: &str) -> Option<(usize, usize)> {
        self.signals
            .iter()
            .find(|s| s.0 == name)
            .map(|s| (s.1, s.2))
    }
}

/// Why a proposition could not be compiled.
#[derive(Debug, thiserror::Error)]
pub enum PropError {
    #[error(
        "proposition `{0}` uses `{1}`, which the runtime cannot evaluate from the state vector"
    )]
    Unsupported(String, String),
    #[error("proposition `{0}` needs more than {max} stack slots ({1:?}); split it into smaller propositions", max = vm::MAX_STACK)]
    Stack(String, ProgramError),
}

type Code = Vec<u8>;

fn op(code: &mut Code, o: u8) {
    code.push(o);
}

fn konst(v: f32) -> Code {
    let mut c = vec![vm::CONST];
    c.extend_from_slice(&v.to_le_bytes());
    c
}

fn load(i: usize) -> Code {
    let mut c = vec![vm::LOAD];
    c.extend_from_slice(&(i as u16).to_le_bytes());
    c
}

fn binary(a: &Code, b: &Code, o: u8) -> Code {
    let mut c = a.clone();
    c.extend_from_slice(b);
    op(&mut c, o);
    c
}

fn fold(parts: Vec<Code>, o: u8) -> Code {
    let mut it = parts.into_iter();
    let first = it.next().unwrap_or_else(|| konst(f32::NAN));
    it.fold(first, |acc, p| binary(&acc, &p, o))
}

struct ExprCompiler<'a> {
    layout: &'a StateLayout,
    name: &'a str,
}

impl ExprCompiler<'_> {
    /// One code fragment per element (a scalar is one element).
    fn compile(&self, e: &Expr) -> Result<Vec<Code>, PropError> {
        let unsupported =
            |what: &str| PropError::Unsupported(self.name.to_string(), what.to_string());
        Ok(match &e.kind {
            EKind::Num(n) => vec![konst(*n as f32)],
            EKind::Str(_) => return Err(unsupported("a string")),
            EKind::Signal(s) => {
                let (at, n) = self.layout.find(s).ok_or_else(|| unsupported(s))?;
                (at..at + n).map(load).collect()
            }
            EKind::Neg(a) => self
                .compile(a)?
                .into_iter()
                .map(|mut c| {
                    op(&mut c, vm::NEG);
                    c
                })
                .collect(),
            EKind::Bin(o, a, b) => {
                let (x, y) = (self.compile(a)?, self.compile(b)?);
                let code = match o {
                    ArithOp::Add => vm::ADD,
                    ArithOp::Sub => vm::SUB,
                    ArithOp::Mul => vm::MUL,
                    ArithOp::Div => vm::DIV,
                };
                let n = x.len().max(y.len());
                (0..n)
                    .map(|i| binary(&x[i.min(x.len() - 1)], &y[i.min(y.len() - 1)], code))
                    .collect()
            }
            EKind::Vector(items) => {
                let mut out = Vec::new();
                for i in items {
                    out.extend(self.compile(i)?);
                }
                out
            }
            EKind::Index(v, i, _) => {
                let parts = self.compile(v)?;
                vec![parts
                    .get(*i)
                    .cloned()
                    .ok_or_else(|| unsupported("an index out of range"))?]
            }
            EKind::Call(f, _, args) => {
                let a: Vec<Vec<Code>> = args
                    .iter()
                    .map(|x| self.compile(x))
                    .collect::<Result<_, _>>()?;
                let unary = |parts: &[Code], o: u8| -> Vec<Code> {
                    parts
                        .iter()
                        .map(|c| {
                            let mut c = c.clone();
                            op(&mut c, o);
                            c
                        })
                        .collect()
                };
                let squares = |parts: Vec<Code>| -> Code {
                    fold(
                        parts
                            .into_iter()
                            .map(|mut c| {
                                op(&mut c, vm::DUP);
                                op(&mut c, vm::MUL);
                                c
                            })
                            .collect(),
                        vm::ADD,
                    )
                };
                match (f.as_str(), a.as_slice()) {
                    ("min" | "max", [one]) => vec![fold(
                        one.clone(),
                        if f == "min" { vm::MIN } else { vm::MAX },
                    )],
                    ("min" | "max", many) => vec![fold(
                        many.iter().map(|p| p[0].clone()).collect(),
                        if f == "min" { vm::MIN } else { vm::MAX },
                    )],
                    ("abs", [x]) => unary(x, vm::ABS),
                    ("sqrt", [x]) => unary(x, vm::SQRT),
                    ("sparse", [x]) => unary(x, vm::SPARSE),
                    ("clip", [x, lo, hi]) => {
                        let mut c = x[0].clone();
                        c.extend_from_slice(&lo[0]);
                        c.extend_from_slice(&hi[0]);
                        op(&mut c, vm::CLIP);
                        vec![c]
                    }
                    ("norm", [x]) => {
                        let mut c = squares(x.clone());
                        op(&mut c, vm::SQRT);
                        vec![c]
                    }
                    ("dist", [x, y]) => {
                        let diffs = x
                            .iter()
                            .zip(y)
                            .map(|(p, q)| binary(p, q, vm::SUB))
                            .collect();
                        let mut c = squares(diffs);
                        op(&mut c, vm::SQRT);
                        vec![c]
                    }
                    _ => return Err(unsupported(f)),
                }
            }
        })
    }
}

/// The program of one proposition's predicate value, `clip(EXPR, -1, 1)`.
pub fn ap_program(ap: &ApDef, layout: &StateLayout) -> Result<Code, PropError> {
    let parts = ExprCompiler {
        layout,
        name: &ap.name,
    }
    .compile(&ap.expr)?;
    let mut code = parts.into_iter().next().unwrap_or_else(|| konst(f32::NAN));
    op(&mut code, vm::CLIP1);
    vm::check(&code, layout.dim).map_err(|e| PropError::Stack(ap.name.clone(), e))?;
    Ok(code)
}

/// The program of a purely propositional formula over the propositions.
pub fn formula_program(
    arena: &Arena,
    f: Fid,
    aps: &[ApDef],
    layout: &StateLayout,
) -> Result<Code, PropError> {
    fn go(arena: &Arena, f: Fid, aps: &[ApDef], layout: &StateLayout) -> Result<Code, PropError> {
        Ok(match arena.node(f) {
            Node::True => konst(1.0),
            Node::False => konst(-1.0),
            Node::Lit { ap, neg } => {
                let mut c = ap_program(&aps[*ap as usize], layout)?;
                if *neg {
                    op(&mut c, vm::NEG);
                }
                c
            }
            Node::And(cs) | Node::Or(cs) => {
                let o = if matches!(arena.node(f), Node::And(_)) {
                    vm::MIN
                } else {
                    vm::MAX
                };
                let parts = cs
                    .iter()
                    .map(|&c| go(arena, c, aps, layout))
                    .collect::<Result<_, _>>()?;
                fold(parts, o)
            }
            _ => {
                return Err(PropError::Unsupported(
                    arena.print(f),
                    "a temporal operator".into(),
                ))
            }
        })
    }
    let code = go(arena, f, aps, layout)?;
    vm::check(&code, layout.dim).map_err(|e| PropError::Stack(arena.print(f), e))?;
    Ok(code)
}
