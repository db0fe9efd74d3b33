//! The angular-spectrum plan: transfer function of a layer stack for one grid, wavelength and
//! output offset, built once and applied to many fields. `Method::BandLimited` drops the
//! components whose sampled transfer function would alias (see [`super::bandlimit`]);
//! `Method::Plain` keeps them, and [`AsmPlan::propagate`] refuses a field that puts more than
//! `alias_tolerance` of its power into them, naming the reason. `Method::PlainUnchecked`
//! exists only to demonstrate the aliasing in tests and the accuracy study.

use super::bandlimit::{walk, BandLimit};
use super::fft2::Fft2;
use super::shifted::transfer;
use super::{Grid, Layer};
use crate::error::{Error, Result};
use num_complex::Complex64;
use rayon::prelude::*;
use rustfft::FftPlanner;

/// How the transfer function is treated where it is undersampled.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Method {
    /// Band-limited (and shifted when the offset is non-zero).
    BandLimited(BandLimit),
    /// No band limit; refuse fields with power where the transfer function aliases.
    Plain { offset_um: [f64; 2] },
    /// No band limit and no check (demonstrations only).
    PlainUnchecked { offset_um: [f64; 2] },
}

impl Method {
    fn offset(&self) -> [f64; 2] {
        match self {
            Method::BandLimited(b) => b.offset_um,
            Method::Plain { offset_um } | Method::PlainUnchecked { offset_um } => *offset_um,
        }
    }
}

/// What a plan is built from.
#[derive(Debug, Clone, PartialEq)]
pub struct AsmSpec {
    pub grid: Grid,
    pub wavelength_um: f64,
    pub layers: Vec<Layer>,
    pub method: Method,
    /// Largest fraction of the input power allowed in aliased bins for `Method::Plain`.
    pub alias_tolerance: f64,
    /// The input samples are a lattice of cells, not points ([`Cells`]). `None`: point
    /// samples.
    pub cell_um: Option<Cells>,
}

/// A field made of square cells of side `side_um`, each a constant modulation of an incident
/// plane wave of spatial frequency `carrier_per_um` (cycles/um): a metasurface whose every post
/// multiplies its whole cell of the incident field by one transmission. Its spectrum is the
/// samples' times `cell_factor(side, f - carrier)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cells {
    pub side_um: f64,
    pub carrier_per_um: [f64; 2],
}

/// The zero-order share of a piecewise-constant lattice field: a field constant on square cells
/// of side `p` has, in the grid's band (|f| <= 1 / (2 p)), the samples' spectrum times
/// sinc(p fx) sinc(p fy) (normalised sinc, sin(pi x) / (pi x)); the rest of its power,
/// `1 - sinc^2(p fx) sinc^2(p fy)` of each bin, is in the replicas at f + (m, n) / p, the
/// lattice's higher orders. Exact by Parseval: the replicas' sinc^2 sum to one.
pub fn cell_factor(p_um: f64, fx: f64, fy: f64) -> f64 {
    let sinc = |x: f64| {
        if x.abs() < 1e-12 {
            1.0
        } else {
            (std::f64::consts::PI * x).sin() / (std::f64::consts::PI * x)
        }
    };
    sinc(p_um * fx) * sinc(p_um * fy)
}

/// Bin classes.
const KEPT: u8 = 0;
const ALIASED: u8 = 1;
const EVANESCENT: u8 = 2;

/// Power accounting of one propagation (scalar power `sum |u|^2 p^2`, see [`super::power`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Propagated {
    /// Power of the input field.
    pub power_in: f64,
    /// Power in components the transfer function keeps.
    pub power_kept: f64,
    /// Power in aliased components (dropped by the band limit; kept, wrongly, by plain ASM).
    pub power_aliased: f64,
    /// Power in evanescent components (dropped).
    pub power_evanescent: f64,
    /// Power in the lattice's higher orders (cell model only): beyond the grid's band, so
    /// evanescent in air wherever lambda > 2 p, and otherwise travelling at angles that miss
    /// the image; dropped.
    pub power_cell_orders: f64,
}

