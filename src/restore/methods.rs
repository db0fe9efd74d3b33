//! The restorers and what each reports: `wiener` (shift-invariant, the on-axis kernel),
//! `multi-wiener` (the renderer's blended sectors, [`super::spatial`]), `rl` (Richardson-Lucy
//! with the low-rank space-variant forward model, [`super::lowrank`]) and `tv-rl` (the same
//! with total-variation regularisation, Dey et al. 2006). Every one works per channel on the
//! capture in DN, after the stray-light term is estimated and subtracted ([`super::stray`]),
//! and returns the ideal image t_c = z_c / F_c (`render::model`), so every restoration and the
//! flat-fielded capture are compared on one scale (1 = white). Negative values (a linear
//! filter's ringing) are clipped to 0, as a camera's output is.
//!
//! Regularisation and stopping come from the sensor's noise model ([`super::noise`]): the
//! Wiener noise variance, and the Richardson-Lucy discrepancy stop; TV's lambda is Dey et
//! al.'s 0.002. Where a method cannot recover the scene it says so in `warnings`: spectral
//! zeros (the share of the band below Nyquist where a kernel's MTF is under 0.02, the
//! defocused wavelengths' doing) and a run stopped by the iteration cap rather than the noise.

use super::lowrank::ChannelBlur;
use super::noise::NoiseModel;
use super::rl::{richardson_lucy, RlOptions, Tv};
use super::spatial;
use super::wiener::{frequency, Wiener};
use crate::error::{Error, Result};
use crate::fft2::good_size;
use crate::render::bank::Bank;
use crate::render::colour::Spectra;
use crate::render::model::Model;
use rayon::prelude::*;
use serde::Serialize;
use std::time::Instant;

/// A restorer.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    Wiener,
    MultiWiener,
    Rl,
    TvRl,
}

impl Method {
    pub const ALL: [Method; 4] = [
        Method::Wiener,
        Method::MultiWiener,
        Method::Rl,
        Method::TvRl,
    ];

    pub fn parse(s: &str) -> Result<Method> {
        match s {
            "wiener" => Ok(Method::Wiener),
            "multi-wiener" => Ok(Method::MultiWiener),
            "rl" => Ok(Method::Rl),
            "tv-rl" => Ok(Method::TvRl),
            _ => Err(Error::input(
                "--method",
                s,
                "allowed: wiener (shift-invariant), multi-wiener (blended sectors), rl (Richardson-Lucy, low-rank model), tv-rl (with total variation)",
            )),
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            Method::Wiener => "wiener",
            Method::MultiWiener => "multi-wiener",
            Method::Rl => "rl",
            Method::TvRl => "tv-rl",
        }
    }
}

/// Options of a restoration.
#[derive(Debug, Clone, PartialEq)]
pub struct RestoreOptions {
    pub method: Method,
    /// Multiplies the noise-to-signal ratio the noise model gives (Wiener; 1 in use, other
    /// values for the stability study).
    pub nsr_scale: f64,
    /// Eigen-PSFs of the forward model (rl, tv-rl): the fewest that leave at most
    /// `energy_tol` of the node kernels' energy out, at most `rank`.
    pub rank: usize,
    pub energy_tol: f64,
    pub max_iterations: usize,
    pub tv_lambda: f64,
    /// Estimate and subtract the stray light first.
    pub subtract_stray: bool,
    /// Stop Richardson-Lucy by the discrepancy principle (off: run `max_iterations`, for the
    /// stability study).
    pub discrepancy_stop: bool,
}

impl Default for RestoreOptions {
    fn default() -> Self {
        RestoreOptions {
            method: Method::MultiWiener,
            nsr_scale: 1.0,
            rank: 12,
            energy_tol: 3e-3,
            max_iterations: 25,
            tv_lambda: 0.002,
            subtract_stray: true,
            discrepancy_stop: true,
        }
    }
}

