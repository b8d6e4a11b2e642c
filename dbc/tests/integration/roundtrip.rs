//! Property tests of the codec over random signal layouts: Intel and Motorola, signed and
//! unsigned, 1..=64 bits, random factors and offsets, frames of 1..=8 bytes, with and without
//! counter and checksum. Each layout is written as DBC text and loaded through the parser.
//!
//! The reference for where a signal's bits are is an independent bit-by-bit walk (the DBC
//! definition: Intel counts up from the LSB, Motorola walks the "sawtooth" down from the MSB),
//! not the codec's shift-and-mask plan.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use fdid_dbc::{Dbc, Message, crc8_sae_j1850};
use proptest::prelude::*;

const FACTORS: [f64; 11] = [
    1.0, 0.5, 0.1, 0.01, 0.001, 1e-4, 2.0, 10.0, -1.0, -0.25, 0.3,
];
const OFFSETS: [f64; 6] = [0.0, -10.0, 123.45, 1000.0, -5e5, 0.5];
const ID: u32 = 0x1A5;

#[derive(Debug, Clone)]
struct Spec {
    motorola: bool,
    signed: bool,
    size: u32,
    position: u32,
    factor: f64,
    offset: f64,
}

#[derive(Debug, Clone)]
struct Placed {
    spec: Spec,
    start_bit: u32,
    /// Frame bit positions (byte·8 + bit) from the LSB of the raw value up.
    bits: Vec<u32>,
}

/// Bit positions of a signal, LSB first, by walking the frame bit by bit.
fn walk(motorola: bool, start_bit: u32, size: u32, dlc: u32) -> Option<Vec<u32>> {
    let mut bits = Vec::with_capacity(size as usize);
    if motorola {
        // From the MSB down: within a byte towards bit 0, then to bit 7 of the next byte.
        let mut pos = start_bit;
        for i in 0..size {
            if pos >= dlc * 8 {
                return None;
            }
            bits.push(pos);
            if i + 1 < size {
                pos = if pos % 8 == 0 { pos + 15 } else { pos - 1 };
            }
        }
        bits.reverse();
    } else {
        for i in 0..size {
            let pos = start_bit + i;
            if pos >= dlc * 8 {
                return None;
            }
            bits.push(pos);
        }
    }
    Some(bits)
}

fn spec() -> impl Strategy<Value = Spec> {
    (
        any::<bool>(),
        any::<bool>(),
        1u32..=64,
        any::<u32>(),
        0..FACTORS.len(),
        0..OFFSETS.len(),
    )
        .prop_map(|(motorola, signed, size, position, f, o)| Spec {
            motorola,
            signed,
            size,
            position,
            factor: FACTORS[f],
            offset: OFFSETS[o],
        })
}

/// Places the specs that fit without overlap.
fn place(specs: &[Spec], dlc: u32) -> Vec<Placed> {
    let mut used = [false; 64];
    let mut placed = Vec::new();
    for spec in specs {
        let size = spec.size.min(dlc * 8);
        // A start position that fits: Intel LSB in 0..=bits-size; Motorola MSB chosen by its
        // index in big-endian bit order (0 = bit 7 of byte 0).
        let slots = dlc * 8 - size + 1;
        let k = spec.position % slots;
        let start_bit = if spec.motorola {
            (k / 8) * 8 + (7 - k % 8)
        } else {
            k
        };
        let bits = walk(spec.motorola, start_bit, size, dlc).expect("a fitting position");
        if bits.iter().any(|&b| used[b as usize]) {
            continue;
        }
        bits.iter().for_each(|&b| used[b as usize] = true);
        placed.push(Placed {
            spec: Spec {
                size,
                ..spec.clone()
            },
            start_bit,
            bits,
        });
    }
    placed
}

