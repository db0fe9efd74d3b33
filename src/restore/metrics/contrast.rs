//! Michelson contrast `(I_max - I_min) / (I_max + I_min)` of a bar target in a square window
//! (the seed's contrast): the window is averaged across the bars into a profile and the extremes
//! are taken along it. Vertical bars (lines of constant column) are averaged over the window's
//! rows, giving a profile along x; horizontal bars over its columns, a profile along y.
//!
//! A flat window gives 0; a window with `I_max + I_min <= 0` (no light) gives 0, never NaN.

use super::image::{finite, Plane, WHERE};
use crate::error::{Error, Result};

/// Which way the bars run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bars {
    /// Bars along y (constant column): profile along x, averaged over rows.
    Vertical,
    /// Bars along x (constant row): profile along y, averaged over columns.
    Horizontal,
}

/// A square window: columns `column - half ..= column + half`, rows `row - half ..= row + half`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Window {
    /// Centre column (x, pixels from the left).
    pub column: usize,
    /// Centre row (y, pixels from the top).
    pub row: usize,
    /// Half-size (pixels); the window is `2 half + 1` a side.
    pub half: usize,
}

/// Michelson contrast of the bar profile of `image` in `window`, in [0, 1] for non-negative
/// images. The window must lie inside the image.
pub fn michelson(image: &Plane, window: Window, bars: Bars) -> Result<f64> {
    let Window { column, row, half } = window;
    let inside = |centre: usize, size: usize| {
        centre
            .checked_sub(half)
            .zip(centre.checked_add(half))
            .is_some_and(|(_, hi)| hi < size)
    };
    if !(inside(column, image.width()) && inside(row, image.height())) {
        return Err(Error::input(
            WHERE,
            "contrast window",
            format!(
                "centre (column {column}, row {row}) half-size {half} reaches outside the {} x {} image (allowed: a window inside the image)",
                image.width(),
                image.height()
            ),
        ));
    }
    let side = 2 * half + 1;
    let (c0, r0) = (column - half, row - half);
    let profile: Vec<f64> = (0..side)
        .map(|i| {
            let sum: f64 = (0..side)
                .map(|j| match bars {
                    Bars::Vertical => image.at(r0 + j, c0 + i),
                    Bars::Horizontal => image.at(r0 + i, c0 + j),
                })
                .sum();
            sum / side as f64
        })
        .collect();
    for v in &profile {
        finite(*v, "contrast")?;
    }
    let max = profile.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let min = profile.iter().copied().fold(f64::INFINITY, f64::min);
    let total = max + min;
    if total > 0.0 && max > min {
        finite((max - min) / total, "contrast")
    } else {
        Ok(0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_and_dark_windows_give_zero() {
        let w = Window {
            column: 4,
            row: 4,
            half: 3,
        };
        for v in [0.0, 0.7] {
            let a = vec![v; 81];
            let p = Plane::new(&a, 9, 9, "a").unwrap();
            assert_eq!(michelson(&p, w, Bars::Vertical).unwrap(), 0.0);
            assert_eq!(michelson(&p, w, Bars::Horizontal).unwrap(), 0.0);
        }
    }

    #[test]
    fn orientation_selects_the_profile() {
        // Vertical bars: 1 on even columns, 0 on odd ones.
        let a: Vec<f64> = (0..81).map(|i| ((i % 9) % 2 == 0) as u8 as f64).collect();
        let p = Plane::new(&a, 9, 9, "a").unwrap();
        let w = Window {
            column: 4,
            row: 4,
            half: 4,
        };
        assert_eq!(michelson(&p, w, Bars::Vertical).unwrap(), 1.0);
        assert_eq!(michelson(&p, w, Bars::Horizontal).unwrap(), 0.0);
    }

    #[test]
    fn windows_outside_the_image_and_overflow_are_errors() {
        let a = vec![1.0; 81];
        let p = Plane::new(&a, 9, 9, "a").unwrap();
        for (column, row, half) in [(2, 4, 3), (4, 6, 3), (8, 8, 1), (usize::MAX, 4, 1)] {
            let w = Window { column, row, half };
            let e = michelson(&p, w, Bars::Vertical).unwrap_err().to_string();
            assert!(e.contains("outside the 9 x 9 image"), "{e}");
        }
        let w = Window {
            column: 8,
            row: 0,
            half: 0,
        };
        assert_eq!(michelson(&p, w, Bars::Vertical).unwrap(), 0.0);
        let huge: Vec<f64> = (0..81)
            .map(|i| if i % 2 == 0 { 1.7e308 } else { 0.0 })
            .collect();
        let h = Plane::new(&huge, 9, 9, "h").unwrap();
        let w = Window {
            column: 4,
            row: 4,
            half: 4,
        };
        assert!(michelson(&h, w, Bars::Horizontal).is_err());
    }
}
