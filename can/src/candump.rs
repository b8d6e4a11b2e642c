//! can-utils' candump log format (`candump -L`, `canplayer`, `synth generate --candump`): one
//! frame a line, `(seconds.fraction) <interface> <frame>`.
//!
//! | frame | line | note |
//! |---|---|---|
//! | classic data | `123#DEADBEEF` | 0–8 bytes as hex pairs |
//! | extended | `1ABCDEF0#01` | 8 digits, at most `1FFFFFFF` |
//! | remote | `123#R`, `123#R4` | the optional digit is the requested length (0–8) |
//! | CAN FD | `123##1` + hex | a flags digit (BRS = 1, ESI = 2; FDF = 4 is accepted), then 0–64 bytes (padded with zeros to the next CAN FD length, as the kernel does) |
//! | error | `20000004#000C000000000000` | 8 digits with `CAN_ERR_FLAG` (0x20000000) set: the class bits |
//!
//! The identifier's format is told by its number of digits, never by its value: 3 hex digits
//! are a standard identifier (at most `7FF`), 8 an extended one (`00000123#` is the extended
//! identifier 0x123). Reading ([`parse_line`], [`records`]) accepts 1 to 9 fraction digits
//! (nanoseconds), skips blank lines and lines starting with `#`, and names what is wrong with
//! any other line ([`Problem`]); it does not accept `candump -x`'s direction field nor the
//! `_dlc` suffix of classic frames with a raw DLC over 8. Writing ([`write`]) produces what
//! candump writes: 6 fraction digits (which canplayer accepts), upper-case hex.
//!
//! The reader is cross-tested against the `socketcan` crate's `dump` reader
//! (`tests/candump_socketcan.rs`), which reads the same lines (with exactly 6 fraction
//! digits) to the same frames.

use std::io::{self, Write};

use crate::frame::{CLASSIC_MAX_LEN, EXTENDED_ID_MASK, FD_MAX_LEN, Frame, STANDARD_ID_MASK};

/// `CAN_ERR_FLAG`: an 8-digit identifier with this bit is an error frame.
pub const ERROR_FLAG: u32 = 0x2000_0000;
/// The CAN FD flags digit: bit-rate switch.
const FLAG_BRS: u8 = 0x1;
/// The CAN FD flags digit: error state indicator.
const FLAG_ESI: u8 = 0x2;

/// One frame of a log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Record<'a> {
    /// Timestamp [ns] (the log's seconds since its epoch, usually the Unix epoch).
    pub time_ns: u64,
    /// The interface it was logged on.
    pub interface: &'a str,
    /// The frame.
    pub frame: Frame,
}

/// What is wrong with a candump line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum Problem {
    /// The line is not UTF-8 text.
    #[error("not UTF-8 text")]
    NotText,
    /// The timestamp is not `(seconds.fraction)`.
    #[error("expected a timestamp `(seconds.fraction)` first, e.g. `(12.345678)`")]
    Timestamp,
    /// Not three fields.
    #[error("expected three fields `(seconds.fraction) <interface> <ID>#<hex>`")]
    Fields,
    /// The identifier is neither 3 nor 8 hex digits in range.
    #[error(
        "expected an identifier of 3 hex digits (standard, at most 7FF) or 8 (extended, at most 1FFFFFFF; error frames 2xxxxxxx) before `#`"
    )]
    Identifier,
    /// The payload is not pairs of hex digits.
    #[error("expected the payload as pairs of hex digits after `#`")]
    Hex,
    /// More than 8 bytes in a classic frame.
    #[error("payload of {0} bytes: expected at most 8 (classic CAN; CAN FD is `ID##<flags><hex>`)")]
    TooLong(usize),
    /// More than 64 bytes in a CAN FD frame.
    #[error("CAN FD payload of {0} bytes: expected at most 64")]
    FdLength(usize),
    /// The CAN FD flags digit is missing or not hex.
    #[error("expected a CAN FD flags digit (0 to F) after `##`")]
    FdFlags,
    /// A remote frame's length is not one digit 0 to 8.
    #[error("expected a remote frame's length as one digit 0 to 8 after `#R`")]
    RemoteLength,
}

/// A line of a log that holds a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Line<'a> {
    /// Line number, from 1.
    pub number: usize,
    /// The line, trimmed.
    pub text: &'a str,
    /// Its frame.
    pub record: Record<'a>,
}

