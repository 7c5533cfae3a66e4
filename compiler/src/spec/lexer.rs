//! Lexer for `.tl` files: text to tokens with byte spans. Comments (`#`,
//! `//`) are skipped except inside strings; `"""` strings lose their common
//! indentation.

use super::diag::{ErrorKind, Reporter, Span, SpecError};

#[derive(Clone, Debug, PartialEq)]
pub enum Tok {
    Ident(String),
    Num(f64),
    Str(String),
    LParen,
    RParen,
    LBrace,
    RBrace,
    LBrack,
    RBrack,
    Comma,
    Dot,
    Assign,
    Plus,
    Minus,
    Star,
    Slash,
    Not,
    And,
    Or,
    Implies,
    Iff,
    Xor,
    Diamond,
    Eof,
}

impl Tok {
    /// How the token is written, for error messages.
    pub fn describe(&self) -> String {
        match self {
            Tok::Ident(s) => format!("`{s}`"),
            Tok::Num(n) => format!("number `{n}`"),
            Tok::Str(_) => "a string".to_string(),
            Tok::LParen => "`(`".into(),
            Tok::RParen => "`)`".into(),
            Tok::LBrace => "`{`".into(),
            Tok::RBrace => "`}`".into(),
            Tok::LBrack => "`[`".into(),
            Tok::RBrack => "`]`".into(),
            Tok::Comma => "`,`".into(),
            Tok::Dot => "`.`".into(),
            Tok::Assign => "`=`".into(),
            Tok::Plus => "`+`".into(),
            Tok::Minus => "`-`".into(),
            Tok::Star => "`*`".into(),
            Tok::Slash => "`/`".into(),
            Tok::Not => "`!`".into(),
            Tok::And => "`&`".into(),
            Tok::Or => "`|`".into(),
            Tok::Implies => "`->`".into(),
            Tok::Iff => "`<->`".into(),
            Tok::Xor => "`^`".into(),
            Tok::Diamond => "`<>`".into(),
            Tok::Eof => "the end of the file".into(),
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Token {
    pub tok: Tok,
    pub span: Span,
}

/// Splits `text` into tokens; the last token is always [`Tok::Eof`].
pub fn lex(text: &str, rep: &Reporter) -> Result<Vec<Token>, SpecError> {
    let bytes = text.as_bytes();
    let mut toks = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i];
        let start = i;
        let single = |t: Tok| Some((t, 1));
        let two = |next: u8| bytes.get(i + 1) == Some(&next);
        let simple = match c {
            b' ' | b'\t' | b'\r' | b'\n' => {
                i += 1;
                continue;
            }
            b'#' => {
                i = skip_line(bytes, i);
                continue;
            }
            b'/' if two(b'/') => {
                i = skip_line(bytes, i);
                continue;
            }
            b'(' => single(Tok::LParen),
            b')' => single(Tok::RParen),
            b'{' => single(Tok::LBrace),
            b'}' => single(Tok::RBrace),
            b'[' => single(Tok::LBrack),
            b']' => single(Tok::RBrack),
            b',' => single(Tok::Comma),
            b'.' => single(Tok::Dot),
            // Spot's spellings: `=>` `<=>` `-->` `<-->` `/\` `\/` `^`.
            b'=' if two(b'>') => Some((Tok::Implies, 2)),
            b'=' => single(Tok::Assign),
            b'/' if two(b'\\') => Some((Tok::And, 2)),
            b'\\' if two(b'/') => Some((Tok::Or, 2)),
            b'^' => single(Tok::Xor),
            b'+' => single(Tok::Plus),
            b'*' => single(Tok::Star),
            b'/' => single(Tok::Slash),
            b'!' | b'~' => single(Tok::Not),
            b'&' => Some((Tok::And, if two(b'&') { 2 } else { 1 })),
            b'|' => Some((Tok::Or, if two(b'|') { 2 } else { 1 })),
            b'-' if text[i..].starts_with("-->") => Some((Tok::Implies, 3)),
            b'-' if two(b'>') => Some((Tok::Implies, 2)),
            b'-' => single(Tok::Minus),
            b'<' if text[i..].starts_with("<-->") => Some((Tok::Iff, 4)),
            b'<' if text[i..].starts_with("<->") || text[i..].starts_with("<=>") => {
                Some((Tok::Iff, 3))
            }
            b'<' if two(b'>') => Some((Tok::Diamond, 2)),
            _ => None,
        };
        if let Some((tok, len)) = simple {
            i += len;
            toks.push(Token {
                tok,
                span: Span::new(start, i),
            });
            continue;
        }
        if c.is_ascii_alphabetic() || c == b'_' {
            while i < bytes.len() && (bytes[i].is_ascii_alphanumeric() || bytes[i] == b'_') {
                i += 1;
            }
            toks.push(Token {
                tok: Tok::Ident(text[start..i].to_string()),
                span: Span::new(start, i),
            });
        } else if c.is_ascii_digit() {
            i = lex_number(bytes, i);
            let span = Span::new(start, i);
            let value: f64 = text[start..i].parse().map_err(|_| {
                rep.error(
                    ErrorKind::Syntax,
                    span,
                    "malformed number",
                    "not a number",
                    Some("write numbers like `2`, `2.0`, `-0.5` or `1e-3`".into()),
                )
            })?;
            toks.push(Token {
                tok: Tok::Num(value),
                span,
            });
        } else if c == b'"' {
            let (s, end) = lex_string(text, i, rep)?;
            i = end;
            toks.push(Token {
                tok: Tok::Str(s),
                span: Span::new(start, i),
            });
        } else {
            let ch = text[i..].chars().next().unwrap_or('?');
            let span = Span::new(i, i + ch.len_utf8());
            return Err(rep.error(
                ErrorKind::UnknownCharacter,
                span,
                format!("unknown character `{}`", ch.escape_default()),
                "not part of the spec language",
                Some(unknown_char_help(ch)),
            ));
        }
    }
    toks.push(Token {
        tok: Tok::Eof,
        span: Span::new(text.len(), text.len()),
    });
    Ok(toks)
}

fn unknown_char_help(ch: char) -> String {
    match ch {
        '<' | '>' => "comparisons are written as expressions that are >= 0 when the \
                      proposition holds, e.g. `ap near = 0.5 - dist(cell, [2, 3])`"
            .into(),
        '\'' => "strings use double quotes: \"a\"".into(),
        _ => "formulas use `! & | ^ -> <-> X F G U R W M ( )`; expressions use numbers, \
              names, `+ - * /`, `( )`, `[ ]` and function calls"
            .into(),
    }
}

fn skip_line(bytes: &[u8], mut i: usize) -> usize {
    while i < bytes.len() && bytes[i] != b'\n' {
        i += 1;
    }
    i
}

fn lex_number(bytes: &[u8], mut i: usize) -> usize {
    let digits = |mut j: usize| {
        while j < bytes.len() && bytes[j].is_ascii_digit() {
            j += 1;
        }
        j
    };
    i = digits(i);
    if i + 1 < bytes.len() && bytes[i] == b'.' && bytes[i + 1].is_ascii_digit() {
        i = digits(i + 1);
    }
    if i < bytes.len() && (bytes[i] == b'e' || bytes[i] == b'E') {
        let mut j = i + 1;
        if j < bytes.len() && (bytes[j] == b'+' || bytes[j] == b'-') {
            j += 1;
        }
        if j < bytes.len() && bytes[j].is_ascii_digit() {
            i = digits(j);
        }
    }
    i
}

/// Lexes a `"..."` or `"""..."""` string starting at `start`; returns the
/// value and the offset just past the closing quote.
fn lex_string(text: &str, start: usize, rep: &Reporter) -> Result<(String, usize), SpecError> {
    if text[start..].starts_with("\"\"\"") {
        let body_start = start + 3;
        return match text[body_start..].find("\"\"\"") {
            Some(len) => Ok((
                strip_indent(&text[body_start..body_start + len]),
                body_start + len + 3,
            )),
            None => Err(rep.error(
                ErrorKind::UnterminatedString,
                Span::new(start, start + 3),
                "unterminated multi-line string",
                "this `\"\"\"` is never closed",
                Some("close the string with `\"\"\"`".into()),
            )),
        };
    }
    let mut out = String::new();
    let mut chars = text[start + 1..].char_indices();
    while let Some((off, ch)) = chars.next() {
        match ch {
            '"' => return Ok((out, start + 1 + off + 1)),
            '\n' => break,
            '\\' => match chars.next() {
                Some((_, 'n')) => out.push('\n'),
                Some((_, 't')) => out.push('\t'),
                Some((_, c)) => out.push(c),
                None => break,
            },
            c => out.push(c),
        }
    }
    Err(rep.error(
        ErrorKind::UnterminatedString,
        Span::new(start, start + 1),
        "unterminated string",
        "this `\"` is never closed on its line",
        Some("close the string with `\"`, or use `\"\"\"` for text over several lines".into()),
    ))
}

/// Drops a first line that is empty, a last line that is only blanks, and
/// the indentation common to all non-blank lines.
fn strip_indent(body: &str) -> String {
    let mut lines: Vec<&str> = body.split('\n').collect();
    if lines.first().is_some_and(|l| l.trim().is_empty()) {
        lines.remove(0);
    }
    if lines.last().is_some_and(|l| l.trim().is_empty()) {
        lines.pop();
    }
    let indent = lines
        .iter()
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.len() - l.trim_start().len())
        .min()
        .unwrap_or(0);
    lines
        .iter()
        .map(|l| l.get(indent..).unwrap_or("").trim_end())
        .collect::<Vec<_>>()
        .join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::diag::Source;

