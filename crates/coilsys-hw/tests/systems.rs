//! Built-in coil systems against the reconstruction file and hand calculations.
#![allow(clippy::unwrap_used)]

use std::collections::BTreeMap;
use std::f64::consts::PI;

use coilsys_hw::{ChannelMap, CoilSystem, SpiralTrack, ThermalModel};
use magfield::Coil;
use magnav_core::{FieldModel, Vec2, Vec3};
use proptest::prelude::*;

const TABLE2: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../magfield/tests/data/table2_physics.csv"
);

#[derive(Debug, Clone)]
struct Row {
    case_id: String,
    coil_id: usize,
    radius: f64,
    center: Vec3,
    axis: Vec3,
    turns: f64,
    current: f64,
    robot: Vec3,
    volume: f64,
    m: Vec3,
    model_fx: f64,
}

fn rows() -> Vec<Row> {
    let mut rdr = csv::Reader::from_path(TABLE2).unwrap();
    let h = rdr.headers().unwrap().clone();
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let (ci, co, r, cx, cy, cz, ax, ay, az, tu, cu, rx, ry, rz, v, mx, my, mz, fx) = (
        col("case_id"),
        col("coil_id"),
        col("loop_radius_m"),
        col("loop_center_x_m"),
        col("loop_center_y_m"),
        col("loop_center_z_m"),
        col("axis_x"),
        col("axis_y"),
        col("axis_z"),
        col("turns"),
        col("current_a"),
        col("robot_x_m"),
        col("robot_y_m"),
        col("robot_z_m"),
        col("robot_volume_m3"),
        col("robot_mx_a_per_m"),
        col("robot_my_a_per_m"),
        col("robot_mz_a_per_m"),
        col("model_fx_n"),
    );
    rdr.records()
        .map(|rec| {
            let rec = rec.unwrap();
            let f = |i: usize| rec[i].parse::<f64>().unwrap();
            Row {
                case_id: rec[ci].to_string(),
                coil_id: rec[co].parse().unwrap(),
                radius: f(r),
                center: Vec3::new(f(cx), f(cy), f(cz)),
                axis: Vec3::new(f(ax), f(ay), f(az)),
                turns: f(tu),
                current: f(cu),
                robot: Vec3::new(f(rx), f(ry), f(rz)),
                volume: f(v),
                m: Vec3::new(f(mx), f(my), f(mz)),
                model_fx: f(fx),
            }
        })
        .collect()
}

fn close(a: Vec3, b: Vec3, tol: f64) -> bool {
    (a - b).length() <= tol
}

#[test]
fn four_coil_geometry_matches_reconstruction_and_reproduces_its_force() {
    let sys = CoilSystem::four_coil().unwrap();
    let rows: Vec<Row> = rows()
        .into_iter()
        .filter(|r| r.case_id == "4coil_table2")
        .collect();
    assert_eq!(rows.len(), 4);
    assert_eq!(sys.n_coils(), 4);
    let mut currents = vec![0.0; 4];
    for row in &rows {
        // coil_id 1..4 is our coil 0..3 (-x, -y, +x, +y).
        let i = row.coil_id - 1;
        let Some(Coil::Loop(l)) = sys.coil(i) else {
            panic!("coil {i} is not a loop")
        };
        assert!(close(l.frame().center_world(), row.center, 1e-15), "{i}");
        assert!(close(l.frame().axis_world(), row.axis, 1e-15), "{i}");
        assert_eq!(l.radius_m(), row.radius);
        assert_eq!(l.turns(), row.turns);
        currents[i] = row.current;
    }
    let r = &rows[0];
    assert_eq!(sys.robot_plane_z_m, r.robot.z);
    let s = sys.field_model().field(r.robot, &currents).unwrap();
    let f = r.volume * (s.grad * r.m);
    assert!(
        (f.x - r.model_fx).abs() < 1e-8 * r.model_fx,
        "{} vs {}",
        f.x,
        r.model_fx
    );
}

