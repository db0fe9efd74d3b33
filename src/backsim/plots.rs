//! Figures of the back-simulation: MTF against the diffraction limit per field (tangential and
//! sagittal, seed Fig. 2b), efficiency against field angle per wavelength, the PSF and the
//! landing map on axes in um with a log colour bar (PNG and SVG through `plot::map`).

use super::efficiency::LandingMap;
use super::engine::CaseResult;
use crate::error::Result;
use crate::plot::map::{write_map, Map, MapStyle, Scale};
use crate::plot::{line_chart, Series};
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

/// The PSF on axes in um (position on the pixel plane), log colour bar over five decades.
pub fn psf_map(stem: &Path, c: &CaseResult) -> Result<Vec<PathBuf>> {
    let p = &c.psf;
    let map = Map {
        nx: p.m,
        ny: p.m,
        data: &p.intensity,
        x0_um: p.x(0),
        y0_um: p.y(0),
        dx_um: p.pitch_um,
        dy_um: p.pitch_um,
    };
    write_map(
        stem,
        &map,
        &MapStyle::new(
            format!(
                "PSF {:.1} deg, {:.0} nm",
                c.angle_deg,
                c.wavelength_um * 1e3
            ),
            "intensity (power / um^2), log",
            Scale::Log { decades: 5.0 },
        ),
    )
}

/// Where the field's light lands on the pixel plane: each bin's share of all the light that
/// lands, log over four decades; white where none lands. With `clear` (the aperture face's
/// other clear areas' light on the same bins and in the same units) the map is their sum.
pub fn landing_map(
    stem: &Path,
    c: &CaseResult,
    clear: Option<&LandingMap>,
) -> Result<Vec<PathBuf>> {
    let l = &c.landing;
    let sum: Vec<f64> = match clear {
        Some(m) if m.power.len() == l.power.len() => {
            l.power.iter().zip(&m.power).map(|(a, b)| a + b).collect()
        }
        _ => l.power.clone(),
    };
    let total: f64 = sum.iter().sum();
    let share: Vec<f64> = sum
        .iter()
        .map(|&v| {
            if v > 0.0 && total > 0.0 {
                v / total
            } else {
                f64::NAN
            }
        })
        .collect();
    let map = Map {
        nx: l.nx,
        ny: l.ny,
        data: &share,
        x0_um: l.x0_um + 0.5 * l.bin_um,
        y0_um: l.y0_um + 0.5 * l.bin_um,
        dx_um: l.bin_um,
        dy_um: l.bin_um,
    };
    write_map(
        stem,
        &map,
        &MapStyle::new(
            format!(
                "Where the light lands, {:.1} deg, {:.0} nm{}",
                c.angle_deg,
                c.wavelength_um * 1e3,
                match clear {
                    Some(m) => format!(
                        " (with the clear areas' {:.2e})",
                        m.power.iter().sum::<f64>() / total.max(f64::MIN_POSITIVE)
                    ),
                    None => String::new(),
                }
            ),
            format!(
                "share of the landed power per {:.0} um bin, log; white: none",
                l.bin_um
            ),
            Scale::Log { decades: 4.0 },
        ),
    )
}
