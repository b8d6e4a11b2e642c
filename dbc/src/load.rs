//! Building [`Dbc`] from can-dbc's syntax tree, with every check the codec relies on.

use std::path::Path;

use can_dbc::{
    AttributeDefinition, AttributeValue, AttributeValueType, MessageId, MultiplexIndicator,
    NumericValue, SignalExtendedValueType, ValueType,
};

use crate::codec::{ByteOrder, Message, Plan, Role, Signal};
use crate::error::DbcError;

/// Name of the signal attribute that marks counters and checksums.
pub const ROLE_ATTRIBUTE: &str = "FdidRole";

/// A parsed DBC: its messages with precomputed codec plans.
#[derive(Debug, Clone)]
pub struct Dbc {
    messages: Vec<Message>,
    /// (ID key, index into `messages`), sorted by key; key = id | extended << 31.
    by_id: Vec<(u32, usize)>,
}

fn key(id: u32, extended: bool) -> u32 {
    id | (u32::from(extended) << 31)
}

fn numeric(value: &NumericValue) -> f64 {
    match *value {
        NumericValue::Uint(u) => u as f64,
        NumericValue::Int(i) => i as f64,
        NumericValue::Double(d) => d,
    }
}

/// The 1-based line of `BO_ <id>` (and of its `SG_ <signal>` when given) in `text`.
fn find_line(text: &str, id: MessageId, signal: Option<&str>) -> Option<usize> {
    let id = id.raw().to_string();
    // Each line with the byte offset it starts at.
    let mut lines = text.split_inclusive('\n').scan(0, |start, line| {
        let offset = *start;
        *start += line.len();
        Some((offset, line))
    });
    let (message_offset, _) = lines.by_ref().find(|(_, line)| {
        let mut words = line.split_whitespace();
        words.next() == Some("BO_") && words.next() == Some(id.as_str())
    })?;
    let mut offset = message_offset;
    if let Some(signal) = signal {
        for (start, line) in lines {
            let mut words = line.split_whitespace();
            match words.next() {
                Some("SG_") if words.next() == Some(signal) => {
                    offset = start;
                    break;
                }
                Some("BO_") => break,
                _ => {}
            }
        }
    }
    Some(textfile::locate(text, offset).line)
}

