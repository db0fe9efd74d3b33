//! The restorers and what each reports: `wiener` (shift-invariant, the on-axis node),
//! `multi-wiener` (the renderer's blended sectors), `rl` (Richardson-Lucy with the low-rank
//! space-variant forward model, [`super::lowrank`]) and `tv-rl` (the same with
//! total-variation regularisation, Dey et al. 2006). Every one works on the capture in DN,
//! after the stray-light term is estimated and subtracted per channel ([`super::stray`]),
//! restores the three channels jointly (the unknown is the scene's display primaries, each
//! wavelength under its own blur, so a coloured source is not given white's kernel), and
//! returns the ideal image t_c (`render::model`), so every restoration and the flat-fielded
//! capture are compared on one scale (1 = white). The Wieners are the multichannel Wiener
//! filter ([`super::joint`]) on the capture registered for lateral colour
//! ([`super::register`]); the Richardson-Lucys (`rl` damped after White 1994) iterate on
//! [`super::lowrank::JointBlur`]
//! from the multi-Wiener restoration (Richardson-Lucy never changes what the blur cannot see,
//! and the Wiener's correlated prior supplies it). Negative values (a linear filter's ringing)
//! are clipped to 0, as a camera's output is.
//!
//! Regularisation and stopping come from the sensor's noise model ([`super::noise`]) and the
//! capture: the Wiener noise variances, the scene's fitted spectra and colour correlation
//! ([`super::joint::fit_prior`]); the Richardson-Lucy discrepancy stop, met exactly between
//! two iterates, or a stall of the residual above the noise (the model's mismatch); TV's
//! lambda is Dey et al.'s 0.002. Where a method cannot recover the scene it says so in
//! `warnings`: spectral zeros (the share of the band below Nyquist where a kernel's MTF is
//! under 0.02, the defocused wavelengths' doing), a stall, and a run stopped by the iteration
//! cap rather than the noise.

use super::lowrank::JointBlur;
use super::noise::NoiseModel;
use super::rl::{richardson_lucy, RlOptions, Tv};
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
    /// Biggs-Andrews acceleration of Richardson-Lucy (off: plain, for the ablation).
    pub accelerate: bool,
    /// Richardson-Lucy also stops when its residual falls by less than this share in an
    /// iteration while above the noise ([`super::rl::RlOptions::stall`]).
    pub stall: f64,
    /// Register the capture for lateral colour before the Wiener filters
    /// (`restore::register`; off: the kernels carry each node's displacement instead, for
    /// the ablation).
    pub register: bool,
    /// White's damping threshold (noise standard deviations) for plain Richardson-Lucy
    /// ([`super::rl::RlOptions::damping`]; `None`: undamped; `tv-rl` is left undamped, its
    /// TV term being its remedy for the same noise). 2 sigma: at 1 the slanted edge over the
    /// whole field still lost SSIM to its noise (0.804 against the capture's 0.824), at 2 it
    /// keeps 0.859.
    pub damping: Option<f64>,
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
            accelerate: true,
            stall: 0.005,
            register: true,
            damping: Some(2.0),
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
    /// Joint Wiener: this primary's correlation with the R, G, B primaries, measured on the
    /// capture (shrunk 2 % toward independence).
    pub primaries_correlation: Option<[f64; 3]>,
    /// Richardson-Lucy (the channels jointly, so the same for each): iterations, the share
    /// of the last update taken (the stop meets the noise between two iterates), and whether
    /// the discrepancy principle stopped it.
    pub iterations: Option<usize>,
    pub last_step: Option<f64>,
    pub stopped_by_discrepancy: Option<bool>,
    /// Stopped because the residual stalled above the noise.
    pub stalled: Option<bool>,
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
    restore_from(bank, model, spectra, noise, y, o, None)
}

/// What every method shares for one capture: the stray light estimated and subtracted per
/// channel, the noise, the kernels' spectral zeros (computed once; [`restore_prepared`] then
/// runs any method on it).
pub struct Prepared {
    pub subtract_stray: bool,
    /// Per channel: the capture less its stray light (DN).
    pub yc: Vec<Vec<f64>>,
    pub reports: Vec<ChannelReport>,
    pub warnings: Vec<String>,
    pub seconds: f64,
}

