//! MTF regression (`compare-mtf`) against exact answers: a report compared with itself differs
//! by exactly 0; a known change of either curve (tangential or sagittal alone), of Strehl or of
//! efficiency is reported with its exact size and decides pass or fail at the tolerance; a
//! new curve on other frequencies is interpolated linearly (exact for a linear curve); a case
//! missing from the new report, or only in it, fails; a negative or non-finite tolerance and a
//! report with no cases, an empty or non-finite curve, a null Strehl or a repeated case are
//! refused as input errors naming the file and the field.

use metafab::backsim::report::BacksimReport;
use metafab::regress::{compare, load};
use std::path::{Path, PathBuf};

fn baseline() -> BacksimReport {
    load(&crate::util::repo().join("reports/mtf_baseline.json")).expect("committed baseline")
}

/// Subtract `delta` from the MTF of one curve of case `k` at frequencies above 0.
fn lower(r: &mut BacksimReport, k: usize, sagittal: bool, delta: f64) {
    let f = &mut r.fields[k];
    let c = if sagittal {
        &mut f.mtf_sagittal
    } else {
        &mut f.mtf_tangential
    };
    for p in c.iter_mut().skip(1) {
        p[1] -= delta;
    }
}

#[test]
fn identical_reports_differ_by_exactly_zero() {
    let b = baseline();
    let c = compare(&b, &b, 0.0);
    assert!(c.pass && c.missing.is_empty());
    assert_eq!(c.cases.len(), b.fields.len());
    assert_eq!(c.worst, 0.0);
    for k in &c.cases {
        assert_eq!(k.max_mtf_diff_tangential, 0.0);
        assert_eq!(k.max_mtf_diff_sagittal, 0.0);
        assert_eq!(k.strehl_excl_post_loss_change, 0.0);
        assert_eq!(k.efficiency_change, 0.0);
    }
}

#[test]
fn a_change_of_either_curve_alone_is_measured_exactly_and_fails_past_tolerance() {
    let b = baseline();
    let k = b.fields.len() - 1;
    for sagittal in [false, true] {
        let mut n = b.clone();
        lower(&mut n, k, sagittal, 0.03);
        // Below the change: fail, naming the exact size on the right curve only.
        let c = compare(&b, &n, 0.02);
        assert!(
            !c.pass,
            "sagittal={sagittal}: a 0.03 drop must fail at 0.02"
        );
        let case = &c.cases[k];
        assert!(!case.pass);
        let (changed, other) = if sagittal {
            (case.max_mtf_diff_sagittal, case.max_mtf_diff_tangential)
        } else {
            (case.max_mtf_diff_tangential, case.max_mtf_diff_sagittal)
        };
        assert!((changed - 0.03).abs() < 1e-12, "{changed}");
        assert_eq!(other, 0.0);
        assert!((c.worst - 0.03).abs() < 1e-12);
        assert!(c.cases.iter().enumerate().all(|(i, x)| i == k || x.pass));
        // Above it: pass.
        assert!(compare(&b, &n, 0.031).pass);
    }
}

#[test]
fn strehl_and_efficiency_changes_are_signed_differences() {
    let b = baseline();
    let mut n = b.clone();
    n.fields[2].strehl_excl_post_loss -= 0.125;
    n.fields[2].efficiency += 0.0625;
    let c = compare(&b, &n, 0.02);
    assert!((c.cases[2].strehl_excl_post_loss_change + 0.125).abs() < 1e-12);
    assert!((c.cases[2].efficiency_change - 0.0625).abs() < 1e-12);
}

