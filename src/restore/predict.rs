//! `metafab predict`: for each scene, render its capture through the masks' PSF bank, restore
//! it with each method, and measure every image against the ideal image
//! ([`super::quality`]); `quality.json` and a side-by-side PNG per scene (ideal, capture,
//! each restoration) show what image quality the masks will give before fabrication.

use super::methods::{
    flat_fielded, prepare, restore_prepared, ChannelReport, Method, RestoreOptions,
};
use super::noise::NoiseModel;
use super::quality::{Layout, Quality};
use crate::error::{Error, Result};
use crate::progress::Progress;
use crate::render::bank::Bank;
use crate::render::field::HeightCurve;
use crate::render::model::{self, ModelOptions};
use crate::render::scene::{Extent, Scene};
use crate::render::{self, RenderOptions};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

/// A scene to predict: a built-in (`builtin:NAME`), a shipped photograph (`photo:NAME`) or an
/// image file, over `extent_deg` of field (full width; `None`: the whole field of view at its
/// corners).
#[derive(Debug, Clone, PartialEq)]
pub struct SceneSpec {
    pub name: String,
    pub extent_deg: Option<f64>,
}

/// The default scenes: the bar target over the whole field (contrast at the centre and the
/// edge), a slanted edge and a Siemens star over the central 20 deg (MTF50 at the centre) and
/// the colour bars over the central 40 deg (Delta E): each covers only the field its figure
/// needs.
pub fn default_scenes() -> Vec<SceneSpec> {
    let s = |n: &str, e: Option<f64>| SceneSpec {
        name: n.to_string(),
        extent_deg: e,
    };
    vec![
        s("builtin:bars", None),
        s("builtin:edge", Some(20.0)),
        s("builtin:star", Some(20.0)),
        s("builtin:colour-bars", Some(40.0)),
    ]
}

/// Every built-in scene and the photograph, each over the whole field of view.
pub fn all_scenes() -> Vec<SceneSpec> {
    [
        "builtin:bars",
        "builtin:edge",
        "builtin:star",
        "builtin:colour-bars",
        "builtin:usaf",
        "photo:astronaut",
    ]
    .iter()
    .map(|n| SceneSpec {
        name: n.to_string(),
        extent_deg: None,
    })
    .collect()
}

/// Options of a prediction.
#[derive(Debug, Clone)]
pub struct PredictOptions {
    pub methods: Vec<Method>,
    pub restore: RestoreOptions,
    pub render: RenderOptions,
    pub model: ModelOptions,
    pub half_fov_deg: f64,
    pub scene_pixels: usize,
}

impl PredictOptions {
    /// The defaults for `system`'s sensor through `bank`: every method, the default render
    /// at the sensor's pitch, 512-pixel built-in scenes, the field of view the bank covers.
    pub fn for_system(system: &crate::system::System, bank: &Bank) -> Self {
        PredictOptions {
            methods: Method::ALL.to_vec(),
            restore: RestoreOptions::default(),
            render: RenderOptions {
                pixel_um: system.sensor.pixel_pitch_um,
                ..RenderOptions::default()
            },
            model: ModelOptions::default(),
            half_fov_deg: system
                .optics
                .half_fov_deg
                .min(bank.fields_deg.last().copied().unwrap_or(0.0)),
            scene_pixels: 512,
        }
    }
}

/// One method's figures on one scene.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct MethodQuality {
    pub method: String,
    pub quality: Quality,
    pub seconds: f64,
    #[serde(default)]
    pub channels: Vec<serde_json::Value>,
    #[serde(default)]
    pub warnings: Vec<String>,
}

/// One scene's figures.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SceneQuality {
    pub scene: String,
    pub extent_deg: f64,
    pub pixels: usize,
    /// The centred square restored: the crop and a kernel's reach around it.
    #[serde(default)]
    pub restored_pixels: usize,
    pub crop_pixels: usize,
    pub render_seconds: f64,
    pub model_seconds: f64,
    /// The flat-fielded capture, unrestored.
    pub capture: Quality,
    pub methods: Vec<MethodQuality>,
}

/// `quality.json`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct QualityReport {
    pub bank: String,
    pub bank_mtf_sha256: String,
    pub reference_nm: f64,
    pub scenes: Vec<SceneQuality>,
    pub seconds: f64,
    #[serde(default)]
    pub definitions: serde_json::Value,
}

/// Load a scene by name at its extent.
pub fn load_scene(spec: &SceneSpec, side: usize, half_fov_deg: f64) -> Result<Scene> {
    let extent = Extent::Angular {
        full_width_deg: spec.extent_deg.unwrap_or(0.0),
    };
    let mut scene = if let Some(n) = spec.name.strip_prefix("builtin:") {
        Scene::builtin(n, side, extent)?
    } else if let Some(n) = spec.name.strip_prefix("photo:") {
        Scene::photo(n, extent)?
    } else {
        Scene::load(Path::new(&spec.name), extent)?
    };
    if spec.extent_deg.is_none() {
        let diag = ((scene.width.pow(2) + scene.height.pow(2)) as f64).sqrt();
        scene.extent = Extent::Angular {
            full_width_deg: 2.0 * half_fov_deg * scene.width as f64 / diag,
        };
    }
    Ok(scene)
}

