//! The reading layer of the workspace's text files (configuration, model, gains, scenario).
//!
//! Every reader works the same way:
//!
//! 1. [`from_toml`] reads the text into a serde-derived type (`deny_unknown_fields`, with
//!    [`Spanned`] fields where a later check needs a place). A syntax error, an unknown key, a
//!    value of the wrong type or a missing key becomes one [`Problem`].
//! 2. A validation pass over the typed value pushes every problem it finds to [`Problems`]
//!    (located by the byte span of the offending value) instead of stopping at the first;
//!    [`Problems::finish`] turns them into one [`FileError`].
//! 3. Every problem renders the same way: `file:line:column: field: message`, the source line
//!    with a caret under the place, and a did-you-mean for an unknown key ([`closest`]):
//!
//! ```text
//! fdid.toml:3:1: bus.tick_deadline: unknown key `tick_deadline`; did you mean `tick_deadline_ms`?
//!   3 | tick_deadline = 5
//!     | ^^^^^^^^^^^^^
//! ```
//!
//! [`locate`] is the workspace's one byte offset → (line, column) helper.
//!
//! ```
//! #[derive(serde::Deserialize)]
//! #[serde(deny_unknown_fields)]
//! struct Bus {
//!     interface: String,
//!     tick_deadline_ms: textfile::Spanned<u64>,
//! }
//!
//! let text = "interface = \"can0\"\ntick_deadline_ms = 0\n";
//! let bus: Bus = textfile::from_toml(text, "bus.toml").unwrap();
//! let mut problems = textfile::Problems::new(text, "bus.toml");
//! if *bus.tick_deadline_ms.get_ref() == 0 {
//!     problems.at(bus.tick_deadline_ms.span(), "tick_deadline_ms", "must be at least 1");
//! }
//! let err = problems.finish().unwrap_err();
//! assert_eq!(
//!     err.to_string(),
//!     "bus.toml:2:20: tick_deadline_ms: must be at least 1\n  2 | tick_deadline_ms = 0\n    |                    ^"
//! );
//! ```

mod location;
mod problem;
mod suggest;
mod toml_read;

pub use location::{Excerpt, Location, locate};
pub use problem::{FileError, Problem, Problems};
pub use suggest::{closest, edit_distance};
pub use toml::Spanned;
pub use toml_read::{field_at, from_toml, key_span_of, span_of, toml_problem};
