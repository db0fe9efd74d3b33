//! The field on the metasurface: the incident wave clipped by the front aperture
//! (area-weighted edge samples), propagated through the substrate by the shifted band-limited
//! ASM into a window that follows the beam (centred on the lattice site nearest the chief
//! ray's hit, d tan(theta_glass)). The incident wave ([`incident`]) is a unit plane wave of
//! field angle theta (transverse frequency sin(theta) / lambda) for an object at infinity, or
//! the spherical wave of a point at distance D in front of the aperture face, normalised to
//! unit amplitude at the aperture centre. Fresnel losses at the aperture face are not modelled
//! (the PDK's transmission carries the metasurface interfaces).

use super::propagate::{AsmPlan, AsmSpec, BandLimit, Grid, Layer, Method, Propagated};
use crate::error::{Error, Result};
use num_complex::Complex64;
use rayon::prelude::*;
use rustfft::FftPlanner;
use std::f64::consts::TAU;

/// The incident wave at `(x, y)` on the aperture face (um) for field angle theta (x along its
/// tilt), relative to the aperture centre (1 there).
///
/// * `object_distance_um = None`: the plane wave `exp(i k sin(theta) x)`.
/// * `Some(D)`: a point on the flat object plane z = -D, at x_s = -D tan(theta) (so its chief
///   ray through the aperture centre has the field angle theta and the phase gradient there
///   is +k sin(theta) along +x, the plane wave's): `(R0 / R) exp(i k (R - R0))` with
///   `R = sqrt((x - x_s)^2 + y^2 + D^2)`, `R0 = sqrt(x_s^2 + D^2)`, k = 2 pi / lambda in air.
///   `R - R0 = (x^2 + y^2 - 2 x x_s) / (R + R0)` has no cancellation, so D = 1e9 um is as
///   accurate as 20 mm. The amplitude falls as 1 / R: the PSF keeps the plane wave's units
///   (per unit aperture-plane irradiance at the centre).
///
/// Only the incident wave changes with D: the window that follows the beam, the chief ray,
/// the posts' library angle and the sensor (at the infinity focus: it does not refocus) stay
/// those of the plane wave. The metasurface looks each post up at the plane wave's substrate
/// incidence (one angle per field, `engine::simulate`), and the cell model's carrier is the
/// plane wave's: across the aperture of radius a the spherical wave's local direction differs
/// by up to a / D (0.3 deg for a = 110 um at D = 20 mm), which those lookups neglect.
pub fn incident(
    x: f64,
    y: f64,
    sin_theta: f64,
    object_distance_um: Option<f64>,
    wavelength_um: f64,
) -> Complex64 {
    match object_distance_um {
        // The phase as written before finite distances (the same bytes).
        None => Complex64::from_polar(1.0, TAU * sin_theta * x / wavelength_um),
        Some(d) => {
            let tan_theta = sin_theta / (1.0 - sin_theta * sin_theta).sqrt();
            let xs = -d * tan_theta;
            let r0 = xs.hypot(d);
            let r = (x - xs).hypot(y).hypot(d);
            let dr = (x * x + y * y - 2.0 * x * xs) / (r + r0);
            Complex64::from_polar(r0 / r, TAU / wavelength_um * dr)
        }
    }
}

/// One burr of the aperture film's edge: a raised-cosine bump of the clear disc's radius,
/// `height_um` at `angle_rad` (positive: the clear area grows, film torn away; negative: film
/// reaches into the disc) falling to 0 at `half_width_rad` either side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Burr {
    pub angle_rad: f64,
    pub height_um: f64,
    pub half_width_rad: f64,
}

/// `n` burrs drawn from `rng`, their azimuths spread evenly with jitter so that they do not
/// overlap: slot k of 2 pi / n holds one burr of half-width uniform in `half_width_deg`
/// (at most half the slot) and height uniform in `height_um`, placed uniformly within its
/// slot. The draws per burr, in order: half-width, height, position. The twin and the
/// tolerance Monte Carlo both draw their burrs here.
pub fn random_burrs<R: rand::Rng>(
    rng: &mut R,
    n: usize,
    height_um: [f64; 2],
    half_width_deg: [f64; 2],
) -> Vec<Burr> {
    let tau = std::f64::consts::TAU;
    let slot = if n > 0 { tau / n as f64 } else { tau };
    (0..n)
        .map(|k| {
            let mut u = |r: [f64; 2]| {
                if r[1] > r[0] {
                    rng.random_range(r[0]..r[1])
                } else {
                    r[0]
                }
            };
            let half_width_rad = u(half_width_deg).to_radians().min(0.5 * slot);
            let height_um = u(height_um);
            let jitter = (slot - 2.0 * half_width_rad).max(0.0);
            let angle_rad = k as f64 * slot + half_width_rad + rng.random_range(0.0..=jitter);
            Burr {
                angle_rad,
                height_um,
                half_width_rad,
            }
        })
        .collect()
}

