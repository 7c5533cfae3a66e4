//! Recursive-descent parser for `.tl` files: tokens to the syntax tree.
//! Formulas follow Spot's syntax (its `scantl.ll` and parser) and
//! precedence, lowest first: `-> <->` (right associative; also `=> -->
//! <=> <-->`), `xor ^`, `| || \/`, `& && /\`, `U R W M V` (right
//! associative), then the prefix operators `! ~ X F G [] <>` and the bounded
//! `X[n] F[n..m] G[n..m]`. As in Spot, an identifier that starts with `F`,
//! `G` or `X` and goes on with a letter or `_` is that operator applied to
//! the rest (`GFa` is `G F a`, `Xq` is `X q`), while one whose second
//! character is a digit is a name (`F1`, `X0`). `1` and `0` are `true` and
//! `false`; `"a b"` is the proposition `a b`. The sugar is expanded here:
//! `a W b = (a U b) | G a`, `a M b = b U (a & b)`, `V = R`, `a xor b =
//! (a & !b) | (!a & b)`, `X[n] f` = `n` nested `X`, `F[n..m] f` = `X^n (f |
//! X (f | …))` and `G[n..m] f` = `X^n (f & X (f & …))` over `m − n + 1`
//! positions.

use super::ast::*;
use super::diag::{ErrorKind, Reporter, Span, SpecError};
use super::lexer::{Tok, Token};

/// Deepest nesting of parentheses and prefix operators accepted; deeper
/// input is rejected instead of exhausting the stack.
pub const MAX_NESTING: usize = 512;

pub struct Parser<'a> {
    toks: &'a [Token],
    pos: usize,
    /// Operators the bounded sugar has written so far (see [`MAX_EXPANSION`]).
    expanded: usize,
    /// The rest of a glued identifier being read as operator + name (`Fa`:
    /// after `F`, the token `a`), standing in for the token at its index.
    rest: Option<(usize, Token)>,
    rep: &'a Reporter,
    depth: usize,
    /// Open brackets, innermost last, for "unbalanced" diagnostics.
    open: Vec<(Tok, Span)>,
}

type PResult<T> = Result<T, SpecError>;

const KEYWORDS: [&str; 3] = ["env", "ap", "spec"];

impl<'a> Parser<'a> {
    pub fn new(toks: &'a [Token], rep: &'a Reporter) -> Self {
        Parser {
            toks,
            pos: 0,
            expanded: 0,
            rest: None,
            rep,
            depth: 0,
            open: Vec::new(),
        }
    }

    fn current(&self) -> Option<&Token> {
        match &self.rest {
            Some((p, t)) if *p == self.pos => Some(t),
            _ => self.toks.get(self.pos),
        }
    }

    fn peek(&self) -> &Tok {
        self.current().map_or(&Tok::Eof, |t: &Token| &t.tok)
    }

    fn peek_at(&self, k: usize) -> &Tok {
        if k == 0 {
            return self.peek();
        }
        self.toks.get(self.pos + k).map_or(&Tok::Eof, |t| &t.tok)
    }

    fn span(&self) -> Span {
        self.current()
            .or(self.toks.last())
            .map_or(Span::default(), |t| t.span)
    }

    fn bump(&mut self) -> Token {
        let t = self.current().cloned().unwrap_or(Token {
            tok: Tok::Eof,
            span: self.span(),
        });
        if self.pos < self.toks.len() {
            self.pos += 1;
        }
        t
    }

    fn at_ident(&self, word: &str) -> bool {
        matches!(self.peek(), Tok::Ident(s) if s == word)
    }

    fn error(
        &self,
        kind: ErrorKind,
        span: Span,
        msg: String,
        label: &str,
        help: Option<String>,
    ) -> SpecError {
        self.rep.error(kind, span, msg, label, help)
    }

