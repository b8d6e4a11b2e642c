//! Bad model files: every message names the file, the line, the matrix and the problem.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use estimation::Model;
use estimation::model::{Issue, ModelError};

fn bad_file(name: &str) -> (String, ModelError) {
    let path = format!("{}/tests/models/{name}", env!("CARGO_MANIFEST_DIR"));
    match Model::load(&path) {
        Ok(_) => panic!("{name} should not load"),
        Err(e) => (path, e),
    }
}

/// The first line of each problem (the rendering without the source lines).
fn headlines(err: &ModelError) -> String {
    let lines: Vec<String> = err.problems().iter().map(|p| p.headline()).collect();
    lines.join("\n")
}

fn bad_text(text: &str) -> ModelError {
    match Model::from_toml_str(text, "inline.toml") {
        Ok(_) => panic!("should not parse:\n{text}"),
        Err(e) => e,
    }
}

#[test]
fn wrong_size_names_file_line_matrix_and_sizes() {
    let (path, err) = bad_file("wrong-size.toml");
    let message = err.to_string();
    assert_eq!(
        message,
        format!(
            "{path}:17:1: `B_d1` is 3×1 but `A` is 4×4: expected 4 rows\n\
             \x20 17 | B_d1 = [[-0.2], [-0.1], [0.1]]\n\
             \x20    | ^^^^"
        ),
        "{message}"
    );
    assert_eq!(err.problems().len(), 1);
}

#[test]
fn non_numeric_entry_names_row_and_column() {
    let (path, err) = bad_file("non-numeric.toml");
    assert_eq!(
        headlines(&err),
        format!("{path}:6:11: `C` row 2, column 2: expected a number, found a string (\"one\")")
    );
    assert!(
        err.to_string()
            .ends_with("  6 |     [0.0, \"one\"],\n    |           ^^^^^^")
    );
}

#[test]
fn missing_matrix_is_named() {
    let (path, err) = bad_file("missing-matrix.toml");
    let message = err.to_string();
    assert!(
        message.starts_with(&format!("{path}:2:2: missing matrix `C`")),
        "{message}"
    );
    assert_eq!(err.problems().len(), 1, "{message}");
}

#[test]
fn nan_and_inf_are_rejected_with_their_place() {
    let (path, err) = bad_file("nan-entry.toml");
    let message = headlines(&err);
    let lines: Vec<&str> = message.lines().collect();
    assert_eq!(
        lines,
        vec![
            format!("{path}:2:20: `A` row 2, column 1 is nan: entries must be finite numbers"),
            format!("{path}:7:18: `B_d2` row 2, column 1 is -inf: entries must be finite numbers"),
        ],
        "{message}"
    );
}

#[test]
fn unreadable_file_names_the_path() {
    let err = Model::load("/nonexistent/model.toml").err().unwrap();
    assert!(matches!(err, ModelError::Io { .. }));
    assert!(err.to_string().contains("/nonexistent/model.toml"));
}

#[test]
fn syntax_error_has_line_and_column() {
    let err = bad_text("[system]\nA = [[1.0, 2.0]\n");
    let ModelError::Syntax { file, line, .. } = &err else {
        panic!("{err}")
    };
    assert_eq!(file, "inline.toml");
    assert_eq!(*line, 2, "{err}");
}

#[test]
fn every_problem_is_reported_in_one_pass() {
    let err = bad_text(
        r#"
[system]
A = [[1.0, 2.0], [3.0]]
C = [[1.0, 0.0]]
B_d = [[1.0], [0.0]]

[nonlinearity]
class = "lipschits"
"#,
    );
    let message = err.to_string();
    assert!(
        message.contains("inline.toml:3:18: `A` row 2 has 1 entry but row 1 has 2"),
        "{message}"
    );
    assert!(
        message.contains("inline.toml:5:1: unknown key `B_d` in [system]: split"),
        "{message}"
    );
    assert!(
        message.contains("inline.toml:8:1: `nonlinearity.class`: unknown class \"lipschits\""),
        "{message}"
    );
}

#[test]
fn column_vector_written_flat_gets_advice() {
    let err = bad_text("[system]\nA = [[-1.0]]\nB = [1.0]\nC = [[1.0]]\n");
    let message = err.to_string();
    assert!(
        message.contains("inline.toml:3:6: `B` must be an array of rows"),
        "{message}"
    );
    assert!(
        message.contains("column vector as [[1.0], [2.0]]"),
        "{message}"
    );
}

