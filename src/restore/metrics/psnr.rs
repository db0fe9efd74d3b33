//! Peak signal-to-noise ratio, `10 log10(peak^2 / MSE)` in dB, of an image against a reference
//! with a stated data range (`peak`, the value of full white; for linear captures the
//! reference's white level, not the image's own maximum).
//!
//! Identical images have MSE = 0 and an infinite PSNR; this module never returns infinity:
//! every PSNR is capped at [`PSNR_CAP_DB`] = 100 dB (an RMS error of 1e-5 of the peak), so a
//! printed or serialised value is always a finite number. A value of exactly 100 dB reads
//! "at least 100 dB".

use super::image::{check_range, finite, same_size, Plane, Rgb};
use crate::error::Result;

/// The largest PSNR reported (dB): identical images and any error below 1e-5 of the peak RMS.
pub const PSNR_CAP_DB: f64 = 100.0;

/// PSNR (dB, at most [`PSNR_CAP_DB`]) of one channel against its reference.
pub fn psnr(image: &Plane, reference: &Plane, peak: f64) -> Result<f64> {
    same_size(image, reference, "psnr")?;
    check_range(peak, "psnr peak")?;
    let (sum, n) = squared_error(image, reference);
    from_mse(sum / n as f64, peak)
}

/// PSNR (dB, at most [`PSNR_CAP_DB`]) of three channels against their reference, from the
/// mean squared error over all samples of all channels (scikit-image's
/// `peak_signal_noise_ratio` on an H x W x 3 array).
pub fn psnr_rgb(image: &Rgb, reference: &Rgb, peak: f64) -> Result<f64> {
    check_range(peak, "psnr peak")?;
    let mut sum = 0.0;
    let mut n = 0usize;
    for c in 0..3 {
        let (a, b) = (image.channel(c), reference.channel(c));
        same_size(&a, &b, "psnr")?;
        let (s, k) = squared_error(&a, &b);
        sum += s;
        n += k;
    }
    from_mse(sum / n as f64, peak)
}

/// Sum of squared differences and the number of samples.
fn squared_error(a: &Plane, b: &Plane) -> (f64, usize) {
    let sum = a
        .data()
        .iter()
        .zip(b.data())
        .map(|(x, y)| (x - y) * (x - y))
        .sum();
    (sum, a.data().len())
}

/// `10 log10(peak^2 / mse)`, capped at [`PSNR_CAP_DB`] (mse = 0 included); taken as
/// `20 log10(peak) - 10 log10(mse)` so no ratio overflows.
fn from_mse(mse: f64, peak: f64) -> Result<f64> {
    let mse = finite(mse, "psnr")?;
    if mse == 0.0 {
        return Ok(PSNR_CAP_DB);
    }
    Ok((20.0 * peak.log10() - 10.0 * mse.log10()).min(PSNR_CAP_DB))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plane(d: &[f64], w: usize) -> Plane<'_> {
        Plane::new(d, w, d.len() / w, "t").unwrap()
    }

    #[test]
    fn constant_offset_gives_twenty_log_peak_over_offset() {
        let a: Vec<f64> = (0..64).map(|i| (i as f64 * 0.37).sin().abs()).collect();
        for (peak, d) in [(1.0, 0.1), (1.0, 0.01), (255.0, 3.0), (2.5, 0.25)] {
            let b: Vec<f64> = a.iter().map(|v| v + d).collect();
            let got = psnr(&plane(&b, 8), &plane(&a, 8), peak).unwrap();
            let want = 20.0 * (peak / d).log10();
            assert!((got - want).abs() < 1e-9, "{got} vs {want}");
        }
    }

    #[test]
    fn identical_images_give_the_cap_never_infinity() {
        let a = vec![0.5; 16];
        assert_eq!(
            psnr(&plane(&a, 4), &plane(&a, 4), 1.0).unwrap(),
            PSNR_CAP_DB
        );
        let b: Vec<f64> = a.iter().map(|v| v + 1e-9).collect();
        assert_eq!(
            psnr(&plane(&b, 4), &plane(&a, 4), 1.0).unwrap(),
            PSNR_CAP_DB
        );
        let tiny = vec![1e-300; 16];
        let zero = vec![0.0; 16];
        let v = psnr(&plane(&tiny, 4), &plane(&zero, 4), 1e300).unwrap();
        assert_eq!(v, PSNR_CAP_DB);
        // A squared error that overflows is an error, not a capped (or infinite) value.
        let huge = vec![1e200; 16];
        assert!(psnr(&plane(&huge, 4), &plane(&zero, 4), 1.0).is_err());
        let small = vec![1e-150; 16];
        let low = psnr(&plane(&small, 4), &plane(&zero, 4), 1e-150).unwrap();
        assert!((low - 0.0).abs() < 1e-9, "{low}");
    }

    #[test]
    fn rgb_pools_the_squared_error_of_all_channels() {
        let z = vec![0.0; 4];
        let d = vec![0.1; 4];
        let img = Rgb::new([&d, &z, &z], 2, 2, "i").unwrap();
        let refr = Rgb::new([&z, &z, &z], 2, 2, "r").unwrap();
        // MSE = 0.01 / 3.
        let want = 10.0 * (3.0f64 / 0.01).log10();
        assert!((psnr_rgb(&img, &refr, 1.0).unwrap() - want).abs() < 1e-9);
    }

    #[test]
    fn bad_input_is_a_one_line_error() {
        let a = vec![0.0; 16];
        let b = vec![0.0; 12];
        let e = psnr(&plane(&a, 4), &plane(&b, 4), 1.0)
            .unwrap_err()
            .to_string();
        assert!(e.contains("4 x 4 against a reference of 4 x 3"), "{e}");
        for peak in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(psnr(&plane(&a, 4), &plane(&a, 4), peak).is_err());
        }
    }
}
