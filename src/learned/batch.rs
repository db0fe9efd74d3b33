//! Training samples from a [`FrameSet`]: a patch of a frame turned by an element of the
//! square's symmetry group D4, with the sensor's noise drawn afresh.
//!
//! The seed's equivariance augmentation (its Eq. 2): the lens is circularly symmetric, so
//! turning the scene about the optical axis turns the capture with it, and mirroring the
//! scene mirrors the capture. On the square pixel grid centred on the axis the quarter turns
//! and the mirrors map pixels onto pixels exactly, so each of the eight elements turns a
//! frame (power, ideal, flat field) into another valid frame; the patch is cut from the
//! turned frame. Turns by other angles would need resampling, which blurs: left out.
//!
//! The noise is the render's sensor model ([`crate::render::sensor`]): electrons e = p x gain
//! x exposure, a Poisson draw, Gaussian read noise, quantisation to the sensor's bits and its
//! range. The input is the flat-fielded capture (DN over a white scene's DN at the pixel,
//! white = 1, zero outside the image circle where the flat field is under 1e-3 of its
//! peak), followed by two coordinate channels, the pixel's position from the axis over half
//! the grid (x right, y down): the blur varies over the field, and a convolutional network
//! sees only a patch (CoordConv, Liu et al. 2018). The target is the ideal image; the mask
//! is 1 inside the image circle.
//!
//! Layout: `[batch, channels, patch, patch]`, row-major, `f32`.

use super::frames::FrameSet;
use super::precondition::Precondition;
use rand::{Rng, SeedableRng};
use rand_distr::{Distribution, Normal, Poisson};

/// Input channels: R, G, B flat-fielded, then x and y from the axis.
pub const IN_CHANNELS: usize = 5;
/// Output channels: R, G, B.
pub const OUT_CHANNELS: usize = 3;

/// How samples are drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct BatchOptions {
    pub batch: usize,
    /// Patch side (pixels; a multiple of the network's 8).
    pub patch: usize,
    /// Draw the D4 element at random (off: the identity).
    pub augment: bool,
    /// Shot and read noise (off: the expected DN, quantised).
    pub noise: bool,
    /// The exposure relative to the frame's (brightest pixel at the sensor's `exposure` of
    /// full well at 1), drawn uniformly in this range: lower exposures are noisier.
    pub exposure: (f64, f64),
}

impl Default for BatchOptions {
    fn default() -> Self {
        BatchOptions {
            batch: 4,
            patch: 128,
            augment: true,
            noise: true,
            exposure: (1.0, 1.0),
        }
    }
}

/// A batch.
#[derive(Debug, Clone, PartialEq)]
pub struct Batch {
    pub batch: usize,
    pub patch: usize,
    /// `[batch, IN_CHANNELS, patch, patch]`.
    pub input: Vec<f32>,
    /// `[batch, OUT_CHANNELS, patch, patch]`.
    pub target: Vec<f32>,
    /// `[batch, 1, patch, patch]`: 1 inside the image circle.
    pub mask: Vec<f32>,
}

/// The source pixel of pixel (x, y) of the frame turned by D4 element `g` (0..8: a quarter
/// turn `g % 4` times, mirrored first when `g >= 4`) on an `n x n` grid centred on the axis.
pub fn d4_source(g: usize, x: usize, y: usize, n: usize) -> (usize, usize) {
    let m = n - 1;
    // Undo the turns: a quarter turn maps (x, y) to (m - y, x), its inverse (x, y) to (y, m - x).
    let (mut a, mut b) = (x, y);
    for _ in 0..g % 4 {
        (a, b) = (b, m - a);
    }
    if g >= 4 {
        a = m - a;
    }
    (a, b)
}