#[test]
fn a_curve_on_other_frequencies_is_interpolated_linearly() {
    // Baseline curve m(v) = 1 - v / 1000 on the baseline's frequencies; the new curve is the
    // same line sampled at every 30 cycles/mm up to beyond the last baseline frequency:
    // linear interpolation reproduces a line exactly, so the difference is 0 (to rounding).
    let mut b = baseline();
    b.fields.truncate(1);
    for p in b.fields[0].mtf_tangential.iter_mut() {
        p[1] = 1.0 - p[0] / 1000.0;
    }
    let vmax = b.fields[0].mtf_tangential.last().unwrap()[0];
    let mut n = b.clone();
    n.fields[0].mtf_tangential = (0..)
        .map(|i| 30.0 * i as f64)
        .take_while(|&v| v <= vmax + 30.0)
        .map(|v| [v, 1.0 - v / 1000.0])
        .collect();
    let c = compare(&b, &n, 1e-9);
    assert!(
        c.cases[0].max_mtf_diff_tangential < 1e-12,
        "{:?}",
        c.cases[0]
    );
    assert!(c.pass);
    // Shortened new curve: beyond its end it counts as 0, so the difference there is the
    // baseline's own value.
    n.fields[0].mtf_tangential.truncate(3); // 0, 30, 60 cycles/mm
    let c = compare(&b, &n, 0.02);
    let want = b.fields[0]
        .mtf_tangential
        .iter()
        .filter(|p| p[0] > 60.0)
        .map(|p| p[1].abs())
        .fold(0.0, f64::max);
    assert!((c.cases[0].max_mtf_diff_tangential - want).abs() < 1e-12);
    assert!(!c.pass);
}

#[test]
fn a_case_missing_from_the_new_report_fails() {
    let b = baseline();
    let mut n = b.clone();
    let gone = n.fields.remove(0);
    let c = compare(&b, &n, 1.0);
    assert!(!c.pass);
    assert_eq!(
        c.missing,
        vec![format!("{} deg {} nm", gone.angle_deg, gone.wavelength_nm)]
    );
    assert_eq!(c.cases.len(), b.fields.len() - 1);
}

/// Write `r` as `dir/name` the way backsim writes `mtf.json` (serde: a NaN becomes null).
fn write_report(dir: &Path, name: &str, r: &BacksimReport) -> PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, serde_json::to_string_pretty(r).unwrap()).unwrap();
    p
}

/// `compare-mtf BASE NEW ARGS` in `dir` (output into `dir/cmp`): exit code and stderr.
fn compare_mtf(dir: &Path, base: &Path, new: &Path, args: &[&str]) -> (Option<i32>, String) {
    let (b, n) = (base.to_str().unwrap(), new.to_str().unwrap());
    let mut all = vec!["--quiet", "compare-mtf", b, n, "--out", "cmp"];
    all.extend_from_slice(args);
    let out = crate::util::metafab(dir, &all);
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).trim().to_string(),
    )
}

/// `edit` of the baseline makes it refused, as the baseline and as the new file, with one
/// input-error line (exit 2) naming the file and `key`; nothing is written.
fn assert_report_refused(edit: impl FnOnce(&mut BacksimReport), key: &str, what: &str) {
    let dir = crate::util::tempdir();
    let good = crate::util::repo().join("reports/mtf_baseline.json");
    let mut r = baseline();
    edit(&mut r);
    let bad = write_report(dir.path(), "bad.json", &r);
    let m = load(&bad).expect_err("refused").to_string();
    assert!(
        m.starts_with(&format!("{}: {key}: ", bad.display())),
        "names the file and {key}: {m}"
    );
    assert!(m.contains(what), "{what}: {m}");
    for (b, n) in [(&bad, &good), (&good, &bad)] {
        let (code, err) = compare_mtf(dir.path(), b, n, &[]);
        assert_eq!(code, Some(2), "{err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(
            err.contains(&format!("{}: {key}: ", bad.display())),
            "{err}"
        );
    }
    assert!(!dir.path().join("cmp/compare_mtf.json").exists());
}

