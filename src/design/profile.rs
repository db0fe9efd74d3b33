//! The phase-surface abstraction the tracer uses: anything that gives a phase gradient at a
//! point of the metasurface. Implemented for the design's [`EvenPhase`] and for two exact
//! reference lenses (hyperbolic and quadratic) used as seeds and in tests.

use super::EvenPhase;
use nalgebra::Vector2;
use std::f64::consts::PI;

/// A phase profile `phi(x, y)` (rad) on the metasurface, known through its gradient.
pub trait PhaseProfile: Sync {
    /// Gradient of the phase at `(x, y)` (rad/um).
    fn gradient(&self, x: f64, y: f64) -> Vector2<f64>;
}

/// Gradient of a rotationally symmetric phase from its radial derivative.
fn radial(x: f64, y: f64, dphi_dr: impl Fn(f64) -> f64) -> Vector2<f64> {
    let r = x.hypot(y);
    if r == 0.0 {
        return Vector2::zeros();
    }
    Vector2::new(x, y) * (dphi_dr(r) / r)
}

impl PhaseProfile for EvenPhase {
    fn gradient(&self, x: f64, y: f64) -> Vector2<f64> {
        radial(x, y, |r| self.dphase_dr(r))
    }
}

/// The ideal on-axis lens into air: `phi = -k (sqrt(r^2 + f^2) - f)`, which sends every ray of
/// a normally incident bundle exactly through the point at distance `f` on axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HyperbolicPhase {
    /// Focal distance in air (um).
    pub focal_um: f64,
    /// Design wavelength (um).
    pub wavelength_um: f64,
}

impl HyperbolicPhase {
    /// Phase at radius `r` (rad).
    pub fn phase(&self, r: f64) -> f64 {
        let k = 2.0 * PI / self.wavelength_um;
        -k * ((r * r + self.focal_um * self.focal_um).sqrt() - self.focal_um)
    }

    /// Radial derivative (rad/um).
    pub fn dphase_dr(&self, r: f64) -> f64 {
        let k = 2.0 * PI / self.wavelength_um;
        -k * r / (r * r + self.focal_um * self.focal_um).sqrt()
    }
}

impl PhaseProfile for HyperbolicPhase {
    fn gradient(&self, x: f64, y: f64) -> Vector2<f64> {
        radial(x, y, |r| self.dphase_dr(r))
    }
}

/// The quadratic (wide-angle) lens `phi = -k r^2 / (2 f)`: a local deflection `-r / f` in
/// direction-cosine units, exactly, at every radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadraticPhase {
    /// Focal length (um).
    pub focal_um: f64,
    /// Design wavelength (um).
    pub wavelength_um: f64,
}

impl QuadraticPhase {
    /// The same profile as an [`EvenPhase`] with one term, normalised at `norm_radius_um`.
    pub fn to_even(&self, norm_radius_um: f64) -> EvenPhase {
        let k = 2.0 * PI / self.wavelength_um;
        EvenPhase {
            norm_radius_um,
            coefficients_rad: vec![-k * norm_radius_um * norm_radius_um / (2.0 * self.focal_um)],
        }
    }
}

impl PhaseProfile for QuadraticPhase {
    fn gradient(&self, x: f64, y: f64) -> Vector2<f64> {
        let k = 2.0 * PI / self.wavelength_um;
        Vector2::new(x, y) * (-k / self.focal_um)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hyperbolic_derivative_matches_finite_difference() {
        let h = HyperbolicPhase {
            focal_um: 500.0,
            wavelength_um: 0.532,
        };
        let r = 300.0;
        let fd = (h.phase(r + 1e-4) - h.phase(r - 1e-4)) / 2e-4;
        assert!((fd - h.dphase_dr(r)).abs() < 1e-6 * fd.abs());
    }

    #[test]
    fn quadratic_even_phase_has_the_same_gradient() {
        let q = QuadraticPhase {
            focal_um: 500.0,
            wavelength_um: 0.532,
        };
        let e = q.to_even(770.0);
        let (a, b) = (q.gradient(120.0, -40.0), e.gradient(120.0, -40.0));
        assert!((a - b).norm() < 1e-12 * a.norm());
    }
}
