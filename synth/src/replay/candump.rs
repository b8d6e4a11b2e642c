//! Reading a candump log (`candump -L`, `synth generate --candump`): one frame a line,
//! `(seconds.fraction) <interface> <ID>#<hex payload>`.
//!
//! The identifier is 3 hex digits (standard, at most `7FF`) or 8 (extended, at most
//! `1FFFFFFF`); the payload 0 to 8 bytes as pairs of hex digits. Blank lines and lines starting
//! with `#` are skipped. Everything else is an error naming the line: CAN FD frames (`ID##…`),
//! remote frames (`ID#R`), bad hex, payloads over 8 bytes, extra fields. The frames are replayed
//! raw, as logged.

use super::{ReplayError, ReplayFrame};
use crate::bus::BusFrame;

/// What is wrong with a candump line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CandumpProblem {
    /// The line is not UTF-8 text.
    #[error("not UTF-8 text")]
    NotText,
    /// The timestamp is not `(seconds.fraction)`.
    #[error("expected a timestamp `(seconds.fraction)` first, e.g. `(12.345678)`")]
    Timestamp,
    /// Not three fields.
    #[error("expected three fields `(seconds.fraction) <interface> <ID>#<hex>`")]
    Fields,
    /// A CAN FD frame.
    #[error("a CAN FD frame (`ID##…`): only classic CAN data frames `ID#HEX` are replayed")]
    FdFrame,
    /// A remote (RTR) frame.
    #[error("a remote frame (`ID#R`): only classic CAN data frames `ID#HEX` are replayed")]
    RemoteFrame,
    /// The identifier is neither 3 nor 8 hex digits in range.
    #[error(
        "expected an identifier of 3 hex digits (standard, at most 7FF) or 8 (extended, at most 1FFFFFFF) before `#`"
    )]
    Identifier,
    /// The payload is not pairs of hex digits.
    #[error("expected the payload as pairs of hex digits after `#`")]
    Hex,
    /// More than 8 payload bytes.
    #[error("payload of {0} bytes: expected at most 8 (classic CAN)")]
    TooLong(usize),
}

/// The frames of a candump log and the interface names it logs (a frame's `interface` is an
/// index into them, in order of first appearance). Frames are sorted by time (stable, so
/// frames of one timestamp keep their order).
///
/// # Errors
/// [`ReplayError::Candump`] naming `path`, the line (from 1) and what was expected.
pub fn parse(text: &[u8], path: &str) -> Result<(Vec<ReplayFrame>, Vec<String>), ReplayError> {
    let lines = text.split(|&b| b == b'\n');
    let mut frames = Vec::with_capacity(text.len() / 32 + 1);
    let mut interfaces: Vec<String> = Vec::new();
    for (n, raw) in lines.enumerate() {
        let error = |problem| ReplayError::Candump {
            path: path.to_owned(),
            line: n + 1,
            problem,
            text: String::from_utf8_lossy(raw)
                .trim()
                .chars()
                .take(80)
                .collect(),
        };
        let Ok(line) = std::str::from_utf8(raw) else {
            return Err(error(CandumpProblem::NotText));
        };
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let (time_ns, iface, frame) = parse_line(line).map_err(error)?;
        let index = match interfaces.iter().position(|i| i == iface) {
            Some(i) => i,
            None => {
                interfaces.push(iface.to_owned());
                interfaces.len() - 1
            }
        };
        frames.push(ReplayFrame {
            time_ns,
            interface: u16::try_from(index).unwrap_or(u16::MAX),
            frame,
        });
    }
    frames.sort_by_key(|f| f.time_ns);
    Ok((frames, interfaces))
}

/// One non-blank line: time [ns], interface, frame.
fn parse_line(line: &str) -> Result<(u64, &str, BusFrame), CandumpProblem> {
    let rest = line.strip_prefix('(').ok_or(CandumpProblem::Timestamp)?;
    let (stamp, rest) = rest.split_once(')').ok_or(CandumpProblem::Timestamp)?;
    let time_ns = parse_time(stamp).ok_or(CandumpProblem::Timestamp)?;
    let mut fields = rest.split_whitespace();
    let (Some(iface), Some(frame), None) = (fields.next(), fields.next(), fields.next()) else {
        return Err(CandumpProblem::Fields);
    };
    if frame.contains("##") {
        return Err(CandumpProblem::FdFrame);
    }
    let (id, data) = frame.split_once('#').ok_or(CandumpProblem::Identifier)?;
    if data.starts_with(['R', 'r']) {
        return Err(CandumpProblem::RemoteFrame);
    }
    let id_value = if id.bytes().all(|b| b.is_ascii_hexdigit()) {
        u32::from_str_radix(id, 16).ok()
    } else {
        None
    };
    let (id, extended) = match (id.len(), id_value) {
        (3, Some(v)) if v <= 0x7ff => (v, false),
        (8, Some(v)) if v <= 0x1fff_ffff => (v, true),
        _ => return Err(CandumpProblem::Identifier),
    };
    let bytes = data.as_bytes();
    if bytes.len() % 2 != 0 || !bytes.iter().all(u8::is_ascii_hexdigit) {
        return Err(CandumpProblem::Hex);
    }
    let len = bytes.len() / 2;
    if len > 8 {
        return Err(CandumpProblem::TooLong(len));
    }
    let mut payload = [0_u8; 8];
    for (out, pair) in payload.iter_mut().zip(bytes.chunks_exact(2)) {
        let text = std::str::from_utf8(pair).map_err(|_| CandumpProblem::Hex)?;
        *out = u8::from_str_radix(text, 16).map_err(|_| CandumpProblem::Hex)?;
    }
    Ok((
        time_ns,
        iface,
        BusFrame {
            id,
            extended,
            // `len ≤ 8`.
            len: len as u8,
            data: payload,
        },
    ))
}

/// `seconds.fraction` (1 to 9 fraction digits) in nanoseconds.
fn parse_time(stamp: &str) -> Option<u64> {
    let (secs, frac) = stamp.split_once('.')?;
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if !digits(secs) || !digits(frac) || frac.len() > 9 {
        return None;
    }
    let secs: u64 = secs.parse().ok()?;
    let frac_ns: u64 = frac.parse::<u64>().ok()? * 10_u64.pow(9 - frac.len() as u32);
    secs.checked_mul(1_000_000_000)?.checked_add(frac_ns)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]
    use super::*;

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
        let (t, iface, f) = parse_line("(0.010000) can1 12345678#").unwrap();
        assert_eq!((t, iface), (10_000_000, "can1"));
        assert_eq!((f.id, f.extended, f.len), (0x1234_5678, true, 0));
        assert_eq!(
            parse_line("(0.0) can1 100#00 extra"),
            Err(CandumpProblem::Fields)
        );
        assert_eq!(
            parse_line("(0.0) can1 1000#00"),
            Err(CandumpProblem::Identifier)
        );
        assert_eq!(
            parse_line("(0.0) can1 800#00"),
            Err(CandumpProblem::Identifier)
        );
        assert_eq!(
            parse_line("(0.0) can1 3FFFFFFF#00"),
            Err(CandumpProblem::Identifier)
        );
        assert_eq!(
            parse_line("0.0 can1 100#00"),
            Err(CandumpProblem::Timestamp)
        );
    }
}
