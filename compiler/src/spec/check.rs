//! Name resolution and type checking: proposition expressions against the
//! environment's signals and functions, formula names against the declared
//! propositions.

use std::collections::HashMap;

use super::ast::{EKind, Expr, FKind, File, Formula};
use super::diag::{ErrorKind, Reporter, Span, SpecError};
use super::env::{build_env, did_you_mean, Schema, Shape};
use super::{ApDef, Spec};

/// Names that are operators or keywords and cannot name a proposition.
const RESERVED: [&str; 14] = [
    "X", "F", "G", "U", "R", "W", "M", "V", "xor", "true", "false", "env", "ap", "spec",
];

/// Built-in functions of proposition expressions.
const BUILTINS: [&str; 8] = [
    "min", "max", "abs", "clip", "sqrt", "dist", "norm", "sparse",
];

pub fn check(file: File, rep: &Reporter) -> Result<Spec, SpecError> {
    let end = rep.source().text.len();
    let env_block = file.env.as_ref().ok_or_else(|| {
        rep.error(
            ErrorKind::MissingEnv,
            Span::new(0, 0),
            "the file has no `env` block",
            "expected `env NAME { ... }`",
            Some("start the file with e.g. `env grid { map = \"\"\" ... \"\"\" }`".into()),
        )
    })?;
    let env = build_env(env_block, rep)?;

    let mut aps: Vec<ApDef> = Vec::new();
    let mut seen: HashMap<String, Span> = HashMap::new();
    for def in file.aps {
        if RESERVED.contains(&def.name.as_str()) {
            return Err(rep.error(
                ErrorKind::ReservedName,
                def.name_span,
                format!(
                    "`{}` is an operator or keyword and cannot name a proposition",
                    def.name
                ),
                "reserved",
                Some(format!(
                    "pick another name, e.g. `{}_`",
                    def.name.to_lowercase()
                )),
            ));
        }
        let mut chars = def.name.chars();
        if let (Some(c @ ('F' | 'G' | 'X')), Some(second)) = (chars.next(), chars.next()) {
            if !second.is_ascii_digit() {
                return Err(rep.error(
                    ErrorKind::ReservedName,
                    def.name_span,
                    format!(
                        "`{}` cannot name a proposition: a formula reads it as `{c} {}`, as Spot does",
                        def.name,
                        &def.name[1..]
                    ),
                    "starts with an operator letter",
                    Some(format!(
                        "pick a name that does not start with `F`, `G` or `X` followed by a letter, e.g. `{}`",
                        def.name.to_lowercase()
                    )),
                ));
            }
        }
        if let Some(first) = seen.get(&def.name) {
            let (line, col) = rep.source().line_col(first.start);
            return Err(rep.error(
                ErrorKind::DuplicateProposition,
                def.name_span,
                format!("proposition `{}` is defined twice", def.name),
                "second definition",
                Some(format!(
                    "the first definition is at line {line}, column {col}; rename or remove one"
                )),
            ));
        }
        let shape = ExprChecker {
            schema: &env.schema,
            rep,
        }
        .check(&def.expr)?;
        if shape != Shape::Scalar {
            return Err(rep.error(
                ErrorKind::Shape,
                def.expr.span,
                format!(
                    "proposition `{}` is {}, but a proposition needs a scalar",
                    def.name,
                    shape.describe()
                ),
                "not a scalar",
                Some("reduce it, e.g. with `norm(...)`, `dist(a, b)` or an index `v[0]`".into()),
            ));
        }
        seen.insert(def.name.clone(), def.name_span);
        aps.push(ApDef {
            name: def.name,
            span: def.name_span,
            expr: def.expr,
        });
    }

    let (formula, _) = file.spec.ok_or_else(|| {
        rep.error(
            ErrorKind::MissingSpec,
            Span::new(end, end),
            "the file has no `spec`",
            "expected `spec FORMULA` by here",
            Some("add e.g. `spec F a & G !w` after the `ap` definitions".into()),
        )
    })?;
    let names: Vec<&str> = aps.iter().map(|a| a.name.as_str()).collect();
    check_formula_names(&formula, &names, rep)?;
    Ok(Spec {
        source: rep.source().clone(),
        env,
        aps,
        formula,
    })
}

/// Every proposition the formula uses must be declared.
pub fn check_formula_names(f: &Formula, names: &[&str], rep: &Reporter) -> Result<(), SpecError> {
    let mut stack = vec![f];
    while let Some(f) = stack.pop() {
        if let FKind::Ap(name) = &f.kind {
            if !names.contains(&name.as_str()) {
                return Err(undeclared(name, f.span, names, rep));
            }
        }
        // Right first, so the leftmost undeclared name is reported.
        stack.extend(f.children().into_iter().rev().flatten());
    }
    Ok(())
}

