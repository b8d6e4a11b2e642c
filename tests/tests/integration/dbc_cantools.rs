//! Our DBC codec against Python cantools (PyPI, in this test's own venv): `dbc/turbine.dbc`
//! loads in cantools in strict mode without any warning, and cantools decodes the frames our
//! codec encodes — for many random in-range values of every message — to the values our
//! decoder gives, signal by signal (exact for integer signals, 1e-9 relative otherwise). The
//! script also checks each frame's counter and CRC-8 SAE J1850 with its own implementation,
//! and that cantools encodes our decoded values to our bytes.
//!
//! A second, randomly laid out DBC (Intel and Motorola, signed and unsigned, 1..=64 bits,
//! scaled) goes through the same comparison, since `turbine.dbc` itself is all Intel.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::fmt::Write as _;
use std::path::Path;
use std::process::Command;

use fdid_dbc::{Dbc, Message, Role, TURBINE_DBC};
use serde_json::{Value, json};

const CANTOOLS: &str = "cantools==45.1.0";

const SCRIPT: &str = r#"
import json, logging, sys, warnings

warnings.simplefilter("error")
records = []
class Keep(logging.Handler):
    def emit(self, record):
        if record.levelno >= logging.WARNING:
            records.append(record.getMessage())
logging.getLogger().addHandler(Keep())
logging.getLogger().setLevel(logging.DEBUG)

import cantools

def crc8_j1850(data):
    crc = 0xFF
    for b in data:
        crc ^= b
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1D) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF

job = json.load(open(sys.argv[1]))
report = {"compared": 0, "frames": 0, "mismatches": [], "warnings": records}
for case in job["cases"]:
    db = cantools.database.load_file(case["dbc"], strict=True)
    report.setdefault("messages", {})[case["dbc"]] = sorted(m.name for m in db.messages)
    for frame in case["frames"]:
        msg = db.get_message_by_frame_id(frame["id"])
        data = bytes(frame["data"])
        theirs = msg.decode(data, decode_choices=False, scaling=True)
        ours = frame["values"]
        if sorted(theirs) != sorted(ours):
            report["mismatches"].append([msg.name, "signal names", sorted(theirs), sorted(ours)])
            continue
        for name, value in ours.items():
            sig = msg.get_signal_by_name(name)
            integer = sig.scale == 1 and sig.offset == 0 and abs(value) < 2**53
            got = theirs[name]
            same = (got == int(value)) if integer else abs(got - value) <= 1e-9 * max(1.0, abs(value))
            if not same:
                report["mismatches"].append([msg.name, name, got, value, list(data)])
            report["compared"] += 1
        if frame.get("checksum") is not None:
            byte = frame["checksum"]["byte"]
            crc = crc8_j1850([frame["id"] & 0xFF] + [b for i, b in enumerate(data) if i != byte])
            if data[byte] != crc:
                report["mismatches"].append([msg.name, "crc", data[byte], crc, list(data)])
            name = frame["checksum"]["counter"]
            if theirs[name] != frame["counter"] % 16:
                report["mismatches"].append([msg.name, "counter", theirs[name], frame["counter"]])
        if case["encode"]:
            again = msg.encode(theirs, scaling=True, strict=True)
            if again != data:
                report["mismatches"].append([msg.name, "encode", list(again), list(data)])
        report["frames"] += 1
json.dump(report, open(sys.argv[2], "w"))
"#;

/// splitmix64: a small deterministic generator (the test's values need no statistics).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

/// `count` frames of `m` with random in-range values, as JSON: ID, bytes, our decoded values.
fn frames(m: &Message, count: usize, rng: &mut Rng) -> Vec<Value> {
    let mut out = Vec::with_capacity(count);
    let mut values = vec![0.0; m.signals().len()];
    let mut decoded = vec![0.0; m.signals().len()];
    for k in 0..count {
        for (v, s) in values.iter_mut().zip(m.signals()) {
            // The ends of the range now and then, values inside otherwise.
            *v = match rng.below(10) {
                0 => s.min,
                1 => s.max,
                _ => s.min + (s.max - s.min) * rng.unit(),
            };
        }
        let counter = (k % 256) as u8;
        let mut frame = [0u8; 8];
        let dlc = m.encode(&values, counter, &mut frame).unwrap();
        m.decode(&frame[..dlc], &mut decoded).unwrap();
        let named: serde_json::Map<String, Value> = m
            .signals()
            .iter()
            .zip(&decoded)
            .map(|(s, v)| (s.name.clone(), json!(v)))
            .collect();
        let checksum = m.checksum_index().map(|c| {
            let counter = m.counter_index().map(|i| m.signals()[i].name.clone());
            json!({"byte": m.signals()[c].start_bit() / 8, "counter": counter})
        });
        out.push(json!({
            "id": m.id,
            "data": frame[..dlc].to_vec(),
            "values": named,
            "counter": counter,
            "checksum": checksum,
        }));
    }
    out
}

