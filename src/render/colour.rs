//! Colour: the scene's RGB values are a display's three primaries (the radiance at lambda is
//! sum_c E_c(lambda) rgb_c), the sensor's R, G, B channels weight each wavelength by their
//! response S_k(lambda), and the integral over lambda is a quadrature on the bank's
//! wavelengths. Both spectra are assumptions stated here (Gaussians, not measured data): an
//! LCD-like display (peaks 450, 540, 610 nm, FWHM 25, 40, 40 nm) and an IMX335-like colour
//! sensor (peaks 460, 535, 600 nm, FWHM 90, 90, 80 nm).

/// A Gaussian band: peak (nm) and FWHM (nm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Band {
    pub peak_nm: f64,
    pub fwhm_nm: f64,
}

impl Band {
    pub fn at(&self, nm: f64) -> f64 {
        let s = self.fwhm_nm / (8.0 * std::f64::consts::LN_2).sqrt();
        (-0.5 * ((nm - self.peak_nm) / s).powi(2)).exp()
    }
}

/// The display's primaries and the sensor's channels.
#[derive(Debug, Clone, PartialEq)]
pub struct Spectra {
    pub display: [Band; 3],
    pub sensor: [Band; 3],
}

impl Default for Spectra {
    fn default() -> Self {
        let b = |peak_nm, fwhm_nm| Band { peak_nm, fwhm_nm };
        Spectra {
            display: [b(610.0, 40.0), b(540.0, 40.0), b(450.0, 25.0)],
            sensor: [b(600.0, 80.0), b(535.0, 90.0), b(460.0, 90.0)],
        }
    }
}

/// Per bank wavelength: the trapezoid weight dlambda_i, and the mix of display primaries
/// `mix[c] = E_c(lambda_i)` and channel responses `resp[k] = S_k(lambda_i) dlambda_i / norm_k`,
/// where `norm_k` makes a white scene through a perfect lens give 1 in every channel.
#[derive(Debug, Clone, PartialEq)]
pub struct Quadrature {
    pub wavelengths_nm: Vec<f64>,
    pub mix: Vec<[f64; 3]>,
    pub resp: Vec<[f64; 3]>,
}

impl Spectra {
    /// The quadrature on `wavelengths_nm` (any order).
    pub fn quadrature(&self, wavelengths_nm: &[f64]) -> Quadrature {
        let mut wl = wavelengths_nm.to_vec();
        wl.sort_by(f64::total_cmp);
        let n = wl.len();
        let dl: Vec<f64> = (0..n)
            .map(|i| {
                let lo = if i == 0 {
                    wl[0]
                } else {
                    0.5 * (wl[i - 1] + wl[i])
                };
                let hi = if i + 1 == n {
                    wl[n - 1]
                } else {
                    0.5 * (wl[i] + wl[i + 1])
                };
                (hi - lo).max(if n == 1 { 1.0 } else { 0.0 })
            })
            .collect();
        let mix: Vec<[f64; 3]> = wl.iter().map(|&l| self.display.map(|b| b.at(l))).collect();
        let mut resp: Vec<[f64; 3]> = wl
            .iter()
            .zip(&dl)
            .map(|(&l, &d)| self.sensor.map(|b| b.at(l) * d))
            .collect();
        for k in 0..3 {
            let white: f64 = (0..n)
                .map(|i| resp[i][k] * mix[i].iter().sum::<f64>())
                .sum();
            if white > 0.0 {
                for r in &mut resp {
                    r[k] /= white;
                }
            }
        }
        Quadrature {
            wavelengths_nm: wl,
            mix,
            resp,
        }
    }
}
