//! Stage 2's measured pairs: a folder a user fills from the lab (or the digital twin fills in
//! simulation), read with the checks a measured pair needs before a network may learn from it.
//!
//! Layout (`pairs.json` in the folder, paths relative to it):
//!
//! ```json
//! { "simulated": false,
//!   "source": "free text: camera, date, display",
//!   "bits": 8,
//!   "white": "white.png",
//!   "pairs": [ { "capture": "p000_capture.png", "truth": "p000_truth.png" }, ... ] }
//! ```
//!
//! A pair may also name its `"scene"` when the truth is a built-in target (`"builtin:bars"`),
//! so an evaluation measures that target's figures (the bar contrast at the centre and edge).
//!
//! * `capture`: the camera's digital numbers, RGB PNG of `bits` (8 or 16), as `metafab render`
//!   writes `capture.png`: linear, not gamma-encoded, every pair the same size.
//! * `white`: a capture of a uniform white target at the pairs' exposure (the lab's flat
//!   field): it carries the real camera's vignetting and colour response, and turns each
//!   capture into the flat-fielded input every restorer takes (capture / white, white = 1).
//! * `truth`: what the capture should restore to, registered to it pixel for pixel: an sRGB
//!   PNG (8 or 16 bits, the image shown on the display; decoded to linear) or a `.npy` of
//!   `[n, n, 3]` linear values (white = 1).
//! * `simulated`: true for the digital twin's pairs, which every report then labels simulated.
//!
//! Checks, each a one-line error naming the file and what is allowed: sizes equal, bit depths
//! as declared, finite truths, the white capture lit (its median channel above 5 % of full
//! scale) and at most 1 % of a capture's pixels saturated, and the registration: the centre
//! of the cross-correlation's top between the flat-fielded capture's and the truth's
//! gradients must lie within 1 pixel of zero shift (a pair shifted by more teaches the
//! network to shift images).

use crate::error::{Error, Result};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A checked pair, in memory.
#[derive(Debug, Clone)]
pub struct Pair {
    pub capture: PathBuf,
    /// The scene named in `pairs.json` (optional).
    pub scene: Option<String>,
    /// The capture's digital numbers per channel, as read (values of the declared depth).
    pub dn: [Vec<f32>; 3],
    /// The flat-fielded capture per channel (white = 1).
    pub input: [Vec<f32>; 3],
    /// The truth per channel (linear, white = 1).
    pub truth: [Vec<f32>; 3],
}

/// A checked folder of pairs.
#[derive(Debug, Clone)]
pub struct Pairs {
    pub dir: PathBuf,
    pub simulated: bool,
    pub source: String,
    pub n: usize,
    pub pairs: Vec<Pair>,
    /// The measured registration of each pair (pixels, x and y).
    pub shifts: Vec<[f64; 2]>,
    /// The white capture's digital numbers per channel.
    pub white: [Vec<f32>; 3],
    /// The declared bit depth.
    pub bits: u32,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    simulated: bool,
    #[serde(default)]
    source: String,
    bits: u32,
    white: String,
    pairs: Vec<Entry>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Entry {
    capture: String,
    truth: String,
    /// What the truth shows, when it is a built-in target (`builtin:bars`, ...): the
    /// evaluation then measures its figures (optional).
    #[serde(default)]
    scene: Option<String>,
}

/// The most pairs a folder may list (each is decoded in memory).
pub const MAX_PAIRS: usize = 10_000;
/// The largest side of a pair's images.
pub const MAX_SIDE: u32 = 8192;

/// Read an RGB PNG of `bits` as three planes of DN.
fn read_dn(path: &Path, bits: u32) -> Result<(usize, [Vec<f32>; 3])> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let mut dec =
        image::ImageReader::with_format(std::io::Cursor::new(&bytes), image::ImageFormat::Png);
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(MAX_SIDE);
    limits.max_image_height = Some(MAX_SIDE);
    dec.limits(limits);
    let img = dec.decode().map_err(|e| {
        Error::input(
            path,
            "png",
            format!("{e} (allowed: an RGB PNG of at most {MAX_SIDE} pixels a side)"),
        )
    })?;
    let have = match img.color() {
        image::ColorType::Rgb8 => 8,
        image::ColorType::Rgb16 => 16,
        c => {
            return Err(Error::input(
                path,
                "colour type",
                format!("{c:?} (allowed: RGB, 8 or 16 bits)"),
            ))
        }
    };
    if have != bits {
        return Err(Error::input(
            path,
            "bit depth",
            format!("{have} bits, but pairs.json says {bits} (allowed: every capture at the declared depth)"),
        ));
    }
    if img.width() != img.height() {
        return Err(Error::input(
            path,
            "size",
            format!(
                "{} x {} (allowed: square captures, as metafab render writes)",
                img.width(),
                img.height()
            ),
        ));
    }
    let n = img.width() as usize;
    let rgb = img.to_rgb16();
    let scale = if bits == 8 { 1.0 / 257.0 } else { 1.0 };
    let planes = [0, 1, 2].map(|c| {
        rgb.pixels()
            .map(|p| (p.0[c] as f64 * scale) as f32)
            .collect()
    });
    Ok((n, planes))
}