/// What one channel's restoration did.
#[derive(Debug, Clone, Serialize)]
pub struct ChannelReport {
    pub channel: &'static str,
    /// Stray light estimated and subtracted: its share of the capture's signal.
    pub stray_removed_share: f64,
    /// Mean noise variance over the image circle (DN^2) from the noise model.
    pub noise_var_dn2: f64,
    /// Wiener: the fitted scene power law's amplitude and the frequencies it was fitted on.
    pub prior_amplitude: Option<f64>,
    pub prior_samples: Option<usize>,
    /// Richardson-Lucy: iterations, and whether the discrepancy principle stopped it.
    pub iterations: Option<usize>,
    pub stopped_by_discrepancy: Option<bool>,
    pub discrepancy: Option<f64>,
    /// Low-rank forward model: rank and kernel energy left out.
    pub rank: Option<usize>,
    pub kernel_energy_left: Option<f64>,
    /// Share of the band below Nyquist where the kernel's MTF is under 0.02: on axis and at
    /// the worst used node.
    pub spectral_zeros_axis: f64,
    pub spectral_zeros_worst: f64,
    /// The kernels' power beyond their support, worst node.
    pub kernel_power_outside: f64,
}

/// A restoration.
#[derive(Debug, Clone)]
pub struct Restoration {
    /// The ideal image estimate t_c per channel (1 = white).
    pub ideal: [Vec<f64>; 3],
    pub channels: Vec<ChannelReport>,
    pub seconds: f64,
    pub warnings: Vec<String>,
}

/// Share of the frequencies below Nyquist where `kernel`'s MTF is under 0.02.
fn spectral_zeros(kernel: &[f64], side: usize) -> f64 {
    let s = good_size(2 * side);
    let Ok(w) = Wiener::new(kernel, side, s) else {
        return 0.0;
    };
    let h = w.spectrum();
    let dc = h[0].norm();
    let (mut k, mut z) = (0usize, 0usize);
    for (i, v) in h.iter().enumerate() {
        let (fx, fy) = (frequency(i / s, s), frequency(i % s, s));
        if fx * fx + fy * fy <= 0.25 {
            k += 1;
            if dc <= 0.0 || v.norm() < 0.02 * dc {
                z += 1;
            }
        }
    }
    z as f64 / k.max(1) as f64
}

const NAMES: [&str; 3] = ["R", "G", "B"];

