//! The candump reader and writer against the `socketcan` crate's own reader (`dump`): the same
//! lines read to the same frames, and each side reads what the other writes.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use fdid_can::{Frame, candump};
use socketcan::dump::{CanDumpRecord, Reader};
use socketcan::{CanAnyFrame, EmbeddedFrame as _, Frame as _};

/// Lines of every kind, with the 6 fraction digits socketcan's reader requires.
const LOG: &str = "\
(1735270496.916858) can0 110#00112233
(1735270509.245511) can0 110#44556677
(1735270509.245512) can0 7FF#0102030405060708
(1735270509.245513) can1 1ABCDEF0#
(1735270509.245514) can1 00000123#01
(1735270588.936508) can0 120##500112233445566778899AABB
(1735270606.171980) can0 122##100112233445566778899AABBCC000000
(1735270606.171981) can0 123##0
(1735270606.171983) can0 125##1000102030405060708
(1735270606.171982) can0 124##3000102030405060708090A0B0C0D0E0F101112131415161718191A1B1C1D1E1F202122232425262728292A2B2C2D2E2F303132333435363738393A3B3C3D3E3F
(1735279041.257318) can1 104#R
(1735279048.349278) can1 110#R4
(1469439874.299654) can1 104#
(1785099856.242430) can1 20000004#000C000000000000
";

/// socketcan's frame as ours.
fn ours(frame: &CanAnyFrame) -> Frame {
    let id = frame.raw_id() & fdid_can::EXTENDED_ID_MASK;
    match frame {
        CanAnyFrame::Normal(f) => Frame::classic(id, f.is_extended(), f.data()),
        CanAnyFrame::Remote(f) => {
            Frame::remote(id, f.is_extended(), u8::try_from(f.dlc()).unwrap())
        }
        CanAnyFrame::Error(f) => Frame::error_report(id, f.data()),
        CanAnyFrame::Fd(f) => {
            let mut out = Frame::fd(id, f.is_extended(), f.data());
            out.brs = f.is_brs();
            out.esi = f.is_esi();
            out
        }
    }
}

fn theirs(text: &str) -> Vec<CanDumpRecord> {
    Reader::from_reader(text.as_bytes())
        .map(|r| r.expect("socketcan reads the line"))
        .collect()
}

#[test]
fn both_readers_read_the_same_frames() {
    let mine: Vec<_> = candump::records(LOG.as_bytes())
        .map(|r| r.unwrap().record)
        .collect();
    let theirs = theirs(LOG);
    assert_eq!(mine.len(), LOG.lines().count());
    assert_eq!(mine.len(), theirs.len());
    for (m, t) in mine.iter().zip(&theirs) {
        assert_eq!(m.time_ns, t.t_us * 1000, "{t}");
        assert_eq!(m.interface, t.device, "{t}");
        assert_eq!(m.frame, ours(&t.frame), "{t}");
    }
}

#[test]
fn each_reads_what_the_other_writes() {
    for t in theirs(LOG) {
        // Theirs written, ours reading.
        let text = t.to_string();
        let read = candump::parse_line(&text).unwrap();
        assert_eq!(read.frame, ours(&t.frame), "{t}");
        // Ours written, theirs reading: the same frame, and the same text as theirs but for
        // the FD flags digit (socketcan writes the FDF bit 4 too).
        let mut line = Vec::new();
        candump::write(&mut line, t.t_us * 1000, &t.device, &read.frame).unwrap();
        let line = String::from_utf8(line).unwrap();
        let back = theirs(&line);
        assert_eq!(back.len(), 1);
        assert_eq!(ours(&back[0].frame), read.frame, "{line}");
        assert_eq!(back[0].t_us, t.t_us);
        if !read.frame.fd && read.frame.payload().len() == t.frame.data().len() {
            assert_eq!(line.trim_end(), t.to_string(), "{line}");
        }
    }
}

#[test]
fn lines_both_refuse() {
    for bad in [
        "(1.000000) can0 800#00",
        "(1.000000) can0 1000#00",
        "(1.000000) can0 100#000102030405060708",
        "(1.000000) can0 100#ABC",
        "(1.000000) can0 100#R9",
        "1.000000 can0 100#00",
    ] {
        assert!(candump::parse_line(bad).is_err(), "{bad}");
        let mut r = Reader::from_reader(bad.as_bytes());
        assert!(r.next_record().is_err(), "socketcan: {bad}");
    }
}
