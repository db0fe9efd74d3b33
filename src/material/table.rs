//! Tabulated optical constants, linearly interpolated in wavelength.

use num_complex::Complex64;

/// Rows `(wavelength_um, n, k)` sorted by wavelength.
#[derive(Debug, Clone, PartialEq)]
pub struct NkTable {
    rows: Vec<(f64, f64, f64)>,
}

impl NkTable {
    /// Build from rows; they are sorted by wavelength. At least two rows are needed.
    pub fn new(mut rows: Vec<(f64, f64, f64)>) -> Option<Self> {
        rows.sort_by(|a, b| a.0.total_cmp(&b.0));
        (rows.len() >= 2).then_some(NkTable { rows })
    }

    /// The rows.
    pub fn rows(&self) -> &[(f64, f64, f64)] {
        &self.rows
    }

    /// First and last tabulated wavelength.
    pub fn range_um(&self) -> (f64, f64) {
        (self.rows[0].0, self.rows[self.rows.len() - 1].0)
    }

    /// Interpolated `n + i k` (clamped at the ends; callers check the range).
    pub fn index(&self, l: f64) -> Complex64 {
        let i = self.rows.partition_point(|r| r.0 <= l);
        let (a, b) = match i {
            0 => (self.rows[0], self.rows[0]),
            i if i >= self.rows.len() => {
                let last = self.rows[self.rows.len() - 1];
                (last, last)
            }
            i => (self.rows[i - 1], self.rows[i]),
        };
        let t = if b.0 > a.0 {
            (l - a.0) / (b.0 - a.0)
        } else {
            0.0
        };
        Complex64::new(a.1 + t * (b.1 - a.1), a.2 + t * (b.2 - a.2))
    }

    /// The same table with every k replaced by `k`.
    pub fn with_k(&self, k: f64) -> Self {
        NkTable {
            rows: self.rows.iter().map(|&(l, n, _)| (l, n, k)).collect(),
        }
    }
}
