//! MTF from a slanted edge, the e-SFR algorithm of ISO 12233 (as Burns's `sfrmat` implements
//! it), on one edge inside a rectangular region of interest ([`Roi`]) of a [`Plane`]:
//!
//! 1. **Orientation.** A near-vertical edge (the two sides of the ROI differ more than its top
//!    and bottom) is read as it is; a near-horizontal one is transposed first, so "rows" below
//!    run along the edge and "columns" across it.
//! 2. **Edge per row.** Each row is differentiated with the FIR filter `[-0.5, 0.5]` (a value
//!    between columns `c` and `c + 1`, placed at `c + 0.5`), weighted by a Hamming window
//!    (`sfrmat`'s `ahamming`: `0.54 + 0.46 cos(pi (i - mid) / wid)`, `wid` the larger distance
//!    from `mid` to an end) and the edge located as the centroid of the windowed derivative.
//!    The first pass centres the window on the ROI, the second on the line fitted to the first.
//! 3. **Line.** A least-squares line `x = x_m + b (r - r_m)` through the second pass's centroids;
//!    the angle is `atan(b)`, within [`MIN_ANGLE_DEG`]..=[`MAX_ANGLE_DEG`] of the axis.
//! 4. **ESF.** As ISO 12233:2017 does, only the first rows that hold a whole number of phase
//!    cycles of the slant (`round(floor(rows |b|) / |b|)`, all rows if that is none) are used;
//!    every pixel of them is projected onto the edge normal, `p = (c - x(r)) / sqrt(1 + b^2)`,
//!    and averaged into bins of `1 / OVERSAMPLING` pixel over the range of `p` that every row
//!    covers (an empty bin, possible at small angles, is interpolated from its neighbours).
//! 5. **LSF.** The ESF is differentiated with the same `[-0.5, 0.5]` filter, turned positive
//!    (so the edge's polarity does not matter), and weighted by a Hamming window centred on the
//!    LSF's peak, located as its centroid (as `sfrmat` does, so the centre moves continuously
//!    with the data).
//! 6. **MTF.** The modulus of the LSF's DFT, normalised to 1 at zero frequency, divided by the
//!    transfer of the `[-0.5, 0.5]` difference at the bin spacing `d = 1 / OVERSAMPLING`,
//!    `sinc(f d) = sin(pi f d) / (pi f d)`: the correction for the derivative filter's own
//!    roll-off that ISO 12233:2017 makes (limited to 10, as `sfrmat`'s `fir2fix`). `sfrmat3`/`4`
//!    differentiate the ESF with the three-tap `[0.5, 0, -0.5]` instead and correct for that
//!    filter's `sinc(2 f d)`; either way the filter's roll-off is removed.
//!
//! Frequencies are in cycles per pixel along the edge normal, from 0 to the first DFT frequency
//! at or above [`MAX_FREQUENCY`]. MTF50 is the first downward crossing of 0.5, interpolated
//! linearly between the two frequencies around it. The bins' own averaging (a box of width
//! `d` along the normal, transfer `sinc(f d)`, 0.4 % at 0.19 c/px) is not corrected, as in
//! ISO 12233. Deterministic: fixed summation order, no threads.

use super::image::{finite, Plane, WHERE};
use crate::error::{Error, Result};
use std::f64::consts::PI;

/// ESF bins per pixel along the edge normal.
pub const OVERSAMPLING: usize = 4;
/// Fewest ROI pixels along the edge.
pub const MIN_ROWS: usize = 20;
/// Fewest ROI pixels across the edge.
pub const MIN_COLUMNS: usize = 8;
/// Smallest edge angle from the image axis (degrees): below it the slant does not sweep the
/// pixel phases finely enough to fill the oversampled bins.
pub const MIN_ANGLE_DEG: f64 = 2.0;
/// Largest edge angle from the image axis (degrees).
pub const MAX_ANGLE_DEG: f64 = 20.0;
/// Smallest Michelson contrast `|R - L| / (|R| + |L|)` between the means of the two pixels
/// nearest each side of the ROI (across the edge) for an edge to be found.
pub const MIN_CONTRAST: f64 = 0.02;
/// Least distance (pixels, along the normal) from the fitted edge to either side of the ROI,
/// on every row.
pub const MIN_MARGIN: f64 = 4.0;
/// The MTF is reported up to the first frequency at or above this (cycles per pixel).
pub const MAX_FREQUENCY: f64 = 1.0;
/// The largest factor by which the derivative correction may raise the MTF (`sfrmat`'s limit).
const MAX_CORRECTION: f64 = 10.0;

