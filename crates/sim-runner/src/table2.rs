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
use serde::{Deserialize, Serialize};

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
    pub name: String,
    /// What the case is, for people.
    pub description: String,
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

/// Radii of the ten turns of one seed microcoil: 150 um outermost, 14 um pitch (7 um track,
/// 7 um gap).
#[must_use]
pub fn microcoil_radii_m() -> Vec<f64> {
    (0..10).map(|t| um(150.0 - 14.0 * f64::from(t))).collect()
}

/// A coil of a Table 2 file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub enum CoilSpec {
    /// One circular loop of `turns` co-located turns.
    Loop {
        /// Centre, um.
        center_um: (f64, f64, f64),
        /// Axis (any length; normalised).
        axis: (f64, f64, f64),
        /// Radius, um.
        radius_um: f64,
        /// Turns.
        turns: f64,
    },
    /// The seed's microcoil facing +z: ten one-turn loops of radii 150, 136, ..., 24 um.
    SeedMicrocoil {
        /// Centre, um.
        center_um: (f64, f64, f64),
    },
}

/// One case of a Table 2 file (lengths in um, forces in uN as the paper prints them).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseSpec {
    /// The `case_id`.
    pub name: String,
    /// What the case is.
    pub description: String,
    /// The coils, in `coil_id` order.
    pub coils: Vec<CoilSpec>,
    /// Robot centroid, um.
    pub robot_center_um: (f64, f64, f64),
    /// Robot size, um.
    pub robot_size_um: (f64, f64, f64),
    /// Robot magnetisation, world frame, A/m.
    pub robot_magnetisation_a_per_m: (f64, f64, f64),
    /// The paper's currents, A.
    pub paper_currents_a: Vec<f64>,
    /// The paper's force (x, y), uN.
    pub paper_force_un: (f64, f64),
    /// Current limit of every coil, A.
    pub max_current_a: f64,
    /// Resistance of every coil, ohm.
    pub resistance_ohm: f64,
}

/// A Table 2 file: `scenarios/table2.ron`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Table2File {
    /// The cases.
    pub cases: Vec<CaseSpec>,
}

/// The shipped `scenarios/table2.ron`, built in.
pub const SHIPPED: &str = include_str!("../../../scenarios/table2.ron");

fn v3_um((x, y, z): (f64, f64, f64)) -> Vec3 {
    Vec3::new(um(x), um(y), um(z))
}

impl CaseSpec {
    /// Builds the case's coils and robot in SI.
    ///
    /// # Errors
    /// A message naming the case and coil for an invalid loop or inconsistent lengths.
    pub fn build(&self) -> Result<Table2Case, String> {
        let err = |k: usize, e: FieldError| format!("case `{}`, coil {}: {e}", self.name, k + 1);
        let mut coils = Vec::with_capacity(self.coils.len());
        for (k, c) in self.coils.iter().enumerate() {
            let filaments = match *c {
                CoilSpec::Loop {
                    center_um,
                    axis,
                    radius_um,
                    turns,
                } => {
                    vec![
                        CircularLoop::new(
                            v3_um(center_um),
                            Vec3::new(axis.0, axis.1, axis.2),
                            um(radius_um),
                            turns,
                        )
                        .map_err(|e| err(k, e))?,
                    ]
                }
                CoilSpec::SeedMicrocoil { center_um } => microcoil_radii_m()
                    .into_iter()
                    .map(|r| {
                        CircularLoop::new(v3_um(center_um), Vec3::Z, r, 1.0).map_err(|e| err(k, e))
                    })
                    .collect::<Result<_, _>>()?,
            };
            coils.push(Table2Coil {
                coil_id: k + 1,
                filaments,
            });
        }
        if self.paper_currents_a.len() != coils.len() {
            return Err(format!(
                "case `{}`: {} paper currents for {} coils",
                self.name,
                self.paper_currents_a.len(),
                coils.len()
            ));
        }
        if !(self.max_current_a.is_finite()
            && self.max_current_a > 0.0
            && self.resistance_ohm.is_finite()
            && self.resistance_ohm > 0.0)
        {
            return Err(format!(
                "case `{}`: max_current_a and resistance_ohm must be positive",
                self.name
            ));
        }
        // Each non-finite or non-positive number here printed a table of NaN, of zeros, or of
        // a 1e300 um robot's forces, as if they were results.
        let (sx, sy, sz) = self.robot_size_um;
        if ![sx, sy, sz].iter().all(|v| *v > 0.0 && *v <= 1e6) {
            return Err(format!(
                "case `{}`: robot_size_um must be positive and at most 1e6 um (1 m), got {:?}",
                self.name, self.robot_size_um
            ));
        }
        let (cx, cy, cz) = self.robot_center_um;
        let (mx, my, mz) = self.robot_magnetisation_a_per_m;
        let (fx, fy) = self.paper_force_un;
        if ![cx, cy, cz, mx, my, mz, fx, fy]
            .iter()
            .chain(&self.paper_currents_a)
            .all(|v| v.is_finite())
        {
            return Err(format!(
                "case `{}`: robot_center_um, robot_magnetisation_a_per_m, paper_currents_a and \
                 paper_force_un must be finite numbers",
                self.name
            ));
        }
        Ok(Table2Case {
            name: self.name.clone(),
            description: self.description.clone(),
            limits: vec![CoilLimits::new(self.max_current_a, self.resistance_ohm); coils.len()],
            coils,
            robot_p_world: v3_um(self.robot_center_um),
            robot_size_m: v3_um(self.robot_size_um),
            robot_magnetisation_a_per_m: Vec3::new(mx, my, mz),
            paper_currents_a: self.paper_currents_a.clone(),
            paper_force_n: [self.paper_force_un.0 * 1e-6, self.paper_force_un.1 * 1e-6],
        })
    }
}

/// Parses a Table 2 file (`file` names it in messages) and builds its cases.
///
/// # Errors
/// `file:line:col: message` for malformed RON, or the case's message for invalid geometry.
pub fn load_str(text: &str, file: &str) -> Result<Vec<Table2Case>, String> {
    let parsed: Table2File = ron::Options::default().from_str(text).map_err(|e| {
        format!(
            "{file}:{}:{}: {}",
            e.span.start.line, e.span.start.col, e.code
        )
    })?;
    parsed.cases.iter().map(CaseSpec::build).collect()
}

/// Every case of the shipped file, in the reconstruction file's order.
///
/// # Panics
/// Never for the shipped file (a test builds it).
#[must_use]
pub fn cases() -> Vec<Table2Case> {
    // The shipped file is built into the binary and checked by the tests: failing here is a
    // build defect, said loudly rather than answered with no cases.
    load_str(SHIPPED, "scenarios/table2.ron").expect("the shipped scenarios/table2.ron builds")
}

/// The 4-coil case of the shipped file.
///
/// # Panics
/// Never for the shipped file (a test checks it has this case).
#[must_use]
pub fn four_coil_case() -> Table2Case {
    cases()
        .into_iter()
        .next()
        .expect("scenarios/table2.ron has the 4-coil case first")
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
        name: case.name.clone(),
        paper_currents_a: case.paper_currents_a.clone(),
        force_from_paper_currents_n: total.to_array(),
        paper_force_n: case.paper_force_n,
        force_per_ampere_n: per_ampere.iter().map(|f| f.to_array()).collect(),
        allocations: allocations(case)?,
    })
}
