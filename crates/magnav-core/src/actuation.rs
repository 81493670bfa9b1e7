//! The linear map from coil currents to what a robot feels.

use serde::{Deserialize, Serialize};

use crate::geometry::Vec3;

/// What one row of an [`Actuation`] measures, in the world frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum RowKind {
    /// Force along world x, N per A.
    ForceX,
    /// Force along world y, N per A.
    ForceY,
    /// Force along world z, N per A.
    ForceZ,
    /// Field at the robot along world x, T per A.
    FieldX,
    /// Field at the robot along world y, T per A.
    FieldY,
    /// Field at the robot along world z, T per A.
    FieldZ,
    /// Torque about world x, N m per A.
    TorqueX,
    /// Torque about world y, N m per A.
    TorqueY,
    /// Torque about world z, N m per A.
    TorqueZ,
}

impl RowKind {
    /// The nine kinds in their canonical order (force, field, torque; x, y, z).
    pub const ALL: [RowKind; 9] = [
        RowKind::ForceX,
        RowKind::ForceY,
        RowKind::ForceZ,
        RowKind::FieldX,
        RowKind::FieldY,
        RowKind::FieldZ,
        RowKind::TorqueX,
        RowKind::TorqueY,
        RowKind::TorqueZ,
    ];
}

/// Force (and optionally field and torque) per ampere of each coil on one robot at one pose.
///
/// A dense row-major matrix: `rows()` rows labelled by [`RowKind`], one column per coil, in the
/// coil set's order. `apply(I)` is the force the currents `I` make, valid as long as the magnet's
/// moment does not depend on the currents (hard magnets; soft ones with a fixed field direction).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Actuation {
    kinds: Vec<RowKind>,
    n_coils: usize,
    data: Vec<f64>,
}

impl Actuation {
    /// An all-zero map with the given rows and `n_coils` columns.
    #[must_use]
    pub fn zeros(kinds: Vec<RowKind>, n_coils: usize) -> Self {
        let data = vec![0.0; kinds.len() * n_coils];
        Self {
            kinds,
            n_coils,
            data,
        }
    }

    /// Makes this the all-zero map with rows `kinds` and `n_coils` columns, keeping its
    /// allocation: a loop that maps a swarm's robots every tick reuses one buffer per robot
    /// instead of allocating and zeroing 9 x 1024 entries each time.
    pub fn reset(&mut self, kinds: &[RowKind], n_coils: usize) {
        self.kinds.clear();
        self.kinds.extend_from_slice(kinds);
        self.n_coils = n_coils;
        self.data.clear();
        self.data.resize(kinds.len() * n_coils, 0.0);
    }

    /// Number of coils (columns).
    #[must_use]
    pub fn n_coils(&self) -> usize {
        self.n_coils
    }

    /// Number of rows.
    #[must_use]
    pub fn rows(&self) -> usize {
        self.kinds.len()
    }

    /// The row labels.
    #[must_use]
    pub fn kinds(&self) -> &[RowKind] {
        &self.kinds
    }

    /// Index of the row of the given kind, if present.
    #[must_use]
    pub fn row_index(&self, kind: RowKind) -> Option<usize> {
        self.kinds.iter().position(|k| *k == kind)
    }

    /// Row `r` as a slice of `n_coils` entries.
    #[must_use]
    pub fn row(&self, r: usize) -> &[f64] {
        &self.data[r * self.n_coils..(r + 1) * self.n_coils]
    }

    /// Mutable row `r`.
    pub fn row_mut(&mut self, r: usize) -> &mut [f64] {
        &mut self.data[r * self.n_coils..(r + 1) * self.n_coils]
    }

    /// The row of the given kind, if present.
    #[must_use]
    pub fn row_of(&self, kind: RowKind) -> Option<&[f64]> {
        self.row_index(kind).map(|r| self.row(r))
    }

    /// Sets the entry of row `kind`, coil `coil`. Does nothing if the row is absent.
    pub fn set(&mut self, kind: RowKind, coil: usize, value: f64) {
        if let Some(r) = self.row_index(kind) {
            self.data[r * self.n_coils + coil] = value;
        }
    }

    /// Row-major storage, `rows() * n_coils()` entries.
    #[must_use]
    pub fn as_slice(&self) -> &[f64] {
        &self.data
    }

    /// `A I`: every row applied to the currents (one value per row).
    ///
    /// Uses the first `min(n_coils, currents.len())` coils.
    #[must_use]
    pub fn apply(&self, currents_a: &[f64]) -> Vec<f64> {
        (0..self.rows())
            .map(|r| self.row(r).iter().zip(currents_a).map(|(a, i)| a * i).sum())
            .collect()
    }

    /// The force per ampere of coil `coil` (zero components for absent force rows).
    #[must_use]
    pub fn force_per_ampere(&self, coil: usize) -> Vec3 {
        let get = |k| self.row_of(k).map_or(0.0, |row| row[coil]);
        Vec3::new(
            get(RowKind::ForceX),
            get(RowKind::ForceY),
            get(RowKind::ForceZ),
        )
    }

    /// The total force of the currents (zero components for absent force rows), N.
    #[must_use]
    pub fn force(&self, currents_a: &[f64]) -> Vec3 {
        let get = |k| {
            self.row_of(k).map_or(0.0, |row| {
                row.iter().zip(currents_a).map(|(a, i)| a * i).sum()
            })
        };
        Vec3::new(
            get(RowKind::ForceX),
            get(RowKind::ForceY),
            get(RowKind::ForceZ),
        )
    }

    /// True when every entry is finite.
    #[must_use]
    pub fn is_finite(&self) -> bool {
        all_finite(&self.data)
    }

    /// True when every entry of row `r` is finite.
    ///
    /// # Panics
    /// When `r >= rows()`.
    #[must_use]
    pub fn row_is_finite(&self, r: usize) -> bool {
        all_finite(self.row(r))
    }
}

/// True when every value is finite. `v * 0.0` is zero for a finite `v` and NaN else, and a sum
/// of them is NaN exactly when one is: eight independent sums run without a branch, in SIMD
/// lanes (the short-circuiting `all` checks a swarm's actuations a value at a time, a tenth of
/// its allocation).
fn all_finite(values: &[f64]) -> bool {
    let mut lanes = [0.0f64; 8];
    let chunks = values.chunks_exact(8);
    let tail = chunks.remainder();
    for chunk in chunks {
        for (lane, v) in lanes.iter_mut().zip(chunk) {
            *lane += v * 0.0;
        }
    }
    let rest: f64 = tail.iter().map(|v| v * 0.0).sum();
    (lanes.iter().sum::<f64>() + rest) == 0.0
}