fn undeclared(name: &str, span: Span, names: &[&str], rep: &Reporter) -> SpecError {
    let help = operator_split(name, names)
        .map(|s| format!("did you mean `{s}`? operators must stand apart from names"))
        .or_else(|| {
            did_you_mean(name, names.iter().copied()).map(|s| format!("did you mean `{s}`?"))
        })
        .unwrap_or_else(|| {
            if names.is_empty() {
                format!("declare it with `ap {name} = ...`")
            } else {
                format!(
                    "declare it with `ap {name} = ...`; declared: {}",
                    names
                        .iter()
                        .map(|n| format!("`{n}`"))
                        .collect::<Vec<_>>()
                        .join(", ")
                )
            }
        });
    rep.error(
        ErrorKind::UndeclaredProposition,
        span,
        format!("undeclared proposition `{name}`"),
        "not declared with `ap`",
        Some(help),
    )
}

/// `Fa` → `F a`, `GFa` → `G F a`, `aUb` → `a U b` when the pieces are
/// declared propositions.
fn operator_split(name: &str, names: &[&str]) -> Option<String> {
    let declared = |s: &str| names.contains(&s);
    let prefix_ops = name
        .bytes()
        .take_while(|b| matches!(b, b'X' | b'F' | b'G'))
        .count();
    for k in 1..=prefix_ops {
        let rest = &name[k..];
        if declared(rest) {
            let ops: Vec<String> = name[..k].chars().map(|c| c.to_string()).collect();
            return Some(format!("{} {rest}", ops.join(" ")));
        }
    }
    for (i, ch) in name.char_indices() {
        if (ch == 'U' || ch == 'R') && i > 0 && declared(&name[..i]) && declared(&name[i + 1..]) {
            return Some(format!("{} {ch} {}", &name[..i], &name[i + 1..]));
        }
    }
    None
}

struct ExprChecker<'a> {
    schema: &'a Schema,
    rep: &'a Reporter,
}

