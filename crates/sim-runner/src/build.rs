//! From a scenario to the objects the closed loop runs: coils, limits, robot models, grids.

use controller::{DynamicsConfig, RobotDynamics};
use magfield::{CoilSet, Magnet, MagnetPose, Material, actuation};
use magnav_core::{CoilLimits, RowKind, Vec2, Vec3, units::um};

use crate::geometry::Rect;
use crate::scenario::{CoilSystemSpec, RobotKind, Scenario, um2};

/// Side of the seed's 4-coil workspace, m (15.24 mm).
pub const FOUR_COIL_WORKSPACE_M: f64 = 15.24e-3;
/// Default microcoil pitch, m.
pub const DEFAULT_PITCH_M: f64 = 500e-6;
/// Copper resistivity at 20 C, ohm m.
pub const COPPER_RESISTIVITY_OHM_M: f64 = 1.72e-8;
/// Most coils along either side of a microcoil array: 128 x 128 = 16 384 coils, sixteen times
/// the 100-robot scenario's 32 x 32. Beyond it a typo (`rows: 100000`) would allocate
/// terabytes before anything could say so.
pub const MAX_ARRAY_SIDE: u32 = 128;

/// The coils of a scenario with their limits and workspace.
#[derive(Debug, Clone)]
pub struct CoilRig {
    /// Every coil, one column each.
    pub coils: CoilSet,
    /// Per-coil limits, same order.
    pub limits: Vec<CoilLimits>,
    /// Where robots may be, m.
    pub workspace: Rect,
    /// Coil centres projected on the robot plane, m (for figures and the four-adjacent rule).
    pub centers_world: Vec<Vec2>,
    /// Outer radius of each coil, m (for figures).
    pub radii_m: Vec<f64>,
    /// The hardware description (electrical, thermal) the safety guard and driver use.
    pub system: coilsys_hw::CoilSystem,
}

/// The workspace rectangle of a coil system, m, centred on the origin.
#[must_use]
pub fn workspace_rect(spec: &CoilSystemSpec) -> Rect {
    match spec {
        CoilSystemSpec::FourCoil { .. } => {
            Rect::centered(Vec2::ZERO, Vec2::splat(FOUR_COIL_WORKSPACE_M))
        }
        CoilSystemSpec::MicrocoilArray {
            rows,
            cols,
            pitch_um,
            ..
        } => {
            let pitch = pitch_um.map_or(DEFAULT_PITCH_M, um);
            Rect::centered(
                Vec2::ZERO,
                Vec2::new(f64::from(*cols) * pitch, f64::from(*rows) * pitch),
            )
        }
    }
}

/// The planner grid of a scenario on `workspace`: the corner of its first cell, m, and its
/// cells along x and y (at least 1 each; as counts in f64, so that a cell far too small for the
/// workspace is reported instead of wrapping). On a microcoil array the cell centres sit between
/// four coils (the seed's waypoints).
#[must_use]
pub fn planner_grid_layout(scenario: &Scenario, workspace: Rect) -> (Vec2, f64, f64) {
    let cell = um(scenario.planner.cell_um);
    let origin = match scenario.coil_system {
        CoilSystemSpec::MicrocoilArray { .. } => workspace.min + Vec2::splat(cell / 2.0),
        CoilSystemSpec::FourCoil { .. } => workspace.min,
    };
    let span = workspace.max - origin;
    (
        origin,
        (span.x / cell).floor().max(1.0),
        (span.y / cell).floor().max(1.0),
    )
}

/// How far the planner grid grows the static obstacles for robots of `kind`, m: the scenario's
/// `inflation_um`, else the robot's bounding radius.
#[must_use]
pub fn inflation_m(scenario: &Scenario, kind: RobotKind) -> f64 {
    scenario
        .planner
        .inflation_um
        .map_or(bounding_radius_m(robot_body_size(kind)), um)
}

/// Radius of the disc that holds a body of `size_m` (x, y, z) at any heading, m.
fn bounding_radius_m(size_m: Vec3) -> f64 {
    0.5 * size_m.truncate().length()
}

