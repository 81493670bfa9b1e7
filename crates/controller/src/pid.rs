//! PI (the seed's Eq. 7) and PID position controllers with saturation and anti-windup.

use magnav_core::{ControlError, ControlInput, ControlOutput, Controller, Vec2};
use serde::{Deserialize, Serialize};

use crate::filter::{AlphaBeta, AlphaBetaFilter};

/// Feedback gains.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PidGains {
    /// Proportional gain k_p, N/m (force per metre of position error).
    pub kp_n_per_m: f64,
    /// Integral gain k_i, N/(m s) (force per metre-second of accumulated error).
    pub ki_n_per_m_s: f64,
    /// Derivative gain k_d, N s/m (force per m/s of velocity error); 0 for the seed's PI.
    pub kd_n_s_per_m: f64,
}

/// How the integral is kept from winding up while the output saturates.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum AntiWindup {
    /// No protection at all, not even the integral bound: only for comparison in tests.
    None,
    /// Conditional integration: the integral does not move in the direction of the output
    /// while the output saturates here or the allocator reported it could not deliver.
    Clamping,
    /// Back-calculation: the integral is bled by (delivered - wanted) / T_t.
    BackCalculation {
        /// Tracking time T_t, s.
        tracking_time_s: f64,
    },
}

/// Optional filtering of the measured position before the control law sees it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum MeasurementFilter {
    /// Raw measurements (the seed's Eq. 7); velocity from the finite difference.
    None,
    /// An alpha-beta filter; its velocity feeds the derivative term.
    AlphaBeta(AlphaBeta),
}

/// Feed-forward terms added to the feedback force.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct FeedForward {
    /// Drag coefficient the reference velocity is multiplied by, N s/m (0: none).
    pub drag_n_s_per_m: f64,
    /// Kinetic friction to cancel, N (0: none): applied along the reference velocity, or when
    /// the reference is at rest, along the error while it exceeds `friction_min_error_m`.
    pub friction_n: f64,
    /// Error below which a resting reference gets no friction feed-forward, m.
    pub friction_min_error_m: f64,
    /// Static friction to break away with, N (0: none). Applied for one tick instead of
    /// `friction_n` when the robot is believed to rest: at the start of a motion, when it lags
    /// the moving reference by more than `friction_min_error_m` (it stuck), and for a resting
    /// reference as pulse-and-coast steps while the error exceeds `friction_min_error_m`.
    /// Without it a friction-dominated robot waits for the integral to exceed mu_s N.
    pub breakaway_n: f64,
}

/// Everything that defines a PI/PID controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PidConfig {
    /// Feedback gains.
    pub gains: PidGains,
    /// Control period T = 1 / (control rate), s; the integral is the sum of e T.
    pub control_period_s: f64,
    /// Largest force magnitude the controller asks for, N (`f64::INFINITY`: unbounded). With
    /// anti-windup on, the integral term is also bounded by it.
    pub max_force_n: f64,
    /// Anti-windup scheme.
    pub anti_windup: AntiWindup,
    /// Errors smaller than this are not integrated, m (0: always integrate). Stops the integral
    /// from creeping while the robot rests on the floor next to its waypoint.
    pub integral_deadband_m: f64,
    /// Feed-forward terms.
    pub feed_forward: FeedForward,
    /// Measurement filter.
    pub filter: MeasurementFilter,
}

impl PidConfig {
    /// The seed's PI of Eq. 7, F = k_p e + k_i sum(e T), unsaturated, unfiltered.
    #[must_use]
    pub fn seed_pi(kp_n_per_m: f64, ki_n_per_m_s: f64, control_period_s: f64) -> Self {
        Self {
            gains: PidGains {
                kp_n_per_m,
                ki_n_per_m_s,
                kd_n_s_per_m: 0.0,
            },
            control_period_s,
            max_force_n: f64::INFINITY,
            anti_windup: AntiWindup::None,
            integral_deadband_m: 0.0,
            feed_forward: FeedForward::default(),
            filter: MeasurementFilter::None,
        }
    }