/// Check the capture `y` against `model` and prepare it ([`Prepared`]).
pub fn prepare(
    bank: &Bank,
    model: &Model,
    spectra: &Spectra,
    noise: &NoiseModel,
    y: &[Vec<f64>; 3],
    subtract_stray: bool,
) -> Result<Prepared> {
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
    // Per channel: the stray light subtracted, the noise, the kernels' spectral zeros.
    type Channel = (Vec<f64>, ChannelReport, Vec<String>);
    let one = |c: usize| -> Channel {
        let mut warnings = Vec::new();
        let stray = if subtract_stray {
            super::stray::estimate(bank, model, spectra, c, &y[c])
        } else {
            vec![0.0; n * n]
        };
        let total: f64 = y[c].iter().sum();
        let removed: f64 = stray.iter().sum();
        let yc: Vec<f64> = y[c].iter().zip(&stray).map(|(a, b)| a - b).collect();
        let nv = mean_noise_var(model, &y[c], &|v| noise.variance_dn(v));
        let side = model.side();
        let zeros: Vec<f64> = model
            .kernels
            .iter()
            .map(|k| spectral_zeros(&k[c], side))
            .collect();
        let rep = ChannelReport {
            channel: NAMES[c],
            stray_removed_share: if total > 0.0 { removed / total } else { 0.0 },
            noise_var_dn2: nv,
            prior_amplitude: None,
            prior_samples: None,
            primaries_correlation: None,
            iterations: None,
            last_step: None,
            stopped_by_discrepancy: None,
            stalled: None,
            discrepancy: None,
            rank: None,
            kernel_energy_left: None,
            spectral_zeros_axis: zeros.first().copied().unwrap_or(0.0),
            spectral_zeros_worst: zeros.iter().copied().fold(0.0, f64::max),
            kernel_power_outside: model.power_outside.iter().map(|p| p[c]).fold(0.0, f64::max),
        };
        if rep.spectral_zeros_worst > 0.2 {
            warnings.push(format!(
                "{}: the kernel's MTF is under 0.02 over {:.0} % of the band below Nyquist at the worst node ({:.0} % on axis): those frequencies are not recovered",
                NAMES[c],
                100.0 * rep.spectral_zeros_worst,
                100.0 * rep.spectral_zeros_axis
            ));
        }
        (yc, rep, warnings)
    };
    let done: Vec<Channel> = (0..3).into_par_iter().map(one).collect();
    let mut p = Prepared {
        subtract_stray,
        yc: Vec::with_capacity(3),
        reports: Vec::with_capacity(3),
        warnings: Vec::new(),
        seconds: 0.0,
    };
    for (a, r, w) in done {
        p.yc.push(a);
        p.reports.push(r);
        p.warnings.extend(w);
    }
    p.seconds = t0.elapsed().as_secs_f64();
    Ok(p)
}

/// [`restore`], with the Richardson-Lucys' start given: the multi-Wiener restoration of the
/// same capture with the same options (`None`: computed here). A caller that ran
/// `multi-wiener` already passes its ideal image, which is the same start.
pub fn restore_from(
    bank: &Bank,
    model: &Model,
    spectra: &Spectra,
    noise: &NoiseModel,
    y: &[Vec<f64>; 3],
    o: &RestoreOptions,
    start: Option<&[Vec<f64>; 3]>,
) -> Result<Restoration> {
    let p = prepare(bank, model, spectra, noise, y, o.subtract_stray)?;
    restore_prepared(model, noise, y, &p, o, start)
}

