//! Scattering matrices and the Redheffer star product. Ports: 1 on the left (towards the
//! substrate), 2 on the right (towards the exit medium). `s11` reflects from the left, `s21`
//! transmits left to right. Mode amplitudes of a layer are referenced at its left boundary
//! for both directions, and propagation multiplies by `exp(i q k0 d)` (|.| <= 1), so products
//! never grow: the formulation is stable for any thickness.

use faer::linalg::solvers::{DenseSolveCore, Solve};
use faer::{c64, Mat};

/// A scattering matrix of four 2M x 2M blocks.
#[derive(Debug, Clone)]
pub struct SMatrix {
    pub s11: Mat<c64>,
    pub s12: Mat<c64>,
    pub s21: Mat<c64>,
    pub s22: Mat<c64>,
}

impl SMatrix {
    /// Interface from a uniform medium `a` (modes `W_a = I`, `V_a^-1` given) to a medium `b`
    /// with modes `W_b` (`None` = identity) and `V_b`. With `A = W_a^-1 W_b`,
    /// `B = V_a^-1 V_b`: `s11 = (A - B)(A + B)^-1`, `s21 = 2 (A + B)^-1`,
    /// `s22 = -(A + B)^-1 (A - B)`, `s12 = ((A + B) - (A - B)(A + B)^-1 (A - B)) / 2`.
    pub fn interface(va_inv: &Mat<c64>, wb: Option<&Mat<c64>>, vb: &Mat<c64>) -> Self {
        let n = vb.nrows();
        let b = va_inv * vb;
        let a = match wb {
            Some(w) => w.clone(),
            None => Mat::<c64>::identity(n, n),
        };
        let sum = &a + &b;
        let diff = &a - &b;
        let inv = sum.partial_piv_lu().inverse();
        let s11 = &diff * &inv;
        let s21 = &inv * faer::Scale(c64::new(2.0, 0.0));
        let s22 = -(&inv * &diff);
        let s12 = (&sum - &s11 * &diff) * faer::Scale(c64::new(0.5, 0.0));
        SMatrix { s11, s12, s21, s22 }
    }

    /// The same interface seen from the other side (ports exchanged).
    pub fn swapped(self) -> Self {
        SMatrix {
            s11: self.s22,
            s12: self.s21,
            s21: self.s12,
            s22: self.s11,
        }
    }

    /// `self * P(x)`: append propagation through a layer whose modes advance by `x`
    /// (`diag exp(i q k0 d)`).
    pub fn then_propagate(mut self, x: &[c64]) -> Self {
        let n = x.len();
        for j in 0..n {
            for i in 0..n {
                self.s12[(i, j)] *= x[j];
                self.s21[(i, j)] *= x[i];
                self.s22[(i, j)] *= x[i] * x[j];
            }
        }
        self
    }

    /// `P(x) * self`: prepend propagation.
    pub fn after_propagate(mut self, x: &[c64]) -> Self {
        let n = x.len();
        for j in 0..n {
            for i in 0..n {
                self.s11[(i, j)] *= x[i] * x[j];
                self.s12[(i, j)] *= x[i];
                self.s21[(i, j)] *= x[j];
            }
        }
        self
    }

    /// The Redheffer star product `self * b` (self on the left).
    pub fn star(&self, b: &SMatrix) -> SMatrix {
        let n = self.s11.nrows();
        let id = Mat::<c64>::identity(n, n);
        let lu1 = (&id - &b.s11 * &self.s22).partial_piv_lu();
        let lu2 = (&id - &self.s22 * &b.s11).partial_piv_lu();
        let s11 = &self.s11 + &self.s12 * lu1.solve(&b.s11 * &self.s21);
        let s12 = &self.s12 * lu1.solve(&b.s12);
        let s21 = &b.s21 * lu2.solve(&self.s21);
        let s22 = &b.s22 + &b.s21 * lu2.solve(&self.s22 * &b.s12);
        SMatrix { s11, s12, s21, s22 }
    }
}
