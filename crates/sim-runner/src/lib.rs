//! The magnav closed loop and its command-line tools, as a library the `sim-runner` binary and
//! the end-to-end tests share.
//!
//! It holds the scenario format and its checks ([`scenario`]), the closed loop ([`sim`]: planning,
//! control, one joint allocation, the guarded driver, the world's error-controlled substeps),
//! the formation push ([`push`]), seed sweeps ([`sweep`]), the run's files and figures
//! ([`outputs`], [`plot`]), the field tool (`sim-runner field`) and the reproduction of the seed
//! paper's Table 2 (`sim-runner table2`), shown here:
//!
//! ```
//! let case = sim_runner::table2::four_coil_case();
//! let result = sim_runner::table2::evaluate(&case).expect("built-in geometry");
//! // The paper's currents (0.8, 0, -0.8, 0) A push the nickel robot along +x with about 1 uN.
//! let fx = result.force_from_paper_currents_n[0];
//! assert!((fx - 9.819307499e-7).abs() < 1e-6 * 9.819307499e-7);
//! ```

pub mod build;
pub mod coil_book;
pub mod field_tool;
pub mod geometry;
pub mod hardware;
pub mod joint;
pub mod numfmt;
pub mod outputs;
pub mod plot;
pub mod push;
pub mod scenario;
pub mod sim;
pub mod sweep;
pub mod table2;
pub mod thinning;
pub mod world_step;