/// The digital number of a pixel that collects `e` electrons on average: a Poisson draw and
/// Gaussian read noise (`read`, the sensor's) when `noise`, then quantisation to the
/// sensor's bits over its full well, clamped to the range (as `render::sensor` exposes).
pub fn digitise(
    e: f64,
    noise: bool,
    s: &crate::render::sensor::SensorOptions,
    read: &Normal<f64>,
    rng: &mut impl Rng,
) -> f64 {
    let max_dn = ((1u64 << s.bits.min(16)) - 1) as f64;
    let e = e.max(0.0);
    let e = if noise {
        let shot = if e > 0.0 {
            Poisson::new(e).map_or(e, |d| d.sample(rng))
        } else {
            0.0
        };
        shot + read.sample(rng)
    } else {
        e
    };
    (e / s.full_well_e * max_dn).round().clamp(0.0, max_dn)
}

/// Draw a batch from `set` with `rng`.
pub fn draw(set: &FrameSet, o: &BatchOptions, rng: &mut impl Rng) -> Batch {
    draw_with(set, None, o, rng)
}

/// [`draw`], the input through the Wiener preconditioner `pre` when given: the noisy
/// flat-fielded capture is made over the patch and a margin of the kernel's half-width each
/// side (clipped to the frame; zeros beyond, as the whole image has), filtered, and the patch
/// kept.
pub fn draw_with(
    set: &FrameSet,
    pre: Option<&Precondition>,
    o: &BatchOptions,
    rng: &mut impl Rng,
) -> Batch {
    let (n, p) = (set.n, o.patch.min(set.n));
    let pp = p * p;
    let mut input = vec![0f32; o.batch * IN_CHANNELS * pp];
    let mut target = vec![0f32; o.batch * OUT_CHANNELS * pp];
    let mut mask = vec![0f32; o.batch * pp];
    let s = &set.sensor;
    let max_dn = ((1u64 << s.bits.min(16)) - 1) as f64;
    let fmax: [f32; 3] = [0, 1, 2].map(|c| set.flat_per_dpp[c].iter().copied().fold(0.0, f32::max));
    let read = Normal::new(0.0, s.read_noise_e.max(0.0)).expect("finite read noise");
    let half = 0.5 * n as f64;
    for b in 0..o.batch {
        let f = &set.frames[rng.random_range(0..set.frames.len())];
        let g = if o.augment { rng.random_range(0..8) } else { 0 };
        let (x0, y0) = (rng.random_range(0..=n - p), rng.random_range(0..=n - p));
        let (lo, hi) = o.exposure;
        let exposure = if hi > lo {
            rng.random_range(lo..=hi)
        } else {
            lo
        };
        let gain = f.gain * exposure;
        // DN per unit power at this exposure.
        let dpp = gain * max_dn / s.full_well_e;
        // One stream per sample, seeded from the batch's: the noise does not depend on how
        // the pixels are visited.
        let mut nrng = rand::rngs::StdRng::seed_from_u64(rng.random());
        // Pixel (x, y) of the turned frame: inside the image circle, and its noisy
        // flat-fielded capture per channel.
        let pixel = |x: usize, y: usize, nrng: &mut rand::rngs::StdRng| {
            let (sx, sy) = d4_source(g, x, y, n);
            let q = sy * n + sx;
            let inside = (0..3).all(|c| set.flat_per_dpp[c][q] > 1e-3 * fmax[c]);
            let v = [0, 1, 2].map(|c| {
                let e = f.power[c][q] as f64 * gain;
                let dn = digitise(e, o.noise, s, &read, nrng);
                let flat = set.flat_per_dpp[c][q] as f64 * dpp;
                if inside && flat > 0.0 {
                    (dn / flat) as f32
                } else {
                    0.0
                }
            });
            (inside, v, q)
        };
        let filtered = pre.map(|pre| {
            let m = pre.margin();
            let (rx0, ry0) = (x0.saturating_sub(m), y0.saturating_sub(m));
            let (rx1, ry1) = ((x0 + p + m).min(n), (y0 + p + m).min(n));
            let (w, h) = (rx1 - rx0, ry1 - ry0);
            let mut planes: [Vec<f32>; 3] = [0, 1, 2].map(|_| vec![0f32; w * h]);
            let mut inside = vec![false; w * h];
            for j in 0..h {
                for i in 0..w {
                    let (ins, v, _) = pixel(rx0 + i, ry0 + j, &mut nrng);
                    inside[j * w + i] = ins;
                    for c in 0..3 {
                        planes[c][j * w + i] = v[c];
                    }
                }
            }
            let r = pre
                .apply(&planes, w, h, &inside)
                .expect("planes of the region's size");
            (r, inside, rx0, ry0, w)
        });
        for j in 0..p {
            for i in 0..p {
                let (x, y) = (x0 + i, y0 + j);
                let o_px = j * p + i;
                let (inside, v, q) = match &filtered {
                    None => pixel(x, y, &mut nrng),
                    Some((r, inside, rx0, ry0, w)) => {
                        let (sx, sy) = d4_source(g, x, y, n);
                        let k = (y - ry0) * w + x - rx0;
                        (inside[k], [r[0][k], r[1][k], r[2][k]], sy * n + sx)
                    }
                };
                mask[b * pp + o_px] = inside as u8 as f32;
                for c in 0..3 {
                    input[(b * IN_CHANNELS + c) * pp + o_px] = v[c];
                    target[(b * OUT_CHANNELS + c) * pp + o_px] = f.ideal[c][q];
                }
                input[(b * IN_CHANNELS + 3) * pp + o_px] = ((x as f64 + 0.5 - half) / half) as f32;
                input[(b * IN_CHANNELS + 4) * pp + o_px] = ((y as f64 + 0.5 - half) / half) as f32;
            }
        }
    }
    Batch {
        batch: o.batch,
        patch: p,
        input,
        target,
        mask,
    }
}

