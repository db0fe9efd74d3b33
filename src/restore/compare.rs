//! `metafab compare-quality BASELINE NEW`: every figure of every (scene, method) of a baseline
//! `quality.json` against a new one. A figure regresses when it is worse than the baseline's
//! by more than the relative tolerance T: PSNR, SSIM, contrast and MTF50 below
//! baseline x (1 - T), Delta E above baseline x (1 + T); a scene or method of the baseline
//! missing from the new file, or a figure the baseline has and the new one lacks, is a
//! regression too. Figures the baseline lacks are not compared.

use super::predict::QualityReport;
use super::quality::Quality;
use crate::error::{Error, Result};
use serde::Serialize;
use std::path::Path;

/// One compared figure.
#[derive(Debug, Clone, Serialize)]
pub struct Figure {
    pub scene: String,
    pub method: String,
    pub figure: String,
    pub baseline: f64,
    pub new: Option<f64>,
    pub regressed: bool,
}

/// `compare_quality.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    pub tolerance: f64,
    pub figures: Vec<Figure>,
    pub regressions: usize,
}

fn load(path: &Path) -> Result<QualityReport> {
    let text = crate::io::read_text(path)?;
    serde_json::from_str(&text).map_err(|e| {
        Error::input(
            path,
            format!("line {}", e.line()),
            format!("{e} (allowed: a quality.json written by metafab predict)"),
        )
    })
}

/// The figures of a quality record, named; higher is better unless `false`.
fn figures(q: &Quality) -> Vec<(String, Option<f64>, bool)> {
    let mut v = vec![
        ("psnr_db".to_string(), Some(q.psnr_db), true),
        ("ssim".to_string(), Some(q.ssim), true),
    ];
    let names = ["R", "G", "B"];
    for (label, c) in [
        ("contrast_centre", q.contrast_centre),
        ("contrast_edge", q.contrast_edge),
    ] {
        for k in 0..3 {
            v.push((format!("{label}_{}", names[k]), c.map(|c| c[k]), true));
        }
    }
    v.push((
        "mtf50_edge_cycles_per_mm".into(),
        q.mtf50_edge_cycles_per_mm,
        true,
    ));
    v.push((
        "mtf50_star_cycles_per_mm".into(),
        q.mtf50_star_cycles_per_mm,
        true,
    ));
    v.push((
        "mtf_edge_half_nyquist".into(),
        q.mtf_edge_half_nyquist,
        true,
    ));
    v.push(("delta_e00".into(), q.delta_e00, false));
    v
}

/// Compare `new` against `baseline` with relative tolerance `tolerance`.
pub fn compare(baseline: &Path, new: &Path, tolerance: f64) -> Result<Comparison> {
    if !(tolerance.is_finite() && (0.0..1.0).contains(&tolerance)) {
        return Err(Error::input(
            "--tolerance",
            tolerance.to_string(),
            "allowed: a relative tolerance from 0 to below 1",
        ));
    }
    let (b, n) = (load(baseline)?, load(new)?);
    let mut out = Vec::new();
    for bs in &b.scenes {
        let ns = n.scenes.iter().find(|s| s.scene == bs.scene);
        let rows = std::iter::once(("capture".to_string(), &bs.capture))
            .chain(bs.methods.iter().map(|m| (m.method.clone(), &m.quality)));
        for (method, bq) in rows {
            let nq = ns.and_then(|s| {
                if method == "capture" {
                    Some(&s.capture)
                } else {
                    s.methods
                        .iter()
                        .find(|m| m.method == method)
                        .map(|m| &m.quality)
                }
            });
            let nf = nq.map(figures);
            for (i, (name, bv, higher)) in figures(bq).into_iter().enumerate() {
                let Some(bv) = bv else { continue };
                let nv = nf.as_ref().and_then(|f| f[i].1);
                let regressed = match nv {
                    None => true,
                    Some(v) if !v.is_finite() => true,
                    Some(v) => {
                        if higher {
                            v < bv - tolerance * bv.abs()
                        } else {
                            v > bv + tolerance * bv.abs()
                        }
                    }
                };
                out.push(Figure {
                    scene: bs.scene.clone(),
                    method: method.clone(),
                    figure: name,
                    baseline: bv,
                    new: nv,
                    regressed,
                });
            }
        }
    }
    let regressions = out.iter().filter(|f| f.regressed).count();
    Ok(Comparison {
        tolerance,
        figures: out,
        regressions,
    })
}
