//! Speed against accuracy of the stray-light trace (`metafab::straylight::analyse`) on the
//! reference lens with its marks in windows of the film (`mark_design = "window"`, marks at
//! (+-1000, +-1000) um): the face is drawn by the layout's own film and mark code in memory,
//! rasterised at 1 um, and traced at coarser and finer point spacings and direction sets. The
//! figures are the windows' power on the sensor and their share of the image circle's light
//! against the finest run; the time is wall clock on this machine (2 threads). Writes
//! `reports/bench/stray_light.json`.
//!
//! Needs the design of `metafab run` (`out/fisheye140/design.json`).
//!
//! `cargo run --release --example stray_light`

use metafab::layout::{aperture, marks};
use metafab::pdk::Pdk;
use metafab::straylight::{self as sl, PolyUm, StrayOptions};
use std::time::Instant;

fn main() -> metafab::Result<()> {
    let _ = metafab::alloc::keep_freed_memory();
    let recipe = metafab::recipe::load("layouts/fisheye140.toml")?;
    let system = &recipe.recipe.system;
    let pdk = Pdk::load("pdk", None)?;
    let design_path = std::path::Path::new("out/fisheye140/design.json");
    let design = metafab::design::DesignFile::load(design_path)?;
    let wl = system.optics.wavelength_um;
    let stack = sl::StackSpec {
        system: system.clone(),
    }
    .stack(&design.phase, wl, design.air_gap(design_path)?)?;
    // The window design as layout draws it (dbu = 1 nm), mirrored like the aperture file and
    // mirrored back: the face in the metasurface frame.
    let um = |v: f64| (v * 1000.0).round() as i64;
    let plan = marks::MarkPlan::new(&pdk.rules.marks, (um(1000.0), um(1000.0)), um);
    let windows: Vec<(i64, i64, i64, i64)> = plan
        .keepouts()
        .iter()
        .map(|p| (p[0].0, p[0].1, p[2].0, p[2].1))
        .collect();
    let film = aperture::film((um(1250.0), um(1250.0)), um(110.0), &windows)?;
    let to_um = |p: &marks::Poly| -> PolyUm {
        p.iter()
            .map(|&(x, y)| (x as f64 / 1000.0, y as f64 / 1000.0))
            .collect()
    };
    let mut opaque: Vec<PolyUm> = film.polygons.iter().map(to_um).collect();
    opaque.extend(plan.frames().iter().map(to_um));
    opaque.push(to_um(&plan.flag()));
    let active = system.sensor.active_area_um;
    let fov = system.optics.half_fov_deg;
    let mut rows = Vec::new();
    let mut reference = None;
    // Finest first: it is the reference the others are judged against.
    for &(trace_um, rings, azimuths) in &[
        (2.0, 48, 96),
        (2.0, 24, 48),
        (4.0, 48, 96),
        (4.0, 24, 48),
        (8.0, 24, 48),
        (8.0, 12, 24),
        (16.0, 12, 24),
    ] {
        let o = StrayOptions {
            trace_um,
            rings,
            azimuths,
            ..StrayOptions::default()
        };
        let t = Instant::now();
        let face = sl::clear_face(
            [-1250.0, -1250.0, 1250.0, 1250.0],
            &opaque,
            o.cell_um,
            o.trace_um,
            o.max_cells,
        );
        let r = sl::analyse(&face, &stack, fov, active, 0.0, &o);
        let s = t.elapsed().as_secs_f64();
        let sensor = r.other_sensor_power_vs_stop.unwrap_or(f64::NAN);
        let circle = r.other_image_circle_vs_stop;
        let (s0, c0) = *reference.get_or_insert((sensor, circle));
        println!(
            "trace {trace_um:4.1} um  directions {rings:2} x {azimuths:3}  rays {:>11}  {s:6.2} s  on sensor {sensor:.4} (err {:+.2e})  image circle {circle:.4} (err {:+.2e})",
            r.sampling.rays,
            sensor - s0,
            circle - c0
        );
        rows.push(serde_json::json!({
            "trace_um": trace_um, "rings": rings, "azimuths": azimuths, "rays": r.sampling.rays,
            "seconds": s, "clear_areas_besides_stop": r.other_regions,
            "other_sensor_power_vs_stop": sensor, "other_image_circle_vs_stop": circle,
            "error_sensor_vs_finest": sensor - s0, "error_image_circle_vs_finest": circle - c0,
        }));
    }
    let v = serde_json::json!({
        "definition": "the mark windows of mark_design = \"window\" (marks at +-1000 um, 220 um keep-out windows less the 120 um frames) on the reference lens: their power on the IMX335 active area and in the image circle, as fractions of the stop's, under a uniform scene over +-70 deg (metafab::straylight::analyse), at each point spacing and direction set; errors against the finest run; wall clock with 2 threads",
        "machine": "2 cores (shared), release build",
        "rows": rows,
    });
    std::fs::create_dir_all("reports/bench").map_err(|e| metafab::Error::io("reports/bench", e))?;
    metafab::io::write_json("reports/bench/stray_light.json", &v)?;
    Ok(())
}
