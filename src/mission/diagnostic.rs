//! Diagnostics for mission files: what is wrong, where (file, byte span → line and column), and a
//! one-line hint; rendered by miette with the source line and a caret.

use std::ops::Range;
use std::sync::Arc;

use miette::{LabeledSpan, Severity, SourceCode};

/// A source text with the name it is reported under (usually its path).
#[derive(Debug, Clone)]
pub struct SourceFile {
    pub name: String,
    pub text: Arc<str>,
}

impl SourceFile {
    pub fn new(name: impl Into<String>, text: impl Into<Arc<str>>) -> Self {
        Self {
            name: name.into(),
            text: text.into(),
        }
    }

    /// 1-based line and column (in characters) of byte `offset`.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = floor_char_boundary(&self.text, offset.min(self.text.len()));
        let before = &self.text[..offset];
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        (line, before[line_start..].chars().count() + 1)
    }
}

fn floor_char_boundary(s: &str, mut i: usize) -> usize {
    while i > 0 && !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// What kind of problem a diagnostic reports; stable, and shown as the diagnostic's code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DiagnosticKind {
    /// Not UTF-8 text (TOML is UTF-8).
    Encoding,
    /// Not valid TOML.
    Syntax,
    /// A key the format does not know (typo?).
    UnknownField,
    /// A required key is absent.
    MissingField,
    /// A value of the wrong type (string for number, …).
    InvalidType,
    /// A value out of its allowed range.
    InvalidValue,
    /// `schema_version` other than 1.
    SchemaVersion,
    /// Two obstacles, regions, agents or actions with one name.
    DuplicateName,
    /// World bounds with no volume.
    EmptyBounds,
    /// An obstacle or region outside the world bounds.
    OutsideBounds,
    /// An agent starting outside the world bounds.
    StartOutsideBounds,
    /// An agent starting inside an obstacle inflated by its safety radius.
    StartInObstacle,
    /// Two agents starting closer than the sum of their safety radii.
    AgentsTooClose,
    /// A region with no free space: entirely inside an obstacle.
    RegionInsideObstacle,
    /// An action naming a region that does not exist.
    UnknownRegion,
    /// Unknown shape or vehicle preset name.
    UnknownName,
    /// Vehicle parameters that cannot fly (non-positive mass or inertia, thrust below weight, …).
    NonPhysicalVehicle,
    /// A `task_file` that is missing or unreadable.
    TaskFile,
    /// Neither or both of `task` and `task_file`.
    TaskMissing,
    /// An LTL syntax error in a task.
    TaskSyntax,
    /// A task proposition that is neither a region, a region proposition nor one of the agent's actions.
    UnknownProposition,
    /// A task no word satisfies.
    UnsatisfiableTask,
}

impl DiagnosticKind {
    pub fn code(self) -> &'static str {
        match self {
            Self::Encoding => "mission::encoding",
            Self::Syntax => "mission::syntax",
            Self::UnknownField => "mission::unknown_field",
            Self::MissingField => "mission::missing_field",
            Self::InvalidType => "mission::invalid_type",
            Self::InvalidValue => "mission::invalid_value",
            Self::SchemaVersion => "mission::schema_version",
            Self::DuplicateName => "mission::duplicate_name",
            Self::EmptyBounds => "mission::empty_bounds",
            Self::OutsideBounds => "mission::outside_bounds",
            Self::StartOutsideBounds => "mission::start_outside_bounds",
            Self::StartInObstacle => "mission::start_in_obstacle",
            Self::AgentsTooClose => "mission::agents_too_close",
            Self::RegionInsideObstacle => "mission::region_inside_obstacle",
            Self::UnknownRegion => "mission::unknown_region",
            Self::UnknownName => "mission::unknown_name",
            Self::NonPhysicalVehicle => "mission::non_physical_vehicle",
            Self::TaskFile => "mission::task_file",
            Self::TaskMissing => "mission::task_missing",
            Self::TaskSyntax => "mission::task_syntax",
            Self::UnknownProposition => "mission::unknown_proposition",
            Self::UnsatisfiableTask => "mission::unsatisfiable_task",
        }
    }
}

