//! The twin's pairs: scenes over the whole field rendered through the twin's bank with the
//! twin's sensor ([`super::model::TwinModel::spectra`]), captured at one exposure with the
//! sensor's noise, and written as a folder of measured pairs ([`crate::learned::pairs`]):
//! `pairs/` for training (dead leaves) and `held_out/` for the evaluation (the bar target,
//! the Siemens star and dead leaves of other seeds), each with its white field and
//! `"simulated": true`.
//!
//! One exposure for every capture and the white, as in a lab: the white scene's brightest
//! pixel at the sensor's `exposure` of full scale, so no scene (all within white) saturates.
//! The white is the noiseless mean (a lab averages many white frames). Truths are the twin's
//! ideal images (`[n, n, 3]` `.npy`, linear, white = 1): the display image registered to the
//! capture, carrying the twin's own distortion.

use super::TwinOptions;
use crate::error::{Error, Result};
use crate::learned::batch::digitise;
use crate::learned::frames::{self, FrameSet};
use crate::learned::scenes::DeadLeaves;
use crate::progress::Progress;
use crate::render::bank::Bank;
use crate::render::capture_png;
use crate::render::scene::Scene;
use crate::render::RenderOptions;
use crate::restore::predict::{load_scene, SceneSpec};
use rand::SeedableRng;
use rand_distr::Normal;
use std::path::{Path, PathBuf};

/// First seed of the training dead leaves (the prior's frames use 1 to 24 and 1001+).
pub const TRAIN_SEED0: u64 = 5001;
/// First seed of the held-out dead leaves.
pub const HELD_OUT_SEED0: u64 = 9001;

/// The folders written.
#[derive(Debug, Clone)]
pub struct Written {
    pub train: PathBuf,
    pub held_out: PathBuf,
    /// Scene names in the held-out folder's order.
    pub held_out_scenes: Vec<String>,
}

/// The scenes: (training, held out), all over the photograph's field.
pub fn scenes(o: &TwinOptions, half_fov_deg: f64) -> Result<(Vec<Scene>, Vec<Scene>)> {
    let photo = load_scene(
        &SceneSpec {
            name: "photo:astronaut".into(),
            extent_deg: None,
        },
        512,
        half_fov_deg,
    )?;
    let dl = DeadLeaves::default();
    let leaves = |k: u64| {
        let mut s = dl.scene(k, photo.extent);
        s.extent = photo.extent;
        s
    };
    let train: Vec<Scene> = (0..o.train_pairs as u64)
        .map(|k| leaves(TRAIN_SEED0 + k))
        .collect();
    let mut held = Vec::new();
    for name in ["builtin:bars", "builtin:star"] {
        let mut s = load_scene(
            &SceneSpec {
                name: name.into(),
                extent_deg: None,
            },
            512,
            half_fov_deg,
        )?;
        s.extent = photo.extent;
        held.push(s);
    }
    held.extend((0..o.held_out_pairs as u64).map(|k| leaves(HELD_OUT_SEED0 + k)));
    Ok((train, held))
}

