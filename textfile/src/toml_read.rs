//! TOML text → a serde type, with toml's errors turned into [`Problem`]s.

use std::ops::Range;

use serde::de::DeserializeOwned;
use toml::de::{DeTable, DeValue};

use crate::problem::{FileError, Problem, Problems};
use crate::suggest::closest;

/// Reads TOML `text` (named `file` in messages) into `T`.
///
/// # Errors
/// A [`FileError`] with the one problem toml stopped at: invalid syntax, an unknown key (with a
/// did-you-mean from the allowed keys), a value of the wrong type or a missing key, located and
/// with its field path.
pub fn from_toml<T: DeserializeOwned>(text: &str, file: &str) -> Result<T, FileError> {
    toml::from_str(text).map_err(|e| FileError::single(toml_problem(text, file, &e)))
}

/// How many unknown keys [`Problems::read_toml`] reports before it gives up.
const MAX_UNKNOWN_KEYS: usize = 100;

impl Problems<'_> {
    /// Reads the text into `T` as [`from_toml`] does, but an unknown key does not stop the
    /// reading: it is pushed as a problem (with its did-you-mean) and left out, and the rest is
    /// read, so that a validation pass over the value can report the other problems too.
    /// `None` (with the problem pushed) when anything else stops it: invalid syntax, a value of
    /// the wrong type, a missing key.
    pub fn read_toml<T: DeserializeOwned>(&mut self) -> Option<T> {
        let (text, file) = (self.text(), self.file().to_owned());
        let mut doc = match DeTable::parse(text) {
            Ok(doc) => doc,
            Err(e) => {
                self.push(toml_problem(text, &file, &e));
                return None;
            }
        };
        for _ in 0..MAX_UNKNOWN_KEYS {
            let error = match T::deserialize(toml::de::Deserializer::from(doc.clone())) {
                Ok(value) => return Some(value),
                Err(error) => error,
            };
            self.push(toml_problem(text, &file, &error));
            let unknown = error.message().starts_with("unknown field ");
            let dropped = error
                .span()
                .is_some_and(|span| unknown && drop_key(doc.get_mut(), &span));
            if !dropped {
                return None;
            }
        }
        None
    }
}

/// Removes the key whose name is written at `span` from `table` or a table inside it.
fn drop_key(table: &mut DeTable<'_>, span: &Range<usize>) -> bool {
    let hit = table.keys().find(|key| key.span() == *span).cloned();
    if let Some(key) = hit {
        return table.remove(&key).is_some();
    }
    table
        .iter_mut()
        .any(|(_, value)| drop_in_value(value.get_mut(), span))
}

fn drop_in_value(value: &mut DeValue<'_>, span: &Range<usize>) -> bool {
    match value {
        DeValue::Table(table) => drop_key(table, span),
        DeValue::Array(items) => items
            .iter_mut()
            .any(|item| drop_in_value(item.get_mut(), span)),
        _ => false,
    }
}

/// The [`Problem`] of a toml error on `text`: located by its span, with the field path of that
/// place, serde's wording turned into what was expected and what was found.
#[must_use]
pub fn toml_problem(text: &str, file: &str, error: &toml::de::Error) -> Problem {
    let span = error.span();
    let message = error.message().trim();
    let problem = match DeTable::parse(text) {
        Err(_) => Problem::new(file, "", format!("not valid TOML: {message}")),
        Ok(doc) => {
            let field = match &span {
                // A missing key is reported at its table: the field is that table's path.
                Some(s) if message.starts_with("missing field ") => {
                    path_of_value(doc.get_ref(), "", s)
                        .or_else(|| (s.start > 0).then(|| field_at(doc.get_ref(), s.start)))
                        .unwrap_or_default()
                }
                Some(s) => field_at(doc.get_ref(), s.start),
                None => String::new(),
            };
            typed_problem(file, field, message)
        }
    };
    match span {
        Some(span) => problem.located(text, &span),
        None => problem,
    }
}

