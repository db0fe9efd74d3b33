//! Figures of the stray-light analysis: the landing maps on the pixel plane (PNG, square-root
//! scale: red the light of the clear areas besides the stop, green the stop's) and the
//! irradiance of each against the distance from the axis (PNG and SVG).

use super::StrayReport;
use crate::error::{Error, Result};
use crate::plot::{line_chart, Series};
use image::ImageEncoder;
use std::path::{Path, PathBuf};

/// Write `<stem>_map.png` and `<stem>_radial.{png,svg}`.
pub fn figures(stem: &Path, r: &StrayReport) -> Result<Vec<PathBuf>> {
    let m = &r.maps;
    let max = |v: &[f64]| v.iter().copied().fold(0.0, f64::max).max(f64::MIN_POSITIVE);
    let (ms, mo) = (max(&m.stop), max(&m.other));
    let mut px = Vec::with_capacity(3 * m.nx * m.ny);
    // Rows from the top (+y) down, as an image is read.
    for j in (0..m.ny).rev() {
        for i in 0..m.nx {
            let k = j * m.nx + i;
            px.push((255.0 * (m.other[k] / mo).clamp(0.0, 1.0).sqrt()).round() as u8);
            px.push((255.0 * (m.stop[k] / ms).clamp(0.0, 1.0).sqrt()).round() as u8);
            px.push(0);
        }
    }
    let map_path = PathBuf::from(format!("{}_map.png", stem.display()));
    let mut bytes = Vec::new();
    image::codecs::png::PngEncoder::new(&mut bytes)
        .write_image(
            &px,
            m.nx as u32,
            m.ny as u32,
            image::ExtendedColorType::Rgb8,
        )
        .map_err(|e| Error::io(&map_path, std::io::Error::other(e)))?;
    crate::io::write_atomic(&map_path, &bytes)?;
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
    let mut files = line_chart(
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
    )?;
    files.insert(0, map_path);
    Ok(files)
}