impl Dbc {
    /// Reads and parses the DBC file at `path` (UTF-8, or Windows-1252 as many tools write).
    ///
    /// # Errors
    /// [`DbcError`] naming the file (and the line where known) when it cannot be read or
    /// parsed, or holds something the codec does not support.
    pub fn load(path: &Path) -> Result<Self, DbcError> {
        let file = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| DbcError::Read {
            file: file.clone(),
            source,
        })?;
        match std::str::from_utf8(&bytes) {
            Ok(text) => Self::parse(text, &file),
            Err(_) => match can_dbc::decode_cp1252(&bytes) {
                Some(text) => Self::parse(&text, &file),
                None => Err(DbcError::Encoding { file }),
            },
        }
    }

    /// Parses DBC `text`; `name` stands for the file in errors.
    ///
    /// # Errors
    /// As [`load`](Self::load).
    pub fn parse(text: &str, name: &str) -> Result<Self, DbcError> {
        let ast = can_dbc::Dbc::try_from(text).map_err(|e| syntax_error(&e, name))?;
        let invalid = |id: MessageId, signal: Option<&str>, what: String| DbcError::Invalid {
            file: name.to_string(),
            line: find_line(text, id, signal),
            what,
        };

        let role_names: Option<&[String]> =
            ast.attribute_definitions.iter().find_map(|d| match d {
                AttributeDefinition::Signal(n, AttributeValueType::Enum(values))
                    if n == ROLE_ATTRIBUTE =>
                {
                    Some(values.as_slice())
                }
                _ => None,
            });

        let mut messages = Vec::with_capacity(ast.messages.len());
        for m in &ast.messages {
            if m.name == "VECTOR__INDEPENDENT_SIG_MSG" {
                continue;
            }
            let (id, extended) = match m.id {
                MessageId::Standard(id) => (u32::from(id), false),
                MessageId::Extended(id) => (id, true),
            };
            if !extended && id > 0x7FF {
                return Err(invalid(
                    m.id,
                    None,
                    format!("message {}: standard ID {id:#x} exceeds 11 bits", m.name),
                ));
            }
            let dlc = match u8::try_from(m.size) {
                Ok(d) if d <= 8 => d,
                _ => {
                    return Err(invalid(
                        m.id,
                        None,
                        format!(
                            "message {}: size {} bytes (only classic CAN, at most 8)",
                            m.name, m.size
                        ),
                    ));
                }
            };
            let cycle_time_ms = match ast.resolved_message_attribute(m.id, "GenMsgCycleTime") {
                None => None,
                Some(AttributeValue::Uint(u)) => u32::try_from(*u).ok(),
                Some(AttributeValue::Int(i)) => u32::try_from(*i).ok(),
                Some(AttributeValue::Double(d)) if d.fract() == 0.0 && *d >= 0.0 => {
                    u32::try_from(*d as u64).ok()
                }
                Some(other) => {
                    return Err(invalid(
                        m.id,
                        None,
                        format!(
                            "message {}: GenMsgCycleTime {other:?} is not an integer",
                            m.name
                        ),
                    ));
                }
            }
            .filter(|&t| t > 0);

            let mut signals: Vec<Signal> = Vec::with_capacity(m.signals.len());
            let mut occupied = [0u8; 8];
            let mut counter = None;
            let mut checksum = None;
            for s in &m.signals {
                let bad = |what: String| {
                    invalid(
                        m.id,
                        Some(&s.name),
                        format!("message {}, signal {}: {what}", m.name, s.name),
                    )
                };
                if s.multiplexer_indicator != MultiplexIndicator::Plain {
                    return Err(bad("multiplexed signals are not supported".into()));
                }
                if ast
                    .extended_value_type_for_signal(m.id, &s.name)
                    .is_some_and(|t| *t != SignalExtendedValueType::SignedOrUnsignedInteger)
                {
                    return Err(bad("float signals are not supported".into()));
                }
                if signals.iter().any(|o| o.name == s.name) {
                    return Err(bad("defined twice".into()));
                }
                if !s.factor.is_finite() || s.factor == 0.0 || !s.offset.is_finite() {
                    return Err(bad(format!(
                        "factor {} and offset {} must be finite, factor non-zero",
                        s.factor, s.offset
                    )));
                }
                let order = match s.byte_order {
                    can_dbc::ByteOrder::LittleEndian => ByteOrder::Intel,
                    can_dbc::ByteOrder::BigEndian => ByteOrder::Motorola,
                };
                let signed = s.value_type == ValueType::Signed;
                let (Ok(start_bit), Ok(size)) = (u32::try_from(s.start_bit), u32::try_from(s.size))
                else {
                    return Err(bad("start bit or size out of range".into()));
                };
                let plan = Plan::new(start_bit, size, order, signed, dlc).map_err(&bad)?;
                let bytes = plan.occupied();
                if occupied.iter().zip(&bytes).any(|(a, b)| a & b != 0) {
                    return Err(bad("overlaps another signal".into()));
                }
                occupied.iter_mut().zip(&bytes).for_each(|(a, b)| *a |= b);

                let role = role_of(&ast, m.id, &s.name, role_names).map_err(&bad)?;
                let index = signals.len();
                let integer_unscaled = !signed && s.factor == 1.0 && s.offset == 0.0;
                match role {
                    Role::Data => {}
                    Role::Counter => {
                        if counter.is_some() {
                            return Err(bad("a second counter".into()));
                        }
                        if !integer_unscaled || size > 8 {
                            return Err(bad(
                                "a counter must be unsigned, at most 8 bits, factor 1, offset 0"
                                    .into(),
                            ));
                        }
                        counter = Some(index);
                    }
                    Role::Checksum => {
                        if checksum.is_some() {
                            return Err(bad("a second checksum".into()));
                        }
                        let whole_byte = bytes
                            .iter()
                            .position(|&b| b == 0xFF)
                            .filter(|_| bytes.iter().filter(|&&b| b != 0).count() == 1);
                        let (Some(byte), true, 8) = (whole_byte, integer_unscaled, size) else {
                            return Err(bad("a checksum must fill exactly one byte: 8 bits, byte aligned, unsigned, factor 1, offset 0".into()));
                        };
                        checksum = Some((index, byte));
                    }
                }

                // Physical limits of the raw field, then the DBC's range inside them.
                let a = plan.raw_min as f64 * s.factor + s.offset;
                let b = plan.raw_max as f64 * s.factor + s.offset;
                let (field_min, field_max) = (a.min(b), a.max(b));
                let (dbc_min, dbc_max) = (numeric(&s.min), numeric(&s.max));
                let (min, max) = if dbc_min == 0.0 && dbc_max == 0.0 {
                    (field_min, field_max)
                } else {
                    (dbc_min.max(field_min), dbc_max.min(field_max))
                };
                if min.is_nan() || max.is_nan() || min > max {
                    return Err(bad(format!(
                        "range [{dbc_min}, {dbc_max}] lies outside what the field holds, [{field_min}, {field_max}]"
                    )));
                }
                let value_table = ast
                    .value_descriptions_for_signal(m.id, &s.name)
                    .map(|v| v.iter().map(|d| (d.id, d.description.clone())).collect())
                    .unwrap_or_default();
                signals.push(Signal {
                    name: s.name.clone(),
                    unit: s.unit.clone(),
                    factor: s.factor,
                    offset: s.offset,
                    min,
                    max,
                    start_bit,
                    byte_order: order,
                    role,
                    comment: ast.signal_comment(m.id, &s.name).map(str::to_string),
                    value_table,
                    plan,
                });
            }
            if messages.iter().any(|o: &Message| o.name == m.name) {
                return Err(invalid(
                    m.id,
                    None,
                    format!("message {} defined twice", m.name),
                ));
            }
            messages.push(Message {
                name: m.name.clone(),
                id,
                extended,
                dlc,
                cycle_time_ms,
                transmitter: m.transmitter.clone(),
                comment: ast.message_comment(m.id).map(str::to_string),
                signals,
                counter,
                checksum,
            });
        }
        let mut by_id: Vec<(u32, usize)> = messages
            .iter()
            .enumerate()
            .map(|(i, m)| (key(m.id, m.extended), i))
            .collect();
        by_id.sort_unstable();
        if let Some(w) = by_id.windows(2).find(|w| w[0].0 == w[1].0) {
            let id = w[0].0 & 0x1FFF_FFFF;
            return Err(DbcError::Invalid {
                file: name.to_string(),
                line: None,
                what: format!("two messages with ID {id:#x}"),
            });
        }
        Ok(Self { messages, by_id })
    }

    /// Every message, in file order.
    #[must_use]
    pub fn messages(&self) -> &[Message] {
        &self.messages
    }

    /// The message called `name`.
    #[must_use]
    pub fn message(&self, name: &str) -> Option<&Message> {
        self.messages.iter().find(|m| m.name == name)
    }

    /// The message with CAN ID `id` (11 bits, or 29 when `extended`).
    #[must_use]
    pub fn message_by_id(&self, id: u32, extended: bool) -> Option<&Message> {
        if id > 0x1FFF_FFFF {
            return None;
        }
        let k = key(id, extended);
        let i = self.by_id.binary_search_by_key(&k, |&(k, _)| k).ok()?;
        let (_, index) = self.by_id.get(i)?;
        self.messages.get(*index)
    }
}

