//! The cover sweep: the lens's mean zero-order transmission against the SiO2 thickness above
//! the posts. The post layer's own response does not depend on the cover, so one angle sweep
//! of the layer recomposed with films of every thickness (`pdk::exit`) gives the whole curve
//! without another RCWA solve. At each thickness the seven posts are chosen again by the
//! build's rule (the film changes their amplitudes and relative phases); the figure is the
//! weighted mean over the incidence angles the lens sees (`[selection]` weights) of the
//! chosen posts' power transmission (TE and TM averaged), light leaving at normal.

use super::cell::CellModel;
use super::select::select;
use super::sweep::{AngleSweep, SweepPoint};
use super::tables::{compose, film};
use crate::error::Result;
use faer::c64;

/// One point of the sweep.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct CoverPoint {
    pub cover_above_posts_um: f64,
    /// Angle-weighted mean T of the posts chosen at this thickness.
    pub mean_transmission_reselected: f64,
    /// Angle-weighted mean T of the library's own posts (chosen at the library's thickness).
    pub mean_transmission_fixed_posts: f64,
    /// Mean T at normal incidence of the posts chosen at this thickness.
    pub mean_transmission_normal: f64,
    /// Diameters chosen at this thickness (nm).
    pub diameters_nm: Vec<f64>,
}

/// What the sweep needs of a build.
pub struct CoverInputs<'a> {
    pub model: &'a CellModel,
    pub wavelength_um: f64,
    pub sweep: &'a [SweepPoint],
    pub angles: &'a AngleSweep,
    pub weights: &'a [f64],
    /// Sweep indices of the library's posts.
    pub fixed: Vec<usize>,
    /// `select`'s bounds: min and max diameter (um), fabrication-error steps, step (nm).
    pub selection: (f64, f64, usize, f64),
}

/// The sweep over `thicknesses_um`.
pub fn sweep(inp: &CoverInputs, thicknesses_um: &[f64]) -> Result<Vec<CoverPoint>> {
    let a = inp.angles;
    let model = inp.model;
    let wl = inp.wavelength_um;
    let wsum: f64 = inp.weights.iter().sum();
    let fixed = &inp.fixed;
    let (min_d, max_d, fab_steps, step_nm) = inp.selection;
    thicknesses_um
        .iter()
        .map(|&h| {
            let mut m = model.clone();
            m.cell.cover_thickness_um = m.cell.post_height_um + h;
            let f = film(&m, wl)?;
            let amp = |ai: usize, d: usize, tm: bool| -> c64 {
                let t = a.t_angle[ai][d][tm as usize];
                compose(&f, t, a.angles_deg[ai], a.r_normal[d][tm as usize], 0.0, tm)
            };
            let nd = a.t_normal.len();
            let re = AngleSweep {
                angles_deg: a.angles_deg.clone(),
                te: (0..a.angles_deg.len())
                    .map(|ai| (0..nd).map(|d| amp(ai, d, false)).collect())
                    .collect(),
                tm: (0..a.angles_deg.len())
                    .map(|ai| (0..nd).map(|d| amp(ai, d, true)).collect())
                    .collect(),
                t_normal: Vec::new(),
                r_normal: Vec::new(),
                t_angle: Vec::new(),
            };
            let pts: Vec<SweepPoint> = inp
                .sweep
                .iter()
                .zip(&re.te[0])
                .map(|(p, &z)| SweepPoint {
                    diameter_um: p.diameter_um,
                    amplitude: z,
                    transmission: z.norm_sqr(),
                    phase_rad: z.arg(),
                })
                .collect();
            let (_, chosen) = select(
                &pts,
                &re,
                inp.weights,
                fixed.len(),
                min_d,
                max_d,
                fab_steps,
                step_nm,
            )?;
            let mean_t = |idx: &[usize]| -> f64 {
                let mut acc = 0.0;
                for (ai, &w) in inp.weights.iter().enumerate() {
                    let t: f64 = idx
                        .iter()
                        .map(|&d| 0.5 * (re.te[ai][d].norm_sqr() + re.tm[ai][d].norm_sqr()))
                        .sum::<f64>()
                        / idx.len() as f64;
                    acc += w * t;
                }
                acc / wsum
            };
            let idx: Vec<usize> = chosen.iter().map(|c| c.index).collect();
            Ok(CoverPoint {
                cover_above_posts_um: h,
                mean_transmission_reselected: mean_t(&idx),
                mean_transmission_fixed_posts: mean_t(fixed),
                mean_transmission_normal: idx.iter().map(|&d| re.te[0][d].norm_sqr()).sum::<f64>()
                    / idx.len() as f64,
                diameters_nm: chosen
                    .iter()
                    .map(|c| (c.diameter_um * 1000.0).round())
                    .collect(),
            })
        })
        .collect()
}