/// A planned propagation.
#[derive(Debug, Clone)]
pub struct AsmPlan {
    pub spec: AsmSpec,
    fft: Fft2,
    /// Transfer function, transposed natural order (`[kx * n + ky]`).
    h: Vec<Complex64>,
    class: Vec<u8>,
    /// The cell factor per axis (separable: factor(fx, fy) = x[kx] y[ky]); empty for point
    /// samples.
    cell_x: Vec<f64>,
    cell_y: Vec<f64>,
}

impl AsmPlan {
    /// Build the transfer function (rayon over kx).
    pub fn new(spec: AsmSpec, planner: &mut FftPlanner<f64>) -> Result<Self> {
        let g = spec.grid;
        if g.n < 2
            || g.pitch_um.is_nan()
            || g.pitch_um <= 0.0
            || spec.wavelength_um.is_nan()
            || spec.wavelength_um <= 0.0
        {
            return Err(Error::numerical(
                "backsim",
                format!("invalid propagation grid n={} pitch={}", g.n, g.pitch_um),
            ));
        }
        if spec
            .layers
            .iter()
            .any(|l| l.index.is_nan() || l.index <= 0.0 || l.thickness_um < 0.0)
        {
            return Err(Error::numerical("backsim", "invalid layer in propagation"));
        }
        let n = g.n;
        let fft = Fft2::new(n, planner);
        // Plain methods classify with Matsushima's rule (kernel within half the window)
        // around their offset, but keep the aliased components.
        let (limit, drop_aliased) = match spec.method {
            Method::BandLimited(b) => (b, true),
            _ => (BandLimit::matsushima(&g, spec.method.offset()), false),
        };
        let offset = limit.offset_um;
        let (cell_x, cell_y): (Vec<f64>, Vec<f64>) = match spec.cell_um {
            None => (Vec::new(), Vec::new()),
            Some(c) => (
                (0..n)
                    .map(|k| cell_factor(c.side_um, g.freq(k) - c.carrier_per_um[0], 0.0))
                    .collect(),
                (0..n)
                    .map(|k| cell_factor(c.side_um, 0.0, g.freq(k) - c.carrier_per_um[1]))
                    .collect(),
            ),
        };
        let mut h = vec![Complex64::new(0.0, 0.0); n * n];
        let mut class = vec![KEPT; n * n];
        h.par_chunks_mut(n)
            .zip(class.par_chunks_mut(n))
            .enumerate()
            .for_each(|(kx, (hrow, crow))| {
                let fx = g.freq(kx);
                for ky in 0..n {
                    let fy = g.freq(ky);
                    let Some(w) = walk(&spec.layers, spec.wavelength_um, fx, fy) else {
                        crow[ky] = EVANESCENT;
                        continue;
                    };
                    if !limit.admits(w) {
                        crow[ky] = ALIASED;
                        if drop_aliased {
                            continue;
                        }
                    }
                    hrow[ky] = transfer(&spec.layers, spec.wavelength_um, fx, fy, offset);
                    if !cell_x.is_empty() {
                        hrow[ky] *= cell_x[kx] * cell_y[ky];
                    }
                }
            });
        Ok(AsmPlan {
            spec,
            fft,
            h,
            class,
            cell_x,
            cell_y,
        })
    }

    /// The cell factor per axis (`factor(kx, ky) = x[kx] y[ky]`), `None` for point samples.
    pub fn cell_axes(&self) -> Option<(&[f64], &[f64])> {
        (!self.cell_x.is_empty()).then_some((&self.cell_x[..], &self.cell_y[..]))
    }

    /// Grid size.
    pub fn n(&self) -> usize {
        self.spec.grid.n
    }

