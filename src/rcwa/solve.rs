//! Plan once, run many: a [`Plan`] holds everything of a solve that does not depend on the
//! pattern (harmonics, wave vectors, the uniform media's modes, the cap-plus-exit S-matrix, the
//! normal-field Toeplitz matrices); [`Plan::solve`] adds one patterned layer.
//!
//! The cell: substrate (semi-infinite, light arrives from it) | patterned layer of thickness
//! `layer_thickness_um` (pattern of `post` in `surround`) | uniform cap of `cap_thickness_um` |
//! exit medium (semi-infinite).

use super::fourier::{self, CoefficientTable};
use super::harmonics::Harmonics;
use super::layer::{patterned_modes, LayerFourier, NormalMatrices, UniformModes};
use super::normal_vector;
use super::result::{PolarisationResult, RcwaResult};
use super::smatrix::SMatrix;
use crate::error::{Error, Result};
use faer::{c64, Mat};
use std::f64::consts::PI;
use std::sync::Arc;

/// How the permittivity of the patterned layer is factorised for the in-plane field.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Factorisation {
    /// Laurent's rule `[eps] E` for every component (slow for high-index posts).
    Laurent,
    /// Normal-vector rule (Schuster et al. 2007): inverse rule for the field normal to the
    /// post wall, Laurent's rule for the tangential one.
    NormalVector,
}

/// Solver options.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RcwaOptions {
    /// Highest harmonic per direction `N`; `(2N + 1)^2` orders.
    pub harmonics: usize,
    pub factorisation: Factorisation,
}

impl Default for RcwaOptions {
    fn default() -> Self {
        RcwaOptions {
            harmonics: 7,
            factorisation: Factorisation::NormalVector,
        }
    }
}

/// Geometry of the cell (um).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellGeometry {
    pub pitch_um: f64,
    /// Thickness of the patterned layer (the post height).
    pub layer_thickness_um: f64,
    /// Uniform cap above the patterned layer.
    pub cap_thickness_um: f64,
}

/// Relative permittivities (`(n + i k)^2`, Im >= 0) at the solve's wavelength.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CellMedia {
    pub substrate: c64,
    pub surround: c64,
    pub post: c64,
    pub cap: c64,
    pub exit: c64,
}

/// What fills the patterned layer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pattern {
    /// No pattern: the layer is all `surround` (analytic, no eigenproblem).
    Uniform,
    /// A centred disc of `post`.
    Disc { diameter_um: f64 },
    /// A lamellar stripe of `post`, varying along x (a 1D grating).
    Stripe { width_um: f64 },
}

/// Incident plane wave in the substrate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Incidence {
    pub wavelength_um: f64,
    /// Polar angle in the substrate.
    pub theta_rad: f64,
    /// Azimuth of the plane of incidence (0: the x-z plane).
    pub phi_rad: f64,
}

/// The pattern-independent part of a solve.
pub struct Plan {
    pub geometry: CellGeometry,
    pub media: CellMedia,
    pub incidence: Incidence,
    pub options: RcwaOptions,
    harmonics: Harmonics,
    kx: Vec<f64>,
    ky: Vec<f64>,
    k0: f64,
    substrate: UniformModes,
    substrate_v_inv: Mat<c64>,
    surround: UniformModes,
    surround_v: Mat<c64>,
    cap_v_inv: Mat<c64>,
    exit: UniformModes,
    /// `P(cap) * I(cap -> exit)`.
    right: SMatrix,
    normal: Option<Arc<NormalMatrices>>,
}

fn bad(key: &str, msg: String) -> Error {
    Error::input("rcwa", key, msg)
}

fn check_eps(key: &str, e: c64) -> Result<()> {
    if !(e.re.is_finite() && e.im.is_finite() && e.im >= 0.0) || e.norm() == 0.0 {
        return Err(bad(
            key,
            format!("permittivity {e} must be finite, non-zero, with Im >= 0 (exp(-i omega t))"),
        ));
    }
    Ok(())
}

