//! Every row of the 50-digit loop reference data (tests/data/README.md), within its tolerance.
#![allow(clippy::unwrap_used)]

use std::collections::HashMap;

use magfield::CircularLoop;
use magnav_core::Vec3;

type Row = HashMap<String, f64>;

fn read_rows(name: &str) -> Vec<Row> {
    let path = format!("{}/tests/data/{name}", env!("CARGO_MANIFEST_DIR"));
    let mut rdr = csv::Reader::from_path(&path)
        .unwrap_or_else(|e| panic!("reference data {path} is missing or unreadable: {e}"));
    let headers = rdr.headers().unwrap().clone();
    let rows: Vec<Row> = rdr
        .records()
        .map(|rec| {
            let rec = rec.unwrap();
            headers
                .iter()
                .zip(rec.iter())
                .map(|(h, v)| (h.to_string(), v.parse::<f64>().unwrap()))
                .collect()
        })
        .collect();
    assert_eq!(rows.len(), 60, "{path}: expected 60 rows");
    rows
}

fn loop_of(row: &Row) -> (CircularLoop, f64, Vec3) {
    let center = Vec3::new(
        row["loop_center_x_m"],
        row["loop_center_y_m"],
        row["loop_center_z_m"],
    );
    let coil = CircularLoop::new(center, Vec3::Z, row["loop_radius_m"], row["turns"]).unwrap();
    (
        coil,
        row["current_a"],
        Vec3::new(row["px"], row["py"], row["pz"]),
    )
}

#[test]
fn every_field_row_within_1e_10_relative() {
    let mut worst = 0.0_f64;
    for (i, row) in read_rows("loop_field_public.csv").iter().enumerate() {
        let (coil, current, p) = loop_of(row);
        let b = coil.field_per_ampere(p).unwrap().b * current;
        let b_ref = Vec3::new(row["bx"], row["by"], row["bz"]);
        let rel = (b - b_ref).length() / b_ref.length();
        worst = worst.max(rel);
        assert!(
            rel <= 1e-10,
            "row {}: B = {b:?}, ref {b_ref:?}, rel {rel:e}",
            i + 1
        );
    }
    println!("loop_field_public.csv: worst norm-wise relative error {worst:e}");
}

#[test]
fn every_gradient_row_within_1e_8_frobenius() {
    let names = [
        "dbx_dx", "dbx_dy", "dbx_dz", "dby_dx", "dby_dy", "dby_dz", "dbz_dx", "dbz_dy", "dbz_dz",
    ];
    let mut worst = 0.0_f64;
    for (i, row) in read_rows("loop_gradient_public.csv").iter().enumerate() {
        let (coil, current, p) = loop_of(row);
        let s = coil.field_per_ampere(p).unwrap().scaled(current);
        let b_ref = Vec3::new(row["bx"], row["by"], row["bz"]);
        let mut diff2 = 0.0;
        let mut ref2 = 0.0;
        for (k, name) in names.iter().enumerate() {
            let (bi, xj) = (k / 3, k % 3);
            let g_ref = row[*name];
            diff2 += (s.dbi_dxj(bi, xj) - g_ref).powi(2);
            ref2 += g_ref * g_ref;
        }
        let floor = 1e-9 * b_ref.length() / row["loop_radius_m"];
        let allowed = (1e-8 * ref2.sqrt()).max(floor);
        let rel = diff2.sqrt() / ref2.sqrt().max(floor);
        worst = worst.max(rel);
        assert!(
            diff2.sqrt() <= allowed,
            "row {}: |G - Gref|_F = {:e}, allowed {allowed:e}",
            i + 1,
            diff2.sqrt()
        );
        assert!(
            (s.b - b_ref).length() <= 1e-10 * b_ref.length(),
            "row {}: B",
            i + 1
        );
    }
    println!("loop_gradient_public.csv: worst Frobenius relative error {worst:e}");
}
