//! Unit tests of the codec: bit layouts worked out by hand, rounding, range checks, counter
//! and checksum, frame lengths, and load errors.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use fdid_dbc::{Dbc, DbcError, DecodeError, EncodeError, crc8_sae_j1850};

const HEADER: &str = r#"VERSION ""

NS_ :

BS_:

BU_: A B

"#;

const ROLE_DEFS: &str = r#"
BA_DEF_ SG_  "FdidRole" ENUM  "none","counter","checksum";
BA_DEF_DEF_  "FdidRole" "none";
"#;

fn dbc(body: &str) -> Dbc {
    let text = format!("{HEADER}{body}");
    match Dbc::parse(&text, "test.dbc") {
        Ok(d) => d,
        Err(e) => panic!("{e}\n{text}"),
    }
}

fn dbc_err(body: &str) -> DbcError {
    match Dbc::parse(&format!("{HEADER}{body}"), "test.dbc") {
        Ok(_) => panic!("accepted:\n{body}"),
        Err(e) => e,
    }
}

#[test]
fn crc8_sae_j1850_check_values() {
    // The catalogued check value of CRC-8/SAE-J1850 (reveng catalogue) and the empty input.
    assert_eq!(crc8_sae_j1850(b"123456789"), 0x4B);
    assert_eq!(crc8_sae_j1850(b""), 0x00);
}

