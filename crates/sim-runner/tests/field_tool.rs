//! `sim-runner field` against the reference data, and its errors.
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;

use sim_runner::field_tool::{self, FieldToolError};

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../magfield/tests/data")
        .join(name)
}

fn read(name: &str) -> String {
    let path = data(name);
    std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("reference data {} is missing: {e}", path.display()))
}

fn run(input: &str) -> Result<String, FieldToolError> {
    let mut out = Vec::new();
    field_tool::run(input.as_bytes(), &mut out)?;
    Ok(String::from_utf8(out).unwrap())
}

fn parse(csv_text: &str) -> (Vec<String>, Vec<Vec<f64>>) {
    let mut r = csv::Reader::from_reader(csv_text.as_bytes());
    let h = r.headers().unwrap().iter().map(str::to_owned).collect();
    let rows = r
        .records()
        .map(|rec| rec.unwrap().iter().map(|v| v.parse().unwrap()).collect())
        .collect();
    (h, rows)
}

/// The input columns of the reference file only, so the tool computes what the file states.
fn inputs_only(reference: &str) -> String {
    reference
        .lines()
        .map(|l| l.split(',').take(9).collect::<Vec<_>>().join(","))
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn reproduces_every_reference_gradient_row() {
    let reference = read("loop_gradient_public.csv");
    let (ref_h, ref_rows) = parse(&reference);
    let (h, rows) = parse(&run(&inputs_only(&reference)).unwrap());
    assert_eq!(
        h, ref_h,
        "output header = input columns + B + gradient, as in the reference"
    );
    assert_eq!(rows.len(), 60);
    for (k, (got, want)) in rows.iter().zip(&ref_rows).enumerate() {
        let b_err = (9..12)
            .map(|i| (got[i] - want[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        let b_norm = (9..12).map(|i| want[i].powi(2)).sum::<f64>().sqrt();
        assert!(
            b_err <= 1e-10 * b_norm,
            "row {}: B error {b_err:e} of {b_norm:e}",
            k + 1
        );
        let g_err = (12..21)
            .map(|i| (got[i] - want[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        let g_norm = (12..21).map(|i| want[i].powi(2)).sum::<f64>().sqrt();
        let floor = 1e-9 * b_norm / want[0];
        assert!(
            g_err <= (1e-8 * g_norm).max(floor),
            "row {}: gradient error {g_err:e} of {g_norm:e}",
            k + 1
        );
    }
}

#[test]
fn input_columns_are_repeated_verbatim() {
    let input = "loop_radius_m,loop_center_x_m,loop_center_y_m,loop_center_z_m,turns,current_a,px,py,pz,note\n\
                 0.001,0,0,0,1,1.0,0,0,0.0005,hello\n";
    let out = run(input).unwrap();
    let second = out.lines().nth(1).unwrap();
    assert!(
        second.starts_with("0.001,0,0,0,1,1.0,0,0,0.0005,hello,"),
        "{second}"
    );
}

#[test]
fn axis_columns_rotate_the_loop() {
    // A loop with its axis along +x seen at a point on +x equals a +z loop seen on +z.
    let along_x = "loop_radius_m,loop_center_x_m,loop_center_y_m,loop_center_z_m,turns,current_a,px,py,pz,axis_x,axis_y,axis_z\n\
                   0.001,0,0,0,1,1,0.0005,0,0,1,0,0\n";
    let along_z = "loop_radius_m,loop_center_x_m,loop_center_y_m,loop_center_z_m,turns,current_a,px,py,pz\n\
                   0.001,0,0,0,1,1,0,0,0.0005\n";
    let (_, x) = parse(&run(along_x).unwrap());
    let (_, z) = parse(&run(along_z).unwrap());
    let bx = x[0][12];
    let bz = z[0][11];
    assert!((bx - bz).abs() <= 1e-15 * bz.abs(), "{bx} vs {bz}");
}

#[test]
fn missing_column_is_named() {
    let err = run("loop_radius_m,loop_center_x_m\n1,2\n").unwrap_err();
    assert!(
        matches!(&err, FieldToolError::MissingColumn { column } if column == "loop_center_y_m"),
        "{err}"
    );
}

#[test]
fn unparsable_value_names_row_and_column() {
    let input = "loop_radius_m,loop_center_x_m,loop_center_y_m,loop_center_z_m,turns,current_a,px,py,pz\n\
                 0.001,0,0,0,1,1,0,0,0.1\n\
                 0.001,0,0,0,1,1,abc,0,0.1\n";
    let err = run(input).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("row 2") && text.contains("line 3") && text.contains("`px`"),
        "{text}"
    );
}

#[test]
fn non_finite_value_is_rejected() {
    let input = "loop_radius_m,loop_center_x_m,loop_center_y_m,loop_center_z_m,turns,current_a,px,py,pz\n\
                 0.001,0,0,0,1,NaN,0,0,0.1\n";
    let err = run(input).unwrap_err();
    assert!(
        matches!(&err, FieldToolError::BadValue { column, .. } if column == "current_a"),
        "{err}"
    );
}

#[test]
fn point_on_the_wire_is_an_error_not_nan() {
    let input = "loop_radius_m,loop_center_x_m,loop_center_y_m,loop_center_z_m,turns,current_a,px,py,pz\n\
                 0.001,0,0,0,1,1,0.001,0,0\n";
    let err = run(input).unwrap_err();
    assert!(matches!(err, FieldToolError::Field { row: 1, .. }), "{err}");
}

#[test]
fn partial_axis_is_rejected() {
    let input = "loop_radius_m,loop_center_x_m,loop_center_y_m,loop_center_z_m,turns,current_a,px,py,pz,axis_x\n\
                 0.001,0,0,0,1,1,0,0,0.1,1\n";
    assert!(matches!(
        run(input).unwrap_err(),
        FieldToolError::PartialAxis { .. }
    ));
}

/// Inputs past f64's range: 1e300 turns at 1e300 A wrote `inf` as a field; a point 1e300 m away
/// wrote NaN; an axis of 1e-300 or 1e300 was "zero length"; a loop of 1e300 m called every point
/// "on the wire". Now: an error, zeros, the axis's direction, and an error.
#[test]
fn regression_inputs_past_f64s_range_are_errors_or_exact() {
    let h = "loop_radius_m,loop_center_x_m,loop_center_y_m,loop_center_z_m,turns,current_a,px,py,pz,axis_x,axis_y,axis_z";
    let one = |row: &str| run(&format!("{h}\n{row}\n"));
    let err = one("0.001,0,0,0,1e300,1e300,0,0,0.1,0,0,1").unwrap_err();
    assert!(
        matches!(err, FieldToolError::Overflow { row: 1, .. }),
        "{err}"
    );
    let far = one("0.001,0,0,0,1,1,1e300,0,0,0,0,1").unwrap();
    let values: Vec<f64> = far
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .skip(12)
        .map(|v| v.parse().unwrap())
        .collect();
    assert!(values.iter().all(|v| *v == 0.0), "{far}");
    let unit = one("0.001,0,0,0,1,1,0.0003,0.0002,0.0004,0,0,1").unwrap();
    for axis in ["0,0,1e-300", "0,0,1e300"] {
        let scaled = one(&format!("0.001,0,0,0,1,1,0.0003,0.0002,0.0004,{axis}")).unwrap();
        let tail = |s: &str| {
            s.lines()
                .nth(1)
                .unwrap()
                .split(',')
                .skip(12)
                .collect::<Vec<_>>()
                .join(",")
        };
        assert_eq!(tail(&scaled), tail(&unit), "axis {axis}");
    }
    let err = one("1e300,0,0,0,1,1,0,0,0.1,0,0,1").unwrap_err();
    assert!(err.to_string().contains("loop radius"), "{err}");
}
