//! The seed paper's Table 2, rebuilt from the reconstructed coil geometry.
//!
//! The paper gives the currents and forces of one control tick for both coil systems but not the
//! coil radii, positions or the robots' magnetisation. The reconstruction in
//! `crates/magfield/tests/data/table2_physics.csv` (its README explains it) fixes those; this
//! module holds the same geometry and computes the force per ampere of every coil and the force
//! the paper's currents make, with the point-dipole model the paper uses (Eq. 8).

use std::collections::BTreeMap;

use current_opt::{DirectionPreserving, FourAdjacent, MinPower, Regularised, SparseL1};
use magfield::CircularLoop;
use magnav_core::{
    Actuation, AllocationRequest, CoilLimits, CurrentAllocator, FieldError, FieldSample,
    RobotDemand, RowKind, Vec3, units::um,
};
use serde::Serialize;

/// One coil of a Table 2 case: one or more coaxial filaments carrying the same current.
#[derive(Debug, Clone)]
pub struct Table2Coil {
    /// The coil's number in the paper (1-based, the order of the currents).
    pub coil_id: usize,
    /// Its filaments (one 250-turn loop for the 4-coil system, ten 1-turn loops for a microcoil).
    pub filaments: Vec<CircularLoop>,
}

/// One case of Table 2: coils, robot, the paper's currents and force.
#[derive(Debug, Clone)]
pub struct Table2Case {
    /// The `case_id` of the reconstruction file.
    pub name: &'static str,
    /// What the case is, for people.
    pub description: &'static str,
    /// The coils, in `coil_id` order.
    pub coils: Vec<Table2Coil>,
    /// Robot centroid, world frame, m.
    pub robot_p_world: Vec3,
    /// Robot body size (x, y, z), m.
    pub robot_size_m: Vec3,
    /// Robot magnetisation, world frame, A/m (held fixed, as in the paper).
    pub robot_magnetisation_a_per_m: Vec3,
    /// The paper's currents, A, in `coil_id` order.
    pub paper_currents_a: Vec<f64>,
    /// The paper's force (x, y), N.
    pub paper_force_n: [f64; 2],
    /// Per-coil limits (current limit of the system, resistance of its coils).
    pub limits: Vec<CoilLimits>,
}

impl Table2Case {
    /// Robot volume, m^3.
    #[must_use]
    pub fn robot_volume_m3(&self) -> f64 {
        self.robot_size_m.x * self.robot_size_m.y * self.robot_size_m.z
    }

    /// B and gradient per ampere of coil `k` (all its filaments) at the robot centroid.
    ///
    /// # Errors
    /// A [`FieldError`] if the centroid lies on a filament.
    pub fn unit_field(&self, k: usize) -> Result<FieldSample, FieldError> {
        self.coils[k]
            .filaments
            .iter()
            .try_fold(FieldSample::default(), |acc, f| {
                Ok(acc.add(&f.field_per_ampere(self.robot_p_world)?))
            })
    }

    /// Point-dipole force per ampere of every coil, N/A: `F = V (M . grad) B`.
    ///
    /// # Errors
    /// A [`FieldError`] if the centroid lies on a filament.
    pub fn force_per_ampere_n(&self) -> Result<Vec<Vec3>, FieldError> {
        let moment = self.robot_magnetisation_a_per_m * self.robot_volume_m3();
        (0..self.coils.len())
            .map(|k| Ok(self.unit_field(k)?.grad * moment))
            .collect()
    }
}

fn loop_or_panic(center: Vec3, axis: Vec3, radius_m: f64, turns: f64) -> CircularLoop {
    // The built-in geometry is constant and valid; a failure here is a programming error.
    CircularLoop::new(center, axis, radius_m, turns).expect("built-in Table 2 geometry is valid")
}

