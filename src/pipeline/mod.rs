//! `metafab run`: design, layout, verify and back-simulation in order, each skipped when the
//! sha256 of its inputs (recipe text, upstream outputs, PDK files, the metafab executable
//! itself) matches the hash stored in
//! `DIR/run.json` *and* every output it wrote still has the sha256 recorded when it was written
//! (an output edited, emptied, replaced by a standalone command or left half-written by a killed
//! one re-runs its stage); then the MTF regression against a baseline. The caller holds the
//! folder's lock ([`crate::io::DirLock`]). A failed design rule or an MTF regression past
//! tolerance makes the run fail (after every stage has run and `run.json` is written). The run
//! ends with `report.html` ([`crate::report`]), written whether the checks passed or not.

use crate::error::{Error, Result};
use crate::io::names;
use crate::progress::Progress;
use crate::recipe::LoadedRecipe;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// One stage's record in `run.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageRecord {
    pub stage: String,
    /// sha256 over the stage's input files (names and contents).
    pub inputs_sha256: String,
    /// Whether it ran this time (false: skipped, inputs unchanged).
    pub ran: bool,
    pub seconds: f64,
    /// One-line outcome.
    pub summary: String,
    /// Whether its check passed (stages without a check pass).
    pub pass: bool,
    /// sha256 of each output file (path relative to the run folder) as the stage left it.
    #[serde(default)]
    pub outputs: std::collections::BTreeMap<String, String>,
}

/// sha256 of each file in `outputs`, by its path relative to `dir`; for a folder, of every file
/// in it (sorted). `None` when one is missing or unreadable.
fn hash_outputs(
    dir: &Path,
    outputs: &[PathBuf],
) -> Option<std::collections::BTreeMap<String, String>> {
    let mut m = std::collections::BTreeMap::new();
    for o in outputs {
        let files: Vec<PathBuf> = if o.is_dir() {
            let mut v: Vec<PathBuf> = std::fs::read_dir(o)
                .ok()?
                .flatten()
                .map(|e| e.path())
                .filter(|p| p.is_file())
                .collect();
            v.sort();
            v
        } else {
            vec![o.clone()]
        };
        for f in files {
            let rel = f
                .strip_prefix(dir)
                .unwrap_or(&f)
                .to_string_lossy()
                .to_string();
            m.insert(rel, crate::io::sha256_file(&f)?);
        }
    }
    Some(m)
}

/// `run.json`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RunRecord {
    pub recipe: String,
    pub stages: Vec<StageRecord>,
    pub pass: bool,
}

/// Options of a pipeline run (from the CLI).
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Baseline for the MTF regression (skipped when the file does not exist).
    pub baseline: PathBuf,
    pub tolerance: f64,
    /// Re-run every stage.
    pub force: bool,
    /// `--pdk DIR` (overrides the recipe's `layout.pdk_dir`; see [`crate::pdk::resolve`]).
    pub pdk_dir: Option<PathBuf>,
    /// `--library NAME` (overrides the recipe's `layout.library`).
    pub library: Option<String>,
}

/// sha256 over `(name, content)` of each file (a missing file hashes as its name only).
pub fn hash_inputs(files: &[PathBuf], extra: &str) -> String {
    let mut h = Sha256::new();
    h.update(extra.as_bytes());
    for f in files {
        h.update(f.to_string_lossy().as_bytes());
        h.update([0u8]);
        if let Ok(bytes) = std::fs::read(f) {
            h.update((bytes.len() as u64).to_le_bytes());
            h.update(&bytes);
        }
    }
    h.finalize().iter().map(|b| format!("{b:02x}")).collect()
}

fn previous(dir: &Path) -> RunRecord {
    crate::io::read_text(dir.join(names::RUN_JSON))
        .ok()
        .and_then(|t| serde_json::from_str(&t).ok())
        .unwrap_or_default()
}