/// A channel's report as JSON.
fn channel_json(c: &ChannelReport) -> serde_json::Value {
    serde_json::to_value(c).unwrap_or(serde_json::Value::Null)
}

/// sRGB encoding of a linear value in [0, 1] to 8 bits.
pub fn srgb8(v: f64) -> u8 {
    let v = if v.is_finite() {
        v.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let e = if v <= 0.003_130_8 {
        12.92 * v
    } else {
        1.055 * v.powf(1.0 / 2.4) - 0.055
    };
    (e * 255.0).round() as u8
}

/// Panels side by side (each `side x side` from `x0` of an `n`-pixel image), sRGB 8 bits.
fn side_by_side(panels: &[&[Vec<f64>; 3]], n: usize, x0: usize, side: usize) -> Result<Vec<u8>> {
    let gap = 4;
    let w = panels.len() * (side + gap) - gap;
    let mut buf = vec![255u8; w * side * 3];
    for (k, p) in panels.iter().enumerate() {
        for y in 0..side {
            for x in 0..side {
                let o = (y * w + k * (side + gap) + x) * 3;
                let i = (x0 + y) * n + x0 + x;
                for c in 0..3 {
                    buf[o + c] = srgb8(p[c][i]);
                }
            }
        }
    }
    let mut png = Vec::new();
    image::ImageBuffer::<image::Rgb<u8>, _>::from_raw(w as u32, side as u32, buf)
        .expect("sized")
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| Error::numerical("predict", format!("PNG encoding: {e}")))?;
    Ok(png)
}

/// The noise model of a render's sensor options.
pub fn noise_of(o: &render::sensor::SensorOptions) -> NoiseModel {
    NoiseModel::new(o.full_well_e, o.read_noise_e, o.bits, o.noise)
}

/// DN per unit pixel power of a capture.
pub fn dn_per_power(gain: f64, o: &render::sensor::SensorOptions) -> f64 {
    gain * ((1u64 << o.bits.min(16)) - 1) as f64 / o.full_well_e
}

