//! Diagnostics for `.tl` files: a typed error that names the file, line and
//! column, carries the span to underline and says what to do about it.

use std::fmt;
use std::sync::Arc;

use miette::{Diagnostic, NamedSource, SourceSpan};

/// A byte range in a source file.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct Span {
    pub start: usize,
    pub end: usize,
}

impl Span {
    pub fn new(start: usize, end: usize) -> Self {
        Span { start, end }
    }

    /// The smallest span covering both.
    pub fn to(self, other: Span) -> Span {
        Span::new(self.start.min(other.start), self.end.max(other.end))
    }
}

/// A source file: its name (as given by the user) and its text.
#[derive(Clone, Debug)]
pub struct Source {
    pub name: String,
    pub text: Arc<String>,
}

impl Source {
    pub fn new(name: impl Into<String>, text: impl Into<String>) -> Self {
        Source {
            name: name.into(),
            text: Arc::new(text.into()),
        }
    }

    /// 1-based line and column (in characters) of a byte offset.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = offset.min(self.text.len());
        let before = self.text.get(..offset).unwrap_or("");
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        let col = before.get(line_start..).map_or(0, |s| s.chars().count()) + 1;
        (line, col)
    }
}

/// What went wrong, for callers (and tests) that need to tell errors apart.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ErrorKind {
    UnknownCharacter,
    UnterminatedString,
    Unbalanced,
    Syntax,
    NestingTooDeep,
    UndeclaredProposition,
    DuplicateProposition,
    ReservedName,
    UnknownEnv,
    UnknownSignal,
    UnknownFunction,
    Arity,
    Shape,
    BadParameter,
    MissingSpec,
    SecondSpec,
    MissingEnv,
    SecondEnv,
    EmptyMap,
    BadMap,
    UnknownRegion,
    OutsideClass,
    TooLarge,
}

/// An error in a `.tl` file, rendered by miette with the span underlined.
/// Boxed so that `Result`s stay small; its fields are read through
/// [`ErrorDetails`].
#[derive(Debug, thiserror::Error)]
pub struct SpecError(Box<ErrorDetails>);

/// What a [`SpecError`] says and where.
#[derive(Debug)]
pub struct ErrorDetails {
    pub kind: ErrorKind,
    pub message: String,
    pub span: Span,
    pub label: String,
    pub help: Option<String>,
    pub file: String,
    pub line: usize,
    pub column: usize,
    src: NamedSource<Arc<String>>,
}

impl std::ops::Deref for SpecError {
    type Target = ErrorDetails;

    fn deref(&self) -> &ErrorDetails {
        &self.0
    }
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}:{}: {}",
            self.file, self.line, self.column, self.message
        )
    }
}

impl Diagnostic for SpecError {
    fn code<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        Some(Box::new(format!("dvgc::{:?}", self.kind)))
    }

    fn help<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        self.help
            .as_ref()
            .map(|h| Box::new(h.clone()) as Box<dyn fmt::Display>)
    }

    fn source_code(&self) -> Option<&dyn miette::SourceCode> {
        Some(&self.src)
    }

    fn labels(&self) -> Option<Box<dyn Iterator<Item = miette::LabeledSpan> + '_>> {
        let span = SourceSpan::new(self.span.start.into(), self.span.end - self.span.start);
        Some(Box::new(std::iter::once(
            miette::LabeledSpan::new_with_span(Some(self.label.clone()), span),
        )))
    }
}

impl SpecError {
    /// Renders the error as plain text (no colours), as a terminal shows it.
    pub fn render(&self) -> String {
        let mut out = String::new();
        let handler =
            miette::GraphicalReportHandler::new_themed(miette::GraphicalTheme::unicode_nocolor())
                .with_width(100);
        if handler.render_report(&mut out, self).is_err() {
            out = self.to_string();
        }
        out
    }
}

/// Builds [`SpecError`]s against one source file.
#[derive(Clone, Debug)]
pub struct Reporter {
    source: Source,
}

impl Reporter {
    pub fn new(source: Source) -> Self {
        Reporter { source }
    }

    pub fn source(&self) -> &Source {
        &self.source
    }

    pub fn error(
        &self,
        kind: ErrorKind,
        span: Span,
        message: impl Into<String>,
        label: impl Into<String>,
        help: Option<String>,
    ) -> SpecError {
        let len = self.source.text.len();
        let start = span.start.min(len);
        let end = span.end.clamp(start, len);
        let (line, column) = self.source.line_col(start);
        SpecError(Box::new(ErrorDetails {
            kind,
            message: message.into(),
            span: Span::new(start, end),
            label: label.into(),
            help,
            file: self.source.name.clone(),
            line,
            column,
            src: NamedSource::new(self.source.name.clone(), self.source.text.clone()),
        }))
    }
}