    fn unexpected(&self, expected: &str) -> SpecError {
        let found = self.peek().clone();
        if let Some(e) = self.unbalanced_close(&found) {
            return e;
        }
        if found == Tok::Eof {
            if let Some((tok, span)) = self.open.last() {
                return self.error(
                    ErrorKind::Unbalanced,
                    *span,
                    format!("unclosed {}", tok.describe()),
                    "opened here and never closed",
                    Some(format!(
                        "add the matching closing bracket; expected {expected}"
                    )),
                );
            }
        }
        self.error(
            ErrorKind::Syntax,
            self.span(),
            format!("expected {expected}, found {}", found.describe()),
            "unexpected here",
            None,
        )
    }

    /// A closing bracket that matches nothing open.
    fn unbalanced_close(&self, found: &Tok) -> Option<SpecError> {
        let closer = matches!(found, Tok::RParen | Tok::RBrack | Tok::RBrace);
        if !closer {
            return None;
        }
        let matching = match self.open.last() {
            Some((Tok::LParen, _)) => Tok::RParen,
            Some((Tok::LBrack, _)) => Tok::RBrack,
            Some((Tok::LBrace, _)) => Tok::RBrace,
            _ => {
                return Some(self.error(
                    ErrorKind::Unbalanced,
                    self.span(),
                    format!("unbalanced {}", found.describe()),
                    "nothing is open here",
                    Some("remove it, or add the opening bracket it closes".into()),
                ))
            }
        };
        if *found != matching {
            let (open_tok, open_span) = self.open.last().cloned()?;
            return Some(self.error(
                ErrorKind::Unbalanced,
                self.span(),
                format!(
                    "{} does not match the {} opened at offset {}",
                    found.describe(),
                    open_tok.describe(),
                    open_span.start
                ),
                "mismatched bracket",
                Some(format!("close with {} first", matching.describe())),
            ));
        }
        None
    }

    fn expect(&mut self, tok: Tok, what: &str) -> PResult<Span> {
        if *self.peek() == tok {
            Ok(self.bump().span)
        } else {
            Err(self.unexpected(what))
        }
    }

    fn open(&mut self, tok: Tok) -> PResult<Span> {
        let span = self.bump().span;
        self.enter(span)?;
        self.open.push((tok, span));
        Ok(span)
    }

    fn close(&mut self, tok: Tok, what: &str) -> PResult<Span> {
        let span = self.expect(tok, what)?;
        self.open.pop();
        self.depth -= 1;
        Ok(span)
    }

    fn enter(&mut self, span: Span) -> PResult<()> {
        self.depth += 1;
        if self.depth > MAX_NESTING {
            return Err(self.error(
                ErrorKind::NestingTooDeep,
                span,
                format!("nesting deeper than {MAX_NESTING} levels"),
                "too deep",
                Some("split the task into fewer nested operators".into()),
            ));
        }
        Ok(())
    }

    fn ident(&mut self, what: &str) -> PResult<(String, Span)> {
        match self.peek().clone() {
            Tok::Ident(s) => {
                let span = self.bump().span;
                Ok((s, span))
            }
            _ => Err(self.unexpected(what)),
        }
    }

    // ---- items ----

    pub fn file(&mut self) -> PResult<File> {
        let mut file = File {
            env: None,
            aps: Vec::new(),
            spec: None,
        };
        loop {
            let span = self.span();
            match self.peek().clone() {
                Tok::Eof => break,
                Tok::Ident(w) if w == "env" => {
                    let env = self.env_block()?;
                    if let Some(first) = &file.env {
                        return Err(self.error(
                            ErrorKind::SecondEnv,
                            env.span,
                            "a second `env` block".into(),
                            "second environment",
                            Some(format!(
                                "a file describes one task in one environment; the first `env {}` is at offset {}",
                                first.name, first.span.start
                            )),
                        ));
                    }
                    file.env = Some(env);
                }
                Tok::Ident(w) if w == "ap" => {
                    self.bump();
                    let (name, name_span) = self.ident("a proposition name after `ap`")?;
                    self.expect(Tok::Assign, "`=` after the proposition name")?;
                    let expr = self.expr()?;
                    file.aps.push(ApDef {
                        name,
                        name_span,
                        expr,
                    });
                }
                Tok::Ident(w) if w == "spec" => {
                    self.bump();
                    let f = self.formula()?;
                    let whole = span.to(f.span);
                    if file.spec.is_some() {
                        return Err(self.error(
                            ErrorKind::SecondSpec,
                            whole,
                            "a second `spec`".into(),
                            "second spec",
                            Some(
                                "a file holds exactly one `spec`; join the tasks with `&` or `|`"
                                    .into(),
                            ),
                        ));
                    }
                    file.spec = Some((f, whole));
                    if !matches!(self.peek(), Tok::Eof) && !self.at_item() {
                        return Err(self.unexpected("an operator or the end of the formula"));
                    }
                }
                _ => {
                    if let Some(e) = self.unbalanced_close(&self.peek().clone()) {
                        return Err(e);
                    }
                    return Err(self.unexpected("`env`, `ap` or `spec`"));
                }
            }
        }
        Ok(file)
    }