/// Read a truth: an sRGB PNG (decoded to linear) or a `[n, n, 3]` `.npy` of linear values.
fn read_truth(path: &Path, n: usize) -> Result<[Vec<f32>; 3]> {
    let ext = path
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    match ext.as_str() {
        "npy" => {
            let (shape, data) = crate::npy::read_npy(path, (n * n * 3 * 8) as u64 + 4096)?;
            if shape != [n, n, 3] {
                return Err(Error::input(
                    path,
                    "shape",
                    format!("{shape:?} (allowed: [{n}, {n}, 3], the capture's size)"),
                ));
            }
            if let Some(i) = data.iter().position(|v| !v.is_finite()) {
                return Err(Error::input(
                    path,
                    format!("value {i}"),
                    format!("{} (allowed: finite linear values)", data[i]),
                ));
            }
            Ok([0, 1, 2].map(|c| (0..n * n).map(|i| data[i * 3 + c] as f32).collect()))
        }
        "png" => {
            let img = image::open(path).map_err(|e| {
                Error::input(
                    path,
                    "png",
                    format!("{e} (allowed: an sRGB PNG, 8 or 16 bits)"),
                )
            })?;
            if img.width() as usize != n || img.height() as usize != n {
                return Err(Error::input(
                    path,
                    "size",
                    format!(
                        "{} x {} (allowed: {n} x {n}, the capture's size)",
                        img.width(),
                        img.height()
                    ),
                ));
            }
            let rgb = img.to_rgb32f();
            Ok([0, 1, 2].map(|c| {
                rgb.pixels()
                    .map(|p| crate::render::scene::srgb_to_linear(p.0[c]))
                    .collect()
            }))
        }
        _ => Err(Error::input(
            path,
            "extension",
            format!("{ext:?} (allowed: .png, sRGB, or .npy, linear [n, n, 3])"),
        )),
    }
}

/// Gradient magnitude of the channel mean (the registration compares edges, not levels,
/// so a capture's residual blur and colour cast do not bias it).
fn edges(p: &[Vec<f32>; 3], n: usize) -> Vec<f64> {
    let m: Vec<f64> = (0..n * n)
        .map(|i| (p[0][i] + p[1][i] + p[2][i]) as f64 / 3.0)
        .collect();
    let mut g = vec![0.0; n * n];
    for y in 1..n.saturating_sub(1) {
        for x in 1..n - 1 {
            let i = y * n + x;
            let gx = m[i + 1] - m[i - 1];
            let gy = m[i + n] - m[i - n];
            g[i] = (gx * gx + gy * gy).sqrt();
        }
    }
    g
}

/// The shift (x, y) of `b` against `a`: the centroid of the cross-correlation's top, over
/// +-`r` pixels. A capture is blurred where its truth is sharp, so the correlation of their
/// edges has a plateau, not a peak, as wide as the blur: its maximum falls anywhere on it,
/// but a symmetric blur's plateau is centred on the true shift, and so is its centroid (the
/// correlation above 90 % of its range, weighted by the excess).
pub fn registration(a: &[f64], b: &[f64], n: usize, r: usize) -> [f64; 2] {
    let ri = r as isize;
    let w = 2 * r + 1;
    let mut c = vec![0.0; w * w];
    let (lo, hi) = (r, n.saturating_sub(r));
    for dy in -ri..=ri {
        for dx in -ri..=ri {
            let mut s = 0.0;
            for y in lo..hi {
                let yb = (y as isize + dy) as usize;
                for x in lo..hi {
                    let xb = (x as isize + dx) as usize;
                    s += a[y * n + x] * b[yb * n + xb];
                }
            }
            c[((dy + ri) as usize) * w + (dx + ri) as usize] = s;
        }
    }
    let (mn, mx) = c
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| {
            (l.min(v), h.max(v))
        });
    let t = mx - 0.1 * (mx - mn);
    let (mut sw, mut sx, mut sy) = (0.0, 0.0, 0.0);
    for (i, &v) in c.iter().enumerate() {
        let e = v - t;
        if e > 0.0 {
            sw += e;
            sx += e * ((i % w) as f64 - ri as f64);
            sy += e * ((i / w) as f64 - ri as f64);
        }
    }
    if sw > 0.0 {
        [sx / sw, sy / sw]
    } else {
        [0.0, 0.0]
    }
}

