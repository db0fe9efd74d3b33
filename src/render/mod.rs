//! `metafab render`: the seed's Eq. 1, the image the masks give of a scene. The sources of the
//! scene sit on a render grid where their chief rays land ([`ideal`]), each spread by its
//! field's PSF from the back-simulation of the masks as written ([`bank`]), interpolated in
//! registered coordinates between the simulated fields and turned to its azimuth ([`field`],
//! [`kernel`]); the light beyond the PSF window is added where the stray map puts it
//! ([`stray`]); wavelengths are weighted into R, G, B ([`colour`]) and the sensor bins,
//! exposes and digitises ([`sensor`]).
//!
//! Methods ([`Method`]): `exact` superposition (each source its own kernel; the reference),
//! `low-rank` eigen-PSFs (Lauer 2002, Flicker and Denis 2005; the default, chosen from
//! `reports/render/speed_accuracy.png`), `blended` sectors (Nagy and O'Leary 1998), `sectors`
//! (the seed's Eq. 1 as written, hard sector masks) and `ring` convolution (Kohli et al.
//! 2025). The error of any of them is estimated by exact superposition gathered at sampled
//! pixels ([`estimate`]); [`tolerance`] chooses a method's setting for a requested error.
//!
//! Units: lengths um, angles rad inside (deg in files), power in the PSF's units (|u|^2 um^2
//! of a unit-amplitude wave, i.e. per unit aperture-plane irradiance) times the scene's
//! radiance (linear, display units) times sr.

pub mod bank;
pub mod bayer;
pub mod colour;
pub mod distance;
pub mod estimate;
pub mod exact;
pub mod fftsum;
pub mod field;
pub mod ideal;
pub mod kernel;
pub mod lowrank;
pub mod model;
pub mod ring;
pub mod scene;
pub mod sectors;
pub mod sensor;
pub mod stage;
pub mod stray;
pub mod targets;
pub mod tolerance;

use crate::error::{Error, Result};
use crate::progress::Progress;
use bank::Bank;
use field::HeightCurve;
use kernel::KernelGrid;
use scene::Scene;
use serde::Serialize;
use std::time::Instant;

/// How the space-variant blur is computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    Exact,
    Blended,
    Sectors,
    LowRank,
    Ring,
}

impl Method {
    pub fn parse(s: &str) -> Result<Method> {
        match s {
            "exact" => Ok(Method::Exact),
            "blended" => Ok(Method::Blended),
            "sectors" => Ok(Method::Sectors),
            "low-rank" | "lowrank" => Ok(Method::LowRank),
            "ring" => Ok(Method::Ring),
            _ => Err(Error::input(
                "--method",
                s,
                "allowed: exact (superposition, the reference), blended (Nagy-O'Leary sectors), sectors (the seed's Eq. 1, hard masks), low-rank (eigen-PSFs), ring (polar ring convolution)",
            )),
        }
    }
}

/// Options of a render.
#[derive(Debug, Clone, PartialEq)]
pub struct RenderOptions {
    pub method: Method,
    /// Sensor pixel pitch (um).
    pub pixel_um: f64,
    /// Render cells per pixel and axis.
    pub oversample: usize,
    /// Sector rings from the axis to the scene's largest field, and azimuth steps.
    pub n_theta: usize,
    pub n_phi: usize,
    /// Low-rank: components kept, and the node grid (rings, azimuths) the basis is fitted to.
    pub rank: usize,
    pub basis_nodes: [usize; 2],
    /// Ring convolution: polar samples per render cell.
    pub ring_q: f64,
    /// Add the light outside the PSF windows.
    pub stray: bool,
    pub spectra: colour::Spectra,
    pub sensor: sensor::SensorOptions,
    /// Pixels at which exact superposition is gathered to estimate the method's error (0:
    /// none), and the seed that picks them.
    pub estimate_samples: usize,
    pub estimate_seed: u64,
    /// Leave out wavelengths whose share of every channel is below this (their share is
    /// counted in the budget as `dropped`); 0 keeps every wavelength the channels see.
    pub drop_share: f64,
    /// Cut the kernels' support where at most this fraction of every PSF window's power lies
    /// beyond (counted in the budget as `support_cut`); 0 keeps the whole window.
    pub support_cut: f64,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            // From reports/render/speed_accuracy.png (full field, 532 nm): 20 eigen-PSFs on a
            // 14 x 24 node basis, 0.07 % relative L2 against exact superposition, about 40x
            // faster; blended 7 x 12 (the sector default) 0.3 %.
            method: Method::LowRank,
            pixel_um: 2.0,
            oversample: 1,
            n_theta: 7,
            n_phi: 12,
            rank: 20,
            basis_nodes: [14, 24],
            ring_q: 1.0,
            stray: true,
            spectra: colour::Spectra::default(),
            sensor: sensor::SensorOptions::default(),
            estimate_samples: 0,
            estimate_seed: 7,
            drop_share: 0.0,
            support_cut: 0.0,
        }
    }
}

