//! Benchmark of the back-simulation: the full default set (9 fields x 5 wavelengths, TE and
//! TM) of the reference lens, each field's lit footprint only, wall time and peak RSS; and one
//! field (70 deg, 532 nm, one polarisation) against a numpy/scipy implementation of the same
//! chain (`examples/peers/numpy_asm.py`, python from `METAFAB_BENCH_PYTHON`, default
//! `/tmp/venv-np/bin/python`). With a PDK (`METAFAB_BENCH_PDK` or the repository's `pdk/`) the
//! layout stage writes the full-lens masks first and the timed run reads its posts from
//! `metasurface.gds` (GDS read + placement included in the time); without one, the synthetic
//! library and posts from the design phase. Writes `reports/bench/backsim.json`.
//!
//! `cargo run --release --example bench_backsim`

use metafab::backsim::engine::{simulate, Buffers};
use metafab::backsim::metasurface::{post_table, DesignPosts};
use metafab::backsim::options::Polarisations;
use metafab::pdk::Polarisation;
use metafab::progress::Progress;
use rustfft::FftPlanner;
use std::path::PathBuf;
use std::time::Instant;

fn peak_rss_mb() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("VmHWM:"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|v| v.parse::<f64>().ok())
        })
        .map_or(f64::NAN, |kb| kb / 1024.0)
}

