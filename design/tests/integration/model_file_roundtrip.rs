//! Property: the model file `turbine_ts::to_toml` writes reads back (`Model::from_toml_str`) to
//! the same model bit for bit, for any grid of the operating range, any state matrices of the
//! rules (finite entries of every magnitude), names with quotes, backslashes and non-ASCII, and
//! any header text.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use estimation::model::Model;
use fdid_design::turbine_ts::{self, AeroModel, TsGrid, TurbineParams};
use proptest::prelude::*;

/// 2 or 3 strictly increasing points in `[lo, hi]`.
fn axis(lo: f64, hi: f64) -> impl Strategy<Value = Vec<f64>> {
    proptest::collection::btree_set(0..1000_u32, 2..=3).prop_map(move |ticks| {
        ticks
            .into_iter()
            .map(|t| lo + (hi - lo) * f64::from(t) / 1000.0)
            .collect()
    })
}

fn grid() -> impl Strategy<Value = TsGrid> {
    (axis(0.05, 3.0), axis(-2.0, 30.0), axis(1.0, 15.0)).prop_map(|(w, b, l)| TsGrid {
        rotor_speed_rad_s: w,
        pitch_deg: b,
        tip_speed_ratio: l,
    })
}

fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>().prop_filter("finite", |x| x.is_finite()),
        -10.0..10.0_f64,
        Just(-0.0),
        Just(f64::MIN_POSITIVE / 8.0),
    ]
}

fn bits(m: &nalgebra::DMatrix<f64>) -> Vec<u64> {
    m.iter().map(|x| x.to_bits()).collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn a_model_file_reads_back_as_written(
        grid in grid(),
        entries in proptest::collection::vec(finite(), 64),
        name in "[a-zA-Z0-9 \"\\\\é_-]{0,16}",
        state in "[a-z_\"\\\\σ]{1,8}",
        header in "[a-zA-Z0-9 .,\n#é]{0,40}",
    ) {
        let mut model =
            turbine_ts::build_model(&TurbineParams::BENCHMARK, &AeroModel::default(), &grid)
                .unwrap();
        model.name = Some(name);
        if let Some(first) = model.state_names.first_mut() {
            first.clone_from(&state);
        }
        for (i, rule) in model.rules.iter_mut().enumerate() {
            for (k, a) in rule.a.iter_mut().enumerate() {
                *a = entries[(i * 7 + k) % entries.len()];
            }
        }
        let text = turbine_ts::to_toml(&model, &grid, &header);
        let back = Model::from_toml_str(&text, "round-trip.toml")
            .unwrap_or_else(|e| panic!("{e}\n{text}"));
        prop_assert_eq!(&back.name, &model.name);
        prop_assert_eq!(&back.state_names, &model.state_names);
        prop_assert_eq!(back.rules.len(), model.rules.len());
        for (b, m) in back.rules.iter().zip(&model.rules) {
            for (x, y) in [(&b.a, &m.a), (&b.b, &m.b), (&b.c, &m.c), (&b.b_f, &m.b_f), (&b.b_d1, &m.b_d1), (&b.b_d2, &m.b_d2)] {
                prop_assert_eq!(x.shape(), y.shape());
                prop_assert_eq!(bits(x), bits(y));
            }
        }
        prop_assert_eq!(bits(&back.d_d), bits(&model.d_d));
        prop_assert_eq!(&back.faults, &model.faults);
        prop_assert_eq!(&back.nonlinearity, &model.nonlinearity);
    }
}
