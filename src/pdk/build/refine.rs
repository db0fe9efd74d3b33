//! Harmonics chosen per table entry: every (post, wavelength, angle) entry of the post-layer
//! table climbs a ladder of harmonic counts (for example 5, 7, 9) until two successive counts
//! give composed responses (post layer plus cover film, leaving at the incident direction, as
//! the library's `table`) within [`TOL_PHASE_RAD`] and [`TOL_TRANSMISSION`] of each other, TE
//! and TM both (the Cauchy test). The entry keeps the solve at the higher of the two counts;
//! an entry still apart at the top of the ladder keeps the top solve and is counted as not
//! converged (its difference is in the map).
//!
//! Cost: an N = 7 solve takes about 8x an N = 5 solve and N = 9 about 3.5x an N = 7 one, so
//! only the entries that need the next count pay for it.

use super::cell::CellModel;
use super::select::wrap;
use super::tables::{compose, film, solve_layer_entries, LayerRaw};
use crate::error::Result;
use crate::pdk::TableConvergence;
use crate::progress::Progress;
use crate::rcwa::{Factorisation, RcwaOptions};
use faer::c64;

/// Phase tolerance of the Cauchy test (rad), applied where both `|t| > 0.05`.
pub const TOL_PHASE_RAD: f64 = 0.02;
/// Power-transmission tolerance of the Cauchy test.
pub const TOL_TRANSMISSION: f64 = 0.01;
/// Below this `|t|` the phase is not compared (it is meaningless where no light passes).
pub const PHASE_FLOOR: f64 = 0.05;

/// `[|dphase|, |dT|]` between two composed amplitudes.
pub fn difference(x: c64, y: c64) -> [f64; 2] {
    let dt = (x.norm_sqr() - y.norm_sqr()).abs();
    let dp = if x.norm() > PHASE_FLOOR && y.norm() > PHASE_FLOOR {
        wrap((x * y.conj()).arg()).abs()
    } else {
        0.0
    };
    [dp, dt]
}

/// Within both tolerances, TE and TM.
pub fn within(e: &[[f64; 2]; 2]) -> bool {
    e.iter()
        .all(|p| p[0] <= TOL_PHASE_RAD && p[1] <= TOL_TRANSMISSION)
}

/// Climb `rungs` (strictly ascending, above the count `base` was solved at) from the table
/// `base`: returns the refined table and its convergence map (`[post][wavelength][angle]`).
/// With no rungs the table is returned as it is, every entry at `base_harmonics` with a zero
/// difference and `converged = false` (nothing was tested).
#[allow(clippy::too_many_arguments)]
pub fn climb(
    model: &CellModel,
    diameters_um: &[f64],
    wavelengths_um: &[f64],
    angles_deg: &[f64],
    base: LayerRaw,
    base_harmonics: usize,
    rungs: &[usize],
    progress: &Progress,
) -> Result<(LayerRaw, TableConvergence)> {
    let (np, nw, na) = (diameters_um.len(), wavelengths_um.len(), angles_deg.len());
    let films: Vec<_> = wavelengths_um
        .iter()
        .map(|&w| film(model, w))
        .collect::<Result<_>>()?;
    let composed = |t: &LayerRaw, p: usize, w: usize, a: usize| -> [c64; 2] {
        let f = &films[w];
        let s = f.n_cover * angles_deg[a].to_radians().sin();
        [
            compose(f, t.t_te[p][w][a], angles_deg[a], t.r_te[p][w][a], s, false),
            compose(f, t.t_tm[p][w][a], angles_deg[a], t.r_tm[p][w][a], s, true),
        ]
    };
    let mut table = base;
    let mut harmonics = vec![vec![vec![base_harmonics; na]; nw]; np];
    let mut cauchy = vec![vec![vec![[[0.0; 2]; 2]; na]; nw]; np];
    let mut open: Vec<(usize, usize, usize)> = (0..nw)
        .flat_map(|w| (0..na).flat_map(move |a| (0..np).map(move |p| (p, w, a))))
        .collect();
    let mut tested = false;
    for &n in rungs {
        if open.is_empty() {
            break;
        }
        tested = true;
        progress.set_message(&format!("tables N = {n}"));
        progress.inc_len(open.len() as u64);
        let opts = RcwaOptions {
            harmonics: n,
            factorisation: Factorisation::NormalVector,
        };
        let solved = solve_layer_entries(
            model,
            diameters_um,
            wavelengths_um,
            angles_deg,
            &open,
            opts,
            progress,
        )?;
        let mut still = Vec::new();
        for (&(p, w, a), v) in open.iter().zip(&solved) {
            let before = composed(&table, p, w, a);
            table.t_te[p][w][a] = v[0];
            table.t_tm[p][w][a] = v[1];
            table.r_te[p][w][a] = v[2];
            table.r_tm[p][w][a] = v[3];
            let after = composed(&table, p, w, a);
            let e = [
                difference(before[0], after[0]),
                difference(before[1], after[1]),
            ];
            harmonics[p][w][a] = n;
            cauchy[p][w][a] = e;
            if !within(&e) {
                still.push((p, w, a));
            }
        }
        open = still;
    }
    let entries = np * nw * na;
    let converged = if tested { entries - open.len() } else { 0 };
    Ok((
        table,
        TableConvergence {
            tolerance_phase_rad: TOL_PHASE_RAD,
            tolerance_transmission: TOL_TRANSMISSION,
            ladder: std::iter::once(base_harmonics)
                .chain(rungs.iter().copied())
                .collect(),
            entries,
            converged,
            harmonics,
            cauchy,
        },
    ))
}