    /// Checks every parameter's domain.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] naming the first bad parameter.
    pub fn validate(&self) -> Result<(), ControlError> {
        let finite_non_negative = |name: &'static str, value: f64| {
            if value.is_finite() && value >= 0.0 {
                Ok(())
            } else {
                Err(ControlError::InvalidParameter {
                    name,
                    value,
                    why: "must be finite and >= 0",
                })
            }
        };
        finite_non_negative("gains.kp_n_per_m", self.gains.kp_n_per_m)?;
        finite_non_negative("gains.ki_n_per_m_s", self.gains.ki_n_per_m_s)?;
        finite_non_negative("gains.kd_n_s_per_m", self.gains.kd_n_s_per_m)?;
        if !(self.control_period_s.is_finite() && self.control_period_s > 0.0) {
            return Err(ControlError::InvalidParameter {
                name: "control_period_s",
                value: self.control_period_s,
                why: "must be finite and > 0",
            });
        }
        if self.max_force_n.is_nan() || self.max_force_n <= 0.0 {
            return Err(ControlError::InvalidParameter {
                name: "max_force_n",
                value: self.max_force_n,
                why: "must be > 0 (infinity for unbounded)",
            });
        }
        finite_non_negative("integral_deadband_m", self.integral_deadband_m)?;
        finite_non_negative(
            "feed_forward.drag_n_s_per_m",
            self.feed_forward.drag_n_s_per_m,
        )?;
        finite_non_negative("feed_forward.friction_n", self.feed_forward.friction_n)?;
        finite_non_negative("feed_forward.breakaway_n", self.feed_forward.breakaway_n)?;
        finite_non_negative(
            "feed_forward.friction_min_error_m",
            self.feed_forward.friction_min_error_m,
        )?;
        if let AntiWindup::BackCalculation { tracking_time_s } = self.anti_windup
            && !(tracking_time_s.is_finite() && tracking_time_s > 0.0)
        {
            return Err(ControlError::InvalidParameter {
                name: "anti_windup.tracking_time_s",
                value: tracking_time_s,
                why: "must be finite and > 0",
            });
        }
        if let MeasurementFilter::AlphaBeta(g) = self.filter {
            AlphaBeta::new(g.alpha, g.beta)?;
        }
        Ok(())
    }
}

/// A PI/PID position controller for one robot (implements [`Controller`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PidController {
    config: PidConfig,
    /// k_i times the integral of the error, N (kept in force units so saturation bounds it).
    integral_n: Vec2,
    filter: Option<AlphaBetaFilter>,
    last_measured: Option<Vec2>,
    last_demand: Option<Vec2>,
    /// The controller's belief that the robot slides (so kinetic, not static, friction applies).
    believed_sliding: bool,
    /// The previous tick applied the breakaway force.
    pulsed: bool,
}

impl PidController {
    /// A controller from a validated configuration.
    ///
    /// # Errors
    /// [`ControlError::InvalidParameter`] as [`PidConfig::validate`].
    pub fn new(config: PidConfig) -> Result<Self, ControlError> {
        config.validate()?;
        let filter = match config.filter {
            MeasurementFilter::None => None,
            MeasurementFilter::AlphaBeta(g) => Some(AlphaBetaFilter::new(g)),
        };
        Ok(Self {
            config,
            integral_n: Vec2::ZERO,
            filter,
            last_measured: None,
            last_demand: None,
            believed_sliding: false,
            pulsed: false,
        })
    }

    /// The configuration.
    #[must_use]
    pub fn config(&self) -> &PidConfig {
        &self.config
    }

    /// The integral term k_i int e dt, N.
    #[must_use]
    pub fn integral_n(&self) -> Vec2 {
        self.integral_n
    }

    fn saturate(&self, u: Vec2) -> Vec2 {
        let n = u.length();
        if n > self.config.max_force_n {
            u * (self.config.max_force_n / n)
        } else {
            u
        }
    }

    /// Friction feed-forward with the stiction belief: kinetic friction along the reference
    /// velocity while sliding, one tick of breakaway force when the robot is believed stuck.
    fn friction_feed_forward(&mut self, e: Vec2, v_ref: Vec2) -> Vec2 {
        let ff = self.config.feed_forward;
        let pulse_allowed = ff.breakaway_n > ff.friction_n && !self.pulsed;
        if v_ref.length() > 0.0 {
            let dir = v_ref.normalize();
            let stuck = !self.believed_sliding || e.dot(dir) > ff.friction_min_error_m;
            self.believed_sliding = true;
            if stuck && pulse_allowed {
                self.pulsed = true;
                return dir * ff.breakaway_n;
            }
            self.pulsed = false;
            return dir * ff.friction_n;
        }
        let e_len = e.length();
        if e_len <= ff.friction_min_error_m || e_len == 0.0 {
            self.believed_sliding = false;
            self.pulsed = false;
            return Vec2::ZERO;
        }
        let dir = e / e_len;
        if ff.breakaway_n > ff.friction_n {
            // Pulse and coast: after a breakaway tick friction brakes the robot for one tick,
            // so each step is one bounded throw instead of a run-away slide.
            if self.pulsed {
                self.pulsed = false;
                self.believed_sliding = false;
                return Vec2::ZERO;
            }
            self.pulsed = true;
            self.believed_sliding = true;
            return dir * ff.breakaway_n;
        }
        self.believed_sliding = true;
        dir * ff.friction_n
    }