/// A line that cannot be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("line {line}: {problem}; the line is `{text}`")]
pub struct LineError {
    /// Line number, from 1.
    pub line: usize,
    /// What is wrong.
    pub problem: Problem,
    /// The line, trimmed (at most 80 characters).
    pub text: String,
}

/// The lines of a log that hold frames: blank lines and lines starting with `#` are skipped,
/// a bad line is an error (the iterator goes on after it).
pub fn records(text: &[u8]) -> impl Iterator<Item = Result<Line<'_>, LineError>> {
    text.split(|&b| b == b'\n')
        .enumerate()
        .filter_map(|(n, raw)| {
            let error = |problem| LineError {
                line: n + 1,
                problem,
                text: excerpt(&String::from_utf8_lossy(raw)),
            };
            let Ok(text) = std::str::from_utf8(raw) else {
                return Some(Err(error(Problem::NotText)));
            };
            let text = text.trim();
            if text.is_empty() || text.starts_with('#') {
                return None;
            }
            let line = parse_line(text).map(|record| Line {
                number: n + 1,
                text,
                record,
            });
            Some(line.map_err(error))
        })
}

/// A line as error messages quote it: trimmed, at most 80 characters.
#[must_use]
pub fn excerpt(line: &str) -> String {
    line.trim().chars().take(80).collect()
}

/// One line that is not blank nor a comment (surrounding white space is ignored).
///
/// # Errors
/// The [`Problem`] with the line.
pub fn parse_line(line: &str) -> Result<Record<'_>, Problem> {
    let rest = line.trim().strip_prefix('(').ok_or(Problem::Timestamp)?;
    let (stamp, rest) = rest.split_once(')').ok_or(Problem::Timestamp)?;
    let time_ns = parse_time(stamp).ok_or(Problem::Timestamp)?;
    let mut fields = rest.split_whitespace();
    let (Some(interface), Some(frame), None) = (fields.next(), fields.next(), fields.next()) else {
        return Err(Problem::Fields);
    };
    Ok(Record {
        time_ns,
        interface,
        frame: parse_frame(frame)?,
    })
}

/// `ID#…`, `ID##…`: the frame field.
fn parse_frame(text: &str) -> Result<Frame, Problem> {
    let (id, body) = text.split_once('#').ok_or(Problem::Identifier)?;
    let value = if id.bytes().all(|b| b.is_ascii_hexdigit()) {
        u32::from_str_radix(id, 16).ok()
    } else {
        None
    };
    let (id, extended, error) = match (id.len(), value) {
        (3, Some(v)) if v <= STANDARD_ID_MASK => (v, false, false),
        (8, Some(v)) if v <= EXTENDED_ID_MASK => (v, true, false),
        (8, Some(v)) if v & !EXTENDED_ID_MASK == ERROR_FLAG => (v & EXTENDED_ID_MASK, false, true),
        _ => return Err(Problem::Identifier),
    };
    if let Some(fd) = body.strip_prefix('#') {
        if error {
            return Err(Problem::Identifier);
        }
        let mut flags = fd.chars();
        let bits = flags
            .next()
            .and_then(|c| c.to_digit(16))
            .ok_or(Problem::FdFlags)?;
        let mut data = [0_u8; FD_MAX_LEN];
        let len = parse_hex(flags.as_str(), &mut data)?;
        if len > FD_MAX_LEN {
            return Err(Problem::FdLength(len));
        }
        let mut frame = Frame::fd(id, extended, data.get(..len).unwrap_or_default());
        // `bits ≤ 15`.
        frame.brs = bits as u8 & FLAG_BRS != 0;
        frame.esi = bits as u8 & FLAG_ESI != 0;
        return Ok(frame);
    }
    if let Some(len) = body.strip_prefix(['R', 'r']) {
        if error {
            return Err(Problem::Identifier);
        }
        let len = match len.as_bytes() {
            [] => 0,
            [d @ b'0'..=b'8'] => d - b'0',
            _ => return Err(Problem::RemoteLength),
        };
        return Ok(Frame::remote(id, extended, len));
    }
    let mut data = [0_u8; FD_MAX_LEN];
    let len = parse_hex(body, &mut data)?;
    if len > CLASSIC_MAX_LEN {
        return Err(Problem::TooLong(len));
    }
    let payload = data.get(..len).unwrap_or_default();
    Ok(if error {
        Frame::error_report(id, payload)
    } else {
        Frame::classic(id, extended, payload)
    })
}

