//! The checked views every metric reads: a [`Plane`] (one channel) and an [`Rgb`] (three
//! channels of one size), row-major, `width` samples a row. Building a view checks that the
//! sizes agree and that every sample is finite, so the metrics never meet NaN or infinity.

use crate::error::{Error, Result};

/// The "file" part of the metrics' one-line errors.
pub(crate) const WHERE: &str = "image metrics";

/// One channel of an image: `data[row * width + column]`.
#[derive(Debug, Clone, Copy)]
pub struct Plane<'a> {
    width: usize,
    height: usize,
    data: &'a [f64],
}

impl<'a> Plane<'a> {
    /// A view of `data` as `width` x `height` samples; `what` names the image in errors.
    pub fn new(data: &'a [f64], width: usize, height: usize, what: &str) -> Result<Plane<'a>> {
        let n = width.checked_mul(height);
        if width == 0 || height == 0 || n != Some(data.len()) {
            return Err(Error::input(
                WHERE,
                what,
                format!(
                    "{} samples do not make a {width} x {height} image (allowed: width x height samples, both positive)",
                    data.len()
                ),
            ));
        }
        if let Some(i) = data.iter().position(|v| !v.is_finite()) {
            return Err(Error::input(
                WHERE,
                what,
                format!(
                    "sample at row {}, column {} is {} (allowed: finite values)",
                    i / width,
                    i % width,
                    data[i]
                ),
            ));
        }
        Ok(Plane {
            width,
            height,
            data,
        })
    }

    /// A square view, `pixels` a side (the shape of `render::Capture`).
    pub fn square(data: &'a [f64], pixels: usize, what: &str) -> Result<Plane<'a>> {
        Plane::new(data, pixels, pixels, what)
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }

    pub fn data(&self) -> &'a [f64] {
        self.data
    }

    /// The sample at (`row`, `column`); the caller keeps both in range.
    pub(crate) fn at(&self, row: usize, column: usize) -> f64 {
        self.data[row * self.width + column]
    }
}

/// Three channels (R, G, B) of one size.
#[derive(Debug, Clone, Copy)]
pub struct Rgb<'a> {
    channels: [Plane<'a>; 3],
}

impl<'a> Rgb<'a> {
    /// A view of three channels of `width` x `height` samples each.
    pub fn new(
        channels: [&'a [f64]; 3],
        width: usize,
        height: usize,
        what: &str,
    ) -> Result<Rgb<'a>> {
        let names = ["R", "G", "B"];
        let mut planes = Vec::with_capacity(3);
        for (c, data) in channels.iter().enumerate() {
            planes.push(Plane::new(
                data,
                width,
                height,
                &format!("{what} {}", names[c]),
            )?);
        }
        Ok(Rgb {
            channels: [planes[0], planes[1], planes[2]],
        })
    }

    /// A square view, `pixels` a side, of channels held as `render::Capture::linear` holds
    /// them: `Rgb::square(&capture.linear, capture.pixels, "capture")`.
    pub fn square(channels: &'a [Vec<f64>; 3], pixels: usize, what: &str) -> Result<Rgb<'a>> {
        Rgb::new(
            [&channels[0], &channels[1], &channels[2]],
            pixels,
            pixels,
            what,
        )
    }

    pub fn width(&self) -> usize {
        self.channels[0].width
    }

    pub fn height(&self) -> usize {
        self.channels[0].height
    }

    /// Channel `c` (0 R, 1 G, 2 B).
    pub fn channel(&self, c: usize) -> Plane<'a> {
        self.channels[c]
    }

    pub fn channels(&self) -> [Plane<'a>; 3] {
        self.channels
    }
}

/// A one-line error unless `a` and `b` have the same size.
pub(crate) fn same_size(a: &Plane, b: &Plane, what: &str) -> Result<()> {
    if a.width != b.width || a.height != b.height {
        return Err(Error::input(
            WHERE,
            what,
            format!(
                "the images differ in size: {} x {} against a reference of {} x {} (allowed: equal sizes)",
                a.width, a.height, b.width, b.height
            ),
        ));
    }
    Ok(())
}

/// A one-line error unless `range` is a finite positive data range (peak value).
pub(crate) fn check_range(range: f64, what: &str) -> Result<()> {
    if !(range.is_finite() && range > 0.0) {
        return Err(Error::input(
            WHERE,
            what,
            format!("data range {range} (allowed: a finite positive peak value)"),
        ));
    }
    Ok(())
}

/// `value`, or a one-line error where finite input overflowed to a non-finite result.
pub(crate) fn finite(value: f64, what: &'static str) -> Result<f64> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(Error::numerical(
            what,
            format!("the result is {value}: the image values overflow f64 arithmetic (scale them towards 1)"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn views_check_size_and_values() {
        let d = vec![0.0; 6];
        assert!(Plane::new(&d, 3, 2, "x").is_ok());
        assert!(Plane::new(&d, 4, 2, "x").is_err());
        assert!(Plane::new(&d, 0, 0, "x").is_err());
        assert!(Plane::new(&[], 0, 5, "x").is_err());
        assert!(Plane::new(&d, usize::MAX, 2, "x").is_err());
        let bad = [0.0, f64::NAN, 1.0, 2.0];
        let e = Plane::new(&bad, 2, 2, "scene").unwrap_err().to_string();
        assert!(e.contains("row 0, column 1") && !e.contains('\n'), "{e}");
        let short = vec![0.0; 5];
        assert!(Rgb::new([&d, &d, &short], 3, 2, "x").is_err());
        let rgb = Rgb::new([&d, &d, &d], 3, 2, "x").unwrap();
        assert_eq!((rgb.width(), rgb.height()), (3, 2));
    }
}
