//! Property: any well-formed gains file (random sizes, rule counts, finite entries of every
//! magnitude, names with quotes, newlines and non-ASCII, every kind of option value) is read
//! back by `GainsFile::from_toml_str` exactly as `GainsFile::to_toml_string` wrote it, every
//! number bit for bit.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::collections::BTreeMap;

use estimation::gains_file::{DiscreteInfo, GainsFile, ModelHash, ModelInfo, RuleMatrices, Value};
use nalgebra::DMatrix;
use proptest::prelude::*;

/// A finite `f64` of any magnitude: normal, subnormal, zero of either sign.
fn finite() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>().prop_filter("finite", |x| x.is_finite()),
        -1e3..1e3_f64,
        Just(0.0),
        Just(-0.0),
        Just(f64::MIN_POSITIVE / 4.0),
        Just(f64::MAX),
    ]
}

fn matrix(rows: usize, cols: usize) -> impl Strategy<Value = DMatrix<f64>> {
    proptest::collection::vec(finite(), rows * cols)
        .prop_map(move |v| DMatrix::from_vec(rows, cols, v))
}

/// Text as people and tools write it: quotes, backslashes, newlines, tabs, non-ASCII.
fn text() -> impl Strategy<Value = String> {
    "[a-zA-Z0-9 _.:()=\"'\\\\\n\té°σ→-]{0,16}"
}

fn value() -> impl Strategy<Value = Value> {
    prop_oneof![
        any::<bool>().prop_map(Value::Bool),
        finite().prop_map(Value::Number),
        "[a-zA-Z (3-42)é]{1,12}".prop_map(Value::Text),
        proptest::collection::vec(finite(), 0..4).prop_map(Value::Numbers),
    ]
}

fn rule(n_bar: usize, m: usize, p: usize, discrete: bool) -> impl Strategy<Value = RuleMatrices> {
    (
        matrix(n_bar, n_bar),
        matrix(n_bar, p),
        matrix(n_bar, p),
        matrix(n_bar, p),
        matrix(n_bar, m),
        matrix(n_bar, n_bar),
        matrix(n_bar, m + p),
    )
        .prop_map(move |(r, k1, k2, k, t_b, phi, gamma)| RuleMatrices {
            r,
            k1,
            k2,
            k,
            t_b,
            phi: discrete.then_some(phi),
            gamma: discrete.then_some(gamma),
        })
}

prop_compose! {
    fn gains_file()(
        (n, m, p, l_f, rules, discrete) in (1..4_usize, 1..3_usize, 1..3_usize, 1..3_usize, 1..3_usize, any::<bool>())
    )(
        model in (any::<u64>(), proptest::option::of(text()), text(), text()).prop_map(
            move |(hash, name, file, class)| ModelInfo { hash: ModelHash(hash), name, file, class, n, m, p, l_f, rules }
        ),
        tool in text(),
        method in text(),
        gamma in proptest::option::of(finite()),
        time_constants_s in proptest::option::of((finite(), finite())),
        options in proptest::collection::btree_map("[a-z_]{1,8}", value(), 0..4),
        verification in proptest::collection::btree_map("[a-z_.]{1,8}", value(), 0..3),
        ts in finite().prop_map(f64::abs).prop_filter("a sample time", |ts| *ts > 0.0),
        radius in proptest::collection::vec(finite(), rules),
        h in matrix(n + 2 * l_f, p),
        t in matrix(n + 2 * l_f, n + 2 * l_f),
        rule_matrices in proptest::collection::vec(rule(n + 2 * l_f, m, p, discrete), rules),
        discrete in Just(discrete),
    ) -> GainsFile {
        GainsFile {
            tool,
            model,
            method,
            gamma,
            time_constants_s,
            options: options.into_iter().collect::<BTreeMap<_, _>>(),
            verification: verification.into_iter().collect::<BTreeMap<_, _>>(),
            discrete: discrete.then_some(DiscreteInfo { ts, spectral_radius: radius }),
            h,
            t,
            rules: rule_matrices,
        }
    }
}

/// Equal, every `f64` compared by its bits (so `-0.0` is not `0.0`).
fn same_bits(a: &GainsFile, b: &GainsFile) -> bool {
    let bits = |m: &DMatrix<f64>| m.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let rule_bits = |r: &RuleMatrices| {
        [
            Some(&r.r),
            Some(&r.k1),
            Some(&r.k2),
            Some(&r.k),
            Some(&r.t_b),
            r.phi.as_ref(),
            r.gamma.as_ref(),
        ]
        .map(|m| m.map(|m| (m.shape(), bits(m))))
    };
    a == b
        && bits(&a.h) == bits(&b.h)
        && bits(&a.t) == bits(&b.t)
        && a.rules
            .iter()
            .map(rule_bits)
            .eq(b.rules.iter().map(rule_bits))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn a_gains_file_reads_back_as_written(file in gains_file()) {
        let text = file.to_toml_string().unwrap();
        let back = GainsFile::from_toml_str(&text, "round trip").unwrap();
        prop_assert!(same_bits(&file, &back), "{text}\n{back:#?}");
        // And the text it gives again is the same text.
        prop_assert_eq!(back.to_toml_string().unwrap(), text);
    }

    #[test]
    fn what_the_reader_refuses_is_not_written(mut file in gains_file(), ts in prop_oneof![Just(0.0), Just(-0.01), Just(f64::NAN), Just(f64::INFINITY)]) {
        // A sample time the reader refuses (found by the round trip: it was written).
        let info = file.discrete.get_or_insert_with(|| DiscreteInfo { ts: 0.01, spectral_radius: vec![0.5; file.rules.len()] });
        info.ts = ts;
        prop_assert!(file.to_toml_string().is_err());
    }
}
