//! `metafab restore RECIPE --capture FILE [--method M] [--out DIR]`: the capture (a
//! `capture.png` or `capture.npy` that `metafab render` wrote, with its `render.json`) restored
//! with the recipe's PSF bank: `restored.png` (sRGB for display), `restored.npy` (the linear
//! ideal-image estimate, [rows, columns, 3], 1 = white) and `restore.json` (method, the
//! parameters chosen and why, iterations, seconds), written into DIR (default: the capture's
//! folder, `restore_<method>/`) only when the restoration succeeded.

use super::Global;
use metafab::progress::Progress;
use metafab::render::bank::Bank;
use metafab::render::model::{self, ModelOptions};
use metafab::restore::methods::{restore, Method, RestoreOptions};
use metafab::restore::noise::NoiseModel;
use metafab::restore::predict::srgb8;
use metafab::{Error, Result};
use std::fmt::Write as _;
use std::path::PathBuf;

#[derive(Debug, clap::Args)]
pub struct Args {
    /// Recipe file.
    #[arg(default_value = "layouts/fisheye140.toml")]
    recipe: PathBuf,
    /// The capture: capture.png (digital numbers) or capture.npy (linear), beside its
    /// render.json.
    #[arg(long)]
    capture: PathBuf,
    /// wiener, multi-wiener, rl, tv-rl, or learned (the network `metafab train` made; needs
    /// the `learned` feature).
    #[arg(long, default_value = "multi-wiener")]
    method: String,
    /// The learned restorer's weights (default: `DIR/learned/data/weights.bpk`, else
    /// `DIR/learned/prior/weights.bpk`); its shape is read from the `state.json` beside it.
    #[arg(long)]
    weights: Option<PathBuf>,
    /// Where the restoration goes (default: `restore_<method>/` beside the capture).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Do not estimate and subtract the stray light first.
    #[arg(long)]
    keep_stray: bool,
    /// Recipe output folder holding the bank (default `out/<recipe stem>/`).
    #[arg(long)]
    dir: Option<PathBuf>,
}

