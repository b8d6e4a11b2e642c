//! The ros2msg schemas of the log's topics and the CDR encoding of its messages into a reused
//! buffer ([`logformat`], the encoding of every MCAP file the project writes).

use logformat::{CdrWriter, FieldType, MessageDef};

use super::{FieldKind, FrameRecord, NumbersRecord, Severity, TopicSpec};

/// Schema name of `/can/rx` and `/can/tx`.
pub const CAN_FRAME_SCHEMA: &str = "fdid/msg/CanFrame";
/// Schema name of `/events`.
pub const EVENT_SCHEMA: &str = "fdid/msg/Event";
/// Payload bytes of a frame message (a CAN FD frame's most; a classic frame's are zero past 8).
pub const FRAME_DATA_LEN: usize = fdid_can::FD_MAX_LEN;
/// What an integer field holds when the value sent was not an integer (NaN, infinite,
/// fractional or out of range): `int64`'s least value, read back as NaN.
pub const NOT_AN_INTEGER: i64 = i64::MIN;

// No message carries its time: it is the message's log (and publish) time, the daemon's
// monotonic time since it started (dropping the copy saved 9 MB/h, 3.6 %).

/// The message definition of a numeric topic: `sample`, then one field per value (`Number`
/// float64, `Bool` bool, `Integer` int64).
pub fn numbers_def(spec: &TopicSpec) -> MessageDef {
    let description = format!(
        "{}\nThe time is the message's log time (the daemon's monotonic time since it started); \
         an integer field holds {NOT_AN_INTEGER} when the value was not an integer (NaN, \
         infinite, fractional or beyond int64).",
        spec.description
    );
    let mut def = MessageDef::new(&spec.schema_name, &description).field(
        "sample",
        FieldType::Uint64,
        "Sample (tick) number [1]",
    );
    for (name, kind, description) in &spec.fields {
        let ty = match kind {
            FieldKind::Number => FieldType::Float64,
            FieldKind::Integer => FieldType::Int64,
            FieldKind::Bool => FieldType::Bool,
        };
        def = def.field(name, ty, description);
    }
    def
}

/// The message definition of `/can/rx` and `/can/tx`: every field of [`fdid_can::Frame`], flat.
pub fn frame_def() -> MessageDef {
    MessageDef::new(
        CAN_FRAME_SCHEMA,
        "A raw CAN frame the daemon received (/can/rx) or sent (/can/tx) on the log's interface \
         (the `interface` of the file's fdid.log metadata); its time is the message's log time, \
         the daemon's monotonic time since it started when it handled the frame (the file's \
         clock_origin_unix_ns metadata plus it is the wall-clock time)",
    )
    .field(
        "id",
        FieldType::Uint32,
        "CAN identifier (11 or 29 bits; an error frame's error class bits) [1]",
    )
    .field("is_extended", FieldType::Bool, "29-bit identifier [1]")
    .field("is_rtr", FieldType::Bool, "Remote transmission request [1]")
    .field("is_error", FieldType::Bool, "Error frame [1]")
    .field("is_fd", FieldType::Bool, "CAN FD frame [1]")
    .field("brs", FieldType::Bool, "CAN FD bit-rate switch [1]")
    .field("esi", FieldType::Bool, "CAN FD error state indicator [1]")
    .field(
        "len",
        FieldType::Uint8,
        "Payload length (0-8 classic, up to 64 CAN FD) [B]",
    )
    .array(
        "data",
        FieldType::Uint8,
        FRAME_DATA_LEN,
        "Payload, the first len bytes valid (the rest as given, zero for a frame built from \
         its payload) [1]",
    )
}

/// The message definition of `/events`.
pub fn event_def() -> MessageDef {
    MessageDef::new(
        EVENT_SCHEMA,
        "A daemon event: an alarm raised or cleared, a state change, dropped log records; its \
         time is the message's log time",
    )
    .constant("DEBUG", Severity::Debug.level(), "Diagnostic detail")
    .constant("INFO", Severity::Info.level(), "Normal event")
    .constant("WARNING", Severity::Warning.level(), "Recoverable problem")
    .constant("ERROR", Severity::Error.level(), "A failure worked around")
    .constant(
        "FATAL",
        Severity::Critical.level(),
        "A failure that needs a person",
    )
    .field(
        "level",
        FieldType::Uint8,
        "Severity, one of the constants [1]",
    )
    .field(
        "name",
        FieldType::String,
        "Kind of event, e.g. alarm, diagnosis, state, log.dropped [1]",
    )
    .field("message", FieldType::String, "Human-readable text [1]")
}

