//! Whole-cell grid following: periodic roll with the exposed strip zeroed.

use super::EwaveSolver;

impl EwaveSolver {
    /// Moves the grid so that cell (0, 0) is world cell `(cell_x, cell_y)`:
    /// whole-cell shift of all fields, newly exposed cells zeroed.
    pub fn recentre(&mut self, cell_x: i64, cell_y: i64) {
        let sx = cell_x as i128 - self.origin[0] as i128;
        let sy = cell_y as i128 - self.origin[1] as i128;
        let n = self.config.n;
        for f in [&mut self.h, &mut self.phi, &mut self.disp_x, &mut self.disp_y, &mut self.foam] {
            shift_field(f, n, sx, sy);
        }
        self.origin = [cell_x, cell_y];
    }
}

/// Shifts a row-major `n x n` field so that new cell `(i, j)` holds old cell
/// `(i + sx, j + sy)`; cells whose source lies outside the old grid are set
/// to zero (never resampled, never wrapped).
pub(crate) fn shift_field(field: &mut [f64], n: usize, sx: i128, sy: i128) {
    if sx == 0 && sy == 0 {
        return;
    }
    let src = field.to_vec();
    let ni = n as i128;
    for j in 0..n {
        let oj = j as i128 + sy;
        for i in 0..n {
            let oi = i as i128 + sx;
            field[j * n + i] =
                if (0..ni).contains(&oi) && (0..ni).contains(&oj) { src[oj as usize * n + oi as usize] } else { 0.0 };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A shift along one axis alone moves that axis only (new `(i, j)` holds old
    /// `(i + sx, j + sy)`, zero where that is off the grid), in either direction; no shift
    /// changes nothing, and a shift of a whole grid or more leaves only zeros.
    #[test]
    fn a_shift_along_one_axis_moves_that_axis_alone() {
        let n = 6;
        let old: Vec<f64> = (0..n * n).map(|c| 1.0 + c as f64).collect();
        for (sx, sy) in [(3, 0), (-2, 0), (0, 4), (0, -1), (2, -3), (0, 0), (6, 0), (0, -7)] {
            let mut f = old.clone();
            shift_field(&mut f, n, sx, sy);
            for j in 0..n {
                for i in 0..n {
                    let (oi, oj) = (i as i128 + sx, j as i128 + sy);
                    let inside = (0..n as i128).contains(&oi) && (0..n as i128).contains(&oj);
                    let want = if inside { old[oj as usize * n + oi as usize] } else { 0.0 };
                    assert_eq!(f[j * n + i], want, "shift ({sx}, {sy}), cell ({i}, {j})");
                }
            }
        }
    }

    /// Three shifts of a 3 x 3 grid, the expected grids written out by hand (the test above
    /// derives each cell with the same inside-the-grid test the code uses).
    #[test]
    fn small_shifts_written_out() {
        #[rustfmt::skip]
        let old = [
            1.0, 2.0, 3.0,
            4.0, 5.0, 6.0,
            7.0, 8.0, 9.0,
        ];
        #[rustfmt::skip]
        let cases: [((i128, i128), [f64; 9]); 3] = [
            ((1, -1), [
                0.0, 0.0, 0.0,
                2.0, 3.0, 0.0,
                5.0, 6.0, 0.0,
            ]),
            ((-1, 0), [
                0.0, 1.0, 2.0,
                0.0, 4.0, 5.0,
                0.0, 7.0, 8.0,
            ]),
            ((0, 2), [
                7.0, 8.0, 9.0,
                0.0, 0.0, 0.0,
                0.0, 0.0, 0.0,
            ]),
        ];
        for ((sx, sy), want) in cases {
            let mut f = old.to_vec();
            shift_field(&mut f, 3, sx, sy);
            assert_eq!(f, want, "shift ({sx}, {sy})");
        }
    }
}
