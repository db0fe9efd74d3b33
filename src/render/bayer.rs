//! The colour filter array: an RGGB Bayer mosaic and its demosaicing. Pixel `(x, y)` (column
//! `x` right, row `y` down, from the capture's top-left pixel) measures
//!
//! ```text
//!          x even  x odd
//! y even     R       G
//! y odd      G       B
//! ```
//!
//! so R is at (0, 0), G at (1, 0) and (0, 1), B at (1, 1). The mosaic keeps, at each pixel,
//! the one binned channel its filter passes, before any noise ([`super::sensor::capture`]
//! exposes and digitises that one value); the demosaic fills the two missing channels from
//! the neighbours:
//!
//! * [`Demosaic::Bilinear`]: the mean of the nearest same-colour neighbours (the 4 orthogonal
//!   G at an R or B site; the 2 horizontal or vertical R or B at a G site; the 4 diagonal R or B
//!   at a B or R site). Exact for any image linear in x and y, away from the border.
//! * [`Demosaic::Malvar`]: H. S. Malvar, L.-W. He and R. Cutler, "High-quality linear
//!   interpolation for demosaicing of Bayer-patterned color images", Proc. IEEE ICASSP 2004,
//!   vol. 3, pp. 485-488. Bilinear interpolation corrected by the Laplacian of the channel the
//!   pixel measures, with the paper's gains alpha = 1/2 (G at R or B), beta = 5/8 (R or B at
//!   G) and gamma = 3/4 (R at B, B at R); the resulting 5 x 5 filters (the paper's Fig. 2, in
//!   eighths) are [`MALVAR_G_AT_RB`], [`MALVAR_RB_AT_G_ROW`] (the wanted colour left and right),
//!   its transpose (the wanted colour above and below) and [`MALVAR_RB_AT_BR`].
//!
//! Every filter's weights on the wanted colour sum to 1 and its weights on the measured colour
//! to 0, so a constant-colour image survives mosaic and demosaic exactly. Borders are mirrored
//! without repeating the edge pixel (index -1 reads 1, index m reads m - 2), which keeps the
//! filter colour of every mirrored neighbour. Deterministic: fixed loops, no threads.

use crate::error::{Error, Result};
use serde::Serialize;

/// How the mosaic is turned back into three channels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Demosaic {
    Bilinear,
    Malvar,
}

impl Demosaic {
    /// `bilinear` or `malvar` (the `--bayer` flag's values).
    pub fn parse(s: &str) -> Result<Demosaic> {
        match s {
            "bilinear" => Ok(Demosaic::Bilinear),
            "malvar" => Ok(Demosaic::Malvar),
            _ => Err(Error::input(
                "--bayer",
                s,
                "allowed: bilinear (nearest same-colour neighbours) or malvar (Malvar-He-Cutler 2004 gradient-corrected 5x5 filters)",
            )),
        }
    }
}

/// The channel (0 R, 1 G, 2 B) the filter at column `x`, row `y` passes (RGGB).
pub fn channel_at(x: usize, y: usize) -> usize {
    match (x % 2, y % 2) {
        (0, 0) => 0,
        (1, 1) => 2,
        _ => 1,
    }
}

/// The mosaic of three `m x m` channels: each pixel keeps its filter's channel.
pub fn mosaic(channels: &[Vec<f64>; 3], m: usize) -> Vec<f64> {
    (0..m * m)
        .map(|i| channels[channel_at(i % m, i / m)][i])
        .collect()
}

/// A 5 x 5 filter in eighths, `[row][column]`, centred on the pixel.
pub type Filter = [[f64; 5]; 5];

/// Malvar-He-Cutler: G at an R or B site (alpha = 1/2).
pub const MALVAR_G_AT_RB: Filter = [
    [0.0, 0.0, -1.0, 0.0, 0.0],
    [0.0, 0.0, 2.0, 0.0, 0.0],
    [-1.0, 2.0, 4.0, 2.0, -1.0],
    [0.0, 0.0, 2.0, 0.0, 0.0],
    [0.0, 0.0, -1.0, 0.0, 0.0],
];

/// Malvar-He-Cutler: R (or B) at a G site whose row holds R (or B), i.e. the wanted colour
/// left and right (beta = 5/8). The transpose serves the wanted colour above and below.
pub const MALVAR_RB_AT_G_ROW: Filter = [
    [0.0, 0.0, 0.5, 0.0, 0.0],
    [0.0, -1.0, 0.0, -1.0, 0.0],
    [-1.0, 4.0, 5.0, 4.0, -1.0],
    [0.0, -1.0, 0.0, -1.0, 0.0],
    [0.0, 0.0, 0.5, 0.0, 0.0],
];

/// Malvar-He-Cutler: R at a B site, or B at an R site (gamma = 3/4).
pub const MALVAR_RB_AT_BR: Filter = [
    [0.0, 0.0, -1.5, 0.0, 0.0],
    [0.0, 2.0, 0.0, 2.0, 0.0],
    [-1.5, 0.0, 6.0, 0.0, -1.5],
    [0.0, 2.0, 0.0, 2.0, 0.0],
    [0.0, 0.0, -1.5, 0.0, 0.0],
];

const BILINEAR_G_AT_RB: Filter = [
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 2.0, 0.0, 0.0],
    [0.0, 2.0, 0.0, 2.0, 0.0],
    [0.0, 0.0, 2.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0.0],
];

const BILINEAR_RB_AT_G_ROW: Filter = [
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 4.0, 0.0, 4.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0.0],
];

