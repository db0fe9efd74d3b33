//! Eigenmodes of one z-invariant layer in the tangential-field basis `[Ex; Ey]` (order-major
//! blocks of M). A uniform layer is analytic (plane waves, `W = I`, `V` made of 2x2 blocks of
//! diagonals); a patterned layer solves the non-Hermitian eigenproblem `Omega^2 = P Q` with faer.
//!
//! With `exp(-i omega t)`, `h = Z0 H`, lengths scaled by `k0` and fields `exp(i q z)`:
//! `d/dz [Ex; Ey] = i P [hx; hy]`, `d/dz [hx; hy] = i Q [Ex; Ey]`,
//! `P = [[Kx E^-1 Ky, I - Kx E^-1 Kx], [Ky E^-1 Ky - I, -Ky E^-1 Kx]]` (Laurent's rule for the
//! z-component, which is tangential to the post walls) and
//! `Q = [[-Kx Ky - Eyx, Kx^2 - Eyy], [Exx - Ky^2, Ky Kx + Exy]]`, where `[[Exx, Exy],[Eyx, Eyy]]`
//! maps in-plane E to D: plain Laurent `E I`, or the normal-vector rule
//! `E - (Delta N + N Delta) / 2`, `Delta = [eps] - [1/eps]^-1`, `N = [n n^T]`.

use super::normal_vector::NormalField;
use super::Factorisation;
use crate::error::{Error, Result};
use faer::linalg::solvers::DenseSolveCore;
use faer::{c64, Mat};

/// Choose the branch of `q = sqrt(q2)` that travels or decays towards +z (`Im q > 0`, or
/// `q > 0` when real to rounding).
#[inline]
pub fn forward_sqrt(q2: c64) -> c64 {
    let mut q = q2.sqrt();
    if q.im < -1e-12 * q.norm() {
        q = -q;
    }
    if q.norm() < 1e-14 {
        // Grazing (Rayleigh) order: keep it invertible.
        q = c64::new(0.0, 1e-14);
    }
    q
}

/// A uniform layer of permittivity `eps`: `q_j = sqrt(eps - kx_j^2 - ky_j^2)`.
#[derive(Debug, Clone)]
pub struct UniformModes {
    pub eps: c64,
    pub q: Vec<c64>,
}

impl UniformModes {
    pub fn new(eps: c64, kx: &[f64], ky: &[f64]) -> Self {
        let q = kx
            .iter()
            .zip(ky)
            .map(|(&x, &y)| forward_sqrt(eps - x * x - y * y))
            .collect();
        UniformModes { eps, q }
    }

    /// `V = Q q^-1` as a dense 2M x 2M matrix.
    pub fn v(&self, kx: &[f64], ky: &[f64]) -> Mat<c64> {
        let m = self.q.len();
        let mut v = Mat::zeros(2 * m, 2 * m);
        for j in 0..m {
            let (x, y, q, e) = (kx[j], ky[j], self.q[j], self.eps);
            v[(j, j)] = c64::new(-x * y, 0.0) / q;
            v[(j, m + j)] = (x * x - e) / q;
            v[(m + j, j)] = (e - y * y) / q;
            v[(m + j, m + j)] = c64::new(x * y, 0.0) / q;
        }
        v
    }

    /// `V^-1 = adj(Q) / (eps q)` as a dense 2M x 2M matrix.
    pub fn v_inv(&self, kx: &[f64], ky: &[f64]) -> Mat<c64> {
        let m = self.q.len();
        let mut v = Mat::zeros(2 * m, 2 * m);
        for j in 0..m {
            let (x, y, q, e) = (kx[j], ky[j], self.q[j], self.eps);
            let s = (e * q).inv();
            v[(j, j)] = s * (x * y);
            v[(j, m + j)] = (e - x * x) * s;
            v[(m + j, j)] = (y * y - e) * s;
            v[(m + j, m + j)] = s * (-x * y);
        }
        v
    }
}

/// Modes of a patterned layer: `E = W (exp(i q z) c+ + exp(-i q (z - d)) c-)`,
/// `h = V (... c+ - ... c-)`, `V = Q W q^-1`.
#[derive(Debug, Clone)]
pub struct PatternedModes {
    pub w: Mat<c64>,
    pub v: Mat<c64>,
    pub q: Vec<c64>,
}

