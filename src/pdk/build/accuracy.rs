//! The table's accuracy against a higher-order solve: for a library's posts at a set of
//! wavelengths and every table angle, the composed response (post layer plus cover film,
//! leaving at the incident direction, as the library's `table`) at the library's harmonic
//! count against the same at a higher count; per entry the phase difference (where both
//! `|t| > 0.05`) and the power-transmission difference, TE and TM.

use super::cell::CellModel;
use super::refine::{difference, TOL_PHASE_RAD, TOL_TRANSMISSION};
use super::tables::{compose, film, tabulate_layer};
use crate::error::Result;
use crate::progress::Progress;
use crate::rcwa::{Factorisation, RcwaOptions};
use faer::c64;

/// The map: `errors[wavelength][post][angle]` = `[TE, TM]` of `[|dphase| rad, |dT|]`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Accuracy {
    pub harmonics: usize,
    pub reference_harmonics: usize,
    pub wavelengths_um: Vec<f64>,
    pub angles_deg: Vec<f64>,
    pub diameters_um: Vec<f64>,
    pub errors: Vec<Vec<Vec<[[f64; 2]; 2]>>>,
    /// Entries (post, wavelength, angle, polarisation) within 0.02 rad and 0.01 in T.
    pub within_tolerance: usize,
    pub entries: usize,
    pub worst_phase_rad: f64,
    pub worst_transmission: f64,
}

/// Compute the map.
pub fn run(
    model: &CellModel,
    diameters_um: &[f64],
    wavelengths_um: &[f64],
    angles_deg: &[f64],
    harmonics: usize,
    reference_harmonics: usize,
    progress: &Progress,
) -> Result<Accuracy> {
    let opts = |n| RcwaOptions {
        harmonics: n,
        factorisation: Factorisation::NormalVector,
    };
    let lo = tabulate_layer(
        model,
        diameters_um,
        wavelengths_um,
        angles_deg,
        opts(harmonics),
        progress,
    )?;
    let hi = tabulate_layer(
        model,
        diameters_um,
        wavelengths_um,
        angles_deg,
        opts(reference_harmonics),
        progress,
    )?;
    let films: Vec<_> = wavelengths_um
        .iter()
        .map(|&w| film(model, w))
        .collect::<Result<_>>()?;
    let mut errors = Vec::new();
    let (mut ok, mut n, mut wp, mut wt) = (0, 0, 0.0f64, 0.0f64);
    for (w, f) in films.iter().enumerate() {
        let mut per_post = Vec::new();
        for p in 0..diameters_um.len() {
            let mut per_angle = Vec::new();
            for (a, &ang) in angles_deg.iter().enumerate() {
                let s = f.n_cover * ang.to_radians().sin();
                let e = |t: &super::tables::LayerRaw, tm: bool| -> c64 {
                    let (tt, rr) = if tm {
                        (t.t_tm[p][w][a], t.r_tm[p][w][a])
                    } else {
                        (t.t_te[p][w][a], t.r_te[p][w][a])
                    };
                    compose(f, tt, ang, rr, s, tm)
                };
                let mut pair = [[0.0; 2]; 2];
                for (i, tm) in [false, true].into_iter().enumerate() {
                    let [dp, dt] = difference(e(&lo, tm), e(&hi, tm));
                    pair[i] = [dp, dt];
                    n += 1;
                    if dp <= TOL_PHASE_RAD && dt <= TOL_TRANSMISSION {
                        ok += 1;
                    }
                    wp = wp.max(dp);
                    wt = wt.max(dt);
                }
                per_angle.push(pair);
            }
            per_post.push(per_angle);
        }
        errors.push(per_post);
    }
    Ok(Accuracy {
        harmonics,
        reference_harmonics,
        wavelengths_um: wavelengths_um.to_vec(),
        angles_deg: angles_deg.to_vec(),
        diameters_um: diameters_um.to_vec(),
        errors,
        within_tolerance: ok,
        entries: n,
        worst_phase_rad: wp,
        worst_transmission: wt,
    })
}