/// A random DBC of `messages` messages mixing Intel and Motorola, signed and unsigned.
fn random_dbc(rng: &mut Rng, messages: u32) -> String {
    let factors = [1.0, 0.5, 0.1, 0.01, 1e-4, 2.0, -0.25, 0.3];
    let offsets = [0.0, -10.0, 123.45, -5e5];
    let mut text = String::from("VERSION \"\"\n\nNS_ :\n\nBS_:\n\nBU_: A B\n\n");
    for n in 0..messages {
        let dlc = 1 + rng.below(8) as u32;
        writeln!(text, "BO_ {} Random{n}: {dlc} A", 0x300 + n).unwrap();
        let mut used = [false; 64];
        let mut count = 0;
        for attempt in 0..12 {
            let motorola = rng.below(2) == 1;
            let size = 1 + rng.below(u64::from(dlc * 8)) as u32;
            let size = if attempt % 3 == 0 { size.min(16) } else { size };
            let k = rng.below(u64::from(dlc * 8 - size + 1)) as u32;
            // Frame bits of the signal (byte·8 + bit), by the DBC's definition.
            let (start, bits): (u32, Vec<u32>) = if motorola {
                let start = (k / 8) * 8 + 7 - k % 8;
                let bits = (k..k + size).map(|j| (j / 8) * 8 + 7 - j % 8).collect();
                (start, bits)
            } else {
                (k, (k..k + size).collect())
            };
            if bits.iter().any(|&b| used[b as usize]) {
                continue;
            }
            bits.iter().for_each(|&b| used[b as usize] = true);
            let signed = rng.below(2) == 1;
            let factor = factors[rng.below(factors.len() as u64) as usize];
            let offset = offsets[rng.below(offsets.len() as u64) as usize];
            writeln!(
                text,
                " SG_ s{count} : {start}|{size}@{}{} ({factor},{offset}) [0|0] \"\" B",
                if motorola { 0 } else { 1 },
                if signed { '-' } else { '+' },
            )
            .unwrap();
            count += 1;
        }
        text.push('\n');
    }
    text
}

fn run_cantools(job: &Value, dir: &Path) -> Value {
    let python = fdid_e2e::python::venv("cantools", &[CANTOOLS]).unwrap_or_else(|e| panic!("{e}"));
    let script = dir.join("compare.py");
    let input = dir.join("job.json");
    let output = dir.join("report.json");
    std::fs::write(&script, SCRIPT).unwrap();
    std::fs::write(&input, serde_json::to_vec(job).unwrap()).unwrap();
    let result = Command::new(&python)
        .arg(&script)
        .arg(&input)
        .arg(&output)
        .output()
        .unwrap();
    assert!(
        result.status.success(),
        "cantools script failed ({}):\n{}\n{}",
        result.status,
        String::from_utf8_lossy(&result.stdout),
        String::from_utf8_lossy(&result.stderr)
    );
    serde_json::from_slice(&std::fs::read(&output).unwrap()).unwrap()
}

#[test]
fn cantools_decodes_what_we_encode() {
    let dir = tempfile::tempdir().unwrap();
    let mut rng = Rng(0x5EED_DBC0);

    let turbine = Dbc::load(Path::new(TURBINE_DBC)).unwrap_or_else(|e| panic!("{e}"));
    let per_message = 300;
    let turbine_frames: Vec<Value> = turbine
        .messages()
        .iter()
        .flat_map(|m| frames(m, per_message, &mut rng))
        .collect();
    let turbine_signals: usize = turbine.messages().iter().map(|m| m.signals().len()).sum();
    for m in turbine.messages() {
        assert!(m.signals().iter().any(|s| s.role() == Role::Checksum));
    }

    let random_path = dir.path().join("random.dbc");
    let random_text = random_dbc(&mut rng, 40);
    std::fs::write(&random_path, &random_text).unwrap();
    let random = Dbc::load(&random_path).unwrap_or_else(|e| panic!("{e}\n{random_text}"));
    let motorola = random
        .messages()
        .iter()
        .flat_map(|m| m.signals())
        .filter(|s| s.byte_order() == fdid_dbc::ByteOrder::Motorola)
        .count();
    assert!(motorola >= 20, "only {motorola} Motorola signals");
    let random_frames: Vec<Value> = random
        .messages()
        .iter()
        .flat_map(|m| frames(m, 50, &mut rng))
        .collect();
    let random_signals: usize = random.messages().iter().map(|m| m.signals().len()).sum();

    let job = json!({"cases": [
        {"dbc": TURBINE_DBC, "frames": turbine_frames, "encode": true},
        {"dbc": random_path, "frames": random_frames, "encode": false},
    ]});
    let report = run_cantools(&job, dir.path());

    assert_eq!(report["warnings"], json!([]), "cantools warned");
    let mismatches = report["mismatches"].as_array().unwrap();
    assert!(
        mismatches.is_empty(),
        "{} mismatches, first: {:?}",
        mismatches.len(),
        &mismatches[..mismatches.len().min(10)]
    );
    let names: Vec<&str> = turbine.messages().iter().map(|m| m.name.as_str()).collect();
    let mut names = names;
    names.sort_unstable();
    assert_eq!(report["messages"][TURBINE_DBC], json!(names));
    let expected_frames = turbine.messages().len() * per_message + random.messages().len() * 50;
    assert_eq!(report["frames"], json!(expected_frames));
    let expected = turbine_signals * per_message + random_signals * 50;
    assert_eq!(report["compared"], json!(expected));
    println!(
        "cantools agreed on {expected} signal values in {expected_frames} frames \
         ({} turbine.dbc messages, {} random messages with {motorola} Motorola signals)",
        turbine.messages().len(),
        random.messages().len()
    );
}
