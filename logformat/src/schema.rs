//! ROS 2 message definitions (the `ros2msg` schema text): built by writers, parsed by readers,
//! and turned into byte layouts.

use std::fmt::Write as _;

/// A primitive field type of the supported subset.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldType {
    /// `float64`: 8 bytes, aligned to 8.
    Float64,
    /// `bool`: 1 byte.
    Bool,
    /// `uint8`: 1 byte.
    Uint8,
    /// `uint32`: 4 bytes, aligned to 4.
    Uint32,
    /// `int64`: 8 bytes, aligned to 8.
    Int64,
    /// `uint64`: 8 bytes, aligned to 8.
    Uint64,
    /// `string`: `uint32` byte count, bytes, NUL (no fixed size).
    String,
}

impl FieldType {
    /// The ros2msg name of the type.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Float64 => "float64",
            Self::Bool => "bool",
            Self::Uint8 => "uint8",
            Self::Uint32 => "uint32",
            Self::Int64 => "int64",
            Self::Uint64 => "uint64",
            Self::String => "string",
        }
    }

    fn parse(name: &str) -> Option<Self> {
        Some(match name {
            "float64" => Self::Float64,
            "bool" => Self::Bool,
            "uint8" | "byte" | "char" => Self::Uint8,
            "uint32" => Self::Uint32,
            "int64" => Self::Int64,
            "uint64" => Self::Uint64,
            "string" => Self::String,
            _ => return None,
        })
    }

    /// Size and alignment in bytes, `None` for a string.
    #[must_use]
    pub fn size(self) -> Option<usize> {
        match self {
            Self::Float64 | Self::Int64 | Self::Uint64 => Some(8),
            Self::Bool | Self::Uint8 => Some(1),
            Self::Uint32 => Some(4),
            Self::String => None,
        }
    }
}

/// One field of a message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    /// Name (`[a-z][a-z0-9_]*`).
    pub name: String,
    /// Element type.
    pub ty: FieldType,
    /// `Some(N)` for a fixed-size array `T[N]`.
    pub array_len: Option<usize>,
    /// Description, written as the line's comment (by convention ending in the unit).
    pub comment: String,
}

/// A `uint8` constant (`uint8 NAME=value`), used for enumerations.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Constant {
    /// Name (`[A-Z][A-Z0-9_]*`).
    pub name: String,
    /// Value.
    pub value: u8,
    /// Description.
    pub comment: String,
}

/// Why a message definition is not valid (or not in the supported subset).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("schema {schema}, line {line}: {problem}")]
pub struct SchemaError {
    /// The schema's name.
    pub schema: String,
    /// 1-based line of the schema text (0 for a definition built in code).
    pub line: usize,
    /// What is wrong.
    pub problem: String,
}

/// A message definition: the schema of one channel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MessageDef {
    /// Schema name in ROS 2 form, `package/msg/Type` (e.g. `synth/msg/SensorsMeasured`).
    pub name: String,
    /// What a message holds (the first comment lines of the text).
    pub description: String,
    /// Constants, before the fields.
    pub constants: Vec<Constant>,
    /// Fields, in payload order.
    pub fields: Vec<Field>,
}

fn valid_field_name(name: &str) -> bool {
    let mut chars = name.chars();
    chars.next().is_some_and(|c| c.is_ascii_lowercase())
        && chars.all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
        && !name.ends_with('_')
        && !name.contains("__")
}

fn valid_constant_name(name: &str) -> bool {
    let mut chars = name.chars();
    chars.next().is_some_and(|c| c.is_ascii_uppercase())
        && chars.all(|c| c.is_ascii_uppercase() || c.is_ascii_digit() || c == '_')
}

/// `text` as a ros2msg field name: lower case, runs of other characters as one `_`, a leading
/// `f_` when it does not start with a letter (`"f1-pitch1-m1"` → `"f1_pitch1_m1"`, `"ω_r"` →
/// `"f_r"`… callers keep their names ASCII).
#[must_use]
pub fn field_name(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 2);
    for c in text.chars() {
        if c.is_ascii_alphanumeric() {
            out.push(c.to_ascii_lowercase());
        } else if !out.ends_with('_') && !out.is_empty() {
            out.push('_');
        }
    }
    while out.ends_with('_') {
        out.pop();
    }
    if !out.starts_with(|c: char| c.is_ascii_lowercase()) {
        out.insert_str(0, "f_");
    }
    out
}