    fn at_item(&self) -> bool {
        KEYWORDS.iter().any(|k| self.at_ident(k))
    }

    fn env_block(&mut self) -> PResult<EnvBlock> {
        let start = self.bump().span;
        let (name, name_span) = self.ident("an environment name after `env`")?;
        if *self.peek() != Tok::LBrace {
            return Err(self.unexpected("`{` to open the environment's parameters"));
        }
        self.open(Tok::LBrace)?;
        let mut params = Vec::new();
        while *self.peek() != Tok::RBrace {
            if *self.peek() == Tok::Eof {
                return Err(self.unexpected("`}`"));
            }
            let (key, key_span) = self.ident("a parameter name (`key = value`)")?;
            self.expect(Tok::Assign, "`=` after the parameter name")?;
            let (value, value_span) = self.value()?;
            params.push(Param {
                key,
                key_span,
                value,
                value_span,
            });
            if *self.peek() == Tok::Comma {
                self.bump();
            }
        }
        let end = self.close(Tok::RBrace, "`}`")?;
        Ok(EnvBlock {
            name,
            name_span,
            span: start.to(end),
            params,
        })
    }

    fn value(&mut self) -> PResult<(Value, Span)> {
        let start = self.span();
        match self.peek().clone() {
            Tok::Num(n) => {
                self.bump();
                Ok((Value::Num(n), start))
            }
            Tok::Minus => {
                self.bump();
                match self.peek().clone() {
                    Tok::Num(n) => {
                        let end = self.bump().span;
                        Ok((Value::Num(-n), start.to(end)))
                    }
                    _ => Err(self.unexpected("a number after `-`")),
                }
            }
            Tok::Str(s) => {
                self.bump();
                Ok((Value::Str(s), start))
            }
            Tok::Ident(w) => {
                self.bump();
                Ok((Value::Word(w), start))
            }
            Tok::LBrack => {
                self.open(Tok::LBrack)?;
                let mut items = Vec::new();
                while *self.peek() != Tok::RBrack {
                    items.push(self.value()?);
                    if *self.peek() == Tok::Comma {
                        self.bump();
                    } else {
                        break;
                    }
                }
                let end = self.close(Tok::RBrack, "`,` or `]`")?;
                Ok((Value::List(items), start.to(end)))
            }
            _ => Err(self.unexpected("a value (number, string, name or list)")),
        }
    }

    // ---- expressions ----

    pub fn expr(&mut self) -> PResult<Expr> {
        let mut lhs = self.term()?;
        loop {
            let op = match self.peek() {
                Tok::Plus => ArithOp::Add,
                Tok::Minus => ArithOp::Sub,
                _ => return Ok(lhs),
            };
            self.bump();
            let rhs = self.term()?;
            let span = lhs.span.to(rhs.span);
            lhs = Expr {
                kind: EKind::Bin(op, Box::new(lhs), Box::new(rhs)),
                span,
            };
        }
    }