/// A region of interest: columns `x0 .. x0 + width`, rows `y0 .. y0 + height` (pixels).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Roi {
    /// First column (x, pixels from the left).
    pub x0: usize,
    /// First row (y, pixels from the top).
    pub y0: usize,
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
}

/// Which way the edge runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Orientation {
    /// Near-vertical (the ROI's left and right differ): the MTF is along x.
    Vertical,
    /// Near-horizontal (the ROI's top and bottom differ): read transposed, MTF along y.
    Horizontal,
}

/// The e-SFR of one slanted edge.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EdgeMtf {
    /// Cycles per pixel along the edge normal, from 0, evenly spaced, the last at or above
    /// [`MAX_FREQUENCY`].
    pub frequencies: Vec<f64>,
    /// The MTF at each frequency, 1 at zero.
    pub mtf: Vec<f64>,
    /// The edge's angle from the image axis it runs along (degrees): for a vertical edge
    /// positive where its column grows with the row, for a horizontal one where its row grows
    /// with the column.
    pub angle_deg: f64,
    /// Which way the edge runs.
    pub orientation: Orientation,
    /// First downward crossing of 0.5 (cycles per pixel), or `None` where the MTF stays at or
    /// above 0.5 over the reported range.
    pub mtf50: Option<f64>,
    /// ROI pixels along the edge that went into the ESF (a whole number of phase cycles).
    pub rows_used: usize,
}

