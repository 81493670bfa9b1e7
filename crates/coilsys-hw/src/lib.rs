//! `coilsys-hw`: under construction (see the project's open issues).
//!
//! ```
//! let _ = coilsys_hw::CRATE_NAME;
//! ```

/// This crate's name, while its stage is being built.
pub const CRATE_NAME: &str = "coilsys-hw";