/// The schema record of an MCAP channel, as the file has it.
#[derive(Debug, Clone, Copy)]
pub struct ChannelSchema<'a> {
    /// Schema name.
    pub name: &'a str,
    /// Schema encoding (ours: [`SCHEMA_ENCODING`](crate::SCHEMA_ENCODING)).
    pub encoding: &'a str,
    /// Schema text.
    pub data: &'a [u8],
}

impl MessageDef {
    /// The definition of an MCAP channel's messages, after checking that they are ours: the
    /// message encoding [`MESSAGE_ENCODING`](crate::MESSAGE_ENCODING), a schema (`None`: the
    /// channel has none) in [`SCHEMA_ENCODING`](crate::SCHEMA_ENCODING), UTF-8.
    ///
    /// # Errors
    /// [`SchemaError`] naming the encoding found and the one expected, or the parse error.
    pub fn of_channel(
        message_encoding: &str,
        schema: Option<ChannelSchema<'_>>,
    ) -> Result<Self, SchemaError> {
        let problem = |problem: String| SchemaError {
            schema: schema.map_or_else(String::new, |s| s.name.to_owned()),
            line: 0,
            problem,
        };
        if message_encoding != crate::MESSAGE_ENCODING {
            return Err(problem(format!(
                "message encoding `{message_encoding}`, expected `{}` (written by an older \
                 version?)",
                crate::MESSAGE_ENCODING
            )));
        }
        let Some(schema) = schema else {
            return Err(problem("no schema".into()));
        };
        if schema.encoding != crate::SCHEMA_ENCODING {
            return Err(problem(format!(
                "schema encoding `{}`, expected `{}`",
                schema.encoding,
                crate::SCHEMA_ENCODING
            )));
        }
        let text = std::str::from_utf8(schema.data)
            .map_err(|_| problem("the schema text is not UTF-8".into()))?;
        Self::parse(schema.name, text)
    }

    /// An empty definition.
    #[must_use]
    pub fn new(name: &str, description: &str) -> Self {
        Self {
            name: name.to_owned(),
            description: description.to_owned(),
            constants: Vec::new(),
            fields: Vec::new(),
        }
    }

    /// Adds a scalar field.
    #[must_use]
    pub fn field(mut self, name: &str, ty: FieldType, comment: &str) -> Self {
        self.fields.push(Field {
            name: name.to_owned(),
            ty,
            array_len: None,
            comment: comment.to_owned(),
        });
        self
    }

    /// Adds a fixed-size array field `T[len]`.
    #[must_use]
    pub fn array(mut self, name: &str, ty: FieldType, len: usize, comment: &str) -> Self {
        self.fields.push(Field {
            name: name.to_owned(),
            ty,
            array_len: Some(len),
            comment: comment.to_owned(),
        });
        self
    }

    /// Adds a `uint8` constant.
    #[must_use]
    pub fn constant(mut self, name: &str, value: u8, comment: &str) -> Self {
        self.constants.push(Constant {
            name: name.to_owned(),
            value,
            comment: comment.to_owned(),
        });
        self
    }

    fn error(&self, line: usize, problem: String) -> SchemaError {
        SchemaError {
            schema: self.name.clone(),
            line,
            problem,
        }
    }

    /// Checks names (ros2msg rules, no duplicates) and array sizes.
    ///
    /// # Errors
    /// [`SchemaError`] naming the offending field.
    pub fn validate(&self) -> Result<(), SchemaError> {
        let mut seen = std::collections::BTreeSet::new();
        for c in &self.constants {
            if !valid_constant_name(&c.name) {
                return Err(self.error(0, format!("`{}` is not a constant name", c.name)));
            }
        }
        for f in &self.fields {
            if !valid_field_name(&f.name) {
                return Err(self.error(
                    0,
                    format!(
                        "`{}` is not a field name (lower case, digits, single underscores)",
                        f.name
                    ),
                ));
            }
            if !seen.insert(f.name.as_str()) {
                return Err(self.error(0, format!("field `{}` appears twice", f.name)));
            }
            if f.array_len == Some(0) {
                return Err(self.error(0, format!("field `{}` is an empty array", f.name)));
            }
        }
        Ok(())
    }