/// The e-SFR of the slanted edge inside `roi` of `image`.
pub fn slanted_edge(image: &Plane, roi: Roi) -> Result<EdgeMtf> {
    let Roi {
        x0,
        y0,
        width,
        height,
    } = roi;
    let inside = |start: usize, len: usize, size: usize| {
        len > 0 && start.checked_add(len).is_some_and(|end| end <= size)
    };
    if !(inside(x0, width, image.width()) && inside(y0, height, image.height())) {
        return Err(Error::input(
            WHERE,
            "edge ROI",
            format!(
                "x0 {x0}, y0 {y0}, {width} x {height} reaches outside the {} x {} image (allowed: a non-empty ROI inside the image)",
                image.width(),
                image.height()
            ),
        ));
    }
    let orientation = orient(image, roi);
    // `a[r * cols + c]`: rows along the edge, columns across it.
    let (rows, cols) = match orientation {
        Orientation::Vertical => (height, width),
        Orientation::Horizontal => (width, height),
    };
    let mut a = Vec::with_capacity(rows * cols);
    for r in 0..rows {
        for c in 0..cols {
            a.push(match orientation {
                Orientation::Vertical => image.at(y0 + r, x0 + c),
                Orientation::Horizontal => image.at(y0 + c, x0 + r),
            });
        }
    }
    if rows < MIN_ROWS || cols < MIN_COLUMNS {
        return Err(Error::input(
            WHERE,
            "edge ROI",
            format!(
                "{rows} px along the edge and {cols} px across it (allowed: at least {MIN_ROWS} along and {MIN_COLUMNS} across)"
            ),
        ));
    }
    let (left, right) = side_means(rows, cols, |r, c| a[r * cols + c]);
    let (left, right) = (finite(left, "edge mtf")?, finite(right, "edge mtf")?);
    // Halved, so finite sides never overflow.
    let scale = 0.5 * left.abs() + 0.5 * right.abs();
    let contrast = if scale > 0.0 {
        (0.5 * right - 0.5 * left).abs() / scale
    } else {
        0.0
    };
    if contrast < MIN_CONTRAST {
        return Err(Error::input(
            WHERE,
            "edge ROI",
            format!(
                "no edge found: Michelson contrast {contrast:.4} between the ROI's two sides (allowed: at least {MIN_CONTRAST})"
            ),
        ));
    }
    let step = right - left;

    // Edge per row, two passes.
    let first = centroids(&a, rows, cols, step, |_| (cols as f64 - 2.0) / 2.0)?;
    let (xm, rm, b) = fit(&first);
    let line = |r: f64| xm + b * (r - rm);
    let second = centroids(&a, rows, cols, step, |r| line(r as f64) - 0.5)?;
    let (xm, rm, b) = fit(&second);
    let line = |r: f64| xm + b * (r - rm);
    let angle_deg = finite(b.atan().to_degrees(), "edge mtf")?;
    if !(MIN_ANGLE_DEG..=MAX_ANGLE_DEG).contains(&angle_deg.abs()) {
        return Err(Error::input(
            WHERE,
            "edge ROI",
            format!(
                "the edge is {angle_deg:.2} deg from the {} axis (allowed: {MIN_ANGLE_DEG} to {MAX_ANGLE_DEG} deg either way)",
                match orientation {
                    Orientation::Vertical => "vertical",
                    Orientation::Horizontal => "horizontal",
                }
            ),
        ));
    }
    let cos = 1.0 / (1.0 + b * b).sqrt();
    // The range of normal distance every row covers.
    let (mut p_lo, mut p_hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for r in 0..rows {
        p_lo = p_lo.max(-line(r as f64) * cos);
        p_hi = p_hi.min((cols as f64 - 1.0 - line(r as f64)) * cos);
    }
    if !(p_lo <= -MIN_MARGIN && p_hi >= MIN_MARGIN) {
        return Err(Error::input(
            WHERE,
            "edge ROI",
            format!(
                "the edge comes within {:.2} px of the ROI's side (allowed: at least {MIN_MARGIN} px of ROI on both sides of the edge on every row)",
                (-p_lo).min(p_hi).max(0.0)
            ),
        ));
    }
    let phase_cycles = (rows as f64 * b.abs()).floor();
    let rows_used = if phase_cycles >= 1.0 {
        ((phase_cycles / b.abs()).round() as usize).clamp(1, rows)
    } else {
        rows
    };

    // ESF in bins of 1 / OVERSAMPLING px from p_lo.
    let over = OVERSAMPLING as f64;
    let bins = ((p_hi - p_lo) * over).floor() as usize;
    let mut sum = vec![0.0; bins];
    let mut count = vec![0usize; bins];
    for r in 0..rows_used {
        let x = line(r as f64);
        for c in 0..cols {
            let k = (((c as f64 - x) * cos - p_lo) * over).floor();
            if k >= 0.0 && (k as usize) < bins {
                sum[k as usize] += a[r * cols + c];
                count[k as usize] += 1;
            }
        }
    }
    let esf = fill_bins(&sum, &count);

    // LSF: [-0.5, 0.5], positive, Hamming-windowed about its centroid.
    let mut lsf: Vec<f64> = esf.windows(2).map(|w| 0.5 * (w[1] - w[0])).collect();
    if lsf.iter().sum::<f64>() < 0.0 {
        lsf.iter_mut().for_each(|v| *v = -*v);
    }
    let m = lsf.len();
    let mid = centroid(&lsf, |i| i as f64)
        .map(|c| c.clamp(0.0, (m - 1) as f64))
        .ok_or_else(|| no_edge("the line spread function sums to zero"))?;
    let window = hamming(m, mid);
    let windowed: Vec<f64> = lsf.iter().zip(&window).map(|(v, w)| v * w).collect();

    // DFT up to MAX_FREQUENCY, normalised, derivative-corrected.
    let spacing = 1.0 / over;
    let df = 1.0 / (m as f64 * spacing);
    let top = ((MAX_FREQUENCY / df).ceil() as usize).min(m / 2);
    let dc = dft_modulus(&windowed, 0);
    if !(dc.is_finite() && dc > 0.0) {
        return Err(no_edge("the windowed line spread function sums to zero"));
    }
    let mut frequencies = Vec::with_capacity(top + 1);
    let mut mtf = Vec::with_capacity(top + 1);
    for k in 0..=top {
        let f = k as f64 * df;
        let correction = (1.0 / sinc(f * spacing)).min(MAX_CORRECTION);
        frequencies.push(f);
        mtf.push(finite(
            dft_modulus(&windowed, k) / dc * correction,
            "edge mtf",
        )?);
    }
    let mtf50 = mtf50(&frequencies, &mtf);
    Ok(EdgeMtf {
        frequencies,
        mtf,
        angle_deg,
        orientation,
        mtf50,
        rows_used,
    })
}

/// The first downward crossing of 0.5 along `values` (`values[k] >= 0.5 > values[k + 1]`),
/// interpolated linearly in `frequencies`.
pub(crate) fn mtf50(frequencies: &[f64], values: &[f64]) -> Option<f64> {
    (0..values.len().saturating_sub(1)).find_map(|k| {
        let (v0, v1) = (values[k], values[k + 1]);
        (v0 >= 0.5 && v1 < 0.5).then(|| {
            let (f0, f1) = (frequencies[k], frequencies[k + 1]);
            f0 + (v0 - 0.5) / (v0 - v1) * (f1 - f0)
        })
    })
}

/// Vertical unless the ROI's top and bottom (two rows each) differ more than its left and
/// right (two columns each).
fn orient(image: &Plane, roi: Roi) -> Orientation {
    let (w, h) = (roi.width, roi.height);
    let (l, r) = side_means(h, w, |i, j| image.at(roi.y0 + i, roi.x0 + j));
    let (t, b) = side_means(w, h, |i, j| image.at(roi.y0 + j, roi.x0 + i));
    if (b - t).abs() > (r - l).abs() {
        Orientation::Horizontal
    } else {
        Orientation::Vertical
    }
}

/// Means of the first two and of the last two of `across` columns (one each where there are
/// fewer than four) over `along` rows of `at(row, column)`.
fn side_means(along: usize, across: usize, at: impl Fn(usize, usize) -> f64) -> (f64, f64) {
    let k = (across / 2).clamp(1, 2);
    let mean = |cols: std::ops::Range<usize>| {
        let mut s = 0.0;
        for i in 0..along {
            for j in cols.clone() {
                s += at(i, j);
            }
        }
        s / (k * along) as f64
    };
    (mean(0..k), mean(across - k..across))
}

/// The edge's column on each row: the centroid of the row's `[-0.5, 0.5]` derivative weighted
/// by a Hamming window centred at derivative index `centre(row)`. Index `c` of the derivative
/// sits at column `c + 0.5`.
fn centroids(
    a: &[f64],
    rows: usize,
    cols: usize,
    step: f64,
    centre: impl Fn(usize) -> f64,
) -> Result<Vec<f64>> {
    let n = cols - 1;
    let mut out = Vec::with_capacity(rows);
    for r in 0..rows {
        let row = &a[r * cols..(r + 1) * cols];
        let mid = centre(r).clamp(0.0, (n - 1) as f64);
        let w = hamming(n, mid);
        let d: Vec<f64> = (0..n).map(|c| 0.5 * (row[c + 1] - row[c]) * w[c]).collect();
        let total: f64 = d.iter().sum();
        // The windowed derivative must carry the edge's sign and a fair part of its step (the
        // window is at least 0.08 anywhere).
        if !(total.is_finite() && total * step.signum() >= 0.005 * step.abs()) {
            return Err(no_edge(&format!(
                "row {r} along the edge has no step of the edge's sign"
            )));
        }
        let x = centroid(&d, |c| c as f64 + 0.5).unwrap_or(f64::NAN);
        out.push(finite(x, "edge mtf")?);
    }
    Ok(out)
}

/// `sum(pos(i) v_i) / sum(v_i)`, or `None` where the sum is zero.
fn centroid(v: &[f64], pos: impl Fn(usize) -> f64) -> Option<f64> {
    let total: f64 = v.iter().sum();
    let moment: f64 = v.iter().enumerate().map(|(i, x)| pos(i) * x).sum();
    (total != 0.0)
        .then(|| moment / total)
        .filter(|c| c.is_finite())
}

/// Least-squares line `x = x_m + b (r - r_m)` through `(r, xs[r])`: `(x_m, r_m, b)`.
fn fit(xs: &[f64]) -> (f64, f64, f64) {
    let n = xs.len() as f64;
    let rm = (n - 1.0) / 2.0;
    let xm = xs.iter().sum::<f64>() / n;
    let (mut sxy, mut sxx) = (0.0, 0.0);
    for (r, x) in xs.iter().enumerate() {
        let dr = r as f64 - rm;
        sxy += dr * (x - xm);
        sxx += dr * dr;
    }
    (xm, rm, sxy / sxx)
}

/// `sfrmat`'s `ahamming(n, mid)` with 0-based indices: `0.54 + 0.46 cos(pi (i - mid) / wid)`,
/// `wid` the larger of `mid` and `n - 1 - mid`.
fn hamming(n: usize, mid: f64) -> Vec<f64> {
    let wid = mid.max((n - 1) as f64 - mid);
    (0..n)
        .map(|i| {
            if wid > 0.0 {
                0.54 + 0.46 * (PI * (i as f64 - mid) / wid).cos()
            } else {
                1.0
            }
        })
        .collect()
}

/// Bin means; an empty bin takes the linear interpolation of its nearest filled neighbours
/// (the nearest one's value at either end).
fn fill_bins(sum: &[f64], count: &[usize]) -> Vec<f64> {
    let filled: Vec<usize> = (0..sum.len()).filter(|&k| count[k] > 0).collect();
    let mean = |k: usize| sum[k] / count[k] as f64;
    (0..sum.len())
        .map(|k| {
            if count[k] > 0 {
                return mean(k);
            }
            let after = filled.partition_point(|&j| j < k);
            match (after.checked_sub(1).map(|i| filled[i]), filled.get(after)) {
                (Some(lo), Some(&hi)) => {
                    let t = (k - lo) as f64 / (hi - lo) as f64;
                    mean(lo) + t * (mean(hi) - mean(lo))
                }
                (Some(lo), None) => mean(lo),
                (None, Some(&hi)) => mean(hi),
                (None, None) => 0.0,
            }
        })
        .collect()
}

/// `|sum_j v_j exp(-2 pi i k j / n)|`, the phase reduced exactly as `(k j) mod n`.
fn dft_modulus(v: &[f64], k: usize) -> f64 {
    let n = v.len();
    let (mut re, mut im) = (0.0, 0.0);
    for (j, x) in v.iter().enumerate() {
        let phase = 2.0 * PI * ((k * j) % n) as f64 / n as f64;
        re += x * phase.cos();
        im -= x * phase.sin();
    }
    re.hypot(im)
}

/// `sin(pi x) / (pi x)`, 1 at 0.
fn sinc(x: f64) -> f64 {
    if x == 0.0 {
        1.0
    } else {
        (PI * x).sin() / (PI * x)
    }
}

fn no_edge(why: &str) -> Error {
    Error::input(
        WHERE,
        "edge ROI",
        format!("no edge found: {why} (allowed: one straight edge crossing the ROI, contrast at least {MIN_CONTRAST})"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hamming_is_sfrmats() {
        let w = hamming(5, 2.0);
        assert!((w[2] - 1.0).abs() < 1e-15 && (w[0] - 0.08).abs() < 1e-15);
        assert!((w[1] - w[3]).abs() < 1e-15);
        let off = hamming(5, 1.0);
        assert!((off[4] - 0.08).abs() < 1e-15 && (off[1] - 1.0).abs() < 1e-15);
    }

    #[test]
    fn empty_bins_are_interpolated() {
        let v = fill_bins(&[1.0, 0.0, 0.0, 4.0, 0.0], &[1, 0, 0, 1, 0]);
        assert_eq!(v, vec![1.0, 2.0, 3.0, 4.0, 4.0]);
    }

    /// A 6 deg edge drawn as a clamped linear ramp two pixels wide.
    fn ramp(scale: f64) -> Vec<f64> {
        let t = 6f64.to_radians().tan();
        (0..40 * 40)
            .map(|i| {
                let (x, y) = ((i % 40) as f64, (i / 40) as f64);
                scale * (0.2 + 0.6 * ((x - 20.0 - t * (y - 20.0)) / 2.0 + 0.5).clamp(0.0, 1.0))
            })
            .collect()
    }

    #[test]
    fn scale_free_and_never_nan() {
        let roi = Roi {
            x0: 4,
            y0: 2,
            width: 32,
            height: 36,
        };
        let base = ramp(1.0);
        let m = slanted_edge(&Plane::new(&base, 40, 40, "a").unwrap(), roi).unwrap();
        assert!((m.angle_deg - 6.0).abs() < 0.05, "{}", m.angle_deg);
        for scale in [1e-300, 1e300, 1.7e308] {
            let d = ramp(scale);
            match slanted_edge(&Plane::new(&d, 40, 40, "a").unwrap(), roi) {
                Ok(s) => {
                    for (a, b) in s.mtf.iter().zip(&m.mtf) {
                        assert!((a - b).abs() < 1e-9, "scale {scale}: {a} vs {b}");
                    }
                }
                Err(e) => assert!(e.to_string().contains("overflow"), "{e}"),
            }
        }
    }

    #[test]
    fn mtf50_interpolates_the_first_crossing() {
        let f = [0.0, 0.1, 0.2, 0.3];
        let got = mtf50(&f, &[1.0, 0.75, 0.25, 0.6]).unwrap();
        assert!((got - 0.15).abs() < 1e-15, "{got}");
        assert_eq!(mtf50(&f, &[1.0, 0.9, 0.8, 0.5]), None);
    }
}
