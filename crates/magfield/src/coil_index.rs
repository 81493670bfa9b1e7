//! A uniform grid over the coil centres' (x, y), so that the coils within a distance of a robot
//! are found in time proportional to their number, not to the size of the set.
//!
//! Microcoil arrays are regular grids in a plane: with cells as large as the pitch each cell
//! holds one coil. Any other set works too (centres at several heights or axes are bucketed by
//! their x, y and checked by their 3D distance); a handful of large coils simply lands in one
//! or a few cells.

use magnav_core::Vec3;

use crate::coil_set::Coil;
use crate::multipole::FarParams;

/// At most this many cells per coil (plus a few), however uneven the centres.
const MAX_CELLS_PER_COIL: usize = 4;

/// The bucket grid of one coil set and the set's worst-case far-field parameters.
#[derive(Debug, Clone)]
pub(crate) struct CoilIndex {
    x0: f64,
    y0: f64,
    inv_cell: f64,
    nx: usize,
    ny: usize,
    /// Coils of cell `c` are `items[starts[c]..starts[c + 1]]` (cell `c = iy * nx + ix`).
    starts: Vec<u32>,
    items: Vec<u32>,
    centers: Vec<Vec3>,
    /// Moment per ampere of each coil (A m^2 / A), for the point model of far coils.
    moments: Vec<Vec3>,
    /// Componentwise largest s2, s4 and R_max over the coils: every coil's far-field bounds are
    /// at most these parameters' (the bounds grow with each).
    worst: FarParams,
    /// The plane z = z0 every centre lies in, where also every coil's axis is the world's z.
    plane_z: Option<f64>,
}

impl CoilIndex {
    pub(crate) fn build(coils: &[Coil]) -> Self {
        let centers: Vec<Vec3> = coils.iter().map(Coil::center_world).collect();
        let moments: Vec<Vec3> = coils.iter().map(Coil::moment_per_ampere).collect();
        let worst = coils
            .iter()
            .map(|c| FarParams::of(c.axial().2))
            .fold(FarParams::default(), FarParams::max);
        let finite = || centers.iter().filter(|c| c.is_finite());
        let (mut lo, mut hi) = (Vec3::splat(f64::INFINITY), Vec3::splat(f64::NEG_INFINITY));
        for c in finite() {
            lo = lo.min(*c);
            hi = hi.max(*c);
        }
        if !lo.is_finite() {
            lo = Vec3::ZERO;
            hi = Vec3::ZERO;
        }
        // Exact comparisons: a coil a rounding off the plane or the axis is not in it, and the
        // plane's sharper bounds are not claimed for it.
        let plane_z = coils.first().map(|c| c.center_world().z).filter(|z0| {
            z0.is_finite()
                && coils.iter().all(|c| {
                    let axis = c.axial().0.axis_world();
                    c.center_world().z == *z0 && axis.x == 0.0 && axis.y == 0.0
                })
        });
        let n = centers.len().max(1);
        let (w, h) = (hi.x - lo.x, hi.y - lo.y);
        // About one coil per cell for a filled rectangle; a line of coils gets cells along it.
        let mut cell = if w * h > 0.0 {
            (w * h / n as f64).sqrt()
        } else if w.max(h) > 0.0 {
            w.max(h) / n as f64
        } else {
            1.0
        };
        let cells_along = |extent: f64, cell: f64| (extent / cell).floor() as usize + 1;
        while cells_along(w, cell) * cells_along(h, cell) > MAX_CELLS_PER_COIL * n + 16 {
            cell *= 2.0;
        }
        let (nx, ny) = (cells_along(w, cell), cells_along(h, cell));
        let mut index = Self {
            x0: lo.x,
            y0: lo.y,
            inv_cell: 1.0 / cell,
            nx,
            ny,
            starts: vec![0; nx * ny + 1],
            items: Vec::with_capacity(centers.len()),
            centers,
            moments,
            worst,
            plane_z,
        };
        let cell_of: Vec<usize> = index.centers.iter().map(|c| index.cell_of(*c)).collect();
        for &c in &cell_of {
            index.starts[c + 1] += 1;
        }
        for c in 0..nx * ny {
            index.starts[c + 1] += index.starts[c];
        }
        let mut fill = index.starts.clone();
        index.items = vec![0; cell_of.len()];
        for (i, &c) in cell_of.iter().enumerate() {
            index.items[fill[c] as usize] = i as u32;
            fill[c] += 1;
        }
        index
    }

