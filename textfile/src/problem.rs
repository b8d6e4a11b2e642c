//! Problems of a file, collected by a validation pass and rendered the same way for every file.

use std::fmt;
use std::ops::Range;

use crate::location::{Excerpt, Location, locate};
use crate::suggest::closest;

/// One thing wrong with a file, with where it is and what was expected.
///
/// Rendered as `file:line:column: field: message; did you mean `x`?` followed by the source line
/// and a caret line; the parts that are not known are left out.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Problem {
    /// The file (or the label standing for it).
    pub file: String,
    /// Where the problem is, when known.
    pub location: Option<Location>,
    /// The field, as a path such as `faults[2].start` (1-based indices); empty for the file
    /// as a whole.
    pub field: String,
    /// What is wrong and what was expected.
    pub message: String,
    /// A did-you-mean for an unknown name.
    pub suggestion: Option<String>,
    /// The source line, when the place is known.
    pub excerpt: Option<Excerpt>,
}

impl Problem {
    /// A problem of `field` in `file`, not located yet.
    pub fn new(
        file: impl Into<String>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        Self {
            file: file.into(),
            location: None,
            field: field.into(),
            message: message.into(),
            suggestion: None,
            excerpt: None,
        }
    }

    /// The same problem located at byte range `span` of the file's `text`.
    #[must_use]
    pub fn located(mut self, text: &str, span: &Range<usize>) -> Self {
        self.location = Some(locate(text, span.start));
        self.excerpt = Some(Excerpt::of(text, span));
        self
    }

    /// The same problem suggesting `name` instead.
    #[must_use]
    pub fn suggesting(mut self, name: Option<impl Into<String>>) -> Self {
        self.suggestion = name.map(Into::into);
        self
    }

    /// The first line of the rendering: `file:line:column: field: message` (and the
    /// did-you-mean), without the source line.
    #[must_use]
    pub fn headline(&self) -> String {
        let mut line = self.file.clone();
        if let Some(at) = self.location {
            line.push_str(&format!(":{at}"));
        }
        line.push_str(": ");
        if !self.field.is_empty() {
            line.push_str(&self.field);
            line.push_str(": ");
        }
        line.push_str(&self.message);
        if let Some(name) = &self.suggestion {
            line.push_str(&format!("; did you mean `{name}`?"));
        }
        line
    }
}

impl fmt::Display for Problem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.headline())?;
        match (&self.excerpt, self.location) {
            (Some(excerpt), Some(at)) => excerpt.render(f, at.line),
            _ => Ok(()),
        }
    }
}

/// Why a file cannot be used: every problem found, in the order found.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct FileError {
    /// The file (or the label standing for it).
    pub file: String,
    /// What is wrong, at least one.
    pub problems: Vec<Problem>,
}

impl FileError {
    /// The error of a file that cannot be read at all.
    #[must_use]
    pub fn unreadable(file: impl Into<String>, error: &std::io::Error) -> Self {
        let file = file.into();
        Self {
            problems: vec![Problem::new(
                file.clone(),
                "",
                format!("cannot be read: {error}"),
            )],
            file,
        }
    }

    /// The error of one problem.
    #[must_use]
    pub fn single(problem: Problem) -> Self {
        Self {
            file: problem.file.clone(),
            problems: vec![problem],
        }
    }

    /// The first line of every problem, one per line (no source lines).
    #[must_use]
    pub fn headlines(&self) -> String {
        let lines: Vec<String> = self.problems.iter().map(Problem::headline).collect();
        lines.join("\n")
    }
}

impl fmt::Display for FileError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.problems.is_empty() {
            return write!(f, "{}: not usable", self.file);
        }
        for (i, problem) in self.problems.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{problem}")?;
        }
        Ok(())
    }
}

/// The problems a validation pass finds in one file's text: each is located from its byte span
/// when pushed, and the pass goes on to the next check.
#[derive(Debug)]
pub struct Problems<'a> {
    file: String,
    text: &'a str,
    list: Vec<Problem>,
}

impl<'a> Problems<'a> {
    /// No problems yet in `text`, read from `file` (the argument order of [`crate::from_toml`]).
    pub fn new(text: &'a str, file: impl Into<String>) -> Self {
        Self {
            file: file.into(),
            text,
            list: Vec::new(),
        }
    }

    /// The file's name.
    #[must_use]
    pub fn file(&self) -> &str {
        &self.file
    }