/// Radii of a seed microcoil's ten turns: 150 um outermost, 14 um pitch (7 um track + 7 um gap).
#[must_use]
pub fn microcoil_radii_m() -> Vec<f64> {
    (0..10).map(|t| um(150.0 - 14.0 * f64::from(t))).collect()
}

/// The first field of a coil system outside its domain, with a message that names the allowed
/// values; `None` when [`coil_rig`] can build it. `validate` reports it at the field, and
/// `coil_rig` refuses the same specs.
#[must_use]
pub fn coil_system_problem(spec: &CoilSystemSpec) -> Option<(&'static str, String)> {
    if let CoilSystemSpec::MicrocoilArray {
        rows,
        cols,
        pitch_um,
        ..
    } = spec
    {
        for (key, v) in [("rows", *rows), ("cols", *cols)] {
            if !(1..=MAX_ARRAY_SIDE).contains(&v) {
                return Some((
                    key,
                    format!("a microcoil array needs {key} in 1..={MAX_ARRAY_SIDE}, got {v}"),
                ));
            }
        }
        let pitch = pitch_um.map_or(DEFAULT_PITCH_M, um);
        let outer = microcoil_radii_m()[0];
        if !(pitch.is_finite() && pitch > 2.0 * outer) {
            return Some((
                "pitch_um",
                format!(
                    "pitch_um must exceed the coil diameter {:.0} um, got {:?}",
                    2.0 * outer * 1e6,
                    pitch * 1e6
                ),
            ));
        }
    }
    let imax = current_limit_a(spec);
    (!(imax.is_finite() && imax > 0.0)).then(|| {
        (
            "max_current_a",
            format!("max_current_a must be a positive number of amperes, got {imax:?}"),
        )
    })
}

/// Every coil's current limit, A: the spec's `max_current_a`, else 5 A on the 4-coil system
/// (the seed's) and 1 A on a microcoil array (seed section 6).
#[must_use]
pub fn current_limit_a(spec: &CoilSystemSpec) -> f64 {
    match spec {
        CoilSystemSpec::FourCoil { max_current_a } => max_current_a.unwrap_or(5.0),
        CoilSystemSpec::MicrocoilArray { max_current_a, .. } => max_current_a.unwrap_or(1.0),
    }
}

/// Builds the coil system: `coilsys-hw`'s description of it (geometry, resistance, slew and
/// thermal limits, the one source of those numbers) with the scenario's current limit.
///
/// # Errors
/// A message for a spec outside its domain ([`coil_system_problem`]).
pub fn coil_rig(spec: &CoilSystemSpec) -> Result<CoilRig, String> {
    if let Some((_, message)) = coil_system_problem(spec) {
        return Err(message);
    }
    let workspace = workspace_rect(spec);
    let imax = current_limit_a(spec);
    let mut system = match spec {
        CoilSystemSpec::FourCoil { .. } => coilsys_hw::CoilSystem::four_coil(),
        CoilSystemSpec::MicrocoilArray {
            rows,
            cols,
            pitch_um,
            ..
        } => coilsys_hw::CoilSystem::microcoil_array(
            *rows as usize,
            *cols as usize,
            pitch_um.map_or(DEFAULT_PITCH_M, um),
            coilsys_hw::SpiralTrack::seed(),
        ),
    }
    .map_err(|e| e.to_string())?;
    for c in &mut system.channels {
        c.limits.max_current_a = imax;
    }
    let coils = system.field_model().clone();
    let centers_world = coils
        .coils()
        .iter()
        .map(|c| c.center_world().truncate())
        .collect();
    // Drawn: the 4-coil system's 10 mm coils around the workspace, the spirals' outer turn.
    let radius = match spec {
        CoilSystemSpec::FourCoil { .. } => 10e-3,
        CoilSystemSpec::MicrocoilArray { .. } => microcoil_radii_m()[0],
    };
    let radii_m = vec![radius; coils.len()];
    Ok(CoilRig {
        limits: system.limits(),
        coils,
        workspace,
        centers_world,
        radii_m,
        system,
    })
}