/// Where the light went, summed over wavelengths with the channels' weights left out (power
/// for the scene's radiance, per wavelength: index as `wavelengths_nm`).
#[derive(Debug, Clone, Serialize)]
pub struct PowerBudget {
    pub wavelengths_nm: Vec<f64>,
    /// Through the front aperture.
    pub aperture: Vec<f64>,
    /// Reaching the pixel plane where the back-simulation places it: the PSF windows plus the
    /// stray maps (light the sensor step kept but could not place inside the window, about
    /// 0.03 of the aperture's on axis at 532 nm, is in neither; backsim's budget says so).
    pub reaching_pixel_plane: Vec<f64>,
    /// In the PSF windows (kernels before any cut).
    pub psf_windows: Vec<f64>,
    /// At most this much of the windows' power lies beyond the kernels' support when it is
    /// cut (`support_cut` option; zeros otherwise).
    pub support_cut: Vec<f64>,
    /// Stray light laid on the grid, and what of it fell off the grid.
    pub stray_on_grid: Vec<f64>,
    pub stray_off_grid: Vec<f64>,
    /// The rendered image's total.
    pub rendered: Vec<f64>,
    /// Wavelengths left out (`drop_share`) and their largest share of a channel's signal.
    pub dropped_nm: Vec<f64>,
    pub dropped_share: Vec<f64>,
    /// rendered / (psf_windows + stray_on_grid) - 1: what the method and the grid's edge lost
    /// or added.
    pub closure: Vec<f64>,
}

/// `render.json`.
#[derive(Debug, Clone, Serialize)]
pub struct RenderReport {
    pub scene: String,
    pub method: Method,
    /// The object distance the bank's PSFs were simulated for (mm); null for infinity.
    pub object_distance_mm: Option<f64>,
    /// The bank's folder name (`backsim`, `backsim_d20mm`, ...).
    pub bank: String,
    pub field_angles_used: Vec<f64>,
    pub wavelengths_used: Vec<f64>,
    /// Sector nodes used (blended, sectors: nodes a source falls under), the rank (low-rank),
    /// the azimuth samples per ring (ring); 0 for exact.
    pub rank_or_sectors: usize,
    pub sectors: Option<[usize; 2]>,
    /// The method's parameters as used.
    pub method_settings: serde_json::Value,
    pub scene_max_field_deg: f64,
    pub pixels: usize,
    pub pixel_um: f64,
    pub oversample: usize,
    pub kernel_half_cells: usize,
    pub kernel_subsamples: usize,
    pub seconds: f64,
    /// Relative L2 error against exact superposition: from exact superposition gathered at
    /// `estimate_samples` random pixels ([`estimate`]), or over the whole capture
    /// (`--compare-exact`); null when not measured.
    pub estimated_error: Option<f64>,
    /// Its standard error (sampled estimate) and the pixels sampled (0: from a full exact
    /// render, or none).
    pub estimated_error_se: Option<f64>,
    pub estimate_samples: usize,
    /// Wall time of the estimate's exact gather (s; included in `seconds`).
    pub estimate_seconds: f64,
    pub power_budget: PowerBudget,
    pub electrons_per_unit_power: f64,
    /// The sensor as simulated: full well and read noise (electrons), output bits, whether
    /// shot and read noise were drawn, the exposure and the noise seed (the restorers' noise
    /// model reads these).
    pub sensor: serde_json::Value,
    /// sha256 of the bank's `mtf.json`: which masks' back-simulation made this capture.
    pub bank_mtf_sha256: String,
    /// The colour filter array's demosaic (an RGGB Bayer mosaic, R at (0, 0)); null: three
    /// full channels per pixel.
    pub demosaic: Option<bayer::Demosaic>,
    pub warnings: Vec<String>,
    /// The requested relative L2 error (`--tolerance`) and the settings tried for it, each
    /// with its estimate; `seconds` then counts them all.
    pub tolerance: Option<f64>,
    pub attempts: Vec<serde_json::Value>,
    pub definitions: serde_json::Value,
}

