//! Figures of a build: phase and transmission against diameter with the chosen posts marked,
//! angle-dependent phase and transmission maps of the posts (angle against post index, TE and
//! TM), and the posts' phase against wavelength.

use super::Built;
use crate::error::Result;
use crate::plot::{draw_both, line_chart, plot_err, Drawable, Series};
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// A cell map: `values[col][row]` drawn as coloured cells, columns = posts, rows = angles.
struct CellMap<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    values: &'a [Vec<f64>],
    rows: &'a [f64],
    range: (f64, f64),
}

fn colour(t: f64) -> RGBColor {
    // A perceptually ordered blue-to-yellow ramp.
    let t = t.clamp(0.0, 1.0);
    let stops = [
        (0.0, (68.0, 1.0, 84.0)),
        (0.25, (59.0, 82.0, 139.0)),
        (0.5, (33.0, 145.0, 140.0)),
        (0.75, (94.0, 201.0, 98.0)),
        (1.0, (253.0, 231.0, 37.0)),
    ];
    for w in stops.windows(2) {
        let ((a, ca), (b, cb)) = (w[0], w[1]);
        if t <= b {
            let f = (t - a) / (b - a);
            let mix = |x: f64, y: f64| (x + f * (y - x)).round() as u8;
            return RGBColor(mix(ca.0, cb.0), mix(ca.1, cb.1), mix(ca.2, cb.2));
        }
    }
    RGBColor(253, 231, 37)
}

impl Drawable for CellMap<'_> {
    fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, plotters::coord::Shift>,
    ) -> Result<()> {
        let (main, bar) = area.split_horizontally(area.dim_in_pixel().0 as i32 - 110);
        let nc = self.values.len();
        let nr = self.rows.len();
        let dy = if nr > 1 {
            self.rows[1] - self.rows[0]
        } else {
            1.0
        };
        let mut chart = ChartBuilder::on(&main)
            .caption(self.title, ("sans-serif", 20))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(
                -0.5..nc as f64 - 0.5,
                self.rows[0] - dy / 2.0..self.rows[nr - 1] + dy / 2.0,
            )
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .x_desc(self.x_label)
            .y_desc(self.y_label)
            .x_labels(nc)
            .x_label_formatter(&|x| format!("{}", x.round() as i64))
            .disable_mesh()
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(plot_err)?;
        let (lo, hi) = self.range;
        for (c, col) in self.values.iter().enumerate() {
            for (r, &v) in col.iter().enumerate() {
                let y = self.rows[r];
                let x = c as f64;
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x - 0.5, y - dy / 2.0), (x + 0.5, y + dy / 2.0)],
                        colour((v - lo) / (hi - lo)).filled(),
                    )))
                    .map_err(plot_err)?;
            }
        }
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(40)
            .margin_bottom(57)
            .margin_right(10)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..1.0, lo..hi)
            .map_err(plot_err)?;
        cb.configure_mesh()
            .disable_x_axis()
            .disable_mesh()
            .label_style(("sans-serif", 12))
            .draw()
            .map_err(plot_err)?;
        let n = 100;
        for i in 0..n {
            let a = lo + (hi - lo) * i as f64 / n as f64;
            let b = lo + (hi - lo) * (i + 1) as f64 / n as f64;
            cb.draw_series(std::iter::once(Rectangle::new(
                [(0.0, a), (1.0, b)],
                colour((i as f64 + 0.5) / n as f64).filled(),
            )))
            .map_err(plot_err)?;
        }
        Ok(())
    }
}

