//! Figures of the verification report: phase-error histogram, radial RMS profile and local
//! sampling (PNG + SVG through the shared line chart), and the downsampled phase-error map
//! (PNG + SVG through the shared map: axes in um, colour bar in rad).

use super::phase_error::PhaseErrorReport;
use crate::error::Result;
use crate::plot::map::{write_map, Map, MapStyle, Scale};
use crate::plot::{line_chart, Series};
use std::path::{Path, PathBuf};

/// A figure and the definition printed beside it.
pub struct Figure {
    pub files: Vec<PathBuf>,
    pub title: &'static str,
    pub definition: String,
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
        definition: format!("error = wrap(realised - designed - c) in [-pi, pi) about c = {:.4} rad, the least-squares global offset; realised = library phase of the matched post + dphase/dd x diameter error; designed = phi(r) of design.json at the post's site", p.offset_rad),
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
    // Map: pixel (x, y) covers [-R + x d, -R + (x+1) d) with d = 2R / m, row-major from -R.
    let m = p.map_pixels;
    let d = 2.0 * p.radius_um / m.max(1) as f64;
    let map = Map {
        nx: m,
        ny: m,
        data: &p.map_rms_rad,
        x0_um: -p.radius_um + 0.5 * d,
        y0_um: -p.radius_um + 0.5 * d,
        dx_um: d,
        dy_um: d,
    };
    let vmax = p
        .map_rms_rad
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(0.0, f64::max);
    let files = write_map(
        dir.join("verify_phase_map"),
        &map,
        &MapStyle::new(
            "Phase error map (RMS over the posts in each pixel)",
            "RMS phase error (rad)",
            Scale::Linear,
        ),
    )?;
    figs.push(Figure {
        files,
        title: "Phase error map",
        definition: format!("RMS error of the posts in each of {m} x {m} pixels of {d:.2} um over the metasurface's bounding square (axes: position on the metasurface, um); colour linear from 0 to {vmax:.3} rad, the largest pixel; white: no post"),
    });
    Ok(figs)
}
