//! Colour error over the patches of a colour-bar target: each patch's mean linear RGB (the
//! mean is taken in linear irradiance, where averaging is physical, so noise averages out
//! rather than biasing the difference) is turned to CIELAB against its image's white
//! ([`super::lab`]), and the patch's error is the CIEDE2000 difference from the same patch
//! of the reference ([`super::ciede2000`]); the mean is over patches.

use super::ciede2000::delta_e00;
use super::image::{finite, same_size, Rgb, WHERE};
use super::lab::{check_white, lab, Lab};
use crate::error::{Error, Result};

/// A patch: `width` x `height` pixels from (`column`, `row`), its top-left corner.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rect {
    pub column: usize,
    pub row: usize,
    pub width: usize,
    pub height: usize,
}

/// The linear values of white of each image (what a perfect white diffuser gives in it).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Whites {
    pub image: [f64; 3],
    pub reference: [f64; 3],
}

/// Each patch's colours and difference, and the mean difference.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PatchErrors {
    /// CIEDE2000 of each patch, in the order given.
    pub delta_e00: Vec<f64>,
    /// The image's and the reference's CIELAB of each patch.
    pub image_lab: Vec<Lab>,
    pub reference_lab: Vec<Lab>,
    /// Mean of `delta_e00`.
    pub mean: f64,
}

/// CIEDE2000 of every patch of `image` against `reference`, and the mean.
pub fn patch_delta_e(
    image: &Rgb,
    reference: &Rgb,
    whites: Whites,
    patches: &[Rect],
) -> Result<PatchErrors> {
    same_size(&image.channel(0), &reference.channel(0), "colour patches")?;
    check_white(whites.image, "image white")?;
    check_white(whites.reference, "reference white")?;
    if patches.is_empty() {
        return Err(Error::input(
            WHERE,
            "colour patches",
            "no patches given (allowed: at least one rectangle)",
        ));
    }
    let mut out = PatchErrors {
        delta_e00: Vec::with_capacity(patches.len()),
        image_lab: Vec::with_capacity(patches.len()),
        reference_lab: Vec::with_capacity(patches.len()),
        mean: 0.0,
    };
    for (i, p) in patches.iter().enumerate() {
        check_patch(p, i, image)?;
        let x = lab(mean_rgb(image, p), whites.image);
        let y = lab(mean_rgb(reference, p), whites.reference);
        out.delta_e00
            .push(finite(delta_e00(x, y), "colour patches")?);
        out.image_lab.push(x);
        out.reference_lab.push(y);
    }
    out.mean = out.delta_e00.iter().sum::<f64>() / patches.len() as f64;
    Ok(out)
}

/// A one-line error unless patch `i` is non-empty and inside the image.
fn check_patch(p: &Rect, i: usize, image: &Rgb) -> Result<()> {
    let fits = |start: usize, len: usize, size: usize| {
        len > 0 && start.checked_add(len).is_some_and(|end| end <= size)
    };
    if fits(p.column, p.width, image.width()) && fits(p.row, p.height, image.height()) {
        return Ok(());
    }
    Err(Error::input(
        WHERE,
        format!("colour patch {i}"),
        format!(
            "{} x {} at (column {}, row {}) is empty or reaches outside the {} x {} image (allowed: a non-empty rectangle inside the image)",
            p.width,
            p.height,
            p.column,
            p.row,
            image.width(),
            image.height()
        ),
    ))
}

/// Mean linear R, G, B over the patch (row-major sums).
fn mean_rgb(image: &Rgb, p: &Rect) -> [f64; 3] {
    let n = (p.width * p.height) as f64;
    std::array::from_fn(|c| {
        let plane = image.channel(c);
        let mut s = 0.0;
        for r in p.row..p.row + p.height {
            for col in p.column..p.column + p.width {
                s += plane.at(r, col);
            }
        }
        s / n
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn patches_check_their_rectangles() {
        let d = vec![0.5; 16];
        let img = Rgb::new([&d, &d, &d], 4, 4, "i").unwrap();
        let w = Whites {
            image: [1.0; 3],
            reference: [1.0; 3],
        };
        let ok = Rect {
            column: 2,
            row: 2,
            width: 2,
            height: 2,
        };
        let r = patch_delta_e(&img, &img, w, &[ok]).unwrap();
        assert_eq!((r.delta_e00[0], r.mean), (0.0, 0.0));
        assert!(patch_delta_e(&img, &img, w, &[]).is_err());
        for bad in [
            Rect { width: 3, ..ok },
            Rect { height: 0, ..ok },
            Rect {
                column: usize::MAX,
                ..ok
            },
        ] {
            let e = patch_delta_e(&img, &img, w, &[ok, bad])
                .unwrap_err()
                .to_string();
            assert!(e.contains("colour patch 1"), "{e}");
        }
        let bad_white = Whites {
            image: [1.0, 0.0, 1.0],
            ..w
        };
        assert!(patch_delta_e(&img, &img, bad_white, &[ok]).is_err());
        let small = vec![0.5; 9];
        let other = Rgb::new([&small, &small, &small], 3, 3, "r").unwrap();
        assert!(patch_delta_e(&img, &other, w, &[ok]).is_err());
    }
}
