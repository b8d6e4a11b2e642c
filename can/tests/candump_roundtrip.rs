//! Property: any log that `candump::write` writes (every kind of frame: classic standard and
//! extended, CAN FD with its flags and every length, remote with its length, error frames; any
//! time, interface names of every allowed shape) is read back by `candump::records` to the
//! same frames, in order, at the written time rounded to the microsecond.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use fdid_can::Frame;
use fdid_can::candump::{records, write};
use proptest::prelude::*;

fn frame() -> impl Strategy<Value = Frame> {
    let standard = 0..=0x7FF_u32;
    let extended = 0..=0x1FFF_FFFF_u32;
    let bytes = |max: usize| proptest::collection::vec(any::<u8>(), 0..=max);
    prop_oneof![
        (standard.clone(), bytes(8)).prop_map(|(id, d)| Frame::classic(id, false, &d)),
        (extended.clone(), bytes(8)).prop_map(|(id, d)| Frame::classic(id, true, &d)),
        (standard.clone(), any::<bool>(), any::<bool>(), bytes(64)).prop_map(
            |(id, brs, esi, d)| {
                let mut f = Frame::fd(id, false, &d);
                (f.brs, f.esi) = (brs, esi);
                f
            }
        ),
        (extended.clone(), bytes(64)).prop_map(|(id, d)| Frame::fd(id, true, &d)),
        (standard, 0..=8_u8).prop_map(|(id, len)| Frame::remote(id, false, len)),
        (extended.clone(), 0..=8_u8).prop_map(|(id, len)| Frame::remote(id, true, len)),
        (extended, bytes(8)).prop_map(|(class, d)| Frame::error_report(class, &d)),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn a_candump_log_reads_back_as_written(
        frames in proptest::collection::vec((any::<u64>(), frame()), 1..40),
        interface in "[a-z][a-z0-9_-]{0,14}",
    ) {
        // Times a log can hold: up to about 584 years of nanoseconds, rounded to the µs.
        let frames: Vec<(u64, Frame)> =
            frames.into_iter().map(|(t, f)| (t / 2, f)).collect();
        let mut text = Vec::new();
        for (t, f) in &frames {
            write(&mut text, *t, &interface, f).unwrap();
        }
        let back: Vec<_> = records(&text).map(Result::unwrap).collect();
        prop_assert_eq!(back.len(), frames.len());
        for (line, (t, f)) in back.iter().zip(&frames) {
            let micros = t / 1000 + u64::from(t % 1000 >= 500);
            prop_assert_eq!(line.record.time_ns, micros * 1000, "{}", line.text);
            prop_assert_eq!(line.record.interface, interface.as_str());
            prop_assert_eq!(&line.record.frame, f, "{}", line.text);
        }
    }
}