/// Predict every scene of `specs` through `bank`, writing `quality.json` and
/// `<scene>/side_by_side.png` into `out`.
pub fn run(
    bank: &Bank,
    specs: &[SceneSpec],
    o: &PredictOptions,
    out: &Path,
    progress: &Progress,
) -> Result<QualityReport> {
    let t0 = Instant::now();
    let mut scenes = Vec::new();
    let mut reference_nm = 532.0;
    progress.set_len((specs.len() * (o.methods.len() + 1)) as u64);
    // Everything is computed before anything is written.
    let mut pngs = Vec::new();
    for spec in specs {
        let scene = load_scene(spec, o.scene_pixels, o.half_fov_deg)?;
        progress.set_message(&scene.name);
        let tr = Instant::now();
        let cap = render::render(bank, &scene, &o.render, &Progress::hidden())?;
        let render_seconds = tr.elapsed().as_secs_f64();
        let tm = Instant::now();
        let n = cap.pixels;
        let dpp = dn_per_power(cap.report.electrons_per_unit_power, &o.render.sensor);
        let full = model::build(bank, n, o.render.pixel_um, scene.theta_max(), dpp, &o.model)?;
        reference_nm = full.reference_nm;
        let row = &bank.psfs[bank.wavelength(full.reference_nm).expect("bank wavelength")];
        let curve = HeightCurve::new(row).expect("checked by the model");
        // Only the footprint the figures need: the crop and a kernel's reach around it (the
        // grid is centred on the axis, so a smaller centred grid is the same geometry).
        let crop = Layout::new(&scene, &curve, &full).side;
        let want = (crop + 2 * (full.half + 8)).next_multiple_of(2);
        let m = if want < n {
            model::build(
                bank,
                want,
                o.render.pixel_um,
                scene.theta_max(),
                dpp,
                &o.model,
            )?
        } else {
            full
        };
        let nr = m.pixels;
        let off = (n - nr) / 2;
        let cut = |c: &Vec<u16>| -> Vec<f64> {
            (0..nr * nr)
                .map(|i| c[(off + i / nr) * n + off + i % nr] as f64)
                .collect()
        };
        let y: [Vec<f64>; 3] = [cut(&cap.dn[0]), cut(&cap.dn[1]), cut(&cap.dn[2])];
        let ideal = m.ideal(bank, &scene, &o.render.spectra);
        let layout = Layout::new(&scene, &curve, &m);
        let model_seconds = tm.elapsed().as_secs_f64();
        progress.inc(1);
        let n = nr;
        let flat = flat_fielded(&m, &y);
        let capture = layout.measure(&flat, &ideal, n)?;
        let noise = noise_of(&o.render.sensor);
        let mut methods = Vec::new();
        let mut restored = Vec::new();
        let mut multi: Option<[Vec<f64>; 3]> = None;
        let prep = prepare(
            bank,
            &m,
            &o.render.spectra,
            &noise,
            &y,
            o.restore.subtract_stray,
        )?;
        for &method in &o.methods {
            let r = restore_prepared(
                &m,
                &noise,
                &y,
                &prep,
                &RestoreOptions {
                    method,
                    ..o.restore.clone()
                },
                multi.as_ref(),
            )?;
            if method == Method::MultiWiener {
                multi = Some(r.ideal.clone());
            }
            let q = layout.measure(&r.ideal, &ideal, n)?;
            methods.push(MethodQuality {
                method: method.name().to_string(),
                quality: q,
                seconds: r.seconds,
                channels: r.channels.iter().map(channel_json).collect(),
                warnings: r.warnings.clone(),
            });
            restored.push(r.ideal);
            progress.inc(1);
        }
        let mut panels: Vec<&[Vec<f64>; 3]> = vec![&ideal, &flat];
        panels.extend(restored.iter());
        pngs.push((
            scene_folder(&scene.name),
            side_by_side(&panels, n, layout.x0, layout.side)?,
        ));
        scenes.push(SceneQuality {
            scene: scene.name.clone(),
            extent_deg: match scene.extent {
                Extent::Angular { full_width_deg } => full_width_deg,
                Extent::Planar { .. } => f64::NAN,
            },
            pixels: cap.pixels,
            restored_pixels: n,
            crop_pixels: layout.side,
            render_seconds,
            model_seconds,
            capture,
            methods,
        });
    }
    let report = QualityReport {
        bank: bank
            .dir
            .file_name()
            .map_or(String::new(), |n| n.to_string_lossy().into_owned()),
        bank_mtf_sha256: crate::io::sha256_file(&bank.dir.join("mtf.json")).unwrap_or_default(),
        reference_nm,
        scenes,
        seconds: t0.elapsed().as_secs_f64(),
        definitions: serde_json::json!({
            "ideal": "the reference image: each channel's signal relative to white through a lens with the masks' spectral throughput and the reference wavelength's distortion, without blur (render::model)",
            "capture": "the rendered capture (the default low-rank method, noise on) flat-fielded: DN / F, F a white scene's DN at that pixel",
            "crop": "figures on the largest centred square the scene covers (crop_pixels a side)",
            "psnr_db": "10 log10(1 / MSE) over the crop and the three channels (white = 1)",
            "ssim": "Wang et al. 2004 (Gaussian 11 x 11, sigma 1.5, K1 0.01, K2 0.03), data range 1, mean over the channels",
            "contrast": "bars: Michelson contrast (max - min) / (max + min) of the column profile in a 25 x 25 window at the centre and at 60 deg on the diagonal",
            "mtf50": "cycles/mm on the sensor, G channel: slanted edge (ISO 12233 style) or Siemens star at the centre",
            "delta_e00": "colour bars: mean CIEDE2000 over the 8 bars' central patches, both images taken as linear RGB against white 1",
            "side_by_side.png": "ideal, capture, then each method in the order of `methods`; sRGB-encoded for display, values clipped to [0, 1]",
        }),
    };
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    for (folder, png) in &pngs {
        let d = out.join(folder);
        std::fs::create_dir_all(&d).map_err(|e| Error::io(&d, e))?;
        crate::io::write_atomic(d.join("side_by_side.png"), png)?;
    }
    crate::io::write_json(out.join("quality.json"), &report)?;
    Ok(report)
}

/// The folder of a scene's images: its name with `:` and path separators made safe.
pub fn scene_folder(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The prediction `metafab run` ends with: the default scenes through `dir/backsim/`, every
/// method, into `dir/predict/`; `None` (and nothing written) when the bank cannot place a
/// scene (fewer than two fields, or chief-ray heights that do not rise).
pub fn stage(
    system: &crate::system::System,
    dir: &Path,
    progress: &Progress,
) -> Result<Option<QualityReport>> {
    let bank = Bank::load(&dir.join("backsim"))?;
    if bank.psfs.iter().any(|row| HeightCurve::new(row).is_none()) {
        return Ok(None);
    }
    let o = PredictOptions::for_system(system, &bank);
    // Scenes wider than the bank's fields are narrowed to them.
    let specs: Vec<SceneSpec> = default_scenes()
        .into_iter()
        .map(|mut s| {
            if let Some(e) = s.extent_deg {
                s.extent_deg = Some(e.min(o.half_fov_deg * std::f64::consts::SQRT_2));
            }
            s
        })
        .collect();
    run(&bank, &specs, &o, &dir.join("predict"), progress).map(Some)
}
