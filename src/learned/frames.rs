//! Stage 1's training frames: scenes over the whole field rendered through the masks' PSF bank
//! by `metafab render`'s default method, kept *before* the sensor's noise, with the ideal
//! image each should restore to. The noise is drawn afresh for every training sample from
//! the sensor model ([`super::batch`]), so a frame gives as many noisy captures as training
//! asks for, and one set of renders serves any exposure.
//!
//! A frame holds, on the render's `n x n` pixel grid, each channel's pixel power `p` (the
//! binned render before exposure: DN = p x dpp, dpp the capture's DN per unit power), the
//! exposure's electrons per unit power `gain`, and the ideal image (`render::model::Model::
//! ideal`: white = 1, the reference wavelength's distortion, no blur). The set shares the
//! flat field per unit dpp (a white scene's DN at dpp = 1), which turns a capture's DN into
//! the flat-fielded input every restorer takes.
//!
//! On disk (`out/<stem>/learned/frames/`): `frames.json` (the bank's `mtf.json` sha256, the
//! render settings, each frame's scene, gain and its files' sha256) beside `flat.npy` and
//! `<k>_power.npy`, `<k>_ideal.npy` (each `[3, n, n]`, f64). A set is reused only when its
//! bank, settings and scenes match and every file's sha256 is the one recorded; anything else
//! is rendered again (nothing stale is trusted).

use crate::error::{Error, Result};
use crate::npy::{npy_bytes, read_npy};
use crate::progress::Progress;
use crate::render::bank::Bank;
use crate::render::model::{self, ModelOptions};
use crate::render::scene::Scene;
use crate::render::{self, RenderOptions};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One frame in memory.
#[derive(Debug, Clone)]
pub struct Frame {
    pub scene: String,
    /// Electrons per unit pixel power of the render's exposure.
    pub gain: f64,
    /// Pixel power per channel (`n x n`, row-major).
    pub power: [Vec<f32>; 3],
    /// The ideal image per channel (white = 1).
    pub ideal: [Vec<f32>; 3],
}

/// A set of frames on one grid.
#[derive(Debug, Clone)]
pub struct FrameSet {
    pub n: usize,
    pub pixel_um: f64,
    /// A white scene's DN at one DN per unit power, per channel.
    pub flat_per_dpp: [Vec<f32>; 3],
    pub frames: Vec<Frame>,
    /// The sensor the frames are exposed for (noise is drawn from it).
    pub sensor: render::sensor::SensorOptions,
}

/// `frames.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
struct Manifest {
    bank_mtf_sha256: String,
    settings: serde_json::Value,
    n: usize,
    pixel_um: f64,
    flat_sha256: String,
    frames: Vec<FrameEntry>,
}

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
struct FrameEntry {
    scene: String,
    gain: f64,
    power_sha256: String,
    ideal_sha256: String,
}

/// What the frames depend on besides the bank: the render settings and the scenes' names.
fn settings(o: &RenderOptions, scenes: &[String]) -> serde_json::Value {
    serde_json::json!({
        "method": o.method,
        "pixel_um": o.pixel_um,
        "oversample": o.oversample,
        "rank": o.rank,
        "stray": o.stray,
        "full_well_e": o.sensor.full_well_e,
        "read_noise_e": o.sensor.read_noise_e,
        "bits": o.sensor.bits,
        "exposure": o.sensor.exposure,
        "bayer": o.sensor.bayer.map(|d| format!("{d:?}")),
        "scenes": scenes,
    })
}

fn planes_f64(p: &[Vec<f32>; 3]) -> Vec<f64> {
    p.iter().flat_map(|c| c.iter().map(|&v| v as f64)).collect()
}

fn planes_f32(v: &[f64], n: usize) -> [Vec<f32>; 3] {
    [0, 1, 2].map(|c| {
        v[c * n * n..(c + 1) * n * n]
            .iter()
            .map(|&x| x as f32)
            .collect()
    })
}

/// Read a `[3, n, n]` plane file and check its sha256 against `want`.
fn read_planes(path: &Path, n: usize, want: &str) -> Option<[Vec<f32>; 3]> {
    let bytes = std::fs::read(path).ok()?;
    if crate::io::sha256_hex(&bytes) != want {
        return None;
    }
    let (shape, data) = read_npy(path, bytes.len() as u64 + 1).ok()?;
    (shape == [3, n, n]).then(|| planes_f32(&data, n))
}

/// Load the set in `dir` if it was made from this bank, settings and scenes and no file has
/// changed since; `None` otherwise.
fn load(
    dir: &Path,
    bank_sha: &str,
    want: &serde_json::Value,
    sensor: &render::sensor::SensorOptions,
) -> Option<FrameSet> {
    let text = std::fs::read_to_string(dir.join("frames.json")).ok()?;
    let m: Manifest = serde_json::from_str(&text).ok()?;
    if m.bank_mtf_sha256 != bank_sha || &m.settings != want || m.n == 0 {
        return None;
    }
    let n = m.n;
    let flat = read_planes(&dir.join("flat.npy"), n, &m.flat_sha256)?;
    let mut frames = Vec::new();
    for (k, f) in m.frames.iter().enumerate() {
        frames.push(Frame {
            scene: f.scene.clone(),
            gain: f.gain,
            power: read_planes(&dir.join(format!("{k}_power.npy")), n, &f.power_sha256)?,
            ideal: read_planes(&dir.join(format!("{k}_ideal.npy")), n, &f.ideal_sha256)?,
        });
    }
    Some(FrameSet {
        n,
        pixel_um: m.pixel_um,
        flat_per_dpp: flat,
        frames,
        sensor: sensor.clone(),
    })
}