/// The clear aperture as fabricated: a disc of `radius_um` centred at `centre_um` (the
/// decentre, on the aperture face, um), its edge moved radially by burrs,
/// r(theta) = radius + sum of the bumps (see [`Burr`]). The designed stop is
/// [`ApertureShape::disc`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct ApertureShape {
    pub radius_um: f64,
    pub centre_um: [f64; 2],
    pub burrs: Vec<Burr>,
}

impl ApertureShape {
    /// The clear disc of `radius_um` on the axis.
    pub fn disc(radius_um: f64) -> Self {
        ApertureShape {
            radius_um,
            centre_um: [0.0, 0.0],
            burrs: Vec::new(),
        }
    }

    /// The edge's radius at azimuth `theta` about the shape's centre (um).
    pub fn edge_um(&self, theta: f64) -> f64 {
        let mut r = self.radius_um;
        for b in &self.burrs {
            let d =
                (theta - b.angle_rad + std::f64::consts::PI).rem_euclid(TAU) - std::f64::consts::PI;
            if d.abs() < b.half_width_rad {
                r +=
                    b.height_um * 0.5 * (1.0 + (std::f64::consts::PI * d / b.half_width_rad).cos());
            }
        }
        r
    }

    /// Bounds on the edge's radius about the centre: (at most, at least). Burrs that do not
    /// overlap peak at their centres, so the edge moves by at most the largest height either
    /// way; overlapping ones by at most the sum of the heights.
    fn edge_bounds_um(&self) -> (f64, f64) {
        let (up, down) = if self.burrs_disjoint() {
            let m = |f: fn(&Burr) -> f64| self.burrs.iter().map(f).fold(0.0, f64::max);
            (m(|b| b.height_um.max(0.0)), m(|b| (-b.height_um).max(0.0)))
        } else {
            (
                self.burrs.iter().map(|b| b.height_um.max(0.0)).sum(),
                self.burrs.iter().map(|b| (-b.height_um).max(0.0)).sum(),
            )
        };
        (self.radius_um + up, (self.radius_um - down).max(0.0))
    }

    /// Whether no two burrs overlap (their spans, centre +- half-width, are disjoint).
    fn burrs_disjoint(&self) -> bool {
        let n = self.burrs.len();
        (0..n).all(|i| {
            (i + 1..n).all(|j| {
                let (a, b) = (&self.burrs[i], &self.burrs[j]);
                let d = (a.angle_rad - b.angle_rad + std::f64::consts::PI).rem_euclid(TAU)
                    - std::f64::consts::PI;
                d.abs() >= a.half_width_rad + b.half_width_rad
            })
        })
    }

    /// The largest distance of the clear area from the axis (um): what the windows must hold.
    pub fn reach_um(&self) -> f64 {
        self.centre_um[0].hypot(self.centre_um[1]) + self.edge_bounds_um().0
    }

    /// The radius of the disc of the same clear area (um): the stop the diffraction limit and
    /// the Strehl ratio refer to.
    pub fn equivalent_radius_um(&self) -> f64 {
        if self.burrs.is_empty() {
            return self.radius_um;
        }
        (self.area_um2() / std::f64::consts::PI).sqrt()
    }

    /// Whether `(x, y)` (um, from the axis) is clear.
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let (dx, dy) = (x - self.centre_um[0], y - self.centre_um[1]);
        let r2 = dx * dx + dy * dy;
        if self.burrs.is_empty() {
            return r2 <= self.radius_um * self.radius_um;
        }
        let e = self.edge_um(dy.atan2(dx));
        r2 <= e * e
    }

    /// The clear area in closed form to second order in the burrs' heights, for burrs that
    /// do not overlap: pi a^2 + sum (a h w + 3/8 h^2 w) (each raised cosine integrates to
    /// h w over its span, its square to 3/4 h^2 w).
    pub fn area_um2(&self) -> f64 {
        let a = self.radius_um;
        std::f64::consts::PI * a * a
            + self
                .burrs
                .iter()
                .map(|b| {
                    a * b.height_um * b.half_width_rad
                        + 0.375 * b.height_um.powi(2) * b.half_width_rad
                })
                .sum::<f64>()
    }
}

/// Fill `out` (n x n on `grid`) with the incident wave ([`incident`]) clipped by the disc of
/// `radius_um` on the axis; returns its power.
pub fn aperture_field(
    grid: &Grid,
    radius_um: f64,
    sin_theta: f64,
    object_distance_um: Option<f64>,
    wavelength_um: f64,
    out: &mut [Complex64],
) -> f64 {
    aperture_field_shaped(
        grid,
        &ApertureShape::disc(radius_um),
        sin_theta,
        object_distance_um,
        wavelength_um,
        out,
    )
}

