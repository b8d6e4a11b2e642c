//! Aerodynamic coefficients against the benchmark's reference tables in `../shared/benchmark/`.
//!
//! The tables are reference data for tests only (the product ships [`AnalyticAero::SHIPPED`]);
//! these tests fail, and say why, when the tables are missing.

// A test crate: its helpers may panic like the tests themselves.
#![allow(clippy::unwrap_used, clippy::panic)]

use std::path::{Path, PathBuf};

use turbine::aero::MIN_TIP_SPEED_RATIO;
use turbine::{AeroModel, AeroTable, AeroTableError, AnalyticAero, CoefficientKind};

const BENCHMARK_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/benchmark/");

/// The benchmark tables hold integer multiples of this quantum (both the `C_q` and the `C_p`
/// table), so `|C_p − λ C_q| ≤ QUANTUM/2 · (1 + λ)` between the two files.
const QUANTUM: f64 = 0.0009;

fn reference_path(name: &str) -> PathBuf {
    let path = Path::new(BENCHMARK_DIR).join(name);
    assert!(
        path.is_file(),
        "reference table {} is missing: the aerodynamics tests need the benchmark's \
         cq_table.csv and cp_table.csv in {BENCHMARK_DIR} (shared reference data, not part of \
         the product)",
        path.display()
    );
    path
}

fn load(name: &str) -> AeroTable {
    let path = reference_path(name);
    match AeroTable::load(&path, None) {
        Ok(table) => table,
        Err(e) => panic!("cannot load {}: {e}", path.display()),
    }
}

/// The file read independently of `AeroTable`: (λ axis, β axis, rows).
fn read_plain(name: &str) -> (Vec<f64>, Vec<f64>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(reference_path(name)).unwrap();
    let mut lines = text
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
    let header = lines.next().unwrap();
    let pitches = header
        .split(',')
        .skip(1)
        .map(|c| c.trim().parse().unwrap())
        .collect();
    let mut lambdas = Vec::new();
    let mut rows = Vec::new();
    for line in lines {
        let cells: Vec<f64> = line.split(',').map(|c| c.trim().parse().unwrap()).collect();
        lambdas.push(cells[0]);
        rows.push(cells[1..].to_vec());
    }
    (lambdas, pitches, rows)
}

#[test]
fn kind_is_read_from_the_header_comment() {
    assert_eq!(load("cq_table.csv").kind(), CoefficientKind::Cq);
    assert_eq!(load("cp_table.csv").kind(), CoefficientKind::Cp);
    let stated = AeroTable::load(&reference_path("cq_table.csv"), Some(CoefficientKind::Cq));
    assert_eq!(stated.map(|t| t.kind()), Ok(CoefficientKind::Cq));
}

#[test]
fn grid_nodes_reproduce_the_file_exactly() {
    for name in ["cq_table.csv", "cp_table.csv"] {
        let table = load(name);
        let (lambdas, pitches, rows) = read_plain(name);
        assert_eq!(table.tip_speed_ratios(), lambdas.as_slice(), "{name}");
        assert_eq!(table.pitches_deg(), pitches.as_slice(), "{name}");
        assert_eq!(lambdas.len(), 25, "{name}: λ = 1..13 step 0.5");
        assert_eq!(pitches.len(), 33, "{name}: β = −2..95°");
        for (i, &lambda) in lambdas.iter().enumerate() {
            for (j, &pitch) in pitches.iter().enumerate() {
                let stored = rows[i][j];
                assert_eq!(table.grid_value(i, j), Some(stored), "{name} [{i}][{j}]");
                let looked_up = match table.kind() {
                    CoefficientKind::Cq => table.cq(lambda, pitch),
                    CoefficientKind::Cp => table.cp(lambda, pitch),
                };
                assert_eq!(
                    looked_up.to_bits(),
                    stored.to_bits(),
                    "{name} at λ={lambda}, β={pitch}"
                );
            }
        }
        assert_eq!(table.grid_value(lambdas.len(), 0), None);
        assert_eq!(table.grid_value(0, pitches.len()), None);
    }
}

