//! Errors of the model description: one [`ModelError`] per failed load, listing every
//! [`Problem`] found in one validation pass, each naming the file, the line, the matrix or key,
//! and what is wrong.

use std::fmt;

/// Why a model description could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The file could not be read ([`crate::Model::load`]).
    #[error("cannot read model file {path}: {source}")]
    Io {
        /// The path as given.
        path: String,
        /// The I/O error.
        #[source]
        source: std::io::Error,
    },
    /// The text is not TOML.
    #[error("{file}:{line}:{column}: not valid TOML: {message}")]
    Syntax {
        /// File (or origin label) of the text.
        file: String,
        /// 1-based line of the error.
        line: usize,
        /// 1-based column (in characters) of the error.
        column: usize,
        /// The TOML parser's message.
        message: String,
    },
    /// The TOML is well formed but does not describe a valid model; every problem found is
    /// listed, one per line.
    #[error("{}", render_problems(problems))]
    Invalid {
        /// File (or origin label) of the text.
        file: String,
        /// Everything found wrong, in file order as far as the checks allow.
        problems: Vec<Problem>,
    },
}

fn render_problems(problems: &[Problem]) -> String {
    let lines: Vec<String> = problems.iter().map(ToString::to_string).collect();
    lines.join("\n")
}

impl ModelError {
    /// The problems of an [`ModelError::Invalid`] error; empty for the other variants.
    pub fn problems(&self) -> &[Problem] {
        match self {
            Self::Invalid { problems, .. } => problems,
            Self::Io { .. } | Self::Syntax { .. } => &[],
        }
    }
}

/// One problem of a model description, located in its file; rendered by `textfile`
/// (`file:line:column: message` and the source line with a caret).
#[derive(Debug, Clone, PartialEq)]
pub struct Problem {
    /// File (or origin label) of the text.
    pub file: String,
    /// 1-based line of the offending key or entry, when there is one (a missing matrix has none
    /// unless its table exists).
    pub line: Option<usize>,
    /// 1-based column (in characters) of the key or entry, with `line`.
    pub column: Option<usize>,
    /// What is wrong.
    pub issue: Issue,
    /// The source line, when located.
    pub excerpt: Option<textfile::Excerpt>,
}

impl Problem {
    /// A problem of `file`, not located.
    pub fn new(file: &str, issue: Issue) -> Self {
        Self {
            file: file.to_owned(),
            line: None,
            column: None,
            issue,
            excerpt: None,
        }
    }

    /// The same problem at byte range `span` of the file's `text`.
    #[must_use]
    pub fn located(mut self, text: &str, span: &std::ops::Range<usize>) -> Self {
        let at = textfile::locate(text, span.start);
        self.line = Some(at.line);
        self.column = Some(at.column);
        self.excerpt = Some(textfile::Excerpt::of(text, span));
        self
    }

    /// A problem found while reading the file into its serde types (an unknown key with its
    /// did-you-mean, a value of the wrong type, a missing key).
    pub(crate) fn from_reading(problem: &textfile::Problem) -> Self {
        let mut message = problem.message.clone();
        if let Some(name) = &problem.suggestion {
            message.push_str(&format!("; did you mean `{name}`?"));
        }
        Self {
            file: problem.file.clone(),
            line: problem.location.map(|at| at.line),
            column: problem.location.map(|at| at.column),
            issue: Issue::Read {
                key: problem.field.clone(),
                message,
            },
            excerpt: problem.excerpt.clone(),
        }
    }

    /// As the workspace's readers show a problem (see `textfile`).
    pub fn shown(&self) -> textfile::Problem {
        textfile::Problem {
            file: self.file.clone(),
            location: self.line.map(|line| textfile::Location {
                line,
                column: self.column.unwrap_or(1),
            }),
            field: String::new(),
            message: self.issue.to_string(),
            suggestion: None,
            excerpt: self.excerpt.clone(),
        }
    }

    /// The first line of the rendering, without the source line.
    pub fn headline(&self) -> String {
        self.shown().headline()
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.shown())
    }
}

/// Where inside a value an entry sits, for messages (1-based).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Position {
    /// The value itself (a scalar).
    Whole,
    /// Entry `i` of a vector.
    Entry(usize),
    /// Row, column of a matrix.
    Cell(usize, usize),
}

impl fmt::Display for Position {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Whole => Ok(()),
            Self::Entry(i) => write!(f, " entry {i}"),
            Self::Cell(r, c) => write!(f, " row {r}, column {c}"),
        }
    }
}

/// The size a matrix was expected to have, relative to a reference matrix.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Expected {
    /// This many rows.
    Rows(usize),
    /// This many columns.
    Columns(usize),
    /// Exactly this shape.
    Shape(usize, usize),
    /// A square matrix.
    Square,
}

