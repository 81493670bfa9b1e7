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
        let want = &file[case.name.as_str()];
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

fn rel_eq(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol * a.abs().max(b.abs())
}

#[test]
fn sparse_l1_makes_the_paper_pattern_on_the_four_coil_system() {
    let case = table2::four_coil_case();
    let r = table2::evaluate(&case).unwrap();
    let l1 = &r.allocations["sparse_l1"];
    assert_eq!(l1.outcome, "Exact");
    let i = &l1.currents_a;
    // The x-axis pair, equal and opposite; the y-axis coils off (to the LP solver's accuracy,
    // which is interior-point: about 1e-8 relative).
    assert!(rel_eq(i[0], -i[2], 1e-6), "{i:?}");
    assert!(
        i[1].abs() < 1e-6 * i[0].abs() && i[3].abs() < 1e-6 * i[0].abs(),
        "{i:?}"
    );
    // The paper's 0.8 A, scaled by the geometry's reproduction error (0.98 uN model vs 0.9 uN).
    let reproduction = r.paper_force_n[0] / r.force_from_paper_currents_n[0];
    assert!(
        rel_eq(i[0], 0.8 * reproduction, 1e-6),
        "{} vs {}",
        i[0],
        0.8 * reproduction
    );
    assert!(i[0] > 0.0, "coil 1 repels, as in the paper");
}

#[test]
fn min_power_also_uses_the_transverse_gradient_of_the_y_coils() {
    // On a coil's axis the transverse gradient is -1/2 the axial one, so the y-axis coils push
    // along x at half the x-axis coils' strength: min sum I^2 gives them half the current.
    let r = table2::evaluate(&table2::four_coil_case()).unwrap();
    let mp = &r.allocations["min_power"];
    assert_eq!(mp.outcome, "Exact");
    let i = &mp.currents_a;
    assert!(
        rel_eq(i[0], -i[2], 1e-9) && rel_eq(i[1], -i[3], 1e-9),
        "{i:?}"
    );
    assert!(rel_eq(i[1], -0.5 * i[0], 1e-9), "{i:?}");
    assert!(rel_eq(mp.achieved_force_n[0], 0.9e-6, 1e-9));
    // Less power than the sparse pattern, which is why min power spreads the current.
    let l1 = &r.allocations["sparse_l1"].currents_a;
    let p = |c: &[f64]| c.iter().map(|x| x * x).sum::<f64>();
    assert!(p(i) < p(l1));
}

#[test]
fn every_allocator_makes_the_two_plus_two_pattern_on_the_microcoils() {
    let case = &table2::cases()[1];
    let r = table2::evaluate(case).unwrap();
    let reproduction = r.paper_force_n[0] / r.force_from_paper_currents_n[0];
    for name in table2::allocator_names() {
        let a = &r.allocations[name];
        let i = &a.currents_a;
        assert_eq!(i.len(), 4, "{name}");
        // Left pair (coils 1, 2) one sign, right pair (3, 4) the other, equal magnitude.
        assert!(
            i[0] > 0.0 && i[1] > 0.0 && i[2] < 0.0 && i[3] < 0.0,
            "{name}: {i:?}"
        );
        for c in i {
            assert!(rel_eq(c.abs(), 0.12 * reproduction, 1e-6), "{name}: {i:?}");
        }
        assert!(
            rel_eq(a.achieved_force_n[0], 0.7e-6, 1e-6),
            "{name}: {:?}",
            a.achieved_force_n
        );
    }
}

#[test]
fn the_shipped_file_has_every_case_and_malformed_files_say_where() {
    let cases = table2::load_str(table2::SHIPPED, "scenarios/table2.ron").unwrap();
    assert_eq!(cases.len(), 3);
    let broken = table2::SHIPPED.replacen("radius_um: 10000.0", "radius_mm: 10.0", 1);
    let err = table2::load_str(&broken, "t2.ron").unwrap_err();
    assert!(
        err.starts_with("t2.ron:") && err.contains("radius_mm"),
        "{err}"
    );
    let bad_loop = table2::SHIPPED.replacen("radius_um: 10000.0", "radius_um: -1.0", 1);
    let err = table2::load_str(&bad_loop, "t2.ron").unwrap_err();
    assert!(
        err.contains("4coil_table2") && err.contains("coil 1"),
        "{err}"
    );
}

/// A NaN magnetisation, a zero-size or a 1e300 um robot printed a table of NaN, zeros or
/// nonsense forces with exit status 0; each is now refused, naming the case and the field.
#[test]
fn regression_a_non_finite_or_empty_robot_is_refused_not_tabled() {
    for (from, to, field) in [
        (
            "robot_magnetisation_a_per_m: (485000.0, 0.0, 0.0)",
            "robot_magnetisation_a_per_m: (NaN, 0.0, 0.0)",
            "robot_magnetisation_a_per_m",
        ),
        (
            "robot_size_um: (450.0, 150.0, 50.5)",
            "robot_size_um: (0.0, 150.0, 50.5)",
            "robot_size_um",
        ),
        (
            "robot_size_um: (450.0, 150.0, 50.5)",
            "robot_size_um: (1e300, 150.0, 50.5)",
            "robot_size_um",
        ),
        (
            "robot_center_um: (0.0, 0.0, 0.0)",
            "robot_center_um: (inf, 0.0, 0.0)",
            "robot_center_um",
        ),
        (
            "paper_currents_a: [0.8, 0.0, -0.8, 0.0]",
            "paper_currents_a: [0.8, 0.0, NaN, 0.0]",
            "paper_currents_a",
        ),
    ] {
        assert!(table2::SHIPPED.contains(from), "{from}");
        let text = table2::SHIPPED.replacen(from, to, 1);
        let Err(err) = table2::load_str(&text, "t2.ron") else {
            panic!("{to}: accepted");
        };
        assert!(
            err.contains("4coil_table2") && err.contains(field),
            "{to}: {err}"
        );
    }
}