#[test]
fn midpoint_of_a_cell_is_the_average_of_its_corners() {
    let table = load("cq_table.csv");
    let lambdas = table.tip_speed_ratios().to_vec();
    let pitches = table.pitches_deg().to_vec();
    for i in 0..lambdas.len() - 1 {
        for j in 0..pitches.len() - 1 {
            let corners = [(i, j), (i, j + 1), (i + 1, j), (i + 1, j + 1)]
                .map(|(a, b)| table.grid_value(a, b).unwrap());
            let average = corners.iter().sum::<f64>() / 4.0;
            let lambda = 0.5 * (lambdas[i] + lambdas[i + 1]);
            let pitch = 0.5 * (pitches[j] + pitches[j + 1]);
            let got = table.cq(lambda, pitch);
            assert!(
                (got - average).abs() <= 1e-12,
                "cell ({i},{j}): {got} vs {average}"
            );
            // Midpoint of an edge: average of its two end nodes (the β axis is non-uniform).
            let edge = table.cq(lambdas[i], pitch);
            assert!((edge - 0.5 * (corners[0] + corners[1])).abs() <= 1e-12);
        }
    }
}

/// Linear extrapolation along one axis from the two nearest grid lines.
fn extrapolate(x: f64, x0: f64, x1: f64, v0: f64, v1: f64) -> f64 {
    v0 + (x - x0) / (x1 - x0) * (v1 - v0)
}

#[test]
fn linear_extrapolation_beyond_both_ends_of_both_axes() {
    let table = load("cq_table.csv");
    let lambdas = table.tip_speed_ratios().to_vec();
    let pitches = table.pitches_deg().to_vec();
    let (nl, nb) = (lambdas.len(), pitches.len());
    let v = |i: usize, j: usize| table.grid_value(i, j).unwrap();
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * (1.0 + b.abs());

    for j in [0, 6, 15, nb - 1] {
        let beta = pitches[j];
        // Below λ = 1 and above λ = 13, at a grid pitch.
        let below = extrapolate(0.2, lambdas[0], lambdas[1], v(0, j), v(1, j));
        assert!(close(table.cq(0.2, beta), below), "λ = 0.2, β = {beta}");
        let above = extrapolate(
            15.0,
            lambdas[nl - 2],
            lambdas[nl - 1],
            v(nl - 2, j),
            v(nl - 1, j),
        );
        assert!(close(table.cq(15.0, beta), above), "λ = 15, β = {beta}");
    }
    for i in [0, 7, 14, nl - 1] {
        let lambda = lambdas[i];
        // Below β = −2° and above β = 95°, at a grid λ (end intervals 0.5° and 5° wide).
        let below = extrapolate(-5.0, pitches[0], pitches[1], v(i, 0), v(i, 1));
        assert!(
            close(table.cq(lambda, -5.0), below),
            "λ = {lambda}, β = −5°"
        );
        let above = extrapolate(
            100.0,
            pitches[nb - 2],
            pitches[nb - 1],
            v(i, nb - 2),
            v(i, nb - 1),
        );
        assert!(
            close(table.cq(lambda, 100.0), above),
            "λ = {lambda}, β = 100°"
        );
    }
    // Outside on both axes at once: linear in each direction from the corner cell.
    let low_corner = {
        let a = extrapolate(-4.0, pitches[0], pitches[1], v(0, 0), v(0, 1));
        let b = extrapolate(-4.0, pitches[0], pitches[1], v(1, 0), v(1, 1));
        extrapolate(0.0, lambdas[0], lambdas[1], a, b)
    };
    assert!(close(table.cq(0.0, -4.0), low_corner));
    let high_corner = {
        let a = extrapolate(
            99.0,
            pitches[nb - 2],
            pitches[nb - 1],
            v(nl - 2, nb - 2),
            v(nl - 2, nb - 1),
        );
        let b = extrapolate(
            99.0,
            pitches[nb - 2],
            pitches[nb - 1],
            v(nl - 1, nb - 2),
            v(nl - 1, nb - 1),
        );
        extrapolate(14.0, lambdas[nl - 2], lambdas[nl - 1], a, b)
    };
    assert!(close(table.cq(14.0, 99.0), high_corner));
}

