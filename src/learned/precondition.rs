//! The Wiener preconditioner: the flat-fielded capture deconvolved per channel by the masks'
//! on-axis kernel before the network sees it, so the network learns the correction to a
//! deconvolution rather than the deconvolution itself (the arrangement of Yanny et al. 2022,
//! "Deep learning for fast spatially varying deconvolution", Optica 9, 96: a Wiener layer
//! ahead of a U-Net).
//!
//! Why: this lens's PSF reaches far wider than the network sees. The model's kernel support
//! is up to 2 x 96 + 1 pixels ([`crate::render::model::ModelOptions::max_half`]); the U-Net's
//! receptive field, three levels of 3 x 3 convolutions and 8 x 8 attention windows at 1/4
//! resolution, is about 40 pixels. A network given the raw capture can only sharpen within
//! that reach; the Wiener filter undoes the blur over the kernel's whole support first.
//!
//! The filter is fixed when a run starts and kept beside its weights (`precondition.json`),
//! so inference applies exactly the filter training did:
//!
//! X^(f) = conj(H_c(f)) Y(f) / (|H_c(f)|^2 + sigma_c^2 (|f|^2 + f0^2) / A_c)
//!
//! ([`crate::restore::wiener`]), with H_c the on-axis node's kernel of channel c (unit sum),
//! sigma_c^2 the sensor's noise variance in flat-fielded units at half of white (the
//! exposure puts white at `exposure` x full well: shot noise, read noise and the
//! quantisation step), and A_c / (|f|^2 + f0^2) the scene spectrum fitted to the run's
//! training truths ([`crate::restore::prior::fit`] with a delta kernel). Each image is padded
//! with zeros by the kernel's support before the periodic transform, so the filter's
//! wrap-around sees zeros, and the result is zeroed outside the image circle, where the
//! flat-fielded input is.
//!
//! Training cuts a patch with a margin of the kernel's half-width each side (clipped to the
//! frame, zeros beyond as the whole image has), filters the region and keeps the patch: the
//! same filter as the whole image's to within what the filter's response carries beyond the
//! margin (the bound is tested in `precondition::tests`; for the reference lens that tail is
//! measured in `reports/learned/README.md`).

use crate::error::{Error, Result};
use crate::fft2::good_size;
use crate::restore::wiener::{Precision, Wiener};
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::Path;
use std::sync::{Arc, Mutex};

/// The file beside a run's weights.
pub const FILE: &str = "precondition.json";

/// The filter's definition: what `precondition.json` holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Spec {
    /// Kernel side (odd) and the three channels' kernels (`side x side`, row-major, unit sum).
    pub side: usize,
    pub kernels: [Vec<f64>; 3],
    /// Per channel: the noise variance per pixel in flat-fielded units (white = 1).
    pub noise_var: [f64; 3],
    /// Per channel: the scene spectrum's amplitude A and its corner f0 (cycles per pixel).
    pub amplitude: [f64; 3],
    pub f0: f64,
    /// Where the numbers came from (free text for the reader).
    pub source: String,
}

/// A planned preconditioner: the [`Spec`] and its Wiener plans, one per grid size met.
pub struct Precondition {
    pub spec: Spec,
    plans: Mutex<HashMap<usize, Arc<[Wiener; 3]>>>,
}

impl std::fmt::Debug for Precondition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Precondition")
            .field("side", &self.spec.side)
            .field("noise_var", &self.spec.noise_var)
            .field("amplitude", &self.spec.amplitude)
            .finish()
    }
}

/// Sigma^2 in flat-fielded units at half of white, from the sensor model: white collects
/// `exposure` x full well electrons (the render's exposure puts its brightest pixel there),
/// half of it is Poisson, plus the read noise and the quantisation step (step^2 / 12).
pub fn sensor_noise_var(s: &crate::render::sensor::SensorOptions) -> f64 {
    let white_e = (s.exposure * s.full_well_e).max(1.0);
    let step_e = s.full_well_e / ((1u64 << s.bits.min(16)) - 1) as f64;
    (0.5 * white_e + s.read_noise_e.powi(2) + step_e * step_e / 12.0) / (white_e * white_e)
}