    /// The file's text.
    #[must_use]
    pub fn text(&self) -> &'a str {
        self.text
    }

    /// A problem of `field` at byte range `span`.
    pub fn at(&mut self, span: Range<usize>, field: impl Into<String>, message: impl Into<String>) {
        let problem = Problem::new(self.file.clone(), field, message).located(self.text, &span);
        self.list.push(problem);
    }

    /// A problem of the key at `path` (`bus.tick_deadline_ms`, `faults[2].start`), located at
    /// its value in the text ([`crate::span_of`]: its table when the key is not written).
    pub fn key(&mut self, path: &str, message: impl Into<String>) {
        let span = crate::span_of(self.text, path);
        self.near(span, path, message);
    }

    /// A problem of `field` at `span` when one is known, else of the field alone.
    pub fn near(
        &mut self,
        span: Option<Range<usize>>,
        field: impl Into<String>,
        message: impl Into<String>,
    ) {
        let problem = Problem::new(self.file.clone(), field, message);
        self.list.push(match span {
            Some(span) => problem.located(self.text, &span),
            None => problem,
        });
    }

    /// A problem already built (its file is set to this one's).
    pub fn push(&mut self, mut problem: Problem) {
        problem.file.clone_from(&self.file);
        self.list.push(problem);
    }

    /// An unknown name `name` at `span` (of `field`), with the allowed names in the message and
    /// the closest one as a did-you-mean.
    pub fn unknown(
        &mut self,
        span: Range<usize>,
        field: impl Into<String>,
        name: &str,
        what: &str,
        allowed: &[&str],
    ) {
        let names: Vec<String> = allowed.iter().map(|n| format!("`{n}`")).collect();
        let message = format!(
            "unknown {what} `{name}` (expected one of {})",
            names.join(", ")
        );
        let problem = Problem::new(self.file.clone(), field, message)
            .located(self.text, &span)
            .suggesting(closest(name, allowed.iter().copied()));
        self.list.push(problem);
    }

    /// Problems found elsewhere (e.g. the one of [`crate::from_toml`]), in their order.
    pub fn extend(&mut self, problems: impl IntoIterator<Item = Problem>) {
        for problem in problems {
            self.push(problem);
        }
    }

    /// How many problems were found.
    #[must_use]
    pub fn len(&self) -> usize {
        self.list.len()
    }

    /// Whether none was found.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }

    /// The problems found so far.
    #[must_use]
    pub fn as_slice(&self) -> &[Problem] {
        &self.list
    }

    /// Every problem found as one error (for a reading that cannot go on; see
    /// [`Problems::finish`] for the end of a pass).
    #[must_use]
    pub fn into_error(self) -> FileError {
        FileError {
            file: self.file,
            problems: self.list,
        }
    }

    /// `Ok` when nothing was found, else every problem as one error.
    ///
    /// # Errors
    /// The [`FileError`] listing the problems.
    pub fn finish(self) -> Result<(), FileError> {
        if self.list.is_empty() {
            Ok(())
        } else {
            Err(self.into_error())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "[bus]\ninterface = \"can0/x\"\n\ttick = 5\n";

    #[test]
    fn rendering_has_place_field_message_and_snippet() {
        let mut problems = Problems::new(TEXT, "fdid.toml");
        problems.at(18..26, "bus.interface", "not an interface name");
        problems.unknown(
            28..32,
            "bus.tick",
            "tick",
            "key",
            &["interface", "ticks_ms", "tick_ms"],
        );
        problems.near(None, "alarms.sigma", "missing");
        assert_eq!(problems.len(), 3);
        let err = problems.finish().unwrap_err();
        assert_eq!(
            err.to_string(),
            "fdid.toml:2:13: bus.interface: not an interface name\n\
             \x20 2 | interface = \"can0/x\"\n\
             \x20   |             ^^^^^^^^\n\
             fdid.toml:3:2: bus.tick: unknown key `tick` (expected one of `interface`, \
             `ticks_ms`, `tick_ms`); did you mean `tick_ms`?\n\
             \x20 3 | \ttick = 5\n\
             \x20   | \t^^^^\n\
             fdid.toml: alarms.sigma: missing"
        );
        assert_eq!(err.headlines().lines().count(), 3);
    }

    #[test]
    fn empty_collection_is_ok_and_unreadable_file_names_itself() {
        assert!(Problems::new("", "a.toml").finish().is_ok());
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "No such file");
        let err = FileError::unreadable("/no/a.toml", &io);
        assert_eq!(err.to_string(), "/no/a.toml: cannot be read: No such file");
    }

    #[test]
    fn wide_line_numbers_keep_the_gutter_aligned() {
        let text = "\n".repeat(99) + "x = 1";
        let problem = Problem::new("f", "x", "bad").located(&text, &(103..104));
        assert_eq!(
            problem.to_string(),
            "f:100:5: x: bad\n  100 | x = 1\n      |     ^"
        );
    }
}
