//! The occupancy grid of Section 5.3-5.4: quantization (5.2), cell centres
//! (5.8) and the inflated cell side `Psi` (5.4.1).

/// A cell index `(a, b)` of the grid `G`.
pub type Cell = (u16, u16);

/// Square cells of width `c` over `[-half, half]^2`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    half: f64,
    cell: f64,
    cells: u16,
}

impl Grid {
    /// The grid over `[-half, half]^2` with cells of width `cell`; `2 half`
    /// must be a whole number of cells (`2 x_bar = a_max c`).
    pub fn new(half: f64, cell: f64) -> Result<Self, String> {
        let n = 2.0 * half / cell;
        let positive = |v: f64| v.is_finite() && v > 0.0;
        if !positive(cell) || !positive(half) || (n - n.round()).abs() > 1e-9 || n > u16::MAX as f64 {
            return Err(format!("cell width {cell} does not divide the side {}", 2.0 * half));
        }
        Ok(Grid { half, cell, cells: n.round() as u16 })
    }

    /// `a_max = b_max`.
    pub fn cells_per_side(&self) -> u16 {
        self.cells
    }

    /// The cell width `c`.
    pub fn cell_width(&self) -> f64 {
        self.cell
    }

    /// (5.2): `(floor((x + x_bar) / c), floor((y + y_bar) / c))`, clamped
    /// into the grid (a position on the upper edge belongs to the last cell).
    pub fn quantize(&self, x: f64, y: f64) -> Cell {
        let index = |v: f64| {
            let i = ((v + self.half) / self.cell).floor();
            if i.is_nan() {
                0
            } else {
                i.clamp(0.0, (self.cells - 1) as f64) as u16
            }
        };
        (index(x), index(y))
    }

    /// (5.8): the centre `(c (a + 0.5) - x_bar, c (b + 0.5) - y_bar)` of a cell.
    pub fn centre(&self, (a, b): Cell) -> [f64; 2] {
        [self.cell * (a as f64 + 0.5) - self.half, self.cell * (b as f64 + 0.5) - self.half]
    }
}

/// The minimum cell width, so that no robot skips a cell in one step:
/// `v_bar delta`. (Section 5.4.1 writes `ceil(v_bar delta)`, which would be 1
/// here, but computes 0.5 for `v_bar = 1`, `delta = 0.5`; we follow the number.)
pub fn min_cell_width(v_max: f64, delta: f64) -> f64 {
    v_max * delta
}

/// `Psi = c + 2 max(d_min, c_min) + c_min cos(pi/4) + eps` (Section 5.4.1).
pub fn inflated_side(cell: f64, d_min: f64, c_min: f64, eps: f64) -> f64 {
    cell + 2.0 * d_min.max(c_min) + c_min * std::f64::consts::FRAC_PI_4.cos() + eps
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantize_and_centre_round_trip() {
        for c in [0.5, 1.0, 1.5, 2.0] {
            let g = Grid::new(6.0, c).unwrap();
            assert_eq!(g.cells_per_side() as f64, 12.0 / c);
            for a in 0..g.cells_per_side() {
                for b in 0..g.cells_per_side() {
                    let [x, y] = g.centre((a, b));
                    assert_eq!(g.quantize(x, y), (a, b));
                }
            }
            assert_eq!(g.quantize(-6.0, -6.0), (0, 0));
            let last = g.cells_per_side() - 1;
            assert_eq!(g.quantize(6.0, 6.0), (last, last));
            assert_eq!(g.quantize(100.0, f64::NAN), (last, 0));
        }
        assert!(Grid::new(6.0, 0.7).is_err());
    }

    #[test]
    fn inflation_of_section_5_4_1() {
        let psi = inflated_side(0.5, 0.5, 0.5, 0.0);
        assert!((psi - (0.5 + 1.0 + 0.5 * 0.5f64.sqrt())).abs() < 1e-12);
    }
}