/// The scene spectrum's amplitude per channel, the median of the fits to `truths` (each
/// `n x n` per channel, white = 1), f0 being `1 / n`.
pub fn fit_amplitude(truths: &[&[Vec<f32>; 3]], n: usize) -> Result<([f64; 3], f64)> {
    let s = good_size(n);
    let delta = Wiener::new(&[1.0], 1, s)?;
    let mut amp = [0.0; 3];
    for (c, a) in amp.iter_mut().enumerate() {
        let mut v: Vec<f64> = truths
            .iter()
            .map(|t| {
                let mut img = vec![0.0; s * s];
                for y in 0..n {
                    for x in 0..n {
                        img[y * s + x] = t[c][y * n + x] as f64;
                    }
                }
                crate::restore::prior::fit(&delta, &img, 0.0).amplitude
            })
            .collect();
        if v.is_empty() {
            return Err(Error::input(
                "precondition",
                "truths",
                "none (allowed: at least one image)",
            ));
        }
        v.sort_by(f64::total_cmp);
        *a = v[v.len() / 2];
    }
    Ok((amp, 1.0 / s as f64))
}

/// The image circle of a white field (or flat field): pixels where every channel is above
/// 1e-3 of its peak, the rule the flat-fielded input follows.
pub fn lit<T: Copy + Into<f64>>(white: &[Vec<T>; 3]) -> Vec<bool> {
    let peak = [0, 1, 2].map(|c| white[c].iter().map(|&v| v.into()).fold(0.0, f64::max));
    (0..white[0].len())
        .map(|q| (0..3).all(|c| white[c][q].into() > 1e-3 * peak[c]))
        .collect()
}

impl Precondition {
    /// Plan `spec`, checked.
    pub fn new(spec: Spec) -> Result<Precondition> {
        let ok = spec.side % 2 == 1
            && spec.kernels.iter().all(|k| {
                k.len() == spec.side * spec.side
                    && k.iter().all(|v| v.is_finite())
                    && (k.iter().sum::<f64>() - 1.0).abs() < 1e-3
            })
            && spec
                .noise_var
                .iter()
                .chain(&spec.amplitude)
                .all(|v| v.is_finite() && *v > 0.0)
            && spec.f0.is_finite()
            && spec.f0 > 0.0;
        if !ok {
            return Err(Error::input(
                FILE,
                "spec",
                format!(
                    "side {} (allowed: an odd side, three side^2 kernels of unit sum, positive finite noise variances, amplitudes and f0)",
                    spec.side
                ),
            ));
        }
        Ok(Precondition {
            spec,
            plans: Mutex::new(HashMap::new()),
        })
    }

    /// From the on-axis node of `model` (its kernels), the sensor's noise and the scene
    /// spectrum fitted to `truths`.
    pub fn from_model(
        model: &crate::render::model::Model,
        sensor: &crate::render::sensor::SensorOptions,
        truths: &[&[Vec<f32>; 3]],
        n: usize,
        source: &str,
    ) -> Result<Precondition> {
        let kernels = model
            .kernels
            .first()
            .ok_or_else(|| Error::numerical("precondition", "the model has no node"))?;
        let (amplitude, f0) = fit_amplitude(truths, n)?;
        let nv = sensor_noise_var(sensor);
        Precondition::new(Spec {
            side: model.side(),
            kernels: kernels.clone(),
            noise_var: [nv; 3],
            amplitude,
            f0,
            source: source.to_string(),
        })
    }

    /// Margin a training patch is cut with, each side (pixels): the kernel's half-width.
    pub fn margin(&self) -> usize {
        self.spec.side / 2
    }

    fn plans(&self, s: usize) -> Result<Arc<[Wiener; 3]>> {
        let mut m = self.plans.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(p) = m.get(&s) {
            return Ok(p.clone());
        }
        let sp = &self.spec;
        let mk = |c: usize| Wiener::with_precision(&sp.kernels[c], sp.side, s, Precision::F32);
        let p = Arc::new([mk(0)?, mk(1)?, mk(2)?]);
        m.insert(s, p.clone());
        Ok(p)
    }

