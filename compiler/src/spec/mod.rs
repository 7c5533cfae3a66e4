//! The `.tl` spec language: lexing, parsing, checking, printing and
//! diagnostics. Text in, a checked [`Spec`] out.

pub mod ast;
mod check;
pub mod diag;
pub mod env;
pub mod eval;
mod lexer;
mod parser;
mod print;

pub use ast::{FKind, Formula};
pub use diag::{ErrorKind, Source, Span, SpecError};
pub use env::{Cell, Env, EnvKind, GridMap, Shape};
pub use parser::MAX_NESTING;
pub use print::print_formula;

use diag::Reporter;

/// A proposition definition: `ap NAME = EXPR`.
#[derive(Clone, Debug)]
pub struct ApDef {
    pub name: String,
    pub span: Span,
    pub expr: ast::Expr,
}

/// A checked spec: the environment, its propositions and the formula.
#[derive(Clone, Debug)]
pub struct Spec {
    pub source: Source,
    pub env: Env,
    pub aps: Vec<ApDef>,
    pub formula: Formula,
}

impl Spec {
    /// The declared proposition names, in order of definition.
    pub fn ap_names(&self) -> Vec<&str> {
        self.aps.iter().map(|a| a.name.as_str()).collect()
    }

    /// Builds an error pointing into this spec's source.
    pub fn error(
        &self,
        kind: ErrorKind,
        span: Span,
        message: impl Into<String>,
        label: impl Into<String>,
        help: Option<String>,
    ) -> SpecError {
        Reporter::new(self.source.clone()).error(kind, span, message, label, help)
    }
}

/// Parses and checks a whole `.tl` file.
pub fn parse_spec(source: &Source) -> Result<Spec, SpecError> {
    let rep = Reporter::new(source.clone());
    let toks = lexer::lex(&source.text, &rep)?;
    let file = parser::Parser::new(&toks, &rep).file()?;
    check::check(file, &rep)
}

/// Parses a lone formula over the given proposition names (used by tests
/// and tools that build formulas without a file).
pub fn parse_formula(text: &str, aps: &[&str]) -> Result<Formula, SpecError> {
    let source = Source::new("<formula>", text);
    let rep = Reporter::new(source);
    let toks = lexer::lex(text, &rep)?;
    let mut p = parser::Parser::new(&toks, &rep);
    let f = p.formula()?;
    p.expect_end("an operator or the end of the formula")?;
    check::check_formula_names(&f, aps, &rep)?;
    Ok(f)
}
