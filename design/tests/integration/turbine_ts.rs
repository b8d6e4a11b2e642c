//! The wind-turbine T-S model builder (`fdid_design::turbine_ts`, thesis sections 7.2–7.3):
//! structure, the thesis's Appendix 3 numbers, the model-file round trip, the shipped file and
//! the grid independence of `TĀ_i`.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::Path;

use estimation::Augmented;
use estimation::gains::FixedGains;
use estimation::linalg::DEFAULT_RANK_TOLERANCE;
use estimation::model::{FaultKind, Model};
use fdid_design::turbine_ts::{
    self, AeroModel, AeroTable, B_U, TsGrid, TurbineParams, TurbineTsError,
};
use nalgebra::DMatrix;

fn table_path() -> String {
    format!(
        "{}/../../shared/benchmark/cq_table.csv",
        env!("CARGO_MANIFEST_DIR")
    )
}

/// The benchmark's `C_q` table (reference data), when present.
fn benchmark_table() -> Option<AeroModel> {
    let path = table_path();
    if !Path::new(&path).exists() {
        eprintln!("skipping: {path} is absent");
        return None;
    }
    Some(AeroModel::Table(
        AeroTable::load(Path::new(&path), None).unwrap(),
    ))
}

/// `true` when `value` rounds to `printed` at the precision it was printed with (at most 4
/// significant digits).
fn matches_printed(value: f64, printed: f64, digits: i32) -> bool {
    let digits = digits.min(4);
    let magnitude = printed.abs().log10().floor() as i32;
    let half_unit = 0.5 * 10f64.powi(magnitude - digits + 1);
    (value - printed).abs() <= half_unit * (1.0 + 1e-9)
}

/// Appendix 3's printed `A_ltk(1,1)` with its significant digits: `((l, τ, k), value, digits)`
/// (1-based; the appendix prints 17 of the 24 matrices).
const APPENDIX_A11: [((usize, usize, usize), f64, i32); 17] = [
    ((1, 1, 1), 0.0152, 3),
    ((1, 1, 2), 0.0017, 2),
    ((1, 1, 3), -2.115e-5, 4),
    ((1, 2, 1), 0.0222, 3),
    ((1, 2, 2), -2.768e-4, 4),
    ((2, 1, 1), 0.7204, 4),
    ((2, 1, 2), 0.0803, 3),
    ((2, 1, 3), -3.4213e-4, 5),
    ((2, 2, 1), 1.0529, 5),
    ((2, 2, 2), -0.0125, 3),
    ((2, 2, 3), -0.0440, 3),
    ((2, 3, 1), 1.5516, 5),
    ((2, 3, 2), -0.2104, 4),
    ((2, 3, 3), -0.2289, 4),
    ((2, 4, 1), -1.1083, 5),
    ((2, 4, 2), -0.5598, 4),
    ((2, 4, 3), -0.5404, 4),
];

fn rule_index(grid: &TsGrid, (l, t, k): (usize, usize, usize)) -> usize {
    ((l - 1) * grid.pitch_deg.len() + (t - 1)) * grid.tip_speed_ratio.len() + (k - 1)
}

/// Which printed values the builder reproduces on `grid`.
fn reproduced(grid: &TsGrid, aero: &AeroModel) -> Vec<(usize, usize, usize)> {
    let a11 = turbine_ts::rule_a11(&TurbineParams::BENCHMARK, aero, grid).unwrap();
    APPENDIX_A11
        .iter()
        .filter(|(ltk, printed, digits)| {
            let value = a11[rule_index(grid, *ltk)];
            eprintln!("A_{ltk:?}(1,1): built {value:.6e}, printed {printed:e}");
            matches_printed(value, *printed, *digits)
        })
        .map(|(ltk, _, _)| *ltk)
        .collect()
}

#[test]
fn appendix_grid_reproduces_all_printed_a11() {
    let Some(aero) = benchmark_table() else {
        return;
    };
    let got = reproduced(&TsGrid::thesis_appendix(), &aero);
    assert_eq!(got.len(), 17, "reproduced only {got:?}");
}

#[test]
fn text_grid_reproduces_only_the_first_three() {
    let Some(aero) = benchmark_table() else {
        return;
    };
    let got = reproduced(&TsGrid::thesis_text(), &aero);
    assert_eq!(got, vec![(1, 1, 1), (1, 1, 2), (1, 1, 3)]);
}