/// Body size of a robot kind (x, y, z), m.
#[must_use]
pub fn robot_body_size(kind: RobotKind) -> Vec3 {
    match kind {
        RobotKind::NickelSu8 => Vec3::new(um(450.0), um(150.0), um(50.5)),
        RobotKind::NdFeB => Vec3::new(um(300.0), um(300.0), um(250.0)),
    }
}

/// Nickel saturation magnetisation, A/m.
pub const NICKEL_MS_A_PER_M: f64 = 4.85e5;
/// Effective susceptibility of the 0.5 um nickel film along its 450 um length: the shape
/// demagnetising factor there is about t / L ~ 1e-3, so chi_eff ~ 1 / N.
pub const NICKEL_FILM_CHI_EFF: f64 = 1000.0;
/// Magnetisation of the microcoil robot, A/m: the bonded NdFeB that reproduces Table 2
/// (fully dense NdFeB, 1e6 A/m, would give 19.5 x the paper's force; see table2_physics.csv).
pub const BONDED_NDFEB_MZ_A_PER_M: f64 = -5.1e4;
/// The field a soft robot is held in along its heading so that its moment stays saturated and
/// its force linear in the currents, T.
pub const SOFT_ALIGN_FIELD_T: f64 = 1e-3;

/// Accuracy of every force and torque column the simulated world computes, relative to the
/// largest column: far below the 20 um tracking noise's effect, and 2x cheaper than 1e-6.
pub const ACTUATION_TOLERANCE: f64 = 1e-4;

/// Accuracy of the actuation maps the loop computes every tick for its allocation (the
/// controller's model of the coils, at the measured pose), relative to the largest column.
///
/// The map is made at the tracker's estimate, not at the robot's true pose: with the shipped
/// 20 um of noise, 275 um above a 500 um array, its columns are off by some percent of the
/// nearest coil's in any case, more than a hundred times this. Three times looser than the
/// world's [`ACTUATION_TOLERANCE`], a 32 x 32 array's force rows are cut off nearer and keep
/// 40 % fewer coils after pruning: the 100-robot run's control side takes about three quarters
/// of its time at the median (docs/speed-log.md, "Session 23"). The world's wrenches stay at
/// [`ACTUATION_TOLERANCE`]: the physics is not made coarser.
pub const CONTROL_TOLERANCE: f64 = 3e-4;

/// The physical model of one robot.
#[derive(Debug, Clone)]
pub struct RobotModel {
    /// The robot kind.
    pub kind: RobotKind,
    /// The magnet (for fields and forces), at [`ACTUATION_TOLERANCE`]: the world's.
    pub magnet: Magnet,
    /// The same magnet at [`CONTROL_TOLERANCE`], for the actuation maps the loop allocates
    /// with at every tick.
    pub control_magnet: Magnet,
    /// The same magnet as a point dipole, for robot-robot forces: the robots are kept at least a
    /// cell apart, where the dipole-dipole closed form errs by O((size / distance)^2) and costs
    /// nanoseconds instead of a double volume integral.
    pub interaction_magnet: Magnet,
    /// Height of the magnet's centroid above the coil plane, m.
    pub magnet_z_m: f64,
    /// Rigid-body dynamics (mass, drag, friction).
    pub dynamics: RobotDynamics,
    /// Body size, m.
    pub size_m: Vec3,
}

impl RobotModel {
    /// The magnet pose for a planar pose.
    #[must_use]
    pub fn magnet_pose(&self, p_world: Vec2, heading_rad: f64) -> MagnetPose {
        MagnetPose::new(p_world.extend(self.magnet_z_m), heading_rad)
    }

    /// Radius of the disc that holds the body at any heading, m.
    #[must_use]
    pub fn bounding_radius_m(&self) -> f64 {
        bounding_radius_m(self.size_m)
    }

