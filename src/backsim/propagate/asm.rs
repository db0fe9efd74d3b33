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
}

/// A planned propagation.
#[derive(Debug, Clone)]
pub struct AsmPlan {
    pub spec: AsmSpec,
    fft: Fft2,
    /// Transfer function, transposed natural order (`[kx * n + ky]`).
    h: Vec<Complex64>,
    class: Vec<u8>,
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
                }
            });
        Ok(AsmPlan {
            spec,
            fft,
            h,
            class,
        })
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
        let sums = spec_t
            .par_chunks(self.n())
            .zip(self.class.par_chunks(self.n()))
            .map(|(s, c)| {
                let mut acc = [0.0f64; 3];
                for (v, &k) in s.iter().zip(c) {
                    acc[k as usize] += v.norm_sqr();
                }
                acc
            })
            .reduce(|| [0.0; 3], |a, b| [a[0] + b[0], a[1] + b[1], a[2] + b[2]]);
        Propagated {
            power_in: (sums[0] + sums[1] + sums[2]) * norm,
            power_kept: sums[0] * norm,
            power_aliased: sums[1] * norm,
            power_evanescent: sums[2] * norm,
        }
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