    fn term(&mut self) -> PResult<Expr> {
        let mut lhs = self.unary_expr()?;
        loop {
            let op = match self.peek() {
                Tok::Star => ArithOp::Mul,
                Tok::Slash => ArithOp::Div,
                _ => return Ok(lhs),
            };
            self.bump();
            let rhs = self.unary_expr()?;
            let span = lhs.span.to(rhs.span);
            lhs = Expr {
                kind: EKind::Bin(op, Box::new(lhs), Box::new(rhs)),
                span,
            };
        }
    }

    fn unary_expr(&mut self) -> PResult<Expr> {
        if *self.peek() == Tok::Minus {
            let start = self.bump().span;
            self.enter(start)?;
            let inner = self.unary_expr()?;
            self.depth -= 1;
            let span = start.to(inner.span);
            return Ok(Expr {
                kind: EKind::Neg(Box::new(inner)),
                span,
            });
        }
        let mut e = self.primary_expr()?;
        while *self.peek() == Tok::LBrack {
            self.open(Tok::LBrack)?;
            let idx_span = self.span();
            let idx = match self.peek().clone() {
                Tok::Num(n) if n >= 0.0 && n.fract() == 0.0 && n < 1e9 => {
                    self.bump();
                    n as usize
                }
                _ => {
                    return Err(self.error(
                        ErrorKind::Syntax,
                        idx_span,
                        "an index must be a whole number".into(),
                        "not an index",
                        Some("write e.g. `agent0.pos[1]`".into()),
                    ))
                }
            };
            let end = self.close(Tok::RBrack, "`]` after the index")?;
            let span = e.span.to(end);
            e = Expr {
                kind: EKind::Index(Box::new(e), idx, idx_span),
                span,
            };
        }
        Ok(e)
    }

    fn primary_expr(&mut self) -> PResult<Expr> {
        let start = self.span();
        match self.peek().clone() {
            Tok::Num(n) => {
                self.bump();
                Ok(Expr {
                    kind: EKind::Num(n),
                    span: start,
                })
            }
            Tok::Str(s) => {
                self.bump();
                Ok(Expr {
                    kind: EKind::Str(s),
                    span: start,
                })
            }
            Tok::LParen => {
                self.open(Tok::LParen)?;
                let inner = self.expr()?;
                let end = self.close(Tok::RParen, "`)`")?;
                Ok(Expr {
                    kind: inner.kind,
                    span: start.to(end),
                })
            }
            Tok::LBrack => {
                self.open(Tok::LBrack)?;
                let mut items = Vec::new();
                while *self.peek() != Tok::RBrack {
                    items.push(self.expr()?);
                    if *self.peek() == Tok::Comma {
                        self.bump();
                    } else {
                        break;
                    }
                }
                let end = self.close(Tok::RBrack, "`,` or `]`")?;
                Ok(Expr {
                    kind: EKind::Vector(items),
                    span: start.to(end),
                })
            }
            Tok::Ident(first) => {
                if KEYWORDS.contains(&first.as_str()) {
                    return Err(self.unexpected("an expression"));
                }
                self.bump();
                let mut name = first;
                let mut span = start;
                while *self.peek() == Tok::Dot {
                    self.bump();
                    let (part, ps) = self.ident("a name after `.`")?;
                    name.push('.');
                    name.push_str(&part);
                    span = span.to(ps);
                }
                if *self.peek() == Tok::LParen {
                    self.open(Tok::LParen)?;
                    let mut args = Vec::new();
                    while *self.peek() != Tok::RParen {
                        args.push(self.expr()?);
                        if *self.peek() == Tok::Comma {
                            self.bump();
                        } else {
                            break;
                        }
                    }
                    let end = self.close(Tok::RParen, "`,` or `)`")?;
                    return Ok(Expr {
                        kind: EKind::Call(name, span, args),
                        span: start.to(end),
                    });
                }
                Ok(Expr {
                    kind: EKind::Signal(name),
                    span,
                })
            }
            _ => Err(self.unexpected("an expression")),
        }
    }

    // ---- formulas ----

