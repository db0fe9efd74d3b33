//! Registration of lateral colour: the capture as the lens would have given it had every
//! kept wavelength landed where the reference wavelength does, so that one shift-invariant
//! kernel per wavelength (the global `wiener`) can follow it.
//!
//! Per pixel the channels mix the wavelengths' images by their responses, y_c = sum_l
//! R_cl u_l with R_cl = `Spectral::resp[c]` (`render::model`), and u_l = B_l W_l g_l is
//! wavelength l's blurred image carried by its lateral-colour warp W_l. The registration
//! takes the wavelengths apart, u = R^+ y (exact where R has full column rank: three kept
//! wavelengths, each dominant in one channel, as on the reference lens), carries each back
//! to the reference geometry by the inverse warp, v_l = W_l^-1 u_l (a normalised splat: the
//! landing pixel p, whose source sits at q_l(p) on the reference grid, gives u_l(p) / J_l(p)
//! to the bilinear taps of q_l(p)), and mixes them again, y'_c = sum_l R_cl v_l. The blur
//! is taken through the warp unchanged (W^-1 B W = B up to the local magnification's change
//! of the kernel's scale, below 1 % over the reference lens's field); where a reference
//! pixel gets under half a tap's weight (the rim) it keeps its unregistered value.

use crate::render::model::Model;
use nalgebra::DMatrix;

/// What registration did.
#[derive(Debug, Clone, PartialEq)]
pub struct Registered {
    /// The registered channels (DN, the capture's layout).
    pub y: [Vec<f64>; 3],
    /// The condition number of the channels' responses to the kept wavelengths (the noise
    /// gain of taking the wavelengths apart); infinite where fewer than all can be told apart
    /// (then `exact` is false, and that is what a caller reports, not this number).
    pub condition: f64,
    /// Whether R^+ R = I: every kept wavelength recovered exactly (at most three, full rank).
    pub exact: bool,
}

/// Register the channels `y` (DN, `n x n` each) of a capture under `model`.
pub fn register(model: &Model, y: &[Vec<f64>]) -> Registered {
    let n = model.pixels;
    let nn = n * n;
    let l = model.spectral.len();
    let r = DMatrix::from_fn(3, l, |c, k| model.spectral[k].resp[c]);
    let svd = r.clone().svd(false, false);
    let (smax, smin) = (
        svd.singular_values.max(),
        if l <= 3 {
            svd.singular_values.min()
        } else {
            0.0
        },
    );
    let condition = if smin > 0.0 {
        smax / smin
    } else {
        f64::INFINITY
    };
    let Ok(pinv) = r
        .clone()
        .pseudo_inverse(1e-12 * smax.max(f64::MIN_POSITIVE))
    else {
        return Registered {
            y: [y[0].clone(), y[1].clone(), y[2].clone()],
            condition: f64::INFINITY,
            exact: false,
        };
    };
    let exact =
        l <= 3 && condition.is_finite() && (&pinv * &r - DMatrix::identity(l, l)).amax() < 1e-9;
    let mut out = [vec![0.0; nn], vec![0.0; nn], vec![0.0; nn]];
    for (k, sp) in model.spectral.iter().enumerate() {
        // u_k = (R^+ y)_k per pixel, divided by the warp's Jacobian, splat to the reference
        // grid (warp_adjoint multiplies by J once more: hence / J^2), normalised by the taps.
        let mut num = vec![0.0; nn];
        let mut one = vec![0.0; nn];
        let mut u = vec![0.0; nn];
        for p in 0..nn {
            let j = sp.warp[p].2;
            u[p] = (0..3).map(|c| pinv[(k, c)] * y[c][p]).sum::<f64>();
            if j.is_finite() && j > 0.0 {
                num[p] = u[p] / (j * j);
                one[p] = 1.0 / j;
            }
        }
        let num = sp.warp_adjoint(&num, n);
        let den = sp.warp_adjoint(&one, n);
        for q in 0..nn {
            let v = if den[q] >= 0.5 { num[q] / den[q] } else { u[q] };
            for (c, o) in out.iter_mut().enumerate() {
                o[q] += r[(c, k)] * v;
            }
        }
    }
    // What R^+ cannot reach (the part of y outside R's column space: none when R has rank
    // three) is kept as it was.
    let proj = &r * &pinv;
    for q in 0..nn {
        for c in 0..3 {
            let back: f64 = (0..3).map(|d| proj[(c, d)] * y[d][q]).sum();
            out[c][q] += y[c][q] - back;
        }
    }
    Registered {
        y: out,
        condition,
        exact,
    }
}
