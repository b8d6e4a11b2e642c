//! The observer-gains file (`estimation::gains_file`): round trip bit for bit, and the errors
//! for a wrong format or version, wrong sizes, another model's hash and non-finite entries.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use estimation::discrete;
use estimation::gains::FixedGains;
use estimation::gains_file::{
    FORMAT_VERSION, GainsFile, GainsFileError, ModelHash, Value, fnv1a64, model_hash,
};
use estimation::linalg::DEFAULT_RANK_TOLERANCE;
use estimation::{Augmented, Model};
use nalgebra::DMatrix;

fn example(name: &str) -> Model {
    let path = format!("{}/../examples/{name}", env!("CARGO_MANIFEST_DIR"));
    Model::load(&path).unwrap()
}

fn robot() -> Model {
    example("thesis-3.3.2-flexible-joint-robot.toml")
}

/// A gains file for `model` with a hand-picked `K_1` (not a designed one) and its
/// discretisation at 10 ms.
fn file_for(model: &Model) -> GainsFile {
    let aug = Augmented::new(model).unwrap();
    let fixed = FixedGains::with_h_star(&aug, DEFAULT_RANK_TOLERANCE).unwrap();
    let k1: Vec<_> = (0..aug.rules.len())
        .map(|r| {
            DMatrix::from_fn(aug.n_bar(), aug.p, |i, j| {
                0.1 * (i as f64) - 0.37 * (j as f64) + 1.0 / 3.0 + r as f64
            })
        })
        .collect();
    let gains = fixed.complete(&aug, &k1).unwrap();
    let report = discrete::discretise(&gains, 0.01).unwrap();
    let mut file = GainsFile::new("fdid-design 0.1.0", model, &gains, Some(&report));
    file.method = "(3-42) Lipschitz with sensor noise".into();
    file.gamma = Some(0.123_456_789_012_345_67);
    file.options
        .insert("gamma".into(), Value::Text("minimize".into()));
    file.options.insert("free_n".into(), Value::Bool(false));
    file.options
        .insert("disk".into(), Value::Numbers(vec![-50.0, 40.0]));
    file.options.insert("margin".into(), Value::Number(1e-6));
    file.verification
        .insert("p_min_eigenvalue".into(), Value::Number(3.2e-4));
    file.verification
        .insert("worst lmi eigenvalue".into(), Value::Number(-1.5e-6));
    file
}

/// `text` with its first `[[rule]]` table changed by `edit` (written again by `toml`).
fn edited(text: &str, edit: impl FnOnce(&mut toml::Value)) -> String {
    let mut doc: toml::Table = text.parse().unwrap();
    edit(&mut doc["rule"][0]);
    toml::to_string(&doc).unwrap()
}

#[test]
fn fnv1a64_test_vectors() {
    // From the FNV reference (draft-eastlake-fnv): "" and "a", "foobar".
    assert_eq!(fnv1a64(b""), 0xcbf2_9ce4_8422_2325);
    assert_eq!(fnv1a64(b"a"), 0xaf63_dc4c_8601_ec8c);
    assert_eq!(fnv1a64(b"foobar"), 0x8594_4171_f739_67e8);
}