    pub fn formula(&mut self) -> PResult<Formula> {
        let lhs = self.xor_formula()?;
        let op = match self.peek() {
            Tok::Implies => BinOp::Implies,
            Tok::Iff => BinOp::Iff,
            _ => return Ok(lhs),
        };
        let op_span = self.bump().span;
        self.enter(op_span)?;
        let rhs = self.formula()?;
        self.depth -= 1;
        Ok(join(op, lhs, rhs))
    }

    fn xor_formula(&mut self) -> PResult<Formula> {
        let mut lhs = self.or_formula()?;
        while *self.peek() == Tok::Xor || self.at_ident("xor") {
            let op_span = self.bump().span;
            let rhs = self.or_formula()?;
            self.charge(&lhs, 1, op_span)?;
            self.charge(&rhs, 1, op_span)?;
            // a xor b = (a & !b) | (!a & b)
            let not = |f: &Formula| {
                let mut n = Formula::unary(UnOp::Not, f.clone());
                n.span = f.span;
                n
            };
            let left = join(BinOp::And, lhs.clone(), not(&rhs));
            let right = join(BinOp::And, not(&lhs), rhs);
            lhs = join(BinOp::Or, left, right);
        }
        Ok(lhs)
    }

    fn or_formula(&mut self) -> PResult<Formula> {
        let mut lhs = self.and_formula()?;
        while *self.peek() == Tok::Or {
            self.bump();
            let rhs = self.and_formula()?;
            lhs = join(BinOp::Or, lhs, rhs);
        }
        Ok(lhs)
    }

    fn and_formula(&mut self) -> PResult<Formula> {
        let mut lhs = self.until_formula()?;
        while *self.peek() == Tok::And {
            self.bump();
            let rhs = self.until_formula()?;
            lhs = join(BinOp::And, lhs, rhs);
        }
        Ok(lhs)
    }

    fn until_formula(&mut self) -> PResult<Formula> {
        let lhs = self.prefix_formula()?;
        let op = match self.peek() {
            Tok::Ident(s) if ["U", "R", "W", "M", "V"].contains(&s.as_str()) => s.clone(),
            _ => return Ok(lhs),
        };
        let op_span = self.bump().span;
        self.enter(op_span)?;
        let rhs = self.until_formula()?;
        self.depth -= 1;
        Ok(match op.as_str() {
            "U" => join(BinOp::Until, lhs, rhs),
            // a W b = (a U b) | G a
            "W" => {
                let span = lhs.span.to(rhs.span);
                self.charge(&lhs, 1, op_span)?;
                let mut always = Formula::unary(UnOp::Always, lhs.clone());
                always.span = lhs.span;
                let mut f = join(BinOp::Or, join(BinOp::Until, lhs, rhs), always);
                f.span = span;
                f
            }
            // a M b = b U (a & b)
            "M" => {
                let span = lhs.span.to(rhs.span);
                self.charge(&rhs, 1, op_span)?;
                let both = join(BinOp::And, lhs, rhs.clone());
                let mut f = join(BinOp::Until, rhs, both);
                f.span = span;
                f
            }
            _ => join(BinOp::Release, lhs, rhs),
        })
    }

    /// Counts `copies` copies of `f` that the sugar is about to write
    /// against [`MAX_EXPANSION`].
    fn charge(&mut self, f: &Formula, copies: usize, span: Span) -> PResult<()> {
        self.expanded = self.expanded.saturating_add(size(f).saturating_mul(copies));
        if self.expanded > MAX_EXPANSION {
            return Err(self.error(
                ErrorKind::TooLarge,
                span,
                format!("the formula's sugar (`W M xor` and bounded operators, which copy their operands) expands to more than {MAX_EXPANSION} operators"),
                "expands too far",
                Some("use smaller bounds, or write the nested `W`/`xor` out".into()),
            ));
        }
        Ok(())
    }

