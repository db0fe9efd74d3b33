//! MTF regression: compare a new back-simulation (`mtf.json`) against a stored baseline, per
//! field and wavelength: the largest absolute MTF difference (tangential and sagittal, the new
//! curve interpolated at the baseline's frequencies), and the changes of Strehl and
//! efficiency. A case missing from the new report is a failure.

use crate::backsim::report::BacksimReport;
use crate::error::{Error, Result};
use crate::plot::{line_chart, Series};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// One case compared.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CaseDiff {
    pub angle_deg: f64,
    pub wavelength_nm: f64,
    /// max |MTF_new - MTF_base| over frequency, tangential.
    pub max_mtf_diff_tangential: f64,
    pub max_mtf_diff_sagittal: f64,
    pub strehl_change: f64,
    pub efficiency_change: f64,
    pub pass: bool,
}

/// The comparison.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    pub baseline: String,
    pub new: String,
    pub tolerance: f64,
    pub definition: String,
    pub cases: Vec<CaseDiff>,
    /// Cases of the baseline the new report lacks.
    pub missing: Vec<String>,
    pub worst: f64,
    pub pass: bool,
}

/// Read a report.
pub fn load(path: &Path) -> Result<BacksimReport> {
    let text = crate::io::read_text(path)?;
    serde_json::from_str(&text)
        .map_err(|e| Error::input(path, format!("line {}", e.line()), e.to_string()))
}

/// Linear interpolation of a curve at `v` (0 beyond its end).
fn interp(curve: &[[f64; 2]], v: f64) -> f64 {
    if curve.is_empty() {
        return 0.0;
    }
    if v <= curve[0][0] {
        return curve[0][1];
    }
    for w in curve.windows(2) {
        if v <= w[1][0] {
            // (1 - t) a + t b: exact at both nodes, so a curve compared with itself
            // differs by exactly 0.
            let t = (v - w[0][0]) / (w[1][0] - w[0][0]);
            return (1.0 - t) * w[0][1] + t * w[1][1];
        }
    }
    0.0
}

fn max_diff(base: &[[f64; 2]], new: &[[f64; 2]]) -> f64 {
    base.iter()
        .map(|&[v, m]| (interp(new, v) - m).abs())
        .fold(0.0, f64::max)
}

/// Compare `new` against `base`.
pub fn compare(base: &BacksimReport, new: &BacksimReport, tolerance: f64) -> Comparison {
    let mut cases = Vec::new();
    let mut missing = Vec::new();
    for b in &base.fields {
        let Some(n) = new.fields.iter().find(|n| {
            (n.angle_deg - b.angle_deg).abs() < 1e-9
                && (n.wavelength_nm - b.wavelength_nm).abs() < 1e-6
        }) else {
            missing.push(format!("{} deg {} nm", b.angle_deg, b.wavelength_nm));
            continue;
        };
        let t = max_diff(&b.mtf_tangential, &n.mtf_tangential);
        let s = max_diff(&b.mtf_sagittal, &n.mtf_sagittal);
        cases.push(CaseDiff {
            angle_deg: b.angle_deg,
            wavelength_nm: b.wavelength_nm,
            max_mtf_diff_tangential: t,
            max_mtf_diff_sagittal: s,
            strehl_change: n.strehl - b.strehl,
            efficiency_change: n.efficiency - b.efficiency,
            pass: t <= tolerance && s <= tolerance,
        });
    }
    let worst = cases
        .iter()
        .map(|c| c.max_mtf_diff_tangential.max(c.max_mtf_diff_sagittal))
        .fold(0.0, f64::max);
    let pass = missing.is_empty() && cases.iter().all(|c| c.pass);
    Comparison {
        baseline: String::new(),
        new: String::new(),
        tolerance,
        definition: "max over frequency of |MTF_new - MTF_baseline| (new interpolated at the baseline's frequencies), tangential and sagittal, per field and wavelength; pass when both <= tolerance for every baseline case".into(),
        cases,
        missing,
        worst,
        pass,
    }
}

/// Compare two files, write `out/compare_mtf.json` and the plot, and return the comparison;
/// a failed comparison is returned as [`Error::CheckFailed`] after the files are written.
pub fn run(baseline: &Path, new: &Path, tolerance: f64, out: &Path) -> Result<Comparison> {
    let b = load(baseline)?;
    let n = load(new)?;
    let mut c = compare(&b, &n, tolerance);
    c.baseline = baseline.display().to_string();
    c.new = new.display().to_string();
    crate::io::write_json(out.join("compare_mtf.json"), &c)?;
    let mut series = Vec::new();
    let mut wls: Vec<f64> = c.cases.iter().map(|k| k.wavelength_nm).collect();
    wls.sort_by(f64::total_cmp);
    wls.dedup();
    for wl in wls {
        series.push(Series::line(
            format!("{wl:.0} nm"),
            c.cases
                .iter()
                .filter(|k| k.wavelength_nm == wl)
                .map(|k| {
                    (
                        k.angle_deg,
                        k.max_mtf_diff_tangential.max(k.max_mtf_diff_sagittal),
                    )
                })
                .collect(),
        ));
    }
    let (lo, hi) = (0.0, c.cases.iter().map(|k| k.angle_deg).fold(0.0, f64::max));
    series.push(Series::dashed(
        "tolerance",
        vec![(lo, tolerance), (hi, tolerance)],
    ));
    line_chart(
        out.join("compare_mtf"),
        "MTF regression: max |MTF_new - MTF_baseline| per field",
        "field angle in air (deg)",
        "max |dMTF|",
        &series,
    )?;
    if !c.pass {
        return Err(Error::CheckFailed(format!(
            "MTF regressed past tolerance {tolerance}: worst difference {:.4}{}",
            c.worst,
            if c.missing.is_empty() {
                String::new()
            } else {
                format!(", missing cases: {}", c.missing.join(", "))
            }
        )));
    }
    Ok(c)
}
