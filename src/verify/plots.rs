//! Figures of the verification report: phase-error histogram, radial RMS profile and local
//! sampling (PNG + SVG through the shared line chart), and the downsampled phase-error map
//! (a PNG image, colour = RMS error per pixel).

use super::phase_error::PhaseErrorReport;
use crate::error::{Error, Result};
use crate::plot::{line_chart, Series};
use image::ImageEncoder;
use std::path::{Path, PathBuf};

/// A figure and the definition printed beside it.
pub struct Figure {
    pub files: Vec<PathBuf>,
    pub title: &'static str,
    pub definition: String,
}

/// Blue (0) to yellow (1) to red (beyond), for the map.
fn colour(v: f64) -> [u8; 3] {
    if v.is_nan() {
        return [255, 255, 255];
    }
    let t = v.clamp(0.0, 1.0);
    let r = (255.0 * t.min(0.5) * 2.0) as u8;
    let g = (255.0 * (1.0 - (t - 0.5).abs() * 2.0).max(0.2)) as u8;
    let b = (255.0 * (1.0 - t)) as u8;
    [r, g, b]
}

/// Write every figure of the phase report into `dir`.
pub fn phase_figures(dir: &Path, p: &PhaseErrorReport) -> Result<Vec<Figure>> {
    let mut figs = Vec::new();
    let h: Vec<(f64, f64)> = p
        .histogram_counts
        .iter()
        .enumerate()
        .flat_map(|(k, &c)| {
            let (a, b) = (p.histogram_edges_rad[k], p.histogram_edges_rad[k + 1]);
            [(a, c as f64), (b, c as f64)]
        })
        .collect();
    figs.push(Figure {
        files: line_chart(dir.join("verify_phase_histogram"), "Phase error histogram", "error (rad)", "posts", &[Series::line("posts per bin", h)])?,
        title: "Phase error histogram",
        definition: format!("error = wrap(realised - designed - c) in [-pi, pi), c = {:.4} rad the circular-mean offset; realised = library phase of the matched post + dphase/dd x diameter error; designed = phi(r) of design.json at the post's site", p.offset_rad),
    });
    let r: Vec<(f64, f64)> = p
        .radial_um
        .iter()
        .zip(&p.radial_rms_rad)
        .filter(|(_, v)| v.is_finite())
        .map(|(&a, &b)| (a, b))
        .collect();
    figs.push(Figure {
        files: line_chart(dir.join("verify_phase_radial"), "Phase error by radius", "radius (um)", "RMS error (rad)", &[Series::line("RMS over posts in the ring", r)])?,
        title: "Radial profile of the phase error",
        definition: "RMS of the error over the posts whose site radius falls in each ring (equal-width rings from 0 to the metasurface radius)".into(),
    });
    let s: Vec<(f64, f64)> = p
        .sampling_radius_um
        .iter()
        .zip(&p.sampling_posts_per_2pi)
        .map(|(&a, &b)| (a, b.min(20.0)))
        .collect();
    let lim = vec![(0.0, 2.0), (p.radius_um, 2.0)];
    figs.push(Figure {
        files: line_chart(dir.join("verify_sampling"), "Local sampling of the phase", "radius (um)", "posts per 2 pi (clipped at 20)", &[Series::line("2 pi / (p |dphi/dr|)", s), Series::dashed("aliasing limit 2", lim)])?,
        title: "Local sampling",
        definition: format!("posts per 2 pi = 2 pi / (p |grad phi|), p = {:.3} um; below 2 the phase is aliased (|grad phi| > pi / p); aliased area fraction {:.4}{}", p.pitch_um, p.aliased_area_fraction, p.aliased_from_radius_um.map(|r| format!(", from r = {r:.1} um")).unwrap_or_default()),
    });
    // Map.
    let m = p.map_pixels;
    let vmax = p
        .map_rms_rad
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max)
        .max(1e-12);
    let mut rgb = vec![0u8; m * m * 3];
    for y in 0..m {
        for x in 0..m {
            // Image rows top-down = +y first.
            let v = p.map_rms_rad[(m - 1 - y) * m + x] / vmax;
            rgb[(y * m + x) * 3..(y * m + x) * 3 + 3].copy_from_slice(&colour(v));
        }
    }
    let path = dir.join("verify_phase_map.png");
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new(&mut bytes)
        .write_image(&rgb, m as u32, m as u32, image::ExtendedColorType::Rgb8)
        .map_err(|e| Error::io(&path, std::io::Error::other(e)))?;
    crate::io::write_atomic(&path, &bytes)?;
    figs.push(Figure {
        files: vec![path],
        title: "Phase error map",
        definition: format!("RMS error of the posts in each of {m} x {m} pixels over the metasurface's bounding square (+x right, +y up); colour from blue (0) through green to red ({vmax:.3} rad, the largest pixel); white: no post"),
    });
    Ok(figs)
}
