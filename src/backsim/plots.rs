//! Figures of the back-simulation: MTF against the diffraction limit per field (tangential and
//! sagittal, seed Fig. 2b), efficiency against field angle per wavelength, PSF images (PNG,
//! linear, normalised to the peak) and the landing map (PNG, sqrt scale).

use super::engine::CaseResult;
use crate::error::{Error, Result};
use crate::plot::{line_chart, Series};
use image::ImageEncoder;
use std::path::{Path, PathBuf};

fn pts(c: &[[f64; 2]]) -> Vec<(f64, f64)> {
    c.iter().map(|p| (p[0], p[1])).collect()
}

/// MTF chart of one case.
pub fn mtf_chart(stem: &Path, c: &CaseResult) -> Result<Vec<PathBuf>> {
    line_chart(
        stem,
        &format!(
            "MTF, field {} deg, {:.0} nm (dashed: diffraction limit, NA_t {:.3}, NA_s {:.3})",
            c.angle_deg,
            c.wavelength_um * 1e3,
            c.pupil.na_tangential,
            c.pupil.na_sagittal
        ),
        "spatial frequency (cycles/mm)",
        "MTF",
        &[
            Series::line("tangential", pts(&c.mtf_tangential)),
            Series::line("sagittal", pts(&c.mtf_sagittal)),
            Series::dashed("limit, tangential", pts(&c.dl_tangential)),
            Series::dashed("limit, sagittal", pts(&c.dl_sagittal)),
        ],
    )
}

/// Efficiency against angle, one series per wavelength; `points` are (wavelength um, field
/// deg, efficiency) in case order.
pub fn efficiency_chart(
    stem: &Path,
    points: &[(f64, f64, f64)],
    wavelengths: &[f64],
) -> Result<Vec<PathBuf>> {
    let series: Vec<Series> = wavelengths
        .iter()
        .map(|&wl| {
            Series::line(
                format!("{:.0} nm", wl * 1e3),
                points
                    .iter()
                    .filter(|p| p.0 == wl)
                    .map(|p| (p.1, 100.0 * p.2))
                    .collect(),
            )
        })
        .collect();
    line_chart(
        stem,
        "Focusing efficiency (power in 3 x FWHM radius / power through the aperture)",
        "field angle in air (deg)",
        "efficiency (%)",
        &series,
    )
}

/// Write a grey-scale PNG of `data` (row-major `[y][x]`, `w` wide), scaled by `f` of the max.
pub fn grey_png(path: &Path, w: usize, h: usize, data: &[f64], sqrt: bool) -> Result<()> {
    let max = data
        .iter()
        .copied()
        .fold(0.0, f64::max)
        .max(f64::MIN_POSITIVE);
    let px: Vec<u8> = data
        .iter()
        .map(|&v| {
            let t = (v / max).clamp(0.0, 1.0);
            let t = if sqrt { t.sqrt() } else { t };
            (255.0 * t).round() as u8
        })
        .collect();
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new(&mut bytes)
        .write_image(&px, w as u32, h as u32, image::ExtendedColorType::L8)
        .map_err(|e| Error::io(path, std::io::Error::other(e)))?;
    crate::io::write_atomic(path, &bytes)
}