#[test]
fn cq_and_cp_tables_agree_within_their_quantisation() {
    let cq = load("cq_table.csv");
    let cp = load("cp_table.csv");
    assert_eq!(cq.tip_speed_ratios(), cp.tip_speed_ratios());
    assert_eq!(cq.pitches_deg(), cp.pitches_deg());
    let mut worst: f64 = 0.0;
    for (i, &lambda) in cq.tip_speed_ratios().iter().enumerate() {
        for (j, &pitch) in cq.pitches_deg().iter().enumerate() {
            for value in [cq.grid_value(i, j).unwrap(), cp.grid_value(i, j).unwrap()] {
                let steps = value / QUANTUM;
                assert!(
                    (steps - steps.round()).abs() < 1e-6,
                    "{value} is not a multiple of {QUANTUM}"
                );
            }
            let tolerance = 0.5 * QUANTUM * (1.0 + lambda) + 1e-9;
            // Each table answers the other coefficient: C_p = λ C_q and C_q = C_p / λ.
            let d_cp = (cq.cp(lambda, pitch) - cp.cp(lambda, pitch)).abs();
            assert!(
                d_cp <= tolerance,
                "C_p at λ={lambda}, β={pitch}: differs by {d_cp}"
            );
            let d_cq = (cq.cq(lambda, pitch) - cp.cq(lambda, pitch)).abs();
            assert!(
                d_cq <= tolerance / lambda,
                "C_q at λ={lambda}, β={pitch}: differs by {d_cq}"
            );
            worst = worst.max(d_cp / (1.0 + lambda));
        }
    }
    println!(
        "max |C_p − λ C_q| / (1 + λ) between the two files: {worst:.6} (bound {:.6})",
        0.5 * QUANTUM
    );
}

#[test]
fn cp_table_answers_a_finite_cq_near_standstill() {
    let cp = load("cp_table.csv");
    for pitch in [-2.0, 0.0, 20.0, 90.0] {
        let at_guard = cp.cq(MIN_TIP_SPEED_RATIO, pitch);
        assert!(at_guard.is_finite());
        for lambda in [0.0, 1e-9, 0.05, -1.0] {
            assert_eq!(cp.cq(lambda, pitch), at_guard, "λ = {lambda}, β = {pitch}");
        }
    }
    let cq = load("cq_table.csv");
    assert!(cq.cq(0.0, 0.0).is_finite());
    assert_eq!(cq.cp(0.0, 0.0), 0.0);
}

// ---------------------------------------------------------------------------------------------
// Errors
// ---------------------------------------------------------------------------------------------

const COMMENT: &str = "# Cq(lambda, beta) test table";

fn parse_err(text: &str, kind: Option<CoefficientKind>) -> AeroTableError {
    match AeroTable::parse(text, "t.csv", kind) {
        Ok(table) => panic!("expected an error, parsed {table:?}"),
        Err(e) => e,
    }
}

#[test]
fn error_empty_file() {
    for text in ["", "\n  \n\n"] {
        let e = parse_err(text, Some(CoefficientKind::Cq));
        assert_eq!(e.line(), Some(1));
        assert_eq!(
            e.to_string(),
            "t.csv:1: expected a C_q or C_p table, found an empty file"
        );
    }
}

#[test]
fn error_missing_header_row() {
    let e = parse_err(&format!("{COMMENT}\n1,0.1,0.2\n2,0.3,0.4\n"), None);
    assert_eq!(e.line(), Some(2));
    assert!(
        e.to_string().starts_with("t.csv:2: expected a header row"),
        "{e}"
    );
    assert!(e.to_string().ends_with("found a data row"), "{e}");

    let e = parse_err(&format!("{COMMENT}\n# nothing else\n"), None);
    assert_eq!(e.line(), Some(3));
    assert!(e.to_string().contains("found the end of the file"), "{e}");
}

