//! Settings chosen for a requested error: each fast method climbs a ladder of settings (finer
//! sector grids, more eigen-PSFs on a finer basis, finer polar sampling), rendering at each
//! rung with its error estimated by exact superposition at sampled pixels
//! ([`super::estimate`]), until the estimate plus twice its standard error is within the
//! tolerance. Wavelengths whose share of every channel is below a tenth of the tolerance are
//! left out, and the PSFs' support is cut where at most a tenth of the tolerance of each
//! window's power lies beyond (both counted in the power budget). Cheap rungs come first, so the render costs little more than the
//! setting it needs.

use super::{render, Capture, Method, RenderOptions};
use crate::error::{Error, Result};
use crate::progress::Progress;
use crate::render::bank::Bank;
use crate::render::scene::Scene;

/// Pixels sampled per estimate.
pub const SAMPLES: usize = 400;

/// The ladder of `method` starting from `base`.
pub fn ladder(base: &RenderOptions) -> Vec<RenderOptions> {
    let with = |f: &dyn Fn(&mut RenderOptions)| {
        let mut o = base.clone();
        f(&mut o);
        o
    };
    match base.method {
        Method::Exact => vec![base.clone()],
        Method::Blended | Method::Sectors => {
            [[4, 8], [7, 12], [10, 18], [14, 24], [20, 36], [28, 48]]
                .iter()
                .map(|g| {
                    with(&|o| {
                        o.n_theta = g[0];
                        o.n_phi = g[1];
                    })
                })
                .collect()
        }
        Method::LowRank => [
            (5, [14, 24]),
            (10, [14, 24]),
            (20, [14, 24]),
            (40, [20, 36]),
            (80, [28, 48]),
        ]
        .iter()
        .map(|&(r, b)| {
            with(&|o| {
                o.rank = r;
                o.basis_nodes = b;
            })
        })
        .collect(),
        Method::Ring => [1.0, 1.5, 2.0, 3.0, 4.0]
            .iter()
            .map(|&q| with(&|o| o.ring_q = q))
            .collect(),
    }
}

/// Render `scene` at the first rung of its method's ladder whose estimated error is within
/// `tol` (relative L2 against exact superposition).
pub fn render_within(
    bank: &Bank,
    scene: &Scene,
    base: &RenderOptions,
    tol: f64,
    progress: &Progress,
) -> Result<Capture> {
    if !(tol.is_finite() && tol > 0.0 && tol < 1.0) {
        return Err(Error::input(
            "--tolerance",
            tol.to_string(),
            "allowed: a relative L2 error between 0 and 1 (e.g. 0.01)",
        ));
    }
    let mut attempts = Vec::new();
    let rungs = ladder(base);
    let last = rungs.len() - 1;
    for (i, mut o) in rungs.into_iter().enumerate() {
        o.estimate_samples = o.estimate_samples.max(SAMPLES);
        o.drop_share = tol / 10.0;
        o.support_cut = tol / 10.0;
        let mut cap = render(bank, scene, &o, progress)?;
        let r = &cap.report;
        let (e, se) = (
            r.estimated_error.unwrap_or(0.0),
            r.estimated_error_se.unwrap_or(0.0),
        );
        attempts.push(serde_json::json!({
            "settings": r.method_settings,
            "estimated_error": e,
            "estimated_error_se": se,
            "seconds": r.seconds,
        }));
        if o.method == Method::Exact || e + 2.0 * se <= tol || i == last {
            if e + 2.0 * se > tol && o.method != Method::Exact {
                cap.report.warnings.push(format!(
                    "tolerance {tol} not met at the finest setting of {:?}: estimated {e:.4} +- {se:.4}; use --method exact or another method",
                    o.method
                ));
            }
            cap.report.tolerance = Some(tol);
            cap.report.seconds = attempts
                .iter()
                .map(|a| a["seconds"].as_f64().unwrap_or(0.0))
                .sum();
            cap.report.attempts = attempts;
            return Ok(cap);
        }
    }
    unreachable!("the ladder has a last rung")
}