/// Run `o.method` on a prepared capture (`o.subtract_stray` is `p`'s). The seconds reported
/// include the preparation's.
pub fn restore_prepared(
    model: &Model,
    noise: &NoiseModel,
    y: &[Vec<f64>; 3],
    p: &Prepared,
    o: &RestoreOptions,
    start: Option<&[Vec<f64>; 3]>,
) -> Result<Restoration> {
    let t0 = Instant::now();
    let n = model.pixels;
    let yc = &p.yc;
    let mut reports = p.reports.clone();
    let mut warnings = p.warnings.clone();
    let ideal: [Vec<f64>; 3] = match o.method {
        Method::Wiener | Method::MultiWiener => {
            // The three channels jointly (`joint`): the primaries under each wavelength's own
            // kernel, regularised by their fitted spectra and correlation.
            // Both follow lateral colour by registering the capture first (`register`): one
            // kernel per wavelength without its displacement then fits every field.
            let registered;
            let yw: &[Vec<f64>] = if o.register {
                registered = super::register::register(model, yc);
                if let Some((nm, px)) = lateral_colour_px(model) {
                    if px > 1.0 && !registered.exact {
                        warnings.push(format!(
                            "{}: lateral colour displaces {nm:.0} nm by up to {px:.1} px over this image, and the {} kept wavelengths cannot be told apart from three channels, so registration is approximate (rl and tv-rl model it by each wavelength's warp)",
                            o.method.name(),
                            model.spectral.len()
                        ));
                    }
                }
                if registered.condition.is_finite() && registered.condition > 10.0 {
                    warnings.push(format!(
                        "{}: taking the wavelengths apart for registration amplifies noise by up to {:.1}x (the channels' responses' condition number)",
                        o.method.name(),
                        registered.condition
                    ));
                }
                &registered.y
            } else {
                yc
            };
            let (x, prior) = joint_wiener(model, noise, y, yw, o)?;
            for (c, rep) in reports.iter_mut().enumerate() {
                rep.prior_amplitude = Some(prior.laws[c].amplitude);
                rep.prior_samples = Some(prior.laws[c].samples);
                rep.primaries_correlation = Some(prior.correlation[c]);
            }
            model.ideal_of_primaries(&x)
        }
        Method::Rl | Method::TvRl => {
            // The three channels jointly: the unknown is the scene's display primaries, so a
            // source of any colour gets its own spectrum's blur in every channel.
            let blur = JointBlur::new(model, o.rank, o.energy_tol);
            // The start: the per-channel multi-Wiener restoration (each channel's white-spectrum
            // kernel), as primaries. Richardson-Lucy never changes what the blur cannot see,
            // and the joint blur cannot see the R primary's detail (635 nm is defocused) that
            // the grey-world kernel recovers from R's share of 532 nm; where the data show a
            // colour, the iterations correct it.
            let start = Some(match start {
                Some(t) if t.iter().all(|c| c.len() == n * n) => blur.from_ideal(t),
                _ => {
                    let o2 = RestoreOptions {
                        method: Method::MultiWiener,
                        ..o.clone()
                    };
                    let (x, _) = joint_wiener(model, noise, y, yc, &o2)?;
                    blur.from_ideal(&model.ideal_of_primaries(&x))
                }
            });
            let pos: Vec<f64> = yc.iter().flatten().map(|v| v.max(0.0)).collect();
            let nvar: Vec<f64> = y.iter().flatten().map(|&v| noise.variance_dn(v)).collect();
            let (u, r) = richardson_lucy(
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
                    accelerate: o.accelerate,
                    stall: if o.discrepancy_stop { o.stall } else { 0.0 },
                    start,
                    damping: if o.method == Method::Rl {
                        o.damping
                    } else {
                        None
                    },
                },
            )?;
            for rep in reports.iter_mut() {
                rep.iterations = Some(r.iterations);
                rep.last_step = Some(r.last_step);
                rep.stopped_by_discrepancy = Some(r.by_discrepancy);
                rep.stalled = Some(r.by_stall);
                rep.discrepancy = Some(r.discrepancy);
                rep.rank = Some(blur.rank());
                rep.kernel_energy_left = Some(blur.energy_left());
            }
            if r.by_stall {
                warnings.push(format!(
                    "{} stopped after {} iterations with the residual {:.2} x the noise, falling by less than {:.1} % an iteration: the rest is the mismatch between the model and the capture (the model's stated approximations, render::model), not noise",
                    o.method.name(),
                    r.iterations,
                    r.discrepancy,
                    100.0 * o.stall
                ));
            } else if o.discrepancy_stop && !r.by_discrepancy {
                warnings.push(format!(
                    "{} stopped at its cap of {} iterations with the residual {:.2} x the noise, not by the discrepancy principle",
                    o.method.name(),
                    o.max_iterations,
                    r.discrepancy
                ));
            }
            blur.ideal(&u)
        }
    };
    Ok(Restoration {
        ideal,
        channels: reports,
        seconds: p.seconds + t0.elapsed().as_secs_f64(),
        warnings,
    })
}

