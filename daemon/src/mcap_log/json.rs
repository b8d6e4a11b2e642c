//! JSON schemas (draft 2020-12) of the log's topics, and the encoding of its messages into a
//! reused buffer.

use std::io::Write as _;

use serde_json::{Value, json};

use super::{FieldKind, FrameRecord, NumbersRecord, Severity, TopicSpec};

/// Schema name of `/can/rx` and `/can/tx`.
pub const CAN_FRAME_SCHEMA: &str = "fdid.CanFrame";
/// Schema name of `/events` (the layout of Foxglove's log message, plus two properties).
pub const EVENT_SCHEMA: &str = "foxglove.Log";

const DRAFT: &str = "https://json-schema.org/draft/2020-12/schema";

fn integer(description: &str, minimum: u64, maximum: Option<u64>) -> Value {
    let mut v = json!({"type": "integer", "minimum": minimum, "description": description});
    if let (Some(max), Some(obj)) = (maximum, v.as_object_mut()) {
        obj.insert("maximum".to_string(), json!(max));
    }
    v
}

fn object(description: &str, properties: Vec<(&str, Value)>) -> Value {
    let required: Vec<&str> = properties.iter().map(|(k, _)| *k).collect();
    let map: serde_json::Map<String, Value> = properties
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
    json!({
        "type": "object",
        "description": description,
        "properties": map,
        "required": required,
        "additionalProperties": false,
    })
}

fn root(title: &str, mut schema: Value) -> Value {
    if let Some(obj) = schema.as_object_mut() {
        obj.insert("$schema".to_string(), json!(DRAFT));
        obj.insert("title".to_string(), json!(title));
    }
    schema
}

fn time_ns() -> Value {
    integer(
        "Monotonic time since the daemon started, also the message's log time [ns]",
        0,
        None,
    )
}

/// The schema of a numeric topic.
pub fn numbers_schema(spec: &TopicSpec) -> Value {
    let mut properties = vec![
        ("time_ns", time_ns()),
        ("sample", integer("Sample (tick) number [-]", 0, None)),
    ];
    for (name, kind, description) in &spec.fields {
        let ty = match kind {
            FieldKind::Number => "number",
            FieldKind::Integer => "integer",
            FieldKind::Bool => "boolean",
        };
        properties.push((
            name.as_str(),
            json!({"type": [ty, "null"], "description": description}),
        ));
    }
    let description = format!(
        "{} (a number that is not finite, an integer field whose value is not an integer \
         within ±2^53, and a NaN flag are null)",
        spec.description
    );
    root(&spec.schema_name, object(&description, properties))
}

/// The schema of `/can/rx` and `/can/tx`: ROS `can_msgs/Frame` plus interface and direction.
pub fn frame_schema() -> Value {
    let stamp = object(
        "Wall-clock time when the daemon handled the frame (its user-space clock, not the \
         kernel's receive time)",
        vec![
            ("sec", integer("Seconds since the Unix epoch [s]", 0, None)),
            (
                "nanosec",
                integer("Nanoseconds within the second [ns]", 0, Some(999_999_999)),
            ),
        ],
    );
    let header = object(
        "std_msgs/Header",
        vec![
            ("stamp", stamp),
            (
                "frame_id",
                json!({"type": "string", "description": "The CAN interface [-]"}),
            ),
        ],
    );
    let flag = |d: &str| json!({"type": "boolean", "description": d});
    let properties = vec![
        ("header", header),
        (
            "id",
            integer("CAN identifier (11 or 29 bits) [-]", 0, Some(0x1FFF_FFFF)),
        ),
        ("is_rtr", flag("Remote transmission request [-]")),
        ("is_extended", flag("29-bit identifier [-]")),
        ("is_error", flag("Error frame [-]")),
        ("dlc", integer("Data length code [B]", 0, Some(15))),
        (
            "data",
            json!({
                "type": "array",
                "description": "Payload, 8 bytes (past dlc as on the bus or zero) [-]",
                "items": {"type": "integer", "minimum": 0, "maximum": 255},
                "minItems": 8,
                "maxItems": 8,
            }),
        ),
        (
            "interface",
            json!({"type": "string", "description": "The CAN interface [-]"}),
        ),
        (
            "direction",
            json!({"type": "string", "enum": ["rx", "tx"],
                   "description": "Received or sent by the daemon [-]"}),
        ),
        ("time_ns", time_ns()),
    ];
    root(
        CAN_FRAME_SCHEMA,
        object(
            "A raw CAN frame: the fields of ROS can_msgs/Frame plus interface, direction and \
             the daemon's monotonic time",
            properties,
        ),
    )
}