#[test]
fn hand_worked_layouts() {
    let d = dbc(r#"BO_ 16 M: 4 A
 SG_ big16 : 7|16@0+ (1,0) [0|0] "" B
 SG_ intel8 : 20|8@1+ (1,0) [0|0] "" B
 SG_ big4 : 31|4@0+ (1,0) [0|0] "" B
"#);
    let m = d.message("M").expect("message M");
    let mut frame = [0u8; 8];
    let n = m.encode(&[f64::from(0x1234), f64::from(0xAB), 9.0], 0, &mut frame);
    assert_eq!(n, Ok(4));
    // big16: byte 0 = 0x12, byte 1 = 0x34. intel8 from bit 20: byte 2 high nibble = 0xB,
    // byte 3 low nibble = 0xA. big4 from bit 31 (MSB of byte 3): byte 3 high nibble = 9.
    assert_eq!(frame, [0x12, 0x34, 0xB0, 0x9A, 0, 0, 0, 0]);
    let mut out = [0.0; 3];
    m.decode(&frame[..4], &mut out).expect("decode");
    assert_eq!(out, [f64::from(0x1234), f64::from(0xAB), 9.0]);

    let d = dbc(r#"BO_ 17 N: 2 A
 SG_ mot : 4|8@0+ (1,0) [0|0] "" B
"#);
    let m = d.message("N").expect("message N");
    m.encode(&[f64::from(0xAB)], 0, &mut frame).expect("encode");
    // 0xAB = 1010_1011: bits 4..0 of byte 0 = 10101, bits 7..5 of byte 1 = 011.
    assert_eq!(frame[..2], [0x15, 0x60]);
}

#[test]
fn signed_factor_offset() {
    let d = dbc(r#"BO_ 18 S: 8 A
 SG_ s8 : 0|8@1- (0.5,10) [0|0] "x" B
 SG_ s12m : 15|12@0- (-2,0) [0|0] "x" B
"#);
    let m = d.message("S").expect("message S");
    let mut out = [0.0; 2];
    // s8 raw 0xFF = -1 -> 9.5; s12m raw 0x800 = -2048 -> 4096.
    m.decode(&[0xFF, 0x80, 0x00, 0, 0, 0, 0, 0], &mut out)
        .expect("decode");
    assert_eq!(out, [9.5, 4096.0]);
    let s = &m.signals()[0];
    assert_eq!(
        (s.min, s.max, s.step()),
        (-128.0 * 0.5 + 10.0, 127.0 * 0.5 + 10.0, 0.5)
    );
    let s = &m.signals()[1];
    assert_eq!((s.min, s.max, s.step()), (-4094.0, 4096.0, 2.0));
}

#[test]
fn rounds_to_nearest_step_not_truncates() {
    let d = dbc(r#"BO_ 19 R: 1 A
 SG_ q : 0|8@1- (0.25,0) [-10|10] "" B
"#);
    let m = d.message("R").expect("message R");
    let mut frame = [0u8; 8];
    let raw = |v: f64, frame: &mut [u8; 8]| {
        m.encode(&[v], 0, frame).expect("encode");
        frame[0] as i8
    };
    assert_eq!(raw(0.13, &mut frame), 1); // 0.52 steps: truncation would give 0
    assert_eq!(raw(0.12, &mut frame), 0);
    assert_eq!(raw(-0.13, &mut frame), -1);
    assert_eq!(raw(0.125, &mut frame), 1); // a half step rounds away from zero
    assert_eq!(raw(-0.125, &mut frame), -1);
    assert_eq!(raw(2.37, &mut frame), 9); // 9.48 steps
    assert_eq!(raw(10.0, &mut frame), 40);
}

#[test]
fn range_and_input_errors() {
    let d = dbc(r#"BO_ 20 R: 2 A
 SG_ a : 0|8@1+ (0.1,0) [0|20] "m" B
 SG_ b : 8|8@1+ (1,0) [0|300] "" B
"#);
    let m = d.message("R").expect("message R");
    let mut frame = [0u8; 8];
    assert_eq!(
        m.encode(&[20.01, 0.0], 0, &mut frame),
        Err(EncodeError::OutOfRange {
            signal: "a".into(),
            value: 20.01,
            min: 0.0,
            max: 20.0
        })
    );
    assert!(matches!(
        m.encode(&[-0.01, 0.0], 0, &mut frame),
        Err(EncodeError::OutOfRange { .. })
    ));
    // The DBC's [0|300] is narrowed to what 8 bits hold.
    assert_eq!(m.signals()[1].max, 255.0);
    assert!(matches!(
        m.encode(&[1.0, 256.0], 0, &mut frame),
        Err(EncodeError::OutOfRange { max, .. }) if max == 255.0
    ));
    assert_eq!(m.encode(&[20.0, 255.0], 0, &mut frame), Ok(2));
    assert_eq!(frame[..2], [200, 255]);
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        assert_eq!(
            m.encode(&[bad, 0.0], 0, &mut frame),
            Err(EncodeError::NonFinite { signal: "a".into() })
        );
    }
    assert_eq!(
        m.encode(&[1.0], 0, &mut frame),
        Err(EncodeError::WrongInputLength)
    );
    let mut out = [0.0; 3];
    assert_eq!(
        m.decode(&frame[..2], &mut out),
        Err(DecodeError::WrongOutputLength)
    );
}

fn with_roles(id: u32) -> String {
    format!(
        r#"BO_ {id} C: 8 A
 SG_ v : 0|16@1- (0.01,0) [-300|300] "deg" B
 SG_ ctr : 48|4@1+ (1,0) [0|15] "" B
 SG_ crc : 56|8@1+ (1,0) [0|255] "" B
{ROLE_DEFS}BA_ "FdidRole" SG_ {id} ctr 1;
BA_ "FdidRole" SG_ {id} crc 2;
"#
    )
}

#[test]
fn counter_and_checksum() {
    let d = dbc(&with_roles(0x123));
    let m = d.message("C").expect("message C");
    assert_eq!((m.counter_index(), m.checksum_index()), (Some(1), Some(2)));
    let mut frame = [0u8; 8];
    // The counter and checksum entries of the input are ignored.
    m.encode(&[-1.5, 99.0, 7.0], 21, &mut frame)
        .expect("encode");
    assert_eq!(frame[6], 21 % 16);
    let mut crc_input = vec![0x23u8];
    crc_input.extend_from_slice(&frame[..7]);
    assert_eq!(frame[7], crc8_sae_j1850(&crc_input));
    let mut out = [0.0; 3];
    let decoded = m.decode(&frame, &mut out).expect("decode");
    assert_eq!(decoded.counter, Some(5));
    assert_eq!(out, [-1.5, 5.0, f64::from(frame[7])]);

    // Every single-bit error in the frame is caught.
    for bit in 0..64 {
        let mut bad = frame;
        bad[bit / 8] ^= 1 << (bit % 8);
        assert!(
            matches!(
                m.decode(&bad, &mut out),
                Err(DecodeError::BadChecksum { .. })
            ),
            "bit {bit}"
        );
    }
    let mut bad = frame;
    bad[7] ^= 0x01;
    assert_eq!(
        m.decode(&bad, &mut out),
        Err(DecodeError::BadChecksum {
            expected: frame[7],
            got: bad[7]
        })
    );
    // The ID's low byte is covered: the same payload under another ID fails.
    let other = dbc(&with_roles(0x124));
    assert!(matches!(
        other.message("C").expect("C").decode(&frame, &mut out),
        Err(DecodeError::BadChecksum { .. })
    ));
}

#[test]
fn wrong_frame_length() {
    let d = dbc(&with_roles(0x10));
    let m = d.message("C").expect("message C");
    let mut frame = [0u8; 8];
    m.encode(&[0.0, 0.0, 0.0], 0, &mut frame).expect("encode");
    let mut out = [0.0; 3];
    for len in [0, 1, 7] {
        assert_eq!(
            m.decode(&frame[..len], &mut out),
            Err(DecodeError::WrongLength {
                expected: 8,
                got: len
            })
        );
    }
    let long = [0u8; 9];
    assert_eq!(
        m.decode(&long, &mut out),
        Err(DecodeError::WrongLength {
            expected: 8,
            got: 9
        })
    );
}

#[test]
fn lookup_by_id_and_cycle_time() {
    let d = dbc(r#"BO_ 256 Std: 8 A
 SG_ a : 0|8@1+ (1,0) [0|0] "" B

BO_ 2147483904 Ext: 8 A
 SG_ b : 0|8@1+ (1,0) [0|0] "" B

BA_DEF_ BO_  "GenMsgCycleTime" INT 0 65535;
BA_DEF_DEF_  "GenMsgCycleTime" 0;
BA_ "GenMsgCycleTime" BO_ 256 20;
"#);
    let std = d.message_by_id(256, false).expect("standard 0x100");
    let ext = d.message_by_id(256, true).expect("extended 0x100");
    assert_eq!(
        (std.name.as_str(), std.extended, std.cycle_time_ms),
        ("Std", false, Some(20))
    );
    assert_eq!(
        (ext.name.as_str(), ext.extended, ext.cycle_time_ms),
        ("Ext", true, None)
    );
    assert!(d.message_by_id(257, false).is_none());
    assert!(d.message_by_id(u32::MAX, true).is_none());
    assert_eq!(std.signal_index("a"), Some(0));
    assert_eq!(std.signal_index("b"), None);
}

fn invalid_what(body: &str) -> (Option<usize>, String) {
    match dbc_err(body) {
        DbcError::Invalid { file, line, what } => {
            assert_eq!(file, "test.dbc");
            (line, what)
        }
        other => panic!("expected Invalid, got {other}"),
    }
}

#[test]
fn rejects_unsupported_and_invalid_layouts() {
    // HEADER has 8 lines; the BO_ line is line 9, its first SG_ line 10.
    let (line, what) = invalid_what(
        "BO_ 1 M: 2 A\n SG_ a : 0|8@1+ (1,0) [0|0] \"\" B\n SG_ b : 4|8@1+ (1,0) [0|0] \"\" B\n",
    );
    assert_eq!(line, Some(11));
    assert!(
        what.contains("signal b") && what.contains("overlaps"),
        "{what}"
    );

    let (line, what) = invalid_what("BO_ 1 M: 2 A\n SG_ a : 10|8@1+ (1,0) [0|0] \"\" B\n");
    assert_eq!(line, Some(10));
    assert!(what.contains("outside"), "{what}");

    for start in ["4294967295", "18446744073709551615"] {
        for order in ["1", "0"] {
            let (_, what) = invalid_what(&format!(
                "BO_ 1 M: 8 A\n SG_ a : {start}|8@{order}+ (1,0) [0|0] \"\" B\n"
            ));
            assert!(what.contains("signal a"), "{what}");
        }
    }

    // Motorola from bit 3: 4 bits in byte 0, the rest in byte 1, which a 1-byte frame lacks.
    let (_, what) = invalid_what("BO_ 1 M: 1 A\n SG_ a : 3|8@0+ (1,0) [0|0] \"\" B\n");
    assert!(what.contains("signal a"), "{what}");
    assert!(
        Dbc::parse(
            &format!("{HEADER}BO_ 1 M: 2 A\n SG_ a : 3|12@0+ (1,0) [0|0] \"\" B\n"),
            "t"
        )
        .is_ok()
    );

    let (line, what) = invalid_what("BO_ 1 M: 64 A\n SG_ a : 0|8@1+ (1,0) [0|0] \"\" B\n");
    assert_eq!(line, Some(9));
    assert!(what.contains("at most 8"), "{what}");

    let (_, what) = invalid_what(
        "BO_ 1 M: 8 A\n SG_ sel M : 0|8@1+ (1,0) [0|0] \"\" B\n SG_ x m1 : 8|8@1+ (1,0) [0|0] \"\" B\n",
    );
    assert!(what.contains("multiplexed"), "{what}");

    let (_, what) = invalid_what("BO_ 1 M: 8 A\n SG_ a : 0|8@1+ (0,0) [0|0] \"\" B\n");
    assert!(what.contains("factor"), "{what}");

    let (_, what) = invalid_what(
        "BO_ 1 M: 8 A\n SG_ a : 0|8@1+ (1,0) [0|0] \"\" B\nBO_ 1 N: 8 A\n SG_ b : 0|8@1+ (1,0) [0|0] \"\" B\n",
    );
    assert!(what.contains("two messages with ID 0x1"), "{what}");

    let (_, what) = invalid_what(&format!(
        "BO_ 1 M: 8 A\n SG_ a : 4|8@1+ (1,0) [0|0] \"\" B\n{ROLE_DEFS}BA_ \"FdidRole\" SG_ 1 a 2;\n"
    ));
    assert!(
        what.contains("checksum must fill exactly one byte"),
        "{what}"
    );

    let (_, what) = invalid_what(&format!(
        "BO_ 1 M: 8 A\n SG_ a : 0|12@1+ (1,0) [0|0] \"\" B\n{ROLE_DEFS}BA_ \"FdidRole\" SG_ 1 a 1;\n"
    ));
    assert!(what.contains("counter must be"), "{what}");

    let (_, what) = invalid_what(&format!(
        "BO_ 1 M: 8 A\n SG_ a : 0|8@1+ (1,0) [0|0] \"\" B\n{ROLE_DEFS}BA_ \"FdidRole\" SG_ 1 a 7;\n"
    ));
    assert!(what.contains("none of"), "{what}");

    let (_, what) = invalid_what("BO_ 1 M: 8 A\n SG_ a : 0|8@1+ (1,0) [300|400] \"\" B\n");
    assert!(what.contains("outside what the field holds"), "{what}");
}

#[test]
fn syntax_error_names_file_and_line() {
    let text = format!("{HEADER}BO_ 1 M: 8 A\n SG_ a : 0|8@1+ (1,0) [0|0] \"\" B\nBO_ x broken\n");
    match Dbc::parse(&text, "broken.dbc") {
        Err(e @ DbcError::Syntax { .. }) => {
            let DbcError::Syntax { ref file, line, .. } = e else {
                unreachable!()
            };
            assert_eq!(file, "broken.dbc");
            assert_eq!(line, Some(11), "{e}");
            assert!(e.to_string().starts_with("broken.dbc:11:"), "{e}");
        }
        other => panic!("expected a syntax error, got {other:?}"),
    }
}

#[test]
fn load_names_the_file() {
    let path = std::path::Path::new("/nonexistent/dir/missing.dbc");
    match Dbc::load(path) {
        Err(e @ DbcError::Read { .. }) => {
            assert!(
                e.to_string().contains("/nonexistent/dir/missing.dbc"),
                "{e}"
            )
        }
        other => panic!("expected a read error, got {other:?}"),
    }
}