/// A capture: three channels of `pixels x pixels`, linear irradiance (power per um^2) and
/// the sensor's digital numbers.
#[derive(Debug, Clone)]
pub struct Capture {
    pub pixels: usize,
    pub linear: [Vec<f64>; 3],
    pub dn: [Vec<u16>; 3],
    pub report: RenderReport,
}

/// The render grid for `scene` through `bank` at `opts`: cells over the image circle the scene
/// lights, plus a kernel's reach.
fn plan(
    bank: &Bank,
    scene: &Scene,
    opts: &RenderOptions,
) -> Result<(ideal::Grid, KernelGrid, f64)> {
    if !(opts.pixel_um.is_finite() && opts.pixel_um > 0.0 && (1..=8).contains(&opts.oversample)) {
        return Err(Error::input(
            "render options",
            "pixel_um/oversample",
            "allowed: a positive pixel pitch and 1 to 8 cells per pixel",
        ));
    }
    let theta_max_bank = bank.fields_deg.last().copied().unwrap_or(0.0);
    let ts = scene.theta_max().to_degrees();
    if !(ts.is_finite()) || ts > theta_max_bank + 1e-6 {
        return Err(Error::input(
            "--scene",
            scene.name.clone(),
            format!(
                "reaches {ts:.1} deg at its corners, beyond the bank's last field {theta_max_bank} deg (allowed: a scene within the field of view; give a smaller extent)"
            ),
        ));
    }
    let cell = opts.pixel_um / opts.oversample as f64;
    let hw = bank
        .psfs
        .iter()
        .flatten()
        .map(|p| (p.m / 2) as f64 * p.pitch_um)
        .fold(0.0, f64::max);
    let mut kg = KernelGrid::covering(cell, hw);
    if opts.support_cut > 0.0 {
        // The PSF support cut where at most `support_cut` of each window's power lies beyond:
        // the kernels' square holds the disc of that radius.
        let r = bank
            .psfs
            .iter()
            .flatten()
            .map(|p| p.radius_containing(opts.support_cut))
            .fold(0.0, f64::max);
        kg.half = kg.half.min((r / cell).ceil() as usize + 1);
    }
    let mut r_max = 0.0f64;
    for row in &bank.psfs {
        let c = HeightCurve::of_bank_row(row, &bank.dir)?;
        r_max = r_max.max(c.eval(ts.to_radians()).0);
    }
    let half_px = ((r_max + kg.half as f64 * cell) / opts.pixel_um).ceil() as usize + 1;
    let n = 2 * half_px * opts.oversample;
    Ok((ideal::Grid { n, cell_um: cell }, kg, ts))
}

