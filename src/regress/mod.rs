//! MTF regression: compare a new back-simulation (`mtf.json`) against a stored baseline, per
//! field and wavelength: the largest absolute MTF difference (tangential and sagittal, the new
//! curve interpolated at the baseline's frequencies), and the changes of the Strehl without
//! post loss and of the efficiency. Baselines written before the Strehls were renamed
//! (`strehl`, `strehl_aperture`) are read through serde aliases. A case missing from the new
//! report, or one the baseline lacks, is a failure; a report with no cases, an empty or
//! non-finite curve, or a null Strehl is refused on reading.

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
    /// Change of `strehl_excl_post_loss` (the Strehl without post loss; `strehl` in older
    /// reports).
    #[serde(alias = "strehl_change")]
    pub strehl_excl_post_loss_change: f64,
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
    /// Cases of the new report the baseline lacks (a field or wavelength added since).
    #[serde(default)]
    pub extra: Vec<String>,
    pub worst: f64,
    pub pass: bool,
}

/// What the comparison reads of each case, with nulls allowed so that a NaN that serde wrote
/// as `null` is named by its field rather than by a line of the file.
#[derive(Deserialize)]
struct CaseValues {
    angle_deg: Option<f64>,
    wavelength_nm: Option<f64>,
    #[serde(alias = "strehl")]
    strehl_excl_post_loss: Option<f64>,
    efficiency: Option<f64>,
    mtf_tangential: Vec<[Option<f64>; 2]>,
    mtf_sagittal: Vec<[Option<f64>; 2]>,
}

#[derive(Deserialize)]
struct ReportValues {
    fields: Vec<CaseValues>,
}

/// Read a report and check what the comparison relies on: at least one case; per case a finite
/// angle and wavelength not repeated by another case, finite Strehl and efficiency, and both
/// MTF curves non-empty with finite points.
pub fn load(path: &Path) -> Result<BacksimReport> {
    let text = crate::io::read_text(path)?;
    let syntax =
        |e: serde_json::Error| Error::input(path, format!("line {}", e.line()), e.to_string());
    // A file whose `fields` do not even have this shape gets the typed parse's error below.
    if let Ok(v) = serde_json::from_str::<ReportValues>(&text) {
        check_cases(path, &v.fields)?;
    }
    serde_json::from_str(&text).map_err(syntax)
}

fn check_cases(path: &Path, fields: &[CaseValues]) -> Result<()> {
    if fields.is_empty() {
        return Err(Error::input(
            path,
            "fields",
            "no cases (allowed: at least one field and wavelength)",
        ));
    }
    let finite = |v: Option<f64>| v.filter(|x| x.is_finite());
    let mut seen: Vec<(f64, f64)> = Vec::with_capacity(fields.len());
    for (i, f) in fields.iter().enumerate() {
        let (Some(angle), Some(wl)) = (finite(f.angle_deg), finite(f.wavelength_nm)) else {
            return Err(Error::input(
                path,
                format!("fields[{i}]"),
                "angle_deg and wavelength_nm must be finite numbers",
            ));
        };
        let case = format!("{angle} deg {wl} nm");
        if let Some(j) = seen.iter().position(|&(a, w)| same_case(a, w, angle, wl)) {
            return Err(Error::input(
                path,
                format!("fields[{i}]"),
                format!("{case} repeats fields[{j}] (allowed: each field and wavelength once)"),
            ));
        }
        seen.push((angle, wl));
        for (key, v) in [
            ("strehl_excl_post_loss", f.strehl_excl_post_loss),
            ("efficiency", f.efficiency),
        ] {
            if finite(v).is_none() {
                let shown = v.map_or("null".to_string(), |x| x.to_string());
                return Err(Error::input(
                    path,
                    format!("fields[{i}].{key}"),
                    format!("{shown} at {case} (allowed: a finite number; null is how a NaN is written)"),
                ));
            }
        }
        for (key, curve) in [
            ("mtf_tangential", &f.mtf_tangential),
            ("mtf_sagittal", &f.mtf_sagittal),
        ] {
            let bad = if curve.is_empty() {
                Some("is empty".to_string())
            } else {
                curve
                    .iter()
                    .position(|p| p.iter().any(|&x| finite(x).is_none()))
                    .map(|k| format!("has a null or non-finite point [{k}]"))
            };
            if let Some(what) = bad {
                return Err(Error::input(
                    path,
                    format!("fields[{i}].{key}"),
                    format!("{what} at {case} (allowed: a non-empty curve of finite [cycles_per_mm, value] points)"),
                ));
            }
        }
    }
    Ok(())
}