    /// Filter `planes` (`w x h` per channel, row-major, flat-fielded, white = 1) and zero the
    /// result where `inside` is false.
    pub fn apply(
        &self,
        planes: &[Vec<f32>; 3],
        w: usize,
        h: usize,
        inside: &[bool],
    ) -> Result<[Vec<f32>; 3]> {
        if planes.iter().any(|p| p.len() != w * h) || inside.len() != w * h {
            return Err(Error::input(
                "precondition",
                "image",
                format!("allowed: three {w} x {h} planes and a mask of the same size"),
            ));
        }
        let s = good_size(w.max(h) + self.spec.side);
        let plans = self.plans(s)?;
        let mut out: [Vec<f32>; 3] = Default::default();
        let mut buf = vec![0.0f64; s * s];
        for c in 0..3 {
            buf.iter_mut().for_each(|v| *v = 0.0);
            for y in 0..h {
                for x in 0..w {
                    buf[y * s + x] = planes[c][y * w + x] as f64;
                }
            }
            let (a, f0) = (self.spec.amplitude[c], self.spec.f0);
            let psd = move |fx: f64, fy: f64| a / (fx * fx + fy * fy + f0 * f0);
            let r = plans[c].apply(&buf, self.spec.noise_var[c], &psd)?;
            out[c] = (0..w * h)
                .map(|i| {
                    if inside[i] {
                        r[(i / w) * s + i % w] as f32
                    } else {
                        0.0
                    }
                })
                .collect();
        }
        Ok(out)
    }

    /// Write `precondition.json` into `dir` (atomically).
    pub fn save(&self, dir: &Path) -> Result<()> {
        crate::io::write_json(dir.join(FILE), &self.spec)
    }