/// The 4-coil system of the reconstruction: four 250-turn coils of radius 10 mm, centred 15 mm
/// from the workspace centre on -x, -y, +x, +y, axes -x, -y, -x, -y (so I1 = -I3 is an
/// anti-Helmholtz gradient pair). Robot: 450 x 150 x 50.5 um nickel-coated SU-8 at the centre,
/// M = 4.85e5 A/m (Ni saturation) along +x.
#[must_use]
pub fn four_coil_case() -> Table2Case {
    let spec = [
        (1, Vec3::new(-15e-3, 0.0, 0.0), Vec3::NEG_X),
        (2, Vec3::new(0.0, -15e-3, 0.0), Vec3::NEG_Y),
        (3, Vec3::new(15e-3, 0.0, 0.0), Vec3::NEG_X),
        (4, Vec3::new(0.0, 15e-3, 0.0), Vec3::NEG_Y),
    ];
    Table2Case {
        name: "4coil_table2",
        description: "4-coil system, Ni-coated SU-8 robot 450 x 150 x 50.5 um at the centre",
        coils: spec
            .iter()
            .map(|&(coil_id, c, a)| Table2Coil {
                coil_id,
                filaments: vec![loop_or_panic(c, a, 10e-3, 250.0)],
            })
            .collect(),
        robot_p_world: Vec3::ZERO,
        robot_size_m: Vec3::new(um(450.0), um(150.0), um(50.5)),
        robot_magnetisation_a_per_m: Vec3::new(4.85e5, 0.0, 0.0),
        paper_currents_a: vec![0.8, 0.0, -0.8, 0.0],
        paper_force_n: [0.9e-6, 0.0],
        // 0-5 A (Table 1); 250 turns of 0.5 mm copper on a 10 mm radius.
        limits: vec![CoilLimits::new(5.0, 1.379); 4],
    }
}

/// Radii of the ten turns of one microcoil: 150 um outermost, 14 um pitch (7 um track, 7 um gap).
#[must_use]
pub fn microcoil_radii_m() -> Vec<f64> {
    (0..10).map(|t| um(150.0 - 14.0 * f64::from(t))).collect()
}

fn microcoil_case(name: &'static str, description: &'static str, mz: f64) -> Table2Case {
    let centres = [
        (1, -250.0, -250.0),
        (2, -250.0, 250.0),
        (3, 250.0, -250.0),
        (4, 250.0, 250.0),
    ];
    Table2Case {
        name,
        description,
        coils: centres
            .iter()
            .map(|&(coil_id, x, y)| Table2Coil {
                coil_id,
                filaments: microcoil_radii_m()
                    .into_iter()
                    .map(|r| loop_or_panic(Vec3::new(um(x), um(y), 0.0), Vec3::Z, r, 1.0))
                    .collect(),
            })
            .collect(),
        robot_p_world: Vec3::new(0.0, 0.0, um(275.0)),
        robot_size_m: Vec3::new(um(300.0), um(300.0), um(250.0)),
        robot_magnetisation_a_per_m: Vec3::new(0.0, 0.0, mz),
        paper_currents_a: vec![0.12, 0.12, -0.12, -0.12],
        paper_force_n: [0.7e-6, 0.0],
        // 1 A per microcoil (Table 1); 10 turns of 7 x 7 um copper track.
        limits: vec![CoilLimits::new(1.0, 2.693); 4],
    }
}

/// Every case of the reconstruction, in the file's order.
#[must_use]
pub fn cases() -> Vec<Table2Case> {
    vec![
        four_coil_case(),
        microcoil_case(
            "64coil_table2_composite",
            "four microcoils around a 300 x 300 x 250 um bonded-NdFeB robot, M = -5.1e4 A/m along z",
            -5.1e4,
        ),
        microcoil_case(
            "64coil_dense_ndfeb",
            "the same with fully dense NdFeB, M = -1.0e6 A/m: 19.5 x the paper's force",
            -1.0e6,
        ),
    ]
}

/// One case's results, as `sim-runner table2 --json` prints them.
#[derive(Debug, Clone, Serialize)]
pub struct Table2Result {
    /// The case id.
    pub name: String,
    /// The paper's currents, A, in `coil_id` order.
    pub paper_currents_a: Vec<f64>,
    /// The point-dipole force of the paper's currents, N.
    pub force_from_paper_currents_n: [f64; 3],
    /// The paper's force (x, y), N.
    pub paper_force_n: [f64; 2],
    /// Force per ampere of each coil, N/A, in `coil_id` order.
    pub force_per_ampere_n: Vec<[f64; 3]>,
    /// What each allocator makes of the paper's force, by allocator name.
    pub allocations: BTreeMap<String, AllocationResult>,
}