    /// The cell a centre falls in (non-finite centres go to cell 0: they are never within a
    /// finite distance, and the distance check rejects them).
    fn cell_of(&self, c: Vec3) -> usize {
        let ix = self.clamp_x((c.x - self.x0) * self.inv_cell);
        let iy = self.clamp_y((c.y - self.y0) * self.inv_cell);
        iy * self.nx + ix
    }

    fn clamp_x(&self, t: f64) -> usize {
        // `as usize` saturates (NaN -> 0), so any t lands in [0, nx - 1].
        (t.floor().max(0.0) as usize).min(self.nx - 1)
    }

    fn clamp_y(&self, t: f64) -> usize {
        (t.floor().max(0.0) as usize).min(self.ny - 1)
    }

    /// Centre of coil `i`.
    pub(crate) fn center(&self, i: usize) -> Vec3 {
        self.centers[i]
    }

    /// Moment per ampere of coil `i`.
    pub(crate) fn moment(&self, i: usize) -> Vec3 {
        self.moments[i]
    }

    pub(crate) fn worst(&self) -> FarParams {
        self.worst
    }

    /// The plane z = z0 of a planar array: every centre at z0, every axis along the world's z
    /// (`None` for any other set).
    pub(crate) fn plane_z(&self) -> Option<f64> {
        self.plane_z
    }

    /// Appends to `out` every coil whose centre is closer than `radius` to `p` (3D distance),
    /// with that distance: [`CoilIndex::around`], collected.
    pub(crate) fn within(&self, p: Vec3, radius: f64, out: &mut Vec<(usize, f64)>) {
        // One allocation for every candidate: lists of a swarm's hundreds of coils grown by
        // pushes reallocated about ten times a call (5 % of the 100-robot run's samples, much
        // of it in the allocator's lock between the two worker threads). The cutoff's long
        // lists now walk `around` instead.
        let (rows, ix0, ix1) = self.touched(p, radius);
        out.reserve(rows.map(|iy| self.row_items(iy, ix0, ix1).len()).sum());
        out.extend(self.around(p, radius));
    }