#[test]
fn hash_is_canonical() {
    let model = robot();
    let h = model_hash(&model);
    assert_eq!(h.to_string().parse::<ModelHash>().unwrap(), h);
    // Comments, spelling of numbers and the path do not matter...
    let path = format!(
        "{}/../examples/thesis-3.3.2-flexible-joint-robot.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(path).unwrap();
    let respelled = text
        .replace("theta = 0.333", "theta = 3.33e-1   # respelled")
        .replace("[0.0, 0.0, 0.0, 10.0]", "[0, 0.0, -0.0, 1e1]");
    let other = Model::from_toml_str(&respelled, "elsewhere.toml").unwrap();
    assert_eq!(model_hash(&other), h);
    // ...any value does.
    let changed = text.replace("theta = 0.333", "theta = 0.334");
    let other = Model::from_toml_str(&changed, "x.toml").unwrap();
    assert_ne!(model_hash(&other), h);
    assert_ne!(
        model_hash(&example("thesis-6.4.1-ts-fuzzy-stochastic.toml")),
        h
    );
}

#[test]
fn round_trip_is_exact() {
    for name in [
        "thesis-3.3.2-flexible-joint-robot.toml",
        "thesis-6.4.1-ts-fuzzy-stochastic.toml",
    ] {
        let model = example(name);
        let file = file_for(&model);
        let text = file.to_toml_string().unwrap();
        let back = GainsFile::load_for(&text, "gains.toml", &model).unwrap();
        assert_eq!(back, file, "{name}");
        // And again: the text is deterministic.
        assert_eq!(back.to_toml_string().unwrap(), text);
    }
    // Without a discretisation.
    let model = robot();
    let mut file = file_for(&model);
    file.discrete = None;
    for rule in &mut file.rules {
        rule.phi = None;
        rule.gamma = None;
    }
    file.gamma = None;
    let text = file.to_toml_string().unwrap();
    assert!(!text.contains("\n[discrete]") && !text.contains("Phi = ["));
    assert_eq!(GainsFile::load_for(&text, "g", &model).unwrap(), file);
}

#[test]
fn header_is_self_describing() {
    let model = robot();
    let text = file_for(&model).to_toml_string().unwrap();
    for needle in [
        "format = \"fdid-observer-gains\"",
        &format!("version = {FORMAT_VERSION}"),
        "tool = \"fdid-design 0.1.0\"",
        &format!("hash = \"{}\"", model_hash(&model)),
        "[units]",
        "[design.options]",
        "[verification]",
        "ts = 0.01",
        "H = [",
        "T = [",
        "K_1 = [",
        "K_2 = [",
        "Phi = [",
        "Gamma = [",
    ] {
        assert!(text.contains(needle), "missing {needle:?} in\n{text}");
    }
}

#[test]
fn wrong_version_or_format() {
    let model = robot();
    let text = file_for(&model).to_toml_string().unwrap();
    let v2 = text.replace("version = 1\n", "version = 2\n");
    let err = GainsFile::from_toml_str(&v2, "g.toml").unwrap_err();
    assert!(
        matches!(err, GainsFileError::Version { found: 2, .. }),
        "{err}"
    );
    assert!(err.to_string().contains("version 2"), "{err}");
    let other = text.replace("format = \"fdid-observer-gains\"", "format = \"other\"");
    let err = GainsFile::from_toml_str(&other, "g.toml").unwrap_err();
    assert!(matches!(err, GainsFileError::Format { .. }), "{err}");
    let err = GainsFile::from_toml_str("this is = = not toml", "g.toml").unwrap_err();
    assert!(matches!(err, GainsFileError::Syntax { .. }), "{err}");
}

#[test]
fn wrong_size_names_the_matrix() {
    let model = robot();
    let mut file = file_for(&model);
    file.rules[0].k1 = DMatrix::zeros(5, 2);
    // Refused when writing...
    let err = file.to_toml_string().unwrap_err();
    assert!(matches!(err, GainsFileError::Size { .. }), "{err}");
    // ...and when reading a file whose matrix was cut.
    let good = file_for(&model).to_toml_string().unwrap();
    // Drop the first row of rule 1's K_1: 5×2 instead of 6×2.
    let cut = edited(&good, |rule| {
        rule["K_1"].as_array_mut().unwrap().remove(0);
    });
    let err = GainsFile::from_toml_str(&cut, "g.toml").unwrap_err();
    let text = err.to_string();
    assert!(
        matches!(&err, GainsFileError::Size { matrix, rows: 5, cols: 2, expected_rows: 6, expected_cols: 2, .. } if matrix == "rule[1].K_1"),
        "{text}"
    );
    assert!(
        text.contains("rule[1].K_1") && text.contains("5×2") && text.contains("6×2"),
        "{text}"
    );
    let line = cut.lines().position(|l| l.starts_with("K_1 = [")).unwrap() + 1;
    assert!(text.starts_with(&format!("g.toml:{line}:7: ")), "{text}");
    // The header disagrees with the model.
    let other = example("thesis-6.4.1-ts-fuzzy-stochastic.toml");
    let err = GainsFile::load_for(&good, "g.toml", &other).unwrap_err();
    assert!(matches!(err, GainsFileError::ModelCount { .. }), "{err}");
}

#[test]
fn wrong_hash_is_an_error_with_both_hashes() {
    let model = robot();
    let good = file_for(&model).to_toml_string().unwrap();
    let path = format!(
        "{}/../examples/thesis-3.3.2-flexible-joint-robot.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(path).unwrap();
    let changed = Model::from_toml_str(&text.replace("-1.25", "-1.26"), "changed.toml").unwrap();
    let err = GainsFile::load_for(&good, "g.toml", &changed).unwrap_err();
    let message = err.to_string();
    assert!(
        matches!(err, GainsFileError::HashMismatch { .. }),
        "{message}"
    );
    assert!(
        message.contains(&model_hash(&model).to_string()),
        "{message}"
    );
    assert!(
        message.contains(&model_hash(&changed).to_string()),
        "{message}"
    );
    // A malformed hash.
    let bad = good.replace(&model_hash(&model).to_string(), "sha1:xyz");
    assert!(matches!(
        GainsFile::from_toml_str(&bad, "g.toml"),
        Err(GainsFileError::Invalid { .. })
    ));
}

#[test]
fn nan_is_refused() {
    let model = robot();
    let mut file = file_for(&model);
    file.t[(2, 3)] = f64::NAN;
    let err = file.to_toml_string().unwrap_err();
    assert!(
        matches!(
            err,
            GainsFileError::NonFinite {
                row: 3,
                column: 4,
                ..
            }
        ),
        "{err}"
    );
    // A hand-edited file with nan/inf in a matrix.
    let good = file_for(&model).to_toml_string().unwrap();
    let nan = edited(&good, |rule| {
        rule["R"][0][0] = toml::Value::Float(f64::NAN);
    });
    let err = GainsFile::from_toml_str(&nan, "g.toml").unwrap_err();
    assert!(
        matches!(&err, GainsFileError::NonFinite { matrix, row: 1, column: 1, .. } if matrix == "rule[1].R"),
        "{err}"
    );
    assert!(err.to_string().contains("rule[1].R"), "{err}");
    // Located at the entry.
    let line = nan
        .lines()
        .position(|l| l.starts_with("R = [[nan,"))
        .unwrap()
        + 1;
    assert!(
        err.to_string().starts_with(&format!("g.toml:{line}:7: ")),
        "{err}"
    );
    let inf = good.replace("ts = 0.01", "ts = inf");
    assert!(GainsFile::from_toml_str(&inf, "g.toml").is_err());
}
