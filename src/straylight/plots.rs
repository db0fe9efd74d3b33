//! Figures of the stray-light analysis: the landing maps on the pixel plane (the light of the
//! clear areas besides the stop, and the stop's; axes in um, log colour bar of irradiance,
//! the image circle and the sensor's active area drawn over them) and the irradiance of each
//! against the distance from the axis; PNG and SVG.

use super::StrayReport;
use crate::error::Result;
use crate::plot::map::{write_map, Map, MapStyle, Outline, Scale};
use crate::plot::{line_chart, Series};
use std::path::{Path, PathBuf};

/// Write `<stem>_map.{png,svg}` (the light of the clear areas besides the stop),
/// `<stem>_stop_map.{png,svg}` (the stop's) and `<stem>_radial.{png,svg}`.
pub fn figures(stem: &Path, r: &StrayReport) -> Result<Vec<PathBuf>> {
    let m = &r.maps;
    // Irradiance: fraction of the stop's power per mm^2; zero bins are "no light" (white)
    // so that where the light does not go reads at a glance.
    let per_mm2 = 1.0 / (m.bin_um * m.bin_um * 1e-6);
    let irr = |v: &[f64]| -> Vec<f64> {
        v.iter()
            .map(|&p| if p > 0.0 { p * per_mm2 } else { f64::NAN })
            .collect()
    };
    let mut outlines = vec![Outline::circle(
        0.0,
        0.0,
        r.sensor.image_circle_um,
        [228, 26, 28],
    )];
    let mut note = String::from("red: image circle");
    if let Some([w, h]) = r.sensor.active_um {
        outlines.push(Outline::rect(0.0, 0.0, 0.5 * w, 0.5 * h, [0, 0, 0]));
        note.push_str(", black: active area");
    }
    let mut files = Vec::new();
    for (name, data, what) in [
        ("map", &m.other, "the clear areas besides the stop"),
        ("stop_map", &m.stop, "the stop"),
    ] {
        let v = irr(data);
        let map = Map {
            nx: m.nx,
            ny: m.ny,
            data: &v,
            x0_um: m.origin_um[0] + 0.5 * m.bin_um,
            y0_um: m.origin_um[1] + 0.5 * m.bin_um,
            dx_um: m.bin_um,
            dy_um: m.bin_um,
        };
        let mut style = MapStyle::new(
            format!("Light through {what} ({note})"),
            "irradiance (fraction of the stop's power per mm^2), log; white: none",
            Scale::Log { decades: 4.0 },
        );
        style.outlines = outlines.clone();
        files.extend(write_map(
            format!("{}_{name}", stem.display()),
            &map,
            &style,
        )?);
    }
    // Irradiance (fraction of the stop's power per mm^2) in rings of 4 bins.
    let dr = 4.0 * m.bin_um;
    let reach = (m.nx.max(m.ny) as f64) * m.bin_um * 0.75;
    let rings = ((reach / dr).ceil() as usize).max(1);
    let (mut s, mut o, mut a) = (vec![0.0; rings], vec![0.0; rings], vec![0.0; rings]);
    for j in 0..m.ny {
        for i in 0..m.nx {
            let x = m.origin_um[0] + (i as f64 + 0.5) * m.bin_um;
            let y = m.origin_um[1] + (j as f64 + 0.5) * m.bin_um;
            let k = (x.hypot(y) / dr) as usize;
            if k < rings {
                s[k] += m.stop[j * m.nx + i];
                o[k] += m.other[j * m.nx + i];
                a[k] += m.bin_um * m.bin_um * 1e-6;
            }
        }
    }
    let pts = |v: &[f64]| -> Vec<(f64, f64)> {
        (0..rings)
            .filter(|&k| a[k] > 0.0)
            .map(|k| ((k as f64 + 0.5) * dr, v[k] / a[k]))
            .collect()
    };
    files.extend(line_chart(
        format!("{}_radial", stem.display()),
        &format!(
            "Light on the pixel plane under a uniform scene over +-{} deg (image circle {:.0} um)",
            r.half_fov_deg, r.sensor.image_circle_um
        ),
        "distance from the axis (um)",
        "irradiance (fraction of the stop's power per mm^2)",
        &[
            Series::line("through the stop", pts(&s)),
            Series::line("through the other clear areas", pts(&o)),
        ],
    )?);
    Ok(files)
}
