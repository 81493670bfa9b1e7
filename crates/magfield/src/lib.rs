//! `magfield`: under construction (see the project's open issues).
//!
//! ```
//! let _ = magfield::CRATE_NAME;
//! ```

/// This crate's name, while its stage is being built.
pub const CRATE_NAME: &str = "magfield";