/// The frames of `scenes` through `bank` at `o`, from `dir` when it holds them as made from
/// the same inputs, else rendered and written there (each file atomically, the manifest
/// last). Every scene must reach the same field (one grid for the set).
pub fn build(
    bank: &Bank,
    scenes: &[Scene],
    o: &RenderOptions,
    dir: &Path,
    progress: &Progress,
) -> Result<FrameSet> {
    build_with_truth(bank, scenes, o, &o.spectra, dir, progress)
}

/// [`build`] with the ideal images taken through `truth` spectra instead of the render's:
/// the digital twin renders through its own sensor's channels but restores to the prior's
/// definition of the ideal image.
pub fn build_with_truth(
    bank: &Bank,
    scenes: &[Scene],
    o: &RenderOptions,
    truth: &crate::render::colour::Spectra,
    dir: &Path,
    progress: &Progress,
) -> Result<FrameSet> {
    if scenes.is_empty() {
        return Err(Error::input(dir, "scenes", "none (allowed: at least one)"));
    }
    let names: Vec<String> = scenes.iter().map(|s| s.name.clone()).collect();
    let bank_sha = crate::io::sha256_file(&bank.dir.join("mtf.json")).unwrap_or_default();
    let mut want = settings(o, &names);
    // Spectra other than the default are part of what the frames depend on (the default's
    // absence keeps the settings of sets made before this as they were).
    let default = crate::render::colour::Spectra::default();
    if o.spectra != default || *truth != default {
        want["spectra"] = serde_json::json!(format!("{:?}", o.spectra));
        want["truth_spectra"] = serde_json::json!(format!("{truth:?}"));
    }
    if let Some(set) = load(dir, &bank_sha, &want, &o.sensor) {
        return Ok(set);
    }
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    // A stale manifest goes first: a run killed while rendering leaves no manifest that
    // vouches for a mix of old and new files.
    let _ = std::fs::remove_file(dir.join("frames.json"));
    progress.set_len(scenes.len() as u64 + 1);
    let theta = scenes[0].theta_max();
    let mut sensor = o.sensor.clone();
    sensor.noise = false;
    let ro = RenderOptions {
        sensor: sensor.clone(),
        ..o.clone()
    };
    let mut n = 0;
    let mut model: Option<model::Model> = None;
    let mut entries = Vec::new();
    let mut frames = Vec::new();
    let area = o.pixel_um * o.pixel_um;
    for (k, scene) in scenes.iter().enumerate() {
        if (scene.theta_max() - theta).abs() > 1e-9 {
            return Err(Error::input(
                &scene.name,
                "extent",
                format!(
                    "reaches {:.3} deg where the set's first scene reaches {:.3} deg (allowed: one field for every frame)",
                    scene.theta_max().to_degrees(),
                    theta.to_degrees()
                ),
            ));
        }
        progress.set_message(&scene.name);
        let cap = render::render(bank, scene, &ro, &Progress::hidden())?;
        if model.is_none() {
            n = cap.pixels;
            model = Some(model::build(
                bank,
                n,
                o.pixel_um,
                theta,
                1.0,
                &ModelOptions {
                    spectra: o.spectra.clone(),
                    ..ModelOptions::default()
                },
            )?);
        }
        let m = model.as_ref().expect("built above");
        let power = cap
            .linear
            .clone()
            .map(|c| c.into_iter().map(|v| (v * area) as f32).collect());
        let ideal = m
            .ideal(bank, scene, truth)
            .map(|c| c.into_iter().map(|v| v as f32).collect());
        let frame = Frame {
            scene: scene.name.clone(),
            gain: cap.report.electrons_per_unit_power,
            power,
            ideal,
        };
        let pb = npy_bytes(&[3, n, n], &planes_f64(&frame.power));
        let ib = npy_bytes(&[3, n, n], &planes_f64(&frame.ideal));
        crate::io::write_atomic(dir.join(format!("{k}_power.npy")), &pb)?;
        crate::io::write_atomic(dir.join(format!("{k}_ideal.npy")), &ib)?;
        entries.push(FrameEntry {
            scene: frame.scene.clone(),
            gain: frame.gain,
            power_sha256: crate::io::sha256_hex(&pb),
            ideal_sha256: crate::io::sha256_hex(&ib),
        });
        frames.push(frame);
        progress.inc(1);
    }
    let m = model.expect("at least one scene");
    let flat: [Vec<f32>; 3] = m.flat.map(|c| c.into_iter().map(|v| v as f32).collect());
    let fb = npy_bytes(&[3, n, n], &planes_f64(&flat));
    crate::io::write_atomic(dir.join("flat.npy"), &fb)?;
    let manifest = Manifest {
        bank_mtf_sha256: bank_sha,
        settings: want,
        n,
        pixel_um: o.pixel_um,
        flat_sha256: crate::io::sha256_hex(&fb),
        frames: entries,
    };
    crate::io::write_json(dir.join("frames.json"), &manifest)?;
    progress.inc(1);
    Ok(FrameSet {
        n,
        pixel_um: o.pixel_um,
        flat_per_dpp: flat,
        frames,
        sensor: o.sensor.clone(),
    })
}