/// Fill `out` (n x n on `grid`) with the incident wave ([`incident`]) clipped by `shape`
/// (area-weighted: 8 x 8 sub-samples in the pixels the edge may cross); returns its power.
pub fn aperture_field_shaped(
    grid: &Grid,
    shape: &ApertureShape,
    sin_theta: f64,
    object_distance_um: Option<f64>,
    wavelength_um: f64,
    out: &mut [Complex64],
) -> f64 {
    let n = grid.n;
    let p = grid.pitch_um;
    const SS: usize = 8;
    let (outer, inner) = shape.edge_bounds_um();
    let [cx, cy] = shape.centre_um;
    out.par_chunks_mut(n).enumerate().for_each(|(j, row)| {
        let y = grid.y(j);
        for (i, v) in row.iter_mut().enumerate() {
            let x = grid.x(i);
            let r = (x - cx).hypot(y - cy);
            // Area coverage of the pixel by the clear area (supersampled near the edge).
            let cover = if r + p < inner {
                1.0
            } else if r - p > outer {
                0.0
            } else {
                let mut c = 0usize;
                for a in 0..SS {
                    for b in 0..SS {
                        let xx = x + p * ((a as f64 + 0.5) / SS as f64 - 0.5);
                        let yy = y + p * ((b as f64 + 0.5) / SS as f64 - 0.5);
                        if shape.contains(xx, yy) {
                            c += 1;
                        }
                    }
                }
                c as f64 / (SS * SS) as f64
            };
            *v = if cover > 0.0 {
                cover * incident(x, y, sin_theta, object_distance_um, wavelength_um)
            } else {
                Complex64::new(0.0, 0.0)
            };
        }
    });
    super::propagate::power(out, p)
}

/// The substrate step of one field and wavelength.
#[derive(Debug)]
pub struct SubstrateStep {
    pub plan: AsmPlan,
    /// Input grid (aperture plane, centred on the axis).
    pub input: Grid,
    /// Output grid (metasurface window).
    pub output: Grid,
}

impl SubstrateStep {
    /// Plan the step from the aperture-plane grid `input` (centred on the axis, or half a
    /// sample off it for the sub-cell model's midpoints) to the same grid moved by
    /// `offset_um` along x (the metasurface window): source half-width `a`, metasurface region
    /// half-width `b`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        input: Grid,
        offset_um: f64,
        wavelength_um: f64,
        substrate: Layer,
        a_um: f64,
        b_um: f64,
        planner: &mut FftPlanner<f64>,
    ) -> Result<Self> {
        let output = Grid {
            cx_um: input.cx_um + offset_um,
            ..input
        };
        let w = input.width_um();
        let half = w - a_um - b_um;
        if half <= 0.0 {
            return Err(Error::numerical(
                "backsim",
                format!(
                    "window {w:.1} um is smaller than source + region {:.1} um",
                    a_um + b_um
                ),
            ));
        }
        let plan = AsmPlan::new(
            AsmSpec {
                grid: input,
                wavelength_um,
                layers: vec![substrate],
                method: Method::BandLimited(BandLimit {
                    offset_um: [offset_um, 0.0],
                    half_range_um: [half, half],
                }),
                alias_tolerance: 0.0,
                cell_um: None,
            },
            planner,
        )?;
        Ok(SubstrateStep {
            plan,
            input,
            output,
        })
    }

    /// Propagate the aperture field in `field` to the metasurface window.
    pub fn run(&self, field: &mut [Complex64], tmp: &mut [Complex64]) -> Result<Propagated> {
        self.plan.propagate(field, tmp)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The point source's wave leaves the aperture centre with the plane wave's amplitude,
    /// phase and phase gradient (k sin(theta) along x, 0 along y): the sign of x_s is right.
    #[test]
    fn the_spherical_wave_has_the_plane_waves_gradient_at_the_centre() {
        let wl = 0.532;
        let k = TAU / wl;
        for &d in &[2e4, 1.3e4, 1e6] {
            for &deg in &[0.0f64, 10.0, 30.0, 70.0] {
                let s = deg.to_radians().sin();
                let c = incident(0.0, 0.0, s, Some(d), wl);
                assert!((c - Complex64::new(1.0, 0.0)).norm() < 1e-15, "{c}");
                let h = 1e-3;
                let ph = |x: f64, y: f64| incident(x, y, s, Some(d), wl).arg();
                let gx = (ph(h, 0.0) - ph(-h, 0.0)) / (2.0 * h);
                let gy = (ph(0.0, h) - ph(0.0, -h)) / (2.0 * h);
                assert!(
                    (gx - k * s).abs() < 1e-6 * k,
                    "{d} {deg}: {gx} vs {}",
                    k * s
                );
                assert!(gy.abs() < 1e-9 * k, "{d} {deg}: {gy}");
            }
        }
    }
}
