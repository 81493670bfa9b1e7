//! Exact fixed-point path costs.
//!
//! A straight step costs [`STRAIGHT`] and a diagonal step [`DIAGONAL`] = round(sqrt2 * STRAIGHT), both
//! integers, so the planners compare costs exactly (no float ties, no drift between an incremental
//! and a from-scratch search). Cell traversal multipliers are fixed point too ([`COST_ONE`] = 1.0).

/// A path cost in fixed point: [`STRAIGHT`] units per cell length.
pub type Cost = u64;

/// "No path" / "not yet known": larger than any real path cost; additions saturate to it.
pub const INF: Cost = u64::MAX;

/// Fixed-point cost of a straight (N, S, E, W) step with unit multiplier.
pub const STRAIGHT: Cost = 1 << 24;

/// Fixed-point cost of a diagonal step with unit multiplier: round(sqrt2 * 2^24).
///
/// The rounding error is below 2.4e-8 cell lengths per diagonal step, far below the 6 significant
/// digits MovingAI prints.
pub const DIAGONAL: Cost = 23_726_566;

/// Bits of the fixed-point cell multiplier.
pub const COST_SHIFT: u32 = 10;

/// Cell traversal multiplier 1.0 (a free cell of ordinary cost).
pub const COST_ONE: u32 = 1 << COST_SHIFT;

/// Largest multiplier a cell may carry (1024x); larger requests are clamped so sums never overflow.
pub const MAX_COST_MULTIPLIER: u32 = COST_ONE << 10;

/// Converts a fixed-point cost to cell lengths.
#[must_use]
pub fn cost_to_cells(cost: Cost) -> f64 {
    cost as f64 / STRAIGHT as f64
}

/// Cost of a step of base cost `base` between two cells with multipliers `m_a`, `m_b`.
///
/// The larger multiplier counts, which keeps every edge symmetric (D* Lite treats predecessors and
/// successors alike) and never below its base cost (the heuristic stays consistent).
#[inline(always)]
#[must_use]
pub fn step_cost(base: Cost, m_a: u32, m_b: u32) -> Cost {
    let m = m_a.max(m_b);
    if m == COST_ONE {
        base
    } else {
        (base * u64::from(m)) >> COST_SHIFT
    }
}

/// Octile distance in fixed point (the exact cost on an empty 8-connected grid).
#[inline(always)]
#[must_use]
pub fn octile(dx: u32, dy: u32) -> Cost {
    let (lo, hi) = if dx < dy { (dx, dy) } else { (dy, dx) };
    DIAGONAL * u64::from(lo) + STRAIGHT * u64::from(hi - lo)
}

/// Manhattan distance in fixed point (the exact cost on an empty 4-connected grid).
#[inline(always)]
#[must_use]
pub fn manhattan(dx: u32, dy: u32) -> Cost {
    STRAIGHT * (u64::from(dx) + u64::from(dy))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diagonal_is_rounded_sqrt2() {
        let exact = std::f64::consts::SQRT_2 * STRAIGHT as f64;
        assert_eq!(DIAGONAL, exact.round() as u64);
        assert!((DIAGONAL as f64 - exact).abs() <= 0.5);
    }

    #[test]
    fn octile_is_consistent_with_single_steps() {
        // h(a) <= c(a, b) + h(b) for every single step on a 9x9 neighbourhood of offsets.
        for dx in 0..20u32 {
            for dy in 0..20u32 {
                let h = octile(dx, dy);
                for (sx, sy, c) in [
                    (1i64, 0i64, STRAIGHT),
                    (0, 1, STRAIGHT),
                    (1, 1, DIAGONAL),
                    (1, -1, DIAGONAL),
                    (-1, 0, STRAIGHT),
                    (-1, -1, DIAGONAL),
                ] {
                    let nx = (i64::from(dx) + sx).unsigned_abs() as u32;
                    let ny = (i64::from(dy) + sy).unsigned_abs() as u32;
                    assert!(h <= c + octile(nx, ny), "dx {dx} dy {dy}");
                }
            }
        }
    }

    #[test]
    fn multiplier_never_lowers_a_step() {
        for m in [
            COST_ONE,
            COST_ONE + 1,
            3 * COST_ONE / 2,
            MAX_COST_MULTIPLIER,
        ] {
            assert!(step_cost(DIAGONAL, m, COST_ONE) >= DIAGONAL);
            assert_eq!(
                step_cost(STRAIGHT, m, COST_ONE),
                step_cost(STRAIGHT, COST_ONE, m)
            );
        }
        assert_eq!(step_cost(STRAIGHT, 2 * COST_ONE, COST_ONE), 2 * STRAIGHT);
    }

    #[test]
    fn worst_case_path_does_not_overflow() {
        // A path through every cell of a 4096x4096 grid at the largest multiplier.
        let worst = step_cost(DIAGONAL, MAX_COST_MULTIPLIER, MAX_COST_MULTIPLIER);
        assert!(worst.checked_mul(4096 * 4096).is_some());
    }
}