/// Read and check the folder `dir`.
pub fn load(dir: &Path) -> Result<Pairs> {
    let mpath = dir.join("pairs.json");
    let text = crate::io::read_text(&mpath)?;
    let m: Manifest = serde_json::from_str(&text).map_err(|e| {
        Error::input(
            &mpath,
            format!("line {}", e.line()),
            format!("{e} (allowed: simulated, source, bits, white, pairs [{{capture, truth}}])"),
        )
    })?;
    if m.bits != 8 && m.bits != 16 {
        return Err(Error::input(
            &mpath,
            "bits",
            format!("{} (allowed: 8 or 16)", m.bits),
        ));
    }
    if m.pairs.is_empty() || m.pairs.len() > MAX_PAIRS {
        return Err(Error::input(
            &mpath,
            "pairs",
            format!("{} listed (allowed: 1 to {MAX_PAIRS})", m.pairs.len()),
        ));
    }
    let full = ((1u64 << m.bits) - 1) as f32;
    let wpath = dir.join(&m.white);
    let (n, white) = read_dn(&wpath, m.bits)?;
    let mut wmed: Vec<f32> = white[1].clone();
    wmed.sort_by(f32::total_cmp);
    if wmed[wmed.len() / 2] < 0.05 * full {
        return Err(Error::input(
            &wpath,
            "level",
            format!(
                "median G {} DN of {full} (allowed: a lit white field, median above 5 % of full scale)",
                wmed[wmed.len() / 2]
            ),
        ));
    }
    let wmax: [f32; 3] = [0, 1, 2].map(|c| white[c].iter().copied().fold(0.0, f32::max));
    let mut pairs = Vec::new();
    let mut shifts = Vec::new();
    for (k, e) in m.pairs.iter().enumerate() {
        let cpath = dir.join(&e.capture);
        let (cn, dn) = read_dn(&cpath, m.bits)?;
        if cn != n {
            return Err(Error::input(
                &cpath,
                "size",
                format!("{cn} x {cn}, but the white capture is {n} x {n} (allowed: every capture the same size)"),
            ));
        }
        let sat = dn.iter().flatten().filter(|&&v| v >= full).count();
        if sat * 100 > 3 * n * n {
            return Err(Error::input(
                &cpath,
                "saturation",
                format!(
                    "{:.1} % of the values at full scale (allowed: at most 1 %)",
                    100.0 * sat as f64 / (3 * n * n) as f64
                ),
            ));
        }
        let input = [0, 1, 2].map(|c| {
            dn[c]
                .iter()
                .zip(&white[c])
                .map(|(&v, &w)| if w > 1e-3 * wmax[c] { v / w } else { 0.0 })
                .collect::<Vec<f32>>()
        });
        let tpath = dir.join(&e.truth);
        let truth = read_truth(&tpath, n)?;
        let r = (n / 16).clamp(4, 16);
        let s = registration(&edges(&input, n), &edges(&truth, n), n, r);
        if s[0].abs() > 1.0 || s[1].abs() > 1.0 {
            let at_edge = s[0].abs() >= r as f64 - 0.5 || s[1].abs() >= r as f64 - 0.5;
            return Err(Error::input(
                &tpath,
                format!("pair {k}"),
                format!(
                    "the truth is shifted by {}({:.1}, {:.1}) px from its capture (allowed: registered within 1 px)",
                    if at_edge { "at least " } else { "" },
                    s[0],
                    s[1]
                ),
            ));
        }
        shifts.push(s);
        pairs.push(Pair {
            capture: cpath,
            scene: e.scene.clone(),
            dn,
            input,
            truth,
        });
    }
    Ok(Pairs {
        dir: dir.to_path_buf(),
        simulated: m.simulated,
        source: m.source,
        n,
        pairs,
        shifts,
        white,
        bits: m.bits,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn registration_finds_a_known_shift_to_a_fifth_of_a_pixel() {
        let n = 64;
        let f = |x: f64, y: f64| (-((x - 30.0).powi(2) + (y - 28.0).powi(2)) / 18.0).exp();
        let a: Vec<f64> = (0..n * n)
            .map(|i| f((i % n) as f64, (i / n) as f64))
            .collect();
        for (dx, dy) in [(0.0, 0.0), (2.0, -1.0), (0.4, 0.3), (-3.0, 2.5)] {
            let b: Vec<f64> = (0..n * n)
                .map(|i| f((i % n) as f64 - dx, (i / n) as f64 - dy))
                .collect();
            let s = registration(&a, &b, n, 4);
            assert!(
                (s[0] - dx).abs() < 0.2 && (s[1] - dy).abs() < 0.2,
                "({dx}, {dy}) found as {s:?}"
            );
        }
    }
}
