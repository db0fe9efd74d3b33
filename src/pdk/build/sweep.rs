//! The diameter sweep at the design wavelength: the post layer alone, one plan per angle, one
//! solve per diameter, in parallel; amplitudes composed with the cover film (`pdk::exit`)
//! leaving at normal (this lens sends the light towards the axis: the chief ray leaves the
//! cover within |s| < 0.1 at every field).

use super::cell::CellModel;
use super::tables::{compose, film};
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

/// The sweep at every angle: `te[a][d]`, `tm[a][d]` composed amplitudes (leaving at normal).
#[derive(Debug, Clone, PartialEq)]
pub struct AngleSweep {
    pub angles_deg: Vec<f64>,
    pub te: Vec<Vec<c64>>,
    pub tm: Vec<Vec<c64>>,
    /// The post layer's raw tangential `t` (TE) and back reflection `r` (TE and TM) at normal
    /// incidence, per diameter (for the cover sweep, which recomposes at other thicknesses).
    pub t_normal: Vec<c64>,
    pub r_normal: Vec<[c64; 2]>,
    pub t_angle: Vec<Vec<[c64; 2]>>,
}

/// Sweep `diameters` at `wavelength_um` over `angles_deg` (the first must be 0): the normal
/// incidence points (phase unwrapped along the sweep) and the angle sweep.
pub fn sweep(
    model: &CellModel,
    wavelength_um: f64,
    diameters: &[f64],
    angles_deg: &[f64],
    options: RcwaOptions,
    progress: &Progress,
) -> Result<(Vec<SweepPoint>, AngleSweep)> {
    let f = film(model, wavelength_um)?;
    // raw[a][d] = (t_te, t_tm, r_te, r_tm)
    let raw: Vec<Vec<[c64; 4]>> = angles_deg
        .iter()
        .map(|&a| {
            let plan = model.layer_plan(wavelength_um, a, options)?;
            diameters
                .par_iter()
                .map(|&d| {
                    let r = plan.solve(Pattern::Disc { diameter_um: d })?;
                    progress.inc(1);
                    Ok([
                        r.te.t0_tangential,
                        r.tm.t0_tangential,
                        r.te.r0_exit_tangential,
                        r.tm.r0_exit_tangential,
                    ])
                })
                .collect::<Result<Vec<_>>>()
        })
        .collect::<Result<_>>()?;
    let r_normal: Vec<[c64; 2]> = raw[0].iter().map(|v| [v[2], v[3]]).collect();
    let comp = |a: usize, tm: bool| -> Vec<c64> {
        raw[a]
            .iter()
            .zip(&r_normal)
            .map(|(v, r)| {
                let (t, rr) = if tm { (v[1], r[1]) } else { (v[0], r[0]) };
                compose(&f, t, angles_deg[a], rr, 0.0, tm)
            })
            .collect()
    };
    let ang = AngleSweep {
        angles_deg: angles_deg.to_vec(),
        te: (0..angles_deg.len()).map(|a| comp(a, false)).collect(),
        tm: (0..angles_deg.len()).map(|a| comp(a, true)).collect(),
        t_normal: raw[0].iter().map(|v| v[0]).collect(),
        r_normal: r_normal.clone(),
        t_angle: raw
            .iter()
            .map(|row| row.iter().map(|v| [v[0], v[1]]).collect())
            .collect(),
    };
    let mut out = Vec::with_capacity(diameters.len());
    let mut prev: Option<f64> = None;
    for (&d, &a) in diameters.iter().zip(&ang.te[0]) {
        let mut p = a.arg();
        if let Some(q) = prev {
            p += (2.0 * std::f64::consts::PI) * ((q - p) / (2.0 * std::f64::consts::PI)).round();
        }
        prev = Some(p);
        out.push(SweepPoint {
            diameter_um: d,
            amplitude: a,
            transmission: a.norm_sqr(),
            phase_rad: p,
        });
    }
    Ok((out, ang))
}