    /// The actuation rows the allocator constrains for this robot, with their wanted values,
    /// given the in-plane force demand and the heading.
    #[must_use]
    pub fn targets(&self, force_world: Vec2, heading_rad: f64) -> Vec<(RowKind, f64)> {
        match self.kind {
            // The film's moment follows the field's component on its easy axis: hold B along the
            // heading so the moment (and the force's sign) is known and saturated.
            RobotKind::NickelSu8 => vec![
                (RowKind::ForceX, force_world.x),
                (RowKind::ForceY, force_world.y),
                (RowKind::FieldX, SOFT_ALIGN_FIELD_T * heading_rad.cos()),
                (RowKind::FieldY, SOFT_ALIGN_FIELD_T * heading_rad.sin()),
            ],
            // F_z held at zero: left free, the cheapest currents often lift the robot, which then
            // loses its friction and races off; pulled down, it sticks harder.
            RobotKind::NdFeB => vec![
                (RowKind::ForceX, force_world.x),
                (RowKind::ForceY, force_world.y),
                (RowKind::ForceZ, 0.0),
            ],
        }
    }
}

/// Builds a robot model, calibrating the cuboid quadrature against the coils at `start` (for
/// the brute-force `_volume` references; the runner's loops use
/// [`robot_model_uncalibrated`]).
///
/// # Errors
/// A message if the body or magnet is invalid.
pub fn robot_model(kind: RobotKind, coils: &CoilSet, start: Vec2) -> Result<RobotModel, String> {
    let mut model = robot_model_uncalibrated(kind)?;
    let pose = model.magnet_pose(start, 0.0);
    model
        .magnet
        .calibrate_order(coils, &pose, ACTUATION_TOLERANCE)
        .map_err(|e| e.to_string())?;
    Ok(model)
}

/// A robot model without the volume-rule calibration, at [`ACTUATION_TOLERANCE`]: enough for
/// the error-controlled [`actuation`] and for a table domain; the calibrated order serves only
/// the brute-force `_volume` references (calibrating against 1024 exact spirals takes ~0.3 s).
///
/// # Errors
/// A message if the body or magnet is invalid.
pub fn robot_model_uncalibrated(kind: RobotKind) -> Result<RobotModel, String> {
    let size_m = robot_body_size(kind);
    let (magnet, magnet_z_m, config) = match kind {
        RobotKind::NickelSu8 => {
            let film = Vec3::new(size_m.x, size_m.y, um(0.5));
            let m = Magnet::cuboid(
                film,
                Material::Soft {
                    chi_eff: NICKEL_FILM_CHI_EFF,
                    saturation_a_per_m: NICKEL_MS_A_PER_M,
                },
            )
            .map_err(|e| e.to_string())?;
            // The coils' plane passes through the workspace; the film sits 50 um above the
            // floor, which is nothing against 10 mm coils.
            (m, 0.0, DynamicsConfig::four_coil_robot())
        }
        RobotKind::NdFeB => {
            let m = Magnet::cuboid(
                size_m,
                Material::Hard {
                    magnetization_body_a_per_m: Vec3::new(0.0, 0.0, BONDED_NDFEB_MZ_A_PER_M),
                },
            )
            .map_err(|e| e.to_string())?;
            // On a 150 um cover slip: centroid 150 + 125 um above the coils.
            (m, um(275.0), DynamicsConfig::microcoil_robot())
        }
    };
    let dynamics = RobotDynamics::new(config).map_err(|e| e.to_string())?;
    let interaction_magnet =
        Magnet::point_dipole(magnet.volume_m3(), *magnet.material()).map_err(|e| e.to_string())?;
    Ok(RobotModel {
        kind,
        interaction_magnet,
        control_magnet: magnet
            .clone()
            .with_tolerance(CONTROL_TOLERANCE)
            .map_err(|e| e.to_string())?,
        magnet: magnet
            .with_tolerance(ACTUATION_TOLERANCE)
            .map_err(|e| e.to_string())?,
        magnet_z_m,
        dynamics,
        size_m,
    })
}

/// Relative tolerance of [`force_capacity_n`]'s search: the capacity only sets the controller's
/// force limit (half of it), and to 1e-3 the exact solver's own bound and a probe or two under
/// it find it without clarabel's LP and a bisection to 1e-9 (100 robots on 1024 coils: 7.3 s of
/// setup to 0.7 s; fig8's capacity 5.2020 -> 5.1968 uN).
pub const CAPACITY_TOLERANCE: f64 = 1e-3;

