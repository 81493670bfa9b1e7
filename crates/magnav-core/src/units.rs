//! Physical constants and the few unit conversions people type.

/// Vacuum permeability mu0 in N/A^2 (CODATA 2022, the value the reference data use).
///
/// Not `4 pi 1e-7`: since the 2019 SI redefinition mu0 is measured; the two differ by 1.3e-10
/// relative, which the reference tests can see.
pub const MU0: f64 = 1.256_637_061_27e-6;

/// Standard gravity in m/s^2.
pub const G0: f64 = 9.806_65;

/// Micrometres to metres: `um(450.0) == 450e-6`.
#[must_use]
pub fn um(micrometres: f64) -> f64 {
    micrometres * 1e-6
}

/// Metres to micrometres, for output people read.
#[must_use]
pub fn to_um(metres: f64) -> f64 {
    metres * 1e6
}
