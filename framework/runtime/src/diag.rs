//! Diagnostics: what is wrong in a user's file, where (file, line, column, the text
//! underlined) and what was expected. Rendered with ariadne.

use crate::sron::{line_col, Span};
use ariadne::{Config, IndexType, Label, Report, ReportKind, Source};
use std::fmt;
use std::sync::Arc;

/// The text of a file a diagnostic points into.
#[derive(Clone, Debug)]
pub struct SourceFile {
    /// The name shown to the user (the path as given).
    pub name: String,
    /// The text.
    pub text: Arc<str>,
}

/// One error in a user's input.
#[derive(Clone, Debug)]
pub struct Diagnostic {
    /// The file name.
    pub file: String,
    /// The text underlined.
    pub span: Span,
    /// 1-based line of the span's start.
    pub line: usize,
    /// 1-based column (characters) of the span's start.
    pub column: usize,
    /// What is wrong.
    pub message: String,
    /// What was expected there.
    pub expected: Option<String>,
    /// Further places, each with a note (the other links of a cycle, say).
    pub related: Vec<(Span, String)>,
    /// The source, for rendering.
    source: Option<Arc<str>>,
}

impl Diagnostic {
    /// An error at `span` of `src`.
    pub fn new(src: &SourceFile, span: Span, message: impl Into<String>) -> Self {
        let (line, column) = line_col(&src.text, span.start);
        Diagnostic {
            file: src.name.clone(),
            span,
            line,
            column,
            message: message.into(),
            expected: None,
            related: vec![],
            source: Some(src.text.clone()),
        }
    }
    /// An error about something that is not in a file (a command-line argument, say).
    pub fn plain(what: impl Into<String>, message: impl Into<String>) -> Self {
        Diagnostic {
            file: what.into(),
            span: 0..0,
            line: 0,
            column: 0,
            message: message.into(),
            expected: None,
            related: vec![],
            source: None,
        }
    }
    /// Adds what was expected.
    pub fn expected(mut self, e: impl Into<String>) -> Self {
        self.expected = Some(e.into());
        self
    }
    /// Adds a related place.
    pub fn related(mut self, span: Span, note: impl Into<String>) -> Self {
        self.related.push((span, note.into()));
        self
    }

    /// Renders the diagnostic with the offending text underlined (ANSI colour if `color`).
    pub fn render(&self, color: bool) -> String {
        let Some(text) = &self.source else {
            let mut s = format!("error: {}: {}\n", self.file, self.message);
            if let Some(e) = &self.expected {
                s.push_str(&format!("  expected: {e}\n"));
            }
            return s;
        };
        let id = self.file.as_str();
        let mut label = Label::new((id, self.span.clone()));
        if let Some(e) = &self.expected {
            label = label.with_message(format!("expected {e}"));
        }
        let mut rep = Report::build(ReportKind::Error, (id, self.span.clone()))
            .with_config(Config::default().with_index_type(IndexType::Byte).with_color(color))
            .with_message(format!("{}:{}:{}: {}", self.file, self.line, self.column, self.message))
            .with_label(label);
        for (sp, note) in &self.related {
            rep = rep.with_label(Label::new((id, sp.clone())).with_message(note));
        }
        let mut out = Vec::new();
        let _ = rep.finish().write((id, Source::from(text.as_ref())), &mut out);
        String::from_utf8_lossy(&out).into_owned()
    }
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}:{}: {}", self.file, self.line, self.column, self.message)?;
        if let Some(e) = &self.expected {
            write!(f, " (expected {e})")?;
        }
        Ok(())
    }
}

/// Every error found in one input, reported together.
#[derive(Clone, Debug)]
pub struct Diagnostics(pub Vec<Diagnostic>);

impl Diagnostics {
    /// Renders all of them.
    pub fn render(&self, color: bool) -> String {
        let mut s: String = self.0.iter().map(|d| d.render(color)).collect();
        s.push_str(&format!("{} error{} found\n", self.0.len(), if self.0.len() == 1 { "" } else { "s" }));
        s
    }
}

impl fmt::Display for Diagnostics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for d in &self.0 {
            writeln!(f, "{d}")?;
        }
        Ok(())
    }
}

impl std::error::Error for Diagnostics {}