fn main() -> metafab::Result<()> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let loaded = metafab::recipe::load(root.join("layouts/fisheye140.toml"))?;
    let work = root.join("target/bench_backsim");
    let (sys, r, origin) = (&loaded.recipe.system, &loaded.recipe, loaded.origin());
    let design = metafab::design::run(sys, &r.design, &origin, &work, &Progress::hidden())?;
    // The PDK: `METAFAB_BENCH_PDK` (a folder with rules.toml and the library), else the
    // repository's, else the synthetic library with posts from the design.
    let pdk_dir = std::env::var("METAFAB_BENCH_PDK")
        .map(PathBuf::from)
        .unwrap_or_else(|_| root.join("pdk"));
    let pdk = metafab::pdk::Pdk::load(&pdk_dir, None).ok();
    let radius = 0.5 * loaded.recipe.system.metasurface.diameter_um;
    let (lib, lib_note, choice) = match &pdk {
        Some(p) => {
            // The masks: the layout stage writes metasurface.gds (38.5 M posts).
            let t = Instant::now();
            metafab::layout::run(
                sys,
                &r.layout,
                &origin,
                p,
                &metafab::layout::LayoutInputs {
                    out_dir: work.clone(),
                    design: None,
                    timestamp: None,
                },
                &Progress::hidden(),
            )?;
            println!(
                "layout (not timed in the benchmark): {:.1} s",
                t.elapsed().as_secs_f64()
            );
            (
                p.library.clone(),
                format!(
                    "PDK library {} from {}",
                    p.library.material,
                    pdk_dir.display()
                ),
                Some(p),
            )
        }
        None => {
            let _ = std::fs::remove_file(work.join("metasurface.gds"));
            (
                metafab::backsim::synthetic::synthetic_library(),
                "synthetic library (no PDK library file found), posts from the design".into(),
                None,
            )
        }
    };
    let design_file = metafab::design::DesignFile::load(work.join("design.json"))?;
    let source = DesignPosts::new(design.phase.clone(), radius, &lib);
    let t = Instant::now();
    let rep =
        metafab::backsim::stage(sys, &r.backsim, &origin, &work, choice, &Progress::hidden())?;
    let full_s = t.elapsed().as_secs_f64();
    let rss = peak_rss_mb();
    println!(
        "full set: {} cases in {full_s:.1} s, peak RSS {rss:.0} MB, grid {}",
        rep.fields.len(),
        rep.sampling.n
    );
    // One field, one polarisation, Rust.
    let mut setup = metafab::backsim::setup(sys, &r.backsim, &design_file, design.air_gap_um, &lib);
    setup.options.polarisations = Polarisations::Te;
    let sampling = setup.sampling()?;
    let (angle, wl) = (70.0, 0.532);
    let mut planner = FftPlanner::new();
    let mut buf = Buffers::new(sampling.n);
    let mut times = Vec::new();
    let mut peak = 0.0;
    let mut case = None;
    for _ in 0..3 {
        let t = Instant::now();
        let c = simulate(
            &setup,
            &sampling,
            &lib,
            &source,
            angle,
            wl,
            &mut planner,
            &mut buf,
        )?;
        times.push(t.elapsed().as_secs_f64());
        peak = c.peak;
        case = Some(c);
    }
    times.sort_by(f64::total_cmp);
    let rust_s = times[1];
    let c = case.expect("case");
    // The numpy peer on the same inputs.
    let n_sub = setup.substrate.n(wl)?;
    let layers = setup.sensor_layers(wl)?;
    let m = setup.margin_um(wl)?;
    let p = sampling.pitch_um;
    let table = post_table(&lib, wl, c.incidence_deg, Polarisation::Te);
    let cfg = serde_json::json!({
        "n": sampling.n, "pitch_um": p, "wavelength_um": wl,
        "aperture_radius_um": setup.aperture_radius_um,
        "sin_theta": angle.to_radians().sin(),
        "site_f": (c.chief_ray_hit_um / p).round() as i64,
        "image_site": (c.predicted_image_um / p).round() as i64,
        "substrate_um": setup.substrate_um, "n_substrate": n_sub,
        "a_src": setup.aperture_radius_um + p, "b_ms": setup.aperture_radius_um + m,
        "b_psf": setup.options.psf_half_width_um,
        "phase_coefficients_rad": design.phase.coefficients_rad,
        "phase_norm_radius_um": design.phase.norm_radius_um,
        "post_phases_rad": lib.posts.iter().map(|q| q.phase_rad).collect::<Vec<_>>(),
        "table": table[..lib.posts.len()].iter().map(|z| [z.re, z.im]).collect::<Vec<_>>(),
        "metasurface_radius_um": radius,
        "sensor_layers": layers.iter().map(|l| [l.thickness_um, l.index]).collect::<Vec<_>>(),
    });
    let cfg_path = work.join("numpy_cfg.json");
    metafab::io::write_json(&cfg_path, &cfg)?;
    let python = std::env::var("METAFAB_BENCH_PYTHON")
        .unwrap_or_else(|_| "/tmp/venv-np/bin/python".to_string());
    let peer = std::process::Command::new(&python)
        .arg(root.join("examples/peers/numpy_asm.py"))
        .arg(&cfg_path)
        .output();
    let numpy: Option<serde_json::Value> = peer
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| serde_json::from_slice(&o.stdout).ok());
    let (numpy_s, ratio, peak_rel) = match &numpy {
        Some(v) => {
            let ns = v["time_s"].as_f64().unwrap_or(f64::NAN);
            let np_peak = v["psf_peak"].as_f64().unwrap_or(f64::NAN);
            (Some(ns), Some(ns / rust_s), Some(np_peak / peak - 1.0))
        }
        None => (None, None, None),
    };
    println!(
        "one field (70 deg, 532 nm, TE): metafab {rust_s:.2} s, numpy {} ({}), PSF peak numpy/metafab - 1 = {}",
        numpy_s.map_or("n/a".into(), |v| format!("{v:.2} s")),
        ratio.map_or("n/a".into(), |r| format!("{r:.1}x")),
        peak_rel.map_or("n/a".into(), |r| format!("{r:.2e}"))
    );
    let out = root.join("reports/bench/backsim.json");
    metafab::io::write_json(
        &out,
        &serde_json::json!({
            "what": "metafab backsim of the reference lens: 9 fields x 5 wavelengths, TE+TM, each field's lit window only",
            "machine": "2 cores (shared with other sessions), release build",
            "post_source": rep.post_source,
            "one_field_post_source": source_describe(&source),
            "library": lib_note,
            "cases": rep.fields.len(),
            "grid_n": rep.sampling.n,
            "full_set_wall_s": full_s,
            "peak_rss_mb": rss,
            "one_field": {
                "case": "70 deg, 532 nm, TE only, aperture -> substrate -> posts -> sensor -> PSF",
                "metafab_median_of_3_s": rust_s,
                "numpy_s": numpy_s,
                "numpy_over_metafab": ratio,
                "psf_peak_numpy_over_metafab_minus_1": peak_rel,
                "python": python,
                "note": "numpy peer uses scipy.fft with workers=2; its aperture edge is a linear ramp instead of 8x8 supersampling, so the peaks differ slightly",
            },
            "limits": {"wall_s": 120, "peak_rss_mb": 4096},
        }),
    )?;
    Ok(())
}

fn source_describe(s: &DesignPosts) -> String {
    use metafab::backsim::metasurface::PostSource;
    s.describe()
}