/// Render `scene` through `bank`.
pub fn render(
    bank: &Bank,
    scene: &Scene,
    opts: &RenderOptions,
    progress: &Progress,
) -> Result<Capture> {
    let t0 = Instant::now();
    let (grid, kg, ts) = plan(bank, scene, opts)?;
    let quad = opts.spectra.quadrature(&bank.wavelengths_nm);
    let n = grid.n;
    let mut channels = [vec![0.0; n * n], vec![0.0; n * n], vec![0.0; n * n]];
    let mut budget = PowerBudget {
        wavelengths_nm: Vec::new(),
        aperture: Vec::new(),
        reaching_pixel_plane: Vec::new(),
        psf_windows: Vec::new(),
        support_cut: Vec::new(),
        stray_on_grid: Vec::new(),
        stray_off_grid: Vec::new(),
        rendered: Vec::new(),
        dropped_nm: Vec::new(),
        dropped_share: Vec::new(),
        closure: Vec::new(),
    };
    // Each wavelength's share of each channel's white signal (resp x display sum).
    let share: Vec<f64> = (0..quad.wavelengths_nm.len())
        .map(|i| {
            (0..3)
                .map(|k| quad.resp[i][k] * quad.mix[i].iter().sum::<f64>())
                .fold(0.0, f64::max)
        })
        .collect();
    // The pixels where the error is estimated, and the method's and the reference's values
    // there per channel.
    let m_px = n / opts.oversample;
    let samples = if opts.estimate_samples > 0 {
        estimate::pick(
            m_px,
            opts.oversample,
            grid.cell_um,
            0.5 * n as f64 * grid.cell_um,
            opts.estimate_samples,
            opts.estimate_seed,
        )
    } else {
        Vec::new()
    };
    let mut est_m = vec![[0.0f64; 3]; samples.len()];
    let mut est_seconds = 0.0;
    let mut est_x = vec![[0.0f64; 3]; samples.len()];
    let pixel_sum = |img: &[f64], p: usize| -> f64 {
        let o = opts.oversample;
        let (px, py) = (p % m_px, p / m_px);
        (py * o..(py + 1) * o)
            .flat_map(|y| (px * o..(px + 1) * o).map(move |x| (x, y)))
            .map(|(x, y)| img[y * n + x])
            .sum()
    };
    let nodes = sectors::Nodes {
        n_theta: opts.n_theta.max(1),
        n_phi: opts.n_phi.max(1),
        theta_max: ts.to_radians(),
    };
    let mut used_nodes = 0;
    let mut truncation = 0.0f64;
    let mut wl_used = Vec::new();
    progress.set_len(0);
    for (qi, &wl) in quad.wavelengths_nm.iter().enumerate() {
        let resp = quad.resp[qi];
        if resp.iter().all(|&r| r < 1e-6) {
            continue;
        }
        if share[qi] < opts.drop_share {
            budget.dropped_nm.push(wl);
            budget.dropped_share.push(share[qi]);
            continue;
        }
        wl_used.push(wl);
        let wi = bank
            .wavelength(wl)
            .expect("quadrature on the bank's wavelengths");
        let row = &bank.psfs[wi];
        let curve = HeightCurve::new(row).expect("checked in plan");
        let mix = quad.mix[qi];
        let src: Vec<Option<(f64, f64, f64)>> = ideal::sources(scene, &grid, &curve)
            .into_iter()
            .map(|s| {
                s.map(|s| {
                    let l: f64 = (0..3).map(|c| mix[c] * s.rgb[c]).sum();
                    (s.theta, s.phi, s.weight * l)
                })
                .filter(|s| s.2 > 0.0)
            })
            .collect();
        progress.set_message(&format!("{wl:.0} nm"));
        let mut img = match opts.method {
            Method::Exact => {
                progress.inc_len(n as u64);
                exact::render(row, &grid, &kg, &src, progress)
            }
            Method::Blended | Method::Sectors => {
                let w = if opts.method == Method::Blended {
                    sectors::Weights::Blended
                } else {
                    sectors::Weights::Hard
                };
                let (img, used) = sectors::render(row, &grid, &kg, &src, &nodes, w, progress);
                used_nodes = used_nodes.max(used);
                img
            }
            Method::LowRank => {
                let basis = sectors::Nodes {
                    n_theta: opts.basis_nodes[0].max(1),
                    n_phi: opts.basis_nodes[1].max(1),
                    theta_max: ts.to_radians(),
                };
                let (img, tr) = lowrank::render(row, &grid, &kg, &src, &basis, opts.rank, progress);
                used_nodes = used_nodes.max(tr.rank);
                truncation = truncation.max(tr.energy_left);
                img
            }
            Method::Ring => {
                let (img, polar) =
                    ring::render(row, &grid, &kg, &src, &curve, opts.ring_q, progress);
                used_nodes = used_nodes.max(polar.n_phi);
                img
            }
        };
        // The budget of this wavelength.
        // Per simulated field: [aperture, reaching the pixel plane, PSF window, beyond the
        // kernel's inscribed disc (an upper bound on what the support cut drops)] power.
        let r_kernel = (kg.half as f64 + 0.5) * kg.cell_um;
        let totals: Vec<[f64; 4]> = row
            .iter()
            .map(|p| {
                [
                    p.aperture_power,
                    p.power() + p.stray.power.iter().sum::<f64>(),
                    p.power(),
                    if opts.support_cut > 0.0 {
                        p.power_outside(r_kernel)
                    } else {
                        0.0
                    },
                ]
            })
            .collect();
        let (mut ap, mut reach, mut win, mut cut) = (0.0, 0.0, 0.0, 0.0);
        for &(theta, _, e) in src.iter().flatten() {
            let f = field::FieldPsf::new(row, theta.to_degrees()).expect("within the bank");
            let (ka, kb) = (f.index_a(row), f.index_b(row));
            let lerp = |q: usize| (1.0 - f.t) * totals[ka][q] + f.t * totals[kb][q];
            ap += e * lerp(0);
            reach += e * lerp(1);
            win += e * lerp(2);
            cut += e * lerp(3);
        }
        let before: Vec<f64> = samples.iter().map(|&p| pixel_sum(&img, p)).collect();
        let (on, off) = if opts.stray {
            stray::add(row, &grid, &src, &mut img)
        } else {
            (0.0, 0.0)
        };
        let total: f64 = img.iter().sum();
        budget.wavelengths_nm.push(wl);
        budget.aperture.push(ap);
        budget.reaching_pixel_plane.push(reach);
        budget.psf_windows.push(win);
        budget.support_cut.push(cut);
        budget.stray_on_grid.push(on);
        budget.stray_off_grid.push(off);
        budget.rendered.push(total);
        budget.closure.push(if win + on > 0.0 {
            total / (win + on) - 1.0
        } else {
            0.0
        });
        if !samples.is_empty() {
            let te = Instant::now();
            let x = estimate::exact_at(row, &grid, &kg, &src, opts.oversample, &samples);
            for (i, &p) in samples.iter().enumerate() {
                let after = pixel_sum(&img, p);
                for k in 0..3 {
                    est_m[i][k] += resp[k] * after;
                    est_x[i][k] += resp[k] * (x[i] + after - before[i]);
                }
            }
            est_seconds += te.elapsed().as_secs_f64();
        }
        for k in 0..3 {
            if resp[k] > 0.0 {
                for (o, v) in channels[k].iter_mut().zip(&img) {
                    *o += resp[k] * v;
                }
            }
        }
    }
    if channels.iter().all(|c| c.iter().all(|&v| v == 0.0)) {
        // No cell lit: a black scene, or one whose image falls between the cells' centres
        // (a capture of nothing, which no exposure can scale and no restorer can read).
        let across = HeightCurve::new(&bank.psfs[0]).map_or(0.0, |c| {
            std::f64::consts::SQRT_2 * c.eval(ts.to_radians()).0
        });
        return Err(Error::input(
            "--scene",
            scene.name.clone(),
            format!(
                "lights no pixel: its image is {across:.2} um across on the sensor against render cells of {:.2} um, or the scene is black (allowed: a scene with light whose image covers cells: a larger --size-mm or --extent-deg, or a nearer --distance-mm)",
                grid.cell_um
            ),
        ));
    }
    let m = n / opts.oversample;
    let (num, den): (Vec<f64>, Vec<f64>) = est_m
        .iter()
        .zip(&est_x)
        .map(|(a, b)| {
            (
                (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f64>(),
                (0..3).map(|k| b[k] * b[k]).sum::<f64>(),
            )
        })
        .unzip();
    let est = estimate::ratio(&num, &den);
    let area = opts.pixel_um * opts.pixel_um;
    let binned = channels.map(|c| sensor::bin(&c, n, opts.oversample));
    let (dn, gain) = sensor::capture(&binned, m, &opts.sensor);
    let linear = binned.map(|c| c.into_iter().map(|v| v / area).collect());
    // The simulated fields the scene's sources interpolate between: every one up to the
    // scene's largest field, and the next above it unless that field is simulated itself.
    let used = bank.fields_deg.partition_point(|&a| a < ts - 1e-6) + 1;
    let report = RenderReport {
        scene: scene.name.clone(),
        method: opts.method,
        object_distance_mm: bank.object_distance_mm,
        bank: bank
            .dir
            .file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned()),
        field_angles_used: bank.fields_deg[..used.min(bank.fields_deg.len())].to_vec(),
        wavelengths_used: wl_used,
        rank_or_sectors: used_nodes,
        sectors: matches!(opts.method, Method::Blended | Method::Sectors)
            .then_some([nodes.n_theta, nodes.n_phi]),
        method_settings: match opts.method {
            Method::Exact => serde_json::json!({}),
            Method::Blended | Method::Sectors => {
                serde_json::json!({"rings": nodes.n_theta, "azimuths": nodes.n_phi, "nodes_used": used_nodes})
            }
            Method::LowRank => serde_json::json!({
                "rank": used_nodes,
                "basis_nodes": opts.basis_nodes,
                "kernel_energy_left": truncation,
            }),
            Method::Ring => serde_json::json!({
                "polar_samples_per_cell": opts.ring_q,
                "azimuth_samples": used_nodes,
            }),
        },
        scene_max_field_deg: ts,
        pixels: m,
        pixel_um: opts.pixel_um,
        oversample: opts.oversample,
        kernel_half_cells: kg.half,
        kernel_subsamples: kg.sub,
        seconds: t0.elapsed().as_secs_f64(),
        estimated_error: (!samples.is_empty()).then_some(est.0),
        estimated_error_se: (!samples.is_empty()).then_some(est.1),
        estimate_samples: samples.len(),
        estimate_seconds: est_seconds,
        power_budget: budget,
        electrons_per_unit_power: gain,
        sensor: serde_json::json!({
            "full_well_e": opts.sensor.full_well_e,
            "read_noise_e": opts.sensor.read_noise_e,
            "bits": opts.sensor.bits,
            "noise": opts.sensor.noise,
            "exposure": opts.sensor.exposure,
            "seed": opts.sensor.seed,
        }),
        bank_mtf_sha256: crate::io::sha256_file(&bank.dir.join("mtf.json")).unwrap_or_default(),
        demosaic: opts.sensor.bayer,
        warnings: Vec::new(),
        tolerance: None,
        attempts: Vec::new(),
        definitions: serde_json::json!({
            "capture.npy": "linear irradiance per channel [pixels, pixels, 3] (R, G, B), power per um^2 in the PSF's units x the scene's radiance x sr; the sensor's channel responses weighted so a white scene through a perfect lens gives equal channels",
            "capture.png": "the sensor's digital numbers (linear, not gamma-encoded) after exposure, shot and read noise and quantisation",
            "upright": "the capture is shown upright: the sensor's 180 degree image rotation undone, as a camera's readout does",
            "power_budget": "per wavelength: power for the scene (sum over sources of L cos(theta) dOmega x the field's figure), before channel weights; closure = rendered / (psf_windows + stray_on_grid) - 1, which with a support cut includes it (at most support_cut / psf_windows); wavelengths left out by a tolerance are in dropped_nm with their largest channel share",
            "demosaic": "null: every pixel measures R, G and B; bilinear or malvar: an RGGB Bayer mosaic (R at column 0, row 0 of capture.png, B at (1, 1)) of the binned channels before noise, each pixel exposed and digitised in its one channel, the digital numbers demosaiced by bilinear interpolation or Malvar-He-Cutler 2004 (render::bayer); capture.npy keeps the three full channels before the mosaic",
            "spectra": "assumptions, not measured: display primaries and sensor responses are Gaussians (render::colour)",
        }),
    };
    Ok(Capture {
        pixels: m,
        linear,
        dn,
        report,
    })
}