/// serde's messages in the words of a file's reader.
fn typed_problem(file: &str, field: String, message: &str) -> Problem {
    let join = |parent: &str, key: &str| {
        if parent.is_empty() {
            key.to_owned()
        } else {
            format!("{parent}.{key}")
        }
    };
    let (head, expected) = message.split_once(", expected ").unwrap_or((message, ""));
    let names = ticked(expected);
    if let Some(key) = head.strip_prefix("unknown field ") {
        let name = ticked(key).first().copied().unwrap_or(key);
        let allowed = if names.is_empty() {
            "this table takes no keys".to_owned()
        } else {
            format!("expected one of {}", quoted(&names))
        };
        return Problem::new(file, field, format!("unknown key `{name}` ({allowed})"))
            .suggesting(closest(name, names.iter().copied()));
    }
    if let Some(value) = head.strip_prefix("unknown variant ") {
        let name = ticked(value).first().copied().unwrap_or(value);
        return Problem::new(
            file,
            field,
            format!(
                "unknown value `{name}` (expected one of {})",
                quoted(&names)
            ),
        )
        .suggesting(closest(name, names.iter().copied()));
    }
    if let Some(key) = head.strip_prefix("missing field ") {
        let name = ticked(key).first().copied().unwrap_or(key);
        return Problem::new(file, join(&field, name), "missing (this key is required)");
    }
    for prefix in ["invalid type: ", "invalid value: "] {
        if let Some(found) = head.strip_prefix(prefix) {
            let want = expected_words(expected);
            let found = match found {
                "map" => "a table",
                "sequence" => "an array",
                other => other,
            };
            return Problem::new(file, field, format!("expected {want}, found {found}"));
        }
    }
    Problem::new(file, field, message)
}

/// The parts of `text` written between backticks.
fn ticked(text: &str) -> Vec<&str> {
    text.split('`').skip(1).step_by(2).collect()
}

fn quoted(names: &[&str]) -> String {
    let names: Vec<String> = names.iter().map(|n| format!("`{n}`")).collect();
    names.join(", ")
}

/// serde's name of an expected type as a file's author knows it.
fn expected_words(expected: &str) -> &str {
    match expected {
        "u8" | "u16" | "u32" | "u64" | "usize" => "a non-negative integer",
        "i8" | "i16" | "i32" | "i64" | "isize" => "an integer",
        "f32" | "f64" => "a number",
        "a sequence" => "an array",
        "a map" => "a table",
        e if e.starts_with("struct ") => "a table",
        e => e,
    }
}

/// The field path (`faults[2].start`, 1-based indices) of the innermost key or value of `doc`
/// that holds byte `offset`; empty when none does.
#[must_use]
pub fn field_at(doc: &DeTable<'_>, offset: usize) -> String {
    let mut best: Option<(usize, String)> = None;
    search_table(doc, "", offset, &mut best);
    best.map(|(_, path)| path).unwrap_or_default()
}

/// The byte span of the value at `path` (`a.b`, `faults[2].start`, 1-based indices) in TOML
/// `text`; the nearest enclosing value that is in the text when `path` itself is not (a
/// defaulted key: its table). `None` when the text is not TOML or nothing of `path` is in it.
#[must_use]
pub fn span_of(text: &str, path: &str) -> Option<Range<usize>> {
    walk(text, path).0
}

/// The byte span of the key (the name itself) at `path` in TOML `text` (`inputs.wind`), when
/// the whole path is written and ends with a key; else `None`.
#[must_use]
pub fn key_span_of(text: &str, path: &str) -> Option<Range<usize>> {
    walk(text, path).1
}

/// The span of the value at `path` or of its nearest written parent, and the span of the key
/// `path` ends with when all of it is written.
fn walk(text: &str, path: &str) -> (Option<Range<usize>>, Option<Range<usize>>) {
    let Ok(doc) = DeTable::parse(text) else {
        return (None, None);
    };
    let mut table = doc.get_ref();
    let mut found = None;
    let mut segments = path.split('.').peekable();
    while let Some(segment) = segments.next() {
        let mut parts = segment.split('[').peekable();
        let Some((key, mut value)) = table.get_key_value(parts.next().unwrap_or_default()) else {
            return (found, None);
        };
        found = Some(value.span());
        if parts.peek().is_none() && segments.peek().is_none() {
            return (found, Some(key.span()));
        }
        for index in parts {
            let item = index
                .trim_end_matches(']')
                .parse::<usize>()
                .ok()
                .and_then(|i| value.get_ref().as_array()?.get(i.checked_sub(1)?));
            let Some(item) = item else {
                return (found, None);
            };
            found = Some(item.span());
            value = item;
        }
        let Some(inner) = value.get_ref().as_table() else {
            return (found, None);
        };
        table = inner;
    }
    (found, None)
}