/// The layout as DBC text; with `roles`, a counter in the first free nibble and a checksum in
/// the first free byte are added when there is room.
fn dbc_text(placed: &[Placed], dlc: u32, roles: bool) -> (String, Option<usize>, Option<usize>) {
    let mut text = String::from("VERSION \"\"\n\nNS_ :\n\nBS_:\n\nBU_: A B\n\n");
    text += &format!("BO_ {ID} Random: {dlc} A\n");
    for (i, p) in placed.iter().enumerate() {
        text += &format!(
            " SG_ s{i} : {}|{}@{}{} ({},{}) [0|0] \"\" B\n",
            p.start_bit,
            p.spec.size,
            if p.spec.motorola { 0 } else { 1 },
            if p.spec.signed { '-' } else { '+' },
            p.spec.factor,
            p.spec.offset
        );
    }
    let (mut counter, mut checksum) = (None, None);
    let mut attrs = String::new();
    if roles {
        let used: Vec<u32> = placed.iter().flat_map(|p| p.bits.iter().copied()).collect();
        let free = |from: u32, n: u32| (from..from + n).all(|b| !used.contains(&b));
        let mut n = placed.len();
        if let Some(byte) = (0..dlc).find(|&b| free(b * 8, 8)) {
            text += &format!(" SG_ crc : {}|8@1+ (1,0) [0|255] \"\" B\n", byte * 8);
            attrs += &format!("BA_ \"FdidRole\" SG_ {ID} crc 2;\n");
            checksum = Some(n);
            n += 1;
            let counter_at = (0..dlc * 2)
                .map(|k| k * 4)
                .find(|&b| free(b, 4) && b / 8 != byte);
            if let Some(bit) = counter_at {
                text += &format!(" SG_ ctr : {bit}|4@1+ (1,0) [0|15] \"\" B\n");
                attrs += &format!("BA_ \"FdidRole\" SG_ {ID} ctr 1;\n");
                counter = Some(n);
            }
        }
    }
    text += "\nBA_DEF_ SG_  \"FdidRole\" ENUM  \"none\",\"counter\",\"checksum\";\n";
    text += "BA_DEF_DEF_  \"FdidRole\" \"none\";\n";
    text += &attrs;
    (text, counter, checksum)
}

/// The raw value of a placed signal read bit by bit, sign-extended.
fn reference_raw(p: &Placed, data: &[u8]) -> i128 {
    let mut raw: u128 = 0;
    for (i, &pos) in p.bits.iter().enumerate() {
        let bit = (data[(pos / 8) as usize] >> (pos % 8)) & 1;
        raw |= u128::from(bit) << i;
    }
    let size = p.bits.len() as u32;
    if p.spec.signed && raw >> (size - 1) & 1 == 1 {
        raw as i128 - (1i128 << size)
    } else {
        raw as i128
    }
}

fn load(text: &str) -> Dbc {
    Dbc::parse(text, "random.dbc").unwrap_or_else(|e| panic!("{e}\n{text}"))
}

fn the_message(dbc: &Dbc) -> &Message {
    dbc.message_by_id(ID, false).expect("the random message")
}

fn layout() -> impl Strategy<Value = (Vec<Placed>, u32)> {
    (1u32..=8, prop::collection::vec(spec(), 1..8))
        .prop_map(|(dlc, specs)| (place(&specs, dlc), dlc))
}

