//! The CDR writer, the schema text and the layout agree with each other and with the CDR rules
//! (alignment counted after the 4-byte header; strings with a count that includes the NUL).

use logformat::{CdrReader, CdrWriter, DecodeError, FieldType, MessageDef};

fn def() -> MessageDef {
    MessageDef::new(
        "test/msg/Mixed",
        "A message of every supported type\nsecond line",
    )
    .constant("FULL_LOAD", 1, "Full load")
    .field("flag", FieldType::Bool, "a bool")
    .field("x", FieldType::Float64, "a float [m]")
    .field("mode", FieldType::Uint8, "an enumeration")
    .field("count", FieldType::Uint32, "a count")
    .array("pitch_deg", FieldType::Float64, 3, "per blade [deg]")
}

#[test]
fn bytes_follow_the_cdr_alignment_rules() {
    let mut w = CdrWriter::default();
    w.start()
        .bool(true)
        .f64(1.5)
        .u8(7)
        .u32(9)
        .f64s([1.0, 2.0, 3.0]);
    let mut expected = vec![0, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0];
    expected.extend_from_slice(&1.5_f64.to_le_bytes());
    expected.extend_from_slice(&[7, 0, 0, 0]);
    expected.extend_from_slice(&9_u32.to_le_bytes());
    for v in [1.0_f64, 2.0, 3.0] {
        expected.extend_from_slice(&v.to_le_bytes());
    }
    assert_eq!(w.bytes(), expected.as_slice());

    let layout = def().layout().unwrap();
    assert_eq!(layout.size(), expected.len() - 4);
    let body = &w.bytes()[4..];
    assert_eq!(layout.slot("flag").unwrap().bool(body, 0), Some(true));
    assert_eq!(layout.slot("x").unwrap().f64(body, 0), Some(1.5));
    assert_eq!(layout.slot("mode").unwrap().u8(body, 0), Some(7));
    let pitch = layout
        .require("pitch_deg", FieldType::Float64, Some(3))
        .unwrap();
    assert_eq!(pitch.f64(body, 2), Some(3.0));
    assert_eq!(pitch.f64(body, 3), None, "index past the array");
    assert_eq!(pitch.f64(&body[..body.len() - 1], 2), None, "short body");
    assert_eq!(layout.slot("x").unwrap().bool(body, 0), None, "wrong type");
    let err = layout.require("x", FieldType::Bool, None).unwrap_err();
    assert!(
        err.to_string().contains("`x` is float64, expected bool"),
        "{err}"
    );
    let err = layout.require("y", FieldType::Float64, None).unwrap_err();
    assert!(err.to_string().contains("no field `y`"), "{err}");
}

#[test]
fn strings_and_the_sequential_reader() {
    let mut w = CdrWriter::default();
    w.start().string("abc").f64(2.5).string("").bool(false);
    let mut expected = vec![0, 1, 0, 0, 4, 0, 0, 0, b'a', b'b', b'c', 0];
    expected.extend_from_slice(&2.5_f64.to_le_bytes());
    expected.extend_from_slice(&[1, 0, 0, 0, 0, 0]);
    assert_eq!(w.bytes(), expected.as_slice());

    let mut r = CdrReader::new(w.bytes()).unwrap();
    assert_eq!(r.string("a").unwrap(), "abc");
    assert_eq!(r.f64("b").unwrap(), 2.5);
    assert_eq!(r.string("c").unwrap(), "");
    assert!(!r.bool("d").unwrap());
    assert!(matches!(r.u8("e"), Err(DecodeError::Truncated { .. })));

    assert!(matches!(
        CdrReader::new(&[0, 0, 0, 0]),
        Err(DecodeError::Header { .. })
    ));
    assert!(matches!(
        CdrReader::new(&[0, 1]),
        Err(DecodeError::Header { .. })
    ));
    // A count running past the payload, and a string without its NUL.
    let mut r = CdrReader::new(&[0, 1, 0, 0, 9, 0, 0, 0, b'a']).unwrap();
    assert!(matches!(r.string("s"), Err(DecodeError::Truncated { .. })));
    let mut r = CdrReader::new(&[0, 1, 0, 0, 1, 0, 0, 0, b'a']).unwrap();
    assert!(matches!(r.string("s"), Err(DecodeError::BadString { .. })));

    let with_string = MessageDef::new("t/msg/S", "").field("s", FieldType::String, "");
    assert!(with_string.layout().is_err());
}