    /// Forward FFT of `field` into the transposed spectrum `spec_t` (`field` clobbered).
    pub fn spectrum(&self, field: &mut [Complex64], spec_t: &mut [Complex64]) {
        self.fft.forward_t(field, spec_t);
    }

    /// Power accounting of a transposed spectrum (before the transfer function is applied).
    pub fn account(&self, spec_t: &[Complex64]) -> Propagated {
        let p2 = self.spec.grid.pitch_um.powi(2);
        let norm = p2 / (self.n() * self.n()) as f64;
        let n = self.n();
        // Each bin's power splits into its zero-order share (classified) and the cell's
        // higher orders (index 3).
        let sums = spec_t
            .par_chunks(n)
            .zip(self.class.par_chunks(n))
            .enumerate()
            .map(|(kx, (s, c))| {
                let mut acc = [0.0f64; 4];
                for (ky, (v, &k)) in s.iter().zip(c).enumerate() {
                    let p = v.norm_sqr();
                    let share = if self.cell_x.is_empty() {
                        1.0
                    } else {
                        (self.cell_x[kx] * self.cell_y[ky]).powi(2)
                    };
                    acc[k as usize] += p * share;
                    acc[3] += p * (1.0 - share);
                }
                acc
            })
            // Summed in row order, not by rayon's reduce tree (which follows work stealing), so
            // the same inputs give the same bytes.
            .collect::<Vec<_>>()
            .into_iter()
            .fold([0.0; 4], |a, b| {
                [a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3]]
            });
        Propagated {
            power_in: (sums[0] + sums[1] + sums[2] + sums[3]) * norm,
            power_kept: sums[0] * norm,
            power_aliased: sums[1] * norm,
            power_evanescent: sums[2] * norm,
            power_cell_orders: sums[3] * norm,
        }
    }

    /// Whether bin (kx, ky) is aliased: dropped by the band limit because its walk carries it
    /// beyond the output window's reach (the light `power_aliased` counts).
    pub fn is_aliased(&self, kx: usize, ky: usize) -> bool {
        self.class[kx * self.n() + ky] == ALIASED
    }

    /// Multiply a transposed spectrum by the transfer function.
    pub fn apply(&self, spec_t: &mut [Complex64]) {
        spec_t
            .par_iter_mut()
            .zip(self.h.par_iter())
            .for_each(|(s, h)| *s *= h);
    }

    /// Inverse FFT of a transposed spectrum (after [`AsmPlan::apply`]) into `field`.
    pub fn inverse(&self, spec_t: &mut [Complex64], field: &mut [Complex64]) {
        self.fft.inverse_t(spec_t, field);
    }

    /// Propagate `field` in place (the result is on the output window: the input grid moved by
    /// the method's offset). `tmp` is a caller-owned buffer of n^2.
    pub fn propagate(&self, field: &mut [Complex64], tmp: &mut [Complex64]) -> Result<Propagated> {
        let n = self.n();
        if field.len() != n * n || tmp.len() != n * n {
            return Err(Error::numerical(
                "backsim",
                format!("buffers must hold {n}x{n} samples"),
            ));
        }
        self.spectrum(field, tmp);
        let acc = self.account(tmp);
        if let Method::Plain { .. } = self.spec.method {
            let frac = acc.power_aliased / acc.power_in.max(f64::MIN_POSITIVE);
            if frac > self.spec.alias_tolerance {
                return Err(Error::numerical(
                    "backsim",
                    format!(
                        "plain angular spectrum would alias: {:.3e} of the power is in \
                         components that walk more than half the {:.1} um window over {:.1} um \
                         (the sampled transfer function's chirp exceeds the grid's Nyquist \
                         limit); use the band-limited/shifted method or a wider window",
                        frac,
                        self.spec.grid.width_um(),
                        self.spec.layers.iter().map(|l| l.thickness_um).sum::<f64>()
                    ),
                ));
            }
        }
        self.apply(tmp);
        self.fft.inverse_t(tmp, field);
        Ok(acc)
    }
}