const BILINEAR_RB_AT_BR: Filter = [
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 2.0, 0.0, 2.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [0.0, 2.0, 0.0, 2.0, 0.0],
    [0.0, 0.0, 0.0, 0.0, 0.0],
];

fn transpose(f: &Filter) -> Filter {
    let mut t = [[0.0; 5]; 5];
    for (r, row) in f.iter().enumerate() {
        for (c, &v) in row.iter().enumerate() {
            t[c][r] = v;
        }
    }
    t
}

/// Mirror index `i` into `0..m` without repeating the edge (period 2 (m - 1)): keeps parity.
fn mirror(i: isize, m: usize) -> usize {
    if m == 1 {
        return 0;
    }
    let p = 2 * (m as isize - 1);
    let j = i.rem_euclid(p);
    (if j >= m as isize { p - j } else { j }) as usize
}

/// The non-zero taps of a filter, in eighths: (dx, dy, weight / 8).
fn taps(f: &Filter) -> Vec<(isize, isize, f64)> {
    let mut v = Vec::new();
    for (r, row) in f.iter().enumerate() {
        for (c, &w) in row.iter().enumerate() {
            if w != 0.0 {
                v.push((c as isize - 2, r as isize - 2, w / 8.0));
            }
        }
    }
    v
}

/// Three `m x m` channels from the mosaic `raw` (RGGB, as [`mosaic`] lays it).
pub fn demosaic(raw: &[f64], m: usize, method: Demosaic) -> [Vec<f64>; 3] {
    let (g_at_rb, rb_row, rb_diag) = match method {
        Demosaic::Bilinear => (BILINEAR_G_AT_RB, BILINEAR_RB_AT_G_ROW, BILINEAR_RB_AT_BR),
        Demosaic::Malvar => (MALVAR_G_AT_RB, MALVAR_RB_AT_G_ROW, MALVAR_RB_AT_BR),
    };
    let g_at_rb = taps(&g_at_rb);
    let rb_col = taps(&transpose(&rb_row));
    let rb_row = taps(&rb_row);
    let rb_diag = taps(&rb_diag);
    let apply = |t: &[(isize, isize, f64)], x: usize, y: usize| -> f64 {
        t.iter()
            .map(|&(dx, dy, w)| {
                w * raw[mirror(y as isize + dy, m) * m + mirror(x as isize + dx, m)]
            })
            .sum()
    };
    let mut out = [vec![0.0; m * m], vec![0.0; m * m], vec![0.0; m * m]];
    for y in 0..m {
        for x in 0..m {
            let i = y * m + x;
            let v = raw[i];
            let site = channel_at(x, y);
            let rgb = match site {
                // R site: G from the 4 orthogonal G, B from the diagonals.
                0 => [v, apply(&g_at_rb, x, y), apply(&rb_diag, x, y)],
                // B site.
                2 => [apply(&rb_diag, x, y), apply(&g_at_rb, x, y), v],
                // G site in an R row (y even): R left and right, B above and below.
                _ if y % 2 == 0 => [apply(&rb_row, x, y), v, apply(&rb_col, x, y)],
                // G site in a B row: B left and right, R above and below.
                _ => [apply(&rb_col, x, y), v, apply(&rb_row, x, y)],
            };
            for k in 0..3 {
                out[k][i] = rgb[k];
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filters_sum_to_one_on_the_wanted_colour_and_zero_on_the_measured() {
        // At an R site, G filter: the G taps (odd |dx| + |dy|) sum to 8, the R taps to 0.
        let sums = |f: &Filter, odd: bool| -> f64 {
            taps(f)
                .iter()
                .filter(|t| ((t.0 + t.1).rem_euclid(2) == 1) == odd)
                .map(|t| t.2)
                .sum()
        };
        for f in [MALVAR_G_AT_RB, BILINEAR_G_AT_RB] {
            assert_eq!((sums(&f, true), sums(&f, false)), (1.0, 0.0));
        }
        // R at a G site of an R row: R taps at odd dx, even dy.
        for f in [MALVAR_RB_AT_G_ROW, BILINEAR_RB_AT_G_ROW] {
            let t = taps(&f);
            let want: f64 = t
                .iter()
                .filter(|t| t.0 % 2 != 0 && t.1 % 2 == 0)
                .map(|t| t.2)
                .sum();
            let rest: f64 = t
                .iter()
                .filter(|t| !(t.0 % 2 != 0 && t.1 % 2 == 0))
                .map(|t| t.2)
                .sum();
            assert_eq!((want, rest), (1.0, 0.0));
        }
        // R at a B site: R taps on the diagonals (both odd), B taps (both even), G the rest.
        for f in [MALVAR_RB_AT_BR, BILINEAR_RB_AT_BR] {
            let t = taps(&f);
            let diag: f64 = t
                .iter()
                .filter(|t| t.0 % 2 != 0 && t.1 % 2 != 0)
                .map(|t| t.2)
                .sum();
            let even: f64 = t
                .iter()
                .filter(|t| t.0 % 2 == 0 && t.1 % 2 == 0)
                .map(|t| t.2)
                .sum();
            assert_eq!((diag, even), (1.0, 0.0));
        }
    }

    #[test]
    fn mirror_keeps_parity_and_range() {
        for m in 2..7usize {
            for i in -5isize..(m as isize + 5) {
                let j = mirror(i, m);
                assert!(j < m);
                assert_eq!(j as isize % 2, i.rem_euclid(2), "{i} in {m}");
            }
        }
        assert_eq!(mirror(-3, 1), 0);
    }
}
