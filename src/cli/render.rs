//! `metafab render RECIPE --scene FILE|builtin:NAME`: the capture of a scene through the
//! masks' PSF bank (`DIR/backsim/`), written to `DIR/render/<scene>/` (capture.png,
//! capture.npy, render.json); `--compare-exact` also renders by exact superposition and
//! records the method's relative L2 error. A flat scene (`--size-mm S --distance-mm D`) too
//! close for an object at infinity to stand in for it (`render::distance`) is rendered through
//! the bank simulated at D (`DIR/backsim_d<D>mm/`), which is back-simulated first, in
//! process, when it is missing.

use super::Global;
use metafab::progress::Progress;
use metafab::render::{self, bank::Bank, scene::Extent, scene::Scene, Method, RenderOptions};
use metafab::{Error, Result};
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recipe file.
    #[arg(default_value = "layouts/fisheye140.toml")]
    recipe: PathBuf,
    /// A PNG or JPEG, builtin:NAME (bars, star, edge or slanted-edge, colour-bars, usaf) or
    /// photo:NAME (astronaut).
    #[arg(long)]
    scene: String,
    /// Side of a builtin scene (pixels).
    #[arg(long, default_value_t = 512)]
    scene_pixels: usize,
    /// Full width of the scene in field angle (deg; equidistant mapping). Default: the whole
    /// field of view fits the scene's corners.
    #[arg(long, conflicts_with_all = ["size_mm"])]
    extent_deg: Option<f64>,
    /// Width of a flat scene (mm), with --distance-mm.
    #[arg(long, requires = "distance_mm")]
    size_mm: Option<f64>,
    /// Distance of a flat scene from the lens (mm).
    #[arg(long, requires = "size_mm")]
    distance_mm: Option<f64>,
    /// exact, blended, sectors, low-rank or ring.
    #[arg(long, default_value = "low-rank")]
    method: String,
    /// Eigen-PSFs kept (low-rank).
    #[arg(long, default_value_t = 20)]
    rank: usize,
    /// Requested relative L2 error against exact superposition: the method's setting is
    /// climbed until the error, estimated at sampled pixels, is within it.
    #[arg(long)]
    tolerance: Option<f64>,
    /// Pixels at which exact superposition is gathered to estimate the error (0: none;
    /// --tolerance uses at least 400).
    #[arg(long, default_value_t = 0)]
    estimate: usize,
    /// Polar samples per render cell (ring).
    #[arg(long, default_value_t = 1.0)]
    ring_q: f64,
    /// Sector rings and azimuth steps (blended and sectors).
    #[arg(long, value_delimiter = ',', default_values_t = [7usize, 12])]
    sectors: Vec<usize>,
    /// Render cells per pixel and axis.
    #[arg(long, default_value_t = 1)]
    oversample: usize,
    /// Output bits (8 or 16).
    #[arg(long, default_value_t = 8)]
    bits: u32,
    /// An RGGB Bayer colour filter array, demosaiced by bilinear or malvar (Malvar-He-Cutler
    /// 2004). Default: three full channels per pixel.
    #[arg(long)]
    bayer: Option<String>,
    /// Noise seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// No shot or read noise.
    #[arg(long)]
    no_noise: bool,
    /// Leave out the light outside the PSF windows.
    #[arg(long)]
    no_stray: bool,
    /// Also render by exact superposition and record the relative L2 error.
    #[arg(long)]
    compare_exact: bool,
    /// Output folder (default `out/<recipe stem>/`); reads `DIR/backsim/`, or
    /// `DIR/backsim_d<D>mm/` for a flat scene too close for infinity.
    #[arg(long)]
    out: Option<PathBuf>,
    /// The PDK of the back-simulation the render runs when a close flat scene's bank is
    /// missing.
    #[command(flatten)]
    pdk: super::PdkArgs,
    /// Development only: that back-simulation with the synthetic 7-level library.
    #[arg(long)]
    synthetic_library: bool,
}