/// Write every figure of `built` under `dir`; returns the files.
pub fn write_all(built: &Built, dir: &Path) -> Result<Vec<PathBuf>> {
    let lib = &built.library;
    let key = &lib.material;
    let mut files = Vec::new();
    let nm = |d: f64| d * 1000.0;
    let sw = &built.sweep;
    let p0 = built.chosen[0].index;
    let ref_phase = sw[p0].phase_rad;
    let marks_phase: Vec<(f64, f64)> = built
        .chosen
        .iter()
        .map(|c| (nm(c.diameter_um), sw[c.index].phase_rad - ref_phase))
        .collect();
    let marks_t: Vec<(f64, f64)> = built
        .chosen
        .iter()
        .map(|c| (nm(c.diameter_um), c.transmission))
        .collect();
    files.extend(line_chart(
        dir.join("sweep_phase"),
        &format!("{key}: zero-order phase vs diameter, 532 nm, normal incidence (unwrapped, rel. post 0)"),
        "diameter (nm)",
        "phase (rad)",
        &[
            Series::line("phase", sw.iter().map(|p| (nm(p.diameter_um), p.phase_rad - ref_phase)).collect()),
            Series::points("chosen posts", marks_phase),
        ],
    )?);
    files.extend(line_chart(
        dir.join("sweep_transmission"),
        &format!("{key}: zero-order power transmission vs diameter, 532 nm, normal incidence"),
        "diameter (nm)",
        "transmission",
        &[
            Series::line(
                "T",
                sw.iter()
                    .map(|p| (nm(p.diameter_um), p.transmission))
                    .collect(),
            ),
            Series::points("chosen posts", marks_t),
        ],
    )?);
    let iw = lib
        .table
        .wavelengths_um
        .iter()
        .position(|&w| (w - lib.design_wavelength_um).abs() < 1e-12)
        .unwrap_or(0);
    let angles = &lib.table.angles_deg;
    for (pol, tab) in [("te", &lib.table.te), ("tm", &lib.table.tm)] {
        let phase: Vec<Vec<f64>> = tab
            .iter()
            .map(|w| {
                w[iw]
                    .iter()
                    .map(|v| v[1].atan2(v[0]).rem_euclid(std::f64::consts::TAU))
                    .collect()
            })
            .collect();
        let trans: Vec<Vec<f64>> = tab
            .iter()
            .map(|w| w[iw].iter().map(|v| v[0] * v[0] + v[1] * v[1]).collect())
            .collect();
        let up = pol.to_uppercase();
        files.extend(draw_both(
            dir.join(format!("angle_phase_{pol}")),
            (800, 600),
            &CellMap {
                title: &format!("{key}: phase (rad, 0..2pi) at 532 nm, {up}, x-z plane"),
                x_label: "post index",
                y_label: "angle in substrate (deg)",
                values: &phase,
                rows: angles,
                range: (0.0, std::f64::consts::TAU),
            },
        )?);
        files.extend(draw_both(
            dir.join(format!("angle_transmission_{pol}")),
            (800, 600),
            &CellMap {
                title: &format!("{key}: zero-order transmission at 532 nm, {up}, x-z plane"),
                x_label: "post index",
                y_label: "angle in substrate (deg)",
                values: &trans,
                rows: angles,
                range: (0.0, 1.0),
            },
        )?);
    }
    let wl = &lib.table.wavelengths_um;
    let tau = std::f64::consts::TAU;
    // Unwrap outwards from the design wavelength, where the phases are the posts' entries.
    let unwrap_from = |ph: &[f64], start: usize, first: f64| -> Vec<f64> {
        let mut out = vec![0.0; ph.len()];
        out[start] = first;
        for i in start + 1..ph.len() {
            out[i] = ph[i] + tau * ((out[i - 1] - ph[i]) / tau).round();
        }
        for i in (0..start).rev() {
            out[i] = ph[i] + tau * ((out[i + 1] - ph[i]) / tau).round();
        }
        out
    };
    let arg = |v: &[f64; 2]| v[1].atan2(v[0]);
    let mut absolute = Vec::new();
    let mut relative = Vec::new();
    for (p, w) in lib.table.te.iter().enumerate() {
        let ph: Vec<f64> = w.iter().map(|a| arg(&a[0])).collect();
        let un = unwrap_from(&ph, iw, lib.posts[p].phase_rad);
        absolute.push(Series::line(
            format!("post {p}"),
            wl.iter().zip(&un).map(|(&x, &y)| (x * 1000.0, y)).collect(),
        ));
        let rel: Vec<f64> = w
            .iter()
            .zip(&lib.table.te[0])
            .map(|(a, b)| select_wrap_pos(arg(&a[0]) - arg(&b[0])))
            .collect();
        let un = unwrap_from(&rel, iw, lib.posts[p].phase_rad);
        relative.push(Series::line(
            format!("post {p}"),
            wl.iter().zip(&un).map(|(&x, &y)| (x * 1000.0, y)).collect(),
        ));
    }
    files.extend(line_chart(
        dir.join("phase_vs_wavelength"),
        &format!("{key}: post phase vs wavelength, normal incidence, TE (rel. post 0 at 532 nm)"),
        "wavelength (nm)",
        "phase (rad, unwrapped from 532 nm)",
        &absolute,
    )?);
    files.extend(line_chart(
        dir.join("phase_vs_wavelength_relative"),
        &format!("{key}: post phase minus post 0 phase at the same wavelength, normal, TE"),
        "wavelength (nm)",
        "relative phase (rad, unwrapped from 532 nm)",
        &relative,
    )?);
    Ok(files)
}

/// Wrap to `[0, 2 pi)`.
fn select_wrap_pos(x: f64) -> f64 {
    x.rem_euclid(std::f64::consts::TAU)
}