/// One problem in a mission (or in a spec file it refers to).
#[derive(Debug, Clone, thiserror::Error)]
#[error("{message}")]
pub struct Diagnostic {
    pub kind: DiagnosticKind,
    pub severity: Severity,
    pub message: String,
    pub file: SourceFile,
    /// Byte range in `source.text`.
    pub span: Range<usize>,
    /// Short text under the caret.
    pub label: String,
    /// One line on what to do.
    pub help: Option<String>,
    /// Further places that explain the problem (e.g. the first of two duplicates).
    pub related: Vec<(Range<usize>, String)>,
}

impl Diagnostic {
    pub fn error(
        kind: DiagnosticKind,
        source: &SourceFile,
        span: Range<usize>,
        message: impl Into<String>,
    ) -> Self {
        Self {
            kind,
            severity: Severity::Error,
            message: message.into(),
            file: source.clone(),
            span,
            label: String::new(),
            help: None,
            related: Vec::new(),
        }
    }

    pub fn with_label(mut self, label: impl Into<String>) -> Self {
        self.label = label.into();
        self
    }

    pub fn with_help(mut self, help: impl Into<String>) -> Self {
        self.help = Some(help.into());
        self
    }

    pub fn with_related(mut self, span: Range<usize>, label: impl Into<String>) -> Self {
        self.related.push((span, label.into()));
        self
    }

    pub fn warning(mut self) -> Self {
        self.severity = Severity::Warning;
        self
    }

    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }

    /// 1-based (line, column) of the start of the span.
    pub fn line_col(&self) -> (usize, usize) {
        self.file.line_col(self.span.start)
    }

    /// `file:line:column: message`, one line, for logs and tests.
    pub fn summary(&self) -> String {
        let (line, col) = self.line_col();
        format!("{}:{}:{}: {}", self.file.name, line, col, self.message)
    }

    /// The full report with the source line and caret, as the CLI prints it.
    pub fn render(&self, color: bool) -> String {
        let theme = if color {
            miette::GraphicalTheme::unicode()
        } else {
            miette::GraphicalTheme::unicode_nocolor()
        };
        let handler = miette::GraphicalReportHandler::new_themed(theme).with_context_lines(1);
        let mut out = String::new();
        if handler.render_report(&mut out, self).is_err() {
            out = self.summary();
        }
        out
    }
}

impl miette::Diagnostic for Diagnostic {
    fn code<'a>(&'a self) -> Option<Box<dyn std::fmt::Display + 'a>> {
        Some(Box::new(self.kind.code()))
    }

    fn severity(&self) -> Option<Severity> {
        Some(self.severity)
    }

    fn help<'a>(&'a self) -> Option<Box<dyn std::fmt::Display + 'a>> {
        self.help
            .as_ref()
            .map(|h| Box::new(h) as Box<dyn std::fmt::Display>)
    }

    fn source_code(&self) -> Option<&dyn SourceCode> {
        Some(&self.file)
    }

    fn labels(&self) -> Option<Box<dyn Iterator<Item = LabeledSpan> + '_>> {
        let label = (!self.label.is_empty()).then(|| self.label.clone());
        let primary = LabeledSpan::new_primary_with_span(label, self.span.clone());
        let related = self
            .related
            .iter()
            .map(|(span, text)| LabeledSpan::new_with_span(Some(text.clone()), span.clone()));
        Some(Box::new(std::iter::once(primary).chain(related)))
    }
}

impl SourceCode for SourceFile {
    fn read_span<'a>(
        &'a self,
        span: &miette::SourceSpan,
        context_lines_before: usize,
        context_lines_after: usize,
    ) -> Result<Box<dyn miette::SpanContents<'a> + 'a>, miette::MietteError> {
        let inner =
            self.text
                .as_ref()
                .read_span(span, context_lines_before, context_lines_after)?;
        Ok(Box::new(miette::MietteSpanContents::new_named(
            self.name.clone(),
            inner.data(),
            *inner.span(),
            inner.line(),
            inner.column(),
            inner.line_count(),
        )))
    }
}
