//! The sensor step and the PSF: the field after the metasurface propagated through the air
//! gap, the cover glass and the gap to the pixels (layered transfer function, exp(+i k n d)
//! per layer; Fresnel losses at the cover glass and multiple reflections not modelled) by the
//! shifted band-limited ASM into a window centred on the predicted image point; the PSF is
//! the intensity in the +-b region of that window, which the band limit keeps free of
//! wrapped light.

use super::propagate::{AsmPlan, AsmSpec, BandLimit, Grid, Layer, Method};
use crate::error::{Error, Result};
use num_complex::Complex64;
use rustfft::FftPlanner;

/// A planned metasurface-to-pixels propagation.
#[derive(Debug)]
pub struct SensorStep {
    pub plan: AsmPlan,
    pub input: Grid,
    pub output: Grid,
    /// Half-width of the clean output region (um).
    pub b_um: f64,
}

impl SensorStep {
    /// Plan: input window `input`, output window of the same grid centred on `centre_um`
    /// (x, y on the sensor), source half-width `a`, clean region half-width `b`; `cell_um`: the
    /// samples are cells (the cell factor is in the transfer function).
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        input: Grid,
        centre_um: [f64; 2],
        wavelength_um: f64,
        layers: Vec<Layer>,
        a_um: f64,
        b_um: f64,
        cell_um: Option<super::propagate::asm::Cells>,
        planner: &mut FftPlanner<f64>,
    ) -> Result<Self> {
        let output = Grid {
            cx_um: centre_um[0],
            cy_um: centre_um[1],
            ..input
        };
        let half = input.width_um() - a_um - b_um;
        if half <= 0.0 {
            return Err(Error::numerical(
                "backsim",
                "sensor window smaller than the metasurface region plus the PSF window",
            ));
        }
        let plan = AsmPlan::new(
            AsmSpec {
                grid: input,
                wavelength_um,
                layers,
                method: Method::BandLimited(BandLimit {
                    offset_um: [output.cx_um - input.cx_um, output.cy_um - input.cy_um],
                    half_range_um: [half, half],
                }),
                alias_tolerance: 0.0,
                cell_um,
            },
            planner,
        )?;
        Ok(SensorStep {
            plan,
            input,
            output,
            b_um,
        })
    }
}

/// A PSF: intensity on an m x m grid (row-major `[y][x]`) of `pitch_um`, centred on
/// `(cx_um, cy_um)` in sensor coordinates. Units: |u|^2 of a unit-amplitude incident wave.
#[derive(Debug, Clone, PartialEq)]
pub struct Psf {
    pub m: usize,
    pub pitch_um: f64,
    pub cx_um: f64,
    pub cy_um: f64,
    pub intensity: Vec<f64>,
}

impl Psf {
    /// x of column i.
    pub fn x(&self, i: usize) -> f64 {
        self.cx_um + (i as f64 - (self.m / 2) as f64) * self.pitch_um
    }
    /// y of row j.
    pub fn y(&self, j: usize) -> f64 {
        self.cy_um + (j as f64 - (self.m / 2) as f64) * self.pitch_um
    }
    /// Total power in the window (sum I p^2).
    pub fn power(&self) -> f64 {
        self.intensity.iter().sum::<f64>() * self.pitch_um * self.pitch_um
    }

    /// The +-`b_um` region around the centre of `grid` from a field on it, accumulated into
    /// `acc` with weight `w` (call once per polarisation).
    pub fn accumulate(grid: &Grid, field: &[Complex64], b_um: f64, w: f64, acc: &mut Option<Psf>) {
        Self::accumulate_every(grid, field, b_um, 1, w, acc);
    }

    /// As [`Psf::accumulate`], keeping every `stride`-th sample from the centre (the PSF pitch
    /// is `stride` x the grid's): the sub-cell model's fine grid read at the lattice pitch the
    /// other models' PSFs have.
    pub fn accumulate_every(
        grid: &Grid,
        field: &[Complex64],
        b_um: f64,
        stride: usize,
        w: f64,
        acc: &mut Option<Psf>,
    ) {
        let pitch = grid.pitch_um * stride as f64;
        let k = (b_um / pitch).floor() as usize;
        let m = 2 * k + 1;
        let n = grid.n;
        let c = n / 2;
        let psf = acc.get_or_insert_with(|| Psf {
            m,
            pitch_um: pitch,
            cx_um: grid.cx_um,
            cy_um: grid.cy_um,
            intensity: vec![0.0; m * m],
        });
        for jj in 0..m {
            let j = c + stride * jj - stride * k;
            for ii in 0..m {
                let i = c + stride * ii - stride * k;
                psf.intensity[jj * m + ii] += w * field[j * n + i].norm_sqr();
            }
        }
    }
}
