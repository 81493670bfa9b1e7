//! `coordinator`: under construction (see the project's open issues).
//!
//! ```
//! let _ = coordinator::CRATE_NAME;
//! ```

/// This crate's name, while it is being built.
pub const CRATE_NAME: &str = "coordinator";
