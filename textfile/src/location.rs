//! Byte offsets → line and column, and the source line shown under a message.

use std::fmt;
use std::ops::Range;

/// A place in a text: 1-based line and 1-based column (in characters, not bytes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Location {
    /// 1-based line.
    pub line: usize,
    /// 1-based column, counted in characters.
    pub column: usize,
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}", self.line, self.column)
    }
}

/// The largest char boundary of `text` at or before `offset` (offsets past the end clamp to it).
fn floor_boundary(text: &str, offset: usize) -> usize {
    let mut i = offset.min(text.len());
    while !text.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// The line and column of byte `offset` in `text`; an offset past the end is the end, one inside
/// a multi-byte character is that character.
///
/// ```
/// let place = textfile::locate("a = 1\nbé = x\n", 10);
/// assert_eq!((place.line, place.column), (2, 4));
/// ```
#[must_use]
pub fn locate(text: &str, offset: usize) -> Location {
    let offset = floor_boundary(text, offset);
    let before = text.get(..offset).unwrap_or_default();
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    Location {
        line: before.matches('\n').count() + 1,
        column: before.get(line_start..).unwrap_or_default().chars().count() + 1,
    }
}

/// The source line of a problem, with the part to underline.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Excerpt {
    /// The whole line, without its line ending.
    pub text: String,
    /// Characters before the underlined part.
    pub caret_offset: usize,
    /// Characters underlined (at least 1).
    pub caret_width: usize,
}

impl Excerpt {
    /// The line of `text` that holds the start of `span`, underlining `span` up to the end of
    /// that line.
    #[must_use]
    pub fn of(text: &str, span: &Range<usize>) -> Self {
        let start = floor_boundary(text, span.start);
        let line_start = text
            .get(..start)
            .and_then(|t| t.rfind('\n'))
            .map_or(0, |i| i + 1);
        let line_end = text
            .get(start..)
            .and_then(|t| t.find('\n'))
            .map_or(text.len(), |i| start + i);
        let end = floor_boundary(text, span.end.clamp(start, line_end));
        let chars = |r: Range<usize>| text.get(r).unwrap_or_default().chars().count();
        Self {
            text: text
                .get(line_start..line_end)
                .unwrap_or_default()
                .trim_end_matches('\r')
                .to_owned(),
            caret_offset: chars(line_start..start),
            caret_width: chars(start..end).max(1),
        }
    }

    /// Writes the line and its caret line, with a gutter holding line number `line`.
    pub(crate) fn render(&self, f: &mut fmt::Formatter<'_>, line: usize) -> fmt::Result {
        let number = line.to_string();
        let pad = " ".repeat(number.len());
        // Tabs before the caret stay tabs so that the caret lines up under the text.
        let indent: String = self
            .text
            .chars()
            .take(self.caret_offset)
            .map(|c| if c == '\t' { '\t' } else { ' ' })
            .collect();
        let indent = format!("{indent:<width$}", width = self.caret_offset);
        write!(
            f,
            "\n  {number} | {}\n  {pad} | {indent}{}",
            self.text,
            "^".repeat(self.caret_width)
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_and_columns_are_one_based_and_count_characters() {
        let text = "ab\nçd = 1\n\nlast";
        assert_eq!(locate(text, 0), Location { line: 1, column: 1 });
        assert_eq!(locate(text, 2), Location { line: 1, column: 3 });
        assert_eq!(locate(text, 3), Location { line: 2, column: 1 });
        // `ç` is two bytes: `d` is byte 5 but column 2.
        assert_eq!(locate(text, 5), Location { line: 2, column: 2 });
        // Inside `ç`: that character.
        assert_eq!(locate(text, 4), Location { line: 2, column: 1 });
        assert_eq!(locate(text, 11), Location { line: 3, column: 1 });
        assert_eq!(locate(text, 999), Location { line: 4, column: 5 });
    }

    #[test]
    fn excerpt_underlines_the_span_on_its_line() {
        let text = "a = 1\nkey = \"value\"\r\nz = 2";
        let e = Excerpt::of(text, &(12..19));
        assert_eq!(e.text, "key = \"value\"");
        assert_eq!((e.caret_offset, e.caret_width), (6, 7));
        // A span running over the end of its line stops there; an empty one still shows.
        let e = Excerpt::of(text, &(6..40));
        assert_eq!((e.caret_offset, e.caret_width), (0, 14));
        let e = Excerpt::of(text, &(30..30));
        assert_eq!(
            (e.text.as_str(), e.caret_offset, e.caret_width),
            ("z = 2", 5, 1)
        );
    }
}
