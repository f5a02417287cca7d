//! The declarative reference cases of `tests/reference/transform/*.json`
//! (shared with the Python tests): each names its source, its tolerances
//! per quantity, or the error it must raise.

use metronet_core::transform::{fit, Method, Model, Options};
use nalgebra::{Matrix3, Vector3};
use serde_json::Value;
use std::path::PathBuf;

fn vectors(v: &Value) -> Vec<Vector3<f64>> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|p| Vector3::from_iterator(p.as_array().unwrap().iter().map(|x| x.as_f64().unwrap())))
        .collect()
}

/// Full covariances (`*_covariance`, 3x3 per point) or standard deviations
/// (`*_sigma`, 3 per point).
fn covariances(case: &Value, side: &str) -> Option<Vec<Matrix3<f64>>> {
    if let Some(full) = case.get(format!("{side}_covariance")) {
        return Some(
            full.as_array()
                .unwrap()
                .iter()
                .map(|m| {
                    Matrix3::from_row_iterator(
                        vectors(m)
                            .iter()
                            .flat_map(|r| r.iter().copied().collect::<Vec<_>>()),
                    )
                })
                .collect(),
        );
    }
    case.get(format!("{side}_sigma")).map(|v| {
        vectors(v)
            .iter()
            .map(|s| Matrix3::from_diagonal(&s.component_mul(s)))
            .collect()
    })
}

fn numbers(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(a) => a.iter().map(|x| x.as_f64().unwrap()).collect(),
        x => vec![x.as_f64().unwrap()],
    }
}

fn check(name: &str, case: &Value) {
    let src = vectors(&case["source_points"]);
    let tgt = vectors(&case["target_points"]);
    let cs = covariances(case, "source");
    let ct = covariances(case, "target");
    let model: Model = case["model"].as_str().unwrap().parse().unwrap();
    let method: Method = case["method"].as_str().unwrap().parse().unwrap();
    let result = fit(
        &src,
        &tgt,
        cs.as_deref(),
        ct.as_deref(),
        model,
        method,
        &Options::default(),
    );
    if let Some(kind) = case.get("expect_error") {
        let e = result.expect_err(name);
        assert_eq!(e.kind(), kind.as_str().unwrap(), "{name}");
        let needle = case["expect_message"].as_str().unwrap();
        assert!(e.to_string().contains(needle), "{name}: {e}");
        return;
    }
    let f = result.unwrap_or_else(|e| panic!("{name}: {e}"));
    let t = &f.transform;
    let transpose_rows = |m: Matrix3<f64>| m.transpose().as_slice().to_vec();
    for (key, tol) in case["tolerance"].as_object().unwrap() {
        let got: Vec<f64> = match key.as_str() {
            "scale" => vec![t.scale()],
            "rotation" => transpose_rows(t.rotation().unwrap()),
            "matrix" => transpose_rows(t.matrix()),
            "translation" => t.translation().as_slice().to_vec(),
            "cost" => vec![f.cost],
            "sigma0" => vec![f.sigma0.unwrap()],
            // Similarity parameter order: tx ty tz wx wy wz s.
            "sd_scale" => vec![t.covariance[(6, 6)].sqrt()],
            "sd_translation" => (0..3).map(|i| t.covariance[(i, i)].sqrt()).collect(),
            other => panic!("{name}: unknown quantity {other}"),
        };
        let want = numbers(&case["expected"][key]);
        let tol = tol.as_f64().unwrap();
        for (g, w) in got.iter().zip(&want) {
            assert!(
                (g - w).abs() <= tol,
                "{name}: {key} {g} vs {w} (tolerance {tol})"
            );
        }
    }
}

#[test]
fn transform_reference_cases() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/reference/transform");
    let mut count = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "json") {
            let case: Value =
                serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
            check(&path.display().to_string(), &case);
            count += 1;
        }
    }
    assert!(count >= 13, "only {count} cases found in {}", dir.display());
}
