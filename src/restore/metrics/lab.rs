//! Linear sRGB to CIE XYZ (D65) to CIELAB. The capture's channels are linear irradiance, so
//! no gamma is undone: each channel is divided by the stated white (the linear values a
//! perfect white diffuser gives), which maps white to RGB (1, 1, 1), then multiplied by the
//! IEC 61966-2-1 (sRGB) matrix to XYZ, and converted to L*a*b* (CIE 15) against the white
//! that matrix gives for RGB (1, 1, 1), i.e. D65 with Y_n = 1 (0.9505, 1.0000, 1.0890), so
//! the stated white is exactly L* = 100, a* = b* = 0.

use super::image::WHERE;
use crate::error::{Error, Result};

/// IEC 61966-2-1 linear sRGB to XYZ (D65), rows X, Y, Z.
pub const SRGB_TO_XYZ: [[f64; 3]; 3] = [
    [0.4124, 0.3576, 0.1805],
    [0.2126, 0.7152, 0.0722],
    [0.0193, 0.1192, 0.9505],
];

/// A CIELAB colour.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Lab {
    pub l: f64,
    pub a: f64,
    pub b: f64,
}

/// A one-line error unless every channel of `white` is finite and positive.
pub fn check_white(white: [f64; 3], what: &str) -> Result<()> {
    if white.iter().all(|w| w.is_finite() && *w > 0.0) {
        Ok(())
    } else {
        Err(Error::input(
            WHERE,
            what,
            format!("white {white:?} (allowed: three finite positive linear values)"),
        ))
    }
}

/// XYZ (Y = 1 at white) of linear `rgb` normalised by `white`.
pub fn xyz(rgb: [f64; 3], white: [f64; 3]) -> [f64; 3] {
    let n = [rgb[0] / white[0], rgb[1] / white[1], rgb[2] / white[2]];
    SRGB_TO_XYZ.map(|row| row[0] * n[0] + row[1] * n[1] + row[2] * n[2])
}

/// The reference white of [`lab_from_xyz`]: XYZ of RGB (1, 1, 1).
pub fn white_xyz() -> [f64; 3] {
    xyz([1.0; 3], [1.0; 3])
}

/// CIELAB of `xyz` against [`white_xyz`].
pub fn lab_from_xyz(xyz: [f64; 3]) -> Lab {
    let n = white_xyz();
    let f = |t: f64| {
        let d: f64 = 6.0 / 29.0;
        if t > d * d * d {
            t.cbrt()
        } else {
            t / (3.0 * d * d) + 4.0 / 29.0
        }
    };
    let (fx, fy, fz) = (f(xyz[0] / n[0]), f(xyz[1] / n[1]), f(xyz[2] / n[2]));
    Lab {
        l: 116.0 * fy - 16.0,
        a: 500.0 * (fx - fy),
        b: 200.0 * (fy - fz),
    }
}

/// CIELAB of linear `rgb` normalised by `white` (finite positive; see [`check_white`]).
pub fn lab(rgb: [f64; 3], white: [f64; 3]) -> Lab {
    lab_from_xyz(xyz(rgb, white))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn white_is_l100_neutral_and_black_is_zero() {
        let w = [0.8, 1.3, 0.4];
        let white = lab(w, w);
        assert!((white.l - 100.0).abs() < 1e-12, "{white:?}");
        assert!(white.a.abs() < 1e-12 && white.b.abs() < 1e-12, "{white:?}");
        let black = lab([0.0; 3], w);
        assert!(black.l.abs() < 1e-12 && black.a.abs() < 1e-12 && black.b.abs() < 1e-12);
        // A grey of half the white: L* = 116 0.5^(1/3) - 16.
        let grey = lab([0.4, 0.65, 0.2], w);
        assert!((grey.l - (116.0 * 0.5f64.cbrt() - 16.0)).abs() < 1e-12);
        assert!(grey.a.abs() < 1e-12 && grey.b.abs() < 1e-12);
        assert!(check_white(w, "w").is_ok());
        assert!(check_white([1.0, 0.0, 1.0], "w").is_err());
        assert!(check_white([1.0, f64::NAN, 1.0], "w").is_err());
    }

    #[test]
    fn srgb_primaries_match_the_published_lab() {
        // sRGB red, green, blue (linear 1 on one channel) in CIELAB D65, as commonly tabulated
        // from the IEC 61966-2-1 matrix (e.g. Lindbloom): to 0.05.
        let cases = [
            ([1.0, 0.0, 0.0], [53.24, 80.09, 67.20]),
            ([0.0, 1.0, 0.0], [87.73, -86.18, 83.18]),
            ([0.0, 0.0, 1.0], [32.30, 79.19, -107.86]),
        ];
        for (rgb, want) in cases {
            let got = lab(rgb, [1.0; 3]);
            for (g, w) in [got.l, got.a, got.b].iter().zip(want) {
                assert!((g - w).abs() < 0.05, "{rgb:?}: {got:?} vs {want:?}");
            }
        }
    }
}
