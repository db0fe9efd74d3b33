//! The diameter sweep at the design wavelength and normal incidence: one plan, one solve per
//! diameter, in parallel over diameters.

use super::cell::{power_amplitude, CellModel};
use crate::error::Result;
use crate::progress::Progress;
use crate::rcwa::{Pattern, RcwaOptions};
use faer::c64;
use rayon::prelude::*;

/// One sweep point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepPoint {
    pub diameter_um: f64,
    /// Zero-order amplitude with `|a|^2` = power transmission (TE = TM at normal incidence).
    pub amplitude: c64,
    pub transmission: f64,
    /// Phase unwrapped along the sweep (rad).
    pub phase_rad: f64,
}

/// Diameters `from_nm..=to_nm` in steps of `step_nm` (integers in nm, so the grid is exact).
pub fn diameters_um(from_nm: u32, to_nm: u32, step_nm: u32) -> Vec<f64> {
    (from_nm..=to_nm)
        .step_by(step_nm.max(1) as usize)
        .map(|d| d as f64 * 1e-3)
        .collect()
}

/// Sweep `diameters` at `wavelength_um`, normal incidence.
pub fn sweep(
    model: &CellModel,
    wavelength_um: f64,
    diameters: &[f64],
    options: RcwaOptions,
    progress: &Progress,
) -> Result<Vec<SweepPoint>> {
    let plan = model.plan(wavelength_um, 0.0, options)?;
    let raw: Vec<(f64, c64, f64)> = diameters
        .par_iter()
        .map(|&d| {
            let r = plan.solve(Pattern::Disc { diameter_um: d })?;
            progress.inc(1);
            let t = r.t0_power(false);
            Ok((d, power_amplitude(r.te.t0, t), t))
        })
        .collect::<Result<_>>()?;
    let mut out = Vec::with_capacity(raw.len());
    let mut prev: Option<f64> = None;
    for (d, a, t) in raw {
        let mut p = a.arg();
        if let Some(q) = prev {
            p += (2.0 * std::f64::consts::PI) * ((q - p) / (2.0 * std::f64::consts::PI)).round();
        }
        prev = Some(p);
        out.push(SweepPoint {
            diameter_um: d,
            amplitude: a,
            transmission: t,
            phase_rad: p,
        });
    }
    Ok(out)
}