/// The in-plane force the coils can make on a robot at `pose` in every direction, N: the
/// smallest, over eight directions, of the largest force the direction-preserving allocator
/// reaches with the robot's other constraints (field along the heading, no vertical pull) held,
/// certified reachable and within [`CAPACITY_TOLERANCE`] of the largest.
///
/// # Errors
/// A message if the field or the allocation fails at this pose.
pub fn force_capacity_n(
    rig: &CoilRig,
    model: &RobotModel,
    p_world: Vec2,
    heading_rad: f64,
) -> Result<f64, String> {
    use magnav_core::{AllocationOutcome, AllocationRequest, CurrentAllocator, RobotDemand};
    let a = actuation(
        &rig.coils,
        &model.magnet,
        &model.magnet_pose(p_world, heading_rad),
    )
    .map_err(|e| e.to_string())?;
    let probe = 1e-3; // N: far beyond any coil, so alpha measures the capacity
    let previous = vec![0.0; rig.limits.len()];
    let mut allocator = current_opt::DirectionPreserving::new()
        .with_tolerance(CAPACITY_TOLERANCE)
        .map_err(|e| e.to_string())?;
    let mut capacity = f64::INFINITY;
    for k in 0..8 {
        let theta = f64::from(k) * std::f64::consts::FRAC_PI_4;
        let mut targets = model.targets(Vec2::new(theta.cos(), theta.sin()) * probe, heading_rad);
        // Keep the non-force constraints at full size: only the force is probed.
        let fixed: Vec<(RowKind, f64)> = targets.drain(2..).collect();
        let robots = [RobotDemand {
            actuation: a.clone(),
            targets: targets.into_iter().chain(fixed).collect(),
        }];
        let request = AllocationRequest {
            robots: &robots,
            limits: &rig.limits,
            previous_a: &previous,
            dt_s: 1.0,
        };
        let out = allocator.allocate(&request).map_err(|e| e.to_string())?;
        let reach = match out.outcome {
            AllocationOutcome::Exact => probe,
            AllocationOutcome::Scaled { alpha } => alpha * probe,
            AllocationOutcome::LeastSquares { .. } | AllocationOutcome::Infeasible => 0.0,
        };
        capacity = capacity.min(reach);
    }
    Ok(capacity)
}

/// A robot whose coils cannot overcome static friction.
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionWarning {
    /// Index of the robot.
    pub robot: usize,
    /// The numbers.
    pub message: String,
}

/// Checks, at every robot's start, that the coils at their limits can beat static friction.
#[must_use]
pub fn friction_warnings(scenario: &Scenario) -> Vec<FrictionWarning> {
    let Ok(rig) = coil_rig(&scenario.coil_system) else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (k, r) in scenario.robots.iter().enumerate() {
        let start = um2(r.start_um);
        let Ok(model) = robot_model_uncalibrated(r.kind) else {
            continue;
        };
        let heading = r.heading_deg.to_radians();
        let Ok(a) = actuation(
            &rig.coils,
            &model.magnet,
            &model.magnet_pose(start, heading),
        ) else {
            continue;
        };
        // An upper bound of the in-plane force: every coil at its limit, each adding its full
        // in-plane force per ampere.
        let f_max: f64 = (0..a.n_coils())
            .map(|l| a.force_per_ampere(l).truncate().length() * rig.limits[l].max_current_a)
            .sum();
        let friction =
            model.dynamics.config().friction.mu_static * model.dynamics.buoyant_weight_n();
        if f_max < friction {
            out.push(FrictionWarning {
                robot: k,
                message: format!(
                    "robot `{}`: at most {:.4} uN of in-plane force at its start with every coil at its limit, below static friction mu_s N = {:.4} uN: it cannot move (raise max_current_a)",
                    r.name,
                    f_max * 1e6,
                    friction * 1e6
                ),
            });
        }
    }
    out
}
