//! The field on the metasurface: a unit plane wave of field angle theta (transverse frequency
//! sin(theta) / lambda) clipped by the front aperture (area-weighted edge samples), propagated
//! through the substrate by the shifted band-limited ASM into a window that follows the
//! beam (centred on the lattice site nearest the chief ray's hit, d tan(theta_glass)).
//! Fresnel losses at the aperture face are not modelled (the PDK's transmission carries the
//! metasurface interfaces).

use super::propagate::{AsmPlan, AsmSpec, BandLimit, Grid, Layer, Method, Propagated};
use crate::error::{Error, Result};
use num_complex::Complex64;
use rayon::prelude::*;
use rustfft::FftPlanner;
use std::f64::consts::TAU;

/// Fill `out` (n x n on `grid`) with the clipped plane wave; returns its power.
pub fn aperture_field(
    grid: &Grid,
    radius_um: f64,
    sin_theta: f64,
    wavelength_um: f64,
    out: &mut [Complex64],
) -> f64 {
    let n = grid.n;
    let p = grid.pitch_um;
    const SS: usize = 8;
    out.par_chunks_mut(n).enumerate().for_each(|(j, row)| {
        let y = grid.y(j);
        for (i, v) in row.iter_mut().enumerate() {
            let x = grid.x(i);
            let r = x.hypot(y);
            // Area coverage of the pixel by the disc (supersampled near the edge).
            let cover = if r + p < radius_um {
                1.0
            } else if r - p > radius_um {
                0.0
            } else {
                let mut c = 0usize;
                for a in 0..SS {
                    for b in 0..SS {
                        let xx = x + p * ((a as f64 + 0.5) / SS as f64 - 0.5);
                        let yy = y + p * ((b as f64 + 0.5) / SS as f64 - 0.5);
                        if xx * xx + yy * yy <= radius_um * radius_um {
                            c += 1;
                        }
                    }
                }
                c as f64 / (SS * SS) as f64
            };
            *v = if cover > 0.0 {
                Complex64::from_polar(cover, TAU * sin_theta * x / wavelength_um)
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