/// Encodes a numeric record in the order of its topic's fields.
pub struct NumbersLayout {
    kinds: Vec<FieldKind>,
}

impl NumbersLayout {
    /// The layout of `spec`.
    pub fn new(spec: &TopicSpec) -> Self {
        Self {
            kinds: spec.fields.iter().map(|(_, kind, _)| *kind).collect(),
        }
    }

    /// Number of fields.
    pub fn len(&self) -> usize {
        self.kinds.len()
    }

    /// Encodes `record` into `w` (restarted first); `false` (and nothing useful in `w`) when
    /// its value count does not match.
    pub fn encode(&self, record: &NumbersRecord, w: &mut CdrWriter) -> bool {
        let Some(values) = record.values.get(..record.len) else {
            return false;
        };
        if values.len() != self.kinds.len() {
            return false;
        }
        w.start().u64(record.sample);
        for (kind, &value) in self.kinds.iter().zip(values) {
            match kind {
                FieldKind::Number => w.f64(value),
                FieldKind::Integer => w.i64(integer(value)),
                FieldKind::Bool => w.bool(value != 0.0 && !value.is_nan()),
            };
        }
        true
    }
}

/// 2^63 as f64: the first value past `i64`.
const TWO_POW_63: f64 = 9_223_372_036_854_775_808.0;

/// `value` as an integer, [`NOT_AN_INTEGER`] when it is not one within `int64`.
fn integer(value: f64) -> i64 {
    if value.is_finite() && value.fract() == 0.0 && (-TWO_POW_63..TWO_POW_63).contains(&value) {
        // Integral and within range: the conversion is exact.
        #[allow(clippy::cast_possible_truncation)]
        let i = value as i64;
        i
    } else {
        NOT_AN_INTEGER
    }
}

/// Encodes a frame into `w` (restarted first).
pub fn encode_frame(record: &FrameRecord, w: &mut CdrWriter) {
    let f = &record.frame;
    w.start()
        .u32(f.id)
        .bool(f.extended)
        .bool(f.rtr)
        .bool(f.error)
        .bool(f.fd)
        .bool(f.brs)
        .bool(f.esi)
        .u8(f.len);
    for &b in &f.data {
        w.u8(b);
    }
}

/// Encodes an event into `w` (restarted first).
pub fn encode_event(severity: Severity, name: &str, message: &str, w: &mut CdrWriter) {
    w.start().u8(severity.level()).string(name).string(message);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn integers_outside_int64_or_not_integral_are_marked() {
        assert_eq!(integer(3.0), 3);
        assert_eq!(integer(-2.0), -2);
        assert_eq!(integer(2.5), NOT_AN_INTEGER);
        assert_eq!(integer(f64::NAN), NOT_AN_INTEGER);
        assert_eq!(integer(f64::INFINITY), NOT_AN_INTEGER);
        assert_eq!(integer(TWO_POW_63), NOT_AN_INTEGER);
        assert_eq!(integer(1e18), 1_000_000_000_000_000_000);
    }

    #[test]
    fn schemas_are_valid_ros2msg_and_frames_have_a_fixed_layout() {
        for def in [frame_def(), event_def()] {
            def.validate().unwrap();
            assert_eq!(
                MessageDef::parse(&def.name, &def.schema_text()).unwrap(),
                def
            );
        }
        assert_eq!(frame_def().layout().unwrap().size(), 4 + 7 + 64);
        let mut w = CdrWriter::default();
        encode_frame(
            &FrameRecord {
                time_ns: 1,
                rx: true,
                frame: fdid_can::Frame::new(0x123, &[1, 2]),
            },
            &mut w,
        );
        assert_eq!(w.bytes().len(), 4 + frame_def().layout().unwrap().size());
    }
}
