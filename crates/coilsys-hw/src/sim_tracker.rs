//! A simulated camera tracker: frame rate, latency, Gaussian noise, bias and dropouts.

use std::collections::VecDeque;

use magnav_core::{HardwareError, Observation, Pose2, Tracker, Vec2};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// Camera model parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrackerConfig {
    /// Standard deviation of the position noise per axis, m.
    pub position_sigma_m: f64,
    /// Standard deviation of the heading noise, rad.
    pub heading_sigma_rad: f64,
    /// Constant position bias (a calibration error), m.
    pub bias_m: Vec2,
    /// Time from exposure to report, s.
    pub latency_s: f64,
    /// Frames per second; frames are exposed at `k / frame_rate_hz`.
    pub frame_rate_hz: f64,
    /// Probability that a robot is missing from a frame.
    pub dropout_probability: f64,
    /// Seed of the noise and dropouts.
    pub seed: u64,
}

impl Default for TrackerConfig {
    /// 20 um position noise, 0.01 rad heading noise, no bias, 10 ms latency, 100 Hz, 1 % dropouts.
    fn default() -> Self {
        Self {
            position_sigma_m: 20e-6,
            heading_sigma_rad: 0.01,
            bias_m: Vec2::ZERO,
            latency_s: 10e-3,
            frame_rate_hz: 100.0,
            dropout_probability: 0.01,
            seed: 0,
        }
    }
}

/// A seeded, deterministic camera.
///
/// Every call records the true poses; when a frame has been exposed at least `latency_s` before
/// the call time and not yet reported, the latest such frame is reported, showing the truth
/// as it was at exposure (the last recorded truth at or before it) plus bias and noise, with
/// `t_s` the exposure time. Otherwise, and for dropped robots, the answer is `None`.
#[derive(Debug, Clone)]
pub struct SimTracker {
    config: TrackerConfig,
    rng: ChaCha8Rng,
    position_noise: Normal<f64>,
    heading_noise: Normal<f64>,
    history: VecDeque<(f64, Vec<Pose2>)>,
    last_frame: Option<i64>,
}

impl SimTracker {
    /// A tracker with the given camera model.
    ///
    /// # Errors
    /// [`HardwareError::Fault`] for a negative sigma or latency, a frame rate <= 0 or a dropout
    /// probability outside [0, 1].
    pub fn new(config: TrackerConfig) -> Result<Self, HardwareError> {
        let bad = |what: &str| Err(HardwareError::Fault(format!("tracker config: {what}")));
        if !(config.frame_rate_hz.is_finite() && config.frame_rate_hz > 0.0) {
            return bad("frame rate must be > 0");
        }
        if !(config.latency_s.is_finite() && config.latency_s >= 0.0) {
            return bad("latency must be >= 0");
        }
        if !(0.0..=1.0).contains(&config.dropout_probability) {
            return bad("dropout probability must be in [0, 1]");
        }
        if !(config.position_sigma_m >= 0.0 && config.heading_sigma_rad >= 0.0) {
            return bad("noise sigmas must be >= 0");
        }
        if !config.bias_m.is_finite() {
            return bad("bias must be finite");
        }
        let normal = |s: f64| Normal::new(0.0, s).map_err(|e| HardwareError::Fault(e.to_string()));
        Ok(Self {
            rng: ChaCha8Rng::seed_from_u64(config.seed),
            position_noise: normal(config.position_sigma_m)?,
            heading_noise: normal(config.heading_sigma_rad)?,
            history: VecDeque::new(),
            last_frame: None,
            config,
        })
    }

    /// The camera model.
    #[must_use]
    pub fn config(&self) -> &TrackerConfig {
        &self.config
    }

    fn truth_at(&self, t_s: f64) -> Option<&[Pose2]> {
        self.history
            .iter()
            .rev()
            .find(|(t, _)| *t <= t_s + 1e-12)
            .map(|(_, p)| p.as_slice())
    }
}

impl Tracker for SimTracker {
    fn observe(
        &mut self,
        t_s: f64,
        truth: &[Pose2],
    ) -> Result<Vec<Option<Observation>>, HardwareError> {
        if !t_s.is_finite() {
            return Err(HardwareError::Fault("non-finite tracker time".into()));
        }
        if self.history.back().is_none_or(|(t, _)| t_s >= *t) {
            self.history.push_back((t_s, truth.to_vec()));
        }
        let period = 1.0 / self.config.frame_rate_hz;
        // The small slack keeps frames at exact multiples of the period from being lost to rounding.
        let frame = ((t_s - self.config.latency_s) / period + 1e-9).floor() as i64;
        let exposure = frame as f64 * period;
        // Keep history back to the exposure we may still need.
        while self.history.len() > 1 && self.history[1].0 <= exposure + 1e-12 {
            self.history.pop_front();
        }
        let fresh = frame >= 0 && self.last_frame.is_none_or(|f| frame > f);
        let Some(seen) = fresh
            .then(|| self.truth_at(exposure).map(<[Pose2]>::to_vec))
            .flatten()
        else {
            return Ok(vec![None; truth.len()]);
        };
        self.last_frame = Some(frame);
        let mut out = Vec::with_capacity(truth.len());
        for k in 0..truth.len() {
            let dropped = self.rng.random_bool(self.config.dropout_probability);
            let noise = Vec2::new(
                self.position_noise.sample(&mut self.rng),
                self.position_noise.sample(&mut self.rng),
            );
            let dh = self.heading_noise.sample(&mut self.rng);
            out.push(match (dropped, seen.get(k)) {
                (false, Some(p)) => Some(Observation {
                    t_s: exposure,
                    pose: Pose2::new(p.p_world + self.config.bias_m + noise, p.heading_rad + dh),
                }),
                _ => None,
            });
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    fn moving(t: f64) -> Vec<Pose2> {
        vec![Pose2::new(Vec2::new(t * 1e-3, 0.0), 0.0)]
    }

    #[test]
    fn latency_and_frame_rate_without_noise() {
        let mut tr = SimTracker::new(TrackerConfig {
            position_sigma_m: 0.0,
            heading_sigma_rad: 0.0,
            latency_s: 0.02,
            frame_rate_hz: 50.0,
            dropout_probability: 0.0,
            ..TrackerConfig::default()
        })
        .unwrap();
        let mut frames = 0;
        for k in 0..=100 {
            let t = k as f64 * 1e-3;
            let o = tr.observe(t, &moving(t)).unwrap();
            if let Some(obs) = o[0] {
                frames += 1;
                assert!(
                    (t - obs.t_s - 0.02).abs() < 1e-9,
                    "latency at {t}: {}",
                    obs.t_s
                );
                // Truth at exposure time, exactly.
                assert!((obs.pose.p_world.x - obs.t_s * 1e-3).abs() < 1e-15);
            }
        }
        // Exposures at 0, 20, 40, 60, 80 ms become visible at 20..100 ms.
        assert_eq!(frames, 5);
    }

    #[test]
    fn bias_is_added() {
        let bias = Vec2::new(3e-6, -4e-6);
        let mut tr = SimTracker::new(TrackerConfig {
            position_sigma_m: 0.0,
            heading_sigma_rad: 0.0,
            bias_m: bias,
            latency_s: 0.0,
            dropout_probability: 0.0,
            ..TrackerConfig::default()
        })
        .unwrap();
        let o = tr.observe(0.0, &moving(0.0)).unwrap()[0].unwrap();
        assert_eq!(o.pose.p_world, bias);
    }
}