    fn toks(s: &str) -> Vec<Tok> {
        let rep = Reporter::new(Source::new("t.tl", s));
        lex(s, &rep).unwrap().into_iter().map(|t| t.tok).collect()
    }

    #[test]
    fn operators_and_comments() {
        assert_eq!(
            toks("a && b || !c -> d <-> <> [] # x\n// y\n~e"),
            vec![
                Tok::Ident("a".into()),
                Tok::And,
                Tok::Ident("b".into()),
                Tok::Or,
                Tok::Not,
                Tok::Ident("c".into()),
                Tok::Implies,
                Tok::Ident("d".into()),
                Tok::Iff,
                Tok::Diamond,
                Tok::LBrack,
                Tok::RBrack,
                Tok::Not,
                Tok::Ident("e".into()),
                Tok::Eof
            ]
        );
    }

    #[test]
    fn numbers() {
        assert_eq!(
            toks("2 2.0 1e-3 0.5E+2"),
            vec![
                Tok::Num(2.0),
                Tok::Num(2.0),
                Tok::Num(1e-3),
                Tok::Num(50.0),
                Tok::Eof
            ]
        );
    }

    #[test]
    fn multiline_string_keeps_hashes_and_strips_indent() {
        let t = toks("map = \"\"\"\n    ##\n    #a\n  \"\"\"");
        assert_eq!(t[2], Tok::Str("##\n#a".into()));
    }
}