/// Write one pairs folder of `frames` (indices into `set`).
#[allow(clippy::too_many_arguments)]
fn write_folder(
    set: &FrameSet,
    frames: &[usize],
    names: &[String],
    dir: &Path,
    source: &str,
    dpp: f64,
    seed: u64,
) -> Result<()> {
    let s = &set.sensor;
    let bits = if s.bits > 8 { 16 } else { 8 };
    let max_dn = ((1u64 << s.bits.min(16)) - 1) as f64;
    let n = set.n;
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let _ = std::fs::remove_file(dir.join("pairs.json"));
    let white: [Vec<u16>; 3] = [0, 1, 2].map(|c| {
        set.flat_per_dpp[c]
            .iter()
            .map(|&f| (f as f64 * dpp).round().clamp(0.0, max_dn) as u16)
            .collect()
    });
    crate::io::write_atomic(dir.join("white.png"), &capture_png(&white, n, bits)?)?;
    let read = Normal::new(0.0, s.read_noise_e.max(0.0)).expect("finite read noise");
    let mut entries = Vec::new();
    let e_per_power = dpp * s.full_well_e / max_dn;
    for (k, (&f, name)) in frames.iter().zip(names).enumerate() {
        let fr = &set.frames[f];
        let mut rng = rand::rngs::StdRng::seed_from_u64(seed.wrapping_mul(1_000_003) + k as u64);
        let dn: [Vec<u16>; 3] = [0, 1, 2].map(|c| {
            fr.power[c]
                .iter()
                .map(|&p| digitise(p as f64 * e_per_power, s.noise, s, &read, &mut rng) as u16)
                .collect()
        });
        let cap = format!("p{k:03}_capture.png");
        let truth = format!("p{k:03}_truth.npy");
        crate::io::write_atomic(dir.join(&cap), &capture_png(&dn, n, bits)?)?;
        let data: Vec<f64> = (0..n * n)
            .flat_map(|i| [0, 1, 2].map(|c| fr.ideal[c][i] as f64))
            .collect();
        crate::npy::write_npy(dir.join(&truth), &[n, n, 3], &data)?;
        let mut e = serde_json::json!({"capture": cap, "truth": truth});
        if name.starts_with("builtin:") {
            e["scene"] = serde_json::json!(name);
        }
        entries.push(e);
    }
    let manifest = serde_json::json!({
        "simulated": true,
        "source": source,
        "bits": bits,
        "white": "white.png",
        "pairs": entries,
    });
    crate::io::write_json(dir.join("pairs.json"), &manifest)
}

/// Render the twin's scenes through `bank` (the twin's) and write `tdir/pairs/` and
/// `tdir/held_out/`.
pub fn write(
    bank: &Bank,
    o: &TwinOptions,
    render: &RenderOptions,
    half_fov_deg: f64,
    tdir: &Path,
    progress: &Progress,
) -> Result<Written> {
    let (train, held) = scenes(o, half_fov_deg)?;
    let ro = RenderOptions {
        spectra: o.model.spectra(),
        ..render.clone()
    };
    let all: Vec<Scene> = train.iter().chain(&held).cloned().collect();
    progress.set_message("twin: frames");
    // Truths in the prior's definition of the ideal image (its sensor's channels, no blur).
    let set = frames::build_with_truth(
        bank,
        &all,
        &ro,
        &render.spectra,
        &tdir.join("frames"),
        progress,
    )?;
    let s = &set.sensor;
    let max_dn = ((1u64 << s.bits.min(16)) - 1) as f64;
    let fmax = set
        .flat_per_dpp
        .iter()
        .flat_map(|c| c.iter().copied())
        .fold(0f32, f32::max) as f64;
    if fmax.is_nan() || fmax <= 0.0 {
        return Err(Error::numerical("twin", "the white scene renders dark"));
    }
    let dpp = s.exposure * max_dn / fmax;
    let source = format!(
        "SIMULATED: digital twin of the fabricated camera (metafab twin; error model {}), not measured",
        serde_json::to_string(&o.model).unwrap_or_default()
    );
    let names: Vec<String> = all.iter().map(|s| s.name.clone()).collect();
    let nt = train.len();
    let train_dir = tdir.join("pairs");
    let held_dir = tdir.join("held_out");
    write_folder(
        &set,
        &(0..nt).collect::<Vec<_>>(),
        &names[..nt],
        &train_dir,
        &source,
        dpp,
        o.noise_seed,
    )?;
    write_folder(
        &set,
        &(nt..all.len()).collect::<Vec<_>>(),
        &names[nt..],
        &held_dir,
        &source,
        dpp,
        o.noise_seed.wrapping_add(1),
    )?;
    Ok(Written {
        train: train_dir,
        held_out: held_dir,
        held_out_scenes: names[nt..].to_vec(),
    })
}
