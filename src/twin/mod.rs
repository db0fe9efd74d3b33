//! The digital twin of the fabricated camera: the same masks as the prior sees them, but
//! made by a process with errors the prior does not model ([`model::TwinModel`]: a diameter
//! bias and a cover-thickness error, solved by RCWA into the library as fabricated; a burred,
//! decentred aperture, propagated by the back-simulation; another sensor colour response,
//! applied by the renderer). It writes stage 2's pairs (training and held-out) in the layout
//! of measured pairs ([`crate::learned::pairs`]), every file labelled simulated, so the
//! learned restorer's data stage and its ablation run here without a lab.
//!
//! On disk, under `out/<stem>/twin/`: `library_fabricated.json` (the library as fabricated),
//! `backsim/` (the twin's PSF bank, the masks through it), `frames/` (its renders before
//! noise), `pairs/` and `held_out/` (pairs folders), and `twin.json` (the error model, the
//! sha256 of every input and of every file of the bank, and the figures of the twin against
//! the nominal bank). The bank is reused only when its recorded inputs and every one of its
//! files match; anything else is recomputed.
//!
//! An orchestrator like [`crate::pipeline`]: it may call the stages it composes (pdk build's
//! RCWA, backsim, render, the learned restorer's frames).

pub mod model;
pub mod pairs;

use crate::backsim::BacksimOptions;
use crate::error::{Error, Result};
use crate::pdk::build::{fabricated, materials};
use crate::pdk::Pdk;
use crate::progress::Progress;
use crate::system::{Origin, System};
use model::TwinModel;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Options of a twin build.
#[derive(Debug, Clone)]
pub struct TwinOptions {
    pub model: TwinModel,
    /// Dead-leaves training pairs.
    pub train_pairs: usize,
    /// Dead-leaves held-out pairs (besides the bar target and the Siemens star).
    pub held_out_pairs: usize,
    /// Seed of the captures' noise.
    pub noise_seed: u64,
}

impl Default for TwinOptions {
    fn default() -> Self {
        TwinOptions {
            model: TwinModel::default(),
            train_pairs: 12,
            held_out_pairs: 3,
            noise_seed: 11,
        }
    }
}

/// `twin.json`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TwinRecord {
    pub simulated: bool,
    pub model: serde_json::Value,
    pub inputs: serde_json::Value,
    pub bank_mtf_sha256: String,
    /// Every file of the twin's bank ([`crate::io::tree_sha256`]): a PSF edited after the
    /// twin wrote it is not trusted.
    pub bank_tree_sha256: String,
    /// Per field at the first wavelength: (field deg, nominal Strehl, twin Strehl, nominal
    /// efficiency, twin efficiency).
    pub figures: Vec<[f64; 5]>,
    /// The aperture as fabricated: clear area against the designed disc's.
    pub aperture_area_ratio: f64,
}

/// The twin's folder in the recipe's output folder.
pub fn folder(dir: &Path) -> PathBuf {
    dir.join("twin")
}

/// Build (or reuse) the twin's bank in `dir/twin/`: the library as fabricated and the masks
/// through it with the fabricated aperture. `dir` holds the nominal run (`design.json`,
/// `metasurface.gds`, `backsim/mtf.json`). Returns the record and the bank's folder.
pub fn bank(
    system: &System,
    backsim: &BacksimOptions,
    origin: &Origin,
    dir: &Path,
    pdk: &Pdk,
    model: &TwinModel,
    progress: &Progress,
) -> Result<(TwinRecord, PathBuf)> {
    let tdir = folder(dir);
    let bank_dir = tdir.join("backsim");
    let sha = |p: &Path| crate::io::sha256_file(p).unwrap_or_default();
    let nominal_mtf = dir.join("backsim").join("mtf.json");
    if !nominal_mtf.is_file() {
        return Err(Error::input(
            &nominal_mtf,
            "file",
            "missing (allowed: the nominal run's back-simulation; run `metafab run RECIPE` first)",
        ));
    }
    let inputs = serde_json::json!({
        "design": sha(&dir.join(crate::io::names::DESIGN_JSON)),
        "masks": sha(&dir.join(crate::io::names::METASURFACE_GDS)),
        "library": pdk.library_sha256,
        "backsim": serde_json::to_value(backsim).unwrap_or_default(),
        "nominal_mtf": sha(&nominal_mtf),
        // 2: the Strehl and diffraction limit refer to the burred stop's own area, and the
        // windows to its true reach (before, to a disc of the summed burr heights): a twin
        // written before is not trusted.
        "engine": 2,
    });
    let model_json = serde_json::to_value(model).unwrap_or_default();
    let rec_path = tdir.join("twin.json");
    if let Ok(text) = std::fs::read_to_string(&rec_path) {
        if let Ok(r) = serde_json::from_str::<TwinRecord>(&text) {
            if r.model == model_json
                && r.inputs == inputs
                && r.bank_mtf_sha256 == sha(&bank_dir.join("mtf.json"))
                && Some(&r.bank_tree_sha256) == crate::io::tree_sha256(&bank_dir).as_ref()
            {
                return Ok((r, bank_dir));
            }
        }
    }
    std::fs::create_dir_all(&tdir).map_err(|e| Error::io(&tdir, e))?;
    let _ = std::fs::remove_file(&rec_path);
    let (_, post) = materials::load_for(&pdk.library.material, &pdk.dir)?;
    progress.set_message("twin: RCWA of the posts as fabricated");
    let lib = fabricated::fabricated(
        &pdk.library,
        post,
        &model.process(),
        &backsim.wavelengths_um,
        progress,
    )?;
    let lib_path = tdir.join("library_fabricated.json");
    crate::io::write_json(&lib_path, &lib)?;
    let fab = Pdk {
        library: lib,
        library_file: lib_path.clone(),
        library_sha256: sha(&lib_path),
        library_name: format!("{} as fabricated (twin)", pdk.library_name),
        ..pdk.clone()
    };
    let radius = 0.5 * system.aperture.diameter_um;
    let shape = model.aperture(radius);
    let opts = BacksimOptions {
        aperture: Some(shape.clone()),
        ..backsim.clone()
    };
    progress.set_message("twin: back-simulation");
    let rep =
        crate::backsim::stage_to(system, &opts, origin, dir, Some(&fab), &bank_dir, progress)?;
    let nominal: crate::backsim::report::BacksimReport =
        serde_json::from_str(&crate::io::read_text(&nominal_mtf)?)
            .map_err(|e| Error::input(&nominal_mtf, format!("line {}", e.line()), e.to_string()))?;
    let first = backsim.wavelengths_um[0] * 1e3;
    let figures = rep
        .fields
        .iter()
        .filter(|f| (f.wavelength_nm - first).abs() < 1e-6)
        .filter_map(|f| {
            let n = nominal.fields.iter().find(|g| {
                (g.wavelength_nm - f.wavelength_nm).abs() < 1e-6
                    && (g.angle_deg - f.angle_deg).abs() < 1e-9
            })?;
            Some([
                f.angle_deg,
                n.strehl_incl_post_loss,
                f.strehl_incl_post_loss,
                n.efficiency,
                f.efficiency,
            ])
        })
        .collect();
    let record = TwinRecord {
        simulated: true,
        model: model_json,
        inputs,
        bank_mtf_sha256: sha(&bank_dir.join("mtf.json")),
        bank_tree_sha256: crate::io::tree_sha256(&bank_dir).unwrap_or_default(),
        figures,
        aperture_area_ratio: shape.area_um2() / (std::f64::consts::PI * radius * radius),
    };
    crate::io::write_json(&rec_path, &record)?;
    Ok((record, bank_dir))
}