    /// `X`, `F` or `G` glued to a name (`Fa`, `GFa`): the operator, and the
    /// rest of the token standing in for it. Spot's rule: a second
    /// character that is a digit makes the whole token a name.
    fn split_glued(&mut self) -> Option<UnOp> {
        let t = self.current()?.clone();
        let Tok::Ident(s) = &t.tok else {
            return None;
        };
        let mut chars = s.chars();
        let op = match chars.next()? {
            'X' => UnOp::Next,
            'F' => UnOp::Eventually,
            'G' => UnOp::Always,
            _ => return None,
        };
        let second = chars.next()?;
        if second.is_ascii_digit() {
            return None;
        }
        let rest = Token {
            tok: Tok::Ident(s[1..].to_string()),
            span: Span::new(t.span.start + 1, t.span.end),
        };
        self.rest = Some((self.pos, rest));
        Some(op)
    }

    /// `[n]` after `X`, `[n..m]` after `F` or `G`.
    fn bounds(&mut self, op: UnOp) -> PResult<Option<(u32, u32)>> {
        if *self.peek() != Tok::LBrack || *self.peek_at(1) == Tok::RBrack {
            return Ok(None);
        }
        let open = self.span();
        self.bump();
        let number = |p: &mut Self, what: &str| -> PResult<u32> {
            let span = p.span();
            match p.peek().clone() {
                Tok::Num(n) if n >= 0.0 && n.fract() == 0.0 && n <= f64::from(MAX_BOUND) => {
                    p.bump();
                    Ok(n as u32)
                }
                _ => Err(p.error(
                    ErrorKind::Syntax,
                    span,
                    format!("expected {what}, a whole number from 0 to {MAX_BOUND}"),
                    "not a bound",
                    Some("write e.g. `X[3] a`, `F[2..5] a` or `G[0..4] a`".into()),
                )),
            }
        };
        let n = number(self, "a bound")?;
        let m = if op == UnOp::Next {
            n
        } else {
            match self.peek() {
                Tok::Dot if *self.peek_at(1) == Tok::Dot => {
                    self.bump();
                    self.bump();
                }
                _ => {
                    return Err(self.error(
                        ErrorKind::Syntax,
                        self.span(),
                        "expected `..` between the bounds".into(),
                        "expected `..`",
                        Some("write e.g. `F[2..5] a`".into()),
                    ))
                }
            }
            number(self, "an upper bound")?
        };
        let close = self.span();
        if *self.peek() != Tok::RBrack {
            return Err(self.unexpected("`]` after the bounds"));
        }
        self.bump();
        if m < n {
            return Err(self.error(
                ErrorKind::Syntax,
                open.to(close),
                format!("the upper bound {m} is below the lower bound {n}"),
                "empty range",
                Some(format!("write `[{m}..{n}]`")),
            ));
        }
        Ok(Some((n, m)))
    }

    fn prefix_formula(&mut self) -> PResult<Formula> {
        let start = self.span();
        let op = match self.peek() {
            Tok::Not => Some(UnOp::Not),
            Tok::Diamond => Some(UnOp::Eventually),
            Tok::LBrack if *self.peek_at(1) == Tok::RBrack => {
                self.bump();
                Some(UnOp::Always)
            }
            Tok::Ident(s) if s == "X" => Some(UnOp::Next),
            Tok::Ident(s) if s == "F" => Some(UnOp::Eventually),
            Tok::Ident(s) if s == "G" => Some(UnOp::Always),
            Tok::Ident(_) => {
                if let Some(op) = self.split_glued() {
                    // The operator letter is consumed; the rest stands in
                    // for the token.
                    self.enter(start)?;
                    let inner = self.prefix_formula()?;
                    self.depth -= 1;
                    let mut f = Formula::unary(op, inner);
                    f.span = start;
                    return Ok(f);
                }
                None
            }
            _ => None,
        };
        let Some(op) = op else {
            return self.atom_formula();
        };
        self.bump();
        let bounds = match op {
            UnOp::Next | UnOp::Eventually | UnOp::Always => self.bounds(op)?,
            UnOp::Not => None,
        };
        // A bounded operator nests `n + 2 (m − n)` levels once expanded:
        // they count towards the nesting limit like written ones.
        let levels = bounds.map_or(1, |(n, m)| (n + 2 * (m - n)).max(1) as usize);
        for _ in 0..levels {
            self.enter(start)?;
        }
        let inner = self.prefix_formula()?;
        self.depth -= levels;
        let span = start.to(inner.span);
        let mut f = match bounds {
            Some((n, m)) => {
                // Each of the m − n + 1 positions copies the operand.
                self.charge(&inner, (m - n + 1) as usize, span)?;
                bounded(op, n, m, inner)
            }
            None => Formula::unary(op, inner),
        };
        f.span = span;
        Ok(f)
    }