/// Draw a batch from measured (or twin) pairs: patches of the flat-fielded captures and their
/// truths, turned by D4 as [`draw`] turns frames; the noise is the capture's own. The mask is
/// 1 where the white field lit the pixel (every channel's input nonzero there or the truth
/// nonzero).
pub fn draw_pairs(pairs: &super::pairs::Pairs, o: &BatchOptions, rng: &mut impl Rng) -> Batch {
    draw_pairs_with(pairs, None, o, rng)
}

/// [`draw_pairs`] with the inputs taken from `filtered` (the pairs' flat-fielded captures
/// through the preconditioner, [`precondition_pairs`]) when given; the mask stays the
/// captures'.
pub fn draw_pairs_with(
    pairs: &super::pairs::Pairs,
    filtered: Option<&[[Vec<f32>; 3]]>,
    o: &BatchOptions,
    rng: &mut impl Rng,
) -> Batch {
    let (n, p) = (pairs.n, o.patch.min(pairs.n));
    let pp = p * p;
    let mut input = vec![0f32; o.batch * IN_CHANNELS * pp];
    let mut target = vec![0f32; o.batch * OUT_CHANNELS * pp];
    let mut mask = vec![0f32; o.batch * pp];
    let half = 0.5 * n as f64;
    for b in 0..o.batch {
        let k = rng.random_range(0..pairs.pairs.len());
        let f = &pairs.pairs[k];
        let src = filtered.map_or(&f.input, |v| &v[k]);
        let g = if o.augment { rng.random_range(0..8) } else { 0 };
        let (x0, y0) = (rng.random_range(0..=n - p), rng.random_range(0..=n - p));
        for j in 0..p {
            for i in 0..p {
                let (x, y) = (x0 + i, y0 + j);
                let (sx, sy) = d4_source(g, x, y, n);
                let q = sy * n + sx;
                let o_px = j * p + i;
                let lit = (0..3).any(|c| f.input[c][q] > 0.0);
                mask[b * pp + o_px] = lit as u8 as f32;
                for c in 0..3 {
                    input[(b * IN_CHANNELS + c) * pp + o_px] = src[c][q];
                    target[(b * OUT_CHANNELS + c) * pp + o_px] = f.truth[c][q];
                }
                input[(b * IN_CHANNELS + 3) * pp + o_px] = ((x as f64 + 0.5 - half) / half) as f32;
                input[(b * IN_CHANNELS + 4) * pp + o_px] = ((y as f64 + 0.5 - half) / half) as f32;
            }
        }
    }
    Batch {
        batch: o.batch,
        patch: p,
        input,
        target,
        mask,
    }
}