#[test]
fn microcoil_geometry_matches_reconstruction_and_reproduces_its_forces() {
    let sys = CoilSystem::microcoil_8x8().unwrap();
    assert_eq!(sys.n_coils(), 64);
    for case in ["64coil_table2_composite", "64coil_dense_ndfeb"] {
        let rows: Vec<Row> = rows().into_iter().filter(|r| r.case_id == case).collect();
        let mut by_coil: BTreeMap<usize, Vec<&Row>> = BTreeMap::new();
        for r in &rows {
            by_coil.entry(r.coil_id).or_default().push(r);
        }
        assert_eq!(by_coil.len(), 4);
        let mut currents = vec![0.0; 64];
        for turns in by_coil.values() {
            let center = turns[0].center;
            let hits: Vec<usize> = (0..64)
                .filter(|&i| close(sys.coil(i).unwrap().center_world(), center, 1e-12))
                .collect();
            assert_eq!(hits.len(), 1, "one coil at {center:?}");
            let i = hits[0];
            // Documented order: row-major from the lowest y, lowest x.
            let (row, col) = (i / 8, i % 8);
            let expected_x = (col as f64 - 3.5) * 500e-6;
            let expected_y = (row as f64 - 3.5) * 500e-6;
            assert!((center.x - expected_x).abs() < 1e-15 && (center.y - expected_y).abs() < 1e-15);
            let Some(Coil::Spiral(sp)) = sys.coil(i) else {
                panic!("coil {i} is not a spiral")
            };
            let mut want: Vec<f64> = turns.iter().map(|t| t.radius).collect();
            want.sort_by(f64::total_cmp);
            let mut got = sp.radii_m().to_vec();
            got.sort_by(f64::total_cmp);
            assert_eq!(got.len(), want.len());
            for (g, w) in got.iter().zip(&want) {
                assert!((g - w).abs() < 1e-18, "{g} vs {w}");
            }
            assert!(close(sp.frame().axis_world(), turns[0].axis, 1e-15));
            assert!(turns.iter().all(|t| t.turns == 1.0));
            currents[i] = turns[0].current;
        }
        let r = &rows[0];
        assert!((sys.robot_plane_z_m - r.robot.z).abs() < 1e-18);
        let s = sys.field_model().field(r.robot, &currents).unwrap();
        let f = r.volume * (s.grad * r.m);
        assert!(
            (f.x - r.model_fx).abs() < 1e-8 * r.model_fx.abs(),
            "{case}: {} vs {}",
            f.x,
            r.model_fx
        );
    }
}

#[test]
fn four_coil_resistance_power_and_density_match_hand_calculation() {
    let sys = CoilSystem::four_coil().unwrap();
    // rho N 2 pi R / (pi d^2 / 4) = 1.7241e-8 * 250 * 8 * 0.01 / 0.5e-3^2 = 1.379_28 ohm.
    let r = 1.7241e-8 * 250.0 * 8.0 * 0.01 / (0.5e-3f64 * 0.5e-3);
    assert!((r - 1.379_28).abs() < 1e-12);
    assert!((sys.channels[0].limits.resistance_ohm - r).abs() < 1e-12 * r);
    assert!((sys.power_w(0, 2.0).unwrap() - 4.0 * 1.379_28).abs() < 1e-9);
    // 2 A over pi (0.25 mm)^2 = 1.0186e7 A/m^2.
    let j = sys.current_density_a_per_m2(0, 2.0).unwrap();
    assert!((j - 2.0 / (PI * 0.25e-3 * 0.25e-3)).abs() < 1e-6 * j);
    assert!((j - 1.018_59e7).abs() < 1e3);
    // The 4-coil system can hold its 2 A limit forever (copper heats to ~79 deg C < 120).
    assert!(sys.max_continuous_current_a(0).unwrap() > 2.0);
    let ch = &sys.channels[0];
    let t_ss = ch
        .thermal
        .steady_state_c(ch.limits.resistance_ohm, 2.0)
        .unwrap();
    assert!((t_ss - 79.43).abs() < 0.05, "{t_ss}");
    // L = mu0 N^2 R (ln(8R/a) - 7/4), a = sqrt(N d^2 / pi) = 4.46 mm: about 0.89 mH.
    assert!(
        (ch.inductance_h - 0.893e-3).abs() < 0.01e-3,
        "{}",
        ch.inductance_h
    );
}

#[test]
fn microcoil_resistance_power_and_density_match_hand_calculation() {
    let sys = CoilSystem::microcoil_8x8().unwrap();
    // Track length 2 pi (24 + 38 + ... + 150) um = 2 pi 870 um = 5.4664 mm, section 7 x 5 um.
    let length = 2.0 * PI * 870e-6;
    let r = 1.7241e-8 * length / 35e-12;
    assert!((r - 2.6928).abs() < 1e-4, "{r}");
    assert!((sys.channels[0].limits.resistance_ohm - r).abs() < 1e-12 * r);
    // The figure: ~2.7 W per coil at the 1 A limit.
    let p = sys.power_w(0, 1.0).unwrap();
    assert!((p - 2.6928).abs() < 1e-4);
    // Hotter copper dissipates more: at 100 deg C, 1 + 0.00393 * 80 = 1.3144 times.
    let p_hot = sys.power_at_w(0, 1.0, 100.0).unwrap();
    assert!((p_hot / p - 1.3144).abs() < 1e-12);
    let j = sys.current_density_a_per_m2(0, 1.0).unwrap();
    assert!((j - 1.0 / 35e-12).abs() < 1.0);
    // The thermal model bites: 1 A cannot be held; ~0.6 A can.
    let i_cont = sys.max_continuous_current_a(0).unwrap();
    assert!((i_cont - 0.5946).abs() < 1e-3, "{i_cont}");
    let ch = &sys.channels[0];
    assert!(
        ch.thermal
            .steady_state_c(ch.limits.resistance_ohm, 1.0)
            .unwrap()
            > 400.0
    );
}

