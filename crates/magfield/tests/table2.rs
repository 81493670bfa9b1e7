//! The three reconstructed Table 2 cases (tests/data/table2_physics.csv), and how far the point
//! dipole is from the volume-integrated cuboid on the 64-coil array.
#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;

use magfield::{
    CircularLoop, Coil, CoilSet, Magnet, MagnetPose, Material, actuation, actuation_volume,
};
use magnav_core::{FieldModel, Vec3};

struct Case {
    loops: Vec<(CircularLoop, f64)>,
    robot: Vec3,
    volume: f64,
    m: Vec3,
    model_f: Vec3,
}

fn cases() -> BTreeMap<String, Case> {
    let path = format!(
        "{}/tests/data/table2_physics.csv",
        env!("CARGO_MANIFEST_DIR")
    );
    let mut rdr = csv::Reader::from_path(&path)
        .unwrap_or_else(|e| panic!("reference data {path} is missing or unreadable: {e}"));
    let headers = rdr.headers().unwrap().clone();
    let mut out: BTreeMap<String, Case> = BTreeMap::new();
    for rec in rdr.records() {
        let rec = rec.unwrap();
        let get = |name: &str| -> f64 {
            let i = headers.iter().position(|h| h == name).unwrap();
            rec[i].parse().unwrap()
        };
        let v3 = |a: &str, b: &str, c: &str| Vec3::new(get(a), get(b), get(c));
        let coil = CircularLoop::new(
            v3("loop_center_x_m", "loop_center_y_m", "loop_center_z_m"),
            v3("axis_x", "axis_y", "axis_z"),
            get("loop_radius_m"),
            get("turns"),
        )
        .unwrap();
        let case = out.entry(rec[0].to_string()).or_insert_with(|| Case {
            loops: Vec::new(),
            robot: v3("robot_x_m", "robot_y_m", "robot_z_m"),
            volume: get("robot_volume_m3"),
            m: v3("robot_mx_a_per_m", "robot_my_a_per_m", "robot_mz_a_per_m"),
            model_f: v3("model_fx_n", "model_fy_n", "model_fz_n"),
        });
        case.loops.push((coil, get("current_a")));
    }
    out
}

#[test]
fn all_three_cases_reproduce_the_model_force_to_1e_6() {
    let cases = cases();
    assert_eq!(cases.len(), 3, "expected 3 cases");
    for (name, c) in &cases {
        let mut f = Vec3::ZERO;
        for (l, i) in &c.loops {
            let s = l.field_per_ampere(c.robot).unwrap().scaled(*i);
            f += c.volume * (s.grad * c.m);
        }
        let rel = (f - c.model_f).length() / c.model_f.length();
        println!("{name}: F = {f:?} N, model {:?} N, rel {rel:e}", c.model_f);
        assert!(
            rel <= 1e-6,
            "{name}: F = {f:?}, ref {:?}, rel {rel:e}",
            c.model_f
        );
    }
}

#[test]
fn actuation_of_a_point_dipole_reproduces_the_cases() {
    for (name, c) in &cases() {
        // Group filaments by coil: one CoilSet column per filament, currents as in the file.
        let set: CoilSet = c.loops.iter().map(|(l, _)| Coil::Loop(l.clone())).collect();
        let currents: Vec<f64> = c.loops.iter().map(|(_, i)| *i).collect();
        let hard = Material::Hard {
            magnetization_body_a_per_m: c.m,
        };
        let magnet = Magnet::point_dipole(c.volume, hard).unwrap();
        let a = actuation(&set, &magnet, &MagnetPose::new(c.robot, 0.0)).unwrap();
        let f = a.force(&currents);
        let rel = (f - c.model_f).length() / c.model_f.length();
        assert!(rel <= 1e-6, "{name}: rel {rel:e}");
        let b = set.field(c.robot, &currents).unwrap().b;
        let b_rows = a.apply(&currents);
        assert!((Vec3::new(b_rows[3], b_rows[4], b_rows[5]) - b).length() <= 1e-12 * b.length());
    }
}

/// The 64-coil array of the reconstruction: 8 x 8 seed microcoils, pitch 500 um.
fn array_64() -> CoilSet {
    let radii: Vec<f64> = (0..10).map(|i| (150.0 - 14.0 * i as f64) * 1e-6).collect();
    CoilSet::spiral_array(8, 8, 500e-6, Vec3::ZERO, &radii).unwrap()
}

#[test]
fn cuboid_force_differs_from_the_point_dipole_on_the_64_coil_case() {
    let case = &cases()["64coil_table2_composite"];
    let set = array_64();
    // The robot between the four central coils: (+-250, +-250) um around the array centre.
    assert!(case.robot.truncate().length() < 1e-12);
    let currents: Vec<f64> = set
        .coils()
        .iter()
        .map(|c| {
            let p = c.center_world();
            if (p.x.abs() - 250e-6).abs() < 1e-9 && (p.y.abs() - 250e-6).abs() < 1e-9 {
                if p.x < 0.0 { 0.12 } else { -0.12 }
            } else {
                0.0
            }
        })
        .collect();
    let hard = Material::Hard {
        magnetization_body_a_per_m: case.m,
    };
    let pose = MagnetPose::new(case.robot, 0.0);
    let dipole = Magnet::point_dipole(case.volume, hard).unwrap();
    let f_dip = actuation(&set, &dipole, &pose).unwrap().force(&currents);
    let rel = (f_dip - case.model_f).length() / case.model_f.length();
    assert!(rel <= 1e-6, "spiral array vs filament rows: rel {rel:e}");

    let mut cuboid = Magnet::cuboid(Vec3::new(300e-6, 300e-6, 250e-6), hard).unwrap();
    let order = cuboid.calibrate_order(&set, &pose, 1e-6).unwrap();
    let f_cub = actuation(&set, &cuboid, &pose).unwrap().force(&currents);
    let finer = cuboid.clone().with_order(order + 2).unwrap();
    let f_fine = actuation_volume(&set, &finer, &pose)
        .unwrap()
        .force(&currents);
    println!(
        "64-coil Table 2: dipole Fx = {:.4e} N, cuboid (order {order}) Fx = {:.4e} N, ratio {:.4}, \
         order {} Fx = {:.6e}",
        f_dip.x,
        f_cub.x,
        f_cub.x / f_dip.x,
        order + 2,
        f_fine.x
    );
    assert!((f_cub - f_fine).length() <= 1e-5 * f_fine.length());
    // The robot is as big as the coil gap: the point dipole is not a small correction away.
    assert!((f_cub.x / f_dip.x - 1.0).abs() > 0.05);
}