#[test]
fn a_tolerance_that_is_infinite_nan_or_negative_is_refused() {
    let dir = crate::util::tempdir();
    let b = crate::util::repo().join("reports/mtf_baseline.json");
    for t in ["--tolerance=inf", "--tolerance=NaN", "--tolerance=-0.01"] {
        let (code, err) = compare_mtf(dir.path(), &b, &b, &[t]);
        assert_eq!(code, Some(2), "{t}: {err}");
        assert_eq!(err.lines().count(), 1, "{err}");
        assert!(
            err.contains("--tolerance") && err.contains("allowed: a finite number >= 0"),
            "{t}: {err}"
        );
    }
    assert!(!dir.path().join("cmp/compare_mtf.json").exists());
    // The edges of the allowed range: 0 passes a report compared with itself.
    let (code, err) = compare_mtf(dir.path(), &b, &b, &["--tolerance", "0"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(metafab::regress::check_tolerance(0.0).is_ok());
    assert!(metafab::regress::check_tolerance(-0.0).is_ok());
    for t in [f64::INFINITY, f64::NEG_INFINITY, f64::NAN, -1e-300] {
        assert!(metafab::regress::check_tolerance(t).is_err(), "{t}");
    }
}

#[test]
fn a_report_with_no_fields_is_refused() {
    assert_report_refused(|r| r.fields.clear(), "fields", "no cases");
}

#[test]
fn a_report_with_an_empty_curve_is_refused_naming_the_field() {
    assert_report_refused(
        |r| r.fields[3].mtf_sagittal.clear(),
        "fields[3].mtf_sagittal",
        "is empty at 30 deg 532 nm",
    );
    assert_report_refused(
        |r| r.fields[0].mtf_tangential.clear(),
        "fields[0].mtf_tangential",
        "is empty at 0 deg 532 nm",
    );
}

#[test]
fn a_report_with_a_non_finite_curve_point_is_refused_naming_the_field() {
    assert_report_refused(
        |r| r.fields[1].mtf_tangential[5][1] = f64::NAN,
        "fields[1].mtf_tangential",
        "null or non-finite point [5] at 10 deg 532 nm",
    );
    assert_report_refused(
        |r| r.fields[1].mtf_sagittal[0][0] = f64::INFINITY,
        "fields[1].mtf_sagittal",
        "point [0]",
    );
}

#[test]
fn a_report_with_a_nan_strehl_written_as_null_is_refused_naming_the_field() {
    // serde writes a NaN Strehl as null; the typed report cannot hold it, and the error names
    // the field rather than a line.
    assert_report_refused(
        |r| r.fields[2].strehl_excl_post_loss = f64::NAN,
        "fields[2].strehl_excl_post_loss",
        "null at 20 deg 532 nm (allowed: a finite number",
    );
    assert_report_refused(
        |r| r.fields[4].efficiency = f64::INFINITY,
        "fields[4].efficiency",
        "null at 40 deg 532 nm",
    );
}

#[test]
fn a_report_with_a_repeated_case_is_refused() {
    assert_report_refused(
        |r| {
            let again = r.fields[0].clone();
            r.fields.push(again);
        },
        "fields[45]",
        "0 deg 532 nm repeats fields[0]",
    );
}

#[test]
fn cases_only_in_the_new_report_fail_the_comparison_and_are_listed() {
    let b = baseline();
    // An extra field at the design wavelength and an extra wavelength on axis.
    let mut n = b.clone();
    let mut field = n.fields[8].clone();
    field.angle_deg = 75.0;
    n.fields.push(field);
    let mut wl = n.fields[0].clone();
    wl.wavelength_nm = 700.0;
    n.fields.push(wl);
    let c = compare(&b, &n, 1.0);
    assert!(!c.pass);
    assert!(c.missing.is_empty());
    assert_eq!(c.extra, vec!["75 deg 532 nm", "0 deg 700 nm"]);
    assert_eq!(c.cases.len(), b.fields.len());
    assert!(c.cases.iter().all(|k| k.pass));
    // The other way round they are missing, and both fail the command with exit 3, listing
    // them, after the comparison is written.
    let back = compare(&n, &b, 1.0);
    assert_eq!(back.missing, c.extra);
    assert!(back.extra.is_empty() && !back.pass);
    let dir = crate::util::tempdir();
    let base = crate::util::repo().join("reports/mtf_baseline.json");
    let new = write_report(dir.path(), "new.json", &n);
    let (code, err) = compare_mtf(dir.path(), &base, &new, &["--tolerance", "1"]);
    assert_eq!(code, Some(3), "{err}");
    assert!(
        err.contains("the cases differ")
            && err.contains("not in the baseline: 75 deg 532 nm, 0 deg 700 nm"),
        "{err}"
    );
    let written: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("cmp/compare_mtf.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(written["extra"], serde_json::json!(c.extra));
    assert_eq!(written["pass"], serde_json::json!(false));
    let (code, err) = compare_mtf(dir.path(), &new, &base, &["--tolerance", "1"]);
    assert_eq!(code, Some(3), "{err}");
    assert!(
        err.contains("missing from the new report: 75 deg 532 nm, 0 deg 700 nm"),
        "{err}"
    );
    // A swapped case: one missing and one extra, both listed.
    let mut swapped = b.clone();
    swapped.fields[0].wavelength_nm = 700.0;
    let c = compare(&b, &swapped, 1.0);
    assert_eq!(
        (c.missing, c.extra),
        (
            vec!["0 deg 532 nm".to_string()],
            vec!["0 deg 700 nm".to_string()]
        )
    );
}

/// The Strehls were renamed to say which includes post loss (`strehl` ->
/// `strehl_excl_post_loss`, `strehl_aperture` -> `strehl_incl_post_loss`); a baseline written
/// before (the committed one, with its keys renamed back to the old names) is read with its
/// values under the new names, and a report written now carries only the new names.
#[test]
fn a_baseline_with_the_old_strehl_names_reads_into_the_new_ones() {
    let path = crate::util::repo().join("reports/mtf_baseline.json");
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.contains("\"strehl_excl_post_loss\"") && !text.contains("\"strehl\":"));
    let old_text = text
        .replace("\"strehl_excl_post_loss\":", "\"strehl\":")
        .replace("\"strehl_incl_post_loss\":", "\"strehl_aperture\":");
    let dir = crate::util::tempdir();
    let old_path = dir.path().join("old_baseline.json");
    std::fs::write(&old_path, &old_text).unwrap();
    let raw: serde_json::Value = serde_json::from_str(&old_text).unwrap();
    let b = load(&old_path).expect("old-format baseline");
    let old = raw["fields"].as_array().unwrap();
    assert!(old[0].get("strehl").is_some() && old[0].get("strehl_excl_post_loss").is_none());
    assert_eq!(old.len(), b.fields.len());
    for (o, f) in old.iter().zip(&b.fields) {
        assert_eq!(o["strehl"].as_f64(), Some(f.strehl_excl_post_loss));
        assert_eq!(o["strehl_aperture"].as_f64(), Some(f.strehl_incl_post_loss));
        assert!(f.strehl_incl_post_loss < f.strehl_excl_post_loss);
    }
    assert_eq!(
        serde_json::to_value(&b).unwrap(),
        serde_json::to_value(baseline()).unwrap()
    );
    let now = serde_json::to_value(&b).unwrap();
    let f = &now["fields"][0];
    assert!(f.get("strehl").is_none() && f.get("strehl_aperture").is_none());
    assert_eq!(
        f["strehl_excl_post_loss"].as_f64(),
        Some(b.fields[0].strehl_excl_post_loss)
    );
    // The definitions a report is written with say the same.
    let d = metafab::backsim::report::Definitions::default();
    assert!(d
        .strehl_excl_post_loss
        .contains("post loss (1 - |t|^2, power.post_loss) is NOT in this Strehl"));
    assert!(d
        .strehl_incl_post_loss
        .contains("post loss IS in this Strehl"));
}
