//! Scenario files: one documented RON format (`docs/scenario-format.md`).
//!
//! The file mirrors what people read: lengths in micrometres (`_um` fields), angles in degrees,
//! rates in hertz. [`Scenario::load`] parses and checks it; every error carries
//! `file:line:col`. Inside the program everything is SI (see the accessors).

mod domain;
mod object;
mod spec;
mod validate;

pub use domain::{MAX_MAPF_TIME_LIMIT_S, MAX_TICKS};
pub use object::{FormationSpec, ObjectShape, ObjectSpec, ObjectTolerance};
pub use spec::*;
pub use validate::{Diagnostic, Severity, obstacle_polygons, validate};

use std::path::Path;

use thiserror::Error;

/// Why a scenario could not be loaded.
#[derive(Debug, Error)]
pub enum ScenarioError {
    /// The file could not be read.
    #[error("{file}: cannot read: {source}")]
    Io {
        /// The file.
        file: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The RON text is malformed or does not match the format.
    #[error("{file}:{line}:{col}: {message}")]
    Syntax {
        /// The file.
        file: String,
        /// Line, from 1.
        line: usize,
        /// Column, from 1.
        col: usize,
        /// What is wrong, naming the field and the allowed values where RON knows them.
        message: String,
    },
    /// The scenario parses but cannot be run (start inside an obstacle, goal outside the workspace).
    #[error("{}", .diagnostics.iter().map(ToString::to_string).collect::<Vec<_>>().join("\n"))]
    Invalid {
        /// Every problem found (errors and warnings).
        diagnostics: Vec<Diagnostic>,
    },
}

impl Scenario {
    /// Parses scenario text; `file` names it in error messages.
    ///
    /// # Errors
    /// [`ScenarioError::Syntax`] with the position of the first problem.
    pub fn parse(text: &str, file: &str) -> Result<Self, ScenarioError> {
        ron::Options::default()
            .from_str::<Scenario>(text)
            .map_err(|e| ScenarioError::Syntax {
                file: file.to_owned(),
                line: e.span.start.line,
                col: e.span.start.col,
                message: e.code.to_string(),
            })
    }

    /// Reads, parses and validates a scenario file. Warnings are returned with the scenario.
    ///
    /// # Errors
    /// [`ScenarioError`] for unreadable, malformed or invalid files.
    pub fn load(path: &Path) -> Result<(Self, Vec<Diagnostic>), ScenarioError> {
        let file = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ScenarioError::Io {
            file: file.clone(),
            source,
        })?;
        Self::load_str(&text, &file)
    }

    /// As [`Scenario::load`] for text already in memory.
    ///
    /// # Errors
    /// [`ScenarioError`] for malformed or invalid text.
    pub fn load_str(text: &str, file: &str) -> Result<(Self, Vec<Diagnostic>), ScenarioError> {
        let scenario = Self::parse(text, file)?;
        let diagnostics = validate(&scenario, text, file);
        if diagnostics.iter().any(|d| d.severity == Severity::Error) {
            return Err(ScenarioError::Invalid { diagnostics });
        }
        Ok((scenario, diagnostics))
    }
}