impl ExprChecker<'_> {
    fn check(&self, e: &Expr) -> Result<Shape, SpecError> {
        match &e.kind {
            EKind::Num(_) => Ok(Shape::Scalar),
            EKind::Str(_) => Err(self.rep.error(
                ErrorKind::Shape,
                e.span,
                "a string is not a number",
                "string here",
                Some("strings only name things, e.g. `region(\"a\")` on a grid".into()),
            )),
            EKind::Signal(name) => match self.schema.signal(name) {
                Some(s) => Ok(s.shape),
                None => Err(self.unknown_signal(name, e.span)),
            },
            EKind::Neg(a) => self.check(a),
            EKind::Bin(_, a, b) => {
                let (sa, sb) = (self.check(a)?, self.check(b)?);
                match (sa, sb) {
                    (Shape::Scalar, s) | (s, Shape::Scalar) => Ok(s),
                    (Shape::Vector(n), Shape::Vector(m)) if n == m => Ok(sa),
                    _ => Err(self.shape_error(
                        e.span,
                        format!("arithmetic on {} and {}", sa.describe(), sb.describe()),
                        "vectors in arithmetic must have the same length",
                    )),
                }
            }
            EKind::Vector(items) => {
                if items.is_empty() {
                    return Err(self.shape_error(
                        e.span,
                        "an empty vector".into(),
                        "write e.g. `[1.0, 2.0]`",
                    ));
                }
                for item in items {
                    if self.check(item)? != Shape::Scalar {
                        return Err(self.shape_error(
                            item.span,
                            "a vector literal's items must be scalars".into(),
                            "vectors do not nest",
                        ));
                    }
                }
                Ok(Shape::Vector(items.len()))
            }
            EKind::Index(v, i, ispan) => match self.check(v)? {
                Shape::Vector(n) if *i < n => Ok(Shape::Scalar),
                Shape::Vector(n) => Err(self.rep.error(
                    ErrorKind::Shape,
                    *ispan,
                    format!("index {i} is out of range for a {n}-vector"),
                    "out of range",
                    Some(format!("indices run from 0 to {}", n - 1)),
                )),
                Shape::Scalar => Err(self.shape_error(
                    v.span,
                    "indexing a scalar".into(),
                    "only vectors can be indexed",
                )),
            },
            EKind::Call(name, name_span, args) => self.call(e, name, *name_span, args),
        }
    }

    fn call(
        &self,
        e: &Expr,
        name: &str,
        name_span: Span,
        args: &[Expr],
    ) -> Result<Shape, SpecError> {
        if let Some(f) = self.schema.function(name) {
            self.arity(name, name_span, args, 1, 1, "one string argument")?;
            let arg = &args[0];
            let EKind::Str(s) = &arg.kind else {
                return Err(self.shape_error(
                    arg.span,
                    format!("`{name}` takes a string"),
                    &format!(
                        "write e.g. `{name}(\"{}\")`",
                        f.choices.first().map_or("a", |s| s)
                    ),
                ));
            };
            if !f.choices.contains(s) {
                let listed = f
                    .choices
                    .iter()
                    .map(|c| format!("`{c}`"))
                    .collect::<Vec<_>>()
                    .join(", ");
                return Err(self.rep.error(
                    ErrorKind::UnknownRegion,
                    arg.span,
                    format!("`{s}` is not one of {}", f.choices_from),
                    "not on the map",
                    Some(if f.choices.is_empty() {
                        format!("{} has none; add letters to the map", f.choices_from)
                    } else {
                        format!("{} are {listed}", f.choices_from)
                    }),
                ));
            }
            return Ok(Shape::Scalar);
        }
        if !BUILTINS.contains(&name) {
            return Err(self.unknown_function(name, name_span));
        }
        let shapes: Vec<Shape> = args
            .iter()
            .map(|a| self.check(a))
            .collect::<Result<_, _>>()?;
        let all_scalar = shapes.iter().all(|s| *s == Shape::Scalar);
        match name {
            "min" | "max" => {
                self.arity(
                    name,
                    name_span,
                    args,
                    1,
                    usize::MAX,
                    "at least one argument",
                )?;
                if shapes.len() == 1 || all_scalar {
                    Ok(Shape::Scalar)
                } else {
                    Err(self.shape_error(
                        e.span,
                        format!("`{name}` of several arguments takes scalars"),
                        &format!("`{name}(v)` of one vector gives its smallest/largest entry"),
                    ))
                }
            }
            "abs" | "sqrt" => {
                self.arity(name, name_span, args, 1, 1, "one argument")?;
                Ok(shapes[0])
            }
            "sparse" => {
                self.arity(name, name_span, args, 1, 1, "one argument")?;
                self.scalar_args(name, args, &shapes)?;
                Ok(Shape::Scalar)
            }
            "clip" => {
                self.arity(
                    name,
                    name_span,
                    args,
                    3,
                    3,
                    "three arguments: value, low, high",
                )?;
                self.scalar_args(name, args, &shapes)?;
                Ok(Shape::Scalar)
            }
            "norm" => {
                self.arity(name, name_span, args, 1, 1, "one vector")?;
                Ok(Shape::Scalar)
            }
            "dist" => {
                self.arity(name, name_span, args, 2, 2, "two vectors")?;
                if shapes[0] != shapes[1] {
                    return Err(self.shape_error(
                        e.span,
                        format!(
                            "`dist` of {} and {}",
                            shapes[0].describe(),
                            shapes[1].describe()
                        ),
                        "both arguments need the same shape, e.g. `dist(cell, [2, 3])`",
                    ));
                }
                Ok(Shape::Scalar)
            }
            _ => Err(self.unknown_function(name, name_span)),
        }
    }

    fn unknown_function(&self, name: &str, name_span: Span) -> SpecError {
        let env_fns = self.schema.functions.iter().map(|f| f.name.as_str());
        let all: Vec<&str> = BUILTINS.iter().copied().chain(env_fns).collect();
        let suggestion = did_you_mean(name, all.iter().copied())
            .map(|s| format!("did you mean `{s}`? "))
            .unwrap_or_default();
        self.rep.error(
            ErrorKind::UnknownFunction,
            name_span,
            format!("unknown function `{name}`"),
            "no such function",
            Some(format!(
                "{suggestion}functions here: {}",
                all.iter()
                    .map(|f| format!("`{f}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
        )
    }

    fn arity(
        &self,
        name: &str,
        span: Span,
        args: &[Expr],
        min: usize,
        max: usize,
        want: &str,
    ) -> Result<(), SpecError> {
        if args.len() < min || args.len() > max {
            return Err(self.rep.error(
                ErrorKind::Arity,
                span,
                format!("`{name}` takes {want}, given {}", args.len()),
                "wrong number of arguments",
                None,
            ));
        }
        Ok(())
    }

    fn scalar_args(&self, name: &str, args: &[Expr], shapes: &[Shape]) -> Result<(), SpecError> {
        for (a, s) in args.iter().zip(shapes) {
            if *s != Shape::Scalar {
                return Err(self.shape_error(
                    a.span,
                    format!("`{name}` takes scalars, this is {}", s.describe()),
                    "reduce it with `norm`, `dist` or an index",
                ));
            }
        }
        Ok(())
    }

    fn shape_error(&self, span: Span, msg: String, help: &str) -> SpecError {
        self.rep.error(
            ErrorKind::Shape,
            span,
            msg,
            "wrong shape",
            Some(help.to_string()),
        )
    }

    fn unknown_signal(&self, name: &str, span: Span) -> SpecError {
        let names = self.schema.signals.iter().map(|s| s.name.as_str());
        let suggestion = did_you_mean(name, names)
            .map(|s| format!("did you mean `{s}`? "))
            .unwrap_or_default();
        let fn_hint = if self.schema.function(name).is_some() || BUILTINS.contains(&name) {
            format!("`{name}` is a function; call it with arguments. ")
        } else {
            String::new()
        };
        let listed: Vec<String> = self
            .schema
            .signals
            .iter()
            .take(12)
            .map(|s| format!("`{}`", s.name))
            .collect();
        let more = if self.schema.signals.len() > 12 {
            ", ..."
        } else {
            ""
        };
        self.rep.error(
            ErrorKind::UnknownSignal,
            span,
            format!("unknown signal `{name}`"),
            "not a signal of this environment",
            Some(format!(
                "{fn_hint}{suggestion}signals: {}{more}",
                listed.join(", ")
            )),
        )
    }
}