#[test]
fn error_non_numeric_cell_names_the_column() {
    let text = format!("{COMMENT}\nlambda\\beta_deg,0,10\n1,0.1,0.2\n2,0.3,abc\n");
    let e = parse_err(&text, None);
    assert_eq!(
        e.to_string(),
        "t.csv:4: column `beta=10`: expected a number, found `abc`"
    );
    assert_eq!(
        (e.line(), e.column_index(), e.column_name()),
        (Some(4), Some(3), Some("beta=10"))
    );
    assert_eq!(e.source_name(), "t.csv");
    assert_eq!(e.expected(), "expected a number, found `abc`");

    let text = format!("{COMMENT}\nlambda\\beta_deg,0,10\n1,0.1,0.2\nx,0.3,0.4\n");
    let e = parse_err(&text, None);
    assert_eq!(
        e.to_string(),
        "t.csv:4: column `lambda`: expected a tip-speed ratio, found `x`"
    );

    let text = format!("{COMMENT}\nlambda\\beta_deg,0,ten\n1,0.1,0.2\n");
    let e = parse_err(&text, None);
    assert_eq!(
        e.to_string(),
        "t.csv:2: column 3: expected a pitch angle in degrees, found `ten`"
    );

    let text = format!("{COMMENT}\nlambda\\beta_deg,0,10\n1,0.1,\n2,0.3,0.4\n");
    let e = parse_err(&text, None);
    assert_eq!(
        e.to_string(),
        "t.csv:3: column `beta=10`: expected a number, found an empty cell"
    );
}

#[test]
fn error_ragged_row_says_how_many_cells() {
    let text = format!("{COMMENT}\nlambda\\beta_deg,0,5,10\n1,0.1,0.2,0.3\n2,0.3,0.4\n");
    let e = parse_err(&text, None);
    assert_eq!(
        e.to_string(),
        "t.csv:4: expected 4 cells (λ and 3 pitch angles), found 3"
    );
    let text = format!("{COMMENT}\nlambda\\beta_deg,0,5\n1,0.1,0.2,0.3\n2,0.3,0.4\n");
    let e = parse_err(&text, None);
    assert_eq!(
        e.to_string(),
        "t.csv:3: expected 3 cells (λ and 2 pitch angles), found 4"
    );
}

#[test]
fn error_axis_not_strictly_increasing() {
    let text = format!("{COMMENT}\nlambda\\beta_deg,0,10,5\n1,0.1,0.2,0.3\n2,0.3,0.4,0.5\n");
    let e = parse_err(&text, None);
    assert_eq!(
        e.to_string(),
        "t.csv:2: column 4: expected strictly increasing pitch angles, found `5` after `10`"
    );
    let text = format!("{COMMENT}\nlambda\\beta_deg,0,10\n1,0.1,0.2\n2,0.3,0.4\n2,0.5,0.6\n");
    let e = parse_err(&text, None);
    assert_eq!(
        e.to_string(),
        "t.csv:5: column `lambda`: expected strictly increasing tip-speed ratios, found `2` after `2`"
    );
    let text = format!("{COMMENT}\nlambda\\beta_deg,0,0\n1,0.1,0.2\n2,0.3,0.4\n");
    assert_eq!(parse_err(&text, None).line(), Some(2));
}