    /// Every coil whose centre is closer than `radius` to `p` (3D distance), with that
    /// distance, row by row of the grid. Visits only the cells the disc of `radius` about `p`
    /// touches, and allocates nothing.
    pub(crate) fn around(&self, p: Vec3, radius: f64) -> impl Iterator<Item = (usize, f64)> + '_ {
        let (rows, ix0, ix1) = self.touched(p, radius);
        let r2 = radius * radius;
        rows.flat_map(move |iy| self.row_items(iy, ix0, ix1))
            .filter_map(move |&i| {
                let d2 = (self.centers[i as usize] - p).length_squared();
                (d2 < r2).then(|| (i as usize, d2.sqrt()))
            })
    }

    /// The rows of cells the disc of `radius` about `p` touches (none for a disc wholly off
    /// the grid, a NaN or a radius not above zero), and the first and last column.
    fn touched(&self, p: Vec3, radius: f64) -> (std::ops::Range<usize>, usize, usize) {
        let (tx_lo, tx_hi) = ((p.x - radius - self.x0), (p.x + radius - self.x0));
        let (ty_lo, ty_hi) = ((p.y - radius - self.y0), (p.y + radius - self.y0));
        // Discs wholly off the grid touch no cell (clamping would pick the edge cells).
        let (gw, gh) = (
            self.nx as f64 / self.inv_cell,
            self.ny as f64 / self.inv_cell,
        );
        if radius.is_nan()
            || radius <= 0.0
            || tx_hi < 0.0
            || ty_hi < 0.0
            || tx_lo > gw
            || ty_lo > gh
        {
            return (0..0, 0, 0);
        }
        (
            self.clamp_y(ty_lo * self.inv_cell)..self.clamp_y(ty_hi * self.inv_cell) + 1,
            self.clamp_x(tx_lo * self.inv_cell),
            self.clamp_x(tx_hi * self.inv_cell),
        )
    }

    /// The coils of row `iy`'s cells `ix0..=ix1`: contiguous in `items`.
    fn row_items(&self, iy: usize, ix0: usize, ix1: usize) -> &[u32] {
        let row = iy * self.nx;
        &self.items[self.starts[row + ix0] as usize..self.starts[row + ix1 + 1] as usize]
    }

    /// The coil whose centre is closest to `p`, and its distance (`None` for an empty set or a
    /// non-finite `p`).
    pub(crate) fn nearest(&self, p: Vec3) -> Option<(usize, f64)> {
        if self.centers.is_empty() || !p.is_finite() {
            return None;
        }
        // Any coil within the radius is found, so the closest found is the closest overall.
        let mut radius = 1.0 / self.inv_cell;
        let mut found = Vec::new();
        for _ in 0..2100 {
            self.within(p, radius, &mut found);
            if let Some(best) = found.iter().copied().min_by(|a, b| a.1.total_cmp(&b.1)) {
                return Some(best);
            }
            radius *= 2.0;
            if !radius.is_finite() {
                break;
            }
        }
        // Only non-finite centres remain: no coil is at a finite distance.
        None
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use crate::coil_set::CoilSet;
    use crate::spiral::PlanarSpiral;

    fn brute(set: &CoilSet, p: Vec3, radius: f64) -> Vec<usize> {
        let mut v: Vec<usize> = (0..set.len())
            .filter(|&i| (set.coils()[i].center_world() - p).length() < radius)
            .collect();
        v.sort_unstable();
        v
    }

    #[test]
    fn within_finds_exactly_the_coils_a_scan_finds() {
        let radii = [150e-6, 100e-6];
        let mut set =
            CoilSet::spiral_array(7, 5, 500e-6, Vec3::new(1e-3, -2e-3, 0.0), &radii).unwrap();
        // An off-plane coil and one far away: the index is not only for flat grids.
        set.push(
            PlanarSpiral::from_radii(Vec3::new(0.2e-3, 0.1e-3, 2e-3), Vec3::X, &radii).unwrap(),
        );
        set.push(PlanarSpiral::from_radii(Vec3::new(40e-3, 0.0, 0.0), Vec3::Z, &radii).unwrap());
        let index = CoilIndex::build(set.coils());
        let mut unit = crate::test_rng::uniform(0x2545_f491_4f6c_dd1du64);
        for _ in 0..500 {
            let p = Vec3::new(
                -4e-3 + 50e-3 * unit() * unit(),
                -6e-3 + 8e-3 * unit(),
                3e-3 * unit(),
            );
            let radius = 6e-3 * unit() * unit();
            let mut got = Vec::new();
            index.within(p, radius, &mut got);
            let mut got: Vec<usize> = got.into_iter().map(|(i, _)| i).collect();
            got.sort_unstable();
            assert_eq!(got, brute(&set, p, radius), "{p:?} {radius}");
            let (i, d) = index.nearest(p).unwrap();
            let best = (0..set.len())
                .map(|k| (set.coils()[k].center_world() - p).length())
                .fold(f64::INFINITY, f64::min);
            assert_eq!(d, best);
            assert_eq!((set.coils()[i].center_world() - p).length(), best);
        }
    }

    /// `around` walks the coils `within` collects, in the same order (the cutoff's columns are
    /// summed in it), and nothing for a radius that is NaN or not above zero, a NaN centre or
    /// a disc off the grid.
    #[test]
    fn around_walks_what_within_collects_and_nothing_for_bad_discs() {
        let radii = [150e-6, 100e-6];
        let set = CoilSet::spiral_array(8, 8, 500e-6, Vec3::ZERO, &radii).unwrap();
        let index = CoilIndex::build(set.coils());
        let mut unit = crate::test_rng::uniform(0x9e37_79b9_7f4a_7c15u64);
        for _ in 0..200 {
            let p = Vec3::new(-3e-3 + 6e-3 * unit(), -3e-3 + 6e-3 * unit(), 1e-3 * unit());
            let radius = 3e-3 * unit();
            let mut collected = Vec::new();
            index.within(p, radius, &mut collected);
            let walked: Vec<(usize, f64)> = index.around(p, radius).collect();
            assert_eq!(walked, collected, "{p:?} {radius}");
            let mut found: Vec<usize> = walked.iter().map(|(i, _)| *i).collect();
            found.sort_unstable();
            assert_eq!(found, brute(&set, p, radius), "{p:?} {radius}");
        }
        let inside = Vec3::new(0.1e-3, -0.2e-3, 0.0);
        assert!(index.around(inside, 1e-3).count() > 0);
        for (p, radius) in [
            (inside, f64::NAN),
            (inside, 0.0),
            (inside, -1e-3),
            (Vec3::new(f64::NAN, 0.0, 0.0), 1e-3),
            (Vec3::new(20e-3, 0.0, 0.0), 1e-3),
            (Vec3::new(0.0, -20e-3, 0.0), 1e-3),
        ] {
            assert_eq!(index.around(p, radius).count(), 0, "{p:?} {radius}");
            let mut collected = Vec::new();
            index.within(p, radius, &mut collected);
            assert!(collected.is_empty(), "{p:?} {radius}");
        }
    }

    /// The plane's sharper bounds are claimed for a flat array facing +z or -z only: one coil
    /// tilted, or one a micrometre off the plane, and the set has no plane.
    #[test]
    fn only_a_flat_array_facing_z_has_a_coil_plane() {
        let radii = [150e-6, 100e-6];
        let flat = |z: f64| CoilSet::spiral_array(4, 3, 500e-6, Vec3::new(0.0, 0.0, z), &radii);
        assert_eq!(
            CoilIndex::build(flat(-1e-4).unwrap().coils()).plane_z(),
            Some(-1e-4)
        );
        let mut facing_down = flat(0.0).unwrap();
        facing_down
            .push(PlanarSpiral::from_radii(Vec3::new(5e-3, 0.0, 0.0), -Vec3::Z, &radii).unwrap());
        assert_eq!(CoilIndex::build(facing_down.coils()).plane_z(), Some(0.0));
        let mut tilted = flat(0.0).unwrap();
        let axis = Vec3::new(1e-9, 0.0, 1.0);
        tilted.push(PlanarSpiral::from_radii(Vec3::new(5e-3, 0.0, 0.0), axis, &radii).unwrap());
        assert_eq!(CoilIndex::build(tilted.coils()).plane_z(), None);
        let mut lifted = flat(0.0).unwrap();
        lifted.push(PlanarSpiral::from_radii(Vec3::new(5e-3, 0.0, 1e-6), Vec3::Z, &radii).unwrap());
        assert_eq!(CoilIndex::build(lifted.coils()).plane_z(), None);
        assert_eq!(CoilIndex::build(&[]).plane_z(), None);
    }

    #[test]
    fn a_regular_array_has_one_coil_per_cell() {
        let set = CoilSet::spiral_array(32, 32, 500e-6, Vec3::ZERO, &[150e-6]).unwrap();
        let index = CoilIndex::build(set.coils());
        let most = index.starts.windows(2).map(|w| w[1] - w[0]).max().unwrap();
        assert!(most <= 2, "{most}");
        assert!(index.nx * index.ny <= 4 * 1024 + 16);
    }
}