/// Hex pairs into `out`; the number of bytes (which may exceed `out`'s length: only those
/// that fit are stored).
fn parse_hex(text: &str, out: &mut [u8]) -> Result<usize, Problem> {
    let bytes = text.as_bytes();
    if bytes.len() % 2 != 0 || !bytes.iter().all(u8::is_ascii_hexdigit) {
        return Err(Problem::Hex);
    }
    for (slot, pair) in out.iter_mut().zip(bytes.chunks_exact(2)) {
        let pair = std::str::from_utf8(pair).map_err(|_| Problem::Hex)?;
        *slot = u8::from_str_radix(pair, 16).map_err(|_| Problem::Hex)?;
    }
    Ok(bytes.len() / 2)
}

/// `seconds.fraction` (1 to 9 fraction digits) in nanoseconds.
fn parse_time(stamp: &str) -> Option<u64> {
    let (secs, frac) = stamp.split_once('.')?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if !digits(secs) || !digits(frac) || frac.len() > 9 {
        return None;
    }
    let secs: u64 = secs.parse().ok()?;
    // `frac.len() ≤ 9`.
    let frac_ns: u64 = frac.parse::<u64>().ok()? * 10_u64.pow(9 - frac.len() as u32);
    secs.checked_mul(1_000_000_000)?.checked_add(frac_ns)
}