#[test]
fn error_nan_and_infinity() {
    for (text, line, column) in [
        (
            "lambda\\beta_deg,0,10\n1,0.1,0.2\n2,NaN,0.4\n",
            4,
            "column `beta=0`",
        ),
        (
            "lambda\\beta_deg,0,10\n1,0.1,inf\n2,0.3,0.4\n",
            3,
            "column `beta=10`",
        ),
        (
            "lambda\\beta_deg,0,10\n1,0.1,0.2\n-infinity,0.3,0.4\n",
            4,
            "column `lambda`",
        ),
        (
            "lambda\\beta_deg,0,inf\n1,0.1,0.2\n2,0.3,0.4\n",
            2,
            "column 3",
        ),
    ] {
        let e = parse_err(&format!("{COMMENT}\n{text}"), None);
        let message = e.to_string();
        assert!(
            message.starts_with(&format!("t.csv:{line}: {column}: expected ")),
            "{message}"
        );
        assert!(message.contains("(finite)"), "{message}");
    }
}

#[test]
fn error_too_few_rows_or_columns() {
    let e = parse_err(
        &format!("{COMMENT}\nlambda\\beta_deg,0,10\n1,0.1,0.2\n"),
        None,
    );
    assert_eq!(
        e.to_string(),
        "t.csv:4: expected at least two tip-speed-ratio rows, found 1"
    );
    let e = parse_err(
        &format!("{COMMENT}\nlambda\\beta_deg,0\n1,0.1\n2,0.2\n"),
        None,
    );
    assert_eq!(e.line(), Some(2));
    assert!(e.to_string().contains("at least two pitch angles"), "{e}");
}

#[test]
fn error_unknown_or_contradictory_kind() {
    let body = "lambda\\beta_deg,0,10\n1,0.1,0.2\n2,0.3,0.4\n";
    let e = parse_err(&format!("# some table\n{body}"), None);
    let message = e.to_string();
    assert!(
        message.starts_with("t.csv:1: cannot tell whether the table holds C_q or C_p: state it"),
        "{message}"
    );
    assert!(
        message.contains("# Cq(") && message.contains("# Cp("),
        "{message}"
    );

    // Stating the kind makes the same text load.
    let table = AeroTable::parse(
        &format!("# some table\n{body}"),
        "t.csv",
        Some(CoefficientKind::Cp),
    );
    assert_eq!(table.map(|t| t.kind()), Ok(CoefficientKind::Cp));

    let e = parse_err(&format!("{COMMENT}\n{body}"), Some(CoefficientKind::Cp));
    assert_eq!(
        e.to_string(),
        "t.csv:1: expected a C_p table as stated by the caller, found a C_q comment"
    );
    let e = parse_err(&format!("{COMMENT}\n# Cp(lambda, beta)\n{body}"), None);
    assert_eq!(e.line(), Some(2));
}

#[test]
fn error_unreadable_file_names_the_path() {
    let path = Path::new(BENCHMARK_DIR).join("no_such_table.csv");
    let e = match AeroTable::load(&path, None) {
        Ok(_) => panic!("loaded a missing file"),
        Err(e) => e,
    };
    assert_eq!(e.line(), None);
    assert!(
        e.to_string().starts_with(&path.display().to_string()),
        "{e}"
    );
    assert!(
        e.to_string()
            .contains("no_such_table.csv: expected a readable table file"),
        "{e}"
    );
}