/// One unit in the last place of the largest magnitude in the computation.
fn ulp(x: f64) -> f64 {
    x.abs() * f64::EPSILON
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// decode gives raw·factor + offset with the raw bits where the DBC says they are, and
    /// encode of the decoded values gives back the same bits (bit-exact where f64 holds the
    /// raw value exactly through the scaling; within one step beyond).
    #[test]
    fn decode_then_encode(
        (placed, dlc) in layout(),
        roles in any::<bool>(),
        payload in any::<[u8; 8]>(),
        counter in any::<u8>(),
    ) {
        let (text, ctr, crc) = dbc_text(&placed, dlc, roles);
        let dbc = load(&text);
        let m = the_message(&dbc);
        prop_assert_eq!(m.counter_index(), ctr);
        prop_assert_eq!(m.checksum_index(), crc);
        let n = dlc as usize;
        let mut data = payload[..n].to_vec();
        if let Some(c) = crc {
            let byte = (m.signals()[c].start_bit() / 8) as usize;
            let mut input = vec![ID as u8];
            input.extend(data.iter().enumerate().filter(|&(i, _)| i != byte).map(|(_, b)| *b));
            data[byte] = crc8_sae_j1850(&input);
        }
        let mut values = vec![0.0; m.signals().len()];
        let decoded = m.decode(&data, &mut values).unwrap_or_else(|e| panic!("{e}\n{text}"));
        for (p, v) in placed.iter().zip(&values) {
            let raw = reference_raw(p, &data);
            prop_assert_eq!(*v, raw as f64 * p.spec.factor + p.spec.offset);
        }
        if let Some(c) = ctr {
            let bit = m.signals()[c].start_bit() as usize;
            prop_assert_eq!(decoded.counter, Some((data[bit / 8] >> (bit % 8)) & 0xF));
        } else {
            prop_assert_eq!(decoded.counter, None);
        }

        let mut frame = [0u8; 8];
        let len = m.encode(&values, counter, &mut frame).unwrap_or_else(|e| panic!("{e}\n{text}"));
        prop_assert_eq!(len, n);
        prop_assert!(frame[n..].iter().all(|&b| b == 0));
        let mut covered = [false; 64];
        for p in &placed {
            p.bits.iter().for_each(|&b| covered[b as usize] = true);
            let raw = reference_raw(p, &data);
            let back = reference_raw(p, &frame);
            let (f, o) = (p.spec.factor, p.spec.offset);
            let exact = p.spec.size <= 32 || (f == 1.0 && o == 0.0 && raw.unsigned_abs() < 1 << 53);
            if exact {
                prop_assert_eq!(back, raw, "{}", text);
            } else {
                // Wide raw values: f64 keeps 53 bits through raw·factor + offset and back.
                let slack = 1.0 + 4.0 * (ulp(raw as f64) + ulp(o / f));
                prop_assert!(((back - raw) as f64).abs() <= slack, "{} vs {}\n{}", back, raw, text);
            }
        }
        if let Some(c) = ctr {
            let bit = m.signals()[c].start_bit();
            (bit..bit + 4).for_each(|b| covered[b as usize] = true);
            prop_assert_eq!((frame[bit as usize / 8] >> (bit % 8)) & 0xF, counter % 16);
        }
        if let Some(c) = crc {
            let byte = m.signals()[c].start_bit() as usize / 8;
            (byte * 8..byte * 8 + 8).for_each(|b| covered[b] = true);
            let mut input = vec![ID as u8];
            input.extend(frame[..n].iter().enumerate().filter(|&(i, _)| i != byte).map(|(_, b)| *b));
            prop_assert_eq!(frame[byte], crc8_sae_j1850(&input));
        }
        // Bits that belong to no signal are zero.
        for b in 0..64 {
            if !covered[b] {
                prop_assert_eq!((frame[b / 8] >> (b % 8)) & 1, 0, "bit {}", b);
            }
        }
    }

    /// encode then decode returns every in-range value to within half a step.
    #[test]
    fn encode_then_decode(
        (placed, dlc) in layout(),
        fractions in prop::collection::vec(0.0f64..=1.0, 8),
        counter in any::<u8>(),
    ) {
        let (text, _, _) = dbc_text(&placed, dlc, true);
        let dbc = load(&text);
        let m = the_message(&dbc);
        let mut values = vec![0.0; m.signals().len()];
        for (i, s) in m.signals().iter().enumerate().take(placed.len()) {
            let u = fractions[i % fractions.len()];
            values[i] = (s.min + (s.max - s.min) * u).clamp(s.min, s.max);
        }
        let mut frame = [0u8; 8];
        let len = m.encode(&values, counter, &mut frame).unwrap_or_else(|e| panic!("{e}\n{text}"));
        let mut back = vec![0.0; m.signals().len()];
        let decoded = m.decode(&frame[..len], &mut back).unwrap_or_else(|e| panic!("{e}\n{text}"));
        if m.counter_index().is_some() {
            prop_assert_eq!(decoded.counter, Some(counter % 16));
        }
        for (i, s) in m.signals().iter().enumerate().take(placed.len()) {
            let v = values[i];
            let half = s.step() / 2.0;
            let slack = 4.0 * (ulp(v) + ulp(s.offset) + ulp(s.max) + ulp(s.min));
            prop_assert!(
                (back[i] - v).abs() <= half + slack,
                "{}: {} came back as {} (step {})\n{}", s.name, v, back[i], s.step(), text
            );
        }
    }

    /// No input panics: random DBC-like text, random frames of any length.
    #[test]
    fn arbitrary_frames_never_panic(
        (placed, dlc) in layout(),
        data in prop::collection::vec(any::<u8>(), 0..12),
        values in prop::collection::vec(any::<f64>(), 0..12),
    ) {
        let (text, _, _) = dbc_text(&placed, dlc, true);
        let dbc = load(&text);
        let m = the_message(&dbc);
        let mut out = vec![0.0; m.signals().len()];
        let _ = m.decode(&data, &mut out);
        let mut frame = [0u8; 8];
        let _ = m.encode(&values, 0, &mut frame);
    }

    /// The parser's error paths do not panic either.
    #[test]
    fn arbitrary_text_never_panics(text in "[ -~\n]{0,400}") {
        let _ = Dbc::parse(&text, "fuzz.dbc");
    }
}