    fn bound_integral(&mut self) {
        let n = self.integral_n.length();
        if n > self.config.max_force_n {
            self.integral_n *= self.config.max_force_n / n;
        }
    }
}

impl Controller for PidController {
    fn command(&mut self, input: &ControlInput) -> Result<ControlOutput, ControlError> {
        if !input.measured_p_world.is_finite() {
            return Err(ControlError::NonFinite {
                what: "measured_p_world",
            });
        }
        if !input.reference_p_world.is_finite() {
            return Err(ControlError::NonFinite {
                what: "reference_p_world",
            });
        }
        if !input.reference_v_world.is_finite() {
            return Err(ControlError::NonFinite {
                what: "reference_v_world",
            });
        }
        if input.achieved_force_world.is_some_and(|f| !f.is_finite()) {
            return Err(ControlError::NonFinite {
                what: "achieved_force_world",
            });
        }
        if !input.t_s.is_finite() {
            return Err(ControlError::NonFinite { what: "t_s" });
        }
        let c = self.config;
        let t = c.control_period_s;
        let (p_hat, v_hat) = match &mut self.filter {
            Some(f) => f.update(input.measured_p_world, t),
            None => {
                let v = self
                    .last_measured
                    .map_or(Vec2::ZERO, |prev| (input.measured_p_world - prev) / t);
                (input.measured_p_world, v)
            }
        };
        self.last_measured = Some(input.measured_p_world);

        let e = input.reference_p_world - p_hat;
        let ff_friction = self.friction_feed_forward(e, input.reference_v_world);
        let ff = input.reference_v_world * c.feed_forward.drag_n_s_per_m + ff_friction;
        let fixed =
            c.gains.kp_n_per_m * e + c.gains.kd_n_s_per_m * (input.reference_v_world - v_hat) + ff;
        let increment = if e.length() > c.integral_deadband_m {
            c.gains.ki_n_per_m_s * e * t
        } else {
            Vec2::ZERO
        };
        // The allocator's report on our previous demand: a shortfall means it saturated.
        let allocator_short = match (input.achieved_force_world, self.last_demand) {
            (Some(achieved), Some(wanted)) => {
                let gap = wanted - achieved;
                (gap.length() > 1e-6 * wanted.length()).then_some((wanted, achieved))
            }
            _ => None,
        };

        match c.anti_windup {
            AntiWindup::None => self.integral_n += increment,
            AntiWindup::Clamping => {
                let candidate = self.integral_n + increment;
                let u_candidate = fixed + candidate;
                let saturated_here = u_candidate.length() > c.max_force_n;
                let pushes_here = increment.dot(u_candidate) > 0.0;
                let pushes_allocator =
                    allocator_short.is_some_and(|(wanted, _)| increment.dot(wanted) > 0.0);
                if !((saturated_here && pushes_here) || pushes_allocator) {
                    self.integral_n = candidate;
                }
            }
            AntiWindup::BackCalculation { tracking_time_s } => {
                self.integral_n += increment;
                let u_unsat = fixed + self.integral_n;
                let u_sat = self.saturate(u_unsat);
                self.integral_n += (u_sat - u_unsat) * (t / tracking_time_s);
                if let Some((wanted, achieved)) = allocator_short {
                    self.integral_n += (achieved - wanted) * (t / tracking_time_s);
                }
            }
        }
        if c.anti_windup != AntiWindup::None {
            self.bound_integral();
        }
        let force_world = self.saturate(fixed + self.integral_n);
        self.last_demand = Some(force_world);
        Ok(ControlOutput { force_world })
    }

    fn reset(&mut self) {
        self.integral_n = Vec2::ZERO;
        self.last_measured = None;
        self.last_demand = None;
        self.believed_sliding = false;
        self.pulsed = false;
        if let Some(f) = &mut self.filter {
            f.reset();
        }
    }
}