#[test]
fn load_errors_carry_the_file_path() {
    let dir = std::env::temp_dir().join(format!("turbine-aero-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("cq_table.csv");
    std::fs::write(
        &path,
        format!("{COMMENT}\nlambda\\beta_deg,0,10\n1,0.1,0.2\n2,0.3,0.4\n3,abc,0.2\n"),
    )
    .unwrap();
    let e = AeroTable::load(&path, None).unwrap_err();
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(
        e.to_string(),
        format!(
            "{}:5: column `beta=0`: expected a number, found `abc`",
            path.display()
        )
    );
}

// ---------------------------------------------------------------------------------------------
// The shipped analytic model against the benchmark's C_p table
// ---------------------------------------------------------------------------------------------

fn in_operating_region(lambda: f64, pitch_deg: f64) -> bool {
    (3.0..=13.0).contains(&lambda) && (-2.0..=30.0).contains(&pitch_deg)
}

/// Distances of a model from the `C_p` table over a region.
#[derive(Debug, Default)]
struct Distance {
    cells: usize,
    sum_sq: f64,
    max_abs: f64,
    max_at: (f64, f64),
    /// Both sides clipped at 0 (the way DESIGN.md §3 quotes its RMS anchors).
    sum_sq_clipped: f64,
}

impl Distance {
    fn add(&mut self, lambda: f64, pitch: f64, model: f64, table: f64) {
        let e = model - table;
        self.cells += 1;
        self.sum_sq += e * e;
        if e.abs() > self.max_abs {
            self.max_abs = e.abs();
            self.max_at = (lambda, pitch);
        }
        let c = model.max(0.0) - table.max(0.0);
        self.sum_sq_clipped += c * c;
    }
    fn rms(&self) -> f64 {
        (self.sum_sq / self.cells as f64).sqrt()
    }
    fn rms_clipped(&self) -> f64 {
        (self.sum_sq_clipped / self.cells as f64).sqrt()
    }
}

fn distance(table: &AeroTable, model: impl Fn(f64, f64) -> f64) -> (Distance, Distance) {
    let (mut whole, mut operating) = (Distance::default(), Distance::default());
    for (i, &lambda) in table.tip_speed_ratios().iter().enumerate() {
        for (j, &pitch) in table.pitches_deg().iter().enumerate() {
            let reference = table.grid_value(i, j).unwrap();
            let value = model(lambda, pitch);
            whole.add(lambda, pitch, value, reference);
            if in_operating_region(lambda, pitch) {
                operating.add(lambda, pitch, value, reference);
            }
        }
    }
    (whole, operating)
}

/// The textbook Heier formula (β in degrees), only to show the metric matches DESIGN.md §3.
fn textbook_heier(lambda: f64, pitch: f64) -> f64 {
    // β = −1° is a pole of the textbook form; nudge off it.
    let pitch = if pitch == -1.0 { -1.0001 } else { pitch };
    let inv = 1.0 / (lambda + 0.08 * pitch) - 0.035 / (pitch * pitch * pitch + 1.0);
    0.5176 * (116.0 * inv - 0.4 * pitch - 5.0) * (-21.0 * inv).exp() + 0.0068 * lambda
}

/// Maximum of `C_p` over λ ∈ [1, 13] (step 0.01) and β ∈ [−2°, 30°] (step 0.05°).
fn cp_max(model: &AnalyticAero) -> (f64, f64, f64) {
    let mut best = (f64::MIN, 0.0, 0.0);
    for il in 0..=1200 {
        let lambda = 1.0 + 0.01 * f64::from(il);
        for ib in 0..=640 {
            let pitch = -2.0 + 0.05 * f64::from(ib);
            let cp = model.cp(lambda, pitch);
            if cp > best.0 {
                best = (cp, lambda, pitch);
            }
        }
    }
    best
}

#[test]
fn shipped_model_against_the_benchmark_cp_table() {
    let table = load("cp_table.csv");
    let model = AnalyticAero::SHIPPED;
    let (whole, operating) = distance(&table, |l, b| model.cp(l, b));
    let (heier_whole, heier_operating) = distance(&table, textbook_heier);
    let (cp_max, lambda_at_max, pitch_at_max) = cp_max(&model);

    println!(
        "shipped analytic C_p vs {}:",
        reference_path("cp_table.csv").display()
    );
    for (name, d) in [("whole table", &whole), ("operating region", &operating)] {
        println!(
            "  {name:<16} ({:3} cells): RMS {:.4}, max |error| {:.4} at λ = {}, β = {}°; \
             RMS with C_p clipped at 0: {:.4}",
            d.cells,
            d.rms(),
            d.max_abs,
            d.max_at.0,
            d.max_at.1,
            d.rms_clipped()
        );
    }
    println!("  (operating region: λ ∈ [3, 13], β ∈ [−2°, 30°])");
    println!(
        "  C_p,max = {cp_max:.4} at λ = {lambda_at_max:.2}, β = {pitch_at_max:.2}° (table: 0.4554 at λ = 8)"
    );
    println!(
        "  for comparison, textbook Heier: RMS {:.4} whole / {:.4} operating; clipped at 0 \
         {:.4} / {:.4} (DESIGN.md §3 quotes 0.085)",
        heier_whole.rms(),
        heier_operating.rms(),
        heier_whole.rms_clipped(),
        heier_operating.rms_clipped()
    );

    // The metric DESIGN.md quotes (textbook Heier "RMS 0.085") is the clipped one.
    assert!((0.08..0.09).contains(&heier_whole.rms_clipped()));

    assert!((cp_max - 0.455).abs() <= 0.005, "C_p,max = {cp_max}");
    assert!(
        (7.5..=8.5).contains(&lambda_at_max),
        "λ at C_p,max = {lambda_at_max}"
    );
    assert!(pitch_at_max.abs() <= 1.0, "β at C_p,max = {pitch_at_max}");
    assert!(
        whole.rms() <= 0.03,
        "RMS over the whole table {}",
        whole.rms()
    );
    assert!(
        whole.rms_clipped() <= 0.03,
        "clipped RMS over the whole table {}",
        whole.rms_clipped()
    );
    // The monotonicity the pitch loop needs (C_p falling with β at λ ∈ [3, 9]) costs fit quality
    // in the operating region, where the table itself rises with β in places (λ ≤ 5.5): the
    // shipped (constrained) fit is about as close there as over the whole table (unconstrained
    // fits reach ≈ 0.013 there; `fit_aero --unconstrained`).
    assert!(
        operating.rms() <= 0.03,
        "RMS over the operating region {}",
        operating.rms()
    );
    assert!(
        operating.max_abs <= 0.15,
        "max |error| in the operating region {}",
        operating.max_abs
    );
    assert!(
        whole.max_abs <= 0.25,
        "max |error| over the whole table {}",
        whole.max_abs
    );
}

#[test]
fn shipped_model_reaches_rated_power_at_cut_out_wind() {
    // 25 m/s at rated rotor speed (1.705 rad/s, R = 57.5 m): λ ≈ 3.9. Rated aerodynamic power
    // needs C_p = 0.063 there; the pitch controller must find a β in [10°, 40°] giving it.
    let model = AnalyticAero::SHIPPED;
    let lambda = 3.9;
    let target = 0.063;
    let (mut low, mut high) = (10.0, 40.0);
    assert!(model.cp(lambda, low) > target && model.cp(lambda, high) < target);
    for _ in 0..60 {
        let mid = 0.5 * (low + high);
        if model.cp(lambda, mid) > target {
            low = mid;
        } else {
            high = mid;
        }
    }
    println!(
        "C_p(3.9, β) = 0.063 at β = {low:.2}° (table, bilinear: {:.2}°)",
        {
            let table = load("cp_table.csv");
            let (mut a, mut b) = (10.0, 40.0);
            for _ in 0..60 {
                let m = 0.5 * (a + b);
                if table.cp(lambda, m) > target {
                    a = m
                } else {
                    b = m
                }
            }
            a
        }
    );
    assert!((10.0..=40.0).contains(&low));
}

#[test]
fn default_model_is_the_shipped_analytic_one() {
    let model = AeroModel::default();
    assert_eq!(model, AeroModel::Analytic(AnalyticAero::SHIPPED));
    for (lambda, pitch) in [(0.0, 0.0), (3.9, 20.0), (8.0, 0.0), (12.0, 60.0)] {
        assert_eq!(
            model.cq(lambda, pitch),
            AnalyticAero::SHIPPED.cq(lambda, pitch)
        );
        assert_eq!(
            model.cp(lambda, pitch),
            AnalyticAero::SHIPPED.cp(lambda, pitch)
        );
    }
    let table = AeroModel::from(load("cq_table.csv"));
    assert_eq!(table.cq(8.0, 0.0), 0.0567);
    assert!((table.cp(8.0, 0.0) - 8.0 * 0.0567).abs() < 1e-15);
}
