//! Starting gains from the robot's drag, mass and the control rate.

use magnav_core::ControlError;
use serde::{Deserialize, Serialize};

use crate::dynamics::RobotDynamics;
use crate::filter::AlphaBeta;
use crate::pid::{AntiWindup, FeedForward, MeasurementFilter, PidConfig, PidGains};

/// What the gain helper knows about the robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlantModel {
    /// Mass plus added mass, kg.
    pub inertial_mass_kg: f64,
    /// Linear drag coefficient, N s/m.
    pub drag_n_s_per_m: f64,
    /// Kinetic friction at no vertical force, N.
    pub kinetic_friction_n: f64,
    /// Static friction at no vertical force, N.
    pub static_friction_n: f64,
}

impl PlantModel {
    /// The nominal plant of a dynamics model: Stokes drag, friction with no vertical force.
    #[must_use]
    pub fn from_dynamics(dynamics: &RobotDynamics) -> Self {
        Self {
            inertial_mass_kg: dynamics.inertial_mass_kg(),
            drag_n_s_per_m: dynamics.drag().stokes_n_s_per_m(),
            kinetic_friction_n: dynamics.config().friction.mu_kinetic * dynamics.normal_load_n(0.0),
            static_friction_n: dynamics.config().friction.mu_static * dynamics.normal_load_n(0.0),
        }
    }
}

/// Starting gains for a closed-loop bandwidth omega = `bandwidth_fraction` / T.
///
/// The plant is m x'' + gamma x' = F. When drag dominates at omega (gamma >= 3 omega m) the
/// mass is dropped and a PI places both closed-loop poles of gamma s^2 + k_p s + k_i at -omega
/// (critical damping): k_p = 2 omega gamma, k_i = omega^2 gamma, k_d = 0. Otherwise a PID places
/// all three poles of m s^3 + (gamma + k_d) s^2 + k_p s + k_i at -omega:
/// k_d = 3 omega m - gamma, k_p = 3 omega^2 m, k_i = omega^3 m. A fraction of 0.1-0.2 keeps the
/// loop well inside the sampled system's stability limit and passes little measurement noise.
///
/// # Errors
/// [`ControlError::InvalidParameter`] for a non-positive or NaN argument.
pub fn suggest_gains(
    plant: &PlantModel,
    control_period_s: f64,
    bandwidth_fraction: f64,
) -> Result<PidGains, ControlError> {
    for (name, value) in [
        ("plant.inertial_mass_kg", plant.inertial_mass_kg),
        ("plant.drag_n_s_per_m", plant.drag_n_s_per_m),
        ("control_period_s", control_period_s),
        ("bandwidth_fraction", bandwidth_fraction),
    ] {
        if !(value.is_finite() && value > 0.0) {
            return Err(ControlError::InvalidParameter {
                name,
                value,
                why: "must be finite and > 0",
            });
        }
    }
    let omega = bandwidth_fraction / control_period_s;
    let (m, gamma) = (plant.inertial_mass_kg, plant.drag_n_s_per_m);
    Ok(if gamma >= 3.0 * omega * m {
        PidGains {
            kp_n_per_m: 2.0 * omega * gamma,
            ki_n_per_m_s: omega * omega * gamma,
            kd_n_s_per_m: 0.0,
        }
    } else {
        PidGains {
            kp_n_per_m: 3.0 * omega * omega * m,
            ki_n_per_m_s: omega.powi(3) * m,
            kd_n_s_per_m: 3.0 * omega * m - gamma,
        }
    })
}

/// A complete starting configuration: [`suggest_gains`] at a bandwidth fraction of 0.15, drag
/// and friction feed-forward from the plant, clamping anti-windup, a force bound, an integral
/// dead band of one noise sigma, and an alpha-beta filter tuned for the noise.
///
/// # Errors
/// [`ControlError::InvalidParameter`] for a non-positive or NaN argument.
pub fn suggest_config(
    plant: &PlantModel,
    control_period_s: f64,
    sigma_measure_m: f64,
    max_force_n: f64,
) -> Result<PidConfig, ControlError> {
    let fraction = 0.15;
    let gains = suggest_gains(plant, control_period_s, fraction)?;
    if !(sigma_measure_m.is_finite() && sigma_measure_m > 0.0) {
        return Err(ControlError::InvalidParameter {
            name: "sigma_measure_m",
            value: sigma_measure_m,
            why: "must be finite and > 0",
        });
    }
    // The filter should follow the closed loop, not the noise: a white-acceleration level of
    // a few times omega^2 sigma puts its bandwidth a few times above the loop's.
    let omega = fraction / control_period_s;
    let filter = AlphaBeta::from_noise(
        sigma_measure_m,
        16.0 * omega * omega * sigma_measure_m,
        control_period_s,
    )?;
    let config = PidConfig {
        gains,
        control_period_s,
        max_force_n,
        anti_windup: AntiWindup::Clamping,
        integral_deadband_m: sigma_measure_m,
        feed_forward: FeedForward {
            drag_n_s_per_m: plant.drag_n_s_per_m,
            friction_n: plant.kinetic_friction_n,
            friction_min_error_m: 3.0 * sigma_measure_m,
            // Just above mu_s N: the smallest force that breaks the robot loose.
            breakaway_n: plant.static_friction_n * 1.02,
        },
        filter: MeasurementFilter::AlphaBeta(filter),
    };
    config.validate()?;
    Ok(config)
}
