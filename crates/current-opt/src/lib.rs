//! `current-opt`: under construction (see the project's open issues).
//!
//! ```
//! let _ = current_opt::CRATE_NAME;
//! ```

/// This crate's name, while its stage is being built.
pub const CRATE_NAME: &str = "current-opt";