/// The Toeplitz matrices a patterned layer needs: `[eps]`, and for the normal-vector rule
/// `[1/eps]` and the normal field.
pub struct LayerFourier<'a> {
    pub eps: Mat<c64>,
    pub inv_eps: Option<Mat<c64>>,
    pub normal: Option<&'a NormalMatrices>,
}

/// Toeplitz matrices of the normal field (geometry independent, built once per plan).
#[derive(Debug, Clone)]
pub struct NormalMatrices {
    pub nxx: Mat<c64>,
    pub nxy: Mat<c64>,
    pub nyy: Mat<c64>,
}

impl NormalMatrices {
    pub fn new(f: &NormalField, h: &super::harmonics::Harmonics) -> Self {
        NormalMatrices {
            nxx: f.nxx.toeplitz(h),
            nxy: f.nxy.toeplitz(h),
            nyy: f.nyy.toeplitz(h),
        }
    }
}

/// Solve the eigenproblem of a patterned layer.
pub fn patterned_modes(
    lf: &LayerFourier<'_>,
    kx: &[f64],
    ky: &[f64],
    factorisation: Factorisation,
) -> Result<PatternedModes> {
    let m = kx.len();
    let e = &lf.eps;
    let einv = e.partial_piv_lu().inverse();
    // In-plane permittivity blocks.
    let (exx, exy, eyy) = match (factorisation, &lf.inv_eps, lf.normal) {
        (Factorisation::NormalVector, Some(ie), Some(n)) => {
            let delta = e - ie.partial_piv_lu().inverse();
            // Symmetrised product (Delta N + N Delta) / 2: Hermitian for lossless media, so
            // the truncated problem conserves energy exactly.
            let half = faer::Scale(c64::new(0.5, 0.0));
            let sym = |nm: &Mat<c64>| (&delta * nm + nm * &delta) * half;
            let exx = e - sym(&n.nxx);
            let exy = -sym(&n.nxy);
            let eyy = e - sym(&n.nyy);
            (exx, exy, eyy)
        }
        _ => (e.clone(), Mat::zeros(m, m), e.clone()),
    };
    let c = |v: f64| c64::new(v, 0.0);
    let mut p = Mat::<c64>::zeros(2 * m, 2 * m);
    let mut q = Mat::<c64>::zeros(2 * m, 2 * m);
    for j in 0..m {
        for i in 0..m {
            let a = einv[(i, j)];
            p[(i, j)] = a * (kx[i] * ky[j]);
            p[(i, m + j)] = -a * (kx[i] * kx[j]);
            p[(m + i, j)] = a * (ky[i] * ky[j]);
            p[(m + i, m + j)] = -a * (ky[i] * kx[j]);
            q[(i, j)] = -exy[(i, j)]; // Eyx = Exy (symmetric tensor)
            q[(i, m + j)] = -eyy[(i, j)];
            q[(m + i, j)] = exx[(i, j)];
            q[(m + i, m + j)] = exy[(i, j)];
        }
        p[(j, m + j)] += c(1.0);
        p[(m + j, j)] -= c(1.0);
        q[(j, j)] -= c(kx[j] * ky[j]);
        q[(j, m + j)] += c(kx[j] * kx[j]);
        q[(m + j, j)] -= c(ky[j] * ky[j]);
        q[(m + j, m + j)] += c(ky[j] * kx[j]);
    }
    let omega2 = &p * &q;
    let evd = omega2
        .eigen()
        .map_err(|e| Error::numerical("rcwa", format!("eigendecomposition failed: {e:?}")))?;
    let w = evd.U().to_owned();
    let s = evd.S();
    let qs: Vec<c64> = (0..2 * m)
        .map(|i| forward_sqrt(s.column_vector()[i]))
        .collect();
    let mut v = &q * &w;
    for (jcol, qj) in qs.iter().enumerate() {
        let inv = qj.inv();
        for i in 0..2 * m {
            v[(i, jcol)] *= inv;
        }
    }
    Ok(PatternedModes { w, v, q: qs })
}