/// Writes one line `(seconds.micros) interface frame\n` as candump does: the time rounded to
/// the microsecond, the identifier in 3 or 8 upper-case hex digits by the frame's format
/// (an error frame's with [`ERROR_FLAG`]), then `#` and the payload, `#R` and the length of a
/// remote frame (when not 0), or `##`, the flags digit and the payload of a CAN FD frame.
/// Allocates nothing (besides what `w` does).
///
/// # Errors
/// The stream's error.
pub fn write(w: &mut impl Write, time_ns: u64, interface: &str, frame: &Frame) -> io::Result<()> {
    let micros = time_ns / 1000 + u64::from(time_ns % 1000 >= 500);
    write!(
        w,
        "({}.{:06}) {interface} ",
        micros / 1_000_000,
        micros % 1_000_000
    )?;
    if frame.error {
        write!(w, "{:08X}#", (frame.id & EXTENDED_ID_MASK) | ERROR_FLAG)?;
    } else if frame.extended {
        write!(w, "{:08X}#", frame.id & EXTENDED_ID_MASK)?;
    } else {
        write!(w, "{:03X}#", frame.id & STANDARD_ID_MASK)?;
    }
    if frame.rtr && !frame.error {
        if frame.len > 0 {
            write!(w, "R{}", frame.len.min(8))?;
        } else {
            write!(w, "R")?;
        }
    } else {
        if frame.fd && !frame.error {
            let flags = (u8::from(frame.brs) * FLAG_BRS) | (u8::from(frame.esi) * FLAG_ESI);
            write!(w, "#{flags:X}")?;
        }
        for b in frame.payload() {
            write!(w, "{b:02X}")?;
        }
    }
    writeln!(w)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;

    fn line(time_ns: u64, frame: &Frame) -> String {
        let mut out = Vec::new();
        write(&mut out, time_ns, "can0", frame).unwrap();
        String::from_utf8(out).unwrap()
    }

    #[test]
    fn candump_times_in_nanoseconds() {
        assert_eq!(parse_time("1.5"), Some(1_500_000_000));
        assert_eq!(parse_time("0.000001"), Some(1_000));
        assert_eq!(
            parse_time("1436509053.850870"),
            Some(1_436_509_053_850_870_000)
        );
        assert_eq!(parse_time("1."), None);
        assert_eq!(parse_time("-1.0"), None);
        assert_eq!(parse_time("1.0000000001"), None);
    }

    #[test]
    fn candump_line_fields() {
        let r = parse_line("(0.010000) can1 12345678#").unwrap();
        assert_eq!((r.time_ns, r.interface), (10_000_000, "can1"));
        let f = r.frame;
        assert_eq!((f.id, f.extended, f.len), (0x1234_5678, true, 0));
        // The digits tell the format, not the value.
        assert!(parse_line("(0.0) c 00000123#").unwrap().frame.extended);
        assert!(!parse_line("(0.0) c 123#").unwrap().frame.extended);
        for (bad, problem) in [
            ("(0.0) can1 100#00 extra", Problem::Fields),
            ("(0.0) can1 1000#00", Problem::Identifier),
            ("(0.0) can1 800#00", Problem::Identifier),
            ("(0.0) can1 4FFFFFFF#00", Problem::Identifier),
            ("(0.0) can1 FFFFFFFF#00", Problem::Identifier),
            ("(0.0) can1 20000004##0", Problem::Identifier),
            ("0.0 can1 100#00", Problem::Timestamp),
            ("(0.0) can1 100#000102030405060708", Problem::TooLong(9)),
            ("(0.0) can1 100##", Problem::FdFlags),
            ("(0.0) can1 100##G00", Problem::FdFlags),
            ("(0.0) can1 100##1{}", Problem::FdLength(65)),
            ("(0.0) can1 100#R9", Problem::RemoteLength),
            ("(0.0) can1 100#R12", Problem::RemoteLength),
            ("(0.0) can1 100#11_E", Problem::Hex),
        ] {
            let bad = bad.replace("{}", &"00".repeat(65));
            assert_eq!(parse_line(&bad), Err(problem), "{bad}");
        }
        // A CAN FD payload between two lengths is padded.
        let f = parse_line("(0.0) can1 100##1000102030405060708")
            .unwrap()
            .frame;
        assert_eq!(
            (f.len, f.brs, &f.payload()[8..]),
            (12, true, &[8, 0, 0, 0][..])
        );
    }

    #[test]
    fn every_kind_of_frame_round_trips() {
        let mut fd = Frame::fd(0x1abc_def0, true, &(0..64).collect::<Vec<u8>>());
        fd.brs = true;
        let mut fd_esi = Frame::fd(0x123, false, &[0xaa; 12]);
        fd_esi.esi = true;
        let cases = [
            (Frame::new(0x123, &[0xde, 0xad, 0xbe, 0xef]), "123#DEADBEEF"),
            (Frame::new(0x7ff, &[]), "7FF#"),
            (Frame::new_extended(0x123, &[1]), "00000123#01"),
            (Frame::remote(0x104, false, 0), "104#R"),
            (Frame::remote(0x110, false, 4), "110#R4"),
            (Frame::fd(0x120, false, &[]), "120##0"),
            (fd_esi, "123##2AAAAAAAAAAAAAAAAAAAAAAAA"),
            (
                Frame::error_report(0x4, &[0, 0x0c, 0, 0, 0, 0, 0, 0]),
                "20000004#000C000000000000",
            ),
        ];
        for (frame, text) in cases {
            let written = line(1_735_270_496_916_858_000, &frame);
            assert_eq!(written, format!("(1735270496.916858) can0 {text}\n"));
            let read = parse_line(&written).unwrap();
            assert_eq!(read.frame, frame, "{text}");
            assert_eq!(read.time_ns, 1_735_270_496_916_858_000);
        }
        let back = parse_line(&line(0, &fd)).unwrap().frame;
        assert_eq!((back, back.len, back.brs), (fd, 64, true));
    }

    #[test]
    fn written_times_round_to_the_microsecond() {
        for (ns, stamp) in [
            (0, "0.000000"),
            (10_000_499, "0.010000"),
            (10_000_500, "0.010001"),
            (4_400_999_999_999, "4401.000000"),
        ] {
            assert_eq!(
                line(ns, &Frame::new(1, &[])),
                format!("({stamp}) can0 001#\n")
            );
        }
    }

    #[test]
    fn records_skip_blanks_and_comments_and_name_bad_lines() {
        let text = b"# header\n(1.0) can0 100#01\n\n  \r\n(2.0) can1 101#\r\n(x) can0 1#\n\xff\n";
        let all: Vec<_> = records(text).collect();
        assert_eq!(all.len(), 4);
        let l = all[0].clone().unwrap();
        assert_eq!(
            (l.number, l.text, l.record.interface, l.record.frame),
            (2, "(1.0) can0 100#01", "can0", Frame::new(0x100, &[1]))
        );
        assert_eq!(all[1].clone().unwrap().number, 5);
        let e = all[2].clone().unwrap_err();
        assert_eq!(
            (e.line, e.problem, e.text.as_str()),
            (6, Problem::Timestamp, "(x) can0 1#")
        );
        assert_eq!(all[3].clone().unwrap_err().problem, Problem::NotText);
    }
}