pub fn run(global: &Global, a: Args) -> Result<()> {
    let mut loaded = metafab::recipe::load(&a.recipe)?;
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| super::default_out_dir(&loaded));
    if !(a.bits == 8 || a.bits == 16) {
        return Err(Error::input(
            "--bits",
            a.bits.to_string(),
            "allowed: 8 or 16",
        ));
    }
    if a.sectors.len() != 2 || a.sectors.iter().any(|&s| !(1..=720).contains(&s)) {
        return Err(Error::input(
            "--sectors",
            format!("{:?}", a.sectors),
            "allowed: two counts from 1 to 720 (rings, azimuth steps)",
        ));
    }
    let method = Method::parse(&a.method)?;
    if !(1..=2000).contains(&a.rank) {
        return Err(Error::input(
            "--rank",
            a.rank.to_string(),
            "allowed: 1 to 2000 eigen-PSFs",
        ));
    }
    if !(a.ring_q.is_finite() && (0.25..=8.0).contains(&a.ring_q)) {
        return Err(Error::input(
            "--ring-q",
            a.ring_q.to_string(),
            "allowed: 0.25 to 8 polar samples per render cell",
        ));
    }
    let bayer = a
        .bayer
        .as_deref()
        .map(render::bayer::Demosaic::parse)
        .transpose()?;
    let half_fov = loaded.recipe.system.optics.half_fov_deg;
    let extent = match (a.extent_deg, a.size_mm, a.distance_mm) {
        (Some(e), _, _) => {
            if !(e.is_finite() && e > 0.0) {
                return Err(Error::input(
                    "--extent-deg",
                    e.to_string(),
                    "allowed: a positive angle",
                ));
            }
            Extent::Angular { full_width_deg: e }
        }
        (None, Some(s), Some(d)) => {
            if !(s.is_finite() && s > 0.0) {
                return Err(Error::input(
                    "--size-mm",
                    s.to_string(),
                    "allowed: a positive width",
                ));
            }
            // Inside the lens (or behind it) no flat object can stand.
            let t = loaded.recipe.system.substrate.thickness_um * 1e-3;
            if !(d.is_finite() && d > 0.0) {
                return Err(Error::input(
                    "--distance-mm",
                    d.to_string(),
                    format!("allowed: a distance in front of the lens (> 0 mm; the lens itself is {t:.3} mm thick)"),
                ));
            }
            Extent::Planar {
                width_mm: s,
                distance_mm: d,
            }
        }
        _ => Extent::Angular {
            full_width_deg: 0.0,
        },
    };
    let mut scene = if let Some(name) = a.scene.strip_prefix("builtin:") {
        Scene::builtin(name, a.scene_pixels, extent)?
    } else if let Some(name) = a.scene.strip_prefix("photo:") {
        Scene::photo(name, extent)?
    } else {
        Scene::load(std::path::Path::new(&a.scene), extent)?
    };
    if let Extent::Angular { full_width_deg } = scene.extent {
        if full_width_deg == 0.0 {
            // The whole field of view to the scene's corners.
            let diag = ((scene.width.pow(2) + scene.height.pow(2)) as f64).sqrt();
            scene.extent = Extent::Angular {
                full_width_deg: 2.0 * half_fov * scene.width as f64 / diag,
            };
        }
    }
    // The scene within the lens's field of view, before the bank is read.
    let reach = scene.theta_max().to_degrees();
    if reach.is_nan() || reach > half_fov + 1e-6 {
        let (flag, value) = match (a.extent_deg, a.size_mm) {
            (Some(e), _) => ("--extent-deg", e.to_string()),
            (None, Some(s)) => ("--size-mm", s.to_string()),
            _ => ("--scene", a.scene.clone()),
        };
        return Err(Error::input(
            flag,
            value,
            format!("the scene reaches {reach:.3} deg at its corners, beyond the lens's half field of view {half_fov} deg (allowed: a scene whose corners lie within {half_fov} deg of the axis)"),
        ));
    }
    // The bank: at infinity, unless the scene is flat and too close for infinity to stand in
    // for it at the shortest wavelength the bank (the recipe's back-simulation) holds.
    let aperture_radius_um = 0.5 * loaded.recipe.system.aperture.diameter_um;
    let wl_min = loaded
        .recipe
        .backsim
        .wavelengths_um
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let wanted_mm = match scene.extent {
        Extent::Planar { distance_mm, .. }
            if render::distance::on_axis_ratio(aperture_radius_um, wl_min, distance_mm)
                < render::distance::NEGLIGIBLE_RATIO =>
        {
            let um = metafab::backsim::options::object_distance_um("--distance-mm", distance_mm)?;
            loaded.recipe.backsim.object_distance_um = Some(um);
            Some(metafab::backsim::options::canonical_mm(um))
        }
        _ => None,
    };
    let bank_dir = out.join(metafab::backsim::options::folder_name(
        &loaded.recipe.backsim,
    ));
    // A folder that does not exist holds no bank: the read names the missing file.
    let _lock = out
        .is_dir()
        .then(|| metafab::io::DirLock::acquire(&out))
        .transpose()?;
    if wanted_mm.is_some() && !bank_dir.join("mtf.json").is_file() {
        if !global.quiet {
            eprintln!(
                "render: no bank at {} mm ({} is missing): back-simulating it first",
                wanted_mm.unwrap_or(0.0),
                bank_dir.display()
            );
        }
        super::backsim::run_in(global, &loaded, &out, &a.pdk, a.synthetic_library)?;
    }
    if !bank_dir.join("mtf.json").is_file() {
        return Err(Error::input(
            bank_dir.join("mtf.json"),
            "file",
            "not found (allowed: the PSF bank `metafab backsim RECIPE --out DIR` writes; run it first)",
        ));
    }
    let bank = Bank::load(&bank_dir)?;
    render::distance::check_bank(&bank, wanted_mm)?;
    let opts = RenderOptions {
        method,
        pixel_um: loaded.recipe.system.sensor.pixel_pitch_um,
        oversample: a.oversample,
        n_theta: a.sectors[0],
        n_phi: a.sectors[1],
        rank: a.rank,
        ring_q: a.ring_q,
        estimate_samples: a.estimate,
        stray: !a.no_stray,
        sensor: render::sensor::SensorOptions {
            bits: a.bits,
            noise: !a.no_noise,
            seed: a.seed,
            bayer,
            ..Default::default()
        },
        ..RenderOptions::default()
    };
    let progress = Progress::bar(0, "render", global.quiet);
    let mut cap = match a.tolerance {
        Some(t) => render::tolerance::render_within(&bank, &scene, &opts, t, &progress)?,
        None => render::render(&bank, &scene, &opts, &progress)?,
    };
    if let Extent::Planar { distance_mm, .. } = scene.extent {
        let c = render::distance::criterion(
            aperture_radius_um,
            wl_min,
            distance_mm,
            render::distance::focal_um(&bank),
        )?;
        if c.infinity_ok {
            cap.report.warnings.push(c.describe());
        }
    }
    if a.compare_exact && opts.method != Method::Exact {
        let ex = render::render(
            &bank,
            &scene,
            &RenderOptions {
                method: Method::Exact,
                ..opts.clone()
            },
            &progress,
        )?;
        cap.report.estimated_error = Some(render::relative_l2(&cap.linear, &ex.linear));
        cap.report.estimated_error_se = None;
        cap.report.estimate_samples = 0;
    }
    progress.finish();
    let stem: String = scene
        .name
        .trim_start_matches("builtin:")
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let dir = out.join("render").join(stem);
    let files = render::write(&cap, a.bits, &dir)?;
    if global.json {
        outln!(
            "{}",
            serde_json::to_string_pretty(&cap.report).expect("json")
        );
    } else {
        let r = &cap.report;
        outln!(
            "{}: {} x {} pixels at {} um, {:?}, fields to {:.1} deg, {} wavelengths, {} nodes, {:.1} s{}",
            dir.display(),
            r.pixels,
            r.pixels,
            r.pixel_um,
            r.method,
            r.scene_max_field_deg,
            r.wavelengths_used.len(),
            r.rank_or_sectors,
            r.seconds,
            r.estimated_error.map_or(String::new(), |e| format!(", relative L2 error vs exact {e:.4}"))
        );
        for w in &r.warnings {
            eprintln!("warning: {w}");
        }
        outln!(
            "  {}",
            files
                .iter()
                .map(|f| f.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    Ok(())
}
