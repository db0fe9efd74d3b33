//! Sampling of the aperture stop: rings at Gauss–Legendre nodes in rho^2 (area) times equally
//! spaced spokes, with area weights, for the merit and the RMS; a square grid for spot
//! diagrams; the rim circle for footprints.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Density of the pupil sampling used by the merit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PupilDensity {
    /// Number of rings (Gauss–Legendre nodes in rho^2 on [0, 1]).
    pub rings: usize,
    /// Rays per ring, equally spaced in azimuth, offset by half a step (mirror-symmetric
    /// about y = 0 when even).
    pub spokes: usize,
}

impl PupilDensity {
    /// Rays per field.
    pub fn rays(&self) -> usize {
        self.rings * self.spokes
    }
}

/// One pupil sample: a point on the stop and its area weight (weights sum to 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PupilPoint {
    /// Point on the stop (um).
    pub xy: Vector2<f64>,
    /// Area weight.
    pub weight: f64,
}

/// Gauss–Legendre nodes and weights on [-1, 1] (Newton on the Legendre recurrence).
pub fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let mut out = Vec::with_capacity(n);
    for i in 0..n {
        let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p0, mut p1) = (1.0, x);
            for k in 2..=n {
                let p2 = ((2 * k - 1) as f64 * x * p1 - (k - 1) as f64 * p0) / k as f64;
                p0 = p1;
                p1 = p2;
            }
            let pn = if n == 0 { 1.0 } else { p1 };
            let pn1 = if n <= 1 { 1.0 } else { p0 };
            dp = n as f64 * (x * pn - pn1) / (x * x - 1.0);
            let dx = pn / dp;
            x -= dx;
            if dx.abs() < 1e-16 {
                break;
            }
        }
        out.push((x, 2.0 / ((1.0 - x * x) * dp * dp)));
    }
    out.reverse();
    out
}

/// The weighted ring-and-spoke sampling of a stop of radius `radius_um`.
pub fn rings(radius_um: f64, d: PupilDensity) -> Vec<PupilPoint> {
    let gl = gauss_legendre(d.rings);
    let mut pts = Vec::with_capacity(d.rays());
    for &(x, w) in &gl {
        let u = 0.5 * (x + 1.0); // rho^2 in [0, 1]
        let rho = u.sqrt() * radius_um;
        for j in 0..d.spokes {
            let az = 2.0 * PI * (j as f64 + 0.5) / d.spokes as f64;
            pts.push(PupilPoint {
                xy: Vector2::new(rho * az.cos(), rho * az.sin()),
                weight: 0.5 * w / d.spokes as f64,
            });
        }
    }
    pts
}

/// Points of a square grid of `n` points across the stop diameter that fall inside it (equal
/// weights): the classic spot-diagram sampling.
pub fn square_grid(radius_um: f64, n: usize) -> Vec<PupilPoint> {
    let mut pts = Vec::new();
    let step = 2.0 * radius_um / n as f64;
    for i in 0..n {
        for j in 0..n {
            let p = Vector2::new(
                -radius_um + (i as f64 + 0.5) * step,
                -radius_um + (j as f64 + 0.5) * step,
            );
            if p.norm() <= radius_um {
                pts.push(PupilPoint { xy: p, weight: 1.0 });
            }
        }
    }
    let w = 1.0 / pts.len() as f64;
    for p in &mut pts {
        p.weight = w;
    }
    pts
}

/// `n` points on the rim of the stop.
pub fn rim(radius_um: f64, n: usize) -> Vec<Vector2<f64>> {
    (0..n)
        .map(|j| {
            let az = 2.0 * PI * j as f64 / n as f64;
            Vector2::new(radius_um * az.cos(), radius_um * az.sin())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_legendre_integrates_polynomials_exactly() {
        let gl = gauss_legendre(5);
        // degree 9 is exact for 5 nodes: int_{-1}^{1} x^8 = 2/9.
        let s: f64 = gl.iter().map(|&(x, w)| w * x.powi(8)).sum();
        assert!((s - 2.0 / 9.0).abs() < 1e-14);
        let sw: f64 = gl.iter().map(|&(_, w)| w).sum();
        assert!((sw - 2.0).abs() < 1e-14);
    }

    #[test]
    fn ring_weights_give_the_second_moment_of_a_disc() {
        let pts = rings(
            2.0,
            PupilDensity {
                rings: 3,
                spokes: 8,
            },
        );
        let w: f64 = pts.iter().map(|p| p.weight).sum();
        let m2: f64 = pts.iter().map(|p| p.weight * p.xy.norm_squared()).sum();
        assert!((w - 1.0).abs() < 1e-14);
        // <r^2> over a disc of radius a is a^2 / 2.
        assert!((m2 - 2.0).abs() < 1e-13);
    }
}