#[test]
fn schema_text_parses_back() {
    let def = def();
    def.validate().unwrap();
    let text = def.schema_text();
    assert!(text.starts_with("# A message of every supported type\n# second line\n"));
    assert!(text.contains("uint8 FULL_LOAD=1  # Full load\n"), "{text}");
    assert!(
        text.contains("float64[3] pitch_deg  # per blade [deg]\n"),
        "{text}"
    );
    let parsed = MessageDef::parse(&def.name, &text).unwrap();
    assert_eq!(parsed, def);
    // Nested definitions after a separator are ignored.
    let nested = format!(
        "{text}================================================================================\nMSG: x/Y\nfloat64 z\n"
    );
    assert_eq!(MessageDef::parse(&def.name, &nested).unwrap(), def);
}

#[test]
fn schema_errors_name_the_line() {
    let cases = [
        (
            "float64 a\nint16 b\n",
            "line 2",
            "type `int16` is not supported",
        ),
        ("float64[] a\n", "line 1", "only fixed-size arrays"),
        ("float64[x] a\n", "line 1", "bad array size"),
        ("float64\n", "line 1", "expected `TYPE NAME`"),
        (
            "float64 a 0.5\n",
            "line 1",
            "default values are not supported",
        ),
        ("float64 A\n", "line", "is not a field name"),
        ("float64 a\nfloat64 a\n", "line", "appears twice"),
        ("uint8 X=300\n", "line 1", "is not a uint8"),
    ];
    for (text, line, problem) in cases {
        let err = MessageDef::parse("t/msg/T", text).unwrap_err().to_string();
        assert!(err.contains("schema t/msg/T"), "{err}");
        assert!(err.contains(line), "{text:?}: {err}");
        assert!(err.contains(problem), "{text:?}: {err}");
    }
}

#[test]
fn appended_messages_align_each_from_its_own_header() {
    let mut w = CdrWriter::default();
    w.start().bool(true).f64(1.0);
    let first = w.bytes().to_vec();
    w.append().bool(true).f64(1.0);
    assert_eq!(
        w.bytes(),
        first.as_slice(),
        "same bytes as a message of its own"
    );
    assert_eq!(w.all_bytes().len(), 2 * first.len());
    assert_eq!(&w.all_bytes()[first.len()..], first.as_slice());
    w.clear();
    assert!(w.all_bytes().is_empty());
}

#[test]
fn sixty_four_bit_integers_align_to_eight_and_read_back() {
    let def = MessageDef::new("test/msg/Wide", "64-bit integers")
        .field("flag", FieldType::Bool, "a bool")
        .field("time_ns", FieldType::Uint64, "a time [ns]")
        .field("count", FieldType::Uint32, "a count")
        .field("offset", FieldType::Int64, "a signed count");
    let parsed = MessageDef::parse(&def.name, &def.schema_text()).unwrap();
    assert_eq!(parsed, def);
    let mut w = CdrWriter::default();
    w.start().bool(true).u64(u64::MAX - 1).u32(7).i64(i64::MIN);
    let mut expected = vec![0, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0, 0];
    expected.extend_from_slice(&(u64::MAX - 1).to_le_bytes());
    expected.extend_from_slice(&7_u32.to_le_bytes());
    expected.extend_from_slice(&[0; 4]);
    expected.extend_from_slice(&i64::MIN.to_le_bytes());
    assert_eq!(w.bytes(), expected.as_slice());

    let layout = def.layout().unwrap();
    assert_eq!(layout.size(), expected.len() - 4);
    let body = &w.bytes()[4..];
    assert_eq!(
        layout.slot("time_ns").unwrap().u64(body, 0),
        Some(u64::MAX - 1)
    );
    assert_eq!(layout.slot("count").unwrap().u32(body, 0), Some(7));
    assert_eq!(layout.slot("offset").unwrap().i64(body, 0), Some(i64::MIN));
    assert_eq!(
        layout.slot("offset").unwrap().u64(body, 0),
        None,
        "wrong type"
    );

    let mut r = CdrReader::new(w.bytes()).unwrap();
    assert!(r.bool("flag").unwrap());
    assert_eq!(r.u64("time_ns").unwrap(), u64::MAX - 1);
    assert_eq!(r.u32("count").unwrap(), 7);
    assert_eq!(r.i64("offset").unwrap(), i64::MIN);
    assert!(r.i64("past_the_end").is_err());
}
