//! MTF regression (`compare-mtf`) against exact answers: a report compared with itself differs
//! by exactly 0; a known change of either curve (tangential or sagittal alone), of Strehl or of
//! efficiency is reported with its exact size and decides pass or fail at the tolerance; a
//! new curve on other frequencies is interpolated linearly (exact for a linear curve); a case
//! missing from the new report fails.

use metafab::backsim::report::BacksimReport;
use metafab::regress::{compare, load};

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
        assert_eq!(k.strehl_change, 0.0);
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
    n.fields[2].strehl -= 0.125;
    n.fields[2].efficiency += 0.0625;
    let c = compare(&b, &n, 0.02);
    assert!((c.cases[2].strehl_change + 0.125).abs() < 1e-12);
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