#[test]
fn structure_of_the_model() {
    let aero = benchmark_table().unwrap_or_default();
    let grid = TsGrid::default();
    assert_eq!(grid, TsGrid::operating_range());
    let model = turbine_ts::build_model(&TurbineParams::BENCHMARK, &aero, &grid).unwrap();
    model.validate().unwrap();
    assert_eq!(model.rules.len(), 24);
    assert_eq!((model.n(), model.m(), model.p()), (6, 2, 4));
    assert_eq!(
        (model.l_f(), model.l_d1(), model.l_d2(), model.l_dw()),
        (2, 1, 2, 4)
    );
    assert_eq!(model.class_name(), "ts_fuzzy");
    assert_eq!(model.d_d, DMatrix::identity(4, 4));
    let mut d_f = DMatrix::zeros(4, 2);
    d_f[(0, 1)] = 1.0;
    assert_eq!(model.d_f, d_f);
    assert!(matches!(
        model.faults[0].kind,
        FaultKind::Actuator { input: Some(0) }
    ));
    assert!(matches!(
        model.faults[1].kind,
        FaultKind::Sensor { output: 0 }
    ));
    let a11 = turbine_ts::rule_a11(&TurbineParams::BENCHMARK, &aero, &grid).unwrap();
    let reference = turbine::LinearModel::with_a11(&TurbineParams::BENCHMARK, 0.0);
    for (i, rule) in model.rules.iter().enumerate() {
        // B_fa = [0 0 0 0 0 α_gc]ᵀ, second column zero.
        let mut b_f = DMatrix::zeros(6, 2);
        b_f[(5, 0)] = 50.0;
        assert_eq!(rule.b_f, b_f, "rule {i}");
        let mut e1 = DMatrix::zeros(6, 1);
        e1[(0, 0)] = 1.0;
        assert_eq!(rule.b_d1, e1);
        assert_eq!(rule.b_d2, DMatrix::from_fn(6, 2, |r, c| B_U[r][c]));
        // Only A_11 depends on the rule.
        for r in 0..6 {
            for c in 0..6 {
                let expected = if (r, c) == (0, 0) {
                    a11[i]
                } else {
                    reference.a[(r, c)]
                };
                assert_eq!(rule.a[(r, c)], expected, "rule {i} A[{r},{c}]");
            }
        }
    }
    // Memberships: weight 1 at a grid point, convex sum elsewhere.
    let fuzzy = model.fuzzy().unwrap();
    let w = fuzzy.weights(&[1.75, 5.0, 6.5]).unwrap();
    assert_eq!(w[rule_index(&grid, (2, 2, 2))], 1.0);
    let w = fuzzy.weights(&[1.2, 20.0, 7.3]).unwrap();
    assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
    assert_eq!(w.iter().filter(|&&h| h > 0.0).count(), 8);
    // Clamped at the ends.
    let w = fuzzy.weights(&[0.1, -5.0, 20.0]).unwrap();
    assert_eq!(w[rule_index(&grid, (1, 1, 3))], 1.0);
}

#[test]
fn model_file_round_trip_is_exact() {
    let aero = benchmark_table().unwrap_or_default();
    for grid in [
        TsGrid::operating_range(),
        TsGrid::thesis_text(),
        TsGrid::thesis_appendix(),
    ] {
        let model = turbine_ts::build_model(&TurbineParams::BENCHMARK, &aero, &grid).unwrap();
        let text = turbine_ts::to_toml(&model, &grid, "test header\n\nsecond line");
        assert!(text.starts_with("# test header\n#\n# second line\n"));
        let back = Model::from_toml_str(&text, "round-trip.toml")
            .unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!(back.rules, model.rules);
        assert_eq!(back.d_f, model.d_f);
        assert_eq!(back.d_d, model.d_d);
        assert_eq!(back.d, model.d);
        assert_eq!(back.faults, model.faults);
        assert_eq!(back.nonlinearity, model.nonlinearity);
        assert_eq!(back.state_names, model.state_names);
    }
}

#[test]
fn shipped_model_file() {
    let path = format!(
        "{}/../examples/turbine-ts-model.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let shipped = Model::load(&path).unwrap_or_else(|e| panic!("{e}"));
    shipped.validate().unwrap();
    let fuzzy = shipped.fuzzy().unwrap();
    let grid = TsGrid::default();
    let axes: Vec<&Vec<f64>> = fuzzy.premises.iter().map(|p| &p.grid).collect();
    assert_eq!(
        axes,
        vec![
            &grid.rotor_speed_rad_s,
            &grid.pitch_deg,
            &grid.tip_speed_ratio
        ]
    );
    // Generated from the benchmark table while the shipped analytic model is unfitted; then
    // it must equal the builder's output exactly.
    let text = std::fs::read_to_string(&path).unwrap();
    if text.contains("cq_table.csv")
        && let Some(aero) = benchmark_table()
    {
        let built = turbine_ts::build_model(&TurbineParams::BENCHMARK, &aero, &grid).unwrap();
        assert_eq!(shipped.rules, built.rules);
        assert_eq!(shipped.faults, built.faults);
        assert_eq!(shipped.d_d, built.d_d);
    }
}

/// The rules differ only in `A_11` and `e_1` is the decoupled direction, so `TĀ_i` is the
/// same for every rule (and every grid).
#[test]
fn t_a_bar_is_rule_independent() {
    let aero = benchmark_table().unwrap_or_default();
    let model =
        turbine_ts::build_model(&TurbineParams::BENCHMARK, &aero, &TsGrid::thesis_appendix())
            .unwrap();
    let aug = Augmented::new(&model).unwrap();
    let fixed = FixedGains::with_h_star(&aug, DEFAULT_RANK_TOLERANCE).unwrap();
    let first = &fixed.a1[0];
    let scale = first.amax();
    for (i, a1) in fixed.a1.iter().enumerate() {
        let diff = (a1 - first).amax();
        assert!(diff <= 1e-12 * scale, "rule {i}: |TĀ_i − TĀ_1| = {diff:e}");
    }
}

#[test]
fn bad_grids_are_refused() {
    let aero = AeroModel::default();
    let p = TurbineParams::BENCHMARK;
    let g = TsGrid {
        pitch_deg: vec![5.0, 5.0],
        ..TsGrid::default()
    };
    assert!(matches!(
        turbine_ts::build_model(&p, &aero, &g),
        Err(TurbineTsError::Grid {
            axis: "pitch_deg",
            ..
        })
    ));
    let g = TsGrid {
        tip_speed_ratio: vec![0.0, 7.0],
        ..TsGrid::default()
    };
    assert!(turbine_ts::build_model(&p, &aero, &g).is_err());
    let mut g = TsGrid::default();
    g.rotor_speed_rad_s.clear();
    assert!(turbine_ts::build_model(&p, &aero, &g).is_err());
    let g = TsGrid {
        rotor_speed_rad_s: vec![f64::NAN],
        ..TsGrid::default()
    };
    assert!(turbine_ts::build_model(&p, &aero, &g).is_err());
}