/// The joint Wiener (global for `wiener`, blended for `multi-wiener`) of the stray-subtracted
/// channels `yc` of the capture `y`: the primaries and the prior it fitted.
fn joint_wiener(
    model: &Model,
    noise: &NoiseModel,
    y: &[Vec<f64>; 3],
    yc: &[Vec<f64>],
    o: &RestoreOptions,
) -> Result<(Vec<f64>, super::joint::JointPrior)> {
    let n = model.pixels;
    let yhat: [Vec<f64>; 3] = [0, 1, 2].map(|c| to_ideal_signed(model, c, &yc[c]));
    // Each channel's noise variance in flat-fielded units: the median over the image circle
    // of var(y) / F^2 (the mean would be ruled by the dark rim).
    let noise_var = [0, 1, 2].map(|c| {
        let fmax = model.flat[c].iter().copied().fold(0.0, f64::max);
        let mut v: Vec<f64> = (0..n * n)
            .filter(|&q| model.flat[c][q] > 1e-3 * fmax)
            .map(|q| noise.variance_dn(y[c][q]) / model.flat[c][q].powi(2))
            .collect();
        if v.is_empty() {
            return 1.0;
        }
        let mid = v.len() / 2;
        v.select_nth_unstable_by(mid, f64::total_cmp);
        v[mid].max(f64::MIN_POSITIVE)
    });
    let inp = super::joint::JointInput {
        model,
        yhat: &yhat,
        noise_var,
        nsr_scale: o.nsr_scale,
        registered: o.register,
    };
    let prior = super::joint::fit_prior(&inp)?;
    let x = if o.method == Method::Wiener {
        super::joint::global(&inp, &prior)
    } else {
        super::joint::blended(&inp, &prior)
    };
    Ok((x, prior))
}

/// z_c / F_c without the clip (a capture's noise goes negative; the filter must see it).
fn to_ideal_signed(model: &Model, c: usize, z: &[f64]) -> Vec<f64> {
    let fmax = model.flat[c].iter().copied().fold(0.0, f64::max);
    z.iter()
        .zip(&model.flat[c])
        .map(|(v, f)| if *f > 1e-3 * fmax { v / f } else { 0.0 })
        .collect()
}

/// The mean noise variance (DN^2) over the image circle, from `var(dn)`.
fn mean_noise_var(model: &Model, y: &[f64], var: &dyn Fn(f64) -> f64) -> f64 {
    let (mut s, mut k) = (0.0, 0usize);
    for (v, f) in y.iter().zip(&model.flat[1]) {
        if *f > 0.0 {
            s += var(*v);
            k += 1;
        }
    }
    if k > 0 {
        s / k as f64
    } else {
        var(0.0)
    }
}

/// The largest lateral colour over the image: the kept wavelength whose sources land
/// farthest (pixels) from the reference wavelength's, and that distance.
fn lateral_colour_px(model: &Model) -> Option<(f64, f64)> {
    let n = model.pixels;
    model
        .spectral
        .iter()
        .map(|sp| {
            let d = sp
                .warp
                .iter()
                .enumerate()
                .filter(|(_, w)| w.0.is_finite() && w.1.is_finite())
                .map(|(p, w)| ((p % n) as f64 - w.0).hypot((p / n) as f64 - w.1))
                .fold(0.0, f64::max);
            (sp.nm, d)
        })
        .max_by(|a, b| a.1.total_cmp(&b.1))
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