    /// The ros2msg schema text: the description as comment lines, the constants, then one line
    /// per field with its comment.
    #[must_use]
    pub fn schema_text(&self) -> String {
        let mut text = String::new();
        for line in self.description.lines() {
            let _ = writeln!(text, "# {line}");
        }
        for c in &self.constants {
            let _ = writeln!(text, "uint8 {}={}  # {}", c.name, c.value, c.comment);
        }
        for f in &self.fields {
            let ty = match f.array_len {
                Some(n) => format!("{}[{n}]", f.ty.name()),
                None => f.ty.name().to_owned(),
            };
            if f.comment.is_empty() {
                let _ = writeln!(text, "{ty} {}", f.name);
            } else {
                let _ = writeln!(text, "{ty} {}  # {}", f.name, f.comment.replace('\n', " "));
            }
        }
        text
    }

    /// Parses a ros2msg schema text (the first message of it; the definitions of nested types
    /// after a `=====` separator line are ignored, as no field may use them).
    ///
    /// # Errors
    /// [`SchemaError`] with the line and what was expected.
    pub fn parse(name: &str, text: &str) -> Result<Self, SchemaError> {
        let mut def = Self::new(name, "");
        let mut description = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line_no = i + 1;
            if raw.starts_with("===") {
                break;
            }
            let (body, comment) = match raw.split_once('#') {
                Some((b, c)) => (b.trim(), c.trim()),
                None => (raw.trim(), ""),
            };
            if body.is_empty() {
                if def.fields.is_empty() && def.constants.is_empty() && !comment.is_empty() {
                    description.push(comment.to_owned());
                }
                continue;
            }
            let mut tokens = body.split_whitespace();
            let (Some(ty_token), Some(rest)) = (tokens.next(), tokens.next()) else {
                return Err(def.error(line_no, format!("expected `TYPE NAME`, found `{body}`")));
            };
            let rest = std::iter::once(rest)
                .chain(tokens)
                .collect::<Vec<_>>()
                .join(" ");
            let (ty_name, array_len) = match ty_token.split_once('[') {
                Some((t, dims)) => {
                    let Some(n) = dims.strip_suffix(']') else {
                        return Err(def.error(line_no, format!("bad array type `{ty_token}`")));
                    };
                    if n.is_empty() || n.starts_with("<=") {
                        return Err(def.error(
                            line_no,
                            format!("`{ty_token}`: only fixed-size arrays T[N] are supported"),
                        ));
                    }
                    let Ok(n) = n.parse::<usize>() else {
                        return Err(def.error(line_no, format!("bad array size in `{ty_token}`")));
                    };
                    (t, Some(n))
                }
                None => (ty_token, None),
            };
            let Some(ty) = FieldType::parse(ty_name) else {
                return Err(def.error(
                    line_no,
                    format!(
                        "type `{ty_name}` is not supported (expected float64, bool, uint8, \
                         uint32, int64, uint64 or string)"
                    ),
                ));
            };
            if let Some((cname, value)) = rest.split_once('=') {
                let Ok(value) = value.trim().parse::<u8>() else {
                    return Err(def.error(
                        line_no,
                        format!("constant `{}` is not a uint8", cname.trim()),
                    ));
                };
                if ty != FieldType::Uint8 || array_len.is_some() {
                    return Err(def.error(line_no, "only uint8 constants are supported".into()));
                }
                def.constants.push(Constant {
                    name: cname.trim().to_owned(),
                    value,
                    comment: comment.to_owned(),
                });
            } else {
                if rest.contains(char::is_whitespace) {
                    return Err(def.error(
                        line_no,
                        format!("field `{rest}`: default values are not supported"),
                    ));
                }
                def.fields.push(Field {
                    name: rest,
                    ty,
                    array_len,
                    comment: comment.to_owned(),
                });
            }
        }
        def.description = description.join("\n");
        def.validate().map_err(|mut e| {
            e.problem = format!("{} (in the parsed text)", e.problem);
            e
        })?;
        Ok(def)
    }

    /// The fixed byte layout of the payload (after the header).
    ///
    /// # Errors
    /// [`SchemaError`] if a field is a string (no fixed layout).
    pub fn layout(&self) -> Result<Layout, SchemaError> {
        let mut offset = 0_usize;
        let mut slots = Vec::with_capacity(self.fields.len());
        for f in &self.fields {
            let Some(size) = f.ty.size() else {
                return Err(self.error(
                    0,
                    format!(
                        "field `{}` is a string: the message has no fixed layout",
                        f.name
                    ),
                ));
            };
            offset = offset.div_ceil(size) * size;
            let len = f.array_len.unwrap_or(1);
            slots.push((
                f.name.clone(),
                Slot {
                    ty: f.ty,
                    offset,
                    len,
                },
            ));
            offset += size * len;
        }
        Ok(Layout {
            schema: self.name.clone(),
            slots,
            size: offset,
        })
    }
}