#[test]
fn any_array_size_including_32x32() {
    let sys = CoilSystem::microcoil_array(32, 32, 500e-6, SpiralTrack::seed()).unwrap();
    assert_eq!(sys.n_coils(), 1024);
    assert_eq!(sys.limits().len(), 1024);
    assert_eq!(sys.workspace.size_m(), Vec2::new(16e-3, 16e-3));
    let rect = CoilSystem::microcoil_array(3, 5, 1e-3, SpiralTrack::seed()).unwrap();
    // Coil 5 is row 1, column 0: the lowest x of the middle row.
    let c = rect.coil(5).unwrap().center_world();
    assert!((c.x + 2e-3).abs() < 1e-15 && c.y.abs() < 1e-15, "{c:?}");
    assert!(CoilSystem::microcoil_array(2, 2, -1.0, SpiralTrack::seed()).is_err());
}

#[test]
fn systems_round_trip_through_serde_and_validate() {
    for sys in [
        CoilSystem::four_coil().unwrap(),
        CoilSystem::microcoil_8x8().unwrap(),
    ] {
        let json = serde_json::to_string(&sys).unwrap();
        let back: CoilSystem = serde_json::from_str(&json).unwrap();
        back.validate().unwrap();
        // serde_json's default float parser may be one ulp off, so compare physics, not bits.
        assert_eq!(back.name, sys.name);
        assert_eq!(back.channel_map, sys.channel_map);
        assert_eq!(back.n_coils(), sys.n_coils());
        let rel = |a: f64, b: f64| (a - b).abs() <= 1e-14 * b.abs();
        for (a, b) in back.channels.iter().zip(&sys.channels) {
            assert!(rel(a.limits.resistance_ohm, b.limits.resistance_ohm));
            assert!(rel(a.limits.max_current_a, b.limits.max_current_a));
            assert!(rel(a.inductance_h, b.inductance_h));
            assert!(rel(a.thermal.c_th_j_per_k, b.thermal.c_th_j_per_k));
        }
        let p = Vec3::new(1e-4, -2e-4, sys.robot_plane_z_m + 1e-4);
        let currents: Vec<f64> = (0..sys.n_coils())
            .map(|i| (i as f64 * 0.37).sin())
            .collect();
        let fa = back.field_model().field(p, &currents).unwrap();
        let fb = sys.field_model().field(p, &currents).unwrap();
        assert!((fa.b - fb.b).length() <= 1e-12 * fb.b.length());
    }
    let mut bad = CoilSystem::four_coil().unwrap();
    bad.channels[2].limits.max_current_a = f64::NAN;
    assert!(bad.validate().is_err());
    bad = CoilSystem::four_coil().unwrap();
    bad.channels.pop();
    assert!(bad.validate().is_err());
    // A channel map that is not a permutation does not deserialise.
    assert!(serde_json::from_str::<ChannelMap>("[0, 0, 1]").is_err());
}

#[test]
fn workspace_contains_its_corners_and_not_beyond() {
    let sys = CoilSystem::microcoil_8x8().unwrap();
    let ws = sys.workspace;
    assert!(ws.contains(ws.min_world) && ws.contains(ws.max_world));
    assert!(!ws.contains(ws.max_world + Vec2::new(1e-9, 0.0)));
    // Every coil centre of the array lies inside its workspace.
    for c in sys.field_model().coils() {
        let p = c.center_world();
        assert!(ws.contains(Vec2::new(p.x, p.y)));
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn channel_map_round_trips(perm in Just((0..16usize).collect::<Vec<_>>()).prop_shuffle(),
                               values in prop::collection::vec(-10.0f64..10.0, 16)) {
        let map = ChannelMap::new(perm.clone()).unwrap();
        let mut ch = vec![0.0; 16];
        map.coil_to_channel(&values, &mut ch);
        for (coil, &c) in perm.iter().enumerate() {
            prop_assert_eq!(ch[c], values[coil]);
            prop_assert_eq!(map.coil_of(c), Some(coil));
        }
        let mut back = vec![0.0; 16];
        map.channel_to_coil(&ch, &mut back);
        prop_assert_eq!(back, values);
    }

    #[test]
    fn thermal_steps_compose(i in 0.0f64..1.5, t0 in 0.0f64..150.0,
                             dt1 in 1e-4f64..1.0, dt2 in 1e-4f64..1.0) {
        // An exact integrator: two steps equal one step of the summed length.
        let m = ThermalModel::copper(60.0, 3e-4, 25.0, 100.0);
        let two = m.step(2.69, m.step(2.69, t0, i, dt1), i, dt2);
        let one = m.step(2.69, t0, i, dt1 + dt2);
        prop_assert!((two - one).abs() <= 1e-9 * one.abs().max(1.0), "{} vs {}", two, one);
    }

    #[test]
    fn resistance_scales_with_track_length(turns in 1usize..30, thickness_um in 1.0f64..20.0) {
        let spiral = SpiralTrack { turns, thickness_m: thickness_um * 1e-6, ..SpiralTrack::seed() };
        let c = spiral.conductor();
        let length: f64 = spiral.radii_m().iter().map(|r| 2.0 * PI * r).sum();
        let r = 1.7241e-8 * length / (7e-6 * thickness_um * 1e-6);
        prop_assert!((c.resistance_ohm() - r).abs() <= 1e-12 * r);
    }
}