/// The path of the table or array whose value spans exactly `span` (`None` for none: the
/// document itself).
fn path_of_value(table: &DeTable<'_>, prefix: &str, span: &Range<usize>) -> Option<String> {
    table.iter().find_map(|(key, value)| {
        let path = if prefix.is_empty() {
            key.get_ref().to_string()
        } else {
            format!("{prefix}.{}", key.get_ref())
        };
        path_in_value(value.get_ref(), &value.span(), path, span)
    })
}

fn path_in_value(
    value: &DeValue<'_>,
    own: &Range<usize>,
    path: String,
    span: &Range<usize>,
) -> Option<String> {
    if own == span {
        return Some(path);
    }
    match value {
        DeValue::Table(table) => path_of_value(table, &path, span),
        DeValue::Array(items) => items.iter().enumerate().find_map(|(i, item)| {
            let path = format!("{path}[{}]", i + 1);
            path_in_value(item.get_ref(), &item.span(), path, span)
        }),
        _ => None,
    }
}

/// Whether `span` holds `offset` (an empty span holds its start).
fn holds(span: &Range<usize>, offset: usize) -> bool {
    span.start == offset || span.contains(&offset)
}

fn consider(span: &Range<usize>, path: &str, offset: usize, best: &mut Option<(usize, String)>) {
    let width = span.end.saturating_sub(span.start);
    if holds(span, offset) && best.as_ref().is_none_or(|(w, _)| width <= *w) {
        *best = Some((width, path.to_owned()));
    }
}

fn search_table(
    table: &DeTable<'_>,
    path: &str,
    offset: usize,
    best: &mut Option<(usize, String)>,
) {
    for (key, value) in table {
        let path = if path.is_empty() {
            key.get_ref().to_string()
        } else {
            format!("{path}.{}", key.get_ref())
        };
        consider(&key.span(), &path, offset, best);
        search_value(value.get_ref(), &value.span(), &path, offset, best);
    }
}