impl Plan {
    /// Build a plan. Sets faer to sequential (parallelism is across solves).
    pub fn new(
        geometry: CellGeometry,
        media: CellMedia,
        incidence: Incidence,
        options: RcwaOptions,
    ) -> Result<Plan> {
        faer::set_global_parallelism(faer::Par::Seq);
        let g = &geometry;
        if !(g.pitch_um.is_finite() && g.pitch_um > 0.0) {
            return Err(bad("pitch_um", format!("{} must be > 0", g.pitch_um)));
        }
        for (k, v) in [
            ("layer_thickness_um", g.layer_thickness_um),
            ("cap_thickness_um", g.cap_thickness_um),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(k, format!("{v} must be >= 0")));
            }
        }
        let w = incidence.wavelength_um;
        if !(w.is_finite() && w > 0.0) {
            return Err(bad("wavelength_um", format!("{w} must be > 0")));
        }
        if !(incidence.theta_rad.is_finite()
            && (0.0..PI / 2.0).contains(&incidence.theta_rad)
            && incidence.phi_rad.is_finite())
        {
            return Err(bad(
                "theta_rad",
                format!("{} must be in [0, pi/2)", incidence.theta_rad),
            ));
        }
        if options.harmonics == 0 || options.harmonics > 30 {
            return Err(bad(
                "harmonics",
                format!("{} is out of range (allowed: 1 to 30)", options.harmonics),
            ));
        }
        for (k, e) in [
            ("substrate", media.substrate),
            ("surround", media.surround),
            ("post", media.post),
            ("cap", media.cap),
            ("exit", media.exit),
        ] {
            check_eps(k, e)?;
        }
        if media.substrate.im != 0.0 || media.exit.im != 0.0 {
            return Err(bad(
                "substrate/exit",
                "the semi-infinite media must be lossless".into(),
            ));
        }
        let n_sub = media.substrate.re.sqrt();
        let st = n_sub * incidence.theta_rad.sin();
        let (kx0, ky0) = (st * incidence.phi_rad.cos(), st * incidence.phi_rad.sin());
        let harmonics = Harmonics::new(options.harmonics);
        let (kx, ky) = harmonics.wave_vectors(kx0, ky0, w, g.pitch_um);
        let k0 = 2.0 * PI / w;
        let substrate = UniformModes::new(media.substrate, &kx, &ky);
        let substrate_v_inv = substrate.v_inv(&kx, &ky);
        let surround = UniformModes::new(media.surround, &kx, &ky);
        let surround_v = surround.v(&kx, &ky);
        let cap = UniformModes::new(media.cap, &kx, &ky);
        let cap_v_inv = cap.v_inv(&kx, &ky);
        let exit = UniformModes::new(media.exit, &kx, &ky);
        let x_cap = phases(&doubled(&cap.q), k0 * g.cap_thickness_um);
        let right = SMatrix::interface(&cap_v_inv, None, &exit.v(&kx, &ky)).after_propagate(&x_cap);
        let normal = (options.factorisation == Factorisation::NormalVector).then(|| {
            Arc::new(NormalMatrices::new(
                &normal_vector::radial(options.harmonics),
                &harmonics,
            ))
        });
        Ok(Plan {
            geometry,
            media,
            incidence,
            options,
            harmonics,
            kx,
            ky,
            k0,
            substrate,
            substrate_v_inv,
            surround,
            surround_v,
            cap_v_inv,
            exit,
            right,
            normal,
        })
    }

    /// The harmonic set.
    pub fn harmonics(&self) -> &Harmonics {
        &self.harmonics
    }

    /// Solve with `pattern` in the patterned layer.
    pub fn solve(&self, pattern: Pattern) -> Result<RcwaResult> {
        let n = self.options.harmonics;
        let a = self.geometry.pitch_um;
        let m = self.harmonics.len();
        let (pe, se) = (self.media.post, self.media.surround);
        let table = |inside: c64, outside: c64| -> Result<Option<CoefficientTable>> {
            Ok(match pattern {
                Pattern::Uniform => None,
                Pattern::Disc { diameter_um } => {
                    if !(diameter_um.is_finite() && diameter_um > 0.0 && diameter_um < a) {
                        return Err(bad(
                            "diameter_um",
                            format!("{diameter_um} must be > 0 and < pitch {a}"),
                        ));
                    }
                    Some(fourier::disc(n, a, 0.5 * diameter_um, inside, outside))
                }
                Pattern::Stripe { width_um } => {
                    if !(width_um.is_finite() && width_um > 0.0 && width_um < a) {
                        return Err(bad(
                            "width_um",
                            format!("{width_um} must be > 0 and < pitch {a}"),
                        ));
                    }
                    Some(fourier::stripe(n, a, width_um, inside, outside))
                }
            })
        };
        let eps_table = table(pe, se)?;
        let (w, v, q) = match eps_table {
            None => (None, self.surround_v.clone(), doubled(&self.surround.q)),
            Some(t) => {
                let nv = self.options.factorisation == Factorisation::NormalVector;
                let stripe_normal;
                let normal = match pattern {
                    Pattern::Stripe { .. } if nv => {
                        stripe_normal =
                            NormalMatrices::new(&normal_vector::along_x(n), &self.harmonics);
                        Some(&stripe_normal)
                    }
                    _ => self.normal.as_deref(),
                };
                let inv_eps = if nv {
                    table(pe.inv(), se.inv())?.map(|t| t.toeplitz(&self.harmonics))
                } else {
                    None
                };
                let lf = LayerFourier {
                    eps: t.toeplitz(&self.harmonics),
                    inv_eps,
                    normal,
                };
                let modes = patterned_modes(&lf, &self.kx, &self.ky, self.options.factorisation)?;
                (Some(modes.w), modes.v, modes.q)
            }
        };
        let x = phases(&q, self.k0 * self.geometry.layer_thickness_um);
        let left = SMatrix::interface(&self.substrate_v_inv, w.as_ref(), &v).then_propagate(&x);
        let mid = SMatrix::interface(&self.cap_v_inv, w.as_ref(), &v).swapped();
        let total = left.star(&mid).star(&self.right);
        Ok(self.outcome(&total, m))
    }

    fn outcome(&self, s: &SMatrix, m: usize) -> RcwaResult {
        let z = self.harmonics.zero();
        let (phi, kx, ky) = (self.incidence.phi_rad, &self.kx, &self.ky);
        let (sp, cp) = phi.sin_cos();
        let n_sub = self.media.substrate.sqrt();
        let q_in = self.substrate.q[z];
        let cos_in = q_in / n_sub;
        let n_exit = self.media.exit.sqrt();
        let cos_out = self.exit.q[z] / n_exit;
        let flux = |ex: c64, ey: c64, x: f64, y: f64, q: c64| -> f64 {
            if q.re <= 0.0 {
                return 0.0;
            }
            let ez = (ex * x + ey * y) / q;
            (ex.norm_sqr() + ey.norm_sqr() + ez.norm_sqr()) * q.re / q_in.re
        };
        let pol = |ex_in: c64, ey_in: c64, tm: bool| -> PolarisationResult {
            let col = |mat: &Mat<c64>, i: usize| mat[(i, z)] * ex_in + mat[(i, m + z)] * ey_in;
            let mut transmitted = vec![0.0; m];
            let mut reflected = vec![0.0; m];
            for j in 0..m {
                let (tx, ty) = (col(&s.s21, j), col(&s.s21, m + j));
                transmitted[j] = flux(tx, ty, kx[j], ky[j], self.exit.q[j]);
                let (rx, ry) = (col(&s.s11, j), col(&s.s11, m + j));
                reflected[j] = flux(rx, ry, kx[j], ky[j], self.substrate.q[j]);
            }
            let (tx, ty) = (col(&s.s21, z), col(&s.s21, m + z));
            let (rx, ry) = (col(&s.s11, z), col(&s.s11, m + z));
            let (t0, r0) = if tm {
                ((tx * cp + ty * sp) / cos_out, -(rx * cp + ry * sp) / cos_in)
            } else {
                (-tx * sp + ty * cp, -rx * sp + ry * cp)
            };
            // Tangential-field basis: the unit tangential vector of this polarisation.
            let (ux, uy) = if tm { (cp, sp) } else { (-sp, cp) };
            let along = |a: c64, b: c64| a * ux + b * uy;
            let t0_tangential = along(tx, ty) / if tm { cos_in } else { c64::new(1.0, 0.0) };
            let back = |i: usize| s.s22[(i, z)] * ux + s.s22[(i, m + z)] * uy;
            let r0_exit_tangential = along(back(z), back(m + z));
            PolarisationResult {
                t0,
                r0,
                t0_tangential,
                r0_exit_tangential,
                transmitted,
                reflected,
            }
        };
        let te = pol(c64::new(-sp, 0.0), c64::new(cp, 0.0), false);
        let tm = pol(cos_in * cp, cos_in * sp, true);
        RcwaResult {
            orders: self.harmonics.orders.clone(),
            zero: z,
            te,
            tm,
        }
    }
}

/// The 2M mode constants of a uniform medium (`Ex` and `Ey` blocks share `q`).
fn doubled(q: &[c64]) -> Vec<c64> {
    q.iter().chain(q.iter()).copied().collect()
}

/// `exp(i q k0 d)` for each mode.
fn phases(q: &[c64], k0d: f64) -> Vec<c64> {
    q.iter()
        .map(|&qq| (c64::new(0.0, k0d) * qq).exp())
        .collect()
}
