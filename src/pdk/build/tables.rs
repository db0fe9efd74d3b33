//! The response tables: every chosen post's zero-order amplitude against wavelength and
//! substrate incidence angle (plane of incidence x-z; TE has E along y, TM has E in the x-z
//! plane), both polarisations from one solve, in parallel over (wavelength, angle) pairs with
//! one plan per pair.

use super::cell::{power_amplitude, CellModel};
use crate::error::Result;
use crate::progress::Progress;
use crate::rcwa::{Pattern, RcwaOptions};
use faer::c64;
use rayon::prelude::*;

/// Raw (unreferenced) amplitudes `[post][wavelength][angle]` for TE and TM.
pub struct RawTables {
    pub te: Vec<Vec<Vec<c64>>>,
    pub tm: Vec<Vec<Vec<c64>>>,
}

/// Solve every post at every wavelength and angle.
pub fn tabulate(
    model: &CellModel,
    diameters: &[f64],
    wavelengths_um: &[f64],
    angles_deg: &[f64],
    options: RcwaOptions,
    progress: &Progress,
) -> Result<RawTables> {
    let pairs: Vec<(usize, usize)> = (0..wavelengths_um.len())
        .flat_map(|w| (0..angles_deg.len()).map(move |a| (w, a)))
        .collect();
    let solved: Vec<Vec<(c64, c64)>> = pairs
        .par_iter()
        .map(|&(w, a)| {
            let plan = model.plan(wavelengths_um[w], angles_deg[a], options)?;
            let row = diameters
                .iter()
                .map(|&d| {
                    let r = plan.solve(Pattern::Disc { diameter_um: d })?;
                    Ok((
                        power_amplitude(r.te.t0, r.t0_power(false)),
                        power_amplitude(r.tm.t0, r.t0_power(true)),
                    ))
                })
                .collect::<Result<Vec<_>>>()?;
            progress.inc(diameters.len() as u64);
            Ok(row)
        })
        .collect::<Result<_>>()?;
    let (nw, na) = (wavelengths_um.len(), angles_deg.len());
    let mut te = vec![vec![vec![c64::new(0.0, 0.0); na]; nw]; diameters.len()];
    let mut tm = te.clone();
    for (k, &(w, a)) in pairs.iter().enumerate() {
        for (p, &(s, t)) in solved[k].iter().enumerate() {
            te[p][w][a] = s;
            tm[p][w][a] = t;
        }
    }
    Ok(RawTables { te, tm })
}