/// The schema of `/events`: `foxglove.Log` plus `severity` and `time_ns`.
pub fn event_schema() -> Value {
    let timestamp = object(
        "Monotonic time since the daemon started (as the log time)",
        vec![
            ("sec", integer("Seconds [s]", 0, None)),
            (
                "nsec",
                integer("Nanoseconds within the second [ns]", 0, Some(999_999_999)),
            ),
        ],
    );
    let string = |d: &str| json!({"type": "string", "description": d});
    let properties = vec![
        ("timestamp", timestamp),
        (
            "level",
            json!({"type": "integer", "enum": [1, 2, 3, 4, 5],
                   "description": "foxglove.Log level: 1 DEBUG, 2 INFO, 3 WARNING, 4 ERROR, \
                                   5 FATAL (severity critical) [-]"}),
        ),
        ("message", string("Human-readable text [-]")),
        (
            "name",
            string("Kind of event, e.g. alarm.<channel> or log.dropped [-]"),
        ),
        ("file", string("Source file (empty) [-]")),
        ("line", integer("Source line (0) [-]", 0, None)),
        (
            "severity",
            json!({"type": "string", "enum": ["debug", "info", "warning", "error", "critical"],
                   "description": "Severity [-]"}),
        ),
        ("time_ns", time_ns()),
    ];
    root(
        EVENT_SCHEMA,
        object(
            "A daemon event (alarm raised or cleared, state change, dropped log records) in \
             the layout of foxglove.Log",
            properties,
        ),
    )
}

/// Per numeric topic: the field kinds and the encoded `,"name":` keys.
pub struct NumbersLayout {
    fields: Vec<(FieldKind, Vec<u8>)>,
}

impl NumbersLayout {
    /// The layout of `spec`.
    pub fn new(spec: &TopicSpec) -> Self {
        let fields = spec
            .fields
            .iter()
            .map(|(name, kind, _)| {
                let mut key = b",".to_vec();
                push_str(&mut key, name);
                key.push(b':');
                (*kind, key)
            })
            .collect();
        Self { fields }
    }

    /// Number of fields.
    pub fn len(&self) -> usize {
        self.fields.len()
    }

    /// Encodes `record` into `buf` (cleared first); `false` (and nothing useful in `buf`) when
    /// its value count does not match.
    pub fn encode(&self, record: &NumbersRecord, buf: &mut Vec<u8>) -> bool {
        buf.clear();
        let Some(values) = record.values.get(..record.len) else {
            return false;
        };
        if values.len() != self.fields.len() {
            return false;
        }
        write!(
            buf,
            "{{\"time_ns\":{},\"sample\":{}",
            record.time_ns, record.sample
        )
        .ok();
        for ((kind, key), value) in self.fields.iter().zip(values) {
            buf.extend_from_slice(key);
            match kind {
                FieldKind::Number => push_f64(buf, *value),
                FieldKind::Integer => push_integer(buf, *value),
                FieldKind::Bool => push_bool(buf, *value),
            }
        }
        buf.push(b'}');
        true
    }
}

/// Encodes a frame into `buf` (cleared first).
pub fn encode_frame(frame: &FrameRecord, interface_json: &str, buf: &mut Vec<u8>) {
    buf.clear();
    let f = &frame.frame;
    let d = f.data;
    write!(
        buf,
        "{{\"header\":{{\"stamp\":{{\"sec\":{},\"nanosec\":{}}},\"frame_id\":{interface_json}}},\
         \"id\":{},\"is_rtr\":{},\"is_extended\":{},\"is_error\":{},\"dlc\":{},\
         \"data\":[{},{},{},{},{},{},{},{}],\"interface\":{interface_json},\"direction\":\"{}\",\
         \"time_ns\":{}}}",
        frame.wall_time_ns / 1_000_000_000,
        frame.wall_time_ns % 1_000_000_000,
        f.id,
        f.rtr,
        f.extended,
        f.error,
        f.len,
        d[0],
        d[1],
        d[2],
        d[3],
        d[4],
        d[5],
        d[6],
        d[7],
        if frame.rx { "rx" } else { "tx" },
        frame.time_ns,
    )
    .ok();
}

/// Encodes an event into `buf` (cleared first).
pub fn encode_event(
    time_ns: u64,
    severity: Severity,
    name: &str,
    message: &str,
    buf: &mut Vec<u8>,
) {
    buf.clear();
    write!(
        buf,
        "{{\"timestamp\":{{\"sec\":{},\"nsec\":{}}},\"level\":{},\"message\":",
        time_ns / 1_000_000_000,
        time_ns % 1_000_000_000,
        severity.foxglove_level(),
    )
    .ok();
    push_str(buf, message);
    buf.extend_from_slice(b",\"name\":");
    push_str(buf, name);
    write!(
        buf,
        ",\"file\":\"\",\"line\":0,\"severity\":\"{}\",\"time_ns\":{}}}",
        severity.as_str(),
        time_ns
    )
    .ok();
}