/// Where a field of a fixed-layout message is in the payload.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slot {
    /// Element type.
    pub ty: FieldType,
    /// Byte offset after the header.
    pub offset: usize,
    /// Element count (1 for a scalar).
    pub len: usize,
}

impl Slot {
    fn bytes<const N: usize>(&self, body: &[u8], index: usize) -> Option<[u8; N]> {
        if index >= self.len {
            return None;
        }
        let start = self.offset + index * N;
        let mut a = [0_u8; N];
        a.copy_from_slice(body.get(start..start + N)?);
        Some(a)
    }

    /// Element `index` of a `float64` field, `None` if the body is too short, the index out of
    /// range or the field not a `float64`.
    #[must_use]
    pub fn f64(&self, body: &[u8], index: usize) -> Option<f64> {
        (self.ty == FieldType::Float64)
            .then(|| self.bytes::<8>(body, index).map(f64::from_le_bytes))
            .flatten()
    }

    /// Element `index` of a `bool` field.
    #[must_use]
    pub fn bool(&self, body: &[u8], index: usize) -> Option<bool> {
        (self.ty == FieldType::Bool)
            .then(|| self.bytes::<1>(body, index).map(|[b]| b != 0))
            .flatten()
    }

    /// Element `index` of a `uint8` field.
    #[must_use]
    pub fn u8(&self, body: &[u8], index: usize) -> Option<u8> {
        (self.ty == FieldType::Uint8)
            .then(|| self.bytes::<1>(body, index).map(|[b]| b))
            .flatten()
    }

    /// Element `index` of a `uint32` field.
    #[must_use]
    pub fn u32(&self, body: &[u8], index: usize) -> Option<u32> {
        (self.ty == FieldType::Uint32)
            .then(|| self.bytes::<4>(body, index).map(u32::from_le_bytes))
            .flatten()
    }

    /// Element `index` of an `int64` field.
    #[must_use]
    pub fn i64(&self, body: &[u8], index: usize) -> Option<i64> {
        (self.ty == FieldType::Int64)
            .then(|| self.bytes::<8>(body, index).map(i64::from_le_bytes))
            .flatten()
    }

    /// Element `index` of a `uint64` field.
    #[must_use]
    pub fn u64(&self, body: &[u8], index: usize) -> Option<u64> {
        (self.ty == FieldType::Uint64)
            .then(|| self.bytes::<8>(body, index).map(u64::from_le_bytes))
            .flatten()
    }
}

/// The byte layout of a message without strings.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Layout {
    schema: String,
    slots: Vec<(String, Slot)>,
    size: usize,
}

impl Layout {
    /// The slot of the field `name`.
    #[must_use]
    pub fn slot(&self, name: &str) -> Option<Slot> {
        self.slots.iter().find(|(n, _)| n == name).map(|(_, s)| *s)
    }

    /// The slot of the field `name`, which must have type `ty` and `len` elements (`None` for
    /// any count).
    ///
    /// # Errors
    /// [`SchemaError`] saying what the schema has instead.
    pub fn require(
        &self,
        name: &str,
        ty: FieldType,
        len: Option<usize>,
    ) -> Result<Slot, SchemaError> {
        let err = |problem| SchemaError {
            schema: self.schema.clone(),
            line: 0,
            problem,
        };
        let Some(slot) = self.slot(name) else {
            return Err(err(format!("no field `{name}` (expected {})", ty.name())));
        };
        if slot.ty != ty {
            return Err(err(format!(
                "field `{name}` is {}, expected {}",
                slot.ty.name(),
                ty.name()
            )));
        }
        if let Some(n) = len
            && slot.len != n
        {
            return Err(err(format!(
                "field `{name}` has {} elements, expected {n}",
                slot.len
            )));
        }
        Ok(slot)
    }

    /// Payload size after the header [bytes].
    #[must_use]
    pub fn size(&self) -> usize {
        self.size
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_names_are_made_valid() {
        assert_eq!(field_name("f1-pitch1-m1-fixed"), "f1_pitch1_m1_fixed");
        assert_eq!(field_name("Torque Loss"), "torque_loss");
        assert_eq!(field_name("1st"), "f_1st");
        assert!(valid_field_name(&field_name("--a--b--")));
    }
}