fn search_value(
    value: &DeValue<'_>,
    span: &Range<usize>,
    path: &str,
    offset: usize,
    best: &mut Option<(usize, String)>,
) {
    consider(span, path, offset, best);
    match value {
        DeValue::Table(table) => search_table(table, path, offset, best),
        DeValue::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                let path = format!("{path}[{}]", i + 1);
                search_value(item.get_ref(), &item.span(), &path, offset, best);
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use serde::Deserialize;

    use super::*;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Doc {
        bus: Bus,
        #[serde(default)]
        faults: Vec<Fault>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Bus {
        interface: String,
        #[serde(default)]
        tick_deadline_ms: u64,
        #[serde(default)]
        mode: Option<Mode>,
    }

    #[derive(Debug, Deserialize)]
    #[serde(rename_all = "snake_case")]
    enum Mode {
        Compensated,
        Raw,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Fault {
        start: f64,
    }

    fn headline(text: &str) -> String {
        match from_toml::<Doc>(text, "f.toml") {
            Ok(doc) => panic!("should not read: {doc:?}"),
            Err(e) => e.headlines(),
        }
    }

    #[test]
    fn unknown_key_is_located_with_its_path_and_a_suggestion() {
        let err = from_toml::<Doc>("[bus]\ninterface = \"can0\"\ntick_deadline = 5\n", "f.toml")
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "f.toml:3:1: bus.tick_deadline: unknown key `tick_deadline` (expected one of \
             `interface`, `tick_deadline_ms`, `mode`); did you mean `tick_deadline_ms`?\n\
             \x20 3 | tick_deadline = 5\n\
             \x20   | ^^^^^^^^^^^^^"
        );
    }

    #[test]
    fn wrong_type_names_what_was_expected_in_array_entries_too() {
        assert_eq!(
            headline("[bus]\ninterface = \"can0\"\ntick_deadline_ms = \"5\"\n"),
            "f.toml:3:20: bus.tick_deadline_ms: expected a non-negative integer, found string \"5\""
        );
        assert_eq!(
            headline(
                "[bus]\ninterface = \"x\"\n[[faults]]\nstart = 1.0\n[[faults]]\nstart = true\n"
            ),
            "f.toml:6:9: faults[2].start: expected a number, found boolean `true`"
        );
        assert_eq!(
            headline("[bus]\ninterface = \"x\"\nmode = \"rw\"\n"),
            "f.toml:3:8: bus.mode: unknown value `rw` (expected one of `compensated`, `raw`); \
             did you mean `raw`?"
        );
    }

    #[test]
    fn missing_key_names_the_full_path() {
        assert!(
            headline("[bus]\ntick_deadline_ms = 3\n")
                .contains("bus.interface: missing (this key is required)"),
            "{}",
            headline("[bus]\ntick_deadline_ms = 3\n")
        );
        assert!(headline("").contains("bus: missing"), "{}", headline(""));
        let text = "[bus]\ninterface = \"x\"\n[[faults]]\nstart = 1.0\n[[faults]]\n";
        assert!(
            headline(text).contains(": faults[2].start: missing"),
            "{}",
            headline(text)
        );
        let text = "faults = [{start = 1.0}, {}]\n[bus]\ninterface = \"x\"\n";
        assert!(
            headline(text).contains(": faults[2].start: missing"),
            "{}",
            headline(text)
        );
        assert_eq!(
            headline("# nothing yet\n").lines().next(),
            Some("f.toml:1:1: bus: missing (this key is required)")
        );
    }

    #[test]
    fn syntax_error_is_located() {
        let shown = headline("[bus]\ninterface = [1, 2\n");
        assert!(shown.starts_with("f.toml:2:"), "{shown}");
        assert!(shown.contains("not valid TOML"), "{shown}");
    }

    #[test]
    fn read_toml_reports_every_unknown_key_and_goes_on() {
        let text = "[bus]\ninterfce = \"x\"\ninterface = \"can0\"\nmod = \"raw\"\n\
                    [[faults]]\nstart = 1.0\nstrat = 2.0\n";
        let mut problems = Problems::new(text, "f.toml");
        let doc: Option<Doc> = problems.read_toml();
        assert_eq!(doc.map(|d| d.faults.len()), Some(1));
        let shown: Vec<String> = problems.as_slice().iter().map(Problem::headline).collect();
        assert_eq!(shown.len(), 3, "{shown:#?}");
        assert!(
            shown[0].starts_with("f.toml:2:1: bus.interfce: unknown key"),
            "{shown:#?}"
        );
        assert!(shown[1].ends_with("did you mean `mode`?"), "{shown:#?}");
        assert!(
            shown[2].starts_with("f.toml:7:1: faults[1].strat:"),
            "{shown:#?}"
        );
        // Anything else stops the reading.
        let mut problems = Problems::new("[bus]\ninterface = 3\n", "f.toml");
        assert!(problems.read_toml::<Doc>().is_none());
        assert_eq!(problems.len(), 1);
    }

    #[test]
    fn field_paths_follow_tables_and_arrays() {
        let text = "a = 1\n[t]\nx = [10, 20]\n[[r]]\nk = 1\n[[r]]\nk = 2\n";
        let doc = DeTable::parse(text).unwrap();
        let at = |needle: &str| field_at(doc.get_ref(), text.find(needle).unwrap());
        assert_eq!(at("a ="), "a");
        assert_eq!(at("20"), "t.x[2]");
        assert_eq!(at("k = 2"), "r[2].k");
        assert_eq!(field_at(doc.get_ref(), 0), "a");
        let line = |path: &str| span_of(text, path).map(|s| crate::locate(text, s.start).line);
        assert_eq!(line("t.x"), Some(3));
        assert_eq!(line("t.x[2]"), Some(3));
        assert_eq!(line("r[2].k"), Some(7));
        assert_eq!(line("t.y"), Some(2), "a key not given: its table");
        assert_eq!(line("r[3].k"), Some(4), "an entry not given: its array");
        assert_eq!(line("b"), None);
        let key = |path: &str| key_span_of(text, path).map(|s| &text[s]);
        assert_eq!(key("t.x"), Some("x"));
        assert_eq!(key("r[2].k"), Some("k"));
        assert_eq!(key("t.x[1]"), None);
        assert_eq!(key("t.y"), None);
    }
}