    /// Read `dir/precondition.json`: a one-line error naming it when missing or malformed.
    pub fn load(dir: &Path) -> Result<Precondition> {
        let path = dir.join(FILE);
        let text = std::fs::read_to_string(&path).map_err(|e| {
            Error::input(
                &path,
                "file",
                format!("{e} (allowed: the precondition.json metafab train wrote beside the weights of a --wiener run)"),
            )
        })?;
        let spec: Spec = serde_json::from_str(&text).map_err(|e| {
            Error::input(
                &path,
                format!("line {}", e.line()),
                format!("{e} (allowed: the precondition.json metafab train wrote)"),
            )
        })?;
        Precondition::new(spec).map_err(|e| Error::input(&path, "spec", e.to_string()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit-sum Gaussian of RMS width `sigma`, the outer product of its 1-D samples.
    fn gaussian(side: usize, sigma: f64) -> Vec<f64> {
        let h = (side / 2) as f64;
        let g: Vec<f64> = (0..side)
            .map(|i| (-(i as f64 - h).powi(2) / (2.0 * sigma * sigma)).exp())
            .collect();
        let t: f64 = g.iter().sum();
        (0..side * side)
            .map(|i| g[i / side] * g[i % side] / (t * t))
            .collect()
    }

    fn spec(side: usize, sigma: f64, nv: f64) -> Spec {
        let k = gaussian(side, sigma);
        Spec {
            side,
            kernels: [k.clone(), k.clone(), k],
            noise_var: [nv; 3],
            amplitude: [1e-3; 3],
            f0: 1.0 / 256.0,
            source: "test".into(),
        }
    }

    /// A pattern blurred by a Gaussian (direct sum; the pattern fades to zero well inside the
    /// image, so the whole blur is in it) is recovered by the filter at a small noise
    /// variance: to 2 % of the pattern's range, where the blur alone leaves over 5 times that.
    #[test]
    fn a_blurred_pattern_is_deconvolved() {
        let (n, side, sigma) = (96usize, 21usize, 2.0);
        let p = Precondition::new(spec(side, sigma, 1e-7)).unwrap();
        let k = &p.spec.kernels[0];
        let truth: Vec<f64> = (0..n * n)
            .map(|i| {
                let (x, y) = ((i % n) as f64, (i / n) as f64);
                let r2 = (x - 48.0).powi(2) + (y - 48.0).powi(2);
                0.8 * (-r2 / 200.0).exp() * (0.5 + 0.5 * (x / 2.0).cos())
            })
            .collect();
        let h = (side / 2) as i64;
        let blur: Vec<f32> = (0..n * n)
            .map(|i| {
                let (x, y) = ((i % n) as i64, (i / n) as i64);
                let mut s = 0.0;
                for dy in -h..=h {
                    for dx in -h..=h {
                        let (u, v) = (x - dx, y - dy);
                        if (0..n as i64).contains(&u) && (0..n as i64).contains(&v) {
                            s += k[((dy + h) as usize) * side + (dx + h) as usize]
                                * truth[v as usize * n + u as usize];
                        }
                    }
                }
                s as f32
            })
            .collect();
        let inside = vec![true; n * n];
        let out = p
            .apply(&[blur.clone(), blur.clone(), blur.clone()], n, n, &inside)
            .unwrap();
        let err = |img: &dyn Fn(usize) -> f64| {
            (0..n * n)
                .map(|i| (img(i) - truth[i]).abs())
                .fold(0.0, f64::max)
        };
        let e_out = err(&|i| out[1][i] as f64);
        let e_blur = err(&|i| blur[i] as f64);
        assert!(e_out < 0.016, "deconvolved error {e_out}");
        assert!(e_blur > 5.0 * e_out, "blur error {e_blur} vs {e_out}");
    }

    /// Training's patch with its margin gives the whole image's filter on the patch to within
    /// what the filter's response carries beyond the margin: |patch - whole| <= (the response's
    /// absolute sum beyond the margin) x (the image's largest value), the bound of a
    /// truncated convolution, met on a noisy image (and not met by a patch cut without its
    /// margin, so the margin is what matters).
    #[test]
    fn a_patch_with_its_margin_is_filtered_as_the_whole_image() {
        use rand::{Rng, SeedableRng};
        let (n, side) = (200usize, 31usize);
        let p = Precondition::new(spec(side, 1.5, 2e-4)).unwrap();
        let m = p.margin();
        // The filter's response: a delta through it.
        let nd = 2 * n + 1;
        let mut d = vec![0f32; nd * nd];
        d[n * nd + n] = 1.0;
        let g = p
            .apply(&[d.clone(), d.clone(), d], nd, nd, &vec![true; nd * nd])
            .unwrap();
        let tail: f64 = (0..nd * nd)
            .filter(|&i| {
                let (x, y) = ((i % nd) as i64 - n as i64, (i / nd) as i64 - n as i64);
                x.abs().max(y.abs()) > m as i64
            })
            .map(|i| g[0][i].abs() as f64)
            .sum();
        let mut rng = rand::rngs::StdRng::seed_from_u64(5);
        let img: Vec<f32> = (0..n * n).map(|_| rng.random_range(0.0..1.0)).collect();
        let planes = [img.clone(), img.clone(), img];
        let whole = p.apply(&planes, n, n, &vec![true; n * n]).unwrap();
        let (x0, y0, pp) = (64usize, 10usize, 32usize);
        let worst = |margin: usize| {
            let (rx0, ry0) = (x0 - margin, y0.saturating_sub(margin));
            let (rx1, ry1) = ((x0 + pp + margin).min(n), (y0 + pp + margin).min(n));
            let (w, h) = (rx1 - rx0, ry1 - ry0);
            let region: [Vec<f32>; 3] = [0, 1, 2].map(|c| {
                (0..w * h)
                    .map(|i| planes[c][(ry0 + i / w) * n + rx0 + i % w])
                    .collect()
            });
            let r = p.apply(&region, w, h, &vec![true; w * h]).unwrap();
            let mut e = 0.0f64;
            for j in 0..pp {
                for i in 0..pp {
                    let a = r[0][(y0 - ry0 + j) * w + x0 - rx0 + i];
                    let b = whole[0][(y0 + j) * n + x0 + i];
                    e = e.max((a - b).abs() as f64);
                }
            }
            e
        };
        let (with, without) = (worst(m), worst(0));
        // f32 transforms: 1e-5 of slack for their rounding.
        assert!(
            with <= tail + 1e-5,
            "patch vs whole {with} above the bound {tail}"
        );
        assert!(
            without > 2.0 * with,
            "without its margin {without}, with {with}"
        );
        // Zero outside the mask.
        let mut inside = vec![true; n * n];
        inside[7] = false;
        assert_eq!(p.apply(&planes, n, n, &inside).unwrap()[2][7], 0.0);
    }

    #[test]
    fn the_spec_round_trips_and_a_bad_one_is_a_one_line_error() {
        let dir = std::env::temp_dir().join(format!("metafab_pre_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = Precondition::new(spec(5, 1.0, 1e-4)).unwrap();
        p.save(&dir).unwrap();
        assert_eq!(Precondition::load(&dir).unwrap().spec, p.spec);
        let mut bad = p.spec.clone();
        bad.kernels[1][0] += 0.5;
        std::fs::write(dir.join(FILE), serde_json::to_string(&bad).unwrap()).unwrap();
        let e = Precondition::load(&dir).unwrap_err().to_string();
        assert!(
            e.contains(FILE) && e.contains("unit sum") && !e.contains('\n'),
            "{e}"
        );
        std::fs::write(dir.join(FILE), "{").unwrap();
        let e = Precondition::load(&dir).unwrap_err().to_string();
        assert!(e.contains("line 1") && !e.contains('\n'), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