/// Each pair's flat-fielded capture through `pre`, zero outside the white field's image
/// circle ([`super::precondition::lit`]).
pub fn precondition_pairs(
    pairs: &super::pairs::Pairs,
    pre: &Precondition,
) -> crate::error::Result<Vec<[Vec<f32>; 3]>> {
    let inside = super::precondition::lit(&pairs.white);
    pairs
        .pairs
        .iter()
        .map(|f| pre.apply(&f.input, pairs.n, pairs.n, &inside))
        .collect()
}

/// The network's input for a whole flat-fielded image (`n x n` per channel), padded with
/// zeros to `m x m` (`m >= n`; the coordinates are those of the real pixels, the pad's
/// continuing them): `[1, IN_CHANNELS, m, m]`.
pub fn whole(planes: &[Vec<f32>; 3], n: usize, m: usize) -> Vec<f32> {
    let mm = m * m;
    let mut v = vec![0f32; IN_CHANNELS * mm];
    let half = 0.5 * n as f64;
    for y in 0..m {
        for x in 0..m {
            let o = y * m + x;
            if x < n && y < n {
                for c in 0..3 {
                    v[c * mm + o] = planes[c][y * n + x];
                }
            }
            v[3 * mm + o] = ((x as f64 + 0.5 - half) / half) as f32;
            v[4 * mm + o] = ((y as f64 + 0.5 - half) / half) as f32;
        }
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn digitised_noise_has_the_sensor_models_mean_and_variance() {
        let s = crate::render::sensor::SensorOptions {
            bits: 16,
            ..Default::default()
        };
        let read = Normal::new(0.0, s.read_noise_e).unwrap();
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let e = 400.0;
        let k = 40_000;
        let e_per_dn = s.full_well_e / 65535.0;
        let draws: Vec<f64> = (0..k)
            .map(|_| digitise(e, true, &s, &read, &mut rng) * e_per_dn)
            .collect();
        let mean = draws.iter().sum::<f64>() / k as f64;
        let var = draws.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (k - 1) as f64;
        // Poisson + read + uniform quantisation (step^2 / 12), in electrons.
        let want = e + s.read_noise_e.powi(2) + e_per_dn.powi(2) / 12.0;
        // Standard errors: mean sqrt(want / k) = 0.1 e-; variance want sqrt(2 / k) = 0.7 %.
        assert!((mean - e).abs() < 0.5, "mean {mean}");
        assert!((var / want - 1.0).abs() < 0.03, "variance {var} vs {want}");
        // Without noise: the expectation, quantised.
        let q = digitise(e, false, &s, &read, &mut rng);
        assert_eq!(q, (e / e_per_dn).round());
        // Clamped to the range.
        assert_eq!(digitise(1e9, false, &s, &read, &mut rng), 65535.0);
    }

    #[test]
    fn d4_is_a_group_of_eight_distinct_pixel_permutations() {
        let n = 6;
        let mut seen = Vec::new();
        for g in 0..8 {
            let img: Vec<(usize, usize)> =
                (0..n * n).map(|i| d4_source(g, i % n, i / n, n)).collect();
            // A permutation of the grid.
            let mut s = img.clone();
            s.sort();
            s.dedup();
            assert_eq!(s.len(), n * n, "element {g} is not a permutation");
            // The centre's distance is kept (a symmetry about the axis).
            for (i, &(a, b)) in img.iter().enumerate() {
                let r2 = |x: usize, y: usize| {
                    let (u, v) = (2.0 * x as f64 - 5.0, 2.0 * y as f64 - 5.0);
                    u * u + v * v
                };
                assert_eq!(r2(i % n, i / n), r2(a, b));
            }
            seen.push(img);
        }
        let mut u = seen.clone();
        u.sort();
        u.dedup();
        assert_eq!(u.len(), 8);
        // Four quarter turns are the identity: element 1 applied four times.
        let mut p = (1usize, 0usize);
        for _ in 0..4 {
            p = d4_source(1, p.0, p.1, n);
        }
        assert_eq!(p, (1, 0));
    }
}