/// One allocator's currents for the paper's force.
#[derive(Debug, Clone, Serialize)]
pub struct AllocationResult {
    /// Currents, A, in `coil_id` order.
    pub currents_a: Vec<f64>,
    /// The point-dipole force those currents make, N.
    pub achieved_force_n: [f64; 3],
    /// How well the demand was met (`Exact`, `Scaled { alpha }`, ...), or the error.
    pub outcome: String,
}

/// The allocators compared in Table 2, by name.
#[must_use]
pub fn allocator_names() -> [&'static str; 5] {
    [
        "min_power",
        "regularised",
        "direction_preserving",
        "sparse_l1",
        "four_adjacent",
    ]
}

fn allocator(name: &str, case: &Table2Case) -> Box<dyn CurrentAllocator> {
    match name {
        "regularised" => match Regularised::new(1e-6, 0.0) {
            Ok(r) => Box::new(r),
            Err(_) => Box::new(MinPower::new()),
        },
        "direction_preserving" => Box::new(DirectionPreserving::new()),
        "sparse_l1" => Box::new(SparseL1::new()),
        "four_adjacent" => {
            let centres = case
                .coils
                .iter()
                .map(|c| c.filaments[0].frame().center_world().truncate())
                .collect();
            let mut f = FourAdjacent::new(centres, Box::new(MinPower::new()));
            f.set_robot_positions(&[case.robot_p_world.truncate()]);
            Box::new(f)
        }
        _ => Box::new(MinPower::new()),
    }
}

/// The currents each allocator gives for the paper's in-plane force (Fx, Fy targets; Fz free),
/// with the point-dipole force rows of the case.
///
/// # Errors
/// A [`FieldError`] if the geometry puts the robot on a filament.
pub fn allocations(case: &Table2Case) -> Result<BTreeMap<String, AllocationResult>, FieldError> {
    let per_ampere = case.force_per_ampere_n()?;
    let mut a = Actuation::zeros(
        vec![RowKind::ForceX, RowKind::ForceY, RowKind::ForceZ],
        per_ampere.len(),
    );
    for (l, f) in per_ampere.iter().enumerate() {
        a.set(RowKind::ForceX, l, f.x);
        a.set(RowKind::ForceY, l, f.y);
        a.set(RowKind::ForceZ, l, f.z);
    }
    let robots = [RobotDemand {
        actuation: a.clone(),
        targets: vec![
            (RowKind::ForceX, case.paper_force_n[0]),
            (RowKind::ForceY, case.paper_force_n[1]),
        ],
    }];
    let previous = vec![0.0; per_ampere.len()];
    let request = AllocationRequest {
        robots: &robots,
        limits: &case.limits,
        previous_a: &previous,
        dt_s: 0.01,
    };
    let mut out = BTreeMap::new();
    for name in allocator_names() {
        let result = match allocator(name, case).allocate(&request) {
            Ok(alloc) => AllocationResult {
                achieved_force_n: a.force(&alloc.currents_a).to_array(),
                currents_a: alloc.currents_a,
                outcome: format!("{:?}", alloc.outcome),
            },
            Err(e) => AllocationResult {
                currents_a: Vec::new(),
                achieved_force_n: [f64::NAN; 3],
                outcome: format!("error: {e}"),
            },
        };
        out.insert(name.to_owned(), result);
    }
    Ok(out)
}

/// Computes one case.
///
/// # Errors
/// A [`FieldError`] if the geometry puts the robot on a filament.
pub fn evaluate(case: &Table2Case) -> Result<Table2Result, FieldError> {
    let per_ampere = case.force_per_ampere_n()?;
    let total = per_ampere
        .iter()
        .zip(&case.paper_currents_a)
        .fold(Vec3::ZERO, |acc, (f, i)| acc + *f * *i);
    Ok(Table2Result {
        name: case.name.to_owned(),
        paper_currents_a: case.paper_currents_a.clone(),
        force_from_paper_currents_n: total.to_array(),
        paper_force_n: case.paper_force_n,
        force_per_ampere_n: per_ampere.iter().map(|f| f.to_array()).collect(),
        allocations: allocations(case)?,
    })
}