/// A capture's digital numbers (`n x n` per channel) as an RGB PNG: 16 bits as they are, or
/// 8 bits (values above 255 clipped).
pub fn capture_png(dn: &[Vec<u16>; 3], n: usize, bits: u32) -> Result<Vec<u8>> {
    let m = n as u32;
    let mut png = Vec::new();
    let px = |i: usize| [dn[0][i], dn[1][i], dn[2][i]];
    let encoded = if bits == 16 {
        let buf: Vec<u16> = (0..n * n).flat_map(px).collect();
        image::ImageBuffer::<image::Rgb<u16>, _>::from_raw(m, m, buf)
            .expect("sized")
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
    } else {
        let buf: Vec<u8> = (0..n * n)
            .flat_map(|i| px(i).map(|v| v.min(255) as u8))
            .collect();
        image::ImageBuffer::<image::Rgb<u8>, _>::from_raw(m, m, buf)
            .expect("sized")
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
    };
    encoded.map_err(|e| Error::numerical("render", format!("PNG encoding: {e}")))?;
    Ok(png)
}

/// Write `capture.png`, `capture.npy` and `render.json` into `dir` (each atomically).
pub fn write(
    capture: &Capture,
    bits: u32,
    dir: &std::path::Path,
) -> Result<Vec<std::path::PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let png = capture_png(&capture.dn, capture.pixels, bits)?;
    let png_path = dir.join("capture.png");
    crate::io::write_atomic(&png_path, &png)?;
    let n = capture.pixels;
    let data: Vec<f64> = (0..n * n)
        .flat_map(|i| {
            [
                capture.linear[0][i],
                capture.linear[1][i],
                capture.linear[2][i],
            ]
        })
        .collect();
    let npy_path = dir.join("capture.npy");
    crate::npy::write_npy(&npy_path, &[n, n, 3], &data)?;
    let json = dir.join("render.json");
    crate::io::write_json(&json, &capture.report)?;
    Ok(vec![png_path, npy_path, json])
}

/// Relative L2 difference of two captures over all channels: ||a - b|| / ||b||.
pub fn relative_l2(a: &[Vec<f64>; 3], b: &[Vec<f64>; 3]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        for (u, v) in x.iter().zip(y) {
            num += (u - v) * (u - v);
            den += v * v;
        }
    }
    if den > 0.0 {
        (num / den).sqrt()
    } else {
        0.0
    }
}