/// A JSON string (escaped).
pub fn push_str(buf: &mut Vec<u8>, s: &str) {
    if serde_json::to_writer(&mut *buf, s).is_err() {
        // Writing a string into a Vec cannot fail; keep the JSON valid regardless.
        buf.extend_from_slice(b"\"\"");
    }
}

fn push_f64(buf: &mut Vec<u8>, v: f64) {
    if v.is_finite() && serde_json::to_writer(&mut *buf, &v).is_ok() {
        return;
    }
    buf.extend_from_slice(b"null");
}

/// Largest integer an f64 holds exactly.
const MAX_EXACT: f64 = 9_007_199_254_740_992.0;

fn push_integer(buf: &mut Vec<u8>, v: f64) {
    if v.is_finite() && v.fract() == 0.0 && v.abs() <= MAX_EXACT {
        // In range and integral: the conversion is exact.
        #[allow(clippy::cast_possible_truncation)]
        let i = v as i64;
        write!(buf, "{i}").ok();
    } else {
        buf.extend_from_slice(b"null");
    }
}

fn push_bool(buf: &mut Vec<u8>, v: f64) {
    let text: &[u8] = if v.is_nan() {
        b"null"
    } else if v != 0.0 {
        b"true"
    } else {
        b"false"
    };
    buf.extend_from_slice(text);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcap_log::TopicId;

    fn spec() -> TopicSpec {
        TopicSpec {
            topic: "/t".to_string(),
            schema_name: "fdid.T".to_string(),
            description: "test".to_string(),
            fields: vec![
                ("x".to_string(), FieldKind::Number, "X [m]".to_string()),
                ("n".to_string(), FieldKind::Integer, "N [-]".to_string()),
                ("b".to_string(), FieldKind::Bool, "B [-]".to_string()),
                (
                    "q\"uote".to_string(),
                    FieldKind::Number,
                    "Q [s]".to_string(),
                ),
            ],
        }
    }

    #[test]
    fn numbers_with_non_finite_values_are_valid_json() {
        let layout = NumbersLayout::new(&spec());
        let mut buf = Vec::new();
        let cases = [
            (
                [1.5, 3.0, 1.0, f64::NAN],
                r#"{"time_ns":7,"sample":2,"x":1.5,"n":3,"b":true,"q\"uote":null}"#,
            ),
            (
                [f64::INFINITY, 2.5, 0.0, -0.0],
                r#"{"time_ns":7,"sample":2,"x":null,"n":null,"b":false,"q\"uote":-0.0}"#,
            ),
            (
                [f64::NEG_INFINITY, 1e300, f64::NAN, 1e-300],
                r#"{"time_ns":7,"sample":2,"x":null,"n":null,"b":null,"q\"uote":1e-300}"#,
            ),
        ];
        for (values, expected) in cases {
            let r = NumbersRecord::new(TopicId(0), 7, 2, &values);
            assert!(layout.encode(&r, &mut buf));
            assert_eq!(String::from_utf8_lossy(&buf), expected);
            let parsed: Result<Value, _> = serde_json::from_slice(&buf);
            assert!(parsed.is_ok());
        }
        let short = NumbersRecord::new(TopicId(0), 7, 2, &[1.0]);
        assert!(!layout.encode(&short, &mut buf));
        let mut long = NumbersRecord::new(TopicId(0), 7, 2, &[1.0; 4]);
        long.len = 99;
        assert!(!layout.encode(&long, &mut buf));
    }

    #[test]
    fn frames_and_events_parse() {
        let frame = FrameRecord {
            time_ns: 5,
            wall_time_ns: 1_700_000_000_123_456_789,
            rx: false,
            frame: fdid_can::Frame::new(0x123, &[1, 2, 3, 4, 5, 6, 7, 255]),
        };
        let mut buf = Vec::new();
        encode_frame(&frame, "\"vcan0\"", &mut buf);
        let v: Value = serde_json::from_slice(&buf).unwrap();
        assert_eq!(v["header"]["stamp"]["sec"], 1_700_000_000);
        assert_eq!(v["header"]["stamp"]["nanosec"], 123_456_789);
        assert_eq!(v["data"][7], 255);
        assert_eq!(v["direction"], "tx");
        encode_event(
            3_000_000_001,
            Severity::Critical,
            "a.b",
            "line\n\"x\"",
            &mut buf,
        );
        let v: Value = serde_json::from_slice(&buf).unwrap();
        assert_eq!(v["level"], 5);
        assert_eq!(v["timestamp"]["nsec"], 1);
        assert_eq!(v["message"], "line\n\"x\"");
        assert_eq!(v["severity"], "critical");
    }
}
