//! The sensitivity charts (each figure against each error, one series per field, the
//! one-at-a-time sweep over the Monte Carlo's scatter) and the yield against the spec.

use super::report::{CaseFigures, ToleranceReport, ERRORS};
use crate::error::Result;
use crate::plot::{line_chart, Series};
use std::path::{Path, PathBuf};

/// The figures charted: (file tag, axis label, value).
type Figure = (&'static str, String, Box<dyn Fn(&CaseFigures) -> f64>);

fn charted(r: &ToleranceReport) -> Vec<Figure> {
    let k = r.spec_index;
    let f = r.frequencies_cyc_per_mm[k];
    vec![
        (
            "mtf_spec",
            format!("MTF at {f} cycles/mm (lower of x, y)"),
            Box::new(move |c: &CaseFigures| c.mtf_min(k)),
        ),
        (
            "strehl",
            "Strehl (post loss included)".into(),
            Box::new(|c: &CaseFigures| c.strehl),
        ),
        (
            "efficiency",
            "focusing efficiency".into(),
            Box::new(|c: &CaseFigures| c.efficiency),
        ),
    ]
}

/// Write every chart into `dir`; the files written.
pub fn write(r: &ToleranceReport, dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for (tag, label, value) in charted(r) {
        for (error, elabel) in ERRORS {
            let mut series = Vec::new();
            for (fi, nc) in r.nominal.iter().enumerate() {
                let pts = r
                    .samples
                    .iter()
                    .map(|s| (s.error(error), value(&s.cases[fi])))
                    .collect();
                series.push(Series::points(
                    format!("{} deg, Monte Carlo", nc.field_deg),
                    pts,
                ));
            }
            if let Some(t) = r.tolerances.iter().find(|t| t.error == error) {
                if tag == "mtf_spec" {
                    series.push(Series::line(
                        "every field's lowest, this error alone",
                        t.points.iter().map(|p| (p[0], p[1])).collect(),
                    ));
                } else {
                    let per = if tag == "strehl" {
                        &t.strehl
                    } else {
                        &t.efficiency
                    };
                    for (fi, nc) in r.nominal.iter().enumerate() {
                        series.push(Series::line(
                            format!("{} deg, this error alone", nc.field_deg),
                            t.points
                                .iter()
                                .zip(per)
                                .map(|(p, s)| (p[0], s[fi]))
                                .collect(),
                        ));
                    }
                }
            }
            if tag == "mtf_spec" {
                let xs: Vec<f64> = r.samples.iter().map(|s| s.error(error)).collect();
                let (lo, hi) = xs
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                        (a.min(x), b.max(x))
                    });
                if lo.is_finite() && hi.is_finite() {
                    series.push(Series::dashed(
                        "spec",
                        vec![(lo, r.options.spec.min_mtf), (hi, r.options.spec.min_mtf)],
                    ));
                }
            }
            files.extend(line_chart(
                dir.join(format!("sensitivity_{tag}_{error}")),
                &format!("{label} against {elabel}"),
                elabel,
                &label,
                &series,
            )?);
        }
    }
    files.extend(line_chart(
        dir.join("yield_curve"),
        &format!(
            "Yield against the spec's threshold at {} cycles/mm ({} samples)",
            r.frequencies_cyc_per_mm[r.spec_index], r.yield_.samples
        ),
        "required MTF at every field, both directions",
        "yield",
        &[Series::line(
            "Monte Carlo",
            r.yield_curve.iter().map(|p| (p[0], p[1])).collect(),
        )],
    )?);
    Ok(files)
}
