//! Speed against accuracy of the render methods on the reference lens's PSF bank: for each
//! scene, exact superposition (the reference) and the sector methods (blended and hard) as the
//! node grid grows, at one wavelength (532 nm, monochrome: the methods are compared, not the
//! colour), without stray light (the same for every method). Prints a table, writes
//! `reports/bench/render_methods.json` and the chart `reports/render/speed_accuracy.{png,svg}`.
//!
//! `cargo run --release --example bench_render -- [--bank out/fisheye140/backsim]
//! [--extent-deg 60] [--scene-pixels 256]`

use metafab::plot::{line_chart, Series};
use metafab::progress::Progress;
use metafab::render::bank::Bank;
use metafab::render::scene::{Extent, Scene};
use metafab::render::{self, Method, RenderOptions};
use std::time::Instant;

fn arg(name: &str, default: &str) -> String {
    let a: Vec<String> = std::env::args().collect();
    a.iter()
        .position(|x| x == name)
        .and_then(|i| a.get(i + 1).cloned())
        .unwrap_or_else(|| default.to_string())
}

fn main() -> metafab::Result<()> {
    let bank_dir = arg("--bank", "out/fisheye140/backsim");
    let extent: f64 = arg("--extent-deg", "60").parse().expect("--extent-deg");
    let side: usize = arg("--scene-pixels", "256")
        .parse()
        .expect("--scene-pixels");
    let mut bank = Bank::load(std::path::Path::new(&bank_dir))?;
    let wi = bank.wavelength(532.0).expect("532 nm in the bank");
    bank.psfs = vec![bank.psfs[wi].clone()];
    bank.wavelengths_nm = vec![532.0];
    let base = RenderOptions {
        stray: false,
        sensor: render::sensor::SensorOptions {
            noise: false,
            ..Default::default()
        },
        ..RenderOptions::default()
    };
    let grids: [[usize; 2]; 5] = [[2, 4], [4, 8], [7, 12], [14, 24], [14, 36]];
    let mut rows = Vec::new();
    let mut series = Vec::new();
    for name in ["bars", "star"] {
        let scene = Scene::builtin(
            name,
            side,
            Extent::Angular {
                full_width_deg: extent,
            },
        )?;
        let t = Instant::now();
        let ex = render::render(
            &bank,
            &scene,
            &RenderOptions {
                method: Method::Exact,
                ..base.clone()
            },
            &Progress::hidden(),
        )?;
        let t_exact = t.elapsed().as_secs_f64();
        println!(
            "{name}: {} x {} cells, fields to {:.1} deg; exact {t_exact:.1} s",
            ex.pixels, ex.pixels, ex.report.scene_max_field_deg
        );
        rows.push(serde_json::json!({"scene": name, "method": "exact", "seconds": t_exact, "relative_l2": 0.0}));
        // (method, ladder of settings): sector grids, ranks on a 14 x 24 basis, polar samples
        // per cell.
        let ladders: Vec<(Method, Vec<RenderOptions>)> = vec![
            (
                Method::Blended,
                grids
                    .iter()
                    .map(|g| RenderOptions {
                        method: Method::Blended,
                        n_theta: g[0],
                        n_phi: g[1],
                        ..base.clone()
                    })
                    .collect(),
            ),
            (
                Method::Sectors,
                grids
                    .iter()
                    .map(|g| RenderOptions {
                        method: Method::Sectors,
                        n_theta: g[0],
                        n_phi: g[1],
                        ..base.clone()
                    })
                    .collect(),
            ),
            (
                Method::LowRank,
                [5usize, 10, 20, 40, 80, 160]
                    .iter()
                    .map(|&r| RenderOptions {
                        method: Method::LowRank,
                        rank: r,
                        ..base.clone()
                    })
                    .collect(),
            ),
            (
                Method::Ring,
                [0.5, 1.0, 1.5, 2.0, 3.0]
                    .iter()
                    .map(|&q| RenderOptions {
                        method: Method::Ring,
                        ring_q: q,
                        ..base.clone()
                    })
                    .collect(),
            ),
        ];
        for (method, ladder) in ladders {
            let mut pts = Vec::new();
            for o in ladder {
                let t = Instant::now();
                let c = render::render(&bank, &scene, &o, &Progress::hidden())?;
                let secs = t.elapsed().as_secs_f64();
                let e = render::relative_l2(&c.linear, &ex.linear);
                println!(
                    "  {method:?} {}: {secs:>6.1} s, x{:>5.1} faster, relative L2 {e:.4}",
                    c.report.method_settings,
                    t_exact / secs
                );
                pts.push((secs.log10(), e.max(1e-6).log10()));
                rows.push(serde_json::json!({
                    "scene": name, "method": method, "settings": c.report.method_settings,
                    "seconds": secs, "speedup": t_exact / secs, "relative_l2": e,
                }));
            }
            series.push(Series::line(format!("{name} {method:?}"), pts));
        }
        series.push(Series::points(
            format!("{name} exact"),
            vec![(t_exact.log10(), -6.0)],
        ));
    }
    std::fs::create_dir_all("reports/bench").ok();
    metafab::io::write_json(
        "reports/bench/render_methods.json",
        &serde_json::json!({
            "definition": "relative L2 error ||I - I_exact|| / ||I_exact|| of the capture at 532 nm (no stray light, no noise) against exact superposition, and wall time, as each method's setting grows (blended and sectors: rings x azimuth steps; low-rank: eigen-PSFs on a 14 x 24 node basis; ring: polar samples per render cell); exact plotted at 1e-6; same machine, same run",
            "bank": bank_dir, "extent_deg": extent, "scene_pixels": side,
            "threads": rayon::current_num_threads(),
            "rows": rows,
        }),
    )?;
    line_chart(
        "reports/render/speed_accuracy",
        &format!("render methods at 532 nm, scene {extent} deg wide (exact at 1e-6)"),
        "log10 wall time (s)",
        "log10 relative L2 error vs exact",
        &series,
    )?;
    Ok(())
}
