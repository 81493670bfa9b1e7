//! Many independently driven coils, each with its own pose: the [`FieldModel`] of a coil system.

use std::sync::{Arc, OnceLock};

use magnav_core::{FieldError, FieldModel, FieldSample, Vec3};
use serde::{Deserialize, Serialize};

use crate::actuation::ZERO_SAMPLE;
use crate::axisymmetric::Filament;
use crate::circular_loop::{CircularLoop, on_wire};
use crate::coil_index::CoilIndex;
use crate::column_table::{ColumnTable, ColumnTableReport};
use crate::field_table::{FieldTable, TableDomain, TableReport};
use crate::frame::CoilFrame;
use crate::magnet::Magnet;
use crate::multipole::Multipole;
use crate::spiral::PlanarSpiral;

/// One independently driven coil.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Coil {
    /// A circular loop of N co-located turns.
    Loop(CircularLoop),
    /// A planar spiral of concentric one-turn filaments.
    Spiral(PlanarSpiral),
}

impl Coil {
    /// B and gradient per ampere at `p_world`; an on-wire error names coil `index`.
    pub(crate) fn field_indexed(
        &self,
        p_world: Vec3,
        index: usize,
    ) -> Result<FieldSample, FieldError> {
        match self {
            Coil::Loop(l) => l.field_per_ampere(p_world).map_err(|e| match e {
                FieldError::OnWire { .. } => on_wire(index, p_world),
                other => other,
            }),
            Coil::Spiral(s) => s.field_per_ampere_indexed(p_world, index),
        }
    }

    /// B and gradient per ampere at `p_world`.
    ///
    /// # Errors
    /// As [`CircularLoop::field_per_ampere`].
    pub fn field_per_ampere(&self, p_world: Vec3) -> Result<FieldSample, FieldError> {
        self.field_indexed(p_world, 0)
    }

    /// The shared frame, the filaments and the multipole data of either kind of coil.
    pub(crate) fn axial(&self) -> (&CoilFrame, &[Filament], &Multipole) {
        match self {
            Coil::Loop(l) => (l.frame(), l.filaments(), l.multipole()),
            Coil::Spiral(s) => (s.frame(), s.filaments(), s.multipole()),
        }
    }

    /// Centre, world frame, m.
    #[must_use]
    pub fn center_world(&self) -> Vec3 {
        match self {
            Coil::Loop(l) => l.frame().center_world(),
            Coil::Spiral(s) => s.frame().center_world(),
        }
    }

    /// Magnetic moment per ampere (its far field is that dipole's), A m^2 / A.
    #[must_use]
    pub fn moment_per_ampere(&self) -> Vec3 {
        match self {
            Coil::Loop(l) => l.moment_per_ampere(),
            Coil::Spiral(s) => s.moment_per_ampere(),
        }
    }
}

impl From<CircularLoop> for Coil {
    fn from(l: CircularLoop) -> Self {
        Coil::Loop(l)
    }
}

impl From<PlanarSpiral> for Coil {
    fn from(s: PlanarSpiral) -> Self {
        Coil::Spiral(s)
    }
}

/// An ordered set of coils; coil `i` is column `i` of every actuation map.
///
/// Optionally carries field tables ([`CoilSet::with_field_tables`]), and a spatial index of the
/// coil centres built on first use by [`crate::actuation`] and [`crate::wrench`] (to find the
/// coils near a magnet without visiting the others): derived data, not serialised and ignored
/// by `==`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CoilSet {
    coils: Vec<Coil>,
    #[serde(skip)]
    tables: FieldTables,
    #[serde(skip)]
    column_tables: ColumnTables,
    #[serde(skip)]
    index: IndexCache,
}

/// The lazily built [`CoilIndex`] (reset whenever the coils change).
#[derive(Debug, Clone, Default)]
struct IndexCache(OnceLock<CoilIndex>);