/// Run the pipeline; `progress(stage)` gives each stage its bar.
pub fn run(
    recipe: &LoadedRecipe,
    dir: &Path,
    opts: &RunOptions,
    progress: &dyn Fn(&str, u64) -> Progress,
) -> Result<RunRecord> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let prev = previous(dir);
    // One PDK for every stage, resolved once; its identity (the library's and the rules'
    // sha256, taken when they were read) stands for both files in every stage's input hash, so
    // a different PDK re-runs the stages, built in or not, and neither file is read again.
    let pdk = recipe.resolve_pdk(opts.pdk_dir.clone(), opts.library.clone())?;
    // The program is an input too: a metafab built from other code (other physics, other
    // defaults) re-runs every stage rather than trust what an older one wrote.
    let exe_id = std::env::current_exe()
        .ok()
        .and_then(|p| crate::io::sha256_file(&p))
        .unwrap_or_else(|| env!("CARGO_PKG_VERSION").to_string());
    let pdk_id = format!(
        "pdk {} {} metafab {exe_id}",
        pdk.library_sha256, pdk.rules_sha256
    );
    let recipe_file = recipe.path.clone();
    let f = |n: &str| dir.join(n);
    let (sys, r) = (&recipe.recipe.system, &recipe.recipe);
    let origin = recipe.origin();
    let stages: Vec<(&str, Vec<PathBuf>, Vec<PathBuf>, String)> = vec![
        (
            "design",
            vec![recipe_file.clone()],
            vec![f(names::DESIGN_JSON)],
            format!("metafab {exe_id}"),
        ),
        (
            "layout",
            vec![recipe_file.clone(), f(names::DESIGN_JSON)],
            vec![
                f(names::METASURFACE_GDS),
                f(names::APERTURE_GDS),
                f(names::LAYOUT_JSON),
            ],
            pdk_id.clone(),
        ),
        (
            "verify",
            vec![
                recipe_file.clone(),
                f(names::DESIGN_JSON),
                f(names::METASURFACE_GDS),
                f(names::APERTURE_GDS),
            ],
            vec![
                f(names::DRC_JSON),
                f(names::PHASE_JSON),
                f(names::VERIFY_MD),
            ],
            pdk_id.clone(),
        ),
        (
            "backsim",
            vec![
                recipe_file.clone(),
                f(names::DESIGN_JSON),
                f(names::METASURFACE_GDS),
            ],
            // The report and the PSF data (not the folder: compare-mtf writes into it).
            vec![f("backsim/mtf.json"), f("backsim/psf")],
            pdk_id.clone(),
        ),
        (
            "render",
            vec![recipe_file.clone(), f("backsim/mtf.json")],
            ["capture.png", "capture.npy", "render.json"]
                .iter()
                .map(|n| f(&format!("render/{}/{n}", crate::render::stage::SCENE)))
                .collect(),
            format!("metafab {exe_id}"),
        ),
        (
            "predict",
            vec![recipe_file.clone(), f("backsim/mtf.json")],
            vec![f("predict/quality.json")],
            format!("metafab {exe_id}"),
        ),
    ];
    let mut record = RunRecord {
        recipe: recipe.path.display().to_string(),
        stages: Vec::new(),
        pass: true,
    };
    for (name, inputs, outputs, extra) in stages {
        let hash = hash_inputs(&inputs, extra.as_str());
        let old = prev.stages.iter().find(|s| s.stage == name);
        let unchanged = !opts.force
            && old.is_some_and(|s| {
                s.inputs_sha256 == hash
                    && !s.outputs.is_empty()
                    && hash_outputs(dir, &outputs).is_some_and(|now| now == s.outputs)
            });
        if unchanged {
            let mut s = old.expect("checked").clone();
            s.ran = false;
            s.seconds = 0.0;
            record.pass &= s.pass;
            record.stages.push(s);
            continue;
        }
        let t = Instant::now();
        let (summary, pass) = match name {
            "design" => {
                let p = progress("design", r.design.optimiser.max_iterations as u64);
                let r = crate::design::run(sys, &r.design, &origin, dir, &p)?;
                p.finish();
                let worst = r.fields.iter().map(|f| f.rms_spot_um).fold(0.0, f64::max);
                (
                    format!(
                        "max RMS spot {worst:.3} um (Airy {:.3} um)",
                        r.airy_radius_um
                    ),
                    true,
                )
            }
            "layout" => {
                let p = progress("layout", 1);
                let r = crate::layout::run(
                    sys,
                    &r.layout,
                    &origin,
                    &pdk,
                    &crate::layout::LayoutInputs {
                        out_dir: dir.to_path_buf(),
                        design: None,
                        timestamp: None,
                    },
                    &p,
                )?;
                p.finish();
                (
                    format!("{} posts ({} hierarchy)", r.posts, r.hierarchy),
                    true,
                )
            }
            "verify" => {
                let p = progress("verify", 6);
                let s = sys;
                let out = crate::verify::run(
                    &crate::verify::VerifyInputs {
                        pdk: &pdk,
                        metasurface_diameter_um: s.metasurface.diameter_um,
                        aperture_diameter_um: s.aperture.diameter_um,
                        dir: dir.to_path_buf(),
                        use_local_angle: r.layout.use_local_angle,
                        owner: Some(crate::design::file::DesignOwner::of(origin.name, s)),
                        stack: Some(crate::straylight::StackSpec { system: s.clone() }),
                    },
                    &crate::verify::VerifyOptions::default(),
                    &p,
                )?;
                p.finish();
                let failed = out.drc.violations.iter().filter(|e| e.count > 0).count();
                (
                    format!(
                        "{} posts checked, {} rules failed{}",
                        out.drc.posts_checked,
                        failed,
                        out.phase.as_ref().map_or(String::new(), |ph| format!(
                            ", phase RMS {:.3} rad",
                            ph.rms_rad
                        ))
                    ),
                    out.drc.pass,
                )
            }
            "predict" => {
                let p = progress("predict", 0);
                let q = crate::restore::predict::stage(sys, dir, &p)?;
                p.finish();
                match q {
                    None => (
                        "skipped: the bank cannot place a scene (fewer than two fields, or chief-ray heights that do not rise)".to_string(),
                        true,
                    ),
                    Some(q) => {
                        let best = |scene: &str| {
                            q.scenes
                                .iter()
                                .find(|s| s.scene == scene)
                                .map(|s| {
                                    let b = s
                                        .methods
                                        .iter()
                                        .max_by(|a, b| a.quality.psnr_db.total_cmp(&b.quality.psnr_db));
                                    format!(
                                        "{scene} PSNR {:.1} dB -> {:.1} dB ({})",
                                        s.capture.psnr_db,
                                        b.map_or(f64::NAN, |m| m.quality.psnr_db),
                                        b.map_or("-", |m| m.method.as_str())
                                    )
                                })
                                .unwrap_or_default()
                        };
                        (
                            format!(
                                "{} scenes x {} methods; {}",
                                q.scenes.len(),
                                q.scenes.first().map_or(0, |s| s.methods.len()),
                                best("builtin:bars")
                            ),
                            true,
                        )
                    }
                }
            }
            "render" => {
                let p = progress("render", 0);
                let c = crate::render::stage::run(sys, dir, &p)?;
                p.finish();
                match c {
                    None => (
                        "skipped: the bank cannot place a scene (fewer than two fields, or chief-ray heights that do not rise)".to_string(),
                        true,
                    ),
                    Some(c) => {
                        let r = &c.report;
                        let closure = r
                            .power_budget
                            .closure
                            .iter()
                            .fold(0.0f64, |a, &b| a.max(b.abs()));
                        (
                            format!(
                                "{}: {} x {} px, {:?}, {} wavelengths, estimated error {:.4} +- {:.4}, power closure {:.1e}",
                                crate::render::stage::SCENE,
                                r.pixels,
                                r.pixels,
                                r.method,
                                r.wavelengths_used.len(),
                                r.estimated_error.unwrap_or(f64::NAN),
                                r.estimated_error_se.unwrap_or(f64::NAN),
                                closure
                            ),
                            true,
                        )
                    }
                }
            }
            _ => {
                let p = progress("backsim", 1);
                let r = crate::backsim::stage(sys, &r.backsim, &origin, dir, Some(&pdk), &p)?;
                p.finish();
                let first = r.fields.first().map_or(0.0, |f| f.wavelength_nm);
                let effs: Vec<f64> = r
                    .fields
                    .iter()
                    .filter(|f| f.wavelength_nm == first)
                    .map(|f| f.efficiency)
                    .collect();
                let (lo, hi) = effs
                    .iter()
                    .fold((f64::INFINITY, 0.0f64), |(l, h), &e| (l.min(e), h.max(e)));
                (
                    format!(
                        "{} cases; at {first:.0} nm efficiency {:.1}-{:.1} %, USAF G8E3 {:.1}/{:.1} %",
                        r.fields.len(),
                        100.0 * lo,
                        100.0 * hi,
                        100.0 * r.usaf.contrast_vertical,
                        100.0 * r.usaf.contrast_horizontal
                    ),
                    r.usaf.pass,
                )
            }
        };
        record.pass &= pass;
        record.stages.push(StageRecord {
            stage: name.into(),
            inputs_sha256: hash,
            ran: true,
            seconds: t.elapsed().as_secs_f64(),
            summary,
            pass,
            outputs: hash_outputs(dir, &outputs).unwrap_or_default(),
        });
        crate::io::write_json(dir.join(names::RUN_JSON), &record)?;
    }
    // The regression (always: cheap).
    let t = Instant::now();
    let new = dir.join("backsim/mtf.json");
    let (summary, pass) = if opts.baseline.is_file() {
        match crate::regress::run(&opts.baseline, &new, opts.tolerance, &dir.join("backsim")) {
            Ok(c) => (
                format!("worst |dMTF| {:.4} <= {}", c.worst, c.tolerance),
                true,
            ),
            Err(Error::CheckFailed(m)) => (m, false),
            Err(e) => return Err(e),
        }
    } else {
        (
            format!("no baseline at {}: skipped", opts.baseline.display()),
            true,
        )
    };
    record.pass &= pass;
    record.stages.push(StageRecord {
        stage: "compare-mtf".into(),
        inputs_sha256: hash_inputs(&[opts.baseline.clone(), new], ""),
        ran: true,
        seconds: t.elapsed().as_secs_f64(),
        summary,
        pass,
        outputs: Default::default(),
    });
    crate::io::write_json(dir.join(names::RUN_JSON), &record)?;
    // The datasheet of the folder, from the files just written (it runs no stage).
    crate::report::write(
        dir,
        &crate::report::ReportOptions {
            recipe: Some(recipe.path.clone()),
            ..Default::default()
        },
    )?;
    Ok(record)
}