#[test]
fn size_checks_cover_every_matrix() {
    let err = bad_text(
        r#"
[system]
A = [[-1.0, 0.0], [0.0, -2.0]]
B = [[1.0], [0.0], [5.0]]
C = [[1.0, 0.0, 0.0]]
D = [[0.0, 0.0]]

[faults]
B_f = [[1.0], [0.0]]
D_f = [[0.0, 1.0]]

[unknown_inputs]
D_d = [[1.0], [0.0]]
"#,
    );
    let joined = headlines(&err);
    assert!(
        joined.contains("inline.toml:4:1: `B` is 3×1 but `A` is 2×2: expected 2 rows"),
        "{joined}"
    );
    assert!(
        joined.contains("inline.toml:5:1: `C` is 1×3 but `A` is 2×2: expected 2 columns"),
        "{joined}"
    );
    assert!(
        joined.contains("inline.toml:6:1: `D` is 1×2 but `B` is 3×1: expected 1 column"),
        "{joined}"
    );
    assert!(
        joined.contains("inline.toml:9:1: `B_f` is 2×1 but `D_f` is 1×2: expected 2 columns"),
        "{joined}"
    );
    assert!(
        joined.contains("inline.toml:13:1: `D_d` is 2×1 but `C` is 1×3: expected 1 row"),
        "{joined}"
    );
}

#[test]
fn fault_on_missing_input_is_named() {
    let err = bad_text(
        r#"
[system]
A = [[-1.0]]
B = [[1.0]]
C = [[1.0]]

[[fault]]
kind = "actuator"
input = 2
"#,
    );
    assert_eq!(
        headlines(&err),
        "inline.toml:9:1: `fault[1].input`: input 2 does not exist: `B` is 1×1"
    );
}

#[test]
fn ts_rule_sizes_and_grid() {
    let err = bad_text(
        r#"
[system]
C = [[1.0, 0.0]]

[nonlinearity]
class = "ts_fuzzy"

[ts_fuzzy]
[[ts_fuzzy.premise]]
name = "x1"
grid = [0.0, 1.0]

[[ts_fuzzy.rule]]
A = [[-1.0, 0.0], [0.0, -1.0]]

[[ts_fuzzy.rule]]
A = [[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]
"#,
    );
    assert_eq!(
        headlines(&err),
        "inline.toml:17:1: `ts_fuzzy.rule[2].A` is 3×3 but `ts_fuzzy.rule[1].A` is 2×2: expected 2×2"
    );
    let err = bad_text(
        r#"
[system]
C = [[1.0]]
[nonlinearity]
class = "ts_fuzzy"
[ts_fuzzy]
[[ts_fuzzy.premise]]
name = "x1"
grid = [0.0, 1.0, 2.0]
[[ts_fuzzy.rule]]
A = [[-1.0]]
"#,
    );
    assert!(
        err.to_string()
            .contains("1 rules but the grid has 3 = 3 points"),
        "{err}"
    );
    assert!(matches!(err.problems()[0].issue, Issue::Invalid { .. }));
}

#[test]
fn good_minimal_model_defaults() {
    let model = Model::from_toml_str("[system]\nA = [[-1]]\nC = [[2]]\n", "min.toml").unwrap();
    assert_eq!(
        (model.n(), model.m(), model.p(), model.l_f(), model.l_d1()),
        (1, 0, 1, 0, 0)
    );
    assert_eq!(model.class_name(), "linear");
    assert!(model.validate().is_ok());
    // Scientific notation and underscores.
    let model = Model::from_toml_str(
        "[system]\nA = [[-1.5e3, 2_000.0], [1E-7, 0]]\nC = [[1, 0]]\n",
        "s.toml",
    )
    .unwrap();
    assert_eq!(model.rules[0].a[(0, 0)], -1500.0);
    assert_eq!(model.rules[0].a[(0, 1)], 2000.0);
    assert_eq!(model.rules[0].a[(1, 0)], 1e-7);
}

#[test]
fn validate_catches_code_built_mistakes() {
    let mut model = Model::from_toml_str("[system]\nA = [[-1]]\nC = [[2]]\n", "min.toml").unwrap();
    model.rules[0].b_d1 = nalgebra::DMatrix::zeros(2, 1);
    let err = model.validate().err().unwrap();
    assert_eq!(
        err.to_string(),
        "min.toml: `B_d1` is 2×1 but `A` is 1×1: expected 1 row"
    );
}

#[test]
fn indices_are_positive_integers_and_say_so() {
    let text = |output: &str| {
        format!(
            "[system]\nA = [[-1.0]]\nC = [[1.0]]\n\n[[fault]]\nkind = \"sensor\"\noutput = {output}\n"
        )
    };
    assert_eq!(
        headlines(&bad_text(&text("0"))),
        "inline.toml:7:10: `fault[1].output`: expected a positive integer (numbering starts at \
         1), found an integer (0)"
    );
    assert_eq!(
        headlines(&bad_text(&text("\"1\""))),
        "inline.toml:7:10: `fault[1].output`: expected a positive integer (numbering starts at \
         1), found a string (\"1\")"
    );
}