    fn atom_formula(&mut self) -> PResult<Formula> {
        let start = self.span();
        match self.peek().clone() {
            Tok::LParen => {
                self.open(Tok::LParen)?;
                let inner = self.formula()?;
                let end = self.close(Tok::RParen, "`)`")?;
                Ok(Formula {
                    kind: inner.kind,
                    span: start.to(end),
                })
            }
            Tok::Ident(s) if ["U", "R", "W", "M", "V", "xor"].contains(&s.as_str()) => Err(self
                .error(
                    ErrorKind::Syntax,
                    start,
                    format!("`{s}` needs a formula on its left"),
                    "binary operator with nothing on its left",
                    Some(format!("write `a {s} b`")),
                )),
            Tok::Ident(s) if KEYWORDS.contains(&s.as_str()) => Err(self.unexpected("a formula")),
            Tok::Ident(s) => {
                self.bump();
                let kind = match s.as_str() {
                    "true" => FKind::True,
                    "false" => FKind::False,
                    _ => FKind::Ap(s),
                };
                Ok(Formula { kind, span: start })
            }
            // Spot's constants and quoted propositions.
            Tok::Num(n) if n == 1.0 || n == 0.0 => {
                self.bump();
                let kind = if n == 1.0 { FKind::True } else { FKind::False };
                Ok(Formula { kind, span: start })
            }
            Tok::Str(s) => {
                self.bump();
                Ok(Formula {
                    kind: FKind::Ap(s),
                    span: start,
                })
            }
            _ => Err(self.unexpected("a formula")),
        }
    }

    pub fn at_end(&self) -> bool {
        *self.peek() == Tok::Eof
    }

    pub fn expect_end(&mut self, what: &str) -> PResult<()> {
        if self.at_end() {
            Ok(())
        } else {
            Err(self.unexpected(what))
        }
    }
}

/// The largest bound of `X[n]`, `F[n..m]`, `G[n..m]`: each position of
/// the range is a copy of the operand.
pub const MAX_BOUND: u32 = 64;

/// The most operators the bounded sugar may write for one file: nested
/// ranges multiply (`F[0..64] F[0..64] a` is 4 225 copies of `a`), so an
/// untrusted spec cannot make the parser build an enormous tree.
pub const MAX_EXPANSION: usize = 100_000;

/// Operators in `f`, counted without recursion.
fn size(f: &Formula) -> usize {
    let mut stack = vec![f];
    let mut n = 0;
    while let Some(g) = stack.pop() {
        n += 1;
        stack.extend(g.children().into_iter().flatten());
    }
    n
}

/// `X[n] f`, `F[n..m] f`, `G[n..m] f` in plain operators.
fn bounded(op: UnOp, n: u32, m: u32, inner: Formula) -> Formula {
    let span = inner.span;
    let next = |f: Formula| {
        let mut x = Formula::unary(UnOp::Next, f);
        x.span = span;
        x
    };
    // Positions n..m from here: the last is `f`, each earlier one `f op X(...)`.
    let mut f = inner.clone();
    let join_op = if op == UnOp::Always {
        BinOp::And
    } else {
        BinOp::Or
    };
    if op != UnOp::Next {
        for _ in n..m {
            f = join(join_op, inner.clone(), next(f));
        }
    }
    for _ in 0..n {
        f = next(f);
    }
    f
}

fn join(op: BinOp, lhs: Formula, rhs: Formula) -> Formula {
    let span = lhs.span.to(rhs.span);
    let mut f = Formula::binary(op, lhs, rhs);
    f.span = span;
    f
}
