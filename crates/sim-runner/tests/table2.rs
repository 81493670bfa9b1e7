//! `sim-runner table2` against the reconstruction file, row by row.
#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::path::PathBuf;

use sim_runner::table2;

struct FileCase {
    coils: BTreeMap<usize, f64>,
    filaments: usize,
    model_force: [f64; 3],
}

fn file_cases() -> BTreeMap<String, FileCase> {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../magfield/tests/data/table2_physics.csv");
    let mut r = csv::Reader::from_path(&path)
        .unwrap_or_else(|e| panic!("reference data {} is missing: {e}", path.display()));
    let h = r.headers().unwrap().clone();
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let (case, coil, current) = (col("case_id"), col("coil_id"), col("current_a"));
    let (fx, fy, fz) = (col("model_fx_n"), col("model_fy_n"), col("model_fz_n"));
    let mut out: BTreeMap<String, FileCase> = BTreeMap::new();
    for rec in r.records() {
        let rec = rec.unwrap();
        let num = |i: usize| rec[i].parse::<f64>().unwrap();
        let entry = out.entry(rec[case].to_owned()).or_insert_with(|| FileCase {
            coils: BTreeMap::new(),
            filaments: 0,
            model_force: [num(fx), num(fy), num(fz)],
        });
        entry.coils.insert(rec[coil].parse().unwrap(), num(current));
        entry.filaments += 1;
    }
    out
}

#[test]
fn every_case_matches_the_reconstruction_within_1e_6() {
    let file = file_cases();
    let cases = table2::cases();
    assert_eq!(cases.len(), file.len());
    for case in &cases {
        let want = &file[case.name];
        let filaments: usize = case.coils.iter().map(|c| c.filaments.len()).sum();
        assert_eq!(filaments, want.filaments, "{}", case.name);
        let currents: Vec<f64> = want.coils.values().copied().collect();
        assert_eq!(case.paper_currents_a, currents, "{}", case.name);
        let got = table2::evaluate(case).unwrap().force_from_paper_currents_n;
        let norm = want.model_force.iter().map(|v| v * v).sum::<f64>().sqrt();
        for (i, (g, w)) in got.iter().zip(&want.model_force).enumerate() {
            assert!(
                (g - w).abs() <= 1e-6 * norm,
                "{} component {i}: {g} vs {w}",
                case.name
            );
        }
    }
}

/// Regression: with the gradient summed from glam's identity-matrix default, every coil's force
/// per ampere gained the same offset, which cancels in the paper's I1 = -I3 total and so passed
/// the total-force check. The geometry's symmetry pins each coil separately.
#[test]
fn regression_per_coil_forces_have_the_geometry_symmetry() {
    let rel = |a: f64, b: f64| (a - b).abs() <= 1e-12 * a.abs().max(b.abs());
    let four = table2::evaluate(&table2::four_coil_case())
        .unwrap()
        .force_per_ampere_n;
    // Coils 1 and 3 share the axis -x on opposite sides: equal and opposite x force per ampere.
    assert!(rel(four[0][0], -four[2][0]), "{four:?}");
    assert!(rel(four[1][0], -four[3][0]), "{four:?}");
    // On-axis, the axial gradient is -2x the transverse one: |F1x| = 2 |F2x|.
    assert!(rel(four[0][0].abs(), 2.0 * four[1][0].abs()), "{four:?}");
    let micro = table2::evaluate(&table2::cases()[1])
        .unwrap()
        .force_per_ampere_n;
    for f in &micro {
        assert!(
            rel(f[0].abs(), micro[0][0].abs()) && rel(f[2], micro[0][2]),
            "{micro:?}"
        );
    }
}