/// Two cases are the same field and wavelength.
fn same_case(angle_a: f64, wl_a: f64, angle_b: f64, wl_b: f64) -> bool {
    (angle_a - angle_b).abs() < 1e-9 && (wl_a - wl_b).abs() < 1e-6
}

/// Refuse a tolerance that would pass anything (`inf`, `NaN`) or nothing (negative).
pub fn check_tolerance(tolerance: f64) -> Result<()> {
    if tolerance.is_finite() && tolerance >= 0.0 {
        Ok(())
    } else {
        Err(Error::input(
            "--tolerance",
            "tolerance",
            format!("{tolerance} is not allowed (allowed: a finite number >= 0, the largest absolute MTF difference)"),
        ))
    }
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
    let label = |f: &crate::backsim::report::FieldResult| {
        format!("{} deg {} nm", f.angle_deg, f.wavelength_nm)
    };
    let extra: Vec<String> = new
        .fields
        .iter()
        .filter(|n| {
            !base
                .fields
                .iter()
                .any(|b| same_case(b.angle_deg, b.wavelength_nm, n.angle_deg, n.wavelength_nm))
        })
        .map(label)
        .collect();
    for b in &base.fields {
        let Some(n) = new
            .fields
            .iter()
            .find(|n| same_case(n.angle_deg, n.wavelength_nm, b.angle_deg, b.wavelength_nm))
        else {
            missing.push(label(b));
            continue;
        };
        let t = max_diff(&b.mtf_tangential, &n.mtf_tangential);
        let s = max_diff(&b.mtf_sagittal, &n.mtf_sagittal);
        cases.push(CaseDiff {
            angle_deg: b.angle_deg,
            wavelength_nm: b.wavelength_nm,
            max_mtf_diff_tangential: t,
            max_mtf_diff_sagittal: s,
            strehl_excl_post_loss_change: n.strehl_excl_post_loss - b.strehl_excl_post_loss,
            efficiency_change: n.efficiency - b.efficiency,
            pass: t <= tolerance && s <= tolerance,
        });
    }
    let worst = cases
        .iter()
        .map(|c| c.max_mtf_diff_tangential.max(c.max_mtf_diff_sagittal))
        .fold(0.0, f64::max);
    let pass = missing.is_empty() && extra.is_empty() && cases.iter().all(|c| c.pass);
    Comparison {
        baseline: String::new(),
        new: String::new(),
        tolerance,
        definition: "max over frequency of |MTF_new - MTF_baseline| (new interpolated at the baseline's frequencies), tangential and sagittal, per field and wavelength; pass when both <= tolerance for every baseline case and both reports have the same cases".into(),
        cases,
        missing,
        extra,
        worst,
        pass,
    }
}

/// Compare two files, write `out/compare_mtf.json` and the plot, and return the comparison;
/// a failed comparison is returned as [`Error::CheckFailed`] after the files are written.
pub fn run(baseline: &Path, new: &Path, tolerance: f64, out: &Path) -> Result<Comparison> {
    check_tolerance(tolerance)?;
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
        let list = |what: &str, cases: &[String]| {
            if cases.is_empty() {
                String::new()
            } else {
                format!(", {what}: {}", cases.join(", "))
            }
        };
        let head = if c.cases.iter().all(|k| k.pass) {
            "MTF comparison failed, the cases differ"
        } else {
            "MTF regressed past tolerance"
        };
        return Err(Error::CheckFailed(format!(
            "{head}: worst difference {:.4} (tolerance {tolerance}){}{}",
            c.worst,
            list("missing from the new report", &c.missing),
            list("not in the baseline", &c.extra),
        )));
    }
    Ok(c)
}