impl fmt::Display for Expected {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Rows(1) => write!(f, "1 row"),
            Self::Rows(n) => write!(f, "{n} rows"),
            Self::Columns(1) => write!(f, "1 column"),
            Self::Columns(n) => write!(f, "{n} columns"),
            Self::Shape(r, c) => write!(f, "{r}×{c}"),
            Self::Square => write!(f, "a square matrix"),
        }
    }
}

/// What is wrong with one key of a model description.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Issue {
    /// A required matrix is absent.
    #[error("missing matrix `{key}`: {what}")]
    MissingMatrix {
        /// The matrix's key.
        key: String,
        /// What it is and where it belongs.
        what: String,
    },
    /// A required scalar, string or list is absent.
    #[error("missing `{key}`: {what}")]
    MissingValue {
        /// The key.
        key: String,
        /// What it is.
        what: String,
    },
    /// A matrix has the wrong size for the reference matrix it must match.
    #[error("{}", size_message(key, *rows, *cols, reference.as_ref(), *expected))]
    Size {
        /// The matrix's key.
        key: String,
        /// Its rows.
        rows: usize,
        /// Its columns.
        cols: usize,
        /// The matrix it must match and that matrix's size, when there is one.
        reference: Option<(String, usize, usize)>,
        /// What was expected.
        expected: Expected,
    },
    /// An entry is not a number.
    #[error("`{key}`{at}: expected a number, found {found}")]
    NotNumeric {
        /// The key.
        key: String,
        /// Where inside the value.
        at: Position,
        /// What was found (a TOML type, with the text when short).
        found: String,
    },
    /// An entry is NaN or infinite.
    #[error("`{key}`{at} is {text}: entries must be finite numbers")]
    NotFinite {
        /// The key.
        key: String,
        /// Where inside the value.
        at: Position,
        /// The entry as written.
        text: String,
    },
    /// A matrix is not written as an array of rows.
    #[error("`{key}` must be an array of rows, e.g. [[1.0, 0.0], [0.0, 1.0]]{hint}")]
    NotMatrix {
        /// The key.
        key: String,
        /// Extra advice (may be empty).
        hint: String,
    },
    /// A matrix's rows have different lengths.
    #[error("`{key}` row {row} has {} but row 1 has {expected}", entries(*len))]
    Ragged {
        /// The key.
        key: String,
        /// 1-based row.
        row: usize,
        /// Its length.
        len: usize,
        /// Length of row 1.
        expected: usize,
    },
    /// A matrix or list is empty.
    #[error("`{key}` is empty: {hint}")]
    Empty {
        /// The key.
        key: String,
        /// What to do instead.
        hint: String,
    },
    /// A key the format does not know (often a typo).
    #[error("unknown key `{key}` in {context}{hint}")]
    UnknownKey {
        /// The key.
        key: String,
        /// The table it is in.
        context: String,
        /// A suggestion (may be empty).
        hint: String,
    },
    /// A value of the wrong TOML type.
    #[error("`{key}`: expected {expected}, found {found}")]
    WrongType {
        /// The key.
        key: String,
        /// The expected type.
        expected: String,
        /// The type found.
        found: String,
    },
    /// What reading the file into its types stopped at or left out: an unknown key (with a
    /// did-you-mean), a value of the wrong type, a missing key, in `textfile`'s words.
    #[error("{}", if key.is_empty() { message.clone() } else { format!("`{key}`: {message}") })]
    Read {
        /// The field path (`system.Bx`, `fault[2].kind`); empty for the file as a whole.
        key: String,
        /// What is wrong and what was expected.
        message: String,
    },
    /// Anything else, explained.
    #[error("`{key}`: {message}")]
    Invalid {
        /// The key.
        key: String,
        /// The explanation.
        message: String,
    },
}

fn entries(n: usize) -> String {
    if n == 1 {
        "1 entry".to_owned()
    } else {
        format!("{n} entries")
    }
}

fn size_message(
    key: &str,
    rows: usize,
    cols: usize,
    reference: Option<&(String, usize, usize)>,
    expected: Expected,
) -> String {
    match reference {
        Some((name, r, c)) => {
            format!("`{key}` is {rows}×{cols} but `{name}` is {r}×{c}: expected {expected}")
        }
        None => format!("`{key}` is {rows}×{cols}: expected {expected}"),
    }
}

impl Issue {
    /// The key (matrix name) the issue is about.
    pub fn key(&self) -> &str {
        match self {
            Self::MissingMatrix { key, .. }
            | Self::MissingValue { key, .. }
            | Self::Size { key, .. }
            | Self::NotNumeric { key, .. }
            | Self::NotFinite { key, .. }
            | Self::NotMatrix { key, .. }
            | Self::Ragged { key, .. }
            | Self::Empty { key, .. }
            | Self::UnknownKey { key, .. }
            | Self::WrongType { key, .. }
            | Self::Read { key, .. }
            | Self::Invalid { key, .. } => key,
        }
    }
}