impl PartialEq for IndexCache {
    /// An index is a cache of the coils' positions: two sets of equal coils are equal.
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// One table per distinct coil geometry and, per coil, which one it uses.
#[derive(Debug, Clone, Default)]
pub(crate) struct FieldTables {
    tables: Vec<Arc<FieldTable>>,
    per_coil: Vec<Option<usize>>,
}

impl PartialEq for FieldTables {
    /// Tables are a cache of the coils' own fields: two sets of equal coils are equal.
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

/// Column tables ([`CoilSet::build_column_tables`]) and, per coil, the ones it may use.
#[derive(Debug, Clone, Default)]
pub(crate) struct ColumnTables {
    tables: Vec<Arc<ColumnTable>>,
    per_coil: Vec<Vec<usize>>,
}

impl PartialEq for ColumnTables {
    /// Column tables are a cache of the coils' columns: two sets of equal coils are equal.
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl CoilSet {
    /// A set of the given coils, in that order.
    #[must_use]
    pub fn new(coils: Vec<Coil>) -> Self {
        Self {
            coils,
            tables: FieldTables::default(),
            column_tables: ColumnTables::default(),
            index: IndexCache::default(),
        }
    }

    /// A set of coil `i` alone, with its field table (no column tables).
    pub(crate) fn single(&self, i: usize) -> Self {
        let mut set = Self::new(vec![self.coils[i].clone()]);
        if let Some(id) = self.tables.per_coil.get(i).copied().flatten() {
            set.tables = FieldTables {
                tables: vec![Arc::clone(&self.tables.tables[id])],
                per_coil: vec![Some(0)],
            };
        }
        set
    }

    /// This set with column tables ([`CoilSet::build_column_tables`]) for `magnet`.
    ///
    /// # Errors
    /// As [`CoilSet::build_column_tables`].
    pub fn with_column_tables(
        mut self,
        magnet: &Magnet,
        z_centroid_world_m: f64,
        rho_max_m: f64,
    ) -> Result<Self, FieldError> {
        self.build_column_tables(magnet, z_centroid_world_m, rho_max_m)?;
        Ok(self)
    }

    /// Tabulates, for each distinct +z-facing coil geometry (identical turns at the same
    /// height), the actuation column of `magnet` with its centroid at world height
    /// `z_centroid_world_m`, heading free, out to `rho_max_m` from the coil's axis
    /// (`crate::column_table`; docs/physics.md, "Column tables"). Tables for other magnets are
    /// kept, so every robot type of a scenario can have its own.
    ///
    /// [`crate::actuation`] and [`crate::wrench`] then take a coil's column from its table
    /// wherever the table serves the magnet (same body, magnetisation, height) and its measured
    /// error bound fits the call's allowance, and integrate it as before elsewhere; their
    /// guarantee is unchanged. Build field tables first ([`CoilSet::with_field_tables`]): the
    /// tables are sampled from the face integrals, which they make cheap. Returns one report
    /// per new table.
    ///
    /// # Errors
    /// [`FieldError::InvalidGeometry`] for a non-positive reach or one that needs too many
    /// cells; [`FieldError::NonFinite`] for a non-finite height; the face integrals' errors.
    pub fn build_column_tables(
        &mut self,
        magnet: &Magnet,
        z_centroid_world_m: f64,
        rho_max_m: f64,
    ) -> Result<Vec<ColumnTableReport>, FieldError> {
        if !z_centroid_world_m.is_finite() {
            return Err(FieldError::NonFinite {
                what: "column table height".into(),
            });
        }
        let m_body = magnet.actuation_magnetization_world(&crate::MagnetPose::default());
        self.column_tables
            .per_coil
            .resize(self.coils.len(), Vec::new());
        let mut built: Vec<(usize, usize)> = Vec::new();
        let mut reports: Vec<ColumnTableReport> = Vec::new();
        for i in 0..self.coils.len() {
            let (frame, filaments, _) = self.coils[i].axial();
            if frame.axis_world() != Vec3::Z {
                continue;
            }
            let height = z_centroid_world_m - frame.center_world().z;
            let serving = |t: &ColumnTable| {
                t.serves(magnet.body(), m_body, height).is_some() && t.rho_max_m() >= rho_max_m
            };
            if self.column_tables.per_coil[i]
                .iter()
                .any(|&id| serving(&self.column_tables.tables[id]))
            {
                continue;
            }
            let twin = built.iter().find(|&&(k, id)| {
                let (f, other, _) = self.coils[k].axial();
                other == filaments
                    && f.center_world().z == frame.center_world().z
                    && serving(&self.column_tables.tables[id])
            });
            let id = match twin {
                Some(&(_, id)) => id,
                None => {
                    let table = ColumnTable::build(self, i, magnet, height, rho_max_m)?;
                    reports.push(table.report());
                    self.column_tables.tables.push(Arc::new(table));
                    let id = self.column_tables.tables.len() - 1;
                    built.push((i, id));
                    id
                }
            };
            if let Some(k) = built.iter().position(|&(_, b)| b == id) {
                reports[k].coils += 1;
            }
            self.column_tables.per_coil[i].push(id);
        }
        Ok(reports)
    }

    /// Reports of the column tables (empty without), with the number of coils using each.
    #[must_use]
    pub fn column_table_reports(&self) -> Vec<ColumnTableReport> {
        let mut reports: Vec<ColumnTableReport> = self
            .column_tables
            .tables
            .iter()
            .map(|t| ColumnTableReport {
                coils: 0,
                ..t.report()
            })
            .collect();
        for id in self.column_tables.per_coil.iter().flatten() {
            reports[*id].coils += 1;
        }
        reports
    }

    /// Drops the column tables (every column integrated again).
    pub fn clear_column_tables(&mut self) {
        self.column_tables = ColumnTables::default();
    }

    /// The column tables coil `i` may use, with their ids in the set (shared tables share an
    /// id).
    pub(crate) fn column_table_ids(
        &self,
        i: usize,
    ) -> impl Iterator<Item = (usize, &Arc<ColumnTable>)> {
        self.column_tables
            .per_coil
            .get(i)
            .into_iter()
            .flatten()
            .map(|&id| (id, &self.column_tables.tables[id]))
    }

    /// Whether any coil has a column table.
    pub(crate) fn has_column_tables(&self) -> bool {
        !self.column_tables.tables.is_empty()
    }

    /// An `nx` x `ny` array of identical +z-facing spirals with filament radii `radii_m`, centred
    /// on `center_world`, `pitch_m` apart. Coil index = `iy * nx + ix`, ix along +x, iy along +y.
    ///
    /// # Errors
    /// As [`PlanarSpiral::from_radii`]; [`FieldError::InvalidGeometry`] for a pitch <= 0.
    pub fn spiral_array(
        nx: usize,
        ny: usize,
        pitch_m: f64,
        center_world: Vec3,
        radii_m: &[f64],
    ) -> Result<Self, FieldError> {
        if !pitch_m.is_finite() || pitch_m <= 0.0 {
            return Err(FieldError::InvalidGeometry {
                what: format!("array pitch {pitch_m} m"),
            });
        }
        let mut coils = Vec::with_capacity(nx * ny);
        for iy in 0..ny {
            for ix in 0..nx {
                let offset = Vec3::new(
                    (ix as f64 - 0.5 * (nx as f64 - 1.0)) * pitch_m,
                    (iy as f64 - 0.5 * (ny as f64 - 1.0)) * pitch_m,
                    0.0,
                );
                let s = PlanarSpiral::from_radii(center_world + offset, Vec3::Z, radii_m)?;
                coils.push(Coil::Spiral(s));
            }
        }
        Ok(Self::new(coils))
    }

    /// This set with a field table ([`CoilSet::build_field_tables`]) for each distinct coil
    /// geometry over `domain`.
    ///
    /// # Errors
    /// As [`CoilSet::build_field_tables`].
    pub fn with_field_tables(mut self, domain: &TableDomain) -> Result<Self, FieldError> {
        self.build_field_tables(domain)?;
        Ok(self)
    }

    /// Tabulates the field of each distinct coil geometry (identical turns, any pose) over
    /// `domain` (each coil's own frame), replacing earlier tables; coils appended later have none.
    ///
    /// [`crate::actuation`] and [`crate::wrench`] then evaluate a coil's field on the magnet's
    /// faces from its table wherever the table's measured error bound fits the tolerance, and
    /// exactly elsewhere (outside the domain, near a turn, or when the tolerance is too tight);
    /// their guarantee is unchanged. Returns one report per table.
    ///
    /// # Errors
    /// [`FieldError::InvalidGeometry`] / [`FieldError::NonFinite`] for a bad domain or one that
    /// would need too many cells (reaching down to the turns).
    pub fn build_field_tables(
        &mut self,
        domain: &TableDomain,
    ) -> Result<Vec<TableReport>, FieldError> {
        domain.check()?;
        let mut tables: Vec<Arc<FieldTable>> = Vec::new();
        let mut per_coil = Vec::with_capacity(self.coils.len());
        let mut reports: Vec<TableReport> = Vec::new();
        for coil in &self.coils {
            let (_, filaments, _) = coil.axial();
            let id = match tables.iter().position(|t| t.filaments() == filaments) {
                Some(id) => id,
                None => {
                    tables.push(Arc::new(FieldTable::build(filaments, domain)?));
                    reports.push(TableReport {
                        coils: 0,
                        ..tables[tables.len() - 1].report()
                    });
                    tables.len() - 1
                }
            };
            reports[id].coils += 1;
            per_coil.push(Some(id));
        }
        self.tables = FieldTables { tables, per_coil };
        Ok(reports)
    }

    /// Reports of the current field tables (empty without tables).
    #[must_use]
    pub fn field_table_reports(&self) -> Vec<TableReport> {
        let mut reports: Vec<TableReport> = self.tables.tables.iter().map(|t| t.report()).collect();
        for id in self.tables.per_coil.iter().flatten() {
            reports[*id].coils += 1;
        }
        reports
    }

    /// Drops the field tables (every coil evaluated exactly again).
    pub fn clear_field_tables(&mut self) {
        self.tables = FieldTables::default();
    }

    /// The table of coil `i` and its id, if any.
    pub(crate) fn table(&self, i: usize) -> Option<(usize, &FieldTable)> {
        let id = (*self.tables.per_coil.get(i)?)?;
        Some((id, &self.tables.tables[id]))
    }

    /// Appends a coil (it becomes the last column).
    pub fn push(&mut self, coil: impl Into<Coil>) {
        self.coils.push(coil.into());
        self.column_tables
            .per_coil
            .resize(self.coils.len(), Vec::new());
        self.index = IndexCache::default();
    }

    /// The spatial index of the coil centres, built on first use.
    pub(crate) fn index(&self) -> &CoilIndex {
        self.index.0.get_or_init(|| CoilIndex::build(&self.coils))
    }

    /// The coils, in column order.
    #[must_use]
    pub fn coils(&self) -> &[Coil] {
        &self.coils
    }

    /// Number of coils.
    #[must_use]
    pub fn len(&self) -> usize {
        self.coils.len()
    }

    /// True when there are no coils.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.coils.is_empty()
    }
}

impl FromIterator<Coil> for CoilSet {
    fn from_iter<T: IntoIterator<Item = Coil>>(iter: T) -> Self {
        Self::new(iter.into_iter().collect())
    }
}

impl FieldModel for CoilSet {
    fn n_coils(&self) -> usize {
        self.coils.len()
    }

    fn unit_fields(&self, p_world: Vec3, out: &mut Vec<FieldSample>) -> Result<(), FieldError> {
        out.clear();
        out.reserve(self.coils.len());
        for (i, c) in self.coils.iter().enumerate() {
            out.push(c.field_indexed(p_world, i)?);
        }
        Ok(())
    }

    fn field(&self, p_world: Vec3, currents_a: &[f64]) -> Result<FieldSample, FieldError> {
        // Summed directly (no buffer) and from an explicit zero; see `ZERO_SAMPLE`.
        let mut acc = ZERO_SAMPLE;
        for (i, (c, current)) in self.coils.iter().zip(currents_a).enumerate() {
            acc = acc.add(&c.field_indexed(p_world, i)?.scaled(*current));
        }
        Ok(acc)
    }
}