/// Restore the capture `y` (DN per channel, the model's grid) with `o`.
pub fn restore(
    bank: &Bank,
    model: &Model,
    spectra: &Spectra,
    noise: &NoiseModel,
    y: &[Vec<f64>; 3],
    o: &RestoreOptions,
) -> Result<Restoration> {
    let t0 = Instant::now();
    let n = model.pixels;
    for (c, ch) in y.iter().enumerate() {
        if ch.len() != n * n || ch.iter().any(|v| !v.is_finite()) {
            return Err(Error::input(
                "restore capture",
                NAMES[c],
                format!("allowed: {n} x {n} finite values (the model's grid)"),
            ));
        }
    }
    type Channel = (Vec<f64>, ChannelReport, Vec<String>);
    let one = |c: usize| -> Result<Channel> {
        let mut warnings = Vec::new();
        let stray = if o.subtract_stray {
            super::stray::estimate(bank, model, spectra, c, &y[c])
        } else {
            vec![0.0; n * n]
        };
        let total: f64 = y[c].iter().sum();
        let removed: f64 = stray.iter().sum();
        let yc: Vec<f64> = y[c].iter().zip(&stray).map(|(a, b)| a - b).collect();
        let var = |v: f64| noise.variance_dn(v);
        let nv = spatial::mean_noise_var(model, &y[c], &var);
        let side = model.side();
        let zeros: Vec<f64> = model
            .kernels
            .iter()
            .map(|k| spectral_zeros(&k[c], side))
            .collect();
        let mut rep = ChannelReport {
            channel: NAMES[c],
            stray_removed_share: if total > 0.0 { removed / total } else { 0.0 },
            noise_var_dn2: nv,
            prior_amplitude: None,
            prior_samples: None,
            iterations: None,
            stopped_by_discrepancy: None,
            discrepancy: None,
            rank: None,
            kernel_energy_left: None,
            spectral_zeros_axis: zeros.first().copied().unwrap_or(0.0),
            spectral_zeros_worst: zeros.iter().copied().fold(0.0, f64::max),
            kernel_power_outside: model.power_outside.iter().map(|p| p[c]).fold(0.0, f64::max),
        };
        let z = match o.method {
            Method::Wiener | Method::MultiWiener => {
                let (z, prior) = if o.method == Method::Wiener {
                    spatial::wiener_global(model, c, &yc, nv, o.nsr_scale)?
                } else {
                    spatial::wiener_blended(model, c, &yc, nv, o.nsr_scale)?
                };
                rep.prior_amplitude = Some(prior.amplitude);
                rep.prior_samples = Some(prior.samples);
                z
            }
            Method::Rl | Method::TvRl => {
                let blur = ChannelBlur::new(model, c, o.rank, o.energy_tol);
                let pos: Vec<f64> = yc.iter().map(|v| v.max(0.0)).collect();
                let nvar: Vec<f64> = y[c].iter().map(|&v| var(v)).collect();
                let (z, r) = richardson_lucy(
                    &pos,
                    &blur,
                    &RlOptions {
                        tv: (o.method == Method::TvRl).then_some(Tv {
                            lambda: o.tv_lambda,
                            width: n,
                        }),
                        max_iterations: o.max_iterations,
                        offset: noise.snyder_offset_dn(),
                        noise_var: o.discrepancy_stop.then_some(nvar),
                    },
                )?;
                rep.iterations = Some(r.iterations);
                rep.stopped_by_discrepancy = Some(r.by_discrepancy);
                rep.discrepancy = Some(r.discrepancy);
                rep.rank = Some(blur.rank());
                rep.kernel_energy_left = Some(blur.energy_left());
                if o.discrepancy_stop && !r.by_discrepancy {
                    warnings.push(format!(
                        "{}: {} stopped at its cap of {} iterations with the residual {:.2} x the noise, not by the discrepancy principle",
                        NAMES[c],
                        o.method.name(),
                        o.max_iterations,
                        r.discrepancy
                    ));
                }
                z
            }
        };
        if rep.spectral_zeros_worst > 0.2 {
            warnings.push(format!(
                "{}: the kernel's MTF is under 0.02 over {:.0} % of the band below Nyquist at the worst node ({:.0} % on axis): those frequencies are not recovered",
                NAMES[c],
                100.0 * rep.spectral_zeros_worst,
                100.0 * rep.spectral_zeros_axis
            ));
        }
        let fmax = model.flat[c].iter().copied().fold(0.0, f64::max);
        let t: Vec<f64> = z
            .iter()
            .zip(&model.flat[c])
            .map(|(v, f)| {
                if *f > 1e-3 * fmax {
                    (v / f).max(0.0)
                } else {
                    0.0
                }
            })
            .collect();
        Ok((t, rep, warnings))
    };
    // The channels in parallel (each is independent; results in channel order).
    let done: Vec<Result<Channel>> = (0..3).into_par_iter().map(one).collect();
    let mut ideal: [Vec<f64>; 3] = Default::default();
    let mut reports = Vec::new();
    let mut warnings = Vec::new();
    for (c, d) in done.into_iter().enumerate() {
        let (t, rep, w) = d?;
        ideal[c] = t;
        reports.push(rep);
        warnings.extend(w);
    }
    Ok(Restoration {
        ideal,
        channels: reports,
        seconds: t0.elapsed().as_secs_f64(),
        warnings,
    })
}

/// The flat-fielded capture t = (y - stray?) / F: what a camera without restoration shows,
/// on the restorations' scale.
pub fn flat_fielded(model: &Model, y: &[Vec<f64>; 3]) -> [Vec<f64>; 3] {
    [0, 1, 2].map(|c| {
        let fmax = model.flat[c].iter().copied().fold(0.0, f64::max);
        y[c].iter()
            .zip(&model.flat[c])
            .map(|(v, f)| if *f > 1e-3 * fmax { v / f } else { 0.0 })
            .collect()
    })
}
