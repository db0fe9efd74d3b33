//! Figures of the design stage (PNG and SVG): spot diagrams with Airy circles, image height
//! and chief-ray position against field, RMS against field beside the Airy radius, phase and
//! local deflection against radius with the lattice's sampling limit.

use super::analysis::deflection;
use super::merit::{spot, spots, Spot};
use super::pupil::{rings, square_grid};
use super::report::DesignReport;
use super::system::LensSystem;
use super::trace::{field_direction, trace};
use super::DesignOptions;
use crate::error::Result;
use crate::plot::{draw_both, line_chart, plot_err, Drawable, Series};
use nalgebra::Vector2;
use plotters::prelude::*;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// Fields of the spot-diagram figure (seed Fig. 2a), those inside the half-FOV.
const SPOT_FIELDS_DEG: [f64; 4] = [0.0, 20.0, 40.0, 70.0];

struct SpotDiagrams<'a> {
    spots: &'a [Spot],
    airy_um: f64,
}

impl Drawable for SpotDiagrams<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<()> {
        let (title, body) = area.split_vertically(40);
        title
            .titled(
                "Spot diagrams relative to the centroid (um); circle: Airy radius 0.61 lambda/NA_traced",
                ("sans-serif", 18),
            )
            .map_err(plot_err)?;
        let panels = body.split_evenly((1, self.spots.len().max(1)));
        for (sp, panel) in self.spots.iter().zip(panels.iter()) {
            let ext = sp
                .rays
                .iter()
                .map(|(p, _)| (p.image - sp.centroid).amax())
                .fold(self.airy_um, f64::max)
                * 1.15;
            let mut chart = ChartBuilder::on(panel)
                .caption(
                    format!("{:.0} deg, RMS {:.3} um", sp.angle_deg, sp.rms_um),
                    ("sans-serif", 16),
                )
                .margin(10)
                .x_label_area_size(35)
                .y_label_area_size(45)
                .build_cartesian_2d(-ext..ext, -ext..ext)
                .map_err(plot_err)?;
            chart
                .configure_mesh()
                .x_desc("x (um)")
                .y_desc("y (um)")
                .label_style(("sans-serif", 12))
                .draw()
                .map_err(plot_err)?;
            let c = sp.centroid;
            chart
                .draw_series(sp.rays.iter().map(|(p, _)| {
                    let d: Vector2<f64> = p.image - c;
                    Circle::new((d.x, d.y), 1, BLUE.filled())
                }))
                .map_err(plot_err)?;
            let airy: Vec<(f64, f64)> = (0..=200)
                .map(|i| {
                    let t = 2.0 * std::f64::consts::PI * i as f64 / 200.0;
                    (self.airy_um * t.cos(), self.airy_um * t.sin())
                })
                .collect();
            chart
                .draw_series(LineSeries::new(airy, RED.stroke_width(2)))
                .map_err(plot_err)?;
        }
        Ok(())
    }
}

/// Write every figure into `dir`; returns the file names written.
pub fn write_all(
    dir: &Path,
    opts: &DesignOptions,
    sys: &LensSystem,
    report: &DesignReport,
) -> Result<Vec<String>> {
    let phase = &report.phase;
    let half_fov = report
        .local_incidence
        .fields_deg
        .last()
        .copied()
        .unwrap_or(0.0);
    let mut files: Vec<PathBuf> = Vec::new();

    // Spot diagrams.
    let grid = square_grid(sys.stop_radius_um, opts.spot_grid);
    let spot_fields: Vec<f64> = SPOT_FIELDS_DEG
        .iter()
        .copied()
        .filter(|&a| a <= half_fov + 1e-9)
        .collect();
    let sd: Vec<Spot> = spot_fields
        .par_iter()
        .map(|&a| spot(sys, phase, a, &grid))
        .collect();
    files.extend(draw_both(
        dir.join("spot_diagrams"),
        (1600, 460),
        &SpotDiagrams {
            spots: &sd,
            airy_um: report.airy_radius_um,
        },
    )?);

    // Dense field sweep: RMS, image height, chief ray.
    let n = (half_fov * 2.0).floor() as usize;
    let sweep: Vec<f64> = (0..=n).map(|i| i as f64 * 0.5).collect();
    let sw = spots(sys, phase, &sweep, &rings(sys.stop_radius_um, opts.pupil));
    let chief: Vec<(f64, f64)> = sweep
        .iter()
        .filter_map(|&a| {
            trace(sys, phase, field_direction(a), Vector2::zeros())
                .ok()
                .map(|p| (a, p.metasurface.x))
        })
        .collect();
    let rms: Vec<(f64, f64)> = sw.iter().map(|s| (s.angle_deg, s.rms_um)).collect();
    let airy = report.airy_radius_um;
    files.extend(line_chart(
        dir.join("rms_spot"),
        "RMS spot radius about the centroid vs field; Airy radius 0.61 lambda/NA_traced",
        "field angle in air (deg)",
        "radius (um)",
        &[
            Series::line("RMS spot radius", rms),
            Series::points(
                "reported fields",
                report
                    .fields
                    .iter()
                    .map(|f| (f.angle_deg, f.rms_spot_um))
                    .collect(),
            ),
            Series::dashed("Airy radius", vec![(0.0, airy), (half_fov, airy)]),
            Series::dashed(
                "Airy radius / 3",
                vec![(0.0, airy / 3.0), (half_fov, airy / 3.0)],
            ),
        ],
    )?);
    files.extend(line_chart(
        dir.join("image_height"),
        "Image height (spot centroid, |x| on the pixels) and chief-ray x on the metasurface",
        "field angle in air (deg)",
        "position (um)",
        &[
            Series::line(
                "image height",
                sw.iter()
                    .map(|s| (s.angle_deg, s.centroid.x.abs()))
                    .collect(),
            ),
            Series::line("chief ray on metasurface", chief),
        ],
    )?);

    // Phase and deflection against radius.
    let r_max = sys.metasurface_radius_um;
    let radii: Vec<f64> = (0..=770).map(|i| r_max * i as f64 / 770.0).collect();
    files.extend(line_chart(
        dir.join("phase_profile"),
        "Phase phi(r) = sum a_i (r/R)^(2i) (unwrapped)",
        "radius (um)",
        "phase (rad)",
        &[Series::line(
            "phi",
            radii.iter().map(|&r| (r, phase.phase(r))).collect(),
        )],
    )?);
    let lambda = report.wavelength_um;
    let limit = report.sampling.deflection_limit;
    let hit = report
        .sampling
        .ray_radii_um
        .iter()
        .map(|iv| iv[1])
        .fold(0.0, f64::max);
    files.extend(line_chart(
        dir.join("local_deflection"),
        "Local deflection (lambda/2pi)|dphi/dr| vs the lattice limit lambda/(2p)",
        "radius (um)",
        "deflection (direction cosines)",
        &[
            Series::line(
                "deflection",
                radii
                    .iter()
                    .map(|&r| (r, deflection(phase, lambda, r)))
                    .collect(),
            ),
            Series::dashed(
                format!("lambda/(2p), p = {} um", report.sampling.lattice_pitch_um),
                vec![(0.0, limit), (r_max, limit)],
            ),
            Series::dashed("outermost ray radius", vec![(hit, 0.0), (hit, limit * 1.1)]),
        ],
    )?);
    Ok(files
        .iter()
        .filter_map(|p| p.file_name().map(|s| s.to_string_lossy().into_owned()))
        .collect())
}
