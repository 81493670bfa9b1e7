//! Monte Carlo sweeps over seeds and scenario overrides (being built).
