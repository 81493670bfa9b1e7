//! The `sim-runner` binary as a user runs it: exit codes and files.
#![allow(clippy::unwrap_used)]

use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_sim-runner"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("magnav-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn field_error_exits_2_and_writes_nothing() {
    let dir = scratch("field-error");
    let input = dir.join("in.csv");
    let output = dir.join("out.csv");
    std::fs::write(
        &input,
        "loop_radius_m,loop_center_x_m,loop_center_y_m,loop_center_z_m,turns,current_a,px,py,pz\n\
         0.001,0,0,0,1,1,0,0,0.1\n0.001,0,0,0,1,1,0,0,oops\n",
    )
    .unwrap();
    let status = bin()
        .args(["field", "--input"])
        .arg(&input)
        .arg("--output")
        .arg(&output)
        .output()
        .unwrap();
    assert_eq!(status.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&status.stderr);
    assert!(
        stderr.contains("row 2") && stderr.contains("`pz`"),
        "{stderr}"
    );
    assert!(!output.exists(), "nothing may be written on error");
}

/// A file that cannot be read is named with the system's reason, once: the reason was printed
/// twice (`cannot read: No such file or directory (os error 2): No such file ...`).
#[test]
fn regression_a_missing_scenario_is_reported_once() {
    let missing = scratch("missing").join("nowhere.ron");
    let out = bin().arg("run").arg(&missing).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("nowhere.ron: cannot read"), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    let os = std::fs::read(&missing).unwrap_err().to_string();
    assert_eq!(stderr.matches(os.as_str()).count(), 1, "{stderr}");
}

/// `mapf --time-limit 1e300` panicked in `Duration::from_secs_f64` (exit status 101).
#[test]
fn regression_a_huge_mapf_time_limit_is_an_error_not_a_panic() {
    let dir = scratch("mapf-limit");
    let (map, scen) = (dir.join("a.map"), dir.join("a.scen"));
    std::fs::write(&map, "type octile\nheight 2\nwidth 3\nmap\n...\n...\n").unwrap();
    std::fs::write(&scen, "version 1\n0\ta.map\t3\t2\t0\t0\t2\t1\t2.0\n").unwrap();
    for limit in ["1e300", "inf", "NaN", "0"] {
        let out = bin()
            .args(["mapf", "--agents", "1", "--time-limit", limit, "--map"])
            .arg(&map)
            .arg("--scen")
            .arg(&scen)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{limit}: {stderr}");
        assert!(stderr.contains("--time-limit must be"), "{limit}: {stderr}");
    }
    let out = bin()
        .args(["mapf", "--agents", "1", "--time-limit", "1", "--map"])
        .arg(&map)
        .arg("--scen")
        .arg(&scen)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn field_writes_output_file() {
    let dir = scratch("field-ok");
    let input = dir.join("in.csv");
    let output = dir.join("out.csv");
    std::fs::write(
        &input,
        "loop_radius_m,loop_center_x_m,loop_center_y_m,loop_center_z_m,turns,current_a,px,py,pz\n\
         0.001,0,0,0,1,1.0,0,0,0\n",
    )
    .unwrap();
    let status = bin()
        .args(["field", "--input"])
        .arg(&input)
        .arg("--output")
        .arg(&output)
        .status()
        .unwrap();
    assert!(status.success());
    let text = std::fs::read_to_string(&output).unwrap();
    // B at the centre of a 1 mm, 1 A loop: mu0 I / (2 R) = 6.28318530635e-4 T.
    let row: Vec<&str> = text.lines().nth(1).unwrap().split(',').collect();
    let bz: f64 = row[11].parse().unwrap();
    assert!((bz - 0.000628318530635).abs() < 1e-10 * bz, "{bz}");
}

#[test]
fn table2_json_has_every_case() {
    let out = bin().args(["table2", "--json"]).output().unwrap();
    assert!(out.status.success());
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let names: Vec<&str> = doc["cases"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        names,
        [
            "4coil_table2",
            "64coil_table2_composite",
            "64coil_dense_ndfeb"
        ]
    );
    for c in doc["cases"].as_array().unwrap() {
        assert_eq!(c["paper_currents_a"].as_array().unwrap().len(), 4);
        assert_eq!(
            c["force_from_paper_currents_n"].as_array().unwrap().len(),
            3
        );
        assert_eq!(c["paper_force_n"].as_array().unwrap().len(), 2);
        for name in [
            "min_power",
            "regularised",
            "direction_preserving",
            "sparse_l1",
            "four_adjacent",
        ] {
            let a = &c["allocations"][name];
            assert_eq!(a["currents_a"].as_array().unwrap().len(), 4, "{name}");
            assert_eq!(a["achieved_force_n"].as_array().unwrap().len(), 3, "{name}");
            assert!(a["outcome"].is_string(), "{name}");
        }
    }
}
