//! The even polynomial phase profile `phi(r) = sum_{i=1..N} a_i (r / R)^(2i)` (rad), with its
//! radial derivative. This is the contract between design (which fits the `a_i`) and layout,
//! verification and back-simulation (which evaluate it); `design.json` stores it as
//! `phase = { norm_radius_um, coefficients_rad }`.

use serde::{Deserialize, Serialize};

/// Rotationally symmetric even polynomial phase.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvenPhase {
    /// Normalisation radius R (um).
    pub norm_radius_um: f64,
    /// Coefficients a_1..a_N (rad) of (r/R)^2, (r/R)^4, ...
    pub coefficients_rad: Vec<f64>,
}

impl EvenPhase {
    /// Phase at radius `r_um` (rad).
    pub fn phase(&self, r_um: f64) -> f64 {
        let u = (r_um / self.norm_radius_um).powi(2);
        // Horner in u: sum a_i u^i.
        self.coefficients_rad
            .iter()
            .rev()
            .fold(0.0, |acc, &a| (acc + a) * u)
    }

    /// Phase at `r^2` given directly (um^2), avoiding a square root on lattice sites.
    pub fn phase_r2(&self, r2_um2: f64) -> f64 {
        let u = r2_um2 / (self.norm_radius_um * self.norm_radius_um);
        self.coefficients_rad
            .iter()
            .rev()
            .fold(0.0, |acc, &a| (acc + a) * u)
    }

    /// Radial derivative d phi / d r (rad/um).
    pub fn dphase_dr(&self, r_um: f64) -> f64 {
        let r0 = self.norm_radius_um;
        let u = (r_um / r0).powi(2);
        // d/dr sum a_i u^i = sum a_i i u^(i-1) * 2 r / R^2
        let s = self
            .coefficients_rad
            .iter()
            .enumerate()
            .rev()
            .fold(0.0, |acc, (i, &a)| acc * u + a * (i as f64 + 1.0));
        s * 2.0 * r_um / (r0 * r0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivative_matches_finite_difference() {
        let p = EvenPhase {
            norm_radius_um: 770.0,
            coefficients_rad: vec![-3000.0, 150.0, -20.0, 4.0, -0.5],
        };
        for r in [0.0, 10.0, 300.0, 769.0] {
            let h = 1e-4;
            let fd = (p.phase(r + h) - p.phase(r - h)) / (2.0 * h);
            assert!(
                (fd - p.dphase_dr(r)).abs() < 1e-6 * (1.0 + fd.abs()),
                "r={r}"
            );
            assert!((p.phase_r2(r * r) - p.phase(r)).abs() < 1e-9 * (1.0 + p.phase(r).abs()));
        }
    }
}