/// The role of a signal from its `FdidRole` attribute (enum index or name).
fn role_of(
    ast: &can_dbc::Dbc,
    id: MessageId,
    signal: &str,
    names: Option<&[String]>,
) -> Result<Role, String> {
    let Some(value) = ast.resolved_signal_attribute(id, signal, ROLE_ATTRIBUTE) else {
        return Ok(Role::Data);
    };
    let Some(names) = names else {
        return Err(format!(
            "{ROLE_ATTRIBUTE} is set but not defined as BA_DEF_ SG_ \"{ROLE_ATTRIBUTE}\" ENUM"
        ));
    };
    let name = match value {
        AttributeValue::String(s) => Some(s.as_str()),
        AttributeValue::Uint(u) => usize::try_from(*u)
            .ok()
            .and_then(|i| names.get(i))
            .map(String::as_str),
        AttributeValue::Int(i) => usize::try_from(*i)
            .ok()
            .and_then(|i| names.get(i))
            .map(String::as_str),
        AttributeValue::Double(_) => None,
    };
    match name {
        Some("none") => Ok(Role::Data),
        Some("counter") => Ok(Role::Counter),
        Some("checksum") => Ok(Role::Checksum),
        _ => Err(format!(
            "{ROLE_ATTRIBUTE} {value:?} is none of \"none\", \"counter\", \"checksum\""
        )),
    }
}

/// A can-dbc error as ours, with the line and column pest reports (`--> line:col`).
fn syntax_error(e: &can_dbc::DbcError, name: &str) -> DbcError {
    let (mut line, mut column, mut what) = (None, None, e.to_string());
    if let can_dbc::DbcError::Pest(p) = e {
        what = p.variant.message().into_owned();
        let text = p.to_string();
        let pos = text
            .lines()
            .find_map(|l| l.trim_start().strip_prefix("--> "))
            .and_then(|pos| pos.trim().split_once(':'));
        if let Some((l, c)) = pos {
            line = l.parse().ok();
            column = c.parse().ok();
        }
    }
    DbcError::Syntax {
        file: name.to_string(),
        line,
        column,
        what,
    }
}