pub fn run(global: &Global, a: Args) -> Result<()> {
    let loaded = metafab::recipe::load(&a.recipe)?;
    let dir = a
        .dir
        .clone()
        .unwrap_or_else(|| super::default_out_dir(&loaded));
    let learned = a.method == "learned";
    let method = if learned {
        Method::MultiWiener
    } else {
        Method::parse(&a.method)?
    };
    let cap = metafab::restore::capture::load(&a.capture)?;
    let bank_dir = dir.join(&cap.record.bank);
    if cap.record.bank.contains(['/', '\\']) || cap.record.bank.starts_with('.') {
        return Err(Error::input(
            a.capture.with_file_name("render.json"),
            "bank",
            format!(
                "{:?} (allowed: a folder name such as backsim)",
                cap.record.bank
            ),
        ));
    }
    metafab::restore::capture::check_bank(&cap, &bank_dir)?;
    let bank = Bank::load(&bank_dir)?;
    let p = Progress::bar(0, "restore", global.quiet || global.json);
    p.set_message(method.name());
    let n = cap.record.pixels;
    let mo = ModelOptions::default();
    let m = model::build(
        &bank,
        n,
        cap.record.pixel_um,
        cap.record.scene_max_field_deg.to_radians(),
        cap.dn_per_power,
        &mo,
    )?;
    if learned {
        p.finish();
        return learned_restore(global, &a, &cap, &m, &dir);
    }
    let s = &cap.record.sensor;
    let noise = NoiseModel::new(s.full_well_e, s.read_noise_e, s.bits, s.noise);
    let ro = RestoreOptions {
        method,
        subtract_stray: !a.keep_stray,
        ..RestoreOptions::default()
    };
    let r = restore(&bank, &m, &mo.spectra, &noise, &cap.dn, &ro)?;
    p.finish();
    // Everything computed; now the files.
    let out = a.out.clone().unwrap_or_else(|| {
        a.capture
            .parent()
            .map(|d| d.join(format!("restore_{}", method.name())))
            .unwrap_or_else(|| PathBuf::from(format!("restore_{}", method.name())))
    });
    write_restored(&out, n, &r.ideal)?;
    let report = serde_json::json!({
        "capture": a.capture,
        "capture_sha256": cap.sha256,
        "scene": cap.record.scene,
        "method": method,
        "parameters": {
            "subtract_stray": ro.subtract_stray,
            "nsr_scale": ro.nsr_scale,
            "max_rank": ro.rank,
            "energy_tol": ro.energy_tol,
            "max_iterations": ro.max_iterations,
            "tv_lambda": ro.tv_lambda,
            "register_lateral_colour": ro.register,
            "rl_damping_sigma": ro.damping,
            "snyder_offset_dn": noise.snyder_offset_dn(),
            "noise_model": {"dn_per_electron": noise.k, "read_noise_e": noise.read_e, "max_dn": noise.max_dn, "noisy": noise.noisy},
        },
        "why": {
            "wiener": "noise variance: the sensor's noise model at the capture's mean level over the image circle; scene spectrum: a power law A / (f^2 + f0^2) fitted to the capture where the kernel passes half and the signal stands twice above the noise",
            "rl": "stopped by the discrepancy principle (residual / noise variance per pixel <= 1) or max_iterations; the shifted-Poisson offset is the read-out variance in counts (Snyder et al. 1993)",
            "tv_lambda": "Dey et al. 2006",
            "register_lateral_colour": "the Wieners restore the capture registered for lateral colour (restore::register: the kept wavelengths taken apart per pixel by the channels' responses, each carried back by its inverse warp)",
            "rl_damping_sigma": "White 1994: rl leaves a pixel whose residual is within this many noise sigmas nearly alone (tv-rl undamped); at 1 the full-field slanted edge still lost SSIM to noise, at 2 it did not",
        },
        "model": {
            "reference_nm": m.reference_nm,
            "nodes": [m.nodes.n_theta, m.nodes.n_phi],
            "nodes_used": m.used.len(),
            "kernel_half_pixels": m.half,
            "kept_wavelengths": m.kept,
            "dropped_wavelengths": m.dropped_nm,
        },
        "channels": r.channels,
        "seconds": r.seconds,
        "warnings": r.warnings,
        "definitions": {
            "restored.npy": "the ideal image estimate per channel [rows, columns, 3] (R, G, B): the channel's signal relative to white, 1 = white (render::model)",
            "restored.png": "restored.npy sRGB-encoded for display, clipped to [0, 1]",
        },
    });
    metafab::io::write_json(out.join("restore.json"), &report)?;
    let mut text = String::new();
    if global.json {
        text = serde_json::to_string_pretty(&report).expect("json");
        text.push('\n');
    } else {
        let _ = writeln!(text, "{}", out.join("restore.json").display());
        for c in &r.channels {
            let _ = writeln!(
                text,
                "  {}: stray removed {:.2} %, noise var {:.3} DN^2{}",
                c.channel,
                100.0 * c.stray_removed_share,
                c.noise_var_dn2,
                c.iterations
                    .map_or(String::new(), |i| format!(", {i} iterations"))
            );
        }
        for w in &r.warnings {
            let _ = writeln!(text, "  warning: {w}");
        }
        let _ = write!(text, "  {:.1} s", r.seconds);
        text.push('\n');
    }
    out!("{text}");
    Ok(())
}

/// `restored.png` (sRGB for display) and `restored.npy` (linear, `[n, n, 3]`) of an
/// estimate, into `out` (created).
fn write_restored(out: &std::path::Path, n: usize, x: &[Vec<f64>; 3]) -> Result<()> {
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let buf: Vec<u8> = (0..n * n)
        .flat_map(|i| [0, 1, 2].map(|c| srgb8(x[c][i])))
        .collect();
    let mut png = Vec::new();
    image::ImageBuffer::<image::Rgb<u8>, _>::from_raw(n as u32, n as u32, buf)
        .expect("sized")
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| Error::numerical("restore", format!("PNG encoding: {e}")))?;
    metafab::io::write_atomic(out.join("restored.png"), &png)?;
    let data: Vec<f64> = (0..n * n)
        .flat_map(|i| [x[0][i], x[1][i], x[2][i]])
        .collect();
    metafab::npy::write_npy(out.join("restored.npy"), &[n, n, 3], &data)
}

#[cfg(not(feature = "learned"))]
fn learned_restore(
    _global: &Global,
    _a: &Args,
    _cap: &metafab::restore::capture::LoadedCapture,
    _m: &model::Model,
    _dir: &std::path::Path,
) -> Result<()> {
    Err(Error::input(
        "--method",
        "learned",
        "this metafab was built without the learned restorer (allowed: wiener, multi-wiener, rl, tv-rl; or a build with `cargo build --release --features learned`)",
    ))
}

/// `--method learned`: the capture flat-fielded as every restorer takes it, through the
/// network; the same files as the classical methods.
#[cfg(feature = "learned")]
fn learned_restore(
    global: &Global,
    a: &Args,
    cap: &metafab::restore::capture::LoadedCapture,
    m: &model::Model,
    dir: &std::path::Path,
) -> Result<()> {
    use metafab::learned::precondition::{lit, Precondition};
    use metafab::learned::{infer, net::NetConfig, train};
    let t0 = std::time::Instant::now();
    let weights = a.weights.clone().unwrap_or_else(|| {
        let d = dir.join("learned/data/weights.bpk");
        if d.is_file() {
            d
        } else {
            dir.join("learned/prior/weights.bpk")
        }
    });
    // The network's shape from the state.json `metafab train` wrote beside the weights; weights
    // without one are taken at the default shape (load_net refuses them if they are not).
    let state = weights.with_file_name("state.json");
    let bad = |e: serde_json::Error| {
        Error::input(
            &state,
            format!("line {}", e.line()),
            format!("{e} (allowed: the state.json metafab train wrote beside the weights)"),
        )
    };
    let (cfg, wiener): (NetConfig, bool) = match std::fs::read_to_string(&state) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => (NetConfig::default(), false),
        Err(e) => return Err(Error::io(&state, e)),
        Ok(t) => {
            let o = serde_json::from_str::<train::State>(&t)
                .map_err(bad)?
                .options;
            (o.net, o.precondition)
        }
    };
    // The run's Wiener preconditioner, kept beside its weights.
    let pre = if wiener {
        Some(Precondition::load(
            weights.parent().unwrap_or(std::path::Path::new(".")),
        )?)
    } else {
        None
    };
    let dev = train::device();
    let net = train::load_net(&weights, &cfg, &dev)?;
    let n = cap.record.pixels;
    let flat = metafab::restore::methods::flat_fielded(m, &cap.dn);
    let mut planes = flat.map(|c| c.into_iter().map(|v| v as f32).collect::<Vec<f32>>());
    if let Some(p) = &pre {
        planes = p.apply(&planes, n, n, &lit(&m.flat))?;
    }
    let y = infer::restore_image(&net, &planes, n, &dev);
    let seconds = t0.elapsed().as_secs_f64();
    let out = a.out.clone().unwrap_or_else(|| {
        a.capture
            .parent()
            .map(|d| d.join("restore_learned"))
            .unwrap_or_else(|| PathBuf::from("restore_learned"))
    });
    let y = y.map(|c| c.into_iter().map(f64::from).collect::<Vec<f64>>());
    write_restored(&out, n, &y)?;
    let report = serde_json::json!({
        "capture": a.capture,
        "capture_sha256": cap.sha256,
        "scene": cap.record.scene,
        "method": "learned",
        "parameters": {"weights": weights, "weights_sha256": metafab::io::sha256_file(&weights), "net": cfg, "wiener_preconditioner": wiener},
        "why": {"learned": "the network metafab train made from this bank's rendered frames (stage prior) or measured pairs (stage data); input the capture flat-fielded by the model's white field, through the run's Wiener preconditioner (precondition.json beside the weights) when it was trained with one"},
        "seconds": seconds,
        "definitions": {
            "restored.npy": "the ideal image estimate per channel [rows, columns, 3] (R, G, B): the channel's signal relative to white, 1 = white (render::model)",
            "restored.png": "restored.npy sRGB-encoded for display, clipped to [0, 1]",
        },
    });
    metafab::io::write_json(out.join("restore.json"), &report)?;
    let text = if global.json {
        format!("{}\n", serde_json::to_string_pretty(&report).expect("json"))
    } else {
        format!(
            "{}\n  learned ({}), {seconds:.1} s\n",
            out.join("restore.json").display(),
            weights.display()
        )
    };
    out!("{text}");
    Ok(())
}
